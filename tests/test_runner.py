"""The sweep runner: backends agree, kills and Ctrl-C lose nothing finished, resume and repair.

Job functions live in tests/_runner_jobs.py; tests/ is put on sys.path here (spawned pool
workers inherit the driver's sys.path) and on PYTHONPATH for driver subprocesses.
"""

from __future__ import annotations

import importlib.util
import json
import os
import random
import signal
import subprocess
import sys
import tempfile
import textwrap
import time
import warnings
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

TESTS_DIR = Path(__file__).resolve().parent
REPO_ROOT = TESTS_DIR.parent
if str(TESTS_DIR) not in sys.path:
    sys.path.insert(0, str(TESTS_DIR))
if importlib.util.find_spec("hal_learn") is None:  # run as `pytest` from an uninstalled tree
    sys.path.insert(0, str(REPO_ROOT))

from hal_learn.runner import (  # noqa: E402
    Job,
    SweepResult,
    append_row,
    latest_rows,
    read_rows,
    run_sweep,
)

TIMING = ("seconds", "finished_at")
JOBS = "_runner_jobs"


def squares(n: int, prefix: str = "sq") -> list[Job]:
    return [Job(f"{prefix}/x={i}", f"{JOBS}:square", {"x": i, "seed": 100 + i}) for i in range(n)]


def mixed_sweep() -> list[Job]:
    return squares(6) + [Job("fail/x=7", f"{JOBS}:fail", {"x": 7})]


def untimed(rows) -> list[dict]:
    return [{k: v for k, v in row.items() if k not in TIMING} for row in rows]


def file_rows_untimed(path: Path) -> list[dict]:
    """The file's rows in job-id order, timing fields dropped (arrival order is the backend's)."""
    return sorted(untimed(read_rows(path)), key=lambda row: row["id"])


def driver_env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(
        [str(REPO_ROOT), str(TESTS_DIR), *filter(None, [env.get("PYTHONPATH")])]
    )
    return env


def wait_for_rows(path: Path, n: int, timeout: float) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if path.exists() and path.read_bytes().count(b"\n") >= n:
            return
        time.sleep(0.05)
    raise AssertionError(f"{path} did not reach {n} rows in {timeout} s")


@pytest.fixture(scope="module")
def inline_reference(tmp_path_factory) -> tuple[SweepResult, list[dict]]:
    path = tmp_path_factory.mktemp("inline") / "rows.jsonl"
    result = run_sweep(mixed_sweep(), path, backend="inline", progress=False)
    return result, file_rows_untimed(path)


# ---------------------------------------------------------------------------------------------
# Backends agree


def test_process_backend_matches_inline(tmp_path, inline_reference):
    ref_result, ref_rows = inline_reference
    path = tmp_path / "rows.jsonl"
    result = run_sweep(mixed_sweep(), path, backend="process", workers=2, progress=False)
    assert untimed(result.rows) == untimed(ref_result.rows)
    assert untimed(result.failures) == untimed(ref_result.failures)
    assert file_rows_untimed(path) == ref_rows
    assert [row["id"] for row in result.rows] == [job.id for job in squares(6)]


def test_ray_backend_matches_inline(tmp_path, inline_reference):
    pytest.importorskip("ray", reason="Ray is an optional extra: pip install 'hal-gym[ray]'")
    ref_result, ref_rows = inline_reference
    path = tmp_path / "rows.jsonl"
    start = time.perf_counter()
    result = run_sweep(mixed_sweep(), path, backend="ray", workers=2, progress=False)
    print(f"ray sweep incl. ray.init + shutdown: {time.perf_counter() - start:.1f} s")
    assert untimed(result.rows) == untimed(ref_result.rows)
    assert untimed(result.failures) == untimed(ref_result.failures)
    assert file_rows_untimed(path) == ref_rows


