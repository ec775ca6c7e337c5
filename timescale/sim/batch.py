"""Many runs on one robot model in lockstep: :func:`simulate_batch`.

B controllers (any mix of schemes, goals, gains, nominal models, noise seeds and rates) on the
same plant advance together, step by step: one compiled call per RK4 stage for the whole batch
(:func:`timescale.control.kernels.batch_cont`, ``batch_held``) and one dynamics evaluation per
stage for all columns, either

- ``backend="loop"``: a bare ``pinocchio.aba`` per column, the very call of
  :func:`~timescale.sim.simulator.simulate`, so each run equals its single run bit for bit; or
- ``backend="pool"``: Pinocchio's ``abaInParallel`` over a ``ModelPool`` with (n, B) matrices,
  one call for the batch, ``threads`` OpenMP threads. Pinocchio 4.1 computes it in the WORLD
  convention where ``pin.aba`` uses LOCAL: the same dynamics with other rounding, so a run
  differs from its single run by rounding only (≈1e-15 rad in q; tests/test_batch.py).

Semantics are :func:`~timescale.sim.simulator.simulate`'s: the plant's friction (``sign`` or
stick–slip; a column whose step needs the plant's own event handling takes that step through
:meth:`~timescale.sim.plant.PinocchioPlant.advance`, alone), the controller's sampled loop
(:class:`~timescale.control.sampled.SampledController`), the noise drawn per column from its
own seed in the same order. Columns run in lockstep groups of the same mode and step; a
controller without a kernel (a subclass with a law of its own:
:meth:`Controller.fast <timescale.control.base.Controller.fast>` is None) runs by
:func:`~timescale.sim.simulator.simulate` on its own.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from timescale import jit
from timescale.control import kernels as K
from timescale.control.base import Controller
from timescale.control.sampled import SampledController
from timescale.exceptions import SettingsError, SimulationError, TimescaleError
from timescale.model.robot import Robot
from timescale.sim.common import (
    HeldSlip,
    LawFlow,
    Noise,
    PathBreaks,
    Schedule,
    break_step,
    empty_series,
    friction_code,
    held_step,
    nonfinite,
    plant_step,
    ready,
    result,
    schedule,
    start_state,
    status_error,
    tick,
    unpack_log,
    work,
)
from timescale.sim.plant import HeldTorque, PinocchioPlant, jumps_in, plan_jumps
from timescale.sim.result import SimulationResult

BACKENDS = ("auto", "loop", "pool")


@dataclass
class _Column:
    """One run of the batch: its controller, settings and outcome."""

    index: int
    controller: Controller
    grid: Schedule
    noise: tuple[float, float]
    seed: int
    q0: np.ndarray
    v0: np.ndarray
    result: SimulationResult | TimescaleError | None = None
    sampled: SampledController | None = None  #: its sampled loop (:func:`ready`)

    @property
    def rate(self) -> float | None:
        return self.grid.rate


def _per_column(value: Any, B: int, name: str, pair: bool = False) -> list[Any]:
    """``value`` for every column: one value for all, or a sequence of B."""
    single = value is None or isinstance(value, int | float) or (pair and _is_pair(value))
    if single:
        return [value] * B
    values = list(value)
    if len(values) != B:
        raise SettingsError(name, len(values), f"expected one value or {B}")
    return values


def _is_pair(value: Any) -> bool:
    return (
        isinstance(value, tuple)
        and len(value) == 2
        and all(isinstance(x, int | float) for x in value)
    )


def simulate_batch(
    robot: Robot,
    controllers: Sequence[Controller],
    duration: float,
    dt: float = 1e-4,
    rate: float | None | Sequence[float | None] = None,
    q0: np.ndarray | Sequence[np.ndarray] | None = None,
    v0: np.ndarray | Sequence[np.ndarray] | None = None,
    measurement_noise: tuple[float, float] | Sequence[tuple[float, float]] = (0.0, 0.0),
    seed: int | Sequence[int] = 0,
    friction: str = "stick_slip",
    backend: str = "auto",
    threads: int = 1,
    errors: str = "raise",
) -> list[SimulationResult | TimescaleError]:
    """Simulate every controller on ``robot`` for ``duration`` seconds, in lockstep.

    Args:
        robot: the plant, shared by every run (its Pinocchio model, friction, limits).
        controllers: B controllers (each is reset first; they must be distinct objects).
        duration, dt: as :func:`~timescale.sim.simulator.simulate` [s].
        rate, q0, v0, measurement_noise, seed: one value for all runs or one per run, as
            :func:`~timescale.sim.simulator.simulate` takes them.
        friction: the plant's friction model (:class:`~timescale.sim.plant.PinocchioPlant`).
        backend: "loop" (bit-identical to single runs), "pool" (``abaInParallel``), "auto"
            (pool for 16 columns or more, where it is faster, else loop).
        threads: OpenMP threads of the pool backend.
        errors: "raise" the first run's SimulationError, or "return" it in that run's place.

    Returns:
        One :class:`SimulationResult` per controller, in order (or the error of a failed run).

    Raises:
        SettingsError: a bad backend, thread count, errors mode or per-run list length; the
            settings errors of :func:`~timescale.sim.simulator.simulate`.
        SimulationError: a run became non-finite (``errors="raise"``).
    """
    from timescale.sim.simulator import simulate

    if backend not in BACKENDS:
        raise SettingsError("backend", backend, "expected one of " + ", ".join(BACKENDS))
    if errors not in ("raise", "return"):
        raise SettingsError("errors", errors, "expected 'raise' or 'return'")
    if not (isinstance(threads, int) and threads >= 1):
        raise SettingsError("threads", threads, "must be a positive integer")
    if len({id(c) for c in controllers}) != len(controllers):
        raise SettingsError("controllers", len(controllers), "each run needs its own controller")
    B = len(controllers)
    rates = _per_column(rate, B, "rate")
    noises = _per_column(measurement_noise, B, "measurement_noise", pair=True)
    seeds = _per_column(seed, B, "seed")
    starts = [None] * B if q0 is None or np.ndim(q0) == 1 else list(q0)
    speeds = [None] * B if v0 is None or np.ndim(v0) == 1 else list(v0)
    if q0 is not None and np.ndim(q0) == 1:
        starts = [q0] * B
    if v0 is not None and np.ndim(v0) == 1:
        speeds = [v0] * B
    cols: list[_Column] = []
    for b, ctrl in enumerate(controllers):
        grid = schedule(duration, dt, rates[b])
        q, v = start_state(ctrl, robot.n, starts[b], speeds[b])
        cols.append(_Column(b, ctrl, grid, tuple(noises[b]), int(seeds[b]), q, v))

    groups: dict[tuple[bool, float, int], list[_Column]] = {}
    for col in cols:
        fast = col.controller.fast() if jit.enabled() else None
        if fast is None or B == 1:
            col.result = _single(simulate, robot, col, duration, dt, friction, errors)
            continue
        groups.setdefault((col.rate is None, col.grid.dt, col.grid.steps), []).append(col)
    for (continuous, h, steps), group in groups.items():
        use_pool = backend == "pool" or (backend == "auto" and len(group) >= 16)
        runner = _Lockstep(robot, group, h, steps, friction, use_pool, threads)
        runner.run(continuous)
        for col in group:
            if isinstance(col.result, TimescaleError) and errors == "raise":
                raise col.result
    out: list[SimulationResult | TimescaleError] = []
    for col in cols:
        assert col.result is not None
        out.append(col.result)
    return out


def _single(
    simulate: Any,
    robot: Robot,
    col: _Column,
    duration: float,
    dt: float,
    friction: str,
    errors: str,
) -> SimulationResult | TimescaleError:
    try:
        return simulate(
            robot,
            col.controller,
            duration,
            dt=dt,
            rate=col.rate,
            q0=col.q0,
            v0=col.v0,
            measurement_noise=col.noise,
            seed=col.seed,
            plant=PinocchioPlant(robot, friction=friction),
        )
    except SimulationError as exc:
        if errors == "raise":
            raise
        return exc


class _Lockstep:
    """One group of columns with the same mode, step and step count, advanced together."""

    def __init__(
        self,
        robot: Robot,
        cols: list[_Column],
        h: float,
        steps: int,
        friction: str,
        pool: bool,
        threads: int,
    ) -> None:
        self.robot = robot
        self.cols = cols
        self.h = h
        self.steps = steps
        self.n = robot.n
        self.B = len(cols)
        self.plants = [PinocchioPlant(robot, friction=friction) for _ in cols]
        self.model = robot.model
        self.data = robot.model.createData()
        self.threads = threads
        self.pool = pin.ModelPool(robot.model, max(threads, 1)) if pool else None
        self.live = np.ones(self.B, dtype=np.bool_)

    # ---- the dynamics of every column ---------------------------------------------------------
    def _aba(self, Q: np.ndarray, V: np.ndarray, TF: np.ndarray, A: np.ndarray) -> None:
        if self.pool is not None:
            pin.abaInParallel(self.threads, self.pool, Q, V, TF, A)
            return
        model, data, aba, live = self.model, self.data, pin.aba, self.live
        for b in range(self.B):
            if live[b]:
                A[:, b] = aba(model, data, Q[:, b], V[:, b], TF[:, b])

    def _stuck(self, status: np.ndarray, any_status: int) -> list[int]:
        """The live columns whose step the stages flagged STUCK (the plant takes it)."""
        if not any_status & K.STUCK:
            return []
        return [int(b) for b in np.flatnonzero(status & K.STUCK) if self.live[b]]

    def _fail(self, b: int, exc: TimescaleError) -> None:
        self.live[b] = False
        self.cols[b].result = exc

    def run(self, continuous: bool) -> None:
        for col in self.cols:  # as simulate() sets its controller up
            col.sampled = ready(col.controller, col.grid)
        series = self._continuous() if continuous else self._sampled()
        for b, col in enumerate(self.cols):
            if col.result is None:
                col.result = result(
                    self.robot, col.controller, series[b], self.h, col.rate, self.plants[b].name
                )

    # ---- continuous mode ------------------------------------------------------------------------
    def _continuous(self) -> list[tuple[np.ndarray, ...]]:
        n, B, h, steps = self.n, self.B, self.h, self.steps
        n2 = 2 * n
        N = n2 + 2
        cols = self.cols
        fasts = [col.controller.fast() for col in cols]
        PJ3 = np.stack([f.PJ for f in fasts])
        # (a Dahl–Nielsen law on a phase-plane plan carries its nodes after the scalars: pad)
        PS2 = np.zeros((B, max(f.PS.size for f in fasts)))
        for b, f in enumerate(fasts):
            PS2[b, : f.PS.size] = f.PS
        W3 = np.stack(
            [
                work(self.plants[b], N, col.q0, col.v0, col.controller.initial_state())
                for b, col in enumerate(cols)
            ]
        )
        log3 = np.empty((B, steps + 1, 2 + N + n2))
        Q, V, TF, A = (np.zeros((n, B), order="F") for _ in range(4))
        status = np.zeros(B, dtype=np.int64)
        noises = [Noise(col.noise, col.seed, n) for col in cols]
        flags = np.array(
            [
                (K.NOISY if noises[b].on else 0) | (friction_code(self.plants[b]) << K.FR_SHIFT)
                for b in range(B)
            ],
            dtype=np.int64,
        )
        both, prep = flags | (K.PREP | K.LAW), flags | K.PREP
        # columns whose law needs Python between the PREP and LAW halves of a stage
        special = [b for b in range(B) if not (fasts[b].constant_model and fasts[b].bang_bang)]
        only_prep = prep.copy()
        for b in special:
            both[b] = prep[b]
        stage = jit.entry(
            K.batch_cont, W3, PJ3, PS2, Q, V, TF, A, log3, self.live, status, 0.0, 0, h, 0, both
        )
        hh = 0.5 * h
        live = self.live
        law_only = flags | K.LAW
        # each column's input for a step the plant takes itself: its Controller.law (simulate's)
        flows = [LawFlow(col.controller, noises[b], n) for b, col in enumerate(cols)]

        def finish_special(t: float, j: int, row: int) -> None:
            """The Python half of a stage for the columns that need it (nominal models with
            Pinocchio terms, plans other than bang-bang): k, h, the plan sample, then the law."""
            for b in special:
                if not live[b]:
                    continue
                f, PJb = fasts[b], PJ3[b]
                if not f.constant_model:
                    qm, vm = (
                        (W3[b, K.W_QM, :n], W3[b, K.W_VM, :n])
                        if noises[b].on
                        else (W3[b, K.W_XS, :n], W3[b, K.W_XS, n:n2])
                    )
                    f.refresh(qm, vm, PJ=PJb)  # k, h at the stage's measurement
                if not f.bang_bang:
                    s, sd, sdd = f.sample(t)
                    PS2[b, K.S_S], PS2[b, K.S_SD], PS2[b, K.S_SDD] = s, sd, sdd
                st = K.cont_stage(
                    int(PS2[b, K.S_SCHEME]),
                    W3[b],
                    PJb,
                    PS2[b],
                    A[:, b].copy(),
                    log3[b],
                    t,
                    j,
                    h,
                    row,
                    int(law_only[b]),
                )
                status[b] |= st
                Q[:, b] = W3[b, K.W_XS, :n]
                V[:, b] = W3[b, K.W_XS, n:n2]
                TF[:, b] = W3[b, K.W_TF, :n]

        def by_plant(b: int, t: float, inside: list[float] | None = None) -> None:
            """Column b's step by the plant, as simulate() takes it (across the plan's s̈ jumps
            ``inside``: advance_across)."""
            plant_step(self.plants[b], cols[b].controller, W3[b], flows[b], t, h, inside)

        # each column's plan jumps where its velocity bound may act (as in simulate())
        jumps = [plan_jumps(col.controller) for col in cols]
        # each column's steps across which σ crosses a break of its path, redone in pieces
        breaks = [PathBreaks(col.controller, col.grid, n) for col in cols]
        s0 = [br.sigma(0, W3[b, K.W_X]) if br.on else 0.0 for b, br in enumerate(breaks)]
        rows = 0
        for k in range(steps + 1):
            t = k * h
            for b in range(B):
                noise = noises[b]
                if noise.on and live[b]:
                    noise.draw()
                    W3[b, K.W_NQ, :n] = noise.q
                    W3[b, K.W_NV, :n] = noise.v
            any_st = stage(W3, PJ3, PS2, Q, V, TF, A, log3, live, status, t, 0, h, k, both)
            if special:
                finish_special(t, 0, k)
                any_st = int(np.bitwise_or.reduce(status))
            rows = k + 1
            if any_st & (K.NONFINITE | K.BAD_TORQUE):
                for bb in np.flatnonzero(status & (K.NONFINITE | K.BAD_TORQUE)):
                    b = int(bb)
                    error = status_error(int(status[b]), cols[b].controller.scheme, t)
                    assert error is not None
                    self._fail(b, error)
            if k == steps or not live.any():
                break
            stuck = self._stuck(status, any_st)
            crossing = []
            for b in range(B):
                if jumps[b] and live[b]:
                    inside = jumps_in(jumps[b], t, h)
                    if inside:
                        crossing.append((b, inside))
            if crossing:
                stuck = [b for b in stuck if all(b != c for c, _ in crossing)]
            for b in [*stuck, *(c for c, _ in crossing)]:  # this step by the plant: the column
                live[b] = False  # sits out the compiled stages
            self._aba(Q, V, TF, A)
            for j, tj in ((1, t + hh), (2, t + hh), (3, t + h)):
                stage(W3, PJ3, PS2, Q, V, TF, A, log3, live, status, tj, j, h, k, both)
                if special:
                    finish_special(tj, j, k)
                self._aba(Q, V, TF, A)
            if (
                stage(W3, PJ3, PS2, Q, V, TF, A, log3, live, status, t, 4, h, k, only_prep)
                & K.GUARD
            ):
                for bb in np.flatnonzero(status & K.GUARD):
                    if live[bb]:
                        by_plant(int(bb), t)
            for b in stuck:
                live[b] = True
                by_plant(b, t)
            for b, inside in crossing:
                live[b] = True
                by_plant(b, t, inside)
            for b, br in enumerate(breaks):
                if br.on and live[b]:
                    controller = cols[b].controller
                    s0[b] = break_step(
                        br, self.plants[b], controller, W3[b], flows[b], t, h, k, s0[b]
                    )
        return [
            unpack_log(log3[b, :rows], n, col.controller.n_states, N, col.controller)
            for b, col in enumerate(cols)
        ]

    # ---- sampled mode ---------------------------------------------------------------------------
    def _sampled(self) -> list[tuple[np.ndarray, ...]]:
        n, B, h, steps = self.n, self.B, self.h, self.steps
        n2 = 2 * n
        cols = self.cols
        loops = [col.sampled for col in cols]
        W3 = np.stack([work(self.plants[b], n2, col.q0, col.v0) for b, col in enumerate(cols)])
        logs = [empty_series(col.grid.rows, n2, n, col.controller.n_states) for col in cols]
        rows = [0] * B
        Q, V, TF, A = (np.zeros((n, B), order="F") for _ in range(4))
        status = np.zeros(B, dtype=np.int64)
        fr = np.array([friction_code(p) for p in self.plants], dtype=np.int64)
        noises = [Noise(col.noise, col.seed, n) for col in cols]
        live = self.live
        stage = jit.entry(K.batch_held, W3, Q, V, TF, A, live, status, 0, h, fr)
        holds = [HeldTorque(np.zeros(n)) for _ in range(B)]
        slips = [HeldSlip(p) for p in self.plants]  # the plants' event location, compiled
        for k in range(steps + 1):
            t = k * h
            for b in range(B):
                col, loop = cols[b], loops[b]
                if not live[b] or k % col.grid.every:
                    continue
                assert loop is not None
                x = W3[b, K.W_X]
                try:
                    tau = tick(loop, noises[b], x[:n], x[n:n2])
                except TimescaleError as exc:
                    self._fail(b, exc)
                    continue
                r = rows[b]
                T, X, TC, TA, Z, E = logs[b]
                Z[r] = col.controller.state
                T[r], X[r], TC[r], TA[r] = t, x, loop.last_command, tau
                E[r] = col.controller.last_empty
                rows[b] = r + 1
                error = nonfinite(col.controller.scheme, t, x, tau, Z[r])
                if error is not None:
                    self._fail(b, error)
                    continue
                W3[b, K.W_TA, :n] = tau
                holds[b] = HeldTorque(tau)
            if k == steps or not live.any():
                break
            any_st = stage(W3, Q, V, TF, A, live, status, 0, h, fr)
            stuck = self._stuck(status, any_st)
            for b in stuck:
                live[b] = False
            self._aba(Q, V, TF, A)
            for j in (1, 2, 3):
                stage(W3, Q, V, TF, A, live, status, j, h, fr)
                self._aba(Q, V, TF, A)
            if stage(W3, Q, V, TF, A, live, status, 4, h, fr) & K.GUARD:
                for bb in np.flatnonzero(status & K.GUARD):
                    b = int(bb)
                    held_step(self.plants[b], W3[b], t, h, holds[b], slips[b])
            for b in stuck:
                live[b] = True
                held_step(self.plants[b], W3[b], t, h, holds[b], slips[b])
        return [tuple(a[: rows[b]] for a in logs[b]) for b in range(B)]
