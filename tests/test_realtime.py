"""Tests of the sampled real-time controller (timescale.control.sampled) and of its exact zero-order-hold
update of the time-scaling internal feedback (33)–(35).

References: the matrix exponential (scipy.linalg.expm) of the linear c loop, constant-
acceleration kinematics for a saturated period, the paper's Section 6 error bounds, the
continuous-time simulation as the period shrinks, and a plant loop written here by hand.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pinocchio as pin
import pytest
from scipy.linalg import expm

from timescale.control import Controller, Gains, TimeScalingController
from timescale.control.sampled import SampledController
from timescale.exceptions import ConfigurationError, SettingsError
from timescale.model.nominal import Diagonal
from timescale.model.robot import Robot
from timescale.plan.bang_bang import BangBangPlan
from timescale.plan.limits import Limits
from timescale.sim.result import SimulationResult
from timescale.sim.simulator import simulate

#: Section 6.4: peak |e_p1|, |e_p2| [rad] of the time-scaling scheme
PAPER_PEAK = (0.01, 0.001)


def _ts(plan: BangBangPlan, robot: Robot, kpc: float = 2500.0, kvc: float = 100.0) -> Controller:
    gains = Gains(np.full(2, 4000.0), np.full(2, 10.0), kpc=kpc, kvc=kvc)
    model = Diagonal(np.array([2.0, 0.1]), plan.path.a)
    limits = Limits.torque_only(robot.torque_min, robot.torque_max)
    return TimeScalingController(plan, gains, model, limits)


@pytest.mark.parametrize("rate", [1000.0, 5000.0])
def test_sampled_paper_example_meets_section6_bounds(
    rate: float, paper_sim: Callable[..., SimulationResult]
) -> None:
    """Sampled at 1 kHz and 5 kHz with zero-order hold, the paper's example (time scaling, its
    gains and nominal model) still has peak path errors within 20 % of Section 6.4's 0.01 and
    0.001 rad, and never sends a torque outside ±45, ±4 N m."""
    res = paper_sim("time_scaling", rate=rate)
    peak = np.abs(res.error).max(axis=0)
    assert peak[0] <= 1.2 * PAPER_PEAK[0]
    assert peak[1] <= 1.2 * PAPER_PEAK[1]
    assert np.all(res.tau <= res.torque_max + 1e-12) and np.all(res.tau >= res.torque_min - 1e-12)


def test_sampled_converges_to_continuous_as_the_period_shrinks(
    paper_robot: Robot, paper_plan: BangBangPlan
) -> None:
    """The largest difference in q(t) between the sampled and the continuous run of the paper's
    example decreases as the period goes 2 → 1 → 0.5 → 0.25 ms, and at 0.25 ms it is below a
    quarter of the 2 ms one (zero-order hold is first order in the period)."""
    duration = 0.6
    cont = simulate(paper_robot, _ts(paper_plan, paper_robot), duration, dt=1e-4)
    diffs = []
    for period in (2e-3, 1e-3, 5e-4, 2.5e-4):
        res = simulate(
            paper_robot, _ts(paper_plan, paper_robot), duration, dt=1e-4, rate=1 / period
        )
        inside = res.t <= cont.t[-1]
        q_cont = np.column_stack([np.interp(res.t[inside], cont.t, cont.q[:, j]) for j in (0, 1)])
        diffs.append(float(np.max(np.abs(res.q[inside] - q_cont))))
    assert all(b < a for a, b in zip(diffs, diffs[1:], strict=False)), diffs
    assert diffs[-1] < 0.25 * diffs[0], diffs


@pytest.mark.parametrize("kvc", [100.0, 60.0, 150.0], ids=["critical", "under", "over"])
def test_free_period_is_the_matrix_exponential(
    kvc: float, paper_robot: Robot, paper_plan: BangBangPlan
) -> None:
    """In a period where c̈ = u of eq. (35) is inside the bounds (free mode), the update of
    (c − 1, ċ) is e^{MT} (c − 1, ċ) with M = [[0, 1], [−k_pc, −k_vc]] (scipy's expm), for a
    critically, under- and over-damped c loop, over 1 ms and over 20 ms."""
    ctrl = _ts(paper_plan, paper_robot, kvc=kvc)
    t0 = 0.6 * paper_plan.duration
    s, sd, _ = (float(x) for x in paper_plan.at_time(t0))
    z0 = np.array([0.9995, 0.004])
    # the arm on the scaled reference (e_p = ė_p = 0): braking, c̈ ∈ [0, 28] or so
    q, v = paper_plan.path(z0[0] * s), paper_plan.path.a * (z0[1] * s + z0[0] * sd)
    lo, hi = ctrl.cdd_interval(t0, q, v, z0)  # type: ignore[attr-defined]
    u = -kvc * z0[1] + 2500.0 * (1 - z0[0])
    assert lo < u < hi, "the state must be in the free mode"
    M = np.array([[0.0, 1.0], [-2500.0, -kvc]])
    for period in (1e-3, 2e-2):
        z1 = ctrl.advance(t0, t0 + period, q, v, z0)
        expected = expm(M * period) @ np.array([z0[0] - 1.0, z0[1]])
        np.testing.assert_allclose([z1[0] - 1.0, z1[1]], expected, rtol=1e-10, atol=1e-15)


def test_saturated_period_has_constant_cdd(paper_robot: Robot, paper_plan: BangBangPlan) -> None:
    """In a period that starts saturated (u outside [c̈^min, c̈^max]), c̈ is the bound of the
    period's start: c(t0 + T) = c + ċ T + c̈ T²/2, ċ(t0 + T) = ċ + c̈ T."""
    ctrl = _ts(paper_plan, paper_robot)
    t0, T = 0.0, 1e-3
    q, v = paper_plan.path.start, np.zeros(2)
    z0 = np.array([1.0 - 1e-5, 0.0])  # u = 0.025 just above c̈^max ≈ 0.02 at t = 0
    lo, hi = ctrl.cdd_interval(t0, q, v, z0)  # type: ignore[attr-defined]
    u = 2500.0 * (1.0 - z0[0])
    assert lo < hi < u
    z1 = ctrl.advance(t0, t0 + T, q, v, z0)
    np.testing.assert_allclose(z1, [z0[0] + 0.5 * hi * T * T, hi * T], rtol=1e-12, atol=1e-15)


def test_step_runs_the_law_on_its_own_clock(paper_robot: Robot, paper_plan: BangBangPlan) -> None:
    """step k evaluates the law at t_k = k T with the state advanced over the held periods:
    the first torque is saturate(law(0, q, q̇, z(0))); after k steps the state equals k exact
    updates by advance; reset() starts over."""
    ctrl = _ts(paper_plan, paper_robot)
    loop = SampledController(ctrl, period=2e-3)
    ctrl = loop.controller  # the copy the loop drives
    q, v = paper_plan.path.start.copy(), np.zeros(2)
    first = loop.step(q, v)
    np.testing.assert_array_equal(first, ctrl.saturate(ctrl.law(0.0, q, v, np.array([1, 0.0]))[0]))
    ref = _ts(paper_plan, paper_robot)
    z = ref.initial_state()
    meas = [(q + 0.001 * k, v + 0.01 * k) for k in range(1, 6)]
    prev = (q, v)
    for k, (qk, vk) in enumerate(meas, start=1):
        loop.step(qk, vk)
        z = ref.advance(2e-3 * (k - 1), 2e-3 * k, prev[0], prev[1], z)
        prev = (qk, vk)
        np.testing.assert_allclose(loop.state, z, rtol=1e-13)
        assert loop.t == pytest.approx(2e-3 * k)
    assert loop.samples == 6 and loop.next_time == pytest.approx(12e-3)
    loop.reset()
    assert loop.samples == 0 and loop.t is None
    np.testing.assert_array_equal(loop.step(q, v), first)


def test_sampled_controller_leaves_the_controller_it_is_given_as_it_was(
    paper_robot: Robot, paper_plan: BangBangPlan
) -> None:
    """SampledController drives a copy: after construction and ticks, every attribute of the
    controller given (state, clock, period, last command, its kernel's arrays) is as before;
    the copy's torques are those the given controller gives when driven itself at the same
    period (``copy=False``) on the same measurements, bit for bit."""
    from conftest import assert_same_snapshot, controller_snapshot

    ctrl = _ts(paper_plan, paper_robot)
    before = controller_snapshot(ctrl)
    loop = SampledController(ctrl, period=1e-3)
    assert loop.controller is not ctrl and loop.controller.period == 1e-3
    q, v = paper_plan.path.start.copy(), np.zeros(2)
    meas = [(q + 2e-3 * k, v + 0.05 * k) for k in range(8)]
    taus = [loop.step(qk, vk) for qk, vk in meas]
    assert_same_snapshot(before, controller_snapshot(ctrl))
    assert ctrl.period is None
    itself = SampledController(ctrl, period=1e-3, copy=False)
    assert itself.controller is ctrl and ctrl.period == 1e-3
    for (qk, vk), tau in zip(meas, taus, strict=True):
        np.testing.assert_array_equal(itself.step(qk, vk), tau)


def test_done_needs_the_goal_rest_and_the_end_of_the_plan(
    paper_robot: Robot, paper_plan: BangBangPlan
) -> None:
    """done is set exactly when t ≥ t_f, max |q_goal − q| ≤ goal_tol and max |q̇| ≤ rest_tol;
    it is not latched."""
    goal = paper_plan.path.goal
    loop = SampledController(_ts(paper_plan, paper_robot), 1e-3, goal_tol=1e-4, rest_tol=1e-3)
    loop.step(goal, np.zeros(2))
    assert not loop.done  # t = 0 < t_f
    while loop.next_time < paper_plan.duration:
        loop.step(goal, np.zeros(2))
    loop.step(goal + 5e-5, np.array([5e-4, 0.0]))
    assert loop.done
    loop.step(goal + 2e-4, np.zeros(2))
    assert not loop.done  # outside the goal band
    loop.step(goal, np.array([0.0, 2e-3]))
    assert not loop.done  # moving
    loop.step(goal, np.zeros(2))
    assert loop.done


def test_simulator_sampled_mode_is_the_sampled_controller(
    paper_robot: Robot, paper_plan: BangBangPlan
) -> None:
    """The simulator at 1 kHz sends the torques of a SampledController driven by a plant loop
    written here (ABA with the URDF friction, RK4 steps of 0.1 ms under zero-order hold); the
    loop's friction is f_C sgn(q̇) at every stage, the simulator's ``"sign"`` plant."""
    from timescale.sim.plant import PinocchioPlant

    sign = PinocchioPlant(paper_robot, friction="sign")
    res = simulate(
        paper_robot, _ts(paper_plan, paper_robot), 0.05, dt=1e-4, rate=1000.0, plant=sign
    )
    loop = SampledController(_ts(paper_plan, paper_robot), period=1e-3)
    model, data = paper_robot.model, paper_robot.model.createData()

    def acc(q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        f = paper_robot.viscous * v + paper_robot.coulomb * np.sign(v)
        return pin.aba(model, data, q, v, tau - f)

    q, v, h = paper_plan.path.start.copy(), np.zeros(2), 1e-4
    taus = []
    for _ in range(res.t.size):
        tau = loop.step(q, v)
        taus.append(tau)
        for _ in range(10):  # RK4 on (q, q̇) with τ held
            a1 = acc(q, v, tau)
            q2, v2 = q + h / 2 * v, v + h / 2 * a1
            a2 = acc(q2, v2, tau)
            q3, v3 = q + h / 2 * v2, v + h / 2 * a2
            a3 = acc(q3, v3, tau)
            q4, v4 = q + h * v3, v + h * a3
            a4 = acc(q4, v4, tau)
            q = q + h / 6 * (v + 2 * v2 + 2 * v3 + v4)
            v = v + h / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
    np.testing.assert_allclose(res.tau, np.array(taus), rtol=1e-9, atol=1e-9)


def test_bad_settings_and_measurements_raise(paper_robot: Robot, paper_plan: BangBangPlan) -> None:
    """A non-positive or non-finite period, rate or tolerance raises SettingsError; a
    measurement of the wrong length or not finite raises ConfigurationError."""
    ctrl = _ts(paper_plan, paper_robot)
    for bad in (0.0, -1e-3, math.inf, math.nan):
        with pytest.raises(SettingsError):
            SampledController(ctrl, period=bad)
        with pytest.raises(SettingsError):
            SampledController.at_rate(ctrl, bad)
    with pytest.raises(SettingsError):
        SampledController(ctrl, goal_tol=0.0)
    loop = SampledController.at_rate(ctrl, 500.0)
    assert loop.period == pytest.approx(2e-3) and loop.rate == pytest.approx(500.0)
    with pytest.raises(ConfigurationError, match="expected 2 values"):
        loop.step(np.zeros(3), np.zeros(2))
    with pytest.raises(ConfigurationError, match="finite"):
        loop.step(np.zeros(2), np.array([0.0, math.nan]))


def test_dahl_nielsen_sampled_peak_error_converges_monotonically_to_continuous(
    paper_sim: Callable[..., SimulationResult],
) -> None:
    """The rate effect: Dahl–Nielsen's peak |e_p1| on the paper's example, sampled at 1, 2, 5,
    10 and 20 kHz, approaches the continuous run's monotonically and to first order in the
    period (the gap about halves with the period), ending within 0.1 % of it at 20 kHz. With
    the measurement held over the period it did not (1.254e-2, 1.090e-2, 6.39e-3, 7.99e-3,
    9.05e-3 against 1.014e-2 rad): σ is tied to the arm by k_p/k (40 000 1/s² on joint 2) in
    a saturated period, and the stale position held it back; the advance now carries the
    position forward at the measured velocity (DahlNielsenController.advance)."""
    cont = float(np.abs(paper_sim("dahl_nielsen").error[:, 0]).max())
    gaps = []
    for rate in (1000.0, 2000.0, 5000.0, 10000.0, 20000.0):
        peak = float(np.abs(paper_sim("dahl_nielsen", rate=rate).error[:, 0]).max())
        gaps.append(abs(peak - cont))
    assert all(b < a for a, b in zip(gaps, gaps[1:], strict=False)), gaps
    assert gaps[0] < 0.02 * cont, gaps
    assert gaps[-1] < 1e-3 * cont, gaps
    assert 0.35 < gaps[-1] / gaps[-2] < 0.65, gaps  # first order: 10 → 20 kHz halves it
