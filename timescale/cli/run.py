"""``timescale run``: plan and simulate one point-to-point motion."""

from __future__ import annotations

import argparse
import math
import sys
import time
from typing import Any

import numpy as np

from timescale.cli.common import (
    EXIT_NOT_ARRIVED,
    EXIT_OK,
    add_optimum,
    add_output_options,
    add_plant_option,
    closing_line,
    floats,
    outputs,
    print_summary,
    progress,
    scalar,
    verdict_lines,
    view,
    write_outputs,
)
from timescale.exceptions import SettingsError


def _task_from_args(args: argparse.Namespace) -> Any:
    from timescale.control import Gains
    from timescale.control.arrival import parse_arrival
    from timescale.experiment import DEFAULT_DT, DEFAULT_MODEL, Task, parse_schemes
    from timescale.model.catalogue import load_robot
    from timescale.model.robot import STANDARD_GRAVITY

    joints = [j.strip() for j in args.joints.split(",")] if args.joints else None
    locked: dict[str, float] = {}
    for item in args.lock or []:
        key, sep, val = item.partition("=")
        if not sep:
            raise SettingsError("--lock", item, "expected NAME=VALUE")
        v = scalar("--lock", val)
        assert v is not None
        locked[key.strip()] = v
    is_paper = _is_paper(args.robot)
    if is_paper:  # the Section 6 task; every option still overrides
        from timescale.studies import paper

        gravity = paper.GRAVITY if args.gravity is None else args.gravity
    else:
        gravity = STANDARD_GRAVITY if args.gravity is None else args.gravity
    robot = load_robot(
        paper.ROBOT if is_paper else args.robot,
        joints=joints,
        locked=locked,
        torque_min=floats("--torque-min", args.torque_min),
        torque_max=floats("--torque-max", args.torque_max),
        gravity=gravity,
        geometry=bool(args.html or args.view),
    )
    goal = floats("--goal", args.goal)
    parsed_start = floats("--start", args.start)
    via = _via_points(args.via)
    if args.waypoints is not None:
        from timescale.plan.waypoints import load_waypoints

        for option, value in (("--start", args.start), ("--goal", args.goal), ("--via", args.via)):
            if value is not None:
                raise SettingsError(
                    option, value, "give the waypoints either in --waypoints FILE or as options"
                )
        points = load_waypoints(args.waypoints, tuple(robot.joint_names))
        if points.shape[0] < 2:
            raise SettingsError(
                "--waypoints", args.waypoints, "the file needs at least two waypoints"
            )
        parsed_start, goal, via = points[0], points[-1], list(points[1:-1])
    m_hat = floats("--nominal-inertia", args.nominal_inertia)
    if is_paper:
        goal = np.array(paper.GOAL) if goal is None else goal
        parsed_start = np.array(paper.START) if parsed_start is None else parsed_start
        m_hat = np.array(paper.NOMINAL_INERTIA) if m_hat is None else m_hat
    assert goal is not None  # cmd_run checked it was given
    start = robot.neutral() if parsed_start is None else parsed_start
    paper_mode = is_paper or bool(getattr(args, "paper_defaults", False))
    rule = args.gains or ("paper" if is_paper else "bandwidth" if paper_mode else "arm")
    gains = Gains.paper(robot.n) if rule == "paper" else None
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
    velocity_scale = scalar("--velocity-scale", args.velocity_scale)
    if velocity_scale is not None and not (0 < velocity_scale <= 1):  # NaN too
        raise SettingsError("--velocity-scale", velocity_scale, "must be in (0, 1]")
    margin = scalar("--optimum-margin", args.optimum_margin)
    if margin is not None and not (0 <= margin < 1):  # NaN too
        raise SettingsError("--optimum-margin", margin, "must be in [0, 1)")
    settings: dict[str, Any] = {
        "model": args.model or ("diagonal" if paper_mode else DEFAULT_MODEL),
        "arrival": parse_arrival(args.arrival or ("off" if paper_mode else "default")),
        "gain_rule": "bandwidth" if rule == "paper" else rule,
        "derived_limits": not paper_mode,
        "model_friction": args.model_friction,
        "plan": args.plan,
        "line_rows": args.line_rows or ("nominal" if paper_mode else "both"),
        "dt": args.dt if args.dt is not None else (DEFAULT_DT if paper_mode else None),
        "rate": args.rate,
        "goal_tol": args.goal_tol,
        "velocity_max": _limit_values("--velocity-max", args.velocity_max, robot.n),
        "accel_max": _limit_values("--accel-max", args.accel_max, robot.n),
        "velocity_scale": 1.0 if velocity_scale is None else velocity_scale,
        "plant": args.plant,
        "via": via,
        "path": args.path,
        "start_velocity": floats("--start-velocity", args.start_velocity),
    }
    deviation = floats("--max-deviation", args.max_deviation)
    # a retarget's via points (T:Q1;…;GOAL) make corners too (a moving start's path is a blend)
    retarget_via = any(";" in item.partition(":")[2] for item in args.retarget or [])
    if deviation is not None and (not (via or retarget_via) or args.path == "spline"):
        raise SettingsError(
            "--max-deviation",
            args.max_deviation,
            "only a blended path has corners: give via points (--via, --waypoints or "
            "--retarget T:Q1;…;GOAL) and --path blend",
        )
    if deviation is not None:
        settings["max_deviation"] = deviation if deviation.size > 1 else float(deviation[0])
    if margin is not None:
        settings["optimum_margin"] = margin
    if kp is not None or kv is not None or internal:
        if kp is None or kv is None:
            from timescale.experiment import prepare

            base = gains or prepare(Task(robot, start, goal, nominal_inertia=m_hat, **settings))[2]
            kp = base.kp if kp is None else kp
            kv = base.kv if kv is None else kv
        gains = Gains(kp, kv, **internal)
    for option, value in (("--dt", args.dt), ("--duration", args.duration), ("--rate", args.rate)):
        if value is not None and not (math.isfinite(value) and value > 0):
            raise SettingsError(option, value, "must be positive")
    return Task(
        robot=robot,
        start=start,
        goal=goal,
        schemes=parse_schemes(args.scheme),
        nominal_inertia=m_hat,
        gains=gains,
        duration=paper.DURATION if is_paper and args.duration is None else args.duration,
        **settings,
    )


