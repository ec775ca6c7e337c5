"""Tests of the three schemes (timescale.control): saturation (2), the tracking law (22)
written out by hand, the time-scaling bounds (31)–(32) and Dahl–Nielsen's (40) against a
brute-force scan of the path acceleration, the empty-interval rule, the velocity profile (42)
against the plan's ṡ², and the stateful sampled interface.

Most tests use a three-joint task with a joint moving backwards (a_2 < 0), a joint that does
not move (a_3 = 0) and asymmetric torque limits, driven by the paper's diagonal model (4).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from timescale.control import (
    SCHEMES,
    Controller,
    DahlNielsenController,
    Gains,
    TimeScalingController,
    TrackingController,
)
from timescale.control.base import PAPER_KPC as PAPER_KPC_
from timescale.control.base import PAPER_KVC as PAPER_KVC_
from timescale.control.kernels import interval as affine_interval
from timescale.control.kernels import saturate_in
from timescale.exceptions import SettingsError
from timescale.model.nominal import Diagonal
from timescale.model.robot import Robot
from timescale.plan.bang_bang import BangBangPlan, plan_bang_bang
from timescale.plan.limits import Limits
from timescale.plan.path import LinePath
from timescale.sim.result import SimulationResult
from timescale.sim.simulator import simulate

START = np.array([0.2, 0.5, -0.3])
GOAL = np.array([0.9, 0.1, -0.3])  # a = (1, −4/7, 0)
M_HAT = np.array([1.5, 0.8, 0.3])
TMIN = np.array([-30.0, -12.0, -5.0])
TMAX = np.array([40.0, 10.0, 6.0])
KP = np.array([400.0, 300.0, 200.0])
KV = np.array([20.0, 15.0, 10.0])
GAINS = Gains(KP, KV, kpc=2500.0, kvc=100.0, alpha=5000.0)


def _plan() -> BangBangPlan:
    return plan_bang_bang(LinePath.between(START, GOAL), M_HAT, Limits.torque_only(TMIN, TMAX))


def _ctrl(scheme: str, plan: BangBangPlan | None = None) -> Controller:
    plan = _plan() if plan is None else plan
    return SCHEMES[scheme](
        plan, GAINS, Diagonal(M_HAT, plan.path.a), Limits.torque_only(TMIN, TMAX)
    )


@pytest.mark.parametrize("scheme", sorted(SCHEMES))
def test_constructors_take_limits_and_refuse_the_old_torque_arrays(scheme: str) -> None:
    """Every scheme's constructor takes ``limits: Limits`` (saturating at its torque limits,
    eq. (2)), and the old ``(torque_min, torque_max)`` arrays are refused with a SettingsError
    naming ``limits`` and the way to write them, before the second array is read as parts."""
    ctrl = _ctrl(scheme)
    np.testing.assert_array_equal(ctrl.saturate(np.array([-99.0, 99.0, 0.5])), [-30.0, 10.0, 0.5])
    plan = _plan()
    with pytest.raises(SettingsError, match=r"limits.*Limits\.torque_only") as err:
        SCHEMES[scheme](plan, GAINS, Diagonal(M_HAT, plan.path.a), TMIN, TMAX)
    assert err.value.value == TMIN.tolist()
    assert len(str(err.value).splitlines()) == 1


def _rng(seed: int) -> np.random.Generator:
    return np.random.default_rng(seed)


# ---- brute force ------------------------------------------------------------------------------
def _scan_interval(
    torque: Callable[[np.ndarray], np.ndarray], span: float = 400.0, points: int = 400_001
) -> tuple[float, float]:
    """The set {x : τ_min ≤ torque(x) ≤ τ_max for every joint}, from a fine scan of x over
    [−span, span] refined by bisection at both ends; (nan, nan) if no sample is feasible."""
    x = np.linspace(-span, span, points)
    tau = torque(x)  # (points, n)
    ok = np.all((tau >= TMIN - 1e-12) & (tau <= TMAX + 1e-12), axis=1)
    if not ok.any():
        return math.nan, math.nan
    idx = np.flatnonzero(ok)
    assert idx[0] > 0 and idx[-1] < points - 1, "interval reaches the scan's end"
    assert np.all(np.diff(idx) == 1), "feasible set is not an interval"

    def feas(v: float) -> bool:
        t = torque(np.array([v]))[0]
        return bool(np.all(t >= TMIN - 1e-12) and np.all(t <= TMAX + 1e-12))

    def refine(bad: float, good: float) -> float:
        for _ in range(80):
            mid = 0.5 * (bad + good)
            if feas(mid):
                good = mid
            else:
                bad = mid
        return good

    return refine(x[idx[0] - 1], x[idx[0]]), refine(x[idx[-1] + 1], x[idx[-1]])


def _ts_torque_by_hand(
    plan: BangBangPlan, t: float, q: np.ndarray, v: np.ndarray, c: float, cd: float
) -> Callable[[np.ndarray], np.ndarray]:
    """x = c̈ -> τ of eq. (28): m̂ a (c̈ s + γ) + k_v ė_p + k_p e_p, γ = 2 ċ ṡ + c s̈ (27),
    e_p = q_d(c s) − q (29), ė_p = a (ċ s + c ṡ) − q̇ (30); shape (len(x), n)."""
    s, sd, sdd = (float(x) for x in plan.at_time(t))
    a, b = plan.path.a, plan.path.b
    gamma = 2 * cd * sd + c * sdd
    e = a * c * s + b - q
    ed = a * (cd * s + c * sd) - v
    return lambda x: np.outer(x * s + gamma, M_HAT * a) + KV * ed + KP * e


def _dn_torque_by_hand(
    plan: BangBangPlan, q: np.ndarray, v: np.ndarray, sigma: float, sigma_d: float
) -> Callable[[np.ndarray], np.ndarray]:
    """x = σ̈ -> τ of eq. (38): m̂ a σ̈ + k_v (a σ̇ − q̇) + k_p (q_d(σ) − q)."""
    a, b = plan.path.a, plan.path.b
    return lambda x: np.outer(x, M_HAT * a) + KV * (a * sigma_d - v) + KP * (a * sigma + b - q)


def _profile_by_hand(plan: BangBangPlan, sigma: float) -> tuple[float, float]:
    """(v_1², v_2) of eq. (42) with the NOTES.md fixes."""
    s0, ss, sf = plan.path.s0, plan.s_switch, plan.path.sf
    if sigma < s0 or sigma > sf:
        return 0.0, 0.0
    if sigma <= ss:
        return 2 * plan.sdd_max * (sigma - s0), plan.sdd_max
    return 2 * plan.sdd_min * (sigma - sf), plan.sdd_min


def _random_ts_state(
    plan: BangBangPlan, rng: np.random.Generator
) -> tuple[float, np.ndarray, np.ndarray, float, float]:
    t = rng.uniform(0.02, plan.duration - 0.02)
    c = rng.uniform(0.7, 1.05)
    cd = rng.uniform(-1.0, 1.0)
    s, sd, _ = (float(x) for x in plan.at_time(t))
    a = plan.path.a
    q = plan.path(c * s) + rng.normal(0.0, 0.01, 3)
    v = a * (cd * s + c * sd) + rng.normal(0.0, 0.1, 3)
    return t, q, v, c, cd


# ---- saturation -----------------------------------------------------------------------------------
@pytest.mark.parametrize("scheme", list(SCHEMES))
def test_applied_torque_is_the_clipped_command_and_inside_limits(scheme: str) -> None:
    """Eq. (2) for every scheme: at wild random states (errors up to ±2 rad, speeds ±20 rad/s)
    the sent torque saturate(τ_cmd) is inside [τ^min, τ^max] and equals the clip of τ_cmd."""
    ctrl = _ctrl(scheme)
    rng = _rng(1)
    for _ in range(200):
        t = rng.uniform(-0.1, ctrl.plan.duration + 0.5)
        q = rng.uniform(-2, 2, 3)
        v = rng.uniform(-20, 20, 3)
        z = ctrl.initial_state() + rng.normal(0, 0.2, ctrl.n_states)
        tau_cmd, zdot = ctrl.law(t, q, v, z)
        sent = ctrl.saturate(tau_cmd)
        assert np.all(sent >= TMIN) and np.all(sent <= TMAX)
        np.testing.assert_array_equal(sent, np.clip(tau_cmd, TMIN, TMAX))
        assert zdot.shape == (ctrl.n_states,)


# ---- tracking, eq. (22) ------------------------------------------------------------------------
def test_tracking_law_equals_eq22_by_hand(
    paper_controller: Callable[[str], Controller], paper_plan: BangBangPlan
) -> None:
    """Eq. (22) on the paper's example: τ = m̂ q̈_r + k_v (q̇_r − q̇) + k_p (q_r − q) with q_r from
    eq. (36) written out (s = 11.25 t² + 1, then −11.25 (t − t_s)² + ṡ_s (t − t_s) + 1 + π/8),
    at random states, before saturation."""
    ctrl = paper_controller("tracking")
    rng = _rng(2)
    ts = math.sqrt((math.pi / 4) / 22.5)
    sds = 22.5 * ts
    m_hat, kp, kv = np.array([2.0, 0.1]), 4000.0, 10.0
    for _ in range(50):
        t = rng.uniform(0, 2 * ts)
        if t <= ts:
            s, sd, sdd = 11.25 * t**2 + 1, 22.5 * t, 22.5
        else:
            d = t - ts
            s, sd, sdd = -11.25 * d**2 + sds * d + 1 + math.pi / 8, sds - 22.5 * d, -22.5
        qr, qdr, qddr = np.full(2, s - 1), np.full(2, sd), np.full(2, sdd)
        q = qr + rng.normal(0, 0.05, 2)
        v = qdr + rng.normal(0, 0.5, 2)
        tau, zdot = ctrl.law(t, q, v, ctrl.initial_state())
        np.testing.assert_allclose(tau, m_hat * qddr + kv * (qdr - v) + kp * (qr - q), rtol=1e-9)
        assert zdot.shape == (0,)


# ---- time scaling: the c̈ interval (31)–(32) ---------------------------------------------------------
def test_time_scaling_cdd_bounds_equal_brute_force_scan() -> None:
    """At random states, the controller's [c̈^min, c̈^max] equals the set of c̈ whose eq.-(28)
    torque (written by hand) is inside the limits for every joint — found by scanning c̈
    finely — with a_2 < 0 (τ^min/τ^max swap) and a_3 = 0 (bounds nothing; its torque is
    feedback only and kept inside here). The returned c̈ is sat(u) with u = −k_vc ċ + k_pc (1 − c)
    (35), and the commanded torque at it is that torque, inside the limits."""
    ctrl = _ctrl("time_scaling")
    plan = ctrl.plan
    rng = _rng(3)
    checked = 0
    while checked < 15:
        t, q, v, c, cd = _random_ts_state(plan, rng)
        torque = _ts_torque_by_hand(plan, t, q, v, c, cd)
        assert TMIN[2] <= torque(np.zeros(1))[0, 2] <= TMAX[2]
        lo_bf, hi_bf = _scan_interval(torque)
        if math.isnan(lo_bf):
            continue
        lo, hi = ctrl.cdd_interval(t, q, v, np.array([c, cd]))  # type: ignore[attr-defined]
        tau, zdot = ctrl.law(t, q, v, np.array([c, cd]))
        assert lo == pytest.approx(lo_bf, abs=1e-9)
        assert hi == pytest.approx(hi_bf, abs=1e-9)
        u = -100.0 * cd + 2500.0 * (1 - c)  # eq. (35)
        cdd = float(np.clip(u, lo_bf, hi_bf))
        assert zdot[0] == pytest.approx(cd, rel=1e-15)
        assert zdot[1] == pytest.approx(cdd, abs=1e-9)
        np.testing.assert_allclose(tau, torque(np.array([cdd]))[0], atol=1e-8)
        assert np.all(tau >= TMIN - 1e-8) and np.all(tau <= TMAX + 1e-8)
        assert not ctrl.last_empty
        checked += 1


def test_dahl_nielsen_sdd_bounds_equal_brute_force_scan() -> None:
    """The σ̈ interval of eq. (40) equals the brute-force set of σ̈ whose eq.-(38) torque is
    inside the limits; σ̈ = sat(u) with u = v_2 + (α/2)(v_1² − σ̇²) (41), σ̇ > 0."""
    ctrl = _ctrl("dahl_nielsen")
    plan = ctrl.plan
    rng = _rng(4)
    checked = 0
    while checked < 15:
        sigma = rng.uniform(plan.path.s0 + 1e-3, plan.path.sf - 1e-3)
        v1_sq, v2 = _profile_by_hand(plan, sigma)
        sigma_d = math.sqrt(v1_sq) * rng.uniform(0.8, 1.2) + 1e-3
        q = plan.path(sigma) + rng.normal(0.0, 0.01, 3)
        v = plan.path.a * sigma_d + rng.normal(0.0, 0.1, 3)
        torque = _dn_torque_by_hand(plan, q, v, sigma, sigma_d)
        lo_bf, hi_bf = _scan_interval(torque)
        if math.isnan(lo_bf):
            continue
        lo, hi = ctrl.sdd_interval(0.0, q, v, np.array([sigma, sigma_d]))  # type: ignore[attr-defined]
        tau, zdot = ctrl.law(0.0, q, v, np.array([sigma, sigma_d]))
        assert (lo, hi) == pytest.approx((lo_bf, hi_bf), abs=1e-9)
        u = v2 + 2500.0 * (v1_sq - sigma_d**2)  # eq. (41)
        sdd = float(np.clip(u, lo_bf, hi_bf))
        assert zdot == pytest.approx([sigma_d, sdd], abs=1e-9)
        np.testing.assert_allclose(tau, torque(np.array([sdd]))[0], atol=1e-8)
        checked += 1


def _conflicting_state(plan: BangBangPlan) -> tuple[float, np.ndarray, np.ndarray]:
    """Mid-motion, joints 1 and 2 each 1 rad behind the reference: k_p e alone exceeds τ^max
    on joint 1 (forcing c̈ very negative) and on joint 2 (a_2 < 0, forcing c̈ very positive)."""
    t = plan.t_switch
    s = float(plan.at_time(t)[0])
    q = plan.path(s) - np.array([1.0, 1.0, 0.0])
    v = plan.path.a * float(plan.at_time(t)[1])
    return t, q, v


def test_time_scaling_empty_interval_falls_back_to_u_and_flags_it() -> None:
    """When feedback alone saturates two joints in opposite directions, the by-hand bounds
    (τ^min_i − B_i)/A_i ≤ c̈ ≤ (τ^max_i − B_i)/A_i (swapped for A_i < 0) cross; the controller
    returns the unconstrained c̈ = u of eq. (35) and sets last_empty; a normal state clears it."""
    ctrl = _ctrl("time_scaling")
    plan = ctrl.plan
    t, q, v = _conflicting_state(plan)
    torque = _ts_torque_by_hand(plan, t, q, v, 1.0, 0.0)
    s = float(plan.at_time(t)[0])
    A = M_HAT * plan.path.a * s
    B = torque(np.zeros(1))[0]
    lo = max((TMIN[0] - B[0]) / A[0], (TMAX[1] - B[1]) / A[1])
    hi = min((TMAX[0] - B[0]) / A[0], (TMIN[1] - B[1]) / A[1])
    assert lo > hi
    assert math.isnan(_scan_interval(torque)[0])
    c, cd = 0.9, 0.3
    _, zdot = ctrl.law(t, q, v, np.array([c, cd]))
    u = -PAPER_KVC_ * cd + PAPER_KPC_ * (1.0 - c)  # eq. (35), by hand
    assert zdot[1] == pytest.approx(u, rel=1e-12)
    assert ctrl.last_empty
    q_ok = plan.path(s)
    ctrl.law(t, q_ok, v, np.array([1.0, 0.0]))
    assert not ctrl.last_empty


def test_dahl_nielsen_empty_interval_takes_midpoint_and_flags_it() -> None:
    """Dahl–Nielsen's rule for σ̈ (eq. 40): crossing bounds give σ̈ = the midpoint of the two
    bounds computed by hand, last_empty set."""
    ctrl = _ctrl("dahl_nielsen")
    plan = ctrl.plan
    t, q, v = _conflicting_state(plan)
    sigma, sigma_d = plan.s_switch, plan.sd_switch
    B = _dn_torque_by_hand(plan, q, v, sigma, sigma_d)(np.zeros(1))[0]
    A = M_HAT * plan.path.a
    lo = max((TMIN[0] - B[0]) / A[0], (TMAX[1] - B[1]) / A[1])
    hi = min((TMAX[0] - B[0]) / A[0], (TMIN[1] - B[1]) / A[1])
    assert lo > hi
    _, zdot = ctrl.law(t, q, v, np.array([sigma, sigma_d]))
    assert zdot[1] == pytest.approx(0.5 * (lo + hi), rel=1e-12)
    assert ctrl.last_empty


def test_non_moving_joint_saturating_does_not_empty_the_interval() -> None:
    """A joint with a_i = 0 cannot be helped by c̈: its feedback saturating alone leaves the
    interval of the moving joints as it is (not empty), and its sent torque is just clipped."""
    ctrl = _ctrl("time_scaling")
    plan = ctrl.plan
    t = 0.05
    s, sd, _ = (float(x) for x in plan.at_time(t))
    q = plan.path(s) - np.array([0.0, 0.0, 1.0])  # joint 3: k_p e = 200 N m ≫ 6 N m
    v = plan.path.a * sd
    tau, _ = ctrl.law(t, q, v, np.array([1.0, 0.0]))
    assert not ctrl.last_empty
    assert tau[2] == pytest.approx(200.0)
    assert ctrl.saturate(tau)[2] == TMAX[2]
    assert np.all(tau[:2] >= TMIN[:2] - 1e-9) and np.all(tau[:2] <= TMAX[:2] + 1e-9)


def test_time_scaling_with_inactive_limits_keeps_c_at_one(paper_robot: Robot) -> None:
    """A slow plan (limits ±4.5, ±0.4 N m in the planner) with huge controller limits (±1e5 N m):
    the c̈ interval always contains u = 0, so c ≡ 1, ċ ≡ 0 and σ = s exactly (Section 4:
    without time scaling the reference is the nominal trajectory), and eq. (28) reduces to
    eq. (22): the run equals plain tracking's."""
    path = LinePath.between(np.zeros(2), np.full(2, math.pi / 4))
    m_hat = np.array([2.0, 0.1])
    slow = plan_bang_bang(path, m_hat, Limits.torque_only(-np.array([4.5, 0.4]), [4.5, 0.4]))
    big = np.full(2, 1e5)
    runs = {}
    for cls in (TimeScalingController, TrackingController):
        ctrl = cls(slow, Gains.paper(2), Diagonal(m_hat, path.a), Limits.torque_only(-big, big))
        runs[cls.scheme] = simulate(paper_robot, ctrl, 1.5, dt=2e-4)
    ts = runs["time_scaling"]
    assert slow.duration > 1.0
    np.testing.assert_array_equal(ts.scale, 1.0)
    np.testing.assert_allclose(ts.path_parameter, slow.at_time(ts.t)[0], atol=1e-14)
    assert not ts.empty.any()
    np.testing.assert_allclose(ts.q, runs["tracking"].q, atol=1e-12)
    np.testing.assert_allclose(ts.tau, runs["tracking"].tau, atol=1e-9)


