"""The loop section of ``timescale bench``: the controller a robot's loop drives
(:class:`~timescale.control.loop.LoopController`) on the true arm, with a jittered period.

- **Cost of** ``update`` (time scaling, ``timescale run``'s defaults, at 1 kHz), against one bare
  ``pinocchio.rnea`` on the same arm and against the law's own sampled tick
  (:meth:`Controller.torque <timescale.control.base.Controller.torque>`), measured side by side
  (:func:`timescale.studies.bench.cost._per_call`); with the bytes an update holds for an
  instant (tracemalloc's peak: what the law's call allocates and frees, the loop's own code
  allocating nothing).
- **Jittered loops**: the arm driven by :func:`drive_loop` — the controller updated at periods
  drawn uniformly in [(1 − j) T, (1 + j) T], a tick missed with probability p (the torque then
  held over two periods and the next update seeing their sum), the plant integrating the held
  torque in substeps of at most 1e-4 s — against the same arm at the fixed period: the arrival
  verdict must not change and the peak tracking error stay within 10 % (issue 22's criterion,
  printed beside the numbers, never asserted here).
- **Cost of a retarget** (:meth:`LoopController.retarget
  <timescale.control.loop.LoopController.retarget>`: a new plan from the reference's moving
  state) on UR5: to a new goal along a line (the lead-in blended into it) and through 3 via
  points to it (a 5-waypoint path), at :data:`RETARGETS` + 1 times of the motion, the first a
  warm-up; the median in ms and × one bare ``pinocchio.rnea`` (:func:`retarget_cost`).
- **A pause** (the external speed factor, :meth:`LoopController.set_speed_factor
  <timescale.control.loop.LoopController.set_speed_factor>`): f* = 0 at 0.4 t_f, f* = 1
  :data:`PAUSE` later, at the fixed period: the arrival verdict, the time to goal beyond the
  fixed run's plus the pause, the peak error against the fixed run's, the arm's speed at the
  pause's end; and the cost of an update with f = 0.5 (the plan sampled on the warped clock).
"""

from __future__ import annotations

import math
import tracemalloc
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from timescale.exceptions import SettingsError

if TYPE_CHECKING:
    from timescale.control.loop import LoopController
    from timescale.experiment import Task
    from timescale.sim.plant import Plant

#: the control period of the section [s] (1 kHz)
PERIOD = 1e-3
#: the largest integration step of the plant inside a period [s]
SUBSTEP = 1e-4
#: the issue's jitter: ±20 % of the period, 1 % of the ticks missed
JITTER, MISSED = 0.2, 0.01
#: the peak error of a jittered loop may differ from the fixed one's by this share
PEAK_TOLERANCE = 0.10
#: the arms of the section (:func:`timescale.studies.arrival.standard_cases`) and the seeds
LOOP_ROBOTS = ("paper", "ur5", "panda")
LOOP_SEEDS = (0, 1, 2)
QUICK_LOOP_ROBOTS = ("ur5",)
QUICK_LOOP_SEEDS = (0,)
#: the operator's pause [s]: f* = 0 at 0.4 t_f, f* = 1 this much later
PAUSE = 0.4
#: the arm's speed at the pause's end is its largest over this last part of the pause [s]
PAUSE_END = 0.1
#: the retargets timed per case (after one warm-up), at times spread over this share of t_f
RETARGETS = 7
RETARGET_SPAN = (0.2, 0.7)
#: the UR5 retarget's new goal [rad] (the standard case moves (0, …) → (1, −1, 1.2, −0.8, 1, 1))
RETARGET_GOAL = np.array([0.4, -1.5, 0.6, -1.2, 0.2, 1.5])
#: … and its 3 via points [rad] for the 5-waypoint path (the reference's state, via…, goal)
RETARGET_VIA = (
    np.array([0.9, -1.2, 1.3, -1.0, 0.9, 1.2]),
    np.array([0.6, -1.6, 1.0, -1.4, 0.5, 0.8]),
    np.array([0.3, -1.2, 0.4, -0.9, 0.0, 1.2]),
)


