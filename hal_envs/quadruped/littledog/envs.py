"""Gymnasium environments over the simulated LittleDog: the footstep-level crossing and raw joints.

``LittleDogCrossingEnv`` (``hal/LittleDogCrossing-v0``) is the hierarchical task of the paper's
Section 4.2: each action picks the next foothold of the crawl gait among candidates around the
swing leg's home position, and the static-gait controller executes it in physics, so a plan's
quality is judged by whether the robot actually gets across. ``LittleDogJointsEnv``
(``hal/LittleDogJoints-v0``) exposes the same robot and boards at the joint level (12 position
targets) for end-to-end RL baselines. The shared base owns boards, reset, rendering and the fall
test; each env fills in its spaces, ``_observe`` and ``step``. Task logic only: the physics lives
in ``model``, the gait in ``controller``.
"""

from __future__ import annotations

import math
from typing import Any, Optional, Union

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces

from hal_envs._contract import NOT_RESET, box_action, check_reset_options, check_running, discrete_action, ended, no_render_mode
from hal_envs._gl import render_error
from hal_envs.quadruped import kinematics as K
from hal_envs.quadruped.boards import get_board
from hal_envs.quadruped.features import DEFAULT_WEIGHTS, N_FEATURES
from hal_envs.quadruped.footstep import (
    CANDIDATE_OFFSETS,
    HOME_CANDIDATE,
    N_CANDIDATES,
    FootstepProblem,
    apply_footstep,
    candidate_features,
)
from hal_envs.quadruped.planner import footstep_problem
from hal_envs.tabular import check_weights

from .controller import FALL_TILT, CrawlController, Footstep, GaitParams, fall_reason, nominal_footsteps
from .model import BoardLike, LittleDogSim
from .render import LittleDogRenderer

__all__ = ["LittleDogCrossingEnv", "LittleDogJointsEnv", "CANDIDATE_OFFSETS", "HOME_CANDIDATE", "resolve_board"]

#: The home candidate (offset 0): the name the first release used.
NOMINAL_CANDIDATE = HOME_CANDIDATE

STEP_TIME_LIMIT = 6.0  # Crossing: simulated s one footstep may take before the episode is truncated
HEIGHT_SCAN = np.arange(-2, 3) * 0.05  # 5 x 5 scan at 5 cm around the trunk (Joints observation)
FALL_PENALTY = 1.0  # Crossing: reward lost on a fall (about 1 m of progress)
TIME_COST = 0.01  # Crossing: reward per simulated second (prefers faster crossings)
JOINTS_FALL_PENALTY = 10.0  # Joints: reward lost on a fall
CTRL_COST_WEIGHT = 0.05  # Joints: weight of the squared deviation of the action from the stance
OBS_BOUND = 1000.0  # observations are clipped to +-OBS_BOUND (finite Box bounds)
MAX_JOINT_SPEED = 100.0  # rad/s: beyond this the simulation counts as blown up
JOINT_NOISE = 0.02  # rad: uniform noise on the initial joint angles of the Joints env
# The module constants above are the defaults of the envs' keyword arguments (fall_penalty,
# time_cost, ctrl_cost_weight, reset_noise_scale, step_time_limit); FALL_TILT (controller) too.


_BAD_STATE_WARNINGS = (mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL, mujoco.mjtWarning.mjWARN_BADQACC)


def _finite(value: Any) -> bool:
    return not isinstance(value, bool) and isinstance(value, (int, float, np.integer, np.floating)) and math.isfinite(value)


def _number(value: Any, name: str, *, low: float = -math.inf, what: str = "a finite number") -> float:
    if not _finite(value) or value < low:
        raise ValueError(f"{name} must be {what}, got {value!r}")
    return float(value)


_FOOTSTEP_TIMES: dict = {}


def nominal_footstep_time(gait: GaitParams) -> float:
    """Mean simulated seconds per footstep of ``gait``'s nominal crawl on the flat board.

    Measured once per gait (8 footsteps in physics, about 0.1 s of wall time) and cached: the
    Crossing env's ``render_fps`` in ``rgb_array`` mode is its inverse, because an action there
    is a whole footstep (one frame per footstep under RecordVideo).
    """
    if gait not in _FOOTSTEP_TIMES:
        board = get_board("flat")
        sim = LittleDogSim(board)
        ctrl = CrawlController(sim, nominal_footsteps(board)[:8], gait)
        while ctrl.footsteps_done < 8 and sim.time < 60.0 and not ctrl.fallen:
            ctrl.tick()
        _FOOTSTEP_TIMES[gait] = sim.time / max(ctrl.footsteps_done, 1)
    return _FOOTSTEP_TIMES[gait]


def resolve_board(board: Union[str, BoardLike]) -> BoardLike:
    """A ``Board`` from a name of the board registry (:mod:`hal_envs.quadruped.boards`), or a
    board passed through."""
    return get_board(board)


