"""A synthetic expert standing in for the paper's human teacher (Section 4.2.2).

The paper's training data were "a single high-level path demonstration across the training
terrain, and 20 low-level footstep demonstrations": where "the robot stepped in a suboptimal
location", a person "indicated the correct greedy foot placement". Here a documented,
physically motivated footstep cost plays the person. It scores a foothold by (1) flatness at
the foot's own scale (height spread under the 1 cm foot sphere), (2) distance to edges and drops,
(3) slope under the foot, (4) the stability margin of the support triangle the next swing will
stand on (distance of the centre of mass from its edges), (5) the kinematic margin (how close
the leg is to full stretch), (6) clearance of the swing over the terrain between the old and
new foothold, and (7) distance from home. Terms are thresholded, squared and combined with a
max, so the cost is *not* linear in the learner's features and learning is real. From it come
the two kinds of advice: a body-path demonstration (the expert's own body path, planned with a
body cost built from the same terrain terms, as a state path of the body-path TabularMDP) and
footstep corrections (:func:`footstep_corrections`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from ..cache import per_object
from ..tabular import check_weights
from . import kinematics as kin
from .bodypath import body_path_model, plan_body_path, trunk_lowest, trunk_max_map
from .features import CM, DEFAULT_WEIGHTS, N_FEATURES
from .footstep import (
    CANDIDATE_OFFSETS,
    HOME_CANDIDATE,
    HOME_XY,
    FootstepPlan,
    FootstepProblem,
    apply_footstep,
    body_attitude,
    candidate_features,
    make_problem,
    stance_partners,
)
from .planner import CrossingPlan, plan_crossing
from .terrain import Board

__all__ = [
    "ExpertMaps",
    "expert_maps",
    "expert_cost_terms",
    "expert_footstep_costs",
    "expert_foothold",
    "expert_body_costs",
    "expert_body_path",
    "expert_crossing",
    "FootstepCorrection",
    "footstep_corrections",
    "DEFAULT_N_CORRECTIONS",
]

# --- the expert's tuning knobs (all lengths in cm unless stated) ---------------------------
FLAT_TOLERANCE = 0.5  # height spread under the foot (cm) that still counts as flat
EDGE_SPREAD = 1.5  # a cell is an edge when the height spread within 1 cm exceeds this (cm)
EDGE_SAFE_DISTANCE = 4.0  # feet closer than this to an edge (cm) are penalised (a log crest is 2 cm from its flanks)
EDGE_WEIGHT = 10.0  # cost of a foot right on an edge
SLOPE_TOLERANCE = 0.25  # slope (m/m) the foot tolerates without slipping
CURVATURE_TOLERANCE = 0.2  # plane-fit residual (cm) in 5 cm: a log top or a rock crown rolls the foot
STABILITY_MARGIN = 3.0  # desired distance of the centre of mass inside the support triangle (cm)
REACH_TOLERANCE = 0.85  # fraction of full leg stretch that is still comfortable
SWING_CLEARANCE = 4.0  # obstacle height the swing clears without risk (cm)
HOME_COST = 0.02  # per cm^2 away from home
BODY_TERRAIN_WEIGHT = 0.6  # body path: weight of the footholds' terrain cost per foot
BODY_TERRAIN_QUANTILE = 30  # body path: percentile of terrain cost near each home foot
BODY_TERRAIN_WINDOW = 9  # body path: window (cells) around each home foot for that percentile
BODY_TILT_SCALE = 0.1  # body path: trunk pitch or roll (rad) that costs as much as one grid move
BODY_CLEARANCE_CM = 5.0  # body path: trunk underside clearance (cm) below which each cm lost costs quadratically
BODY_BARRIER_TOLERANCE_CM = 3.0  # body path: terrain under the trunk this far above the lowest home foot is fine (cm)
BODY_BARRIER_WEIGHT = 1.0  # body path: cost per squared cm of barrier above that
BACKTRACK_STEPS = 3  # footsteps the expert reconsiders when no foothold of a step is feasible
BACKTRACK_ALTERNATIVES = 5  # next-best feasible footholds it tries at each of them
#: Corrections returned by default (the paper's "20 low-level footstep demonstrations").
DEFAULT_N_CORRECTIONS = 20


@dataclass(frozen=True, eq=False)
class ExpertMaps:
    """Per-cell terrain terms of the expert cost for one board."""

    spread: np.ndarray
    """Height range (cm) within 1 cm of each cell (under the foot sphere)."""
    edge_distance: np.ndarray
    """Distance (cm) to the nearest edge cell."""
    slope: np.ndarray
    """Plane-fit slope magnitude (m/m) in a 5 cm window."""
    curvature: np.ndarray
    """Plane-fit residual (cm) in a 5 cm window: how far the surface is from flat or planar."""
    terrain_cost: np.ndarray
    """The stance-independent part of the footstep cost (flatness, edges, slope) per cell."""


def _terrain_cost(spread: np.ndarray, edge: np.ndarray, slope: np.ndarray, curvature: np.ndarray) -> np.ndarray:
    flat = np.maximum(0.0, spread - FLAT_TOLERANCE) ** 2 + 4.0 * np.maximum(0.0, curvature - CURVATURE_TOLERANCE) ** 2
    edge_t = EDGE_WEIGHT * (np.maximum(0.0, EDGE_SAFE_DISTANCE - edge) / EDGE_SAFE_DISTANCE) ** 2
    slope_t = 40.0 * np.maximum(0.0, slope - SLOPE_TOLERANCE) ** 2
    # The worst term counts twice: one bad property is enough to lose a foot.
    return flat + edge_t + slope_t + np.maximum(np.maximum(flat, edge_t), slope_t)


def _compute_maps(board: Board) -> ExpertMaps:
    h = board.heights * CM
    spread = ndimage.maximum_filter(h, size=3, mode="nearest") - ndimage.minimum_filter(h, size=3, mode="nearest")
    edges = spread > EDGE_SPREAD
    res_cm = board.resolution * CM
    edge_distance = (
        ndimage.distance_transform_edt(~edges) * res_cm if edges.any() else np.full(h.shape, 1e3)
    )
    k = 5
    off = (np.arange(k) - k // 2) * board.resolution
    ones = np.ones(k)
    suu = k * np.sum(off**2)
    b = ndimage.correlate1d(ndimage.correlate1d(board.heights, off, axis=0, mode="nearest"), ones, axis=1, mode="nearest") / suu
    c = ndimage.correlate1d(ndimage.correlate1d(board.heights, ones, axis=0, mode="nearest"), off, axis=1, mode="nearest") / suu
    slope = np.hypot(b, c)
    mean = ndimage.uniform_filter(board.heights, size=k, mode="nearest")
    var = np.maximum(ndimage.uniform_filter(board.heights**2, size=k, mode="nearest") - mean**2, 0.0)
    curvature = np.sqrt(np.maximum(var - (b * b + c * c) * suu / (k * k), 0.0)) * CM
    return ExpertMaps(spread=spread, edge_distance=edge_distance, slope=slope, curvature=curvature,
                      terrain_cost=_terrain_cost(spread, edge_distance, slope, curvature))


@per_object
def expert_maps(board: Board) -> ExpertMaps:
    """The expert's terrain maps of a board (cached per board object)."""
    return _compute_maps(board)