def test_time_scaling_at_c_one_is_eq22_when_limits_inactive() -> None:
    """At c = 1, ċ = 0 with the tracking torque inside the limits, c̈ = u = 0 and τ of eq. (28)
    equals eq. (22)'s τ = m̂ a s̈ + k_v ė + k_p e."""
    ts, tr = _ctrl("time_scaling"), _ctrl("tracking")
    plan = ts.plan
    t = 0.3 * plan.duration
    s, sd, _ = (float(x) for x in plan.at_time(t))
    q = plan.path(s) + np.array([0.002, -0.001, 0.001])
    v = plan.path.a * sd
    tau_ts, zdot = ts.law(t, q, v, np.array([1.0, 0.0]))
    tau_tr, _ = tr.law(t, q, v, np.zeros(0))
    assert zdot[1] == 0.0
    np.testing.assert_allclose(tau_ts, tau_tr, rtol=1e-12, atol=1e-12)


# ---- Dahl–Nielsen: profile, forward only, goal hold -------------------------------------------------
def test_dahl_nielsen_profile_is_the_plans_velocity_squared(paper_plan: BangBangPlan) -> None:
    """Eq. (42) with the NOTES.md fixes: v_1(s(t))² = ṡ(t)² along the nominal plan (eq. 36
    written out), v_2 = ½ d(v_1²)/dσ = s̈^max before s_s and s̈^min after (finite differences),
    v_1² continuous at s_s (= ṡ_s²), and v_1 = v_2 = 0 outside [s_0, s_f]."""
    ctrl = DahlNielsenController(
        paper_plan,
        Gains.paper(2),
        Diagonal(np.array([2.0, 0.1]), paper_plan.path.a),
        Limits.torque_only(-np.array([45.0, 4.0]), np.array([45.0, 4.0])),
    )
    ts = math.sqrt((math.pi / 4) / 22.5)
    sds = 22.5 * ts
    for t in np.linspace(0.0, 2 * ts, 41):
        if t <= ts:
            s, sd = 11.25 * t**2 + 1, 22.5 * t
        else:
            d = t - ts
            s, sd = -11.25 * d**2 + sds * d + 1 + math.pi / 8, sds - 22.5 * d
        v1_sq, v2 = ctrl.profile(min(s, paper_plan.path.sf))
        assert v1_sq == pytest.approx(sd**2, abs=1e-9)
        if abs(s - (1 + math.pi / 8)) > 1e-9:  # v_2 jumps at s_s
            assert v2 == (22.5 if s < 1 + math.pi / 8 else -22.5)
    h = 1e-6
    for sigma in np.linspace(1.01, paper_plan.path.sf - 0.01, 17):
        if abs(sigma - paper_plan.s_switch) < 2 * h:
            continue
        fd = (ctrl.profile(sigma + h)[0] - ctrl.profile(sigma - h)[0]) / (2 * h)
        assert ctrl.profile(sigma)[1] == pytest.approx(0.5 * fd, rel=1e-6)
    ss = paper_plan.s_switch
    left, right = ctrl.profile(ss - 1e-12)[0], ctrl.profile(ss + 1e-12)[0]
    assert left == pytest.approx(sds**2, rel=1e-9) and right == pytest.approx(sds**2, rel=1e-9)
    for sigma in (0.5, paper_plan.path.sf + 1e-9, 3.0):
        assert ctrl.profile(sigma) == (0.0, 0.0)


