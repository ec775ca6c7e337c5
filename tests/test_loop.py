"""Tests of timescale.control.loop.LoopController, the controller a robot's loop drives: on the
true arm (the Pinocchio plant, stepped by hand as a robot would be), a loop whose period jitters
by ±20 % and misses 1 % of its ticks arrives as the fixed-period loop does, with a peak error
within 10 % of it; the states and the speed-scaling factor it reports; ``update`` allocates
nothing of its own in steady state (tracemalloc); ``SampledController.step`` is ``update`` at
the nominal period, bit for bit; bad input refused with one line."""

from __future__ import annotations

import math
import tracemalloc

import numpy as np
import pytest

from timescale.control.loop import LoopController
from timescale.control.sampled import SampledController
from timescale.exceptions import ConfigurationError, SettingsError
from timescale.experiment import Task, loop_controller
from timescale.sim.plant import PinocchioPlant
from timescale.studies.bench.loop import drive_loop

GOAL = np.array([math.pi / 4, math.pi / 4])
PERIOD = 1e-3  # 1 kHz


def test_a_jittered_loop_arrives_as_the_fixed_one(paper_robot) -> None:  # type: ignore[no-untyped-def]
    """±20 % period jitter and 1 % missed ticks (timescale.studies.bench.loop.drive_loop, the
    Pinocchio plant in substeps of ≤ 0.1 ms, 1.2 s from rest): the arm arrives (state
    "arrived": within 1e-3 rad of the goal and at rest) as with the fixed period, its peak
    tracking error within 10 % of the fixed-period run's; the jittered run did miss ticks."""
    ctrl = loop_controller(Task(paper_robot, np.zeros(2), GOAL, goal_tol=1e-3))
    plant = PinocchioPlant(paper_robot)
    fixed = drive_loop(ctrl, plant, np.zeros(2), 1.2)
    jit = drive_loop(ctrl, plant, np.zeros(2), 1.2, jitter=0.2, missed=0.01, seed=0)
    assert fixed.state == jit.state == "arrived"
    assert jit.final_distance <= 1e-3 and fixed.missed_ticks == 0 < jit.missed_ticks
    assert abs(jit.peak_error - fixed.peak_error) <= 0.1 * fixed.peak_error
    assert fixed.time_to_goal is not None and fixed.time_to_goal > fixed.t_final


def test_states_and_the_speed_scaling_factor(paper_robot) -> None:  # type: ignore[no-untyped-def]
    """At 1 kHz on the true arm: "moving" until the plan's t_f, then "settling" or "arrived",
    and "arrived" at the end; c starts at 1 (eq. 25: c(t_0) = 1), stays finite and in (0, 1.5);
    the error is the scheme's reference minus the measured q."""
    ctrl = loop_controller(Task(paper_robot, np.zeros(2), GOAL))
    plant = PinocchioPlant(paper_robot)
    q, v = np.zeros(2), np.zeros(2)
    ctrl.activate(0.0, q, v)
    t_f = ctrl.controller.plan.duration
    states, cs = [], []
    for k in range(1200):
        tau = ctrl.update(k * PERIOD, PERIOD, q, v)
        states.append((k * PERIOD, ctrl.state))
        cs.append(ctrl.speed_scaling_factor)
        assert np.array_equal(ctrl.error, ctrl.desired[0] - q)
        for _ in range(10):
            q, v = plant.step(q, v, tau, PERIOD / 10)
    assert all(s == "moving" for t, s in states if t < t_f)
    assert all(s in ("settling", "arrived") for t, s in states if t >= t_f)
    assert states[-1][1] == "arrived"
    assert cs[0] == pytest.approx(1.0, abs=1e-3) and all(0.0 < c < 1.5 for c in cs)


def _traced_peak(call, args: list[tuple]) -> int:  # type: ignore[no-untyped-def, type-arg]
    """Bytes the calls ``call(t, period, q, v)`` along ``args`` held at most above what was allocated
    before them (tracemalloc's peak; a temporary made and freed inside a call counts)."""
    tracemalloc.start()
    try:
        before, _ = tracemalloc.get_traced_memory()
        tracemalloc.reset_peak()
        for t, period, q, v in args:  # no call(*a): a bound method would build a new tuple
            call(t, period, q, v)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    return peak - before


