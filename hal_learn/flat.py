"""Flat apprenticeship learning: maximum margin planning on the full low-level MDP.

The baseline HAL is compared with in Figure 2(b). The expert demonstrates whole low-level
trajectories; the learner solves the path-constraint half of eq. 3 on the *low-level* MDP,
    min 1/2 ||w||^2 + C sum_i eta_i
    s.t. w . mu_E^(i) >= w . mu(pi) + loss(pi_E^(i), pi) - eta_i   for all pi, i,
with margin scaling (Ratliff, Bagnell & Zinkevich 2006, "Maximum margin planning") and the
same constraint generation as HAL: the most violated pi of each demonstration is the optimal
plan of its full MDP under the loss-augmented reward, found exactly (the fixed point of full
value iteration, computed by the deterministic shortest-path solver).

A second flavour, ``method="projection"``, is Abbeel & Ng's (2004) projection algorithm
("Apprenticeship learning via inverse reinforcement learning", Section 3.1): with mu_E the
expert's feature counts summed over the demonstrations and mu(w) those of the optimal plans
under w in the same MDPs (same endpoints),

    mu_bar^(0) = mu(w^(0))                     (w^(0) = 0: fewest steps; -1 with w <= 0)
    w^(i)      = mu_E - mu_bar^(i-1)
    mu^(i)     = mu(w^(i))
    mu_bar^(i) = mu_bar^(i-1) + [(mu^(i) - mu_bar^(i-1)) . (mu_E - mu_bar^(i-1))
                 / ||mu^(i) - mu_bar^(i-1)||^2] (mu^(i) - mu_bar^(i-1)),

stopping when t^(i) = ||mu_E - mu_bar^(i)|| <= tol (1 + ||mu_E||) or stops decreasing. The
paper returns a mixture of the plans and lets one pick among them; as a reward learner this
flavour returns the w^(i) whose own plans come closest to mu_E (its scale is irrelevant to
planning). With the suite's w <= 0 prior the margin a cost vector can achieve against x is
||min(mu_E - x, 0)|| (max of w . (mu_E - x) over w <= 0, ||w|| <= 1), so w^(i) is the
negative part of mu_E - mu_bar and mu_bar moves to the point of the segment nearest mu_E in
that distance; the start is w^(0) = -1.
"""

from __future__ import annotations

import time
from typing import Iterable, Literal

import numpy as np

from hal_learn._fitted import FittedWeights
from hal_learn.advice import GreedyAdvice, MarginPlanner, PathDemo
from hal_learn.hal import HAL, FitResult, IterationRecord
from hal_learn.learner import reward_from, split_advice
from hal_learn.qp import DEFAULT_SOLVER
from hal_learn.rewards import LinearReward

METHODS = ("mmp", "projection")

__all__ = ["FlatApprenticeship", "projection", "METHODS"]


class FlatApprenticeship(FittedWeights):
    """Max-margin planning (Ratliff et al. 2006) or Abbeel & Ng's projection method (2004)
    on full low-level demonstrations.

    Args:
        method: ``"mmp"`` (default, max-margin planning) or ``"projection"``.
        c: the slack penalty C (mmp).
        nonpositive: constrain w <= 0 (rewards are costs for non-negative features).
        solver: cvxpy solver name.
        tol: violation tolerance of constraint generation.
        max_iter: cap on QP solves.
        loss_scale: multiplies the margin-scaling loss.
        planner: low-level loss-augmented planner; default exact tabular planning.
    """

    def __init__(
        self,
        *,
        method: Literal["mmp", "projection"] = "mmp",
        c: float = 1.0,
        nonpositive: bool = True,
        solver: str = DEFAULT_SOLVER,
        tol: float = 1e-3,
        max_iter: int = 200,
        loss_scale: float = 1.0,
        planner: MarginPlanner | None = None,
    ) -> None:
        if method not in METHODS:
            raise ValueError(f"method must be one of {METHODS}, got {method!r}")
        from hal_learn.hal import MAX_PENALTY

        if isinstance(c, bool) or not isinstance(c, (int, float, np.integer, np.floating)) or not np.isfinite(c) or c <= 0:
            raise ValueError(f"c must be a positive number, got {c!r}")
        if c > MAX_PENALTY:
            raise ValueError(f"c must be at most {MAX_PENALTY:g} (larger slack penalties make the QP numerically unsolvable), got {c:g}")
        self.method = method
        self.c = float(c)
        self.nonpositive = bool(nonpositive)
        self.tol = tol
        self.max_iter = max_iter
        # Max-margin planning is eq. 3's path half on its own with margin scaling: HAL's
        # high-level mode, given low-level MDPs and full trajectories.
        self._learner = HAL(
            mode="high",
            c_high=self.c,
            nonpositive=nonpositive,
            solver=solver,
            tol=tol,
            max_iter=max_iter,
            loss_scale=loss_scale,
            planner=planner,
            margin="loss",
        )
        self.result_: FitResult | None = None

    def fit(self, advice: Iterable[PathDemo | GreedyAdvice]) -> LinearReward:
        """Learn w from full (low-level) demonstrations; the record is kept in ``result_``."""
        demos, greedy = split_advice(advice)
        if greedy:
            raise ValueError("FlatApprenticeship learns from PathDemo trajectories only; got GreedyAdvice (use HAL)")
        if not demos:
            raise ValueError("FlatApprenticeship needs at least one demonstration (got an empty set)")
        if self.method == "projection":
            self.result_ = projection(demos, nonpositive=self.nonpositive, tol=self.tol, max_iter=self.max_iter)
        else:
            self._learner.fit(demos)
            self.result_ = self._learner.result_
        return reward_from(self.result_.w, demos)


