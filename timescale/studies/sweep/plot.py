"""The sweep's figure: :func:`plot_sweep` (matplotlib, imported lazily)."""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from timescale.studies.sweep.analysis import _axis_value, _others_nominal, varied_axes
from timescale.studies.sweep.spec import SweepSpec

#: what each axis sweeps, and its unit, for the figure's x axes
AXIS_LABELS = {
    "payload": "payload on the last link [× its mass]",
    "mass_scale": "mass and inertia of every link [× URDF]",
    "friction_scale": "viscous and Coulomb friction [× URDF]",
    "noise_q": "sensor noise on q, std [rad]",
    "noise_v": "sensor noise on q̇, std [rad/s]",
    "rate": "control rate [Hz]",
}
#: the schemes' colours (as in the paper figures) and the models' line styles and markers
_SCHEME_COLORS = {"tracking": "tab:red", "dahl_nielsen": "tab:blue", "time_scaling": "tab:green"}
_MODEL_STYLES = {
    "diagonal": ("-", "o"),
    "diagonal+gravity": ("--", "s"),
    "full": (":", "^"),
}


def _worst(at: Sequence[dict[str, Any]]) -> tuple[float, float, str]:
    """(worst peak error [rad], worst time-to-goal ratio, verdict) over the cells ``at`` one
    axis value: verdict "failed" if some run failed, "missed" if some never reached the goal
    band, else "" (the ratio is then the worst one)."""
    pe = [r["peak_error"] for r in at if r["peak_error"] is not None]
    rt = [r["time_to_goal_ratio"] for r in at if r["time_to_goal_ratio"] is not None]
    if any(r["failure"] for r in at):
        verdict = "failed"
    elif not all(r["reached"] for r in at):
        verdict = "missed"
    else:
        verdict = ""
    return (max(pe) if pe else math.nan, max(rt) if rt else math.nan, verdict)


def plot_sweep(
    rows: Sequence[dict[str, Any]], path: str | os.PathLike[str], spec: SweepSpec | None = None
) -> Path:
    """Write :func:`sweep_figure` of ``rows`` to ``path`` atomically, in the format of its
    extension (.png, .svg, .pdf, .jpg; another is refused before anything is drawn)."""
    from timescale.show.plots import save_figure
    from timescale.sim.result import figure_format

    figure_format(path)
    return save_figure(sweep_figure(rows, spec), path)


