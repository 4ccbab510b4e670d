"""DQN (Stable-Baselines3) on the multi-room gridworld, trained on a true or learned reward.

The run is the one every gridworld script shares (:func:`hal_learn.experiments.sb3.train_gridworld_agent`):
seeding, the reward (w* or learned by HAL / flat AL from Figure 2's training data, or loaded
from a LinearReward JSON), the training env, training, scoring under the TRUE reward on
Figure 2's held-out MDPs (at this grid size), a model file and one result row. This file adds
DQN's hyperparameters and model; the task's settings are :class:`~hal_learn.experiments.sb3.GridworldArgs`.

Observation (``--obs``): ``state`` (default) is the env's state id, which SB3 one-hot encodes;
``coords`` is the normalised (row, col); ``neighbours`` adds phi of the four cells one move
away. The agent trains on a pool of ``--train-mdps`` training MDPs and is scored on held-out ones.

    python baselines/gridworld_dqn.py --reward hal --total-timesteps 100000
"""

from __future__ import annotations

import sys
from pathlib import Path

# `python benchmarks/x.py` puts the script's folder, not the cwd, first on sys.path, so an editable
# install of another checkout would be what runs: this checkout's packages come first.
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from dataclasses import dataclass

from stable_baselines3 import DQN

from hal_learn.experiments import sb3 as harness


@dataclass
class Args(harness.GridworldArgs):
    """DQN on hal/MultiRoomGrid-v0 with a true or learned reward."""

    learning_rate: float = 5e-4
    """Adam step size."""
    buffer_size: int = 50_000
    """Replay buffer capacity (transitions)."""
    learning_starts: int = 1000
    """Random-action steps before the first update."""
    batch_size: int = 64
    """Minibatch size."""
    train_freq: int = 4
    """Env steps between gradient steps."""
    target_update_interval: int = 1000
    """Env steps between target-network copies."""
    exploration_fraction: float = 0.3
    """Fraction of training over which epsilon decays from 1 to its final value."""
    exploration_final_eps: float = 0.05
    """Final epsilon of epsilon-greedy exploration."""


def main(argv: list[str] | None = None) -> dict:
    args = harness.parse_args(Args, argv)
    return harness.train_gridworld_agent(
        args,
        algo="dqn",
        make_model=lambda env: DQN(
            "MlpPolicy",
            env,
            learning_rate=args.learning_rate,
            buffer_size=args.buffer_size,
            learning_starts=args.learning_starts,
            batch_size=args.batch_size,
            train_freq=args.train_freq,
            target_update_interval=args.target_update_interval,
            exploration_fraction=args.exploration_fraction,
            exploration_final_eps=args.exploration_final_eps,
            gamma=args.gamma,
            seed=args.seed,
            device="cpu",
            verbose=0,
        ),
    )


if __name__ == "__main__":
    main()
