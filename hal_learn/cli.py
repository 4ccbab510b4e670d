"""The ``hal`` command line: experiments that write leaderboards, and leaderboard rebuilds.

    hal gridworld demo                 build a gridworld, plan on it, print a summary, save a picture
    hal gridworld fig2b [--quick]      Figure 2(b): HAL vs. flat AL over training examples
    hal gridworld fig2c [--quick]      Figure 2(c): HAL vs. single-level constraints over MDPs
                                       (both: --learners hal,flat,maxent,projection,bc, --rooms-per-side, --room-size)
    hal quadruped advice               collect the synthetic expert's training advice
    hal quadruped reward               Table 1's HAL reward from the advice, for the SB3 footstep baseline
    hal quadruped table1 [--quick]     Table 1 + Figure 5: five conditions and the expert crossing 152 boards in MuJoCo
    hal quadruped why                  why HAL trails: slack per level, margins, corrections (development boards)
    hal quadruped video                an MP4 of a crossing in MuJoCo
    hal leaderboard NAME               rebuild NAME.{json,md,png} from its rows
    hal studio                         the advice studio: a local web page to give HAL advice

Sweeps run through :mod:`hal_learn.runner`: ``--workers`` processes (default: all cores),
``--backend ray`` for Ray, ``--resume`` to finish an interrupted sweep.

Scratch by default: every command writes under ``runs/`` (gitignored; a sweep's rows and
tables in ``runs/<benchmark>/``, a quick profile's in ``runs/quick/<benchmark>/``), and only
``--publish`` writes the committed ``leaderboards/`` (and ``hal quadruped advice --publish``
the shipped advice, ``hal quadruped reward --publish`` the shipped HAL reward), so a committed result changes only when someone means it. ``--out DIR``
writes anywhere else. A quick profile cannot be published.
"""

from __future__ import annotations

import argparse
import shlex
import sys
import time
from pathlib import Path

__all__ = ["main"]

#: Where commands write by default (gitignored scratch, like cleanrl's runs/).
RUNS = Path("runs")
#: The committed leaderboards: written only with --publish.
PUBLISHED = Path("leaderboards")


def _out_dir(args: argparse.Namespace, name: str) -> Path:
    """The folder a sweep or rebuild writes: --out, leaderboards/ with --publish, else scratch."""
    publish, quick = getattr(args, "publish", False), getattr(args, "quick", False)
    if publish and quick:
        raise SystemExit("hal: error: --publish writes the committed full-protocol leaderboards; a --quick profile is never published")
    if publish and args.out is not None and Path(args.out).resolve() != PUBLISHED.resolve():
        raise SystemExit(f"hal: error: --publish writes {PUBLISHED}/; it takes no other --out (got {args.out})")
    if publish:
        return PUBLISHED
    if args.out is not None:
        return Path(args.out)
    return RUNS / "quick" / name if quick else RUNS / name


