"""hal_envs.cache.per_object: one value per live object, computed once, dropped with it."""

from __future__ import annotations

import gc

import numpy as np
import pytest

from hal_envs.cache import per_object
from hal_envs.quadruped import body_path_model, terrain_features
from hal_envs.quadruped.terrain import flat_board
from hal_envs.tabular import check_weights


class _Key:
    """A weak-referenceable key compared by identity, like a Board."""


def test_computed_once_per_object_and_by_identity():
    calls = []

    @per_object
    def f(obj):
        calls.append(obj)
        return object()

    a, b = _Key(), _Key()
    assert f(a) is f(a) and f(b) is not f(a)
    assert calls == [a, b] and f.cache_len() == 2
    assert f.__wrapped__(a) is not f(a)  # the undecorated function computes afresh
    f.cache_clear()
    assert f.cache_len() == 0


def test_entry_goes_with_its_object():
    @per_object
    def f(obj):
        return np.zeros(3)

    a = _Key()
    f(a)
    assert f.cache_len() == 1
    del a
    gc.collect()
    assert f.cache_len() == 0


def test_board_maps_are_shared_per_board_not_per_content():
    b1, b2 = flat_board(), flat_board()
    assert terrain_features(b1) is terrain_features(b1)
    assert terrain_features(b1) is not terrain_features(b2)
    np.testing.assert_array_equal(terrain_features(b1).maps, terrain_features(b2).maps)
    assert body_path_model(b1) is body_path_model(b1)


def test_check_weights_default_and_errors():
    d = np.arange(3.0)
    got = check_weights(None, 3, "weights", default=d)
    np.testing.assert_array_equal(got, d)
    got[0] = 7.0
    assert d[0] == 0.0  # a copy: the caller cannot change the documented default
    with pytest.raises(ValueError, match="weights is required"):
        check_weights(None, 3, "weights")
    with pytest.raises(ValueError, match=r"weights must have shape \(3,\)"):
        check_weights(np.ones(4), 3, "weights", default=d)
    with pytest.raises(ValueError, match="weights contains NaN"):
        check_weights([0.0, np.inf, 1.0], 3, "weights")
