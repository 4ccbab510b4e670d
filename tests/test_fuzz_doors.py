"""Every public door, tried with bad input (issue 17): a clear error naming the argument, or the
documented behaviour; never a crash, never silent acceptance.

One section per door. Inputs that vary are drawn by hypothesis; each assertion checks the
outcome class (the exception type and that its message names what was wrong). The catalogue
behind ``tests/doors/census.py`` counts the same doors case by case.
"""

from __future__ import annotations

import io
import json
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import given
from hypothesis import strategies as st

from hal_envs.tabular import TabularMDP, occupancy, policy_evaluation
from hal_learn.advice import GreedyAdvice, PathDemo, load_greedy_advice, save_greedy_advice

REPO_ROOT = Path(__file__).resolve().parent.parent


def chain_mdp(n: int = 6, n_features: int = 2) -> TabularMDP:
    """States 0..n-1 in a line; action 0 moves right, action 1 stays; n-1 is the goal."""
    nxt = np.array([[min(s + 1, n - 1), s] for s in range(n)])
    phi = np.arange(n * n_features, dtype=np.float64).reshape(n, n_features) % 3
    return TabularMDP.from_next_states(nxt, phi, 0, [n - 1], feature_names=[f"x{i}" for i in range(n_features)])


def chain_demo() -> PathDemo:
    return PathDemo(chain_mdp(), np.arange(6), domain="chain")


def run_python(code: str, *args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code), *args], cwd=REPO_ROOT, capture_output=True,
        text=True, timeout=timeout,
    )


# ---------------------------------------------------------------------------------------------
# Door: TabularMDP (constructor, from_next_states) and PathDemo.load (item 2)


def csr_parts(mdp: TabularMDP, a: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    m = mdp.transitions[a]
    return m.data.copy(), m.indices.copy(), m.indptr.copy()


@given(
    where=st.integers(0, 5),
    value=st.one_of(st.integers(6, 2**31 - 1), st.integers(-(2**31), -1)),
)
def test_out_of_range_column_indices_raise(where, value):
    mdp = chain_mdp()
    data, indices, indptr = csr_parts(mdp)
    indices[where] = value
    # scipy does not bounds-check a CSR built from raw arrays; the MDP's door must.
    raw = sp.csr_array((data, indices, indptr), shape=(6, 6))
    with pytest.raises(ValueError, match=r"transitions\[0\].*(indices|index)"):
        TabularMDP(transitions=(raw, mdp.transitions[1]), features=mdp.features, start=0, terminal=[5])


@pytest.mark.parametrize("kind", ["decreasing", "first", "last", "short", "float"])
def test_bad_indptr_in_a_file_raises(tmp_path, kind):
    demo = chain_demo()
    demo.save(tmp_path / "good.npz")
    arrays = dict(np.load(tmp_path / "good.npz"))
    indptr = arrays["t0_indptr"].copy()
    if kind == "decreasing":
        indptr[2], indptr[3] = indptr[3], indptr[2]
    elif kind == "first":
        indptr[0] = 1
    elif kind == "last":
        indptr[-1] = 3
    elif kind == "short":
        indptr = indptr[:-1]
    else:
        indptr = indptr.astype(np.float64)
    arrays["t0_indptr"] = indptr
    np.savez(tmp_path / "bad.npz", **arrays)
    with pytest.raises(ValueError, match=r"bad.npz.*(action 0|transitions\[0\]|'t0_indptr')"):
        PathDemo.load(tmp_path / "bad.npz")


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"features": np.array([["a", "b"]] * 6)}, "features must be a real numeric array"),
        ({"features": np.ones((6, 2)) * 1j}, "features must be a real numeric array"),
        ({"start": 1.5}, "start must be an integer state id"),
        ({"start": "0"}, "start must be an integer state id"),
        ({"terminal": [4.7]}, "terminal must be a boolean mask or integer state ids"),
        ({"terminal": [9]}, "terminal state ids must lie in"),
        ({"feature_names": "ab"}, "feature_names must be a sequence of strings"),
        ({"feature_names": ("a",)}, "feature_names has 1 names for 2"),
        ({"next_states": np.zeros((6, 2), dtype=np.int64)}, "next_states disagrees"),
        ({"next_states": np.zeros((6, 2))}, "next_states must be an integer array"),
        ({"transitions": sp.csr_array(np.eye(6))}, "transitions must be a tuple or list"),
    ],
)
def test_mdp_constructor_refuses(kwargs, match):
    mdp = chain_mdp()
    base = dict(transitions=mdp.transitions, features=mdp.features, start=0, terminal=[5])
    base.update(kwargs)
    with pytest.raises(ValueError, match=match):
        TabularMDP(**base)


def test_transitions_of_complex_or_float_index_dtype_raise():
    mdp = chain_mdp()
    data, indices, indptr = csr_parts(mdp)
    bad = sp.csr_array((data.astype(complex), indices, indptr), shape=(6, 6))
    with pytest.raises(ValueError, match=r"transitions\[0\] must hold real probabilities"):
        TabularMDP(transitions=(bad, mdp.transitions[1]), features=mdp.features, start=0, terminal=[5])


