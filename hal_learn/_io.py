"""Atomic file writes for the learning side: the ground floor's one implementation.

Whatever a user saves (advice, rewards, results, leaderboards) is either the old file or the
whole new one, never half-written; see :mod:`hal_envs._io` (``hal_envs`` cannot import
``hal_learn``, so the writer lives there and is re-exported here).
"""

from __future__ import annotations

from hal_envs._io import atomic_save, atomic_write_bytes, clean_stale_temps, npz_array, open_npz

__all__ = ["atomic_save", "atomic_write_bytes", "clean_stale_temps", "npz_array", "open_npz"]