def _seed_type(text: str) -> int:
    """--seed: a non-negative integer, checked before any job starts (numpy refuses negative seeds)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a non-negative integer, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be a non-negative integer, got {value}")
    return value


def _add_sweep_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--quick", action="store_true", help="small profile (2 runs, 5 held-out MDPs, 3 points)")
    p.add_argument("--runs", type=int, default=None, help="independent runs (paper: 10)")
    p.add_argument("--holdout", type=int, default=None, help="held-out MDPs per run (paper: 25)")
    p.add_argument("--seed", type=_seed_type, default=0, help="base seed, >= 0 (default 0)")
    _add_runner_args(p)
    _add_out_args(p, "runs/<benchmark>/ (runs/quick/<benchmark>/ with --quick)")
    p.add_argument(
        "--room-advice",
        choices=("optimal", "trajectory"),
        default="optimal",
        help="HAL's room path: optimal in the room MDP (default, Section 3.2) or the rooms of the expert's trajectory",
    )
    p.add_argument("--sign-free", action="store_true", help="learn w of either sign (default: w <= 0, rewards are costs)")
    p.add_argument("--learners", default=None, help="comma-separated learners: hal,flat,maxent,projection,bc (2c also high,low); default: the paper's")
    p.add_argument("--rooms-per-side", type=int, default=None, help="rooms per side of the grid (paper: 10)")
    p.add_argument("--room-size", type=int, default=None, help="cells per side of a room (paper: 10)")


def _add_runner_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--workers", type=int, default=None, help="worker processes (default: all cores)")
    p.add_argument("--backend", choices=("inline", "process", "ray"), default="process",
                   help="where jobs run: inline (this process), process (a local pool, default) or ray")
    p.add_argument("--address", default=None, help="Ray cluster address (with --backend ray; default: a local Ray)")
    p.add_argument("--resume", action="store_true", help="run only jobs missing from the rows file (finish an interrupted sweep)")
    p.add_argument("--no-progress", action="store_true", help="hide the progress bar")


def _add_out_args(p: argparse.ArgumentParser, default: str) -> None:
    p.add_argument("--out", type=Path, default=None, help=f"output folder (default: scratch, {default})")
    p.add_argument("--publish", action="store_true", help="write the committed leaderboards/ instead of scratch (full protocol only)")


def _positive(name: str, value: int | None) -> None:
    if value is not None and value < 1:
        raise SystemExit(f"hal: error: --{name} must be >= 1, got {value}")


def _run_fig2(name: str, args: argparse.Namespace) -> int:
    from dataclasses import replace

    from hal_learn.experiments import gridworld as gw
    from hal_learn.experiments.leaderboard import build_fig2, rows_path
    from hal_learn.runner import run_sweep

    _positive("runs", args.runs)
    _positive("holdout", args.holdout)
    _positive("workers", args.workers)
    base = {"gridworld-fig2b": (gw.FIG2B_QUICK, gw.FIG2B_FULL), "gridworld-fig2c": (gw.FIG2C_QUICK, gw.FIG2C_FULL)}[name]
    proto = base[0] if args.quick else base[1]
    try:
        proto = replace(
            proto,
            runs=args.runs or proto.runs,
            holdout=args.holdout or proto.holdout,
            seed=args.seed,
            room_advice=args.room_advice,
            nonpositive=not args.sign_free,
            rooms_per_side=args.rooms_per_side or proto.rooms_per_side,
            room_size=args.room_size or proto.room_size,
        )
        learners = None if args.learners is None else [m.strip() for m in args.learners.split(",") if m.strip()]
        jobs = gw.fig2b_jobs(proto, learners) if "fig2b" in name else gw.fig2c_jobs(proto, learners)
    except ValueError as e:
        raise SystemExit(f"hal: error: {e}")
    if args.room_advice != "optimal":
        name = f"{name}-{args.room_advice}-advice"
    if args.sign_free:
        name = f"{name}-signfree"
    if proto.grid:
        name = f"{name}-grid{proto.rooms_per_side}x{proto.room_size}"
    out = _out_dir(args, name)
    out.mkdir(parents=True, exist_ok=True)
    path = rows_path(out, name)
    t0 = time.perf_counter()
    result = run_sweep(
        jobs,
        path,
        backend=args.backend,
        workers=args.workers,
        resume=args.resume,
        address=args.address,
        progress=not args.no_progress,
        desc=name,
    )
    wall = time.perf_counter() - t0
    return _publish(
        jobs, result, path, wall, lambda rows, command: build_fig2(name, rows, out, command=command),
        out / f"{name}.md", f"wrote {out}/{name}.{{json,md,png}}",
    )


def _publish(jobs, result, path: Path, wall: float, build, md: Path, wrote: str) -> int:
    """Build a leaderboard from this sweep's rows, print it, and report failures."""
    from hal_learn.runner import latest_rows

    ids = {j.id for j in jobs}
    rows = {k: v for k, v in latest_rows(path).items() if k in ids}
    build(rows, ("hal " + " ".join(shlex.quote(a) for a in sys.argv[1:])).strip())
    print(md.read_text())
    print(f"{len(jobs)} jobs ({result.n_run} run, {result.n_skipped} resumed) in {wall:.1f} s; {wrote}")
    if result.failures:
        print(f"{len(result.failures)} jobs failed; see {path}", file=sys.stderr)
        return 1
    return 0