def _settled(paper_robot, **kw):  # type: ignore[no-untyped-def]
    """A loop controller on the paper's arm, activated and run at the goal past t_f (so the
    state branch that checks the goal band runs), with 1010 more update arguments."""
    ctrl = loop_controller(Task(paper_robot, np.zeros(2), GOAL, **kw))
    q, v = GOAL.copy(), np.zeros(2)
    ctrl.activate(0.0, q, v)
    t_f = ctrl.controller.plan.duration
    times = [k * PERIOD for k in range(int(t_f / PERIOD) + 2010)]
    for t in times[:-1010]:
        ctrl.update(t, PERIOD, q, v)
    return ctrl, [(t, PERIOD, q, v) for t in times[-1010:]]


def test_update_allocates_nothing_of_its_own(paper_robot) -> None:  # type: ignore[no-untyped-def]
    """With the law replaced by one that allocates nothing (a fixed torque array), 1000
    steady-state updates (after t_f, at the goal: state "arrived") hold no more memory, even
    for an instant, than 1000 calls of a function that does nothing: the checks, the copies of
    the measurement, the state decision and the returned torque allocate nothing."""
    ctrl, args = _settled(paper_robot)
    held = np.array([1.0, -1.0])
    ctrl.controller.torque = lambda t, q, v: held  # type: ignore[method-assign]

    def nothing(time: float, period: float, q: np.ndarray, v: np.ndarray) -> None:
        return None

    for a in args[:10]:
        ctrl.update(*a)  # the replaced law's first calls
    assert ctrl.state == "arrived"
    idle = _traced_peak(nothing, args[10:])
    assert _traced_peak(ctrl.update, args[10:]) <= idle
    assert ctrl.state == "arrived" and np.array_equal(ctrl.torque, held)


def test_update_keeps_no_memory_and_returns_one_buffer(paper_robot) -> None:  # type: ignore[no-untyped-def]
    """With the real law (the defaults, compiled where Numba is installed), steady-state updates
    keep no memory under the loop's code, its call of the law included (tracemalloc snapshots,
    every frame of the allocation's traceback looked at): of two windows of 250 updates each,
    one at least ends with no more blocks than it began with. A leak of one block per update,
    or per any number of updates below 250, grows both; NumPy's own buffers (its small-array
    cache, filled by other tests' arrays in the same process) made a single block appear now
    and then at a ufunc call with ``out=`` (twice in the full suite, never alone), in one
    window. Every update returns the same array."""
    ctrl, args = _settled(paper_robot)
    first = ctrl.update(*args[0])
    mine = [tracemalloc.Filter(True, LoopController.update.__code__.co_filename, all_frames=True)]
    tracemalloc.start(25)
    try:
        for a in args[1:10]:  # what the updates replace is then traced too
            ctrl.update(*a)
        snaps = [tracemalloc.take_snapshot().filter_traces(mine)]
        for window in (args[10:260], args[260:510]):
            for a in window:
                out = ctrl.update(*a)
            snaps.append(tracemalloc.take_snapshot().filter_traces(mine))
    finally:
        tracemalloc.stop()
    grown = [
        [d for d in after.compare_to(before, "traceback") if d.count_diff > 0]
        for before, after in zip(snaps, snaps[1:], strict=False)
    ]
    assert min(sum(d.count_diff for d in g) for g in grown) == 0, [
        "\n".join(d.traceback.format()) for g in grown for d in g
    ]
    assert out is first


def test_step_is_update_at_the_nominal_period(paper_robot) -> None:  # type: ignore[no-untyped-def]
    """``SampledController.for_task(task).step(q, v)`` and ``LoopController.for_task(task)
    .update(k T, T, q, v)`` give the same torques, bit for bit, along a closed-loop run on the
    true arm (both configured from one Task, as ``run`` would)."""
    task = Task(paper_robot, np.zeros(2), GOAL, rate=1000.0)
    sampled = SampledController.for_task(task)
    loop = LoopController.for_task(task)
    assert sampled.period == PERIOD
    plant = PinocchioPlant(paper_robot)
    q, v = np.zeros(2), np.zeros(2)
    loop.activate(0.0, q, v)
    for k in range(600):
        tau_s = sampled.step(q, v)
        tau_l = loop.update(k * PERIOD, PERIOD, q, v)
        assert np.array_equal(tau_s, tau_l), k
        q, v = plant.step(q, v, tau_s, PERIOD)
    assert np.max(np.abs(q - GOAL)) < 0.05  # the run went somewhere: it moved toward the goal


