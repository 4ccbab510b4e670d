"""The advice studio's server: validation at the door, advice files the CLI reads, undo.

Known answers: a person who draws the synthetic expert's body path and clicks the expert's
footholds gives exactly the advice ``hal quadruped advice`` collects (same states, features,
alternatives and margins), and HAL learns the same weights from the studio's files as from
that advice. Every refused request leaves the advice and its files as they were.
"""

from __future__ import annotations

import io
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

# starlette and uvicorn come with the 'studio' extra, httpx2 (the TestClient's) with 'test';
# `make test` installs both, so a missing one fails here instead of skipping.
from starlette.testclient import TestClient  # noqa: E402

from hal_envs.gridworld import Expert, make_gridworld, true_weights  # noqa: E402
from hal_envs.quadruped import terrain  # noqa: E402
from hal_envs.quadruped.bodypath import body_path_model  # noqa: E402
from hal_envs.quadruped.expert import expert_body_path, footstep_corrections  # noqa: E402
from hal_envs.quadruped.planner import plan_crossing  # noqa: E402
from hal_envs.tabular import validate_path  # noqa: E402
from hal_learn import HAL, GreedyAdvice, PathDemo, load_greedy_advice  # noqa: E402
from hal_learn.experiments import quadruped as q  # noqa: E402
from hal_learn.studio import create_app  # noqa: E402
from hal_learn.studio._common import StudioError, png_bytes  # noqa: E402
from hal_learn.studio.terrain import snap_body_path  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def expert():
    """The synthetic expert's advice on the training board, as the experiments collect it."""
    board = terrain.training_board()
    states = expert_body_path(board)
    corr = footstep_corrections(board, None, q.N_CORRECTIONS, plan=plan_crossing(board))
    return {"states": states, "xy": body_path_model(board).path_xy(states), "corrections": corr, "data": q.collect_training_data()}


@pytest.fixture(scope="module")
def client(tmp_path_factory):
    """One studio (both domains) on a scratch advice folder; tests that need a clean slate undo."""
    app = create_app(tmp_path_factory.mktemp("advice"), warm=False)
    with TestClient(app) as c:
        yield c


def post(client, path, body=None, *, raw: str | None = None):
    if raw is not None:
        return client.post(path, content=raw, headers={"Content-Type": "application/json"})
    return client.post(path, json={} if body is None else body)


def terrain_state(client) -> dict:
    return client.get("/api/terrain").json()["state"]


def undo_all(client, domain: str) -> None:
    """Take back all advice (and, for the terrain, the learned weights): a clean slate."""
    while post(client, f"/api/{domain}/undo").status_code == 200:
        pass
    if domain == "terrain":
        assert post(client, "/api/terrain/reset").status_code == 200


# --- the door: malformed requests -----------------------------------------------------------------
@pytest.mark.parametrize(
    "raw, fragment",
    [
        ("{bad", "not valid JSON"),
        ("[1, 2]", "must be a JSON object"),
        ('{"points": NaN}', "NaN is not a JSON number"),
        ("{}", "missing field 'points'"),
        ('{"points": "across"}', "points must be a list of [x, y] pairs"),
        ('{"points": [[0.2, 0.0]]}', "at least 2 points"),
        ('{"points": [[0.2, 0.0], [0.3]]}', "points[1] must be an [x, y] pair"),
        ('{"points": [[0.2, 0.0], [true, 0.1]]}', "points[1][0] must be a finite number"),
        ('{"points": [[0.2, 0.0], [1e400, 0.1]]}', "points[1][0] must be a finite number"),
    ],
)
def test_malformed_body_path_requests_get_400_naming_the_problem(client, raw, fragment, tmp_path):
    before = terrain_state(client)
    r = post(client, "/api/terrain/body-path", raw=raw)
    assert r.status_code == 400
    assert fragment in r.json()["error"]
    after = terrain_state(client)
    assert after["advice"] == before["advice"] and after["files"] == before["files"]


