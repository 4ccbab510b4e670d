"""Helpers the benchmark scripts share: a median timer, the CPU's name, a markdown table."""

from __future__ import annotations

import statistics
import time
from pathlib import Path
from typing import Callable


def median_time(fn: Callable[[], object], repeats: int, warmup: int = 1) -> float:
    """Median wall time of fn() in seconds over ``repeats`` calls, after ``warmup`` calls."""
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def cpu_model(default: str) -> str:
    """The CPU's model name from /proc/cpuinfo, or ``default`` where that is unavailable."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return default


def table(rows: list[tuple[str, str, str, str]]) -> str:
    """Rows (benchmark, median, target, status) as a markdown table."""
    lines = ["| benchmark | median | target | status |", "|---|---:|---|---|"]
    lines += [f"| {a} | {b} | {c} | {d} |" for a, b, c, d in rows]
    return "\n".join(lines)
