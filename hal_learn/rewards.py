"""Learned linear rewards and the Gymnasium wrapper that trains agents on them.

The learners return weights w of a reward linear in features, R(s) = w . phi(s) (paper
Section 2). :class:`LinearReward` keeps w together with the names of the features it weighs,
so a saved reward cannot silently be applied to another feature set; it is saved as JSON and
never runs code on load.

:class:`LearnedRewardWrapper` replaces an environment's reward with w . phi(s') of the state
the step entered, and keeps the environment's own (true) reward in ``info["true_reward"]``, so
an agent trained on a learned reward is still scored under the truth. Where phi comes from is
one small hook, a :class:`FeatureSource`: tabular environments read the row of
``env.unwrapped.mdp.features`` of the state entered (:func:`tabular_features`), environments
that report the features of their step in ``info`` use :func:`info_features`.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Protocol, Sequence

import gymnasium as gym
import numpy as np

from hal_learn._io import atomic_write_bytes

__all__ = [
    "LinearReward",
    "LearnedRewardWrapper",
    "FeatureSource",
    "tabular_features",
    "info_features",
]

_FORMAT = "hal-linear-reward"
_VERSION = 1


@dataclass(frozen=True, eq=False)
class LinearReward:
    """R(phi) = w . phi, with the names of the features w weighs."""

    w: np.ndarray
    """Weights, shape (n,), finite. Stored read-only as float64."""
    feature_names: tuple[str, ...]
    """One distinct, non-empty name per weight, e.g. ``mdp.feature_names``."""

    def __post_init__(self) -> None:
        w = np.array(self.w, dtype=np.float64)  # a copy: the caller's array stays theirs
        if w.ndim != 1 or w.size == 0:
            raise ValueError(f"LinearReward.w must be a non-empty 1-D vector, got shape {w.shape}")
        if not np.all(np.isfinite(w)):
            bad = int(np.flatnonzero(~np.isfinite(w))[0])
            raise ValueError(f"LinearReward.w contains NaN or infinite entries (first at index {bad})")
        names = tuple(self.feature_names)
        if len(names) != w.size:
            raise ValueError(f"LinearReward.feature_names has {len(names)} names for {w.size} weights")
        for i, n in enumerate(names):
            if not isinstance(n, str) or not n:
                raise ValueError(f"LinearReward.feature_names[{i}] must be a non-empty string, got {n!r}")
        if len(set(names)) != len(names):
            dup = next(n for n in names if names.count(n) > 1)
            raise ValueError(f"LinearReward.feature_names must be distinct; {dup!r} appears twice")
        w.setflags(write=False)
        object.__setattr__(self, "w", w)
        object.__setattr__(self, "feature_names", names)

    @property
    def n_features(self) -> int:
        return int(self.w.size)

    def __call__(self, phi: np.ndarray) -> np.ndarray | float:
        """w . phi for one feature vector (a float) or a matrix of rows (one value per row)."""
        x = np.asarray(phi, dtype=np.float64)
        if x.shape[-1:] != (self.n_features,):
            raise ValueError(f"phi must end in a dimension of {self.n_features} features, got shape {x.shape}")
        out = x @ self.w
        return float(out) if out.ndim == 0 else out

    def check_names(self, names: Sequence[str] | None, *, where: str = "the environment") -> None:
        """Raise a ValueError if ``names`` (when known) are not this reward's feature names."""
        if names is None:
            return
        names = tuple(names)
        if names != self.feature_names:
            if len(names) != self.n_features:
                raise ValueError(f"this reward weighs {self.n_features} features, {where} has {len(names)}")
            i = next(k for k, (a, b) in enumerate(zip(names, self.feature_names)) if a != b)
            raise ValueError(
                f"feature names differ from {where}'s at index {i}: reward has {self.feature_names[i]!r}, "
                f"{where} has {names[i]!r}"
            )

    # --- JSON ---------------------------------------------------------------------------
    def to_json(self) -> dict[str, Any]:
        return {
            "format": _FORMAT,
            "version": _VERSION,
            "feature_names": list(self.feature_names),
            "w": [float(v) for v in self.w],
        }

    @classmethod
    def from_json(cls, obj: Any) -> "LinearReward":
        if not isinstance(obj, dict):
            raise ValueError(f"a LinearReward JSON document must be an object, got {type(obj).__name__}")
        if obj.get("format") != _FORMAT:
            raise ValueError(f"not a LinearReward file: format is {obj.get('format')!r}, expected {_FORMAT!r}")
        if obj.get("version") != _VERSION:
            raise ValueError(f"unsupported LinearReward version {obj.get('version')!r}; this code reads version {_VERSION}")
        missing = [k for k in ("w", "feature_names") if k not in obj]
        if missing:
            raise ValueError(f"LinearReward JSON lacks {missing}")
        w = obj["w"]
        if not isinstance(w, list) or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in w):
            raise ValueError("LinearReward JSON 'w' must be a list of numbers")
        if not isinstance(obj["feature_names"], list):
            raise ValueError("LinearReward JSON 'feature_names' must be a list of strings")
        return cls(w=np.asarray(w, dtype=np.float64), feature_names=tuple(obj["feature_names"]))

    def save(self, path: str | os.PathLike) -> None:
        """Write the reward as JSON, atomically (readers see the old file or the new one)."""
        text = json.dumps(self.to_json(), indent=1, allow_nan=False) + "\n"
        atomic_write_bytes(path, text.encode("ascii"))

    @classmethod
    def load(cls, path: str | os.PathLike) -> "LinearReward":
        p = Path(path)
        try:
            obj = json.loads(p.read_text(encoding="utf-8"), parse_constant=_refuse_constant)
        except FileNotFoundError:
            raise ValueError(f"no reward file at {p}") from None
        except json.JSONDecodeError as exc:
            raise ValueError(f"{p} is not valid JSON: {exc}") from None
        try:
            return cls.from_json(obj)
        except ValueError as exc:
            raise ValueError(f"{p}: {exc}") from None


