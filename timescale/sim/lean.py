"""The lean loop of :func:`timescale.sim.simulator.simulate`: the same run, compiled stages.

:func:`simulate <timescale.sim.simulator.simulate>` takes this path when the controller's law
is one of the three schemes (:meth:`Controller.fast <timescale.control.base.Controller.fast>`),
Numba is on, and the plant is :class:`~timescale.sim.plant.PinocchioPlant`. Per
RK4 stage: one call of :mod:`timescale.control.kernels` and one bare ``pinocchio.aba``. A step the
compiled stages cannot take (stick–slip: a joint at rest, or a velocity reaching zero inside
the step) is taken by the plant's own :meth:`~timescale.sim.plant.PinocchioPlant.advance`
from the saved start of the step, with the controller's :meth:`law` (the same kernel) as its
input, so the run is the NumPy loop's, bit for bit (tests/test_speed.py). Its event location's
trial steps in a mode where every joint slips (≈ 30 per event, bisected to
:data:`~timescale.sim.plant.EVENT_TOL`) are these compiled stages again (``slip``,
:class:`~timescale.sim.common.HeldSlip`): the same arithmetic, a quarter of the cost.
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
    status_error,
    tick,
    unpack_log,
    work,
)
from timescale.sim.plant import HeldTorque, PinocchioPlant, Plant, jumps_in, plan_jumps


def fast_path(plant: Plant, controller: Controller) -> Any:
    """The compiled law of ``controller`` if the lean loop can run it on ``plant``, else None."""
    if type(plant) is not PinocchioPlant:
        return None
    return controller.fast()


def continuous(
    plant: PinocchioPlant,
    controller: Controller,
    fast: Any,
    sampled: SampledController | None,
    x0: tuple[np.ndarray, np.ndarray, np.ndarray],
    grid: Schedule,
    noise: Noise,
    progress: Callable[[float], None] | None,
    stop: Callable[[float, np.ndarray, np.ndarray], bool] | None,
) -> tuple[np.ndarray, ...]:
    """The continuous mode: (T, X, τ_cmd, τ, Z, E) as the NumPy loop logs them."""

    n = plant.n
    n2 = 2 * n
    N = n2 + controller.n_states
    steps, h = grid.steps, grid.dt
    W = work(plant, N, *x0)
    log = np.empty((steps + 1, 2 + N + n2))
    model, data, aba = plant.model, plant.model.createData(), pin.aba
    scheme, PJ, PS = fast.scheme, fast.PJ, fast.PS
    a = np.zeros(n)
    stage = jit.entry(F.cont_stage, scheme, W, PJ, PS, a, log, 0.0, 0, h, 0, 0)
    x, qs, vs, tf = W[F.W_X], W[F.W_XS, :n], W[F.W_XS, n:n2], W[F.W_TF, :n]
    qm, vm = (W[F.W_QM, :n], W[F.W_VM, :n]) if noise.on else (qs, vs)
    base = (F.NOISY if noise.on else 0) | (friction_code(plant) << F.FR_SHIFT)
    put, constant, bang_bang = fast.put_sample, fast.constant_model, fast.bang_bang
    both, prep, bad = base | F.PREP | F.LAW, base | F.PREP, F.NONFINITE | F.BAD_TORQUE
    hh = 0.5 * h
    report_every = max(1, steps // 100)
    row = 0
    offsets = (0.0, hh, hh, h)

    refresh = fast.refresh  # the nominal model's k, h at the stage's measurement
    law_only = base | F.LAW

    def at(t: float, j: int, a: np.ndarray, h: float = h) -> int:
        """Stage j at t [s] of a step of h [s] from the ABA result ``a`` of the stage before."""
        if constant:
            put(t)
            return int(stage(scheme, W, PJ, PS, a, log, t, j, h, row, both))
        status = int(stage(scheme, W, PJ, PS, a, log, t, j, h, row, prep))
        refresh(qm, vm)
        if not bang_bang:
            put(t)
        return status | int(stage(scheme, W, PJ, PS, a, log, t, j, h, row, law_only))

    def slip(
        t0: float, x0: np.ndarray, tau0: np.ndarray, sign: np.ndarray, k1: np.ndarray
    ) -> Callable[[float], tuple[np.ndarray, bool]]:
        """The plant's trial steps from (t0, x0) in a slipping mode by these stages
        (:data:`~timescale.sim.plant.SlipTrial`; see :class:`~timescale.sim.common.HeldSlip`):
        stage 1 from the plant's k₁ and signs, the law at every later stage as ``flow``."""
        a1 = np.ascontiguousarray(k1[n:n2])
        zd1 = k1[n2:]

        def trial(hs: float) -> tuple[np.ndarray, bool]:
            x[:] = x0
            W[F.W_XS] = x0
            W[F.W_ZD, : N - n2] = zd1
            W[F.W_SG, :n] = sign
            hh = 0.5 * hs
            at(t0 + hh, 1, a1, hs)
            at(t0 + hh, 2, aba(model, data, qs, vs, tf), hs)
            at(t0 + hs, 3, aba(model, data, qs, vs, tf), hs)
            a4 = aba(model, data, qs, vs, tf)
            guard = stage(scheme, W, PJ, PS, a4, log, t0, 4, hs, row, prep) & F.GUARD
            return x.copy(), not guard

        return trial

    # the plant's input in a step it takes itself: Controller.law (simulate's flow)
    flow = LawFlow(controller, noise, n)
    # the plan's s̈ jumps, where the velocity bound may act: a step across one is the plant's
    # step with Controller.law, redone in pieces if the bound acted (as in simulate's loop)
    jumps = plan_jumps(controller)
    # a step across which σ crosses a break of the path is redone in pieces (PathBreaks)
    breaks = PathBreaks(controller, grid, n)
    s0 = breaks.sigma(0, x) if breaks.on else 0.0
    for k in range(steps + 1):
        t = k * h
        if noise.on:
            noise.draw()
            W[F.W_NQ, :n] = noise.q
            W[F.W_NV, :n] = noise.v
        if constant and bang_bang:  # the common case, inline: one call per stage
            status = stage(scheme, W, PJ, PS, a, log, t, 0, h, row, both)
        else:
            status = at(t, 0, a)
        row += 1
        error = status_error(status, controller.scheme, t) if status & bad else None
        if error is not None:
            raise error
        if stop is not None and stop(t, x[:n].copy(), x[n:n2].copy()):
            break
        if k == steps:
            break
        inside = jumps_in(jumps, t, h)
        if inside:
            plant_step(plant, controller, W, flow, t, h, inside)
        elif status & F.STUCK:
            plant_step(plant, controller, W, flow, t, h, slip=slip)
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
                    at(t + offsets[j], j, a)
            a = aba(model, data, qs, vs, tf)
            if stage(scheme, W, PJ, PS, a, log, t, 4, h, row, prep) & F.GUARD:
                plant_step(plant, controller, W, flow, t, h, slip=slip)
        if breaks.on:
            s0 = break_step(breaks, plant, controller, W, flow, t, h, k, s0)
        if progress is not None and k % report_every == 0:
            progress(k / steps)
    if progress is not None:
        progress(1.0)
    return unpack_log(log[:row], n, controller.n_states, N, controller)