@dataclass(frozen=True)
class LoopRun:
    """One loop run on the true arm (:func:`drive_loop`)."""

    jitter: float  #: the period's relative jitter j
    missed: float  #: the probability of a missed tick p
    seed: int  #: of the jitter's draws
    updates: int  #: update calls made
    missed_ticks: int  #: ticks missed
    longest_period: float  #: the longest interval between two updates [s]
    t_final: float  #: the plan's t_f [s]
    seconds: float  #: simulated [s]
    state: str  #: the controller's state at the end
    arrived: bool  #: state "arrived" at the end (within the goal band, at rest)
    time_to_goal: float | None  #: :func:`~timescale.sim.result.time_to_goal` at goal_tol [s]
    peak_error: float  #: max over updates and joints of |e_p| [rad]
    final_distance: float  #: max_i |q_goal,i − q_i| at the end [rad]
    #: the operator's (f* = 0 from, f* = 1 from) [s], None: no pause
    pause: tuple[float, float] | None = None
    #: max_i |q̇_i| over the updates of the pause's last :data:`PAUSE_END` [rad/s]
    pause_speed: float | None = None


def drive_loop(
    ctrl: LoopController,
    plant: Plant,
    q0: np.ndarray,
    seconds: float,
    jitter: float = 0.0,
    missed: float = 0.0,
    seed: int = 0,
    pause: tuple[float, float] | None = None,
) -> LoopRun:
    """Drive ``ctrl`` (activated here, at time 0 from (q0, 0)) on ``plant`` for ``seconds`` [s].

    Each interval between ticks is T (1 + j u), u uniform in [−1, 1] (T = :data:`PERIOD`, j =
    ``jitter``); with probability ``missed`` a tick is missed: the torque is held over a second
    such interval and the next update sees their sum. The plant integrates the held torque over
    each interval in equal substeps of at most :data:`SUBSTEP`. With ``pause`` (t1, t2) [s]
    the operator sets the speed factor f* = 0 before the first update at or after t1 and
    f* = 1 before the first at or after t2.
    """
    from timescale.sim.result import time_to_goal

    if not (0.0 <= jitter < 1.0):
        raise SettingsError("jitter", jitter, "must be in [0, 1)")
    if not (0.0 <= missed < 1.0):
        raise SettingsError("missed", missed, "must be in [0, 1)")
    rng = np.random.default_rng(seed)
    q, v = np.array(q0, dtype=float), np.zeros(ctrl.n)
    ctrl.activate(0.0, q, v)
    t, last = 0.0, 0.0
    tau = ctrl.update(0.0, PERIOD, q, v)
    times, qs = [0.0], [q.copy()]
    peak, misses, longest, updates = float(np.max(np.abs(ctrl.error), initial=0.0)), 0, 0.0, 1
    given = 0  # the pause's set points given so far
    pause_speed = None if pause is None else 0.0
    while t < seconds:
        dt = PERIOD * (1.0 + jitter * rng.uniform(-1.0, 1.0))
        if rng.uniform() < missed:
            dt += PERIOD * (1.0 + jitter * rng.uniform(-1.0, 1.0))
            misses += 1
        steps = max(1, math.ceil(dt / SUBSTEP - 1e-9))
        for _ in range(steps):
            q, v = plant.step(q, v, tau, dt / steps)
        t += dt
        longest = max(longest, t - last)
        if pause is not None:
            if given < 2 and t >= pause[given] - 1e-9:
                ctrl.set_speed_factor(1.0 if given else 0.0)
                given += 1
            if given == 1 and t >= pause[1] - PAUSE_END:
                pause_speed = max(pause_speed or 0.0, float(np.max(np.abs(v), initial=0.0)))
        tau = ctrl.update(t, t - last, q, v)
        last = t
        updates += 1
        peak = max(peak, float(np.max(np.abs(ctrl.error), initial=0.0)))
        times.append(t)
        qs.append(q.copy())
    return LoopRun(
        jitter=jitter,
        missed=missed,
        seed=seed,
        updates=updates,
        missed_ticks=misses,
        longest_period=longest,
        t_final=float(ctrl.controller.plan.duration),
        seconds=t,
        state=ctrl.state,
        arrived=ctrl.state == "arrived",
        time_to_goal=time_to_goal(np.array(times), np.array(qs), ctrl.goal, ctrl.goal_tol),
        peak_error=peak,
        final_distance=float(np.max(np.abs(ctrl.goal - q), initial=0.0)),
        pause=pause,
        pause_speed=pause_speed,
    )


