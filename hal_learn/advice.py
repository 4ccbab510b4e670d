"""Expert advice for HAL: high-level path demonstrations and low-level greedy advice.

Two kinds of advice (paper Sections 3.2 and 3.3), both frozen and validated at construction:

- :class:`PathDemo`: a demonstrated path in an MDP\\R (for HAL a high-level path, e.g. the
  expert's room sequence; for flat apprenticeship learning a full low-level trajectory). It
  yields the observed feature counts mu_E and, given w, the loss-augmented best path of its MDP
  between the same endpoints (the most violated constraint of eq. 3).
- :class:`GreedyAdvice`: at a low-level state, the features phi(s') of the state the expert
  chose and phi(s'') of every other reachable state: the constraints
  w . phi(s') >= w . phi(s'') + 1 - xi.

Saved files never run code: a PathDemo is one ``.npz`` (sparse transitions as arrays, loaded
with ``allow_pickle=False``), greedy advice is JSON. Writes are atomic (temp file + rename), so
an interrupted save never leaves a half-written file in place of a user's advice.

Every advice file (format version 2) carries its **domain** (what its states and features are,
e.g. ``"gridworld"`` or ``"quadruped-footstep"``), its **feature names** and its **format
version**. Loaders given the domain and feature names they expect refuse a file of another
domain (gridworld advice has 40 features too, so the dimension alone cannot tell), other
feature names, an unknown version, or a version-1 file that does not say its domain.
"""

from __future__ import annotations

import io
import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol, Sequence

import numpy as np
import scipy.sparse as sp

from hal_learn._io import atomic_write_bytes, npz_array, open_npz
from hal_envs.tabular import TabularMDP, best_path, check_weights, hamming_loss_vector, path_features, reachable_states, validate_path

__all__ = [
    "PathDemo",
    "GreedyAdvice",
    "MarginPlanner",
    "tabular_margin_planner",
    "save_greedy_advice",
    "load_greedy_advice",
    "atomic_write_bytes",
]

_FORMAT = "hal-advice"
#: Competing paths may take up to this many times the expert's steps when rewards can be positive.
HORIZON_FACTOR = 2
#: The advice file format written; version 2 added the domain and required feature names.
FORMAT_VERSION = 2
#: Versions this code reads (version 1 files have no domain).
READABLE_VERSIONS = (1, 2)


class MarginPlanner(Protocol):
    """Finds the most violated high-level constraint of a demonstration (Section 3.4, step 3).

    Given an MDP\\R, a per-state reward and the expert's path, return the path from the
    expert's first state to its last that maximises V(pi) + loss_scale * loss(E, pi), and that
    loss. The default, :func:`tabular_margin_planner`, plans exactly on a TabularMDP.
    """

    def __call__(
        self, mdp: TabularMDP, reward: np.ndarray, expert_path: np.ndarray, loss_scale: float
    ) -> tuple[np.ndarray, float]: ...


def tabular_margin_planner(
    mdp: TabularMDP, reward: np.ndarray, expert_path: np.ndarray, loss_scale: float
) -> tuple[np.ndarray, float]:
    """Margin scaling with the expert-recall Hamming loss on a deterministic TabularMDP.

    loss(E, pi) = number of distinct expert states pi misses (see
    :func:`hal_envs.tabular.hamming_loss_vector`); planned exactly as a shortest path on
    R(s) - loss_scale * 1{s in E} between the expert's endpoints when that is <= 0 everywhere,
    else by finite-horizon value iteration over paths of at most HORIZON_FACTOR times the
    expert's number of steps.
    """
    lvec = hamming_loss_vector(mdp, expert_path)
    aug = reward - loss_scale * lvec
    horizon = None if np.all(aug <= 0) else HORIZON_FACTOR * (len(expert_path) - 1)
    path = best_path(mdp, aug, int(expert_path[0]), goals=[int(expert_path[-1])], horizon=horizon)
    missed = np.setdiff1d(np.unique(expert_path), path).size
    return path, float(loss_scale * missed)


