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
    rows = {}
    for b in ("training", "testing", "procedural-1000"):
        for c in q.CONDITIONS:
            rid = f"table1/board={b}/condition={c}"
            rows[rid] = {
                "id": rid, "status": "ok", "kwargs": {"condition": c, "board": b, "w": [-1.0] * 40},
                "result": {
                    "board": b, "condition": c, "success": c != "path", "crossing_time": 90.5, "falls": int(c == "path"),
                    "slips": 0, "fall_reason": "tilt" if c == "path" else "", "footsteps_planned": 100,
                    "footsteps_done": 100, "stuck_steps": 0, "body_path_length_m": 2.1, "sim_time": 90.5,
                    "final_trunk_x": 2.31, "goal_x": 2.3, "wall_time": 4.25,
                },
            }
    return rows


def test_table1_json_holds_no_wall_clock_and_is_byte_identical(tmp_path):
    rows = _table1_rows()
    slower = copy.deepcopy(rows)
    for r in slower.values():
        r["result"]["wall_time"] *= 3.7  # another machine, another load
    q.build_table1(rows, tmp_path / "a", command="hal quadruped table1 --quick", plans_png=False)
    q.build_table1(slower, tmp_path / "b", command="hal quadruped table1 --quick", plans_png=False)
    a = (tmp_path / "a" / "littledog-table1.json").read_bytes()
    assert a == (tmp_path / "b" / "littledog-table1.json").read_bytes()
    assert b"wall" not in a
    timings = json.loads((tmp_path / "b" / "littledog-table1.timings.json").read_text())
    assert timings["wall_time"]["training/hal"] == pytest.approx(4.25 * 3.7)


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
