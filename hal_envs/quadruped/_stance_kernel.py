"""Compiled (numba) kernels of the footstep planner (issue 14): the per-pair stance check
(:func:`pair_feasible`) and the support and stability deficits of the stance features
(:func:`support_deficits`, arithmetic only, so bit for bit numpy's values).

The reference is ``footstep._pair_feasible`` (numpy; itself equal to ``_reference.stance_checks``
asked pair by pair): for a (stance, candidate) pair, the static gait can put the foot there iff

1. the foot keeps ``MIN_FOOT_SPACING`` from its same-side partner;
2. the placed foot stays in reach while the trunk moves on over it: at poses k + 2 and k + 3
   some trunk drop d reaches it;
3. the own swing: some trunk point t (from the planned trunk point towards the incentre of the
   three stance feet, ``STANCE_MARGIN`` inside that triangle) and some drop d (raised so the
   swing clears the terrain under its line; a lowered trunk must clear the terrain under the
   trunk box) reach all four feet;
4. the next swing (if any): the same with the triangle (candidate, a, b) and its three feet.

"Reach" is ``kinematics.is_reachable`` with the stance margins (analytic leg IK: hip roll q1,
hip pitch q2, knee q3 within the joint limits, the foot between the folded and the stretched
leg length), in the trunk frame pitched as the controller commands (yaw, roll 0).

The numpy version answers every one of the 111 reach questions of every pair in one batch; a
search asks ~9 pairs at a time, so its cost is numpy's per-call overhead. Here each pair is a
loop that stops at its first failing condition and each "some t, d" at its first success: the
same conjunctions and disjunctions, so the same answer. Every quantity is computed by the numpy
version's operations in the same order (IEEE double, no fast-math, so no reassociation or
fused multiply-add), except that ``math.atan2`` / ``math.acos`` here are the C library's while
numpy on AVX-512 machines uses its own SIMD versions: the two can differ in the last bit, which
changes an answer only where a joint angle lies within ~1e-16 rad of a limit. The trunk height
and pitch of each pair (``_gait_attitude_fast``, an arctan2) and the pitch's cosine and sine are
computed by numpy beforehand, so they are the reference's exactly. Tests check the answers
against the reference on every pair the testing board's plan asks and the footholds on three
boards (tests/test_quadruped_planning.py, tests/test_slow.py).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def _reach(leg, fx, fy, fz, tx, ty, tz, c, s, hip, lateral, knee, lower_knee, lo, hi, k):
    """One reach question (``footstep._reach_fast`` for one element): foot centre (fx, fy, fz)
    of ``leg`` from trunk (tx, ty, tz) pitched with cos c and sin s. ``k`` holds the leg
    constants l1, l2, off, the stretched and folded reach limits and l1^2, l2^2, 2 l1 l2."""
    l1, l2, off, far, near, l1sq, l2sq, two_l1l2 = k[0], k[1], k[2], k[3], k[4], k[5], k[6], k[7]
    dx = fx - tx
    dy = fy - ty
    dz = fz - tz
    vx = (c * dx - s * dz) - hip[leg, 0]
    vy = dy - hip[leg, 1]
    vz = (s * dx + c * dz) - hip[leg, 2]
    r = math.hypot(vy, vz)
    if not r > off:
        return False
    zp = -math.sqrt(max(r * r - off * off, 0.0))
    dist2 = vx * vx + zp * zp
    dist = math.sqrt(dist2)
    if not (dist <= far and dist >= near):
        return False
    q1 = math.atan2(vz, vy) + math.acos(min(max(lateral[leg] / max(r, 1e-12), -1.0), 1.0))
    q1 = (q1 + math.pi) % (2.0 * math.pi) - math.pi
    if not (q1 >= lo[leg, 0] and q1 <= hi[leg, 0]):
        return False
    cos_knee = min(max((dist2 - l1sq - l2sq) / two_l1l2, -1.0), 1.0)
    q3 = knee[leg] * math.acos(cos_knee)
    if not (q3 >= lo[leg, 2] and q3 <= hi[leg, 2]):
        return False
    q2 = math.atan2(-vx, -zp) - math.atan2(lower_knee[leg] * math.sqrt(1.0 - cos_knee * cos_knee), l1 + l2 * cos_knee)
    return q2 >= lo[leg, 1] and q2 <= hi[leg, 1]


@njit(cache=True, nogil=True)
def _trunk_points(tri, p0x, p0y, trunk_t, out):
    """``footstep._trunk_points_fast`` of one triangle (3, 2) into out (T, 2)."""
    ax, ay, bx, by, cx, cy = tri[0, 0], tri[0, 1], tri[1, 0], tri[1, 1], tri[2, 0], tri[2, 1]
    ex, ey = bx - cx, by - cy
    la = math.sqrt(ex * ex + ey * ey)
    ex, ey = cx - ax, cy - ay
    lb = math.sqrt(ex * ex + ey * ey)
    ex, ey = ax - bx, ay - by
    lc = math.sqrt(ex * ex + ey * ey)
    den = max(la + lb + lc, 1e-12)
    ix = (la * ax + lb * bx + lc * cx) / den
    iy = (la * ay + lb * by + lc * cy) / den
    for t in range(trunk_t.size):
        out[t, 0] = p0x + trunk_t[t] * (ix - p0x)
        out[t, 1] = p0y + trunk_t[t] * (iy - p0y)


@njit(cache=True, nogil=True)
def inward_normal(tri, i):
    """Inward unit normal of edge i (tri[i] -> tri[i + 1]) of a triangle (3, 2); the
    controller's kernels (littledog/_kernels.py) use it too."""
    p, q, r = i, (i + 1) % 3, (i + 2) % 3
    ex, ey = tri[q, 0] - tri[p, 0], tri[q, 1] - tri[p, 1]
    norm = max(math.sqrt(ex * ex + ey * ey), 1e-12)
    nx, ny = -ey / norm, ex / norm
    if (tri[r, 0] - tri[p, 0]) * nx + (tri[r, 1] - tri[p, 1]) * ny < 0:
        nx, ny = -nx, -ny
    return nx, ny