def test_dahl_nielsen_never_runs_backwards_near_the_goal() -> None:
    """σ̇ = 0 just short of s_f, where eq. (41) alone gives u = s̈^min (1 − α (s_f − σ)) < 0:
    the forward-only rule returns σ̈ = 0; with σ̇ > 0 braking (σ̈ < 0) is allowed."""
    ctrl = _ctrl("dahl_nielsen")
    plan = ctrl.plan
    sigma = plan.path.sf - 0.5 / 5000.0
    q = plan.path(sigma)
    v1_sq, v2 = _profile_by_hand(plan, sigma)
    assert v2 + 2500.0 * v1_sq < 0
    _, zdot = ctrl.law(0.5, q, np.zeros(3), np.array([sigma, 0.0]))
    assert zdot[1] == 0.0
    sigma = 0.5 * (plan.s_switch + plan.path.sf)
    v1 = math.sqrt(_profile_by_hand(plan, sigma)[0])
    _, zdot = ctrl.law(0.3, plan.path(sigma), plan.path.a * v1, np.array([sigma, v1]))
    assert zdot[1] < 0


def test_dahl_nielsen_holds_the_goal_once_sigma_reaches_sf() -> None:
    """σ ≥ s_f: σ stops (ż = 0), the reference is the goal at rest, and τ = k_p (q_goal − q) − k_v q̇
    (the diagonal model has no feedforward left)."""
    ctrl = _ctrl("dahl_nielsen")
    plan = ctrl.plan
    q = plan.path.goal + np.array([0.01, -0.02, 0.005])
    v = np.array([0.1, -0.2, 0.05])
    tau, zdot = ctrl.law(0.9, q, v, np.array([plan.path.sf + 0.01, 0.3]))
    np.testing.assert_array_equal(zdot, [0.0, 0.0])
    np.testing.assert_allclose(tau, KP * (plan.path.goal - q) - KV * v, rtol=1e-12)
    q_ref, v_ref = ctrl.reference(np.array([0.9]), np.array([[plan.path.sf + 0.01, 0.3]]))
    np.testing.assert_allclose(q_ref[0], plan.path.goal, atol=1e-15)
    np.testing.assert_array_equal(v_ref[0], np.zeros(3))


