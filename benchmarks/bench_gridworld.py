"""Gridworld performance benchmark: prints a markdown table and writes leaderboards/perf-gridworld.md.

Times, on the paper's 111 x 111 grid (10 x 10 rooms of 10 x 10 cells): building a world
(``make_gridworld``), undiscounted value iteration to convergence, the exact shortest-path
solver next to ``scipy.sparse.csgraph.dijkstra`` on the very same reversed graph (timed in the
same run), the hierarchical controller's plan (rooms, then a path in each room), the flat
plan, and ``env.step`` of ``hal/MultiRoomGrid-v0`` next to Gymnasium's ``FrozenLake-v1``
(both through ``gym.make``'s wrappers, and bare), measured in the same process. Every number is
the median over repeats of ``time.perf_counter`` intervals.

Run: ``python benchmarks/bench_gridworld.py`` (``--quick`` for fewer repeats, ``--out PATH``).
"""

from __future__ import annotations

import sys
from pathlib import Path

# `python benchmarks/x.py` puts the script's folder, not the cwd, first on sys.path, so an editable
# install of another checkout would be what runs: this checkout's packages come first.
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import argparse
import os
import platform
import statistics
import time

import gymnasium as gym
import numpy as np
import scipy
import scipy.sparse as sp
from scipy.sparse import csgraph

import hal_envs  # noqa: F401  (registers the hal/ ids)
from hal_envs.gridworld import flat_plan, hierarchical_plan, make_gridworld, room_mdp, true_weights
from hal_envs.tabular import shortest_path, value_iteration

from _common import cpu_model, median_time, table  # noqa: E402  (benchmarks/ is the script folder)

from hal_envs._io import atomic_write_bytes  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_OUT = ROOT / "leaderboards" / "perf-gridworld.md"
# Targets from issue 2.
VI_TARGET_MS = 20.0
DIJKSTRA_RATIO_TARGET = 2.0


def step_rates(envs: dict[str, gym.Env], n_steps: int, repeats: int, seed: int = 0) -> dict[str, float]:
    """Median steps per second of each env's step over one fixed random action sequence.

    An episode end triggers a reset inside the timed loop, as in training. The envs take turns
    within every repeat, so load from other jobs on a shared CPU hits them alike.
    """
    runs = {}
    for name, env in envs.items():
        actions = np.random.default_rng(seed).integers(0, env.action_space.n, size=n_steps).tolist()
        env.reset(seed=seed)

        def run(step=env.step, reset=env.reset, actions=actions) -> None:
            for a in actions:
                _, _, terminated, truncated, _ = step(a)
                if terminated or truncated:
                    reset()

        run()  # warm-up
        runs[name] = run
    times: dict[str, list[float]] = {name: [] for name in envs}
    for _ in range(repeats):
        for name, run in runs.items():
            t0 = time.perf_counter()
            run()
            times[name].append(time.perf_counter() - t0)
    return {name: n_steps / statistics.median(ts) for name, ts in times.items()}


def machine() -> str:
    model = cpu_model(platform.processor() or platform.machine())
    try:
        usable = len(os.sched_getaffinity(0))
    except AttributeError:
        usable = os.cpu_count()
    return (
        f"{model}; {os.cpu_count()} logical cores ({usable} usable by this process); "
        f"Python {platform.python_version()}; numpy {np.__version__}; scipy {scipy.__version__}; "
        f"gymnasium {gym.__version__}; {platform.system()} {platform.release()}"
    )


