"""What both domains of the studio share: the error a request is refused with, checks of the
JSON a page sends, PNG encoding of pictures, and an undo stack.

Nothing here knows a web framework: the sessions raise :class:`StudioError` and the ASGI app
turns it into an HTTP 400 whose body names what was wrong.
"""

from __future__ import annotations

import math
import os
import struct
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

__all__ = ["StudioError", "require", "number", "integer", "points", "png_bytes", "UndoStack", "remove_file"]

#: The most points a drawn stroke may hold (a stroke across a board at 4 px spacing is ~300).
MAX_POINTS = 5000


class StudioError(ValueError):
    """A request the studio refuses; the message says what was wrong (the app answers 400)."""


def require(body: Any, name: str) -> Any:
    """body[name] of a JSON object, or a StudioError naming the missing field."""
    if not isinstance(body, dict):
        raise StudioError(f"the request body must be a JSON object, got {type(body).__name__}")
    if name not in body:
        raise StudioError(f"missing field {name!r}")
    return body[name]


def number(value: Any, name: str) -> float:
    """A finite JSON number (not a bool)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise StudioError(f"{name} must be a finite number, got {value!r}")
    return float(value)


def integer(value: Any, name: str, lo: int | None = None, hi: int | None = None) -> int:
    """A JSON integer (not a bool, not 1.5) within [lo, hi]."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not float(value).is_integer():
        raise StudioError(f"{name} must be an integer, got {value!r}")
    v = int(value)
    if (lo is not None and v < lo) or (hi is not None and v > hi):
        raise StudioError(f"{name} must lie in {lo}..{hi}, got {v}")
    return v


def points(value: Any, name: str, *, min_points: int = 1) -> np.ndarray:
    """A list of [a, b] number pairs as an (N, 2) float array."""
    if not isinstance(value, list):
        raise StudioError(f"{name} must be a list of [x, y] pairs, got {type(value).__name__}")
    if len(value) < min_points:
        raise StudioError(f"{name} needs at least {min_points} points, got {len(value)}")
    if len(value) > MAX_POINTS:
        raise StudioError(f"{name} holds {len(value)} points; at most {MAX_POINTS} are accepted")
    out = np.empty((len(value), 2))
    for i, p in enumerate(value):
        if not isinstance(p, list) or len(p) != 2:
            raise StudioError(f"{name}[{i}] must be an [x, y] pair, got {p!r}")
        out[i] = number(p[0], f"{name}[{i}][0]"), number(p[1], f"{name}[{i}][1]")
    return out


def png_bytes(rgb: np.ndarray) -> bytes:
    """An (H, W, 3) uint8 image as PNG bytes (zlib only: no imaging library on the request path)."""
    img = np.ascontiguousarray(rgb, dtype=np.uint8)
    if img.ndim != 3 or img.shape[2] != 3:
        raise ValueError(f"png_bytes needs an (H, W, 3) image, got shape {img.shape}")
    h, w, _ = img.shape
    raw = np.concatenate([np.zeros((h, 1), dtype=np.uint8), img.reshape(h, w * 3)], axis=1).tobytes()

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0)) + chunk(
        b"IDAT", zlib.compress(raw, 6)
    ) + chunk(b"IEND", b"")


def remove_file(path: Path) -> None:
    """Delete an advice file that no longer holds anything (undo of the first piece of advice)."""
    try:
        os.unlink(path)
    except FileNotFoundError:
        pass


@dataclass(frozen=True)
class UndoEntry:
    """One reversible change of the advice: what it was, and how to take it back."""

    label: str
    """Shown on the Undo button, e.g. "correction at step 12"."""
    revert: Callable[[], None]
    """Restores the advice (and its file) to what it was before the change."""


class UndoStack:
    """The advice changes of a session, newest last."""

    def __init__(self) -> None:
        self._items: list[UndoEntry] = []

    def push(self, label: str, revert: Callable[[], None]) -> None:
        self._items.append(UndoEntry(label, revert))

    def pop(self) -> str:
        if not self._items:
            raise StudioError("nothing to undo")
        entry = self._items[-1]
        entry.revert()  # first: a revert that fails keeps its entry, so nothing is lost
        self._items.pop()
        return entry.label

    @property
    def label(self) -> str | None:
        return self._items[-1].label if self._items else None

    def __len__(self) -> int:
        return len(self._items)
