"""What the three simulation loops share: a run's grid, checks and set-up, written once.

:func:`~timescale.sim.simulator.simulate` (the NumPy loop), :mod:`timescale.sim.lean` (its
compiled stages) and :func:`~timescale.sim.batch.simulate_batch` (B runs in lockstep) take
the same steps before and around their loops, all from here:

- the grid (:func:`schedule`): the checks of dt, duration and rate, the step shrunk so a
  control period is whole steps (:func:`control_step`), the step count;
- the initial state (:func:`start_state`): the path's start at rest unless given, checked;
- the controller's set-up (:func:`ready`): reset, its period, the velocity bound's rate λ,
  and in sampled mode the :class:`~timescale.control.sampled.SampledController` that ticks it;
- in the loops: the measurement noise (:class:`Noise`), the controller's law as the plant's
  input (:class:`LawFlow`), the logged rows (:func:`empty_series`), the sampled tick (:func:`tick`), the checks of a logged row
  (:func:`nonfinite`, :func:`status_error`), the compiled stages' work rows
  (:func:`work`, :func:`friction_code`) and log (:func:`unpack_log`), the steps the plant
  takes itself (:func:`plant_step`, :func:`held_step`), and the result (:func:`result`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from timescale.control import kernels as F
from timescale.control.base import Controller, velocity_rate_for
from timescale.control.sampled import SampledController
from timescale.exceptions import SettingsError, SimulationError
from timescale.model.robot import Robot
from timescale.sim.plant import HeldTorque, PinocchioPlant, Plant, advance_across
from timescale.sim.result import SimulationResult

Flow = Callable[[float, np.ndarray], tuple[np.ndarray, np.ndarray]]


def control_step(dt: float, rate: float | None) -> float:
    """The RK4 step [s] of a run at ``rate`` [Hz] (None: continuous, ``dt`` itself): ``dt``
    shrunk to T / ⌈T / dt⌉ so that a control period T = 1/rate is whole steps (a bad ``dt`` or
    ``rate`` is returned as it is, for :func:`schedule` to refuse)."""
    if rate is not None and math.isfinite(rate) and rate > 0 and dt > 0:
        period = 1.0 / rate
        return period / max(1, math.ceil(period / dt - 1e-9))
    return dt


@dataclass(frozen=True)
class Schedule:
    """The fixed-step grid of one run."""

    dt: float  #: the RK4 step [s] (:func:`control_step`)
    steps: int  #: RK4 steps in the run, whole control periods in sampled mode
    every: int  #: steps between two logged rows: a control period's, 1 in continuous mode
    rate: float | None  #: the control rate [Hz]; None: continuous

    @property
    def rows(self) -> int:
        """The logged rows of a full run: the start and one per ``every`` steps."""
        return self.steps // self.every + 1

    @property
    def period(self) -> float:
        """The control period [s]: ``every`` steps."""
        return self.every * self.dt


def schedule(duration: float, dt: float, rate: float | None) -> Schedule:
    """The grid of a run of ``duration`` [s] with steps ``dt`` [s] at ``rate`` [Hz]: the step
    of :func:`control_step`, ``duration`` rounded up to whole steps and control periods.

    Raises:
        SettingsError: a step, duration or rate that is not positive and finite, or a step
            longer than the duration.
    """
    dt = control_step(dt, rate)
    if not (math.isfinite(dt) and dt > 0):
        raise SettingsError("dt", dt, "the integration step must be positive")
    if not (math.isfinite(duration) and duration > 0):
        raise SettingsError("duration", duration, "the simulated duration must be positive")
    if dt > duration:
        raise SettingsError("dt", dt, f"the step is longer than the duration {duration:g} s")
    every = 1
    if rate is not None:
        if not (math.isfinite(rate) and rate > 0):
            raise SettingsError("rate", rate, "the control rate must be positive [Hz]")
        every = max(1, round(1.0 / (rate * dt)))
    steps = math.ceil(duration / dt - 1e-9)
    steps = math.ceil(steps / every) * every
    return Schedule(dt, steps, every, rate)


def start_state(
    controller: Controller, n: int, q0: Any = None, v0: Any = None
) -> tuple[np.ndarray, np.ndarray]:
    """(q(0) [rad], q̇(0) [rad/s]), shape (n,) each: ``q0`` (default the controller's path's
    start) and ``v0`` (default rest), as float copies.

    Raises:
        SettingsError: ``q0`` or ``v0`` not of shape (n,), or not finite.
    """
    q = np.array(controller.path.start if q0 is None else q0, dtype=float)
    v = np.zeros(n) if v0 is None else np.array(v0, dtype=float)
    for name, x in (("q0", q), ("v0", v)):
        if x.shape != (n,):
            raise SettingsError(name, x.shape, f"expected shape ({n},), one value per joint")
        if not np.all(np.isfinite(x)):
            raise SettingsError(name, x.tolist(), "must be finite")
    return q, v


def ready(controller: Controller, grid: Schedule) -> SampledController | None:
    """Set ``controller`` up for a run on ``grid``: reset, continuous (no period) unless the
    sampled loop returned gives it one, and the velocity viability bound's rate λ
    (:func:`~timescale.control.base.velocity_rate_for`): resolved by RK4 steps of dt in
    continuous mode (λ dt ≤ 0.1); sampled, time scaling uses the exact next-sample bound and
    Dahl–Nielsen's substeps are ≤ 1e-4 s. Returns the sampled loop (None: continuous)."""
    controller.reset()
    controller.period = None
    continuous = grid.rate is None
    controller.velocity_rate = velocity_rate_for(
        grid.dt if continuous else None, controller.plan.duration
    )
    return None if continuous else SampledController(controller, grid.period, copy=False)


