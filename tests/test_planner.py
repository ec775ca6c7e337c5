"""Tests of the time-optimal bang-bang plan of Section 3 (timescale.plan.bang_bang).

References, all independent of the planner's closed form: the paper's eq. (36) numbers, a
numerical integration of the bang-bang law (scipy ``solve_ivp``) against the boundary conditions
(6), a bisection on the torque-limit predicate for s̈^max, s̈^min (eqs. 10, 13, 14), a linear
program over piecewise-constant s̈ (no bang-bang assumed) for the minimum time, finite
differences for the joint trajectory (21), and the Appendix's closed-form M(q) for m̂.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest
import reference_two_link as ref
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp
from scipy.optimize import linprog

from timescale.exceptions import InfeasibleError, SettingsError
from timescale.model.robot import Robot
from timescale.plan.bang_bang import (
    BangBangPlan,
    acceleration_bounds,
    estimate_nominal_inertia,
    plan_bang_bang,
)
from timescale.plan.path import LinePath

# ---- an asymmetric two-joint task: joint 2 moves backwards and binds the acceleration -------
ASYM_START = np.array([0.0, 0.2])
ASYM_GOAL = np.array([0.6, -0.1])  # a = (1, −0.5)
ASYM_M_HAT = np.array([1.0, 0.5])
ASYM_TMIN = np.array([-5.0, -1.5])
ASYM_TMAX = np.array([30.0, 2.0])


def _asym_plan() -> BangBangPlan:
    path = LinePath.between(ASYM_START, ASYM_GOAL)
    return plan_bang_bang(path, ASYM_M_HAT, ASYM_TMIN, ASYM_TMAX)


def _feasible(x: float, k: np.ndarray, tmin: np.ndarray, tmax: np.ndarray) -> bool:
    """Eq. (10) as a predicate: every torque k_i x lies in [τ_i^min, τ_i^max]."""
    tau = k * x
    return bool(np.all(tau >= tmin - 1e-12) and np.all(tau <= tmax + 1e-12))


def _bisect_extreme(
    pred: Callable[[float], bool], sign: float, big: float = 1e9, iters: int = 200
) -> float:
    """The largest x ≥ 0 (sign +1) or smallest x ≤ 0 (sign −1) with pred(x) true, by bisection;
    ±inf when pred holds at ±big (nothing bounds it)."""
    if pred(sign * big):
        return sign * math.inf
    lo, hi = 0.0, big  # pred(sign*lo) true, pred(sign*hi) false
    for _ in range(iters):
        mid = 0.5 * (lo + hi)
        if pred(sign * mid):
            lo = mid
        else:
            hi = mid
    return sign * lo


def _brute_bounds(
    a: np.ndarray, m_hat: np.ndarray, tmin: np.ndarray, tmax: np.ndarray
) -> tuple[float, float]:
    k = np.asarray(m_hat) * np.asarray(a)
    pred = lambda x: _feasible(x, k, tmin, tmax)  # noqa: E731
    return _bisect_extreme(pred, -1.0), _bisect_extreme(pred, +1.0)


def _integrate_bang_bang(plan: BangBangPlan, t_eval: np.ndarray) -> np.ndarray:
    """(s, ṡ) at t_eval from solve_ivp of s̈ = s̈^max on [0, t_s], s̈^min on (t_s, t_f]."""

    def rhs(t: float, x: np.ndarray) -> list[float]:
        return [x[1], plan.sdd_max if t <= plan.t_switch else plan.sdd_min]

    opts = {"rtol": 1e-12, "atol": 1e-12, "dense_output": True}
    first = solve_ivp(rhs, (0.0, plan.t_switch), [plan.path.s0, 0.0], **opts)
    second = solve_ivp(rhs, (plan.t_switch, plan.duration), first.y[:, -1], **opts)
    out = np.empty((t_eval.size, 2))
    for i, t in enumerate(t_eval):
        out[i] = first.sol(t) if t <= plan.t_switch else second.sol(t)
    return out


# ---- the paper's numbers ------------------------------------------------------------------------
def test_paper_plan_numbers(paper_plan: BangBangPlan) -> None:
    """Eq. (36) and Sec. 6.2: s̈_max = −s̈_min = 22.5 (= 45 N m / 2 kg m², joint 1 binds),
    t_s = 0.1868 s, t_f = 0.3737 s (the paper prints 0.3736; NOTES.md), ṡ_s = 4.20,
    s_s = 1 + π/8, s_f = 1 + π/4."""
    p = paper_plan
    assert p.sdd_max == pytest.approx(22.5, abs=1e-12)
    assert p.sdd_min == pytest.approx(-22.5, abs=1e-12)
    assert p.t_switch == pytest.approx(0.1868, abs=5e-4)
    assert p.duration == pytest.approx(0.3737, abs=5e-4)
    assert p.t_final == p.duration
    assert p.sd_switch == pytest.approx(4.20, abs=5e-3)
    assert p.s_switch == pytest.approx(1 + math.pi / 8, abs=1e-12)
    assert p.path.sf == pytest.approx(1 + math.pi / 4, abs=1e-12)


def test_paper_plan_follows_eq36_closed_form(paper_plan: BangBangPlan) -> None:
    """s(t) = 11.25 t² + 1 on [0, t_s] and −11.25 (t − t_s)² + ṡ_s (t − t_s) + 1 + π/8 after,
    eq. (36), with the exact t_s = sqrt((π/4)/22.5) of the symmetric case."""
    ts = math.sqrt((math.pi / 4) / 22.5)
    sds = 22.5 * ts
    t = np.linspace(0.0, 2 * ts, 101)
    d = t - ts
    s = np.where(t <= ts, 11.25 * t**2 + 1, -11.25 * d**2 + sds * d + 1 + math.pi / 8)
    sd = np.where(t <= ts, 22.5 * t, sds - 22.5 * d)
    s_plan, sd_plan, _ = paper_plan.at_time(t)
    np.testing.assert_allclose(s_plan, s, atol=1e-12)
    np.testing.assert_allclose(sd_plan, sd, atol=1e-11)
    assert paper_plan.t_switch == pytest.approx(ts, rel=1e-12)
    assert paper_plan.duration == pytest.approx(2 * ts, rel=1e-12)


# ---- the closed form against a numerical integration of the bang-bang law -------------------------
@pytest.mark.parametrize("which", ["paper", "asymmetric"])
def test_integrated_bang_bang_meets_boundary_conditions(
    which: str, paper_plan: BangBangPlan
) -> None:
    """Integrating s̈ of eq. (12) numerically with the plan's t_s gives s(t_f) = s_f and
    ṡ(t_f) = 0 (boundary conditions (6)), and the same s(t), ṡ(t) as at_time along the way."""
    plan = paper_plan if which == "paper" else _asym_plan()
    t = np.linspace(0.0, plan.duration, 57)
    x = _integrate_bang_bang(plan, t)
    assert x[-1, 0] == pytest.approx(plan.path.sf, abs=1e-9)
    assert x[-1, 1] == pytest.approx(0.0, abs=1e-8)
    s, sd, _ = plan.at_time(t)
    np.testing.assert_allclose(s, x[:, 0], atol=1e-9)
    np.testing.assert_allclose(sd, x[:, 1], atol=1e-8)


@pytest.mark.parametrize("which", ["paper", "asymmetric"])
def test_switching_time_by_shooting_matches_closed_form(
    which: str, paper_plan: BangBangPlan
) -> None:
    """Shooting: accelerate at s̈^max until a trial t_s, brake at s̈^min until ṡ = 0 (a solve_ivp
    event); bisect t_s until the arm stops exactly at s_f. Gives the plan's t_s and t_f."""
    plan = paper_plan if which == "paper" else _asym_plan()
    A, D = plan.sdd_max, plan.sdd_min

    def stop(ts: float) -> tuple[float, float]:
        acc = solve_ivp(lambda t, x: [x[1], A], (0, ts), [plan.path.s0, 0.0], rtol=1e-12)
        ev = lambda t, x: x[1]  # noqa: E731
        ev.terminal = True  # type: ignore[attr-defined]
        ev.direction = -1  # type: ignore[attr-defined]
        brk = solve_ivp(lambda t, x: [x[1], D], (ts, ts + 100), acc.y[:, -1], events=ev, rtol=1e-12)
        return float(brk.y_events[0][0][0]), float(brk.t_events[0][0])

    lo, hi = 1e-6, 10.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if stop(mid)[0] < plan.path.sf:
            lo = mid
        else:
            hi = mid
    ts = 0.5 * (lo + hi)
    assert plan.t_switch == pytest.approx(ts, rel=1e-6)
    assert plan.duration == pytest.approx(stop(ts)[1], rel=1e-6)


