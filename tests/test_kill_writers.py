"""A SIGKILL at any moment of a write keeps the old file readable (issue 17, items 1 and 4).

Each test starts a victim process that writes (or rewrites) a file, kills it with SIGKILL at
random moments while it writes, and checks what a user would find: the old file or the whole
new one, never a half-written file, and no stray temp file once the next write has run.
"""

from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import sys
import textwrap
import time
import warnings
from pathlib import Path

import pytest

TESTS_DIR = Path(__file__).resolve().parent
REPO_ROOT = TESTS_DIR.parent
if str(TESTS_DIR) not in sys.path:
    sys.path.insert(0, str(TESTS_DIR))

from hal_learn.runner import Job, read_rows  # noqa: E402

# Kills per scenario; each lands at a different random moment of the write.
N_KILLS = 4
_RNG = random.Random(17)


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(REPO_ROOT), str(TESTS_DIR), *filter(None, [env.get("PYTHONPATH")])])
    return env


def kill_while_writing(script: str, args: list[str], delay_s: float, timeout: float = 60.0) -> None:
    """Run ``script``, wait for its ``ready`` line, then SIGKILL it ``delay_s`` later."""
    proc = subprocess.Popen(
        [sys.executable, "-c", textwrap.dedent(script), *args], env=_env(), cwd=REPO_ROOT,
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    try:
        line = proc.stdout.readline()
        assert line.strip() == "ready", f"victim did not start: {line!r} {proc.stderr.read()}"
        time.sleep(delay_s)
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=timeout)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        proc.stdout.close()
        proc.stderr.close()
    assert proc.returncode == -signal.SIGKILL, f"the victim ended before the kill (rc {proc.returncode})"


# ---------------------------------------------------------------------------------------------
# Item 1: the sweep runner's results file

N_ROWS = 150
PAD = "p" * 20_000  # 150 rows of ~20 KB: a 3 MB file whose atomic rewrite takes a while

RUNNER_VICTIM = """
import sys
from hal_learn.runner import Job, run_sweep
path, resume = sys.argv[1], sys.argv[2] == "resume"
# Far more jobs than can finish before the latest kill (0.25 s): on a quiet machine 150 new
# padded rows took under 0.25 s, so the victim sometimes ended before it was killed.
jobs = [Job(f"big/x={i}", "_runner_jobs:padded", {"x": i, "pad": "p" * 20000}) for i in range(3000)]
print("ready", flush=True)
run_sweep(jobs, path, backend="inline", resume=resume, progress=False)
"""


def _old_rows_file(path: Path) -> list[dict]:
    from hal_learn.runner import run_sweep

    jobs = [Job(f"big/x={i}", "_runner_jobs:padded", {"x": i, "pad": PAD}) for i in range(N_ROWS)]
    run_sweep(jobs, path, backend="inline", progress=False)
    rows = read_rows(path)
    assert len(rows) == N_ROWS
    return rows


def _rows_quietly(path: Path) -> list[dict]:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # a cut last line is reported, not fatal
        return read_rows(path)


@pytest.mark.parametrize("mode", ["resume", "fresh"])
def test_sigkill_during_a_sweep_keeps_every_old_row(tmp_path, mode):
    """resume: the repair rewrite of a file with a cut last line, then appends; fresh: the move
    aside of the old file, then appends. After each kill every old row is still readable, in
    the results file or in its .bak."""
    path = tmp_path / "sweep.rows.jsonl"
    old = _old_rows_file(path)
    for trial in range(N_KILLS):
        if mode == "resume":
            with open(path, "ab") as fh:  # a cut last line: resume must rewrite the whole file
                fh.write(b'{"id":"big/x=999","fn":')
        kill_while_writing(RUNNER_VICTIM, [str(path), mode], delay_s=_RNG.uniform(0.0, 0.25))
        found = {
            json.dumps(row, sort_keys=True)
            for f in [path, *tmp_path.glob("sweep.rows.jsonl.*.bak")]
            for row in _rows_quietly(f)
        }
        lost = [row["id"] for row in old if json.dumps(row, sort_keys=True) not in found]
        assert not lost, f"trial {trial}: rows lost or changed: {lost[:5]}"
        if mode == "fresh":  # put the old file back for the next trial
            for bak in tmp_path.glob("sweep.rows.jsonl.*.bak"):
                bak.unlink()
            path.write_bytes(b"".join((json.dumps(r, separators=(",", ":")) + "\n").encode() for r in old))