@njit(cache=True, nogil=True)
def _margin(tri, px, py):
    """``footstep._triangle_margins_fast`` of one point in one triangle (3, 2)."""
    best = 0.0
    for e in range(3):
        nx, ny = inward_normal(tri, e)
        d = (px - tri[e, 0]) * nx + (py - tri[e, 1]) * ny
        best = d if e == 0 else min(best, d)
    return best


@njit(cache=True, nogil=True)
def _swing_ok(src, legs, tri, p0x, p0y, heights, z_ok, c, s, fcz, trunk_t, stance_margin, hip, lateral, knee, lower_knee, lo, hi, k, pts):
    """Some trunk point (STANCE_MARGIN inside ``tri``) and some allowed height reach every foot
    src[i] (foot-centre rows) of legs[i]."""
    _trunk_points(tri, p0x, p0y, trunk_t, pts)
    for t in range(trunk_t.size):
        if not _margin(tri, pts[t, 0], pts[t, 1]) >= stance_margin:
            continue
        for d in range(heights.size):
            if not z_ok[d]:
                continue
            good = True
            for i in range(legs.size):
                if not _reach(legs[i], src[i, 0], src[i, 1], fcz[i], pts[t, 0], pts[t, 1], heights[d], c, s, hip, lateral, knee, lower_knee, lo, hi, k):
                    good = False
                    break
            if good:
                return True
    return False


