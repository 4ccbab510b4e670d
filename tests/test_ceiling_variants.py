"""benchmarks/_ceiling_variants.py: the controller variants measured against the expert ceiling
(issue 11 point 5) run, and ``expert_ceiling.py --variant`` offers exactly them. What the merged
variant (``GaitParams.keep_feet_down``) does is tested with the gait, in tests/test_gait.py."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import pytest

from hal_envs.quadruped.littledog.controller import nominal_footsteps
from hal_envs.quadruped.littledog.model import LittleDogSim
from hal_envs.quadruped.littledog.rollout import run_plan
from hal_envs.quadruped.terrain import flat_board

from _scripts import load_script

V = load_script("benchmarks", "_ceiling_variants")
CEILING = load_script("benchmarks", "expert_ceiling")


def test_the_script_offers_exactly_the_variants_there_are():
    assert CEILING.VARIANT_NAMES == tuple(V.VARIANTS)


def test_feet_not_kept_down_is_the_gait_with_the_switch_off():
    sim = LittleDogSim(flat_board())
    sim.reset()
    ctrl = V.FeetNotKeptDown(sim)
    assert not ctrl.params.keep_feet_down
    assert ctrl.params.resync_stance and ctrl.params.overlap  # the rest of the default gait


@pytest.mark.parametrize("name", sorted(V.VARIANTS))
def test_each_variant_walks_the_flat_nominal_crawl_to_the_goal(name):
    board = flat_board()
    plan = nominal_footsteps(board)
    with V.controller_variant(name):
        r = run_plan(board, plan)
    assert r.success and r.falls == 0
