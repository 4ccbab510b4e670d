"""Known-answer tests for the body-path MDP, the footstep MDP and planner, and the expert."""


import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hal_envs import tabular
from hal_envs.quadruped import kinematics as kin
from hal_envs.quadruped.bodypath import AGGREGATE_OFFSETS, body_path_model, plan_body_path
from hal_envs.quadruped.robot import BODY_PATH_TRUNK
from hal_envs.quadruped.expert import expert_body_path, expert_crossing, expert_footstep_costs, footstep_corrections
from hal_envs.quadruped.features import DEFAULT_WEIGHTS, FOOTSTEP_FEATURE_NAMES, N_FEATURES, N_TERRAIN, terrain_features
from hal_envs.quadruped.footstep import (
    CANDIDATE_EDGE_MARGIN,
    CANDIDATE_OFFSETS,
    CRAWL_ORDER,
    FOOT_LEAD,
    HOME_XY,
    candidate_features,
    foothold_features,
    make_problem,
    stance_feasibility,
)
from hal_envs.quadruped.planner import plan_crossing
from hal_envs.quadruped.terrain import Board, flat_board, training_board
from hal_envs.quadruped.terrain import testing_board as hard_board  # not "test*": pytest would collect it

WALL_HEIGHT = 0.30  # taller than the leg's full reach (0.177 m)


def _wall_board(x0: float, y_open: float, open_left: bool) -> Board:
    base = flat_board()
    h = np.array(base.heights)
    X = np.arange(h.shape[0])[:, None] * base.resolution
    Y = np.arange(h.shape[1])[None, :] * base.resolution - base.width / 2
    blocked = (Y < y_open) if open_left else (Y > -y_open)
    h[(X >= x0) & (X < x0 + 0.04) & blocked] = WALL_HEIGHT
    return Board("wall", h, start_x=base.start_x, goal_x=base.goal_x)


@settings(max_examples=5, deadline=None)
@given(x0=st.floats(0.8, 1.8), y_open=st.floats(0.0, 0.2), open_left=st.booleans())
def test_tall_wall_is_never_crossed(x0, y_open, open_left):
    board = _wall_board(x0, y_open, open_left)
    model = body_path_model(board)
    path = model.path_xy(plan_body_path(board))
    wall = board.heights >= WALL_HEIGHT - 1e-9
    res = board.resolution
    for x, y in path:
        # The trunk never overlaps the wall...
        ix0, ix1 = int(round((x - BODY_PATH_TRUNK.half_length) / res)), int(round((x + BODY_PATH_TRUNK.half_length) / res))
        iy0 = int(round((y - BODY_PATH_TRUNK.half_width + board.width / 2) / res))
        iy1 = int(round((y + BODY_PATH_TRUNK.half_width + board.width / 2) / res))
        assert not wall[max(ix0, 0) : ix1 + 1, max(iy0, 0) : iy1 + 1].any()
    # ...and where the path passes the wall's x range it does so through the opening.
    at_wall = path[(path[:, 0] >= x0 - 0.02) & (path[:, 0] <= x0 + 0.06)]
    assert len(at_wall)
    assert np.all(at_wall[:, 1] >= y_open) if open_left else np.all(at_wall[:, 1] <= -y_open)


def test_full_width_wall_blocks_the_goal():
    board = _wall_board(1.2, 10.0, True)
    with pytest.raises(ValueError, match="not reachable"):
        plan_body_path(board)


def test_body_path_features_aggregate_footstep_features():
    board = hard_board()
    model = body_path_model(board)
    mdp = model.mdp
    assert mdp.n_features == N_FEATURES and mdp.feature_names == FOOTSTEP_FEATURE_NAMES
    assert np.all(mdp.features >= 0)
    tf = terrain_features(board)
    rng = np.random.default_rng(0)
    for s in rng.integers(mdp.n_states, size=5):
        x, y = model.positions[s]
        pts = np.array([[x, y]]) + HOME_XY[:, None, :] + AGGREGATE_OFFSETS[None]
        expected = tf.at(pts[..., 0], pts[..., 1]).reshape(-1, N_TERRAIN).mean(axis=0)
        np.testing.assert_allclose(mdp.features[s, :N_TERRAIN], expected)
        assert mdp.features[s, FOOTSTEP_FEATURE_NAMES.index("bias")] == 1.0
    # Candidates within 3 cm of home: the centre and its 8 neighbours on the 2 cm grid.
    assert len(AGGREGATE_OFFSETS) == 9


