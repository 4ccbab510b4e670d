"""The SB3 leaderboard: result rows and ``leaderboards/sb3.{json,md}`` built from them.

Every row (an SB3 agent's, a planner's, a scripted policy's) has the runner's shape (id, kwargs,
status, result, seconds) and an :class:`~hal_learn.evaluate.EvalReport` in its result, so one
table compares them; :func:`build_leaderboard` groups rows by benchmark, kind, algorithm, reward,
observation and every other setting that changes a result (the rows' kwargs but where files
went, :data:`~.scripts.NON_RESULT_SETTINGS`), and reports mean +- standard error over the
group's replicates (its runs and seeds, :data:`~.scripts.REPLICATE_SETTINGS`). Rows that differ
in a setting are never averaged together: a 256-step smoke run is its own line, labelled with
the settings that tell it from its neighbours.
"""

from __future__ import annotations

import datetime as _dt
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from hal_learn._io import atomic_write_bytes
from hal_learn.evaluate import EvalReport
from hal_learn.runner import latest_rows

from .scripts import REPLICATE_SETTINGS, result_settings

__all__ = ["result_row", "build_leaderboard", "markdown"]


def result_row(
    *,
    id: str,
    kind: str,
    algo: str,
    reward: str,
    benchmark: str,
    report: EvalReport,
    env_steps: int,
    seconds: float,
    kwargs: Mapping[str, Any],
    notes: Mapping[str, Any] | None = None,
) -> dict:
    """A JSON row in the shape of the runner's rows (id, kwargs, status, result, seconds)."""
    return {
        "id": id,
        "kind": kind,
        "kwargs": dict(kwargs),
        "status": "ok",
        "result": {
            "algo": algo,
            "reward": reward,
            "benchmark": benchmark,
            "env_steps": int(env_steps),
            "wall_seconds": round(float(seconds), 2),
            **report.to_json(),
            **dict(notes or {}),
        },
        "seconds": round(float(seconds), 2),
        "finished_at": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
    }


def group_settings(row: Mapping[str, Any]) -> dict[str, Any]:
    """The settings a leaderboard line shares: the row's result settings but its replicate
    indices (run, seed), names sorted."""
    return {k: v for k, v in sorted(result_settings(row.get("kwargs", {})).items()) if k not in REPLICATE_SETTINGS}


def _settings_key(settings: Mapping[str, Any]) -> str:
    import json

    return json.dumps(settings, sort_keys=True)


def _entry_key(e: Mapping[str, Any]) -> tuple:
    return (e["benchmark"], e["kind"], e["algo"], e["reward"], e["obs"], _settings_key(e.get("settings", {})))


_REWARD_LABEL = {"none": "-", "true": "true w*", "hal": "HAL w", "flat": "flat AL w", "feet": "feet-only w", "path": "path-only w"}