def _gridworld_demo(args: argparse.Namespace) -> int:
    from hal_envs.gridworld import Expert, flat_plan, hierarchical_plan, make_gridworld, true_weights
    from hal_envs.gridworld.render import plot_world
    from hal_envs.tabular import path_return

    t0 = time.perf_counter()
    world = make_gridworld(args.seed)
    t_build = time.perf_counter() - t0
    w = true_weights(args.seed)
    ex = Expert(world, w)
    t0 = time.perf_counter()
    flat = flat_plan(world, w)
    t_flat = time.perf_counter() - t0
    t0 = time.perf_counter()
    hier = hierarchical_plan(world, w)
    t_hier = time.perf_counter() - t0
    v_flat = path_return(world.mdp, flat, ex.reward)
    v_hier = path_return(world.mdp, hier.path, ex.reward)
    lay = world.layout
    print(f"gridworld seed {args.seed}: {lay.size} x {lay.size} cells, {lay.n_rooms} rooms, {world.mdp.n_states} states, "
          f"{world.mdp.n_features} features, {world.mdp.nbytes / 1e6:.1f} MB; built in {t_build * 1e3:.1f} ms")
    print(f"flat optimal path:   {flat.size - 1:4d} steps, true return {v_flat:9.2f}  ({t_flat * 1e3:.1f} ms)")
    print(f"hierarchical path:   {hier.path.size - 1:4d} steps, true return {v_hier:9.2f}  ({t_hier * 1e3:.1f} ms), "
          f"{hier.room_path.size} rooms, suboptimality {(v_flat - v_hier) / abs(v_flat):.4f}")
    print(f"expert room path:    {' '.join(str(int(r)) for r in ex.room_path)}")
    out = Path(args.out)
    plot_world(world, w, paths={"flat optimal": flat, "hierarchical": hier.path}, path=out)
    print(f"saved {out}")
    return 0


def _quadruped_advice(args: argparse.Namespace) -> int:
    from hal_learn.experiments import quadruped as q

    if args.publish and args.out is not None:
        raise SystemExit(f"hal: error: --publish rewrites the shipped advice in {q.SHIPPED_ADVICE_DIR}; it takes no --out")
    if args.corrections < 1:
        raise SystemExit(f"hal: error: --corrections must be >= 1, got {args.corrections}")
    out = q.SHIPPED_ADVICE_DIR if args.publish else (args.out if args.out is not None else q.SCRATCH_ADVICE_DIR)
    data = q.collect_training_data(args.corrections)
    body, feet = q.save_training_data(data, out)
    print(f"body-path demonstration: {data.body_demo.n_actions} actions over {data.body_demo.low_level_steps} footsteps -> {body}")
    print(f"footstep corrections: {len(data.corrections)} -> {feet}")
    path = q.save_hal_reward(q.hal_reward(data), out)
    print(f"Table 1's HAL reward learned from them -> {path}")
    return 0


def _quadruped_reward(args: argparse.Namespace) -> int:
    """Table 1's HAL condition fit on the advice, written as the LinearReward the SB3 footstep
    baseline trains on (``--reward-file``)."""
    from hal_learn.experiments import quadruped as q

    if args.publish and args.out is not None:
        raise SystemExit(f"hal: error: --publish rewrites the shipped {q.HAL_REWARD_FILE} in {q.SHIPPED_ADVICE_DIR}; it takes no --out")
    out = q.SHIPPED_ADVICE_DIR if args.publish else (args.out if args.out is not None else q.SCRATCH_ADVICE_DIR)
    try:
        data = q.load_training_data(args.body_demo, args.footstep_advice)
    except ValueError as exc:
        raise SystemExit(f"hal: error: {exc}") from None
    reward = q.hal_reward(data)
    path = q.save_hal_reward(reward, out)
    w = reward.w
    print(f"HAL (Table 1's condition) from {data.body_demo.n_actions} body-path actions + {len(data.corrections)} "
          f"corrections: {int((w != 0).sum())} non-zero weights, |w|_1 = {abs(w).sum():.6f} -> {path}")
    return 0


