"""LittleDog, described once: trunk box, legs, stability margins, the gait model and gait timings.

Every part of the quadruped stack reads the robot from here: the body-path level
(``bodypath``), the footstep planner's stance check (``footstep``), the synthetic expert
(``expert``), the MuJoCo model (``littledog.model``) and the crawl-gait controller
(``littledog.controller``). A number that two of them must agree on lives in this module and
nowhere else (``tests/test_robot.py`` ties them together).

Dimensions follow the public LittleDog URDF (Boston Dynamics' ``little_dog.sd``, as converted
for the DARPA Learning Locomotion programme): trunk about 1.8 kg, total about 2.75 kg; hips at
(+-0.101, +-0.03625, 0) m; hip roll to hip pitch 0.024 m sideways; upper leg 0.075 m; lower leg
to foot centre 0.102 m; hip roll +-0.6 rad; foot sphere 1 cm.

What lives where:

* **Legs** are owned by :mod:`.kinematics` (link lengths, hips, joint limits, home feet, crawl
  order), because its forward and inverse kinematics are written against them; they are
  re-exported here so that ``robot`` is the one place to read the whole robot. There is no
  second copy.
* **Trunk**: :data:`TRUNK`, the box of the simulated robot (the MuJoCo geom, the controller's
  trunk-over-terrain checks, the footstep planner's trunk map). Planners that need a safety
  margin around it grow this one box by a named margin (:data:`BODY_PATH_TRUNK_MARGIN`) rather
  than keep a second box.
* **Stability margins** (how far the centre of mass stays inside the support triangle while a
  foot is in the air), in one ordered family::

      ADJUST_MARGIN (1 cm)  <  STANCE_MARGIN (2 cm)  <=  GaitParams.swing_margin, .stability_margin

  ``STANCE_MARGIN`` is the planner's promise: every planned foothold admits a trunk position at
  least this far inside the support triangle of each swing it takes part in, with every foot in
  reach (``footstep.stance_feasibility``); it is also the margin the static stability test
  holds for the measured centre of mass at every control tick of a flat crossing while a foot
  is in the air (``tests/test_gait.py``). The controller aims a little further in,
  ``GaitParams.stability_margin`` where reach allows (2.2 cm in the fast profile, 4 cm in the
  slow one), and the fast profile keeps the centre of mass ``GaitParams.swing_margin`` (2.2 cm)
  inside from lift-off to touchdown: the 2 mm on top of the planner's margin cover the model of
  the centre of mass (the legs' mass, the servos' sag). Anything under ``ADJUST_MARGIN`` is a
  plan the controller cannot execute: it pulls the foothold towards home. The synthetic
  expert's cost prefers 3 cm (``expert.STABILITY_MARGIN``), a teacher's taste, not a constraint.
* **Gait model** (:class:`GaitModel`, :data:`GAIT`): what the planner assumes about the trunk
  pose the controller commands (height above the feet, pitch on slopes, how far it may lower
  to reach, how high the swing foot may rise under the trunk). The controller commands exactly
  this model.
* **Gait timings** (:class:`GaitParams`): how fast the controller executes a footstep. Timings
  do not change which stances are feasible, so the planner never reads them; named profiles
  (:meth:`GaitParams.profile`: "fast", the default, and "slow", the first release's) keep older
  gaits reproducible.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace
from types import MappingProxyType
from typing import Mapping

import numpy as np

from .kinematics import (
    CRAWL_ORDER,
    FOOT_RADIUS,
    HIP_LATERAL_OFFSET,
    HIP_POSITIONS,
    HOME_FOOT_POSITIONS,
    JOINT_LIMITS,
    LEGS,
    LOWER_LEG_LENGTH,
    NOMINAL_BODY_HEIGHT,
    UPPER_LEG_LENGTH,
    Leg,
)

__all__ = [
    # legs (owned by kinematics, re-exported)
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
    # trunk and masses
    "Box",
    "TRUNK",
    "TRUNK_MASS",
    "HIP_MASS",
    "THIGH_MASS",
    "SHANK_MASS",
    "FOOT_MASS_FRACTION",
    "LEG_RADIUS",
    "LEG_MASS",
    "TOTAL_MASS",
    "BODY_PATH_TRUNK_MARGIN",
    "BODY_PATH_TRUNK",
    "BODY_PATH_TRUNK_CLEARANCE",
    # stability
    "STANCE_MARGIN",
    "ADJUST_MARGIN",
    # gait model and timings
    "GaitModel",
    "GAIT",
    "GaitParams",
    "GAIT_PROFILES",
]


# --- trunk -------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Box:
    """Half extents (m) of an axis-aligned box in the body frame (x forward, y left, z up)."""

    half_length: float
    half_width: float
    half_height: float

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0.0):
                raise ValueError(f"Box.{f.name} must be a finite length >= 0 m, got {v!r}")

    @property
    def half_size(self) -> tuple[float, float, float]:
        """(half_length, half_width, half_height), MuJoCo's box ``size``."""
        return (self.half_length, self.half_width, self.half_height)

    def grown(self, margin: "Box") -> "Box":
        """This box with ``margin`` added to each half extent."""
        return Box(self.half_length + margin.half_length, self.half_width + margin.half_width,
                   self.half_height + margin.half_height)


