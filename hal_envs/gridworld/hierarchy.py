"""The gridworld's control hierarchy (paper Sections 3.1 and 4.1).

The partition psi maps each cell to its room. The high-level MDP\\R has one state per room and
moves to a neighbouring room; its features are the room's averaged cell features (eq. 2),

    phi_h(s_h) = 1 / N(s_h) * sum_{s_l in psi^-1(s_h)} phi(s_l),

so the high-level reward w . phi_h(s_h) is the room's average low-level reward and shares w.

The hierarchical controller (Section 4.1) plans a room path on the room MDP with that averaged
reward, then, for each room on the path, plans a low-level path from where it entered the room
to the cheapest cell from which one step crosses into the next room (in the last room: to the
goal). The flat controller plans on the whole grid (exact; equal to full value iteration).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from hal_envs.cache import per_object
from hal_envs.gridworld.layout import GridLayout, GridWorld
# HORIZON_FACTOR: with positive rewards a plan may take up to this many times the fewest steps
# to its goal (the finite horizon H of Section 2, tabular.planning_horizon); with rewards <= 0
# plans are exact.
from hal_envs.tabular import HORIZON_FACTOR, TabularMDP, best_path, check_weights, planning_horizon

__all__ = [
    "aggregate_features",
    "room_mdp",
    "room_path_of",
    "hierarchical_plan",
    "flat_plan",
    "HierarchicalPlan",
    "steps_per_room",
]


def aggregate_features(features: np.ndarray, partition: np.ndarray, n_high: int) -> np.ndarray:
    """Eq. (2): the mean of the low-level features over psi^-1(s_h), for every s_h."""
    phi = np.asarray(features, dtype=np.float64)
    psi = np.asarray(partition, dtype=np.int64)
    if psi.shape != (phi.shape[0],):
        raise ValueError(f"partition must have one entry per low-level state ({phi.shape[0]}), got shape {psi.shape}")
    if psi.size and (psi.min() < 0 or psi.max() >= n_high):
        raise ValueError(f"partition values must lie in 0..{n_high - 1}")
    counts = np.bincount(psi, minlength=n_high)
    if np.any(counts == 0):
        raise ValueError(f"high-level states {np.flatnonzero(counts == 0)[:5].tolist()} have no low-level states")
    sums = np.zeros((n_high, phi.shape[1]))
    np.add.at(sums, psi, phi)
    return sums / counts[:, None]


@per_object
def room_mdp(world: GridWorld) -> TabularMDP:
    """The high-level MDP\\R over rooms, with averaged features (eq. 2); built once per world
    (a world is immutable), as the hierarchical controller asks for it at every plan."""
    lay = world.layout
    phi_h = aggregate_features(world.features, lay.room_of, lay.n_rooms)
    return TabularMDP.from_next_states(
        lay.room_neighbours(),
        phi_h,
        start=int(lay.room_of[world.start_state]),
        terminal=[int(lay.room_of[world.goal_state])],
        feature_names=world.mdp.feature_names,
        action_names=world.mdp.action_names,
    )


def room_path_of(layout: GridLayout, path: np.ndarray) -> np.ndarray:
    """psi applied along a low-level path, with consecutive repeats removed."""
    rooms = layout.room_of[np.asarray(path, dtype=np.int64)]
    keep = np.concatenate([[True], rooms[1:] != rooms[:-1]])
    return rooms[keep]


def steps_per_room(layout: GridLayout) -> float:
    """t of footnote 6: low-level actions per high-level action (one room pitch)."""
    return float(layout.pitch)


@dataclass(frozen=True)
class _Room:
    """A room as a small local MDP for planning inside it.

    Local states are the room's cells followed by the *border* cells: cells of neighbouring
    rooms one step away. Border cells are absorbing, so a path to the next room ends on the
    cell it enters and pays for it, exactly as on the full grid.
    """

    cells: np.ndarray  # global ids of local states: room cells, then border cells
    n_inside: int  # how many of ``cells`` belong to the room
    mdp: TabularMDP  # the local deterministic graph
    entries: dict  # neighbour room -> local ids of its border cells


@lru_cache(maxsize=8)
def _rooms(layout: GridLayout) -> tuple[_Room, ...]:
    rooms = []
    nxt = layout.next_states
    for r in range(layout.n_rooms):
        inside = np.flatnonzero(layout.room_of == r)
        succ = nxt[inside]
        border = np.unique(succ[layout.room_of[succ] != r])
        cells = np.concatenate([inside, border])
        local = np.full(layout.n_states, -1, dtype=np.int64)
        local[cells] = np.arange(cells.size)
        local_next = np.concatenate(
            [local[succ], np.repeat(np.arange(inside.size, cells.size)[:, None], 4, axis=1)]
        )
        entries = {
            int(nb): inside.size + np.flatnonzero(layout.room_of[border] == nb)
            for nb in np.unique(layout.room_of[border])
        }
        mdp = TabularMDP.from_next_states(local_next, np.zeros((cells.size, 1)), start=0, terminal=[])
        rooms.append(_Room(cells=cells, n_inside=int(inside.size), mdp=mdp, entries=entries))
    return tuple(rooms)


@dataclass(frozen=True)
class HierarchicalPlan:
    """The hierarchical controller's output."""

    room_path: np.ndarray
    """Rooms chosen by the high-level planner, start room to goal room."""
    path: np.ndarray
    """The low-level state path it produced, start cell to goal cell."""


