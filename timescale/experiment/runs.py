"""The run: :func:`run` → :class:`Report`, :func:`run_batch`, the exact-model optimum along the
task's path (:func:`task_optimum`) and a run with new goals (and via points) mid-motion
(:class:`Retarget`) or an operator's speed factor (:class:`SpeedFactor`, :class:`FactorPlan`):
:func:`run_retargeted`.
"""

from __future__ import annotations

import bisect
import copy
import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import partial
from typing import TYPE_CHECKING, Any

import numpy as np

from timescale.control import Controller, Gains

if TYPE_CHECKING:
    from timescale.plan.optimum import Optimum
from timescale.exceptions import (
    InfeasibleError,
    SettingsError,
    TimescaleError,
)
from timescale.experiment.defaults import at_rest_stop, default_duration
from timescale.experiment.path import task_path
from timescale.experiment.preparation import Replanner, Setup, Task, moved_task, setup
from timescale.experiment.summary import make_summary, verdict
from timescale.experiment.task import start_speed, start_velocity, task_limits
from timescale.plan.base import Plan
from timescale.plan.line_plan import NominalPlan
from timescale.plan.optimum import optimum_at_band
from timescale.plan.path import JointPath, LinePath
from timescale.sim.result import SimulationResult
from timescale.sim.simulator import simulate


@dataclass(frozen=True, eq=False)
class Report:
    """What :func:`run` returns: the plan the controllers followed, the series per scheme and
    the JSON summary."""

    task: Task
    #: the plan the schemes followed: the nominal plan, or the exact-model optimum under
    #: ``plan="optimum"`` (Dahl–Nielsen's velocity profile (42) too)
    plan: Plan
    nominal_inertia: np.ndarray
    gains: Gains
    results: dict[str, SimulationResult] = field(default_factory=dict)
    summary: dict[str, Any] = field(default_factory=dict)
    #: the plan each scheme followed
    plans: dict[str, Plan] = field(default_factory=dict)
    #: the nominal plan (m̂'s time optimum, the summary's ``plan``): ``plan`` itself unless
    #: ``plan="optimum"``
    nominal_plan: NominalPlan = field(kw_only=True)
    #: per scheme, the plans it followed in turn as (from [s] on the run's clock, plan): a
    #: run with retargets (:func:`run_retargeted`); empty: ``plans`` throughout
    segments: dict[str, list[tuple[float, Plan]]] = field(default_factory=dict, kw_only=True)
    #: per scheme, the external speed factor f at each logged sample, shape (m,) (a run with
    #: speed factors, :func:`run_retargeted`); empty: f = 1 throughout
    speed_factor: dict[str, np.ndarray] = field(default_factory=dict, kw_only=True)


def report(task: Task, prepared: Setup, results: dict[str, SimulationResult]) -> Report:
    """The :class:`Report` of ``task`` from its simulations: the velocity ratios against the
    task's own limits, the summary with its notes and verdicts."""
    vmax = prepared.velocity_max
    results = {k: dataclasses.replace(r, velocity_max=vmax) for k, r in results.items()}
    plan, m_hat, gains = prepared.plan, prepared.m_hat, prepared.gains
    summary = make_summary(task, plan, m_hat, gains, results, prepared.dt)
    if prepared.notes:
        summary["notes"] = list(prepared.notes)
    summary["plant_settings"] = prepared.plant_settings
    summary["plan_followed_t_final"] = float(prepared.followed.duration)
    for scheme, block in summary["schemes"].items():
        block["verdict"] = verdict(task, gains, results[scheme], prepared.duration)
    plans = {scheme: c.plan for scheme, c in prepared.controllers.items()}
    return Report(task, prepared.followed, m_hat, gains, results, summary, plans, nominal_plan=plan)


def run(
    task: Task,
    progress: Callable[[str, float], None] | None = None,
) -> Report:
    """Plan, simulate every scheme of ``task`` on the true arm, and summarise.

    ``progress(scheme, fraction)`` is called during each simulation.
    """
    prepared = setup(task)
    results: dict[str, SimulationResult] = {}
    for scheme, ctrl in prepared.controllers.items():
        cb = None if progress is None else (lambda f, s=scheme: progress(s, f))
        stop = (
            at_rest_stop(prepared.plan.path.goal, task.goal_tol, ctrl.plan.duration)
            if task.stop_at_rest
            else None
        )
        results[scheme] = simulate(
            task.robot,
            ctrl,
            prepared.duration,
            dt=prepared.dt,
            rate=task.rate,
            v0=start_velocity(task),
            measurement_noise=task.measurement_noise,
            seed=task.seed,
            progress=cb,
            stop=stop,
            plant=task.plant,
        )
    return report(task, prepared, results)


