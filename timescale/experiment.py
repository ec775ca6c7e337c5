"""One point-to-point task, end to end: plan, controllers, simulations and the summary.

This is what the CLI, the paper reproduction, the benchmark and the sweeps run::

    task = Task(robot, start, goal, schemes=("tracking", "dahl_nielsen", "time_scaling"))
    report = run(task)
    report.summary["schemes"]["time_scaling"]["peak_error"]
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from timescale.control import SCHEMES, Controller, Gains
from timescale.control.arrival import Arrival
from timescale.exceptions import InfeasibleError, SettingsError
from timescale.model.nominal import MODELS, make_model
from timescale.model.robot import Robot
from timescale.plan.bang_bang import BangBangPlan, estimate_nominal_inertia, plan_bang_bang
from timescale.plan.base import Plan
from timescale.plan.path import LinePath
from timescale.sim.plant import Plant, make_plant
from timescale.sim.result import SimulationResult
from timescale.sim.simulator import simulate

ALL_SCHEMES = tuple(SCHEMES)


@dataclass(frozen=True, eq=False)
class Task:
    """Settings of one run; SI units, joint arrays of shape (n,) in the robot's order.

    ``nominal_inertia`` None estimates m̂ from the URDF
    (:func:`timescale.plan.bang_bang.estimate_nominal_inertia`); ``gains`` None takes
    :meth:`Gains.from_bandwidth` of m̂; ``duration`` None simulates max(1 s, 2.5 t_f).
    ``controller_robot`` is the URDF model the controller's nominal model uses (default the
    plant itself); it only matters for the ``diagonal+gravity`` and ``full`` models.
    ``arrival`` (:class:`timescale.control.arrival.Arrival`) enables the arrival option of the
    ``time_scaling`` scheme; None (the default) is the paper's controller.
    ``plant`` the true arm's simulator: "pinocchio" (eq. (1) with stick–slip friction, the
    default) or "mujoco" (the extra ``timescale[mujoco]``; needs a ``rate``), see
    :mod:`timescale.sim.plant`.
    ``plan`` "nominal" (the paper: the bang-bang s(t) of the nominal model) or "optimum": the
    exact-model time optimum along the same line, computed on the controller's URDF model
    (``controller_robot``, default the plant), as s(t) of ``tracking`` and ``time_scaling``
    (:class:`timescale.plan.optimum.Optimum`, a :class:`~timescale.plan.base.Plan` itself); Dahl–Nielsen keeps the nominal plan, whose
    bang-bang profile its velocity profile (42) is built from.
    """

    robot: Robot
    start: np.ndarray
    goal: np.ndarray
    schemes: tuple[str, ...] = ("time_scaling",)
    nominal_inertia: np.ndarray | None = None
    gains: Gains | None = None
    model: str = "diagonal"
    model_friction: bool = False
    controller_robot: Robot | None = None
    dt: float = 1e-4
    rate: float | None = None
    duration: float | None = None
    goal_tol: float = 1e-3
    s0: float = 1.0
    measurement_noise: tuple[float, float] = (0.0, 0.0)
    seed: int = 0
    check_gravity: bool = True
    arrival: Arrival | None = None
    plan: str = "nominal"
    plant: str = "pinocchio"


PLANS = ("nominal", "optimum")


@dataclass(frozen=True, eq=False)
class Report:
    """What :func:`run` returns: the plan, the series per scheme and the JSON summary."""

    task: Task
    plan: BangBangPlan
    nominal_inertia: np.ndarray
    gains: Gains
    results: dict[str, SimulationResult] = field(default_factory=dict)
    summary: dict[str, Any] = field(default_factory=dict)


def check_gravity_margin(robot: Robot, path: LinePath, samples: int = 21) -> None:
    """The paper's assumption (3), f_Ci + |g_i(q)| < τ_i^max, checked along the path.

    Raises :class:`InfeasibleError` naming the joint that cannot hold the arm (and move it
    against Coulomb friction) somewhere on the line. The τ^min side is checked alike.
    """
    ss = np.linspace(path.s0, path.sf, samples) if path.length > 0 else [path.s0]
    g = np.array([robot.gravity_torque(path(s)) for s in ss])
    need_hi = g.max(axis=0) + robot.coulomb
    need_lo = g.min(axis=0) - robot.coulomb
    for i, name in enumerate(robot.joint_names):
        if need_hi[i] >= robot.torque_max[i]:
            raise InfeasibleError(
                name,
                float(robot.torque_max[i]),
                f"torque_max cannot hold the arm on the path: gravity + Coulomb friction need "
                f"{need_hi[i]:.4g} N m (assumption (3))",
            )
        if need_lo[i] <= robot.torque_min[i]:
            raise InfeasibleError(
                name,
                float(robot.torque_min[i]),
                f"torque_min cannot hold the arm on the path: gravity + Coulomb friction need "
                f"{need_lo[i]:.4g} N m (assumption (3))",
            )


#: RK4's stability limit on the negative real axis is |λ dt| ≈ 2.785; past it a run is wrong
RK4_STABILITY = 2.785


def loop_rate(robot: Robot, path: LinePath, gains: Gains, samples: int = 5) -> float:
    """The fastest rate ρ [1/s] of the PD loop M(q) ë + K_v ė + K_p e = 0 along the path.

    ρ is the largest eigenvalue modulus of the state matrix [[0, I], [−M⁻¹K_p, −M⁻¹K_v]],
    checked at ``samples`` points of the path.
    """
    ss = np.linspace(path.s0, path.sf, samples) if path.length > 0 else [path.s0]
    n = path.n
    rho = 0.0
    for s in ss:
        Minv = np.linalg.inv(robot.mass_matrix(path(s)))
        state = np.zeros((2 * n, 2 * n))
        state[:n, n:] = np.eye(n)
        state[n:, :n] = -Minv * gains.kp[None, :]
        state[n:, n:] = -Minv * gains.kv[None, :]
        rho = max(rho, float(np.max(np.abs(np.linalg.eigvals(state)))))
    return rho


def check_step(robot: Robot, path: LinePath, gains: Gains, dt: float) -> None:
    """Refuse a step dt [s] that RK4 cannot integrate stably for this arm and these gains.

    If ρ dt (:func:`loop_rate`) exceeds RK4's stability limit, the simulated motion would be
    numerical garbage: raise :class:`SettingsError` with the largest safe dt.
    """
    rho = loop_rate(robot, path, gains)
    if rho * dt > RK4_STABILITY:
        raise SettingsError(
            "dt",
            dt,
            f"too large for this arm and gains: the closed loop's fastest mode is {rho:.3g} 1/s, "
            f"so RK4 needs dt <= {RK4_STABILITY / rho:.2g} s",
        )


def prepare(task: Task) -> tuple[BangBangPlan, np.ndarray, Gains]:
    """Validate the task and build the plan, m̂ and gains (Section 3; Steps 1–2 of Section 5)."""
    robot = task.robot
    start = robot.check_configuration(task.start, "start")
    goal = robot.check_configuration(task.goal, "goal")
    for s in task.schemes:
        if s not in SCHEMES:
            raise SettingsError("scheme", s, "expected one of " + ", ".join(SCHEMES))
    if task.model not in MODELS:
        raise SettingsError("model", task.model, "expected one of " + ", ".join(MODELS))
    if not (math.isfinite(task.goal_tol) and task.goal_tol > 0):
        raise SettingsError("goal_tol", task.goal_tol, "the goal tolerance must be positive")
    path = LinePath.between(start, goal, s0=task.s0)
    if task.check_gravity:
        check_gravity_margin(robot, path)
    if task.nominal_inertia is None:
        m_hat = estimate_nominal_inertia(robot.mass_matrix, path)
    else:
        try:
            m_hat = np.broadcast_to(np.asarray(task.nominal_inertia, dtype=float), (robot.n,))
        except ValueError:
            raise SettingsError(
                "nominal_inertia",
                np.asarray(task.nominal_inertia).tolist(),
                f"expected 1 or {robot.n} values",
            ) from None
        m_hat = m_hat.copy()
    plan = plan_bang_bang(path, m_hat, robot.torque_min, robot.torque_max, robot.joint_names)
    gains = (Gains.from_bandwidth(m_hat) if task.gains is None else task.gains).broadcast(robot.n)
    return plan, m_hat, gains


def make_controller(
    scheme: str,
    plan: Plan,
    gains: Gains,
    m_hat: np.ndarray,
    robot: Robot,
    model: str = "diagonal",
    model_friction: bool = False,
    controller_robot: Robot | None = None,
    arrival: Arrival | None = None,
) -> Controller:
    """The controller of ``scheme`` with its nominal model, saturating at the robot's limits.

    ``arrival`` applies to ``time_scaling`` only; its friction part replaces ``model_friction``.
    """
    believed = controller_robot or robot
    if scheme == "time_scaling" and arrival is not None:
        from timescale.control.time_scaling import TimeScalingController

        friction = model_friction and not arrival.friction
        nominal = make_model(model, m_hat, plan.path.a, believed, friction)
        law = arrival.build(plan, m_hat, gains, believed, robot.torque_min, robot.torque_max)
        return TimeScalingController(
            plan, gains, nominal, robot.torque_min, robot.torque_max, arrival=law
        )
    nominal = make_model(model, m_hat, plan.path.a, believed, model_friction)
    return SCHEMES[scheme](plan, gains, nominal, robot.torque_min, robot.torque_max)


def check_plant(task: Task) -> Plant:
    """The task's plant (:func:`timescale.sim.plant.make_plant`), refused before any run if it
    is unknown, not installed, or cannot run the task's control mode."""
    plant = make_plant(task.robot, task.plant)
    if task.rate is None and not plant.continuous:
        raise SettingsError(
            "rate",
            None,
            f"the {plant.name} plant runs sampled control only: give a control rate [Hz]",
        )
    return plant


