"""The crawl gait's profiles: the fast (overlapped) gait is statically stable and reaches its pace;
the slow one reproduces the first release; the pieces it is built from behave as documented."""

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hal_envs.quadruped import robot
from hal_envs.quadruped.littledog import CrawlController, Footstep, GaitParams, LittleDogSim, nominal_footsteps, run_plan
from hal_envs.quadruped.littledog import controller as C
from hal_envs.quadruped.terrain import Board, flat_board

#: Phases in which the swing foot is off the ground.
AIR = {C.Phase.LIFT, C.Phase.SWING, C.Phase.LOWER, C.Phase.SEARCH, C.Phase.STEP}

#: The first release's gait (before issue 12), field by field: the "slow" profile keeps it.
FIRST_RELEASE = dict(
    control_decimation=5, stability_margin=0.04, shift_speed=0.15, min_shift_time=0.12, settle_time=0.2,
    swing_clearance=0.03, lift_speed=0.4, swing_speed=0.6, search_depth=0.03, search_speed=0.12, touch_force=1.0,
    preload=0.002, adjust_footholds=True, use_com=False, resync_stance=True, trunk_feedback=0.0, max_feedback=0.02,
    heading_from_feet=False, overlap=False, pre_lift_reach=False, keep_feet_down=False, placement_slack=False,
    refine_edge_footholds=False,
)


@pytest.fixture(scope="module")
def flat():
    return flat_board()


# --- minimum-jerk segments ----------------------------------------------------------------------
finite = st.floats(-1.0, 1.0)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(finite, finite, finite, finite), min_size=1, max_size=5), st.floats(0.05, 2.0), st.floats(0.0, 10.0))
def test_min_jerk_segment_meets_its_boundary_conditions(dims, T, t0):
    p0, v0, a0, p1 = (list(x) for x in zip(*dims))
    seg = C._MinJerk(t0, T, p0, v0, a0, p1)
    pos, vel, acc = seg.at(t0)
    np.testing.assert_allclose(pos, p0, atol=1e-9)
    np.testing.assert_allclose(vel, v0, atol=1e-9)
    np.testing.assert_allclose(acc, a0, atol=1e-9)
    # just before the end the polynomial itself arrives at rest at p1 (no jump when at() holds p1)
    pos, vel, acc = seg.at(t0 + T * (1 - 1e-9))
    np.testing.assert_allclose(pos, p1, atol=1e-6)
    np.testing.assert_allclose(vel, 0.0, atol=1e-5)
    np.testing.assert_allclose(acc, 0.0, atol=1e-4)
    assert seg.at(t0 + 2 * T)[0] == pytest.approx(p1)


@settings(max_examples=40, deadline=None)
@given(st.floats(0.001, 0.2), st.floats(0.5, 10.0), st.floats(0.05, 1.0), st.floats(0.0, 0.3))
def test_move_time_keeps_peak_acceleration_and_mean_speed(d, accel, speed, t_min):
    T = C._move_time(d, accel, speed, t_min)
    assert T >= t_min and d / T <= speed + 1e-12
    seg = C._MinJerk(0.0, T, [0.0], [0.0], [0.0], [d])
    peak = max(abs(seg.at(u)[2][0]) for u in np.linspace(0.0, T, 2001))
    assert peak == pytest.approx(C.MJ_ACCEL * d / T**2, rel=1e-3)  # the closed form
    assert peak <= accel * (1 + 1e-3)


# --- profiles ---------------------------------------------------------------------------------------
def test_profiles_fast_is_the_default_and_slow_is_the_first_release():
    assert GaitParams() == GaitParams.profile("fast")
    slow = GaitParams.profile("slow")
    assert {k: getattr(slow, k) for k in FIRST_RELEASE} == FIRST_RELEASE
    assert GaitParams.profile("slow", settle_time=0.1).settle_time == 0.1
    assert set(robot.GAIT_PROFILES) == {"fast", "slow"}
    for bad in (dict(swing_margin=0.01), dict(swing_blend=1.0), dict(shift_accel=0.0), dict(control_decimation=0)):
        with pytest.raises(ValueError, match=next(iter(bad))):
            GaitParams(**bad)
    with pytest.raises(dataclasses.FrozenInstanceError):
        GaitParams().swing_speed = 2.0


def test_slow_profile_reproduces_the_first_release_on_the_flat_board(flat):
    result = run_plan(flat, nominal_footsteps(flat), params=GaitParams.profile("slow"))
    assert result.success and result.falls == 0 and result.slips == 0
    # 93.12 s (2.3 cm/s) before the fast gait (commit 491f50b); the slow profile keeps the numbers
    assert result.crossing_time == pytest.approx(93.12, abs=0.005)


# --- the fast gait on flat ground ----------------------------------------------------------------------
@pytest.fixture(scope="module")
def fast_flat_crossing(flat):
    """Tick through the nominal flat crossing with the default (fast) gait, recording the measured
    centre of mass's margin in the measured support triangle at every tick a foot is in the air."""
    sim = LittleDogSim(flat)
    ctrl = CrawlController(sim, nominal_footsteps(flat), GaitParams())
    trunk = sim.idx.trunk_body
    margins, crossing = [], math.nan
    while sim.time < 120.0 and not ctrl.fallen:
        ctrl.tick()
        if ctrl.swing_leg >= 0 and ctrl.phase in AIR:
            feet = sim.foot_positions()
            tri = feet[[l for l in range(4) if l != ctrl.swing_leg], :2]
            margins.append(float(C._edge_margins_reference(tri, sim.data.subtree_com[trunk, :2][None])[0]))
        if sim.data.qpos[0] > flat.goal_x:
            crossing = sim.time
            break
    return ctrl, np.array(margins), crossing


