"""Known-answer tests of the tabular MDP core (hal_envs.tabular).

Random deterministic grids check the solvers against each other (value iteration, Dijkstra,
exact policy evaluation, brute-force enumeration for finite horizons); small hand-built MDPs
check the optimum, stochastic transitions and occupancy; bad inputs must raise a ValueError that
names the problem.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import given, settings
from hypothesis import strategies as st

from hal_envs.tabular import (
    TabularMDP,
    best_path,
    check_weights,
    feature_expectations,
    occupancy,
    path_features,
    path_return,
    policy_evaluation,
    reachable_states,
    rollout_path,
    shortest_path,
    validate_path,
    value_iteration,
)

MOVES = [(-1, 0), (0, 1), (1, 0), (0, -1)]


def random_grid(seed: int, rows: int, cols: int, *, wall_p: float = 0.2, zero_p: float = 0.3, n_features: int = 3):
    """A random deterministic grid MDP: some cells blocked, features >= 0, costs with zeros.

    Returns (mdp, reward) with reward = -(phi @ w) <= 0, exactly 0 on a share of the cells.
    """
    rng = np.random.default_rng(seed)
    free = rng.random((rows, cols)) >= wall_p
    free.flat[rng.integers(rows * cols)] = True
    ids = -np.ones((rows, cols), dtype=np.int64)
    cells = np.argwhere(free)
    ids[free] = np.arange(len(cells))
    nxt = np.empty((len(cells), 4), dtype=np.int64)
    for s, (r, c) in enumerate(cells):
        for a, (dr, dc) in enumerate(MOVES):
            rr, cc = r + dr, c + dc
            ok = 0 <= rr < rows and 0 <= cc < cols and free[rr, cc]
            nxt[s, a] = ids[rr, cc] if ok else s
    phi = rng.integers(0, 3, size=(len(cells), n_features)).astype(np.float64)
    phi[rng.random(len(cells)) < zero_p] = 0.0
    w = rng.uniform(0.1, 2.0, size=n_features)
    goal = int(rng.integers(len(cells)))
    start = int(rng.integers(len(cells)))
    mdp = TabularMDP.from_next_states(nxt, phi, start=start, terminal=[goal])
    return mdp, -(phi @ w)


def chain_mdp():
    """Hand-solvable: 0 -> {1 (dear) -> 4, 2 -> 3 -> 4 (cheap)}; 4 is the goal.

    R = [-1, -5, -1, -1, 0]. Best from 0: 0, 2, 3, 4 with return -3 (vs 0, 1, 4: -6).
    Actions: 0 = "top" branch, 1 = "bottom" branch; on the branches both actions go forward.
    """
    nxt = np.array([[1, 2], [4, 4], [3, 3], [4, 4], [4, 4]])
    phi = np.array([[1.0], [5.0], [1.0], [1.0], [0.0]])
    return TabularMDP.from_next_states(nxt, phi, start=0, terminal=[4]), -phi[:, 0]


# --- solvers agree -------------------------------------------------------------------------


@given(seed=st.integers(0, 2**31 - 1), rows=st.integers(1, 8), cols=st.integers(1, 8))
def test_value_iteration_equals_shortest_path_on_random_grids(seed, rows, cols):
    mdp, r = random_grid(seed, rows, cols)
    vi = value_iteration(mdp, r)
    sp_ = shortest_path(mdp, r)
    assert vi.converged
    np.testing.assert_array_equal(np.isfinite(vi.values), np.isfinite(sp_.values))
    fin = np.isfinite(sp_.values)
    np.testing.assert_allclose(vi.values[fin], sp_.values[fin], rtol=0, atol=1e-9)
    # Both greedy policies realise the optimum: following them from any state that can reach
    # the goal gets there with the optimal return, zero-cost ties (which tie with bumping into
    # a wall or stepping back and forth) included.
    for res in (sp_, vi):
        for s in np.flatnonzero(fin):
            path = rollout_path(mdp, res.policy, int(s))
            assert mdp.terminal[path[-1]]
            assert path_return(mdp, path, r) == pytest.approx(sp_.values[s], abs=1e-9)


@given(seed=st.integers(0, 2**31 - 1), rows=st.integers(1, 3), cols=st.integers(1, 3), horizon=st.integers(0, 5))
def test_finite_horizon_value_iteration_matches_enumeration(seed, rows, cols, horizon):
    mdp, r = random_grid(seed, rows, cols, wall_p=0.0)
    # Rewards of either sign: finite horizons are well posed without the r <= 0 assumption.
    r = r + np.random.default_rng(seed).uniform(-1, 1.5, size=r.shape)
    res = value_iteration(mdp, r, horizon=horizon)
    assert res.policy.shape == (horizon, mdp.n_states)
    for s0 in range(mdp.n_states):
        best = -np.inf
        for seq in itertools.product(range(mdp.n_actions), repeat=horizon):
            s, total = s0, r[s0]
            for a in seq:
                if mdp.terminal[s]:
                    break
                s = int(mdp.next_states[s, a])
                total += r[s]
            if mdp.terminal[s]:
                best = max(best, total)
        assert res.values[s0] == pytest.approx(best, abs=1e-9)


@given(seed=st.integers(0, 2**31 - 1), rows=st.integers(2, 7), cols=st.integers(2, 7))
def test_policy_evaluation_equals_path_return_of_shortest_path_policy(seed, rows, cols):
    mdp, r = random_grid(seed, rows, cols, zero_p=0.0)
    res = shortest_path(mdp, r)
    v = policy_evaluation(mdp, res.policy, r)
    fin = np.isfinite(res.values)
    np.testing.assert_allclose(v[fin], res.values[fin], atol=1e-8)
    s0 = mdp.start_state
    if fin[s0]:
        path = best_path(mdp, r)
        assert v[s0] == pytest.approx(path_return(mdp, path, r), abs=1e-8)


@given(seed=st.integers(0, 2**31 - 1), rows=st.integers(1, 8), cols=st.integers(1, 8), n_goals=st.integers(1, 3))
def test_best_path_is_the_rollout_of_the_shortest_path_policy(seed, rows, cols, n_goals):
    """best_path follows Dijkstra's successors directly (no policy argmax, the solver's graph
    reused across calls); the path must be exactly the rollout of shortest_path's policy, for
    the MDP's goal and for goals given, zero-cost ties included, and repeated calls with other
    rewards on the same MDP must not see each other's costs."""
    mdp, r = random_grid(seed, rows, cols)
    rng = np.random.default_rng(seed)
    for reward in (r, r * rng.uniform(0.0, 2.0, size=r.shape), r):
        goals = np.unique(rng.integers(0, mdp.n_states, size=n_goals))
        for g in (None, goals):
            res = shortest_path(mdp, reward, goals=g)
            for s0 in np.flatnonzero(np.isfinite(res.values))[:5]:
                goal_mask = mdp.terminal if g is None else np.isin(np.arange(mdp.n_states), g)
                want = [int(s0)]
                while not goal_mask[want[-1]]:
                    want.append(int(mdp.next_states[want[-1], res.policy[want[-1]]]))
                np.testing.assert_array_equal(best_path(mdp, reward, int(s0), goals=g), want)


