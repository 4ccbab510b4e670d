"""Tiny job functions for tests/test_runner.py, in a plain module a spawned worker can import.

Every function is deterministic given its kwargs (seeds included), as real sweep jobs must be.
"""

from __future__ import annotations

import os
import random
import signal
import time
from pathlib import Path


def square(x: int, seed: int = 0) -> dict:
    """A result that depends on the job's own seed only."""
    return {"x": x, "y": x * x, "draw": random.Random(seed).random()}


def fail(x: int) -> dict:
    raise ValueError(f"boom {x}")


def slow(x: int, delay: float) -> int:
    time.sleep(delay)
    return x


def record(x: int, log: str) -> int:
    """Append x to the file ``log`` so a test can count how many jobs really ran."""
    with open(log, "a") as handle:
        handle.write(f"{x}\n")
    return x


def flaky(marker: str) -> str:
    """Fail the first time (creating ``marker``), succeed afterwards."""
    path = Path(marker)
    if not path.exists():
        path.touch()
        raise RuntimeError("first attempt fails")
    return "second attempt ok"


def die() -> None:
    """Kill the worker process running this job."""
    os.kill(os.getpid(), signal.SIGKILL)


def unserialisable() -> object:
    return object()


not_callable = 3


def padded(x: int, pad: str) -> int:
    """A job whose row is as large as ``pad`` (for tests that kill a writer mid-write)."""
    return x
