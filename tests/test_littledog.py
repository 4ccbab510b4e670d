"""LittleDog in MuJoCo: model, contact quality, the crawl gait, and both gym envs."""

import math
import os
import pickle
import warnings

os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import hal_envs  # noqa: F401  (registers the ids)
from hal_envs.quadruped import kinematics as K
from hal_envs.quadruped.littledog import (
    CrawlController,
    Footstep,
    LittleDogSim,
    as_footsteps,
    heightfield_data,
    nominal_footsteps,
    run_plan,
)
from hal_envs.quadruped.littledog.envs import NOMINAL_CANDIDATE
from hal_envs.quadruped.robot import GaitParams
from hal_envs.quadruped.terrain import Board, flat_board

STAND_DRIFT_XY = 0.002  # m of horizontal trunk drift allowed over 10 s of standing
STAND_DRIFT_Z = 0.003  # m the settled trunk height may differ from the start plus the preload (servo sag under load)
STAND_CREEP_Z = 0.001  # m of trunk height change allowed once settled (after 1 s)
STAND_DRIFT_YAW = 0.005  # rad
MAX_PENETRATION = 0.001  # m, the bound
STEP_EDGES = (0.60, 0.90, 1.20, 1.50)
STEP_HEIGHT = 0.045


@pytest.fixture(scope="module")
def flat():
    return flat_board()


@pytest.fixture(scope="module")
def steps_board():
    """Two 4.5 cm blocks with sharp edges at STEP_EDGES on the flat 3 cm base."""
    h = np.full(flat_board().heights.shape, 0.03)
    h[60:90, :] += STEP_HEIGHT
    h[120:150, :] += STEP_HEIGHT
    return Board(name="steps", heights=h, start_x=0.15, goal_x=2.45)


def test_model_masses_and_structure(flat):
    sim = LittleDogSim(flat)
    m = sim.model
    assert m.nu == 12 and m.njnt == 13 and m.nsensor == 5
    assert 2.6 < float(m.body_mass.sum()) < 2.9
    assert abs(float(m.body_mass[sim.idx.trunk_body]) - 1.8) < 1e-9
    # MuJoCo's leg geometry is the kinematics module's
    for leg in K.LEGS:
        np.testing.assert_allclose(sim.foot_positions()[leg], K.home_foot_world(K.BodyPose(*sim.body_position()))[leg], atol=1e-9)


def test_heightfield_matches_board():
    h = np.full((101, 41), 0.03)
    h[40:60, 10:20] = 0.1
    board = Board(name="block", heights=h, start_x=0.15, goal_x=0.9)
    sim = LittleDogSim(board)
    assert heightfield_data(board).shape == (101 * 41,)
    geomgroup = np.zeros(6, dtype=np.uint8)
    geomid = np.zeros(1, dtype=np.int32)
    for x, y, want in ((0.5, -0.05, 0.1), (0.8, 0.1, 0.03), (0.45, -0.12, 0.03)):
        dist = mujoco.mj_ray(sim.model, sim.data, np.array([x, y, 1.0]), np.array([0.0, 0.0, -1.0]), None, 1, sim.idx.trunk_body, geomid)
        assert abs((1.0 - dist) - want) < 1e-4, (x, y, 1.0 - dist)
    with pytest.raises(ValueError, match="heights"):
        LittleDogSim(Board(name="tall", heights=np.full((10, 10), 0.5), start_x=0.01, goal_x=0.05))


def test_stands_still_for_10_seconds(flat):
    sim = LittleDogSim(flat)
    ctrl = CrawlController(sim)
    p0, yaw0 = sim.body_position(), sim.body_rpy()[2]
    deepest, z_settled = 0.0, None
    while sim.time < 10.0:
        ctrl.tick()
        deepest = max(deepest, sim.contact_summary()[0])
        if z_settled is None and sim.time >= 1.0:
            z_settled = float(sim.body_position()[2])
    p1 = sim.body_position()
    assert np.hypot(*(p1 - p0)[:2]) < STAND_DRIFT_XY
    # the stance feet are commanded ``preload`` below the ground, so the legs lift the trunk by
    # about that much (less the servos' sag) within the first second; then it must hold
    assert abs(z_settled - p0[2] - ctrl.params.preload) < STAND_DRIFT_Z
    assert abs(p1[2] - z_settled) < STAND_CREEP_Z
    assert abs(sim.body_rpy()[2] - yaw0) < STAND_DRIFT_YAW
    assert not ctrl.fallen and ctrl.events.slips == 0
    assert deepest < MAX_PENETRATION


