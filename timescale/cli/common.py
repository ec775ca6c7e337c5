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
    for k, part in enumerate(text.split(","), start=1):
        part = part.strip()
        if not part:
            raise SettingsError(option, text, f"empty value at position {k}")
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


#: the file extensions an output option takes (a figure: :data:`~timescale.sim.result.FIGURE_FORMATS`)
OUTPUT_SUFFIXES = {"html": (".html", ".htm"), "trajectory": (".json", ".csv")}


def outputs(args: argparse.Namespace, names: Sequence[str]) -> dict[str, Path]:
    """Check every requested output path before any work, so a bad one fails fast: each file is
    created and removed again (:func:`~timescale.sim.result.check_writable`)."""
    from timescale.sim.result import check_figure, check_writable

    out = {}
    for name in names:
        value = getattr(args, name, None)
        if value:
            out[name] = (
                check_figure(value)
                if name == "plot"
                else check_writable(value, OUTPUT_SUFFIXES.get(name, ()))
            )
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
        + _vector(summary["goal"])
        + f"  model {summary['model']}  rate "
        + ("continuous" if summary["rate"] is None else f"{summary['rate']:g} Hz")
        + f"  plant {summary.get('plant', 'pinocchio')}",
        file=out,
    )
    print(
        "nominal m̂ " + _vector(summary["nominal_inertia"]),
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
    nominal_followed = summary.get("plan_source") != "optimum"  # every scheme's plan then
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
    kind = (summary.get("path") or {}).get("kind", "line")
    along = "the line" if kind == "line" else f"the {kind} path"
    if opt and opt.get("duration") is None:
        print(f"exact-model optimum along {along}: none ({opt.get('note', '')})", file=out)
    elif opt:
        followed = summary.get("plan_followed_t_final")
        what = (
            "--plan optimum followed the optimum with a share of each torque limit left to "
            f"feedback, t_f = {followed:.4f} s"
            if summary.get("plan_source") == "optimum" and followed is not None
            else f"not the plan: the plan's t_f = {plan['t_final']:.4f} s is the minimum time "
            "of the URDF model with a share of each torque limit left to feedback"
            if plan.get("rows") == "urdf"
            else f"not the plan: the plan's t_f = {plan['t_final']:.4f} s is the minimum time "
            "under the torque rows of the nominal model m̂ and of the URDF model at once"
            if plan.get("rows") == "both"
            else f"not the plan: the plan's t_f = {plan['t_final']:.4f} s is the minimum time "
            "of the nominal model m̂, which is not the arm"
        )
        print(
            f"exact-model optimum along {along}: {opt['duration']:.4f} s (the true arm's "
            f"minimum time, the yardstick of 'ratio'; {what})",
            file=out,
        )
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
    if kind != "line":  # along waypoints: how close each arm kept to the path, and when
        print(_path_lines(summary), file=out)
    for line in retarget_lines(summary):
        print(line, file=out)
    for note in summary.get("notes", []):
        print(f"note: {note}", file=out)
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


def _path_lines(summary: dict[str, Any]) -> str:
    """Per scheme its max_path_deviation and when its reference passed the waypoints (and the
    optimum's times), for a run along a path through waypoints."""

    def times(ts: Sequence[float | None]) -> str:
        return ", ".join("never" if t is None else f"{t:.3f}" for t in ts)

    lines = [
        f"{name:14s} max |q − path| {s['max_path_deviation']:.3g} rad; reference at the "
        f"waypoints: {times(s['waypoint_times'])} s"
        for name, s in summary["schemes"].items()
        if "max_path_deviation" in s
    ]
    opt = summary.get("optimum") or {}
    if opt.get("waypoint_times"):
        lines.append(f"{'optimum':14s} at the waypoints: {times(opt['waypoint_times'])} s")
    return "\n".join(lines)


def retarget_lines(summary: dict[str, Any]) -> list[str]:
    """One line per scheme and retarget (the blocks' ``retargets``, ``run --retarget``): when,
    the via points and the path's kind, the new plan's t_f, the reference's jump, the time to
    the new goal's band over the exact optimum from the reference's state there; and one per
    scheme and speed factor change (``speed_factor``, ``run --speed-factor``): when, to what,
    when f got there."""
    lines = []
    for name, s in summary["schemes"].items():
        for r in s.get("retargets", []):
            ttg, opt = r["time_to_goal"], r["optimum"]
            ratio = r["time_to_goal_over_optimum"]
            reached = (
                f"at the new goal {ttg:.4f} s later"
                + ("" if ratio is None else f" = {ratio:.3f} × the optimum {opt:.4f} s")
                if ttg is not None
                else "never at the new goal before the next retarget or the end"
            )
            through = "".join(f" via {_vector(q)}" for q in r.get("via", []))
            if through:
                through += f" ({r['path']})"
            lines.append(
                f"{name:14s} retarget at {r['time']:.4f} s to {_vector(r['goal'])}{through}: "
                "plan t_f = "
                f"{r['t_final']:.4f} s, reference jump {r['jump']['position']:.1e} rad, "
                f"{r['jump']['velocity']:.1e} rad/s; {reached}"
            )
        factor = s.get("speed_factor")
        for c in factor["changes"] if factor else []:
            got = (
                "superseded before f got there"
                if c["reached"] is None
                else f"f there at {c['reached']:.4f} s"
            )
            lines.append(
                f"{name:14s} speed factor {c['from']:.3g} → {c['factor']:.3g} at {c['time']:.4f} "
                f"s: {got}"
            )
        if factor:
            lines.append(
                f"{name:14s} the plan's clock reached its t_f at {factor['plan_end']:.4f} s "
                f"(f's rate limit {factor['rate']:.3g} 1/s)"
            )
    return lines


def verdict_lines(summary: dict[str, Any]) -> list[str]:
    """One line per scheme that did not arrive, saying why and what would help (the
    ``verdict`` of :func:`timescale.experiment.verdict`); ``run`` and ``paper`` print them."""
    return [
        b["verdict"]["line"]
        for b in summary["schemes"].values()
        if b.get("verdict", {}).get("line")
    ]


def closing_line(summary: dict[str, Any]) -> str:
    """The one line a run ends with: which schemes arrived and when (against the exact-model
    optimum), which did not, and the worst limit ratio of the true arm over every scheme
    (|q̇_i|/v_max,i, and |τ_i|/τ_max,i of the applied torque), with its joint and scheme."""
    schemes = summary["schemes"]
    opt = (summary.get("optimum") or {}).get("duration")
    arrived = [n for n, b in schemes.items() if b.get("arrived")]
    missed = [n for n in schemes if n not in arrived]
    parts = []
    for name in arrived:
        b = schemes[name]
        ttg = b.get("time_to_goal")
        when = "" if ttg is None else f" in {ttg:.4g} s"
        ratio = b.get("time_to_goal_ratio")
        if ratio is not None and opt:
            when += f" = {ratio:.3g} × the optimum {opt:.4g} s"
        parts.append(f"{name} arrived{when}")
    if missed:
        parts.append(f"{', '.join(missed)} did not arrive (see above)")
    joints = summary["joints"]
    tmax = np.maximum(np.abs(summary["torque_max"]), np.abs(summary["torque_min"]))
    vmax = np.array([math.inf if v is None else v for v in summary["velocity_max"]], dtype=float)
    worst: dict[str, tuple[float, str, str]] = {}
    for name, b in schemes.items():
        for what, peak, limit in (
            ("|q̇|/v_max", b.get("peak_velocity"), vmax),
            ("|τ|/τ_max", b.get("max_abs_torque"), tmax),
        ):
            if peak is None:
                continue
            with np.errstate(divide="ignore", invalid="ignore"):
                r = np.where(np.isfinite(limit), np.abs(np.asarray(peak, float)) / limit, 0.0)
            i = int(np.argmax(r))
            if r[i] > 0 and (what not in worst or r[i] > worst[what][0]):
                worst[what] = (float(r[i]), joints[i], name)
    if worst:
        parts.append(
            "worst limit ratio "
            + ", ".join(f"{w} {r:.3f} ({j}, {n})" for w, (r, j, n) in worst.items())
        )
    return "result: " + "; ".join(parts)


def _vector(values: Sequence[float]) -> str:
    """A joint vector on one line, 4 significant digits (numpy's own wrapping at 75 characters
    split a 7-joint m̂ over two lines)."""
    return np.array2string(np.array(values), precision=4, separator=", ", max_line_width=10**6)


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
    report: Any,
    paths: dict[str, Path],
    quiet: bool = False,
    interactive: bool = False,
    trajectory_rate: float = 100.0,
) -> list[Path]:
    """Write the requested files of a run (trajectory, json, npz, csv, plot, html); return
    those written (``trajectory_rate`` [Hz]: the trajectory file's sampling).

    Each file is written atomically (never half-written). If one cannot be written, the others
    are still written and kept: the ones written are printed (``wrote FILE``), then an
    :class:`~timescale.exceptions.OutputError` names the file that failed, why, and which were
    written. On Ctrl-C the files already written are kept and named on stderr.
    """
    from timescale.sim import result as res

    def plot(path: Path) -> Path:
        from timescale.show.plots import overview_figure

        return overview_figure(
            report.results,
            path,
            robot=report.task.robot,
            model=report.task.model,
            goal_tol=report.task.goal_tol,
            note=_figure_note(report),
            accel_max=report.summary.get("accel_max"),
            along=report.plan.path,
            retargets=_retarget_marks(report),
            speed_factor=getattr(report, "speed_factor", None) or None,
        )

    def page(path: Path) -> Path:
        status(interactive, f"writing {path} (Meshcat animation)")
        try:
            return html_page(report, path)
        finally:
            status(interactive, None)

    def trajectory(path: Path) -> Path:
        from timescale.sim import trajectory as tr

        doc = tr.trajectories(
            report.plans, report.results, trajectory_rate, getattr(report, "segments", None)
        )
        return tr.save_trajectories(doc, path)

    writers: dict[str, Callable[[Path], Path]] = {
        "trajectory": trajectory,
        "json": lambda p: res.save_json(report.summary, p),
        "npz": lambda p: res.save_npz(report.results, p),
        "csv": lambda p: res.save_csv(report.results, p),
        "plot": plot,
        "html": page,
    }
    jobs = [(paths[k], w) for k, w in writers.items() if k in paths]
    return write_all(jobs, quiet=quiet)


