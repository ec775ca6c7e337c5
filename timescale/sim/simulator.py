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

Continuous mode and the path's breaks: along a blended path q_d″ jumps where a line meets an
arc, so the laws' state equations jump where the reference's σ crosses one (a state event, not
a time). A step whose σ ends on the other side of a break is redone in pieces that end on the
crossing, located by halving (:class:`timescale.sim.common.PathBreaks`, in the NumPy, compiled
and batch loops alike): it took the time-scaling reference 1.3e-4 above v_max on a small arm's
via run. A step that crosses no break is left alone (a line has none).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from timescale.control.base import Controller
from timescale.exceptions import SettingsError
from timescale.model.robot import Robot
from timescale.sim.common import (
    LawFlow,
    Noise,
    PathBreaks,
    empty_series,
    nonfinite,
    ready,
    result,
    schedule,
    start_state,
    tick,
)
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
        controller: any scheme; the run drives a copy of it (:meth:`Controller.copy
            <timescale.control.base.Controller.copy>`), so the one given is left as it was.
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
    grid = schedule(duration, dt, rate)
    n = robot.n
    q, v = start_state(controller, n, q0, v0)
    controller = controller.copy()  # the run's own: the one given is left as it was
    sim_plant = make_plant(robot, plant)
    if rate is None and not sim_plant.continuous:
        raise SettingsError(
            "rate",
            None,
            f"the {sim_plant.name} plant runs sampled control only: give a rate [Hz]",
        )
    sampled = ready(controller, grid)
    z = controller.initial_state()
    noise = Noise(measurement_noise, seed, n)
    steps, h = grid.steps, grid.dt

    fast = _fast_path(sim_plant, controller)
    if fast is not None:
        from timescale.sim import lean

        runner = lean.continuous if rate is None else lean.sampled_mode
        series = runner(
            sim_plant,  # type: ignore[arg-type]
            controller,
            fast,
            sampled,
            x0=(q, v, z),
            grid=grid,
            noise=noise,
            progress=progress,
            stop=stop,
        )
        return result(robot, controller, series, h, rate, sim_plant.name)
    # the integrated state x: (q, q̇, z) in continuous mode, (q, q̇) in sampled mode (z is the
    # controller's)
    x = np.concatenate((q, v, z)) if rate is None else np.concatenate((q, v))
    m = grid.rows
    T, X, TC, TA, Z, E = empty_series(m, x.size, n, controller.n_states)
    report_every = max(1, steps // 100)
    row = 0
    tau_hold = np.zeros(n)
    tau_c = tau_hold
    n2 = 2 * n
    empty = np.zeros(0)
    advance = sim_plant.advance
    flow = LawFlow(controller, noise, n)

    first: tuple[np.ndarray, np.ndarray] | None = None
    # the plan's times where s̈ jumps (t_s, t_b, t_f): a RK4 step across one has an O(h) error
    # in the controller's state; where the reference's velocity bound acted during such a
    # step, the step is redone in pieces that end on the jump (module docstring)
    jumps = plan_jumps(controller)
    clips = controller.velocity_clips
    # a step across which σ crosses a break of the path is redone in pieces (PathBreaks)
    breaks = PathBreaks(controller, grid, n)
    s0 = breaks.sigma(0, x) if breaks.on else 0.0
    for k in range(steps + 1):
        t = k * h
        if rate is None and jumps:
            clips = controller.velocity_clips
        if k % grid.every == 0:
            if sampled is None:
                # stage 1 of the step is the logged evaluation
                if noise.on:
                    noise.draw()
                tau_c, zd = flow.command(t, x)
                tau_hold = controller.saturate(tau_c)
                z_row = None
            else:
                tau_hold = tick(sampled, noise, x[:n], x[n:])
                tau_c = sampled.last_command
                Z[row] = z_row = controller.state
                zd = empty
            first = (tau_hold, zd)
            T[row], X[row], TC[row], TA[row] = t, x, tau_c, tau_hold
            E[row] = controller.last_empty
            row += 1
            error = nonfinite(controller.scheme, t, x, tau_hold, z_row)
            if error is not None:
                raise error
            if stop is not None and stop(t, x[:n].copy(), x[n:n2].copy()):
                break
        if k == steps:
            break
        if rate is None:
            inside = jumps_in(jumps, t, h)
            if inside:
                x1 = advance_across(sim_plant, controller, flow, t, x, h, first, inside, clips)
            else:
                x1 = advance(t, x, h, flow, first)
            if breaks.on:
                s1 = breaks.sigma(k + 1, x1)
                if breaks.crossed(s0, s1):
                    x1 = breaks.advance(sim_plant, flow, t, x, h, first)
                    s1 = breaks.sigma(k + 1, x1)
                s0 = s1
            x = x1
        else:
            x = advance(t, x, h, HeldTorque(tau_hold), (tau_hold, empty))
        first = None
        if progress is not None and k % report_every == 0:
            progress(k / steps)
    if progress is not None:
        progress(1.0)
    series = (T, X, TC, TA, Z, E)
    if row < m:  # stopped early
        series = tuple(a[:row] for a in series)
    return result(robot, controller, series, h, rate, sim_plant.name)
