"""The lean loop of :func:`timescale.sim.simulator.simulate`: the same run, compiled stages.

:func:`simulate <timescale.sim.simulator.simulate>` takes this path when the controller's law
is one of the three schemes (:meth:`Controller.fast <timescale.control.base.Controller.fast>`),
Numba is on, and the plant is :class:`~timescale.sim.plant.PinocchioPlant`. Per
RK4 stage: one call of :mod:`timescale.control.kernels` and one bare ``pinocchio.aba``. A step the
compiled stages cannot take (stick–slip: a joint at rest, or a velocity reaching zero inside
the step) is taken by the plant's own :meth:`~timescale.sim.plant.PinocchioPlant.advance`
from the saved start of the step, with the controller's :meth:`law` (the same kernel) as its
input, so the run is the NumPy loop's, bit for bit (tests/test_speed.py).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pinocchio as pin

from timescale import jit
from timescale.control import kernels as F
from timescale.control.base import Controller
from timescale.control.sampled import SampledController
from timescale.exceptions import SimulationError
from timescale.sim.plant import (
    HeldTorque,
    PinocchioPlant,
    Plant,
    advance_across,
    jumps_in,
    plan_jumps,
)


def friction_code(plant: PinocchioPlant) -> int:
    """The friction code of :mod:`timescale.control.kernels` for ``plant``."""
    if plant.friction == "stick_slip" and bool(np.any(plant.fc > 0.0)):
        return F.STICK_SLIP
    return int(bool(np.any(plant.b != 0))) + 2 * int(bool(np.any(plant.fc != 0)))


def fast_path(plant: Plant, controller: Controller) -> Any:
    """The compiled law of ``controller`` if the lean loop can run it on ``plant``, else None."""
    if type(plant) is not PinocchioPlant:
        return None
    return controller.fast()


def _work(plant: PinocchioPlant, size: int) -> np.ndarray:
    W = np.zeros((F.W_ROWS, size))
    W[F.W_FB, : plant.n] = plant.b
    W[F.W_FC, : plant.n] = plant.fc
    return W


def _raise(status: int, scheme: str, t: float) -> None:
    if status & F.NONFINITE:
        raise SimulationError(scheme, t, "the state became non-finite")
    if status & F.BAD_TORQUE:
        raise SimulationError(scheme, t, "the torque became non-finite")


def continuous(
    plant: PinocchioPlant,
    controller: Controller,
    fast: Any,
    sampled: SampledController | None,
    x0: tuple[np.ndarray, np.ndarray, np.ndarray],
    steps: int,
    every: int,
    h: float,
    noise: tuple[float, float, np.random.Generator],
    progress: Callable[[float], None] | None,
    stop: Callable[[float, np.ndarray, np.ndarray], bool] | None,
) -> tuple[np.ndarray, ...]:
    """The continuous mode: (T, X, τ_cmd, τ, Z, E) as the NumPy loop logs them."""

    n = plant.n
    n2 = 2 * n
    N = n2 + controller.n_states
    W = _work(plant, N)
    W[F.W_X, :n], W[F.W_X, n:n2], W[F.W_X, n2:] = x0
    sq, sv, rng = noise
    noisy = sq > 0 or sv > 0
    log = np.empty((steps + 1, 2 + N + n2))
    model, data, aba = plant.model, plant.model.createData(), pin.aba
    scheme, PJ, PS = fast.scheme, fast.PJ, fast.PS
    a = np.zeros(n)
    stage = jit.entry(F.cont_stage, scheme, W, PJ, PS, a, log, 0.0, 0, h, 0, 0)
    x, qs, vs, tf = W[F.W_X], W[F.W_XS, :n], W[F.W_XS, n:n2], W[F.W_TF, :n]
    qm, vm = (W[F.W_QM, :n], W[F.W_VM, :n]) if noisy else (qs, vs)
    base = (F.NOISY if noisy else 0) | (friction_code(plant) << F.FR_SHIFT)
    put, constant, bang_bang = fast.put_sample, fast.constant_model, fast.bang_bang
    both, prep, bad = base | F.PREP | F.LAW, base | F.PREP, F.NONFINITE | F.BAD_TORQUE
    law, saturate = controller.law, controller.saturate
    hh = 0.5 * h
    report_every = max(1, steps // 100)
    row = 0
    nq = np.zeros(n)
    nv = np.zeros(n)
    offsets = (0.0, hh, hh, h)

    refresh = fast.refresh  # the nominal model's k, h at the stage's measurement
    law_only = base | F.LAW

    def at(t: float, j: int) -> int:
        if constant:
            put(t)
            return int(stage(scheme, W, PJ, PS, a, log, t, j, h, row, both))
        status = int(stage(scheme, W, PJ, PS, a, log, t, j, h, row, prep))
        refresh(qm, vm)
        if not bang_bang:
            put(t)
        return status | int(stage(scheme, W, PJ, PS, a, log, t, j, h, row, law_only))

    def flow(t: float, xs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The plant's input in a step it takes itself: Controller.law (simulate's flow)."""
        q, v, z = xs[:n], xs[n:n2], xs[n2:]
        tc, zd = law(t, q + nq, v + nv, z) if noisy else law(t, q, v, z)
        return saturate(tc), zd

    def by_plant(t: float) -> None:
        first = (W[F.W_TA0, :n].copy(), W[F.W_ZD0, : N - n2].copy())
        x[:] = plant.advance(t, W[F.W_X0].copy(), h, flow, first)

    # the plan's s̈ jumps, where the velocity bound may act: a step across one is the plant's
    # step with Controller.law, redone in pieces if the bound acted (as in simulate's loop)
    jumps = plan_jumps(controller)
    for k in range(steps + 1):
        t = k * h
        if noisy:
            nq = rng.normal(0.0, sq, n) if sq > 0 else nq
            nv = rng.normal(0.0, sv, n) if sv > 0 else nv
            W[F.W_NQ, :n] = nq
            W[F.W_NV, :n] = nv
        if constant and bang_bang:  # the common case, inline: one call per stage
            status = stage(scheme, W, PJ, PS, a, log, t, 0, h, row, both)
        else:
            status = at(t, 0)
        row += 1
        if status & bad:
            _raise(status, controller.scheme, t)
        if stop is not None and stop(t, x[:n].copy(), x[n:n2].copy()):
            break
        if k == steps:
            break
        inside = jumps_in(jumps, t, h)
        if inside:
            clips = controller.velocity_clips
            x[:] = advance_across(
                plant, controller, flow, t, W[F.W_X0].copy(), h, None, inside, clips
            )
        elif status & F.STUCK:
            by_plant(t)
        else:
            a = aba(model, data, qs, vs, tf)
            if constant and bang_bang:
                stage(scheme, W, PJ, PS, a, log, t + hh, 1, h, row, both)
                a = aba(model, data, qs, vs, tf)
                stage(scheme, W, PJ, PS, a, log, t + hh, 2, h, row, both)
                a = aba(model, data, qs, vs, tf)
                stage(scheme, W, PJ, PS, a, log, t + h, 3, h, row, both)
            else:
                for j in (1, 2, 3):
                    a = aba(model, data, qs, vs, tf) if j > 1 else a
                    at(t + offsets[j], j)
            a = aba(model, data, qs, vs, tf)
            if stage(scheme, W, PJ, PS, a, log, t, 4, h, row, prep) & F.GUARD:
                by_plant(t)
        if progress is not None and k % report_every == 0:
            progress(k / steps)
    if progress is not None:
        progress(1.0)
    log = log[:row]
    controller.last_empty = bool(log[-1, -1]) if row else False
    X = log[:, 1 : 1 + N]
    TC = np.ascontiguousarray(log[:, 1 + N : 1 + N + n])
    TA = np.ascontiguousarray(log[:, 1 + N + n : 1 + N + n2])
    return log[:, 0].copy(), X, TC, TA, np.empty((row, 0)), log[:, -1] != 0.0