#: The trunk box of the simulated robot: 22 x 9 x 5 cm, covering the hips at x = +-0.101 m.
TRUNK = Box(0.11, 0.045, 0.025)
TRUNK_MASS = 1.8  # kg (URDF body)
HIP_MASS = 0.06  # kg, hip-roll link
THIGH_MASS = 0.10  # kg
SHANK_MASS = 0.070  # kg, foot included
FOOT_MASS_FRACTION = 0.2  # of SHANK_MASS, carried by the foot sphere (the rest by the shank capsule)
LEG_RADIUS = 0.008  # m, thigh/shank capsule radius
LEG_MASS = HIP_MASS + THIGH_MASS + SHANK_MASS  # 0.23 kg per leg
TOTAL_MASS = TRUNK_MASS + 4 * LEG_MASS  # 2.72 kg

#: Safety margin the body-path level keeps around the trunk box: 2 cm fore and aft (the hip
#: servo housings stick out past the box, and the 2 cm body grid can put the real trunk up to
#: a cell further on), 1.5 cm sideways (the gait sways the trunk sideways into each support
#: triangle) and 0.5 cm below (servo sag under load).
BODY_PATH_TRUNK_MARGIN = Box(0.02, 0.015, 0.005)
#: The box the body-path level keeps clear of the terrain: TRUNK grown by that margin.
BODY_PATH_TRUNK = TRUNK.grown(BODY_PATH_TRUNK_MARGIN)
#: The body-path level's grown box must keep its underside this far above the terrain (m).
BODY_PATH_TRUNK_CLEARANCE = 0.01

# --- stability margins (see the module docstring for how they relate) ---------------------------
STANCE_MARGIN = 0.02  # m: the planner's guaranteed margin, and the one the stability test holds
ADJUST_MARGIN = 0.01  # m: below it the controller pulls a foothold towards home


