"""Known-answer and property tests of the learner core: advice, the eq. 3 QP, HAL, flat AL."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hal_envs.gridworld import Expert, flat_plan, hierarchical_plan, make_gridworld, room_mdp
from hal_envs.tabular import TabularMDP, best_path, path_return
from hal_learn import HAL, FlatApprenticeship, GreedyAdvice, PathDemo, load_greedy_advice, save_greedy_advice
from hal_learn.hal import greedy_block
from hal_learn.qp import ConstraintBlock, solve_margin_qp


def _cos(a: np.ndarray, b: np.ndarray) -> float:
    return float(a @ b / (np.linalg.norm(a) * np.linalg.norm(b)))


# --- the QP (eq. 3) --------------------------------------------------------------------------


@given(seed=st.integers(0, 10_000), n=st.integers(2, 8), rows=st.integers(1, 30))
@settings(max_examples=25, deadline=None)
def test_qp_separable_constraints_are_met_with_margin(seed, n, rows):
    """On a separable set, the QP's solution satisfies every constraint with margin 1, no slack."""
    rng = np.random.default_rng(seed)
    w_true = rng.normal(size=n)
    a = rng.normal(size=(rows, n))
    # Flip rows to the positive side of w_true and push them 0.1 further: separable.
    a = np.where((a @ w_true)[:, None] < 0, -a, a) + 0.1 * w_true / (w_true @ w_true)
    scale = 1.0 / np.min(a @ w_true)
    assert np.all(a @ (scale * w_true) >= 1 - 1e-9)
    blk = ConstraintBlock(a=a, b=np.ones(rows), owner=np.arange(rows), n_slacks=rows)
    sol = solve_margin_qp(n, blk, None, c_low=1e4)
    assert np.all(a @ sol.w >= 1 - 1e-5)
    assert np.all(sol.xi <= 1e-5)
    # Minimum norm: no larger than the scaled planted separator.
    assert np.linalg.norm(sol.w) <= np.linalg.norm(scale * w_true) + 1e-6


def test_qp_two_constraints_known_answer():
    """min 1/2||w||^2 s.t. w1 >= 1, w2 >= 1 has the answer w = (1, 1)."""
    blk = ConstraintBlock(a=np.eye(2), b=np.ones(2), owner=np.array([0, 1]), n_slacks=2)
    sol = solve_margin_qp(2, blk, None, c_low=100.0)
    np.testing.assert_allclose(sol.w, [1.0, 1.0], atol=1e-6)
    np.testing.assert_allclose(sol.objective, 1.0, atol=1e-6)


def test_qp_slack_known_answer():
    """min 1/2 w^2 + C xi s.t. w >= 1 - xi: w = min(1, C)."""
    blk = ConstraintBlock(a=np.ones((1, 1)), b=np.ones(1), owner=np.array([0]), n_slacks=1)
    for c, expect in [(0.25, 0.25), (0.5, 0.5), (3.0, 1.0)]:
        sol = solve_margin_qp(1, blk, None, c_low=c)
        np.testing.assert_allclose(sol.w, [expect], atol=1e-6)


def test_qp_nonpositive_constraint():
    blk = ConstraintBlock(a=-np.eye(3), b=np.ones(3), owner=np.arange(3), n_slacks=3)
    sol = solve_margin_qp(3, blk, None, c_low=10.0, nonpositive=True)
    assert np.all(sol.w <= 0)
    np.testing.assert_allclose(sol.w, -1.0, atol=1e-6)


@pytest.mark.parametrize("kwargs, match", [({"c_low": 0.0}, "C_l and C_h"), ({"c_high": -1.0}, "C_l and C_h"), ({"solver": "NOPE"}, "not an installed cvxpy solver")])
def test_qp_bad_input(kwargs, match):
    blk = ConstraintBlock(a=np.eye(2), b=np.ones(2), owner=np.array([0, 1]), n_slacks=2)
    with pytest.raises(ValueError, match=match):
        solve_margin_qp(2, blk, None, **kwargs)


