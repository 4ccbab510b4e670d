"""Static crawl-gait controller that executes footstep plans on the simulated LittleDog.

The joint level of the paper's hierarchy (Section 4.2.1; the gait itself follows Kolter, Rodgers
and Ng, ICRA 2008): for each planned footstep (leg, x, y, z) the controller (1) shifts the trunk
to a point inside the support triangle of the three stance feet (margin up to 4 cm) from which
every stance foot and the swing target are within reach - a small grid search over trunk xy and
height near the plan's trunk pose, ``choose_body_xy``, with the trunk raised so that the swing
foot (which stays below the trunk box and short of the fully folded knee) clears the terrain
under its path - (2) lifts the swing foot and carries it at a height that clears the highest
terrain under its path, (3) lowers it over the target and
keeps descending slowly until the touch sensor reports contact, and then takes the next footstep.
Joint targets come from the analytic IK of ``hal_envs.quadruped.kinematics`` for the commanded
trunk pose (height above the mean foot but within reach of the lowest, half the front-to-hind
slope as pitch, fixed heading); the planners' feasibility mask (``footstep.stance_feasibility``)
models exactly this trunk.
Plans are plain sequences of ``(leg, x, y, z)`` with ``z`` the terrain height at the foothold, or
a planner's ``CrossingPlan`` (its trunk poses are then used as references), so any planner can
drive it. Falls and slips are detected here because they are the ground truth of a plan's
quality; ``rollout.run_plan`` runs a whole plan and reports a ``CrossingResult``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum
from typing import Iterable, Optional, Sequence

import mujoco
import numpy as np

from hal_envs.quadruped import kinematics as K
from hal_envs.quadruped import robot as R
from hal_envs.quadruped.robot import GAIT, GaitParams

from .model import BoardLike, LittleDogSim

__all__ = [
    "choose_body_xy",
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


def _smooth(u: float) -> float:
    u = min(max(u, 0.0), 1.0)
    return u * u * (3.0 - 2.0 * u)


def _support_point(tri: np.ndarray, p0: np.ndarray, margin: float) -> np.ndarray:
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


MIN_SAFE_MARGIN = R.ADJUST_MARGIN  # m: a trunk closer than this to a support edge triggers foothold adjustment
TRUNK_CLEARANCE = GAIT.lowered_clearance  # m from trunk centre to the highest terrain under the trunk box when lowered
TRUNK_RAISE_CLEARANCE = R.TRUNK.half_height + 0.035  # m: below this the trunk is raised (if the feet reach) to pass over obstacles
TRUNK_HALF_LENGTH = R.TRUNK.half_length  # m, for the extra drop of the trunk's ends when it pitches
_TRUNK_SAMPLES = np.array([[x, y] for x in np.linspace(-R.TRUNK.half_length, R.TRUNK.half_length, 6)
                           for y in (-R.TRUNK.half_width, 0.0, R.TRUNK.half_width)])


def _trunk_ground(board: BoardLike, xy: np.ndarray, yaw: float) -> float:
    """Highest terrain under the trunk box centred at ``xy`` (2,) or at any of ``xy`` (k, 2)."""
    c, s_ = math.cos(yaw), math.sin(yaw)
    centres = np.atleast_2d(np.asarray(xy, dtype=float))
    pts = (_TRUNK_SAMPLES @ np.array([[c, s_], [-s_, c]]))[None] + centres[:, None]
    return float(np.max(K.terrain_height(board, pts[..., 0].ravel(), pts[..., 1].ravel())))


def _edge_margins(tri: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Signed distance (N,) of points to the nearest edge of triangle ``tri`` (positive inside)."""
    out = np.full(len(pts), np.inf)
    for p, q, r in ((tri[0], tri[1], tri[2]), (tri[1], tri[2], tri[0]), (tri[2], tri[0], tri[1])):
        e = q - p
        n = np.array([-e[1], e[0]]) / max(float(np.linalg.norm(e)), 1e-12)
        if np.dot(r - p, n) < 0:
            n = -n
        out = np.minimum(out, (pts - p) @ n)
    return out


_GRID = np.arange(-PLACEMENT_RADIUS, PLACEMENT_RADIUS + 1e-9, PLACEMENT_SPACING)
_PLACEMENT_OFFSETS = np.stack(np.meshgrid(_GRID, _GRID, indexing="ij"), axis=-1).reshape(-1, 2)


