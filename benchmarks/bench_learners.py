"""Benchmark the learners and the Figure 2 sweeps; print a table and write leaderboards/perf-learners.md.

Rows:
- HAL fit on 10 training MDPs (room paths + as many greedy actions), flat AL fit on the same 10
  MDPs' full trajectories, and the QP solve time per constraint-generation iteration of each;
  the last QP of each fit solved both ways in the same run: handed to Clarabel directly (the
  default since issue 14) and built and solved by cvxpy (the reference; same solution).
- With ``--protocol``: the full-protocol Figure 2(b) and 2(c) sweeps (380 jobs), end to end (fits
  and held-out evaluation), with 1 and 2 worker processes and, if Ray is installed, on a local
  Ray with 2 CPUs; beside them the same sweep on 2 workers by the code from before issue 14 (the
  reference: ``hal_envs`` and ``hal_learn`` of commit REFERENCE_COMMIT, unpacked from git into a
  temporary folder and run in a child process; it gives the same rows). The target of issue 14
  (the full protocol on 2 workers within 30 s) is printed with met or MISSED. With
  ``--all-learners`` also the protocol with every learner of the harness (the Makefile's
  LEARNERS_2B / LEARNERS_2C) on 2 workers, without a target.

    python benchmarks/bench_learners.py [--protocol [--all-learners]] [--no-reference] [--out leaderboards/perf-learners.md]
"""

from __future__ import annotations

import sys
from pathlib import Path

# `python benchmarks/x.py` puts the script's folder, not the cwd, first on sys.path, so an editable
# install of another checkout would be what runs: this checkout's packages come first.
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import argparse
import importlib.util
import io
import os
import platform
import statistics
import subprocess
import tarfile
import tempfile
import time

import numpy as np

from hal_learn import HAL, FlatApprenticeship
from hal_learn._io import atomic_write_bytes
from hal_learn.experiments import gridworld as gw
from hal_learn.qp import solve_margin_qp
from hal_learn.runner import run_sweep

ROOT = Path(__file__).resolve().parents[1]
#: main just before issue 14's Figure 2 speed-up (its planner part does not touch the gridworld).
REFERENCE_COMMIT = "cd45ba6"
#: Target of issue 14: the full Figure 2(b) + 2(c) protocol on 2 workers (70.8 s before it).
PROTOCOL_TARGET_S = 30.0

# The child process that times the reference tree's sweep: a file of its own, so that the
# spawned workers re-import this little driver and not the benchmark.
_REFERENCE_DRIVER = """
import json, sys, tempfile, time
from pathlib import Path
from hal_learn.experiments import gridworld as gw
from hal_learn.runner import run_sweep
jobs = list({j.id: j for j in gw.fig2b_jobs(gw.FIG2B_FULL) + gw.fig2c_jobs(gw.FIG2C_FULL)}.values())
if __name__ == "__main__":
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        res = run_sweep(jobs, Path(tmp) / "rows.jsonl", backend="process", workers=int(sys.argv[1]), progress=False)
        seconds = time.perf_counter() - t0
    print(json.dumps({"seconds": seconds, "jobs": len(jobs), "failures": len(res.failures)}))
"""


def _fit_rows(repeats: int) -> list[tuple[str, str, str]]:
    demos, advice, flat = [], [], []
    for i in range(10):
        d, a = gw._hal_data(0, 0, i, "optimal")
        demos.append(d)
        advice.extend(a)
        flat.append(gw._flat_demo(0, 0, i))
    hal_t, hal_qp, hal_it, flat_t, flat_qp, flat_it = [], [], [], [], [], []
    hal_learner = flat_learner = None
    for _ in range(repeats):
        hal_learner = HAL()
        hal_learner.fit(demos, advice)
        r = hal_learner.result_
        hal_t.append(r.seconds)
        hal_qp.append(r.qp_seconds_per_iteration)
        hal_it.append(r.iterations)
        flat_learner = FlatApprenticeship()
        flat_learner.fit(flat)
        r = flat_learner.result_
        flat_t.append(r.seconds)
        flat_qp.append(r.qp_seconds_per_iteration)
        flat_it.append(r.iterations)
    med = statistics.median
    n_adv = len(advice)
    n_flat = sum(d.n_actions for d in flat)
    rows = [
        (f"HAL fit, 10 training MDPs ({sum(d.n_actions for d in demos)} room actions + {n_adv} greedy actions)", f"{med(hal_t):.3f} s", f"{med(hal_it):.0f} iterations"),
        ("HAL QP solve per iteration (Clarabel, problem data built directly)", f"{med(hal_qp) * 1e3:.1f} ms", ""),
        (f"Flat AL fit, same 10 MDPs ({n_flat} expert actions)", f"{med(flat_t):.3f} s", f"{med(flat_it):.0f} iterations"),
        ("Flat AL QP solve per iteration", f"{med(flat_qp) * 1e3:.1f} ms", ""),
    ]
    # The last QP of each fit, solved directly and through cvxpy (the reference), taking turns.
    for label, problem in (("HAL", _hal_problem(hal_learner, demos, advice)), ("flat AL", _flat_problem(flat_learner, flat))):
        fast, ref = [], []
        for _ in range(max(5, repeats)):
            for out, via in ((fast, False), (ref, True)):
                t0 = time.perf_counter()
                solve_margin_qp(*problem[0], **problem[1], via_cvxpy=via)
                out.append(time.perf_counter() - t0)
        rows.append(
            (f"{label}'s last QP ({problem[2]} rows): direct Clarabel / cvxpy (reference, same solution)",
             f"{med(fast) * 1e3:.1f} / {med(ref) * 1e3:.1f} ms", f"speed-up {med(ref) / med(fast):.1f}x")
        )
    return rows


