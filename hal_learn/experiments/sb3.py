"""Stable-Baselines3 baselines next to the planners: data, envs, scoring and the leaderboard.

The scripts in ``baselines/`` train model-free agents on the true reward or on the rewards HAL
and flat apprenticeship learning learn; this module holds what they share, so each script
reads top to bottom and the numbers stay comparable with the Figure 2 leaderboards:

- :func:`learned_reward`: w for a reward source. ``"hal"`` and ``"flat"`` are the w of
  Figure 2(b)'s own job (:func:`hal_learn.experiments.gridworld.fig2b_job`: the paper's
  111 x 111 training MDPs, one demonstration per MDP, a budget of expert actions);
  ``"true"`` is w*. The weights weigh the same 40 features on any grid size, so a reward
  learned on the full grid is applied unchanged to the smaller grids the agents train on.
- :func:`gridworld_problems`: held-out problems for :func:`hal_learn.evaluate.evaluate`, on
  the same held-out MDP seeds as Figure 2 (built at the env's size), with V* from the expert.
- :func:`make_gridworld_env`: the training env (a pool of training MDPs drawn at each reset,
  the learned reward, optional potential-based shaping, optional neighbour-feature
  observations).
- :func:`make_footstep_env`, :func:`footstep_problems`: the same for ``hal/Footstep-v0``
  (learned reward paid from ``info["features"]``; the training and testing boards, V* from
  the true-weight receding-horizon planner).
- :func:`planner_rows`, :func:`footstep_planner_rows` and :func:`build_leaderboard`: the
  planners with true, HAL and flat weights on the same problems, and
  ``leaderboards/sb3.{json,md}`` from the rows every script appends.
- :func:`parse_args` (argparse from a dataclass with field docstrings) and
  :func:`progress_callback` (a tqdm bar; SB3's own needs ``rich``) for the scripts.

Nothing here imports torch or SB3 at module level.
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime as _dt
import sys
import time
import typing
from collections import deque
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import gymnasium as gym
import numpy as np
from gymnasium import spaces

import hal_envs  # noqa: F401  (registers the hal/ env ids)
from hal_envs.gridworld import Expert, flat_plan, hierarchical_plan, make_gridworld, true_weights
from hal_envs.tabular import best_path, path_return, shortest_path
from hal_learn._io import atomic_write_bytes
from hal_learn.evaluate import EvalReport, HeldOutProblem, PathPolicy, evaluate
from hal_learn.experiments.gridworld import _HOLDOUT_OFFSET, _reward_seed, _run_base, fig2b_job
from hal_learn.rewards import LearnedRewardWrapper, LinearReward
from hal_learn.runner import append_row, latest_rows

__all__ = [
    "GRID_ENV_ID",
    "REWARD_SOURCES",
    "OBS_MODES",
    "SMALL_GRID",
    "learned_reward",
    "grid_kwargs",
    "grid_label",
    "gridworld_problems",
    "training_mdp_seeds",
    "make_gridworld_env",
    "MdpPool",
    "DistanceShaping",
    "NeighbourFeatures",
    "mean_cell_cost",
    "policy_for",
    "FOOTSTEP_ENV_ID",
    "footstep_true_reward",
    "footstep_success",
    "make_footstep_env",
    "footstep_planner",
    "footstep_problems",
    "planner_rows",
    "footstep_planner_rows",
    "result_row",
    "build_leaderboard",
    "markdown",
    "parse_args",
    "progress_callback",
    "command_line",
    "write_row",
    "as_json_args",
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
        return LinearReward(true_weights(_reward_seed(seed, run)), names), {"source": "true"}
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


def training_mdp_seeds(seed: int, run: int, n: int) -> list[int]:
    """The first n training-MDP seeds of (seed, run): the MDPs the learners' data come from."""
    return [_run_base(seed, run) + i for i in range(n)]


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
    rs = _reward_seed(seed, run)
    env_obs = "coords" if obs_mode == "neighbours" else obs_mode
    problems = []
    for k in range(holdout):
        mdp_seed = _run_base(seed, run) + _HOLDOUT_OFFSET + k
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
class MdpPool(gym.Wrapper):
    """Draw the episode's MDP from a fixed list of seeds at every reset (own seeded rng)."""

    def __init__(self, env: gym.Env, mdp_seeds: Sequence[int], rng_seed: int = 0) -> None:
        super().__init__(env)
        if not mdp_seeds:
            raise ValueError("MdpPool needs at least one mdp seed")
        self.mdp_seeds = [int(s) for s in mdp_seeds]
        self._rng = np.random.default_rng([int(rng_seed), 0x9001])

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if seed is not None:
            self._rng = np.random.default_rng([int(seed), 0x9001])
        k = self.mdp_seeds[int(self._rng.integers(len(self.mdp_seeds)))]
        return self.env.reset(seed=seed, options={**(options or {}), "mdp_seed": k})


