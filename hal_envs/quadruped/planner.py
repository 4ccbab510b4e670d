"""The full two-level quadruped planner (paper Section 4.2.1): body path, then footsteps.

"After forming the cost function for both levels, we used value iteration to find the optimal
policy for the body path planner, and a five-step lookahead receding horizon search to find a
good set of footsteps for the footstep planner." :func:`plan_crossing` does exactly that with
one weight vector w shared by both levels (the body-path features aggregate the footstep
features), and returns a :class:`CrossingPlan` that the LittleDog controller executes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..tabular import check_weights
from ._reference import plan_footsteps_reference
from .bodypath import body_path_model, plan_body_path, reference_body_path_model
from .features import DEFAULT_WEIGHTS, N_FEATURES
from .footstep import BEAM_WIDTH, LOOKAHEAD, FootstepPlan, FootstepProblem, make_problem, plan_footsteps
from .terrain import Board

__all__ = ["CrossingPlan", "plan_crossing", "plan_from_body_path"]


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
    problem = make_problem(board, body_path)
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
