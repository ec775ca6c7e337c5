"""Figures: the paper's Figs. 3–7 (``timescale paper``) and the overview of one run
(``timescale run --plot``); matplotlib, imported lazily, Agg backend.

The format follows the file's extension (.png, .svg, .pdf, .jpg;
:data:`timescale.sim.result.FIGURE_FORMATS`);
any other is refused before anything is drawn.
"""

from __future__ import annotations

import io
import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from timescale.sim.result import SimulationResult, atomic_write, figure_format, path_waypoints

if TYPE_CHECKING:
    from timescale.plan.path import JointPath

_TITLES = {
    "tracking": "Trajectory tracking control, eq. (22)",
    "dahl_nielsen": "Dahl and Nielsen scheme, eqs. (38)-(42)",
    "time_scaling": "Dynamic time scaling, eqs. (28), (33)-(35)",
}
_COLORS = {"tracking": "tab:red", "dahl_nielsen": "tab:blue", "time_scaling": "tab:green"}


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


#: resolution of the paper's figures (``timescale paper``) [dots per inch]
PAPER_DPI = 150
#: resolution of the overview of ``timescale run --plot`` [dots per inch]
OVERVIEW_DPI = 110


def save_figure(fig: Any, path: str | os.PathLike[str], dpi: int = OVERVIEW_DPI) -> Path:
    """Write ``fig`` atomically in the format of ``path``'s extension (PNG/JPEG at ``dpi``
    [1/in]; SVG with its text as text, searchable and editable) and close it."""
    plt = _pyplot()
    buf = io.BytesIO()
    try:
        fmt = figure_format(path)
        with plt.rc_context({"svg.fonttype": "none"}):
            fig.savefig(buf, format=fmt, dpi=dpi)
    finally:
        plt.close(fig)
    return atomic_write(path, lambda fh: fh.write(buf.getvalue()))


_save = save_figure


def plain_numbers(ax: Any) -> None:
    """Tick labels of ``ax``'s linear axes as the values themselves: no offset ("+1") and no
    common factor ("1e-5") written at the axis's end, which a reader easily misses."""
    for axis in (ax.xaxis, ax.yaxis):
        formatter = axis.get_major_formatter()
        if hasattr(formatter, "set_useOffset"):
            formatter.set_useOffset(False)
            formatter.set_scientific(False)


def scale_limits(c: np.ndarray) -> tuple[float, float]:
    """The c(t) axis [–]: [min(c_min, 0.9), max(c_max, 1.02)] with a 2 % margin beyond a c
    that leaves that band, so that a c moving by 1e-5 reads as flat at 1 and a dip to 0.76 as
    a dip (NaN samples ignored; all NaN: the band itself)."""
    finite = c[np.isfinite(c)]
    lo, hi = (float(finite.min()), float(finite.max())) if finite.size else (1.0, 1.0)
    span = max(hi, 1.02) - min(lo, 0.9)
    bottom = 0.9 if lo >= 0.9 else lo - 0.02 * span
    top = 1.02 if hi <= 1.02 else hi + 0.02 * span
    return bottom, top


def _paper_legend(ax: Any, handles: list[Any]) -> None:
    """A legend right of the axes, outside the data: it never covers a curve or a limit line."""
    ax.legend(
        handles=handles, fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0
    )


def scheme_figure(result: SimulationResult, path: str | os.PathLike[str]) -> Path:
    """Write :func:`scheme_plot` to ``path`` at :data:`PAPER_DPI` (Figs. 3–5)."""
    return _save(scheme_plot(result), path, dpi=PAPER_DPI)


