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
from conftest import arm_line_torque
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
from timescale.plan.limits import Limits
from timescale.plan.path import LinePath

# ---- an asymmetric two-joint task: joint 2 moves backwards and binds the acceleration -------
ASYM_START = np.array([0.0, 0.2])
ASYM_GOAL = np.array([0.6, -0.1])  # a = (1, −0.5)
ASYM_M_HAT = np.array([1.0, 0.5])
ASYM_TMIN = np.array([-5.0, -1.5])
ASYM_TMAX = np.array([30.0, 2.0])


def _asym_plan() -> BangBangPlan:
    path = LinePath.between(ASYM_START, ASYM_GOAL)
    return plan_bang_bang(path, ASYM_M_HAT, Limits.torque_only(ASYM_TMIN, ASYM_TMAX))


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
    plan = plan_bang_bang(path, ASYM_M_HAT, Limits.torque_only(tmin, tmax))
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
        Limits.torque_only(np.array([-5.0, -1e-6, -1.5]), np.array([30.0, 1e-6, 2.0])),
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
    plan = plan_bang_bang(LinePath.between(q, q), np.ones(2), Limits.torque_only(-1.0, np.ones(2)))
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
        plan_bang_bang(path, np.array(m_hat), Limits.torque_only(-1.0, np.ones(2)))


def test_limits_argument_takes_a_limits_and_the_old_arrays_with_a_warning() -> None:
    """plan_bang_bang(path, m_hat, limits): the form the README showed before, (τ^min, τ^max)
    with or without the joint names after them, gives the plan of
    Limits.torque_only(τ^min, τ^max) bit for bit, with a DeprecationWarning naming
    Limits.torque_only; one array alone, or a Limits with arrays after it, is refused with a
    one-line SettingsError naming limits."""
    path = LinePath.between(ASYM_START, ASYM_GOAL)
    new = plan_bang_bang(path, ASYM_M_HAT, Limits.torque_only(ASYM_TMIN, ASYM_TMAX))
    names = ("shoulder", "elbow")
    for old_args in ((ASYM_TMIN, ASYM_TMAX), (ASYM_TMIN, ASYM_TMAX, names)):
        with pytest.warns(DeprecationWarning, match=r"Limits\.torque_only"):
            old = plan_bang_bang(path, ASYM_M_HAT, *old_args)
        for name in ("sdd_max", "sdd_min", "t_switch", "duration", "s_switch", "sd_switch"):
            assert getattr(old, name) == getattr(new, name), name
        np.testing.assert_array_equal(old.torque_min, ASYM_TMIN)
        np.testing.assert_array_equal(old.torque_max, ASYM_TMAX)
    assert old.limits is not None and old.limits.joint_names == names
    with pytest.warns(DeprecationWarning), pytest.raises(InfeasibleError, match="elbow"):
        plan_bang_bang(path, ASYM_M_HAT, ASYM_TMIN, [30.0, -1.0], joint_names=names)
    for bad in ((ASYM_TMIN,), (Limits.torque_only(ASYM_TMIN, ASYM_TMAX), ASYM_TMAX)):
        with pytest.raises(SettingsError, match="limits") as info:
            plan_bang_bang(path, ASYM_M_HAT, *bad)
        assert "\n" not in str(info.value)
    with pytest.raises(SettingsError, match=r"Limits\.torque_only"):
        plan_bang_bang(path, ASYM_M_HAT, ASYM_TMIN)


def test_limits_not_straddling_zero_raise_infeasible_naming_joint() -> None:
    """A moving joint with τ^min ≥ 0 cannot brake: InfeasibleError names the joint; the same
    limits on a joint that does not move are accepted."""
    path = LinePath.between(np.zeros(2), np.array([1.0, 0.0]))
    with pytest.raises(InfeasibleError, match="elbow"):
        plan_bang_bang(
            LinePath.between(np.zeros(2), np.ones(2)),
            np.ones(2),
            Limits.torque_only(np.array([-1.0, 0.5]), np.array([1.0, 2.0])),
            joint_names=("shoulder", "elbow"),
        )
    plan = plan_bang_bang(path, np.ones(2), Limits.torque_only([-1.0, 0.5], [1.0, 2.0]))
    assert plan.duration > 0


