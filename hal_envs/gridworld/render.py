"""Pictures of the multi-room gridworld: fast numpy frames for the envs, a matplotlib figure for reports.

The envs' ``rgb_array`` frames are drawn with numpy alone (no matplotlib import on the step or
render path): a per-cell image (reward or feature heat map on free cells, walls dark, the goal
green) is built once per world and cached by the env, then each frame copies it, upscales it by
``cell_px`` and stamps the agent and an optional path overlay. ``ansi`` frames are text: the
full cell map for small grids, a room-level map (each room shaded by its average cost, eq. 2)
for the paper's 111 x 111 grid. :func:`plot_world` is the report figure (matplotlib, Agg
canvas, no pyplot state): heat map, walls, start, goal and any number of labelled paths.
"""

from __future__ import annotations

from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from hal_envs._io import atomic_save
from hal_envs.gridworld.layout import GridLayout, GridWorld
from hal_envs.tabular import check_weights

__all__ = [
    "heat_values",
    "colormap",
    "cell_image",
    "upscale",
    "stamp_cells",
    "stamp_marker",
    "outline_room",
    "ansi_cells",
    "ansi_rooms",
    "default_cell_px",
    "plot_world",
]

# Viridis sampled at 0, 1/4, 1/2, 3/4, 1: enough anchors for a smooth, colour-blind-safe ramp.
_VIRIDIS = np.array(
    [(68, 1, 84), (59, 82, 139), (33, 145, 140), (94, 201, 98), (253, 231, 37)], dtype=np.float64
)
#: Colours (RGB) of the frame elements.
WALL_RGB = (40, 40, 40)
GOAL_RGB = (0, 200, 60)
START_RGB = (255, 255, 255)
AGENT_RGB = (230, 30, 30)
PATH_RGB = (255, 255, 255)
# The agent marker: a disc at least this many pixels in radius (a cell of the paper's grid is
# 4 px wide in a 444 px frame, too small to find), in a white ring of this width.
MARKER_MIN_RADIUS_PX = 10
MARKER_RING_PX = 2
# Target frame width in pixels when cell_px is not given.
_TARGET_PX = 512
# Shades of the room-level text map, cheapest room first.
_SHADES = "0123456789"


def heat_values(world: GridWorld, w: np.ndarray, heatmap: str | int = "reward") -> np.ndarray:
    """Per-state values to colour: R(s) = w . phi(s) for ``"reward"``, or feature k's phi_k(s)."""
    if isinstance(heatmap, str):
        if heatmap != "reward":
            raise ValueError(f'heatmap must be "reward" or a feature index, got {heatmap!r}')
        return world.features @ check_weights(w, world.mdp.n_features, "weights")
    k = int(heatmap)
    if k != heatmap or not 0 <= k < world.mdp.n_features:
        raise ValueError(f"heatmap feature index must lie in 0..{world.mdp.n_features - 1}, got {heatmap!r}")
    return world.features[:, k].copy()


def colormap(values: np.ndarray) -> np.ndarray:
    """Map values to viridis RGB (uint8, shape values.shape + (3,)), scaled to their own min..max."""
    v = np.asarray(values, dtype=np.float64)
    lo, hi = (float(v.min()), float(v.max())) if v.size else (0.0, 1.0)
    t = np.full(v.shape, 0.5) if hi - lo <= 1e-12 else (v - lo) / (hi - lo)
    x = t * (len(_VIRIDIS) - 1)
    i = np.clip(np.floor(x).astype(np.int64), 0, len(_VIRIDIS) - 2)
    f = (x - i)[..., None]
    rgb = _VIRIDIS[i] * (1.0 - f) + _VIRIDIS[i + 1] * f
    return np.rint(rgb).astype(np.uint8)


