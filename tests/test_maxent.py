"""Known-answer tests of maximum causal entropy IRL, behaviour cloning and the projection method.

- soft value iteration and the occupancy measure against brute-force enumeration of every
  action sequence on tiny MDPs (deterministic: the MCE path distribution is exp(R(path)) / Z),
  and against a dense transcription of eqs. 9.1-9.3 on stochastic ones;
- the stationary solution against a long finite horizon;
- the gradient of the dual against central finite differences;
- recovery of a planted reward: fed the planted model's own expected feature counts, the fit
  returns the planted w; on small gridworlds, demonstrations of an optimal expert give a reward
  whose plans are near the expert's;
- the banded fast path equals the whole-MDP functions.
"""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import given, settings
from hypothesis import strategies as st

from hal_envs.gridworld import Expert, flat_plan, make_gridworld, true_weights
from hal_envs.tabular import TabularMDP, path_return
from hal_learn import BehaviourCloning, FlatApprenticeship, MaxEntIRL, PathDemo, GreedyAdvice
from hal_learn.bc import demo_choices, greedy_rollout
from hal_learn.maxent import (
    ChoiceSet,
    _band,
    _banded_passes,
    _fast_banded_passes,
    _kernels,
    choice_nll,
    demo_problem,
    maxent_objective,
    mce_occupancy,
    minimise_lbfgs,
    soft_policy,
    soft_value_iteration,
)

SMALL = dict(rooms_per_side=3, room_size=4, n_features=6)
W_PLANTED = np.array([-0.4, -0.9, -1.5, -2.2, -3.0, -4.1])


def _tiny_det_mdp(seed: int, n_states: int, n_actions: int, n_features: int = 3) -> TabularMDP:
    rng = np.random.default_rng(seed)
    nxt = rng.integers(0, n_states, size=(n_states, n_actions))
    # A chain 0 -> 1 -> ... -> goal through action 0 keeps the goal reachable.
    nxt[np.arange(n_states - 1), 0] = np.arange(1, n_states)
    phi = rng.random((n_states, n_features))
    return TabularMDP.from_next_states(nxt, phi, start=0, terminal=[n_states - 1])


def _enumerate(mdp: TabularMDP, reward: np.ndarray, horizon: int, reach_goal: bool):
    """log Z and expected visits over every distinct action sequence (stopping at the goal)."""
    seqs = {}
    for acts in itertools.product(range(mdp.n_actions), repeat=horizon):
        s, ret, visits, k = mdp.start_state, reward[mdp.start_state], [mdp.start_state], 0
        for a in acts:
            if mdp.terminal[s]:
                break
            s = int(mdp.next_states[s, a])
            ret += reward[s]
            visits.append(s)
            k += 1
        if reach_goal and not mdp.terminal[s]:
            continue
        seqs[acts[:k]] = (ret, visits)
    rets = np.array([r for r, _ in seqs.values()])
    log_z = float(np.log(np.sum(np.exp(rets - rets.max()))) + rets.max())
    probs = np.exp(rets - log_z)
    visits = np.zeros(mdp.n_states)
    for p, (_, vis) in zip(probs, seqs.values()):
        np.add.at(visits, vis, p)
    return log_z, visits


@given(seed=st.integers(0, 10_000), n_states=st.integers(3, 6), n_actions=st.integers(2, 3), horizon=st.integers(1, 5), reach=st.booleans())
@settings(max_examples=40, deadline=None)
def test_soft_value_iteration_matches_brute_force(seed, n_states, n_actions, horizon, reach):
    mdp = _tiny_det_mdp(seed, n_states, n_actions)
    r = mdp.features @ np.array([-1.0, 0.7, -0.3]) * (1 + seed % 5)
    if reach and horizon < n_states - 1:
        horizon = n_states - 1  # the chain must fit
    soft = soft_value_iteration(mdp, r, horizon=horizon, reach_goal=reach)
    log_z, visits = _enumerate(mdp, r, horizon, reach)
    assert soft.log_partition(mdp.start) == pytest.approx(log_z, abs=1e-9)
    occ = mce_occupancy(mdp, soft, per_time=True)
    np.testing.assert_allclose(occ.visits, visits, atol=1e-9)
    np.testing.assert_allclose(occ.per_time.sum(axis=0), occ.visits, atol=1e-12)
    # The banded fast path of the learner gives the same log Z and feature counts.
    band = _band(mdp, 0, mdp.terminal_states, horizon)
    log_z_b, mu_b = _banded_passes(band, r[band.order], horizon, 1.0, reach)
    assert log_z_b == pytest.approx(log_z, abs=1e-9)
    np.testing.assert_allclose(mu_b, visits @ mdp.features, atol=1e-9)
    # So does the compiled kernel (goal-reaching paths), unless it hands the case back.
    if reach and _kernels() is not None:
        out = _fast_banded_passes(band, r[band.order], horizon)
        if out is not None:
            assert out[0] == pytest.approx(log_z, abs=1e-9)
            np.testing.assert_allclose(out[1], visits @ mdp.features, atol=1e-9)


