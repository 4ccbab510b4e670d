"""Sparse tabular MDPs and the planning maths every learner and planner in the suite uses.

An MDP\\R in the paper's sense (Section 2): states, actions, per-action transition
distributions, a start distribution D and a feature map phi: S -> R^n, with the reward left
out. Rewards are per state, R(s) = w . phi(s), and the return of a trajectory sums R over
*every* visited state, the start and the terminal (goal) state included; terminal states are
absorbing and earn nothing after they are reached. That is the paper's
V(pi) = E[sum_t R(s_t)] (eq. 1) for goal-reaching tasks, and it makes V linear in the feature
expectations mu(pi) = E[sum_t phi(s_t)].

Transitions are stored sparsely, one CSR matrix per action, never as a dense S x A x S tensor
(the 111 x 111 gridworld would need about 5 GB). Deterministic MDPs additionally keep an
(S, A) table of next states, which the fast solvers use.

The functions are pure: value iteration (finite horizon, discounted or undiscounted to
convergence), an exact Dijkstra solver for deterministic shortest-path MDPs, policy
evaluation, occupancy measures and feature expectations (eq. 1), and the per-state Hamming
loss of margin scaling (Ratliff et al. 2006; paper footnote 3), which the learners' margin
planner (``hal_learn.advice.tabular_margin_planner``) adds to the reward.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
import scipy.sparse as sp
from scipy.sparse import csgraph

__all__ = [
    "TabularMDP",
    "values_converged",
    "PlanResult",
    "check_reward",
    "check_weights",
    "value_iteration",
    "shortest_path",
    "best_path",
    "rollout_path",
    "path_features",
    "path_return",
    "validate_path",
    "policy_evaluation",
    "occupancy",
    "feature_expectations",
    "reachable_states",
    "hamming_loss_vector",
    "HORIZON_FACTOR",
    "fewest_steps",
    "planning_horizon",
    "DenseMDP",
    "to_dense",
    "DENSE_MAX_BYTES",
]

# Rows of a transition matrix must sum to one within this tolerance.
_ROW_SUM_TOL = 1e-8
# Value iteration compares consecutive iterates every this many sweeps.
_CHECK_EVERY = 4
# A transition is deterministic when its single successor has at least this probability.
_DET_TOL = 1e-12
# Undiscounted value iteration re-checks its greedy policy for loops when a non-goal state's
# reward is above -_TIE_COST (zero-reward states make looping actions tie with the optimum).
_TIE_COST = 1e-6


# dtype kinds a numeric array may have here: bool, signed and unsigned integers, floats.
_REAL_KINDS = "biuf"


def _as_float_features(features: np.ndarray) -> np.ndarray:
    raw = np.asarray(features)
    if raw.dtype.kind not in _REAL_KINDS:
        if raw.dtype.kind != "O":
            raise ValueError(f"features must be a real numeric array, got dtype {raw.dtype}")
        try:
            raw = raw.astype(np.float64)
        except (TypeError, ValueError):
            raise ValueError("features must be a real numeric array, got an object array of non-numbers") from None
    phi = np.asarray(raw, dtype=np.float64)
    if phi.ndim != 2:
        raise ValueError(f"features must be a 2-D array of shape (n_states, n_features), got shape {phi.shape}")
    if not np.all(np.isfinite(phi)):
        raise ValueError("features contain NaN or infinite entries")
    return phi


def _check_transition(a: int, mat: object, n_states: int) -> sp.csr_array:
    """transitions[a] as a float CSR array whose structure is known to be sound.

    A CSR matrix built from raw arrays (a file, say) is not bounds-checked by scipy: a column
    index past the last state makes every later product read outside the arrays (a segfault
    at best). So the index arrays are checked here, at the one door every MDP goes through.
    """
    name = f"transitions[{a}]"
    if sp.issparse(mat):
        data = np.asarray(mat.data)
        if data.dtype.kind not in _REAL_KINDS:
            raise ValueError(f"{name} must hold real probabilities, got dtype {data.dtype}")
        for attr in ("indices", "indptr", "row", "col", "offsets"):
            idx = getattr(mat, attr, None)
            if idx is not None and np.asarray(idx).dtype.kind not in "iu":
                raise ValueError(f"{name}.{attr} must be an integer array, got dtype {np.asarray(idx).dtype}")
    else:
        dense = np.asarray(mat)
        if dense.dtype.kind not in _REAL_KINDS:
            raise ValueError(f"{name} must be a real (S, S) matrix, got dtype {dense.dtype}")
        if dense.ndim != 2:
            raise ValueError(f"{name} must be a 2-D (S, S) matrix, got shape {dense.shape}")
    if tuple(mat.shape) != (n_states, n_states):
        raise ValueError(
            f"{name} has shape {tuple(mat.shape)}, expected ({n_states}, {n_states}) "
            f"to match features with {n_states} rows"
        )
    try:
        m = sp.csr_array(mat, dtype=np.float64)
        if m is mat:  # csr_array of a csr_array may share its arrays: keep the caller's apart
            m = m.copy()
        # full_check: indptr starts at 0, never decreases and ends at nnz; every column index
        # lies in 0..S-1.
        m.check_format(full_check=True)
    except (ValueError, TypeError, IndexError, OverflowError) as exc:
        raise ValueError(f"{name} is not a valid sparse ({n_states}, {n_states}) matrix: {exc}") from None
    return m


@dataclass(frozen=True, eq=False)
class TabularMDP:
    """A finite MDP without a reward (the paper's MDP\\R), validated at construction.

    Build deterministic MDPs with :meth:`from_next_states`; stochastic ones by passing one
    sparse (S, S) row-stochastic matrix per action.
    """

    transitions: tuple[sp.csr_array, ...]
    """One CSR matrix per action; ``transitions[a][s, s']`` is P(s' | s, a). Rows sum to one."""
    features: np.ndarray
    """Feature matrix Phi of shape (S, n): row s is phi(s)."""
    start: np.ndarray
    """Start distribution D over states, shape (S,), summing to one."""
    terminal: np.ndarray
    """Boolean mask of terminal (goal) states, shape (S,); they are absorbing."""
    feature_names: tuple[str, ...] | None = None
    """Optional names of the n features, for saved rewards and plots."""
    action_names: tuple[str, ...] | None = None
    """Optional names of the actions."""
    next_states: np.ndarray | None = field(default=None)
    """(S, A) int table of successors when every transition is deterministic, else None."""

    def __post_init__(self) -> None:
        if not isinstance(self.transitions, (tuple, list)):
            raise ValueError(
                f"transitions must be a tuple or list of per-action (S, S) matrices, got {type(self.transitions).__name__}"
            )
        if len(self.transitions) == 0:
            raise ValueError("transitions must hold at least one action matrix")
        phi = _as_float_features(self.features)
        n_states = phi.shape[0]
        if n_states == 0:
            raise ValueError("the MDP must have at least one state")
        mats = []
        for a, mat in enumerate(self.transitions):
            m = _check_transition(a, mat, n_states)
            if m.nnz and (np.any(m.data < 0) or not np.all(np.isfinite(m.data))):
                raise ValueError(f"transitions[{a}] has negative or non-finite probabilities")
            sums = np.asarray(m.sum(axis=1)).ravel()
            bad = np.flatnonzero(np.abs(sums - 1.0) > _ROW_SUM_TOL)
            if bad.size:
                raise ValueError(
                    f"transitions[{a}] row {int(bad[0])} sums to {sums[bad[0]]:.6g}, not 1 "
                    f"({bad.size} bad rows)"
                )
            m.sum_duplicates()
            mats.append(m)
        start = self._start_distribution(self.start, n_states)
        terminal = self._terminal_mask(self.terminal, n_states)
        for label, names, n in (("feature_names", self.feature_names, phi.shape[1]), ("action_names", self.action_names, len(mats))):
            if names is None:
                continue
            if isinstance(names, str) or not all(isinstance(x, str) for x in names):
                raise ValueError(f"{label} must be a sequence of strings, got {names!r:.80}")
            if len(names) != n:
                raise ValueError(f"{label} has {len(names)} names for {n} {label.split('_')[0]}s")
        deterministic = all(m.nnz == n_states and np.all(m.data >= 1.0 - _DET_TOL) for m in mats)
        nxt = self.next_states
        if nxt is not None:
            nxt = self._check_next_states(nxt, mats, n_states, deterministic)
        elif deterministic:
            nxt = np.stack([m.indices for m in mats], axis=1).astype(np.int64)
        phi.setflags(write=False)
        start.setflags(write=False)
        terminal.setflags(write=False)
        if nxt is not None:
            nxt = np.ascontiguousarray(nxt, dtype=np.int64)
            nxt.setflags(write=False)
        object.__setattr__(self, "transitions", tuple(mats))
        object.__setattr__(self, "features", phi)
        object.__setattr__(self, "start", start)
        object.__setattr__(self, "terminal", terminal)
        object.__setattr__(self, "next_states", nxt)
        if self.feature_names is not None:
            object.__setattr__(self, "feature_names", tuple(self.feature_names))
        if self.action_names is not None:
            object.__setattr__(self, "action_names", tuple(self.action_names))

    @staticmethod
    def _check_next_states(nxt: np.ndarray, mats: list[sp.csr_array], n_states: int, deterministic: bool) -> np.ndarray:
        """A given successor table must say what the transition matrices say."""
        arr = np.asarray(nxt)
        if arr.shape != (n_states, len(mats)) or arr.dtype.kind not in "iu":
            raise ValueError(
                f"next_states must be an integer array of shape ({n_states}, {len(mats)}), got "
                f"{arr.dtype} of shape {arr.shape}"
            )
        if not deterministic:
            raise ValueError("next_states was given but the transitions are not deterministic")
        if not all(np.array_equal(m.indices, arr[:, a]) for a, m in enumerate(mats)):
            raise ValueError("next_states disagrees with the transition matrices")
        return arr

    @staticmethod
    def _start_distribution(start: int | np.ndarray, n_states: int) -> np.ndarray:
        arr = np.asarray(start)
        if arr.ndim == 0:
            if arr.dtype.kind not in "iu":
                raise ValueError(f"start must be an integer state id or a distribution over states, got {start!r}")
            s = int(arr)
            if not 0 <= s < n_states:
                raise ValueError(f"start state {s} is outside the MDP's states 0..{n_states - 1}")
            dist = np.zeros(n_states)
            dist[s] = 1.0
            return dist
        if arr.dtype.kind not in _REAL_KINDS:
            raise ValueError(f"start distribution must be real numbers, got dtype {arr.dtype}")
        dist = np.asarray(arr, dtype=np.float64)
        if dist.shape != (n_states,):
            raise ValueError(f"start distribution has shape {dist.shape}, expected ({n_states},)")
        if np.any(dist < 0) or not np.all(np.isfinite(dist)) or abs(dist.sum() - 1.0) > 1e-8:
            raise ValueError("start distribution must be non-negative and sum to 1")
        return dist.copy()

    @staticmethod
    def _terminal_mask(terminal: np.ndarray | Sequence[int], n_states: int) -> np.ndarray:
        arr = np.asarray(terminal)
        if arr.dtype == bool:
            if arr.shape != (n_states,):
                raise ValueError(f"terminal mask has shape {arr.shape}, expected ({n_states},)")
            return arr.copy()
        if arr.size and arr.dtype.kind not in "iu":
            raise ValueError(f"terminal must be a boolean mask or integer state ids, got dtype {arr.dtype}")
        ids = arr.astype(np.int64).ravel()
        if ids.size and (ids.min() < 0 or ids.max() >= n_states):
            raise ValueError(f"terminal state ids must lie in 0..{n_states - 1}, got {ids.tolist()[:5]}")
        mask = np.zeros(n_states, dtype=bool)
        mask[ids] = True
        return mask

    @classmethod
    def from_next_states(
        cls,
        next_states: np.ndarray,
        features: np.ndarray,
        start: int | np.ndarray,
        terminal: np.ndarray | Sequence[int],
        *,
        feature_names: Sequence[str] | None = None,
        action_names: Sequence[str] | None = None,
    ) -> "TabularMDP":
        """A deterministic MDP: taking action a in state s leads to ``next_states[s, a]``."""
        nxt = np.asarray(next_states)
        if nxt.dtype.kind not in "iu":
            raise ValueError(f"next_states must hold integer state ids, got dtype {nxt.dtype}")
        phi = _as_float_features(features)
        n_states = phi.shape[0]
        if nxt.ndim != 2 or nxt.shape[0] != n_states:
            raise ValueError(
                f"next_states must have shape ({n_states}, n_actions) to match features, got {nxt.shape}"
            )
        if nxt.size and (nxt.min() < 0 or nxt.max() >= n_states):
            raise ValueError(f"next_states hold ids outside 0..{n_states - 1}")
        rows = np.arange(n_states)
        ones = np.ones(n_states)
        mats = tuple(
            sp.csr_array((ones, (rows, nxt[:, a])), shape=(n_states, n_states)) for a in range(nxt.shape[1])
        )
        return cls(
            transitions=mats,
            features=phi,
            start=start,
            terminal=terminal,
            feature_names=None if feature_names is None else tuple(feature_names),
            action_names=None if action_names is None else tuple(action_names),
            next_states=nxt.astype(np.int64),
        )

    # --- basic properties -------------------------------------------------------------
    @property
    def n_states(self) -> int:
        return int(self.features.shape[0])

    @property
    def n_actions(self) -> int:
        return len(self.transitions)

    @property
    def n_features(self) -> int:
        return int(self.features.shape[1])

    @property
    def is_deterministic(self) -> bool:
        return self.next_states is not None

    @property
    def start_state(self) -> int:
        """The start state, when D puts all its mass on one state."""
        s = int(np.argmax(self.start))
        if self.start[s] < 1.0 - 1e-12:
            raise ValueError("the start distribution is not a single state")
        return s

    @property
    def terminal_states(self) -> np.ndarray:
        return np.flatnonzero(self.terminal)

    def reward(self, w: np.ndarray) -> np.ndarray:
        """R(s) = w . phi(s) for every state, after checking w."""
        w = check_weights(w, self.n_features)
        return self.features @ w

    @property
    def nbytes(self) -> int:
        """Memory held by the transition structure and features, in bytes."""
        total = self.features.nbytes + self.start.nbytes + self.terminal.nbytes
        for m in self.transitions:
            total += m.data.nbytes + m.indices.nbytes + m.indptr.nbytes
        if self.next_states is not None:
            total += self.next_states.nbytes
        return int(total)

    # --- cached graph structures for the exact deterministic solver -----------------------
    def _reverse_graph(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Edges v -> u of the reversed transition graph (u -> v forward), without
        self-loops and without edges out of terminal states, as CSR (indptr, indices, src)."""
        cached = self.__dict__.get("_rev_cache")
        if cached is not None:
            return cached
        if self.next_states is None:
            raise ValueError("the exact shortest-path solver needs a deterministic MDP")
        n = self.n_states
        u = np.repeat(np.arange(n), self.n_actions)
        v = self.next_states.ravel()
        keep = (u != v) & ~self.terminal[u]
        u, v = u[keep], v[keep]
        # Several actions may lead to the same successor; one edge is enough.
        pairs = np.unique(v * n + u)
        v, u = pairs // n, pairs % n
        indptr = np.zeros(n + 1, dtype=np.int64)
        np.add.at(indptr, v + 1, 1)
        indptr = np.cumsum(indptr)
        out = (indptr, u.astype(np.int32), v.astype(np.int64))
        object.__setattr__(self, "_rev_cache", out)
        return out

    def _reverse_csr(self) -> sp.csr_array:
        """The graph of _reverse_graph as one CSR matrix, built once per MDP: the solver writes
        each call's edge costs into its data instead of building a matrix per call (the
        construction's checks cost more than Dijkstra on a room-sized graph)."""
        cached = self.__dict__.get("_rev_csr_cache")
        if cached is None:
            indptr, indices, src = self._reverse_graph()
            cached = sp.csr_array((np.ones(src.size), indices, indptr), shape=(self.n_states, self.n_states))
            object.__setattr__(self, "_rev_csr_cache", cached)
        return cached

    def _next_table(self) -> np.ndarray:
        """next_states transposed to (A, S) int32, cached: contiguous rows gather fastest."""
        cached = self.__dict__.get("_next_cache")
        if cached is None:
            cached = np.ascontiguousarray(self.next_states.T, dtype=np.int32)
            object.__setattr__(self, "_next_cache", cached)
        return cached

    def __getstate__(self) -> dict:
        state = dict(self.__dict__)
        state.pop("_rev_cache", None)
        state.pop("_rev_csr_cache", None)
        state.pop("_next_cache", None)
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)


