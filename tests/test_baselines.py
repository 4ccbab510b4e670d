"""The SB3 baselines: rewards, the reward wrapper, the evaluator, the envs the scripts train on,
and tiny-budget smoke runs of every script (each must write a model file and a result row).

The suite runs without the ``baselines`` extra: SB3 tests are skipped when SB3 is missing.
"""

from __future__ import annotations

import json
import tempfile
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import hal_envs  # noqa: F401
from hal_envs.gridworld import Expert, flat_plan, hierarchical_plan, true_weights
from hal_envs.tabular import path_return
from hal_learn.evaluate import HeldOutProblem, PathPolicy, evaluate, suboptimality
from hal_learn.experiments import sb3 as harness
from hal_learn.rewards import LearnedRewardWrapper, LinearReward, info_features
from hal_learn.runner import read_rows
from _scripts import load_script

NAMES = tuple(f"f{k}" for k in range(40))
TINY = dict(rooms_per_side=2, room_size=3)


def _load_script(name: str):
    return load_script("baselines", name)


# --- LinearReward ----------------------------------------------------------------------------
def test_linear_reward_round_trip(tmp_path):
    w = np.linspace(-2, 0, 40)
    rew = LinearReward(w, NAMES)
    p = tmp_path / "sub" / "w.json"
    rew.save(p)
    back = LinearReward.load(p)
    assert back.feature_names == NAMES
    np.testing.assert_array_equal(back.w, w)
    phi = np.random.default_rng(0).random((5, 40))
    np.testing.assert_allclose(back(phi), phi @ w)
    assert isinstance(back(phi[0]), float)
    assert not list(p.parent.glob("*.tmp"))  # the atomic write left no temp file


def test_linear_reward_copies_and_freezes():
    w = np.zeros(3)
    rew = LinearReward(w, ("a", "b", "c"))
    w[0] = 5.0
    assert rew.w[0] == 0.0
    with pytest.raises(ValueError):
        rew.w[0] = 1.0


@pytest.mark.parametrize(
    "w, names, match",
    [
        ([1.0, np.nan], ("a", "b"), "NaN or infinite entries .first at index 1"),
        ([1.0, 2.0], ("a",), "1 names for 2 weights"),
        ([1.0, 2.0], ("a", "a"), "'a' appears twice"),
        ([1.0, 2.0], ("a", ""), r"feature_names\[1\]"),
        ([], (), "non-empty 1-D"),
        ([[1.0]], ("a",), "non-empty 1-D"),
    ],
)
def test_linear_reward_rejects_bad_input(w, names, match):
    with pytest.raises(ValueError, match=match):
        LinearReward(np.asarray(w, dtype=float), names)


def test_linear_reward_load_names_bad_files(tmp_path):
    p = tmp_path / "r.json"
    with pytest.raises(ValueError, match="no reward file"):
        LinearReward.load(p)
    p.write_text("{not json")
    with pytest.raises(ValueError, match="not valid JSON"):
        LinearReward.load(p)
    p.write_text(json.dumps({"format": "something-else"}))
    with pytest.raises(ValueError, match="not a LinearReward file"):
        LinearReward.load(p)
    good = LinearReward(np.ones(2), ("a", "b")).to_json()
    p.write_text(json.dumps({**good, "w": [1.0, "x"]}))
    with pytest.raises(ValueError, match="'w' must be a list of numbers"):
        LinearReward.load(p)
    p.write_text(json.dumps(good).replace("1.0]", "NaN]"))
    with pytest.raises(ValueError, match="non-finite"):
        LinearReward.load(p)
    with pytest.raises(ValueError, match="2 features"):
        LinearReward(np.ones(2), ("a", "b"))(np.ones(3))


# --- the wrapper -----------------------------------------------------------------------------
def test_wrapper_pays_w_dot_phi_and_keeps_true_reward():
    w = -np.abs(np.random.default_rng(1).normal(size=40))
    env = LearnedRewardWrapper(gym.make("hal/MultiRoomGrid-v0", **TINY), LinearReward(w, NAMES), scale=0.5)
    env.reset(seed=0)
    base = env.unwrapped
    rng = np.random.default_rng(2)
    for _ in range(50):
        _, r, term, trunc, info = env.step(int(rng.integers(4)))
        s = base.state
        assert r == pytest.approx(0.5 * base.mdp.features[s] @ w)
        assert info["true_reward"] == pytest.approx(base.reward_vector[s])
        if term or trunc:
            env.reset()


