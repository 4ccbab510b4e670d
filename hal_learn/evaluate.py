"""One evaluator for every kind of policy: planners, scripted experts and SB3 agents.

Whatever produced a policy, it is scored the same way: rolled out in a fresh copy of each
held-out problem's environment, built with the *true* reward, and compared with the optimum
V* of that problem,

    suboptimality = (V* - V^pi) / |V*|     (:func:`suboptimality`),

the metric of the paper's Figure 2 (Section 4.1). V^pi is the true return of the episode, plus
the problem's ``start_reward`` (the tabular core counts R(s_0), which an env step never pays).
An episode that ends without success (the step limit ran out, the robot fell) is *not*
dropped, and it never scores better than arriving: when every reward is a cost, a truncated
return is *above* V* (fewer costs were paid), so it is scored as the return so far **plus the
best true return still to collect from where it stopped** (the problem's ``value_to_go``:
V*(s_T) - R(s_T) on a tabular problem), and in any case **no better than V***. It also counts
as a failure in the success rate.

Policies plug in through :class:`PolicyPredictor`, the shape of SB3's ``predict``; a policy
that needs to see the problem first (a planner) also has ``start_episode(env)``.
:class:`PlanPolicy` turns any planner that returns an action sequence into such a policy, and
:class:`PathPolicy` one that returns a state path of a deterministic tabular env, so planner
rows and SB3 rows of a leaderboard come out of one code path.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, Protocol, Sequence, runtime_checkable

import gymnasium as gym
import numpy as np

__all__ = [
    "suboptimality",
    "PolicyPredictor",
    "EpisodeAware",
    "HeldOutProblem",
    "EpisodeScore",
    "EvalReport",
    "PlanPolicy",
    "PathPolicy",
    "SuccessFn",
    "reached_goal",
    "evaluate",
]


def suboptimality(v_star: float, v_pi: float) -> float:
    """(V* - V^pi) / |V*|: 0 for an optimal policy, larger is worse (the metric of Figure 2)."""
    return float((v_star - v_pi) / abs(v_star))


@runtime_checkable
class PolicyPredictor(Protocol):
    """Anything with SB3's ``predict``: an SB3 model, or a scripted policy."""

    def predict(
        self,
        observation: Any,
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = False,
    ) -> tuple[Any, Any]:
        """Return (action, next recurrent state) for one observation."""
        ...


@runtime_checkable
class EpisodeAware(Protocol):
    """A policy that looks at the problem before its first action (e.g. plans a path)."""

    def start_episode(self, env: gym.Env) -> None: ...


class SuccessFn(Protocol):
    """Did the episode succeed? Called once with its last step's flags and info."""

    def __call__(self, terminated: bool, truncated: bool, info: Mapping[str, Any]) -> bool: ...


def reached_goal(terminated: bool, truncated: bool, info: Mapping[str, Any]) -> bool:
    """Success = the env terminated (reached its goal) before the time limit truncated it."""
    return bool(terminated)


@dataclass(frozen=True)
class HeldOutProblem:
    """One held-out evaluation problem: how to build its env and the optimum to compare with."""

    name: str
    """Short id, e.g. ``"mdp_seed=50000"``."""
    env_id: str
    """Registered env id."""
    env_kwargs: Mapping[str, Any]
    """Keyword arguments of ``gym.make``; the env's reward must be the true reward."""
    v_star: float | None
    """Optimal (or reference planner's) true return V* of this problem, nonzero; None where no
    reference exists (then only returns and success are reported)."""
    start_reward: float = 0.0
    """True reward counted before the first step (R(s_0) for the tabular core's returns)."""
    max_episode_steps: int | None = None
    """Step limit of the rollout; None keeps the registry's."""
    value_to_go: Callable[[gym.Env], float] | None = None
    """For an episode that ends without success: the optimal true return still to collect from
    the state it stopped in (called with the unwrapped env at the episode's end; the reward of
    that state itself already paid). The failed episode is scored as its return plus this, so it
    never beats finishing. None: only the cap at V* applies."""

    def __post_init__(self) -> None:
        if self.v_star is not None and (not np.isfinite(self.v_star) or self.v_star == 0):
            raise ValueError(f"problem {self.name!r}: v_star must be finite and nonzero, got {self.v_star}")
        if not np.isfinite(self.start_reward):
            raise ValueError(f"problem {self.name!r}: start_reward must be finite, got {self.start_reward}")
        if self.max_episode_steps is not None and self.max_episode_steps < 1:
            raise ValueError(f"problem {self.name!r}: max_episode_steps must be >= 1, got {self.max_episode_steps}")

    def make_env(self) -> gym.Env:
        kwargs = dict(self.env_kwargs)
        if self.max_episode_steps is not None:
            kwargs["max_episode_steps"] = self.max_episode_steps
        return gym.make(self.env_id, **kwargs)