def _case_task(name: str) -> tuple[Task, np.ndarray]:
    """``timescale run``'s defaults at 1 kHz on the arm ``name`` of
    :func:`~timescale.studies.arrival.standard_cases`, and its start [rad]."""
    from timescale.experiment import Task
    from timescale.studies.arrival import standard_cases

    cases = {c.name: c for c in standard_cases()}
    if name not in cases:
        raise SettingsError("--robots", name, "the loop section runs on " + ", ".join(cases))
    case = cases[name]
    return Task(case.robot(), case.start, case.goal, rate=1.0 / PERIOD), case.start


def jitter_rows(
    robots: Sequence[str] = LOOP_ROBOTS,
    seeds: Sequence[int] = LOOP_SEEDS,
    progress: Callable[[str], None] | None = None,
) -> list[dict[str, Any]]:
    """Per arm: the fixed-period run and, per seed, the jittered one (:data:`JITTER`,
    :data:`MISSED`) on the Pinocchio plant, with the verdict unchanged and the peak-error ratio;
    simulated for max(1 s, 2.5 t_f); and the fixed-period run with a pause (f* = 0 at 0.4 t_f
    for :data:`PAUSE`), simulated :data:`PAUSE` longer: ``late``, its time to goal beyond the
    fixed run's plus the pause [s]."""
    from timescale.control.loop import LoopController
    from timescale.sim.plant import make_plant

    rows = []
    for name in robots:
        task, start = _case_task(name)
        ctrl = LoopController.for_task(task)
        plant = make_plant(task.robot, "pinocchio")
        seconds = max(1.0, 2.5 * ctrl.controller.plan.duration)
        if progress:
            progress(f"loop: {name} fixed period")
        fixed = drive_loop(ctrl, plant, start, seconds)
        runs = []
        for seed in seeds:
            if progress:
                progress(f"loop: {name} jittered, seed {seed}")
            run = drive_loop(ctrl, plant, start, seconds, JITTER, MISSED, seed)
            ratio = run.peak_error / fixed.peak_error if fixed.peak_error > 0 else math.nan
            runs.append(
                {
                    **asdict(run),
                    "peak_ratio": ratio,
                    "verdict_unchanged": run.arrived == fixed.arrived,
                    "peak_within": abs(ratio - 1.0) <= PEAK_TOLERANCE,
                }
            )
        if progress:
            progress(f"loop: {name} paused")
        t1 = round(0.4 * ctrl.controller.plan.duration, 3)
        held = drive_loop(ctrl, plant, start, seconds + PAUSE, pause=(t1, t1 + PAUSE))
        late = (
            None
            if held.time_to_goal is None or fixed.time_to_goal is None
            else held.time_to_goal - fixed.time_to_goal - PAUSE
        )
        paused = {
            **asdict(held),
            "late": late,
            "peak_ratio": held.peak_error / fixed.peak_error if fixed.peak_error > 0 else math.nan,
            "verdict_unchanged": held.arrived == fixed.arrived,
        }
        rows.append(
            {
                "robot": name,
                "n": task.robot.n,
                "fixed": asdict(fixed),
                "jittered": runs,
                "paused": paused,
            }
        )
    return rows


