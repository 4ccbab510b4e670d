"""Gymnasium environments over the multi-room gridworld (paper Section 4.1, footnote 6).

``MultiRoomGridEnv`` (``hal/MultiRoomGrid-v0``) is the low level: one state per free cell, the
reward of the entered cell R(s') = w . phi(s'). ``RoomGridEnv`` (``hal/RoomGrid-v0``) is the
high level: one state per room, the averaged room reward w . phi_h(s'_h) of eq. (2). Both are
thin task layers over :func:`~hal_envs.gridworld.layout.make_gridworld`: the world (layout,
features, start, goal) and its ``TabularMDP`` are built once and exposed as
``env.unwrapped.world`` and ``env.unwrapped.mdp``; ``step`` only reads precomputed Python
tables (successors, rewards, info), so it allocates nothing but the returned info dict.

The shared base owns construction, reset (including resampling a fresh MDP with
``options={"mdp_seed": k}``), step and rendering; each env fills one hook, ``_tables``, that
says what a state is.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from hal_envs._contract import NOT_RESET, check_reset_options, check_running, check_seed, discrete_action, ended, no_render_mode
from hal_envs.gridworld import render as _render
from hal_envs.gridworld.hierarchy import room_mdp
from hal_envs.gridworld.layout import N_FEATURES, WEIGHT_GROUPS, Action, GridWorld, make_gridworld, true_weights
from hal_envs.tabular import TabularMDP, check_weights

__all__ = ["MultiRoomGridEnv", "RoomGridEnv", "REWARD_TERMS"]

#: Names of the reward terms returned in ``info``: w . phi(s') restricted to the small
#: (features 0-9), medium (10-29) and high (30-39) weight groups of footnote 6.
REWARD_TERMS: tuple[str, ...] = ("reward_small", "reward_medium", "reward_high")
# Grids up to this many cells across print in full in ansi mode; larger ones print a room map.
_ANSI_FULL_MAX = 40
_OBS_MODES = ("state", "coords")


def _group_slices() -> list[slice]:
    out, lo = [], 0
    for n, _, _ in WEIGHT_GROUPS:
        out.append(slice(lo, lo + n))
        lo += n
    return out


_seed_arg = check_seed


class _GridEnvBase(gym.Env):
    """Construction, reset, step and rendering shared by both levels (not registered)."""

    metadata = {"render_modes": ["rgb_array", "ansi"], "render_fps": 8}

    def __init__(
        self,
        render_mode: str | None = None,
        *,
        mdp_seed: int = 0,
        world_seed: int | None = None,
        reward_seed: int = 0,
        rooms_per_side: int = 10,
        room_size: int = 10,
        door_width: int = 2,
        start: tuple[int, int] | None = None,
        goal: tuple[int, int] | None = None,
        weights: np.ndarray | None = None,
        obs_mode: str = "state",
        heatmap: str | int = "reward",
        cell_px: int | None = None,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or None, got {render_mode!r}")
        if obs_mode not in _OBS_MODES:
            raise ValueError(f"obs_mode must be one of {_OBS_MODES}, got {obs_mode!r}")
        if cell_px is not None and (int(cell_px) != cell_px or cell_px < 1):
            raise ValueError(f"cell_px must be a positive integer, got {cell_px!r}")
        self.render_mode = render_mode
        self.obs_mode = obs_mode
        self.reward_seed = _seed_arg(reward_seed, "reward_seed")
        self.heatmap = heatmap
        self._world_kwargs = dict(
            world_seed=world_seed,
            rooms_per_side=rooms_per_side,
            room_size=room_size,
            door_width=door_width,
            start=None if start is None else tuple(start),
            goal=None if goal is None else tuple(goal),
        )
        # The weights do not depend on the MDP draw: check them once, before building anything.
        # A private read-only copy, so that neither side can change the other's weights.
        self.w = (
            true_weights(self.reward_seed) if weights is None else check_weights(weights, N_FEATURES, "weights").copy()
        )
        self.w.setflags(write=False)
        self.overlay_path: np.ndarray | None = None
        self._load(_seed_arg(mdp_seed, "mdp_seed"))
        self.cell_px = _render.default_cell_px(self.world.layout) if cell_px is None else int(cell_px)
        self.action_space = spaces.Discrete(len(Action))
        if obs_mode == "state":
            self.observation_space = spaces.Discrete(self.mdp.n_states)
        else:
            self.observation_space = spaces.Box(0.0, 1.0, shape=(2,), dtype=np.float32)
        self._s = self._start
        self._end: str | None = NOT_RESET  # why step() may not run now; None while an episode runs

    # --- the hook ---------------------------------------------------------------------
    def _tables(self, world: GridWorld) -> tuple[TabularMDP, np.ndarray, np.ndarray, list[dict]]:
        """Return (mdp, per-state (row, col) for coords obs, per-state cell values to draw,
        per-state info without the reward terms)."""
        raise NotImplementedError

    # --- world (re)building -------------------------------------------------------------
    def _load(self, mdp_seed: int) -> None:
        world = make_gridworld(mdp_seed, **self._world_kwargs)
        mdp, rc, values, infos = self._tables(world)
        self.world, self.mdp, self.mdp_seed = world, mdp, mdp_seed
        reward = mdp.features @ self.w
        terms = np.stack([mdp.features[:, sl] @ self.w[sl] for sl in _group_slices()], axis=1)
        # Python lists index several times faster than numpy scalars on the step path.
        self._next: list[list[int]] = mdp.next_states.tolist()
        self._reward: list[float] = reward.tolist()
        self._reward_vec = reward
        self._reward_vec.setflags(write=False)
        self._info: list[dict] = [
            {**info, **dict(zip(REWARD_TERMS, row))} for info, row in zip(infos, terms.tolist())
        ]
        self._coords = (rc / max(world.layout.size - 1, 1)).astype(np.float32)
        self._start = mdp.start_state
        self._goal = int(mdp.terminal_states[0])
        self._values = values  # per-state values the rgb frame colours
        self._frame: np.ndarray | None = None  # per-cell heat-map image, built on first render

    @property
    def reward_vector(self) -> np.ndarray:
        """R(s) = w . phi(s) for every state of ``mdp`` (read-only)."""
        return self._reward_vec

    @property
    def state(self) -> int:
        """The current state id."""
        return self._s

    def _obs(self, s: int) -> Any:
        return s if self.obs_mode == "state" else self._coords[s].copy()

    # --- gymnasium API ------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[Any, dict]:
        super().reset(seed=seed)
        options = check_reset_options(options, ("mdp_seed",), type(self).__name__)
        if "mdp_seed" in options:
            k = _seed_arg(options["mdp_seed"], "options['mdp_seed']")
            if k != self.mdp_seed:
                self._load(k)
        self._s = self._start
        self._end = None
        return self._obs(self._s), dict(self._info[self._s])

    def step(self, action: int) -> tuple[Any, float, bool, bool, dict]:
        check_running(self._end, type(self).__name__)
        a = discrete_action(action, self.action_space, type(self).__name__)
        s = self._next[self._s][a]
        self._s = s
        terminated = s == self._goal
        self._end = ended(terminated, False, "the goal was reached")
        # Time limits are the registry's job (TimeLimit wrapper): truncated is always False here.
        return self._obs(s), self._reward[s], terminated, False, dict(self._info[s])

    # --- rendering ----------------------------------------------------------------------
    def set_overlay(self, path: np.ndarray | None) -> None:
        """Draw this low-level state path (or None to clear) in ``rgb_array`` and ``ansi`` frames."""
        if path is None:
            self.overlay_path = None
            return
        p = np.asarray(path, dtype=np.int64)
        if p.ndim != 1 or (p.size and (p.min() < 0 or p.max() >= self.world.layout.n_states)):
            raise ValueError(f"overlay path must be a 1-D sequence of cell state ids in 0..{self.world.layout.n_states - 1}")
        self.overlay_path = p

    def render(self) -> np.ndarray | str | None:
        if self.render_mode is None:
            return no_render_mode(type(self).__name__)
        if self.render_mode == "ansi":
            return self._render_ansi()
        if self._frame is None:
            self._frame = _render.cell_image(self.world.layout, self._values, goal_states=[self.world.goal_state])
        frame = _render.upscale(self._frame, self.cell_px)
        lay, px = self.world.layout, self.cell_px
        if self.overlay_path is not None:
            _render.stamp_cells(frame, lay.state_cell[self.overlay_path], _render.PATH_RGB, px, inset=max(1, px // 3))
        self._draw_agent(frame)
        return frame

    def _draw_agent(self, frame: np.ndarray) -> None:
        raise NotImplementedError

    def _render_ansi(self) -> str:
        raise NotImplementedError

    def _room_costs(self) -> np.ndarray:
        lay = self.world.layout
        return -np.bincount(lay.room_of, weights=self.world.features @ self.w, minlength=lay.n_rooms) / np.bincount(
            lay.room_of, minlength=lay.n_rooms
        )


class MultiRoomGridEnv(_GridEnvBase):
    """
    ## Description
    The low level of the hierarchical multi-room gridworld of Kolter, Abbeel & Ng (NIPS 2007,
    Section 4.1 and footnote 6). A 111 x 111 grid is divided into 10 x 10 rooms of 10 x 10
    cells; every room is walled, with a door of width 2 to each neighbouring room. Each free
    cell s carries 40 binary features phi(s), drawn from a distribution particular to its
    room, and an unknown linear cost. The agent walks from the start cell to the goal cell.
    Layout, feature distributions and true weights are documented in
    `hal_envs.gridworld.layout`; the underlying MDP\\R is `env.unwrapped.mdp` (a
    `TabularMDP` over the free cells) and the sampled world is `env.unwrapped.world`.

    ## Action Space
    `Discrete(4)`, the `Action` IntEnum:
    - 0: `Action.UP` (row - 1)
    - 1: `Action.RIGHT` (col + 1)
    - 2: `Action.DOWN` (row + 1)
    - 3: `Action.LEFT` (col - 1)

    A move into a wall leaves the agent where it is. Moves are deterministic. Anything but an
    integer in 0..3 (a Python or NumPy int, or a 0-d integer array) raises a ValueError naming
    the action space: `1.7`, `1.0`, `True` and `'1'` included.

    ## Observation Space
    With `obs_mode="state"` (default), `Discrete(S)`: the state id of the agent's cell, with
    S = 10 360 free cells on the paper's grid (`world.layout.state_cell[s]` is its (row, col)).
    With `obs_mode="coords"`, `Box(0, 1, (2,), float32)`: (row, col) / (size - 1).

    ## Rewards
    The reward of a step is the reward of the cell entered,

        r_t = w . phi(s_{t+1}) = sum_k w[k] * mdp.features[s_{t+1}, k],

    with `w = true_weights(reward_seed)` (all negative: 10 weights in [-0.75, -0.25], 20 in
    [-2, -1], 10 in [-5, -3]) unless `weights` is passed. Bumping into a wall re-enters the
    current cell and pays its reward again. The episode return is therefore the path return
    of `hal_envs.tabular.path_return` minus R(start): the MDP's returns count the start cell,
    the env's rewards do not. `info` splits r_t into the three weight groups (see Information).

    ## Starting State
    The start cell, (1, 1) (the north-west corner of room 0) unless `start` is given. The
    start is fixed: `reset(seed=...)` seeds `self.np_random` but never moves the start.

    ## Episode End
    - Termination: the agent enters the goal cell, (size - 2, size - 2) (the south-east corner
      of the last room) unless `goal` is given.
    - Truncation: after `max_episode_steps` steps (2000 in the registry, set with
      `gym.make(..., max_episode_steps=N)`).

    Once the episode has terminated, `step` raises `gymnasium.error.ResetNeeded` until `reset`;
    so does a `step` before the first `reset` (on the raw class too).

    ## Arguments
    ```python
    import gymnasium as gym
    import hal_envs
    env = gym.make("hal/MultiRoomGrid-v0", mdp_seed=0, world_seed=None, reward_seed=0,
                   rooms_per_side=10, room_size=10, door_width=2, start=None, goal=None,
                   weights=None, obs_mode="state", heatmap="reward", cell_px=None, render_mode=None)
    ```

    | Parameter | Type | Default | Description |
    |---|---|---|---|
    | `mdp_seed` | **int** | `0` | Seed of this MDP's cell features (and of the per-room feature distributions unless `world_seed` is set); same arguments, same MDP |
    | `world_seed` | **int or None** | `None` | If an int, the per-room feature distributions are drawn from it and stay fixed across `mdp_seed`s (only the cells are redrawn); if None, every MDP draws its own rooms |
    | `reward_seed` | **int** | `0` | Seed of the true weights `true_weights(reward_seed)` |
    | `rooms_per_side` | **int** | `10` | Rooms per side of the grid (`rooms_per_side=3, room_size=5` gives a 19 x 19 grid for quick RL baselines) |
    | `room_size` | **int** | `10` | Cells per side of a room |
    | `door_width` | **int** | `2` | Cells per door between neighbouring rooms |
    | `start` | **(int, int) or None** | `None` | (row, col) of the start cell (None: (1, 1)); a wall or off-grid cell raises |
    | `goal` | **(int, int) or None** | `None` | (row, col) of the goal cell (None: (size - 2, size - 2)) |
    | `weights` | **array (40,) or None** | `None` | Reward weights replacing the true weights (a learned reward, say); NaN/inf or a wrong length raises a ValueError naming `weights` |
    | `obs_mode` | **str** | `"state"` | `"state"` or `"coords"` (see Observation Space) |
    | `heatmap` | **str or int** | `"reward"` | What the `rgb_array` frame colours: R(s), or feature k's phi_k(s) for an int k |
    | `cell_px` | **int or None** | `None` | Pixels per cell of the `rgb_array` frame (None: about 512 px across, 4 on the paper's grid) |
    | `render_mode` | **str or None** | `None` | `"rgb_array"`: heat map of R(s) (or of feature `heatmap`), walls, goal in green, the agent as a red disc in a white ring at least 20 px across, the path set by `set_overlay` in white; `"ansi"`: the full cell map for grids up to 40 cells across, else a room-level map of average costs 0-9 with the agent's room `A` and the goal room `G`, plus the agent's cell |

    `reset(options={"mdp_seed": k})` resamples the MDP with seed k >= 0 (same layout, start,
    goal, weights; `env.unwrapped.mdp` and `world` are replaced); the spaces do not change.
    Any other option key raises a ValueError, as does a negative or non-integer seed.
    `render()` without a render mode warns and returns None.

    ## Information
    `reset` and `step` return the same keys; at reset they describe the start cell (its
    reward terms are not a reward received).

    * `cell`: (row, col) of the cell entered
    * `room`: its room psi(s), `i * rooms_per_side + j`
    * `room_rc`: the room's (i, j) among rooms
    * `reward_small`: w . phi(s') restricted to the small weights (features 0-9)
    * `reward_medium`: the same over the medium weights (features 10-29)
    * `reward_high`: the same over the high weights (features 30-39); the three add up to r_t

    ## Version History
    * v0: Initial version (111 x 111 grid of footnote 6).
    """

    def _tables(self, world: GridWorld):
        lay = world.layout
        rc = lay.state_cell.astype(np.float64)
        room_rc = np.divmod(lay.room_of, lay.rooms_per_side)
        infos = [
            {"cell": (int(r), int(c)), "room": int(k), "room_rc": (int(i), int(j))}
            for (r, c), k, i, j in zip(lay.state_cell.tolist(), lay.room_of.tolist(), *(x.tolist() for x in room_rc))
        ]
        values = _render.heat_values(world, self.w, self.heatmap)
        return world.mdp, rc, values, infos

    def _draw_agent(self, frame: np.ndarray) -> None:
        _render.stamp_marker(frame, self.world.layout.state_cell[self._s], self.cell_px)

    def _render_ansi(self) -> str:
        lay = self.world.layout
        if lay.size <= _ANSI_FULL_MAX:
            return _render.ansi_cells(lay, agent=self._s, goal=self._goal, path=self.overlay_path)
        r, c = lay.state_cell[self._s]
        header = (
            f"agent at cell ({r}, {c}) in room {lay.room_of[self._s]}; goal cell "
            f"{tuple(int(v) for v in lay.state_cell[self._goal])}; rooms shaded by average cost 0-9"
        )
        return _render.ansi_rooms(
            lay, self._room_costs(), agent_room=int(lay.room_of[self._s]),
            goal_room=int(lay.room_of[self._goal]), header=header,
        )


class RoomGridEnv(_GridEnvBase):
    """
    ## Description
    The high level of the hierarchical multi-room gridworld (Kolter, Abbeel & Ng, NIPS 2007,
    Sections 3.1 and 4.1): one state per room of the 10 x 10 rooms of
    `hal/MultiRoomGrid-v0`, moving between neighbouring rooms. The room's features are the
    average of its cells' features, phi_h(s_h) = 1/N(s_h) sum_{s in psi^-1(s_h)} phi(s)
    (eq. 2), so its reward is the room's average cell reward under the same w.
    `env.unwrapped.mdp` is this room MDP\\R (`hierarchy.room_mdp`);
    `env.unwrapped.world` is the underlying low-level world.

    ## Action Space
    `Discrete(4)`, the `Action` IntEnum: 0 `UP`, 1 `RIGHT`, 2 `DOWN`, 3 `LEFT` move to the
    neighbouring room (every neighbour is joined by a door); at the border of the grid the
    agent stays in its room. Anything but an integer in 0..3 raises a ValueError naming the
    action space, as in `hal/MultiRoomGrid-v0`.

    ## Observation Space
    With `obs_mode="state"` (default), `Discrete(n_rooms)` (100): the room id
    `i * rooms_per_side + j`. With `obs_mode="coords"`, `Box(0, 1, (2,), float32)`:
    (i, j) / (rooms_per_side - 1).

    ## Rewards
    The reward of a step is the averaged reward of the room entered (eq. 2),

        r_t = w . phi_h(s_{t+1}) = sum_k w[k] * mdp.features[s_{t+1}, k],

    with w as in `hal/MultiRoomGrid-v0` (`true_weights(reward_seed)` unless `weights` is
    passed). `info` splits r_t into the three weight groups (see Information).

    ## Starting State
    The room of the start cell (room 0 by default). Fixed; `reset(seed=...)` only seeds
    `self.np_random`.

    ## Episode End
    - Termination: the agent enters the goal cell's room (the last room by default).
    - Truncation: after `max_episode_steps` steps (200 in the registry).

    Once the episode has terminated, `step` raises `gymnasium.error.ResetNeeded` until `reset`;
    so does a `step` before the first `reset` (on the raw class too).

    ## Arguments
    ```python
    env = gym.make("hal/RoomGrid-v0", mdp_seed=0, world_seed=None, reward_seed=0,
                   rooms_per_side=10, room_size=10, door_width=2, start=None, goal=None,
                   weights=None, obs_mode="state", heatmap="reward", cell_px=None, render_mode=None)
    ```

    | Parameter | Type | Default | Description |
    |---|---|---|---|
    | `mdp_seed` | **int** | `0` | Seed of the underlying low-level MDP, as in `hal/MultiRoomGrid-v0` |
    | `world_seed` | **int or None** | `None` | Seed of the per-room feature distributions (None: drawn with each MDP) |
    | `reward_seed` | **int** | `0` | Seed of the true weights `true_weights(reward_seed)` |
    | `rooms_per_side` | **int** | `10` | Rooms per side of the grid |
    | `room_size` | **int** | `10` | Cells per side of a room |
    | `door_width` | **int** | `2` | Cells per door between neighbouring rooms |
    | `start` | **(int, int) or None** | `None` | Start cell (row, col), which picks the start room (None: room 0) |
    | `goal` | **(int, int) or None** | `None` | Goal cell (row, col), which picks the goal room (None: the last room) |
    | `weights` | **array (40,) or None** | `None` | Reward weights replacing the true weights |
    | `obs_mode` | **str** | `"state"` | `"state"` or `"coords"` (see Observation Space) |
    | `heatmap` | **str or int** | `"reward"` | What the `rgb_array` frame colours: the rooms' averaged R, or feature k |
    | `cell_px` | **int or None** | `None` | Pixels per low-level cell of the `rgb_array` frame |
    | `render_mode` | **str or None** | `None` | `"rgb_array"`: the low-level grid with every cell coloured by its room's averaged value, the goal room outlined in green and the agent's room in red; `"ansi"`: the room-level map (average costs 0-9, `A` agent, `G` goal) |

    `reset(options={"mdp_seed": k})` resamples the underlying world and so the room MDP.
    `render()` without a render mode warns and returns None.

    ## Information
    `reset` and `step` return the same keys; at reset they describe the start room.

    * `room`: the room entered, `i * rooms_per_side + j`
    * `room_rc`: its (i, j) among rooms
    * `reward_small`: w . phi_h(s') restricted to features 0-9
    * `reward_medium`: the same over features 10-29
    * `reward_high`: the same over features 30-39; the three add up to r_t

    ## Version History
    * v0: Initial version (10 x 10 rooms of footnote 6).
    """

    def _tables(self, world: GridWorld):
        lay = world.layout
        high = room_mdp(world)
        i, j = np.divmod(np.arange(lay.n_rooms), lay.rooms_per_side)
        rc = np.stack([i, j], axis=1).astype(np.float64) * (lay.size - 1) / max(lay.rooms_per_side - 1, 1)
        infos = [{"room": k, "room_rc": (a, b)} for k, (a, b) in enumerate(zip(i.tolist(), j.tolist()))]
        cell_vals = _render.heat_values(world, self.w, self.heatmap)
        room_vals = np.bincount(lay.room_of, weights=cell_vals, minlength=lay.n_rooms) / np.bincount(
            lay.room_of, minlength=lay.n_rooms
        )
        return high, rc, room_vals[lay.room_of], infos

    def _draw_agent(self, frame: np.ndarray) -> None:
        lay = self.world.layout
        _render.outline_room(frame, lay, self._goal, _render.GOAL_RGB, self.cell_px)
        _render.outline_room(frame, lay, self._s, _render.AGENT_RGB, self.cell_px)

    def _render_ansi(self) -> str:
        lay = self.world.layout
        header = f"agent in room {self._s}; goal room {self._goal}; rooms shaded by average cost 0-9"
        return _render.ansi_rooms(lay, self._room_costs(), agent_room=self._s, goal_room=self._goal, header=header)
