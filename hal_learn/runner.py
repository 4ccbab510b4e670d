"""The one sweep runner every experiment uses.

An experiment (a figure of the paper, a leaderboard) is a list of independent :class:`Job` s,
each naming an importable function and its JSON keyword arguments, seeds included, under an id
that stays the same from one run to the next. :func:`run_sweep` runs them inline, on a local
process pool or on Ray and appends one JSON line per finished job to a results file as results
arrive, so a killed or interrupted sweep loses only the jobs that were in flight and
``resume=True`` picks up where it stopped. The runner itself never draws a random number: the
rows depend only on the jobs, never on the backend or the number of workers. Leaderboards are
rebuilt from the rows (:func:`read_rows`, :func:`latest_rows`) without rerunning anything. The
results file is JSON lines only; nothing a user keeps is ever pickled.
"""

from __future__ import annotations

import concurrent.futures as cf
import datetime as _dt
import importlib
import json
import multiprocessing
import os
import re
import sys
import threading
import time
import traceback
import warnings
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hal_learn._io import atomic_write_bytes

__all__ = [
    "BACKENDS",
    "Job",
    "SweepResult",
    "append_row",
    "latest_rows",
    "read_rows",
    "run_sweep",
]

BACKENDS = ("inline", "process", "ray")
"""The backends :func:`run_sweep` accepts."""

# "package.module:function": dotted module path, a colon, one top-level attribute. A nested
# attribute (Class.method) is refused because it is not what a spawned worker can re-import
# reliably by name.
_FN_PATTERN = re.compile(r"^[A-Za-z_]\w*(\.[A-Za-z_]\w*)*:[A-Za-z_]\w*$")

# How often an orphaned pool worker checks whether its driver is still alive (seconds).
_PARENT_POLL_S = 1.0

# The row keys every runner-written row carries, in the order they are written.
_ROW_KEYS_OK = ("id", "fn", "kwargs", "status", "result", "seconds", "finished_at")
_ROW_KEYS_ERROR = ("id", "fn", "kwargs", "status", "error", "traceback", "seconds", "finished_at")

# How a user of the `hal` command line asks for resume=True.
_RESUME_FLAG = "--resume"

_RAY_HINT = "the 'ray' backend needs Ray: pip install 'hal-gym[ray]'"

# How many failures the summary line names before it says "and N more".
_SUMMARY_MAX_NAMED = 5

_MAIN_GUARD_HINT = (
    "the process backend starts workers with 'spawn', which re-imports the driver script in "
    "every worker: put the sweep under `if __name__ == \"__main__\":` in that script"
)


def _dumps(value: Any) -> str:
    """Strict JSON (no NaN/inf, ASCII only) so any JSON reader can load the results file."""
    return json.dumps(value, allow_nan=False, ensure_ascii=True, separators=(",", ":"))


@dataclass(frozen=True)
class Job:
    """One independent unit of a sweep: ``fn(**kwargs)``, remembered under ``id``."""

    id: str
    """Stable id, unique within a sweep, e.g. ``"fig2b/run=3/budget=400/method=hal"``; resume
    matches finished rows to jobs by this id."""

    fn: str
    """``"package.module:function"``: an importable top-level callable whose return value is
    JSON-serialisable."""

    kwargs: Mapping[str, Any] = field(default_factory=dict, hash=False)
    """JSON-serialisable keyword arguments for ``fn``; the job's seeds live here. Stored as the
    JSON round-trip of what was given (tuples become lists), i.e. exactly what a row records."""

    def __post_init__(self) -> None:
        if not isinstance(self.id, str) or not self.id.strip():
            raise ValueError(f"Job id must be a non-empty string, got {self.id!r}")
        if not isinstance(self.fn, str) or not _FN_PATTERN.match(self.fn):
            raise ValueError(
                f"Job {self.id!r}: fn must look like 'package.module:function' "
                f"(an importable top-level callable), got {self.fn!r}"
            )
        if not isinstance(self.kwargs, Mapping):
            raise ValueError(
                f"Job {self.id!r}: kwargs must be a mapping, got {type(self.kwargs).__name__}"
            )
        bad_keys = [k for k in self.kwargs if not isinstance(k, str)]
        if bad_keys:
            raise ValueError(f"Job {self.id!r}: kwargs keys must be strings, got {bad_keys!r}")
        try:
            normalised = json.loads(_dumps(dict(self.kwargs)))
        except (TypeError, ValueError) as exc:
            raise ValueError(f"Job {self.id!r}: kwargs are not JSON-serialisable: {exc}") from None
        object.__setattr__(self, "kwargs", normalised)