def test_foot_penetration_while_walking(flat):
    sim = LittleDogSim(flat)
    ctrl = CrawlController(sim, nominal_footsteps(flat)[:12])
    deepest = 0.0
    while not ctrl.idle and sim.time < 20.0:
        ctrl.tick()
        deepest = max(deepest, sim.contact_summary()[0])
    assert ctrl.footsteps_done == 12
    assert 0.0 < deepest < MAX_PENETRATION


def test_nominal_gait_crosses_flat_board(flat):
    plan = nominal_footsteps(flat)
    result = run_plan(flat, plan)
    assert flat.goal_x - flat.start_x >= 2.0
    assert result.success and result.falls == 0 and result.slips == 0
    assert math.isfinite(result.crossing_time) and result.crossing_time < 100.0
    # Speed (>= 100x real time) is benchmarks/bench_littledog.py's target, measured against a
    # reference in the same run; a wall-clock bound here failed under a loaded machine, not a slow gait.
    assert result.wall_time > 0 and result.physics_steps > 0


def _edge_plan(board, on_edges: bool):
    plan = []
    for s in nominal_footsteps(board):
        if s.x > board.length - 0.05:
            continue
        d = np.array(STEP_EDGES) - s.x
        i = int(np.argmin(np.abs(d)))
        if abs(d[i]) < 0.06 and s.leg in (K.Leg.FL, K.Leg.FR) and on_edges:
            s = Footstep(s.leg, STEP_EDGES[i], s.y, 0.03 + STEP_HEIGHT)  # right on the edge
        elif abs(d[i]) < 0.035:
            x = STEP_EDGES[i] - math.copysign(0.035, d[i])  # 3.5 cm clear of the edge
            s = Footstep(s.leg, x, s.y, float(K.terrain_height(board, x, s.y)))
        plan.append(s)
    return plan


def test_good_plan_climbs_steps_and_edge_plan_fails(steps_board):
    """Front feet planned right on the steps' edges fall when put down there; the default gait
    moves them onto the flat ground 2 cm on (``GaitParams.refine_edge_footholds``) and crosses."""
    good = run_plan(steps_board, _edge_plan(steps_board, on_edges=False))
    assert good.success, good
    edge_plan = _edge_plan(steps_board, on_edges=True)
    bad = run_plan(steps_board, edge_plan, params=GaitParams(refine_edge_footholds=False))
    assert not bad.success
    assert bad.falls + bad.slips > 0 and bad.fall_reason
    refined = run_plan(steps_board, edge_plan)
    assert refined.success and refined.falls == 0, refined


def test_as_footsteps_forms(flat):
    steps = as_footsteps([(0, 0.3, 0.08, 0.03), (1, (0.3, -0.08, 0.03)), (2, 0.1, 0.08)], board=flat)
    assert [s.leg for s in steps] == [0, 1, 2] and steps[2].z == pytest.approx(0.03)
    with pytest.raises(ValueError, match="leg"):
        Footstep(5, 0.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="no z"):
        as_footsteps([(0, 0.3, 0.08)])


@pytest.mark.parametrize("env_id", ["hal/LittleDogCrossing-v0", "hal/LittleDogJoints-v0"])
def test_check_env_without_warnings(env_id):
    env = gym.make(env_id, board="flat", render_mode="rgb_array")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
    assert not [w for w in caught], [str(w.message) for w in caught]
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (240, 320, 3) and frame.dtype == np.uint8 and frame.std() > 0
    env.close()


def test_joints_random_episodes_never_raise():
    env = gym.make("hal/LittleDogJoints-v0", board="training", max_episode_steps=20)
    rng = np.random.default_rng(0)
    env.action_space.seed(0)
    for ep in range(200):
        env.reset(seed=int(rng.integers(1 << 30)))
        done = False
        while not done:
            obs, reward, term, trunc, info = env.step(env.action_space.sample())
            assert np.all(np.isfinite(obs)) and math.isfinite(reward)
            done = term or trunc
    env.close()


