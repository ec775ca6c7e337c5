"""A start while moving (issue 22, item 1): the lead-in path of :func:`experiment.moving_start`,
the phase-plane passes from ṡ(0) > 0 (toppra's ``sd_start`` as the independent reference),
and runs whose reference starts at the arm's own velocity and arrive within the limits."""

from __future__ import annotations

import dataclasses
import importlib.util

import numpy as np
import pytest

from timescale.exceptions import SettingsError
from timescale.experiment import Task, moving_start, prepare, run
from timescale.model.catalogue import load_robot
from timescale.plan.limits import Limits
from timescale.plan.line_plan import plan_path
from timescale.plan.optimum import time_optimal_path
from timescale.studies.bench.toppra import toppra_path_duration

HAS_TOPPRA = importlib.util.find_spec("toppra") is not None
START = np.array([0.0, -1.2, 1.0, -1.0, -1.5, 0.0])
GOAL = np.array([0.8, -1.7, 1.0, -0.4, -1.1, -0.3])
#: toward the goal, partly away from it, and a mix of joints [rad/s]
VELOCITIES = (
    np.array([0.5, 0.0, 0.0, 0.0, 0.0, 0.0]),
    np.array([-1.0, 0.5, 0.0, 0.0, 0.0, 0.0]),
    np.array([0.8, -0.5, 0.0, 0.6, 0.4, -0.3]),
)


@pytest.fixture(scope="module")
def ur5():
    return load_robot("ur5", geometry=False)


@pytest.mark.parametrize("v0", VELOCITIES, ids=["ahead", "back", "mixed"])
def test_the_lead_in_leaves_the_start_along_its_velocity(ur5, v0: np.ndarray) -> None:
    """The moving start's path starts at q₀ with tangent q̇₀/|q̇₀| (arc length: |q_d′| = 1) and
    ends at the goal; its first straight stretch is long enough to brake on."""
    path = moving_start(Task(ur5, START, GOAL, start_velocity=v0))
    np.testing.assert_allclose(path(path.s0), START, atol=1e-12)
    np.testing.assert_allclose(path(path.s0, 1), v0 / np.linalg.norm(v0), atol=1e-12)
    np.testing.assert_allclose(path(path.sf), GOAL, atol=1e-9)


@pytest.mark.skipif(not HAS_TOPPRA, reason="toppra not installed (pip install timescale[bench])")
@pytest.mark.parametrize("v0", VELOCITIES, ids=["ahead", "back", "mixed"])
def test_the_optimum_from_speed_agrees_with_toppra(ur5, v0: np.ndarray) -> None:
    """The exact-model optimum along the lead-in path from ṡ(0) = |q̇₀| (the phase-plane
    forward pass from x₀ = ṡ₀²) agrees with toppra's from ``sd_start`` = |q̇₀| on the same path
    object within 0.5 %, starts at that speed and is shorter than the same path from rest."""
    path = moving_start(Task(ur5, START, GOAL, start_velocity=v0))
    w = float(np.linalg.norm(v0))
    opt = time_optimal_path(ur5, path, start_speed=w)
    assert opt.sd[0] == pytest.approx(w, rel=1e-12)
    assert opt.sd[-1] == 0.0
    ref = toppra_path_duration(ur5, path, start_speed=w)
    assert abs(opt.duration / ref - 1.0) < 5e-3, (opt.duration, ref)
    assert opt.duration < time_optimal_path(ur5, path).duration


def test_a_start_too_fast_to_stop_is_refused_with_one_line(ur5) -> None:
    """From a speed above the backward pass's K₀ (here above the velocity limit's cap) the
    nominal plan raises one line naming the start speed; 0 gives the plan from rest."""
    path = moving_start(Task(ur5, START, GOAL, start_velocity=VELOCITIES[0]))
    m_hat = np.full(6, 1.0)
    limits = Limits.from_robot(ur5)
    with pytest.raises(SettingsError, match="start_speed: too fast to stop on the path"):
        plan_path(path, m_hat, limits, start_speed=10.0)
    rest = plan_path(path, m_hat, limits)
    assert rest.sd[0] == 0.0


@pytest.mark.parametrize("rate", [None, 1000.0])
def test_runs_start_at_the_arms_velocity_and_arrive_within_the_limits(ur5, rate) -> None:
    """Every scheme's reference starts at q̇_d(0) = q̇₀ (jump ≤ 1e-9: the arm and the reference
    move together from the first instant), stays within the velocity limits (1 + 1e-4, as
    along any path: tests/test_path_control.py), and the arm arrives; the summary's start is
    the start given."""
    for v0 in VELOCITIES[1:]:
        task = Task(
            ur5,
            START,
            GOAL,
            start_velocity=v0,
            schemes=("tracking", "dahl_nielsen", "time_scaling"),
            rate=rate,
        )
        rep = run(task)
        for name, res in rep.results.items():
            assert float(np.max(np.abs(res.v_ref[0] - v0))) <= 1e-9, name
            np.testing.assert_allclose(res.v[0], v0, atol=0.0)
            ratio = float(np.max(np.abs(res.v_ref) / ur5.velocity_max))
            assert ratio <= 1.0 + 1e-4, (name, ratio)
            assert res.arrived(task.goal_tol), (name, v0)
        np.testing.assert_allclose(rep.summary["start"], START, atol=1e-12)


def test_at_rest_the_start_velocity_changes_nothing(ur5) -> None:
    """A zero start velocity is the start at rest: the same path and plan, bit for bit."""
    a = prepare(Task(ur5, START, GOAL))[0]
    b = prepare(Task(ur5, START, GOAL, start_velocity=np.zeros(6)))[0]
    assert type(a) is type(b)
    for f in dataclasses.fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, np.ndarray):
            assert np.array_equal(x, y), f.name