@dataclass(frozen=True)
class SweepResult:
    """What :func:`run_sweep` hands back once every job has a row."""

    rows: tuple[dict[str, Any], ...]
    """The ``ok`` row of every job that has one, in the order of ``jobs``, rows found in a
    resumed file included."""

    failures: tuple[dict[str, Any], ...]
    """The ``error`` rows of the jobs that failed in this run, in the order of ``jobs``."""

    n_run: int
    """How many jobs this call ran (ok or not)."""

    n_skipped: int
    """How many jobs were skipped because the resumed file already had an ``ok`` row."""

    seconds: float
    """Wall-clock time of the whole call in seconds."""

    @property
    def results(self) -> list[Any]:
        """The ``result`` of each ok row, in the order of ``jobs``."""
        return [row["result"] for row in self.rows]

    @property
    def ok(self) -> bool:
        """True when no job failed."""
        return not self.failures


# ---------------------------------------------------------------------------------------------
# The results file: JSON lines, appended one whole line per os.write.


def _encode_row(row: Mapping[str, Any]) -> bytes:
    return (_dumps(dict(row)) + "\n").encode("ascii")


def _write_line(fd: int, data: bytes) -> None:
    # One os.write of the whole line to an O_APPEND descriptor: the kernel places it at the end
    # in one piece, so a reader sees either the whole row or none of it; only a kill in the
    # middle of the write (or a full disk) can leave a short tail, which read_rows tolerates.
    written = os.write(fd, data)
    while written < len(data):  # short writes happen only on a full disk or a signal
        written += os.write(fd, data[written:])
    os.fsync(fd)


def _open_append(path: Path) -> int:
    return os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)


def append_row(path: str | os.PathLike[str], row: Mapping[str, Any]) -> None:
    """Append one JSON row to the JSON-lines file ``path`` atomically and durably.

    Raises ValueError if ``row`` is not JSON-serialisable (NaN and infinities included).
    """
    try:
        data = _encode_row(row)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"row is not JSON-serialisable: {exc}") from None
    fd = _open_append(Path(path))
    try:
        _write_line(fd, data)
    finally:
        os.close(fd)


@dataclass(frozen=True)
class _Parsed:
    """A results file split into its good rows and what is wrong with its tail."""

    rows: list[dict[str, Any]]
    """The complete JSON-object rows, in file order."""

    corrupt_tail: bytes | None
    """The unreadable last line (a driver killed mid-write), or None."""

    needs_newline: bool
    """The last row parses but lacks its newline: the next append would glue onto it."""


def _parse(path: Path) -> _Parsed:
    data = path.read_bytes()
    lines = data.split(b"\n")
    # A file written only by append_row ends with a newline, so the last piece is empty;
    # anything else there is a line whose write did not finish.
    tail = lines.pop()
    rows: list[dict[str, Any]] = []
    for number, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        row = _loads_row(line)
        if row is None:
            if number == len(lines) and not tail:
                # The last complete line is damaged; treat it like a truncated tail.
                return _Parsed(rows, line, needs_newline=False)
            raise ValueError(
                f"{path}: line {number} is not a JSON object row and is not the last line; "
                f"this is not the trace of an interrupted write, so it is left for you to "
                f"inspect: {line[:80]!r}"
            )
        rows.append(row)
    if tail.strip():
        row = _loads_row(tail)
        if row is None:
            return _Parsed(rows, tail, needs_newline=False)
        rows.append(row)
        return _Parsed(rows, None, needs_newline=True)
    return _Parsed(rows, None, needs_newline=False)


