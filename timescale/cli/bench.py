"""``timescale bench``: motion quality against the exact optimum, and compute cost ratios."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from timescale.studies.bench import bench_arm, format_bench, run_bench


def cmd_bench(args: argparse.Namespace) -> int:
    """``timescale bench``: run, print the tables, write --json."""
    from timescale.sim.result import check_writable, save_json

    target = check_writable(args.json) if args.json else None
    robots = None
    if args.robots:
        robots = [r.strip() for r in args.robots.split(",") if r.strip()]
        for r in robots:
            bench_arm(r)  # fail fast on a bad name
    sections = ("quality", "cost") if args.only is None else (args.only,)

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


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``bench``."""
    p: argparse.ArgumentParser = subparsers.add_parser(
        "bench",
        help="benchmark: time to goal vs the exact-model optimum, and compute cost",
        description="Simulate every scheme and nominal model on the paper's arm, UR5 and Panda "
        "against the exact-model optimum, and time the controller, the dynamics, the planner "
        "(vs toppra) and the simulator for 2 to 50 joints. Targets are printed, not enforced.",
    )
    p.add_argument("--quick", action="store_true", help="the short version (under a minute)")
    p.add_argument("--json", metavar="FILE", help="also write the results as JSON")
    p.add_argument(
        "--robots",
        metavar="NAMES",
        help="comma list of paper, ur5, panda, chainN (default: paper,ur5,panda + chain20,chain50 "
        "for the cost section)",
    )
    p.add_argument("--no-toppra", action="store_true", help="do not time toppra")
    p.add_argument(
        "--only", choices=["quality", "cost"], help="run one section only (default both)"
    )
    p.set_defaults(func=cmd_bench)
    return p
