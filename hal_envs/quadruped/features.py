"""Multi-scale terrain features and the footstep feature vector (paper Section 4.2.1).

The footstep planner's reward trades off "several features capturing the roughness and slope
of the terrain at several different spatial scales around the robot's feet", the "distance of
the foot location from the robot's desired center", "the area and inradius of the support
triangle formed by the three stationary feet" and the like. This module computes the terrain
part once per board as dense maps (least-squares plane slopes, max/min height relative to the
centre, standard deviation and plane-fit residual in square windows of 5, 7, 11 and 21 cm,
all by separable correlations) plus foot-scale maps ("and other similar features": the height
spread within 1 and 3 cm, the fraction of edge cells within 2 and 4 cm, an edge-proximity ramp
and the fraction of cells within 5 cm that drop more than 1 cm below the foot), looks them up at
arbitrary points, and assembles the full footstep feature vector phi: terrain, distance from
home, the stance-dependent features (support-triangle area and inradius deficits, the
stability deficit of the next support triangle, the swing obstacle and the leg stretch, which
``footstep`` computes per stance) and the trunk features (clearance deficit, tilt, barrier
height, which only the body-path level sets; they are 0 for footsteps) and a bias. Every feature is >= 0 and grows with how bad a foothold is, so
that weights w <= 0 (with a negative bias weight) give rewards R = w . phi <= 0, which the exact
shortest-path solver of the body-path level needs. Lengths are in centimetres so that all
features are of order one.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from ..cache import per_object
from .terrain import Board, bilinear

__all__ = [
    "WINDOW_SIZES_CM",
    "TERRAIN_KINDS",
    "TERRAIN_FEATURE_NAMES",
    "FOOTSTEP_FEATURE_NAMES",
    "N_FEATURES",
    "SMALL_SCALE_FEATURE_NAMES",
    "STANCE_FEATURE_NAMES",
    "SUPPORT_FEATURE_NAMES",
    "SUPPORT_SLICE",
    "BODY_FEATURE_NAMES",
    "BODY_SLICE",
    "DEFAULT_WEIGHTS",
    "TerrainFeatures",
    "terrain_features",
    "compute_terrain_features",
    "triangle_area",
    "triangle_inradius",
    "support_features",
    "assemble_features",
]

#: Window edge lengths (cm) at which terrain features are computed (paper: "several scales").
WINDOW_SIZES_CM: tuple[int, ...] = (5, 7, 11, 21)
#: Per-scale terrain features, each >= 0.
TERRAIN_KINDS: tuple[str, ...] = ("slope_x", "slope_y", "max_above", "max_below", "std", "roughness")
#: Foot-scale terrain features ("and other similar features"), each >= 0: the height spread
#: (max - min, cm) within 1 and 3 cm of the foot; the fraction of cells within 2 and 4 cm that
#: are edges (height spread within 1 cm above EDGE_THRESHOLD_CM); edge proximity
#: max(0, 1 - d_edge / EDGE_RANGE_CM); and the fraction of cells within 5 cm more than
#: DROP_THRESHOLD_CM below the foot (a gap or trough next to it).
SMALL_SCALE_FEATURE_NAMES: tuple[str, ...] = (
    "spread_1cm",
    "spread_3cm",
    "edge_fraction_2cm",
    "edge_fraction_4cm",
    "edge_proximity",
    "drop_fraction_5cm",
)
TERRAIN_FEATURE_NAMES: tuple[str, ...] = (
    tuple(f"{k}_{s}cm" for s in WINDOW_SIZES_CM for k in TERRAIN_KINDS) + SMALL_SCALE_FEATURE_NAMES
)
#: Stance-dependent features beyond the support triangle's area and inradius (computed by
#: ``footstep``): the stability deficit max(0, 1 - m / STABILITY_REF_CM) of the centre of mass
#: of the next pose at signed distance m (cm) inside the triangle the next swing stands on; the
#: swing obstacle (cm) by which the terrain under the straight swing line rises above the higher
#: end of the swing; and the leg stretch max(0, stretch / full length - STRETCH_REF) (x 10).
STANCE_FEATURE_NAMES: tuple[str, ...] = ("stability_deficit", "swing_obstacle", "leg_stretch")
SUPPORT_FEATURE_NAMES: tuple[str, ...] = ("support_area_deficit", "support_inradius_deficit") + STANCE_FEATURE_NAMES
#: Trunk features of the body pose (computed by ``bodypath``, each >= 0): the trunk clearance
#: deficit max(0, TRUNK_CLEARANCE_REF_CM - c) for a trunk underside c cm above the highest
#: terrain under it; the trunk tilt (|pitch| + |roll|) / TRUNK_TILT_REF; and the barrier height
#: (cm) of terrain under the trunk above the lowest home foot, beyond BARRIER_TOLERANCE_CM.
#: They depend on the body pose only, which is the same for every candidate of a footstep, so
#: they are 0 in footstep features (they could not change a footstep choice).
BODY_FEATURE_NAMES: tuple[str, ...] = ("trunk_clearance_deficit", "trunk_tilt", "trunk_barrier")
#: The footstep feature vector phi(s'), shared with the body-path level (eq. 2 of the paper).
FOOTSTEP_FEATURE_NAMES: tuple[str, ...] = (
    TERRAIN_FEATURE_NAMES + ("home_distance",) + SUPPORT_FEATURE_NAMES + BODY_FEATURE_NAMES + ("bias",)
)
N_FEATURES = len(FOOTSTEP_FEATURE_NAMES)
N_TERRAIN = len(TERRAIN_FEATURE_NAMES)
N_SUPPORT = len(SUPPORT_FEATURE_NAMES)
#: Slice of phi holding the stance-dependent features (support triangle and STANCE_FEATURE_NAMES).
SUPPORT_SLICE = slice(N_TERRAIN + 1, N_TERRAIN + 1 + N_SUPPORT)
N_BODY = len(BODY_FEATURE_NAMES)
#: Slice of phi holding BODY_FEATURE_NAMES.
BODY_SLICE = slice(SUPPORT_SLICE.stop, SUPPORT_SLICE.stop + N_BODY)
IDX = {name: i for i, name in enumerate(FOOTSTEP_FEATURE_NAMES)}

# Features measure lengths in centimetres (heights, distances) so that they are of order one.
CM = 100.0
# Small-scale feature parameters (cm).
EDGE_THRESHOLD_CM = 1.0
EDGE_RANGE_CM = 6.0
DROP_THRESHOLD_CM = 1.0
# Stance feature references.
STABILITY_REF_CM = 4.0
STRETCH_REF = 0.75
# Trunk feature references.
TRUNK_CLEARANCE_REF_CM = 6.0
TRUNK_TILT_REF = 0.1
BARRIER_TOLERANCE_CM = 3.0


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
    # Mild defaults for the foot-scale and stance features.
    w[IDX["edge_proximity"]] = -0.5
    w[IDX["drop_fraction_5cm"]] = -0.5
    w[IDX["stability_deficit"]] = -0.5
    w[IDX["swing_obstacle"]] = -0.1
    w[IDX["leg_stretch"]] = -0.5
    return w


#: Documented default weights (all <= 0, so rewards are <= 0); see ``_default_weights``.
DEFAULT_WEIGHTS: np.ndarray = _default_weights()
DEFAULT_WEIGHTS.setflags(write=False)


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


def compute_terrain_features(heights: np.ndarray, resolution: float, *, reference: bool = False) -> np.ndarray:
    """Terrain feature maps (nx, ny, N_TERRAIN) of a height map, vectorised.

    In a k x k window with centred offsets u (along x) and v (along y), the least-squares plane
    h ~ a + b u + c v has b = sum(u h) / sum(u^2), c = sum(v h) / sum(v^2) (u, v and 1 are
    orthogonal on a symmetric window), so slopes are separable correlations. The residual
    variance of that fit, var(h) - b^2 mean(u^2) - c^2 mean(v^2), is the roughness. Heights
    beyond the board edge repeat the edge ("nearest"). Slopes are |dh/dx|, |dh/dy| (m/m);
    max_above = max(h) - h(centre) and max_below = h(centre) - min(h), std and roughness in cm.
    ``reference=True`` computes the foot-scale disk counts as before issue 14 (the same maps,
    slower; the planning benchmark times it).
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
    for f in _small_scale_features(h, resolution, reference):
        out[..., col] = np.where(np.abs(f) < 1e-9, 0.0, f)
        col += 1
    assert col == N_TERRAIN
    return out


