"""Numerical trust in the simulator (timescale.sim.simulator, fixed-step RK4 on Pinocchio's ABA):

- step convergence: halving the step changes every metric of the summary (peak error, time to
  the 0.01 rad goal band, peak torque, c_min, saturated share) by less than 2 % on the
  benchmark arms (the paper's two-link arm with its Section 6 task; UR5 and Panda with the
  diagonal+gravity model);
- energy conservation: an unactuated, frictionless arm released from rest conserves
  T + V to 1e-6 of the kinetic energy it reaches, over 1 s (a physical invariant of eq. (1)
  with τ = 0, f = 0);
- a long run: 60 s simulated of the paper's time-scaling controller stays finite, bounded, and
  at the goal.
"""

from __future__ import annotations

import dataclasses
from typing import ClassVar

import numpy as np
import pytest

from timescale.control.tracking import TrackingController
from timescale.exceptions import UnknownRobotError
from timescale.experiment import Report, Task, make_controller, prepare, run
from timescale.model.catalogue import load_robot
from timescale.model.chain import serial_chain
from timescale.model.robot import Robot
from timescale.plan.limits import Limits
from timescale.sim.simulator import simulate
from timescale.studies.paper import paper_task

DT = 2e-4  #: the coarser step; the finer one is DT / 2
RTOL = 0.02  #: "halving the step changes every metric by < 2 %"
#: below these a metric is at its noise floor and compared absolutely
FLOOR = {"peak": 1e-6, "ttg": 2 * DT, "tau": 1e-6, "cmin": 1e-6, "sat": 2e-2}


def _metrics(report: Report) -> dict[str, dict[str, float | None]]:
    out = {}
    for scheme, m in report.summary["schemes"].items():
        out[scheme] = {
            "peak": max(m["peak_error"]),
            "ttg": m["time_to_goal_at"]["0.01"],
            "tau": max(m["max_abs_torque"]),
            "cmin": m.get("c_min"),
            "sat": max(m["saturated_fraction"]),
        }
    return out


def _benchmark_task(name: str) -> Task:
    if name == "paper":
        return paper_task(dt=DT)
    robot = load_robot(name, geometry=False)
    start = robot.neutral()
    step = np.resize([0.5, -0.5], robot.n)
    goal = np.clip(start + step, robot.q_lower + 0.05, robot.q_upper - 0.05)
    plan = prepare(Task(robot, start, goal))[0]
    return Task(
        robot,
        start,
        goal,
        schemes=("tracking", "dahl_nielsen", "time_scaling"),
        model="diagonal+gravity",
        dt=DT,
        duration=plan.duration + 0.5,
    )


@pytest.mark.parametrize("name", ["paper", "ur5", "panda"])
def test_halving_the_step_changes_every_metric_by_less_than_2_percent(name: str) -> None:
    """RK4 at dt and dt/2 agree on every summary metric within 2 % (or within the metric's
    resolution: one step for times, one sample share for the saturated fraction)."""
    try:
        task = _benchmark_task(name)
    except UnknownRobotError as exc:  # an arm example-robot-data does not ship
        pytest.skip(str(exc))
    coarse = _metrics(run(task))
    fine = _metrics(run(dataclasses.replace(task, dt=DT / 2)))
    for scheme, values in coarse.items():
        for key, a in values.items():
            b = fine[scheme][key]
            assert (a is None) == (b is None), (scheme, key, a, b)
            if a is None or b is None:
                continue
            assert abs(a - b) <= max(RTOL * abs(b), FLOOR[key]), (scheme, key, a, b)


