"""The step/reset/action contract every ``hal/`` environment keeps, in one place.

- **Episodes end.** ``step()`` before the first ``reset()``, or after a step that returned
  ``terminated`` or ``truncated`` (the env's own truncations included, e.g. a numerical
  blow-up), raises :class:`gymnasium.error.ResetNeeded` until ``reset()`` is called. The raw
  classes keep this too, not only ``gym.make``'s order-enforcing wrapper. (Truncation by the
  registry's ``TimeLimit`` wrapper happens outside the env; stepping past it is Gymnasium's
  business, as for every Gymnasium env.)
- **Discrete actions are integers.** A Python ``int``, a NumPy integer or a 0-d integer array
  in the space; ``bool``, floats (``1.7``, and ``1.0`` too), strings and other shapes raise a
  ValueError naming the action space.
- **Box actions are finite real arrays of the space's exact shape.** NaN, +-inf, ``None``,
  strings and other shapes (``(12, 1)`` for ``(12,)``) raise a ValueError naming the action
  space. Finite values outside the bounds are clipped to them (the one rule for out-of-range
  continuous actions, documented in each env's Action Space section).
- **Reset options are known keys.** An unknown key raises a ValueError listing the known ones.
- **render() without a render mode** warns (``gymnasium.logger.warn``, naming ``render_mode=``)
  and returns None, in every env: Gymnasium's own convention (CartPole, FrozenLake), so a
  training loop that calls ``render()`` unconditionally keeps running.
- **info has one set of keys.** ``reset`` returns the same keys as ``step``, each documented in
  the env's ``## Information`` section; a key without a value at reset (no reward was
  received, no foothold placed) holds its neutral value (0.0, False) or None.

Validation happens once, at ``step``/``reset``; the env's inner code trusts what it is given.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np
from gymnasium import logger, spaces
from gymnasium.error import ResetNeeded

__all__ = [
    "check_seed",
    "NOT_RESET",
    "check_running",
    "ended",
    "discrete_action",
    "box_action",
    "check_reset_options",
    "no_render_mode",
    "ResetNeeded",
]

#: The episode state before the first reset (a reason string; None means running).
NOT_RESET = "reset() has not been called yet"


def check_seed(value: Any, name: str) -> int:
    """A seed as a Python int >= 0 (what ``np.random.default_rng`` takes), or a ValueError
    naming it (floats, bools, strings and negative numbers are refused, not truncated)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)) or value < 0:
        raise ValueError(f"{name} must be a non-negative integer, got {value!r}")
    return int(value)


def check_running(end_reason: str | None, env_name: str) -> None:
    """Raise ResetNeeded unless an episode is running (``end_reason`` is None)."""
    if end_reason is None:
        return
    if end_reason == NOT_RESET:
        raise ResetNeeded(f"{env_name}: call reset() before step()")
    raise ResetNeeded(f"{env_name}: the episode has ended ({end_reason}); call reset() before step()")


def ended(terminated: bool, truncated: bool, detail: str = "") -> str | None:
    """The end reason a step's flags set (None while the episode runs)."""
    if not (terminated or truncated):
        return None
    why = "terminated" if terminated else "truncated"
    return f"{why}: {detail}" if detail else why


def discrete_action(action: Any, space: spaces.Discrete, env_name: str) -> int:
    """The action as a Python int in ``space``, or a ValueError naming the space."""
    if isinstance(action, (bool, np.bool_)):
        raise ValueError(f"{env_name}: action must be an integer in {space}, got the bool {action!r}")
    if isinstance(action, (int, np.integer)):
        a = int(action)
    elif isinstance(action, np.ndarray) and action.shape == () and action.dtype.kind in "iu":
        a = int(action)
    else:
        kind = type(action).__name__
        if isinstance(action, np.ndarray):
            kind = f"array of dtype {action.dtype} and shape {action.shape}"
        raise ValueError(f"{env_name}: action must be an integer in {space}, got {action!r:.60} ({kind})")
    if not space.start <= a < space.start + space.n:
        raise ValueError(f"{env_name}: action must be an integer in {space}, got {a}")
    return a


def box_action(action: Any, space: spaces.Box, env_name: str) -> np.ndarray:
    """The action as a float64 array clipped to ``space``'s bounds, or a ValueError naming it.

    Refused: anything that is not an array of real numbers of exactly ``space.shape`` (None,
    strings, bools, other shapes) and non-finite entries. Finite entries beyond the bounds are
    clipped to them.
    """
    if action is None or isinstance(action, (str, bytes)):
        raise ValueError(f"{env_name}: action must be a real array in {space}, got {action!r:.60}")
    try:
        arr = np.asarray(action)
    except (TypeError, ValueError) as exc:  # ragged lists and the like
        raise ValueError(f"{env_name}: action must be a real array in {space}, got {action!r:.60}: {exc}") from None
    if arr.dtype.kind not in "iuf":
        raise ValueError(f"{env_name}: action must be a real array in {space}, got dtype {arr.dtype}")
    if arr.shape != space.shape:
        raise ValueError(f"{env_name}: action must have shape {space.shape} for {space}, got shape {arr.shape}")
    arr = arr.astype(np.float64)
    bad = ~np.isfinite(arr)
    if bad.any():
        i = tuple(int(k) for k in np.argwhere(bad)[0])
        raise ValueError(f"{env_name}: action must be finite for {space}, got {arr[i]} at index {i}")
    return np.clip(arr, space.low, space.high)


def check_reset_options(options: Mapping[str, Any] | None, known: Iterable[str], env_name: str) -> dict[str, Any]:
    """``options`` as a dict, after refusing keys the env does not know."""
    if options is None:
        return {}
    if not isinstance(options, Mapping):
        raise ValueError(f"{env_name}: reset options must be a dict, got {type(options).__name__}")
    known = tuple(known)
    unknown = sorted(str(k) for k in options if k not in known)
    if unknown:
        allowed = ", ".join(repr(k) for k in known) if known else "none"
        raise ValueError(f"{env_name}: unknown reset options {unknown}; the known options are: {allowed}")
    return dict(options)


def no_render_mode(env_name: str) -> None:
    """What ``render()`` does without a render mode in every env: warn and return None."""
    logger.warn(
        f"{env_name}.render() was called without a render_mode; pass render_mode='rgb_array' "
        "(or another of metadata['render_modes']) to gym.make"
    )
    return None