# --- the gait model: what the planner assumes the controller commands -------------------------
@dataclass(frozen=True)
class GaitModel:
    """The trunk pose the static crawl gait commands over a stance, shared by planner and controller.

    For foot positions ``feet`` (4, 3) (rows ``Leg``), the trunk centre rides ``body_height``
    above the mean foot centre but at most ``max_drop`` above the lowest (a foot down a step
    stays in reach), pitched by ``pitch_gain`` times the front-to-hind foot slope (clipped to
    ``max_pitch``; nose-down positive as ``kinematics.BodyPose``), with yaw kept and no roll.
    Where the feet do not reach, the trunk may go down by one of ``body_drops`` as long as its
    centre stays ``lowered_clearance`` above the highest terrain under the trunk box; where the
    swing foot must clear an obstacle the trunk goes up so that the foot, which rises at most to
    ``max_leg_lift`` in the body frame (the leg stays out of the trunk), clears the terrain under
    its straight path by ``min_swing_clearance``.
    """

    body_height: float = NOMINAL_BODY_HEIGHT - FOOT_RADIUS  #: m, trunk centre above the mean foot centre (0.13)
    max_drop: float = 0.15  #: m, trunk centre above the lowest foot centre at most
    pitch_gain: float = 0.5  #: fraction of the front-to-hind foot slope the trunk pitches by
    max_pitch: float = 0.2  #: rad of commanded trunk pitch at most
    max_leg_lift: float = -0.045  #: m, highest swing-foot centre z in the body frame under the trunk
    min_swing_clearance: float = 0.015  #: m the swing foot clears the terrain under its path by at least
    body_drops: tuple[float, ...] = (0.0, 0.015, 0.03)  #: m the trunk may be lowered to reach, tried in order
    lowered_gap: float = 0.02  #: m between the trunk box's underside and the terrain when lowered

    def __post_init__(self) -> None:
        if not (self.body_height > 0 and self.max_drop > 0 and self.max_pitch >= 0 and self.min_swing_clearance >= 0):
            raise ValueError(f"GaitModel lengths must be positive, got {self}")
        if not self.body_drops or self.body_drops[0] != 0.0 or any(d < 0 for d in self.body_drops):
            raise ValueError(f"GaitModel.body_drops must start with 0.0 and be >= 0, got {self.body_drops!r}")

    @property
    def lowered_clearance(self) -> float:
        """m from the trunk centre down to the highest terrain under the box when lowered."""
        return TRUNK.half_height + self.lowered_gap

    def trunk_height(self, feet_z: np.ndarray) -> np.ndarray:
        """Trunk-centre height (...,) over foot heights ``feet_z`` (..., 4) (same reference point)."""
        feet_z = np.asarray(feet_z, dtype=float)
        return np.minimum(feet_z.mean(axis=-1) + self.body_height, feet_z.min(axis=-1) + self.max_drop)

    def trunk_pitch(self, feet: np.ndarray) -> np.ndarray:
        """Trunk pitch (...,) over foot positions ``feet`` (..., 4, 3): a share of the slope."""
        feet = np.asarray(feet, dtype=float)
        front = 0.5 * (feet[..., 0, :] + feet[..., 1, :])
        hind = 0.5 * (feet[..., 2, :] + feet[..., 3, :])
        dx = np.maximum(np.linalg.norm(front[..., :2] - hind[..., :2], axis=-1), 1e-3)
        return np.clip(-self.pitch_gain * np.arctan2(front[..., 2] - hind[..., 2], dx), -self.max_pitch, self.max_pitch)


#: The gait model every planner and the controller use.
GAIT = GaitModel()