def _via_points(text: str | None) -> list[np.ndarray]:
    """``--via "Q1;Q2;…"``: the via points, each comma-separated like ``--goal``."""
    if text is None:
        return []
    out = []
    for k, item in enumerate(text.split(";")):
        if not item.strip():
            raise SettingsError("--via", text, f"via point {k + 1} is empty")
        q = floats(f"--via (point {k + 1})", item.strip())
        assert q is not None
        out.append(q)
    return out


def _retargets(items: list[str] | None) -> list[Any]:
    """``--retarget T:GOAL`` or ``T:Q1;Q2;GOAL`` (repeatable): the retargets as typed, T [s]
    and the configurations ';'-separated like ``--via``, each comma-separated like ``--goal``:
    the last is the goal, those before it via points; checked against the task by
    :func:`timescale.experiment.check_retargets`."""
    from timescale.experiment import Retarget

    out = []
    for k, item in enumerate(items or [], start=1):
        when, sep, points = item.partition(":")
        if not sep or not when.strip() or not points.strip():
            raise SettingsError(
                f"--retarget {k}",
                item,
                "expected T:GOAL or T:Q1;…;GOAL, e.g. '0.2:pi/4,0' (T in s, GOAL like --goal, "
                "via points before it like --via)",
            )
        t = scalar(f"--retarget {k} time", when.strip())
        configs = points.split(";")
        for j, text in enumerate(configs, start=1):
            if not text.strip():
                what = "the goal" if j == len(configs) else f"via point {j}"
                raise SettingsError(f"--retarget {k}", item, f"{what} is empty")
        q = floats(f"--retarget {k} goal", configs[-1].strip())
        via = tuple(
            floats(f"--retarget {k} via point {j}", text.strip())
            for j, text in enumerate(configs[:-1], start=1)
        )
        assert t is not None and q is not None
        out.append(Retarget(t, q, via))  # type: ignore[arg-type]
    return out


