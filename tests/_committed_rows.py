"""Committed leaderboard rows, and re-running their jobs (tests that a change alters no result)."""

from __future__ import annotations

import importlib
import json
from pathlib import Path

LEADERBOARDS = Path(__file__).resolve().parents[1] / "leaderboards"
#: Result fields that are wall-clock measurements, not results.
TIMING_FIELDS = {"fit_seconds", "qp_seconds_per_iteration"}


def committed_rows(name: str, ids: set[str] | None = None) -> list[dict]:
    """The rows of leaderboards/<name>.rows.jsonl (those with the given ids, all present)."""
    path = LEADERBOARDS / f"{name}.rows.jsonl"
    rows = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    if ids is None:
        return rows
    found = [r for r in rows if r["id"] in ids]
    assert len(found) == len(ids), f"{name}: missing rows {sorted(ids - {r['id'] for r in found})}"
    return found


def rerun_equals_committed(row: dict) -> None:
    """Re-run a committed job and compare its result with the committed row exactly (timings
    aside), after the JSON round trip the rows file went through."""
    module, fn = row["fn"].split(":")
    got = json.loads(json.dumps(getattr(importlib.import_module(module), fn)(**row["kwargs"])))
    strip = lambda d: {k: v for k, v in d.items() if k not in TIMING_FIELDS}  # noqa: E731
    assert strip(got) == strip(row["result"]), row["id"]
