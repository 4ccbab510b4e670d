"""Table 1 harness: advice files, conditions, learned weights, the held-out boards, the harness end
to end on the flat board (default suite) and the CLI's quick profile (slow)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from hal_learn import GreedyAdvice, PathDemo
from hal_learn.experiments import quadruped as q


@pytest.fixture(scope="module")
def data():
    return q.collect_training_data()


def test_training_data_matches_the_paper(data):
    assert len(data.corrections) == q.N_CORRECTIONS
    assert data.body_demo.n_actions > 50
    assert data.body_demo.low_level_steps > 0
    for a in data.corrections:
        assert a.alternatives.shape[0] >= 1


def test_advice_files_round_trip(tmp_path, data):
    body, feet = q.save_training_data(data, tmp_path)
    assert body.suffix == ".npz" and feet.suffix == ".json"
    json.loads(feet.read_text())  # plain JSON a user can edit
    back = q.load_training_data(body, feet)
    np.testing.assert_array_equal(back.body_demo.path, data.body_demo.path)
    np.testing.assert_array_equal(back.body_demo.mdp.features, data.body_demo.mdp.features)
    assert len(back.corrections) == len(data.corrections)
    for a, b in zip(back.corrections, data.corrections):
        np.testing.assert_array_equal(a.chosen, b.chosen)
        np.testing.assert_array_equal(a.alternatives, b.alternatives)
    with pytest.raises(ValueError, match="does not exist"):
        q.load_training_data(tmp_path / "missing.npz", feet)


def test_each_condition_uses_only_its_own_advice(data):
    w_feet, res_feet = q.learn_condition("feet", data)
    assert res_feet.n_high_constraints == 0 and res_feet.n_low_constraints > 0
    w_path, res_path = q.learn_condition("path", data)
    assert res_path.n_low_constraints == 0 and res_path.n_high_constraints > 0
    _, res_hal = q.learn_condition("hal", data)
    assert res_hal.n_low_constraints > 0 and res_hal.n_high_constraints > 0
    # Replacing the other kind of advice changes nothing.
    other_demo = PathDemo(data.body_demo.mdp, data.body_demo.path[:20], low_level_steps=5)
    swapped = q.TrainingData(body_demo=other_demo, corrections=data.corrections)
    np.testing.assert_allclose(q.learn_condition("feet", swapped)[0], w_feet, atol=1e-9)
    fewer = q.TrainingData(body_demo=data.body_demo, corrections=data.corrections[:2])
    np.testing.assert_allclose(q.learn_condition("path", fewer)[0], w_path, atol=1e-9)
    w_none, res_none = q.learn_condition("none", data)
    assert res_none is None
    with pytest.raises(ValueError, match="condition must be one of"):
        q.learn_condition("telepathy", data)


def _corrections_kept(w: np.ndarray, data) -> float:
    """Share of the footstep corrections whose corrected foothold w strictly prefers to every
    alternative (w = 0 keeps none: it prefers nothing)."""
    return float(np.mean([np.all(a.differences @ w > 1e-9) for a in data.corrections]))


def _path_shortfall(w: np.ndarray, data) -> float:
    """How far the expert's body path falls short of the best path under w, per unit of |w|
    (scale-free; 0 when the demonstration is optimal under w)."""
    d = data.body_demo
    mu, _, _ = d.most_violated(w, loss_scale=0.0)
    return float(w @ mu - w @ d.expert_features) / float(np.linalg.norm(w))


def test_learned_weights_fit_their_advice_better_than_the_references(data):
    """Each condition's w does what its advice asks, clearly better than the default weights and
    than w = -1. Measured: corrections kept 0.4-0.5 (defaults: 0, by construction: they are
    where the default plan stepped wrong; w = -1: 0.2); body-path shortfall 1.0-2.5, MaxEnt 8.4
    (defaults 56, w = -1 84)."""
    from hal_envs.quadruped.features import DEFAULT_WEIGHTS

    refs = {"defaults": np.asarray(DEFAULT_WEIGHTS), "w = -1": -np.ones(DEFAULT_WEIGHTS.size)}
    for c in ("hal", "feet", "path", "hal-loss", "maxent"):
        w, res = q.learn_condition(c, data)
        assert res.converged, c
        assert w.shape == DEFAULT_WEIGHTS.shape and np.all(w <= 0)
        assert np.linalg.norm(w) > 0.1, c  # not the degenerate w = 0
        if c not in ("path", "maxent"):  # the conditions that see the footstep corrections
            assert _corrections_kept(w, data) >= 0.25, c
            assert _corrections_kept(w, data) > max(_corrections_kept(r, data) for r in refs.values()), c
        if c != "feet":  # the conditions that see the body-path demonstration
            # Max-margin learners put the demonstration near the optimum by construction; MaxEnt
            # matches the feature counts of a soft-optimal policy, which leaves more room.
            factor = 0.25 if c == "maxent" else 0.1
            assert _path_shortfall(w, data) <= factor * min(_path_shortfall(r, data) for r in refs.values()), c


def test_maxent_column_learns_from_the_body_path_alone(data):
    """MaxEnt reads the body-path demonstration only: the corrections change nothing."""
    w, res = q.learn_condition("maxent", data)
    fewer = q.TrainingData(body_demo=data.body_demo, corrections=data.corrections[:2])
    np.testing.assert_allclose(q.learn_condition("maxent", fewer)[0], w, atol=1e-9)
    assert res.gradient_norm <= res.tolerance and res.evaluations >= res.iterations


def test_wrong_feature_dimension_is_refused(tmp_path, data):
    body, _ = q.save_training_data(data, tmp_path)
    bad = tmp_path / "bad.json"
    from hal_learn import save_greedy_advice

    save_greedy_advice(bad, [GreedyAdvice(chosen=np.zeros(3), alternatives=np.ones((2, 3)))],
                       domain=q.FOOTSTEP_DOMAIN, feature_names=("a", "b", "c"))
    with pytest.raises(ValueError, match="features"):
        q.load_training_data(body, bad)


def test_board_names():
    assert q.board_by_name("training").name
    with pytest.raises(ValueError, match="board must be"):
        q.board_by_name("moon")


def test_table1_harness_on_the_flat_board(tmp_path, data):
    """Learned weights, one board job (every column, each walked through
    hal/LittleDogCrossing-v0) on the flat board (inline runner), and the Table 1 leaderboard
    built from the rows file, in seconds rather than minutes."""
    from hal_learn.runner import latest_rows, run_sweep

    weights = q.learn_all(data)
    jobs = q.table1_jobs(weights, [("flat", "flat")])
    assert len(jobs) == 1 and set(jobs[0].kwargs["weights"]) == set(q.CONDITIONS)
    rows_file = tmp_path / "littledog-table1.rows.jsonl"
    result = run_sweep(jobs, rows_file, backend="inline", progress=False)
    assert not result.failures
    doc = q.build_table1(latest_rows(rows_file), tmp_path, command="test", plans_png=False)
    (flat,) = doc["per_board"].values()
    assert set(flat) == set(q.COLUMNS) and doc["groups"] == {} and doc["summary"] == {}
    for c, r in flat.items():
        assert r["condition"] == c and r["board"] == "flat" and (r["crossing_time"] is not None) == r["success"]
        assert r["footsteps_done"] <= r["footsteps_planned"]
        # every plan of the flat board, learned or not, is walked across the goal line (issue 11)
        assert r["success"] and r["falls"] == 0, (c, r["fall_reason"], r["final_trunk_x"])
    # every learned or default column's foothold rows are filled in; the expert's own plan is
    # not compared with itself (it agrees by construction)
    assert flat["expert"]["expert_agreement"] is None and flat["expert"]["expert_regret"] is None
    assert all(0.0 <= r["expert_agreement"] <= 1.0 and r["expert_regret"] >= 0.0 for c, r in flat.items() if c != "expert")
    assert json.loads((tmp_path / "littledog-table1.json").read_text())["per_board"] == doc["per_board"]
    timings = json.loads((tmp_path / "littledog-table1.timings.json").read_text())
    assert set(timings["per_board"]["flat"]) == set(q.COLUMNS)


def test_table1_boards_are_the_documented_fresh_seeds():
    boards = q.table1_boards()
    assert boards[:2] == [("training", "training"), ("testing", "testing")]
    testing = [b for b, g in boards if g == q.GROUP_TESTING]
    hard = [b for b, g in boards if g == q.GROUP_HARD]
    assert len(testing) >= 100 and len(hard) >= 50
    seeds = {int(b.split("-")[1]) for b in testing + hard}
    assert len(seeds) == len(testing) + len(hard)
    used = set()
    for span in q.DEVELOPMENT_SEEDS:  # disjoint from every development seed range
        lo, hi = (int(x) for x in span.split("-"))
        used |= set(range(lo, hi + 1))
    assert not seeds & used and not seeds & set(q.ANALYSIS_SEEDS) and not seeds & set(q.ANALYSIS_HARD_SEEDS)
    assert q.board_by_name(hard[0]).name == hard[0]  # difficulty 1.0, named as built
    with pytest.raises(ValueError, match="at most"):
        q.table1_boards(101, 0)


@pytest.mark.slow
def test_quick_profile_smoke(tmp_path, capsys, data):
    """The CLI's quick profile end to end on one held-out board, inline (make test-slow)."""
    from hal_learn.cli import main

    body, feet = q.save_training_data(data, tmp_path / "advice")
    out = tmp_path / "lb"
    rc = main(["quadruped", "table1", "--quick", "--heldout", "1", "--heldout-hard", "1", "--backend", "inline", "--no-progress",
               "--body-demo", str(body), "--footstep-advice", str(feet), "--out", str(out)])
    assert rc == 0
    doc = json.loads((out / "littledog-table1.json").read_text())
    assert set(doc["per_board"]) == {"training", "testing", f"procedural-{q.HELDOUT_SEEDS[0]}", f"procedural-{q.HARD_SEEDS[0]}-1.00"}
    # one exact McNemar test per pair of columns: 6 columns since "HAL (margin scaling)" left the held-out run
    n = len(q.COLUMNS)
    assert set(doc["summary"]) == {q.GROUP_TESTING, q.GROUP_HARD} and len(doc["pairs"][q.GROUP_TESTING]) == n * (n - 1) // 2 == 15
    assert (out / "perf-table1.md").exists()
    for board in doc["per_board"].values():
        assert set(board) == set(q.COLUMNS)
        for c, r in board.items():
            assert r["condition"] == c and isinstance(r["success"], bool)
            assert r["falls"] in (0, 1)
            assert (r["crossing_time"] is not None) == r["success"]
    assert (out / "littledog-plans.png").stat().st_size > 10_000
    assert "Table 1" in capsys.readouterr().out


