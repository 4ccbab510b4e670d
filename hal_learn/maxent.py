"""Maximum causal entropy IRL over the sparse TabularMDP (finite horizon and discounted).

The model (Ziebart, Bagnell & Dey 2010, "Modeling interaction via the principle of maximum
causal entropy"; Ziebart 2010, PhD thesis, ch. 6 and 9): among all policies whose expected
feature counts match the expert's, take the one of maximum causal entropy. Its dual is the
soft Bellman recursion (thesis eqs. 9.1-9.3, the ones imitation's ``mce_partition_fh`` cites),
with a state reward R(s) = w . phi(s):

    Q_t(s, a) = R(s) + gamma * sum_s' P(s' | s, a) V_{t+1}(s')                     (9.1)
    V_t(s)    = softmax_a Q_t(s, a) = log sum_a exp Q_t(s, a)                       (9.2)
    pi_t(a|s) = exp(Q_t(s, a) - V_t(s))                                             (9.3)

computed in log space with the max subtracted before ``exp`` (log-sum-exp), so rewards of any
size neither overflow nor underflow. Conventions of this suite (``hal_envs.tabular``):

- terminal (goal) states end the episode after their own reward: V_t(g) = R(g), no choice,
  no entropy after it (as in Ziebart et al. 2008's paths that end at the goal);
- finite horizon H: V_H(s) = R(s) at goals. With ``reach_goal=True`` (default) V_H = -inf
  elsewhere, so the model is a distribution over the paths that reach a goal within H actions
  (Ziebart et al. 2008, "Maximum Entropy Inverse Reinforcement Learning", Algorithm 1, with a
  fixed number of backward iterations); ``reach_goal=False`` lets paths end anywhere at H (the
  padded finite-horizon process of imitation's MCE-IRL);
- no horizon: the stationary fixed point, discounted (gamma < 1, all paths) or undiscounted
  (gamma = 1, paths to a goal; finite only where costs outweigh the entropy of wandering).

The occupancy measure D_t(s) (thesis Algorithm 9.3's forward pass) pushes the start
distribution D through pi_t; visits sum gamma^t D_t, terminal states counted once. The learning
problem is the dual (thesis Theorem 6.8 and eq. 6.15): for demonstrations i with discounted
feature counts mu_E^(i),

    minimise  f(w) = sum_i [ E_{s0 ~ D_i} V_0^(i)(s0) - w . mu_E^(i) ] + l2 / 2 ||w||^2,
    gradient  grad f = sum_i [ mu^(i)(w) - mu_E^(i) ] + l2 w,

with mu^(i)(w) = visits^(i) @ Phi. On a deterministic MDP f is the negative log-likelihood of
the demonstrated paths (log pi_t telescopes to w . mu_E - V_0(s0)), so the L2 term is a Gaussian
prior and f is convex. Minimised by L-BFGS-B (``scipy.optimize``; bounds give the optional
w <= 0 prior), stopping when the projected gradient's largest entry is below
``tol * (1 + max_i |mu_E^(i)|_inf)``, a relative feature-count mismatch.

Everything is sparse: deterministic MDPs gather successor values through their (A, S) table of
next states, stochastic ones use the per-action CSR matrices; no S x A x S tensor is built (for
imitation's dense tools there is :func:`hal_envs.tabular.to_dense`). A finite-horizon pass keeps
the (H + 1, S) soft values (36 MB for the paper's 111 x 111 grid at H = 433) and recomputes
pi_t in the forward pass rather than storing (H, S, A) policies.

Speed. A deterministic demonstration with a horizon is renumbered by distance from its start
(:class:`_Band`) so time t touches only the states a path can occupy. Undiscounted,
goal-reaching ones (the suite's default) then run a compiled kernel
(:mod:`hal_learn._maxent_kernels`, numba): the same recursions in scaled exponential space with
a Dijkstra potential, one exp per edge and evaluation instead of per edge and time step, over
the *diamond* of states at most t steps from the start and H - t from the goal. It is exact up
to rounding (it hands an evaluation back to the log-space reference :func:`_banded_passes`
whenever a live value would underflow); on the 111 x 111 grid it is ~10x faster than the
reference (``benchmarks/bench_maxent.py``).

Greedy advice enters the same likelihood as a horizon-one MaxEnt choice (a conditional logit,
:func:`choice_nll`): the chosen state against its alternatives, one step deep.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Iterable, Sequence

import numpy as np
import scipy.sparse as sp
from scipy.sparse import linalg as spla

from hal_envs.tabular import HORIZON_FACTOR, TabularMDP, check_reward, check_weights, planning_horizon, values_converged
from hal_learn._fitted import FittedWeights
from hal_learn.advice import GreedyAdvice, PathDemo
from hal_learn.rewards import LinearReward

__all__ = [
    "SoftValues",
    "soft_value_iteration",
    "soft_policy",
    "mce_occupancy",
    "demo_problem",
    "DemoProblem",
    "maxent_objective",
    "IterationRecord",
    "LikelihoodFitResult",
    "minimise_lbfgs",
    "ChoiceSet",
    "choice_nll",
    "MaxEntIRL",
]


@dataclass(frozen=True, eq=False)
class SoftValues:
    """Soft values V of eq. 9.2 for one reward, and what produced them."""

    values: np.ndarray
    """(H + 1, S) with a horizon (row t is V_t), else (S,) stationary."""
    reward: np.ndarray
    """R(s) they were computed for, (S,)."""
    terminal: np.ndarray
    """Boolean mask of the states that end an episode."""
    horizon: int | None
    """H, or None for the stationary fixed point."""
    discount: float
    """gamma."""
    iterations: int
    """Backups performed (H for a finite horizon)."""
    converged: bool
    """False if the stationary iteration stopped at max_iter (or diverged) before tol."""

    def log_partition(self, start: np.ndarray) -> float:
        """E_{s0 ~ start}[V_0(s0)]: the log partition function of the path distribution."""
        v0 = self.values[0] if self.horizon is not None else self.values
        mass = np.flatnonzero(start > 0)
        return float(start[mass] @ v0[mass])


def _terminal_mask(mdp: TabularMDP, goals: Sequence[int] | np.ndarray | None) -> np.ndarray:
    if goals is None:
        return mdp.terminal
    ids = np.unique(np.asarray(goals, dtype=np.int64).ravel())
    if ids.size == 0 or ids.min() < 0 or ids.max() >= mdp.n_states:
        raise ValueError(f"goals must be a non-empty set of state ids in 0..{mdp.n_states - 1}")
    mask = np.zeros(mdp.n_states, dtype=bool)
    mask[ids] = True
    return mask


def _logsumexp_rows(q: np.ndarray, out: np.ndarray, scratch: np.ndarray) -> np.ndarray:
    """log sum_a exp q[a, s] over the first axis of an (A, S) array, stable for -inf entries."""
    np.max(q, axis=0, out=out)
    # A state whose every action leads to -inf keeps -inf: shift its column by a finite number
    # (exp(-inf) = 0, log 0 = -inf) instead of by -inf, which would give -inf - -inf = nan.
    np.maximum(out, -1e300, out=out)
    np.subtract(q, out, out=scratch)
    np.exp(scratch, out=scratch)
    s = scratch.sum(axis=0)
    with np.errstate(divide="ignore"):
        np.log(s, out=s)
    s += out
    return s


def _successor_values(mdp: TabularMDP, v: np.ndarray, table: np.ndarray | None, out: np.ndarray) -> np.ndarray:
    """E[V(s') | s, a] as an (A, S) array (a gather for deterministic MDPs)."""
    if table is not None:
        return np.take(v, table, out=out)
    finite = np.isfinite(v)
    for a, m in enumerate(mdp.transitions):
        if finite.all():
            out[a] = m @ v
        else:
            # -inf successors: E[V] is -inf wherever one has positive probability.
            vf = np.where(finite, v, 0.0)
            out[a] = m @ vf
            out[a][(m @ (~finite).astype(np.float64)) > 0] = -np.inf
    return out


def _check_discount(discount: float) -> float:
    if not 0.0 < discount <= 1.0 or not np.isfinite(discount):
        raise ValueError(f"discount must lie in (0, 1], got {discount}")
    return float(discount)


def soft_value_iteration(
    mdp: TabularMDP,
    reward: np.ndarray,
    *,
    horizon: int | None = None,
    discount: float = 1.0,
    goals: Sequence[int] | np.ndarray | None = None,
    reach_goal: bool = True,
    tol: float = 1e-10,
    max_iter: int = 100_000,
) -> SoftValues:
    """Soft Bellman backups (eqs. 9.1-9.2) for a state reward; see the module docstring.

    Args:
        mdp: the MDP\\R.
        reward: R(s), one value per state.
        horizon: H (actions); None for the stationary fixed point.
        discount: gamma in (0, 1]; without a horizon, gamma = 1 iterates from V = -inf off the
            goals (iterate k is the log-sum over paths that reach a goal within k steps) and
            converges only where that sum is finite.
        goals: states that end an episode, replacing the MDP's terminal states.
        reach_goal: with a horizon, count only paths that reach a goal within it.
        tol, max_iter: stationary iteration stops when no value moves by more than tol.
    """
    r = check_reward(mdp, reward)
    gamma = _check_discount(discount)
    term = _terminal_mask(mdp, goals)
    term_ids = np.flatnonzero(term)
    table = np.ascontiguousarray(mdp.next_states.T) if mdp.next_states is not None else None
    succ = np.empty((mdp.n_actions, mdp.n_states))
    scratch = np.empty_like(succ)
    shift = np.empty(mdp.n_states)
    if horizon is not None:
        if int(horizon) != horizon or horizon < 0:
            raise ValueError(f"horizon must be an integer >= 0, got {horizon}")
        h = int(horizon)
        if reach_goal and not term.any():
            raise ValueError("reach_goal=True needs at least one goal (terminal) state")
        values = np.empty((h + 1, mdp.n_states))
        values[h] = np.where(term, r, -np.inf) if reach_goal else r
        for t in range(h - 1, -1, -1):
            q = _successor_values(mdp, values[t + 1], table, succ)
            if gamma != 1.0:
                q *= gamma
            v = _logsumexp_rows(q, shift, scratch)
            v += r
            v[term_ids] = r[term_ids]
            values[t] = v
        return SoftValues(values, r, term, h, gamma, h, True)
    if gamma == 1.0 and not term.any():
        raise ValueError("undiscounted soft value iteration needs at least one goal (terminal) state")
    v = np.where(term, r, -np.inf) if gamma == 1.0 else r.copy()
    converged = False
    it = 0
    for it in range(1, max_iter + 1):
        q = _successor_values(mdp, v, table, succ)
        if gamma != 1.0:
            q *= gamma
        new = _logsumexp_rows(q, shift, scratch)
        new += r
        new[term_ids] = r[term_ids]
        if np.any(new == np.inf) or np.any(np.isnan(new)):
            v = new
            break  # the partition function diverges (entropy outweighs the costs)
        if values_converged(new, v, tol):
            v = new
            converged = True
            break
        v = new
    return SoftValues(v, r, term, None, gamma, it, converged)


def _policy_at(mdp: TabularMDP, soft: SoftValues, t: int | None, table: np.ndarray | None, succ: np.ndarray) -> np.ndarray:
    """pi_t(a | s) of eq. 9.3 as an (A, S) array; 0 where V_t(s) = -inf and at terminal states."""
    if soft.horizon is not None:
        nxt, cur = soft.values[t + 1], soft.values[t]
    else:
        nxt = cur = soft.values
    q = _successor_values(mdp, nxt, table, succ)
    if soft.discount != 1.0:
        q *= soft.discount
    with np.errstate(invalid="ignore"):
        q += soft.reward - cur
        np.exp(q, out=q)
    q[:, ~np.isfinite(cur) | soft.terminal] = 0.0
    np.nan_to_num(q, copy=False, nan=0.0)
    return q


def soft_policy(mdp: TabularMDP, soft: SoftValues, t: int = 0) -> np.ndarray:
    """The maximum causal entropy policy pi_t(a | s) (eq. 9.3), shape (S, A).

    Rows of terminal states and of states that cannot reach a goal in time are zero.
    """
    if soft.horizon is not None and not 0 <= t < soft.horizon:
        raise ValueError(f"t must lie in 0..{soft.horizon - 1}, got {t}")
    table = np.ascontiguousarray(mdp.next_states.T) if mdp.next_states is not None else None
    succ = np.empty((mdp.n_actions, mdp.n_states))
    return _policy_at(mdp, soft, t if soft.horizon is not None else None, table, succ).T.copy()


@dataclass(frozen=True, eq=False)
class Occupancy:
    """Visitation of the MaxEnt policy (thesis Algorithm 9.3)."""

    visits: np.ndarray
    """(S,) expected discounted visits sum_t gamma^t D_t(s)."""
    per_time: np.ndarray | None
    """(H + 1, S) state distributions D_t, when asked for (finite horizons only)."""


def mce_occupancy(
    mdp: TabularMDP, soft: SoftValues, *, start: np.ndarray | None = None, per_time: bool = False
) -> Occupancy:
    """Forward pass: D_0 = start, D_{t+1}(s') = sum_{s live, a} D_t(s) pi_t(a|s) P(s'|s,a).

    Terminal states keep the mass that reaches them and are counted once (the episode ends).
    Stationary policies are solved exactly: (I - gamma P_pi^T) d = D on live states (sparse LU).
    """
    d0 = mdp.start if start is None else np.asarray(start, dtype=np.float64)
    if d0.shape != (mdp.n_states,):
        raise ValueError(f"start must have shape ({mdp.n_states},), got {d0.shape}")
    table = np.ascontiguousarray(mdp.next_states.T) if mdp.next_states is not None else None
    succ = np.empty((mdp.n_actions, mdp.n_states))
    live = ~soft.terminal
    if soft.horizon is None:
        pi = _policy_at(mdp, soft, None, table, succ)
        p_pi = _policy_transition(mdp, pi, table)
        mat = sp.identity(mdp.n_states, format="csr") - soft.discount * sp.diags_array(live.astype(np.float64)) @ p_pi
        visits = spla.spsolve(sp.csc_array(mat.T), d0)
        return Occupancy(np.asarray(visits), None)
    h = soft.horizon
    d = d0.copy()
    visits = d.copy()
    rows = np.zeros((h + 1, mdp.n_states)) if per_time else None
    if rows is not None:
        rows[0] = d
    flat = table.ravel() if table is not None else None
    weight = 1.0
    shift = np.empty(mdp.n_states)
    for t in range(h):
        # D_t(s) pi_t(a|s) = exp(gamma E[V_{t+1}] + R(s) - V_t(s) + log D_t(s)): one exp per
        # (s, a), and states without mass (D_t = 0, terminal ones included) give exp(-inf) = 0.
        # (A state with mass but V_t = -inf cannot reach a goal in time: it has no policy.)
        mass = live & (d > 0) & np.isfinite(soft.values[t])
        shift.fill(-np.inf)
        shift[mass] = soft.reward[mass] - soft.values[t][mass] + np.log(d[mass])
        q = _successor_values(mdp, soft.values[t + 1], table, succ)
        if soft.discount != 1.0:
            q *= soft.discount
        q += shift
        np.exp(q, out=q)
        if flat is not None:
            d = np.bincount(flat, weights=q.ravel(), minlength=mdp.n_states)
        else:
            d = sum(m.T @ q[a] for a, m in enumerate(mdp.transitions))
        weight *= soft.discount
        visits += weight * d
        if rows is not None:
            rows[t + 1] = d
    return Occupancy(visits, rows)


def _policy_transition(mdp: TabularMDP, pi: np.ndarray, table: np.ndarray | None) -> sp.csr_array:
    """P_pi[s, s'] = sum_a pi(a|s) P(s'|s,a) for an (A, S) policy."""
    n = mdp.n_states
    if table is not None:
        rows = np.tile(np.arange(n), mdp.n_actions)
        return sp.csr_array((pi.ravel(), (rows, table.ravel())), shape=(n, n))
    out = sp.csr_array((n, n))
    for a, m in enumerate(mdp.transitions):
        out = out + sp.diags_array(pi[a]) @ m
    return sp.csr_array(out)


# --- learning ---------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class DemoProblem:
    """One demonstration as a MaxEnt likelihood term: its MDP, endpoints, horizon and counts."""

    mdp: TabularMDP
    start: np.ndarray
    """Start distribution: all mass on the path's first state."""
    goals: np.ndarray
    """The path's last state (the episode ends there, as PathDemo's constraint reads it)."""
    horizon: int | None
    """H: planning_horizon between the endpoints (at least the path's length); None stationary."""
    discount: float
    expert_features: np.ndarray
    """mu_E = sum_t gamma^t phi(s_t) along the path."""
    band: "_Band | None" = None
    """The renumbered problem for the fast passes (deterministic MDPs with a horizon)."""


def demo_problem(
    demo: PathDemo, *, discount: float = 1.0, horizon_factor: float | None = HORIZON_FACTOR
) -> DemoProblem:
    """A PathDemo's MaxEnt term. ``horizon_factor=None`` uses the stationary model."""
    gamma = _check_discount(discount)
    path = demo.path
    start = np.zeros(demo.mdp.n_states)
    start[int(path[0])] = 1.0
    goals = np.asarray([int(path[-1])], dtype=np.int64)
    h = None
    if horizon_factor is not None:
        h = max(demo.n_actions, planning_horizon(demo.mdp, int(path[0]), goals, factor=horizon_factor))
    weights = gamma ** np.arange(path.size)
    mu = weights @ demo.mdp.features[path]
    band = _band(demo.mdp, int(path[0]), goals, h) if (h is not None and demo.mdp.is_deterministic) else None
    return DemoProblem(demo.mdp, start, goals, h, gamma, mu, band)


@dataclass(frozen=True, eq=False)
class _Band:
    """A deterministic finite-horizon problem renumbered by distance from its start.

    Ordering states by d0(s), the fewest steps from the start, makes {s : d0(s) <= t}, the only
    states a path from the start can occupy at time t, a prefix [0, n_t) of the new numbering.
    The passes then touch V_t and D_t on that prefix only: exact (no path uses the rest) and,
    for a demonstration whose goal is near its start, far less work than S x H.
    """

    order: np.ndarray
    """New index -> original state, for the n_H states reachable within H."""
    table: np.ndarray
    """(n_H, A) successors in the new numbering (state-major, so a prefix is one block)."""
    counts: np.ndarray
    """n_t for t = 0..H."""
    features: np.ndarray
    """(n_H, n) Phi in the new numbering."""
    goal: np.ndarray
    """(n_H,) goal mask in the new numbering."""
    start: int
    """The start state's new index (0)."""
    first: np.ndarray
    """(H + 1,) the smallest index of a state that can carry a path at time t (counts[t] if none)."""
    last: np.ndarray
    """(n_H,) the last time a state can still reach a goal, H - (fewest steps to one); -1 if it
    cannot within H. At time t only states with index < n_t and last >= t carry a path."""
    pred_ptr: np.ndarray
    """CSR pointers of the reversed graph (predecessors of each state, within the band)."""
    pred_idx: np.ndarray
    """CSR indices of the reversed graph (one entry per edge, duplicates kept)."""
    pred_src: np.ndarray
    """(n_H, P) the predecessors of each state padded to the largest in-degree P with n_H."""
    pred_via: np.ndarray
    """(n_H, P) the edge s * A + a behind each entry of pred_src, padded with n_H * A."""


def _band(mdp: TabularMDP, start: int, goals: np.ndarray, horizon: int) -> _Band:
    from scipy.sparse import csgraph

    n = mdp.n_states
    src = np.repeat(np.arange(n), mdp.n_actions)
    graph = sp.csr_array((np.ones(src.size), (src, mdp.next_states.ravel())), shape=(n, n))
    d0 = csgraph.dijkstra(graph, directed=True, indices=start, unweighted=True)
    order = np.argsort(d0, kind="stable")
    dist = d0[order]
    keep = int(np.searchsorted(dist, horizon, side="right"))
    order = order[:keep]
    inv = np.full(n, -1, dtype=np.int64)
    inv[order] = np.arange(keep)
    table = np.ascontiguousarray(inv[mdp.next_states[order]])
    counts = np.searchsorted(dist[:keep], np.arange(horizon + 1), side="right")
    goal = np.zeros(keep, dtype=bool)
    goal[inv[goals][inv[goals] >= 0]] = True
    # The reversed band graph, one entry per edge (s, a) -> s' (CSR by s', carrying s * A + a):
    # the steps to the goal (the diamond) and the compiled kernel's Dijkstra and forward pull.
    edge = np.flatnonzero(table.ravel() >= 0)
    dst = table.ravel()[edge]
    by_dst = np.argsort(dst, kind="stable")
    pred_edge = edge[by_dst].astype(np.int64)
    pred_idx = pred_edge // mdp.n_actions
    pred_ptr = np.searchsorted(dst[by_dst], np.arange(keep + 1)).astype(np.int64)
    to_goal = np.full(keep, np.inf)
    if goal.any():
        rev = sp.csr_array((np.ones(pred_idx.size), pred_idx, pred_ptr), shape=(keep, keep))
        to_goal = csgraph.dijkstra(rev, directed=True, indices=np.flatnonzero(goal), unweighted=True, min_only=True)
    last = np.where(to_goal <= horizon, horizon - np.minimum(to_goal, horizon), -1).astype(np.int64)
    # The same as a padded (n_H, max in-degree) table for the forward pull (fixed-width loops):
    # padding points at the sentinel state n_H and the sentinel edge n_H * A, both weight 0.
    degree = np.diff(pred_ptr)
    width = int(degree.max()) if keep else 0
    slot = np.arange(pred_idx.size) - np.repeat(pred_ptr[:-1], degree)
    row = np.repeat(np.arange(keep), degree)
    pred_src = np.full((keep, width), keep, dtype=np.int64)
    pred_via = np.full((keep, width), keep * mdp.n_actions, dtype=np.int64)
    pred_src[row, slot] = pred_idx
    pred_via[row, slot] = pred_edge
    first = np.array([next(iter(np.flatnonzero(last[:k] >= t)), k) for t, k in enumerate(counts)], dtype=np.int64)
    return _Band(order, table, counts, mdp.features[order], goal, int(inv[start]), first, last, pred_ptr, pred_idx, pred_src, pred_via)


def _banded_passes(band: _Band, r: np.ndarray, horizon: int, discount: float, reach_goal: bool) -> tuple[float, np.ndarray]:
    """(log Z, expected feature counts) by the two passes of the module docstring on a band.

    The successor table is state-major, (n_H, A), so the states of time t are one contiguous
    block: one gather and one scatter (bincount) per step, reductions over the A columns.
    """
    h = horizon
    table = band.table
    n_actions = table.shape[1]
    n_h = band.counts[h]
    goal = band.goal
    values = np.full((h + 1, n_h), -np.inf)
    values[h] = np.where(goal, r, -np.inf) if reach_goal else r
    goal_ids = np.flatnonzero(goal)
    with np.errstate(divide="ignore", invalid="ignore"):
        for t in range(h - 1, -1, -1):
            n = band.counts[t]
            q = values[t + 1][table[:n]]
            if discount != 1.0:
                q *= discount
            top = q[:, 0].copy()
            for a in range(1, n_actions):
                np.maximum(top, q[:, a], out=top)
            # Columns whose every entry is -inf keep -inf (shift by a finite number, see above).
            np.maximum(top, -1e300, out=top)
            q -= top[:, None]
            np.exp(q, out=q)
            total = q[:, 0].copy()
            for a in range(1, n_actions):
                total += q[:, a]
            np.log(total, out=total)
            total += top
            total += r[:n]
            g = goal_ids[goal_ids < n]
            total[g] = r[g]
            values[t, :n] = total
        log_z = float(values[0, band.start])
        if not np.isfinite(log_z):
            return log_z, np.full(band.features.shape[1], np.nan)
        d = np.ones(1)
        visits = np.zeros(n_h)
        visits[0] = 1.0
        weight = 1.0
        for t in range(h):
            n, n1 = band.counts[t], band.counts[t + 1]
            shift = np.where((d > 0) & ~goal[:n], r[:n] - values[t, :n] + np.log(d), -np.inf)
            q = values[t + 1][table[:n]]
            if discount != 1.0:
                q *= discount
            q += shift[:, None]
            np.exp(q, out=q)
            d = np.bincount(table[:n].ravel(), weights=q.ravel(), minlength=n1)
            weight *= discount
            visits[:n1] += weight * d
    return log_z, visits @ band.features


_KERNELS: list = []


def _kernels():
    """The compiled kernels (hal_learn._maxent_kernels), or None where numba is missing."""
    if not _KERNELS:
        try:
            from hal_learn import _maxent_kernels
        except ImportError:  # numba is a dependency; without it the numpy reference runs
            _maxent_kernels = None
        _KERNELS.append(_maxent_kernels)
    return _KERNELS[0]


BACKENDS = ("auto", "numba", "numpy")


def _check_backend(backend: str) -> str:
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
    if backend == "numba" and _kernels() is None:
        raise ValueError("backend='numba' needs numba (pip install numba); 'auto' falls back to numpy")
    return backend


_WORK: dict = {}


def _work_array(rows: int, cols: int) -> np.ndarray:
    """A (rows, cols) scratch array for the kernel, reused across calls in this process: a fresh
    36 MB array per evaluation (the 111 x 111 grid) costs as much in page faults as the passes."""
    need = rows * cols
    buf = _WORK.get("buf")
    if buf is None or buf.size < need:
        buf = _WORK["buf"] = np.empty(need)
    return buf[:need].reshape(rows, cols)


def _fast_banded_passes(band: _Band, r: np.ndarray, horizon: int) -> tuple[float, np.ndarray] | None:
    """The compiled scaled-exponential passes (hal_learn._maxent_kernels) for gamma = 1 and
    paths that reach the goal; None where a live value would underflow (then the caller runs
    the log-space reference)."""
    k = _kernels()
    phi = k.potential(band.pred_ptr, band.pred_idx, np.maximum(-r, 0.0), band.goal, r)
    work = _work_array(horizon + 1, band.table.shape[0])
    ok, log_z, visits = k.exp_passes(
        band.table, band.counts, band.first, band.last, band.goal, r, phi, band.pred_src, band.pred_via, band.start, horizon, work
    )
    if not ok:
        return None
    return float(log_z), visits @ band.features


def maxent_objective(
    w: np.ndarray, problems: Sequence[DemoProblem], *, l2: float = 0.0, reach_goal: bool = True, backend: str = "auto"
) -> tuple[float, np.ndarray]:
    """f(w) and grad f(w) of the dual (module docstring) summed over the demonstrations.

    Deterministic finite-horizon problems take the banded passes (:class:`_Band`, exact):
    with ``backend`` "auto" or "numba", undiscounted goal-reaching ones run the compiled
    kernel of :mod:`hal_learn._maxent_kernels` (the same passes in scaled exponential space,
    falling back to the reference where a value would underflow); "numpy" always runs the
    log-space reference :func:`_banded_passes`. The others take :func:`soft_value_iteration`
    and :func:`mce_occupancy` on the whole MDP.
    """
    backend = _check_backend(backend)
    fast = backend != "numpy" and reach_goal and _kernels() is not None
    w = np.asarray(w, dtype=np.float64)
    f = 0.5 * l2 * float(w @ w)
    g = l2 * w.copy()
    for p in problems:
        if p.band is not None:
            r = p.band.features @ w
            out = _fast_banded_passes(p.band, r, p.horizon) if (fast and p.discount == 1.0) else None
            log_z, mu = out if out is not None else _banded_passes(p.band, r, p.horizon, p.discount, reach_goal)
            if not np.isfinite(log_z):
                return np.inf, np.full_like(w, np.nan)
        else:
            soft = soft_value_iteration(p.mdp, p.mdp.features @ w, horizon=p.horizon, discount=p.discount, goals=p.goals, reach_goal=reach_goal)
            log_z = soft.log_partition(p.start)
            if not np.isfinite(log_z) or (p.horizon is None and not soft.converged):
                return np.inf, np.full_like(w, np.nan)
            mu = mce_occupancy(p.mdp, soft, start=p.start).visits @ p.mdp.features
        f += log_z - float(w @ p.expert_features)
        g += mu - p.expert_features
    return f, g


@dataclass(frozen=True)
class IterationRecord:
    """One L-BFGS iteration."""

    iteration: int
    """1-based."""
    objective: float
    """f(w) after the iteration."""
    gradient_norm: float
    """Largest entry of the projected gradient."""
    seconds: float
    """Wall time since the fit started."""


@dataclass(frozen=True)
class LikelihoodFitResult:
    """What a likelihood learner (MaxEnt IRL, behaviour cloning) reports after fitting; the
    counterpart of HAL's :class:`~hal_learn.hal.FitResult`."""

    w: np.ndarray
    """Learned weights."""
    iterations: int
    """Optimiser iterations."""
    evaluations: int
    """Objective and gradient evaluations (each one backward + forward pass per demonstration)."""
    converged: bool
    """True if the projected gradient fell below the tolerance (L-BFGS-B's own test)."""
    message: str
    """The optimiser's stopping message."""
    objective: float
    """Final f(w): negative log-likelihood plus the L2 term."""
    gradient_norm: float
    """Largest entry of the final projected gradient."""
    tolerance: float
    """The absolute gradient tolerance the fit used."""
    seconds: float
    """Total fit time."""
    history: tuple[IterationRecord, ...] = field(default=())
    """Per-iteration record."""

    @property
    def seconds_per_evaluation(self) -> float:
        return self.seconds / max(1, self.evaluations)

    def summary(self) -> dict:
        """The JSON-ready fields a leaderboard row keeps."""
        return {
            "iterations": int(self.iterations),
            "evaluations": int(self.evaluations),
            "converged": bool(self.converged),
            "objective": round(float(self.objective), 6),
            "gradient_norm": round(float(self.gradient_norm), 9),
            "fit_seconds": self.seconds,
        }


def _projected_gradient(w: np.ndarray, g: np.ndarray, nonpositive: bool) -> np.ndarray:
    """L-BFGS-B's projected gradient (Byrd, Lu, Nocedal and Zhu 1995; scipy's pgtol test):
    P(w - g) - w with P the projection onto w <= 0. At the bound a negative gradient points out
    of the feasible set and counts 0; within |g_k| of the bound only the distance to it counts
    (the first release compared the raw gradient there, so a fit L-BFGS-B had stopped as
    converged, a weight 1e-3 below 0, read as not converged)."""
    if not nonpositive:
        return g
    return np.minimum(w - g, 0.0) - w


def minimise_lbfgs(fun, n: int, *, nonpositive: bool, tol: float, max_iter: int, x0: np.ndarray | None = None) -> LikelihoodFitResult:
    """Minimise a smooth convex ``fun(w) -> (f, grad)`` with L-BFGS-B (scipy), w <= 0 optionally.

    ``tol`` is the absolute bound on the projected gradient's largest entry (pgtol).
    """
    from scipy.optimize import minimize

    t0 = time.perf_counter()
    history: list[IterationRecord] = []
    evals = [0]
    last: dict = {}

    def wrapped(w: np.ndarray) -> tuple[float, np.ndarray]:
        evals[0] += 1
        f, g = fun(w)
        last["w"], last["f"], last["g"] = w.copy(), f, g
        return f, g

    def callback(w: np.ndarray) -> None:
        g = last.get("g") if np.array_equal(last.get("w"), w) else wrapped(w)[1]
        history.append(IterationRecord(len(history) + 1, float(last["f"]), float(np.max(np.abs(_projected_gradient(w, g, nonpositive)))), time.perf_counter() - t0))

    x0 = np.zeros(n) if x0 is None else np.asarray(x0, dtype=np.float64)
    res = minimize(
        wrapped,
        x0,
        jac=True,
        method="L-BFGS-B",
        bounds=[(None, 0.0)] * n if nonpositive else None,
        callback=callback,
        options={"maxiter": int(max_iter), "gtol": float(tol), "ftol": 0.0, "maxcor": 20},
    )
    w = np.asarray(res.x, dtype=np.float64)
    if np.array_equal(last.get("w"), w):
        f, g = last["f"], last["g"]
    else:
        f, g = fun(w)
        evals[0] += 1
    pg = float(np.max(np.abs(_projected_gradient(w, g, nonpositive)))) if n else 0.0
    return LikelihoodFitResult(
        w=w,
        iterations=int(res.nit),
        evaluations=int(evals[0]),
        converged=bool(pg <= tol),
        message=str(res.message),
        objective=float(f),
        gradient_norm=pg,
        tolerance=float(tol),
        seconds=time.perf_counter() - t0,
        history=tuple(history),
    )


# --- horizon-one choices (greedy advice; behaviour cloning) ----------------------------------


@dataclass(frozen=True, eq=False)
class ChoiceSet:
    """Choices padded to a common size: ``features[j, 0]`` is the chosen option of choice j."""

    features: np.ndarray
    """(m, k, n) features of each choice's options, chosen first, padded with zeros."""
    valid: np.ndarray
    """(m, k) True for real options, False for padding."""

    @property
    def n_choices(self) -> int:
        return int(self.features.shape[0])

    @classmethod
    def from_options(cls, options: Sequence[np.ndarray]) -> "ChoiceSet":
        """From one (k_j, n) array per choice, chosen option first."""
        if not options:
            raise ValueError("no choices to learn from")
        k = max(o.shape[0] for o in options)
        n = options[0].shape[1]
        feats = np.zeros((len(options), k, n))
        valid = np.zeros((len(options), k), dtype=bool)
        for j, o in enumerate(options):
            feats[j, : o.shape[0]] = o
            valid[j, : o.shape[0]] = True
        return cls(feats, valid)

    @classmethod
    def from_advice(cls, advice: Sequence[GreedyAdvice]) -> "ChoiceSet":
        return cls.from_options([np.vstack([a.chosen[None, :], a.alternatives]) for a in advice])


def choice_nll(w: np.ndarray, choices: ChoiceSet) -> tuple[float, np.ndarray]:
    """Negative log-likelihood of the chosen options and its gradient (log-sum-exp stable).

    -log pi(chosen) = log sum_k exp(w . phi_k) - w . phi_chosen, gradient E_pi[phi] - phi_chosen.
    """
    u = choices.features @ w
    u = np.where(choices.valid, u, -np.inf)
    m = u.max(axis=1, keepdims=True)
    e = np.exp(u - m)
    z = e.sum(axis=1, keepdims=True)
    p = e / z
    nll = float(np.sum(np.log(z[:, 0]) + m[:, 0] - u[:, 0]))
    grad = np.einsum("jk,jkn->n", p, choices.features) - choices.features[:, 0].sum(axis=0)
    return nll, grad


class MaxEntIRL(FittedWeights):
    """Maximum causal entropy IRL (Ziebart et al. 2008, 2010) on TabularMDPs.

    Learns w of R(s) = w . phi(s) so that the MaxEnt policy's feature counts match the
    demonstrations' (module docstring), from PathDemos (each a path from its first to its last
    state) and, optionally, GreedyAdvice (horizon-one choices).

    Args:
        l2: weight of the L2 term l2 / 2 ||w||^2 (a Gaussian prior; 1.0 pairs with flat AL's
            1/2 ||w||^2 + C sum slack at C = 1).
        discount: gamma in (0, 1].
        horizon_factor: each demonstration's model covers the paths to its last state within
            H = planning_horizon (factor x the fewest steps + 1, at least the path's length);
            None uses the stationary model instead (gamma < 1, or gamma = 1 with costs
            that outweigh the entropy).
        reach_goal: with a horizon, only paths that reach the goal count (default); False is
            the padded finite-horizon process of imitation's MCE-IRL.
        nonpositive: constrain w <= 0 (the suite's cost prior); MaxEnt has none by default.
        tol: stop when the projected gradient is below tol x (1 + the largest expert feature
            count): a relative feature-count mismatch.
        max_iter: cap on L-BFGS iterations.
        backend: "auto" (default) runs deterministic, undiscounted, goal-reaching problems
            through the compiled kernel (:mod:`hal_learn._maxent_kernels`, numba) and the rest,
            or all where numba is missing, through numpy; "numpy" forces the log-space
            reference; "numba" requires the kernel. Both compute the same objective and
            gradient (to ~1e-12 relative; ``tests/test_maxent.py``).
    """

    def __init__(
        self,
        *,
        l2: float = 1.0,
        discount: float = 1.0,
        horizon_factor: float | None = HORIZON_FACTOR,
        reach_goal: bool = True,
        nonpositive: bool = False,
        tol: float = 1e-4,
        max_iter: int = 200,
        backend: str = "auto",
    ) -> None:
        if not np.isfinite(l2) or l2 < 0:
            raise ValueError(f"l2 must be a number >= 0, got {l2}")
        _check_discount(discount)
        if horizon_factor is not None and (not np.isfinite(horizon_factor) or horizon_factor < 1):
            raise ValueError(f"horizon_factor must be >= 1 or None, got {horizon_factor}")
        if horizon_factor is None and discount == 1.0:
            pass  # allowed: converges where costs outweigh entropy; the fit reports otherwise
        if not np.isfinite(tol) or tol <= 0:
            raise ValueError(f"tol must be a positive number, got {tol}")
        if int(max_iter) != max_iter or max_iter < 1:
            raise ValueError(f"max_iter must be an integer >= 1, got {max_iter}")
        self.l2 = float(l2)
        self.discount = float(discount)
        self.horizon_factor = horizon_factor
        self.reach_goal = bool(reach_goal)
        self.nonpositive = bool(nonpositive)
        self.tol = float(tol)
        self.max_iter = int(max_iter)
        self.backend = _check_backend(backend)
        self.result_: LikelihoodFitResult | None = None

    def fit(self, advice: Iterable[PathDemo | GreedyAdvice], greedy: Iterable[GreedyAdvice] = ()) -> LinearReward:
        """Learn w from demonstrations (and greedy advice); the record is kept in ``result_``."""
        from hal_learn.learner import reward_from, split_advice

        demos, choices = split_advice(advice, greedy)
        if not demos:
            raise ValueError("MaxEntIRL needs at least one PathDemo (greedy advice alone: use BehaviourCloning)")
        dims = {d.n_features for d in demos} | {a.n_features for a in choices}
        if len(dims) > 1:
            raise ValueError(f"advice has mixed feature dimensions {sorted(dims)}")
        n = dims.pop()
        problems = [demo_problem(d, discount=self.discount, horizon_factor=self.horizon_factor) for d in demos]
        cset = ChoiceSet.from_advice(choices) if choices else None
        scale = 1.0 + max(float(np.max(np.abs(p.expert_features))) for p in problems)

        def fun(w: np.ndarray) -> tuple[float, np.ndarray]:
            f, g = maxent_objective(w, problems, l2=self.l2, reach_goal=self.reach_goal, backend=self.backend)
            if cset is not None and np.isfinite(f):
                fc, gc = choice_nll(w, cset)
                f, g = f + fc, g + gc
            return f, g

        self.result_ = minimise_lbfgs(fun, n, nonpositive=self.nonpositive, tol=self.tol * scale, max_iter=self.max_iter)
        return reward_from(self.result_.w, demos)