def test_ray_missing_says_how_to_install(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # makes `import ray` fail
    path = tmp_path / "rows.jsonl"
    with pytest.raises(ImportError, match=r"pip install 'hal-gym\[ray\]'"):
        run_sweep(squares(1), path, backend="ray", progress=False)
    assert not path.exists()


def test_results_are_the_jobs_own(inline_reference):
    result, _ = inline_reference
    assert result.results[2] == {"x": 2, "y": 4, "draw": random.Random(102).random()}
    assert result.n_run == 7 and result.n_skipped == 0


# ---------------------------------------------------------------------------------------------
# Kills, Ctrl-C, dead workers

DRIVER = textwrap.dedent(
    """
    import sys
    from hal_learn.runner import Job, run_sweep
    jobs = [Job(f"slow/x={i}", "_runner_jobs:slow", {"x": i, "delay": 0.4}) for i in range(16)]
    run_sweep(jobs, sys.argv[1], backend="process", workers=2, progress=False)
    """
)


def _default_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def start_driver(path: Path) -> subprocess.Popen:
    # The jobs last 0.4 s, so the 14 left after the second row keep the sweep busy for about 3 s.
    # Its own session, so that cleanup can reach the pool workers it spawned by process group.
    # SIGINT back to its default, as in a terminal: a test run started in the background of a
    # non-interactive shell inherits SIGINT ignored, and the driver would never see the Ctrl-C
    # (that, not load, is what made the Ctrl-C test fail in such runs).
    return subprocess.Popen(
        [sys.executable, "-c", DRIVER, str(path)],
        env=driver_env(),
        start_new_session=True,
        preexec_fn=_default_sigint,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def reap_group(proc: subprocess.Popen) -> None:
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    proc.communicate(timeout=10)


def test_sigkilled_sweep_resumes_with_every_job_once(tmp_path):
    path = tmp_path / "rows.jsonl"
    proc = start_driver(path)
    try:
        wait_for_rows(path, 4, timeout=30)
        os.kill(proc.pid, signal.SIGKILL)  # the driver only: its workers must notice alone
        proc.wait(timeout=10)
    finally:
        reap_group(proc)
    with open(path, "ab") as handle:  # what a kill in the middle of os.write would leave
        handle.write(b'{"id":"slow/x=15","fn":"_runner_jobs:sl')
    with pytest.warns(RuntimeWarning, match="truncated or corrupt"):
        n_before = len(read_rows(path))

    jobs = [Job(f"slow/x={i}", f"{JOBS}:slow", {"x": i, "delay": 0.4}) for i in range(16)]
    with pytest.warns(RuntimeWarning, match="dropped it and rewrote"):
        result = run_sweep(jobs, path, backend="inline", resume=True, progress=False)

    assert result.n_skipped == n_before >= 4
    assert result.n_run == 16 - n_before
    raw = path.read_bytes()
    assert raw.endswith(b"\n")
    rows = [json.loads(line) for line in raw.splitlines()]  # every line parses
    assert sorted(row["id"] for row in rows) == sorted(job.id for job in jobs)
    assert all(row["status"] == "ok" for row in rows)
    assert result.results == list(range(16))


def test_resume_repairs_a_truncated_last_line(tmp_path):
    path = tmp_path / "rows.jsonl"
    run_sweep(squares(3), path, backend="inline", progress=False)
    with open(path, "ab") as handle:
        handle.write(b'{"id":"sq/x=3","fn":')
    with pytest.warns(RuntimeWarning, match="truncated or corrupt"):
        assert len(read_rows(path)) == 3
    with pytest.warns(RuntimeWarning, match="rewrote the file"):
        result = run_sweep(squares(5), path, backend="inline", resume=True, progress=False)
    assert (result.n_skipped, result.n_run) == (3, 2)
    assert [json.loads(line)["id"] for line in path.read_bytes().splitlines()] == [
        f"sq/x={i}" for i in range(5)
    ]
    assert not list(tmp_path.glob(".*.tmp"))  # the temp file of the rewrite is gone


def test_ctrl_c_stops_and_keeps_finished_rows(tmp_path):
    path = tmp_path / "rows.jsonl"
    proc = start_driver(path)
    try:
        wait_for_rows(path, 2, timeout=30)
        os.kill(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=15)
    finally:
        reap_group(proc)
    assert proc.returncode != 0
    assert "interrupted" in err and "resume=True" in err
    rows = [json.loads(line) for line in path.read_bytes().splitlines()]
    assert 2 <= len(rows) < 16
    assert all(row["status"] == "ok" for row in rows)


def test_driver_script_without_main_guard_fails_fast_and_clearly(tmp_path):
    script = tmp_path / "no_guard.py"
    script.write_text(DRIVER)  # the sweep at module level: spawned workers re-run it
    path = tmp_path / "rows.jsonl"
    path.write_text('{"id":"keep me"}\n')
    proc = subprocess.run(
        [sys.executable, str(script), str(path)], env=driver_env(), capture_output=True,
        text=True, timeout=60,
    )
    assert proc.returncode != 0
    assert 'if __name__ == "__main__":' in proc.stderr.splitlines()[-1]
    assert read_rows(path) == []  # the driver moved the old file aside, as resume=False does
    (backup,) = tmp_path.glob("rows.jsonl.*.bak")  # and no worker moved anything else aside
    assert read_rows(backup) == [{"id": "keep me"}]


def test_dead_worker_is_recorded_and_the_sweep_goes_on(tmp_path, capsys):
    path = tmp_path / "rows.jsonl"
    jobs = [Job("die", f"{JOBS}:die", {})] + squares(3)
    result = run_sweep(jobs, path, backend="process", workers=1, progress=False)
    assert [row["id"] for row in result.failures] == ["die"]
    assert "WorkerDied" in result.failures[0]["error"]
    assert [row["id"] for row in result.rows] == [job.id for job in squares(3)]
    assert "die: WorkerDied" in capsys.readouterr().err


# ---------------------------------------------------------------------------------------------
# Failures, resume, fresh starts


def test_failing_job_is_recorded_and_named(tmp_path, capsys):
    path = tmp_path / "rows.jsonl"
    jobs = squares(2) + [
        Job("fail/x=7", f"{JOBS}:fail", {"x": 7}),
        Job("junk", f"{JOBS}:unserialisable", {}),
    ] + squares(2, prefix="after")
    result = run_sweep(jobs, path, backend="inline", progress=False)
    assert len(result.rows) == 4 and not result.ok
    fail, junk = result.failures
    assert fail["error"] == "ValueError: boom 7"
    assert "Traceback" in fail["traceback"] and "_runner_jobs.py" in fail["traceback"]
    assert "not JSON-serialisable" in junk["error"]
    err = capsys.readouterr().err
    assert "4 ok, 2 failed" in err
    assert "fail/x=7: ValueError: boom 7" in err and "junk: TypeError" in err
    assert latest_rows(path)["fail/x=7"]["status"] == "error"


def test_summary_names_a_few_failures_and_counts_the_rest(tmp_path, capsys):
    jobs = [Job(f"fail/x={i}", f"{JOBS}:fail", {"x": i}) for i in range(7)]
    result = run_sweep(jobs, tmp_path / "rows.jsonl", backend="inline", progress=False)
    assert len(result.failures) == 7 and result.rows == ()
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert "fail/x=4: ValueError: boom 4" in err and "fail/x=5" not in err
    assert err.endswith("and 2 more (see the results file)")


def test_resume_skips_finished_and_retries_failed(tmp_path):
    path, log, marker = tmp_path / "rows.jsonl", tmp_path / "ran.log", tmp_path / "marker"
    jobs = [Job(f"rec/x={i}", f"{JOBS}:record", {"x": i, "log": str(log)}) for i in range(6)]
    flaky = Job("flaky", f"{JOBS}:flaky", {"marker": str(marker)})

    first = run_sweep(jobs[:3] + [flaky], path, backend="inline", progress=False)
    assert (first.n_run, len(first.failures)) == (4, 1)
    second = run_sweep(jobs + [flaky], path, backend="process", workers=2, resume=True,
                       progress=False)
    assert (second.n_run, second.n_skipped, second.ok) == (4, 3, True)
    assert sorted(log.read_text().split()) == [str(i) for i in range(6)]  # each ran once
    assert second.results == [0, 1, 2, 3, 4, 5, "second attempt ok"]
    third = run_sweep(jobs + [flaky], path, backend="inline", resume=True, progress=False)
    assert (third.n_run, third.n_skipped) == (0, 7)
    assert third.results == second.results


def test_fresh_start_moves_the_old_file_aside(tmp_path, capsys):
    path = tmp_path / "rows.jsonl"
    run_sweep(squares(2), path, backend="inline", progress=False)
    old = path.read_bytes()
    run_sweep(squares(1, prefix="new"), path, backend="inline", progress=False)
    (backup,) = tmp_path.glob("rows.jsonl.*.bak")
    assert backup.read_bytes() == old
    assert [row["id"] for row in read_rows(path)] == ["new/x=0"]
    assert "moved the existing" in capsys.readouterr().err


# ---------------------------------------------------------------------------------------------
# Bad input


@pytest.mark.parametrize(
    "make, match",
    [
        (lambda: Job("", f"{JOBS}:square", {}), "non-empty"),
        (lambda: Job("a", "no_colon", {}), "package.module:function"),
        (lambda: Job("a", "mod:Class.method", {}), "package.module:function"),
        (lambda: Job("a", f"{JOBS}:square", {"x": object()}), "not JSON-serialisable"),
        (lambda: Job("a", f"{JOBS}:square", {"x": float("nan")}), "not JSON-serialisable"),
        (lambda: Job("a", f"{JOBS}:square", {1: 2}), "keys must be strings"),
    ],
)
def test_bad_job_raises(make, match):
    with pytest.raises(ValueError, match=match):
        make()


@pytest.mark.parametrize(
    "jobs, kwargs, match",
    [
        (squares(2) + squares(1), {}, "duplicate job ids.*sq/x=0"),
        (squares(1), {"backend": "dask"}, "unknown backend 'dask'.*inline, process, ray"),
        (squares(1), {"workers": 0}, "workers"),
        ([Job("a", "no_such_module_xyz:f", {})], {}, "cannot import fn"),
        ([Job("a", f"{JOBS}:nope", {})], {}, "no attribute 'nope'"),
        ([Job("a", f"{JOBS}:not_callable", {})], {}, "not callable"),
    ],
)
def test_bad_sweep_raises_before_writing(tmp_path, jobs, kwargs, match):
    path = tmp_path / "rows.jsonl"
    with pytest.raises(ValueError, match=match):
        run_sweep(jobs, path, progress=False, **kwargs)
    assert not path.exists()


@pytest.mark.parametrize("backend, resume", [("inline", False), ("inline", True), ("process", False)])
def test_a_directory_is_refused_and_never_moved(tmp_path, backend, resume):
    folder = tmp_path / "my-venv"
    (folder / "bin").mkdir(parents=True)
    (folder / "bin" / "python").write_text("keep me")
    with pytest.raises(ValueError, match="is a directory.*nothing was moved"):
        run_sweep(squares(1), folder, backend=backend, resume=resume, progress=False)
    assert (folder / "bin" / "python").read_text() == "keep me"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["my-venv"]  # no .bak, no rows file


@pytest.mark.parametrize(
    "name, content, match",
    [
        ("results.txt", None, "must be a JSON-lines rows file"),
        ("rows", None, "must be a JSON-lines rows file"),
        ("notes.jsonl", b"my notes\nsecond line\n", "not a JSON object row"),
        ("notes.jsonl", b"my notes\n", "not a rows file"),
        ("notes.jsonl", b"my notes", "not a rows file"),
        ("other.jsonl", b'{"name": "not a row"}\n', "no string 'id'"),
    ],
)
def test_a_file_that_is_not_a_rows_file_is_refused_untouched(tmp_path, name, content, match):
    path = tmp_path / name
    if content is not None:
        path.write_bytes(content)
    with pytest.raises(ValueError, match=match):
        run_sweep(squares(1), path, backend="inline", progress=False)
    assert sorted(p.name for p in tmp_path.iterdir()) == ([name] if content is not None else [])
    if content is not None:
        assert path.read_bytes() == content


def test_changed_kwargs_under_a_finished_id_raise(tmp_path):
    path = tmp_path / "rows.jsonl"
    run_sweep(squares(2), path, backend="inline", progress=False)
    changed = [Job(job.id, job.fn, {**job.kwargs, "seed": 0}) for job in squares(2)]
    with pytest.raises(ValueError, match="differ.*sq/x=0"):
        run_sweep(changed, path, backend="inline", resume=True, progress=False)


def test_job_kwargs_are_stored_as_json():
    job = Job("a", f"{JOBS}:square", {"x": (1, 2)})
    assert job.kwargs == {"x": [1, 2]}
    assert hash(job) == hash(Job("a", f"{JOBS}:square", {"x": [3]}))  # kwargs not hashed


# ---------------------------------------------------------------------------------------------
# The file format round-trips

json_values = st.recursive(
    st.none() | st.booleans() | st.integers() | st.text()
    | st.floats(allow_nan=False, allow_infinity=False),
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(), inner, max_size=3),
    max_leaves=8,
)
json_rows = st.lists(
    st.fixed_dictionaries({"id": st.sampled_from(["a", "b", "c\n", "é"]), "v": json_values}),
    min_size=1,
    max_size=6,
)


@given(rows=json_rows, cut=st.floats(0, 1, exclude_max=True))
def test_rows_round_trip_and_tolerate_a_cut_last_line(rows, cut):
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "rows.jsonl"
        for row in rows:
            append_row(path, row)
        assert read_rows(path) == rows
        expected_latest: dict = {}
        for row in rows:
            expected_latest[row["id"]] = row
        assert latest_rows(path) == expected_latest
        assert list(latest_rows(path)) == list(dict.fromkeys(row["id"] for row in rows))

        # Cut the last line anywhere short of its end, as a mid-write kill would.
        data = path.read_bytes()
        last_start = data.rstrip(b"\n").rfind(b"\n") + 1
        keep = last_start + int(cut * (len(data) - last_start))
        path.write_bytes(data[:keep])
        complete_but_newline = keep == len(data) - 1
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            got = read_rows(path)
        if complete_but_newline:
            assert got == rows and not caught
        else:
            assert got == rows[:-1]
            assert (len(caught) == 1) == (keep > last_start)


def test_corrupt_middle_line_is_an_error(tmp_path):
    path = tmp_path / "rows.jsonl"
    path.write_bytes(b'{"id":"a"}\nnot json\n{"id":"b"}\n')
    with pytest.raises(ValueError, match="line 2"):
        read_rows(path)
    assert read_rows(tmp_path / "missing.jsonl") == []