@given(seed=st.integers(0, 2**31 - 1), rows=st.integers(2, 6), cols=st.integers(2, 6))
def test_feature_expectations_of_a_fixed_path_equal_summed_features(seed, rows, cols):
    mdp, r = random_grid(seed, rows, cols)
    res = shortest_path(mdp, r)
    s0 = mdp.start_state
    if not np.isfinite(res.values[s0]):
        return
    path = rollout_path(mdp, res.policy)
    summed = mdp.features[path].sum(axis=0)
    np.testing.assert_allclose(path_features(mdp, path), summed)
    # The occupancy of the deterministic policy that walks this path counts each visited state.
    horizon = len(path) - 1
    np.testing.assert_allclose(feature_expectations(mdp, res.policy, horizon), summed, atol=1e-12)
    occ = occupancy(mdp, res.policy, horizon)
    np.testing.assert_allclose(occ, np.bincount(path, minlength=mdp.n_states), atol=1e-12)
    # Past the goal nothing more is counted: the goal is absorbing and pays once.
    np.testing.assert_allclose(feature_expectations(mdp, res.policy, horizon + 5), summed, atol=1e-12)
    assert path_return(mdp, path, r) == pytest.approx(r[path].sum())


# --- hand-solved MDPs ----------------------------------------------------------------------


