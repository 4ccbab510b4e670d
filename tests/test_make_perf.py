"""benchmarks/make_perf.py: perf.md gathers the sections and lists every target they mark."""

from _scripts import load_script


def _make_perf():
    return load_script("benchmarks", "make_perf")


def test_perf_index_lists_each_marked_target(tmp_path):
    (tmp_path / "perf-quadruped.md").write_text(
        "## Q\n\n| benchmark | this tree | target | status |\n|---|---|---|---|\n"
        "| plan cold | 0.2 s | <= 0.25 s | met |\n| other | 1 s | - | - |\n"
    )
    (tmp_path / "perf-learners.md").write_text(
        "## L\n\n| benchmark | time | notes |\n|---|---|---|\n"
        "| protocol, 2 workers | 41 s | speed-up 1.9x; target <= 30 s: MISSED |\n"
        "\n- fast gait >= 6 cm/s: 6.4 cm/s: met\n"
        "- overhead < 30%: largest 37%: missed\n"
        "\n| whole command | 1404 s | target <= 15 min: **MISSED** |\n"
    )
    assert _make_perf().main(tmp_path) == 0
    text = (tmp_path / "perf.md").read_text()
    assert "## Targets (2 met, 3 missed)" in text
    # every spelling the scripts use counts: lower-case and bold verdicts too
    assert "| perf-learners.md | overhead < 30%: largest 37% | MISSED |" in text
    assert "| perf-learners.md | whole command | MISSED |" in text
    assert "| perf-quadruped.md | plan cold | met |" in text
    assert "| perf-learners.md | protocol, 2 workers | MISSED |" in text
    assert "| perf-learners.md | fast gait >= 6 cm/s: 6.4 cm/s | met |" in text
    assert "other |" not in text.split("## Q")[0]  # rows without a target stay out of the summary
    # The sections follow, learners before quadruped (make_perf.ORDER).
    assert text.index("## L") < text.index("## Q")
