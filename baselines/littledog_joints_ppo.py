"""PPO (Stable-Baselines3) driving LittleDog's 12 joints directly on hal/LittleDogJoints-v0.

The end-to-end model-free baseline: no footstep planner, no gait controller, no learned
reward. One file, top to bottom: arguments, seeding, the env, training, scoring under the
env's TRUE reward (forward speed minus control cost minus a fall penalty) on the boards named
by --eval-boards, a model file and one result row per board.

Why the true reward only: the env's reward is not linear in features (there are no footstep
features at the joint level), so HAL's and flat AL's learned rewards, which weigh footstep
features, have nothing to be applied to here; they act through the planners instead (see
baselines/footstep_ppo.py). There is no optimal return to compare with either, so the rows
report the mean true return and whether the robot crossed the board
(reached ``board.goal_x`` without falling), not a suboptimality.

PPO rather than SAC: on one shared CPU core, SAC's gradient step per env step would cut the
affordable budget several-fold.

    python baselines/littledog_joints_ppo.py --total-timesteps 30000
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

import gymnasium as gym
from stable_baselines3 import PPO

from hal_learn.evaluate import HeldOutProblem, evaluate
from hal_learn.experiments import sb3 as harness

ENV_ID = "hal/LittleDogJoints-v0"


@dataclass
class Args:
    """PPO on hal/LittleDogJoints-v0 with the env's true reward."""

    board: Literal["flat", "training", "testing"] = "flat"
    """Board to train on."""
    eval_boards: str = "flat,training"
    """Comma-separated boards to score on (flat, training, testing)."""
    total_timesteps: int = 30_000
    """Environment steps of training (one step = 20 ms of simulated time)."""
    max_episode_steps: int = 500
    """Step limit of training and evaluation episodes (the registry's is 1000 = 20 s)."""
    learning_rate: float = 3e-4
    """Adam step size."""
    n_steps: int = 1024
    """Rollout length per update."""
    batch_size: int = 64
    """Minibatch size."""
    n_epochs: int = 10
    """Optimisation epochs per update."""
    gamma: float = 0.99
    """Discount factor."""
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
        bad = [b for b in self.eval_boards.split(",") if b not in ("flat", "training", "testing")]
        if bad or not self.eval_boards:
            raise ValueError(f"--eval-boards takes a comma-separated list of flat, training, testing; got {bad}")


def crossed(terminated: bool, truncated: bool, info: dict) -> bool:
    return bool(info.get("success", False))


class HoldStance:
    """Scripted reference: hold the nominal stance (no progress, no fall, no control cost)."""

    def start_episode(self, env: gym.Env) -> None:
        self.action = env.unwrapped.stance_action()

    def predict(self, observation, state=None, episode_start=None, deterministic=False):
        return self.action, None


def main(argv: list[str] | None = None) -> list[dict]:
    args = harness.parse_args(Args, argv)
    rows_file = harness.rows_file_of(args)

    # --- seeding: everything random below draws from these -------------------------------
    harness.seed_everything(args.seed, args.threads)

    t0 = time.perf_counter()
    tag = f"littledog_joints_ppo_{args.board}_seed{args.seed}"
    out = Path(args.out_dir)
    out.mkdir(parents=True, exist_ok=True)

    # --- env -----------------------------------------------------------------------------
    env = gym.make(ENV_ID, board=args.board, max_episode_steps=args.max_episode_steps)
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
        seed=args.seed,
        device="cpu",
        verbose=0,
    )
    progress = harness.progress_callback(args.total_timesteps, args.progress, success=lambda info: crossed(True, False, info))
    harness.quiet_logger(model)
    model.learn(total_timesteps=args.total_timesteps, callback=progress)
    model_path = out / f"{tag}.zip"
    harness.save_model(model, model_path)  # atomic: a kill mid-save keeps the old model whole
    train_seconds = time.perf_counter() - t0

    # --- score under the true reward -----------------------------------------------------
    rows = []
    for board in args.eval_boards.split(","):
        t1 = time.perf_counter()
        problem = HeldOutProblem(
            name=f"board={board}", env_id=ENV_ID, env_kwargs={"board": board}, v_star=None,
            max_episode_steps=args.max_episode_steps,
        )
        report = evaluate(model, [problem], success=crossed, seed=args.seed)
        bench = f"littledog joints {board} board"
        seconds = train_seconds + time.perf_counter() - t1
        kwargs = {**harness.as_json_args(args), "obs": "proprioception + height scan", "command": harness.command_line()}
        row = harness.result_row(
            id=harness.row_id(f"sb3/{bench}/ppo", kwargs),
            kind="sb3",
            algo=f"PPO joints (trained on {args.board})",
            reward="true",
            benchmark=bench,
            report=report,
            env_steps=model.num_timesteps,
            seconds=seconds,
            kwargs=kwargs,
            notes={"model": str(model_path), **progress.summary()},
        )
        harness.write_row(rows_file, row)
        rows.append(row)
        # The same evaluator on a scripted policy: what standing still scores on this board
        # (its reset noise draws from the seed).
        ref_kwargs = {"max_episode_steps": args.max_episode_steps, "seed": args.seed, "obs": "-"}
        ref = evaluate(HoldStance(), [problem], success=crossed, seed=args.seed)
        harness.write_row(rows_file, harness.result_row(
            id=harness.row_id(f"scripted/{bench}/hold-stance", ref_kwargs), kind="scripted", algo="hold the stance (scripted)",
            reward="true", benchmark=bench, report=ref, env_steps=0, seconds=0.0, kwargs=ref_kwargs,
        ))
        ep = report.episodes[0]
        print(
            f"PPO joints on the {board} board: true return {ep.true_return:.2f}, crossed={ep.success}, "
            f"{ep.steps} steps; {model.num_timesteps} env steps, {seconds:.1f} s"
        )
    return rows


if __name__ == "__main__":
    main()