def test_fast_gait_is_statically_stable_at_every_tick_of_a_flat_crossing(fast_flat_crossing):
    """While a foot is in the air, the whole robot's centre of mass (MuJoCo's, not the controller's
    model of it) stays at least the planner's STANCE_MARGIN inside the triangle of the three
    measured stance feet, at every control tick."""
    ctrl, margins, crossing = fast_flat_crossing
    assert math.isfinite(crossing) and not ctrl.fallen and ctrl.events.slips == 0
    assert len(margins) > 1000  # every swing of the crossing was checked
    assert margins.min() >= robot.STANCE_MARGIN, f"worst margin {margins.min():.4f} m"


def test_fast_gait_reaches_six_cm_per_second_on_the_flat_board(flat, fast_flat_crossing):
    _, _, crossing = fast_flat_crossing
    speed = (flat.goal_x - flat.start_x) / crossing
    assert speed >= 0.06, f"{100 * speed:.2f} cm/s"
    result = run_plan(flat, nominal_footsteps(flat))  # the same through run_plan
    assert result.success and result.falls == 0 and result.slips == 0
    assert result.crossing_time == pytest.approx(crossing)


def test_one_step_at_a_time_equals_a_queued_plan(flat):
    """The overlapped gait needs no foothold ahead (it infers the next leg from the crawl order),
    so feeding footsteps one at a time, as hal/LittleDogCrossing-v0 does, gives the same motion."""
    steps = nominal_footsteps(flat)[:10]
    sim_a, sim_b = LittleDogSim(flat), LittleDogSim(flat)
    a = CrawlController(sim_a, steps)
    while not a.idle:
        a.tick()
    b = CrawlController(sim_b)
    for s in steps:
        b.push([s])
        while b.footsteps_done < len([x for x in steps[: steps.index(s) + 1]]):
            b.tick()
    while sim_b.time < sim_a.time - 1e-9:
        b.tick()
    assert sim_b.time == pytest.approx(sim_a.time)
    np.testing.assert_allclose(sim_b.data.qpos, sim_a.data.qpos, atol=1e-9)


# --- swings scaled to the step and the obstacle under it --------------------------------------------
def _block_board(height: float) -> Board:
    """Flat 3 cm base with a 4 cm-long block of ``height`` across the board at x = 0.48-0.51 m,
    between the front-left foot's standing place (x = 0.45 m) and 10 cm ahead of it."""
    h = np.full((161, 81), 0.03)
    h[48:52, :] = 0.03 + height
    return Board(name=f"block-{height}", heights=h, start_x=0.35, goal_x=0.6)


def _one_swing(board: Board, dx: float):
    """Swing the front-left foot dx forward from the standing stance; returns the controller
    after the swing began and the commanded foot path (tick by tick) until touchdown."""
    sim = LittleDogSim(board)
    ctrl = CrawlController(sim)
    foot = ctrl.feet[0]
    x, y = float(foot[0] + dx), float(foot[1])
    ctrl.push([Footstep(0, x, y, float(C.K.terrain_height(board, x, y)))])
    path, shape = [], None
    while ctrl.footsteps_done == 0 and sim.time < 5.0:
        ctrl.tick()
        if ctrl.phase in AIR:
            shape = shape or ctrl._swing_shape
            path.append(list(ctrl.swing_pos))
    return shape, np.array(path)


def test_swing_duration_grows_with_step_length_and_obstacle_height():
    flat = _block_board(0.0)
    short, _ = _one_swing(flat, 0.04)
    long, _ = _one_swing(flat, 0.10)
    high, path = _one_swing(_block_board(0.04), 0.10)
    assert short[6] < long[6] < high[6]  # total swing time T
    assert high[0] > long[0] + 0.035  # the top clears the block


def test_blended_swing_keeps_its_clearance_over_an_obstacle():
    board = _block_board(0.04)
    _, path = _one_swing(board, 0.10)
    start, end = path[0], path[-1]
    moving = (np.abs(path[:, 0] - start[0]) > 1e-4) & (np.abs(path[:, 0] - end[0]) > 1e-4)
    assert moving.sum() > 3
    ground = C.K.terrain_height(board, path[moving, 0], path[moving, 1])
    # wherever the foot moves forward its sphere clears the terrain under it by the gait model's minimum
    assert np.all(path[moving, 2] - C.K.FOOT_RADIUS - ground >= robot.GAIT.min_swing_clearance - 1e-9)


# --- pictures of a crossing ------------------------------------------------------------------------
def test_render_crossing_writes_a_strip_and_a_gif(tmp_path):
    imageio = pytest.importorskip("imageio.v2")  # the video extra
    from hal_envs.quadruped.littledog import render_crossing

    board = _block_board(0.0)
    steps = nominal_footsteps(board)[:4]
    result = render_crossing(board, steps, tmp_path / "strip.png", frame_every=0.25, n=3, width=64, height=48,
                             video=tmp_path / "walk.gif", video_fps=8, video_scale=2)
    assert result.footsteps_done == 4 and not result.falls
    gif = imageio.mimread(tmp_path / "walk.gif")
    assert len(gif) == len(result.frames) and gif[0].shape[:2] == (24, 32)
    strip = imageio.imread(tmp_path / "strip.png")
    assert strip.shape[0] == 48 and strip.shape[1] == 3 * 64 + 2 * 4  # three frames and two gaps


