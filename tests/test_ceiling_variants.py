"""benchmarks/_ceiling_variants.py: the controller variants measured against the expert ceiling
(issue 11 point 5) and not merged do what their docstrings say, so the findings recorded for
them (``expert_ceiling.py --variant``) measure those changes and nothing else."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco
import numpy as np
import pytest

from hal_envs.quadruped import kinematics as K
from hal_envs.quadruped.littledog.controller import CrawlController, Footstep, nominal_footsteps
from hal_envs.quadruped.littledog.model import LittleDogSim
from hal_envs.quadruped.littledog.rollout import run_plan
from hal_envs.quadruped.terrain import flat_board

from _scripts import load_script

V = load_script("benchmarks", "_ceiling_variants")
CEILING = load_script("benchmarks", "expert_ceiling")


def test_the_script_offers_exactly_the_variants_there_are():
    assert CEILING.VARIANT_NAMES == tuple(V.VARIANTS)


def _standing_with_a_foot_in_the_air(cls, leg: int = 2):
    """A controller of ``cls`` standing on the flat board after 0.5 s, then the knee of ``leg``
    bent so that its foot hangs over 1 cm above the ground (the measured state a resync reads)."""
    board = flat_board()
    sim = LittleDogSim(board)
    sim.reset()
    ctrl = cls(sim)
    while sim.time < 0.5:
        ctrl.tick()
    q = sim.data.qpos
    knee = int(sim.idx.joint_qpos[3 * leg + 2])
    z0 = float(sim.data.geom_xpos[sim.idx.foot_geoms[leg], 2])
    for dq in (0.4, -0.4):
        q[knee] += dq
        mujoco.mj_forward(sim.model, sim.data)
        if sim.data.geom_xpos[sim.idx.foot_geoms[leg], 2] > z0 + 0.01:
            break
        q[knee] -= dq
    meas = sim.data.geom_xpos[sim.idx.foot_geoms].copy()
    assert meas[leg, 2] > z0 + 0.01
    return ctrl, meas


@pytest.mark.parametrize("cls", [CrawlController, V.GroundedResync])
def test_only_the_grounded_resync_keeps_an_airborne_foots_target(cls):
    ctrl, meas = _standing_with_a_foot_in_the_air(cls, leg=2)
    before = ctrl.feet.copy()
    ctrl.push([Footstep(0, float(before[0, 0]) + 0.02, float(before[0, 1]), 0.0)])  # the resync runs here
    if cls is CrawlController:  # the default gait adopts where the foot is, in the air
        np.testing.assert_allclose(ctrl.feet[2, 2], meas[2, 2] - ctrl.params.preload)
    else:  # the variant keeps its target on the ground, and resyncs the feet that are down
        np.testing.assert_array_equal(ctrl.feet[2], before[2])
        np.testing.assert_allclose(ctrl.feet[1, :2], meas[1, :2])
    assert ctrl.params.resync_stance  # the switch is back after the footstep began


def test_reground_lowers_a_hanging_unloaded_stance_foot_at_its_speed():
    ctrl, meas = _standing_with_a_foot_in_the_air(V.Reground, leg=3)
    z = float(ctrl.feet[3, 2])
    ctrl.sim.data.sensordata[ctrl.sim.idx.touch_adr[3]] = 0.0
    ctrl.check_events()
    assert ctrl.feet[3, 2] == pytest.approx(z - V.REGROUND_SPEED * ctrl._dt)
    ground = float(K.terrain_height(ctrl.sim.board, meas[3, 0], meas[3, 1])) + K.FOOT_RADIUS
    assert ctrl.feet[3, 2] > ground - ctrl.params.preload - 0.01  # not below its floor


@pytest.mark.parametrize("name", sorted(V.VARIANTS))
def test_each_variant_walks_the_flat_nominal_crawl_to_the_goal(name):
    board = flat_board()
    plan = nominal_footsteps(board)
    with V.controller_variant(name):
        r = run_plan(board, plan)
    assert r.success and r.falls == 0
