"""Compiled (numba) kernels of the crawl controller's per-tick and per-footstep hot paths.

The controller ticks every 3 physics steps (12 ms); bare ``mj_step`` on LittleDog takes about
30 us a step on one core, so the issue-12 budget (controller overhead < 30% of bare physics)
leaves roughly 25 us a tick for everything the controller does - less than the Python
function calls of the scalar IK of four legs alone. These kernels are the same formulae as the
plain-Python references they replace, operation for operation (same order, no fast-math), so
the simulated crossings do not change:

* ``joint_targets``: world -> body transform of the four foot targets, the swing foot's lift
  limit, the analytic leg IK (``kinematics.ik_leg_fast``) and the swing foot's fallback
  towards its home point (``controller._reachable_towards_home``), in place on the previous
  targets, so that an unreachable stance foot holds its angles;
* ``events``: the stance feet's slip test and the fall test (``controller.fall_reason``) on
  MuJoCo's own buffers;
* ``all_reachable``: ``kinematics.is_reachable`` of every foot for many candidate trunk
  positions (the trunk placement search, once or a few times a footstep);
* ``max_ground``: ``kinematics.terrain_height``'s maximum over many points (swing paths), from
  ``ground_at``'s one-point lookup (which the hanging feet's step uses too);
* ``overlap_act`` and ``tick_events``: the overlapped gait's whole control tick (trunk
  segments, load peaks, lift-off, swing and touchdown tests, joint targets) and its slip and
  fall tests with the hanging stance feet's targets (``lower_hanging_feet``), one call each, on
  the controller's per-tick state array (``ST_*``);
* ``segment_samples``, ``lift_index``, ``swing_margins``: a trunk move's samples, zero-moment
  points and lift-off sample (per footstep), after numpy's matrix products for the margins
  (BLAS, kept in numpy: it rounds with fused multiply-adds).

``tests/test_gait.py`` checks each kernel against its reference on random inputs. numba is a
dependency of the project; the module is imported lazily by the controller, so
``import hal_envs`` does not pay for it, and compiled code is cached on disk.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from hal_envs.quadruped import kinematics as K
from hal_envs.quadruped._stance_kernel import inward_normal  # the planner's, so both measure margins alike
from hal_envs.quadruped.robot import GAIT, TRUNK

__all__ = ["joint_targets", "joint_targets_fb", "events", "check_events", "may_have_fallen", "all_reachable",
           "choose_body_xy", "inward_edges", "max_ground", "ik_leg", "overlap_act", "segment_position", "swing_at", "com_margin", "tick_events",
           "segment_samples", "lift_index", "swing_margins"]

_L1 = K.UPPER_LEG_LENGTH
_L2 = K.LOWER_LEG_LENGTH
_D0 = K.HIP_LATERAL_OFFSET
_HIP = np.ascontiguousarray(K.HIP_POSITIONS, dtype=np.float64)
_LAT = np.ascontiguousarray(K.LATERAL_SIGN, dtype=np.float64)
_KNEE = np.ascontiguousarray(K.KNEE_SIGN, dtype=np.float64)
_LIM = np.ascontiguousarray(K.JOINT_LIMITS, dtype=np.float64)
_HOME = np.ascontiguousarray(K.HOME_FOOT_POSITIONS, dtype=np.float64)
_MAX_LEG_LIFT = float(GAIT.max_leg_lift)
# controller._lift_limit's constants (kept equal there; tests compare the two)
_OUTSIDE_LIFT = -0.02
_FOLD_REACH = 0.058
_TRUNK_END = TRUNK.half_length + K.FOOT_RADIUS + 0.005
_PROJECTION_ITERATIONS = 8
_PI = math.pi
_TWO_PI = 2.0 * math.pi


@njit(cache=True, nogil=True)
def ik_leg(leg, px, py, pz, out, o):
    """``kinematics.ik_leg_fast`` writing (roll, pitch, knee) to out[o:o + 3]; False (and nothing
    written) if the body-frame point is out of reach."""
    vx = px - _HIP[leg, 0]
    vy = py - _HIP[leg, 1]
    vz = pz - _HIP[leg, 2]
    r = math.hypot(vy, vz)
    c = (vx * vx + r * r - _D0 * _D0 - _L1 * _L1 - _L2 * _L2) / (2.0 * _L1 * _L2)
    if not (r > _D0 and -1.0 <= c <= 1.0):
        return False
    q1 = math.atan2(vz, vy) + math.acos(_LAT[leg] * _D0 / r)
    q1 = (q1 + _PI) % _TWO_PI - _PI
    zp = -math.sqrt(r * r - _D0 * _D0)
    q3 = _KNEE[leg] * math.acos(c)
    q2 = math.atan2(-vx, -zp) - math.atan2(_L2 * math.sin(q3), _L1 + _L2 * math.cos(q3))
    eps = 1e-9
    if (_LIM[leg, 0, 0] - eps <= q1 <= _LIM[leg, 0, 1] + eps and _LIM[leg, 1, 0] - eps <= q2 <= _LIM[leg, 1, 1] + eps
            and _LIM[leg, 2, 0] - eps <= q3 <= _LIM[leg, 2, 1] + eps):
        out[o] = q1
        out[o + 1] = q2
        out[o + 2] = q3
        return True
    return False


@njit(cache=True, nogil=True)
def _lift_limit(leg, bx, by):
    lim = _MAX_LEG_LIFT if abs(bx) < _TRUNK_END else _OUTSIDE_LIFT
    vx = bx - _HIP[leg, 0]
    vy = by - _HIP[leg, 1]
    need = _FOLD_REACH * _FOLD_REACH - vx * vx - (vy * vy - _D0 ** 2)
    if need > 0.0:
        lim = min(lim, -math.sqrt(need))
    return lim


@njit(cache=True, nogil=True)
def _towards_home(leg, px, py, pz, out, o, tmp):
    """``controller._reachable_towards_home``: IK of the point nearest p on the segment to the
    leg's home point that is in reach, written to out[o:o + 3]; False if even home fails."""
    hx, hy, hz = _HOME[leg, 0], _HOME[leg, 1], _HOME[leg, 2]
    if not ik_leg(leg, hx, hy, hz, tmp, 0):
        return False
    lo, hi = 0.0, 1.0
    for _ in range(_PROJECTION_ITERATIONS):
        mid = 0.5 * (lo + hi)
        if ik_leg(leg, hx + mid * (px - hx), hy + mid * (py - hy), hz + mid * (pz - hz), tmp, 3):
            lo = mid
            tmp[0], tmp[1], tmp[2] = tmp[3], tmp[4], tmp[5]
        else:
            hi = mid
    out[o], out[o + 1], out[o + 2] = tmp[0], tmp[1], tmp[2]
    return True


