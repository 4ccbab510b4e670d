"""The imitation 1.0.1 side of the agreement checks: run *inside imitation's own venv*.

imitation pins gymnasium 0.29 while this project needs gymnasium >= 1.0, so its code runs in a
separate interpreter (``make check-imitation`` builds ``.venv-imitation/``) and talks to ours
through ``.npz`` files of dense arrays made by :func:`hal_envs.tabular.to_dense`. This script
imports numpy, imitation and seals only, never this project.

    python _imitation_peer.py occupancy IN.npz OUT.npz   mce_partition_fh + mce_occupancy_measures
    python _imitation_peer.py fit IN.npz OUT.npz         MCEIRL.train with a linear reward
    python _imitation_peer.py time IN.npz OUT.npz        seconds per mce_occupancy_measures call

IN.npz holds cases k = 0 .. n-1: ``T{k}`` (S, A, S), ``init{k}`` (S,), ``h{k}`` (horizon) and
``r{k}`` (reward, occupancy/time) or ``obs{k}`` and ``om{k}`` (features and the demonstrations'
state occupancy, fit).
"""

from __future__ import annotations

import sys
import time

import numpy as np


def _env(t: np.ndarray, init: np.ndarray, h: int, obs: np.ndarray | None = None, reward: np.ndarray | None = None):
    from seals.base_envs import TabularModelPOMDP

    n = t.shape[0]
    return TabularModelPOMDP(
        transition_matrix=t,
        observation_matrix=np.eye(n, dtype=np.float32) if obs is None else obs.astype(np.float32),
        reward_matrix=np.zeros(n) if reward is None else reward,
        horizon=int(h),
        initial_state_dist=init,
    )


def occupancy(z) -> dict:
    from imitation.algorithms.mce_irl import mce_occupancy_measures, mce_partition_fh

    out = {}
    for k in range(int(z["n"])):
        env = _env(z[f"T{k}"], z[f"init{k}"], int(z[f"h{k}"]), reward=z[f"r{k}"])
        v, _, pi = mce_partition_fh(env, reward=z[f"r{k}"])
        d, dcum = mce_occupancy_measures(env, reward=z[f"r{k}"], pi=pi)
        out[f"V{k}"], out[f"D{k}"], out[f"Dcum{k}"] = v, d, dcum
    return out


def timing(z) -> dict:
    from imitation.algorithms.mce_irl import mce_occupancy_measures

    out = {}
    for k in range(int(z["n"])):
        env = _env(z[f"T{k}"], z[f"init{k}"], int(z[f"h{k}"]), reward=z[f"r{k}"])
        times = []
        for _ in range(int(z.get("repeats", 3))):
            t0 = time.process_time()
            mce_occupancy_measures(env, reward=z[f"r{k}"])  # one MCEIRL iteration's planning
            times.append(time.process_time() - t0)
        out[f"seconds{k}"] = np.array(sorted(times)[len(times) // 2])
    return out


def fit(z) -> dict:
    """MCEIRL as a user runs it: Adam, lr 1e-2 and imitation's stopping rules, on a linear
    reward over the features (a BasicRewardNet with no hidden layer, started at 0). Its bias
    is a reward every state earns, the absorbing one included, so in imitation's padded
    process (every path H + 1 states long) it adds the same to every path and its gradient is
    zero: the learned reward is w . phi, like the suite's."""
    import torch as th
    from imitation.algorithms.mce_irl import MCEIRL
    from imitation.rewards.reward_nets import BasicRewardNet

    out = {}
    for k in range(int(z["n"])):
        env = _env(z[f"T{k}"], z[f"init{k}"], int(z[f"h{k}"]), obs=z[f"obs{k}"])
        th.manual_seed(int(z.get("seed", 0)))
        net = BasicRewardNet(env.observation_space, env.action_space, use_action=False, use_next_state=False, use_done=False, hid_sizes=[])
        linear = [m for m in net.modules() if isinstance(m, th.nn.Linear)][0]
        with th.no_grad():
            linear.weight.zero_()
            linear.bias.zero_()
        algo = MCEIRL(z[f"om{k}"], env, net, log_interval=None, rng=np.random.default_rng(0))
        t0 = time.process_time()
        algo.train(max_iter=int(z.get("max_iter", 1000)))
        out[f"seconds{k}"] = np.array(time.process_time() - t0)
        out[f"w{k}"] = linear.weight.detach().numpy().ravel().astype(np.float64)
    return out


def main(argv: list[str]) -> int:
    mode, src, dst = argv
    z = dict(np.load(src, allow_pickle=False))
    result = {"occupancy": occupancy, "fit": fit, "time": timing}[mode](z)
    np.savez(dst, **result)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