def _disk_offsets(radius_cm: float, resolution: float) -> list[tuple[int, int]]:
    r = int(np.floor(radius_cm / (resolution * CM) + 1e-9))
    return [(i, j) for i in range(-r, r + 1) for j in range(-r, r + 1) if i * i + j * j <= r * r + 1e-9]


def _shifted(a: np.ndarray, i: int, j: int) -> np.ndarray:
    """a[x + i, y + j] with edge repetition."""
    nx, ny = a.shape
    ix = np.clip(np.arange(nx) + i, 0, nx - 1)
    iy = np.clip(np.arange(ny) + j, 0, ny - 1)
    return a[np.ix_(ix, iy)]


def _disk_count(a: np.ndarray, offs: list[tuple[int, int]], test=None) -> np.ndarray:
    """Per cell, how many offsets (i, j) of ``offs`` have a[x + i, y + j] true (or, with
    ``test``, test(a[x, y], a[x + i, y + j]) true), with edge repetition as _shifted: as a
    float64 count, the same number as summing the shifted 0/1 maps one by one."""
    r = max(max(abs(i), abs(j)) for i, j in offs)
    nx, ny = a.shape
    padded = np.pad(a, r, mode="edge")
    count = np.zeros(a.shape, dtype=np.int64)
    for i, j in offs:
        other = padded[r + i : r + i + nx, r + j : r + j + ny]
        count += other if test is None else test(a, other)
    return count.astype(np.float64)