def test_policy_is_a_distribution_and_log_sum_exp_is_stable():
    mdp = _tiny_det_mdp(3, 6, 3)
    for scale in (1.0, 1e3, 1e5):  # exp(1e5) overflows: log-sum-exp must not
        r = -scale * mdp.features[:, 0]
        soft = soft_value_iteration(mdp, r, horizon=8)
        assert np.all(np.isfinite(soft.values[0][[0]]))
        pi = soft_policy(mdp, soft, t=0)
        live = ~mdp.terminal & np.isfinite(soft.values[0])
        np.testing.assert_allclose(pi[live].sum(axis=1), 1.0, atol=1e-12)
        assert np.all(pi >= 0)
        assert np.isfinite(mce_occupancy(mdp, soft).visits).all()


def _dense_reference(mdp: TabularMDP, r: np.ndarray, horizon: int, discount: float):
    """Eqs. 9.1-9.3 with a dense S x A x S tensor, read off the equations (tiny MDPs only);
    paths may end anywhere at the horizon (reach_goal=False)."""
    t = np.stack([m.toarray() for m in mdp.transitions], axis=1)  # (S, A, S)
    v = r.copy()
    vs = [v]
    for _ in range(horizon):
        with np.errstate(invalid="ignore"):
            ev = np.where(t > 0, t * np.where(np.isfinite(v), v, 0.0)[None, None, :], 0.0).sum(axis=2)
            ev[(t[:, :, ~np.isfinite(v)] > 0).any(axis=2)] = -np.inf
        q = discount * ev
        m = np.max(q, axis=1, keepdims=True)
        m = np.where(np.isfinite(m), m, 0.0)
        v = r + np.log(np.exp(q - m).sum(axis=1)) + m[:, 0]
        v = np.where(mdp.terminal, r, v)
        vs.append(v)
    vs.reverse()
    d = mdp.start.copy()
    visits = d.copy()
    for k in range(horizon):
        with np.errstate(invalid="ignore"):
            ev = np.where(t > 0, t * np.where(np.isfinite(vs[k + 1]), vs[k + 1], 0.0)[None, None, :], 0.0).sum(axis=2)
            ev[(t[:, :, ~np.isfinite(vs[k + 1])] > 0).any(axis=2)] = -np.inf
            pi = np.exp(discount * ev + r[:, None] - vs[k][:, None])
        pi[~np.isfinite(vs[k]) | mdp.terminal] = 0.0
        pi = np.nan_to_num(pi)
        d = np.einsum("s,sa,sap->p", d, pi, t)
        visits += discount ** (k + 1) * d
    return vs[0], visits


@pytest.mark.parametrize("discount", [1.0, 0.9])
def test_stochastic_mdp_matches_dense_equations(discount):
    rng = np.random.default_rng(7)
    n, a = 6, 3
    mats = []
    for _ in range(a):
        p = rng.random((n, n)) * (rng.random((n, n)) < 0.5)
        p[np.arange(n), (np.arange(n) + 1) % n] += 0.5
        mats.append(sp.csr_array(p / p.sum(axis=1, keepdims=True)))
    mdp = TabularMDP(transitions=tuple(mats), features=rng.random((n, 2)), start=0, terminal=[n - 1])
    r = mdp.features @ np.array([-1.0, -0.5])
    soft = soft_value_iteration(mdp, r, horizon=7, discount=discount, reach_goal=False)
    v0, visits = _dense_reference(mdp, r, 7, discount)
    np.testing.assert_allclose(soft.values[0], v0, atol=1e-10)
    np.testing.assert_allclose(mce_occupancy(mdp, soft).visits, visits, atol=1e-10)
    # Requiring the goal with certainty is impossible here within 2 steps: -inf, never NaN.
    short = soft_value_iteration(mdp, r, horizon=2, discount=discount)
    assert short.log_partition(mdp.start) == -np.inf
    assert not np.isnan(mce_occupancy(mdp, short).visits).any()