def test_wrapper_follows_mdp_resampling():
    env = LearnedRewardWrapper(gym.make("hal/MultiRoomGrid-v0", **TINY), LinearReward(true_weights(0), NAMES))
    env.reset(seed=0, options={"mdp_seed": 7})
    _, r, *_ , info = env.step(1)
    assert r == pytest.approx(info["true_reward"])  # w = w*: learned and true rewards agree


def test_wrapper_rejects_other_feature_names():
    with pytest.raises(ValueError, match="index 0"):
        LearnedRewardWrapper(gym.make("hal/MultiRoomGrid-v0", **TINY), LinearReward(np.zeros(40), tuple(f"g{k}" for k in range(40))))
    with pytest.raises(ValueError, match="scale"):
        LearnedRewardWrapper(gym.make("hal/MultiRoomGrid-v0", **TINY), LinearReward(np.zeros(40), NAMES), scale=0.0)


def test_info_feature_source_and_missing_reward():
    class Stub(gym.Env):
        observation_space = gym.spaces.Discrete(1)
        action_space = gym.spaces.Discrete(2)

        def reset(self, *, seed=None, options=None):
            super().reset(seed=seed)
            return 0, {}

        def step(self, a):
            info = {"features": np.array([1.0, 2.0])} if a == 0 else {}
            return 0, -7.0, a == 1, False, info

    env = LearnedRewardWrapper(Stub(), LinearReward(np.array([-1.0, -0.5]), ("a", "b")), features=info_features())
    env.reset()
    _, r, _, _, info = env.step(0)
    assert r == pytest.approx(-2.0) and info["true_reward"] == -7.0
    _, r, term, _, _ = env.step(1)
    assert r == -7.0 and term  # no phi: the env's own (task) reward passes through


# --- the evaluator ---------------------------------------------------------------------------
@pytest.fixture(scope="module")
def tiny_problems():
    return harness.gridworld_problems(seed=0, run=0, holdout=3, grid=TINY, max_episode_steps=100)


def test_evaluator_scores_expert_zero_and_matches_path_return(tiny_problems):
    expert = PathPolicy(lambda env: Expert(env.world, env.w).trajectory, name="expert")
    rep = evaluate(expert, tiny_problems)
    assert rep.success_rate == 1.0
    assert rep.suboptimality == pytest.approx(0.0, abs=1e-12)
    w = np.full(40, -1.0)  # a wrong reward: the planner's score must equal the direct computation
    rep = evaluate(PathPolicy(lambda env: hierarchical_plan(env.world, w).path), tiny_problems)
    for prob, ep in zip(tiny_problems, rep.episodes):
        env = prob.make_env()
        base = env.unwrapped
        direct = path_return(base.mdp, hierarchical_plan(base.world, w).path, base.reward_vector)
        assert ep.true_return == pytest.approx(direct)
        assert ep.suboptimality == pytest.approx(suboptimality(prob.v_star, direct))
        assert ep.success


def test_evaluator_reports_failure_with_truncated_return(tiny_problems):
    class Stuck:
        def predict(self, observation, state=None, episode_start=None, deterministic=False):
            return np.int64(0), None  # UP into the wall forever

    rep = evaluate(Stuck(), tiny_problems)
    assert rep.success_rate == 0.0
    for prob, ep in zip(tiny_problems, rep.episodes):
        assert ep.steps == 100
        assert ep.true_return == pytest.approx(101 * prob.start_reward)  # start counted + 100 bumps
        assert ep.suboptimality > 0
    js = rep.to_json()
    assert js["success_rate"] == 0.0 and len(js["per_problem"]) == 3
    json.dumps(js, allow_nan=False)