@given(value=st.one_of(st.integers(6, 10**6), st.integers(-(10**6), -1)))
def test_from_next_states_refuses_ids_outside_the_states(value):
    nxt = np.array([[min(s + 1, 5), s] for s in range(6)])
    nxt[2, 0] = value
    with pytest.raises(ValueError, match="next_states hold ids outside"):
        TabularMDP.from_next_states(nxt, np.ones((6, 2)), 0, [5])


def test_from_next_states_refuses_float_ids():
    with pytest.raises(ValueError, match="next_states must hold integer state ids"):
        TabularMDP.from_next_states(np.ones((6, 2)), np.ones((6, 2)), 0, [5])


def _crafted_demo(tmp_path: Path, index: int) -> Path:
    demo = chain_demo()
    good = tmp_path / "good.npz"
    demo.save(good)
    arrays = dict(np.load(good))
    arrays["t0_indices"] = arrays["t0_indices"].copy()
    arrays["t0_indices"][-1] = index
    evil = tmp_path / "evil.npz"
    np.savez(evil, **arrays)
    return evil


CRASHER = """
import sys
import numpy as np
from hal_envs.tabular import occupancy, policy_evaluation
from hal_learn.advice import PathDemo
demo = PathDemo.load(sys.argv[1])
m = demo.mdp
print(m.transitions[0] @ np.ones(m.n_states))
print(occupancy(m, np.zeros(m.n_states, dtype=int), 10))
print(policy_evaluation(m, np.zeros(m.n_states, dtype=int), -np.ones(m.n_states)))
"""


@pytest.mark.parametrize("index", [100_000_000, 7, -3])
def test_crafted_advice_npz_exits_with_a_python_error_not_a_signal(tmp_path, index):
    """Before the fix, a column index past the states segfaulted (rc -11) or read garbage."""
    proc = run_python(CRASHER, str(_crafted_demo(tmp_path, index)))
    assert proc.returncode == 1, f"rc {proc.returncode} (negative: killed by a signal)\n{proc.stderr}"
    last = proc.stderr.strip().splitlines()[-1]
    assert last.startswith("ValueError: PathDemo file") and "evil.npz" in last and "transitions[0]" in last


def test_in_range_but_wrong_index_is_caught_by_the_row_sums(tmp_path):
    # Index 4 is a real state but makes row 5 of action 0 hold two entries and row 4 none.
    arrays = dict(np.load(_crafted_demo(tmp_path, 5)))
    arrays["t0_indptr"] = arrays["t0_indptr"].copy()
    arrays["t0_indptr"][5] = 4
    np.savez(tmp_path / "shifted.npz", **arrays)
    with pytest.raises(ValueError, match=r"shifted.npz.*transitions\[0\] row"):
        PathDemo.load(tmp_path / "shifted.npz")


@pytest.mark.parametrize(
    "damage, match",
    [
        (lambda a: a.pop("t1_indptr"), "has no array 't1_indptr'"),
        (lambda a: a.pop("meta"), "not a PathDemo file .no meta record"),
        (lambda a: a.update(meta=np.frombuffer(b"{not json", dtype=np.uint8)), "meta record is not valid JSON"),
        (lambda a: a.update(meta=np.frombuffer(json.dumps({"format": "hal-advice", "kind": "PathDemo", "version": 2, "domain": "chain"}).encode(), dtype=np.uint8)), "no key 'n_actions'"),
        (lambda a: a.update(features=np.ones(6)), "'features' must be 2-D"),
        (lambda a: a.update(path=np.array([0, 3])), "path is not connected"),
        (lambda a: a.update(t0_data=np.full(6, 0.5)), r"transitions\[0\] row 0 sums to 0.5"),
    ],
)
def test_damaged_demo_file_names_the_file_and_the_key(tmp_path, damage, match):
    demo = chain_demo()
    demo.save(tmp_path / "good.npz")
    arrays = dict(np.load(tmp_path / "good.npz"))
    damage(arrays)
    np.savez(tmp_path / "bad.npz", **arrays)
    with pytest.raises(ValueError, match=match) as info:
        PathDemo.load(tmp_path / "bad.npz")
    assert "bad.npz" in str(info.value)


@pytest.mark.parametrize("content", [b"hello, I am text", b"", b"\x93NUMPY not a zip"])
def test_a_file_that_is_not_an_npz_is_named_as_such(tmp_path, content):
    path = tmp_path / "demo.npz"
    path.write_bytes(content)
    with pytest.raises(ValueError, match="is not an .npz archive"):
        PathDemo.load(path)


def test_pickled_arrays_are_never_loaded(tmp_path):
    arrays = {"meta": np.array([{"evil": 1}], dtype=object)}
    np.savez(tmp_path / "pickled.npz", **arrays)
    with pytest.raises(ValueError, match="cannot be read without unpickling"):
        PathDemo.load(tmp_path / "pickled.npz")