@dataclass(frozen=True, eq=False)
class PathDemo:
    """A demonstrated path in an MDP\\R: high-level advice, or a flat full demonstration.

    The constraint it stands for (eq. 3, second line) compares the expert's path with every
    other path of ``mdp`` from ``path[0]`` to ``path[-1]``.
    """

    mdp: TabularMDP
    """The MDP\\R the path was demonstrated in (its features define mu)."""
    path: np.ndarray
    """The demonstrated states, in order; consecutive states must be one action apart."""
    low_level_steps: int | None = None
    """Low-level actions the demonstration spans, when known (sets the default C_h / C_l = t)."""
    name: str = ""
    """Free-form label (e.g. the MDP's seed), kept in saved files."""
    domain: str | None = None
    """What the MDP's states and features are (e.g. ``"quadruped-body"``): saved with the
    demonstration (required to save) and checked by :meth:`load`'s ``domain``."""

    def __post_init__(self) -> None:
        if self.domain is not None and (not isinstance(self.domain, str) or not self.domain.strip()):
            raise ValueError(f"domain must be a non-empty string or None, got {self.domain!r}")
        if not isinstance(self.mdp, TabularMDP):
            raise ValueError(f"mdp must be a TabularMDP, got {type(self.mdp).__name__}")
        p = validate_path(self.mdp, self.path, name="path")
        if p.size < 2:
            raise ValueError("path must hold at least two states (one demonstrated action)")
        if self.low_level_steps is not None and self.low_level_steps < 0:
            raise ValueError(f"low_level_steps must be >= 0, got {self.low_level_steps}")
        p.setflags(write=False)
        object.__setattr__(self, "path", p)

    @property
    def n_features(self) -> int:
        return self.mdp.n_features

    @property
    def n_actions(self) -> int:
        """Demonstrated actions: the paper's count of training examples."""
        return int(self.path.size - 1)

    @property
    def expert_features(self) -> np.ndarray:
        """Observed feature counts mu_E = sum_t phi(s_t) of the demonstration."""
        return path_features(self.mdp, self.path)

    def most_violated(
        self, w: np.ndarray, *, loss_scale: float = 1.0, planner: MarginPlanner | None = None
    ) -> tuple[np.ndarray, float, np.ndarray]:
        """(mu(pi), loss(E, pi), pi) of the loss-augmented best path under R = w . phi.

        A ``planner`` of the caller's is checked at this door: its path must run through the MDP
        from the expert's first state to its last, and its loss must be a finite number >= 0
        (a NaN loss would make every constraint look satisfied and "converge" at w = 0).
        """
        w = check_weights(w, self.n_features)
        plan = tabular_margin_planner if planner is None else planner
        pi, loss = plan(self.mdp, self.mdp.features @ w, self.path, loss_scale)
        if planner is not None:
            name = getattr(planner, "__name__", type(planner).__name__)
            try:
                loss = float(loss)
            except (TypeError, ValueError):
                raise ValueError(f"planner {name} returned a loss that is not a number: {loss!r:.60}") from None
            if not np.isfinite(loss) or loss < 0:
                raise ValueError(f"planner {name} returned the loss {loss}; a loss must be a finite number >= 0")
            pi = validate_path(self.mdp, pi, name=f"the path planner {name} returned")
            if pi[0] != self.path[0] or pi[-1] != self.path[-1]:
                raise ValueError(
                    f"planner {name} returned a path from state {pi[0]} to {pi[-1]}; it must run from the "
                    f"expert's first state {self.path[0]} to its last {self.path[-1]}"
                )
        return path_features(self.mdp, pi), float(loss), np.asarray(pi)

    def prefix(self, n_actions: int) -> "PathDemo":
        """The first n_actions demonstrated actions, as a demonstration of their own."""
        if not 1 <= n_actions <= self.n_actions:
            raise ValueError(f"n_actions must lie in 1..{self.n_actions}, got {n_actions}")
        steps = None
        if self.low_level_steps is not None:
            steps = int(round(self.low_level_steps * n_actions / self.n_actions))
        return PathDemo(self.mdp, self.path[: n_actions + 1], low_level_steps=steps, name=self.name, domain=self.domain)

    # --- persistence ----------------------------------------------------------------------
    def save(self, path: str | os.PathLike) -> None:
        """Save as ``.npz`` (arrays only, no pickle), atomically, with the demonstration's
        domain and its MDP's feature names (both required)."""
        if not str(path).endswith(".npz"):
            raise ValueError(f"a PathDemo is saved as .npz, got {path!r}")
        if self.domain is None:
            raise ValueError("a PathDemo needs a domain to be saved (e.g. PathDemo(..., domain='gridworld-rooms')), so that loading can tell its advice from another domain's")
        if self.mdp.feature_names is None:
            raise ValueError("a PathDemo is saved with its feature names: build its TabularMDP with feature_names=...")
        arrays: dict[str, np.ndarray] = {
            "features": self.mdp.features,
            "start": self.mdp.start,
            "terminal": self.mdp.terminal,
            "path": self.path,
        }
        for a, m in enumerate(self.mdp.transitions):
            arrays[f"t{a}_data"], arrays[f"t{a}_indices"], arrays[f"t{a}_indptr"] = m.data, m.indices, m.indptr
        meta = {
            "format": _FORMAT,
            "kind": "PathDemo",
            "version": FORMAT_VERSION,
            "domain": self.domain,
            "n_actions": self.mdp.n_actions,
            "low_level_steps": self.low_level_steps,
            "name": self.name,
            "feature_names": list(self.mdp.feature_names),
            "action_names": list(self.mdp.action_names) if self.mdp.action_names else None,
        }
        arrays["meta"] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
        buf = io.BytesIO()
        np.savez_compressed(buf, **arrays)
        atomic_write_bytes(path, buf.getvalue())

    @classmethod
    def load(
        cls, path: str | os.PathLike, *, domain: str | None = None, feature_names: Sequence[str] | None = None
    ) -> "PathDemo":
        """Load a demonstration saved by :meth:`save` (never unpickles).

        Anything wrong with the file (not an ``.npz`` archive, a missing or malformed array or
        meta record, transitions that are not a sound sparse matrix) raises a ValueError naming
        the file and what is wrong; nothing of a damaged file is ever used. With ``domain``
        and/or ``feature_names``, a file of another domain or with other feature names is
        refused (see the module docstring).
        """
        what = "PathDemo file"
        with open_npz(path, what=what) as z:
            if "meta" not in z.files:
                raise ValueError(f"{path} is not a PathDemo file (no meta record; it has {sorted(z.files)[:8]})")
            meta = _parse_json(bytes(npz_array(z, "meta", path, what=what)), f"{what} {path}: meta record")
            if not isinstance(meta, dict):
                raise ValueError(f"{what} {path}: the meta record must be a JSON object, got {type(meta).__name__}")
            if meta.get("format") != _FORMAT or meta.get("kind") != "PathDemo":
                raise ValueError(f"{path} is not a PathDemo file (format {meta.get('format')!r}, kind {meta.get('kind')!r})")
            source = f"{what} {path}: meta"
            file_domain = _check_version_and_domain(meta, source)
            n_actions = _field(meta, "n_actions", int, source)
            if n_actions < 1:
                raise ValueError(f"{source} key 'n_actions' must be >= 1, got {n_actions}")
            steps = _field(meta, "low_level_steps", (int, type(None)), source)
            name = _field(meta, "name", str, source)
            feature_names_arg, feature_names = feature_names, _names(meta, "feature_names", source)
            action_names = _names(meta, "action_names", source)
            _check_expected(f"{what} {path}", file_domain, feature_names, domain, feature_names_arg)
            features = npz_array(z, "features", path, what=what)
            if features.ndim != 2:
                raise ValueError(f"{what} {path}: array 'features' must be 2-D (states, features), got shape {features.shape}")
            n = features.shape[0]
            mats = []
            for a in range(n_actions):
                parts = [npz_array(z, f"t{a}_{k}", path, what=what) for k in ("data", "indices", "indptr")]
                for key, arr, kinds in zip(("data", "indices", "indptr"), parts, ("biuf", "iu", "iu")):
                    if arr.ndim != 1 or arr.dtype.kind not in kinds:
                        raise ValueError(
                            f"{what} {path}: array 't{a}_{key}' must be a 1-D "
                            f"{'real' if kinds == 'biuf' else 'integer'} array, got {arr.dtype} of shape {arr.shape}"
                        )
                try:
                    mats.append(sp.csr_array(tuple(parts), shape=(n, n)))
                except (ValueError, TypeError, IndexError, OverflowError) as exc:
                    raise ValueError(f"{what} {path}: the transitions of action {a} are not a sparse ({n}, {n}) matrix: {exc}") from None
            try:
                mdp = TabularMDP(
                    transitions=tuple(mats),
                    features=features,
                    start=npz_array(z, "start", path, what=what),
                    terminal=npz_array(z, "terminal", path, what=what),
                    feature_names=feature_names,
                    action_names=action_names,
                )
                return cls(
                    mdp=mdp, path=npz_array(z, "path", path, what=what), low_level_steps=steps, name=name, domain=file_domain
                )
            except ValueError as exc:
                raise ValueError(f"{what} {path}: {exc}") from None


