"""The horizon function, the guarded dense export, and agreement with imitation's MCE-IRL.

The agreement test runs imitation 1.0.1's own ``mce_partition_fh`` / ``mce_occupancy_measures``
in a separate interpreter (imitation pins gymnasium 0.29, which this project's envs do not
use): ``make check-imitation`` builds ``.venv-imitation/`` and runs this file there. Without
that venv (or ``HAL_IMITATION_PYTHON``) the test is skipped with that hint.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hal_envs.gridworld import Expert, make_gridworld, true_weights
from hal_envs.gridworld.hierarchy import flat_plan
from hal_envs.tabular import DENSE_MAX_BYTES, fewest_steps, planning_horizon, shortest_path, to_dense
from hal_learn.maxent import mce_occupancy, soft_value_iteration

ROOT = Path(__file__).resolve().parents[1]
PEER = ROOT / "benchmarks" / "_imitation_peer.py"


def _imitation_python() -> str | None:
    env = os.environ.get("HAL_IMITATION_PYTHON")
    if env:
        return env
    cand = ROOT / ".venv-imitation" / "bin" / "python"
    return str(cand) if cand.exists() else None


def test_planning_horizon_is_twice_the_fewest_steps_plus_one():
    world = make_gridworld(0, rooms_per_side=3, room_size=5)
    mdp = world.mdp
    steps = fewest_steps(mdp)
    hops = shortest_path(mdp, -np.ones(mdp.n_states)).values[mdp.start_state]
    assert steps == int(-hops) - 1 == 32  # (1, 1) to (17, 17): 16 + 16 moves
    assert planning_horizon(mdp) == 2 * steps + 1
    assert planning_horizon(mdp, factor=1) == steps + 1
    goal = int(mdp.start_state + 1)
    assert fewest_steps(mdp, goals=[goal]) == 1
    with pytest.raises(ValueError, match="factor"):
        planning_horizon(mdp, factor=0.5)
    # The sign-free planner uses it: a path with positive rewards stays within H steps.
    w = true_weights(0)
    w[:5] = 3.0
    assert flat_plan(world, w).size - 1 <= planning_horizon(mdp)


def test_dense_export_has_an_absorbing_goal_and_a_size_guard():
    world = make_gridworld(3, rooms_per_side=3, room_size=5)
    mdp = world.mdp
    dense = to_dense(mdp)
    s, a = mdp.n_states, mdp.n_actions
    assert dense.transition.shape == (s + 1, a, s + 1) and dense.absorbing == s
    np.testing.assert_allclose(dense.transition.sum(axis=2), 1.0)
    g = world.goal_state
    assert np.all(dense.transition[g, :, s] == 1.0) and np.all(dense.transition[s, :, s] == 1.0)
    np.testing.assert_array_equal(dense.features[s], 0.0)
    live = np.flatnonzero(~mdp.terminal)
    for k in range(a):
        np.testing.assert_array_equal(dense.transition[live, k, :s], mdp.transitions[k].toarray()[live])
    assert dense.initial[mdp.start_state] == 1.0 and dense.initial.sum() == 1.0
    # Back as a TabularMDP without terminals: the goal's reward is earned once, then nothing.
    back = dense.to_tabular()
    assert back.n_states == s + 1 and not back.terminal.any()
    big = make_gridworld(0).mdp
    with pytest.raises(ValueError, match="MiB"):
        to_dense(big)
    assert (big.n_states + 1) ** 2 * big.n_actions * 8 > DENSE_MAX_BYTES


def _peer_case(seed: int, horizon: int) -> dict:
    world = make_gridworld(seed, rooms_per_side=3, room_size=5)
    dense = to_dense(world.mdp)
    w = true_weights(seed) * 0.3
    return {"dense": dense, "reward": dense.reward(w), "horizon": horizon}


@pytest.mark.skipif(_imitation_python() is None, reason="imitation's venv is missing: run `make check-imitation`")
def test_occupancy_agrees_with_imitation(tmp_path):
    """On the 19 x 19 grid's dense export, imitation's mce_occupancy_measures and ours give the
    same state visitation to 1e-6 for the same reward.

    Conventions mapped: imitation's horizon H makes H decisions and counts D_0 .. D_H, the last
    decision's reward uncounted; our horizon H - 1 counts R and D on s_0 .. s_{H-1}. So our
    per-time D_t equal imitation's D[t] for t < H, and imitation's D[H] is one more push of
    D[H-1] through its last-step policy, which is uniform (Q = R for every action).
    """
    cases = [_peer_case(seed, h) for seed, h in ((0, 30), (1, 49), (2, 60))]
    arrays = {}
    for k, c in enumerate(cases):
        arrays[f"T{k}"] = c["dense"].transition
        arrays[f"init{k}"] = c["dense"].initial
        arrays[f"r{k}"] = c["reward"]
        arrays[f"h{k}"] = np.array(c["horizon"])
    inp, out = tmp_path / "in.npz", tmp_path / "out.npz"
    np.savez(inp, n=np.array(len(cases)), **arrays)
    proc = subprocess.run([_imitation_python(), str(PEER), "occupancy", str(inp), str(out)], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    peer = np.load(out, allow_pickle=False)
    for k, c in enumerate(cases):
        mdp = c["dense"].to_tabular()
        h = c["horizon"]
        soft = soft_value_iteration(mdp, c["reward"], horizon=h - 1, reach_goal=False)
        occ = mce_occupancy(mdp, soft, per_time=True)
        d_peer = peer[f"D{k}"]
        assert d_peer.shape == (h + 1, mdp.n_states)
        np.testing.assert_allclose(occ.per_time, d_peer[:h], atol=1e-6, rtol=0)
        # imitation's soft values are ours plus log A (its extra, uniform last decision).
        np.testing.assert_allclose(peer[f"V{k}"][0], soft.values[0] + np.log(mdp.n_actions), atol=1e-6)
        uniform = np.zeros(mdp.n_states)
        for a, m in enumerate(mdp.transitions):
            uniform += m.T @ (occ.per_time[h - 1] / mdp.n_actions)
        np.testing.assert_allclose(occ.visits + uniform, peer[f"Dcum{k}"], atol=1e-6, rtol=0)
