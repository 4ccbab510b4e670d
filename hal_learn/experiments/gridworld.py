"""The gridworld experiments of the paper's Figure 2(b) and 2(c), as runner jobs.

Protocol (Section 4.1, footnote 6). A *run* fixes the true weights w* (``true_weights`` with a
per-run reward seed). Training MDPs and 25 held-out MDPs are fresh gridworlds (own room
distributions, own cells) from per-run seeds. For each training MDP the expert gives one
demonstration:

- flat apprenticeship learning gets its full optimal trajectory (one training example per
  action); the learner plans on the full grid (exact, = full value iteration);
- HAL gets a room path (one example per room-to-room action) plus an equal number of greedy
  low-level actions at states drawn from its trajectory; it plans hierarchically. The room
  path is, by default, the expert's optimal policy in the room MDP (``room_advice="optimal"``:
  Section 3.2's high-level advice is a policy of the high-level MDP); with
  ``room_advice="trajectory"`` it is the rooms the expert's optimal low-level trajectory
  passes through, which the averaged room model need not find optimal.

Figure 2(b) gives both learners the same number of training examples: demonstrations are taken
whole, MDP after MDP, and the last one is cut to a prefix so that the count is exact (for HAL:
the room path's prefix with an equal number of greedy actions). Figure 2(c) varies the number of
training MDPs and compares HAL with its own high-level-only and low-level-only constraints on
the same data.

Metric. For a learned w and a held-out MDP, the policy is the learner's controller (flat or
hierarchical) planned with w; its *suboptimality* is (V* - V^pi) / |V*|, with V the true return
(sum of w* . phi over the visited cells, start to goal) and V* the optimum. Each run averages
over its held-out MDPs; a point reports the mean and standard error over runs.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from hal_envs.gridworld import Expert, flat_plan, hierarchical_plan, make_gridworld, true_weights
from hal_envs.tabular import path_return, planning_horizon
from hal_learn.advice import GreedyAdvice, PathDemo
from hal_learn.evaluate import suboptimality
from hal_learn.flat import FlatApprenticeship
from hal_learn.hal import HAL
from hal_learn.runner import Job

__all__ = [
    "LEARNERS",
    "Protocol",
    "FIG2B_FULL",
    "FIG2B_QUICK",
    "FIG2C_FULL",
    "FIG2C_QUICK",
    "fig2b_jobs",
    "fig2c_jobs",
    "fig2b_job",
    "fig2c_job",
    "reward_seed",
    "training_mdp_seeds",
    "holdout_mdp_seeds",
]

ROOM_ADVICE = ("optimal", "trajectory")
#: Advice domains (saved in advice files, checked when loading): cell-level advice and full
#: trajectories, and room-level paths.
CELL_DOMAIN = "gridworld"
ROOM_DOMAIN = "gridworld-rooms"
#: The learners each panel runs by default (their rows are the committed leaderboards').
METHODS_2B = ("hal", "flat")
METHODS_2C = ("hal", "high", "low")
#: Every learner the harness can put in a panel: HAL and its single-level modes (hierarchical
#: controller, room path + greedy advice), and the flat learners on full trajectories (flat
#: controller): max-margin planning, maximum causal entropy IRL, Abbeel & Ng's projection
#: method and behaviour cloning.
LEARNERS = ("hal", "high", "low", "flat", "maxent", "projection", "bc")
FLAT_LEARNERS = ("flat", "maxent", "projection", "bc")
#: The paper's grid (footnote 6): 10 x 10 rooms of 10 x 10 cells, 111 x 111.
ROOMS_PER_SIDE = 10
ROOM_SIZE = 10
_MODE = {"hal": "both", "high": "high", "low": "low"}
# Held-out and training seeds live in disjoint blocks of one run's seed range.
_SEED_BLOCK = 100_000
_HOLDOUT_OFFSET = 50_000


@dataclass(frozen=True)
class Protocol:
    """One profile of a Figure 2 experiment."""

    runs: int
    """Independent runs (each with its own true weights and MDPs)."""
    holdout: int
    """Held-out MDPs per run."""
    xs: tuple[int, ...]
    """Training examples (2b) or training MDPs (2c)."""
    seed: int = 0
    """Base seed of the whole experiment."""
    room_advice: str = "optimal"
    """HAL's room path: "optimal" in the room MDP, or "trajectory" (psi of the expert's path)."""
    nonpositive: bool = True
    """Learners constrain w <= 0 (costs); False learns w of either sign, planned with a horizon."""
    rooms_per_side: int = ROOMS_PER_SIDE
    """Rooms per side of the grid (paper: 10)."""
    room_size: int = ROOM_SIZE
    """Cells per side of a room (paper: 10); the grid is rooms_per_side x (room_size + 1) + 1 wide."""

    def __post_init__(self) -> None:
        if self.room_advice not in ROOM_ADVICE:
            raise ValueError(f"room_advice must be one of {ROOM_ADVICE}, got {self.room_advice!r}")
        if self.runs < 1 or self.holdout < 1:
            raise ValueError(f"runs and holdout must be >= 1, got runs={self.runs}, holdout={self.holdout}")
        if not self.xs or any(int(x) != x or x < 1 for x in self.xs):
            raise ValueError(f"xs must be positive integers, got {self.xs}")
        if self.rooms_per_side < 2 or self.room_size < 2:
            raise ValueError(
                f"rooms_per_side and room_size must be >= 2 (doors of width 2 need rooms of 2 cells), "
                f"got rooms_per_side={self.rooms_per_side}, room_size={self.room_size}"
            )

    @property
    def grid(self) -> dict:
        """The grid-size kwargs of the jobs: empty for the paper's grid, so its ids stay."""
        if (self.rooms_per_side, self.room_size) == (ROOMS_PER_SIDE, ROOM_SIZE):
            return {}
        return {"rooms_per_side": int(self.rooms_per_side), "room_size": int(self.room_size)}