def _refuse_constant(name: str) -> float:
    raise ValueError(f"non-finite number {name} in a reward file")


class FeatureSource(Protocol):
    """Where the wrapper finds phi(s') after a step: the hook an environment family fills.

    Called with the wrapped env (use ``env.unwrapped``) and the step's ``info``; returns the
    feature vector of the state the step entered, or None when the step has none (e.g. an
    illegal action that ended the episode), in which case the wrapper pays ``missing_reward``.
    """

    def __call__(self, env: gym.Env, info: dict[str, Any]) -> np.ndarray | None: ...


def tabular_features(env: gym.Env, info: dict[str, Any]) -> np.ndarray:
    """phi(s') of a tabular env: ``env.unwrapped.mdp.features[env.unwrapped.state]``.

    Read after the step, so it is the state entered, and read from the live ``mdp``, so it
    follows ``reset(options={"mdp_seed": k})`` onto a new MDP.
    """
    base = env.unwrapped
    return base.mdp.features[int(base.state)]


def info_features(key: str = "features") -> FeatureSource:
    """A FeatureSource reading ``info[key]`` (None when the step did not report it)."""

    def source(env: gym.Env, info: dict[str, Any]) -> np.ndarray | None:
        phi = info.get(key)
        return None if phi is None else np.asarray(phi, dtype=np.float64)

    source.__doc__ = f"phi(s') from info[{key!r}]"
    return source


class LearnedRewardWrapper(gym.Wrapper):
    """Pay ``reward(phi(s'))`` instead of the env's reward; keep the latter in ``info``.

    ``r_t = scale * w . phi(s_{t+1})`` with phi from ``features`` (default
    :func:`tabular_features`), and ``info["true_reward"]`` is the env's own reward of the step.
    When ``features`` returns None the step pays ``scale * missing_reward`` (default: the env's
    reward, a weight-free task penalty such as falling, which is part of the task rather than
    of w). ``task_reward(info)``, if given, adds such weight-free task terms to steps that do
    have features (e.g. a footstep after which the robot is stuck). ``scale`` (> 0) only
    rescales the reward for the optimiser; it changes no optimal policy. If the env's MDP names
    its features, they must match the reward's.
    """

    def __init__(
        self,
        env: gym.Env,
        reward: LinearReward,
        *,
        features: FeatureSource = tabular_features,
        missing_reward: float | None = None,
        task_reward: Callable[[dict[str, Any]], float] | None = None,
        scale: float = 1.0,
    ) -> None:
        super().__init__(env)
        if not isinstance(reward, LinearReward):
            raise ValueError(f"reward must be a LinearReward, got {type(reward).__name__}")
        if not (math.isfinite(scale) and scale > 0):
            raise ValueError(f"scale must be a positive finite number, got {scale!r}")
        if missing_reward is not None and not math.isfinite(missing_reward):
            raise ValueError(f"missing_reward must be finite or None, got {missing_reward!r}")
        mdp = getattr(env.unwrapped, "mdp", None)
        if mdp is not None and features is tabular_features:
            reward.check_names(getattr(mdp, "feature_names", None), where=f"{env.unwrapped.__class__.__name__}.mdp")
        self.reward_fn = reward
        self.features = features
        self.missing_reward = missing_reward
        self.task_reward = task_reward
        self.scale = float(scale)

    def step(self, action):
        obs, true_r, terminated, truncated, info = self.env.step(action)
        phi = self.features(self.env, info)
        if phi is None:
            r = float(true_r) if self.missing_reward is None else self.missing_reward
        else:
            r = self.reward_fn(phi)
            if self.task_reward is not None:
                r += float(self.task_reward(info))
        info = dict(info)
        info["true_reward"] = float(true_r)
        return obs, self.scale * float(r), terminated, truncated, info
