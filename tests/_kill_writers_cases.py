"""Writers for tests/test_kill_writers.py: each writes version 0 or 1 of a user-visible file and
reads back which version a file holds, in a plain module a victim subprocess can import.

Contents are large enough that a write takes tens of milliseconds, so a random SIGKILL lands
in the middle of one.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np


def _board(version: int):
    from hal_envs.quadruped.terrain import Board

    heights = np.random.default_rng(version).uniform(0.0, 0.1, size=(600, 400))
    return Board(name=f"v{version}", heights=heights, start_x=0.1, goal_x=5.0)


def _chain(n: int = 20_000):
    from hal_envs.tabular import TabularMDP

    nxt = np.stack([np.minimum(np.arange(n) + 1, n - 1), np.arange(n)], axis=1)
    phi = np.random.default_rng(0).uniform(size=(n, 8))
    return TabularMDP.from_next_states(nxt, phi, 0, [n - 1], feature_names=[f"x{i}" for i in range(8)])


def write(kind: str, target: Path, version: int) -> None:
    if kind == "board":
        _board(version).save(target)
    elif kind == "pathdemo":
        from hal_learn.advice import PathDemo

        mdp = _chain()
        PathDemo(mdp, np.arange(mdp.n_states), name=f"v{version}", domain="chain").save(target)
    elif kind == "greedy":
        from hal_learn.advice import GreedyAdvice, save_greedy_advice

        rng = np.random.default_rng(version)
        advice = [GreedyAdvice(chosen=rng.uniform(size=40), alternatives=rng.uniform(size=(8, 40)), state=version) for _ in range(400)]
        save_greedy_advice(target, advice, domain="test", feature_names=[f"f{k}" for k in range(40)])
    elif kind == "reward":
        from hal_learn.rewards import LinearReward

        LinearReward(np.full(40, -1.0 - version), tuple(f"f{k}" for k in range(40))).save(target)
    elif kind == "leaderboard":
        from hal_learn.experiments.leaderboard import build_fig2

        build_fig2("gridworld-fig2b", _fig2_rows(version), target.parent)
    elif kind == "picture":
        from hal_envs.gridworld import make_gridworld, true_weights
        from hal_envs.gridworld.render import plot_world

        plot_world(make_gridworld(version, rooms_per_side=3, room_size=5), true_weights(0), path=target, title=f"v{version}")
    else:
        raise ValueError(kind)


def read(kind: str, target: Path) -> int:
    """The version the file holds; raises if it cannot be read."""
    if kind == "board":
        from hal_envs.quadruped.terrain import Board

        return int(Board.load(target).name[1:])
    if kind == "pathdemo":
        from hal_learn.advice import PathDemo

        return int(PathDemo.load(target, domain="chain").name[1:])
    if kind == "greedy":
        from hal_learn.advice import load_greedy_advice

        return int(load_greedy_advice(target, domain="test")[0].state)
    if kind == "reward":
        from hal_learn.rewards import LinearReward

        return int(-LinearReward.load(target).w[0] - 1)
    if kind == "leaderboard":
        import matplotlib.image

        doc = json.loads(target.read_text())
        md = target.with_suffix(".md").read_text()
        assert md.startswith("# Figure 2(b)") and md.endswith("\n")
        matplotlib.image.imread(target.with_suffix(".png"))  # a whole PNG
        return int(doc["protocol"]["seed"])
    if kind == "picture":
        import matplotlib.image

        matplotlib.image.imread(target)
        return -1  # both versions are pictures; that it decodes is what counts
    raise ValueError(kind)


TARGETS = {
    "board": "board.npz",
    "pathdemo": "demo.npz",
    "greedy": "advice.json",
    "reward": "reward.json",
    "leaderboard": "gridworld-fig2b.json",
    "picture": "gridworld-demo.png",
}


def _fig2_rows(seed: int) -> dict:
    rows = {}
    for run in range(2):
        for budget in (10, 100):
            for method in ("hal", "flat"):
                rid = f"fig2b/run={run}/budget={budget}/method={method}"
                rows[rid] = {
                    "id": rid, "status": "ok",
                    "kwargs": {"budget": budget, "method": method, "run": run, "holdout": 5, "seed": seed},
                    "result": {"suboptimality": 0.1 / budget + 0.01 * run, "examples": budget, "training_mdps": 2,
                               "converged": True, "iterations": 3},
                }
    return rows