FIG2B_FULL = Protocol(runs=10, holdout=25, xs=(25, 50, 100, 200, 400, 800, 1600))
FIG2B_QUICK = Protocol(runs=2, holdout=5, xs=(50, 200, 800))
FIG2C_FULL = Protocol(runs=10, holdout=25, xs=(1, 2, 3, 5, 7, 10))
FIG2C_QUICK = Protocol(runs=2, holdout=5, xs=(1, 2, 4))


def _run_base(seed: int, run: int) -> int:
    return (int(seed) * 1000 + int(run)) * _SEED_BLOCK


def reward_seed(seed: int, run: int) -> int:
    """The seed of run ``run``'s true weights: w* = ``true_weights(reward_seed(seed, run))``."""
    return int(seed) * 1000 + int(run)


def training_mdp_seeds(seed: int, run: int, n: int) -> list[int]:
    """The first n training-MDP seeds of (seed, run): the MDPs the learners' data come from."""
    return [_run_base(seed, run) + i for i in range(n)]


def holdout_mdp_seeds(seed: int, run: int, n: int) -> list[int]:
    """The first n held-out MDP seeds of (seed, run): the MDPs every learner is scored on."""
    return [_run_base(seed, run) + _HOLDOUT_OFFSET + k for k in range(n)]


Grid = tuple[int, int]
_PAPER_GRID: Grid = (ROOMS_PER_SIDE, ROOM_SIZE)


@lru_cache(maxsize=512)
def _world(mdp_seed: int, grid: Grid = _PAPER_GRID):
    return make_gridworld(mdp_seed, rooms_per_side=grid[0], room_size=grid[1])


@lru_cache(maxsize=512)
def _expert(mdp_seed: int, reward_seed: int, grid: Grid = _PAPER_GRID) -> Expert:
    return Expert(_world(mdp_seed, grid), true_weights(reward_seed))


@lru_cache(maxsize=64)
def _holdout_optima(seed: int, run: int, holdout: int, grid: Grid = _PAPER_GRID) -> tuple[float, ...]:
    rs = reward_seed(seed, run)
    base = _run_base(seed, run) + _HOLDOUT_OFFSET
    out = []
    for k in range(holdout):
        ex = _expert(base + k, rs, grid)
        out.append(path_return(ex.world.mdp, ex.trajectory, ex.reward))
    return tuple(out)


def _grid(rooms_per_side: int, room_size: int) -> Grid:
    return (int(rooms_per_side), int(room_size))


def _evaluate(w: np.ndarray, controller: str, seed: int, run: int, holdout: int, grid: Grid = _PAPER_GRID) -> list[float]:
    rs = reward_seed(seed, run)
    base = _run_base(seed, run) + _HOLDOUT_OFFSET
    optima = _holdout_optima(seed, run, holdout, grid)
    subs = []
    for k in range(holdout):
        ex = _expert(base + k, rs, grid)
        if controller == "flat":
            path = flat_plan(ex.world, w)
        else:
            path = hierarchical_plan(ex.world, w).path
        subs.append(suboptimality(optima[k], path_return(ex.world.mdp, path, ex.reward)))
    return subs


