"""Stable-Baselines3 baselines next to the planners: tasks, scoring and the leaderboard.

The scripts in ``baselines/`` train model-free agents on the true reward or on the rewards HAL
and flat apprenticeship learning learn; this package holds what they share, so each script
reads top to bottom and the numbers stay comparable with the Figure 2 leaderboards. Its parts:

- :mod:`.gridworld`: ``hal/MultiRoomGrid-v0`` (learned rewards, held-out problems, the training
  env, :class:`~.gridworld.GridworldArgs` and :func:`~.gridworld.train_gridworld_agent` that
  the PPO and DQN scripts share, the planners' rows);
- :mod:`.footstep`: ``hal/Footstep-v0`` (learned reward from ``info["features"]``, the boards
  as problems, the receding-horizon planner's rows);
- :mod:`.leaderboard`: result rows and ``sb3.{json,md}`` (in ``runs/sb3/`` by default,
  ``leaderboards/`` with ``--publish``);
- :mod:`.scripts`: argparse from a dataclass, seeding, the progress callback, row writing,
  row ids that name every setting, and scratch-by-default rows files.

The training-env wrappers are public in :mod:`hal_envs.wrappers` (``MdpPool``,
``DistanceShaping``, ``NeighbourFeatures``) and the learned reward in :mod:`hal_learn.rewards`
(``LearnedRewardWrapper``); the names below re-export them with the rest, so
``from hal_learn.experiments import sb3 as harness`` gives a script everything. Nothing here
imports torch or SB3 at module level.
"""

from hal_envs.wrappers import DistanceShaping, MdpPool, NeighbourFeatures, NeighbourFeaturesPolicy

from .footstep import (
    FOOTSTEP_ENV_ID,
    footstep_planner,
    footstep_planner_rows,
    footstep_problems,
    footstep_success,
    footstep_true_reward,
    make_footstep_env,
)
from .gridworld import (
    GRID_ENV_ID,
    OBS_MODES,
    REWARD_SOURCES,
    SMALL_GRID,
    SMALL_GRID_STEPS,
    STEP_LIMIT_FACTOR,
    GridworldArgs,
    grid_kwargs,
    grid_label,
    gridworld_problems,
    learned_reward,
    make_gridworld_env,
    mean_cell_cost,
    planner_rows,
    policy_for,
    train_gridworld_agent,
    training_mdp_seeds,
)
from .leaderboard import build_leaderboard, markdown, result_row
from .scripts import (
    NON_RESULT_SETTINGS,
    PUBLISHED_DIR,
    PUBLISHED_ROWS,
    REPLICATE_SETTINGS,
    SCRATCH_DIR,
    SCRATCH_ROWS,
    as_json_args,
    command_line,
    parse_args,
    progress_callback,
    quiet_logger,
    result_settings,
    row_id,
    rows_file_of,
    save_model,
    seed_everything,
    write_row,
)

from . import footstep, gridworld, leaderboard, scripts  # the parts, for their __all__

__all__ = [
    "MdpPool",
    "DistanceShaping",
    "NeighbourFeatures",
    "NeighbourFeaturesPolicy",
    *gridworld.__all__,
    *footstep.__all__,
    *leaderboard.__all__,
    *scripts.__all__,
]
