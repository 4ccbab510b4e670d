"""Benchmark start-up: how long `import hal_learn` and `hal --help` take in a fresh interpreter.

Each command runs in its own new Python process (nothing cached in memory; the OS file cache is
warm after the first round), ``--repeats`` times, interleaved so machine load hits all of them
alike; the table gives medians. The reference is a bare interpreter (``python -c pass``) timed in
the same rounds, so the cost of the package itself is the difference. Targets: both commands
under 0.5 s. The last column lists the heavy libraries each command loaded.

``--against DIR`` also times the same commands with DIR first on ``sys.path`` (an older checkout),
in the same rounds, for a before/after comparison.

    python benchmarks/bench_imports.py [--repeats 15] [--against DIR] [--out leaderboards/perf-imports.md]
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import cpu_model  # noqa: E402  (benchmarks/ is the script folder)

from hal_envs._io import atomic_write_bytes  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
TARGET_S = 0.5
HEAVY = ("scipy", "cvxpy", "mujoco", "matplotlib", "gymnasium", "torch", "stable_baselines3")
# (label, code run with -c, or None for `python -m hal_learn.cli --help`, target in s or None)
COMMANDS = (
    ("python -c pass (reference)", "pass", None),
    ("import hal_learn", "import hal_learn", TARGET_S),
    ("hal --help", None, TARGET_S),
    ("import hal_envs (registers the ids)", "import hal_envs", None),
    ("from hal_learn import HAL", "from hal_learn import HAL", None),
    ("import hal_envs.quadruped.terrain", "import hal_envs.quadruped.terrain", None),
)
_REPORT = (
    "import sys, atexit\n"
    "atexit.register(lambda: sys.stderr.write('HEAVY=' + ','.join(m for m in {heavy!r} if m in sys.modules) + '\\n'))\n"
)


def _argv(code: str | None) -> list[str]:
    report = _REPORT.format(heavy=HEAVY)
    if code is None:  # the console script is `hal = hal_learn.cli:main`; -m runs the same main
        code = "import sys, runpy; sys.argv = ['hal', '--help']; runpy.run_module('hal_learn.cli', run_name='__main__')"
    return [sys.executable, "-c", report + code]


def _run(code: str | None, tree: Path) -> tuple[float, str]:
    env = {**os.environ, "PYTHONPATH": str(tree)}
    t0 = time.perf_counter()
    out = subprocess.run(_argv(code), cwd=tree, env=env, capture_output=True, text=True)
    seconds = time.perf_counter() - t0
    if out.returncode not in (0,):
        raise RuntimeError(f"{code!r} in {tree} failed: {out.stderr[-2000:]}")
    heavy = next((line[6:] for line in out.stderr.splitlines() if line.startswith("HEAVY=")), "")
    return seconds, heavy


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=15)
    ap.add_argument("--against", type=Path, default=None, help="an older checkout timed in the same rounds")
    ap.add_argument("--out", type=Path, default=ROOT / "leaderboards" / "perf-imports.md")
    args = ap.parse_args(argv)
    if args.repeats < 1:
        raise SystemExit(f"--repeats must be >= 1, got {args.repeats}")
    trees = {"this tree": ROOT} | ({"against": args.against.resolve()} if args.against else {})
    times: dict[tuple[str, str], list[float]] = {}
    heavy: dict[tuple[str, str], str] = {}
    for _ in range(args.repeats):
        for label, code, _target in COMMANDS:
            for name, tree in trees.items():
                s, h = _run(code, tree)
                times.setdefault((name, label), []).append(s)
                heavy[(name, label)] = h
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    lines = [
        "## Start-up (benchmarks/bench_imports.py)",
        "",
        f"Fresh interpreter per command, median of {args.repeats} interleaved rounds; {cpu_model(platform.processor() or 'unknown CPU')}, "
        f"load average {load:.2f} at the end.",
        "",
        "| command | tree | median | minus bare interpreter | target | status | heavy libraries loaded |",
        "|---|---|---:|---:|---|---|---|",
    ]
    missed = 0
    for label, _code, target in COMMANDS:
        for name in trees:
            med = statistics.median(times[(name, label)])
            ref = statistics.median(times[(name, COMMANDS[0][0])])
            status = ""
            if target is not None and name == "this tree":
                ok = med < target
                missed += not ok
                status = "met" if ok else "MISSED"
            tgt = f"< {target} s" if target is not None else ""
            lines.append(
                f"| `{label}` | {name} | {med:.3f} s | {med - ref:+.3f} s | {tgt} | {status} | {heavy[(name, label)] or '-'} |"
            )
    text = "\n".join(lines) + "\n"
    print(text)
    if args.against is None:  # a comparison run is not the section perf.md shows
        atomic_write_bytes(args.out, text.encode())
        print(f"wrote {args.out}")
    return 1 if missed else 0


if __name__ == "__main__":
    sys.exit(main())
