"""``hal/Footstep-v0`` for model-free agents: the learned reward paid from ``info["features"]``,
the training and testing boards as held-out problems with V* from the true-weight
receding-horizon planner, and the planner's own rows on them.
"""

from __future__ import annotations

import time
from typing import Any, Callable, Mapping, Sequence

import gymnasium as gym
import numpy as np

import hal_envs  # noqa: F401  (registers the hal/ env ids)
from hal_learn.evaluate import HeldOutProblem, PlanPolicy, evaluate
from hal_learn.rewards import LearnedRewardWrapper, LinearReward, info_features

from .leaderboard import result_row

__all__ = [
    "FOOTSTEP_ENV_ID",
    "footstep_true_reward",
    "footstep_success",
    "make_footstep_env",
    "footstep_planner",
    "footstep_problems",
    "footstep_planner_rows",
]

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
    feasible pay ``fail_penalty`` if it is given, else the env's own reward for ending a
    crossing early (``FootstepEnv.quit_reward``: -10 - 20 per footstep left, under which
    quitting never beats finishing at the true weights' scale). The body path is the env's
    (planned under the true weights), so a learned reward only chooses footholds.
    """
    env = gym.make(FOOTSTEP_ENV_ID, board=board)
    if fail_penalty is None:
        return LearnedRewardWrapper(
            env, reward, features=info_features("features"), missing_reward=None,
            task_reward=_env_quit_reward, scale=reward_scale,
        )
    penalty = float(fail_penalty)
    return LearnedRewardWrapper(
        env, reward, features=info_features("features"), missing_reward=penalty,
        task_reward=lambda info: penalty if info.get("stuck") else 0.0, scale=reward_scale,
    )


def _env_quit_reward(info: Mapping[str, Any]) -> float:
    """The env's own reward for a dead end (0 on every other step with a foothold)."""
    return float(info["reward_infeasible"])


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
    better than V*). That charge replaces the env's own per-footstep-left penalty for ending
    early (a training signal, ``remaining_step_penalty``), so the problems' envs set it to 0:
    the env's flat ``infeasible_reward`` stays in the return, as it always has.
    """
    out = []
    plan = footstep_planner(footstep_true_reward().w)
    for b in boards:
        kwargs = {"board": b, "remaining_step_penalty": 0.0}
        env = gym.make(FOOTSTEP_ENV_ID, **kwargs)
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
                name=f"board={b}", env_id=FOOTSTEP_ENV_ID, env_kwargs=kwargs, v_star=float(np.sum(rewards)),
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



def footstep_planner_rows(weights: Mapping[str, LinearReward], problems: Sequence[HeldOutProblem]) -> list[dict]:
    """The receding-horizon footstep planner under each reward source, one row per board."""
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