def _lp_max_distance(T: float, A: float, D: float, N: int) -> tuple[float, np.ndarray]:
    """The largest distance from rest to rest in time T with piecewise-constant s̈_k ∈ [D, A]
    on N steps (a linear program; no bang-bang structure assumed)."""
    h = T / N
    k = np.arange(N)
    gain = h * h * (N - k - 0.5)  # distance = Σ u_k h² (N − k − ½)
    res = linprog(-gain, A_eq=np.ones((1, N)), b_eq=[0.0], bounds=[(D, A)] * N, method="highs")
    assert res.status == 0
    return -float(res.fun), np.asarray(res.x)


@pytest.mark.parametrize(
    ("tmin", "tmax"),
    [(ASYM_TMIN, ASYM_TMAX), (np.array([-30.0, -2.0]), np.array([5.0, 1.5]))],
    ids=["decelerate-harder", "accelerate-harder"],
)
def test_asymmetric_limits_minimum_time_matches_linear_program(
    tmin: np.ndarray, tmax: np.ndarray
) -> None:
    """With asymmetric torque limits t_s ≠ t_f/2; the minimum time found by bisection on T of
    an LP over all piecewise-constant s̈ in [s̈^min, s̈^max] (the reachable set) equals t_f, and
    the LP's velocity peak sits at t_s. Also checks t_f = sqrt(2 L (1/A + 1/|D|)) derived
    from L = ṡ_s²/(2A) + ṡ_s²/(2|D|), t_f = ṡ_s/A + ṡ_s/|D|."""
    path = LinePath.between(ASYM_START, ASYM_GOAL)
    plan = plan_bang_bang(path, ASYM_M_HAT, tmin, tmax)
    A, D, L = plan.sdd_max, plan.sdd_min, path.length
    assert abs(plan.t_switch - plan.duration / 2) > 0.02 * plan.duration
    assert plan.duration == pytest.approx(math.sqrt(2 * L * (1 / A + 1 / -D)), rel=1e-12)
    assert plan.t_switch == pytest.approx(plan.duration * -D / (A - D), rel=1e-12)
    N = 400
    lo, hi = 0.0, 10.0
    for _ in range(45):
        mid = 0.5 * (lo + hi)
        if _lp_max_distance(mid, A, D, N)[0] < L:
            lo = mid
        else:
            hi = mid
    T = 0.5 * (lo + hi)
    assert plan.duration == pytest.approx(T, rel=2e-4)
    u = _lp_max_distance(T, A, D, N)[1]
    v = np.concatenate([[0.0], np.cumsum(u) * T / N])
    assert np.argmax(v) * T / N == pytest.approx(plan.t_switch, abs=2 * T / N)


