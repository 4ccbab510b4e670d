"""Videos (issue 15, point 3): gymnasium's RecordVideo on every MuJoCo id writes a playable MP4
whose duration matches the simulated time, and ``hal quadruped video`` writes a crossing."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.wrappers import RecordVideo

import hal_envs  # noqa: F401
from hal_envs.video import read_video, save_mp4

pytest.importorskip("moviepy")
pytest.importorskip("imageio_ffmpeg")


def _record(tmp_path, env_id, kwargs, steps, action):
    env = RecordVideo(gym.make(env_id, render_mode="rgb_array", width=160, height=120, **kwargs), str(tmp_path / "v"),
                      episode_trigger=lambda e: True, name_prefix="clip", disable_logger=True)
    env.reset(seed=0)
    for _ in range(steps):
        _, _, term, trunc, info = env.step(action(env))
        if term or trunc:
            break
    fps = env.metadata["render_fps"]
    env.close()
    (path,) = (tmp_path / "v").glob("clip-episode-0.mp4")
    frames, file_fps = read_video(path)
    return frames, file_fps, fps, info["sim_time"]


def test_record_video_on_littledog_joints_plays_in_simulated_time(tmp_path):
    frames, file_fps, fps, sim_time = _record(tmp_path, "hal/LittleDogJoints-v0", {"board": "flat"}, 40,
                                              lambda env: env.unwrapped.stance_action())
    assert file_fps == pytest.approx(fps) and fps == pytest.approx(50.0)  # 1 / dt
    assert frames.shape[1:] == (120, 160, 3) and frames.std() > 1.0  # a picture, not a blank
    # reset's frame + one per step: the video lasts the simulated time plus one frame
    assert len(frames) / file_fps == pytest.approx(sim_time + 1.0 / fps, abs=1e-6)


def test_record_video_on_littledog_crossing_plays_in_about_simulated_time(tmp_path):
    from hal_envs.quadruped.littledog.envs import NOMINAL_CANDIDATE

    frames, file_fps, fps, sim_time = _record(tmp_path, "hal/LittleDogCrossing-v0", {"board": "flat"}, 8,
                                              lambda env: NOMINAL_CANDIDATE)
    assert file_fps == pytest.approx(fps, rel=5e-3)  # the container keeps 2 decimals
    assert len(frames) == 9 and frames.std() > 1.0
    # one frame per footstep at the gait's nominal footstep rate: on the flat board every
    # footstep takes about the nominal time, so 8 footsteps play for about their simulated time
    assert (len(frames) - 1) / file_fps == pytest.approx(sim_time, rel=0.15)


def test_hal_quadruped_video_writes_a_crossing(tmp_path, capsys):
    from hal_learn.cli import main

    out = tmp_path / "walk.mp4"
    assert main(["quadruped", "video", "--board", "flat", "--plan", "nominal", "--seconds", "2", "--fps", "10",
                 "--width", "96", "--height", "64", "--out", str(out)]) == 0
    frames, fps = read_video(out)
    assert fps == pytest.approx(10.0) and frames.shape[1:] == (64, 96, 3)
    said = capsys.readouterr().out
    simulated = float(said.split(" s simulated")[0].rsplit(" ", 1)[1])
    assert simulated == pytest.approx(2.0, abs=0.1)
    assert len(frames) / fps == pytest.approx(simulated, abs=2.0 / fps)
    with pytest.raises(SystemExit, match="--out must name an .mp4"):
        main(["quadruped", "video", "--out", str(tmp_path / "x.gif")])
    with pytest.raises(SystemExit, match="--board"):
        main(["quadruped", "video", "--board", "nope"])


def test_save_mp4_refuses_bad_frames(tmp_path):
    with pytest.raises(ValueError, match="even"):
        save_mp4([np.zeros((5, 6, 3), np.uint8)], tmp_path / "a.mp4", 10)
    with pytest.raises(ValueError, match="fps"):
        save_mp4([np.zeros((4, 6, 3), np.uint8)], tmp_path / "a.mp4", 0)
    with pytest.raises(ValueError, match="at least one frame"):
        save_mp4([], tmp_path / "a.mp4", 10)
    frames = [np.full((4, 6, 3), 40 * k, np.uint8) for k in range(5)]
    back, fps = read_video(save_mp4(frames, tmp_path / "a.mp4", 5))
    assert len(back) == 5 and fps == 5.0 and not list(tmp_path.glob(".hal-video-*"))
