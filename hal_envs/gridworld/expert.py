"""The gridworld expert: it knows the true weights w* and gives advice at both levels.

- Full demonstration (for flat apprenticeship learning): its optimal trajectory on the whole
  grid under R = w* . phi (exact shortest path, equal to full value iteration).
- High-level advice (Section 3.2): a full policy *in the high-level MDP*, i.e. the optimal
  room path of the room MDP under the true averaged reward (eq. 2): ``optimal_room_path``.
  The rooms its low-level trajectory passes through (psi applied along it) are also
  available as ``room_path``; that route need not be optimal in the averaged room MDP (the
  expert knows the cells, the room MDP only their averages), so as high-level advice it
  contradicts the high-level model the learner uses.
- Low-level advice (Section 3.3): at a chosen state s_l, the greedy next state
  s'_l = argmax_{s'' reachable from s_l} w* . phi(s'') together with every reachable s''.
  "Reachable" is the paper's: P(s'' | s_l, a) > 0 for some a, so a wall next to s_l makes s_l
  itself reachable. Ties go to the lowest state id. Advice states are drawn, without
  replacement, from the non-goal states of the expert's own trajectory.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from hal_envs.gridworld.hierarchy import flat_plan, room_mdp, room_path_of
from hal_envs.gridworld.layout import GridWorld
from hal_envs.tabular import TabularMDP, best_path, check_weights, reachable_states

__all__ = ["Expert", "GreedyChoice"]


@dataclass(frozen=True)
class GreedyChoice:
    """One piece of greedy low-level advice."""

    state: int
    """s_l, where the advice is given."""
    chosen: int
    """s'_l, the state the expert would step to."""
    reachable: np.ndarray
    """Every state reachable from s_l in one step (chosen included), sorted."""

    @property
    def alternatives(self) -> np.ndarray:
        """The s''_l the constraint compares against: reachable states other than the chosen."""
        return self.reachable[self.reachable != self.chosen]


@dataclass(frozen=True, eq=False)
class Expert:
    """An expert with the true weights for one gridworld."""

    world: GridWorld
    """The MDP\\R the expert acts in."""
    w: np.ndarray
    """The true reward weights w*."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "w", check_weights(self.w, self.world.mdp.n_features))

    @cached_property
    def reward(self) -> np.ndarray:
        return self.world.features @ self.w

    @cached_property
    def trajectory(self) -> np.ndarray:
        """The optimal low-level path from start to goal."""
        return flat_plan(self.world, self.w)

    @cached_property
    def room_path(self) -> np.ndarray:
        """The rooms the optimal trajectory passes through, in order."""
        return room_path_of(self.world.layout, self.trajectory)

    @cached_property
    def high_mdp(self) -> TabularMDP:
        """The room MDP with averaged features (eq. 2)."""
        return room_mdp(self.world)

    @cached_property
    def optimal_room_path(self) -> np.ndarray:
        """The optimal path of the room MDP under the true averaged reward w* . phi_h."""
        return best_path(self.high_mdp, self.high_mdp.features @ self.w)

    def greedy(self, state: int) -> GreedyChoice:
        """The expert's greedy choice at ``state``."""
        reach = reachable_states(self.world.mdp, int(state))
        vals = self.reward[reach]
        chosen = int(reach[np.flatnonzero(vals == vals.max())[0]])
        return GreedyChoice(state=int(state), chosen=chosen, reachable=reach)

    def greedy_advice(self, n: int, rng: np.random.Generator) -> list[GreedyChoice]:
        """Greedy advice at n distinct states of the expert's trajectory (goal excluded)."""
        candidates = self.trajectory[:-1]
        if not 0 <= n <= candidates.size:
            raise ValueError(f"n must lie in 0..{candidates.size} (the trajectory's non-goal states), got {n}")
        picks = np.sort(rng.choice(candidates.size, size=n, replace=False))
        return [self.greedy(int(candidates[i])) for i in picks]
