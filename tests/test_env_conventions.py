"""One set of conventions for every ``hal/`` env (STYLE 14, issue 15), checked from the docs.

- each env's ``## Information`` section lists exactly the keys its ``info`` holds, and
  ``reset`` and ``step`` return the same keys (including steps that end the episode in every
  way the env can end it);
- each env's ``## Arguments`` table lists every constructor argument with its real default;
- ``render()`` without a render mode warns and returns None everywhere;
- ``render_fps`` follows the env's time step; the gridworld's agent marker can be seen;
- Footstep's reward for ending a crossing early never beats finishing it.
"""

from __future__ import annotations

import ast
import inspect
import os
import re
import subprocess
import sys
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import hal_envs
from hal_envs.gridworld import render as grid_render

SMALL = dict(rooms_per_side=3, room_size=5)
# Cheap constructor arguments per id (the tests only need short episodes).
MAKE_KWARGS = {
    "hal/MultiRoomGrid-v0": SMALL,
    "hal/RoomGrid-v0": SMALL,
    "hal/Footstep-v0": {"board": "training"},
    "hal/BodyPath-v0": {"board": "flat"},
    "hal/LittleDogCrossing-v0": {"board": "flat"},
    "hal/LittleDogJoints-v0": {"board": "flat"},
}

_INFO_KEY = re.compile(r"^\s*[-*]\s+`{1,2}(\w+)`{1,2}\s*:")
_ARG_ROW = re.compile(r"^\s*\|\s*`(\w+)`\s*\|[^|]*\|\s*`(.*?)`\s*\|")


def _section(doc: str, heading: str) -> str:
    m = re.search(rf"^\s*## {re.escape(heading)}\s*$(.*?)(?=^\s*## |\Z)", doc, flags=re.M | re.S)
    assert m, f"no '## {heading}' section"
    return m.group(1)


def documented_info_keys(cls) -> set[str]:
    """The keys listed in the class docstring's ``## Information`` section."""
    return {m.group(1) for line in _section(cls.__doc__, "Information").splitlines() if (m := _INFO_KEY.match(line))}


def documented_arguments(cls) -> dict[str, str]:
    """Parameter name -> default text from the ``## Arguments`` table."""
    return {m.group(1): m.group(2) for line in _section(cls.__doc__, "Arguments").splitlines() if (m := _ARG_ROW.match(line))}


def _env_class(env_id):
    return gym.spec(env_id).entry_point.split(":")[1], gym.make(env_id, **MAKE_KWARGS[env_id]).unwrapped.__class__


def test_every_env_is_covered():
    assert sorted(MAKE_KWARGS) == sorted(hal_envs.ENV_IDS)


def _episodes(env_id):
    """(reset info, [step infos]) of short episodes that end in the ways the env can end."""
    env = gym.make(env_id, **MAKE_KWARGS[env_id])
    base = env.unwrapped
    out = []
    rng = np.random.default_rng(0)
    plans = {"random": 12}
    if env_id == "hal/Footstep-v0":
        plans = {"feasible": 6, "masked": 1}
    for how, n in plans.items():
        obs, info = env.reset(seed=0)
        steps = []
        for t in range(n):
            if env_id == "hal/Footstep-v0":
                mask = info["action_mask"]
                pick = np.flatnonzero(mask == (0 if how == "masked" else 1))
                a = int(pick[0]) if how == "masked" else int(rng.choice(pick))
            elif env_id == "hal/LittleDogCrossing-v0":
                a = 24
            else:
                a = env.action_space.sample()
            obs, r, term, trunc, info = env.step(a)
            steps.append(info)
            if term or trunc:
                break
        out.append((env.reset(seed=1)[1] if not out else None, steps))
    # an episode run to its end (the goal) where that is cheap
    if env_id in ("hal/MultiRoomGrid-v0", "hal/RoomGrid-v0", "hal/BodyPath-v0"):
        from hal_envs.tabular import shortest_path

        env.reset(seed=0)
        policy = shortest_path(base.mdp, -np.ones(base.mdp.n_states)).policy
        steps, term = [], False
        while not term and len(steps) < 500:
            *_, term, _, info = env.step(int(policy[base.state]))
            steps.append(info)
        assert term
        out.append((None, steps))
    env.close()
    return out