def _speed_factors(items: list[str] | None) -> list[Any]:
    """``--speed-factor T:F`` (repeatable): from T [s] the operator's set point is F ∈ [0, 1];
    checked against the task by :func:`timescale.experiment.runs.check_speed_factors`."""
    from timescale.experiment.runs import SpeedFactor

    out = []
    for k, item in enumerate(items or [], start=1):
        when, sep, factor = item.partition(":")
        if not sep or not when.strip() or not factor.strip():
            raise SettingsError(
                f"--speed-factor {k}",
                item,
                "expected T:F, e.g. '0.2:0' (pause at 0.2 s) or '0.6:1' (resume; T in s, F in [0, 1])",
            )
        t = scalar(f"--speed-factor {k} time", when.strip())
        f = scalar(f"--speed-factor {k} factor", factor.strip())
        assert t is not None and f is not None
        out.append(SpeedFactor(t, f))
    return out


def _limit_values(option: str, text: str | None, n: int) -> Any:
    """A per-joint limit option: one value or n values, each positive or inf; else SettingsError
    naming the option (the values are checked again, per joint, by the task's Limits)."""
    values = floats(option, text)
    if values is None:
        return None
    if values.size not in (1, n):
        raise SettingsError(option, text, f"expected 1 value or {n} (one per joint)")
    for x in values:
        if not x > 0:  # NaN too
            raise SettingsError(option, text, "limits must be positive (inf: no limit)")
    return values if values.size > 1 else float(values[0])


def cmd_run(args: argparse.Namespace) -> int:
    """Plan and simulate one motion: the plan first (before the wait), then the summary, the
    verdicts, the files, the two times and one closing line."""
    from timescale.experiment import check_retargets, run, run_retargeted
    from timescale.experiment.runs import check_speed_factors

    started = time.perf_counter()
    if args.goal is None and args.waypoints is None and not _is_paper(args.robot):
        raise SettingsError(
            "--goal",
            None,
            "give the goal configuration, comma-separated, one value per joint in the order "
            f"'timescale robots -v {args.robot}' lists them",
        )
    rate = args.trajectory_rate
    if not (math.isfinite(rate) and rate > 0):
        raise SettingsError("--trajectory-rate", rate, "the sampling rate [Hz] must be positive")
    paths = outputs(args, ("trajectory", "json", "npz", "csv", "plot", "html"))
    task = _task_from_args(args)
    retargets = check_retargets(task, _retargets(args.retarget), "--retarget")
    factors = check_speed_factors(
        task, _speed_factors(args.speed_factor), retargets, "--speed-factor"
    )
    if not args.quiet:
        for line in plan_preview(task, retargets, factors):
            print(line)
        sys.stdout.flush()  # seen before the wait, also through a pipe
    interactive = sys.stderr.isatty() and not args.quiet
    t0 = time.perf_counter()
    shown = progress(interactive)
    report = (
        run_retargeted(task, retargets, shown, factors)
        if retargets or factors
        else run(task, progress=shown)
    )
    if not args.no_optimum:
        add_optimum(report)
    simulated = time.perf_counter() - t0
    if not args.quiet:
        print_summary(report.summary)
    for line in verdict_lines(report.summary):  # the verdict, also when --quiet
        print(line, file=sys.stdout if not args.quiet else sys.stderr)
    t1 = time.perf_counter()
    write_outputs(report, paths, args.quiet, interactive, trajectory_rate=rate)
    writing = time.perf_counter() - t1
    if not args.quiet:
        if "html" in paths:
            print(f"open {paths['html'].resolve().as_uri()} in a browser to watch")
        files = f"{len(paths)} file{'s' * (len(paths) > 1)}"
        print(
            f"({simulated:.1f} s simulating"
            + (f", {writing:.1f} s writing {files}" if paths else "")
            + f"; {time.perf_counter() - started:.1f} s wall in all, loading included)"
        )
        print(closing_line(report.summary))
    if args.view:
        view(report)
    missed = [s for s, b in report.summary["schemes"].items() if not b["arrived"]]
    if missed and args.require_arrival:
        return EXIT_NOT_ARRIVED
    return EXIT_OK


