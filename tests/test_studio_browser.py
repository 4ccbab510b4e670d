"""The advice studio in a real browser: Debian's headless Chromium driven by Playwright against
``hal studio --port 0`` (a real uvicorn server on a free localhost port).

A person's session, gesture by gesture: draw a body path, correct footholds in the close-up,
make a bad request and see its error on the page, press Learn (the busy state shows, the plan on
the page changes), and find the advice in the files ``hal quadruped table1`` reads; then the
gridworld: a room path, greedy cells, an unreachable cell refused, Learn and its suboptimality.
Each test ends with a screenshot (to pytest's tmp folder, or to ``$HAL_STUDIO_SCREENSHOTS``);
the committed ones come from the same driver (``make studio-screenshots``).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

import _studio_browser as drv
from hal_learn import PathDemo, load_greedy_advice

REASON = drv.browser_missing_reason()
pytestmark = pytest.mark.skipif(REASON is not None, reason=f"no browser for the studio tests: {REASON}")


@pytest.fixture(scope="module")
def studio(tmp_path_factory):
    advice = tmp_path_factory.mktemp("studio-advice")
    server = drv.Server(advice)
    browser = drv.Browser()
    try:
        yield drv.StudioPage(browser.page, server.url), advice
    finally:
        browser.close()
        server.close()


def _shot(page, tmp_path: Path, name: str) -> None:
    out = Path(os.environ.get("HAL_STUDIO_SCREENSHOTS", tmp_path))
    out.mkdir(parents=True, exist_ok=True)
    page.screenshot(path=str(out / name), full_page=True)
    assert (out / name).stat().st_size > 10_000


def test_terrain_body_path_corrections_learn_and_files(studio, tmp_path):
    from playwright.sync_api import expect

    sp, advice = studio
    sp.open("terrain")
    page = sp.page
    first = sp.state("terrain")
    canvas_before = page.evaluate("document.getElementById('t-canvas').toDataURL()")

    # A stroke that stops short of the goal line: refused, the reason on the page, nothing saved.
    sp.draw_body_path([(0.2, 0.0), (0.6, 0.05), (1.0, 0.0)])
    assert "must reach the goal line" in (sp.error() or "")
    assert not (advice / "training-body-path.npz").exists()

    # High-level advice: the synthetic expert's body path, drawn as one stroke.
    xy = drv.expert_body_xy()
    sp.draw_body_path(xy)
    assert sp.error() is None
    demo = PathDemo.load(advice / "training-body-path.npz")
    expect(page.locator("#t-body-summary")).to_contain_text(f"{demo.n_actions} moves")
    model_xy = np.asarray(sp.state("terrain")["advice"]["body_path"]["xy"])
    np.testing.assert_allclose(model_xy, np.asarray(xy), atol=1e-4)

    # Low-level advice: two corrections, clicked in the close-up; a click off the candidate
    # grid's points is refused with the server's message.
    corr = drv.expert_corrections(2)
    sel = sp.pick_footstep(corr[0][0])
    assert any(c["feasible"] for c in sel["candidates"])
    xs = sorted({c["x"] for c in sel["candidates"]})
    sp.click_foothold(xs[0] + 0.01, sel["candidates"][0]["y"] + 0.01)
    assert "is not a candidate of step" in (sp.error() or "")
    for step, x, y in corr:
        sp.correct(step, x, y)
        assert sp.error() is None
    expect(page.locator("#t-n-corrections")).to_have_text("2")
    saved = load_greedy_advice(advice / "training-footstep-corrections.json")
    assert [a.state for a in saved] == [c[0] for c in corr]

    # Learn: the busy state shows while HAL fits and the planner replans, then the plan changes.
    page.click("#t-learn")
    expect(page.locator("#busy")).to_be_visible()
    expect(page.locator("#t-learn")).to_be_disabled()
    sp.idle()
    expect(page.locator("#busy")).to_be_hidden()
    after = sp.state("terrain")
    assert after["plan_id"] > first["plan_id"] and after["fit"]["mode"] == "both"
    assert after["plan"]["footsteps"] != first["plan"]["footsteps"]
    assert page.evaluate("document.getElementById('t-canvas').toDataURL()") != canvas_before
    expect(page.locator("#t-fit")).to_contain_text("QP iterations")
    expect(page.locator("#t-plan-summary")).to_contain_text("HAL (both) on 1 body path(s) and 2 correction(s)")
    assert (advice / "studio-learned-reward.json").exists()

    # Undo takes the last correction back, on the page and on disk.
    sp.press("t-undo")
    expect(page.locator("#t-n-corrections")).to_have_text("1")
    assert len(load_greedy_advice(advice / "training-footstep-corrections.json")) == 1
    sp.pick_footstep(0)
    _shot(page, tmp_path, "studio-terrain.png")


def test_gridworld_room_path_greedy_cells_and_learn(studio, tmp_path):
    from playwright.sync_api import expect

    from hal_envs.gridworld import Expert, make_gridworld, true_weights

    sp, advice = studio
    sp.open("gridworld")
    page = sp.page
    ex = Expert(make_gridworld(0), true_weights(0))
    lay = ex.world.layout
    sp.draw_rooms(ex.optimal_room_path.tolist())
    assert sp.error() is None
    np.testing.assert_array_equal(PathDemo.load(advice / "gridworld-room-path.npz").path, ex.optimal_room_path)
    expect(page.locator("#g-room-summary")).to_contain_text(f"{ex.optimal_room_path.size} rooms")

    # A cell two steps away is not reachable: the server says so, on the page.
    sp.greedy([1, 1], [3, 1])
    assert "is not reachable from cell (1, 1)" in (sp.error() or "")
    # (A choice to stay put, bumping a wall, needs no click: the page deselects on a second click.)
    picks = [g for g in (ex.greedy(int(s)) for s in ex.trajectory[3:200:30]) if g.chosen != g.state][:5]
    for g in picks:
        sp.greedy(lay.state_cell[g.state].tolist(), lay.state_cell[g.chosen].tolist())
        assert sp.error() is None
    expect(page.locator("#g-n-greedy")).to_have_text(str(len(picks)))
    saved = load_greedy_advice(advice / "gridworld-greedy-advice.json")
    assert [a.chosen_state for a in saved] == [g.chosen for g in picks]

    plan_before = sp.state("gridworld")["plan"]["path"]
    sp.press("g-learn")
    expect(page.locator("#g-subopt")).to_contain_text("Suboptimality under the true reward")
    st = sp.state("gridworld")
    assert st["plan"]["path"] != plan_before
    assert st["fit"]["suboptimality"]["this_world"] < st["fit"]["suboptimality_before"]["this_world"]
    _shot(page, tmp_path, "studio-gridworld.png")
