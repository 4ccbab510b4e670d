"""The catalogue of bad inputs behind ``tests/doors/census.py``: one :class:`Case` per input, per
public door (issue 17).

A case runs its input through the door in a scratch folder and either raises (the outcome is
then judged by ``expect``, a regex the message must match, and ``errors``, the exception types
a clear error has) or returns. A case that returns is *documented behaviour* only if it says
so (``documented=True``: the behaviour the env or function documents, e.g. clipping an
out-of-range continuous action); otherwise it was silent acceptance. A case may also raise
:class:`Accepted` itself when the door let damage through (a folder moved aside, a file
written outside ``leaderboards/``).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

REPO_ROOT = Path(__file__).resolve().parents[2]
TESTS_DIR = REPO_ROOT / "tests"


class Accepted(Exception):
    """Raised by a case when the door accepted the input (or let damage through) silently."""


@dataclass(frozen=True)
class Case:
    door: str
    """The public door, e.g. ``"PathDemo.load"``."""
    name: str
    """What is wrong with the input."""
    run: Callable[[Path], object]
    """Runs the input through the door, in the given scratch folder."""
    expect: str = ""
    """Regex a clear error's message must match (it names the argument or the file and key)."""
    errors: tuple[type, ...] = (ValueError,)
    """Exception types of a clear error (names resolved lazily: see ``_types``)."""
    documented: bool = False
    """True when returning normally is the documented behaviour."""
    item: int = 0
    """The issue's item number the case belongs to."""
    extra: dict = field(default_factory=dict)


CASES: list[Case] = []


def case(door: str, name: str, expect: str = "", *, errors: tuple | None = None, documented: bool = False, item: int = 0):
    def deco(fn: Callable[[Path], object]) -> Callable[[Path], object]:
        CASES.append(Case(door, name, fn, expect, errors or (ValueError,), documented, item))
        return fn

    return deco


def add(door: str, name: str, fn: Callable[[Path], object], expect: str = "", *, errors: tuple | None = None,
        documented: bool = False, item: int = 0) -> None:
    CASES.append(Case(door, name, fn, expect, errors or (ValueError,), documented, item))


# --- shared fixtures (built once per worker process) -------------------------------------------

_CACHE: dict = {}


def chain_mdp(n: int = 6):
    from hal_envs.tabular import TabularMDP

    nxt = np.array([[min(s + 1, n - 1), s] for s in range(n)])
    phi = (np.arange(2 * n, dtype=np.float64).reshape(n, 2) % 3)
    return TabularMDP.from_next_states(nxt, phi, 0, [n - 1], feature_names=["x0", "x1"])


def chain_demo():
    from hal_learn.advice import PathDemo

    return PathDemo(chain_mdp(), np.arange(6), domain="chain")


def demo_arrays(tmp: Path) -> dict:
    chain_demo().save(tmp / "good.npz")
    return dict(np.load(tmp / "good.npz"))


def load_damaged_demo(tmp: Path, edit: Callable[[dict], object]) -> object:
    from hal_learn.advice import PathDemo

    arrays = demo_arrays(tmp)
    edit(arrays)
    np.savez(tmp / "bad.npz", **arrays)
    return PathDemo.load(tmp / "bad.npz")


def crash_probe(tmp: Path, edit: Callable[[dict], object]) -> object:
    """Load a damaged demo and use it the way the learners do (the segfault of item 2)."""
    from hal_envs.tabular import occupancy, policy_evaluation
    from hal_learn.advice import PathDemo

    arrays = demo_arrays(tmp)
    edit(arrays)
    np.savez(tmp / "bad.npz", **arrays)
    demo = PathDemo.load(tmp / "bad.npz")
    m = demo.mdp
    m.transitions[0] @ np.ones(m.n_states)
    occupancy(m, np.zeros(m.n_states, dtype=int), 10)
    policy_evaluation(m, np.zeros(m.n_states, dtype=int), -np.ones(m.n_states))
    return demo


def setitem(key: str, value_fn: Callable[[dict], object]) -> Callable[[dict], None]:
    def edit(arrays: dict) -> None:
        arrays[key] = value_fn(arrays)

    return edit


def set_index(key: str, i: int, value: int) -> Callable[[dict], None]:
    def edit(arrays: dict) -> None:
        a = arrays[key].copy()
        a[i] = value
        arrays[key] = a

    return edit


def env(env_id: str, **kwargs):
    import gymnasium as gym

    import hal_envs  # noqa: F401

    key = (env_id, tuple(sorted(kwargs.items())))
    if key not in _CACHE:
        _CACHE[key] = gym.make(env_id, **{**DEFAULT_KWARGS[env_id], **kwargs}).unwrapped
    return _CACHE[key]


DEFAULT_KWARGS = {
    "hal/MultiRoomGrid-v0": {"rooms_per_side": 3, "room_size": 5},
    "hal/RoomGrid-v0": {"rooms_per_side": 3, "room_size": 5},
    "hal/BodyPath-v0": {},
    "hal/Footstep-v0": {},
    "hal/LittleDogCrossing-v0": {"board": "flat"},
    "hal/LittleDogJoints-v0": {},
}
ENV_IDS = tuple(DEFAULT_KWARGS)


def greedy_file(tmp: Path, doc: object, name: str = "advice.json") -> Path:
    path = tmp / name
    path.write_text(doc if isinstance(doc, str) else json.dumps(doc))
    return path


GOOD = {"chosen": [0.0, 1.0], "alternatives": [[1.0, 0.0]]}


def v2(**extra) -> dict:
    doc = {"format": "hal-advice", "kind": "GreedyAdvice", "version": 2, "domain": "test", "feature_names": ["x", "y"], "advice": [GOOD]}
    doc.update(extra)
    return doc


def load_greedy(tmp: Path, doc: object, **kwargs) -> object:
    from hal_learn.advice import load_greedy_advice

    return load_greedy_advice(greedy_file(tmp, doc), **kwargs)


def sweep(tmp: Path, target: Path, **kwargs) -> object:
    from hal_learn.runner import Job, run_sweep

    sys.path.insert(0, str(TESTS_DIR))
    before = sorted(p.name for p in tmp.iterdir())
    try:
        return run_sweep([Job("a", "_runner_jobs:square", {"x": 1})], target, backend="inline", progress=False, **kwargs)
    finally:
        after = sorted(p.name for p in tmp.iterdir())
        moved = [n for n in after if n.endswith(".bak")]
        if moved or (set(before) - set(after)):
            raise Accepted(f"the sweep moved {moved or sorted(set(before) - set(after))}")


def cli(argv: list[str]) -> object:
    from hal_learn.cli import main

    return main(argv)