def test_dahl_nielsen_sigma_is_monotone_and_ends_at_goal_in_paper_run(
    paper_sim: Callable[..., SimulationResult],
) -> None:
    """In the paper's run σ(t) never decreases and reaches s_f: the reference ends at the goal."""
    r = paper_sim("dahl_nielsen")
    assert np.all(np.diff(r.path_parameter) >= -1e-12)
    assert r.path_parameter[-1] == pytest.approx(1 + math.pi / 4, abs=1e-12)
    np.testing.assert_allclose(r.q_ref[-1], r.goal, atol=1e-12)


# ---- the stateful interface -----------------------------------------------------------------------
@pytest.mark.parametrize("scheme", list(SCHEMES))
def test_stateful_torque_at_t0_equals_law_and_reset_restores_it(scheme: str) -> None:
    """torque(0, q, v) = saturate(law(0, q, v, z(t_0))); after more calls (state advanced),
    reset() brings back the same torque at t = 0 and the initial state."""
    ctrl = _ctrl(scheme)
    rng = _rng(5)
    q = START + rng.normal(0, 0.05, 3)
    v = rng.normal(0, 0.3, 3)
    expected = ctrl.saturate(ctrl.law(0.0, q, v, ctrl.initial_state())[0])
    np.testing.assert_array_equal(ctrl.torque(0.0, q, v), expected)
    for k in range(1, 6):
        ctrl.torque(0.01 * k, q + 0.01 * k, v)
    ctrl.reset()
    np.testing.assert_array_equal(ctrl.state, ctrl.initial_state())
    np.testing.assert_array_equal(ctrl.torque(0.0, q, v), expected)
    assert ctrl.empty_count == 0