def default_duration(plan: Plan) -> float:
    """max(1 s, 2.5 t_f): time for the time-scaled motion to finish and settle."""
    return max(1.0, 2.5 * plan.duration)


def run(
    task: Task,
    progress: Callable[[str, float], None] | None = None,
) -> Report:
    """Plan, simulate every scheme of ``task`` on the true arm, and summarise.

    ``progress(scheme, fraction)`` is called during each simulation.
    """
    plan, m_hat, gains = prepare(task)
    duration = default_duration(plan) if task.duration is None else task.duration
    if not (math.isfinite(duration) and duration > 0):
        raise SettingsError("duration", duration, "the simulated duration must be positive")
    if duration < plan.duration:
        raise SettingsError(
            "duration", duration, f"shorter than the planned motion t_f = {plan.duration:.4g} s"
        )
    check_step(task.robot, plan.path, gains, task.dt)
    plant = check_plant(task)
    if task.plan not in PLANS:
        raise SettingsError("plan", task.plan, "expected one of " + ", ".join(PLANS))
    followed: Plan = plan
    if task.plan == "optimum":
        from timescale.plan.optimum import time_optimal_line

        believed = task.controller_robot or task.robot
        optimum = time_optimal_line(believed, plan.path.start, plan.path.goal, s0=plan.path.s0)
        followed = optimum
        if duration < followed.duration:
            raise SettingsError(
                "duration", duration, f"shorter than the optimum's t_f = {followed.duration:.4g} s"
            )
    results: dict[str, SimulationResult] = {}
    for scheme in task.schemes:
        ctrl = make_controller(
            scheme,
            plan if scheme == "dahl_nielsen" else followed,
            gains,
            m_hat,
            task.robot,
            task.model,
            task.model_friction,
            task.controller_robot,
            task.arrival,
        )
        cb = None if progress is None else (lambda f, s=scheme: progress(s, f))
        results[scheme] = simulate(
            task.robot,
            ctrl,
            duration,
            dt=task.dt,
            rate=task.rate,
            measurement_noise=task.measurement_noise,
            seed=task.seed,
            progress=cb,
            plant=task.plant,
        )
    summary = make_summary(task, plan, m_hat, gains, results)
    summary["plant_settings"] = plant.summary()
    summary["plan_followed_t_final"] = float(followed.duration)
    return Report(task, plan, m_hat, gains, results, summary)