def _loads_row(line: bytes) -> dict[str, Any] | None:
    try:
        row = json.loads(line)
    except (ValueError, UnicodeDecodeError):
        return None
    return row if isinstance(row, dict) else None


def _warn_corrupt(path: Path, tail: bytes, action: str) -> None:
    warnings.warn(
        f"{path}: the last line is truncated or corrupt (a driver killed mid-write?); "
        f"{action}: {tail[:80]!r}",
        RuntimeWarning,
        stacklevel=3,
    )


def read_rows(path: str | os.PathLike[str]) -> list[dict[str, Any]]:
    """All rows of the JSON-lines results file ``path``, in file order.

    A truncated or corrupt *last* line, what a driver killed in the middle of a write leaves,
    is skipped with a RuntimeWarning; a corrupt line anywhere else raises ValueError. A missing
    file reads as no rows.
    """
    p = Path(path)
    if not p.exists():
        return []
    parsed = _parse(p)
    if parsed.corrupt_tail is not None:
        _warn_corrupt(p, parsed.corrupt_tail, "skipped it")
    return parsed.rows


def latest_rows(path: str | os.PathLike[str]) -> dict[str, dict[str, Any]]:
    """The last row per job id in ``path`` (later rows win), keyed by id in first-seen order.

    Rows without a string ``id`` raise ValueError.
    """
    latest: dict[str, dict[str, Any]] = {}
    for row in read_rows(path):
        job_id = row.get("id")
        if not isinstance(job_id, str):
            raise ValueError(f"{path}: row without a string 'id': {_dumps(row)[:80]}")
        latest[job_id] = row
    return latest


def _rewrite_atomically(path: Path, rows: Iterable[Mapping[str, Any]]) -> None:
    # At every instant the path holds either the old file or the whole new one.
    atomic_write_bytes(path, b"".join(_encode_row(row) for row in rows))


def _move_aside(path: Path) -> Path:
    stamp = _dt.datetime.now(_dt.timezone.utc).strftime("%Y%m%dT%H%M%SZ")
    target = path.with_name(f"{path.name}.{stamp}.bak")
    n = 1
    while target.exists():  # never overwrite an earlier backup
        target = path.with_name(f"{path.name}.{stamp}-{n}.bak")
        n += 1
    os.replace(path, target)
    return target


# ---------------------------------------------------------------------------------------------
# Running one job (in whichever process the backend chose).


def _resolve(fn: str) -> Callable[..., Any]:
    module_name, attr = fn.split(":")
    module = importlib.import_module(module_name)
    try:
        target = getattr(module, attr)
    except AttributeError:
        raise AttributeError(f"module {module_name!r} has no attribute {attr!r}") from None
    if not callable(target):
        raise TypeError(f"{fn} is not callable")
    return target


def _now_utc() -> str:
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="milliseconds")


def _execute(fn: str, kwargs: dict[str, Any]) -> dict[str, Any]:
    """Run ``fn(**kwargs)`` and return the outcome half of a row; never raises for job errors."""
    start = time.perf_counter()
    try:
        result = _resolve(fn)(**kwargs)
        try:
            # Normalise to what the file will hold, here in the worker, so the traceback of an
            # unserialisable result points at the job and every backend returns the same thing.
            result = json.loads(_dumps(result))
        except (TypeError, ValueError) as exc:
            raise TypeError(f"the return value of {fn} is not JSON-serialisable: {exc}") from None
        outcome: dict[str, Any] = {"status": "ok", "result": result}
    except (Exception, SystemExit) as exc:  # a job calling sys.exit is a failed job, not a stop
        outcome = {
            "status": "error",
            "error": f"{type(exc).__name__}: {exc}",
            "traceback": traceback.format_exc(),
        }
    outcome["seconds"] = time.perf_counter() - start
    outcome["finished_at"] = _now_utc()
    return outcome


