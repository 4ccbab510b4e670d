"""Static crawl-gait controller that executes footstep plans on the simulated LittleDog.

The joint level of the paper's hierarchy (Section 4.2.1; the gait itself follows Kolter, Rodgers
and Ng, ICRA 2008): for each planned footstep (leg, x, y, z) the controller (1) places the trunk
at a point inside the support triangle of the three stance feet from which every stance foot
and the swing target are within reach - a small grid search over trunk xy and height near the
plan's trunk pose, ``choose_body_xy``, with the trunk raised so that the swing foot (which
stays below the trunk box and short of the fully folded knee) clears the terrain under its
path - (2) lifts the swing foot and carries it at a height that clears the highest terrain
under its path, (3) lowers it over the target until the touch sensor reports contact, and then
takes the next footstep. Joint targets come from the analytic IK of
``hal_envs.quadruped.kinematics`` for the commanded trunk pose: the gait model
``hal_envs.quadruped.robot.GAIT`` (height above the mean foot but within reach of the lowest,
half the front-to-hind slope as pitch, fixed heading), which the planners' feasibility mask
(``footstep.stance_feasibility``) models exactly.

How fast is ``robot.GaitParams``'s business. The slow profile does the three stages one after
the other with a settling pause. The fast profile (the default) overlaps them: the trunk moves on
minimum-jerk segments (Flash and Hogan 1985) that start from its current velocity, timed so
that the cart-table zero-moment point (Kajita et al. 2003) stays inside the support polygon;
it balances the predicted whole-robot centre of mass (the legs' share included); the foot
lifts as soon as that centre of mass stays ``swing_margin`` inside the new triangle (and the
measured one agrees), so the end of the shift runs into the swing; during a swing the trunk
already heads for the next support triangle as far as the current one allows (the body shift
overlapped with the swing, as in Pongas, Mistry and Schaal, ICRA 2007, and Kalakrishnan,
Buchli, Pastor, Mistry and Schaal, ICRA 2010); and the foot follows a blended lift-carry-lower
path whose duration scales with the step's length and the obstacle's height and whose
corners are cut only where the height map shows them clear (Rebula et al., ICRA 2007).
Most of the fast profile's falls on rough development boards tip the trunk during the
four-footed shift, not during a swing: there, a swing foot still on the ground that the shifting
trunk leaves out of reach is pulled towards its home point (a gentle early lift, as a foot in the
air is) instead of its leg freezing into a rigid strut that the moving trunk rolls over.
Others begin with the stance lifting off the ground: a shank lands on the far edge of an obstacle
just stepped over and the trunk rocks back onto its hind feet; the resync of the stance before
the next footstep used to take the lifted feet's airborne positions as their targets, so the
robot stayed propped up until it tipped. With ``keep_feet_down`` (the default) a foot in the air
keeps its target, and a stance foot left hanging with no load is lowered until it touches.
With ``placement_slack`` (the default) the placement search of (1) starts from where the trunk
already is, moved into the box the body-path level checked clear around the plan's trunk point
(``placement_start``), rather than from that point itself: a trunk already stable there does not
swing fore and aft by 3-6 cm between footsteps, which makes the crossings 5-9% shorter (on
development boards at difficulty 1.0 it also fell less often; Table 1's held-out boards did not
confirm that, README). With ``refine_edge_footholds`` (the default) a planned foothold on a
terrain edge, the 1 cm slope the heightfield makes between two levels that a foot sphere slides
down, moves to the nearest flat vertex within 2 cm at the planned height (``refine_foothold``).
Plans are plain sequences of ``(leg, x, y, z)`` with ``z`` the terrain height at the foothold, or
a planner's ``CrossingPlan`` (its trunk poses are then used as references), so any planner can
drive it. Falls and slips are detected here because they are the ground truth of a plan's
quality; ``rollout.run_plan`` runs a whole plan and reports a ``CrossingResult``.

The per-tick work (joint targets for the commanded pose: trunk feedback, joint-target cache
test, world-to-body transform, lift limit, IK of four legs, the swing foot's fallback; slip and
fall tests, hanging stance feet) and the per-footstep geometry (the whole trunk placement
search, support-triangle edges and margins, terrain under the trunk and the swing) run in
compiled kernels (``_kernels``, numba), the same formulae in the same order as the Python/numpy
references kept beside them (``*_reference``, tested equal bit for bit), on MjData buffers bound
once: a tick ends in one ``mj_step`` call of ``control_decimation`` steps. The overlapped gait's
tick is one kernel call (``_kernels.overlap_act``: trunk segments, the phase's per-tick tests,
joint targets; the phase changes it reports stay Python) and one for the events, on the
per-tick state held in one array (``_st``); ``_act_once_reference`` is that tick in Python (the slow gait's tick, and the
kernel's reference: ``fast_tick = False`` runs it). The segment margins of ``_plan_overlapped``
stay numpy's matrix products (BLAS rounds with fused multiply-adds, which a kernel would not);
only what follows them (minima, the lift-off sample) is compiled.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from enum import IntEnum
from typing import Iterable, Optional, Sequence

import mujoco
import numpy as np

from hal_envs.cache import per_object
from hal_envs.quadruped import kinematics as K
from hal_envs.quadruped import robot as R
from hal_envs.quadruped.robot import GAIT, GaitParams

from .model import BoardLike, LittleDogSim

__all__ = [
    "choose_body_xy",
    "choose_body_xy_reference",
    "Footstep",
    "as_footsteps",
    "GaitParams",
    "Phase",
    "CrawlController",
    "nominal_footsteps",
    "fall_reason",
    "FALL_TILT",
    "MIN_BODY_CLEARANCE",
    "SLIP_DISTANCE",
]

# --- failure detection knobs -------------------------------------------------------------------
FALL_TILT = 0.6  # rad (~34 deg) of trunk tilt: past it a static gait cannot recover
MIN_BODY_CLEARANCE = 0.05  # m of trunk centre above the mean foot centre (nominal 0.13): below it the legs have folded
SLIP_DISTANCE = 0.015  # m a stance foot may move horizontally from its touchdown point before it counts as a slip


@dataclass(frozen=True)
class Footstep:
    """One planned foothold in world coordinates."""

    leg: int  #: ``kinematics.Leg`` index of the swing leg
    x: float  #: world x of the foothold (m)
    y: float  #: world y of the foothold (m)
    z: float  #: terrain height at the foothold (m); the foot-sphere centre goes FOOT_RADIUS above
    body_x: float = math.nan  #: planned trunk x during this step (NaN: none; the controller chooses)
    body_y: float = math.nan  #: planned trunk y during this step

    def __post_init__(self) -> None:
        if int(self.leg) not in range(4):
            raise ValueError(f"footstep leg must be 0..3 (FL, FR, HL, HR), got {self.leg!r}")
        if not all(math.isfinite(v) for v in (self.x, self.y, self.z)):
            raise ValueError(f"footstep position must be finite, got ({self.x}, {self.y}, {self.z})")


def as_footsteps(steps: Iterable, board: Optional[BoardLike] = None) -> list[Footstep]:
    """Normalise a plan: ``Footstep``s, ``(leg, x, y, z)``, ``(leg, (x, y, z))`` or ``(leg, x, y)``.

    A missing or NaN ``z`` is looked up on ``board`` (required then). An object with
    ``footsteps`` and ``poses`` ((K + 1, >= 2) trunk x, y before each step, like the planners'
    ``CrossingPlan``) is accepted too; its poses become the steps' planned trunk positions.
    """
    if hasattr(steps, "footsteps") and hasattr(steps, "poses"):
        poses = np.asarray(steps.poses, dtype=float)
        plain = as_footsteps(steps.footsteps, board)
        if len(poses) < len(plain):
            raise ValueError(f"plan has {len(plain)} footsteps but only {len(poses)} poses")
        return [Footstep(f.leg, f.x, f.y, f.z, float(q[0]), float(q[1])) for f, q in zip(plain, poses)]
    out = []
    for i, s in enumerate(steps):
        if isinstance(s, Footstep):
            out.append(s)
            continue
        s = tuple(s)
        if len(s) == 2:
            leg, pos = s
            pos = tuple(np.asarray(pos, dtype=float).ravel())
        else:
            leg, pos = s[0], tuple(float(v) for v in s[1:])
        if len(pos) == 2 or (len(pos) == 3 and not math.isfinite(pos[2])):
            if board is None:
                raise ValueError(f"footstep {i} has no z and no board was given to look it up")
            pos = (pos[0], pos[1], float(K.terrain_height(board, pos[0], pos[1])))
        if len(pos) != 3:
            raise ValueError(f"footstep {i} must be (leg, x, y[, z]), got {s!r}")
        out.append(Footstep(int(leg), float(pos[0]), float(pos[1]), float(pos[2])))
    return out


class Phase(IntEnum):
    """What the controller is doing for the current footstep."""

    SHIFT = 0
    LIFT = 1
    SWING = 2
    LOWER = 3
    SEARCH = 4
    DONE = 5  #: plan finished (the trunk is centred over the four feet)
    STEP = 6  #: overlapped gait: the swing foot's blended lift-carry-lower trajectory


# The members as module constants: the control tick compares phases several times, and an enum
# member looked up on its class costs a few hundred ns in CPython 3.11 (the same objects).
_SHIFT, _LIFT, _SWING, _LOWER, _SEARCH, _DONE, _STEP = (Phase.SHIFT, Phase.LIFT, Phase.SWING, Phase.LOWER,
                                                        Phase.SEARCH, Phase.DONE, Phase.STEP)


def _smooth(u: float) -> float:
    u = min(max(u, 0.0), 1.0)
    return u * u * (3.0 - 2.0 * u)


class _MinJerk:
    """Minimum-jerk (quintic) segment from (p0, v0, a0) to (p1, 0, 0) in T seconds, per dimension.

    Flash and Hogan (1985): the fifth-order polynomial with position, velocity and acceleration
    given at both ends; from rest to rest its peak acceleration is 10 / sqrt(3) * d / T^2 and its
    peak speed 15 / 8 * d / T. Starting from the current velocity and acceleration, consecutive
    segments join without a jump in either, so the trunk moves smoothly through re-plans.
    Plain floats: evaluated every control tick.
    """

    __slots__ = ("t0", "T", "c", "p1", "t1", "_rows")

    def __init__(self, t0: float, T: float, p0: Sequence[float], v0: Sequence[float], a0: Sequence[float], p1: Sequence[float]):
        T = max(float(T), 1e-6)
        self.t0, self.T, self.p1 = float(t0), T, [float(q) for q in p1]
        self.t1 = self.t0 + T  #: end time (an attribute, not a property: read every control tick)
        self._rows: Optional[np.ndarray] = None
        T2 = T * T
        T3, T4, T5 = T2 * T, T2 * T2, T2 * T2 * T
        self.c = []
        for p, v, a, q in zip(p0, v0, a0, p1):
            h = q - p - v * T - 0.5 * a * T2  # what the first three terms leave of the move
            dv = -v - a * T
            da = -a
            self.c.append((p, v, 0.5 * a, (10 * h - 4 * dv * T + 0.5 * da * T2) / T3,
                           (-15 * h + 7 * dv * T - da * T2) / T4, (6 * h - 3 * dv * T + 0.5 * da * T2) / T5))

    def rows(self) -> np.ndarray:
        """Per dimension (t0, T, t1, p1, c0..c5): the segment as ``_kernels.segment_position`` reads it
        (built once; do not modify)."""
        if self._rows is None:
            self._rows = np.array([(self.t0, self.T, self.t1, q, *c) for q, c in zip(self.p1, self.c)], dtype=float)
        return self._rows

    def sample(self, taus: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Positions and accelerations (len(taus), dims) at times t0 + taus, taus within [0, T]."""
        c = np.array(self.c).T  # (6, dims)
        u = np.asarray(taus, dtype=float)[:, None]
        pos = c[0] + u * (c[1] + u * (c[2] + u * (c[3] + u * (c[4] + u * c[5]))))
        acc = 2 * c[2] + u * (6 * c[3] + u * (12 * c[4] + u * 20 * c[5]))
        return pos, acc

    def position(self, t: float) -> list:
        """Position (list) at time t (held at the end after t1)."""
        u = t - self.t0
        if u >= self.T:
            return list(self.p1)
        u = max(u, 0.0)
        return [c0 + u * (c1 + u * (c2 + u * (c3 + u * (c4 + u * c5)))) for c0, c1, c2, c3, c4, c5 in self.c]

    def at(self, t: float) -> tuple[list, list, list]:
        """Position, velocity and acceleration (lists) at time t (held at the end after t1)."""
        u = t - self.t0
        if u >= self.T:
            n = len(self.p1)
            return list(self.p1), [0.0] * n, [0.0] * n
        u = max(u, 0.0)
        pos, vel, acc = [], [], []
        for c0, c1, c2, c3, c4, c5 in self.c:
            pos.append(c0 + u * (c1 + u * (c2 + u * (c3 + u * (c4 + u * c5)))))
            vel.append(c1 + u * (2 * c2 + u * (3 * c3 + u * (4 * c4 + u * 5 * c5))))
            acc.append(2 * c2 + u * (6 * c3 + u * (12 * c4 + u * 20 * c5)))
        return pos, vel, acc