@njit(cache=True, nogil=True)
def pair_feasible(
    feet, cand, z, cosp, sinp, sg, leg, partner, own3, a, b, p_k, p_k1, later, lowered_floor, has_next,
    drops, trunk_t, foot_radius, swing_lift, max_leg_lift, min_spacing, stance_margin,
    hip, lateral, knee, lower_knee, lo, hi, k,
):
    """(P,) stance feasibility of the pairs (feet[p] (4, 3), cand[p] (3,)), the trunk height z
    and pitch (cos, sin) of each pair's stance after the step and the swing-line ground sg (P,)
    given: ``footstep._pair_feasible``. ``swing_lift`` is GAIT.min_swing_clearance (added after
    FOOT_RADIUS, as the reference adds them)."""
    P = cand.shape[0]
    D = drops.size
    out = np.zeros(P, dtype=np.bool_)
    zd = np.empty(D)
    z1 = np.empty(D)
    ok_d = np.empty(D, dtype=np.bool_)
    ok_1 = np.empty(D, dtype=np.bool_)
    tri = np.empty((3, 2))
    pts = np.empty((trunk_t.size, 2))
    src = np.empty((4, 2))
    fcz = np.empty(4)
    legs4 = np.empty(4, dtype=np.int64)
    legs3 = np.empty(3, dtype=np.int64)
    for p in range(P):
        gx = cand[p, 0] - feet[p, partner, 0]
        gy = cand[p, 1] - feet[p, partner, 1]
        if not math.sqrt(gx * gx + gy * gy) >= min_spacing:
            continue
        c, s = cosp[p], sinp[p]
        top = (sg[p] + foot_radius) + swing_lift
        for d in range(D):
            zd[d] = z[p] - drops[d]
            z1[d] = max(zd[d], top - max_leg_lift)
            ok_d[d] = zd[d] >= lowered_floor or drops[d] == 0.0
            ok_1[d] = z1[d] >= lowered_floor or drops[d] == 0.0
        cfx, cfy, cfz = cand[p, 0], cand[p, 1], cand[p, 2] + foot_radius
        # (2) the placed foot in reach at poses k + 2 and k + 3 (some drop each).
        good = True
        for j in range(2):
            some = False
            for d in range(D):
                if _reach(leg, cfx, cfy, cfz, later[j, 0], later[j, 1], zd[d], c, s, hip, lateral, knee, lower_knee, lo, hi, k):
                    some = True
                    break
            if not some:
                good = False
                break
        if not good:
            continue
        # (3) the own swing: the three stance feet, then the swinging leg at the candidate.
        for i in range(3):
            l = own3[i]
            tri[i, 0], tri[i, 1] = feet[p, l, 0], feet[p, l, 1]
            src[i, 0], src[i, 1], fcz[i] = feet[p, l, 0], feet[p, l, 1], feet[p, l, 2] + foot_radius
            legs4[i] = l
        src[3, 0], src[3, 1], fcz[3] = cfx, cfy, cfz
        legs4[3] = leg
        if not _swing_ok(src, legs4, tri, p_k[0], p_k[1], z1, ok_1, c, s, fcz, trunk_t, stance_margin, hip, lateral, knee, lower_knee, lo, hi, k, pts):
            continue
        if has_next:
            # (4) the next swing: triangle (candidate, a, b); feet a, b, then the candidate.
            tri[0, 0], tri[0, 1] = cfx, cfy
            tri[1, 0], tri[1, 1] = feet[p, a, 0], feet[p, a, 1]
            tri[2, 0], tri[2, 1] = feet[p, b, 0], feet[p, b, 1]
            src[0, 0], src[0, 1], fcz[0] = feet[p, a, 0], feet[p, a, 1], feet[p, a, 2] + foot_radius
            src[1, 0], src[1, 1], fcz[1] = feet[p, b, 0], feet[p, b, 1], feet[p, b, 2] + foot_radius
            src[2, 0], src[2, 1], fcz[2] = cfx, cfy, cfz
            legs3[0], legs3[1], legs3[2] = a, b, leg
            if not _swing_ok(src, legs3, tri, p_k1[0], p_k1[1], zd, ok_d, c, s, fcz, trunk_t, stance_margin, hip, lateral, knee, lower_knee, lo, hi, k, pts):
                continue
        out[p] = True
    return out


@njit(cache=True, nogil=True)
def support_deficits(feet_a, feet_b, cand_xy, com, area_ref, inradius_ref, cm, stability_ref_cm, out):
    """The first three stance features of ``footstep._support`` into out (B, C, >= 3), by its
    operations: for the triangle (candidate c, partner foot a, partner foot b) of each stance
    row (feet_a, feet_b (B, >= 2)) and candidate (cand_xy (C, 2)), the area deficit
    max(0, 1 - area / area_ref), the inradius deficit max(0, 1 - r / inradius_ref) with
    r = 2 area / perimeter (features.support_features), and the stability deficit
    max(0, 1 - margin / stability_ref_cm) of the next pose's centre of mass com (2,) in it
    (margin: its signed distance inside the triangle, cm; footstep.triangle_margins).
    Arithmetic and square roots only: the numpy version's values bit for bit."""
    B, C = feet_a.shape[0], cand_xy.shape[0]
    tri = np.empty((3, 2))
    for i in range(B):
        ax, ay, bx, by = feet_a[i, 0], feet_a[i, 1], feet_b[i, 0], feet_b[i, 1]
        tri[1, 0], tri[1, 1], tri[2, 0], tri[2, 1] = ax, ay, bx, by
        for j in range(C):
            cx, cy = cand_xy[j, 0], cand_xy[j, 1]
            abx, aby = ax - cx, ay - cy
            acx, acy = bx - cx, by - cy
            area = 0.5 * abs(abx * acy - aby * acx)
            dx, dy = ax - bx, ay - by
            la = math.sqrt(dx * dx + dy * dy)
            dx, dy = cx - bx, cy - by
            lb = math.sqrt(dx * dx + dy * dy)
            dx, dy = cx - ax, cy - ay
            lc = math.sqrt(dx * dx + dy * dy)
            perim = la + lb + lc
            r = 2.0 * area / max(perim, 1e-300) if perim > 0 else 0.0
            out[i, j, 0] = max(0.0, 1.0 - area / area_ref)
            out[i, j, 1] = max(0.0, 1.0 - r / inradius_ref)
            tri[0, 0], tri[0, 1] = cx, cy
            margin = _margin(tri, com[0], com[1]) * cm
            out[i, j, 2] = max(0.0, 1.0 - margin / stability_ref_cm)
