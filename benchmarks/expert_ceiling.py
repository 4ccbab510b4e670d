"""The expert's ceiling on development boards: its own plan walked by the default gait, board by board.

Issue 11 point 5 asks why the synthetic expert's plan (``expert.expert_crossing``, walked by the
default "fast" crawl gait) falls on the hardest boards. This script runs it on development seeds
only (never Table 1's held-out 5000-5099 / 6000-6049) and writes one JSON row per board: crossed,
the footstep where it fell, the fall reason, and for the footsteps just before the fall the
diagnosis of that foothold (how many candidates were feasible, how many of them are lower
than the chosen one, the chosen one's expert cost and distance to an edge). ``--compare`` reads
two such files and prints Wilson intervals and the paired exact McNemar test::

    python benchmarks/expert_ceiling.py --seeds 3100-3149 --difficulty 1.0 --out runs/ceiling/a.jsonl
    python benchmarks/expert_ceiling.py --compare runs/ceiling/before.jsonl runs/ceiling/after.jsonl

``--start-y-mm 0,1,-1`` walks each plan from several sideways starts of the robot (mm): the same
plan and code, so what changes between them is the rollout's sensitivity alone. Read a
difference between two versions against it: at difficulty 1.0 a 1 mm shift flips about 9 of
100 expert crossings. The summary then counts boards that always cross, always fall, or
depend on the start.

``--variant NAME`` walks the plans with one of the controller variants of
``benchmarks/_ceiling_variants.py`` (``leg-clear-swing``, ``attitude-feedback`` and
``attitude-feedback-0.3``, measured and not merged; ``feet-not-kept-down``,
``placement-from-body-point``, ``preload-2mm`` and ``footholds-as-planned``, the default gait
before ``GaitParams.keep_feet_down``, ``placement_slack``, the 4 mm preload and
``refine_edge_footholds``), so the findings recorded for them can be rerun. ``--gait
FIELD=VALUE`` (repeatable) walks them with one of the gait's ``GaitParams`` fields changed, for
the one-knob findings. ``--contacts`` records every thigh or shank contact with the terrain and
counts the falls that had one in their last 3 s.
"""

from __future__ import annotations

import sys
from pathlib import Path

# `python benchmarks/x.py` puts the script's folder, not the cwd, first on sys.path, so an editable
# install of another checkout would be what runs: this checkout's packages come first.
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import argparse
import json
import math
from concurrent.futures import ProcessPoolExecutor

TABLE1_JSON = Path(__file__).resolve().parents[1] / "leaderboards" / "littledog-table1.json"
CONDITIONS = ("hal", "feet", "path", "none", "maxent")
# _ceiling_variants.VARIANTS, without importing MuJoCo at parse time
VARIANT_NAMES = ("leg-clear-swing", "feet-not-kept-down", "placement-from-body-point", "preload-2mm",
                 "footholds-as-planned", "attitude-feedback", "attitude-feedback-0.3")


def _seeds(spec: str) -> list[int]:
    from hal_learn.experiments.quadruped import refuse_held_out

    out: list[int] = []
    for part in spec.split(","):
        lo, _, hi = part.partition("-")
        out.extend(range(int(lo), int(hi or lo) + 1))
    try:
        refuse_held_out(out)
    except ValueError as exc:
        raise SystemExit(str(exc)) from None
    return out


def _step_diagnosis(plan, k: int) -> dict:
    """What the mask and the expert's cost offered at footstep k of the expert's plan."""
    import numpy as np

    from hal_envs.quadruped.expert import expert_footstep_costs, expert_maps, _cells

    problem = plan.problem
    fp = plan.footstep_plan
    feet = fp.stances[k]
    cost, ok = expert_footstep_costs(problem, feet, k)
    pos = problem.candidates(k).positions
    a = int(fp.actions[k])
    maps = expert_maps(problem.board)
    ix, iy = _cells(problem.board, pos[:, 0], pos[:, 1])
    all_z = pos[:, 2]
    return {
        "k": k, "leg": int(fp.legs[k]), "stuck": bool(fp.stuck[k]), "n_feasible": int(ok.sum()),
        "n_candidates_pre_mask": int(problem.candidates(k).feasible.sum()),
        "chosen_cost": round(float(cost[a]), 2) if a >= 0 else None,
        "chosen_z_cm": round(float(pos[a, 2]) * 100, 1) if a >= 0 else None,
        "old_z_cm": round(float(feet[fp.legs[k], 2]) * 100, 1),
        "chosen_edge_cm": round(float(maps.edge_distance[ix[a], iy[a]]), 1) if a >= 0 else None,
        "z_range_all_cm": [round(float(all_z.min()) * 100, 1), round(float(all_z.max()) * 100, 1)],
        "z_range_feasible_cm": ([round(float(all_z[ok].min()) * 100, 1), round(float(all_z[ok].max()) * 100, 1)]
                                if ok.any() else None),
        "feasible_safe": int(np.sum(ok & (maps.edge_distance[ix, iy] >= 3.0))),
    }