# ---------------------------------------------------------------------------------------------
# Door: greedy advice JSON (items 3 and 8)


def _advice_file(tmp_path: Path, doc: object, name: str = "advice.json") -> Path:
    path = tmp_path / name
    path.write_text(doc if isinstance(doc, str) else json.dumps(doc))
    return path


GOOD_RECORD = {"chosen": [0.0, 1.0], "alternatives": [[1.0, 0.0]]}


@pytest.mark.parametrize(
    "doc, match",
    [
        ("{not json", "is not valid JSON"),
        ("[" * 100_000 + "]" * 100_000, "nests too deeply"),
        ({"format": "hal-advice", "kind": "GreedyAdvice", "version": 1}, "has no key 'advice'"),
        ({"format": "hal-advice", "kind": "GreedyAdvice", "version": 1, "advice": {"a": 1}}, "key 'advice' must be list"),
        ({"format": "hal-advice", "kind": "GreedyAdvice", "version": 1, "advice": [{"chosen": [1.0]}]}, r"advice\[0\] has no key 'alternatives'"),
        ({"format": "hal-advice", "kind": "GreedyAdvice", "version": 1, "advice": [GOOD_RECORD, {**GOOD_RECORD, "chosen": ["x", 1]}]}, r"advice\[1\] key 'chosen' must hold numbers"),
        ({"format": "hal-advice", "kind": "GreedyAdvice", "version": 1, "advice": [{**GOOD_RECORD, "alternatives": [[1.0, 0.0], [1.0]]}]}, r"advice\[0\] key 'alternatives' must hold numbers"),
        ({"format": "hal-advice", "kind": "GreedyAdvice", "version": 1, "advice": [{**GOOD_RECORD, "state": "3"}]}, r"advice\[0\] key 'state' must be int"),
        ({"format": "hal-advice", "kind": "GreedyAdvice", "version": 1, "advice": [{**GOOD_RECORD, "chosen": [float("nan"), 1.0]}]}, "NaN or infinite"),
        ({"format": "hal-advice", "kind": "PathDemo"}, "is not a greedy advice file"),
        ([1, 2, 3], "is not a greedy advice file"),
    ],
)
def test_malformed_advice_json_names_the_file_and_the_key(tmp_path, doc, match):
    path = _advice_file(tmp_path, doc)
    with pytest.raises(ValueError, match=match) as info:
        load_greedy_advice(path)
    assert "advice.json" in str(info.value)


@given(
    record=st.dictionaries(
        st.sampled_from(["chosen", "alternatives", "state", "margins", "alternative_states", "chosen_state"]),
        st.recursive(
            st.none() | st.booleans() | st.integers(-3, 3) | st.floats(allow_nan=True) | st.text(max_size=3),
            lambda inner: st.lists(inner, max_size=3),
            max_leaves=6,
        ),
        max_size=6,
    )
)
def test_random_advice_records_load_or_raise_a_value_error(record):
    """Whatever a record holds, loading gives GreedyAdvice or a ValueError naming the record."""
    doc = {"format": "hal-advice", "kind": "GreedyAdvice", "version": 1, "advice": [record]}
    buf = io.BytesIO(json.dumps(doc).encode())
    path = Path(f"/tmp/hal-fuzz-advice-{abs(hash(buf.getvalue())) % 10**8}.json")
    path.write_bytes(buf.getvalue())
    try:
        try:
            (advice,) = load_greedy_advice(path)
        except ValueError as exc:
            assert str(path) in str(exc) and "advice[0]" in str(exc)
        else:
            assert isinstance(advice, GreedyAdvice) and np.all(np.isfinite(advice.alternatives))
    finally:
        path.unlink()


def test_saved_advice_round_trips(tmp_path):
    advice = [GreedyAdvice(chosen=[0.0, 1.0], alternatives=[[1.0, 0.0], [0.5, 0.5]], state=3, margins=[1.0, 0.5])]
    save_greedy_advice(tmp_path / "a.json", advice, domain="test", feature_names=("x", "y"))
    (back,) = load_greedy_advice(tmp_path / "a.json")
    assert np.array_equal(back.alternatives, advice[0].alternatives) and back.state == 3
    assert np.array_equal(back.margins, advice[0].margins)


def test_mdp_checks_leave_valid_mdps_alone():
    mdp = chain_mdp()
    again = TabularMDP(transitions=mdp.transitions, features=mdp.features, start=0, terminal=[5], next_states=mdp.next_states)
    assert np.array_equal(again.next_states, mdp.next_states)
    assert occupancy(again, np.zeros(6, dtype=int), 10).sum() == pytest.approx(6.0)
    assert policy_evaluation(again, np.zeros(6, dtype=int), -np.ones(6))[0] == -6.0


# ---------------------------------------------------------------------------------------------
# Door: whose advice is it? Domain, feature names and format version (item 3)


