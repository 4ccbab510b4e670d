"""The ``hal`` command line: experiments that write leaderboards, and leaderboard rebuilds.

    hal gridworld demo                 build a gridworld, plan on it, print a summary, save a picture
    hal gridworld fig2b [--quick]      Figure 2(b): HAL vs. flat AL over training examples
    hal gridworld fig2c [--quick]      Figure 2(c): HAL vs. single-level constraints over MDPs
                                       (both: --learners hal,flat,maxent,projection,bc, --rooms-per-side, --room-size)
    hal quadruped advice               collect the expert's training advice into advice/quadruped/
    hal quadruped table1 [--quick]     Table 1 + Figure 5: four conditions crossing boards in MuJoCo
    hal leaderboard NAME               rebuild leaderboards/NAME.{json,md,png} from its rows
    hal studio                         the advice studio: a local web page to give HAL advice

Sweeps run through :mod:`hal_learn.runner`: ``--workers`` processes (default: all cores),
``--backend ray`` for Ray, ``--resume`` to finish an interrupted sweep. Full-protocol results go
to ``leaderboards/``; ``--quick`` results go to ``leaderboards/quick/`` so a quick run never
overwrites the committed evidence.
"""

from __future__ import annotations

import argparse
import shlex
import sys
import time
from pathlib import Path

__all__ = ["main"]

DEFAULT_OUT = Path("leaderboards")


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
    p.add_argument("--workers", type=int, default=None, help="worker processes (default: all cores)")
    p.add_argument("--backend", choices=("inline", "process", "ray"), default="process")
    p.add_argument("--address", default=None, help="Ray cluster address (with --backend ray)")
    p.add_argument("--resume", action="store_true", help="run only jobs missing from the rows file")
    p.add_argument("--out", type=Path, default=None, help="output folder (default leaderboards/, or leaderboards/quick/ with --quick)")
    p.add_argument("--no-progress", action="store_true", help="hide the progress bar")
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
    out = args.out if args.out is not None else (DEFAULT_OUT / "quick" if args.quick else DEFAULT_OUT)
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

    data = q.collect_training_data(args.corrections)
    body, feet = q.save_training_data(data, args.out)
    print(f"body-path demonstration: {data.body_demo.n_actions} actions over {data.body_demo.low_level_steps} footsteps -> {body}")
    print(f"footstep corrections: {len(data.corrections)} -> {feet}")
    return 0


def _quadruped_table1(args: argparse.Namespace) -> int:
    from hal_learn.experiments import quadruped as q
    from hal_learn.runner import run_sweep

    _positive("workers", args.workers)
    if args.heldout is not None and args.heldout < 0:
        raise SystemExit(f"hal: error: --heldout must be >= 0, got {args.heldout}")
    if args.body_demo is None and args.footstep_advice is None and not (q.DEFAULT_ADVICE_DIR / q.BODY_DEMO_FILE).exists():
        print(f"collecting the expert's advice into {q.DEFAULT_ADVICE_DIR}/ (first run)")
        q.save_training_data(q.collect_training_data())
    try:
        data = q.load_training_data(args.body_demo, args.footstep_advice)
    except (ValueError, FileNotFoundError) as exc:
        raise SystemExit(f"hal: error: {exc}") from None
    weights = q.learn_all(data)
    for c, info in weights.items():
        if info["iterations"] is not None:
            print(f"{q.LABELS[c]:12s} learned in {info['iterations']} QP iterations (converged: {info['converged']})")
    n_held = args.heldout if args.heldout is not None else (2 if args.quick else len(q.HELDOUT_SEEDS))
    boards = ["training", "testing"] + [f"procedural-{s}" for s in q.HELDOUT_SEEDS[:n_held]]
    jobs = q.table1_jobs(weights, boards)
    out = args.out if args.out is not None else (DEFAULT_OUT / "quick" if args.quick else DEFAULT_OUT)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "littledog-table1.rows.jsonl"
    t0 = time.perf_counter()
    result = run_sweep(jobs, path, backend=args.backend, workers=args.workers, resume=args.resume,
                       address=args.address, progress=not args.no_progress, desc="littledog-table1")
    wall = time.perf_counter() - t0
    return _publish(
        jobs, result, path, wall, lambda rows, command: q.build_table1(rows, out, command=command),
        out / "littledog-table1.md", f"wrote {out}/littledog-table1.{{json,md}}, littledog-plans.png",
    )


