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
from hal_learn.hal import HAL, FitResult
from hal_learn.qp import DEFAULT_SOLVER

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
        from hal_learn.hal import MAX_PENALTY

        if isinstance(c, bool) or not isinstance(c, (int, float, np.integer, np.floating)) or not np.isfinite(c) or c <= 0:
            raise ValueError(f"c must be a positive number, got {c!r}")
        if c > MAX_PENALTY:
            raise ValueError(f"c must be at most {MAX_PENALTY:g} (larger slack penalties make the QP numerically unsolvable), got {c:g}")
        self.c = float(c)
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

    def fit(self, demos: Sequence[PathDemo]) -> FitResult:
        """Learn w from full (low-level) demonstrations."""
        demos = list(demos)
        if not demos:
            raise ValueError("FlatApprenticeship needs at least one demonstration (got an empty set)")
        self.result_ = self._learner.fit(demos)
        return self.result_

    @property
    def w_(self) -> np.ndarray:
        if self.result_ is None:
            raise RuntimeError("call fit() first")
        return self.result_.w
