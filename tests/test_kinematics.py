"""Known-answer tests for LittleDog leg kinematics (FK/IK round trip, reach, limits, collision)."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from hal_envs.quadruped import kinematics as K

legs = st.sampled_from(list(K.LEGS))


def _angles(leg, a, b, c):
    lim = K.JOINT_LIMITS[leg]
    return np.array([lim[i, 0] + f * (lim[i, 1] - lim[i, 0]) for i, f in enumerate((a, b, c))])


unit = st.floats(0.02, 0.98)


@given(legs, unit, unit, unit)
def test_ik_round_trips_fk(leg, a, b, c):
    q = _angles(leg, a, b, c)
    foot = K.forward_kinematics(leg, q)
    # Folded legs whose foot ends above the roll axis plane are not on the below-hip branch.
    v = foot - K.HIP_POSITIONS[leg]
    rolled_z = -np.sin(q[0]) * v[1] + np.cos(q[0]) * v[2]
    if rolled_z >= -1e-3:
        return
    q_ik = K.inverse_kinematics(leg, foot)
    assert np.all(np.isfinite(q_ik))
    np.testing.assert_allclose(q_ik, q, atol=1e-7)
    np.testing.assert_allclose(K.forward_kinematics(leg, q_ik), foot, atol=1e-9)


@given(legs, st.floats(-0.08, 0.08), st.floats(-0.05, 0.05), st.floats(-0.16, -0.07))
def test_reachable_targets_solve_within_limits(leg, dx, dy, z):
    target = K.HIP_POSITIONS[leg] + np.array([dx, K.LATERAL_SIGN[leg] * 0.03 + dy, z])
    if not K.is_reachable(leg, target):
        return
    q = K.inverse_kinematics(leg, target, strict=True)
    lim = K.JOINT_LIMITS[leg]
    assert np.all(q >= lim[:, 0] - 1e-9) and np.all(q <= lim[:, 1] + 1e-9)
    np.testing.assert_allclose(K.forward_kinematics(leg, q), target, atol=1e-9)


def test_knee_branch_points_inward():
    for leg in K.LEGS:
        q = K.inverse_kinematics(leg, K.HOME_FOOT_POSITIONS[leg])
        knee_x = K.leg_joint_positions(leg, q)[2, 0]
        hip_x = K.HIP_POSITIONS[leg, 0]
        assert np.sign(knee_x - hip_x) == K.KNEE_SIGN[leg]  # front knees behind, hind in front


def test_home_stance_is_reachable_with_margin():
    for leg in K.LEGS:
        assert K.is_reachable(leg, K.HOME_FOOT_POSITIONS[leg], reach_margin=0.02, joint_margin=0.2)


def test_unreachable_targets_are_flagged():
    far = K.HIP_POSITIONS[0] + np.array([0.0, 0.0, -0.3])
    inside = K.HIP_POSITIONS[0] + np.array([0.0, 0.024, -0.01])
    above = K.HIP_POSITIONS[0] + np.array([0.0, 0.05, 0.12])  # needs a hip roll past 0.6 rad
    targets = np.stack([far, inside, above, K.HOME_FOOT_POSITIONS[0]])
    assert K.is_reachable(K.Leg.FL, targets).tolist() == [False, False, False, True]
    q = K.inverse_kinematics(K.Leg.FL, targets)
    assert np.isnan(q[:3]).all() and np.isfinite(q[3]).all()
    with pytest.raises(ValueError, match="unreachable"):
        K.inverse_kinematics(K.Leg.FL, far, strict=True)


def test_bad_arguments_raise():
    with pytest.raises(ValueError, match="leg"):
        K.forward_kinematics(7, np.zeros(3))
    with pytest.raises(ValueError, match="last axis"):
        K.inverse_kinematics(0, np.zeros(2))


def test_body_world_round_trip():
    pose = K.BodyPose(0.3, -0.1, 0.15, yaw=0.4, pitch=0.1, roll=-0.05)
    p = np.random.default_rng(0).normal(size=(5, 3))
    np.testing.assert_allclose(K.world_to_body(pose, K.body_to_world(pose, p)), p, atol=1e-12)


class _FlatBoard:
    """Minimal Board stand-in with the contract's fields."""

    def __init__(self, heights, resolution=0.01):
        self.heights = heights
        self.resolution = resolution
        self.width = heights.shape[1] * resolution


def test_leg_terrain_collision_flat_and_wall():
    h = np.zeros((100, 40))
    pose = K.BodyPose(0.5, 0.0)
    feet = K.home_foot_world(pose)
    flat = _FlatBoard(h)
    for leg in K.LEGS:
        assert not K.leg_terrain_collision(flat, pose, leg, feet[leg])
    # A 10 cm block under the FL thigh and knee (but not the foot) must be flagged.
    wall = h.copy()
    knee_x = K.body_to_world(pose, K.leg_joint_positions(0, K.inverse_kinematics(0, K.HOME_FOOT_POSITIONS[0])))[2, 0]
    ix = int(round(knee_x / 0.01))
    wall[ix - 1 : ix + 2, 20:] = 0.1
    assert K.leg_terrain_collision(_FlatBoard(wall), pose, K.Leg.FL, feet[0])
    assert not K.leg_terrain_collision(_FlatBoard(wall), pose, K.Leg.FR, feet[1])
    # Callable height source and vectorised feet
    assert not np.any(K.leg_terrain_collision(lambda x, y: 0.0 * x, pose, K.Leg.HL, np.stack([feet[2]] * 3)))


def test_fast_all_leg_ik_matches_per_leg_ik():
    rng = np.random.default_rng(0)
    for p in K.HOME_FOOT_POSITIONS + rng.normal(scale=0.04, size=(100, 4, 3)):
        fast = K.inverse_kinematics_all(p)
        ref = np.stack([K.inverse_kinematics(leg, p[leg]) for leg in K.LEGS])
        np.testing.assert_allclose(fast, ref, atol=1e-12, equal_nan=True)