def test_the_crossing_command_line_runs_as_the_package_without_warnings():
    """``python -m hal_envs.quadruped.littledog`` (the README's render command) parses its arguments
    and refuses bad ones, with no runpy warning about the module being imported twice."""
    import subprocess
    import sys

    ok = subprocess.run([sys.executable, "-W", "error", "-m", "hal_envs.quadruped.littledog", "--help"],
                        capture_output=True, text=True, timeout=120)
    assert ok.returncode == 0 and "--board" in ok.stdout and "--gif" in ok.stdout, ok.stderr
    assert "RuntimeWarning" not in ok.stderr
    bad = subprocess.run([sys.executable, "-m", "hal_envs.quadruped.littledog", "--frames", "0"],
                         capture_output=True, text=True, timeout=120)
    assert bad.returncode != 0 and "--frames" in bad.stderr


# --- the compiled per-tick kernels equal their plain-Python references -------------------------------
def _reference_targets(body, feet, swing_leg, swinging, swing_pos, last, pre_lift=False):
    """The joint-target law in plain Python (kinematics.ik_leg_fast and the controller's helpers),
    as the controller computed it before the kernels: a leg out of reach keeps ``last``, but the
    swing leg's foot (in the air, or with ``pre_lift`` still down) goes towards home first."""
    x, y, z, pitch, yaw = body
    cy, sy, cp, sp = math.cos(yaw), math.sin(yaw), math.cos(pitch), math.sin(pitch)
    q, fails = list(last), 0
    for leg in range(4):
        fx, fy, fz = swing_pos if (swinging and leg == swing_leg) else feet[leg]
        dx, dy, dz = fx - x, fy - y, fz - z
        bx = cy * dx + sy * dy
        fb = [cp * bx - sp * dz, -sy * dx + cy * dy, sp * bx + cp * dz]
        if swinging and leg == swing_leg:
            fb[2] = min(fb[2], C._lift_limit(leg, fb[0], fb[1], robot.GAIT.max_leg_lift))
        sol = C.K.ik_leg_fast(leg, *fb)
        if sol is None:
            fails += 1
            sol = C._reachable_towards_home(leg, fb) if (leg == swing_leg and (swinging or pre_lift)) else None
        if sol is not None:
            q[3 * leg: 3 * leg + 3] = sol
    return q, fails


@settings(max_examples=150, deadline=None)
@given(st.lists(st.floats(-1.0, 1.0), min_size=5, max_size=5), st.lists(st.floats(-1.0, 1.0), min_size=12, max_size=12),
       st.integers(-1, 3), st.booleans(), st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3), st.booleans())
def test_joint_target_kernel_equals_the_scalar_ik(b, f, swing_leg, swinging, s, pre_lift):
    from hal_envs.quadruped.littledog import _kernels

    body = [0.03 * b[0], 0.03 * b[1], 0.13 + 0.05 * b[2], 0.3 * b[3], 0.3 * b[4]]
    feet = C.K.home_foot_world(C.K.BodyPose(0.0, 0.0, 0.0)) + 0.06 * np.array(f).reshape(4, 3)
    swinging = swinging and swing_leg >= 0
    swing_pos = (feet[max(swing_leg, 0)] + np.array([0.08 * s[0], 0.08 * s[1], 0.04 + 0.05 * s[2]])).tolist()
    last = np.linspace(-0.5, 0.5, 12)
    want, want_fails = _reference_targets(body, feet.tolist(), swing_leg, swinging, swing_pos, last.tolist(), pre_lift)
    q = last.copy()
    fails = _kernels.joint_targets(*body, feet, swing_leg, swinging, *swing_pos, False, q, np.empty(6), pre_lift)
    assert fails == want_fails
    np.testing.assert_allclose(q, want, rtol=0, atol=1e-12)


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**31 - 1))
def test_reach_and_ground_kernels_equal_their_numpy_references(seed):
    from hal_envs.quadruped.littledog import _kernels
    from hal_envs.quadruped.terrain import procedural_board

    rng = np.random.default_rng(seed)
    home = C.K.home_foot_world(C.K.BodyPose(0.0, 0.0, 0.0))
    legs = rng.permutation(4)[: rng.integers(1, 5)]
    feet = np.column_stack([legs, home[legs] + rng.normal(0.0, 0.04, (len(legs), 3))])
    pts = rng.normal(0.0, 0.05, (40, 2))
    z = 0.13 + rng.normal(0.0, 0.03, 40)
    pitch, yaw = rng.normal(0.0, 0.2, 2)
    want = C._all_reachable_reference(feet, pts, z, pitch, yaw)
    np.testing.assert_array_equal(C._all_reachable(feet, pts, z, pitch, yaw), want)
    board = procedural_board(int(seed % 7), 0.75)
    xs, ys = rng.uniform(-0.1, 2.6, 200), rng.uniform(-0.4, 0.4, 200)
    block, res, width = C._vertex_max(board)
    assert _kernels.max_ground(block, res, width, xs, ys) == float(np.max(C._ground(board, xs, ys)))


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**31 - 1))
def test_support_geometry_kernels_equal_their_numpy_references(seed):
    """Support-triangle margins and edges, the support point, the four-foot hull test and the
    terrain under the trunk: the compiled versions the controller calls equal the numpy references."""
    from hal_envs.quadruped.terrain import procedural_board

    rng = np.random.default_rng(seed)
    tri = rng.normal(0.0, 0.1, (3, 2))
    pts = rng.normal(0.0, 0.1, (50, 2))
    np.testing.assert_allclose(C._edge_margins(tri, pts), C._edge_margins_reference(tri, pts), rtol=0, atol=1e-15)
    for got, want in zip(C._inward_edges(tri), C._inward_edges_reference(tri)):  # bit for bit
        np.testing.assert_array_equal(got, want)
    p0, margin = rng.normal(0.0, 0.1, 2), float(rng.uniform(0.0, 0.05))
    np.testing.assert_allclose(C._support_point(tri, p0, margin), C._support_point_reference(tri, p0, margin),
                               rtol=0, atol=1e-15)
    quad = C.K.home_foot_world(C.K.BodyPose(0.0, 0.0, 0.0))[:, :2] + rng.normal(0.0, 0.03, (4, 2))
    for m in (-0.01, 0.0, 0.01, 0.03):
        want = bool(np.all(C._hull_margins(quad, pts * 0.3) >= m))
        assert C._kernels().hull_margins_at_least(quad, pts * 0.3, m) == want
    board = procedural_board(int(seed % 5), 0.75)
    centres, yaw = rng.uniform([0.2, -0.2], [2.3, 0.2], (3, 2)), float(rng.normal(0.0, 0.3))
    assert C._trunk_ground(board, centres, yaw) == C._trunk_ground_reference(board, centres, yaw)
    a, b = np.append(centres[0], 0.0), np.append(centres[0] + rng.normal(0.0, 0.08, 2), 0.0)
    assert C._max_terrain_along(board, a, b) == C._max_terrain_along_reference(board, a, b)


