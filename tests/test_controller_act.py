"""``CrawlController.act()``: the control tick without its physics, for callers that step the
simulation themselves (the LittleDogJoints expert). One ``act()``, one control period of physics
and ``check_events()`` per period must reproduce ``tick()`` exactly, touchdowns included."""

import numpy as np
import pytest

import mujoco

from hal_envs.quadruped.littledog import CrawlController, GaitParams, LittleDogSim, nominal_footsteps
from hal_envs.quadruped.terrain import flat_board


def _trace_tick(board, steps, params, n_periods):
    sim = LittleDogSim(board)
    ctrl = CrawlController(sim, steps, params)
    trace = []
    while len(trace) < n_periods:
        t = sim.time
        ctrl.tick()
        if sim.time != t:  # a tick that ended in a touchdown stepped no physics
            trace.append((sim.time, sim.data.qpos.copy(), ctrl.footsteps_done, ctrl.events.slips))
    return trace


def _trace_act(board, steps, params, n_periods):
    sim = LittleDogSim(board)
    ctrl = CrawlController(sim, steps, params)
    trace = []
    for _ in range(n_periods):
        ctrl.act()
        mujoco.mj_step(sim.model, sim.data, params.control_decimation)
        ctrl.check_events()
        trace.append((sim.time, sim.data.qpos.copy(), ctrl.footsteps_done, ctrl.events.slips))
    return trace


@pytest.mark.parametrize("profile, n_steps, n_periods", [("fast", 10, 500), ("slow", 3, 500)])
def test_act_and_the_physics_reproduce_tick_bit_for_bit(profile, n_steps, n_periods):
    board = flat_board()
    params = GaitParams.profile(profile)
    steps = nominal_footsteps(board)[:n_steps]
    a = _trace_tick(board, steps, params, n_periods)
    b = _trace_act(board, steps, params, n_periods)
    assert a[-1][2] >= min(n_steps, 2)  # touchdowns happened within the compared periods
    for (ta, qa, fa, sa), (tb, qb, fb, sb) in zip(a, b):
        assert ta == tb and fa == fb and sa == sb
        np.testing.assert_array_equal(qa, qb)


def test_act_steps_no_physics():
    board = flat_board()
    sim = LittleDogSim(board)
    ctrl = CrawlController(sim, nominal_footsteps(board)[:4])
    qpos, t = sim.data.qpos.copy(), sim.time
    sim.data.ctrl[:] = np.nan
    ctrl.act()
    assert sim.time == t
    np.testing.assert_array_equal(sim.data.qpos, qpos)
    assert np.all(np.isfinite(sim.data.ctrl))  # the joint targets were written