def gait_overrides(specs: list[str]) -> dict:
    """``--gait FIELD=VALUE`` items as ``GaitParams`` keyword overrides, typed by the field."""
    import dataclasses

    from hal_envs.quadruped.robot import GaitParams

    types = {f.name: str(f.type) for f in dataclasses.fields(GaitParams)}
    out: dict = {}
    for spec in specs:
        name, sep, text = spec.partition("=")
        if not sep or name not in types:
            raise ValueError(f"--gait: expected FIELD=VALUE with FIELD one of GaitParams' fields {sorted(types)}, "
                             f"got {spec!r}")
        kind = types[name]
        try:
            if kind == "bool":
                if text.lower() not in ("true", "false"):
                    raise ValueError
                out[name] = text.lower() == "true"
            else:
                out[name] = int(text) if kind == "int" else float(text)
        except ValueError:
            raise ValueError(f"--gait {name}: expected a {kind} value, got {text!r}") from None
    GaitParams(**out)  # its own checks of the values
    return out


def run_board(args: tuple[int, float, bool, str, float, str, bool, dict]) -> dict:
    seed, difficulty, diagnose, plan_name, start_y_mm, variant, contacts, gait = args
    from _ceiling_variants import controller_variant
    from hal_envs.quadruped.boards import get_board
    from hal_envs.quadruped.expert import expert_crossing
    from hal_envs.quadruped.littledog.rollout import run_plan
    from hal_envs.quadruped.planner import plan_crossing
    from hal_envs.quadruped.robot import GaitParams

    board = get_board(f"procedural-{seed}-{difficulty}")
    if plan_name == "expert":
        plan = expert_crossing(board)
    elif plan_name == "default":
        plan = plan_crossing(board)
    else:  # a Table 1 condition, under the weights its committed leaderboard learnt
        import numpy as np

        weights = json.loads(TABLE1_JSON.read_text())["weights"]
        plan = plan_crossing(board, np.asarray(weights[plan_name], dtype=np.float64))
    log: list | None = [] if contacts else None
    with controller_variant(variant, log):
        r = run_plan(board, plan, start_y=start_y_mm / 1000.0, params=GaitParams(**gait))
    row = {"seed": seed, "difficulty": difficulty, "start_y_mm": start_y_mm, "plan": plan_name, "variant": variant,
           "success": bool(r.success), "falls": int(r.falls),
           "slips": int(r.slips), "footsteps_done": int(r.footsteps_done), "footsteps_planned": int(plan.n_steps),
           "stuck": int(plan.footstep_plan.stuck.sum()),
           "crossing_time": round(float(r.crossing_time), 3) if r.success else None, "fall_reason": r.fall_reason}
    if gait:
        row["gait"] = gait
    if log is not None:
        row["sim_time"] = round(float(r.sim_time), 3)
        row["leg_contacts"] = log  # (time, geom, swing leg): a thigh or shank touching the terrain
    if diagnose and plan_name == "expert" and not r.success:
        k0 = int(r.footsteps_done)
        row["steps"] = [_step_diagnosis(plan, k) for k in range(max(0, k0 - 3), min(plan.n_steps, k0 + 2))]
    return row


def _load(path: str) -> dict[tuple[int, float, float], bool]:
    rows = [json.loads(line) for line in Path(path).read_text().splitlines() if line.strip()]
    return {(r["seed"], r["difficulty"], r.get("start_y_mm", 0.0)): r["success"] for r in rows}


def compare(a_path: str, b_path: str) -> None:
    from hal_learn.experiments.stats import mcnemar_exact, wilson_interval

    a, b = _load(a_path), _load(b_path)
    keys = sorted(set(a) & set(b))
    for diff in sorted({k[1] for k in keys}):
        ks = [k for k in keys if k[1] == diff]
        xa, xb = [a[k] for k in ks], [b[k] for k in ks]
        n = len(ks)
        for name, x in (("before", xa), ("after", xb)):
            lo, hi = wilson_interval(sum(x), n)
            print(f"difficulty {diff}: {name:6s} {sum(x)}/{n} = {100 * sum(x) / n:.0f}% [{100 * lo:.0f}, {100 * hi:.0f}]")
        only_a, only_b, p = mcnemar_exact(xa, xb)
        print(f"difficulty {diff}: McNemar exact, crossed only before {only_a}, only after {only_b}, p = {p:.3g}")
        print(f"  lost: {[k[0] for k in ks if a[k] and not b[k]]}  gained: {[k[0] for k in ks if b[k] and not a[k]]}")


