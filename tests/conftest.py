"""Shared fixtures: the paper's arm, path and plan (Section 6), cached paper simulations, and
loaders for other arms that skip when example-robot-data does not provide them."""

from __future__ import annotations

import math
from collections.abc import Callable
from functools import cache

import numpy as np
import pytest

from timescale.control import SCHEMES, Controller, Gains
from timescale.exceptions import RobotLoadError, UnknownRobotError
from timescale.experiment import Report, run
from timescale.model.nominal import Diagonal
from timescale.model.robot import Robot, load_robot
from timescale.plan.bang_bang import BangBangPlan, plan_bang_bang
from timescale.plan.path import LinePath
from timescale.sim.result import SimulationResult
from timescale.sim.simulator import simulate
from timescale.studies.paper import paper_task

#: Section 6: m̂ [kg m^2], start and goal [rad], simulated time [s], g [m/s^2]
PAPER_M_HAT = np.array([2.0, 0.1])
PAPER_START = np.array([0.0, 0.0])
PAPER_GOAL = np.array([math.pi / 4, math.pi / 4])
PAPER_DURATION = 1.0
PAPER_GRAVITY = 9.8


@cache
def _paper_robot() -> Robot:
    return load_robot("two_link_direct_drive", gravity=PAPER_GRAVITY, geometry=False)


@cache
def _paper_plan() -> BangBangPlan:
    robot = _paper_robot()
    path = LinePath.between(PAPER_START, PAPER_GOAL)
    return plan_bang_bang(path, PAPER_M_HAT, robot.torque_min, robot.torque_max)


def make_paper_controller(scheme: str, plan: BangBangPlan | None = None) -> Controller:
    """The paper's controller of ``scheme``: diagonal nominal model, gains (37), k_vc = 100,
    k_pc = 2500, α = 5000, saturating at ±45, ±4 N m."""
    robot = _paper_robot()
    plan = _paper_plan() if plan is None else plan
    model = Diagonal(PAPER_M_HAT, plan.path.a)
    return SCHEMES[scheme](plan, Gains.paper(2), model, robot.torque_min, robot.torque_max)


@cache
def _paper_sim(scheme: str, dt: float, rate: float | None) -> SimulationResult:
    return simulate(_paper_robot(), make_paper_controller(scheme), PAPER_DURATION, dt=dt, rate=rate)


@pytest.fixture(scope="session")
def paper_robot() -> Robot:
    """The Appendix arm under g = 9.8 m/s² (the plant of Section 6)."""
    return _paper_robot()


@pytest.fixture(scope="session")
def paper_plan() -> BangBangPlan:
    """The time-optimal plan of Section 6: (0, 0) → (π/4, π/4), m̂ = (2, 0.1), ±45, ±4 N m."""
    return _paper_plan()


@pytest.fixture(scope="session")
def paper_controller() -> Callable[[str], Controller]:
    """A factory: scheme name -> a fresh controller of the paper's example."""
    return make_paper_controller


@pytest.fixture(scope="session")
def paper_sim() -> Callable[..., SimulationResult]:
    """``paper_sim(scheme, dt=1e-4, rate=None)``: the 1 s Section 6 simulation, cached per
    session (each is run once however many tests read it)."""

    def get(scheme: str, dt: float = 1e-4, rate: float | None = None) -> SimulationResult:
        return _paper_sim(scheme, dt, rate)

    return get


@cache
def _arm_or_none(name: str) -> Robot | None:
    try:
        return load_robot(name, geometry=False)
    except (UnknownRobotError, RobotLoadError):  # not installed: the test skips
        return None


@pytest.fixture(scope="session")
def arm() -> Callable[[str], Robot]:
    """``arm(name)``: a robot from example-robot-data (default joints, g = 9.81), or skip."""

    def get(name: str) -> Robot:
        robot = _arm_or_none(name)
        if robot is None:
            pytest.skip(f"robot '{name}' is not available")
        return robot

    return get


@pytest.fixture(scope="session")
def paper_report() -> Report:
    """``run(paper_task())``: the Section 6 reproduction as the CLI runs it (all three schemes,
    dt = 1e-4 s, 1 s), once per session."""
    return run(paper_task(_paper_robot()))
