"""Table 1 harness: advice files, conditions, learned weights, a smoke run of the quick profile."""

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


def test_learned_weights_differ_from_the_defaults(data):
    from hal_envs.quadruped.features import DEFAULT_WEIGHTS

    for c in ("hal", "feet", "path", "hal-loss", "maxent"):
        w, res = q.learn_condition(c, data)
        assert w.shape == DEFAULT_WEIGHTS.shape
        assert np.all(w <= 0)
        assert not np.allclose(w, DEFAULT_WEIGHTS)
        assert res.converged, c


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


def test_quick_profile_smoke(tmp_path, capsys, data):
    """The CLI's quick profile end to end on one held-out board, inline."""
    from hal_learn.cli import main

    body, feet = q.save_training_data(data, tmp_path / "advice")
    out = tmp_path / "lb"
    rc = main(["quadruped", "table1", "--quick", "--heldout", "1", "--backend", "inline", "--no-progress",
               "--body-demo", str(body), "--footstep-advice", str(feet), "--out", str(out)])
    assert rc == 0
    doc = json.loads((out / "littledog-table1.json").read_text())
    assert set(doc["per_board"]) == {"training", "testing", "procedural-1000"}
    for board in doc["per_board"].values():
        for c, r in board.items():
            assert r["condition"] == c and isinstance(r["success"], bool)
            assert r["falls"] in (0, 1)
            assert (r["crossing_time"] is not None) == r["success"]
    assert (out / "littledog-plans.png").stat().st_size > 10_000
    assert "Table 1" in capsys.readouterr().out