def test_lifecycle_and_bad_input_are_refused(paper_robot) -> None:  # type: ignore[no-untyped-def]
    """One-line errors from timescale.exceptions: update before activate and after deactivate
    say which; a period ≤ 0, NaN, inf or not a number; q or q̇ of the wrong length or not
    finite (naming the joint), which leaves the last good measurement as it was; a time that
    goes back or comes before the activation."""
    task = Task(paper_robot, np.zeros(2), GOAL)
    ctrl = loop_controller(task)
    q = np.zeros(2)
    with pytest.raises(ConfigurationError, match=r"inactive: activate\(time, q, v\)"):
        ctrl.update(0.0, PERIOD, q, q)
    ctrl.activate(1.0, q, q)
    for period in (0.0, -1e-3, math.nan, math.inf, "1e-3", None):
        with pytest.raises(ConfigurationError, match="period: must be positive and finite"):
            ctrl.update(1.0, period, q, q)  # type: ignore[arg-type]
    with pytest.raises(ConfigurationError, match="expected 2 values"):
        ctrl.update(1.0, PERIOD, np.zeros(3), q)
    with pytest.raises(ConfigurationError, match="expected 2 values"):
        ctrl.update(1.0, PERIOD, q, [0.0])  # type: ignore[arg-type]
    joint = paper_robot.joint_names[1]
    with pytest.raises(ConfigurationError, match=f"v joint '{joint}': values must be finite"):
        ctrl.update(1.0, PERIOD, q, np.array([0.0, math.nan]))
    with pytest.raises(ConfigurationError, match=f"q joint '{joint}'.*finite.*inf"):
        ctrl.update(1.0, PERIOD, np.array([0.0, math.inf]), q)
    good = np.array([0.1, 0.2])
    ctrl.update(1.0, PERIOD, good, q)
    with pytest.raises(ConfigurationError, match="finite"):
        ctrl.update(1.0, PERIOD, np.array([0.3, math.nan]), q)
    assert np.array_equal(ctrl.position, good)  # a refused measurement left the last one
    with pytest.raises(ConfigurationError, match="not before activate's 1 s"):
        ctrl.update(0.5, PERIOD, q, q)
    ctrl.update(1.01, PERIOD, q, q)
    with pytest.raises(ConfigurationError, match="never go back"):
        ctrl.update(1.005, PERIOD, q, q)
    with pytest.raises(ConfigurationError, match="time: must be a finite number"):
        ctrl.activate(math.nan, q, q)
    ctrl.deactivate()
    with pytest.raises(ConfigurationError, match="deactivated: activate it again"):
        ctrl.update(1.02, PERIOD, q, q)
    for err in ctrl_errors(ctrl):
        assert "\n" not in err
    ctrl.activate(2.0, q, q)  # back in the loop
    assert ctrl.update(2.0, PERIOD, q, q).shape == (2,) and ctrl.state == "moving"


def ctrl_errors(ctrl: LoopController) -> list[str]:
    """The messages of a few refused calls (each must be one line)."""
    out = []
    for call in (
        lambda: ctrl.update(0.0, -1.0, np.zeros(2), np.zeros(2)),
        lambda: ctrl.update(0.0, PERIOD, np.zeros(5), np.zeros(2)),
    ):
        try:
            call()
        except ConfigurationError as exc:
            out.append(str(exc))
    assert out
    return out


# ---- the external speed factor and cancel (issue 22, item 3) -------------------------------


def _drive(ctrl: LoopController, robot, seconds: float, events=()) -> dict:  # type: ignore[no-untyped-def, type-arg]
    """``ctrl`` on the Pinocchio plant at 1 kHz from rest at 0 (substeps of 0.1 ms) for
    ``seconds`` [s]; ``events``: (t, call(ctrl)) made before the update at t. Per update: the
    time, q, q̇, the command before saturation, the reference (q_d, q̇_d), f and the state."""
    plant = PinocchioPlant(robot)
    q, v = np.zeros(robot.n), np.zeros(robot.n)
    ctrl.activate(0.0, q, v)
    at = {round(t / PERIOD): call for t, call in events}
    rec: dict[str, list] = {k: [] for k in ("t", "q", "v", "cmd", "qd", "vd", "f", "state")}  # type: ignore[type-arg]
    for k in range(round(seconds / PERIOD)):
        if k in at:
            at[k](ctrl)
        tau = ctrl.update(k * PERIOD, PERIOD, q, v)
        q_d, v_d = ctrl.desired
        for key, x in (("t", k * PERIOD), ("q", q), ("v", v), ("qd", q_d), ("vd", v_d)):
            rec[key].append(np.copy(x))
        rec["cmd"].append(ctrl.controller.last_command.copy())
        rec["f"].append(ctrl.speed_factor)
        rec["state"].append(ctrl.state)
        for _ in range(10):
            q, v = plant.step(q, v, tau, PERIOD / 10)
    return {k: (x if k == "state" else np.array(x)) for k, x in rec.items()}