def test_evaluator_rejects_bad_input(tiny_problems):
    with pytest.raises(ValueError, match="at least one"):
        evaluate(PathPolicy(lambda env: [0]), [])
    with pytest.raises(ValueError, match="predict"):
        evaluate(object(), tiny_problems)
    with pytest.raises(ValueError, match="v_star"):
        HeldOutProblem(name="x", env_id="hal/MultiRoomGrid-v0", env_kwargs={}, v_star=0.0)
    with pytest.raises(ValueError, match="no action reaches"):
        evaluate(PathPolicy(lambda env: [env.state, env.mdp.terminal_states[0]]), tiny_problems)


def test_planner_rows_use_the_same_problems(tiny_problems):
    rows = harness.planner_rows({"true": LinearReward(true_weights(0), NAMES)}, tiny_problems, benchmark="tiny")
    by = {r["result"]["algo"]: r["result"] for r in rows}
    assert by["flat planner"]["suboptimality"] == pytest.approx(0.0, abs=1e-9)
    assert by["hierarchical planner"]["suboptimality"] >= 0
    assert all(r["result"]["success_rate"] == 1.0 for r in rows)


def test_leaderboard_from_rows(tmp_path, tiny_problems):
    rows_file = tmp_path / "sb3.rows.jsonl"
    rew = LinearReward(true_weights(0), NAMES)
    for row in harness.planner_rows({"true": rew, "hal": rew}, tiny_problems, benchmark="tiny"):
        harness.write_row(rows_file, row)
    doc = harness.build_leaderboard(rows_file, tmp_path)
    assert len(doc["entries"]) == 5  # the blind shortest path once + 2 controllers x 2 rewards
    md = (tmp_path / "sb3.md").read_text()
    assert "| flat planner | true w* |" in md and "env steps" in md
    assert json.loads((tmp_path / "sb3.json").read_text())["entries"][0]["env_steps"] == 0


def test_leaderboard_reads_a_failed_episode_by_its_scored_return(tmp_path):
    """An agent that stops early collects less cost than the planner that walks to the goal: its
    raw return (-10) looks better than V* (-300); the scored return (-10 plus the cost of
    finishing, -500) is what its suboptimality 0.667 reads, and is the column that ranks."""
    rows_file = tmp_path / "sb3.rows.jsonl"
    failed = {"problem": "p0", "suboptimality": 2 / 3, "true_return": -10.0, "scored_return": -500.0, "v_star": -300.0,
              "success": False, "steps": 3}
    arrived = {"problem": "p1", "suboptimality": 0.0, "true_return": -300.0, "v_star": -300.0, "success": True, "steps": 9}
    row = {"id": "tiny/early-stopper", "kind": "sb3", "kwargs": {"command": "test"}, "status": "ok",
           "result": {"algo": "PPO", "reward": "true", "benchmark": "tiny", "env_steps": 64, "wall_seconds": 1.0,
                      "suboptimality": 1 / 3, "mean_return": -155.0, "success_rate": 0.5, "per_problem": [failed, arrived]}}
    harness.write_row(rows_file, row)
    doc = harness.build_leaderboard(rows_file, tmp_path)
    (e,) = doc["entries"]
    assert e["mean_scored_return"] == pytest.approx(-400.0) and e["mean_return"] == pytest.approx(-155.0)
    assert "| -400.0 | -155.0 |" in (tmp_path / "sb3.md").read_text()


def test_parse_args_from_dataclass():
    pytest.importorskip("stable_baselines3")  # the script imports SB3 at the top
    mod = _load_script("gridworld_ppo")
    args = harness.parse_args(mod.Args, ["--reward", "flat", "--total-timesteps", "7", "--no-progress"])
    assert (args.reward, args.total_timesteps, args.progress, args.reward_file) == ("flat", 7, False, None)
    with pytest.raises(SystemExit):
        harness.parse_args(mod.Args, ["--reward", "nope"])
    with pytest.raises(ValueError, match="--total-timesteps"):
        harness.parse_args(mod.Args, ["--total-timesteps", "0"])


# --- check_env on every env the scripts train on ---------------------------------------------
def _script_envs():
    rew = LinearReward(true_weights(0), NAMES)
    common = dict(mdp_seeds=[1, 2], reward_seed=0, grid=TINY, max_episode_steps=50)
    return {
        "grid-state": lambda: harness.make_gridworld_env(rew, obs_mode="state", **common),
        "grid-coords-shaped": lambda: harness.make_gridworld_env(rew, obs_mode="coords", shaping_coef=0.1, **common),
        "grid-neighbours": lambda: harness.make_gridworld_env(rew, obs_mode="neighbours", **common),
    }