@dataclass(frozen=True, eq=False)
class Retarget:
    """A new goal mid-run (``timescale run --retarget T:GOAL`` or ``T:Q1;…;GOAL``): from
    ``time`` [s] on the run's clock, the goal is ``goal`` [rad or m], shape (n,), reached
    through the via points ``via`` (each shape (n,); none: the lead-in into the goal)."""

    time: float
    goal: np.ndarray
    via: tuple[np.ndarray, ...] = ()


def check_retargets(
    task: Task, retargets: Sequence[Retarget], what: str = "retarget"
) -> tuple[Retarget, ...]:
    """``retargets`` checked against ``task`` before anything is simulated, as a tuple (the
    messages name ``what`` and the retarget's number, 1 the first).

    Raises:
        SettingsError: a time that is not finite, ≤ 0, or not before the task's ``duration``
            (when given); times not in increasing order (refused, not sorted: a list typed out
            of order is more likely a typo than a wish); a task whose ``stop_at_rest`` would
            end the run before a retarget; via points with a ``max_deviation`` given per corner
            (the first path's corners, not the retarget's).
        ConfigurationError: a goal or via point of the wrong length, not finite or outside the
            joint limits (naming the retarget, the point, the joint and the value).
    """
    out: list[Retarget] = []
    last = 0.0
    for k, item in enumerate(retargets, start=1):
        t = item.time
        _check_event_time(task, t, last, f"{what} {k} time", "retargets", positive=True)
        via = tuple(
            task.robot.check_configuration(q, f"{what} {k} via point {j}")
            for j, q in enumerate(item.via, start=1)
        )
        goal = task.robot.check_configuration(item.goal, f"{what} {k} goal")
        if via and np.ndim(task.max_deviation) > 0:
            raise SettingsError(
                "max_deviation",
                np.asarray(task.max_deviation).tolist(),
                f"one value per corner of the first path does not fit {what} {k}'s corners: "
                "give one value for every corner",
            )
        out.append(Retarget(float(t), goal, via))
        last = t
    if out and task.stop_at_rest:
        raise SettingsError(
            "stop_at_rest", True, "a run with retargets runs to its end (it may rest before one)"
        )
    return tuple(out)


def retarget_task(
    task: Task,
    q_d: np.ndarray,
    v_d: np.ndarray,
    goal: np.ndarray,
    via: Sequence[np.ndarray] = (),
) -> Task:
    """The task of a retarget: from the reference's state (q_d [rad], q̇_d [rad/s], shape (n,))
    through ``via`` to ``goal``, the rest of ``task`` as given: a moving start (the lead-in
    along q̇_d blended into the via points and the goal with the task's ``max_deviation``,
    :func:`moving_start`; at rest where q̇_d = 0, then along the task's ``path`` kind through
    the via points), the duration left to the default (the run decides how long it goes on).
    Without via points the path is the lead-in into the goal (the line from rest).
    :meth:`LoopController.retarget <timescale.control.loop.LoopController.retarget>` builds the
    same start from its reference.

    The start is :func:`~timescale.experiment.preparation.moved_task`'s, the loop's own rule
    (a reference that rides a velocity limit to rounding taken into it)."""
    moved = moved_task(task, q_d, v_d, goal, via)
    return dataclasses.replace(moved, path=moved.path if via else None, duration=None)


@dataclass(frozen=True, eq=False)
class SpeedFactor:
    """An operator's speed factor mid-run (``timescale run --speed-factor T:F``): from ``time``
    [s] on the run's clock the set point f* is ``factor`` ∈ [0, 1] (0 pauses along the path,
    1 the plan's own speed); f follows it at the rate limit of :class:`FactorPlan`."""

    time: float
    factor: float


