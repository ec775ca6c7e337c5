"""Figures in the spirit of the paper's Figs. 3–7 (matplotlib, imported lazily, Agg backend)."""

from __future__ import annotations

import io
import os
from pathlib import Path
from typing import Any

import numpy as np

from timescale.sim.result import SimulationResult, atomic_write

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


def _save(fig: Any, path: str | os.PathLike[str]) -> Path:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    _pyplot().close(fig)
    return atomic_write(path, lambda fh: fh.write(buf.getvalue()))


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


def overview_figure(results: dict[str, SimulationResult], path: str | os.PathLike[str]) -> Path:
    """One PNG for ``timescale run --plot``: positions, torques, errors and c(t) of all schemes."""
    plt = _pyplot()
    first = next(iter(results.values()))
    n = first.q.shape[1]
    fig, axes = plt.subplots(4, 1, figsize=(9, 11), sharex=True)
    styles = ["-", "--", ":", "-."]
    for k, (name, r) in enumerate(results.items()):
        ls = styles[k % len(styles)]
        for i in range(n):
            color = f"C{i % 10}"
            lab = f"{name} q{i + 1}" if i == 0 or n <= 3 else None
            axes[0].plot(r.t, r.q[:, i], ls, color=color, lw=1, label=lab)
            axes[1].plot(r.t, r.tau[:, i], ls, color=color, lw=1)
        axes[2].plot(r.t, np.abs(r.error).max(axis=1), color=_COLORS.get(name), label=name)
        if name == "time_scaling":
            axes[3].plot(r.t, r.scale, color=_COLORS[name], label="c(t)")
    for i in range(n):
        axes[0].axhline(first.goal[i], color=f"C{i % 10}", lw=0.5, ls=":")
    axes[0].set_ylabel("q [rad]")
    axes[1].set_ylabel("applied torque [N m]")
    axes[2].set_ylabel("max_i |e_p,i| [rad]")
    axes[2].set_yscale("log")
    axes[3].set_ylabel("c(t)")
    axes[3].set_xlabel("t [s]")
    axes[0].legend(fontsize=7, ncol=3)
    axes[2].legend(fontsize=8)
    for ax in axes:
        ax.axvline(first.t_final, color="0.5", lw=0.8, ls="--")
        ax.grid(alpha=0.3)
    fig.tight_layout()
    return _save(fig, path)