def test_body_path_off_the_board_or_short_of_the_goal_is_refused_and_nothing_saved(client):
    undo_all(client, "terrain")
    s = terrain_state(client)
    r = post(client, "/api/terrain/body-path", {"points": [[0.2, 0.0], [1.0, 0.7]]})
    assert r.status_code == 400 and "off the board" in r.json()["error"] and "point 1" in r.json()["error"]
    r = post(client, "/api/terrain/body-path", {"points": [[0.2, 0.0], [1.2, 0.0]]})
    assert r.status_code == 400 and "must reach the goal line and run on half a gait cycle past it: x >= 2.50 m (the line is at 2.45 m)" in r.json()["error"]
    # Near the side edge a foot would stand off the board: no body position there.
    r = post(client, "/api/terrain/body-path", {"points": [[0.2, 0.0], [0.2, 0.49]]})
    assert r.status_code == 400 and "not a feasible body position" in r.json()["error"]
    assert not Path(s["files"]["body_demo"]).exists()
    assert terrain_state(client)["advice"]["body_path"] is None


def test_drawn_expert_body_path_is_the_expert_demonstration_on_disk(client, expert):
    undo_all(client, "terrain")
    r = post(client, "/api/terrain/body-path", {"points": expert["xy"].tolist()})
    assert r.status_code == 200, r.text
    st_ = r.json()["state"]
    demo = PathDemo.load(st_["files"]["body_demo"])
    want = expert["data"].body_demo
    np.testing.assert_array_equal(demo.path, want.path)
    assert demo.low_level_steps == want.low_level_steps
    np.testing.assert_array_equal(demo.mdp.features, want.mdp.features)
    assert st_["advice"]["body_path"]["n_actions"] == want.n_actions
    # A sparser stroke (every third point) snaps to a path as valid, from start to goal.
    r = post(client, "/api/terrain/body-path", {"points": expert["xy"][::3].tolist()})
    demo2 = PathDemo.load(r.json()["state"]["files"]["body_demo"])
    assert demo2.path[0] == want.mdp.start_state and want.mdp.terminal[demo2.path[-1]]
    undo_all(client, "terrain")


@settings(max_examples=15, deadline=None)
@given(ys=st.lists(st.floats(-0.3, 0.3), min_size=2, max_size=8), stride=st.integers(1, 12))
def test_snapped_stroke_is_a_connected_loop_free_path_from_start_to_first_goal_cell(ys, stride):
    model = body_path_model(terrain.testing_board())
    xs = np.linspace(0.2, 2.55, len(ys))
    dense = np.linspace(0, 1, 60 * len(ys))
    dense_xy = np.column_stack([np.interp(dense, np.linspace(0, 1, len(ys)), xs), np.interp(dense, np.linspace(0, 1, len(ys)), ys)])
    stroke = np.vstack([dense_xy[::stride], dense_xy[-1:]])
    try:
        path = snap_body_path(model, stroke)
    except StudioError as exc:  # a stroke over an obstacle: refused with a reason, never half-made
        assert "not a feasible body position" in str(exc) or "cannot go from" in str(exc)
        return
    validate_path(model.mdp, path)
    assert path[0] == model.mdp.start_state
    assert len(set(path.tolist())) == len(path)
    term = model.mdp.terminal[path]
    assert term[-1] and not term[:-1].any()