@given(
    seed=st.integers(0, 10_000),
    n=st.integers(1, 41),
    low_rows=st.integers(0, 30),
    low_slacks=st.integers(0, 6),
    high_rows=st.integers(0, 8),
    high_slacks=st.integers(0, 5),
    c_high=st.sampled_from([1.0, 11.3, 100.0]),
    nonpositive=st.booleans(),
)
@settings(max_examples=40, deadline=None)
def test_qp_direct_clarabel_equals_the_cvxpy_path(seed, n, low_rows, low_slacks, high_rows, high_slacks, c_high, nonpositive):
    """The default QP path hands Clarabel cvxpy's own problem data, so it returns cvxpy's
    solution bit for bit: w, both slack vectors, the objective and the status (issue 14: the
    committed leaderboard rows, which hold w to 9 decimals, depend on it)."""
    rng = np.random.default_rng(seed)

    def block(rows, slacks, rhs):
        if slacks == 0:
            return None
        rows = rows if slacks else 0
        a = rng.normal(size=(rows, n)) * rng.integers(0, 2, size=(rows, n))  # feature differences have zeros
        return ConstraintBlock(a=a, b=rhs * rng.uniform(0.5, 3.0, rows), owner=rng.integers(0, slacks, rows), n_slacks=slacks)

    low, high = block(low_rows, low_slacks, 1.0), block(high_rows, high_slacks, 2.5)
    if low is None and high is None:
        return
    kw = dict(c_low=1.0, c_high=c_high, nonpositive=nonpositive)
    fast, ref = solve_margin_qp(n, low, high, **kw), solve_margin_qp(n, low, high, via_cvxpy=True, **kw)
    np.testing.assert_array_equal(fast.w, ref.w)
    np.testing.assert_array_equal(fast.xi, ref.xi)
    np.testing.assert_array_equal(fast.eta, ref.eta)
    assert fast.objective == ref.objective
    assert fast.status == ref.status


# --- a small synthetic hierarchy -------------------------------------------------------------

SMALL = dict(rooms_per_side=4, room_size=5, n_features=8)
W_PLANTED = np.array([-0.5, -0.7, -1.2, -1.5, -1.8, -3.0, -4.0, -4.5])


def _small_data(n_mdps: int, seed: int = 0):
    demos, advice, flat = [], [], []
    rng = np.random.default_rng(seed)
    for i in range(n_mdps):
        world = make_gridworld(1000 + i, **SMALL)
        ex = Expert(world, W_PLANTED)
        demos.append(PathDemo(room_mdp(world), ex.room_path, low_level_steps=ex.trajectory.size - 1, domain="gridworld-rooms"))
        n = min(ex.trajectory.size - 1, 3 * (ex.room_path.size - 1))
        advice += [GreedyAdvice.from_mdp(world.mdp, g.state, g.chosen) for g in ex.greedy_advice(n, rng)]
        flat.append(PathDemo(world.mdp, ex.trajectory, domain="gridworld"))
    return demos, advice, flat


def _fit(learner, *advice):
    """Fit through the learner protocol and return the convergence record (result_)."""
    reward = learner.fit(*advice)
    np.testing.assert_array_equal(reward.w, learner.result_.w)
    return learner.result_


@pytest.fixture(scope="module")
def small_data():
    return _small_data(8)


def test_hal_recovers_planted_direction(small_data):
    demos, advice, _ = small_data
    res = _fit(HAL(mode="both"), demos, advice)
    assert res.converged
    assert _cos(res.w, W_PLANTED) >= 0.95


# --- constraint generation against brute force on tiny MDPs ---------------------------------

TINY_W = np.array([-0.3, -1.0, -2.5])


def _tiny_grid(seed: int, rows: int = 3, cols: int = 4) -> TabularMDP:
    """A deterministic rows x cols grid (up, down, left, right; walls keep the state), start in
    one corner, goal in the opposite one, three random features in [0, 1) per cell."""
    nxt = np.empty((rows * cols, 4), dtype=np.int64)
    for r in range(rows):
        for c in range(cols):
            moves = [(max(r - 1, 0), c), (min(r + 1, rows - 1), c), (r, max(c - 1, 0)), (r, min(c + 1, cols - 1))]
            nxt[r * cols + c] = [rr * cols + cc for rr, cc in moves]
    phi = np.random.default_rng(seed).random((rows * cols, TINY_W.size))
    return TabularMDP.from_next_states(nxt, phi, start=0, terminal=[rows * cols - 1])


def _all_simple_paths(mdp: TabularMDP) -> list[list[int]]:
    """Every cycle-free state path from the start to the goal, by depth-first enumeration."""
    goal, out = int(mdp.terminal_states[0]), []

    def extend(path: list[int]) -> None:
        if path[-1] == goal:
            out.append(list(path))
            return
        for v in sorted(set(mdp.next_states[path[-1]].tolist()) - set(path)):
            extend(path + [v])

    extend([int(mdp.start_state)])
    return out