def cell_image(layout: GridLayout, values: np.ndarray, *, goal_states: Sequence[int] = ()) -> np.ndarray:
    """(size, size, 3) uint8: ``values`` (one per state) as a heat map, walls dark, goals green."""
    vals = np.asarray(values, dtype=np.float64)
    if vals.shape != (layout.n_states,):
        raise ValueError(f"values must have one entry per state ({layout.n_states}), got shape {vals.shape}")
    img = np.empty((layout.size, layout.size, 3), dtype=np.uint8)
    img[:] = WALL_RGB
    rows, cols = layout.state_cell[:, 0], layout.state_cell[:, 1]
    img[rows, cols] = colormap(vals)
    for g in goal_states:
        img[tuple(layout.state_cell[int(g)])] = GOAL_RGB
    return img


def default_cell_px(layout: GridLayout) -> int:
    """Pixels per cell so that a frame is about 512 pixels wide (at least 2)."""
    return max(2, _TARGET_PX // layout.size)


def upscale(img: np.ndarray, px: int) -> np.ndarray:
    """Nearest-neighbour upscaling of an (H, W, 3) image by an integer factor."""
    if px == 1:
        return img.copy()
    return np.repeat(np.repeat(img, px, axis=0), px, axis=1)


def stamp_cells(frame: np.ndarray, cells: np.ndarray, rgb: tuple[int, int, int], px: int, inset: int) -> None:
    """Paint a square, ``inset`` pixels inside each cell's block, for every (row, col) in cells."""
    cells = np.asarray(cells, dtype=np.int64).reshape(-1, 2)
    inset = min(inset, (px - 1) // 2)
    if cells.size == 0:
        return
    offs = np.arange(inset, px - inset)
    ys = (cells[:, 0:1] * px + offs)[:, :, None]
    xs = (cells[:, 1:2] * px + offs)[:, None, :]
    frame[ys, xs] = rgb


def stamp_marker(frame: np.ndarray, cell: np.ndarray, px: int, rgb: tuple[int, int, int] = AGENT_RGB) -> None:
    """Paint the agent marker centred on ``cell`` (row, col): a disc of radius
    max(0.45 px, MARKER_MIN_RADIUS_PX) in a white ring, clipped at the frame's edges."""
    r_out = max(0.45 * px, float(MARKER_MIN_RADIUS_PX))
    r_in = r_out - MARKER_RING_PX
    cy, cx = (float(cell[0]) + 0.5) * px, (float(cell[1]) + 0.5) * px
    h, w = frame.shape[:2]
    y0, y1 = max(0, int(cy - r_out)), min(h, int(np.ceil(cy + r_out)) + 1)
    x0, x1 = max(0, int(cx - r_out)), min(w, int(np.ceil(cx + r_out)) + 1)
    yy, xx = np.mgrid[y0:y1, x0:x1]
    d2 = (yy + 0.5 - cy) ** 2 + (xx + 0.5 - cx) ** 2
    patch = frame[y0:y1, x0:x1]
    patch[d2 <= r_out**2] = START_RGB
    patch[d2 <= r_in**2] = rgb


def outline_room(frame: np.ndarray, layout: GridLayout, room: int, rgb: tuple[int, int, int], px: int) -> None:
    """Draw a rectangle on the walls around a room (including its wall cells)."""
    i, j = layout.room_coords(room)
    p = layout.pitch
    y0, y1 = i * p * px, ((i + 1) * p + 1) * px
    x0, x1 = j * p * px, ((j + 1) * p + 1) * px
    t = max(3, px // 2)  # at least 3 px: readable on the paper's grid (4 px per cell)
    frame[y0 : y0 + t, x0:x1] = rgb
    frame[y1 - t : y1, x0:x1] = rgb
    frame[y0:y1, x0 : x0 + t] = rgb
    frame[y0:y1, x1 - t : x1] = rgb


def ansi_cells(layout: GridLayout, *, agent: int, goal: int, path: Sequence[int] | None = None) -> str:
    """Full text map: ``#`` wall, ``.`` free, ``*`` path, ``G`` goal, ``A`` agent."""
    grid = np.where(layout.free, ".", "#").astype("<U1")
    if path is not None and len(path):
        pc = layout.state_cell[np.asarray(path, dtype=np.int64)]
        grid[pc[:, 0], pc[:, 1]] = "*"
    grid[tuple(layout.state_cell[goal])] = "G"
    grid[tuple(layout.state_cell[agent])] = "A"
    return "\n".join("".join(row) for row in grid) + "\n"


def ansi_rooms(layout: GridLayout, room_costs: np.ndarray, *, agent_room: int, goal_room: int, header: str = "") -> str:
    """Room-level text map: each room a digit 0 (cheapest) .. 9 (dearest), ``A`` and ``G`` rooms."""
    costs = np.asarray(room_costs, dtype=np.float64)
    lo, hi = float(costs.min()), float(costs.max())
    t = np.zeros_like(costs) if hi - lo <= 1e-12 else (costs - lo) / (hi - lo)
    chars = np.array(list(_SHADES))[np.minimum((t * len(_SHADES)).astype(np.int64), len(_SHADES) - 1)]
    chars[goal_room] = "G"
    chars[agent_room] = "A"
    k = layout.rooms_per_side
    lines = [header] if header else []
    lines += ["".join(chars[i * k : (i + 1) * k]) for i in range(k)]
    return "\n".join(lines) + "\n"


def plot_world(
    world: GridWorld,
    w: np.ndarray,
    paths: Mapping[str, Sequence[int]] | None = None,
    path: str | Path = "gridworld.png",
    *,
    feature: int | None = None,
    title: str | None = None,
    dpi: int = 120,
) -> Path:
    """Save a PNG of the world: cost heat map (or feature ``feature``), walls, start, goal, paths.

    ``paths`` maps a legend label to a low-level state path (e.g. ``{"flat": ..., "HAL": ...}``);
    ``path`` is the output file. Uses matplotlib's Agg canvas directly, so it never touches the
    pyplot backend of the caller. Returns the file's path.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    lay = world.layout
    values = heat_values(world, w, "reward" if feature is None else feature)
    grid = np.full((lay.size, lay.size), np.nan)
    grid[lay.state_cell[:, 0], lay.state_cell[:, 1]] = values
    fig = Figure(figsize=(7.0, 6.2))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    ax.set_facecolor(np.array(WALL_RGB) / 255.0)
    im = ax.imshow(grid, cmap="viridis", interpolation="nearest")
    fig.colorbar(im, ax=ax, fraction=0.046, pad=0.04, label="R(s) = w . phi(s)" if feature is None else f"phi_{feature}(s)")
    colors = ["#ff3b30", "#ffffff", "#ff9500", "#5ac8fa", "#ff2d55", "#af52de"]
    for k, (label, p) in enumerate((paths or {}).items()):
        rc = lay.state_cell[np.asarray(p, dtype=np.int64)]
        ax.plot(rc[:, 1], rc[:, 0], "-", color=colors[k % len(colors)], lw=1.6, label=f"{label} ({len(p) - 1} steps)")
    s, g = lay.state_cell[world.start_state], lay.state_cell[world.goal_state]
    ax.plot([s[1]], [s[0]], "o", color="white", mec="black", ms=7, label="start")
    ax.plot([g[1]], [g[0]], "*", color="#00c83c", mec="black", ms=12, label="goal")
    ax.legend(loc="upper right", fontsize=7, framealpha=0.85)
    ax.set_xticks([])
    ax.set_yticks([])
    ax.set_title(title or f"{lay.size} x {lay.size} multi-room gridworld (seed {world.seed})")
    out = Path(path)
    fmt = out.suffix.lstrip(".").lower() or "png"
    # Into memory first, then in place atomically: a kill mid-save keeps the old picture.
    return atomic_save(out, lambda buf: fig.savefig(buf, format=fmt, dpi=dpi, bbox_inches="tight"))