def test_correction_requests_are_validated_and_leave_the_file_alone(client):
    undo_all(client, "terrain")
    s = terrain_state(client)
    pid, fs = s["plan_id"], s["plan"]["footsteps"]
    cands = post(client, "/api/terrain/candidates", {"plan_id": pid, "step": 10}).json()["result"]
    feas = [c for c in cands["candidates"] if c["feasible"] and c["index"] != cands["planned"]]
    infeas = [c for c in cands["candidates"] if not c["feasible"]]
    cases = [
        ({"plan_id": pid + 7, "step": 10, "foothold": [feas[0]["x"], feas[0]["y"]]}, "the plan changed"),
        ({"plan_id": pid, "step": len(fs), "foothold": [1.0, 0.0]}, f"step must lie in 0..{len(fs) - 1}"),
        ({"plan_id": pid, "step": 2.5, "foothold": [1.0, 0.0]}, "step must be an integer"),
        ({"plan_id": pid, "step": 10}, "missing field 'foothold'"),
        ({"plan_id": pid, "step": 10, "foothold": [3.1, 0.0]}, "is off the board"),
        ({"plan_id": pid, "step": 10, "foothold": [feas[0]["x"] + 0.3, feas[0]["y"]]}, "is not a candidate of step 10"),
        ({"plan_id": pid, "step": 10, "foothold": [fs[10]["x"], fs[10]["y"]]}, "already takes at step 10"),
    ]
    if infeas:
        cases.append(({"plan_id": pid, "step": 10, "foothold": [infeas[0]["x"], infeas[0]["y"]]}, "is infeasible at step 10"))
    for body, fragment in cases:
        r = post(client, "/api/terrain/correction", body)
        assert r.status_code == 400 and fragment in r.json()["error"], (body, r.text)
    assert not Path(s["files"]["corrections"]).exists()
    assert terrain_state(client)["advice"]["n_corrections"] == 0


def test_clicking_the_experts_footholds_gives_the_experts_corrections(client, expert):
    """The studio builds GreedyAdvice as collect_training_data does (same margin rule)."""
    undo_all(client, "terrain")
    s = terrain_state(client)
    for c in expert["corrections"]:
        r = post(client, "/api/terrain/correction", {"plan_id": s["plan_id"], "step": int(c.step), "foothold": c.expert_position[:2].tolist()})
        assert r.status_code == 200, r.text
    saved = load_greedy_advice(Path(s["files"]["corrections"]))
    want = expert["data"].corrections
    assert len(saved) == len(want) == q.N_CORRECTIONS
    for a, b in zip(saved, want):
        assert (a.state, a.chosen_state, a.alternative_states) == (b.state, b.chosen_state, b.alternative_states)
        np.testing.assert_allclose(a.chosen, b.chosen)
        np.testing.assert_allclose(a.alternatives, b.alternatives)
        np.testing.assert_allclose(a.margins, b.margins)
    # A second click at the same step replaces the first (a change of mind), undo restores it.
    c0 = expert["corrections"][0]
    other = [p for i, p in zip(c0.alternative_indices, c0.alternative_positions) if i != c0.planner_index][0]
    r = post(client, "/api/terrain/correction", {"plan_id": s["plan_id"], "step": int(c0.step), "foothold": other[:2].tolist()})
    assert r.status_code == 200 and r.json()["state"]["advice"]["n_corrections"] == q.N_CORRECTIONS
    assert load_greedy_advice(Path(s["files"]["corrections"]))[0].chosen_state != c0.expert_index
    post(client, "/api/terrain/undo")
    assert load_greedy_advice(Path(s["files"]["corrections"]))[0].chosen_state == c0.expert_index
    undo_all(client, "terrain")
    assert not Path(s["files"]["corrections"]).exists()


