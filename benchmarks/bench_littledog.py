"""Benchmark of the simulated LittleDog: crossing times per gait profile, real-time factor, overhead.

For each board and gait profile ("fast", the default, and "slow", the first release's) the
crawl gait walks the same plan: the nominal crawl on the flat board and on procedural board 1
(difficulty 0.5), the expert's plan on the training and testing boards. Reported per row:
simulated crossing time, speed (goal distance / crossing time), falls, slips, wall time and the
real-time factor. The controller's overhead (gait state machine, trunk placement, IK, slip and
fall checks) is measured two ways: against the crossing's own ``mj_step`` calls, timed inside it
(the target is judged on this one: the same calls, so the machine's speed swings cancel), and
against a separate replay of the very same joint-target sequence with bare ``mj_step`` on the
same model (identical physics, but another run: on a virtual machine two runs of the same
physics differed by up to 35% at load 0.7, more than the controller's whole share), one core pinned
where the OS allows it, the fastest of the repetitions reported, in wall-clock time and in the
thread's CPU time (``time.thread_time``: on a shared machine other processes' work inflates the
first and not the second; the targets are judged on CPU time, which equals wall time when quiet). Prints a markdown table, checks the targets and writes
``leaderboards/perf-littledog.md``.

Targets: at least 100x real time for a crossing and controller overhead under 30% of bare
``mj_step`` (issue 5, kept under the faster gait, issue 12); the fast gait at least 6 cm/s on the
flat board and the expert's plan in at most 53 s on the testing board and 47 s on the training
board (1.5 times the paper's times; issue 12). Crossing times are simulated, so they do not
depend on the machine; only the wall-clock columns do.

    .venv/bin/python benchmarks/bench_littledog.py [--repeats 3] [--out leaderboards/perf-littledog.md]
"""

from __future__ import annotations

import sys
from pathlib import Path

# `python benchmarks/x.py` puts the script's folder, not the cwd, first on sys.path, so an editable
# install of another checkout would be what runs: this checkout's packages come first.
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import argparse
import math
import os
import platform
import time

import mujoco

from hal_envs._io import atomic_write_bytes
from hal_envs.quadruped.littledog import CrawlController, GaitParams, LittleDogSim, as_footsteps, nominal_footsteps
from hal_envs.quadruped.littledog import model as M
from hal_envs.quadruped.terrain import flat_board, procedural_board, testing_board, training_board

TIME_LIMIT = 300.0  # simulated s per crossing
PROFILES = ("fast", "slow")
TARGET_RTF = 100.0
TARGET_OVERHEAD = 0.30
TARGET_FLAT_CM_S = 6.0  # fast gait, nominal plan, flat board
TARGET_TIME = {"testing": 53.0, "training": 47.0}  # fast gait, expert plan (1.5 x the paper's)


def _crossing(sim: LittleDogSim, steps, params: GaitParams, record: bool):
    """Walk ``steps``; also the thread CPU time of the crossing's own ``mj_step`` calls.

    The loop is ``tick()`` spelled out (``act()``, the control period's physics, ``check_events()``;
    tests/test_controller_act.py holds the two equal) so that the physics can be timed inside the
    crossing: the controller's share is then measured on the same calls, and a slow spell of a
    shared or virtual machine inflates both parts alike (the bare replay below is a separate run).
    The two clock reads per tick count as controller time.
    """
    sim.reset()
    ctrl = CrawlController(sim, steps, params)
    board = sim.board
    m, d, n = sim.model, sim.data, params.control_decimation
    clock = time.thread_time
    ctrls = []
    crossing = math.nan
    physics = 0.0
    t0, c0 = time.perf_counter(), clock()
    while sim.time < TIME_LIMIT and not ctrl.fallen and not ctrl.idle:
        ctrl.act()
        if record:
            ctrls.append(d.ctrl.copy())
        c = clock()
        mujoco.mj_step(m, d, n)
        physics += clock() - c
        ctrl.check_events()
        if d.qpos[0] > board.goal_x:
            crossing = sim.time
            break
    wall, cpu = time.perf_counter() - t0, clock() - c0
    return (wall, cpu, physics), sim.time, crossing, ctrls, ctrl