def scheme_plot(result: SimulationResult) -> Any:
    """The Figure of joint positions (with the scheme's reference and the goal) and applied
    torques with their limits (Figs. 3–5); every line is named in the legends right of the
    panels, outside the data, so that no legend covers a curve or a limit line."""
    plt = _pyplot()
    from matplotlib.lines import Line2D

    n = result.q.shape[1]
    fig, axes = plt.subplots(2, 1, figsize=(9.0, 6.5), sharex=True, layout="constrained")
    q_keys, tau_keys = [], []
    for i in range(n):
        line = axes[0].plot(result.t, result.q[:, i])[0]
        color = line.get_color()
        axes[0].plot(result.t, result.q_ref[:, i], "--", color=_darker(color), lw=0.9)
        axes[0].axhline(result.goal[i], color=color, lw=0.6, ls=":")
        axes[1].plot(result.t, result.tau[:, i], color=color)
        axes[1].axhline(result.torque_max[i], color=color, lw=0.6, ls=":")
        axes[1].axhline(result.torque_min[i], color=color, lw=0.6, ls=":")
        if n <= 8:
            q_keys.append(Line2D([], [], color=color, label=f"q{i + 1} ({result.joint_names[i]})"))
            tau_keys.append(
                Line2D(
                    [],
                    [],
                    color=color,
                    label=f"τ{i + 1} ({result.joint_names[i]}), "
                    + _limit_text(result.torque_min[i], result.torque_max[i], "N m"),
                )
            )
    t_f = Line2D(
        [], [], color="0.5", lw=0.8, ls="--", label=f"planned t_f = {result.t_final:.4g} s"
    )
    q_keys += [
        Line2D([], [], color="0.3", lw=0.9, ls="--", label="reference q_d (dashed)"),
        Line2D([], [], color="0.3", lw=0.6, ls=":", label="goal (dotted)"),
        t_f,
    ]
    tau_keys += [Line2D([], [], color="0.3", lw=0.6, ls=":", label="torque limits (dotted)"), t_f]
    for ax in axes:
        ax.axvline(result.t_final, color="0.5", lw=0.8, ls="--")
        ax.grid(alpha=0.3)
        plain_numbers(ax)
    axes[0].set_ylabel("position q [rad]")
    axes[1].set_ylabel("applied torque τ [N m]")
    axes[1].set_xlabel("t [s]")
    _paper_legend(axes[0], q_keys)
    _paper_legend(axes[1], tau_keys)
    fig.suptitle(_TITLES.get(result.scheme, result.scheme))
    return fig


def error_figure(results: dict[str, SimulationResult], path: str | os.PathLike[str]) -> Path:
    """Write :func:`error_plot` to ``path`` at :data:`PAPER_DPI` (Fig. 6)."""
    return _save(error_plot(results), path, dpi=PAPER_DPI)


def error_plot(results: dict[str, SimulationResult]) -> Any:
    """The Figure of the tracking errors e_p of every scheme against its own reference, one
    panel per joint (Fig. 6)."""
    plt = _pyplot()
    from matplotlib.lines import Line2D

    first = next(iter(results.values()))
    n = first.q.shape[1]
    fig, axes = plt.subplots(
        n, 1, figsize=(9.0, 2.2 * n + 1), sharex=True, squeeze=False, layout="constrained"
    )
    for i in range(n):
        ax = axes[i, 0]
        for name, r in results.items():
            ax.plot(r.t, np.abs(r.error[:, i]), label=name, color=_COLORS.get(name))
        ax.set_yscale("log")
        ax.set_ylim(1e-6, None)
        ax.set_ylabel(f"|e_p{i + 1}| [rad]")
        ax.axvline(first.t_final, color="0.5", lw=0.8, ls="--")
        ax.grid(alpha=0.3, which="both")
        plain_numbers(ax)
    handles = [Line2D([], [], color=_COLORS.get(name), label=name) for name in results]
    handles.append(
        Line2D([], [], color="0.5", lw=0.8, ls="--", label=f"planned t_f = {first.t_final:.4g} s")
    )
    _paper_legend(axes[0, 0], handles)
    axes[-1, 0].set_xlabel("t [s]")
    fig.suptitle("Tracking errors, each against its scheme's own reference")
    return fig