def _parse_json(data: bytes | str, source: str) -> object:
    """json.loads with a ValueError naming ``source`` for bad UTF-8, bad JSON or deep nesting."""
    try:
        text = data.decode("utf-8") if isinstance(data, bytes) else data
    except UnicodeDecodeError as exc:
        raise ValueError(f"{source} is not UTF-8 text: {exc}") from None
    try:
        return json.loads(text)
    except RecursionError:  # the decoder's own guard against nesting deeper than the stack
        raise ValueError(f"{source} nests too deeply to be an advice file") from None
    except ValueError as exc:
        raise ValueError(f"{source} is not valid JSON: {exc}") from None


def _check_version_and_domain(doc: dict, source: str) -> str | None:
    """The file's domain (None for a version-1 file), after checking its format version."""
    version = _field(doc, "version", int, source)
    if version not in READABLE_VERSIONS:
        newer = " (written by a newer hal-gym?)" if version > max(READABLE_VERSIONS) else ""
        raise ValueError(f"{source} key 'version' is {version}{newer}; this hal-gym reads versions {READABLE_VERSIONS}")
    if version == 1:
        return None
    domain = _field(doc, "domain", str, source)
    if not domain.strip():
        raise ValueError(f"{source} key 'domain' is empty")
    return domain


def _check_expected(
    source: str,
    file_domain: str | None,
    file_names: Sequence[str] | None,
    domain: str | None,
    feature_names: Sequence[str] | None,
) -> None:
    """Refuse advice of another domain or with other feature names than the caller expects."""
    if domain is not None:
        if file_domain is None:
            raise ValueError(
                f"{source} does not say its domain (format version 1); expected {domain!r} advice. "
                f"Re-save it in the current format (load it without domain=, set the domain, save), "
                f"or regenerate it (`hal quadruped advice` for the quadruped files)"
            )
        if file_domain != domain:
            raise ValueError(f"{source} holds {file_domain!r} advice, expected {domain!r} advice")
    if feature_names is not None:
        expected = tuple(feature_names)
        if file_names is None:
            raise ValueError(f"{source} does not name its features; expected the {len(expected)} features {expected[:3]}...")
        got = tuple(file_names)
        if got != expected:
            if len(got) != len(expected):
                raise ValueError(f"{source} has {len(got)} features, expected {len(expected)}")
            i = next(k for k, (a, b) in enumerate(zip(got, expected)) if a != b)
            raise ValueError(f"{source} names feature {i} {got[i]!r}, expected {expected[i]!r}: it is advice over other features")