class DistanceShaping(gym.Wrapper):
    """Potential-based shaping F = gamma * Phi(s') - Phi(s), Phi(s) = -coef * d(s, goal).

    d is the number of moves from s to the goal (breadth-first on the layout, weights ignored):
    Ng, Harada & Russell (1999) show such F changes no optimal policy. It only guides
    exploration on the full grid; scores are always taken under the true reward. Unshaped
    rewards stay in ``info["unshaped_reward"]``.
    """

    def __init__(self, env: gym.Env, coef: float, gamma: float) -> None:
        super().__init__(env)
        if not coef > 0:
            raise ValueError(f"shaping coef must be > 0, got {coef}")
        self.coef, self.gamma = float(coef), float(gamma)
        self._dist: np.ndarray | None = None
        self._dist_key: tuple[int, int] | None = None

    def _distances(self) -> np.ndarray:
        base = self.env.unwrapped
        # Distances depend on the layout and the goal only, which resampling an MDP keeps.
        key = (base.mdp.n_states, int(base.mdp.terminal_states[0]))
        if self._dist is None or self._dist_key != key:
            nxt = base.mdp.next_states
            n = nxt.shape[0]
            d = np.full(n, np.inf)
            frontier = list(base.mdp.terminal_states)
            d[frontier] = 0
            rev: list[list[int]] = [[] for _ in range(n)]
            for u, row in enumerate(nxt.tolist()):
                for v in row:
                    if v != u:
                        rev[v].append(u)
            q = deque(frontier)
            while q:
                v = q.popleft()
                for u in rev[v]:
                    if d[u] == np.inf:
                        d[u] = d[v] + 1
                        q.append(u)
            self._dist, self._dist_key = d, key
        return self._dist

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self._phi = -self.coef * self._distances()[self.env.unwrapped.state]
        return obs, info

    def step(self, action):
        obs, r, terminated, truncated, info = self.env.step(action)
        phi_next = 0.0 if terminated else -self.coef * self._distances()[self.env.unwrapped.state]
        info = dict(info)
        info["unshaped_reward"] = float(r)
        shaped = float(r) + self.gamma * phi_next - self._phi
        self._phi = phi_next
        return obs, shaped, terminated, truncated, info


class NeighbourFeatures(gym.ObservationWrapper):
    """Observation: normalised (row, col), then phi of the cell each of the 4 actions leads to.

    ``Box(0, 1, (2 + 4 * n_features,), float32)``. A move into a wall "leads" to the current
    cell, so its features appear in that slot. Needs the env's ``obs_mode="coords"``.
    """

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        if env.unwrapped.obs_mode != "coords":
            raise ValueError("NeighbourFeatures needs the env made with obs_mode='coords'")
        n = env.unwrapped.mdp.n_features
        self.observation_space = spaces.Box(0.0, 1.0, shape=(2 + 4 * n,), dtype=np.float32)

    def observation(self, observation):
        base = self.env.unwrapped
        nb = base.mdp.features[base.mdp.next_states[base.state]]
        return np.concatenate([np.asarray(observation, dtype=np.float32), nb.ravel().astype(np.float32)])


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


class _ObsAdapter:
    """Feed a policy trained on NeighbourFeatures observations from a plain coords env."""

    def __init__(self, model: Any) -> None:
        self.model = model
        self._env: gym.Env | None = None

    def start_episode(self, env: gym.Env) -> None:
        self._env = env

    def predict(self, observation, state=None, episode_start=None, deterministic=False):
        base = self._env.unwrapped
        nb = base.mdp.features[base.mdp.next_states[base.state]]
        obs = np.concatenate([np.asarray(observation, dtype=np.float32), nb.ravel().astype(np.float32)])
        return self.model.predict(obs, state=state, episode_start=episode_start, deterministic=deterministic)


def policy_for(model: Any, obs_mode: str) -> Any:
    """The SB3 model as a policy for :func:`evaluate` on :func:`gridworld_problems`'s envs."""
    return _ObsAdapter(model) if obs_mode == "neighbours" else model