def test_joints_blow_up_truncates_with_flag():
    env = gym.make("hal/LittleDogJoints-v0").unwrapped
    obs0, _ = env.reset(seed=1)
    env.sim.data.qvel[6:] = 1e6  # an exploding state
    obs, reward, term, trunc, info = env.step(env.stance_action())
    assert trunc and not term and info["numerical_instability"]
    assert np.all(np.isfinite(obs))
    # MuJoCo has reset its state: the episode is over until reset, never silently resumed.
    with pytest.raises(gym.error.ResetNeeded, match="numerical_instability"):
        env.step(env.stance_action())
    env.reset(seed=1)
    env.sim.data.qpos[7] = np.nan
    _, _, _, trunc, info = env.step(env.stance_action())
    assert trunc and info["numerical_instability"]


def test_joints_determinism_and_pickle():
    def rollout():
        env = gym.make("hal/LittleDogJoints-v0")
        obs, _ = env.reset(seed=3)
        env.action_space.seed(3)
        out = [obs]
        for _ in range(10):
            out.append(env.step(env.action_space.sample())[0])
        return np.array(out)

    np.testing.assert_array_equal(rollout(), rollout())
    env = gym.make("hal/LittleDogJoints-v0")
    env.reset(seed=0)
    clone = pickle.loads(pickle.dumps(env.unwrapped.board))
    np.testing.assert_array_equal(clone.heights, env.unwrapped.board.heights)


def test_crossing_env_nominal_actions_cross_flat(flat):
    env = gym.make("hal/LittleDogCrossing-v0", board=flat)
    obs, info = env.reset(seed=0)
    assert info["action_mask"][NOMINAL_CANDIDATE] == 1 and info["action_mask"].sum() > 20
    total = 0.0
    for _ in range(400):
        obs, reward, term, trunc, info = env.step(NOMINAL_CANDIDATE)
        total += reward
        if term or trunc:
            break
    assert term and info["success"] and info["falls"] == 0
    assert info["crossing_time"] == pytest.approx(info["sim_time"])
    assert total > 1.0  # 2.3 m of progress minus 0.01 per simulated second (~80 s)


def _edge_walk(env, stop_when_refined: bool = False) -> dict:
    """Step ``env`` choosing, for each front-leg footstep, the candidate nearest a step edge (when
    one lies within 1 cm) and the nominal one otherwise, until the episode ends (or, with
    ``stop_when_refined``, until the gait has moved a foothold); the last info. Each step's
    ``info["foothold"]`` is checked to be the chosen candidate."""
    _, info = env.reset(seed=0)
    assert info["refined_footholds"] == 0
    edges = np.array(STEP_EDGES)
    for _ in range(400):
        cand = env.candidates()
        near = np.abs(cand[:, 0, None] - edges[None]).min(axis=1)
        front = env.next_leg in (K.Leg.FL, K.Leg.FR)
        a = int(np.argmin(near)) if front and near.min() < 0.01 else NOMINAL_CANDIDATE
        _, _, term, trunc, info = env.step(a)
        assert np.allclose(info["foothold"], cand[a])
        if term or trunc or (stop_when_refined and info["refined_footholds"]):
            break
    return info


def test_crossing_env_reports_fall_on_bad_footholds(steps_board):
    # The candidates nearest the steps' edges, put down as chosen (the default gait would move
    # them onto flat ground: test_good_plan_climbs_steps_and_edge_plan_fails).
    env = gym.make("hal/LittleDogCrossing-v0", board=steps_board, gait=GaitParams(refine_edge_footholds=False)).unwrapped
    info = _edge_walk(env)
    assert not info["success"]
    assert info["falls"] + info["slips"] > 0
    assert info["refined_footholds"] == 0


def test_crossing_env_reports_the_footholds_its_gait_moved_off_edges(steps_board):
    """The default gait puts the edge candidates down on the flat ground beside them and says so in
    ``info["refined_footholds"]``; ``info["foothold"]`` stays the candidate the action chose."""
    env = gym.make("hal/LittleDogCrossing-v0", board=steps_board).unwrapped
    info = _edge_walk(env, stop_when_refined=True)
    assert info["refined_footholds"] >= 1


def test_board_swap_reuploads_and_renders(flat, steps_board):
    env = gym.make("hal/LittleDogJoints-v0", board=flat, render_mode="rgb_array")
    env.reset(seed=0)
    a = env.render()
    env.reset(seed=0, options={"board": steps_board})
    assert env.unwrapped.sim.model.hfield_data.max() > 0.5
    b = env.render()
    assert a.shape == b.shape
    env.close()