@pytest.mark.parametrize("scheme", list(SCHEMES))
def test_warm_up_leaves_the_law_as_it_was(scheme: str) -> None:
    """Controller.warm_up mid-motion (it ticks the controller's own kernel) leaves the kernel's
    arrays and the state byte for byte as they were: the torques that follow are those of a
    twin controller never warmed up, bit for bit, and its ticks did write (the arrays differ
    from the twin's right after them)."""
    rng = _rng(7)
    q = START + rng.normal(0, 0.05, (9, 3))
    v = rng.normal(0, 0.3, (9, 3))
    warmed, twin = _ctrl(scheme), _ctrl(scheme)
    for ctrl in (warmed, twin):
        ctrl.period = 1e-3
        for k in range(4):
            ctrl.torque(1e-3 * k, q[k], v[k])
    fast = warmed.fast()
    before = [x.tobytes() for x in (fast.PJ, fast.PS, fast.zd, warmed.state)]
    warmed.warm_up()
    assert [x.tobytes() for x in (fast.PJ, fast.PS, fast.zd, warmed.state)] == before
    for k in range(4, 9):
        tau = warmed.torque(1e-3 * k, q[k], v[k]).copy()
        assert tau.tobytes() == twin.torque(1e-3 * k, q[k], v[k]).tobytes()
    assert warmed.state.tobytes() == twin.state.tobytes()
    z = warmed.initial_state()
    fast.tick(z, 0.0, START, START * 0)  # what warm_up ticks: it writes
    assert fast.PS.tobytes() != twin.fast().PS.tobytes()


@pytest.mark.parametrize("scheme", ["time_scaling", "dahl_nielsen"])
def test_sampled_state_advance_matches_solve_ivp(scheme: str) -> None:
    """Between samples the internal state follows ż = law(t, q̂(t), q̇, z)[1] with the
    measurement of the period's start: held (q̂ = q, zero-order hold) for time scaling, carried
    forward at its velocity (q̂ = q + q̇ (t − t0)) for Dahl–Nielsen. The advance over a 2 ms
    period equals scipy's solve_ivp of that ODE (to 1e-4 with the default substeps, 1e-7 with
    1e-5 s substeps). For time scaling the state is chosen with c̈ = u unsaturated over the
    whole period (checked), where eq. (35) is the linear c loop."""
    ctrl = _ctrl(scheme)
    plan = ctrl.plan
    t0 = 0.6 * plan.duration  # braking: the c̈ interval is about [0, 30] here
    t1 = t0 + 2e-3
    s, sd, _ = (float(x) for x in plan.at_time(t0))
    q = plan.path(s) - np.array([0.002, -0.002, 0.0])
    v = plan.path.a * sd
    z0 = np.array([0.999, 0.01]) if scheme == "time_scaling" else np.array([s, 0.97 * sd])
    carried = scheme == "dahl_nielsen"
    sol = solve_ivp(
        lambda t, z: ctrl.law(t, q + v * (t - t0) if carried else q, v, z)[1],
        (t0, t1),
        z0,
        method="DOP853",
        rtol=1e-11,
        atol=1e-12,
        max_step=1e-5,
        dense_output=True,
    )
    if scheme == "time_scaling":
        for t in np.linspace(t0, t1, 9):
            c, cd = sol.sol(t)
            assert ctrl.law(t, q, v, np.array([c, cd]))[1][1] == pytest.approx(
                -100.0 * cd + 2500.0 * (1 - c), rel=1e-12
            )
    # default substeps (1e-4 s; α = 5000 makes the σ loop stiff: |∂σ̈/∂σ̇| = α σ̇ ≈ 1.4e4 1/s)
    np.testing.assert_allclose(ctrl.advance(t0, t1, q, v, z0), sol.y[:, -1], rtol=1e-4)
    fine = ctrl.advance(t0, t1, q, v, z0, max_step=1e-5)
    np.testing.assert_allclose(fine, sol.y[:, -1], rtol=1e-7, atol=1e-10)


# ---- the interval helpers and gains ----------------------------------------------------------------
coeffs = st.floats(min_value=-50, max_value=50, allow_nan=False).map(
    lambda x: 0.0 if abs(x) < 5 else x
)