# ---- kinematic limits: bang–coast–bang ------------------------------------------------------------
def _lp_min_time_joint_limits(
    a: np.ndarray,
    k: np.ndarray,
    tmin: np.ndarray,
    tmax: np.ndarray,
    vmax: np.ndarray,
    amax: np.ndarray,
    L: float,
    bracket: tuple[float, float],
    N: int = 300,
) -> tuple[float, np.ndarray]:
    """Minimum rest-to-rest time over piecewise-constant s̈_k on N steps, with every joint's own
    limits as LP rows (torque k_i u_j ∈ [τ_i^min, τ_i^max], |a_i u_j| ≤ α_i and |a_i v_j| ≤ v_i
    on the step-end speeds v_j = v_{j−1} + h u_j): nothing of the closed form (no s-space bounds,
    no phase structure). Bisection on T (inside ``bracket``) of the largest distance
    h Σ v_j (exact for piecewise-constant s̈); returns (T, [0, v_1, …, v_N])."""
    from scipy import sparse

    eye = sparse.identity(N, format="csr")
    zero = sparse.csr_matrix((N, N))
    rows, rhs = [], []

    def add(block: sparse.csr_matrix, coef: float, bound: float) -> None:
        if coef != 0 and math.isfinite(bound):
            rows.append(coef * block)
            rhs.append(np.full(N, bound))

    on_u, on_v = sparse.hstack([eye, zero]), sparse.hstack([zero, eye])
    for i in range(a.size):
        add(on_u, k[i], tmax[i])
        add(on_u, -k[i], -tmin[i])
        for sign in (1.0, -1.0):
            add(on_u, sign * abs(a[i]), amax[i])
            add(on_v, sign * abs(a[i]), vmax[i])
    A_ub = sparse.vstack(rows) if rows else None
    b_ub = np.concatenate(rhs) if rhs else None
    shift = sparse.eye(N, k=-1, format="csr")

    def best(T: float) -> tuple[float, np.ndarray]:
        h = T / N
        A_eq = sparse.hstack([-h * eye, eye - shift])  # v_j − v_{j−1} − h u_j = 0
        A_eq = sparse.vstack([A_eq, sparse.hstack([zero[:1], eye[-1:]])])  # v_N = 0
        cost = np.concatenate([np.zeros(N), -h * np.ones(N)])
        res = linprog(
            cost,
            A_ub=A_ub,
            b_ub=b_ub,
            A_eq=A_eq,
            b_eq=np.zeros(N + 1),
            bounds=[(None, None)] * (2 * N),
            method="highs",
        )
        assert res.status == 0
        return -float(res.fun), np.concatenate([[0.0], res.x[N:]])

    lo, hi = bracket
    assert best(lo)[0] < L <= best(hi)[0]
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        if best(mid)[0] < L:
            lo = mid
        else:
            hi = mid
    return hi, best(hi)[1]


def _random_limits(seed: int, n: int) -> dict[str, np.ndarray]:
    """Random asymmetric torque limits, m̂, a start and goal with one joint that does not move,
    velocity limits that bind (or not) and acceleration limits on some joints."""
    rng = np.random.default_rng(seed)
    start = rng.uniform(-1, 1, n)
    goal = start + rng.uniform(-1.5, 1.5, n)
    goal[rng.integers(n)] = start[rng.integers(n)]  # maybe a joint that does not move
    still = rng.integers(n)
    goal[still] = start[still]
    return {
        "start": start,
        "goal": goal,
        "m_hat": rng.uniform(0.2, 3.0, n),
        "tmin": -rng.uniform(1.0, 40.0, n),
        "tmax": rng.uniform(1.0, 40.0, n),
        "vmax": np.where(rng.random(n) < 0.8, rng.uniform(0.3, 4.0, n), math.inf),
        "amax": np.where(rng.random(n) < 0.5, rng.uniform(2.0, 30.0, n), math.inf),
    }


