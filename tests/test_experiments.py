"""The Figure 2 harness: exact budgets, determinism of the leaderboard JSON, CLI smoke runs."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from hal_learn.cli import main
from hal_learn.evaluate import suboptimality
from hal_learn.experiments import gridworld as gw
from hal_learn.experiments.leaderboard import build_fig2, rebuild, rows_path
from hal_learn.runner import latest_rows, run_sweep


@pytest.mark.parametrize("budget", [1, 2, 25, 37, 100])
def test_both_learners_get_exactly_the_budget(budget):
    demos, advice, n = gw._hal_budget(0, 0, budget, "optimal")
    assert sum(d.n_actions for d in demos) + len(advice) == budget
    # HAL's examples are split evenly between room actions and greedy actions.
    assert abs(sum(d.n_actions for d in demos) - len(advice)) <= 1
    flat, m = gw._flat_budget(0, 0, budget)
    assert sum(d.n_actions for d in flat) == budget
    assert n == len(demos) and m == len(flat)


def test_suboptimality_definition():
    assert suboptimality(-100.0, -100.0) == 0.0
    assert suboptimality(-100.0, -150.0) == pytest.approx(0.5)
    assert suboptimality(100.0, 50.0) == pytest.approx(0.5)  # |V*|: positive optima too


def test_reference_true_weights_are_optimal_for_the_flat_controller():
    res = gw.reference_job(seed=0, run=0, weights="true", controller="flat", holdout=2)
    assert res["suboptimality"] == pytest.approx(0.0, abs=1e-12)
    res = gw.reference_job(seed=0, run=0, weights="zero", controller="flat", holdout=2)
    assert res["suboptimality"] > 0.05


def _tiny(kind: str):
    proto = gw.Protocol(runs=2, holdout=2, xs=(25,) if kind == "fig2b" else (1,))
    return gw.fig2b_jobs(proto) if kind == "fig2b" else gw.fig2c_jobs(proto)


@pytest.mark.parametrize("kind", ["fig2b", "fig2c"])
def test_same_seed_same_leaderboard_json(tmp_path, kind):
    docs = []
    for rep in range(2):
        out = tmp_path / f"rep{rep}"
        out.mkdir()
        name = f"gridworld-{kind}"
        run_sweep(_tiny(kind), rows_path(out, name), backend="inline", progress=False)
        build_fig2(name, latest_rows(rows_path(out, name)), out)
        docs.append((out / f"{name}.json").read_bytes())
        assert (out / f"{name}.png").stat().st_size > 1000
        assert "| 1 |" in (out / f"{name}.md").read_text() or "| 25 |" in (out / f"{name}.md").read_text()
    assert docs[0] == docs[1]
    doc = json.loads(docs[0])
    assert {p["method"] for p in doc["points"]} == ({"hal", "flat"} if kind == "fig2b" else {"hal", "high", "low"})
    assert all(0.0 <= p["suboptimality_mean"] < 1.0 for p in doc["points"])


def test_cli_quick_profile_and_rebuild(tmp_path, capsys):
    out = tmp_path / "lb"
    rc = main(["gridworld", "fig2c", "--quick", "--runs", "1", "--holdout", "2", "--backend", "inline", "--no-progress", "--out", str(out)])
    assert rc == 0
    printed = capsys.readouterr().out
    assert "Figure 2(c)" in printed and "Low-level only" in printed
    first = (out / "gridworld-fig2c.json").read_bytes()
    (out / "gridworld-fig2c.json").unlink()
    rebuild("gridworld-fig2c", out)
    again = json.loads((out / "gridworld-fig2c.json").read_bytes())
    assert again["points"] == json.loads(first)["points"]


def test_cli_demo_writes_a_picture(tmp_path, capsys):
    png = tmp_path / "demo.png"
    assert main(["gridworld", "demo", "--out", str(png)]) == 0
    text = capsys.readouterr().out
    assert "10360 states" in text and "hierarchical path" in text
    assert png.stat().st_size > 5000


def test_cli_rejects_bad_arguments():
    with pytest.raises(SystemExit):
        main(["gridworld", "fig2b", "--runs", "0"])
    with pytest.raises(SystemExit):
        main(["gridworld", "fig9"])
    with pytest.raises(ValueError, match="unknown leaderboard"):
        rebuild("nope", ".")


def test_protocol_and_job_bad_input():
    with pytest.raises(ValueError, match="runs and holdout"):
        gw.Protocol(runs=0, holdout=1, xs=(1,))
    with pytest.raises(ValueError, match="xs must be positive"):
        gw.Protocol(runs=1, holdout=1, xs=(0,))
    with pytest.raises(ValueError, match="room_advice"):
        gw.Protocol(runs=1, holdout=1, xs=(1,), room_advice="psychic")
    with pytest.raises(ValueError, match="method must be one of"):
        gw.fig2b_job(seed=0, run=0, budget=10, method="magic", holdout=1)


def test_hal_command_is_installed():
    out = subprocess.run([sys.executable, "-m", "hal_learn.cli", "--help"], capture_output=True, text=True, check=True)
    assert "gridworld" in out.stdout and "leaderboard" in out.stdout


def test_hal_envs_and_hal_learn_import_without_torch_or_sb3():
    """hal_envs (and the learner core) never import torch, SB3 or Ray, so they work where
    those are not installed."""
    code = (
        "import sys\n"
        "import gymnasium as gym, hal_envs, hal_learn\n"
        "for env_id in hal_envs.ENV_IDS:\n"
        "    gym.make(env_id).reset(seed=0)\n"
        "bad = sorted(m for m in ('torch', 'stable_baselines3', 'ray') if m in sys.modules)\n"
        "print(bad)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"


# --- the committed leaderboards reproduce (issue 14: the speed-ups change no result) ----------

COMMITTED_JOBS = {
    "gridworld-fig2b": [
        "fig2b/seed=0/run=3/budget=25/method=hal",
        "fig2b/seed=0/run=3/budget=50/method=flat",
        "reference/seed=0/run=3/weights=uniform/controller=hierarchical",
    ],
    "gridworld-fig2c": ["fig2c/seed=0/run=3/mdps=1/method=high", "fig2c/seed=0/run=3/mdps=2/method=low"],
}


@pytest.mark.parametrize("name, job_id", [(name, j) for name, ids in COMMITTED_JOBS.items() for j in ids])
def test_committed_figure2_rows_reproduce(name, job_id):
    from _committed_rows import committed_rows, rerun_equals_committed

    rerun_equals_committed(committed_rows(name, {job_id})[0])
