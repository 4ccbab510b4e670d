"""Paired comparison of the gait profiles over procedural boards: the same plans, walked by each gait.

For every board (procedural boards at the testing difficulty, development seeds 2000-2049 by
default; Table 1's held-out seeds, ``hal_learn.experiments.quadruped.HELDOUT_SEEDS`` and
``HARD_SEEDS``, are refused) two plans are made once - the synthetic expert's crossing and the
planner's crossing under the default weights - and each is walked by every gait profile
(``GaitParams.profile``: "fast", the default, and "slow", the first release's). Reported per plan
and gait: crossings, falls, slips, the median crossing time over the boards both gaits crossed,
and, paired board by board, where one gait fell and the other did not (with an exact two-sided
sign test on those discordant boards). Everything is simulated, so the JSON is byte-identical
from run to run; the markdown adds nothing that depends on the machine.

    .venv/bin/python benchmarks/bench_gait_boards.py [--seeds 2000-2049] [--workers 2]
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
import statistics
from concurrent.futures import ProcessPoolExecutor

from hal_envs._io import atomic_write_bytes

PROFILES = ("fast", "slow")
PLANS = ("expert", "default")


def _board(seed: int, difficulty: float):
    from hal_envs.quadruped.terrain import procedural_board

    return procedural_board(seed, difficulty)


def run_board(args: tuple[int, float]) -> list[dict]:
    """Plan both crossings of one board and walk each with every profile."""
    seed, difficulty = args
    from hal_envs.quadruped.expert import expert_crossing
    from hal_envs.quadruped.littledog import GaitParams, LittleDogSim, run_plan
    from hal_envs.quadruped.planner import plan_crossing

    board = _board(seed, difficulty)
    sim = LittleDogSim(board)
    rows = []
    for plan_name in PLANS:
        plan = expert_crossing(board) if plan_name == "expert" else plan_crossing(board)
        for profile in PROFILES:
            r = run_plan(board, plan, sim=sim, params=GaitParams.profile(profile))
            rows.append({
                "seed": seed, "plan": plan_name, "gait": profile, "success": bool(r.success), "falls": int(r.falls),
                "slips": int(r.slips), "crossing_time": round(float(r.crossing_time), 3) if r.success else None,
                "footsteps_done": int(r.footsteps_done), "footsteps_planned": int(plan.n_steps),
                "fall_reason": r.fall_reason,
            })
    return rows


def _sign_test(a: int, b: int) -> float:
    """Exact two-sided p-value of a binomial(a + b, 1/2) sign test on discordant pairs."""
    n = a + b
    if n == 0:
        return 1.0
    k = min(a, b)
    p = sum(math.comb(n, i) for i in range(k + 1)) / 2.0**n
    return min(1.0, 2.0 * p)


def summarise(rows: list[dict]) -> tuple[list[dict], list[dict]]:
    by = {(r["seed"], r["plan"], r["gait"]): r for r in rows}
    seeds = sorted({r["seed"] for r in rows})
    summary, paired = [], []
    for plan in PLANS:
        both = [s for s in seeds if all(by[s, plan, g]["success"] for g in PROFILES)]
        for gait in PROFILES:
            rs = [by[s, plan, gait] for s in seeds]
            times = [by[s, plan, gait]["crossing_time"] for s in both]
            summary.append({
                "plan": plan, "gait": gait, "boards": len(rs), "crossed": sum(r["success"] for r in rs),
                "falls": sum(r["falls"] for r in rs), "slips": sum(r["slips"] for r in rs),
                "walked_without_fall": sum(r["falls"] == 0 for r in rs),
                "median_time_both_crossed": round(statistics.median(times), 2) if times else None,
                "boards_both_crossed": len(both),
            })
        fast_only = sum(by[s, plan, "slow"]["falls"] > 0 and by[s, plan, "fast"]["falls"] == 0 for s in seeds)
        slow_only = sum(by[s, plan, "fast"]["falls"] > 0 and by[s, plan, "slow"]["falls"] == 0 for s in seeds)
        paired.append({
            "plan": plan, "fast_fell_slow_did_not": slow_only, "slow_fell_fast_did_not": fast_only,
            "sign_test_p": round(_sign_test(fast_only, slow_only), 4),
            "fewer_slips_fast": sum(by[s, plan, "fast"]["slips"] < by[s, plan, "slow"]["slips"] for s in seeds),
            "fewer_slips_slow": sum(by[s, plan, "slow"]["slips"] < by[s, plan, "fast"]["slips"] for s in seeds),
        })
    return summary, paired


def markdown(summary: list[dict], paired: list[dict], seeds: list[int], difficulty: float, rows: list[dict]) -> str:
    from hal_learn.experiments.quadruped import HELD_OUT_TEXT

    lines = [
        "# LittleDog gaits on the same plans: fast (default) against slow (first release)",
        "",
        f"Procedural boards, seeds {seeds[0]}-{seeds[-1]} ({len(seeds)} boards) at difficulty {difficulty} "
        f"(the testing difficulty): development seeds, disjoint from Table 1's held-out seeds {HELD_OUT_TEXT}. "
        "Each board's two plans (the synthetic expert's crossing, the planner's crossing under the default "
        "weights) are made once and walked by both gaits. Times are simulated seconds.",
        "",
        "| plan | gait | crossed | falls | slips | walked without a fall | median crossing time (boards both gaits crossed) |",
        "|---|---|---:|---:|---:|---:|---:|",
    ]
    for s in summary:
        med = "-" if s["median_time_both_crossed"] is None else f"{s['median_time_both_crossed']:.1f} s ({s['boards_both_crossed']} boards)"
        lines.append(f"| {s['plan']} | {s['gait']} | {s['crossed']}/{s['boards']} | {s['falls']} | {s['slips']} "
                     f"| {s['walked_without_fall']}/{s['boards']} | {med} |")
    lines += ["", "Paired, board by board:", "",
              "| plan | fast fell, slow did not | slow fell, fast did not | exact sign test p | fewer slips: fast | fewer slips: slow |",
              "|---|---:|---:|---:|---:|---:|"]
    for p in paired:
        lines.append(f"| {p['plan']} | {p['fast_fell_slow_did_not']} | {p['slow_fell_fast_did_not']} | {p['sign_test_p']} "
                     f"| {p['fewer_slips_fast']} | {p['fewer_slips_slow']} |")
    falls = [r for r in rows if r["falls"]]
    lines += ["", "Falls:", ""]
    lines += [f"- seed {r['seed']}, {r['plan']} plan, {r['gait']} gait: {r['fall_reason']} at footstep "
              f"{r['footsteps_done']}/{r['footsteps_planned']}" for r in falls] or ["- none"]
    lines += ["", "Made by: `python benchmarks/bench_gait_boards.py`", ""]
    return "\n".join(lines)


def _seeds(text: str) -> list[int]:
    try:
        a, b = (int(v) for v in text.split("-"))
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"--seeds must be FIRST-LAST, got {text!r}") from exc
    if b < a or a < 0:
        raise argparse.ArgumentTypeError(f"--seeds must be FIRST-LAST with 0 <= FIRST <= LAST, got {text!r}")
    from hal_learn.experiments.quadruped import refuse_held_out

    try:  # Table 1's held-out boards are never walked while developing the gait
        refuse_held_out(range(a, b + 1), f"--seeds {text!r}")
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return list(range(a, b + 1))


def main() -> None:
    from hal_envs.quadruped.terrain import TESTING_DIFFICULTY

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=_seeds, default=_seeds("2000-2049"), help="procedural seeds FIRST-LAST (default 2000-2049)")
    ap.add_argument("--difficulty", type=float, default=TESTING_DIFFICULTY, help="procedural difficulty in [0, 1]")
    ap.add_argument("--workers", type=int, default=2, help="worker processes")
    ap.add_argument("--out", default="leaderboards/littledog-gait", help="output stem (.md and .json)")
    args = ap.parse_args()
    if args.workers < 1:
        raise SystemExit("--workers must be >= 1")
    if not 0.0 <= args.difficulty <= 1.0:
        raise SystemExit("--difficulty must be in [0, 1]")
    jobs = [(s, args.difficulty) for s in args.seeds]
    with ProcessPoolExecutor(args.workers) as ex:
        rows = [r for board_rows in ex.map(run_board, jobs) for r in board_rows]
    summary, paired = summarise(rows)
    doc = {"seeds": args.seeds, "difficulty": args.difficulty, "summary": summary, "paired": paired, "rows": rows}
    md = markdown(summary, paired, args.seeds, args.difficulty, rows)
    stem = Path(args.out)
    atomic_write_bytes(stem.with_suffix(".json"), (json.dumps(doc, indent=1, sort_keys=True) + "\n").encode())
    atomic_write_bytes(stem.with_suffix(".md"), md.encode())
    print(md)


if __name__ == "__main__":
    main()