def write_all(
    jobs: Sequence[tuple[Path, Callable[[Path], Path]]], quiet: bool = True
) -> list[Path]:
    """Run each ``write(path)`` of ``jobs`` in order and return the paths written.

    A file that cannot be written (an :class:`~timescale.exceptions.OutputError`, any
    TimescaleError or OSError of its writer) does not stop the others: they are written and
    kept, ``wrote FILE`` is printed for each unless ``quiet``, and then one OutputError names the
    file(s) that failed, why, and the files written. On Ctrl-C the files written are kept and
    named on stderr before the interruption goes on.
    """
    from timescale.exceptions import OutputError, TimescaleError

    written: list[Path] = []
    failed: list[tuple[Path, str]] = []
    try:
        for path, write in jobs:
            try:
                written.append(write(path))
            except (TimescaleError, OSError) as exc:
                reason = exc.reason if isinstance(exc, OutputError) else str(exc)
                failed.append((path, reason))
                continue
            if not quiet:
                print(f"wrote {written[-1]}")
    except KeyboardInterrupt:
        if written:
            print(
                "timescale: kept the files written before the interruption: "
                + ", ".join(str(p) for p in written),
                file=sys.stderr,
            )
        raise
    if failed:
        kept = ", ".join(str(p) for p in written) if written else "none"
        first, why = failed[0]
        others = "".join(f"; also '{p}': {r}" for p, r in failed[1:])
        raise OutputError(str(first), f"{why}{others} (written and kept: {kept})")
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
    """Each scheme's (t, q) for an animation, in time order: a retarget's instant, which the
    series log twice (the same arm state: :mod:`timescale.sim.retarget`), once."""
    names = list(report.results)
    tracks = []
    for n in names:
        t, q = report.results[n].t, report.results[n].q
        once = np.r_[t[1:] != t[:-1], True]
        tracks.append((t, q) if once.all() else (t[once], q[once]))
    return tracks, names