@pytest.mark.parametrize("env_id", sorted(MAKE_KWARGS))
def test_documented_info_keys_equal_the_keys_at_reset_and_at_every_step(env_id):
    name, cls = _env_class(env_id)
    documented = documented_info_keys(cls)
    assert documented, f"{name}: empty ## Information section"
    env = gym.make(env_id, **MAKE_KWARGS[env_id])
    _, info = env.reset(seed=0)
    assert set(info) == documented, f"{name} reset: undocumented {set(info) - documented}, missing {documented - set(info)}"
    for reset_info, steps in _episodes(env_id):
        if reset_info is not None:
            assert set(reset_info) == documented
        for k, step_info in enumerate(steps):
            assert set(step_info) == documented, (
                f"{name} step {k}: undocumented {set(step_info) - documented}, missing {documented - set(step_info)}")


def test_footstep_ends_in_every_way_with_the_same_keys():
    env = gym.make("hal/Footstep-v0", board="training")
    keys = documented_info_keys(env.unwrapped.__class__)
    _, info = env.reset(seed=0)
    bad = int(np.flatnonzero(info["action_mask"] == 0)[0])
    *_, term, _, masked = env.step(bad)
    assert term and masked["infeasible_action"] and masked["features"] is None and set(masked) == keys
    # walk the planner's crossing to the end of the path
    from hal_envs.quadruped import plan_footsteps

    env.reset(seed=0)
    actions = plan_footsteps(env.unwrapped.problem, env.unwrapped.weights).actions
    for a in actions:
        *_, term, trunc, info = env.step(int(a))
        assert set(info) == keys
        if term or trunc:
            break
    assert term and not info["stuck"] and not info["infeasible_action"] and info["leg"] == -1
    assert info["candidate_positions"] is None and info["action_mask"].sum() == 0


@pytest.mark.parametrize("env_id", sorted(MAKE_KWARGS))
def test_arguments_table_lists_every_constructor_argument_with_its_default(env_id):
    name, cls = _env_class(env_id)
    table = documented_arguments(cls)
    params = {p.name: p.default for p in inspect.signature(cls.__init__).parameters.values() if p.name != "self"}
    assert set(table) == set(params), f"{name}: table lacks {set(params) - set(table)}, has extra {set(table) - set(params)}"
    for arg, default in params.items():
        text = table[arg]
        try:
            value = ast.literal_eval(text)
        except (ValueError, SyntaxError):  # e.g. GaitParams(): the type's name and a call
            assert text == f"{type(default).__name__}()" and default == type(default)(), f"{name}.{arg}: {text}"
            continue
        assert value == default and type(value) in (type(default), int, float), f"{name}.{arg}: table {text}, code {default!r}"


@pytest.mark.parametrize("env_id", sorted(MAKE_KWARGS))
def test_render_without_a_render_mode_warns_and_returns_none(env_id):
    env = gym.make(env_id, **MAKE_KWARGS[env_id]).unwrapped
    env.reset(seed=0)
    with pytest.warns(UserWarning, match="render_mode"):
        assert env.render() is None


@pytest.mark.parametrize("frame_skip", [5, 10, 1])
def test_joints_render_fps_is_one_over_dt(frame_skip):
    env = gym.make("hal/LittleDogJoints-v0", frame_skip=frame_skip)
    dt = env.unwrapped.dt
    assert dt == pytest.approx(frame_skip * 0.004)
    assert env.metadata["render_fps"] == pytest.approx(1.0 / dt)
    env.reset(seed=0)
    t0 = env.unwrapped.sim.time
    env.step(env.unwrapped.stance_action())
    assert env.unwrapped.sim.time - t0 == pytest.approx(dt)


def test_crossing_render_fps_is_the_gaits_footstep_rate():
    from hal_envs.quadruped.littledog.envs import nominal_footstep_time

    env = gym.make("hal/LittleDogCrossing-v0", board="flat", render_mode="rgb_array")
    fps = env.metadata["render_fps"]
    assert fps == pytest.approx(1.0 / nominal_footstep_time(env.unwrapped.gait))
    _, info = env.reset(seed=0)
    times = [info["sim_time"]]
    for _ in range(8):
        times.append(env.step(24)[4]["sim_time"])
    # the env's own footsteps on the flat board take the measured time on average
    assert np.mean(np.diff(times)) == pytest.approx(1.0 / fps, rel=0.1)