def scale_figure(result: SimulationResult, path: str | os.PathLike[str]) -> Path:
    """Write :func:`scale_plot` to ``path`` at :data:`PAPER_DPI` (Fig. 7)."""
    return _save(scale_plot(result), path, dpi=PAPER_DPI)


def scale_plot(result: SimulationResult) -> Any:
    """The Figure of the time-scaling factor c(t) (Fig. 7), on the fixed scale of
    :func:`scale_limits`."""
    plt = _pyplot()
    from matplotlib.lines import Line2D

    fig, ax = plt.subplots(figsize=(9.0, 3.5), layout="constrained")
    ax.plot(result.t, result.scale, color=_COLORS["time_scaling"])
    ax.axhline(1.0, color="0.5", lw=0.6, ls=":")
    ax.axvline(result.t_final, color="0.5", lw=0.8, ls="--")
    ax.set_ylim(*scale_limits(result.scale))
    ax.set_xlabel("t [s]")
    ax.set_ylabel("c(t) [–]")
    ax.set_title("Time-scaling factor c(t)")
    ax.grid(alpha=0.3)
    plain_numbers(ax)
    _paper_legend(
        ax,
        [
            Line2D([], [], color=_COLORS["time_scaling"], label="c(t)"),
            Line2D([], [], color="0.5", lw=0.6, ls=":", label="c = 1: the plan's own speed"),
            Line2D(
                [], [], color="0.5", lw=0.8, ls="--", label=f"planned t_f = {result.t_final:.4g} s"
            ),
        ],
    )
    return fig


def _darker(color: Any, amount: float = 0.45) -> tuple[float, float, float]:
    """``color`` mixed with ``amount`` of black: a line drawn on top of one in ``color`` (the
    reference over the measured position) stays visible where the two coincide."""
    from matplotlib.colors import to_rgb

    r, g, b = to_rgb(color)
    k = 1.0 - amount
    return (r * k, g * k, b * k)


#: what each scheme's column is called in the overview (the paper's equations)
_SHORT = {
    "tracking": "trajectory tracking, eq. (22)",
    "dahl_nielsen": "Dahl–Nielsen, eqs. (38)–(42)",
    "time_scaling": "dynamic time scaling, eqs. (28), (33)–(35)",
}


def _joint_colors(n: int) -> list[Any]:
    """One distinct colour per joint: tab10 up to 10 joints, tab20 up to 20, then viridis."""
    import matplotlib

    if n <= 10:
        return [f"C{i}" for i in range(n)]
    if n <= 20:
        cmap = matplotlib.colormaps["tab20"]
        return [cmap(i) for i in range(n)]
    cmap = matplotlib.colormaps["viridis"]
    return [cmap(i / max(1, n - 1)) for i in range(n)]


def velocity_limits(result: SimulationResult, robot: Any = None) -> np.ndarray | None:
    """The joint velocity limits q̇_max [rad/s or m/s], shape (n,), to draw: the result's own
    (``result.velocity_max``, when the run enforced them), else the robot's, else the URDF's
    ``<limit velocity>``; None if none is known (or one is not finite and positive)."""
    for source in (result, robot):
        vmax = getattr(source, "velocity_max", None)
        if vmax is not None:
            break
    else:
        model = getattr(robot, "model", None)
        vmax = None if model is None else getattr(model, "velocityLimit", None)
    if vmax is None:
        return None
    arr = np.asarray(vmax, dtype=float).reshape(-1)
    n = result.q.shape[1]
    if arr.size != n or not np.all(np.isfinite(arr) & (arr > 0)):
        return None
    return arr


def torque_fraction(result: SimulationResult) -> np.ndarray:
    """The applied torque as a fraction of the limit on its side, (m, n): τ/τ^max for τ ≥ 0,
    τ/|τ^min| for τ < 0, so ±1 is the limit whatever the joint (and asymmetric limits too)."""
    tau = result.tau
    return np.where(tau >= 0, tau / result.torque_max, tau / np.abs(result.torque_min))


