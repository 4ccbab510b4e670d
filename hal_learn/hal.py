"""Hierarchical apprenticeship learning with constraint generation (paper Section 3.4).

HAL solves the unified QP (eq. 3) over two kinds of advice that share one weight vector w:
greedy low-level advice (finitely many constraints, all present from the start) and high-level
path demonstrations (one constraint per competing policy: exponentially many). The latter are
generated lazily:

1. begin with no path constraints;
2. solve the QP for the current w;
3. for each demonstration, plan at its level with the loss-augmented reward
   w . phi(s) + loss and, if the best plan violates its constraint by more than ``tol``, add it
   and go to 2; otherwise w solves the full QP.

The learner knows no domain. It sees feature vectors (GreedyAdvice), and demonstrations that
can report their feature counts and find their most violated constraint through a
:class:`~hal_learn.advice.MarginPlanner` (PathDemo on a TabularMDP by default).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Iterable, Literal, Sequence

import numpy as np

from hal_learn._fitted import FittedWeights
from hal_learn.advice import GreedyAdvice, MarginPlanner, PathDemo
from hal_learn.qp import DEFAULT_SOLVER, ConstraintBlock, check_solver, solve_margin_qp
from hal_learn.learner import reward_from, split_advice
from hal_learn.rewards import LinearReward

__all__ = ["HAL", "FitResult", "IterationRecord", "constraint_generation", "greedy_block"]

#: The largest slack penalty C_l or C_h accepted: above about 1e9 the interior-point QP solver
#: loses the margins to rounding (measured on the Table 1 advice: 1e8 solves, 1e10 is reported
#: unbounded, 1e300 makes the solver fail), so larger penalties are refused up front.
MAX_PENALTY = 1e8

Mode = Literal["both", "high", "low"]
MODES: tuple[str, ...] = ("both", "high", "low")
MARGINS: tuple[str, ...] = ("auto", "loss", "unit")


@dataclass(frozen=True)
class IterationRecord:
    """One round of constraint generation."""

    iteration: int
    """1-based round."""
    objective: float
    """QP objective after this round's solve."""
    max_violation: float
    """Largest violation of a path constraint found at the solution (0 if satisfied)."""
    added: int
    """Path constraints added after this round."""
    qp_seconds: float
    """Time of this round's QP solve."""
    plan_seconds: float
    """Time spent planning the loss-augmented policies this round."""


@dataclass(frozen=True)
class FitResult:
    """What a learner reports after fitting."""

    w: np.ndarray
    """Learned reward weights."""
    iterations: int
    """QP solves performed."""
    converged: bool
    """True if no path constraint was violated beyond tol at the end."""
    final_violation: float
    """Largest path-constraint violation at the returned w (0 if there are none)."""
    n_low_constraints: int
    """Rows of greedy-advice constraints used."""
    n_high_constraints: int
    """Path constraints generated."""
    objective: float
    """Final QP objective."""
    seconds: float
    """Total fit time."""
    history: tuple[IterationRecord, ...] = field(default=())
    """Per-round record."""
    eta: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """Final high-level slacks, one per demonstration used."""
    xi: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """Final low-level slacks, one per piece of greedy advice used."""

    @property
    def qp_seconds_per_iteration(self) -> float:
        return float(np.mean([h.qp_seconds for h in self.history])) if self.history else 0.0


def greedy_block(advice: Sequence[GreedyAdvice]) -> ConstraintBlock:
    """Stack greedy advice into eq. 3's low-level rows: (phi(s') - phi(s'')) @ w + xi_j >= 1
    (or the advice's own per-alternative margins)."""
    if not advice:
        return ConstraintBlock(a=np.zeros((0, 0)), b=np.zeros(0), owner=np.zeros(0, dtype=np.int64), n_slacks=0)
    rows = [a.differences for a in advice]
    owner = np.concatenate([np.full(r.shape[0], j) for j, r in enumerate(rows)])
    a = np.concatenate(rows, axis=0)
    b = np.concatenate([adv.margin_vector for adv in advice])
    return ConstraintBlock(a=a, b=b, owner=owner, n_slacks=len(advice))


def _check_dims(demos: Sequence[PathDemo], advice: Sequence[GreedyAdvice]) -> int:
    dims = {("demonstration", i, d.n_features) for i, d in enumerate(demos)}
    dims |= {("greedy advice", j, a.n_features) for j, a in enumerate(advice)}
    sizes = {n for _, _, n in dims}
    if len(sizes) > 1:
        first = min(dims, key=lambda t: (t[0], t[1]))
        odd = next(t for t in sorted(dims) if t[2] != first[2])
        raise ValueError(
            f"advice has mixed feature dimensions: {odd[0]} {odd[1]} has {odd[2]} features, "
            f"{first[0]} {first[1]} has {first[2]}"
        )
    return sizes.pop()