def _field(obj: dict, key: str, types: type | tuple[type, ...], source: str) -> object:
    """obj[key], checked to be of ``types`` (bool is not an int here), or a ValueError naming it."""
    if key not in obj:
        raise ValueError(f"{source} has no key {key!r}")
    value = obj[key]
    allowed = types if isinstance(types, tuple) else (types,)
    if (isinstance(value, bool) and bool not in allowed) or not isinstance(value, allowed):
        names = " or ".join("null" if t is type(None) else t.__name__ for t in allowed)
        raise ValueError(f"{source} key {key!r} must be {names}, got {type(value).__name__}: {value!r:.60}")
    return value


def _names(obj: dict, key: str, source: str) -> tuple[str, ...] | None:
    value = _field(obj, key, (list, type(None)), source)
    if value is None or not value:
        return None
    if not all(isinstance(v, str) for v in value):
        raise ValueError(f"{source} key {key!r} must be a list of strings")
    return tuple(value)


@dataclass(frozen=True, eq=False)
class GreedyAdvice:
    """Low-level advice (Section 3.3): the expert's greedy choice against its alternatives.

    Stands for the constraints w . phi(s') >= w . phi(s'') + 1 - xi for every alternative s''
    (one slack xi per piece of advice).
    """

    chosen: np.ndarray
    """phi(s'), features of the state the expert chose, shape (n,)."""
    alternatives: np.ndarray
    """phi(s'') of every other reachable state, shape (k, n), k >= 1."""
    state: int | None = None
    """s_l, where the advice was given, when known (provenance only)."""
    chosen_state: int | None = None
    """s'_l, when known (provenance only)."""
    alternative_states: tuple[int, ...] | None = None
    """The s''_l, when known (provenance only)."""
    margins: np.ndarray | None = None
    """Optional (k,) margin per alternative, loss(s', s'') >= 0, replacing the 1 of eq. 3
    (margin rescaling, as footnote 3 does for paths): an alternative that is nearly the chosen
    state then needs only a small margin. None means 1 for every alternative (the paper's)."""

    def __post_init__(self) -> None:
        chosen = np.asarray(self.chosen, dtype=np.float64)
        alts = np.asarray(self.alternatives, dtype=np.float64)
        if chosen.ndim != 1 or chosen.size == 0:
            raise ValueError(f"chosen must be a 1-D feature vector, got shape {chosen.shape}")
        if alts.ndim == 1 and alts.size == chosen.size:
            alts = alts[None, :]
        if alts.ndim != 2 or alts.shape[1] != chosen.size:
            raise ValueError(
                f"alternatives must have shape (k, {chosen.size}) to match chosen's feature dimension, got {alts.shape}"
            )
        if alts.shape[0] == 0:
            raise ValueError("greedy advice needs at least one alternative state")
        if not (np.all(np.isfinite(chosen)) and np.all(np.isfinite(alts))):
            raise ValueError("greedy advice features contain NaN or infinite entries")
        if self.alternative_states is not None and len(self.alternative_states) != alts.shape[0]:
            raise ValueError("alternative_states must name one state per row of alternatives")
        if self.margins is not None:
            m = np.asarray(self.margins, dtype=np.float64)
            if m.shape != (alts.shape[0],) or not np.all(np.isfinite(m)) or np.any(m < 0):
                raise ValueError(f"margins must be {alts.shape[0]} finite values >= 0, one per alternative, got shape {m.shape}")
            m.setflags(write=False)
            object.__setattr__(self, "margins", m)
        chosen.setflags(write=False)
        alts.setflags(write=False)
        object.__setattr__(self, "chosen", chosen)
        object.__setattr__(self, "alternatives", alts)
        if self.alternative_states is not None:
            object.__setattr__(self, "alternative_states", tuple(int(s) for s in self.alternative_states))

    @property
    def n_features(self) -> int:
        return int(self.chosen.size)

    @property
    def differences(self) -> np.ndarray:
        """Rows phi(s') - phi(s''): the constraint is differences @ w >= margin - xi."""
        return self.chosen[None, :] - self.alternatives

    @property
    def margin_vector(self) -> np.ndarray:
        """The right-hand side per alternative: ``margins``, or ones."""
        return np.ones(self.alternatives.shape[0]) if self.margins is None else np.asarray(self.margins)

    @classmethod
    def from_mdp(cls, mdp: TabularMDP, state: int, chosen: int, *, eps: float = 0.0) -> "GreedyAdvice":
        """Advice at ``state`` choosing ``chosen`` against every other reachable state of mdp."""
        reach = reachable_states(mdp, int(state), eps)
        if int(chosen) not in set(reach.tolist()):
            raise ValueError(f"chosen state {chosen} is not reachable from state {state} (reachable: {reach.tolist()})")
        alts = reach[reach != int(chosen)]
        if alts.size == 0:
            raise ValueError(f"state {state} has no alternative to {chosen}: no constraint to learn from")
        return cls(
            chosen=mdp.features[int(chosen)],
            alternatives=mdp.features[alts],
            state=int(state),
            chosen_state=int(chosen),
            alternative_states=tuple(int(s) for s in alts),
        )

    def to_json(self) -> dict:
        return {
            "chosen": self.chosen.tolist(),
            "alternatives": self.alternatives.tolist(),
            "state": self.state,
            "chosen_state": self.chosen_state,
            "alternative_states": None if self.alternative_states is None else list(self.alternative_states),
            "margins": None if self.margins is None else self.margins.tolist(),
        }

    @classmethod
    def from_json(cls, obj: dict, source: str = "greedy advice record") -> "GreedyAdvice":
        """A record written by :meth:`to_json`; a missing or mistyped key raises a ValueError
        naming ``source`` (e.g. the file and the record's index) and the key."""
        if not isinstance(obj, dict):
            raise ValueError(f"{source} must be a JSON object, got {type(obj).__name__}")
        for key in ("chosen", "alternatives"):
            if key not in obj:
                raise ValueError(f"{source} has no key {key!r} (a greedy advice record needs 'chosen' and 'alternatives')")
        arrays = {}
        for key in ("chosen", "alternatives", "margins"):
            if obj.get(key) is None and key == "margins":
                continue
            try:
                arrays[key] = np.asarray(obj[key], dtype=np.float64)
            except (TypeError, ValueError) as exc:
                raise ValueError(f"{source} key {key!r} must hold numbers (a list of lists of the same length): {exc}") from None
        ints = {}
        for key in ("state", "chosen_state"):
            ints[key] = _field(obj, key, (int, type(None)), source) if key in obj else None
        alt_states = obj.get("alternative_states")
        if alt_states is not None and (not isinstance(alt_states, list) or not all(isinstance(v, int) and not isinstance(v, bool) for v in alt_states)):
            raise ValueError(f"{source} key 'alternative_states' must be a list of integers or null")
        try:
            return cls(
                chosen=arrays["chosen"],
                alternatives=arrays["alternatives"],
                state=ints["state"],
                chosen_state=ints["chosen_state"],
                alternative_states=None if alt_states is None else tuple(alt_states),
                margins=arrays.get("margins"),
            )
        except ValueError as exc:
            raise ValueError(f"{source}: {exc}") from None


