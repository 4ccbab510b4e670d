"""PPO (Stable-Baselines3) on the multi-room gridworld, trained on a true or learned reward.

The run is the one every gridworld script shares (:func:`hal_learn.experiments.sb3.train_gridworld_agent`):
seeding, the reward (w* or learned by HAL / flat AL from Figure 2's training data, or loaded
from a LinearReward JSON), the training env, training, scoring under the TRUE reward on
Figure 2's held-out MDPs (at this grid size), a model file and one result row. This file adds
PPO's hyperparameters and model; the task's settings are :class:`~hal_learn.experiments.sb3.GridworldArgs`.

Observation (``--obs``): ``state`` (default) is the env's state id, which SB3 one-hot encodes;
a policy over it learns a route, and cannot see the features of a new MDP. ``coords`` is the
normalised (row, col). ``neighbours`` adds phi of the four cells one move away, so the policy
can react to the features of an unseen MDP. The agent trains on a pool of ``--train-mdps``
training MDPs (one drawn per episode) and is scored on held-out ones.

    python baselines/gridworld_ppo.py --reward hal --total-timesteps 100000
"""

from __future__ import annotations

import sys
from pathlib import Path

# `python benchmarks/x.py` puts the script's folder, not the cwd, first on sys.path, so an editable
# install of another checkout would be what runs: this checkout's packages come first.
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from dataclasses import dataclass

from stable_baselines3 import PPO

from hal_learn.experiments import sb3 as harness


@dataclass
class Args(harness.GridworldArgs):
    """PPO on hal/MultiRoomGrid-v0 with a true or learned reward."""

    learning_rate: float = 3e-4
    """Adam step size."""
    n_steps: int = 1024
    """Rollout length per update."""
    batch_size: int = 64
    """Minibatch size."""
    n_epochs: int = 10
    """Optimisation epochs per update."""
    ent_coef: float = 0.01
    """Entropy bonus (keeps exploring until the goal is found)."""


def main(argv: list[str] | None = None) -> dict:
    args = harness.parse_args(Args, argv)
    return harness.train_gridworld_agent(
        args,
        algo="ppo",
        make_model=lambda env: PPO(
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
        ),
    )


if __name__ == "__main__":
    main()