@dataclass(frozen=True)
class EpisodeScore:
    """The outcome of one rollout on one problem."""

    problem: str
    """HeldOutProblem.name."""
    true_return: float
    """V^pi: start_reward plus the sum of the env's true rewards."""
    v_star: float | None
    """The problem's optimum (None if unknown)."""
    suboptimality: float | None
    """(V* - V^pi) / |V*| (None if V* is unknown)."""
    success: bool
    """Whether the success function accepted the episode's end."""
    steps: int
    """Env steps taken."""
    scored_return: float | None = None
    """For a failed episode, the V^pi its suboptimality is computed from (the return plus the
    value still to go, capped at V*); None for a success, scored by ``true_return``."""


@dataclass(frozen=True)
class EvalReport:
    """Scores of one policy over a set of held-out problems."""

    episodes: tuple[EpisodeScore, ...] = field(default=())
    """One score per problem, in the problems' order."""

    @property
    def suboptimality(self) -> float | None:
        """Mean suboptimality over the problems (failures included); None if a V* is unknown."""
        subs = [e.suboptimality for e in self.episodes]
        return None if any(v is None for v in subs) else float(np.mean(subs))

    @property
    def mean_return(self) -> float:
        return float(np.mean([e.true_return for e in self.episodes]))

    @property
    def success_rate(self) -> float:
        return float(np.mean([e.success for e in self.episodes]))

    @property
    def mean_steps(self) -> float:
        return float(np.mean([e.steps for e in self.episodes]))

    def to_json(self) -> dict[str, Any]:
        return {
            "suboptimality": _round(self.suboptimality, 9),
            "mean_return": round(self.mean_return, 6),
            "success_rate": round(self.success_rate, 6),
            "mean_steps": round(self.mean_steps, 3),
            "per_problem": [
                {
                    "problem": e.problem,
                    "suboptimality": _round(e.suboptimality, 9),
                    "true_return": round(e.true_return, 6),
                    "v_star": _round(e.v_star, 6),
                    "success": e.success,
                    "steps": e.steps,
                    **({} if e.scored_return is None else {"scored_return": round(e.scored_return, 6)}),
                }
                for e in self.episodes
            ],
        }


def _round(v: float | None, nd: int) -> float | None:
    return None if v is None else round(float(v), nd)


class PlanPolicy:
    """A planner as a policy: plan the episode's actions at its start, then replay them.

    ``plan(env)`` gets the unwrapped env of the problem, reset to its start, and returns the
    action sequence. Past its end (a plan that stops before the episode does) the policy
    repeats ``fallback_action``.
    """

    def __init__(self, plan: Callable[[gym.Env], Sequence[int]], name: str = "planner", fallback_action: int = 0) -> None:
        self.plan = plan
        self.name = name
        self.fallback_action = int(fallback_action)
        self._actions: list[int] = []
        self._t = 0

    def start_episode(self, env: gym.Env) -> None:
        self._actions, self._t = [int(a) for a in self.plan(env.unwrapped)], 0

    def predict(self, observation: Any, state: Any = None, episode_start: Any = None, deterministic: bool = False):
        a = self._actions[self._t] if self._t < len(self._actions) else self.fallback_action
        self._t += 1
        return np.int64(a), None