def test_flat_board_body_path_is_straight_and_exact():
    board = flat_board()
    model = body_path_model(board)
    states = plan_body_path(board)
    xy = model.path_xy(states)
    assert np.all(xy[:, 1] == 0.0) and np.all(np.diff(xy[:, 0]) > 0)
    tabular.validate_path(model.mdp, states)
    assert model.mdp.terminal[states[-1]] and states[0] == model.mdp.start_state
    # Dijkstra and undiscounted value iteration agree.
    r = model.mdp.features @ DEFAULT_WEIGHTS
    vi = tabular.value_iteration(model.mdp, r)
    sp = tabular.shortest_path(model.mdp, r)
    np.testing.assert_allclose(vi.values, sp.values, atol=1e-6)


def _independent_feasibility(problem, k, feet):
    """Feasibility of every candidate of step k from stance ``feet``, recomputed one candidate
    at a time: on the board, no leg-terrain collision where the leg reaches the foot at the
    planned pose, and the stance check (a stable reachable trunk) for that single candidate."""
    board = problem.board
    leg = CRAWL_ORDER[k % 4]
    x, y = problem.poses[k, :2]
    home = np.array([x, y]) + HOME_XY[leg] + FOOT_LEAD * problem.tangents[k]
    ok = np.zeros(len(CANDIDATE_OFFSETS), dtype=bool)
    for i, off in enumerate(CANDIDATE_OFFSETS):
        cx, cy = home + off
        if not board.contains(cx, cy, margin=CANDIDATE_EDGE_MARGIN):
            continue
        ix, iy = int(round(cx / board.resolution)), int(round((cy + board.width / 2) / board.resolution))
        z = board.heights[max(ix - 1, 0) : ix + 2, max(iy - 1, 0) : iy + 2].max()
        centre = np.array([cx, cy, z + kin.FOOT_RADIUS])
        reach = bool(kin.is_reachable(leg, kin.world_to_body(problem.pose(k), centre)))
        if reach and bool(kin.leg_terrain_collision(board, problem.pose(k), leg, centre)):
            continue
        ok[i] = bool(stance_feasibility(problem, k, feet[None], np.array([[cx, cy, z]]))[0, 0])
    return ok


@pytest.fixture(scope="module")
def testing_plan():
    return plan_crossing(hard_board())


@settings(max_examples=10, deadline=None)
@given(frac=st.floats(0.0, 0.999))
def test_masked_candidates_are_exactly_the_infeasible_ones(testing_plan, frac):
    problem = testing_plan.problem
    k = int(frac * problem.n_steps)
    feet = testing_plan.footstep_plan.stances[k]
    _, _, mask = candidate_features(problem, feet, k)
    np.testing.assert_array_equal(mask.astype(bool), _independent_feasibility(problem, k, feet))


def test_mask_excludes_something_on_the_testing_board(testing_plan):
    problem = testing_plan.problem
    stances = testing_plan.footstep_plan.stances
    masks = np.array([candidate_features(problem, stances[k], k)[2].astype(bool) for k in range(problem.n_steps)])
    assert (~masks).any(axis=1).mean() > 0.5


def test_plan_steps_are_feasible_and_follow_the_gait(testing_plan):
    fp = testing_plan.footstep_plan
    problem = testing_plan.problem
    assert testing_plan.n_steps == problem.n_steps == len(testing_plan.footsteps)
    assert [s[0] for s in testing_plan.footsteps] == [CRAWL_ORDER[k % 4] for k in range(problem.n_steps)]
    for k in np.flatnonzero(~fp.stuck):
        assert problem.candidates(k).feasible[fp.actions[k]]
    assert testing_plan.poses[-1, 0] >= hard_board().goal_x
    np.testing.assert_allclose(fp.rewards, testing_plan.features @ DEFAULT_WEIGHTS)
    assert np.all(fp.rewards <= 0)


def test_one_step_lookahead_is_greedy():
    board = training_board()
    plan = plan_crossing(board, lookahead=1, beam=1)
    problem = plan.problem
    feet = problem.initial_feet.copy()
    for k in range(problem.n_steps):
        phi, pos, mask = candidate_features(problem, feet, k)
        r = np.where(mask > 0, phi @ DEFAULT_WEIGHTS, -np.inf)
        a = int(np.argmax(r))
        assert r[plan.footstep_plan.actions[k]] == pytest.approx(r[a])
        feet[problem.leg(k)] = pos[plan.footstep_plan.actions[k]]


