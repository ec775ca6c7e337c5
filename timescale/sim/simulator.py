"""Run a controller on the true arm (a :mod:`plant <timescale.sim.plant>`), fixed steps ``dt``.

The plant is Pinocchio's eq. (1) with the URDF friction, stick–slip, RK4 with event location
(:class:`timescale.sim.plant.PinocchioPlant`, the default), or MuJoCo (``plant="mujoco"``,
sampled control only). Two modes:

- continuous (``rate=None``, as in the paper): the controller's law is evaluated at every RK4
  stage and its internal state z is integrated together with the plant, x = (q, q̇, z);
- sampled (``rate`` in Hz): the controller runs every 1/rate seconds through the real-time
  object a robot loop would use, :class:`timescale.control.sampled.SampledController` (its
  ``step(q, q̇)``), the torque is held (zero-order hold) and the plant is advanced with steps
  of ``dt`` in between.

Continuous mode and the plan's jumps: s̈ of a bang–(coast–)bang plan jumps at t_s, t_b and t_f,
so the controller's state equation is discontinuous in t there and a RK4 step across a jump is
only first-order accurate. That matters for the velocity bound on the time-scaling reference
(σ̇ = ċ s + c ṡ riding on σ̇_max when the plan starts braking: a 8e-4 overshoot on a random
arm): a step across a jump during which the bound acted is redone in pieces that end on the
jump (:func:`timescale.sim.plant.advance_across`, in the NumPy and the compiled loop alike). Steps where it did not act are left alone, so runs that never touch
a velocity limit (the paper's) are bit for bit what they were. The logged time grid is the same.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from timescale.control.base import Controller, velocity_rate_for
from timescale.control.sampled import SampledController
from timescale.exceptions import SettingsError, SimulationError
from timescale.model.robot import Robot
from timescale.sim.plant import (
    HeldTorque,
    Plant,
    advance_across,
    jumps_in,
    make_plant,
    plan_jumps,
    plant_dynamics,
)
from timescale.sim.result import SimulationResult

__all__ = ["plant_dynamics", "simulate"]  # plant_dynamics: the "sign" plant, kept importable here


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


def _fast_path(plant: Plant, controller: Controller) -> Any:
    """The compiled law for the lean loop (:mod:`timescale.sim.lean`), or None."""
    from timescale import jit

    if not jit.enabled():
        return None
    from timescale.sim import lean

    return lean.fast_path(plant, controller)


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
    plant: str | Plant = "pinocchio",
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
        plant: "pinocchio" (default), "mujoco" (the extra ``timescale[mujoco]``; sampled mode
            only), or a :class:`~timescale.sim.plant.Plant` object for ``robot``.

    Returns:
        The logged series: every step in continuous mode, every control sample in sampled mode.

    Raises:
        SettingsError: a non-positive step, duration or rate; an unknown plant, MuJoCo missing,
            or a plant that cannot run continuous control without ``rate``.
        SimulationError: the state became non-finite.
    """
    if rate is not None and math.isfinite(rate) and rate > 0 and dt > 0:
        period = 1.0 / rate
        dt = period / max(1, math.ceil(period / dt - 1e-9))
    steps, per_sample = _check_settings(duration, dt, rate)
    n = robot.n
    sim_plant = make_plant(robot, plant)
    if rate is None and not sim_plant.continuous:
        raise SettingsError(
            "rate",
            None,
            f"the {sim_plant.name} plant runs sampled control only: give a rate [Hz]",
        )
    q = np.array(controller.path.start if q0 is None else q0, dtype=float)
    v = np.zeros(n) if v0 is None else np.array(v0, dtype=float)
    controller.reset()
    z = controller.initial_state()
    controller.period = None  # continuous, unless the sampled loop below sets its period
    # the velocity viability bound's rate λ, resolved by RK4 steps of dt in continuous mode
    # (λ dt ≤ 0.1); sampled, time scaling uses the exact next-sample bound and Dahl–Nielsen's
    # substeps are ≤ 1e-4 s
    controller.velocity_rate = velocity_rate_for(
        dt if rate is None else None, controller.plan.duration
    )
    sampled = None if rate is None else SampledController(controller, period=per_sample * dt)
    rng = np.random.default_rng(seed)
    sq, sv = measurement_noise
    noisy = sq > 0 or sv > 0

    sample_every = per_sample if rate is not None else 1
    m = steps // sample_every + 1
    n_states = controller.n_states
    fast = _fast_path(sim_plant, controller)
    if fast is not None:
        from timescale.sim import lean

        runner = lean.continuous if rate is None else lean.sampled_mode
        T, X, TC, TA, Z, E = runner(
            sim_plant,  # type: ignore[arg-type]
            controller,
            fast,
            sampled,
            x0=(q, v, z),
            steps=steps,
            every=sample_every,
            h=dt,
            noise=(sq, sv, rng),
            progress=progress,
            stop=stop,
        )
        return _result(robot, controller, T, X, TC, TA, Z, E, dt, rate, sim_plant.name)
    # the integrated state x: (q, q̇, z) in continuous mode, (q, q̇) in sampled mode (z is the
    # controller's)
    x = np.concatenate((q, v, z)) if rate is None else np.concatenate((q, v))
    T = np.empty(m)
    X = np.empty((m, x.size))
    TC = np.empty((m, n))
    TA = np.empty((m, n))
    Z = np.empty((m, n_states))
    E = np.zeros(m, dtype=bool)
    report_every = max(1, steps // 100)
    h = dt
    row = 0
    tau_hold = np.zeros(n)
    tau_c = tau_hold
    n2 = 2 * n
    law, saturate = controller.law, controller.saturate
    empty = np.zeros(0)
    advance = sim_plant.advance

    nq = np.zeros(n)
    nv = np.zeros(n)

    def flow(t: float, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Continuous mode: (τ, ż) at (t, x); the law sees the noisy measurement."""
        q, v, z = x[:n], x[n:n2], x[n2:]
        tc, zd = law(t, q + nq, v + nv, z) if noisy else law(t, q, v, z)
        return saturate(tc), zd

    first: tuple[np.ndarray, np.ndarray] | None = None
    # the plan's times where s̈ jumps (t_s, t_b, t_f): a RK4 step across one has an O(h) error
    # in the controller's state; where the reference's velocity bound acted during such a
    # step, the step is redone in pieces that end on the jump (module docstring)
    jumps = plan_jumps(controller)
    clips = controller.velocity_clips
    for k in range(steps + 1):
        t = k * h
        if rate is None and jumps:
            clips = controller.velocity_clips
        if k % sample_every == 0:
            if noisy:
                nq = rng.normal(0.0, sq, n) if sq > 0 else nq
                nv = rng.normal(0.0, sv, n) if sv > 0 else nv
            if rate is None:
                # stage 1 of the step is the logged evaluation
                qx, vx, zx = x[:n], x[n:n2], x[n2:]
                tau_c, zd = law(t, qx + nq, vx + nv, zx) if noisy else law(t, qx, vx, zx)
                tau_hold = saturate(tau_c)
            else:
                assert sampled is not None
                q, v = x[:n], x[n:]
                tau_hold = sampled.step(q + nq, v + nv) if noisy else sampled.step(q, v)
                tau_c = sampled.last_command
                Z[row] = controller.state
                zd = empty
            first = (tau_hold, zd)
            T[row], X[row], TC[row], TA[row] = t, x, tau_c, tau_hold
            E[row] = controller.last_empty
            row += 1
            # one dot product finds a NaN or inf; the exact test only runs if it is not finite
            if not math.isfinite(x @ x) and not np.all(np.isfinite(x)):
                raise SimulationError(controller.scheme, t, "the state became non-finite")
            if rate is not None and not np.all(np.isfinite(Z[row - 1])):
                raise SimulationError(controller.scheme, t, "the state became non-finite")
            if not math.isfinite(tau_hold @ tau_hold) and not np.all(np.isfinite(tau_hold)):
                raise SimulationError(controller.scheme, t, "the torque became non-finite")
            if stop is not None and stop(t, x[:n].copy(), x[n:n2].copy()):
                break
        if k == steps:
            break
        if rate is None:
            inside = jumps_in(jumps, t, h)
            if inside:
                x = advance_across(sim_plant, controller, flow, t, x, h, first, inside, clips)
            else:
                x = advance(t, x, h, flow, first)
        else:
            x = advance(t, x, h, HeldTorque(tau_hold), (tau_hold, empty))
        first = None
        if progress is not None and k % report_every == 0:
            progress(k / steps)
    if progress is not None:
        progress(1.0)
    if row < m:  # stopped early
        m = row
        T, X, TC, TA, Z, E = T[:m], X[:m], TC[:m], TA[:m], Z[:m], E[:m]
    return _result(robot, controller, T, X, TC, TA, Z, E, h, rate, sim_plant.name)


def _result(
    robot: Robot,
    controller: Controller,
    T: np.ndarray,
    X: np.ndarray,
    TC: np.ndarray,
    TA: np.ndarray,
    Z: np.ndarray,
    E: np.ndarray,
    h: float,
    rate: float | None,
    plant: str,
) -> SimulationResult:
    """The SimulationResult of the logged rows: T (m,), X (m, 2n [+ n_z]), τ_cmd, τ (m, n),
    Z (m, n_z) in sampled mode, E (m,)."""
    n = robot.n
    n2 = 2 * n
    m = T.size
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
        velocity_max=controller.limits.velocity_max.copy(),
        position_lower=robot.q_lower.copy(),
        position_upper=robot.q_upper.copy(),
        t_final=plan.duration,
        dt=h,
        rate=rate,
        plant=plant,
    )
