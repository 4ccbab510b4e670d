"""The full two-level quadruped planner (paper Section 4.2.1): body path, then footsteps.

"After forming the cost function for both levels, we used value iteration to find the optimal
policy for the body path planner, and a five-step lookahead receding horizon search to find a
good set of footsteps for the footstep planner." :func:`plan_crossing` does exactly that with
one weight vector w shared by both levels (the body-path features aggregate the footstep
features), and returns a :class:`CrossingPlan` that the LittleDog controller executes.

:func:`footstep_problem` is the one way a crossing's footstep MDP is made: the planners here,
the expert, ``hal/Footstep-v0`` and ``hal/LittleDogCrossing-v0`` all take it from there, so the
same board, weights (or body path) and footholds give the same candidates and the same mask
everywhere, and :attr:`CrossingPlan.actions` are actions of both envs.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass

import numpy as np

from ..cache import per_object
from ..tabular import check_weights
from ._reference import plan_footsteps_reference
from .bodypath import body_path_model, plan_body_path, reference_body_path_model
from .features import DEFAULT_WEIGHTS, N_FEATURES
from .footstep import BEAM_WIDTH, HOME_CANDIDATE, LOOKAHEAD, FootstepPlan, FootstepProblem, make_problem, plan_footsteps
from .terrain import Board

__all__ = ["CrossingPlan", "plan_crossing", "plan_from_body_path", "footstep_problem", "plan_body_xy"]

#: Footstep problems kept per board (one per body path; each holds its candidates' caches).
PROBLEMS_PER_BOARD = 8


@per_object
def _problems(board: Board) -> OrderedDict:
    return OrderedDict()


def plan_body_xy(board: Board, weights: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The body path plan_crossing follows under w: (state ids, (T, 2) x, y in metres)."""
    w = check_weights(weights, N_FEATURES, "weights", default=DEFAULT_WEIGHTS)
    states = plan_body_path(board, w)
    return states, body_path_model(board).path_xy(states)


def footstep_problem(board: Board, weights: np.ndarray | None = None, *, body_path: np.ndarray | None = None) -> FootstepProblem:
    """The footstep MDP of a crossing of ``board``: along ``body_path`` ((P, 2) x, y in metres)
    if given, else along the body path planned under ``weights`` (:func:`plan_body_xy`, as
    :func:`plan_crossing` plans it; None: DEFAULT_WEIGHTS).

    The one constructor every planner and env uses: problems are kept per board (the last
    PROBLEMS_PER_BOARD body paths), so a plan and an env stepping it share one problem and its
    cached candidates. Raises ValueError for a malformed path or one that leaves the board.
    """
    if body_path is None:
        body_path = plan_body_xy(board, weights)[1]
    p = np.ascontiguousarray(body_path, dtype=np.float64)
    key = (p.shape, p.tobytes())
    cache = _problems(board)
    problem = cache.get(key)
    if problem is None:
        problem = make_problem(board, p)
        cache[key] = problem
        while len(cache) > PROBLEMS_PER_BOARD:
            cache.popitem(last=False)
    else:
        cache.move_to_end(key)
    return problem


