"""Run a controller on the true arm: Pinocchio ABA with the URDF friction, fixed-step RK4.

Two modes:

- continuous (``rate=None``, as in the paper): the controller's law is evaluated at every RK4
  stage and its internal state z is integrated together with the plant, x = (q, q̇, z);
- sampled (``rate`` in Hz): the controller runs every 1/rate seconds through its stateful
  :meth:`~timescale.controllers.base.Controller.torque`, the torque is held (zero-order hold)
  and the plant is integrated with RK4 steps of ``dt`` in between.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pinocchio as pin

from timescale.controllers.base import Controller
from timescale.exceptions import SettingsError, SimulationError
from timescale.result import SimulationResult
from timescale.robot import Robot


def _check_settings(duration: float, dt: float, rate: float | None) -> tuple[int, int]:
    if not (math.isfinite(dt) and dt > 0):
        raise SettingsError("dt", dt, "the integration step must be positive")
    if not (math.isfinite(duration) and duration > 0):
        raise SettingsError("duration", duration, "the simulated duration must be positive")
    if dt > duration:
        raise SettingsError("dt", dt, f"the step is longer than the duration {duration:g} s")
    steps_per_sample = 1
    if rate is not None:
        if not (math.isfinite(rate) and rate > 0):
            raise SettingsError("rate", rate, "the control rate must be positive [Hz]")
        steps_per_sample = max(1, round(1.0 / (rate * dt)))
    steps = math.ceil(duration / dt - 1e-9)
    steps = math.ceil(steps / steps_per_sample) * steps_per_sample
    return steps, steps_per_sample


def simulate(
    robot: Robot,
    controller: Controller,
    duration: float,
    dt: float = 1e-4,
    rate: float | None = None,
    q0: np.ndarray | None = None,
    v0: np.ndarray | None = None,
    measurement_noise: tuple[float, float] = (0.0, 0.0),
    seed: int = 0,
    progress: Callable[[float], None] | None = None,
) -> SimulationResult:
    """Simulate ``controller`` on ``robot`` (the true arm) for ``duration`` seconds.

    Args:
        robot: the plant: its Pinocchio model, friction and torque limits.
        controller: any scheme; it is reset first.
        duration: simulated time [s], rounded up to whole steps (and control periods).
        dt: RK4 step [s]. In sampled mode it is shrunk so a control period is whole steps.
        rate: control rate [Hz]; None evaluates the law continuously.
        q0, v0: initial state, default the path's start at rest, shape (n,).
        measurement_noise: standard deviations of the noise added to q [rad] and q̇ [rad/s]
            as the controller measures them (drawn once per sample, or per step in
            continuous mode and added to every stage's state).
        seed: of the noise generator.
        progress: called with the fraction done, about a hundred times.

    Returns:
        The logged series: every step in continuous mode, every control sample in sampled mode.

    Raises:
        SettingsError: a non-positive step, duration or rate.
        SimulationError: the state became non-finite.
    """
    if rate is not None and math.isfinite(rate) and rate > 0 and dt > 0:
        period = 1.0 / rate
        dt = period / max(1, math.ceil(period / dt - 1e-9))
    steps, per_sample = _check_settings(duration, dt, rate)
    n = robot.n
    model, data = robot.model, robot.model.createData()
    b, fc = robot.viscous, robot.coulomb
    q = np.array(controller.path.start if q0 is None else q0, dtype=float)
    v = np.zeros(n) if v0 is None else np.array(v0, dtype=float)
    controller.reset()
    z = controller.initial_state()
    rng = np.random.default_rng(seed)
    sq, sv = measurement_noise
    noisy = sq > 0 or sv > 0

    def accel(q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        return pin.aba(model, data, q, v, tau - (b * v + fc * np.sign(v)))

    sample_every = per_sample if rate is not None else 1
    m = steps // sample_every + 1
    T = np.empty(m)
    Q = np.empty((m, n))
    V = np.empty((m, n))
    TC = np.empty((m, n))
    TA = np.empty((m, n))
    Z = np.empty((m, controller.n_states))
    E = np.zeros(m, dtype=bool)
    report_every = max(1, steps // 100)
    h = dt
    row = 0
    tau_hold = np.zeros(n)

    nq = np.zeros(n)
    nv = np.zeros(n)
    for k in range(steps + 1):
        t = k * h
        if k % sample_every == 0:
            if noisy:
                nq = rng.normal(0.0, sq, n) if sq > 0 else nq
                nv = rng.normal(0.0, sv, n) if sv > 0 else nv
            if rate is None:
                tau_c, zd1 = controller.law(t, q + nq, v + nv, z)
                tau_hold = controller.saturate(tau_c)
            else:
                tau_hold = controller.torque(t, q + nq, v + nv)
                tau_c = controller.last_command
                z = controller.state
            T[row], Q[row], V[row], TC[row], TA[row], Z[row] = t, q, v, tau_c, tau_hold, z
            E[row] = controller.last_empty
            row += 1
            if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v)) and np.all(np.isfinite(z))):
                raise SimulationError(controller.scheme, t, "the state became non-finite")
        if k == steps:
            break
        if rate is None:
            # RK4 on x = (q, v, z); stage 1 is the logged evaluation
            a1 = accel(q, v, tau_hold)
            q2, v2, z2 = q + 0.5 * h * v, v + 0.5 * h * a1, z + 0.5 * h * zd1
            tc2, zd2 = controller.law(t + 0.5 * h, q2 + nq, v2 + nv, z2)
            a2 = accel(q2, v2, controller.saturate(tc2))
            q3, v3, z3 = q + 0.5 * h * v2, v + 0.5 * h * a2, z + 0.5 * h * zd2
            tc3, zd3 = controller.law(t + 0.5 * h, q3 + nq, v3 + nv, z3)
            a3 = accel(q3, v3, controller.saturate(tc3))
            q4, v4, z4 = q + h * v3, v + h * a3, z + h * zd3
            tc4, zd4 = controller.law(t + h, q4 + nq, v4 + nv, z4)
            a4 = accel(q4, v4, controller.saturate(tc4))
            q = q + h / 6.0 * (v + 2.0 * v2 + 2.0 * v3 + v4)
            v = v + h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
            z = z + h / 6.0 * (zd1 + 2.0 * zd2 + 2.0 * zd3 + zd4)
        else:
            a1 = accel(q, v, tau_hold)
            q2, v2 = q + 0.5 * h * v, v + 0.5 * h * a1
            a2 = accel(q2, v2, tau_hold)
            q3, v3 = q + 0.5 * h * v2, v + 0.5 * h * a2
            a3 = accel(q3, v3, tau_hold)
            q4, v4 = q + h * v3, v + h * a3
            a4 = accel(q4, v4, tau_hold)
            q = q + h / 6.0 * (v + 2.0 * v2 + 2.0 * v3 + v4)
            v = v + h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
        if progress is not None and k % report_every == 0:
            progress(k / steps)
    if progress is not None:
        progress(1.0)

    q_ref, v_ref = controller.reference(T, Z)
    scale = controller.scale(T, Z)
    plan = controller.plan
    return SimulationResult(
        scheme=controller.scheme,
        joint_names=robot.joint_names,
        t=T,
        q=Q,
        v=V,
        tau_cmd=TC,
        tau=TA,
        q_ref=np.asarray(q_ref),
        v_ref=np.asarray(v_ref),
        path_parameter=np.asarray(controller.path_parameter(T, Z)),
        scale=np.full(m, np.nan) if scale is None else scale,
        empty=E,
        start=controller.path.start,
        goal=controller.path.goal,
        torque_min=controller.torque_min.copy(),
        torque_max=controller.torque_max.copy(),
        t_final=plan.duration,
        dt=h,
        rate=rate,
    )
