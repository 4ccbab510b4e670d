"""Small-sample statistics for leaderboards: intervals and paired tests, as pure functions.

A leaderboard that compares success rates on a few dozen boards must say how sure it is. Used by
Table 1 (``hal quadruped table1``):

- :func:`wilson_interval`: the Wilson score interval of a binomial proportion (Wilson 1927;
  Brown, Cai and DasGupta, Statistical Science 2001, recommend it over the Wald interval for
  small n and rates near 0 or 1);
- :func:`bootstrap_median_interval`: a percentile bootstrap interval of a median (Efron and
  Tibshirani 1993, ch. 13), drawn from an explicit seeded generator so the leaderboard is
  byte-identical run to run;
- :func:`mcnemar_exact`: McNemar's test of two conditions run on the same boards, exact form: the
  discordant boards (one crossed, the other not) are Binomial(b + c, 1/2) under the null of
  equal success rates (McNemar 1947; Fagerland, Lydersen and Laake, BMC Med. Res. Methodol.
  2013), via ``scipy.stats.binomtest``;
- :func:`holm_adjust`: Holm's step-down adjustment of a family of p-values (Holm 1979), so that
  "established at the 5% level" holds for all pairs of a table at once.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

__all__ = ["Z95", "wilson_interval", "bootstrap_median_interval", "mcnemar_exact", "holm_adjust"]

#: The standard normal quantile of a two-sided 95% interval.
Z95 = 1.959963984540054


def wilson_interval(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval (lo, hi) of a proportion successes / n.

    (p + z^2 / 2n -+ z sqrt(p (1 - p) / n + z^2 / 4n^2)) / (1 + z^2 / n), with p = successes / n.
    Raises ValueError unless 0 <= successes <= n and n >= 1.
    """
    if isinstance(successes, bool) or isinstance(n, bool) or int(successes) != successes or int(n) != n:
        raise ValueError(f"successes and n must be integers, got {successes!r}, {n!r}")
    if n < 1 or not 0 <= successes <= n:
        raise ValueError(f"need 0 <= successes <= n and n >= 1, got successes={successes}, n={n}")
    p = successes / n
    z2 = z * z
    centre = (p + z2 / (2 * n)) / (1 + z2 / n)
    half = z * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n)) / (1 + z2 / n)
    # Exact 0 and 1 at the ends (rounding would leave 1e-17).
    lo = 0.0 if successes == 0 else max(0.0, centre - half)
    hi = 1.0 if successes == n else min(1.0, centre + half)
    return lo, hi


def bootstrap_median_interval(values: Sequence[float], rng: np.random.Generator, *, n_resamples: int = 2000,
                              level: float = 0.95) -> tuple[float, float] | None:
    """Percentile bootstrap interval (lo, hi) of the median of ``values``; None for no values.

    ``n_resamples`` resamples with replacement, drawn from ``rng`` (pass a seeded generator);
    the interval is the (1 - level) / 2 and (1 + level) / 2 quantiles of the resampled medians.
    """
    x = np.asarray(values, dtype=np.float64)
    if x.ndim != 1:
        raise ValueError(f"values must be 1-D, got shape {x.shape}")
    if not np.all(np.isfinite(x)):
        raise ValueError("values must be finite")
    if not 0 < level < 1 or n_resamples < 1:
        raise ValueError(f"need 0 < level < 1 and n_resamples >= 1, got {level}, {n_resamples}")
    if x.size == 0:
        return None
    idx = rng.integers(0, x.size, size=(n_resamples, x.size))
    medians = np.median(x[idx], axis=1)
    a = (1.0 - level) / 2.0
    lo, hi = np.quantile(medians, [a, 1.0 - a])
    return float(lo), float(hi)


def mcnemar_exact(a: Sequence[bool], b: Sequence[bool]) -> tuple[int, int, float]:
    """Exact McNemar test of paired outcomes ``a`` and ``b`` (one pair per board).

    Returns (a_only, b_only, p): the boards only ``a`` succeeded on, those only ``b`` did, and
    the two-sided p-value of Binomial(a_only + b_only, 1/2) at a_only (1.0 when no board is
    discordant).
    """
    from scipy.stats import binomtest

    x = np.asarray(a, dtype=bool)
    y = np.asarray(b, dtype=bool)
    if x.shape != y.shape or x.ndim != 1:
        raise ValueError(f"a and b must be 1-D and of one length, got shapes {x.shape} and {y.shape}")
    a_only = int(np.sum(x & ~y))
    b_only = int(np.sum(~x & y))
    n = a_only + b_only
    p = 1.0 if n == 0 else float(binomtest(a_only, n, 0.5, alternative="two-sided").pvalue)
    return a_only, b_only, min(1.0, p)


def holm_adjust(p_values: Sequence[float]) -> list[float]:
    """Holm's step-down adjusted p-values, in the input order (each in [0, 1])."""
    p = np.asarray(p_values, dtype=np.float64)
    if p.ndim != 1 or np.any((p < 0) | (p > 1)) or not np.all(np.isfinite(p)):
        raise ValueError("p_values must be a 1-D sequence of numbers in [0, 1]")
    m = p.size
    order = np.argsort(p, kind="stable")
    adjusted = np.empty(m)
    running = 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (m - rank) * p[i]))
        adjusted[i] = running
    return adjusted.tolist()