def check_weights(
    w: np.ndarray | None, n_features: int, name: str = "w", *, default: np.ndarray | None = None
) -> np.ndarray:
    """Return w as a float vector of length n_features, or raise a ValueError naming it.

    ``w = None`` gives a copy of ``default`` where the domain documents one (the footstep
    features' ``DEFAULT_WEIGHTS``), and is an error otherwise.
    """
    if w is None:
        if default is None:
            raise ValueError(f"{name} is required: a vector of {n_features} weights, one per feature")
        w = np.array(default, dtype=np.float64)
    arr = np.asarray(w, dtype=np.float64)
    if arr.shape != (n_features,):
        raise ValueError(f"{name} must have shape ({n_features},) to match the features, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} contains NaN or infinite entries")
    return arr


def check_reward(mdp: TabularMDP, reward: np.ndarray, name: str = "reward") -> np.ndarray:
    """Return a per-state reward vector for mdp, or raise a ValueError naming the problem."""
    r = np.asarray(reward, dtype=np.float64)
    if r.shape != (mdp.n_states,):
        raise ValueError(f"{name} must have shape ({mdp.n_states},), one value per state, got {r.shape}")
    if not np.all(np.isfinite(r)):
        raise ValueError(f"{name} contains NaN or infinite entries")
    return r