@settings(max_examples=100, deadline=None)
@given(
    A=st.lists(coeffs, min_size=1, max_size=5),
    data=st.data(),
)
def test_affine_interval_matches_scan(A: list[float], data: st.DataObject) -> None:
    """affine_interval(A, B) is the set of x with τ_min ≤ A x + B ≤ τ_max for every joint
    (A_i < 0 swaps the limits, A_i = 0 is ignored), checked against a bisection on the
    predicate; an empty result (lo > hi) means no x satisfies all moving joints."""
    n = len(A)
    a = np.array(A)
    B = np.array(data.draw(st.lists(st.floats(-60, 60), min_size=n, max_size=n)))
    lo_lim = -np.array(data.draw(st.lists(st.floats(0.5, 40), min_size=n, max_size=n)))
    hi_lim = np.array(data.draw(st.lists(st.floats(0.5, 40), min_size=n, max_size=n)))
    lo, hi = affine_interval(a, B, lo_lim, hi_lim)
    moving = a != 0
    if not moving.any():
        assert (lo, hi) == (-math.inf, math.inf)
        return

    def ok(x: float) -> bool:
        tau = (a * x + B)[moving]
        return bool(np.all(tau >= lo_lim[moving] - 1e-9) and np.all(tau <= hi_lim[moving] + 1e-9))

    xs = np.linspace(-100, 100, 20001)
    tau = np.outer(xs, a[moving]) + B[moving]
    feas = xs[np.all((tau >= lo_lim[moving]) & (tau <= hi_lim[moving]), axis=1)]
    if lo > hi:
        assert feas.size == 0
        return
    assert ok(lo) and ok(hi)
    assert not ok(lo - 1e-6) and not ok(hi + 1e-6)
    assert np.all((feas >= lo - 1e-9) & (feas <= hi + 1e-9))


def test_saturate_in_rules() -> None:
    """sat(u; lo, hi) of eqs. (34), (40): clip into [lo, hi]; an empty interval (lo > hi) gives
    u itself and the empty flag."""
    assert saturate_in(0.5, -1.0, 2.0, False) == (0.5, False)
    assert saturate_in(-3.0, -1.0, 2.0, False) == (-1.0, False)
    assert saturate_in(3.0, -1.0, 2.0, False) == (2.0, False)
    assert saturate_in(3.0, -math.inf, math.inf, False) == (3.0, False)
    assert saturate_in(0.0, 4.0, 2.0, False) == (0.0, True)
    assert saturate_in(7.0, 4.0, 2.0, False) == (7.0, True)
    assert saturate_in(7.0, 4.0, 2.0, True) == (3.0, True)


def test_gains_from_bandwidth_and_validation() -> None:
    """k_p = m̂ ω², k_v = 2 ζ m̂ ω (nominal loop (23) with bandwidth ω and damping ζ); the paper's
    gains are 4000, 10, k_pc 2500, k_vc 100, α 5000; non-positive gains raise SettingsError."""
    g = Gains.from_bandwidth(np.array([2.0, 0.5]), omega=30.0, zeta=0.7)
    np.testing.assert_allclose(g.kp, [1800.0, 450.0])
    np.testing.assert_allclose(g.kv, [84.0, 21.0])
    p = Gains.paper(2)
    np.testing.assert_array_equal(p.kp, [4000.0, 4000.0])
    np.testing.assert_array_equal(p.kv, [10.0, 10.0])
    assert (p.kpc, p.kvc, p.alpha) == (2500.0, 100.0, 5000.0)
    np.testing.assert_array_equal(Gains(np.array(5.0), np.array(1.0)).broadcast(3).kp, [5.0] * 3)
    bad: list[dict[str, Any]] = [
        {"kp": np.array([1.0, 0.0]), "kv": np.ones(2)},
        {"kp": np.ones(2), "kv": np.array([-1.0, 1.0])},
        {"kp": np.ones(2), "kv": np.ones(2), "kpc": 0.0},
        {"kp": np.ones(2), "kv": np.ones(2), "alpha": math.inf},
    ]
    for kwargs in bad:
        with pytest.raises(SettingsError):
            Gains(**kwargs)
    with pytest.raises(SettingsError, match="kp/kv"):
        Gains(np.ones(2), np.ones(2)).broadcast(3)


# ---- velocity and acceleration limits on the reference -------------------------------------------
#: the paper's task with a 2 rad/s velocity limit on both joints: the plan coasts at ṡ = 2
#: (a = (1, 1)) and, when c recovers after the torque-saturated start, σ̇ = ċ s + c ṡ > 2
V_LIMIT = 2.0


def _coasting_paper(limits_in_controller: bool, scheme: str = "time_scaling", **kw: Any):
    from conftest import PAPER_M_HAT, _paper_robot

    robot = _paper_robot()
    path = LinePath.between(np.zeros(2), np.full(2, math.pi / 4))
    limits = Limits(robot.torque_min, robot.torque_max, np.full(2, V_LIMIT), np.full(2, math.inf))
    plan = plan_bang_bang(path, PAPER_M_HAT, limits)
    used = (
        limits if limits_in_controller else Limits.torque_only(robot.torque_min, robot.torque_max)
    )
    ctrl = SCHEMES[scheme](plan, Gains.paper(2), Diagonal(PAPER_M_HAT, path.a), used, **kw)
    return robot, plan, ctrl


@pytest.mark.parametrize("rate", [None, 1000.0], ids=["continuous", "sampled_1kHz"])
def test_time_scaling_reference_never_exceeds_the_velocity_limits(rate: float | None) -> None:
    """The paper's arm with 2 rad/s velocity limits: without the velocity bound in the c̈
    interval, the reference q̇_d = a (ċ s + c ṡ) exceeds 2 rad/s by more than 3 % while c
    recovers on the coast; with it, max_i |q̇_d,i| / v_i ≤ 1 + 1e-9 at every sample, in
    continuous mode (the viability bound) and sampled at 1 kHz (the next-sample bound), and the
    applied torque stays within ±45, ±4 N m."""
    robot, plan, free = _coasting_paper(False)
    assert plan.t_coast > 0
    over = simulate(robot, free, 0.8, dt=1e-4, rate=rate)
    assert np.max(np.abs(over.v_ref)) / V_LIMIT > 1.03
    robot, plan, ctrl = _coasting_paper(True)
    res = simulate(robot, ctrl, 0.8, dt=1e-4, rate=rate)
    ratio = res.velocity_ratios()[1]
    assert ratio is not None and ratio <= 1 + 1e-9
    assert ratio == pytest.approx(1.0, abs=1e-6)  # the reference rides on its cap
    assert res.metrics()["max_reference_velocity_ratio"] == ratio
    assert np.all(res.tau <= robot.torque_max + 1e-12) and np.all(
        res.tau >= robot.torque_min - 1e-12
    )
    np.testing.assert_array_equal(res.velocity_max, [V_LIMIT, V_LIMIT])


