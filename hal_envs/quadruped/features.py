"""Multi-scale terrain features and the footstep feature vector (paper Section 4.2.1).

The footstep planner's reward trades off "several features capturing the roughness and slope
of the terrain at several different spatial scales around the robot's feet", the "distance of
the foot location from the robot's desired center", "the area and inradius of the support
triangle formed by the three stationary feet" and the like. This module computes the terrain
part once per board as dense maps (least-squares plane slopes, max/min height relative to the
centre, standard deviation and plane-fit residual in square windows of 5, 7, 11 and 21 cm,
all by separable correlations), looks them up at arbitrary points, and assembles the full
footstep feature vector phi. Every feature is >= 0 and grows with how bad a foothold is, so
that weights w <= 0 (with a negative bias weight) give rewards R = w . phi <= 0, which the exact
shortest-path solver of the body-path level needs. Lengths are in centimetres so that all
features are of order one.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from .terrain import Board, bilinear

__all__ = [
    "WINDOW_SIZES_CM",
    "TERRAIN_KINDS",
    "TERRAIN_FEATURE_NAMES",
    "FOOTSTEP_FEATURE_NAMES",
    "N_FEATURES",
    "DEFAULT_WEIGHTS",
    "TerrainFeatures",
    "terrain_features",
    "compute_terrain_features",
    "triangle_area",
    "triangle_inradius",
    "support_features",
    "assemble_features",
    "check_weights",
]

#: Window edge lengths (cm) at which terrain features are computed (paper: "several scales").
WINDOW_SIZES_CM: tuple[int, ...] = (5, 7, 11, 21)
#: Per-scale terrain features, each >= 0.
TERRAIN_KINDS: tuple[str, ...] = ("slope_x", "slope_y", "max_above", "max_below", "std", "roughness")
TERRAIN_FEATURE_NAMES: tuple[str, ...] = tuple(f"{k}_{s}cm" for s in WINDOW_SIZES_CM for k in TERRAIN_KINDS)
#: The footstep feature vector phi(s'), shared with the body-path level (eq. 2 of the paper).
FOOTSTEP_FEATURE_NAMES: tuple[str, ...] = TERRAIN_FEATURE_NAMES + (
    "home_distance",
    "support_area_deficit",
    "support_inradius_deficit",
    "bias",
)
N_FEATURES = len(FOOTSTEP_FEATURE_NAMES)
N_TERRAIN = len(TERRAIN_FEATURE_NAMES)
IDX = {name: i for i, name in enumerate(FOOTSTEP_FEATURE_NAMES)}

# Features measure lengths in centimetres (heights, distances) so that they are of order one.
CM = 100.0


def _default_weights() -> np.ndarray:
    """The "No learning" weights: a hand-set controller that mostly keeps feet near home,
    mildly avoids slopes and roughness at the foot's own scale, and pays a unit cost per step."""
    w = np.zeros(N_FEATURES)
    w[IDX["bias"]] = -1.0  # per-step cost: shorter crossings are better
    w[IDX["home_distance"]] = -0.3  # per cm away from the nominal foothold
    w[IDX["support_area_deficit"]] = -1.0
    w[IDX["support_inradius_deficit"]] = -1.0
    w[IDX["slope_x_5cm"]] = -0.5
    w[IDX["slope_y_5cm"]] = -0.5
    w[IDX["std_11cm"]] = -0.2
    return w


#: Documented default weights (all <= 0, so rewards are <= 0); see ``_default_weights``.
DEFAULT_WEIGHTS: np.ndarray = _default_weights()
DEFAULT_WEIGHTS.setflags(write=False)


def check_weights(w: np.ndarray | None, name: str = "weights") -> np.ndarray:
    """Return w as a float vector of length N_FEATURES (None -> DEFAULT_WEIGHTS), or raise."""
    if w is None:
        return DEFAULT_WEIGHTS.copy()
    arr = np.asarray(w, dtype=np.float64)
    if arr.shape != (N_FEATURES,):
        raise ValueError(
            f"{name} must have length {N_FEATURES} (one per footstep feature, see FOOTSTEP_FEATURE_NAMES), "
            f"got shape {arr.shape}"
        )
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} contains NaN or infinite entries")
    return arr


@dataclass(frozen=True, eq=False)
class TerrainFeatures:
    """Terrain feature maps of one board, one value per cell and feature."""

    maps: np.ndarray
    """(nx, ny, N_TERRAIN) float64 maps in the order of TERRAIN_FEATURE_NAMES."""
    resolution: float
    """Metres per cell (the board's)."""
    width: float
    """Board width (m), for the y offset of the grid."""

    def at(self, x: np.ndarray, y: np.ndarray, method: str = "nearest") -> np.ndarray:
        """Features (..., N_TERRAIN) at metric points, by nearest cell or bilinear interpolation.

        Points off the board are clamped to the edge; callers mask them (see ``Board.contains``).
        """
        fx = np.asarray(x, dtype=np.float64) / self.resolution
        fy = (np.asarray(y, dtype=np.float64) + self.width / 2) / self.resolution
        if method == "bilinear":
            return bilinear(self.maps, fx, fy)
        if method != "nearest":
            raise ValueError(f"method must be 'nearest' or 'bilinear', got {method!r}")
        nx, ny = self.maps.shape[:2]
        ix = np.clip(np.rint(fx).astype(np.int64), 0, nx - 1)
        iy = np.clip(np.rint(fy).astype(np.int64), 0, ny - 1)
        return self.maps[ix, iy]


