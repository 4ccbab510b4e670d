"""Gymnasium environments for hierarchical apprenticeship learning.

Importing this package registers every environment id under the ``hal/`` namespace
(Gymnasium 1.x has no plugin entry points, so registration happens on import).
Entry points are strings, so importing ``hal_envs`` stays cheap: MuJoCo models and
terrain are only built when an environment is made.

The ground floor of the suite: nothing here imports ``hal_learn``, torch or SB3.

Importing this package also picks MuJoCo's headless OpenGL backend: when ``MUJOCO_GL`` is
unset and there is no display (no ``DISPLAY`` / ``WAYLAND_DISPLAY``, on Linux), it sets
``MUJOCO_GL=egl`` before anything imports ``mujoco`` (which reads the variable once, at its
own import). An explicit ``MUJOCO_GL`` always wins; see :mod:`hal_envs._gl`.
"""

from __future__ import annotations

from hal_envs._gl import choose_backend as _choose_gl_backend

_choose_gl_backend()  # before gymnasium or any of our modules can import mujoco

from gymnasium.envs.registration import register, registry  # noqa: E402

__all__ = ["ENV_IDS"]

#: Every environment id this package registers, in documentation order.
ENV_IDS: list[str] = []


def _register(env_id: str, entry_point: str, **kwargs) -> None:
    # Re-importing (e.g. importlib.reload in a notebook) must not warn about re-registration.
    if env_id not in registry:
        register(id=env_id, entry_point=entry_point, **kwargs)
    ENV_IDS.append(env_id)


# --- gridworld (paper Section 4.1) ------------------------------------------------------
_register("hal/MultiRoomGrid-v0", "hal_envs.gridworld.envs:MultiRoomGridEnv", max_episode_steps=2000)
_register("hal/RoomGrid-v0", "hal_envs.gridworld.envs:RoomGridEnv", max_episode_steps=200)

# --- quadruped planning MDPs (paper Section 4.2) -----------------------------------------
_register("hal/Footstep-v0", "hal_envs.quadruped.envs:FootstepEnv", max_episode_steps=400)
_register("hal/BodyPath-v0", "hal_envs.quadruped.envs:BodyPathEnv", max_episode_steps=1000)

# --- LittleDog in MuJoCo -----------------------------------------------------------------
_register("hal/LittleDogCrossing-v0", "hal_envs.quadruped.littledog.envs:LittleDogCrossingEnv", max_episode_steps=400)
_register("hal/LittleDogJoints-v0", "hal_envs.quadruped.littledog.envs:LittleDogJointsEnv", max_episode_steps=1000)
