"""Top-down pictures of boards, body paths and footsteps, in the manner of the paper's
Figures 3 and 5: the height map in grey, body paths as lines, footsteps as dots. Pure matplotlib
on the Agg canvas (no display needed); :func:`render_rgb` returns an (H, W, 3) uint8 array for the
environments' ``rgb_array`` mode and :func:`save_plan_figure` writes the committed pictures.
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from hal_envs._io import atomic_save

from .terrain import Board

__all__ = ["draw_board", "draw_plan", "render_rgb", "save_plan_figure", "save_default_and_expert_figures", "LEG_COLORS"]

#: One colour per leg (FL, FR, HL, HR) for single-plan pictures.
LEG_COLORS = ("tab:red", "tab:orange", "tab:blue", "tab:cyan")
# Pixels per inch of rendered frames.
RENDER_DPI = 80


def draw_board(ax, board: Board) -> None:
    """The height map, top down, x to the right, start and goal lines dashed."""
    ax.imshow(
        board.heights.T,
        origin="lower",
        extent=(0.0, board.length, -board.width / 2, board.width / 2),
        cmap="gray",
        vmin=0.0,
        vmax=max(0.12, float(board.heights.max())),
        interpolation="nearest",
    )
    for x in (board.start_x, board.goal_x):
        ax.axvline(x, color="white", lw=0.8, ls="--")
    ax.set_xlim(0.0, board.length)
    ax.set_ylim(-board.width / 2, board.width / 2)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")


def draw_plan(ax, body_path: np.ndarray | None, footsteps: Sequence | None, color: str | None = None, label: str | None = None) -> None:
    """A body path (T, 2) as a line and footsteps [(leg, x, y, z), ...] as dots (coloured by
    leg when ``color`` is None)."""
    if body_path is not None and len(body_path):
        p = np.asarray(body_path)
        ax.plot(p[:, 0], p[:, 1], color=color or "yellow", lw=1.6, label=label)
    if footsteps:
        f = np.asarray([[s[0], s[1], s[2]] for s in footsteps], dtype=float)
        colors = color if color is not None else [LEG_COLORS[int(l)] for l in f[:, 0]]
        ax.scatter(f[:, 1], f[:, 2], s=7, c=colors, edgecolors="none", label=None if body_path is not None else label)


def render_rgb(board: Board, body_path: np.ndarray | None = None, footsteps: Sequence | None = None,
               marker: np.ndarray | None = None, title: str | None = None) -> np.ndarray:
    """An (H, W, 3) uint8 top-down picture of one board with one plan (and an optional marker
    point, e.g. the current body position)."""
    fig = Figure(figsize=(8.0, 3.4), dpi=RENDER_DPI)
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    draw_board(ax, board)
    draw_plan(ax, body_path, footsteps)
    if marker is not None:
        ax.plot([marker[0]], [marker[1]], marker="s", color="lime", ms=6)
    ax.set_title(title or board.name, fontsize=9)
    fig.tight_layout()
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[..., :3].copy()


def save_plan_figure(path: str | Path, panels: Sequence[tuple[Board, Sequence[tuple[object, str, str]]]], title: str = "") -> Path:
    """Write a figure with one panel per board; each panel draws plans given as
    (CrossingPlan, label, colour). Returns the path written."""
    fig = Figure(figsize=(9.0, 3.6 * len(panels)), dpi=110)
    FigureCanvasAgg(fig)
    for i, (board, plans) in enumerate(panels):
        ax = fig.add_subplot(len(panels), 1, i + 1)
        draw_board(ax, board)
        for plan, label, color in plans:
            draw_plan(ax, plan.body_path, plan.footsteps, color=color, label=label)
        ax.set_title(f"{board.name} board", fontsize=10)
        if plans:
            ax.legend(loc="upper right", fontsize=8, framealpha=0.8)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    path = Path(path)
    fmt = path.suffix.lstrip(".").lower() or "png"
    return atomic_save(path, lambda buf: fig.savefig(buf, format=fmt))


def save_default_and_expert_figures(out_dir: str | Path = "leaderboards") -> list[Path]:
    """Regenerate ``quadruped-plans-default.png`` and ``quadruped-plans-expert.png``: the plans
    of the default weights and of the synthetic expert on the training and testing boards."""
    from .expert import expert_crossing
    from .planner import plan_crossing
    from .terrain import testing_board, training_board

    out_dir = Path(out_dir)
    boards = [training_board(), testing_board()]
    default = [(b, [(plan_crossing(b), "default weights (no learning)", "red")]) for b in boards]
    expert = [(b, [(expert_crossing(b), "synthetic expert", "lime")]) for b in boards]
    return [
        save_plan_figure(out_dir / "quadruped-plans-default.png", default, "Body path and footsteps: default weights"),
        save_plan_figure(out_dir / "quadruped-plans-expert.png", expert, "Body path and footsteps: synthetic expert"),
    ]