def test_lookahead_not_worse_than_greedy_on_the_testing_board():
    # Receding horizon is not guaranteed to beat greedy, but on this board it does (or it gets
    # stuck less often).
    board = hard_board()
    greedy = plan_crossing(board, lookahead=1, beam=1)
    deep = plan_crossing(board)
    assert deep.reward >= greedy.reward - 1e-6 or deep.n_stuck < greedy.n_stuck


def test_bad_inputs_raise():
    board = training_board()
    with pytest.raises(ValueError, match="weights"):
        plan_crossing(board, np.zeros(N_FEATURES - 1))
    path = np.column_stack([np.linspace(0.2, 2.0, 50), np.zeros(50)])
    problem = make_problem(board, path)
    with pytest.raises(ValueError, match="off the board"):
        foothold_features(problem, problem.initial_feet, 0, np.array([0.3, 0.7]))
    leaving = path.copy()
    leaving[30:, 1] = 0.48
    with pytest.raises(ValueError, match="leaves the board"):
        make_problem(board, leaving)
    with pytest.raises(ValueError, match="NaN"):
        make_problem(board, np.full((5, 2), np.nan))
    with pytest.raises(ValueError, match="step index"):
        candidate_features(problem, problem.initial_feet, problem.n_steps + 3)


def test_foothold_features_match_candidates():
    board = training_board()
    problem = make_problem(board, np.column_stack([np.linspace(0.2, 2.0, 50), np.zeros(50)]))
    phi, pos, _ = candidate_features(problem, problem.initial_feet, 0)
    for i in (0, 24, 30):
        np.testing.assert_allclose(foothold_features(problem, problem.initial_feet, 0, pos[i, :2]), phi[i], atol=1e-9)


def test_expert_cost_is_not_linear_in_the_features(testing_plan):
    problem = testing_plan.problem
    X, c = [], []
    for k in range(0, problem.n_steps, 3):
        stance = testing_plan.footstep_plan.stances[k]
        phi, _, mask = candidate_features(problem, stance, k)
        cost, ok = expert_footstep_costs(problem, stance, k)
        X.append(phi[ok])
        c.append(cost[ok])
    X, c = np.vstack(X), np.concatenate(c)
    coef, *_ = np.linalg.lstsq(X, c, rcond=None)
    r2 = 1.0 - np.sum((X @ coef - c) ** 2) / np.sum((c - c.mean()) ** 2)
    # The footstep features include foot-scale terrain, edge, stability, swing and stretch
    # features, so a linear fit explains much of the expert's cost, but not all of it.
    assert r2 < 0.98


def test_footstep_corrections(testing_plan):
    corr = footstep_corrections(hard_board(), plan=testing_plan)
    assert len(corr) == 20
    assert [c.step for c in corr] == sorted(c.step for c in corr)
    for c in corr:
        phi, pos, mask = candidate_features(testing_plan.problem, c.stance, c.step)
        np.testing.assert_allclose(c.expert_features, phi[c.expert_index])
        np.testing.assert_allclose(c.alternative_features, phi[c.alternative_indices])
        assert mask[c.expert_index] and np.all(mask[c.alternative_indices])
        assert c.expert_index not in c.alternative_indices
        assert len(c.alternative_indices) == mask.sum() - 1
        assert c.regret > 0 and c.planner_index == testing_plan.footstep_plan.actions[c.step]


def test_expert_body_path_demonstration():
    board = hard_board()
    model = body_path_model(board)
    states = expert_body_path(board)
    tabular.validate_path(model.mdp, states)
    assert states[0] == model.mdp.start_state and model.mdp.terminal[states[-1]]
    # The expert leaves the rough centre line of the testing board.
    assert np.abs(model.path_xy(states)[:, 1]).max() > 0.2
    plan = expert_crossing(board)
    fp = plan.footstep_plan
    assert not fp.stuck.any()
    for k in range(plan.n_steps):
        assert plan.problem.candidates(k).feasible[fp.actions[k]]