class PathPolicy(PlanPolicy):
    """A planner that returns a *state* path of a deterministic tabular env, as a policy.

    ``plan(env)`` returns the state path from the env's start state (for gridworlds from
    ``env.world`` and ``env.mdp``); the actions are read off ``env.mdp.next_states``.
    """

    def __init__(self, plan: Callable[[gym.Env], Sequence[int]], name: str = "planner") -> None:
        super().__init__(lambda base: self._actions_of(base, plan(base)), name=name)

    def _actions_of(self, base: gym.Env, planned: Sequence[int]) -> list[int]:
        nxt = base.mdp.next_states
        if nxt is None:
            raise ValueError(f"{self.name}: PathPolicy needs a deterministic tabular env (mdp.next_states)")
        path = np.asarray(planned, dtype=np.int64)
        if path.size == 0 or path[0] != base.state:
            raise ValueError(f"{self.name}: the planned path must start at the env's state {base.state}")
        actions = []
        for t, (u, v) in enumerate(zip(path[:-1], path[1:])):
            hits = np.flatnonzero(nxt[u] == v)
            if hits.size == 0:
                raise ValueError(f"{self.name}: planned path step {t} goes from state {u} to {v}, which no action reaches")
            actions.append(int(hits[0]))
        return actions


def _rollout(env: gym.Env, policy: PolicyPredictor, *, seed: int, deterministic: bool) -> tuple[float, int, bool, bool, dict]:
    obs, info = env.reset(seed=seed)
    if isinstance(policy, EpisodeAware):
        policy.start_episode(env)
    total, steps, state, start = 0.0, 0, None, True
    while True:
        action, state = policy.predict(obs, state=state, episode_start=np.array([start]), deterministic=deterministic)
        start = False
        act = action.item() if isinstance(action, np.ndarray) and action.size == 1 else action
        obs, r, terminated, truncated, info = env.step(act)
        # The env's own reward is the truth; a learned-reward wrapper (never used here, but a
        # caller's env_kwargs could smuggle one in) keeps it in info["true_reward"].
        total += float(info.get("true_reward", r))
        steps += 1
        if terminated or truncated:
            return total, steps, bool(terminated), bool(truncated), info


def evaluate(
    policy: PolicyPredictor,
    problems: Sequence[HeldOutProblem],
    *,
    deterministic: bool = True,
    success: SuccessFn = reached_goal,
    seed: int = 0,
) -> EvalReport:
    """Roll ``policy`` out once on every problem under the true reward and score it.

    Deterministic policies on deterministic envs need one episode per problem; the reset seed
    of problem i is ``seed + i``.
    """
    if not problems:
        raise ValueError("evaluate needs at least one held-out problem")
    if not isinstance(policy, PolicyPredictor):
        raise ValueError(f"policy must have an SB3-style predict(observation, ...) method, got {type(policy).__name__}")
    scores = []
    for i, prob in enumerate(problems):
        env = prob.make_env()
        try:
            ret, steps, term, trunc, info = _rollout(env, policy, seed=seed + i, deterministic=deterministic)
            ok = bool(success(term, trunc, info))
            v_pi = prob.start_reward + ret
            scored = None
            if not ok:
                scored = v_pi + (_to_go(prob, env) if prob.value_to_go is not None else 0.0)
                if prob.v_star is not None:
                    scored = min(scored, float(prob.v_star))
        finally:
            env.close()
        scores.append(
            EpisodeScore(
                problem=prob.name,
                true_return=float(v_pi),
                v_star=None if prob.v_star is None else float(prob.v_star),
                suboptimality=None if prob.v_star is None else suboptimality(prob.v_star, v_pi if scored is None else scored),
                success=ok,
                steps=steps,
                scored_return=None if scored is None else float(scored),
            )
        )
    return EvalReport(episodes=tuple(scores))


def _to_go(prob: HeldOutProblem, env: gym.Env) -> float:
    value = float(prob.value_to_go(env.unwrapped))
    if not np.isfinite(value):
        raise ValueError(f"problem {prob.name!r}: value_to_go returned {value}; it must be finite (is the goal reachable?)")
    return value
