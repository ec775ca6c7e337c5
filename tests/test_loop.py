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
from timescale.exceptions import ConfigurationError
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
    """With the real law (the defaults, compiled where Numba is installed), 1000 steady-state
    updates leave no block allocated under the loop's code, its call of the law included (tracemalloc snapshots, every frame of
    the allocation's traceback looked at), and every update returns the same array."""
    ctrl, args = _settled(paper_robot)
    first = ctrl.update(*args[0])
    tracemalloc.start(25)
    try:
        for a in args[1:10]:  # what the updates replace is then traced too
            ctrl.update(*a)
        before = tracemalloc.take_snapshot()
        for a in args[10:]:
            out = ctrl.update(*a)
        after = tracemalloc.take_snapshot()
    finally:
        tracemalloc.stop()
    mine = [tracemalloc.Filter(True, LoopController.update.__code__.co_filename, all_frames=True)]
    grown = [
        d for d in after.filter_traces(mine).compare_to(before.filter_traces(mine), "traceback")
    ]
    assert sum(d.count_diff for d in grown) == 0, [
        "\n".join(d.traceback.format()) for d in grown if d.count_diff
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
