"""``hal/MultiRoomGrid-v0`` for model-free agents: rewards, problems, the training env, planner
rows and the whole train-and-score run the gridworld scripts share.

- :func:`learned_reward`: w for a reward source. ``"hal"`` and ``"flat"`` are the w of
  Figure 2(b)'s own job (:func:`hal_learn.experiments.gridworld.fig2b_job`: the paper's
  111 x 111 training MDPs, one demonstration per MDP, a budget of expert actions);
  ``"true"`` is w*. The weights weigh the same 40 features on any grid size, so a reward
  learned on the full grid is applied unchanged to the smaller grids the agents train on.
- :func:`gridworld_problems`: held-out problems for :func:`hal_learn.evaluate.evaluate`, on
  the same held-out MDP seeds as Figure 2 (built at the env's size), with V* from the expert.
- :func:`make_gridworld_env`: the training env (:class:`hal_envs.wrappers.MdpPool` of training
  MDPs, the learned reward, optional :class:`~hal_envs.wrappers.DistanceShaping`, optional
  :class:`~hal_envs.wrappers.NeighbourFeatures` observations).
- :class:`GridworldArgs` and :func:`train_gridworld_agent`: the settings and the run of
  ``baselines/gridworld_ppo.py`` and ``gridworld_dqn.py``, which add only their algorithm's
  hyperparameters and model.
- :func:`planner_rows`: the flat and hierarchical planners with each reward on the same problems.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Literal, Mapping, Sequence

import gymnasium as gym
import numpy as np

import hal_envs  # noqa: F401  (registers the hal/ env ids)
from hal_envs.gridworld import Expert, flat_plan, hierarchical_plan, make_gridworld, true_weights
from hal_envs.tabular import best_path, path_return, shortest_path
from hal_envs.wrappers import DistanceShaping, MdpPool, NeighbourFeatures, NeighbourFeaturesPolicy
from hal_learn.evaluate import HeldOutProblem, PathPolicy, evaluate
from hal_learn.experiments.gridworld import fig2b_job, holdout_mdp_seeds, reward_seed, training_mdp_seeds
from hal_learn.rewards import LearnedRewardWrapper, LinearReward

from .leaderboard import result_row
from .scripts import (
    SCRATCH_DIR,
    SCRATCH_ROWS,
    as_json_args,
    command_line,
    progress_callback,
    quiet_logger,
    row_id,
    rows_file_of,
    save_model,
    seed_everything,
    write_row,
)

__all__ = [
    "GRID_ENV_ID",
    "REWARD_SOURCES",
    "OBS_MODES",
    "SMALL_GRID",
    "SMALL_GRID_STEPS",
    "STEP_LIMIT_FACTOR",
    "learned_reward",
    "grid_kwargs",
    "grid_label",
    "gridworld_problems",
    "training_mdp_seeds",
    "make_gridworld_env",
    "mean_cell_cost",
    "policy_for",
    "GridworldArgs",
    "train_gridworld_agent",
    "planner_rows",
]

GRID_ENV_ID = "hal/MultiRoomGrid-v0"
REWARD_SOURCES = ("true", "hal", "flat")
#: ``state``/``coords`` are the env's own obs modes; ``neighbours`` adds the features of the
#: four cells one move away (what greedy advice compares), so a policy can react to features.
OBS_MODES = ("state", "coords", "neighbours")
#: The small grid where model-free agents reach the goal: 3 x 3 rooms of 5 x 5 cells (19 x 19
#: cells, 249 states, optimal paths of about 32 moves).
SMALL_GRID = {"rooms_per_side": 3, "room_size": 5}
#: Step limit on the small grid: about six times the optimal path length.
SMALL_GRID_STEPS = 200
#: The default step limit of a held-out problem is this many times its optimal path, and at
#: least SMALL_GRID_STEPS (the 111 x 111 grid's optimal paths take over 200 steps).
STEP_LIMIT_FACTOR = 6


# --- rewards ---------------------------------------------------------------------------------
def learned_reward(source: str, *, seed: int = 0, run: int = 0, budget: int = 200) -> tuple[LinearReward, dict]:
    """The reward an agent trains on, and a summary of how it was obtained.

    ``budget`` is the number of expert actions (Figure 2(b)'s x axis) HAL and flat AL learn
    from: the w is that of Figure 2(b)'s point (seed, run, budget, method).
    """
    names = tuple(f"f{k}" for k in range(40))
    if source == "true":
        return LinearReward(true_weights(reward_seed(seed, run)), names), {"source": "true"}
    if source not in REWARD_SOURCES:
        raise ValueError(f"reward source must be one of {REWARD_SOURCES}, got {source!r}")
    if budget < 1:
        raise ValueError(f"budget must be >= 1 expert action, got {budget}")
    # Figure 2(b)'s own job: the same data and learner as that figure's point (seed, run,
    # budget, method); its one-MDP evaluation on the full grid is cheap and ignored here.
    res = fig2b_job(seed=seed, run=run, budget=budget, method=source, holdout=1)
    info = {
        "source": source,
        "budget": int(budget),
        "examples": int(res["examples"]),
        "training_mdps": int(res["training_mdps"]),
        "converged": bool(res["converged"]),
        "fit_seconds": round(float(res["fit_seconds"]), 3),
    }
    return LinearReward(np.asarray(res["w"]), names), info


# --- problems --------------------------------------------------------------------------------
def grid_kwargs(rooms_per_side: int, room_size: int) -> dict[str, int]:
    if rooms_per_side < 1 or room_size < 2:
        raise ValueError(f"need rooms_per_side >= 1 and room_size >= 2, got {rooms_per_side} and {room_size}")
    return {"rooms_per_side": int(rooms_per_side), "room_size": int(room_size)}


def grid_label(rooms_per_side: int, room_size: int) -> str:
    size = rooms_per_side * (room_size + 1) + 1
    return f"{size}x{size} ({rooms_per_side}x{rooms_per_side} rooms of {room_size})"


def gridworld_problems(
    *,
    seed: int = 0,
    run: int = 0,
    holdout: int = 5,
    grid: Mapping[str, int] | None = None,
    obs_mode: str = "state",
    max_episode_steps: int | None = None,
) -> list[HeldOutProblem]:
    """Figure 2's held-out MDPs of (seed, run), at the given grid size, under the true reward.

    ``max_episode_steps`` (default: STEP_LIMIT_FACTOR times each problem's optimal path, at
    least SMALL_GRID_STEPS) must leave room for the optimal path; an episode that does not
    arrive is scored with the optimal cost of finishing from where it stopped.
    """
    grid = dict(SMALL_GRID if grid is None else grid)
    rs = reward_seed(seed, run)
    env_obs = "coords" if obs_mode == "neighbours" else obs_mode
    problems = []
    for mdp_seed in holdout_mdp_seeds(seed, run, holdout):
        kwargs = {"mdp_seed": mdp_seed, "reward_seed": rs, "obs_mode": env_obs, **grid}
        env = gym.make(GRID_ENV_ID, **kwargs)
        base = env.unwrapped
        ex = Expert(base.world, base.w)
        v_star = path_return(base.mdp, ex.trajectory, base.reward_vector)
        optimal_steps = int(ex.trajectory.size - 1)
        steps = max(SMALL_GRID_STEPS, STEP_LIMIT_FACTOR * optimal_steps) if max_episode_steps is None else int(max_episode_steps)
        if steps < optimal_steps:
            raise ValueError(
                f"max_episode_steps={steps} is shorter than the optimal path ({optimal_steps} steps) of held-out "
                f"problem mdp_seed={mdp_seed}: no policy could arrive; pass at least {optimal_steps} or leave it None"
            )
        # V*(s) for every state: a failed episode is charged the optimal cost of finishing.
        to_go = shortest_path(base.mdp, base.reward_vector).values - base.reward_vector
        problems.append(
            HeldOutProblem(
                name=f"mdp_seed={mdp_seed}",
                env_id=GRID_ENV_ID,
                env_kwargs=kwargs,
                v_star=float(v_star),
                start_reward=float(base.reward_vector[base.state]),
                max_episode_steps=steps,
                value_to_go=_ValueToGo(to_go),
            )
        )
        env.close()
    return problems


class _ValueToGo:
    """The optimal true return still to collect from a tabular env's state (picklable)."""

    def __init__(self, to_go: np.ndarray) -> None:
        self.to_go = np.asarray(to_go, dtype=np.float64)

    def __call__(self, env: gym.Env) -> float:
        return float(self.to_go[env.state])



# --- training envs ---------------------------------------------------------------------------
def make_gridworld_env(
    reward: LinearReward,
    *,
    mdp_seeds: Sequence[int],
    reward_seed: int,
    grid: Mapping[str, int],
    obs_mode: str = "state",
    max_episode_steps: int = SMALL_GRID_STEPS,
    reward_scale: float = 0.15,
    normalise: bool = True,
    shaping_coef: float = 0.0,
    gamma: float = 0.99,
    rng_seed: int = 0,
) -> gym.Env:
    """The training env: MDP pool -> learned reward (x scale) -> shaping -> observation.

    The true reward is also paid through the wrapper (with w*), so every reward source has
    ``info["true_reward"]``. Max-margin learners fix w only up to scale (HAL's w comes out
    several times smaller than w*), so with ``normalise`` each reward is first divided by its
    mean cell cost over the training MDPs (a property of w alone, no w* needed), then
    multiplied by ``reward_scale``: every source pays about ``reward_scale`` per step, and
    shaping weighs the same against each.
    """
    if obs_mode not in OBS_MODES:
        raise ValueError(f"obs_mode must be one of {OBS_MODES}, got {obs_mode!r}")
    env_obs = "coords" if obs_mode == "neighbours" else obs_mode
    env = gym.make(
        GRID_ENV_ID,
        mdp_seed=int(mdp_seeds[0]),
        reward_seed=int(reward_seed),
        obs_mode=env_obs,
        max_episode_steps=int(max_episode_steps),
        **grid,
    )
    env = MdpPool(env, mdp_seeds, rng_seed=rng_seed)
    if normalise:
        reward_scale = reward_scale / mean_cell_cost(reward, mdp_seeds, grid)
    env = LearnedRewardWrapper(env, reward, scale=reward_scale)
    if shaping_coef > 0:
        env = DistanceShaping(env, shaping_coef, gamma)
    if obs_mode == "neighbours":
        env = NeighbourFeatures(env)
    return env


def mean_cell_cost(reward: LinearReward, mdp_seeds: Sequence[int], grid: Mapping[str, int]) -> float:
    """Mean of |w . phi(s)| over the cells of the given MDPs (1.0 if it is zero)."""
    costs = [np.abs(reward(make_gridworld(int(k), **grid).features)).mean() for k in mdp_seeds]
    m = float(np.mean(costs))
    return m if m > 0 else 1.0


def policy_for(model: Any, obs_mode: str) -> Any:
    """The SB3 model as a policy for :func:`evaluate` on :func:`gridworld_problems`'s envs."""
    return NeighbourFeaturesPolicy(model) if obs_mode == "neighbours" else model


# --- the scripts' run ------------------------------------------------------------------------
@dataclass
class GridworldArgs:
    """An SB3 agent on hal/MultiRoomGrid-v0 with a true or learned reward."""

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
    gamma: float = 0.99
    """Discount factor (of the agent and of the shaping)."""
    seed: int = 0
    """Seed of the agent, the env pool and the Figure 2 seed blocks."""
    run: int = 0
    """Figure 2 run index: picks the true weights w* and the training / held-out MDPs."""
    out_dir: str = SCRATCH_DIR
    """Where the model .zip (and the reward JSON) go."""
    rows_file: str = SCRATCH_ROWS
    """JSON-lines file the result row is appended to (scratch; --publish for the committed leaderboard)."""
    publish: bool = False
    """Append the row to the committed leaderboards/sb3.rows.jsonl instead: for a result you mean to publish."""
    progress: bool = True
    """Show a progress bar."""
    threads: int = 1
    """torch CPU threads."""

    def __post_init__(self) -> None:
        rows_file_of(self)  # --publish with another --rows-file is refused here, before training
        if self.total_timesteps < 1:
            raise ValueError(f"--total-timesteps must be >= 1, got {self.total_timesteps}")
        if self.train_mdps < 1 or self.holdout < 1:
            raise ValueError("--train-mdps and --holdout must be >= 1")
        if self.reward_scale <= 0:
            raise ValueError(f"--reward-scale must be > 0, got {self.reward_scale}")
        if self.shaping < 0:
            raise ValueError(f"--shaping must be >= 0 (0 turns it off), got {self.shaping}")
        if self.max_episode_steps < 1:
            raise ValueError(f"--max-episode-steps must be >= 1, got {self.max_episode_steps}")
        if self.reward_file is not None and self.reward == "true":
            raise ValueError("--reward-file gives a learned reward: pass --reward hal or --reward flat with it")


def train_gridworld_agent(args: GridworldArgs, *, algo: str, make_model: Callable[[gym.Env], Any]) -> dict:
    """Train an agent on the task ``args`` describes, score it under the TRUE reward, record it.

    In order: the held-out problems (built first, so that a step limit no policy could arrive
    within is refused before any training), seeding, the reward (w*, or learned by HAL / flat
    AL from Figure 2's training data, or loaded from ``args.reward_file``; saved beside the
    model), the training env (:func:`make_gridworld_env`), ``make_model(env)`` (the script's SB3
    algorithm, seeded with ``args.seed``), training, a model file, scoring on Figure 2's
    held-out MDPs at this grid size, and one result row appended to ``rows_file_of(args)``
    (scratch unless ``--publish``; returned). ``algo`` ("ppo", "dqn") names the row, the files
    and, upper-cased, the table's agent column; the row's id names every setting.
    """
    grid = grid_kwargs(args.rooms_per_side, args.room_size)
    grid_name = grid_label(args.rooms_per_side, args.room_size)
    rows_file = rows_file_of(args)
    # --- held-out problems first: gridworld_problems refuses a step limit shorter than an
    # optimal path (e.g. the default 200 on the 111 x 111 grid), and that must not wait for training.
    problems = gridworld_problems(
        seed=args.seed, run=args.run, holdout=args.holdout, grid=grid, obs_mode=args.obs,
        max_episode_steps=args.max_episode_steps,
    )
    seed_everything(args.seed, args.threads)

    t0 = time.perf_counter()
    tag = f"gridworld_{algo}_{args.rooms_per_side}x{args.room_size}_{args.reward}_{args.obs}_shaping{args.shaping}_run{args.run}_seed{args.seed}"
    out = Path(args.out_dir)
    out.mkdir(parents=True, exist_ok=True)

    # --- the reward ----------------------------------------------------------------------
    if args.reward_file is not None:
        reward, reward_info = LinearReward.load(args.reward_file), {"source": args.reward, "file": args.reward_file}
    else:
        reward, reward_info = learned_reward(args.reward, seed=args.seed, run=args.run, budget=args.budget)
    reward.save(out / f"{tag}.reward.json")

    # --- env -----------------------------------------------------------------------------
    env = make_gridworld_env(
        reward,
        mdp_seeds=training_mdp_seeds(args.seed, args.run, args.train_mdps),
        reward_seed=reward_seed(args.seed, args.run),
        grid=grid,
        obs_mode=args.obs,
        max_episode_steps=args.max_episode_steps,
        reward_scale=args.reward_scale,
        shaping_coef=args.shaping,
        gamma=args.gamma,
        rng_seed=args.seed,
    )

    # --- train ---------------------------------------------------------------------------
    model = quiet_logger(make_model(env))
    progress = progress_callback(args.total_timesteps, args.progress)
    model.learn(total_timesteps=args.total_timesteps, callback=progress)
    model_path = save_model(model, out / f"{tag}.zip")

    # --- score under the true reward on held-out MDPs -----------------------------------
    report = evaluate(policy_for(model, args.obs), problems)
    seconds = time.perf_counter() - t0
    label = algo.upper()
    kwargs = {**as_json_args(args), "command": command_line()}
    row = result_row(
        id=row_id(f"sb3/{grid_name}/{algo}", kwargs),
        kind="sb3",
        algo=label + (" (shaped)" if args.shaping > 0 else ""),
        reward=args.reward,
        benchmark=f"gridworld {grid_name}",
        report=report,
        env_steps=model.num_timesteps,
        seconds=seconds,
        kwargs=kwargs,
        notes={"model": str(model_path), "reward_info": reward_info, **progress.summary()},
    )
    write_row(rows_file, row)
    print(
        f"{label} reward={args.reward} grid={grid_name}: suboptimality {report.suboptimality:.4f}, "
        f"success {100 * report.success_rate:.0f}% on {len(problems)} held-out MDPs, "
        f"{model.num_timesteps} env steps ({progress.summary()['train_success_rate']:.0%} of "
        f"{progress.episodes} training episodes reached the goal), {seconds:.1f} s; model {model_path}; row -> {rows_file}"
    )
    return row


# --- planner rows ----------------------------------------------------------------------------
def planner_rows(
    weights: Mapping[str, LinearReward],
    problems: Sequence[HeldOutProblem],
    *,
    benchmark: str,
    extra: Mapping[str, Any] | None = None,
) -> list[dict]:
    """One row per (controller, reward source): the planners scored by the same evaluator."""
    rows = []
    # Reference for agents that cannot see features: the shortest route, blind to the costs.
    t0 = time.perf_counter()
    blind = evaluate(PathPolicy(lambda env: best_path(env.mdp, -np.ones(env.mdp.n_states)), name="shortest path"), problems)
    rows.append(
        result_row(
            id=f"planner/{benchmark}/controller=shortest-path/reward=none", kind="planner",
            algo="shortest path (blind to features)", reward="none", benchmark=benchmark, report=blind,
            env_steps=0, seconds=time.perf_counter() - t0, kwargs=dict(extra or {}),
        )
    )
    for source, rew in weights.items():
        for controller in ("flat", "hierarchical"):
            if controller == "flat":
                plan = lambda env, w=rew.w: flat_plan(env.world, w)  # noqa: E731
            else:
                plan = lambda env, w=rew.w: hierarchical_plan(env.world, w).path  # noqa: E731
            t0 = time.perf_counter()
            rep = evaluate(PathPolicy(plan, name=f"{controller} planner"), problems)
            rows.append(
                result_row(
                    id=f"planner/{benchmark}/controller={controller}/reward={source}",
                    kind="planner",
                    algo=f"{controller} planner",
                    reward=source,
                    benchmark=benchmark,
                    report=rep,
                    env_steps=0,
                    seconds=time.perf_counter() - t0,
                    kwargs=dict(extra or {}),
                )
            )
    return rows