# ---- the s̈ bounds (10), (13), (14) ----------------------------------------------------------------
def test_paper_nominal_torques_sit_on_the_limits_eq15(paper_plan: BangBangPlan) -> None:
    """Eq. (15): m̂ a s̈(t) puts joint 1 (the binding joint) at +45 N m on [0, t_s] and at
    −45 N m on (t_s, t_f]; joint 2 stays inside ±4 N m; zero after t_f."""
    p = paper_plan
    t = np.concatenate(
        [np.linspace(0, p.t_switch, 20), np.linspace(p.t_switch + 1e-6, p.duration, 20)]
    )
    _, _, sdd = p.at_time(t)
    by_hand = np.outer(sdd, np.array([2.0, 0.1]) * np.array([1.0, 1.0]))
    np.testing.assert_allclose(p.nominal_torque(t), by_hand, atol=1e-12)
    acc = t <= p.t_switch
    np.testing.assert_allclose(by_hand[acc, 0], 45.0, atol=1e-12)
    np.testing.assert_allclose(by_hand[~acc, 0], -45.0, atol=1e-12)
    assert np.all(np.abs(by_hand[:, 1]) <= 4.0)
    np.testing.assert_array_equal(p.nominal_torque(np.array([p.duration + 0.1])), [[0.0, 0.0]])