#: seeds 1, 2, 7 coast; 6 is acceleration-limited; 8, 10, 11 coast and are acceleration-limited
#: (11 on both s̈ bounds); every case has a joint that does not move
@pytest.mark.parametrize("seed", [0, 1, 2, 3, 6, 7, 8, 10, 11])
def test_bang_coast_bang_is_the_linear_programs_minimum_time(seed: int) -> None:
    """Under torque, velocity and acceleration limits together (asymmetric torque limits, a joint
    that does not move, some joints unlimited), the closed-form t_f equals the minimum time of an
    LP over all piecewise-constant s̈ with every joint's limits as its own rows (no bang–bang or
    coast structure assumed), to the LP's O(1/N) discretisation; the LP's velocity peak is the
    plan's ṡ_max where the plan coasts; the plan's joint velocities and accelerations stay
    within the limits."""
    n = 2 + seed % 3
    d = _random_limits(seed, n)
    path = LinePath.between(d["start"], d["goal"])
    limits = Limits(d["tmin"], d["tmax"], d["vmax"], d["amax"])
    plan = plan_bang_bang(path, d["m_hat"], limits)
    a = path.a
    if plan.duration == 0.0:
        return
    bracket = (0.5 * plan.duration, 2.0 * plan.duration)  # where to look, not the answer
    T, sd = _lp_min_time_joint_limits(
        a, d["m_hat"] * a, d["tmin"], d["tmax"], d["vmax"], d["amax"], path.length, bracket
    )
    assert plan.duration == pytest.approx(T, rel=2e-3)
    if plan.t_coast > 0:
        assert float(np.max(sd)) == pytest.approx(plan.sd_max, rel=1e-6)
    t = np.linspace(0.0, plan.duration, 2001)
    _, qd, qdd = plan.joints_at_time(t)
    assert np.all(np.abs(qd) <= d["vmax"] * (1 + 1e-12))
    assert np.all(np.abs(qdd) <= d["amax"] * (1 + 1e-12))
    tau = plan.nominal_torque(t)
    assert np.all(tau <= d["tmax"] * (1 + 1e-12)) and np.all(tau >= d["tmin"] * (1 + 1e-12))


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 6))
def test_bang_coast_bang_follows_the_phase_plane_limit_curve(seed: int, n: int) -> None:
    """Phase-plane check on random limits: ṡ(t) at every time equals the largest speed the
    limits allow at s(t), min(sqrt(2 s̈^max (s − s0)), ṡ_max, sqrt(2 |s̈^min| (s_f − s))) (the
    time-optimal profile is the lowest of the acceleration curve from rest, the velocity cap and
    the braking curve into rest); s̈^max, s̈^min, ṡ_max are recomputed here joint by joint from
    the limits; the boundary conditions (6) hold and s, ṡ are continuous at t_s and t_b."""
    d = _random_limits(seed, n)
    path = LinePath.between(d["start"], d["goal"])
    plan = plan_bang_bang(path, d["m_hat"], Limits(d["tmin"], d["tmax"], d["vmax"], d["amax"]))
    a = path.a
    moving = a != 0
    if not np.any(moving):
        assert plan.duration == 0.0
        return
    k = d["m_hat"] * a
    A = min(
        *[(d["tmax"][i] if k[i] > 0 else d["tmin"][i]) / k[i] for i in np.flatnonzero(moving)],
        *[d["amax"][i] / abs(a[i]) for i in np.flatnonzero(moving)],
        math.inf,
    )
    D = max(
        *[(d["tmin"][i] if k[i] > 0 else d["tmax"][i]) / k[i] for i in np.flatnonzero(moving)],
        *[-d["amax"][i] / abs(a[i]) for i in np.flatnonzero(moving)],
        -math.inf,
    )
    V = min([d["vmax"][i] / abs(a[i]) for i in np.flatnonzero(moving)] + [math.inf])
    assert (plan.sdd_max, plan.sdd_min, plan.sd_max) == pytest.approx((A, D, V), rel=1e-12)
    t = np.linspace(0.0, plan.duration, 4001)
    s, sd, _ = plan.at_time(t)
    limit = np.minimum(
        np.minimum(np.sqrt(2 * A * np.maximum(s - path.s0, 0)), V),
        np.sqrt(2 * -D * np.maximum(path.sf - s, 0)),
    )
    np.testing.assert_allclose(sd, limit, atol=1e-6 * max(1.0, float(np.max(sd))))
    assert plan.at_time(plan.duration)[0] == pytest.approx(path.sf, rel=1e-12)
    for tk in (plan.t_switch, plan.t_brake):
        eps = 1e-9 * plan.duration
        left, right = plan.at_time(np.array([tk - eps, tk + eps]))[:2]
        assert left[1] == pytest.approx(left[0], abs=1e-6)
        assert right[1] == pytest.approx(right[0], abs=1e-6 * max(1.0, plan.sd_switch))
    for tt in t[::97]:
        assert plan.sample(float(tt)) == pytest.approx(
            tuple(float(x) for x in plan.at_time(float(tt))), abs=1e-12
        )


