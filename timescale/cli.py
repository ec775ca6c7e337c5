"""The ``timescale`` command line: ``robots``, ``run``, ``paper`` (and ``bench``, ``sweep``).

``main(argv)`` returns the exit code, so tests call it directly. Bad input prints one line,
``timescale: error: ...``, and returns 2; nothing asked to be written is left half-written.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, NoReturn

import numpy as np

from timescale import __version__
from timescale.exceptions import OutputError, SettingsError, TimescaleError

EXIT_OK = 0
EXIT_ERROR = 2


class _Parser(argparse.ArgumentParser):
    """argparse with a one-line error instead of usage + message; a value that starts with a
    minus sign and a number ('--goal -0.5,0.3', '--start -pi/4,0') is a value, not an option."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        import re

        # argparse only takes '-1' or '-.5' as negative numbers, not '-0.5,0.3' or '-pi/4'
        self._negative_number_matcher = re.compile(r"^-(\d|\.\d|pi)")

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_ERROR, f"timescale: error: {message} (see '{self.prog} --help')\n")


def _floats(option: str, text: str | None) -> np.ndarray | None:
    """'0.1,0.2' -> array; an error names the option and the bad value."""
    if text is None:
        return None
    out = []
    for part in text.split(","):
        part = part.strip()
        try:
            x = _pi_expr(part) if "pi" in part else float(part)
        except (ValueError, ZeroDivisionError):
            raise SettingsError(option, part, "not a number") from None
        out.append(x)
    return np.array(out)


def _pi_expr(part: str) -> float:
    """Accept a/b multiples of pi such as 'pi/4', '-pi/2', '0.5pi', '3*pi/4'."""
    expr = part.replace(" ", "").replace("*", "")
    sign = -1.0 if expr.startswith("-") else 1.0
    expr = expr.lstrip("+-")
    num, _, den = expr.partition("/")
    if num.count("pi") != 1 or not (num.startswith("pi") or num.endswith("pi")):
        raise ValueError(part)
    coef = num.replace("pi", "", 1)
    value = (float(coef) if coef else 1.0) * math.pi
    if den:
        value /= float(den)
    return sign * value


def _scalar(option: str, text: str | None) -> float | None:
    arr = _floats(option, text)
    if arr is None:
        return None
    if arr.size != 1:
        raise SettingsError(option, text, "expected one number")
    return float(arr[0])


#: A simulation shows a progress bar only once it has run this long [s] (a short run needs none).
PROGRESS_DELAY = 1.0


def _progress(enabled: bool) -> Callable[[str, float], None] | None:
    """``show(label, fraction)`` drawing a bar on stderr, or None when not enabled (not a
    terminal, or --quiet). A label's bar appears only after PROGRESS_DELAY [s] of its work."""
    if not enabled:
        return None
    started: dict[str, float] = {}
    drawn: set[str] = set()

    def show(label: str, frac: float) -> None:
        now = time.perf_counter()
        t0 = started.setdefault(label, now)
        if label not in drawn and now - t0 < PROGRESS_DELAY:
            return
        drawn.add(label)
        bar = "#" * int(30 * min(max(frac, 0.0), 1.0))
        sys.stderr.write(f"\r  {label:14s} [{bar:30s}] {100 * frac:3.0f}%")
        if frac >= 1.0:
            sys.stderr.write("\n")
        sys.stderr.flush()

    return show


def _status(enabled: bool, text: str | None) -> None:
    """On a terminal, show ``text`` on stderr while something slow runs; None clears it."""
    if enabled:
        sys.stderr.write(f"\r  {text} ..." if text else "\r\033[K")
        sys.stderr.flush()


def _outputs(args: argparse.Namespace, names: Sequence[str]) -> dict[str, Path]:
    """Check every requested output path before any work, so a bad one fails fast."""
    from timescale.result import check_writable

    out = {}
    for name in names:
        value = getattr(args, name, None)
        if value:
            out[name] = check_writable(value)
    return out


# ---- robots ---------------------------------------------------------------------------------
def cmd_robots(args: argparse.Namespace) -> int:
    """List the robot names that load as serial arms, with their joint count."""
    from timescale.robot import load_robot, robot_names

    rows = []
    with _quiet_stderr():  # urdfdom prints its own complaints on the C stderr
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