def _fmt_q(q: np.ndarray) -> str:
    return "(" + ", ".join(f"{x:.4g}" for x in q) + ")"


def _limit_text(tmin: float, tmax: float, unit: str) -> str:
    if math.isclose(-tmin, tmax, rel_tol=1e-9):
        return f"|τ| ≤ {tmax:.4g} {unit}"
    return f"τ ∈ [{tmin:.4g}, {tmax:.4g}] {unit}"


def overview_figure(
    results: dict[str, SimulationResult],
    path: str | os.PathLike[str],
    *,
    robot: Any = None,
    model: str | None = None,
    goal_tol: float = 1e-3,
    note: str = "",
    accel_max: Any = None,
    along: JointPath | None = None,
    retargets: Sequence[tuple[float, Any]] = (),
    speed_factor: dict[str, np.ndarray] | None = None,
) -> Path:
    """Write :func:`overview` (``timescale run --plot``) to ``path``, in the format of its
    extension (.png, .svg, .pdf, .jpg; another is refused before anything is drawn)."""
    figure_format(path)
    fig = overview(
        results,
        robot=robot,
        model=model,
        goal_tol=goal_tol,
        note=note,
        accel_max=accel_max,
        along=along,
        retargets=retargets,
        speed_factor=speed_factor,
    )
    return save_figure(fig, path)


#: the time axis ends this much past the last scheme's settling (:func:`time_window`) [–]
_WINDOW_MARGIN = 0.25
#: c(t) has settled when |c − 1| stays below this [–]
_SCALE_SETTLED = 1e-3


def settling_time(result: SimulationResult, goal_tol: float) -> float:
    """When the motion and its settling are over [s]: the latest of the planned t_f, the time
    to goal at ``goal_tol`` [rad or m], the time after which every joint stays within
    ``goal_tol``/10 of where it ends, and (time scaling) the time after which c(t) stays
    within 1e-3 of 1. The end of the run where one of them never happens."""
    t = result.t
    end = float(t[-1])
    times = [result.t_final]
    ttg = result.time_to_goal(goal_tol)
    times.append(end if ttg is None else ttg)
    moving = np.max(np.abs(result.q - result.q[-1]), axis=1) > goal_tol / 10.0
    scaled = np.abs(result.scale - 1.0) > _SCALE_SETTLED  # NaN (not time scaling): False
    for outside in (moving, scaled):
        idx = np.flatnonzero(outside)
        if idx.size:
            times.append(float(t[min(int(idx[-1]) + 1, t.size - 1)]))
    return min(end, max(times))


def time_window(results: dict[str, SimulationResult], goal_tol: float) -> tuple[float, float]:
    """The time axis of the overview [s]: from the start to 25 % past the latest
    :func:`settling_time` of the schemes, the whole run if that is 90 % of it or more."""
    start = min(float(r.t[0]) for r in results.values())
    end = max(float(r.t[-1]) for r in results.values())
    settled = max(settling_time(r, goal_tol) for r in results.values())
    stop = start + (1.0 + _WINDOW_MARGIN) * (settled - start)
    if stop >= start + 0.9 * (end - start):
        return start, end
    return start, max(stop, start + 0.05 * (end - start))