def _check_event_time(
    task: Task, t: object, last: float, name: str, events: str, positive: bool
) -> None:
    """The time [s] of a mid-run event (a retarget, a speed factor) checked before anything is
    planned: finite, > 0 (``positive``) or ≥ 0, within the task's duration and after the last
    event's time ``last``; one line naming ``name`` (SettingsError) otherwise."""
    if not (isinstance(t, int | float) and math.isfinite(t) and (t > 0 if positive else t >= 0)):
        need = "a positive, finite time [s]" if positive else "a finite time ≥ 0 [s]"
        raise SettingsError(name, t, f"must be {need}")
    if task.duration is not None and t >= task.duration:
        raise SettingsError(name, t, f"not within the run's duration {task.duration:g} s")
    if t <= last:
        raise SettingsError(name, t, f"{events} must come in increasing time (after {last:g} s)")


def check_speed_factors(
    task: Task,
    factors: Sequence[SpeedFactor],
    retargets: Sequence[Retarget] = (),
    what: str = "speed factor",
) -> tuple[SpeedFactor, ...]:
    """``factors`` checked against ``task`` (and its ``retargets``) before anything is planned
    or simulated, as a tuple (the messages name ``what`` and the change's number, 1 the first).

    Raises:
        SettingsError: a time that is not finite, < 0, or not before the task's ``duration``
            (when given); times not in strictly increasing order; a factor outside [0, 1] or not
            finite; a last factor of 0 (the run would end paused mid-motion and never arrive:
            resume with a later T:F, F > 0); a scheme that does not run on the plan's clock
            (Dahl–Nielsen follows its own velocity profile (42), as
            :meth:`LoopController.set_speed_factor
            <timescale.control.loop.LoopController.set_speed_factor>` refuses it); a retarget
            while the set point is not 1 (the loop refuses a retarget while a factor acts);
            ``stop_at_rest`` (the arm may rest during a pause).
    """
    out: list[SpeedFactor] = []
    last = -math.inf
    for k, item in enumerate(factors, start=1):
        t, f = item.time, item.factor
        _check_event_time(task, t, last, f"{what} {k} time", "changes", positive=False)
        if not (isinstance(f, int | float) and 0.0 <= f <= 1.0):  # NaN fails too
            raise SettingsError(
                f"{what} {k} factor", f, "must be in [0, 1] (0 pauses along the path, 1: the plan)"
            )
        out.append(SpeedFactor(float(t), float(f)))
        last = t
    if not out:
        return ()
    if out[-1].factor == 0.0:
        raise SettingsError(
            f"{what} {len(out)} factor",
            0.0,
            "the run would end paused and never arrive: resume with a later T:F, F > 0",
        )
    schemes = [s for s in task.schemes if s == "dahl_nielsen"]
    if schemes:
        raise SettingsError(
            "scheme",
            "dahl_nielsen",
            f"a {what} warps the plan's clock, and Dahl–Nielsen follows its own velocity profile "
            "(42): choose time_scaling and/or tracking",
        )
    for j, r in enumerate(retargets, start=1):
        before = [c for c in out if c.time < r.time]
        if before and before[-1].factor != 1.0:
            raise SettingsError(
                f"retarget {j} time",
                r.time,
                f"the {what} is {before[-1].factor:g} then: a retarget needs it back at 1 "
                f"before (as LoopController.retarget)",
            )
    if task.stop_at_rest:
        raise SettingsError("stop_at_rest", True, f"a run with a {what} may rest during a pause")
    return tuple(out)


def _first_time(pred: Callable[[float], bool], lo: float, hi: float) -> float:
    """The least t in [lo, hi] [s] where the monotone ``pred`` holds (``pred(hi)`` must), to
    the float: bisection (the clock's own evaluations, no inverse written out)."""
    if pred(lo):
        return lo
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if mid <= lo or mid >= hi:
            break
        if pred(mid):
            hi = mid
        else:
            lo = mid
    return hi


