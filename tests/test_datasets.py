"""Minari datasets (issue 15, point 4): every env with an expert exports its episodes and the
advice to Minari and loads them back; HAL refit on the loaded advice learns the same weights as
on the advice exported; any rollout becomes a PathDemo."""

from __future__ import annotations

import json
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest

import hal_envs  # noqa: F401
from hal_learn import HAL, GreedyAdvice, PathDemo
from hal_learn import datasets as D
from hal_learn.experiments import gridworld as g2
from hal_learn.experiments import quadruped as q

pytest.importorskip("minari")
pytestmark = pytest.mark.filterwarnings("ignore::UserWarning")  # Minari's own notes on optional metadata

GRID = {"rooms_per_side": 3, "room_size": 5}


def _same_advice(a, b):
    assert [type(x) for x in a] == [type(x) for x in b]
    for x, y in zip(a, b):
        if isinstance(x, PathDemo):
            assert (x.domain, x.name, x.low_level_steps) == (y.domain, y.name, y.low_level_steps)
            np.testing.assert_array_equal(x.path, y.path)
            assert D.mdp_digest(x.mdp) == D.mdp_digest(y.mdp)
        else:
            assert x.to_json() == y.to_json()


def test_gridworld_round_trip_refits_hal_to_the_same_weights(tmp_path):
    ds = D.export_expert("hal/MultiRoomGrid-v0", root=tmp_path, n_mdps=2, **GRID)
    back = D.load_dataset("hal/MultiRoomGrid/expert-v0", root=tmp_path)
    assert back.total_episodes == 2
    loaded = D.load_advice(back)
    # the advice is Figure 2's own for those training MDPs (room path + as many greedy choices)
    fig2 = []
    for k in range(2):
        demo, greedy = g2._hal_data(0, 0, k, "optimal", grid=(3, 5))
        fig2 += [demo, *greedy]
    _same_advice(loaded, fig2)
    w_exported = HAL().fit(fig2).w
    w_loaded = HAL().fit(loaded).w
    np.testing.assert_array_equal(w_loaded, w_exported)
    assert np.abs(w_loaded).max() > 0  # a real fit, not the zero vector
    # the episodes are the expert's optimal paths, replayable in the recovered env
    env = back.recover_environment()
    for ep, mdp_seed in zip(back.iterate_episodes(), g2.training_mdp_seeds(0, 0, 2)):
        obs, _ = env.reset(options={"mdp_seed": mdp_seed})
        assert obs == ep.observations[0]
        for a, o, r in zip(ep.actions, ep.observations[1:], ep.rewards):
            o2, r2, term, _, _ = env.step(int(a))
            assert o2 == o and r2 == pytest.approx(r)
        assert term and ep.terminations[-1]
        demo = D.path_demo_from_episode(ep, env, domain=g2.CELL_DOMAIN)
        ex = g2._expert(mdp_seed, g2.reward_seed(0, 0), (3, 5))
        np.testing.assert_array_equal(demo.path, ex.trajectory)
    assert ds.total_steps == sum(len(ep.actions) for ep in back.iterate_episodes())


def test_room_level_export():
    import tempfile

    with tempfile.TemporaryDirectory() as root:
        ds = D.export_expert("hal/RoomGrid-v0", root=root, n_mdps=1, **GRID)
        ep = next(ds.iterate_episodes())
        ex = g2._expert(g2.training_mdp_seeds(0, 0, 1)[0], g2.reward_seed(0, 0), (3, 5))
        np.testing.assert_array_equal(ep.observations, ex.optimal_room_path)


