"""Whole crossings: run a footstep plan on the simulated LittleDog and picture it.

``run_plan`` executes a plan (``controller.as_footsteps`` forms, or a planner's
``CrossingPlan``) with the crawl-gait controller from the nominal stance at the board's start
and reports a :class:`CrossingResult`; ``render_crossing`` does the same with a camera and
saves a Figure-4-style strip. This module sits above both ``controller`` and ``render``, which
do not import each other. Its command line (``python -m hal_envs.quadruped.littledog``, the
package's ``__main__``) renders a named board's crossing::

    python -m hal_envs.quadruped.littledog --board testing --plan expert [--gait slow] [--gif crossing.gif]
"""

from __future__ import annotations

import math
import time as _time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional, Sequence

from hal_envs.quadruped.robot import GAIT_PROFILES, GaitParams

from .controller import CrawlController, as_footsteps, nominal_footsteps
from .model import BoardLike, LittleDogSim
from .render import DEFAULT_HEIGHT, DEFAULT_WIDTH, STRIP_FRAMES, LittleDogRenderer, save_strip, save_video

__all__ = ["CrossingResult", "run_plan", "render_crossing"]


@dataclass(frozen=True)
class CrossingResult:
    """Outcome of running a footstep plan in physics."""

    success: bool  #: the trunk centre passed ``board.goal_x`` without a fall
    crossing_time: float  #: simulated s from start until the goal line (NaN if not reached)
    falls: int  #: 0 or 1: the run stops at the first fall
    slips: int  #: stance feet that slid more than ``SLIP_DISTANCE`` from their touchdown point
    missed_touchdowns: int  #: swings that found no ground within the search depth
    footsteps_done: int  #: touchdowns completed
    sim_time: float  #: simulated s in total
    wall_time: float  #: wall-clock s spent
    physics_steps: int  #: ``mj_step`` calls
    fall_reason: str = ""  #: why it fell ("" if it did not)
    frames: tuple = field(default=(), repr=False)  #: rgb frames (H, W, 3) if rendering was asked for


def run_plan(
    board: BoardLike,
    footsteps: Sequence,
    *,
    sim: Optional[LittleDogSim] = None,
    params: GaitParams = GaitParams(),
    time_limit: Optional[float] = None,
    render: bool = False,
    frame_every: float = 1.0,
    renderer: "Optional[object]" = None,
    start_y: float = 0.0,
) -> CrossingResult:
    """Execute a whole plan on ``board`` in physics and report the crossing.

    Stops at the first fall, when the trunk passes ``board.goal_x`` (success), when the plan is
    exhausted and the trunk has settled, or at ``time_limit`` simulated seconds (default:
    2 s per footstep plus 10 s). With ``render=True`` a frame is taken every ``frame_every``
    simulated seconds (and at the end) through a ``LittleDogRenderer``.
    """
    steps = as_footsteps(footsteps, board)
    if sim is None:
        sim = LittleDogSim(board)
    else:
        sim.set_board(board)
    sim.reset(y=start_y)
    ctrl = CrawlController(sim, steps, params)
    limit = float(time_limit if time_limit is not None else 2.0 * len(steps) + 10.0)
    frames = []
    if render and renderer is None:
        renderer = LittleDogRenderer(sim)
    next_frame = 0.0
    crossing = math.nan
    t_wall = _time.perf_counter()
    done_since = None
    while sim.time < limit:
        if render and sim.time >= next_frame:
            frames.append(renderer.render())
            next_frame += frame_every
        ctrl.tick()
        if ctrl.fallen:
            break
        if sim.data.qpos[0] > board.goal_x:
            crossing = sim.time
            break
        if ctrl.idle:
            done_since = sim.time if done_since is None else done_since
            if sim.time - done_since > 0.5:
                break
    wall = _time.perf_counter() - t_wall
    if render:
        frames.append(renderer.render())
    ev = ctrl.events
    return CrossingResult(
        success=bool(math.isfinite(crossing) and not ctrl.fallen),
        crossing_time=float(crossing),
        falls=ev.falls,
        slips=ev.slips,
        missed_touchdowns=ev.missed_touchdowns,
        footsteps_done=ctrl.footsteps_done,
        sim_time=sim.time,
        wall_time=wall,
        physics_steps=int(round(sim.time / sim.model.opt.timestep)),
        fall_reason=ev.fall_reason,
        frames=tuple(frames),
    )