@njit(cache=True, nogil=True)
def joint_targets(x, y, z, pitch, yaw, feet, swing_leg, swinging, sx, sy, sz, only_swing, q, tmp, pre_lift=False):
    """Joint targets for trunk pose (x, y, z, pitch, yaw) and foot-centre targets ``feet`` (4, 3)
    (world), the swing leg's foot at (sx, sy, sz) when ``swinging``; written in place into ``q``
    (12,), which holds the previous targets: a leg out of reach keeps them (a swing foot in the
    air, and with ``pre_lift`` the swing leg's foot still on the ground before lift-off, is
    pulled towards its home point first). With ``only_swing`` only the swing leg is solved
    (trunk and stance unchanged since the last call). Returns the number of IK failures.
    ``tmp``: scratch (6,)."""
    cy, sy_, cp, sp = math.cos(yaw), math.sin(yaw), math.cos(pitch), math.sin(pitch)
    fails = 0
    for leg in range(4):
        if only_swing and leg != swing_leg:
            continue
        if swinging and leg == swing_leg:
            fx, fy, fz = sx, sy, sz
        else:
            fx, fy, fz = feet[leg, 0], feet[leg, 1], feet[leg, 2]
        dx, dy, dz = fx - x, fy - y, fz - z
        bx = cy * dx + sy_ * dy
        px, py, pz = cp * bx - sp * dz, -sy_ * dx + cy * dy, sp * bx + cp * dz
        if swinging and leg == swing_leg:
            pz = min(pz, _lift_limit(leg, px, py))
        if not ik_leg(leg, px, py, pz, q, 3 * leg):
            fails += 1
            if leg == swing_leg and (swinging or pre_lift):
                _towards_home(leg, px, py, pz, q, 3 * leg, tmp)
    return fails


@njit(cache=True, nogil=True)
def check_events(geom_xpos, foot_geoms, stance_ref, slipped, swing_leg, slip_distance):
    """Slip test of the stance feet: marks ``slipped`` (4,) and returns how many newly slipped
    (a stance foot more than ``slip_distance`` from its touchdown point ``stance_ref`` (4, 2))."""
    n = 0
    for leg in range(4):
        if leg == swing_leg or slipped[leg]:
            continue
        g = foot_geoms[leg]
        if math.hypot(geom_xpos[g, 0] - stance_ref[leg, 0], geom_xpos[g, 1] - stance_ref[leg, 1]) > slip_distance:
            slipped[leg] = True
            n += 1
    return n


@njit(cache=True, nogil=True)
def ground_at(block, res, width, x, y):
    """``controller._ground`` at one point: the cell of ``_vertex_max``'s block (the highest of the
    four grid vertices around it, 0 off the board) that holds (x, y)."""
    ix = min(max(int(math.floor(x / res)) + 2, 0), block.shape[0] - 1)
    iy = min(max(int(math.floor((y + width / 2.0) / res)) + 2, 0), block.shape[1] - 1)
    return block[ix, iy]


@njit(cache=True, nogil=True)
def lower_hanging_feet(block, res, width, geom_xpos, foot_geoms, sensordata, touch_adr, swing_leg, feet, foot_radius,
                       preload, hang, step, depth):
    """``CrawlController._lower_hanging_feet_reference``: each stance foot whose centre hangs more
    than ``hang`` above the height map (``block``, as ``max_ground``'s) with no load on its touch
    sensor has its target ``feet[leg, 2]`` lowered by ``step``, to ``depth`` below the ground
    (less the preload) at most. Returns how many targets moved."""
    n = 0
    for leg in range(4):
        if leg == swing_leg:
            continue
        g = foot_geoms[leg]
        x, y = geom_xpos[g, 0], geom_xpos[g, 1]
        if not (math.isfinite(x) and math.isfinite(y)):
            continue
        ground = ground_at(block, res, width, x, y) + foot_radius
        if geom_xpos[g, 2] - ground > hang and sensordata[touch_adr[leg]] <= 0.0:
            floor = ground - preload - depth
            if feet[leg, 2] > floor:
                feet[leg, 2] = max(floor, feet[leg, 2] - step)
                n += 1
    return n


