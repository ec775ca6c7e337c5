"""``timescale run``: plan and simulate one point-to-point motion."""

from __future__ import annotations

import argparse
import math
import sys
import time
from typing import Any

from timescale.cli.common import (
    EXIT_OK,
    add_optimum,
    add_output_options,
    add_plant_option,
    floats,
    outputs,
    print_summary,
    progress,
    scalar,
    view,
    write_outputs,
)
from timescale.exceptions import SettingsError


def _task_from_args(args: argparse.Namespace) -> Any:
    from timescale.control import Gains
    from timescale.experiment import Task, parse_schemes
    from timescale.model.robot import STANDARD_GRAVITY, load_robot

    joints = [j.strip() for j in args.joints.split(",")] if args.joints else None
    locked: dict[str, float] = {}
    for item in args.lock or []:
        key, sep, val = item.partition("=")
        if not sep:
            raise SettingsError("--lock", item, "expected NAME=VALUE")
        v = scalar("--lock", val)
        assert v is not None
        locked[key.strip()] = v
    gravity = STANDARD_GRAVITY if args.gravity is None else args.gravity
    robot = load_robot(
        args.robot,
        joints=joints,
        locked=locked,
        torque_min=floats("--torque-min", args.torque_min),
        torque_max=floats("--torque-max", args.torque_max),
        gravity=gravity,
        geometry=bool(args.html or args.view),
    )
    goal = floats("--goal", args.goal)
    assert goal is not None  # cmd_run checked it was given
    parsed_start = floats("--start", args.start)
    start = robot.neutral() if parsed_start is None else parsed_start
    m_hat = floats("--nominal-inertia", args.nominal_inertia)
    gains = None
    kp, kv = floats("--kp", args.kp), floats("--kv", args.kv)
    internal = {
        k: v
        for k, v in (
            ("kpc", scalar("--kpc", args.kpc)),
            ("kvc", scalar("--kvc", args.kvc)),
            ("alpha", scalar("--alpha", args.alpha)),
        )
        if v is not None
    }
    if kp is not None or kv is not None or internal:
        if kp is None or kv is None:
            from timescale.experiment import prepare

            base = prepare(Task(robot, start, goal, nominal_inertia=m_hat))[2]
            kp = base.kp if kp is None else kp
            kv = base.kv if kv is None else kv
        gains = Gains(kp, kv, **internal)
    for option, value in (("--dt", args.dt), ("--duration", args.duration), ("--rate", args.rate)):
        if value is not None and not (math.isfinite(value) and value > 0):
            raise SettingsError(option, value, "must be positive")
    from timescale.control.arrival import parse_arrival

    return Task(
        robot=robot,
        start=start,
        goal=goal,
        arrival=parse_arrival(getattr(args, "arrival", None)),
        schemes=parse_schemes(args.scheme),
        nominal_inertia=m_hat,
        gains=gains,
        model=args.model,
        model_friction=args.model_friction,
        plan=args.plan,
        dt=args.dt if args.dt is not None else 1e-4,
        rate=args.rate,
        duration=args.duration,
        goal_tol=args.goal_tol,
        plant=args.plant,
    )


def cmd_run(args: argparse.Namespace) -> int:
    """Plan and simulate one point-to-point motion."""
    from timescale.experiment import run

    if args.goal is None:
        raise SettingsError("--goal", None, "give the goal configuration, comma-separated")
    paths = outputs(args, ("json", "npz", "csv", "plot", "html"))
    task = _task_from_args(args)
    t0 = time.perf_counter()
    interactive = sys.stderr.isatty() and not args.quiet
    report = run(task, progress=progress(interactive))
    if not args.no_optimum:
        add_optimum(report)
    if not args.quiet:
        print_summary(report.summary)
        print(f"({time.perf_counter() - t0:.1f} s wall)")
    write_outputs(report, paths, quiet=args.quiet, interactive=interactive)
    if "html" in paths and not args.quiet:
        print(f"open {paths['html'].resolve().as_uri()} in a browser to watch")
    if args.view:
        view(report)
    return EXIT_OK


