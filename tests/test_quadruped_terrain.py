"""Known-answer and property tests for terrain boards and the multi-scale terrain features."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from hal_envs.quadruped.features import (
    N_TERRAIN,
    TERRAIN_FEATURE_NAMES,
    compute_terrain_features,
    terrain_features,
    triangle_area,
    triangle_inradius,
)
from hal_envs.quadruped.terrain import (
    BOARD_LENGTH,
    GOAL_RUNOUT,
    MAX_OBSTACLE_HEIGHT,
    Board,
    flat_board,
    procedural_board,
    training_board,
)
from hal_envs.quadruped.terrain import testing_board as hard_board  # not "test*": pytest would collect it

NAMES = list(TERRAIN_FEATURE_NAMES)


def _col(kind, size):
    return NAMES.index(f"{kind}_{size}cm")


def _ramp(a, b, nx=80, ny=60, res=0.01):
    x = np.arange(nx)[:, None] * res
    y = np.arange(ny)[None, :] * res
    return 0.2 + a * x + b * y


def test_named_boards_shape_and_heights():
    for b in (training_board(), hard_board()):
        assert b.heights.min() >= 0 and b.heights.max() <= MAX_OBSTACLE_HEIGHT + 1e-12
        assert b.length == pytest.approx(BOARD_LENGTH) and b.width == pytest.approx(1.0)
        assert b.length - b.goal_x == pytest.approx(GOAL_RUNOUT)
        assert 1.9 <= b.goal_x - b.start_x <= 2.5
        # Flat start and goal zones.
        assert np.ptp(b.heights[:30]) == 0 and np.ptp(b.heights[-30:]) == 0


def test_testing_board_is_harder_than_training():
    rough = _col("roughness", 5)
    above = _col("max_above", 11)
    tr = terrain_features(training_board()).maps
    te = terrain_features(hard_board()).maps
    assert te[..., rough].mean() > 1.5 * tr[..., rough].mean()
    assert te[..., above].mean() > 1.5 * tr[..., above].mean()
    assert hard_board().heights.max() > training_board().heights.max() + 0.03


def test_procedural_boards_seeded_and_scaled():
    a, b = procedural_board(5, 0.7), procedural_board(5, 0.7)
    np.testing.assert_array_equal(a.heights, b.heights)
    assert not np.array_equal(procedural_board(6, 0.7).heights, a.heights)
    easy = np.mean([np.ptp(procedural_board(s, 0.1).heights) for s in range(6)])
    hard = np.mean([np.ptp(procedural_board(s, 1.0).heights) for s in range(6)])
    assert hard > easy
    for s in range(6):
        h = procedural_board(s, 1.0).heights
        assert h.min() >= 0 and h.max() <= MAX_OBSTACLE_HEIGHT + 1e-12


@given(seed=st.integers(0, 2**31 - 1), difficulty=st.floats(0.0, 1.0))
def test_procedural_boards_are_valid(seed, difficulty):
    b = procedural_board(seed, difficulty)
    assert b.heights.min() >= 0 and b.heights.max() <= MAX_OBSTACLE_HEIGHT + 1e-12
    assert np.ptp(b.heights[:30]) == 0 and np.ptp(b.heights[-30:]) == 0
    assert b.start_x < b.goal_x


def test_procedural_bad_difficulty():
    with pytest.raises(ValueError, match="difficulty"):
        procedural_board(0, 1.2)


def test_load_rejects_other_npz(tmp_path):
    path = tmp_path / "other.npz"
    np.savez(path, a=np.zeros(3))
    with pytest.raises(ValueError, match="not a Board file"):
        Board.load(path)


def test_save_load_round_trip(tmp_path):
    b = procedural_board(3, 0.5)
    path = tmp_path / "board.npz"
    b.save(path)
    c = Board.load(path)
    assert c.name == b.name and c.start_x == b.start_x and c.goal_x == b.goal_x and c.resolution == b.resolution
    np.testing.assert_array_equal(c.heights, b.heights)


def test_bad_boards_raise():
    h = np.full((50, 20), 0.03)
    bad = h.copy()
    bad[3, 4] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        Board("x", bad, start_x=0.1, goal_x=0.4)
    bad = h.copy()
    bad[3, 4] = -0.01
    with pytest.raises(ValueError, match=">= 0"):
        Board("x", bad, start_x=0.1, goal_x=0.4)
    with pytest.raises(ValueError, match="2-D"):
        Board("x", np.zeros(10), start_x=0.0, goal_x=0.05)
    with pytest.raises(ValueError, match="start_x"):
        Board("x", h, start_x=0.4, goal_x=0.1)


def test_height_at_bilinear_and_off_board():
    b = Board("ramp", _ramp(0.1, 0.0), start_x=0.1, goal_x=0.5)
    assert b.height_at(0.305, 0.0) == pytest.approx(0.2 + 0.1 * 0.305)
    np.testing.assert_allclose(b.height_at(np.array([0.1, 0.2]), np.array([0.0, 0.1])), [0.21, 0.22])
    with pytest.raises(ValueError, match="off the board"):
        b.height_at(5.0, 0.0)


def test_flat_board_features_are_zero():
    maps = terrain_features(flat_board()).maps
    assert maps.shape[-1] == N_TERRAIN
    assert np.all(maps == 0.0)


@given(a=st.floats(-0.5, 0.5), b=st.floats(-0.5, 0.5))
def test_ramp_gives_its_slope(a, b):
    maps = compute_terrain_features(_ramp(a, b), 0.01)
    inner = maps[15:-15, 15:-15]
    for s in (5, 7, 11, 21):
        np.testing.assert_allclose(inner[..., _col("slope_x", s)], abs(a), atol=1e-9)
        np.testing.assert_allclose(inner[..., _col("slope_y", s)], abs(b), atol=1e-9)
        # A plane has no roughness once its slope is taken out, but it has spread.
        np.testing.assert_allclose(inner[..., _col("roughness", s)], 0.0, atol=1e-4)
        half = (s // 2) * 0.01
        np.testing.assert_allclose(inner[..., _col("max_above", s)], (abs(a) + abs(b)) * half * 100, atol=1e-6)


def test_window_max_min_known_answer():
    h = np.zeros((40, 40))
    h[20, 20] = 0.05  # a 5 cm spike
    maps = compute_terrain_features(h, 0.01)
    # 3 cells from the spike: inside the 7 cm window (half 3), outside the 5 cm one (half 2).
    assert maps[23, 20, _col("max_above", 5)] == 0.0
    assert maps[23, 20, _col("max_above", 7)] == pytest.approx(5.0)
    assert maps[20, 20, _col("max_below", 5)] == pytest.approx(5.0)
    assert np.all(maps >= 0)


def test_support_triangle_known_answers():
    a, b, c = np.array([0.0, 0.0]), np.array([3.0, 0.0]), np.array([0.0, 4.0])
    assert triangle_area(a, b, c) == pytest.approx(6.0)
    assert triangle_inradius(a, b, c) == pytest.approx(1.0)
    # Equilateral with side 2: r = side / (2 sqrt 3).
    e = np.array([1.0, np.sqrt(3.0)])
    assert triangle_inradius(a, np.array([2.0, 0.0]), e) == pytest.approx(1 / np.sqrt(3.0))
    assert triangle_inradius(a, a, b) == 0.0  # degenerate


@given(
    pts=st.lists(st.tuples(st.floats(-1, 1), st.floats(-1, 1)), min_size=3, max_size=3),
    scale=st.floats(0.1, 10.0),
    shift=st.tuples(st.floats(-5, 5), st.floats(-5, 5)),
)
def test_support_triangle_properties(pts, scale, shift):
    a, b, c = (np.array(p) for p in pts)
    r, area = triangle_inradius(a, b, c), triangle_area(a, b, c)
    s = np.array(shift)
    assert triangle_inradius(a * scale + s, b * scale + s, c * scale + s) == pytest.approx(scale * r, rel=1e-6, abs=1e-9)
    assert triangle_area(a + s, b + s, c + s) == pytest.approx(area, rel=1e-6, abs=1e-9)
    # The incircle fits inside the triangle: pi r^2 <= area.
    assert np.pi * r**2 <= area + 1e-12
