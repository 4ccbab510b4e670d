"""Long checks, kept out of the default run (`make test-slow` runs them)."""

from __future__ import annotations

import pytest

pytestmark = pytest.mark.slow


def test_expert_crosses_most_development_boards_at_testing_difficulty():
    """The synthetic expert's plans cross at least 18 of 20 procedural development boards
    (seeds 0-19, never the held-out 1000+) at the testing difficulty in MuJoCo."""
    from hal_envs.quadruped.expert import expert_crossing
    from hal_envs.quadruped.littledog import LittleDogSim, run_plan
    from hal_envs.quadruped.terrain import TESTING_DIFFICULTY, procedural_board

    sim = None
    crossed = 0
    for seed in range(20):
        board = procedural_board(seed, TESTING_DIFFICULTY)
        sim = sim or LittleDogSim(board)
        crossed += run_plan(board, expert_crossing(board), sim=sim).success
    assert crossed >= 18


def test_figure2_quick_profiles_on_the_process_backend(tmp_path):
    """Both Figure 2 quick profiles end to end on 2 worker processes, as `make reproduce` runs them."""
    from hal_learn.cli import main

    for fig in ("fig2b", "fig2c"):
        assert main(["gridworld", fig, "--quick", "--workers", "2", "--no-progress", "--out", str(tmp_path)]) == 0
        assert (tmp_path / f"gridworld-{fig}.png").stat().st_size > 1000
