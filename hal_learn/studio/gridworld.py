"""The studio's gridworld domain: a person gives HAL advice in the multi-room grid (Section 4.1).

The person sees the rooms with a heat map (the true cost w* . phi, the learned cost, or one
feature) and the hierarchical controller's current plan, and gives the two kinds of advice the
paper's gridworld expert gives:

- a room path, drawn as one stroke across the rooms from the start room to the goal room: a
  :class:`~hal_learn.advice.PathDemo` in the room MDP (eq. 2's averaged features), Section 3.2;
- greedy cell choices: a cell s and the neighbour the person would step to, a
  :class:`~hal_learn.advice.GreedyAdvice` against every other cell reachable from s in one
  step (``GreedyAdvice.from_mdp``, as the experiments build it), Section 3.3.

"Learn" fits :class:`~hal_learn.HAL` and reports the suboptimality (V* - V^pi) / |V*| of the
hierarchical plan under the true reward, on this world and on held-out worlds with the same
true weights (the Figure 2 metric). Advice is saved at once, atomically, through the public
save functions.
"""

from __future__ import annotations

import threading
import time
from pathlib import Path

import numpy as np

from hal_envs.tabular import reachable_states
from hal_learn.advice import GreedyAdvice, PathDemo, load_greedy_advice, save_greedy_advice
from hal_learn.experiments.gridworld import CELL_DOMAIN, ROOM_DOMAIN
from hal_learn.hal import HAL

from ._common import StudioError, UndoStack, integer, png_bytes, remove_file, require

__all__ = ["GridSession", "ROOM_PATH_FILE", "GREEDY_FILE", "HELDOUT"]

ROOM_PATH_FILE = "gridworld-room-path.npz"
GREEDY_FILE = "gridworld-greedy-advice.json"
#: Held-out worlds (same true weights, other cells) the suboptimality is also reported on.
HELDOUT = 5
# Seeds of the held-out worlds: this far above the shown world's seed.
_HELDOUT_OFFSET = 50_000
HEATMAPS = ("true", "learned")