def test_learn_on_studio_advice_matches_hal_on_the_cli_files_and_undo_unwinds(client, expert):
    undo_all(client, "terrain")
    r = post(client, "/api/terrain/learn")
    assert r.status_code == 400 and "no advice yet" in r.json()["error"]
    s = terrain_state(client)
    post(client, "/api/terrain/body-path", {"points": expert["xy"].tolist()})
    for c in expert["corrections"]:
        post(client, "/api/terrain/correction", {"plan_id": s["plan_id"], "step": int(c.step), "foothold": c.expert_position[:2].tolist()})
    before = terrain_state(client)["plan"]["footsteps"]
    r = post(client, "/api/terrain/learn")
    assert r.status_code == 200, r.text
    st_ = r.json()["state"]
    assert st_["fit"]["mode"] == "both" and st_["plan_id"] > s["plan_id"]
    assert st_["plan"]["footsteps"] != before
    files = st_["files"]
    data = q.load_training_data(files["body_demo"], files["corrections"])
    w_cli, _ = q.learn_condition("hal", data)
    w_expert, _ = q.learn_condition("hal", expert["data"])
    learned = json.loads((Path(files["body_demo"]).parent / "studio-learned-reward.json").read_text())["w"]
    np.testing.assert_allclose(learned, w_cli, atol=1e-9)
    np.testing.assert_allclose(w_cli, w_expert, atol=1e-9)
    # The plan on the page is the planner's plan for those weights.
    plan = plan_crossing(terrain.training_board(), np.asarray(learned))
    np.testing.assert_allclose([[f["x"], f["y"]] for f in st_["plan"]["footsteps"]], plan.footstep_plan.footholds[:, :2], atol=1e-4)
    labels = []
    while True:
        r = post(client, "/api/terrain/undo")
        if r.status_code != 200:
            assert "nothing to undo" in r.json()["error"]
            break
        labels.append(r.json()["message"])
    assert len(labels) == q.N_CORRECTIONS + 1 and "body path" in labels[-1]
    assert not Path(files["body_demo"]).exists() and not Path(files["corrections"]).exists()


def test_a_failed_write_keeps_the_old_advice_in_memory_and_on_disk(client, expert, monkeypatch):
    undo_all(client, "terrain")
    s = terrain_state(client)
    c0, c1 = expert["corrections"][:2]
    post(client, "/api/terrain/correction", {"plan_id": s["plan_id"], "step": int(c0.step), "foothold": c0.expert_position[:2].tolist()})
    path = Path(s["files"]["corrections"])
    old = path.read_bytes()
    import hal_learn.studio.terrain as studio_terrain

    def disk_full(*a, **k):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(studio_terrain, "save_greedy_advice", disk_full)
    r = post(client, "/api/terrain/correction", {"plan_id": s["plan_id"], "step": int(c1.step), "foothold": c1.expert_position[:2].tolist()})
    assert r.status_code == 500 and "No space left" in r.json()["error"]
    assert path.read_bytes() == old
    assert terrain_state(client)["advice"]["n_corrections"] == 1
    monkeypatch.undo()
    undo_all(client, "terrain")


def test_a_new_session_resumes_from_the_advice_files(tmp_path, expert):
    with TestClient(create_app(tmp_path, warm=False)) as c:
        s = terrain_state(c)
        post(c, "/api/terrain/body-path", {"points": expert["xy"].tolist()})
        c0 = expert["corrections"][0]
        post(c, "/api/terrain/correction", {"plan_id": s["plan_id"], "step": int(c0.step), "foothold": c0.expert_position[:2].tolist()})
    with TestClient(create_app(tmp_path, warm=False)) as c:
        adv = terrain_state(c)["advice"]
        assert adv["n_corrections"] == 1 and adv["corrections"] == [{"loaded": True}]
        assert adv["body_path"]["n_actions"] == expert["data"].body_demo.n_actions and adv["body_path"]["xy"] is not None
        assert post(c, "/api/terrain/learn").status_code == 200


def test_board_choice_is_validated(client):
    r = post(client, "/api/terrain/board", {"board": "moon"})
    assert r.status_code == 400 and "board must be" in r.json()["error"]
    r = post(client, "/api/terrain/board", {"board": 3})
    assert r.status_code == 400
    r = client.get("/api/terrain/heightmap.png?board=procedural-x")
    assert r.status_code == 400
    r = client.get("/api/terrain/heightmap.png")
    assert r.status_code == 200 and r.content.startswith(b"\x89PNG")


# --- gridworld ----------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def grid_expert():
    return Expert(make_gridworld(0), true_weights(0))