def hierarchical_plan(world: GridWorld, w: np.ndarray, *, high: TabularMDP | None = None) -> HierarchicalPlan:
    """Section 4.1's controller: rooms first with the averaged reward, then a path in each room.

    With rewards <= 0 (costs, as the true reward and the sign-constrained learners give) every
    piece is an exact shortest path. Where w . phi is positive somewhere, each piece is the best
    path that reaches its goal within HORIZON_FACTOR times its fewest steps (finite-horizon
    value iteration), so positive rewards make the plan wander to collect them.
    """
    w = check_weights(w, world.mdp.n_features)
    reward = world.features @ w
    costs = bool(np.all(reward <= 0))
    high = room_mdp(world) if high is None else high
    high_r = high.features @ w
    rooms_seq = best_path(high, high_r, horizon=None if np.all(high_r <= 0) else planning_horizon(high, high.start_state))
    # With positive room rewards the room plan may "stay" (bump a border to collect a room's
    # reward again); staying has no room-to-room route below it, so repeats are merged.
    rooms_seq = rooms_seq[np.concatenate([[True], rooms_seq[1:] != rooms_seq[:-1]])]
    rooms = _rooms(world.layout)
    s = world.start_state
    pieces = []
    for k, r in enumerate(rooms_seq):
        room = rooms[int(r)]
        start_local = int(np.searchsorted(room.cells[: room.n_inside], s))
        if k + 1 < len(rooms_seq):
            goals = room.entries[int(rooms_seq[k + 1])]
        else:
            goals = np.array([int(np.searchsorted(room.cells[: room.n_inside], world.goal_state))])
        local_r = reward[room.cells]
        h = None if costs else planning_horizon(room.mdp, start_local, goals)
        local_path = best_path(room.mdp, local_r, start_local, goals=goals, horizon=h)
        cells = room.cells[local_path]
        # The cell entered in the next room starts that room's piece.
        pieces.append(cells if k + 1 == len(rooms_seq) else cells[:-1])
        s = int(cells[-1])
    return HierarchicalPlan(room_path=np.asarray(rooms_seq), path=np.concatenate(pieces))


def flat_plan(world: GridWorld, w: np.ndarray) -> np.ndarray:
    """The flat optimal controller: the best path on the whole grid under R = w . phi
    (exact for rewards <= 0; within HORIZON_FACTOR times the fewest steps otherwise)."""
    w = check_weights(w, world.mdp.n_features)
    r = world.features @ w
    h = None if np.all(r <= 0) else planning_horizon(world.mdp, world.start_state)
    return best_path(world.mdp, r, horizon=h)
