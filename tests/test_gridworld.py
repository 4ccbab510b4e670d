"""Known-answer tests of the multi-room gridworld (paper Section 4.1, footnote 6).

The layout is checked cell by cell against the protocol (100 rooms, 10 360 states, one door of
width 2 between every pair of neighbouring rooms and nowhere else, every room reachable); the
averaged features against a brute-force mean; the hierarchical controller against the flat
optimum; the expert's greedy advice against its definition.
"""

from __future__ import annotations

import numpy as np
import pytest

from hal_envs.gridworld import (
    N_FEATURES,
    Expert,
    aggregate_features,
    flat_plan,
    hierarchical_plan,
    make_gridworld,
    make_layout,
    room_mdp,
    room_path_of,
    steps_per_room,
    true_weights,
)
from hal_envs.gridworld.layout import WEIGHT_GROUPS
from hal_envs.tabular import path_return, reachable_states, validate_path, value_iteration


@pytest.fixture(scope="module")
def world():
    return make_gridworld(0)


@pytest.fixture(scope="module")
def w_true():
    return true_weights(0)


def _reachable_from(next_states: np.ndarray, s0: int) -> np.ndarray:
    seen = np.zeros(next_states.shape[0], dtype=bool)
    seen[s0] = True
    frontier = np.array([s0])
    while frontier.size:
        nb = np.unique(next_states[frontier].ravel())
        frontier = nb[~seen[nb]]
        seen[frontier] = True
    return seen


# --- layout --------------------------------------------------------------------------------


def test_paper_layout_sizes():
    lay = make_layout()
    assert lay.size == 111
    assert lay.n_rooms == 100
    assert lay.n_states == 10_360
    # Every room has its 100 interior cells plus the doors it owns (east and south walls).
    interior = ~lay.is_door
    assert np.all(np.bincount(lay.room_of[interior], minlength=100) == 100)
    assert lay.is_door.sum() == 180 * 2
    assert steps_per_room(lay) == 11.0


@pytest.mark.parametrize("rooms_per_side,room_size,door_width", [(10, 10, 2), (3, 5, 2), (4, 6, 3), (2, 4, 1)])
def test_doors_of_the_given_width_between_every_pair_of_neighbours_and_none_elsewhere(rooms_per_side, room_size, door_width):
    lay = make_layout(rooms_per_side, room_size, door_width)
    p, k, free = lay.pitch, rooms_per_side, lay.free
    on_wall = (np.arange(lay.size) % p == 0)
    # Outer border and every wall crossing are solid.
    assert not free[0].any() and not free[-1].any() and not free[:, 0].any() and not free[:, -1].any()
    assert not free[np.ix_(on_wall, on_wall)].any()
    # Room interiors are entirely free.
    assert free[np.ix_(~on_wall, ~on_wall)].all()
    n_door_cells = 0
    for i in range(k):
        for j in range(k):
            rows = slice(i * p + 1, i * p + 1 + room_size)
            cols = slice(j * p + 1, j * p + 1 + room_size)
            if j + 1 < k:  # east wall: one contiguous door of door_width cells
                seg = free[rows, (j + 1) * p]
                idx = np.flatnonzero(seg)
                assert idx.size == door_width and np.all(np.diff(idx) == 1)
                n_door_cells += idx.size
            if i + 1 < k:  # south wall
                seg = free[(i + 1) * p, cols]
                idx = np.flatnonzero(seg)
                assert idx.size == door_width and np.all(np.diff(idx) == 1)
                n_door_cells += idx.size
    # No free cell on a wall line besides those doors.
    wall_line = on_wall[:, None] | on_wall[None, :]
    assert free[wall_line].sum() == n_door_cells == 2 * k * (k - 1) * door_width
    assert lay.is_door.sum() == n_door_cells


def test_door_cells_join_exactly_the_two_neighbouring_rooms():
    lay = make_layout()
    for s in np.flatnonzero(lay.is_door):
        nb = set(lay.room_of[lay.next_states[s]].tolist()) - {int(lay.room_of[s])}
        assert len(nb) == 1
        (other,) = nb
        i, j = lay.room_coords(lay.room_of[s])
        oi, oj = lay.room_coords(other)
        # psi gives a door to the room west (vertical wall) or north (horizontal) of it.
        assert (oi, oj) in ((i, j + 1), (i + 1, j))