def test_swing_clearance_kernel_equals_its_numpy_reference():
    """The blended swing's clearance test, compiled and in numpy, on swings over a block of
    several heights (some clear, some not)."""
    verdicts = []
    for height in (0.0, 0.02, 0.04, 0.06):
        board = _block_board(height)
        ctrl = CrawlController(LittleDogSim(board))
        start = np.array([0.45, 0.07, 0.04])
        for dx in (0.04, 0.08, 0.12):
            goal = np.array([0.45 + dx, 0.07, 0.04])
            for top in (0.05, 0.08, 0.11):
                shape = (top, 0.037, 0.06, 0.07, 0.03, 0.15, 0.2)
                want = ctrl._swing_clears_reference(start, goal, shape)
                assert ctrl._swing_clears(start, goal, shape) == want
                verdicts.append(want)
    assert any(verdicts) and not all(verdicts)



def test_a_swing_foot_left_out_of_reach_before_lift_off_goes_towards_home():
    """pre_lift_reach: the swing leg's foot, still down while the trunk shifts away from it, is
    pulled towards its home point once out of reach (as a foot in the air is), where the first
    release froze its leg; the other legs out of reach keep their previous targets either way."""
    from hal_envs.quadruped.littledog import _kernels

    body = [0.0, 0.0, 0.0, 0.0, 0.0]
    feet = C.K.home_foot_world(C.K.BodyPose(0.0, 0.0, 0.0))
    feet[3, 0] -= 0.12  # the hind right foot 12 cm behind its home: out of reach
    feet[2, 0] -= 0.12  # and so is the hind left, a stance foot here
    last = np.linspace(-0.5, 0.5, 12)
    frozen, pulled = last.copy(), last.copy()
    assert _kernels.joint_targets(*body, feet, 3, False, 0.0, 0.0, 0.0, False, frozen, np.empty(6), False) == 2
    assert _kernels.joint_targets(*body, feet, 3, False, 0.0, 0.0, 0.0, False, pulled, np.empty(6), True) == 2
    np.testing.assert_array_equal(frozen[6:], last[6:])  # both hind legs keep their targets
    np.testing.assert_array_equal(pulled[6:9], last[6:9])  # the stance one still does
    fb = C.K.world_to_body(C.K.BodyPose(0.0, 0.0, 0.0), feet[3])
    np.testing.assert_allclose(pulled[9:], C._reachable_towards_home(3, fb.tolist()), atol=1e-12)
    np.testing.assert_allclose(pulled[:6], frozen[:6], atol=0)  # the front legs, in reach, agree
    assert GaitParams().pre_lift_reach and not GaitParams.profile("slow").pre_lift_reach


# --- speed3: the trunk placement search and the joint-target call, each one kernel call ----------
@settings(max_examples=80, deadline=None)
@given(st.integers(0, 2**31 - 1))
def test_trunk_placement_kernel_equals_its_numpy_reference(seed):
    """``choose_body_xy`` (one kernel call) picks bit for bit the point ``choose_body_xy_reference``
    picks, ties included: with the margin capped, grid points symmetric about p0 score alike and
    both take the lowest index (the reference's stable sort)."""
    rng = np.random.default_rng(seed)
    home = C.K.home_foot_world(C.K.BodyPose(0.0, 0.0, 0.0))
    feet = home + rng.normal(0.0, 0.025, (4, 3))
    swing = int(rng.integers(4))
    tri = feet[[l for l in range(4) if l != swing], :2]
    check = np.array([[l, *feet[l]] for l in range(4)])
    p0 = rng.normal(0.0, 0.03, 2)
    z = 0.13 + float(rng.normal(0.0, 0.03))
    pitch, yaw = (float(v) for v in rng.normal(0.0, 0.15, 2))
    margin = float(rng.choice([0.005, 0.022, 0.04, 1.0]))
    got, ok = C.choose_body_xy(tri, p0, check, z, pitch, yaw, margin)
    want, ok_ref = C.choose_body_xy_reference(tri, p0, check, z, pitch, yaw, margin)
    assert ok == ok_ref
    np.testing.assert_array_equal(got, want)


