"""The footstep MDP and its five-step-lookahead receding-horizon planner (paper Section 4.2.1).

Given a body path (the high level's plan for the centre of mass), a static crawl gait moves one
leg at a time in the fixed order ``kinematics.CRAWL_ORDER`` (HR, FR, HL, FL) while the body
advances ``STEP_ADVANCE`` along the path per footstep (less when crabbing sideways), its trunk
pitched and rolled to follow the ground under its feet. A state is the four foot positions, the
body pose and the next leg; an action picks one of ``N_CANDIDATES`` candidate footholds on a
7 x 7 grid at 2 cm spacing around that leg's home position (the foot's nominal position for the
current pose, ``FOOT_LEAD`` ahead along the path). Candidates that are off the board or whose
leg would hit the terrain are infeasible ("kinematic feasibility is required for all candidate
foot locations and collision of the legs with obstacles is forbidden"), and so is every candidate
the static gait cannot stand on from the current stance (:func:`stance_feasibility`, the same
model of the trunk the LittleDog controller commands): for the swing that puts the foot down
(with the trunk raised so that the swing clears the terrain under its path) and for the next
swing, some trunk position must lie ``STANCE_MARGIN`` inside the support triangle with every
foot in reach; the foot must stay in reach while the trunk moves on over it and keep
``MIN_FOOT_SPACING`` from its same-side partner. So any plan is statically executable and a fall
comes from a poor choice (an edge, a slope, a thin margin), not from an impossible stance. The
mask depends on the stance (``candidate_features``); ``StepCandidates.feasible`` holds only
its stance-independent part. The reward of a step is
w . phi(s'), phi the footstep features of :mod:`.features`. The planner is the paper's
"five-step lookahead receding horizon search": a beam search over the next ``LOOKAHEAD``
footholds maximising the summed reward, of which the first is committed, then repeated.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage

from ..cache import per_object
from ..tabular import check_weights
from . import kinematics as kin
from . import robot
from .robot import GAIT, STANCE_MARGIN
from .features import (
    CM,
    DEFAULT_WEIGHTS,
    IDX,
    STABILITY_REF_CM,
    STRETCH_REF,
    SUPPORT_SLICE,
    N_FEATURES,
    N_TERRAIN,
    TerrainFeatures,
    assemble_features,
    support_features,
    terrain_features,
    triangle_area,
    triangle_inradius,
)
from .terrain import Board

__all__ = [
    "STEP_ADVANCE",
    "FOOT_LEAD",
    "CANDIDATE_SPACING",
    "CANDIDATE_OFFSETS",
    "N_CANDIDATES",
    "CANDIDATE_EDGE_MARGIN",
    "LOOKAHEAD",
    "BEAM_WIDTH",
    "CRAWL_ORDER",
    "SUPPORT_AREA_REF",
    "SUPPORT_INRADIUS_REF",
    "FootstepProblem",
    "StepCandidates",
    "FootstepPlan",
    "make_problem",
    "candidate_features",
    "foothold_features",
    "plan_footsteps",
    "apply_footstep",
    "body_attitude",
    "body_rotation",
    "stance_feasibility",
    "stance_checks",
    "triangle_margins",
    "STANCE_MARGIN",
    "MIN_FOOT_SPACING",
]

# Body advance along the path per footstep (m); four steps make a 10 cm gait cycle.
STEP_ADVANCE = 0.025
# Sideways travel per step, and the sideways foot lead, relative to forward travel: the stance is
# 16 cm wide but 20 cm long, so a crab must take shorter steps to keep the support triangles
# from thinning out (a full-speed crab to the right from the standing stance tips LittleDog over).
LATERAL_STRIDE_FACTOR = 0.6
# How far ahead of its hip-relative home a foot is aimed (m): half a cycle, so that each foot
# spends its stance symmetric about its home position.
FOOT_LEAD = 2 * STEP_ADVANCE
# Candidate footholds: a (2 * CANDIDATE_HALF + 1)^2 grid at this spacing around the aimed home (m).
CANDIDATE_SPACING = 0.02
CANDIDATE_HALF = 3  # 7 x 7 candidates, +-6 cm
# Candidates closer than this to the board's edge are infeasible (m): a foot sphere there can
# slide off the edge.
CANDIDATE_EDGE_MARGIN = 0.02
# Steps searched ahead by the receding-horizon planner (the paper's five-step lookahead).
LOOKAHEAD = 5
# Partial plans kept per depth of the lookahead search.
BEAM_WIDTH = 8
# Smoothing window of the 2 cm grid body path before the gait follows it (points).
PATH_SMOOTHING = 7
# Window (cells) of the height map averaged under each home foot to set the body attitude.
BODY_HEIGHT_WINDOW = 11
# Largest trunk pitch and roll the gait uses to follow the ground (rad): about 20 and 14 deg.
MAX_PITCH = 0.35
MAX_ROLL = 0.25

CRAWL_ORDER: tuple[int, ...] = tuple(int(l) for l in kin.CRAWL_ORDER)

_g = np.arange(-CANDIDATE_HALF, CANDIDATE_HALF + 1) * CANDIDATE_SPACING
#: (N_CANDIDATES, 2) xy offsets of the candidate footholds from the aimed home position (m).
CANDIDATE_OFFSETS: np.ndarray = np.stack(np.meshgrid(_g, _g, indexing="ij"), axis=-1).reshape(-1, 2)
CANDIDATE_OFFSETS.setflags(write=False)
N_CANDIDATES = len(CANDIDATE_OFFSETS)
#: Index of the candidate at the home position itself.
HOME_CANDIDATE = N_CANDIDATES // 2

HOME_XY = kin.HOME_FOOT_POSITIONS[:, :2]


# The support-deficit references are this multiple of the flat-ground gait's mean triangle, so
# that the deficits are almost never clipped at 0 and a bigger triangle always scores better.
SUPPORT_REF_FACTOR = 2.0


def _reference_support() -> tuple[float, float]:
    """SUPPORT_REF_FACTOR times the mean area and inradius of the support triangles of the
    steady crawl gait on flat ground (the references of the support-deficit features).
    Relative to the pose the next swing starts from, the foot placed 1, 2, 3 steps ago sits
    FOOT_LEAD - 1, 2, 3 advances ahead of home."""
    areas, radii = [], []
    for k in range(4):
        feet = HOME_XY.copy()
        for age in (1, 2, 3):
            leg = CRAWL_ORDER[(k - age) % 4]
            feet[leg, 0] += FOOT_LEAD - age * STEP_ADVANCE
        swing = CRAWL_ORDER[k]
        tri = [feet[l] for l in range(4) if l != swing]
        areas.append(float(triangle_area(*tri)))
        radii.append(float(triangle_inradius(*tri)))
    return SUPPORT_REF_FACTOR * float(np.mean(areas)), SUPPORT_REF_FACTOR * float(np.mean(radii))


#: Support-triangle references (m^2, m) for the deficit features.
SUPPORT_AREA_REF, SUPPORT_INRADIUS_REF = _reference_support()


@dataclass(frozen=True, eq=False)
class StepCandidates:
    """The candidate footholds of one step, which depend only on the pose and the leg."""

    leg: int
    """The leg that swings (kinematics.Leg index)."""
    home: np.ndarray
    """(3,) aimed home position of the foot (ground point)."""
    positions: np.ndarray
    """(N_CANDIDATES, 3) candidate ground points x, y, z (z = terrain under the foot sphere)."""
    terrain: np.ndarray
    """(N_CANDIDATES, N_TERRAIN) terrain features at the candidates."""
    home_distance: np.ndarray
    """(N_CANDIDATES,) xy distance from the aimed home position (m)."""
    feasible: np.ndarray
    """(N_CANDIDATES,) bool: the stance-independent part of the mask (on the board, no
    leg-terrain collision); candidate_features adds the stance check."""


@dataclass(frozen=True, eq=False)
class FootstepProblem:
    """A crawl gait along one body path on one board: the footstep MDP's fixed part."""

    board: Board
    """The terrain."""
    poses: np.ndarray
    """(K + 1, 6) body poses x, y, z, yaw, pitch, roll (m, rad; the order of kinematics.BodyPose)
    before each footstep; pose K is the end of the path."""
    tangents: np.ndarray
    """(K + 1, 2) direction of travel at each pose, scaled to unit length in the gait metric
    (its sideways part shrunk by LATERAL_STRIDE_FACTOR); the foot lead is FOOT_LEAD * tangent."""
    initial_feet: np.ndarray
    """(4, 3) foot ground points at the start (all feet at home under pose 0)."""
    body_path: np.ndarray
    """(P, 2) the body path as given (before smoothing)."""
    _cache: dict = field(default_factory=dict, repr=False, compare=False)

    @property
    def n_steps(self) -> int:
        """K: the number of footsteps of a crossing."""
        return len(self.poses) - 1

    def leg(self, k: int) -> int:
        return CRAWL_ORDER[k % 4]

    def pose(self, k: int) -> kin.BodyPose:
        return kin.BodyPose(*(float(v) for v in self.poses[min(k, self.n_steps)]))

    @property
    def features(self) -> TerrainFeatures:
        return terrain_features(self.board)

    def candidates(self, k: int) -> StepCandidates:
        """The candidates of step k (cached)."""
        sc = self._cache.get(k)
        if sc is None:
            sc = _step_candidates(self, k)
            self._cache[k] = sc
        return sc


