"""The Figure 2 harness with every learner, at any grid size; the Table 1 MaxEnt column."""

from __future__ import annotations

import json

import numpy as np
import pytest

from hal_learn.experiments import gridworld as gw
from hal_learn.learner import RewardLearner

SMALL = dict(rooms_per_side=3, room_size=5)


def test_default_jobs_keep_their_ids_and_kwargs():
    """Adding learners and grid sizes leaves the committed boards' jobs exactly as they were."""
    rows = [json.loads(line) for line in open("leaderboards/gridworld-fig2b.rows.jsonl")]
    committed = {r["id"]: r["kwargs"] for r in rows if r["id"].startswith(("fig2b/", "reference/")) and "method=maxent" not in r["id"] and r["kwargs"].get("method") in (None, "hal", "flat")}
    jobs = {j.id: j.kwargs for j in gw.fig2b_jobs(gw.FIG2B_FULL)}
    assert set(jobs) == set(committed)
    for k, kw in jobs.items():
        assert kw == committed[k]
    more = {j.id: j.kwargs for j in gw.fig2b_jobs(gw.FIG2B_FULL, ["hal", "flat", "maxent", "projection", "bc"])}
    assert set(jobs) < set(more)
    assert all(more[k] == v for k, v in jobs.items())
    assert {kw["method"] for kw in more.values() if "method" in kw} == {"hal", "flat", "maxent", "projection", "bc"}


def test_grid_size_enters_ids_and_kwargs_only_when_not_the_papers():
    p = gw.Protocol(runs=1, holdout=2, xs=(20,), **SMALL)
    jobs = gw.fig2b_jobs(p, ["maxent"])
    assert all("/grid=3x5" in j.id for j in jobs)
    assert all(j.kwargs["rooms_per_side"] == 3 and j.kwargs["room_size"] == 5 for j in jobs)
    assert not gw.Protocol(runs=1, holdout=1, xs=(1,)).grid
    with pytest.raises(ValueError, match="rooms_per_side and room_size"):
        gw.Protocol(runs=1, holdout=1, xs=(1,), room_size=1)
    with pytest.raises(ValueError, match="learners must be"):
        gw.fig2b_jobs(p, ["hal", "telepathy"])
    with pytest.raises(ValueError, match="no 'high'/'low'"):
        gw.fig2b_jobs(p, ["high"])


@pytest.mark.parametrize("method", ["maxent", "projection", "bc", "flat"])
def test_every_flat_learner_runs_a_point_on_a_small_grid(method):
    row = gw.fig2b_job(seed=0, run=0, budget=40, method=method, holdout=3, **SMALL)
    assert row["examples"] == 40 and len(row["per_mdp"]) == 3
    assert np.isfinite(row["suboptimality"]) and row["suboptimality"] >= -1e-9
    assert isinstance(row["converged"], bool) and row["iterations"] >= 1
    if method == "bc":
        assert 0.0 <= row["policy_reached_goal"] <= 1.0
    row_c = gw.fig2c_job(seed=0, run=0, n_mdps=1, method=method, holdout=2, **SMALL)
    assert row_c["training_mdps"] == 1


def test_every_learner_answers_the_protocol():
    from hal_learn import HAL, BehaviourCloning, FlatApprenticeship, MaxEntIRL

    demos, advice, _ = gw._hal_budget(0, 0, 30, "optimal", (3, 5))
    flat = [gw._flat_demo(0, 0, 0, (3, 5))]
    for learner, data in [
        (HAL(), [*demos, *advice]),
        (FlatApprenticeship(), flat),
        (FlatApprenticeship(method="projection"), flat),
        (MaxEntIRL(), flat),
        (BehaviourCloning(), [*flat, *advice]),
    ]:
        assert isinstance(learner, RewardLearner)
        reward = learner.fit(data)
        assert reward.n_features == 40 and reward.feature_names[0] == "f0"
        assert learner.result_ is not None and learner.result_.iterations >= 0


def test_cli_learners_and_grid_size(tmp_path, capsys):
    from hal_learn.cli import main

    out = tmp_path / "lb"
    rc = main(["gridworld", "fig2b", "--quick", "--runs", "1", "--holdout", "2", "--rooms-per-side", "3", "--room-size", "5",
               "--learners", "flat,maxent,bc", "--backend", "inline", "--no-progress", "--out", str(out)])
    assert rc == 0
    doc = json.loads((out / "gridworld-fig2b-grid3x5.json").read_text())
    assert {p["method"] for p in doc["points"]} == {"flat", "maxent", "bc"}
    md = (out / "gridworld-fig2b-grid3x5.md").read_text()
    assert "MaxEnt IRL" in md and "Behaviour cloning" in md and "reached the goal" in md
    with pytest.raises(SystemExit, match="learners must be"):
        main(["gridworld", "fig2b", "--quick", "--learners", "hal,nope", "--out", str(out)])


def test_table1_has_a_maxent_column():
    from hal_learn.experiments import quadruped as q

    assert "maxent" in q.CONDITIONS and q.LABELS["maxent"]
    jobs = q.table1_jobs({c: {"w": [0.0]} for c in q.CONDITIONS}, ["training"])
    assert any(j.kwargs["condition"] == "maxent" for j in jobs)