# --- footsteps (hal/Footstep-v0) ---------------------------------------------------------------
FOOTSTEP_ENV_ID = "hal/Footstep-v0"


def footstep_true_reward() -> LinearReward:
    """The footstep env's own reward w . phi with its default weights, the truth it reports."""
    from hal_envs.quadruped import DEFAULT_WEIGHTS, FOOTSTEP_FEATURE_NAMES

    return LinearReward(np.asarray(DEFAULT_WEIGHTS), tuple(FOOTSTEP_FEATURE_NAMES))


def footstep_success(terminated: bool, truncated: bool, info: Mapping[str, Any]) -> bool:
    """Crossed: the path's end was reached, not ended by an infeasible foothold or a dead end."""
    return bool(terminated and not info.get("infeasible_action") and not info.get("stuck"))


def make_footstep_env(
    reward: LinearReward, *, board: str = "training", reward_scale: float = 0.1, fail_penalty: float | None = None
) -> gym.Env:
    """Footstep-v0 under the true (default) weights, paying the learned w . phi(foothold).

    phi comes from the step's ``info["features"]``. The weight-free task penalties stay: an
    infeasible foothold (a step without features) and a step after which no foothold is
    feasible pay ``fail_penalty``, by default the env's own INFEASIBLE_REWARD. The body path
    is the env's (planned under the true weights), so a learned reward only chooses footholds.
    """
    from hal_envs.quadruped.envs import INFEASIBLE_REWARD

    from hal_learn.rewards import info_features

    penalty = INFEASIBLE_REWARD if fail_penalty is None else float(fail_penalty)
    env = gym.make(FOOTSTEP_ENV_ID, board=board)
    return LearnedRewardWrapper(
        env, reward, features=info_features("features"), missing_reward=penalty,
        task_reward=lambda info: penalty if info.get("stuck") else 0.0, scale=reward_scale,
    )


def footstep_planner(w: np.ndarray) -> Callable[[gym.Env], list[int]]:
    """The receding-horizon footstep planner under w along the env's body path, as actions."""
    from hal_envs.quadruped import plan_footsteps

    def plan(env: gym.Env) -> list[int]:
        fp = plan_footsteps(env.problem, w)
        # -1 marks a step with no feasible foothold; the env has ended the episode by then.
        return [int(a) if a >= 0 else 0 for a in fp.actions]

    return plan


def footstep_problems(boards: Sequence[str] = ("training", "testing")) -> list[HeldOutProblem]:
    """One problem per board, V* = the true-weight planner's true return on it.

    The planner is a five-step receding-horizon search, not an exact optimum, so a policy that
    crosses can score a (slightly) negative suboptimality. One that fails at footstep k is
    charged what the reference plan still pays from its footstep k on (and never scores
    better than V*).
    """
    out = []
    plan = footstep_planner(footstep_true_reward().w)
    for b in boards:
        env = gym.make(FOOTSTEP_ENV_ID, board=b)
        try:
            env.reset(seed=0)
            rewards = []
            for a in plan(env.unwrapped):
                _, r, terminated, truncated, _ = env.step(a)
                rewards.append(float(r))
                if terminated or truncated:
                    break
        finally:
            env.close()
        suffix = np.concatenate([np.cumsum(rewards[::-1])[::-1], [0.0]])
        out.append(
            HeldOutProblem(
                name=f"board={b}", env_id=FOOTSTEP_ENV_ID, env_kwargs={"board": b}, v_star=float(np.sum(rewards)),
                value_to_go=_FootstepToGo(suffix),
            )
        )
    return out


class _FootstepToGo:
    """What the reference plan still pays from the env's footstep k on (picklable)."""

    def __init__(self, suffix: np.ndarray) -> None:
        self.suffix = np.asarray(suffix, dtype=np.float64)

    def __call__(self, env: gym.Env) -> float:
        return float(self.suffix[min(int(env.k), self.suffix.size - 1)])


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


def footstep_planner_rows(weights: Mapping[str, LinearReward], problems: Sequence[HeldOutProblem]) -> list[dict]:
    """The receding-horizon footstep planner under each reward source, one row per board."""
    from hal_learn.evaluate import PlanPolicy

    rows = []
    for source, rew in weights.items():
        for prob in problems:
            t0 = time.perf_counter()
            rep = evaluate(PlanPolicy(footstep_planner(rew.w), name="footstep planner"), [prob], success=footstep_success)
            bench = f"footstep {prob.env_kwargs['board']} board"
            rows.append(
                result_row(
                    id=f"planner/{bench}/reward={source}", kind="planner", algo="footstep planner", reward=source,
                    benchmark=bench, report=rep, env_steps=0, seconds=time.perf_counter() - t0, kwargs={},
                )
            )
    return rows