def update_cost(name: str = "ur5", ticks: int = 600) -> dict[str, Any]:
    """The cost of one ``update`` at 1 kHz on arm ``name`` (the defaults, time scaling), along
    the states of a fixed-period closed-loop run: µs and × one bare ``pinocchio.rnea``, the
    law's own sampled tick (``Controller.torque``) beside it, and tracemalloc's peak of one
    update [bytes] over the ticks (the largest)."""
    import pinocchio as pin

    from timescale.control.loop import LoopController
    from timescale.sim.plant import make_plant
    from timescale.studies.bench.cost import _per_call, _tick_batch

    task, start = _case_task(name)
    ctrl = LoopController.for_task(task)
    plant = make_plant(task.robot, "pinocchio")
    q, v = start.copy(), np.zeros(ctrl.n)
    ctrl.activate(0.0, q, v)
    states = []
    for k in range(ticks):  # the states of a real run, replayed below
        states.append((k * PERIOD, q.copy(), v.copy()))
        tau = ctrl.update(k * PERIOD, PERIOD, q, v)
        for _ in range(round(PERIOD / SUBSTEP)):
            q, v = plant.step(q, v, tau, SUBSTEP)
    model, data = task.robot.model, task.robot.model.createData()
    zero = np.zeros(ctrl.n)
    chunk = 50
    where = {"update": len(states)}  # (re)start at the first sample
    law = task.controller()  # its own: the update batch's controller keeps its own state
    law.period = PERIOD
    slow = LoopController.for_task(task)  # the same with the speed factor at 0.5
    where["slow"] = len(states)

    def update_batch() -> None:
        i = where["update"]
        if i + chunk > len(states):
            ctrl.activate(0.0, start, zero)
            i = 0
        update = ctrl.update
        for t, qk, vk in states[i : i + chunk]:
            update(t, PERIOD, qk, vk)
        where["update"] = i + chunk

    def slow_batch() -> None:
        i = where["slow"]
        if i + chunk > len(states):
            slow.activate(0.0, start, zero)
            slow.update(0.0, PERIOD, start, zero)
            slow.set_speed_factor(0.5)
            i = 1
        update = slow.update
        for t, qk, vk in states[i : i + chunk]:
            update(t, PERIOD, qk, vk)
        where["slow"] = i + chunk

    def rnea_batch() -> None:
        for _, qk, vk in states[:chunk]:
            pin.rnea(model, data, qk, vk, zero)

    med = _per_call(
        {
            "rnea": (rnea_batch, chunk),
            "update": (update_batch, chunk),
            "update_slow": (slow_batch, chunk),
            "tick": (_tick_batch(law, states, chunk), chunk),
        },
        rounds=30,
    )
    ctrl.activate(0.0, start, zero)
    peak = 0
    for t, qk, vk in states:
        tracemalloc.start()
        before, _ = tracemalloc.get_traced_memory()
        ctrl.update(t, PERIOD, qk, vk)
        _, top = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        peak = max(peak, top - before)
    return {
        "robot": name,
        "n": ctrl.n,
        "rnea_us": 1e6 * med["rnea"],
        "update_us": 1e6 * med["update"],
        "update_slow_us": 1e6 * med["update_slow"],
        "tick_us": 1e6 * med["tick"],
        "update_over_rnea": med["update"] / med["rnea"],
        "update_over_tick": med["update"] / med["tick"],
        "update_peak_bytes": peak,
        "compiled": ctrl.controller.fast() is not None,
    }


