"""The footstep planner as it was before the speed-up of issue 14, kept as the reference.

``plan_footsteps_reference`` is the receding-horizon beam search of ``footstep.plan_footsteps``
written the straightforward way: at every depth it computes the stance features and the full
stance-feasibility mask (``stance_checks``: spacing, a stable reachable trunk for the step's own
swing, the foot kept in reach at poses k + 2 and k + 3, a stable reachable trunk for the next
swing) of every (partial plan, candidate) pair, then keeps the ``beam`` best feasible pairs
with ``np.argpartition``. The fast planner in :mod:`.footstep` computes the same quantities with
the same arithmetic but asks feasibility only of the pairs that can still enter the beam, so
the two give the same footholds (``tests/test_quadruped_planning.py`` checks it on the
committed boards; the benchmark ``benchmarks/bench_quadruped.py`` times both in one run).
Where two partial plans tie exactly, ``np.argpartition`` keeps an arbitrary one and the fast
planner the first in (partial plan, candidate) order; no committed board has such a tie.

Caches live in the problem's ``_cache`` under keys of their own (``("reference", ...)``), so a
reference plan never reads what the fast planner computed, nor the other way round.
"""

from __future__ import annotations

import numpy as np

from ..tabular import check_weights
from . import footstep as fs
from . import kinematics as kin
from .features import CM, DEFAULT_WEIGHTS, N_FEATURES, STABILITY_REF_CM, STRETCH_REF, SUPPORT_SLICE, assemble_features, support_features
from .footstep import (
    BEAM_WIDTH,
    HOME_CANDIDATE,
    LOOKAHEAD,
    MIN_FOOT_SPACING,
    STANCE_MARGIN,
    SUPPORT_AREA_REF,
    SUPPORT_INRADIUS_REF,
    FootstepPlan,
    FootstepProblem,
    StepCandidates,
    _gait_attitude,
    _reach_from,
    _trunk_points,
    apply_footstep,
    foot_ground,
    stance_partners,
    swing_ground,
    triangle_margins,
)
from .robot import GAIT

__all__ = ["plan_footsteps_reference", "stance_feasibility_reference", "stance_checks", "support_reference", "candidates_reference"]


def candidates_reference(problem: FootstepProblem, k: int) -> StepCandidates:
    """The candidates of step k, computed and cached on their own (``footstep._step_candidates``)."""
    key = ("reference", "candidates", k)
    sc = problem._cache.get(key)
    if sc is None:
        sc = problem._cache[key] = fs._step_candidates(problem, k)
    return sc


def stance_feasibility_reference(problem: FootstepProblem, k: int, feet: np.ndarray, cand: np.ndarray) -> np.ndarray:
    """(B, C) bool: whether the static gait can put step k's leg on each candidate ground point
    cand (C, 3) from each stance feet (B, 4, 3): a stable, reachable trunk position exists for the
    swing of step k (raised to clear the swing path) and for the swing of step k + 1, and the
    foot keeps MIN_FOOT_SPACING from its same-side partner."""
    # Cached per (step, stance, candidates): the receding-horizon search revisits the same
    # stances from one committed step to the next.
    cache = problem._cache.setdefault(("reference", "stance"), {})
    ckey = cand.tobytes()
    keys = [(k, f.tobytes(), ckey) for f in feet]
    todo = [i for i, key in enumerate(keys) if key not in cache]
    if todo:
        spacing, own, nxt = stance_checks(problem, k, feet[todo], cand)
        for j, i in enumerate(todo):
            cache[keys[i]] = spacing[j] & own[j] & nxt[j]
    return np.stack([cache[key] for key in keys])