@njit(cache=True, nogil=True)
def may_have_fallen(qpos, xmat, trunk_body, geom_xpos, foot_geoms, sensordata, trunk_touch_adr, cos_tilt, min_clearance):
    """Whether any test of ``controller.fall_reason`` fires (it then says which)."""
    x, y, z = qpos[0], qpos[1], qpos[2]
    if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(z)):
        return True
    if xmat[trunk_body, 8] < cos_tilt:
        return True
    fz = (geom_xpos[foot_geoms[0], 2] + geom_xpos[foot_geoms[1], 2] + geom_xpos[foot_geoms[2], 2]
          + geom_xpos[foot_geoms[3], 2]) / 4.0
    if z - fz < min_clearance:
        return True
    return sensordata[trunk_touch_adr] > 0.0


@njit(cache=True, nogil=True)
def events(geom_xpos, foot_geoms, stance_ref, slipped, swing_leg, slip_distance, qpos, xmat, trunk_body, sensordata,
           trunk_touch_adr, cos_tilt, min_clearance):
    """``check_events`` and ``may_have_fallen`` in one call (one dispatch a tick):
    (newly slipped feet, whether a fall test fires)."""
    n = check_events(geom_xpos, foot_geoms, stance_ref, slipped, swing_leg, slip_distance)
    return n, may_have_fallen(qpos, xmat, trunk_body, geom_xpos, foot_geoms, sensordata, trunk_touch_adr, cos_tilt,
                              min_clearance)


@njit(cache=True, nogil=True)
def _reachable(feet, px0, py0, z, cy, sy_, cp, sp, lo_reach, hi_reach, joint_margin):
    """Whether every foot row (leg, x, y, z) of ``feet`` (k, 4) passes ``kinematics.is_reachable``
    for a trunk at (px0, py0, z) with yaw and pitch given by their cosines and sines."""
    for j in range(feet.shape[0]):
        leg = int(feet[j, 0])
        dx, dy, dz = feet[j, 1] - px0, feet[j, 2] - py0, feet[j, 3] - z
        bx = cy * dx + sy_ * dy
        px, py, pz = cp * bx - sp * dz, -sy_ * dx + cy * dy, sp * bx + cp * dz
        if not (math.isfinite(px) and math.isfinite(py) and math.isfinite(pz)):
            return False
        vx, vy, vz = px - _HIP[leg, 0], py - _HIP[leg, 1], pz - _HIP[leg, 2]
        r = math.hypot(vy, vz)
        if not r > _D0:
            return False
        d = _LAT[leg] * _D0
        q1 = math.atan2(vz, vy) + math.acos(min(max(d / max(r, 1e-12), -1.0), 1.0))
        q1 = (q1 + _PI) % _TWO_PI - _PI
        zp = -math.sqrt(max(r * r - _D0 ** 2, 0.0))
        dist2 = vx * vx + zp * zp
        cos_knee = (dist2 - _L1 ** 2 - _L2 ** 2) / (2.0 * _L1 * _L2)
        if not abs(cos_knee) <= 1.0:
            return False
        q3 = _KNEE[leg] * math.acos(min(max(cos_knee, -1.0), 1.0))
        q2 = math.atan2(-vx, -zp) - math.atan2(_L2 * math.sin(q3), _L1 + _L2 * math.cos(q3))
        dist = math.sqrt(dist2)
        if not (lo_reach <= dist <= hi_reach):
            return False
        # kinematics._within_limits: joint margins, none at the straight-knee stop
        lo3 = _LIM[leg, 2, 0] + joint_margin
        hi3 = _LIM[leg, 2, 1] - joint_margin
        if _KNEE[leg] > 0:
            lo3 = _LIM[leg, 2, 0] - 1e-9
        else:
            hi3 = _LIM[leg, 2, 1] + 1e-9
        if not (_LIM[leg, 0, 0] + joint_margin <= q1 <= _LIM[leg, 0, 1] - joint_margin
                and _LIM[leg, 1, 0] + joint_margin <= q2 <= _LIM[leg, 1, 1] - joint_margin
                and lo3 <= q3 <= hi3):
            return False
    return True


@njit(cache=True, nogil=True)
def all_reachable(feet, pts, zs, pitch, yaw, reach_margin, joint_margin, out):
    """``controller._all_reachable``: for each trunk position pts[i] (n, 2) at height zs[i],
    whether every foot row (leg, x, y, z) of ``feet`` (k, 4) passes ``kinematics.is_reachable``
    with these margins; written to ``out`` (n,) bool."""
    cy, sy_, cp, sp = math.cos(yaw), math.sin(yaw), math.cos(pitch), math.sin(pitch)
    lo_reach = abs(_L1 - _L2) + reach_margin
    hi_reach = _L1 + _L2 - reach_margin
    for i in range(pts.shape[0]):
        out[i] = _reachable(feet, pts[i, 0], pts[i, 1], zs[i], cy, sy_, cp, sp, lo_reach, hi_reach, joint_margin)