def sweep_figure(rows: Sequence[dict[str, Any]], spec: SweepSpec | None = None) -> Any:
    """Peak error and time-to-goal ratio against each varied axis, one line per model × scheme.

    Each point is the worst cell at that axis value (max over the other axes; for a sweep of
    ``design="axes"`` only the cells with the other axes nominal). Colour is the scheme, line
    style and marker the nominal model; the lines are spread sideways by a few per cent of the
    axis so that coinciding ones stay visible. The peak-error threshold and the optimum
    (ratio 1) are drawn and labelled; a value where some cell never reached the goal band, or
    failed, has no ratio: it is marked in a band above the ratios ("goal not reached",
    "failed"), never as a ratio. x axes say what they sweep, with its unit (:data:`AXIS_LABELS`);
    a continuous controller sits at the right end of the rate axis. Returns the matplotlib
    Figure (row 0: peak error, row 1: ratio; one column per axis).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    axes_names = varied_axes(rows) or ["payload"]
    threshold = spec.threshold if spec is not None else 0.01
    goal_tol = spec.goal_tol if spec is not None else None
    keys = sorted({(r["model"], r["scheme"]) for r in rows})
    fig, axs = plt.subplots(
        2,
        len(axes_names),
        figsize=(max(9.0, 5.2 * len(axes_names)), 8.0 + 0.1 * len(keys)),
        squeeze=False,
        layout="constrained",
    )
    styles: dict[tuple[str, str], dict[str, Any]] = {}
    for k, key in enumerate(keys):
        ls, marker = _MODEL_STYLES.get(key[0], ("-.", "D"))
        color = _SCHEME_COLORS.get(key[1], f"C{k}")
        styles[key] = {
            "color": color,
            "ls": ls,
            "marker": marker,
            "ms": 5,
            "lw": 1.3,
            "mfc": color if key[0] == "diagonal" else "white",
        }
    for j, axis in enumerate(axes_names):
        top, bottom = axs[0, j], axs[1, j]
        finite = [x for r in rows if (x := _axis_value(r, axis)) is not None and math.isfinite(x)]
        is_rate = axis == "rate"
        cont_x = (2.0 * max(finite) if finite else 1e4) if is_rate else None
        span = (max(finite) - min(finite)) if len(set(finite)) > 1 else 1.0
        marks: list[tuple[int, float, str]] = []  # (line, x, verdict) drawn in the band
        ratios_seen: list[float] = []
        for k, key in enumerate(keys):
            sel = [r for r in rows if (r["model"], r["scheme"]) == key]
            if spec is not None and spec.design == "axes":
                sel = [r for r in sel if _others_nominal(r, axis)]
            xs = sorted({x for r in sel if (x := _axis_value(r, axis)) is not None})
            if not is_rate:
                xs = [x for x in xs if math.isfinite(x)]
            if not xs:
                continue
            dodge = (k - (len(keys) - 1) / 2) * 0.006  # a fraction of the axis
            px, peak, ratio = [], [], []
            for x in xs:
                pe, rt, verdict = _worst([r for r in sel if _axis_value(r, axis) == x])
                xp = x if math.isfinite(x) else float(cont_x or 0.0)
                xp = xp * (1 + 4 * dodge) if is_rate else xp + dodge * span
                px.append(xp)
                peak.append(pe)
                ratio.append(math.nan if verdict else rt)
                if verdict:
                    marks.append((k, xp, verdict))
                elif math.isfinite(rt):
                    ratios_seen.append(rt)
            top.plot(px, peak, **styles[key])
            bottom.plot(px, ratio, **styles[key])
            failed = [x for x, pe in zip(px, peak, strict=True) if not math.isfinite(pe)]
            if failed:  # no peak error to draw: an X at the top edge
                top.plot(
                    failed,
                    [0.97] * len(failed),
                    "X",
                    color=styles[key]["color"],
                    ms=8,
                    transform=top.get_xaxis_transform(),
                    clip_on=False,
                )
        top.set_yscale("log")
        top.axhline(threshold, ls="--", color="k", lw=0.9)
        top.set_ylabel("peak tracking error max |e_p| [rad]")
        bottom.axhline(1.0, ls=":", color="k", lw=0.9)
        bottom.set_ylabel("time to goal / optimum [–]")
        # the band above the ratios: one row per line; a value with a cell that never reached
        # the goal band shows the line's marker there, a failed run an X
        lo, hi = min([1.0, *ratios_seen]), max([1.0, *ratios_seen])
        row_h = 0.07 * max(hi - lo, 0.05)
        band_lo = hi + 1.5 * row_h
        band_hi = band_lo + row_h * len(keys)
        bottom.axhspan(band_lo, band_hi, color="0.92", zorder=0, lw=0)
        for k, xp, verdict in marks:
            y = band_lo + (len(keys) - k - 0.5) * row_h
            st = styles[keys[k]]
            if verdict == "missed":
                bottom.plot(
                    [xp], [y], ls="", marker=st["marker"], color=st["color"], mfc=st["mfc"], ms=6
                )
            else:
                bottom.plot([xp], [y], ls="", marker="X", color=st["color"], ms=8)
        from matplotlib.ticker import MaxNLocator

        ticks = [t for t in MaxNLocator(5).tick_values(lo, hi) if lo - row_h <= t <= hi + row_h]
        bottom.set_yticks(
            [*ticks, (band_lo + band_hi) / 2], [f"{t:g}" for t in ticks] + ["goal not\nreached"]
        )
        bottom.set_ylim(lo - row_h, band_hi)
        for ax in (top, bottom):
            if is_rate:
                ax.set_xscale("log")
            ax.grid(True, which="both", alpha=0.3)
        if cont_x is not None:
            values = sorted(set(finite))
            for ax in (top, bottom):
                ax.set_xticks([*values, cont_x], [f"{x:g}" for x in values] + ["continuous"])
                ax.minorticks_off()
        label = AXIS_LABELS.get(axis, axis)
        if spec is not None and spec.monte_carlo and axis in ("mass_scale", "friction_scale"):
            label += " (mean of each draw)"
        bottom.set_xlabel(label)
    band = f"{goal_tol:g} rad band" if goal_tol is not None else "goal band"
    handles: list[Any] = [
        Line2D([], [], **styles[key], label=f"{key[1]} ({key[0]} model)") for key in keys
    ]
    handles += [
        Line2D([], [], ls="--", color="k", lw=0.9, label=f"threshold {threshold:g} rad (ok below)"),
        Line2D([], [], ls=":", color="k", lw=0.9, label="the perturbed arm's optimum (ratio 1)"),
        Line2D(
            [],
            [],
            ls="",
            marker="s",
            color="0.88",
            ms=10,
            label=f"grey band, one row per line: the line's marker where a cell never got\n"
            f"within the {band} for good, X where a run failed (the CSV says why)",
        ),
    ]
    fig.legend(handles=handles, loc="outside lower center", ncol=2, fontsize=8, frameon=False)
    robot = "" if spec is None else f" of {spec.robot}"
    fig.suptitle(
        f"Robustness sweep{robot} — the worst cell at each value; ok = peak error ≤ "
        f"{threshold:g} rad and within the {band} for good\n(the plant is perturbed, the "
        "controller keeps the URDF model; lines spread sideways a little so that coinciding "
        "ones stay visible)",
        fontsize=10,
    )
    return fig
