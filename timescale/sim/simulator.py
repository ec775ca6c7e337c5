"""Run a controller on the true arm: Pinocchio ABA with the URDF friction, fixed-step RK4.

Two modes:

- continuous (``rate=None``, as in the paper): the controller's law is evaluated at every RK4
  stage and its internal state z is integrated together with the plant, x = (q, q̇, z);
- sampled (``rate`` in Hz): the controller runs every 1/rate seconds through the real-time
  object a robot loop would use, :class:`timescale.control.sampled.SampledController` (its
  ``step(q, q̇)``), the torque is held (zero-order hold) and the plant is integrated with RK4
  steps of ``dt`` in between.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pinocchio as pin

from timescale.control.base import Controller
from timescale.control.sampled import SampledController
from timescale.exceptions import SettingsError, SimulationError
from timescale.model.robot import Robot
from timescale.sim.result import SimulationResult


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


#: up to this many joints the friction of :func:`plant_dynamics` is computed on Python floats
_SMALL = 8


def plant_dynamics(robot: Robot) -> Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]:
    """The plant of the simulator: q̈ = f(q, q̇, τ) of eq. (1) [rad/s^2], shape (n,).

    Pinocchio's ABA on ``robot.model`` with the URDF friction b q̇ + f_C sgn(q̇) taken off τ.
    The function keeps its own Pinocchio Data alive and leaves out the friction terms that are
    zero for this robot (no viscous: no b q̇; no Coulomb: no sgn), so it costs little more than
    one bare ``pinocchio.aba`` call.
    """
    model, data = robot.model, robot.model.createData()
    aba, sign, array = pin.aba, np.sign, np.array
    b, fc = robot.viscous.copy(), robot.coulomb.copy()
    if np.any(b != 0) and np.any(fc != 0):
        if robot.n > _SMALL:
            return lambda q, v, tau: aba(model, data, q, v, tau - (b * v + fc * sign(v)))
        # few joints: the same arithmetic on Python floats beats five small numpy operations
        coef = list(zip(b.tolist(), fc.tolist(), strict=True))

        def small(q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
            f = [
                ti - (bi * vi + fi * ((vi > 0.0) - (vi < 0.0)))
                for ti, vi, (bi, fi) in zip(tau.tolist(), v.tolist(), coef, strict=True)
            ]
            return aba(model, data, q, v, array(f))

        return small
    if np.any(b != 0):
        return lambda q, v, tau: aba(model, data, q, v, tau - b * v)
    if np.any(fc != 0):
        return lambda q, v, tau: aba(model, data, q, v, tau - fc * sign(v))
    return lambda q, v, tau: aba(model, data, q, v, tau)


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
    stop: Callable[[float, np.ndarray, np.ndarray], bool] | None = None,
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
        stop: called as ``stop(t, q, v)`` at every logged sample (t [s], q, q̇ of shape (n,),
            the true state); True ends the run there, with that sample the last one logged
            (e.g. once the arm has settled at the goal). The series are those of a full run,
            cut short.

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
    accel = plant_dynamics(robot)
    q = np.array(controller.path.start if q0 is None else q0, dtype=float)
    v = np.zeros(n) if v0 is None else np.array(v0, dtype=float)
    controller.reset()
    z = controller.initial_state()
    sampled = None if rate is None else SampledController(controller, period=per_sample * dt)
    rng = np.random.default_rng(seed)
    sq, sv = measurement_noise
    noisy = sq > 0 or sv > 0

    sample_every = per_sample if rate is not None else 1
    m = steps // sample_every + 1
    n_states = controller.n_states
    # the integrated state x: (q, q̇, z) in continuous mode, (q, q̇) in sampled mode (z is the
    # controller's); one array, so each RK4 combination is one numpy operation, not three
    x = np.concatenate((q, v, z)) if rate is None else np.concatenate((q, v))
    T = np.empty(m)
    X = np.empty((m, x.size))
    TC = np.empty((m, n))
    TA = np.empty((m, n))
    Z = np.empty((m, n_states))
    E = np.zeros(m, dtype=bool)
    report_every = max(1, steps // 100)
    h = dt
    hh, h6 = 0.5 * h, h / 6.0
    row = 0
    tau_hold = np.zeros(n)
    tau_c = tau_hold
    n2 = 2 * n
    law, saturate, cat = controller.law, controller.saturate, np.concatenate

    nq = np.zeros(n)
    nv = np.zeros(n)

    def flow(t: float, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Continuous mode: (ẋ, τ_cmd, τ) at (t, x); the law sees the noisy measurement."""
        q, v, z = x[:n], x[n:n2], x[n2:]
        tc, zd = law(t, q + nq, v + nv, z) if noisy else law(t, q, v, z)
        tau = saturate(tc)
        return cat((v, accel(q, v, tau), zd)), tc, tau

    def held(x: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Sampled mode: ẋ under the held torque."""
        q, v = x[:n], x[n:]
        return cat((v, accel(q, v, tau)))

    for k in range(steps + 1):
        t = k * h
        if k % sample_every == 0:
            if noisy:
                nq = rng.normal(0.0, sq, n) if sq > 0 else nq
                nv = rng.normal(0.0, sv, n) if sv > 0 else nv
            if rate is None:
                k1, tau_c, tau_hold = flow(t, x)  # stage 1 of RK4 is the logged evaluation
            else:
                assert sampled is not None
                q, v = x[:n], x[n:]
                tau_hold = sampled.step(q + nq, v + nv) if noisy else sampled.step(q, v)
                tau_c = sampled.last_command
                Z[row] = controller.state
            T[row], X[row], TC[row], TA[row] = t, x, tau_c, tau_hold
            E[row] = controller.last_empty
            row += 1
            # one dot product finds a NaN or inf; the exact test only runs if it is not finite
            if not math.isfinite(x @ x) and not np.all(np.isfinite(x)):
                raise SimulationError(controller.scheme, t, "the state became non-finite")
            if rate is not None and not np.all(np.isfinite(Z[row - 1])):
                raise SimulationError(controller.scheme, t, "the state became non-finite")
            if stop is not None and stop(t, x[:n].copy(), x[n:n2].copy()):
                break
        if k == steps:
            break
        if rate is None:
            # RK4 on x = (q, v, z)
            k2 = flow(t + hh, x + hh * k1)[0]
            k3 = flow(t + hh, x + hh * k2)[0]
            k4 = flow(t + h, x + h * k3)[0]
        else:
            k1 = held(x, tau_hold)
            k2 = held(x + hh * k1, tau_hold)
            k3 = held(x + hh * k2, tau_hold)
            k4 = held(x + h * k3, tau_hold)
        x = x + h6 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        if progress is not None and k % report_every == 0:
            progress(k / steps)
    if progress is not None:
        progress(1.0)
    if row < m:  # stopped early
        m = row
        T, X, TC, TA, Z, E = T[:m], X[:m], TC[:m], TA[:m], Z[:m], E[:m]

    Q = np.ascontiguousarray(X[:, :n])
    V = np.ascontiguousarray(X[:, n:n2])
    if rate is None:
        Z = np.ascontiguousarray(X[:, n2:])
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
