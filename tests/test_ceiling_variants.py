"""benchmarks/_ceiling_variants.py: the controller variants measured against the expert ceiling
(issue 11 point 5) run, and ``expert_ceiling.py --variant`` offers exactly them. What the merged
changes (``GaitParams.keep_feet_down``, ``placement_slack``, the 4 mm ``preload``,
``refine_edge_footholds``) do is tested with the gait, in tests/test_gait.py,
tests/test_littledog.py and tests/test_edge_footholds.py."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import dataclasses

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