def _beyond(ctrl: LoopController, cmd: np.ndarray) -> float:
    """How far [N m] the commands (before the actuator's saturation) went past the limits."""
    c = ctrl.controller
    return float(max(np.max(cmd - c.torque_max), np.max(c.torque_min - cmd)))


def test_speed_factor_one_is_bit_identical(paper_robot) -> None:  # type: ignore[no-untyped-def]
    """An operator who keeps f* = 1 (set before the motion and at two ticks of it) changes
    nothing: the torques of the whole closed-loop run equal those of the run without the
    factor, bit for bit; f* = 0.999 does change them (the factor acts)."""
    ctrl = loop_controller(Task(paper_robot, np.zeros(2), GOAL))
    ones = [(t, lambda c: c.set_speed_factor(1.0)) for t in (0.0, 0.1, 0.3)]
    plain = _drive(ctrl, paper_robot, 0.6)
    kept = _drive(ctrl, paper_robot, 0.6, ones)
    assert np.array_equal(plain["cmd"], kept["cmd"]) and np.array_equal(plain["q"], kept["q"])
    assert kept["f"].min() == kept["f"].max() == 1.0
    slower = _drive(ctrl, paper_robot, 0.6, [(0.1, lambda c: c.set_speed_factor(0.999))])
    assert not np.array_equal(plain["cmd"], slower["cmd"])


@pytest.mark.parametrize(
    ("plan", "scheme"),
    [("line_plan", "time_scaling"), ("bang_bang", "time_scaling"), ("line_plan", "tracking")],
)
def test_a_pause_holds_the_arm_on_its_path_and_resumes(paper_robot, plan: str, scheme: str) -> None:  # type: ignore[no-untyped-def]
    """f* = 0 at t1 = 0.4 t_f, f* = 1 at t2 = t1 + 0.5 s, on the true arm (1 kHz): the defaults'
    phase-plane plan (sampled in Python) and the paper's bang-bang plan (sampled in the kernel)
    with time scaling, and the defaults with plain tracking.
    f follows at its rate limit; the reference's velocity never jumps (between two ticks it
    changes by no more than the run without the pause's largest change, × 1.1); with time
    scaling the commands stay inside the torque limits (1e-9 N m; tracking has no such bound:
    the actuator clips); the arm is at rest (< 0.02 rad/s) and the
    reference moves by less than 1e-3 rad (c's last return to 1) in the last 0.15 s of the
    pause — the wall clock passes t_f during it, and with the arrival parts' t_f on the wall
    clock the braking law moved the defaults' reference by 0.10 rad there — the state "moving"
    all along (a paused arm is not settling); the plan's clock τ
    ends behind the wall clock by exactly the pause (∫ (1 − f) dt = t2 − t1 for two full
    ramps); with the defaults the arm then arrives, its
    time to goal longer by the pause to within [−10 ms, 2/r], the two ramps' length (measured:
    time scaling 0.21 s, tracking 0.08 s, 2/r = 0.22 s; 0.17 and 0.04 s on the nominal rows
    alone, whose faster plan c had already stretched)."""
    from timescale.sim.result import time_to_goal

    make = Task if plan == "line_plan" else Task.paper_defaults
    ctrl = loop_controller(make(paper_robot, np.zeros(2), GOAL), scheme)
    t_f = ctrl.controller.plan.duration
    t1 = round(0.4 * t_f, 3)
    t2 = t1 + 0.5
    events = [(t1, lambda c: c.set_speed_factor(0.0)), (t2, lambda c: c.set_speed_factor(1.0))]
    plain = _drive(ctrl, paper_robot, 1.5)
    paused = _drive(ctrl, paper_robot, 2.0, events)
    r = ctrl.speed_factor_rate
    f, t = paused["f"], paused["t"]
    assert np.all(np.abs(np.diff(f)) <= r * PERIOD * (1 + 1e-9))  # the rate limit
    assert f[t < t1].min() == 1.0 and np.all(f[(t >= t1 + 1 / r) & (t < t2)] == 0.0)
    assert np.all(f[t >= t2 + 1 / r] == 1.0)
    jump = np.max(np.abs(np.diff(paused["vd"], axis=0)))
    assert jump <= 1.1 * np.max(np.abs(np.diff(plain["vd"], axis=0)))
    if scheme == "time_scaling":
        assert _beyond(ctrl, paused["cmd"]) <= 1e-9
    hold = (t >= t2 - 0.15) & (t < t2)
    assert np.max(np.abs(paused["v"][hold])) < 0.02
    assert np.ptp(paused["qd"][hold], axis=0).max() < 1e-3
    assert all(s == "moving" for s, x in zip(paused["state"], t, strict=True) if x < t2)
    assert t[-1] - ctrl.plan_time == pytest.approx(t2 - t1, abs=1e-9)
    if plan == "line_plan":
        assert paused["state"][-1] == "arrived"
        before = time_to_goal(plain["t"], plain["q"], ctrl.goal, ctrl.goal_tol)
        after = time_to_goal(t, paused["q"], ctrl.goal, ctrl.goal_tol)
        assert before is not None and after is not None
        assert -0.01 <= after - before - (t2 - t1) <= 2.0 / r


