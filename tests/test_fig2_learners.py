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
    jobs = q.table1_jobs({c: {"w": [0.0]} for c in q.CONDITIONS}, [("training", "training")])
    assert "maxent" in jobs[0].kwargs["weights"] and "maxent" in q.COLUMNS


def test_leaderboard_pairs_learners_by_run(tmp_path):
    """The paired table is (learner - HAL) per run over the runs both have, mean ± s.e."""
    from hal_learn.experiments.leaderboard import build_fig2

    subs = {"hal": [0.10, 0.20, 0.30, 0.40], "maxent": [0.05, 0.17, 0.21], "flat": [0.12, 0.22, 0.29, 0.50]}
    rows = {}
    for m, vals in subs.items():
        for run, v in enumerate(vals):
            rid = f"fig2b/seed=0/run={run}/budget=25/method={m}"
            rows[rid] = {
                "id": rid, "status": "ok",
                "kwargs": {"seed": 0, "run": run, "budget": 25, "method": m, "holdout": 2},
                "result": {"suboptimality": v, "examples": 25, "training_mdps": 1, "converged": True, "iterations": 3},
            }
    build_fig2("gridworld-fig2b", rows, tmp_path)
    md = (tmp_path / "gridworld-fig2b.md").read_text()
    # The main table marks the cell a cut-short sweep left on fewer runs than the board has.
    main = next(l for l in md.splitlines() if l.startswith("| 25 |"))
    assert main.count("[3 of 4 runs]") == 1 and "0.1433 ± 0.0481 (1.0 MDPs) [3 of 4 runs]" in main
    line = next(l for l in md.splitlines() if l.startswith("| 25 |") and "runs)" in l)
    # MaxEnt - HAL over runs 0-2: -0.05, -0.03, -0.09: mean -0.0567, s.e. 0.0176 (more than 2 s.e.).
    d = np.array([-0.05, -0.03, -0.09])
    assert f"{d.mean():+.4f} ± {d.std(ddof=1) / np.sqrt(3):.4f} * (3 runs)" in line
    # Flat AL - HAL over all four runs: +0.02, +0.02, -0.01, +0.10 (within 2 s.e.: no star).
    d = np.array([0.02, 0.02, -0.01, 0.10])
    assert f"{d.mean():+.4f} ± {d.std(ddof=1) / 2:.4f} (4 runs)" in line
    # MaxEnt - flat AL, the last column.
    assert line.rstrip(" |").endswith("(3 runs)")
    # A board of the paper's two learners only has no paired table.
    build_fig2("gridworld-fig2b", {k: v for k, v in rows.items() if "maxent" not in k}, tmp_path)
    assert "Paired differences" not in (tmp_path / "gridworld-fig2b.md").read_text()
