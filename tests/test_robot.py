"""One robot: the MuJoCo model, the controller and the planners read the same description."""

import math

import mujoco
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import ndimage

from hal_envs.quadruped import bodypath, footstep, robot
from hal_envs.quadruped import kinematics as K
from hal_envs.quadruped.littledog import GaitParams, LittleDogSim, build_model, controller
from hal_envs.quadruped.littledog import model as M
from hal_envs.quadruped import terrain
from hal_envs.quadruped.terrain import flat_board


@pytest.fixture(scope="module")
def mj():
    return build_model(flat_board())


def test_mujoco_trunk_box_and_masses_are_the_robot_description(mj):
    gid = mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_GEOM, "trunk")
    assert mj.geom_type[gid] == mujoco.mjtGeom.mjGEOM_BOX
    np.testing.assert_allclose(mj.geom_size[gid], robot.TRUNK.half_size, atol=1e-12)
    trunk = mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_BODY, "trunk")
    assert mj.body_subtreemass[trunk] == pytest.approx(robot.TOTAL_MASS, abs=1e-9)
    assert mj.body_mass[trunk] == pytest.approx(robot.TRUNK_MASS, abs=1e-9)


def test_mujoco_legs_are_the_kinematics_legs(mj):
    data = mujoco.MjData(mj)
    mujoco.mj_forward(mj, data)  # zero joint angles: legs hang straight down from the hips
    trunk = mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_BODY, "trunk")
    origin = data.xpos[trunk]
    for leg in K.LEGS:
        hip = mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_BODY, f"{leg.name}_hip")
        np.testing.assert_allclose(data.xpos[hip] - origin, robot.HIP_POSITIONS[leg], atol=1e-9)
        foot = mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_GEOM, f"{leg.name}_foot")
        np.testing.assert_allclose(data.geom_xpos[foot] - origin, K.forward_kinematics(leg, np.zeros(3)), atol=1e-9)
        assert mj.geom_size[foot, 0] == pytest.approx(robot.FOOT_RADIUS)


def test_one_definition_of_each_shared_number():
    # the same objects, not equal copies
    assert GaitParams is robot.GaitParams and controller.GaitParams is robot.GaitParams
    assert footstep.STANCE_MARGIN is robot.STANCE_MARGIN
    assert M.TRUNK_HALF_SIZE == robot.TRUNK.half_size
    assert robot.UPPER_LEG_LENGTH is K.UPPER_LEG_LENGTH and robot.HIP_POSITIONS is K.HIP_POSITIONS
    # the controller's trunk heights are the planner's drops (plus one raise)
    assert {-d for d in robot.GAIT.body_drops} <= set(controller.BODY_HEIGHT_OFFSETS)
    assert controller.TRUNK_CLEARANCE == robot.GAIT.lowered_clearance
    assert controller.MIN_SAFE_MARGIN == robot.ADJUST_MARGIN
    # the body path's box is the robot's box grown by the named margin, not a second box
    grown = robot.BODY_PATH_TRUNK
    for a in ("half_length", "half_width", "half_height"):
        assert getattr(grown, a) == pytest.approx(getattr(robot.TRUNK, a) + getattr(robot.BODY_PATH_TRUNK_MARGIN, a))


def test_margins_are_ordered_and_validated():
    assert 0 < robot.ADJUST_MARGIN < robot.STANCE_MARGIN <= GaitParams().stability_margin
    for name in robot.GAIT_PROFILES:
        assert GaitParams.profile(name).stability_margin >= robot.STANCE_MARGIN
    with pytest.raises(ValueError, match="stability_margin"):
        GaitParams(stability_margin=robot.STANCE_MARGIN / 2)
    with pytest.raises(ValueError, match="swing_clearance"):
        GaitParams(swing_clearance=0.0)
    with pytest.raises(ValueError, match="unknown gait profile"):
        GaitParams.profile("sprint")


def test_trunk_maps_use_the_robot_box():
    board = terrain.testing_board()
    res = board.resolution
    real = ndimage.maximum_filter(
        board.heights, size=(2 * round(robot.TRUNK.half_length / res) + 1, 2 * round(robot.TRUNK.half_width / res) + 1), mode="nearest")
    np.testing.assert_array_equal(footstep._trunk_map(board), real)
    g = robot.BODY_PATH_TRUNK
    grown = ndimage.maximum_filter(board.heights, size=(2 * round(g.half_length / res) + 1, 2 * round(g.half_width / res) + 1), mode="nearest")
    np.testing.assert_array_equal(bodypath.trunk_max_map(board), grown)
    # the footstep planner's box is the smaller, real one: every cell's max is <= the grown max
    assert np.all(real <= grown)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(0.0, 0.12), min_size=4, max_size=4), st.floats(-0.03, 0.03), st.floats(-0.03, 0.03))
def test_planner_and_controller_command_the_same_trunk(heights, dx, dy):
    """footstep's stance check (ground points) and the controller (foot centres) put the trunk
    at the same height and pitch over any stance."""
    ground = np.column_stack([robot.HOME_FOOT_POSITIONS[:, :2] + np.array([dx, dy]), heights])
    z_plan, pitch_plan = footstep._gait_attitude(ground[None])
    sim = _SIM()
    ctrl = controller.CrawlController(sim, ())
    centres = ground + np.array([0.0, 0.0, robot.FOOT_RADIUS])
    z, pitch, _ = ctrl._pose_for(centres)
    assert z == pytest.approx(float(z_plan[0]), abs=1e-12)
    assert pitch == pytest.approx(float(pitch_plan[0]), abs=1e-12)
    # and both follow the documented rule
    assert z == pytest.approx(min(centres[:, 2].mean() + robot.GAIT.body_height, centres[:, 2].min() + robot.GAIT.max_drop))
    assert abs(pitch) <= robot.GAIT.max_pitch + 1e-12


_sim_cache = {}


def _SIM():
    if "sim" not in _sim_cache:
        _sim_cache["sim"] = LittleDogSim(flat_board())
    return _sim_cache["sim"]


def test_controller_commands_the_gait_model_on_flat_ground():
    """The first shift target is the gait model's trunk over the stance with the new foothold."""
    sim = LittleDogSim(flat_board())
    steps = controller.nominal_footsteps(sim.board)[:1]
    ctrl = controller.CrawlController(sim, steps)
    z = ctrl._shift_to[2]
    feet = ctrl.feet.copy()
    feet[steps[0].leg] = ctrl.target
    assert z == pytest.approx(float(robot.GAIT.trunk_height(feet[:, 2])), abs=1e-9)
    assert ctrl._shift_to[3] == pytest.approx(float(robot.GAIT.trunk_pitch(feet)), abs=1e-9)
    assert abs(z - (robot.GAIT.body_height + feet[:, 2].mean())) < 1e-9  # flat: mean rule binds
    assert math.isfinite(z)