class _LittleDogBase(gym.Env):
    """Shared plumbing: board, simulator, reset with ``options={"board": ...}``, rendering."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, board: Union[str, BoardLike] = "flat", render_mode: Optional[str] = None,
                 width: int = 320, height: int = 240, fall_tilt: float = FALL_TILT):
        if not _finite(fall_tilt) or not 0.0 < fall_tilt < math.pi:
            raise ValueError(f"fall_tilt must be an angle in (0, pi) rad, got {fall_tilt!r}")
        self.fall_tilt = float(fall_tilt)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or None, got {render_mode!r}")
        self.render_mode = render_mode
        self.board = resolve_board(board)
        self.sim = LittleDogSim(self.board)
        self._renderer: Optional[LittleDogRenderer] = None
        self._size = (int(width), int(height))
        self._end: Optional[str] = NOT_RESET  # why step() may not run now; None while an episode runs

    def _reset_sim(self, options: Optional[dict]) -> None:
        options = check_reset_options(options, ("board",), type(self).__name__)
        self._end = None
        if "board" in options:
            self.board = resolve_board(options["board"])
            rebuilt = self.sim.set_board(self.board)
            if self._renderer is not None and not rebuilt:
                self._renderer.upload_heightfield()
        self.sim.reset()

    def render(self) -> Optional[np.ndarray]:
        if self.render_mode is None:
            return no_render_mode(type(self).__name__)
        try:
            if self._renderer is None:
                self._renderer = LittleDogRenderer(self.sim, *self._size)
            return self._renderer.render()
        except Exception as exc:  # noqa: BLE001 - every failure here is the GL backend's
            # MuJoCo's own messages ("an OpenGL platform library has not been loaded", PyOpenGL's
            # NullFunctionError for a missing OSMesa) do not say that MUJOCO_GL picks the backend.
            raise render_error(exc) from exc

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def _clearance(self) -> float:
        x, y, z = self.sim.data.qpos[:3].tolist()
        return z - self.sim.ground_height(x, y)


class LittleDogCrossingEnv(_LittleDogBase):
    """Cross a terrain board by choosing footholds for LittleDog's crawl gait: the HAL task in physics.

    ## Description
    The footstep level of Kolter, Abbeel and Ng (NIPS 2007), Section 4.2, executed in MuJoCo:
    the footstep MDP of ``hal/Footstep-v0`` (one definition, ``planner.footstep_problem``)
    with the crawl-gait controller carrying out each chosen foothold. At reset the body path is
    planned under ``weights`` on the body-path MDP (or taken from ``body_path``), exactly as
    ``plan_crossing`` and ``hal/Footstep-v0`` plan it; the legs move in the fixed crawl order
    HR, FR, HL, FL, and at step k the agent picks where the swinging leg lands among the
    ``N_CANDIDATES`` = 49 candidates of ``footstep.candidate_features(problem, feet, k)``, with
    ``feet`` the footholds commanded so far. So the same actions give the same candidates, the
    same mask and the same features here and in ``hal/Footstep-v0``; physics decides whether
    the robot gets across.

    A planner's crossing is a sequence of actions: ``plan_crossing(board, w).actions``
    (``CrossingPlan.actions``, the candidate indices of ``footstep_plan.actions``) stepped in
    ``gym.make("hal/LittleDogCrossing-v0", board=board, weights=w)`` walks exactly the plan's
    footholds and gives the crossing ``littledog.run_plan(board, plan)`` gives (the same
    touchdowns, outcome and crossing time; ``tests/test_littledog.py``). The expert's plan runs
    the same way with ``body_path=expert_crossing(board).body_path``. The Table 1 harness
    (``hal quadruped table1``) runs every crossing so.

    ## Action Space
    ``Discrete(49)``: candidate index i is the offset ``footstep.CANDIDATE_OFFSETS[i]`` (m) from
    the leg's aimed home position; ``HOME_CANDIDATE`` (24) is the home position itself.
    ``info["action_mask"]`` (np.int8, 1 = feasible) is ``hal/Footstep-v0``'s mask: off the
    board, leg-terrain collision, or a stance on which the static gait cannot stand
    (``footstep.stance_feasibility``). A masked action is executed anyway (physics judges it)
    and flagged in ``info["infeasible_action"]``; when no candidate is feasible
    (``info["stuck"]``) the planners put the foot at ``HOME_CANDIDATE``. A chosen candidate on a
    terrain edge (the 1 cm slope between two levels) is put down on the nearest flat vertex
    within 2 cm at its height, where there is one (``gait.refine_edge_footholds``;
    ``info["refined_footholds"]``). Anything but an integer
    in 0..48 (a Python or NumPy int, or a 0-d integer array) raises a ValueError naming the
    action space: ``1.7``, ``True``, ``'1'``.

    ## Observation Space
    ``Box(-1000, 1000, (71,), float32)``: goal distance ``goal_x - x``, trunk y, trunk height above
    the terrain, roll, pitch, yaw (6); the four foot positions relative to the trunk centre in the
    world frame (12); one-hot of the next leg (4); terrain height at every candidate minus the
    height at the home candidate (49). After the last footstep of the body path the last 53
    entries are 0.

    ## Rewards
    ``reward = (x_after - x_before) - time_cost * dt - fall_penalty * fell`` with x the trunk
    centre and dt the simulated seconds of the step (defaults ``TIME_COST = 0.01``,
    ``FALL_PENALTY = 1``). The terms are in ``info["reward_progress"]``, ``info["reward_time"]``,
    ``info["reward_fall"]``; the learned reward of the step under ``weights``, w . phi of the
    chosen foothold, is ``info["reward_weights"]`` (``phi`` is ``info["features"]``, so
    ``hal_learn.LearnedRewardWrapper(env, reward, features=info_features())`` trains on it).

    ## Starting State
    The nominal stance at the board's start (``board.start_x``, y = 0) facing +x, feet on the
    terrain at their home positions (``problem.initial_feet``). Deterministic.

    ## Episode End
    Terminated when the trunk centre passes ``board.goal_x`` (``info["success"]``), on a fall
    (trunk tilt above ``fall_tilt`` (0.6 rad), the trunk touching the terrain, or the trunk
    centre less than 5 cm above the mean foot centre: legs collapsed; nominal 13 cm), or at the
    end of the body path: after its last footstep the robot settles (as ``run_plan`` lets it)
    and the episode ends there, crossed or not. Truncated when the simulated time exceeds
    ``time_limit``, a single footstep takes more than ``step_time_limit``, or by the
    registry's ``max_episode_steps`` (400 footsteps; a crossing takes 90-130). Once the
    episode has terminated or the env has truncated it, ``step`` raises
    ``gymnasium.error.ResetNeeded`` until ``reset``; so does a ``step`` before the first
    ``reset`` (on the raw class too).

    ## Arguments
    ```python
    gym.make("hal/LittleDogCrossing-v0", board="training", weights=None, body_path=None,
             time_limit=None, gait=GaitParams(), fall_penalty=1.0, time_cost=0.01,
             fall_tilt=0.6, step_time_limit=6.0, render_mode=None, width=320, height=240)
    ```

    | Parameter | Type | Default | Description |
    |---|---|---|---|
    | `board` | **str or Board** | `"training"` | A ``Board`` or a name of the board registry (``hal_envs.quadruped.boards``: "flat", "training", "testing", "procedural-<seed>", "procedural-<seed>-<difficulty>") |
    | `weights` | **array or None** | `None` | (40,) w of R = w . phi: plans the body path (as ``plan_crossing`` does) and prices ``info["reward_weights"]``; None: ``features.DEFAULT_WEIGHTS`` |
    | `body_path` | **array or None** | `None` | (P, 2) body positions (m) to follow on this board instead of the path planned under ``weights`` (e.g. ``expert_crossing(board).body_path``) |
    | `time_limit` | **float or None** | `None` | Simulated seconds of an episode at most (finite, > 0); None: ``run_plan``'s limit, 2 s per footstep of the body path plus 10 s |
    | `gait` | **GaitParams** | `GaitParams()` | Timings of the crawl-gait controller (``GaitParams.profile(name)`` for a named one) |
    | `fall_penalty` | **float** | `1.0` | Reward lost on a fall (``FALL_PENALTY``; about 1 m of progress) |
    | `time_cost` | **float** | `0.01` | Reward lost per simulated second (``TIME_COST``; prefers faster crossings) |
    | `fall_tilt` | **float** | `0.6` | Trunk tilt (rad) that counts as a fall (``controller.FALL_TILT``; past it a static gait cannot recover) |
    | `step_time_limit` | **float** | `6.0` | Simulated seconds one footstep may take before the episode is truncated (``STEP_TIME_LIMIT``) |
    | `render_mode` | **str or None** | `None` | ``"rgb_array"``: a frame of the robot from a camera following the trunk |
    | `width` | **int** | `320` | Width of rendered frames (px) |
    | `height` | **int** | `240` | Height of rendered frames (px) |

    ``reset(options={"board": ..., "body_path": ...})`` swaps the board (its body path then
    comes from ``weights`` unless ``body_path`` is given too) or the body path; any other
    option key raises a ValueError. An action is a whole footstep (0.3-1.5 s of simulation),
    so under ``gymnasium.wrappers.RecordVideo`` a video holds one frame per footstep, and
    ``metadata["render_fps"]`` is the gait's nominal footstep rate (one over the mean footstep
    time of its crawl on the flat board, measured once per gait): such a video plays at about
    real time, exactly so only where every footstep takes the nominal time. For a video in
    real time at a fixed frame rate use ``hal quadruped video``. Without a display, rendering
    uses EGL unless ``MUJOCO_GL`` says otherwise (``hal_envs._gl``); a failing render names
    ``MUJOCO_GL``.

    ## Information
    ``reset`` and ``step`` return the same keys; the step's own terms are None / 0.0 / False at reset.

    - ``step``: footsteps chosen so far (k)
    - ``leg``: the leg that swings next (``Leg``: 0 FL, 1 FR, 2 HL, 3 HR; -1 after the body path's last footstep)
    - ``next_leg``: the same as ``leg`` (the first release's name)
    - ``feet``: (4, 3) the footholds commanded so far (rows FL, FR, HL, HR)
    - ``body_pose``: (6,) the planned trunk pose x, y, z, yaw, pitch, roll before step k
    - ``action_mask``: (49,) np.int8, 1 for the feasible candidates of the next footstep (``hal/Footstep-v0``'s mask; zeros at the end)
    - ``candidate_positions``: (49, 3) ground points of the next footstep's candidates (zeros at the end)
    - ``candidate_features``: (49, 40) phi of the next footstep's candidates (zeros at the end)
    - ``stuck``: True when no candidate of the next footstep is feasible
    - ``foothold``: (3,) the foothold this step chose (None at reset)
    - ``features``: (40,) phi of the foothold this step chose (None at reset)
    - ``reward_weights``: w . phi of the foothold this step chose under ``weights`` (None at reset)
    - ``infeasible_action``: True if this step's candidate was masked (it is executed anyway)
    - ``reward_progress``: this step's forward progress of the trunk (m)
    - ``reward_time``: ``-time_cost * dt`` of this step
    - ``reward_fall``: ``-fall_penalty`` if this step fell, else 0.0; the three terms add up to the reward
    - ``sim_time``: simulated seconds since reset
    - ``footsteps``: touchdowns completed so far
    - ``falls``: 1 once the robot has fallen, else 0
    - ``fall_reason``: why it fell ("" if it has not)
    - ``slips``: stance feet that slid from their touchdown point so far
    - ``missed_touchdowns``: swings that found no ground within the search depth so far
    - ``refined_footholds``: chosen footholds on a terrain edge that the controller put down on
      the nearest flat vertex within 2 cm at their height so far (``GaitParams.refine_edge_footholds``;
      ``foothold`` stays the chosen candidate)
    - ``success``: True once the trunk has passed the goal line
    - ``crossing_time``: simulated seconds at which the trunk passed the goal line (None until then)

    ## Version History
    * v0: initial version. Issue 11: the candidates, mask and body path of ``hal/Footstep-v0``
      (before: a grid around a reference trunk of its own), ``weights``, ``body_path`` and the
      candidates' features in ``info``. Issue 11 point 5: the default gait puts a chosen
      foothold on a terrain edge down on flat ground nearby (``info["refined_footholds"]``).
    """

    # About one footstep a second; with a render mode, the gait's measured rate (see Arguments).
    metadata = {"render_modes": ["rgb_array"], "render_fps": 1.0}

    def __init__(self, board: Union[str, BoardLike] = "training", weights: Optional[np.ndarray] = None,
                 body_path: Optional[np.ndarray] = None, time_limit: Optional[float] = None,
                 gait: GaitParams = GaitParams(), fall_penalty: float = FALL_PENALTY, time_cost: float = TIME_COST,
                 fall_tilt: float = FALL_TILT, step_time_limit: float = STEP_TIME_LIMIT,
                 render_mode: Optional[str] = None, width: int = 320, height: int = 240):
        if time_limit is not None and (not _finite(time_limit) or time_limit <= 0):
            raise ValueError(f"time_limit must be a finite number of seconds > 0 or None, got {time_limit!r}")
        if not isinstance(gait, GaitParams):
            raise ValueError(f"gait must be a GaitParams, got {type(gait).__name__}")
        self.fall_penalty = _number(fall_penalty, "fall_penalty")
        self.time_cost = _number(time_cost, "time_cost")
        self.step_time_limit = _number(step_time_limit, "step_time_limit", low=1e-9, what="a finite number of seconds > 0")
        super().__init__(board, render_mode, width, height, fall_tilt)
        self.weights = check_weights(weights, N_FEATURES, "weights", default=DEFAULT_WEIGHTS)
        self.time_limit = None if time_limit is None else float(time_limit)
        self.gait = gait
        if render_mode is not None:
            # One frame per action, and an action is a footstep: play at the nominal footstep rate
            # (measured in physics, so only when frames are asked for).
            self.metadata = {**self.metadata, "render_fps": 1.0 / nominal_footstep_time(gait)}
        self._body_path = None if body_path is None else np.asarray(body_path, dtype=np.float64)
        if self._body_path is not None:  # checked now (shape, finite, on the board), not at the first reset
            footstep_problem(self.board, self.weights, body_path=self._body_path)
        self.action_space = spaces.Discrete(N_CANDIDATES)
        self.observation_space = spaces.Box(-OBS_BOUND, OBS_BOUND, shape=(6 + 12 + 4 + N_CANDIDATES,), dtype=np.float32)
        self.controller: Optional[CrawlController] = None
        self.problem: Optional[FootstepProblem] = None
        self._k = 0
        self._limit = math.inf

    # --- the footstep MDP ----------------------------------------------------------------------
    @property
    def next_leg(self) -> int:
        """The leg that swings at the next step (-1 after the body path's last footstep)."""
        return int(self.problem.leg(self._k)) if self._k < self.problem.n_steps else -1

    def _update_candidates(self) -> None:
        if self._k < self.problem.n_steps:
            self._phi, self._pos, self._mask = candidate_features(self.problem, self._feet, self._k)
        else:
            self._phi = np.zeros((N_CANDIDATES, N_FEATURES))
            self._pos = np.zeros((N_CANDIDATES, 3))
            self._mask = np.zeros(N_CANDIDATES, dtype=np.int8)

    def candidates(self) -> np.ndarray:
        """World ground points (N_CANDIDATES, 3) of the next step's candidate footholds."""
        return self._pos.copy()

    def action_mask(self) -> np.ndarray:
        """The next step's feasible candidates as int8 (1 = feasible), ``hal/Footstep-v0``'s mask."""
        return self._mask.copy()

    # --- gym API -------------------------------------------------------------------------------
    def _observe(self) -> np.ndarray:
        sim = self.sim
        pos = sim.data.qpos[:3]
        roll, pitch, yaw = sim.body_rpy()
        feet = sim.foot_positions() - pos
        onehot = np.zeros(4)
        rel = np.zeros(N_CANDIDATES)
        if self.next_leg >= 0:
            onehot[self.next_leg] = 1.0
            rel = self._pos[:, 2] - self._pos[HOME_CANDIDATE, 2]
        obs = np.concatenate([[self.board.goal_x - pos[0], pos[1], self._clearance(), roll, pitch, yaw], feet.ravel(), onehot, rel])
        return np.clip(np.nan_to_num(obs, nan=0.0), -OBS_BOUND, OBS_BOUND).astype(np.float32)

    def _info(self) -> dict[str, Any]:
        ev = self.controller.events
        return {
            "step": self._k,
            "leg": self.next_leg,
            "next_leg": self.next_leg,
            "feet": self._feet.copy(),
            "body_pose": self.problem.poses[min(self._k, self.problem.n_steps)].copy(),
            "action_mask": self._mask.copy(),
            "candidate_positions": self._pos.copy(),
            "candidate_features": self._phi.copy(),
            "stuck": bool(self.next_leg >= 0 and not self._mask.any()),
            "foothold": None,
            "features": None,
            "reward_weights": None,
            "infeasible_action": False,
            "reward_progress": 0.0,
            "reward_time": 0.0,
            "reward_fall": 0.0,
            "sim_time": self.sim.time,
            "footsteps": self.controller.footsteps_done,
            "falls": ev.falls,
            "fall_reason": ev.fall_reason,
            "slips": ev.slips,
            "missed_touchdowns": ev.missed_touchdowns,
            "refined_footholds": ev.refined_footholds,
            "success": bool(math.isfinite(self._crossing_time)),
            "crossing_time": self._crossing_time if math.isfinite(self._crossing_time) else None,
        }

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
        super().reset(seed=seed)
        options = check_reset_options(options, ("board", "body_path"), type(self).__name__)
        board = resolve_board(options["board"]) if "board" in options else self.board
        body = None if "board" in options else self._body_path  # a body path belongs to its board
        if options.get("body_path") is not None:
            body = np.asarray(options["body_path"], dtype=np.float64)
        # The footstep MDP first: a bad body path raises before the episode state changes.
        self.problem = footstep_problem(board, self.weights, body_path=body)
        self._body_path = body
        self._reset_sim({"board": board} if "board" in options else None)
        self._limit = self.time_limit if self.time_limit is not None else 2.0 * self.problem.n_steps + 10.0
        self.controller = CrawlController(self.sim, (), self.gait)
        self.controller.fall_tilt = self.fall_tilt
        self._k = 0
        self._feet = self.problem.initial_feet.copy()
        self._crossing_time = math.nan
        self._update_candidates()
        return self._observe(), self._info()

    def step(self, action):
        check_running(self._end, type(self).__name__)
        a = discrete_action(action, self.action_space, type(self).__name__)
        problem, k = self.problem, self._k
        if k >= problem.n_steps:  # pragma: no cover - the episode ends with the path's last footstep
            raise RuntimeError("no footstep left on the body path")
        leg = problem.leg(k)
        infeasible = not bool(self._mask[a])
        target, phi = self._pos[a].copy(), self._phi[a].copy()
        sim, ctrl = self.sim, self.controller
        x0, t0 = float(sim.data.qpos[0]), sim.time
        done_before = ctrl.footsteps_done
        # The plan's trunk pose of this step is the controller's reference, as run_plan passes it.
        pose = problem.poses[k]
        ctrl.push([Footstep(leg, float(target[0]), float(target[1]), float(target[2]), float(pose[0]), float(pose[1]))])
        last = k + 1 >= problem.n_steps
        terminated = truncated = False
        why = ""
        settled_since = None
        # run_plan's loop, one footstep at a time: stop at a fall, at the goal line, at the
        # touchdown (the next action's turn) or, after the last footstep, once the trunk has
        # settled for 0.5 s (the end of the body path); the time limit truncates.
        while True:
            if sim.time >= self._limit:
                truncated, why = True, "time limit"
                break
            ctrl.tick()
            if ctrl.fallen:
                terminated, why = True, "fell"
                break
            if sim.data.qpos[0] > self.board.goal_x:
                self._crossing_time = sim.time
                terminated, why = True, "the goal line was passed"
                break
            if not last and ctrl.footsteps_done > done_before:
                break
            if not last and sim.time - t0 > self.step_time_limit:
                truncated, why = True, "step time limit"
                break
            if last and ctrl.idle:
                settled_since = sim.time if settled_since is None else settled_since
                if sim.time - settled_since > 0.5:
                    terminated, why = True, "the end of the body path (short of the goal line)"
                    break
        self._feet = apply_footstep(self._feet, leg, target)
        self._k += 1
        self._update_candidates()
        dt = sim.time - t0
        progress = float(np.nan_to_num(sim.data.qpos[0] - x0))
        r_fall = -self.fall_penalty if ctrl.fallen else 0.0
        reward = progress - self.time_cost * dt + r_fall
        info = self._info()
        info.update(foothold=target, features=phi, reward_weights=float(self.weights @ phi), infeasible_action=infeasible,
                    reward_progress=progress, reward_time=-self.time_cost * dt, reward_fall=r_fall)
        self._end = ended(terminated, truncated, why)
        return self._observe(), float(reward), terminated, truncated, info


class LittleDogJointsEnv(_LittleDogBase):
    """Drive LittleDog's 12 joint position targets directly across a terrain board.

    ## Description
    The same robot and boards as ``hal/LittleDogCrossing-v0`` at the joint level, for end-to-end
    RL baselines. Each step holds the action's joint targets for ``frame_skip`` physics steps
    (default 5 x 4 ms = 20 ms). ``littledog.joints_expert.JointsExpert(env)`` is a policy of this
    env: the crawl gait, one controller tick per step (the expert of the Minari dataset
    ``hal_learn.datasets.export_expert("hal/LittleDogJoints-v0")``).

    ## Action Space
    ``Box(-1, 1, (12,), float32)``: joint targets in the order FL, FR, HL, HR x (hip roll,
    hip pitch, knee), mapped linearly from [-1, 1] onto each joint's range
    (``kinematics.JOINT_LIMITS``). ``LittleDogJointsEnv.stance_action()`` is the nominal stance,
    ``action_of(q)`` the action for joint targets ``q``.
    Finite values outside [-1, 1] are clipped to it (the joint ranges are the robot's limits);
    NaN, +-inf, any shape but ``(12,)`` (``(12, 1)`` and ``(3, 4)`` included), ``None`` and
    strings raise a ValueError naming the action space.

    ## Observation Space
    ``Box(-1000, 1000, (64,), float32)`` (clipped): joint angles (12) and velocities (12); trunk height above
    the terrain (1); trunk orientation quaternion w, x, y, z (4); trunk linear velocity (3, world
    frame) and angular velocity (3, body frame); foot contacts as 0/1 (4); a 5 x 5 height scan at
    5 cm spacing around the trunk centre, relative to the terrain under it (25).

    ## Rewards
    ``reward = forward_reward_weight * (x_after - x_before) / dt
    - ctrl_cost_weight * sum((a - a_stance)^2) - fall_penalty * fell``, by default with
    ``forward_reward_weight = 1``, ``ctrl_cost_weight = 0.05`` and ``fall_penalty = 10``; the
    terms are ``info["reward_forward"]``, ``info["reward_ctrl"]`` and ``info["reward_fall"]``.

    ## Starting State
    The nominal stance at ``board.start_x`` with joint angles perturbed by uniform noise of
    +-``reset_noise_scale`` (0.02 rad) drawn from ``self.np_random``.

    ## Episode End
    Terminated on a fall (as in the Crossing env: tilt > ``fall_tilt`` (0.6 rad), trunk-terrain
    contact, trunk centre less than 5 cm above the mean foot centre) or when the trunk passes
    ``board.goal_x`` (``info["success"]``). Truncated on a numerical blow-up (NaN state,
    MuJoCo's bad-acceleration warning, or a joint speed above 100 rad/s) with
    ``info["numerical_instability"] = True``; the observation is then the last finite one.
    Time limits come from ``max_episode_steps`` (registry default 1000 steps = 20 s). Once the
    episode has terminated or the env has truncated it (a numerical blow-up included: MuJoCo
    has reset its state by then), ``step`` raises ``gymnasium.error.ResetNeeded`` until
    ``reset``; so does a ``step`` before the first ``reset`` (on the raw class too).

    ## Arguments
    ```python
    gym.make("hal/LittleDogJoints-v0", board="flat", frame_skip=5, forward_reward_weight=1.0,
             ctrl_cost_weight=0.05, fall_penalty=10.0, fall_tilt=0.6, reset_noise_scale=0.02,
             render_mode=None, width=320, height=240)
    ```

    | Parameter | Type | Default | Description |
    |---|---|---|---|
    | `board` | **str or Board** | `"flat"` | A ``Board`` or a name of the board registry (``hal_envs.quadruped.boards``: "flat", "training", "testing", "procedural-<seed>", "procedural-<seed>-<difficulty>") |
    | `frame_skip` | **int** | `5` | Physics steps of 4 ms per env step: dt = 20 ms by default |
    | `forward_reward_weight` | **float** | `1.0` | Weight of the forward speed in the reward |
    | `ctrl_cost_weight` | **float** | `0.05` | Weight of the squared deviation of the action from the stance (``CTRL_COST_WEIGHT``) |
    | `fall_penalty` | **float** | `10.0` | Reward lost on a fall (``JOINTS_FALL_PENALTY``) |
    | `fall_tilt` | **float** | `0.6` | Trunk tilt (rad) that counts as a fall (``controller.FALL_TILT``) |
    | `reset_noise_scale` | **float** | `0.02` | Half-width (rad) of the uniform noise on the initial joint angles (``JOINT_NOISE``) |
    | `render_mode` | **str or None** | `None` | ``"rgb_array"``: a frame of the robot from a camera following the trunk |
    | `width` | **int** | `320` | Width of rendered frames (px) |
    | `height` | **int** | `240` | Height of rendered frames (px) |

    ``reset(options={"board": ...})`` swaps the board; any other option key raises a
    ValueError. ``metadata["render_fps"]`` is 1 / dt (50 by default), so a
    ``gymnasium.wrappers.RecordVideo`` video plays in real time. Without a display, rendering
    uses EGL unless ``MUJOCO_GL`` says otherwise (``hal_envs._gl``); a failing render names
    ``MUJOCO_GL``.

    ## Information
    ``reset`` and ``step`` return the same keys; the step's own terms are 0.0 / False / "" at reset.

    - ``sim_time``: simulated seconds since reset
    - ``success``: True when this step passed the goal line without a fall
    - ``numerical_instability``: True when this step blew up numerically (the env truncated the episode)
    - ``fall_reason``: why this step counts as a fall ("" if it does not)
    - ``reward_forward``: ``forward_reward_weight`` times the trunk's forward speed over the step (m/s)
    - ``reward_ctrl``: ``-ctrl_cost_weight * sum((a - a_stance)^2)``
    - ``reward_fall``: ``-fall_penalty`` if this step fell, else 0.0; the three terms add up to the reward

    ## Version History
    * v0: initial version.
    """

    def __init__(self, board: Union[str, BoardLike] = "flat", frame_skip: int = 5,
                 forward_reward_weight: float = 1.0, ctrl_cost_weight: float = CTRL_COST_WEIGHT,
                 fall_penalty: float = JOINTS_FALL_PENALTY, fall_tilt: float = FALL_TILT,
                 reset_noise_scale: float = JOINT_NOISE,
                 render_mode: Optional[str] = None, width: int = 320, height: int = 240):
        if isinstance(frame_skip, bool) or not isinstance(frame_skip, (int, np.integer)) or frame_skip < 1:
            raise ValueError(f"frame_skip must be an integer >= 1, got {frame_skip!r}")
        self.forward_reward_weight = _number(forward_reward_weight, "forward_reward_weight")
        self.ctrl_cost_weight = _number(ctrl_cost_weight, "ctrl_cost_weight")
        self.fall_penalty = _number(fall_penalty, "fall_penalty")
        self.reset_noise_scale = _number(reset_noise_scale, "reset_noise_scale", low=0.0, what="a finite number >= 0")
        super().__init__(board, render_mode, width, height, fall_tilt)
        self.frame_skip = int(frame_skip)
        # Gymnasium's MuJoCo convention (Ant-v5): one frame per step, render_fps = 1 / dt.
        fps = 1.0 / self.dt
        self.metadata = {**self.metadata, "render_fps": int(round(fps)) if abs(fps - round(fps)) < 1e-9 else fps}
        lim = K.JOINT_LIMITS.reshape(12, 2)
        self._lo, self._hi = lim[:, 0].copy(), lim[:, 1].copy()
        self.action_space = spaces.Box(-1.0, 1.0, shape=(12,), dtype=np.float32)
        n_obs = 12 + 12 + 1 + 4 + 3 + 3 + 4 + HEIGHT_SCAN.size ** 2
        self.observation_space = spaces.Box(-OBS_BOUND, OBS_BOUND, shape=(n_obs,), dtype=np.float32)
        self._a_stance = self.stance_action()
        self._last_obs = np.zeros(n_obs, dtype=np.float32)
        self._bad_acc = 0

    @property
    def dt(self) -> float:
        """Simulated seconds per env step: ``frame_skip`` physics steps."""
        return self.frame_skip * float(self.sim.model.opt.timestep)

    def _warning_count(self) -> int:
        w = self.sim.data.warning
        return int(sum(w[k].number for k in _BAD_STATE_WARNINGS))

    def action_of(self, q: np.ndarray) -> np.ndarray:
        """The normalised action (12,) float32 whose joint targets are ``q`` (12,) rad: the
        inverse of ``step``'s mapping, not clipped (targets outside a joint's range leave [-1, 1])."""
        return (2.0 * (q - self._lo) / (self._hi - self._lo) - 1.0).astype(np.float32)

    def stance_action(self) -> np.ndarray:
        """The normalised action that holds the nominal stance."""
        return self.action_of(np.concatenate([K.inverse_kinematics(leg, K.HOME_FOOT_POSITIONS[leg]) for leg in K.LEGS]))

    def _observe(self) -> np.ndarray:
        sim, d = self.sim, self.sim.data
        x, y, _ = d.qpos[:3]
        gx, gy = np.meshgrid(x + HEIGHT_SCAN, y + HEIGHT_SCAN, indexing="ij")
        scan = K.terrain_height(self.board, gx.ravel(), gy.ravel()) - sim.ground_height(float(x), float(y))
        contacts = (sim.foot_forces() > 0.1).astype(float)
        obs = np.concatenate([
            sim.joint_angles(), sim.joint_velocities(), [self._clearance()], d.qpos[3:7],
            d.qvel[0:3], d.qvel[3:6], contacts, scan,
        ])
        return np.clip(obs, -OBS_BOUND, OBS_BOUND).astype(np.float32)

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
        super().reset(seed=seed)
        self._reset_sim(options)
        d = self.sim.data
        noise = self.np_random.uniform(-self.reset_noise_scale, self.reset_noise_scale, size=12)
        d.qpos[self.sim.idx.joint_qpos] += noise
        mujoco.mj_forward(self.sim.model, d)
        self._bad_acc = self._warning_count()
        self._last_obs = self._observe()
        return self._last_obs.copy(), {"sim_time": self.sim.time, "success": False, "numerical_instability": False,
                                       "fall_reason": "", "reward_forward": 0.0, "reward_ctrl": 0.0, "reward_fall": 0.0}

    def step(self, action):
        check_running(self._end, type(self).__name__)
        a = box_action(action, self.action_space, type(self).__name__)
        sim, d = self.sim, self.sim.data
        d.ctrl[:] = self._lo + (a + 1.0) * 0.5 * (self._hi - self._lo)
        x0, t0 = float(d.qpos[0]), sim.time
        for _ in range(self.frame_skip):
            mujoco.mj_step(sim.model, d)
        dt = self.frame_skip * sim.model.opt.timestep
        warnings_now = self._warning_count()
        # MuJoCo resets the state (and its clock) when it meets a NaN or huge value; the warning
        # counters are reset with it, so the clock running backwards is the reliable sign.
        expected = t0 + self.frame_skip * sim.model.opt.timestep
        bad = warnings_now > self._bad_acc or sim.time < expected - 1e-9
        self._bad_acc = warnings_now
        unstable = bad or not (np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel)))
        unstable = unstable or float(np.max(np.abs(d.qvel[6:]))) > MAX_JOINT_SPEED
        info: dict[str, Any] = {"sim_time": sim.time, "numerical_instability": bool(unstable), "success": False}
        if unstable:
            info.update(reward_forward=0.0, reward_ctrl=0.0, reward_fall=0.0, fall_reason="")
            # MuJoCo has reset its state: going on would step from there with no flag.
            self._end = ended(False, True, "numerical_instability")
            return self._last_obs.copy(), 0.0, False, True, info
        reason = fall_reason(sim, self.fall_tilt)
        fell = bool(reason)
        success = (not fell) and d.qpos[0] > self.board.goal_x
        forward = self.forward_reward_weight * (float(d.qpos[0]) - x0) / dt
        ctrl_cost = self.ctrl_cost_weight * float(np.sum((a - self._a_stance) ** 2))
        r_fall = -self.fall_penalty if fell else 0.0
        reward = forward - ctrl_cost + r_fall
        obs = self._observe()
        self._last_obs = obs
        info.update(reward_forward=forward, reward_ctrl=-ctrl_cost, reward_fall=r_fall, fall_reason=reason, success=bool(success))
        self._end = ended(fell or success, False, f"fell ({reason})" if fell else "the goal line was passed")
        return obs, float(reward), bool(fell or success), False, info
