"""Shared test set-up: offscreen MuJoCo rendering and a fast hypothesis profile."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

from hypothesis import settings  # noqa: E402

settings.register_profile("ci", max_examples=30, deadline=None)
settings.register_profile("dev", max_examples=15, deadline=None)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))