def test_velocity_limit_that_does_not_bind_gives_the_paper_plan_bit_for_bit(
    paper_plan: BangBangPlan,
) -> None:
    """The paper's arm has <limit velocity="10"> and its plan peaks at ṡ_s = 4.2: with the
    velocity limits the plan is the torque-only plan of eqs. (12)–(20), every number and every
    sample equal (not approximately: bit for bit), with t_coast = 0 and t_b = t_s."""
    path = paper_plan.path
    limited = plan_bang_bang(
        path,
        paper_plan.m_hat,
        Limits(
            paper_plan.torque_min, paper_plan.torque_max, np.full(2, 10.0), np.full(2, math.inf)
        ),
    )
    assert limited.t_coast == 0.0 and limited.t_brake == limited.t_switch
    for name in ("sdd_max", "sdd_min", "t_switch", "duration", "s_switch", "sd_switch"):
        assert getattr(limited, name) == getattr(paper_plan, name), name
    t = np.linspace(-0.1, 0.5, 601)
    for x, y in zip(limited.at_time(t), paper_plan.at_time(t), strict=True):
        np.testing.assert_array_equal(x, y)
    for tt in t:
        assert limited.sample(float(tt)) == paper_plan.sample(float(tt))


def test_velocity_limit_coasts_at_the_cap_in_closed_form() -> None:
    """The paper's example with v = 3 rad/s on joint 2 (a = (1, 1), so ṡ_max = 3 < 4.2): accelerate
    at 22.5 to ṡ = 3 (t_s = 3/22.5), coast, brake at −22.5: t_f = L/ṡ_max + ṡ_max/22.5, the known
    time of a trapezoidal profile; summary() lists the phases and the binding joint."""
    path = LinePath.between(np.zeros(2), np.full(2, math.pi / 4))
    lim = Limits(
        np.array([-45.0, -4.0]),
        np.array([45.0, 4.0]),
        np.array([10.0, 3.0]),
        np.full(2, math.inf),
        ("joint1", "joint2"),
    )
    plan = plan_bang_bang(path, np.array([2.0, 0.1]), lim)
    assert plan.t_switch == pytest.approx(3.0 / 22.5, rel=1e-14)
    assert plan.duration == pytest.approx(path.length / 3.0 + 3.0 / 22.5, rel=1e-14)
    assert plan.t_coast == pytest.approx(path.length / 3.0 - 3.0 / 22.5, rel=1e-13)
    summary = plan.summary()
    assert summary["profile"] == "bang-coast-bang"
    assert summary["velocity_limited_by"] == "joint2" and summary["sd_max"] == 3.0
    assert summary["phases"]["coast"] == [plan.t_switch, plan.t_brake]
    assert plan.sample(0.5 * (plan.t_switch + plan.t_brake))[1:] == (3.0, 0.0)


