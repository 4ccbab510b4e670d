"""The board registry: one set of names behind every quadruped env, the CLI and the experiments."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import hal_envs  # noqa: F401  (registers the ids)
from hal_envs.quadruped.boards import BOARD_NAMES, get_board
from hal_envs.quadruped import terrain
from hal_learn.experiments.quadruped import board_by_name

QUADRUPED_IDS = ("hal/Footstep-v0", "hal/BodyPath-v0", "hal/LittleDogCrossing-v0", "hal/LittleDogJoints-v0")


@pytest.mark.parametrize(
    "name, expect",
    [
        ("flat", terrain.flat_board),
        ("training", terrain.training_board),
        ("testing", terrain.testing_board),
        ("procedural-7", lambda: terrain.procedural_board(7, terrain.TESTING_DIFFICULTY)),
        ("procedural-7-0.30", lambda: terrain.procedural_board(7, 0.3)),
        ("procedural-0-1", lambda: terrain.procedural_board(0, 1.0)),
    ],
)
def test_names_give_the_boards_their_makers_build(name, expect):
    got, ref = get_board(name), expect()
    np.testing.assert_array_equal(got.heights, ref.heights)
    assert (got.name, got.start_x, got.goal_x, got.resolution) == (ref.name, ref.start_x, ref.goal_x, ref.resolution)
    # A board's own name resolves back to it (procedural names carry their difficulty).
    np.testing.assert_array_equal(get_board(got.name).heights, got.heights)


def test_boards_pass_through_and_fixed_boards_are_shared():
    b = terrain.procedural_board(3, 0.2)
    assert get_board(b) is b
    assert get_board("training") is get_board("training")  # immutable, so its caches serve everyone
    assert get_board("procedural-3") is not get_board("procedural-3")  # a sweep keeps none alive


@pytest.mark.parametrize("bad", ["moon", "procedural", "procedural-x", "procedural--1", "procedural-3-0.5-1", "Training", 7, None])
def test_bad_names_get_an_error_naming_the_argument_and_the_names(bad):
    with pytest.raises(ValueError) as err:
        get_board(bad, argument="--board")
    msg = str(err.value)
    assert msg.startswith("--board must be") and all(n in msg for n in BOARD_NAMES)


def test_difficulty_out_of_range_is_refused():
    with pytest.raises(ValueError, match=r"board 'procedural-3-1.5': the difficulty must lie in \[0, 1\]"):
        get_board("procedural-3-1.5")


def test_the_experiments_use_the_registry():
    assert board_by_name("testing") is get_board("testing")
    np.testing.assert_array_equal(board_by_name("procedural-1000").heights, get_board("procedural-1000").heights)
    with pytest.raises(ValueError, match="board must be"):
        board_by_name("moon")


@pytest.mark.parametrize("env_id", QUADRUPED_IDS)
def test_every_env_accepts_the_same_names(env_id):
    for name in ("flat", "procedural-11-0.10"):
        env = gym.make(env_id, board=name)
        try:
            env.reset(seed=0)
            assert env.unwrapped.board.name == get_board(name).name
        finally:
            env.close()
    with pytest.raises(ValueError, match="board must be .*'procedural-<seed>-<difficulty>'"):
        gym.make(env_id, board="moon")


def test_footstep_also_names_its_per_reset_procedural_mode():
    with pytest.raises(ValueError, match="'procedural' or a Board"):
        gym.make("hal/Footstep-v0", board="moon")
