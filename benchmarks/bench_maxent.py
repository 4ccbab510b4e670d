"""Benchmark MaxEnt IRL against imitation's dense MCE-IRL; write leaderboards/perf-maxent.md.

Targets (issue 18), each computed and marked met / missed here:

1. MaxEnt per iteration on the paper's 111 x 111 grid >= 500x faster than imitation's dense
   MCE-IRL per iteration. One iteration of either is one objective + gradient: a backward
   (soft values) and a forward (occupancy) pass over a demonstration's MDP at the planning
   horizon. imitation's dense code cannot run there (a 3.4 GB tensor; the issue measured 118 s
   per iteration on a quiet machine), so it is timed on grids it can hold, in its own venv
   (``make check-imitation``), and extrapolated: its work is one dense (S, A, S) x (S,)
   product per step and pass, so time ~ H x S^2; the constant is fitted on the largest grid
   measured. Both the extrapolation and the issue's 118 s are compared with our measured time.
2. Peak memory of a MaxEntIRL fit on the 111 x 111 grid (tracemalloc: numpy's allocations)
   < 100 MB.
3. A full Figure 2(b) MaxEnt series within 2x the wall time of flat AL's: the same jobs
   (10 runs x 7 budgets, evaluation included) timed in this process (``--series``), flat AL's
   and MaxEnt's job of each (run, budget) one after the other so both see the same load, after
   the MDPs every job reads have been built once (the harness caches them per process, so
   whichever learner ran first would otherwise pay for both); or read from a sweep's rows file
   where both learners ran interleaved under the same load
   (``--rows leaderboards/gridworld-fig2b.rows.jsonl``). ``--runs N`` times the first N runs
   only (a partial series, labelled so). The timed series also says where each learner's time
   goes: inside its fit against data and scoring (the same 25 held-out plans for both), and
   MaxEnt's number of backward + forward passes (evaluations x demonstrations) and their cost.

Also measured: the compiled kernel against the numpy log-space reference on the same
evaluation (the kernel's speed-up), and the kernel's one-off JIT cost: compiling in a fresh
cache (first use after an install) and loading the cached machine code (every later process).

    python benchmarks/bench_maxent.py [--series [--runs N] | --rows FILE] [--out leaderboards/perf-maxent.md]
"""

from __future__ import annotations

import sys
from pathlib import Path

# `python benchmarks/x.py` puts the script's folder, not the cwd, first on sys.path, so an editable
# install of another checkout would be what runs: this checkout's packages come first.
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import argparse
import json
import os
import platform
import statistics
import subprocess
import tempfile
import time
import tracemalloc

import numpy as np

from hal_envs._io import atomic_write_bytes
from hal_envs.gridworld import Expert, make_gridworld, true_weights
from hal_envs.tabular import to_dense
from hal_learn.advice import PathDemo
from hal_learn.maxent import MaxEntIRL, demo_problem, maxent_objective

ROOT = Path(__file__).resolve().parents[1]
PEER = ROOT / "benchmarks" / "_imitation_peer.py"
#: imitation's per-iteration time on the 111 x 111 grid, quiet machine (issue 18).
ISSUE_IMITATION_S = 118.0
SPEED_TARGET = 500.0
MEMORY_TARGET_MB = 100.0
SERIES_TARGET = 2.0
#: Grids imitation's dense code is timed on: (rooms per side, room size); the largest holds a
#: 0.2 GB tensor (5 x 5 rooms, 2 581 dense states).
PEER_GRIDS = ((3, 10), (4, 10), (5, 10))


def _demo(rooms: int = 10, size: int = 10, seed: int = 0) -> PathDemo:
    world = make_gridworld(seed, rooms_per_side=rooms, room_size=size)
    ex = Expert(world, true_weights(0))
    return PathDemo(world.mdp, ex.trajectory, name=f"{rooms}x{size}")


def _our_iteration(demo: PathDemo, repeats: int, backend: str = "auto") -> tuple[float, float, int, int]:
    """Median CPU and wall seconds of one objective + gradient evaluation, and H, S."""
    p = demo_problem(demo)
    w = 0.3 * true_weights(0)
    cpu, wall = [], []
    maxent_objective(w, [p], backend=backend)
    for _ in range(repeats):
        c0, t0 = time.process_time(), time.perf_counter()
        maxent_objective(w, [p], backend=backend)
        cpu.append(time.process_time() - c0)
        wall.append(time.perf_counter() - t0)
    return statistics.median(cpu), statistics.median(wall), p.horizon, demo.mdp.n_states