class FactorPlan:
    """``plan`` on the clock τ̇ = f of an operator's speed factor whose set point changes at
    the times of ``changes`` = ((t_k [s], f*_k), …), in increasing t_k: the plan sampled at
    τ(t) and composed with f, ḟ (ros2_controllers #1906's s₂(t) = s₁(τ), v₂ = v₁ τ̇,
    a₂ = a₁ τ̇² + v₁ τ̈), f moving toward each set point at the rate limit ``rate`` r [1/s].

    The loop's own pieces, one per interval between changes: each is a
    :class:`~timescale.control.loop.WarpedPlan` (:func:`~timescale.control.kernels.plan_clock`,
    :func:`~timescale.control.kernels.warp_sample`) on the slots
    :meth:`LoopController.set_speed_factor
    <timescale.control.loop.LoopController.set_speed_factor>` packs at the update that sees a
    new set point: the ramp from (τ, f) where the previous piece had them at t_k. Before the
    first change f = 1 and τ = t, so the pieces are the plan itself there.

    A :class:`~timescale.plan.base.Plan`: ``duration`` [s] is the time at which τ reaches the
    plan's t_f (the plan's end on the wall clock, found by bisection on the clock: finite
    because the last set point is > 0, :func:`check_speed_factors`), ``breakpoints`` the
    plan's own mapped onto the wall clock, the changes and the ramps' ends (where s̈ jumps:
    the simulator's continuous mode redoes a step across one where the velocity bound acted).
    """

    def __init__(self, plan: Plan, changes: Sequence[tuple[float, float]], rate: float) -> None:
        import timescale.control.kernels as K
        from timescale.control.loop import WarpedPlan, pack_ramp

        if not (math.isfinite(rate) and rate > 0):
            raise SettingsError("speed_factor_rate", rate, "must be positive and finite [1/s]")
        self.plan = plan
        self.rate = float(rate)
        self.changes = tuple((float(t), float(f)) for t, f in changes)
        #: the times where each piece begins [s] (the first, −inf: the plan's own clock)
        self.starts = [-math.inf] + [t for t, _ in self.changes]
        PS = np.zeros(K.S_SIZE)
        PS[K.S_WF] = PS[K.S_WFT] = 1.0  # f = f* = 1 from t_w = 0, τ_w = 0: τ = t
        PS[K.S_WRATE] = self.rate
        self._slots = [PS]
        for t, f in self.changes:
            tau, f_now, _ = K.plan_clock(PS, t)
            PS = PS.copy()
            pack_ramp(PS, t, tau, f_now, f, self.rate)
            self._slots.append(PS)
        self._clock = K.plan_clock
        self._pieces = [WarpedPlan(plan, P) for P in self._slots]
        t_f = float(plan.duration)
        self.duration = self._wall(t_f) if t_f > 0 else 0.0
        ends = [self.reached(k) for k in range(len(self.changes))]
        own = [self._wall(b) for b in getattr(plan, "breakpoints", ()) if 0 < b < t_f]
        starts = [t for t, _ in self.changes]
        self.breakpoints = tuple(
            sorted({b for b in [*own, *starts, *ends, self.duration] if b and b > 0})
        )

    @property
    def path(self) -> JointPath:
        return self.plan.path

    def _piece(self, t: float) -> int:
        """The piece that holds t [s]: at a change's instant itself the one before, whose f
        and τ are the new one's there (a plan's convention at its jumps: the left side at the
        instant, so a RK4 step that ends on it sees the ramp start in the next step only)."""
        return bisect.bisect_left(self.starts, t) - 1

    def clock(self, t: float) -> tuple[float, float, float]:
        """(τ [s], f, ḟ [1/s]) at t [s]."""
        k = self._piece(t)
        tau, f, fd = self._clock(self._slots[k], float(t))
        return float(tau), float(f), float(fd)

    def factor_at(self, t: np.ndarray) -> np.ndarray:
        """f at the times t [s], shape of t."""
        arr = np.asarray(t, dtype=float)
        return np.array([self.clock(x)[1] for x in arr.ravel()]).reshape(arr.shape)

    def reached(self, k: int) -> float | None:
        """When f reached the set point of change k [s] (0 the first), None where change k + 1
        came first."""
        t, f = self.changes[k]
        end = self.changes[k + 1][0] if k + 1 < len(self.changes) else math.inf
        hi = t + 1.0 / self.rate  # f moves by at most 1 at the rate r
        if hi >= end:
            hi = end
            if self.clock(math.nextafter(end, -math.inf))[1] != f:
                return None
        return _first_time(lambda x: self.clock(x)[1] == f, t, hi)

    def _wall(self, tau: float) -> float:
        """The first time t [s] at which the clock reaches τ ≥ ``tau`` [s] (inf: never)."""
        hi = max(tau, 1.0)
        for _ in range(200):
            if self.clock(hi)[0] >= tau:
                break
            hi *= 2.0
        else:
            return math.inf
        return _first_time(lambda x: self.clock(x)[0] >= tau, 0.0, hi)

    def sample(self, t: float) -> tuple[float, float, float]:
        """(s, ṡ, s̈) at time t [s] on the wall clock [1, 1/s, 1/s^2]."""
        return self._pieces[self._piece(t)].sample(t)

    def at_time(self, t: object) -> tuple[Any, Any, Any]:
        """(s, ṡ, s̈) at the time(s) t [s]: floats for a float, arrays of t's shape else."""
        from timescale.control.loop import sample_at_times

        return sample_at_times(self.sample, t)