def cli_subprocess(argv: list[str], tmp: Path) -> object:
    """The CLI in a fresh process: usage errors exit 2 with 'error:' on stderr."""
    proc = subprocess.run([sys.executable, "-m", "hal_learn.cli", *argv], cwd=tmp, capture_output=True, text=True,
                          timeout=300, env={**os.environ, "PYTHONPATH": str(REPO_ROOT)})
    if proc.returncode == 0:
        return proc
    raise SystemExit(proc.stderr.strip().splitlines()[-1] if proc.stderr.strip() else f"rc {proc.returncode}")


# =================================================================================================
# Item 1: run_sweep's results path

def _results_dir(tmp: Path) -> object:
    (tmp / "venv" / "bin").mkdir(parents=True)
    (tmp / "venv" / "bin" / "python").write_text("x")
    return sweep(tmp, tmp / "venv")


add("run_sweep results path", "a directory (a venv)", _results_dir, "is a directory.*nothing was moved", item=1)
add("run_sweep results path", "a directory, resume=True", lambda t: (t.joinpath("d").mkdir(), sweep(t, t / "d", resume=True)), "is a directory", item=1)
add("run_sweep results path", "a symlink to a directory", lambda t: (t.joinpath("d").mkdir(), os.symlink(t / "d", t / "l.jsonl"), sweep(t, t / "l.jsonl")), "is a directory", item=1)
add("run_sweep results path", "name without .jsonl", lambda t: sweep(t, t / "results.txt"), "must be a JSON-lines rows file", item=1)
add("run_sweep results path", "name without a suffix", lambda t: sweep(t, t / "results"), "must be a JSON-lines rows file", item=1)
add("run_sweep results path", "a text file named .jsonl", lambda t: (t.joinpath("n.jsonl").write_text("notes\nmore\n"), sweep(t, t / "n.jsonl")), "not a JSON object row", item=1)
add("run_sweep results path", "a one-line text file named .jsonl", lambda t: (t.joinpath("n.jsonl").write_text("notes\n"), sweep(t, t / "n.jsonl")), "not a rows file", item=1)
add("run_sweep results path", "JSON lines without ids", lambda t: (t.joinpath("n.jsonl").write_text('{"a": 1}\n'), sweep(t, t / "n.jsonl")), "no string 'id'", item=1)
add("run_sweep results path", "JSON lines without ids, resume=True", lambda t: (t.joinpath("n.jsonl").write_text('{"a": 1}\n'), sweep(t, t / "n.jsonl", resume=True)), "no string 'id'", item=1)


# =================================================================================================
# Item 2: TabularMDP and PathDemo.load

for value in (100_000_000, 7, 6, -3, -(2**31)):
    add("PathDemo.load (crafted .npz)", f"column index {value}", lambda t, v=value: crash_probe(t, set_index("t0_indices", -1, v)),
        r"bad.npz.*transitions\[0\]", item=2)
add("PathDemo.load (crafted .npz)", "indptr decreasing", lambda t: crash_probe(t, setitem("t0_indptr", lambda a: a["t0_indptr"][[0, 1, 3, 2, 4, 5, 6]])), r"bad.npz.*(action 0|transitions\[0\])", item=2)
add("PathDemo.load (crafted .npz)", "indptr not starting at 0", lambda t: crash_probe(t, set_index("t0_indptr", 0, 1)), r"bad.npz.*(action 0|transitions\[0\])", item=2)
add("PathDemo.load (crafted .npz)", "indptr ending short", lambda t: crash_probe(t, set_index("t0_indptr", -1, 3)), r"bad.npz.*(action 0|transitions\[0\])", item=2)
add("PathDemo.load (crafted .npz)", "indptr too long", lambda t: crash_probe(t, setitem("t0_indptr", lambda a: np.r_[a["t0_indptr"], 6])), r"bad.npz.*(action 0|transitions\[0\])", item=2)
add("PathDemo.load (crafted .npz)", "indptr of floats", lambda t: crash_probe(t, setitem("t0_indptr", lambda a: a["t0_indptr"].astype(float))), r"bad.npz.*'t0_indptr'", item=2)
add("PathDemo.load (crafted .npz)", "indices of floats", lambda t: crash_probe(t, setitem("t0_indices", lambda a: a["t0_indices"].astype(float))), r"bad.npz.*'t0_indices'", item=2)
add("PathDemo.load (crafted .npz)", "complex probabilities", lambda t: crash_probe(t, setitem("t0_data", lambda a: a["t0_data"].astype(complex))), r"bad.npz.*'t0_data'", item=2)
add("PathDemo.load (crafted .npz)", "string probabilities", lambda t: crash_probe(t, setitem("t0_data", lambda a: a["t0_data"].astype(str))), r"bad.npz.*'t0_data'", item=2)
add("PathDemo.load (crafted .npz)", "data shorter than indices", lambda t: crash_probe(t, setitem("t0_data", lambda a: a["t0_data"][:-1])), r"bad.npz.*(action 0|transitions\[0\])", item=2)
add("PathDemo.load (crafted .npz)", "rows summing to 0.5", lambda t: crash_probe(t, setitem("t0_data", lambda a: a["t0_data"] * 0.5)), r"bad.npz.*row 0 sums to 0.5", item=2)
add("PathDemo.load (crafted .npz)", "negative probability", lambda t: crash_probe(t, set_index("t0_data", 0, -1)), r"bad.npz.*negative or non-finite", item=2)
add("PathDemo.load (crafted .npz)", "NaN probability", lambda t: crash_probe(t, setitem("t0_data", lambda a: np.r_[np.nan, a["t0_data"][1:]])), r"bad.npz", item=2)
add("PathDemo.load (crafted .npz)", "features 1-D", lambda t: load_damaged_demo(t, setitem("features", lambda a: a["features"][:, 0])), r"bad.npz.*'features' must be 2-D", item=2)
add("PathDemo.load (crafted .npz)", "features with fewer rows", lambda t: load_damaged_demo(t, setitem("features", lambda a: a["features"][:4])), r"bad.npz.*(shape|sparse)", item=2)
add("PathDemo.load (crafted .npz)", "features NaN", lambda t: load_damaged_demo(t, setitem("features", lambda a: a["features"] * np.nan)), r"bad.npz.*NaN or infinite", item=2)
add("PathDemo.load (crafted .npz)", "features of strings", lambda t: load_damaged_demo(t, setitem("features", lambda a: a["features"].astype(str))), r"bad.npz.*real numeric", item=2)
add("PathDemo.load (crafted .npz)", "start of floats summing to 2", lambda t: load_damaged_demo(t, setitem("start", lambda a: a["start"] * 2)), r"bad.npz.*start distribution", item=2)
add("PathDemo.load (crafted .npz)", "terminal ids as floats", lambda t: load_damaged_demo(t, setitem("terminal", lambda a: np.array([4.7]))), r"bad.npz.*terminal", item=2)
add("PathDemo.load (crafted .npz)", "terminal id out of range", lambda t: load_damaged_demo(t, setitem("terminal", lambda a: np.array([99]))), r"bad.npz.*terminal state ids", item=2)
add("PathDemo.load (crafted .npz)", "path not connected", lambda t: load_damaged_demo(t, setitem("path", lambda a: np.array([0, 3]))), r"bad.npz.*not connected", item=2)
add("PathDemo.load (crafted .npz)", "path leaving the MDP", lambda t: load_damaged_demo(t, setitem("path", lambda a: np.array([0, 1, 70]))), r"bad.npz.*leaves the MDP", item=2)
add("PathDemo.load (crafted .npz)", "path of floats", lambda t: load_damaged_demo(t, setitem("path", lambda a: a["path"].astype(float))), r"bad.npz.*integer state ids", item=2)
add("PathDemo.load (crafted .npz)", "missing action array", lambda t: load_damaged_demo(t, lambda a: a.pop("t1_indptr")), r"bad.npz.*no array 't1_indptr'", item=2)
add("PathDemo.load (crafted .npz)", "missing meta", lambda t: load_damaged_demo(t, lambda a: a.pop("meta")), r"bad.npz is not a PathDemo file", item=2)
add("PathDemo.load (crafted .npz)", "meta not JSON", lambda t: load_damaged_demo(t, setitem("meta", lambda a: np.frombuffer(b"{oops", dtype=np.uint8))), r"bad.npz: meta record is not valid JSON", item=2)
add("PathDemo.load (crafted .npz)", "meta not UTF-8", lambda t: load_damaged_demo(t, setitem("meta", lambda a: np.frombuffer(b"\xff\xfe", dtype=np.uint8))), r"bad.npz: meta record is not UTF-8", item=2)
add("PathDemo.load (crafted .npz)", "meta a list", lambda t: load_damaged_demo(t, setitem("meta", lambda a: np.frombuffer(b"[1]", dtype=np.uint8))), r"bad.npz: the meta record must be a JSON object", item=2)


