"""The house's arrows, checked on the source: no import circle, no upward import.

Rules (DESIGN.md, "The house"): ``hal_envs`` is the ground floor and imports nothing of
``hal_learn``; the learner core imports nothing of the top floor (``experiments``, ``cli``,
``studio``); no module imports a module that imports it back, directly or round a longer loop.
Imports are read from the source with :mod:`ast`, so nothing runs: an import inside a function
(a lazy one) counts as much as one at the top, and so do ``__import__("...")`` and
``importlib.import_module("...")`` with a literal name. A package importing its own children
(``__init__`` re-exports) is not a circle. The baseline scripts are what users copy: they may
import only public names of the packages. The last tests check, in a fresh interpreter, that the
light imports stay light (PEP 562 lazy names in the package ``__init__``s).
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("hal_envs", "hal_learn")
CORE = tuple(
    f"hal_learn.{m}" for m in ("advice", "qp", "hal", "flat", "evaluate", "rewards", "maxent", "bc", "runner", "_io")
)
TOP = ("hal_learn.experiments", "hal_learn.cli", "hal_learn.studio")


def module_files(root: Path = ROOT) -> dict[str, Path]:
    out = {}
    for pkg in PACKAGES:
        for f in sorted((root / pkg).rglob("*.py")):
            name = ".".join(f.relative_to(root).with_suffix("").parts)
            out[name.removesuffix(".__init__")] = f
    return out


def _literal_import(node: ast.Call) -> str | None:
    """The module named by ``__import__("x")`` or ``importlib.import_module("x")``, if literal."""
    fn = node.func
    named = (isinstance(fn, ast.Name) and fn.id == "__import__") or (
        isinstance(fn, ast.Attribute) and fn.attr == "import_module"
    )
    if named and node.args and isinstance(node.args[0], ast.Constant) and isinstance(node.args[0].value, str):
        return node.args[0].value
    return None


def imported_names(name: str, path: Path) -> set[str]:
    """Every dotted name the module imports (modules and ``from m import x`` as ``m.x``)."""
    pkg = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = pkg.split(".")
                parts = parts[: len(parts) - node.level + 1]
                base = ".".join(parts + ([base] if base else []))
            found.add(base)
            found |= {f"{base}.{a.name}" for a in node.names}
        elif isinstance(node, ast.Call) and (lit := _literal_import(node)):
            found.add(lit)
    return found


def import_graph(root: Path = ROOT) -> dict[str, set[str]]:
    """Module -> project modules it imports (each imported name cut to the longest known module)."""
    mods = module_files(root)
    graph = {}
    for name, path in mods.items():
        deps = set()
        for dotted in imported_names(name, path):
            parts = dotted.split(".")
            for k in range(len(parts), 0, -1):
                if ".".join(parts[:k]) in mods:
                    deps.add(".".join(parts[:k]))
                    break
        graph[name] = {d for d in deps if d != name}
    return graph


def _related(a: str, b: str) -> bool:
    return a.startswith(b + ".") or b.startswith(a + ".")


def circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan), sorted."""
    edges = {u: sorted(v for v in vs if not _related(u, v)) for u, vs in graph.items()}
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out: list[list[str]] = []

    def visit(u: str) -> None:
        index[u] = low[u] = len(index)
        stack.append(u)
        on_stack.add(u)
        for v in edges[u]:
            if v not in index:
                visit(v)
                low[u] = min(low[u], low[v])
            elif v in on_stack:
                low[u] = min(low[u], index[v])
        if low[u] == index[u]:
            comp = []
            while True:
                v = stack.pop()
                on_stack.discard(v)
                comp.append(v)
                if v == u:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for u in sorted(edges):
        if u not in index:
            visit(u)
    return sorted(out)


def upward_imports(graph: dict[str, set[str]]) -> list[tuple[str, str]]:
    def is_core(m: str) -> bool:
        return any(m == c or m.startswith(c + ".") for c in CORE)

    def is_top(m: str) -> bool:
        return any(m == t or m.startswith(t + ".") for t in TOP)

    return sorted(
        (u, v)
        for u, vs in graph.items()
        for v in vs
        if (u.startswith("hal_envs") and v.startswith("hal_learn")) or (is_core(u) and is_top(v))
    )


