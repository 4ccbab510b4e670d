"""benchmarks/_ceiling_variants.py: the controller variants measured against the expert ceiling
(issue 11 point 5) run, and ``expert_ceiling.py --variant`` offers exactly them. What the merged
changes (``GaitParams.keep_feet_down``, ``placement_slack``, the 4 mm ``preload``,
``refine_edge_footholds``) do is tested with the gait, in tests/test_gait.py,
tests/test_littledog.py and tests/test_edge_footholds.py."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import dataclasses

import numpy as np

import pytest

from hal_envs.quadruped.littledog.controller import nominal_footsteps
from hal_envs.quadruped.littledog.model import LittleDogSim
from hal_envs.quadruped.littledog.rollout import run_plan
from hal_envs.quadruped.robot import GaitParams
from hal_envs.quadruped.terrain import flat_board

from _scripts import load_script

V = load_script("benchmarks", "_ceiling_variants")
CEILING = load_script("benchmarks", "expert_ceiling")


def test_the_script_offers_exactly_the_variants_there_are():
    assert CEILING.VARIANT_NAMES == tuple(V.VARIANTS)


@pytest.mark.parametrize("make, field, before", [("FeetNotKeptDown", "keep_feet_down", False),
                                                ("PlacementFromBodyPoint", "placement_slack", False),
                                                ("Preload2mm", "preload", 0.002),
                                                ("FootholdsAsPlanned", "refine_edge_footholds", False)])
def test_a_gait_before_is_the_gait_with_its_one_field_as_it_was(make, field, before):
    sim = LittleDogSim(flat_board())
    sim.reset()
    ctrl = getattr(V, make)(sim)
    assert getattr(ctrl.params, field) == before != getattr(GaitParams(), field)
    assert ctrl.params == dataclasses.replace(GaitParams(), **{field: before})  # the rest of the default gait


@pytest.mark.parametrize("name", sorted(V.VARIANTS))
def test_each_variant_walks_the_flat_nominal_crawl_to_the_goal(name):
    board = flat_board()
    plan = nominal_footsteps(board)
    with V.controller_variant(name):
        r = run_plan(board, plan)
    assert r.success and r.falls == 0


def test_recording_leg_contacts_leaves_the_crossing_as_it_is():
    """``--contacts`` watches, it does not steer: the same crossing with and without the log, and the
    log holds (time, a thigh or shank geom, swing leg) rows in time order."""
    from hal_envs.quadruped.boards import get_board
    from hal_envs.quadruped.expert import expert_crossing

    board = get_board("procedural-3112-1.0")  # a development board whose crossing touches a log with a shank
    plan = expert_crossing(board)
    plain = run_plan(board, plan)
    log: list = []
    with V.controller_variant("default", log):
        watched = run_plan(board, plan)
    assert (watched.success, watched.crossing_time, watched.slips, watched.footsteps_done) == \
        (plain.success, plain.crossing_time, plain.slips, plain.footsteps_done)
    sim = LittleDogSim(board)
    assert log and all(g in sim.idx.leg_geoms and -1 <= sw < 4 for _, g, sw in log)
    assert [t for t, _, _ in log] == sorted(t for t, _, _ in log)


@pytest.mark.parametrize("roll, pitch, solved_roll", [(0.05, 0.04, 0.05), (-0.3, -0.02, -0.1)])
def test_attitude_feedback_solves_the_legs_for_the_measured_tilt(roll, pitch, solved_roll):
    """Known answer: with the trunk tilted by (roll, pitch), the variant at gain 1 returns the joint
    angles that put each foot on its world target from the pose with that tilt (the roll bounded
    at 0.1 rad), i.e. kinematics' own IK of R^T (foot - trunk) for that pose; level, it returns
    the default gait's targets."""
    import mujoco

    from hal_envs.quadruped import kinematics as K

    sim = LittleDogSim(flat_board())
    sim.reset()
    level = V.AttitudeFeedback(sim).joint_targets().copy()
    from hal_envs.quadruped.littledog.controller import CrawlController

    assert np.array_equal(level, CrawlController(sim).joint_targets())
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, K.BodyPose(0.0, 0.0, 0.0, pitch=pitch, roll=roll).rotation().ravel())
    sim.data.qpos[3:7] = quat
    mujoco.mj_forward(sim.model, sim.data)
    ctrl = V.AttitudeFeedback(sim)
    x, y, z, body_pitch, yaw = ctrl.body
    got = ctrl.joint_targets().copy()
    pose = K.BodyPose(x, y, z, yaw=yaw, pitch=body_pitch + pitch, roll=solved_roll)
    body = (ctrl.feet - pose.position) @ pose.rotation()
    want = np.array([K.inverse_kinematics(leg, body[leg]) for leg in range(4)]).ravel()
    assert np.allclose(got, want, atol=1e-9)
    assert not np.allclose(got, level, atol=1e-3)


def test_gait_overrides_are_typed_by_the_field_and_refused_by_name():
    assert CEILING.gait_overrides(["shift_accel=2", "control_decimation=4", "overlap=False"]) == \
        {"shift_accel": 2.0, "control_decimation": 4, "overlap": False}
    for bad, says in (("nope=1", "nope=1"), ("shift_accel", "FIELD=VALUE"), ("swing_accel=fast", "swing_accel"),
                      ("overlap=maybe", "bool"), ("shift_accel=-1", "shift_accel must be > 0")):
        with pytest.raises(ValueError, match=says):
            CEILING.gait_overrides([bad])


def test_a_gait_override_reaches_the_crossing(monkeypatch):
    """``--gait`` walks the same plan with the changed gait: half the swing speed, a slower crossing,
    and the row records the override."""
    from pathlib import Path

    monkeypatch.syspath_prepend(str(Path(CEILING.__file__).parent))  # as `python benchmarks/...` runs it
    plain = CEILING.run_board((2000, 0.75, False, "expert", 0.0, "default", False, {}))
    slower = CEILING.run_board((2000, 0.75, False, "expert", 0.0, "default", False, {"swing_speed": 0.6}))
    assert plain["success"] and slower["success"] and "gait" not in plain
    assert slower["gait"] == {"swing_speed": 0.6} and slower["crossing_time"] > plain["crossing_time"]
