"""Run the catalogue of bad inputs through every public door and count the outcomes (issue 17).

    python tests/doors/census.py            # the table, then one line per case that is not clear
    python tests/doors/census.py --verbose  # one line per case

Each case runs in a worker process, so a crash (a segfault, an abort) is counted and the census
goes on in a fresh worker. Outcomes:

- clear: the door raised the expected error type with a message naming the argument or file;
- documented: the call returned and that is the documented behaviour (clipping, say);
- unclear: it raised, but another type or a message that does not say what was wrong;
- silent: it returned (or let damage through) where it should have refused;
- crash: the worker died by a signal.

The goal is unclear = silent = crash = 0 on every door. Exit status 1 otherwise.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time
import traceback
from collections import Counter, defaultdict
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO_ROOT = HERE.parents[1]
OUTCOMES = ("clear", "documented", "unclear", "silent", "crash")


def _judge(case, exc: BaseException | None) -> tuple[str, str]:
    from catalogue import Accepted, _types

    if exc is None:
        return ("documented", "") if case.documented else ("silent", "returned normally")
    if isinstance(exc, Accepted):
        return "silent", str(exc)
    message = str(exc) if not isinstance(exc, SystemExit) or not isinstance(exc.code, int) else f"exit {exc.code}"
    if case.documented:
        return "unclear", f"{type(exc).__name__}: {message[:200]}"
    if isinstance(exc, _types(case.errors)) and re.search(case.expect, message, flags=re.S):
        return "clear", ""
    return "unclear", f"{type(exc).__name__}: {message[:200]}"


def worker(start: int) -> None:
    """Run cases from ``start`` on, printing one JSON line per case (flushed before the next)."""
    sys.path.insert(0, str(HERE))
    os.chdir(REPO_ROOT)
    import warnings

    warnings.simplefilter("ignore")
    from catalogue import CASES

    for index in range(start, len(CASES)):
        case = CASES[index]
        print(json.dumps({"start": index}), flush=True)
        with tempfile.TemporaryDirectory() as tmp:
            try:
                case.run(Path(tmp))
                exc = None
            except BaseException as e:  # noqa: BLE001 - classifying every outcome is the point
                exc = e
            outcome, detail = _judge(case, exc)
        print(json.dumps({"index": index, "outcome": outcome, "detail": detail}), flush=True)


def census(verbose: bool = False) -> dict:
    sys.path.insert(0, str(HERE))
    from catalogue import CASES

    results: dict[int, tuple[str, str]] = {}
    start = 0
    t0 = time.perf_counter()
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(REPO_ROOT), str(REPO_ROOT / "tests"), str(HERE)]),
           "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    while start < len(CASES):
        proc = subprocess.Popen([sys.executable, str(Path(__file__).resolve()), "--worker", str(start)], cwd=REPO_ROOT,
                                stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, env=env)
        current = start
        for line in proc.stdout:
            msg = json.loads(line)
            if "start" in msg:
                current = msg["start"]
            else:
                results[msg["index"]] = (msg["outcome"], msg["detail"])
                current = msg["index"] + 1
        proc.wait()
        if current < len(CASES) and current not in results:
            results[current] = ("crash", f"worker died with rc {proc.returncode}")
            current += 1
        start = current
    seconds = time.perf_counter() - t0

    per_door: dict[str, Counter] = defaultdict(Counter)
    items: dict[str, set] = defaultdict(set)
    for i, case in enumerate(CASES):
        per_door[case.door][results[i][0]] += 1
        items[case.door].add(case.item)
    widths = max(len(d) for d in per_door)
    head = f"| {'door':<{widths}} | items | cases | " + " | ".join(OUTCOMES) + " |"
    lines = [head, "|" + "-" * (widths + 2) + "|---|---:|" + "---:|" * len(OUTCOMES)]
    total = Counter()
    for door, counts in per_door.items():
        total.update(counts)
        its = ",".join(str(i) for i in sorted(items[door]))
        lines.append(f"| {door:<{widths}} | {its} | {sum(counts.values())} | " + " | ".join(str(counts[o]) for o in OUTCOMES) + " |")
    lines.append(f"| {'all doors':<{widths}} | | {sum(total.values())} | " + " | ".join(str(total[o]) for o in OUTCOMES) + " |")
    print("\n".join(lines))
    print(f"\n{len(CASES)} cases in {seconds:.0f} s; goal: unclear = silent = crash = 0")
    bad = [(i, CASES[i], results[i]) for i in range(len(CASES)) if results[i][0] in ("unclear", "silent", "crash")]
    for i, case, (outcome, detail) in (enumerate(CASES) if verbose else [(i, c, r) for i, c, r in bad]):
        if verbose:
            outcome, detail = results[i]
        print(f"{outcome:>10}  [{case.door}] {case.name}: {detail}")
    return {"per_door": {d: dict(c) for d, c in per_door.items()}, "total": dict(total), "bad": len(bad)}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--worker", type=int, default=None, help=argparse.SUPPRESS)
    ap.add_argument("--verbose", action="store_true", help="one line per case")
    args = ap.parse_args()
    if args.worker is not None:
        worker(args.worker)
        return 0
    return 1 if census(args.verbose)["bad"] else 0


if __name__ == "__main__":
    sys.exit(main())