def _hal_problem(learner: HAL, demos, advice):
    """(args, kwargs, rows) of the QP of HAL's last iteration, recomputed from its data."""
    return _replayed_problem(learner, demos, advice)


def _flat_problem(learner: FlatApprenticeship, demos):
    return _replayed_problem(learner._learner, demos, [])


def _replayed_problem(learner: HAL, demos, advice):
    """The fit run once more with its QP calls recorded (a FitResult keeps no constraint
    blocks): the arguments of its last QP."""
    import hal_learn.hal as hal_module

    seen: list[tuple] = []
    original = hal_module.solve_margin_qp

    def recording(n, low, high, **kw):
        seen.append(((n, low, high), kw))
        return original(n, low, high, **kw)

    hal_module.solve_margin_qp = recording
    try:
        learner.fit(demos, advice) if advice else learner.fit(demos)
    finally:
        hal_module.solve_margin_qp = original
    (n, low, high), kw = seen[-1]
    rows = (0 if low is None else low.n_rows) + (0 if high is None else high.n_rows)
    return (n, low, high), kw, rows


#: The learners of the all-learner protocol (the Makefile's LEARNERS_2B / LEARNERS_2C: the
#: paper's and the IRL baselines').
ALL_LEARNERS_2B = ("hal", "flat", "maxent", "projection", "bc")
ALL_LEARNERS_2C = ("hal", "high", "low", "flat", "maxent", "projection", "bc")


def _jobs(all_learners: bool = False):
    # Both figures share their reference jobs (same ids): run each once.
    b = gw.fig2b_jobs(gw.FIG2B_FULL, ALL_LEARNERS_2B if all_learners else None)
    c = gw.fig2c_jobs(gw.FIG2C_FULL, ALL_LEARNERS_2C if all_learners else None)
    return list({j.id: j for j in b + c}.values())


def _sweep_seconds(backend: str, workers: int, all_learners: bool = False) -> float:
    jobs = _jobs(all_learners)
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        res = run_sweep(jobs, Path(tmp) / "rows.jsonl", backend=backend, workers=workers, progress=False)
        seconds = time.perf_counter() - t0
    if res.failures:
        raise RuntimeError(f"{len(res.failures)} jobs failed on {backend}")
    return seconds


def _reference_sweep_seconds(workers: int) -> float | str:
    """The sweep by the code of REFERENCE_COMMIT on the process backend, or why not."""
    try:
        out = subprocess.run(["git", "-C", str(ROOT), "archive", "--format=tar", REFERENCE_COMMIT, "hal_envs", "hal_learn"],
                             capture_output=True, check=True)
    except (OSError, subprocess.CalledProcessError) as exc:
        return f"skipped: no git checkout with commit {REFERENCE_COMMIT} ({exc})"
    with tempfile.TemporaryDirectory() as tree:
        with tarfile.open(fileobj=io.BytesIO(out.stdout)) as tar:
            tar.extractall(tree, filter="data")
        driver = Path(tree) / "reference_sweep.py"
        driver.write_text(_REFERENCE_DRIVER)
        env = {**os.environ, "PYTHONPATH": tree}
        res = subprocess.run([sys.executable, str(driver), str(workers)], cwd=tree, env=env, capture_output=True, text=True)
    if res.returncode != 0:
        raise RuntimeError(f"the reference sweep failed: {res.stderr[-2000:]}")
    import json

    report = json.loads(res.stdout.strip().splitlines()[-1])
    if report["failures"]:
        raise RuntimeError(f"{report['failures']} reference jobs failed")
    return float(report["seconds"])