@njit(cache=True, nogil=True)
def choose_body_xy(tri, p0x, p0y, feet, z, pitch, yaw, margin, offsets, reach_margin, joint_margin):
    """``controller.choose_body_xy_reference`` in one call: of the grid ``offsets`` (m, 2) around
    p0 and around the triangle's incentre, the reachable point with the best score (margin in
    ``tri`` capped at ``margin``, less 1 mm per metre from p0; ties to the lower index, as the
    reference's stable sort), else the support point. Returns (x, y, feasible)."""
    mx = (tri[0, 0] + tri[1, 0] + tri[2, 0]) / 3.0  # tri.mean(axis=0), in numpy's order
    my = (tri[0, 1] + tri[1, 1] + tri[2, 1]) / 3.0
    ix, iy = support_point(tri, mx, my, 1e9)
    m = offsets.shape[0]
    pts = np.empty((2 * m, 2))
    for i in range(m):
        pts[i, 0], pts[i, 1] = p0x + offsets[i, 0], p0y + offsets[i, 1]
        pts[m + i, 0], pts[m + i, 1] = ix + offsets[i, 0], iy + offsets[i, 1]
    em = np.empty(2 * m)
    edge_margins(tri, pts, em)
    neg = np.empty(2 * m)
    for i in range(2 * m):
        dx, dy = pts[i, 0] - p0x, pts[i, 1] - p0y
        e = em[i] if (em[i] < margin or em[i] != em[i]) else margin  # np.minimum, NaN propagating
        neg[i] = -(e - 1e-3 * math.sqrt(dx * dx + dy * dy))
    order = np.argsort(neg, kind="mergesort")  # stable: the reference's argsort(-score, kind="stable")
    cy, sy_, cp, sp = math.cos(yaw), math.sin(yaw), math.cos(pitch), math.sin(pitch)
    lo_reach = abs(_L1 - _L2) + reach_margin
    hi_reach = _L1 + _L2 - reach_margin
    for k in range(2 * m):
        i = order[k]
        if _reachable(feet, pts[i, 0], pts[i, 1], z, cy, sy_, cp, sp, lo_reach, hi_reach, joint_margin):
            return pts[i, 0], pts[i, 1], True
    x, y = support_point(tri, p0x, p0y, margin)
    return x, y, False


@njit(cache=True, nogil=True)
def joint_targets_fb(x, y, z, pitch, yaw, gain, lim, step, qpos, last, version, feet, swing_leg, swinging, sx, sy, sz,
                     q, tmp, pre_lift):
    """``CrawlController.joint_targets`` in one call: the trunk feedback (the correction
    ``gain * (command - measured)``, clipped to ``lim`` and rounded to ``step``: Python's
    ``round``, half to even, as numba's), the cache test against ``last`` (7,: the previous
    call's x, y, z, pitch, yaw, stance version, swing leg; updated in place when it differs)
    and ``joint_targets``. Returns the number of IK failures."""
    if gain > 0.0:
        v = gain * (x - qpos[0])
        v = v if v < lim else lim  # max(-lim, min(lim, v)), Python's argument order
        v = v if v > -lim else -lim
        x += round(v / step) * step
        v = gain * (y - qpos[1])
        v = v if v < lim else lim
        v = v if v > -lim else -lim
        y += round(v / step) * step
    same = (x == last[0] and y == last[1] and z == last[2] and pitch == last[3] and yaw == last[4]
            and version == last[5] and swing_leg == last[6])
    only_swing = swinging and same
    if not only_swing:
        last[0], last[1], last[2], last[3], last[4], last[5], last[6] = x, y, z, pitch, yaw, version, swing_leg
    return joint_targets(x, y, z, pitch, yaw, feet, swing_leg, swinging, sx, sy, sz, only_swing, q, tmp, pre_lift)


@njit(cache=True, nogil=True)
def max_ground(block, res, width, xs, ys):
    """Maximum of ``controller._ground`` (``kinematics.terrain_height``) over the points (xs, ys)."""
    best = -np.inf
    for i in range(xs.shape[0]):
        h = ground_at(block, res, width, xs[i], ys[i])
        if h > best:
            best = h
    return best


# --- the per-footstep geometry (support triangles, terrain under the trunk and the swing) ---------
@njit(cache=True, nogil=True)
def edge_margins(tri, pts, out):
    """``controller._edge_margins``: signed distance of pts (n, 2) to the nearest edge of ``tri``
    (positive inside), written to ``out`` (n,)."""
    for k in range(pts.shape[0]):
        out[k] = np.inf
    for i in range(3):
        nx, ny = inward_normal(tri, i)
        px, py = tri[i, 0], tri[i, 1]
        for k in range(pts.shape[0]):
            d = (pts[k, 0] - px) * nx + (pts[k, 1] - py) * ny
            if d < out[k]:
                out[k] = d


@njit(cache=True, nogil=True)
def inward_edges(tri, normals, offsets):
    """``controller._inward_edges``: inward unit normals (3, 2) and offsets (3,) of the edges of
    ``tri`` (3, 2), written in place (the margin of p to edge i is p . n_i - c_i)."""
    for i in range(3):
        nx, ny = inward_normal(tri, i)
        normals[i, 0], normals[i, 1] = nx, ny
        offsets[i] = tri[i, 0] * nx + tri[i, 1] * ny


