"""The base every learner shares (re-exported by :mod:`hal_learn.learner`).

Kept in a module with no imports, so that the maths modules (``hal_learn.maxent``) stay light.
"""

from __future__ import annotations

from typing import Any

__all__ = ["FittedWeights"]


class FittedWeights:
    """What every learner shares after ``fit``: its record in ``result_`` and the weights ``w_``.

    A base class (one level, as the house keeps it) so the four learners do not each carry the
    same property; each sets ``self.result_`` to its own record type, which has a ``w``.
    """

    result_: Any = None

    @property
    def w_(self):
        """The learned weights (numpy array); RuntimeError before fit()."""
        if self.result_ is None:
            raise RuntimeError("call fit() first")
        return self.result_.w
