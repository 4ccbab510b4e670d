"""Gymnasium environments for the two quadruped planning levels (paper Section 4.2.1).

``hal/BodyPath-v0`` is the high level: the body-path TabularMDP of a board (``env.unwrapped.mdp``),
stepped one centre-of-mass grid move at a time. ``hal/Footstep-v0`` is the low level: the crawl
gait's footstep MDP along a body path, one candidate foothold per step, with infeasible
candidates exposed as ``info["action_mask"]``. Both reward R = w . phi with the shared footstep
features and render top-down pictures like the paper's Figures 3 and 5. The planning maths live
in :mod:`.bodypath`, :mod:`.footstep` and :mod:`.planner`; these classes only hold state,
observations, rewards and termination.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from hal_envs._contract import NOT_RESET, check_reset_options, check_running, discrete_action, ended, no_render_mode

from ..tabular import check_weights
from .boards import get_board
from .bodypath import BodyAction, body_path_model
from .features import DEFAULT_WEIGHTS, FOOTSTEP_FEATURE_NAMES, N_FEATURES
from .footstep import N_CANDIDATES, FootstepProblem, apply_footstep, candidate_features
from .planner import footstep_problem
from .render import render_rgb
from .terrain import Board, procedural_board

__all__ = ["FootstepEnv", "BodyPathEnv", "INFEASIBLE_REWARD", "REMAINING_STEP_PENALTY"]

# Reward of ending a crossing early: choosing a masked (infeasible) foothold, or a step after
# which no foothold is feasible (the episode ends there, like a fall). The default of
# ``FootstepEnv(infeasible_reward=...)``.
INFEASIBLE_REWARD = -10.0
# Reward lost per footstep still to go when a crossing ends early, the default of
# ``FootstepEnv(remaining_step_penalty=...)``. It makes quitting never optimal: when every
# feasible footstep costs less than it, one more step then quitting beats quitting now, so
# finishing beats quitting at every footstep (see the class docstring). The largest cost of a
# feasible footstep under DEFAULT_WEIGHTS, over every candidate at every footstep of random
# feasible crossings of the training, testing and 40 procedural boards (seeds 0-39), was 9.5
# (procedural-19); twice that, rounded, leaves room for boards we did not try.
REMAINING_STEP_PENALTY = 20.0
# Observation bound: features are clipped to it (slopes are O(1), heights in cm <= 12 on the
# generated boards), so the Box stays finite.
OBS_HIGH = 100.0
# Upper end of the seeds drawn for procedural boards.
_MAX_BOARD_SEED = 2**31 - 1


def _terms(w: np.ndarray, phi: np.ndarray | None) -> dict[str, float]:
    if phi is None:
        return {name: 0.0 for name in FOOTSTEP_FEATURE_NAMES}
    return {name: float(v) for name, v in zip(FOOTSTEP_FEATURE_NAMES, w * phi)}


def _penalty(value: float, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) or not np.isfinite(value):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    return float(value)


class FootstepEnv(gym.Env):
    """
    ## Description

    The footstep level of the quadruped hierarchy of Kolter, Abbeel & Ng (NIPS 2007, Section
    4.2.1). A LittleDog walks a static crawl gait (legs in the fixed order HR, FR, HL, FL) along a
    body path across a terrain board; the body advances 2.5 cm along the path per footstep
    (1.5 cm when crabbing sideways), and at each step the agent chooses where the swinging leg
    lands among 49 candidate footholds
    (a 7 x 7 grid at 2 cm spacing around the leg's home position, aimed 5 cm ahead). The body
    path is the body-path planner's optimum under the same weights (or one passed in).

    ## Action Space

    ``Discrete(49)``: candidate index i is the offset ``footstep.CANDIDATE_OFFSETS[i]`` (m) from
    the home position; index 24 is the home position itself. Candidates off the board, whose leg
    would collide with the terrain, or on which the static gait cannot stand (no trunk position
    2 cm inside the support triangle with every foot in reach, for this swing and the next:
    ``footstep.stance_feasibility``) are infeasible and masked in ``info["action_mask"]``
    (np.int8, 1 = allowed). Anything but an integer in 0..48 (a Python or NumPy int, or a 0-d
    integer array) raises a ValueError naming the action space: ``1.7``, ``True``, ``'1'``.

    ## Observation Space

    ``Box(0, 100, (49 * N_FEATURES + 49 + 4 + 1,), float32)`` (N_FEATURES = 40): the footstep features phi of all 49
    candidates (row-major, ``FOOTSTEP_FEATURE_NAMES``; zero rows where masked; clipped at 100), then the action
    mask, a one-hot of the swinging leg (FL, FR, HL, HR) and the progress k / K along the path.
    The observation is board-independent, so one policy can generalise across boards. The
    state itself is in ``info`` (see Information).

    ## Rewards

    For a feasible foothold, ``r_k = w . phi(s'_k)``, with ``w`` the ``weights`` argument
    (default ``features.DEFAULT_WEIGHTS``, all <= 0) and ``phi`` the foothold's features. A
    crossing that ends early, at footstep k of K (a masked candidate chosen at footstep k, or
    a footstep after which no candidate is feasible, k counting it), pays in addition

        r_quit(k) = infeasible_reward - remaining_step_penalty * (K - k)

    (-10 - 20 (K - k) by default; ``info["reward_infeasible"]``). Quitting is then never
    optimal: if every feasible footstep costs less than ``remaining_step_penalty``, taking one
    more footstep (cost c) and quitting after it pays -c + r_quit(k + 1) > r_quit(k), so by
    induction finishing beats quitting from every footstep, discounted or not (a later
    penalty is a smaller one). With the old flat -10, a crossing costing about 200 made ending
    the episode at once the optimum. Learned weights of another scale need a penalty of their
    scale: the largest feasible footstep cost under them.

    ## Starting State

    The body at the start of its path (the board's start zone), all four feet at their home
    positions, the first leg of the crawl order to move.

    ## Episode End

    Terminated when the body has reached the end of its path (past the goal line), after a
    masked action, or when no candidate is feasible. Truncated by the registered
    ``max_episode_steps`` (400; a crossing takes about 90-130 steps). Once the episode has
    terminated, ``step`` raises ``gymnasium.error.ResetNeeded`` until ``reset``; so does a
    ``step`` before the first ``reset`` (on the raw class too).

    ## Arguments

    ```python
    gym.make("hal/Footstep-v0", board="training", weights=None, body_path=None, difficulty=0.8,
             infeasible_reward=-10.0, remaining_step_penalty=20.0, render_mode=None)
    ```

    | Parameter | Type | Default | Description |
    |---|---|---|---|
    | `board` | **str or Board** | `"training"` | A ``Board`` or a name of the board registry (``hal_envs.quadruped.boards``: ``"flat"``, ``"training"``, ``"testing"``, ``"procedural-<seed>"``, ``"procedural-<seed>-<difficulty>"``), or ``"procedural"``: a new ``procedural_board`` of ``difficulty`` drawn from ``np_random`` at every reset |
    | `weights` | **array (40,) or None** | `None` | Reward weights over ``FOOTSTEP_FEATURE_NAMES`` (None: ``DEFAULT_WEIGHTS``); they also plan the body path |
    | `body_path` | **array (P, 2) or None** | `None` | Body positions (m) to follow instead of the planned path (fixed boards only) |
    | `difficulty` | **float** | `0.8` | Difficulty in [0, 1] of the boards drawn with ``board="procedural"`` |
    | `infeasible_reward` | **float** | `-10.0` | Reward of ending the crossing early (``INFEASIBLE_REWARD``), paid with the next term |
    | `remaining_step_penalty` | **float** | `20.0` | Reward lost per footstep left when the crossing ends early (``REMAINING_STEP_PENALTY``); 0 restores the flat penalty of v0's first release |
    | `render_mode` | **str or None** | `None` | ``"rgb_array"``: a top-down picture of the board, the body path, the footsteps so far and the body's position |

    ``reset`` takes no options; an option key raises a ValueError.

    ## Information

    ``reset`` and ``step`` return the same keys; values that need a footstep (its features,
    its foothold) are None at reset and after a masked action.

    - ``action_mask``: (49,) np.int8, 1 where the candidate is feasible for the next footstep (all 0 at the path's end)
    - ``step``: footsteps taken so far, k
    - ``leg``: the leg that moves next (``Leg``: 0 FL, 1 FR, 2 HL, 3 HR), -1 at the path's end
    - ``body_pose``: (6,) the body pose x, y, z, yaw, pitch, roll (m, rad) before the next footstep
    - ``feet``: (4, 3) foot ground points, rows FL, FR, HL, HR
    - ``candidate_positions``: (49, 3) ground points of the next leg's candidates (None at the path's end)
    - ``board``: the board's name
    - ``foothold``: (3,) the ground point this step put the foot on (None at reset and after a masked action)
    - ``features``: (40,) phi of that foothold, over ``FOOTSTEP_FEATURE_NAMES`` (None when no foothold was placed); what a learned reward reads
    - ``reward_terms``: dict feature name -> ``w_i * phi_i`` of the foothold (all 0.0 without one)
    - ``reward_infeasible``: r_quit(k) when this step ended the crossing early, else 0.0; the reward is ``sum(reward_terms.values()) + reward_infeasible``
    - ``infeasible_action``: True when this step chose a masked candidate
    - ``stuck``: True when after this step no candidate is feasible

    ## Version History

    * v0: initial version. Ending a crossing early paid a flat -10 at first;
      ``remaining_step_penalty`` (default 20 per footstep left) was added so that quitting is
      never optimal.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 4}

    def __init__(
        self,
        board: str | Board = "training",
        weights: np.ndarray | None = None,
        body_path: np.ndarray | None = None,
        difficulty: float = 0.8,
        infeasible_reward: float = INFEASIBLE_REWARD,
        remaining_step_penalty: float = REMAINING_STEP_PENALTY,
        render_mode: str | None = None,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or None, got {render_mode!r}")
        self.render_mode = render_mode
        self.weights = check_weights(weights, N_FEATURES, "weights", default=DEFAULT_WEIGHTS)
        self.infeasible_reward = _penalty(infeasible_reward, "infeasible_reward")
        self.remaining_step_penalty = _penalty(remaining_step_penalty, "remaining_step_penalty")
        if self.remaining_step_penalty < 0:
            raise ValueError(f"remaining_step_penalty must be >= 0, got {remaining_step_penalty!r}")
        self.procedural = isinstance(board, str) and board == "procedural"
        if self.procedural and body_path is not None:
            raise ValueError("body_path cannot be given with board='procedural' (each reset draws a new board)")
        if self.procedural and not 0.0 <= difficulty <= 1.0:
            raise ValueError(f"difficulty must lie in [0, 1], got {difficulty}")
        self.difficulty = float(difficulty)
        self._body_path_arg = None if body_path is None else np.asarray(body_path, dtype=np.float64)
        self.problem: FootstepProblem | None = None
        if not self.procedural:
            self.problem = self._make_problem(get_board(board, also=("procedural",)))
        self.action_space = spaces.Discrete(N_CANDIDATES)
        self._obs_dim = N_CANDIDATES * N_FEATURES + N_CANDIDATES + 4 + 1
        self.observation_space = spaces.Box(0.0, OBS_HIGH, shape=(self._obs_dim,), dtype=np.float32)
        self.feet = np.zeros((4, 3))
        self.k = 0
        self._footsteps: list[tuple[int, float, float, float]] = []
        self._end: str | None = NOT_RESET  # why step() may not run now; None while an episode runs

    def _make_problem(self, board: Board) -> FootstepProblem:
        # The one constructor (planner.footstep_problem), shared with plan_crossing and
        # hal/LittleDogCrossing-v0: same board and weights (or body path), same candidates.
        return footstep_problem(board, self.weights, body_path=self._body_path_arg)

    @property
    def board(self) -> Board:
        assert self.problem is not None, "call reset() first"
        return self.problem.board

    def quit_reward(self, k: int) -> float:
        """r_quit(k): what ending the crossing early at footstep k pays (see Rewards)."""
        return self.infeasible_reward - self.remaining_step_penalty * (self.problem.n_steps - k)

    def _candidates(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return candidate_features(self.problem, self.feet, self.k)

    def _observe(self) -> tuple[np.ndarray, dict[str, Any]]:
        """The observation and info of the current state (before any step's own keys)."""
        obs = np.zeros(self._obs_dim, dtype=np.float32)
        info = {"step": self.k, "body_pose": self.problem.poses[self.k].copy(), "feet": self.feet.copy(),
                "board": self.problem.board.name}
        if self.k >= self.problem.n_steps:  # the end of the path: no next footstep
            obs[-1] = 1.0
            self._mask = np.zeros(N_CANDIDATES, dtype=np.int8)
            info.update(action_mask=self._mask.copy(), leg=-1, candidate_positions=None)
            return obs, info
        phi, pos, mask = self._candidates()
        self._phi, self._pos, self._mask = phi, pos, mask
        feats = np.where(mask[:, None] > 0, phi, 0.0)
        obs[: N_CANDIDATES * N_FEATURES] = np.minimum(feats.ravel(), OBS_HIGH)
        obs[N_CANDIDATES * N_FEATURES : N_CANDIDATES * N_FEATURES + N_CANDIDATES] = mask
        leg = self.problem.leg(self.k)
        obs[N_CANDIDATES * (N_FEATURES + 1) + leg] = 1.0
        obs[-1] = self.k / self.problem.n_steps
        info.update(action_mask=mask.copy(), leg=leg, candidate_positions=pos.copy())
        return obs, info

    def _step_info(self, info: dict[str, Any], *, foothold=None, phi=None, quit_reward: float = 0.0,
                   infeasible: bool = False, stuck: bool = False) -> dict[str, Any]:
        info.update(foothold=None if foothold is None else np.array(foothold, dtype=np.float64),
                    features=None if phi is None else np.array(phi, dtype=np.float64),
                    reward_terms=_terms(self.weights, phi), reward_infeasible=float(quit_reward),
                    infeasible_action=bool(infeasible), stuck=bool(stuck))
        return info

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        check_reset_options(options, (), type(self).__name__)
        if self.procedural:
            board_seed = int(self.np_random.integers(_MAX_BOARD_SEED))
            self.problem = self._make_problem(procedural_board(board_seed, self.difficulty))
        self.feet = self.problem.initial_feet.copy()
        self.k = 0
        self._footsteps = []
        obs, info = self._observe()
        self._end = None
        return obs, self._step_info(info)

    def step(self, action):
        check_running(self._end, type(self).__name__)
        a = discrete_action(action, self.action_space, type(self).__name__)
        if self._mask[a] == 0:
            r_quit = self.quit_reward(self.k)
            obs, info = self._observe()
            self._end = ended(True, False, f"candidate {a} was masked (infeasible)")
            return obs, r_quit, True, False, self._step_info(info, quit_reward=r_quit, infeasible=True)
        leg = self.problem.leg(self.k)
        phi = self._phi[a]
        reward = float(self.weights @ phi)
        pos = self._pos[a]
        self.feet = apply_footstep(self.feet, leg, pos)
        self._footsteps.append((leg, float(pos[0]), float(pos[1]), float(pos[2])))
        self.k += 1
        done = self.k >= self.problem.n_steps
        obs, info = self._observe()
        stuck = not done and not info["action_mask"].any()
        r_quit = self.quit_reward(self.k) if stuck else 0.0
        info = self._step_info(info, foothold=pos, phi=phi, quit_reward=r_quit, stuck=stuck)
        self._end = ended(done or stuck, False, "no candidate is feasible" if stuck else "the end of the body path")
        return obs, reward + r_quit, bool(done or stuck), False, info

    def render(self):
        if self.render_mode is None:
            return no_render_mode(type(self).__name__)
        return render_rgb(self.board, self.problem.body_path, self._footsteps,
                          marker=self.problem.poses[self.k, :2], title=f"{self.board.name}: footstep {self.k}/{self.problem.n_steps}")


class BodyPathEnv(gym.Env):
    """
    ## Description

    The body-path level of the quadruped hierarchy of Kolter, Abbeel & Ng (NIPS 2007, Section
    4.2.1): the robot's centre of mass moves on a 2 cm grid over a terrain board from the start
    zone to the goal line. States are the feasible grid cells (trunk clear of the terrain, every
    foot with a reachable foothold); the underlying deterministic ``TabularMDP`` is
    ``env.unwrapped.mdp`` and its state positions are ``env.unwrapped.model.positions``.

    ## Action Space

    ``Discrete(4)``, ``BodyAction``: 0 FORWARD (+x), 1 LEFT (+y), 2 RIGHT (-y), 3 BACK (-x), each
    one grid cell. A move into an infeasible cell or off the grid leaves the state unchanged;
    ``info["action_mask"]`` marks the moves that change it. Anything but an integer in 0..3
    raises a ValueError naming the action space.

    ## Observation Space

    ``Discrete(n_states)``: the state id in ``mdp``.

    ## Rewards

    ``r_t = w . phi(s_{t+1})``, the reward of the state entered, with ``phi`` the footstep
    features aggregated over the four feet and the candidates within 3 cm of each home position
    (``mdp.features``) and ``w`` the ``weights`` argument (default ``DEFAULT_WEIGHTS``). The
    tabular core's path return also counts the start state, ``w . phi(s_0)``, which the env
    does not pay. ``info["reward_terms"]`` holds each ``w_i * phi_i``.

    ## Starting State

    ``mdp.start_state``: the cell nearest to (board.start_x, 0).

    ## Episode End

    Terminated on entering a terminal state (centre of mass past ``board.goal_x``). Truncated by
    the registered ``max_episode_steps`` (1000). Once the episode has terminated, ``step``
    raises ``gymnasium.error.ResetNeeded`` until ``reset``; so does a ``step`` before the first
    ``reset`` (on the raw class too).

    ## Arguments

    ```python
    gym.make("hal/BodyPath-v0", board="training", weights=None, render_mode=None)
    ```

    | Parameter | Type | Default | Description |
    |---|---|---|---|
    | `board` | **str or Board** | `"training"` | A ``Board`` or a name of the board registry (``hal_envs.quadruped.boards``: ``"flat"``, ``"training"``, ``"testing"``, ``"procedural-<seed>"``, ``"procedural-<seed>-<difficulty>"``) |
    | `weights` | **array (40,) or None** | `None` | Reward weights over ``FOOTSTEP_FEATURE_NAMES`` (None: ``DEFAULT_WEIGHTS``) |
    | `render_mode` | **str or None** | `None` | ``"rgb_array"``: a top-down picture of the board and the body path walked so far |

    ``reset`` takes no options; an option key raises a ValueError.

    ## Information

    ``reset`` and ``step`` return the same keys.

    - ``action_mask``: (4,) np.int8, 1 for the moves that change the state
    - ``position``: (2,) the centre of mass's x, y (m) in this state
    - ``reward_terms``: dict feature name -> ``w_i * phi_i`` of the state entered (all 0.0 at reset: no reward is received there); they add up to the reward

    ## Version History

    * v0: initial version.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, board: str | Board = "training", weights: np.ndarray | None = None, render_mode: str | None = None) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or None, got {render_mode!r}")
        self.render_mode = render_mode
        self.board = get_board(board)
        self.model = body_path_model(self.board)
        self.mdp = self.model.mdp
        self.weights = check_weights(weights, N_FEATURES, "weights", default=DEFAULT_WEIGHTS)
        self._reward = self.mdp.features @ self.weights
        self.observation_space = spaces.Discrete(self.mdp.n_states)
        self.action_space = spaces.Discrete(len(BodyAction))
        self.state = self.mdp.start_state
        self._visited: list[int] = [self.state]
        self._end: str | None = NOT_RESET  # why step() may not run now; None while an episode runs

    def _info(self) -> dict[str, Any]:
        nxt = self.mdp.next_states[self.state]
        return {"action_mask": (nxt != self.state).astype(np.int8), "position": self.model.positions[self.state].copy()}

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        check_reset_options(options, (), type(self).__name__)
        self.state = self.mdp.start_state
        self._visited = [self.state]
        self._end = None
        info = self._info()
        info["reward_terms"] = _terms(self.weights, None)
        return self.state, info

    def step(self, action):
        check_running(self._end, type(self).__name__)
        a = discrete_action(action, self.action_space, type(self).__name__)
        self.state = int(self.mdp.next_states[self.state, a])
        self._visited.append(self.state)
        phi = self.mdp.features[self.state]
        info = self._info()
        info["reward_terms"] = _terms(self.weights, phi)
        terminated = bool(self.mdp.terminal[self.state])
        self._end = ended(terminated, False, "the goal line was passed")
        return self.state, float(self._reward[self.state]), terminated, False, info

    def render(self):
        if self.render_mode is None:
            return no_render_mode(type(self).__name__)
        path = self.model.positions[np.asarray(self._visited)]
        return render_rgb(self.board, path, None, marker=path[-1], title=f"{self.board.name}: body path, {len(path) - 1} moves")
