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
  takes itself (:func:`plant_step`, :func:`held_step`), the steps split where the
  reference crosses a path break (:class:`PathBreaks`, :func:`break_step`), and the result
  (:func:`result`).
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from timescale import jit
from timescale.control import kernels as F
from timescale.control.base import Controller, velocity_rate_for
from timescale.control.sampled import SampledController
from timescale.exceptions import SettingsError, SimulationError
from timescale.model.robot import Robot
from timescale.sim.plant import (
    PLANT_COUNTERS,
    HeldTorque,
    PinocchioPlant,
    Plant,
    SlipTrial,
    advance_across,
    jumps_in,
    plan_jumps,
    split_advance,
)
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
    slip: SlipTrial | None = None,
) -> None:
    """A continuous step the compiled stages cannot take, taken by the plant itself from the
    step's saved start (stick–slip events; across the plan's s̈ ``jumps``,
    :func:`~timescale.sim.plant.advance_across`), with ``flow`` as its input and, on a
    :class:`~timescale.sim.plant.PinocchioPlant` outside ``jumps``, its slipping trial steps
    by ``slip`` (the lean loop's compiled stages; None: the plant's own); the state row of
    ``W`` becomes x(t + h)."""
    x0, first = _saved_start(plant, controller, W)
    if jumps:
        x = advance_across(
            plant, controller, flow, t, x0, h, None, jumps, controller.velocity_clips
        )
    elif slip is not None and isinstance(plant, PinocchioPlant):
        x = plant.advance(t, x0, h, flow, first, slip)
    else:
        x = plant.advance(t, x0, h, flow, first)
    W[F.W_X, : x0.size] = x


def _saved_start(
    plant: Plant, controller: Controller, W: np.ndarray
) -> tuple[np.ndarray, tuple[np.ndarray, np.ndarray]]:
    """A compiled step's saved start in ``W``, for the plant to take the step again: the state
    x = (q, q̇, z) and the first stage's (τ, ż), copies."""
    n, nz = plant.n, controller.n_states
    first = (W[F.W_TA0, :n].copy(), W[F.W_ZD0, :nz].copy())
    return W[F.W_X0, : 2 * n + nz].copy(), first


#: a crossing of a path break is located to this many seconds: the one piece that straddles
#: it carries an error ≤ BREAK_TOL · |Δż| (the jump of the state's rate there)
BREAK_TOL = 1e-14
#: halvings of a step's remainder when a crossing is located (2^-60 h is below any BREAK_TOL)
MAX_HALVINGS = 60
#: crossings handled inside one step; past them the rest of the step is one plain piece
MAX_CROSSINGS = 8