def test_quadruped_round_trip_is_the_shipped_advice(tmp_path):
    D.export_expert("hal/BodyPath-v0", root=tmp_path)
    ds = D.load_dataset("hal/BodyPath/expert-v0", root=tmp_path)
    loaded = D.load_advice(ds)
    shipped = q.load_training_data()
    _same_advice(loaded, [shipped.body_demo, *shipped.corrections])
    # HAL (Table 1's condition) refit on the loaded advice: the same weights
    demo, corrections = loaded[0], loaded[1:]
    mode, margin = q.CONDITIONS["hal"]
    w_loaded = HAL(mode=mode, margin=margin).fit([demo], corrections).w
    w_shipped, _ = q.learn_condition("hal", shipped)
    np.testing.assert_array_equal(w_loaded, w_shipped)
    # the episode walks the expert's body path
    from hal_envs.quadruped.boards import get_board
    from hal_envs.quadruped.expert import expert_body_path

    ep = next(ds.iterate_episodes())
    np.testing.assert_array_equal(ep.observations, expert_body_path(get_board("training")))


def test_footstep_and_crossing_exports_are_the_experts_crossing(tmp_path):
    from hal_envs.quadruped.boards import get_board
    from hal_envs.quadruped.expert import expert_crossing

    plan = expert_crossing(get_board("training"))
    foot = next(D.export_expert("hal/Footstep-v0", root=tmp_path).iterate_episodes())
    np.testing.assert_array_equal(foot.actions, plan.footstep_plan.actions)
    assert foot.terminations[-1] and foot.infos["step"][-1] == len(plan.footsteps)
    # the env's reward of each footstep is the plan's (default weights)
    np.testing.assert_allclose(foot.rewards, plan.footstep_plan.rewards)
    cross = next(D.export_expert("hal/LittleDogCrossing-v0", root=tmp_path).iterate_episodes())
    assert cross.infos["success"][-1] and cross.terminations[-1]
    assert len(cross.actions) <= len(plan.footsteps)
    # the expert's own footholds, candidate for candidate, along its own body path
    np.testing.assert_array_equal(cross.actions, plan.actions[: len(cross.actions)])


def test_joints_export_replays_and_walks_without_a_fall(tmp_path):
    """The crawl gait's joint targets through env.step: a fresh env reset with the episode's seed
    and options and stepped with the recorded actions reproduces every observation and reward
    (the env is deterministic given its seed), and the expert crossed forward without a fall."""
    from hal_envs.quadruped.boards import get_board

    D.export_expert("hal/LittleDogJoints-v0", root=tmp_path)
    ds = D.load_dataset("hal/LittleDogJoints/expert-v0", root=tmp_path)
    assert ds.total_episodes == 2
    _same_advice(D.load_advice(ds), [q.load_training_data().body_demo, *q.load_training_data().corrections])
    env = ds.recover_environment()
    assert env.unwrapped.frame_skip == 5 and env.spec.max_episode_steps == D.JOINTS_MAX_EPISODE_STEPS
    for ep, (seed, options, board) in zip(ds.iterate_episodes(), [(0, None, "flat"), (1, {"board": "training"}, "training")]):
        obs, _ = env.reset(seed=seed, options=options)
        np.testing.assert_array_equal(obs, ep.observations[0])
        for t, a in enumerate(ep.actions):
            obs, r, term, trunc, info = env.step(a)
            np.testing.assert_array_equal(obs, ep.observations[t + 1])
            assert r == ep.rewards[t] and term == ep.terminations[t] and trunc == ep.truncations[t]
            assert not info["fall_reason"], f"fell at step {t}: {info['fall_reason']}"
        # it ended by passing the goal line, walking forward the whole way
        b = get_board(board)
        assert term and info["success"] and ep.infos["success"][-1]
        assert env.unwrapped.sim.data.qpos[0] > b.goal_x
        speed = (b.goal_x - b.start_x) / info["sim_time"]
        assert speed > 0.03, f"{100 * speed:.2f} cm/s on {board}"
    env.close()


def test_joints_expert_refuses_a_period_other_than_the_envs():
    from hal_envs.quadruped.littledog import GaitParams
    from hal_envs.quadruped.littledog.joints_expert import JointsExpert

    env = gym.make("hal/LittleDogJoints-v0")
    with pytest.raises(ValueError, match="frame_skip"):
        JointsExpert(env, params=GaitParams())  # 3 physics steps against the env's 5
    with pytest.raises(ValueError, match="LittleDogJoints"):
        JointsExpert(gym.make("hal/Footstep-v0"))
    JointsExpert(gym.make("hal/LittleDogJoints-v0", frame_skip=3), params=GaitParams())  # the fast gait's own period