class Noise:
    """The measurement noise of one run: standard deviations ``sq`` [rad], ``sv`` [rad/s]
    drawn from the generator of ``seed`` (q first, then q̇, each only if its deviation is
    positive); :attr:`q`, :attr:`v` shape (n,) hold the last draw (zero before the first)."""

    def __init__(self, sd: tuple[float, float], seed: int, n: int) -> None:
        self.sq, self.sv = sd
        self.on = self.sq > 0 or self.sv > 0
        self.rng = np.random.default_rng(seed)
        self.n = n
        self.q = np.zeros(n)
        self.v = np.zeros(n)

    def draw(self) -> None:
        """A new draw (a measurement's noise)."""
        if self.sq > 0:
            self.q = self.rng.normal(0.0, self.sq, self.n)
        if self.sv > 0:
            self.v = self.rng.normal(0.0, self.sv, self.n)


class LawFlow:
    """The plant's input in continuous mode, ``flow(t, x) -> (τ, ż)``: the controller's law at
    x = (q, q̇, z, …) measured with ``noise``'s last draw, saturated by eq. (2)."""

    def __init__(self, controller: Controller, noise: Noise, n: int) -> None:
        self.law, self.saturate = controller.law, controller.saturate
        self.noise = noise
        self.n, self.n2, self.nz = n, 2 * n, controller.n_states

    def command(self, t: float, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(τ_cmd [N m] before saturation, ż) at (t, x)."""
        n, n2, noise = self.n, self.n2, self.noise
        q, v, z = x[:n], x[n:n2], x[n2 : n2 + self.nz]
        return self.law(t, q + noise.q, v + noise.v, z) if noise.on else self.law(t, q, v, z)

    def __call__(self, t: float, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        tc, zd = self.command(t, x)
        return self.saturate(tc), zd


def empty_series(m: int, width: int, n: int, nz: int) -> tuple[np.ndarray, ...]:
    """The logged rows of a run, to be filled: (T (m,), X (m, width), τ_cmd (m, n), τ (m, n),
    Z (m, nz), E (m,) False)."""
    return (
        np.empty(m),
        np.empty((m, width)),
        np.empty((m, n)),
        np.empty((m, n)),
        np.empty((m, nz)),
        np.zeros(m, dtype=bool),
    )


def tick(sampled: SampledController, noise: Noise, q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """One sample of the sampled loop: a new noise draw, ``sampled.step`` on the measured
    (q, q̇) [rad, rad/s]; the held torque [N m], shape (n,)."""
    if noise.on:
        noise.draw()
        return sampled.step(q + noise.q, v + noise.v)
    return sampled.step(q.copy(), v.copy())


def nonfinite(
    scheme: str, t: float, x: np.ndarray, tau: np.ndarray, z: np.ndarray | None = None
) -> SimulationError | None:
    """The error of a logged row at t [s] whose state x (or controller state z) or torque τ is
    not finite, else None. (A dot product finds a NaN or inf; the exact test runs only then.)"""
    if (not math.isfinite(x @ x) and not np.all(np.isfinite(x))) or (
        z is not None and not np.all(np.isfinite(z))
    ):
        return SimulationError(scheme, t, "the state became non-finite")
    if not math.isfinite(tau @ tau) and not np.all(np.isfinite(tau)):
        return SimulationError(scheme, t, "the torque became non-finite")
    return None


def status_error(status: int, scheme: str, t: float) -> SimulationError | None:
    """The error a compiled stage's ``status`` flags at t [s] (non-finite state or torque)."""
    if status & F.NONFINITE:
        return SimulationError(scheme, t, "the state became non-finite")
    if status & F.BAD_TORQUE:
        return SimulationError(scheme, t, "the torque became non-finite")
    return None


def friction_code(plant: PinocchioPlant) -> int:
    """The friction code of :mod:`timescale.control.kernels` for ``plant``."""
    if plant.friction == "stick_slip" and bool(np.any(plant.fc > 0.0)):
        return F.STICK_SLIP
    return int(bool(np.any(plant.b != 0))) + 2 * int(bool(np.any(plant.fc != 0)))


def work(plant: PinocchioPlant, width: int, *x0: np.ndarray) -> np.ndarray:
    """The compiled stages' work rows of one run, shape (W_ROWS, width): the plant's viscous
    and Coulomb friction, and the state x = (q, q̇, z) from the pieces ``x0``."""
    W = np.zeros((F.W_ROWS, width))
    W[F.W_FB, : plant.n] = plant.b
    W[F.W_FC, : plant.n] = plant.fc
    if x0:
        x = np.concatenate(x0)
        W[F.W_X, : x.size] = x
    return W


def unpack_log(
    log: np.ndarray, n: int, nz: int, width: int, controller: Controller
) -> tuple[np.ndarray, ...]:
    """(T, X, τ_cmd, τ, Z, E) of a continuous run's compiled log, rows (t, x (``width``), τ_cmd,
    τ, empty); X keeps x = (q, q̇, z) with nz states; the controller's ``last_empty`` is the
    last row's."""
    rows = log.shape[0]
    n2 = 2 * n
    controller.last_empty = bool(log[-1, -1]) if rows else False
    X = log[:, 1 : 1 + n2 + nz]
    TC = np.ascontiguousarray(log[:, 1 + width : 1 + width + n])
    TA = np.ascontiguousarray(log[:, 1 + width + n : 1 + width + n2])
    return log[:, 0].copy(), X, TC, TA, np.empty((rows, 0)), log[:, -1] != 0.0


def plant_step(
    plant: Plant,
    controller: Controller,
    W: np.ndarray,
    flow: Flow,
    t: float,
    h: float,
    jumps: list[float] | None = None,
) -> None:
    """A continuous step the compiled stages cannot take, taken by the plant itself from the
    step's saved start (stick–slip events; across the plan's s̈ ``jumps``,
    :func:`~timescale.sim.plant.advance_across`), with ``flow`` as its input; the state row
    of ``W`` becomes x(t + h)."""
    size = 2 * plant.n + controller.n_states
    x0 = W[F.W_X0, :size].copy()
    if jumps:
        x = advance_across(
            plant, controller, flow, t, x0, h, None, jumps, controller.velocity_clips
        )
    else:
        first = (W[F.W_TA0, : plant.n].copy(), W[F.W_ZD0, : controller.n_states].copy())
        x = plant.advance(t, x0, h, flow, first)
    W[F.W_X, :size] = x


def held_step(plant: Plant, W: np.ndarray, t: float, h: float, hold: HeldTorque) -> None:
    """A sampled step the compiled stages cannot take, taken by the plant under the held
    torque from the step's saved start; the state row of ``W`` becomes x(t + h)."""
    W[F.W_X] = plant.advance(t, W[F.W_X0].copy(), h, hold, hold.value)


def result(
    robot: Robot,
    controller: Controller,
    series: tuple[np.ndarray, ...],
    h: float,
    rate: float | None,
    plant: str,
) -> SimulationResult:
    """The SimulationResult of the logged rows ``series`` = (T (m,), X (m, 2n [+ n_z]),
    τ_cmd, τ (m, n), Z (m, n_z) in sampled mode, E (m,))."""
    T, X, TC, TA, Z, E = series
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
