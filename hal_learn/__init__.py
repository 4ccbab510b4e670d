"""Learners for hierarchical apprenticeship learning (Kolter, Abbeel & Ng, NIPS 2007).

The core (``advice``, ``qp``, ``hal``, ``flat``) knows no domain: it sees feature vectors,
reachable alternatives and demonstrations in tabular MDPs. ``experiments`` and ``cli`` tie the
domains of :mod:`hal_envs` to the learners.
"""

from hal_learn.advice import GreedyAdvice, PathDemo, load_greedy_advice, save_greedy_advice
from hal_learn.flat import FlatApprenticeship
from hal_learn.hal import HAL, FitResult
from hal_learn.qp import solve_margin_qp
from hal_learn.rewards import LearnedRewardWrapper, LinearReward

__all__ = [
    "HAL",
    "FitResult",
    "FlatApprenticeship",
    "GreedyAdvice",
    "LearnedRewardWrapper",
    "LinearReward",
    "PathDemo",
    "load_greedy_advice",
    "save_greedy_advice",
    "solve_margin_qp",
]