# ---- the nominal plan under limits that follow the line (timescale.plan.line_plan) --------------
def _line_task(
    robot: Robot, start: list[float], goal: list[float], line_rows: str = "nominal"
) -> tuple:
    """The defaults' nominal plan of ``robot`` on start → goal with ``line_rows`` (the nominal
    rows alone unless asked: the both-rows plan has tests of its own), its m̂ and task."""
    from timescale.experiment import Task, prepare

    task = Task(robot, np.array(start), np.array(goal), line_rows=line_rows)
    plan, m_hat, _ = prepare(task)
    return plan, m_hat, task


def _line_plan_cases(arm: Callable[[str], Robot], line_rows: str = "nominal") -> list[tuple]:
    return [
        _line_task(
            arm("two_link_direct_drive"), [0.0, 0.0], [2 * math.pi / 5, -math.pi / 4], line_rows
        ),
        _line_task(
            arm("ur5"),
            [0.0, -1.57, 1.57, 0.0, 0.0, 0.0],
            [1.0, -0.5, 0.5, 1.0, -1.0, 2.0],
            line_rows,
        ),
        _line_task(
            arm("panda"),
            [0.0, -0.5, 0.0, -2.0, 0.0, 1.5, 0.5],
            [1.0, 0.3, -0.6, -1.2, 0.6, 2.2, -0.4],
            line_rows,
        ),
    ]


@pytest.mark.parametrize("offset", [None, [1.0, -0.3]])
@pytest.mark.parametrize("vmax", [math.inf, 0.15])
def test_line_plan_with_constant_limits_is_the_closed_form_bit_for_bit(offset, vmax) -> None:
    """Where the limits are the same at every point of the line (a constant torque offset G,
    no viscous friction) plan_line returns the closed form of eqs. (12)–(20) for the torque
    left, τ − G, every number identical, with the controllers' limits the ones given; with
    G = 0 that is the paper's plan under the task's limits, bit for bit."""
    from timescale.plan.line_plan import plan_line

    path = LinePath.between(ASYM_START, ASYM_GOAL)
    lim = Limits(ASYM_TMIN, ASYM_TMAX, np.array([math.inf, vmax]), np.full(2, math.inf))
    G0 = np.zeros(2) if offset is None else np.array(offset)
    fn = None if offset is None else (lambda s: np.broadcast_to(G0, (s.size, 2)))
    plan = plan_line(path, ASYM_M_HAT, lim, torque_offset=fn)
    room = Limits(ASYM_TMIN - G0, ASYM_TMAX - G0, lim.velocity_max, lim.accel_max)
    expected = plan_bang_bang(path, ASYM_M_HAT, room)
    assert type(plan) is BangBangPlan and plan.limits is lim
    for name in ("sdd_max", "sdd_min", "t_switch", "duration", "s_switch", "sd_switch", "t_coast"):
        assert getattr(plan, name) == getattr(expected, name), name
    assert (plan.t_coast > 0) == (vmax < 1)  # the cap binds in one case
    if offset is None:
        paper = plan_bang_bang(path, ASYM_M_HAT, lim)
        assert plan.duration == paper.duration and plan.t_switch == paper.t_switch


