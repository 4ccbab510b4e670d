"""The body-path MDP: the high level of the quadruped hierarchy (paper Section 4.2.1, eq. 2).

"The high level controller is a body path planner, that plans an approximate trajectory for the
robot's center of mass over the terrain." Its states are centre-of-mass positions on a
``BODY_GRID`` (2 cm) grid over the board (heading fixed to +x: the crawl gait crabs when the path
turns), its actions move one cell forward, left, right or back. "For each foot we consider all
the footstep features within a 3 cm radius of the foot's home position, and aggregate these
features to form the features for the body path planner": phi_body(s) is the mean, over the four
feet and over the footstep candidates within ``AGGREGATE_RADIUS`` of each home position, of the
footstep features, so the body path shares the weights w of the footstep level (the high-level
reward is an average of low-level rewards, eq. 2). The stance-dependent footstep features are
those of the all-feet-at-home stance (the swing obstacle from one gait cycle behind each
aggregated candidate), and the body level alone sets the trunk features of the pose
(``features.BODY_FEATURE_NAMES``: clearance deficit, tilt, barrier under the trunk). Cells where the trunk would hit the terrain
or a home foot is out of reach are not states; moves into them leave the body where it is. The
MDP is a deterministic :class:`hal_envs.tabular.TabularMDP` planned to ``GOAL_OVERSHOOT`` past the goal line by value
iteration (exactly, by the tabular core's Dijkstra solver when all rewards are <= 0).
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

import numpy as np
from scipy import ndimage

from .. import tabular
from ..cache import per_object
from . import kinematics as kin
from . import robot
from .features import BARRIER_TOLERANCE_CM, CM, STABILITY_REF_CM, TRUNK_CLEARANCE_REF_CM, TRUNK_TILT_REF, DEFAULT_WEIGHTS, FOOTSTEP_FEATURE_NAMES, N_FEATURES, assemble_features, support_features, terrain_features
from .footstep import _SWING_T, CANDIDATE_EDGE_MARGIN, CANDIDATE_OFFSETS, HOME_XY, STEP_ADVANCE, _ground_maps, swing_ground, triangle_margins, SUPPORT_AREA_REF, SUPPORT_INRADIUS_REF, body_attitude, body_rotation, foot_ground
from .terrain import Board

__all__ = [
    "BODY_GRID",
    "AGGREGATE_RADIUS",
    "GOAL_OVERSHOOT",
    "BodyAction",
    "BodyPathModel",
    "body_path_model",
    "build_body_path_model",
    "plan_body_path",
    "reference_body_path_model",
    "trunk_lowest",
    "trunk_max_map",
]

# Spacing of the centre-of-mass grid (m).
BODY_GRID = 0.02
# Footstep candidates within this distance of a home foot are aggregated (the paper's 3 cm).
AGGREGATE_RADIUS = 0.03
# The trunk box this level keeps clear of the terrain: the robot's box grown by the body-path
# safety margin (robot.BODY_PATH_TRUNK, 13 x 6 x 3 cm half extents), its underside
# robot.BODY_PATH_TRUNK_CLEARANCE above every terrain cell beneath it.
_BOX = robot.BODY_PATH_TRUNK
# Terminal states lie this far past the goal line (m): the crawl gait's trunk ends centred over
# its last four footholds, on average FOOT_LEAD - 2.5 STEP_ADVANCE = 1.25 cm behind the end of
# the body path, so a path ending at the line would leave the robot short of it. Half a gait
# cycle (FOOT_LEAD, 5 cm) past the line carries the trunk over it (tests/test_littledog.py:
# every planned crossing of the flat board passes the goal line).
GOAL_OVERSHOOT = 2 * STEP_ADVANCE
# Per-state cost added when planning so that ties between equally good paths go to the shorter.
TIE_BREAK_COST = 1e-6


class BodyAction(IntEnum):
    """Moves of the centre of mass by one grid cell."""

    FORWARD = 0  #: +x
    LEFT = 1  #: +y
    RIGHT = 2  #: -y
    BACK = 3  #: -x


#: Candidate offsets checked for reachability: every other candidate of the footstep grid.
FEASIBILITY_OFFSETS = CANDIDATE_OFFSETS.reshape(7, 7, 2)[::2, ::2].reshape(-1, 2)
# The four of them nearest to home (reachable from almost every cell), and the rest.
_INNER_FEASIBILITY = np.flatnonzero(np.abs(FEASIBILITY_OFFSETS).max(axis=1) < 0.03)
_OUTER_FEASIBILITY = np.flatnonzero(np.abs(FEASIBILITY_OFFSETS).max(axis=1) >= 0.03)

_MOVES = np.array([[1, 0], [0, 1], [0, -1], [-1, 0]])

#: Candidate offsets within AGGREGATE_RADIUS of home (the 3 x 3 centre of the candidate grid).
AGGREGATE_OFFSETS = CANDIDATE_OFFSETS[np.linalg.norm(CANDIDATE_OFFSETS, axis=1) <= AGGREGATE_RADIUS + 1e-9]


@dataclass(frozen=True, eq=False)
class BodyPathModel:
    """The body-path MDP of one board and its map between states and positions."""

    board: Board
    """The terrain."""
    mdp: tabular.TabularMDP
    """Deterministic MDP over feasible centre-of-mass cells; actions are ``BodyAction``."""
    positions: np.ndarray
    """(S, 2) x, y (m) of each state's centre of mass."""
    cells: np.ndarray
    """(S, 2) grid indices (ix, iy) of each state on the BODY_GRID lattice."""
    grid_shape: tuple[int, int]
    """Shape of the full lattice."""
    state_index: np.ndarray
    """grid_shape int array: state id of each lattice cell, -1 where infeasible."""

    def state_at(self, x: float, y: float) -> int:
        """The state nearest to (x, y) among feasible cells."""
        d = np.sum((self.positions - np.array([x, y])) ** 2, axis=1)
        return int(np.argmin(d))

    def path_xy(self, states: np.ndarray) -> np.ndarray:
        """(T, 2) positions of a state path."""
        return self.positions[np.asarray(states, dtype=np.int64)]


