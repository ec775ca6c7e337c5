"""The motion-quality section of ``timescale bench``: every scheme × nominal model (and the
arrival option) on the benchmark arms' fixed motions, against the exact-model optimum."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from timescale.exceptions import TimescaleError
from timescale.studies.bench.common import (
    DT,
    MODELS,
    PAPER_LAW,
    TOLERANCES,
    BenchArm,
    _f,
    _ratio,
    _tol_key,
)

if TYPE_CHECKING:
    from timescale.experiment import Task


# ---- motion quality ---------------------------------------------------------------------------
def _arrival_option() -> Any:
    """The default arrival option (all parts) if :mod:`timescale.control.arrival` and Task support it."""
    try:
        from timescale.control.arrival import Arrival
        from timescale.experiment import Task
    except ImportError:
        return None
    if "arrival" not in {f.name for f in dataclasses.fields(Task)}:
        return None
    return Arrival()


def quality_rows(
    arm: BenchArm,
    motions: Sequence[int] | None = None,
    models: Sequence[str] = MODELS,
    dt: float = DT,
    min_duration: float = 2.0,
    arrival: bool = True,
    progress: Callable[[str], None] | None = None,
) -> list[dict[str, Any]]:
    """Simulate every scheme × model (and the arrival option) on ``arm``'s motions.

    Args:
        motions: indices into ``arm.motions`` (default all).
        models: the nominal models to run.
        dt: integration step [s].
        min_duration: simulated time is max(min_duration, 2.5 t_f) [s].
        arrival: also run time scaling with :class:`timescale.control.arrival.Arrival` (if present).

    Returns:
        One dict per (motion, scheme, model, law); see the module docstring.
    """
    from timescale.experiment import prepare, run
    from timescale.plan.optimum import time_optimal_line

    robot = arm.load()
    option = _arrival_option() if arrival else None
    rows: list[dict[str, Any]] = []
    for k in range(len(arm.motions)) if motions is None else motions:
        start, goal = (np.array(x, dtype=float) for x in arm.motions[k])
        label = f"{arm.name}#{k + 1}"
        note = None
        try:
            optimum: float | None = time_optimal_line(robot, start, goal).duration
        except TimescaleError as exc:
            optimum, note = None, f"no exact-model optimum: {exc}"
        base = arm.task(robot, start, goal, dt=dt)
        t_final = prepare(base)[0].duration
        duration = max(min_duration, 2.5 * t_final)
        runs: list[tuple[Task, str]] = []
        for model in models:
            runs.append((dataclasses.replace(base, model=model, duration=duration), PAPER_LAW))
        if option is not None:
            law = "+".join(option.parts)
            for model in models:
                task = dataclasses.replace(
                    base,
                    model=model,
                    duration=duration,
                    schemes=("time_scaling",),
                    arrival=option,  # type: ignore[call-arg]
                )
                runs.append((task, law))
        for task, law in runs:
            if progress is not None:
                progress(f"{label} {task.model} {law}")
            common = {
                "robot": arm.name,
                "n": robot.n,
                "motion": label,
                "start": start.tolist(),
                "goal": goal.tolist(),
                "model": task.model,
                "law": law,
                "optimum": optimum,
                "t_final": t_final,
                "duration": duration,
                "dt": dt,
            }
            try:
                report = run(task)
            except TimescaleError as exc:
                for scheme in task.schemes:
                    rows.append({**common, "scheme": scheme, "error": str(exc)})
                continue
            for scheme, m in report.summary["schemes"].items():
                ttg = {_tol_key(t): m["time_to_goal_at"][_tol_key(t)] for t in TOLERANCES}
                rows.append(
                    {
                        **common,
                        "scheme": scheme,
                        "time_to_goal": ttg,
                        "time_to_goal_ratio": {k2: _ratio(v, optimum) for k2, v in ttg.items()},
                        "peak_error": float(max(m["peak_error"])),
                        "final_error": float(max(m["final_error"])),
                        "torque_violation": bool(m["torque_violation"]),
                        "note": note,
                    }
                )
    return rows


def format_quality(rows: Sequence[dict[str, Any]]) -> str:
    """The motion-quality rows as an aligned table."""
    head = (
        f"{'motion':9s} {'scheme':13s} {'model':16s} {'law':8s} {'t_opt':>6s} {'t_f':>6s} "
        + " ".join(f"{'ttg ' + _tol_key(t) + ' (ratio)':>17s}" for t in TOLERANCES)
        + f" {'peak e':>8s} {'final e':>8s} {'τ viol':>6s}"
    )
    lines = [head]
    for r in rows:
        law = "paper" if r["law"] == PAPER_LAW else "arrival"
        first = (
            f"{r['motion']:9s} {r['scheme']:13s} {r['model']:16s} {law:8s} "
            f"{_f(r['optimum'], '6.4f'):>6s} {r['t_final']:6.4f} "
        )
        if "error" in r:
            lines.append(first + f"failed: {r['error']}")
            continue
        cells = []
        for t in TOLERANCES:
            k = _tol_key(t)
            ttg, ratio = r["time_to_goal"][k], r["time_to_goal_ratio"][k]
            cells.append(
                f"{'never':>17s}" if ttg is None else f"{ttg:8.4f} ({_f(ratio, '5.3f'):>5s})  "
            )
        lines.append(
            first
            + " ".join(cells)
            + f" {r['peak_error']:8.2e} {r['final_error']:8.2e} "
            + f"{'YES' if r['torque_violation'] else 'no':>6s}"
        )
    return "\n".join(lines)