@dataclass(frozen=True)
class PlanResult:
    """The outcome of a planner: values and a greedy policy."""

    values: np.ndarray
    """V(s) for every state (time 0 for finite horizons); -inf where the goal is unreachable."""
    policy: np.ndarray
    """Greedy action per state, shape (S,); for finite horizons shape (H, S), row t used at time t."""
    iterations: int
    """Sweeps (value iteration) or 1 (exact solver)."""
    converged: bool
    """False if value iteration stopped at max_iter before reaching tol."""


def _q_values(mdp: TabularMDP, values: np.ndarray) -> np.ndarray:
    """Expected next-state values E[V(s')] per (state, action), shape (S, A)."""
    if mdp.next_states is not None:
        return values[mdp.next_states]
    return np.stack([m @ values for m in mdp.transitions], axis=1)


def values_converged(new: np.ndarray, old: np.ndarray, tol: float) -> bool:
    """Two value-iteration iterates agree: the same states are finite (a -inf value is a state
    that cannot reach a goal) and the largest change over the finite ones is at most ``tol``."""
    fin = np.isfinite(new)
    if not np.array_equal(fin, np.isfinite(old)):
        return False
    return (float(np.max(np.abs(new[fin] - old[fin]))) if fin.any() else 0.0) <= tol


def value_iteration(
    mdp: TabularMDP,
    reward: np.ndarray,
    *,
    horizon: int | None = None,
    discount: float = 1.0,
    tol: float = 1e-9,
    max_iter: int = 100_000,
    goals: np.ndarray | None = None,
) -> PlanResult:
    """Bellman backups V(s) = R(s) + gamma * max_a E[V(s') | s, a], terminal states V = R.

    With ``horizon=H`` this is the finite-horizon problem of the paper's Section 2 for a
    goal-reaching task: the agent must reach a terminal state within H transitions (states
    that cannot get -inf), which is well posed for rewards of either sign; ``goals`` then
    replaces the MDP's terminal states. Without a horizon,
    it iterates to convergence (``tol`` on the max change); undiscounted (``discount=1``) this
    needs every policy that avoids the goal to lose reward, i.e. rewards < 0 off the goal.
    """
    r = check_reward(mdp, reward)
    if not 0.0 < discount <= 1.0:
        raise ValueError(f"discount must lie in (0, 1], got {discount}")
    term = mdp.terminal
    if goals is not None:
        if horizon is None:
            raise ValueError("goals= needs a finite horizon (or use shortest_path for rewards <= 0)")
        ids = np.asarray(goals, dtype=np.int64).ravel()
        if ids.size == 0 or ids.min() < 0 or ids.max() >= mdp.n_states:
            raise ValueError(f"goals must be a non-empty set of state ids in 0..{mdp.n_states - 1}")
        term = np.zeros(mdp.n_states, dtype=bool)
        term[ids] = True
    if horizon is not None:
        if horizon < 0:
            raise ValueError(f"horizon must be >= 0, got {horizon}")
        v = np.where(term, r, -np.inf)
        policy = np.zeros((horizon, mdp.n_states), dtype=np.int16 if mdp.n_actions < 2**15 else np.int64)
        idx = np.arange(mdp.n_states)
        if mdp.next_states is not None:
            table = mdp._next_table()
            gathered = np.empty(table.shape)
        for t in range(horizon - 1, -1, -1):
            if mdp.next_states is not None:
                # Same gather-then-reduce fast path as the infinite-horizon sweep below.
                np.take(v, table, out=gathered)
                best = np.argmax(gathered, axis=0)
                cont = r + discount * gathered[best, idx]
            else:
                q = _q_values(mdp, v)
                best = np.argmax(q, axis=1)
                cont = r + discount * q[idx, best]
            v = np.where(term, r, cont)
            policy[t] = best
        return PlanResult(values=v, policy=policy, iterations=horizon, converged=True)
    if discount == 1.0 and not term.any():
        raise ValueError("undiscounted value iteration needs at least one terminal state")
    # Undiscounted, start from -inf off the goal: iterate k is then the best return of paths
    # that reach a goal within k steps, which rises to the optimum over proper policies. From
    # zero instead, a zero-reward cell next to a wall is a false fixed point (bumping into the
    # wall forever "earns" 0).
    v = np.where(term, r, -np.inf if discount == 1.0 else 0.0)
    converged = False
    it = 0
    if mdp.next_states is not None:
        # Deterministic fast path: one gather of every successor value into a preallocated
        # (A, S) buffer, then a max over actions; several times faster than fancy indexing.
        table = mdp._next_table()
        gathered = np.empty(table.shape)
        live_r = np.where(term, 0.0, r)
        term_ids = np.flatnonzero(term)
        term_r = r[term_ids]
        step = lambda v, out: _det_backup(v, out, table, gathered, live_r, term_ids, term_r, discount)  # noqa: E731
    else:
        def step(v: np.ndarray, out: np.ndarray) -> np.ndarray:
            out[:] = np.where(term, r, r + discount * _q_values(mdp, v).max(axis=1))
            return out
    new = np.empty_like(v)
    for it in range(1, max_iter + 1):
        new = step(v, new)
        # Comparing iterates costs as much as a backup; every _CHECK_EVERY sweeps is enough.
        if it % _CHECK_EVERY == 0 or it == max_iter:
            if values_converged(new, v, tol):
                v = new
                converged = True
                break
        v, new = new, v
    policy = np.argmax(_q_values(mdp, v), axis=1)
    if discount == 1.0 and mdp.next_states is not None and np.any(~term & np.isfinite(v) & (r > -_TIE_COST)):
        # A (near-)zero-reward state ties "stay against the wall" or "step to a zero-reward
        # neighbour and back" with the optimal move, and argmax may pick the loop: the values
        # are right but the policy never reaches the goal. Break ties towards the goal.
        policy = _goal_reaching_policy(mdp, v, policy)
    return PlanResult(values=v, policy=policy, iterations=it, converged=converged)