def on_factor_clock(controller: Controller, plan: FactorPlan) -> Controller:
    """``controller`` following ``plan`` (its own plan on a speed factor's clock): the same
    class, gains, nominal model, limits and arm bound, the arrival parts' t_f (damping after
    t_f, integral action, the braking law's switch) moved to ``plan.duration``, when the clock
    reaches the plan's t_f, so that the parts compare t ≥ t_f on the wall clock as τ ≥ t_f on
    the plan's (what :meth:`LoopController.update <timescale.control.loop.LoopController.update>`
    does with ``kernels.clock_update`` at each update, here once: τ(t) is known ahead)."""
    parts = []
    for part in controller.parts:
        if hasattr(part, "t_final"):
            part = copy.copy(part)
            part.t_final = plan.duration
        parts.append(part)
    return type(controller)(
        plan,
        controller.gains,
        controller.model,
        controller.limits,
        parts=tuple(parts),
        arm_bound=controller.arm_bound,
    )


def task_optimum(task: Task, path: JointPath | None = None) -> Optimum:
    """The exact-model time optimum along ``path`` (default the task's own,
    :func:`task_path`) under the task's own limits (not the plan's derived ones), from the
    task's start speed ṡ(0) = |q̇₀|: :func:`~timescale.plan.optimum.time_optimal_line` on the
    line from rest, :func:`~timescale.plan.optimum.time_optimal_path` along any other path or
    from a moving start. The yardstick of the summary's ``optimum``, of a retarget's and of the
    arm matrix's rows.

    Raises:
        InfeasibleError: there is none (naming the joint).
    """
    from timescale.plan.optimum import time_optimal_line, time_optimal_path

    path = task_path(task) if path is None else path
    limits = task_limits(task)
    speed = start_speed(task)
    if isinstance(path, LinePath) and speed == 0.0:
        return time_optimal_line(task.robot, path.start, path.goal, limits=limits)
    return time_optimal_path(task.robot, path, limits=limits, start_speed=speed)


def retarget_optimum(task: Task, path: JointPath) -> Optimum | None:
    """The exact-model time optimum along a retarget's ``path`` from ``task`` =
    :func:`retarget_task` (:func:`task_optimum`: from the reference's path speed
    ṡ(0) = |q̇_d|); None where there is none (an InfeasibleError, or a start too fast for the
    arm's own rows to stop on the path: the plan's lead-in is sized for the plan's, and for
    these where it can be, :func:`exact_deceleration`)."""
    try:
        return task_optimum(task, path)
    except InfeasibleError:
        return None
    except SettingsError as exc:  # the arm's own rows cannot stop from there on the path
        if exc.name == "start_speed":
            return None
        raise


def _segment_progress(
    progress: Callable[[str, float], None], scheme: str, k: int, segments: int, f: float
) -> None:
    """A segment's share ``f`` of its simulation as the share of the whole run (segment k of
    ``segments``)."""
    progress(scheme, (k + f) / segments)


def _on_grid(t: float, dt: float, rate: float | None) -> float:
    """The first logged sample at or after t [s] of a run with step ``dt`` [s] at ``rate``
    [Hz] (0 for t ≤ 0): the end of a simulation of length t, as :func:`simulate` rounds it."""
    if t <= 0:
        return 0.0
    from timescale.sim.common import schedule

    grid = schedule(max(t, dt), dt, rate)
    return grid.steps * grid.dt