class _quiet_stderr:
    """Silence file descriptor 2 (C/C++ libraries' messages) inside a ``with`` block."""

    def __enter__(self) -> None:
        import os

        sys.stderr.flush()
        self._saved = os.dup(2)
        self._null = os.open(os.devnull, os.O_WRONLY)
        os.dup2(self._null, 2)

    def __exit__(self, *exc: object) -> None:
        import os

        os.dup2(self._saved, 2)
        os.close(self._saved)
        os.close(self._null)


# ---- run ------------------------------------------------------------------------------------
def _task_from_args(args: argparse.Namespace) -> Any:
    from timescale.controllers import Gains
    from timescale.experiment import Task, parse_schemes
    from timescale.robot import STANDARD_GRAVITY, load_robot

    joints = [j.strip() for j in args.joints.split(",")] if args.joints else None
    locked: dict[str, float] = {}
    for item in args.lock or []:
        key, sep, val = item.partition("=")
        if not sep:
            raise SettingsError("--lock", item, "expected NAME=VALUE")
        v = _scalar("--lock", val)
        assert v is not None
        locked[key.strip()] = v
    gravity = STANDARD_GRAVITY if args.gravity is None else args.gravity
    robot = load_robot(
        args.robot,
        joints=joints,
        locked=locked,
        torque_min=_floats("--torque-min", args.torque_min),
        torque_max=_floats("--torque-max", args.torque_max),
        gravity=gravity,
        geometry=bool(args.html or args.view),
    )
    goal = _floats("--goal", args.goal)
    assert goal is not None  # cmd_run checked it was given
    parsed_start = _floats("--start", args.start)
    start = robot.neutral() if parsed_start is None else parsed_start
    m_hat = _floats("--nominal-inertia", args.nominal_inertia)
    gains = None
    kp, kv = _floats("--kp", args.kp), _floats("--kv", args.kv)
    internal = {
        k: v
        for k, v in (
            ("kpc", _scalar("--kpc", args.kpc)),
            ("kvc", _scalar("--kvc", args.kvc)),
            ("alpha", _scalar("--alpha", args.alpha)),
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
    from timescale.arrival import parse_arrival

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
    )


def print_summary(summary: dict[str, Any], file: Any = None) -> None:
    """The short human-readable summary of a run."""
    out = file or sys.stdout
    plan = summary["plan"]
    print(f"robot {summary['robot']}  joints {', '.join(summary['joints'])}", file=out)
    print(
        "goal "
        + np.array2string(np.array(summary["goal"]), precision=4, separator=", ")
        + f"  model {summary['model']}  rate "
        + ("continuous" if summary["rate"] is None else f"{summary['rate']:g} Hz"),
        file=out,
    )
    print(
        "nominal m̂ "
        + np.array2string(np.array(summary["nominal_inertia"]), precision=4, separator=", "),
        file=out,
    )
    print(
        f"plan: t_s = {plan['t_switch']:.4f} s, t_f = {plan['t_final']:.4f} s "
        f"(s̈ ∈ [{plan['sdd_min'] or 0:.4g}, {plan['sdd_max'] or 0:.4g}])",
        file=out,
    )
    opt = summary.get("optimum")
    if opt and opt.get("duration") is None:
        print(f"exact-model optimum along the line: none ({opt.get('note', '')})", file=out)
    elif opt:
        print(f"exact-model optimum along the line: {opt['duration']:.4f} s", file=out)
    tols = ("0.01", "0.001", "0.0001")
    header = (
        f"{'scheme':14s} {'peak |e_p|':>10s} {'final':>9s} "
        + " ".join(f"{'t@' + t:>9s}" for t in ("1e-2", "1e-3", "1e-4"))
        + f" {'ratio':>6s} {'|τ|/τmax':>8s} {'clipped':>7s}"
    )
    print(header, file=out)
    tmax = np.maximum(np.abs(summary["torque_max"]), np.abs(summary["torque_min"]))
    tol = None
    for name, s in summary["schemes"].items():
        tol = s["goal_tol"]
        at = s.get("time_to_goal_at", {})
        ratio = s.get("time_to_goal_ratio")
        use = float(np.max(np.array(s["max_abs_torque"]) / tmax))
        times = " ".join(f"{('never' if at.get(t) is None else f'{at[t]:.4f}'):>9s}" for t in tols)
        print(
            f"{name:14s} {max(s['peak_error']):10.4g} {max(s['final_error']):9.3g} {times} "
            f"{('-' if ratio is None else f'{ratio:.3f}'):>6s} {use:8.3f} "
            f"{100 * max(s['saturated_fraction']):6.1f}%",
            file=out,
        )
    print(
        "(peak |e_p|, final: max over joints [rad]; t@tol: time [s] after which the arm stays "
        f"within tol of the goal; ratio: time to goal at {tol:g} / exact-model optimum; "
        "clipped: share of the run with a commanded torque clipped)",
        file=out,
    )


def write_outputs(
    report: Any, paths: dict[str, Path], quiet: bool = False, status: bool = False
) -> list[Path]:
    """Write the requested files of a run (json, npz, csv, plot, html).

    Each file is written atomically; if one fails (or Ctrl-C), the ones already written by this
    call are removed again, so a failed command leaves none of its outputs behind.
    """
    from timescale import result as res

    written: list[Path] = []
    try:
        if "json" in paths:
            written.append(res.save_json(report.summary, paths["json"]))
        if "npz" in paths:
            written.append(res.save_npz(report.results, paths["npz"]))
        if "csv" in paths:
            written.append(res.save_csv(report.results, paths["csv"]))
        if "plot" in paths:
            from timescale.plots import overview_figure

            written.append(overview_figure(report.results, paths["plot"]))
        if "html" in paths:
            _status(status, f"writing {paths['html']} (Meshcat animation)")
            written.append(_html(report, paths["html"]))
            _status(status, None)
    except BaseException:
        _status(status, None)
        for p in written:
            Path(p).unlink(missing_ok=True)
        raise
    if not quiet:
        for p in written:
            print(f"wrote {p}")
    return written


def _tracks(report: Any) -> tuple[list[tuple[np.ndarray, np.ndarray]], list[str]]:
    names = list(report.results)
    return [(report.results[n].t, report.results[n].q) for n in names], names


def _html(report: Any, path: Path) -> Path:
    from timescale.viz import record_html

    tracks, labels = _tracks(report)
    return record_html(report.task.robot, tracks, path, goal=report.plan.path.goal, labels=labels)


def _view(report: Any) -> None:
    """Play the run in the live viewer until Ctrl-C. SIGTERM and SIGHUP (``kill``, a closed
    terminal) stop it like Ctrl-C, so that the meshcat server is shut down, not orphaned."""
    import signal

    from timescale.viz import view_live

    def stop(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt

    saved = {}
    for sig in (signal.SIGTERM, getattr(signal, "SIGHUP", None)):
        if sig is not None:
            try:
                saved[sig] = signal.signal(sig, stop)
            except ValueError:  # not the main thread: leave the signals alone
                pass
    try:
        tracks, labels = _tracks(report)
        view_live(report.task.robot, tracks, goal=report.plan.path.goal, labels=labels)
    finally:
        for sig, handler in saved.items():
            signal.signal(sig, handler)


def _add_optimum(report: Any) -> None:
    """Add the exact-model optimum and each scheme's time_to_goal_ratio to the summary."""
    try:
        from timescale.optimum import time_optimal_line
    except ImportError:  # the optimum module is optional while it is developed
        return
    from timescale.exceptions import InfeasibleError

    task = report.task
    try:
        opt = time_optimal_line(task.robot, report.plan.path.start, report.plan.path.goal)
    except InfeasibleError as exc:  # the run stands; only the benchmark number is missing
        report.summary["optimum"] = {"duration": None, "note": f"no exact-model optimum: {exc}"}
        for block in report.summary["schemes"].values():
            block["time_to_goal_ratio"] = None
        return
    report.summary["optimum"] = {"duration": opt.duration}
    for block in report.summary["schemes"].values():
        ttg = block["time_to_goal"]
        block["time_to_goal_ratio"] = (
            None if ttg is None or opt.duration <= 0 else ttg / opt.duration
        )


def cmd_run(args: argparse.Namespace) -> int:
    """Plan and simulate one point-to-point motion."""
    from timescale.experiment import run

    if args.goal is None:
        raise SettingsError("--goal", None, "give the goal configuration, comma-separated")
    paths = _outputs(args, ("json", "npz", "csv", "plot", "html"))
    task = _task_from_args(args)
    t0 = time.perf_counter()
    interactive = sys.stderr.isatty() and not args.quiet
    report = run(task, progress=_progress(interactive))
    if not args.no_optimum:
        _add_optimum(report)
    if not args.quiet:
        print_summary(report.summary)
        print(f"({time.perf_counter() - t0:.1f} s wall)")
    write_outputs(report, paths, quiet=args.quiet, status=interactive)
    if "html" in paths and not args.quiet:
        print(f"open {paths['html'].resolve().as_uri()} in a browser to watch")
    if args.view:
        _view(report)
    return EXIT_OK


# ---- paper ----------------------------------------------------------------------------------
def cmd_paper(args: argparse.Namespace) -> int:
    """Reproduce Section 6: all three schemes on the two-link arm, files, figures, table."""
    from timescale import paper, plots
    from timescale import result as res
    from timescale.experiment import run

    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise OutputError(str(out), "exists and is not a directory")
    if not out.parent.is_dir():
        raise OutputError(str(out), f"folder '{out.parent}' does not exist")
    if args.dt is not None and not (math.isfinite(args.dt) and args.dt > 0):
        raise SettingsError("--dt", args.dt, "must be positive")
    if args.rate is not None and not (math.isfinite(args.rate) and args.rate > 0):
        raise SettingsError("--rate", args.rate, "must be positive")
    html_path = _outputs(args, ("html",)).get("html")
    task = paper.paper_task(dt=args.dt or paper.DT, rate=args.rate)
    interactive = sys.stderr.isatty() and not args.quiet
    report = run(task, progress=_progress(interactive))
    if not args.no_optimum:
        _add_optimum(report)
    rows = paper.reproduction_rows(report)
    report.summary["reproduction"] = rows
    out.mkdir(exist_ok=True)
    written = [
        res.save_json(report.summary, out / "summary.json"),
        res.save_npz(report.results, out / "series.npz"),
        res.save_csv(report.results, out / "series.csv"),
        res.atomic_write(
            out / "reproduction.md",
            lambda fh: fh.write((paper.format_markdown(rows) + "\n").encode()),
        ),
    ]
    figs = {
        "tracking": "fig3_tracking.png",
        "dahl_nielsen": "fig4_dahl_nielsen.png",
        "time_scaling": "fig5_time_scaling.png",
    }
    for scheme, fname in figs.items():
        written.append(plots.scheme_figure(report.results[scheme], out / fname))
    written.append(plots.error_figure(report.results, out / "fig6_errors.png"))
    written.append(plots.scale_figure(report.results["time_scaling"], out / "fig7_scale.png"))
    pages = ([] if args.no_html else [out / "animation.html"]) + ([html_path] if html_path else [])
    if pages:
        _status(interactive, "writing the Meshcat animation")
        written.append(_html(report, pages[0]))
        if len(pages) > 1:  # the same page again: copy it rather than export twice
            page = pages[0].read_bytes()
            written.append(res.atomic_write(pages[1], lambda fh: fh.write(page)))
        _status(interactive, None)
    if not args.quiet:
        print("Reproduction of Section 6 (paper vs. this simulation of the Appendix model)")
        print(paper.format_table(rows))
        print()
        print_summary(report.summary)
        for p in written:
            print(f"wrote {p}")
        if pages:
            print(f"open {pages[-1].resolve().as_uri()} in a browser to watch")
    if args.view:
        _view(report)
    return EXIT_OK


# ---- parser ---------------------------------------------------------------------------------
def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every command (``timescale --help``)."""
    p = _Parser(
        prog="timescale",
        description="Minimum-time point-to-point motion of serial arms under torque limits, "
        "tracked with dynamic time scaling (ISA Transactions 2006) on Pinocchio.",
    )
    p.add_argument("--version", action="version", version=f"timescale {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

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
    _add_output_options(run)
    run.set_defaults(func=cmd_run)

    pp = sub.add_parser(
        "paper",
        help="reproduce the paper's Section 6 (files, figures, table, animation)",
        description="Run the paper's example with all three schemes and write summary.json, "
        "series.npz/.csv, figures fig3-fig7 and animation.html into --out.",
    )
    pp.add_argument(
        "--out",
        default="timescale-paper",
        metavar="DIR",
        help="output folder, created if needed (default: ./timescale-paper)",
    )
    pp.add_argument(
        "--dt", type=float, metavar="S", help="RK4 integration step [s] (default: 1e-4)"
    )
    pp.add_argument(
        "--rate",
        type=float,
        metavar="HZ",
        help="sampled control rate [Hz] with zero-order hold (default: continuous, as the paper)",
    )
    pp.add_argument("--no-html", action="store_true", help="do not write DIR/animation.html")
    _add_view_options(pp, html_help=", besides DIR/animation.html (unless --no-html)")
    pp.set_defaults(func=cmd_paper)
    _add_extra_commands(sub)
    return p


def _add_output_options(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--json", metavar="FILE", help="write the summary (JSON, the schema of the README)"
    )
    p.add_argument(
        "--npz", metavar="FILE", help="write the time series (NumPy .npz, keys scheme/series)"
    )
    p.add_argument(
        "--csv", metavar="FILE", help="write the time series (CSV, one row per scheme and sample)"
    )
    p.add_argument(
        "--plot", metavar="FILE.png", help="write a figure (PNG): positions, torques, errors, c(t)"
    )
    _add_view_options(p)


def _add_view_options(p: argparse.ArgumentParser, html_help: str = "") -> None:
    """--html, --view, --no-optimum, --quiet: shared by run and paper."""
    p.add_argument(
        "--html",
        metavar="FILE.html",
        help="write a self-contained HTML page that plays the motion offline in a browser "
        "(Meshcat: the schemes side by side, the goal as a gold ghost)" + html_help,
    )
    p.add_argument(
        "--view",
        action="store_true",
        help="after the run, play the motion in a live Meshcat viewer (its URL is printed) in "
        "real time, the schemes side by side, looping until Ctrl-C",
    )
    p.add_argument(
        "--no-optimum",
        action="store_true",
        help="skip the exact-model time optimum along the line (the summary's 'ratio')",
    )
    p.add_argument(
        "--quiet", "-q", action="store_true", help="print nothing but errors (no summary)"
    )


def _add_extra_commands(sub: Any) -> None:
    """Commands that live in their own modules (bench, sweep), registered if present."""
    for module in ("timescale.bench", "timescale.sweep"):
        try:
            mod = __import__(module, fromlist=["add_parser"])
        except ImportError:
            continue
        add = getattr(mod, "add_parser", None)
        if add is not None:
            add(sub)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``timescale`` command; returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "command", None):
        parser.print_help()
        return EXIT_OK
    try:
        with np.errstate(all="ignore"):  # a diverging run is reported once, as SimulationError
            code = int(args.func(args))
        sys.stdout.flush()  # a closed pipe shows up here, inside the try, not at exit
        return code
    except TimescaleError as exc:
        print(f"timescale: error: {exc}", file=sys.stderr)
        return EXIT_ERROR
    except MemoryError:
        print(
            "timescale: error: out of memory (a very long --duration, a tiny --dt or a very "
            "high --rate?)",
            file=sys.stderr,
        )
        return EXIT_ERROR
    except KeyboardInterrupt:
        print("timescale: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # the reader went away, e.g. 'timescale robots | head'
        _silence_stdout()
        return 141  # 128 + SIGPIPE, as a shell reports it


def _silence_stdout() -> None:
    """Point stdout at /dev/null, so the interpreter's final flush does not fail again."""
    import os

    try:
        fd = sys.stdout.fileno()
    except (AttributeError, OSError, ValueError):  # not a real file (captured in tests)
        return
    null = os.open(os.devnull, os.O_WRONLY)
    os.dup2(null, fd)
    os.close(null)
