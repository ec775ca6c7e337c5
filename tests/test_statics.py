"""Tests of the statics along a path and the step checks (timescale.experiment.statics): the
gravity-margin check of assumption (3) against the Appendix's closed-form g(q), and the loop
rate sampled densely enough where an inertia collapses on the line."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest
import reference_two_link as ref

from timescale.control import Gains
from timescale.exceptions import InfeasibleError
from timescale.experiment import (
    Task,
    check_gravity_margin,
    prepare,
)
from timescale.model.robot import Robot
from timescale.plan.path import LinePath

GOAL = np.array([math.pi / 4, math.pi / 4])


def test_gravity_margin_assumption_3(short_task: Callable[..., Task], paper_robot: Robot) -> None:
    """Assumption (3), f_Ci + |g_i(q)| < τ_i^max along the path: with τ_1^max = 20 N m joint 1
    cannot hold the arm at q1 = π/4 (g_1 ≈ 21.5 N m by the Appendix, plus 7.5 N m Coulomb), so
    InfeasibleError names joint1; with the paper's ±45 N m the check passes; check_gravity=False
    skips it."""
    g_goal = ref.gravity_torque(GOAL)
    assert g_goal[0] + ref.FC[0] > 20.0
    weak = paper_robot.with_torque_limits(
        torque_min=-np.array([20.0, 4.0]), torque_max=np.array([20.0, 4.0])
    )
    path = LinePath.between(np.zeros(2), GOAL)
    with pytest.raises(InfeasibleError, match="joint1"):
        check_gravity_margin(weak, path)
    check_gravity_margin(paper_robot, path)
    plan, _, _ = prepare(short_task(weak, check_gravity=False))
    assert plan.duration > 0


def test_default_step_is_stable_where_an_inertia_collapses_on_the_line() -> None:
    """The default dt keeps RK4 stable for the closed loop's fastest mode along the whole line,
    checked against a dense reference (513 points): on gearbox_chain_5_seed2's matrix pair 0
    (seed 0) the base joint's inertia falls from 4.2 to 0.016 kg m^2 over a tenth of the line,
    which 5 points missed (the loop rate seen was 3.9e3 of 1.2e5 1/s: dt 12 × too coarse)."""
    from timescale.experiment import RK4_STABILITY, Task, loop_rate, setup
    from timescale.studies.bench.arms import _robot, draw_pairs

    name = "gearbox_chain_5_seed2"
    pair = next(p for p in draw_pairs(name, 3, 0, "loguniform") if p.draw == 0)
    robot = _robot(name)
    prepared = setup(Task(robot, np.array(pair.start), np.array(pair.goal)))
    g = prepared.gains
    viscous = Gains(g.kp, g.kv + np.maximum(robot.viscous, 0.0), g.kpc, g.kvc, g.alpha)
    dense = loop_rate(robot, prepared.plan.path, viscous, samples=513)
    assert loop_rate(robot, prepared.plan.path, viscous, samples=5) < 0.1 * dense  # the trap
    assert dense * prepared.dt <= RK4_STABILITY
