"""PPO (Stable-Baselines3) on the multi-room gridworld, trained on a true or learned reward.

One file, top to bottom: arguments, seeding, the reward (w* or learned by HAL / flat AL from
Figure 2's training data, or loaded from a LinearReward JSON), the training env, training,
scoring under the TRUE reward on Figure 2's held-out MDPs (at this grid size), a model file
and one result row.

Observation (``--obs``): ``state`` (default) is the env's state id, which SB3 one-hot encodes;
a policy over it learns a route, and cannot see the features of a new MDP. ``coords`` is the
normalised (row, col). ``neighbours`` adds phi of the four cells one move away, so the policy
can react to the features of an unseen MDP. The agent trains on a pool of ``--train-mdps``
training MDPs (one drawn per episode) and is scored on held-out ones.

    python baselines/gridworld_ppo.py --reward hal --total-timesteps 100000
"""

from __future__ import annotations

import random
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
import torch
from stable_baselines3 import PPO

from hal_learn._io import atomic_save
from hal_learn.evaluate import evaluate
from hal_learn.experiments import sb3 as harness
from hal_learn.experiments.gridworld import _reward_seed
from hal_learn.rewards import LinearReward


@dataclass
class Args:
    """PPO on hal/MultiRoomGrid-v0 with a true or learned reward."""

    reward: Literal["true", "hal", "flat"] = "hal"
    """Reward the agent trains on: the true w*, or w learned by HAL / flat AL."""
    reward_file: str | None = None
    """Load the learned reward from this LinearReward JSON instead of learning it (--reward names it in the row)."""
    budget: int = 100
    """Expert actions HAL / flat AL learn from (Figure 2(b)'s x axis; full 111x111 training MDPs)."""
    total_timesteps: int = 100_000
    """Environment steps of training."""
    rooms_per_side: int = 3
    """Rooms per side of the grid (10 = the paper's 111x111 grid)."""
    room_size: int = 5
    """Cells per room side (10 = the paper's)."""
    max_episode_steps: int = 200
    """Step limit of training and evaluation episodes (2000 is the registry's for the full grid)."""
    obs: Literal["state", "coords", "neighbours"] = "state"
    """Observation: state id (one-hot), normalised (row, col), or (row, col) + the 4 neighbours' features."""
    train_mdps: int = 5
    """Training MDPs the agent sees (Figure 2's training seeds of this run, at this grid size)."""
    holdout: int = 10
    """Held-out MDPs it is scored on (Figure 2's held-out seeds)."""
    reward_scale: float = 0.15
    """Reward per step for the optimiser: each reward is divided by its mean cell cost on the training MDPs,
    then multiplied by this (max-margin learners fix w only up to scale); changes no optimal policy."""
    shaping: float = 0.2
    """Potential-based shaping F = gamma*Phi(s') - Phi(s), Phi(s) = -c * (moves from s to the goal), in scaled
    reward units; changes no optimal policy (Ng et al. 1999). 0 turns it off: then agents rarely find the goal."""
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
    ent_coef: float = 0.01
    """Entropy bonus (keeps exploring until the goal is found)."""
    seed: int = 0
    """Seed of the agent, the env pool and the Figure 2 seed blocks."""
    run: int = 0
    """Figure 2 run index: picks the true weights w* and the training / held-out MDPs."""
    out_dir: str = "runs/sb3"
    """Where the model .zip (and the reward JSON) go."""
    rows_file: str = "leaderboards/sb3.rows.jsonl"
    """JSON-lines file the result row is appended to."""
    progress: bool = True
    """Show a progress bar."""
    threads: int = 1
    """torch CPU threads."""

    def __post_init__(self) -> None:
        if self.total_timesteps < 1:
            raise ValueError(f"--total-timesteps must be >= 1, got {self.total_timesteps}")
        if self.train_mdps < 1 or self.holdout < 1:
            raise ValueError("--train-mdps and --holdout must be >= 1")
        if self.reward_scale <= 0:
            raise ValueError(f"--reward-scale must be > 0, got {self.reward_scale}")
        if self.shaping < 0:
            raise ValueError(f"--shaping must be >= 0 (0 turns it off), got {self.shaping}")
        if self.reward_file is not None and self.reward == "true":
            raise ValueError("--reward-file gives a learned reward: pass --reward hal or --reward flat with it")