def build_leaderboard(rows_file: str | Path, out_dir: str | Path, *, name: str = "sb3") -> dict:
    """Write ``<name>.json`` and ``<name>.md`` from the rows file (latest row per id wins)."""
    from hal_learn.experiments.leaderboard import check_benchmark_name, dump_json

    check_benchmark_name(name)
    rows = [r for r in latest_rows(rows_file).values() if r.get("status") == "ok"]
    if not rows:
        raise ValueError(f"no result rows in {rows_file}: run a baseline script first")
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        res, kw = r["result"], r.get("kwargs", {})
        key = (res["benchmark"], r.get("kind", "sb3"), res["algo"], res["reward"], kw.get("obs", ""), _settings_key(group_settings(r)))
        groups.setdefault(key, []).append(r)
    entries = []
    for (bench, kind, algo, reward, obs, _), g in groups.items():
        subs = [r["result"]["suboptimality"] for r in g]
        sub_mean, sub_se = (None, None) if any(v is None for v in subs) else _mean_se(subs)
        tr = [r["result"].get("train_success_rate") for r in g]
        entries.append(
            {
                "benchmark": bench,
                "kind": kind,
                "algo": algo,
                "reward": reward,
                "obs": obs,
                "settings": group_settings(g[0]),
                "seeds": len(g),
                "ids": sorted(r["id"] for r in g),
                "suboptimality": None if sub_mean is None else round(sub_mean, 6),
                "suboptimality_se": None if sub_se is None else round(sub_se, 6),
                "per_seed_suboptimality": None if sub_mean is None else [round(v, 6) for v in subs],
                "success_rate": round(float(np.mean([r["result"]["success_rate"] for r in g])), 6),
                "mean_return": round(float(np.mean([r["result"]["mean_return"] for r in g])), 4),
                "mean_scored_return": _mean_scored_return(g),
                "train_success_rate": None if any(v is None for v in tr) else round(float(np.mean(tr)), 4),
                "problems": len(g[0]["result"].get("per_problem", [])),
                "env_steps": int(np.mean([r["result"]["env_steps"] for r in g])),
                "command": sorted({r.get("kwargs", {}).get("command", "") for r in g} - {""}),
            }
        )
    entries.sort(key=lambda e: (e["benchmark"], e["kind"] == "sb3", e["algo"], e["reward"], e["obs"], _settings_key(e["settings"])))
    # Wall times depend on the machine and its load: they go to <name>.timings.json and the
    # markdown, never into <name>.json, which the same rows rebuild byte for byte.
    timings = [
        {**{k: e[k] for k in ("benchmark", "kind", "algo", "reward", "obs", "settings")},
         "wall_seconds": round(float(np.mean([r["result"]["wall_seconds"] for r in groups[_entry_key(e)]])), 1)}
        for e in entries
    ]
    doc = {
        "benchmark": name,
        "metric": (
            "suboptimality (V* - V^pi) / |V*| under the true reward, mean over held-out problems "
            "(gridworld: Figure 2's held-out MDP seeds at the table's grid size; footsteps: the "
            "board, V* = the true-weight planner's return), then mean +- standard error over "
            "runs (Figure 2's runs: each its own w*, training and held-out MDPs); " + _failure_rule(rows)
        ),
        "entries": entries,
    }
    out = Path(out_dir)
    atomic_write_bytes(out / f"{name}.json", dump_json(doc, name))
    atomic_write_bytes(out / f"{name}.timings.json", dump_json({"benchmark": name, "entries": timings}, name))
    atomic_write_bytes(out / f"{name}.md", markdown(doc, timings).encode())
    return doc


def _scored_return(p: Mapping[str, Any]) -> float | None:
    """The V^pi a problem's suboptimality is computed from: the return of a success, a failure's
    return plus the cost of finishing (``scored_return``); None where the row cannot tell (a
    failure evaluated before the failure-scoring fix)."""
    if p.get("success", True):
        return p.get("true_return")
    return p.get("scored_return")


def _mean_scored_return(rows: Sequence[Mapping[str, Any]]) -> float | None:
    """Mean over runs of the mean scored return over problems, the return the suboptimality
    column reads (a failed episode's raw return can look better than the planner's: it stopped
    before paying for the rest of the way)."""
    per_run = []
    for r in rows:
        vals = [_scored_return(p) for p in r["result"].get("per_problem", [])]
        if not vals or any(v is None for v in vals):
            return None
        per_run.append(float(np.mean(vals)))
    return round(float(np.mean(per_run)), 4)


def _old_rule(rows: Sequence[Mapping[str, Any]]) -> bool:
    """Whether any row scored a failed episode by its truncated return (before the fix)."""
    return any(
        not p.get("success", True) and "scored_return" not in p and p.get("v_star") is not None
        for r in rows for p in r["result"].get("per_problem", [])
    )


def _failure_rule(rows: Sequence[Mapping[str, Any]]) -> str:
    """How the rows scored episodes that did not arrive (rows evaluated before the fix lack
    ``scored_return`` on their failed episodes; a problem without a V*, LittleDog joints', has
    no suboptimality for either rule to score)."""
    old = _old_rule(rows)
    if old:
        return (
            "an episode that does not reach the goal within the step limit counts with its truncated "
            "return and as a failure (rows evaluated before the failure-scoring fix; a rerun scores it "
            "with the optimal cost of finishing, never better than V*)"
        )
    return (
        "an episode that does not reach the goal counts as a failure and with its return plus the "
        "cost of finishing from where it stopped (gridworld: the optimal one; footsteps: what the "
        "true-weight plan still pays from that footstep on), never better than V*"
    )


