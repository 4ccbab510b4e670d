"""PPO (Stable-Baselines3) choosing footholds on hal/Footstep-v0, on a true or learned reward.

One file, top to bottom: arguments, seeding, the reward, the training env, training, scoring
under the TRUE reward on the training and testing boards (the boards of the paper's Table 1),
a model file and one result row per board.

Observation: the env's own, board-independent one (the 40 footstep features of all 49
candidate footholds, their feasibility mask, the swinging leg and the progress along the body
path), so one policy can generalise from the training board to the testing board. The body
path is the env's (planned under the true weights): the policy learns where to put the feet.
The true reward is the env's (the documented default weights, ``features.DEFAULT_WEIGHTS``);
a learned reward is a LinearReward JSON over ``FOOTSTEP_FEATURE_NAMES`` (``--reward-file``),
paid as w . phi of the chosen foothold; an infeasible foothold or a dead end pays the weight-free
``--fail-penalty`` in training. V* of a board is the true-weight receding-horizon planner's
return; the score is the env's own true reward, and a crossing that ends early is a failure.

    python baselines/footstep_ppo.py --total-timesteps 50000
"""

from __future__ import annotations

import sys
from pathlib import Path

# `python benchmarks/x.py` puts the script's folder, not the cwd, first on sys.path, so an editable
# install of another checkout would be what runs: this checkout's packages come first.
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import time
from dataclasses import dataclass
from typing import Literal

from stable_baselines3 import PPO

from hal_learn.evaluate import evaluate
from hal_learn.experiments import sb3 as harness
from hal_learn.rewards import LinearReward


@dataclass
class Args:
    """PPO on hal/Footstep-v0 with a true or learned reward."""

    reward: Literal["true", "hal", "feet", "path", "flat"] = "true"
    """Reward the agent trains on: the env's true default weights, or a learned one named by --reward-file."""
    reward_file: str | None = None
    """LinearReward JSON over FOOTSTEP_FEATURE_NAMES (required unless --reward true)."""
    board: Literal["training", "procedural"] = "training"
    """Board to train on: the fixed training board, or a new procedural board every episode."""
    total_timesteps: int = 50_000
    """Environment steps (footsteps) of training."""
    reward_scale: float = 0.1
    """Multiplies the reward for the optimiser (a footstep costs about 2 under the true weights)."""
    fail_penalty: float = -500.0
    """Training reward of an infeasible foothold or a dead end, the same for every reward source (the env's
    own, -10 - 20 per footstep left, is in true-weight units, and a learned w has its own scale). Scores use
    the env's reward, and charge a failed crossing what the reference plan still pays."""
    learning_rate: float = 3e-4
    """Adam step size."""
    n_steps: int = 512
    """Rollout length per update."""
    batch_size: int = 64
    """Minibatch size."""
    n_epochs: int = 10
    """Optimisation epochs per update."""
    gamma: float = 0.99
    """Discount factor."""
    ent_coef: float = 0.01
    """Entropy bonus."""
    seed: int = 0
    """Seed of the agent and the env."""
    out_dir: str = harness.SCRATCH_DIR
    """Where the model .zip goes."""
    rows_file: str = harness.SCRATCH_ROWS
    """JSON-lines file the result rows are appended to (scratch; --publish for the committed leaderboard)."""
    publish: bool = False
    """Append the rows to the committed leaderboards/sb3.rows.jsonl instead: for results you mean to publish."""
    progress: bool = True
    """Show a progress bar."""
    threads: int = 1
    """torch CPU threads."""

    def __post_init__(self) -> None:
        harness.rows_file_of(self)  # --publish with another --rows-file is refused before training
        if self.total_timesteps < 1:
            raise ValueError(f"--total-timesteps must be >= 1, got {self.total_timesteps}")
        if self.reward_scale <= 0:
            raise ValueError(f"--reward-scale must be > 0, got {self.reward_scale}")
        if (self.reward == "true") != (self.reward_file is None):
            raise ValueError(
                "--reward true uses the env's weights and takes no --reward-file; a learned reward "
                "(--reward hal/feet/path/flat) needs --reward-file PATH (a LinearReward JSON)"
            )


def main(argv: list[str] | None = None) -> list[dict]:
    args = harness.parse_args(Args, argv)
    rows_file = harness.rows_file_of(args)

    # --- seeding: everything random below draws from these -------------------------------
    harness.seed_everything(args.seed, args.threads)

    t0 = time.perf_counter()
    tag = f"footstep_ppo_{args.board}_{args.reward}_seed{args.seed}"
    out = Path(args.out_dir)
    out.mkdir(parents=True, exist_ok=True)

    # --- the reward ----------------------------------------------------------------------
    true_reward = harness.footstep_true_reward()
    reward = true_reward if args.reward_file is None else LinearReward.load(args.reward_file)
    reward.check_names(true_reward.feature_names, where="hal/Footstep-v0's FOOTSTEP_FEATURE_NAMES")

    # --- env -----------------------------------------------------------------------------
    env = harness.make_footstep_env(reward, board=args.board, reward_scale=args.reward_scale, fail_penalty=args.fail_penalty)
    env.reset(seed=args.seed)

    # --- train ---------------------------------------------------------------------------
    model = PPO(
        "MlpPolicy",
        env,
        learning_rate=args.learning_rate,
        n_steps=args.n_steps,
        batch_size=args.batch_size,
        n_epochs=args.n_epochs,
        gamma=args.gamma,
        ent_coef=args.ent_coef,
        seed=args.seed,
        device="cpu",
        verbose=0,
    )
    progress = harness.progress_callback(
        args.total_timesteps, args.progress,
        success=lambda info: harness.footstep_success(not info.get("TimeLimit.truncated", False), False, info),
    )
    harness.quiet_logger(model)
    model.learn(total_timesteps=args.total_timesteps, callback=progress)
    model_path = out / f"{tag}.zip"
    harness.save_model(model, model_path)  # atomic: a kill mid-save keeps the old model whole
    train_seconds = time.perf_counter() - t0

    # --- score under the true reward on both boards --------------------------------------
    rows = []
    for problem in harness.footstep_problems(("training", "testing")):
        t1 = time.perf_counter()
        report = evaluate(model, [problem], success=harness.footstep_success)
        bench = f"footstep {problem.env_kwargs['board']} board"
        seconds = train_seconds + time.perf_counter() - t1
        kwargs = {**harness.as_json_args(args), "obs": "candidate features", "command": harness.command_line()}
        row = harness.result_row(
            id=harness.row_id(f"sb3/{bench}/ppo", kwargs),
            kind="sb3",
            algo=f"PPO (trained on {args.board})",
            reward=args.reward,
            benchmark=bench,
            report=report,
            env_steps=model.num_timesteps,
            seconds=seconds,
            kwargs=kwargs,
            notes={"model": str(model_path), **progress.summary()},
        )
        harness.write_row(rows_file, row)
        rows.append(row)
        ep = report.episodes[0]
        print(
            f"PPO footsteps on the {problem.env_kwargs['board']} board: true return {ep.true_return:.1f} "
            f"(planner {ep.v_star:.1f}), suboptimality {ep.suboptimality:.4f}, crossed={ep.success}, "
            f"{ep.steps} footsteps; {model.num_timesteps} env steps, {seconds:.1f} s; row -> {rows_file}"
        )
    return rows


if __name__ == "__main__":
    main()