def _gridworld_advice(tmp_path: Path) -> Path:
    from hal_envs.gridworld import Expert, make_gridworld
    from hal_learn.experiments.gridworld import CELL_DOMAIN

    world = make_gridworld(3, rooms_per_side=3, room_size=5)
    ex = Expert(world, -np.ones(world.mdp.n_features))
    rng = np.random.default_rng(0)
    advice = [GreedyAdvice.from_mdp(world.mdp, g.state, g.chosen) for g in ex.greedy_advice(5, rng)]
    path = tmp_path / "gridworld-advice.json"
    save_greedy_advice(path, advice, domain=CELL_DOMAIN, feature_names=world.mdp.feature_names)
    return path


def test_gridworld_advice_is_refused_as_footstep_advice_by_the_cli(tmp_path):
    """Both have 40 features; before, Table 1 learned from it and crossed."""
    from hal_learn.cli import main

    with pytest.raises(SystemExit, match="holds 'gridworld' advice, expected 'quadruped-footstep' advice"):
        main(["quadruped", "table1", "--quick", "--footstep-advice", str(_gridworld_advice(tmp_path)),
              "--out", str(tmp_path / "lb"), "--backend", "inline", "--no-progress"])
    assert not (tmp_path / "lb").exists()


def test_swapped_or_foreign_demo_is_refused(tmp_path):
    from hal_envs.quadruped.features import FOOTSTEP_FEATURE_NAMES
    from hal_learn.experiments import quadruped as q

    demo_path = tmp_path / "chain.npz"
    chain_demo().save(demo_path)
    with pytest.raises(ValueError, match="holds 'chain' advice, expected 'quadruped-body' advice"):
        PathDemo.load(demo_path, domain=q.BODY_DOMAIN)
    with pytest.raises(ValueError, match="has 2 features, expected 40"):
        PathDemo.load(demo_path, feature_names=FOOTSTEP_FEATURE_NAMES)
    with pytest.raises(ValueError, match="names feature 0 'x0', expected 'y'"):
        PathDemo.load(demo_path, feature_names=("y", "x1"))
    assert PathDemo.load(demo_path, domain="chain", feature_names=("x0", "x1")).domain == "chain"


@pytest.mark.parametrize(
    "edit, kwargs, match",
    [
        (lambda d: d.update(version=3), {}, r"key 'version' is 3 \(written by a newer hal-gym\?\)"),
        (lambda d: d.update(version="2"), {}, "key 'version' must be int"),
        (lambda d: d.pop("domain"), {}, "has no key 'domain'"),
        (lambda d: d.update(domain=""), {}, "key 'domain' is empty"),
        (lambda d: (d.pop("domain"), d.update(version=1)), {"domain": "test"}, "does not say its domain .format version 1."),
        (lambda d: d.update(feature_names=["x", "z"]), {"feature_names": ("x", "y")}, "names feature 1 'z', expected 'y'"),
        (lambda d: d.update(feature_names=["x", "y", "z"]), {}, r"advice\[0\] has 2 features; the file names 3"),
        (lambda d: d.update(domain="gridworld"), {"domain": "test"}, "holds 'gridworld' advice, expected 'test'"),
    ],
)
def test_advice_file_version_and_domain_are_checked(tmp_path, edit, kwargs, match):
    path = tmp_path / "a.json"
    save_greedy_advice(path, [GreedyAdvice(chosen=[0.0, 1.0], alternatives=[[1.0, 0.0]])], domain="test", feature_names=("x", "y"))
    doc = json.loads(path.read_text())
    edit(doc)
    path.write_text(json.dumps(doc))
    with pytest.raises(ValueError, match=match):
        load_greedy_advice(path, **kwargs)


def test_version_1_files_still_load_without_a_domain_check(tmp_path):
    path = tmp_path / "v1.json"
    path.write_text(json.dumps({"format": "hal-advice", "kind": "GreedyAdvice", "version": 1, "feature_names": None, "advice": [GOOD_RECORD]}))
    (advice,) = load_greedy_advice(path)
    assert advice.n_features == 2


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda p: save_greedy_advice(p, [], domain="", feature_names=()), "domain must be a non-empty string"),
        (lambda p: save_greedy_advice(p, [GreedyAdvice(chosen=[0.0], alternatives=[[1.0]])], domain="t", feature_names=("a", "b")), "feature_names has 2 names"),
        (lambda p: save_greedy_advice(p, [GreedyAdvice(chosen=[0.0], alternatives=[[1.0]])], domain="t", feature_names="a"), "feature_names must be a sequence of strings"),
        (lambda p: PathDemo(chain_mdp(), np.arange(6)).save(p.with_suffix(".npz")), "needs a domain to be saved"),
    ],
)
def test_saving_advice_requires_its_domain_and_names(tmp_path, call, match):
    with pytest.raises(ValueError, match=match):
        call(tmp_path / "a.json")


