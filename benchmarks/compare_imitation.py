"""Our MaxEnt IRL beside imitation 1.0.1's MCEIRL on the same demonstrations and the same metric.

On the 19 x 19 gridworld (3 x 3 rooms of 5) both learn a linear reward from the expert's optimal
trajectories of K training MDPs; each learned w is planned on 10 held-out MDPs by the flat
controller and scored by Figure 2's suboptimality. imitation takes one tabular MDP, so its K
training MDPs are one block-diagonal dense MDP (our :func:`~hal_envs.tabular.to_dense` of each,
the goal absorbing) with the start spread evenly over the K starts, and its demonstration is the
state occupancy of the K paths padded into the absorbing state up to its horizon (the
planning horizon plus its extra last decision). imitation runs in its own venv (see the
Makefile's ``check-imitation``); its reward net is linear with the bias held at 0.

The two models differ on purpose in one convention: ours ends an episode at the goal (no
entropy after it) and counts only paths that reach the goal within the horizon; imitation's
padded process goes on in the absorbing state (log A of entropy per step) and counts every
path. The rows below show what that does to the learned rewards.

The last column is the paired difference (ours - imitation) over the same runs, mean and
standard error: "the same suboptimality within noise" reads as |difference| < 2 s.e.

    python benchmarks/compare_imitation.py [--runs 3] [--mdps 1 5] [--out leaderboards/perf-imitation.md]
"""

from __future__ import annotations

import sys
from pathlib import Path

# `python benchmarks/x.py` puts the script's folder, not the cwd, first on sys.path, so an editable
# install of another checkout would be what runs: this checkout's packages come first.
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import argparse
import os
import subprocess
import tempfile
import time

import numpy as np

from hal_envs._io import atomic_write_bytes
from hal_envs.gridworld import Expert, flat_plan, make_gridworld, true_weights
from hal_envs.tabular import path_return, planning_horizon, to_dense
from hal_learn.advice import PathDemo
from hal_learn.maxent import MaxEntIRL

ROOT = Path(__file__).resolve().parents[1]
PEER = ROOT / "benchmarks" / "_imitation_peer.py"
GRID = dict(rooms_per_side=3, room_size=5)
HOLDOUT = 10


def _experts(run: int, k: int) -> list[Expert]:
    w = true_weights(run)
    return [Expert(make_gridworld(100_000 * run + i, **GRID), w) for i in range(k)]


def _union(experts: list[Expert]) -> dict:
    """One dense MDP of K blocks, its features, start and the demonstrations' occupancy."""
    dense = [to_dense(ex.world.mdp) for ex in experts]
    h = max(planning_horizon(ex.world.mdp) for ex in experts) + 1
    n = sum(d.n_states for d in dense)
    a = dense[0].n_actions
    t = np.zeros((n, a, n))
    obs = np.zeros((n, dense[0].features.shape[1]))
    init = np.zeros(n)
    om = np.zeros(n)
    off = 0
    for d, ex in zip(dense, experts):
        m = d.n_states
        t[off : off + m, :, off : off + m] = d.transition
        obs[off : off + m] = d.features
        init[off : off + m] = d.initial / len(experts)
        path = ex.trajectory
        np.add.at(om, off + path, 1.0 / len(experts))
        om[off + d.absorbing] += (h - (path.size - 1)) / len(experts)
        off += m
    return {"T": t, "obs": obs, "init": init, "om": om, "h": h}


