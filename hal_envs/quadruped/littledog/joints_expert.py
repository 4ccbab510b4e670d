"""The crawl gait as a policy of ``hal/LittleDogJoints-v0``: joint targets through ``env.step``.

The Joints env holds an action's 12 joint targets for ``frame_skip`` physics steps; the crawl
controller (``controller.CrawlController``) writes joint targets once per control period of
``GaitParams.control_decimation`` physics steps. With the two equal, the controller bound to the
env's own simulator is a policy of the env: each call runs one ``CrawlController.act()`` (phase
update and joint targets, no physics), and the env's step is the control period's physics. The
targets leave as the env's normalised action (``[-1, 1]`` over each joint's range), so the episode
is an ordinary Gymnasium rollout that any recorder (``hal_learn.datasets``, Minari) can keep and
any replay of its actions reproduces.

The default gait is the fast profile with ``control_decimation = frame_skip`` (5 physics steps,
20 ms, at the env's default): on the flat board it crosses at 6.0 cm/s without a fall or a slip
(the fast profile's own 12 ms period gives 6.3 cm/s; ``frame_skip=3`` runs that one).
"""

from __future__ import annotations

from typing import Any, Optional, Sequence

import numpy as np

from hal_envs.quadruped.robot import GaitParams

from .controller import CrawlController, nominal_footsteps
from .envs import LittleDogJointsEnv

__all__ = ["JointsExpert"]


class JointsExpert:
    """``policy(observation, info) -> action`` for a ``hal/LittleDogJoints-v0`` env.

    ``footsteps``: the plan (anything ``controller.as_footsteps`` takes, a planner's
    ``CrossingPlan`` included); default ``nominal_footsteps`` of the board the episode runs on.
    ``params``: the gait; default the fast profile at ``control_decimation = env.frame_skip``;
    a gait whose period differs from the env's ``dt`` is refused. Call it once per env step,
    first right after ``reset``: a call that finds the simulator's clock not one ``dt`` past the
    previous call's (a reset) binds a new controller to the episode. ``controller`` is the current
    one (its ``events``, ``footsteps_done`` and ``fallen`` report the crossing).
    """

    def __init__(self, env, footsteps: Optional[Sequence] = None, params: Optional[GaitParams] = None):
        joints = getattr(env, "unwrapped", env)
        if not isinstance(joints, LittleDogJointsEnv):
            raise ValueError(f"env must be a hal/LittleDogJoints-v0 env (LittleDogJointsEnv), got {type(joints).__name__}")
        if params is None:
            params = GaitParams.profile("fast", control_decimation=joints.frame_skip)
        if not isinstance(params, GaitParams):
            raise ValueError(f"params must be a GaitParams, got {type(params).__name__}")
        if params.control_decimation != joints.frame_skip:
            raise ValueError(f"params.control_decimation ({params.control_decimation}) must equal the env's frame_skip "
                             f"({joints.frame_skip}): the controller's period is the env's dt")
        self.env = joints
        self.params = params
        self.footsteps = footsteps
        self.controller: Optional[CrawlController] = None
        self._t_last = -np.inf

    def _new_episode(self) -> None:
        env = self.env
        steps = nominal_footsteps(env.board) if self.footsteps is None else self.footsteps
        self.controller = CrawlController(env.sim, steps, self.params)
        self.controller.fall_tilt = env.fall_tilt

    def __call__(self, observation: Any = None, info: Any = None) -> np.ndarray:
        sim = self.env.sim
        t = sim.time
        if self.controller is None or abs(t - (self._t_last + self.env.dt)) > 1e-9:
            self._new_episode()
        else:
            self.controller.check_events()  # the env's step was the last period's physics
        self.controller.act()
        self._t_last = t
        # act() wrote the targets to ctrl; the env's step overwrites them with the action's
        return np.clip(self.env.action_of(sim.data.ctrl), -1.0, 1.0)