def test_room_path_and_greedy_requests_are_validated(client, grid_expert):
    undo_all(client, "gridworld")
    rooms = grid_expert.optimal_room_path.tolist()
    cases = [
        ("/api/gridworld/room-path", {"rooms": "all"}, "rooms must be a non-empty list"),
        ("/api/gridworld/room-path", {"rooms": rooms[1:]}, "must begin in the start room 0"),
        ("/api/gridworld/room-path", {"rooms": rooms[:-1]}, "must end in the goal room 99"),
        ("/api/gridworld/room-path", {"rooms": [0, 22, 99]}, "room 22 is not next to room 0"),
        ("/api/gridworld/room-path", {"rooms": [0, 100]}, "rooms[1] must lie in 0..99"),
        ("/api/gridworld/greedy", {"state": [1, 1], "chosen": [3, 3]}, "cell (3, 3) is not reachable from cell (1, 1)"),
        ("/api/gridworld/greedy", {"state": [0, 0], "chosen": [1, 0]}, "is a wall cell"),
        ("/api/gridworld/greedy", {"state": [5, 5], "chosen": [5, 5]}, "cell (5, 5) is not reachable from cell (5, 5)"),
        ("/api/gridworld/greedy", {"state": [1, 1], "chosen": [500, 1]}, "off the 111 x 111 grid"),
        ("/api/gridworld/greedy", {"state": [1, 1]}, "missing field 'chosen'"),
        ("/api/gridworld/greedy", {"state": [109, 109], "chosen": [108, 109]}, "goal cell"),
        ("/api/gridworld/learn", {}, "no advice yet"),
        ("/api/gridworld/world", {"seed": -1}, "seed must lie in 0.."),
    ]
    for path, body, fragment in cases:
        r = post(client, path, body)
        assert r.status_code == 400 and fragment in r.json()["error"], (path, body, r.text)
    s = client.get("/api/gridworld").json()["state"]
    assert not Path(s["files"]["room_path"]).exists() and not Path(s["files"]["greedy"]).exists()


def test_gridworld_advice_files_and_learned_suboptimality(client, grid_expert):
    undo_all(client, "gridworld")
    ex = grid_expert
    lay = ex.world.layout
    r = post(client, "/api/gridworld/room-path", {"rooms": ex.optimal_room_path.tolist()})
    assert r.status_code == 200, r.text
    rng = np.random.default_rng(0)
    picks = ex.greedy_advice(ex.optimal_room_path.size - 1, rng)
    for g in picks:
        r = post(client, "/api/gridworld/greedy", {"state": lay.state_cell[g.state].tolist(), "chosen": lay.state_cell[g.chosen].tolist()})
        assert r.status_code == 200, r.text
    files = r.json()["state"]["files"]
    demo = PathDemo.load(files["room_path"])
    np.testing.assert_array_equal(demo.path, ex.optimal_room_path)
    saved = load_greedy_advice(files["greedy"])
    want = [GreedyAdvice.from_mdp(ex.world.mdp, g.state, g.chosen) for g in picks]
    for a, b in zip(saved, want):
        np.testing.assert_array_equal(a.chosen, b.chosen)
        np.testing.assert_array_equal(a.alternatives, b.alternatives)
    r = post(client, "/api/gridworld/learn")
    assert r.status_code == 200, r.text
    fit = r.json()["state"]["fit"]
    # The same fit and metric, done by hand.
    from hal_envs.gridworld import hierarchical_plan
    from hal_envs.tabular import path_return

    w = HAL(mode="both").fit([demo], saved).w
    v_star = path_return(ex.world.mdp, ex.trajectory, ex.reward)
    sub = (v_star - path_return(ex.world.mdp, hierarchical_plan(ex.world, w).path, ex.reward)) / abs(v_star)
    assert fit["suboptimality"]["this_world"] == pytest.approx(sub, abs=1e-4)
    # Advice helps: below w = 0 (fewest steps) on this world and on the held-out worlds.
    assert fit["suboptimality"]["this_world"] < fit["suboptimality_before"]["this_world"]
    assert fit["suboptimality"]["heldout_mean"] < fit["suboptimality_before"]["heldout_mean"]
    undo_all(client, "gridworld")
    assert not Path(files["room_path"]).exists() and not Path(files["greedy"]).exists()