def _meta(**edit):
    def fn(arrays: dict) -> None:
        meta = json.loads(bytes(arrays["meta"]))
        for k, v in edit.items():
            if v is KeyError:
                meta.pop(k)
            else:
                meta[k] = v
        arrays["meta"] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)

    return fn


add("PathDemo.load (crafted .npz)", "meta n_actions missing", lambda t: load_damaged_demo(t, _meta(n_actions=KeyError)), r"bad.npz: meta has no key 'n_actions'", item=2)
add("PathDemo.load (crafted .npz)", "meta n_actions a string", lambda t: load_damaged_demo(t, _meta(n_actions="2")), r"bad.npz: meta key 'n_actions' must be int", item=2)
add("PathDemo.load (crafted .npz)", "meta n_actions 0", lambda t: load_damaged_demo(t, _meta(n_actions=0)), r"bad.npz: meta key 'n_actions' must be >= 1", item=2)
add("PathDemo.load (crafted .npz)", "meta n_actions 3 (one array missing)", lambda t: load_damaged_demo(t, _meta(n_actions=3)), r"bad.npz has no array 't2_data'", item=2)
add("PathDemo.load (crafted .npz)", "meta low_level_steps -5", lambda t: load_damaged_demo(t, _meta(low_level_steps=-5)), r"bad.npz.*low_level_steps must be >= 0", item=2)
add("PathDemo.load (crafted .npz)", "meta name a number", lambda t: load_damaged_demo(t, _meta(name=3)), r"bad.npz: meta key 'name' must be str", item=2)
add("PathDemo.load (crafted .npz)", "meta feature_names of numbers", lambda t: load_damaged_demo(t, _meta(feature_names=[1, 2])), r"bad.npz: meta key 'feature_names' must be a list of strings", item=2)
add("PathDemo.load (crafted .npz)", "meta feature_names too few", lambda t: load_damaged_demo(t, _meta(feature_names=["a"])), r"bad.npz.*feature_names has 1 names for 2", item=2)


def _not_npz(content: bytes) -> Callable[[Path], object]:
    def fn(tmp: Path) -> object:
        from hal_learn.advice import PathDemo

        (tmp / "demo.npz").write_bytes(content)
        return PathDemo.load(tmp / "demo.npz")

    return fn


add("PathDemo.load (crafted .npz)", "a text file named .npz", _not_npz(b"hello, I am text"), "demo.npz is not an .npz archive", item=8)
add("PathDemo.load (crafted .npz)", "an empty file", _not_npz(b""), "demo.npz is not an .npz archive", item=8)
add("PathDemo.load (crafted .npz)", "a bare .npy named .npz", _not_npz(b"\x93NUMPY\x01\x00"), "demo.npz is not an .npz archive", item=8)
add("PathDemo.load (crafted .npz)", "a truncated zip", _not_npz(b"PK\x03\x04garbage"), "demo.npz is a damaged .npz archive", item=8)


def _pickled(tmp: Path) -> object:
    from hal_learn.advice import PathDemo

    np.savez(tmp / "p.npz", meta=np.array([{"evil": 1}], dtype=object))
    return PathDemo.load(tmp / "p.npz")


add("PathDemo.load (crafted .npz)", "a pickled object array", _pickled, "cannot be read without unpickling", item=2)
add("PathDemo.load (crafted .npz)", "a directory", lambda t: __import__("hal_learn.advice", fromlist=["PathDemo"]).PathDemo.load(t), "is a directory", item=2)
add("PathDemo.load (crafted .npz)", "a missing file", lambda t: __import__("hal_learn.advice", fromlist=["PathDemo"]).PathDemo.load(t / "none.npz"), "does not exist", errors=(FileNotFoundError,), item=2)


def _mdp(**kwargs) -> Callable[[Path], object]:
    def fn(tmp: Path) -> object:
        from hal_envs.tabular import TabularMDP

        m = chain_mdp()
        base = dict(transitions=m.transitions, features=m.features, start=0, terminal=[5])
        base.update(kwargs)
        return TabularMDP(**base)

    return fn


def _raw_csr(edit) -> list:
    import scipy.sparse as sp

    m = chain_mdp().transitions[0]
    data, indices, indptr = m.data.copy(), m.indices.copy(), m.indptr.copy()
    edit(data, indices, indptr)
    return [sp.csr_array((data, indices, indptr), shape=(6, 6)), chain_mdp().transitions[1]]