_JIT_PROBE = (
    "import time; t0 = time.perf_counter();"
    "import numpy as np;"
    "from hal_envs.gridworld import Expert, make_gridworld, true_weights;"
    "from hal_learn.advice import PathDemo;"
    "from hal_learn.maxent import demo_problem, maxent_objective;"
    "w = make_gridworld(0, rooms_per_side=2, room_size=3);"
    "p = demo_problem(PathDemo(w.mdp, Expert(w, true_weights(0)).trajectory));"
    "t1 = time.perf_counter(); maxent_objective(0.3 * true_weights(0), [p], backend='numba');"
    "print(time.perf_counter() - t1)"
)


def _jit_seconds() -> tuple[float, float] | None:
    """Seconds of the kernel's first call in a fresh process: with an empty numba cache
    (compilation) and again with the cache it left (loading machine code)."""
    try:
        import numba  # noqa: F401
    except ImportError:
        return None
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache, "PYTHONPATH": str(ROOT)}
        out = [float(subprocess.run([sys.executable, "-c", _JIT_PROBE], env=env, capture_output=True, text=True, check=True, cwd=ROOT).stdout) for _ in range(2)]
    return out[0], out[1]


def _imitation_python() -> str | None:
    env = os.environ.get("HAL_IMITATION_PYTHON")
    cand = ROOT / ".venv-imitation" / "bin" / "python"
    return env or (str(cand) if cand.exists() else None)


def _peer_times(grids) -> list[tuple[int, int, int, float]] | None:
    """(rooms, S, H, CPU seconds) of imitation's mce_occupancy_measures, or None without its venv."""
    py = _imitation_python()
    if py is None:
        return None
    arrays, meta = {}, []
    for k, (rooms, size) in enumerate(grids):
        demo = _demo(rooms, size)
        p = demo_problem(demo)
        dense = to_dense(demo.mdp, max_bytes=2**31)
        # The horizon imitation needs for the same paths: ours plus its extra last decision.
        arrays[f"T{k}"], arrays[f"init{k}"] = dense.transition, dense.initial
        arrays[f"r{k}"], arrays[f"h{k}"] = dense.reward(0.3 * true_weights(0)), np.array(p.horizon + 1)
        meta.append((rooms, dense.n_states, p.horizon))
    with tempfile.TemporaryDirectory() as tmp:
        src, dst = Path(tmp) / "in.npz", Path(tmp) / "out.npz"
        np.savez(src, n=np.array(len(grids)), repeats=np.array(3), **arrays)
        subprocess.run([py, str(PEER), "time", str(src), str(dst)], check=True, timeout=3600)
        z = np.load(dst)
        return [(r, s, h, float(z[f"seconds{k}"])) for k, (r, s, h) in enumerate(meta)]


def _fit_memory() -> tuple[float, float, int, float]:
    """Peak traced MB, seconds, evaluations and seconds per evaluation of a MaxEntIRL fit on
    the 111 x 111 grid (one full demonstration)."""
    from hal_learn import maxent

    demo = _demo()
    learner = MaxEntIRL()
    # The kernel's scratch array is kept per process: drop the one the timings above left, so
    # the fit allocates (and the peak counts) its own.
    maxent._WORK.clear()
    tracemalloc.start()
    learner.fit([demo])
    peak = tracemalloc.get_traced_memory()[1] / 2**20
    tracemalloc.stop()
    res = learner.result_
    return peak, res.seconds, res.evaluations, res.seconds_per_evaluation


def _series_from_rows(path: Path) -> tuple[float, float, int, int]:
    """Summed job seconds of flat AL's and MaxEnt's Figure 2(b) rows (same sweep, same load)."""
    totals = {"flat": 0.0, "maxent": 0.0}
    counts = {"flat": 0, "maxent": 0}
    for line in path.read_text().splitlines():
        row = json.loads(line)
        m = row.get("kwargs", {}).get("method")
        if row.get("status") == "ok" and m in totals and row["id"].startswith("fig2b/"):
            totals[m] += float(row["seconds"])
            counts[m] += 1
    return totals["flat"], totals["maxent"], counts["flat"], counts["maxent"]