def test_negative_move_binding_joint_found_by_brute_force() -> None:
    """Joint 2 moves backwards (a_2 < 0). Per joint, bisection on eq. (10)'s predicate finds
    the largest admissible s̈; the smallest over joints is the plan's s̈^max and it belongs to
    joint 2, whose nominal torque during acceleration is then τ_2^min (the τ^min/τ^max roles
    swap for a_i < 0); braking, the binding joint 1 sits at τ_1^min; every torque is inside."""
    plan = _asym_plan()
    a, k = plan.path.a, ASYM_M_HAT * plan.path.a
    assert a[1] < 0
    per_joint_hi = []
    per_joint_lo = []
    for i in range(2):
        pred = lambda x, i=i: ASYM_TMIN[i] - 1e-12 <= k[i] * x <= ASYM_TMAX[i] + 1e-12  # noqa: E731
        per_joint_hi.append(_bisect_extreme(pred, +1.0))
        per_joint_lo.append(_bisect_extreme(pred, -1.0))
    j_acc = int(np.argmin(per_joint_hi))
    j_dec = int(np.argmax(per_joint_lo))
    assert (j_acc, j_dec) == (1, 0)
    assert plan.sdd_max == pytest.approx(min(per_joint_hi), rel=1e-12)
    assert plan.sdd_min == pytest.approx(max(per_joint_lo), rel=1e-12)
    tau_acc = plan.nominal_torque(plan.t_switch / 2)
    tau_dec = plan.nominal_torque((plan.t_switch + plan.duration) / 2)
    assert tau_acc[1] == pytest.approx(ASYM_TMIN[1], rel=1e-12)
    assert tau_dec[0] == pytest.approx(ASYM_TMIN[0], rel=1e-12)
    for tau in (tau_acc, tau_dec):
        assert np.all(tau >= ASYM_TMIN - 1e-12) and np.all(tau <= ASYM_TMAX + 1e-12)


@settings(max_examples=80, deadline=None)
@given(
    a=st.lists(st.sampled_from([-1.0, -0.7, -0.2, 0.0, 0.3, 0.9, 1.0]), min_size=1, max_size=6),
    data=st.data(),
)
def test_acceleration_bounds_match_bisection_on_eq10(a: list[float], data: st.DataObject) -> None:
    """For random a (with a_i < 0 and a_i = 0), m̂ and asymmetric limits, eqs. (13)–(14)
    generalised equal the extreme s̈ found by bisection on "all torques m̂_i a_i s̈ within
    limits"; no moving joint gives (−inf, inf)."""
    n = len(a)
    pos = st.floats(min_value=0.05, max_value=50.0)
    m_hat = np.array(data.draw(st.lists(pos, min_size=n, max_size=n)))
    tmax = np.array(data.draw(st.lists(pos, min_size=n, max_size=n)))
    tmin = -np.array(data.draw(st.lists(pos, min_size=n, max_size=n)))
    lo, hi = acceleration_bounds(np.array(a), m_hat, tmin, tmax)
    blo, bhi = _brute_bounds(np.array(a), m_hat, tmin, tmax)
    if not any(a):
        assert (lo, hi) == (-math.inf, math.inf)
        return
    assert lo == pytest.approx(blo, rel=1e-9)
    assert hi == pytest.approx(bhi, rel=1e-9)