def _suboptimality(w: np.ndarray, run: int) -> float:
    subs = []
    for k in range(HOLDOUT):
        ex = Expert(make_gridworld(100_000 * run + 50_000 + k, **GRID), true_weights(run))
        v_star = path_return(ex.world.mdp, ex.trajectory, ex.reward)
        subs.append((v_star - path_return(ex.world.mdp, flat_plan(ex.world, w), ex.reward)) / abs(v_star))
    return float(np.mean(subs))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--mdps", type=int, nargs="+", default=[1, 5])
    ap.add_argument("--max-iter", type=int, default=1000, help="imitation's MCEIRL.train iterations (its default stopping rules apply)")
    ap.add_argument("--out", type=Path, default=Path("leaderboards/perf-imitation.md"))
    args = ap.parse_args()
    py = os.environ.get("HAL_IMITATION_PYTHON") or str(ROOT / ".venv-imitation" / "bin" / "python")
    if not Path(py).exists():
        print("imitation's venv is missing: run `make check-imitation`", file=sys.stderr)
        return 1
    cases = [(r, k) for k in args.mdps for r in range(args.runs)]
    arrays = {"n": np.array(len(cases)), "max_iter": np.array(args.max_iter)}
    ours = []
    for j, (run, k) in enumerate(cases):
        experts = _experts(run, k)
        u = _union(experts)
        for key in ("T", "obs", "init", "om"):
            arrays[f"{key}{j}"] = u[key] if key != "T" else u["T"]
        arrays[f"h{j}"] = np.array(u["h"])
        learner = MaxEntIRL()
        c0 = time.process_time()
        reward = learner.fit([PathDemo(ex.world.mdp, ex.trajectory) for ex in experts])
        ours.append((reward.w, time.process_time() - c0, learner.result_.iterations))
    with tempfile.TemporaryDirectory() as tmp:
        src, dst = Path(tmp) / "in.npz", Path(tmp) / "out.npz"
        np.savez(src, **arrays)
        subprocess.run([py, str(PEER), "fit", str(src), str(dst)], check=True)
        peer = dict(np.load(dst))
    flags = "".join(
        f" --{k} {v}" for k, v, d in (("runs", args.runs, 3), ("mdps", " ".join(map(str, args.mdps)), "1 5"), ("max-iter", args.max_iter, 1000)) if str(v) != str(d)
    )
    lines = [
        f"## MaxEnt IRL beside imitation's MCEIRL (`benchmarks/compare_imitation.py{flags}`)",
        "",
        f"19 x 19 gridworld (3 x 3 rooms of 5), expert trajectories of K training MDPs per run, {HOLDOUT} held-out MDPs, "
        "flat controller, Figure 2's suboptimality; mean and standard error over runs. CPU seconds per fit.",
        "",
        "| K training MDPs | runs | ours: suboptimality | imitation: suboptimality | ours: fit (s CPU) | imitation: fit (s CPU) | cosine(w_ours, w_imitation) | ours - imitation (paired) | within noise |",
        "|---:|---:|---:|---:|---:|---:|---:|---:|---|",
    ]
    for k in args.mdps:
        idx = [j for j, (_, kk) in enumerate(cases) if kk == k]
        so = [_suboptimality(ours[j][0], cases[j][0]) for j in idx]
        si = [_suboptimality(peer[f"w{j}"], cases[j][0]) for j in idx]
        cos = [float(ours[j][0] @ peer[f"w{j}"] / (np.linalg.norm(ours[j][0]) * np.linalg.norm(peer[f"w{j}"]) + 1e-300)) for j in idx]
        se = lambda v: float(np.std(v, ddof=1) / np.sqrt(len(v))) if len(v) > 1 else 0.0  # noqa: E731
        diff = [a - b for a, b in zip(so, si)]
        same = "yes" if abs(np.mean(diff)) < 2 * se(diff) or np.allclose(diff, 0.0) else "no"
        lines.append(
            f"| {k} | {len(idx)} | {np.mean(so):.4f} ± {se(so):.4f} | {np.mean(si):.4f} ± {se(si):.4f} | "
            f"{np.mean([ours[j][1] for j in idx]):.2f} | {np.mean([float(peer[f'seconds{j}']) for j in idx]):.2f} | {np.mean(cos):.3f} | "
            f"{np.mean(diff):+.4f} ± {se(diff):.4f} | {same} |"
        )
        print(f"K={k}: ours {[round(v, 4) for v in so]}, imitation {[round(v, 4) for v in si]}", file=sys.stderr)
    lines += ["", f"Run {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}; load average (1 min) {os.getloadavg()[0]:.2f}.", ""]
    text = "\n".join(lines)
    print(text)
    atomic_write_bytes(args.out, text.encode())
    return 0


if __name__ == "__main__":
    sys.exit(main())
