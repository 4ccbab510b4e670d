"""Flat apprenticeship learning: maximum margin planning on the full low-level MDP.

The baseline HAL is compared with in Figure 2(b). The expert demonstrates whole low-level
trajectories; the learner solves the path-constraint half of eq. 3 on the *low-level* MDP,
    min 1/2 ||w||^2 + C sum_i eta_i
    s.t. w . mu_E^(i) >= w . mu(pi) + loss(pi_E^(i), pi) - eta_i   for all pi, i,
with margin scaling (Ratliff, Bagnell & Zinkevich 2006, "Maximum margin planning") and the
same constraint generation as HAL: the most violated pi of each demonstration is the optimal
plan of its full MDP under the loss-augmented reward, found exactly (the fixed point of full
value iteration, computed by the deterministic shortest-path solver).
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from hal_learn.advice import MarginPlanner, PathDemo
from hal_learn.hal import FitResult, constraint_generation
from hal_learn.qp import DEFAULT_SOLVER, check_solver

__all__ = ["FlatApprenticeship"]


class FlatApprenticeship:
    """Max-margin planning (Ratliff et al. 2006) on full low-level demonstrations.

    Args:
        c: the slack penalty C.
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
        c: float = 1.0,
        nonpositive: bool = True,
        solver: str = DEFAULT_SOLVER,
        tol: float = 1e-3,
        max_iter: int = 200,
        loss_scale: float = 1.0,
        planner: MarginPlanner | None = None,
    ) -> None:
        if not np.isfinite(c) or c <= 0:
            raise ValueError(f"c must be a positive number, got {c}")
        if loss_scale < 0:
            raise ValueError(f"loss_scale must be >= 0, got {loss_scale}")
        self.c = float(c)
        self.nonpositive = nonpositive
        self.solver = check_solver(solver)
        self.tol = tol
        self.max_iter = max_iter
        self.loss_scale = loss_scale
        self.planner = planner
        self.result_: FitResult | None = None

    def fit(self, demos: Sequence[PathDemo]) -> FitResult:
        """Learn w from full (low-level) demonstrations."""
        demos = list(demos)
        if not demos:
            raise ValueError("FlatApprenticeship needs at least one demonstration (got an empty set)")
        for d in demos:
            if not isinstance(d, PathDemo):
                raise ValueError(f"demos must be PathDemo objects, got {type(d).__name__}")
        self.result_ = constraint_generation(
            demos,
            (),
            c_low=1.0,
            c_high=self.c,
            nonpositive=self.nonpositive,
            solver=self.solver,
            tol=self.tol,
            max_iter=self.max_iter,
            loss_scale=self.loss_scale,
            planner=self.planner,
        )
        return self.result_

    @property
    def w_(self) -> np.ndarray:
        if self.result_ is None:
            raise RuntimeError("call fit() first")
        return self.result_.w
