"""LittleDog in MuJoCo: the joint level of the quadruped hierarchy (paper Section 4.2).

``model`` builds the robot over a heightfield board, ``controller`` is the static crawl gait
that executes footstep plans (``run_plan``), ``envs`` holds ``hal/LittleDogCrossing-v0`` and
``hal/LittleDogJoints-v0``, and ``render`` draws frames and Figure-4-style image strips.
Importing this package needs MuJoCo but no GL context; rendering asks for one lazily.
"""

from .controller import (
    CrawlController,
    CrossingResult,
    Footstep,
    GaitParams,
    as_footsteps,
    fall_reason,
    nominal_footsteps,
    run_plan,
)
from .model import LittleDogSim, build_model, build_spec, heightfield_data

__all__ = [
    "CrawlController",
    "CrossingResult",
    "Footstep",
    "GaitParams",
    "LittleDogSim",
    "as_footsteps",
    "build_model",
    "build_spec",
    "fall_reason",
    "heightfield_data",
    "nominal_footsteps",
    "run_plan",
]