def test_phase_plane_on_constant_limits_is_the_closed_form() -> None:
    """The one phase-plane algorithm (plan/phase_plane.py) on the canonical rows of constant
    limits, torque offset included: the bang-bang plan of the closed form to 1e-12 in t_f, and
    s(t), ṡ(t) to 1e-12 at a thousand times (the switch node is inserted where the chords
    cross, exact for constant bounds)."""
    from timescale.plan import phase_plane
    from timescale.plan.optimum import profile_to_optimum

    path = LinePath.between(ASYM_START, ASYM_GOAL)
    G0 = np.array([1.0, -0.3])
    closed = plan_bang_bang(path, ASYM_M_HAT, Limits.torque_only(ASYM_TMIN - G0, ASYM_TMAX - G0))
    nodes, dsdxi = phase_plane.grid(path.s0, path.sf, 1000)
    G = np.broadcast_to(G0, (nodes.size, 2))
    zero = np.zeros(G.shape)
    A = np.broadcast_to(ASYM_M_HAT * path.a, G.shape)
    rows = phase_plane.canonical_rows(nodes, A, zero, zero, G, ASYM_TMIN, ASYM_TMAX, ("j1", "j2"))
    opt = profile_to_optimum(phase_plane.solve(nodes, dsdxi, rows), path.a, path.b, "nominal")
    assert opt.duration == pytest.approx(closed.duration, rel=1e-12)
    ts = np.linspace(0.0, 1.01 * closed.duration, 1001)
    ours = np.array([opt.sample(t)[:2] for t in ts])
    theirs = np.array([closed.sample(t)[:2] for t in ts])
    np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-12)


@pytest.mark.parametrize("line_rows", ["nominal", "both"])
def test_line_plan_torque_stays_within_the_limits_and_rides_one(
    arm: Callable[[str], Robot], line_rows: str
) -> None:
    """A physical invariant of the defaults' plan, on the paper's arm (the issue's goal), UR5
    and the Panda: the nominal torque m̂ a s̈ + b a ṡ + ĝ(q(s)) + f_C sgn(a), computed here
    from Pinocchio's gravity and the URDF's friction, stays within [τ^min, τ^max] at every
    node (to 1e-3 of the range: a segment's s̈ is the chord of the RK4 curve, whose bound
    moves along it), and, time-optimality, at every node of the moving part something binds:
    a torque within 1e-3 of a limit, a joint at its velocity limit or the acceleration cap.
    With ``line_rows="both"`` the plan obeys the URDF's rows too: the true arm's own torque
    along it (Pinocchio's RNEA plus the URDF's friction, ``arm_line_torque``, not the
    planner's rows) stays inside as well, the binding torque may be either, and the plan is
    never faster than the exact-model optimum under the same limits, whose rows it obeys."""
    from timescale.plan.optimum import time_optimal_line

    for plan, m_hat, task in _line_plan_cases(arm, line_rows):
        robot, path = task.robot, plan.path
        s = plan.s
        g = np.array([robot.gravity_torque(path(x)) for x in s])
        u = np.append(plan.sdd_segment, plan.sdd_segment[-1])
        tau = (
            np.outer(u, m_hat * path.a)
            + np.outer(plan.sd, robot.viscous * path.a)
            + g
            + robot.coulomb * np.sign(path.a)
        )
        torques = [tau] if line_rows == "nominal" else [tau, arm_line_torque(robot, plan)]
        span = robot.torque_max - robot.torque_min
        at_torque = np.zeros(s.size, dtype=bool)
        for torque in torques:
            assert np.all(torque <= robot.torque_max + 1e-3 * span), robot.name
            assert np.all(torque >= robot.torque_min - 1e-3 * span), robot.name
            at_torque |= np.any(
                (torque >= robot.torque_max - 1e-3 * span)
                | (torque <= robot.torque_min + 1e-3 * span),
                axis=1,
            )
        vmax = plan.limits.velocity_max
        at_speed = np.any(np.abs(np.outer(plan.sd, path.a)) >= (1 - 1e-6) * vmax, axis=1)
        cap = plan.limits.path_accel_max(path.a)
        at_accel = np.abs(u) >= (1 - 1e-6) * cap
        inner = slice(1, -1)
        assert np.all((at_torque | at_speed | at_accel)[inner]), robot.name
        if line_rows == "both":
            limits = plan.limits
            exact = time_optimal_line(robot, path.start, path.goal, limits=limits).duration
            assert plan.duration >= exact * (1 - 1e-3), robot.name


