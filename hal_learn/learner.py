"""The one protocol every learner answers: ``fit(advice) -> LinearReward``.

HAL, flat apprenticeship learning (both flavours), maximum causal entropy IRL and behaviour
cloning all take advice, a sequence mixing :class:`~hal_learn.advice.PathDemo` (a demonstrated
path in an MDP\\R: high-level advice or a full low-level trajectory) and
:class:`~hal_learn.advice.GreedyAdvice` (a low-level choice against its alternatives), and
return a :class:`~hal_learn.rewards.LinearReward`. Each learner uses the kinds of advice its
method reads and says so when it gets none it can use; its convergence record is kept on the
learner as ``result_``. So the harness, the Table 1 experiment and users can put any learner in
any column.
"""

from __future__ import annotations

from typing import Any, Iterable, Protocol, Sequence, runtime_checkable

from hal_learn._fitted import FittedWeights
from hal_learn.advice import GreedyAdvice, PathDemo
from hal_learn.rewards import LinearReward

__all__ = ["RewardLearner", "FittedWeights", "Advice", "split_advice", "reward_from"]

#: One piece of advice.
Advice = PathDemo | GreedyAdvice


@runtime_checkable
class RewardLearner(Protocol):
    """A learner of a linear reward from advice."""

    result_: Any
    """The last fit's convergence record (None before fit)."""

    def fit(self, advice: Iterable[Advice]) -> LinearReward: ...


def split_advice(advice: Iterable[Advice], greedy: Iterable[GreedyAdvice] = ()) -> tuple[list[PathDemo], list[GreedyAdvice]]:
    """Sort advice into demonstrations and greedy advice, refusing anything else by name.

    ``greedy`` is the second sequence of the older two-argument form ``fit(demos, advice)``.
    """
    if isinstance(advice, (PathDemo, GreedyAdvice)):
        advice = [advice]
    demos: list[PathDemo] = []
    choices: list[GreedyAdvice] = []
    for k, item in enumerate([*advice, *greedy]):
        if isinstance(item, PathDemo):
            demos.append(item)
        elif isinstance(item, GreedyAdvice):
            choices.append(item)
        else:
            raise ValueError(f"advice[{k}] must be a PathDemo or a GreedyAdvice, got {type(item).__name__}")
    return demos, choices


def reward_from(w, demos: Sequence[PathDemo]) -> LinearReward:
    """w as a LinearReward named by the demonstrations' MDP feature names (phi[k] if unnamed)."""
    names = next((tuple(d.mdp.feature_names) for d in demos if d.mdp.feature_names), None)
    if names is None:
        names = tuple(f"phi[{k}]" for k in range(len(w)))
    return LinearReward(w=w, feature_names=names)