def result_row(
    *,
    id: str,
    kind: str,
    algo: str,
    reward: str,
    benchmark: str,
    report: EvalReport,
    env_steps: int,
    seconds: float,
    kwargs: Mapping[str, Any],
    notes: Mapping[str, Any] | None = None,
) -> dict:
    """A JSON row in the shape of the runner's rows (id, kwargs, status, result, seconds)."""
    return {
        "id": id,
        "kind": kind,
        "kwargs": dict(kwargs),
        "status": "ok",
        "result": {
            "algo": algo,
            "reward": reward,
            "benchmark": benchmark,
            "env_steps": int(env_steps),
            "wall_seconds": round(float(seconds), 2),
            **report.to_json(),
            **dict(notes or {}),
        },
        "seconds": round(float(seconds), 2),
        "finished_at": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
    }


# --- leaderboard -----------------------------------------------------------------------------
_REWARD_LABEL = {"none": "-", "true": "true w*", "hal": "HAL w", "flat": "flat AL w", "feet": "feet-only w", "path": "path-only w"}


def build_leaderboard(rows_file: str | Path, out_dir: str | Path, *, name: str = "sb3") -> dict:
    """Write ``<name>.json`` and ``<name>.md`` from the rows file (latest row per id wins)."""
    from hal_learn.experiments.leaderboard import check_benchmark_name, dump_json

    check_benchmark_name(name)
    rows = [r for r in latest_rows(rows_file).values() if r.get("status") == "ok"]
    if not rows:
        raise ValueError(f"no result rows in {rows_file}: run a baseline script first")
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        res, kw = r["result"], r.get("kwargs", {})
        key = (res["benchmark"], r.get("kind", "sb3"), res["algo"], res["reward"], kw.get("obs", ""))
        groups.setdefault(key, []).append(r)
    entries = []
    for (bench, kind, algo, reward, obs), g in groups.items():
        subs = [r["result"]["suboptimality"] for r in g]
        sub_mean, sub_se = (None, None) if any(v is None for v in subs) else _mean_se(subs)
        tr = [r["result"].get("train_success_rate") for r in g]
        entries.append(
            {
                "benchmark": bench,
                "kind": kind,
                "algo": algo,
                "reward": reward,
                "obs": obs,
                "seeds": len(g),
                "ids": sorted(r["id"] for r in g),
                "suboptimality": None if sub_mean is None else round(sub_mean, 6),
                "suboptimality_se": None if sub_se is None else round(sub_se, 6),
                "per_seed_suboptimality": None if sub_mean is None else [round(v, 6) for v in subs],
                "success_rate": round(float(np.mean([r["result"]["success_rate"] for r in g])), 6),
                "mean_return": round(float(np.mean([r["result"]["mean_return"] for r in g])), 4),
                "train_success_rate": None if any(v is None for v in tr) else round(float(np.mean(tr)), 4),
                "problems": len(g[0]["result"].get("per_problem", [])),
                "env_steps": int(np.mean([r["result"]["env_steps"] for r in g])),
                "command": sorted({r.get("kwargs", {}).get("command", "") for r in g} - {""}),
            }
        )
    entries.sort(key=lambda e: (e["benchmark"], e["kind"] == "sb3", e["algo"], e["reward"], e["obs"]))
    # Wall times depend on the machine and its load: they go to <name>.timings.json and the
    # markdown, never into <name>.json, which the same rows rebuild byte for byte.
    timings = [
        {**{k: e[k] for k in ("benchmark", "kind", "algo", "reward", "obs")},
         "wall_seconds": round(float(np.mean([r["result"]["wall_seconds"] for r in groups[(e["benchmark"], e["kind"], e["algo"], e["reward"], e["obs"])]])), 1)}
        for e in entries
    ]
    doc = {
        "benchmark": name,
        "metric": (
            "suboptimality (V* - V^pi) / |V*| under the true reward, mean over held-out problems "
            "(gridworld: Figure 2's held-out MDP seeds at the table's grid size; footsteps: the "
            "board, V* = the true-weight planner's return), then mean +- standard error over "
            "runs (Figure 2's runs: each its own w*, training and held-out MDPs); " + _failure_rule(rows)
        ),
        "entries": entries,
    }
    out = Path(out_dir)
    atomic_write_bytes(out / f"{name}.json", dump_json(doc, name))
    atomic_write_bytes(out / f"{name}.timings.json", dump_json({"benchmark": name, "entries": timings}, name))
    atomic_write_bytes(out / f"{name}.md", markdown(doc, timings).encode())
    return doc