def save_greedy_advice(
    path: str | os.PathLike, advice: Sequence[GreedyAdvice], *, domain: str, feature_names: Sequence[str]
) -> None:
    """Save greedy advice as JSON, atomically, with its domain and feature names (see the
    module docstring; both are required so that loading can tell whose advice it is)."""
    items = list(advice)
    if any(not isinstance(a, GreedyAdvice) for a in items):
        raise ValueError("advice must be a sequence of GreedyAdvice")
    dims = {a.n_features for a in items}
    if len(dims) > 1:
        raise ValueError(f"all advice must share one feature dimension, got {sorted(dims)}")
    if not isinstance(domain, str) or not domain.strip():
        raise ValueError(f"domain must be a non-empty string (e.g. 'gridworld'), got {domain!r}")
    names = feature_names
    if isinstance(names, str) or not all(isinstance(n, str) for n in names):
        raise ValueError(f"feature_names must be a sequence of strings, got {names!r:.60}")
    if dims and len(names) != dims.pop():
        raise ValueError(f"feature_names has {len(names)} names for advice with {items[0].n_features} features")
    doc = {
        "format": _FORMAT,
        "kind": "GreedyAdvice",
        "version": FORMAT_VERSION,
        "domain": domain,
        "feature_names": list(names),
        "advice": [a.to_json() for a in items],
    }
    atomic_write_bytes(path, (json.dumps(doc, indent=1, allow_nan=False) + "\n").encode())


