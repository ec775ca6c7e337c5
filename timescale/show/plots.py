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
from pathlib import Path
from typing import Any

import numpy as np

from timescale.sim.result import SimulationResult, atomic_write, figure_format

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


def save_figure(fig: Any, path: str | os.PathLike[str], dpi: int = 110) -> Path:
    """Write ``fig`` atomically in the format of ``path``'s extension (PNG/JPEG at ``dpi``;
    SVG with its text as text, searchable and editable) and close it."""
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


def scheme_figure(result: SimulationResult, path: str | os.PathLike[str]) -> Path:
    """Joint positions (with the scheme's reference and the goal) and applied torques (Figs. 3–5)."""
    plt = _pyplot()
    n = result.q.shape[1]
    fig, axes = plt.subplots(2, 1, figsize=(8, 6.5), sharex=True)
    for i in range(n):
        line = axes[0].plot(result.t, result.q[:, i], label=f"q{i + 1} ({result.joint_names[i]})")[
            0
        ]
        axes[0].plot(result.t, result.q_ref[:, i], "--", color=line.get_color(), lw=0.9)
        axes[0].axhline(result.goal[i], color=line.get_color(), lw=0.5, ls=":")
        axes[1].plot(result.t, result.tau[:, i], color=line.get_color(), label=f"tau{i + 1}")
        axes[1].axhline(result.torque_max[i], color=line.get_color(), lw=0.5, ls=":")
        axes[1].axhline(result.torque_min[i], color=line.get_color(), lw=0.5, ls=":")
    for ax in axes:
        ax.axvline(result.t_final, color="0.5", lw=0.8, ls="--")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("position [rad]  (dashed: reference)")
    axes[1].set_ylabel("applied torque [N m]")
    axes[1].set_xlabel("t [s]  (vertical line: planned t_f)")
    if n <= 8:
        axes[0].legend(fontsize=8, loc="lower right")
        axes[1].legend(fontsize=8, loc="upper right")
    fig.suptitle(_TITLES.get(result.scheme, result.scheme))
    fig.tight_layout()
    return _save(fig, path)


def error_figure(results: dict[str, SimulationResult], path: str | os.PathLike[str]) -> Path:
    """Tracking errors e_p of every scheme against its own reference, one panel per joint (Fig. 6)."""
    plt = _pyplot()
    first = next(iter(results.values()))
    n = first.q.shape[1]
    fig, axes = plt.subplots(n, 1, figsize=(8, 2.2 * n + 1), sharex=True, squeeze=False)
    for i in range(n):
        ax = axes[i, 0]
        for name, r in results.items():
            ax.plot(r.t, np.abs(r.error[:, i]), label=name, color=_COLORS.get(name))
        ax.set_yscale("log")
        ax.set_ylim(1e-6, None)
        ax.set_ylabel(f"|e_p{i + 1}| [rad]")
        ax.axvline(first.t_final, color="0.5", lw=0.8, ls="--")
        ax.grid(alpha=0.3, which="both")
    axes[0, 0].legend(fontsize=8)
    axes[-1, 0].set_xlabel("t [s]")
    fig.suptitle("Tracking errors, each against its scheme's own reference")
    fig.tight_layout()
    return _save(fig, path)