def test_time_scaling_with_the_online_arrival_law_stays_within_the_velocity_limits() -> None:
    """The online arrival law lets c exceed 1 (the reference runs as fast as the torque bounds
    allow): the velocity bound caps it, ratio ≤ 1 + 1e-9, continuous and sampled."""
    from conftest import PAPER_M_HAT

    from timescale.control.arrival import Arrival

    for rate in (None, 500.0):
        robot, plan, ctrl0 = _coasting_paper(True)
        law = Arrival(online=True).build(
            plan, PAPER_M_HAT, Gains.paper(2), robot, robot.torque_min, robot.torque_max
        )
        ctrl = TimeScalingController(plan, Gains.paper(2), ctrl0.model, ctrl0.limits, parts=law)
        res = simulate(robot, ctrl, 0.8, dt=1e-4, rate=rate)
        assert float(np.max(res.scale)) > 1.0  # c runs past 1: the law is online
        ratio = res.velocity_ratios()[1]
        assert ratio is not None and ratio <= 1 + 1e-9, (rate, ratio)


def _ride_the_most_allowed(
    plan: Any,
    rule: Callable[..., tuple[float, float]],
    c: float,
    cd: float,
    t0: float,
    t1: float,
    rate: float,
) -> float:
    """RK4 of c̈ = c̈^max(t, c, ċ) of ``rule`` (the most the velocity bound allows), h = 1e-5
    s; returns the largest σ̇ − σ̇_max on the way."""
    sd_max = plan.sd_max
    worst = -math.inf

    def f(t: float, c: float, cd: float) -> float:
        s, sd, sdd = plan.sample(t)
        return rule(c, cd, s, sd, 2.0 * cd * sd + c * sdd, sd_max, rate)[1]

    h = 1e-5
    t = t0
    while t < t1 - 1e-12:
        k1c, k1v = cd, f(t, c, cd)
        k2c, k2v = cd + 0.5 * h * k1v, f(t + 0.5 * h, c + 0.5 * h * k1c, cd + 0.5 * h * k1v)
        k3c, k3v = cd + 0.5 * h * k2v, f(t + 0.5 * h, c + 0.5 * h * k2c, cd + 0.5 * h * k2v)
        k4c, k4v = cd + h * k3v, f(t + h, c + h * k3c, cd + h * k3v)
        c += h / 6.0 * (k1c + 2 * k2c + 2 * k3c + k4c)
        cd += h / 6.0 * (k1v + 2 * k2v + 2 * k3v + k4v)
        t += h
        s, sd, _ = plan.sample(t)
        worst = max(worst, cd * s + c * sd - sd_max)
    return worst


def test_behind_the_plan_the_velocity_bound_lets_c_hold() -> None:
    """kernels.scale_velocity_interval: in the last 1/λ before the plan meets its velocity cap at
    full acceleration (the start of the coast), the barrier λ (σ̇_max − σ̇) alone asks c̈ < 0
    on the plan itself (c = 1, ċ = 0); behind the plan (c ≤ 1, ċ ≤ 0) the bound allows c̈ = 0,
    and ahead of it, or far from the cap, it is the barrier. So following the plan (c̈ = 0)
    stays allowed across the corner, where the barrier alone forbids it; and riding the most
    either bound allows (RK4), from the plan or from states behind it, σ̇ never exceeds σ̇_max."""
    from timescale.control.kernels import scale_velocity_interval, velocity_interval

    def barrier(c, cd, s, sd, gamma, sd_max, rate):  # type: ignore[no-untyped-def]
        v_lo, v_hi = velocity_interval(cd * s + c * sd, sd_max, rate)
        return (v_lo - gamma) / s, (v_hi - gamma) / s

    _, plan, _ = _coasting_paper(True)
    rate = 1000.0
    t = plan.t_switch - 0.5 / rate
    s, sd, sdd = plan.sample(t)
    assert sdd > 0 and sd < plan.sd_max and rate * (plan.sd_max - sd) < sdd
    args = (s, sd, sdd, plan.sd_max, rate)
    assert barrier(1.0, 0.0, s, sd, sdd, plan.sd_max, rate)[1] < 0.0
    assert scale_velocity_interval(1.0, 0.0, s, sd, sdd, plan.sd_max, rate)[1] == 0.0
    for c, cd in [(1.001, 0.0), (1.0, 0.01), (0.999, 0.02)]:  # ahead: the barrier
        gamma = 2.0 * cd * sd + c * sdd
        assert scale_velocity_interval(c, cd, s, sd, gamma, *args[3:]) == barrier(
            c, cd, s, sd, gamma, *args[3:]
        )
    s0, sd0, _ = plan.sample(0.5 * plan.t_switch)  # far from the cap: the barrier
    assert scale_velocity_interval(0.99, -0.1, s0, sd0, 0.0, plan.sd_max, rate) == barrier(
        0.99, -0.1, s0, sd0, 0.0, plan.sd_max, rate
    )
    t0, t1 = plan.t_switch - 5.0 / rate, plan.t_switch + 20.0 / rate
    on_plan = [plan.sample(t) for t in np.linspace(t0, t1, 201)]  # c = 1, ċ = 0: γ = s̈
    relaxed = [scale_velocity_interval(1.0, 0.0, s, sd, sdd, plan.sd_max, rate)[1]
               for s, sd, sdd in on_plan]  # fmt: skip
    held = [barrier(1.0, 0.0, s, sd, sdd, plan.sd_max, rate)[1] for s, sd, sdd in on_plan]
    assert min(relaxed) >= 0.0 > min(held)  # following the plan (c̈ = 0) is allowed
    for rule in (scale_velocity_interval, barrier):
        for c, cd in [(1.0, 0.0), (0.995, 0.0), (0.999, -0.05), (0.98, -0.3)]:
            over = _ride_the_most_allowed(plan, rule, c, cd, t0, t1, rate)
            assert over <= 1e-9 * plan.sd_max, (rule, c, cd, over)


