"""hal_envs.wrappers: the MDP pool, distance shaping and neighbour-feature observations."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import hal_envs  # noqa: F401  (registers the ids)
from hal_envs.tabular import best_path
from hal_envs.wrappers import DistanceShaping, MdpPool, NeighbourFeatures, NeighbourFeaturesPolicy

TINY = dict(rooms_per_side=2, room_size=3)


def test_mdp_pool_draws_from_its_seeds_reproducibly():
    seeds = [11, 12, 13]

    def draws(seed):
        env = MdpPool(gym.make("hal/MultiRoomGrid-v0", **TINY), seeds)
        env.reset(seed=seed)
        out = [env.unwrapped.mdp_seed]
        for _ in range(20):
            env.reset()
            out.append(env.unwrapped.mdp_seed)
        return out

    a = draws(0)
    assert a == draws(0) and set(a) == set(seeds)  # reproducible, and every seed of the pool comes up
    assert a != draws(1)
    with pytest.raises(ValueError, match="at least one mdp seed"):
        MdpPool(gym.make("hal/MultiRoomGrid-v0", **TINY), [])


def test_distance_shaping_uses_moves_to_the_goal():
    env = DistanceShaping(gym.make("hal/MultiRoomGrid-v0", **TINY), coef=1.0, gamma=1.0)
    env.reset(seed=0)
    mdp = env.unwrapped.mdp
    d = env.get_wrapper_attr("_distances")()
    # Fewest moves = the best path when every cell costs the same.
    assert d[mdp.start_state] == best_path(mdp, -np.ones(mdp.n_states)).size - 1
    assert d[mdp.terminal_states].max() == 0
    with pytest.raises(ValueError, match="coef must be > 0"):
        DistanceShaping(gym.make("hal/MultiRoomGrid-v0", **TINY), coef=0.0, gamma=1.0)


def test_neighbour_policy_sees_what_the_wrapper_shows():
    wrapped = NeighbourFeatures(gym.make("hal/MultiRoomGrid-v0", obs_mode="coords", **TINY))
    plain = gym.make("hal/MultiRoomGrid-v0", obs_mode="coords", **TINY)
    seen = []

    class Model:
        def predict(self, obs, state=None, episode_start=None, deterministic=False):
            seen.append(obs)
            return np.int64(1), None

    policy = NeighbourFeaturesPolicy(Model())
    with pytest.raises(RuntimeError, match="before start_episode"):
        policy.predict(np.zeros(2))
    obs_w, _ = wrapped.reset(seed=0)
    obs_p, _ = plain.reset(seed=0)
    policy.start_episode(plain)
    policy.predict(obs_p)
    np.testing.assert_array_equal(seen[0], obs_w)
    assert wrapped.observation_space.contains(obs_w)
    with pytest.raises(ValueError, match="obs_mode='coords'"):
        NeighbourFeatures(gym.make("hal/MultiRoomGrid-v0", **TINY))
