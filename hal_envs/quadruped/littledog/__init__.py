"""LittleDog in MuJoCo: the joint level of the quadruped hierarchy (paper Section 4.2).

``model`` builds the robot (``hal_envs.quadruped.robot``) over a heightfield board,
``controller`` is the static crawl gait that executes footsteps, ``rollout`` runs whole plans
(``run_plan``) and pictures them (``render_crossing``), ``envs`` holds
``hal/LittleDogCrossing-v0`` and ``hal/LittleDogJoints-v0``, ``joints_expert`` drives the
Joints env with the crawl gait through its own steps, and ``render`` draws frames and
Figure-4-style image strips.
Importing this package needs MuJoCo but no GL context; rendering asks for one lazily.
"""

from hal_envs.quadruped.robot import GAIT_PROFILES, GaitParams

from .controller import CrawlController, Footstep, as_footsteps, fall_reason, nominal_footsteps
from .model import LittleDogSim, build_model, build_spec, heightfield_data
from .rollout import CrossingResult, render_crossing, run_plan

__all__ = [
    "CrawlController",
    "CrossingResult",
    "Footstep",
    "GAIT_PROFILES",
    "GaitParams",
    "LittleDogSim",
    "as_footsteps",
    "build_model",
    "build_spec",
    "fall_reason",
    "heightfield_data",
    "nominal_footsteps",
    "render_crossing",
    "run_plan",
]
