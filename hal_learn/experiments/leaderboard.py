"""Leaderboards: tables, JSON and plots rebuilt from a sweep's result rows.

Every leaderboard is a pure function of the rows a sweep appended to its ``.rows.jsonl`` file,
so ``hal leaderboard NAME`` rebuilds it without rerunning anything. The JSON holds no wall
times (those go to ``perf.md``): the same seeds give byte-identical leaderboard JSON.
"""

from __future__ import annotations

import json
import re
from collections import defaultdict
from pathlib import Path
from typing import Iterable

import numpy as np

from hal_learn._io import atomic_write_bytes
from hal_learn.runner import latest_rows

__all__ = ["FIGURES", "OTHER_BENCHMARKS", "build_fig2", "check_benchmark_name", "dump_json", "figure_spec", "rows_path", "rebuild"]

#: benchmark name -> (x key in job kwargs, x label, methods in plotting order, title)
#: (the series a board has are the methods its rows hold, in this order)
FIGURES = {
    "gridworld-fig2b": (
        "budget", "training examples (expert actions)", ("hal", "flat", "maxent", "projection", "bc"),
        "Figure 2(b): HAL vs. flat apprenticeship learning",
    ),
    "gridworld-fig2c": (
        "n_mdps", "training MDPs", ("hal", "high", "low", "flat", "maxent", "projection", "bc"),
        "Figure 2(c): HAL vs. single-level constraints",
    ),
}
LABELS = {
    "hal": "HAL",
    "flat": "Flat AL",
    "high": "High-level only",
    "low": "Low-level only",
    "maxent": "MaxEnt IRL",
    "projection": "Projection (Abbeel-Ng)",
    "bc": "Behaviour cloning",
}
COLORS = {
    "hal": "tab:green",
    "flat": "tab:red",
    "high": "tab:blue",
    "low": "tab:orange",
    "maxent": "tab:purple",
    "projection": "tab:brown",
    "bc": "tab:gray",
}


#: The variants the CLI names a figure's leaderboard by, in the order it appends them:
#: trajectory room advice, sign-free weights, a grid size other than the paper's.
_VARIANTS = r"(-trajectory-advice)?(-signfree)?(-grid[1-9][0-9]*x[1-9][0-9]*)?"
#: Leaderboards that are not Figure 2 variants.
OTHER_BENCHMARKS = ("littledog-table1", "sb3")


def check_benchmark_name(name: str) -> str:
    """``name`` if it is a known benchmark (a Figure 2 board with its variants, or one of
    OTHER_BENCHMARKS), else a ValueError listing them. Names become file names under the
    leaderboard folder, so nothing else (a path, ``..``) may pass."""
    figures = "|".join(re.escape(k) for k in FIGURES)
    if isinstance(name, str) and (name in OTHER_BENCHMARKS or re.fullmatch(f"({figures}){_VARIANTS}", name)):
        return name
    raise ValueError(
        f"unknown leaderboard {name!r}; known: {sorted(FIGURES)} with the variant suffixes "
        f"-trajectory-advice, -signfree, -grid<R>x<S> (in that order), and {list(OTHER_BENCHMARKS)}"
    )


def dump_json(doc: dict, name: str) -> bytes:
    """A leaderboard document as strict JSON bytes (sorted keys, one space indent).

    NaN and infinities are refused (``allow_nan=False``): Python would write ``NaN`` or
    ``Infinity``, which is not JSON and which other readers reject. A row forged or broken
    enough to overflow a mean raises a ValueError naming the leaderboard instead.
    """
    try:
        return (json.dumps(doc, indent=1, sort_keys=True, allow_nan=False) + "\n").encode()
    except ValueError as exc:
        raise ValueError(
            f"leaderboard {name!r} holds a number that is not finite (NaN or an overflow from its rows), "
            f"which JSON cannot carry; check its rows file: {exc}"
        ) from None


def rows_path(out_dir: Path, name: str) -> Path:
    return Path(out_dir) / f"{check_benchmark_name(name)}.rows.jsonl"


def _stats(values: Iterable[float]) -> tuple[float, float]:
    v = np.asarray(list(values), dtype=np.float64)
    se = float(v.std(ddof=1) / np.sqrt(v.size)) if v.size > 1 else 0.0
    return float(v.mean()), se


def figure_spec(name: str) -> tuple[str, str, tuple[str, ...], str]:
    """The FIGURES entry of a leaderboard name; a variant ``<figure>-<tag>`` shares its figure's."""
    check_benchmark_name(name)
    for key, spec in FIGURES.items():
        if name == key or name.startswith(key + "-"):
            if name != key:
                return spec[0], spec[1], spec[2], f"{spec[3]} [{name[len(key) + 1:]}]"
            return spec
    raise ValueError(f"unknown leaderboard {name!r}; known: {sorted(FIGURES)} (and their -<variant> names)")


