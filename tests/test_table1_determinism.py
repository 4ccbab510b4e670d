"""Same seed, same leaderboard JSON, byte for byte (issue 17, item 10).

Wall-clock fields (a crossing's wall_time, an agent's wall_seconds) stay in the rows and go to
``<name>.timings.json``; the leaderboard JSON holds only what the seeds determine.
"""

from __future__ import annotations

import copy
import json

import pytest

from hal_learn.experiments import quadruped as q


def _table1_rows() -> dict:
    """Finished rows of a small Table 1 sweep (one job per board, every column on it)."""
    rows = {}
    boards = [("training", "training"), ("testing", "testing")] + [(f"procedural-{s}", q.GROUP_TESTING) for s in q.HELDOUT_SEEDS[:3]]
    boards += [(f"procedural-{s}-1.00", q.GROUP_HARD) for s in q.HARD_SEEDS[:2]]
    for i, (b, g) in enumerate(boards):
        rid = f"table1/board={b}"
        cols = {}
        for j, c in enumerate(q.COLUMNS):
            ok = (i + j) % 3 != 0
            cols[c] = {
                "board": b, "condition": c, "success": ok, "crossing_time": 90.5 + i + j if ok else None,
                "falls": int(not ok), "slips": j, "fall_reason": "" if ok else "tilt", "footsteps_planned": 100,
                "footsteps_done": 100 if ok else 40, "actions_taken": 100 if ok else 41, "truncated": False,
                "missed_touchdowns": 0, "stuck_steps": 0, "body_path_length_m": 2.1, "body_path_distance_cm": 1.5 * j,
                "expert_agreement": 0.5, "expert_distance_cm": 2.0, "expert_regret": 0.25, "sim_time": 90.5,
                "final_trunk_x": 2.46, "goal_x": 2.45, "wall_time": 4.25, "plan_seconds": 1.25, "walk_seconds": 3.0,
            }
        rows[rid] = {"id": rid, "status": "ok", "kwargs": {"board": b, "group": g, "weights": {c: [-1.0] * 40 for c in q.CONDITIONS}},
                     "result": {"board": b, "group": g, "columns": cols}}
    return rows


def _slower(rows: dict, factor: float) -> dict:
    out = copy.deepcopy(rows)
    for r in out.values():
        for col in r["result"]["columns"].values():
            for k in q.WALL_CLOCK_FIELDS:
                col[k] *= factor
    return out


def test_table1_json_holds_no_wall_clock_and_is_byte_identical(tmp_path):
    rows = _table1_rows()
    slower = _slower(rows, 3.7)  # another machine, another load
    q.build_table1(rows, tmp_path / "a", command="hal quadruped table1 --quick", plans_png=False)
    q.build_table1(slower, tmp_path / "b", command="hal quadruped table1 --quick", plans_png=False)
    a = (tmp_path / "a" / "littledog-table1.json").read_bytes()
    assert a == (tmp_path / "b" / "littledog-table1.json").read_bytes()
    assert b"wall" not in a and b"seconds" not in a
    timings = json.loads((tmp_path / "b" / "littledog-table1.timings.json").read_text())
    assert timings["per_board"]["training"]["hal"]["wall_time"] == pytest.approx(4.25 * 3.7)
    # the bootstrap intervals are seeded: the same rows give the same intervals, and they hold the median
    doc = json.loads(a)
    for g, cols in doc["summary"].items():
        for c, s in cols.items():
            if s["crossing_time_median"] is not None:
                lo, hi = s["crossing_time_median_ci95"]
                assert lo <= s["crossing_time_median"] <= hi


def test_sb3_json_holds_no_wall_clock(tmp_path):
    from hal_learn.experiments import sb3 as h
    from hal_learn.runner import append_row

    def row(seconds: float) -> dict:
        return {"id": "sb3/x", "kind": "sb3", "kwargs": {"obs": "state"}, "status": "ok",
                "result": {"algo": "PPO", "reward": "true", "benchmark": "gridworld 19x19", "env_steps": 10,
                           "wall_seconds": seconds, "suboptimality": 0.5, "mean_return": -3.0, "success_rate": 1.0,
                           "per_problem": [{"success": True}]}}

    for sub, seconds in (("a", 12.0), ("b", 99.0)):
        (tmp_path / sub).mkdir()
        append_row(tmp_path / sub / "sb3.rows.jsonl", row(seconds))
        h.build_leaderboard(tmp_path / sub / "sb3.rows.jsonl", tmp_path / sub)
    a = (tmp_path / "a" / "sb3.json").read_bytes()
    assert a == (tmp_path / "b" / "sb3.json").read_bytes() and b"wall" not in a
    assert "| 99.0 |" in (tmp_path / "b" / "sb3.md").read_text()  # the page still shows it
    assert json.loads((tmp_path / "b" / "sb3.timings.json").read_text())["entries"][0]["wall_seconds"] == 99.0


def test_committed_leaderboard_json_holds_no_wall_clock():
    from pathlib import Path

    root = Path(__file__).resolve().parent.parent / "leaderboards"
    for path in root.glob("*.json"):
        if path.name.endswith(".timings.json"):
            continue
        text = path.read_text()
        assert '"wall_' not in text and '"seconds"' not in text and "finished_at" not in text, path.name


@pytest.mark.slow
def test_quick_table1_twice_gives_byte_identical_json(tmp_path):
    """`hal quadruped table1 --quick` twice (fresh sweeps, same folder): identical JSON bytes."""
    from hal_learn.cli import main

    out = tmp_path / "lb"
    argv = ["quadruped", "table1", "--quick", "--workers", "2", "--no-progress", "--out", str(out)]
    assert main(argv) == 0
    first = (out / "littledog-table1.json").read_bytes()
    first_md = (out / "littledog-table1.md").read_bytes()
    assert main(argv) == 0  # resume=False: the first rows are moved aside, every job reruns
    assert (out / "littledog-table1.json").read_bytes() == first
    assert (out / "littledog-table1.md").read_bytes() == first_md
    assert len(list(out.glob("littledog-table1.rows.jsonl.*.bak"))) == 1
