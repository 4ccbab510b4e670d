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

import importlib
from typing import TYPE_CHECKING, Any

#: Public name -> the submodule that defines it.
_EXPORTS: dict[str, str] = {
    "Board": "terrain",
    "training_board": "terrain",
    "testing_board": "terrain",
    "procedural_board": "terrain",
    "flat_board": "terrain",
    "get_board": "boards",
    "BOARD_NAMES": "boards",
    "terrain_features": "features",
    "FOOTSTEP_FEATURE_NAMES": "features",
    "N_FEATURES": "features",
    "DEFAULT_WEIGHTS": "features",
    "BodyAction": "bodypath",
    "BodyPathModel": "bodypath",
    "body_path_model": "bodypath",
    "plan_body_path": "bodypath",
    "FootstepProblem": "footstep",
    "make_problem": "footstep",
    "candidate_features": "footstep",
    "foothold_features": "footstep",
    "plan_footsteps": "footstep",
    "CrossingPlan": "planner",
    "plan_crossing": "planner",
    "plan_from_body_path": "planner",
    "FootstepCorrection": "expert",
    "expert_body_path": "expert",
    "expert_crossing": "expert",
    "footstep_corrections": "expert",
}

__all__ = list(_EXPORTS)


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{module}"), name)
    globals()[name] = value  # later look-ups skip this hook
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))


if TYPE_CHECKING:  # what type checkers and IDEs see
    from .boards import BOARD_NAMES, get_board
    from .bodypath import BodyAction, BodyPathModel, body_path_model, plan_body_path
    from .expert import FootstepCorrection, expert_body_path, expert_crossing, footstep_corrections
    from .features import DEFAULT_WEIGHTS, FOOTSTEP_FEATURE_NAMES, N_FEATURES, terrain_features
    from .footstep import FootstepProblem, candidate_features, foothold_features, make_problem, plan_footsteps
    from .planner import CrossingPlan, plan_crossing, plan_from_body_path
    from .terrain import Board, flat_board, procedural_board, testing_board, training_board