def test_cancel_brakes_along_the_path_and_holds(paper_robot) -> None:  # type: ignore[no-untyped-def]
    """``cancel()`` at 0.4 t_f (the defaults, 1 kHz, the true arm): "moving", then "stopping",
    then "cancelled" for good; the commands inside the torque limits; the arm stays on the
    line to the goal and never moves back along it by more than the run's peak tracking error,
    the reference not at all; it holds, at rest, a point of the path short of the goal, and
    ``update`` keeps holding it; ``set_speed_factor`` is then refused. ``cancel(decelerate=
    False)`` holds the reference's point at once: stopped sooner, held likewise."""
    ctrl = loop_controller(Task(paper_robot, np.zeros(2), GOAL))
    t_c = round(0.4 * ctrl.controller.plan.duration, 3)
    run = _drive(ctrl, paper_robot, 1.2, [(t_c, lambda c: c.cancel())])
    states = [s for i, s in enumerate(run["state"]) if i == 0 or s != run["state"][i - 1]]
    assert states == ["moving", "stopping", "cancelled"]
    assert _beyond(ctrl, run["cmd"]) <= 1e-9
    u = GOAL / np.linalg.norm(GOAL)
    along = run["q"] @ u
    off = np.max(np.abs(run["q"] - np.outer(along, u)))
    assert off <= np.max(np.abs(run["qd"] - run["q"]))
    ref = run["qd"] @ u
    assert np.max(np.maximum.accumulate(ref) - ref) <= 1e-9  # the reference never goes back
    assert np.max(np.maximum.accumulate(along) - along) <= np.max(np.abs(run["qd"] - run["q"]))
    held = run["q"][-1].copy()
    assert np.max(np.abs(run["v"][-1])) < 1e-2 and 0.1 < held @ u < 0.9 * GOAL @ u
    q, v = held.copy(), np.zeros(2)
    for k in range(200):  # update after cancel holds
        tau = ctrl.update(1.2 + k * PERIOD, PERIOD, q, v)
        assert ctrl.state == "cancelled" and np.all(np.isfinite(tau))
    assert np.max(np.abs(ctrl.desired[0] - held)) <= ctrl.goal_tol
    with pytest.raises(ConfigurationError, match="cancelled .* activate it again"):
        ctrl.set_speed_factor(1.0)
    hard = _drive(ctrl, paper_robot, 1.2, [(t_c, lambda c: c.cancel(decelerate=False))])
    assert hard["state"][-1] == "cancelled" and np.max(np.abs(hard["v"][-1])) < 1e-2
    assert hard["q"][-1] @ u < held @ u  # f = 0 at once: stopped sooner


def test_speed_factor_bad_input_is_refused(paper_robot) -> None:  # type: ignore[no-untyped-def]
    """One-line ConfigurationErrors naming the value: a factor outside [0, 1], NaN, inf or not
    a number; a factor or a cancel before activate or after deactivate (and ``update`` after
    deactivate refuses); a factor for Dahl–Nielsen, whose reference does not run on the plan's
    clock; a rate limit ≤ 0 is a SettingsError."""
    task = Task(paper_robot, np.zeros(2), GOAL)
    ctrl = loop_controller(task)
    q = np.zeros(2)
    with pytest.raises(ConfigurationError, match="inactive"):
        ctrl.set_speed_factor(0.5)
    ctrl.activate(0.0, q, q)
    for bad in (1.5, -0.1, math.nan, math.inf, -math.inf, "0.5", None, True):
        with pytest.raises(
            ConfigurationError, match=r"speed_factor: must be a finite number in \[0, 1\]"
        ) as err:
            ctrl.set_speed_factor(bad)  # type: ignore[arg-type]
        assert "\n" not in str(err.value) and f"got {bad}" in str(err.value)
    ctrl.set_speed_factor(0)  # the ends are fine, ints too
    ctrl.set_speed_factor(np.float64(1.0))
    ctrl.deactivate()
    for call in (lambda: ctrl.set_speed_factor(0.5), lambda: ctrl.cancel()):
        with pytest.raises(ConfigurationError, match="deactivated: activate it again"):
            call()
    with pytest.raises(ConfigurationError, match="deactivated: activate it again"):
        ctrl.update(0.1, PERIOD, q, q)
    dn = LoopController(task.controller("dahl_nielsen"))
    dn.activate(0.0, q, q)
    with pytest.raises(ConfigurationError, match="dahl_nielsen does not run on the plan's clock"):
        dn.set_speed_factor(0.5)
    for rate in (0.0, -1.0, math.nan, math.inf):
        with pytest.raises(SettingsError, match="speed_factor_rate: must be positive"):
            LoopController(ctrl.controller, speed_factor_rate=rate)