def _failure_rule(rows: Sequence[Mapping[str, Any]]) -> str:
    """How the rows scored episodes that did not arrive (rows evaluated before the fix lack
    ``scored_return`` on their failed episodes)."""
    old = any(
        not p.get("success", True) and "scored_return" not in p
        for r in rows for p in r["result"].get("per_problem", [])
    )
    if old:
        return (
            "an episode that does not reach the goal within the step limit counts with its truncated "
            "return and as a failure (rows evaluated before the failure-scoring fix; a rerun scores it "
            "with the optimal cost of finishing, never better than V*)"
        )
    return (
        "an episode that does not reach the goal counts as a failure and with its return plus the "
        "optimal cost of finishing from where it stopped (gridworld), never better than V*"
    )


def _mean_se(values: Sequence[float]) -> tuple[float, float]:
    v = np.asarray(values, dtype=np.float64)
    return float(v.mean()), (float(v.std(ddof=1) / np.sqrt(v.size)) if v.size > 1 else 0.0)


def _fmt(v: float | None, spec: str) -> str:
    return "-" if v is None else format(v + 0.0, spec).replace("-0.0000", "0.0000")


def markdown(doc: dict, timings: Sequence[Mapping[str, Any]] = ()) -> str:
    """The leaderboard page; ``timings`` (from ``<name>.timings.json``) fill the wall-time column."""
    wall = {tuple(t[k] for k in ("benchmark", "kind", "algo", "reward", "obs")): t["wall_seconds"] for t in timings}
    lines = [
        "# Model-free agents (Stable-Baselines3) vs. planners on learned rewards",
        "",
        f"Metric: {doc['metric']}.",
        "",
        "Planners use no environment steps; their wall time is planning plus evaluation. SB3 wall",
        "time is reward learning, training and evaluation on one CPU thread of a shared machine.",
        "'train reached' is the share of training episodes that ended at the goal.",
        "",
    ]
    order = ("gridworld", "footstep", "littledog")
    benches = sorted({e["benchmark"] for e in doc["entries"]},
                     key=lambda b: (next((i for i, o in enumerate(order) if b.startswith(o)), len(order)), b))
    for bench in benches:
        rows = [x for x in doc["entries"] if x["benchmark"] == bench]
        lines += [
            f"## {bench}",
            "",
            "| agent | reward | obs | suboptimality | success | mean true return | problems | runs | env steps | wall time (s) | train reached |",
            "|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|",
        ]
        for e in rows:
            tr = e.get("train_success_rate")
            sub = _fmt(e["suboptimality"], ".4f")
            if e["suboptimality"] is not None and e["seeds"] > 1:
                sub += f" ± {e['suboptimality_se']:.4f}"
            lines.append(
                f"| {e['algo']} | {_REWARD_LABEL.get(e['reward'], e['reward'])} | {e['obs'] or '-'} | "
                f"{sub} | {100 * e['success_rate']:.0f}% | {_fmt(e.get('mean_return'), '.1f')} | "
                f"{e['problems']} | {e['seeds']} | {e['env_steps']:,} | {_fmt(wall.get(tuple(e[k] for k in ('benchmark', 'kind', 'algo', 'reward', 'obs'))), '.1f')} | "
                f"{'-' if tr is None else f'{100 * tr:.0f}%'} |"
            )
        if any(e["success_rate"] < 1 for e in rows):
            lines += [
                "",
                "Below 100% success an agent did not reach the goal on some problems within the step "
                "limit; its suboptimality includes those truncated returns.",
            ]
        if any(e["success_rate"] < 1 and (e["suboptimality"] or 0) < 0 for e in rows):
            lines += [
                "",
                "A negative suboptimality with 0% success is not a good score: the episode ended early "
                "(a fall, an infeasible foothold) with a penalty that costs less than finishing does. "
                "Read the success column first.",
            ]
        lines.append("")
    cmds = sorted({c for e in doc["entries"] for c in e["command"]})
    if cmds:
        lines += ["Made by:", ""] + [f"- `{c}`" for c in cmds] + [""]
    return "\n".join(lines)


