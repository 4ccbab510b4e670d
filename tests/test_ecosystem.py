"""Issue 15, fitting the ecosystem a user already lives in: scratch outputs by default (a tiny
run of every SB3 script leaves the committed leaderboards byte for byte as they were), row ids
and leaderboard lines that name every setting, the shipped advice as package data (found from
any directory), and the CLI's clear errors."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import pytest

from hal_learn import cli
from hal_learn.experiments import quadruped as q
from hal_learn.experiments import sb3 as harness
from hal_learn.runner import read_rows
from _scripts import load_script

ROOT = Path(__file__).resolve().parents[1]


def _load_script(name: str):
    return load_script("baselines", name)


def _digest(folder: Path) -> dict[str, str]:
    return {p.relative_to(folder).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


TINY_GRID = ["--total-timesteps", "64", "--rooms-per-side", "2", "--room-size", "3", "--max-episode-steps", "20",
             "--train-mdps", "1", "--holdout", "2", "--budget", "25", "--no-progress"]


def test_sb3_scripts_at_a_tiny_budget_leave_the_committed_leaderboards_unchanged(tmp_path, monkeypatch):
    """Every baseline script, run with its defaults from a checkout-like folder (a copy of the
    committed leaderboards/ beside it), writes only under runs/sb3/; the real leaderboards/ and
    the copy are byte for byte unchanged, and the tiny rows never share an id with a committed one."""
    pytest.importorskip("stable_baselines3")
    committed = ROOT / "leaderboards"
    before = _digest(committed)
    work = tmp_path / "checkout"
    (work / "leaderboards").mkdir(parents=True)
    for p in committed.glob("sb3.*"):
        (work / "leaderboards" / p.name).write_bytes(p.read_bytes())
    copy_before = _digest(work / "leaderboards")
    monkeypatch.chdir(work)  # the scripts' defaults are relative, as for a user at the repo root

    rows = [
        _load_script("gridworld_ppo").main(["--reward", "true", "--n-steps", "64", "--batch-size", "32", "--n-epochs", "1", *TINY_GRID]),
        _load_script("gridworld_dqn").main(["--reward", "hal", "--learning-starts", "50", *TINY_GRID]),
        *_load_script("footstep_ppo").main(["--total-timesteps", "64", "--n-steps", "64", "--n-epochs", "1", "--no-progress"]),
        *_load_script("littledog_joints_ppo").main(["--total-timesteps", "64", "--n-steps", "64", "--n-epochs", "1",
                                                    "--max-episode-steps", "20", "--eval-boards", "flat", "--no-progress"]),
    ]
    doc = _load_script("make_leaderboard").main([])

    assert _digest(committed) == before
    assert _digest(work / "leaderboards") == copy_before
    scratch = work / harness.SCRATCH_ROWS
    written = {r["id"] for r in read_rows(scratch)}
    assert {r["id"] for r in rows} <= written
    assert (work / "runs" / "sb3" / "sb3.json").exists() and (work / "runs" / "sb3" / "sb3.md").exists()
    assert all(Path(r["result"]["model"]).resolve().is_relative_to(work / "runs" / "sb3") for r in rows)
    committed_ids = {r["id"] for r in read_rows(committed / "sb3.rows.jsonl")}
    # (a planner row on the same board is the same experiment, and may share its id)
    assert not {r["id"] for r in rows} & committed_ids
    assert all("total_timesteps=64" in r["id"] for r in rows)
    assert {e["benchmark"] for e in doc["entries"]} >= {"footstep training board", "littledog joints flat board"}


def test_publish_takes_no_other_rows_file():
    pytest.importorskip("stable_baselines3")
    mod = _load_script("gridworld_ppo")
    with pytest.raises(ValueError, match="--publish"):
        harness.parse_args(mod.Args, ["--publish", "--rows-file", "elsewhere.jsonl"])
    args = harness.parse_args(mod.Args, ["--publish"])
    assert harness.rows_file_of(args) == harness.PUBLISHED_ROWS
    assert harness.rows_file_of(harness.parse_args(mod.Args, [])) == harness.SCRATCH_ROWS


def test_row_ids_name_every_result_setting_and_only_those():
    kw = {"total_timesteps": 256, "learning_rate": 3e-4, "reward_file": None, "obs": "state", "seed": 1,
          "out_dir": "x", "rows_file": "y.jsonl", "progress": False, "publish": True, "command": "python ..."}
    rid = harness.row_id("sb3/g/ppo", kw)
    assert rid == "sb3/g/ppo/learning_rate=0.0003/obs=state/reward_file=null/seed=1/total_timesteps=256"
    # the order the settings were recorded in does not matter; where files went does not either
    assert harness.row_id("sb3/g/ppo", dict(reversed(list(kw.items())))) == rid
    assert harness.row_id("sb3/g/ppo", {**kw, "out_dir": "elsewhere", "progress": True}) == rid
    assert harness.row_id("sb3/g/ppo", {**kw, "total_timesteps": 100_000}) != rid


def test_leaderboard_never_averages_rows_of_different_settings(tmp_path):
    """Two replicates (seeds) of one setting form one line; a 256-step run is its own line,
    labelled with the setting that tells it apart (the issue's 0.25 -> 1.56 merge)."""
    from hal_learn.evaluate import EpisodeScore, EvalReport

    def row(steps: int, seed: int, sub: float) -> dict:
        kw = {"reward": "hal", "obs": "state", "total_timesteps": steps, "seed": seed, "command": "c"}
        ep = EpisodeScore(problem="p", true_return=-10 * (1 + sub), v_star=-10.0, suboptimality=sub, success=True, steps=5)
        report = EvalReport(episodes=(ep,))
        return harness.result_row(id=harness.row_id("sb3/g/ppo", kw), kind="sb3", algo="PPO", reward="hal",
                                  benchmark="g", report=report, env_steps=steps, seconds=1.0, kwargs=kw)

    rows_file = tmp_path / "sb3.rows.jsonl"
    for r in (row(100_000, 0, 0.2), row(100_000, 1, 0.3), row(256, 0, 1.5)):
        harness.write_row(rows_file, r)
    doc = harness.build_leaderboard(rows_file, tmp_path)
    lines = {e["settings"]["total_timesteps"]: e for e in doc["entries"]}
    assert set(lines) == {100_000, 256}
    assert lines[100_000]["seeds"] == 2 and lines[100_000]["suboptimality"] == pytest.approx(0.25)
    assert lines[256]["seeds"] == 1 and lines[256]["suboptimality"] == pytest.approx(1.5)
    md = (tmp_path / "sb3.md").read_text()
    assert "| PPO [total_timesteps=256] |" in md and "| PPO [total_timesteps=100000] |" in md


def test_cli_outputs_are_scratch_unless_published():
    p = cli.build_parser()
    out = lambda argv: cli._out_dir(p.parse_args(argv), "gridworld-fig2b")  # noqa: E731
    assert out(["gridworld", "fig2b"]) == Path("runs/gridworld-fig2b")
    assert out(["gridworld", "fig2b", "--quick"]) == Path("runs/quick/gridworld-fig2b")
    assert out(["gridworld", "fig2b", "--publish"]) == Path("leaderboards")
    assert out(["gridworld", "fig2b", "--out", "elsewhere"]) == Path("elsewhere")
    with pytest.raises(SystemExit, match="never published"):
        out(["gridworld", "fig2b", "--quick", "--publish"])
    with pytest.raises(SystemExit, match="no other --out"):
        out(["gridworld", "fig2b", "--publish", "--out", "elsewhere"])
    assert p.parse_args(["gridworld", "demo"]).out.parts[0] == "runs"


def test_every_cli_option_has_help_text():
    missing = []

    def walk(parser, where):
        for action in parser._actions:
            if action.dest == "help":
                continue
            if hasattr(action, "choices") and isinstance(action.choices, dict):  # sub-commands
                for name, sub in action.choices.items():
                    walk(sub, f"{where} {name}")
            elif not action.help:
                missing.append(f"{where} {'/'.join(action.option_strings) or action.dest}")

    walk(cli.build_parser(), "hal")
    assert not missing, missing


@pytest.mark.parametrize("argv, message", [
    (["leaderboard", "sb3", "--out", "{tmp}"], "no rows file"),
    (["leaderboard", "nope"], "unknown leaderboard 'nope'"),
    (["leaderboard", "littledog-table1", "--out", "{tmp}"], "no rows file"),
])
def test_leaderboard_errors_are_clear(tmp_path, capsys, argv, message):
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    with pytest.raises(SystemExit) as exc:
        cli.main(argv)
    assert message in str(exc.value) and str(exc.value).startswith("hal: error:")


def test_leaderboard_sb3_rebuilds_from_rows(tmp_path, capsys):
    (tmp_path / "sb3.rows.jsonl").write_bytes((ROOT / "leaderboards" / "sb3.rows.jsonl").read_bytes())
    assert cli.main(["leaderboard", "sb3", "--out", str(tmp_path)]) == 0
    assert (tmp_path / "sb3.json").read_bytes() == (ROOT / "leaderboards" / "sb3.json").read_bytes()
    assert "# Model-free agents" in capsys.readouterr().out


# --- the shipped advice is package data ------------------------------------------------------
def test_shipped_advice_lives_in_the_package():
    assert q.SHIPPED_ADVICE_DIR.is_absolute()
    assert q.SHIPPED_ADVICE_DIR.is_relative_to(Path(q.__file__).resolve().parents[1])
    for name in (q.BODY_DEMO_FILE, q.CORRECTIONS_FILE, q.HAL_REWARD_FILE):
        assert (q.SHIPPED_ADVICE_DIR / name).is_file(), name
    # setuptools ships them: the package-data globs in pyproject.toml match every file
    import tomllib

    globs = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["package-data"]["hal_learn"]
    pkg = Path(q.__file__).resolve().parents[1]
    shipped = {p for g in globs for p in pkg.glob(g)}
    assert shipped == set(q.SHIPPED_ADVICE_DIR.iterdir())


def test_table1_run_from_another_directory_reads_the_shipped_advice(tmp_path, monkeypatch):
    """``hal quadruped table1`` from a folder with no advice/ learns from the shipped advice and
    collects nothing (it used to re-collect it silently)."""
    monkeypatch.chdir(tmp_path)
    seen = {}

    class Reached(Exception):
        pass

    def learn_all(data):
        seen["data"] = data
        raise Reached

    monkeypatch.setattr(q, "collect_training_data", lambda *a, **k: pytest.fail("re-collected the advice"))
    monkeypatch.setattr(q, "learn_all", learn_all)
    with pytest.raises(Reached):
        cli.main(["quadruped", "table1", "--quick", "--workers", "1", "--no-progress"])
    shipped = q.load_training_data(q.SHIPPED_ADVICE_DIR / q.BODY_DEMO_FILE, q.SHIPPED_ADVICE_DIR / q.CORRECTIONS_FILE)
    got = seen["data"]
    assert got.body_demo.n_actions == shipped.body_demo.n_actions > 0
    assert len(got.corrections) == len(shipped.corrections) == q.N_CORRECTIONS
    assert list(tmp_path.iterdir()) == []  # nothing written before the sweep


def test_quadruped_advice_writes_scratch_unless_published(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit, match="--corrections must be >= 1"):
        cli.main(["quadruped", "advice", "--corrections", "0"])
    with pytest.raises(SystemExit, match="takes no --out"):
        cli.main(["quadruped", "advice", "--publish", "--out", "x"])
    with pytest.raises(SystemExit, match="takes no --out"):
        cli.main(["quadruped", "reward", "--publish", "--out", "x"])


def test_shipped_hal_reward_is_table1s_hal_fit_on_the_shipped_advice(tmp_path):
    """hal_learn/data/quadruped/hal-learned-reward.json (what baselines/footstep_ppo.py
    --reward-file trains on) is the reward Table 1's HAL condition learns from the shipped
    advice, and ``hal quadruped reward`` regenerates it byte for byte."""
    from hal_learn.rewards import LinearReward

    shipped_file = q.SHIPPED_ADVICE_DIR / q.HAL_REWARD_FILE
    shipped = LinearReward.load(shipped_file)
    data = q.load_training_data()
    fresh = q.hal_reward(data)
    assert shipped.feature_names == fresh.feature_names
    assert shipped.w.tolist() == fresh.w.tolist(), "stale: regenerate with `python -m hal_learn.cli quadruped reward --publish`"
    # the same weights as learn_all's, which Table 1 plans with
    assert fresh.w.tolist() == q.learn_all(data)["hal"]["w"]
    assert abs(fresh.w).sum() > 0.1  # a real fit, not the zero vector
    assert cli.main(["quadruped", "reward", "--out", str(tmp_path)]) == 0
    assert (tmp_path / q.HAL_REWARD_FILE).read_bytes() == shipped_file.read_bytes()


def test_quadruped_advice_writes_the_hal_reward_beside_it(tmp_path, monkeypatch):
    """Collecting advice also fits and writes its HAL reward, so a republished advice never
    leaves the shipped reward behind (the collection itself is replaced by the shipped advice)."""
    monkeypatch.setattr(q, "collect_training_data", lambda k: q.load_training_data())
    assert cli.main(["quadruped", "advice", "--out", str(tmp_path)]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([q.BODY_DEMO_FILE, q.CORRECTIONS_FILE, q.HAL_REWARD_FILE])
    assert (tmp_path / q.HAL_REWARD_FILE).read_bytes() == (q.SHIPPED_ADVICE_DIR / q.HAL_REWARD_FILE).read_bytes()
