"""The quadruped domain (paper Section 4.2): terrain boards, multi-scale terrain features,
LittleDog leg kinematics, the body-path and footstep planning MDPs with their planners, a
synthetic expert, and (in ``littledog/``) the MuJoCo robot.

Public entry points: :class:`Board` and the named boards, :func:`plan_crossing`, the body-path
model (:func:`body_path_model`), the footstep MDP (:func:`make_problem`,
:func:`candidate_features`) and the expert (:mod:`.expert`).
"""

from .bodypath import BodyAction, BodyPathModel, body_path_model, plan_body_path
from .expert import FootstepCorrection, expert_body_path, expert_crossing, footstep_corrections
from .features import DEFAULT_WEIGHTS, FOOTSTEP_FEATURE_NAMES, N_FEATURES, terrain_features
from .footstep import FootstepProblem, candidate_features, foothold_features, make_problem, plan_footsteps
from .planner import CrossingPlan, plan_crossing, plan_from_body_path
from .terrain import Board, flat_board, procedural_board, testing_board, training_board

__all__ = [
    "Board",
    "training_board",
    "testing_board",
    "procedural_board",
    "flat_board",
    "terrain_features",
    "FOOTSTEP_FEATURE_NAMES",
    "N_FEATURES",
    "DEFAULT_WEIGHTS",
    "BodyAction",
    "BodyPathModel",
    "body_path_model",
    "plan_body_path",
    "FootstepProblem",
    "make_problem",
    "candidate_features",
    "foothold_features",
    "plan_footsteps",
    "CrossingPlan",
    "plan_crossing",
    "plan_from_body_path",
    "FootstepCorrection",
    "expert_body_path",
    "expert_crossing",
    "footstep_corrections",
]
