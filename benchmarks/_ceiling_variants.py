"""Controller variants measured against the expert ceiling (issue 11 point 5) and not merged.

Each is a ``CrawlController`` subclass that changes one thing; ``expert_ceiling.py --variant
NAME`` walks the expert's plans with it, so a finding recorded in the README or on the issue can
be rerun. They live here, beside the benchmark, because none of them raised the ceiling beyond
the rollout's own start-shift noise (``--start-y-mm 0,1,-1``); the default gait is unchanged.

* ``leg-clear-swing``: falls on development boards often begin with the swing leg's shank
  landing on the far edge of an obstacle it has just stepped over (MuJoCo contacts of the
  thigh and shank geoms in the last 3 s before 4 of 6 falls on 3100-3139). The controller's
  swing check looks at the foot sphere only; this variant also samples the whole leg
  (``kinematics.leg_terrain_collision_body``, the planner's stance collision test) along the
  blended swing at the trunk's commanded poses, and takes the most blended shape that keeps the
  leg clear, raising the swing's top by 2 or 4 cm if none does.
* ``grounded-resync``: before each footstep the default gait re-reads the stance feet
  (``GaitParams.resync_stance``); while the trunk rocks, a stance foot can be in the air at that
  moment and its airborne position becomes its target. This variant keeps the previous target
  of a foot more than 5 mm above the height map.
* ``reground``: ``grounded-resync`` plus a stance foot that hangs more than 8 mm above the height
  map with no load on its touch sensor has its target lowered at 0.1 m/s (to 1 cm below the
  ground at most) until it touches, so the stance keeps four feet on the ground.
"""

from __future__ import annotations

import contextlib
import math
from typing import Iterator

import numpy as np

from hal_envs.quadruped import kinematics as K
from hal_envs.quadruped.littledog import controller as C
from hal_envs.quadruped.littledog import rollout

LEG_SAMPLES = 20  # points of a swing at which the leg is checked
SWING_RAISES = (0.0, 0.02, 0.04)  # m added to the swing's top when no blend keeps the leg clear
AIR_TOLERANCE = 0.005  # m above the height map from which a stance foot counts as in the air (resync)
HANG = 0.008  # m above the height map from which an unloaded stance foot is lowered (reground)
REGROUND_SPEED = 0.1  # m/s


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


class GroundedResync(C.CrawlController):
    """Resync before each footstep only the stance feet that are on the ground."""

    def _begin_step(self) -> None:
        p = self.params
        if not p.resync_stance:
            super()._begin_step()
            return
        meas = self.sim.data.geom_xpos[self.sim.idx.foot_geoms]
        ground = K.terrain_height(self.sim.board, meas[:, 0], meas[:, 1]) + K.FOOT_RADIUS
        down = meas[:, 2] - ground <= AIR_TOLERANCE
        self.feet[down, :2] = meas[down, :2]
        self.feet[down, 2] = meas[down, 2] - p.preload
        self.params = C.GaitParams.profile("fast", **{**vars(p), "resync_stance": False})
        try:
            super()._begin_step()
        finally:
            self.params = p


class Reground(GroundedResync):
    """``GroundedResync``, and an unloaded stance foot hanging above the ground is lowered until it touches."""

    def check_events(self) -> None:
        super().check_events()
        if self.fallen:
            return
        d, idx = self.sim.data, self.sim.idx
        meas, touch = d.geom_xpos[idx.foot_geoms], d.sensordata[idx.touch_adr]
        changed = False
        for leg in range(4):
            if leg == self.swing_leg:
                continue
            ground = float(K.terrain_height(self.sim.board, meas[leg, 0], meas[leg, 1])) + K.FOOT_RADIUS
            if meas[leg, 2] - ground > HANG and touch[leg] <= 0.0:
                floor = ground - self.params.preload - 0.01
                if self.feet[leg, 2] > floor:
                    self.feet[leg, 2] = max(floor, self.feet[leg, 2] - REGROUND_SPEED * self._dt)
                    changed = True
        if changed:
            self._stance_version += 1  # the joint-target cache keys on it


VARIANTS = {"leg-clear-swing": LegClearSwing, "grounded-resync": GroundedResync, "reground": Reground}


@contextlib.contextmanager
def controller_variant(name: str) -> Iterator[None]:
    """``rollout.run_plan`` drives the named variant inside the block (benchmark use only)."""
    if name == "default":
        yield
        return
    saved = rollout.CrawlController
    rollout.CrawlController = VARIANTS[name]
    try:
        yield
    finally:
        rollout.CrawlController = saved