def _replay(sim: LittleDogSim, ctrls, decimation: int) -> float:
    sim.reset()
    m, d = sim.model, sim.data
    t0, c0 = time.perf_counter(), time.thread_time()
    for c in ctrls:
        d.ctrl[:] = c
        for _ in range(decimation):
            mujoco.mj_step(m, d)
    return time.perf_counter() - t0, time.thread_time() - c0


def bench(board, steps, label: str, profile: str, repeats: int) -> dict:
    params = GaitParams.profile(profile)
    sim = LittleDogSim(board)
    _, _, crossing, ctrls, ctrl = _crossing(sim, steps, params, record=True)
    walls, bares, cpus, bare_cpus, inside = [], [], [], [], []
    sim_time = 0.0
    for _ in range(repeats):
        (wall, cpu, physics), sim_time, _, _, _ = _crossing(sim, steps, params, record=False)
        walls.append(wall)
        cpus.append(cpu)
        inside.append((cpu - physics) / physics)
        bw, bc = _replay(sim, ctrls, params.control_decimation)
        bares.append(bw)
        bare_cpus.append(bc)
    # the fastest repetition of each: on a shared machine other work only ever adds time
    wall, bare, cpu, bare_cpu = min(walls), min(bares), min(cpus), min(bare_cpus)
    ok = math.isfinite(crossing) and not ctrl.fallen
    return {
        "board": label,
        "profile": profile,
        "result": "crossed" if ok else f"stopped ({ctrl.events.fall_reason or 'walked the plan, short of the goal'})",
        "crossing_s": crossing,
        "cm_s": 100.0 * (board.goal_x - board.start_x) / crossing if ok else math.nan,
        "falls": ctrl.events.falls,
        "slips": ctrl.events.slips,
        "sim_s": sim_time,
        "wall_s": wall,
        "rtf": sim_time / wall,
        "bare_rtf": sim_time / bare,
        "overhead": (wall - bare) / bare,
        "cpu_rtf": sim_time / cpu,
        "cpu_bare_rtf": sim_time / bare_cpu,
        "cpu_overhead": (cpu - bare_cpu) / bare_cpu,
        # the controller's CPU over the crossing's own mj_step CPU, the smallest of the repetitions
        "inside_overhead": min(inside),
    }


