"""The board registry: the one place where names become boards.

Every quadruped env (``hal/Footstep-v0``, ``hal/BodyPath-v0``, ``hal/LittleDogCrossing-v0``,
``hal/LittleDogJoints-v0``), the ``hal`` command line and the experiments resolve a ``board``
argument here, so they accept the same names:

==================================  =======================================================
``"flat"``                          :func:`~.terrain.flat_board`, the gait's sanity check
``"training"``                      :func:`~.terrain.training_board` (the paper's easier board)
``"testing"``                       :func:`~.terrain.testing_board` (the harder one)
``"procedural-<seed>"``             :func:`~.terrain.procedural_board` at ``TESTING_DIFFICULTY``
``"procedural-<seed>-<difficulty>"``  the same at a difficulty in [0, 1], e.g. ``"procedural-7-0.50"``
==================================  =======================================================

A :class:`~.terrain.Board` passes through unchanged. A procedural board's own ``name`` is its
``"procedural-<seed>-<difficulty>"`` spelling, so ``get_board(b.name)`` rebuilds it.

The three fixed boards are built once per process and shared: a board is immutable, and sharing
it lets the per-board caches (terrain features, the body-path MDP) serve every env and planner
that names it. Procedural boards are built afresh on each call, so a sweep over hundreds of
seeds keeps none of them alive.
"""

from __future__ import annotations

import re
from functools import lru_cache
from typing import Sequence

from .terrain import TESTING_DIFFICULTY, Board, flat_board, procedural_board, testing_board, training_board

__all__ = ["BOARD_NAMES", "get_board", "board_names_help"]

#: The accepted spellings, as shown in error messages and ``--help``.
BOARD_NAMES: tuple[str, ...] = ("flat", "training", "testing", "procedural-<seed>", "procedural-<seed>-<difficulty>")

_FIXED = {"flat": flat_board, "training": training_board, "testing": testing_board}
_PROCEDURAL = re.compile(r"procedural-(?P<seed>\d+)(?:-(?P<difficulty>\d+(?:\.\d*)?|\.\d+))?")


def board_names_help(also: Sequence[str] = ()) -> str:
    """``'flat', 'training', ... or a Board`` for error messages and help texts."""
    names = [*(f"{n!r}" for n in BOARD_NAMES), *(f"{n!r}" for n in also)]
    return ", ".join(names) + " or a Board"


@lru_cache(maxsize=None)
def _fixed(name: str) -> Board:
    return _FIXED[name]()


def get_board(spec: str | Board, *, argument: str = "board", also: Sequence[str] = ()) -> Board:
    """The board a name stands for (see the module docstring), or ``spec`` if it is a Board.

    ``argument`` is the name of the caller's parameter, for the error message; ``also`` lists
    names the caller handles itself (e.g. Footstep-v0's ``"procedural"``, a new board per reset),
    which the message then mentions too.
    """
    if isinstance(spec, Board):
        return spec
    if not isinstance(spec, str):
        raise ValueError(f"{argument} must be {board_names_help(also)}, got a {type(spec).__name__}")
    if spec in _FIXED:
        return _fixed(spec)
    m = _PROCEDURAL.fullmatch(spec)
    if m is None:
        raise ValueError(f"{argument} must be {board_names_help(also)}, got {spec!r}")
    difficulty = TESTING_DIFFICULTY if m["difficulty"] is None else float(m["difficulty"])
    if not 0.0 <= difficulty <= 1.0:
        raise ValueError(f"{argument} {spec!r}: the difficulty must lie in [0, 1], got {difficulty}")
    return procedural_board(int(m["seed"]), difficulty)