def test_update_with_a_speed_factor_allocates_nothing_of_its_own(paper_robot) -> None:  # type: ignore[no-untyped-def]
    """With f = 0.5 (the plan on the warped clock), 900 steady-state updates: with the law
    replaced by one that allocates nothing, no more memory held, even for an instant, than by
    as many calls of the compiled plan clock alone (kernels.clock_update, the one call the
    factor adds: its argument tuple, freed at once); with the real law (the plan sampled on the clock in
    Python), no block left behind by the updates under the loop's code (to a few floats)."""
    ctrl, args = _settled(paper_robot)
    ctrl.set_speed_factor(0.5)
    for a in args[:100]:  # f reaches 0.5 within 0.5 / r = 45 ms
        ctrl.update(*a)
    assert ctrl.speed_factor == 0.5 and ctrl.plan_time < args[99][0]
    tracemalloc.start(25)
    try:
        for a in args[100:110]:  # what the updates replace is then traced too
            ctrl.update(*a)
        before = tracemalloc.take_snapshot()
        for a in args[110:]:
            ctrl.update(*a)
        after = tracemalloc.take_snapshot()
    finally:
        tracemalloc.stop()
    mine = [tracemalloc.Filter(True, LoopController.update.__code__.co_filename, all_frames=True)]
    grown = after.filter_traces(mine).compare_to(before.filter_traces(mine), "traceback")
    # a few floats the controller keeps (f, τ) come from CPython's free list or from malloc,
    # so tracemalloc may see ±a few of them; a block left by every update would be 790
    assert abs(sum(d.count_diff for d in grown)) <= 4, [
        "\n".join(d.traceback.format()) for d in grown if d.count_diff
    ]
    held = np.array([1.0, -1.0])
    ctrl.controller.torque = lambda t, q, v: held  # type: ignore[method-assign]

    clock, PS = ctrl._clock_update, ctrl.controller.fast().PS

    def clock_alone(time: float, period: float, q: np.ndarray, v: np.ndarray) -> None:
        clock(PS, time)  # the compiled clock's call: its argument tuple, as the law's call

    later = [(t + 2.0, p, q, v) for t, p, q, v in args[100:]]
    for a in later[:10]:
        ctrl.update(*a)
    assert ctrl.speed_factor == 0.5
    idle = _traced_peak(clock_alone, later[10:])
    assert _traced_peak(ctrl.update, later[10:]) <= idle


def test_drive_loop_with_a_pause(paper_robot) -> None:  # type: ignore[no-untyped-def]
    """The bench's loop driver with an operator's pause (f* = 0 at 0.17 s, 1 at 0.57 s; the
    defaults on the paper's arm, fixed period): the arm arrives as without it, later by the
    pause to within [−10, +200] ms, at rest (< 0.02 rad/s) over the pause's last 0.1 s."""
    ctrl = loop_controller(Task(paper_robot, np.zeros(2), GOAL))
    plant = PinocchioPlant(paper_robot)
    fixed = drive_loop(ctrl, plant, np.zeros(2), 1.2)
    held = drive_loop(ctrl, plant, np.zeros(2), 1.6, pause=(0.17, 0.57))
    assert fixed.state == held.state == "arrived" and held.pause == (0.17, 0.57)
    assert fixed.time_to_goal is not None and held.time_to_goal is not None
    assert -0.01 <= held.time_to_goal - fixed.time_to_goal - 0.4 <= 0.2
    assert held.pause_speed is not None and 0.0 <= held.pause_speed < 0.02  # 0: stuck (Coulomb)
    assert fixed.pause is None and fixed.pause_speed is None