def _protocol_rows(reference: bool, all_learners: bool = False) -> tuple[list[tuple[str, str, str]], str]:
    rows = []
    n = len(_jobs())
    t1 = _sweep_seconds("process", 1)
    rows.append((f"Figure 2(b) + 2(c) full protocol ({n} jobs), 1 worker", f"{t1:.1f} s", "speed-up 1.00x"))
    t2 = _sweep_seconds("process", 2)
    status = "met" if t2 <= PROTOCOL_TARGET_S else "MISSED"
    rows.append(("Figure 2(b) + 2(c) full protocol, 2 workers", f"{t2:.1f} s",
                 f"speed-up {t1 / t2:.2f}x; target <= {PROTOCOL_TARGET_S:.0f} s: {status}"))
    t_ref = _reference_sweep_seconds(2) if reference else "skipped (--no-reference)"
    if isinstance(t_ref, float):
        rows.append((f"the same on 2 workers, code before issue 14 (commit {REFERENCE_COMMIT}; same rows)", f"{t_ref:.1f} s",
                     f"this tree is {t_ref / t2:.2f}x faster"))
    else:
        rows.append((f"the same on 2 workers, code before issue 14 (commit {REFERENCE_COMMIT})", "-", t_ref))
    if all_learners:
        ta = _sweep_seconds("process", 2, all_learners=True)
        rows.append((f"the full protocol with every learner ({len(_jobs(True))} jobs: 2(b) {','.join(ALL_LEARNERS_2B)}; "
                     f"2(c) {','.join(ALL_LEARNERS_2C)}), 2 workers", f"{ta:.1f} s", "no target (issue 14's is for the default learners)"))
    if importlib.util.find_spec("ray") is not None:
        tr = _sweep_seconds("ray", 2)
        rows.append(("Figure 2(b) + 2(c) full protocol, local Ray (2 CPUs, start-up included)", f"{tr:.1f} s", f"speed-up {t1 / tr:.2f}x"))
    else:
        rows.append(("Figure 2(b) + 2(c) full protocol, local Ray", "skipped", "ray not installed (pip install 'hal-gym[ray]')"))
    ref_text = f"{t_ref:.1f} s" if isinstance(t_ref, float) else "not measured"
    verdict = (f"Target (issue 14): the full Figure 2(b) + 2(c) protocol on 2 workers <= {PROTOCOL_TARGET_S:.0f} s: {status} "
               f"({t2:.1f} s; 1 worker {t1:.1f} s; the code before issue 14 on 2 workers {ref_text} in the same run).")
    return rows, verdict


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--protocol", action="store_true", help="also time the full Figure 2 sweeps (several minutes)")
    ap.add_argument("--no-reference", action="store_true", help="with --protocol: skip the sweep by the code before issue 14")
    ap.add_argument("--all-learners", action="store_true",
                    help="with --protocol: also time the protocol with every learner (Figure 2(b) " + ",".join(ALL_LEARNERS_2B)
                    + "; 2(c) " + ",".join(ALL_LEARNERS_2C) + "), 2 workers: hours, MaxEnt's fits on the 111 x 111 grid take minutes each")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--out", type=Path, default=Path("leaderboards/perf-learners.md"))
    args = ap.parse_args()
    load_before = os.getloadavg()[0]
    rows = _fit_rows(args.repeats)
    verdict = ""
    if args.protocol:
        more, verdict = _protocol_rows(reference=not args.no_reference, all_learners=args.all_learners)
        rows += more
    lines = [
        "## Learner performance (`benchmarks/bench_learners.py" + (" --protocol" if args.protocol else "") + "`)",
        "",
        "| benchmark | time | notes |",
        "|---|---:|---|",
        *[f"| {a} | {b} | {c} |" for a, b, c in rows],
        "",
        *([verdict, ""] if verdict else []),
        f"Machine: {platform.processor() or platform.machine()}; {os.cpu_count()} logical cores; Python {platform.python_version()}; "
        f"numpy {np.__version__}. Run {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}; medians of {args.repeats} fits. "
        f"Load average (1 min) {load_before:.2f} before, {os.getloadavg()[0]:.2f} after: a load above ~0.5 means other "
        "processes shared the 2 cores, so absolute times are upper bounds and the worker speed-ups are understated; "
        "compare rows of the same run.",
        "",
    ]
    text = "\n".join(lines)
    print(text)
    atomic_write_bytes(args.out, text.encode())
    return 0


if __name__ == "__main__":
    sys.exit(main())