add("TabularMDP", "column index past the states", lambda t: _mdp(transitions=_raw_csr(lambda d, i, p: i.__setitem__(3, 10**6)))(t), r"transitions\[0\].*indices", item=2)
add("TabularMDP", "negative column index", lambda t: _mdp(transitions=_raw_csr(lambda d, i, p: i.__setitem__(3, -1)))(t), r"transitions\[0\].*indices", item=2)
add("TabularMDP", "features of strings", lambda t: _mdp(features=np.array([["a", "b"]] * 6))(t), "features must be a real numeric array", item=2)
add("TabularMDP", "complex features", lambda t: _mdp(features=np.ones((6, 2)) * 1j)(t), "features must be a real numeric array", item=2)
add("TabularMDP", "start 1.5", lambda t: _mdp(start=1.5)(t), "start must be an integer state id", item=2)
add("TabularMDP", "start '0'", lambda t: _mdp(start="0")(t), "start must be an integer state id", item=2)
add("TabularMDP", "start 9", lambda t: _mdp(start=9)(t), "start state 9 is outside", item=2)
add("TabularMDP", "terminal [4.7]", lambda t: _mdp(terminal=[4.7])(t), "terminal must be a boolean mask or integer", item=2)
add("TabularMDP", "terminal mask of the wrong length", lambda t: _mdp(terminal=np.zeros(4, dtype=bool))(t), "terminal mask has shape", item=2)
add("TabularMDP", "feature_names a string", lambda t: _mdp(feature_names="ab")(t), "feature_names must be a sequence of strings", item=2)
add("TabularMDP", "next_states disagreeing", lambda t: _mdp(next_states=np.zeros((6, 2), dtype=np.int64))(t), "next_states disagrees", item=2)
add("TabularMDP", "next_states of floats", lambda t: _mdp(next_states=np.zeros((6, 2)))(t), "next_states must be an integer array", item=2)
add("TabularMDP", "transitions one matrix, not a tuple", lambda t: _mdp(transitions=chain_mdp().transitions[0])(t), "transitions must be a tuple or list", item=2)
add("TabularMDP", "transitions of the wrong shape", lambda t: _mdp(transitions=(np.eye(5), np.eye(5)))(t), r"transitions\[0\] has shape \(5, 5\)", item=2)
add("TabularMDP", "dense transitions of strings", lambda t: _mdp(transitions=(np.full((6, 6), "a"), np.eye(6)))(t), r"transitions\[0\] must be a real", item=2)


def _from_next(nxt, **kw) -> Callable[[Path], object]:
    def fn(tmp: Path) -> object:
        from hal_envs.tabular import TabularMDP

        return TabularMDP.from_next_states(np.asarray(nxt), np.ones((3, 2)), kw.get("start", 0), kw.get("terminal", [2]))

    return fn


add("TabularMDP.from_next_states", "successor 7 of 3 states", _from_next([[1], [2], [7]]), "next_states hold ids outside", item=2)
add("TabularMDP.from_next_states", "successor -1", _from_next([[1], [2], [-1]]), "next_states hold ids outside", item=2)
add("TabularMDP.from_next_states", "successors as floats", _from_next([[1.0], [2.0], [2.0]]), "next_states must hold integer state ids", item=2)
add("TabularMDP.from_next_states", "successors 1-D", _from_next([1, 2, 2]), "next_states must have shape", item=2)


# =================================================================================================
# Items 3 and 8: greedy advice files (JSON), domains and versions

G = "greedy advice JSON"
add(G, "not JSON", lambda t: load_greedy(t, "{oops"), "advice.json is not valid JSON", item=8)
add(G, "nested 100 000 deep", lambda t: load_greedy(t, "[" * 100_000 + "]" * 100_000), "advice.json nests too deeply", item=8)
add(G, "nested 100 000 deep in a record", lambda t: load_greedy(t, json.dumps(v2())[:-2] + ", " + "[" * 100_000 + "]" * 100_000 + "]}"), "advice.json", item=8)
add(G, "not UTF-8", lambda t: (t.joinpath("advice.json").write_bytes(b"\xff\xfe{}"), __import__("hal_learn.advice", fromlist=["x"]).load_greedy_advice(t / "advice.json")), "advice.json is not UTF-8", item=8)
add(G, "a JSON list", lambda t: load_greedy(t, [1, 2]), "advice.json is not a greedy advice file", item=8)
add(G, "a PathDemo kind", lambda t: load_greedy(t, v2(kind="PathDemo")), "advice.json is not a greedy advice file", item=8)
add(G, "no 'advice' key", lambda t: load_greedy(t, {k: v for k, v in v2().items() if k != "advice"}), "advice.json has no key 'advice'", item=8)
add(G, "'advice' a dict", lambda t: load_greedy(t, v2(advice={"a": 1})), "advice.json key 'advice' must be list", item=8)
add(G, "record not an object", lambda t: load_greedy(t, v2(advice=[3])), r"advice.json, advice\[0\] must be a JSON object", item=8)
add(G, "record without 'alternatives'", lambda t: load_greedy(t, v2(advice=[{"chosen": [1.0, 0.0]}])), r"advice\[0\] has no key 'alternatives'", item=8)
add(G, "record without 'chosen'", lambda t: load_greedy(t, v2(advice=[{"alternatives": [[1.0, 0.0]]}])), r"advice\[0\] has no key 'chosen'", item=8)
add(G, "chosen holding a string", lambda t: load_greedy(t, v2(advice=[GOOD, {**GOOD, "chosen": ["x", 1]}])), r"advice\[1\] key 'chosen' must hold numbers", item=8)
add(G, "ragged alternatives", lambda t: load_greedy(t, v2(advice=[{**GOOD, "alternatives": [[1.0, 0.0], [1.0]]}])), r"advice\[0\] key 'alternatives' must hold numbers", item=8)
add(G, "alternatives of the wrong width", lambda t: load_greedy(t, v2(advice=[{**GOOD, "alternatives": [[1.0, 0.0, 2.0]]}])), r"advice\[0\]: alternatives must have shape", item=8)
add(G, "no alternatives", lambda t: load_greedy(t, v2(advice=[{**GOOD, "alternatives": []}])), r"advice\[0\]", item=8)
add(G, "state a string", lambda t: load_greedy(t, v2(advice=[{**GOOD, "state": "3"}])), r"advice\[0\] key 'state' must be int", item=8)
add(G, "state a bool", lambda t: load_greedy(t, v2(advice=[{**GOOD, "state": True}])), r"advice\[0\] key 'state' must be int", item=8)
add(G, "alternative_states of strings", lambda t: load_greedy(t, v2(advice=[{**GOOD, "alternative_states": ["a"]}])), r"advice\[0\] key 'alternative_states'", item=8)
add(G, "NaN in chosen", lambda t: load_greedy(t, json.dumps(v2()).replace("[0.0, 1.0]", "[NaN, 1.0]", 1)), r"advice\[0\]: greedy advice features contain NaN", item=8)
add(G, "negative margins", lambda t: load_greedy(t, v2(advice=[{**GOOD, "margins": [-1.0]}])), r"advice\[0\]: margins must be", item=8)
add(G, "a directory", lambda t: __import__("hal_learn.advice", fromlist=["x"]).load_greedy_advice(t), "is a directory", item=8)
add(G, "format version 3", lambda t: load_greedy(t, v2(version=3)), r"key 'version' is 3 \(written by a newer", item=3)
add(G, "format version '2'", lambda t: load_greedy(t, v2(version="2")), "key 'version' must be int", item=3)
add(G, "version 2 without a domain", lambda t: load_greedy(t, {k: v for k, v in v2().items() if k != "domain"}), "has no key 'domain'", item=3)
add(G, "an empty domain", lambda t: load_greedy(t, v2(domain=" ")), "key 'domain' is empty", item=3)
add(G, "version 1 where a domain is asked", lambda t: load_greedy(t, {**{k: v for k, v in v2().items() if k != "domain"}, "version": 1}, domain="test"), "does not say its domain", item=3)
add(G, "another domain", lambda t: load_greedy(t, v2(domain="gridworld"), domain="quadruped-footstep"), "holds 'gridworld' advice, expected 'quadruped-footstep'", item=3)
add(G, "other feature names", lambda t: load_greedy(t, v2(), feature_names=("x", "z")), "names feature 1 'y', expected 'z'", item=3)
add(G, "fewer feature names than features", lambda t: load_greedy(t, v2(feature_names=["x"])), r"advice\[0\] has 2 features; the file names 1", item=3)
add(G, "feature names of numbers", lambda t: load_greedy(t, v2(feature_names=[1, 2])), "key 'feature_names' must be a list of strings", item=3)