def run(quick: bool) -> tuple[list[tuple[str, str, str, str]], dict]:
    reps = 5 if quick else 21
    world = make_gridworld(0)
    w = true_weights(0)
    mdp = world.mdp
    r = world.features @ w
    rows: list[tuple[str, str, str, str]] = []

    t_build = median_time(lambda: make_gridworld(1), reps)
    rows.append(("make_gridworld (111 x 111, 10 360 states; layout cached)", f"{t_build * 1e3:.2f} ms", "-", "-"))

    vi = value_iteration(mdp, r)
    t_vi = median_time(lambda: value_iteration(mdp, r), reps)
    rows.append(
        (
            f"value_iteration to convergence ({vi.iterations} sweeps)",
            f"{t_vi * 1e3:.2f} ms",
            f"<= {VI_TARGET_MS:.0f} ms",
            "met" if t_vi * 1e3 <= VI_TARGET_MS else "MISSED",
        )
    )

    # The same reversed graph shortest_path builds (edge u -> v reversed, weight = cost of v),
    # prebuilt once so that scipy's time is the bare Dijkstra.
    indptr, indices, src = mdp._reverse_graph()
    graph = sp.csr_array((np.maximum(-r[src], 1e-300), indices, indptr), shape=(mdp.n_states, mdp.n_states))
    goals = mdp.terminal_states
    t_sp = median_time(lambda: shortest_path(mdp, r), reps)
    t_dij = median_time(
        lambda: csgraph.dijkstra(graph, directed=True, indices=goals, min_only=True, return_predecessors=True), reps
    )
    ratio = t_sp / t_dij
    rows.append(("shortest_path (exact; values + policy)", f"{t_sp * 1e3:.2f} ms", "-", "-"))
    rows.append(("scipy csgraph.dijkstra, same graph", f"{t_dij * 1e3:.2f} ms", "-", "-"))
    rows.append(
        (
            "shortest_path / dijkstra",
            f"{ratio:.2f}x",
            f"<= {DIJKSTRA_RATIO_TARGET:.0f}x",
            "met" if ratio <= DIJKSTRA_RATIO_TARGET else "MISSED",
        )
    )

    high = room_mdp(world)
    t_h = median_time(lambda: hierarchical_plan(world, w, high=high), reps)
    t_h_full = median_time(lambda: hierarchical_plan(world, w), reps)
    t_flat = median_time(lambda: flat_plan(world, w), reps)
    rows.append(("hierarchical_plan (room MDP given)", f"{t_h * 1e3:.2f} ms", "-", "-"))
    rows.append(("hierarchical_plan (incl. building the room MDP)", f"{t_h_full * 1e3:.2f} ms", "-", "-"))
    rows.append(("flat_plan (whole grid)", f"{t_flat * 1e3:.2f} ms", "-", "-"))

    n = 20_000 if quick else 100_000
    step_reps = 3 if quick else 7
    ours = gym.make("hal/MultiRoomGrid-v0")
    lake = gym.make("FrozenLake-v1")
    rates = step_rates({"ours": ours, "lake": lake, "ours_raw": ours.unwrapped, "lake_raw": lake.unwrapped}, n, step_reps)
    r_ours, r_lake, r_ours_raw, r_lake_raw = (rates[k] for k in ("ours", "lake", "ours_raw", "lake_raw"))
    rows.append(
        (
            "env.step, hal/MultiRoomGrid-v0 via gym.make",
            f"{r_ours / 1e3:.0f} k steps/s",
            ">= FrozenLake",
            "met" if r_ours >= r_lake else "MISSED",
        )
    )
    rows.append(("env.step, FrozenLake-v1 via gym.make", f"{r_lake / 1e3:.0f} k steps/s", "-", "-"))
    rows.append(
        (
            "env.step, MultiRoomGridEnv bare (unwrapped)",
            f"{r_ours_raw / 1e3:.0f} k steps/s",
            ">= FrozenLake bare",
            "met" if r_ours_raw >= r_lake_raw else "MISSED",
        )
    )
    rows.append(("env.step, FrozenLakeEnv bare (unwrapped)", f"{r_lake_raw / 1e3:.0f} k steps/s", "-", "-"))
    t_make = median_time(lambda: gym.make("hal/MultiRoomGrid-v0", mdp_seed=2), max(3, reps // 3))
    rows.append(("gym.make('hal/MultiRoomGrid-v0')", f"{t_make * 1e3:.1f} ms", "-", "-"))
    extra = dict(repeats=reps, step_repeats=step_reps, steps=n, nbytes=mdp.nbytes)
    return rows, extra


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repeats (a smoke run, not for the leaderboard)")
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help="markdown file to write")
    args = parser.parse_args(argv)
    load_before = os.getloadavg()[0]
    rows, extra = run(args.quick)
    load_after = os.getloadavg()[0]
    md = table(rows)
    print(md)
    stamp = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    doc = (
        "## Gridworld performance (`benchmarks/bench_gridworld.py`)\n\n"
        f"Paper grid: 111 x 111 cells, 10 360 states, TabularMDP.nbytes = {extra['nbytes'] / 2**20:.1f} MiB. "
        f"Medians over {extra['repeats']} repeats (solvers) and {extra['step_repeats']} x {extra['steps']} steps "
        "(env.step, random actions, resets inside the loop, the four envs taking turns); time.perf_counter.\n\n"
        f"{md}\n\n"
        f"Machine: {machine()}. Run {stamp}"
        f"{' (--quick)' if args.quick else ''}; 1-minute load average {load_before:.2f} before, "
        f"{load_after:.2f} after. The CPU is shared with other jobs: treat absolute times as upper "
        "bounds and compare rows of the same run.\n"
    )
    atomic_write_bytes(args.out, doc.encode())
    print(f"\nwrote {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