class PathBreaks:
    """The continuous run's steps across a break of the path (:attr:`JointPath.jumps
    <timescale.plan.path.JointPath.jumps>`: q_d″ jumps where a line meets an arc, q_d′ at a
    rest point), split where the reference's σ crosses it.

    Why: the controllers' state equations (time scaling's c̈, Dahl–Nielsen's σ̈) take q_d′(σ)
    and q_d″(σ) of the stage's σ, so they jump where σ crosses a break, and a RK4 step across
    a jump is first-order accurate: its stages see a mix of both sides weighted 1/6, 1/3, 1/3,
    1/6 whatever the fraction of the step spent on each, an error O(h |Δż|) in the state. With
    the velocity bound active there (the reference at v_max as it enters an arc), that error is
    the reference's overshoot: 1 + 1.3e-4 × v_max on the small via run's best options.

    The step from t is redone in pieces (:meth:`advance`) when σ at its ends (:meth:`sigma`)
    lies on the two sides of a break b (a stage at σ ≥ b sees the segment after it, as
    :func:`~timescale.plan.path_kernel.segment` does). The crossing is located by halving: a
    piece [t, τ] is *clean* if every one of its stages (and its end) has σ on the start's side
    of b; τ_lo (clean) and τ_hi (not) close in to ``BREAK_TOL``; the step is then [t, τ_lo]
    (smooth: fourth order), the straddling sliver [τ_lo, τ_hi] (error ≤ BREAK_TOL |Δż|), and
    the rest from τ_hi, located again if it crosses another break. Each piece is split at the
    plan's s̈ jumps inside it (:func:`~timescale.sim.plant.split_advance`). A step that crosses
    nothing is left as it is, so a run on a line (no breaks) or that never reaches a break is bit
    for bit what it was; steps that cross are a few per break, each ≈ 2 log2(h / BREAK_TOL)
    pieces. Off (``on`` False) in sampled mode (the controller integrates its own state between
    samples), for a controller without a path state (tracking: its σ = s(t) is the plan's) and
    for a path without jumps.
    """

    def __init__(self, controller: Controller, grid: Schedule, n: int) -> None:
        jumps = np.asarray(getattr(controller.path, "jumps", ()), dtype=float)
        self.on = (
            grid.rate is None
            and controller.scheme in ("time_scaling", "dahl_nielsen")
            and controller.n_states > 0
            and jumps.size > 0
        )
        self.jumps = sorted(jumps.tolist())
        self.controller = controller
        self.n2 = 2 * n
        self.nz = controller.n_states
        self.plan_jumps = plan_jumps(controller)
        self.crossings = 0  #: steps redone in pieces (diagnostics)
        # σ = c s(t) for time scaling (TimeScaling.path_parameter), σ = z_0 for Dahl–Nielsen:
        # the plan's s on the grid once, so the test per step is a product and a bisection
        self.s: np.ndarray | None = None
        if self.on and controller.scheme == "time_scaling":
            times = np.arange(grid.steps + 1) * grid.dt
            self.s = np.asarray(controller.plan.at_time(times)[0], dtype=float)

    def sigma(self, k: int, x: np.ndarray) -> float:
        """σ at grid row k of state x = (q, q̇, z) (the per-step test's, from the grid's s)."""
        z0 = float(x[self.n2])
        return z0 * float(self.s[k]) if self.s is not None else z0

    def crossed(self, s0: float, s1: float) -> bool:
        """Whether a break b lies between σ = s0 and s1 (min < b ≤ max: the sides of b)."""
        lo, hi = (s0, s1) if s0 <= s1 else (s1, s0)
        return bisect.bisect_right(self.jumps, hi) > bisect.bisect_right(self.jumps, lo)

    def exact_sigma(self, t: float, x: np.ndarray) -> float:
        """σ at (t [s], x): the controller's own path_parameter."""
        z = x[self.n2 : self.n2 + self.nz]
        return float(self.controller.path_parameter(np.array([t]), z[None])[0])

    def _piece(
        self,
        plant: Plant,
        flow: Flow,
        a: float,
        x: np.ndarray,
        b: float,
        first: tuple[np.ndarray, np.ndarray] | None,
    ) -> tuple[np.ndarray, list[float]]:
        """(x(b), σ of every stage the piece [a, b] evaluated and of its end)."""
        seen: list[float] = [self.exact_sigma(a, x)]

        def watched(t: float, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            seen.append(self.exact_sigma(t, y))
            return flow(t, y)

        x_b = split_advance(plant, watched, a, x, first, b, jumps_in(self.plan_jumps, a, b - a))
        seen.append(self.exact_sigma(b, x_b))
        return x_b, seen

    def _first_break(self, seen: list[float]) -> float | None:
        """The break nearest the piece's start σ that its stages' σ straddle, or None."""
        s0 = seen[0]
        lo, hi = min(seen), max(seen)
        inside = self.jumps[
            bisect.bisect_right(self.jumps, lo) : bisect.bisect_right(self.jumps, hi)
        ]
        if not inside:
            return None
        ahead = [b for b in inside if b > s0]
        return min(ahead) if ahead else max(inside)

    def advance(
        self,
        plant: Plant,
        flow: Flow,
        t: float,
        x: np.ndarray,
        h: float,
        first: tuple[np.ndarray, np.ndarray] | None,
    ) -> np.ndarray:
        """x(t + h) [the state (q, q̇, z)] by pieces that end where σ crosses a break (class
        docstring); ``first`` = ``flow(t, x)`` if already evaluated."""
        self.crossings += 1
        end = t + h
        a = t
        for _ in range(MAX_CROSSINGS):
            counts = {c: getattr(plant, c) for c in PLANT_COUNTERS if hasattr(plant, c)}
            x_end, seen = self._piece(plant, flow, a, x, end, first)
            b = self._first_break(seen)
            if b is None:
                return x_end
            side = seen[0] >= b
            lo, hi = a, end
            for _ in range(MAX_HALVINGS):
                mid = 0.5 * (lo + hi)
                if hi - lo <= BREAK_TOL or not lo < mid < hi:
                    break
                _, sm = self._piece(plant, flow, a, x, mid, first)
                if all((s >= b) == side for s in sm):
                    lo = mid
                else:
                    hi = mid
            for c, value in counts.items():  # the trials leave the plant's counters as they were
                setattr(plant, c, value)
            if lo > a:
                x, _ = self._piece(plant, flow, a, x, lo, first)
                first = None
            x, _ = self._piece(plant, flow, lo, x, hi, first)  # the sliver that straddles b
            a, first = hi, None
        return split_advance(plant, flow, a, x, None, end, jumps_in(self.plan_jumps, a, end - a))


def break_step(
    breaks: PathBreaks,
    plant: Plant,
    controller: Controller,
    W: np.ndarray,
    flow: Flow,
    t: float,
    h: float,
    k: int,
    s0: float,
) -> float:
    """After a compiled step from row k at t [s]: if σ crossed a path break on it (σ = ``s0``
    at its start), redo it by :meth:`PathBreaks.advance` from the step's saved start (the
    state row of ``W`` becomes x(t + h)). Returns σ at the step's end."""
    s1 = breaks.sigma(k + 1, W[F.W_X])
    if not breaks.crossed(s0, s1):
        return s1
    x0, first = _saved_start(plant, controller, W)
    W[F.W_X, : x0.size] = breaks.advance(plant, flow, t, x0, h, first)
    return breaks.sigma(k + 1, W[F.W_X])


def held_step(
    plant: PinocchioPlant,
    W: np.ndarray,
    t: float,
    h: float,
    hold: HeldTorque,
    slip: HeldSlip | None = None,
) -> None:
    """A sampled step the compiled stages cannot take, taken by the plant under the held
    torque from the step's saved start, its slipping trial steps by ``slip`` (None: the
    plant's own); the state row of ``W`` becomes x(t + h)."""
    W[F.W_X] = plant.advance(t, W[F.W_X0].copy(), h, hold, hold.value, slip)


class HeldSlip:
    """The trial steps of the plant's event location (:data:`~timescale.sim.plant.SlipTrial`)
    under a held torque, by the sampled mode's compiled stages (:func:`kernels.held_stage
    <timescale.control.kernels.held_stage>`) and one bare ``pinocchio.aba`` per stage, as the
    lean loop takes a step.

    Why: a velocity that reaches zero inside a step is located by bisection to
    :data:`~timescale.sim.plant.EVENT_TOL`, ≈ 30 RK4 trials from the step's start; in NumPy
    (:meth:`PinocchioPlant._rk4 <timescale.sim.plant.PinocchioPlant._rk4>`) they were 90 % of
    the stick–slip runs' time. The stages are the plant's arithmetic operation for operation
    (x + h/2 k₁, …, x + (h/6)(k₁ + 2 k₂ + 2 k₃ + k₄), friction τ − (b q̇ + f_C s)) and the
    end's GUARD bit is the slipping guard s_j q̇_j > 0 of ``_holds``, so the located events and
    the run are the same to the bit. Stage 1 starts from the plant's k₁ and mode signs s
    (a joint released from rest has q̇ = 0 but s = ±1), not from the stages' own start.
    """

    def __init__(self, plant: PinocchioPlant) -> None:
        n = plant.n
        self.n = n
        self.W = work(plant, 2 * n)
        self.model, self.data = plant.model, plant.model.createData()
        self.stage = jit.entry(F.held_stage, self.W, np.zeros(n), 0, 1.0, F.STICK_SLIP)

    def __call__(
        self, t: float, x: np.ndarray, tau: np.ndarray, sign: np.ndarray, k1: np.ndarray
    ) -> Callable[[float], tuple[np.ndarray, bool]]:
        n, W, stage, fr = self.n, self.W, self.stage, F.STICK_SLIP
        model, data, aba = self.model, self.data, pin.aba
        W[F.W_TA, :n] = tau
        W[F.W_SG, :n] = sign
        a1 = np.ascontiguousarray(k1[n : 2 * n])
        X, XS, tf = W[F.W_X], W[F.W_XS], W[F.W_TF, :n]
        qs, vs = XS[:n], XS[n : 2 * n]

        def trial(h: float) -> tuple[np.ndarray, bool]:
            X[:] = x
            XS[:] = x
            stage(W, a1, 1, h, fr)
            stage(W, aba(model, data, qs, vs, tf), 2, h, fr)
            stage(W, aba(model, data, qs, vs, tf), 3, h, fr)
            guard = stage(W, aba(model, data, qs, vs, tf), 4, h, fr) & F.GUARD
            return X.copy(), not guard

        return trial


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