def _small_scale_features(h: np.ndarray, resolution: float, reference: bool = False) -> tuple[np.ndarray, ...]:
    """The SMALL_SCALE_FEATURE_NAMES maps of a height map (m), in that order (``reference``:
    the disk counts by one shifted copy per offset, as before issue 14; the same maps)."""
    hc = h * CM
    c1 = 2 * int(round(1.0 / (resolution * CM))) + 1
    c3 = 2 * int(round(3.0 / (resolution * CM))) + 1
    spread1 = ndimage.maximum_filter(hc, size=c1, mode="nearest") - ndimage.minimum_filter(hc, size=c1, mode="nearest")
    spread3 = ndimage.maximum_filter(hc, size=c3, mode="nearest") - ndimage.minimum_filter(hc, size=c3, mode="nearest")
    edges = spread1 > EDGE_THRESHOLD_CM
    fr = []
    for radius in (2.0, 4.0):
        # Fraction of edge cells in the disk: a count, so the order of the sum does not
        # matter; padded views instead of one shifted copy per offset.
        offs = _disk_offsets(radius, resolution)
        if reference:
            fr.append(sum(_shifted(edges.astype(np.float64), i, j) for i, j in offs) / len(offs))
        else:
            fr.append(_disk_count(edges, offs) / len(offs))
    if edges.any():
        d_edge = ndimage.distance_transform_edt(~edges) * resolution * CM
    else:
        d_edge = np.full(h.shape, np.inf)
    proximity = np.maximum(0.0, 1.0 - d_edge / EDGE_RANGE_CM)
    offs = _disk_offsets(5.0, resolution)
    if reference:
        drop = sum((hc - _shifted(hc, i, j) > DROP_THRESHOLD_CM).astype(np.float64) for i, j in offs) / len(offs)
    else:
        drop = _disk_count(hc, offs, lambda centre, other: centre - other > DROP_THRESHOLD_CM) / len(offs)
    return spread1, spread3, fr[0], fr[1], proximity, drop


@per_object
def terrain_features(board: Board) -> TerrainFeatures:
    """The board's terrain feature maps, computed once per board object and cached."""
    maps = compute_terrain_features(board.heights, board.resolution)
    maps.setflags(write=False)
    return TerrainFeatures(maps=maps, resolution=board.resolution, width=board.width)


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


def assemble_features(
    terrain: np.ndarray, home_distance_m: np.ndarray, support: np.ndarray, body: np.ndarray | None = None
) -> np.ndarray:
    """phi (..., N_FEATURES) from terrain features (..., N_TERRAIN), distance from home (m) and
    stance-dependent features (..., N_SUPPORT) in the order of SUPPORT_FEATURE_NAMES (the two
    support-triangle deficits, then STANCE_FEATURE_NAMES; a (..., 2) array leaves the stance
    features 0) and trunk features (..., N_BODY) (None: 0, as for footsteps); broadcasts over
    leading axes."""
    support = np.asarray(support, dtype=np.float64)
    if support.shape[-1] == 2:
        support = np.concatenate([support, np.zeros(support.shape[:-1] + (N_SUPPORT - 2,))], axis=-1)
    shape = np.broadcast_shapes(terrain.shape[:-1], np.shape(home_distance_m), support.shape[:-1])
    out = np.empty(shape + (N_FEATURES,))
    out[..., :N_TERRAIN] = terrain
    out[..., N_TERRAIN] = np.asarray(home_distance_m) * CM
    out[..., SUPPORT_SLICE] = support
    out[..., BODY_SLICE] = 0.0 if body is None else body
    out[..., BODY_SLICE.stop] = 1.0
    return out