def _quadruped_video(args: argparse.Namespace) -> int:
    """Run a crossing in MuJoCo with a camera and write it as an MP4 that plays in real time."""
    from hal_envs._gl import render_error
    from hal_envs.quadruped.boards import get_board
    from hal_envs.quadruped.littledog import LittleDogSim, run_plan
    from hal_envs.quadruped.littledog.render import LittleDogRenderer
    from hal_envs.video import save_mp4

    if args.seconds is not None and not args.seconds > 0:
        raise SystemExit(f"hal: error: --seconds must be > 0, got {args.seconds}")
    if not (args.fps > 0 and args.fps <= 200):
        raise SystemExit(f"hal: error: --fps must lie in (0, 200], got {args.fps}")
    if args.width < 16 or args.height < 16 or args.width % 2 or args.height % 2:
        raise SystemExit(f"hal: error: --width and --height must be even and >= 16, got {args.width} x {args.height}")
    try:
        board = get_board(args.board)
    except ValueError as exc:
        raise SystemExit(f"hal: error: --board: {exc}") from None
    what = args.plan if args.weights is None else Path(args.weights).stem
    out = Path(args.out) if args.out is not None else RUNS / "quadruped-video" / f"{board.name}-{what}.mp4"
    if out.suffix.lower() != ".mp4":
        raise SystemExit(f"hal: error: --out must name an .mp4 file, got {out}")
    plan = _crossing_plan(board, args.plan, args.weights)
    sim = LittleDogSim(board)
    try:  # GL trouble shows at the first frame: say which MUJOCO_GL to set
        renderer = LittleDogRenderer(sim, args.width, args.height)
        renderer.render()
    except Exception as exc:  # noqa: BLE001 - every failure here is the GL backend's
        raise SystemExit(f"hal: error: {render_error(exc)}") from None
    try:
        result = run_plan(board, plan, sim=sim, render=True, frame_every=1.0 / args.fps, renderer=renderer,
                          time_limit=args.seconds)
    finally:
        renderer.close()
    save_mp4(result.frames, out, args.fps)
    outcome = (f"crossed in {result.crossing_time:.1f} s" if result.success else
               f"fell ({result.fall_reason})" if result.falls else "stopped short of the goal line")
    print(f"{board.name} / {what}: {outcome}, {result.footsteps_done} footsteps, {result.sim_time:.1f} s simulated; "
          f"{len(result.frames)} frames at {args.fps:g} fps = {len(result.frames) / args.fps:.1f} s of video -> {out}")
    return 0


def _crossing_plan(board, plan: str, weights: Path | None):
    """The footsteps a video runs: the synthetic expert's, the planner's (default or given
    weights), or the blind nominal crawl."""
    if weights is not None:
        from hal_envs.quadruped.features import FOOTSTEP_FEATURE_NAMES
        from hal_envs.quadruped.planner import plan_crossing
        from hal_learn.rewards import LinearReward

        try:
            reward = LinearReward.load(weights)
            reward.check_names(FOOTSTEP_FEATURE_NAMES, where="the footstep features")
        except (ValueError, FileNotFoundError) as exc:
            raise SystemExit(f"hal: error: --weights: {exc}") from None
        return plan_crossing(board, reward.w)
    if plan == "expert":
        from hal_envs.quadruped.expert import expert_crossing

        return expert_crossing(board)
    if plan == "default":
        from hal_envs.quadruped.planner import plan_crossing

        return plan_crossing(board)
    from hal_envs.quadruped.littledog import nominal_footsteps

    return nominal_footsteps(board)