@dataclass(frozen=True, eq=False)
class CrossingPlan:
    """A body path and the footsteps that follow it across one board."""

    board_name: str
    """Name of the board planned on."""
    weights: np.ndarray
    """(N_FEATURES,) the weights w both levels planned with."""
    body_states: np.ndarray
    """(T,) state ids of the body path in the board's body-path TabularMDP (empty if the path
    was given as points)."""
    body_path: np.ndarray
    """(T, 2) x, y (m) of the body path (the grid path, before the gait smooths it)."""
    poses: np.ndarray
    """(K + 1, 6) body poses x, y, z, yaw, pitch, roll (m, rad; kinematics.BodyPose order)
    before each footstep and at the end."""
    footsteps: list
    """K tuples (leg, x, y, z): the leg (kinematics.Leg index) and its ground contact point (m);
    the foot-sphere centre is FOOT_RADIUS above it."""
    features: np.ndarray
    """(K, N_FEATURES) footstep features phi of each step."""
    footstep_plan: FootstepPlan
    """The footstep planner's full record (stances, chosen candidates, rewards)."""
    problem: FootstepProblem
    """The footstep MDP the plan lives in (for advice and re-planning)."""

    @property
    def n_steps(self) -> int:
        return len(self.footsteps)

    @property
    def n_stuck(self) -> int:
        """Steps at which no candidate foothold was feasible."""
        return int(self.footstep_plan.stuck.sum())

    @property
    def reward(self) -> float:
        """Total footstep reward sum_k w . phi_k."""
        return float(self.footstep_plan.rewards.sum())

    @property
    def actions(self) -> np.ndarray:
        """The plan as actions of ``hal/LittleDogCrossing-v0`` and ``hal/Footstep-v0`` (K,):
        the candidate index of each footstep (``footstep_plan.actions``), with a step where no
        candidate was feasible (-1 there) given as ``HOME_CANDIDATE``, the foothold the plan
        puts that foot on. Step an env made with the plan's weights (or its ``body_path``) on
        the plan's board with these and it walks exactly these footholds::

            plan = plan_crossing(board, w)
            env = gym.make("hal/LittleDogCrossing-v0", board=board, weights=w)
            env.reset()
            for a in plan.actions:
                obs, r, terminated, truncated, info = env.step(a)
                if terminated or truncated:
                    break
        """
        a = np.asarray(self.footstep_plan.actions, dtype=np.int64)
        return np.where(a < 0, HOME_CANDIDATE, a)


def plan_from_body_path(
    board: Board,
    body_path: np.ndarray,
    weights: np.ndarray | None = None,
    *,
    body_states: np.ndarray | None = None,
    lookahead: int = LOOKAHEAD,
    beam: int = BEAM_WIDTH,
    reference: bool = False,
) -> CrossingPlan:
    """Footsteps along a given body path ((T, 2) points) under w (``reference``: see
    :func:`plan_crossing`)."""
    w = check_weights(weights, N_FEATURES, "weights", default=DEFAULT_WEIGHTS)
    # The reference planner gets a problem of its own (its caches are not the fast planner's).
    problem = make_problem(board, body_path) if reference else footstep_problem(board, body_path=body_path)
    plan = plan_footsteps_reference if reference else plan_footsteps
    fp = plan(problem, w, lookahead=lookahead, beam=beam)
    steps = [(int(l), float(x), float(y), float(z)) for l, (x, y, z) in zip(fp.legs, fp.footholds)]
    return CrossingPlan(
        board_name=board.name,
        weights=w,
        body_states=np.asarray([] if body_states is None else body_states, dtype=np.int64),
        body_path=np.asarray(body_path, dtype=np.float64),
        poses=problem.poses.copy(),
        footsteps=steps,
        features=fp.features,
        footstep_plan=fp,
        problem=problem,
    )


def plan_crossing(
    board: Board,
    weights: np.ndarray | None = None,
    *,
    body_reward: np.ndarray | None = None,
    lookahead: int = LOOKAHEAD,
    beam: int = BEAM_WIDTH,
    reference: bool = False,
) -> CrossingPlan:
    """Plan a crossing of ``board``: body path by value iteration on the body-path MDP under
    R = w . phi (or a given per-state ``body_reward``), then footsteps by the receding-horizon
    search under the same w. ``weights=None`` uses DEFAULT_WEIGHTS.

    ``reference=True`` plans with the implementation from before the speed-up (issue 14): the
    body-path MDP built by sampling every swing line (``build_body_path_model(...,
    reference=True)``, cached apart) and ``_reference.plan_footsteps_reference``. It gives the
    same plan, several times slower; tests and benchmarks compare against it."""
    w = check_weights(weights, N_FEATURES, "weights", default=DEFAULT_WEIGHTS)
    model = reference_body_path_model(board) if reference else body_path_model(board)
    states = plan_body_path(board, w, reward=body_reward, model=model)
    xy = model.path_xy(states)
    return plan_from_body_path(board, xy, w, body_states=states, lookahead=lookahead, beam=beam, reference=reference)
