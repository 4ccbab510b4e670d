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

Speed (issue 14). The search ranks every (partial plan, candidate) pair of a depth by its
reward but needs the costly stance check only for the pairs that can still enter the beam, so
it asks feasibility down the ranking until the beam is full (:func:`_beam_select`); what
depends only on the step is computed once per step (:class:`_StepContext`, candidates a block
of steps at a time), what depends on the stance once per (step, stance) (:class:`_StanceTable`),
and every reach question of a batch of pairs goes through one vectorised IK pass
(:func:`_pair_feasible`: a compiled numba kernel, :mod:`._stance_kernel`, that stops each pair at
its first failing condition; the numpy version without numba). Every quantity is computed with
the same floating-point operations as the straightforward implementation kept in
:mod:`._reference`, so both give the same plans (exact ties included: :func:`_lookahead`), bit
for bit but for the kernel's C-library atan2/acos, which may differ from numpy's SIMD ones in
the last bit (an answer changes only for a joint angle within ~1e-16 rad of its limit; the
tests compare every answer and the footholds of three boards with the reference's).
``planner.plan_crossing(..., reference=True)`` runs the reference, and
``benchmarks/bench_quadruped.py`` times the two.
"""

from __future__ import annotations

import functools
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
        """The candidates of step k (cached; computed a block of steps at a time)."""
        sc = self._cache.get(k)
        if sc is None:
            if 0 <= k < self.n_steps:
                k0 = k - k % CANDIDATE_BLOCK
                for i, c in enumerate(_candidates_block(self, k0)):
                    self._cache.setdefault(k0 + i, c)
                sc = self._cache[k]
            else:
                sc = self._cache[k] = _step_candidates(self, k)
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


# Candidates are computed for this many steps at a time: one vectorised pass per block instead
# of one per step (the search asks for steps in order; an env asks for one step at a time).
CANDIDATE_BLOCK = 32


def _candidates_block(problem: FootstepProblem, k0: int) -> list[StepCandidates]:
    """_step_candidates of steps k0 .. k0 + CANDIDATE_BLOCK - 1 (below n_steps) in one pass,
    by the same operations per step (the matrix products row by row as numpy/BLAS does them
    for one step; tests/test_quadruped_planning.py checks them against _step_candidates)."""
    board = problem.board
    n = problem.n_steps
    ks = np.arange(k0, min(k0 + CANDIDATE_BLOCK, n))
    legs = np.array([problem.leg(int(k)) for k in ks])
    home_xy = problem.poses[ks, :2] + HOME_XY[legs] + FOOT_LEAD * problem.tangents[ks]  # (K, 2)
    xy = home_xy[:, None, :] + CANDIDATE_OFFSETS  # (K, N_CANDIDATES, 2)
    z = foot_ground(board, xy[..., 0], xy[..., 1])
    pos = np.concatenate([xy, z[..., None]], axis=-1)
    feasible = board.contains(xy[..., 0], xy[..., 1], margin=CANDIDATE_EDGE_MARGIN)
    centre = pos + np.array([0.0, 0.0, kin.FOOT_RADIUS])
    # The leg must not hit the terrain where the foot lands (see _step_candidates).
    poses = [problem.pose(int(k)) for k in ks]
    rot = np.stack([p.rotation() for p in poses])  # (K, 3, 3) body to world
    origin = np.stack([p.position for p in poses])  # (K, 3)
    body = (centre - origin[:, None, :]) @ rot  # world_to_body, (K, N_CANDIDATES, 3)
    for leg in np.unique(legs):
        m = legs == leg
        reach = kin.is_reachable(int(leg), body[m])
        hit = kin.leg_terrain_collision_body(board, rot[m], origin[m], int(leg), body[m]) & reach
        feasible[m] &= ~hit
    terrain = problem.features.at(xy[..., 0], xy[..., 1])
    dist = np.linalg.norm(CANDIDATE_OFFSETS, axis=1)
    home_z = foot_ground(board, home_xy[:, 0], home_xy[:, 1])
    return [
        StepCandidates(
            leg=int(legs[i]),
            home=np.array([home_xy[i, 0], home_xy[i, 1], float(home_z[i])]),
            positions=pos[i],
            terrain=terrain[i],
            home_distance=dist,
            feasible=feasible[i],
        )
        for i in range(len(ks))
    ]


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


# --- the fast planner: per-step context, stance features, per-pair stance check -------------
# The receding-horizon search asks the same questions over and over: every (partial plan,
# candidate) pair of every depth needs its stance features (to rank it) but only the pairs that
# can still enter the beam need the costly stance check. The helpers below compute, with the
# same floating-point operations as _reference.py (so bit for bit the same values), (1) what
# depends only on the step once per step (_StepContext), (2) the swing-line ground once per
# (step, old foot position), (3) the stance features and feasibility once per (step, stance)
# row, feasibility only for the pairs asked (_pair_feasible).


@dataclass(frozen=True, eq=False)
class _StepContext:
    """Stance-independent quantities of step k's feasible candidates (cached per step)."""

    leg: int
    """The swinging leg."""
    partner: int
    """The same-side foot (leg ^ 2) that must stay MIN_FOOT_SPACING away."""
    a: int
    """First of the two feet that support the next swing with the placed foot."""
    b: int
    """Second of them."""
    own_legs: np.ndarray
    """(4,) the three stance legs, then the swinging leg (the step's own swing)."""
    next_legs: np.ndarray
    """(3,) a, b, then the swinging leg (the next swing's support)."""
    p_k: np.ndarray
    """(2,) planned trunk point of this swing (pose k)."""
    p_k1: np.ndarray
    """(2,) planned trunk point of the next swing (pose k + 1)."""
    later: np.ndarray
    """(2, 2) trunk points of poses k + 2, k + 3 (the foot must stay in reach)."""
    lowered_floor: float
    """Lowest trunk centre a lowered trunk may take (terrain under the box + clearance)."""
    has_next: bool
    """Whether a next swing exists (k + 1 < K)."""
    idx: np.ndarray
    """(Cf,) indices of the stance-independently feasible candidates."""
    cand: np.ndarray
    """(Cf, 3) their ground points."""
    cand_xy: np.ndarray
    """(Cf, 2) their xy (contiguous)."""
    cand_xy_key: bytes
    """cand_xy.tobytes(), the key of per-candidate caches."""
    queries: tuple
    """(qf, qleg, qt, qz): the layout of the reach questions (_reach_queries)."""
    query_legs: "_LegConstants"
    """The leg constants of those questions."""
    table: "_StanceTable"
    """What the search has learnt of the stances met at this step."""


_DROPS = np.asarray(GAIT.body_drops, dtype=np.float64)
_FOOT_CENTRE = np.array([0.0, 0.0, kin.FOOT_RADIUS])


def _step_context(problem: FootstepProblem, k: int) -> _StepContext:
    key = ("context", k)
    ctx = problem._cache.get(key)
    if ctx is not None:
        return ctx
    sc = problem.candidates(k)
    leg = sc.leg
    a, b = stance_partners(problem, k)
    n = problem.n_steps
    board = problem.board
    p_k, p_k1 = problem.poses[min(k, n), :2], problem.poses[min(k + 1, n), :2]
    tmap = _trunk_map(board)
    floor = max(float(_lookup(board, tmap, p_k[0], p_k[1])), float(_lookup(board, tmap, p_k1[0], p_k1[1])))
    idx = np.flatnonzero(sc.feasible)
    cand_xy = np.ascontiguousarray(sc.positions[idx, :2])
    own_legs = np.array([l for l in range(4) if l != leg] + [leg])
    next_legs = np.array([a, b, leg])
    queries, query_legs = _query_layout(leg, tuple(own_legs.tolist()), tuple(next_legs.tolist()))
    ctx = _StepContext(
        leg=leg,
        partner=leg ^ 2,
        a=a,
        b=b,
        own_legs=own_legs,
        next_legs=next_legs,
        p_k=p_k,
        p_k1=p_k1,
        later=problem.poses[[min(k + 2, n), min(k + 3, n)], :2],
        lowered_floor=floor + GAIT.lowered_clearance,
        has_next=k + 1 < n,
        idx=idx,
        cand=sc.positions[idx],
        cand_xy=cand_xy,
        cand_xy_key=cand_xy.tobytes(),
        queries=queries,
        query_legs=query_legs,
        table=_StanceTable(len(idx)),
    )
    problem._cache[key] = ctx
    return ctx


def _swing_line_ground(board: Board, start_xy: np.ndarray, end_xy: np.ndarray) -> np.ndarray:
    """(U, C) swing_ground from each start (U, 2) to each end (C, 2), by its arithmetic."""
    t = _SWING_T
    sx, sy = start_xy[:, None, None, 0], start_xy[:, None, None, 1]
    x = sx + t * (end_xy[None, :, None, 0] - sx)
    y = sy + t * (end_xy[None, :, None, 1] - sy)
    return _lookup(board, _ground_maps(board)[0], x, y).max(axis=-1)


def _swing_rows(problem: FootstepProblem, k: int, starts: np.ndarray, cand_xy: np.ndarray, cand_key: bytes) -> np.ndarray:
    """(B, C) highest foot ground on the swing lines from each old foot position ``starts``
    (B, 3) to each candidate, cached per (step, old foot, candidate set): in a beam the swinging
    foot is the same in most partial plans."""
    cache = problem._cache.setdefault(("swing", k, cand_key), {})
    keys = [s.tobytes() for s in starts]
    todo = {key: i for i, key in enumerate(keys) if key not in cache}
    if todo:
        rows = _swing_line_ground(problem.board, starts[list(todo.values()), :2], cand_xy)
        for row, key in zip(rows, todo):
            cache[key] = row
    return np.stack([cache[key] for key in keys])


def _stretch(problem: FootstepProblem, k: int, cand_xy: np.ndarray, cand_z: np.ndarray, cand_key: bytes) -> np.ndarray:
    """(C,) leg-stretch feature of the candidates at landing and at the last pose the foot
    supports (stance-independent, cached per step and candidate set)."""
    skey = ("stretch", k, cand_key)
    stretch = problem._cache.get(skey)
    if stretch is None:
        leg = problem.leg(k)
        n = problem.n_steps
        centre = np.column_stack([cand_xy, cand_z + kin.FOOT_RADIUS])
        joint = kin.HIP_POSITIONS[leg] + np.array([0.0, kin.LATERAL_SIGN[leg] * kin.HIP_LATERAL_OFFSET, 0.0])
        stretch = np.zeros(len(cand_xy))
        for kk in (k, min(k + 3, n)):
            body = kin.world_to_body(problem.pose(kk), centre)
            stretch = np.maximum(stretch, np.linalg.norm(body - joint, axis=1) / (kin.UPPER_LEG_LENGTH + kin.LOWER_LEG_LENGTH))
        stretch = 10.0 * np.maximum(0.0, stretch - STRETCH_REF)
        problem._cache[skey] = stretch
    return stretch


def _support(
    problem: FootstepProblem,
    k: int,
    feet: np.ndarray,
    cand_xy: np.ndarray,
    cand_z: np.ndarray | None = None,
    cand_key: bytes | None = None,
    sg: np.ndarray | None = None,
) -> np.ndarray:
    """Stance-dependent features (B, C, N_SUPPORT) for stances feet (B, 4, 3) and candidate
    points (C, 2) (ground heights ``cand_z``, key ``cand_xy.tobytes()`` and swing-line ground
    ``sg`` (B, C) if known): support-triangle deficits, then features.STANCE_FEATURE_NAMES.
    The same values, by the same operations, as ``_reference.support_reference``."""
    a, b = stance_partners(problem, k)
    leg = problem.leg(k)
    n = problem.n_steps
    if cand_z is None:
        cand_z = foot_ground(problem.board, cand_xy[:, 0], cand_xy[:, 1])
    if cand_key is None:
        cand_key = cand_xy.tobytes()
    B, C = feet.shape[0], cand_xy.shape[0]
    out = np.empty((B, C, 5))
    kern = _kernel()
    if kern is not None:
        # The support and stability deficits by the compiled loop (same operations, one pass).
        kern.support_deficits(
            np.ascontiguousarray(feet[:, a, :2]), np.ascontiguousarray(feet[:, b, :2]), np.ascontiguousarray(cand_xy, dtype=np.float64),
            np.ascontiguousarray(problem.poses[min(k + 1, n), :2]), SUPPORT_AREA_REF, SUPPORT_INRADIUS_REF, CM, STABILITY_REF_CM, out,
        )
    else:
        _support_deficits_numpy(problem, k, feet, cand_xy, a, b, out)
    # Swing obstacle: terrain under the straight swing line above its higher end (cm).
    start = feet[:, leg, :]
    if sg is None:
        sg = _swing_rows(problem, k, start, cand_xy, cand_key)
    out[..., 3] = np.maximum(0.0, sg - np.maximum(start[:, None, 2], cand_z[None, :])) * CM
    # Leg stretch at landing and at the last pose the foot supports (stance-independent, cached).
    out[..., 4] = _stretch(problem, k, cand_xy, cand_z, cand_key)[None, :]
    return out


def _support_deficits_numpy(problem: FootstepProblem, k: int, feet: np.ndarray, cand_xy: np.ndarray, a: int, b: int, out: np.ndarray) -> None:
    """out[..., :3] of _support (the support and stability deficits) by numpy."""
    n = problem.n_steps
    B, C = feet.shape[0], cand_xy.shape[0]
    # Vertices: the candidate (1, C) and the two partner feet (B, 1).
    cx, cy = cand_xy[None, :, 0], cand_xy[None, :, 1]
    ax, ay = feet[:, a, 0][:, None], feet[:, a, 1][:, None]
    bx, by = feet[:, b, 0][:, None], feet[:, b, 1][:, None]
    # Support deficits (features.support_features of the triangle (candidate, a, b)).
    abx, aby = ax - cx, ay - cy
    acx, acy = bx - cx, by - cy
    area = 0.5 * np.abs(abx * acy - aby * acx)
    dx, dy = ax - bx, ay - by
    la = np.sqrt(dx * dx + dy * dy)
    dx, dy = cx - bx, cy - by
    lb = np.sqrt(dx * dx + dy * dy)
    dx, dy = cx - ax, cy - ay
    lc = np.sqrt(dx * dx + dy * dy)
    perim = la + lb + lc
    r = np.where(perim > 0, 2.0 * area / np.maximum(perim, 1e-300), 0.0)
    out[..., 0] = np.maximum(0.0, 1.0 - area / SUPPORT_AREA_REF)
    out[..., 1] = np.maximum(0.0, 1.0 - r / SUPPORT_INRADIUS_REF)
    # Stability: the next pose's centre of mass inside the triangle the next swing stands on.
    tri = np.empty((B, C, 3, 2))
    tri[:, :, 0] = cand_xy[None]
    tri[:, :, 1] = feet[:, None, a, :2]
    tri[:, :, 2] = feet[:, None, b, :2]
    margin = _triangle_margins_fast(tri, problem.poses[min(k + 1, n), None, :2])[..., 0] * CM
    out[..., 2] = np.maximum(0.0, 1.0 - margin / STABILITY_REF_CM)


@dataclass(frozen=True, eq=False)
class _LegConstants:
    """Per-question leg constants of _reach_legs (hip, signs, joint limits), gathered once."""

    hx: np.ndarray
    hy: np.ndarray
    hz: np.ndarray
    lateral: np.ndarray
    """LATERAL_SIGN * HIP_LATERAL_OFFSET."""
    knee: np.ndarray
    """KNEE_SIGN."""
    lower_knee: np.ndarray
    """LOWER_LEG_LENGTH * KNEE_SIGN."""
    lo: tuple
    """Lower joint limits (roll, pitch, knee) with the stance margins."""
    hi: tuple
    """Upper joint limits."""

    @classmethod
    def of(cls, legs: np.ndarray) -> "_LegConstants":
        hip = kin.HIP_POSITIONS[legs]
        return cls(
            hx=hip[..., 0].copy(),
            hy=hip[..., 1].copy(),
            hz=hip[..., 2].copy(),
            lateral=kin.LATERAL_SIGN[legs] * kin.HIP_LATERAL_OFFSET,
            knee=kin.KNEE_SIGN[legs],
            lower_knee=kin.LOWER_LEG_LENGTH * kin.KNEE_SIGN[legs],
            lo=tuple(_LO[legs][..., j].copy() for j in range(3)),
            hi=tuple(_HI[legs][..., j].copy() for j in range(3)),
        )


def _reach_fast(c: _LegConstants, bx: np.ndarray, by: np.ndarray, bz: np.ndarray) -> np.ndarray:
    """_reach_legs with the leg constants gathered beforehand (``c``), by the same operations
    (np.clip written as minimum(maximum()), which is the same for finite values)."""
    l1, l2, off = kin.UPPER_LEG_LENGTH, kin.LOWER_LEG_LENGTH, kin.HIP_LATERAL_OFFSET
    vx, vy, vz = bx - c.hx, by - c.hy, bz - c.hz
    r = np.hypot(vy, vz)
    ok = r > off
    q1 = np.arctan2(vz, vy) + np.arccos(np.minimum(np.maximum(c.lateral / np.maximum(r, 1e-12), -1.0), 1.0))
    q1 = (q1 + np.pi) % (2.0 * np.pi) - np.pi
    zp = -np.sqrt(np.maximum(r * r - off * off, 0.0))
    dist2 = vx * vx + zp * zp
    dist = np.sqrt(dist2)
    ok &= (dist <= l1 + l2 - STANCE_REACH_MARGIN) & (dist >= abs(l1 - l2) + STANCE_REACH_MARGIN)
    cos_knee = np.minimum(np.maximum((dist2 - l1 * l1 - l2 * l2) / (2.0 * l1 * l2), -1.0), 1.0)
    q3 = c.knee * np.arccos(cos_knee)
    q2 = np.arctan2(-vx, -zp) - np.arctan2(c.lower_knee * np.sqrt(1.0 - cos_knee * cos_knee), l1 + l2 * cos_knee)
    for q, lo, hi in zip((q1, q2, q3), c.lo, c.hi):
        ok &= (q >= lo) & (q <= hi)
    return ok


def _gait_attitude_fast(feet: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """_gait_attitude (robot.GAIT's trunk_height + FOOT_RADIUS and trunk_pitch) of stances
    (P, 4, 3), by the same operations without numpy's Python-level wrappers."""
    fz = feet[..., 2]
    z = np.minimum(np.add.reduce(fz, axis=-1) / 4 + GAIT.body_height, np.minimum.reduce(fz, axis=-1) + GAIT.max_drop) + kin.FOOT_RADIUS
    front = 0.5 * (feet[..., 0, :] + feet[..., 1, :])
    hind = 0.5 * (feet[..., 2, :] + feet[..., 3, :])
    dx, dy = front[..., 0] - hind[..., 0], front[..., 1] - hind[..., 1]
    run = np.maximum(np.sqrt(dx * dx + dy * dy), 1e-3)
    pitch = np.minimum(np.maximum(-GAIT.pitch_gain * np.arctan2(front[..., 2] - hind[..., 2], run), -GAIT.max_pitch), GAIT.max_pitch)
    return z, pitch


_EDGE_P, _EDGE_Q, _EDGE_R = np.array([0, 1, 2]), np.array([1, 2, 0]), np.array([2, 0, 1])


def _trunk_points_fast(tri: np.ndarray, p0: np.ndarray) -> np.ndarray:
    """_trunk_points by the same operations, with the three side lengths in one pass."""
    e = tri[..., _EDGE_Q, :] - tri[..., _EDGE_R, :]  # b - c, c - a, a - b
    ex, ey = e[..., 0], e[..., 1]
    lens = np.sqrt(ex * ex + ey * ey)  # (..., 3): la, lb, lc
    la, lb, lc = lens[..., 0, None], lens[..., 1, None], lens[..., 2, None]
    inc = (la * tri[..., 0, :] + lb * tri[..., 1, :] + lc * tri[..., 2, :]) / np.maximum(la + lb + lc, 1e-12)
    return p0[..., None, :] + _TRUNK_T[:, None] * (inc - p0)[..., None, :]


def _triangle_margins_fast(tri: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """triangle_margins by the same operations, the three edges in one pass."""
    p, q, r = tri[..., _EDGE_P, :], tri[..., _EDGE_Q, :], tri[..., _EDGE_R, :]  # (..., 3, 2)
    ex, ey = q[..., 0] - p[..., 0], q[..., 1] - p[..., 1]
    norm = np.maximum(np.sqrt(ex * ex + ey * ey), 1e-12)
    nx, ny = -ey / norm, ex / norm
    flip = (r[..., 0] - p[..., 0]) * nx + (r[..., 1] - p[..., 1]) * ny < 0
    nx, ny = np.where(flip, -nx, nx), np.where(flip, -ny, ny)
    d = (pts[..., :, None, 0] - p[..., None, :, 0]) * nx[..., None, :] + (pts[..., :, None, 1] - p[..., None, :, 1]) * ny[..., None, :]
    return np.minimum(np.minimum(d[..., 0], d[..., 1]), d[..., 2])


@functools.lru_cache(maxsize=None)
def _query_layout(leg: int, own_legs: tuple[int, ...], next_legs: tuple[int, ...]) -> tuple[tuple, "_LegConstants"]:
    """_reach_queries and their leg constants, once per leg order."""
    queries = _reach_queries(leg, own_legs, next_legs)
    return queries, _LegConstants.of(queries[1])


def _reach_queries(leg: int, own_legs: tuple[int, ...], next_legs: tuple[int, ...]) -> tuple[np.ndarray, ...]:
    """The reach questions of one pair's stance check, laid out once per step (the leg order).

    Each question q is "foot source qf[q] in reach of leg qleg[q] from trunk point qt[q] at
    trunk height qz[q]"; foot sources are the four stance feet (0-3) and the candidate (4),
    trunk points the two later poses (0, 1), the T trunk points of the own swing (2..) and of
    the next swing (2 + T..), heights the D lowered trunks (0..D-1) and the D raised-for-swing
    trunks of the own swing (D..2D-1). The questions come in three blocks: the candidate kept in
    reach at poses k + 2 and k + 3 (2 x D), the own swing (T x D x 4) and the next one (T x D x 3).
    """
    T, D = len(_TRUNK_T), len(_DROPS)
    qf, qleg, qt, qz = [], [], [], []
    for j in range(2):
        for d in range(D):
            qf.append(4), qleg.append(leg), qt.append(j), qz.append(d)
    for block, legs, z0 in ((2, own_legs, D), (2 + T, next_legs, 0)):
        for t in range(T):
            for d in range(D):
                for l in legs:
                    qf.append(4 if l == leg else int(l)), qleg.append(int(l)), qt.append(block + t), qz.append(z0 + d)
    return tuple(np.array(v, dtype=np.int64) for v in (qf, qleg, qt, qz))


_KERNEL: list = []


def _kernel():
    """The compiled stance check (:mod:`._stance_kernel`, numba; loaded on first use so that
    importing the envs does not import numba), or None where numba is missing."""
    if not _KERNEL:
        try:
            from . import _stance_kernel
        except ImportError:  # numba is a dependency; without it the numpy version runs
            _stance_kernel = None
        _KERNEL.append(_stance_kernel)
    return _KERNEL[0]


def _kernel_constants() -> tuple:
    """The leg and gait constants of _stance_kernel.pair_feasible, computed by the numpy
    version's Python arithmetic (so the same doubles)."""
    l1, l2, off = kin.UPPER_LEG_LENGTH, kin.LOWER_LEG_LENGTH, kin.HIP_LATERAL_OFFSET
    k = np.array([l1, l2, off, l1 + l2 - STANCE_REACH_MARGIN, abs(l1 - l2) + STANCE_REACH_MARGIN, l1 * l1, l2 * l2, 2.0 * l1 * l2])
    legs = np.arange(4)
    c = _LegConstants.of(legs)
    hip = np.ascontiguousarray(kin.HIP_POSITIONS, dtype=np.float64)
    lo = np.ascontiguousarray(np.stack(c.lo, axis=1))
    hi = np.ascontiguousarray(np.stack(c.hi, axis=1))
    return (
        _DROPS, np.ascontiguousarray(_TRUNK_T), float(kin.FOOT_RADIUS), float(GAIT.min_swing_clearance), float(GAIT.max_leg_lift),
        float(MIN_FOOT_SPACING), float(STANCE_MARGIN), hip, c.lateral, c.knee, c.lower_knee, lo, hi, k,
    )


_KERNEL_CONSTANTS = _kernel_constants()


def _pair_feasible(problem: FootstepProblem, k: int, ctx: _StepContext, feet: np.ndarray, cand: np.ndarray, sg: np.ndarray) -> np.ndarray:
    """(P,) stance feasibility of the pairs (stance feet[p] (4, 3), candidate cand[p] (3,)):
    the test of :func:`stance_feasibility`, by the compiled kernel (:mod:`._stance_kernel`:
    each pair stops at its first failing condition) where numba is present, else by
    :func:`_pair_feasible_numpy`. ``sg`` (P,) is the swing-line ground from the old foot to the
    candidate."""
    kern = _kernel()
    if kern is None or len(cand) == 0:
        return _pair_feasible_numpy(problem, k, ctx, feet, cand, sg)
    feet = np.ascontiguousarray(feet, dtype=np.float64)
    cand = np.ascontiguousarray(cand, dtype=np.float64)
    after = feet.copy()
    after[:, ctx.leg] = cand
    z, pitch = _gait_attitude_fast(after)  # numpy's arctan2, as the reference
    args = ctx.table.kernel_args
    if args is None:
        args = ctx.table.kernel_args = (
            ctx.leg, ctx.partner, ctx.own_legs[:3].copy(), ctx.a, ctx.b, np.ascontiguousarray(ctx.p_k, dtype=np.float64),
            np.ascontiguousarray(ctx.p_k1, dtype=np.float64), np.ascontiguousarray(ctx.later, dtype=np.float64),
            float(ctx.lowered_floor), bool(ctx.has_next), *_KERNEL_CONSTANTS,
        )
    return kern.pair_feasible(feet, cand, z, np.cos(pitch), np.sin(pitch), np.ascontiguousarray(sg, dtype=np.float64), *args)


def _pair_feasible_numpy(problem: FootstepProblem, k: int, ctx: _StepContext, feet: np.ndarray, cand: np.ndarray, sg: np.ndarray) -> np.ndarray:
    """(P,) stance feasibility of the pairs (stance feet[p] (4, 3), candidate cand[p] (3,)):
    the test of :func:`stance_feasibility` (``_reference.stance_checks`` on a grid), asked pair
    by pair. ``sg`` (P,) is the swing-line ground from the old foot to the candidate.

    The search asks a few pairs at a time, so numpy's per-call cost dominates: all reach
    questions of all pairs (every drop, every trunk point, both swings and the later poses;
    _reach_queries) go through one _reach_legs call, and the conjunction is taken after. Every
    quantity is computed by the reference's operations on the same values, so the answer is
    the reference's bit for bit (tests/test_quadruped_planning.py)."""
    P = len(cand)
    leg = ctx.leg
    T, D = len(_TRUNK_T), len(_DROPS)
    # Foot spacing to the same-side partner.
    dx = cand[:, 0] - feet[:, ctx.partner, 0]
    dy = cand[:, 1] - feet[:, ctx.partner, 1]
    spacing = np.sqrt(dx * dx + dy * dy) >= MIN_FOOT_SPACING
    after = feet.copy()
    after[:, leg] = cand
    z, pitch = _gait_attitude_fast(after)  # (P,)
    zd = z[:, None] - _DROPS  # (P, D): the trunk lowered by each drop
    # The own swing raises the trunk so that the foot clears the swing line.
    top = sg + kin.FOOT_RADIUS + GAIT.min_swing_clearance
    z1 = np.maximum(zd, (top - GAIT.max_leg_lift)[:, None])  # (P, D)
    # Trunk points of both swings at once: the own swing's (triangle of the three stance feet,
    # from pose k) and the next one's (candidate, a, b, from pose k + 1).
    tri = np.empty((2, P, 3, 2))
    tri[0] = feet[:, ctx.own_legs[:3], :2]
    tri[1, :, 0] = cand[:, :2]
    tri[1, :, 1] = feet[:, ctx.a, :2]
    tri[1, :, 2] = feet[:, ctx.b, :2]
    p0 = np.empty((2, P, 2))
    p0[0] = ctx.p_k
    p0[1] = ctx.p_k1
    pts = _trunk_points_fast(tri, p0)  # (2, P, T, 2)
    stable = _triangle_margins_fast(tri, pts) >= STANCE_MARGIN  # (2, P, T)
    # Every reach question in one pass.
    qf, qleg, qt, qz = ctx.queries
    src_f = np.empty((P, 5, 3))
    src_f[:, :4] = feet + _FOOT_CENTRE
    src_f[:, 4] = cand + _FOOT_CENTRE
    src_t = np.empty((P, 2 + 2 * T, 2))
    src_t[:, :2] = ctx.later
    src_t[:, 2 : 2 + T] = pts[0]
    src_t[:, 2 + T :] = pts[1]
    src_z = np.concatenate([zd, z1], axis=1)  # (P, 2D)
    f = src_f[:, qf]  # (P, Q, 3)
    t = src_t[:, qt]  # (P, Q, 2)
    dx = f[..., 0] - t[..., 0]
    dy = f[..., 1] - t[..., 1]
    dz = f[..., 2] - src_z[:, qz]
    c, s = np.cos(pitch)[:, None], np.sin(pitch)[:, None]
    reach = _reach_fast(ctx.query_legs, c * dx - s * dz, dy, s * dx + c * dz)  # (P, Q)
    # (3) the foot stays in reach while the trunk moves on over it: at poses k + 2 and k + 3
    # some drop works.
    n0, n1 = 2 * D, 2 * D + 4 * T * D
    ok = spacing & reach[:, :n0].reshape(P, 2, D).any(axis=2).all(axis=1)
    # (1) the own swing: some drop (allowed if it keeps the trunk clear) and stable trunk point
    # reach all four feet.
    z1_ok = (z1 >= ctx.lowered_floor) | (_DROPS == 0.0)
    own = reach[:, n0:n1].reshape(P, T, D, 4).all(axis=3) & stable[0][:, :, None] & z1_ok[:, None, :]
    ok &= own.any(axis=(1, 2))
    if ctx.has_next:
        # (2) the next swing: trunk in the triangle (candidate, a, b), the three in reach.
        z2_ok = (zd >= ctx.lowered_floor) | (_DROPS == 0.0)
        nxt = reach[:, n1:].reshape(P, T, D, 3).all(axis=3) & stable[1][:, :, None] & z2_ok[:, None, :]
        ok &= nxt.any(axis=(1, 2))
    return ok


class _StanceTable:
    """What the search knows of the stances met at one step: for every feasible candidate the
    stance features, the swing-line ground and the feasibility asked so far (-1 not asked yet,
    0 no, 1 yes), one row per stance, rows found by the stance's bytes."""

    def __init__(self, n_candidates: int) -> None:
        self.rows: dict[bytes, int] = {}
        self.support = np.empty((16, n_candidates, 5))
        self.swing = np.empty((16, n_candidates))
        self.feasible = np.full((16, n_candidates), -1, dtype=np.int8)
        self.kernel_args: tuple | None = None  # the step's arguments of the compiled stance check

    def lookup(self, problem: FootstepProblem, k: int, ctx: "_StepContext", feet: np.ndarray) -> np.ndarray:
        """(B,) row of each stance feet (B, 4, 3), adding the missing ones in one batch."""
        keys = [f.tobytes() for f in feet]
        rows = self.rows
        new: dict[bytes, int] = {}
        for i, key in enumerate(keys):
            if key not in rows and key not in new:
                new[key] = i
        if new:
            sel = list(new.values())
            n0 = len(rows)
            n1 = n0 + len(sel)
            if n1 > len(self.support):
                cap = max(2 * len(self.support), n1)
                self.support = np.concatenate([self.support, np.empty((cap - len(self.support),) + self.support.shape[1:])])
                self.swing = np.concatenate([self.swing, np.empty((cap - len(self.swing),) + self.swing.shape[1:])])
                self.feasible = np.concatenate([self.feasible, np.full((cap - len(self.feasible),) + self.feasible.shape[1:], -1, dtype=np.int8)])
            sg = _swing_rows(problem, k, feet[sel, ctx.leg], ctx.cand_xy, ctx.cand_xy_key)
            self.swing[n0:n1] = sg
            self.support[n0:n1] = _support(problem, k, feet[sel], ctx.cand_xy, ctx.cand[:, 2], ctx.cand_xy_key, sg)
            for j, key in enumerate(new):
                rows[key] = n0 + j
        return np.array([rows[key] for key in keys], dtype=np.int64)


def stance_feasibility(problem: FootstepProblem, k: int, feet: np.ndarray, cand: np.ndarray) -> np.ndarray:
    """(B, C) bool: whether the static gait can put step k's leg on each candidate ground point
    cand (C, 3) from each stance feet (B, 4, 3): a stable, reachable trunk position exists for the
    swing of step k (raised to clear the swing path) and for the swing of step k + 1, and the
    foot keeps MIN_FOOT_SPACING from its same-side partner."""
    feet = np.asarray(feet, dtype=np.float64)
    cand = np.asarray(cand, dtype=np.float64)
    ctx = _step_context(problem, k)
    B, C = feet.shape[0], cand.shape[0]
    # Cached per (step, stance, candidates), like the reference.
    cache = problem._cache.setdefault("stance", {})
    ckey = cand.tobytes()
    keys = [(k, f.tobytes(), ckey) for f in feet]
    todo = [i for i, key in enumerate(keys) if key not in cache]
    if todo:
        fb = np.repeat(feet[todo], C, axis=0)
        cb = np.tile(cand, (len(todo), 1))
        sg = _swing_line_ground(problem.board, feet[todo][:, ctx.leg, :2], cand[:, :2]).ravel()
        val = _pair_feasible(problem, k, ctx, fb, cb, sg).reshape(len(todo), C)
        for j, i in enumerate(todo):
            cache[keys[i]] = val[j]
    return np.stack([cache[key] for key in keys]) if B else np.zeros((0, C), dtype=bool)


def _ask(problem: FootstepProblem, k: int, ctx: _StepContext, feet: np.ndarray, rows: np.ndarray, feas: np.ndarray, pairs: np.ndarray) -> None:
    """Fill feas[pairs] (flat (stance, candidate) indices of a beam) where not yet known, and
    remember the answers in the step's table."""
    todo = pairs[feas[pairs] < 0]
    if todo.size:
        bs, cs = np.divmod(todo, len(ctx.idx))
        rb = rows[bs]
        val = _pair_feasible(problem, k, ctx, feet[bs], ctx.cand[cs], ctx.table.swing[rb, cs])
        feas[todo] = val
        ctx.table.feasible[rb, cs] = val


def _beam_select(problem: FootstepProblem, k: int, ctx: _StepContext, feet: np.ndarray, rows: np.ndarray, flat: np.ndarray, beam: int) -> tuple[np.ndarray, bool]:
    """The flat (stance, candidate) indices of the ``beam`` best feasible pairs of ``flat``
    (B * Cf,) totals, best first, and whether that set is ambiguous (the last one ties with
    the next pair down the ranking). Feasibility is asked down the ranking, a growing chunk at
    a time, until the beam is full: pairs ranked below it never need it."""
    order = np.argsort(-flat, kind="stable")
    feas = ctx.table.feasible[rows].ravel()  # a copy: written back by _ask
    chosen: list[np.ndarray] = []
    n_chosen = 0
    pos, chunk = 0, max(2 * beam, 16)
    while pos < order.size and n_chosen < beam:
        part = order[pos : pos + chunk]
        _ask(problem, k, ctx, feet, rows, feas, part)
        good = part[feas[part] > 0][: beam - n_chosen]
        chosen.append(good)
        n_chosen += good.size
        pos += chunk
        chunk *= 2
    keep = np.concatenate(chosen) if len(chosen) > 1 else chosen[0]
    tied = False
    if n_chosen == beam:
        last = int(np.flatnonzero(order == keep[-1])[0])
        tied = last + 1 < order.size and flat[order[last + 1]] == flat[keep[-1]]
    return keep, tied


def _lookahead(
    problem: FootstepProblem, w: np.ndarray, k0: int, feet0: np.ndarray, depth: int, beam: int, terrain_reward: dict,
    exact_ties: bool = False,
) -> tuple[int, np.ndarray | None]:
    """First action of the best ``depth``-step foothold sequence from (feet0, k0) found by beam
    search, or -1 if step k0 has no feasible candidate, and the stance features (Cf, N_SUPPORT)
    of step k0's feasible candidates from feet0. At each depth the beam keeps the ``beam``
    partial plans of highest summed reward among the feasible (plan, candidate) pairs.

    Without exact ties that beam, and so the answer, does not depend on the order in which
    pairs are ranked. Where the beam's last pair ties with the next one, or two different first
    actions tie for the best sequence, the search is redone with ``exact_ties``: every pair's
    feasibility is asked and the beam taken by ``np.argpartition`` over all (plan, candidate)
    pairs in plan-major order, which is what ``_reference._lookahead`` does; so the same ties
    are broken the same way (all weights 0, say, where every sequence ties)."""
    w_sup = w[SUPPORT_SLICE]
    feet = feet0[None]
    cum = np.zeros(1)
    first = np.full(1, -1, dtype=np.int64)
    root = None
    for d in range(depth):
        k = k0 + d
        if k >= problem.n_steps:
            break
        ctx = _step_context(problem, k)
        if ctx.idx.size == 0:
            break
        tr = terrain_reward.get(k)
        if tr is None:
            tr = terrain_reward[k] = _terrain_reward(problem.candidates(k), w)[ctx.idx]
        rows = ctx.table.lookup(problem, k, ctx, feet)
        sup = ctx.table.support[rows]  # (B, Cf, N_SUPPORT)
        if d == 0:
            root = sup[0]
        total = cum[:, None] + tr[None, :] + sup @ w_sup
        flat = total.ravel()
        if exact_ties:
            feas = ctx.table.feasible[rows].ravel()
            _ask(problem, k, ctx, feet, rows, feas, np.arange(flat.size))
            flat[feas == 0] = -np.inf
            n_ok = int(np.count_nonzero(feas))
            if n_ok == 0:
                break
            n_keep = min(beam, n_ok)
            keep = np.argpartition(-flat, n_keep - 1)[:n_keep] if flat.size > n_keep else np.flatnonzero(np.isfinite(flat))
        else:
            keep, tied = _beam_select(problem, k, ctx, feet, rows, flat, beam)
            if tied:
                return _lookahead(problem, w, k0, feet0, depth, beam, terrain_reward, exact_ties=True)
            if keep.size == 0:
                break  # every partial plan is stuck here: keep the best one found so far
        bi, ci = np.divmod(keep, ctx.idx.size)
        feet = feet[bi].copy()
        feet[:, ctx.leg] = ctx.cand[ci]
        cum = flat[keep]
        first = ctx.idx[ci] if d == 0 else first[bi]
    if first[0] < 0:
        return -1, root
    best = int(np.argmax(cum))
    if not exact_ties and np.any(first[cum == cum[best]] != first[best]):
        return _lookahead(problem, w, k0, feet0, depth, beam, terrain_reward, exact_ties=True)
    return int(first[best]), root


def plan_footsteps(
    problem: FootstepProblem,
    weights: np.ndarray | None = None,
    *,
    lookahead: int = LOOKAHEAD,
    beam: int = BEAM_WIDTH,
) -> FootstepPlan:
    """Receding-horizon footstep planning along the problem's body path under R = w . phi.

    Gives the footholds of ``_reference.plan_footsteps_reference`` (the same search written
    without the caches and the lazy feasibility), several times faster."""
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
    terrain_reward: dict = {}
    for k in range(K):
        sc = problem.candidates(k)
        stances[k] = feet
        a, root = _lookahead(problem, w, k, feet, lookahead, beam, terrain_reward)
        if a < 0:
            stuck[k] = True
            pos = sc.positions[HOME_CANDIDATE]
            phi = assemble_features(sc.terrain[HOME_CANDIDATE], 0.0, _support(problem, k, feet[None], pos[None, :2])[0, 0])
        else:
            # The chosen candidate's stance features, as the search computed them from this stance.
            pos = sc.positions[a]
            sup = root[int(np.searchsorted(_step_context(problem, k).idx, a))]
            phi = assemble_features(sc.terrain[a], sc.home_distance[a], sup)
        legs[k], actions[k], footholds[k], feats[k] = sc.leg, a, pos, phi
        feet = apply_footstep(feet, sc.leg, pos)
    return FootstepPlan(
        legs=legs, actions=actions, footholds=footholds, features=feats, stances=stances, rewards=feats @ w, stuck=stuck
    )