def _series_timed(runs: int) -> tuple[float, float, int, int, float, float, dict]:
    """Wall and CPU seconds of flat AL's and MaxEnt's Figure 2(b) jobs, interleaved per
    (run, budget), after building every MDP they read (and the kernel's first call) once; and
    where each learner's time went (fit against data and scoring; MaxEnt's passes)."""
    from hal_learn.experiments import gridworld as gw

    p = gw.FIG2B_FULL
    jobs = [j for j in gw.fig2b_jobs(p, ["flat", "maxent"]) if j.kwargs.get("method") in ("flat", "maxent") and j.kwargs["run"] < runs]
    for run in range(runs):  # warm the per-process caches both learners share
        gw._flat_budget(p.seed, run, max(p.xs))
        gw._holdout_optima(p.seed, run, p.holdout)
    _our_iteration(_demo(2, 3), 1)
    wall = {"flat": 0.0, "maxent": 0.0}
    cpu = {"flat": 0.0, "maxent": 0.0}
    count = {"flat": 0, "maxent": 0}
    # fit: wall seconds inside learner.fit; passes: MaxEnt's evaluations x demonstrations (one
    # backward + forward pass each), iterations: the fit's iterations.
    split = {m: {"fit": 0.0, "passes": 0, "iterations": 0} for m in wall}
    for j in jobs:
        m = j.kwargs["method"]
        c0, t0 = time.process_time(), time.perf_counter()
        row = gw.fig2b_job(**j.kwargs)
        wall[m] += time.perf_counter() - t0
        cpu[m] += time.process_time() - c0
        count[m] += 1
        split[m]["fit"] += float(row["fit_seconds"])
        split[m]["iterations"] += int(row["iterations"])
        if m == "maxent":
            split[m]["passes"] += int(row["evaluations"]) * int(row["training_mdps"])
    return wall["flat"], wall["maxent"], count["flat"], count["maxent"], cpu["flat"], cpu["maxent"], split


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--series", action="store_true", help="time both full Figure 2(b) series here (tens of minutes)")
    ap.add_argument("--rows", type=Path, default=None, help="read the series times from a sweep's rows file instead")
    ap.add_argument("--runs", type=int, default=10, help="with --series: time the first N runs (10: the full series)")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--out", type=Path, default=Path("leaderboards/perf-maxent.md"))
    args = ap.parse_args()
    load0 = os.getloadavg()[0]
    rows: list[tuple[str, str, str, str]] = []
    cpu, wall, h, s = _our_iteration(_demo(), args.repeats)
    rows.append((f"MaxEnt iteration (objective + gradient), 111 x 111 grid, {s} states, H = {h}", f"{cpu:.3f} s CPU ({wall:.3f} s wall)", "-", "-"))
    ref_cpu, ref_wall, _, _ = _our_iteration(_demo(), max(1, args.repeats // 2), backend="numpy")
    rows.append(("the same with the numpy log-space reference (backend='numpy')", f"{ref_cpu:.3f} s CPU ({ref_wall:.3f} s wall)", "-", f"compiled kernel {ref_cpu / cpu:.1f}x faster"))
    jit = _jit_seconds()
    if jit is None:
        rows.append(("compiled kernel", "numba not installed", "-", "the numpy reference ran"))
    else:
        rows.append(("kernel's first call in a new process: compiling (empty numba cache)", f"{jit[0]:.2f} s", "-", "once per install"))
        rows.append(("kernel's first call in a new process: loading the cached code", f"{jit[1]:.2f} s", "-", "once per process (each sweep worker)"))
    ratio = ISSUE_IMITATION_S / cpu
    rows.append(("imitation dense MCE-IRL iteration, 111 x 111 (issue 18, quiet machine)", f"{ISSUE_IMITATION_S:.0f} s", "-", "-"))
    rows.append(("speed-up against the issue's 118 s", f"{ratio:.0f}x", f">= {SPEED_TARGET:.0f}x", "met" if ratio >= SPEED_TARGET else "MISSED"))
    peer = _peer_times(PEER_GRIDS)
    if peer is None:
        rows.append(("imitation dense MCE-IRL, measured", "skipped", "-", "run `make check-imitation` to build its venv"))
    else:
        for rooms, n, hh, sec in peer:
            ours = _our_iteration(_demo(rooms, 10), 3)[0]
            rows.append((f"imitation mce_occupancy_measures, {rooms} x {rooms} rooms ({n} dense states, H = {hh + 1}); ours {ours * 1e3:.1f} ms", f"{sec:.3f} s CPU", "-", f"{sec / ours:.0f}x ours"))
        rooms, n, hh, sec = peer[-1]
        extrap = sec * (h / hh) * ((s + 1) / n) ** 2
        rows.append((f"imitation extrapolated to 111 x 111 (x H ratio x S^2 ratio from {rooms} x {rooms} rooms)", f"{extrap:.0f} s", "-", "-"))
        r2 = extrap / cpu
        rows.append(("speed-up against the extrapolation", f"{r2:.0f}x", f">= {SPEED_TARGET:.0f}x", "met" if r2 >= SPEED_TARGET else "MISSED"))
    peak, secs, evals, per = _fit_memory()
    rows.append((f"MaxEntIRL.fit, 111 x 111, one demonstration ({evals} evaluations, {per:.3f} s each)", f"{secs:.2f} s", "-", "-"))
    rows.append(("peak memory of that fit (tracemalloc)", f"{peak:.1f} MB", f"< {MEMORY_TARGET_MB:.0f} MB", "met" if peak < MEMORY_TARGET_MB else "MISSED"))
    rows.append(("dense S x A x S tensor of the same grid (imitation's input)", f"{(s + 1) ** 2 * 4 * 8 / 2**20:.0f} MB", "-", "-"))
    series, split = None, None
    if args.rows is not None:
        series = _series_from_rows(args.rows) + (f"summed job times in {args.rows.name} (same sweep, interleaved)",)
    elif args.series:
        wf, wm, nf, nm, cf, cm, split = _series_timed(args.runs)
        part = "full series" if args.runs >= 10 else f"first {args.runs} of 10 runs"
        series = (wf, wm, nf, nm, f"{part}, interleaved per (run, budget) in this process; CPU {cf:.1f} s vs {cm:.1f} s, {cm / cf:.2f}x")
    if series is not None:
        t_flat, t_me, n_flat, n_me, how = series
        r3 = t_me / t_flat if t_flat else float("inf")
        rows.append((f"Figure 2(b) series, flat AL ({n_flat} jobs; {how})", f"{t_flat:.1f} s", "-", "-"))
        rows.append((f"Figure 2(b) series, MaxEnt IRL ({n_me} jobs)", f"{t_me:.1f} s", "-", "-"))
        rows.append(("MaxEnt series / flat AL series (wall)", f"{r3:.2f}x", f"<= {SERIES_TARGET:.0f}x", "met" if r3 <= SERIES_TARGET else "MISSED"))
    if split is not None:
        # Where the time goes: the same scoring (25 held-out plans) and data for both learners,
        # so the gap is the fits; MaxEnt's fit is its passes (evaluations x demonstrations).
        for m, label, wall_m in (("flat", "flat AL", t_flat), ("maxent", "MaxEnt IRL", t_me)):
            sp = split[m]
            rows.append((f"  {label}: inside fit / data and scoring", f"{sp['fit']:.1f} s / {wall_m - sp['fit']:.1f} s", "-", f"{sp['iterations']} iterations"))
        sp = split["maxent"]
        if sp["passes"]:
            rows.append(("  MaxEnt IRL: backward + forward passes (evaluations x demonstrations)", f"{sp['passes']}", "-", f"{1e3 * sp['fit'] / sp['passes']:.1f} ms wall each"))
    lines = [
        "## MaxEnt IRL performance (`benchmarks/bench_maxent.py" + (" --series" if args.series else "") + (f" --runs {args.runs}" if args.series and args.runs < 10 else "") + (f" --rows {args.rows}" if args.rows else "") + "`)",
        "",
        "One iteration = one objective and gradient: a soft value (backward) and occupancy (forward)",
        "pass per demonstration at the planning horizon. CPU seconds (time.process_time) are quoted",
        "where the machine is shared, since wall time then mostly measures the other processes.",
        "",
        "| benchmark | median | target | status |",
        "|---|---:|---|---|",
        *[f"| {a} | {b} | {c} | {d} |" for a, b, c, d in rows],
        "",
        f"Machine: {platform.processor() or platform.machine()}; {os.cpu_count()} logical cores; Python {platform.python_version()}; "
        f"numpy {np.__version__}. Run {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}. Load average (1 min) {load0:.2f} before, "
        f"{os.getloadavg()[0]:.2f} after.",
        "",
    ]
    text = "\n".join(lines)
    print(text)
    atomic_write_bytes(args.out, text.encode())
    return 0


if __name__ == "__main__":
    sys.exit(main())