CONTACT_WINDOW = 3.0  # s before a fall in which a leg's terrain contact is counted


def _contact_summary(rows: list[dict]) -> None:
    """Falls with a thigh or shank contact in their last CONTACT_WINDOW s, against the share of such
    windows (ending at every whole second from CONTACT_WINDOW on) in the crossings that made it."""
    falls = [r for r in rows if not r["success"]]
    near = sum(any(r["sim_time"] - CONTACT_WINDOW < c[0] <= r["sim_time"] for c in r["leg_contacts"]) for r in falls)
    windows = hits = 0
    for r in rows:
        if r["success"]:
            for end in range(int(CONTACT_WINDOW), int(r["sim_time"]) + 1):
                windows += 1
                hits += any(end - CONTACT_WINDOW < c[0] <= end for c in r["leg_contacts"])
    print(f"  leg (thigh or shank) contact with the terrain in the last {CONTACT_WINDOW:g} s: {near} of {len(falls)} "
          f"falls; in {hits} of {windows} ({100 * hits / max(1, windows):.1f}%) {CONTACT_WINDOW:g} s windows of the "
          f"crossings that made it")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", help="development seeds, e.g. 3100-3149 or 3107,3115")
    ap.add_argument("--difficulty", type=float, default=1.0)
    ap.add_argument("--plan", choices=("expert", "default") + CONDITIONS, default="expert",
                    help="the expert's own crossing, plan_crossing under the default weights, or under a Table 1 "
                         "condition's weights (read from leaderboards/littledog-table1.json)")
    ap.add_argument("--start-y-mm", default="0", help="comma-separated sideways starts of the robot in mm (default 0): "
                    "each board is walked from each")
    ap.add_argument("--variant", choices=("default", *VARIANT_NAMES), default="default",
                    help="walk the plans with a controller variant of benchmarks/_ceiling_variants.py")
    ap.add_argument("--contacts", action="store_true",
                    help="record each thigh or shank contact with the terrain, and count the falls with one in their "
                         "last 3 s against 3 s windows of the crossings that made it")
    ap.add_argument("--gait", action="append", default=[], metavar="FIELD=VALUE",
                    help="walk with the default gait's GaitParams field overridden (repeatable), e.g. shift_accel=2.0")
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--diagnose", action="store_true", help="describe the footholds around each fall")
    ap.add_argument("--out", help="JSON lines file (default: print)")
    ap.add_argument("--compare", nargs=2, metavar=("BEFORE", "AFTER"))
    args = ap.parse_args()
    if args.compare:
        compare(*args.compare)
        return
    if not args.seeds:
        ap.error("--seeds is required unless --compare is given")
    try:
        offsets = [float(v) for v in args.start_y_mm.split(",")]
    except ValueError:
        ap.error(f"--start-y-mm must be comma-separated numbers (mm), got {args.start_y_mm!r}")
    if any(abs(v) > 20 for v in offsets):
        ap.error(f"--start-y-mm: offsets are meant to be small perturbations, at most 20 mm; got {args.start_y_mm!r}")
    try:
        gait = gait_overrides(args.gait)
    except ValueError as exc:
        ap.error(str(exc))
    jobs = [(s, args.difficulty, args.diagnose, args.plan, v, args.variant, args.contacts, gait)
            for s in _seeds(args.seeds) for v in offsets]
    if args.workers > 1:
        with ProcessPoolExecutor(args.workers) as ex:
            rows = list(ex.map(run_board, jobs))
    else:
        rows = [run_board(j) for j in jobs]
    text = "".join(json.dumps(r) + "\n" for r in rows)
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(text)
    else:
        print(text, end="")
    n_ok = sum(r["success"] for r in rows)
    print(f"{args.plan} plan crossed {n_ok}/{len(rows)} ({100 * n_ok / max(1, len(rows)):.0f}%) at difficulty {args.difficulty}"
          f"; falls at {[(r['seed'], r['footsteps_done']) for r in rows if not r['success']]}")
    if args.contacts:
        _contact_summary(rows)
    if len(offsets) > 1:
        for v in offsets:
            ok = [r["success"] for r in rows if r["start_y_mm"] == v]
            print(f"  start {v:+g} mm: crossed {sum(ok)}/{len(ok)}")
        by_board: dict[int, list[bool]] = {}
        for r in rows:
            by_board.setdefault(r["seed"], []).append(r["success"])
        always = sum(all(x) for x in by_board.values())
        never = sum(not any(x) for x in by_board.values())
        print(f"  boards: {always} always cross, {never} always fall, {len(by_board) - always - never} depend on the start")


if __name__ == "__main__":
    main()