def test_small_mdp_with_known_optimum():
    mdp, r = chain_mdp()
    for res in (value_iteration(mdp, r), shortest_path(mdp, r)):
        np.testing.assert_allclose(res.values, [-3.0, -5.0, -2.0, -1.0, 0.0])
        assert res.policy[0] == 1
    np.testing.assert_array_equal(best_path(mdp, r), [0, 2, 3, 4])
    # Finite horizon 2 only allows the dear branch.
    h2 = value_iteration(mdp, r, horizon=2)
    assert h2.values[0] == pytest.approx(-6.0)
    assert h2.policy[0, 0] == 0
    assert value_iteration(mdp, r, horizon=1).values[0] == -np.inf
    np.testing.assert_array_equal(reachable_states(mdp, 0), [1, 2])
    np.testing.assert_allclose(policy_evaluation(mdp, np.zeros(5, dtype=int), r)[0], -6.0)


def test_stochastic_transitions():
    # State 0: action 0 reaches the goal 2 with prob 1/2 (else stays), action 1 goes via the
    # dear state 1. R = [-1, -3, 0]: V(0) = -1 + V(0)/2 under action 0, so V = -2; action 1: -4.
    p0 = sp.csr_array(np.array([[0.5, 0.0, 0.5], [0.0, 0.0, 1.0], [0.0, 0.0, 1.0]]))
    p1 = sp.csr_array(np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 1.0]]))
    phi = np.array([[1.0], [3.0], [0.0]])
    mdp = TabularMDP(transitions=(p0, p1), features=phi, start=0, terminal=[2])
    assert not mdp.is_deterministic
    r = mdp.reward(np.array([-1.0]))
    res = value_iteration(mdp, r, tol=1e-12)
    assert res.values[0] == pytest.approx(-2.0, abs=1e-8)
    assert res.policy[0] == 0
    np.testing.assert_allclose(policy_evaluation(mdp, np.array([0, 0, 0]), r), [-2.0, -3.0, 0.0], atol=1e-10)
    np.testing.assert_allclose(policy_evaluation(mdp, np.array([1, 0, 0]), r), [-4.0, -3.0, 0.0], atol=1e-10)
    # A stochastic policy mixing both halves: V = -1 + 0.5 (0.5 V) + 0.5 (-3) -> V = -10/3.
    mix = np.array([[0.5, 0.5], [1.0, 0.0], [1.0, 0.0]])
    assert policy_evaluation(mdp, mix, r)[0] == pytest.approx(-10.0 / 3.0, abs=1e-10)
    # Discounted: V = -1 + g (V / 2), V = -1 / (1 - g / 2).
    g = 0.9
    vd = value_iteration(mdp, r, discount=g, tol=1e-12)
    assert vd.values[0] == pytest.approx(-1.0 / (1.0 - g / 2), abs=1e-8)
    # Expected visits of state 0 under action 0: a geometric count, 1 + 1/2 + 1/4 + ...
    occ = occupancy(mdp, np.array([0, 0, 0]), horizon=60)
    assert occ[0] == pytest.approx(2.0, abs=1e-9)
    assert occ[2] == pytest.approx(1.0, abs=1e-9)
    np.testing.assert_array_equal(reachable_states(mdp, 0), [0, 1, 2])


# --- bad input -----------------------------------------------------------------------------


def test_features_with_the_wrong_shape_raise():
    nxt = np.array([[1], [1]])
    with pytest.raises(ValueError, match="features"):
        TabularMDP.from_next_states(nxt, np.ones(2), start=0, terminal=[1])
    with pytest.raises(ValueError, match="features"):
        TabularMDP.from_next_states(nxt, np.ones((3, 2)), start=0, terminal=[1])
    with pytest.raises(ValueError, match=r"transitions\[0\] has shape"):
        TabularMDP(transitions=(sp.identity(2, format="csr"),), features=np.ones((3, 1)), start=0, terminal=[1])
    with pytest.raises(ValueError, match="NaN"):
        TabularMDP.from_next_states(nxt, np.array([[np.nan], [1.0]]), start=0, terminal=[1])