def _make_row(job: Job, outcome: Mapping[str, Any]) -> dict[str, Any]:
    merged = {"id": job.id, "fn": job.fn, "kwargs": dict(job.kwargs), **outcome}
    keys = _ROW_KEYS_OK if merged["status"] == "ok" else _ROW_KEYS_ERROR
    return {k: merged[k] for k in keys}


def _error_outcome(message: str, tb: str = "", seconds: float = 0.0) -> dict[str, Any]:
    return {
        "status": "error",
        "error": message,
        "traceback": tb or message,
        "seconds": seconds,
        "finished_at": _now_utc(),
    }


def _init_worker(parent_pid: int, ready: Any) -> None:
    """Pool-worker initializer: say the worker booted, and exit when the driver is gone
    (a SIGKILLed driver leaves orphans that would otherwise wait on the task queue forever)."""
    ready.set()

    def watch() -> None:
        while True:
            time.sleep(_PARENT_POLL_S)
            if os.getppid() != parent_pid:
                os._exit(1)

    threading.Thread(target=watch, name="hal-runner-parent-watch", daemon=True).start()


# ---------------------------------------------------------------------------------------------
# Backends: each yields (job, outcome) as jobs finish, in whatever order they finish.


def _run_inline(jobs: Sequence[Job]) -> Iterator[tuple[Job, dict[str, Any]]]:
    for job in jobs:
        yield job, _execute(job.fn, dict(job.kwargs))


def _run_process(jobs: Sequence[Job], workers: int) -> Iterator[tuple[Job, dict[str, Any]]]:
    # "spawn": workers start from a clean interpreter, so a driver holding threads or a CUDA /
    # MuJoCo context cannot hand a half-copied lock to a child (the fork hazard); spawn also
    # carries the driver's sys.path to the workers, so what the driver imports, they import.
    context = multiprocessing.get_context("spawn")
    queue = list(reversed(jobs))  # pop() from the end keeps the order of jobs
    while queue:
        # Set by the first worker that gets as far as the initializer: a pool that breaks
        # before any worker booted is a broken set-up (most often a driver script without a
        # main guard), not a job that killed its worker, and retrying it would loop.
        ready = context.Event()
        executor = cf.ProcessPoolExecutor(
            max_workers=workers,
            mp_context=context,
            initializer=_init_worker,
            initargs=(os.getpid(), ready),
        )
        in_flight: dict[cf.Future[dict[str, Any]], Job] = {}
        broken = False
        try:
            # Keep only `workers` jobs in flight so that a dying worker takes down few jobs
            # and the rest are still queued here, ready for a fresh pool.
            while queue or in_flight:
                while queue and len(in_flight) < workers and not broken:
                    job = queue.pop()
                    try:
                        in_flight[executor.submit(_execute, job.fn, dict(job.kwargs))] = job
                    except BrokenProcessPool:
                        queue.append(job)
                        broken = True
                if not in_flight:
                    break
                done, _ = cf.wait(in_flight, return_when=cf.FIRST_COMPLETED)
                for future in done:
                    job = in_flight.pop(future)
                    try:
                        outcome = future.result()
                    except BrokenProcessPool:
                        broken = True
                        if not ready.is_set():
                            queue.append(job)  # never started: no row for it
                            raise RuntimeError(
                                "the process pool's workers died before any of them booted; "
                                f"see their errors above. Most often: {_MAIN_GUARD_HINT}"
                            ) from None
                        outcome = _error_outcome(
                            "WorkerDied: a worker process of the pool died (killed, out of "
                            "memory or crashed) while this job was in flight; it may not be "
                            "the job that killed it. Rerun with resume=True "
                            f"({_RESUME_FLAG} on the hal command line) to retry it."
                        )
                    except Exception as exc:  # e.g. an outcome that failed to unpickle
                        outcome = _error_outcome(
                            f"{type(exc).__name__}: {exc}", traceback.format_exc()
                        )
                    yield job, outcome
                if broken and not in_flight:
                    break
        except BaseException:
            # Ctrl-C or a closed generator: stop the workers now rather than after their jobs.
            _terminate_pool(executor)
            raise
        executor.shutdown(wait=True, cancel_futures=True)