# ---------------------------------------------------------------------------------------------
# Item 4: every user-visible file goes through the atomic writer

WRITER_VICTIM = """
import os, sys, time
from pathlib import Path
import _kill_writers_cases as cases
kind, target = sys.argv[1], Path(sys.argv[2])
# A slow disk: each fsync takes 200 ms, so many kills land while the temp file is written.
_fsync = os.fsync
os.fsync = lambda fd: (time.sleep(0.2), _fsync(fd))
cases.write(kind, target, 0)  # warm up imports before the kills start
print("ready", flush=True)
version = 0
while True:
    version = 1 - version
    cases.write(kind, target, version)
"""


@pytest.mark.parametrize("kind", ["board", "pathdemo", "greedy", "reward", "leaderboard", "picture"])
def test_sigkill_during_a_save_keeps_the_file_readable(tmp_path, kind):
    import _kill_writers_cases as cases

    target = tmp_path / cases.TARGETS[kind]
    cases.write(kind, target, 0)
    for trial in range(2):
        kill_while_writing(WRITER_VICTIM, [kind, str(target)], delay_s=_RNG.uniform(0.05, 0.8))
        assert cases.read(kind, target) in (-1, 0, 1), f"trial {trial}: unreadable after a kill"
    # A killed writer cannot remove its temp file; the next write of the name does.
    cases.write(kind, target, 1)
    assert cases.read(kind, target) in (-1, 1)
    assert not list(tmp_path.glob(f".{target.name}.*.tmp"))


def test_stale_temp_files_of_dead_writers_are_removed_and_live_ones_kept(tmp_path):
    from hal_envs._io import atomic_write_bytes, clean_stale_temps

    target = tmp_path / "f.json"
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    dead_pid = int(dead.stdout)
    stale = tmp_path / f".f.json.{dead_pid}.abcd1234.tmp"
    live = tmp_path / f".f.json.{os.getpid()}.efgh5678.tmp"
    old_style = tmp_path / ".f.json.ab_cd123.tmp"
    other = tmp_path / f".g.json.{dead_pid}.abcd1234.tmp"
    for p in (stale, live, old_style, other):
        p.write_bytes(b"half")
    os.utime(old_style, (time.time() - 7200, time.time() - 7200))
    atomic_write_bytes(target, b"{}")
    assert target.read_bytes() == b"{}"
    assert not stale.exists() and not old_style.exists()
    assert live.exists() and other.exists()  # a live writer's, and another file's
    assert clean_stale_temps(tmp_path / "g.json") == [other]


def test_the_atomic_writer_refuses_a_directory(tmp_path):
    from hal_envs._io import atomic_write_bytes

    (tmp_path / "d").mkdir()
    with pytest.raises(IsADirectoryError, match="is a directory"):
        atomic_write_bytes(tmp_path / "d", b"x")


def test_atomic_writes_get_the_mode_a_plain_open_gives(tmp_path):
    # mkstemp's temp files are 0600; a saved leaderboard or advice file must not stay private.
    import stat

    from hal_envs._io import _UMASK, atomic_write_bytes

    target = tmp_path / "board.json"
    atomic_write_bytes(target, b"{}")
    plain = tmp_path / "plain.json"
    plain.write_bytes(b"{}")
    assert stat.S_IMODE(target.stat().st_mode) == stat.S_IMODE(plain.stat().st_mode) == 0o666 & ~_UMASK