def plan_preview(task: Any, retargets: Any = (), factors: Any = ()) -> list[str]:
    """What ``run`` prints before it simulates: the plan's t_f, the limits it obeys and the
    joints whose limits cap it (so that a slow motion explains itself before the wait); with
    ``retargets`` (:class:`timescale.experiment.Retarget`), when the goal changes; with
    ``factors`` (:class:`timescale.experiment.runs.SpeedFactor`), when the speed factor does."""
    from timescale.experiment import default_duration, prepare, task_limits
    from timescale.plan.bang_bang import acceleration_bounds
    from timescale.plan.path import LinePath

    plan, m_hat, _ = prepare(task)
    names = task.robot.joint_names
    lim = plan.limits
    duration = default_duration(plan) if task.duration is None else task.duration
    info = plan.summary()
    followed = (
        "; the schemes follow the exact-model optimum along the line instead "
        "(--plan optimum, computed next)"
        if task.plan == "optimum"
        else f"; simulating {duration:.4g} s"
        if not retargets and not factors
        else ""
    )
    model = (  # along a path the defaults plan with the URDF's rows (line_plan.plan_path)
        "the URDF model, a share of each torque limit left to feedback"
        if info.get("rows") == "urdf"
        else "the nominal model m̂ and the URDF model at once"
        if info.get("rows") == "both"
        else "the nominal model m̂"
    )
    lines = [
        f"plan: t_f = {plan.duration:.4f} s ({info.get('profile', 'plan')} for {model}){followed}"
    ]
    for r in retargets:  # each new plan is made when its time comes, from the reference there
        through = "".join(f" via {np.array2string(q, precision=4, separator=', ')}" for q in r.via)
        lines.append(
            f"  retarget at {r.time:g} s to {np.array2string(r.goal, precision=4, separator=', ')}"
            f"{through} (re-planned from the reference's state then)"
        )
    for c in factors:
        lines.append(
            f"  speed factor {c.factor:g} from {c.time:g} s (f follows at the loop's rate limit)"
        )
    if not isinstance(plan.path, LinePath):  # the waypoints and the path's corners
        path = plan.path
        corners = path.summary().get("corners", [])
        lines.append(
            f"  along a {path.kind} path through {len(corners) + 2} waypoints, "
            f"{path.length:.4g} rad long"
        )
        return lines
    a = np.asarray(plan.path.a, dtype=float)
    if lim is None or not np.any(a != 0):
        return lines
    unit = ["rad" if k == "revolute" else "m" for k in task.robot.joint_kinds]

    def own_bound(i: int, accel: bool) -> tuple[float, float]:
        """(s̈^min, s̈^max) of joint i alone: the one law of acceleration_bounds, one joint."""
        only = np.where(np.arange(a.size) == i, a, 0.0)
        cap = np.asarray(lim.accel_max, dtype=float) if accel else None
        return acceleration_bounds(only, m_hat, lim.torque_min, lim.torque_max, cap)

    moving = [i for i in range(a.size) if a[i] != 0]
    sides: dict[str, list[str]] = {}
    for side, k in (("accelerating", 1), ("braking", 0)):
        bounds = {i: abs(own_bound(i, True)[k]) for i in moving}
        i = min(bounds, key=bounds.__getitem__)
        by_torque = math.isclose(abs(own_bound(i, False)[k]), bounds[i], rel_tol=1e-12)
        what = (
            f"{names[i]}'s torque [{lim.torque_min[i]:.4g}, {lim.torque_max[i]:.4g}] N m"
            if by_torque
            else f"{names[i]}'s acceleration limit {lim.accel_max[i]:.4g} {unit[i]}/s²"
        )
        sides.setdefault(what, []).append(side)
    caps = [f"{' and '.join(side)} by {what}" for what, side in sides.items()]
    joint = info.get("velocity_limited_by")
    if info.get("t_coast", 0.0) and joint in names:
        i = names.index(joint)
        own = float(task_limits(task).velocity_max[i])
        planned = float(lim.velocity_max[i])
        caps.append(
            f"coasting {info['t_coast']:.4g} s at {joint}'s velocity limit {planned:.4g} "
            f"{unit[i]}/s"
            + (
                f" (lowered from {own:.4g} by the friction speed, see below)"
                if planned < own * (1 - 1e-12)
                else ""
            )
        )
    lines.append("  capped " + "; ".join(caps))
    return lines


