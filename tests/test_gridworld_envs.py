"""The gridworld Gymnasium environments, found from the registry.

For every ``hal/`` id whose entry point lives in ``hal_envs.gridworld``: ``check_env`` with
warnings turned into errors, a seeded two-env determinism rollout, a pickle round-trip and every
render mode (the pattern of Gymnasium's tests/envs/test_envs.py). Then the env's contract:
rewards are the documented formula, the optimal plan reaches the goal with the predicted return,
smaller grids and reset-time MDP resampling work, bad arguments raise.
"""

from __future__ import annotations

import pickle
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import hal_envs
from hal_envs.gridworld import Action, flat_plan, true_weights
from hal_envs.gridworld.envs import REWARD_TERMS, RoomGridEnv
from hal_envs.gridworld.render import plot_world
from hal_envs.tabular import best_path, path_return

GRID_IDS = sorted(
    env_id
    for env_id, spec in gym.registry.items()
    if env_id.startswith("hal/")
    and isinstance(spec.entry_point, str)
    and spec.entry_point.startswith("hal_envs.gridworld")
)
SMALL = dict(rooms_per_side=3, room_size=5)


def test_registry_lists_both_gridworld_envs():
    assert {"hal/MultiRoomGrid-v0", "hal/RoomGrid-v0"} <= set(GRID_IDS)
    assert set(GRID_IDS) <= set(hal_envs.ENV_IDS)


@pytest.mark.parametrize("env_id", GRID_IDS)
@pytest.mark.parametrize("kwargs", [{}, dict(obs_mode="coords"), dict(SMALL, render_mode="rgb_array")])
def test_check_env_passes_without_warnings(env_id, kwargs):
    env = gym.make(env_id, **kwargs)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped, skip_render_check=False)
    env.close()


@pytest.mark.parametrize("env_id", GRID_IDS)
def test_seeded_determinism_rollout(env_id):
    env_a, env_b = gym.make(env_id, mdp_seed=3), gym.make(env_id, mdp_seed=3)
    obs_a, info_a = env_a.reset(seed=11)
    obs_b, info_b = env_b.reset(seed=11)
    assert obs_a == obs_b and info_a == info_b
    env_a.action_space.seed(5)
    env_b.action_space.seed(5)
    for _ in range(300):
        act_a, act_b = env_a.action_space.sample(), env_b.action_space.sample()
        assert act_a == act_b
        out_a, out_b = env_a.step(act_a), env_b.step(act_b)
        assert out_a == out_b
        if out_a[2] or out_a[3]:
            env_a.reset(seed=12)
            env_b.reset(seed=12)


@pytest.mark.parametrize("env_id", GRID_IDS)
def test_pickle_round_trip(env_id):
    env = gym.make(env_id, **SMALL)
    env.reset(seed=0)
    for a in [Action.RIGHT, Action.DOWN]:
        env.step(a)
    clone = pickle.loads(pickle.dumps(env))
    assert clone.unwrapped.state == env.unwrapped.state
    np.testing.assert_array_equal(clone.unwrapped.mdp.features, env.unwrapped.mdp.features)
    for a in [Action.DOWN, Action.RIGHT, Action.RIGHT, Action.UP, Action.LEFT]:
        out = env.step(a)
        assert clone.step(a) == out
        if out[2]:  # the goal: both copies refuse to go on until reset
            for e in (env, clone):
                with pytest.raises(gym.error.ResetNeeded, match="episode has ended"):
                    e.unwrapped.step(a)
            break


@pytest.mark.parametrize("env_id", GRID_IDS)
@pytest.mark.parametrize("grid", [{}, SMALL], ids=["paper", "small"])
def test_every_render_mode(env_id, grid):
    modes = gym.make(env_id, **grid).unwrapped.metadata["render_modes"]
    assert set(modes) == {"rgb_array", "ansi"}
    for mode in modes:
        env = gym.make(env_id, render_mode=mode, **grid)
        env.reset(seed=0)
        first = env.render()
        env.step(Action.RIGHT)
        second = env.render()
        if mode == "rgb_array":
            lay = env.unwrapped.world.layout
            px = env.unwrapped.cell_px
            assert first.dtype == np.uint8 and first.shape == (lay.size * px, lay.size * px, 3)
            assert not np.array_equal(first, second)  # the agent moved
        else:
            assert isinstance(first, str) and "A" in first and "G" in first
        env.close()