def test_stationary_equals_long_horizon():
    """Discounted without a horizon = a horizon long enough that gamma^H vanishes."""
    mdp = _tiny_det_mdp(11, 6, 3)
    r = mdp.features @ np.array([0.5, -1.0, 0.2])
    stat = soft_value_iteration(mdp, r, discount=0.8, tol=1e-13)
    assert stat.converged
    fin = soft_value_iteration(mdp, r, horizon=200, discount=0.8, reach_goal=False)
    np.testing.assert_allclose(stat.values, fin.values[0], atol=1e-9)
    np.testing.assert_allclose(mce_occupancy(mdp, stat).visits, mce_occupancy(mdp, fin).visits, atol=1e-8)
    # Undiscounted paths to the goal with costs large enough: converges, and matches too.
    cost = -5.0 - mdp.features[:, 0]
    stat1 = soft_value_iteration(mdp, cost, tol=1e-13)
    fin1 = soft_value_iteration(mdp, cost, horizon=300)
    assert stat1.converged
    np.testing.assert_allclose(stat1.values, fin1.values[0], atol=1e-9)
    np.testing.assert_allclose(mce_occupancy(mdp, stat1).visits, mce_occupancy(mdp, fin1).visits, atol=1e-8)
    # With zero costs the entropy of wandering diverges: reported, not hidden.
    assert not soft_value_iteration(mdp, np.zeros(mdp.n_states), max_iter=500).converged


def _small_demos(n: int, **kw):
    return [PathDemo(make_gridworld(200 + i, **SMALL).mdp, Expert(make_gridworld(200 + i, **SMALL), W_PLANTED).trajectory) for i in range(n)]


@pytest.mark.parametrize("reach_goal", [True, False])
@pytest.mark.parametrize("banded", [True, False])
def test_gradient_matches_finite_differences(reach_goal, banded):
    demos = _small_demos(2)
    probs = [demo_problem(demos[0]), demo_problem(PathDemo(demos[1].mdp, demos[1].path[:9]))]
    if not banded:
        probs = [dataclasses.replace(p, band=None) for p in probs]
    rng = np.random.default_rng(0)
    w = 0.3 * W_PLANTED + 0.1 * rng.normal(size=W_PLANTED.size)
    f, g = maxent_objective(w, probs, l2=0.7, reach_goal=reach_goal)
    eps = 1e-6
    fd = np.array([(maxent_objective(w + eps * e, probs, l2=0.7, reach_goal=reach_goal)[0] - maxent_objective(w - eps * e, probs, l2=0.7, reach_goal=reach_goal)[0]) / (2 * eps) for e in np.eye(w.size)])
    np.testing.assert_allclose(g, fd, rtol=1e-5, atol=1e-5)


def test_banded_passes_equal_the_whole_mdp():
    for demo in _small_demos(2) + [PathDemo(make_gridworld(7).mdp, Expert(make_gridworld(7), np.full(40, -1.0)).trajectory[:40])]:
        p = demo_problem(demo)
        full = dataclasses.replace(p, band=None)
        w = np.resize(-np.linspace(0.2, 2.0, demo.n_features), demo.n_features)
        f1, g1 = maxent_objective(w, [p])
        f2, g2 = maxent_objective(w, [full])
        assert f1 == pytest.approx(f2, abs=1e-9)
        np.testing.assert_allclose(g1, g2, atol=1e-8)


needs_numba = pytest.mark.skipif(_kernels() is None, reason="numba is not installed (the compiled kernel's tests)")


@needs_numba
@given(seed=st.integers(0, 10_000), scale=st.floats(0.0, 3.0), signs=st.booleans(), cut=st.integers(5, 60))
@settings(max_examples=25, deadline=None)
def test_compiled_kernel_equals_the_numpy_reference(seed, scale, signs, cut):
    """The scaled-exponential kernel = the log-space reference, on gridworld demonstrations of
    random length, for rewards of either sign and any size (or it hands the case back)."""
    world = make_gridworld(300 + seed % 7, **SMALL)
    path = Expert(world, W_PLANTED).trajectory
    p = demo_problem(PathDemo(world.mdp, path[: min(cut, path.size)]))
    rng = np.random.default_rng(seed)
    w = scale * (rng.normal(size=W_PLANTED.size) if signs else W_PLANTED * rng.random(W_PLANTED.size))
    r = p.band.features @ w
    ref = _banded_passes(p.band, r, p.horizon, 1.0, True)
    out = _fast_banded_passes(p.band, r, p.horizon)
    if out is None:
        return
    assert out[0] == pytest.approx(ref[0], rel=1e-11, abs=1e-11)
    np.testing.assert_allclose(out[1], ref[1], rtol=1e-10, atol=1e-10)


