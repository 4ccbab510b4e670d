"""The hierarchical multi-room gridworld (paper Section 4.1, footnote 6)."""

from hal_envs.gridworld.expert import Expert, GreedyChoice
from hal_envs.gridworld.hierarchy import (
    HierarchicalPlan,
    aggregate_features,
    flat_plan,
    hierarchical_plan,
    room_mdp,
    room_path_of,
    steps_per_room,
)
from hal_envs.gridworld.layout import (
    N_FEATURES,
    Action,
    GridLayout,
    GridWorld,
    make_gridworld,
    make_layout,
    true_weights,
)

__all__ = [
    "Action",
    "Expert",
    "GreedyChoice",
    "GridLayout",
    "GridWorld",
    "HierarchicalPlan",
    "N_FEATURES",
    "aggregate_features",
    "flat_plan",
    "hierarchical_plan",
    "make_gridworld",
    "make_layout",
    "room_mdp",
    "room_path_of",
    "steps_per_room",
    "true_weights",
]