def test_rgb_frame_heatmap_of_a_feature_and_path_overlay():
    env = gym.make("hal/MultiRoomGrid-v0", render_mode="rgb_array", heatmap=7, cell_px=3, **SMALL)
    env.reset()
    plain = env.render()
    assert plain.shape == (19 * 3, 19 * 3, 3)
    path = flat_plan(env.unwrapped.world, env.unwrapped.w)
    env.unwrapped.set_overlay(path)
    over = env.render()
    assert not np.array_equal(plain, over)
    text_env = gym.make("hal/MultiRoomGrid-v0", render_mode="ansi", **SMALL).unwrapped
    text_env.reset()
    text_env.set_overlay(path)
    assert text_env.render().count("*") == len(path) - 2  # start shows A, goal G
    with pytest.raises(ValueError, match="overlay path"):
        env.unwrapped.set_overlay([0, 10_000])
    with pytest.raises(ValueError, match="heatmap feature index"):
        gym.make("hal/MultiRoomGrid-v0", heatmap=40, **SMALL)


def test_plot_world_saves_a_png(tmp_path):
    env = gym.make("hal/MultiRoomGrid-v0", **SMALL)
    world, w = env.unwrapped.world, env.unwrapped.w
    out = plot_world(world, w, {"flat": flat_plan(world, w)}, tmp_path / "sub" / "world.png")
    assert out.exists() and out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


# --- the env's contract --------------------------------------------------------------------


@pytest.mark.parametrize("grid", [{}, SMALL, dict(rooms_per_side=4, room_size=6, door_width=3)], ids=["paper", "3x3x5", "4x4x6"])
def test_optimal_plan_reaches_the_goal_with_the_predicted_return(grid):
    env = gym.make("hal/MultiRoomGrid-v0", mdp_seed=1, **grid)
    base = env.unwrapped
    obs, info = env.reset(seed=0)
    mdp, r = base.mdp, base.reward_vector
    assert env.observation_space.n == mdp.n_states == base.world.layout.n_states
    path = flat_plan(base.world, base.w)
    assert obs == path[0]
    total = 0.0
    for s, s_next in zip(path[:-1], path[1:]):
        action = int(np.flatnonzero(mdp.next_states[s] == s_next)[0])
        obs, reward, terminated, truncated, info = env.step(action)
        assert obs == s_next and not truncated
        assert reward == pytest.approx(float(mdp.features[s_next] @ base.w))
        assert sum(info[k] for k in REWARD_TERMS) == pytest.approx(reward)
        assert info["cell"] == tuple(base.world.layout.state_cell[s_next])
        assert info["room"] == base.world.layout.room_of[s_next]
        total += reward
        assert terminated == (s_next == path[-1])
    assert terminated
    # The env's return leaves out the start cell, which the MDP's path return counts.
    assert total == pytest.approx(path_return(mdp, path, r) - r[path[0]])


def test_room_env_follows_the_room_mdp():
    env = gym.make("hal/RoomGrid-v0", **SMALL)
    base = env.unwrapped
    assert env.observation_space.n == 9 == base.mdp.n_states
    obs, _ = env.reset()
    rooms = best_path(base.mdp, base.reward_vector)
    assert obs == rooms[0] == 0
    for a, b in zip(rooms[:-1], rooms[1:]):
        action = int(np.flatnonzero(base.mdp.next_states[a] == b)[0])
        obs, reward, terminated, _, info = env.step(action)
        assert obs == info["room"] == b
        # eq. (2): the mean over the room's cells of the low-level reward.
        cells = base.world.layout.room_of == b
        assert reward == pytest.approx(float((base.world.features[cells] @ base.w).mean()))
    assert terminated and obs == base.world.layout.room_of[base.world.goal_state]
    # Moving off the grid keeps the agent in its room.
    env.reset()
    assert env.step(Action.UP)[0] == 0