@pytest.mark.parametrize("name", sorted(_script_envs()))
def test_check_env_on_script_envs(name):
    pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.env_checker import check_env

    env = _script_envs()[name]()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env, warn=True)


def test_shaping_is_potential_based():
    rew = LinearReward(true_weights(0), NAMES)
    env = harness.make_gridworld_env(rew, mdp_seeds=[1], reward_seed=0, grid=TINY, shaping_coef=0.2, gamma=1.0)
    env.reset(seed=0)
    path = flat_plan(env.unwrapped.world, true_weights(0))
    pol = PathPolicy(lambda e: path)
    pol.start_episode(env)
    shaped = unshaped = 0.0
    while True:
        a, _ = pol.predict(None)
        _, r, term, trunc, info = env.step(int(a))
        shaped += r
        unshaped += info["unshaped_reward"]
        if term or trunc:
            break
    # With gamma = 1 the shaping terms telescope to Phi(goal) - Phi(start) = coef * d(start).
    d0 = env.get_wrapper_attr("_distances")()[env.unwrapped.mdp.start_state]
    assert shaped - unshaped == pytest.approx(0.2 * d0)


# --- smoke runs of the scripts ---------------------------------------------------------------
@pytest.fixture
def temp_dir_watched(tmp_path, monkeypatch):
    """The temp dir SB3 would put its default logger's folder in, checked for one after the test
    (torch may put its own caches there, e.g. torchinductor_<user>, which are not ours)."""
    tmp = tmp_path / "tempdir"
    tmp.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(tmp))
    yield tmp
    left = sorted(p.name for p in tmp.glob("SB3-*"))
    assert left == [], f"training left SB3's default logger folders in the temp dir: {left}"


@pytest.mark.parametrize(
    "script, extra",
    [
        ("gridworld_ppo", ["--reward", "true", "--n-steps", "64", "--batch-size", "32", "--n-epochs", "1"]),
        ("gridworld_dqn", ["--reward", "hal", "--budget", "25", "--learning-starts", "50"]),
    ],
)
def test_script_smoke(tmp_path, temp_dir_watched, script, extra):
    pytest.importorskip("stable_baselines3")
    mod = _load_script(script)
    rows_file = tmp_path / "rows.jsonl"
    argv = [
        "--total-timesteps", "256", "--rooms-per-side", "2", "--room-size", "3", "--max-episode-steps", "40",
        "--train-mdps", "2", "--holdout", "2", "--out-dir", str(tmp_path / "out"), "--rows-file", str(rows_file),
        "--no-progress", *extra,
    ]
    row = mod.main(argv)
    assert Path(row["result"]["model"]).exists() and row["result"]["model"].endswith(".zip")
    (written,) = read_rows(rows_file)
    assert written["id"] == row["id"] and written["result"]["env_steps"] >= 256
    assert 0.0 <= written["result"]["success_rate"] <= 1.0 and len(written["result"]["per_problem"]) == 2


def test_script_reads_reward_file(tmp_path):
    pytest.importorskip("stable_baselines3")
    mod = _load_script("gridworld_ppo")
    wfile = tmp_path / "w.json"
    LinearReward(np.full(40, -1.0), NAMES).save(wfile)
    row = mod.main([
        "--reward", "flat", "--reward-file", str(wfile), "--total-timesteps", "64", "--n-steps", "64",
        "--batch-size", "32", "--n-epochs", "1", "--rooms-per-side", "2", "--room-size", "3",
        "--max-episode-steps", "20", "--train-mdps", "1", "--holdout", "1", "--out-dir", str(tmp_path),
        "--rows-file", str(tmp_path / "rows.jsonl"), "--no-progress",
    ])
    assert row["result"]["reward_info"]["file"] == str(wfile)
    with pytest.raises(ValueError, match="--reward-file"):
        mod.main(["--reward", "true", "--reward-file", str(wfile)])