def test_trunk_placement_kernel_takes_the_reference_fallback_when_nothing_reaches():
    """No grid point in reach (a foot 40 cm away): both fall back to the support point."""
    tri = np.array([[0.1, 0.08], [0.1, -0.08], [-0.1, 0.08]])
    check = np.array([[0, 0.1, 0.08, 0.0], [3, -0.5, -0.08, 0.0]])
    for margin in (0.0, 0.02):
        got, ok = C.choose_body_xy(tri, np.zeros(2), check, 0.13, 0.0, 0.0, margin)
        want, ok_ref = C.choose_body_xy_reference(tri, np.zeros(2), check, 0.13, 0.0, 0.0, margin)
        assert not ok and not ok_ref
        np.testing.assert_array_equal(got, want)
        np.testing.assert_array_equal(got, C._support_point(tri, np.zeros(2), margin))
    # a NaN reference point: every score is NaN, both keep the index order, and the points round p0 never reach
    feet = C.K.home_foot_world(C.K.BodyPose(0.0, 0.0, 0.0))
    check = np.array([[l, *feet[l]] for l in range(4)])
    p0 = np.array([np.nan, 0.0])
    got, ok = C.choose_body_xy(feet[:3, :2], p0, check, 0.0, 0.0, 0.0, 0.02)
    want, ok_ref = C.choose_body_xy_reference(feet[:3, :2], p0, check, 0.0, 0.0, 0.0, 0.02)
    assert ok and np.isfinite(got).all()  # found around the incentre
    assert ok == ok_ref
    np.testing.assert_array_equal(got, want)


@settings(max_examples=100, deadline=None)
@given(st.lists(st.floats(-1.0, 1.0), min_size=7, max_size=7), st.integers(-1, 3), st.booleans(), st.booleans(),
       st.sampled_from([0.0, 0.5, 2.0]))
def test_joint_target_call_equals_its_python_reference(v, swing_leg, shift, pre_lift, gain):
    """``CrawlController.joint_targets`` (trunk feedback, cache test and IK in one kernel call)
    gives the targets, IK failures and cache key of ``_joint_targets_reference``, on a fresh
    call and on a repeated one (the cached path that solves only the swing leg)."""
    sim = LittleDogSim(flat_board())
    params = dataclasses.replace(GaitParams(), trunk_feedback=gain, pre_lift_reach=pre_lift)
    ctrl = CrawlController(sim, (), params)
    ctrl.body = [0.3 + 0.03 * v[0], 0.03 * v[1], 0.13 + 0.04 * v[2], 0.2 * v[3], 0.2 * v[4]]
    sim.data.qpos[0] += 0.02 * v[5]
    sim.data.qpos[1] += 0.02 * v[6]
    ctrl.swing_leg = swing_leg
    ctrl.phase = C.Phase.SHIFT if shift else C.Phase.STEP
    if swing_leg >= 0:
        ctrl.swing_pos = (ctrl.feet[swing_leg] + np.array([0.03 * v[0], -0.03 * v[2], 0.03 + 0.02 * v[1]])).tolist()

    def key():
        k = ctrl._last_key
        return None if math.isnan(k[0]) else (*k[:5].tolist(), int(k[5]), int(k[6]))

    for _ in range(2):  # the second call finds its key cached
        before, fails_before = key(), ctrl.events.ik_failures
        want_q, want_fails, want_key = ctrl._joint_targets_reference(before)
        got = ctrl.joint_targets()
        np.testing.assert_array_equal(got, want_q)
        assert ctrl.events.ik_failures - fails_before == want_fails
        assert key() == want_key
        ctrl.swing_pos = [ctrl.swing_pos[0] + 0.004, ctrl.swing_pos[1], ctrl.swing_pos[2] + 0.003]


@settings(max_examples=100, deadline=None)
@given(st.floats(1e-3, 10.0))
def test_segment_sample_times_are_numpys_linspace(T):
    """_plan_overlapped's sample times (arange times step, the end set to T) are np.linspace's."""
    taus = C._SEGMENT_STEPS * (T / (C._SEGMENT_SAMPLES - 1))
    taus[-1] = T
    np.testing.assert_array_equal(taus, np.linspace(0.0, T, C._SEGMENT_SAMPLES))


# --- the overlapped gait's tick kernel equals the Python tick ---------------------------------------
@settings(max_examples=150, deadline=None)
@given(st.lists(st.tuples(finite, finite, finite, finite), min_size=2, max_size=3), st.floats(0.05, 2.0),
       st.floats(0.0, 10.0), st.floats(-0.5, 2.5))
def test_segment_kernel_equals_the_min_jerk_position(dims, T, t0, share):
    """``_kernels.segment_position`` on a segment's rows is ``_MinJerk.position``, bit for bit,
    before the start, inside and after the end."""
    from hal_envs.quadruped.littledog import _kernels

    p0, v0, a0, p1 = (list(x) for x in zip(*dims))
    seg = C._MinJerk(t0, T, p0, v0, a0, p1)
    for t in (t0 + share * T, t0, seg.t1, t0 - 0.1):
        out = np.full(len(dims) + 1, np.nan)
        _kernels.segment_position(seg.rows(), t, out, 1)
        assert out[1:].tolist() == seg.position(t)


@settings(max_examples=150, deadline=None)
@given(st.lists(st.floats(-1.0, 1.0), min_size=6, max_size=6), st.floats(0.0, 1.0), st.floats(0.0, 1.0),
       st.floats(-0.2, 1.3))