class GridSession:
    """One person's gridworld advice, its files, the current weights and plan.

    Args:
        advice_dir: folder of the advice files; advice already there is loaded.
        seed: the world's seed (``make_gridworld(seed)``, the paper's 111 x 111 grid).
        reward_seed: seed of the true weights w* (``true_weights(reward_seed)``).
    """

    def __init__(self, advice_dir: str | Path, seed: int = 0, reward_seed: int = 0) -> None:
        from hal_envs.gridworld import true_weights

        self.lock = threading.RLock()
        self.advice_dir = Path(advice_dir)
        self.room_file = self.advice_dir / ROOM_PATH_FILE
        self.greedy_file = self.advice_dir / GREEDY_FILE
        self.reward_seed = int(reward_seed)
        self.w_true = true_weights(self.reward_seed)
        self.weights = np.zeros_like(self.w_true)
        self.weights_label = "w = 0 (no learning: fewest steps)"
        self.fit_info: dict | None = None
        self.undo = UndoStack()
        self.room_demo: PathDemo | None = None
        self.greedy: list[GreedyAdvice] = []
        self.marks: list[dict | None] = []
        self._heldout: dict = {}
        self._load_files()
        self.set_world(seed)

    def _load_files(self) -> None:
        try:
            if self.room_file.exists():
                self.room_demo = PathDemo.load(self.room_file, domain=ROOM_DOMAIN)
            if self.greedy_file.exists():
                self.greedy = list(load_greedy_advice(self.greedy_file, domain=CELL_DOMAIN))
                self.marks = [None] * len(self.greedy)
        except (ValueError, OSError) as exc:
            raise ValueError(f"cannot resume from the advice in {self.advice_dir}: {exc}") from exc

    def _save_room(self) -> None:
        if self.room_demo is None:
            remove_file(self.room_file)
        else:
            self.room_demo.save(self.room_file)

    def _save_greedy(self) -> None:
        if not self.greedy:
            remove_file(self.greedy_file)
        else:
            save_greedy_advice(self.greedy_file, self.greedy, domain=CELL_DOMAIN, feature_names=self.world.mdp.feature_names)

    # --- the world ------------------------------------------------------------------------------
    def set_world(self, seed) -> None:
        from hal_envs.gridworld import Expert, make_gridworld, room_mdp

        seed = integer(seed, "seed", 0, 2**31 - 1)
        self.seed = seed
        self.world = make_gridworld(seed)
        self.high = room_mdp(self.world)
        self.expert = Expert(self.world, self.w_true)
        self._replan()

    def _replan(self) -> None:
        from hal_envs.gridworld import hierarchical_plan

        t0 = time.perf_counter()
        self.plan = hierarchical_plan(self.world, self.weights, high=self.high)
        self.plan_seconds = time.perf_counter() - t0

    def _cell(self, value, name: str) -> int:
        lay = self.world.layout
        if not isinstance(value, list) or len(value) != 2:
            raise StudioError(f"{name} must be a [row, col] pair, got {value!r}")
        r, c = integer(value[0], f"{name} row"), integer(value[1], f"{name} col")
        try:
            return lay.state_of((r, c), name)
        except ValueError as exc:
            raise StudioError(str(exc)) from None

    # --- advice -----------------------------------------------------------------------------
    def set_room_path(self, body: dict) -> None:
        """High-level advice: the rooms of one stroke, start room to goal room."""
        raw = require(body, "rooms")
        lay = self.world.layout
        if not isinstance(raw, list) or not raw:
            raise StudioError(f"rooms must be a non-empty list of room ids, got {raw!r}")
        rooms = [integer(r, f"rooms[{i}]", 0, lay.n_rooms - 1) for i, r in enumerate(raw)]
        rooms = [r for i, r in enumerate(rooms) if i == 0 or r != rooms[i - 1]]
        start, goal = int(self.high.start_state), int(self.high.terminal_states[0])
        if rooms[0] != start:
            raise StudioError(f"the room path must begin in the start room {start} (top left), got room {rooms[0]}")
        if rooms[-1] != goal:
            raise StudioError(f"the room path must end in the goal room {goal} (bottom right), got room {rooms[-1]}")
        nb = lay.room_neighbours()
        for a, b in zip(rooms[:-1], rooms[1:]):
            if b not in nb[a]:
                raise StudioError(f"room {b} is not next to room {a}: a room path moves through doors to neighbouring rooms")
        demo = PathDemo(self.high, np.asarray(rooms), low_level_steps=int(lay.pitch * (len(rooms) - 1)),
                        name=f"studio room path, gridworld seed {self.seed}", domain=ROOM_DOMAIN)
        previous = self.room_demo
        self.room_demo = demo
        try:
            self._save_room()
        except BaseException:
            self.room_demo = previous
            raise

        def revert() -> None:
            self.room_demo = previous
            self._save_room()

        self.undo.push(f"room path ({len(rooms)} rooms)", revert)

    def add_greedy(self, body: dict) -> None:
        """Low-level advice: from cell ``state`` the person would step to cell ``chosen``."""
        s = self._cell(require(body, "state"), "state")
        c = self._cell(require(body, "chosen"), "chosen")
        lay = self.world.layout
        if s == self.world.goal_state:
            raise StudioError("the goal cell ends the episode: no choice is made there")
        # Reachable as in the paper (and the expert): by some action, so next to a wall the
        # cell itself is reachable (bumping the wall), and a choice to stay is advice too.
        if c not in set(reachable_states(self.world.mdp, s).tolist()):
            rs, cs = lay.state_cell[s]
            rc, cc = lay.state_cell[c]
            raise StudioError(f"cell ({rc}, {cc}) is not reachable from cell ({rs}, {cs}) in one step: pick a neighbouring free cell")
        try:
            advice = GreedyAdvice.from_mdp(self.world.mdp, s, c)
        except ValueError as exc:
            raise StudioError(str(exc)) from None
        mark = {"seed": self.seed, "state": [int(v) for v in lay.state_cell[s]], "chosen": [int(v) for v in lay.state_cell[c]]}
        old, old_marks = list(self.greedy), list(self.marks)
        same = [i for i, m in enumerate(self.marks) if m and m["seed"] == self.seed and m["state"] == mark["state"]]
        if same:
            self.greedy[same[0]], self.marks[same[0]] = advice, mark
        else:
            self.greedy.append(advice)
            self.marks.append(mark)
        try:
            self._save_greedy()
        except BaseException:
            self.greedy, self.marks = old, old_marks
            raise

        def revert() -> None:
            self.greedy, self.marks = old, old_marks
            self._save_greedy()

        self.undo.push(f"greedy choice at ({mark['state'][0]}, {mark['state'][1]})", revert)

    def undo_last(self) -> str:
        return self.undo.pop()

    # --- learning ---------------------------------------------------------------------------
    def _suboptimality(self, world_seed: int, w: np.ndarray) -> float:
        from hal_envs.gridworld import Expert, hierarchical_plan, make_gridworld
        from hal_envs.tabular import path_return

        if world_seed == self.seed:
            ex = self.expert
        else:  # held-out worlds and their optima, built once per session
            ex = self._heldout.get(world_seed)
            if ex is None:
                ex = self._heldout[world_seed] = Expert(make_gridworld(world_seed), self.w_true)
        v_star = path_return(ex.world.mdp, ex.trajectory, ex.reward)
        v_pi = path_return(ex.world.mdp, hierarchical_plan(ex.world, w).path, ex.reward)
        return float((v_star - v_pi) / abs(v_star))

    def evaluate(self, w: np.ndarray) -> dict:
        held = [self._suboptimality(self.seed + _HELDOUT_OFFSET + k, w) for k in range(HELDOUT)]
        return {"this_world": round(self._suboptimality(self.seed, w), 4), "heldout_mean": round(float(np.mean(held)), 4),
                "heldout": [round(v, 4) for v in held]}

    def learn(self) -> None:
        demos = [self.room_demo] if self.room_demo is not None else []
        if not demos and not self.greedy:
            raise StudioError("there is no advice yet: draw a room path or pick a greedy cell first")
        mode = "both" if demos and self.greedy else ("high" if demos else "low")
        t0 = time.perf_counter()
        learner = HAL(mode=mode)
        learner.fit(demos, list(self.greedy))
        res = learner.result_
        fit_s = time.perf_counter() - t0
        before = self.evaluate(self.weights)
        self.weights = np.asarray(res.w, dtype=np.float64)
        self._replan()
        after = self.evaluate(self.weights)
        self.weights_label = f"HAL ({mode}) on {len(demos)} room path(s) and {len(self.greedy)} greedy choice(s)"
        self.fit_info = {
            "mode": mode, "iterations": int(res.iterations), "converged": bool(res.converged),
            "fit_seconds": round(fit_s, 3), "suboptimality": after, "suboptimality_before": before,
            "cosine_to_true": round(float(self.weights @ self.w_true / max(1e-12, np.linalg.norm(self.weights) * np.linalg.norm(self.w_true))), 4),
        }

    # --- what the page draws ----------------------------------------------------------------
    def heatmap_png(self, kind: str) -> bytes:
        from hal_envs.gridworld.render import cell_image, heat_values

        if kind in HEATMAPS:
            w = self.w_true if kind == "true" else self.weights
            values = heat_values(self.world, w, "reward")
        else:
            n = self.world.mdp.n_features
            if not (kind.startswith("f") and kind[1:].isdigit() and int(kind[1:]) < n):
                raise StudioError(f"heat map must be 'true', 'learned' or a feature f0..f{n - 1}, got {kind!r}")
            values = heat_values(self.world, self.weights, int(kind[1:]))
        return png_bytes(cell_image(self.world.layout, values, goal_states=[self.world.goal_state]))

    def state(self) -> dict:
        lay = self.world.layout
        cells = lambda path: [[int(r), int(c)] for r, c in lay.state_cell[np.asarray(path, dtype=np.int64)]]  # noqa: E731
        demo = self.room_demo
        shown = demo is not None and demo.mdp.n_states == self.high.n_states and np.array_equal(demo.mdp.features, self.high.features)
        return {
            "domain": "gridworld",
            "world": {
                "seed": self.seed, "reward_seed": self.reward_seed, "size": lay.size, "rooms_per_side": lay.rooms_per_side,
                "pitch": lay.pitch, "start": cells([self.world.start_state])[0], "goal": cells([self.world.goal_state])[0],
                "start_room": int(self.high.start_state), "goal_room": int(self.high.terminal_states[0]),
                "n_features": int(self.world.mdp.n_features),
            },
            "plan": {"weights": self.weights_label, "path": cells(self.plan.path), "room_path": [int(r) for r in self.plan.room_path],
                     "plan_seconds": round(self.plan_seconds, 4)},
            "advice": {
                "room_path": None if demo is None else {"name": demo.name, "rooms": [int(r) for r in demo.path] if shown else None, "n_actions": demo.n_actions},
                "greedy": [m if m else {"loaded": True} for m in self.marks],
                "n_greedy": len(self.greedy),
            },
            "files": {"room_path": str(self.room_file), "room_path_saved": self.room_file.exists(),
                      "greedy": str(self.greedy_file), "greedy_saved": self.greedy_file.exists()},
            "fit": self.fit_info,
            "undo": self.undo.label,
        }
