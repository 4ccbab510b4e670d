"""Bit-for-bit fingerprints of the crawl controller's crossings: the check that a change to the
controller is a pure refactor.

For each board and gait profile the controller walks one plan (the nominal crawl on the flat
board; the expert's plan on the flat, training and testing boards and on three procedural
development boards) and the script hashes (SHA-256) the exact bytes of ``qpos`` and ``ctrl``
after every control tick, the time and the four foot targets at every touchdown, and the
final event counts (falls, slips, missed touchdowns, IK failures, unreachable steps, adjusted
footholds). Two code versions give the same crossings bit for bit exactly when they print
the same lines.

    .venv/bin/python benchmarks/crossing_fingerprint.py [--plans plans.json] [--out fp.txt] [--check fp.txt]

``--plans`` caches the expert's plans (JSON) so that two code versions walk the very same
footsteps without re-planning; ``--check`` compares with an earlier run's output and exits 1
on any difference. Development seeds only (2030 and 7010 at difficulty 0.75, 3148 at 1.0),
never Table 1's held-out ones.
"""

from __future__ import annotations

import sys
from pathlib import Path

# `python benchmarks/x.py` puts the script's folder, not the cwd, first on sys.path, so an editable
# install of another checkout would be what runs: this checkout's packages come first.
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import argparse
import hashlib
import json
import math

TIME_LIMIT = 300.0  # simulated s per crossing, as benchmarks/bench_littledog.py
PROCEDURAL = (("procedural-2030", 2030, 0.75), ("procedural-3148-1.0", 3148, 1.0), ("procedural-7010", 7010, 0.75))


def _boards():
    from hal_envs.quadruped.terrain import flat_board, procedural_board, testing_board, training_board

    out = {"flat": flat_board(), "training": training_board(), "testing": testing_board()}
    for name, seed, difficulty in PROCEDURAL:
        out[name] = procedural_board(seed, difficulty)
    return out


def _plans(boards, cache: Path | None) -> dict:
    """name -> (footsteps as (leg, x, y, z, body_x, body_y) rows)."""
    if cache is not None and cache.exists():
        return json.loads(cache.read_text())
    from hal_envs.quadruped.expert import expert_crossing
    from hal_envs.quadruped.littledog import as_footsteps, nominal_footsteps

    plans = {"flat/nominal": [[f.leg, f.x, f.y, f.z, f.body_x, f.body_y] for f in nominal_footsteps(boards["flat"])]}
    for name, board in boards.items():
        steps = as_footsteps(expert_crossing(board), board)
        plans[f"{name}/expert"] = [[f.leg, f.x, f.y, f.z, f.body_x, f.body_y] for f in steps]
    if cache is not None:
        cache.write_text(json.dumps(plans))  # floats round-trip exactly through repr
    return plans


def fingerprint(board, rows, profile: str) -> str:
    import numpy as np

    from hal_envs.quadruped.littledog import CrawlController, Footstep, GaitParams, LittleDogSim

    steps = [Footstep(int(r[0]), r[1], r[2], r[3], r[4], r[5]) for r in rows]
    sim = LittleDogSim(board)
    ctrl = CrawlController(sim, steps, GaitParams.profile(profile))
    h = hashlib.sha256()
    touch = hashlib.sha256()
    ticks = 0
    done = ctrl.footsteps_done
    while sim.time < TIME_LIMIT and not ctrl.fallen and not ctrl.idle:
        ctrl.tick()
        ticks += 1
        h.update(sim.data.qpos.tobytes())
        h.update(sim.data.ctrl.tobytes())
        if ctrl.footsteps_done != done:
            done = ctrl.footsteps_done
            touch.update(np.float64(sim.time).tobytes())
            touch.update(np.ascontiguousarray(ctrl.feet).tobytes())
        if sim.data.qpos[0] > board.goal_x:
            break
    e = ctrl.events
    return (f"ticks={ticks} t={sim.time!r} footsteps={ctrl.footsteps_done} falls={e.falls} slips={e.slips} "
            f"missed={e.missed_touchdowns} ik_failures={e.ik_failures} unreachable={e.unreachable_steps} "
            f"adjusted={e.adjusted_footholds} reason={e.fall_reason!r} qpos+ctrl={h.hexdigest()[:20]} "
            f"touchdowns={touch.hexdigest()[:20]}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--plans", type=Path, default=None, help="JSON cache of the plans (written if missing)")
    ap.add_argument("--out", type=Path, default=None, help="write the fingerprints here")
    ap.add_argument("--check", type=Path, default=None, help="compare with an earlier --out; exit 1 on a difference")
    args = ap.parse_args()
    boards = _boards()
    plans = _plans(boards, args.plans)
    lines = []
    for key, rows in plans.items():
        for profile in ("fast", "slow"):
            line = f"{key} {profile}: {fingerprint(boards[key.split('/')[0]], rows, profile)}"
            print(line, flush=True)
            lines.append(line)
    text = "\n".join(lines) + "\n"
    if args.out is not None:
        args.out.write_text(text)
    if args.check is not None:
        old = args.check.read_text().splitlines()
        diff = [(a, b) for a, b in zip(old, lines) if a != b] + ([("(line count)", "")] if len(old) != len(lines) else [])
        for a, b in diff:
            print(f"DIFFERS:\n  before: {a}\n  after:  {b}")
        print("identical: every crossing bit for bit" if not diff else f"{len(diff)} crossing(s) differ")
        sys.exit(1 if diff else 0)


if __name__ == "__main__":
    main()