@given(pitch=st.floats(-0.5, 0.5), roll=st.floats(-0.5, 0.5))
def test_body_rotation_matches_kinematics(pitch, roll):
    from hal_envs.quadruped.footstep import body_rotation

    np.testing.assert_allclose(body_rotation(np.array(pitch), np.array(roll)), kin.BodyPose(0, 0, 0, 0, pitch, roll).rotation(), atol=1e-12)


def test_nine_cm_step_is_climbed_with_pitch():
    base = flat_board()
    h = np.array(base.heights)
    X = np.arange(h.shape[0])[:, None] * base.resolution
    h[np.broadcast_to((X >= 1.0) & (X < 1.6), h.shape)] += 0.09
    board = Board("step9", h, start_x=base.start_x, goal_x=base.goal_x)
    plan = plan_crossing(board)
    assert plan.n_stuck == 0
    pitch = plan.poses[:, 4]
    assert pitch.min() < -0.2 and pitch.max() > 0.2  # nose up climbing, nose down descending
    on_top = [s for s in plan.footsteps if 1.05 < s[1] < 1.55]
    assert on_top and all(abs(s[3] - 0.12) < 1e-9 for s in on_top)


def test_support_deficits_are_informative_on_flat_ground():
    plan = plan_crossing(flat_board())
    sup = plan.features[:, [FOOTSTEP_FEATURE_NAMES.index("support_area_deficit"), FOOTSTEP_FEATURE_NAMES.index("support_inradius_deficit")]]
    assert np.all(sup > 0) and np.all(sup < 1)  # never clipped: bigger triangles always score better


def test_zero_weights_give_a_shortest_body_path():
    board = hard_board()
    path = plan_body_path(board, np.zeros(N_FEATURES))
    model = body_path_model(board)
    start_x = model.positions[model.mdp.start_state, 0]
    # Every move goes forward: the path is as short as the goal allows.
    assert len(path) == int(round((model.positions[path[-1], 0] - start_x) / 0.02)) + 1


@settings(max_examples=15, deadline=None)
@given(frac=st.floats(0.0, 0.999))
def test_candidate_features_properties(testing_plan, frac):
    problem = testing_plan.problem
    k = int(frac * problem.n_steps)
    phi, pos, mask = candidate_features(problem, testing_plan.footstep_plan.stances[k], k)
    assert phi.shape == (len(CANDIDATE_OFFSETS), N_FEATURES) and mask.dtype == np.int8
    assert np.all(phi >= 0) and np.all(phi[:, FOOTSTEP_FEATURE_NAMES.index("bias")] == 1.0)
    np.testing.assert_allclose(phi[:, FOOTSTEP_FEATURE_NAMES.index("home_distance")], np.linalg.norm(CANDIDATE_OFFSETS, axis=1) * 100)
    # Default rewards are never positive, so the exact shortest-path solver applies.
    assert np.all(phi @ DEFAULT_WEIGHTS < 0)


# --- the fast planner against the implementation from before issue 14 ----------------------
# ``plan_crossing(..., reference=True)`` (hal_envs.quadruped._reference and the reference=True
# builders) computes every quantity the straightforward way; the fast planner must make the
# same choices (legs, footholds, body path) exactly, and give the same floats to 1e-12: bit for
# bit on the AVX-512 machine that wrote them, a few ulps apart on an AVX2-only one (numpy's
# SIMD reductions round differently there). One board here, three in tests/test_slow.py.
FLOAT_RTOL = 1e-12


def _assert_same_plan(fast, ref):
    for name in ("legs", "actions", "footholds", "stuck"):
        np.testing.assert_array_equal(getattr(fast.footstep_plan, name), getattr(ref.footstep_plan, name), err_msg=name)
    for name in ("features", "stances", "rewards"):
        np.testing.assert_allclose(getattr(fast.footstep_plan, name), getattr(ref.footstep_plan, name), rtol=FLOAT_RTOL,
                                   atol=FLOAT_RTOL, err_msg=name)
    np.testing.assert_array_equal(fast.body_states, ref.body_states)
    np.testing.assert_allclose(fast.poses, ref.poses, rtol=FLOAT_RTOL, atol=FLOAT_RTOL)


def test_fast_planner_gives_the_reference_plan_on_the_testing_board(testing_plan):
    _assert_same_plan(testing_plan, plan_crossing(hard_board(), reference=True))