def test_truncation_comes_from_the_registry_time_limit():
    env = gym.make("hal/MultiRoomGrid-v0", max_episode_steps=5, **SMALL)
    env.reset()
    for t in range(5):
        _, _, terminated, truncated, _ = env.step(Action.LEFT)  # into the wall, stays put
        assert not terminated
    assert truncated
    assert gym.spec("hal/MultiRoomGrid-v0").max_episode_steps == 2000


def test_custom_weights_and_their_validation():
    w = -np.arange(40, dtype=float) / 40
    env = gym.make("hal/MultiRoomGrid-v0", weights=w, **SMALL)
    np.testing.assert_allclose(env.unwrapped.reward_vector, env.unwrapped.mdp.features @ w)
    assert w.flags.writeable  # the env keeps its own copy
    assert not np.allclose(env.unwrapped.w, true_weights(0))
    env2 = gym.make("hal/MultiRoomGrid-v0", reward_seed=4, **SMALL)
    np.testing.assert_array_equal(env2.unwrapped.w, true_weights(4))
    for env_id in GRID_IDS:
        with pytest.raises(ValueError, match="weights contains NaN"):
            gym.make(env_id, weights=np.full(40, np.nan))
        with pytest.raises(ValueError, match=r"weights must have shape \(40,\)"):
            gym.make(env_id, weights=np.ones(39))


def test_bad_constructor_and_step_arguments_raise():
    with pytest.raises(ValueError, match="obs_mode"):
        gym.make("hal/MultiRoomGrid-v0", obs_mode="pixels")
    with pytest.raises(ValueError, match="render_mode"):
        RoomGridEnv(render_mode="video")  # gym.make would warn before the env raises
    with pytest.raises(ValueError, match="start .* is a wall cell"):
        gym.make("hal/MultiRoomGrid-v0", start=(0, 0))
    env = gym.make("hal/MultiRoomGrid-v0", **SMALL).unwrapped
    env.reset()
    with pytest.raises(ValueError, match="action must be"):
        env.step(4)
    with pytest.raises(ValueError, match="unknown reset options"):
        env.reset(options={"seed": 3})
    with pytest.raises(ValueError, match="mdp_seed'\\] must be a non-negative integer"):
        env.reset(options={"mdp_seed": 1.5})
    with pytest.raises(ValueError, match="mdp_seed must be a non-negative integer"):
        gym.make("hal/MultiRoomGrid-v0", mdp_seed="0")


@pytest.mark.parametrize("env_id", GRID_IDS)
def test_reset_option_mdp_seed_resamples_a_fresh_mdp(env_id):
    env = gym.make(env_id, **SMALL)
    env.reset(seed=0)
    base = env.unwrapped
    phi0, space0 = base.world.features.copy(), env.observation_space
    env.reset(options={"mdp_seed": 7})
    assert base.mdp_seed == 7
    assert not np.array_equal(base.world.features, phi0)
    assert env.observation_space == space0
    fresh = gym.make(env_id, mdp_seed=7, **SMALL).unwrapped
    np.testing.assert_array_equal(base.mdp.features, fresh.mdp.features)
    np.testing.assert_array_equal(base.reward_vector, fresh.reward_vector)
    env.reset(options={"mdp_seed": 0})
    np.testing.assert_array_equal(base.world.features, phi0)


def test_coords_observations_are_normalised_cells():
    env = gym.make("hal/MultiRoomGrid-v0", obs_mode="coords", **SMALL)
    obs, _ = env.reset()
    assert obs.dtype == np.float32
    np.testing.assert_allclose(obs, np.array([1, 1]) / 18)
    obs, *_ = env.step(Action.DOWN)
    np.testing.assert_allclose(obs, np.array([2, 1]) / 18)
    room = gym.make("hal/RoomGrid-v0", obs_mode="coords", **SMALL)
    room.reset()
    np.testing.assert_allclose(room.step(Action.RIGHT)[0], [0.0, 0.5])