#: Peak acceleration of a rest-to-rest minimum-jerk move of length d in time T is MJ_ACCEL * d / T^2.
MJ_ACCEL = 10.0 / math.sqrt(3.0)


def _mj(u: float) -> float:
    """Minimum-jerk profile 10u^3 - 15u^4 + 6u^5 on [0, 1] (zero speed and acceleration at both ends)."""
    u = min(max(u, 0.0), 1.0)
    return u * u * u * (10.0 + u * (-15.0 + 6.0 * u))


def _move_time(d: float, accel: float, speed: float, t_min: float) -> float:
    """Duration of a rest-to-rest minimum-jerk move of length d: peak acceleration <= accel,
    mean speed <= speed, at least t_min."""
    return max(t_min, math.sqrt(MJ_ACCEL * d / accel), d / speed)


def _support_point(tri: np.ndarray, p0: np.ndarray, margin: float) -> np.ndarray:
    """Point on the segment from ``p0`` to the triangle's incentre nearest ``p0`` that keeps ``margin``
    (``_support_point_reference`` compiled: ``_kernels.support_point``)."""
    x, y = _kernels().support_point(np.ascontiguousarray(tri, dtype=float), float(p0[0]), float(p0[1]), float(margin))
    return np.array([x, y])


def _support_point_reference(tri: np.ndarray, p0: np.ndarray, margin: float) -> np.ndarray:
    """Point on the segment from ``p0`` to the triangle's incentre nearest ``p0`` that keeps ``margin``.

    ``tri`` (3, 2); if the inradius is below ``margin`` the incentre itself is returned.
    """
    a, b, c = tri
    la, lb, lc = np.linalg.norm(b - c), np.linalg.norm(c - a), np.linalg.norm(a - b)
    inc = (la * a + lb * b + lc * c) / max(la + lb + lc, 1e-12)
    t_need = 0.0
    for p, q, r in ((a, b, c), (b, c, a), (c, a, b)):
        e = q - p
        n = np.array([-e[1], e[0]]) / max(np.linalg.norm(e), 1e-12)
        if np.dot(r - p, n) < 0:
            n = -n  # inward normal
        d0, d1 = float(np.dot(p0 - p, n)), float(np.dot(inc - p, n))
        if d0 < margin:
            t_need = max(t_need, 1.0 if d1 <= d0 else (margin - d0) / (d1 - d0))
    t = min(t_need, 1.0)
    return p0 + t * (inc - p0)


# Body placement search: a grid around the reference point, at this spacing and radius.
PLACEMENT_SPACING = 0.015  # m: finer grids cost controller time for no measurable stability
PLACEMENT_RADIUS = 0.075  # m (a multiple of the spacing: symmetric grid)
# Trunk heights tried around the nominal one, in order: every drop of the gait model (those the
# planner's stance check relies on) and the controller's own finer ones between them, from the
# smallest, then one raise.
CONTROLLER_DROPS = (0.01, 0.02)  # m, tried besides GAIT.body_drops
BODY_RAISE = 0.01  # m
BODY_HEIGHT_OFFSETS = tuple(0.0 - d for d in sorted(set(GAIT.body_drops) | set(CONTROLLER_DROPS))) + (BODY_RAISE,)


# Edge footholds (``GaitParams.refine_edge_footholds``). The height map's vertices are 1 cm apart
# and MuJoCo's heightfield is linear between them, so a step between two levels is a 1 cm slope;
# a foot sphere (1 cm radius) centred on or beside it rests on that slope or on the step's
# corner and slides down it. The planner may choose such a foothold when nothing safer is
# feasible in its candidate window (3 of the 8 falls of the expert's plans on development boards
# 3000-3039 at difficulty 1.0 came right after one). Where the terrain offers flat ground a
# little further on, the foot goes there: the foothold moves to the nearest vertex within
# REFINE_CELLS that is flat at the planned height, a local adjustment at execution that leaves
# the plan's choice of surface as it is.
EDGE_SPREAD = 0.015  # m: a vertex is on an edge when the heights within one cell of it spread more (the expert's EDGE_SPREAD)
FLAT_SPREAD = 0.005  # m: a vertex whose heights within one cell spread no more is flat under the foot sphere
REFINE_CELLS = 2  # grid cells (2 cm on the 1 cm boards): the furthest a foothold moves
REFINE_HEIGHT_TOLERANCE = 0.005  # m: the refined foothold's ground is the planned one within this
# Offsets (cells) tried, nearest first, ties in a fixed order: the same plan refines the same way.
_REFINE_OFFSETS = tuple(sorted(((dx, dy) for dx in range(-REFINE_CELLS, REFINE_CELLS + 1)
                                for dy in range(-REFINE_CELLS, REFINE_CELLS + 1)
                                if 0 < dx * dx + dy * dy <= REFINE_CELLS * REFINE_CELLS),
                               key=lambda o: (o[0] * o[0] + o[1] * o[1], o)))


@per_object
def _edge_maps(board: BoardLike) -> tuple[np.ndarray, np.ndarray]:
    """(highest, spread) of the heights within one cell of each vertex (3 x 3 windows): the ground
    a foot sphere there rests on (``footstep.foot_ground``'s map itself, cached per board where
    the planner made it) and how uneven it is."""
    from scipy import ndimage  # first use only: importing the controller stays light

    from hal_envs.quadruped.footstep import _ground_maps

    hi = _ground_maps(board)[0]
    return hi, hi - ndimage.minimum_filter(board.heights, size=3, mode="nearest")


def refine_foothold(board: BoardLike, step: Footstep) -> Footstep:
    """``step`` moved off a terrain edge: if its vertex is on an edge (spread over EDGE_SPREAD),
    the foothold shifts by whole cells to the nearest vertex within REFINE_CELLS that is flat
    (spread at most FLAT_SPREAD) with its ground within REFINE_HEIGHT_TOLERANCE of the planned
    height, and takes that ground as its height; otherwise (flat already, or no such vertex,
    or off the board) ``step`` itself."""
    hi, spread = _edge_maps(board)
    res = float(board.resolution)
    ix = int(round(step.x / res))
    iy = int(round((step.y + float(board.width) / 2.0) / res))
    nx, ny = spread.shape
    if not (0 <= ix < nx and 0 <= iy < ny) or spread[ix, iy] <= EDGE_SPREAD:
        return step
    for dx, dy in _REFINE_OFFSETS:
        jx, jy = ix + dx, iy + dy
        if (0 <= jx < nx and 0 <= jy < ny and spread[jx, jy] <= FLAT_SPREAD
                and abs(hi[jx, jy] - step.z) <= REFINE_HEIGHT_TOLERANCE):
            return replace(step, x=step.x + dx * res, y=step.y + dy * res, z=float(hi[jx, jy]))
    return step


MIN_SAFE_MARGIN = R.ADJUST_MARGIN  # m: a trunk closer than this to a support edge triggers foothold adjustment
TRUNK_CLEARANCE = GAIT.lowered_clearance  # m from trunk centre to the highest terrain under the trunk box when lowered
TRUNK_RAISE_CLEARANCE = R.TRUNK.half_height + 0.035  # m: below this the trunk is raised (if the feet reach) to pass over obstacles
TRUNK_HALF_LENGTH = R.TRUNK.half_length  # m, for the extra drop of the trunk's ends when it pitches
_TRUNK_SAMPLES = np.array([[x, y] for x in np.linspace(-R.TRUNK.half_length, R.TRUNK.half_length, 6)
                           for y in (-R.TRUNK.half_width, 0.0, R.TRUNK.half_width)])


@per_object
def _vertex_max(board: BoardLike) -> tuple[np.ndarray, float, float]:
    """The board's heights, padded with two rows of zeros all round, reduced to the maximum of
    each 2 x 2 block of grid vertices: ``kinematics.terrain_height`` as one lookup (the
    controller asks it for hundreds of points per footstep)."""
    h = np.asarray(board.heights, dtype=float)
    res = float(board.resolution)
    width = float(getattr(board, "width", (h.shape[1] - 1) * res))
    padded = np.zeros((h.shape[0] + 4, h.shape[1] + 4))
    padded[2:-2, 2:-2] = h
    block = np.maximum(np.maximum(padded[:-1, :-1], padded[1:, :-1]), np.maximum(padded[:-1, 1:], padded[1:, 1:]))
    return block, res, width


