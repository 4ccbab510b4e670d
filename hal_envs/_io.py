"""Files the suite writes and reads: atomic writes, stale temp files, and ``.npz`` archives.

Whatever a user keeps (boards, advice, rewards, rows, leaderboards, pictures) is written through
:func:`atomic_write_bytes`: the bytes go to a temp file ``.<name>.<pid>.<random>.tmp`` in the
target's folder, are fsynced, and ``os.replace`` puts them in place, so at every instant the
path holds either the old file or the whole new one. A writer killed with SIGKILL cannot delete
its temp file; the next write of the same name removes the temp files whose writer process is
gone (:func:`clean_stale_temps`). Archives are read with :func:`open_npz`, which never unpickles
and tells a file that is not an ``.npz`` archive from a damaged one.

This module is the ground floor's (``hal_envs`` imports nothing of ``hal_learn``);
``hal_learn._io`` re-exports it, so the suite has one implementation.
"""

from __future__ import annotations

import io
import os
import re
import tempfile
import time
import zipfile
from pathlib import Path
from typing import Any, Callable

import numpy as np

__all__ = ["atomic_write_bytes", "atomic_save", "clean_stale_temps", "open_npz", "npz_array"]

# A temp file of a writer without a pid in its name (the format before pids were recorded) is
# stale once it is this old (s): no write of ours takes an hour.
_STALE_AGE_S = 3600.0
# Temp names: "." + target name + "." + writer pid + "." + mkstemp's random part + ".tmp".
_TEMP_RE = re.compile(r"^\.(?P<name>.+)\.(?P<pid>\d+)\.(?P<rand>[A-Za-z0-9_]+)\.tmp$")
_OLD_TEMP_RE = re.compile(r"^\.(?P<name>.+)\.(?P<rand>[A-Za-z0-9_]{8})\.tmp$")
# The first bytes of a zip archive (np.savez writes one): a local file header, or the
# end-of-central-directory record of an empty archive.
_ZIP_MAGIC = (b"PK\x03\x04", b"PK\x05\x06")


def _read_umask() -> int:
    """The process's umask (read by setting and restoring it: there is no getter). Read once,
    at import, so no writer thread ever sees the brief swap."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


_UMASK = _read_umask()


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` through a fsynced temp file in the same folder and os.replace.

    Creates the folder if needed and removes stale temp files of earlier writes of the same
    name whose writer was killed. Refuses a path that is an existing directory.
    """
    target = Path(path)
    if target.is_dir():
        raise IsADirectoryError(f"cannot write a file to {target}: it is a directory")
    target.parent.mkdir(parents=True, exist_ok=True)
    clean_stale_temps(target)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.{os.getpid()}.", suffix=".tmp", dir=target.parent)
    try:
        # mkstemp makes the temp file 0600; the file it becomes should have the mode a plain
        # open() would give (0666 less the umask), or every saved leaderboard, advice file and
        # picture would be private to its writer.
        os.fchmod(fd, 0o666 & ~_UMASK)
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, target)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    _fsync_dir(target.parent)


def atomic_save(path: str | os.PathLike, write: Callable[[io.BytesIO], object]) -> Path:
    """``write(buffer)`` into memory, then :func:`atomic_write_bytes` to ``path``; returns it.

    For writers that want a file object (``np.savez``, ``Figure.savefig``, an SB3 model's
    ``save``), so that what they write reaches the path whole or not at all.
    """
    buf = io.BytesIO()
    write(buf)
    atomic_write_bytes(path, buf.getvalue())
    return Path(path)


def _pid_alive(pid: int) -> bool:
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's live process
        return True
    return True


def clean_stale_temps(target: str | os.PathLike) -> list[Path]:
    """Remove the temp files that killed writes of ``target`` left in its folder.

    A temp file is stale when the process named in it no longer runs (or, for a name without a
    pid, when it is over an hour old). Temp files of live writers are kept. Returns the paths
    removed.
    """
    target = Path(target)
    folder = target.parent if str(target.parent) else Path(".")
    prefix = f".{target.name}."
    removed: list[Path] = []
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return removed
    now = time.time()
    for entry in entries:
        if not (entry.name.startswith(prefix) and entry.name.endswith(".tmp")):
            continue
        m = _TEMP_RE.match(entry.name)
        if m is not None and m.group("name") == target.name:
            stale = not _pid_alive(int(m.group("pid")))
        else:
            old = _OLD_TEMP_RE.match(entry.name)
            if old is None or old.group("name") != target.name:
                continue
            try:
                stale = now - entry.stat().st_mtime > _STALE_AGE_S
            except OSError:
                continue
        if stale:
            try:
                os.unlink(entry.path)
                removed.append(Path(entry.path))
            except OSError:  # removed by someone else meanwhile, or not ours to remove
                pass
    return removed


def _fsync_dir(directory: Path) -> None:
    # Make the rename itself durable; some platforms cannot open a directory, and then the
    # rename is still done, just not forced to disk.
    try:
        dfd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(dfd)
    except OSError:
        pass
    finally:
        os.close(dfd)


def open_npz(path: str | os.PathLike, *, what: str = "file") -> Any:
    """Open an ``.npz`` archive with ``allow_pickle=False`` (use it as a context manager).

    Raises FileNotFoundError for a missing path and ValueError naming the path for a directory,
    a file that is not a zip archive (a text file renamed ``.npz``, say) or a damaged archive;
    ``what`` says what the file should have been (e.g. ``"PathDemo file"``).
    """
    p = Path(path)
    if not p.exists():
        raise FileNotFoundError(f"{what} {p} does not exist")
    if p.is_dir():
        raise ValueError(f"{what} {p} is a directory, not an .npz archive")
    with open(p, "rb") as fh:
        head = fh.read(4)
    if head not in _ZIP_MAGIC:
        raise ValueError(
            f"{what} {p} is not an .npz archive (it starts with {head!r}, not a zip header); "
            f"pass a file written by the suite's save()"
        )
    try:
        return np.load(p, allow_pickle=False)
    except (ValueError, OSError, zipfile.BadZipFile, EOFError) as exc:
        raise ValueError(f"{what} {p} is a damaged .npz archive: {exc}") from None


def npz_array(archive: Any, key: str, path: str | os.PathLike, *, what: str = "file") -> np.ndarray:
    """``archive[key]`` as an array, or a ValueError naming the file and the missing or
    unreadable (pickled, truncated) member."""
    if key not in archive.files:
        raise ValueError(f"{what} {path} has no array {key!r} (it has {sorted(archive.files)[:8]})")
    try:
        return archive[key]
    except (ValueError, OSError, zipfile.BadZipFile, EOFError) as exc:
        raise ValueError(f"{what} {path}: array {key!r} cannot be read without unpickling or is damaged: {exc}") from None