def run_retargeted(
    task: Task,
    retargets: Sequence[Retarget],
    progress: Callable[[str, float], None] | None = None,
    factors: Sequence[SpeedFactor] = (),
) -> Report:
    """:func:`run` with the goal changed mid-motion and/or an operator's speed factor: at each
    retarget's time the controller re-plans from its reference's state, as
    :meth:`LoopController.retarget <timescale.control.loop.LoopController.retarget>` does, and
    the arm goes on to the new goal (through the retarget's via points); at each speed factor's
    time its set point changes, as after :meth:`LoopController.set_speed_factor
    <timescale.control.loop.LoopController.set_speed_factor>`.

    Simulated in segments, each scheme on its own: the plant runs with the first plan's
    controller up to the first retarget (on the run's grid: the first sample at or after its
    time), then, from the same arm state (q, q̇), with the controller of the plan from the
    reference's (q_d, q̇_d) at that sample (:func:`retarget_task`), made by the loop's own
    :class:`Replanner`: the path, plan and arm bound of the new goal, on
    :data:`RETARGET_GRID`, with the first plan's gains, model, limits and step kept (a loop's
    stiffness and period do not change at a retarget), and so on: what the robot's loop would
    do with :meth:`LoopController.retarget`, simulated. The same simulator
    as :func:`run` (continuous or sampled, either plant), so every scheme and mode takes it.
    The segments are joined into one series per scheme (:func:`timescale.sim.retarget.join`),
    which the summary and the verdict judge against the last goal. The run lasts to the last
    retarget plus :func:`default_duration` of its plan (the rule of a run without retargets)
    and the time the speed factor held the plan back, or to the task's ``duration`` when
    given.

    **Speed factors** change no segment: the segment's controller follows its plan on the
    factor's clock (:class:`FactorPlan`, the loop's pieces, each change on the run's grid:
    the first sample at or after its time), built once with the same gains, model, limits,
    bound and parts (:func:`on_factor_clock`), so the law sees the warped sample at every
    evaluation, continuous or sampled, as the loop's does at every update. The rate limit is
    the loop's default, :func:`~timescale.control.loop.stop_rate` of the first plan (the loop
    keeps it across retargets too). Tracking and time scaling take it; Dahl–Nielsen is refused
    (:func:`check_speed_factors`). Each scheme's block gets ``speed_factor``: ``rate`` r
    [1/s], ``plan_end`` (when the last plan's clock reached its t_f [s], on the run's clock)
    and per change ``time`` (the sample it took effect at), ``requested_time``, ``factor``,
    ``from`` (f there) and ``reached`` (when f reached it [s]; None: the next change came
    first); the report's ``speed_factor`` holds f at every logged sample.

    Each scheme's summary block gets ``retargets`` (with retargets): per retarget its ``time``
    [s] (the sample it took effect at), ``requested_time`` [s], ``goal``, with via points
    ``via`` and ``path`` (the kind of the retarget's path), the new plan's ``t_final`` [s],
    ``jump`` (the reference's largest position [rad] and velocity [rad/s] jump there, read from
    the series: :func:`timescale.sim.retarget.jumps`), ``time_to_goal`` (from the retarget to
    the new goal's ``goal_tol`` band for good, within its segment; None: not there by the next
    retarget or the end), ``optimum`` (:func:`retarget_optimum`: the exact optimum from the
    reference's state along the new path: its t_f [s]), ``time_to_goal_over_optimum``,
    ``optimum_at_band`` (when that optimum enters the same band for good [s],
    :func:`~timescale.plan.optimum.optimum_at_band`: nothing reaches the band sooner, so
    ``time_to_goal`` ≥ it, whereas ``time_to_goal`` < ``optimum`` can be, by the band's share of
    the way) and ``time_to_goal_over_optimum_at_band``. The optimum is
    taken from the reference's state, not the arm's: it is the state the new plan starts from
    (the arm is a tracking error away, and a minimum time from its own state would be along
    another path), so the ratio measures the plan and its following, as the run's
    ``time_to_goal_ratio`` does from the start. ``max_path_deviation`` is the largest over the
    segments, each against the path it followed, and ``waypoint_times`` the first segment's.

    Raises what :func:`run`, :func:`check_retargets` and :func:`check_speed_factors` raise,
    and (before any simulation) a SettingsError for a speed factor set after the first plan's
    end on its clock (it would change nothing) or a retarget before f is back at 1.
    """
    from timescale.control.loop import stop_rate
    from timescale.sim.retarget import join, jumps

    checked = check_retargets(task, retargets)
    changes = check_speed_factors(task, factors, checked)
    first = setup(dataclasses.replace(task, duration=None))  # the segments set their lengths
    grid = partial(_on_grid, dt=first.dt, rate=task.rate)
    bounds = [r.time for r in checked] + [math.inf]  # a change belongs to the segment it is in
    owned = [
        [c for c in changes if (bounds[k - 1] if k else -math.inf) <= c.time < bounds[k]]
        for k in range(len(bounds))
    ]
    rates = {s: stop_rate(c.plan) for s, c in first.controllers.items()} if changes else {}
    for scheme, ctrl in first.controllers.items():  # the checks that need the plan, up front
        if not changes:
            break
        whole_run = FactorPlan(
            ctrl.plan, [(grid(c.time), c.factor) for c in changes], rates[scheme]
        )
        for j, r in enumerate(checked, start=1):
            at = grid(r.time)
            if whole_run.clock(at)[1] != 1.0:
                raise SettingsError(
                    f"retarget {j} time",
                    r.time,
                    f"the speed factor is {whole_run.clock(at)[1]:.3g} then, on its way back to "
                    "1: a retarget needs it at 1 (as LoopController.retarget); resume earlier",
                )
        ends = FactorPlan(ctrl.plan, [(grid(c.time), c.factor) for c in owned[0]], rates[scheme])
        for k, c in enumerate(owned[0], start=1):
            if grid(c.time) >= ends.duration:
                raise SettingsError(
                    f"speed factor {k} time",
                    c.time,
                    f"the plan has ended by then (at {ends.duration:.4g} s on its clock): it "
                    "would change nothing",
                )
        break  # tracking and time scaling follow the same plan
    results: dict[str, SimulationResult] = {}
    extra: dict[str, dict[str, Any]] = {}
    segments: dict[str, list[tuple[float, Plan]]] = {}
    factor_series: dict[str, np.ndarray] = {}
    K = len(checked) + 1
    for scheme, ctrl in first.controllers.items():
        one = dataclasses.replace(task, schemes=(scheme,))
        replan = Replanner(one, first.arm, ctrl)
        offset = 0.0
        q0, v0 = None, start_velocity(task)
        parts: list[tuple[float, SimulationResult]] = []
        paths = [ctrl.path]
        moves: list[tuple[Task, Controller]] = []
        followed: list[tuple[float, Plan]] = []
        f_parts: list[np.ndarray] = []
        records: list[dict[str, Any]] = []
        for k in range(K):
            running, warped = ctrl, None
            if owned[k]:  # the segment's plan on the speed factor's clock, from its start
                local = [(grid(c.time) - offset, c.factor) for c in owned[k]]
                warped = FactorPlan(ctrl.plan, local, rates[scheme])
                running = on_factor_clock(ctrl, warped)
            if k < len(checked):
                length = checked[k].time - offset
            elif task.duration is not None:
                length = task.duration - offset
            else:  # setup's rule, lengthened by the time the factor held the plan back
                base = first.duration if k == 0 else default_duration(ctrl.plan)
                length = base + (0.0 if warped is None else warped.duration - ctrl.plan.duration)
            cb = None if progress is None else partial(_segment_progress, progress, scheme, k, K)
            res = simulate(
                task.robot,
                running,
                max(length, first.dt),
                dt=first.dt,
                rate=task.rate,
                q0=q0,
                v0=v0,
                measurement_noise=task.measurement_noise,
                seed=task.seed + k,
                progress=cb,
                plant=task.plant,
            )
            parts.append((offset, res))
            followed.append((offset, running.plan))
            if warped is None:
                f_parts.append(np.ones(res.t.size))
            else:
                f_parts.append(warped.factor_at(res.t))
                for j, c in enumerate(owned[k]):
                    t_local = local[j][0]
                    reached = warped.reached(j)
                    records.append(
                        {
                            "time": offset + t_local,
                            "requested_time": c.time,
                            "factor": c.factor,
                            "from": warped.clock(t_local)[1],
                            "reached": None if reached is None else offset + reached,
                        }
                    )
            if k == len(checked):
                break
            offset += float(res.t[-1])  # the retarget's sample, on the run's clock
            q0, v0 = res.q[-1], res.v[-1]
            moved = retarget_task(
                one, res.q_ref[-1], res.v_ref[-1], checked[k].goal, checked[k].via
            )
            ctrl = replan(moved.start, moved.start_velocity, moved.goal, moved.via)
            paths.append(ctrl.path)
            moves.append((moved, ctrl))
        whole = join(parts)
        results[scheme] = whole
        segments[scheme] = followed
        retargeted = []
        for k, (moved, moved_ctrl) in enumerate(moves):
            at, seg = parts[k + 1]
            dq, dv = jumps(whole, at)
            ttg = seg.time_to_goal(task.goal_tol)  # on the segment's clock: from the retarget
            exact = retarget_optimum(moved, paths[k + 1])
            opt = None if exact is None else float(exact.duration)
            band = None if exact is None else optimum_at_band(exact, task.goal_tol)
            record: dict[str, Any] = {
                "time": at,
                "requested_time": checked[k].time,
                "goal": checked[k].goal.tolist(),
            }
            if checked[k].via:  # (a retarget without via points keeps the keys it had)
                record["via"] = [q.tolist() for q in checked[k].via]
                record["path"] = paths[k + 1].kind
            record.update(
                {
                    "t_final": float(moved_ctrl.plan.duration),
                    "jump": {"position": dq, "velocity": dv},
                    "time_to_goal": ttg,
                    "optimum": opt,
                    "time_to_goal_over_optimum": None if ttg is None or not opt else ttg / opt,
                    "optimum_at_band": band,
                    "time_to_goal_over_optimum_at_band": (
                        None if ttg is None or not band else ttg / band
                    ),
                }
            )
            retargeted.append(record)
        extra[scheme] = {
            "retargets": retargeted,
            "max_path_deviation": max(
                r.max_path_deviation(path) for (_, r), path in zip(parts, paths, strict=True)
            ),
            "waypoint_times": parts[0][1].waypoint_times(paths[0]),
        }
        if changes:
            factor_series[scheme] = np.concatenate(f_parts)
            extra[scheme]["speed_factor"] = {
                "rate": rates[scheme],
                "plan_end": float(whole.t_final),
                "changes": records,
            }
    longest = float(max(r.t[-1] for r in results.values()))
    done = report(task, dataclasses.replace(first, duration=longest), results)
    for scheme, block in done.summary["schemes"].items():
        mine = extra[scheme]
        if checked:
            block["retargets"] = mine["retargets"]
        if "speed_factor" in mine:
            block["speed_factor"] = mine["speed_factor"]
        if "max_path_deviation" in block:
            block["max_path_deviation"] = mine["max_path_deviation"]
            block["waypoint_times"] = mine["waypoint_times"]
        block["verdict"] = verdict(task, first.gains, results[scheme], longest)
    return dataclasses.replace(done, segments=segments, speed_factor=factor_series)


