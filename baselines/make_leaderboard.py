"""Build sb3.{json,md} from the rows the baseline scripts appended: in runs/sb3/ by default
(the scripts' scratch rows), in leaderboards/ with --publish (the committed rows).

Before building, it adds the planners' rows on the same held-out problems, scored by the same
evaluator: for every gridworld configuration the SB3 rows name (grid size, step limit, seed,
run, held-out count, learner budget), the flat planner and the hierarchical planner with the
true, HAL and flat AL weights; for the footstep boards, the receding-horizon footstep planner
with the true weights and with every learned reward file an SB3 footstep row trained on. The
planner rows are appended to the same rows file (the latest row per id wins), so the table is
always rebuilt from rows alone.

    python baselines/make_leaderboard.py             # runs/sb3/sb3.rows.jsonl -> runs/sb3/sb3.{json,md}
    python baselines/make_leaderboard.py --publish   # leaderboards/sb3.rows.jsonl -> leaderboards/sb3.{json,md}
"""

from __future__ import annotations

import sys
from pathlib import Path

# `python benchmarks/x.py` puts the script's folder, not the cwd, first on sys.path, so an editable
# install of another checkout would be what runs: this checkout's packages come first.
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from dataclasses import dataclass

from hal_learn.experiments import sb3 as harness
from hal_learn.rewards import LinearReward
from hal_learn.runner import latest_rows


@dataclass
class Args:
    """Rebuild the SB3 leaderboard, planner rows included."""

    rows_file: str = harness.SCRATCH_ROWS
    """The rows the baseline scripts appended (default: their scratch rows)."""
    out_dir: str = harness.SCRATCH_DIR
    """Where sb3.json and sb3.md are written."""
    publish: bool = False
    """Read and write the committed leaderboard (leaderboards/sb3.rows.jsonl -> leaderboards/sb3.{json,md})."""
    planners: bool = True
    """Add (or refresh) the planner rows before building."""

    def __post_init__(self) -> None:
        if self.publish:
            if (self.rows_file, self.out_dir) not in ((harness.SCRATCH_ROWS, harness.SCRATCH_DIR), (harness.PUBLISHED_ROWS, harness.PUBLISHED_DIR)):
                raise ValueError("--publish reads leaderboards/sb3.rows.jsonl and writes leaderboards/; it takes no --rows-file or --out-dir")
            self.rows_file, self.out_dir = harness.PUBLISHED_ROWS, harness.PUBLISHED_DIR


def _reward_file(recorded: str) -> Path:
    """The reward file a row trained on. Rows recorded before the shipped advice became package
    data name ``advice/quadruped/<file>``; that file now lives in ``SHIPPED_ADVICE_DIR``."""
    path = Path(recorded)
    if not path.exists() and path.parent.as_posix() == "advice/quadruped":
        from hal_learn.experiments.quadruped import SHIPPED_ADVICE_DIR

        return SHIPPED_ADVICE_DIR / path.name
    return path


def main(argv: list[str] | None = None) -> dict:
    args = harness.parse_args(Args, argv)
    if not Path(args.rows_file).exists():
        raise SystemExit(f"make_leaderboard: no rows file {args.rows_file}: run a baseline script first"
                         + ("" if args.publish else " (or pass --publish for the committed leaderboard)"))
    rows = [r for r in latest_rows(args.rows_file).values() if r.get("kind") == "sb3" and r.get("status") == "ok"]

    if args.planners:
        # --- gridworld: one planner block per configuration the SB3 rows used -------------
        configs = {}
        for r in rows:
            kw = r["kwargs"]
            if "rooms_per_side" not in kw:
                continue
            key = (kw["rooms_per_side"], kw["room_size"], kw["max_episode_steps"], kw["seed"], kw["run"], kw["holdout"], kw["budget"])
            configs[key] = r["result"]["benchmark"]
        for (rps, size, steps, seed, run, holdout, budget), bench in sorted(configs.items()):
            grid = harness.grid_kwargs(rps, size)
            problems = harness.gridworld_problems(seed=seed, run=run, holdout=holdout, grid=grid, max_episode_steps=steps)
            weights = {src: harness.learned_reward(src, seed=seed, run=run, budget=budget)[0] for src in harness.REWARD_SOURCES}
            extra = {"seed": seed, "run": run, "holdout": holdout, "budget": budget, "max_episode_steps": steps, "obs": "full MDP"}
            for row in harness.planner_rows(weights, problems, benchmark=bench, extra=extra):
                row["id"] += f"/budget={budget}/holdout={holdout}/steps={steps}/seed={seed}/run={run}"
                harness.write_row(args.rows_file, row)
                print(f"{bench}: {row['result']['algo']} with {row['result']['reward']} w: suboptimality {row['result']['suboptimality']:.4f}")

        # --- footsteps: the planner with the true weights and every learned file used -------
        foot = [r for r in rows if r["result"]["benchmark"].startswith("footstep ")]
        if foot:
            weights = {"true": harness.footstep_true_reward()}
            for r in foot:
                if r["kwargs"].get("reward_file"):
                    weights[r["kwargs"]["reward"]] = LinearReward.load(_reward_file(r["kwargs"]["reward_file"]))
            for row in harness.footstep_planner_rows(weights, harness.footstep_problems(("training", "testing"))):
                harness.write_row(args.rows_file, {**row, "kwargs": {"obs": "full board"}})
                print(f"{row['result']['benchmark']}: footstep planner with {row['result']['reward']} w: true return {row['result']['mean_return']:.1f}")

    doc = harness.build_leaderboard(args.rows_file, args.out_dir)
    print(f"wrote {args.out_dir}/sb3.json and {args.out_dir}/sb3.md ({len(doc['entries'])} rows)")
    return doc


if __name__ == "__main__":
    main()