def trunk_lowest(z: np.ndarray, pitch: np.ndarray, roll: np.ndarray) -> np.ndarray:
    """Lowest corner height of the (grown) trunk box centred at height z, tilted by pitch and roll."""
    return z - _BOX.half_height - _BOX.half_length * np.abs(np.sin(pitch)) - _BOX.half_width * np.abs(np.sin(roll))


def trunk_max_map(board: Board) -> np.ndarray:
    """Highest terrain under the (grown) trunk footprint centred on each board cell."""
    kx = 2 * int(round(_BOX.half_length / board.resolution)) + 1
    ky = 2 * int(round(_BOX.half_width / board.resolution)) + 1
    return ndimage.maximum_filter(board.heights, size=(kx, ky), mode="nearest")


def build_body_path_model(board: Board, *, reference: bool = False) -> BodyPathModel:
    """Build the body-path MDP of a board (vectorised over all cells).

    ``reference=True`` computes the swing-obstacle feature by sampling every swing line
    (footstep.swing_ground), as before issue 14, instead of by _swing_ground_along_x; the two
    give the same model bit for bit (the benchmark times both)."""
    nx = int(np.floor(board.length / BODY_GRID + 1e-9)) + 1
    ny = int(np.floor(board.width / BODY_GRID + 1e-9)) + 1
    gx = np.arange(nx) * BODY_GRID
    gy = np.arange(ny) * BODY_GRID - (ny - 1) * BODY_GRID / 2
    X, Y = np.meshgrid(gx, gy, indexing="ij")
    # Every aggregated candidate of every home foot must be on the board, and sideways every
    # footstep candidate must keep CANDIDATE_EDGE_MARGIN from the edge (feet near the edge of
    # a real board slip off it).
    reach = np.max(np.abs(AGGREGATE_OFFSETS), axis=0)
    side = np.max(np.abs(CANDIDATE_OFFSETS[:, 1])) + CANDIDATE_EDGE_MARGIN
    ok = (
        (X + HOME_XY[:, 0].min() - reach[0] >= 0)
        & (X + HOME_XY[:, 0].max() + reach[0] <= board.length)
        & (Y + HOME_XY[:, 1].min() - side >= -board.width / 2 - 1e-9)
        & (Y + HOME_XY[:, 1].max() + side <= board.width / 2 + 1e-9)
    )
    Xc, Yc = X[ok], Y[ok]
    z, pitch, roll = body_attitude(board, Xc, Yc)
    rot = body_rotation(pitch, roll)  # (N, 3, 3) body to world
    trunk_top = _lookup_map(board, trunk_max_map(board), Xc, Yc)
    # The lowest corner of the tilted trunk box must clear the highest terrain under it.
    lowest = trunk_lowest(z, pitch, roll)
    feasible = trunk_top <= lowest - robot.BODY_PATH_TRUNK_CLEARANCE
    pose_pos = np.column_stack([Xc, Yc, z])
    # Each foot needs some reachable foothold among its candidates (a foot can step over a
    # narrow trough next to its home position).
    for leg in range(4):
        fx = Xc[:, None] + HOME_XY[leg, 0] + FEASIBILITY_OFFSETS[None, :, 0]
        fy = Yc[:, None] + HOME_XY[leg, 1] + FEASIBILITY_OFFSETS[None, :, 1]
        on = board.contains(fx, fy, margin=CANDIDATE_EDGE_MARGIN)
        if reference:
            foot = np.stack([fx, fy, foot_ground(board, fx, fy) + kin.FOOT_RADIUS], axis=-1)
            # World to body: R^T (p - position), batched over cells.
            body = np.einsum("nji,nkj->nki", rot, foot - pose_pos[:, None, :])
            feasible &= np.any(on & kin.is_reachable(leg, body), axis=1)
            continue
        # "Some candidate is reachable", asked only of cells still feasible, the inner
        # candidates first and the outer ones only where no inner one reaches: the same answer
        # (an "or" does not depend on the order it is evaluated in), the same body-frame points
        # (the same products and sums, for the pairs asked only).
        found = np.zeros(len(Xc), dtype=bool)
        for group in (_INNER_FEASIBILITY, _OUTER_FEASIBILITY):
            n_, k_ = np.nonzero(on[:, group] & (feasible & ~found)[:, None])
            k_ = group[k_]
            px, py = fx[n_, k_], fy[n_, k_]
            d = np.stack([px, py, foot_ground(board, px, py) + kin.FOOT_RADIUS], axis=-1) - pose_pos[n_]
            body = np.einsum("mji,mj->mi", rot[n_], d)
            found[n_[kin.is_reachable(leg, body)]] = True
        feasible &= found
    keep = np.flatnonzero(ok.ravel())[feasible]
    state_index = np.full(nx * ny, -1, dtype=np.int64)
    state_index[keep] = np.arange(keep.size)
    state_index = state_index.reshape(nx, ny)
    cells = np.column_stack(np.unravel_index(keep, (nx, ny)))
    positions = np.column_stack([gx[cells[:, 0]], gy[cells[:, 1]]])
    if keep.size == 0:
        raise ValueError(f"board {board.name!r} has no feasible body positions")

    # Features: mean over feet and over candidates within 3 cm of home (eq. 2).
    tf = terrain_features(board)
    fx = positions[:, None, None, 0] + HOME_XY[None, :, None, 0] + AGGREGATE_OFFSETS[None, None, :, 0]
    fy = positions[:, None, None, 1] + HOME_XY[None, :, None, 1] + AGGREGATE_OFFSETS[None, None, :, 1]
    if reference:
        terrain = tf.at(fx, fy).mean(axis=(1, 2))
    else:
        # The same mean (np.mean over these two axes adds the 4 x A values in order, then
        # divides), without the (S, 4, A, N_TERRAIN) array of every lookup.
        # The cells TerrainFeatures.at looks up, by its arithmetic.
        mx, my = tf.maps.shape[:2]
        ix = np.clip(np.rint(fx / tf.resolution).astype(np.int64), 0, mx - 1)
        iy = np.clip(np.rint((fy + tf.width / 2) / tf.resolution).astype(np.int64), 0, my - 1)
        terrain = _sum_lookups(tf.maps, ix.reshape(len(positions), -1), iy.reshape(len(positions), -1), cells, board.resolution)
        terrain = terrain / (ix.size // len(positions))
    dist = np.linalg.norm(AGGREGATE_OFFSETS, axis=1).mean()
    # Support triangles of the all-feet-at-home stance, averaged over the four swing legs.
    sup = np.mean(
        [support_features(*[HOME_XY[l] for l in range(4) if l != swing], SUPPORT_AREA_REF, SUPPORT_INRADIUS_REF) for swing in range(4)],
        axis=0,
    )
    # Stance features of that stance: the stability deficit of the centre of mass in each
    # three-foot triangle (averaged over the swing legs, like the support deficits); the swing
    # obstacle of each foot's swing of one gait cycle (4 STEP_ADVANCE) into its aggregated
    # candidates, averaged over feet and candidates; leg stretch 0 (home is in easy reach).
    tri = np.stack([np.stack([HOME_XY[l] for l in range(4) if l != swing]) for swing in range(4)])
    margin = triangle_margins(tri, np.zeros((4, 1, 2)))[:, 0] * CM
    stability = np.mean(np.maximum(0.0, 1.0 - margin / STABILITY_REF_CM))
    ez = foot_ground(board, fx, fy)
    sx = fx - 4 * STEP_ADVANCE
    if reference:
        start = np.stack([sx, fy, foot_ground(board, sx, fy)], axis=-1)
        high = swing_ground(board, start, np.stack([fx, fy, ez], axis=-1))
    else:
        high = _swing_ground_along_x(board, positions[:, 0], fy)
    swing = (np.maximum(0.0, high - np.maximum(foot_ground(board, sx, fy), ez)) * CM).mean(axis=(1, 2))
    stance = np.column_stack([np.broadcast_to(sup, (len(positions), 2)), np.full(len(positions), stability), swing, np.zeros(len(positions))])
    # Trunk features of the body pose (features.BODY_FEATURE_NAMES).
    zb, pb, rb = body_attitude(board, positions[:, 0], positions[:, 1])
    under = _lookup_map(board, trunk_max_map(board), positions[:, 0], positions[:, 1])
    low = trunk_lowest(zb, pb, rb)
    clearance = np.maximum(0.0, TRUNK_CLEARANCE_REF_CM - (low - under) * CM)
    tilt = (np.abs(pb) + np.abs(rb)) / TRUNK_TILT_REF
    hx = positions[:, None, 0] + HOME_XY[None, :, 0]
    hy = positions[:, None, 1] + HOME_XY[None, :, 1]
    barrier = np.maximum(0.0, (under - foot_ground(board, hx, hy).min(axis=1)) * CM - BARRIER_TOLERANCE_CM)
    phi = assemble_features(terrain, np.full(len(positions), dist), stance, np.column_stack([clearance, tilt, barrier]))

    nxt = np.empty((keep.size, len(_MOVES)), dtype=np.int64)
    for a, (dx, dy) in enumerate(_MOVES):
        cx = cells[:, 0] + dx
        cy = cells[:, 1] + dy
        inside = (cx >= 0) & (cx < nx) & (cy >= 0) & (cy < ny)
        target = np.full(keep.size, -1, dtype=np.int64)
        target[inside] = state_index[cx[inside], cy[inside]]
        nxt[:, a] = np.where(target >= 0, target, np.arange(keep.size))
    terminal = positions[:, 0] >= board.goal_x + GOAL_OVERSHOOT - 1e-9
    if not terminal.any():
        raise ValueError(f"board {board.name!r}: no feasible body position lies GOAL_OVERSHOOT = {GOAL_OVERSHOOT} m "
                         f"past goal_x = {board.goal_x}")
    start = int(np.argmin(np.sum((positions - np.array([board.start_x, 0.0])) ** 2, axis=1)))
    mdp = tabular.TabularMDP.from_next_states(
        nxt, phi, start, terminal, feature_names=FOOTSTEP_FEATURE_NAMES, action_names=[a.name for a in BodyAction]
    )
    return BodyPathModel(board=board, mdp=mdp, positions=positions, cells=cells, grid_shape=(nx, ny), state_index=state_index)


def _swing_ground_along_x(board: Board, x: np.ndarray, fy: np.ndarray) -> np.ndarray:
    """footstep.swing_ground of the one-cycle swings of build_body_path_model, (S, 4, A).

    Each swing runs along +x, from sx = fx - 4 STEP_ADVANCE to fx = x + HOME_XY[leg, 0] +
    AGGREGATE_OFFSETS[c, 0], at the fixed y fy (S, 4, A). swing_ground samples the line at
    _SWING_T and takes the highest foot-ground cell hit, so its value is the maximum of the
    foot-ground map over the cells ix_t of one row. Those cells depend only on the state's x
    (a few hundred distinct values, not S x 4 x A lines), and along a row they form one of a
    few offset patterns ix_t = base + o_t; so the maximum is a lookup in the map max-filtered
    with that pattern (a grey dilation along x by the pattern's offsets: the exact same cells,
    so the exact same value, at a small fraction of the 10 x S x 4 x A lookups)."""
    res = board.resolution
    foot = _ground_maps(board)[0]
    nx = foot.shape[0]
    xu, inv = np.unique(x, return_inverse=True)
    # The same arithmetic as footstep.swing_ground on the same values, once per distinct x.
    ex = xu[:, None, None] + HOME_XY[None, :, None, 0] + AGGREGATE_OFFSETS[None, None, :, 0]
    sx = ex - 4 * STEP_ADVANCE
    line = sx[..., None] + _SWING_T * (ex - sx)[..., None]  # (U, 4, A, T) x of the samples
    ix = np.clip(np.rint(line / res).astype(np.int64), 0, nx - 1)
    base = ix[..., -1]
    offsets = (ix - base[..., None]).reshape(-1, ix.shape[-1])
    patterns, pid = _unique_rows(offsets)
    # Grey dilation along x by each pattern's offsets (footprint centred on offset 0; mode
    # "nearest" repeats the edge row, as the lookup's index clipping does).
    dilated = np.empty((len(patterns),) + foot.shape)
    for i, p in enumerate(patterns):
        r = int(np.abs(p).max())
        footprint = np.zeros((2 * r + 1, 1), dtype=bool)
        footprint[p + r, 0] = True
        ndimage.maximum_filter(foot, footprint=footprint, mode="nearest", output=dilated[i])
    iy = np.clip(np.rint((fy + board.width / 2) / res).astype(np.int64), 0, foot.shape[1] - 1)
    return dilated[pid.reshape(base.shape)[inv], base[inv], iy]


def _sum_lookups(maps: np.ndarray, ix: np.ndarray, iy: np.ndarray, cells: np.ndarray, resolution: float) -> np.ndarray:
    """sum_j maps[ix[:, j], iy[:, j]] (S, F), added in the order of j: the numerator of the
    body-path terrain mean. The states lie on the BODY_GRID lattice, so where BODY_GRID is a
    whole number m of board cells and each lookup j is the same shift (dx_j, dy_j) from
    m * cells for every state (checked), the j-th terms of all states form one strided slice of
    the maps: the sum is taken slice by slice over the states' bounding box (the same elements
    added in the same order) instead of by S x J row gathers."""
    m = int(round(BODY_GRID / resolution))
    dx = ix - m * cells[:, :1]
    dy = iy - m * cells[:, 1:]
    if abs(m * resolution - BODY_GRID) > 1e-12 or np.any(dx != dx[:1]) or np.any(dy != dy[:1]):
        flat = maps.reshape(-1, maps.shape[-1])
        cell = ix * maps.shape[1] + iy
        total = flat[cell[:, 0]]
        for j in range(1, cell.shape[1]):
            total = total + flat[cell[:, j]]
        return total
    lo, hi = cells.min(axis=0), cells.max(axis=0)
    total = None
    for j in range(ix.shape[1]):
        x0, y0 = m * lo[0] + dx[0, j], m * lo[1] + dy[0, j]
        part = maps[x0 : x0 + m * (hi[0] - lo[0]) + 1 : m, y0 : y0 + m * (hi[1] - lo[1]) + 1 : m]
        total = part.copy() if total is None else total + part
    return total[cells[:, 0] - lo[0], cells[:, 1] - lo[1]]


def _unique_rows(rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """np.unique(rows, axis=0, return_inverse=True) for a few distinct int64 rows among
    many, by a hash of each row checked against the rows themselves (the slow lexicographic
    sort is the fallback, used only if two different rows share a hash)."""
    mix = np.random.default_rng(0x5EED).integers(1, 2**61, size=rows.shape[1], dtype=np.int64) | 1
    keys = (rows * mix).sum(axis=1)
    _, first, inv = np.unique(keys, return_index=True, return_inverse=True)
    if np.array_equal(rows[first][inv], rows):
        return rows[first], inv
    return np.unique(rows, axis=0, return_inverse=True)


def _lookup_map(board: Board, grid: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    ix = np.clip(np.rint(x / board.resolution).astype(np.int64), 0, grid.shape[0] - 1)
    iy = np.clip(np.rint((y + board.width / 2) / board.resolution).astype(np.int64), 0, grid.shape[1] - 1)
    return grid[ix, iy]


@per_object
def body_path_model(board: Board) -> BodyPathModel:
    """The board's body-path model, built once per board object and cached."""
    return build_body_path_model(board)


@per_object
def reference_body_path_model(board: Board) -> BodyPathModel:
    """The board's body-path model as built before issue 14 (``reference=True``), cached apart."""
    return build_body_path_model(board, reference=True)


def plan_body_path(
    board: Board, weights: np.ndarray | None = None, *, reward: np.ndarray | None = None, model: BodyPathModel | None = None
) -> np.ndarray:
    """Optimal state path from the start to the goal line under R(s) = w . phi(s) (or a given
    per-state ``reward``), by the tabular core: exact Dijkstra when R <= 0, else finite-horizon
    value iteration. Ties go to the shorter path (a TIE_BREAK_COST per state). Where some
    rewards are positive the optimum may wander to collect them (the horizon is the number of
    states), so learners that want goal-directed paths keep w . phi <= 0. ``model`` is the
    board's model if already built (``reference_body_path_model`` for the reference path)."""
    if model is None:
        model = body_path_model(board)
    if reward is None:
        w = tabular.check_weights(weights, N_FEATURES, "weights", default=DEFAULT_WEIGHTS)
        r = model.mdp.features @ w
    else:
        r = tabular.check_reward(model.mdp, reward)
    if not np.isfinite(tabular.shortest_path(model.mdp, np.minimum(r, 0.0)).values[model.mdp.start_state]):
        raise ValueError(f"board {board.name!r}: the goal is not reachable from the start")
    # Among equally good paths take the shortest (weights with no per-step cost, e.g. w = 0,
    # would otherwise let Dijkstra return any of them, however long).
    return tabular.best_path(model.mdp, r - TIE_BREAK_COST)
