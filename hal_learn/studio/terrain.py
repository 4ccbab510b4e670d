"""The studio's terrain domain: a person gives LittleDog advice on a board, as in Figure 3.

Figure 3 of the paper shows the two kinds of advice its teacher gave: (a) "complete body
trajectories for the robot's center of mass" and (b) at a footstep "where the robot stepped in
a suboptimal location", "the correct greedy foot placement". A :class:`TerrainSession` holds one
person's advice and turns each gesture into the learner's types, exactly as
:func:`hal_learn.experiments.quadruped.collect_training_data` builds them from the synthetic
expert:

- a drawn polyline becomes a :class:`~hal_learn.advice.PathDemo` in the board's body-path
  TabularMDP (:func:`snap_body_path`: each point to its nearest feasible centre-of-mass cell,
  gaps joined by the fewest moves, loops cut, joined to the start and cut at the goal line);
- a clicked foothold at step k of the current plan becomes a
  :class:`~hal_learn.advice.GreedyAdvice`: the chosen candidate against every other feasible
  candidate of that step in the plan's stance, with the margins of
  :func:`~hal_learn.experiments.quadruped.correction_margins`.

Every change is written at once, atomically, to the advice files ``hal quadruped table1
--body-demo ... --footstep-advice ...`` reads, through the public save functions; "Learn" fits
:class:`~hal_learn.HAL` on the advice so far and replans; "Walk" runs the plan in MuJoCo.
What can be kept per board is kept (the board, its body-path MDP and terrain features, and the
footstep problem of each body path with its candidates), so a Learn that leaves the body path
where it was replans only the footsteps.
"""

from __future__ import annotations

import base64
import threading
import time
from collections import OrderedDict
from pathlib import Path

import numpy as np
from scipy.sparse import csgraph, csr_array

from hal_envs.quadruped.bodypath import GOAL_OVERSHOOT
from hal_learn.advice import GreedyAdvice, PathDemo, load_greedy_advice, save_greedy_advice
from hal_learn.experiments import quadruped as q
from hal_learn.hal import HAL
from hal_learn.rewards import LinearReward

from ._common import StudioError, UndoStack, integer, png_bytes, points, remove_file, require

__all__ = ["TerrainSession", "snap_body_path", "SNAP_TOLERANCE", "REWARD_FILE"]

#: A drawn point farther than this from every feasible centre-of-mass cell is refused (m):
#: two body-grid cells, so a hand-drawn stroke may graze an obstacle's edge but not cross it.
SNAP_TOLERANCE = 0.04
#: A clicked foothold must lie this close to a candidate (m): half the candidate spacing.
CLICK_TOLERANCE = 0.011
#: Where a Learn writes the learned weights (a LinearReward, e.g. for baselines/footstep_ppo.py).
REWARD_FILE = "studio-learned-reward.json"
#: Footstep problems (one per body path) kept per session; each holds its candidates.
PROBLEM_CACHE = 8
#: Frames in the Walk strip, and the frame size (px).
STRIP_FRAMES = 6
FRAME_SIZE = (320, 240)
#: Simulated seconds between rendered frames of a Walk (a crossing takes 100-150 s; offscreen
#: frames cost more than the physics between them, so only what the strip needs is rendered).
WALK_FRAME_EVERY = 8.0


def _board(name: str):
    """A board by name, from the one registry (the names the CLI and the envs accept)."""
    from hal_envs.quadruped.boards import get_board

    if not isinstance(name, str):  # a Board object is for Python callers, not for the page
        raise StudioError(f"board must be a name such as 'training', got {name!r}")
    try:
        return get_board(name)
    except ValueError as exc:
        raise StudioError(str(exc)) from None


def _adjacency(model) -> csr_array:
    """The body-path MDP's moves as an unweighted graph (for joining drawn points)."""
    nxt = model.mdp.next_states
    rows = np.repeat(np.arange(nxt.shape[0]), nxt.shape[1])
    return csr_array((np.ones(rows.size), (rows, nxt.ravel())), shape=(nxt.shape[0],) * 2)


