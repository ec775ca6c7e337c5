"""``timescale robots``: the robot names that load as serial arms, and (-v) their joints."""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence
from typing import Any

import numpy as np

from timescale.cli.common import EXIT_ERROR, EXIT_OK, quiet_stderr
from timescale.exceptions import LimitError, TimescaleError


def cmd_robots(args: argparse.Namespace) -> int:
    """List the robot names that load as serial arms, with their joint count (or, with -v, a
    table of each arm's joints and limits)."""
    from timescale.model.catalogue import load_robot, resolve, robot_names

    known = robot_names()
    chosen = list(getattr(args, "names", None) or [])
    sources: dict[str, str] = {}  # what to show -> what to load (a known name or a URDF path)
    if chosen:
        for text in chosen:  # an unknown name fails here, with the closest names
            if text.casefold() == "paper":  # the paper's arm, as in run, bench and sweep
                from timescale.studies.paper import ROBOT

                text = ROBOT
            name, path = resolve(text)
            is_name = known.get(name) == str(path)
            sources[name if is_name else text] = name if is_name else str(path)
    else:
        sources = {name: name for name in known}
    rows = []
    loaded = []
    notes: dict[str, str] = {}  # robot name -> what 'run' will need (efforts of 0)
    with quiet_stderr():  # urdfdom prints its own complaints on the C stderr
        for name, source in sources.items():
            try:
                robot = load_robot(source, geometry=False)
            except LimitError as exc:  # no usable <limit effort>: still show the joints
                robot = _without_efforts(source)
                if robot is None:
                    if args.all or chosen:
                        rows.append((name, "-", f"does not load: {exc}"))
                    continue
                notes[robot.name] = (
                    f"  (as is, 'timescale run' refuses this file: {exc}; give --torque-max "
                    f"with {robot.n} values, one per joint in this order)"
                )
            except TimescaleError as exc:
                if args.all or chosen:
                    rows.append((name, "-", f"does not load: {exc}"))
                continue
            if not robot.is_serial and not (args.all or chosen):
                continue
            kind = "" if robot.is_serial else " (tree)"
            rows.append((name, str(robot.n), robot.source + kind))
            loaded.append(robot)
    failed = [r for r in rows if r[1] == "-"]
    if args.verbose:
        for k, robot in enumerate(loaded):
            if k:
                print()
            print(joint_table(robot))
            if robot.name in notes:
                print(notes[robot.name])
        for name, _, why in failed:
            if chosen:  # asked for by name: an error, as 'run' reports it
                print(f"timescale: error: {why.removeprefix('does not load: ')}", file=sys.stderr)
            else:
                print(f"\n{name}: {why}")
    else:
        width = max(len(r[0]) for r in rows) if rows else 4
        print(f"{'name':{width}s}  joints  urdf")
        for name, n, extra in rows:
            print(f"{name:{width}s}  {n:>6s}  {extra}")
    if not args.all and not chosen:
        print(
            "(serial arms only; --all lists every URDF of example-robot-data, trees included"
            + ("" if args.verbose else "; -v shows each arm's joints and limits")
            + ")"
        )
    if chosen and failed:  # a name or file asked for that does not load, as 'run' says
        return EXIT_ERROR
    return EXIT_OK


def _without_efforts(source: str) -> Any:
    """The arm of ``source`` with placeholder torque limits of 1 and its URDF efforts kept in
    :attr:`Robot.torque_max` for the table (None if it still does not load): the joints
    of a file whose efforts are all 0 can still be listed, in the order --torque-max takes."""
    import dataclasses

    from timescale.model.catalogue import load_robot

    try:
        robot = load_robot(source, geometry=False, torque_max=1.0)
    except TimescaleError:
        return None
    effort = np.array(robot.model.effortLimit, dtype=float)
    return dataclasses.replace(robot, torque_min=-effort, torque_max=effort)


def _interval(lo: float, hi: float) -> str:
    if not (math.isfinite(lo) and math.isfinite(hi)):
        return "unlimited"
    return f"[{lo:.4g}, {hi:.4g}]"


def _effort(tmin: float, tmax: float) -> str:
    if math.isclose(-tmin, tmax, rel_tol=1e-9):
        return f"±{tmax:.4g}"
    return f"[{tmin:.4g}, {tmax:.4g}]"


def _velocity(robot: Any) -> np.ndarray:
    """q̇_max per joint [rad/s or m/s]: the robot's own (when it has them) or the URDF's."""
    vmax = getattr(robot, "velocity_max", None)
    if vmax is None:
        vmax = robot.model.velocityLimit
    return np.asarray(vmax, dtype=float).reshape(-1)


def _table(header: Sequence[str], rows: Sequence[Sequence[str]], indent: str = "  ") -> list[str]:
    """Left-aligned text columns, two spaces apart."""
    widths = [max(len(h), *(len(r[c]) for r in rows)) for c, h in enumerate(header)]
    out = []
    for line in (header, *rows):
        out.append(indent + "  ".join(f"{x:{w}s}" for x, w in zip(line, widths, strict=True)))
    return [line.rstrip() for line in out]


def joint_table(robot: Any) -> str:
    """Per joint of ``robot``, in the order --goal/--start take them: kind, position range,
    velocity limit, effort (torque) limit, viscous and Coulomb friction, with units."""
    vmax = _velocity(robot)
    lines = [f"{robot.name}: {robot.n} joints, {robot.source}"]
    header = (
        "#",
        "joint",
        "type",
        "position [rad]",
        "velocity [rad/s]",
        "effort [N m]",
        "viscous [N m s/rad]",
        "Coulomb [N m]",
    )
    rows = []
    for i, name in enumerate(robot.joint_names):
        v = vmax[i] if i < vmax.size else math.nan
        rows.append(
            (
                f"q{i + 1}",
                name,
                robot.joint_kinds[i],
                _interval(float(robot.q_lower[i]), float(robot.q_upper[i])),
                f"{v:.4g}" if math.isfinite(v) and v > 0 else "none",
                _effort(float(robot.torque_min[i]), float(robot.torque_max[i])),
                f"{robot.viscous[i]:.4g}",
                f"{robot.coulomb[i]:.4g}",
            )
        )
    lines += _table(header, rows)
    if "prismatic" in robot.joint_kinds:
        lines.append("  (prismatic joints: m, m/s, N, N s/m, N)")
    if robot.locked:
        locked = ", ".join(f"{k} = {v:g}" for k, v in robot.locked.items())
        lines.append(f"  locked: {locked}")
    return "\n".join(lines)


def add_parser(sub: Any) -> None:
    """Register ``robots``."""
    r = sub.add_parser(
        "robots",
        help="list the robot names that load, with their joint count (-v: joints and limits)",
        description="List the robot names 'timescale run' accepts (this project's robots/ "
        "first, then the example-robot-data package) that load as serial arms, with their "
        "number of controlled joints and their URDF; with -v, a table per arm of its joints in "
        "the order --goal/--start take them, with position, velocity and effort limits and "
        "viscous and Coulomb friction.",
    )
    r.add_argument(
        "names",
        nargs="*",
        metavar="ROBOT",
        help="only these robots (names or URDF paths; default: every serial arm)",
    )
    r.add_argument(
        "--all", action="store_true", help="also list the names that do not load, and why"
    )
    r.add_argument(
        "--verbose",
        "-v",
        action="store_true",
        help="a table of each arm's joints: position [rad], velocity [rad/s], effort [N m] "
        "limits, viscous [N m s/rad] and Coulomb [N m] friction",
    )
    r.set_defaults(func=cmd_robots)