def test_the_shipped_quadruped_advice_is_in_the_current_format():
    from hal_learn.advice import FORMAT_VERSION
    from hal_learn.experiments import quadruped as q

    doc = json.loads((REPO_ROOT / q.DEFAULT_ADVICE_DIR / q.CORRECTIONS_FILE).read_text())
    assert (doc["version"], doc["domain"]) == (FORMAT_VERSION, q.FOOTSTEP_DOMAIN)
    data = q.load_training_data(REPO_ROOT / q.DEFAULT_ADVICE_DIR / q.BODY_DEMO_FILE, REPO_ROOT / q.DEFAULT_ADVICE_DIR / q.CORRECTIONS_FILE)
    assert data.body_demo.domain == q.BODY_DOMAIN and len(data.corrections) == q.N_CORRECTIONS


# ---------------------------------------------------------------------------------------------
# Door: every env's step/reset/action contract (items 6, 7, 8 and 9's premature step)

import gymnasium as gym  # noqa: E402

import hal_envs  # noqa: E402,F401  (registers the ids)

GRID_SMALL = {"rooms_per_side": 3, "room_size": 5}
ALL_IDS = ("hal/MultiRoomGrid-v0", "hal/RoomGrid-v0", "hal/BodyPath-v0", "hal/Footstep-v0",
           "hal/LittleDogCrossing-v0", "hal/LittleDogJoints-v0")
DISCRETE_IDS = ALL_IDS[:5]
_ENV_KWARGS = {
    "hal/MultiRoomGrid-v0": GRID_SMALL,
    "hal/RoomGrid-v0": GRID_SMALL,
    "hal/BodyPath-v0": {},
    "hal/Footstep-v0": {},
    "hal/LittleDogCrossing-v0": {"board": "flat"},
    "hal/LittleDogJoints-v0": {},
}
_RAW: dict[str, gym.Env] = {}


def raw_env(env_id: str) -> gym.Env:
    """The env class itself, without gym.make's wrappers (one instance per id, reset here)."""
    if env_id not in _RAW:
        _RAW[env_id] = gym.make(env_id, **_ENV_KWARGS[env_id]).unwrapped
    return _RAW[env_id]


def fresh_raw(env_id: str, **kwargs) -> gym.Env:
    return gym.make(env_id, **{**_ENV_KWARGS[env_id], **kwargs}).unwrapped


@pytest.mark.parametrize("env_id", ALL_IDS)
def test_raw_class_refuses_step_before_reset(env_id):
    """seals' test_premature_step, on the classes themselves (not only through OrderEnforcing)."""
    env = fresh_raw(env_id)
    with pytest.raises(gym.error.ResetNeeded, match="call reset.. before step"):
        env.step(env.action_space.sample())


def _end_an_episode(env_id: str) -> tuple[gym.Env, dict]:
    """An env whose episode has just ended, and the last step's info."""
    if env_id == "hal/MultiRoomGrid-v0":
        env = fresh_raw(env_id, start=(1, 1), goal=(1, 2))
        env.reset()
        out = env.step(1)  # RIGHT onto the goal
    elif env_id == "hal/RoomGrid-v0":
        env = fresh_raw(env_id, start=(1, 1), goal=(1, 7))
        env.reset()
        out = env.step(1)  # RIGHT into the goal room
    elif env_id == "hal/BodyPath-v0":
        from hal_envs.quadruped.bodypath import plan_body_path

        env = raw_env(env_id)
        env.reset()
        states = plan_body_path(env.board, env.weights)
        for u, v in zip(states[:-1], states[1:]):
            out = env.step(int(np.flatnonzero(env.mdp.next_states[u] == v)[0]))
    elif env_id == "hal/Footstep-v0":
        env = raw_env(env_id)
        _, info = env.reset()
        out = env.step(int(np.flatnonzero(info["action_mask"] == 0)[0]))  # a masked foothold
    elif env_id == "hal/LittleDogCrossing-v0":
        env = fresh_raw(env_id, time_limit=0.2)
        env.reset()
        out = env.step(24)  # one footstep takes longer than the time limit: truncated
    else:
        env = raw_env(env_id)
        env.reset(seed=0)
        env.sim.data.qvel[6:] = 1e6  # a blow-up: numerical_instability truncation
        out = env.step(env.stance_action())
    assert out[2] or out[3], f"{env_id}: the episode did not end"
    return env, out[4]


@pytest.mark.parametrize("env_id", ALL_IDS)
def test_episodes_that_ended_stay_ended_until_reset(env_id):
    env, _ = _end_an_episode(env_id)
    for _ in range(3):  # before the fix, a fallen LittleDog said terminated=False 4 steps in 5
        with pytest.raises(gym.error.ResetNeeded, match="episode has ended"):
            env.step(env.action_space.sample())
    env.reset()
    env.step(env.action_space.sample())  # a new episode runs


@pytest.mark.parametrize("env_id", DISCRETE_IDS)
@pytest.mark.parametrize(
    "action",
    [1.7, 1.0, np.float32(2.0), "1", True, np.bool_(False), None, np.array([1]), np.array([[1]]), -1, 49, 10**12, [1], 1 + 0j],
    ids=repr,
)
def test_discrete_envs_refuse_non_integer_actions(env_id, action):
    env = raw_env(env_id)
    env.reset()
    if isinstance(action, int) and not isinstance(action, bool) and 0 <= action < env.action_space.n:
        pytest.skip("a valid action for this env")
    with pytest.raises(ValueError, match=r"action must be an integer in Discrete"):
        env.step(action)