def choose_body_xy(tri: np.ndarray, p0: np.ndarray, feet: np.ndarray, z: float, pitch: float, yaw: float,
                   margin: float) -> tuple[np.ndarray, bool]:
    """Trunk xy for a swing: inside the support triangle ``tri`` (3, 2) by up to ``margin`` and
    with every foot of ``feet`` (k, 4) rows (leg, x, y, z centre) reachable, nearest ``p0``.

    Grid search around ``p0`` and the triangle's incentre; returns (xy, feasible). When no grid
    point keeps all feet in reach, falls back to ``_support_point`` and reports False.
    """
    inc = _support_point(tri, tri.mean(axis=0), 1e9)
    pts = np.concatenate([p0 + _PLACEMENT_OFFSETS, inc + _PLACEMENT_OFFSETS])
    ok = np.ones(len(pts), dtype=bool)
    cy, sy, cp, sp = math.cos(yaw), math.sin(yaw), math.cos(pitch), math.sin(pitch)
    for leg, fx, fy, fz in feet.tolist():
        dx, dy, dz = fx - pts[:, 0], fy - pts[:, 1], fz - z
        bx = cy * dx + sy * dy
        fb = np.stack([cp * bx - sp * dz, -sy * dx + cy * dy, sp * bx + cp * dz], axis=1)
        ok &= K.is_reachable(int(leg), fb, reach_margin=0.003, joint_margin=0.02)
    if not ok.any():
        return _support_point(tri, p0, margin), False
    pts = pts[ok]
    m = np.minimum(_edge_margins(tri, pts), margin)
    d = np.linalg.norm(pts - p0, axis=1)
    best = int(np.argmax(m - 1e-3 * d))
    return pts[best], True


def _max_terrain_along(board: BoardLike, p0: np.ndarray, p1: np.ndarray) -> float:
    """Highest terrain within a foot radius of the straight line p0 -> p1 (xy)."""
    n = max(2, int(np.linalg.norm(p1[:2] - p0[:2]) / 0.005) + 2)
    t = np.linspace(0.0, 1.0, n)
    xy = p0[:2] + t[:, None] * (p1[:2] - p0[:2])
    r = K.FOOT_RADIUS + 0.005
    xs = np.concatenate([xy[:, 0] + dx for dx in (-r, 0.0, r)] * 3)
    ys = np.concatenate([xy[:, 1] + dy for dy in (-r, 0.0, r) for _ in range(3)])
    return float(np.max(K.terrain_height(board, xs, ys)))


# The swing foot's highest body-frame z: under the trunk box it stays -max_leg_lift below the
# trunk centre; beyond the trunk's ends up to OUTSIDE_LIFT; and never closer to the hip-pitch
# joint than FOLD_REACH (the knee folds at most KNEE_RANGE), where the IK would fail and the
# fallback would drag the foot down into the obstacle it is clearing.
OUTSIDE_LIFT = -0.02  # m
FOLD_REACH = 0.058  # m: fully folded leg (0.054 m) plus a margin
_TRUNK_END = R.TRUNK.half_length + K.FOOT_RADIUS + 0.005  # m: |x| beyond which a foot is clear of the trunk box
_HIP_X = K.HIP_POSITIONS[:, 0].tolist()
_HIP_Y = K.HIP_POSITIONS[:, 1].tolist()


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
    fall_reason: str = ""


