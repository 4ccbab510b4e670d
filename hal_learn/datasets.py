"""Expert demonstrations of the suite's envs as Minari datasets, with HAL's advice, and back.

Offline-RL and imitation users keep demonstrations in Minari (``pip install -e '.[datasets]'``).
This module writes the synthetic experts' episodes of each env to a Minari dataset and keeps
the advice HAL learns from in the dataset's metadata (key :data:`ADVICE_KEY`, a JSON document):

- ``hal/MultiRoomGrid-v0`` / ``hal/RoomGrid-v0``: one episode per training MDP of a Figure 2 run
  (the expert's optimal cell path, or its room path), and that MDP's advice as Figure 2 gives
  it: the room path (a :class:`PathDemo` in the room MDP of eq. 2) and as many greedy
  low-level choices (:class:`GreedyAdvice`) at states of the expert's path;
- ``hal/BodyPath-v0``, ``hal/Footstep-v0``, ``hal/LittleDogCrossing-v0``: the expert's crossing
  of the training board (its body path; its footholds along that path; the same footholds
  executed in MuJoCo along the expert's body path), and the shipped Table 1 advice (the
  body-path demonstration and the 20 footstep corrections, package data);
- ``hal/LittleDogJoints-v0``: the crawl gait driving the 12 joint targets through ``env.step``
  (``littledog.joints_expert.JointsExpert``: the fast gait at the env's 20 ms period), two
  episodes: the nominal crawl of the flat board (reset seed 0) and the expert's footholds on the
  training board (seed 1, ``options={"board": "training"}``), with the same Table 1 advice.

A :class:`PathDemo` in the metadata names the env its MDP comes from (id, kwargs, reset
options) instead of copying the MDP, and the MDP's SHA-256 digest: :func:`load_advice` rebuilds
the MDP from the env and refuses it if the env now builds another one. A :class:`GreedyAdvice`
is self-contained (its feature vectors, as ``GreedyAdvice.to_json``). So
``load_advice(export_expert(...))`` returns advice equal to what was exported, array for array,
and HAL refit on it learns the same weights.

:func:`path_demo_from_rollout` turns any rollout of a tabular env (its state ids, from the
observations or ``info``) into a :class:`PathDemo`; :func:`path_demo_from_episode` does it for a
Minari episode.

Minari writes under ``MINARI_DATASETS_PATH`` (default ``~/.minari/datasets``); ``root`` sets it
for one call. Nothing here is imported by ``import hal_learn``; minari is imported on first use.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterator, Mapping, Sequence

import numpy as np

from hal_envs.tabular import TabularMDP
from hal_learn.advice import GreedyAdvice, PathDemo

__all__ = [
    "ADVICE_KEY",
    "EXPORTABLE_ENVS",
    "DATASETS_EXTRA_HINT",
    "Episode",
    "MdpRecipe",
    "mdp_digest",
    "actions_of_path",
    "record_episode",
    "path_demo_from_rollout",
    "path_demo_from_episode",
    "advice_to_json",
    "advice_from_json",
    "export_dataset",
    "export_expert",
    "load_advice",
    "load_dataset",
]

#: The metadata key holding the advice document.
ADVICE_KEY = "hal_advice"
_FORMAT = "hal-minari-advice"
_VERSION = 1
#: The envs :func:`export_expert` has an expert for.
EXPORTABLE_ENVS = ("hal/MultiRoomGrid-v0", "hal/RoomGrid-v0", "hal/BodyPath-v0", "hal/Footstep-v0", "hal/LittleDogCrossing-v0",
                   "hal/LittleDogJoints-v0")
#: Time limit of the Joints dataset's env (the registry's 1000 steps are 20 s; the expert's flat
#: crossing takes 38 s, its training-board crossing 65 s).
JOINTS_MAX_EPISODE_STEPS = 5000
DATASETS_EXTRA_HINT = "pip install -e '.[datasets]' (minari[hdf5])"


def _minari():
    try:
        import minari
    except ImportError as exc:
        raise ImportError(f"Minari datasets need the 'datasets' extra ({exc.name} is missing): {DATASETS_EXTRA_HINT}") from exc
    return minari


@contextlib.contextmanager
def _root(root: str | os.PathLike | None) -> Iterator[None]:
    """MINARI_DATASETS_PATH set to ``root`` for the block (Minari reads it at every call)."""
    if root is None:
        yield
        return
    old = os.environ.get("MINARI_DATASETS_PATH")
    os.environ["MINARI_DATASETS_PATH"] = str(Path(root).resolve())
    try:
        yield
    finally:
        if old is None:
            del os.environ["MINARI_DATASETS_PATH"]
        else:
            os.environ["MINARI_DATASETS_PATH"] = old


# --- episodes --------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class Episode:
    """One recorded episode: T + 1 observations, T actions, rewards and end flags, and the
    ``info`` keys kept (each a length T + 1 array: reset's, then every step's)."""

    observations: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    terminations: np.ndarray
    truncations: np.ndarray
    infos: Mapping[str, np.ndarray] = field(default_factory=dict)
    seed: int | None = None
    options: Mapping[str, Any] | None = None

    def __post_init__(self) -> None:
        t = len(self.actions)
        if t < 1:
            raise ValueError("an episode needs at least one step")
        if len(self.observations) != t + 1:
            raise ValueError(f"an episode of {t} steps needs {t + 1} observations, got {len(self.observations)}")
        for name in ("rewards", "terminations", "truncations"):
            if len(getattr(self, name)) != t:
                raise ValueError(f"{name} must hold one value per step ({t}), got {len(getattr(self, name))}")
        for k, v in self.infos.items():
            if len(v) != t + 1:
                raise ValueError(f"info {k!r} must hold T + 1 = {t + 1} values (reset and every step), got {len(v)}")


def record_episode(
    env, policy: Callable[[Any, dict], Any], *, seed: int | None = None, options: Mapping[str, Any] | None = None,
    info_keys: Sequence[str] = (), max_steps: int = 100_000,
) -> Episode:
    """Run ``policy(observation, info) -> action`` in ``env`` from ``reset(seed, options)`` until
    the episode ends, keeping the ``info_keys`` (numbers or arrays of one shape)."""
    obs, info = env.reset(seed=seed, options=None if options is None else dict(options))
    observations, actions, rewards, terms, truncs = [obs], [], [], [], []
    infos = {k: [info[k]] for k in info_keys}
    for _ in range(max_steps):
        a = policy(obs, info)
        obs, r, term, trunc, info = env.step(a)
        observations.append(obs)
        actions.append(a)
        rewards.append(float(r))
        terms.append(bool(term))
        truncs.append(bool(trunc))
        for k in info_keys:
            infos[k].append(info[k])
        if term or trunc:
            break
    else:
        raise ValueError(f"the episode did not end within max_steps={max_steps}")
    return Episode(
        observations=np.asarray(observations), actions=np.asarray(actions), rewards=np.asarray(rewards, dtype=np.float64),
        terminations=np.asarray(terms), truncations=np.asarray(truncs), infos={k: np.asarray(v) for k, v in infos.items()},
        seed=seed, options=None if options is None else dict(options),
    )


def actions_of_path(mdp: TabularMDP, path: Sequence[int]) -> np.ndarray:
    """The actions that walk a deterministic MDP along ``path`` (the lowest-numbered action
    where several lead to the same state); a step no action takes raises a ValueError."""
    nxt = mdp.next_states
    p = np.asarray(path, dtype=np.int64)
    out = np.empty(p.size - 1, dtype=np.int64)
    for t, (s, s2) in enumerate(zip(p[:-1], p[1:])):
        hits = np.flatnonzero(nxt[s] == s2)
        if hits.size == 0:
            raise ValueError(f"no action takes state {int(s)} to {int(s2)} (path step {t})")
        out[t] = hits[0]
    return out


# --- rollouts to advice ----------------------------------------------------------------------
def _tabular_mdp(env_or_mdp) -> TabularMDP:
    if isinstance(env_or_mdp, TabularMDP):
        return env_or_mdp
    mdp = getattr(getattr(env_or_mdp, "unwrapped", env_or_mdp), "mdp", None)
    if not isinstance(mdp, TabularMDP):
        raise ValueError(f"a PathDemo needs a tabular env (one with a TabularMDP .mdp: hal/MultiRoomGrid-v0, "
                         f"hal/RoomGrid-v0, hal/BodyPath-v0) or a TabularMDP, got {type(env_or_mdp).__name__}")
    return mdp


def path_demo_from_rollout(
    env_or_mdp, states: Sequence[int], *, domain: str, name: str = "", low_level_steps: int | None = None,
) -> PathDemo:
    """A :class:`PathDemo` of a rollout: ``states`` are the state ids it visited, in order (the
    observations of a ``obs_mode="state"`` env, reset's first), in the env's ``mdp`` (or the
    TabularMDP given). Consecutive states must be one action apart; repeated states (a move
    into a wall) are dropped, as a path does not stay put."""
    mdp = _tabular_mdp(env_or_mdp)
    s = np.asarray(states)
    if s.ndim != 1 or s.size == 0 or s.dtype.kind not in "iu":
        raise ValueError(f"states must be a 1-D sequence of integer state ids, got {s.dtype} of shape {s.shape}")
    keep = np.concatenate([[True], s[1:] != s[:-1]])
    return PathDemo(mdp, s[keep].astype(np.int64), low_level_steps=low_level_steps, name=name, domain=domain)


def path_demo_from_episode(episode, env_or_mdp, *, domain: str, name: str = "", low_level_steps: int | None = None) -> PathDemo:
    """A :class:`PathDemo` of a Minari episode (or an :class:`Episode`): its ``infos["state"]``
    when recorded, else its observations (state ids)."""
    infos = getattr(episode, "infos", None) or {}
    states = infos["state"] if "state" in infos else episode.observations
    return path_demo_from_rollout(env_or_mdp, np.asarray(states).astype(np.int64), domain=domain, name=name,
                                  low_level_steps=low_level_steps)


# --- MDPs by recipe --------------------------------------------------------------------------
DIGEST_DECIMALS = 6  #: float entries are hashed rounded to this many decimals (see mdp_digest)


def _digest_bytes(arr: np.ndarray, *, exact: bool = False) -> bytes:
    a = np.ascontiguousarray(arr)
    if not exact and a.dtype.kind == "f":
        # The same env computes its features with different last bits on different CPUs (numpy's
        # reductions take another SIMD path without AVX-512: one ulp apart on 5 of 175,000 body-path
        # features); rounding keeps the digest a test of "the same MDP", not of the machine. + 0.0
        # folds -0.0 into 0.0.
        a = np.round(a.astype(np.float64), DIGEST_DECIMALS) + 0.0
    return str((a.dtype.str, a.shape)).encode() + a.tobytes()


def _digest(mdp: TabularMDP, *, exact: bool) -> str:
    h = hashlib.sha256()
    for arr in (mdp.features, mdp.start, mdp.terminal):
        h.update(_digest_bytes(arr, exact=exact))
    for m in mdp.transitions:
        for arr in (m.data, m.indices, m.indptr):
            # the exact (version-1) digest hashed the transitions' raw bytes without a header
            h.update(np.ascontiguousarray(arr).tobytes() if exact else _digest_bytes(arr))
    return h.hexdigest()


def _exact_digest(mdp: TabularMDP) -> str:
    """The digest version-1 documents written before rounding carry (raw bytes); still accepted
    on load, so a dataset exported then stays readable on the machine that wrote it."""
    return _digest(mdp, exact=True)


def mdp_digest(mdp: TabularMDP) -> str:
    """SHA-256 of what a PathDemo's constraint reads: features, start, terminal, transitions
    (float entries rounded to ``DIGEST_DECIMALS``, so a machine's last-bit rounding does not
    count as another MDP)."""
    return _digest(mdp, exact=False)


@dataclass(frozen=True)
class MdpRecipe:
    """Where a PathDemo's MDP comes from: ``gym.make(env_id, **env_kwargs)``, reset with
    ``options``, then ``env.unwrapped.mdp``."""

    env_id: str
    env_kwargs: Mapping[str, Any] = field(default_factory=dict)
    options: Mapping[str, Any] | None = None

    def build(self) -> TabularMDP:
        import gymnasium as gym

        import hal_envs  # noqa: F401  (registers the ids)

        env = gym.make(self.env_id, **dict(self.env_kwargs))
        try:
            env.reset(options=None if self.options is None else dict(self.options))
            return _tabular_mdp(env)
        finally:
            env.close()

    def to_json(self) -> dict:
        return {"env_id": self.env_id, "env_kwargs": dict(self.env_kwargs), "options": None if self.options is None else dict(self.options)}


# --- advice <-> JSON -------------------------------------------------------------------------
def advice_to_json(
    advice: Sequence[PathDemo | GreedyAdvice], recipes: Mapping[int, MdpRecipe], *, greedy_domain: str | None = None,
    feature_names: Sequence[str] | None = None,
) -> dict:
    """The advice document: ``recipes[i]`` says where the i-th item's MDP comes from (PathDemos
    only; checked against the demo's own MDP by digest, so a recipe that builds another MDP is
    refused here, at export). ``greedy_domain`` / ``feature_names`` label the GreedyAdvice."""
    items = []
    for i, a in enumerate(advice):
        if isinstance(a, PathDemo):
            if i not in recipes:
                raise ValueError(f"advice[{i}] is a PathDemo: it needs an MdpRecipe (recipes[{i}]) saying which env builds its MDP")
            if a.domain is None:
                raise ValueError(f"advice[{i}] is a PathDemo without a domain; give it one (PathDemo(..., domain=...))")
            digest = mdp_digest(a.mdp)
            built = recipes[i].build()
            if mdp_digest(built) != digest:
                raise ValueError(f"advice[{i}]: {recipes[i].env_id} with {dict(recipes[i].env_kwargs)} and options "
                                 f"{recipes[i].options} builds another MDP than the demonstration's")
            items.append({
                "kind": "PathDemo", "domain": a.domain, "name": a.name, "path": a.path.tolist(),
                "low_level_steps": a.low_level_steps, "mdp": recipes[i].to_json(), "mdp_sha256": digest,
                "feature_names": None if a.mdp.feature_names is None else list(a.mdp.feature_names),
            })
        elif isinstance(a, GreedyAdvice):
            items.append({"kind": "GreedyAdvice", **a.to_json()})
        else:
            raise ValueError(f"advice[{i}] must be a PathDemo or a GreedyAdvice, got {type(a).__name__}")
    return {"format": _FORMAT, "version": _VERSION, "greedy_domain": greedy_domain,
            "greedy_feature_names": None if feature_names is None else list(feature_names), "items": items}


def advice_from_json(doc: Mapping[str, Any], source: str = "the dataset's advice") -> list[PathDemo | GreedyAdvice]:
    """The advice of a document written by :func:`advice_to_json`, PathDemo MDPs rebuilt from
    their envs and checked against the recorded digest."""
    if not isinstance(doc, Mapping) or doc.get("format") != _FORMAT:
        raise ValueError(f"{source} is not a {_FORMAT!r} document")
    if doc.get("version") != _VERSION:
        raise ValueError(f"{source} has version {doc.get('version')!r}; this hal-gym reads version {_VERSION}")
    items = doc.get("items")
    if not isinstance(items, list):
        raise ValueError(f"{source} key 'items' must be a list")
    out: list[PathDemo | GreedyAdvice] = []
    built: dict[str, TabularMDP] = {}
    for i, it in enumerate(items):
        where = f"{source} item {i}"
        kind = it.get("kind") if isinstance(it, Mapping) else None
        if kind == "GreedyAdvice":
            out.append(GreedyAdvice.from_json({k: v for k, v in it.items() if k != "kind"}, where))
        elif kind == "PathDemo":
            r = it.get("mdp")
            if not isinstance(r, Mapping) or not isinstance(r.get("env_id"), str):
                raise ValueError(f"{where}: key 'mdp' must name the env that builds its MDP")
            key = json.dumps(r, sort_keys=True)
            if key not in built:
                built[key] = MdpRecipe(r["env_id"], r.get("env_kwargs") or {}, r.get("options")).build()
            mdp = built[key]
            if it.get("mdp_sha256") not in (mdp_digest(mdp), _exact_digest(mdp)):
                raise ValueError(f"{where}: {r['env_id']} now builds another MDP than the one the demonstration was "
                                 "recorded in (its digest differs); the dataset is from another version of the env")
            try:
                out.append(PathDemo(mdp, np.asarray(it["path"], dtype=np.int64), low_level_steps=it.get("low_level_steps"),
                                    name=it.get("name", ""), domain=it.get("domain")))
            except (KeyError, TypeError, ValueError) as exc:
                raise ValueError(f"{where}: {exc}") from None
        else:
            raise ValueError(f"{where}: kind must be 'PathDemo' or 'GreedyAdvice', got {kind!r}")
    return out


# --- Minari ----------------------------------------------------------------------------------
def _episode_buffer(i: int, ep: Episode):
    from minari.data_collector import EpisodeBuffer

    return EpisodeBuffer(
        id=i, seed=ep.seed, options=None if ep.options is None else dict(ep.options),
        observations=np.asarray(ep.observations), actions=np.asarray(ep.actions), rewards=list(map(float, ep.rewards)),
        terminations=list(map(bool, ep.terminations)), truncations=list(map(bool, ep.truncations)),
        infos={k: np.asarray(v) for k, v in ep.infos.items()},
    )


def export_dataset(
    dataset_id: str, env_id: str, episodes: Sequence[Episode], *, env_kwargs: Mapping[str, Any] | None = None,
    advice: Sequence[PathDemo | GreedyAdvice] = (), recipes: Mapping[int, MdpRecipe] | None = None,
    greedy_domain: str | None = None, feature_names: Sequence[str] | None = None,
    algorithm_name: str = "synthetic expert", description: str = "", root: str | os.PathLike | None = None,
):
    """Write ``episodes`` of ``env_id`` (made with ``env_kwargs``) as the Minari dataset
    ``dataset_id``, the advice in its metadata; return the MinariDataset."""
    minari = _minari()
    import gymnasium as gym

    import hal_envs  # noqa: F401

    if not episodes:
        raise ValueError("a dataset needs at least one episode")
    doc = advice_to_json(advice, recipes or {}, greedy_domain=greedy_domain, feature_names=feature_names)
    env = gym.make(env_id, **dict(env_kwargs or {}))
    try:
        with _root(root):
            ds = minari.create_dataset_from_buffers(
                dataset_id=dataset_id, buffer=[_episode_buffer(i, e) for i, e in enumerate(episodes)], env=env,
                algorithm_name=algorithm_name, description=description or f"{algorithm_name} on {env_id}",
                code_permalink="https://github.com/hal-gym/hal-gym", author="hal-gym",
            )
            ds.storage.update_metadata({ADVICE_KEY: doc})
            return minari.load_dataset(dataset_id)
    finally:
        env.close()


def load_dataset(dataset_id: str, *, root: str | os.PathLike | None = None):
    """``minari.load_dataset`` under ``root`` (default: MINARI_DATASETS_PATH)."""
    minari = _minari()
    with _root(root):
        return minari.load_dataset(dataset_id)


def load_advice(dataset) -> list[PathDemo | GreedyAdvice]:
    """The advice a dataset written by :func:`export_dataset` carries (a MinariDataset, or
    ``(dataset_id, root)``), PathDemo MDPs rebuilt from their envs."""
    if isinstance(dataset, tuple):
        dataset = load_dataset(dataset[0], root=dataset[1])
    meta = dataset.storage.metadata
    if ADVICE_KEY not in meta:
        raise ValueError(f"dataset {meta.get('dataset_id')!r} carries no HAL advice (no metadata key {ADVICE_KEY!r})")
    return advice_from_json(meta[ADVICE_KEY], f"dataset {meta.get('dataset_id')!r}'s advice")


# --- the experts -----------------------------------------------------------------------------
def _gridworld_expert(env_id: str, *, seed: int, run: int, n_mdps: int, rooms_per_side: int, room_size: int):
    from hal_envs.gridworld import Expert, make_gridworld, true_weights
    from hal_learn.experiments.gridworld import CELL_DOMAIN, ROOM_DOMAIN, reward_seed, training_mdp_seeds

    rs = reward_seed(seed, run)
    grid = {"rooms_per_side": rooms_per_side, "room_size": room_size}
    kwargs = {**grid, "reward_seed": rs}
    episodes, advice, recipes = [], [], {}
    rooms = env_id == "hal/RoomGrid-v0"
    import gymnasium as gym

    env = gym.make(env_id, **kwargs)
    for k, mdp_seed in enumerate(training_mdp_seeds(seed, run, n_mdps)):
        ex = Expert(make_gridworld(mdp_seed, **grid), true_weights(rs))
        env.reset(options={"mdp_seed": mdp_seed})
        mdp = _tabular_mdp(env)
        path = ex.optimal_room_path if rooms else ex.trajectory
        acts = iter(actions_of_path(mdp, path).tolist())
        # observations are the state ids (obs_mode "state", the env's default)
        episodes.append(record_episode(env, lambda o, i: next(acts), options={"mdp_seed": mdp_seed}))
        # Figure 2's advice from this MDP (experiments.gridworld: the room path and as many
        # greedy choices at states of the expert's path, drawn from the same seeded generator)
        demo = PathDemo(ex.high_mdp, ex.optimal_room_path, low_level_steps=int(ex.trajectory.size - 1), name=f"mdp{k}", domain=ROOM_DOMAIN)
        recipes[len(advice)] = MdpRecipe("hal/RoomGrid-v0", kwargs, {"mdp_seed": mdp_seed})
        advice.append(demo)
        rng = np.random.default_rng([int(seed), int(run), int(k), 0xAD71CE])
        advice.extend(GreedyAdvice.from_mdp(ex.world.mdp, g.state, g.chosen) for g in ex.greedy_advice(demo.n_actions, rng))
    env.close()
    return kwargs, episodes, advice, recipes, CELL_DOMAIN, tuple(ex.world.mdp.feature_names)


def _quadruped_advice():
    from hal_learn.experiments import quadruped as q

    data = q.load_training_data()
    from hal_envs.quadruped.features import FOOTSTEP_FEATURE_NAMES

    recipes = {0: MdpRecipe("hal/BodyPath-v0", {"board": "training"})}
    return [data.body_demo, *data.corrections], recipes, q.FOOTSTEP_DOMAIN, FOOTSTEP_FEATURE_NAMES


def _quadruped_expert(env_id: str):
    import gymnasium as gym

    from hal_envs.quadruped.boards import get_board
    from hal_envs.quadruped.expert import expert_body_path, expert_crossing

    board = get_board("training")
    if env_id == "hal/BodyPath-v0":
        kwargs: dict[str, Any] = {"board": "training"}
        env = gym.make(env_id, **kwargs)
        env.reset()
        acts = iter(actions_of_path(_tabular_mdp(env), expert_body_path(board)).tolist())
        policy = lambda o, i: next(acts)  # noqa: E731
        keys: tuple[str, ...] = ()
    elif env_id == "hal/Footstep-v0":
        plan = expert_crossing(board)
        # the expert's own body path: the env's footstep MDP is then the expert's, and its
        # greedy footholds are the env's actions exactly
        kwargs = {"board": "training", "body_path": plan.body_path.tolist()}
        env = gym.make(env_id, **kwargs)
        acts = iter(plan.footstep_plan.actions.tolist())
        policy = lambda o, i: next(acts)  # noqa: E731
        keys = ("action_mask", "step")
    else:  # hal/LittleDogCrossing-v0: the expert's crossing itself (CrossingPlan.actions)
        plan = expert_crossing(board)
        # along the expert's own body path the env's candidates are the expert's, so its
        # footholds are the env's actions exactly (snapping them to the candidates of another
        # body path walked other footholds, and that crossing fell once the stance model changed)
        kwargs = {"board": "training", "body_path": plan.body_path.tolist()}
        env = gym.make(env_id, **kwargs)
        targets = iter(plan.actions.tolist())

        def policy(o, i):
            a = next(targets, None)
            if a is None:  # past the plan's end: the nominal foothold
                from hal_envs.quadruped.littledog.envs import NOMINAL_CANDIDATE

                return NOMINAL_CANDIDATE
            return int(a)
        keys = ("sim_time", "action_mask", "success")
    try:
        return kwargs, [record_episode(env, policy, info_keys=keys)]
    finally:
        env.close()


def _joints_expert():
    """The crawl gait through ``hal/LittleDogJoints-v0``'s own steps: the flat board's nominal
    crawl and the synthetic expert's footholds on the training board, one episode each."""
    import gymnasium as gym

    from hal_envs.quadruped.boards import get_board
    from hal_envs.quadruped.expert import expert_crossing
    from hal_envs.quadruped.littledog.joints_expert import JointsExpert

    kwargs: dict[str, Any] = {"board": "flat", "max_episode_steps": JOINTS_MAX_EPISODE_STEPS}
    env = gym.make("hal/LittleDogJoints-v0", **kwargs)
    keys = ("sim_time", "success", "reward_forward")
    try:
        flat = record_episode(env, JointsExpert(env), seed=0, info_keys=keys)
        training = record_episode(env, JointsExpert(env, footsteps=expert_crossing(get_board("training"))), seed=1,
                                  options={"board": "training"}, info_keys=keys)
    finally:
        env.close()
    return kwargs, [flat, training]


