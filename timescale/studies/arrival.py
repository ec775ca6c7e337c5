"""The arrival measurement: the paper's law and the arrival option side by side.

For the paper's arm, UR5 and the Panda and every nominal model, :func:`arrival_table` runs the
time-scaling scheme with the paper's law (33)–(35) and with :class:`~timescale.control.arrival.
Arrival`, and measures the time into the 1e-3 and 1e-4 rad bands against the exact-model
optimum along the same line (:func:`timescale.plan.optimum.time_optimal_line`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from timescale.control.arrival import Arrival
from timescale.exceptions import SettingsError

if TYPE_CHECKING:
    from timescale.control.base import Gains
    from timescale.model.robot import Robot


@dataclass(frozen=True)
class ArmCase:
    """One arm and point-to-point task of :func:`arrival_table` (SI units, shape (n,))."""

    name: str
    robot: Callable[[], Robot]
    start: np.ndarray
    goal: np.ndarray
    nominal_inertia: np.ndarray | None = None
    gains: Callable[[], Gains | None] = field(default=lambda: None)


def standard_cases() -> list[ArmCase]:
    """The paper's Section 6 task, a UR5 move and a Panda move (all joints moving).

    - paper: the Appendix arm, (0, 0) → (π/4, π/4), m̂ = (2, 0.1), the gains (37);
    - ur5: (0, 0, 0, 0, 0, 0) → (1.0, −1.0, 1.2, −0.8, 1.0, 1.0) rad;
    - panda: (0, −0.785, 0, −2.356, 0, 1.571, 0.785) → (0.5, −0.4, 0.3, −1.9, 0.4, 1.9, 1.2) rad.

    UR5 and Panda take m̂ from the URDF and the bandwidth gains (:meth:`Gains.from_bandwidth`);
    every run is the paper's configuration (:meth:`Task.paper_defaults`) but for the model and
    the arrival option measured.
    """
    from timescale.control.base import Gains
    from timescale.model.catalogue import load_robot
    from timescale.studies import paper

    return [
        ArmCase(
            "paper",
            paper.paper_robot,
            np.array(paper.START),
            np.array(paper.GOAL),
            np.array(paper.NOMINAL_INERTIA),
            lambda: Gains.paper(2),
        ),
        ArmCase(
            "ur5",
            lambda: load_robot("ur5", geometry=False),
            np.zeros(6),
            np.array([1.0, -1.0, 1.2, -0.8, 1.0, 1.0]),
        ),
        ArmCase(
            "panda",
            lambda: load_robot("panda", geometry=False),
            np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]),
            np.array([0.5, -0.4, 0.3, -1.9, 0.4, 1.9, 1.2]),
        ),
    ]


def measure(
    case: ArmCase,
    model: str = "diagonal",
    arrival: Arrival | None = None,
    rate: float | None = None,
    dt: float = 1e-4,
    duration: float | None = None,
    optimum: Any = None,
    robot: Robot | None = None,
    plan: str = "nominal",
) -> dict[str, Any]:
    """Run the time-scaling scheme on ``case`` and measure its arrival.

    ``plan`` "nominal" is the paper's bang-bang plan (Section 3); "optimum" uses the exact-model
    optimum as s(t) (it is a :class:`~timescale.plan.base.Plan`). ``optimum`` may be given as an
    :class:`~timescale.plan.optimum.Optimum` or its duration [s] (then only for the ratios).

    Returns a row: case, model, arrival parts, plan, rate, t_f of the plan, the exact-model
    optimum [s] (computed with :func:`timescale.plan.optimum.time_optimal_line` unless given),
    time_to_goal at 1e-3 and 1e-4 rad [s] (None if never) and their ratios to the optimum,
    peak path error max_i |e_pi| [rad], torque_violation (a torque outside its limits),
    final distance to the goal [rad], final speed max_i |q̇_i| [rad/s], c_min and the
    fraction of samples with an empty c̈ interval.
    """
    from timescale.experiment import Task, make_controller, prepare, run
    from timescale.sim.simulator import simulate

    if plan not in ("nominal", "optimum"):
        raise SettingsError("plan", plan, "expected nominal or optimum")
    robot = case.robot() if robot is None else robot
    if optimum is None or (plan == "optimum" and isinstance(optimum, int | float)):
        from timescale.plan.optimum import time_optimal_line

        optimum = time_optimal_line(robot, case.start, case.goal)
    t_opt = float(optimum) if isinstance(optimum, int | float) else float(optimum.duration)
    task = Task.paper_defaults(
        robot,
        case.start,
        case.goal,
        nominal_inertia=case.nominal_inertia,
        gains=case.gains(),
        model=model,
        arrival=arrival,
        dt=dt,
        rate=rate,
        duration=duration,
    )
    if plan == "nominal":
        report = run(task)
        res = report.results["time_scaling"]
        t_final = report.plan.duration
    else:
        _, m_hat, gains = prepare(task)
        used = optimum
        ctrl = make_controller("time_scaling", used, gains, m_hat, robot, model, arrival=arrival)
        length = max(1.0, 2.5 * used.duration) if duration is None else duration
        res = simulate(robot, ctrl, length, dt=dt, rate=rate)
        t_final = used.duration
    t3, t4 = res.time_to_goal(1e-3), res.time_to_goal(1e-4)

    def ratio(t: float | None) -> float | None:
        return None if t is None or t_opt <= 0 else t / t_opt

    return {
        "case": case.name,
        "model": model,
        "arrival": "+".join(arrival.parts) if arrival is not None else "paper",
        "plan": plan,
        "rate": rate,
        "t_final": t_final,
        "optimum": t_opt,
        "time_to_goal_1e-3": t3,
        "time_to_goal_1e-4": t4,
        "ratio_1e-3": ratio(t3),
        "ratio_1e-4": ratio(t4),
        "peak_error": float(np.max(np.abs(res.error))),
        "torque_violation": bool(
            np.any(res.tau > res.torque_max + 1e-9) or np.any(res.tau < res.torque_min - 1e-9)
        ),
        "final_distance": float(np.max(np.abs(res.goal - res.q[-1]))),
        "final_speed": float(np.max(np.abs(res.v[-1]))),
        "c_min": float(np.nanmin(res.scale)),
        "empty_fraction": float(np.mean(res.empty)),
    }


def arrival_table(
    cases: Sequence[ArmCase] | None = None,
    models: Sequence[str] = ("diagonal", "diagonal+gravity", "full"),
    options: Sequence[Arrival | None] = (None, Arrival()),
    rate: float | None = None,
    dt: float = 1e-4,
    duration: float = 2.0,
    progress: Callable[[str], None] | None = None,
    plans: Sequence[str] = ("nominal",),
) -> list[dict[str, Any]]:
    """Rows of :func:`measure` for every case × model × option × plan (the benchmark's table).

    The targets (measured, not asserted): time_to_goal at 1e-4 rad ≤ 1.05 × the optimum, peak
    path error ≤ 0.01 rad, no torque violation.
    """
    from timescale.plan.optimum import time_optimal_line

    rows = []
    for case in standard_cases() if cases is None else cases:
        robot = case.robot()
        opt = time_optimal_line(robot, case.start, case.goal)
        for model in models:
            for option in options:
                for plan in plans:
                    if progress is not None:
                        law = "paper" if option is None else "+".join(option.parts)
                        progress(f"{case.name} {model} {law} {plan}")
                    rows.append(
                        measure(
                            case, model, option, rate, dt, duration, opt, robot=robot, plan=plan
                        )
                    )
    return rows


def format_arrival_table(rows: Sequence[dict[str, Any]]) -> str:
    """The rows of :func:`arrival_table` as aligned text."""

    def f(x: float | None, fmt: str) -> str:
        return "never" if x is None else format(x, fmt)

    lines = [
        f"{'arm':6s} {'model':17s} {'law':35s} {'plan':8s} {'t_opt':>6s} {'ttg 1e-3':>8s} "
        f"{'ttg 1e-4':>8s} {'ratio':>6s} {'peak e':>8s} {'viol':>4s}"
    ]
    for r in rows:
        lines.append(
            f"{r['case']:6s} {r['model']:17s} {r['arrival']:35s} {r.get('plan', 'nominal'):8s} "
            f"{r['optimum']:6.4f} "
            f"{f(r['time_to_goal_1e-3'], '8.4f'):>8s} {f(r['time_to_goal_1e-4'], '8.4f'):>8s} "
            f"{f(r['ratio_1e-4'], '6.3f'):>6s} {r['peak_error']:8.2e} "
            f"{'yes' if r['torque_violation'] else 'no':>4s}"
        )
    return "\n".join(lines)