def _distinguishing(entries: Sequence[Mapping[str, Any]]) -> dict[int, str]:
    """For lines that share agent, reward and observation but not their settings, the settings
    that tell them apart (`` [total_timesteps=256]``), keyed by ``id(entry)``; '' elsewhere."""
    import json

    families: dict[tuple, list[Mapping[str, Any]]] = {}
    for e in entries:
        families.setdefault((e["kind"], e["algo"], e["reward"], e["obs"]), []).append(e)
    out: dict[int, str] = {}
    for fam in families.values():
        if len(fam) < 2:
            continue
        keys = sorted({k for e in fam for k in e.get("settings", {})})
        differ = [k for k in keys if len({json.dumps(e.get("settings", {}).get(k)) for e in fam}) > 1]
        for e in fam:
            st = e.get("settings", {})
            out[id(e)] = " [" + ", ".join(f"{k}={st.get(k)}" for k in differ) + "]"
    return out


def _mean_se(values: Sequence[float]) -> tuple[float, float]:
    v = np.asarray(values, dtype=np.float64)
    return float(v.mean()), (float(v.std(ddof=1) / np.sqrt(v.size)) if v.size > 1 else 0.0)


def _fmt(v: float | None, spec: str) -> str:
    return "-" if v is None else format(v + 0.0, spec).replace("-0.0000", "0.0000")


def markdown(doc: dict, timings: Sequence[Mapping[str, Any]] = ()) -> str:
    """The leaderboard page; ``timings`` (from ``<name>.timings.json``) fill the wall-time column."""
    wall = {_entry_key(t): t["wall_seconds"] for t in timings}
    lines = [
        "# Model-free agents (Stable-Baselines3) vs. planners on learned rewards",
        "",
        f"Metric: {doc['metric']}.",
        "",
        "Planners use no environment steps; their wall time is planning plus evaluation. SB3 wall",
        "time is reward learning, training and evaluation on one CPU thread of a shared machine.",
        "'train reached' is the share of training episodes that ended at the goal. 'mean scored",
        "return' is the true return the suboptimality is computed from (a failed episode's return",
        "plus the cost of finishing); 'mean raw return' is what the episodes collected, which for",
        "an episode that stopped early can look better than the planner's.",
        "",
    ]
    order = ("gridworld", "footstep", "littledog")
    benches = sorted({e["benchmark"] for e in doc["entries"]},
                     key=lambda b: (next((i for i, o in enumerate(order) if b.startswith(o)), len(order)), b))
    for bench in benches:
        rows = [x for x in doc["entries"] if x["benchmark"] == bench]
        lines += [
            f"## {bench}",
            "",
            "| agent | reward | obs | suboptimality | success | mean scored return | mean raw return | problems | runs | env steps | wall time (s) | train reached |",
            "|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
        ]
        apart = _distinguishing(rows)
        for e in rows:
            tr = e.get("train_success_rate")
            sub = _fmt(e["suboptimality"], ".4f")
            if e["suboptimality"] is not None and e["seeds"] > 1:
                sub += f" ± {e['suboptimality_se']:.4f}"
            lines.append(
                f"| {e['algo']}{apart.get(id(e), '')} | {_REWARD_LABEL.get(e['reward'], e['reward'])} | {e['obs'] or '-'} | "
                f"{sub} | {100 * e['success_rate']:.0f}% | {_fmt(e.get('mean_scored_return'), '.1f')} | {_fmt(e.get('mean_return'), '.1f')} | "
                f"{e['problems']} | {e['seeds']} | {e['env_steps']:,} | {_fmt(wall.get(_entry_key(e)), '.1f')} | "
                f"{'-' if tr is None else f'{100 * tr:.0f}%'} |"
            )
        if any(e["success_rate"] < 1 for e in rows):
            lines += [
                "",
                "Below 100% success an agent did not reach the goal on some problems within the step "
                "limit; its suboptimality scores those episodes as the metric above says.",
            ]
        if any(e["success_rate"] < 1 and (e["suboptimality"] or 0) < 0 for e in rows):
            lines += [
                "",
                "A negative suboptimality with 0% success is not a good score: the episode ended early "
                "(a fall, an infeasible foothold) with a penalty that costs less than finishing does. "
                "Read the success column first.",
            ]
        lines.append("")
    cmds = sorted({c for e in doc["entries"] for c in e["command"]})
    if cmds:
        lines += ["Made by:", ""] + [f"- `{c}`" for c in cmds] + [""]
    return "\n".join(lines)