def _terminate_pool(executor: cf.ProcessPoolExecutor) -> None:
    # The public shutdown() waits for running jobs to finish; an interrupted sweep should stop
    # now. _processes is private, so tolerate its absence.
    processes = dict(getattr(executor, "_processes", None) or {})
    executor.shutdown(wait=False, cancel_futures=True)
    for process in processes.values():
        if process.is_alive():
            process.terminate()
    for process in processes.values():
        process.join(timeout=5)


def _import_ray() -> Any:
    try:
        import ray
    except ImportError as exc:
        raise ImportError(f"{_RAY_HINT} ({exc})") from exc
    return ray


def _run_ray(
    jobs: Sequence[Job], workers: int | None, address: str | None
) -> Iterator[tuple[Job, dict[str, Any]]]:
    ray = _import_ray()
    if not jobs:  # nothing to do: do not start a cluster for it
        return
    started_here = False
    if not ray.is_initialized():
        if address is None:
            # A local Ray: give its workers the driver's import path, as spawn does for the
            # process backend, so a job module importable here is importable there.
            paths = [p for p in sys.path if p]
            ray.init(
                num_cpus=workers,
                include_dashboard=False,
                runtime_env={"env_vars": {"PYTHONPATH": os.pathsep.join(paths)}},
            )
        else:
            ray.init(address=address)
        started_here = True
    try:
        remote = ray.remote(num_cpus=1)(_execute)
        refs = {remote.remote(job.fn, dict(job.kwargs)): job for job in jobs}
        try:
            while refs:
                done, _ = ray.wait(list(refs), num_returns=1)
                for ref in done:
                    job = refs.pop(ref)
                    try:
                        outcome = ray.get(ref)
                    except Exception as exc:  # a crashed worker or a lost node, not a job error
                        outcome = _error_outcome(
                            f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}",
                            traceback.format_exc(),
                        )
                    yield job, outcome
        except BaseException:
            for ref in refs:
                ray.cancel(ref, force=True)
            raise
    finally:
        if started_here:
            ray.shutdown()


# ---------------------------------------------------------------------------------------------
# The driver.


def _check_jobs(jobs: Sequence[Job]) -> None:
    seen: set[str] = set()
    duplicates: list[str] = []
    for job in jobs:
        if not isinstance(job, Job):
            raise ValueError(f"jobs must be Job instances, got {type(job).__name__}: {job!r}")
        if job.id in seen and job.id not in duplicates:
            duplicates.append(job.id)
        seen.add(job.id)
    if duplicates:
        raise ValueError(f"duplicate job ids in the sweep: {duplicates[:5]!r}")


def _check_resolvable(jobs: Sequence[Job]) -> None:
    # Fail before the sweep starts rather than with one identical error row per job.
    for fn in dict.fromkeys(job.fn for job in jobs):
        try:
            _resolve(fn)
        except Exception as exc:
            first = next(job.id for job in jobs if job.fn == fn)
            raise ValueError(f"Job {first!r}: cannot import fn {fn!r}: {exc}") from exc


def _check_results_path(path: Path) -> None:
    """Refuse, before anything is touched, a results path that is not a rows file.

    The runner moves an old rows file aside and appends to the path; done to a folder or to a
    file of the user's, that would hide or grow something that is not ours.
    """
    if path.is_dir():
        raise ValueError(
            f"results_path {str(path)!r} is a directory; pass a rows file inside it, e.g. "
            f"{str(path / 'results.rows.jsonl')!r} (nothing was moved)"
        )
    if path.suffix != ".jsonl":
        raise ValueError(
            f"results_path must be a JSON-lines rows file whose name ends in .jsonl, got {str(path)!r}"
        )
    if path.exists() and not path.is_file():
        raise ValueError(f"results_path {str(path)!r} exists and is not a regular file")
    if path.exists() and path.stat().st_size:
        parsed = _parse(path)  # raises on a damaged line that is not the last
        if parsed.corrupt_tail is not None and not parsed.corrupt_tail.lstrip().startswith(b"{"):
            raise ValueError(
                f"results_path {str(path)!r} is not a rows file (its last line is not a JSON "
                f"row: {parsed.corrupt_tail[:40]!r}); pass a new path (nothing was moved)"
            )
        for number, row in enumerate(parsed.rows, start=1):
            if not isinstance(row.get("id"), str):
                raise ValueError(
                    f"results_path {str(path)!r} is not a rows file: row {number} has no string "
                    f"'id'; pass a new path (nothing was moved)"
                )