@given(a=st.floats(allow_nan=True, allow_infinity=True).filter(lambda x: x != int(x) if np.isfinite(x) else True))
def test_gridworld_refuses_every_non_integral_float(a):
    env = raw_env("hal/MultiRoomGrid-v0")
    env.reset()
    with pytest.raises(ValueError, match=r"Discrete\(4\)"):
        env.step(a)


@pytest.mark.parametrize("env_id", DISCRETE_IDS)
def test_discrete_envs_take_numpy_and_0d_integer_actions(env_id):
    env = raw_env(env_id)
    env.reset()
    for action in (np.int64(0), np.array(0), np.uint8(0)):
        env.reset()
        env.step(action)


@pytest.mark.parametrize(
    "action, match",
    [
        (np.full(12, np.nan), "must be finite"),
        (np.r_[np.zeros(11), np.inf], "must be finite"),
        (np.r_[-np.inf, np.zeros(11)], "must be finite"),
        (np.zeros((12, 1)), r"must have shape \(12,\)"),
        (np.zeros((3, 4)), r"must have shape \(12,\)"),
        (np.zeros(11), r"must have shape \(12,\)"),
        (np.zeros(()), r"must have shape \(12,\)"),
        (None, "must be a real array"),
        ("0.5", "must be a real array"),
        (["0.1"] * 12, "must be a real array"),
        (np.zeros(12, dtype=bool), "must be a real array"),
        ([[0.0] * 12, [0.0]], "must be a real array"),
    ],
)
def test_joints_env_refuses_bad_actions(action, match):
    env = raw_env("hal/LittleDogJoints-v0")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=f"LittleDogJointsEnv: action {match}|LittleDogJointsEnv: action.*{match}"):
        env.step(action)


@given(scale=st.floats(1.0, 1e30), sign=st.sampled_from([-1.0, 1.0]), k=st.integers(0, 11))
def test_joints_env_clips_finite_out_of_range_actions(scale, sign, k):
    """The one documented rule: finite values beyond [-1, 1] act as the bound."""
    env = raw_env("hal/LittleDogJoints-v0")
    base = env.stance_action().astype(np.float64)
    wild = base.copy()
    wild[k] = sign * scale
    clipped = np.clip(wild, -1.0, 1.0)
    env.reset(seed=5)
    a = env.step(wild)
    env.reset(seed=5)
    b = env.step(clipped)
    np.testing.assert_array_equal(a[0], b[0])
    assert a[1] == b[1]


@pytest.mark.parametrize("env_id", ALL_IDS)
def test_unknown_reset_options_are_refused(env_id):
    env = raw_env(env_id)
    with pytest.raises(ValueError, match=r"unknown reset options \['colour'\]"):
        env.reset(options={"colour": "red"})
    env.reset(options={})  # an empty dict is no option


@pytest.mark.parametrize(
    "env_id, kwargs, match",
    [
        ("hal/MultiRoomGrid-v0", {"mdp_seed": -1}, "mdp_seed must be a non-negative integer"),
        ("hal/MultiRoomGrid-v0", {"reward_seed": -3}, "reward_seed must be a non-negative integer"),
        ("hal/MultiRoomGrid-v0", {"world_seed": 2.5}, "world_seed must be a non-negative integer"),
        ("hal/RoomGrid-v0", {"mdp_seed": True}, "mdp_seed must be a non-negative integer"),
        ("hal/LittleDogCrossing-v0", {"time_limit": float("nan")}, "time_limit must be a finite number"),
        ("hal/LittleDogCrossing-v0", {"time_limit": float("inf")}, "time_limit must be a finite number"),
        ("hal/LittleDogCrossing-v0", {"time_limit": "60"}, "time_limit must be a finite number"),
    ],
)
def test_bad_env_arguments_name_the_argument(env_id, kwargs, match):
    with pytest.raises(ValueError, match=match):
        gym.make(env_id, **{**_ENV_KWARGS[env_id], **kwargs})


def test_negative_mdp_seed_in_reset_options_is_named():
    env = raw_env("hal/MultiRoomGrid-v0")
    with pytest.raises(ValueError, match=r"options\['mdp_seed'\] must be a non-negative integer, got -1"):
        env.reset(options={"mdp_seed": -1})


# ---------------------------------------------------------------------------------------------
# Door: leaderboard names (item 5) and leaderboard JSON (item 8)


@pytest.mark.parametrize(
    "name",
    ["gridworld-fig2b-/../../outside/evil", "../gridworld-fig2b", "gridworld-fig2b/../x", "gridworld-fig2b-",
     "gridworld-fig2b-signfree-trajectory-advice", "gridworld-fig2d", "/etc/passwd", "", "littledog-table1/.."],
)
def test_leaderboard_names_outside_the_known_benchmarks_are_refused(tmp_path, name, capsys):
    from hal_learn.cli import main

    with pytest.raises(SystemExit, match="unknown leaderboard"):
        main(["leaderboard", name, "--out", str(tmp_path / "lb")])
    assert not (tmp_path / "outside").exists() and not (tmp_path / "lb").exists()