def add_parser(sub: Any) -> None:
    """Register ``run``."""
    run = sub.add_parser(
        "run",
        help="plan and simulate one motion",
        description="Plan the nominal time-optimal straight-line motion from --start to --goal "
        "under the torque limits and simulate the chosen schemes on the true arm (URDF dynamics "
        "and friction); print a short summary, and write the files asked for. Joint values are "
        "comma-separated, in the joint order of 'timescale robots -v', in rad (m for prismatic "
        "joints); 'pi/4'-style values are accepted. Per-joint options take one value per joint "
        "or one value for all.",
    )
    run.add_argument(
        "robot", metavar="ROBOT", help="a robot name (see 'timescale robots') or a URDF file path"
    )
    run.add_argument(
        "--goal",
        metavar="Q",
        help="goal configuration [rad or m], one value per joint, e.g. 'pi/4,0.5' (required)",
    )
    run.add_argument(
        "--start",
        metavar="Q",
        help="start configuration [rad or m], one value per joint (default: zero, clipped "
        "into the joint limits)",
    )
    run.add_argument(
        "--joints",
        metavar="NAMES",
        help="comma-separated names of the controlled joints of a larger model; the others "
        "are locked (default: every joint but gripper fingers)",
    )
    run.add_argument(
        "--lock",
        metavar="NAME=VALUE",
        action="append",
        help="value of a locked joint [rad or m] (repeatable; default: 0, clipped into its limits)",
    )
    run.add_argument(
        "--scheme",
        default="time_scaling",
        help="time_scaling | dahl_nielsen | tracking | all, or a comma list (default: time_scaling)",
    )
    run.add_argument(
        "--model",
        default="diagonal",
        choices=["diagonal", "diagonal+gravity", "full"],
        help="the controller's nominal model (default: diagonal, the paper's)",
    )
    run.add_argument(
        "--plan",
        default="nominal",
        choices=["nominal", "optimum"],
        help="s(t) to follow: nominal (the paper's bang-bang plan of the nominal model) or "
        "optimum (the exact-model time optimum along the line, for tracking and time_scaling; "
        "dahl_nielsen keeps the nominal plan) (default: nominal)",
    )
    run.add_argument(
        "--model-friction",
        action="store_true",
        help="add the URDF friction to the feedforward of diagonal+gravity/full",
    )
    run.add_argument(
        "--arrival",
        nargs="?",
        const="default",
        metavar="PARTS",
        help="time_scaling's arrival option: 'default' (friction,damping,terminal; also what "
        "--arrival alone means), 'all' (adds integral), or a comma list of friction, damping, "
        "integral, terminal, online (default: off, the paper's controller)",
    )
    run.add_argument(
        "--torque-max",
        metavar="TAU",
        help="torque limit τ_max [N m, N for prismatic joints] (default: the URDF effort)",
    )
    run.add_argument(
        "--torque-min", metavar="TAU", help="lower torque limit τ_min [N m] (default: -τ_max)"
    )
    run.add_argument(
        "--nominal-inertia",
        metavar="M",
        help="nominal inertias m̂ [kg m², kg for prismatic joints] (default: the max of the "
        "diagonal of M(q) along the line)",
    )
    run.add_argument(
        "--kp", metavar="K", help="PD gains k_p [N m/rad] (default: m̂ ω², ω = 40 rad/s)"
    )
    run.add_argument(
        "--kv", metavar="K", help="PD gains k_v [N m s/rad] (default: 2 m̂ ω, critical damping)"
    )
    run.add_argument(
        "--kpc", metavar="K", help="time scaling's k_pc [1/s²], eq. (35) (default: 2500)"
    )
    run.add_argument(
        "--kvc", metavar="K", help="time scaling's k_vc [1/s], eq. (35) (default: 100)"
    )
    run.add_argument(
        "--alpha", metavar="A", help="Dahl–Nielsen's α [1/rad], eq. (41) (default: 5000)"
    )
    run.add_argument(
        "--gravity", type=float, metavar="G", help="gravity along -z [m/s²] (default: 9.81)"
    )
    run.add_argument(
        "--dt", type=float, metavar="S", help="RK4 integration step [s] (default: 1e-4)"
    )
    run.add_argument(
        "--rate",
        type=float,
        metavar="HZ",
        help="sampled control rate [Hz] with zero-order hold (default: continuous control)",
    )
    run.add_argument(
        "--duration",
        type=float,
        metavar="S",
        help="simulated time [s] (default: max(1, 2.5 t_f), t_f the planned duration)",
    )
    run.add_argument(
        "--goal-tol",
        type=float,
        default=1e-3,
        metavar="TOL",
        help="goal band [rad or m]: time to goal is when every joint stays within it "
        "(default: 1e-3)",
    )
    add_plant_option(run)
    add_output_options(run)
    run.set_defaults(func=cmd_run)