def test_committed_rows_rebuild_the_committed_leaderboard(tmp_path):
    """`hal leaderboard littledog-table1` on the committed rows gives the committed JSON byte for
    byte; rows of the first release's harness (one row per condition, no expert column) are
    refused with a message that says to rerun, not summarised as if they were comparable."""
    from pathlib import Path

    from hal_learn.runner import latest_rows

    root = Path(__file__).resolve().parents[1] / "leaderboards"
    rows = latest_rows(root / "littledog-table1.rows.jsonl")
    if any("columns" not in r["result"] for r in rows.values() if r.get("status") == "ok"):
        with pytest.raises(ValueError, match="predate the per-board harness.*rerun"):
            q.build_table1(rows, tmp_path, plans_png=False)
        return
    q.build_table1(rows, tmp_path, command=json.loads((root / "littledog-table1.json").read_text())["command"], plans_png=False)
    assert (tmp_path / "littledog-table1.json").read_bytes() == (root / "littledog-table1.json").read_bytes()


def test_a_column_missing_from_the_rows_reads_as_a_dash(tmp_path):
    """Rows older than a column (e.g. before MaxEnt) keep every column in the table, the missing
    one empty (it crashed the markdown once)."""
    rows = {}
    for i, s in enumerate((7, 8, 9)):
        cols = {c: {"condition": c, "board": f"procedural-{s}", "success": bool((i + k) % 2), "falls": int(not (i + k) % 2),
                    "slips": 0, "crossing_time": 40.0 + k if (i + k) % 2 else None, "truncated": False,
                    "footsteps_done": 10, "footsteps_planned": 10, "goal_x": 2.45, "final_trunk_x": 2.5}
                for k, c in enumerate(q.COLUMNS) if c != "maxent"}
        rows[f"table1/board=procedural-{s}"] = {"id": f"table1/board=procedural-{s}", "status": "ok",
                                               "kwargs": {"weights": {}},
                                               "result": {"board": f"procedural-{s}", "group": q.GROUP_TESTING, "columns": cols}}
    doc = q.build_table1(rows, tmp_path, plans_png=False)
    assert doc["summary"][q.GROUP_TESTING]["maxent"]["boards"] == 0
    md = (tmp_path / "littledog-table1.md").read_text()
    assert q.LABELS["maxent"] in md and "| crossed [Wilson 95%] |" in md and md.count(" - |") >= 1


def test_development_tools_refuse_the_held_out_seeds():
    """Every held-out seed is refused by the development tools' check, no development seed is."""
    for seed in (*q.HELDOUT_SEEDS[:1], *q.HELDOUT_SEEDS[-1:], *q.HARD_SEEDS[:1], *q.HARD_SEEDS[-1:]):
        with pytest.raises(ValueError, match=f"held-out seeds .*e.g. {seed}"):
            q.refuse_held_out([2000, seed])
    for span in q.DEVELOPMENT_SEEDS:
        lo, hi = (int(x) for x in span.split("-"))
        q.refuse_held_out(range(lo, hi + 1))