def test_transition_row_that_does_not_sum_to_one_raises():
    bad = sp.csr_array(np.array([[0.5, 0.4], [0.0, 1.0]]))
    with pytest.raises(ValueError, match=r"row 0 sums to 0.9"):
        TabularMDP(transitions=(bad,), features=np.ones((2, 1)), start=0, terminal=[1])


def test_start_state_outside_the_mdp_raises():
    nxt = np.array([[1], [1]])
    with pytest.raises(ValueError, match="start state 5 is outside"):
        TabularMDP.from_next_states(nxt, np.ones((2, 1)), start=5, terminal=[1])
    mdp, _ = chain_mdp()
    with pytest.raises(ValueError, match="start state -1 is outside"):
        rollout_path(mdp, np.zeros(5, dtype=int), start=-1)


def test_nan_weights_raise():
    mdp, _ = chain_mdp()
    with pytest.raises(ValueError, match="w contains NaN"):
        mdp.reward(np.array([np.nan]))
    with pytest.raises(ValueError, match="weights contains NaN"):
        check_weights([1.0, np.nan], 2, name="weights")
    with pytest.raises(ValueError, match=r"w must have shape \(1,\)"):
        mdp.reward(np.ones(3))
    with pytest.raises(ValueError, match="reward contains NaN"):
        value_iteration(mdp, np.array([0.0, np.nan, 0.0, 0.0, 0.0]))


def test_path_that_is_not_connected_raises():
    mdp, r = chain_mdp()
    validate_path(mdp, [0, 2, 3, 4])
    with pytest.raises(ValueError, match="not connected: step 1 goes from state 2 to 4"):
        validate_path(mdp, [0, 2, 4])
    with pytest.raises(ValueError, match="leaves the MDP"):
        validate_path(mdp, [0, 9])


def test_shortest_path_refuses_positive_rewards():
    mdp, r = chain_mdp()
    with pytest.raises(ValueError, match="rewards <= 0"):
        shortest_path(mdp, -r)


def test_paper_gridworld_mdp_fits_in_a_few_megabytes():
    from hal_envs.gridworld import make_gridworld

    mdp = make_gridworld(0).mdp
    assert mdp.n_states == 10_360
    # Dense S x A x S float64 would be 10360^2 * 4 * 8 bytes, about 3.4 GB.
    assert 1e6 < mdp.nbytes < 8 * 2**20
    assert all(m.nnz == mdp.n_states for m in mdp.transitions)


@given(seed=st.integers(0, 10_000), horizon=st.integers(8, 40))
@settings(max_examples=20, deadline=None)
def test_best_path_with_positive_rewards_attains_finite_horizon_value(seed, horizon):
    """With rewards of either sign, best_path returns a goal-reaching path of at most H steps
    whose return equals finite-horizon value iteration's value at the start."""
    rng = np.random.default_rng(seed)
    mdp, _ = random_grid(seed, 5, 6)
    r = rng.normal(size=mdp.n_states)
    vi = value_iteration(mdp, r, horizon=horizon)
    s0 = mdp.start_state
    if not np.isfinite(vi.values[s0]):
        with pytest.raises(ValueError, match="within horizon"):
            best_path(mdp, r, horizon=horizon)
        return
    p = best_path(mdp, r, horizon=horizon)
    validate_path(mdp, p)
    assert p[0] == s0 and mdp.terminal[p[-1]] and p.size - 1 <= horizon
    assert path_return(mdp, p, r) == pytest.approx(vi.values[s0], abs=1e-9)
    # goals= overrides the terminal states (where reachable within the horizon).
    other = int(rng.integers(mdp.n_states))
    reach = value_iteration(mdp, r, horizon=mdp.n_states, goals=[other]).values[s0]
    if other != s0 and np.isfinite(reach):
        q = best_path(mdp, r, horizon=mdp.n_states, goals=[other])
        assert q[-1] == other and path_return(mdp, q, r) == pytest.approx(reach, abs=1e-9)
