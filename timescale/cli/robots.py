"""``timescale robots``: the robot names that load as serial arms."""

from __future__ import annotations

import argparse
from typing import Any

from timescale.cli.common import EXIT_OK, quiet_stderr
from timescale.exceptions import TimescaleError


def cmd_robots(args: argparse.Namespace) -> int:
    """List the robot names that load as serial arms, with their joint count."""
    from timescale.model.robot import load_robot, robot_names

    rows = []
    with quiet_stderr():  # urdfdom prints its own complaints on the C stderr
        for name, path in robot_names().items():
            try:
                robot = load_robot(name, geometry=False)
            except TimescaleError as exc:
                if args.all:
                    rows.append((name, "-", f"does not load: {exc}"))
                continue
            if not robot.is_serial and not args.all:
                continue
            kind = "" if robot.is_serial else " (tree)"
            extra = ", ".join(robot.joint_names) if args.verbose else path
            rows.append((name, str(robot.n), extra + kind))
    width = max(len(r[0]) for r in rows) if rows else 4
    print(f"{'name':{width}s}  joints  {'joint names' if args.verbose else 'urdf'}")
    for name, n, extra in rows:
        print(f"{name:{width}s}  {n:>6s}  {extra}")
    if not args.all:
        print("(serial arms only; --all lists every URDF of example-robot-data, trees included)")
    return EXIT_OK


def add_parser(sub: Any) -> None:
    """Register ``robots``."""
    r = sub.add_parser(
        "robots",
        help="list the robot names that load, with their joint count",
        description="List the robot names 'timescale run' accepts (this project's robots/ "
        "first, then the example-robot-data package) that load as serial arms, with their "
        "number of controlled joints and their URDF (or, with -v, the joint names in the order "
        "--goal/--start take them).",
    )
    r.add_argument(
        "--all", action="store_true", help="also list the names that do not load, and why"
    )
    r.add_argument(
        "--verbose", "-v", action="store_true", help="show joint names instead of the URDF path"
    )
    r.set_defaults(func=cmd_robots)