def _goal_reaching_policy(mdp: TabularMDP, values: np.ndarray, policy: np.ndarray) -> np.ndarray:
    """Among the actions tied for the best value, take one on a fewest-steps tied path to a goal.

    A move u -> v is tied when V(v) equals max_a V(next(u, a)) (within a relative 1e-9); a
    breadth-first search from the goals over reversed tied moves gives every state with a
    finite value a successor one step closer to a goal, so the policy is proper and still
    greedy (optimal). States the search does not reach keep ``policy``.
    """
    n = mdp.n_states
    indptr, indices, src = mdp._reverse_graph()  # reversed edges src -> indices (forward u -> v)
    u, v = indices.astype(np.int64), src
    best = values[mdp.next_states].max(axis=1)
    with np.errstate(invalid="ignore"):
        tied = np.isfinite(values[v]) & (values[v] >= best[u] - 1e-9 * (1.0 + np.abs(best[u])))
    goals = mdp.terminal_states
    # A virtual root n points at every goal; BFS from it over the reversed tied moves.
    rows = np.concatenate([v[tied], np.full(goals.size, n)])
    cols = np.concatenate([u[tied], goals])
    graph = sp.csr_array((np.ones(rows.size), (rows, cols)), shape=(n + 1, n + 1))
    _, pred = csgraph.breadth_first_order(graph, n, directed=True, return_predecessors=True)
    pred = pred[:n]
    fix = (pred >= 0) & (pred < n) & ~mdp.terminal
    out = policy.copy()
    out[fix] = np.argmax(mdp.next_states[fix] == pred[fix, None], axis=1)
    return out