def render_crossing(board, plan, path: str | Path, *, frame_every: float = 4.0, n: int = STRIP_FRAMES,
                    width: int = DEFAULT_WIDTH, height: int = DEFAULT_HEIGHT, params: GaitParams = GaitParams(),
                    video: Optional[str | Path] = None, video_fps: int = 10, video_scale: int = 2):
    """Run ``plan`` on ``board`` with ``run_plan`` and save a strip of ``n`` frames; returns the result.

    Frames are taken every ``frame_every`` simulated seconds; with ``video`` they also go to an
    animated GIF at ``video_fps`` frames per second (so it plays ``frame_every * video_fps``
    times faster than real time), every ``video_scale``-th pixel kept.
    """
    sim = LittleDogSim(board)
    renderer = LittleDogRenderer(sim, width, height)
    try:
        result = run_plan(board, plan, sim=sim, params=params, render=True, frame_every=frame_every, renderer=renderer)
    finally:
        renderer.close()
    save_strip(result.frames, path, n=n)
    if video is not None:
        save_video(result.frames, video, fps=video_fps, scale=video_scale)
    return result


def _main() -> None:
    import argparse

    from hal_envs.quadruped import terrain

    ap = argparse.ArgumentParser(description="Run a LittleDog crossing and save it as a Figure-4-style strip")
    ap.add_argument("--board", default="testing", choices=["training", "testing", "flat", "procedural"])
    ap.add_argument("--seed", type=int, default=1, help="procedural board seed")
    ap.add_argument("--difficulty", type=float, default=terrain.TESTING_DIFFICULTY, help="procedural board difficulty in [0, 1]")
    ap.add_argument("--plan", default="expert", choices=["expert", "default", "nominal"],
                    help="expert: the synthetic expert's crossing; default: planner with default weights; nominal: blind crawl")
    ap.add_argument("--out", default=None, help="PNG path (default leaderboards/littledog-strip-<board>.png)")
    ap.add_argument("--frames", type=int, default=STRIP_FRAMES)
    ap.add_argument("--gait", default="fast", choices=sorted(GAIT_PROFILES), help="gait profile (GaitParams.profile)")
    ap.add_argument("--gif", default=None, help="also write an animated GIF of the crossing here (needs the video extra)")
    ap.add_argument("--gif-every", type=float, default=0.5, help="simulated s between GIF frames")
    ap.add_argument("--gif-fps", type=int, default=10, help="GIF frames per second")
    args = ap.parse_args()
    if args.frames < 1 or args.gif_every <= 0 or args.gif_fps < 1:
        raise SystemExit("--frames and --gif-fps must be >= 1 and --gif-every > 0")
    params = GaitParams.profile(args.gait)
    if args.board == "procedural":
        board = terrain.procedural_board(args.seed, args.difficulty)
    else:
        board = {"training": terrain.training_board, "testing": terrain.testing_board, "flat": terrain.flat_board}[args.board]()
    if args.plan == "nominal":
        plan = nominal_footsteps(board)
    elif args.plan == "expert":
        from hal_envs.quadruped.expert import expert_crossing

        plan = expert_crossing(board)
    else:
        from hal_envs.quadruped.planner import plan_crossing

        plan = plan_crossing(board)
    out = args.out or f"leaderboards/littledog-strip-{args.board}.png"
    if args.gif is None:
        probe = run_plan(board, plan, params=params)
        every = max(probe.sim_time / max(args.frames - 1, 1), 0.5)
    else:  # one run: the strip takes evenly spaced frames of the GIF's
        every = args.gif_every
    result = render_crossing(board, plan, out, frame_every=every, n=args.frames, params=params, video=args.gif,
                             video_fps=args.gif_fps)
    print(f"{args.board} / {args.plan} / {args.gait} gait: success={result.success} crossing_time={result.crossing_time:.1f} s "
          f"sim_time={result.sim_time:.1f} s falls={result.falls} ({result.fall_reason or '-'}) slips={result.slips} "
          f"footsteps={result.footsteps_done} -> {out}" + (f", {args.gif}" if args.gif else ""))


if __name__ == "__main__":
    _main()