def sampled_mode(
    plant: PinocchioPlant,
    controller: Controller,
    fast: Any,
    sampled: SampledController | None,
    x0: tuple[np.ndarray, np.ndarray, np.ndarray],
    grid: Schedule,
    noise: Noise,
    progress: Callable[[float], None] | None,
    stop: Callable[[float, np.ndarray, np.ndarray], bool] | None,
) -> tuple[np.ndarray, ...]:
    """The sampled mode: the controller ticked through the same SampledController, the RK4
    steps under the held torque compiled."""
    assert sampled is not None
    n = plant.n
    n2 = 2 * n
    steps, every, h = grid.steps, grid.every, grid.dt
    W = work(plant, n2, x0[0], x0[1])
    m = grid.rows
    T, X, TC, TA, Z, E = empty_series(m, n2, n, controller.n_states)
    model, data, aba = plant.model, plant.model.createData(), pin.aba
    fr = friction_code(plant)
    a = np.zeros(n)
    stage = jit.entry(F.held_stage, W, a, 0, h, fr)
    x, qs, vs, tf = W[F.W_X], W[F.W_XS, :n], W[F.W_XS, n:n2], W[F.W_TF, :n]
    q, v = x[:n], x[n:n2]
    held_row = W[F.W_TA, :n]
    report_every = max(1, steps // 100)
    row = 0
    hold = HeldTorque(held_row.copy())
    slip = HeldSlip(plant)  # the plant's event location by compiled trial steps
    for k in range(steps + 1):
        t = k * h
        if k % every == 0:
            tau = tick(sampled, noise, q, v)
            Z[row] = controller.state
            T[row], X[row], TC[row], TA[row] = t, x, sampled.last_command, tau
            E[row] = controller.last_empty
            row += 1
            error = nonfinite(controller.scheme, t, x, tau, Z[row - 1])
            if error is not None:
                raise error
            if stop is not None and stop(t, q.copy(), v.copy()):
                break
            held_row[:] = tau
            hold = HeldTorque(tau)
        if k == steps:
            break
        if stage(W, a, 0, h, fr) & F.STUCK:
            held_step(plant, W, t, h, hold, slip)
        else:
            a = aba(model, data, qs, vs, tf)
            for j in (1, 2, 3):
                stage(W, a, j, h, fr)
                a = aba(model, data, qs, vs, tf)
            if stage(W, a, 4, h, fr) & F.GUARD:
                held_step(plant, W, t, h, hold, slip)
        if progress is not None and k % report_every == 0:
            progress(k / steps)
    if progress is not None:
        progress(1.0)
    return T[:row], X[:row], TC[:row], TA[:row], Z[:row], E[:row]