def _save_greedy(**kwargs) -> Callable[[Path], object]:
    def fn(tmp: Path) -> object:
        from hal_learn.advice import GreedyAdvice, save_greedy_advice

        return save_greedy_advice(tmp / "a.json", [GreedyAdvice(chosen=[0.0, 1.0], alternatives=[[1.0, 0.0]])], **kwargs)

    return fn


add("advice saving", "greedy advice without a domain", _save_greedy(feature_names=("x", "y")), "domain", errors=(TypeError,), item=3)
add("advice saving", "greedy advice with an empty domain", _save_greedy(domain="", feature_names=("x", "y")), "domain must be a non-empty string", item=3)
add("advice saving", "greedy advice with 3 names for 2 features", _save_greedy(domain="t", feature_names=("x", "y", "z")), "feature_names has 3 names", item=3)
add("advice saving", "a PathDemo without a domain", lambda t: __import__("hal_learn.advice", fromlist=["x"]).PathDemo(chain_mdp(), np.arange(6)).save(t / "d.npz"), "needs a domain to be saved", item=3)
add("advice saving", "a PathDemo to a .pkl", lambda t: chain_demo().save(t / "d.pkl"), "saved as .npz", item=3)


def _gridworld_advice(tmp: Path) -> Path:
    from hal_envs.gridworld import Expert, make_gridworld
    from hal_learn.advice import GreedyAdvice, save_greedy_advice

    world = make_gridworld(3, rooms_per_side=3, room_size=5)
    ex = Expert(world, -np.ones(40))
    adv = [GreedyAdvice.from_mdp(world.mdp, g.state, g.chosen) for g in ex.greedy_advice(5, np.random.default_rng(0))]
    save_greedy_advice(tmp / "grid.json", adv, domain="gridworld", feature_names=world.mdp.feature_names)
    return tmp / "grid.json"


T1 = ["quadruped", "table1", "--quick", "--backend", "inline", "--no-progress"]
add("hal quadruped table1 advice files", "gridworld advice as --footstep-advice", lambda t: cli([*T1, "--out", str(t / "lb"), "--footstep-advice", str(_gridworld_advice(t))]),
    "holds 'gridworld' advice, expected 'quadruped-footstep'", errors=(SystemExit,), item=3)
add("hal quadruped table1 advice files", "the footstep JSON as --body-demo", lambda t: cli([*T1, "--out", str(t / "lb"), "--body-demo", str(REPO_ROOT / "hal_learn/data/quadruped/training-footstep-corrections.json")]),
    "is not an .npz archive", errors=(SystemExit,), item=3)
add("hal quadruped table1 advice files", "the body .npz as --footstep-advice", lambda t: cli([*T1, "--out", str(t / "lb"), "--footstep-advice", str(REPO_ROOT / "hal_learn/data/quadruped/training-body-path.npz")]),
    "is not UTF-8|is not valid JSON", errors=(SystemExit,), item=3)
add("hal quadruped table1 advice files", "a chain demo as --body-demo", lambda t: (chain_demo().save(t / "c.npz"), cli([*T1, "--out", str(t / "lb"), "--body-demo", str(t / "c.npz")])),
    "holds 'chain' advice, expected 'quadruped-body'", errors=(SystemExit,), item=3)
add("hal quadruped table1 advice files", "a missing --footstep-advice", lambda t: cli([*T1, "--out", str(t / "lb"), "--footstep-advice", str(t / "none.json")]),
    "does not exist", errors=(SystemExit,), item=3)


# =================================================================================================
# Item 4: the writers' doors (the kill tests are in tests/test_kill_writers.py)

def _board(tmp: Path):
    from hal_envs.quadruped.terrain import flat_board

    return flat_board()