def retarget_cost(name: str = "ur5", repeats: int = RETARGETS) -> dict[str, Any]:
    """The cost of :meth:`LoopController.retarget
    <timescale.control.loop.LoopController.retarget>` on arm ``name`` (the defaults, time
    scaling, 1 kHz) mid-motion: the controller is driven with its own reference as the
    measurement (an arm that tracks exactly) to ``repeats`` + 1 times spread over
    :data:`RETARGET_SPAN` of t_f, then retargeted to :data:`RETARGET_GOAL` (``line``) or through
    :data:`RETARGET_VIA` to it (``path``); the first retarget of each case is a warm-up. Per case:
    the median [ms] and the largest of the timed retargets (wall clock; ``cpu_ms``: the median
    of the thread's CPU time, what a retarget costs where the machine is shared and a 10 ms
    call spans several of the scheduler's slices), the new plans' t_f [s], the
    reference's largest jump at a retarget (position and velocity, [rad], [rad/s]) and
    ``grid_cost``, the largest t_f on the retarget's grid over t_f on the task's (the same
    retarget re-planned on :data:`~timescale.plan.optimum.DEFAULT_GRID` segments, untimed),
    minus 1."""
    import time

    from timescale.control.loop import LoopController
    from timescale.experiment import Replanner
    from timescale.plan.optimum import DEFAULT_GRID

    task, start = _case_task(name)
    replan = task.replanner()  # one setup: each retarget below starts from the task's plan
    fine = Replanner(replan.task, replan.arm, replan.controller, DEFAULT_GRID)
    n, t_f = task.robot.n, float(replan.controller.plan.duration)
    lo, hi = RETARGET_SPAN
    ticks = [round(t_f * x / PERIOD) for x in np.linspace(lo, hi, repeats + 1)]
    out: dict[str, Any] = {
        "robot": name,
        "n": n,
        "t_final": t_f,
        "times": [k * PERIOD for k in ticks],
    }
    for case, via in (("line", None), ("path", RETARGET_VIA)):
        seconds, cpus, plans, finer, jump = [], [], [], [], 0.0
        for k in ticks:
            ctrl = LoopController.from_replanner(replan, task.goal_tol)
            ctrl.activate(0.0, start, np.zeros(n))
            q, v = start.copy(), np.zeros(n)
            for j in range(k + 1):
                ctrl.update(j * PERIOD, PERIOD, q, v)
                q, v = ctrl.desired
            began, cpu = time.perf_counter(), time.thread_time()
            plans.append(ctrl.retarget(RETARGET_GOAL, via=via))
            seconds.append(time.perf_counter() - began)
            cpus.append(time.thread_time() - cpu)
            q_b, v_b = ctrl.desired
            jump = max(jump, float(np.max(np.abs(q_b - q))), float(np.max(np.abs(v_b - v))))
            moving = v if np.any(v != 0.0) else None
            finer.append(float(fine(q, moving, RETARGET_GOAL, via or ()).plan.duration))
        timed = seconds[1:]
        out[case] = {
            "waypoints": 2 + (0 if via is None else len(via)),
            "median_ms": 1e3 * float(np.median(timed)),
            "max_ms": 1e3 * max(timed),
            "warm_up_ms": 1e3 * seconds[0],
            "cpu_ms": 1e3 * float(np.median(cpus[1:])),
            "t_final": plans[1:],
            "jump": jump,
            "grid": replan.grid,
            "fine_grid": DEFAULT_GRID,
            # the largest t_f(grid) / t_f(fine_grid) − 1 over the retargets (the coarse grid's cost)
            "grid_cost": max(p / f - 1.0 for p, f in zip(plans, finer, strict=True)),
        }
    return out