def _det_backup(
    v: np.ndarray,
    out: np.ndarray,
    table: np.ndarray,
    gathered: np.ndarray,
    live_r: np.ndarray,
    term_ids: np.ndarray,
    term_r: np.ndarray,
    discount: float,
) -> np.ndarray:
    np.take(v, table, out=gathered)
    np.max(gathered, axis=0, out=out)
    if discount != 1.0:
        out *= discount
    out += live_r
    out[term_ids] = term_r
    return out


def shortest_path(mdp: TabularMDP, reward: np.ndarray, *, goals: np.ndarray | None = None) -> PlanResult:
    """Exact optimal values of a deterministic goal-reaching MDP with rewards <= 0.

    The cost-to-go J(s) = -V(s) satisfies J(s) = c(s) + min_a J(next(s, a)) with c = -R >= 0
    and J(g) = c(g) at goals: a shortest-path problem solved by one Dijkstra from the goals on
    the reversed graph (edge weight = cost of the state entered). Equals undiscounted value
    iteration's fixed point. ``goals`` overrides the MDP's terminal states. The policy follows
    Dijkstra's shortest-path tree, so it reaches a goal even where zero-cost states tie.
    """
    r = check_reward(mdp, reward)
    if np.any(r > 0):
        raise ValueError(
            f"shortest_path needs rewards <= 0 (costs >= 0); max reward is {r.max():.4g}. "
            "Use value_iteration with a horizon for rewards of either sign."
        )
    if goals is None:
        goal_ids = mdp.terminal_states
    else:
        goal_ids = np.unique(np.asarray(goals, dtype=np.int64).ravel())
        if goal_ids.size and (goal_ids.min() < 0 or goal_ids.max() >= mdp.n_states):
            raise ValueError(f"goals must be state ids in 0..{mdp.n_states - 1}")
    if goal_ids.size == 0:
        raise ValueError("shortest_path needs at least one goal (terminal) state")
    values, succ = _dijkstra(mdp, r, goal_ids)
    policy = np.argmax(mdp.next_states == succ[:, None], axis=1)
    return PlanResult(values=values, policy=policy, iterations=1, converged=True)