def snap_body_path(model, xy: np.ndarray, *, tolerance: float = SNAP_TOLERANCE) -> np.ndarray:
    """A connected state path of ``model.mdp`` from its start to the goal line that follows the
    drawn points ``xy`` (N, 2) in metres.

    Each point goes to its nearest feasible centre-of-mass cell (refused beyond ``tolerance``),
    consecutive cells are joined by a fewest-moves path, the path is joined to the MDP's start
    state, loops (a stroke that comes back on itself) are cut, and the path ends at the first
    goal cell of the MDP (``GOAL_OVERSHOOT`` past the goal line; a stroke that reaches the line
    is carried on there by the fewest moves). Raises StudioError naming the point or the gap that fails.
    """
    board = model.board
    xy = np.asarray(xy, dtype=np.float64)
    off = ~board.contains(xy[:, 0], xy[:, 1])
    if off.any():
        i = int(np.flatnonzero(off)[0])
        raise StudioError(
            f"point {i} of the body path, ({xy[i, 0]:.3f}, {xy[i, 1]:.3f}) m, is off the board "
            f"(x in [0, {board.length:.2f}], |y| <= {board.width / 2:.2f})"
        )
    d2 = ((xy[:, None, :] - model.positions[None, :, :]) ** 2).sum(axis=2)
    nearest = d2.argmin(axis=1)
    dist = np.sqrt(d2[np.arange(len(xy)), nearest])
    far = dist > tolerance
    if far.any():
        i = int(np.flatnonzero(far)[0])
        raise StudioError(
            f"point {i} of the body path, ({xy[i, 0]:.3f}, {xy[i, 1]:.3f}) m, is not a feasible body "
            f"position (the trunk would hit the terrain or a foot would be out of reach); the nearest "
            f"feasible one is {dist[i] * 100:.1f} cm away"
        )
    cells = [int(model.mdp.start_state)]
    for s in nearest.tolist():
        if s != cells[-1]:
            cells.append(int(s))
    nxt = model.mdp.next_states
    graph = None
    path = [cells[0]]
    for a, b in zip(cells[:-1], cells[1:]):
        if np.any(nxt[a] == b):
            path.append(b)
            continue
        if graph is None:
            graph = _adjacency(model)
        _, pred = csgraph.shortest_path(graph, unweighted=True, indices=a, return_predecessors=True)
        if pred[b] < 0:
            pa, pb = model.positions[a], model.positions[b]
            raise StudioError(
                f"the body path cannot go from ({pa[0]:.2f}, {pa[1]:.2f}) m to ({pb[0]:.2f}, {pb[1]:.2f}) m: "
                "no feasible body positions connect them"
            )
        seg = [b]
        while seg[-1] != a:
            seg.append(int(pred[seg[-1]]))
        path.extend(reversed(seg[:-1]))
    # Cut loops: a state seen before ends the detour that left it.
    out: list[int] = []
    where: dict[int, int] = {}
    for s in path:
        if s in where:
            for t in out[where[s] + 1 :]:
                del where[t]
            del out[where[s] + 1 :]
        else:
            where[s] = len(out)
            out.append(s)
    term = model.mdp.terminal[np.asarray(out)]
    end = model.positions[out[-1]]
    if not term.any() and end[0] >= board.goal_x - tolerance:
        # A stroke drawn to the goal line: the body-path MDP's goal lies GOAL_OVERSHOOT past it
        # (so that the gait's trunk crosses the line); carry the path on by the fewest moves.
        if graph is None:
            graph = _adjacency(model)
        dist, pred = csgraph.shortest_path(graph, unweighted=True, indices=out[-1], return_predecessors=True)
        goals = np.flatnonzero(model.mdp.terminal & np.isfinite(dist))
        if goals.size:
            g = int(goals[np.argmin(dist[goals])])
            seg = [g]
            while seg[-1] != out[-1]:
                seg.append(int(pred[seg[-1]]))
            out.extend(reversed(seg[:-1]))
            term = model.mdp.terminal[np.asarray(out)]
    if not term.any():
        raise StudioError(
            f"the body path must reach the goal line and run on half a gait cycle past it: x >= "
            f"{board.goal_x + GOAL_OVERSHOOT:.2f} m (the line is at {board.goal_x:.2f} m); it ends at "
            f"({end[0]:.2f}, {end[1]:.2f}) m"
        )
    return np.asarray(out[: int(np.argmax(term)) + 1], dtype=np.int64)


def _heightmap_rgb(board) -> np.ndarray:
    """The height map, top down (x to the right, +y up), grey by height with a light hillshade."""
    h = board.heights
    vmax = max(0.12, float(h.max()))
    gx, gy = np.gradient(h, board.resolution)
    shade = np.clip(0.5 + 0.5 * (-gx - gy) / np.sqrt(2.0), 0.0, 1.0)
    v = np.clip(0.12 + 0.78 * h / vmax, 0.0, 1.0) * 0.8 + 0.2 * shade
    img = np.rint(np.repeat(v.T[::-1, :, None], 3, axis=2) * 255).astype(np.uint8)
    return img


