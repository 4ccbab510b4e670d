"""The multi-room gridworld of the paper's Section 4.1 and footnote 6: layout, features, reward.

Layout. A square grid of ``rooms_per_side`` x ``rooms_per_side`` rooms of ``room_size`` x
``room_size`` free cells, with a one-cell wall around every room: 10 x 10 rooms of 10 x 10
cells give the paper's 111 x 111 grid. Each wall between two neighbouring rooms has one door of
``door_width`` cells (2 in the paper), centred in the wall. Only free cells (room interiors and
door cells) are states: 10 000 room cells + 180 doors x 2 = 10 360 states for the paper's grid.
Room (i, j) has interior rows 11 i + 1 .. 11 i + 10 and columns 11 j + 1 .. 11 j + 10 (with
``room_size = 10``), rooms numbered ``i * rooms_per_side + j``. A door cell belongs to the room
west of it (vertical walls) or north of it (horizontal walls); that is the partition psi.

Actions. ``Action`` UP, RIGHT, DOWN, LEFT move one cell; a move into a wall or off the grid
leaves the agent where it is (so the cell itself is "reachable" in the paper's sense).

Features. Each cell has 40 binary features. Every room r has its own distribution: feature k is
on in a cell of room r with probability p[r, k], independently, and p[r, k] ~ Beta(0.4, 1.6)
(mean 0.2, most rooms sparse in most features, a few dense), drawn once per *world*. By default
every MDP draws a fresh world (its own p and then its own cells), so held-out MDPs test whether a
learned w transfers to new rooms, not only to new cell draws of rooms seen in training; pass a
fixed ``world_seed`` to keep p fixed across MDPs and vary only the cells.

True reward. R(s) = w* . phi(s) with 10 "small" weights ~ U[-0.75, -0.25], 20 "medium" ~
U[-2, -1] and 10 "high" ~ U[-5, -3], assigned to features 0-9, 10-29 and 30-39 and drawn from
``reward_seed`` (:func:`true_weights`). All weights are negative, so every cell costs and the
task is a shortest path from start to goal.

Start and goal. By default the start is the north-west interior cell (1, 1) and the goal the
south-east interior cell (size - 2, size - 2): opposite corners, so a path crosses about 19
rooms. Both are configurable (any free cell).
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum
from functools import lru_cache

import numpy as np

from hal_envs._contract import check_seed
from hal_envs.tabular import TabularMDP

__all__ = [
    "Action",
    "GridLayout",
    "GridWorld",
    "make_layout",
    "make_gridworld",
    "sample_room_distributions",
    "sample_features",
    "true_weights",
    "N_FEATURES",
    "WEIGHT_GROUPS",
]

#: Features per cell (footnote 6).
N_FEATURES = 40
#: (count, low, high) of the true weights' three groups (footnote 6), in feature order.
WEIGHT_GROUPS: tuple[tuple[int, float, float], ...] = ((10, -0.75, -0.25), (20, -2.0, -1.0), (10, -5.0, -3.0))
#: Beta prior of a room's per-feature probability: mean 0.2, skewed so rooms differ clearly.
ROOM_PRIOR = (0.4, 1.6)


class Action(IntEnum):
    """Low-level moves (and, in the room MDP, moves to the neighbouring room)."""

    UP = 0
    RIGHT = 1
    DOWN = 2
    LEFT = 3


#: (d_row, d_col) of each action.
MOVES = np.array([(-1, 0), (0, 1), (1, 0), (0, -1)], dtype=np.int64)


@dataclass(frozen=True, eq=False)
class GridLayout:
    """Walls, doors, states and the partition psi of a multi-room grid (no features)."""

    rooms_per_side: int
    """Rooms along each side (10 in the paper)."""
    room_size: int
    """Free cells along each side of a room (10 in the paper)."""
    door_width: int
    """Cells per door (2 in the paper)."""
    free: np.ndarray
    """(size, size) bool: True for room and door cells."""
    cell_state: np.ndarray
    """(size, size) int: state id of each free cell, -1 on walls."""
    state_cell: np.ndarray
    """(S, 2) int: (row, col) of each state."""
    room_of: np.ndarray
    """(S,) int: psi, the room of each state."""
    is_door: np.ndarray
    """(S,) bool: True for door cells."""
    next_states: np.ndarray
    """(S, 4) int: successor of each state under each Action."""

    @property
    def size(self) -> int:
        return int(self.free.shape[0])

    @property
    def n_states(self) -> int:
        return int(self.state_cell.shape[0])

    @property
    def n_rooms(self) -> int:
        return self.rooms_per_side**2

    @property
    def pitch(self) -> int:
        """Distance between the walls of consecutive rooms."""
        return self.room_size + 1

    def room_coords(self, room: int) -> tuple[int, int]:
        return divmod(int(room), self.rooms_per_side)

    def state_of(self, cell: tuple[int, int], name: str = "cell") -> int:
        """State id of a (row, col) cell, or a ValueError if it is a wall or off the grid."""
        r, c = (int(v) for v in cell)
        if not (0 <= r < self.size and 0 <= c < self.size):
            raise ValueError(f"{name} {cell} is off the {self.size} x {self.size} grid")
        s = int(self.cell_state[r, c])
        if s < 0:
            raise ValueError(f"{name} {cell} is a wall cell, not a free cell")
        return s

    def room_neighbours(self) -> np.ndarray:
        """(n_rooms, 4) room reached by each Action from each room (itself at the border)."""
        k = self.rooms_per_side
        i, j = np.divmod(np.arange(self.n_rooms), k)
        out = np.empty((self.n_rooms, 4), dtype=np.int64)
        for a, (di, dj) in enumerate(MOVES):
            ii, jj = i + di, j + dj
            ok = (ii >= 0) & (ii < k) & (jj >= 0) & (jj < k)
            out[:, a] = np.where(ok, ii * k + jj, np.arange(self.n_rooms))
        return out


@lru_cache(maxsize=8)
def make_layout(rooms_per_side: int = 10, room_size: int = 10, door_width: int = 2) -> GridLayout:
    """Build (and cache: layouts are immutable) the walls, doors and state graph."""
    for name, val, lo in (("rooms_per_side", rooms_per_side, 1), ("room_size", room_size, 1), ("door_width", door_width, 1)):
        if isinstance(val, bool) or not isinstance(val, (int, np.integer)) or val < lo:
            raise ValueError(f"{name} must be an integer >= {lo}, got {val!r}")
    if door_width > room_size:
        raise ValueError(f"door_width ({door_width}) cannot exceed room_size ({room_size})")
    pitch = room_size + 1
    size = rooms_per_side * pitch + 1
    free = np.zeros((size, size), dtype=bool)
    for i in range(rooms_per_side):
        for j in range(rooms_per_side):
            free[i * pitch + 1 : i * pitch + 1 + room_size, j * pitch + 1 : j * pitch + 1 + room_size] = True
    door = np.zeros_like(free)
    lo = (room_size - door_width) // 2 + 1  # offset of the door's first cell from the wall corner
    for i in range(rooms_per_side):
        for j in range(rooms_per_side - 1):
            # Vertical wall between (i, j) and (i, j + 1), at column (j + 1) * pitch.
            door[i * pitch + lo : i * pitch + lo + door_width, (j + 1) * pitch] = True
    for i in range(rooms_per_side - 1):
        for j in range(rooms_per_side):
            door[(i + 1) * pitch, j * pitch + lo : j * pitch + lo + door_width] = True
    free |= door
    cell_state = np.full((size, size), -1, dtype=np.int64)
    rows, cols = np.nonzero(free)
    cell_state[rows, cols] = np.arange(rows.size)
    state_cell = np.stack([rows, cols], axis=1)
    # psi: a door cell in a vertical wall lies at col == multiple of pitch; it joins the room to
    # its west (col - 1); one in a horizontal wall joins the room to its north (row - 1).
    r_eff = np.where(rows % pitch == 0, rows - 1, rows)
    c_eff = np.where(cols % pitch == 0, cols - 1, cols)
    room_of = (r_eff // pitch) * rooms_per_side + (c_eff // pitch)
    is_door = door[rows, cols]
    nxt = np.empty((rows.size, 4), dtype=np.int64)
    own = np.arange(rows.size)
    for a, (dr, dc) in enumerate(MOVES):
        rr, cc = rows + dr, cols + dc
        inside = (rr >= 0) & (rr < size) & (cc >= 0) & (cc < size)
        target = np.where(inside, cell_state[np.clip(rr, 0, size - 1), np.clip(cc, 0, size - 1)], -1)
        nxt[:, a] = np.where(target >= 0, target, own)
    for arr in (free, cell_state, state_cell, room_of, is_door, nxt):
        arr.setflags(write=False)
    return GridLayout(
        rooms_per_side=rooms_per_side,
        room_size=room_size,
        door_width=door_width,
        free=free,
        cell_state=cell_state,
        state_cell=state_cell,
        room_of=room_of,
        is_door=is_door,
        next_states=nxt,
    )


def true_weights(reward_seed: int = 0) -> np.ndarray:
    """The true reward weights w* of footnote 6 (10 small, 20 medium, 10 high, all negative)."""
    rng = np.random.default_rng([check_seed(reward_seed, "reward_seed"), 0x5EED])
    return np.concatenate([rng.uniform(lo, hi, size=n) for n, lo, hi in WEIGHT_GROUPS])


def sample_room_distributions(rng: np.random.Generator, n_rooms: int, n_features: int = N_FEATURES) -> np.ndarray:
    """p[r, k] ~ Beta(ROOM_PRIOR): the probability that feature k is on in a cell of room r."""
    return rng.beta(*ROOM_PRIOR, size=(n_rooms, n_features))


def sample_features(rng: np.random.Generator, layout: GridLayout, room_probs: np.ndarray) -> np.ndarray:
    """Binary cell features: phi_k(s) ~ Bernoulli(p[psi(s), k]) independently."""
    p = room_probs[layout.room_of]
    return (rng.random(p.shape) < p).astype(np.float64)


@dataclass(frozen=True, eq=False)
class GridWorld:
    """One sampled multi-room MDP\\R: a layout, its features, start and goal."""

    layout: GridLayout
    """Walls, doors, states and psi."""
    room_probs: np.ndarray
    """(n_rooms, n_features) per-room feature probabilities this world's cells were drawn from."""
    mdp: TabularMDP
    """The low-level MDP\\R over free cells."""
    seed: int
    """Seed of the cell features (and of room_probs unless world_seed was given)."""
    world_seed: int | None
    """Seed of room_probs when held fixed across MDPs, else None."""

    @property
    def features(self) -> np.ndarray:
        return self.mdp.features

    @property
    def start_state(self) -> int:
        return self.mdp.start_state

    @property
    def goal_state(self) -> int:
        return int(self.mdp.terminal_states[0])