def test_retarget_mid_motion_continues_the_reference_and_arrives(paper_robot) -> None:  # type: ignore[no-untyped-def]
    """retarget(goal) at any update: the new plan starts from the reference's state, so the
    reference's position and velocity do not jump (≤ 1e-9: the moving start's path leaves q_d
    along q̇_d, its plan starts at ṡ = |q̇_d|), the reference stays within the velocity limits,
    the arm arrives at the new goal, and the retarget is recorded; every scheme."""
    new_goal = np.array([-0.3, 0.6])
    for scheme in ("time_scaling", "tracking", "dahl_nielsen"):
        task = Task(paper_robot, np.zeros(2), GOAL, rate=1000.0)
        ctrl = LoopController.for_task(task, scheme)
        jumps: list[float] = []

        def retarget(c: LoopController, jumps: list[float] = jumps) -> None:
            q_a, v_a = c.desired
            assert np.any(v_a != 0.0)  # mid-motion
            c.retarget(new_goal)
            q_b, v_b = c.desired
            jumps.extend([float(np.max(np.abs(q_b - q_a))), float(np.max(np.abs(v_b - v_a)))])

        rec = _drive(ctrl, paper_robot, 2.0, events=[(0.15, retarget)])
        assert max(jumps) <= 1e-9, (scheme, jumps)
        assert rec["state"][-1] == "arrived", scheme
        assert float(np.max(np.abs(rec["q"][-1] - new_goal))) <= task.goal_tol
        vmax = paper_robot.velocity_max
        assert float(np.max(np.abs(rec["vd"]) / vmax)) <= 1.0 + 1e-4, scheme
        (record,) = ctrl.retargets
        assert record["time"] == pytest.approx(0.149, abs=1e-12)
        assert record["goal"] == new_goal.tolist() and record["t_final"] > 0


def test_retarget_bad_input_is_refused(paper_robot) -> None:  # type: ignore[no-untyped-def]
    """One line each: before the first update, a goal outside the joint limits (naming the
    joint), while a speed factor acts, after cancel, a controller not built from a task."""
    task = Task(paper_robot, np.zeros(2), GOAL, rate=1000.0)
    ctrl = LoopController.for_task(task)
    ctrl.activate(0.0, np.zeros(2), np.zeros(2))
    with pytest.raises(ConfigurationError, match="update at least once"):
        ctrl.retarget(np.zeros(2))
    ctrl.update(0.0, PERIOD, np.zeros(2), np.zeros(2))
    with pytest.raises(ConfigurationError, match="joint 'joint1'.*outside the joint limits"):
        ctrl.retarget(np.array([4.0, 0.0]))
    ctrl.set_speed_factor(0.5)
    with pytest.raises(ConfigurationError, match="while an external speed factor acts"):
        ctrl.retarget(np.zeros(2))
    ctrl.cancel()
    with pytest.raises(ConfigurationError, match="cancelled"):
        ctrl.retarget(np.zeros(2))
    bare = LoopController(task.controller())
    bare.activate(0.0, np.zeros(2), np.zeros(2))
    bare.update(0.0, PERIOD, np.zeros(2), np.zeros(2))
    with pytest.raises(ConfigurationError, match="built by for_task"):
        bare.retarget(np.zeros(2))


def _midway(ctrl: LoopController, ticks: int) -> tuple[np.ndarray, np.ndarray]:
    """``ctrl`` activated at rest at 0 and updated ``ticks`` times with its own reference as
    the measurement (an arm that tracks exactly); the reference (q_d, q̇_d) then."""
    n = ctrl.n
    ctrl.activate(0.0, np.zeros(n), np.zeros(n))
    q, v = np.zeros(n), np.zeros(n)
    for k in range(ticks):
        ctrl.update(k * PERIOD, PERIOD, q, v)
        q, v = ctrl.desired
    return ctrl.desired