def _leaderboard(args: argparse.Namespace) -> int:
    from hal_learn.experiments.leaderboard import check_benchmark_name, rebuild

    try:
        check_benchmark_name(args.name)
    except ValueError as exc:
        raise SystemExit(f"hal: error: {exc}") from None
    if args.name == "sb3":
        raise SystemExit("hal: error: the sb3 leaderboard is rebuilt by `python baselines/make_leaderboard.py`")
    out = args.out
    if args.name == "littledog-table1":
        from hal_learn.experiments.quadruped import build_table1
        from hal_learn.runner import latest_rows

        path = out / "littledog-table1.rows.jsonl"
        if not path.exists():
            raise SystemExit(f"hal: error: no rows file {path}: run `hal quadruped table1` first")
        build_table1(latest_rows(path), out, command=f"hal leaderboard {args.name}")
        print((out / f"{args.name}.md").read_text())
        return 0
    rebuild(args.name, out, command=f"hal leaderboard {args.name}")
    print((out / f"{args.name}.md").read_text())
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="hal", description="Hierarchical apprenticeship learning: experiments and leaderboards")
    sub = parser.add_subparsers(dest="domain", required=True)
    grid = sub.add_parser("gridworld", help="the multi-room gridworld (paper Section 4.1)")
    gsub = grid.add_subparsers(dest="command", required=True)
    demo = gsub.add_parser("demo", help="build a gridworld, plan on it, print a summary and save a picture")
    demo.add_argument("--seed", type=_seed_type, default=0)
    demo.add_argument("--out", default="leaderboards/quick/gridworld-demo.png")
    for fig in ("fig2b", "fig2c"):
        p = gsub.add_parser(fig, help=f"Figure 2({fig[-1]}) of the paper")
        _add_sweep_args(p)
    quad = sub.add_parser("quadruped", help="LittleDog on terrain boards (paper Section 4.2)")
    qsub = quad.add_subparsers(dest="command", required=True)
    adv = qsub.add_parser("advice", help="collect the synthetic expert's training advice (body path + corrections)")
    adv.add_argument("--out", type=Path, default=Path("advice/quadruped"))
    adv.add_argument("--corrections", type=int, default=20, help="footstep corrections (paper: 20)")
    t1 = qsub.add_parser("table1", help="Table 1 and Figure 5 of the paper, in MuJoCo")
    t1.add_argument("--quick", action="store_true", help="training + testing + 2 held-out boards")
    t1.add_argument("--heldout", type=int, default=None, help="held-out procedural boards (default 20; 2 with --quick)")
    t1.add_argument("--body-demo", type=Path, default=None, help="body-path demonstration (.npz)")
    t1.add_argument("--footstep-advice", type=Path, default=None, help="footstep corrections (.json)")
    t1.add_argument("--workers", type=int, default=None)
    t1.add_argument("--backend", choices=("inline", "process", "ray"), default="process")
    t1.add_argument("--address", default=None)
    t1.add_argument("--resume", action="store_true")
    t1.add_argument("--out", type=Path, default=None)
    t1.add_argument("--no-progress", action="store_true")
    st = sub.add_parser("studio", help="the advice studio: a local web page where a person gives HAL advice (Figure 3)")
    st.add_argument("--port", type=int, default=8765, help="port on 127.0.0.1 (default 8765; 0: any free port)")
    st.add_argument("--advice-dir", type=Path, default=Path("advice/studio"), help="advice files read and written (default advice/studio/)")
    st.add_argument("--board", default="training", help="terrain board shown first: training, testing or procedural-<seed>")
    st.add_argument("--grid-seed", type=int, default=0, help="gridworld seed shown first")
    st.add_argument("--reward-seed", type=int, default=0, help="seed of the gridworld's true weights")
    lb = sub.add_parser("leaderboard", help="rebuild a leaderboard from its rows file")
    lb.add_argument("name", help="e.g. gridworld-fig2b")
    lb.add_argument("--out", type=Path, default=DEFAULT_OUT)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.domain == "gridworld":
        if args.command == "demo":
            return _gridworld_demo(args)
        return _run_fig2(f"gridworld-{args.command}", args)
    if args.domain == "quadruped":
        return _quadruped_advice(args) if args.command == "advice" else _quadruped_table1(args)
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