# --- footsteps and LittleDog -----------------------------------------------------------------
def test_footstep_wrapper_pays_learned_reward_and_penalties():
    names = harness.footstep_true_reward().feature_names
    w = -np.linspace(0.1, 1.0, len(names))
    env = harness.make_footstep_env(LinearReward(w, names), reward_scale=1.0)
    _, info = env.reset(seed=0)
    a = int(np.flatnonzero(info["action_mask"])[0])
    _, r, _, _, info = env.step(a)
    assert r == pytest.approx(w @ info["features"])
    assert info["true_reward"] == pytest.approx(harness.footstep_true_reward()(info["features"]))
    bad = np.flatnonzero(info["action_mask"] == 0)
    assert bad.size
    _, r, term, _, info = env.step(int(bad[0]))
    # the env's own reward for quitting at footstep 1 (-10 - 20 per footstep left), both as
    # the training reward (no fail_penalty given) and as the truth
    quit = env.unwrapped.quit_reward(1)
    assert term and r == quit == info["true_reward"] < -1000
    fixed = harness.make_footstep_env(LinearReward(w, names), reward_scale=1.0, fail_penalty=-500.0)
    _, info = fixed.reset(seed=0)
    _, r, term, _, info = fixed.step(int(np.flatnonzero(info["action_mask"] == 0)[0]))
    assert term and r == -500.0 and info["true_reward"] == fixed.unwrapped.quit_reward(0)


def test_check_env_on_footstep_env():
    pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.env_checker import check_env

    check_env(harness.make_footstep_env(harness.footstep_true_reward()), warn=True)


def test_check_env_on_littledog_joints():
    pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.env_checker import check_env

    check_env(gym.make("hal/LittleDogJoints-v0", board="flat", max_episode_steps=20), warn=True)


def test_footstep_planner_is_its_own_reference():
    (prob,) = harness.footstep_problems(("training",))
    (row,) = harness.footstep_planner_rows({"true": harness.footstep_true_reward()}, [prob])
    assert row["result"]["suboptimality"] == pytest.approx(0.0, abs=1e-9)
    assert row["result"]["success_rate"] == 1.0


def test_footstep_and_littledog_smoke_and_leaderboard(tmp_path, temp_dir_watched):
    pytest.importorskip("stable_baselines3")
    rows_file = tmp_path / "rows.jsonl"
    common = ["--out-dir", str(tmp_path / "out"), "--rows-file", str(rows_file), "--no-progress"]
    foot = _load_script("footstep_ppo").main(["--total-timesteps", "128", "--n-steps", "64", "--n-epochs", "1", *common])
    assert [r["result"]["benchmark"] for r in foot] == ["footstep training board", "footstep testing board"]
    dog = _load_script("littledog_joints_ppo").main(
        ["--total-timesteps", "128", "--n-steps", "64", "--n-epochs", "1", "--max-episode-steps", "30", "--eval-boards", "flat", *common]
    )
    assert dog[0]["result"]["suboptimality"] is None and dog[0]["result"]["success_rate"] == 0.0
    _load_script("gridworld_ppo").main(
        ["--reward", "true", "--total-timesteps", "64", "--n-steps", "64", "--n-epochs", "1", "--rooms-per-side", "2",
         "--room-size", "3", "--max-episode-steps", "20", "--train-mdps", "1", "--holdout", "2", "--budget", "25", *common]
    )
    for r in foot + dog:
        assert Path(r["result"]["model"]).exists()
    doc = _load_script("make_leaderboard").main(["--rows-file", str(rows_file), "--out-dir", str(tmp_path)])
    kinds = {(e["benchmark"], e["kind"]) for e in doc["entries"]}
    assert ("footstep testing board", "planner") in kinds and ("littledog joints flat board", "sb3") in kinds
    grid_planners = [e for e in doc["entries"] if e["kind"] == "planner" and e["benchmark"].startswith("gridworld")]
    assert len(grid_planners) == 7  # {flat, hierarchical} x {true, hal, flat} + the blind shortest path
    md = (tmp_path / "sb3.md").read_text()
    assert "## littledog joints flat board" in md and "| - |" in md  # no V*: suboptimality shown as -