def make_gridworld(
    seed: int,
    *,
    world_seed: int | None = None,
    rooms_per_side: int = 10,
    room_size: int = 10,
    door_width: int = 2,
    start: tuple[int, int] | None = None,
    goal: tuple[int, int] | None = None,
    n_features: int = N_FEATURES,
) -> GridWorld:
    """Sample a multi-room gridworld MDP\\R (footnote 6). Same arguments, same MDP."""
    if int(n_features) != n_features or n_features < 1:
        raise ValueError(f"n_features must be a positive integer, got {n_features!r}")
    layout = make_layout(rooms_per_side, room_size, door_width)
    seed = check_seed(seed, "seed")
    if world_seed is not None:
        world_seed = check_seed(world_seed, "world_seed")
    rng = np.random.default_rng([seed, 0xCE11])
    world_rng = rng if world_seed is None else np.random.default_rng([world_seed, 0x0F1D])
    room_probs = sample_room_distributions(world_rng, layout.n_rooms, n_features)
    phi = sample_features(rng, layout, room_probs)
    s0 = layout.state_of(start if start is not None else (1, 1), "start")
    g = layout.state_of(goal if goal is not None else (layout.size - 2, layout.size - 2), "goal")
    if s0 == g:
        raise ValueError("start and goal must be different cells")
    mdp = TabularMDP.from_next_states(
        layout.next_states,
        phi,
        start=s0,
        terminal=[g],
        feature_names=[f"f{k}" for k in range(n_features)],
        action_names=[a.name for a in Action],
    )
    room_probs.setflags(write=False)
    return GridWorld(layout=layout, room_probs=room_probs, mdp=mdp, seed=int(seed), world_seed=world_seed)