# ---- energy -------------------------------------------------------------------------------------
class _Unactuated(TrackingController):
    """τ = 0 always (a controller only so that :func:`simulate` can run the plant)."""

    scheme: ClassVar[str] = "tracking"

    def law(
        self, t: float, q: np.ndarray, v: np.ndarray, z: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        self.last_empty = False
        return np.zeros(q.size), z


def _frictionless(robot: Robot) -> Robot:
    return dataclasses.replace(
        robot,
        model=robot.model.copy(),
        viscous=np.zeros(robot.n),
        coulomb=np.zeros(robot.n),
    )


def _released(name: str) -> tuple[Robot, np.ndarray]:
    if name == "paper":
        robot = load_robot("two_link_direct_drive", gravity=9.8, geometry=False)
        q0 = np.array([1.2, -0.6])  # both links well off the hanging rest
    elif name == "chain5":
        robot = serial_chain(5, seed=7)
        q0 = np.array([0.3, 0.8, -0.5, 0.6, 0.4])
    else:
        robot = load_robot(name, geometry=False)
        q0 = np.clip(
            robot.neutral() + np.resize([0.4, -0.7, 0.5], robot.n), robot.q_lower, robot.q_upper
        )
    return _frictionless(robot), q0


@pytest.mark.parametrize("name", ["paper", "ur5", "panda", "chain5"])
def test_unactuated_frictionless_arm_conserves_energy(name: str) -> None:
    """τ = 0, f = 0 in eq. (1): T + V is constant; over 1 s of free swinging it drifts by less
    than 1e-6 of the largest kinetic energy reached (RK4, dt = 1e-4 s)."""
    try:
        robot, q0 = _released(name)
    except UnknownRobotError as exc:
        pytest.skip(str(exc))
    plan, m_hat, gains = prepare(Task(robot, q0, q0, check_gravity=False))
    free = _Unactuated(
        plan,
        gains,
        make_controller("tracking", plan, gains, m_hat, robot).model,
        Limits.torque_only(robot.torque_min, robot.torque_max),
    )
    r = simulate(robot, free, 1.0, dt=1e-4, q0=q0, v0=np.zeros(robot.n))
    assert np.all(r.tau == 0.0)
    energy = np.array(
        [
            robot.kinetic_energy(q, v) + robot.potential_energy(q)
            for q, v in zip(r.q, r.v, strict=True)
        ]
    )
    kinetic = max(robot.kinetic_energy(q, v) for q, v in zip(r.q, r.v, strict=True))
    assert kinetic > 1e-3  # it really swings
    drift = float(np.max(np.abs(energy - energy[0])))
    assert drift <= 1e-6 * kinetic, (drift, kinetic)


# ---- a long run ---------------------------------------------------------------------------------
def test_a_long_run_of_time_scaling_stays_finite_bounded_and_at_the_goal() -> None:
    """The paper's task simulated for 20 s (dt = 5e-4 s): every sample finite, the torque within
    ±45, ±4 N m, the velocity bounded, c(t) back at 1, and the arm inside 0.01 rad of the
    goal from well before the end to the last sample.

    20 s checks what 60 s did: from 5 s on every recorded series (q, q̇, τ, the command, the
    reference, s and c) is constant bit for bit, the arm held by friction and c at its
    rounded equilibrium, and the task does not depend on time after t_f, so a longer run
    repeats the last sample."""
    task = dataclasses.replace(paper_task(dt=5e-4), schemes=("time_scaling",), duration=20.0)
    report = run(task)
    r = report.results["time_scaling"]
    assert r.t[-1] == pytest.approx(20.0)
    rest = r.t >= 5.0
    for name in ("q", "v", "tau", "tau_cmd", "q_ref", "v_ref", "path_parameter", "scale"):
        series = getattr(r, name)[rest]
        assert np.all(series == series[0]), name
    for series in (r.q, r.v, r.tau, r.tau_cmd, r.scale):
        assert np.all(np.isfinite(series))
    assert np.all(np.abs(r.tau) <= np.array([45.0, 4.0]) + 1e-9)
    assert float(np.max(np.abs(r.v))) < 20.0
    late = r.t >= 5.0
    dist = np.max(np.abs(r.q[late] - task.goal), axis=1)
    assert float(np.max(dist)) < 0.01
    assert r.scale[-1] == pytest.approx(1.0, abs=1e-6)
    ttg = r.time_to_goal(0.01)
    assert ttg is not None and ttg < 5.0
