"""Terrain boards for the quadruped experiments (paper Section 4.2.2).

The paper trains on one "relatively easy" terrain and tests on "a significantly more
challenging" one, both LittleDog courses built from rocks, steps, logs, slopes and gaps with
heights up to about 12 cm. This module is the data side of that: a :class:`Board` is a height
map on a regular grid with a flat start zone and a flat goal zone, the two named boards
(:func:`training_board`, :func:`testing_board`) are fixed, and :func:`procedural_board` draws
boards of a chosen difficulty from an explicit ``np.random.Generator``. Obstacles are pure
functions that return a height field over the board's grid; a board is their union over a raised
base level (so that gaps can be troughs with heights >= 0). Boards save to and load from ``.npz``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from hal_envs._io import atomic_save, npz_array, open_npz

__all__ = [
    "Board",
    "training_board",
    "testing_board",
    "procedural_board",
    "flat_board",
    "BOARD_LENGTH",
    "BOARD_WIDTH",
    "BOARD_RESOLUTION",
    "MAX_OBSTACLE_HEIGHT",
    "TESTING_DIFFICULTY",
    "GOAL_X",
    "GOAL_RUNOUT",
]

# Metres per height-map cell: the paper's features work at 5-21 cm, so 1 cm resolves them.
BOARD_RESOLUTION = 0.01
# Length of the flat start zone (m); the course of obstacles follows it.
ZONE_LENGTH = 0.3
# Length of the course of obstacles along x (m), from ZONE_LENGTH to COURSE_END.
COURSE_LENGTH = 2.0
COURSE_END = ZONE_LENGTH + COURSE_LENGTH
# The goal line (m): the crossing is complete when the trunk centre passes it, half a zone into
# the flat goal zone after the course.
GOAL_X = round(COURSE_END + ZONE_LENGTH / 2, 9)
# Flat board beyond the goal line (m): at least one LittleDog body length (its trunk is 22 cm
# long, its home feet 20 cm apart front to hind and its candidate footholds reach 6 cm further),
# so that a plan can carry the whole robot past the line and a plan walked to its end without a
# fall passes it (tests/test_robot.py ties this to the robot description). Until issue 11 the
# boards ended 15 cm after the line and plans stopped a few millimetres short of it.
GOAL_RUNOUT = 0.3
# Total board length along x (m): 0.3 m start zone + 2.0 m course + 0.15 m to the goal line +
# GOAL_RUNOUT after it.
BOARD_LENGTH = round(GOAL_X + GOAL_RUNOUT, 9)
# Board width along y (m): wide enough for route choices around obstacles.
BOARD_WIDTH = 1.0
# Height of the flat base level (m): gaps are troughs cut below it, down to 0.
BASE_HEIGHT = 0.03
# Highest terrain the generators build (m), as on the LittleDog boards.
MAX_OBSTACLE_HEIGHT = 0.12
# The procedural difficulty whose boards are comparable to the testing board: their tallest
# steps, logs and slopes reach 0.01 + 0.08 * 0.75 = 7 cm above the base (the testing board's log
# is 7 cm, its step 6 cm) and their gaps are 5 cm wide (the testing board's 4 cm). The held-out
# boards of the Table 1 harness are drawn at this difficulty. Difficulty 1 (9 cm barriers over
# 17.7 cm legs) is harder than the testing board.
TESTING_DIFFICULTY = 0.75

HeightField = Callable[[np.ndarray, np.ndarray], np.ndarray]


@dataclass(frozen=True, eq=False)
class Board:
    """A terrain height map with a flat start zone and a goal line."""

    name: str
    """Human-readable name, e.g. ``"training"`` or ``"procedural-7-0.80"``."""
    heights: np.ndarray
    """(nx, ny) float64 metres; ``heights[ix, iy]`` is at x = ix * resolution,
    y = iy * resolution - width / 2."""
    start_x: float
    """x (m) of the centre of the flat start zone; the robot starts there at y = 0, facing +x."""
    goal_x: float
    """The crossing is complete when the body centre passes x = goal_x (m)."""
    resolution: float = BOARD_RESOLUTION
    """Metres per cell."""

    def __post_init__(self) -> None:
        h = np.asarray(self.heights)
        if h.ndim != 2 or h.shape[0] < 2 or h.shape[1] < 2:
            raise ValueError(f"Board heights must be a 2-D (nx, ny) array with nx, ny >= 2, got shape {h.shape}")
        if not np.issubdtype(h.dtype, np.number):
            raise ValueError(f"Board heights must be numeric, got dtype {h.dtype}")
        h = h.astype(np.float64, copy=True)
        if np.isnan(h).any():
            raise ValueError(f"Board heights contain {int(np.isnan(h).sum())} NaN cells")
        if not np.isfinite(h).all():
            raise ValueError("Board heights contain infinite cells")
        if (h < 0).any():
            raise ValueError(f"Board heights must be >= 0, got a minimum of {h.min():.4g} m")
        if not (np.isfinite(self.resolution) and self.resolution > 0):
            raise ValueError(f"Board resolution must be a positive number of metres, got {self.resolution}")
        h.setflags(write=False)
        object.__setattr__(self, "heights", h)
        length = (h.shape[0] - 1) * self.resolution
        if not 0.0 <= self.start_x < self.goal_x <= length:
            raise ValueError(
                f"Board needs 0 <= start_x < goal_x <= length ({length:.3f} m), "
                f"got start_x={self.start_x}, goal_x={self.goal_x}"
            )

    @property
    def shape(self) -> tuple[int, int]:
        return self.heights.shape  # type: ignore[return-value]

    @property
    def length(self) -> float:
        """Extent along x (m)."""
        return (self.heights.shape[0] - 1) * self.resolution

    @property
    def width(self) -> float:
        """Extent along y (m); y runs from -width/2 to +width/2."""
        return (self.heights.shape[1] - 1) * self.resolution

    def contains(self, x: np.ndarray | float, y: np.ndarray | float, margin: float = 0.0) -> np.ndarray:
        """Whether points lie on the board, at least ``margin`` metres inside its edge."""
        x = np.asarray(x, dtype=np.float64)
        y = np.asarray(y, dtype=np.float64)
        half = self.width / 2
        return (x >= margin) & (x <= self.length - margin) & (y >= -half + margin) & (y <= half - margin)

    def to_grid(self, x: np.ndarray | float, y: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        """Fractional cell coordinates (ix, iy) of metric points."""
        return np.asarray(x, dtype=np.float64) / self.resolution, (
            np.asarray(y, dtype=np.float64) + self.width / 2
        ) / self.resolution

    def height_at(self, x: np.ndarray | float, y: np.ndarray | float) -> np.ndarray:
        """Bilinear height (m) at metric points; vectorised; raises for points off the board."""
        x = np.asarray(x, dtype=np.float64)
        y = np.asarray(y, dtype=np.float64)
        on = self.contains(x, y)
        if not np.all(on):
            bad = np.flatnonzero(~np.broadcast_to(on, np.broadcast(x, y).shape).ravel())[0]
            xb = np.broadcast_to(x, on.shape).ravel()[bad]
            yb = np.broadcast_to(y, on.shape).ravel()[bad]
            raise ValueError(
                f"point ({xb:.3f}, {yb:.3f}) m is off the board "
                f"(x in [0, {self.length:.2f}], y in [{-self.width / 2:.2f}, {self.width / 2:.2f}])"
            )
        return bilinear(self.heights, *self.to_grid(x, y))

    def save(self, path: str | Path) -> None:
        """Write the board to ``path`` as ``.npz`` (no pickled objects), atomically: a kill
        mid-save leaves the old file, never a truncated one."""
        if not str(path).endswith(".npz"):
            raise ValueError(f"a Board is saved as .npz, got {str(path)!r}")
        atomic_save(path, lambda buf: np.savez_compressed(
            buf,
            name=np.array(self.name),
            heights=self.heights,
            resolution=np.array(self.resolution),
            start_x=np.array(self.start_x),
            goal_x=np.array(self.goal_x),
        ))

    @classmethod
    def load(cls, path: str | Path) -> "Board":
        """Read a board written by :meth:`save` (never unpickles; a file that is not a board
        raises a ValueError naming it)."""
        what = "Board file"
        with open_npz(path, what=what) as data:
            missing = {"name", "heights", "resolution", "start_x", "goal_x"} - set(data.files)
            if missing:
                raise ValueError(f"{path} is not a Board file: missing {sorted(missing)}")
            fields = {k: npz_array(data, k, path, what=what) for k in ("name", "heights", "resolution", "start_x", "goal_x")}
            try:
                if fields["name"].dtype.kind != "U" or fields["name"].ndim != 0:
                    raise ValueError(f"'name' must be a string, got {fields['name'].dtype} of shape {fields['name'].shape}")
                scalars = {}
                for k in ("resolution", "start_x", "goal_x"):
                    if fields[k].ndim != 0 or fields[k].dtype.kind not in "iuf":
                        raise ValueError(f"{k!r} must be a number, got {fields[k].dtype} of shape {fields[k].shape}")
                    scalars[k] = float(fields[k])
                return cls(name=str(fields["name"]), heights=fields["heights"], **scalars)
            except ValueError as exc:
                raise ValueError(f"{what} {path}: {exc}") from None


def bilinear(grid: np.ndarray, fx: np.ndarray, fy: np.ndarray) -> np.ndarray:
    """Bilinear interpolation of ``grid`` at fractional cell coordinates (clamped to the grid)."""
    nx, ny = grid.shape[:2]
    fx = np.clip(fx, 0.0, nx - 1.0)
    fy = np.clip(fy, 0.0, ny - 1.0)
    ix = np.minimum(np.floor(fx).astype(np.int64), nx - 2)
    iy = np.minimum(np.floor(fy).astype(np.int64), ny - 2)
    tx = fx - ix
    ty = fy - iy
    if grid.ndim == 3:
        tx = tx[..., None]
        ty = ty[..., None]
    return (
        grid[ix, iy] * (1 - tx) * (1 - ty)
        + grid[ix + 1, iy] * tx * (1 - ty)
        + grid[ix, iy + 1] * (1 - tx) * ty
        + grid[ix + 1, iy + 1] * tx * ty
    )


# --- obstacle primitives: pure height fields over metric grids X, Y -----------------------


def rock(cx: float, cy: float, radius: float, height: float) -> HeightField:
    """A rock or boulder: a flattened dome with steep sides (a superellipsoid cap)."""

    def field(X: np.ndarray, Y: np.ndarray) -> np.ndarray:
        r2 = ((X - cx) ** 2 + (Y - cy) ** 2) / radius**2
        return height * np.sqrt(np.clip(1.0 - r2**2, 0.0, 1.0))

    return field


def step(x0: float, x1: float, height: float, y0: float = -np.inf, y1: float = np.inf) -> HeightField:
    """A flat-topped block (step up at x0, down at x1) spanning y in [y0, y1]."""

    def field(X: np.ndarray, Y: np.ndarray) -> np.ndarray:
        inside = (X >= x0) & (X < x1) & (Y >= y0) & (Y < y1)
        return np.where(inside, height, 0.0)

    return field


def log(x0: float, diameter: float, height: float, y0: float = -np.inf, y1: float = np.inf) -> HeightField:
    """A barrier or log across y in [y0, y1]: a half-cylinder centred on x = x0."""

    def field(X: np.ndarray, Y: np.ndarray) -> np.ndarray:
        u = (X - x0) / (diameter / 2)
        inside = (Y >= y0) & (Y < y1)
        return np.where(inside, height * np.sqrt(np.clip(1.0 - u**2, 0.0, 1.0)), 0.0)

    return field


def slope(x0: float, x1: float, h0: float, h1: float, y0: float = -np.inf, y1: float = np.inf) -> HeightField:
    """A ramp from height h0 at x0 to h1 at x1 (flat h1 plateau up to the next obstacle is not implied)."""

    def field(X: np.ndarray, Y: np.ndarray) -> np.ndarray:
        t = np.clip((X - x0) / (x1 - x0), 0.0, 1.0)
        inside = (X >= x0) & (X < x1) & (Y >= y0) & (Y < y1)
        return np.where(inside, h0 + t * (h1 - h0), 0.0)

    return field


def _grid(length: float, width: float, resolution: float) -> tuple[np.ndarray, np.ndarray]:
    nx = int(round(length / resolution)) + 1
    ny = int(round(width / resolution)) + 1
    x = np.arange(nx) * resolution
    y = np.arange(ny) * resolution - width / 2
    return np.meshgrid(x, y, indexing="ij")


def compose(
    name: str,
    raised: list[HeightField],
    gaps: list[tuple[float, float, float, float, float]] = (),  # type: ignore[assignment]
    *,
    length: float = BOARD_LENGTH,
    width: float = BOARD_WIDTH,
    resolution: float = BOARD_RESOLUTION,
) -> Board:
    """A board from obstacles: the max of the base level and every raised field (heights
    measured above the base), then gaps (x0, x1, y0, y1, depth) cut as troughs below the base."""
    X, Y = _grid(length, width, resolution)
    h = np.zeros_like(X)
    for f in raised:
        h = np.maximum(h, f(X, Y))
    h = BASE_HEIGHT + h
    for x0, x1, y0, y1, depth in gaps:
        inside = (X >= x0) & (X < x1) & (Y >= y0) & (Y < y1)
        h = np.where(inside, np.maximum(BASE_HEIGHT - depth, 0.0), h)
    # Start and goal zones are flat at the base level whatever the obstacles did.
    goal_x = round(length - GOAL_RUNOUT, 9)
    zone = (X < ZONE_LENGTH) | (X > goal_x - ZONE_LENGTH / 2)
    h = np.where(zone, BASE_HEIGHT, h)
    h = np.clip(h, 0.0, MAX_OBSTACLE_HEIGHT)
    return Board(name=name, heights=h, resolution=resolution, start_x=ZONE_LENGTH / 2, goal_x=goal_x)


def flat_board(name: str = "flat", height: float = BASE_HEIGHT, length: float = BOARD_LENGTH, width: float = BOARD_WIDTH) -> Board:
    """A perfectly flat board (a test fixture and the gait's sanity check); its goal line is
    GOAL_RUNOUT before its end, as on every board."""
    X, _ = _grid(length, width, BOARD_RESOLUTION)
    return Board(name=name, heights=np.full(X.shape, height), start_x=ZONE_LENGTH / 2, goal_x=round(length - GOAL_RUNOUT, 9))


def _rock_field(rng: np.random.Generator, n: int, x0: float, x1: float, y0: float, y1: float,
                radius: tuple[float, float], height: tuple[float, float]) -> list[HeightField]:
    """n rocks with centres uniform in the box and radius/height uniform in the ranges."""
    return [
        rock(rng.uniform(x0, x1), rng.uniform(y0, y1), rng.uniform(*radius), rng.uniform(*height))
        for _ in range(n)
    ]


# Fixed seeds of the named boards' rock fields: the boards must never change between releases.
_TRAINING_SEED = 20070101
_TESTING_SEED = 20070202


def training_board() -> Board:
    """The easier board: scattered low rocks, a 3 cm plateau, a low log and a shallow ramp.

    Heights above the base stay under 5 cm and the obstacles leave smooth lanes, like the
    paper's "relatively easy terrain for training".
    """
    rng = np.random.default_rng(_TRAINING_SEED)
    raised = _rock_field(rng, 14, 0.40, 0.95, -0.40, 0.40, (0.03, 0.06), (0.015, 0.04))
    raised += [
        step(1.00, 1.30, 0.03, -0.30, 0.30),
        slope(1.30, 1.50, 0.03, 0.0, -0.30, 0.30),
        log(1.70, 0.06, 0.035, -0.35, 0.35),
    ]
    raised += _rock_field(rng, 10, 1.85, 2.25, -0.40, 0.40, (0.03, 0.05), (0.015, 0.035))
    return compose("training", raised, gaps=[(1.55, 1.60, -0.25, 0.25, 0.02)])


def testing_board() -> Board:
    """The harder board: a dense boulder field in the centre, a 6 cm step, a high log with an
    opening on one side, a trough and steep ramps. Heights above the base reach 9 cm and the
    direct line is the roughest, so a good path leaves the centre line."""
    rng = np.random.default_rng(_TESTING_SEED)
    raised = _rock_field(rng, 40, 0.35, 0.95, -0.30, 0.30, (0.03, 0.07), (0.03, 0.09))
    raised += _rock_field(rng, 8, 0.35, 0.95, -0.45, 0.45, (0.02, 0.04), (0.02, 0.05))
    raised += [
        step(1.00, 1.25, 0.06, -0.45, 0.15),
        slope(1.25, 1.40, 0.06, 0.0, -0.45, 0.15),
        slope(1.00, 1.25, 0.0, 0.04, 0.15, 0.50),
        step(1.25, 1.35, 0.04, 0.15, 0.50),
        log(1.55, 0.08, 0.07, -0.50, 0.25),
    ]
    raised += _rock_field(rng, 30, 1.75, 2.25, -0.45, 0.45, (0.025, 0.06), (0.03, 0.08))
    gaps = [(1.45, 1.49, -0.50, 0.50, 0.03), (1.68, 1.72, -0.20, 0.50, 0.03)]
    return compose("testing", raised, gaps=gaps)


def procedural_board(seed: int, difficulty: float) -> Board:
    """A seeded board of the given difficulty in [0, 1] built from the LittleDog obstacle kinds.

    The course is split into four sections along x; each draws one kind (rock field, steps,
    logs, slopes, gaps) from ``np.random.default_rng(seed)``. Obstacle heights and densities
    scale with difficulty: 0 is nearly flat, 0.5 is about the training board,
    ``TESTING_DIFFICULTY`` (0.75) about the testing board and 1 harder still.
    """
    if not 0.0 <= difficulty <= 1.0:
        raise ValueError(f"difficulty must lie in [0, 1], got {difficulty}")
    rng = np.random.default_rng(seed)
    hmax = 0.01 + 0.08 * difficulty  # tallest obstacle above the base (m)
    raised: list[HeightField] = []
    gaps: list[tuple[float, float, float, float, float]] = []
    edges = np.linspace(ZONE_LENGTH + 0.05, COURSE_END - 0.05, 5)
    kinds = ("rocks", "steps", "logs", "slopes", "gaps")
    for x0, x1 in zip(edges[:-1], edges[1:]):
        kind = kinds[int(rng.integers(len(kinds)))]
        if kind == "rocks":
            n = int(8 + 30 * difficulty)
            raised += _rock_field(rng, n, x0, x1, -0.45, 0.45, (0.02, 0.03 + 0.04 * difficulty), (0.3 * hmax, hmax))
        elif kind == "steps":
            ya, yb = np.sort(rng.uniform(-0.5, 0.5, 2))
            xa = rng.uniform(x0, x0 + 0.15)
            raised.append(step(xa, min(xa + rng.uniform(0.15, 0.3), x1), rng.uniform(0.5, 1.0) * hmax, ya - 0.3, yb + 0.3))
        elif kind == "logs":
            for _ in range(1 + int(rng.integers(2))):
                ya = rng.uniform(-0.6, 0.0)
                raised.append(log(rng.uniform(x0 + 0.05, x1 - 0.05), rng.uniform(0.04, 0.08), rng.uniform(0.5, 1.0) * hmax, ya, ya + rng.uniform(0.5, 1.0)))
        elif kind == "slopes":
            top = rng.uniform(0.5, 1.0) * hmax
            xm = 0.5 * (x0 + x1)
            raised += [slope(x0, xm, 0.0, top), slope(xm, x1, top, 0.0)]
        else:
            for _ in range(1 + int(rng.integers(2))):
                xa = rng.uniform(x0, x1 - 0.06)
                ya = rng.uniform(-0.6, 0.1)
                gaps.append((xa, xa + 0.02 + 0.04 * difficulty, ya, ya + rng.uniform(0.4, 0.8), BASE_HEIGHT))
    return compose(f"procedural-{seed}-{difficulty:.2f}", raised, gaps=gaps)