# A worker runs many jobs of one run, and they share their training data: computed once per
# worker (both are immutable: a frozen PathDemo and a tuple of frozen GreedyAdvice).
@lru_cache(maxsize=1024)
def _hal_data(
    seed: int, run: int, mdp_index: int, room_advice: str, n_high: int | None = None, grid: Grid = _PAPER_GRID
) -> tuple[PathDemo, tuple[GreedyAdvice, ...]]:
    """HAL's advice from training MDP mdp_index: room path (or its prefix) + as many greedy actions."""
    ex = _expert(_run_base(seed, run) + mdp_index, reward_seed(seed, run), grid)
    rooms = ex.optimal_room_path if room_advice == "optimal" else ex.room_path
    demo = PathDemo(ex.high_mdp, rooms, low_level_steps=int(ex.trajectory.size - 1), name=f"mdp{mdp_index}", domain=ROOM_DOMAIN)
    if n_high is not None and n_high < demo.n_actions:
        demo = demo.prefix(n_high)
    rng = np.random.default_rng([int(seed), int(run), int(mdp_index), 0xAD71CE])
    choices = ex.greedy_advice(demo.n_actions, rng)
    advice = tuple(GreedyAdvice.from_mdp(ex.world.mdp, g.state, g.chosen) for g in choices)
    return demo, advice


@lru_cache(maxsize=1024)
def _flat_demo(seed: int, run: int, mdp_index: int, grid: Grid = _PAPER_GRID) -> PathDemo:
    ex = _expert(_run_base(seed, run) + mdp_index, reward_seed(seed, run), grid)
    return PathDemo(ex.world.mdp, ex.trajectory, name=f"mdp{mdp_index}", domain=CELL_DOMAIN)


def _fit_summary(res) -> dict:
    return {
        "iterations": res.iterations,
        "converged": bool(res.converged),
        "final_violation": round(float(res.final_violation), 9),
        "n_low_constraints": res.n_low_constraints,
        "n_high_constraints": res.n_high_constraints,
        "fit_seconds": res.seconds,
        "qp_seconds_per_iteration": res.qp_seconds_per_iteration,
    }


def _hal_budget(
    seed: int, run: int, budget: int, room_advice: str, grid: Grid = _PAPER_GRID
) -> tuple[list[PathDemo], list[GreedyAdvice], int]:
    demos, advice, used, i = [], [], 0, 0
    while used < budget:
        demo, adv = _hal_data(seed, run, i, room_advice, grid=grid)
        per = 2 * demo.n_actions
        if used + per > budget:
            n_high = (budget - used + 1) // 2
            demo, adv = _hal_data(seed, run, i, room_advice, n_high=n_high, grid=grid)
            adv = adv[: budget - used - demo.n_actions]
        demos.append(demo)
        advice.extend(adv)
        used += demo.n_actions + len(adv)
        i += 1
    return demos, advice, i


def _flat_budget(seed: int, run: int, budget: int, grid: Grid = _PAPER_GRID) -> tuple[list[PathDemo], int]:
    demos, used, i = [], 0, 0
    while used < budget:
        demo = _flat_demo(seed, run, i, grid)
        if used + demo.n_actions > budget:
            demo = demo.prefix(budget - used)
        demos.append(demo)
        used += demo.n_actions
        i += 1
    return demos, i


def _flat_learner(method: str, nonpositive: bool):
    """The flat learners of the harness, each with the protocol's sign prior."""
    from hal_learn.bc import BehaviourCloning
    from hal_learn.maxent import MaxEntIRL

    if method == "flat":
        return FlatApprenticeship(nonpositive=nonpositive)
    if method == "projection":
        return FlatApprenticeship(method="projection", nonpositive=nonpositive)
    if method == "maxent":
        return MaxEntIRL(nonpositive=nonpositive)
    if method == "bc":
        return BehaviourCloning(nonpositive=nonpositive)
    raise ValueError(f"method must be one of {FLAT_LEARNERS}, got {method!r}")


def _result_summary(res) -> dict:
    if hasattr(res, "n_low_constraints"):
        return _fit_summary(res)
    return res.summary()