add("Board.save / Board.load", "save to a directory", lambda t: (t.joinpath("b.npz").mkdir(), _board(t).save(t / "b.npz")), "is a directory", errors=(IsADirectoryError,), item=4)
add("Board.save / Board.load", "save to a .txt", lambda t: _board(t).save(t / "b.txt"), "saved as .npz", item=4)
add("Board.save / Board.load", "load a text file named .npz", lambda t: (t.joinpath("b.npz").write_text("hi"), __import__("hal_envs.quadruped.terrain", fromlist=["x"]).Board.load(t / "b.npz")), "b.npz is not an .npz archive", item=4)
add("Board.save / Board.load", "load an .npz without heights", lambda t: (np.savez(t / "b.npz", name="x"), __import__("hal_envs.quadruped.terrain", fromlist=["x"]).Board.load(t / "b.npz")), "b.npz is not a Board file: missing", item=4)
add("Board.save / Board.load", "load a board with NaN heights", lambda t: (np.savez(t / "b.npz", name=np.array("x"), heights=np.full((5, 5), np.nan), resolution=np.array(0.01), start_x=np.array(0.0), goal_x=np.array(0.03)), __import__("hal_envs.quadruped.terrain", fromlist=["x"]).Board.load(t / "b.npz")), "b.npz: Board heights contain 25 NaN", item=4)
add("Board.save / Board.load", "load a board whose resolution is a string", lambda t: (np.savez(t / "b.npz", name=np.array("x"), heights=np.zeros((5, 5)), resolution=np.array("fine"), start_x=np.array(0.0), goal_x=np.array(0.03)), __import__("hal_envs.quadruped.terrain", fromlist=["x"]).Board.load(t / "b.npz")), "b.npz: 'resolution' must be a number", item=4)
add("atomic writer", "write to a directory", lambda t: __import__("hal_envs._io", fromlist=["x"]).atomic_write_bytes(t, b"x"), "is a directory", errors=(IsADirectoryError,), item=4)


# =================================================================================================
# Item 5: leaderboard names

for name in ["gridworld-fig2b-/../../outside/evil", "../gridworld-fig2b", "gridworld-fig2b/../../x", "gridworld-fig2b-",
             "gridworld-fig2b-signfree-trajectory-advice", "gridworld-fig2d", "/etc/passwd", "", "littledog-table1/..",
             "gridworld-fig2b-grid0x5", "sb3/../../x"]:
    def _lb(tmp: Path, n=name) -> object:
        try:
            return cli(["leaderboard", n, "--out", str(tmp / "lb" / "a" / "b")])
        finally:
            escaped = [p for p in tmp.rglob("*") if p.is_file()]
            if escaped:
                raise Accepted(f"wrote {escaped}")

    add("hal leaderboard NAME", repr(name), _lb, "unknown leaderboard", errors=(SystemExit,), item=5)


# =================================================================================================
# Items 6, 7 and 9: the envs' step/reset/action contract

def _premature(env_id: str) -> Callable[[Path], object]:
    def fn(tmp: Path) -> object:
        import gymnasium as gym

        e = gym.make(env_id, **DEFAULT_KWARGS[env_id]).unwrapped
        return e.step(e.action_space.sample())

    return fn


def _after_end(env_id: str) -> Callable[[Path], object]:
    def fn(tmp: Path) -> object:
        import gymnasium as gym

        if env_id == "hal/MultiRoomGrid-v0":
            e = gym.make(env_id, **DEFAULT_KWARGS[env_id], start=(1, 1), goal=(1, 2)).unwrapped
            e.reset()
            out = e.step(1)
        elif env_id == "hal/RoomGrid-v0":
            e = gym.make(env_id, **DEFAULT_KWARGS[env_id], start=(1, 1), goal=(1, 7)).unwrapped
            e.reset()
            out = e.step(1)
        elif env_id == "hal/BodyPath-v0":
            from hal_envs.quadruped.bodypath import plan_body_path

            e = env(env_id)
            e.reset()
            states = plan_body_path(e.board, e.weights)
            for u, v in zip(states[:-1], states[1:]):
                out = e.step(int(np.flatnonzero(e.mdp.next_states[u] == v)[0]))
        elif env_id == "hal/Footstep-v0":
            e = env(env_id)
            _, info = e.reset()
            out = e.step(int(np.flatnonzero(info["action_mask"] == 0)[0]))
        elif env_id == "hal/LittleDogCrossing-v0":
            e = gym.make(env_id, board="flat", time_limit=0.2).unwrapped
            e.reset()
            out = e.step(24)
        else:
            e = env(env_id)
            e.reset(seed=0)
            e.sim.data.qvel[6:] = 1e6
            out = e.step(e.stance_action())
        if not (out[2] or out[3]):
            raise RuntimeError("the episode did not end")
        return e.step(e.action_space.sample())

    return fn


def _fallen_joints(tmp: Path) -> object:
    """A LittleDog tipped over: the next steps must not say terminated=False."""
    import mujoco

    e = env("hal/LittleDogJoints-v0")
    e.reset(seed=0)
    e.sim.data.qpos[3:7] = [0.0, 1.0, 0.0, 0.0]  # upside down
    mujoco.mj_forward(e.sim.model, e.sim.data)
    out = e.step(e.stance_action())
    if not out[2]:
        raise RuntimeError("the fall was not detected")
    return e.step(e.stance_action())


for env_id in ENV_IDS:
    add("env step before reset (raw class)", env_id, _premature(env_id), "call reset.. before step", errors=("ResetNeeded",), item=9)
    add("env step after the episode ended", env_id, _after_end(env_id), "the episode has ended", errors=("ResetNeeded",), item=6)
add("env step after the episode ended", "LittleDogJoints after a fall", _fallen_joints, "the episode has ended .terminated: fell", errors=("ResetNeeded",), item=6)


def _step(env_id: str, action) -> Callable[[Path], object]:
    def fn(tmp: Path) -> object:
        e = env(env_id)
        e.reset()
        return e.step(action)

    return fn


DISCRETE_BAD = {"1.7": 1.7, "1.0": 1.0, "np.float32(2)": np.float32(2.0), "'1'": "1", "True": True, "np.bool_(False)": np.bool_(False),
                "None": None, "np.array([1])": np.array([1]), "[1]": [1], "-1": -1, "10**12": 10**12, "1+0j": 1 + 0j, "nan": float("nan")}
for env_id in ENV_IDS[:5]:
    for label, action in DISCRETE_BAD.items():
        add("env actions (discrete)", f"{env_id} step({label})", _step(env_id, action), r"action must be an integer in Discrete", item=7)

J = "hal/LittleDogJoints-v0"
JOINTS_BAD = {
    "NaN x12": np.full(12, np.nan), "+inf": np.r_[np.zeros(11), np.inf], "-inf": np.r_[-np.inf, np.zeros(11)],
    "shape (12, 1)": np.zeros((12, 1)), "shape (3, 4)": np.zeros((3, 4)), "shape (11,)": np.zeros(11), "shape ()": np.zeros(()),
    "None": None, "'0.5'": "0.5", "12 numeric strings": ["0.1"] * 12, "bools": np.zeros(12, dtype=bool), "ragged list": [[0.0] * 12, [0.0]],
    "object array": np.array([None] * 12, dtype=object),
}
for label, action in JOINTS_BAD.items():
    add("env actions (Box)", f"{J} step({label})", _step(J, action), r"LittleDogJointsEnv: action", item=7)


