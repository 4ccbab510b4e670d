"""hal/LittleDogCrossing-v0 is the HAL task (issue 11, point 1) and its boards can be crossed (point 2).

- The crossing env and hal/Footstep-v0 take their candidates and mask from one FootstepProblem
  (planner.footstep_problem): after the same actions, the same candidates (index i is the same
  foothold), the same mask and the same features.
- A plan_crossing result stepped through the env as CrossingPlan.actions is the crossing
  run_plan gives: the same footholds, touchdowns, outcome and crossing time (the controller
  starts the next footstep at the touchdown's instant whether it was queued or pushed then).
- Every planned crossing of the flat board passes the goal line: boards run on a body length
  past it and body paths end half a gait cycle past it.
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym
import numpy as np
import pytest

import hal_envs  # noqa: F401  (registers the ids)
from hal_envs.quadruped.bodypath import GOAL_OVERSHOOT
from hal_envs.quadruped.boards import get_board
from hal_envs.quadruped.expert import expert_crossing
from hal_envs.quadruped.features import DEFAULT_WEIGHTS, N_FEATURES
from hal_envs.quadruped.footstep import HOME_CANDIDATE, N_CANDIDATES
from hal_envs.quadruped.planner import footstep_problem, plan_crossing
from hal_envs.quadruped.littledog import run_plan
from hal_envs.quadruped.terrain import flat_board

OBS_HIGH = 100.0  # hal/Footstep-v0 clips its feature block here


def _walk(env, actions):
    """Step actions until the episode ends; the infos of every step."""
    infos = []
    for a in actions:
        _, _, term, trunc, info = env.step(int(a))
        infos.append(info)
        if term or trunc:
            break
    return infos


def test_crossing_and_footstep_envs_share_candidates_mask_and_features():
    """Same actions, same candidates: random feasible footholds within 3 cm of home (so that the
    robot keeps walking) on the training board, 16 steps."""
    from hal_envs.quadruped.footstep import CANDIDATE_OFFSETS

    w = np.asarray(DEFAULT_WEIGHTS)
    near = np.linalg.norm(CANDIDATE_OFFSETS, axis=1) <= 0.03
    cross = gym.make("hal/LittleDogCrossing-v0", board="training", weights=w).unwrapped
    feet = gym.make("hal/Footstep-v0", board="training", weights=w).unwrapped
    _, ic = cross.reset()
    obs_f, if_ = feet.reset()
    assert cross.problem is feet.problem  # one FootstepProblem, from planner.footstep_problem
    rng = np.random.default_rng(11)
    for k in range(16):
        np.testing.assert_array_equal(ic["candidate_positions"], if_["candidate_positions"])
        np.testing.assert_array_equal(ic["action_mask"], if_["action_mask"])
        np.testing.assert_array_equal(ic["feet"], if_["feet"])
        assert ic["leg"] == if_["leg"] and ic["step"] == if_["step"] == k
        phi = np.where(ic["action_mask"][:, None] > 0, ic["candidate_features"], 0.0)
        np.testing.assert_array_equal(np.minimum(phi, OBS_HIGH).astype(np.float32).ravel(), obs_f[: N_CANDIDATES * N_FEATURES])
        a = int(rng.choice(np.flatnonzero((ic["action_mask"] > 0) & near)))
        _, _, tc, trc, ic = cross.step(a)
        obs_f, r_f, tf, _, if_ = feet.step(a)
        # the chosen foothold and its features are the same in both; the Footstep reward is w . phi
        np.testing.assert_array_equal(ic["foothold"], if_["foothold"])
        np.testing.assert_array_equal(ic["features"], if_["features"])
        assert ic["reward_weights"] == pytest.approx(r_f)
        if tc or trc:
            break
    assert k >= 8, "the crossing ended before the comparison said much"


def test_info_keys_are_the_same_at_reset_and_step():
    env = gym.make("hal/LittleDogCrossing-v0", board="flat").unwrapped
    _, at_reset = env.reset()
    assert at_reset["features"] is None and at_reset["foothold"] is None
    _, _, _, _, at_step = env.step(HOME_CANDIDATE)
    assert set(at_reset) == set(at_step)
    assert at_step["features"].shape == (N_FEATURES,) and at_step["candidate_features"].shape == (N_CANDIDATES, N_FEATURES)
    for key in set(at_reset):
        assert f"``{key}``" in type(env).__doc__, f"info key {key!r} is not documented"


def test_learned_reward_wrapper_trains_on_the_env_features():
    from hal_learn.rewards import LearnedRewardWrapper, LinearReward, info_features
    from hal_envs.quadruped.features import FOOTSTEP_FEATURE_NAMES

    w = np.linspace(-1.0, 0.0, N_FEATURES)
    env = LearnedRewardWrapper(gym.make("hal/LittleDogCrossing-v0", board="flat", weights=w),
                               LinearReward(w, FOOTSTEP_FEATURE_NAMES), features=info_features())
    env.reset()
    _, r, _, _, info = env.step(HOME_CANDIDATE)
    assert r == pytest.approx(float(w @ info["features"])) == pytest.approx(info["reward_weights"])
    assert "true_reward" in info


@pytest.mark.parametrize("board,expect_success", [("flat", True), ("testing", None)])
def test_env_and_run_plan_give_the_same_crossing(board, expect_success):
    """plan_crossing's actions through the env = run_plan of the same plan: same footholds,
    touchdowns, outcome, crossing (or fall) time, slips and final state."""
    b = get_board(board)
    plan = plan_crossing(b, DEFAULT_WEIGHTS)
    ref = run_plan(b, plan)
    env = gym.make("hal/LittleDogCrossing-v0", board=b, weights=DEFAULT_WEIGHTS).unwrapped
    _, info0 = env.reset()
    assert env.problem is plan.problem
    infos = _walk(env, plan.actions)
    walked = np.array([i["foothold"] for i in infos])
    np.testing.assert_array_equal(walked, plan.footstep_plan.footholds[: len(walked)])
    last = infos[-1]
    assert last["success"] == ref.success
    if ref.success:
        assert last["crossing_time"] == ref.crossing_time
    assert last["falls"] == ref.falls and last["fall_reason"] == ref.fall_reason
    assert last["slips"] == ref.slips and last["missed_touchdowns"] == ref.missed_touchdowns
    assert last["footsteps"] == ref.footsteps_done and last["sim_time"] == ref.sim_time
    if expect_success is not None:
        assert ref.success == expect_success


def _flat_plans():
    b = flat_board()
    yield "default weights", plan_crossing(b, DEFAULT_WEIGHTS)
    yield "expert", expert_crossing(b)
    yield "w = -1", plan_crossing(b, -np.ones(N_FEATURES))


@pytest.mark.parametrize("name", ["default weights", "expert", "w = -1"])
def test_every_planned_crossing_of_the_flat_board_passes_the_goal_line(name):
    """Walked to its end without a fall, a plan passes the goal line (no more '0.4 cm short')."""
    plan = dict(_flat_plans())[name]
    b = flat_board()
    assert plan.body_path[-1, 0] >= b.goal_x + GOAL_OVERSHOOT - 1e-9
    env = gym.make("hal/LittleDogCrossing-v0", board=b, body_path=plan.body_path).unwrapped
    env.reset()
    infos = _walk(env, plan.actions)
    last = infos[-1]
    assert last["falls"] == 0 and last["success"], (name, last["fall_reason"], env.sim.data.qpos[0], b.goal_x)
    # the crossing ended at the line, before the plan ran out
    assert len(infos) <= plan.n_steps


def test_reset_options_swap_board_and_body_path_and_refuse_bad_paths():
    env = gym.make("hal/LittleDogCrossing-v0", board="flat").unwrapped
    env.reset()
    k_flat = env.problem.n_steps
    testing = get_board("testing")
    plan = plan_crossing(testing, DEFAULT_WEIGHTS)
    _, info = env.reset(options={"board": testing})
    assert env.problem is footstep_problem(testing, DEFAULT_WEIGHTS) and env.board is testing
    _, info = env.reset(options={"body_path": plan.body_path})
    assert env.problem is plan.problem
    with pytest.raises(ValueError, match="body path"):
        env.reset(options={"body_path": np.zeros((1, 2))})
    with pytest.raises(ValueError, match="leaves the board"):
        env.reset(options={"body_path": np.array([[0.1, 0.0], [5.0, 0.0]])})
    with pytest.raises(ValueError, match="weights"):
        gym.make("hal/LittleDogCrossing-v0", board="flat", weights=np.zeros(3))
    env.reset(options={"board": "flat"})  # the body path of another board is dropped
    assert env.problem.n_steps == k_flat


@pytest.mark.parametrize("how", ["deepcopy", "pickle"])
def test_a_copied_crossing_env_walks_on_as_its_original_and_apart_from_it(how):
    """A copy made mid-episode (``copy.deepcopy``, or a pickle round trip, as search-based agents
    and process pools make them) continues the same crossing as the original, and stepping one
    leaves the other alone: the controller's views of its state array and of the MjData buffers
    belong to the copy, not to the env it was copied from."""
    import copy
    import pickle

    def first_feasible(info):
        return int(np.flatnonzero(info["action_mask"])[0])

    def last_feasible(info):
        return int(np.flatnonzero(info["action_mask"])[-1])

    env = gym.make("hal/LittleDogCrossing-v0", board="training")
    _, info = env.reset(seed=3)
    for _ in range(4):
        _, _, _, _, info = env.step(first_feasible(info))
    clone = copy.deepcopy(env) if how == "deepcopy" else pickle.loads(pickle.dumps(env))
    stray = copy.deepcopy(env) if how == "deepcopy" else pickle.loads(pickle.dumps(env))
    info_s = dict(info)
    for _ in range(3):  # another branch, from the same point: must not move the others
        _, _, _, _, info_s = stray.step(last_feasible(info_s))
    ref = gym.make("hal/LittleDogCrossing-v0", board="training")
    _, info_r = ref.reset(seed=3)
    for _ in range(4):
        _, _, _, _, info_r = ref.step(first_feasible(info_r))
    info_c = dict(info)
    for _ in range(6):
        out = env.step(first_feasible(info))
        out_c = clone.step(first_feasible(info_c))
        out_r = ref.step(first_feasible(info_r))
        info, info_c, info_r = out[4], out_c[4], out_r[4]
        for o in (out_c, out_r):
            np.testing.assert_array_equal(o[0], out[0])
            assert o[1:4] == out[1:4]
        np.testing.assert_array_equal(env.unwrapped.sim.data.qpos, clone.unwrapped.sim.data.qpos)
        np.testing.assert_array_equal(env.unwrapped.sim.data.qpos, ref.unwrapped.sim.data.qpos)
    assert not np.array_equal(stray.unwrapped.sim.data.qpos, env.unwrapped.sim.data.qpos)