def build_fig2(name: str, rows: dict[str, dict], out_dir: Path, *, command: str = "") -> dict:
    """Write ``<name>.{json,md,png}`` from ok rows and return the JSON document."""
    x_key, x_label, methods, title = figure_spec(name)
    ok_all = [r for r in rows.values() if r.get("status") == "ok"]
    refs = [r for r in ok_all if "controller" in r["kwargs"]]
    ok = [r for r in ok_all if "method" in r["kwargs"]]
    if not ok:
        raise ValueError(f"no finished rows for {name}: run the sweep first")
    groups: dict[tuple[int, str], list[dict]] = defaultdict(list)
    for r in ok:
        groups[(int(r["kwargs"][x_key]), r["kwargs"]["method"])].append(r)
    xs = sorted({x for x, _ in groups})
    kw0 = ok[0]["kwargs"]
    runs = sorted({int(r["kwargs"]["run"]) for r in ok})
    points = []
    for x in xs:
        for m in methods:
            g = sorted(groups.get((x, m), []), key=lambda r: r["kwargs"]["run"])
            if not g:
                continue
            mean, se = _stats(r["result"]["suboptimality"] for r in g)
            points.append(
                {
                    "x": x,
                    "method": m,
                    "suboptimality_mean": round(mean, 6),
                    "suboptimality_se": round(se, 6),
                    "examples_mean": round(float(np.mean([r["result"]["examples"] for r in g])), 2),
                    "training_mdps_mean": round(float(np.mean([r["result"]["training_mdps"] for r in g])), 2),
                    "runs": len(g),
                    "converged": sum(bool(r["result"]["converged"]) for r in g),
                    "iterations_mean": round(float(np.mean([r["result"]["iterations"] for r in g])), 2),
                    "per_run": [round(r["result"]["suboptimality"], 6) for r in g],
                }
            )
            if all("policy_reached_goal" in r["result"] for r in g):
                # Behaviour cloning: how often the cloned policy itself (no planner) reached the goal.
                points[-1]["policy_reached_goal_mean"] = round(float(np.mean([r["result"]["policy_reached_goal"] for r in g])), 6)
    ref_groups: dict[tuple[str, str], list[float]] = defaultdict(list)
    for r in sorted(refs, key=lambda r: r["kwargs"]["run"]):
        ref_groups[(r["kwargs"]["weights"], r["kwargs"]["controller"])].append(r["result"]["suboptimality"])
    references = [
        {"weights": wt, "controller": c, "suboptimality_mean": round(_stats(v)[0], 6), "suboptimality_se": round(_stats(v)[1], 6), "runs": len(v)}
        for (wt, c), v in sorted(ref_groups.items())
    ]
    doc = {
        "benchmark": name,
        "references": references,
        "title": title,
        "metric": "suboptimality (V* - V^pi) / |V*| under the true reward, mean over held-out MDPs; mean and standard error over runs",
        "x": x_key,
        "x_label": x_label,
        "protocol": {
            "runs": len(runs),
            "holdout": int(kw0["holdout"]),
            "seed": int(kw0["seed"]),
            "xs": xs,
            "room_advice": kw0.get("room_advice", "optimal"),
            "nonpositive": kw0.get("nonpositive", True),
        },
        "command": command,
        "points": points,
    }
    out = Path(out_dir)
    atomic_write_bytes(out / f"{name}.json", dump_json(doc, name))
    atomic_write_bytes(out / f"{name}.md", (_markdown(doc, methods) + _paired_markdown(groups, xs, methods)).encode())
    _plot(doc, methods, out / f"{name}.png")
    return doc


#: The learners of the IRL-baselines issue: a board with any of them gets the paired table.
BASELINES = ("maxent", "projection", "bc")