def test_fast_planner_breaks_exact_ties_as_the_reference():
    """With w = 0 every foothold sequence ties: the fast search must fall back to the
    reference's np.argpartition order and pick the very same footholds."""
    from hal_envs.quadruped._reference import plan_footsteps_reference
    from hal_envs.quadruped.footstep import plan_footsteps

    board = hard_board()
    xy = body_path_model(board).path_xy(plan_body_path(board))[:40]
    w = np.zeros(N_FEATURES)
    fast = plan_footsteps(make_problem(board, xy), w)
    ref = plan_footsteps_reference(make_problem(board, xy), w)
    np.testing.assert_array_equal(fast.footholds, ref.footholds)
    np.testing.assert_array_equal(fast.actions, ref.actions)


def test_stance_check_and_features_match_the_reference(testing_plan):
    """The per-pair stance check and the stance features equal the reference's grid versions
    on the plan's stances and on perturbed ones (feet moved by a few cm), for every feasible
    candidate of every third step."""
    from hal_envs.quadruped import footstep as fs
    from hal_envs.quadruped._reference import stance_checks, support_reference

    problem = testing_plan.problem
    rng = np.random.default_rng(7)
    n_pairs = n_feasible = 0
    for k in range(0, problem.n_steps, 3):
        ctx = fs._step_context(problem, k)
        base = testing_plan.footstep_plan.stances[k]
        noise = [np.concatenate([rng.normal(0, 0.03, (4, 2)), rng.normal(0, 0.01, (4, 1))], axis=1) for _ in range(4)]
        feet = np.stack([base] + [base + e for e in noise])
        spacing, own, nxt = stance_checks(problem, k, feet, ctx.cand)
        np.testing.assert_array_equal(stance_feasibility(problem, k, feet, ctx.cand), spacing & own & nxt)
        np.testing.assert_array_equal(
            fs._support(problem, k, feet, ctx.cand_xy, ctx.cand[:, 2], ctx.cand_xy_key), support_reference(problem, k, feet, ctx.cand_xy)
        )
        n_pairs += spacing.size
        n_feasible += int((spacing & own & nxt).sum())
    assert 0.2 * n_pairs < n_feasible < 0.95 * n_pairs  # both answers are exercised


def test_compiled_stance_check_equals_the_numpy_one(testing_plan):
    """The numba kernel (_stance_kernel.pair_feasible) gives the numpy _pair_feasible's answer
    on every (stance, feasible candidate) pair of every step of the plan, from the plan's stance
    and from perturbed ones (feet moved by a few cm); both answers occur."""
    from hal_envs.quadruped import footstep as fs

    assert fs._kernel() is not None  # numba is a dependency
    problem = testing_plan.problem
    rng = np.random.default_rng(11)
    n_pairs = n_feasible = 0
    for k in range(problem.n_steps):
        ctx = fs._step_context(problem, k)
        base = testing_plan.footstep_plan.stances[k]
        noise = [np.concatenate([rng.normal(0, 0.03, (4, 2)), rng.normal(0, 0.01, (4, 1))], axis=1) for _ in range(2)]
        feet = np.repeat(np.stack([base] + [base + e for e in noise]), len(ctx.idx), axis=0)
        cand = np.tile(ctx.cand, (3, 1))
        sg = fs._swing_line_ground(problem.board, feet[::len(ctx.idx), ctx.leg, :2], ctx.cand_xy).ravel()
        got = fs._pair_feasible(problem, k, ctx, feet, cand, sg)
        want = fs._pair_feasible_numpy(problem, k, ctx, feet, cand, sg)
        np.testing.assert_array_equal(got, want, err_msg=f"step {k}")
        n_pairs += got.size
        n_feasible += int(got.sum())
    assert 0.2 * n_pairs < n_feasible < 0.95 * n_pairs


def test_compiled_support_deficits_equal_the_numpy_ones(testing_plan):
    """_stance_kernel.support_deficits (area, inradius and stability deficits) equals the numpy
    version bit for bit on every step's candidates from the plan's and perturbed stances."""
    from hal_envs.quadruped import footstep as fs

    problem = testing_plan.problem
    rng = np.random.default_rng(5)
    for k in range(0, problem.n_steps, 2):
        ctx = fs._step_context(problem, k)
        base = testing_plan.footstep_plan.stances[k]
        feet = np.stack([base] + [base + np.concatenate([rng.normal(0, 0.03, (4, 2)), rng.normal(0, 0.01, (4, 1))], axis=1) for _ in range(3)])
        want = np.empty((len(feet), len(ctx.cand_xy), 5))
        fs._support_deficits_numpy(problem, k, feet, ctx.cand_xy, ctx.a, ctx.b, want)
        got = fs._support(problem, k, feet, ctx.cand_xy)
        np.testing.assert_array_equal(got[..., :3], want[..., :3], err_msg=f"step {k}")