def make_summary(
    task: Task,
    plan: BangBangPlan,
    m_hat: np.ndarray,
    gains: Gains,
    results: dict[str, SimulationResult],
) -> dict[str, Any]:
    """The machine-readable summary (the schema in the README)."""
    robot = task.robot
    return {
        "robot": robot.name,
        "source": robot.source,
        "joints": list(robot.joint_names),
        "start": plan.path.start.tolist(),
        "goal": plan.path.goal.tolist(),
        "torque_min": robot.torque_min.tolist(),
        "torque_max": robot.torque_max.tolist(),
        "gravity": robot.gravity,
        "nominal_inertia": m_hat.tolist(),
        "gains": gains.summary(),
        "model": task.model,
        "model_friction": task.model_friction,
        "arrival": None if task.arrival is None else task.arrival.summary(),
        "plan_source": task.plan,
        "plant": task.plant,
        "dt": task.dt,
        "rate": task.rate,
        "plan": plan.summary(),
        "schemes": {name: r.metrics(task.goal_tol) for name, r in results.items()},
    }


def parse_schemes(text: str | Sequence[str]) -> tuple[str, ...]:
    """'all', one name, or a comma list -> a tuple of scheme names (validated)."""
    items = [text] if isinstance(text, str) else list(text)
    names: list[str] = []
    for item in items:
        for part in item.split(","):
            part = part.strip()
            if part == "all":
                names.extend(ALL_SCHEMES)
            elif part in SCHEMES:
                names.append(part)
            else:
                raise SettingsError("scheme", part, "expected all or one of " + ", ".join(SCHEMES))
    return tuple(dict.fromkeys(names))
