"""Registry-driven env tests for the quadruped planning MDPs: check_env, seeded determinism,
pickle round-trip and rendering, plus the env-level action mask and reward contracts."""

import pickle
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import hal_envs  # noqa: F401  (registers the ids)
from hal_envs.quadruped.features import DEFAULT_WEIGHTS, N_FEATURES

QUADRUPED_IDS = sorted(eid for eid in gym.registry if eid in ("hal/Footstep-v0", "hal/BodyPath-v0"))


def test_ids_registered():
    assert QUADRUPED_IDS == ["hal/BodyPath-v0", "hal/Footstep-v0"]
    assert gym.spec("hal/Footstep-v0").max_episode_steps is not None
    assert gym.spec("hal/BodyPath-v0").max_episode_steps is not None


@pytest.mark.parametrize("env_id", QUADRUPED_IDS)
def test_check_env_no_warnings(env_id):
    env = gym.make(env_id, render_mode="rgb_array")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)
    env.close()


@pytest.mark.parametrize("env_id", QUADRUPED_IDS)
def test_docstring_has_gymnasium_sections(env_id):
    doc = gym.spec(env_id).make().unwrapped.__class__.__doc__
    for head in ("Description", "Action Space", "Observation Space", "Rewards", "Starting State",
                 "Episode End", "Arguments", "Version History"):
        assert f"## {head}" in doc


def _rollout(env, seed, n=25):
    obs, info = env.reset(seed=seed)
    env.action_space.seed(seed)
    out = [np.asarray(obs, dtype=float).copy()]
    rewards = []
    for _ in range(n):
        a = env.action_space.sample(mask=info["action_mask"]) if info["action_mask"].any() else 0
        obs, r, term, trunc, info = env.step(a)
        out.append(np.asarray(obs, dtype=float).copy())
        rewards.append(r)
        if term or trunc:
            break
    return np.concatenate([o.ravel() for o in out]), np.array(rewards)


@pytest.mark.parametrize("env_id", QUADRUPED_IDS)
def test_seeded_determinism(env_id):
    a, b = gym.make(env_id), gym.make(env_id)
    oa, ra = _rollout(a, 3)
    ob, rb = _rollout(b, 3)
    np.testing.assert_array_equal(oa, ob)
    np.testing.assert_array_equal(ra, rb)


def test_check_env_procedural_footstep():
    env = gym.make("hal/Footstep-v0", board="procedural", difficulty=0.9)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped, skip_render_check=True)


def test_procedural_footstep_env_is_seeded():
    a = gym.make("hal/Footstep-v0", board="procedural", difficulty=0.5)
    b = gym.make("hal/Footstep-v0", board="procedural", difficulty=0.5)
    _, ia = a.reset(seed=11)
    _, ib = b.reset(seed=11)
    assert ia["board"] == ib["board"]
    oa, _ = _rollout(a, 11, n=5)
    ob, _ = _rollout(b, 11, n=5)
    np.testing.assert_array_equal(oa, ob)


@pytest.mark.parametrize("env_id", QUADRUPED_IDS)
def test_pickle_round_trip(env_id):
    env = gym.make(env_id)
    env.reset(seed=0)
    env.step(int(np.flatnonzero(env.unwrapped._info()["action_mask"] if env_id.endswith("BodyPath-v0") else env.unwrapped._mask)[0]))
    clone = pickle.loads(pickle.dumps(env))
    o1, r1, *_ = env.step(0)
    o2, r2, *_ = clone.step(0)
    np.testing.assert_array_equal(np.asarray(o1), np.asarray(o2))
    assert r1 == r2


@pytest.mark.parametrize("env_id", QUADRUPED_IDS)
def test_render_rgb_array(env_id):
    env = gym.make(env_id, render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert frame.std() > 0


def test_footstep_mask_and_reward():
    env = gym.make("hal/Footstep-v0").unwrapped
    obs, info = env.reset(seed=0)
    mask = info["action_mask"]
    assert mask.dtype == np.int8 and mask.any() and not mask.all()
    a = int(np.flatnonzero(mask)[0])
    phi = env._phi[a]
    _, r, term, trunc, info = env.step(a)
    assert r == pytest.approx(float(DEFAULT_WEIGHTS @ phi))
    assert sum(info["reward_terms"].values()) == pytest.approx(r)
    # A masked action ends the episode with the infeasibility reward.
    bad = int(np.flatnonzero(info["action_mask"] == 0)[0])
    _, r, term, _, info = env.step(bad)
    assert term and info["infeasible_action"] and r < 0


def test_footstep_episode_follows_planner_to_the_goal():
    env = gym.make("hal/Footstep-v0").unwrapped
    _, info = env.reset(seed=0)
    steps = 0
    term = False
    while not term:
        a = 24 if info["action_mask"][24] else int(np.flatnonzero(info["action_mask"])[0])
        _, _, term, _, info = env.step(a)
        steps += 1
    assert not info["stuck"]
    assert steps == env.problem.n_steps
    assert env.problem.poses[-1, 0] >= env.board.goal_x


def test_bodypath_env_exposes_mdp_and_reaches_goal():
    env = gym.make("hal/BodyPath-v0").unwrapped
    s, info = env.reset(seed=0)
    assert env.mdp.n_features == N_FEATURES
    total = 0.0
    for _ in range(1000):
        s, r, term, _, info = env.step(0)  # straight ahead
        total += r
        if term:
            break
    assert term and info["position"][0] >= env.board.goal_x
    assert total < 0


def test_wrong_weight_length_raises():
    with pytest.raises(ValueError, match="weights"):
        gym.make("hal/Footstep-v0", weights=np.zeros(3))
    with pytest.raises(ValueError, match="weights"):
        gym.make("hal/BodyPath-v0", weights=np.zeros(N_FEATURES + 1))


def test_bad_env_arguments_raise():
    with pytest.raises(ValueError, match="difficulty"):
        gym.make("hal/Footstep-v0", board="procedural", difficulty=1.5)
    with pytest.raises(ValueError, match="body_path"):
        gym.make("hal/Footstep-v0", board="procedural", body_path=np.zeros((3, 2)))
    with pytest.raises(ValueError, match="leaves the board"):
        gym.make("hal/Footstep-v0", body_path=np.array([[0.2, 0.0], [1.0, 0.6]]))
    with pytest.raises(ValueError, match="board"):
        gym.make("hal/BodyPath-v0", board="moon")