# --- script plumbing -------------------------------------------------------------------------
def parse_args(cls: type, argv: Sequence[str] | None = None, *, description: str | None = None) -> Any:
    """Build an argparse parser from a dataclass (field docstrings as help) and parse argv.

    Booleans become ``--flag/--no-flag``; ``Literal`` fields get ``choices``; field names with
    underscores are spelled with dashes on the command line.
    """
    hints = typing.get_type_hints(cls, include_extras=False)
    docs = _field_docs(cls)
    parser = argparse.ArgumentParser(description=description or (cls.__doc__ or "").strip().splitlines()[0])
    for f in dataclasses.fields(cls):
        tp = hints[f.name]
        flag = "--" + f.name.replace("_", "-")
        help_ = docs.get(f.name, "")
        default = f.default
        origin = typing.get_origin(tp)
        if tp is bool:
            parser.add_argument(flag, action=argparse.BooleanOptionalAction, default=default, help=help_)
        elif origin is typing.Literal:
            choices = typing.get_args(tp)
            parser.add_argument(flag, type=type(choices[0]), choices=choices, default=default, help=help_)
        elif origin in (typing.Union, getattr(__import__("types"), "UnionType", ())):
            inner = [a for a in typing.get_args(tp) if a is not type(None)][0]
            parser.add_argument(flag, type=inner, default=default, help=help_)
        else:
            parser.add_argument(flag, type=tp, default=default, help=help_)
    ns = parser.parse_args(argv)
    return cls(**{f.name: getattr(ns, f.name) for f in dataclasses.fields(cls)})


def _field_docs(cls: type) -> dict[str, str]:
    """Field docstrings (the string literal right under each field) read from the source."""
    import ast
    import inspect
    import textwrap

    try:
        tree = ast.parse(textwrap.dedent(inspect.getsource(cls)))
    except (OSError, TypeError):
        return {}
    body = tree.body[0].body
    docs = {}
    for a, b in zip(body, body[1:]):
        if isinstance(a, ast.AnnAssign) and isinstance(a.target, ast.Name):
            if isinstance(b, ast.Expr) and isinstance(b.value, ast.Constant) and isinstance(b.value.value, str):
                docs[a.target.id] = " ".join(b.value.value.split())
    return docs


def progress_callback(
    total_steps: int, enabled: bool = True, success: Callable[[dict], bool] | None = None
) -> Any:
    """A tqdm progress bar over env steps as an SB3 callback (SB3's own needs ``rich``).

    It also counts training episodes and how many succeeded: ``success(info)`` of the last
    step's info, by default "ended by termination (the goal), not by the time limit".
    """
    judge = success or (lambda info: not info.get("TimeLimit.truncated", False))
    from stable_baselines3.common.callbacks import BaseCallback
    from tqdm.auto import tqdm

    class _Tqdm(BaseCallback):
        episodes = 0
        successes = 0

        def _on_training_start(self) -> None:
            self.bar = tqdm(total=total_steps, unit="step", disable=not enabled, file=sys.stderr, mininterval=1.0)

        def _on_step(self) -> bool:
            self.bar.update(self.training_env.num_envs)
            for done, info in zip(self.locals.get("dones", ()), self.locals.get("infos", ())):
                if done:
                    self.episodes += 1
                    self.successes += int(bool(judge(info)))
                    if enabled and self.episodes % 20 == 0:
                        self.bar.set_postfix(episodes=self.episodes, reached=f"{self.successes / self.episodes:.0%}")
            return True

        def _on_training_end(self) -> None:
            self.bar.close()

        def summary(self) -> dict:
            return {
                "train_episodes": int(self.episodes),
                "train_success_rate": round(self.successes / self.episodes, 4) if self.episodes else 0.0,
            }

    return _Tqdm()


def command_line() -> str:
    return " ".join(["python", *sys.argv]) if sys.argv and sys.argv[0].endswith(".py") else ""


def write_row(rows_file: str | Path, row: Mapping[str, Any]) -> None:
    Path(rows_file).parent.mkdir(parents=True, exist_ok=True)
    append_row(rows_file, row)


def as_json_args(args: Any) -> dict[str, Any]:
    return {k: v for k, v in dataclasses.asdict(args).items()}