@njit(cache=True, nogil=True)
def support_point(tri, p0x, p0y, margin):
    """``controller._support_point``: the point on the segment from p0 to the triangle's incentre
    nearest p0 that keeps ``margin`` inside (the incentre if the inradius is smaller)."""
    ax, ay, bx, by, cx, cy = tri[0, 0], tri[0, 1], tri[1, 0], tri[1, 1], tri[2, 0], tri[2, 1]
    la = math.sqrt((bx - cx) ** 2 + (by - cy) ** 2)
    lb = math.sqrt((cx - ax) ** 2 + (cy - ay) ** 2)
    lc = math.sqrt((ax - bx) ** 2 + (ay - by) ** 2)
    s = max(la + lb + lc, 1e-12)
    ix, iy = (la * ax + lb * bx + lc * cx) / s, (la * ay + lb * by + lc * cy) / s
    t_need = 0.0
    for i in range(3):
        nx, ny = inward_normal(tri, i)
        px, py = tri[i, 0], tri[i, 1]
        d0 = (p0x - px) * nx + (p0y - py) * ny
        d1 = (ix - px) * nx + (iy - py) * ny
        if d0 < margin:
            t_need = max(t_need, 1.0 if d1 <= d0 else (margin - d0) / (d1 - d0))
    t = min(t_need, 1.0)
    return p0x + t * (ix - p0x), p0y + t * (iy - p0y)


@njit(cache=True, nogil=True)
def hull_margins_at_least(feet, pts, m):
    """Whether every point of pts (n, 2) is at least ``m`` inside the convex hull of the four
    foot points ``feet`` (4, 2) (``controller._hull_margins(feet, pts) >= m``, all)."""
    if pts.shape[0] == 0:
        return True
    cx = (feet[0, 0] + feet[1, 0] + feet[2, 0] + feet[3, 0]) / 4.0
    cy = (feet[0, 1] + feet[1, 1] + feet[2, 1] + feet[3, 1]) / 4.0
    ang = np.empty(4)
    for i in range(4):
        ang[i] = math.atan2(feet[i, 1] - cy, feet[i, 0] - cx)
    order = np.argsort(ang, kind="mergesort")
    for k in range(pts.shape[0]):
        best = np.inf
        for i in range(4):
            a, b, o = order[i], order[(i + 1) % 4], order[(i + 2) % 4]
            ex, ey = feet[b, 0] - feet[a, 0], feet[b, 1] - feet[a, 1]
            norm = max(math.sqrt(ex * ex + ey * ey), 1e-12)
            nx, ny = -ey / norm, ex / norm
            if (feet[o, 0] - feet[a, 0]) * nx + (feet[o, 1] - feet[a, 1]) * ny < -1e-9:
                continue  # a reflex corner: this edge is not on the hull
            d = (pts[k, 0] - feet[a, 0]) * nx + (pts[k, 1] - feet[a, 1]) * ny
            if d < best:
                best = d
        if not best >= m:
            return False
    return True


@njit(cache=True, nogil=True)
def trunk_ground(block, res, width, samples, centres, c, s):
    """``controller._trunk_ground``: highest terrain under the trunk's sample points ``samples``
    (k, 2), body frame, rotated by yaw (cos c, sin s) and placed at each of ``centres`` (n, 2)."""
    n = samples.shape[0]
    xs = np.empty(n * centres.shape[0])
    ys = np.empty(n * centres.shape[0])
    for j in range(centres.shape[0]):
        for i in range(n):
            xs[j * n + i] = samples[i, 0] * c + samples[i, 1] * -s + centres[j, 0]
            ys[j * n + i] = samples[i, 0] * s + samples[i, 1] * c + centres[j, 1]
    return max_ground(block, res, width, xs, ys)


@njit(cache=True, nogil=True)
def swing_clears(tau, sw, block, res, width, stencil, r, foot_radius, min_clearance):
    """``CrawlController._swing_clears`` at the sample times ``tau``: whether the blended swing
    ``sw`` (its rows, as ``swing_at`` reads them)'s foot sphere keeps ``min_clearance`` over the
    highest terrain within ``r`` of each point."""
    xs = np.empty(stencil.shape[0])
    ys = np.empty(stencil.shape[0])
    pos = np.empty(3)
    for k in range(tau.shape[0]):
        swing_at(sw, tau[k], pos, 0)
        for i in range(stencil.shape[0]):
            xs[i] = pos[0] + stencil[i, 0] * r
            ys[i] = pos[1] + stencil[i, 1] * r
        if not pos[2] - foot_radius - max_ground(block, res, width, xs, ys) >= min_clearance:
            return False
    return True


@njit(cache=True, nogil=True)
def max_terrain_along(block, res, width, x0, y0, x1, y1, n, stencil, r):
    """``controller._max_terrain_along``: the highest terrain within the ``stencil`` (times ``r``)
    round n evenly spaced points of the segment (x0, y0) -> (x1, y1) (``np.linspace(0, 1, n)``)."""
    xs = np.empty(stencil.shape[0])
    ys = np.empty(stencil.shape[0])
    best = -np.inf
    step = 1.0 / (n - 1)
    for k in range(n):
        t = 1.0 if k == n - 1 else k * step
        x = x0 + t * (x1 - x0)
        y = y0 + t * (y1 - y0)
        for i in range(stencil.shape[0]):
            xs[i] = x + stencil[i, 0] * r
            ys[i] = y + stencil[i, 1] * r
        h = max_ground(block, res, width, xs, ys)
        if h > best:
            best = h
    return best


