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


@pytest.mark.parametrize("board_name", ["training", "testing", "procedural-1000"])
def test_fast_planner_gives_the_reference_footholds_on_three_boards(board_name):
    """The planner of issue 14 against the implementation from before it (reference=True) on
    the committed training and testing boards and a held-out procedural board: the same body
    path and footholds exactly (features to 1e-12), under the default weights, w = 0 (every
    sequence ties), a seeded random cost vector and the five weight vectors the committed
    Table 1 learned; and the same expert crossing."""
    import json
    from pathlib import Path

    import numpy as np

    from hal_envs.quadruped.boards import get_board
    from hal_envs.quadruped.expert import expert_crossing
    from hal_envs.quadruped.features import DEFAULT_WEIGHTS, N_FEATURES
    from hal_envs.quadruped.planner import plan_crossing

    table1 = json.loads((Path(__file__).resolve().parents[1] / "leaderboards" / "littledog-table1.json").read_text())
    weights = {"default": DEFAULT_WEIGHTS, "zero": np.zeros(N_FEATURES), "random": -np.abs(np.random.default_rng(0).normal(size=N_FEATURES))}
    weights.update({f"table1-{k}": np.asarray(v, dtype=float) for k, v in table1["weights"].items()})
    board = get_board(board_name)
    for name, w in weights.items():
        fast, ref = plan_crossing(board, w), plan_crossing(board, w, reference=True)
        np.testing.assert_array_equal(fast.body_states, ref.body_states, err_msg=name)
        for field in ("actions", "footholds", "stuck"):
            np.testing.assert_array_equal(getattr(fast.footstep_plan, field), getattr(ref.footstep_plan, field), err_msg=f"{name}: {field}")
        # Floats to 1e-12: a few ulps apart on AVX2-only machines (see test_quadruped_planning).
        np.testing.assert_allclose(fast.footstep_plan.features, ref.footstep_plan.features, rtol=1e-12, atol=1e-12, err_msg=name)
    # The expert and the advice read candidate_features (stance features and mask of every
    # candidate): along the expert's crossing they must be the reference's.
    from hal_envs.quadruped._reference import stance_feasibility_reference, support_reference
    from hal_envs.quadruped.features import assemble_features
    from hal_envs.quadruped.footstep import candidate_features

    plan = expert_crossing(board)
    problem = plan.problem
    for k in range(0, plan.n_steps, 4):
        feet = plan.footstep_plan.stances[k]
        phi, pos, mask = candidate_features(problem, feet, k)
        sc = problem.candidates(k)
        want = assemble_features(sc.terrain, sc.home_distance, support_reference(problem, k, feet[None], sc.positions[:, :2])[0])
        np.testing.assert_array_equal(phi, want)
        idx = np.flatnonzero(sc.feasible)
        ref_mask = np.zeros(len(mask), dtype=bool)
        ref_mask[idx] = stance_feasibility_reference(problem, k, feet[None], sc.positions[idx])[0]
        np.testing.assert_array_equal(mask.astype(bool), ref_mask)


@pytest.mark.parametrize(
    "name",
    [
        "gridworld-fig2b",
        "gridworld-fig2c",
        "gridworld-fig2b-signfree",
        "gridworld-fig2c-signfree",
        "gridworld-fig2b-trajectory-advice",
        "gridworld-fig2c-trajectory-advice",
        "gridworld-fig2b-grid3x5",
    ],
)
def test_committed_gridworld_rows_of_run_0_reproduce(name):
    """Every committed row of run 0 of each gridworld leaderboard (every learner, the
    reference weights too) comes out of today's code with the very same result (timings
    aside): the speed-ups of issue 14 change no leaderboard."""
    from _committed_rows import committed_rows, rerun_equals_committed

    rows = [r for r in committed_rows(name) if "/run=0/" in r["id"] and r["status"] == "ok"]
    assert len(rows) >= 20
    for row in rows:
        rerun_equals_committed(row)