def test_gridworld_agent_marker_is_readable_on_the_paper_grid():
    env = gym.make("hal/MultiRoomGrid-v0", render_mode="rgb_array", start=(50, 50))  # a room in the middle
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape[:2] == (444, 444)  # 4 px per cell
    agent = np.all(frame == grid_render.AGENT_RGB, axis=-1)
    ys, xs = np.nonzero(agent)
    r, c = env.unwrapped.world.layout.state_cell[env.unwrapped.state]
    # a disc of radius >= 8 px (the old marker was a 4 px square), around the agent's cell
    assert agent.sum() >= np.pi * 8**2 * 0.9
    assert ys.min() <= r * 4 <= ys.max() and xs.min() <= c * 4 <= xs.max()
    # and a white ring around it, so it stands out of any heat-map colour
    ring = np.all(frame == grid_render.START_RGB, axis=-1)
    assert ring[max(ys.min() - 2, 0) : ys.max() + 3, max(xs.min() - 2, 0) : xs.max() + 3].sum() >= 2 * np.pi * 9


def test_gridworld_marker_stays_in_a_cell_on_large_cells():
    env = gym.make("hal/MultiRoomGrid-v0", render_mode="rgb_array", cell_px=40, **SMALL)
    env.reset(seed=0)
    frame = env.render()
    r, c = env.unwrapped.world.layout.state_cell[env.unwrapped.state]
    ys, xs = np.nonzero(np.all(frame == grid_render.AGENT_RGB, axis=-1))
    assert ys.min() >= r * 40 and ys.max() < (r + 1) * 40 and xs.min() >= c * 40 and xs.max() < (c + 1) * 40


# --- Footstep: finishing beats quitting -------------------------------------------------------


def test_footstep_quitting_never_beats_finishing_along_the_planners_crossing():
    """At every footstep k of the default planner's crossing, quitting (a masked candidate)
    pays less than the rest of the crossing does; with the old flat -10 it paid more."""
    from hal_envs.quadruped import plan_footsteps

    env = gym.make("hal/Footstep-v0", board="testing")
    base = env.unwrapped
    env.reset(seed=0)
    actions = [int(a) for a in plan_footsteps(base.problem, base.weights).actions]
    rewards = []
    for a in actions:
        _, r, term, trunc, info = env.step(a)
        rewards.append(r)
        if term or trunc:
            break
    assert not info["stuck"] and len(rewards) == base.problem.n_steps
    rest = np.cumsum(rewards[::-1])[::-1]  # return still to come from footstep k
    quit_now = np.array([base.quit_reward(k) for k in range(len(rewards))])
    assert np.all(quit_now < rest)
    assert rest[0] < -100 < -10  # the old flat penalty made quitting at once the optimum
    # and what the env pays when a masked candidate is chosen at footstep k is that reward
    env.reset(seed=0)
    for a in actions[:7]:
        env.step(a)
    bad = int(np.flatnonzero(base._mask == 0)[0])
    _, r, term, _, info = env.step(bad)
    assert term and r == base.quit_reward(7) == info["reward_infeasible"] == -10.0 - 20.0 * (base.problem.n_steps - 7)


def test_footstep_penalties_are_kwargs_with_the_module_defaults():
    from hal_envs.quadruped.envs import INFEASIBLE_REWARD, REMAINING_STEP_PENALTY

    env = gym.make("hal/Footstep-v0", board="training", infeasible_reward=-3.0, remaining_step_penalty=0.0).unwrapped
    assert env.quit_reward(0) == -3.0
    default = gym.make("hal/Footstep-v0", board="training").unwrapped
    assert (default.infeasible_reward, default.remaining_step_penalty) == (INFEASIBLE_REWARD, REMAINING_STEP_PENALTY)
    for bad in (float("nan"), "10", None):
        with pytest.raises(ValueError, match="infeasible_reward"):
            gym.make("hal/Footstep-v0", board="training", infeasible_reward=bad)
    with pytest.raises(ValueError, match="remaining_step_penalty"):
        gym.make("hal/Footstep-v0", board="training", remaining_step_penalty=-1.0)