@given(name=st.text(max_size=40))
def test_only_known_names_become_file_names(name):
    from hal_learn.experiments.leaderboard import check_benchmark_name, rows_path

    try:
        check_benchmark_name(name)
    except ValueError:
        with pytest.raises(ValueError, match="unknown leaderboard"):
            rows_path(Path("leaderboards"), name)
    else:
        assert "/" not in name and ".." not in name and rows_path(Path("lb"), name).parent == Path("lb")


@pytest.mark.parametrize("name", ["gridworld-fig2b", "gridworld-fig2c-trajectory-advice-signfree", "gridworld-fig2b-signfree-grid3x5", "littledog-table1", "sb3"])
def test_known_names_pass(name):
    from hal_learn.experiments.leaderboard import check_benchmark_name

    assert check_benchmark_name(name) == name


# The forged values overflow numpy's mean by design (its RuntimeWarning is the overflow itself);
# what the test asserts is the clear error that follows it, and that nothing is written.
@pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning")
def test_a_forged_overflowing_row_cannot_write_non_standard_json(tmp_path):
    import sys as _sys

    _sys.path.insert(0, str(REPO_ROOT / "tests"))
    from _kill_writers_cases import _fig2_rows

    from hal_learn.experiments.leaderboard import build_fig2

    rows = _fig2_rows(0)
    for r in rows.values():
        if r["kwargs"]["method"] == "hal":
            r["result"]["suboptimality"] = 1e308  # the mean over runs overflows to inf
    with pytest.raises(ValueError, match="leaderboard 'gridworld-fig2b' holds a number that is not finite"):
        build_fig2("gridworld-fig2b", rows, tmp_path)
    assert not (tmp_path / "gridworld-fig2b.json").exists()


# ---------------------------------------------------------------------------------------------
# Door: learners and planners (item 8)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"c_low": 1e300}, "c_low must be at most 1e\\+08"),
        ({"c_high": 1e12}, "c_high must be at most 1e\\+08"),
        ({"c_low": float("nan")}, "c_low must be a positive number"),
        ({"c_low": "1"}, "c_low must be a number"),
        ({"c_low": 0.0}, "c_low must be a positive number"),
        ({"loss_scale": float("nan")}, "loss_scale must be a finite number"),
        ({"tol": -1.0}, "tol must be a finite number"),
        ({"max_iter": 2.5}, "max_iter must be an integer"),
        ({"max_iter": True}, "max_iter must be an integer"),
    ],
)
def test_hal_refuses_bad_settings_before_any_solve(kwargs, match):
    from hal_learn import HAL

    with pytest.raises(ValueError, match=match):
        HAL(**kwargs)


def test_derived_high_penalty_is_bounded_too():
    from hal_learn import HAL

    demo = PathDemo(chain_mdp(), np.arange(6), low_level_steps=500)  # t = 100
    with pytest.raises(ValueError, match="C_h = level_ratio \\* c_low"):
        HAL(mode="high", c_low=1e7).fit([demo])


def test_flat_refuses_huge_c():
    from hal_learn import FlatApprenticeship

    with pytest.raises(ValueError, match="c must be at most"):
        FlatApprenticeship(c=1e300)


@pytest.mark.parametrize(
    "planner_out, match",
    [
        (lambda mdp, path: (path, float("nan")), "returned the loss nan"),
        (lambda mdp, path: (path, -1.0), "returned the loss -1.0"),
        (lambda mdp, path: (path, "big"), "loss that is not a number"),
        (lambda mdp, path: (np.array([0, 2]), 0.0), "is not connected"),
        (lambda mdp, path: (np.array([0, 1, 99]), 0.0), "leaves the MDP"),
        (lambda mdp, path: (path[:3], 0.0), "from state 0 to 2; it must run from"),
    ],
)
def test_a_planner_of_the_callers_is_checked_at_the_door(planner_out, match):
    """Before, a planner returning a NaN loss let HAL 'converge' with w = 0."""
    from hal_learn import HAL

    def planner(mdp, reward, expert_path, loss_scale):
        return planner_out(mdp, np.asarray(expert_path))

    with pytest.raises(ValueError, match=match):
        HAL(mode="high", planner=planner).fit([PathDemo(chain_mdp(), np.arange(6))])


# ---------------------------------------------------------------------------------------------
# Door: the command line (item 8)


def test_negative_seed_is_refused_before_a_sweep_starts(tmp_path, capsys):
    from hal_learn.cli import main

    for argv in (["gridworld", "fig2b", "--quick", "--seed", "-1"], ["gridworld", "demo", "--seed", "-1"], ["gridworld", "fig2c", "--seed", "x"]):
        with pytest.raises(SystemExit) as info:
            main([*argv, "--out", str(tmp_path / "o")])
        assert info.value.code == 2
        assert "argument --seed: must be a non-negative integer" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