def test_gridworld_heatmaps(client):
    for kind in ("true", "learned", "f0", "f39"):
        r = client.get(f"/api/gridworld/heatmap.png?map={kind}")
        assert r.status_code == 200 and r.content.startswith(b"\x89PNG")
    r = client.get("/api/gridworld/heatmap.png?map=f40")
    assert r.status_code == 400 and "f0..f39" in r.json()["error"]


# --- pieces -------------------------------------------------------------------------------------
def test_png_encoder_round_trips():
    import matplotlib.image as mpimg

    rgb = np.random.default_rng(0).integers(0, 256, size=(7, 11, 3), dtype=np.uint8)
    back = mpimg.imread(io.BytesIO(png_bytes(rgb)), format="png")
    np.testing.assert_array_equal(np.rint(back[..., :3] * 255).astype(np.uint8), rgb)


def test_importing_hal_learn_does_not_import_the_studio_or_the_web_framework():
    code = "import sys, hal_learn, hal_learn.cli; print(any(m.startswith(('hal_learn.studio', 'starlette', 'uvicorn')) for m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_hal_studio_refuses_a_port_in_use():
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        out = subprocess.run([sys.executable, "-m", "hal_learn.cli", "studio", "--port", str(port)], cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert out.returncode != 0 and f"cannot listen on 127.0.0.1:{port}" in out.stderr


@pytest.mark.slow
def test_hal_quadruped_table1_runs_on_the_advice_a_person_gave(tmp_path, expert):
    """The CLI, as the README says to run it, on the files the studio wrote (10 MuJoCo crossings)."""
    with TestClient(create_app(tmp_path / "advice", warm=False)) as c:
        s = terrain_state(c)
        post(c, "/api/terrain/body-path", {"points": expert["xy"].tolist()})
        for k in expert["corrections"][:5]:
            assert post(c, "/api/terrain/correction", {"plan_id": s["plan_id"], "step": int(k.step), "foothold": k.expert_position[:2].tolist()}).status_code == 200
        files = terrain_state(c)["files"]
    cmd = [sys.executable, "-m", "hal_learn.cli", "quadruped", "table1", "--body-demo", files["body_demo"], "--footstep-advice", files["corrections"],
           "--heldout", "0", "--heldout-hard", "0", "--workers", "2", "--out", str(tmp_path / "out"), "--no-progress"]
    out = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=1800)
    assert out.returncode == 0, out.stderr[-2000:]
    doc = json.loads((tmp_path / "out" / "littledog-table1.json").read_text())
    w_hal, _ = q.learn_condition("hal", q.load_training_data(files["body_demo"], files["corrections"]))
    np.testing.assert_allclose(doc["weights"]["hal"], w_hal, atol=1e-8)
    assert set(doc["per_board"]) == {"training", "testing"}


@pytest.mark.slow
def test_walk_runs_the_plan_in_mujoco_as_the_table1_harness_does(tmp_path):
    from hal_envs.quadruped.features import DEFAULT_WEIGHTS

    with TestClient(create_app(tmp_path, warm=False)) as c:
        r = post(c, "/api/terrain/walk")
        assert r.status_code == 200, r.text
        res = r.json()["result"]
    walk = res["walk"]
    ref = q.crossing_job(condition="none", board="training", w=list(DEFAULT_WEIGHTS))
    assert walk["success"] == ref["success"] and walk["footsteps_done"] == ref["footsteps_done"]
    assert walk["footsteps_planned"] == ref["footsteps_planned"]
    if not walk["note"]:  # frames where an offscreen GL context exists (MUJOCO_GL=egl)
        assert res["strip"].startswith("data:image/png;base64,")
