"""Advice studio benchmark: how long a person waits for each interaction; writes
leaderboards/perf-studio.md.

Each row is the round trip of one request through the studio's ASGI app (Starlette's
TestClient, in process: JSON parsing, validation, the session's work, the state the page
redraws), on the training board with the synthetic expert's advice given as a person would
give it through the page (its body path drawn as one stroke, its 20 corrections clicked). The
target (issue 16): an interaction that refits and replans answers in under 2 s on 2 cores.
Two Learn rows: "new body path" (the learned body path is one the session has not planned
footsteps on, so the footstep problem and its candidates are built) and "same body path"
(a Learn after one more correction, where the cached footstep problem serves). Beside them, in
the same run, the two things a Learn is made of, called directly: ``HAL.fit`` on the same
advice and a warm ``plan_crossing`` (the planner alone, which issue 14 is to speed up).

Run: ``python benchmarks/bench_studio.py`` (``--quick`` for fewer repeats, ``--out PATH``,
``--no-walk`` to skip the MuJoCo row).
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
import tempfile
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
from starlette.testclient import TestClient  # noqa: E402

from hal_envs.quadruped import terrain  # noqa: E402
from hal_envs.quadruped.bodypath import body_path_model  # noqa: E402
from hal_envs.quadruped.expert import expert_body_path, footstep_corrections  # noqa: E402
from hal_envs.quadruped.planner import plan_crossing  # noqa: E402
from hal_learn import HAL  # noqa: E402
from hal_learn.experiments import quadruped as q  # noqa: E402
from hal_learn._io import atomic_write_bytes  # noqa: E402
from hal_learn.studio import create_app  # noqa: E402
from hal_learn.studio.terrain import STRIP_FRAMES  # noqa: E402

from _common import cpu_model, table  # noqa: E402  (benchmarks/ is the script folder)

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_OUT = ROOT / "leaderboards" / "perf-studio.md"
#: Issue 16: an interaction that refits and replans answers in under 2 s on 2 cores.
LEARN_TARGET_S = 2.0


#: CPU seconds (this process, all threads) of each timed row, by the wall median it belongs to.
CPU: dict[float, float] = {}


def timed(fn, repeats: int, before=None) -> float:
    """Median wall time of fn() over repeats, running before() (untimed) ahead of each; the
    median CPU time of the same calls (this process, all threads: the TestClient runs the app
    here) is kept in CPU. CPU time is less sensitive to other jobs than wall time, but not
    immune: on a shared virtual machine it grows too."""
    times, cpu = [], []
    for _ in range(repeats):
        if before is not None:
            before()
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        times.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    wall = float(np.median(times))
    CPU[wall] = float(np.median(cpu))
    return wall


def ok(r) -> None:
    if r.status_code != 200:
        raise RuntimeError(f"{r.request.url.path}: {r.status_code} {r.text}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="3 repeats instead of 7")
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT)
    ap.add_argument("--no-walk", action="store_true")
    args = ap.parse_args()
    n = 3 if args.quick else 7
    load0 = os.getloadavg()[0]
    board = terrain.training_board()
    states = expert_body_path(board)
    xy = body_path_model(board).path_xy(states).tolist()
    corr = footstep_corrections(board, None, q.N_CORRECTIONS, plan=plan_crossing(board))
    rows = []
    with tempfile.TemporaryDirectory(prefix="bench-studio-") as tmp:
        t0 = time.perf_counter()
        with TestClient(create_app(tmp, warm=False)) as c:
            ok(c.get("/api/terrain"))
            t_open = time.perf_counter() - t0
            session = c.app.state.sessions.terrain()
            pid = c.get("/api/terrain").json()["state"]["plan_id"]
            t_body = timed(lambda: ok(c.post("/api/terrain/body-path", json={"points": xy})), n)
            t_cand = timed(lambda: ok(c.post("/api/terrain/candidates", json={"plan_id": pid, "step": int(corr[0].step)})), n)
            for k in corr:
                ok(c.post("/api/terrain/correction", json={"plan_id": pid, "step": int(k.step), "foothold": k.expert_position[:2].tolist()}))
            # The last correction, re-given (a second click at a step replaces the first: same advice).
            last = corr[-1]
            t_corr = timed(lambda: ok(c.post("/api/terrain/correction", json={"plan_id": pid, "step": int(last.step), "foothold": last.expert_position[:2].tolist()})), n)

            def reset():
                ok(c.post("/api/terrain/reset"))
                session._problems.clear()  # the learned body path's footsteps: not planned yet

            t_learn_new = timed(lambda: ok(c.post("/api/terrain/learn")), n, before=reset)
            t_learn_same = timed(lambda: ok(c.post("/api/terrain/learn")), n)
            fit = c.get("/api/terrain").json()["state"]["fit"]
            w = session.weights.copy()
            demos, advice = [session.body_demo], list(session.corrections)
            t_fit = timed(lambda: HAL(mode="both").fit(demos, advice), n)
            plan_crossing(board, w)
            t_plan = timed(lambda: plan_crossing(board, w), n)
            t_walk = None
            if not args.no_walk:
                t0 = time.perf_counter()
                r = c.post("/api/terrain/walk")
                ok(r)
                t_walk = time.perf_counter() - t0
                walk = r.json()["result"]["walk"]
            ok(c.get("/api/gridworld"))
            from hal_envs.gridworld import Expert, make_gridworld, true_weights

            ex = Expert(make_gridworld(0), true_weights(0))
            lay = ex.world.layout
            ok(c.post("/api/gridworld/room-path", json={"rooms": ex.optimal_room_path.tolist()}))
            for g in ex.greedy_advice(ex.optimal_room_path.size - 1, np.random.default_rng(0)):
                ok(c.post("/api/gridworld/greedy", json={"state": lay.state_cell[g.state].tolist(), "chosen": lay.state_cell[g.chosen].tolist()}))
            t_grid = timed(lambda: ok(c.post("/api/gridworld/learn")), n)
    load1 = os.getloadavg()[0]

    def fmt(t: float) -> str:
        return f"{t * 1e3:.0f} ms" if t < 10 else f"{t:.1f} s"

    def ms(t: float) -> str:
        return fmt(t) + (f" (CPU {fmt(CPU[t])})" if t in CPU else "")

    def status(t: float) -> str:
        return "met" if t < LEARN_TARGET_S else "MISSED"

    rows = [
        ("open the page: first state of the training board (board caches cold, first plan)", ms(t_open), "-", "-"),
        (f"draw the body path (one stroke, {len(xy)} points: snap, validate, save)", ms(t_body), "-", "-"),
        ("pick a footstep (its 49 candidates, feasibility, rewards)", ms(t_cand), "-", "-"),
        ("click a foothold (GreedyAdvice vs the other feasible candidates, save)", ms(t_corr), "-", "-"),
        (f"Learn, new body path (HAL fit on 1 path + {len(corr)} corrections, replan incl. candidates; "
         f"{t_learn_new / t_plan:.2f}x plan_crossing)", ms(t_learn_new), "< 2 s", status(t_learn_new)),
        (f"Learn, same body path (the session's cached footstep problem; {t_learn_same / t_plan:.2f}x plan_crossing)",
         ms(t_learn_same), "< 2 s", status(t_learn_same)),
        (f"  reference: HAL.fit alone on the same advice ({fit['iterations']} QP iterations)", ms(t_fit), "-", "-"),
        ("  reference: plan_crossing alone, warm (the planner, issue 14)", ms(t_plan), "-", "-"),
        ("gridworld Learn (HAL on a room path + 18 greedy cells, evaluate on 6 worlds)", ms(t_grid), "< 2 s", status(t_grid)),
    ]
    if t_walk is not None:
        outcome = f"crossed in {walk['crossing_time']} s simulated" if walk["success"] else ("fell" if walk["fell"] else "stopped short")
        rows.append((f"Walk (MuJoCo crossing + {STRIP_FRAMES}-frame strip; {outcome})", ms(t_walk), "-", "-"))
    lines = [
        "## Advice studio response times (`benchmarks/bench_studio.py`)",
        "",
        f"Round trips through the studio's ASGI app (in process), training board, the synthetic expert's advice given as "
        f"through the page. Medians over {n} repeats; time.perf_counter; all cores.",
        "",
        table(rows),
        "",
        f"Machine: {cpu_model(platform.processor() or 'unknown CPU')}; {os.cpu_count()} logical cores; Python {platform.python_version()}. "
        f"Load average {load0:.1f} at the start, {load1:.1f} at the end; run {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}. "
        "Where the load is above 0.5 the CPU was shared: then read the Learn rows as multiples of the warm plan_crossing of the "
        "same run (an idle 2-core machine plans the testing board in 0.88 s warm, `perf-quadruped.md`); the CPU time in "
        "brackets grows with the load too, only less.",
    ]
    text = "\n".join(lines) + "\n"
    print(text)
    atomic_write_bytes(args.out, text.encode())
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