def _tiny_problem(n_mdps: int = 3):
    demos, advice, paths = [], [], []
    for k in range(n_mdps):
        mdp = _tiny_grid(k)
        expert = best_path(mdp, mdp.features @ TINY_W)
        demos.append(PathDemo(mdp, expert))
        paths.append(_all_simple_paths(mdp))
        # Greedy advice at every state of the expert's path but the goal: the best cell one move away.
        r = mdp.features @ TINY_W
        for s in expert[:-1]:
            best = max(sorted(set(mdp.next_states[s].tolist())), key=lambda v: r[v])
            advice.append(GreedyAdvice.from_mdp(mdp, int(s), int(best)))
    return demos, advice, paths


def _brute_force_high_block(demos, paths, margin: str) -> ConstraintBlock:
    """Eq. 3's path constraints for EVERY path: w . (mu_E - mu(pi)) >= margin(E, pi) - eta_i."""
    rows, b, owner = [], [], []
    for i, (d, ps) in enumerate(zip(demos, paths)):
        expert = set(d.path.tolist())
        for p in ps:
            rows.append(d.expert_features - d.mdp.features[p].sum(axis=0))
            b.append(1.0 if margin == "unit" else float(len(expert - set(p))))  # Hamming: expert states missed
            owner.append(i)
    return ConstraintBlock(a=np.asarray(rows), b=np.asarray(b), owner=np.asarray(owner), n_slacks=len(demos))


def test_tiny_mdps_enumerate_many_paths():
    _, _, paths = _tiny_problem()
    # 3 x 4 grid corner to corner: 38 cycle-free paths, so generation has something to choose from.
    assert [len(p) for p in paths] == [38, 38, 38]


@pytest.mark.parametrize("mode, margin", [("high", "loss"), ("both", "unit"), ("both", "loss")])
def test_constraint_generation_solves_the_qp_over_every_path(mode, margin):
    """Constraint generation (Section 3.4) must end where the QP with one constraint per path
    of every demonstration's MDP (enumerated by brute force, not by the learner's planner)
    ends: the same w, objective and slacks, and no path left violated."""
    demos, advice, paths = _tiny_problem()
    learner = HAL(mode=mode, margin=margin, c_low=10.0, tol=1e-6)
    res = _fit(learner, demos, advice)
    assert res.converged and res.history[-1].added == 0
    assert np.linalg.norm(res.w) > 1.0  # a real answer, not the w = 0 that any slack allows
    high = _brute_force_high_block(demos, paths, margin)
    low = greedy_block(advice) if mode == "both" else None
    full = solve_margin_qp(TINY_W.size, low, high, c_low=10.0, c_high=10.0 * learner.ratio_for(demos), nonpositive=True)
    np.testing.assert_allclose(res.w, full.w, atol=1e-5)
    assert res.objective == pytest.approx(full.objective, abs=1e-6)
    np.testing.assert_allclose(res.eta, full.eta, atol=1e-5)
    # No path of any MDP violates its constraint at the learned w beyond the tolerance.
    assert np.all(high.slacks_needed(res.w) <= res.eta + 1e-5)
    # Generation found the binding paths without enumerating: far fewer constraints than paths.
    assert res.n_high_constraints < high.n_rows / 2


def test_greedy_advice_alternatives_are_every_neighbour():
    """Low-level advice compares the chosen cell with every other cell one action away."""
    mdp = _tiny_grid(0)
    for s in range(mdp.n_states):
        neighbours = set(mdp.next_states[s].tolist())
        for chosen in neighbours - {s}:
            adv = GreedyAdvice.from_mdp(mdp, s, chosen)
            assert set(adv.alternative_states) == neighbours - {chosen}
            np.testing.assert_array_equal(adv.alternatives, mdp.features[list(adv.alternative_states)])


def test_single_level_modes_use_only_their_constraints(small_data):
    demos, advice, _ = small_data
    low = _fit(HAL(mode="low"), demos, advice)
    assert low.n_high_constraints == 0 and low.n_low_constraints == greedy_block(advice).n_rows
    assert low.iterations == 1
    high = _fit(HAL(mode="high"), demos, advice)
    assert high.n_low_constraints == 0 and high.n_high_constraints > 0
    # Changing the other level's advice changes nothing.
    low2 = _fit(HAL(mode="low"), demos[:1], advice)
    np.testing.assert_allclose(low.w, low2.w, atol=1e-9)
    high2 = _fit(HAL(mode="high"), demos, advice[:3])
    np.testing.assert_allclose(high.w, high2.w, atol=1e-9)
    both = _fit(HAL(mode="both"), demos, advice)
    assert both.n_low_constraints > 0 and both.n_high_constraints > 0


