"""Edge footholds (issue 11 point 5): the controller moves a planned foothold off a terrain edge.

On the 1 cm height map a step between two levels is a 1 cm slope in MuJoCo's heightfield; a foot
sphere centred on it slides down. ``controller.refine_foothold`` moves such a foothold to the
nearest flat vertex within 2 cm at the planned height (``GaitParams.refine_edge_footholds``).
Known answers on a board with one block, a property over procedural boards, and the controller's
use of it.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hal_envs.quadruped import footstep as fs
from hal_envs.quadruped.littledog import controller as C
from hal_envs.quadruped.littledog.controller import Footstep, refine_foothold
from hal_envs.quadruped.robot import GaitParams
from hal_envs.quadruped.terrain import BASE_HEIGHT, compose, procedural_board, step

BLOCK = 0.06  # m above the base
X0, X1 = 0.80, 1.00  # the block's ends along x (m)
RES = 0.01


@pytest.fixture(scope="module")
def block_board():
    return compose("block-6cm", [step(X0, X1, BLOCK)])


def test_a_foothold_on_the_blocks_lip_moves_onto_its_flat_top(block_board):
    # The vertex at x = X0 - 1 cm is the last one at the base: its 3 x 3 window holds both levels
    # (an edge), and foot_ground there is the block's top, the height the planner gives it.
    x, y = X0 - RES, 0.05
    z = float(fs.foot_ground(block_board, np.array([x]), np.array([y]))[0])
    assert z == pytest.approx(BASE_HEIGHT + BLOCK)
    out = refine_foothold(block_board, Footstep(leg=0, x=x, y=y, z=z))
    # Nearest flat vertex on the top: X0 + 1 cm (the vertex at X0 still sees the base), 2 cm on.
    assert (out.x, out.y, out.z) == pytest.approx((X0 + RES, y, BASE_HEIGHT + BLOCK))


def test_a_foothold_planned_at_the_base_moves_back_and_one_at_no_nearby_height_stays(block_board):
    # Planned at the base level right under the step (a planner that took the lower cell's own
    # height): the nearest flat vertices at that height are 2 cm back, so it moves there.
    x, y = X0 - RES, 0.05
    out = refine_foothold(block_board, Footstep(leg=1, x=x, y=y, z=BASE_HEIGHT))
    assert (out.x, out.y, out.z) == pytest.approx((X0 - 2 * RES, y, BASE_HEIGHT))
    # A height no vertex nearby has (mid-slope): nothing to move to, the plan's foothold stays.
    mid = Footstep(leg=1, x=x, y=y, z=BASE_HEIGHT + BLOCK / 2)
    assert refine_foothold(block_board, mid) is mid


def test_flat_footholds_and_footholds_off_the_board_are_left_alone(block_board):
    flat = Footstep(leg=2, x=0.5, y=0.0, z=BASE_HEIGHT)
    assert refine_foothold(block_board, flat) is flat
    top = Footstep(leg=2, x=0.9, y=0.0, z=BASE_HEIGHT + BLOCK)
    assert refine_foothold(block_board, top) is top
    off = Footstep(leg=3, x=-1.0, y=0.0, z=0.0)
    assert refine_foothold(block_board, off) is off


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(3000, 3039), fx=st.floats(0.25, 2.3), fy=st.floats(-0.25, 0.25))
def test_a_refined_foothold_is_flat_near_and_at_the_planned_height(seed, fx, fy):
    board = procedural_board(seed, 1.0)
    z = float(fs.foot_ground(board, np.array([fx]), np.array([fy]))[0])
    planned = Footstep(leg=0, x=fx, y=fy, z=z)
    out = refine_foothold(board, planned)
    hi, spread = C._edge_maps(board)
    ix, iy = int(round(fx / RES)), int(round((fy + board.width / 2) / RES))
    if out is planned:
        # Left alone: flat already, or no flat vertex at that height within 2 cm.
        return
    dx, dy = (out.x - fx) / RES, (out.y - fy) / RES
    assert dx == pytest.approx(round(dx)) and dy == pytest.approx(round(dy))  # whole cells
    jx, jy = ix + round(dx), iy + round(dy)
    assert spread[ix, iy] > C.EDGE_SPREAD  # it was on an edge
    assert 0 < math.hypot(dx, dy) <= C.REFINE_CELLS + 1e-9
    assert spread[jx, jy] <= C.FLAT_SPREAD
    assert abs(out.z - z) <= C.REFINE_HEIGHT_TOLERANCE + 1e-12
    assert out.z == pytest.approx(float(fs.foot_ground(board, np.array([out.x]), np.array([out.y]))[0]))
    assert refine_foothold(board, out) is out  # a refined foothold is flat: refining it again keeps it
    # Nothing nearer was flat at that height (the nearest is taken).
    r2 = dx * dx + dy * dy
    for ox, oy in C._REFINE_OFFSETS:
        if ox * ox + oy * oy < r2 - 1e-9:
            kx, ky = ix + ox, iy + oy
            if 0 <= kx < spread.shape[0] and 0 <= ky < spread.shape[1]:
                assert not (spread[kx, ky] <= C.FLAT_SPREAD and abs(hi[kx, ky] - z) <= C.REFINE_HEIGHT_TOLERANCE)


def _controller_on_the_lip(board, params, lip):
    from hal_envs.quadruped.littledog.model import LittleDogSim

    sim = LittleDogSim(board)
    sim.reset()
    feet = sim.foot_positions()
    # Front-left foot to the vertex before the block's lip (planned on its top, as foot_ground
    # gives it), the other feet where they stand.
    x, y = lip - RES, float(feet[0, 1])
    z = float(fs.foot_ground(board, np.array([x]), np.array([y]))[0])
    return C.CrawlController(sim, [Footstep(leg=0, x=x, y=y, z=z)], params), (x, y, z)


def test_the_controller_aims_the_swing_at_the_refined_foothold():
    # The block's lip 7 cm ahead of the front-left foot's start, within its reach.
    from hal_envs.quadruped.littledog.model import LittleDogSim

    probe = LittleDogSim(compose("probe", []))
    probe.reset()
    fx = float(probe.foot_positions()[0, 0])
    lip = round(fx + 0.07, 2)  # on a vertex
    board = compose("block-ahead", [step(lip, lip + 0.2, BLOCK)])
    ctrl, (x, y, z) = _controller_on_the_lip(board, GaitParams(), lip)
    assert ctrl.events.refined_footholds == 1
    assert ctrl.target[:2] == pytest.approx([x + 2 * RES, y])  # 2 cm on, onto the flat top
    off, _ = _controller_on_the_lip(board, GaitParams(refine_edge_footholds=False), lip)
    assert off.events.refined_footholds == 0
    assert off.target[:2] == pytest.approx([x, y])
    # (The slow profile, the first release's gait, has it off: tests/test_gait.py's FIRST_RELEASE.)


def _worst_feasible_plan(board):
    """The expert's body path with, at each step, the feasible foothold the expert rates worst."""
    from hal_envs.quadruped import expert as E
    from hal_envs.quadruped.bodypath import body_path_model
    from hal_envs.quadruped.planner import footstep_problem

    problem = footstep_problem(board, body_path=body_path_model(board).path_xy(E.expert_body_path(board)))
    feet, steps = problem.initial_feet.copy(), []
    for k in range(problem.n_steps):
        cost, ok = E.expert_footstep_costs(problem, feet, k)
        a = int(np.argmax(np.where(ok, cost, -np.inf))) if ok.any() else E.HOME_CANDIDATE
        pos = problem.candidates(k).positions[a]
        steps.append((problem.leg(k), *pos))
        feet = fs.apply_footstep(feet, problem.leg(k), pos)
    return steps


def test_bad_footholds_still_decide_falls_with_the_refinement():
    """The refinement must not take the footstep level out of the experiment: the worst feasible
    footholds by the expert's cost still fall on development boards at the testing difficulty
    (measured: 1 of 20 crossed on 2000-2019 with the refinement and 1 without), where the expert's
    own plans cross 291 of 300 runs on 2000-2099 (benchmarks/_ceiling_variants.py)."""
    from hal_envs.quadruped.littledog.rollout import run_plan

    crossed = [run_plan(b, _worst_feasible_plan(b)).success for b in (procedural_board(s, 0.75) for s in range(2000, 2010))]
    assert sum(crossed) <= 3, crossed
