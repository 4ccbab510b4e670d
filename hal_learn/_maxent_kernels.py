"""Compiled (numba) kernels for MaxEnt IRL's banded finite-horizon passes.

The reference is ``hal_learn.maxent._banded_passes`` (numpy, log space). The kernel here computes
the same two passes (thesis eqs. 9.1-9.3 and Algorithm 9.3, undiscounted, paths that reach the
goal) in *scaled exponential space*, so that its inner loops hold no transcendental function:

- a potential phi(s), the hard (max-reward) value of reaching the goal from s without a time
  limit, found by Dijkstra on the reversed graph with the costs max(-R, 0) (exact for R <= 0,
  an upper bound otherwise);
- edge weights K(s, a) = exp(R(s) + phi(s'_a) - phi(s)), one exp per (s, a) and evaluation
  instead of one per (s, a, t);
- Z_t(s) = exp(V_t(s) - phi(s) - c_t), with c_t the running log of each time slice's largest
  entry, so the backward pass (eqs. 9.1-9.2) is Z_t(s) = sum_a K(s, a) Z_{t+1}(s'_a) / m_t,
  and the forward pass's policy (eq. 9.3) is pi_t(a | s) = K(s, a) Z_{t+1}(s'_a) / (m_t Z_t(s)).

Only states of the *diamond* are touched: at time t, those at most t steps from the start and
at most H - t steps from the goal (every other state has D_t = 0 or V_t = -inf exactly).

Exactness: the rearrangement is exact in real arithmetic; in floating point every step is a
sum of positive products (relative rounding error ~ H x 1e-16). It can lose a state only by
underflow, when Z_t(s) of a state that can still reach the goal falls below ``TINY`` relative
to its slice's largest (its V_t more than ~640 nats below the slice's best relative to phi).
The kernel then reports ``ok = False`` and the caller recomputes that evaluation with the
log-space reference, so every answer is the reference's up to rounding.
"""

from __future__ import annotations

import numpy as np
from numba import njit

#: Smallest scaled value a live state may take before the kernel gives up (1e-280: far above
#: the subnormal range, so the products of the forward pass keep full relative precision).
TINY = 1e-280


@njit(cache=True, nogil=True)
def _push(hk, hv, size, key, node):
    """Push (key, node) on a binary min-heap of ``size`` entries; returns the new size."""
    i = size
    while i > 0:
        par = (i - 1) // 2
        if hk[par] > key:
            hk[i] = hk[par]
            hv[i] = hv[par]
            i = par
        else:
            break
    hk[i] = key
    hv[i] = node
    return size + 1


@njit(cache=True, nogil=True)
def _pop(hk, hv, size):
    """Remove the root of a heap of ``size`` entries (read it first); returns the new size."""
    size -= 1
    if size == 0:
        return 0
    k_last = hk[size]
    v_last = hv[size]
    i = 0
    while True:
        c = 2 * i + 1
        if c >= size:
            break
        if c + 1 < size and hk[c + 1] < hk[c]:
            c += 1
        if hk[c] < k_last:
            hk[i] = hk[c]
            hv[i] = hv[c]
            i = c
        else:
            break
    hk[i] = k_last
    hv[i] = v_last
    return size


@njit(cache=True, nogil=True)
def potential(pred_ptr, pred_idx, cost, goal, r):
    """phi(s) = -min over paths s -> goal of (summed cost of the states left) + R(goal):
    Dijkstra from the goals over the reversed graph (costs >= 0); -inf where no goal is
    reachable. With cost = -R (R <= 0) this is the hard optimal value V*(s)."""
    n = goal.size
    dist = np.full(n, np.inf)
    done = np.zeros(n, dtype=np.bool_)
    # Every node is pushed at most once per improvement: its in-degree bounds the pushes.
    cap = pred_idx.size + n + 1
    hk = np.empty(cap)
    hv = np.empty(cap, dtype=np.int64)
    size = 0
    for s in range(n):
        if goal[s]:
            dist[s] = -r[s]
            size = _push(hk, hv, size, -r[s], s)
    while size > 0:
        key = hk[0]
        u = hv[0]
        size = _pop(hk, hv, size)
        if done[u]:
            continue
        done[u] = True
        for j in range(pred_ptr[u], pred_ptr[u + 1]):
            p = pred_idx[j]
            if done[p] or goal[p]:
                continue
            nd = key + cost[p]
            if nd < dist[p]:
                dist[p] = nd
                size = _push(hk, hv, size, nd, p)
    return -dist