def _bc_policy_reach(w: np.ndarray, seed: int, run: int, holdout: int, grid: Grid) -> float:
    """Share of held-out MDPs on which the cloned policy itself (no planner) reaches the goal
    within the planning horizon (twice the fewest steps)."""
    from hal_learn.bc import greedy_rollout

    base = _run_base(seed, run) + _HOLDOUT_OFFSET
    hits = 0
    for k in range(holdout):
        mdp = _world(base + k, grid).mdp
        path = greedy_rollout(mdp, w, max_steps=planning_horizon(mdp))
        hits += bool(mdp.terminal[path[-1]])
    return hits / holdout


def _scored_row(w: np.ndarray, res, *, examples: int, n_mdps: int, controller: str, seed: int, run: int, holdout: int, grid: Grid) -> dict:
    """A Figure 2 row: w scored on the run's held-out MDPs under ``controller``, with its fit record."""
    subs = _evaluate(w, controller, seed, run, holdout, grid)
    return {
        "examples": int(examples),
        "training_mdps": int(n_mdps),
        "suboptimality": float(np.mean(subs)),
        "per_mdp": [round(s, 9) for s in subs],
        "w": [round(float(v), 9) for v in w],
        **_result_summary(res),
    }


def _flat_row(method: str, demos: list[PathDemo], n_mdps: int, *, seed: int, run: int, holdout: int, nonpositive: bool, grid: Grid) -> dict:
    learner = _flat_learner(method, nonpositive)
    reward = learner.fit(demos)
    row = _scored_row(
        reward.w, learner.result_, examples=sum(d.n_actions for d in demos), n_mdps=n_mdps,
        controller="flat", seed=seed, run=run, holdout=holdout, grid=grid,
    )
    if method == "bc":
        row["policy_reached_goal"] = round(_bc_policy_reach(reward.w, seed, run, holdout, grid), 6)
    return row


def _hal_row(mode: str, demos: list[PathDemo], advice: list[GreedyAdvice], n_mdps: int, *, seed: int, run: int, holdout: int, nonpositive: bool, grid: Grid) -> dict:
    learner = HAL(mode=mode, nonpositive=nonpositive)
    w = learner.fit(demos, advice).w
    return _scored_row(
        w, learner.result_, examples=sum(d.n_actions for d in demos) + len(advice), n_mdps=n_mdps,
        controller="hierarchical", seed=seed, run=run, holdout=holdout, grid=grid,
    )


def fig2b_job(
    *,
    seed: int,
    run: int,
    budget: int,
    method: str,
    holdout: int,
    room_advice: str = "optimal",
    nonpositive: bool = True,
    rooms_per_side: int = ROOMS_PER_SIDE,
    room_size: int = ROOM_SIZE,
) -> dict:
    """One point of Figure 2(b): a learner trained on ``budget`` expert actions, evaluated."""
    grid = _grid(rooms_per_side, room_size)
    if method == "hal":
        demos, advice, n_mdps = _hal_budget(seed, run, budget, room_advice, grid)
        return _hal_row("both", demos, advice, n_mdps, seed=seed, run=run, holdout=holdout, nonpositive=nonpositive, grid=grid)
    if method in FLAT_LEARNERS:
        demos, n_mdps = _flat_budget(seed, run, budget, grid)
        return _flat_row(method, demos, n_mdps, seed=seed, run=run, holdout=holdout, nonpositive=nonpositive, grid=grid)
    raise ValueError(f"method must be one of {('hal',) + FLAT_LEARNERS}, got {method!r}")


def fig2c_job(
    *,
    seed: int,
    run: int,
    n_mdps: int,
    method: str,
    holdout: int,
    room_advice: str = "optimal",
    nonpositive: bool = True,
    rooms_per_side: int = ROOMS_PER_SIDE,
    room_size: int = ROOM_SIZE,
) -> dict:
    """One point of Figure 2(c): HAL or a single-level variant on n_mdps training MDPs (or a
    flat learner on the same MDPs' full trajectories, planned flat)."""
    grid = _grid(rooms_per_side, room_size)
    if method in FLAT_LEARNERS:
        demos = [_flat_demo(seed, run, i, grid) for i in range(n_mdps)]
        return _flat_row(method, demos, n_mdps, seed=seed, run=run, holdout=holdout, nonpositive=nonpositive, grid=grid)
    if method not in METHODS_2C:
        raise ValueError(f"method must be one of {METHODS_2C + FLAT_LEARNERS}, got {method!r}")
    demos, advice = [], []
    for i in range(n_mdps):
        d, a = _hal_data(seed, run, i, room_advice, grid=grid)
        demos.append(d)
        advice.extend(a)
    return _hal_row(_MODE[method], demos, advice, n_mdps, seed=seed, run=run, holdout=holdout, nonpositive=nonpositive, grid=grid)