# --- the overlapped gait's control tick in one call -----------------------------------------------
# Phases (``controller.Phase``) and what ``overlap_act`` asks the controller to do in Python.
_P_SHIFT, _P_STEP, _P_SEARCH, _P_DONE = 0, 6, 4, 5
ACT_DONE = 0  #: the tick's targets are written (run the physics)
ACT_LIFT = 1  #: the foot lifts now: begin the swing, then write the targets
ACT_TOUCHDOWN = 2  #: the swing foot touched down: the tick ends before any physics
ACT_SEARCH = 3  #: the swing ran its course without contact: search downwards, then write the targets
ACT_MISSED = 4  #: the search reached its depth without contact: a missed touchdown
ACT_PYTHON = 5  #: a state the kernel does not handle: nothing changed, run the Python tick
# The controller's per-tick state, one float array (``CrawlController._st``; the controller keeps
# views of its parts): offsets of the parts in it. PRM: the float parameters of ``overlap_act``
# and, from KEEP_DOWN on, of ``tick_events``'s hanging-feet step (``CrawlController._set_params``
# writes them all); OUT: its outputs (trunk pose, swing foot target); SWING:
# the blended swing (shape, start, goal); LOAD: the feet's decaying load peaks; LAST: the joint
# target cache key; Q: the joint targets; TMP: IK scratch; SEG: the trunk's minimum-jerk segments
# (xy: 2 rows, z/pitch/yaw: 3 rows, as ``segment_position`` reads them) and HAS_SEG (0: none);
# REF and SLIP: the stance feet's touchdown xy and slipped flags; SLIP_DIST and MIN_CLEAR: the
# slip and collapse thresholds.
PRM_DT, PRM_TOUCH, PRM_LIFT_MARGIN, PRM_SEARCH_SPEED, PRM_SEARCH_DEPTH, PRM_GAIN, PRM_LIM, PRM_STEP, PRM_LIFT_LOAD, \
    PRM_LOAD_DECAY, PRM_LIFT_TIMEOUT, PRM_PRE_LIFT, PRM_KEEP_DOWN, PRM_RES, PRM_WIDTH, PRM_FOOT_R, PRM_PRELOAD, \
    PRM_HANG, PRM_REGROUND_STEP, PRM_REGROUND_DEPTH, N_PRM = range(21)
ST_PRM = 0
ST_OUT = ST_PRM + N_PRM
ST_SWING = ST_OUT + 8
ST_LOAD = ST_SWING + 13
ST_LAST = ST_LOAD + 4
ST_Q = ST_LAST + 7
ST_TMP = ST_Q + 12
ST_SEG = ST_TMP + 6
ST_HAS_SEG = ST_SEG + 50
ST_REF = ST_HAS_SEG + 1
ST_SLIP = ST_REF + 8
ST_SLIP_DIST = ST_SLIP + 4
ST_MIN_CLEAR = ST_SLIP_DIST + 1
N_ST = ST_MIN_CLEAR + 1
# kidx: the MuJoCo indices the tick reads (touch sensor addresses 0-3, foot geoms 4-7, trunk body 8,
# trunk touch sensor address 9)
KIDX_TOUCH, KIDX_FOOT, KIDX_TRUNK, KIDX_TRUNK_TOUCH, N_KIDX = 0, 4, 8, 9, 10


@njit(cache=True, nogil=True)
def _pymax(a, b):
    """Python's ``max(a, b)`` for floats (the first unless the second is larger)."""
    return b if b > a else a


@njit(cache=True, nogil=True)
def _pymin(a, b):
    """Python's ``min(a, b)`` for floats (the first unless the second is smaller)."""
    return b if b < a else a


@njit(cache=True, nogil=True)
def _mj_clipped(u):
    """``controller._mj``: the minimum-jerk profile of u clipped to [0, 1]."""
    u = _pymin(_pymax(u, 0.0), 1.0)
    return u * u * u * (10.0 + u * (-15.0 + 6.0 * u))


@njit(cache=True, nogil=True)
def segment_position(seg, t, out, o):
    """``controller._MinJerk.position(t)`` of a segment's rows ``seg`` (dims, 10: t0, T, t1, p1,
    c0..c5 per dimension), written to out[o:o + dims]."""
    for d in range(seg.shape[0]):
        u = t - seg[d, 0]
        if u >= seg[d, 1]:
            out[o + d] = seg[d, 3]
        else:
            u = _pymax(u, 0.0)
            out[o + d] = seg[d, 4] + u * (seg[d, 5] + u * (seg[d, 6] + u * (seg[d, 7] + u * (seg[d, 8] + u * seg[d, 9]))))


@njit(cache=True, nogil=True)
def swing_at(sw, tau, out, o):
    """``CrawlController._swing_at(tau)`` of the blended swing ``sw`` (13,: top, aim, t_up, t_dn,
    h0, h1, T, start xyz, goal xyz), written to out[o:o + 3]."""
    top, aim, t_up, t_dn, h0, h1, T = sw[0], sw[1], sw[2], sw[3], sw[4], sw[5], sw[6]
    if tau < T - t_dn:
        z = sw[9] + (top - sw[9]) * _mj_clipped(tau / t_up)
    else:
        z = top + (aim - top) * _mj_clipped((tau - (T - t_dn)) / t_dn)
    u = _mj_clipped((tau - h0) / _pymax(h1 - h0, 1e-9))
    out[o] = sw[7] + u * (sw[10] - sw[7])
    out[o + 1] = sw[8] + u * (sw[11] - sw[8])
    out[o + 2] = z


