"""Same-run A/B of the crawl controller's own CPU time: an earlier commit against the working tree.

``bench_littledog.py`` judges the overhead as (crossing - bare replay) / bare replay, two timings
taken apart; on a shared machine the two drift apart by more than a refactor's gain. Here each
crossing times its own ``mj_step`` calls (thread CPU time, the same wrapper in both versions), so
the controller's time is the tick loop less the physics inside it, of the very same crossing.
Child processes alternate between the two trees (``git archive REV`` unpacked in a temporary
directory, and the repository root), one core pinned where the OS allows; the fastest
repetition of each is reported (other work only ever adds time), with the median beside it.

    .venv/bin/python benchmarks/ab_controller.py --base REV [--boards flat,proc1,training,testing]
        [--rounds 4] [--repeats 5] [--profile fast]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BOARDS = ("flat", "proc1", "training", "testing")


def _child(board_name: str, repeats: int, profile: str) -> None:
    sys.path.insert(0, os.getcwd())
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    import mujoco

    from hal_envs.quadruped.littledog import CrawlController, GaitParams, LittleDogSim, as_footsteps, nominal_footsteps
    from hal_envs.quadruped.littledog import controller as C
    from hal_envs.quadruped.terrain import flat_board, procedural_board, testing_board, training_board

    if board_name in ("flat", "proc1"):
        board = flat_board() if board_name == "flat" else procedural_board(1, 0.5)
        steps = nominal_footsteps(board)
    else:
        from hal_envs.quadruped.expert import expert_crossing

        board = training_board() if board_name == "training" else testing_board()
        steps = as_footsteps(expert_crossing(board), board)
    physics = [0]
    step, clock = mujoco.mj_step, time.thread_time_ns

    def timed_step(m, d, nstep=1):
        t = clock()
        step(m, d, nstep)
        physics[0] += clock() - t

    class _Mujoco:  # the controller module's ``mujoco`` name, with mj_step timed
        mj_step = staticmethod(timed_step)

    C.mujoco = _Mujoco
    sim = LittleDogSim(board)
    params = GaitParams.profile(profile)
    runs = []
    for r in range(repeats + 1):  # the first one warms up (kernels loaded, caches filled)
        sim.reset()
        ctrl = CrawlController(sim, steps, params)
        physics[0] = 0
        t0 = clock()
        while sim.time < 300.0 and not ctrl.fallen and not ctrl.idle:
            ctrl.tick()
            if sim.data.qpos[0] > board.goal_x:
                break
        total = clock() - t0
        if r:
            runs.append(((total - physics[0]) / 1e9, physics[0] / 1e9))
    print(json.dumps({"sim_s": sim.time, "runs": runs}))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", required=True, help="git revision to compare the working tree against")
    ap.add_argument("--boards", default=",".join(BOARDS), help=f"comma-separated, of {', '.join(BOARDS)}")
    ap.add_argument("--rounds", type=int, default=4, help="alternating pairs of child processes per board")
    ap.add_argument("--repeats", type=int, default=5, help="timed crossings per child process")
    ap.add_argument("--profile", default="fast", help="gait profile (GaitParams.profile)")
    ap.add_argument("--child", default=None, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        _child(args.child, args.repeats, args.profile)
        return
    boards = args.boards.split(",")
    bad = [b for b in boards if b not in BOARDS]
    if bad or args.rounds < 1 or args.repeats < 1:
        raise SystemExit(f"--boards must be of {BOARDS} (got {bad}); --rounds and --repeats >= 1")
    with tempfile.TemporaryDirectory(prefix="ab-controller-") as tmp:
        archive = subprocess.run(["git", "-C", str(ROOT), "archive", args.base], capture_output=True, check=True).stdout
        subprocess.run(["tar", "-x", "-C", tmp], input=archive, check=True)
        trees = {f"base ({args.base})": tmp, "working tree": str(ROOT)}
        print(f"load average at the start {os.getloadavg()[0]:.2f}")
        print("| board | version | controller CPU ms (fastest / median) | mj_step CPU ms (fastest) "
              "| controller overhead (fastest / median) |\n|---|---|---:|---:|---:|")
        for board in boards:
            res = {k: [] for k in trees}
            for i in range(args.rounds):
                for k in (list(trees) if i % 2 == 0 else list(trees)[::-1]):
                    out = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "ab_controller.py"), "--base", "-",
                                          "--child", board, "--repeats", str(args.repeats), "--profile", args.profile],
                                         cwd=trees[k], capture_output=True, text=True)
                    if out.returncode:
                        raise SystemExit(f"{k}, {board}: child failed:\n{out.stderr[-3000:]}")
                    res[k] += json.loads(out.stdout.strip().splitlines()[-1])["runs"]
            for k, runs in res.items():
                ctl, phys = [c for c, _ in runs], [p for _, p in runs]
                ratio = statistics.median(c / p for c, p in runs)
                print(f"| {board} | {k} | {1e3 * min(ctl):.1f} / {1e3 * statistics.median(ctl):.1f} | {1e3 * min(phys):.0f} "
                      f"| {100 * min(ctl) / min(phys):.1f}% / {100 * ratio:.1f}% |", flush=True)
        print(f"load average at the end {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
