"""The unified max-margin quadratic program of HAL (paper eq. 3), solved with cvxpy.

    min_{w, xi, eta}  1/2 ||w||^2 + C_l sum_j xi_j + C_h sum_i eta_i
    s.t.  w . (phi(s'_j) - phi(s''))  >= 1 - xi_j                      for every s'' of advice j
          w . (mu_E^(i) - mu(pi))      >= loss(pi_E^(i), pi) - eta_i     for every generated pi
          xi >= 0, eta >= 0   (and optionally w <= 0)

The first block is the low-level (greedy) advice, one slack per piece of advice; the second the
high-level path constraints with margin scaling (footnote 3; Ratliff et al. 2006), one slack per
demonstration shared by all its generated constraints. The optional sign constraint w <= 0 makes
every reward w . phi(s) a cost when features are non-negative, which is what lets the planners
treat planning as an exact shortest-path problem.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

__all__ = ["ConstraintBlock", "QPSolution", "solve_margin_qp", "check_solver", "DEFAULT_SOLVER"]

#: cvxpy's interior-point QP solver; exact enough for margins and fast on these sizes.
DEFAULT_SOLVER = "CLARABEL"


def check_solver(solver: str) -> str:
    """Return the cvxpy solver name, or raise a ValueError listing the installed ones.

    The default (Clarabel, a declared dependency) is accepted without importing cvxpy, which
    takes about a second: constructing a learner stays cheap, and cvxpy loads at the first solve.
    """
    if isinstance(solver, str) and solver.upper() == DEFAULT_SOLVER:
        return DEFAULT_SOLVER
    import cvxpy as cp

    if not isinstance(solver, str) or solver.upper() not in cp.installed_solvers():
        raise ValueError(f"solver {solver!r} is not an installed cvxpy solver; installed: {cp.installed_solvers()}")
    return solver.upper()


@dataclass(frozen=True)
class ConstraintBlock:
    """Rows ``A @ w + slack[owner] >= b``: one block of eq. 3's constraints."""

    a: np.ndarray
    """(rows, n) constraint matrix."""
    b: np.ndarray
    """(rows,) right-hand sides (1 for greedy advice, the loss for path constraints)."""
    owner: np.ndarray
    """(rows,) index of the slack variable each row uses."""
    n_slacks: int
    """Number of slack variables (pieces of advice or demonstrations)."""

    def __post_init__(self) -> None:
        a = np.asarray(self.a, dtype=np.float64)
        b = np.asarray(self.b, dtype=np.float64)
        owner = np.asarray(self.owner, dtype=np.int64)
        if a.ndim != 2 or b.shape != (a.shape[0],) or owner.shape != (a.shape[0],):
            raise ValueError(f"inconsistent constraint block: a {a.shape}, b {b.shape}, owner {owner.shape}")
        if owner.size and (owner.min() < 0 or owner.max() >= self.n_slacks):
            raise ValueError(f"owner indices must lie in 0..{self.n_slacks - 1}")
        if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
            raise ValueError("constraint block contains NaN or infinite entries")
        object.__setattr__(self, "a", a)
        object.__setattr__(self, "b", b)
        object.__setattr__(self, "owner", owner)

    @property
    def n_rows(self) -> int:
        return int(self.a.shape[0])

    def slacks_needed(self, w: np.ndarray) -> np.ndarray:
        """The smallest slack per owner that satisfies the block at w (0 where satisfied)."""
        need = np.zeros(self.n_slacks)
        if self.n_rows:
            np.maximum.at(need, self.owner, self.b - self.a @ w)
        return need


@dataclass(frozen=True)
class QPSolution:
    """A solution of eq. 3."""

    w: np.ndarray
    """Reward weights."""
    xi: np.ndarray
    """Low-level slacks, one per piece of greedy advice."""
    eta: np.ndarray
    """High-level slacks, one per demonstration."""
    objective: float
    """Optimal objective value."""
    status: str
    """cvxpy status string."""
    seconds: float
    """Wall time of the solve, cvxpy's compilation included."""