INTERRUPTED = """
import os, signal, sys, threading
from hal_learn.runner import Job, run_sweep
jobs = [Job(f"s/x={i}", "_runner_jobs:slow", {"x": i, "delay": 0.5}) for i in range(8)]
threading.Timer(1.5, lambda: os.kill(os.getpid(), signal.SIGINT)).start()
run_sweep(jobs, sys.argv[1], backend="inline", progress=False)
"""


def test_ctrl_c_message_names_the_resume_flag(tmp_path):
    env = {"PYTHONPATH": f"{REPO_ROOT}:{REPO_ROOT / 'tests'}"}
    import os

    # SIGINT at its default, as in a terminal (a background test run inherits it ignored).
    proc = subprocess.run([sys.executable, "-c", INTERRUPTED, str(tmp_path / "r.rows.jsonl")], cwd=REPO_ROOT,
                          capture_output=True, text=True, timeout=120, env={**os.environ, **env},
                          preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    assert proc.returncode != 0
    assert "rerun with resume=True (--resume on the hal command line)" in proc.stderr


# ---------------------------------------------------------------------------------------------
# Door: the evaluator (item 9): a policy that does not arrive never scores better than arriving


def test_truncated_gridworld_episode_never_beats_arriving():
    """The issue's case, made small: cut short, a good policy's return is above V* (fewer costs
    paid), which scored a negative suboptimality at 0% success."""
    import dataclasses

    from hal_envs.gridworld import flat_plan
    from hal_learn.evaluate import PathPolicy, evaluate

    problems = [dataclasses.replace(p, max_episode_steps=10) for p in _small_problems()]
    true_w = PathPolicy(lambda env: flat_plan(env.world, env.w), name="optimal")
    rep = evaluate(true_w, problems)
    assert rep.success_rate == 0
    for e in rep.episodes:
        assert e.true_return > e.v_star  # the old score: better than optimal
        # Now: the 10 optimal steps plus the optimal rest is exactly V*, never above.
        assert e.scored_return == pytest.approx(e.v_star) and e.suboptimality == pytest.approx(0.0, abs=1e-12)
    arriving = evaluate(true_w, _small_problems())
    assert arriving.success_rate == 1 and arriving.suboptimality == pytest.approx(0.0, abs=1e-12)


@given(steps=st.integers(40, 120))
def test_any_step_limit_scores_a_failure_at_or_below_v_star(steps):
    import dataclasses

    from hal_envs.gridworld import flat_plan
    from hal_learn.evaluate import PathPolicy, evaluate

    problems = [dataclasses.replace(p, max_episode_steps=steps) for p in _small_problems()]
    rep = evaluate(PathPolicy(lambda env: flat_plan(env.world, -np.ones(40)), name="w=-1"), problems)
    for e in rep.episodes:
        v = e.true_return if e.success else e.scored_return
        assert v <= e.v_star + 1e-9 or e.success


_PROBLEMS: list = []


def _small_problems():
    from hal_learn.experiments import sb3 as h

    if not _PROBLEMS:
        _PROBLEMS.extend(h.gridworld_problems(holdout=2))
    return _PROBLEMS


def test_default_step_limit_leaves_room_for_the_optimal_path_on_the_paper_grid():
    from hal_learn.experiments import sb3 as h

    grid = {"rooms_per_side": 10, "room_size": 10}
    (p,) = h.gridworld_problems(holdout=1, grid=grid)
    assert p.max_episode_steps >= 6 * 216
    with pytest.raises(ValueError, match="shorter than the optimal path"):
        h.gridworld_problems(holdout=1, grid=grid, max_episode_steps=200)


def test_footstep_failure_is_charged_the_rest_of_the_reference_plan():
    from hal_learn.evaluate import evaluate
    from hal_learn.experiments import sb3 as h

    class Quit:
        def start_episode(self, env):
            self.env = env

        def predict(self, obs, state=None, episode_start=None, deterministic=False):
            return np.int64(np.flatnonzero(self.env.unwrapped._mask == 0)[0]), None

    problems = h.footstep_problems(("training",))
    (e,) = evaluate(Quit(), problems, success=h.footstep_success).episodes
    assert not e.success and e.true_return == -10.0 > e.v_star  # the old score was -0.96
    assert e.scored_return == pytest.approx(e.v_star - 10.0) and e.suboptimality > 0


# ---------------------------------------------------------------------------------------------
# The census: every catalogued bad input gives a clear error or documented behaviour


def test_census_of_every_door_has_no_unclear_silent_or_crashing_case():
    proc = subprocess.run([sys.executable, str(REPO_ROOT / "tests" / "doors" / "census.py")], cwd=REPO_ROOT,
                          capture_output=True, text=True, timeout=1200)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-2000:]
    last = proc.stdout.strip().splitlines()
    total = next(line for line in last if line.startswith("| all doors"))
    cells = [c.strip() for c in total.strip("|").split("|")]
    assert int(cells[2]) >= 250 and cells[5:] == ["0", "0", "0"], total