def scale_figure(result: SimulationResult, path: str | os.PathLike[str]) -> Path:
    """The time-scaling factor c(t) (Fig. 7)."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(8, 3.5))
    ax.plot(result.t, result.scale, color=_COLORS["time_scaling"])
    ax.axhline(1.0, color="0.5", lw=0.5)
    ax.axvline(result.t_final, color="0.5", lw=0.8, ls="--")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("c(t)")
    ax.set_title("Time-scaling factor c(t)")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return _save(fig, path)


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
) -> Path:
    """Write :func:`overview` (``timescale run --plot``) to ``path``, in the format of its
    extension (.png, .svg, .pdf, .jpg; another is refused before anything is drawn)."""
    figure_format(path)
    fig = overview(results, robot=robot, model=model, goal_tol=goal_tol, note=note)
    return save_figure(fig, path)


def overview(
    results: dict[str, SimulationResult],
    *,
    robot: Any = None,
    model: str | None = None,
    goal_tol: float = 1e-3,
    note: str = "",
) -> Any:
    """The matplotlib Figure of ``timescale run --plot``: one column per scheme (small
    multiples), rows

    1. joint positions q_i [rad] (solid), the scheme's reference q_d (dashed), the goal (dotted);
    2. joint velocities q̇_i as a fraction of their limit (±1 drawn), or in [rad/s] when no
       limit is known (:func:`velocity_limits`);
    3. applied torques as a fraction of their limit (:func:`torque_fraction`, ±1 drawn);
    4. distance to the goal max_i |q_goal,i − q_i| [rad] and tracking error max_i |e_p,i| [rad]
       (log), with the goal band ``goal_tol`` and the time the arm enters it for good;
    5. c(t) of time scaling, when that scheme ran.

    In rows 1–3 colour means the joint (the legend gives each joint's name and limits); in row
    4 the quantity. The title gives the robot, start → goal, the nominal model and the schemes
    (``robot`` a :class:`~timescale.model.robot.Robot`, optional; ``note`` is appended).
    Axes are labelled by their row in ``fig.axes_by_row`` (``"q"``, ``"v"``, ``"tau"``,
    ``"goal"``, ``"c"``: a list of the row's axes, one per scheme).
    """
    plt = _pyplot()
    from matplotlib.lines import Line2D

    names = list(results)
    first = results[names[0]]
    n = first.q.shape[1]
    kinds = tuple(getattr(robot, "joint_kinds", ()) or ("revolute",) * n)
    prismatic = "prismatic" in kinds
    u_q = "rad or m" if prismatic else "rad"
    u_v = "rad/s or m/s" if prismatic else "rad/s"
    vmax = velocity_limits(first, robot)
    colors = _joint_colors(n)
    # joint 1 widest, the last narrowest: where two joints' curves coincide both stay visible
    widths = np.linspace(2.4, 1.0, n) if n > 1 else np.array([1.4])
    rows = ["q", "v", "tau", "goal"] + (["c"] if "time_scaling" in results else [])
    ncol = len(names)
    fig = plt.figure(
        figsize=(max(8.0, 4.8 * ncol), 2.1 * len(rows) + 1.6 + 0.22 * n / max(1, min(n, 3))),
        layout="constrained",
    )
    axs = fig.subplots(len(rows), ncol, sharex=True, sharey="row", squeeze=False)
    row = {name: k for k, name in enumerate(rows)}
    limit_style: dict[str, Any] = {"color": "0.25", "lw": 0.9, "ls": "-."}
    free: list[Any] = []  # the cells of row 5 beside c(t), where the legends go
    for j, scheme in enumerate(names):
        r = results[scheme]
        ax = axs[row["q"], j]
        for i in range(n):
            ax.plot(r.t, r.q[:, i], color=colors[i], lw=widths[i])
            ax.plot(r.t, r.q_ref[:, i], color=colors[i], lw=0.8, ls="--")
            ax.axhline(r.goal[i], color=colors[i], lw=0.9, ls=":")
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
            if scheme == "time_scaling":
                ax.plot(r.t, r.scale, color="tab:green", lw=1.3)
                ax.axhline(1.0, color="0.25", lw=0.8, ls="-.")
                ax.yaxis.set_tick_params(labelleft=True)  # its own scale, not the row's
                if ncol > 1:  # the label on the right keeps the columns the same width
                    ax.yaxis.tick_right()
                    ax.yaxis.set_label_position("right")
            else:  # c(t) exists for time scaling only: this cell holds a legend instead
                ax.axis("off")
                free.append(ax)
                axs[row["goal"], j].xaxis.set_tick_params(labelbottom=True)
                axs[row["goal"], j].set_xlabel("t [s]")
        for ax in axs[:, j] if scheme == "time_scaling" or "c" not in row else axs[:-1, j]:
            ax.axvline(r.t_final, color="0.45", lw=0.8, ls=(0, (5, 3)))
            ax.grid(alpha=0.3)
        axs[-1, j].set_xlabel("t [s]")
    axs[row["q"], 0].set_ylabel(f"position q [{u_q}]")
    axs[row["v"], 0].set_ylabel(f"velocity q̇ [{u_v}]" if vmax is None else "velocity q̇ / q̇_max [–]")
    axs[row["tau"], 0].set_ylabel("torque τ / its limit [–]")
    axs[row["goal"], 0].set_ylabel(f"to goal, tracking error [{u_q}]")
    if "c" in row:
        axs[row["c"], names.index("time_scaling")].set_ylabel("time scale c(t) [–]")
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
        joints.append(Line2D([], [], color=colors[i], lw=2, label=label))
    keys = [
        Line2D([], [], color="k", lw=1.3, label="measured (rows 1–3: colour = joint)"),
        Line2D([], [], color="k", lw=0.8, ls="--", label="the scheme's reference q_d"),
        Line2D([], [], color="k", lw=0.9, ls=":", label="goal q_goal"),
        Line2D([], [], **limit_style, label="limit (±1): velocity, torque"),
        Line2D(
            [],
            [],
            color="0.45",
            lw=0.8,
            ls=(0, (5, 3)),
            label=f"planned t_f = {first.t_final:.3f} s",
        ),
        Line2D([], [], color="k", lw=1.1, label="distance to goal max_i |q_goal,i − q_i|"),
        Line2D([], [], color="0.7", lw=2.6, label="tracking error max_i |e_p,i|"),
        Line2D([], [], color="tab:red", lw=0.9, ls="--", label=f"goal band {goal_tol:g} {u_q}"),
        Line2D(
            [], [], color="tab:red", lw=0.9, ls=":", label="time to goal (in the band for good)"
        ),
    ]
    legend = {"fontsize": 8, "frameon": False, "alignment": "left"}
    jcols = 1 if n <= 8 else 2
    placed = []
    if len(free) >= 2 and n <= 16:
        placed.append(
            free[0].legend(handles=joints, loc="upper left", title="joints", ncol=jcols, **legend)
        )
        placed.append(free[1].legend(handles=keys, loc="upper left", title="lines", **legend))
    elif len(free) == 1 and n <= 4:
        placed.append(free[0].legend(handles=joints + keys, loc="upper left", **legend))
    else:
        fig.legend(handles=joints, loc="outside lower left", title="joints", ncol=jcols, **legend)
        fig.legend(handles=keys, loc="outside lower right", ncol=2, title="lines", **legend)
    for leg in placed:  # drawn in an empty cell: it must not widen the layout's columns
        leg.set_in_layout(False)
    who = getattr(robot, "name", None) or "run"
    line1 = f"{who}: {', '.join(names)}" + (f", nominal model '{model}'" if model else "") + note
    line2 = f"start {_fmt_q(first.start)} → goal {_fmt_q(first.goal)} [{u_q}]"
    fig.suptitle(line1 + "\n" + line2, fontsize=11)
    fig.axes_by_row = {name: list(axs[k, :]) for name, k in row.items()}
    return fig