def solve_margin_qp(
    n_features: int,
    low: ConstraintBlock | None,
    high: ConstraintBlock | None,
    *,
    c_low: float = 1.0,
    c_high: float = 1.0,
    nonpositive: bool = False,
    solver: str = DEFAULT_SOLVER,
    via_cvxpy: bool = False,
) -> QPSolution:
    """Solve eq. 3 for the given constraint blocks (either may be None or empty).

    With the default solver the problem goes to Clarabel directly (:func:`_solve_clarabel`):
    the same problem data cvxpy would hand it, so the same solution bit for bit, without
    cvxpy's compilation, which is most of the time of these small QPs. ``via_cvxpy=True`` (or
    any other solver) builds and solves the problem with cvxpy."""
    if c_low <= 0 or c_high <= 0 or not np.isfinite(c_low) or not np.isfinite(c_high):
        raise ValueError(f"C_l and C_h must be positive and finite, got c_low={c_low}, c_high={c_high}")
    solver = check_solver(solver)
    for name, blk in (("low", low), ("high", high)):
        if blk is not None and blk.n_rows and blk.a.shape[1] != n_features:
            raise ValueError(f"{name}-level constraints have {blk.a.shape[1]} features, expected {n_features}")
    if solver == DEFAULT_SOLVER and not via_cvxpy:
        return _solve_clarabel(n_features, low, high, c_low=c_low, c_high=c_high, nonpositive=nonpositive)
    import cvxpy as cp  # here, not at the top: it is most of a cold `import hal_learn.qp`

    w = cp.Variable(n_features)
    objective = 0.5 * cp.sum_squares(w)
    cons = []
    slacks = {}
    for name, blk, c in (("low", low, c_low), ("high", high, c_high)):
        if blk is None or blk.n_slacks == 0:
            slacks[name] = None
            continue
        s = cp.Variable(blk.n_slacks, nonneg=True)
        slacks[name] = s
        objective = objective + c * cp.sum(s)
        if blk.n_rows:
            # One sparse selection matrix maps each row to its slack: a single vectorised
            # constraint compiles far faster in cvxpy than one constraint per row.
            sel = sp.csr_array((np.ones(blk.n_rows), (np.arange(blk.n_rows), blk.owner)), shape=(blk.n_rows, blk.n_slacks))
            cons.append(blk.a @ w + sel @ s >= blk.b)
    if nonpositive:
        cons.append(w <= 0)
    prob = cp.Problem(cp.Minimize(objective), cons)
    t0 = time.perf_counter()
    try:
        prob.solve(solver=solver)
    except cp.error.SolverError as exc:  # cvxpy's own words name neither the cause nor the knobs
        raise RuntimeError(
            f"the margin QP did not solve ({exc}); with c_low={c_low:g}, c_high={c_high:g}: very large "
            f"penalties or badly scaled features are the usual cause"
        ) from None
    seconds = time.perf_counter() - t0
    if prob.status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) or w.value is None:
        raise RuntimeError(f"the margin QP did not solve: status {prob.status!r} with solver {solver}")
    wv = np.asarray(w.value, dtype=np.float64)
    if nonpositive:
        # Interior-point solutions sit a hair inside the bound; clip the rounding so rewards
        # are exactly <= 0 for the planners.
        wv = np.minimum(wv, 0.0)
    xi = np.zeros(0) if slacks["low"] is None else np.maximum(np.asarray(slacks["low"].value), 0.0)
    eta = np.zeros(0) if slacks["high"] is None else np.maximum(np.asarray(slacks["high"].value), 0.0)
    return QPSolution(w=wv, xi=xi, eta=eta, objective=float(prob.value), status=str(prob.status), seconds=seconds)


