"""Controller variants measured against the expert ceiling (issue 11 point 5).

Each is a ``CrawlController`` subclass that changes one thing; ``expert_ceiling.py --variant
NAME`` walks the expert's plans with it, so a finding recorded in the README or on the issue can
be rerun against the default gait on the same boards and starts (``--start-y-mm 0,1,-1``: a
difference has to stand out of the rollout's own start-shift noise).

* ``leg-clear-swing``: falls on development boards often begin with the swing leg's shank
  landing on the far edge of an obstacle it has just stepped over (MuJoCo contacts of the
  thigh and shank geoms in the last 3 s before 4 of 6 falls on 3100-3139). The controller's
  swing check looks at the foot sphere only; this variant also samples the whole leg
  (``kinematics.leg_terrain_collision_body``, the planner's stance collision test) along the
  blended swing at the trunk's commanded poses, and takes the most blended shape that keeps the
  leg clear, raising the swing's top by 2 or 4 cm if none does: 70 of 100 on 3100-3199 at 1.0
  against 71 (measured on the gait before ``keep_feet_down``), so not merged.
* ``feet-not-kept-down``: the default gait as it was before ``GaitParams.keep_feet_down``
  (measured here as the variants ``grounded-resync``, 71 of 100, and ``reground``, 220 of 300
  from three starts against 216 on 3100-3199 and 228 against 215 on 8000-8099, and merged): the
  resync before each footstep adopts a stance foot that the rocking trunk has lifted as its
  target, and nothing lowers a stance foot left hanging. It stays here so that the comparison
  can be rerun.
* ``placement-from-body-point``: the default gait as it was before ``GaitParams.placement_slack``
  (measured as the prototype ``place-near-trunk``, the same crossings board for board, and
  merged): each footstep's trunk placement is searched from the plan's body point, so the trunk
  swings fore and aft by 3-6 cm between footsteps even where it already stood stable within the
  slack the body-path level left it. With the slack, on the same plans and three starts:
  239 against 220 of 300 on 3100-3199 at 1.0 (p = 0.023), 234 against 228 on 8000-8099
  (p = 0.47), 282 against 284 on 2000-2099 and 282 against 280 on 7000-7099 at 0.75.
* ``preload-2mm``: the default gait as it was before ``GaitParams.preload`` went from 2 to 4 mm
  (a new stance foot commanded 4 mm below its touchdown height). Chosen among seven one-knob
  changes walked on 3100-3199 and 8000-8099 at 1.0 from one start (stability and swing margins
  2.5 cm, trunk feedback 0.25 and 0.75, zero-moment margin 1.5 cm, preload 4 mm, swing
  clearance 4 cm, reground speed 0.2 m/s: 153-163 of 200 against 153), then checked from three
  starts: 255 against 239 of 300 on 3100-3199 (p = 0.020), 235 against 234 on 8000-8099, 285
  against 282 and 288 against 282 at 0.75 (2000-2099, 7000-7099); slips 3 354 against 4 066 over
  the four; the default weights' plans on 7000-7099 77 against 74 of 100.
* ``footholds-as-planned``: the default gait as it was before ``GaitParams.refine_edge_footholds``
  (measured as a prototype that refined the popped footstep the same way, the same crossings on
  the 8 boards checked): the foot is put down where the plan says even where that is a terrain
  edge (a 1 cm slope between two levels of the height map). With the refinement, same plans,
  three starts: 262 against 255 of 300 on 3100-3199 and 243 against 235 on 8000-8099 at 1.0,
  291 against 285 on 2000-2099 and 288 against 288 on 7000-7099 at 0.75 (there no run
  changed); 24 runs crossed only with it and 3 only without (exact McNemar p = 5e-5), and
  1 145 of the 1 200 runs end with the same crossing time and slips.
* ``attitude-feedback`` and ``attitude-feedback-0.3``: of the 15 falls on 3100-3199 at 1.0 (one
  start) 12 are a tilt past 0.6 rad and 3 the trunk touching the terrain; 9 begin (the tilt first
  past 0.12 rad) while the trunk shifts with four feet down, 6 with a foot in the air, and in
  the shift the trunk rocks onto two feet while a stance foot rises with it, because the legs
  are solved for the commanded, level trunk. These variants solve them for a pose that follows
  the measured roll and pitch error (gain 1: the stance feet stay on their world targets; gain
  0.3: a third of the tilt). Gain 1, one start: 71 of 100 against 85 on 3100-3199 and 72 against
  81 on 8000-8099 (slips 643 against 397 on 3100-3199 in a prototype inside the kernel, which
  crossed the same 71); gain 0.3, three starts: 253 against 262 of 300 on 3100-3199 and 244
  against 243 on 8000-8099 (McNemar p = 0.12 and 1). Not merged. (Measured on the greedy
  expert's plans, before ``expert.BACKTRACK_STEPS``; on the plans since, gain 1 from one start:
  70 against 85 on 3100-3199.)
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
from typing import Callable, Iterator

import numpy as np

from hal_envs.quadruped import kinematics as K
from hal_envs.quadruped.littledog import controller as C
from hal_envs.quadruped.littledog import rollout

LEG_SAMPLES = 20  # points of a swing at which the leg is checked
SWING_RAISES = (0.0, 0.02, 0.04)  # m added to the swing's top when no blend keeps the leg clear


class LegClearSwing(C.CrawlController):
    """The blended swing chosen so that the whole swing leg clears the height map."""

    def _leg_hits(self, shape: tuple) -> int:
        """Samples of the swing at which the leg (thigh, shank) comes within the planner's collision
        clearance of the terrain, the trunk at its commanded pose for that instant."""
        saved = self._swing_shape
        self._swing_shape = shape
        t0 = self.sim.time
        taus = np.linspace(0.0, shape[6], LEG_SAMPLES + 2)[1:-1]
        feet = np.array([self._swing_at(float(tau)) for tau in taus])
        self._swing_shape = saved
        rots, origins = [], []
        for tau in taus:
            x, y, z, pitch, yaw = self._body_state(t0 + float(tau))[0]
            pose = K.BodyPose(x, y, z, yaw=yaw, pitch=pitch)
            rots.append(pose.rotation())
            origins.append(pose.position)
        rot, origin = np.array(rots), np.array(origins)
        body = np.einsum("kji,kj->ki", rot, feet - origin)[:, None, :]
        reach = np.all(np.isfinite(K.inverse_kinematics(self.swing_leg, body)), axis=-1)
        hit = K.leg_terrain_collision_body(self.sim.board, rot, origin, self.swing_leg, body)
        return int(np.sum(hit & reach))  # an unreachable sample is the IK fallback's business, not a collision

    def _begin_step_swing(self) -> None:
        super()._begin_step_swing()
        best = (self._leg_hits(self._swing_shape), self._swing_shape)
        if best[0] == 0:
            return
        p = self.params
        start, goal = np.array(self._swing_start), np.array(self._goal)
        top0, aim, t_up0 = self._swing_shape[:3]
        t_h = max(math.hypot(goal[0] - start[0], goal[1] - start[1]) / p.swing_speed, self._dt)
        for dz in SWING_RAISES:
            top = top0 + dz
            t_up = max(t_up0, (top - start[2]) / p.lift_speed, self._dt)
            t_dn = max((top - aim) / p.lift_speed, self._dt)
            for beta in (p.swing_blend, 0.5 * p.swing_blend, 0.0):
                T = max((1.0 - beta) * (t_up + t_dn) + t_h, t_up + t_dn)
                shape = (float(top), aim, t_up, t_dn, (1.0 - beta) * t_up, T - (1.0 - beta) * t_dn, T)
                if beta > 0.0 and not self._swing_clears(start, goal, shape):
                    continue
                hits = self._leg_hits(shape)
                if hits < best[0]:
                    best = (hits, shape)
                if hits == 0:
                    break
            if best[0] == 0:
                break
        self._swing_shape = best[1]
        self._swing_rows[:7] = best[1]


class AttitudeFeedback(C.CrawlController):
    """Joint targets solved for a trunk pose that follows the measured roll and pitch by ``GAIN``.

    The gait solves the legs' inverse kinematics for the commanded trunk pose (no roll, the gait
    model's pitch), so when the real trunk rocks the stance feet move with it. Here the pose the
    legs are solved for takes ``GAIN`` times the measured roll and ``GAIN`` times the measured
    pitch's error (each bounded by ``LIMIT``, in ``STEP`` steps): at gain 1 the stance feet stay
    on their world targets however the trunk tilts, and above 1 the legs on the rising side push
    down. The gait's own kernel has no roll, so the tick runs in Python (``fast_tick = False``, the
    same motion bit for bit) and the targets are turned about the trunk so that the gait's solver,
    fed them, returns the legs for the tilted pose.
    """

    GAIN = 1.0
    LIMIT = 0.1  # rad
    STEP = 0.002  # rad: a still trunk keeps the solver's cache

    def __init__(self, sim, footsteps=(), params: C.GaitParams = C.GaitParams()):
        super().__init__(sim, footsteps, params)
        self.fast_tick = False

    def _correction(self, v: float) -> float:
        v = max(-self.LIMIT, min(self.LIMIT, self.GAIN * v))
        return round(v / self.STEP) * self.STEP

    def joint_targets(self) -> np.ndarray:
        measured_roll, measured_pitch, _ = self.sim.body_rpy()
        z, pitch, yaw = self.body[2:]
        roll = self._correction(float(measured_roll))
        d_pitch = self._correction(float(measured_pitch) - pitch)
        if roll == 0.0 and d_pitch == 0.0:
            return super().joint_targets()
        x, y = self._fed_back_xy()  # the trunk centre the gait's solver uses
        rot = K.BodyPose(0.0, 0.0, 0.0, yaw=yaw, pitch=pitch + d_pitch).rotation()
        turn = rot @ K.BodyPose(0.0, 0.0, 0.0, roll=roll).rotation().T @ rot.T
        centre = np.array([x, y, z])
        body, feet, swing = list(self.body), self.feet.copy(), list(self.swing_pos)
        self.body[3] = pitch + d_pitch
        self.feet[:] = centre + (feet - centre) @ turn.T
        self.swing_pos = (centre + turn @ (np.asarray(swing, dtype=float) - centre)).tolist()
        self._last_key[:] = np.nan  # the turned targets are new to the solver's cache
        try:
            return super().joint_targets()
        finally:
            self.body, self.swing_pos = body, swing
            self.feet[:] = feet


class AttitudeFeedbackSoft(AttitudeFeedback):
    """``AttitudeFeedback`` at gain 0.3: the solved pose follows a third of the measured tilt."""

    GAIN = 0.3


def _gait_before(**fields):
    """A constructor of the default controller with ``fields`` of its params as they were before a
    merged change (whatever profile it is given): ``controller_variant`` and ``run_plan`` call it as
    they call ``CrawlController``."""

    def make(sim, footsteps=(), params: C.GaitParams = C.GaitParams()) -> C.CrawlController:
        return C.CrawlController(sim, footsteps, dataclasses.replace(params, **fields))

    return make


FeetNotKeptDown = _gait_before(keep_feet_down=False)
PlacementFromBodyPoint = _gait_before(placement_slack=False)
Preload2mm = _gait_before(preload=0.002)
FootholdsAsPlanned = _gait_before(refine_edge_footholds=False)


VARIANTS = {"leg-clear-swing": LegClearSwing, "feet-not-kept-down": FeetNotKeptDown,
            "placement-from-body-point": PlacementFromBodyPoint, "preload-2mm": Preload2mm,
            "footholds-as-planned": FootholdsAsPlanned, "attitude-feedback": AttitudeFeedback,
            "attitude-feedback-0.3": AttitudeFeedbackSoft}


CONTACT_GAP = 0.2  # s without contact after which a leg geom's next contact counts as a new one


def _recording(cls: Callable[..., C.CrawlController], log: list):
    """A constructor of ``cls`` whose controllers append, after each control period's events, every
    new contact of a leg's thigh or shank with the terrain to ``log`` as (time, geom, swing leg)."""

    def make(sim, footsteps=(), params: C.GaitParams = C.GaitParams()):
        ctrl = cls(sim, footsteps, params)
        check, legs, terrain, last = ctrl.check_events, sim.idx.leg_geoms, sim.idx.terrain_geoms, {}

        def check_events() -> None:
            check()
            d = sim.data
            for i in range(d.ncon):
                g1, g2 = int(d.contact[i].geom1), int(d.contact[i].geom2)
                g = g1 if g1 in legs else (g2 if g2 in legs else -1)
                if g >= 0 and (g1 in terrain or g2 in terrain):
                    if sim.time - last.get(g, -math.inf) > CONTACT_GAP:
                        log.append((round(float(sim.time), 3), g, int(ctrl.swing_leg)))
                    last[g] = sim.time

        ctrl.check_events = check_events  # tick() calls it through the instance
        return ctrl

    return make


@contextlib.contextmanager
def controller_variant(name: str, contacts: list | None = None) -> Iterator[None]:
    """``rollout.run_plan`` drives the named variant (or the default controller) inside the block,
    recording the legs' terrain contacts into ``contacts`` if given (benchmark use only)."""
    cls = C.CrawlController if name == "default" else VARIANTS[name]
    if name == "default" and contacts is None:
        yield
        return
    saved = rollout.CrawlController
    rollout.CrawlController = cls if contacts is None else _recording(cls, contacts)
    try:
        yield
    finally:
        rollout.CrawlController = saved