def _paired_markdown(groups: dict, xs: list[int], methods: tuple[str, ...]) -> str:
    """Paired differences against HAL: every learner of a run is scored on the same held-out
    MDPs with the same true weights, so (learner - HAL) per run, mean and standard error over
    the runs both have, is the sharper comparison. Only for boards with an IRL baseline."""
    present = [m for m in methods if any(m == k[1] for k in groups)]
    if "hal" not in present or not set(present) & set(BASELINES):
        return ""
    pairs = [(m, "hal") for m in present if m != "hal"] + ([("maxent", "flat")] if {"maxent", "flat"} <= set(present) else [])
    lines = [
        "",
        "Paired differences (learner minus HAL, and MaxEnt minus flat AL: per run, on the same held-out",
        "MDPs; mean ± standard error over the runs both have; negative: the first is better). `*`: more",
        "than two standard errors from zero.",
        "",
        "| x | " + " | ".join(f"{LABELS[a]} - {LABELS[b]}" for a, b in pairs) + " |",
        "|---:|" + "---:|" * len(pairs),
    ]
    for x in xs:
        cells = []
        for m, base in pairs:
            ref = {int(r["kwargs"]["run"]): r["result"]["suboptimality"] for r in groups.get((x, base), [])}
            d = [r["result"]["suboptimality"] - ref[int(r["kwargs"]["run"])] for r in groups.get((x, m), []) if int(r["kwargs"]["run"]) in ref]
            if len(d) < 2:
                cells.append("")
                continue
            mean, se = _stats(d)
            cells.append(f"{mean:+.4f} ± {se:.4f}{' *' if abs(mean) > 2 * se else ''} ({len(d)} runs)")
        lines.append(f"| {x} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _markdown(doc: dict, methods: tuple[str, ...]) -> str:
    by = {(p["x"], p["method"]): p for p in doc["points"]}
    present = [m for m in methods if any(p["method"] == m for p in doc["points"])]
    head = f"| {doc['x_label']} | " + " | ".join(f"{LABELS[m]}" for m in present) + " |"
    sep = "|---:|" + "---:|" * len(present)
    lines = [
        f"# {doc['title']}",
        "",
        f"Metric: {doc['metric']}.",
        f"Protocol: {doc['protocol']['runs']} runs x {doc['protocol']['holdout']} held-out MDPs, seed {doc['protocol']['seed']}, "
        f"HAL's room advice: {doc['protocol']['room_advice']} room path; "
        + ("learned w constrained to w <= 0." if doc["protocol"]["nonpositive"] else "learned w of either sign (planned with a finite horizon)."),
        "",
        head,
        sep,
    ]
    for x in doc["protocol"]["xs"]:
        cells = []
        for m in present:
            p = by.get((x, m))
            if p is None:
                cells.append("")
                continue
            extra = f" ({p['examples_mean']:.0f} ex.)" if doc["x"] == "n_mdps" else f" ({p['training_mdps_mean']:.1f} MDPs)"
            # A sweep cut short (finished later with --resume) leaves some cells on fewer runs.
            if p["runs"] < doc["protocol"]["runs"]:
                extra += f" [{p['runs']} of {doc['protocol']['runs']} runs]"
            cells.append(f"{p['suboptimality_mean']:.4f} ± {p['suboptimality_se']:.4f}{extra}")
        lines.append(f"| {x} | " + " | ".join(cells) + " |")
    reach = [p for p in doc["points"] if "policy_reached_goal_mean" in p]
    if reach:
        lines += [
            "",
            "Behaviour cloning is scored like every learner, by planning with its weights (the logits of a",
            "policy linear in successor features). Run as a policy, without a planner, for twice the fewest",
            "steps, it reached the goal on this share of the held-out MDPs: "
            + ", ".join(f"{p['x']}: {100 * p['policy_reached_goal_mean']:.0f}%" for p in reach) + ".",
        ]
    if doc.get("references"):
        lines += [
            "",
            "Reference policies on the same held-out MDPs (no learning): the true weights show each",
            "controller's floor; `uniform` is w = -1 (every active feature costs 1), `zero` is w = 0.",
            "",
            "| weights | flat controller | hierarchical controller |",
            "|---|---:|---:|",
        ]
        ref = {(r["weights"], r["controller"]): r for r in doc["references"]}
        for wt in ("true", "uniform", "zero"):
            cells = [
                f"{ref[(wt, c)]['suboptimality_mean']:.4f} ± {ref[(wt, c)]['suboptimality_se']:.4f}" if (wt, c) in ref else ""
                for c in ("flat", "hierarchical")
            ]
            lines.append(f"| {wt} | " + " | ".join(cells) + " |")
    if doc.get("command"):
        lines += ["", f"Made by: `{doc['command']}`"]
    return "\n".join(lines) + "\n"


def _plot(doc: dict, methods: tuple[str, ...], path: Path) -> None:
    import io

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.2, 3.8), dpi=120)
    for m in methods:
        pts = [p for p in doc["points"] if p["method"] == m]
        if not pts:
            continue
        x = [p["examples_mean"] if doc["x"] == "budget" else p["x"] for p in pts]
        ax.errorbar(
            x,
            [p["suboptimality_mean"] for p in pts],
            yerr=[p["suboptimality_se"] for p in pts],
            label=LABELS[m],
            color=COLORS[m],
            marker="o",
            ms=4,
            capsize=3,
            lw=1.5,
        )
    if doc["x"] == "budget":
        ax.set_xscale("log")
    ax.set_xlabel(doc["x_label"].capitalize())
    ax.set_ylabel("Suboptimality of policy")
    ax.set_title(doc["title"], fontsize=9)
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    ax.legend(frameon=False)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", metadata={"Software": None})
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())


def rebuild(name: str, out_dir: Path, *, command: str = "") -> dict:
    """Rebuild a leaderboard from its rows file alone."""
    figure_spec(name)
    path = rows_path(out_dir, name)
    if not path.exists():
        raise ValueError(f"no rows file {path}: run the sweep first")
    return build_fig2(name, latest_rows(path), out_dir, command=command)
