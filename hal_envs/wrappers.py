"""Gymnasium wrappers for training agents on the tabular envs (``hal/MultiRoomGrid-v0``,
``hal/RoomGrid-v0``, ``hal/BodyPath-v0``): a pool of MDPs drawn at each reset, potential-based
distance shaping, and observations that show the features of the cells one move away.

They read only what every tabular env exposes (``env.unwrapped.mdp``, a deterministic
:class:`~hal_envs.tabular.TabularMDP`, and ``env.unwrapped.state``), so they stack with any
reward wrapper, e.g. ``hal_learn.LearnedRewardWrapper`` for a learned reward::

    env = gym.make("hal/MultiRoomGrid-v0", rooms_per_side=3, room_size=5, obs_mode="coords")
    env = MdpPool(env, mdp_seeds=[0, 1, 2, 3, 4])
    env = DistanceShaping(env, coef=0.2, gamma=0.99)
    env = NeighbourFeatures(env)

Every random draw comes from a generator seeded through ``reset(seed=...)`` (or the wrapper's
``rng_seed``), so the same seeds give the same episodes.
"""

from __future__ import annotations

from collections import deque
from typing import Any, Sequence

import gymnasium as gym
import numpy as np
from gymnasium import spaces

__all__ = ["MdpPool", "DistanceShaping", "NeighbourFeatures", "NeighbourFeaturesPolicy", "neighbour_observation"]


class MdpPool(gym.Wrapper):
    """Draw the episode's MDP from a fixed list of seeds at every reset (own seeded rng).

    The wrapped env must take ``reset(options={"mdp_seed": k})`` (the gridworld envs do).
    ``reset(seed=s)`` reseeds the draw, so a seeded reset gives the same MDP sequence.
    """

    def __init__(self, env: gym.Env, mdp_seeds: Sequence[int], rng_seed: int = 0) -> None:
        super().__init__(env)
        if not mdp_seeds:
            raise ValueError("MdpPool needs at least one mdp seed")
        self.mdp_seeds = [int(s) for s in mdp_seeds]
        self._rng = np.random.default_rng([int(rng_seed), 0x9001])

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if seed is not None:
            self._rng = np.random.default_rng([int(seed), 0x9001])
        k = self.mdp_seeds[int(self._rng.integers(len(self.mdp_seeds)))]
        return self.env.reset(seed=seed, options={**(options or {}), "mdp_seed": k})


def _goal_distances(mdp: Any) -> np.ndarray:
    """Moves from every state to the nearest terminal state (breadth-first; inf if none)."""
    nxt = mdp.next_states
    n = nxt.shape[0]
    d = np.full(n, np.inf)
    frontier = list(mdp.terminal_states)
    d[frontier] = 0
    rev: list[list[int]] = [[] for _ in range(n)]
    for u, row in enumerate(nxt.tolist()):
        for v in row:
            if v != u:
                rev[v].append(u)
    q = deque(frontier)
    while q:
        v = q.popleft()
        for u in rev[v]:
            if d[u] == np.inf:
                d[u] = d[v] + 1
                q.append(u)
    return d


class DistanceShaping(gym.Wrapper):
    """Potential-based shaping F = gamma * Phi(s') - Phi(s), Phi(s) = -coef * d(s, goal).

    d is the number of moves from s to the goal (breadth-first on the layout, weights ignored):
    Ng, Harada & Russell (1999) show such F changes no optimal policy. It only guides
    exploration; score agents under the true reward. Unshaped rewards stay in
    ``info["unshaped_reward"]``.
    """

    def __init__(self, env: gym.Env, coef: float, gamma: float) -> None:
        super().__init__(env)
        if not coef > 0:
            raise ValueError(f"shaping coef must be > 0, got {coef}")
        self.coef, self.gamma = float(coef), float(gamma)
        self._dist: np.ndarray | None = None
        self._dist_key: tuple[int, int] | None = None

    def _distances(self) -> np.ndarray:
        base = self.env.unwrapped
        # Distances depend on the layout and the goal only, which resampling an MDP keeps.
        key = (base.mdp.n_states, int(base.mdp.terminal_states[0]))
        if self._dist is None or self._dist_key != key:
            self._dist, self._dist_key = _goal_distances(base.mdp), key
        return self._dist

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self._phi = -self.coef * self._distances()[self.env.unwrapped.state]
        return obs, info

    def step(self, action):
        obs, r, terminated, truncated, info = self.env.step(action)
        phi_next = 0.0 if terminated else -self.coef * self._distances()[self.env.unwrapped.state]
        info = dict(info)
        info["unshaped_reward"] = float(r)
        shaped = float(r) + self.gamma * phi_next - self._phi
        self._phi = phi_next
        return obs, shaped, terminated, truncated, info


def neighbour_observation(base: Any, observation: Any) -> np.ndarray:
    """``observation`` (float32) followed by phi of the cell each action leads to, flattened."""
    nb = base.mdp.features[base.mdp.next_states[base.state]]
    return np.concatenate([np.asarray(observation, dtype=np.float32), nb.ravel().astype(np.float32)])


class NeighbourFeatures(gym.ObservationWrapper):
    """Observation: normalised (row, col), then phi of the cell each of the 4 actions leads to.

    ``Box(0, 1, (2 + 4 * n_features,), float32)``. A move into a wall "leads" to the current
    cell, so its features appear in that slot. Needs the env's ``obs_mode="coords"``.
    """

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        if env.unwrapped.obs_mode != "coords":
            raise ValueError("NeighbourFeatures needs the env made with obs_mode='coords'")
        n = env.unwrapped.mdp.n_features
        self.observation_space = spaces.Box(0.0, 1.0, shape=(2 + 4 * n,), dtype=np.float32)

    def observation(self, observation):
        return neighbour_observation(self.env.unwrapped, observation)


class NeighbourFeaturesPolicy:
    """A policy trained on :class:`NeighbourFeatures` observations, fed from a plain coords env.

    Scoring envs are made bare by ``gym.make`` (no wrappers); this adapter adds the neighbour
    features to each observation before the model's SB3-style ``predict`` sees it.
    """

    def __init__(self, model: Any) -> None:
        self.model = model
        self._env: gym.Env | None = None

    def start_episode(self, env: gym.Env) -> None:
        self._env = env

    def predict(self, observation, state=None, episode_start=None, deterministic=False):
        if self._env is None:
            raise RuntimeError("NeighbourFeaturesPolicy.predict before start_episode(env)")
        obs = neighbour_observation(self._env.unwrapped, observation)
        return self.model.predict(obs, state=state, episode_start=episode_start, deterministic=deterministic)