def test_planner_without_numba_gives_the_same_plan(testing_plan, monkeypatch):
    """Where numba is missing the numpy stance check runs, and plans the same footholds."""
    from hal_envs.quadruped import footstep as fs

    monkeypatch.setattr(fs, "_KERNEL", [None])
    board = hard_board()
    problem = make_problem(board, testing_plan.body_path)
    plan = fs.plan_footsteps(problem)
    np.testing.assert_array_equal(plan.footholds, testing_plan.footstep_plan.footholds)
    np.testing.assert_array_equal(plan.features, testing_plan.footstep_plan.features)


def test_block_candidates_match_per_step_candidates(testing_plan):
    from hal_envs.quadruped.footstep import _step_candidates

    problem = make_problem(hard_board(), testing_plan.body_path)
    for k in range(problem.n_steps):
        got, want = problem.candidates(k), _step_candidates(problem, k)
        assert got.leg == want.leg
        for name in ("home", "positions", "terrain", "home_distance", "feasible"):
            np.testing.assert_array_equal(getattr(got, name), getattr(want, name), err_msg=f"step {k}: {name}")


@pytest.mark.parametrize("board", [hard_board(), flat_board()], ids=["testing", "flat"])
def test_body_path_model_and_terrain_features_match_the_reference(board):
    from hal_envs.quadruped.bodypath import build_body_path_model
    from hal_envs.quadruped.features import compute_terrain_features

    np.testing.assert_array_equal(
        compute_terrain_features(board.heights, board.resolution),
        compute_terrain_features(board.heights, board.resolution, reference=True),
    )
    fast, ref = build_body_path_model(board), build_body_path_model(board, reference=True)
    np.testing.assert_array_equal(fast.positions, ref.positions)
    np.testing.assert_array_equal(fast.mdp.features, ref.mdp.features)
    np.testing.assert_array_equal(fast.mdp.next_states, ref.mdp.next_states)


def test_expert_backtracks_out_of_a_dead_end(monkeypatch):
    """On a development board where the expert's greedy footholds lead into a dead end (a step
    with no feasible foothold), the expert changes one of the BACKTRACK_STEPS footholds before it
    to one of its next-best feasible ones, and every step is then feasible; the plan is the greedy
    one up to there. Where greedy meets no dead end (the training board) the plan is greedy's."""
    from hal_envs.quadruped import expert as E
    from hal_envs.quadruped.boards import get_board

    def both(name):
        board = get_board(name)
        plan = E.expert_crossing(board)
        with monkeypatch.context() as m:
            m.setattr(E, "BACKTRACK_STEPS", 0)  # nothing to reconsider: the plain greedy expert
            greedy = E.expert_crossing(board)
        return plan, greedy

    plan, greedy = both("procedural-8061-1.0")
    fp, gp = plan.footstep_plan, greedy.footstep_plan
    assert gp.stuck.any() and not fp.stuck.any()
    for k in range(plan.n_steps):
        cost, ok = E.expert_footstep_costs(plan.problem, fp.stances[k], k)
        assert ok[fp.actions[k]]
    dead_end = int(np.flatnonzero(gp.stuck)[0])
    j = int(np.flatnonzero(fp.actions != gp.actions)[0])
    assert dead_end - E.BACKTRACK_STEPS <= j < dead_end
    cost, ok = E.expert_footstep_costs(plan.problem, gp.stances[j], j)
    next_best = [int(c) for c in np.argsort(cost, kind="stable") if ok[c]][1:1 + E.BACKTRACK_ALTERNATIVES]
    assert int(fp.actions[j]) in next_best

    plan, greedy = both("training")
    assert not greedy.footstep_plan.stuck.any()
    assert np.array_equal(plan.footstep_plan.actions, greedy.footstep_plan.actions)
    assert np.array_equal(plan.footstep_plan.footholds, greedy.footstep_plan.footholds)
