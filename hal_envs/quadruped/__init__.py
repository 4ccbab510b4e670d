"""The quadruped domain (paper Section 4.2): terrain boards, multi-scale terrain features,
LittleDog leg kinematics, the body-path and footstep planning MDPs with their planners, a
synthetic expert, and (in ``littledog/``) the MuJoCo robot.

Public entry points: :class:`Board`, the named boards and :func:`get_board` (the one registry
of board names, :mod:`.boards`), :func:`plan_crossing`, the body-path
model (:func:`body_path_model`), the footstep MDP (:func:`make_problem`,
:func:`candidate_features`) and the expert (:mod:`.expert`).

Names are imported from their submodules on first use (PEP 562): ``import
hal_envs.quadruped.terrain`` loads the terrain alone, not the planners and the expert.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import lazy_loader

#: Submodule -> the public names it defines (lazy_loader.attach, as scipy and scikit-image do:
#: a name is imported from its submodule on first access).
_SUBMOD_ATTRS: dict[str, list[str]] = {
    "terrain": ["Board", "training_board", "testing_board", "procedural_board", "flat_board"],
    "boards": ["get_board", "BOARD_NAMES"],
    "features": ["terrain_features", "FOOTSTEP_FEATURE_NAMES", "N_FEATURES", "DEFAULT_WEIGHTS"],
    "bodypath": ["BodyAction", "BodyPathModel", "body_path_model", "plan_body_path"],
    "footstep": ["FootstepProblem", "make_problem", "candidate_features", "foothold_features", "plan_footsteps"],
    "planner": ["CrossingPlan", "plan_crossing", "plan_from_body_path"],
    "expert": ["FootstepCorrection", "expert_body_path", "expert_crossing", "footstep_corrections"],
}

__getattr__, __dir__, __all__ = lazy_loader.attach(__name__, submod_attrs=_SUBMOD_ATTRS)


if TYPE_CHECKING:  # what type checkers and IDEs see
    from .boards import BOARD_NAMES, get_board
    from .bodypath import BodyAction, BodyPathModel, body_path_model, plan_body_path
    from .expert import FootstepCorrection, expert_body_path, expert_crossing, footstep_corrections
    from .features import DEFAULT_WEIGHTS, FOOTSTEP_FEATURE_NAMES, N_FEATURES, terrain_features
    from .footstep import FootstepProblem, candidate_features, foothold_features, make_problem, plan_footsteps
    from .planner import CrossingPlan, plan_crossing, plan_from_body_path
    from .terrain import Board, flat_board, procedural_board, testing_board, training_board