def _is_paper(robot: str) -> bool:
    """The name 'paper': the Section 6 task (its arm, g, start, goal, m̂ and gains)."""
    return robot.casefold() == "paper"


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
        "robot",
        metavar="ROBOT",
        help="a robot name (see 'timescale robots'), a URDF file path, or 'paper': the paper's "
        "Section 6 task (its arm, g = 9.8, start, goal, m̂ = (2.0, 0.1) and gains (37), in the "
        "paper's configuration; each option still overrides)",
    )
    run.add_argument(
        "--goal",
        metavar="Q",
        help="goal configuration [rad or m], one value per joint, e.g. 'pi/4,0.5' (required, "
        "except for 'paper': its goal)",
    )
    run.add_argument(
        "--via",
        metavar="Q1;Q2",
        help="via points [rad or m] between --start and --goal, ';'-separated, each "
        "comma-separated like --goal, e.g. '0.5,0;pi/4,0.2' (the path through them: --path; "
        "default: none, the straight line)",
    )
    run.add_argument(
        "--waypoints",
        metavar="FILE",
        help="all waypoints, start and goal included, from a file instead of --start/--via/"
        "--goal: CSV (one configuration per line, optional header of joint names) or JSON (a "
        'list of lists, or {"joint_names": [...], "points": [[...], ...]}); default: none',
    )
    run.add_argument(
        "--path",
        choices=("blend", "spline", "line"),
        help="the path through the waypoints: 'blend' (default with via points: straight "
        "segments, each corner blended by a circular arc within --max-deviation of its "
        "waypoint), 'spline' (a cubic spline through them), 'line' (straight segments, "
        "stopping at each waypoint; without via points the straight line of eq. (5))",
    )
    run.add_argument(
        "--max-deviation",
        metavar="R",
        help="how far a blended corner may pass from its waypoint [rad]: one value, or one per "
        "corner (0: stop there); default 0.1",
    )
    run.add_argument(
        "--start",
        metavar="Q",
        help="start configuration [rad or m], one value per joint (default: zero, clipped "
        "into the joint limits)",
    )
    run.add_argument(
        "--start-velocity",
        metavar="V",
        help="start while moving: the joint velocities at the start [rad/s or m/s], one value "
        "per joint (the path leaves the start along them; default: at rest)",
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
        choices=["diagonal", "diagonal+gravity", "full"],
        help="the controller's nominal model: diagonal (the paper's m̂ only), diagonal+gravity "
        "(m̂ plus the URDF's gravity) or full (inverse dynamics) (default: diagonal+gravity)",
    )
    run.add_argument(
        "--paper-defaults",
        action="store_true",
        help="the paper's configuration instead of the defaults: --model diagonal --arrival off "
        "--gains bandwidth --dt 1e-4 and the plan under the URDF's own limits only (no friction "
        "speed or following acceleration); each still overridable",
    )
    run.add_argument(
        "--gains",
        choices=["arm", "bandwidth", "paper"],
        help="gain rule when --kp/--kv are not given: arm (k_p = max(m̂ ω², f_C/(0.5 goal_tol)) "
        "within the actuator and step bounds, k_v critical; README), bandwidth (k_p = m̂ ω², "
        "k_v = 2 m̂ ω, ω = 40 rad/s) or paper (k_p = 4000, k_v = 10, eq. (37)) (default: arm)",
    )
    run.add_argument(
        "--require-arrival",
        action="store_true",
        help="exit with status 3 if a selected scheme does not end at rest (|q̇| ≤ 1e-3) within "
        "--goal-tol of the goal",
    )
    run.add_argument(
        "--plan",
        default="nominal",
        choices=["nominal", "optimum"],
        help="s(t) to follow: nominal (the paper's bang-bang plan of the nominal model) or "
        "optimum (the exact-model time optimum along the line; dahl_nielsen's velocity profile "
        "too) (default: nominal)",
    )
    run.add_argument(
        "--line-rows",
        default=None,
        choices=["nominal", "both"],
        help="the torque rows of the nominal plan on a straight line: nominal (the nominal "
        "model's, m̂ a s̈ + ĝ + friction) or both (those and the URDF's own, M(q) a s̈ + "
        "C(q, a) a ṡ² + g + friction, at once: a plan the arm itself can follow, for arms "
        "whose coupling the nominal model leaves out; the default since stop 32) (default: both; "
        "nominal with --paper-defaults or for 'paper')",
    )
    run.add_argument(
        "--optimum-margin",
        default=None,
        metavar="F",
        help="the share of the torque left after gravity and Coulomb friction that the "
        "followed optimum (--plan optimum) and the plan along a path leave to feedback, "
        "0 <= F < 1 (default: 0.02; the controllers keep the full limits)",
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
        help="the arrival stage: 'default' (friction,damping,terminal; also what --arrival "
        "alone means), 'all' (adds integral), 'off' (the paper's controller), or a comma list of "
        "friction, damping, integral, terminal, online; friction and damping join every "
        "scheme, the others time_scaling only (default: the 'default' parts; with "
        "--paper-defaults or for 'paper': off)",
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
        "--velocity-max",
        metavar="V",
        help="joint velocity limits [rad/s, m/s for prismatic joints], one value or one per "
        "joint; 'inf' for none (default: the URDF <limit velocity>; velocity=\"0\" there "
        "means none, with a notice)",
    )
    run.add_argument(
        "--accel-max",
        metavar="A",
        help="joint acceleration limits [rad/s², m/s²], one value or one per joint "
        "(default: none; URDF has no such tag)",
    )
    run.add_argument(
        "--velocity-scale",
        metavar="F",
        help="speed override 0 < F <= 1: the velocity limits used are F times the above, as on "
        "an industrial controller (default: 1)",
    )
    run.add_argument(
        "--nominal-inertia",
        metavar="M",
        help="nominal inertias m̂ [kg m², kg for prismatic joints] (default: the max of the "
        "diagonal of M(q) along the line)",
    )
    run.add_argument("--kp", metavar="K", help="PD gains k_p [N m/rad] (default: --gains)")
    run.add_argument("--kv", metavar="K", help="PD gains k_v [N m s/rad] (default: --gains)")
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
        "--dt",
        type=float,
        metavar="S",
        help="RK4 integration step [s] (default: 1e-4, or less where the closed loop needs it)",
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
    run.add_argument(
        "--retarget",
        metavar="T:GOAL",
        action="append",
        help="at time T [s] of the run the goal becomes GOAL (comma-separated like --goal, "
        "e.g. '0.2:pi/4,0'); 'T:Q1;Q2;GOAL' goes there through via points Q1, Q2 (like --via; "
        "the path as --path and --max-deviation say, a blend from a moving reference); the "
        "controller re-plans from its reference's position and velocity there, which go on "
        "without a jump (repeatable, in increasing T; the run lasts to the last T plus "
        "max(1, 2.5 t_f) of its plan unless --duration; default: none)",
    )
    run.add_argument(
        "--speed-factor",
        metavar="T:F",
        action="append",
        help="an operator's speed factor: from time T [s] the set point becomes F in [0, 1] "
        "(0 pauses along the path, 1 resumes the plan's speed), followed at the loop's rate "
        "limit so that the reference's velocity does not jump; composed with time scaling's c "
        "(repeatable, in increasing T, the last F > 0; tracking and time_scaling only; the "
        "run is lengthened by the time it held the plan back; default: none)",
    )
    add_plant_option(run)
    add_output_options(run)
    run.set_defaults(func=cmd_run)