def _dijkstra(mdp: TabularMDP, r: np.ndarray, goal_ids: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """shortest_path's values and each state's successor on a shortest path (itself where no
    goal is reached), for checked rewards r <= 0 and goal ids."""
    src = mdp._reverse_graph()[2]
    cost = -r
    # Dijkstra reads explicit zeros as "no edge"; a floor of 1e-300 keeps zero-cost edges and
    # cannot change any sum of costs that are representable next to it. Edges out of goals
    # given by ``goals=`` stay in the graph: with costs >= 0 passing through a goal never
    # beats stopping there, and the shortest-path tree stops at the first goal.
    graph = mdp._reverse_csr()
    np.maximum(cost[src], 1e-300, out=graph.data)
    dist, pred, _ = csgraph.dijkstra(
        graph, directed=True, indices=goal_ids, min_only=True, return_predecessors=True
    )
    reached = np.isfinite(dist)
    values = np.where(reached, -(dist + cost), -np.inf)
    # In the reversed graph the predecessor of s is its successor on a shortest path.
    succ = np.where(pred >= 0, pred, np.arange(mdp.n_states))
    return values, succ


def rollout_path(mdp: TabularMDP, policy: np.ndarray, start: int | None = None, max_steps: int | None = None) -> np.ndarray:
    """States visited by a policy in a deterministic MDP, from start to the first terminal state."""
    if mdp.next_states is None:
        raise ValueError("rollout_path needs a deterministic MDP")
    s = mdp.start_state if start is None else int(start)
    if not 0 <= s < mdp.n_states:
        raise ValueError(f"start state {s} is outside the MDP's states 0..{mdp.n_states - 1}")
    limit = mdp.n_states if max_steps is None else max_steps
    pol = np.asarray(policy)
    path = [s]
    for t in range(limit):
        if mdp.terminal[s]:
            break
        a = int(pol[t, s]) if pol.ndim == 2 else int(pol[s])
        s = int(mdp.next_states[s, a])
        path.append(s)
        if pol.ndim == 2 and t + 1 >= pol.shape[0] and not mdp.terminal[s]:
            break
    return np.asarray(path, dtype=np.int64)


def best_path(
    mdp: TabularMDP,
    reward: np.ndarray,
    start: int | None = None,
    *,
    horizon: int | None = None,
    goals: np.ndarray | None = None,
) -> np.ndarray:
    """The optimal state path from start to a goal of a deterministic MDP.

    Uses the exact Dijkstra solver when rewards are <= 0, else finite-horizon value iteration:
    the best path that reaches a goal within ``horizon`` steps (default: the number of states),
    which with positive rewards may wander to collect them.
    """
    r = check_reward(mdp, reward)
    if np.all(r <= 0):
        goal_mask = mdp.terminal
        if goals is not None:
            goal_ids = np.unique(np.asarray(goals, dtype=np.int64).ravel())
            if goal_ids.size and (goal_ids.min() < 0 or goal_ids.max() >= mdp.n_states):
                raise ValueError(f"goals must be state ids in 0..{mdp.n_states - 1}")
            goal_mask = np.zeros(mdp.n_states, dtype=bool)
            goal_mask[goal_ids] = True
        else:
            goal_ids = mdp.terminal_states
        if goal_ids.size == 0:
            raise ValueError("shortest_path needs at least one goal (terminal) state")
        # shortest_path's solution; the path follows each state's successor on it (what its
        # policy's action leads to).
        values, succ = _dijkstra(mdp, r, goal_ids)
        s0 = mdp.start_state if start is None else int(start)
        if not np.isfinite(values[s0]):
            raise ValueError(f"no goal is reachable from state {s0}")
        path = [s0]
        s = s0
        while not goal_mask[s]:
            s = int(succ[s])
            path.append(s)
        return np.asarray(path, dtype=np.int64)
    h = mdp.n_states if horizon is None else int(horizon)
    if h < 0:
        raise ValueError(f"horizon must be >= 0, got {h}")
    goal_mask = mdp.terminal
    if goals is not None:
        goal_mask = np.zeros(mdp.n_states, dtype=bool)
        goal_mask[np.asarray(goals, dtype=np.int64)] = True
    if not goal_mask.any():
        raise ValueError("best_path needs at least one goal (terminal) state")
    values = _horizon_values(mdp, r, h, goal_mask)
    s0 = mdp.start_state if start is None else int(start)
    if not np.isfinite(values[0][s0]):
        raise ValueError(f"no goal is reachable from state {s0} within horizon {h}")
    # Forward pass: at time t take the successor whose time-(t+1) value is best.
    path = [s0]
    s = s0
    nxt = mdp.next_states
    for t in range(h):
        if goal_mask[s]:
            break
        succ = nxt[s]
        s = int(succ[np.argmax(values[t + 1][succ])])
        path.append(s)
    return np.asarray(path, dtype=np.int64)


def _horizon_values(mdp: TabularMDP, r: np.ndarray, horizon: int, goal_mask: np.ndarray) -> list[np.ndarray]:
    """V_t for t = 0..H of the goal-reaching finite-horizon problem (deterministic MDPs).

    Keeping the values instead of a time-indexed policy makes each backup a gather and a max
    (no argmax), and the forward pass recovers the path from them.
    """
    table = mdp._next_table()
    gathered = np.empty(table.shape)
    live_r = np.where(goal_mask, 0.0, r)
    goal_ids = np.flatnonzero(goal_mask)
    v = np.where(goal_mask, r, -np.inf)
    values = [v]
    for _ in range(horizon):
        np.take(v, table, out=gathered)
        v = gathered.max(axis=0)
        v += live_r
        v[goal_ids] = r[goal_ids]
        values.append(v)
    values.reverse()
    return values


def validate_path(mdp: TabularMDP, path: Sequence[int], *, name: str = "path") -> np.ndarray:
    """Check that path is a sequence of states each reachable from the previous one."""
    p = np.asarray(path)
    if p.ndim != 1 or p.size == 0:
        raise ValueError(f"{name} must be a non-empty 1-D sequence of state ids")
    if not np.issubdtype(p.dtype, np.integer):
        raise ValueError(f"{name} must hold integer state ids, got dtype {p.dtype}")
    if p.min() < 0 or p.max() >= mdp.n_states:
        bad = int(p[(p < 0) | (p >= mdp.n_states)][0])
        raise ValueError(f"{name} leaves the MDP: state {bad} is not in 0..{mdp.n_states - 1}")
    p = p.astype(np.int64)
    for t in range(len(p) - 1):
        u, v = p[t], p[t + 1]
        if mdp.next_states is not None:
            ok = bool(np.any(mdp.next_states[u] == v))
        else:
            ok = any(m[u, v] > 0 for m in mdp.transitions)
        if not ok:
            raise ValueError(f"{name} is not connected: step {t} goes from state {u} to {v}, which no action reaches")
    return p


def path_features(mdp: TabularMDP, path: Sequence[int]) -> np.ndarray:
    """Feature counts sum_t phi(s_t) of a path: its feature expectations mu (eq. 1)."""
    p = np.asarray(path, dtype=np.int64)
    return mdp.features[p].sum(axis=0)


def path_return(mdp: TabularMDP, path: Sequence[int], reward: np.ndarray) -> float:
    """sum_t R(s_t) along a path."""
    r = check_reward(mdp, reward)
    return float(r[np.asarray(path, dtype=np.int64)].sum())


def policy_evaluation(
    mdp: TabularMDP,
    policy: np.ndarray,
    reward: np.ndarray,
    *,
    discount: float = 1.0,
) -> np.ndarray:
    """V^pi for a stationary policy (deterministic actions (S,) or stochastic (S, A)).

    Solves the linear system (I - gamma P_pi) V = R on non-terminal states exactly (sparse LU);
    states from which pi never reaches a terminal state get -inf when undiscounted.
    """
    r = check_reward(mdp, reward)
    p_pi = _policy_matrix(mdp, policy)
    n = mdp.n_states
    live = ~mdp.terminal
    # Terminal states are absorbing with value R(g): move them to the right-hand side.
    a = sp.identity(n, format="csr") - discount * p_pi
    a = a[live][:, live]
    rhs = r[live] + discount * (p_pi[live][:, mdp.terminal] @ r[mdp.terminal])
    values = r.copy()
    if live.any():
        if discount == 1.0:
            # States that cannot reach a terminal make the system singular: find them first.
            reach = _reaches_terminal(mdp, p_pi)
            solvable = live & reach
            values[live & ~reach] = -np.inf if np.any(r[live & ~reach] < 0) else np.nan
            idx = np.flatnonzero(solvable)
            if idx.size:
                sub = (sp.identity(n, format="csr") - p_pi)[solvable][:, solvable]
                rhs_s = r[solvable] + p_pi[solvable][:, mdp.terminal] @ r[mdp.terminal]
                values[solvable] = sp.linalg.spsolve(sub.tocsc(), rhs_s)
        else:
            values[live] = sp.linalg.spsolve(a.tocsc(), rhs)
    return values


def _policy_matrix(mdp: TabularMDP, policy: np.ndarray) -> sp.csr_array:
    pol = np.asarray(policy)
    n = mdp.n_states
    if pol.shape == (n,):
        if not np.issubdtype(pol.dtype, np.integer) or pol.min() < 0 or pol.max() >= mdp.n_actions:
            raise ValueError(f"policy must hold action ids in 0..{mdp.n_actions - 1}")
        weights = np.zeros((n, mdp.n_actions))
        weights[np.arange(n), pol] = 1.0
    elif pol.shape == (n, mdp.n_actions):
        weights = pol.astype(np.float64)
        if np.any(weights < 0) or np.any(np.abs(weights.sum(axis=1) - 1) > 1e-8):
            raise ValueError("a stochastic policy's rows must be non-negative and sum to 1")
    else:
        raise ValueError(f"policy must have shape ({n},) or ({n}, {mdp.n_actions}), got {pol.shape}")
    p = sp.csr_array((n, n))
    for a, m in enumerate(mdp.transitions):
        p = p + sp.diags_array(weights[:, a]) @ m
    return sp.csr_array(p)


def _reaches_terminal(mdp: TabularMDP, p_pi: sp.csr_array) -> np.ndarray:
    """States from which the Markov chain P_pi reaches a terminal state with probability > 0."""
    reach = mdp.terminal.copy()
    frontier = reach.copy()
    while frontier.any():
        # (P_pi f)[s] > 0: s moves into the frontier with positive probability.
        nxt = (p_pi @ frontier.astype(np.float64)) > 0
        frontier = nxt & ~reach
        reach |= nxt
    return reach


def occupancy(mdp: TabularMDP, policy: np.ndarray, horizon: int) -> np.ndarray:
    """Expected visits E[sum_{t=0}^{H} 1{s_t = s}] under pi from D; terminal states count once."""
    if horizon < 0:
        raise ValueError(f"horizon must be >= 0, got {horizon}")
    pol = np.asarray(policy)
    time_indexed = pol.ndim == 2 and pol.shape == (horizon, mdp.n_states)
    stationary = None if time_indexed else _policy_matrix(mdp, pol)
    d = mdp.start.copy()
    visits = d.copy()
    for t in range(horizon):
        # Mass on terminal states stays there and is not counted again (absorbing, no reward).
        live = np.where(mdp.terminal, 0.0, d)
        p_t = _policy_matrix(mdp, pol[t]) if time_indexed else stationary
        d = p_t.T @ live
        visits += d
    return visits


def feature_expectations(mdp: TabularMDP, policy: np.ndarray, horizon: int) -> np.ndarray:
    """mu(pi) = E[sum_{t=0}^{H} phi(s_t)] (eq. 1), so that V(pi) = w . mu(pi)."""
    return occupancy(mdp, policy, horizon) @ mdp.features


def reachable_states(mdp: TabularMDP, state: int, eps: float = 0.0) -> np.ndarray:
    """States s'' with P(s'' | state, a) > eps for some action a (paper Section 3.3)."""
    if not 0 <= state < mdp.n_states:
        raise ValueError(f"state {state} is outside the MDP's states 0..{mdp.n_states - 1}")
    if not 0.0 <= eps < 1.0:
        raise ValueError(f"eps must lie in [0, 1), got {eps}")
    found: set[int] = set()
    for m in mdp.transitions:
        lo, hi = m.indptr[state], m.indptr[state + 1]
        found.update(int(j) for j, p in zip(m.indices[lo:hi], m.data[lo:hi]) if p > eps)
    return np.asarray(sorted(found), dtype=np.int64)


def hamming_loss_vector(mdp: TabularMDP, expert_path: Sequence[int]) -> np.ndarray:
    """Per-state loss for margin scaling: 1 on the expert's states, 0 elsewhere.

    The structured loss of a path pi against the expert's path E is the number of expert states
    pi misses, L(E, pi) = |E| - sum_t 1{s_t in E} for simple paths (Ratliff et al. 2006 use
    such Hamming losses). Written per state it is |E| minus this vector summed along pi, so the
    loss-augmented reward R(s) - l(s) stays <= 0 whenever R is, and the exact shortest-path
    solver still applies.
    """
    loss = np.zeros(mdp.n_states)
    loss[np.unique(np.asarray(expert_path, dtype=np.int64))] = 1.0
    return loss


# --- horizons -----------------------------------------------------------------------------

#: With rewards of either sign, planners look for the best path that reaches its goal within
#: this many times the fewest steps to it (the finite horizon H of the paper's Section 2).
HORIZON_FACTOR = 2


def fewest_steps(mdp: TabularMDP, start: int | None = None, goals: np.ndarray | None = None) -> int:
    """The fewest actions from ``start`` (default: the start state) to a goal of a
    deterministic MDP (``goals`` overrides its terminal states); ValueError if none is reachable."""
    s0 = mdp.start_state if start is None else int(start)
    if not 0 <= s0 < mdp.n_states:
        raise ValueError(f"start state {s0} is outside the MDP's states 0..{mdp.n_states - 1}")
    values = shortest_path(mdp, -np.ones(mdp.n_states), goals=goals).values
    if not np.isfinite(values[s0]):
        raise ValueError(f"no goal is reachable from state {s0}")
    # Every visited state costs 1, the start and the goal included: steps = states - 1.
    return int(round(-values[s0])) - 1


def planning_horizon(
    mdp: TabularMDP, start: int | None = None, goals: np.ndarray | None = None, *, factor: float = HORIZON_FACTOR
) -> int:
    """H = factor x the fewest steps from start to a goal, plus one: the finite horizon every
    planner and learner of the suite uses when rewards may be positive (Section 2's H).

    With the default factor 2, a path may take twice the fewest steps (and one more, so that
    a start next to its goal still leaves room to wander); the sign-free gridworld planners,
    the margin planner's competing paths and MaxEnt IRL's path distribution all use it.
    """
    if not np.isfinite(factor) or factor < 1:
        raise ValueError(f"factor must be a number >= 1, got {factor}")
    return int(factor * fewest_steps(mdp, start, goals)) + 1


# --- dense export for the tabular tools users already have ---------------------------------

#: The export refuses to allocate more than this for the dense transition tensor (256 MiB;
#: the 111 x 111 gridworld would need 3.4 GB).
DENSE_MAX_BYTES = 256 * 2**20


@dataclass(frozen=True)
class DenseMDP:
    """A TabularMDP as dense arrays with one extra absorbing state, in the layout of seals'
    ``TabularModelPOMDP`` (``transition_matrix[s, a, s']``, ``observation_matrix``,
    ``initial_state_dist``) that imitation's ``mce_partition_fh`` and ``mce_occupancy_measures``
    read.

    The suite's terminal states end an episode after their own reward is counted. A dense
    model has no such notion, so every action of a terminal state leads to the extra state
    ``absorbing`` (index S, all features zero), which loops to itself: the goal's reward is
    earned once, and nothing after it. (Its A identical self-loops still carry log A of
    causal entropy per step in a maximum-entropy model; see :mod:`hal_learn.maxent`.)
    """

    transition: np.ndarray
    """(S + 1, A, S + 1) probabilities P(s' | s, a); rows sum to one."""
    features: np.ndarray
    """(S + 1, n) feature matrix; the absorbing row is zero."""
    initial: np.ndarray
    """(S + 1,) start distribution (no mass on the absorbing state)."""
    absorbing: int
    """Index of the absorbing state (= the TabularMDP's n_states)."""

    @property
    def n_states(self) -> int:
        return int(self.transition.shape[0])

    @property
    def n_actions(self) -> int:
        return int(self.transition.shape[1])

    def reward(self, w: np.ndarray) -> np.ndarray:
        """R(s) = w . phi(s) for every dense state (0 on the absorbing state)."""
        return self.features @ check_weights(w, self.features.shape[1])

    def to_tabular(self) -> TabularMDP:
        """The dense model back as a TabularMDP with no terminal states (the absorbing state is
        an ordinary state whose actions loop): the same process as the dense arrays describe."""
        mats = tuple(sp.csr_array(self.transition[:, a, :]) for a in range(self.n_actions))
        return TabularMDP(transitions=mats, features=self.features, start=self.initial, terminal=np.zeros(self.n_states, dtype=bool))


def to_dense(mdp: TabularMDP, *, max_bytes: int = DENSE_MAX_BYTES) -> DenseMDP:
    """Export a small TabularMDP to dense arrays with an absorbing goal (:class:`DenseMDP`).

    For interop with tools that take dense tabular models (imitation's MCE-IRL on seals'
    ``TabularModelPOMDP``). The tensor has (S + 1)^2 A entries: the export refuses when that
    would take more than ``max_bytes`` (default :data:`DENSE_MAX_BYTES`), naming the size; a
    19 x 19 gridworld (249 states) takes 2 MB, the paper's 111 x 111 grid would take 3.4 GB.
    """
    n, a = mdp.n_states + 1, mdp.n_actions
    need = n * n * a * 8
    if need > max_bytes:
        raise ValueError(
            f"a dense export of this MDP ({mdp.n_states} states, {a} actions) needs {need / 2**20:.0f} MiB "
            f"for the (S+1, A, S+1) tensor, more than max_bytes={max_bytes / 2**20:.0f} MiB; dense tools are for "
            "small MDPs (use the sparse TabularMDP, or raise max_bytes deliberately)"
        )
    trans = np.zeros((n, a, n))
    for k, m in enumerate(mdp.transitions):
        coo = m.tocoo()
        trans[coo.row, k, coo.col] = coo.data
    term = np.flatnonzero(mdp.terminal)
    trans[term, :, :] = 0.0
    trans[term, :, n - 1] = 1.0
    trans[n - 1, :, n - 1] = 1.0
    feats = np.zeros((n, mdp.n_features))
    feats[: n - 1] = mdp.features
    init = np.zeros(n)
    init[: n - 1] = mdp.start
    return DenseMDP(transition=trans, features=feats, initial=init, absorbing=n - 1)
