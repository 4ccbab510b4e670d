"""LittleDog executing the planning module's plans (the expert's and the planner's)."""

import math

import pytest

from hal_envs.quadruped import expert, terrain
from hal_envs.quadruped.littledog import as_footsteps, run_plan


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


# --- physically sound crossings: the planners' feasibility model agrees with the controller ---

import numpy as np  # noqa: E402

from hal_envs.quadruped import kinematics as K  # noqa: E402
from hal_envs.quadruped.footstep import STANCE_MARGIN, candidate_features, swing_ground  # noqa: E402
from hal_envs.quadruped.littledog.controller import BODY_HEIGHT_OFFSETS, GaitParams, choose_body_xy  # noqa: E402
from hal_envs.quadruped.robot import GAIT  # noqa: E402
from hal_envs.quadruped.planner import plan_crossing  # noqa: E402

# The controller searches trunk positions on a 1.5 cm grid: it may find up to about a grid
# half-diagonal less margin than the planner's witness position.
GRID_SLACK = 0.011


@pytest.fixture(scope="module")
def plans():
    out = {}
    for name, board in (("training", terrain.training_board()), ("testing", terrain.testing_board())):
        out[name, "expert"] = (board, expert.expert_crossing(board))
        out[name, "default"] = (board, plan_crossing(board))
    return out


def _controller_pose(feet: np.ndarray) -> tuple[float, float]:
    """Trunk height and pitch the controller commands over foot centres (4, 3), written out
    from the gait model's documented rule (not through its methods)."""
    front, hind = feet[:2].mean(axis=0), feet[2:].mean(axis=0)
    dx = max(float(np.linalg.norm(front[:2] - hind[:2])), 1e-3)
    pitch = float(np.clip(-GAIT.pitch_gain * np.arctan2(front[2] - hind[2], dx), -GAIT.max_pitch, GAIT.max_pitch))
    z = min(float(feet[:, 2].mean()) + GAIT.body_height, float(feet[:, 2].min()) + GAIT.max_drop)
    return z, pitch


@pytest.mark.parametrize("board_name", ["training", "testing"])
@pytest.mark.parametrize("who", ["expert", "default"])
def test_every_planned_stance_admits_a_stable_reachable_trunk(plans, board_name, who):
    """Static check, no physics: for every planned footstep the controller's own trunk search
    (choose_body_xy, at its trunk heights) finds a position inside the support triangle of the
    three stance feet, with all of them and the new foothold in reach."""
    board, plan = plans[board_name, who]
    fp, params = plan.footstep_plan, GaitParams()
    assert not fp.stuck.any(), f"{who} got stuck at steps {np.flatnonzero(fp.stuck)}"
    bad = []
    for k in range(plan.n_steps):
        leg = int(fp.legs[k])
        feet = fp.stances[k] + np.array([0.0, 0.0, K.FOOT_RADIUS])
        target = fp.footholds[k] + np.array([0.0, 0.0, K.FOOT_RADIUS])
        after = feet.copy()
        after[leg] = target
        z0, pitch = _controller_pose(after)
        stance = [l for l in range(4) if l != leg]
        tri = feet[stance, :2]
        check = np.array([[l, *feet[l]] for l in stance] + [[leg, *target]])
        # raised where the swing must clear an obstacle, as the controller does
        top = float(swing_ground(board, fp.stances[k][leg], fp.footholds[k])) + K.FOOT_RADIUS + GAIT.min_swing_clearance
        z_need = max(feet[leg, 2], target[2], top) - GAIT.max_leg_lift
        best = -np.inf
        for dz in BODY_HEIGHT_OFFSETS:
            xy, ok = choose_body_xy(tri, plan.poses[k, :2], check, max(z0 + dz, z_need), pitch, 0.0, params.stability_margin)
            if ok:
                best = max(best, min(float(STANCE_MARGIN), _margin(tri, xy)))
        if best < STANCE_MARGIN - GRID_SLACK:
            bad.append((k, round(best, 4)))
    assert not bad, f"steps without a stable reachable trunk position: {bad}"


def _margin(tri: np.ndarray, p: np.ndarray) -> float:
    out = np.inf
    for i, j, l in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):
        e = tri[j] - tri[i]
        n = np.array([-e[1], e[0]]) / np.linalg.norm(e)
        if np.dot(tri[l] - tri[i], n) < 0:
            n = -n
        out = min(out, float(np.dot(p - tri[i], n)))
    return out


@pytest.mark.parametrize("who", ["expert", "default"])
def test_planned_footholds_pass_the_stance_dependent_mask(plans, who):
    board, plan = plans["testing", who]
    fp = plan.footstep_plan
    for k in range(plan.n_steps):
        _, _, mask = candidate_features(plan.problem, fp.stances[k], k)
        assert mask[fp.actions[k]] == 1, k


def test_expert_footsteps_cross_the_testing_board(plans):
    board, plan = plans["testing", "expert"]
    result = run_plan(board, plan)
    assert result.success, result
    assert result.falls == 0 and result.footsteps_done >= plan.n_steps - 4


def test_testing_difficulty_boards_are_comparable_to_the_testing_board():
    # Their tallest barriers are the testing board's log (7 cm above the base), not more.
    b = terrain.procedural_board(0, terrain.TESTING_DIFFICULTY)
    assert 0.01 + 0.08 * terrain.TESTING_DIFFICULTY == pytest.approx(0.07)
    assert float(np.max(b.heights)) <= 0.03 + 0.07 + 1e-9
