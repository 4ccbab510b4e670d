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

from hal_envs._contract import NOT_RESET, check_reset_options, check_running, discrete_action, ended

from ..tabular import check_weights
from .boards import get_board
from .bodypath import BodyAction, body_path_model, plan_body_path
from .features import DEFAULT_WEIGHTS, FOOTSTEP_FEATURE_NAMES, N_FEATURES
from .footstep import N_CANDIDATES, FootstepProblem, apply_footstep, candidate_features, make_problem
from .render import render_rgb
from .terrain import Board, procedural_board

__all__ = ["FootstepEnv", "BodyPathEnv", "INFEASIBLE_REWARD"]

# Reward of choosing a masked (infeasible) foothold, or of a step after which no foothold is
# feasible: the episode ends there, like a fall.
INFEASIBLE_REWARD = -10.0
# Observation bound: features are clipped to it (slopes are O(1), heights in cm <= 12 on the
# generated boards), so the Box stays finite.
OBS_HIGH = 100.0
# Upper end of the seeds drawn for procedural boards.
_MAX_BOARD_SEED = 2**31 - 1


def _terms(w: np.ndarray, phi: np.ndarray) -> dict[str, float]:
    return {name: float(v) for name, v in zip(FOOTSTEP_FEATURE_NAMES, w * phi)}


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
    state itself is in ``info``: ``feet`` (4, 3) foot ground points (legs FL, FR, HL, HR),
    ``body_pose`` (x, y, z, yaw, pitch, roll), ``leg`` (the next leg) and the candidates'
    ``candidate_positions`` (49, 3).

    ## Rewards

    ``r_k = w . phi(s'_k)`` for the chosen foothold, with ``w`` the ``weights`` argument
    (default ``features.DEFAULT_WEIGHTS``, all <= 0). Choosing a masked candidate, or reaching a
    stance from which no candidate is feasible, gives ``INFEASIBLE_REWARD`` (-10) and ends the
    episode. ``info["reward_terms"]`` holds each ``w_i * phi_i``.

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

    ``gym.make("hal/Footstep-v0", board="training", weights=None, body_path=None,
    difficulty=0.8, render_mode=None)``: ``board`` is a ``Board`` or a name of the board
    registry (:mod:`hal_envs.quadruped.boards`: ``"flat"``, ``"training"``, ``"testing"``,
    ``"procedural-<seed>"``, ``"procedural-<seed>-<difficulty>"``), or ``"procedural"`` (a new
    ``procedural_board`` of ``difficulty`` drawn from the env's ``np_random`` at every reset); ``body_path`` is an optional (P, 2) array of body
    positions (m) to follow instead of the planned one (fixed boards only). ``reset`` takes no
    options; an option key raises a ValueError.

    ## Version History

    * v0: initial version.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 4}

    def __init__(
        self,
        board: str | Board = "training",
        weights: np.ndarray | None = None,
        body_path: np.ndarray | None = None,
        difficulty: float = 0.8,
        render_mode: str | None = None,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or None, got {render_mode!r}")
        self.render_mode = render_mode
        self.weights = check_weights(weights, N_FEATURES, "weights", default=DEFAULT_WEIGHTS)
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
        if self._body_path_arg is not None:
            return make_problem(board, self._body_path_arg)
        states = plan_body_path(board, self.weights)
        return make_problem(board, body_path_model(board).path_xy(states))

    @property
    def board(self) -> Board:
        assert self.problem is not None, "call reset() first"
        return self.problem.board

    def _candidates(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return candidate_features(self.problem, self.feet, self.k)

    def _observe(self) -> tuple[np.ndarray, dict[str, Any]]:
        phi, pos, mask = self._candidates()
        self._phi, self._pos, self._mask = phi, pos, mask
        obs = np.zeros(self._obs_dim, dtype=np.float32)
        feats = np.where(mask[:, None] > 0, phi, 0.0)
        obs[: N_CANDIDATES * N_FEATURES] = np.minimum(feats.ravel(), OBS_HIGH)
        obs[N_CANDIDATES * N_FEATURES : N_CANDIDATES * N_FEATURES + N_CANDIDATES] = mask
        leg = self.problem.leg(self.k)
        obs[N_CANDIDATES * (N_FEATURES + 1) + leg] = 1.0
        obs[-1] = self.k / self.problem.n_steps
        info = {"action_mask": mask.copy(), "step": self.k, "leg": leg, "body_pose": self.problem.poses[self.k].copy(),
                "feet": self.feet.copy(), "candidate_positions": pos.copy()}
        return obs, info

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
        info["board"] = self.problem.board.name
        self._end = None
        return obs, info

    def step(self, action):
        check_running(self._end, type(self).__name__)
        a = discrete_action(action, self.action_space, type(self).__name__)
        if self._mask[a] == 0:
            obs, info = self._observe()
            info.update(infeasible_action=True, reward_terms={})
            self._end = ended(True, False, f"candidate {a} was masked (infeasible)")
            return obs, INFEASIBLE_REWARD, True, False, info
        leg = self.problem.leg(self.k)
        phi = self._phi[a]
        reward = float(self.weights @ phi)
        terms = _terms(self.weights, phi)
        pos = self._pos[a]
        self.feet = apply_footstep(self.feet, leg, pos)
        self._footsteps.append((leg, float(pos[0]), float(pos[1]), float(pos[2])))
        self.k += 1
        done = self.k >= self.problem.n_steps
        if done:
            obs = np.zeros(self._obs_dim, dtype=np.float32)
            obs[-1] = 1.0
            info = {"action_mask": np.zeros(N_CANDIDATES, dtype=np.int8), "step": self.k, "leg": -1,
                    "body_pose": self.problem.poses[self.k].copy(), "feet": self.feet.copy()}
            self._mask = info["action_mask"]
        else:
            obs, info = self._observe()
        info.update(reward_terms=terms, foothold=pos.copy(), features=phi.copy(), infeasible_action=False)
        stuck = not done and not info["action_mask"].any()
        if stuck:
            reward += INFEASIBLE_REWARD
        info["stuck"] = stuck
        self._end = ended(done or stuck, False, "no candidate is feasible" if stuck else "the end of the body path")
        return obs, reward, bool(done or stuck), False, info

    def render(self):
        if self.render_mode != "rgb_array":
            return None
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

    ``gym.make("hal/BodyPath-v0", board="training", weights=None, render_mode=None)``: ``board``
    is a ``Board`` or a name of the board registry (:mod:`hal_envs.quadruped.boards`:
    ``"flat"``, ``"training"``, ``"testing"``, ``"procedural-<seed>"``,
    ``"procedural-<seed>-<difficulty>"``). ``reset`` takes no options;
    an option key raises a ValueError.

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
        return self.state, self._info()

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
        if self.render_mode != "rgb_array":
            return None
        path = self.model.positions[np.asarray(self._visited)]
        return render_rgb(self.board, path, None, marker=path[-1], title=f"{self.board.name}: body path, {len(path) - 1} moves")
