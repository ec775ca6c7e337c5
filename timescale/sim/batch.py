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

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from timescale import jit
from timescale.control.base import Controller, velocity_rate_for
from timescale.control.sampled import SampledController
from timescale.exceptions import SettingsError, SimulationError, TimescaleError
from timescale.model.robot import Robot
from timescale.sim.plant import (
    HeldTorque,
    PinocchioPlant,
    advance_across,
    jumps_in,
    plan_jumps,
)
from timescale.sim.result import SimulationResult

BACKENDS = ("auto", "loop", "pool")


@dataclass
class _Column:
    """One run of the batch: its controller, settings and outcome."""

    index: int
    controller: Controller
    rate: float | None
    noise: tuple[float, float]
    seed: int
    q0: np.ndarray
    v0: np.ndarray
    dt: float = 0.0
    steps: int = 0
    every: int = 1
    result: SimulationResult | TimescaleError | None = None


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
    from timescale.sim.simulator import _check_settings, simulate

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
        r = rates[b]
        h = dt
        if r is not None and math.isfinite(r) and r > 0 and dt > 0:
            period = 1.0 / r
            h = period / max(1, math.ceil(period / dt - 1e-9))
        steps, per_sample = _check_settings(duration, h, r)
        q = np.array(ctrl.path.start if starts[b] is None else starts[b], dtype=float)
        v = np.zeros(robot.n) if speeds[b] is None else np.array(speeds[b], dtype=float)
        col = _Column(b, ctrl, r, tuple(noises[b]), int(seeds[b]), q, v, h, steps)
        col.every = per_sample if r is not None else 1
        cols.append(col)

    groups: dict[tuple[bool, float, int], list[_Column]] = {}
    for col in cols:
        fast = col.controller.fast() if jit.enabled() else None
        if fast is None or B == 1:
            col.result = _single(simulate, robot, col, duration, dt, friction, errors)
            continue
        groups.setdefault((col.rate is None, col.dt, col.steps), []).append(col)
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

    def _fail(self, b: int, exc: TimescaleError) -> None:
        self.live[b] = False
        self.cols[b].result = exc

    def run(self, continuous: bool) -> None:
        from timescale.sim.simulator import _result

        if continuous:
            series = self._continuous()
        else:
            series = self._sampled()
        for b, col in enumerate(self.cols):
            if col.result is None:
                T, X, TC, TA, Z, E = series[b]
                col.result = _result(
                    self.robot,
                    col.controller,
                    T,
                    X,
                    TC,
                    TA,
                    Z,
                    E,
                    self.h,
                    col.rate,
                    self.plants[b].name,
                )

    # ---- continuous mode ------------------------------------------------------------------------
    def _continuous(self) -> list[tuple[np.ndarray, ...]]:
        import timescale.control.kernels as K
        from timescale.sim import lean

        n, B, h, steps = self.n, self.B, self.h, self.steps
        n2 = 2 * n
        N = n2 + 2
        cols = self.cols
        fasts = []
        for col in cols:
            ctrl = col.controller
            ctrl.reset()
            ctrl.period = None
            ctrl.velocity_rate = velocity_rate_for(h, ctrl.plan.duration)  # as simulate()
            fasts.append(ctrl.fast())
        W3 = np.zeros((B, K.W_ROWS, N))
        PJ3 = np.stack([f.PJ for f in fasts])
        # (a Dahl–Nielsen law on a phase-plane plan carries its nodes after the scalars: pad)
        PS2 = np.zeros((B, max(f.PS.size for f in fasts)))
        for b, f in enumerate(fasts):
            PS2[b, : f.PS.size] = f.PS
        for b, col in enumerate(cols):
            W3[b, K.W_FB, :n] = self.plants[b].b
            W3[b, K.W_FC, :n] = self.plants[b].fc
            W3[b, K.W_X, :n] = col.q0
            W3[b, K.W_X, n:n2] = col.v0
            nz = col.controller.n_states
            W3[b, K.W_X, n2 : n2 + nz] = col.controller.initial_state()
        log3 = np.empty((B, steps + 1, 2 + N + n2))
        Q, V, TF, A = (np.zeros((n, B), order="F") for _ in range(4))
        status = np.zeros(B, dtype=np.int64)
        rngs = [np.random.default_rng(col.seed) for col in cols]
        noisy = [col.noise[0] > 0 or col.noise[1] > 0 for col in cols]
        flags = np.array(
            [
                (K.NOISY if noisy[b] else 0) | (lean.friction_code(self.plants[b]) << K.FR_SHIFT)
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
        nq = [np.zeros(n) for _ in range(B)]
        nv = [np.zeros(n) for _ in range(B)]
        laws = [col.controller.law for col in cols]
        sats = [col.controller.saturate for col in cols]
        law_only = flags | K.LAW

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
                        if noisy[b]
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

        def column_flow(b: int) -> Any:
            """Column b's input for a step the plant takes itself: its Controller.law (simulate's)."""
            nzb = cols[b].controller.n_states

            def flow(t: float, xs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
                q, v, z = xs[:n], xs[n:n2], xs[n2 : n2 + nzb]
                if noisy[b]:
                    tc, zd = laws[b](t, q + nq[b], v + nv[b], z)
                else:
                    tc, zd = laws[b](t, q, v, z)
                return sats[b](tc), zd

            return flow

        def by_plant(b: int, t: float) -> None:
            W = W3[b]
            nzb = cols[b].controller.n_states
            x0 = W[K.W_X0, : n2 + nzb].copy()
            first = (W[K.W_TA0, :n].copy(), W[K.W_ZD0, :nzb].copy())
            W[K.W_X, : n2 + nzb] = self.plants[b].advance(t, x0, h, column_flow(b), first)

        def across(b: int, t: float, inside: list[float]) -> None:
            """A step across the plan's s̈ jumps, as simulate() takes it (advance_across)."""
            W = W3[b]
            ctrl = cols[b].controller
            x0 = W[K.W_X0, : n2 + ctrl.n_states].copy()
            W[K.W_X, : n2 + ctrl.n_states] = advance_across(
                self.plants[b], ctrl, column_flow(b), t, x0, h, None, inside, ctrl.velocity_clips
            )

        # each column's plan jumps where its velocity bound may act (as in simulate())
        jumps = [plan_jumps(col.controller) for col in cols]
        rows = 0
        for k in range(steps + 1):
            t = k * h
            for b in range(B):
                if noisy[b] and live[b]:
                    sq, sv = cols[b].noise
                    nq[b] = rngs[b].normal(0.0, sq, n) if sq > 0 else nq[b]
                    nv[b] = rngs[b].normal(0.0, sv, n) if sv > 0 else nv[b]
                    W3[b, K.W_NQ, :n] = nq[b]
                    W3[b, K.W_NV, :n] = nv[b]
            any_st = stage(W3, PJ3, PS2, Q, V, TF, A, log3, live, status, t, 0, h, k, both)
            if special:
                finish_special(t, 0, k)
                any_st = int(np.bitwise_or.reduce(status))
            rows = k + 1
            if any_st & (K.NONFINITE | K.BAD_TORQUE):
                for bb in np.flatnonzero(status & (K.NONFINITE | K.BAD_TORQUE)):
                    b = int(bb)
                    what = "state" if status[b] & K.NONFINITE else "torque"
                    self._fail(
                        b,
                        SimulationError(
                            cols[b].controller.scheme, t, f"the {what} became non-finite"
                        ),
                    )
            if k == steps or not live.any():
                break
            stuck = (
                [int(bb) for bb in np.flatnonzero(status & K.STUCK) if live[bb]]
                if any_st & K.STUCK
                else []
            )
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
                across(b, t, inside)
        out: list[tuple[np.ndarray, ...]] = []
        for b, col in enumerate(cols):
            lg = log3[b, :rows]
            nzb = col.controller.n_states
            X = lg[:, 1 : 1 + n2 + nzb]
            TC = np.ascontiguousarray(lg[:, 1 + N : 1 + N + n])
            TAr = np.ascontiguousarray(lg[:, 1 + N + n : 1 + N + n2])
            col.controller.last_empty = bool(lg[-1, -1]) if rows else False
            out.append((lg[:, 0].copy(), X, TC, TAr, np.empty((rows, 0)), lg[:, -1] != 0.0))
        return out

    # ---- sampled mode ---------------------------------------------------------------------------
    def _sampled(self) -> list[tuple[np.ndarray, ...]]:
        import timescale.control.kernels as K
        from timescale.sim import lean

        n, B, h, steps = self.n, self.B, self.h, self.steps
        n2 = 2 * n
        cols = self.cols
        loops = []
        for col in cols:
            ctrl = col.controller
            ctrl.reset()
            ctrl.period = None
            ctrl.velocity_rate = velocity_rate_for(None)  # as simulate(), sampled
            loops.append(SampledController(ctrl, period=col.every * h))
            ctrl.warm_up()
        W3 = np.zeros((B, K.W_ROWS, n2))
        for b, col in enumerate(cols):
            W3[b, K.W_FB, :n] = self.plants[b].b
            W3[b, K.W_FC, :n] = self.plants[b].fc
            W3[b, K.W_X, :n] = col.q0
            W3[b, K.W_X, n:n2] = col.v0
        m = [steps // col.every + 1 for col in cols]
        T = [np.empty(m[b]) for b in range(B)]
        X = [np.empty((m[b], n2)) for b in range(B)]
        TC = [np.empty((m[b], n)) for b in range(B)]
        TA = [np.empty((m[b], n)) for b in range(B)]
        Z = [np.empty((m[b], cols[b].controller.n_states)) for b in range(B)]
        E = [np.zeros(m[b], dtype=bool) for b in range(B)]
        rows = [0] * B
        Q, V, TF, A = (np.zeros((n, B), order="F") for _ in range(4))
        status = np.zeros(B, dtype=np.int64)
        fr = np.array([lean.friction_code(p) for p in self.plants], dtype=np.int64)
        rngs = [np.random.default_rng(col.seed) for col in cols]
        live = self.live
        stage = jit.entry(K.batch_held, W3, Q, V, TF, A, live, status, 0, h, fr)
        nq = [np.zeros(n) for _ in range(B)]
        nv = [np.zeros(n) for _ in range(B)]
        nothing = np.zeros(0)
        held = [(np.zeros(n), nothing) for _ in range(B)]
        for k in range(steps + 1):
            t = k * h
            for b in range(B):
                col = cols[b]
                if not live[b] or k % col.every:
                    continue
                x = W3[b, K.W_X]
                q, v = x[:n], x[n:n2]
                sq, sv = col.noise
                try:
                    if sq > 0 or sv > 0:
                        nq[b] = rngs[b].normal(0.0, sq, n) if sq > 0 else nq[b]
                        nv[b] = rngs[b].normal(0.0, sv, n) if sv > 0 else nv[b]
                        tau = loops[b].step(q + nq[b], v + nv[b])
                    else:
                        tau = loops[b].step(q.copy(), v.copy())
                except TimescaleError as exc:
                    self._fail(b, exc)
                    continue
                r = rows[b]
                Z[b][r] = col.controller.state
                T[b][r], X[b][r], TC[b][r], TA[b][r] = t, x, loops[b].last_command, tau
                E[b][r] = col.controller.last_empty
                rows[b] = r + 1
                if not np.all(np.isfinite(x)) or not np.all(np.isfinite(Z[b][r])):
                    self._fail(
                        b, SimulationError(col.controller.scheme, t, "the state became non-finite")
                    )
                    continue
                if not np.all(np.isfinite(tau)):
                    self._fail(
                        b, SimulationError(col.controller.scheme, t, "the torque became non-finite")
                    )
                    continue
                W3[b, K.W_TA, :n] = tau
                held[b] = (tau, nothing)
            if k == steps or not live.any():
                break
            any_st = stage(W3, Q, V, TF, A, live, status, 0, h, fr)
            stuck = (
                [int(bb) for bb in np.flatnonzero(status & K.STUCK) if live[bb]]
                if any_st & K.STUCK
                else []
            )
            for b in stuck:
                live[b] = False
            self._aba(Q, V, TF, A)
            for j in (1, 2, 3):
                stage(W3, Q, V, TF, A, live, status, j, h, fr)
                self._aba(Q, V, TF, A)
            if stage(W3, Q, V, TF, A, live, status, 4, h, fr) & K.GUARD:
                for bb in np.flatnonzero(status & K.GUARD):
                    self._held_by_plant(int(bb), W3, t, held[int(bb)])
            for b in stuck:
                live[b] = True
                self._held_by_plant(b, W3, t, held[b])
        return [
            (
                T[b][: rows[b]],
                X[b][: rows[b]],
                TC[b][: rows[b]],
                TA[b][: rows[b]],
                Z[b][: rows[b]],
                E[b][: rows[b]],
            )
            for b in range(B)
        ]

    def _held_by_plant(
        self, b: int, W3: np.ndarray, t: float, held: tuple[np.ndarray, np.ndarray]
    ) -> None:
        import timescale.control.kernels as K

        x0 = W3[b, K.W_X0].copy()
        hold = HeldTorque(held[0])
        W3[b, K.W_X] = self.plants[b].advance(t, x0, self.h, hold, hold.value)
