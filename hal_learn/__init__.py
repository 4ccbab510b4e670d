"""Learners for hierarchical apprenticeship learning (Kolter, Abbeel & Ng, NIPS 2007).

The core (``advice``, ``qp``, ``hal``, ``flat``, ``maxent``, ``bc``, ``learner``) knows no domain: it sees feature vectors,
reachable alternatives and demonstrations in tabular MDPs. ``experiments`` and ``cli`` tie the
domains of :mod:`hal_envs` to the learners.

The public names below are imported on first use (PEP 562), so ``import hal_learn`` and
``hal --help`` load neither scipy nor cvxpy; cvxpy is loaded when a learner first solves.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

#: Public name -> the submodule that defines it.
_EXPORTS: dict[str, str] = {
    "HAL": "hal",
    "FitResult": "hal",
    "FlatApprenticeship": "flat",
    "GreedyAdvice": "advice",
    "PathDemo": "advice",
    "load_greedy_advice": "advice",
    "save_greedy_advice": "advice",
    "solve_margin_qp": "qp",
    "LearnedRewardWrapper": "rewards",
    "LinearReward": "rewards",
    "MaxEntIRL": "maxent",
    "BehaviourCloning": "bc",
    "RewardLearner": "learner",
}

__all__ = sorted(_EXPORTS)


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
    from hal_learn.advice import GreedyAdvice, PathDemo, load_greedy_advice, save_greedy_advice
    from hal_learn.bc import BehaviourCloning
    from hal_learn.flat import FlatApprenticeship
    from hal_learn.learner import RewardLearner
    from hal_learn.maxent import MaxEntIRL
    from hal_learn.hal import HAL, FitResult
    from hal_learn.qp import solve_margin_qp
    from hal_learn.rewards import LearnedRewardWrapper, LinearReward