def test_swing_kernel_equals_the_python_swing(v, beta, lift_share, share):
    """``_kernels.swing_at`` on the swing rows is ``CrawlController._swing_at``, bit for bit."""
    from hal_envs.quadruped.littledog import _kernels

    ctrl = CrawlController(LittleDogSim(flat_board()), ())
    start = [0.3 + 0.05 * v[0], 0.05 * v[1], 0.02 + 0.01 * v[2]]
    goal = [start[0] + 0.1 * v[3], start[1] + 0.05 * v[4], 0.02 + 0.01 * v[5]]
    top, aim = max(start[2], goal[2]) + 0.03, goal[2] - C.LAND_DEPTH
    t_up, t_dn = 0.02 + 0.2 * lift_share, 0.2 - 0.15 * lift_share
    t_h = 0.05 + 0.2 * abs(v[3])
    T = max((1.0 - beta) * (t_up + t_dn) + t_h, t_up + t_dn)
    ctrl._swing_start, ctrl._goal = start, goal
    ctrl._swing_shape = (top, aim, t_up, t_dn, (1.0 - beta) * t_up, T - (1.0 - beta) * t_dn, T)
    rows = np.array([*ctrl._swing_shape, *start, *goal])
    for tau in (share * T, 0.0, T - t_dn, T):
        out = np.full(4, np.nan)
        _kernels.swing_at(rows, tau, out, 1)
        assert out[1:].tolist() == ctrl._swing_at(tau)


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**31 - 1))
def test_com_margin_kernel_equals_the_python_one(seed):
    """``_kernels.com_margin`` is ``CrawlController._com_margin`` for any swing leg and any feet
    and centre of mass."""
    from hal_envs.quadruped.littledog import _kernels

    rng = np.random.default_rng(seed)
    sim = LittleDogSim(flat_board())
    ctrl = CrawlController(sim, ())
    d, idx = sim.data, sim.idx
    d.geom_xpos[idx.foot_geoms, :2] += rng.normal(0.0, 0.05, (4, 2))
    d.subtree_com[idx.trunk_body, :2] += rng.normal(0.0, 0.05, 2)
    for leg in range(4):
        ctrl.swing_leg = leg
        assert _kernels.com_margin(d.geom_xpos, ctrl._kidx, d.subtree_com, leg) == ctrl._com_margin()


def _tick_trace(board, steps, fast_tick: bool, n_ticks: int, refine: bool = True):
    sim = LittleDogSim(board)
    ctrl = CrawlController(sim, steps, GaitParams.profile("fast", refine_edge_footholds=refine))
    ctrl.fast_tick = fast_tick
    trace = []
    for _ in range(n_ticks):
        if ctrl.fallen or ctrl.idle:
            break
        ctrl.tick()
        trace.append((sim.time, sim.data.qpos.tobytes(), sim.data.ctrl.tobytes(), ctrl.phase, ctrl.footsteps_done,
                      tuple(ctrl.body), tuple(ctrl.swing_pos), ctrl._moved, ctrl._load.tobytes()))
    return trace, ctrl.events


@pytest.mark.parametrize("board_name, refine", [("flat", True), ("procedural-2030", False), ("procedural-2030", True)])
def test_tick_kernel_crosses_as_the_python_tick(board_name, refine):
    """The overlapped gait's crossing with its tick in the kernel (``_kernels.overlap_act``) is the
    one of the Python tick (``_act_once_reference``), bit for bit: every tick's qpos, targets,
    phase, trunk command, swing foot and load peaks, and the events. On the rough development
    board the nominal crawl's feet put down as planned (``refine_edge_footholds`` off) have
    searches, a missed touchdown, slips, IK failures and a fall within the compared ticks; with
    the default gait some of those footholds are moved off edges first (a per-footstep step in
    Python that both ticks share) and the robot still slips and falls."""
    from hal_envs.quadruped.terrain import procedural_board

    if board_name == "flat":
        board = flat_board()
        steps = nominal_footsteps(board)[:24]
    else:
        board = procedural_board(2030, 0.75)
        steps = nominal_footsteps(board)[:40]
    a, ev_a = _tick_trace(board, steps, True, 1500, refine)
    b, ev_b = _tick_trace(board, steps, False, 1500, refine)
    assert a[-1][4] >= 12  # footsteps done within the compared ticks
    assert {r[3] for r in a} >= {C.Phase.SHIFT, C.Phase.STEP}
    if board_name != "flat" and not refine:
        assert ev_a.missed_touchdowns and ev_a.slips and ev_a.ik_failures and ev_a.falls
        assert ev_a.refined_footholds == 0
    elif board_name != "flat":
        assert ev_a.refined_footholds and ev_a.slips and ev_a.ik_failures and ev_a.falls
    assert len(a) == len(b)
    for ra, rb in zip(a, b):
        assert ra == rb
    assert ev_a == ev_b