def test_velocity_bound_wins_over_the_torque_interval() -> None:
    """On the coast (c = 1, ċ = 0, σ̇ = ṡ_max) with the arm ahead of its reference, the torque
    interval asks for c̈ ≥ lo > 0, i.e. for a faster reference; the velocity bound allows at most
    c̈ = (λ (σ̇_max − σ̇) − γ)/s = 0. The velocity bound wins: c̈ = 0, and the commanded torque
    B is left for the actuator saturation to clip."""
    robot, plan, ctrl = _coasting_paper(True)
    t = 0.5 * (plan.t_switch + plan.t_brake)
    s, sd, sdd = plan.sample(t)
    assert (sd, sdd) == (V_LIMIT, 0.0)
    q = plan.path(s) + np.array([0.02, 0.0])  # joint 1 ahead: k_p e_1 = −80 N m < τ_1^min
    v = plan.path.a * sd
    z = np.array([1.0, 0.0])
    lo, hi = ctrl.cdd_interval(t, q, v, z)
    assert 0.0 < lo <= hi
    tau, zd = ctrl.law(t, q, v, z)
    assert zd[1] == 0.0
    assert np.any(tau < robot.torque_min)  # the torque the interval could not save: clipped
    free = _coasting_paper(False)[2]
    assert free.law(t, q, v, z)[1][1] == pytest.approx(lo)


def test_next_sample_interval_puts_the_next_samples_velocity_on_the_limit() -> None:
    """In sampled mode the c̈ held over a period comes from |σ̇(t+T)| ≤ σ̇_max, exactly: from a
    state where the free flow of eq. (35) would end above the limit, the held c̈ lands σ̇ of the
    next sample on σ̇_max (to rounding), and the period runs in the held mode at the interval's
    upper end (the kernel's recorded mode)."""
    from timescale.control import kernels as K
    from timescale.control.sampled import SampledController

    robot, plan, ctrl = _coasting_paper(True)
    loop = SampledController(ctrl, period=1e-3)
    ctrl = loop.controller  # the copy the loop drives
    assert ctrl.period == 1e-3
    t = 0.5 * (plan.t_switch + plan.t_brake)
    loop.t0 = t
    c0 = 0.995  # slightly slowed down: eq. (35) pulls c back up with u = 12.5 1/s², inside
    ctrl._z = np.array([c0, 0.0])  # the torque interval, but σ̇ would end above 2 rad/s
    s, sd, _ = plan.sample(t)
    q, v = plan.path(c0 * s), plan.path.a * c0 * sd  # on the reference
    lo_t, hi_t = ctrl.cdd_interval(t, q, v, np.array([c0, 0.0]))
    u = PAPER_KPC_ * (1 - c0)
    assert lo_t < u < hi_t
    x1, cd1 = K.linear_flow(PAPER_KPC_, PAPER_KVC_, c0 - 1, 0.0, 1e-3)
    s1, sd1, _ = plan.sample(t + 1e-3)
    assert cd1 * s1 + (1 + x1) * sd1 > V_LIMIT  # the free flow would overshoot
    loop.step(q, v)
    lo, hi = K.next_sample_interval(c0, 0.0, s1, sd1, 1e-3, V_LIMIT)
    PS = ctrl.fast().PS
    assert PS[K.S_KIND] == K.HELD and PS[K.S_CDD] == hi
    loop.step(q, v)
    c, cd = ctrl.state[:2]
    assert cd * s1 + c * sd1 == pytest.approx(V_LIMIT, rel=1e-12)


def test_acceleration_limits_cap_the_reference_acceleration() -> None:
    """With |q̈_i| ≤ 15 rad/s² (a = (1, 1), so |σ̈| ≤ 15 < 22.5 of the torque limits) the plan
    accelerates at 15 and the time-scaling reference's σ̈ = c̈ s + γ stays within ±15 at every
    law evaluation (continuous mode), though the torque interval would allow more."""
    from conftest import PAPER_M_HAT, _paper_robot

    robot = _paper_robot()
    path = LinePath.between(np.zeros(2), np.full(2, math.pi / 4))
    lim = Limits(robot.torque_min, robot.torque_max, np.full(2, 10.0), np.full(2, 15.0))
    plan = plan_bang_bang(path, PAPER_M_HAT, lim)
    assert (plan.sdd_min, plan.sdd_max) == (-15.0, 15.0)
    ctrl = TimeScalingController(plan, Gains.paper(2), Diagonal(PAPER_M_HAT, path.a), lim)
    seen: list[float] = []
    law = ctrl.law

    def spy(t: float, q: np.ndarray, v: np.ndarray, z: np.ndarray):
        tau, zd = law(t, q, v, z)
        s, sd, sdd = plan.sample(t)
        seen.append(zd[1] * s + 2 * z[1] * sd + z[0] * sdd)
        return tau, zd

    ctrl.law = spy  # type: ignore[method-assign]
    simulate(robot, ctrl, 0.5, dt=2e-4)
    assert max(abs(x) for x in seen) <= 15.0 * (1 + 1e-12)


def test_dahl_nielsen_profile_coasts_at_the_velocity_limit() -> None:
    """Eq. (42) with the plan's coast: v_1(σ)² = min(2 s̈^max (σ − s0), ṡ_max², 2 |s̈^min| (s_f − σ))
    on [s0, s_f] (the phase-plane curve of the bang–coast–bang plan), v_2 = 0 on the coast; and
    Dahl–Nielsen's reference velocity never exceeds 2 rad/s on the arm (ratio ≤ 1 + 1e-9)."""
    robot, plan, ctrl = _coasting_paper(True, "dahl_nielsen")
    assert isinstance(ctrl, DahlNielsenController)
    for sigma in np.linspace(plan.path.s0, plan.path.sf, 301):
        v1_sq, v2 = ctrl.profile(float(sigma))
        expected = min(
            2 * plan.sdd_max * (sigma - plan.path.s0),
            V_LIMIT**2,
            2 * -plan.sdd_min * (plan.path.sf - sigma),
        )
        assert v1_sq == pytest.approx(expected, abs=1e-9)
        if plan.s_switch + 1e-9 < sigma < plan.s_brake - 1e-9:
            assert v2 == 0.0
    res = simulate(robot, ctrl, 0.8, dt=1e-4)
    ratio = res.velocity_ratios()[1]
    assert ratio is not None and ratio <= 1 + 1e-9