def _ground(board: BoardLike, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Exactly ``kinematics.terrain_height(board, x, y)`` (the highest of the four grid vertices
    around each point, 0 off the board), from the cached ``_vertex_max``."""
    block, res, width = _vertex_max(board)
    ix = np.clip(np.floor(np.asarray(x) / res).astype(np.int64) + 2, 0, block.shape[0] - 1)
    iy = np.clip(np.floor((np.asarray(y) + width / 2.0) / res).astype(np.int64) + 2, 0, block.shape[1] - 1)
    return block[ix, iy]


def _trunk_ground(board: BoardLike, xy: np.ndarray, yaw: float) -> float:
    """Highest terrain under the trunk box centred at ``xy`` (2,) or at any of ``xy`` (k, 2)
    (``_trunk_ground_reference`` compiled: ``_kernels.trunk_ground``)."""
    block, res, width = _vertex_max(board)
    centres = np.ascontiguousarray(np.atleast_2d(np.asarray(xy, dtype=float)))
    return float(_kernels().trunk_ground(block, res, width, _TRUNK_SAMPLES, centres, math.cos(yaw), math.sin(yaw)))


def _trunk_ground_reference(board: BoardLike, xy: np.ndarray, yaw: float) -> float:
    """``_trunk_ground`` in numpy."""
    c, s_ = math.cos(yaw), math.sin(yaw)
    centres = np.atleast_2d(np.asarray(xy, dtype=float))
    pts = (_TRUNK_SAMPLES @ np.array([[c, s_], [-s_, c]]))[None] + centres[:, None]
    return float(np.max(_ground(board, pts[..., 0].ravel(), pts[..., 1].ravel())))


def _hull_margins(feet: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Signed distance (N,) of points to the edge of the convex hull of foot points ``feet`` (4, 2)."""
    if len(pts) == 0:
        return np.zeros(0)
    c = feet.mean(axis=0)
    ring = feet[np.argsort(np.arctan2(feet[:, 1] - c[1], feet[:, 0] - c[0]))]
    out = np.full(len(pts), np.inf)
    for i in range(4):
        a, b = ring[i], ring[(i + 1) % 4]
        e = b - a
        n = np.array([-e[1], e[0]]) / max(float(np.linalg.norm(e)), 1e-12)  # inward for a ccw ring
        d_other = (ring[(i + 2) % 4] - a) @ n
        if d_other < -1e-9:  # a reflex corner: this edge is not on the hull
            continue
        out = np.minimum(out, (pts - a) @ n)
    return out


def _inward_edges(tri: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Inward unit normals (3, 2) and offsets (3,) of a triangle's edges: the signed distance of
    a point p to edge i is p . n_i - c_i (``_edge_margins`` with the set-up done once)
    (``_inward_edges_reference`` compiled: ``_kernels.inward_edges``)."""
    normals, offsets = np.empty((3, 2)), np.empty(3)
    _kernels().inward_edges(np.ascontiguousarray(tri, dtype=float), normals, offsets)
    return normals, offsets


def _inward_edges_reference(tri: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``_inward_edges`` in Python."""
    normals, offsets = np.empty((3, 2)), np.empty(3)
    for i, (p, q, r) in enumerate(((tri[0], tri[1], tri[2]), (tri[1], tri[2], tri[0]), (tri[2], tri[0], tri[1]))):
        ex, ey = float(q[0] - p[0]), float(q[1] - p[1])
        norm = max(math.sqrt(ex * ex + ey * ey), 1e-12)
        nx, ny = -ey / norm, ex / norm
        if (r[0] - p[0]) * nx + (r[1] - p[1]) * ny < 0:
            nx, ny = -nx, -ny
        normals[i] = nx, ny
        offsets[i] = p[0] * nx + p[1] * ny
    return normals, offsets


def _margins_to(edges: tuple[np.ndarray, np.ndarray], pts: np.ndarray) -> np.ndarray:
    """Signed distance (N,) of points (N, 2) to the nearest of the edges (positive inside)."""
    normals, offsets = edges
    return (pts @ normals.T - offsets).min(axis=1)


def _edge_margins(tri: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Signed distance (N,) of points to the nearest edge of triangle ``tri`` (positive inside)
    (``_edge_margins_reference`` compiled: ``_kernels.edge_margins``)."""
    pts = np.ascontiguousarray(pts, dtype=float)
    out = np.empty(len(pts))
    _kernels().edge_margins(np.ascontiguousarray(tri, dtype=float), pts, out)
    return out


def _edge_margins_reference(tri: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """``_edge_margins`` in numpy."""
    out = np.full(len(pts), np.inf)
    for p, q, r in ((tri[0], tri[1], tri[2]), (tri[1], tri[2], tri[0]), (tri[2], tri[0], tri[1])):
        e = q - p
        n = np.array([-e[1], e[0]]) / max(float(np.linalg.norm(e)), 1e-12)
        if np.dot(r - p, n) < 0:
            n = -n
        out = np.minimum(out, (pts - p) @ n)
    return out


_ACT_DONE, _ACT_LIFT, _ACT_TOUCHDOWN, _ACT_SEARCH, _ACT_MISSED, _ACT_PYTHON = range(6)  # _kernels.ACT_*


def _kernels():
    """The compiled kernels (``_kernels``, numba), imported on first use so that importing the
    package does not pay for numba."""
    global _KERNELS
    if _KERNELS is None:
        from . import _kernels as kernels

        _KERNELS = kernels
    return _KERNELS


_KERNELS = None


FEEDBACK_STEP = 0.0005  # m, resolution of the trunk-feedback correction
REACH_MARGIN = 0.003  # m, reach margin of the trunk placement's reach test (kinematics.is_reachable)
JOINT_MARGIN = 0.02  # rad, its joint-limit margin
_REACH_BATCH = 16  # candidate trunk points checked for reach at a time (doubling)
_GRID = np.arange(-PLACEMENT_RADIUS, PLACEMENT_RADIUS + 1e-9, PLACEMENT_SPACING)
_PLACEMENT_OFFSETS = np.stack(np.meshgrid(_GRID, _GRID, indexing="ij"), axis=-1).reshape(-1, 2)


def _all_reachable(feet: np.ndarray, pts: np.ndarray, z, pitch: float, yaw: float) -> np.ndarray:
    """Whether every foot of ``feet`` (k, 4) rows (leg, x, y, z centre) is in reach of a trunk at
    each of ``pts`` (n, 2), height z (a number or one per point), pitch and yaw: bool (n,)."""
    pts = np.ascontiguousarray(pts, dtype=float)
    zs = np.full(len(pts), float(z)) if np.ndim(z) == 0 else np.broadcast_to(np.asarray(z, dtype=float), (len(pts),)).copy()
    ok = np.empty(len(pts), dtype=bool)
    _kernels().all_reachable(np.ascontiguousarray(feet, dtype=float), pts, zs, float(pitch), float(yaw),
                             REACH_MARGIN, JOINT_MARGIN, ok)
    return ok


def _all_reachable_reference(feet: np.ndarray, pts: np.ndarray, z, pitch: float, yaw: float) -> np.ndarray:
    """``_all_reachable`` through ``kinematics.is_reachable`` (numpy): the kernel's reference."""
    ok = np.ones(len(pts), dtype=bool)
    cy, sy, cp, sp = math.cos(yaw), math.sin(yaw), math.cos(pitch), math.sin(pitch)
    for leg, fx, fy, fz in feet.tolist():
        dx, dy, dz = fx - pts[:, 0], fy - pts[:, 1], fz - z
        bx = cy * dx + sy * dy
        fb = np.stack([cp * bx - sp * dz, -sy * dx + cy * dy, sp * bx + cp * dz], axis=1)
        ok &= K.is_reachable(int(leg), fb, reach_margin=REACH_MARGIN, joint_margin=JOINT_MARGIN)
    return ok


#: Half extents (m, x and y) of the box around a plan's body point within which the trunk may be
#: placed: the margin the body-path level grew the trunk box by (it checked that box clear).
PLACEMENT_SLACK = (R.BODY_PATH_TRUNK_MARGIN.half_length, R.BODY_PATH_TRUNK_MARGIN.half_width)


def placement_start(body_point: np.ndarray, trunk_xy: Sequence[float],
                    slack: tuple[float, float] = PLACEMENT_SLACK) -> np.ndarray:
    """Where a footstep's trunk placement search starts (``GaitParams.placement_slack``): the point
    of the box of half extents ``slack`` (world x, y: the body path has no heading) around the
    plan's ``body_point`` nearest the commanded trunk position ``trunk_xy``."""
    d = np.asarray(trunk_xy, dtype=float) - body_point
    return body_point + np.clip(d, -np.asarray(slack), np.asarray(slack))


def choose_body_xy(tri: np.ndarray, p0: np.ndarray, feet: np.ndarray, z: float, pitch: float, yaw: float,
                   margin: float) -> tuple[np.ndarray, bool]:
    """Trunk xy for a swing: inside the support triangle ``tri`` (3, 2) by up to ``margin`` and
    with every foot of ``feet`` (k, 4) rows (leg, x, y, z centre) reachable, nearest ``p0``.

    Grid search around ``p0`` and the triangle's incentre; returns (xy, feasible). When no grid
    point keeps all feet in reach, falls back to ``_support_point`` and reports False.
    (``choose_body_xy_reference`` compiled: ``_kernels.choose_body_xy``, one call a trunk
    height instead of a dozen numpy ones.)
    """
    x, y, ok = _kernels().choose_body_xy(np.ascontiguousarray(tri, dtype=float), float(p0[0]), float(p0[1]),
                                         np.ascontiguousarray(feet, dtype=float), float(z), float(pitch), float(yaw),
                                         float(margin), _PLACEMENT_OFFSETS, REACH_MARGIN, JOINT_MARGIN)
    return np.array([x, y]), bool(ok)


def choose_body_xy_reference(tri: np.ndarray, p0: np.ndarray, feet: np.ndarray, z: float, pitch: float, yaw: float,
                             margin: float) -> tuple[np.ndarray, bool]:
    """``choose_body_xy`` in numpy (the kernel's reference)."""
    inc = _support_point(tri, tri.mean(axis=0), 1e9)
    pts = np.concatenate([p0 + _PLACEMENT_OFFSETS, inc + _PLACEMENT_OFFSETS])
    score = np.minimum(_edge_margins(tri, pts), margin) - 1e-3 * np.linalg.norm(pts - p0, axis=1)
    # The best-scoring reachable point: reach (the costly test) is asked in score order, a batch
    # at a time, so the first reachable point found is the one a full search would pick (a
    # stable sort keeps the lowest index among equal scores, as argmax does).
    order = np.argsort(-score, kind="stable")
    start, size = 0, _REACH_BATCH
    while start < len(order):
        idx = order[start:start + size]
        ok = _all_reachable(feet, pts[idx], z, pitch, yaw)
        if ok.any():
            return pts[idx[int(np.argmax(ok))]], True
        start, size = start + size, 2 * size
    return _support_point(tri, p0, margin), False


def _max_terrain_along(board: BoardLike, p0: np.ndarray, p1: np.ndarray) -> float:
    """Highest terrain within a foot radius of the straight line p0 -> p1 (xy)
    (``_max_terrain_along_reference`` compiled: ``_kernels.max_terrain_along``)."""
    x0, y0, x1, y1 = float(p0[0]), float(p0[1]), float(p1[0]), float(p1[1])
    n = max(2, int(math.sqrt((x1 - x0) ** 2 + (y1 - y0) ** 2) / 0.005) + 2)
    block, res, width = _vertex_max(board)
    return float(_kernels().max_terrain_along(block, res, width, x0, y0, x1, y1, n, _STENCIL, K.FOOT_RADIUS + 0.005))


def _max_terrain_along_reference(board: BoardLike, p0: np.ndarray, p1: np.ndarray) -> float:
    """``_max_terrain_along`` in numpy."""
    n = max(2, int(np.linalg.norm(p1[:2] - p0[:2]) / 0.005) + 2)
    t = np.linspace(0.0, 1.0, n)
    xy = p0[:2] + t[:, None] * (p1[:2] - p0[:2])
    r = K.FOOT_RADIUS + 0.005
    xs = (xy[:, 0][None, :] + (_STENCIL[:, 0] * r)[:, None]).ravel()  # the 3 x 3 stencil round each point
    ys = (xy[:, 1][None, :] + (_STENCIL[:, 1] * r)[:, None]).ravel()
    block, res, width = _vertex_max(board)
    return float(_kernels().max_ground(block, res, width, xs, ys))


# The swing foot's highest body-frame z: under the trunk box it stays -max_leg_lift below the
# trunk centre; beyond the trunk's ends up to OUTSIDE_LIFT; and never closer to the hip-pitch
# joint than FOLD_REACH (the knee folds at most KNEE_RANGE), where the IK would fail and the
# fallback would drag the foot down into the obstacle it is clearing.
OUTSIDE_LIFT = -0.02  # m
FOLD_REACH = 0.058  # m: fully folded leg (0.054 m) plus a margin
_TRUNK_END = R.TRUNK.half_length + K.FOOT_RADIUS + 0.005  # m: |x| beyond which a foot is clear of the trunk box
_HIP_X = K.HIP_POSITIONS[:, 0].tolist()
_HIP_Y = K.HIP_POSITIONS[:, 1].tolist()

# How far the robot's centre of mass moves per metre the swing foot travels (xy): the leg's
# links move with the foot by about a quarter (thigh), three quarters (shank) and all of it
# (foot sphere) of its travel, the hip link not at all.
_LEG_COM_SHIFT = (R.THIGH_MASS * 0.25 + R.SHANK_MASS * ((1.0 - R.FOOT_MASS_FRACTION) * 0.75 + R.FOOT_MASS_FRACTION)) / R.TOTAL_MASS
# How much of a trunk move the whole robot's centre of mass follows while the feet stay put: the
# trunk and hip links all of it, the thighs about three quarters, the shanks a quarter, the feet
# none (0.88).
_COM_FOLLOW = (R.TRUNK_MASS + 4 * (R.HIP_MASS + 0.75 * R.THIGH_MASS + 0.25 * (1.0 - R.FOOT_MASS_FRACTION) * R.SHANK_MASS)) / R.TOTAL_MASS
# --- the overlapped (fast) gait's knobs that are not timings -------------------------------------
_SWING_SAMPLES = 24  # points of a blended swing checked against the height map
_SWING_STEPS = np.arange(_SWING_SAMPLES, dtype=float)[1:-1]  # its inner points' indices (np.linspace's arange)
_SEGMENT_SAMPLES = 13  # points of a trunk move checked against the support polygon
_SEGMENT_STEPS = np.arange(_SEGMENT_SAMPLES, dtype=float)
_ZMP_RETRIES = 5  # times a trunk move is slowed down (x 1.3) to keep its zero-moment point inside
LIFT_CHECK = 0.8  # the foot lifts once the measured COM is this share of swing_margin inside (closed loop) ...
LIFT_LOAD = 2.0  # N each stance foot carries (decaying peak) before the foot lifts (a quarter of the weight is 6.7 N)
LOAD_DECAY = 0.7  # per control tick, of that peak
LIFT_TIMEOUT = 0.3  # s ... or this long after the planned lift-off at the latest
LIFT_HEIGHT_TOLERANCE = 0.002  # m of trunk height (or pitch times half length) still to go that the foot need not wait for
LAND_DEPTH = 0.003  # m below the expected ground an overlapped swing aims at (the servo's lag leaves the foot above its command)
# GaitParams.keep_feet_down: a stance foot counts as in the air (not resynced) this far above the
# height map; one hanging this far above it with no load on its touch sensor is lowered, at most
# REGROUND_DEPTH below the ground.
AIR_TOLERANCE = 0.005  # m
REGROUND_HANG = 0.008  # m
REGROUND_DEPTH = 0.01  # m
_RAISE_FRACTIONS = np.linspace(0.0, 1.0, 6)  # trunk heights tried while the swing foot is still down
# Shares of the way from a swing's trunk position towards the next support triangle tried for
# the overlapped drift, furthest first.
_DRIFT_FRACTIONS = np.array([1.0, 0.75, 0.5, 0.25])
_STENCIL = np.array([[dx, dy] for dx in (-1.0, 0.0, 1.0) for dy in (-1.0, 0.0, 1.0)])


def _inner_linspace(a: float, b: float) -> np.ndarray:
    """``np.linspace(a, b, _SWING_SAMPLES)[1:-1]``, its arithmetic (arange times the step, plus
    the start; arange over the count, times the difference, where the step underflows), without
    its overhead: the swing check runs a few times per footstep."""
    delta = float(np.subtract(b, a, dtype=float))
    step = delta / (_SWING_SAMPLES - 1)
    if step == 0:
        return _SWING_STEPS / (_SWING_SAMPLES - 1) * delta + a
    return _SWING_STEPS * step + a


def _lift_limit(leg: int, bx: float, by: float, under_trunk: float) -> float:
    """Highest body-frame z of the swing foot of ``leg`` at body (bx, by)."""
    lim = under_trunk if abs(bx) < _TRUNK_END else OUTSIDE_LIFT
    vx, vy = bx - _HIP_X[leg], by - _HIP_Y[leg]
    need = FOLD_REACH * FOLD_REACH - vx * vx - (vy * vy - K.HIP_LATERAL_OFFSET**2)
    if need > 0.0:
        lim = min(lim, -math.sqrt(need))
    return lim


_HOME_LIST = K.HOME_FOOT_POSITIONS.tolist()
PROJECTION_ITERATIONS = 8  # bisection steps towards the home point: 0.4% of the distance


def _reachable_towards_home(leg: int, p: list):
    """IK of the point nearest ``p`` on the segment to the leg's home point that is in reach.

    Used when a swing foot (e.g. lifted far to the side, past the 0.6 rad hip roll) or a
    stance foot leaves the workspace: the foot keeps moving smoothly instead of freezing or
    dragging. Returns None if even the home point fails (never for the nominal trunk height).
    """
    h = _HOME_LIST[leg]
    best = K.ik_leg_fast(leg, *h)
    if best is None:
        return None
    lo, hi = 0.0, 1.0
    for _ in range(PROJECTION_ITERATIONS):
        mid = 0.5 * (lo + hi)
        q = K.ik_leg_fast(leg, h[0] + mid * (p[0] - h[0]), h[1] + mid * (p[1] - h[1]), h[2] + mid * (p[2] - h[2]))
        if q is None:
            hi = mid
        else:
            lo, best = mid, q
    return best


@dataclass
class _Events:
    falls: int = 0
    slips: int = 0
    missed_touchdowns: int = 0
    ik_failures: int = 0
    unreachable_steps: int = 0  # footsteps for which no trunk position kept every foot in reach
    adjusted_footholds: int = 0  # footholds pulled towards home because the planned one was unstable
    refined_footholds: int = 0  # planned footholds on a terrain edge moved onto flat ground nearby (``refine_foothold``)
    fall_reason: str = ""


class CrawlController:
    """Executes a footstep plan on a ``LittleDogSim``, one control tick per ``tick()``.

    Feed footsteps with ``push`` (or the constructor); ``tick`` writes joint targets, advances
    the physics ``params.control_decimation`` steps and updates the fall/slip bookkeeping.
    ``act`` is the tick without the physics, for a caller that steps the simulation itself (an
    env holding the targets for its own ``frame_skip``). ``footsteps_done`` counts completed
    touchdowns.
    """

    fall_tilt: float = FALL_TILT  #: rad of trunk tilt that counts as a fall (the Crossing env's ``fall_tilt`` sets it)

    def __init__(self, sim: LittleDogSim, footsteps: Sequence = (), params: GaitParams = GaitParams()):
        self.sim = sim
        self.params = params
        self.queue: list[Footstep] = as_footsteps(footsteps, sim.board)
        self.events = _Events()
        self.footsteps_done = 0
        self.feet = sim.foot_positions()  # stance foot-centre targets (world)
        self.feet[:, 2] -= params.preload
        k = _kernels()
        # the per-tick state in one array (``_kernels.ST_*``; the kernels take it in one argument);
        # ``_attach`` makes the views of its parts and binds the kernels and the MjData buffers
        st = self._st = np.zeros(k.N_ST)
        self._attach()
        self._stance_ref[:] = self.feet[:, :2]
        st[k.ST_SLIP_DIST], st[k.ST_MIN_CLEAR] = SLIP_DISTANCE, MIN_BODY_CLEARANCE
        self.swing_leg = -1
        self.swing_pos = [0.0, 0.0, 0.0]  # plain lists in the per-tick path: numpy is slower for 3 numbers
        pos = sim.body_position()
        self.body = [float(pos[0]), float(pos[1]), float(pos[2]), 0.0, float(sim.body_rpy()[2])]  # x, y, z, pitch, yaw
        self._yaw0 = self.body[4]
        self._moved = True
        self._stance_version = 0  # bumped whenever self.feet changes (joint-target cache key)
        self._last_key[:] = np.nan
        self.phase = _DONE
        self._t0 = 0.0
        self._q[:] = sim.data.ctrl
        self._dt = sim.model.opt.timestep * params.control_decimation
        self.fallen = False
        self._lift_at = 0.0
        self._raise_to: Optional[tuple] = None
        # overlapped gait: the trunk's minimum-jerk segments (xy; z, pitch, yaw), None = at rest
        self._seg_xy: Optional[_MinJerk] = None
        self._seg_z: Optional[_MinJerk] = None
        self._params_for: Optional[GaitParams] = None  # the params the PRM slots of ``_st`` hold (``_set_params``)
        self._block_board = None  # and the board whose height map ``_block`` is
        self.fast_tick = True  #: run the overlapped gait's tick in the kernel (False: ``_act_once_reference``, the Python)
        self._along_key: Optional[tuple] = None
        self._along = 0.0
        if self.queue:
            self._begin_step()

    # Views of ``_st`` (name, start, shape) that ``_attach`` makes.
    _ST_VIEWS = (
        ("_stance_ref", "ST_REF", (4, 2)),  # touchdown xy, for slip detection
        ("_slipped", "ST_SLIP", (4,)),  # 1.0: the stance foot slipped since its touchdown
        ("_last_key", "ST_LAST", (7,)),  # joint-target cache key: trunk x, y, z, pitch, yaw, stance version, swing leg (NaN: none)
        ("_q", "ST_Q", (12,)),  # the joint targets, updated in place tick by tick
        ("_q_tmp", "ST_TMP", (6,)),
        ("_load", "ST_LOAD", (4,)),  # decaying peaks of the touch forces (N)
        # the overlapped gait's tick kernel (``_kernels.overlap_act``): its outputs (trunk pose,
        # swing foot target), the blended swing (shape, start, goal) and the trunk's segments
        ("_act_out", "ST_OUT", (8,)),
        ("_swing_rows", "ST_SWING", (13,)),
        ("_seg_rows", "ST_SEG", (5, 10)),
    )
    # What ``_attach`` makes and a copy therefore leaves out: the views above, the compiled
    # kernels (a module and numba dispatchers, which do not copy) and the views of the MjData buffers.
    _ATTACHED = tuple(v[0] for v in _ST_VIEWS) + (
        "_k", "_k_targets", "_k_targets_fb", "_k_events", "_k_act",
        "_ctrl", "_qpos", "_xmat", "_geom_xpos", "_sensordata", "_subtree_com", "_touch_adr", "_kidx")

    def _attach(self) -> None:
        """Bind the compiled kernels, make the views of the per-tick state ``_st`` and bind the
        MjData buffers (at construction, and again on a copy: a view copied on its own would no
        longer be part of the copy's ``_st``, nor a buffer part of the copy's MjData)."""
        k = self._k = _kernels()
        self._k_targets, self._k_targets_fb, self._k_events = k.joint_targets, k.joint_targets_fb, k.tick_events
        self._k_act = k.overlap_act
        for name, start, shape in self._ST_VIEWS:
            i = getattr(k, start)
            setattr(self, name, self._st[i:i + math.prod(shape)].reshape(shape))
        self._bind(self.sim.data)

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        for name in self._ATTACHED:
            state.pop(name, None)
        return state

    def __setstate__(self, state: dict) -> None:
        """``copy.deepcopy`` and pickle: the copy runs on its own simulator copy and state array."""
        self.__dict__.update(state)
        self._attach()

    # the trunk's segments: also copied into the per-tick state (``_seg_rows``) for the tick kernel
    @property
    def _seg_xy(self) -> Optional[_MinJerk]:
        return self._seg_xy_now

    @_seg_xy.setter
    def _seg_xy(self, seg: Optional[_MinJerk]) -> None:
        self._seg_xy_now = seg
        if seg is not None:
            self._seg_rows[:2] = seg.rows()
        self._st[self._k.ST_HAS_SEG] = 0.0 if seg is None else 1.0

    @property
    def _seg_z(self) -> Optional[_MinJerk]:
        return self._seg_z_now

    @_seg_z.setter
    def _seg_z(self, seg: Optional[_MinJerk]) -> None:
        self._seg_z_now = seg
        if seg is not None:
            self._seg_rows[2:] = seg.rows()

    # --- plan handling -------------------------------------------------------------------------
    def push(self, steps: Iterable) -> None:
        """Append footsteps to the plan (starts executing if the controller was idle)."""
        self.queue.extend(as_footsteps(steps, self.sim.board))
        if self.phase == _DONE and self.queue:
            self._begin_step()

    @property
    def idle(self) -> bool:
        return self.phase == _DONE and not self.queue

    def _pose_for(self, feet: np.ndarray) -> np.ndarray:
        """Commanded trunk height, pitch and yaw for foot centres (4, 3): the gait model robot.GAIT
        (``GaitModel.trunk_height`` and ``trunk_pitch``, written out in scalars: this runs every
        footstep; ``tests/test_robot.py`` checks the two agree)."""
        if self.params.heading_from_feet:
            heading = feet[:2, :2].mean(axis=0) - feet[2:, :2].mean(axis=0)
            yaw = math.atan2(heading[1], heading[0])
        else:
            yaw = self._yaw0
        (x0, y0, z0), (x1, y1, z1), (x2, y2, z2), (x3, y3, z3) = feet.tolist()
        z = min((z0 + z1 + z2 + z3) / 4.0 + GAIT.body_height, min(z0, z1, z2, z3) + GAIT.max_drop)
        dx = max(math.sqrt((0.5 * (x0 + x1) - 0.5 * (x2 + x3)) ** 2 + (0.5 * (y0 + y1) - 0.5 * (y2 + y3)) ** 2), 1e-3)
        pitch = -GAIT.pitch_gain * math.atan2(0.5 * (z0 + z1) - 0.5 * (z2 + z3), dx)
        pitch = min(max(pitch, -GAIT.max_pitch), GAIT.max_pitch)
        return np.array([z, pitch, yaw])

    def _begin_step(self) -> None:
        p = self.params
        step = self.queue.pop(0)
        if p.refine_edge_footholds:
            refined = refine_foothold(self.sim.board, step)
            if refined is not step:
                step = refined
                self.events.refined_footholds += 1
        if p.resync_stance:  # stance feet that crept since touchdown: stop the legs fighting them
            meas = self.sim.data.geom_xpos[self.sim.idx.foot_geoms]
            down = np.ones(4, dtype=bool)
            if p.keep_feet_down:  # but a foot the rocking trunk has lifted keeps its target on the ground
                down = meas[:, 2] - (_ground(self.sim.board, meas[:, 0], meas[:, 1]) + K.FOOT_RADIUS) <= AIR_TOLERANCE
            self.feet[down, :2] = meas[down, :2]
            self.feet[down, 2] = meas[down, 2] - p.preload
        self._stance_version += 1
        self.swing_leg = step.leg
        self.target = np.array([step.x, step.y, step.z + K.FOOT_RADIUS])
        stance = [l for l in range(4) if l != step.leg]
        tri = self.feet[stance, :2]
        # Support triangles are expressed where the trunk centre must go (trunk space) and
        # margins scaled to match: 1 for the trunk centre itself, 1 / _COM_FOLLOW for the
        # predicted centre of mass (margins of the COM are _COM_FOLLOW times the trunk's).
        to_trunk, scale = None, 1.0
        if p.use_com:  # balance the whole robot's centre of mass, not the trunk centre
            d = self.sim.data
            com, trunk = d.subtree_com[self.sim.idx.trunk_body, :2].copy(), d.qpos[:2].copy()
            if p.overlap:  # the COM follows the trunk by _COM_FOLLOW (the stance legs stay put)
                to_trunk, scale = (lambda pts: trunk + (pts - com) / _COM_FOLLOW), 1.0 / _COM_FOLLOW
            else:  # the measured offset, as a translation
                to_trunk = lambda pts: pts - (com - trunk)  # noqa: E731
            tri = to_trunk(tri)
        m_aim, m_safe = p.stability_margin * scale, MIN_SAFE_MARGIN * scale
        after = self.feet.copy()
        after[step.leg] = self.target
        if math.isfinite(step.body_x) and math.isfinite(step.body_y):
            p0 = np.array([step.body_x, step.body_y])
            if p.placement_slack:
                p0 = placement_start(p0, self._body_state(self.sim.time)[0][:2])
        else:
            p0 = after[:, :2].mean(axis=0)
        z0, pitch, yaw = self._pose_for(after)
        check = np.array([[l, *self.feet[l]] for l in range(4) if l != step.leg] + [[step.leg, *self.target]])
        # The swing foot may rise at most -max_leg_lift below the trunk: to carry it over an
        # obstacle on its path the trunk goes up (as far as the feet reach).
        sw_ground = self._terrain_along(self.feet[step.leg], self.target) + K.FOOT_RADIUS
        z_need = max(self.feet[step.leg, 2], self.target[2], sw_ground + GAIT.min_swing_clearance) - GAIT.max_leg_lift
        z_want = max(self.feet[step.leg, 2], self.target[2], sw_ground + p.swing_clearance) - GAIT.max_leg_lift
        if z_want > z0:
            lo = max(z0, z_need)
            levels = [z_want, 0.5 * (z_want + lo), lo] + [z0 + dz for dz in BODY_HEIGHT_OFFSETS if z0 + dz > z_want]
        else:
            levels = [z0 + dz for dz in BODY_HEIGHT_OFFSETS if z0 + dz >= z_need] or [z0]
        best = None
        for zl in levels:  # a lower trunk reaches further (uneven feet, wide stances)
            xy_dz, ok = choose_body_xy(tri, p0, check, zl, pitch, yaw, m_aim)
            if zl < z0 and zl - _trunk_ground(self.sim.board, xy_dz, yaw) < TRUNK_CLEARANCE:
                continue  # lowering would put the trunk onto the obstacle under it
            score = min(float(_edge_margins(tri, xy_dz[None])[0]), m_aim) if ok else -np.inf
            if best is None or score > best[0] + 1e-4:
                best = (score, xy_dz, zl, ok)
            if ok and score >= m_aim - 1e-4:
                break
        if best is None:
            xy_dz, ok = choose_body_xy(tri, p0, check, z0, pitch, yaw, m_aim)
            best = (min(float(_edge_margins(tri, xy_dz[None])[0]), m_aim) if ok else -np.inf, xy_dz, z0, ok)
        score, xy, z, feasible = best
        if p.adjust_footholds and score < m_safe:
            # The planned foothold leaves no statically stable trunk position within reach: keep
            # the stance stable and pull the foothold towards the leg's home point until it
            # is reachable from there (counted in ``events.adjusted_footholds``).
            stance_check = check[:3]
            xy2, ok2 = choose_body_xy(tri, p0, stance_check, z0, pitch, yaw, m_aim)
            m2 = float(_edge_margins(tri, xy2[None])[0])
            if ok2 and m2 > score + 1e-3:
                new_target = self._pull_towards_home(step.leg, xy2, z0, pitch, yaw)
                if new_target is not None:
                    self.target = new_target
                    after[step.leg] = new_target
                    self.events.adjusted_footholds += 1
                    score, xy, z, feasible = m2, xy2, z0, True
        # Raise the trunk over obstacles under its path (logs, boulders) if the feet still reach.
        board = self.sim.board
        mid = 0.5 * (xy + np.asarray(self.body[:2]))
        ground = _trunk_ground(board, np.array([self.body[:2], mid, xy]), yaw)
        ground += TRUNK_HALF_LENGTH * abs(math.sin(pitch))
        if z - ground < TRUNK_RAISE_CLEARANCE:
            z_up = ground + TRUNK_RAISE_CLEARANCE
            xy_up, ok_up = choose_body_xy(tri, xy, check, z_up, pitch, yaw, m_aim)
            if ok_up:
                xy, z = xy_up, z_up
        if not feasible:
            self.events.unreachable_steps += 1
        if p.overlap:
            self._plan_overlapped(step.leg, tri, check, xy, float(z), float(pitch), float(yaw), after, to_trunk, scale)
            return
        self._shift_from = self.body.copy()
        self._shift_to = [float(xy[0]), float(xy[1]), float(z), float(pitch), float(yaw)]
        dist = math.hypot(self._shift_to[0] - self._shift_from[0], self._shift_to[1] - self._shift_from[1])
        self._shift_time = max(p.min_shift_time, dist / p.shift_speed)
        self.phase = _SHIFT
        self._t0 = self.sim.time

    def _terrain_along(self, p0: np.ndarray, p1: np.ndarray) -> float:
        """``_max_terrain_along`` of the swing, computed once per (start, target) xy pair."""
        key = (float(p0[0]), float(p0[1]), float(p1[0]), float(p1[1]))
        if self._along_key != key:
            self._along_key, self._along = key, _max_terrain_along(self.sim.board, p0, p1)
        return self._along

    # --- the overlapped gait ----------------------------------------------------------------------
    def _next_leg(self, leg: int) -> int:
        """The leg that swings after ``leg``: the queued step's, else the crawl order's."""
        if self.queue:
            return self.queue[0].leg
        order = K.CRAWL_ORDER
        return int(order[(order.index(leg) + 1) % 4])

    def _body_state(self, t: float) -> tuple[list, list, list]:
        """Commanded trunk (x, y, z, pitch, yaw), its velocity and acceleration at time t."""
        pos, vel, acc = list(self.body), [0.0] * 5, [0.0] * 5
        if self._seg_xy is not None:
            pos[:2], vel[:2], acc[:2] = self._seg_xy.at(t)
        if self._seg_z is not None:
            pos[2:], vel[2:], acc[2:] = self._seg_z.at(t)
        return pos, vel, acc

    def _plan_overlapped(self, leg: int, tri: np.ndarray, check: np.ndarray, xy: np.ndarray, z: float,
                         pitch: float, yaw: float, after: np.ndarray, to_trunk, scale: float) -> None:
        """Trunk motion for the swing of ``leg``: one minimum-jerk segment from the trunk's current
        state to a goal inside the support triangle, and the lift-off time.

        ``xy`` is the stable, reachable trunk position found for this swing. The goal moves from
        it towards the next swing's support triangle (that of ``after`` without the next leg),
        as far as the centre of mass stays ``swing_margin`` inside this triangle for the whole
        swing (the swing leg's own mass included) with every foot in reach, so the next shift
        is short or vanishes (Kalakrishnan et al. 2010; Pongas, Mistry and Schaal 2007). The
        foot lifts once the centre of mass is ``swing_margin`` inside for the rest of the segment
        and the trunk's acceleration is under ``swing_accel`` (the move's end overlaps the swing).
        ``tri`` is in trunk space (``to_trunk`` maps world xy there; None: the trunk centre is
        balanced) and margins there are ``scale`` times the centre of mass's.
        """
        p, t = self.params, self.sim.time
        # the swing leg's mass moves with its foot: the COM's drift over the swing, in trunk space
        shift = _LEG_COM_SHIFT * scale * (self.target[:2] - self.feet[leg, :2]) if to_trunk is not None else 0.0
        tri_end = tri - shift
        m_swing, m_aim = p.swing_margin * scale, p.stability_margin * scale
        edges, edges_end = _inward_edges(tri), _inward_edges(tri_end)
        (n1, off1), (n2, off2) = edges, edges_end
        n1, n2 = n1.T, n2.T
        k = self._k

        def margin(pts: np.ndarray) -> np.ndarray:  # worst over the swing
            # np.minimum(_margins_to(edges, pts), _margins_to(edges_end, pts)): the matrix
            # products in numpy (BLAS), the rest in one kernel call
            return k.swing_margins(pts @ n1, off1, pts @ n2, off2, np.empty(len(pts)))

        here = float(margin(xy[None])[0])
        goal = xy
        pos, vel, acc = self._body_state(t)
        nxt = self._next_leg(leg)
        if nxt != leg:
            tri_n = after[[l for l in range(4) if l != nxt], :2]
            tri_n = (tri_n if to_trunk is None else to_trunk(tri_n)) - shift
            hat = _support_point(tri_n, xy, m_aim)
            cand = xy + _DRIFT_FRACTIONS[:, None] * (hat - xy)[None]
            ok = margin(cand) >= min(m_swing, here) - 1e-9
            if ok.any():
                ok &= _all_reachable(check, cand, z, pitch, yaw)
            if ok.any():
                goal = cand[int(np.argmax(ok))]
        d_xy = math.hypot(goal[0] - pos[0], goal[1] - pos[1])
        # Before lift-off the swing foot is still on the ground: the trunk rises only as far as
        # that foot stays in reach, and the rest of a raise (for the swing's clearance) happens
        # while the foot lifts.
        self._raise_to = None
        if z > pos[2] + LIFT_HEIGHT_TOLERANCE:
            foot = np.array([[leg, *self.feet[leg]]])
            zs = pos[2] + _RAISE_FRACTIONS * (z - pos[2])
            ok = _all_reachable(foot, np.repeat(goal[None], len(zs), axis=0), zs, pitch, yaw)
            if not ok[-1]:
                z_pre = float(zs[int(np.flatnonzero(ok)[-1]) if ok.any() else 0])
                self._raise_to = (z, pitch, yaw)
                z = z_pre
        d_z = max(abs(z - pos[2]), TRUNK_HALF_LENGTH * abs(pitch - pos[3]))
        # one duration for the whole pose, as the slow gait: the poses in between stay near the
        # two reachable ends (a height change on its own clock left stance feet out of reach)
        T_xy = max(_move_time(d_xy, p.shift_accel, p.shift_speed, p.min_shift_time),
                   _move_time(d_z, p.shift_accel, p.shift_speed, p.min_shift_time))
        # Zero-moment point of the cart-table model (Kajita et al. 2003), in trunk space:
        # p - (h / g) p'' for a trunk centre h above the feet. Before lift-off it must stay
        # zmp_margin inside the four feet's support polygon, after it inside the triangle; the
        # segment is slowed down until both hold (Kalakrishnan et al. 2010 plan the COM so).
        h_g = max(z - float(self.feet[:, 2].mean()), 0.05) / 9.81
        quad = np.ascontiguousarray(self.feet[:, :2] if to_trunk is None else to_trunk(self.feet[:, :2]))
        hull_inside = k.hull_margins_at_least
        m_zmp = p.zmp_margin * scale
        goal_t = (float(goal[0]), float(goal[1]))
        accel_limit = p.swing_accel + 1e-9
        pts, accs, zmp = np.empty((_SEGMENT_SAMPLES, 2)), np.empty((_SEGMENT_SAMPLES, 2)), np.empty((_SEGMENT_SAMPLES, 2))
        for _ in range(_ZMP_RETRIES):
            seg = _MinJerk(t, T_xy, pos[:2], vel[:2], acc[:2], goal_t)
            taus = _SEGMENT_STEPS * (T_xy / (_SEGMENT_SAMPLES - 1))  # np.linspace(0.0, T_xy, n), its arithmetic
            taus[-1] = T_xy
            # seg.sample(taus) and the zero-moment point pts - h_g * accs, in one kernel call;
            # the margins' matrix products stay numpy's (as in margin()), the rest is
            # lift_index_reference in one kernel call
            k.segment_samples(seg.rows(), taus, h_g, pts, accs, zmp)
            acc_n = np.hypot(accs[:, 0], accs[:, 1])
            # the foot also waits for the trunk's height and pitch (a raise clears its path)
            i_lift = k.lift_index(taus, T_xy, d_z, pts @ n1, pts @ n2, zmp @ n1, zmp @ n2, off1, off2, acc_n, m_swing,
                                  m_zmp, accel_limit, LIFT_HEIGHT_TOLERANCE)
            if hull_inside(quad, zmp[:i_lift], m_zmp):  # np.all(_hull_margins(quad, zmp[:i_lift]) >= m_zmp)
                break
            T_xy *= 1.3
        self._seg_xy = seg
        self._seg_z = _MinJerk(t, T_xy, pos[2:], vel[2:], acc[2:], (z, pitch, yaw))
        t_lift = float(taus[i_lift])
        self._lift_at = t + t_lift + p.settle_time
        self._shift_to = [float(goal[0]), float(goal[1]), z, pitch, yaw]
        self.phase = _SHIFT
        self._t0 = t

    @staticmethod
    def _lift_index_reference(taus: np.ndarray, T_xy: float, d_z: float, m: np.ndarray, mz: np.ndarray,
                              acc_n: np.ndarray, m_swing: float, m_zmp: float, swing_accel: float) -> int:
        """``_kernels.lift_index`` in numpy, from the margins ``m`` (trunk centre) and ``mz`` (its
        zero-moment point) of the samples at ``taus``: the sample the foot may lift at."""
        u = taus / T_xy
        left = (1.0 - u * u * u * (10.0 + u * (-15.0 + 6.0 * u))) * d_z
        in_swing = ((m >= min(m_swing, float(m[-1])) - 1e-6) & (mz >= min(m_zmp, float(mz[-1])) - 1e-6)
                    & (acc_n <= swing_accel + 1e-9) & (left <= LIFT_HEIGHT_TOLERANCE))
        bad = np.flatnonzero(~in_swing)
        return min(int(bad[-1]) + 1, len(taus) - 1) if bad.size else 0

    def _ready_to_lift(self) -> bool:
        """Closed-loop lift-off check: the three stance feet carry load and the measured centre of
        mass is inside their triangle by most of ``swing_margin``."""
        if min(self._load[l] for l in range(4) if l != self.swing_leg) < LIFT_LOAD:
            return False
        return self._com_margin() >= LIFT_CHECK * self.params.swing_margin

    def _com_margin(self) -> float:
        """Measured centre of mass's margin (m) in the measured support triangle of the swing."""
        d, idx = self.sim.data, self.sim.idx
        feet = d.geom_xpos[idx.foot_geoms]
        tri = feet[[l for l in range(4) if l != self.swing_leg], :2]
        return float(_edge_margins(tri, d.subtree_com[idx.trunk_body, :2][None])[0])

    def _begin_step_swing(self) -> None:
        """Blended swing: lift, carry and lower overlap by ``swing_blend`` where the terrain under
        the path allows, and the durations follow the step's length and the obstacle's height."""
        p = self.params
        leg = self.swing_leg
        start = self.feet[leg].copy()
        start[2] += p.preload
        goal = self.target
        ground = self._terrain_along(start, goal)
        top = max(start[2], goal[2], ground + K.FOOT_RADIUS) + p.swing_clearance
        aim = float(goal[2]) - LAND_DEPTH  # the foot ends pressed into the ground it expects: it touches on the way
        t_up = max((top - start[2]) / p.lift_speed, self._dt)
        if self._raise_to is not None:  # finish the trunk's raise while the foot goes up
            t = self.sim.time
            pos, vel, acc = self._body_state(t)
            d = max(abs(self._raise_to[0] - pos[2]), TRUNK_HALF_LENGTH * abs(self._raise_to[1] - pos[3]))
            T_raise = _move_time(d, p.shift_accel, p.shift_speed, p.min_shift_time)
            self._seg_z = _MinJerk(t, T_raise, pos[2:], vel[2:], acc[2:], self._raise_to)
            self._raise_to = None
            t_up = max(t_up, T_raise)
        t_dn = max((top - aim) / p.lift_speed, self._dt)
        t_h = max(math.hypot(goal[0] - start[0], goal[1] - start[1]) / p.swing_speed, self._dt)
        for beta in (p.swing_blend, 0.5 * p.swing_blend, 0.0):
            T = max((1.0 - beta) * (t_up + t_dn) + t_h, t_up + t_dn)
            shape = (float(top), aim, t_up, t_dn, (1.0 - beta) * t_up, T - (1.0 - beta) * t_dn, T)
            if beta == 0.0 or self._swing_clears(start, goal, shape):
                break
        self._swing_start, self._swing_top = start.tolist(), float(top)
        self._goal = goal.tolist()
        self._swing_shape = shape
        self._swing_rows[:7] = shape
        self._swing_rows[7:10] = self._swing_start
        self._swing_rows[10:] = self._goal
        self.swing_pos = start.tolist()
        self.phase = _STEP
        self._t0 = self.sim.time

    def _swing_at(self, tau: float) -> list:
        s, g = self._swing_start, self._goal
        top, aim, t_up, t_dn, h0, h1, T = self._swing_shape
        if tau < T - t_dn:
            z = s[2] + (top - s[2]) * _mj(tau / t_up)
        else:
            z = top + (aim - top) * _mj((tau - (T - t_dn)) / t_dn)
        u = _mj((tau - h0) / max(h1 - h0, 1e-9))
        return [s[0] + u * (g[0] - s[0]), s[1] + u * (g[1] - s[1]), z]

    def _swing_clears(self, start: np.ndarray, goal: np.ndarray, shape: tuple) -> bool:
        """Whether a blended swing keeps GAIT.min_swing_clearance over the terrain near its path
        wherever the foot moves sideways (sampled; the foot sphere plus 5 mm around each point)."""
        tau = _inner_linspace(shape[4], shape[5])
        block, res, width = _vertex_max(self.sim.board)
        sw = np.array([*shape, *start, *goal], dtype=float)  # the swing's rows, as _kernels.swing_at reads them
        return bool(self._k.swing_clears(tau, sw, block, res, width, _STENCIL, K.FOOT_RADIUS + 0.005, K.FOOT_RADIUS,
                                         GAIT.min_swing_clearance))

    def _swing_clears_reference(self, start: np.ndarray, goal: np.ndarray, shape: tuple) -> bool:
        """``_swing_clears`` in numpy."""
        top, aim, t_up, t_dn, h0, h1, T = shape
        tau = np.linspace(h0, h1, _SWING_SAMPLES)[1:-1]
        u = np.clip((tau - h0) / max(h1 - h0, 1e-9), 0.0, 1.0)
        u = u * u * u * (10.0 + u * (-15.0 + 6.0 * u))
        a = np.clip(tau / t_up, 0.0, 1.0)
        b = np.clip((tau - (T - t_dn)) / t_dn, 0.0, 1.0)
        z = np.where(tau < T - t_dn, start[2] + (top - start[2]) * a * a * a * (10.0 + a * (-15.0 + 6.0 * a)),
                     top + (aim - top) * b * b * b * (10.0 + b * (-15.0 + 6.0 * b)))
        x = start[0] + u * (goal[0] - start[0])
        y = start[1] + u * (goal[1] - start[1])
        r = K.FOOT_RADIUS + 0.005
        xs = (x[:, None] + _STENCIL[None, :, 0] * r).ravel()
        ys = (y[:, None] + _STENCIL[None, :, 1] * r).ravel()
        ground = _ground(self.sim.board, xs, ys).reshape(len(tau), -1).max(axis=1)
        return bool(np.all(z - K.FOOT_RADIUS - ground >= GAIT.min_swing_clearance))

    def _pull_towards_home(self, leg: int, xy: np.ndarray, z: float, pitch: float, yaw: float):
        """Foot-centre target on the segment from the planned one to the leg's home foothold
        (for a trunk at ``xy``, ``z``) nearest the plan that the leg reaches; None if none does."""
        pose = K.BodyPose(float(xy[0]), float(xy[1]), float(z), yaw=yaw, pitch=pitch)
        home = K.body_to_world(pose, K.HOME_FOOT_POSITIONS[leg])
        board = self.sim.board
        planned = self.target

        def at(t: float) -> np.ndarray:
            q = home[:2] + t * (planned[:2] - home[:2])
            return np.array([q[0], q[1], float(K.terrain_height(board, q[0], q[1])) + K.FOOT_RADIUS])

        if not K.is_reachable(leg, K.world_to_body(pose, at(0.0)), reach_margin=0.003, joint_margin=0.02):
            return None
        lo, hi = 0.0, 1.0
        for _ in range(PROJECTION_ITERATIONS):
            mid = 0.5 * (lo + hi)
            if K.is_reachable(leg, K.world_to_body(pose, at(mid)), reach_margin=0.003, joint_margin=0.02):
                lo = mid
            else:
                hi = mid
        return at(lo)

    def _begin_swing(self) -> None:
        p = self.params
        leg = self.swing_leg
        start = self.feet[leg].copy()
        start[2] += p.preload
        ground = self._terrain_along(start, self.target)
        top = max(start[2], self.target[2], ground + K.FOOT_RADIUS) + p.swing_clearance
        self._swing_start, self._swing_top = start.tolist(), float(top)
        self._goal = self.target.tolist()
        self.swing_pos = start.tolist()
        self.phase = _LIFT
        self._t0 = self.sim.time

    # --- the control law -----------------------------------------------------------------------
    def _update_phase(self, t: float) -> None:
        p = self.params
        el = t - self._t0
        if p.overlap:
            if self.phase == _SHIFT:
                # the touch sensors chatter: a decaying peak of each foot's load
                f = self._sensordata[self._touch_adr].tolist()
                self._load[:] = [max(LOAD_DECAY * a, b) for a, b in zip(self._load.tolist(), f)]
                if t >= self._lift_at - 1e-9 and (t >= self._lift_at + LIFT_TIMEOUT or self._ready_to_lift()):
                    self._begin_step_swing()
                return
            if self.phase == _STEP:
                T, t_dn = self._swing_shape[6], self._swing_shape[3]
                self.swing_pos = self._swing_at(el)
                if el >= self._swing_shape[5] and self._touching():  # down over the target, not on the way
                    self._touchdown()
                elif el >= T:
                    self._search_from_step(t)
                return
        if self.phase == _SHIFT:
            if el < self._shift_time + self._dt:
                u = _smooth(el / self._shift_time)
                self.body = [f + u * (t - f) for f, t in zip(self._shift_from, self._shift_to)]
                self._moved = True
            if el >= self._shift_time + p.settle_time:
                self._begin_swing()
        elif self.phase == _LIFT:
            s, top = self._swing_start, self._swing_top
            dur = max((top - s[2]) / p.lift_speed, self._dt)
            self.swing_pos = [s[0], s[1], s[2] + _smooth(el / dur) * (top - s[2])]
            if el >= dur:
                self.phase, self._t0 = _SWING, t
        elif self.phase == _SWING:
            s, top, g = self._swing_start, self._swing_top, self._goal
            dur = max(math.hypot(g[0] - s[0], g[1] - s[1]) / p.swing_speed, self._dt)
            u = _smooth(el / dur)
            self.swing_pos = [s[0] + u * (g[0] - s[0]), s[1] + u * (g[1] - s[1]), top]
            if el >= dur:
                self.phase, self._t0 = _LOWER, t
        elif self.phase == _LOWER:
            g, top = self._goal, self._swing_top
            dur = max((top - g[2]) / p.lift_speed, self._dt)
            self.swing_pos = [g[0], g[1], top + _smooth(el / dur) * (g[2] + 0.005 - top)]
            if self._touching():
                self._touchdown()
            elif el >= dur:
                self.phase, self._t0 = _SEARCH, t
        elif self.phase == _SEARCH:
            g = self._goal
            depth = min(el * p.search_speed, p.search_depth + 0.005)
            self.swing_pos = [g[0], g[1], g[2] + 0.005 - depth]
            if self._touching():
                self._touchdown()
            elif depth >= p.search_depth + 0.005:
                self.events.missed_touchdowns += 1
                self._touchdown()

    def _search_from_step(self, t: float) -> None:
        """A blended swing that ran its course without contact: search downwards from its end."""
        self._goal = [self._goal[0], self._goal[1], self._swing_shape[1] - 0.005]
        self._swing_rows[10:] = self._goal
        self.phase, self._t0 = _SEARCH, t

    def _touching(self) -> bool:
        return self.sim.data.sensordata[self.sim.idx.touch_adr[self.swing_leg]] > self.params.touch_force

    def _touchdown(self) -> None:
        leg = self.swing_leg
        foot = self.sim.data.geom_xpos[self.sim.idx.foot_geoms[leg]].copy()
        foot[2] -= self.params.preload
        self.feet[leg] = foot
        self._stance_version += 1
        self._stance_ref[leg] = foot[:2]
        self._slipped[leg] = False
        self.footsteps_done += 1
        self.swing_leg = -1
        if self.queue:
            self._begin_step()
        else:
            z, pitch, yaw = self._pose_for(self.feet)
            centre = self.feet[:, :2].mean(axis=0)
            self._shift_from = self.body.copy()
            self._shift_to = [float(centre[0]), float(centre[1]), float(z), float(pitch), float(yaw)]
            if self.params.overlap:  # centre smoothly from wherever the trunk is heading
                t = self.sim.time
                pos, vel, acc = self._body_state(t)
                p = self.params
                T = _move_time(math.hypot(centre[0] - pos[0], centre[1] - pos[1]), p.shift_accel, p.shift_speed, 0.3)
                self._seg_xy = _MinJerk(t, T, pos[:2], vel[:2], acc[:2], self._shift_to[:2])
                self._seg_z = _MinJerk(t, T, pos[2:], vel[2:], acc[2:], self._shift_to[2:])
            self.phase = _DONE
            self._t0 = self.sim.time

    def joint_targets(self) -> np.ndarray:
        """Joint targets (12,) for the commanded trunk pose and foot positions (a buffer the
        controller reuses: copy it to keep it)."""
        # One kernel call (``_kernels.joint_targets_fb``; ``_joint_targets_reference`` is the
        # same in Python): the trunk feedback pushes the trunk back towards its command against
        # servo compliance, in FEEDBACK_STEP steps so that a still trunk keeps the cache; with
        # trunk and stance unchanged since the last tick only the swing leg is solved. Otherwise
        # all four legs are; a leg out of reach keeps its previous angles in the buffer (the
        # swing foot in the air is first pulled towards its home point).
        x, y, z, pitch, yaw = self.body
        p = self.params
        sw = self.swing_pos
        self.events.ik_failures += self._k_targets_fb(
            x, y, z, pitch, yaw, p.trunk_feedback, p.max_feedback, FEEDBACK_STEP, self._qpos, self._last_key,
            self._stance_version, self.feet, self.swing_leg, self.swing_leg >= 0 and self.phase != _SHIFT,
            sw[0], sw[1], sw[2], self._q, self._q_tmp, p.pre_lift_reach)
        return self._q

    def _fed_back_xy(self) -> tuple[float, float]:
        """The commanded trunk's (x, y) with the trunk feedback added, as ``joint_targets`` solves
        the legs for it (``_kernels.joint_targets_fb``'s correction, in Python)."""
        x, y = self.body[0], self.body[1]
        k = self.params.trunk_feedback
        if k > 0.0:
            qpos = self._qpos
            lim = self.params.max_feedback
            x += round(max(-lim, min(lim, k * (x - qpos[0]))) / FEEDBACK_STEP) * FEEDBACK_STEP
            y += round(max(-lim, min(lim, k * (y - qpos[1]))) / FEEDBACK_STEP) * FEEDBACK_STEP
        return x, y

    def _joint_targets_reference(self, last_key: Optional[tuple]) -> tuple[np.ndarray, int, tuple]:
        """``joint_targets`` in Python, from the cache key ``last_key`` (None: none) and on a copy
        of the targets: (targets, IK failures, new key); nothing of the controller changes."""
        x, y = self._fed_back_xy()
        z, pitch, yaw = self.body[2:]
        swinging = self.swing_leg >= 0 and self.phase != _SHIFT
        key = (x, y, z, pitch, yaw, self._stance_version, self.swing_leg)
        only_swing = swinging and key == last_key
        if not only_swing:
            last_key = key
        sw = self.swing_pos
        q = self._q.copy()
        fails = self._k_targets(x, y, z, pitch, yaw, self.feet, self.swing_leg, swinging, sw[0], sw[1], sw[2],
                                only_swing, q, np.empty(6), self.params.pre_lift_reach)
        return q, fails, last_key

    def act(self) -> None:
        """Update the gait phase and write the joint targets for the next control period, without
        stepping the physics: the caller advances ``params.control_decimation`` physics steps (or
        an env's ``frame_skip`` of the same length) and then calls ``check_events``. A touchdown
        goes straight on into the next queued footstep at the touchdown's instant, so one
        ``act()`` and one control period of physics per period give ``tick()``'s motion exactly."""
        while self._act_once():
            pass

    def tick(self) -> None:
        """One control tick: ``act()``'s phase update and joint targets, then the physics
        (``params.control_decimation`` steps) and ``check_events``; none of the physics in the
        overlapped gait's tick that ends with a touchdown, so that the next footstep starts at the
        touchdown's instant."""
        if self._act_once():
            return
        mujoco.mj_step(self._model, self._data, self.params.control_decimation)
        self.check_events()

    def _act_once(self) -> bool:
        """Phase update and joint targets of one tick; True if a touchdown ended it before any
        joint target was written (the tick's physics is then skipped).

        The overlapped gait's tick runs in one kernel call (``_kernels.overlap_act``: the trunk's
        segments, the phase's per-tick tests, the joint targets); the phase changes it reports
        (lift-off, touchdown, search) are made here in Python, as ``_act_once_reference`` (the
        whole tick in Python, which the slow gait runs) makes them."""
        if self.sim.data is not self._data:
            self._bind(self.sim.data)
        p = self.params
        if not (p.overlap and self.fast_tick):
            return self._act_once_reference()
        if p is not self._params_for:
            self._set_params()
        x, y, z, pitch, yaw = self.body
        t = self._data.time
        phase = int(self.phase)
        code, fails, flags = self._k_act(t, phase, self._t0, self._lift_at, self.swing_leg, self._stance_version,
                                         x, y, z, pitch, yaw, self._st, self._kidx, self._sensordata, self._geom_xpos,
                                         self._subtree_com, self.feet, self._qpos, self._ctrl)
        if flags & 1:
            self.body = self._act_out[:5].tolist()
        if phase == _STEP or phase == _SEARCH:
            self.swing_pos = self._act_out[5:].tolist()
        if code == _ACT_DONE:
            self._moved = flags & 2 != 0
            if fails:
                self.events.ik_failures += fails
            return False
        if code == _ACT_TOUCHDOWN or code == _ACT_MISSED:
            if code == _ACT_MISSED:
                self.events.missed_touchdowns += 1
            self._touchdown()
            return True  # the next footstep starts at this instant (see _act_once_reference)
        if code == _ACT_PYTHON:
            return self._act_once_reference()
        if code == _ACT_LIFT:
            self._begin_step_swing()
        else:  # _ACT_SEARCH
            self._search_from_step(t)
        self._moved = True
        self._ctrl[:] = self.joint_targets()
        return False

    def _set_params(self) -> None:
        """The parameters the tick kernels read from ``_st``'s PRM slots (``overlap_act``'s, and
        ``tick_events``'s hanging-feet step's) and the height map that step lowers feet over, for
        the current params and board."""
        prm, k, p = self._st, self._k, self.params
        prm[k.PRM_DT] = self._dt
        prm[k.PRM_TOUCH] = p.touch_force
        prm[k.PRM_LIFT_MARGIN] = LIFT_CHECK * p.swing_margin
        prm[k.PRM_SEARCH_SPEED] = p.search_speed
        prm[k.PRM_SEARCH_DEPTH] = p.search_depth
        prm[k.PRM_GAIN] = p.trunk_feedback
        prm[k.PRM_LIM] = p.max_feedback
        prm[k.PRM_STEP] = FEEDBACK_STEP
        prm[k.PRM_LIFT_LOAD] = LIFT_LOAD
        prm[k.PRM_LOAD_DECAY] = LOAD_DECAY
        prm[k.PRM_LIFT_TIMEOUT] = LIFT_TIMEOUT
        prm[k.PRM_PRE_LIFT] = 1.0 if p.pre_lift_reach else 0.0
        block, res, width = _vertex_max(self.sim.board)
        self._block = block
        prm[k.PRM_KEEP_DOWN] = 1.0 if p.keep_feet_down and not self.fallen else 0.0
        prm[k.PRM_RES], prm[k.PRM_WIDTH], prm[k.PRM_FOOT_R], prm[k.PRM_PRELOAD] = res, width, K.FOOT_RADIUS, p.preload
        prm[k.PRM_HANG], prm[k.PRM_REGROUND_DEPTH] = REGROUND_HANG, REGROUND_DEPTH
        prm[k.PRM_REGROUND_STEP] = p.reground_speed * self._dt
        self._params_for, self._block_board = p, self.sim.board

    def _act_once_reference(self) -> bool:
        """``_act_once`` in Python (the slow gait's tick, and the overlapped gait's kernel's
        reference)."""
        sim = self.sim
        if sim.data is not self._data:
            self._bind(sim.data)
        t = self._data.time
        if self.params.overlap:
            seg_xy, seg_z = self._seg_xy, self._seg_z
            moving = seg_xy is not None and (t < seg_xy.t1 + self._dt or t < seg_z.t1 + self._dt)
            if moving:
                self.body = self._seg_xy.position(t) + self._seg_z.position(t)
            if self.phase != _DONE:
                done = self.footsteps_done
                self._update_phase(t)
                if self.footsteps_done != done:
                    # A touchdown ends the tick before any physics: the next footstep, queued or
                    # pushed only now (as hal/LittleDogCrossing-v0 does), starts at this instant,
                    # so feeding a plan one footstep at a time gives the same motion.
                    return True
            self._moved = moving or (self.phase == _STEP or self.phase == _SEARCH)
        elif self.phase == _DONE:
            el = t - self._t0
            if hasattr(self, "_shift_to"):
                u = _smooth(el / max(self.params.min_shift_time, 0.3))
                self.body = [f + u * (t - f) for f, t in zip(self._shift_from, self._shift_to)]
        else:
            self._moved = self.phase != _SHIFT  # swing phases move the foot every tick
            self._update_phase(t)
        if self._moved or self.phase == _DONE:
            self._ctrl[:] = self.joint_targets()  # else: settling, the targets are unchanged
        return False

    # --- bookkeeping ---------------------------------------------------------------------------
    def _bind(self, data) -> None:
        """Views of the MjData buffers read or written every tick (rebound if the simulator
        made a new MjData, e.g. for a board of another grid shape)."""
        self._data, self._model = data, self.sim.model
        self._ctrl, self._qpos, self._xmat = data.ctrl, data.qpos, data.xmat
        self._geom_xpos, self._sensordata = data.geom_xpos, data.sensordata
        self._subtree_com = data.subtree_com
        idx = self.sim.idx
        self._touch_adr = idx.touch_adr
        # the tick kernels' indices (_kernels.KIDX_*): touch sensor addresses, foot geoms, trunk body, trunk touch sensor
        self._kidx = np.array([*idx.touch_adr.tolist(), *idx.foot_geoms.tolist(), int(idx.trunk_body),
                               int(idx.trunk_touch_adr)], dtype=np.int64)

    def check_events(self) -> None:
        """Slip and fall bookkeeping after the physics of a control period (``tick`` calls it;
        a caller that steps the physics itself after ``act`` calls it once per period)."""
        if self.params is not self._params_for or self.sim.board is not self._block_board:
            self._set_params()
        # one kernel call: the slip and fall tests, and with keep_feet_down the hanging stance feet
        slips, maybe_fallen, lowered = self._k_events(self._st, self._kidx, self._geom_xpos, self._qpos, self._xmat,
                                                      self._sensordata, self.swing_leg, math.cos(self.fall_tilt),
                                                      self._block, self.feet)
        if slips:
            self.events.slips += slips
        if lowered:
            self._stance_version += 1  # the joint-target cache keys on it
        if maybe_fallen and not self.fallen:
            reason = fall_reason(self.sim, self.fall_tilt)
            if reason:
                self.fallen = True
                self.events.falls += 1
                self.events.fall_reason = reason
                self._st[self._k.PRM_KEEP_DOWN] = 0.0  # nothing to keep down after a fall

    def _lower_hanging_feet_reference(self) -> int:
        """The ``keep_feet_down`` step of ``check_events`` in Python (``_kernels.lower_hanging_feet``'s
        reference): lower the target of each stance foot hanging over REGROUND_HANG above the
        height map with no load, by ``reground_speed`` per control period, to REGROUND_DEPTH below
        the ground at most; the number of targets moved."""
        d, idx, p = self.sim.data, self.sim.idx, self.params
        meas, touch = d.geom_xpos[idx.foot_geoms], d.sensordata[idx.touch_adr]
        n = 0
        for leg in range(4):
            if leg == self.swing_leg or not (math.isfinite(meas[leg, 0]) and math.isfinite(meas[leg, 1])):
                continue
            ground = float(_ground(self.sim.board, meas[leg, 0], meas[leg, 1])) + K.FOOT_RADIUS
            if meas[leg, 2] - ground > REGROUND_HANG and touch[leg] <= 0.0:
                floor = ground - p.preload - REGROUND_DEPTH
                if self.feet[leg, 2] > floor:
                    self.feet[leg, 2] = max(floor, self.feet[leg, 2] - p.reground_speed * self._dt)
                    n += 1
        return n


def fall_reason(sim: LittleDogSim, fall_tilt: float = FALL_TILT) -> str:
    """Why the robot counts as fallen now ("" if it has not): NaN, tilt beyond ``fall_tilt``
    rad, collapsed legs, trunk contact.

    Trunk-terrain contact (a touch sensor around the trunk box) covers a trunk resting on an
    obstacle; the height test covers legs folding under the trunk.
    """
    d = sim.data
    x, y, z = d.qpos[:3].tolist()
    if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(z)):
        return "non-finite state"
    if d.xmat[sim.idx.trunk_body, 8] < (_COS_FALL_TILT if fall_tilt == FALL_TILT else math.cos(fall_tilt)):
        return f"tilt > {fall_tilt} rad"
    feet_z = d.geom_xpos[sim.idx.foot_geoms, 2]
    if z - (feet_z[0] + feet_z[1] + feet_z[2] + feet_z[3]) / 4.0 < MIN_BODY_CLEARANCE:
        return f"trunk centre less than {MIN_BODY_CLEARANCE} m above the feet (collapsed)"
    if d.sensordata[sim.idx.trunk_touch_adr] > 0.0:
        return "trunk touches the terrain"
    return ""


_COS_FALL_TILT = math.cos(FALL_TILT)


def nominal_footsteps(
    board: BoardLike,
    *,
    y: float = 0.0,
    stride: float = 0.1,
    start_x: Optional[float] = None,
    goal_x: Optional[float] = None,
    overshoot: float = 0.05,
) -> list[Footstep]:
    """A straight crawl along y = const: each cycle moves all four feet ``stride`` forward.

    Footholds are the home positions of a trunk advancing by ``stride`` per cycle, in
    ``kinematics.CRAWL_ORDER``, until the trunk is ``overshoot`` past the goal line; z is read
    off the board. The flat-ground gait of the tests and the Joints env's reference.
    """
    if not 0.0 < stride <= 0.14:
        raise ValueError(f"stride must be in (0, 0.14] m, got {stride}")
    x0 = float(board.start_x if start_x is None else start_x)
    x1 = float(board.goal_x if goal_x is None else goal_x) + overshoot
    steps = []
    n_cycles = int(math.ceil((x1 - x0) / stride))
    for i in range(1, n_cycles + 1):
        feet = K.home_foot_world(K.BodyPose(x0 + i * stride, y, 0.0))
        for leg in K.CRAWL_ORDER:
            fx, fy = float(feet[leg, 0]), float(feet[leg, 1])
            steps.append(Footstep(int(leg), fx, fy, float(K.terrain_height(board, fx, fy))))
    return steps
