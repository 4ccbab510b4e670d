"""Known answers for the leaderboard statistics (hal_learn.experiments.stats)."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hal_learn.experiments.stats import bootstrap_median_interval, holm_adjust, mcnemar_exact, wilson_interval


def test_wilson_known_values():
    # Brown, Cai and DasGupta (2001) / any table: 13 of 20 -> [0.433, 0.819]; 0 of 10 -> [0, 0.278]
    lo, hi = wilson_interval(13, 20)
    assert lo == pytest.approx(0.4329, abs=5e-4) and hi == pytest.approx(0.8188, abs=5e-4)
    lo, hi = wilson_interval(0, 10)
    assert lo == 0.0 and hi == pytest.approx(0.2775, abs=5e-4)
    assert wilson_interval(10, 10)[1] == 1.0
    for bad in ((3, 2), (-1, 5), (1, 0), (1.5, 4), (True, 3)):
        with pytest.raises(ValueError):
            wilson_interval(*bad)


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 400).flatmap(lambda n: st.tuples(st.integers(0, n), st.just(n))))
def test_wilson_holds_the_rate_and_narrows_with_n(kn):
    k, n = kn
    lo, hi = wilson_interval(k, n)
    assert 0.0 <= lo <= k / n <= hi <= 1.0
    lo4, hi4 = wilson_interval(4 * k, 4 * n)
    assert hi4 - lo4 < hi - lo + 1e-12


def test_mcnemar_exact_is_the_binomial_on_discordant_pairs():
    a = [True] * 7 + [False] * 1 + [True] * 10 + [False] * 5
    b = [False] * 7 + [True] * 1 + [True] * 10 + [False] * 5
    a_only, b_only, p = mcnemar_exact(a, b)
    assert (a_only, b_only) == (7, 1)
    assert p == pytest.approx(2 * (1 + 8) / 2**8)  # two-sided P(X <= 1 | n = 8, 1/2)
    assert mcnemar_exact(b, a) == (1, 7, pytest.approx(p))
    assert mcnemar_exact([True, False], [True, False]) == (0, 0, 1.0)
    with pytest.raises(ValueError, match="one length"):
        mcnemar_exact([True], [True, False])


def test_holm_known_values():
    assert holm_adjust([0.01, 0.04, 0.03, 0.005]) == pytest.approx([0.03, 0.06, 0.06, 0.02])
    assert holm_adjust([0.5, 0.9]) == pytest.approx([1.0, 1.0])
    with pytest.raises(ValueError):
        holm_adjust([0.1, 1.5])


def test_bootstrap_is_seeded_and_brackets_the_median():
    x = np.array([30.0, 31.0, 35.0, 36.0, 40.0, 41.0, 47.0])
    a = bootstrap_median_interval(x, np.random.default_rng(7))
    b = bootstrap_median_interval(x, np.random.default_rng(7))
    assert a == b and a[0] <= np.median(x) <= a[1]
    assert x.min() <= a[0] and a[1] <= x.max()
    assert bootstrap_median_interval([], np.random.default_rng(0)) is None
    assert bootstrap_median_interval([5.0], np.random.default_rng(0)) == (5.0, 5.0)
    with pytest.raises(ValueError, match="finite"):
        bootstrap_median_interval([1.0, math.nan], np.random.default_rng(0))
