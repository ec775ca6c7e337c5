"""Reading a sweep: the tolerated model error per scheme and model, and the printed summary."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from timescale.exceptions import SettingsError
from timescale.studies.sweep.spec import AXES


# ---- analysis ----------------------------------------------------------------------------------------
def _axis_value(row: dict[str, Any], axis: str) -> float | None:
    v = row.get(axis)
    if isinstance(v, str):  # a Monte Carlo per-joint factor list: its mean
        return float(np.mean([float(x) for x in v.split(";")]))
    if v is None:
        return math.inf if axis == "rate" else None
    return float(v)


def _others_nominal(row: dict[str, Any], axis: str) -> bool:
    """True if every axis but ``axis`` is at its nominal value in ``row``."""
    for k, v in AXES.items():
        if k == axis:
            continue
        if _axis_value(row, k) != v:
            return False
    return True


def tolerances(
    rows: Sequence[dict[str, Any]], axis: str
) -> dict[tuple[str, str], tuple[float, float] | None]:
    """Per (model, scheme): the widest interval [lo, hi] of ``axis`` around its nominal value
    in which every cell with the other axes at their nominal values is ``ok``.

    None if even the nominal cell fails (or is not in ``rows``). An end equal to the largest
    (smallest) value swept means "at least that much": the sweep did not find the limit.
    """
    if axis not in AXES:
        raise SettingsError("axis", axis, "expected one of " + ", ".join(AXES))
    nominal = AXES[axis]

    def at_nominal(r: dict[str, Any]) -> bool:
        return _others_nominal(r, axis)

    out: dict[tuple[str, str], tuple[float, float] | None] = {}
    keys = sorted({(r["model"], r["scheme"]) for r in rows})
    for key in keys:
        sel = [r for r in rows if (r["model"], r["scheme"]) == key and at_nominal(r)]
        ok_by_value: dict[float, bool] = {}
        for r in sel:
            x = _axis_value(r, axis)
            if x is None:
                continue
            ok_by_value[x] = ok_by_value.get(x, True) and bool(r["ok"])
        nom = float(nominal)
        if not ok_by_value.get(nom, False):
            out[key] = None
            continue
        xs = sorted(ok_by_value)
        i = xs.index(nom)
        lo = hi = i
        while lo > 0 and ok_by_value[xs[lo - 1]]:
            lo -= 1
        while hi < len(xs) - 1 and ok_by_value[xs[hi + 1]]:
            hi += 1
        out[key] = (xs[lo], xs[hi])
    return out


def varied_axes(rows: Sequence[dict[str, Any]]) -> list[str]:
    """The axes that take more than one value in ``rows``."""
    out = []
    for axis in AXES:
        values = {_axis_value(r, axis) for r in rows}
        if len(values) > 1:
            out.append(axis)
    return out


def format_tolerances(
    rows: Sequence[dict[str, Any]], threshold: float, goal_tol: float | None = None
) -> str:
    """A text table of :func:`tolerances` over every varied axis; the heading states the
    criterion: the peak-error ``threshold`` [rad] and the goal band ``goal_tol`` [rad or m]
    "reached" was judged by (when given)."""
    axes = varied_axes(rows) or ["payload"]
    reached = (
        "the goal reached"
        if goal_tol is None
        else f"the goal reached: within {goal_tol:g} rad of it for good (--goal-tol)"
    )
    lines = [
        f"tolerated model error (peak |e_p| <= {threshold:g} rad and {reached}; others at nominal):"
    ]
    keys = sorted({(r["model"], r["scheme"]) for r in rows})
    width = max((len(f"{m} / {s}") for m, s in keys), default=10)
    lines.append(f"  {'model / scheme':{width}s}  " + "  ".join(f"{a:>22s}" for a in axes))
    tol = {a: tolerances(rows, a) for a in axes}
    for key in keys:
        cells_txt = []
        for a in axes:
            t = tol[a].get(key)
            cells_txt.append(f"{'fails at nominal' if t is None else f'[{t[0]:g}, {t[1]:g}]':>22s}")
        lines.append(f"  {key[0] + ' / ' + key[1]:{width}s}  " + "  ".join(cells_txt))
    return "\n".join(lines)
