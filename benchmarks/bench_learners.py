"""Benchmark the learners and the Figure 2 sweeps; print a table and write leaderboards/perf-learners.md.

Rows:
- HAL fit on 10 training MDPs (room paths + as many greedy actions), flat AL fit on the same 10
  MDPs' full trajectories, and the QP solve time per constraint-generation iteration of each.
- With ``--protocol``: the full-protocol Figure 2(b) and 2(c) sweeps, end to end (fits and
  held-out evaluation), with 1 and 2 worker processes and, if Ray is installed, on a local Ray
  with 2 CPUs; the speed-up is against 1 worker, measured in the same run.

    python benchmarks/bench_learners.py [--protocol] [--out leaderboards/perf-learners.md]
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from hal_learn import HAL, FlatApprenticeship
from hal_learn._io import atomic_write_bytes
from hal_learn.experiments import gridworld as gw
from hal_learn.runner import run_sweep


def _fit_rows(repeats: int) -> list[tuple[str, str, str]]:
    demos, advice, flat = [], [], []
    for i in range(10):
        d, a = gw._hal_data(0, 0, i, "optimal")
        demos.append(d)
        advice.extend(a)
        flat.append(gw._flat_demo(0, 0, i))
    hal_t, hal_qp, hal_it, flat_t, flat_qp, flat_it = [], [], [], [], [], []
    for _ in range(repeats):
        learner = HAL()
        learner.fit(demos, advice)
        r = learner.result_
        hal_t.append(r.seconds)
        hal_qp.append(r.qp_seconds_per_iteration)
        hal_it.append(r.iterations)
        learner = FlatApprenticeship()
        learner.fit(flat)
        r = learner.result_
        flat_t.append(r.seconds)
        flat_qp.append(r.qp_seconds_per_iteration)
        flat_it.append(r.iterations)
    med = statistics.median
    n_adv = len(advice)
    n_flat = sum(d.n_actions for d in flat)
    return [
        (f"HAL fit, 10 training MDPs ({sum(d.n_actions for d in demos)} room actions + {n_adv} greedy actions)", f"{med(hal_t):.3f} s", f"{med(hal_it):.0f} iterations"),
        ("HAL QP solve per iteration (cvxpy + CLARABEL)", f"{med(hal_qp) * 1e3:.1f} ms", ""),
        (f"Flat AL fit, same 10 MDPs ({n_flat} expert actions)", f"{med(flat_t):.3f} s", f"{med(flat_it):.0f} iterations"),
        ("Flat AL QP solve per iteration", f"{med(flat_qp) * 1e3:.1f} ms", ""),
    ]


def _sweep_seconds(backend: str, workers: int) -> float:
    # Both figures share their reference jobs (same ids): run each once.
    jobs = list({j.id: j for j in gw.fig2b_jobs(gw.FIG2B_FULL) + gw.fig2c_jobs(gw.FIG2C_FULL)}.values())
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        res = run_sweep(jobs, Path(tmp) / "rows.jsonl", backend=backend, workers=workers, progress=False)
        seconds = time.perf_counter() - t0
    if res.failures:
        raise RuntimeError(f"{len(res.failures)} jobs failed on {backend}")
    return seconds


def _n_jobs() -> int:
    return len({j.id for j in gw.fig2b_jobs(gw.FIG2B_FULL) + gw.fig2c_jobs(gw.FIG2C_FULL)})


def _protocol_rows() -> list[tuple[str, str, str]]:
    rows = []
    t1 = _sweep_seconds("process", 1)
    rows.append((f"Figure 2(b) + 2(c) full protocol ({_n_jobs()} jobs), 1 worker", f"{t1:.1f} s", "speed-up 1.00x"))
    t2 = _sweep_seconds("process", 2)
    rows.append(("Figure 2(b) + 2(c) full protocol, 2 workers", f"{t2:.1f} s", f"speed-up {t1 / t2:.2f}x; target < 300 s"))
    if importlib.util.find_spec("ray") is not None:
        tr = _sweep_seconds("ray", 2)
        rows.append(("Figure 2(b) + 2(c) full protocol, local Ray (2 CPUs, start-up included)", f"{tr:.1f} s", f"speed-up {t1 / tr:.2f}x"))
    else:
        rows.append(("Figure 2(b) + 2(c) full protocol, local Ray", "skipped", "ray not installed (pip install 'hal-gym[ray]')"))
    return rows


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--protocol", action="store_true", help="also time the full Figure 2 sweeps (several minutes)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--out", type=Path, default=Path("leaderboards/perf-learners.md"))
    args = ap.parse_args()
    load_before = os.getloadavg()[0]
    rows = _fit_rows(args.repeats)
    if args.protocol:
        rows += _protocol_rows()
    lines = [
        "## Learner performance (`benchmarks/bench_learners.py" + (" --protocol" if args.protocol else "") + "`)",
        "",
        "| benchmark | time | notes |",
        "|---|---:|---|",
        *[f"| {a} | {b} | {c} |" for a, b, c in rows],
        "",
        f"Machine: {platform.processor() or platform.machine()}; {os.cpu_count()} logical cores; Python {platform.python_version()}; "
        f"numpy {np.__version__}. Run {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}; medians of {args.repeats} fits. "
        f"Load average (1 min) {load_before:.2f} before, {os.getloadavg()[0]:.2f} after: a load above ~0.5 means other "
        "processes shared the 2 cores and the worker speed-ups are understated.",
        "",
    ]
    text = "\n".join(lines)
    print(text)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(args.out, text.encode())
    return 0


if __name__ == "__main__":
    sys.exit(main())