# --- the checks ---------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def graph():
    return import_graph()


def test_no_import_circle(graph):
    found = circles(graph)
    assert not found, "import circles: " + "; ".join(" <-> ".join(c) for c in found)


def test_no_upward_import(graph):
    found = upward_imports(graph)
    assert not found, "upward imports: " + ", ".join(f"{u} -> {v}" for u, v in found)


def test_baseline_scripts_import_only_public_names():
    bad = []
    for f in sorted((ROOT / "baselines").glob("*.py")):
        for node in ast.walk(ast.parse(f.read_text())):
            if isinstance(node, ast.ImportFrom) and (node.module or "").split(".")[0] in PACKAGES:
                private = [a.name for a in node.names if a.name.startswith("_")]
                private += [p for p in node.module.split(".") if p.startswith("_")]
                bad += [f"{f.name}: from {node.module} import {p}" for p in private]
    assert not bad, "baselines import private names: " + "; ".join(bad)


# --- the checker itself must catch what it is for ------------------------------------------------


def _write(root: Path, files: dict[str, str]) -> None:
    for rel, text in files.items():
        p = root / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text)


def test_checker_finds_circles_and_upward_imports(tmp_path):
    _write(
        tmp_path,
        {
            "hal_envs/__init__.py": "from . import a\n",  # a package re-exporting a child: no circle
            "hal_envs/a.py": "from .b import f\n",
            "hal_envs/b.py": "def f():\n    from hal_envs import c\n",  # lazy imports count
            "hal_envs/c.py": "x = __import__('hal_envs.a')\nimport hal_learn.hal\n",
            "hal_learn/__init__.py": "",
            "hal_learn/hal.py": "import importlib\nM = importlib.import_module('hal_learn.experiments.gridworld')\n",
            "hal_learn/experiments/__init__.py": "",
            "hal_learn/experiments/gridworld.py": "from ..hal import M\n",
        },
    )
    g = import_graph(tmp_path)
    assert g["hal_envs.a"] == {"hal_envs.b"} and g["hal_envs.c"] == {"hal_envs.a", "hal_learn.hal"}
    assert circles(g) == [
        ["hal_envs.a", "hal_envs.b", "hal_envs.c"],
        ["hal_learn.experiments.gridworld", "hal_learn.hal"],
    ]
    assert upward_imports(g) == [("hal_envs.c", "hal_learn.hal"), ("hal_learn.hal", "hal_learn.experiments.gridworld")]


# --- lazy imports: what a light import really loads ----------------------------------------------


def _loaded_after(code: str) -> set[str]:
    probe = code + "\nimport sys\nprint(' '.join(sorted(sys.modules)))\n"
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 0, out.stderr
    return set(out.stdout.split())


def test_import_hal_learn_and_the_cli_load_no_heavy_library():
    heavy = {"scipy", "cvxpy", "gymnasium", "mujoco", "matplotlib", "torch"}
    assert not heavy & _loaded_after("import hal_learn")
    assert not heavy & _loaded_after("import hal_learn.cli\nhal_learn.cli.build_parser().format_help()")
    # A learner is built without cvxpy; cvxpy comes with the first solve.
    assert "cvxpy" not in _loaded_after("from hal_learn import HAL, FlatApprenticeship\nHAL(); FlatApprenticeship()")


def test_quadruped_package_imports_its_parts_on_demand():
    mods = _loaded_after("import hal_envs.quadruped.terrain")
    assert not {"hal_envs.quadruped.planner", "hal_envs.quadruped.expert", "hal_envs.quadruped.footstep"} & mods


@pytest.mark.parametrize("package", ["hal_learn", "hal_envs.quadruped", "hal_learn.experiments.sb3"])
def test_every_public_name_resolves(package):
    import importlib

    pkg = importlib.import_module(package)
    for name in pkg.__all__:
        assert getattr(pkg, name) is not None, name
        assert name in dir(pkg)
    # an AttributeError naming the missing name (lazy_loader words it "No <pkg> attribute nope")
    with pytest.raises(AttributeError, match="nope"):
        pkg.nope  # noqa: B018