@njit(cache=True, nogil=True)
def exp_passes(table, counts, first, last, goal, r, phi, pred_src, pred_via, start, horizon, u):
    """Both passes in scaled exponential space on a band (module docstring).

    Args:
        table: (n, A) successors in the band's numbering (states sorted by distance from the
            start, so the states of time t are the prefix [0, counts[t])).
        counts: (H + 1,) prefix sizes.
        first: (H + 1,) the smallest index live at time t: every live state of time t lies in
            [first[t], counts[t]).
        last: (n,) the last time t at which a state can still reach the goal (H - steps to the
            goal), -1 if never.
        goal: (n,) goal mask.
        r: (n,) rewards R(s).
        phi: (n,) potential (-inf where the goal is unreachable; phi(goal) = R(goal)).
        pred_src, pred_via: (n, P) the reversed graph: the predecessors s of each state s' and
            the edge s * A + a that leads there, padded with the sentinels n and n * A.
        start: the start's index.
        horizon: H.
        u: (H + 1, n) work array (overwritten): u_t(s) = exp(V_t(s) - phi(s) - c_{t+1}).

    Returns:
        (ok, log_z, visits): ok is False if a live state underflowed (then the other two are
        meaningless); log_z = V_0(start); visits = sum_t D_t (goal counted once).

    The loops run over [first[t], counts[t]) without branches: a state that cannot reach the
    goal in time has only successors that cannot either, so its sum is 0 by itself, and the
    forward weights of such states are masked to 0.
    """
    n, n_actions = table.shape
    h = horizon
    goals = np.flatnonzero(goal)
    # K(s, a) = exp(R(s) + phi(s'_a) - phi(s)) on the edges between states that can reach the
    # goal, 0 out of a goal (the episode ends): one exp per edge and evaluation.
    kw = np.zeros(n * n_actions + 1)  # + the padding's sentinel edge, weight 0
    for s in range(n):
        if last[s] < 0 or goal[s]:
            continue
        for a in range(n_actions):
            s2 = table[s, a]
            if s2 >= 0 and last[s2] >= 0:
                kw[s * n_actions + a] = np.exp(r[s] + phi[s2] - phi[s])
    inv_m = np.ones(h + 1)  # 1 / m_t, m_t the largest u_t of slice t
    visits = np.zeros(n)
    # Backward (eqs. 9.1-9.2). V_H: the goal only, u_H(g) = exp(R(g) - phi(g)) = 1.
    for s in range(counts[h]):
        u[h, s] = 0.0
    for g in goals:
        u[h, g] = 1.0
    c_next = 0.0  # c_{t+1} = sum_{tau > t} log m_tau
    c_1 = 0.0
    for t in range(h - 1, -1, -1):
        c_1 = c_next
        lo, nt = first[t], counts[t]
        gz = np.exp(-c_next)  # a goal: exp(R(g) - phi(g) - c_{t+1})
        scale = inv_m[t + 1]
        nxt = u[t + 1]
        cur = u[t]
        for s in range(lo):
            cur[s] = 0.0
        m = 0.0
        low = np.inf
        for s in range(lo, nt):
            acc = 0.0
            base = s * n_actions
            for a in range(n_actions):
                acc += kw[base + a] * nxt[table[s, a]]
            v = acc * scale
            cur[s] = v
            m = max(m, v)
            low = min(low, v if (last[s] >= t and not goal[s]) else np.inf)
        for g in goals:
            if g < nt:
                cur[g] = gz
                m = max(m, gz)
                low = min(low, gz)
        if not (m > 0.0 and m < np.inf) or low < TINY * m:
            return False, 0.0, visits
        inv_m[t] = 1.0 / m
        c_next += np.log(m)
    # u_0 = exp(V_0 - phi - c_1)
    u0 = u[0, start]
    if not u0 > 0.0:
        return False, 0.0, visits
    log_z = np.log(u0) + phi[start] + c_1
    # Forward (Algorithm 9.3), pulled over predecessors: with w_t(s) = D_t(s) / u_t(s),
    # D_{t+1}(s') = sum_{(s, a) -> s'} D_t(s) pi_t(a | s) = u_{t+1}(s') / m_{t+1} * sum w_t(s) K(s, a)
    # and w_{t+1}(s') = D_{t+1}(s') / u_{t+1}(s') (0 at a goal, whose K are 0: the episode ends).
    width = pred_src.shape[1]
    w_cur = np.zeros(n + 1)  # + the padding's sentinel state, weight 0
    w_nxt = np.zeros(n + 1)
    w_cur[start] = 1.0 / u0
    visits[start] = 1.0
    for t in range(h):
        lo, n1 = first[t + 1], counts[t + 1]
        scale = inv_m[t + 1]
        nxt = u[t + 1]
        for s2 in range(lo):
            w_nxt[s2] = 0.0
        for s2 in range(lo, n1):
            acc = 0.0
            for j in range(width):
                acc += w_cur[pred_src[s2, j]] * kw[pred_via[s2, j]]
            acc *= scale
            visits[s2] += acc * nxt[s2]
            w_nxt[s2] = acc if last[s2] > t else 0.0
        w_cur, w_nxt = w_nxt, w_cur
    return True, log_z, visits
