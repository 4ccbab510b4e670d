"""Which OpenGL backend MuJoCo renders with, chosen before MuJoCo first sets it up.

MuJoCo's Python bindings read ``MUJOCO_GL`` once, when ``mujoco`` is first imported, and bind
``mujoco.GLContext`` to GLFW (a window system), EGL (headless, GPU or Mesa) or OSMesa
(software). On a machine without a display GLFW cannot open a context, and ``render()`` then
fails deep inside MuJoCo ("an OpenGL platform library has not been loaded into this process").
So, as dm_control does, we pick EGL when there is no display and the user has not chosen:
:func:`choose_backend` runs when ``hal_envs`` is imported, before any of our modules imports
``mujoco``. An explicit ``MUJOCO_GL`` is never overridden. When rendering still fails
(``mujoco`` was imported before ``hal_envs``, or the chosen backend is missing),
:func:`render_error` turns MuJoCo's error into one that names ``MUJOCO_GL`` and what to set.
"""

from __future__ import annotations

import os
import sys

__all__ = ["choose_backend", "chosen_backend", "render_error"]

#: What :func:`choose_backend` did: "egl" when it set MUJOCO_GL, "" when it left it alone.
_CHOSEN = ""
#: Whether ``mujoco`` had already been imported (so its backend was fixed) when we looked.
_MUJOCO_ALREADY_IMPORTED = False


def _has_display(environ) -> bool:
    return bool(environ.get("DISPLAY") or environ.get("WAYLAND_DISPLAY"))


def choose_backend(environ=None, platform: str | None = None, modules=None) -> str:
    """Set ``MUJOCO_GL=egl`` when it is unset, there is no display and we run on Linux.

    Returns the backend set ("egl"), or "" when nothing was changed (MUJOCO_GL already set, a
    display present, not Linux, or ``mujoco`` already imported: then it is too late to choose,
    and a failing render says so). The arguments default to ``os.environ``, ``sys.platform``
    and ``sys.modules`` (tests pass their own).
    """
    global _CHOSEN, _MUJOCO_ALREADY_IMPORTED
    environ = os.environ if environ is None else environ
    platform = sys.platform if platform is None else platform
    modules = sys.modules if modules is None else modules
    if "MUJOCO_GL" in environ or not platform.startswith("linux") or _has_display(environ):
        return ""
    if "mujoco" in modules:
        if environ is os.environ:
            _MUJOCO_ALREADY_IMPORTED = True
        return ""
    environ["MUJOCO_GL"] = "egl"
    if environ is os.environ:
        _CHOSEN = "egl"
    return "egl"


def chosen_backend() -> str:
    """"egl" if importing ``hal_envs`` set MUJOCO_GL, else ""."""
    return _CHOSEN


def render_error(exc: BaseException) -> RuntimeError:
    """A RuntimeError for a failed MuJoCo render that names ``MUJOCO_GL`` and the fix."""
    value = os.environ.get("MUJOCO_GL")
    if _CHOSEN and value == _CHOSEN:
        how = f"MUJOCO_GL={value!r} was chosen by hal_envs because no display was found"
    elif value is not None:
        how = f"MUJOCO_GL={value!r} is set in the environment"
    elif _MUJOCO_ALREADY_IMPORTED:
        how = ("MUJOCO_GL is unset and mujoco was imported before hal_envs, so hal_envs could not choose a "
               "headless backend")
    else:
        how = "MUJOCO_GL is unset"
    return RuntimeError(
        f"MuJoCo could not render: {exc}. {how}. Without a display, set MUJOCO_GL=egl (a GPU or Mesa's EGL) "
        "or MUJOCO_GL=osmesa (software) before importing mujoco or hal_envs; with a display, MUJOCO_GL=glfw."
    )