# --- gait timings: how fast the controller executes a footstep --------------------------------
@dataclass(frozen=True)
class GaitParams:
    """Timing and execution knobs of the static crawl-gait controller (``littledog.controller``).

    None of these changes which stances the planner deems feasible (that is :class:`GaitModel`),
    so plans stay valid under every profile. ``GaitParams()`` is the default gait, the "fast"
    profile; ``GaitParams.profile(name)`` returns a named one (:data:`GAIT_PROFILES`), and
    ``"slow"`` is the gait of the first release (about 1 s per footstep, 2.5 cm/s on flat
    ground), kept so that older numbers reproduce exactly.

    Both pipelines share the trunk placement (a statically stable trunk position, reachable for
    every foot, for each swing) and differ in how they get there:

    * ``overlap=False`` (the slow profile): shift the trunk on a smoothstep profile at
      ``shift_speed``, hold ``settle_time``, lift the foot straight up, carry it across at the
      top, lower it straight down (at ``lift_speed`` / ``swing_speed``), search for ground.
    * ``overlap=True`` (the fast profile): the trunk moves on minimum-jerk (quintic) segments
      that start from its current position, velocity and acceleration (Flash and Hogan 1985),
      no faster than ``shift_accel`` peak acceleration and ``shift_speed`` mean speed, and
      slowed down until the zero-moment point of the cart-table model stays ``zmp_margin``
      inside the support polygon (four feet before lift-off, three after; Kajita et al. 2003;
      Kalakrishnan et al., ICRA 2010). The foot lifts as soon as the predicted centre of mass
      stays ``swing_margin`` inside the new support triangle for the rest of the move and the
      trunk's acceleration has dropped under ``swing_accel``, checked once more on the measured
      centre of mass, so the end of the shift overlaps the swing; during a swing the trunk
      already moves towards the next support triangle as far as the current one allows (the
      body shift overlapped with the end of the previous swing: Pongas, Mistry and Schaal, ICRA
      2007; Kalakrishnan et al. 2010). The foot follows a blended lift-carry-lower trajectory
      whose phases overlap by ``swing_blend`` where the height map shows the path clear
      (otherwise straight up, across, down), with durations scaled to the step's length and
      the obstacle under it (Rebula et al., ICRA 2007; Kolter, Rodgers and Ng, ICRA 2008).
      ``trunk_feedback`` pushes the commanded trunk against the servos' sag. ``pre_lift_reach``
      pulls a swing foot that is still down but out of the shifting trunk's reach towards home
      (its leg would otherwise freeze into a strut that the trunk rolls over). ``keep_feet_down``
      keeps the stance's four feet on the ground when the trunk rocks (a shank landing on the
      far edge of an obstacle just stepped over props the trunk up on its hind feet): a stance
      foot left hanging with no load is lowered until it touches, and the resync of the stance
      before a footstep does not adopt a foot that is in the air as its target.
      ``placement_slack`` lets the trunk stay where it is for the next footstep when that is
      stable and within the slack the body-path level left around the plan's body point.
      ``refine_edge_footholds`` moves a planned foothold that lies on a terrain edge (the 1 cm
      slope between two levels of the height map, which a foot sphere slides down) to the
      nearest flat vertex within 2 cm at the planned height (a local adjustment at execution;
      the plan's choice of surface stays).
    """

    control_decimation: int = 3  #: physics steps per control tick (12 ms at 4 ms: 83 Hz; a 0.15 s swing needs more than 50 Hz)
    stability_margin: float = 0.022  #: m the centre of mass aims to keep inside the support triangle where reach allows (>= STANCE_MARGIN)
    shift_speed: float = 0.3  #: m/s, mean trunk speed of a shift at most
    min_shift_time: float = 0.08  #: s, shortest trunk move
    settle_time: float = 0.0  #: s held after the shift before the foot lifts
    swing_clearance: float = 0.03  #: m above the highest terrain under the swing path (>= GaitModel.min_swing_clearance)
    lift_speed: float = 0.6  #: m/s mean vertical foot speed
    swing_speed: float = 1.2  #: m/s mean horizontal foot speed
    search_depth: float = 0.03  #: m below the planned height searched for ground
    search_speed: float = 0.12  #: m/s while searching for touchdown
    touch_force: float = 1.0  #: N on the touch sensor that counts as touchdown
    preload: float = 0.004  #: m the new stance foot is pushed below its touchdown height (the servo's lag leaves a foot commanded onto the ground lightly loaded: 4 mm slip less than the first release's 2 mm, which the slow profile keeps)
    adjust_footholds: bool = True  #: pull a foothold towards home when no stable trunk position reaches it (off: execute as planned and fall)
    use_com: bool = True  #: balance the centre of mass (measured, and predicted as the trunk moves) rather than the trunk centre
    resync_stance: bool = True  #: re-read the stance feet before each footstep (else keep touchdown points)
    trunk_feedback: float = 0.5  #: gain on the trunk's horizontal tracking error (0: open loop)
    max_feedback: float = 0.02  #: m, bound on that correction
    heading_from_feet: bool = False  #: turn the trunk towards front-minus-hind feet; off: keep the start heading (the planners' body paths carry no heading, and staggered sideways stances would swing the yaw)
    overlap: bool = True  #: the overlapped pipeline (see the class docstring); False: the slow sequential one
    shift_accel: float = 3.0  #: m/s^2, peak trunk acceleration of a minimum-jerk move (overlap only)
    swing_accel: float = 2.0  #: m/s^2, largest trunk acceleration left once a foot is in the air (overlap only)
    swing_margin: float = 0.022  #: m the centre of mass keeps inside the support triangle from lift-off to touchdown (overlap only; >= STANCE_MARGIN)
    zmp_margin: float = 0.01  #: m the zero-moment point of a trunk move keeps inside the support polygon (overlap only)
    swing_blend: float = 0.5  #: share of the lift (and of the lowering) during which the foot already moves horizontally (overlap only)
    pre_lift_reach: bool = True  #: a swing foot still down that the shifting trunk leaves out of reach goes towards home (a gentle early lift) instead of its leg freezing (off in the slow profile)
    keep_feet_down: bool = True  #: keep the stance on the ground: a stance foot hanging above the height map with no load is lowered at ``reground_speed`` until it touches, and the resync before a footstep keeps the target of a foot that is in the air (off in the slow profile)
    reground_speed: float = 0.1  #: m/s at which a hanging stance foot's target goes down (``keep_feet_down``)
    placement_slack: bool = True  #: search a footstep's trunk placement from the commanded trunk's position kept within the body-path level's margin (:data:`BODY_PATH_TRUNK_MARGIN`, along x and y) of the plan's body point, rather than from the body point itself: the body-path level checked that whole box clear of the terrain, and a trunk already stable there need not move (off in the slow profile)
    refine_edge_footholds: bool = True  #: move a planned foothold that lies on a terrain edge (a 1 cm slope between two levels, which a foot sphere slides down) to the nearest flat vertex within 2 cm at the planned height (``controller.refine_foothold``; off in the slow profile)

    def __post_init__(self) -> None:
        if not (isinstance(self.control_decimation, int) and self.control_decimation >= 1):
            raise ValueError(f"control_decimation must be an int >= 1, got {self.control_decimation!r}")
        for name in ("shift_speed", "lift_speed", "swing_speed", "search_speed", "shift_accel", "swing_accel",
                     "reground_speed"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)!r}")
        for name in ("stability_margin", "swing_margin"):
            if not getattr(self, name) >= STANCE_MARGIN:
                raise ValueError(f"{name} must be >= STANCE_MARGIN = {STANCE_MARGIN} m, got {getattr(self, name)!r}")
        if not self.swing_clearance >= GAIT.min_swing_clearance:
            raise ValueError(f"swing_clearance must be >= GaitModel.min_swing_clearance = {GAIT.min_swing_clearance} m, "
                             f"got {self.swing_clearance!r}")
        for name in ("min_shift_time", "settle_time", "search_depth", "touch_force", "preload", "max_feedback",
                     "trunk_feedback", "zmp_margin"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)!r}")
        if not 0.0 <= self.swing_blend < 1.0:
            raise ValueError(f"swing_blend must be in [0, 1), got {self.swing_blend!r}")

    @classmethod
    def profile(cls, name: str, **overrides) -> "GaitParams":
        """The named profile (``GAIT_PROFILES``), with any field overridden by keyword."""
        if name not in GAIT_PROFILES:
            raise ValueError(f"unknown gait profile {name!r}; expected one of {sorted(GAIT_PROFILES)}")
        return replace(GAIT_PROFILES[name], **overrides)


#: Named gait profiles. "fast": the default, ``GaitParams()``. "slow": the first release's gait
#: (sequential shift, settle, lift, carry, lower at 50 Hz; about 1 s per footstep, 2.5 cm/s on
#: flat ground) with exactly its numbers, so that crossings made before the fast gait reproduce.
GAIT_PROFILES: Mapping[str, GaitParams] = MappingProxyType({
    "fast": GaitParams(),
    "slow": GaitParams(
        control_decimation=5, stability_margin=0.04, shift_speed=0.15, min_shift_time=0.12, settle_time=0.2,
        swing_clearance=0.03, lift_speed=0.4, swing_speed=0.6, use_com=False, trunk_feedback=0.0, overlap=False,
        swing_blend=0.0, pre_lift_reach=False, keep_feet_down=False, placement_slack=False, preload=0.002,
        refine_edge_footholds=False,
    ),
})
