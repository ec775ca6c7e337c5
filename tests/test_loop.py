"""Tests of timescale.control.loop.LoopController, the controller a robot's loop drives: on the
true arm (the Pinocchio plant, stepped by hand as a robot would be), a loop whose period jitters
by ±20 % and misses 1 % of its ticks arrives as the fixed-period loop does, with a peak error
within 10 % of it; the states and the speed-scaling factor it reports; bad input refused."""

from __future__ import annotations

import math

import numpy as np
import pytest

from timescale.exceptions import ConfigurationError
from timescale.experiment import Task, loop_controller
from timescale.sim.plant import PinocchioPlant

GOAL = np.array([math.pi / 4, math.pi / 4])
PERIOD = 1e-3  # 1 kHz
SUBSTEP = 1e-4  # the arm's own integration inside a period [s]


def _drive(paper_robot, jitter: float, missed: float, seed: int = 0):  # type: ignore[no-untyped-def]
    """Run the defaults' time-scaling controller on the paper's arm for 1.2 s from rest,
    periods drawn uniformly in [(1 − jitter) T, (1 + jitter) T], a tick missed (the torque held
    over two periods, the next update seeing their sum) with probability ``missed``."""
    rng = np.random.default_rng(seed)
    task = Task(paper_robot, np.zeros(2), GOAL, goal_tol=1e-3)
    ctrl = loop_controller(task)
    plant = PinocchioPlant(paper_robot)
    q, v = np.zeros(2), np.zeros(2)
    ctrl.activate(0.0, q, v)
    t, last, peak = 0.0, 0.0, 0.0
    states, cs = [], []
    tau = ctrl.update(0.0, PERIOD, q, v)
    while t < 1.2:
        dt = PERIOD * (1.0 + jitter * rng.uniform(-1.0, 1.0))
        if rng.uniform() < missed:
            dt += PERIOD * (1.0 + jitter * rng.uniform(-1.0, 1.0))
        steps = max(1, math.ceil(dt / SUBSTEP - 1e-9))
        for _ in range(steps):
            q, v = plant.step(q, v, tau, dt / steps)
        t += dt
        tau = ctrl.update(t, t - last, q, v)
        last = t
        peak = max(peak, float(np.max(np.abs(ctrl.error))))
        states.append(ctrl.state)
        cs.append(ctrl.speed_scaling_factor)
    return ctrl, q, v, peak, states, np.array(cs)


def test_a_jittered_loop_arrives_as_the_fixed_one(paper_robot) -> None:  # type: ignore[no-untyped-def]
    """±20 % period jitter and 1 % missed ticks: the arm arrives (within 1e-3 rad of the goal
    and at rest, state "arrived") as with the fixed period, its peak tracking error within 10 %
    of the fixed-period run's; the states go moving → settling/arrived, and c starts at 1."""
    fixed, q_f, _, peak_f, states_f, cs_f = _drive(paper_robot, 0.0, 0.0)
    jit, q_j, v_j, peak_j, states_j, _ = _drive(paper_robot, 0.2, 0.01)
    assert fixed.state == jit.state == "arrived"
    assert np.max(np.abs(q_j - GOAL)) <= 1e-3 and np.max(np.abs(v_j)) <= 1e-2
    assert abs(peak_j - peak_f) <= 0.1 * peak_f
    assert states_f[0] == "moving" and "moving" not in states_f[-100:]
    assert cs_f[0] == pytest.approx(1.0, abs=1e-3) and np.all(np.isfinite(cs_f))


def test_lifecycle_and_bad_input_are_refused(paper_robot) -> None:  # type: ignore[no-untyped-def]
    task = Task(paper_robot, np.zeros(2), GOAL)
    ctrl = loop_controller(task)
    q = np.zeros(2)
    with pytest.raises(ConfigurationError, match="inactive"):
        ctrl.update(0.0, PERIOD, q, q)
    ctrl.activate(0.0, q, q)
    for period in (0.0, -1e-3, math.nan, math.inf):
        with pytest.raises(ConfigurationError, match="period"):
            ctrl.update(0.0, period, q, q)
    with pytest.raises(ConfigurationError, match="expected 2 values"):
        ctrl.update(0.0, PERIOD, np.zeros(3), q)
    ctrl.update(0.01, PERIOD, q, q)
    with pytest.raises(ConfigurationError, match="never go back"):
        ctrl.update(0.005, PERIOD, q, q)
    ctrl.deactivate()
    with pytest.raises(ConfigurationError, match="inactive"):
        ctrl.update(0.02, PERIOD, q, q)