@needs_numba
def test_compiled_kernel_on_the_paper_grid_and_its_fallback():
    """On a 111 x 111 demonstration both backends give the same objective and gradient, and
    rewards too large for scaled exponentials (a live value would underflow) are handed back
    to the reference, so the objective is still the reference's."""
    world = make_gridworld(5)
    demo = PathDemo(world.mdp, Expert(world, true_weights(1)).trajectory)
    p = demo_problem(demo)
    assert p.band.first[p.horizon] <= np.flatnonzero(p.band.goal)[0] < p.band.counts[p.horizon]
    for scale, handed_back in ((0.3, False), (1.0, False), (20.0, True)):
        w = scale * true_weights(1)
        assert (_fast_banded_passes(p.band, p.band.features @ w, p.horizon) is None) == handed_back
        f1, g1 = maxent_objective(w, [p], l2=1.0, backend="numba")
        f2, g2 = maxent_objective(w, [p], l2=1.0, backend="numpy")
        assert f1 == pytest.approx(f2, rel=1e-12)
        np.testing.assert_allclose(g1, g2, rtol=1e-9, atol=1e-9 * np.abs(g2).max())


@needs_numba
def test_both_backends_fit_the_same_reward():
    demos = _small_demos(3)
    fast, ref = MaxEntIRL(backend="numba"), MaxEntIRL(backend="numpy")
    w1, w2 = fast.fit(demos).w, ref.fit(demos).w
    # The same optimum, to well within the stopping tolerance (the iterates agree to rounding).
    np.testing.assert_allclose(w1, w2, atol=1e-6)
    assert fast.result_.iterations == ref.result_.iterations


def test_fit_recovers_a_planted_reward_from_its_own_feature_counts():
    """With mu_E the planted model's expected counts and no L2, the optimum is the planted w."""
    demos = _small_demos(3)
    probs = []
    for d in demos:
        p = demo_problem(d)
        _, g = maxent_objective(W_PLANTED, [p])  # g = mu(w*) - mu_E
        probs.append(dataclasses.replace(p, expert_features=p.expert_features + g))
    res = minimise_lbfgs(lambda w: maxent_objective(w, probs), W_PLANTED.size, nonpositive=False, tol=1e-7, max_iter=500)
    assert res.converged
    np.testing.assert_allclose(res.w, W_PLANTED, atol=1e-3)


def test_maxent_learns_a_reward_whose_plans_match_the_expert():
    demos = _small_demos(4)
    for nonpositive in (False, True):
        learner = MaxEntIRL(nonpositive=nonpositive)
        reward = learner.fit(demos)
        res = learner.result_
        assert res.converged and res.gradient_norm <= res.tolerance
        assert res.iterations == len(res.history) and res.evaluations >= res.iterations
        assert reward.feature_names == demos[0].mdp.feature_names
        if nonpositive:
            assert np.all(reward.w <= 0)
        cos = reward.w @ W_PLANTED / (np.linalg.norm(reward.w) * np.linalg.norm(W_PLANTED))
        assert cos > 0.9
        subs = []
        for k in range(6):
            world = make_gridworld(900 + k, **SMALL)
            ex = Expert(world, W_PLANTED)
            v_star = path_return(world.mdp, ex.trajectory, ex.reward)
            subs.append((v_star - path_return(world.mdp, flat_plan(world, reward.w), ex.reward)) / abs(v_star))
        assert np.mean(subs) < 0.05


def test_maxent_takes_greedy_advice_as_one_step_choices():
    demos = _small_demos(1)
    world = make_gridworld(200, **SMALL)
    ex = Expert(world, W_PLANTED)
    advice = [GreedyAdvice.from_mdp(world.mdp, g.state, g.chosen) for g in ex.greedy_advice(5, np.random.default_rng(0))]
    a = MaxEntIRL()
    a.fit(demos)
    b = MaxEntIRL()
    b.fit([*demos, *advice])
    assert b.result_.converged and not np.allclose(a.w_, b.w_)