@njit(cache=True, nogil=True)
def com_margin(geom_xpos, kidx, subtree_com, swing_leg):
    """``CrawlController._com_margin``: the measured centre of mass's margin in the measured
    support triangle of the swing (``kidx`` as ``overlap_act``'s)."""
    tri = np.empty((3, 2))
    k = 0
    for leg in range(4):
        if leg != swing_leg:
            g = kidx[KIDX_FOOT + leg]
            tri[k, 0], tri[k, 1] = geom_xpos[g, 0], geom_xpos[g, 1]
            k += 1
    pts = np.empty((1, 2))
    pts[0, 0], pts[0, 1] = subtree_com[kidx[KIDX_TRUNK], 0], subtree_com[kidx[KIDX_TRUNK], 1]
    out = np.empty(1)
    edge_margins(tri, pts, out)
    return out[0]


@njit(cache=True, nogil=True)
def overlap_act(t, phase, t0, lift_at, swing_leg, version, x, y, z, pitch, yaw, st, kidx, sensordata, geom_xpos,
                subtree_com, feet, qpos, ctrl):
    """``CrawlController._act_once`` of the overlapped gait (``_act_once_reference``, the Python
    it replaces, operation for operation) in one call: the trunk's pose on its minimum-jerk
    segments, the phase's per-tick work (SHIFT: the feet's decaying load peaks and the lift-off
    test; STEP: the blended swing's foot position and the touchdown test; SEARCH: the foot's
    way down) and ``joint_targets_fb`` into the targets and MuJoCo's ``ctrl``.

    (x, y, z, pitch, yaw) is the controller's current trunk pose; ``st`` its state (ST_*
    offsets), ``kidx`` the MuJoCo indices (KIDX_*). The new pose goes to st's OUT[0:5] while the
    trunk moves, the swing foot's target to OUT[5:8] in STEP and SEARCH. Returns (ACT_* code,
    IK failures, flags: 1 the trunk moved, 2 the controller's ``_moved``). A phase change
    (lift-off, touchdown, search, missed touchdown) returns before the targets, for the
    controller to make it in Python; ACT_PYTHON returns with nothing changed."""
    if not (phase == _P_SHIFT or phase == _P_STEP or phase == _P_SEARCH or phase == _P_DONE):
        return ACT_PYTHON, 0, 0
    if phase == _P_SHIFT and swing_leg < 0:
        return ACT_PYTHON, 0, 0
    out = st[ST_OUT:ST_OUT + 8]
    sw = st[ST_SWING:ST_SWING + 13]
    load = st[ST_LOAD:ST_LOAD + 4]
    moving = st[ST_HAS_SEG] != 0.0 and (t < st[ST_SEG + 2] + st[PRM_DT] or t < st[ST_SEG + 22] + st[PRM_DT])
    if moving:
        segment_position(st[ST_SEG:ST_SEG + 20].reshape((2, 10)), t, out, 0)
        segment_position(st[ST_SEG + 20:ST_SEG + 50].reshape((3, 10)), t, out, 2)
        x, y, z, pitch, yaw = out[0], out[1], out[2], out[3], out[4]
    flags = 1 if moving else 0
    if phase != _P_DONE:
        el = t - t0
        if phase == _P_SHIFT:
            decay = st[PRM_LOAD_DECAY]
            for leg in range(4):
                load[leg] = _pymax(decay * load[leg], sensordata[kidx[KIDX_TOUCH + leg]])
            if t >= lift_at - 1e-9:
                lift = t >= lift_at + st[PRM_LIFT_TIMEOUT]
                if not lift:  # CrawlController._ready_to_lift
                    low = np.inf
                    first = True
                    for leg in range(4):
                        if leg != swing_leg:
                            if first or load[leg] < low:  # Python's min(): the first unless a later one is smaller
                                low = load[leg]
                            first = False
                    lift = not (low < st[PRM_LIFT_LOAD]) and (
                        com_margin(geom_xpos, kidx, subtree_com, swing_leg) >= st[PRM_LIFT_MARGIN])
                if lift:
                    return ACT_LIFT, 0, flags
        elif phase == _P_STEP:
            swing_at(sw, el, out, 5)
            if el >= sw[5] and sensordata[kidx[KIDX_TOUCH + swing_leg]] > st[PRM_TOUCH]:
                return ACT_TOUCHDOWN, 0, flags
            elif el >= sw[6]:
                return ACT_SEARCH, 0, flags
        else:  # SEARCH
            full = st[PRM_SEARCH_DEPTH] + 0.005
            depth = _pymin(el * st[PRM_SEARCH_SPEED], full)
            out[5], out[6], out[7] = sw[10], sw[11], sw[12] + 0.005 - depth
            if sensordata[kidx[KIDX_TOUCH + swing_leg]] > st[PRM_TOUCH]:
                return ACT_TOUCHDOWN, 0, flags
            elif depth >= full:
                return ACT_MISSED, 0, flags
    moved = moving or phase == _P_STEP or phase == _P_SEARCH
    fails = 0
    if moved:
        flags |= 2
    if moved or phase == _P_DONE:
        swinging = swing_leg >= 0 and phase != _P_SHIFT
        q = st[ST_Q:ST_Q + 12]
        fails = joint_targets_fb(x, y, z, pitch, yaw, st[PRM_GAIN], st[PRM_LIM], st[PRM_STEP], qpos,
                                 st[ST_LAST:ST_LAST + 7], version, feet, swing_leg, swinging, out[5], out[6], out[7], q,
                                 st[ST_TMP:ST_TMP + 6], st[PRM_PRE_LIFT] != 0.0)
        for i in range(12):
            ctrl[i] = q[i]
    return ACT_DONE, fails, flags