def test_path_demo_from_any_rollout():
    env = gym.make("hal/MultiRoomGrid-v0", **GRID)
    rng = np.random.default_rng(0)
    obs, _ = env.reset(seed=0)
    states = [obs]
    for _ in range(60):
        obs, *_ = env.step(int(rng.integers(4)))
        states.append(obs)
    demo = D.path_demo_from_rollout(env, states, domain="gridworld", name="random walk")
    kept = [states[0]] + [s for p, s in zip(states, states[1:]) if s != p]  # wall bumps dropped
    np.testing.assert_array_equal(demo.path, kept)
    assert demo.mdp is env.unwrapped.mdp and demo.n_actions == len(kept) - 1
    with pytest.raises(ValueError, match="tabular env"):
        D.path_demo_from_rollout(gym.make("hal/Footstep-v0"), [0, 1], domain="x")
    with pytest.raises(ValueError, match="integer state ids"):
        D.path_demo_from_rollout(env, [0.5, 1.5], domain="x")
    with pytest.raises(ValueError, match="not connected"):
        D.path_demo_from_rollout(env, [0, 24], domain="x")


def test_a_dataset_whose_env_changed_is_refused(tmp_path):
    ds = D.export_expert("hal/RoomGrid-v0", root=tmp_path, n_mdps=1, **GRID)
    doc = json.loads(json.dumps(ds.storage.metadata[D.ADVICE_KEY]))
    doc["items"][0]["mdp_sha256"] = "0" * 64
    with pytest.raises(ValueError, match="another MDP"):
        D.advice_from_json(doc)
    doc["items"][0]["kind"] = "Nope"
    with pytest.raises(ValueError, match="kind must be"):
        D.advice_from_json(doc)
    with pytest.raises(ValueError, match="no expert to export"):
        D.export_expert("hal/Nope-v0", root=tmp_path)
    # a recipe that builds another MDP than the demo's is refused at export
    demo = D.load_advice(ds)[0]
    with pytest.raises(ValueError, match="builds another MDP"):
        D.advice_to_json([demo], {0: D.MdpRecipe("hal/RoomGrid-v0", {**GRID, "reward_seed": 0}, {"mdp_seed": 12345})})
    assert isinstance(D.load_advice(ds)[1], GreedyAdvice)


def test_import_hal_learn_does_not_import_minari():
    code = "import sys, hal_learn; print('minari' in sys.modules, 'hal_learn.datasets' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["False", "False"]


def test_digest_is_the_same_mdp_across_last_bit_rounding_but_not_across_a_changed_feature():
    """Another CPU computes the same env's features a few ulps apart (seen: 5 of 175,000 body-path
    features on an AVX2-only machine against the shipped advice); that is the same MDP. A feature
    changed in its sixth decimal is not."""
    import dataclasses

    from hal_envs.tabular import TabularMDP

    rng = np.random.default_rng(0)
    phi = rng.uniform(-3, 3, size=(6, 4))
    mdp = TabularMDP.from_next_states(rng.integers(0, 6, size=(6, 2)), phi, start=np.eye(6)[0], terminal=np.eye(6)[5] > 0)
    ulp = dataclasses.replace(mdp, features=np.nextafter(phi, np.inf))
    moved = phi.copy()
    moved[2, 1] += 1e-5
    assert D.mdp_digest(ulp) == D.mdp_digest(mdp)
    assert D.mdp_digest(dataclasses.replace(mdp, features=moved)) != D.mdp_digest(mdp)
    negzero = phi.copy()
    negzero[0, 0] = -0.0
    zero = phi.copy()
    zero[0, 0] = 0.0
    assert D.mdp_digest(dataclasses.replace(mdp, features=negzero)) == D.mdp_digest(dataclasses.replace(mdp, features=zero))