def export_expert(
    env_id: str, dataset_id: str | None = None, *, root: str | os.PathLike | None = None, seed: int = 0, run: int = 0,
    n_mdps: int = 5, rooms_per_side: int = 10, room_size: int = 10,
):
    """The synthetic expert's episodes of ``env_id`` with its advice, as the Minari dataset
    ``dataset_id`` (default ``hal/<Env>/expert-v0``). Gridworld ids: the ``n_mdps`` training
    MDPs of Figure 2's run ``run`` (base seed ``seed``) at the given grid size; quadruped ids:
    the training board and the shipped Table 1 advice (``hal/LittleDogJoints-v0``: the flat
    board's nominal crawl and the training board, through ``JointsExpert``)."""
    if env_id not in EXPORTABLE_ENVS:
        raise ValueError(f"no expert to export for {env_id!r}; known: {list(EXPORTABLE_ENVS)}")
    name = env_id.split("/", 1)[1].split("-v")[0]
    dataset_id = dataset_id or f"hal/{name}/expert-v0"
    if env_id in ("hal/MultiRoomGrid-v0", "hal/RoomGrid-v0"):
        if n_mdps < 1:
            raise ValueError(f"n_mdps must be >= 1, got {n_mdps}")
        kwargs, episodes, advice, recipes, domain, names = _gridworld_expert(
            env_id, seed=seed, run=run, n_mdps=n_mdps, rooms_per_side=rooms_per_side, room_size=room_size)
        return export_dataset(dataset_id, env_id, episodes, env_kwargs=kwargs, advice=advice, recipes=recipes,
                              greedy_domain=domain, feature_names=names, root=root,
                              description=f"the true-weight expert on {len(episodes)} training MDPs of Figure 2's run {run} "
                                          f"(seed {seed}), with its room paths and greedy advice")
    advice, recipes, domain, names = _quadruped_advice()
    if env_id == "hal/LittleDogJoints-v0":
        kwargs, episodes = _joints_expert()
        description = ("the crawl gait's joint targets through env.step (fast gait, 20 ms period): the flat board's nominal "
                       "crawl (seed 0) and the synthetic expert's footholds on the training board (seed 1), with the "
                       "shipped Table 1 advice (body-path demonstration, 20 footstep corrections)")
    else:
        kwargs, episodes = _quadruped_expert(env_id)
        description = ("the synthetic expert's crossing of the training board, with the shipped Table 1 advice (body-path "
                       "demonstration, 20 footstep corrections)")
    return export_dataset(dataset_id, env_id, episodes, env_kwargs=kwargs, advice=advice, recipes=recipes,
                          greedy_domain=domain, feature_names=names, root=root, description=description)