def _quadruped_table1(args: argparse.Namespace) -> int:
    from hal_learn.experiments import quadruped as q
    from hal_learn.runner import run_sweep

    t_command = time.perf_counter()
    _positive("workers", args.workers)
    for name in ("heldout", "heldout_hard"):
        v = getattr(args, name)
        if v is not None and v < 0:
            raise SystemExit(f"hal: error: --{name.replace('_', '-')} must be >= 0, got {v}")
    out = _out_dir(args, "littledog-table1")
    try:
        data = q.load_training_data(args.body_demo, args.footstep_advice)
    except (ValueError, FileNotFoundError) as exc:
        raise SystemExit(f"hal: error: {exc}") from None
    t0 = time.perf_counter()
    weights = q.learn_all(data)
    t_learn = time.perf_counter() - t0
    for c, info in weights.items():
        if info["iterations"] is not None:
            print(f"{q.LABELS[c]:20s} learned in {info['iterations']} iterations (converged: {info['converged']})")
    n_test = args.heldout if args.heldout is not None else (2 if args.quick else len(q.HELDOUT_SEEDS))
    n_hard = args.heldout_hard if args.heldout_hard is not None else (1 if args.quick else len(q.HARD_SEEDS))
    try:
        boards = q.table1_boards(n_test, n_hard)
    except ValueError as exc:
        raise SystemExit(f"hal: error: {exc}") from None
    jobs = q.table1_jobs(weights, boards)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "littledog-table1.rows.jsonl"
    t0 = time.perf_counter()
    result = run_sweep(jobs, path, backend=args.backend, workers=args.workers, resume=args.resume,
                       address=args.address, progress=not args.no_progress, desc="littledog-table1")
    wall = time.perf_counter() - t0
    rc = _publish(
        jobs, result, path, wall, lambda rows, command: q.build_table1(rows, out, command=command),
        out / "littledog-table1.md", f"wrote {out}/littledog-table1.{{json,md}}, littledog-plans.png",
    )
    if not result.failures:
        q.write_perf_table1(out, command=("hal " + " ".join(shlex.quote(a) for a in sys.argv[1:])).strip(),
                            learn_seconds=t_learn, sweep_seconds=wall, total_seconds=time.perf_counter() - t_command,
                            workers=args.workers, n_boards=len(boards), resumed=result.n_skipped)
    return rc


def _quadruped_why(args: argparse.Namespace) -> int:
    from hal_learn.experiments import quadruped as q
    from hal_learn.experiments import quadruped_why as why
    from hal_learn.runner import latest_rows, run_sweep

    _positive("workers", args.workers)
    out = _out_dir(args, "littledog-table1")
    try:
        data = q.load_training_data(args.body_demo, args.footstep_advice)
        weights, fits = why.learn_everything(data)
        jobs = why.why_jobs(weights, args.boards if args.boards is not None else why.ANALYSIS_BOARDS)
    except (ValueError, FileNotFoundError) as exc:
        raise SystemExit(f"hal: error: {exc}") from None
    census = why.correction_census(data)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "littledog-table1-analysis.rows.jsonl"
    result = run_sweep(jobs, path, backend=args.backend, workers=args.workers, resume=args.resume,
                       address=args.address, progress=not args.no_progress, desc="littledog-table1-analysis")
    ids = {j.id for j in jobs}
    rows = {k: v for k, v in latest_rows(path).items() if k in ids}
    why.build_analysis(rows, fits, census, out, command=("hal " + " ".join(shlex.quote(a) for a in sys.argv[1:])).strip())
    print((out / "littledog-table1-analysis.md").read_text())
    print(f"wrote {out}/littledog-table1-analysis.{{json,md}}; `hal leaderboard littledog-table1` (same folder) puts its "
          "notes into Table 1")
    return 1 if result.failures else 0