def _prepare_file(path: Path, resume: bool) -> list[dict[str, Any]]:
    """Make ``path`` ready for appending; return the rows a resume keeps."""
    path.parent.mkdir(parents=True, exist_ok=True)
    if not path.exists() or path.stat().st_size == 0:
        return []
    if not resume:
        backup = _move_aside(path)
        print(f"hal runner: moved the existing {path} aside to {backup}", file=sys.stderr)
        return []
    parsed = _parse(path)
    if parsed.corrupt_tail is not None or parsed.needs_newline:
        if parsed.corrupt_tail is not None:
            _warn_corrupt(path, parsed.corrupt_tail, "dropped it and rewrote the file")
        _rewrite_atomically(path, parsed.rows)
    return parsed.rows


def _done_rows(jobs: Sequence[Job], existing: Sequence[Mapping[str, Any]]) -> dict[str, dict]:
    """The last ok row of each job of this sweep found in ``existing``."""
    wanted = {job.id: job for job in jobs}
    done: dict[str, dict[str, Any]] = {}
    stale: list[str] = []
    for row in existing:
        job = wanted.get(row.get("id"))  # type: ignore[arg-type]
        if job is None or row.get("status") != "ok":
            continue
        if row.get("fn") != job.fn or row.get("kwargs") != dict(job.kwargs):
            stale.append(job.id)
            continue
        done[job.id] = dict(row)
    if stale:
        # Same id, different work: reusing that row would mix results of two configurations.
        raise ValueError(
            f"the results file has ok rows whose fn/kwargs differ from the current jobs with "
            f"the same id: {sorted(set(stale))[:5]!r}; give changed jobs new ids, or start "
            f"fresh with resume=False (the old file is kept as a .bak)"
        )
    return done


def _first_line(text: str) -> str:
    return text.splitlines()[0] if text else ""


def _summary(
    desc: str | None, n_ok: int, failures: Sequence[Mapping[str, Any]], n_skipped: int, s: float
) -> str:
    head = f"sweep{f' {desc}' if desc else ''}: {n_ok} ok, {len(failures)} failed"
    head += f", {n_skipped} skipped (already done) in {s:.1f} s"
    if not failures:
        return head
    named = "; ".join(
        f"{row['id']}: {_first_line(str(row.get('error', '')))}"
        for row in failures[:_SUMMARY_MAX_NAMED]
    )
    more = len(failures) - _SUMMARY_MAX_NAMED
    tail = f"; and {more} more (see the results file)" if more > 0 else ""
    return f"{head}; failed: {named}{tail}"


