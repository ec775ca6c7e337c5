"""What the commands share: number parsing, progress, output checks, the run summary, files.

The commands (``robots``, ``run``, ``paper``, ``bench``, ``sweep``) each have a module of their
own in :mod:`timescale.cli`; this one holds what two or more of them use.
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

from timescale.exceptions import SettingsError

EXIT_OK = 0
EXIT_ERROR = 2
#: ``run --require-arrival``: a selected scheme did not arrive
EXIT_NOT_ARRIVED = 3


class Parser(argparse.ArgumentParser):
    """argparse with a one-line error instead of usage + message; a value that starts with a
    minus sign and a number ('--goal -0.5,0.3', '--start -pi/4,0') is a value, not an option."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        import re

        # argparse only takes '-1' or '-.5' as negative numbers, not '-0.5,0.3' or '-pi/4'
        self._negative_number_matcher = re.compile(r"^-(\d|\.\d|pi)")

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_ERROR, f"timescale: error: {message} (see '{self.prog} --help')\n")


def floats(option: str, text: str | None) -> np.ndarray | None:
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


def scalar(option: str, text: str | None) -> float | None:
    arr = floats(option, text)
    if arr is None:
        return None
    if arr.size != 1:
        raise SettingsError(option, text, "expected one number")
    return float(arr[0])


#: A simulation shows a progress bar only once it has run this long [s] (a short run needs none).
PROGRESS_DELAY = 1.0


def progress(enabled: bool) -> Callable[[str, float], None] | None:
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


def status(enabled: bool, text: str | None) -> None:
    """On a terminal, show ``text`` on stderr while something slow runs; None clears it."""
    if enabled:
        sys.stderr.write(f"\r  {text} ..." if text else "\r\033[K")
        sys.stderr.flush()


def outputs(args: argparse.Namespace, names: Sequence[str]) -> dict[str, Path]:
    """Check every requested output path before any work, so a bad one fails fast."""
    from timescale.sim.result import check_figure, check_writable

    out = {}
    for name in names:
        value = getattr(args, name, None)
        if value:
            out[name] = check_figure(value) if name == "plot" else check_writable(value)
    return out


class quiet_stderr:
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