def test_default_level_ratio_is_low_level_steps_per_high_action(small_data):
    demos, _, _ = small_data
    t = HAL().ratio_for(demos)
    expect = sum(d.low_level_steps for d in demos) / sum(d.n_actions for d in demos)
    assert t == pytest.approx(expect)
    assert 4.0 <= t <= 8.0  # about one room pitch (room_size + 1 = 6) per room step


# Trivial references the learners must beat on the small hierarchy: every active feature costs
# one (w = -1, what "fewest costly cells" gives without any learning) and no cost at all
# (w = 0, the shortest route). On W_PLANTED w = -1 is already a fair guess (cos 0.84 with it,
# about 0.19 suboptimality on the held-out MDPs), so only a comparison with it says that
# learning worked.
REFERENCES = {"w = -1": -np.ones(W_PLANTED.size), "w = 0": np.zeros(W_PLANTED.size)}
HELDOUT = range(5000, 5010)


def _heldout_suboptimality(w: np.ndarray, controller: str) -> float:
    """Mean (V* - V^pi) / |V*| under W_PLANTED over ten held-out MDPs the learners never saw."""
    subs = []
    for seed in HELDOUT:
        world = make_gridworld(seed, **SMALL)
        ex = Expert(world, W_PLANTED)
        path = hierarchical_plan(world, w).path if controller == "hierarchical" else flat_plan(world, w)
        v_star = path_return(world.mdp, ex.trajectory, ex.reward)
        subs.append((v_star - path_return(world.mdp, path, ex.reward)) / abs(v_star))
    return float(np.mean(subs))


def test_flat_beats_the_trivial_references():
    """Max-margin planning on three full trajectories: every demonstration's slack covers its
    most violated constraint, and the learned reward's flat plans on held-out MDPs are at least
    twice as close to optimal as those of w = -1 and w = 0 (measured: 0.04 against 0.17 and
    0.92), its direction clearly closer to the planted one than w = -1's (0.96 against 0.84)."""
    _, _, flat = _small_data(3)
    res = _fit(FlatApprenticeship(tol=1e-6), flat)
    assert res.converged
    for i, d in enumerate(flat):
        mu_pi, loss, _ = d.most_violated(res.w)
        assert res.w @ mu_pi + loss - res.w @ d.expert_features - res.eta[i] <= 1e-6
    learned = _heldout_suboptimality(res.w, "flat")
    for name, w in REFERENCES.items():
        assert learned <= 0.5 * _heldout_suboptimality(w, "flat"), name
    assert _cos(res.w, W_PLANTED) >= _cos(REFERENCES["w = -1"], W_PLANTED) + 0.05


def test_hal_beats_the_trivial_references(small_data):
    """HAL's hierarchical plans on held-out MDPs are at least twice as close to optimal as those
    of w = -1 and w = 0 under the same controller (measured: 0.05 against 0.19 and 0.93)."""
    demos, advice, _ = small_data
    res = _fit(HAL(), demos, advice)
    learned = _heldout_suboptimality(res.w, "hierarchical")
    for name, w in REFERENCES.items():
        assert learned <= 0.5 * _heldout_suboptimality(w, "hierarchical"), name


# --- bad input ---------------------------------------------------------------------------------


def test_bad_input_names_the_problem(small_data):
    demos, advice, _ = small_data
    wrong = GreedyAdvice(chosen=np.zeros(3), alternatives=np.ones((2, 3)))
    with pytest.raises(ValueError, match="mixed feature dimensions"):
        _fit(HAL(), demos, advice + [wrong])
    with pytest.raises(ValueError, match="empty demonstration set"):
        _fit(HAL(mode="high"), [], advice)
    with pytest.raises(ValueError, match="empty advice set"):
        _fit(HAL(mode="low"), demos, [])
    with pytest.raises(ValueError, match="empty set"):
        _fit(FlatApprenticeship(), [])
    with pytest.raises(ValueError, match="c_low must be a positive"):
        HAL(c_low=0)
    with pytest.raises(ValueError, match="c_high must be a positive"):
        HAL(c_high=-2.0)
    with pytest.raises(ValueError, match="c must be a positive"):
        FlatApprenticeship(c=0)
    with pytest.raises(ValueError, match="not an installed cvxpy solver"):
        HAL(solver="NOT_A_SOLVER")
    with pytest.raises(ValueError, match="mode must be one of"):
        HAL(mode="middle")
    mdp = demos[0].mdp
    with pytest.raises(ValueError, match="leaves the MDP"):
        PathDemo(mdp, [0, 1, mdp.n_states + 3])
    with pytest.raises(ValueError, match="not connected"):
        PathDemo(mdp, [0, mdp.n_states - 1])
    with pytest.raises(ValueError, match="feature dimension"):
        GreedyAdvice(chosen=np.zeros(3), alternatives=np.ones((2, 4)))
    with pytest.raises(ValueError, match="at least one alternative"):
        GreedyAdvice(chosen=np.zeros(3), alternatives=np.ones((0, 3)))
    with pytest.raises(ValueError, match="not reachable"):
        GreedyAdvice.from_mdp(mdp, 0, mdp.n_states - 1)