@per_object
def _ground_maps(board: Board) -> tuple[np.ndarray, np.ndarray]:
    """(foot ground, smoothed ground) maps, cached per board: the highest cell under a foot
    sphere (3 x 3 max) and the 11 cm mean height used for the body height."""
    foot = ndimage.maximum_filter(board.heights, size=3, mode="nearest")
    smooth = ndimage.uniform_filter(board.heights, size=BODY_HEIGHT_WINDOW, mode="nearest")
    return foot, smooth


def _lookup(board: Board, grid: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    ix = np.clip(np.rint(np.asarray(x) / board.resolution).astype(np.int64), 0, grid.shape[0] - 1)
    iy = np.clip(np.rint((np.asarray(y) + board.width / 2) / board.resolution).astype(np.int64), 0, grid.shape[1] - 1)
    return grid[ix, iy]


@per_object
def _trunk_map(board: Board) -> np.ndarray:
    """Highest terrain under the trunk box (robot.TRUNK, 22 x 9 cm) centred on each cell (cached per board)."""
    kx = 2 * int(round(robot.TRUNK.half_length / board.resolution)) + 1
    ky = 2 * int(round(robot.TRUNK.half_width / board.resolution)) + 1
    return ndimage.maximum_filter(board.heights, size=(kx, ky), mode="nearest")


def foot_ground(board: Board, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Height (m) on which a foot sphere at (x, y) rests: the highest cell within 1 cm."""
    return _lookup(board, _ground_maps(board)[0], x, y)


def body_attitude(board: Board, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Trunk height, pitch and roll for a body centred at (x, y) (vectorised).

    The gait keeps the trunk parallel to the ground under its feet: with g the smoothed ground
    under the four home feet, pitch and roll follow the front-hind and left-right height
    differences (clipped to MAX_PITCH, MAX_ROLL) and the trunk centre rides
    NOMINAL_BODY_HEIGHT above their mean, so every hip keeps about its nominal height above
    its foot, also when climbing a step. Pitch is nose-down positive (kinematics.BodyPose).
    """
    smooth = _ground_maps(board)[1]
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    g = _lookup(board, smooth, x[..., None] + HOME_XY[:, 0], y[..., None] + HOME_XY[:, 1])
    front = 0.5 * (g[..., kin.Leg.FL] + g[..., kin.Leg.FR])
    hind = 0.5 * (g[..., kin.Leg.HL] + g[..., kin.Leg.HR])
    left = 0.5 * (g[..., kin.Leg.FL] + g[..., kin.Leg.HL])
    right = 0.5 * (g[..., kin.Leg.FR] + g[..., kin.Leg.HR])
    pitch = np.clip(np.arctan2(hind - front, HOME_XY[0, 0] - HOME_XY[2, 0]), -MAX_PITCH, MAX_PITCH)
    roll = np.clip(np.arctan2(left - right, HOME_XY[0, 1] - HOME_XY[1, 1]), -MAX_ROLL, MAX_ROLL)
    return g.mean(axis=-1) + kin.NOMINAL_BODY_HEIGHT, pitch, roll


def body_rotation(pitch: np.ndarray, roll: np.ndarray) -> np.ndarray:
    """Body-to-world rotations (..., 3, 3) Ry(pitch) @ Rx(roll) (yaw 0), as kinematics.BodyPose."""
    cp, sp_ = np.cos(pitch), np.sin(pitch)
    cr, sr = np.cos(roll), np.sin(roll)
    z, o = np.zeros_like(cp), np.ones_like(cp)
    ry = np.stack([np.stack([cp, z, sp_], -1), np.stack([z, o, z], -1), np.stack([-sp_, z, cp], -1)], -2)
    rx = np.stack([np.stack([o, z, z], -1), np.stack([z, cr, -sr], -1), np.stack([z, sr, cr], -1)], -2)
    return ry @ rx


def _smooth_and_resample(path: np.ndarray, spacing: float, lateral_factor: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Moving-average smoothing (endpoints fixed) and resampling at ``spacing`` in the gait
    metric ds^2 = dx^2 + (dy / lateral_factor)^2, where sideways travel counts 1 / lateral_factor
    times as far as forward travel. Returns the points and the per-step direction vectors
    scaled to unit length in that metric (so their y part is at most lateral_factor)."""
    p = np.asarray(path, dtype=np.float64)
    if len(p) >= 3:
        k = min(PATH_SMOOTHING, len(p) - (len(p) % 2 == 0))
        pad = k // 2
        # Odd reflection about the endpoints keeps them fixed (the path must still reach the goal).
        head = 2 * p[0] - p[pad:0:-1]
        tail = 2 * p[-1] - p[-2 : -pad - 2 : -1]
        padded = np.concatenate([head, p, tail])
        kernel = np.ones(k) / k
        p = np.stack([np.convolve(padded[:, i], kernel, mode="valid") for i in range(2)], axis=1)
    scale = np.array([1.0, 1.0 / lateral_factor])
    seg = np.linalg.norm(np.diff(p, axis=0) * scale, axis=1)
    keep = np.concatenate([[True], seg > 1e-9])
    p = p[keep]
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0) * scale, axis=1))])
    if s[-1] <= 0:
        return p[:1].copy(), np.array([[1.0, 0.0]])
    n = int(np.ceil(s[-1] / spacing - 1e-9))
    t = np.minimum(np.arange(n + 1) * spacing, s[-1])
    out = np.stack([np.interp(t, s, p[:, 0]), np.interp(t, s, p[:, 1])], axis=1)
    d = np.gradient(out, axis=0) if len(out) > 1 else np.array([[1.0, 0.0]])
    norm = np.linalg.norm(d * scale, axis=1, keepdims=True)
    tangents = np.where(norm > 1e-12, d / np.maximum(norm, 1e-12), np.array([1.0, 0.0]))
    return out, tangents


def make_problem(board: Board, body_path: np.ndarray) -> FootstepProblem:
    """The footstep MDP for a crawl along ``body_path`` ((P, 2) x, y in metres) on ``board``.

    Raises ValueError if the path is malformed or leaves the board (every home foot of every
    pose must lie on it).
    """
    p = np.asarray(body_path, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 2 or len(p) < 2:
        raise ValueError(f"body path must be an array of shape (P >= 2, 2) of x, y points, got shape {p.shape}")
    if not np.all(np.isfinite(p)):
        raise ValueError("body path contains NaN or infinite points")
    feet = p[:, None, :] + HOME_XY[None]
    on = board.contains(feet[..., 0], feet[..., 1]).all(axis=1)
    if not on.all():
        i = int(np.flatnonzero(~on)[0])
        raise ValueError(
            f"body path leaves the board at point {i} ({p[i, 0]:.3f}, {p[i, 1]:.3f}) m: the home feet "
            f"must lie on the {board.length:.2f} x {board.width:.2f} m board"
        )
    xy, tangents = _smooth_and_resample(p, STEP_ADVANCE, LATERAL_STRIDE_FACTOR)
    z, pitch, roll = body_attitude(board, xy[:, 0], xy[:, 1])
    poses = np.column_stack([xy, z, np.zeros(len(xy)), pitch, roll])
    home = np.column_stack([xy[0] + HOME_XY, np.zeros(4)])
    home[:, 2] = foot_ground(board, home[:, 0], home[:, 1])
    return FootstepProblem(board=board, poses=poses, tangents=tangents, initial_feet=home, body_path=p.copy())


def _aimed_home(problem: FootstepProblem, k: int, leg: int) -> np.ndarray:
    x, y = problem.poses[min(k, problem.n_steps), :2]
    return np.array([x, y]) + HOME_XY[leg] + FOOT_LEAD * problem.tangents[min(k, problem.n_steps)]


def _step_candidates(problem: FootstepProblem, k: int) -> StepCandidates:
    board = problem.board
    leg = problem.leg(k)
    home_xy = _aimed_home(problem, k, leg)
    xy = home_xy + CANDIDATE_OFFSETS
    z = foot_ground(board, xy[:, 0], xy[:, 1])
    pos = np.column_stack([xy, z])
    on = board.contains(xy[:, 0], xy[:, 1], margin=CANDIDATE_EDGE_MARGIN)
    centre = pos + np.array([0.0, 0.0, kin.FOOT_RADIUS])
    feasible = on.copy()
    # The leg must not hit the terrain where the foot lands (checked at the planned pose where
    # the leg reaches the foot from it; reach itself is part of the stance-dependent check,
    # stance_feasibility, at the trunk heights the controller commands).
    if feasible.any():
        idx = np.flatnonzero(feasible)
        pose = problem.pose(k)
        reach = kin.is_reachable(leg, kin.world_to_body(pose, centre[idx]))
        hit = kin.leg_terrain_collision(board, pose, leg, centre[idx]) & reach
        feasible[idx[hit]] = False
    terrain = problem.features.at(xy[:, 0], xy[:, 1])
    dist = np.linalg.norm(CANDIDATE_OFFSETS, axis=1)
    home = np.array([home_xy[0], home_xy[1], float(foot_ground(board, home_xy[0], home_xy[1]))])
    return StepCandidates(leg=leg, home=home, positions=pos, terrain=terrain, home_distance=dist, feasible=feasible)


def stance_partners(problem: FootstepProblem, k: int) -> tuple[int, int]:
    """The two feet that, with the one placed at step k, support the swing of step k + 1."""
    leg, nxt = problem.leg(k), problem.leg(k + 1)
    a, b = (l for l in range(4) if l not in (leg, nxt))
    return a, b


# --- static stance feasibility (shared with the controller's trunk placement) -----------------
# A candidate foothold is feasible only if the static gait can stand on it: for the swing of
# step k (which puts the foot there) and for the swing of step k + 1 (the first the new foot
# supports) some trunk position lies at least robot.STANCE_MARGIN inside the support triangle
# with every foot in reach (STANCE_REACH_MARGIN from full stretch), at the trunk height and
# pitch the controller commands (robot.GAIT, the one gait model: ``littledog.controller``
# commands the same), raised where the swing must clear an obstacle, lowered by one of
# GAIT.body_drops where the feet do not reach.
STANCE_REACH_MARGIN = 0.008  # m kept from full stretch by every foot at that trunk position
STANCE_JOINT_MARGIN = 0.03  # rad kept from the joint limits there
MIN_FOOT_SPACING = 0.08  # m between a front foot and the hind foot on the same side (knees meet closer)
# Trunk positions tried per triangle: from the planned trunk point towards the incentre.
_TRUNK_T = np.array([0.0, 0.25, 0.5, 0.75, 1.0])
_SWING_T = np.linspace(0.0, 1.0, 10)


def _gait_attitude(feet: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Trunk height and pitch (...,) the controller commands over foot ground points (..., 4, 3)
    (robot.GAIT)."""
    return GAIT.trunk_height(feet[..., 2]) + kin.FOOT_RADIUS, GAIT.trunk_pitch(feet)


def triangle_margins(tri: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Signed distance of points (..., T, 2) inside triangles (..., 3, 2) (positive inside)."""
    out = None
    for i, j, l in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):
        p, q, r = tri[..., i, :], tri[..., j, :], tri[..., l, :]
        e = q - p
        n = np.stack([-e[..., 1], e[..., 0]], axis=-1) / np.maximum(np.linalg.norm(e, axis=-1, keepdims=True), 1e-12)
        n = np.where((np.sum((r - p) * n, axis=-1) < 0)[..., None], -n, n)
        d = np.sum((pts - p[..., None, :]) * n[..., None, :], axis=-1)
        out = d if out is None else np.minimum(out, d)
    return out


def _trunk_points(tri: np.ndarray, p0: np.ndarray) -> np.ndarray:
    """(..., T, 2) trunk positions from p0 (..., 2) towards the incentre of tri (..., 3, 2)."""
    a, b, c = tri[..., 0, :], tri[..., 1, :], tri[..., 2, :]
    la = np.linalg.norm(b - c, axis=-1, keepdims=True)
    lb = np.linalg.norm(c - a, axis=-1, keepdims=True)
    lc = np.linalg.norm(a - b, axis=-1, keepdims=True)
    inc = (la * a + lb * b + lc * c) / np.maximum(la + lb + lc, 1e-12)
    p0 = np.broadcast_to(p0, inc.shape)
    return p0[..., None, :] + _TRUNK_T[:, None] * (inc - p0)[..., None, :]


def swing_ground(board: Board, start: np.ndarray, end: np.ndarray) -> np.ndarray:
    """Highest foot ground (m) on the straight xy line from start (..., 3) to end (..., 3)."""
    line = start[..., None, :2] + _SWING_T[:, None] * (end[..., None, :2] - start[..., None, :2])
    return foot_ground(board, line[..., 0], line[..., 1]).max(axis=-1)


def stance_feasibility(problem: FootstepProblem, k: int, feet: np.ndarray, cand: np.ndarray) -> np.ndarray:
    """(B, C) bool: whether the static gait can put step k's leg on each candidate ground point
    cand (C, 3) from each stance feet (B, 4, 3): a stable, reachable trunk position exists for the
    swing of step k (raised to clear the swing path) and for the swing of step k + 1, and the
    foot keeps MIN_FOOT_SPACING from its same-side partner."""
    # Cached per (step, stance, candidates): the receding-horizon search revisits the same
    # stances from one committed step to the next.
    cache = problem._cache.setdefault("stance", {})
    ckey = cand.tobytes()
    keys = [(k, f.tobytes(), ckey) for f in feet]
    todo = [i for i, key in enumerate(keys) if key not in cache]
    if todo:
        spacing, own, nxt = stance_checks(problem, k, feet[todo], cand)
        for j, i in enumerate(todo):
            cache[keys[i]] = spacing[j] & own[j] & nxt[j]
    return np.stack([cache[key] for key in keys])


def _limits(joint_margin: float) -> tuple[np.ndarray, np.ndarray]:
    """Per-leg joint limits (4, 3) shrunk by ``joint_margin``, as kinematics.is_reachable (no
    margin at the straight-knee stop, which the reach margin guards)."""
    lo = kin.JOINT_LIMITS[:, :, 0] + joint_margin
    hi = kin.JOINT_LIMITS[:, :, 1] - joint_margin
    hind = kin.KNEE_SIGN > 0
    lo[hind, 2] = kin.JOINT_LIMITS[hind, 2, 0] - 1e-9
    hi[~hind, 2] = kin.JOINT_LIMITS[~hind, 2, 1] + 1e-9
    return lo, hi


_LO, _HI = _limits(STANCE_JOINT_MARGIN)


def _reach_legs(legs: np.ndarray, bx: np.ndarray, by: np.ndarray, bz: np.ndarray) -> np.ndarray:
    """kinematics.is_reachable with STANCE_REACH_MARGIN and STANCE_JOINT_MARGIN for body-frame
    foot centres (bx, by, bz) of legs ``legs``, all broadcast together (one vectorised pass
    over many legs: the stance check asks thousands of small questions per step)."""
    l1, l2, off = kin.UPPER_LEG_LENGTH, kin.LOWER_LEG_LENGTH, kin.HIP_LATERAL_OFFSET
    hip = kin.HIP_POSITIONS[legs]
    vx, vy, vz = bx - hip[..., 0], by - hip[..., 1], bz - hip[..., 2]
    r = np.hypot(vy, vz)
    ok = r > off
    q1 = np.arctan2(vz, vy) + np.arccos(np.clip(kin.LATERAL_SIGN[legs] * off / np.maximum(r, 1e-12), -1.0, 1.0))
    q1 = (q1 + np.pi) % (2.0 * np.pi) - np.pi
    zp = -np.sqrt(np.maximum(r * r - off * off, 0.0))
    dist2 = vx * vx + zp * zp
    dist = np.sqrt(dist2)
    ok &= (dist <= l1 + l2 - STANCE_REACH_MARGIN) & (dist >= abs(l1 - l2) + STANCE_REACH_MARGIN)
    cos_knee = np.clip((dist2 - l1 * l1 - l2 * l2) / (2.0 * l1 * l2), -1.0, 1.0)
    sign = kin.KNEE_SIGN[legs]
    q3 = sign * np.arccos(cos_knee)
    # sin(q3) = sign * sqrt(1 - cos^2) and cos(q3) = cos_knee: no trigonometry of q3 needed.
    q2 = np.arctan2(-vx, -zp) - np.arctan2(l2 * sign * np.sqrt(1.0 - cos_knee * cos_knee), l1 + l2 * cos_knee)
    lo, hi = _LO[legs], _HI[legs]
    for j, q in enumerate((q1, q2, q3)):
        ok &= (q >= lo[..., j]) & (q <= hi[..., j])
    return ok


def _reach_from(legs, foot, tx, ty, z, pitch) -> np.ndarray:
    """Whether foot centres ``foot`` (..., 3) of ``legs`` are in reach of trunks at (tx, ty, z)
    with ``pitch`` (yaw and roll 0, as the controller commands them); all broadcast."""
    dx, dy, dz = foot[..., 0] - tx, foot[..., 1] - ty, foot[..., 2] - z
    cp, sp_ = np.cos(pitch), np.sin(pitch)
    return _reach_legs(legs, cp * dx - sp_ * dz, dy, sp_ * dx + cp * dz)


def _exists_reachable(legs, check, stable, z_ok, z, pitch, point) -> np.ndarray:
    """(B, C) whether some trunk drop d and stable trunk point t reach every foot of ``check``.

    ``stable`` is (B, C or 1, T), ``z_ok`` and ``z`` are (D, B, C), ``point(b, c, t)`` gives the
    trunk x, y of flat index arrays. Drops are tried in order and a pair is dropped from later
    tries once one works, which gives the same answer as trying all of them at once.
    """
    D, B, C = z.shape
    found = np.zeros((B, C), dtype=bool)
    stable = np.broadcast_to(stable, (B, C, stable.shape[-1]))
    for d in range(D):
        b_, c_, t_ = np.nonzero(stable & (z_ok[d] & ~found)[..., None])
        if b_.size == 0:
            continue
        tx, ty = point(b_, c_, t_)
        r = _reach_from(legs, check[b_, c_], tx[:, None], ty[:, None], z[d, b_, c_, None], pitch[b_, c_, None]).all(axis=1)
        found[b_[r], c_[r]] = True
    return found


def stance_checks(problem: FootstepProblem, k: int, feet: np.ndarray, cand: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The three parts of :func:`stance_feasibility`, each (B, C) bool: foot spacing, a stable
    reachable trunk for the swing of step k (and the foot still in reach at poses k + 2 and
    k + 3), and a stable reachable trunk for the swing of step k + 1."""
    leg = problem.leg(k)
    a, b = stance_partners(problem, k)
    others = [l for l in range(4) if l != leg]
    B, C = feet.shape[0], cand.shape[0]
    after = np.broadcast_to(feet[:, None], (B, C, 4, 3)).copy()
    after[:, :, leg] = cand[None]
    z, pitch = _gait_attitude(after)  # (B, C)
    centre = np.array([0.0, 0.0, kin.FOOT_RADIUS])
    fc = feet + centre  # (B, 4, 3)
    cc = cand + centre  # (C, 3)
    spacing = np.linalg.norm(cand[None, :, :2] - feet[:, None, leg ^ 2, :2], axis=-1) >= MIN_FOOT_SPACING
    # The controller lowers the trunk (GAIT.body_drops) when the feet do not reach, as long as
    # its centre stays GAIT.lowered_clearance above the terrain under it.
    board = problem.board
    n = problem.n_steps
    p_k, p_k1 = problem.poses[min(k, n), :2], problem.poses[min(k + 1, n), :2]
    tmap = _trunk_map(board)
    floor = max(float(_lookup(board, tmap, p_k[0], p_k[1])), float(_lookup(board, tmap, p_k1[0], p_k1[1])))
    drops = np.asarray(GAIT.body_drops)[:, None, None]  # (D, 1, 1)
    # (1) the swing of step k: trunk in the triangle of the other three feet, raised so that the
    # foot clears the terrain under its path, reaching the three stance feet and the candidate.
    top = swing_ground(board, feet[:, None, leg], cand[None]) + kin.FOOT_RADIUS + GAIT.min_swing_clearance
    z1 = np.maximum(z[None] - drops, (top - GAIT.max_leg_lift)[None])  # (D, B, C)
    z1_ok = (z1 >= floor + GAIT.lowered_clearance) | (drops == 0.0)
    tri = feet[:, others, :2]  # (B, 3, 2)
    pts = _trunk_points(tri, p_k)  # (B, T, 2)
    stable = triangle_margins(tri, pts) >= STANCE_MARGIN  # (B, T)
    check = np.concatenate([np.broadcast_to(fc[:, None, others], (B, C, 3, 3)), np.broadcast_to(cc[None, :, None], (B, C, 1, 3))], axis=2)
    # Reach is asked only where the trunk point is stable and the height allowed (the costly
    # part), one trunk drop at a time and only for (stance, candidate) pairs no earlier drop
    # has already shown feasible: the check is "some drop and some trunk point work".
    own = _exists_reachable(
        np.array(others + [leg]), check, stable[:, None, :], z1_ok, z1, pitch,
        lambda b_, c_, t_: (pts[b_, t_, 0], pts[b_, t_, 1]),
    )
    # (3) the foot stays in reach while the trunk moves on over it (poses k + 2 and k + 3).
    later = problem.poses[[min(k + 2, n), min(k + 3, n)], :2]  # (2, 2)
    stay = _reach_from(leg, cc[None, None, None], later[None, :, None, None, 0], later[None, :, None, None, 1],
                       (z[None] - drops)[:, None], pitch[None, None])  # (D, 2, B, C)
    own &= stay.any(axis=0).all(axis=0)
    nxt_ok = np.ones((B, C), dtype=bool)
    # (2) the swing of step k + 1: trunk in the triangle (candidate, a, b), the three in reach
    # (the foot of leg k + 1 lifts off: its reach was checked when it was placed).
    if k + 1 < n:
        tri2 = np.empty((B, C, 3, 2))
        tri2[:, :, 0] = cand[None, :, :2]
        tri2[:, :, 1] = feet[:, None, a, :2]
        tri2[:, :, 2] = feet[:, None, b, :2]
        pts2 = _trunk_points(tri2, p_k1)  # (B, C, T, 2)
        stable2 = triangle_margins(tri2, pts2) >= STANCE_MARGIN  # (B, C, T)
        z2 = z[None] - drops  # (D, B, C)
        z2_ok = (z2 >= floor + GAIT.lowered_clearance) | (drops == 0.0)
        check2 = np.concatenate([np.broadcast_to(fc[:, None, [a, b]], (B, C, 2, 3)), np.broadcast_to(cc[None, :, None], (B, C, 1, 3))], axis=2)
        nxt_ok = _exists_reachable(
            np.array([a, b, leg]), check2, stable2, z2_ok, z2, pitch,
            lambda b_, c_, t_: (pts2[b_, c_, t_, 0], pts2[b_, c_, t_, 1]),
        )
    return spacing, own, nxt_ok


def _support(problem: FootstepProblem, k: int, feet: np.ndarray, cand_xy: np.ndarray) -> np.ndarray:
    """Stance-dependent features (B, C, N_SUPPORT) for stances feet (B, 4, 3) and candidate
    points (C, 2): support-triangle deficits, then features.STANCE_FEATURE_NAMES."""
    a, b = stance_partners(problem, k)
    sup = support_features(
        cand_xy[None, :, :], feet[:, None, a, :2], feet[:, None, b, :2], SUPPORT_AREA_REF, SUPPORT_INRADIUS_REF
    )
    B, C = feet.shape[0], cand_xy.shape[0]
    n = problem.n_steps
    # Stability: the next pose's centre of mass inside the triangle the next swing stands on.
    tri = np.stack(np.broadcast_arrays(cand_xy[None, :, :], feet[:, None, a, :2], feet[:, None, b, :2]), axis=2)
    com = np.broadcast_to(problem.poses[min(k + 1, n), :2], (B, C, 1, 2))
    margin = triangle_margins(tri, com)[..., 0] * CM
    stability = np.maximum(0.0, 1.0 - margin / STABILITY_REF_CM)
    # Swing obstacle: terrain under the straight swing line above its higher end (cm).
    leg = problem.leg(k)
    cz = foot_ground(problem.board, cand_xy[:, 0], cand_xy[:, 1])
    end = np.broadcast_to(np.column_stack([cand_xy, cz])[None], (B, C, 3))
    start = np.broadcast_to(feet[:, None, leg, :], (B, C, 3))
    swing = np.maximum(0.0, swing_ground(problem.board, start, end) - np.maximum(start[..., 2], end[..., 2])) * CM
    # Leg stretch at landing and at the last pose the foot supports (stance-independent, cached).
    skey = ("stretch", k, cand_xy.tobytes())
    stretch = problem._cache.get(skey)
    if stretch is None:
        centre = np.column_stack([cand_xy, cz + kin.FOOT_RADIUS])
        joint = kin.HIP_POSITIONS[leg] + np.array([0.0, kin.LATERAL_SIGN[leg] * kin.HIP_LATERAL_OFFSET, 0.0])
        stretch = np.zeros(C)
        for kk in (k, min(k + 3, n)):
            body = kin.world_to_body(problem.pose(kk), centre)
            stretch = np.maximum(stretch, np.linalg.norm(body - joint, axis=1) / (kin.UPPER_LEG_LENGTH + kin.LOWER_LEG_LENGTH))
        stretch = 10.0 * np.maximum(0.0, stretch - STRETCH_REF)
        problem._cache[skey] = stretch
    reach = np.broadcast_to(stretch, (B, C))
    return np.concatenate([sup, stability[..., None], swing[..., None], reach[..., None]], axis=-1)


def _check_feet(feet: np.ndarray) -> np.ndarray:
    f = np.asarray(feet, dtype=np.float64)
    if f.shape != (4, 3):
        raise ValueError(f"feet must be a (4, 3) array of foot ground points (legs FL, FR, HL, HR), got {f.shape}")
    if not np.all(np.isfinite(f)):
        raise ValueError("feet contain NaN or infinite entries")
    return f


def _check_step(problem: FootstepProblem, k: int) -> int:
    if not 0 <= int(k) < problem.n_steps:
        raise ValueError(f"step index k must lie in 0..{problem.n_steps - 1}, got {k}")
    return int(k)


def candidate_features(problem: FootstepProblem, feet: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Footstep features of every candidate of step k from stance ``feet`` (4, 3).

    Returns (phi (N_CANDIDATES, N_FEATURES), positions (N_CANDIDATES, 3), action_mask
    (N_CANDIDATES,) int8 with 1 = feasible). This is the set of reachable successor states s''
    that the learner's greedy footstep advice compares the expert's choice against.
    """
    feet = _check_feet(feet)
    k = _check_step(problem, k)
    sc = problem.candidates(k)
    sup = _support(problem, k, feet[None], sc.positions[:, :2])[0]
    phi = assemble_features(sc.terrain, sc.home_distance, sup)
    mask = sc.feasible.copy()
    if mask.any():
        idx = np.flatnonzero(mask)
        mask[idx] = stance_feasibility(problem, k, feet[None], sc.positions[idx])[0]
    return phi, sc.positions.copy(), mask.astype(np.int8)


def foothold_features(problem: FootstepProblem, feet: np.ndarray, k: int, foothold_xy: np.ndarray) -> np.ndarray:
    """Footstep features phi (N_FEATURES,) of placing step k's leg at an arbitrary (x, y).

    Raises ValueError if the foothold is off the board.
    """
    feet = _check_feet(feet)
    k = _check_step(problem, k)
    xy = np.asarray(foothold_xy, dtype=np.float64)
    if xy.shape != (2,) or not np.all(np.isfinite(xy)):
        raise ValueError(f"foothold must be a finite (x, y) pair, got {foothold_xy!r}")
    if not bool(problem.board.contains(xy[0], xy[1])):
        raise ValueError(
            f"foothold ({xy[0]:.3f}, {xy[1]:.3f}) m is off the board "
            f"(x in [0, {problem.board.length:.2f}], |y| <= {problem.board.width / 2:.2f})"
        )
    sc = problem.candidates(k)
    terrain = problem.features.at(xy[0], xy[1])
    dist = np.linalg.norm(xy - sc.home[:2])
    sup = _support(problem, k, feet[None], xy[None])[0, 0]
    return assemble_features(terrain, dist, sup)


def apply_footstep(feet: np.ndarray, leg: int, position: np.ndarray) -> np.ndarray:
    """A new stance with ``leg`` moved to ``position`` (3,)."""
    out = np.array(feet, dtype=np.float64, copy=True)
    out[leg] = position
    return out


@dataclass(frozen=True, eq=False)
class FootstepPlan:
    """The footsteps the receding-horizon planner chose along one body path."""

    legs: np.ndarray
    """(K,) leg index moved at each step."""
    actions: np.ndarray
    """(K,) chosen candidate index at each step (-1 where no candidate was feasible)."""
    footholds: np.ndarray
    """(K, 3) chosen ground points x, y, z."""
    features: np.ndarray
    """(K, N_FEATURES) phi of each chosen foothold."""
    stances: np.ndarray
    """(K, 4, 3) feet before each step (the state the step was chosen in)."""
    rewards: np.ndarray
    """(K,) w . phi of each step."""
    stuck: np.ndarray
    """(K,) True where no candidate was feasible and the foot was put at its home instead."""


def _terrain_reward(sc: StepCandidates, w: np.ndarray) -> np.ndarray:
    return sc.terrain @ w[:N_TERRAIN] + sc.home_distance * 100.0 * w[IDX["home_distance"]] + w[IDX["bias"]]


def _lookahead(problem: FootstepProblem, w: np.ndarray, k0: int, feet0: np.ndarray, depth: int, beam: int) -> int:
    """First action of the best ``depth``-step foothold sequence from (feet0, k0) found by beam
    search, or -1 if step k0 has no feasible candidate."""
    w_sup = w[SUPPORT_SLICE]
    feet = feet0[None]
    cum = np.zeros(1)
    first = np.full(1, -1, dtype=np.int64)
    for d in range(depth):
        k = k0 + d
        if k >= problem.n_steps:
            break
        sc = problem.candidates(k)
        idx = np.flatnonzero(sc.feasible)
        if idx.size == 0:
            break
        sup = _support(problem, k, feet, sc.positions[idx, :2])  # (B, Cf, 2)
        total = cum[:, None] + _terrain_reward(sc, w)[idx][None, :] + sup @ w_sup
        total[~stance_feasibility(problem, k, feet, sc.positions[idx])] = -np.inf
        flat = total.ravel()
        n_ok = int(np.isfinite(flat).sum())
        if n_ok == 0:
            break  # every partial plan is stuck here: keep the best one found so far
        n_keep = min(beam, n_ok)
        top = np.argpartition(-flat, n_keep - 1)[:n_keep] if flat.size > n_keep else np.flatnonzero(np.isfinite(flat))
        bi, ci = np.divmod(top, idx.size)
        feet = feet[bi].copy()
        feet[:, sc.leg] = sc.positions[idx[ci]]
        cum = flat[top]
        first = idx[ci] if d == 0 else first[bi]
    if first[0] < 0:
        return -1
    return int(first[np.argmax(cum)])


def plan_footsteps(
    problem: FootstepProblem,
    weights: np.ndarray | None = None,
    *,
    lookahead: int = LOOKAHEAD,
    beam: int = BEAM_WIDTH,
) -> FootstepPlan:
    """Receding-horizon footstep planning along the problem's body path under R = w . phi."""
    w = check_weights(weights, N_FEATURES, "weights", default=DEFAULT_WEIGHTS)
    if lookahead < 1 or beam < 1:
        raise ValueError(f"lookahead and beam must be >= 1, got {lookahead}, {beam}")
    K = problem.n_steps
    feet = problem.initial_feet.copy()
    legs = np.empty(K, dtype=np.int64)
    actions = np.empty(K, dtype=np.int64)
    footholds = np.empty((K, 3))
    feats = np.empty((K, N_FEATURES))
    stances = np.empty((K, 4, 3))
    stuck = np.zeros(K, dtype=bool)
    for k in range(K):
        sc = problem.candidates(k)
        stances[k] = feet
        a = _lookahead(problem, w, k, feet, lookahead, beam)
        if a < 0:
            stuck[k] = True
            pos = sc.positions[HOME_CANDIDATE]
            phi = assemble_features(sc.terrain[HOME_CANDIDATE], 0.0, _support(problem, k, feet[None], pos[None, :2])[0, 0])
        else:
            pos = sc.positions[a]
            phi = assemble_features(sc.terrain[a], sc.home_distance[a], _support(problem, k, feet[None], pos[None, :2])[0, 0])
        legs[k], actions[k], footholds[k], feats[k] = sc.leg, a, pos, phi
        feet = apply_footstep(feet, sc.leg, pos)
    return FootstepPlan(
        legs=legs, actions=actions, footholds=footholds, features=feats, stances=stances, rewards=feats @ w, stuck=stuck
    )
