"""One cache for values computed from an object (a board, a world): :func:`per_object`.

Terrain maps, feature maps and the body-path MDP of a board cost tens to hundreds of
milliseconds and are read many times per plan, so each is computed once per object and kept
for as long as the object lives: the cache holds its keys weakly, so dropping a board drops its
maps. Keys are compared by identity (boards are frozen, ``eq=False`` dataclasses), which is
what makes a cached value safe: the object it was computed from cannot change.
"""

from __future__ import annotations

import functools
import weakref
from typing import Callable, TypeVar

__all__ = ["per_object"]

K = TypeVar("K")
V = TypeVar("V")


def per_object(fn: Callable[[K], V]) -> Callable[[K], V]:
    """Decorate a one-argument function so that its result is cached per argument object.

    The wrapper has ``cache_clear()`` and ``cache_len()`` (as ``functools.lru_cache`` has
    ``cache_clear``); the undecorated function is ``__wrapped__``.
    """
    cache: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()

    @functools.wraps(fn)
    def cached(obj: K) -> V:
        try:
            return cache[obj]
        except KeyError:
            value = cache[obj] = fn(obj)
            return value

    cached.cache_clear = cache.clear  # type: ignore[attr-defined]
    cached.cache_len = lambda: len(cache)  # type: ignore[attr-defined]
    return cached