def run_batch(
    tasks: Sequence[Task], backend: str = "auto", threads: int = 1
) -> list[Report | TimescaleError]:
    """:func:`run` of every task, their simulations in lockstep batches
    (:func:`timescale.sim.batch.simulate_batch`): the tasks that share a plant (the same
    ``Robot`` object), a duration and a step run together, whatever their goals, gains, models,
    noise, seeds and rates. Each task is prepared by the same :func:`setup` as :func:`run`, so
    each report is the one :func:`run` gives (``backend="loop"``: bit for bit; "pool": to
    rounding). A task that fails (bad settings, a run that diverged) gets its error in its
    place. Tasks with ``stop_at_rest``, the ``optimum`` plan or another plant run by :func:`run`.
    """
    from timescale.sim.batch import simulate_batch

    out: list[Report | TimescaleError | None] = [None] * len(tasks)
    groups: dict[tuple[int, float, float], list[tuple[int, Setup]]] = {}
    for i, task in enumerate(tasks):
        try:
            if (
                task.stop_at_rest
                or task.plan != "nominal"
                or task.plant != "pinocchio"
                or task.start_velocity is not None
            ):
                out[i] = run(task)
                continue
            prepared = setup(task)
        except TimescaleError as exc:
            out[i] = exc
            continue
        key = (id(task.robot), prepared.duration, prepared.dt)
        groups.setdefault(key, []).append((i, prepared))
    for (_, duration, dt), items in groups.items():
        robot = tasks[items[0][0]].robot
        ctrls = [c for _, p in items for c in p.controllers.values()]
        owners = [i for i, p in items for _ in p.controllers]
        results = simulate_batch(
            robot,
            ctrls,
            duration,
            dt=dt,
            rate=[tasks[i].rate for i in owners],
            measurement_noise=[tasks[i].measurement_noise for i in owners],
            seed=[tasks[i].seed for i in owners],
            backend=backend,
            threads=threads,
            errors="return",
        )
        k = 0
        for i, prepared in items:
            mine = results[k : k + len(prepared.controllers)]
            k += len(prepared.controllers)
            failed = [r for r in mine if isinstance(r, TimescaleError)]
            if failed:
                out[i] = failed[0]
                continue
            res = dict(zip(prepared.controllers, mine, strict=True))
            out[i] = report(tasks[i], prepared, res)  # type: ignore[arg-type]
    return [r for r in out if r is not None]
