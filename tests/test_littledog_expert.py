"""LittleDog executing the planning module's plans (needs hal_envs.quadruped.expert/planner)."""

import math

import pytest

expert = pytest.importorskip("hal_envs.quadruped.expert")
terrain = pytest.importorskip("hal_envs.quadruped.terrain")

from hal_envs.quadruped.littledog import as_footsteps, run_plan  # noqa: E402


@pytest.fixture(scope="module")
def training_plan():
    board = terrain.training_board()
    return board, expert.expert_crossing(board)


def test_plan_objects_carry_their_body_poses(training_plan):
    board, plan = training_plan
    steps = as_footsteps(plan, board)
    assert len(steps) == plan.n_steps
    assert all(math.isfinite(s.body_x) and math.isfinite(s.body_y) for s in steps)
    assert (steps[0].leg, steps[0].x) == (plan.footsteps[0][0], plan.footsteps[0][1])


def test_expert_footsteps_cross_the_training_board(training_plan):
    board, plan = training_plan
    result = run_plan(board, plan)
    assert result.success, result
    assert result.falls == 0 and result.footsteps_done >= plan.n_steps - 4
    assert board.goal_x > board.start_x + 2.0