@njit(cache=True, nogil=True)
def tick_events(st, kidx, geom_xpos, qpos, xmat, sensordata, swing_leg, cos_tilt, block, feet):
    """``events`` on the controller's state ``st`` and indices ``kidx`` (as ``overlap_act``'s), then,
    where ``st[PRM_KEEP_DOWN]`` is set, ``lower_hanging_feet`` on the stance targets ``feet`` over
    the height map ``block`` (one dispatch a tick): (newly slipped feet, whether a fall test
    fires, how many targets went down)."""
    foot = kidx[KIDX_FOOT:KIDX_FOOT + 4]
    n, maybe = events(geom_xpos, foot, st[ST_REF:ST_REF + 8].reshape((4, 2)), st[ST_SLIP:ST_SLIP + 4], swing_leg,
                      st[ST_SLIP_DIST], qpos, xmat, kidx[KIDX_TRUNK], sensordata, kidx[KIDX_TRUNK_TOUCH], cos_tilt,
                      st[ST_MIN_CLEAR])
    lowered = 0
    if st[PRM_KEEP_DOWN] != 0.0:
        lowered = lower_hanging_feet(block, st[PRM_RES], st[PRM_WIDTH], geom_xpos, foot, sensordata,
                                     kidx[KIDX_TOUCH:KIDX_TOUCH + 4], swing_leg, feet, st[PRM_FOOT_R], st[PRM_PRELOAD],
                                     st[PRM_HANG], st[PRM_REGROUND_STEP], st[PRM_REGROUND_DEPTH])
    return n, maybe, lowered


# --- the overlapped gait's trunk move: samples and lift-off index (per footstep) ---------------------
@njit(cache=True, nogil=True)
def segment_samples(rows, taus, h_g, pts, accs, zmp):
    """``_MinJerk.sample(taus)`` of a segment's rows (dims, 10, as ``segment_position``'s) into
    ``pts`` and ``accs`` (n, dims), and the cart-table zero-moment point ``pts - h_g * accs``
    into ``zmp``: numpy's broadcast arithmetic, element by element."""
    for k in range(taus.shape[0]):
        u = taus[k]
        for d in range(rows.shape[0]):
            c0, c1, c2, c3, c4, c5 = rows[d, 4], rows[d, 5], rows[d, 6], rows[d, 7], rows[d, 8], rows[d, 9]
            p = c0 + u * (c1 + u * (c2 + u * (c3 + u * (c4 + u * c5))))
            a = 2 * c2 + u * (6 * c3 + u * (12 * c4 + u * 20 * c5))
            pts[k, d] = p
            accs[k, d] = a
            zmp[k, d] = p - h_g * a


@njit(cache=True, nogil=True)
def _npmin(a, b):
    """numpy's ``minimum`` for floats (NaN if either is NaN)."""
    if a != a or b != b:
        return np.nan
    return b if b < a else a


@njit(cache=True, nogil=True)
def _swing_margin(p1, off1, p2, off2, k):
    """``np.minimum((p1 - off1).min(axis=1), (p2 - off2).min(axis=1))[k]``: the margin of a point in
    two triangles from its products with their inward normals (p1, p2: (n, 3), numpy's matrix
    products, kept there: BLAS rounds them with fused multiply-adds) less the edges' offsets."""
    a = p1[k, 0] - off1[0]
    a = _npmin(a, p1[k, 1] - off1[1])
    a = _npmin(a, p1[k, 2] - off1[2])
    b = p2[k, 0] - off2[0]
    b = _npmin(b, p2[k, 1] - off2[1])
    b = _npmin(b, p2[k, 2] - off2[2])
    return _npmin(a, b)


@njit(cache=True, nogil=True)
def lift_index(taus, T, d_z, p1, p2, z1, z2, off1, off2, acc_n, m_swing, m_zmp, accel_limit, height_tol):
    """``CrawlController._plan_overlapped``'s lift-off sample of a trunk move (``lift_index_reference``,
    the numpy it replaces): the first sample from which on the trunk centre's margin (products
    p1, p2 of the samples with the two triangles' normals) and its zero-moment point's (z1, z2)
    stay inside (down to the end's if that is less), the trunk's acceleration ``acc_n`` stays
    under ``accel_limit`` and its height has at most ``height_tol`` to go (of ``d_z``)."""
    n = taus.shape[0]
    thr_m = _pymin(m_swing, _swing_margin(p1, off1, p2, off2, n - 1)) - 1e-6
    thr_z = _pymin(m_zmp, _swing_margin(z1, off1, z2, off2, n - 1)) - 1e-6
    bad = -1
    for k in range(n):
        u = taus[k] / T
        left = (1.0 - u * u * u * (10.0 + u * (-15.0 + 6.0 * u))) * d_z
        ok = (_swing_margin(p1, off1, p2, off2, k) >= thr_m and _swing_margin(z1, off1, z2, off2, k) >= thr_z
              and acc_n[k] <= accel_limit and left <= height_tol)
        if not ok:
            bad = k
    return min(bad + 1, n - 1) if bad >= 0 else 0


@njit(cache=True, nogil=True)
def swing_margins(p1, off1, p2, off2, out):
    """``_swing_margin`` of every point (rows of p1, p2) into ``out``."""
    for k in range(p1.shape[0]):
        out[k] = _swing_margin(p1, off1, p2, off2, k)
    return out