def _advice_tag(p: Protocol) -> str:
    tag = "" if p.room_advice == "optimal" else f"/advice={p.room_advice}"
    tag += "" if p.nonpositive else "/signfree"
    return tag + ("" if not p.grid else f"/grid={p.rooms_per_side}x{p.room_size}")


def _variant_kwargs(p: Protocol) -> dict:
    # Only non-default settings enter the kwargs, so default jobs keep their ids and kwargs.
    kw = {"room_advice": p.room_advice}
    if not p.nonpositive:
        kw["nonpositive"] = False
    return {**kw, **p.grid}


REFERENCE_WEIGHTS = ("true", "uniform", "zero")
CONTROLLERS = ("flat", "hierarchical")


def reference_job(
    *, seed: int, run: int, weights: str, controller: str, holdout: int, rooms_per_side: int = ROOMS_PER_SIDE, room_size: int = ROOM_SIZE
) -> dict:
    """Suboptimality of fixed, unlearned weights: the true w* (each controller's floor), the
    uniform cost w = -1 (every active feature costs 1) and w = 0 (fewest steps)."""
    if weights not in REFERENCE_WEIGHTS:
        raise ValueError(f"weights must be one of {REFERENCE_WEIGHTS}, got {weights!r}")
    if controller not in CONTROLLERS:
        raise ValueError(f"controller must be one of {CONTROLLERS}, got {controller!r}")
    n = int(true_weights(0).size)
    w = {"true": true_weights(reward_seed(seed, run)), "uniform": -np.ones(n), "zero": np.zeros(n)}[weights]
    subs = _evaluate(w, controller, seed, run, holdout, _grid(rooms_per_side, room_size))
    return {"suboptimality": float(np.mean(subs)), "per_mdp": [round(v, 9) for v in subs]}


def reference_jobs(p: Protocol) -> list[Job]:
    return [
        Job(
            id=f"reference/seed={p.seed}/run={r}/weights={wt}/controller={c}" + ("" if not p.grid else f"/grid={p.rooms_per_side}x{p.room_size}"),
            fn="hal_learn.experiments.gridworld:reference_job",
            kwargs={"seed": p.seed, "run": r, "weights": wt, "controller": c, "holdout": p.holdout, **p.grid},
        )
        for r in range(p.runs)
        for wt in REFERENCE_WEIGHTS
        for c in CONTROLLERS
    ]


def _figure_jobs(p: Protocol, figure: str, x_kwarg: str, x_tag: str, methods: tuple[str, ...]) -> list[Job]:
    """The reference jobs plus one job per (run, x, method) of a Figure 2 panel."""
    return reference_jobs(p) + [
        Job(
            id=f"{figure}/seed={p.seed}/run={r}/{x_tag}={x}/method={m}{_advice_tag(p)}",
            fn=f"hal_learn.experiments.gridworld:{figure}_job",
            kwargs={"seed": p.seed, "run": r, x_kwarg: x, "method": m, "holdout": p.holdout, **_variant_kwargs(p)},
        )
        for r in range(p.runs)
        for x in p.xs
        for m in methods
    ]


def _check_learners(methods: Sequence[str] | None, default: tuple[str, ...]) -> tuple[str, ...]:
    if methods is None:
        return default
    methods = tuple(methods)
    bad = [m for m in methods if m not in LEARNERS]
    if bad or not methods or len(set(methods)) != len(methods):
        raise ValueError(f"learners must be distinct names from {LEARNERS}, got {list(methods)}")
    return methods


def fig2b_jobs(p: Protocol, methods: Sequence[str] | None = None) -> list[Job]:
    """Figure 2(b)'s jobs for the given learners (default: HAL and flat AL, the committed rows).

    ``high`` and ``low`` belong to Figure 2(c) (they need a number of MDPs, not a budget)."""
    ms = _check_learners(methods, METHODS_2B)
    if set(ms) & {"high", "low"}:
        raise ValueError("Figure 2(b) has no 'high'/'low' learners (they are Figure 2(c)'s single-level HAL modes)")
    return _figure_jobs(p, "fig2b", "budget", "budget", ms)


def fig2c_jobs(p: Protocol, methods: Sequence[str] | None = None) -> list[Job]:
    """Figure 2(c)'s jobs (default: HAL, high-level only, low-level only)."""
    return _figure_jobs(p, "fig2c", "n_mdps", "mdps", _check_learners(methods, METHODS_2C))

