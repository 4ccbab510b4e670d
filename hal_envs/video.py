"""Videos of the envs: MP4 files written atomically through imageio (the ``video`` extra).

``pip install -e '.[video]'`` installs imageio, imageio-ffmpeg (a static ffmpeg, no system
package needed) and moviepy, which ``gymnasium.wrappers.RecordVideo`` of Gymnasium 1.x imports
to write its files. :func:`save_mp4` is the suite's own writer (``hal quadruped video``): H.264
in an MP4 at a given frame rate, written to a scratch folder first and then moved into place
in one ``os.replace``, so a killed write never leaves half a video under the target name.
:func:`read_video` reads one back (frames and frame rate), for tests and for checking a file.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Sequence

import numpy as np

from hal_envs._io import atomic_write_bytes

__all__ = ["save_mp4", "read_video", "VIDEO_EXTRA_HINT"]

#: What to install when imageio is missing.
VIDEO_EXTRA_HINT = "pip install -e '.[video]' (imageio, imageio-ffmpeg, moviepy)"


def _imageio():
    try:
        import imageio.v2 as imageio
        import imageio_ffmpeg  # noqa: F401  (the ffmpeg binary imageio writes MP4 with)
    except ImportError as exc:
        raise ImportError(f"writing videos needs the 'video' extra ({exc.name} is missing): {VIDEO_EXTRA_HINT}") from exc
    return imageio


def save_mp4(frames: Sequence[np.ndarray], path: str | os.PathLike, fps: float) -> Path:
    """Write ``frames`` ((H, W, 3) uint8, all one size) as an H.264 MP4 at ``fps`` to ``path``.

    The video lasts ``len(frames) / fps`` seconds. Frame sides must be even (H.264's 4:2:0
    chroma); odd ones are refused rather than silently resized.
    """
    if len(frames) == 0:
        raise ValueError("save_mp4 needs at least one frame")
    if not (isinstance(fps, (int, float, np.integer, np.floating)) and np.isfinite(fps) and fps > 0):
        raise ValueError(f"fps must be a finite number > 0, got {fps!r}")
    first = np.asarray(frames[0])
    if first.ndim != 3 or first.shape[2] != 3 or first.dtype != np.uint8:
        raise ValueError(f"frames must be (H, W, 3) uint8 arrays, got {first.dtype} {first.shape}")
    if first.shape[0] % 2 or first.shape[1] % 2:
        raise ValueError(f"frame sides must be even for H.264, got {first.shape[1]} x {first.shape[0]}")
    imageio = _imageio()
    target = Path(path)
    with tempfile.TemporaryDirectory(prefix=".hal-video-", dir=target.parent if target.parent.is_dir() else None) as tmp:
        scratch = Path(tmp) / "video.mp4"
        # macro_block_size=1: keep the frame as it is (the sides are even), no resizing
        with imageio.get_writer(scratch, fps=float(fps), codec="libx264", macro_block_size=1,
                                ffmpeg_log_level="error", pixelformat="yuv420p") as writer:
            for k, f in enumerate(frames):
                f = np.asarray(f)
                if f.shape != first.shape or f.dtype != np.uint8:
                    raise ValueError(f"frame {k} is {f.dtype} {f.shape}, frame 0 is uint8 {first.shape}")
                writer.append_data(f)
        atomic_write_bytes(target, scratch.read_bytes())
    return target


def read_video(path: str | os.PathLike) -> tuple[np.ndarray, float]:
    """(frames (N, H, W, 3) uint8, frames per second) of a video file, decoded with imageio."""
    imageio = _imageio()
    reader = imageio.get_reader(Path(path))
    try:
        fps = float(reader.get_meta_data()["fps"])
        frames = np.stack([np.asarray(f) for f in reader])
    finally:
        reader.close()
    return frames, fps
