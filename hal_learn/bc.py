"""Behaviour cloning: the expert's one-step choices, cloned without a model of where paths lead.

The no-reward reference beside the IRL learners. The policy is linear in the features of the
state an action leads to (a conditional logit; McFadden 1974):

    pi(s' | s) = exp(w . phi(s')) / sum_{s'' in N(s)} exp(w . phi(s'')),

over N(s), the distinct states reachable from s in one step (the paper's Section 3.3 set, so a
wall makes s itself a choice). Every demonstrated step s_t -> s_{t+1} of a PathDemo is one
choice, and so is every GreedyAdvice (its chosen state against its alternatives). w maximises
the log-likelihood of the choices minus l2 / 2 ||w||^2 (L-BFGS-B, as :mod:`hal_learn.maxent`).
This is maximum entropy IRL with a horizon of one step: the same likelihood that MaxEnt
accumulates along whole paths, here cut to the next state.

The fit returns its w as a :class:`~hal_learn.rewards.LinearReward` (the one learner protocol),
which read as a reward is myopic. :func:`greedy_rollout` runs the cloned policy itself (its most
likely choice at every step, no planner), which is what "cloning" alone gives a user.
"""

from __future__ import annotations

from typing import Iterable

import numpy as np

from hal_envs.tabular import TabularMDP, check_weights, reachable_states
from hal_learn._fitted import FittedWeights
from hal_learn.advice import GreedyAdvice, PathDemo
from hal_learn.maxent import ChoiceSet, LikelihoodFitResult, choice_nll, minimise_lbfgs
from hal_learn.rewards import LinearReward

__all__ = ["demo_choices", "BehaviourCloning", "greedy_rollout"]


def demo_choices(demo: PathDemo) -> list[np.ndarray]:
    """Every step of a demonstration as a choice among the states reachable from its state."""
    out = []
    phi = demo.mdp.features
    for s, nxt in zip(demo.path[:-1], demo.path[1:]):
        reach = reachable_states(demo.mdp, int(s))
        others = reach[reach != int(nxt)]
        out.append(np.vstack([phi[int(nxt)][None, :], phi[others]]))
    return out


class BehaviourCloning(FittedWeights):
    """Behaviour cloning with a policy linear in successor features (module docstring).

    Args:
        l2: weight of the L2 term l2 / 2 ||w||^2.
        nonpositive: constrain w <= 0 (the suite's cost prior), off by default.
        tol: stop when the projected gradient is below tol x (1 + the number of choices).
        max_iter: cap on L-BFGS iterations.
    """

    def __init__(self, *, l2: float = 1.0, nonpositive: bool = False, tol: float = 1e-6, max_iter: int = 500) -> None:
        if not np.isfinite(l2) or l2 < 0:
            raise ValueError(f"l2 must be a number >= 0, got {l2}")
        if not np.isfinite(tol) or tol <= 0:
            raise ValueError(f"tol must be a positive number, got {tol}")
        if int(max_iter) != max_iter or max_iter < 1:
            raise ValueError(f"max_iter must be an integer >= 1, got {max_iter}")
        self.l2 = float(l2)
        self.nonpositive = bool(nonpositive)
        self.tol = float(tol)
        self.max_iter = int(max_iter)
        self.result_: LikelihoodFitResult | None = None

    def fit(self, advice: Iterable[PathDemo | GreedyAdvice], greedy: Iterable[GreedyAdvice] = ()) -> LinearReward:
        """Clone the choices in the demonstrations' steps and the greedy advice."""
        from hal_learn.learner import reward_from, split_advice

        demos, greedy_advice = split_advice(advice, greedy)
        options = [c for d in demos for c in demo_choices(d)]
        options += [np.vstack([a.chosen[None, :], a.alternatives]) for a in greedy_advice]
        if not options:
            raise ValueError("BehaviourCloning needs advice: at least one PathDemo or GreedyAdvice")
        dims = {o.shape[1] for o in options}
        if len(dims) > 1:
            raise ValueError(f"advice has mixed feature dimensions {sorted(dims)}")
        cset = ChoiceSet.from_options(options)
        n = dims.pop()
        l2 = self.l2

        def fun(w: np.ndarray) -> tuple[float, np.ndarray]:
            f, g = choice_nll(w, cset)
            return f + 0.5 * l2 * float(w @ w), g + l2 * w

        self.result_ = minimise_lbfgs(fun, n, nonpositive=self.nonpositive, tol=self.tol * (1 + cset.n_choices), max_iter=self.max_iter)
        return reward_from(self.result_.w, demos)


def greedy_rollout(mdp: TabularMDP, w: np.ndarray, *, start: int | None = None, max_steps: int) -> np.ndarray:
    """The cloned policy's most likely path: from start, step to the reachable state of highest
    w . phi (lowest id on ties) until a terminal state or ``max_steps`` steps (deterministic MDPs)."""
    w = check_weights(w, mdp.n_features)
    if mdp.next_states is None:
        raise ValueError("greedy_rollout needs a deterministic MDP")
    score = mdp.features @ w
    s = mdp.start_state if start is None else int(start)
    path = [s]
    for _ in range(int(max_steps)):
        if mdp.terminal[s]:
            break
        succ = np.unique(mdp.next_states[s])
        s = int(succ[np.argmax(score[succ])])
        path.append(s)
    return np.asarray(path, dtype=np.int64)