def _leaderboard(args: argparse.Namespace) -> int:
    from hal_learn.experiments.leaderboard import check_benchmark_name, rebuild

    try:
        check_benchmark_name(args.name)
    except ValueError as exc:
        raise SystemExit(f"hal: error: {exc}") from None
    out = _out_dir(args, args.name)
    rows = out / f"{args.name}.rows.jsonl"
    if not rows.exists():
        hint = "" if args.publish or args.out is not None else " (--publish rebuilds the committed leaderboards/ one)"
        raise SystemExit(f"hal: error: no rows file {rows}: run the experiment first{hint}")
    try:
        if args.name == "sb3":
            from hal_learn.experiments.sb3 import build_leaderboard

            build_leaderboard(rows, out)  # the planner rows: python baselines/make_leaderboard.py
        elif args.name == "littledog-table1":
            from hal_learn.experiments.quadruped import build_table1
            from hal_learn.runner import latest_rows

            build_table1(latest_rows(rows), out, command=f"hal leaderboard {args.name}")
        else:
            rebuild(args.name, out, command=f"hal leaderboard {args.name}")
    except ValueError as exc:
        raise SystemExit(f"hal: error: {exc}") from None
    print((out / f"{args.name}.md").read_text())
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="hal", description="Hierarchical apprenticeship learning: experiments and leaderboards")
    sub = parser.add_subparsers(dest="domain", required=True)
    grid = sub.add_parser("gridworld", help="the multi-room gridworld (paper Section 4.1)")
    gsub = grid.add_subparsers(dest="command", required=True)
    demo = gsub.add_parser("demo", help="build a gridworld, plan on it, print a summary and save a picture")
    demo.add_argument("--seed", type=_seed_type, default=0, help="seed of the world and of its true weights, >= 0 (default 0)")
    demo.add_argument("--out", type=Path, default=RUNS / "gridworld-demo" / "gridworld-demo.png",
                      help="picture to write (default: runs/gridworld-demo/gridworld-demo.png)")
    for fig in ("fig2b", "fig2c"):
        p = gsub.add_parser(fig, help=f"Figure 2({fig[-1]}) of the paper")
        _add_sweep_args(p)
    quad = sub.add_parser("quadruped", help="LittleDog on terrain boards (paper Section 4.2)")
    qsub = quad.add_subparsers(dest="command", required=True)
    adv = qsub.add_parser("advice", help="collect the synthetic expert's training advice (body path + corrections)")
    adv.add_argument("--out", type=Path, default=None, help="folder to write (default: scratch, runs/quadruped-advice/)")
    adv.add_argument("--publish", action="store_true", help="rewrite the shipped advice (package data) that table1 reads by default")
    adv.add_argument("--corrections", type=int, default=20, help="footstep corrections (paper: 20)")
    rw = qsub.add_parser("reward", help="Table 1's HAL reward fit on the advice, as the LinearReward JSON the SB3 footstep baseline trains on")
    rw.add_argument("--out", type=Path, default=None, help="folder to write hal-learned-reward.json in (default: scratch, runs/quadruped-advice/)")
    rw.add_argument("--publish", action="store_true", help="rewrite the shipped hal-learned-reward.json (package data)")
    rw.add_argument("--body-demo", type=Path, default=None, help="body-path demonstration (.npz; default: the shipped advice)")
    rw.add_argument("--footstep-advice", type=Path, default=None, help="footstep corrections (.json; default: the shipped advice)")
    t1 = qsub.add_parser("table1", help="Table 1 and Figure 5 of the paper, in MuJoCo")
    t1.add_argument("--quick", action="store_true", help="training + testing + 3 held-out boards (2 at the testing difficulty, 1 at 1.0)")
    t1.add_argument("--heldout", type=int, default=None,
                    help="held-out procedural boards at the testing difficulty, seeds 5000.. (default 100; 2 with --quick)")
    t1.add_argument("--heldout-hard", type=int, default=None,
                    help="held-out procedural boards at difficulty 1.0, seeds 6000.. (default 50; 1 with --quick)")
    t1.add_argument("--body-demo", type=Path, default=None, help="body-path demonstration (.npz; default: the shipped advice)")
    t1.add_argument("--footstep-advice", type=Path, default=None, help="footstep corrections (.json; default: the shipped advice)")
    _add_runner_args(t1)
    _add_out_args(t1, "runs/littledog-table1/ (runs/quick/littledog-table1/ with --quick)")
    wh = qsub.add_parser("why", help="why HAL trails in Table 1: slack per level, margins, C_h/C_l, where the corrections are (development boards)")
    wh.add_argument("--boards", type=int, default=None, help="development boards crossed, seeds 3000.. (default 20)")
    wh.add_argument("--body-demo", type=Path, default=None, help="body-path demonstration (.npz; default: the shipped advice)")
    wh.add_argument("--footstep-advice", type=Path, default=None, help="footstep corrections (.json; default: the shipped advice)")
    _add_runner_args(wh)
    _add_out_args(wh, "runs/littledog-table1/, beside Table 1's rows")
    vid = qsub.add_parser("video", help="an MP4 of a LittleDog crossing in MuJoCo, playing in real time")
    vid.add_argument("--board", default="training", help="flat, training, testing, procedural-<seed> or procedural-<seed>-<difficulty>")
    vid.add_argument("--plan", choices=("expert", "default", "nominal"), default="expert",
                     help="whose footsteps: the synthetic expert's, the planner's with the default weights, or the blind nominal crawl")
    vid.add_argument("--weights", type=Path, default=None, help="plan with this LinearReward JSON's weights instead (e.g. a learned reward)")
    vid.add_argument("--fps", type=float, default=25.0, help="frames per simulated second (default 25; the video plays in real time)")
    vid.add_argument("--width", type=int, default=480, help="frame width in pixels, even (default 480)")
    vid.add_argument("--height", type=int, default=360, help="frame height in pixels, even (default 360)")
    vid.add_argument("--seconds", type=float, default=None, help="stop after this many simulated seconds (default: the whole crossing)")
    vid.add_argument("--out", type=Path, default=None, help="MP4 file to write (default: runs/quadruped-video/<board>-<plan>.mp4)")
    st = sub.add_parser("studio", help="the advice studio: a local web page where a person gives HAL advice (Figure 3)")
    st.add_argument("--port", type=int, default=8765, help="port on 127.0.0.1 (default 8765; 0: any free port)")
    st.add_argument("--advice-dir", type=Path, default=Path("runs/studio"), help="advice files read and written (default: scratch, runs/studio/)")
    st.add_argument("--board", default="training", help="terrain board shown first: training, testing or procedural-<seed>")
    st.add_argument("--grid-seed", type=int, default=0, help="gridworld seed shown first")
    st.add_argument("--reward-seed", type=int, default=0, help="seed of the gridworld's true weights")
    lb = sub.add_parser("leaderboard", help="rebuild a leaderboard from its rows file")
    lb.add_argument("name", help="the benchmark: gridworld-fig2b, gridworld-fig2c (with -trajectory-advice, -signfree, -grid<R>x<S>), littledog-table1 or sb3")
    lb.add_argument("--out", type=Path, default=None, help="folder holding NAME.rows.jsonl, where the tables are written (default: runs/NAME/)")
    lb.add_argument("--publish", action="store_true", help="rebuild the committed leaderboards/NAME from leaderboards/NAME.rows.jsonl")
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.domain == "gridworld":
        if args.command == "demo":
            return _gridworld_demo(args)
        return _run_fig2(f"gridworld-{args.command}", args)
    if args.domain == "quadruped":
        return {"advice": _quadruped_advice, "reward": _quadruped_reward, "table1": _quadruped_table1,
                "video": _quadruped_video, "why": _quadruped_why}[args.command](args)
    if args.domain == "leaderboard":
        return _leaderboard(args)
    if args.domain == "studio":
        try:
            from hal_learn.studio import serve
        except ImportError as exc:
            raise SystemExit(f"hal: error: hal studio needs the 'studio' extra ({exc.name} is missing): pip install -e '.[studio]'")
        return serve(args.advice_dir, port=args.port, board=args.board, grid_seed=args.grid_seed, reward_seed=args.reward_seed)
    return 2


if __name__ == "__main__":
    sys.exit(main())