def _goal(report: Any) -> np.ndarray:
    """The goal an animation shows: the last retarget's (``run --retarget``), else the plan's."""
    blocks = report.summary.get("schemes", {}).values()
    last = [b["retargets"][-1]["goal"] for b in blocks if b.get("retargets")]
    return np.array(last[0]) if last else report.plan.path.goal


def html_page(report: Any, path: Path) -> Path:
    """Write the run's Meshcat animation (every scheme side by side, the goal ghost)."""
    from timescale.show.viz import record_html

    tracks, labels = _tracks(report)
    return record_html(
        report.task.robot,
        tracks,
        path,
        goal=_goal(report),
        labels=labels,
        along=_page_path(report),
    )


def _page_path(report: Any) -> Any:
    """The path the page draws (the tool's dashed path, the waypoint ghosts): the plan's; none
    for a run that retargeted, whose first path ends at a goal given up mid-motion (the tool
    traces show where the arm went, the ghost stands at the last goal)."""
    blocks = report.summary["schemes"].values()
    return None if any(b.get("retargets") for b in blocks) else report.plan.path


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
        view_live(
            report.task.robot,
            tracks,
            goal=_goal(report),
            labels=labels,
            along=_page_path(report),
        )
    finally:
        for sig, handler in saved.items():
            signal.signal(sig, handler)