def _exists_reachable(legs, check, stable, z_ok, z, pitch, point) -> np.ndarray:
    """(B, C) whether some trunk drop d and stable trunk point t reach every foot of ``check``.

    ``stable`` is (B, C or 1, T), ``z_ok`` and ``z`` are (D, B, C), ``point(b, c, t)`` gives the
    trunk x, y of flat index arrays. Drops are tried in order and a pair is dropped from later
    tries once one works, which gives the same answer as trying all of them at once.
    """
    D, B, C = z.shape
    found = np.zeros((B, C), dtype=bool)
    stable = np.broadcast_to(stable, (B, C, stable.shape[-1]))
    for d in range(D):
        b_, c_, t_ = np.nonzero(stable & (z_ok[d] & ~found)[..., None])
        if b_.size == 0:
            continue
        tx, ty = point(b_, c_, t_)
        r = _reach_from(legs, check[b_, c_], tx[:, None], ty[:, None], z[d, b_, c_, None], pitch[b_, c_, None]).all(axis=1)
        found[b_[r], c_[r]] = True
    return found


def stance_checks(problem: FootstepProblem, k: int, feet: np.ndarray, cand: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The three parts of :func:`stance_feasibility`, each (B, C) bool: foot spacing, a stable
    reachable trunk for the swing of step k (and the foot still in reach at poses k + 2 and
    k + 3), and a stable reachable trunk for the swing of step k + 1."""
    leg = problem.leg(k)
    a, b = stance_partners(problem, k)
    others = [l for l in range(4) if l != leg]
    B, C = feet.shape[0], cand.shape[0]
    after = np.broadcast_to(feet[:, None], (B, C, 4, 3)).copy()
    after[:, :, leg] = cand[None]
    z, pitch = _gait_attitude(after)  # (B, C)
    centre = np.array([0.0, 0.0, kin.FOOT_RADIUS])
    fc = feet + centre  # (B, 4, 3)
    cc = cand + centre  # (C, 3)
    spacing = np.linalg.norm(cand[None, :, :2] - feet[:, None, leg ^ 2, :2], axis=-1) >= MIN_FOOT_SPACING
    # The controller lowers the trunk (GAIT.body_drops) when the feet do not reach, as long as
    # its centre stays GAIT.lowered_clearance above the terrain under it.
    board = problem.board
    n = problem.n_steps
    p_k, p_k1 = problem.poses[min(k, n), :2], problem.poses[min(k + 1, n), :2]
    tmap = fs._trunk_map(board)
    floor = max(float(fs._lookup(board, tmap, p_k[0], p_k[1])), float(fs._lookup(board, tmap, p_k1[0], p_k1[1])))
    drops = np.asarray(GAIT.body_drops)[:, None, None]  # (D, 1, 1)
    # (1) the swing of step k: trunk in the triangle of the other three feet, raised so that the
    # foot clears the terrain under its path, reaching the three stance feet and the candidate.
    top = swing_ground(board, feet[:, None, leg], cand[None]) + kin.FOOT_RADIUS + GAIT.min_swing_clearance
    z1 = np.maximum(z[None] - drops, (top - GAIT.max_leg_lift)[None])  # (D, B, C)
    z1_ok = (z1 >= floor + GAIT.lowered_clearance) | (drops == 0.0)
    tri = feet[:, others, :2]  # (B, 3, 2)
    pts = _trunk_points(tri, p_k)  # (B, T, 2)
    stable = triangle_margins(tri, pts) >= STANCE_MARGIN  # (B, T)
    check = np.concatenate([np.broadcast_to(fc[:, None, others], (B, C, 3, 3)), np.broadcast_to(cc[None, :, None], (B, C, 1, 3))], axis=2)
    # Reach is asked only where the trunk point is stable and the height allowed (the costly
    # part), one trunk drop at a time and only for (stance, candidate) pairs no earlier drop
    # has already shown feasible: the check is "some drop and some trunk point work".
    own = _exists_reachable(
        np.array(others + [leg]), check, stable[:, None, :], z1_ok, z1, pitch,
        lambda b_, c_, t_: (pts[b_, t_, 0], pts[b_, t_, 1]),
    )
    # (3) the foot stays in reach while the trunk moves on over it (poses k + 2 and k + 3).
    later = problem.poses[[min(k + 2, n), min(k + 3, n)], :2]  # (2, 2)
    stay = _reach_from(leg, cc[None, None, None], later[None, :, None, None, 0], later[None, :, None, None, 1],
                       (z[None] - drops)[:, None], pitch[None, None])  # (D, 2, B, C)
    own &= stay.any(axis=0).all(axis=0)
    nxt_ok = np.ones((B, C), dtype=bool)
    # (2) the swing of step k + 1: trunk in the triangle (candidate, a, b), the three in reach
    # (the foot of leg k + 1 lifts off: its reach was checked when it was placed).
    if k + 1 < n:
        tri2 = np.empty((B, C, 3, 2))
        tri2[:, :, 0] = cand[None, :, :2]
        tri2[:, :, 1] = feet[:, None, a, :2]
        tri2[:, :, 2] = feet[:, None, b, :2]
        pts2 = _trunk_points(tri2, p_k1)  # (B, C, T, 2)
        stable2 = triangle_margins(tri2, pts2) >= STANCE_MARGIN  # (B, C, T)
        z2 = z[None] - drops  # (D, B, C)
        z2_ok = (z2 >= floor + GAIT.lowered_clearance) | (drops == 0.0)
        check2 = np.concatenate([np.broadcast_to(fc[:, None, [a, b]], (B, C, 2, 3)), np.broadcast_to(cc[None, :, None], (B, C, 1, 3))], axis=2)
        nxt_ok = _exists_reachable(
            np.array([a, b, leg]), check2, stable2, z2_ok, z2, pitch,
            lambda b_, c_, t_: (pts2[b_, c_, t_, 0], pts2[b_, c_, t_, 1]),
        )
    return spacing, own, nxt_ok


def support_reference(problem: FootstepProblem, k: int, feet: np.ndarray, cand_xy: np.ndarray) -> np.ndarray:
    """Stance-dependent features (B, C, N_SUPPORT) for stances feet (B, 4, 3) and candidate
    points (C, 2): support-triangle deficits, then features.STANCE_FEATURE_NAMES."""
    a, b = stance_partners(problem, k)
    sup = support_features(
        cand_xy[None, :, :], feet[:, None, a, :2], feet[:, None, b, :2], SUPPORT_AREA_REF, SUPPORT_INRADIUS_REF
    )
    B, C = feet.shape[0], cand_xy.shape[0]
    n = problem.n_steps
    # Stability: the next pose's centre of mass inside the triangle the next swing stands on.
    tri = np.stack(np.broadcast_arrays(cand_xy[None, :, :], feet[:, None, a, :2], feet[:, None, b, :2]), axis=2)
    com = np.broadcast_to(problem.poses[min(k + 1, n), :2], (B, C, 1, 2))
    margin = triangle_margins(tri, com)[..., 0] * CM
    stability = np.maximum(0.0, 1.0 - margin / STABILITY_REF_CM)
    # Swing obstacle: terrain under the straight swing line above its higher end (cm).
    leg = problem.leg(k)
    cz = foot_ground(problem.board, cand_xy[:, 0], cand_xy[:, 1])
    end = np.broadcast_to(np.column_stack([cand_xy, cz])[None], (B, C, 3))
    start = np.broadcast_to(feet[:, None, leg, :], (B, C, 3))
    swing = np.maximum(0.0, swing_ground(problem.board, start, end) - np.maximum(start[..., 2], end[..., 2])) * CM
    # Leg stretch at landing and at the last pose the foot supports (stance-independent, cached).
    skey = ("reference", "stretch", k, cand_xy.tobytes())
    stretch = problem._cache.get(skey)
    if stretch is None:
        centre = np.column_stack([cand_xy, cz + kin.FOOT_RADIUS])
        joint = kin.HIP_POSITIONS[leg] + np.array([0.0, kin.LATERAL_SIGN[leg] * kin.HIP_LATERAL_OFFSET, 0.0])
        stretch = np.zeros(C)
        for kk in (k, min(k + 3, n)):
            body = kin.world_to_body(problem.pose(kk), centre)
            stretch = np.maximum(stretch, np.linalg.norm(body - joint, axis=1) / (kin.UPPER_LEG_LENGTH + kin.LOWER_LEG_LENGTH))
        stretch = 10.0 * np.maximum(0.0, stretch - STRETCH_REF)
        problem._cache[skey] = stretch
    reach = np.broadcast_to(stretch, (B, C))
    return np.concatenate([sup, stability[..., None], swing[..., None], reach[..., None]], axis=-1)


def _lookahead(problem: FootstepProblem, w: np.ndarray, k0: int, feet0: np.ndarray, depth: int, beam: int) -> int:
    """First action of the best ``depth``-step foothold sequence from (feet0, k0) found by beam
    search, or -1 if step k0 has no feasible candidate."""
    w_sup = w[SUPPORT_SLICE]
    feet = feet0[None]
    cum = np.zeros(1)
    first = np.full(1, -1, dtype=np.int64)
    for d in range(depth):
        k = k0 + d
        if k >= problem.n_steps:
            break
        sc = candidates_reference(problem, k)
        idx = np.flatnonzero(sc.feasible)
        if idx.size == 0:
            break
        sup = support_reference(problem, k, feet, sc.positions[idx, :2])  # (B, Cf, 2)
        total = cum[:, None] + fs._terrain_reward(sc, w)[idx][None, :] + sup @ w_sup
        total[~stance_feasibility_reference(problem, k, feet, sc.positions[idx])] = -np.inf
        flat = total.ravel()
        n_ok = int(np.isfinite(flat).sum())
        if n_ok == 0:
            break  # every partial plan is stuck here: keep the best one found so far
        n_keep = min(beam, n_ok)
        top = np.argpartition(-flat, n_keep - 1)[:n_keep] if flat.size > n_keep else np.flatnonzero(np.isfinite(flat))
        bi, ci = np.divmod(top, idx.size)
        feet = feet[bi].copy()
        feet[:, sc.leg] = sc.positions[idx[ci]]
        cum = flat[top]
        first = idx[ci] if d == 0 else first[bi]
    if first[0] < 0:
        return -1
    return int(first[np.argmax(cum)])


def plan_footsteps_reference(
    problem: FootstepProblem,
    weights: np.ndarray | None = None,
    *,
    lookahead: int = LOOKAHEAD,
    beam: int = BEAM_WIDTH,
) -> FootstepPlan:
    """Receding-horizon footstep planning along the problem's body path under R = w . phi."""
    w = check_weights(weights, N_FEATURES, "weights", default=DEFAULT_WEIGHTS)
    if lookahead < 1 or beam < 1:
        raise ValueError(f"lookahead and beam must be >= 1, got {lookahead}, {beam}")
    K = problem.n_steps
    feet = problem.initial_feet.copy()
    legs = np.empty(K, dtype=np.int64)
    actions = np.empty(K, dtype=np.int64)
    footholds = np.empty((K, 3))
    feats = np.empty((K, N_FEATURES))
    stances = np.empty((K, 4, 3))
    stuck = np.zeros(K, dtype=bool)
    for k in range(K):
        sc = candidates_reference(problem, k)
        stances[k] = feet
        a = _lookahead(problem, w, k, feet, lookahead, beam)
        if a < 0:
            stuck[k] = True
            pos = sc.positions[HOME_CANDIDATE]
            phi = assemble_features(sc.terrain[HOME_CANDIDATE], 0.0, support_reference(problem, k, feet[None], pos[None, :2])[0, 0])
        else:
            pos = sc.positions[a]
            phi = assemble_features(sc.terrain[a], sc.home_distance[a], support_reference(problem, k, feet[None], pos[None, :2])[0, 0])
        legs[k], actions[k], footholds[k], feats[k] = sc.leg, a, pos, phi
        feet = apply_footstep(feet, sc.leg, pos)
    return FootstepPlan(
        legs=legs, actions=actions, footholds=footholds, features=feats, stances=stances, rewards=feats @ w, stuck=stuck
    )