def _clipped(scale: float) -> Callable[[Path], object]:
    def fn(tmp: Path) -> object:
        e = env(J)
        wild = e.stance_action().astype(np.float64)
        wild[0] = scale
        e.reset(seed=5)
        a = e.step(wild)
        e.reset(seed=5)
        b = e.step(np.clip(wild, -1, 1))
        if not (np.array_equal(a[0], b[0]) and a[1] == b[1]):
            raise Accepted("an out-of-range action did not act as its clipped value")
        return a

    return fn


for scale in (1.5, -7.0, 1e30):
    add("env actions (Box)", f"{J} out-of-range {scale:g} (documented: clipped)", _clipped(scale), documented=True, item=7)


def _reset(env_id: str, **kwargs) -> Callable[[Path], object]:
    return lambda tmp: env(env_id).reset(**kwargs)


for env_id in ENV_IDS:
    add("env reset options", f"{env_id} unknown option", _reset(env_id, options={"colour": "red"}), r"unknown reset options \['colour'\]", item=8)
add("env reset options", "MultiRoomGrid mdp_seed -1", _reset("hal/MultiRoomGrid-v0", options={"mdp_seed": -1}), r"options\['mdp_seed'\] must be a non-negative integer", item=8)
add("env reset options", "MultiRoomGrid mdp_seed 2.5", _reset("hal/MultiRoomGrid-v0", options={"mdp_seed": 2.5}), r"options\['mdp_seed'\] must be a non-negative integer", item=8)
add("env reset options", "options not a dict", _reset("hal/BodyPath-v0", options=[("board", "x")]), "reset options must be a dict", item=8)
add("env reset options", "reset(seed=-1)", _reset("hal/MultiRoomGrid-v0", seed=-1), "Seed must be", errors=("gymnasium.error.Error",), item=8)


def _make(env_id: str, **kwargs) -> Callable[[Path], object]:
    def fn(tmp: Path) -> object:
        import gymnasium as gym

        import hal_envs  # noqa: F401

        return gym.make(env_id, **{**DEFAULT_KWARGS[env_id], **kwargs})

    return fn


add("env constructor arguments", "mdp_seed=-1", _make("hal/MultiRoomGrid-v0", mdp_seed=-1), "mdp_seed must be a non-negative integer", item=8)
add("env constructor arguments", "reward_seed=-3", _make("hal/RoomGrid-v0", reward_seed=-3), "reward_seed must be a non-negative integer", item=8)
add("env constructor arguments", "world_seed=2.5", _make("hal/MultiRoomGrid-v0", world_seed=2.5), "world_seed must be a non-negative integer", item=8)
add("env constructor arguments", "mdp_seed=True", _make("hal/MultiRoomGrid-v0", mdp_seed=True), "mdp_seed must be a non-negative integer", item=8)
add("env constructor arguments", "time_limit=nan", _make("hal/LittleDogCrossing-v0", time_limit=float("nan")), "time_limit must be a finite number", item=8)
add("env constructor arguments", "time_limit=inf", _make("hal/LittleDogCrossing-v0", time_limit=float("inf")), "time_limit must be a finite number", item=8)
add("env constructor arguments", "time_limit='60'", _make("hal/LittleDogCrossing-v0", time_limit="60"), "time_limit must be a finite number", item=8)
add("env constructor arguments", "time_limit=-1", _make("hal/LittleDogCrossing-v0", time_limit=-1.0), "time_limit must be a finite number", item=8)
add("env constructor arguments", "make_gridworld(seed=-1)", lambda t: __import__("hal_envs.gridworld", fromlist=["x"]).make_gridworld(-1), "seed must be a non-negative integer", item=8)
add("env constructor arguments", "true_weights(-1)", lambda t: __import__("hal_envs.gridworld", fromlist=["x"]).true_weights(-1), "reward_seed must be a non-negative integer", item=8)


# =================================================================================================
# Item 8: the command line, the learners, the leaderboard JSON

for argv in (["gridworld", "fig2b", "--quick", "--seed", "-1"], ["gridworld", "fig2c", "--seed", "-5"], ["gridworld", "demo", "--seed", "-1"],
             ["gridworld", "fig2b", "--seed", "1.5"]):
    add("hal command line", " ".join(argv), lambda t, a=argv: cli_subprocess(a, t), "argument --seed: must be a non-negative integer", errors=(SystemExit,), item=8)


def _hal(**kwargs) -> Callable[[Path], object]:
    def fn(tmp: Path) -> object:
        from hal_learn import HAL

        return HAL(**kwargs).fit([chain_demo()])

    return fn


add("HAL / FlatApprenticeship settings", "HAL(c_low=1e300)", _hal(c_low=1e300), "c_low must be at most", item=8)
add("HAL / FlatApprenticeship settings", "HAL(c_high=1e12)", _hal(c_high=1e12), "c_high must be at most", item=8)
add("HAL / FlatApprenticeship settings", "HAL(c_low=nan)", _hal(c_low=float("nan")), "c_low must be a positive number", item=8)
add("HAL / FlatApprenticeship settings", "HAL(c_low=-1)", _hal(c_low=-1.0), "c_low must be a positive number", item=8)
add("HAL / FlatApprenticeship settings", "HAL(c_low='1')", _hal(c_low="1"), "c_low must be a number", item=8)
add("HAL / FlatApprenticeship settings", "HAL(loss_scale=nan)", _hal(loss_scale=float("nan")), "loss_scale must be a finite number", item=8)
add("HAL / FlatApprenticeship settings", "HAL(max_iter=2.5)", _hal(max_iter=2.5), "max_iter must be an integer", item=8)
add("HAL / FlatApprenticeship settings", "HAL(mode='top')", _hal(mode="top"), "mode must be one of", item=8)
add("HAL / FlatApprenticeship settings", "level ratio making C_h 1e9", lambda t: __import__("hal_learn", fromlist=["HAL"]).HAL(mode="high", c_low=1e7).fit([__import__("hal_learn.advice", fromlist=["x"]).PathDemo(chain_mdp(), np.arange(6), low_level_steps=500)]), "C_h = level_ratio", item=8)
add("HAL / FlatApprenticeship settings", "FlatApprenticeship(c=1e300)", lambda t: __import__("hal_learn", fromlist=["x"]).FlatApprenticeship(c=1e300), "c must be at most", item=8)


def _planner(out) -> Callable[[Path], object]:
    def fn(tmp: Path) -> object:
        from hal_learn import HAL

        def planner(mdp, reward, expert_path, loss_scale):
            return out(np.asarray(expert_path))

        return HAL(mode="high", planner=planner).fit([chain_demo()])

    return fn


