"""Learners for hierarchical apprenticeship learning (Kolter, Abbeel & Ng, NIPS 2007).

The core (``advice``, ``qp``, ``hal``, ``flat``, ``maxent``, ``bc``, ``learner``) knows no domain: it sees feature vectors,
reachable alternatives and demonstrations in tabular MDPs. ``experiments`` and ``cli`` tie the
domains of :mod:`hal_envs` to the learners.

The public names below are imported on first use (PEP 562), so ``import hal_learn`` and
``hal --help`` load neither scipy nor cvxpy; cvxpy is loaded when a learner first solves.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import lazy_loader

#: Submodule -> the public names it defines (lazy_loader.attach, as scipy and scikit-image do:
#: a name is imported from its submodule on first access).
_SUBMOD_ATTRS: dict[str, list[str]] = {
    "hal": ["HAL", "FitResult"],
    "flat": ["FlatApprenticeship"],
    "advice": ["GreedyAdvice", "PathDemo", "load_greedy_advice", "save_greedy_advice"],
    "qp": ["solve_margin_qp"],
    "rewards": ["LearnedRewardWrapper", "LinearReward"],
    "maxent": ["MaxEntIRL"],
    "bc": ["BehaviourCloning"],
    "learner": ["RewardLearner"],
}

__getattr__, __dir__, __all__ = lazy_loader.attach(__name__, submod_attrs=_SUBMOD_ATTRS)


if TYPE_CHECKING:  # what type checkers and IDEs see
    from hal_learn.advice import GreedyAdvice, PathDemo, load_greedy_advice, save_greedy_advice
    from hal_learn.bc import BehaviourCloning
    from hal_learn.flat import FlatApprenticeship
    from hal_learn.learner import RewardLearner
    from hal_learn.maxent import MaxEntIRL
    from hal_learn.hal import HAL, FitResult
    from hal_learn.qp import solve_margin_qp
    from hal_learn.rewards import LearnedRewardWrapper, LinearReward