def test_non_moving_joint_puts_no_bound_on_sdd() -> None:
    """A joint with a_i = 0 (tiny limits, huge m̂) changes neither s̈^max, s̈^min nor the times:
    the same plan as for the moving joints alone."""
    three = LinePath.between(np.array([0.0, 0.5, 0.2]), np.array([0.6, 0.5, -0.1]))
    assert three.a[1] == 0.0
    p3 = plan_bang_bang(
        three,
        np.array([1.0, 1e6, 0.5]),
        np.array([-5.0, -1e-6, -1.5]),
        np.array([30.0, 1e-6, 2.0]),
    )
    p2 = _asym_plan()
    assert (p3.sdd_min, p3.sdd_max) == pytest.approx((p2.sdd_min, p2.sdd_max), rel=1e-15)
    assert p3.t_switch == pytest.approx(p2.t_switch, rel=1e-15)
    assert p3.duration == pytest.approx(p2.duration, rel=1e-15)
    assert np.all(p3.nominal_torque(np.linspace(0, p3.duration, 9))[:, 1] == 0.0)


# ---- time evaluation ------------------------------------------------------------------------------
def test_zero_length_motion_has_zero_duration_and_holds_start() -> None:
    """start == goal: t_f = t_s = 0, and at any time s = s0, ṡ = s̈ = 0, q = start at rest."""
    q = np.array([0.3, -0.4])
    plan = plan_bang_bang(LinePath.between(q, q), np.ones(2), -np.ones(2), np.ones(2))
    assert plan.duration == 0.0 and plan.t_switch == 0.0
    t = np.array([-1.0, 0.0, 0.5, 3.0])
    s, sd, sdd = plan.at_time(t)
    np.testing.assert_array_equal(s, np.full(4, plan.path.s0))
    np.testing.assert_array_equal(sd, np.zeros(4))
    np.testing.assert_array_equal(sdd, np.zeros(4))
    qr, qdr, qddr = plan.joints_at_time(t)
    np.testing.assert_array_equal(qr, np.tile(q, (4, 1)))
    np.testing.assert_array_equal(qdr, np.zeros((4, 2)))
    np.testing.assert_array_equal(qddr, np.zeros((4, 2)))
    for tt in (0.0, 0.5):
        assert plan.sample(tt) == (plan.path.s0, 0.0, 0.0)


def test_at_time_is_vectorised_and_holds_the_goal_after_tf(paper_plan: BangBangPlan) -> None:
    """at_time on an array equals at_time elementwise (and sample()); scalar in gives 0-d out;
    before 0 it is the start at rest, after t_f the goal s_f at rest."""
    p = paper_plan
    t = np.array([-0.1, 0.0, 0.05, p.t_switch, 0.25, p.duration, p.duration + 0.2, 5.0])
    s, sd, sdd = p.at_time(t)
    assert s.shape == sd.shape == sdd.shape == t.shape
    for i, ti in enumerate(t):
        si, sdi, sddi = p.at_time(float(ti))
        assert np.ndim(si) == 0
        assert (float(si), float(sdi), float(sddi)) == pytest.approx((s[i], sd[i], sdd[i]))
        if ti > 0:
            assert p.sample(float(ti)) == pytest.approx((s[i], sd[i], sdd[i]), abs=1e-12)
    assert (s[0], sd[0], sdd[0]) == (p.path.s0, 0.0, 0.0)
    late = t > p.duration
    np.testing.assert_allclose(s[late], p.path.sf, atol=1e-12)
    np.testing.assert_array_equal(sd[late], 0.0)
    np.testing.assert_array_equal(sdd[late], 0.0)
    assert p.sample(5.0) == (p.path.sf, 0.0, 0.0)