add("HAL's planner (a caller's)", "returns a NaN loss", _planner(lambda p: (p, float("nan"))), "returned the loss nan", item=8)
add("HAL's planner (a caller's)", "returns a negative loss", _planner(lambda p: (p, -2.0)), "returned the loss -2.0", item=8)
add("HAL's planner (a caller's)", "returns a string loss", _planner(lambda p: (p, "big")), "loss that is not a number", item=8)
add("HAL's planner (a caller's)", "returns a disconnected path", _planner(lambda p: (np.array([0, 2]), 0.0)), "is not connected", item=8)
add("HAL's planner (a caller's)", "returns a path off the MDP", _planner(lambda p: (np.array([0, 1, 99]), 0.0)), "leaves the MDP", item=8)
add("HAL's planner (a caller's)", "returns a path to elsewhere", _planner(lambda p: (p[:3], 0.0)), "it must run from the expert's first state", item=8)


def _forged(value: float) -> Callable[[Path], object]:
    def fn(tmp: Path) -> object:
        sys.path.insert(0, str(TESTS_DIR))
        from _kill_writers_cases import _fig2_rows

        from hal_learn.experiments.leaderboard import build_fig2

        rows = _fig2_rows(0)
        for r in rows.values():
            r["result"]["suboptimality"] = value
        try:
            return build_fig2("gridworld-fig2b", rows, tmp)
        finally:
            f = tmp / "gridworld-fig2b.json"
            if f.exists() and ("Infinity" in f.read_text() or "NaN" in f.read_text()):
                raise Accepted("non-standard JSON written")

    return fn


add("leaderboard JSON", "a forged row with 1e308 (mean overflows)", _forged(1e308), "holds a number that is not finite", item=8)
add("leaderboard JSON", "a forged row with NaN", _forged(float("nan")), "holds a number that is not finite", item=8)

INTERRUPTED = """
import os, signal, sys, threading
from hal_learn.runner import Job, run_sweep
jobs = [Job(f"s/x={i}", "_runner_jobs:slow", {"x": i, "delay": 0.5}) for i in range(8)]
threading.Timer(1.5, lambda: os.kill(os.getpid(), signal.SIGINT)).start()
run_sweep(jobs, sys.argv[1], backend="inline", progress=False)
"""


def _ctrl_c(tmp: Path) -> object:
    # SIGINT at its default, as in a terminal (a run started in the background inherits it ignored).
    proc = subprocess.run([sys.executable, "-c", INTERRUPTED, str(tmp / "r.rows.jsonl")], cwd=REPO_ROOT, capture_output=True,
                          text=True, timeout=120, env={**os.environ, "PYTHONPATH": f"{REPO_ROOT}{os.pathsep}{TESTS_DIR}"},
                          preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    if proc.returncode == 0:
        raise Accepted("the sweep was not interrupted")
    raise KeyboardInterrupt(next((line for line in proc.stderr.splitlines() if "interrupted" in line), proc.stderr[-200:]))


add("hal command line", "Ctrl-C during a sweep (message names --resume)", _ctrl_c, r"--resume", errors=(KeyboardInterrupt,), item=8)


# =================================================================================================
# Item 9: silent wrong results in the evaluator

def _truncated(tmp: Path) -> object:
    import dataclasses

    from hal_envs.gridworld import flat_plan
    from hal_learn.evaluate import PathPolicy, evaluate
    from hal_learn.experiments import sb3 as h

    problems = [dataclasses.replace(p, max_episode_steps=10) for p in h.gridworld_problems(holdout=2)]
    rep = evaluate(PathPolicy(lambda e: flat_plan(e.world, e.w), name="optimal"), problems)
    if rep.success_rate or any(e.suboptimality < -1e-12 for e in rep.episodes):
        raise Accepted(f"a truncated episode scored {min(e.suboptimality for e in rep.episodes)} (better than arriving)")
    return rep


def _footstep_quit(tmp: Path) -> object:
    from hal_learn.evaluate import evaluate
    from hal_learn.experiments import sb3 as h

    class Quit:
        def start_episode(self, e):
            self.e = e

        def predict(self, obs, state=None, episode_start=None, deterministic=False):
            return np.int64(np.flatnonzero(self.e.unwrapped._mask == 0)[0]), None

    rep = evaluate(Quit(), h.footstep_problems(("training",)), success=h.footstep_success)
    if rep.suboptimality < 0:
        raise Accepted(f"quitting at once scored {rep.suboptimality}")
    return rep


def _paper_grid_default(tmp: Path) -> object:
    from hal_learn.experiments import sb3 as h

    (p,) = h.gridworld_problems(holdout=1, grid={"rooms_per_side": 10, "room_size": 10})
    if p.max_episode_steps < 216:
        raise Accepted(f"the default step limit {p.max_episode_steps} is below the optimal path")
    return p


add("evaluate (scores)", "a truncated gridworld episode (documented: optimal completion, <= V*)", _truncated, documented=True, item=9)
add("evaluate (scores)", "a footstep policy quitting at once (documented: charged the reference's rest)", _footstep_quit, documented=True, item=9)
add("evaluate (scores)", "the 111 x 111 grid's default step limit (documented: 6x the optimal path)", _paper_grid_default, documented=True, item=9)
add("evaluate (scores)", "an explicit step limit below the optimal path", lambda t: __import__("hal_learn.experiments.sb3", fromlist=["x"]).gridworld_problems(holdout=1, grid={"rooms_per_side": 10, "room_size": 10}, max_episode_steps=200),
    "shorter than the optimal path", item=9)


# =================================================================================================
# Item 10: wall-clock fields in leaderboard JSON

def _table1_twice(tmp: Path) -> object:
    import copy

    sys.path.insert(0, str(TESTS_DIR))
    from test_table1_determinism import _table1_rows

    from hal_learn.experiments import quadruped as q

    from test_table1_determinism import _slower

    rows = _table1_rows()
    slower = _slower(rows, 3)
    q.build_table1(rows, tmp / "a", plans_png=False)
    q.build_table1(slower, tmp / "b", plans_png=False)
    if (tmp / "a" / "littledog-table1.json").read_bytes() != (tmp / "b" / "littledog-table1.json").read_bytes():
        raise Accepted("Table 1's JSON differs with the wall times")


add("leaderboard JSON", "Table 1 rebuilt from rows with other wall times (documented: identical bytes)", _table1_twice, documented=True, item=10)


def _types(names: tuple) -> tuple[type, ...]:
    out = []
    for t in names:
        if isinstance(t, type):
            out.append(t)
        elif t == "ResetNeeded":
            from gymnasium.error import ResetNeeded

            out.append(ResetNeeded)
        elif t == "gymnasium.error.Error":
            from gymnasium.error import Error

            out.append(Error)
    return tuple(out)


__all__ = ["Accepted", "CASES", "Case", "_types", "signal"]
