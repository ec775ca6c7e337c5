"""The run: :func:`run` → :class:`Report`, :func:`run_batch`, the exact-model optimum along the
task's path (:func:`task_optimum`) and a run with new goals mid-motion (:class:`Retarget`,
:func:`run_retargeted`).
"""

from __future__ import annotations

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
    #: the plan tracking and time scaling followed: the nominal plan, or the exact-model
    #: optimum under ``plan="optimum"`` (Dahl–Nielsen follows the nominal plan always: ``plans``)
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
    """A new goal mid-run (``timescale run --retarget T:GOAL``): from ``time`` [s] on the run's
    clock, the goal is ``goal`` [rad or m], shape (n,)."""

    time: float
    goal: np.ndarray


def check_retargets(
    task: Task, retargets: Sequence[Retarget], what: str = "retarget"
) -> tuple[Retarget, ...]:
    """``retargets`` checked against ``task`` before anything is simulated, as a tuple (the
    messages name ``what`` and the retarget's number, 1 the first).

    Raises:
        SettingsError: a time that is not finite, ≤ 0, or not before the task's ``duration``
            (when given); times not in increasing order (refused, not sorted: a list typed out
            of order is more likely a typo than a wish); a task whose ``stop_at_rest`` would
            end the run before a retarget.
        ConfigurationError: a goal of the wrong length, not finite or outside the joint limits
            (naming the retarget, the joint and the value).
    """
    out: list[Retarget] = []
    last = 0.0
    for k, item in enumerate(retargets, start=1):
        t = item.time
        if not (isinstance(t, int | float) and math.isfinite(t) and t > 0):
            raise SettingsError(f"{what} {k} time", t, "must be a positive, finite time [s]")
        if task.duration is not None and t >= task.duration:
            raise SettingsError(
                f"{what} {k} time", t, f"not within the run's duration {task.duration:g} s"
            )
        if t <= last:
            raise SettingsError(
                f"{what} {k} time", t, f"retargets must come in increasing time (after {last:g} s)"
            )
        goal = task.robot.check_configuration(item.goal, f"{what} {k} goal")
        out.append(Retarget(float(t), goal))
        last = t
    if out and task.stop_at_rest:
        raise SettingsError(
            "stop_at_rest", True, "a run with retargets runs to its end (it may rest before one)"
        )
    return tuple(out)


def retarget_task(task: Task, q_d: np.ndarray, v_d: np.ndarray, goal: np.ndarray) -> Task:
    """The task of a retarget: from the reference's state (q_d [rad], q̇_d [rad/s], shape (n,))
    to ``goal``, the rest of ``task`` as given: a moving start (the lead-in along q̇_d,
    :func:`moving_start`; at rest where q̇_d = 0), no via points, the path's kind and the
    duration left to the default (the lead-in is a blend; the run decides how long it goes on).
    :meth:`LoopController.retarget <timescale.control.loop.LoopController.retarget>` builds the
    same start from its reference.

    The start is :func:`~timescale.experiment.preparation.moved_task`'s, the loop's own rule
    (a reference that rides a velocity limit to rounding taken into it)."""
    return dataclasses.replace(moved_task(task, q_d, v_d, goal), via=(), path=None, duration=None)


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


def run_retargeted(
    task: Task,
    retargets: Sequence[Retarget],
    progress: Callable[[str, float], None] | None = None,
) -> Report:
    """:func:`run` with the goal changed mid-motion: at each retarget's time the controller
    re-plans from its reference's state, as :meth:`LoopController.retarget
    <timescale.control.loop.LoopController.retarget>` does, and the arm goes on to the new goal.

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
    retarget plus :func:`default_duration` of its plan (the rule of a run without retargets),
    or to the task's ``duration`` when given.

    Each scheme's summary block gets ``retargets``: per retarget its ``time`` [s] (the sample
    it took effect at), ``requested_time`` [s], ``goal``, the new plan's ``t_final`` [s],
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

    Raises what :func:`run` and :func:`check_retargets` raise.
    """
    from timescale.sim.retarget import join, jumps

    checked = check_retargets(task, retargets)
    first = setup(dataclasses.replace(task, duration=None))  # the segments set their lengths
    results: dict[str, SimulationResult] = {}
    extra: dict[str, dict[str, Any]] = {}
    K = len(checked) + 1
    for scheme, ctrl in first.controllers.items():
        one = dataclasses.replace(task, schemes=(scheme,))
        replan = Replanner(one, first.arm, ctrl)
        offset = 0.0
        q0, v0 = None, start_velocity(task)
        parts: list[tuple[float, SimulationResult]] = []
        paths = [ctrl.path]
        moves: list[tuple[Task, Controller]] = []
        for k in range(K):
            if k < len(checked):
                length = checked[k].time - offset
            elif task.duration is not None:
                length = task.duration - offset
            else:
                length = first.duration if k == 0 else default_duration(ctrl.plan)  # setup's rule
            cb = None if progress is None else partial(_segment_progress, progress, scheme, k, K)
            res = simulate(
                task.robot,
                ctrl,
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
            if k == len(checked):
                break
            offset += float(res.t[-1])  # the retarget's sample, on the run's clock
            q0, v0 = res.q[-1], res.v[-1]
            moved = retarget_task(one, res.q_ref[-1], res.v_ref[-1], checked[k].goal)
            ctrl = replan(moved.start, moved.start_velocity, moved.goal)
            paths.append(ctrl.path)
            moves.append((moved, ctrl))
        whole = join(parts)
        results[scheme] = whole
        records = []
        for k, (moved, moved_ctrl) in enumerate(moves):
            at, seg = parts[k + 1]
            dq, dv = jumps(whole, at)
            ttg = seg.time_to_goal(task.goal_tol)  # on the segment's clock: from the retarget
            exact = retarget_optimum(moved, paths[k + 1])
            opt = None if exact is None else float(exact.duration)
            band = None if exact is None else optimum_at_band(exact, task.goal_tol)
            records.append(
                {
                    "time": at,
                    "requested_time": checked[k].time,
                    "goal": checked[k].goal.tolist(),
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
        extra[scheme] = {
            "retargets": records,
            "max_path_deviation": max(
                r.max_path_deviation(path) for (_, r), path in zip(parts, paths, strict=True)
            ),
            "waypoint_times": parts[0][1].waypoint_times(paths[0]),
        }
    longest = float(max(r.t[-1] for r in results.values()))
    done = report(task, dataclasses.replace(first, duration=longest), results)
    for scheme, block in done.summary["schemes"].items():
        mine = extra[scheme]
        block["retargets"] = mine["retargets"]
        if "max_path_deviation" in block:
            block["max_path_deviation"] = mine["max_path_deviation"]
            block["waypoint_times"] = mine["waypoint_times"]
        block["verdict"] = verdict(task, first.gains, results[scheme], longest)
    return done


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