def constraint_generation(
    demos: Sequence[PathDemo],
    advice: Sequence[GreedyAdvice],
    *,
    c_low: float,
    c_high: float,
    nonpositive: bool,
    solver: str,
    tol: float,
    max_iter: int,
    loss_scale: float = 1.0,
    planner: MarginPlanner | None = None,
    margin: str = "loss",
) -> FitResult:
    """Section 3.4's steps 1-3 on eq. 3; the shared engine of HAL and flat AL.

    ``margin="loss"`` scales each path constraint's margin by the Hamming loss of the
    competing path and finds it by loss-augmented planning; ``margin="unit"`` uses eq. 3's
    margin of one, whose most violated path is simply the best path under w.
    """
    if margin not in ("loss", "unit"):
        raise ValueError(f"margin must be 'loss' or 'unit', got {margin!r}")
    if not demos and not advice:
        raise ValueError("no advice given: pass at least one PathDemo or GreedyAdvice")
    if tol < 0 or not np.isfinite(tol):
        raise ValueError(f"tol must be a non-negative number, got {tol}")
    if max_iter < 1:
        raise ValueError(f"max_iter must be >= 1, got {max_iter}")
    n = _check_dims(demos, advice)
    t_start = time.perf_counter()
    low = greedy_block(advice)
    if low.n_rows == 0:
        low = None
    mu_e = [d.expert_features for d in demos]
    rows: list[np.ndarray] = []
    losses: list[float] = []
    owners: list[int] = []
    seen: set[tuple[int, bytes]] = set()
    history: list[IterationRecord] = []
    converged = not demos
    sol = None
    max_violation = 0.0
    for it in range(1, max_iter + 1):
        high = None
        if demos:
            high = ConstraintBlock(
                a=np.asarray(rows).reshape(len(rows), n),
                b=np.asarray(losses),
                owner=np.asarray(owners, dtype=np.int64),
                n_slacks=len(demos),
            )
        sol = solve_margin_qp(n, low, high, c_low=c_low, c_high=c_high, nonpositive=nonpositive, solver=solver)
        t_plan = time.perf_counter()
        added = 0
        max_violation = 0.0
        for i, demo in enumerate(demos):
            mu_pi, loss, pi = demo.most_violated(sol.w, loss_scale=loss_scale if margin == "loss" else 0.0, planner=planner)
            if margin == "unit":
                loss = 1.0
            violation = float(sol.w @ mu_pi + loss - sol.w @ mu_e[i] - sol.eta[i])
            max_violation = max(max_violation, violation)
            key = (i, np.asarray(pi, dtype=np.int64).tobytes())
            if violation > tol and key not in seen:
                seen.add(key)
                rows.append(mu_e[i] - mu_pi)
                losses.append(loss)
                owners.append(i)
                added += 1
        plan_seconds = time.perf_counter() - t_plan
        history.append(IterationRecord(it, sol.objective, max_violation, added, sol.seconds, plan_seconds))
        if added == 0:
            # Either nothing is violated beyond tol, or every violated plan is already a
            # constraint (only numerical slack left): w solves the full problem.
            converged = max_violation <= tol or not demos
            break
    assert sol is not None
    return FitResult(
        w=sol.w,
        iterations=len(history),
        converged=converged,
        final_violation=max(0.0, max_violation),
        n_low_constraints=0 if low is None else low.n_rows,
        n_high_constraints=len(rows),
        objective=sol.objective,
        seconds=time.perf_counter() - t_start,
        history=tuple(history),
        eta=sol.eta,
        xi=sol.xi,
    )