def _cells(board: Board, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    nx, ny = board.heights.shape
    ix = np.clip(np.rint(np.asarray(x) / board.resolution).astype(np.int64), 0, nx - 1)
    iy = np.clip(np.rint((np.asarray(y) + board.width / 2) / board.resolution).astype(np.int64), 0, ny - 1)
    return ix, iy


def signed_triangle_margin(p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Signed distance (same units as inputs) of point p from the boundary of triangle abc:
    positive inside, negative outside (min over the three edges' signed distances)."""
    def side(u: np.ndarray, v: np.ndarray, w: np.ndarray) -> np.ndarray:
        e = v - u
        n = np.linalg.norm(e, axis=-1)
        cross = e[..., 0] * (p[..., 1] - u[..., 1]) - e[..., 1] * (p[..., 0] - u[..., 0])
        orient = np.sign(e[..., 0] * (w[..., 1] - u[..., 1]) - e[..., 1] * (w[..., 0] - u[..., 0]))
        return orient * cross / np.maximum(n, 1e-12)

    return np.minimum(np.minimum(side(a, b, c), side(b, c, a)), side(c, a, b))


def expert_cost_terms(problem: FootstepProblem, feet: np.ndarray, k: int) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """The terms of the expert's footstep cost for every candidate of step k from stance
    ``feet``: a dict of (N_CANDIDATES,) arrays (terrain = flatness + edges + slope + curvature,
    stability, reach, clearance, home) and the feasibility mask (N_CANDIDATES,) bool."""
    _, pos, mask = candidate_features(problem, feet, k)
    board = problem.board
    maps = expert_maps(board)
    ix, iy = _cells(board, pos[:, 0], pos[:, 1])
    terrain = maps.terrain_cost[ix, iy]
    # Stability: centre of mass of the next pose inside the triangle the next swing stands on.
    a, b = stance_partners(problem, k)
    com = problem.poses[min(k + 1, problem.n_steps), :2]
    margin = signed_triangle_margin(com[None], pos[:, :2], feet[a, :2][None], feet[b, :2][None]) * CM
    stability = np.maximum(0.0, STABILITY_MARGIN - margin) ** 2 / STABILITY_MARGIN
    # Kinematic margin: leg stretch at landing and at the last pose the foot supports.
    leg = problem.leg(k)
    centre = pos + np.array([0.0, 0.0, kin.FOOT_RADIUS])
    stretch = np.zeros(len(pos))
    for kk in (k, min(k + 3, problem.n_steps)):
        body = kin.world_to_body(problem.pose(kk), centre)
        pitch_joint = kin.HIP_POSITIONS[leg] + np.array([0.0, kin.LATERAL_SIGN[leg] * kin.HIP_LATERAL_OFFSET, 0.0])
        stretch = np.maximum(stretch, np.linalg.norm(body - pitch_joint, axis=1) / (kin.UPPER_LEG_LENGTH + kin.LOWER_LEG_LENGTH))
    reach = 100.0 * np.maximum(0.0, stretch - REACH_TOLERANCE) ** 2
    # Clearance: highest terrain on the straight swing line above both ends of the swing.
    start = feet[leg]
    t = np.linspace(0.0, 1.0, 12)[None, :, None]
    line = start[None, None, :2] + t * (pos[:, None, :2] - start[None, None, :2])
    lx, ly = _cells(board, line[..., 0], line[..., 1])
    obstacle = (board.heights[lx, ly].max(axis=1) - np.maximum(start[2], pos[:, 2])) * CM
    clearance = 0.5 * np.maximum(0.0, obstacle - SWING_CLEARANCE) ** 2
    home = HOME_COST * (np.linalg.norm(CANDIDATE_OFFSETS, axis=1) * CM) ** 2
    terms = dict(terrain=terrain, stability=stability, reach=reach, clearance=clearance, home=home)
    return terms, mask.astype(bool)


def expert_footstep_costs(problem: FootstepProblem, feet: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """The expert's cost (lower is better) of every candidate of step k from stance ``feet``,
    the sum of :func:`expert_cost_terms`, and the feasibility mask (N_CANDIDATES,) bool.
    Infeasible candidates cost +inf."""
    terms, ok = expert_cost_terms(problem, feet, k)
    cost = sum(terms.values())
    return np.where(ok, cost, np.inf), ok


def expert_foothold(problem: FootstepProblem, feet: np.ndarray, k: int) -> int:
    """The expert's greedy foothold (candidate index) at step k, or -1 if none is feasible."""
    cost, ok = expert_footstep_costs(problem, feet, k)
    return int(np.argmin(cost)) if ok.any() else -1


def expert_body_costs(board: Board) -> np.ndarray:
    """Per-state cost (>= 0) of the expert's body path on the board's body-path MDP: 1 per grid
    move, plus, for each foot, a low percentile of the footstep terrain cost around its home
    (there should be good footholds nearby), plus the squared trunk pitch and roll in units of
    BODY_TILT_SCALE, plus the squared trunk clearance shortfall below BODY_CLEARANCE_CM;
    nonlinear in the learner's features."""
    model = body_path_model(board)
    maps = expert_maps(board)
    local = ndimage.percentile_filter(maps.terrain_cost, BODY_TERRAIN_QUANTILE, size=BODY_TERRAIN_WINDOW, mode="nearest")
    fx = model.positions[:, None, 0] + HOME_XY[None, :, 0]
    fy = model.positions[:, None, 1] + HOME_XY[None, :, 1]
    ix, iy = _cells(board, fx, fy)
    # A tilted trunk (climbing a step, straddling a rock) moves the centre of mass towards the
    # support edges; the expert prefers level routes when they exist.
    x, y = model.positions[:, 0], model.positions[:, 1]
    z, pitch, roll = body_attitude(board, x, y)
    tilt = (pitch / BODY_TILT_SCALE) ** 2 + (roll / BODY_TILT_SCALE) ** 2
    # Trunk clearance: the underside should stay well above logs and rocks it passes over.
    lowest = trunk_lowest(z, pitch, roll)
    tx, ty = _cells(board, x, y)
    gap_cm = (lowest - trunk_max_map(board)[tx, ty]) * CM
    clearance = (np.maximum(0.0, BODY_CLEARANCE_CM - gap_cm) / 1.0) ** 2
    # Straddling a barrier (a log, a boulder between the feet): every leg must swing over it
    # and the trunk must pass above it, at the end of the legs' reach; the expert goes round.
    ground = _body_ground(board, fx, fy).min(axis=1)
    barrier_cm = (trunk_max_map(board)[tx, ty] - ground) * CM
    barrier = BODY_BARRIER_WEIGHT * np.maximum(0.0, barrier_cm - BODY_BARRIER_TOLERANCE_CM) ** 2
    return 1.0 + BODY_TERRAIN_WEIGHT * local[ix, iy].sum(axis=1) + tilt + clearance + barrier


def _body_ground(board: Board, fx: np.ndarray, fy: np.ndarray) -> np.ndarray:
    """Ground height (m) under home feet at (fx, fy): the 5 x 5 cm median (a foot's footing)."""
    ix, iy = _cells(board, fx, fy)
    return _median_heights(board)[ix, iy]


@per_object
def _median_heights(board: Board) -> np.ndarray:
    """The board's heights through a 5 x 5 cm median filter (cached per board object)."""
    return ndimage.median_filter(board.heights, size=5, mode="nearest")


def expert_body_path(board: Board) -> np.ndarray:
    """The expert's body-path demonstration: a state path in ``body_path_model(board).mdp``."""
    return plan_body_path(board, reward=-expert_body_costs(board))


def _step_to(problem: FootstepProblem, feet: np.ndarray, k: int, a: int) -> np.ndarray:
    """The stance after step k puts its leg on candidate a (the candidates' positions do not
    depend on the stance, so no features are computed)."""
    return apply_footstep(feet, problem.leg(k), problem.candidates(k).positions[a])


def _greedy_from(problem: FootstepProblem, feet: np.ndarray, j: int, first: int,
                 k: int) -> tuple[list[int], list[np.ndarray]] | None:
    """Candidate ``first`` at step j from stance ``feet``, then the expert's greedy footholds
    through step k: (the choices at steps j..k, the stances after each), or None if one of those
    steps has no feasible foothold."""
    choices, stances = [first], [_step_to(problem, feet, j, first)]
    for i in range(j + 1, k + 1):
        a = expert_foothold(problem, stances[-1], i)
        if a < 0:
            return None
        choices.append(a)
        stances.append(_step_to(problem, stances[-1], i, a))
    return choices, stances


def _backtrack(problem: FootstepProblem, feet: list[np.ndarray], choices: np.ndarray, earliest: int,
               k: int) -> tuple[int, list[int], list[np.ndarray]] | None:
    """A way out of the dead end at step k: the latest step j (at most BACKTRACK_STEPS back, not
    before ``earliest``) and the first of its BACKTRACK_ALTERNATIVES next-best feasible footholds
    (in cost order, from stance ``feet[j]``) after which greedy footholds reach through step k;
    (j, the choices at steps j..k, the stances after each), or None."""
    for j in range(k - 1, max(earliest, k - BACKTRACK_STEPS) - 1, -1):
        cost, ok = expert_footstep_costs(problem, feet[j], j)
        order = [int(c) for c in np.argsort(cost, kind="stable") if ok[c] and c != choices[j]]
        for alt in order[:BACKTRACK_ALTERNATIVES]:
            repair = _greedy_from(problem, feet[j], j, alt, k)
            if repair is not None:
                return (j, *repair)
    return None


def _expert_choices(problem: FootstepProblem) -> tuple[np.ndarray, np.ndarray]:
    """The expert's foothold (candidate index) at each step and which steps are stuck.

    Greedy by the expert's cost, step by step; where no foothold of step k is feasible (the
    previous footholds have led the stance into a dead end, e.g. a front foot left on a step's
    lip with every lower foothold out of reach), the expert reconsiders the BACKTRACK_STEPS
    footsteps before it (:func:`_backtrack`; never back past a stuck step). Where that finds no
    way out, step k is stuck and takes the home candidate. Plans without a dead end are the
    greedy plan itself.
    """
    K = problem.n_steps
    choices = np.full(K, HOME_CANDIDATE, dtype=np.int64)
    stuck = np.zeros(K, dtype=bool)
    feet = [problem.initial_feet.copy()]  # feet[k]: the stance before step k
    earliest = 0  # the first step a backtrack may change: after the last stuck one
    for k in range(K):
        a = expert_foothold(problem, feet[k], k)
        if a >= 0:
            choices[k] = a
        else:
            repair = _backtrack(problem, feet, choices, earliest, k)
            if repair is not None:
                j, redo, after = repair
                choices[j:k + 1] = redo
                feet[j + 1:] = after
                continue
            stuck[k] = True
            earliest = k + 1
        feet.append(_step_to(problem, feet[k], k, choices[k]))
    return choices, stuck


def expert_crossing(board: Board) -> CrossingPlan:
    """The expert's own crossing: its body path and its greedy footholds along it, reconsidered
    a few footsteps back where they lead into a dead end (:func:`_expert_choices`). The plan's
    ``weights`` (the defaults) only score the steps in ``footstep_plan.rewards``; they chose
    nothing."""
    from .planner import footstep_problem  # the one constructor, shared with the envs (cached per board)

    states = expert_body_path(board)
    xy = body_path_model(board).path_xy(states)
    problem = footstep_problem(board, body_path=xy)
    w = check_weights(None, N_FEATURES, "weights", default=DEFAULT_WEIGHTS)
    K = problem.n_steps
    legs = np.empty(K, dtype=np.int64)
    actions = np.empty(K, dtype=np.int64)
    footholds = np.empty((K, 3))
    feats = np.empty((K, N_FEATURES))
    stances = np.empty((K, 4, 3))
    choices, stuck = _expert_choices(problem)
    feet = problem.initial_feet.copy()
    for k in range(K):
        phi, pos, _ = candidate_features(problem, feet, k)
        a = choices[k]
        legs[k], actions[k], footholds[k], feats[k], stances[k] = problem.leg(k), a, pos[a], phi[a], feet
        feet = apply_footstep(feet, problem.leg(k), pos[a])
    fp = FootstepPlan(legs=legs, actions=np.where(stuck, -1, actions), footholds=footholds, features=feats,
                      stances=stances, rewards=feats @ w, stuck=stuck)
    steps = [(int(l), float(x), float(y), float(z)) for l, (x, y, z) in zip(legs, footholds)]
    return CrossingPlan(board_name=board.name, weights=w, body_states=states, body_path=xy, poses=problem.poses.copy(),
                        footsteps=steps, features=feats, footstep_plan=fp, problem=problem)


@dataclass(frozen=True, eq=False)
class FootstepCorrection:
    """One footstep correction: where the planner stepped badly, the expert's greedy foothold
    and every feasible alternative (the learner builds GreedyAdvice(chosen=expert_features,
    alternatives=alternative_features) from it)."""

    board_name: str
    """Board the correction was collected on."""
    step: int
    """Footstep index k in the planner's crossing."""
    leg: int
    """Leg (kinematics.Leg index) that swings."""
    stance: np.ndarray
    """(4, 3) feet before the step: the state s the advice is given in."""
    regret: float
    """Expert cost of the planner's foothold minus that of the expert's (> 0)."""
    planner_index: int
    """Candidate index the planner chose."""
    planner_position: np.ndarray
    """(3,) the planner's foothold."""
    planner_features: np.ndarray
    """(N_FEATURES,) phi of the planner's foothold."""
    expert_index: int
    """Candidate index of the expert's greedy foothold s'."""
    expert_position: np.ndarray
    """(3,) the expert's foothold."""
    expert_features: np.ndarray
    """(N_FEATURES,) phi(s') of the expert's foothold."""
    alternative_indices: np.ndarray
    """(m,) every other feasible candidate s''."""
    alternative_positions: np.ndarray
    """(m, 3) their footholds."""
    alternative_features: np.ndarray
    """(m, N_FEATURES) their phi(s'')."""

    def __post_init__(self) -> None:
        if self.alternative_features.shape[0] != self.alternative_indices.shape[0]:
            raise ValueError("alternative_features and alternative_indices disagree in length")
        if self.expert_index in set(self.alternative_indices.tolist()):
            raise ValueError("the expert's foothold must not be among the alternatives")


def footstep_corrections(
    board: Board,
    weights: np.ndarray | None = None,
    k: int = DEFAULT_N_CORRECTIONS,
    *,
    plan: CrossingPlan | None = None,
) -> list[FootstepCorrection]:
    """Run the planner with ``weights`` on ``board`` (or take ``plan``), find the ``k`` steps
    where its foothold was worst by the expert's cost (largest regret against the expert's
    greedy choice in the same stance), and return the expert's correction at each, in step
    order. Fewer than k come back if fewer steps differ from the expert's choice."""
    if k < 0:
        raise ValueError(f"k must be >= 0, got {k}")
    if plan is None:
        plan = plan_crossing(board, check_weights(weights, N_FEATURES, "weights", default=DEFAULT_WEIGHTS))
    problem = plan.problem
    fp = plan.footstep_plan
    found = []
    for step in range(problem.n_steps):
        if fp.actions[step] < 0:
            continue
        stance = fp.stances[step]
        cost, ok = expert_footstep_costs(problem, stance, step)
        if not ok.any():
            continue
        best = int(np.argmin(cost))
        regret = float(cost[fp.actions[step]] - cost[best])
        if regret > 1e-9:
            found.append((regret, step, best, cost, ok))
    found.sort(key=lambda t: -t[0])
    out = []
    for regret, step, best, cost, ok in sorted(found[:k], key=lambda t: t[1]):
        stance = fp.stances[step]
        phi, pos, _ = candidate_features(problem, stance, step)
        alt = np.flatnonzero(ok)
        alt = alt[alt != best]
        chosen = int(fp.actions[step])
        out.append(
            FootstepCorrection(
                board_name=board.name, step=step, leg=int(fp.legs[step]), stance=stance.copy(), regret=regret,
                planner_index=chosen, planner_position=pos[chosen], planner_features=phi[chosen],
                expert_index=best, expert_position=pos[best], expert_features=phi[best],
                alternative_indices=alt, alternative_positions=pos[alt], alternative_features=phi[alt],
            )
        )
    return out