@settings(max_examples=100, deadline=None)
@given(st.integers(0, 2**31 - 1), st.floats(0.05, 2.0), st.floats(0.0, 0.005))
def test_trunk_move_kernels_equal_their_numpy_references(seed, T, d_z):
    """``_kernels.segment_samples`` is ``_MinJerk.sample`` and the zero-moment point,
    ``_kernels.lift_index`` is ``CrawlController._lift_index_reference`` on the margins that
    ``_plan_overlapped`` computes, and ``_kernels.swing_margins`` those margins (from numpy's
    matrix products with the triangles' normals), bit for bit."""
    from hal_envs.quadruped.littledog import _kernels

    rng = np.random.default_rng(seed)
    p0, v0, a0, p1 = (rng.normal(0.0, s, 2).tolist() for s in (0.05, 0.1, 1.0, 0.05))
    seg = C._MinJerk(0.0, T, p0, v0, a0, p1)
    taus = np.linspace(0.0, T, C._SEGMENT_SAMPLES)
    h_g = rng.uniform(0.05, 0.2) / 9.81
    pts, accs, zmp = (np.full((len(taus), 2), np.nan) for _ in range(3))
    _kernels.segment_samples(seg.rows(), taus, h_g, pts, accs, zmp)
    want_pts, want_accs = seg.sample(taus)
    np.testing.assert_array_equal(pts, want_pts)
    np.testing.assert_array_equal(accs, want_accs)
    np.testing.assert_array_equal(zmp, want_pts - h_g * want_accs)
    home = C.K.home_foot_world(C.K.BodyPose(0.0, 0.0, 0.0))[:, :2]
    tri = home[rng.permutation(4)[:3]] + rng.normal(0.0, 0.02, (3, 2))
    edges, edges_end = C._inward_edges(tri), C._inward_edges(tri - rng.normal(0.0, 0.01, 2))
    (n1, off1), (n2, off2) = edges, edges_end
    acc_n = np.hypot(accs[:, 0], accs[:, 1])
    m_swing, m_zmp, swing_accel = rng.uniform(-0.01, 0.03), rng.uniform(-0.01, 0.02), rng.uniform(0.0, 3.0)
    margin = lambda q: np.minimum(C._margins_to(edges, q), C._margins_to(edges_end, q))  # noqa: E731
    want = CrawlController._lift_index_reference(taus, T, d_z, margin(pts), margin(zmp), acc_n, m_swing, m_zmp,
                                                 swing_accel)
    got = _kernels.lift_index(taus, T, d_z, pts @ n1.T, pts @ n2.T, zmp @ n1.T, zmp @ n2.T, off1, off2, acc_n, m_swing,
                              m_zmp, swing_accel + 1e-9, C.LIFT_HEIGHT_TOLERANCE)
    assert got == want
    # the margins themselves (NaN rows propagate as numpy's minimum does)
    q = np.vstack([pts, zmp, rng.normal(0.0, 0.1, (5, 2)), [[np.nan, 0.0], [0.0, np.nan]]])
    np.testing.assert_array_equal(_kernels.swing_margins(q @ n1.T, off1, q @ n2.T, off2, np.empty(len(q))), margin(q))


@settings(max_examples=100, deadline=None)
@given(st.floats(0.0, 5.0), st.floats(0.0, 5.0))
def test_swing_sample_times_are_numpys_linspace(a, b):
    """_swing_clears's sample times (_inner_linspace) are np.linspace's inner points, bit for bit."""
    np.testing.assert_array_equal(C._inner_linspace(a, b), np.linspace(a, b, C._SWING_SAMPLES)[1:-1])
    np.testing.assert_array_equal(C._inner_linspace(a, a + 1e-310), np.linspace(a, a + 1e-310, C._SWING_SAMPLES)[1:-1])


# --- keep_feet_down: the stance stays on the ground when the trunk rocks ---------------------------
def _standing_with_feet_in_the_air(params, lift=(2,), board=None):
    """A controller standing on ``board`` (flat) after 0.5 s, then the knees of ``lift`` bent so
    that those feet hang over 1 cm above the ground (as a rocking trunk leaves them)."""
    import mujoco

    sim = LittleDogSim(board if board is not None else flat_board())
    sim.reset()
    ctrl = CrawlController(sim, params=params)
    while sim.time < 0.5:
        ctrl.tick()
    q, foot = sim.data.qpos, sim.idx.foot_geoms
    for leg in lift:
        knee = int(sim.idx.joint_qpos[3 * leg + 2])
        z0 = float(sim.data.geom_xpos[foot[leg], 2])
        for dq in (0.4, -0.4):
            q[knee] += dq
            mujoco.mj_forward(sim.model, sim.data)
            if sim.data.geom_xpos[foot[leg], 2] > z0 + 0.01:
                break
            q[knee] -= dq
        assert sim.data.geom_xpos[foot[leg], 2] > z0 + 0.01
    return ctrl, sim.data.geom_xpos[foot].copy()


@pytest.mark.parametrize("keep", [True, False])
def test_the_stance_resync_adopts_an_airborne_foot_only_with_keep_feet_down_off(keep):
    ctrl, meas = _standing_with_feet_in_the_air(GaitParams(keep_feet_down=keep), lift=(2,))
    before = ctrl.feet.copy()
    ctrl.push([Footstep(0, float(before[0, 0]) + 0.02, float(before[0, 1]), 0.0)])  # the resync runs here
    np.testing.assert_allclose(ctrl.feet[1, :2], meas[1, :2])  # a foot on the ground is resynced either way
    if keep:
        np.testing.assert_array_equal(ctrl.feet[2], before[2])
    else:  # the gait before keep_feet_down: the target goes where the foot hangs
        np.testing.assert_allclose(ctrl.feet[2, 2], meas[2, 2] - ctrl.params.preload)


def test_a_hanging_unloaded_stance_foot_goes_down_at_reground_speed_until_its_floor():
    ctrl, meas = _standing_with_feet_in_the_air(GaitParams(), lift=(3,))
    sim = ctrl.sim
    ground = float(C._ground(sim.board, meas[3, 0], meas[3, 1])) + C.K.FOOT_RADIUS
    floor = ground - ctrl.params.preload - C.REGROUND_DEPTH
    z, version = float(ctrl.feet[3, 2]), ctrl._stance_version
    sim.data.sensordata[sim.idx.touch_adr[3]] = 0.0
    ctrl.check_events()
    assert ctrl.feet[3, 2] == pytest.approx(z - ctrl.params.reground_speed * ctrl._dt, abs=1e-12)
    assert ctrl._stance_version == version + 1  # the joint targets are solved again
    for _ in range(100):
        ctrl.check_events()
    assert ctrl.feet[3, 2] == floor  # and no further
    sim.data.sensordata[sim.idx.touch_adr[3]] = 5.0  # a loaded foot is left alone
    ctrl.feet[3, 2] = z
    ctrl.check_events()
    assert ctrl.feet[3, 2] == z
    off = CrawlController(sim, params=GaitParams(keep_feet_down=False))
    off_z = float(off.feet[3, 2])
    sim.data.sensordata[sim.idx.touch_adr[3]] = 0.0
    off.check_events()
    assert off.feet[3, 2] == off_z