def _solve_clarabel(
    n_features: int, low: ConstraintBlock | None, high: ConstraintBlock | None, *, c_low: float, c_high: float, nonpositive: bool
) -> QPSolution:
    """Eq. 3 handed to Clarabel as cvxpy 1.x hands it over (its CvxAttr2Constr and
    ConeMatrixStuffing reductions), so that Clarabel returns the solution of the cvxpy path
    bit for bit (tests/test_learners.py compares the two):

        min 1/2 x' P x + q' x   s.t.  A x + s = b,  s >= 0,     x = [w, xi, eta]

    with P = I on w, q = (0, C_l, C_h) and the rows of A, b, in cvxpy's order: the slacks'
    nonnegativity (-x_slack <= 0), each block's rows A w + S slack >= b as -A w - S slack <= -b
    (S maps a row to its slack), then w <= 0. The objective is evaluated from the solution the
    way cvxpy's Problem.value is: 1/2 sum(w^2) + C_l sum(xi) + C_h sum(eta), in that order,
    with the slacks projected onto xi, eta >= 0 as cvxpy projects its nonneg variables."""
    import clarabel

    blocks = [(name, blk, float(c)) for name, blk, c in (("low", low, c_low), ("high", high, c_high)) if blk is not None and blk.n_slacks > 0]
    n = int(n_features)
    m = sum(blk.n_slacks for _, blk, _ in blocks)
    q = np.concatenate([np.zeros(n)] + [np.full(blk.n_slacks, c) for _, blk, c in blocks])
    P = sp.csc_array((np.ones(n), (np.arange(n), np.arange(n))), shape=(n + m, n + m))
    # A as (row, column, value) triplets; one COO -> CSC conversion sorts them into the
    # canonical CSC that cvxpy's stuffing produces (zeros of the blocks left out, as there).
    rows, cols, vals, rhs = [np.arange(m)], [n + np.arange(m)], [-np.ones(m)], [np.zeros(m)]
    row0, first = m, 0
    for _, blk, _ in blocks:
        if blk.n_rows:
            r, c = np.nonzero(blk.a)
            rows += [row0 + r, row0 + np.arange(blk.n_rows)]
            cols += [c, n + first + blk.owner]
            vals += [-blk.a[r, c], -np.ones(blk.n_rows)]
            rhs.append(-blk.b)
            row0 += blk.n_rows
        first += blk.n_slacks
    if nonpositive:
        rows.append(row0 + np.arange(n))
        cols.append(np.arange(n))
        vals.append(np.ones(n))
        rhs.append(np.zeros(n))
        row0 += n
    A = sp.csc_array((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(row0, n + m))
    b = np.concatenate(rhs)
    cones = [clarabel.NonnegativeConeT(A.shape[0])] if A.shape[0] else []
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    t0 = time.perf_counter()
    result = clarabel.DefaultSolver(sp.triu(P).tocsc(), q, A, b, cones, settings).solve()
    seconds = time.perf_counter() - t0
    status = {"Solved": "optimal", "AlmostSolved": "optimal_inaccurate"}.get(str(result.status))
    if status is None:
        if str(result.status) in ("PrimalInfeasible", "DualInfeasible", "AlmostPrimalInfeasible", "AlmostDualInfeasible", "MaxIterations", "MaxTime"):
            raise RuntimeError(f"the margin QP did not solve: status {str(result.status)!r} with solver {DEFAULT_SOLVER}")
        raise RuntimeError(
            f"the margin QP did not solve (Clarabel: {result.status}); with c_low={c_low:g}, c_high={c_high:g}: very "
            f"large penalties or badly scaled features are the usual cause"
        )
    x = np.asarray(result.x, dtype=np.float64)
    w = x[:n]
    slack = {}
    first = n
    objective = 0.5 * (np.square(w).sum() / 1.0)
    for name, blk, c in blocks:
        # cvxpy projects a nonneg variable's value onto its domain (Leaf.project).
        slack[name] = np.maximum(x[first : first + blk.n_slacks], 0.0)
        objective = objective + c * np.sum(slack[name])
        first += blk.n_slacks
    wv = np.minimum(w, 0.0) if nonpositive else w.copy()
    xi = slack.get("low", np.zeros(0))
    eta = slack.get("high", np.zeros(0))
    return QPSolution(w=wv, xi=xi, eta=eta, objective=float(objective), status=status, seconds=seconds)