def test_littledog_reward_constants_are_kwargs():
    env = gym.make("hal/LittleDogJoints-v0", ctrl_cost_weight=0.0, fall_penalty=3.0, forward_reward_weight=2.0,
                   reset_noise_scale=0.0)
    obs, _ = env.reset(seed=0)
    _, r, *_, info = env.step(np.ones(12, dtype=np.float32))
    assert info["reward_ctrl"] == 0.0 and r == pytest.approx(info["reward_forward"] + info["reward_fall"])
    # no reset noise: two seeds start identically
    assert np.array_equal(obs, env.reset(seed=5)[0])
    # a tiny fall_tilt turns the first wobble into a fall, in both envs
    joints = gym.make("hal/LittleDogJoints-v0", fall_tilt=1e-4, fall_penalty=3.0)
    joints.reset(seed=0)
    fell = None
    for _ in range(50):
        _, r, term, trunc, info = joints.step(joints.action_space.sample())
        if term:
            fell = info
            break
    assert fell is not None and "tilt > 0.0001" in fell["fall_reason"] and fell["reward_fall"] == -3.0
    crossing = gym.make("hal/LittleDogCrossing-v0", board="flat", fall_tilt=1e-4, fall_penalty=2.0, time_cost=0.0)
    crossing.reset(seed=0)
    _, r, term, _, info = crossing.step(24)
    assert term and info["falls"] == 1 and "tilt" in info["fall_reason"] and info["reward_fall"] == -2.0
    assert info["reward_time"] == 0.0
    for kwargs in ({"fall_tilt": 0.0}, {"fall_tilt": 4.0}, {"time_cost": float("inf")}, {"step_time_limit": 0.0}):
        with pytest.raises(ValueError, match=next(iter(kwargs))):
            gym.make("hal/LittleDogCrossing-v0", board="flat", **kwargs)
    with pytest.raises(ValueError, match="reset_noise_scale"):
        gym.make("hal/LittleDogJoints-v0", reset_noise_scale=-0.1)


def test_warnings_free_check_env_with_the_new_kwargs():
    from gymnasium.utils.env_checker import check_env

    env = gym.make("hal/Footstep-v0", board="training", remaining_step_penalty=5.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)


# --- headless rendering: MUJOCO_GL ----------------------------------------------------------


def test_choose_backend_picks_egl_only_without_a_display_and_an_explicit_choice():
    from hal_envs._gl import choose_backend

    env = {}
    assert choose_backend(env, "linux", {}) == "egl" and env == {"MUJOCO_GL": "egl"}
    for environ in ({"MUJOCO_GL": "osmesa"}, {"DISPLAY": ":0"}, {"WAYLAND_DISPLAY": "wayland-0"}):
        before = dict(environ)
        assert choose_backend(environ, "linux", {}) == "" and environ == before
    assert choose_backend({}, "darwin", {}) == ""
    # too late once mujoco is imported: it has read MUJOCO_GL already
    assert choose_backend({}, "linux", {"mujoco": object()}) == ""


def _python(code: str, **env_changes) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "DISPLAY", "WAYLAND_DISPLAY", "PYOPENGL_PLATFORM")}
    env.update(env_changes)
    return subprocess.run([sys.executable, "-W", "ignore", "-c", code], capture_output=True, text=True, env=env,
                          cwd=str(Path(__file__).resolve().parents[1]), timeout=120)


def test_importing_hal_envs_without_a_display_renders_mujoco_offscreen():
    code = ("import os, gymnasium as gym, hal_envs\n"
            "env = gym.make('hal/LittleDogJoints-v0', render_mode='rgb_array'); env.reset(seed=0)\n"
            "print(os.environ['MUJOCO_GL'], env.render().shape)")
    out = _python(code)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["egl", "(240,", "320,", "3)"]
    # with a display the choice stays MuJoCo's (GLFW)
    assert _python("import os, hal_envs; print(os.environ.get('MUJOCO_GL'))", DISPLAY=":99").stdout.strip() == "None"


@pytest.mark.parametrize("how", ["explicit glfw", "mujoco imported first"])
def test_a_failing_render_names_mujoco_gl(how):
    first = "import mujoco\n" if how == "mujoco imported first" else ""
    code = (first + "import gymnasium as gym, hal_envs\n"
            "env = gym.make('hal/LittleDogJoints-v0', render_mode='rgb_array'); env.reset(seed=0)\n"
            "try:\n    env.render()\nexcept RuntimeError as e:\n    print('ERROR', e)\n")
    out = _python(code, **({"MUJOCO_GL": "glfw"} if how == "explicit glfw" else {}))
    assert "ERROR MuJoCo could not render" in out.stdout, out.stdout + out.stderr
    assert "MUJOCO_GL=egl" in out.stdout
    assert ("MUJOCO_GL='glfw' is set" in out.stdout) if how == "explicit glfw" else ("imported before hal_envs" in out.stdout)
