"""Tests of the defaults a task gets through the set-up (timescale.experiment.defaults, as
``prepare`` and ``run`` apply them): m̂ from the Appendix's closed-form M, the bandwidth and arm
gain rules, the default duration. The other modules of the package have their own files:
test_task.py, test_statics.py, test_preparation.py, test_summary.py, test_experiment_path.py
(and test_defaults.py: the default rules on the arm matrix)."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest
import reference_two_link as ref

from timescale.experiment import (
    Task,
    default_duration,
    prepare,
    run,
)
from timescale.model.robot import Robot
from timescale.plan.bang_bang import plan_bang_bang
from timescale.plan.limits import Limits
from timescale.plan.path import LinePath

GOAL = np.array([math.pi / 4, math.pi / 4])


def test_default_nominal_inertia_and_gains(
    short_task: Callable[..., Task], paper_robot: Robot
) -> None:
    """Without m̂ or gains: m̂ = max diag M along the line (q2 ∈ [0, π/4] so M11 peaks at q2 = 0:
    m1 lc1² + m2 (l1 + lc2)² + I1 + I2; M22 = m2 lc2² + I2, Appendix); the "bandwidth" rule gives
    k_p = m̂ · 40², k_v = 2 m̂ · 40 (Gains.from_bandwidth)."""
    task = short_task(paper_robot, nominal_inertia=None, gains=None, gain_rule="bandwidth")
    plan, m_hat, gains = prepare(task)
    m11 = ref.M1 * ref.LC1**2 + ref.M2 * (ref.L1 + ref.LC2) ** 2 + ref.I1 + ref.I2
    m22 = ref.M2 * ref.LC2**2 + ref.I2
    np.testing.assert_allclose(m_hat, [m11, m22], rtol=1e-9)
    np.testing.assert_allclose(gains.kp, m_hat * 1600.0)
    np.testing.assert_allclose(gains.kv, m_hat * 80.0)
    np.testing.assert_allclose(plan.m_hat, m_hat)


def test_default_gains_follow_inertia_and_friction(
    short_task: Callable[..., Task], paper_robot: Robot
) -> None:
    """The default "arm" rule (Gains.for_arm) on the paper's arm, recomputed from the Appendix's
    closed forms: k_p,i = max(m̂_i ω², min(f_Ci / (0.5 goal_tol), τ_i^hold / goal_tol)) with
    τ_i^hold = τ_i^max − max_path |g_i| − f_Ci (symmetric limits) and ω = max(100, min(1000,
    66.4 / t_f)) for the t_f of the plan under the URDF's own limits (experiment.motion_omega);
    the friction floor (1.5e4 and 3.4e3 N m/rad) is capped by the actuator (8.50e3 and 4.75e2
    N m/rad, where a goal-band error would saturate the joint), and so is the bandwidth,
    ω_i ≤ max(40, sqrt(τ_i^hold / (m̂_i δ))): the actuator decides on both joints of this 0.43 s
    motion (ω = 158 rad/s would saturate them); k_v = 2 sqrt(k_p m̂) (critical damping)."""
    defaults = {"nominal_inertia": None, "gains": None, "gain_rule": "arm", "derived_limits": True}
    plan, m_hat, gains = prepare(short_task(paper_robot, **defaults))
    ss = np.linspace(0.0, 1.0, 21)
    g = np.array([ref.gravity_torque(s * GOAL, paper_robot.gravity) for s in ss])
    hold = ref.TAU_MAX - np.abs(g).max(axis=0) - ref.FC
    own = plan_bang_bang(plan.path, m_hat, Limits.from_robot(paper_robot))  # no derived limits
    omega = max(100.0, min(1000.0, 66.4 / own.duration))
    linear = np.minimum(omega, np.maximum(40.0, np.sqrt(hold / (m_hat * 1e-3))))
    capped = np.minimum(ref.FC / 0.5e-3, hold / 1e-3)
    expected = np.maximum(m_hat * linear**2, capped)
    np.testing.assert_allclose(gains.kp, expected, rtol=1e-9)
    np.testing.assert_allclose(gains.kv, 2.0 * np.sqrt(expected * m_hat), rtol=1e-12)
    np.testing.assert_allclose(gains.kp, hold / 1e-3, rtol=1e-9)  # the actuator decides
    assert np.all(m_hat * omega**2 > gains.kp)
    # a looser band lowers the floor below the cap on joint 1: f_C1 / (0.5 · 0.01) = 1500 N m/rad
    loose = prepare(short_task(paper_robot, **defaults, goal_tol=0.01))[2]
    w1 = min(omega, max(40.0, math.sqrt(hold[0] / (m_hat[0] * 0.01))))
    assert loose.kp[0] == pytest.approx(max(m_hat[0] * w1**2, ref.FC[0] / 0.005), rel=1e-12)


def test_default_duration_and_progress(short_task: Callable[..., Task], paper_robot: Robot) -> None:
    """duration None simulates max(1 s, 2.5 t_f): 1 s for the paper's t_f = 0.37 s, 2.5 t_f for a
    slow plan (t_f > 0.4 s); progress(scheme, fraction) reaches 1 for each scheme."""
    seen: dict[str, float] = {}
    report = run(
        short_task(paper_robot, schemes=("tracking", "time_scaling"), duration=None, dt=1e-3),
        progress=lambda s, f: seen.__setitem__(s, f),
    )
    assert seen == {"tracking": 1.0, "time_scaling": 1.0}
    assert report.results["tracking"].duration == pytest.approx(1.0)
    path = LinePath.between(np.zeros(2), GOAL)
    slow = plan_bang_bang(
        path, np.array([2.0, 0.1]), Limits.torque_only([-0.5, -0.05], [0.5, 0.05])
    )
    assert slow.duration > 0.4
    assert default_duration(slow) == pytest.approx(2.5 * slow.duration)