def loop_section(
    robots: Sequence[str] | None = None,
    quick: bool = False,
    progress: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """The loop section's document: ``cost`` (:func:`update_cost` on UR5) and ``jitter``
    (:func:`jitter_rows` on ``robots``, default :data:`LOOP_ROBOTS`; ``quick``: UR5, one seed)."""
    if robots is None:
        robots = QUICK_LOOP_ROBOTS if quick else LOOP_ROBOTS
    seeds = QUICK_LOOP_SEEDS if quick else LOOP_SEEDS
    if progress:
        progress("loop: the cost of update on ur5")
    cost = update_cost("ur5")
    if progress:
        progress("loop: the cost of a retarget on ur5")
    retarget = retarget_cost("ur5")
    for case in ("line", "path"):
        retarget[case]["over_rnea"] = 1e3 * retarget[case]["median_ms"] / cost["rnea_us"]
    return {
        "period": PERIOD,
        "jitter": JITTER,
        "missed": MISSED,
        "peak_tolerance": PEAK_TOLERANCE,
        "pause": PAUSE,
        "cost": cost,
        "retarget": retarget,
        "jitter_runs": jitter_rows(robots, seeds, progress),
    }


def format_loop(doc: dict[str, Any]) -> str:
    """The loop section as text: the cost line, then one row per arm and seed."""
    c = doc["cost"]
    out = [
        f"Loop controller (LoopController.update, time scaling, the defaults, "
        f"{1 / doc['period']:g} Hz): {c['robot']} (n = {c['n']}), one update "
        f"{c['update_us']:.1f} µs = {c['update_over_rnea']:.1f} × one bare pinocchio.rnea "
        f"({c['rnea_us']:.2f} µs), {c['update_over_tick']:.2f} × the law's own tick "
        f"(Controller.torque, {c['tick_us']:.1f} µs, "
        f"{'compiled' if c['compiled'] else 'NumPy'}); tracemalloc peak of one update "
        f"{c['update_peak_bytes']} B (freed at once: the law's call; the loop's own code "
        "allocates nothing)",
        f"With the external speed factor at f = 0.5 (the plan sampled on its warped clock): one "
        f"update {c['update_slow_us']:.1f} µs",
        *_format_retarget(doc.get("retarget")),
        "",
        f"Jittered loops on the Pinocchio plant: period ±{100 * doc['jitter']:g} %, "
        f"{100 * doc['missed']:g} % of the ticks missed, against the fixed period [targets: "
        f"arrival verdict unchanged, peak error within {100 * doc['peak_tolerance']:g} %]; "
        "t_goal = time to the goal band (1e-3 rad) for good",
        f"{'robot':8s} {'n':>2s} {'run':>9s} {'updates':>7s} {'missed':>6s} {'longest':>8s} "
        f"{'state':>9s} {'t_goal s':>9s} {'peak e rad':>11s} {'× fixed':>8s} {'verdict':>8s}",
    ]
    for r in doc["jitter_runs"]:
        f = r["fixed"]
        runs = [("fixed", f, None)] + [(f"seed {j['seed']}", j, j) for j in r["jittered"]]
        for label, run, j in runs:
            t_goal = "never" if run["time_to_goal"] is None else f"{run['time_to_goal']:.4f}"
            ratio = "" if j is None else f"{j['peak_ratio']:.3f}"
            verdict = (
                ""
                if j is None
                else ("same" if j["verdict_unchanged"] and j["peak_within"] else "CHANGED")
            )
            out.append(
                f"{r['robot']:8s} {r['n']:2d} {label:>9s} {run['updates']:7d} "
                f"{run['missed_ticks']:6d} {1e3 * run['longest_period']:6.2f}ms "
                f"{run['state']:>9s} {t_goal:>9s} {run['peak_error']:11.3e} {ratio:>8s} "
                f"{verdict:>8s}"
            )
        if not f["arrived"]:
            out.append(
                f"{'':11s}{r['robot']} does not arrive at the fixed period either within "
                f"{f['seconds']:.2f} s (final distance {f['final_distance']:.1e} rad): the "
                "verdict compared is 'not arrived'"
            )
    out += [
        "",
        f"A pause on the Pinocchio plant at the fixed period: f* = 0 at 0.4 t_f, f* = 1 "
        f"{doc.get('pause', PAUSE):g} s later; late = time to goal − the fixed run's − the pause; "
        f"v_end = the arm's largest speed over the pause's last {PAUSE_END:g} s",
        f"{'robot':8s} {'pause s':>13s} {'state':>9s} {'t_goal s':>9s} {'late ms':>8s} "
        f"{'peak e rad':>11s} {'× fixed':>8s} {'v_end rad/s':>11s}",
    ]
    for r in doc["jitter_runs"]:
        p = r["paused"]
        t_goal = "never" if p["time_to_goal"] is None else f"{p['time_to_goal']:.4f}"
        late = "-" if p["late"] is None else f"{1e3 * p['late']:+.1f}"
        out.append(
            f"{r['robot']:8s} {p['pause'][0]:6.3f}–{p['pause'][1]:6.3f} {p['state']:>9s} "
            f"{t_goal:>9s} {late:>8s} {p['peak_error']:11.3e} {p['peak_ratio']:8.3f} "
            f"{p['pause_speed']:11.1e}"
        )
    return "\n".join(out)


def _format_retarget(r: dict[str, Any] | None) -> list[str]:
    """The retarget's cost lines (none in a document without them)."""
    if not r:
        return []
    out = [
        f"Retarget (LoopController.retarget mid-motion, a new plan from the moving reference, "
        f"{len(r['times'])} times over {RETARGET_SPAN[0]:g}–{RETARGET_SPAN[1]:g} t_f, the first "
        f"a warm-up) on {r['robot']} [targets: line ≤ 1 ms, 5-waypoint path ≤ 10 ms]:"
    ]
    for case, label in (("line", "a line"), ("path", f"a {r['path']['waypoints']}-waypoint path")):
        c = r[case]
        out.append(
            f"  {label:18s} median {c['median_ms']:6.2f} ms (max {c['max_ms']:.2f}; CPU "
            f"{c.get('cpu_ms', math.nan):.2f}) = {c.get('over_rnea', math.nan):.0f} × one RNEA; new t_f "
            f"{min(c['t_final']):.3f}–{max(c['t_final']):.3f} s (N = {c['grid']}: ≤ "
            f"{c['grid_cost']:+.1e} × N = {c['fine_grid']}'s); reference jump {c['jump']:.1e}"
        )
    return out