def test_every_room_is_reachable(world):
    lay = world.layout
    seen = _reachable_from(lay.next_states, world.start_state)
    assert seen.all()
    assert set(lay.room_of[seen].tolist()) == set(range(lay.n_rooms))
    # Moves are local: every successor is the cell itself or a 4-neighbour.
    d = np.abs(lay.state_cell[lay.next_states] - lay.state_cell[:, None, :]).sum(axis=2)
    assert np.all(d <= 1)


def test_room_neighbours_match_the_cell_graph():
    lay = make_layout()
    room_nb = lay.room_neighbours()
    cell_edges = set(zip(lay.room_of.repeat(4).tolist(), lay.room_of[lay.next_states].ravel().tolist()))
    for r in range(lay.n_rooms):
        for a in range(4):
            assert (r, int(room_nb[r, a])) in cell_edges


# --- features and weights ------------------------------------------------------------------


def test_averaged_features_match_a_brute_force_average(world):
    lay = world.layout
    high = room_mdp(world)
    assert high.n_states == 100 and high.n_features == N_FEATURES
    brute = np.array([world.features[lay.room_of == r].mean(axis=0) for r in range(lay.n_rooms)])
    np.testing.assert_allclose(high.features, brute, atol=1e-12)
    np.testing.assert_allclose(aggregate_features(world.features, lay.room_of, lay.n_rooms), brute, atol=1e-12)
    assert high.start_state == lay.room_of[world.start_state]
    assert high.terminal_states.tolist() == [lay.room_of[world.goal_state]]


def test_aggregate_features_rejects_an_empty_high_level_state():
    with pytest.raises(ValueError, match="have no low-level states"):
        aggregate_features(np.ones((3, 2)), np.array([0, 0, 2]), 3)
    with pytest.raises(ValueError, match="partition must have one entry"):
        aggregate_features(np.ones((3, 2)), np.array([0, 1]), 2)


def test_features_are_binary_and_room_specific(world):
    phi = world.features
    assert phi.shape == (10_360, N_FEATURES)
    assert set(np.unique(phi).tolist()) <= {0.0, 1.0}
    # Rooms differ: the per-room probabilities spread out and the cell frequencies follow them.
    lay = world.layout
    freq = np.array([phi[lay.room_of == r].mean(axis=0) for r in range(lay.n_rooms)])
    assert np.corrcoef(freq.ravel(), world.room_probs.ravel())[0, 1] > 0.9


@pytest.mark.parametrize("seed", [0, 1, 7, 123])
def test_true_weights_lie_in_the_documented_ranges(seed):
    w = true_weights(seed)
    assert w.shape == (N_FEATURES,)
    lo = 0
    for n, a, b in WEIGHT_GROUPS:
        assert np.all((w[lo : lo + n] >= a) & (w[lo : lo + n] <= b))
        lo += n
    assert [n for n, _, _ in WEIGHT_GROUPS] == [10, 20, 10]
    np.testing.assert_array_equal(w, true_weights(seed))


def test_same_seed_same_mdp_different_seed_different_features():
    a, b, c = make_gridworld(3), make_gridworld(3), make_gridworld(4)
    np.testing.assert_array_equal(a.features, b.features)
    np.testing.assert_array_equal(a.room_probs, b.room_probs)
    assert a.start_state == b.start_state and a.goal_state == b.goal_state
    assert not np.array_equal(a.features, c.features)
    assert not np.array_equal(a.room_probs, c.room_probs)
    # A fixed world_seed keeps the room distributions and redraws only the cells.
    d, e = make_gridworld(3, world_seed=9), make_gridworld(4, world_seed=9)
    np.testing.assert_array_equal(d.room_probs, e.room_probs)
    assert not np.array_equal(d.features, e.features)


# --- controllers and the expert ------------------------------------------------------------


def test_flat_plan_is_the_value_iteration_optimum(world, w_true):
    r = world.features @ w_true
    path = flat_plan(world, w_true)
    validate_path(world.mdp, path)
    assert path[0] == world.start_state and path[-1] == world.goal_state
    vi = value_iteration(world.mdp, r)
    assert vi.converged
    assert path_return(world.mdp, path, r) == pytest.approx(vi.values[world.start_state], rel=1e-12)