# --- persistence -------------------------------------------------------------------------------


def test_path_demo_npz_round_trip(tmp_path, small_data):
    demos, _, flat = small_data
    for d in (demos[0], flat[0]):
        p = tmp_path / "demo.npz"
        d.save(p)
        back = PathDemo.load(p)
        np.testing.assert_array_equal(back.path, d.path)
        np.testing.assert_array_equal(back.mdp.features, d.mdp.features)
        np.testing.assert_array_equal(back.mdp.next_states, d.mdp.next_states)
        assert back.low_level_steps == d.low_level_steps
        assert back.mdp.feature_names == d.mdp.feature_names
    with pytest.raises(ValueError, match=".npz"):
        demos[0].save(tmp_path / "demo.pkl")
    np.savez(tmp_path / "other.npz", x=np.zeros(2))
    with pytest.raises(ValueError, match="not a PathDemo file"):
        PathDemo.load(tmp_path / "other.npz")


@given(
    n=st.integers(1, 6),
    k=st.integers(1, 5),
    data=st.data(),
)
@settings(max_examples=25, deadline=None)
def test_greedy_advice_json_round_trip(tmp_path_factory, n, k, data):
    floats = st.floats(-1e6, 1e6, allow_nan=False)
    chosen = np.array(data.draw(st.lists(floats, min_size=n, max_size=n)))
    alts = np.array(data.draw(st.lists(st.lists(floats, min_size=n, max_size=n), min_size=k, max_size=k)))
    adv = [GreedyAdvice(chosen=chosen, alternatives=alts, state=3, chosen_state=4, alternative_states=tuple(range(k)))]
    path = tmp_path_factory.mktemp("adv") / "advice.json"
    save_greedy_advice(path, adv, domain="test", feature_names=[f"x{i}" for i in range(n)])
    json.loads(path.read_text())  # plain JSON a user can read and edit
    back = load_greedy_advice(path)
    np.testing.assert_array_equal(back[0].chosen, chosen)
    np.testing.assert_array_equal(back[0].alternatives, alts)
    assert back[0].alternative_states == tuple(range(k))


def test_tabular_path_demo_on_hand_built_mdp():
    """A 3-state chain with a shortcut: the learner must prefer the expert's route."""
    # states: 0 start, 1 cheap middle, 2 goal, 3 expensive middle; actions: 0 -> via 1, 1 -> via 3
    nxt = np.array([[1, 3], [2, 2], [2, 2], [2, 2]])
    phi = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 0.0], [0.0, 1.0]])
    mdp = TabularMDP.from_next_states(nxt, phi, start=0, terminal=[2])
    demo = PathDemo(mdp, [0, 1, 2])
    res = _fit(HAL(mode="high"), [demo])
    # Going through state 1 must be preferred: w . phi(1) > w . phi(3).
    assert res.w[0] > res.w[1]
    np.testing.assert_allclose(demo.expert_features, [1.0, 0.0])


def test_greedy_margins_rescale_the_low_level_constraints():
    """With per-alternative margins the QP meets w . (phi' - phi'') >= margin instead of 1."""
    adv = GreedyAdvice(chosen=np.array([0.0, 0.0]), alternatives=np.array([[1.0, 0.0], [0.0, 1.0]]), margins=np.array([0.5, 2.0]))
    blk = greedy_block([adv])
    np.testing.assert_array_equal(blk.b, [0.5, 2.0])
    res = _fit(HAL(mode="low", c_low=1e3), [], [adv])
    np.testing.assert_allclose(res.w, [-0.5, -2.0], atol=1e-5)
    with pytest.raises(ValueError, match="margins must be"):
        GreedyAdvice(chosen=np.zeros(2), alternatives=np.ones((2, 2)), margins=np.array([1.0]))
    with pytest.raises(ValueError, match="margins must be"):
        GreedyAdvice(chosen=np.zeros(2), alternatives=np.ones((2, 2)), margins=np.array([1.0, -1.0]))