def test_choice_nll_known_answer_and_gradient():
    # Two options, features 1 and 0: P(chosen) = sigmoid(w) -> nll = log(1 + e^-w).
    cs = ChoiceSet.from_options([np.array([[1.0], [0.0]])])
    for w in (-2.0, 0.0, 3.0):
        nll, g = choice_nll(np.array([w]), cs)
        assert nll == pytest.approx(np.log1p(np.exp(-w)))
        assert g[0] == pytest.approx(-1.0 / (1.0 + np.exp(w)))
    rng = np.random.default_rng(1)
    cs = ChoiceSet.from_options([rng.random((k, 4)) for k in (2, 3, 5)])
    w = rng.normal(size=4)
    _, g = choice_nll(w, cs)
    fd = [(choice_nll(w + 1e-6 * e, cs)[0] - choice_nll(w - 1e-6 * e, cs)[0]) / 2e-6 for e in np.eye(4)]
    np.testing.assert_allclose(g, fd, rtol=1e-6, atol=1e-8)


def test_behaviour_cloning_recovers_planted_logits():
    """Choices sampled from a planted conditional logit: the MLE converges to the planted w."""
    rng = np.random.default_rng(3)
    w_true = np.array([1.5, -2.0, 0.5])
    advice = []
    for _ in range(4000):
        opts = rng.random((4, 3))
        p = np.exp(opts @ w_true)
        k = rng.choice(4, p=p / p.sum())
        advice.append(GreedyAdvice(chosen=opts[k], alternatives=np.delete(opts, k, axis=0)))
    bc = BehaviourCloning(l2=0.0)
    reward = bc.fit(advice)
    assert bc.result_.converged
    np.testing.assert_allclose(reward.w, w_true, atol=0.25)


def test_behaviour_cloning_of_demonstrations_and_its_greedy_rollout():
    demos = _small_demos(3)
    assert len(demo_choices(demos[0])) == demos[0].n_actions
    bc = BehaviourCloning()
    reward = bc.fit(demos)
    assert bc.result_.converged and reward.w.shape == (SMALL["n_features"],)
    mdp = demos[0].mdp
    path = greedy_rollout(mdp, reward.w, max_steps=50)
    assert path[0] == mdp.start_state and path.size <= 51
    assert all(int(b) in mdp.next_states[int(a)] for a, b in zip(path[:-1], path[1:]))


def test_projection_method_closes_the_feature_gap():
    demos = _small_demos(4)
    for nonpositive in (False, True):
        learner = FlatApprenticeship(method="projection", nonpositive=nonpositive)
        reward = learner.fit(demos)
        res = learner.result_
        gaps = [h.objective for h in res.history]
        assert all(b <= a + 1e-9 for a, b in zip(gaps, gaps[1:]))  # the projection never moves away
        if nonpositive:
            assert np.all(reward.w <= 0)
        subs = []
        for k in range(6):
            world = make_gridworld(900 + k, **SMALL)
            ex = Expert(world, W_PLANTED)
            v_star = path_return(world.mdp, ex.trajectory, ex.reward)
            subs.append((v_star - path_return(world.mdp, flat_plan(world, reward.w), ex.reward)) / abs(v_star))
        assert np.mean(subs) < 0.1


def test_learners_refuse_bad_input():
    demos = _small_demos(1)
    with pytest.raises(ValueError, match="at least one PathDemo"):
        MaxEntIRL().fit([])
    with pytest.raises(ValueError, match="PathDemo or a GreedyAdvice"):
        MaxEntIRL().fit([np.zeros(3)])
    with pytest.raises(ValueError, match="mixed feature dimensions"):
        MaxEntIRL().fit([*demos, GreedyAdvice(chosen=np.zeros(2), alternatives=np.ones((1, 2)))])
    for kwargs, match in [({"l2": -1}, "l2"), ({"discount": 0.0}, "discount"), ({"tol": 0}, "tol"), ({"max_iter": 0}, "max_iter"), ({"horizon_factor": 0.5}, "horizon_factor"), ({"backend": "cuda"}, "backend must be one of")]:
        with pytest.raises(ValueError, match=match):
            MaxEntIRL(**kwargs)
    with pytest.raises(ValueError, match="needs advice"):
        BehaviourCloning().fit([])
    with pytest.raises(ValueError, match="method must be one of"):
        FlatApprenticeship(method="dagger")
    with pytest.raises(ValueError, match="PathDemo trajectories only"):
        FlatApprenticeship().fit([GreedyAdvice(chosen=np.zeros(2), alternatives=np.ones((1, 2)))])
    with pytest.raises(RuntimeError, match="fit"):
        MaxEntIRL().w_