def _retarget_marks(report: Any) -> list[tuple[float, Any]]:
    """(time [s], the goal until then) of each retarget of a ``run --retarget`` report (the
    first scheme's records: every scheme takes a retarget at the same sample), for the
    figure; [] for a run without."""
    blocks = list(report.summary["schemes"].values())
    records = blocks[0].get("retargets") or [] if blocks else []
    goals = [report.task.goal, *(rec["goal"] for rec in records)]
    return [(float(rec["time"]), goals[k]) for k, rec in enumerate(records)]


def add_optimum(report: Any) -> None:
    """Add the exact-model optimum along the task's path (its duration and the times it
    passes the waypoints) and each scheme's time_to_goal_ratio to the summary."""
    from timescale.exceptions import InfeasibleError
    from timescale.experiment import task_optimum
    from timescale.plan.path import LinePath
    from timescale.sim.result import waypoint_parameters

    task = report.task
    path = report.plan.path
    along = "line" if isinstance(path, LinePath) else "path"
    try:  # along the plan's own path, from the same start speed, under the task's own limits
        opt = task_optimum(task, path)
    except InfeasibleError as exc:  # the run stands; only the benchmark number is missing
        report.summary["optimum"] = {"duration": None, "note": f"no exact-model optimum: {exc}"}
        if along == "path":
            report.summary["optimum"]["along"] = along
        for block in report.summary["schemes"].values():
            block["time_to_goal_ratio"] = None
        return
    report.summary["optimum"] = {
        "duration": opt.duration,
        "waypoint_times": opt.time_at(waypoint_parameters(opt.geometry)).tolist(),
    }
    if along == "path":  # (a line's summary keeps its keys)
        report.summary["optimum"]["along"] = along
    for block in report.summary["schemes"].values():
        ttg = block["time_to_goal"]
        block["time_to_goal_ratio"] = (
            None
            if ttg is None
            or opt.duration <= 0
            or block.get("retargets")
            or block.get("speed_factor")
            else ttg / opt.duration
        )  # with retargets the goal is another: each retarget has its own ratio; with a speed
        # factor the operator's pause is in the time, not the motion's quality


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
    p.add_argument(
        "--trajectory",
        metavar="FILE",
        help="write each scheme's planned and executed joint trajectory in the shape of a ROS "
        "JointTrajectory (joint_names; points with positions, velocities, accelerations, "
        "effort, time_from_start), .json or .csv; with time scaling the executed reference has "
        "c applied: the one to replay on a position-controlled robot (default: none)",
    )
    p.add_argument(
        "--trajectory-rate",
        type=float,
        default=100.0,
        metavar="HZ",
        help="sampling rate of --trajectory [Hz] (default: 100)",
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