def main(argv: list[str] | None = None) -> dict:
    args = harness.parse_args(Args, argv)

    # --- seeding: everything random below draws from these -------------------------------
    torch.set_num_threads(args.threads)
    random.seed(args.seed)
    np.random.seed(args.seed)
    torch.manual_seed(args.seed)

    t0 = time.perf_counter()
    grid = harness.grid_kwargs(args.rooms_per_side, args.room_size)
    grid_name = harness.grid_label(args.rooms_per_side, args.room_size)
    tag = f"gridworld_ppo_{args.rooms_per_side}x{args.room_size}_{args.reward}_{args.obs}_shaping{args.shaping}_run{args.run}_seed{args.seed}"
    out = Path(args.out_dir)
    out.mkdir(parents=True, exist_ok=True)

    # --- the reward ----------------------------------------------------------------------
    if args.reward_file is not None:
        reward, reward_info = LinearReward.load(args.reward_file), {"source": args.reward, "file": args.reward_file}
    else:
        reward, reward_info = harness.learned_reward(args.reward, seed=args.seed, run=args.run, budget=args.budget)
    reward.save(out / f"{tag}.reward.json")

    # --- env -----------------------------------------------------------------------------
    env = harness.make_gridworld_env(
        reward,
        mdp_seeds=harness.training_mdp_seeds(args.seed, args.run, args.train_mdps),
        reward_seed=_reward_seed(args.seed, args.run),
        grid=grid,
        obs_mode=args.obs,
        max_episode_steps=args.max_episode_steps,
        reward_scale=args.reward_scale,
        shaping_coef=args.shaping,
        gamma=args.gamma,
        rng_seed=args.seed,
    )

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
    progress = harness.progress_callback(args.total_timesteps, args.progress)
    model.learn(total_timesteps=args.total_timesteps, callback=progress)
    model_path = out / f"{tag}.zip"
    atomic_save(model_path, model.save)  # a kill mid-save keeps the old model whole

    # --- score under the true reward on held-out MDPs -----------------------------------
    problems = harness.gridworld_problems(
        seed=args.seed, run=args.run, holdout=args.holdout, grid=grid, obs_mode=args.obs,
        max_episode_steps=args.max_episode_steps,
    )
    report = evaluate(harness.policy_for(model, args.obs), problems)
    seconds = time.perf_counter() - t0
    row = harness.result_row(
        id=f"sb3/{grid_name}/ppo/reward={args.reward}/obs={args.obs}/shaping={args.shaping}/run={args.run}/seed={args.seed}",
        kind="sb3",
        algo="PPO" + (" (shaped)" if args.shaping > 0 else ""),
        reward=args.reward,
        benchmark=f"gridworld {grid_name}",
        report=report,
        env_steps=model.num_timesteps,
        seconds=seconds,
        kwargs={**harness.as_json_args(args), "command": harness.command_line()},
        notes={"model": str(model_path), "reward_info": reward_info, **progress.summary()},
    )
    harness.write_row(args.rows_file, row)
    print(
        f"PPO reward={args.reward} grid={grid_name}: suboptimality {report.suboptimality:.4f}, "
        f"success {100 * report.success_rate:.0f}% on {len(problems)} held-out MDPs, "
        f"{model.num_timesteps} env steps ({progress.summary()['train_success_rate']:.0%} of "
        f"{progress.episodes} training episodes reached the goal), {seconds:.1f} s; model {model_path}"
    )
    return row


if __name__ == "__main__":
    main()