def test_line_plan_agrees_with_toppra_on_the_same_constraints(
    arm: Callable[[str], Robot],
) -> None:
    """toppra (an independent implementation of the phase-plane optimum) on the same
    constraints: τ = m̂ q̈ + g(q) + f_C sgn(q̇) within the torque limits (JointTorqueConstraint
    with Pinocchio's gravity and fs_coef = f_C), the URDF's velocity limits; toppra cannot take
    viscous friction, so the plan here has none. Durations within 0.5 %."""
    pytest.importorskip("toppra")
    import toppra
    import toppra.algorithm
    import toppra.constraint
    import toppra.interpolator

    from timescale.plan.line_plan import LinePlan, plan_line

    for plan0, m_hat, task in _line_plan_cases(arm):
        robot, path = task.robot, plan0.path
        limits = Limits.from_robot(robot)
        friction = robot.coulomb * np.sign(path.a)

        def offset(s, robot=robot, path=path, friction=friction):
            return np.array([robot.gravity_torque(path(x)) for x in s]) + friction

        plan = plan_line(path, m_hat, limits, torque_offset=offset)
        assert isinstance(plan, LinePlan)

        def inv_dyn(q, qd, qdd, robot=robot, m_hat=m_hat):
            return m_hat * qdd + robot.gravity_torque(q)

        constraints = [
            toppra.constraint.JointTorqueConstraint(
                inv_dyn, np.column_stack([limits.torque_min, limits.torque_max]), robot.coulomb
            ),
            toppra.constraint.JointVelocityConstraint(
                np.column_stack([-limits.velocity_max, limits.velocity_max])
            ),
        ]
        tp_path = toppra.interpolator.PolynomialPath(
            np.column_stack([path.b, path.a]), s_start=path.s0, s_end=path.sf
        )
        algo = toppra.algorithm.TOPPRA(
            constraints, tp_path, gridpoints=np.linspace(path.s0, path.sf, 1001)
        )
        traj = algo.compute_trajectory(0, 0)
        assert traj is not None, robot.name
        assert plan.duration == pytest.approx(float(traj.duration), rel=5e-3), robot.name


def test_line_plan_refuses_bad_offsets_and_a_line_it_cannot_hold() -> None:
    """Offsets of the wrong shape: SettingsError naming them; a torque offset beyond a limit
    somewhere on the line: InfeasibleError naming the joint and the point, before any pass."""
    from timescale.plan.line_plan import plan_line

    path = LinePath.between(ASYM_START, ASYM_GOAL)
    lim = Limits.torque_only(ASYM_TMIN, ASYM_TMAX, ("j1", "j2"))
    with pytest.raises(SettingsError, match="torque_offset"):
        plan_line(path, ASYM_M_HAT, lim, torque_offset=lambda s: np.zeros((s.size, 3)))
    with pytest.raises(SettingsError, match="viscous"):
        plan_line(path, ASYM_M_HAT, lim, viscous=np.array([-1.0, 0.0]))

    def steep(s: np.ndarray) -> np.ndarray:
        return np.column_stack([np.zeros(s.size), 3.0 * (s - path.s0) / path.length])

    with pytest.raises(InfeasibleError, match="cannot hold still") as info:
        plan_line(path, ASYM_M_HAT, lim, torque_offset=steep)
    assert info.value.joint == "j2"


def test_the_plan_cost_benchmark_prints_a_row_per_arm(capsys) -> None:  # type: ignore[no-untyped-def]
    """``python -m timescale.studies.bench.plan_cost``: one row per arm with the four CPU times
    (passes, rows, gravity, the whole plan_line), each a positive number."""
    from timescale.studies.bench.plan_cost import main

    main(["two_link_direct_drive", "--grid", "100", "--rounds", "2"])
    lines = capsys.readouterr().out.splitlines()
    assert "[target passes ≤ 2 ms]" in lines[0]
    row = lines[-1].split()
    assert row[0] == "two_link_direct_drive" and row[1] == "2"
    assert all(float(x) > 0 for x in row[2:6])
