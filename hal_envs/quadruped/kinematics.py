"""LittleDog leg kinematics: geometry, forward/inverse kinematics, reach and leg-terrain collision.

Shared by the footstep planner (kinematic feasibility and "collision of the legs with obstacles is
forbidden", paper Section 4.2.1) and by the MuJoCo model and static-gait controller, so that the
planner and the simulated robot agree on one leg geometry. Dimensions follow the public LittleDog
URDF (``little_dog.sd``; see ``hal_envs.quadruped.robot``, which re-exports them with the rest of
the robot). Frames: the body frame has x forward, y left, z up, origin at the
trunk centre (the hips lie in its z = 0 plane). Each leg is a chain hip roll (about body x) ->
lateral offset -> hip pitch (about y) -> upper leg -> knee (about y) -> lower leg -> foot-sphere
centre. All functions are pure and vectorised over leading axes of their point/angle arguments.

Knee branch: the knees point towards the middle of the body ("elbows back, knees forward"), as on
LittleDog: front legs bend with the knee behind the hip-foot line (knee angle <= 0), hind legs
with the knee in front of it (knee angle >= 0). ``inverse_kinematics`` always returns that branch,
so the MuJoCo knee limits exclude the other one and IK solutions are unique.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum
from typing import Callable, Union

import numpy as np

__all__ = [
    "Leg",
    "LEGS",
    "HIP_POSITIONS",
    "HIP_LATERAL_OFFSET",
    "UPPER_LEG_LENGTH",
    "LOWER_LEG_LENGTH",
    "FOOT_RADIUS",
    "JOINT_LIMITS",
    "NOMINAL_BODY_HEIGHT",
    "HOME_FOOT_POSITIONS",
    "CRAWL_ORDER",
    "BodyPose",
    "forward_kinematics",
    "leg_joint_positions",
    "inverse_kinematics",
    "inverse_kinematics_all",
    "ik_legs_fast",
    "ik_leg_fast",
    "is_reachable",
    "home_foot_world",
    "body_to_world",
    "world_to_body",
    "leg_terrain_collision",
    "leg_terrain_collision_body",
    "terrain_height",
]


class Leg(IntEnum):
    """Leg indices, in the order used for joint vectors (3 joints per leg) and foot arrays."""

    FL = 0  #: front left
    FR = 1  #: front right
    HL = 2  #: hind left
    HR = 3  #: hind right


LEGS: tuple[Leg, ...] = (Leg.FL, Leg.FR, Leg.HL, Leg.HR)

#: Hip-roll joint positions in the body frame (m), rows indexed by ``Leg``.
HIP_POSITIONS = np.array(
    [[0.101, 0.03625, 0.0], [0.101, -0.03625, 0.0], [-0.101, 0.03625, 0.0], [-0.101, -0.03625, 0.0]]
)
#: +1 for left legs, -1 for right legs (direction of the lateral hip offset).
LATERAL_SIGN = np.array([1.0, -1.0, 1.0, -1.0])
#: -1 for front legs (knee bends backwards), +1 for hind legs; see the module docstring.
KNEE_SIGN = np.array([-1.0, -1.0, 1.0, 1.0])

HIP_LATERAL_OFFSET = 0.024  # hip roll axis to hip pitch joint, along the rolled y axis (m)
UPPER_LEG_LENGTH = 0.075  # hip pitch to knee (m)
LOWER_LEG_LENGTH = 0.102  # knee to foot-sphere centre (m)
FOOT_RADIUS = 0.01  # foot sphere (m)

# Joint limits (rad), shape (4 legs, 3 joints [roll, pitch, knee], 2 [low, high]).
HIP_ROLL_LIMIT = 0.6  # LittleDog's hip abduction range
HIP_PITCH_LIMITS = (-2.0, 2.0)  # about +-115 deg: room for a raised foot ahead of/behind the hip
KNEE_RANGE = 2.6  # magnitude of the deepest knee bend (rad); straight leg is 0
JOINT_LIMITS = np.empty((4, 3, 2))
for _leg in LEGS:
    JOINT_LIMITS[_leg, 0] = (-HIP_ROLL_LIMIT, HIP_ROLL_LIMIT)
    JOINT_LIMITS[_leg, 1] = HIP_PITCH_LIMITS
    JOINT_LIMITS[_leg, 2] = (-KNEE_RANGE, 0.0) if KNEE_SIGN[_leg] < 0 else (0.0, KNEE_RANGE)

REACH_MARGIN = 0.005  # default distance kept from full stretch / full fold (m)
JOINT_MARGIN = 0.05  # default distance kept from the joint limits (rad)

#: Trunk-centre height above the ground in the nominal stance (m): foot centre 0.13 m below.
NOMINAL_BODY_HEIGHT = 0.14
NOMINAL_STANCE_WIDTH = 0.08  # |y| of the home feet (m): wider than the hips for a bigger support polygon
#: Home foot-sphere centres in the body frame (m), rows indexed by ``Leg``: the paper's
#: "home position", the desired foot location relative to the centre of mass.
HOME_FOOT_POSITIONS = np.array(
    [
        [HIP_POSITIONS[leg, 0], LATERAL_SIGN[leg] * NOMINAL_STANCE_WIDTH, FOOT_RADIUS - NOMINAL_BODY_HEIGHT]
        for leg in LEGS
    ]
)
#: Static crawl-gait leg order (each swing follows the diagonal-opposite hind/front leg).
CRAWL_ORDER: tuple[Leg, ...] = (Leg.HR, Leg.FR, Leg.HL, Leg.FL)

COLLISION_CLEARANCE = 0.005  # leg segments must stay this far above the terrain (m)
COLLISION_SAMPLES = 12  # sample points per leg segment
COLLISION_FOOT_EXCLUSION = 0.025  # shank length next to the foot that may touch the ground (m)


@dataclass(frozen=True)
class BodyPose:
    """Trunk pose in the world: position of the trunk centre and Z-Y-X (yaw, pitch, roll) angles."""

    x: float  #: world x of the trunk centre (m)
    y: float  #: world y of the trunk centre (m)
    z: float = NOMINAL_BODY_HEIGHT  #: world z of the trunk centre (m)
    yaw: float = 0.0  #: heading about world z (rad)
    pitch: float = 0.0  #: nose-down positive, about the body y axis (rad)
    roll: float = 0.0  #: about the body x axis (rad)

    def __post_init__(self) -> None:
        vals = (self.x, self.y, self.z, self.yaw, self.pitch, self.roll)
        if not np.all(np.isfinite(vals)):
            raise ValueError(f"BodyPose has non-finite entries: {vals}")

    @property
    def position(self) -> np.ndarray:
        return np.array([self.x, self.y, self.z])

    def rotation(self) -> np.ndarray:
        """3x3 rotation matrix, body to world: Rz(yaw) @ Ry(pitch) @ Rx(roll)."""
        return _rz(self.yaw) @ _ry(self.pitch) @ _rx(self.roll)


PoseLike = Union[BodyPose, "np.ndarray", tuple]


def _as_pose(pose: PoseLike) -> BodyPose:
    if isinstance(pose, BodyPose):
        return pose
    arr = np.asarray(pose, dtype=float).ravel()
    if arr.size < 2 or arr.size > 6:
        raise ValueError(f"body pose must be a BodyPose or (x, y[, z, yaw, pitch, roll]), got {arr}")
    return BodyPose(*arr.tolist())


def _rx(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _ry(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _rz(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def body_to_world(pose: PoseLike, p_body: np.ndarray) -> np.ndarray:
    """Map points (..., 3) from the body frame to the world frame."""
    pose = _as_pose(pose)
    return np.asarray(p_body, dtype=float) @ pose.rotation().T + pose.position


def world_to_body(pose: PoseLike, p_world: np.ndarray) -> np.ndarray:
    """Map points (..., 3) from the world frame to the body frame."""
    pose = _as_pose(pose)
    return (np.asarray(p_world, dtype=float) - pose.position) @ pose.rotation()


def home_foot_world(pose: PoseLike) -> np.ndarray:
    """Home foot positions (4, 3) in the world for a trunk pose (z of the pose is used as given)."""
    return body_to_world(pose, HOME_FOOT_POSITIONS)


def _check_leg(leg: int) -> int:
    if int(leg) not in (0, 1, 2, 3):
        raise ValueError(f"leg must be one of {[l.name for l in LEGS]} (0..3), got {leg!r}")
    return int(leg)


def leg_joint_positions(leg: int, q: np.ndarray) -> np.ndarray:
    """Hip-roll joint, hip-pitch joint, knee and foot centre in the body frame.

    ``q`` has shape (..., 3) = (hip roll, hip pitch, knee); returns (..., 4, 3).
    """
    leg = _check_leg(leg)
    q = np.asarray(q, dtype=float)
    if q.shape[-1] != 3:
        raise ValueError(f"joint angles must have a last axis of 3, got shape {q.shape}")
    q1, q2, q3 = q[..., 0], q[..., 1], q[..., 2]
    zeros = np.zeros_like(q1)
    d = LATERAL_SIGN[leg] * HIP_LATERAL_OFFSET
    # Points in the rolled leg frame (before applying the roll about x).
    pitch_joint = np.stack([zeros, zeros + d, zeros], axis=-1)
    knee = np.stack([-UPPER_LEG_LENGTH * np.sin(q2), zeros + d, -UPPER_LEG_LENGTH * np.cos(q2)], axis=-1)
    foot = knee + np.stack(
        [-LOWER_LEG_LENGTH * np.sin(q2 + q3), zeros, -LOWER_LEG_LENGTH * np.cos(q2 + q3)], axis=-1
    )
    pts = np.stack([np.zeros_like(pitch_joint), pitch_joint, knee, foot], axis=-2)
    c, s = np.cos(q1)[..., None], np.sin(q1)[..., None]
    y, z = pts[..., 1], pts[..., 2]
    rolled = np.stack([pts[..., 0], c * y - s * z, s * y + c * z], axis=-1)
    return rolled + HIP_POSITIONS[leg]


def forward_kinematics(leg: int, q: np.ndarray) -> np.ndarray:
    """Foot-sphere centre (..., 3) in the body frame for joint angles ``q`` (..., 3)."""
    return leg_joint_positions(leg, q)[..., 3, :]


def inverse_kinematics(leg: int, foot_pos_body: np.ndarray, *, strict: bool = False) -> np.ndarray:
    """Analytic IK: joint angles (..., 3) putting the foot centre at ``foot_pos_body`` (..., 3).

    Returns the knees-inward branch (module docstring). Targets out of reach (beyond full stretch,
    inside full fold, or needing angles outside ``JOINT_LIMITS``) come back as NaN rows; with
    ``strict=True`` they raise ``ValueError`` instead. Use ``is_reachable`` for a margin.
    """
    leg = _check_leg(leg)
    p = np.asarray(foot_pos_body, dtype=float)
    if p.shape[-1] != 3:
        raise ValueError(f"foot positions must have a last axis of 3, got shape {p.shape}")
    q, ok = _ik_raw(leg, p)
    ok &= _within_limits(leg, q, 1e-9)
    if strict and not np.all(ok):
        bad = p[~ok] if p.ndim > 1 else p
        raise ValueError(f"foot target(s) unreachable for leg {Leg(leg).name}: {bad}")
    return np.where(ok[..., None], q, np.nan)


def inverse_kinematics_all(feet_body: np.ndarray) -> np.ndarray:
    """IK for all four legs at once: feet (4, 3) in the body frame -> joint angles (4, 3).

    Same branch and NaN convention as ``inverse_kinematics``; see ``ik_legs_fast`` for the
    allocation-free variant the gait controller calls every tick.
    """
    p = np.asarray(feet_body, dtype=float)
    if p.shape != (4, 3):
        raise ValueError(f"feet must have shape (4, 3), got {p.shape}")
    return np.array(ik_legs_fast(p.tolist())).reshape(4, 3)


def ik_legs_fast(feet_body: list) -> list:
    """``inverse_kinematics_all`` on plain lists: [[x, y, z]] * 4 -> 12 floats (NaN if unreachable).

    Scalar ``math`` because numpy's per-call overhead dominates for four points; the controller's
    tick budget is a few tens of microseconds.
    """
    out = []
    for leg, (px, py, pz) in enumerate(feet_body):
        q = ik_leg_fast(leg, px, py, pz)
        out += q if q is not None else _NAN3
    return out


_NAN3 = (math.nan, math.nan, math.nan)


def ik_leg_fast(leg: int, px: float, py: float, pz: float):
    """Scalar IK of one leg: (roll, pitch, knee) or None if the body-frame point is out of reach."""
    l1, l2, d0 = UPPER_LEG_LENGTH, LOWER_LEG_LENGTH, HIP_LATERAL_OFFSET
    hx, hy, hz = _HIP_LIST[leg]
    vx, vy, vz = px - hx, py - hy, pz - hz
    r = math.hypot(vy, vz)
    c = (vx * vx + r * r - d0 * d0 - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)
    if not (r > d0 and -1.0 <= c <= 1.0):
        return None
    q1 = math.atan2(vz, vy) + math.acos(_LAT_LIST[leg] * d0 / r)
    q1 = (q1 + math.pi) % (2.0 * math.pi) - math.pi
    zp = -math.sqrt(r * r - d0 * d0)
    q3 = _KNEE_LIST[leg] * math.acos(c)
    q2 = math.atan2(-vx, -zp) - math.atan2(l2 * math.sin(q3), l1 + l2 * math.cos(q3))
    (lo1, hi1), (lo2, hi2), (lo3, hi3) = _LIMIT_LIST[leg]
    eps = 1e-9
    if lo1 - eps <= q1 <= hi1 + eps and lo2 - eps <= q2 <= hi2 + eps and lo3 - eps <= q3 <= hi3 + eps:
        return (q1, q2, q3)
    return None


_HIP_LIST = HIP_POSITIONS.tolist()
_LAT_LIST = LATERAL_SIGN.tolist()
_KNEE_LIST = KNEE_SIGN.tolist()
_LIMIT_LIST = JOINT_LIMITS.tolist()


def _ik_raw(leg: int, p: np.ndarray, with_distance: bool = False):
    """IK without limit checks: (q, geometric_ok[, pitch-joint-to-foot distance]).

    Angles of impossible targets are clipped junk."""
    v = p - HIP_POSITIONS[leg]
    vx, vy, vz = v[..., 0], v[..., 1], v[..., 2]
    d = LATERAL_SIGN[leg] * HIP_LATERAL_OFFSET
    r = np.hypot(vy, vz)
    ok = r > HIP_LATERAL_OFFSET
    # Roll so that the target lies in the rolled frame's plane y' = d, below the hip (z' < 0).
    q1 = np.arctan2(vz, vy) + np.arccos(np.clip(d / np.maximum(r, 1e-12), -1.0, 1.0))
    q1 = (q1 + np.pi) % (2.0 * np.pi) - np.pi
    zp = -np.sqrt(np.maximum(r * r - HIP_LATERAL_OFFSET**2, 0.0))
    dist2 = vx * vx + zp * zp
    cos_knee = (dist2 - UPPER_LEG_LENGTH**2 - LOWER_LEG_LENGTH**2) / (2.0 * UPPER_LEG_LENGTH * LOWER_LEG_LENGTH)
    ok &= np.abs(cos_knee) <= 1.0
    q3 = KNEE_SIGN[leg] * np.arccos(np.clip(cos_knee, -1.0, 1.0))
    q2 = np.arctan2(-vx, -zp) - np.arctan2(LOWER_LEG_LENGTH * np.sin(q3), UPPER_LEG_LENGTH + LOWER_LEG_LENGTH * np.cos(q3))
    q = np.stack([q1, q2, q3], axis=-1)
    if with_distance:
        return q, ok, np.sqrt(dist2)
    return q, ok


def _within_limits(leg: int, q: np.ndarray, margin: float) -> np.ndarray:
    lo = JOINT_LIMITS[leg, :, 0] + margin
    hi = JOINT_LIMITS[leg, :, 1] - margin
    # The straight-knee end (0) is a physical stop the foot may reach at full stretch, which the
    # reach margin already guards; no angular margin there.
    if KNEE_SIGN[leg] > 0:
        lo[2] = JOINT_LIMITS[leg, 2, 0] - 1e-9
    else:
        hi[2] = JOINT_LIMITS[leg, 2, 1] + 1e-9
    return np.all((q >= lo) & (q <= hi), axis=-1)


def is_reachable(
    leg: int,
    foot_pos_body: np.ndarray,
    *,
    reach_margin: float = REACH_MARGIN,
    joint_margin: float = JOINT_MARGIN,
) -> np.ndarray:
    """Whether the foot centre can be placed at ``foot_pos_body`` (..., 3) with margins.

    The hip-pitch-to-foot distance must lie in [|L1 - L2| + reach_margin, L1 + L2 - reach_margin]
    and the IK angles inside the joint limits shrunk by ``joint_margin`` (rad). Returns a bool
    array of the leading shape.
    """
    leg = _check_leg(leg)
    if reach_margin < 0 or joint_margin < 0:
        raise ValueError(f"margins must be >= 0, got reach {reach_margin}, joint {joint_margin}")
    p = np.asarray(foot_pos_body, dtype=float)
    if p.shape[-1] != 3:
        raise ValueError(f"foot positions must have a last axis of 3, got shape {p.shape}")
    q, ok, dist = _ik_raw(leg, p, with_distance=True)
    ok &= dist <= UPPER_LEG_LENGTH + LOWER_LEG_LENGTH - reach_margin
    ok &= dist >= abs(UPPER_LEG_LENGTH - LOWER_LEG_LENGTH) + reach_margin
    ok &= _within_limits(leg, q, joint_margin)
    return ok & np.all(np.isfinite(p), axis=-1)


HeightSource = Union[Callable[[np.ndarray, np.ndarray], np.ndarray], object]


def terrain_height(source: HeightSource, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Terrain height at world points, from a ``Board`` or a vectorised ``f(x, y) -> z``.

    For a ``Board`` (fields ``heights``, ``resolution``, ``width``; ``heights[ix, iy]`` at
    x = ix * resolution, y = iy * resolution - width / 2) this is the conservative maximum of the
    four grid vertices around each point (MuJoCo's heightfield surface interpolates between them),
    and 0 off the board.
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    if hasattr(source, "heights") and hasattr(source, "resolution"):
        h = np.asarray(source.heights, dtype=float)
        res = float(source.resolution)
        width = float(getattr(source, "width", (h.shape[1] - 1) * res))
        fx = x / res
        fy = (y + width / 2.0) / res
        ix0 = np.floor(fx).astype(int)
        iy0 = np.floor(fy).astype(int)
        out = np.zeros(np.broadcast(x, y).shape)
        for dx in (0, 1):
            for dy in (0, 1):
                ix, iy = ix0 + dx, iy0 + dy
                inside = (ix >= 0) & (ix < h.shape[0]) & (iy >= 0) & (iy < h.shape[1])
                val = np.where(inside, h[np.clip(ix, 0, h.shape[0] - 1), np.clip(iy, 0, h.shape[1] - 1)], 0.0)
                out = np.maximum(out, val)
        return out
    if callable(source):
        return np.asarray(source(x, y), dtype=float) * np.ones(np.broadcast(x, y).shape)
    raise ValueError(f"terrain must be a Board or a callable f(x, y) -> z, got {type(source).__name__}")


def leg_terrain_collision(
    terrain: HeightSource,
    body_pose: PoseLike,
    leg: int,
    foot_world: np.ndarray,
    *,
    clearance: float = COLLISION_CLEARANCE,
) -> np.ndarray:
    """Whether the leg, with its foot centre at ``foot_world`` (..., 3), would hit the terrain.

    Samples points along the thigh (hip pitch to knee) and the shank (knee to foot, leaving out
    the ``COLLISION_FOOT_EXCLUSION`` next to the foot, which touches the ground by design) and
    flags the leg if any point is less than ``clearance`` above the terrain. Unreachable foot
    targets count as colliding (there is no leg configuration to check). Returns bool (...).
    """
    leg = _check_leg(leg)
    pose = _as_pose(body_pose)
    foot_world = np.asarray(foot_world, dtype=float)
    if foot_world.shape[-1] != 3:
        raise ValueError(f"foot positions must have a last axis of 3, got shape {foot_world.shape}")
    return leg_terrain_collision_body(terrain, pose.rotation(), pose.position, leg, world_to_body(pose, foot_world), clearance=clearance)


def leg_terrain_collision_body(
    terrain: HeightSource,
    rotation: np.ndarray,
    position: np.ndarray,
    leg: int,
    foot_body: np.ndarray,
    *,
    clearance: float = COLLISION_CLEARANCE,
) -> np.ndarray:
    """:func:`leg_terrain_collision` for foot centres already in the body frame, with the body
    pose given as its rotation (body to world) and position: one pose ((3, 3) and (3,), foot
    centres (..., 3)), or one per leading index (K, 3, 3) and (K, 3) for foot centres (K, M, 3),
    so that one call checks the candidates of many poses (the footstep planner's candidates
    of a whole block of steps)."""
    leg = _check_leg(leg)
    rotation = np.asarray(rotation, dtype=float)
    position = np.asarray(position, dtype=float)
    q = inverse_kinematics(leg, foot_body)
    reachable = np.all(np.isfinite(q), axis=-1)
    # body_to_world of the joint positions (..., 4, 3): p @ R^T + position.
    if rotation.ndim == 2:
        r_t, offset = rotation.T, position
    else:
        r_t, offset = np.swapaxes(rotation, -1, -2)[..., None, :, :], position[..., None, None, :]
    pts = leg_joint_positions(leg, np.nan_to_num(q)) @ r_t + offset
    hip, knee, foot = pts[..., 1, :], pts[..., 2, :], pts[..., 3, :]
    t = np.linspace(0.0, 1.0, COLLISION_SAMPLES)[:, None]
    thigh = hip[..., None, :] + t * (knee - hip)[..., None, :]
    t_shank = t * (1.0 - COLLISION_FOOT_EXCLUSION / LOWER_LEG_LENGTH)
    shank = knee[..., None, :] + t_shank * (foot - knee)[..., None, :]
    samples = np.concatenate([thigh, shank], axis=-2)
    ground = terrain_height(terrain, samples[..., 0], samples[..., 1])
    hit = np.any(samples[..., 2] - ground < clearance, axis=-1)
    return hit | ~reachable