def print_summary(summary: dict[str, Any], file: Any = None) -> None:
    """The short human-readable summary of a run."""
    out = file or sys.stdout
    plan = summary["plan"]
    print(f"robot {summary['robot']}  joints {', '.join(summary['joints'])}", file=out)
    print(
        "goal "
        + np.array2string(np.array(summary["goal"]), precision=4, separator=", ")
        + f"  model {summary['model']}  rate "
        + ("continuous" if summary["rate"] is None else f"{summary['rate']:g} Hz")
        + f"  plant {summary.get('plant', 'pinocchio')}",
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
    if plan.get("t_coast", 0.0) > 0:
        print(
            f"  bang-coast-bang: coast at ṡ_max = {plan['sd_max']:.4g} 1/s for "
            f"{plan['t_coast']:.4f} s, braking from t_b = {plan['t_brake']:.4f} s (velocity "
            f"limit of {plan.get('velocity_limited_by') or '?'})",
            file=out,
        )
    scale = summary.get("velocity_scale", 1.0)
    if scale != 1.0:
        print(
            f"  velocity limits scaled by {scale:g} (--velocity-scale; a joint without a limit "
            "stays without one)",
            file=out,
        )
    own = np.asarray(summary.get("velocity_max", []), dtype=float)
    planned = np.asarray(summary.get("plan_velocity_max", own), dtype=float)
    lowered = [i for i in range(own.size) if planned[i] < own[i]]
    nominal_followed = summary.get("plan_source") != "optimum" or "dahl_nielsen" in summary.get(
        "schemes", {}
    )
    if lowered and nominal_followed:  # the derived friction speed (friction_speed) binds
        print(
            "  nominal plan's velocity limits lowered to what the torque holds against "
            "viscous friction at the line's weakest point: "
            + ", ".join(
                f"{summary['joints'][i]} {planned[i]:.4g} (limit {own[i]:.4g})" for i in lowered
            )
            + " (--plan optimum needs no such cap)",
            file=out,
        )
    if summary.get("velocity_unlimited"):
        print(
            "  no velocity limit on "
            + ", ".join(summary["velocity_unlimited"])
            + ' (URDF velocity="0" taken as not given)',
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
        + f" {'ratio':>6s} {'|τ|/τmax':>8s} {'clipped':>7s} {'arrived':>7s}"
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
            f"{100 * max(s['saturated_fraction']):6.1f}% "
            f"{('yes' if s['arrived'] else 'NO') if 'arrived' in s else '-':>7s}",
            file=out,
        )
    ratios = [
        f"{name} arm {s['max_velocity_ratio']:.3f} / reference "
        f"{s['max_reference_velocity_ratio']:.3f}"
        for name, s in summary["schemes"].items()
        if s.get("max_velocity_ratio") is not None
    ]
    if ratios:
        print("max |q̇_i|/v_max,i: " + "; ".join(ratios), file=out)
    print(
        "(peak |e_p|, final: max over joints [rad]; t@tol: time [s] after which the arm stays "
        f"within tol of the goal; ratio: time to goal at {tol:g} / exact-model optimum; "
        "clipped: share of the run with a commanded torque clipped; arrived: at rest, "
        "|q̇| ≤ 1e-3, within the goal band at the end)",
        file=out,
    )
    if plan["t_final"] == 0:
        for line in zero_length_verdicts(summary):
            print(line, file=out)


def zero_length_verdicts(summary: dict[str, Any]) -> list[str]:
    """What a zero-length motion (goal = start) did, in plain words: the controllers hold the
    arm at the goal; a scheme arrived if the arm stayed within the goal band from the start,
    otherwise the lines say how far it drifted and why."""
    lines = ["zero-length motion (goal = start): nothing to plan; every scheme holds the arm"]
    held: list[str] = []
    drifted: list[str] = []
    for name, s in summary["schemes"].items():
        ttg = s["time_to_goal"]
        (held if ttg is not None and ttg <= 0 else drifted).append(name)
    tol = next(iter(summary["schemes"].values()))["goal_tol"]
    if held:
        lines.append(f"  arrived (stayed within {tol:g} rad of the goal): {', '.join(held)}")
    if drifted:
        drift = max(max(summary["schemes"][n]["peak_error"]) for n in drifted)
        why = (
            "the paper's diagonal model has no gravity term, so the arm sags until the PD "
            "torque holds it; --model diagonal+gravity holds it in place"
            if summary.get("model") == "diagonal" and summary.get("gravity", 0) > 0
            else "the controller's model does not hold the arm within the band"
        )
        lines.append(
            f"  not arrived: {', '.join(drifted)} drift up to {drift:.3g} rad from the goal, "
            f"outside the {tol:g} rad band ({why})"
        )
    return lines


def write_outputs(
    report: Any, paths: dict[str, Path], quiet: bool = False, interactive: bool = False
) -> list[Path]:
    """Write the requested files of a run (json, npz, csv, plot, html).

    Each file is written atomically; if one fails (or Ctrl-C), the ones already written by this
    call are removed again, so a failed command leaves none of its outputs behind.
    """
    from timescale.sim import result as res

    written: list[Path] = []
    try:
        if "json" in paths:
            written.append(res.save_json(report.summary, paths["json"]))
        if "npz" in paths:
            written.append(res.save_npz(report.results, paths["npz"]))
        if "csv" in paths:
            written.append(res.save_csv(report.results, paths["csv"]))
        if "plot" in paths:
            from timescale.show.plots import overview_figure

            written.append(
                overview_figure(
                    report.results,
                    paths["plot"],
                    robot=report.task.robot,
                    model=report.task.model,
                    goal_tol=report.task.goal_tol,
                    note=_figure_note(report),
                    accel_max=report.summary.get("accel_max"),
                )
            )
        if "html" in paths:
            status(interactive, f"writing {paths['html']} (Meshcat animation)")
            written.append(html_page(report, paths["html"]))
            status(interactive, None)
    except BaseException:
        status(interactive, None)
        for p in written:
            Path(p).unlink(missing_ok=True)
        raise
    if not quiet:
        for p in written:
            print(f"wrote {p}")
    return written


def _figure_note(report: Any) -> str:
    """What the figure's title adds to robot, schemes and model: the non-default settings."""
    task = report.task
    parts = []
    if task.model_friction:
        parts.append("+ URDF friction")
    if task.arrival is not None:
        parts.append("arrival option")
    if task.plan != "nominal":
        parts.append(f"plan {task.plan}")
    parts.append("continuous control" if task.rate is None else f"{task.rate:g} Hz control")
    return ", " + ", ".join(parts)


def _tracks(report: Any) -> tuple[list[tuple[np.ndarray, np.ndarray]], list[str]]:
    names = list(report.results)
    return [(report.results[n].t, report.results[n].q) for n in names], names


def html_page(report: Any, path: Path) -> Path:
    """Write the run's Meshcat animation (every scheme side by side, the goal ghost)."""
    from timescale.show.viz import record_html

    tracks, labels = _tracks(report)
    return record_html(report.task.robot, tracks, path, goal=report.plan.path.goal, labels=labels)


def view(report: Any) -> None:
    """Play the run in the live viewer until Ctrl-C. SIGTERM and SIGHUP (``kill``, a closed
    terminal) stop it like Ctrl-C, so that the meshcat server is shut down, not orphaned."""
    import signal

    from timescale.show.viz import view_live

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


def add_optimum(report: Any) -> None:
    """Add the exact-model optimum and each scheme's time_to_goal_ratio to the summary."""
    try:
        from timescale.plan.optimum import time_optimal_line
    except ImportError:  # the optimum module is optional while it is developed
        return
    from timescale.exceptions import InfeasibleError
    from timescale.experiment import task_limits

    task = report.task
    try:
        opt = time_optimal_line(
            task.robot,
            report.plan.path.start,
            report.plan.path.goal,
            limits=task_limits(task),  # the task's own, not the plan's derived ones
        )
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


def add_output_options(p: argparse.ArgumentParser) -> None:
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
        "--plot",
        metavar="FILE",
        help="write a figure, one column per scheme: positions, velocities and torques against "
        "their limits, distance to the goal, c(t); the format follows the extension: .png, "
        ".svg, .pdf or .jpg",
    )
    add_view_options(p)


