"""Stepping down an 8 cm block (issue 11 point 5): what the planner and the controller do.

The real LittleDog steps down 8 cm blocks. The expert's plan down a clean 8 cm block walks to
the goal with both front feet on the lower level (the known answer pinned below, for two block
lengths). What the stance model still gets wrong is pinned as a strict xfail: with the trunk
held at most ``GaitModel.max_drop`` (0.15 m) above the lowest foot, a front foot going down the
step pulls the trunk down onto the three feet still on it (8 cm under the trunk centre), and a
foot left behind its hip, the short stance a step's lip leaves, falls out of reach: every
foothold below the step is masked and only the lip stays (development boards 3115 step 31 and
3138 step 63, where the foot then slid off the lip). max_drop = 0.17 makes 4 of the 30 feasible
but did not raise the expert's crossings on development boards and made the training board's
LittleDogJoints crossing fall, so it is not the model; a trunk allowed to rise 1-3 cm towards the
mean foot height makes 11 of the 30 feasible but crossed 69 of 100 development boards against
71, within what a 1 mm shift of the start changes (9 of 100; expert_ceiling.py --start-y-mm).
See benchmarks/expert_ceiling.py and the ceiling report of issue 11.
"""

from __future__ import annotations

import numpy as np
import pytest

from hal_envs.quadruped import _reference as ref
from hal_envs.quadruped import footstep as fs
from hal_envs.quadruped.terrain import BASE_HEIGHT, compose, flat_board, step

STEP = 0.08  # m, the block height LittleDog steps down
PATH_Y = -0.25
# A short stance on the step (offsets from the trunk pose, m), as the lip leaves it: the front
# feet 6 cm behind their hips, the hind feet 5 cm ahead of theirs (board 3115, step 31).
STANCE = np.array([[0.038, 0.098], [0.048, -0.068], [-0.045, 0.108], [-0.073, -0.056]])
LIP_AHEAD = 0.09  # m from the trunk pose to the step's lip


def _problem_at_lip():
    """A straight body path along y = PATH_Y, a step whose lip lies LIP_AHEAD ahead of the pose
    of a front-left footstep k, the short stance on the step, and candidates below it."""
    path = np.column_stack([np.linspace(0.15, 2.6, 50), np.full(50, PATH_Y)])
    flat = fs.make_problem(flat_board(), path)
    ks = [k for k in range(flat.n_steps) if flat.leg(k) == 0 and 0.9 < flat.poses[k, 0] < 1.1]
    k = ks[0]
    x0, y0 = flat.poses[k, :2]
    lip = float(x0 + LIP_AHEAD)
    board = compose("step-down-8cm", [step(0.4, lip, STEP)])
    problem = fs.make_problem(board, path)
    assert np.allclose(problem.poses[:, :2], flat.poses[:, :2])  # the same trunk poses
    feet = np.column_stack([STANCE + [x0, y0], np.full(4, BASE_HEIGHT + STEP)])
    # Footholds on the lower level 3-8 cm past the lip, on the front-left foot's side.
    gx, gy = np.meshgrid(lip + np.arange(0.03, 0.081, 0.01), y0 + np.arange(0.06, 0.141, 0.02), indexing="ij")
    cand = np.column_stack([gx.ravel(), gy.ravel(), np.full(gx.size, BASE_HEIGHT)])
    return problem, k, feet, cand


@pytest.mark.xfail(strict=True, reason="known limit of GaitModel (max_drop 0.15): from the short stance a step's lip "
                   "leaves, no foothold below an 8 cm step is feasible (0 of 30; 4 of 30 at max_drop 0.17)")
def test_front_leg_reaches_below_an_8cm_step_from_the_lip():
    problem, k, feet, cand = _problem_at_lip()
    assert np.allclose(fs.foot_ground(problem.board, cand[:, 0], cand[:, 1]), BASE_HEIGHT)
    assert np.allclose(fs.foot_ground(problem.board, feet[:, 0], feet[:, 1]), BASE_HEIGHT + STEP)
    ok = fs.stance_feasibility(problem, k, feet[None], cand)[0]
    # The numba kernel and the numpy reference agree on every one of them (this part holds).
    assert np.array_equal(ok, ref.stance_feasibility_reference(problem, k, feet[None], cand)[0])
    # Measured: 0 of these 30 at GAIT.max_drop = 0.15 (the front-right foot, 6 cm behind its hip
    # and 8 cm under the trunk, is out of reach); at 0.17 the four nearest the lip (3-4 cm past
    # it; further out the leg itself is too short).
    assert ok.any(), ok.reshape(6, 5)


@pytest.mark.parametrize("lip", [1.2, 1.5])
def test_controller_walks_the_expert_down_an_8cm_step(lip):
    """The expert's crossing of a board with an 8 cm block (up at 0.5 m, down at ``lip``) walks
    to the goal line, every foot ends on the lower level, and no stance the plan took is below
    the planner's stability margin."""
    from hal_envs.quadruped.expert import expert_crossing
    from hal_envs.quadruped.littledog.rollout import run_plan

    board = compose("step-down-8cm", [step(0.5, lip, STEP)])
    plan = expert_crossing(board)
    fp = plan.footstep_plan
    down = [k for k in range(len(fp.legs)) if fp.legs[k] in (0, 1) and fp.stances[k][fp.legs[k], 2] > BASE_HEIGHT + STEP / 2
            and fp.footholds[k, 2] < BASE_HEIGHT + 0.005]
    assert len(down) >= 2  # both front feet step down the block
    r = run_plan(board, plan)
    assert r.success and r.falls == 0, r