@pytest.mark.parametrize("which", ["paper", "asymmetric"])
def test_joints_at_time_velocity_and_acceleration_are_finite_differences(
    which: str, paper_plan: BangBangPlan
) -> None:
    """Eq. (21): q_r = a s + b; q̇_r equals the central difference of q_r and q̈_r that of q̇_r
    (away from the switch and the ends); shapes (m, n) for array t and (n,) for scalar t."""
    p = paper_plan if which == "paper" else _asym_plan()
    t = np.concatenate(
        [
            np.linspace(0.01, p.t_switch - 0.01, 8),
            np.linspace(p.t_switch + 0.01, p.duration - 0.01, 8),
        ]
    )
    h = 1e-6
    q, qd, qdd = p.joints_at_time(t)
    assert q.shape == qd.shape == qdd.shape == (t.size, p.path.n)
    assert p.joints_at_time(0.1)[0].shape == (p.path.n,)
    s, _, _ = p.at_time(t)
    np.testing.assert_allclose(q, np.outer(s, p.path.a) + p.path.b, atol=1e-14)
    fd_v = (p.joints_at_time(t + h)[0] - p.joints_at_time(t - h)[0]) / (2 * h)
    fd_a = (p.joints_at_time(t + h)[1] - p.joints_at_time(t - h)[1]) / (2 * h)
    np.testing.assert_allclose(qd, fd_v, atol=1e-6)
    np.testing.assert_allclose(qdd, fd_a, atol=1e-4)
    np.testing.assert_allclose(p.joints_at_time(p.duration)[0], p.path.goal, atol=1e-12)
    np.testing.assert_allclose(p.joints_at_time(p.duration)[1], 0.0, atol=1e-12)


# ---- m̂ estimate -----------------------------------------------------------------------------------
def test_estimate_nominal_inertia_is_max_diagonal_along_the_line(paper_robot: Robot) -> None:
    """m̂_i = max over the sampled line of M_ii(q): with q2 sweeping −1 → 1 (through 0) the
    Appendix closed form gives M11 max at q2 = 0, m1 lc1² + m2 (l1 + lc2)² + I1 + I2, and the
    constant M22 = m2 lc2² + I2; also the max of the closed-form diagonal at the same samples."""
    path = LinePath.between(np.array([0.0, -1.0]), np.array([0.5, 1.0]))
    m_hat = estimate_nominal_inertia(paper_robot.mass_matrix, path, samples=11)
    ss = np.linspace(path.s0, path.sf, 11)
    direct = np.max([np.diag(ref.mass_matrix(path(s))) for s in ss], axis=0)
    np.testing.assert_allclose(m_hat, direct, rtol=1e-9)
    m11 = ref.M1 * ref.LC1**2 + ref.M2 * (ref.L1 + ref.LC2) ** 2 + ref.I1 + ref.I2
    m22 = ref.M2 * ref.LC2**2 + ref.I2
    np.testing.assert_allclose(m_hat, [m11, m22], rtol=1e-9)
    still = LinePath.between(np.array([0.0, 2.0]), np.array([0.0, 2.0]))
    np.testing.assert_allclose(
        estimate_nominal_inertia(paper_robot.mass_matrix, still),
        np.diag(ref.mass_matrix(np.array([0.0, 2.0]))),
        rtol=1e-9,
    )


# ---- bad input --------------------------------------------------------------------------------------
@pytest.mark.parametrize("m_hat", [[2.0, 0.0], [2.0, -0.1], [2.0, math.nan], [2.0]])
def test_bad_nominal_inertia_raises_settings_error(m_hat: list[float]) -> None:
    """m̂ must be positive, finite and of shape (n,)."""
    path = LinePath.between(np.zeros(2), np.ones(2))
    with pytest.raises(SettingsError, match="nominal_inertia"):
        plan_bang_bang(path, np.array(m_hat), -np.ones(2), np.ones(2))


def test_limits_not_straddling_zero_raise_infeasible_naming_joint() -> None:
    """A moving joint with τ^min ≥ 0 cannot brake: InfeasibleError names the joint; the same
    limits on a joint that does not move are accepted."""
    path = LinePath.between(np.zeros(2), np.array([1.0, 0.0]))
    with pytest.raises(InfeasibleError, match="elbow"):
        plan_bang_bang(
            LinePath.between(np.zeros(2), np.ones(2)),
            np.ones(2),
            np.array([-1.0, 0.5]),
            np.array([1.0, 2.0]),
            joint_names=("shoulder", "elbow"),
        )
    plan = plan_bang_bang(path, np.ones(2), np.array([-1.0, 0.5]), np.array([1.0, 2.0]))
    assert plan.duration > 0