@pytest.mark.parametrize("seed", [0, 5])
def test_hierarchical_plan_is_a_connected_path_through_the_planned_rooms(seed, w_true):
    world = make_gridworld(seed)
    plan = hierarchical_plan(world, w_true)
    validate_path(world.mdp, plan.path, name="hierarchical path")
    assert plan.path[0] == world.start_state and plan.path[-1] == world.goal_state
    np.testing.assert_array_equal(room_path_of(world.layout, plan.path), plan.room_path)
    # Consecutive rooms of the plan are neighbours in the room MDP.
    nb = world.layout.room_neighbours()
    for a, b in zip(plan.room_path[:-1], plan.room_path[1:]):
        assert b in nb[a]
    r = world.features @ w_true
    flat = flat_plan(world, w_true)
    assert path_return(world.mdp, plan.path, r) <= path_return(world.mdp, flat, r) + 1e-9


def test_hierarchical_plan_on_a_small_grid_with_custom_start_and_goal():
    world = make_gridworld(2, rooms_per_side=3, room_size=5, start=(9, 9), goal=(1, 17))
    w = true_weights(1)
    plan = hierarchical_plan(world, w)
    validate_path(world.mdp, plan.path)
    assert tuple(world.layout.state_cell[plan.path[0]]) == (9, 9)
    assert tuple(world.layout.state_cell[plan.path[-1]]) == (1, 17)
    r = world.features @ w
    assert path_return(world.mdp, plan.path, r) <= path_return(world.mdp, flat_plan(world, w), r) + 1e-9


def test_plans_with_positive_rewards_wander_within_the_horizon(world):
    """w > 0 makes every cell a reward: both controllers still reach the goal, by a longer
    path (at most HORIZON_FACTOR times the fewest steps per piece)."""
    from hal_envs.gridworld.hierarchy import HORIZON_FACTOR

    w = np.ones(N_FEATURES)
    shortest = flat_plan(world, -np.ones(N_FEATURES)).size - 1
    flat = flat_plan(world, w)
    validate_path(world.mdp, flat)
    assert flat[-1] == world.goal_state and shortest < flat.size - 1 <= HORIZON_FACTOR * world.layout.size * 2
    hier = hierarchical_plan(world, w)
    validate_path(world.mdp, hier.path)
    assert hier.path[0] == world.start_state and hier.path[-1] == world.goal_state
    assert hier.path.size - 1 > shortest


def test_expert_greedy_choice_maximises_the_true_reward_over_the_reachable_set(world, w_true):
    expert = Expert(world, w_true)
    r = world.features @ w_true
    rng = np.random.default_rng(0)
    advice = expert.greedy_advice(25, rng)
    assert len({a.state for a in advice}) == 25
    for a in advice + [expert.greedy(int(s)) for s in rng.choice(world.mdp.n_states, 25)]:
        reach = reachable_states(world.mdp, a.state)
        np.testing.assert_array_equal(a.reachable, np.unique(world.mdp.next_states[a.state]))
        np.testing.assert_array_equal(a.reachable, reach)
        assert a.chosen in reach
        assert r[a.chosen] == r[reach].max()
        assert a.chosen not in a.alternatives
        assert np.all(r[a.alternatives] <= r[a.chosen])
    np.testing.assert_array_equal(expert.room_path, room_path_of(world.layout, expert.trajectory))
    with pytest.raises(ValueError, match="n must lie in"):
        expert.greedy_advice(len(expert.trajectory), rng)


@pytest.mark.parametrize(
    "kwargs,match",
    [
        (dict(start=(0, 0)), "start .* is a wall cell"),
        (dict(goal=(11, 2)), "goal .* is a wall cell"),
        (dict(start=(200, 3)), "start .* is off the 111 x 111 grid"),
        (dict(goal=(-1, 3)), "goal .* is off the"),
        (dict(start=(5, 5), goal=(5, 5)), "start and goal must be different"),
        (dict(rooms_per_side=0), "rooms_per_side must be an integer >= 1"),
        (dict(room_size=4, door_width=5), "door_width"),
        (dict(n_features=0), "n_features"),
    ],
)
def test_bad_start_goal_and_layout_arguments_raise(kwargs, match):
    with pytest.raises(ValueError, match=match):
        make_gridworld(0, **kwargs)
