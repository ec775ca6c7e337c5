"""Tests of a task's set-up (timescale.experiment.preparation): validation of the task before any
simulation, and the plans the schemes follow under ``plan="optimum"``."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from timescale.exceptions import SettingsError, TimescaleError
from timescale.experiment import (
    Task,
    run,
)
from timescale.model.robot import Robot


@pytest.mark.parametrize(
    ("change", "match"),
    [
        ({"schemes": ("time_scaling", "magic")}, "scheme"),
        ({"model": "psychic"}, "model"),
        ({"goal_tol": 0.0}, "goal_tol"),
        ({"goal_tol": math.nan}, "goal_tol"),
        ({"duration": 0.2}, "duration"),
        ({"duration": -1.0}, "duration"),
        ({"goal": np.array([0.1, 0.2, 0.3])}, "goal"),
        ({"s0": 0.0}, "s0"),
        ({"nominal_inertia": np.array([2.0, -0.1])}, "nominal_inertia"),
    ],
)
def test_bad_tasks_raise_one_line_timescale_errors(
    short_task: Callable[..., Task], paper_robot: Robot, change: dict[str, Any], match: str
) -> None:
    """Every bad setting raises a TimescaleError whose one-line message names it; a duration
    shorter than t_f = 0.37 s is refused."""
    with pytest.raises(TimescaleError, match=match) as info:
        run(short_task(paper_robot, **change))
    assert "\n" not in str(info.value)


def test_plan_optimum_follows_the_exact_model_optimum_and_arrives() -> None:
    """Task(plan="optimum"): tracking and time scaling follow the exact-model optimum of the
    same line with optimum_margin (2 %) of the torque the statics leave kept for feedback
    (their t_final is time_optimal_line's with torque_margin = 0.02, whose rows
    test_optimum checks against the Appendix's dynamics), while the controllers keep the full limits;
    Dahl–Nielsen's velocity profile (42) is read off that optimum too; ``Report.plan``
    is the optimum they followed and ``Report.nominal_plan`` the nominal plan; with the full
    model and arrival the time-scaling arm reaches the 1e-4 rad band with no torque over a
    limit."""
    from timescale.control.arrival import Arrival
    from timescale.plan.optimum import time_optimal_line
    from timescale.studies.paper import paper_task

    base = paper_task()
    task = dataclasses.replace(base, model="full", arrival=Arrival(), plan="optimum")
    assert task.optimum_margin == 0.02
    report = run(task)
    robot = base.robot
    optimum = time_optimal_line(robot, base.start, base.goal)
    kept = time_optimal_line(robot, base.start, base.goal, torque_margin=0.02)
    ts = report.results["time_scaling"]
    assert ts.t_final == pytest.approx(kept.duration, rel=1e-9)
    # less torque, a slower optimum: +1.07 % here (2 % off the whole limit took +2.4 %, where
    # gravity and Coulomb friction take up to 36.5 of joint 1's 45 N m)
    assert optimum.duration < kept.duration < 1.02 * optimum.duration
    assert report.results["tracking"].t_final == pytest.approx(kept.duration, rel=1e-9)
    np.testing.assert_array_equal(ts.torque_max, robot.torque_max)
    np.testing.assert_array_equal(ts.torque_min, robot.torque_min)
    exact = run(dataclasses.replace(task, schemes=("time_scaling",), optimum_margin=0.0))
    assert exact.results["time_scaling"].t_final == pytest.approx(optimum.duration, rel=1e-9)
    assert report.results["dahl_nielsen"].t_final == pytest.approx(kept.duration, rel=1e-9)
    # Report.plan is the plan the controllers followed; the nominal plan stays reachable
    assert report.plan is report.plans["time_scaling"] is report.plans["tracking"]
    assert report.plan.duration == pytest.approx(kept.duration, rel=1e-9)
    assert report.plans["dahl_nielsen"] is report.plan
    assert report.summary["plan_followed_t_final"] == report.plan.duration
    assert np.all(ts.tau <= ts.torque_max + 1e-9) and np.all(ts.tau >= ts.torque_min - 1e-9)
    assert ts.time_to_goal(1e-4) is not None
    assert report.summary["plan_source"] == "optimum"


def test_unknown_plan_is_refused() -> None:
    """A plan other than nominal/optimum raises SettingsError naming it."""
    from timescale.studies.paper import paper_task

    with pytest.raises(SettingsError, match="plan"):
        run(dataclasses.replace(paper_task(), plan="fastest"))
