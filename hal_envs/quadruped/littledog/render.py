"""Offscreen frames of the simulated LittleDog and Figure-4-style image strips of a crossing.

A thin layer over ``mujoco.Renderer`` (use ``MUJOCO_GL=egl`` on a headless machine) with the
model's tracking camera; it rebuilds itself when the simulator's model was recompiled for a board
of another grid shape and re-uploads the heightfield to the GPU when the board changed in place.
``save_strip`` tiles frames into one PNG (matplotlib only); ``save_video`` writes an animated GIF
through ``imageio`` (the ``video`` extra). Running a plan to get the
frames is ``rollout``'s job (``rollout.render_crossing``), so this module needs no controller.
"""

from __future__ import annotations

from pathlib import Path
from typing import Optional, Sequence

import mujoco
import numpy as np

from hal_envs._io import atomic_save

from .model import LittleDogSim

__all__ = ["LittleDogRenderer", "save_strip", "save_video"]

DEFAULT_WIDTH = 480  # px: legible legs in a strip of 6-8 frames
DEFAULT_HEIGHT = 360
STRIP_FRAMES = 6  # frames in a strip, like the paper's Figure 4


class LittleDogRenderer:
    """Renders ``sim`` from its ``track`` camera (a camera following the trunk's centre of mass)."""

    def __init__(self, sim: LittleDogSim, width: int = DEFAULT_WIDTH, height: int = DEFAULT_HEIGHT, camera: str = "track"):
        if width < 16 or height < 16:
            raise ValueError(f"frame size must be at least 16x16, got {width}x{height}")
        self.sim = sim
        self.width, self.height, self.camera = int(width), int(height), camera
        self._renderer: Optional[mujoco.Renderer] = None
        self._model = None

    def _ensure(self) -> mujoco.Renderer:
        if self._renderer is None or self._model is not self.sim.model:
            self.close()
            self._renderer = mujoco.Renderer(self.sim.model, height=self.height, width=self.width)
            self._model = self.sim.model
        return self._renderer

    def upload_heightfield(self) -> None:
        """Push ``model.hfield_data`` to the GPU after the board changed in place."""
        if self._renderer is not None and self._model is self.sim.model:
            ctx = getattr(self._renderer, "_mjr_context", None)
            if ctx is not None:
                mujoco.mjr_uploadHField(self.sim.model, ctx, 0)

    def render(self) -> np.ndarray:
        """An (height, width, 3) uint8 frame."""
        r = self._ensure()
        r.update_scene(self.sim.data, camera=self.camera)
        return r.render().copy()

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
        self._renderer = None
        self._model = None


def save_strip(frames: Sequence[np.ndarray], path: str | Path, n: int = STRIP_FRAMES, columns: Optional[int] = None) -> Path:
    """Tile ``n`` evenly spaced frames (first and last included) into one PNG at ``path``."""
    if len(frames) == 0:
        raise ValueError("save_strip needs at least one frame")
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.image as mpimg

    idx = np.unique(np.linspace(0, len(frames) - 1, min(n, len(frames))).round().astype(int))
    chosen = [np.asarray(frames[i]) for i in idx]
    h, w = chosen[0].shape[:2]
    if any(f.shape != chosen[0].shape for f in chosen):
        raise ValueError("all frames must have the same shape")
    cols = int(columns or len(chosen))
    rows = int(np.ceil(len(chosen) / cols))
    pad = 4
    canvas = np.full((rows * h + (rows - 1) * pad, cols * w + (cols - 1) * pad, 3), 255, dtype=np.uint8)
    for k, f in enumerate(chosen):
        r, c = divmod(k, cols)
        canvas[r * (h + pad) : r * (h + pad) + h, c * (w + pad) : c * (w + pad) + w] = f[..., :3]
    # Into memory first, then in place atomically: a kill mid-save keeps the old strip.
    return atomic_save(path, lambda buf: mpimg.imsave(buf, canvas, format="png"))


def save_video(frames: Sequence[np.ndarray], path: str | Path, fps: int = 10, scale: int = 1) -> Path:
    """Write frames as an animated GIF (or any format imageio has a plugin for, by extension),
    every ``scale``-th pixel kept, atomically; needs the ``video`` extra (imageio)."""
    try:
        import imageio.v2 as imageio
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError("save_video needs imageio: pip install 'hal-gym[video]' (or imageio); save_strip needs only matplotlib") from exc
    if len(frames) == 0:
        raise ValueError("save_video needs at least one frame")
    if not (isinstance(fps, int) and fps > 0) or not (isinstance(scale, int) and scale >= 1):
        raise ValueError(f"fps and scale must be positive integers, got fps={fps!r}, scale={scale!r}")
    small = [np.ascontiguousarray(np.asarray(f)[::scale, ::scale, :3]) for f in frames]
    fmt = Path(path).suffix.lstrip(".").upper() or "GIF"
    extra = {"duration": 1000.0 / fps, "loop": 0} if fmt == "GIF" else {"fps": fps}
    return atomic_save(path, lambda buf: imageio.mimsave(buf, small, format=fmt, **extra))