def overview(
    results: dict[str, SimulationResult],
    *,
    robot: Any = None,
    model: str | None = None,
    goal_tol: float = 1e-3,
    note: str = "",
    accel_max: Any = None,
    along: JointPath | None = None,
    retargets: Sequence[tuple[float, Any]] = (),
    speed_factor: dict[str, np.ndarray] | None = None,
) -> Any:
    """The matplotlib Figure of ``timescale run --plot``: one column per scheme (small
    multiples), rows

    1. joint positions q_i [rad] (solid), the scheme's reference q_d (dashed, a darker shade
       of the joint's colour drawn on top, so it shows where tracking is tight), the goal
       (dotted); along a path through waypoints (``along``, a
       :class:`~timescale.plan.path.JointPath` with more than its start and goal), each via
       waypoint k at the time the scheme's reference passes it
       (:meth:`~timescale.sim.result.SimulationResult.waypoint_times`): a grey vertical line
       numbered k at the top, and the waypoint's values q_k,i as diamonds in the joints'
       colours (where a corner is blended the reference passes within the deviation of them);
    2. joint velocities q̇_i as a fraction of their limit (±1 drawn), or in [rad/s] when no
       limit is known (:func:`velocity_limits`);
    3. applied torques as a fraction of their limit (:func:`torque_fraction`, ±1 drawn);
    4. distance to the goal max_i |q_goal,i − q_i| [rad] and tracking error max_i |e_p,i| [rad]
       (log), with the goal band ``goal_tol`` and the time the arm enters it for good;
    5. c(t) of time scaling, when that scheme ran, on the fixed scale of :func:`scale_limits`;
       with an operator's speed factor (``speed_factor``: per scheme f at each of its samples,
       ``run --speed-factor``) f(t) beside it (orange, dashed), in every scheme's cell, the
       scale then covering [0, 1].

    The time axis is the motion and its settling (:func:`time_window`); the title says when the
    run goes on beyond it. No axis uses an offset or a common factor
    (:func:`plain_numbers`). In rows 1–3 colour means the joint (the legend gives each joint's
    name and limits, ``accel_max`` [rad/s² or m/s²] too when given: a scalar or one value per
    joint, inf for none); in row 4 the quantity. The title gives the robot, start → goal, the
    nominal model and the schemes (``robot`` a :class:`~timescale.model.robot.Robot`,
    optional; ``note`` is appended). Axes are labelled by their row in ``fig.axes_by_row``
    (``"q"``, ``"v"``, ``"tau"``, ``"goal"``, ``"c"``: a list of the row's axes, one per
    scheme).
    """
    plt = _pyplot()
    from matplotlib.legend_handler import HandlerTuple
    from matplotlib.lines import Line2D

    names = list(results)
    first = results[names[0]]
    n = first.q.shape[1]
    kinds = tuple(getattr(robot, "joint_kinds", ()) or ("revolute",) * n)
    prismatic = "prismatic" in kinds
    u_q = "rad or m" if prismatic else "rad"
    u_v = "rad/s or m/s" if prismatic else "rad/s"
    u_a = "rad/s² or m/s²" if prismatic else "rad/s²"
    vmax = velocity_limits(first, robot)
    amax = None if accel_max is None else np.broadcast_to(np.asarray(accel_max, float), (n,))
    colors = _joint_colors(n)
    # joint 1 widest, the last narrowest: where two joints' curves coincide both stay visible
    widths = np.linspace(2.4, 1.0, n) if n > 1 else np.array([1.4])
    factors = {k: np.asarray(f) for k, f in (speed_factor or {}).items() if k in results}
    rows = ["q", "v", "tau", "goal"] + (["c"] if "time_scaling" in results or factors else [])
    vias = 0 if along is None else path_waypoints(along).shape[0] - 2  # waypoints between
    ncol = len(names)
    fig = plt.figure(
        figsize=(max(8.0, 4.8 * ncol), 2.1 * len(rows) + 1.6 + 0.22 * n / max(1, min(n, 3))),
        layout="constrained",
    )
    axs = fig.subplots(len(rows), ncol, sharex=True, sharey="row", squeeze=False)
    row = {name: k for k, name in enumerate(rows)}
    limit_style: dict[str, Any] = {"color": "0.25", "lw": 0.9, "ls": "-."}
    ref_colors = [_darker(c) for c in colors]
    free: list[Any] = []  # the cells of row 5 beside c(t), where the legends go
    for j, scheme in enumerate(names):
        r = results[scheme]
        ax = axs[row["q"], j]
        for i in range(n):
            ax.plot(r.t, r.q[:, i], color=colors[i], lw=widths[i])
            ax.axhline(r.goal[i], color=colors[i], lw=0.9, ls=":")
        for i in range(n):  # on top of every measured curve
            ax.plot(r.t, r.q_ref[:, i], color=ref_colors[i], lw=0.9, ls="--", zorder=2.5)
        if vias and along is not None:
            _mark_waypoints(ax, r, along, colors)
        ax = axs[row["v"], j]
        for i in range(n):
            v = r.v[:, i] if vmax is None else r.v[:, i] / vmax[i]
            ax.plot(r.t, v, color=colors[i], lw=widths[i])
        if vmax is not None:
            for y in (-1.0, 1.0):
                ax.axhline(y, **limit_style)
        ax = axs[row["tau"], j]
        frac = torque_fraction(r)
        for i in range(n):
            ax.plot(r.t, frac[:, i], color=colors[i], lw=widths[i])
        for y in (-1.0, 1.0):
            ax.axhline(y, **limit_style)
        ax = axs[row["goal"], j]
        dist = np.max(np.abs(r.goal - r.q), axis=1)
        err = np.max(np.abs(r.error), axis=1)
        floor = goal_tol / 1e4
        ax.semilogy(r.t, np.maximum(err, floor), color="0.7", lw=2.6)  # under: wider
        ax.semilogy(r.t, np.maximum(dist, floor), color="k", lw=1.1)
        ax.axhline(goal_tol, color="tab:red", lw=0.9, ls="--")
        ttg = r.time_to_goal(goal_tol)
        if ttg is None:
            text = f"never within {goal_tol:g} {u_q} for good"
        else:
            ax.axvline(ttg, color="tab:red", lw=0.9, ls=":")
            text = f"within {goal_tol:g} {u_q} from t = {ttg:.3f} s"
        axs[row["q"], j].set_title(f"{_SHORT.get(scheme, scheme)}\n{text}", fontsize=10)
        if "c" in row:
            ax = axs[row["c"], j]
            if scheme == "time_scaling" or scheme in factors:
                if scheme == "time_scaling":
                    ax.plot(r.t, r.scale, color="tab:green", lw=1.3)
                ax.axhline(1.0, color="0.25", lw=0.8, ls="-.")
                ax.yaxis.set_tick_params(labelleft=True)  # its own scale, not the row's
                lo, hi = scale_limits(r.scale) if scheme == "time_scaling" else (1.0, 1.0)
                if scheme in factors:  # the operator's f(t) beside c: the scale covers [0, 1]
                    ax.plot(r.t, factors[scheme], color="tab:orange", lw=1.3, ls="--")
                    lo, hi = min(lo, -0.05), max(hi, 1.05)
                ax.set_ylim(lo, hi)
                if ncol > 1:  # the label on the right keeps the columns the same width
                    ax.yaxis.tick_right()
                    ax.yaxis.set_label_position("right")
            else:  # c(t) exists for time scaling only: this cell holds a legend instead
                ax.axis("off")
                free.append(ax)
                axs[row["goal"], j].xaxis.set_tick_params(labelbottom=True)
                axs[row["goal"], j].set_xlabel("t [s]")
        drawn = scheme == "time_scaling" or scheme in factors or "c" not in row
        for ax in axs[:, j] if drawn else axs[:-1, j]:
            ax.axvline(r.t_final, color="0.45", lw=0.8, ls=(0, (5, 3)))
            for t_k, _ in retargets:
                ax.axvline(t_k, **_RETARGET_LINE)
            ax.grid(alpha=0.3)
            plain_numbers(ax)
        axs[-1, j].set_xlabel("t [s]")
    t_lo, t_hi = time_window(results, goal_tol)
    axs[0, 0].set_xlim(t_lo, t_hi)
    run_end = max(float(r.t[-1]) for r in results.values())
    # the title says when the run goes on, settled, beyond the axis
    shown = (
        f"; t shown to {t_hi:.3g} s of the {run_end:.3g} s run (settled)" if t_hi < run_end else ""
    )
    axs[row["q"], 0].set_ylabel(f"position q [{u_q}]")
    axs[row["v"], 0].set_ylabel(f"velocity q̇ [{u_v}]" if vmax is None else "velocity q̇ / q̇_max [–]")
    axs[row["tau"], 0].set_ylabel("torque τ / its limit [–]")
    axs[row["goal"], 0].set_ylabel(f"to goal, tracking error [{u_q}]")
    if "c" in row:
        label_at = (
            names.index("time_scaling")
            if "time_scaling" in names
            else names.index(next(iter(factors)))
        )
        label = "time scale c(t) [–]" if "time_scaling" in names else ""
        if factors:
            label = (label + ", " if label else "") + "speed factor f(t) [–]"
        axs[row["c"], label_at].set_ylabel(label)
    top = max(
        1.15, 1.05 * float(np.nanmax([np.abs(torque_fraction(r)).max() for r in results.values()]))
    )
    axs[row["tau"], 0].set_ylim(-top, top)
    axs[row["goal"], 0].set_ylim(bottom=floor)

    unit_t = "N or N m" if prismatic else "N m"
    joints = []
    for i in range(n):
        label = f"q{i + 1} {first.joint_names[i]}: {_limit_text(first.torque_min[i], first.torque_max[i], unit_t)}"
        if vmax is not None:
            label += f", |q̇| ≤ {vmax[i]:.4g} {u_v}"
        if amax is not None and math.isfinite(float(amax[i])):
            label += f", |q̈| ≤ {float(amax[i]):.4g} {u_a}"
        joints.append(Line2D([], [], color=colors[i], lw=2, label=label))
    measured = tuple(Line2D([], [], color=c, lw=2.0) for c in colors[:10])
    keys = [
        measured,
        Line2D([], [], color="0.25", lw=0.9, ls="--"),
        Line2D([], [], color="0.3", lw=0.9, ls=":"),
        Line2D([], [], **limit_style),
        Line2D([], [], color="0.45", lw=0.8, ls=(0, (5, 3))),
        Line2D([], [], color="k", lw=1.1),
        Line2D([], [], color="0.7", lw=2.6),
        Line2D([], [], color="tab:red", lw=0.9, ls="--"),
        Line2D([], [], color="tab:red", lw=0.9, ls=":"),
    ]
    key_labels = [
        "measured q, q̇, τ (rows 1–3, colour = joint)",
        "the scheme's reference q_d (darker, dashed)",
        "goal q_goal",
        "limit (±1): velocity, torque",
        f"planned t_f = {first.t_final:.3f} s",
        "distance to goal max_i |q_goal,i − q_i|",
        "tracking error max_i |e_p,i|",
        f"goal band {goal_tol:g} {u_q}",
        "time to goal (in the band for good)",
    ]
    if vias:
        keys.append(
            (
                Line2D([], [], **_WAYPOINT_LINE),
                Line2D([], [], color="0.55", mfc="0.55", **_WAYPOINT_MARK),
            )
        )
        key_labels.append("waypoint k: the reference passes it, its values q_k")
    if factors:
        keys.append(Line2D([], [], color="tab:orange", lw=1.3, ls="--"))
        key_labels.append("speed factor f (the operator's; c of time scaling acts on top)")
    if retargets:
        keys.append(Line2D([], [], **_RETARGET_LINE))
        key_labels.append("retarget: the goal changes, a new plan from the reference")
    legend = {
        "fontsize": 8,
        "frameon": False,
        "alignment": "left",
        "handler_map": {tuple: HandlerTuple(ndivide=None, pad=0.0)},
    }
    jcols = 1 if n <= 8 else 2
    placed = []
    if len(free) >= 2 and n <= 16:
        placed.append(
            free[0].legend(handles=joints, loc="upper left", title="joints", ncol=jcols, **legend)
        )
        placed.append(free[1].legend(keys, key_labels, loc="upper left", title="lines", **legend))
    elif len(free) == 1 and n <= 4:
        placed.append(
            free[0].legend(
                joints + keys,
                [h.get_label() for h in joints] + key_labels,
                loc="upper left",
                **legend,
            )
        )
    elif ncol == 1 and n <= 16:  # one legend below, joints in its left column, lines right
        pad = [Line2D([], [], alpha=0.0)] * max(0, len(keys) - n)
        fig.legend(
            joints + pad + keys,
            [h.get_label() for h in joints] + [""] * len(pad) + key_labels,
            loc="outside lower center",
            ncol=2,
            **legend,
        )
    else:
        fig.legend(handles=joints, loc="outside lower left", title="joints", ncol=jcols, **legend)
        fig.legend(keys, key_labels, loc="outside lower right", ncol=2, title="lines", **legend)
    for leg in placed:  # drawn in an empty cell: it must not widen the layout's columns
        leg.set_in_layout(False)
    who = getattr(robot, "name", None) or "run"
    line1 = f"{who}: {', '.join(names)}" + (f", nominal model '{model}'" if model else "") + note
    line2 = f"start {_fmt_q(first.start)} → goal {_fmt_q(first.goal)} [{u_q}]"
    if vias:  # a line of its own: with 6 or 7 joints the start → goal line is full already
        plural = "s" if vias > 1 else ""
        line2 += f"\nvia {vias} waypoint{plural} ({getattr(along, 'kind', 'path')})"
    if retargets:  # the series' goal is the last one: say which goals came before, and when
        before = ", ".join(f"{_fmt_q(np.asarray(g))} until {t_k:.3g} s" for t_k, g in retargets)
        line2 += f"\nretargeted: goal {before}"
    line2 += shown
    fig.suptitle(line1 + "\n" + line2, fontsize=11)
    fig.axes_by_row = {name: list(axs[k, :]) for name, k in row.items()}
    return fig