def sampled_mode(
    plant: PinocchioPlant,
    controller: Controller,
    fast: Any,
    sampled: SampledController | None,
    x0: tuple[np.ndarray, np.ndarray, np.ndarray],
    steps: int,
    every: int,
    h: float,
    noise: tuple[float, float, np.random.Generator],
    progress: Callable[[float], None] | None,
    stop: Callable[[float, np.ndarray, np.ndarray], bool] | None,
) -> tuple[np.ndarray, ...]:
    """The sampled mode: the controller ticked through the same SampledController, the RK4
    steps under the held torque compiled."""
    assert sampled is not None
    n = plant.n
    n2 = 2 * n
    W = _work(plant, n2)
    W[F.W_X, :n], W[F.W_X, n:n2] = x0[0], x0[1]
    sq, sv, rng = noise
    noisy = sq > 0 or sv > 0
    m = steps // every + 1
    T = np.empty(m)
    X = np.empty((m, n2))
    TC = np.empty((m, n))
    TA = np.empty((m, n))
    Z = np.empty((m, controller.n_states))
    E = np.zeros(m, dtype=bool)
    model, data, aba = plant.model, plant.model.createData(), pin.aba
    fr = friction_code(plant)
    a = np.zeros(n)
    stage = jit.entry(F.held_stage, W, a, 0, h, fr)
    x, qs, vs, tf = W[F.W_X], W[F.W_XS, :n], W[F.W_XS, n:n2], W[F.W_TF, :n]
    q, v = x[:n], x[n:n2]
    held_row = W[F.W_TA, :n]
    step = sampled.step
    report_every = max(1, steps // 100)
    row = 0
    nq = np.zeros(n)
    nv = np.zeros(n)
    hold = HeldTorque(held_row.copy())
    for k in range(steps + 1):
        t = k * h
        if k % every == 0:
            if noisy:
                nq = rng.normal(0.0, sq, n) if sq > 0 else nq
                nv = rng.normal(0.0, sv, n) if sv > 0 else nv
                tau = step(q + nq, v + nv)
            else:
                tau = step(q.copy(), v.copy())
            Z[row] = controller.state
            T[row], X[row], TC[row], TA[row] = t, x, sampled.last_command, tau
            E[row] = controller.last_empty
            row += 1
            if not np.all(np.isfinite(x)) or not np.all(np.isfinite(Z[row - 1])):
                raise SimulationError(controller.scheme, t, "the state became non-finite")
            if not np.all(np.isfinite(tau)):
                raise SimulationError(controller.scheme, t, "the torque became non-finite")
            if stop is not None and stop(t, q.copy(), v.copy()):
                break
            held_row[:] = tau
            hold = HeldTorque(tau)
        if k == steps:
            break
        if stage(W, a, 0, h, fr) & F.STUCK:
            x[:] = plant.advance(t, W[F.W_X0].copy(), h, hold, hold.value)
        else:
            a = aba(model, data, qs, vs, tf)
            for j in (1, 2, 3):
                stage(W, a, j, h, fr)
                a = aba(model, data, qs, vs, tf)
            if stage(W, a, 4, h, fr) & F.GUARD:
                x[:] = plant.advance(t, W[F.W_X0].copy(), h, hold, hold.value)
        if progress is not None and k % report_every == 0:
            progress(k / steps)
    if progress is not None:
        progress(1.0)
    return T[:row], X[:row], TC[:row], TA[:row], Z[:row], E[:row]
