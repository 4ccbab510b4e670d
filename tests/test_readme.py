"""The README cannot drift from the code: its "Day one" section and the datasets example run as
one script (the python blocks in order, in a fresh interpreter, from an empty folder)."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()


def section(title: str) -> str:
    m = re.search(rf"^## {re.escape(title)}\n(.*?)(?=^## )", README, flags=re.S | re.M)
    assert m, f"README has no section '## {title}'"
    return m.group(1)


def python_blocks(text: str) -> list[str]:
    return re.findall(r"^```python\n(.*?)^```", text, flags=re.S | re.M)


@pytest.mark.parametrize("title, needs", [("Day one", None), ("Rendering, videos and datasets", "minari")])
def test_readme_section_runs(tmp_path, title, needs):
    if needs:
        pytest.importorskip(needs)
    blocks = python_blocks(section(title))
    assert blocks, f"no python block in '## {title}'"
    script = tmp_path / "readme.py"
    script.write_text("\n".join(blocks))
    run = subprocess.run([sys.executable, str(script)], cwd=tmp_path, capture_output=True, text=True, timeout=300,
                         env={**__import__("os").environ, "PYTHONPATH": str(ROOT), "PYTHONWARNINGS": "ignore"})
    assert run.returncode == 0, run.stderr[-3000:]


def test_day_one_prints_what_it_says():
    out = subprocess.run([sys.executable, "-c", "\n".join(python_blocks(section("Day one")))], cwd=ROOT,
                         capture_output=True, text=True, timeout=300, check=True).stdout
    sub = float(re.search(r"suboptimality (\S+)", out).group(1))
    assert 0.0 <= sub < 0.1  # "within a few percent of the expert's return"
    assert "demonstration: " in out and "room moves" in out