#: how a retarget's instant is drawn on every panel (:func:`overview`)
_RETARGET_LINE: dict[str, Any] = {"color": "tab:purple", "lw": 1.0, "ls": "-.", "zorder": 1.5}
#: how the passing of a via waypoint is drawn on the position panels (:func:`overview`)
_WAYPOINT_LINE: dict[str, Any] = {"color": "0.55", "lw": 0.9, "ls": "-", "zorder": 1.5}
_WAYPOINT_MARK: dict[str, Any] = {
    "marker": "D",
    "ms": 5.0,
    "ls": "none",
    "mec": "k",
    "mew": 0.6,
    "zorder": 3.0,
}


def _mark_waypoints(ax: Any, result: SimulationResult, along: JointPath, colors: list[Any]) -> int:
    """Draw the via waypoints of ``along`` on the position panel ``ax`` at the times the
    scheme's reference passes them (:data:`_WAYPOINT_LINE`, :data:`_WAYPOINT_MARK`); the
    number of waypoints marked (one it never passes is left out)."""
    from matplotlib.transforms import blended_transform_factory

    W = path_waypoints(along)
    times = result.waypoint_times(along)
    top = blended_transform_factory(ax.transData, ax.transAxes)
    marked = 0
    for k in range(1, W.shape[0] - 1):
        t_k = times[k]
        if t_k is None:
            continue
        ax.axvline(t_k, **_WAYPOINT_LINE)
        ax.text(t_k, 0.985, f" {k + 1}", transform=top, fontsize=7, color="0.35", va="top")
        for i, value in enumerate(W[k]):
            ax.plot([t_k], [value], color=colors[i], mfc=colors[i], **_WAYPOINT_MARK)
        marked += 1
    return marked