class TerrainSession:
    """One person's quadruped advice, its files, the current weights and plan.

    Args:
        advice_dir: folder of the advice files (created on the first change); advice already
            there is loaded, so a session resumes where the last one stopped.
        board: the board shown first, a name of the board registry
            (:mod:`hal_envs.quadruped.boards`: ``training``, ``testing``, ``procedural-<seed>``, ...).
    """

    def __init__(self, advice_dir: str | Path, board: str = "training") -> None:
        from hal_envs.quadruped.features import DEFAULT_WEIGHTS

        self.lock = threading.RLock()
        self.advice_dir = Path(advice_dir)
        self.body_file = self.advice_dir / q.BODY_DEMO_FILE
        self.corrections_file = self.advice_dir / q.CORRECTIONS_FILE
        self.reward_file = self.advice_dir / REWARD_FILE
        self.weights = np.array(DEFAULT_WEIGHTS, dtype=np.float64)
        self.weights_label = "default weights (no learning)"
        self.fit_info: dict | None = None
        self.walk_info: dict | None = None
        self.undo = UndoStack()
        self.plan_id = 0
        self._boards: dict[str, object] = {}
        self._problems: OrderedDict = OrderedDict()
        self._sim = None
        self.body_demo: PathDemo | None = None
        self.corrections: list[GreedyAdvice] = []
        # Where each correction was given, for drawing it (None for advice loaded from a file).
        self.marks: list[dict | None] = []
        self._load_files()
        self.set_board(board)

    # --- files ------------------------------------------------------------------------------
    def _load_files(self) -> None:
        from hal_envs.quadruped.features import N_FEATURES

        try:
            if self.body_file.exists():
                demo = PathDemo.load(self.body_file, domain=q.BODY_DOMAIN)
                if demo.n_features != N_FEATURES:
                    raise ValueError(f"it has {demo.n_features} features; the quadruped's have {N_FEATURES}")
                self.body_demo = demo
            if self.corrections_file.exists():
                adv = load_greedy_advice(self.corrections_file, domain=q.FOOTSTEP_DOMAIN)
                bad = [a.n_features for a in adv if a.n_features != N_FEATURES]
                if bad:
                    raise ValueError(f"a correction has {bad[0]} features; the quadruped's have {N_FEATURES}")
                self.corrections = list(adv)
                self.marks = [None] * len(adv)
        except (ValueError, OSError) as exc:
            raise ValueError(f"cannot resume from the advice in {self.advice_dir}: {exc}") from exc

    def _save_body(self) -> None:
        if self.body_demo is None:
            remove_file(self.body_file)
        else:
            self.body_demo.save(self.body_file)

    def _save_corrections(self) -> None:
        from hal_envs.quadruped.features import FOOTSTEP_FEATURE_NAMES

        if not self.corrections:
            remove_file(self.corrections_file)
        else:
            save_greedy_advice(self.corrections_file, self.corrections, domain=q.FOOTSTEP_DOMAIN, feature_names=FOOTSTEP_FEATURE_NAMES)

    # --- boards and plans -------------------------------------------------------------------
    def board_object(self, name: str):
        """The board of that name, built once per session (so its caches stay warm)."""
        if name not in self._boards:
            self._boards[name] = _board(name)
        return self._boards[name]

    def set_board(self, name: str) -> None:
        from hal_envs.quadruped.bodypath import body_path_model

        board = self.board_object(name)
        self.board_name = name
        self.board = board
        self.model = body_path_model(board)
        self.walk_info = None
        self._replan()

    def _problem(self, states: np.ndarray, xy: np.ndarray):
        from hal_envs.quadruped.footstep import make_problem

        key = (self.board_name, states.tobytes())
        prob = self._problems.get(key)
        if prob is None:
            prob = make_problem(self.board, xy)
            self._problems[key] = prob
            while len(self._problems) > PROBLEM_CACHE:
                self._problems.popitem(last=False)
        else:
            self._problems.move_to_end(key)
        return prob

    def _replan(self) -> None:
        from hal_envs.quadruped.bodypath import plan_body_path
        from hal_envs.quadruped.footstep import plan_footsteps
        from hal_envs.quadruped.planner import CrossingPlan

        t0 = time.perf_counter()
        try:
            states = plan_body_path(self.board, self.weights)
        except ValueError as exc:
            raise StudioError(f"cannot plan on board {self.board_name!r}: {exc}") from None
        xy = self.model.path_xy(states)
        problem = self._problem(states, xy)
        fp = plan_footsteps(problem, self.weights)
        steps = [(int(l), float(x), float(y), float(z)) for l, (x, y, z) in zip(fp.legs, fp.footholds)]
        self.plan = CrossingPlan(
            board_name=self.board.name, weights=self.weights.copy(), body_states=states, body_path=xy,
            poses=problem.poses.copy(), footsteps=steps, features=fp.features, footstep_plan=fp, problem=problem,
        )
        self.plan_id += 1
        self.plan_seconds = time.perf_counter() - t0

    def _check_plan(self, body: dict) -> int:
        pid = integer(require(body, "plan_id"), "plan_id")
        if pid != self.plan_id:
            raise StudioError(f"the plan changed since the page drew it (plan {pid}, now {self.plan_id}): pick the footstep again")
        return integer(require(body, "step"), "step", 0, self.plan.n_steps - 1)

    # --- advice -----------------------------------------------------------------------------
    def set_body_path(self, body: dict) -> None:
        """High-level advice: the drawn points become the PathDemo (replacing the last one)."""
        xy = points(require(body, "points"), "points", min_points=2)
        states = snap_body_path(self.model, xy)
        demo = PathDemo(
            self.model.mdp, states, low_level_steps=q.plan_crossing_steps(self.board, states),
            name=f"studio body path on board {self.board_name}", domain=q.BODY_DOMAIN,
        )
        previous = self.body_demo
        self.body_demo = demo
        try:
            self._save_body()
        except BaseException:
            self.body_demo = previous
            raise

        def revert() -> None:
            self.body_demo = previous
            self._save_body()

        self.undo.push(f"body path ({demo.n_actions} moves)", revert)

    def candidates(self, body: dict) -> dict:
        """The candidate footholds of step k of the current plan, feasible or not, with w . phi."""
        from hal_envs.quadruped.footstep import candidate_features

        k = self._check_plan(body)
        fp = self.plan.footstep_plan
        phi, pos, mask = candidate_features(self.plan.problem, fp.stances[k], k)
        r = phi @ self.weights
        return {
            "plan_id": self.plan_id,
            "step": k,
            "leg": int(fp.legs[k]),
            "planned": int(fp.actions[k]),
            "stance": [[round(float(x), 4), round(float(y), 4)] for x, y, _ in fp.stances[k]],
            "candidates": [
                {"index": i, "x": round(float(pos[i, 0]), 4), "y": round(float(pos[i, 1]), 4),
                 "feasible": bool(mask[i]), "reward": round(float(r[i]), 4)}
                for i in range(len(pos))
            ],
        }

    def correct(self, body: dict) -> None:
        """Low-level advice: the person's foothold at step k against every other feasible one."""
        from hal_envs.quadruped.footstep import candidate_features

        k = self._check_plan(body)
        fxy = points([require(body, "foothold")], "foothold")[0]
        board = self.board
        if not bool(board.contains(fxy[0], fxy[1])):
            raise StudioError(
                f"foothold ({fxy[0]:.3f}, {fxy[1]:.3f}) m is off the board "
                f"(x in [0, {board.length:.2f}], |y| <= {board.width / 2:.2f})"
            )
        fp = self.plan.footstep_plan
        phi, pos, mask = candidate_features(self.plan.problem, fp.stances[k], k)
        d = np.linalg.norm(pos[:, :2] - fxy[None], axis=1)
        c = int(np.argmin(d))
        if d[c] > CLICK_TOLERANCE:
            raise StudioError(
                f"foothold ({fxy[0]:.3f}, {fxy[1]:.3f}) m is not a candidate of step {k}: the nearest "
                f"candidate is {d[c] * 100:.1f} cm away (candidates lie on a 2 cm grid around the foot's home)"
            )
        if not mask[c]:
            raise StudioError(
                f"the candidate at ({pos[c, 0]:.2f}, {pos[c, 1]:.2f}) m is infeasible at step {k} (the leg would hit "
                "the terrain or the gait could not stand on it): pick a feasible one"
            )
        if c == int(fp.actions[k]):
            raise StudioError(f"({pos[c, 0]:.2f}, {pos[c, 1]:.2f}) m is the foothold the plan already takes at step {k}: pick a better one")
        feasible = np.flatnonzero(mask)
        alts = feasible[feasible != c]
        if alts.size == 0:
            raise StudioError(f"step {k} has no other feasible foothold: there is nothing to prefer it to")
        advice = GreedyAdvice(
            chosen=phi[c], alternatives=phi[alts], state=k, chosen_state=c,
            alternative_states=tuple(int(i) for i in alts), margins=q.correction_margins(pos[c], pos[alts]),
        )
        mark = {
            "board": self.board_name, "plan_id": self.plan_id, "step": k, "leg": int(fp.legs[k]),
            "chosen": [round(float(pos[c, 0]), 4), round(float(pos[c, 1]), 4)],
            "planned": [round(float(fp.footholds[k, 0]), 4), round(float(fp.footholds[k, 1]), 4)],
        }
        old_corr, old_marks = list(self.corrections), list(self.marks)
        # A second click at the same step of the same plan is a change of mind: it replaces the first.
        same = [i for i, m in enumerate(self.marks) if m and m["plan_id"] == self.plan_id and m["board"] == self.board_name and m["step"] == k]
        if same:
            self.corrections[same[0]], self.marks[same[0]] = advice, mark
        else:
            self.corrections.append(advice)
            self.marks.append(mark)
        try:
            self._save_corrections()
        except BaseException:
            self.corrections, self.marks = old_corr, old_marks
            raise

        def revert() -> None:
            self.corrections, self.marks = old_corr, old_marks
            self._save_corrections()

        self.undo.push(f"correction at step {k}", revert)

    def undo_last(self) -> str:
        return self.undo.pop()

    # --- learning and walking ---------------------------------------------------------------
    def learn(self) -> None:
        """Fit HAL on the advice so far (both levels, or the one given) and replan."""
        demos = [self.body_demo] if self.body_demo is not None else []
        if not demos and not self.corrections:
            raise StudioError("there is no advice yet: draw a body path or correct a footstep first")
        mode = "both" if demos and self.corrections else ("high" if demos else "low")
        before = self.plan
        t0 = time.perf_counter()
        learner = HAL(mode=mode)
        learner.fit(demos, list(self.corrections))
        res = learner.result_
        fit_s = time.perf_counter() - t0
        from hal_envs.quadruped.features import FOOTSTEP_FEATURE_NAMES

        self.weights = np.asarray(res.w, dtype=np.float64)
        LinearReward(self.weights, tuple(FOOTSTEP_FEATURE_NAMES)).save(self.reward_file)
        self._replan()
        after = self.plan
        n = min(before.n_steps, after.n_steps)
        moved = int(np.sum(np.linalg.norm(before.footstep_plan.footholds[:n, :2] - after.footstep_plan.footholds[:n, :2], axis=1) > 1e-6))
        moved += abs(before.n_steps - after.n_steps)
        self.weights_label = f"HAL ({mode}) on {len(demos)} body path(s) and {len(self.corrections)} correction(s)"
        self.fit_info = {
            "mode": mode,
            "iterations": int(res.iterations),
            "converged": bool(res.converged),
            "w_norm": float(f"{np.linalg.norm(res.w):.3g}"),
            "low_slack": round(float(np.sum(res.xi)), 3) if len(res.xi) else None,
            "high_slack": round(float(np.sum(res.eta)), 3) if len(res.eta) else None,
            "fit_seconds": round(fit_s, 3),
            "plan_seconds": round(self.plan_seconds, 3),
            "footsteps_changed": moved,
            "body_path_changed": not np.array_equal(before.body_states, after.body_states),
        }
        self.walk_info = None

    def reset_weights(self) -> None:
        """Back to the default weights (no learning) and their plan; the advice stays."""
        from hal_envs.quadruped.features import DEFAULT_WEIGHTS

        self.weights = np.array(DEFAULT_WEIGHTS, dtype=np.float64)
        self.weights_label = "default weights (no learning)"
        self.fit_info = None
        self.walk_info = None
        self._replan()

    def walk(self) -> dict:
        """Run the current plan in MuJoCo; the outcome and a strip of frames (when GL renders)."""
        from hal_envs.quadruped.littledog import LittleDogSim, run_plan
        from hal_envs.quadruped.littledog.render import LittleDogRenderer

        if self._sim is None:
            self._sim = LittleDogSim(self.board)
        t0 = time.perf_counter()
        strip, note = None, ""
        try:
            renderer = LittleDogRenderer(self._sim, *FRAME_SIZE)
            try:
                res = run_plan(self.board, self.plan, sim=self._sim, render=True, frame_every=WALK_FRAME_EVERY, renderer=renderer)
            finally:
                renderer.close()
            idx = np.unique(np.linspace(0, len(res.frames) - 1, min(STRIP_FRAMES, len(res.frames))).round().astype(int))
            gap = np.full((FRAME_SIZE[1], 4, 3), 255, dtype=np.uint8)
            tiles = []
            for i in idx:
                tiles += [np.asarray(res.frames[i])[..., :3], gap]
            strip = "data:image/png;base64," + base64.b64encode(png_bytes(np.concatenate(tiles[:-1], axis=1))).decode()
        except Exception as exc:  # no GL context on this machine: walk without pictures
            note = f"no frames ({type(exc).__name__}: {exc}); set MUJOCO_GL=egl or osmesa to render"
            res = run_plan(self.board, self.plan, sim=self._sim)
        self.walk_info = {
            "plan_id": self.plan_id,
            "board": self.board_name,
            "success": bool(res.success),
            "fell": bool(res.falls),
            "fall_reason": res.fall_reason,
            "crossing_time": None if not np.isfinite(res.crossing_time) else round(float(res.crossing_time), 2),
            "sim_time": round(float(res.sim_time), 2),
            "footsteps_done": int(res.footsteps_done),
            "footsteps_planned": int(self.plan.n_steps),
            "slips": int(res.slips),
            "final_trunk_x": round(float(self._sim.data.qpos[0]), 3),
            "goal_x": float(self.board.goal_x),
            "wall_seconds": round(time.perf_counter() - t0, 2),
            "note": note,
        }
        return {"walk": self.walk_info, "strip": strip}

    # --- what the page draws ----------------------------------------------------------------
    def heightmap_png(self, name: str | None = None) -> bytes:
        return png_bytes(_heightmap_rgb(self.board if name is None else self.board_object(name)))

    def state(self) -> dict:
        from hal_envs.quadruped.bodypath import BODY_GRID

        b, m, plan = self.board, self.model, self.plan
        fp = plan.footstep_plan
        feasible = (m.state_index >= 0).astype(np.uint8)
        demo = self.body_demo
        demo_xy = None
        if demo is not None and demo.mdp.n_states == m.mdp.n_states and np.array_equal(demo.mdp.features, m.mdp.features):
            demo_xy = [[round(float(x), 4), round(float(y), 4)] for x, y in m.path_xy(demo.path)]
        return {
            "domain": "terrain",
            "board": {
                "name": self.board_name, "length": b.length, "width": b.width, "start_x": b.start_x, "goal_x": b.goal_x,
                "resolution": b.resolution, "height_max": round(float(b.heights.max()), 4),
            },
            "body_grid": {
                # Lattice cell (ix, iy) is at x = ix * spacing, y = y0 + iy * spacing; feasible[ix * ny + iy].
                "nx": int(m.grid_shape[0]), "ny": int(m.grid_shape[1]), "spacing": BODY_GRID,
                "y0": float(-(m.grid_shape[1] - 1) * BODY_GRID / 2), "feasible": "".join(map(str, feasible.ravel().tolist())),
            },
            "plan_id": self.plan_id,
            "plan": {
                "weights": self.weights_label,
                "body_path": [[round(float(x), 4), round(float(y), 4)] for x, y in plan.body_path],
                "footsteps": [
                    {"step": k, "leg": int(fp.legs[k]), "x": round(float(fp.footholds[k, 0]), 4), "y": round(float(fp.footholds[k, 1]), 4),
                     "stuck": bool(fp.stuck[k])}
                    for k in range(plan.n_steps)
                ],
                "n_steps": plan.n_steps,
                "n_stuck": plan.n_stuck,
                "reward": round(plan.reward, 3),
                "plan_seconds": round(self.plan_seconds, 3),
            },
            "advice": {
                "body_path": None if demo is None else {"name": demo.name, "n_actions": demo.n_actions, "low_level_steps": demo.low_level_steps, "xy": demo_xy},
                "corrections": [m_ if m_ else {"loaded": True} for m_ in self.marks],
                "n_corrections": len(self.corrections),
            },
            "files": {
                "body_demo": str(self.body_file), "body_demo_saved": self.body_file.exists(),
                "corrections": str(self.corrections_file), "corrections_saved": self.corrections_file.exists(),
                "command": f"hal quadruped table1 --body-demo {self.body_file} --footstep-advice {self.corrections_file}",
            },
            "fit": self.fit_info,
            "walk": self.walk_info,
            "undo": self.undo.label,
        }