def _plan_counts(demos: list[PathDemo], w: np.ndarray) -> tuple[np.ndarray, bytes]:
    """Summed feature counts of the optimal plans under w between each demo's endpoints."""
    mus, keys = [], []
    for d in demos:
        mu, _, pi = d.most_violated(w, loss_scale=0.0)
        mus.append(mu)
        keys.append(np.asarray(pi, dtype=np.int64).tobytes())
    return np.sum(mus, axis=0), b"|".join(keys)


def _gap(v: np.ndarray, nonpositive: bool) -> np.ndarray:
    """The part of mu_E - mu a reward can act on: all of it, or with w <= 0 its negative part
    (max over w <= 0, ||w|| <= 1 of w . v is ||min(v, 0)||)."""
    return np.minimum(v, 0.0) if nonpositive else v


def _closest_on_segment(mu_e: np.ndarray, a: np.ndarray, b: np.ndarray, nonpositive: bool) -> np.ndarray:
    """The point of [a, b] nearest mu_E in the algorithm's distance ||gap(mu_E - x)||."""
    step = b - a
    denom = float(step @ step)
    if denom == 0.0:
        return a
    if not nonpositive:
        return a + min(1.0, max(0.0, float(step @ (mu_e - a)) / denom)) * step
    from scipy.optimize import minimize_scalar

    # ||min(mu_E - a - lam * step, 0)||^2 is convex and piecewise quadratic in lam.
    res = minimize_scalar(lambda lam: float(np.sum(_gap(mu_e - a - lam * step, True) ** 2)), bounds=(0.0, 1.0), method="bounded", options={"xatol": 1e-10})
    return a + float(res.x) * step


def projection(demos: list[PathDemo], *, nonpositive: bool, tol: float, max_iter: int) -> FitResult:
    """Abbeel & Ng's (2004) projection algorithm (module docstring), reported as a FitResult:
    ``final_violation`` and ``objective`` are the last gap t = ||mu_E - mu_bar||.

    Returns the w^(j) whose own optimal plans come closest to mu_E: the paper's final step picks
    among the policies found, and a reward learner must return one reward. With the w <= 0
    prior the start is w^(0) = -1 (every feature costs), each w^(i) = min(mu_E - mu_bar, 0), and
    distances count only the negative part of mu_E - mu (what a cost can act on).
    """
    t0 = time.perf_counter()
    n = demos[0].n_features
    mu_e = np.sum([d.expert_features for d in demos], axis=0)
    w = -np.ones(n) if nonpositive else np.zeros(n)
    mu, key = _plan_counts(demos, w)
    mu_bar = mu
    seen = {key}
    best_w, best_d = w, float(np.linalg.norm(_gap(mu_e - mu, nonpositive)))
    history: list[IterationRecord] = []
    gap = best_d
    stop = tol * (1.0 + float(np.linalg.norm(mu_e)))
    converged = gap <= stop
    for it in range(1, max_iter + 1):
        if converged:
            break
        w = _gap(mu_e - mu_bar, nonpositive)
        if not np.any(w):
            break  # no reward direction separates mu_E from mu_bar any further
        tp = time.perf_counter()
        mu, key = _plan_counts(demos, w)
        plan_s = time.perf_counter() - tp
        new_plan = key not in seen
        seen.add(key)
        d = float(np.linalg.norm(_gap(mu_e - mu, nonpositive)))
        if d < best_d:
            best_w, best_d = w, d
        mu_bar = _closest_on_segment(mu_e, mu_bar, mu, nonpositive)
        prev, gap = gap, float(np.linalg.norm(_gap(mu_e - mu_bar, nonpositive)))
        history.append(IterationRecord(it, gap, gap, int(new_plan), 0.0, plan_s))
        converged = gap <= stop
        if prev - gap <= 1e-12 * (1.0 + prev):
            break  # no progress: the optimal plans under w no longer move mu_bar towards mu_E
    return FitResult(
        w=np.asarray(best_w, dtype=np.float64),
        iterations=len(history),
        converged=bool(converged),
        final_violation=gap,
        n_low_constraints=0,
        n_high_constraints=len(seen),
        objective=gap,
        seconds=time.perf_counter() - t0,
        history=tuple(history),
    )