def load_greedy_advice(
    path: str | os.PathLike, *, domain: str | None = None, feature_names: Sequence[str] | None = None
) -> list[GreedyAdvice]:
    """Load greedy advice saved by :func:`save_greedy_advice`.

    A file that is not greedy advice, malformed JSON, or a record with a missing or mistyped
    key raises a ValueError naming the file, the record and the key. With ``domain`` and/or
    ``feature_names``, advice of another domain or over other features is refused.
    """
    p = Path(path)
    if p.is_dir():
        raise ValueError(f"greedy advice file {p} is a directory")
    if not p.exists():
        raise FileNotFoundError(f"greedy advice file {p} does not exist")
    source = f"greedy advice file {p}"
    doc = _parse_json(p.read_bytes(), source)
    if not isinstance(doc, dict) or doc.get("format") != _FORMAT or doc.get("kind") != "GreedyAdvice":
        raise ValueError(f"{p} is not a greedy advice file (no format {_FORMAT!r} with kind 'GreedyAdvice')")
    file_domain = _check_version_and_domain(doc, source)
    file_names = _names(doc, "feature_names", source) if "feature_names" in doc else None
    _check_expected(source, file_domain, file_names, domain, feature_names)
    records = _field(doc, "advice", list, source)
    out = [GreedyAdvice.from_json(o, source=f"{source}, advice[{i}]") for i, o in enumerate(records)]
    if file_names is not None and any(a.n_features != len(file_names) for a in out):
        bad = next(i for i, a in enumerate(out) if a.n_features != len(file_names))
        raise ValueError(f"{source}, advice[{bad}] has {out[bad].n_features} features; the file names {len(file_names)}")
    return out
