"""Why HAL trails in Table 1: measurements on development boards (issue 11, point 4).

``hal quadruped why`` answers with measurements, not tuning. Everything here runs on the training
board's advice (the paper's protocol: one body-path demonstration, 20 footstep corrections) and
on *development* boards (:data:`~hal_learn.experiments.quadruped.ANALYSIS_SEEDS`), never on
Table 1's held-out seeds. Four questions:

1. **How the two levels' constraints trade off** (:func:`fit_record`): for HAL and its variants,
   the slack left at each level (the 20 corrections' xi, the body demonstration's eta), |w|,
   how many corrections w keeps (prefers the expert's foothold to every alternative) and how
   far the demonstrated body path falls short of the best path under w; swept over C_h / C_l
   (the paper's footnote 6 sets it to t, the footsteps per body-path move) and over unit vs
   scaled margins at each level (eq. 3 as printed; margin scaling, Ratliff et al. 2006, on the
   body path; distance-scaled margins on the corrections, ``CORRECTION_MARGIN_DISTANCE``).
2. **Whether the corrections are where a person would give them** (:func:`correction_census`):
   how bad the robot's foothold was at each corrected step (the expert's regret), whether the
   robot then slipped there in physics, and how clearly the expert's foothold beats the
   alternatives it is constrained against (the gap to the second-best candidate, the near ties).
   A variant keeps only the alternatives clearly worse than the expert's choice (at least half
   the robot's own regret worse: :func:`clear_corrections`), what a person pointing at "the
   correct foothold" asserts.
3. **How close each condition's footholds and body paths are to the expert's** on the
   development boards, step by step in each plan's own stances (the Table 1 harness's foothold
   rows), and
4. **which variants cross more development boards** (every crossing through
   ``hal/LittleDogCrossing-v0``, paired McNemar tests against HAL).

The results go to ``littledog-table1-analysis.{json,md}``; ``build_table1`` puts their notes in
the Table 1 leaderboard.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from hal_learn.advice import GreedyAdvice
from hal_learn.experiments import quadruped as q
from hal_learn.hal import HAL
from hal_learn.runner import Job

__all__ = ["VARIANTS", "learn_variant", "fit_record", "clear_corrections", "correction_census", "why_board_job", "why_jobs",
           "build_analysis", "ANALYSIS_BOARDS"]

#: Development boards crossed by default (the first of ANALYSIS_SEEDS).
ANALYSIS_BOARDS = 20

#: Variants of the learner measured beside Table 1's columns: name -> (label, what it changes).
#: "ratio-<r>" multiplies footnote 6's C_h / C_l = t by r.
VARIANTS: dict[str, tuple[str, str]] = {
    "hal": ("HAL", "Table 1's HAL: unit path margin (footnote 3), distance-scaled correction margins, C_h / C_l = t"),
    "feet": ("Feet only", "the corrections alone"),
    "path": ("Path only", "the body demonstration alone (margin scaling)"),
    "none": ("No learning", "the default weights"),
    "hal-loss": ("HAL (margin scaling)", "margin scaling on the body path"),
    "maxent": ("MaxEnt (path)", "maximum causal entropy IRL on the body demonstration"),
    "expert": ("Expert's plan", "the expert's own plan (the ceiling)"),
    "hal-ratio-0.1": ("HAL, C_h/C_l = t/10", "the body path's slack 10x cheaper"),
    "hal-ratio-0.01": ("HAL, C_h/C_l = t/100", "the body path's slack 100x cheaper"),
    "hal-ratio-10": ("HAL, C_h/C_l = 10t", "the body path's slack 10x dearer"),
    "hal-unit": ("HAL, unit margins everywhere", "eq. 3 as printed: unit margins on the corrections too"),
    "hal-loss-unit": ("HAL (margin scaling), unit correction margins", "margin scaling on the path, unit margins on the corrections"),
    "hal-clear": ("HAL, clear corrections", "each correction only against the alternatives clearly worse than the expert's foothold"),
    "feet-clear": ("Feet only, clear corrections", "the same corrections alone"),
    "hal-loss-clear": ("HAL (margin scaling), clear corrections", "margin scaling on the path, clear corrections"),
}
#: The variants learned by HAL from the paper's advice (or the clear corrections), with their settings.
_HAL_SETTINGS = {
    "hal-ratio-0.1": dict(mode="both", ratio=0.1),
    "hal-ratio-0.01": dict(mode="both", ratio=0.01),
    "hal-ratio-10": dict(mode="both", ratio=10.0),
    "hal-unit": dict(mode="both", unit_greedy=True),
    "hal-loss-unit": dict(mode="both", margin="loss", unit_greedy=True),
    "hal-clear": dict(mode="both", clear=True),
    "feet-clear": dict(mode="low", clear=True),
    "hal-loss-clear": dict(mode="both", margin="loss", clear=True),
}
#: Of a correction's alternatives, "clear" keeps those at least this share of the robot's own
#: regret worse than the expert's foothold (by the expert's cost).
CLEAR_SHARE = 0.5


def clear_corrections(data: "q.TrainingData") -> tuple[GreedyAdvice, ...]:
    """The paper's corrections (same steps, same chosen footholds) with each one's alternatives
    cut to those the expert's cost puts at least CLEAR_SHARE x the robot's regret above its own
    choice: what a person asserts by pointing at the better foothold, not a ranking of near
    ties. Recomputed from the training board and the default weights, as collected."""
    from hal_envs.quadruped.expert import expert_footstep_costs, footstep_corrections
    from hal_envs.quadruped.features import DEFAULT_WEIGHTS
    from hal_envs.quadruped.planner import plan_crossing

    board = q.board_by_name("training")
    plan = plan_crossing(board, DEFAULT_WEIGHTS)
    corr = footstep_corrections(board, DEFAULT_WEIGHTS, len(data.corrections), plan=plan)
    by_step = {c.step: c for c in corr}
    out = []
    for a in data.corrections:
        c = by_step.get(a.state)
        if c is None or c.expert_index != a.chosen_state:
            raise ValueError("the advice files are not the expert's corrections of the default plan; "
                             "`hal quadruped why` analyses the shipped advice (`hal quadruped advice`)")
        cost, _ = expert_footstep_costs(plan.problem, c.stance, c.step)
        gap = cost[np.asarray(a.alternative_states)] - cost[c.expert_index]
        keep = gap >= CLEAR_SHARE * c.regret
        out.append(GreedyAdvice(
            chosen=a.chosen, alternatives=a.alternatives[keep], state=a.state, chosen_state=a.chosen_state,
            alternative_states=tuple(int(s) for s, k in zip(a.alternative_states, keep) if k),
            margins=np.asarray(a.margin_vector)[keep],
        ))
    return tuple(out)


def learn_variant(name: str, data: "q.TrainingData", clear: tuple | None = None):
    """(w, fit result or None) of a variant (a Table 1 column or one of :data:`VARIANTS`)."""
    if name in q.CONDITIONS:
        return q.learn_condition(name, data)
    if name == "expert":
        return None, None
    st = _HAL_SETTINGS[name]
    advice = list(data.corrections)
    if st.get("clear"):
        advice = list(clear if clear is not None else clear_corrections(data))
    if st.get("unit_greedy"):
        advice = [GreedyAdvice(chosen=a.chosen, alternatives=a.alternatives, state=a.state, chosen_state=a.chosen_state,
                               alternative_states=a.alternative_states) for a in advice]
    learner = HAL(mode=st["mode"], margin=st.get("margin", "auto"))
    if "ratio" in st:
        t = learner.ratio_for([data.body_demo])
        learner = HAL(mode=st["mode"], margin=st.get("margin", "auto"), c_high=st["ratio"] * t)
    reward = learner.fit([data.body_demo], advice)
    return reward.w, learner.result_


def fit_record(w: np.ndarray, res, data: "q.TrainingData", clear: tuple | None = None) -> dict:
    """The trade-off a fit struck: |w|, slack per level, corrections kept (w prefers the
    expert's foothold to every alternative; and to every clearly worse one), body-path shortfall."""
    demo = data.body_demo
    norm = float(np.linalg.norm(w))
    kept = float(np.mean([np.all(a.differences @ w > 1e-9) for a in data.corrections]))
    clear_kept = None if clear is None else float(np.mean([np.all(a.differences @ w > 1e-9) for a in clear]))
    mu, _, _ = demo.most_violated(w, loss_scale=0.0)
    shortfall = float(w @ mu - w @ demo.expert_features) / norm if norm > 0 else None
    rec = {
        "w_norm": round(norm, 6),
        "corrections_kept": round(kept, 4),
        "clear_corrections_kept": None if clear_kept is None else round(clear_kept, 4),
        "body_path_shortfall_per_unit_w": None if shortfall is None else round(shortfall, 4),
    }
    if res is not None and hasattr(res, "xi"):
        rec.update(
            xi_sum=round(float(np.sum(res.xi)), 4), xi_n=int(np.size(res.xi)),
            eta=round(float(np.sum(res.eta)), 4) if np.size(res.eta) else None,
            iterations=int(res.iterations), converged=bool(res.converged),
        )
    return rec


def correction_census(data: "q.TrainingData") -> dict:
    """Where the 20 corrections were given (question 2), against what the robot did in physics:
    the default plan on the training board walked through hal/LittleDogCrossing-v0, slips
    charged to the step during which they happened."""
    from hal_envs.quadruped.expert import expert_footstep_costs, footstep_corrections
    from hal_envs.quadruped.features import DEFAULT_WEIGHTS
    from hal_envs.quadruped.planner import plan_crossing

    board = q.board_by_name("training")
    plan = plan_crossing(board, DEFAULT_WEIGHTS)
    fp = plan.footstep_plan
    regrets = []
    for k in range(plan.n_steps):
        cost, ok = expert_footstep_costs(plan.problem, fp.stances[k], k)
        if ok.any() and fp.actions[k] >= 0:
            regrets.append(float(cost[fp.actions[k]] - cost.min()))
    env = q._env()
    env.reset(options={"board": board, "body_path": plan.body_path})
    slips_at, prev, fell_at = [], 0, None
    for k, a in enumerate(plan.actions):
        _, _, term, trunc, info = env.step(int(a))
        slips_at.append(int(info["slips"]) - prev)
        prev = int(info["slips"])
        if info["falls"]:
            fell_at = k
        if term or trunc:
            break
    slipped = np.zeros(plan.n_steps, dtype=bool)
    slipped[: len(slips_at)] = np.asarray(slips_at) > 0
    corr = footstep_corrections(board, DEFAULT_WEIGHTS, len(data.corrections), plan=plan)
    rows = []
    for c in corr:
        cost, _ = expert_footstep_costs(plan.problem, c.stance, c.step)
        gaps = np.sort(cost[c.alternative_indices] - cost[c.expert_index])
        # the foot placed at step k bears weight for the next three swings
        window = slipped[c.step : c.step + 4]
        rows.append({
            "step": int(c.step), "leg": int(c.leg), "regret": round(float(c.regret), 3),
            "alternatives": int(len(gaps)), "gap_to_second_best": round(float(gaps[0]), 4),
            "near_ties": int(np.sum(gaps < 0.1 * c.regret)), "clear_alternatives": int(np.sum(gaps >= CLEAR_SHARE * c.regret)),
            "slip_within_4_steps": bool(window.any()),
        })
    reg = np.asarray(regrets)
    slip_steps = np.flatnonzero(slipped)
    near_correction = [s for s in slip_steps if any(0 <= s - r["step"] < 4 for r in rows)]
    return {
        "steps": int(plan.n_steps),
        "steps_with_regret": int(np.sum(reg > 1e-9)),
        "regret_median_all_steps": round(float(np.median(reg)), 3),
        "regret_min_corrected": round(min(r["regret"] for r in rows), 3),
        "walk": {"success": bool(info["success"]), "fell_at_step": fell_at, "slips": int(prev), "steps_walked": len(slips_at)},
        "steps_with_slips": int(slip_steps.size),
        "slip_steps_within_4_after_a_correction": len(near_correction),
        "corrections_followed_by_a_slip": int(sum(r["slip_within_4_steps"] for r in rows)),
        "median_gap_to_second_best": round(float(np.median([r["gap_to_second_best"] for r in rows])), 4),
        "median_near_ties": float(np.median([r["near_ties"] for r in rows])),
        "median_alternatives": float(np.median([r["alternatives"] for r in rows])),
        "median_clear_alternatives": float(np.median([r["clear_alternatives"] for r in rows])),
        "corrections": rows,
    }


def why_board_job(*, board: str, weights: dict[str, list[float] | None]) -> dict:
    """Every variant's plan on one development board, walked through hal/LittleDogCrossing-v0."""
    import time

    b = q.board_by_name(board)
    expert = q.column_plan("expert", b, None)
    out = {}
    for name, w in weights.items():
        t0 = time.perf_counter()
        plan = expert if name == "expert" else q.column_plan(name, b, w)
        out[name] = q._crossing_row(name, board, b, plan, expert.body_path, time.perf_counter() - t0)
    return {"board": board, "variants": out}


def why_jobs(weights: dict[str, list[float] | None], n_boards: int = ANALYSIS_BOARDS) -> list[Job]:
    if not 1 <= n_boards <= len(q.ANALYSIS_SEEDS):
        raise ValueError(f"n_boards must lie in 1..{len(q.ANALYSIS_SEEDS)}, got {n_boards}")
    return [Job(id=f"why/board=procedural-{s}", fn="hal_learn.experiments.quadruped_why:why_board_job",
                kwargs={"board": f"procedural-{s}", "weights": weights}) for s in q.ANALYSIS_SEEDS[:n_boards]]


def learn_everything(data: "q.TrainingData") -> tuple[dict, dict]:
    """(weights per variant, fit record per variant)."""
    clear = clear_corrections(data)
    weights, fits = {}, {}
    for name in VARIANTS:
        w, res = learn_variant(name, data, clear)
        weights[name] = None if w is None else [round(float(v), 9) for v in w]
        fits[name] = None if w is None else fit_record(w, res, data, clear)
    return weights, fits


def build_analysis(rows: dict, fits: dict, census: dict, out_dir: str | os.PathLike, *, command: str = "") -> dict:
    """Write ``littledog-table1-analysis.{json,md}`` from the crossings' rows and the fits."""
    import json

    from hal_learn._io import atomic_write_bytes
    from hal_learn.experiments.leaderboard import dump_json
    from hal_learn.experiments.stats import mcnemar_exact

    ok = sorted((r for r in rows.values() if r.get("status") == "ok" and r["id"].startswith("why/")), key=lambda r: r["id"])
    per_board = {r["result"]["board"]: {v: {k: x for k, x in row.items() if k not in q.WALL_CLOCK_FIELDS}
                                        for v, row in r["result"]["variants"].items()} for r in ok}
    boards = list(per_board)
    names = [v for v in VARIANTS if all(v in per_board[b] for b in boards)] if boards else []
    crossing = {}
    for i, v in enumerate(names):
        crossing[v] = q.group_summary([per_board[b][v] for b in boards], np.random.default_rng([q.BOOTSTRAP_SEED, 99, i]))
        if v != "hal":
            a_only, b_only, p = mcnemar_exact([per_board[b][v]["success"] for b in boards], [per_board[b]["hal"]["success"] for b in boards])
            crossing[v]["vs_hal"] = {"only_this": a_only, "only_hal": b_only, "p": float(f"{p:.4g}")}
    doc = {
        "benchmark": "littledog-table1-analysis",
        "title": "Why HAL trails in Table 1: measurements on development boards",
        "command": command,
        "gait_profile": q.gait_profile_name(),
        "boards": boards,
        "variants": {v: {"label": VARIANTS[v][0], "what": VARIANTS[v][1]} for v in VARIANTS},
        "fits": fits,
        "corrections": census,
        "crossings": crossing,
        "per_board": per_board,
    }
    doc = json.loads(json.dumps(doc, default=q._json_default))
    doc["notes"] = analysis_notes(doc)
    out = Path(out_dir)
    atomic_write_bytes(out / q.ANALYSIS_FILE, dump_json(doc, "littledog-table1-analysis"))
    atomic_write_bytes(out / "littledog-table1-analysis.md", _markdown(doc).encode())
    return doc


def _f(x, fmt: str = ".3g") -> str:
    return "-" if x is None else format(x, fmt)


def analysis_notes(doc: dict) -> list[str]:
    """The findings, each with its numbers (the Table 1 leaderboard's notes)."""
    f, c, x = doc["fits"], doc["corrections"], doc["crossings"]
    n = len(doc["boards"])
    lines = []

    def rate(v: str) -> str:
        s = x.get(v)
        return "-" if s is None else f"{s['successes']}/{s['boards']}"

    h = f["hal"]
    lines.append(
        f"- **The two levels' constraints fight, and the body path's unit margin wins by shrinking w.** HAL's fit leaves "
        f"xi = {_f(h['xi_sum'], '.1f')} of {h['xi_n']} units of slack on the corrections and eta = {_f(h['eta'], '.2f')} on the body "
        f"path (more than its unit margin), at |w| = {_f(h['w_norm'], '.2f')}; the corrections alone (Feet only) keep "
        f"xi = {_f(f['feet']['xi_sum'], '.1f')} at |w| = {_f(f['feet']['w_norm'], '.2f')}. A unit margin against paths one cell "
        f"off the demonstration cannot be met by any moderate w, so the path constraint pays eta >= 1 whatever w does and "
        f"grows with |w| wherever the demonstration is not optimal: it acts as a pull towards w = 0. Made dearer "
        f"(C_h/C_l = 10t) HAL collapses to |w| = {_f(f['hal-ratio-10']['w_norm'], '.1e')} (xi = {_f(f['hal-ratio-10']['xi_sum'], '.1f')}); "
        f"made cheaper (t/10, t/100) |w| = {_f(f['hal-ratio-0.1']['w_norm'], '.2f')}, {_f(f['hal-ratio-0.01']['w_norm'], '.2f')} and "
        f"the corrections kept rise from {_pct(h['corrections_kept'])} to {_pct(f['hal-ratio-0.1']['corrections_kept'])}, "
        f"{_pct(f['hal-ratio-0.01']['corrections_kept'])}, while the body path's shortfall under w grows from "
        f"{_f(h['body_path_shortfall_per_unit_w'], '.2f')} to {_f(f['hal-ratio-0.1']['body_path_shortfall_per_unit_w'], '.2f')}, "
        f"{_f(f['hal-ratio-0.01']['body_path_shortfall_per_unit_w'], '.2f')} per unit |w|. Development boards crossed (of {n}): "
        f"HAL {rate('hal')}, t/10 {rate('hal-ratio-0.1')}, t/100 {rate('hal-ratio-0.01')}, 10t {rate('hal-ratio-10')}.")
    lines.append(
        f"- **Unit vs scaled margins.** Eq. 3 as printed (unit margins on the corrections too) collapses: |w| = "
        f"{_f(f['hal-unit']['w_norm'], '.1e')}, xi = {_f(f['hal-unit']['xi_sum'], '.1f')} of 20, {rate('hal-unit')} boards. Margin "
        f"scaling on the body path (HAL (margin scaling)) keeps |w| = {_f(f['hal-loss']['w_norm'], '.2f')} but leaves eta = "
        f"{_f(f['hal-loss']['eta'], '.0f')} (the demonstration is far from optimal for every linear w) and crosses "
        f"{rate('hal-loss')}; with unit correction margins {_f(f['hal-loss-unit']['w_norm'], '.2f')} and {rate('hal-loss-unit')}.")
    lines.append(
        f"- **The corrections are where the robot stepped badly, but not where the expert's foothold is clearly best.** "
        f"The 20 corrected steps are the default plan's worst by the expert's cost (regret >= {c['regret_min_corrected']:.1f}, "
        f"against a median of {c['regret_median_all_steps']:.2f} over all {c['steps']} steps); "
        f"{c['corrections_followed_by_a_slip']} of them were followed by a slip of that foot in physics "
        f"({c['walk']['slips']} slips in the default walk, {c['steps_with_slips']} steps with one). Each asks the expert's foothold "
        f"to beat a median of {c['median_alternatives']:.0f} alternatives, of which a median {c['median_near_ties']:.0f} are within a tenth "
        f"of the robot's regret of it (median gap to the second-best candidate {c['median_gap_to_second_best']:.2f}, the regret "
        f"itself >= {c['regret_min_corrected']:.1f}); only {c['median_clear_alternatives']:.0f} are clearly worse (by half the regret). "
        f"Kept to those (clear corrections) the advice becomes nearly consistent: Feet only leaves xi = "
        f"{_f(f['feet-clear']['xi_sum'], '.2f')} of 20 (paper's corrections: {_f(f['feet']['xi_sum'], '.1f')}), HAL "
        f"{_f(f['hal-clear']['xi_sum'], '.1f')} at |w| = {_f(f['hal-clear']['w_norm'], '.2f')} with eta = {_f(f['hal-clear']['eta'], '.1f')}, and "
        f"HAL keeps {_pct(f['hal-clear']['clear_corrections_kept'])} of the clear corrections (Table 1's HAL "
        f"{_pct(h['clear_corrections_kept'])}). Development boards crossed: HAL, clear corrections {rate('hal-clear')}; Feet only, clear "
        f"{rate('feet-clear')}; HAL (margin scaling), clear {rate('hal-loss-clear')} (Table 1's HAL {rate('hal')}, Feet only {rate('feet')}).")
    fh = [(v, x[v]) for v in ("hal", "feet", "path", "none", "hal-loss", "maxent", "expert") if v in x]
    if fh:
        lines.append(
            "- **How close the footholds and body paths are to the expert's** (development boards, each plan in its own "
            "stances): " + "; ".join(
                f"{VARIANTS[v][0]} {_pct(s['expert_agreement'])} of footholds the expert's, {_f(s['expert_distance_cm'], '.1f')} cm "
                f"from it, regret {_f(s['expert_regret'], '.2f')}, body path {_f(s['body_path_distance_cm'], '.1f')} cm off, "
                f"crossed {s['successes']}/{s['boards']}" for v, s in fh) + ".")
    return lines


def _pct(v) -> str:
    return "-" if v is None else f"{100 * v:.0f}%"


def _markdown(doc: dict) -> str:
    lines = [f"# {doc['title']}", "",
             f"Gait profile **{doc['gait_profile']}**; {len(doc['boards'])} development boards "
             f"({doc['boards'][0] if doc['boards'] else '-'} .. {doc['boards'][-1] if doc['boards'] else '-'}, difficulty "
             f"{q.TESTING_DIFFICULTY}), none of Table 1's held-out seeds. Training data: the shipped advice "
             "(`hal_learn/data/quadruped/`).", "", "## Findings", ""] + doc["notes"]
    lines += ["", "## The fits (training board's advice)", "",
              "| variant | what it changes | abs(w) | xi (corrections) | eta (body path) | corrections kept (all / clear alternatives) | body path shortfall / abs(w) | dev boards crossed | vs HAL (only this / only HAL, p) |",
              "|---|---|---:|---:|---:|---:|---:|---:|---|"]
    for v, (label, what) in VARIANTS.items():
        fr = doc["fits"].get(v) or {}
        s = doc["crossings"].get(v)
        cross = "-" if s is None else f"{s['successes']}/{s['boards']} [{100 * s['success_wilson95'][0]:.0f}, {100 * s['success_wilson95'][1]:.0f}]"
        vs = "" if s is None or "vs_hal" not in s else f"{s['vs_hal']['only_this']} / {s['vs_hal']['only_hal']}, p = {s['vs_hal']['p']:.2g}"
        xi = "-" if fr.get("xi_sum") is None else f"{fr['xi_sum']:.2f} of {fr['xi_n']}"
        lines.append(f"| {label} | {what} | {_f(fr.get('w_norm'), '.3g')} | {xi} | {_f(fr.get('eta'), '.3g')} | "
                     f"{_pct(fr.get('corrections_kept'))} / {_pct(fr.get('clear_corrections_kept'))} | {_f(fr.get('body_path_shortfall_per_unit_w'), '.3g')} | {cross} | {vs} |")
    c = doc["corrections"]
    lines += ["", "## The 20 corrections (training board, default plan)", "",
              f"Default plan walked: crossed {c['walk']['success']}, {c['walk']['slips']} slips, fell at step {c['walk']['fell_at_step']}.", "",
              "| step | leg | regret of the robot's foothold | alternatives | gap to 2nd best | near ties (< regret/10) | clearly worse (>= regret/2) | slip within 4 steps |",
              "|---:|---:|---:|---:|---:|---:|---:|---|"]
    for r in c["corrections"]:
        lines.append(f"| {r['step']} | {r['leg']} | {r['regret']:.2f} | {r['alternatives']} | {r['gap_to_second_best']:.3f} | "
                     f"{r['near_ties']} | {r['clear_alternatives']} | {'yes' if r['slip_within_4_steps'] else 'no'} |")
    lines += ["", "## Crossings of the development boards", "",
              "| variant | crossed [Wilson 95%] | falls | median time (s) | expert's footholds | foothold distance (cm) | expert regret | body path distance (cm) |",
              "|---|---:|---:|---:|---:|---:|---:|---:|"]
    for v, s in doc["crossings"].items():
        lines.append(f"| {VARIANTS[v][0]} | {s['successes']}/{s['boards']} [{100 * s['success_wilson95'][0]:.0f}, {100 * s['success_wilson95'][1]:.0f}] | "
                     f"{s['falls']} | {_f(s['crossing_time_median'], '.1f')} | {_pct(s['expert_agreement'])} | {_f(s['expert_distance_cm'], '.2f')} | "
                     f"{_f(s['expert_regret'], '.3f')} | {_f(s['body_path_distance_cm'], '.1f')} |")
    if doc.get("command"):
        lines += ["", f"Made by: `{doc['command']}`"]
    return "\n".join(lines) + "\n"