def _targets(rows: list[dict]) -> list[str]:
    out = []
    # Judged on the thread's CPU time, which other processes on a shared machine do not inflate
    # (on a quiet machine it equals the wall time); the wall-clock figures are beside it.
    worst_rtf = min(r["cpu_rtf"] for r in rows)
    worst_ovh = max(r["inside_overhead"] for r in rows)
    out.append(f"- simulation speed >= {TARGET_RTF:.0f}x real time on every crossing (CPU time): slowest {worst_rtf:.0f}x "
               f"(wall clock {min(r['rtf'] for r in rows):.0f}x): {'met' if worst_rtf >= TARGET_RTF else 'missed'}")
    out.append(f"- controller overhead < {100 * TARGET_OVERHEAD:.0f}% of bare mj_step on every crossing (CPU time, "
               f"the crossing's own mj_step calls timed inside it): largest {100 * worst_ovh:.0f}% "
               f"(against a separate bare replay: CPU {100 * max(r['cpu_overhead'] for r in rows):.0f}%, wall clock "
               f"{100 * max(r['overhead'] for r in rows):.0f}%): {'met' if worst_ovh < TARGET_OVERHEAD else 'missed'}")
    fast = {r["board"].split(" ")[0]: r for r in rows if r["profile"] == "fast"}
    v = fast["flat"]["cm_s"]
    out.append(f"- fast gait on the flat board >= {TARGET_FLAT_CM_S:.0f} cm/s: {v:.2f} cm/s: "
               f"{'met' if v >= TARGET_FLAT_CM_S else 'missed'}")
    for name, limit in TARGET_TIME.items():
        t = fast[name]["crossing_s"]
        met = math.isfinite(t) and t <= limit
        out.append(f"- fast gait, expert's plan on the {name} board <= {limit:.0f} s: "
                   f"{t:.1f} s: {'met' if met else 'missed'}")
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3, help="timed repetitions per row (the fastest is reported)")
    ap.add_argument("--out", default="leaderboards/perf-littledog.md", help="markdown file to write")
    args = ap.parse_args()
    if args.repeats < 1:
        raise SystemExit("--repeats must be >= 1")
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    from hal_envs.quadruped.expert import expert_crossing

    cases = []
    flat = flat_board()
    cases.append((flat, nominal_footsteps(flat), "flat (2.3 m course), nominal crawl"))
    proc = procedural_board(1, 0.5)
    cases.append((proc, nominal_footsteps(proc), "procedural seed 1, difficulty 0.5, nominal crawl"))
    for board in (training_board(), testing_board()):
        cases.append((board, as_footsteps(expert_crossing(board), board), f"{board.name} board, expert's plan"))
    load0 = os.getloadavg()[0]
    rows = [bench(b, s, label, prof, args.repeats) for b, s, label in cases for prof in PROFILES]
    head = (
        "| board | gait | result | crossing (simulated s) | cm/s | falls | slips | wall s | x real time "
        "| bare mj_step x real time | controller overhead | x real time (CPU) | bare x real time (CPU) "
        "| controller overhead (CPU) | controller overhead (CPU, mj_step timed inside the crossing) |\n"
        "|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n"
    )
    body = "".join(
        f"| {r['board']} | {r['profile']} | {r['result']} | {r['crossing_s']:.1f} | {r['cm_s']:.2f} | {r['falls']} "
        f"| {r['slips']} | {r['wall_s']:.3f} | {r['rtf']:.0f} | {r['bare_rtf']:.0f} | {100 * r['overhead']:.0f}% "
        f"| {r['cpu_rtf']:.0f} | {r['cpu_bare_rtf']:.0f} | {100 * r['cpu_overhead']:.0f}% | {100 * r['inside_overhead']:.0f}% |\n"
        for r in rows
    )
    fast, slow = GaitParams.profile("fast"), GaitParams.profile("slow")
    setup = (
        f"timestep {M.TIMESTEP * 1e3:.0f} ms, Newton solver, {M.SOLVER_ITERATIONS} iterations / "
        f"{M.LS_ITERATIONS} line-search, implicitfast, pyramidal cones; contacts robot-vs-terrain only. "
        f"Control every {fast.control_decimation} steps (fast) / {slow.control_decimation} steps (slow). "
        f"Fastest of {args.repeats} runs (crossing and bare replay alternate), one core pinned; load average "
        f"at the start {load0:.1f}, at the end {os.getloadavg()[0]:.1f}. Machine: {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, "
        f"Python {platform.python_version()}, MuJoCo {mujoco.__version__}."
    )
    targets = _targets(rows)
    md = (
        "# LittleDog simulation speed and gait pace\n\n"
        "Generated by `benchmarks/bench_littledog.py`. Each row walks one plan with one gait profile "
        "(`GaitParams.profile(name)`): crossing times are simulated seconds until the trunk passes the goal "
        "line; the timing columns compare the crossing against bare `mj_step` replaying the same joint "
        "targets on the same model, in wall-clock time and in the thread's CPU time (what other processes on a "
        "shared machine do not inflate; the targets are judged on it), and, in the last column, the controller's "
        "CPU time against the crossing's own `mj_step` calls timed inside it (the overhead target is judged on "
        "this one: the same physics calls, where a separate replay differs from run to run by more than the "
        "controller's share).\n\n" + head + body + "\nTargets:\n\n" + "\n".join(targets) + "\n\n" + setup + "\n"
    )
    print(head + body)
    print("\n".join(targets))
    print(setup)
    out = Path(args.out)
    atomic_write_bytes(out, md.encode())
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