@pytest.mark.parametrize("seed", range(4))
def test_hanging_feet_kernel_equals_its_python_reference(seed):
    """``_kernels.lower_hanging_feet`` (what ``check_events`` calls) moves the same targets by the
    same amounts, bit for bit, as ``_lower_hanging_feet_reference``: feet lifted or not, touch
    sensors loaded or not, any swing leg, on rough ground."""
    from hal_envs.quadruped.boards import get_board

    rng = np.random.default_rng(seed)
    board = get_board(f"procedural-{2000 + seed}")
    lift = tuple(int(l) for l in np.flatnonzero(rng.random(4) < 0.5)) or (int(rng.integers(4)),)
    ctrl, _ = _standing_with_feet_in_the_air(GaitParams(), lift=lift, board=board)
    sim = ctrl.sim
    moved = 0
    for trial in range(8):
        sim.data.sensordata[sim.idx.touch_adr] = np.where(rng.random(4) < 0.5, 0.0, rng.random(4) * 10)
        ctrl.swing_leg = int(rng.integers(-1, 4))
        ctrl.feet[:, 2] += rng.normal(0.0, 0.01, 4)
        ref = CrawlController.__new__(CrawlController)
        ref.__dict__.update(ctrl.__dict__)
        ref.feet = ctrl.feet.copy()
        n_ref = ref._lower_hanging_feet_reference()
        block, res, width = C._vertex_max(board)
        p = ctrl.params
        n = C._kernels().lower_hanging_feet(block, res, width, sim.data.geom_xpos, sim.idx.foot_geoms, sim.data.sensordata,
                                            sim.idx.touch_adr, ctrl.swing_leg, ctrl.feet, C.K.FOOT_RADIUS, p.preload,
                                            C.REGROUND_HANG, p.reground_speed * ctrl._dt, C.REGROUND_DEPTH)
        assert n == n_ref
        np.testing.assert_array_equal(ctrl.feet, ref.feet)
        moved += n
    assert moved > 0  # the cases include feet that do go down


# --- placement_slack: the trunk placement starts from where the trunk is, within the body path's slack
@settings(max_examples=100, deadline=None)
@given(st.tuples(finite, finite), st.tuples(finite, finite), st.tuples(st.floats(0.0, 0.1), st.floats(0.0, 0.1)))
def test_placement_start_is_the_nearest_point_of_the_slack_box(body, trunk, slack):
    body, trunk = np.array(body), np.array(trunk)
    p = C.placement_start(body, trunk, slack)
    assert np.all(np.abs(p - body) <= np.array(slack) + 1e-12)  # inside the box
    for i in range(2):  # per axis: the trunk's coordinate if the box holds it, else the box's nearest edge
        if abs(trunk[i] - body[i]) <= slack[i]:
            assert p[i] == pytest.approx(trunk[i], abs=1e-12)
        else:
            assert p[i] == pytest.approx(body[i] + math.copysign(slack[i], trunk[i] - body[i]), abs=1e-12)


def test_placement_slack_is_the_body_path_margin():
    assert C.PLACEMENT_SLACK == (robot.BODY_PATH_TRUNK_MARGIN.half_length, robot.BODY_PATH_TRUNK_MARGIN.half_width)
    np.testing.assert_allclose(C.placement_start(np.zeros(2), [0.05, -0.01]), [0.02, -0.01])


@pytest.mark.parametrize("slack", [True, False])
def test_the_placement_search_starts_from_the_trunk_within_the_slack_only_with_placement_slack_on(flat, slack, monkeypatch):
    sim = LittleDogSim(flat)
    sim.reset()
    ctrl = CrawlController(sim, params=GaitParams(placement_slack=slack))
    while sim.time < 0.3:
        ctrl.tick()
    starts = []
    choose = C.choose_body_xy

    def spy(tri, p0, *args):
        starts.append(np.array(p0, dtype=float))
        return choose(tri, p0, *args)

    monkeypatch.setattr(C, "choose_body_xy", spy)
    trunk = np.array(ctrl._body_state(sim.time)[0][:2])
    feet = ctrl.feet.copy()
    body = trunk + np.array([0.03, -0.01])  # 3 cm ahead (beyond the 2 cm slack), 1 cm aside (within 1.5 cm)
    ctrl.push([Footstep(0, float(feet[0, 0]) + 0.02, float(feet[0, 1]), 0.0, body_x=float(body[0]), body_y=float(body[1]))])
    expected = trunk + np.array([0.01, 0.0]) if slack else body  # the box's near edge in x, the trunk's own y
    np.testing.assert_allclose(starts[0], expected, atol=1e-12)
    starts.clear()
    ctrl2 = CrawlController(sim, params=GaitParams(placement_slack=slack))
    ctrl2.push([Footstep(0, float(feet[0, 0]) + 0.02, float(feet[0, 1]), 0.0)])  # no body point: the feet's mean either way
    after = ctrl2.feet[:, :2].copy()
    after[0] = [float(feet[0, 0]) + 0.02, float(feet[0, 1])]
    np.testing.assert_allclose(starts[0], after.mean(axis=0), atol=1e-12)