class CrawlController:
    """Executes a footstep plan on a ``LittleDogSim``, one control tick per ``tick()``.

    Feed footsteps with ``push`` (or the constructor); ``tick`` writes joint targets, advances
    the physics ``params.control_decimation`` steps and updates the fall/slip bookkeeping.
    ``footsteps_done`` counts completed touchdowns.
    """

    def __init__(self, sim: LittleDogSim, footsteps: Sequence = (), params: GaitParams = GaitParams()):
        self.sim = sim
        self.params = params
        self.queue: list[Footstep] = as_footsteps(footsteps, sim.board)
        self.events = _Events()
        self.footsteps_done = 0
        self.feet = sim.foot_positions()  # stance foot-centre targets (world)
        self.feet[:, 2] -= params.preload
        self._stance_ref = self.feet[:, :2].tolist()  # touchdown xy, for slip detection
        self._slipped = [False] * 4
        self.swing_leg = -1
        self.swing_pos = [0.0, 0.0, 0.0]  # plain lists in the per-tick path: numpy is slower for 3 numbers
        pos = sim.body_position()
        self.body = [float(pos[0]), float(pos[1]), float(pos[2]), 0.0, float(sim.body_rpy()[2])]  # x, y, z, pitch, yaw
        self._yaw0 = self.body[4]
        self._moved = True
        self._stance_version = 0  # bumped whenever self.feet changes (joint-target cache key)
        self._last_key = None
        self.phase = Phase.DONE
        self._t0 = 0.0
        self._last_q = sim.data.ctrl.tolist()
        self._dt = sim.model.opt.timestep * params.control_decimation
        self.fallen = False
        if self.queue:
            self._begin_step()

    # --- plan handling -------------------------------------------------------------------------
    def push(self, steps: Iterable) -> None:
        """Append footsteps to the plan (starts executing if the controller was idle)."""
        self.queue.extend(as_footsteps(steps, self.sim.board))
        if self.phase == Phase.DONE and self.queue:
            self._begin_step()

    @property
    def idle(self) -> bool:
        return self.phase == Phase.DONE and not self.queue

    def _pose_for(self, feet: np.ndarray) -> np.ndarray:
        """Commanded trunk height, pitch and yaw for foot centres (4, 3): the gait model robot.GAIT."""
        if self.params.heading_from_feet:
            heading = feet[:2, :2].mean(axis=0) - feet[2:, :2].mean(axis=0)
            yaw = math.atan2(heading[1], heading[0])
        else:
            yaw = self._yaw0
        return np.array([float(GAIT.trunk_height(feet[:, 2])), float(GAIT.trunk_pitch(feet)), yaw])

    def _begin_step(self) -> None:
        p = self.params
        step = self.queue.pop(0)
        if p.resync_stance:  # stance feet that crept since touchdown: stop the legs fighting them
            meas = self.sim.data.geom_xpos[self.sim.idx.foot_geoms]
            self.feet[:, :2] = meas[:, :2]
            self.feet[:, 2] = meas[:, 2] - p.preload
        self._stance_version += 1
        self.swing_leg = step.leg
        self.target = np.array([step.x, step.y, step.z + K.FOOT_RADIUS])
        stance = [l for l in range(4) if l != step.leg]
        tri = self.feet[stance, :2]
        if p.use_com:  # balance the whole robot's centre of mass, not the trunk centre
            d = self.sim.data
            tri = tri - (d.subtree_com[self.sim.idx.trunk_body, :2] - d.qpos[:2])
        after = self.feet.copy()
        after[step.leg] = self.target
        if math.isfinite(step.body_x) and math.isfinite(step.body_y):
            p0 = np.array([step.body_x, step.body_y])
        else:
            p0 = after[:, :2].mean(axis=0)
        z0, pitch, yaw = self._pose_for(after)
        check = np.array([[l, *self.feet[l]] for l in range(4) if l != step.leg] + [[step.leg, *self.target]])
        # The swing foot may rise at most -max_leg_lift below the trunk: to carry it over an
        # obstacle on its path the trunk goes up (as far as the feet reach).
        sw_ground = _max_terrain_along(self.sim.board, self.feet[step.leg], self.target) + K.FOOT_RADIUS
        z_need = max(self.feet[step.leg, 2], self.target[2], sw_ground + GAIT.min_swing_clearance) - GAIT.max_leg_lift
        z_want = max(self.feet[step.leg, 2], self.target[2], sw_ground + p.swing_clearance) - GAIT.max_leg_lift
        if z_want > z0:
            lo = max(z0, z_need)
            levels = [z_want, 0.5 * (z_want + lo), lo] + [z0 + dz for dz in BODY_HEIGHT_OFFSETS if z0 + dz > z_want]
        else:
            levels = [z0 + dz for dz in BODY_HEIGHT_OFFSETS if z0 + dz >= z_need] or [z0]
        best = None
        for zl in levels:  # a lower trunk reaches further (uneven feet, wide stances)
            xy_dz, ok = choose_body_xy(tri, p0, check, zl, pitch, yaw, p.stability_margin)
            if zl < z0 and zl - _trunk_ground(self.sim.board, xy_dz, yaw) < TRUNK_CLEARANCE:
                continue  # lowering would put the trunk onto the obstacle under it
            score = min(float(_edge_margins(tri, xy_dz[None])[0]), p.stability_margin) if ok else -np.inf
            if best is None or score > best[0] + 1e-4:
                best = (score, xy_dz, zl, ok)
            if ok and score >= p.stability_margin - 1e-4:
                break
        if best is None:
            xy_dz, ok = choose_body_xy(tri, p0, check, z0, pitch, yaw, p.stability_margin)
            best = (min(float(_edge_margins(tri, xy_dz[None])[0]), p.stability_margin) if ok else -np.inf, xy_dz, z0, ok)
        score, xy, z, feasible = best
        if p.adjust_footholds and score < MIN_SAFE_MARGIN:
            # The planned foothold leaves no statically stable trunk position within reach: keep
            # the stance stable and pull the foothold towards the leg's home point until it
            # is reachable from there (counted in ``events.adjusted_footholds``).
            stance_check = check[:3]
            xy2, ok2 = choose_body_xy(tri, p0, stance_check, z0, pitch, yaw, p.stability_margin)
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
        ground = _trunk_ground(board, np.stack([np.asarray(self.body[:2]), mid, xy]), yaw)
        ground += TRUNK_HALF_LENGTH * abs(math.sin(pitch))
        if z - ground < TRUNK_RAISE_CLEARANCE:
            z_up = ground + TRUNK_RAISE_CLEARANCE
            xy_up, ok_up = choose_body_xy(tri, xy, check, z_up, pitch, yaw, p.stability_margin)
            if ok_up:
                xy, z = xy_up, z_up
        if not feasible:
            self.events.unreachable_steps += 1
        self._shift_from = self.body.copy()
        self._shift_to = [float(xy[0]), float(xy[1]), float(z), float(pitch), float(yaw)]
        dist = math.hypot(self._shift_to[0] - self._shift_from[0], self._shift_to[1] - self._shift_from[1])
        self._shift_time = max(p.min_shift_time, dist / p.shift_speed)
        self.phase = Phase.SHIFT
        self._t0 = self.sim.time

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
        ground = _max_terrain_along(self.sim.board, start, self.target)
        top = max(start[2], self.target[2], ground + K.FOOT_RADIUS) + p.swing_clearance
        self._swing_start, self._swing_top = start.tolist(), float(top)
        self._goal = self.target.tolist()
        self.swing_pos = start.tolist()
        self.phase = Phase.LIFT
        self._t0 = self.sim.time

    # --- the control law -----------------------------------------------------------------------
    def _update_phase(self, t: float) -> None:
        p = self.params
        el = t - self._t0
        if self.phase == Phase.SHIFT:
            if el < self._shift_time + self._dt:
                u = _smooth(el / self._shift_time)
                self.body = [f + u * (t - f) for f, t in zip(self._shift_from, self._shift_to)]
                self._moved = True
            if el >= self._shift_time + p.settle_time:
                self._begin_swing()
        elif self.phase == Phase.LIFT:
            s, top = self._swing_start, self._swing_top
            dur = max((top - s[2]) / p.lift_speed, self._dt)
            self.swing_pos = [s[0], s[1], s[2] + _smooth(el / dur) * (top - s[2])]
            if el >= dur:
                self.phase, self._t0 = Phase.SWING, t
        elif self.phase == Phase.SWING:
            s, top, g = self._swing_start, self._swing_top, self._goal
            dur = max(math.hypot(g[0] - s[0], g[1] - s[1]) / p.swing_speed, self._dt)
            u = _smooth(el / dur)
            self.swing_pos = [s[0] + u * (g[0] - s[0]), s[1] + u * (g[1] - s[1]), top]
            if el >= dur:
                self.phase, self._t0 = Phase.LOWER, t
        elif self.phase == Phase.LOWER:
            g, top = self._goal, self._swing_top
            dur = max((top - g[2]) / p.lift_speed, self._dt)
            self.swing_pos = [g[0], g[1], top + _smooth(el / dur) * (g[2] + 0.005 - top)]
            if self._touching():
                self._touchdown()
            elif el >= dur:
                self.phase, self._t0 = Phase.SEARCH, t
        elif self.phase == Phase.SEARCH:
            g = self._goal
            depth = min(el * p.search_speed, p.search_depth + 0.005)
            self.swing_pos = [g[0], g[1], g[2] + 0.005 - depth]
            if self._touching():
                self._touchdown()
            elif depth >= p.search_depth + 0.005:
                self.events.missed_touchdowns += 1
                self._touchdown()

    def _touching(self) -> bool:
        return self.sim.data.sensordata[self.sim.idx.touch_adr[self.swing_leg]] > self.params.touch_force

    def _touchdown(self) -> None:
        leg = self.swing_leg
        foot = self.sim.data.geom_xpos[self.sim.idx.foot_geoms[leg]].copy()
        foot[2] -= self.params.preload
        self.feet[leg] = foot
        self._stance_version += 1
        self._stance_ref[leg] = foot[:2].tolist()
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
            self.phase = Phase.DONE
            self._t0 = self.sim.time

    def joint_targets(self) -> list:
        """Joint targets (12 floats) for the commanded trunk pose and foot positions."""
        x, y, z, pitch, yaw = self.body
        k = self.params.trunk_feedback
        if k > 0.0:  # push the trunk back towards its command against servo compliance
            ax, ay = self.sim.data.qpos[0], self.sim.data.qpos[1]
            lim = self.params.max_feedback
            x += max(-lim, min(lim, k * (x - ax)))
            y += max(-lim, min(lim, k * (y - ay)))
        swinging = self.swing_leg >= 0 and self.phase != Phase.SHIFT
        key = (x, y, z, pitch, yaw, self._stance_version, self.swing_leg)
        # world -> body: R^T (p - c) with R = Rz(yaw) Ry(pitch), scalar for speed
        cy, sy, cp, sp = math.cos(yaw), math.sin(yaw), math.cos(pitch), math.sin(pitch)

        def to_body(fx, fy, fz):
            dx, dy, dz = fx - x, fy - y, fz - z
            bx = cy * dx + sy * dy
            return [cp * bx - sp * dz, -sy * dx + cy * dy, sp * bx + cp * dz]

        last = self._last_q
        if swinging and key == self._last_key:
            # trunk and stance unchanged since the last tick: only the swing leg moves
            leg = self.swing_leg
            fb_sw = to_body(*self.swing_pos)
            fb_sw[2] = min(fb_sw[2], _lift_limit(leg, fb_sw[0], fb_sw[1], GAIT.max_leg_lift))
            sol = K.ik_leg_fast(leg, *fb_sw)
            if sol is None:
                self.events.ik_failures += 1
                sol = _reachable_towards_home(leg, fb_sw)
            q = list(last)
            if sol is not None:
                q[3 * leg : 3 * leg + 3] = sol
            self._last_q = q
            return q
        self._last_key = key
        feet = self.feet.tolist()
        if swinging:
            feet[self.swing_leg] = list(self.swing_pos)
        fb = [to_body(*f) for f in feet]
        if self.swing_leg >= 0:
            sw = fb[self.swing_leg]
            if swinging:
                sw[2] = min(sw[2], _lift_limit(self.swing_leg, sw[0], sw[1], GAIT.max_leg_lift))
        q = K.ik_legs_fast(fb)
        for leg in range(4):
            if q[3 * leg] != q[3 * leg]:  # NaN: out of reach
                self.events.ik_failures += 1
                # a swing foot in the air is pulled towards its home point; a foot on the ground
                # (stance, or the swing foot while the trunk shifts) holds its angles
                sol = _reachable_towards_home(leg, fb[leg]) if leg == self.swing_leg and swinging else None
                q[3 * leg : 3 * leg + 3] = sol if sol is not None else last[3 * leg : 3 * leg + 3]
        self._last_q = q
        return q

    def tick(self) -> None:
        """One control tick: update the gait phase, write joint targets, step the physics."""
        sim = self.sim
        t = sim.time
        if self.phase == Phase.DONE:
            el = t - self._t0
            if hasattr(self, "_shift_to"):
                u = _smooth(el / max(self.params.min_shift_time, 0.3))
                self.body = [f + u * (t - f) for f, t in zip(self._shift_from, self._shift_to)]
        else:
            self._moved = self.phase != Phase.SHIFT  # swing phases move the foot every tick
            self._update_phase(t)
        if self._moved or self.phase == Phase.DONE:
            sim.data.ctrl[:] = self.joint_targets()  # else: settling, the targets are unchanged
        m, d = sim.model, sim.data
        for _ in range(self.params.control_decimation):
            mujoco.mj_step(m, d)
        self._check_events()

    # --- bookkeeping ---------------------------------------------------------------------------
    def _check_events(self) -> None:
        sim, ev = self.sim, self.events
        feet = sim.data.geom_xpos[sim.idx.foot_geoms].tolist()
        ref = self._stance_ref
        for leg in range(4):
            if leg == self.swing_leg or self._slipped[leg]:
                continue
            if math.hypot(feet[leg][0] - ref[leg][0], feet[leg][1] - ref[leg][1]) > SLIP_DISTANCE:
                ev.slips += 1
                self._slipped[leg] = True
        if not self.fallen:
            reason = fall_reason(sim)
            if reason:
                self.fallen = True
                ev.falls += 1
                ev.fall_reason = reason


def fall_reason(sim: LittleDogSim) -> str:
    """Why the robot counts as fallen now ("" if it has not): NaN, tilt, collapsed legs, trunk contact.

    Trunk-terrain contact (a touch sensor around the trunk box) covers a trunk resting on an
    obstacle; the height test covers legs folding under the trunk.
    """
    d = sim.data
    x, y, z = d.qpos[:3].tolist()
    if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(z)):
        return "non-finite state"
    if d.xmat[sim.idx.trunk_body, 8] < _COS_FALL_TILT:
        return f"tilt > {FALL_TILT} rad"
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