def _window_cells(size_cm: int, resolution: float) -> int:
    """Odd window length in cells closest to size_cm."""
    k = int(round(size_cm / (resolution * CM)))
    return max(3, k + (k % 2 == 0))


def compute_terrain_features(heights: np.ndarray, resolution: float) -> np.ndarray:
    """Terrain feature maps (nx, ny, N_TERRAIN) of a height map, vectorised.

    In a k x k window with centred offsets u (along x) and v (along y), the least-squares plane
    h ~ a + b u + c v has b = sum(u h) / sum(u^2), c = sum(v h) / sum(v^2) (u, v and 1 are
    orthogonal on a symmetric window), so slopes are separable correlations. The residual
    variance of that fit, var(h) - b^2 mean(u^2) - c^2 mean(v^2), is the roughness. Heights
    beyond the board edge repeat the edge ("nearest"). Slopes are |dh/dx|, |dh/dy| (m/m);
    max_above = max(h) - h(centre) and max_below = h(centre) - min(h), std and roughness in cm.
    """
    h = np.asarray(heights, dtype=np.float64)
    out = np.empty(h.shape + (N_TERRAIN,))
    col = 0
    for size in WINDOW_SIZES_CM:
        k = _window_cells(size, resolution)
        off = (np.arange(k) - k // 2) * resolution
        ones = np.ones(k)
        suu = k * np.sum(off**2)  # sum of u^2 over the k x k window
        sum_uh = ndimage.correlate1d(ndimage.correlate1d(h, off, axis=0, mode="nearest"), ones, axis=1, mode="nearest")
        sum_vh = ndimage.correlate1d(ndimage.correlate1d(h, ones, axis=0, mode="nearest"), off, axis=1, mode="nearest")
        b = sum_uh / suu
        c = sum_vh / suu
        mean = ndimage.uniform_filter(h, size=k, mode="nearest")
        mean2 = ndimage.uniform_filter(h * h, size=k, mode="nearest")
        var = np.maximum(mean2 - mean * mean, 0.0)
        mean_u2 = suu / (k * k)
        resid = np.maximum(var - (b * b + c * c) * mean_u2, 0.0)
        hmax = ndimage.maximum_filter(h, size=k, mode="nearest")
        hmin = ndimage.minimum_filter(h, size=k, mode="nearest")
        feats = (np.abs(b), np.abs(c), (hmax - h) * CM, (h - hmin) * CM, np.sqrt(var) * CM, np.sqrt(resid) * CM)
        for f in feats:
            # Round-off of the running sums leaves ~1e-9 noise on exactly flat ground.
            out[..., col] = np.where(np.abs(f) < 1e-9, 0.0, f)
            col += 1
    return out


_CACHE: "weakref.WeakKeyDictionary[Board, TerrainFeatures]" = weakref.WeakKeyDictionary()


def terrain_features(board: Board) -> TerrainFeatures:
    """The board's terrain feature maps, computed once per board object and cached."""
    tf = _CACHE.get(board)
    if tf is None:
        maps = compute_terrain_features(board.heights, board.resolution)
        maps.setflags(write=False)
        tf = TerrainFeatures(maps=maps, resolution=board.resolution, width=board.width)
        _CACHE[board] = tf
    return tf


# --- support triangle (the three stance feet) ---------------------------------------------


def triangle_area(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Area of triangles with xy vertices a, b, c (..., 2)."""
    ab = b[..., :2] - a[..., :2]
    ac = c[..., :2] - a[..., :2]
    return 0.5 * np.abs(ab[..., 0] * ac[..., 1] - ab[..., 1] * ac[..., 0])


def triangle_inradius(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Inradius r = 2 * area / perimeter of triangles with xy vertices a, b, c (..., 2)."""
    la = np.linalg.norm(b[..., :2] - c[..., :2], axis=-1)
    lb = np.linalg.norm(a[..., :2] - c[..., :2], axis=-1)
    lc = np.linalg.norm(a[..., :2] - b[..., :2], axis=-1)
    perim = la + lb + lc
    return np.where(perim > 0, 2.0 * triangle_area(a, b, c) / np.maximum(perim, 1e-300), 0.0)


def support_features(a: np.ndarray, b: np.ndarray, c: np.ndarray, area_ref: float, inradius_ref: float) -> np.ndarray:
    """(..., 2) support-triangle features: relative area and inradius deficits, each in [0, 1].

    max(0, 1 - A / A_ref) and max(0, 1 - r / r_ref): the paper's area and inradius, turned into
    non-negative costs against generous references (A_ref, r_ref; footstep.SUPPORT_AREA_REF is
    twice the flat-ground gait's mean triangle), so they are affine in A and r nearly always.
    """
    area = triangle_area(a, b, c)
    r = triangle_inradius(a, b, c)
    return np.stack([np.maximum(0.0, 1.0 - area / area_ref), np.maximum(0.0, 1.0 - r / inradius_ref)], axis=-1)


def assemble_features(terrain: np.ndarray, home_distance_m: np.ndarray, support: np.ndarray) -> np.ndarray:
    """phi (..., N_FEATURES) from terrain features (..., N_TERRAIN), distance from home (m) and
    support features (..., 2); broadcasts over leading axes."""
    shape = np.broadcast_shapes(terrain.shape[:-1], np.shape(home_distance_m), support.shape[:-1])
    out = np.empty(shape + (N_FEATURES,))
    out[..., :N_TERRAIN] = terrain
    out[..., N_TERRAIN] = np.asarray(home_distance_m) * CM
    out[..., N_TERRAIN + 1 : N_TERRAIN + 3] = support
    out[..., N_TERRAIN + 3] = 1.0
    return out