def run_sweep(
    jobs: Sequence[Job],
    results_path: str | os.PathLike[str],
    *,
    backend: str = "process",
    workers: int | None = None,
    resume: bool = False,
    address: str | None = None,
    progress: bool = True,
    desc: str | None = None,
) -> SweepResult:
    """Run every job and append one JSON row per finished job to ``results_path``.

    Args:
        jobs: the sweep; ids must be unique.
        results_path: JSON-lines rows file (name ending in ``.jsonl``) the rows are appended to;
            its directory is created. A directory, a name without ``.jsonl`` or an existing
            file that is not a rows file is refused with a ValueError before anything is
            moved or written.
        backend: ``"inline"`` (this process, in order), ``"process"`` (a local pool of
            ``workers`` spawned processes) or ``"ray"`` (a local Ray started on demand with
            ``workers`` CPUs, or the cluster at ``address``; needs ``pip install 'hal-gym[ray]'``).
        workers: parallel workers; default ``os.cpu_count()``. Ignored by ``"inline"``.
        resume: keep the rows already in ``results_path`` and run only the jobs without an
            ``ok`` row there (failed jobs are retried); a corrupt last line is dropped with a
            warning. When False, an existing non-empty file is moved aside to
            ``<name>.<UTC timestamp>.bak`` and the sweep starts fresh.
        address: Ray cluster address (e.g. ``"auto"`` or ``"ray://host:10001"``); ray only.
        progress: show one tqdm bar over all jobs.
        desc: label of the progress bar and the summary line.

    A job that raises gets an ``error`` row with its traceback and the sweep goes on; so does a
    job whose pool worker died. Ctrl-C stops the workers and leaves every finished row on disk.
    """
    start = time.perf_counter()
    if getattr(multiprocessing.current_process(), "_inheriting", False):
        # We are a spawned worker re-importing a driver script that lacks a main guard; going
        # on would move the driver's results file aside and start a sweep inside the worker.
        raise RuntimeError(f"run_sweep called while a worker process boots: {_MAIN_GUARD_HINT}")
    if backend not in BACKENDS:
        raise ValueError(f"unknown backend {backend!r}; choose one of {', '.join(BACKENDS)}")
    if workers is not None and (not isinstance(workers, int) or workers < 1):
        raise ValueError(f"workers must be a positive int or None, got {workers!r}")
    if address is not None and backend != "ray":
        raise ValueError(f"address is for the 'ray' backend only, got backend={backend!r}")
    jobs = list(jobs)
    _check_jobs(jobs)
    if backend == "ray":
        _import_ray()  # before touching the results file
    if backend != "ray" or address is None:
        _check_resolvable(jobs)
    n_workers = workers or os.cpu_count() or 1

    path = Path(results_path)
    _check_results_path(path)
    done = _done_rows(jobs, _prepare_file(path, resume))
    todo = [job for job in jobs if job.id not in done]
    fresh: dict[str, dict[str, Any]] = {}

    if backend == "inline":
        stream = _run_inline(todo)
    elif backend == "process":
        stream = _run_process(todo, min(n_workers, max(len(todo), 1)))
    else:
        stream = _run_ray(todo, workers, address)

    from tqdm.auto import tqdm  # a dependency; imported here to keep `import runner` light

    bar = tqdm(total=len(todo), desc=desc or "sweep", disable=not progress, file=sys.stderr)
    fd = _open_append(path)
    try:
        n_failed = 0
        for job, outcome in stream:
            row = _make_row(job, outcome)
            _write_line(fd, _encode_row(row))  # the driver is the only writer of the file
            fresh[job.id] = row
            if row["status"] != "ok":
                n_failed += 1
                bar.set_postfix(failed=n_failed, refresh=False)
            bar.update(1)
    except KeyboardInterrupt:
        bar.close()
        print(
            f"hal runner: interrupted; {len(fresh)} rows of this run are in {path}; "
            f"rerun with resume=True ({_RESUME_FLAG} on the hal command line) to finish the "
            f"other {len(todo) - len(fresh)} jobs",
            file=sys.stderr,
        )
        raise
    finally:
        stream.close()
        os.close(fd)
        bar.close()

    # Rows of this run win over resumed ones; only ok rows are results.
    latest = {**done, **fresh}
    rows = tuple(latest[j.id] for j in jobs if latest.get(j.id, {}).get("status") == "ok")
    failures = tuple(fresh[j.id] for j in jobs if fresh.get(j.id, {}).get("status") == "error")
    seconds = time.perf_counter() - start
    print(_summary(desc, len(rows), failures, len(done), seconds), file=sys.stderr)
    return SweepResult(
        rows=rows, failures=failures, n_run=len(fresh), n_skipped=len(done), seconds=seconds
    )