class HAL(FittedWeights):
    """Hierarchical apprenticeship learning (Kolter, Abbeel & Ng 2007, Section 3).

    Args:
        mode: ``"both"`` (HAL), ``"high"`` (path demonstrations only) or ``"low"`` (greedy
            advice only). The single-level modes ignore the other kind of advice.
        c_low: C_l, the penalty on low-level slacks, in (0, MAX_PENALTY = 1e8].
        c_high: C_h, the penalty on high-level slacks; default ``level_ratio * c_low``
            (either way at most MAX_PENALTY).
        level_ratio: t of footnote 6 (low-level actions per high-level action), used when
            c_high is not given; default: measured from the demonstrations' low_level_steps,
            1 if they do not say.
        nonpositive: constrain w <= 0, so rewards are costs for non-negative features.
        solver: cvxpy solver name.
        tol: a path constraint counts as violated when it is off by more than tol.
        max_iter: cap on QP solves.
        loss_scale: multiplies the margin-scaling loss.
        planner: finds most-violated high-level constraints; default exact tabular planning.
        margin: the right-hand side of the path constraints. ``"loss"``: margin scaling,
            w . mu_E >= w . mu(pi) + loss(pi_E, pi) - eta (Ratliff et al. 2006). ``"unit"``:
            eq. 3 as printed, w . mu_E >= w . mu(pi) + 1 - eta. ``"auto"`` (default) follows
            the paper's footnote 3: unit margins when greedy advice is used too (mode
            ``"both"``, where the low-level constraints fix the scale of w), margin scaling
            when path constraints stand alone (mode ``"high"``).
    """

    def __init__(
        self,
        *,
        mode: Mode = "both",
        c_low: float = 1.0,
        c_high: float | None = None,
        level_ratio: float | None = None,
        nonpositive: bool = True,
        solver: str = DEFAULT_SOLVER,
        tol: float = 1e-3,
        max_iter: int = 200,
        loss_scale: float = 1.0,
        planner: MarginPlanner | None = None,
        margin: str = "auto",
    ) -> None:
        if mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
        for name, val in (("c_low", c_low), ("c_high", c_high), ("level_ratio", level_ratio), ("tol", tol), ("loss_scale", loss_scale)):
            if val is not None and (isinstance(val, bool) or not isinstance(val, (int, float, np.integer, np.floating))):
                raise ValueError(f"{name} must be a number, got {val!r}")
        for name, val in (("c_low", c_low), ("c_high", c_high), ("level_ratio", level_ratio)):
            if val is not None and (not np.isfinite(val) or val <= 0):
                raise ValueError(f"{name} must be a positive number, got {val}")
        for name, val in (("c_low", c_low), ("c_high", c_high)):
            if val is not None and val > MAX_PENALTY:
                raise ValueError(
                    f"{name} must be at most {MAX_PENALTY:g} (larger slack penalties make the QP numerically "
                    f"unsolvable; scale the features instead), got {val:g}"
                )
        if not np.isfinite(loss_scale) or loss_scale < 0:
            raise ValueError(f"loss_scale must be a finite number >= 0, got {loss_scale}")
        if not np.isfinite(tol) or tol < 0:
            raise ValueError(f"tol must be a finite number >= 0, got {tol}")
        if isinstance(max_iter, bool) or not isinstance(max_iter, (int, np.integer)) or max_iter < 1:
            raise ValueError(f"max_iter must be an integer >= 1, got {max_iter!r}")
        self.mode = mode
        self.c_low = float(c_low)
        self.c_high = None if c_high is None else float(c_high)
        self.level_ratio = level_ratio
        self.nonpositive = nonpositive
        self.solver = check_solver(solver)
        self.tol = tol
        self.max_iter = max_iter
        self.loss_scale = loss_scale
        self.planner = planner
        if margin not in MARGINS:
            raise ValueError(f"margin must be one of {MARGINS}, got {margin!r}")
        self.margin = margin
        self.result_: FitResult | None = None

    @property
    def margin_used(self) -> str:
        """The margin rule fit() applies: "auto" resolved by mode (footnote 3)."""
        if self.margin != "auto":
            return self.margin
        return "unit" if self.mode == "both" else "loss"

    def ratio_for(self, demos: Sequence[PathDemo]) -> float:
        """t: the given level_ratio, else low-level actions per demonstrated high-level action."""
        if self.level_ratio is not None:
            return float(self.level_ratio)
        known = [d for d in demos if d.low_level_steps is not None]
        if not known:
            return 1.0
        return float(sum(d.low_level_steps for d in known) / max(1, sum(d.n_actions for d in known)))

    def fit(self, advice: Iterable[PathDemo | GreedyAdvice] = (), greedy: Iterable[GreedyAdvice] = ()) -> LinearReward:
        """Learn w from path demonstrations and/or greedy advice, according to the mode.

        ``advice`` mixes PathDemo and GreedyAdvice (the learner protocol of
        :mod:`hal_learn.learner`); the older form ``fit(demos, greedy_advice)`` reads the same.
        Returns the reward; the constraint-generation record is ``result_`` (a FitResult).
        """
        demos, advice = split_advice(advice, greedy)
        use_demos = demos if self.mode in ("both", "high") else []
        use_advice = advice if self.mode in ("both", "low") else []
        if self.mode == "high" and not use_demos:
            raise ValueError("mode 'high' needs at least one PathDemo (got an empty demonstration set)")
        if self.mode == "low" and not use_advice:
            raise ValueError("mode 'low' needs at least one GreedyAdvice (got an empty advice set)")
        if self.mode == "both" and not (use_demos or use_advice):
            raise ValueError("HAL needs advice: got an empty demonstration set and no greedy advice")
        c_high = self.c_high if self.c_high is not None else self.ratio_for(demos) * self.c_low
        if c_high > MAX_PENALTY:
            raise ValueError(
                f"C_h = level_ratio * c_low = {c_high:g} exceeds {MAX_PENALTY:g}; lower c_low or pass c_high"
            )
        self.result_ = constraint_generation(
            use_demos,
            use_advice,
            c_low=self.c_low,
            c_high=c_high,
            nonpositive=self.nonpositive,
            solver=self.solver,
            tol=self.tol,
            max_iter=self.max_iter,
            loss_scale=self.loss_scale,
            planner=self.planner,
            margin=self.margin_used,
        )
        return reward_from(self.result_.w, demos)
