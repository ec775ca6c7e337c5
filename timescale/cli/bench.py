"""``timescale bench``: motion quality against the exact optimum, and compute cost ratios."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from timescale.studies.bench import bench_arm, format_bench, run_bench


def cmd_bench(args: argparse.Namespace) -> int:
    """``timescale bench``: run, print the tables, write --json."""
    from timescale.exceptions import SettingsError
    from timescale.sim.result import check_writable, save_json

    if args.via is not None and not args.arms:
        raise SettingsError("--via", args.via, "only with --arms (the arm matrix along paths)")
    if args.retarget and not args.arms:
        raise SettingsError("--retarget", True, "only with --arms (the retarget matrix)")
    if args.retarget and args.via is not None:
        raise SettingsError(
            "--retarget", True, "not with --via: the retarget matrix runs the line matrix's pairs"
        )
    target = check_writable(args.json) if args.json else None
    robots = None
    if args.robots:
        robots = [r.strip() for r in args.robots.split(",") if r.strip()]
    if args.arms:
        return _arms(args, robots, target)
    for r in robots or ():
        bench_arm(r)  # fail fast on a bad name
    sections = ("quality", "cost", "loop") if args.only is None else (args.only,)

    def progress(msg: str) -> None:
        sys.stderr.write(f"\r  {msg[:70]:70s}")
        sys.stderr.flush()

    show = progress if sys.stderr.isatty() else None
    doc = run_bench(
        robots, quick=args.quick, toppra=not args.no_toppra, sections=sections, progress=show
    )
    if show is not None:
        sys.stderr.write("\r" + " " * 74 + "\r")
    print(format_bench(doc))
    if target is not None:
        save_json(doc, target)
        print(f"wrote {target}")
    return 0


def _arms(args: argparse.Namespace, robots: list[str] | None, target: Any) -> int:
    """``timescale bench --arms``: the acceptance matrix (timescale.studies.bench.arms)."""
    from timescale.cli.common import quiet_stderr
    from timescale.model.catalogue import resolve
    from timescale.sim.result import save_json
    from timescale.studies.bench.arms import format_matrix, run_matrix
    from timescale.studies.bench.arms_retarget import format_retarget_matrix, run_retarget_matrix
    from timescale.studies.bench.arms_via import format_via_matrix, run_via_matrix

    for r in robots or ():
        resolve(r)  # fail fast on a bad name
    from timescale.exceptions import SettingsError
    from timescale.experiment import parse_schemes

    # the retarget matrix judges time scaling with the defaults (issue 22) unless told more
    configs_text = args.configs or ("defaults" if args.retarget else "defaults,best")
    configs = [c.strip() for c in configs_text.split(",") if c.strip()]
    schemes = parse_schemes(args.scheme or ("time_scaling" if args.retarget else "all"))
    try:
        seeds = [int(k) for k in str(args.seed).split(",") if k.strip()]
    except ValueError:
        raise SettingsError(
            "--seed", args.seed, "expected an integer or a comma list of integers"
        ) from None

    def progress(msg: str) -> None:
        sys.stderr.write(f"\r  {msg[:70]:70s}")
        sys.stderr.flush()

    show = progress if sys.stderr.isatty() else None
    options: dict[str, Any] = dict(
        pairs=(1 if args.retarget else 3) if args.pairs is None else args.pairs,
        seed=seeds,
        configs=configs,
        schemes=schemes,
        workers=args.workers,
        progress=show,
        draw=args.draw,
        chains=args.chains,
        chain_seed=args.chain_seed,
    )
    with quiet_stderr():  # urdfdom's own complaints while the arms load
        if args.retarget:
            doc = run_retarget_matrix(robots, **options)
        elif args.via is None:
            doc = run_matrix(robots, **options)
        else:
            doc = run_via_matrix(robots, via=args.via, **options)
    if show is not None:
        sys.stderr.write("\r" + " " * 74 + "\r")
    if args.retarget:
        print(format_retarget_matrix(doc))
    else:
        print(format_matrix(doc) if args.via is None else format_via_matrix(doc))
    if target is not None:
        save_json(doc, target)
        print(f"wrote {target}")
    return 0


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``bench``."""
    from timescale.studies.bench.arms_via import DEFAULT_VIA

    p: argparse.ArgumentParser = subparsers.add_parser(
        "bench",
        help="benchmark: time to goal vs the exact-model optimum, and compute cost",
        description="Simulate every scheme and nominal model on the paper's arm, UR5 and Panda "
        "against the exact-model optimum, and time the controller, the dynamics, the planner "
        "(vs toppra) and the simulator for 2 to 50 joints. Targets are printed, not enforced.",
    )
    p.add_argument(
        "--quick",
        action="store_true",
        help="the short version: the paper's arm and UR5, one motion each, fewer models, "
        "shorter runs (about 35 s of CPU time with Numba, 160 s without, and 4 s more for "
        "the loop section on UR5; the wall time is printed at the end)",
    )
    p.add_argument("--json", metavar="FILE", help="also write the results as JSON")
    p.add_argument(
        "--robots",
        metavar="NAMES",
        help="comma list of paper, ur5, panda, chainN (default: paper,ur5,panda + chain20,chain50 "
        "for the cost section); with --arms, robot names of 'timescale robots' or URDF files "
        "(your own arms: --robots my_arm.urdf,other.urdf)",
    )
    p.add_argument("--no-toppra", action="store_true", help="do not time toppra")
    p.add_argument(
        "--only",
        choices=["quality", "cost", "loop"],
        help="run one section only (default all three; loop: the robot loop's controller, "
        "its update cost and jittered periods)",
    )
    p.add_argument(
        "--arms",
        action="store_true",
        help="the acceptance matrix instead: every serial arm of 'timescale robots' (or "
        "--robots) and generated gear-box arms (--chains) with seeded random start/goal pairs, "
        "every scheme, the defaults of 'timescale run' and the best options; one row per run "
        "and a summary with the targets",
    )
    p.add_argument(
        "--via",
        type=int,
        nargs="?",
        const=DEFAULT_VIA,
        metavar="K",
        help="with --arms: the matrix along paths, K random via points per task inside each "
        "arm's limits (K = %(const)s when the value is left out), blended with the defaults' "
        "max_deviation; also the corners, what the blend saves against stopping at every "
        "waypoint and the planners' cost against toppra on the same paths",
    )
    p.add_argument(
        "--retarget",
        action="store_true",
        help="with --arms: the retarget matrix, each pair's goal changed at U(0.2, 0.8) × its "
        "plan's t_f to a random goal inside the limits (timescale run --retarget): arrival at "
        "the new goal, the reference's jump, the limits, the time to the new goal over the "
        "exact optimum from that state (default: off)",
    )
    p.add_argument(
        "--pairs",
        type=int,
        help="with --arms: feasible pairs per arm (default: 3; 1 with --retarget)",
    )
    p.add_argument(
        "--seed",
        default="0",
        help="with --arms: seed of the pairs, or a comma list (0,1,2): pairs per seed (default: 0)",
    )
    p.add_argument(
        "--draw",
        choices=["loguniform", "uniform"],
        default="loguniform",
        help="with --arms: motion sizes log-uniform in 2-100 %% of each joint's range, or "
        "start and goal uniform inside the limits (default: loguniform)",
    )
    p.add_argument(
        "--chains",
        type=int,
        help="with --arms: generated gear-box arms of 3-7 joints added as their own row group "
        "(default: 5, none with --robots)",
    )
    p.add_argument(
        "--chain-seed",
        type=int,
        default=0,
        help="with --arms: seed of the first generated arm (default: 0)",
    )
    p.add_argument(
        "--configs",
        help="with --arms: comma list of defaults, best (--model full --plan optimum), paper "
        "(--paper-defaults), nominal_rows (--line-rows nominal, the defaults before stop 32) "
        "(default: defaults,best; defaults with --retarget)",
    )
    p.add_argument(
        "--scheme",
        help="with --arms: all, one scheme or a comma list (default: all; time_scaling with "
        "--retarget)",
    )
    p.add_argument(
        "--workers", type=int, help="with --arms: processes (default: min(2, CPUs); 1: none)"
    )
    p.set_defaults(func=cmd_bench)
    return p
