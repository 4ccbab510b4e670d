"""Every public door, tried with bad input (issue 17): a clear error naming the argument, or the
documented behaviour; never a crash, never silent acceptance.

One section per door. Inputs that vary are drawn by hypothesis; each assertion checks the
outcome class (the exception type and that its message names what was wrong). The catalogue
behind ``tests/doors/census.py`` counts the same doors case by case.
"""

from __future__ import annotations

import io
import json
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