def test_retarget_replans_the_goal_part_and_keeps_the_loop(paper_robot) -> None:  # type: ignore[no-untyped-def]
    """A retarget re-plans with setup's own per-goal functions and keeps the per-arm part: on
    the task's grid (N = 1000) the new plan is the one ``Task(start=q_d, start_velocity=q̇_d,
    goal=…)`` with the loop's m̂ and gains plans, bit for bit; on RETARGET_GRID its t_f is at
    most 1e-3 longer (phase-plane convergence, N⁻²; the README's measurement); the gains (α
    too) and m̂ stay the loop's, though a fresh task from that state would choose others."""
    from timescale.experiment import RETARGET_GRID, Replanner
    from timescale.plan.optimum import DEFAULT_GRID

    new_goal = np.array([-0.3, 0.6])
    task = Task(paper_robot, np.zeros(2), GOAL, rate=1000.0)
    ctrl = LoopController.for_task(task)
    q_d, v_d = _midway(ctrl, 150)
    before = ctrl.controller
    ctrl.retarget(new_goal)
    after = ctrl.controller
    for name in ("kp", "kv", "kpc", "kvc", "alpha"):
        assert np.array_equal(getattr(after.gains, name), getattr(before.gains, name)), name
    assert np.array_equal(after.plan.m_hat, before.plan.m_hat)
    fresh = Task(paper_robot, q_d, new_goal, start_velocity=v_d, rate=1000.0).controller()
    assert not np.array_equal(fresh.gains.kp, before.gains.kp)  # the check above has teeth
    kept = dict(nominal_inertia=before.plan.m_hat, gains=before.gains)
    ref = Task(paper_robot, q_d, new_goal, start_velocity=v_d, rate=1000.0, **kept).controller()
    replan = ctrl._replan
    assert isinstance(replan, Replanner) and replan.grid == RETARGET_GRID < DEFAULT_GRID
    fine = Replanner(replan.task, replan.arm, replan.controller, DEFAULT_GRID)(q_d, v_d, new_goal)
    for name in ("t", "s", "sd", "sdd"):
        assert np.array_equal(getattr(fine.plan, name), getattr(ref.plan, name)), name
    ratio = after.plan.duration / ref.plan.duration
    assert 1.0 <= ratio <= 1.0 + 1e-3, ratio
    assert np.array_equal(after.plan.path(after.plan.path.s0), q_d)


def test_retarget_along_waypoints_continues_the_reference() -> None:
    """On UR5 mid-motion, a retarget through 3 via points to a goal (the benchmark's
    5-waypoint case): the reference's position and velocity do not jump (≤ 1e-9), the new
    path passes within max_deviation of each via point and ends at the goal, and its t_f on
    RETARGET_GRID is within 1e-2 of the fine grid's (a blend's many stretches, 8 segments each)."""
    from timescale.experiment import Replanner
    from timescale.plan.optimum import DEFAULT_GRID
    from timescale.studies.bench.loop import RETARGET_GOAL, RETARGET_VIA, _case_task

    task, _ = _case_task("ur5")
    ctrl = LoopController.for_task(task)
    q_a, v_a = _midway(ctrl, 300)
    ctrl.retarget(RETARGET_GOAL, via=RETARGET_VIA)
    q_b, v_b = ctrl.desired
    assert max(float(np.max(np.abs(q_b - q_a))), float(np.max(np.abs(v_b - v_a)))) <= 1e-9
    path = ctrl.controller.plan.path
    s = np.linspace(path.s0, path.sf, 4001)
    points = path(s)
    assert float(np.max(np.abs(points[-1] - RETARGET_GOAL))) <= 1e-12
    for via in RETARGET_VIA:  # within 1e-5 of the closest of 4001 samples
        closest = float(np.min(np.linalg.norm(points - via, axis=1)))
        assert closest <= task.max_deviation + 1e-5
    replan = ctrl._replan
    assert isinstance(replan, Replanner)
    fine = Replanner(replan.task, replan.arm, replan.controller, DEFAULT_GRID)
    ref = fine(q_a, v_a, RETARGET_GOAL, RETARGET_VIA)
    ratio = ctrl.controller.plan.duration / ref.plan.duration
    assert 1.0 <= ratio <= 1.0 + 1e-2, ratio


def test_retarget_cost_reports_both_cases() -> None:
    """The benchmark's retarget cost (``timescale bench --only loop``) on UR5 with one timed
    retarget per case: a line (2 waypoints) and a 5-waypoint path, each with a positive median
    (no time is asserted), a new t_f per retarget, the coarse grid's t_f within 1 % of the
    fine one's and the reference's jump ≤ 1e-9; the text names both cases beside one RNEA."""
    from timescale.studies.bench.loop import _format_retarget, retarget_cost

    doc = retarget_cost("ur5", repeats=1)
    assert doc["robot"] == "ur5" and len(doc["times"]) == 2
    for case, waypoints in (("line", 2), ("path", 5)):
        c = doc[case]
        assert c["waypoints"] == waypoints and c["median_ms"] > 0 and c["max_ms"] >= c["median_ms"]
        assert c["cpu_ms"] > 0 and c["fine_grid"] > c["grid"] and abs(c["grid_cost"]) <= 1e-2
        assert len(c["t_final"]) == 1 and c["t_final"][0] > 0
        assert c["jump"] <= 1e-9
        c["over_rnea"] = 1.0
    text = "\n".join(_format_retarget(doc))
    assert "a line" in text and "a 5-waypoint path" in text and "× one RNEA" in text