def add_plant_option(p: argparse.ArgumentParser) -> None:
    """--plant: which simulator is the true arm (run, paper, sweep)."""
    p.add_argument(
        "--plant",
        default="pinocchio",
        choices=["pinocchio", "mujoco"],
        help="the true arm's simulator: pinocchio (eq. (1), stick-slip Coulomb friction, RK4) "
        "or mujoco (MuJoCo compiles the URDF; needs --rate and the extra timescale[mujoco]) "
        "(default: pinocchio)",
    )


def add_view_options(p: argparse.ArgumentParser, html_help: str = "") -> None:
    """--html, --view, --no-optimum, --quiet: shared by run and paper."""
    p.add_argument(
        "--html",
        metavar="FILE.html",
        help="write a self-contained HTML page that plays the motion offline in a browser "
        "(Meshcat: the schemes side by side, the goal as a magenta ghost, a legend with the "
        "time)" + html_help,
    )
    p.add_argument(
        "--view",
        action="store_true",
        help="after the run, serve the same scene in a live Meshcat viewer (its URL is printed), "
        "playing in real time, looping until Ctrl-C",
    )
    p.add_argument(
        "--no-optimum",
        action="store_true",
        help="skip the exact-model time optimum along the line (the summary's 'ratio')",
    )
    p.add_argument(
        "--quiet", "-q", action="store_true", help="print nothing but errors (no summary)"
    )
