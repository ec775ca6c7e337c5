"""Tests of timescale.plan.optimum: the true time-optimal traversal of the straight path."""

from __future__ import annotations

import dataclasses
import importlib.util
import math

import numpy as np
import pytest

from timescale.exceptions import InfeasibleError, SettingsError, UnknownRobotError
from timescale.model.catalogue import load_robot
from timescale.model.robot import Robot
from timescale.plan.optimum import (
    Optimum,
    inertial_rows,
    line_dynamics,
    time_optimal_line,
    time_optimal_line_nominal,
    time_optimal_profile,
)
from timescale.studies.bench.toppra import toppra_duration

PAPER_DQ = (math.pi / 4, math.pi / 4)
PAPER_M_HAT = (2.0, 0.1)
PAPER_LIMITS = (45.0, 4.0)

UR5_CASES = [
    ([0.0, 0.0, 0.0, 0.0, 0.0, 0.0], [2.0, -1.0, 1.5, -1.0, 1.0, 0.5]),
    ([0.0, -1.57, 1.57, 0.0, 0.0, 0.0], [1.0, -0.5, 0.5, 1.0, -1.0, 2.0]),
]
PANDA_CASES = [
    ([0.0, -0.5, 0.0, -2.0, 0.0, 1.5, 0.5], [1.5, 0.5, -1.0, -1.0, 1.0, 2.5, -1.0]),
    ([0.0, 0.0, 0.0, -1.5, 0.0, 1.5, 0.0], [-2.0, 1.0, 1.0, -0.5, -1.5, 3.0, 2.0]),
]
TWO_LINK_CASES = [([0.0, 0.0], list(PAPER_DQ)), ([0.0, 0.0], [-1.0, 2.0]), ([0.0, 2.0], [1.0, 1.0])]


# ---- fixtures ------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def two_link() -> Robot:
    try:
        return load_robot("two_link_direct_drive", gravity=9.8, geometry=False)
    except UnknownRobotError:  # pragma: no cover - the URDF is written by another change
        pytest.skip("robots/two_link_direct_drive.urdf is not there yet")


@pytest.fixture(scope="module")
def ur5() -> Robot:
    return load_robot("ur5", geometry=False)


@pytest.fixture(scope="module")
def panda() -> Robot:
    return load_robot("panda", geometry=False)


def no_viscous(robot: Robot) -> Robot:
    """The same arm without viscous friction (toppra cannot model it)."""
    return dataclasses.replace(robot, viscous=np.zeros(robot.n), model=robot.model.copy())


def bang_bang_duration(m_hat, tmin, tmax, dq) -> float:
    """Closed form t_f of eqs. (13)–(20), with the sign of a_i handled (NOTES.md)."""
    m_hat, tmin, tmax, dq = (np.asarray(v, dtype=float) for v in (m_hat, tmin, tmax, dq))
    span = np.max(np.abs(dq))
    a = dq / span
    hi = [
        (tmax[i] if a[i] > 0 else tmin[i]) / (m_hat[i] * a[i]) for i in range(a.size) if a[i] != 0
    ]
    lo = [
        (tmin[i] if a[i] > 0 else tmax[i]) / (m_hat[i] * a[i]) for i in range(a.size) if a[i] != 0
    ]
    sdd_max, sdd_min = min(hi), max(lo)
    sd_s = math.sqrt(2 * span / (1 / sdd_max + 1 / abs(sdd_min)))
    t_s = sd_s / sdd_max
    return t_s + sd_s / abs(sdd_min)


def torques(robot: Robot, opt: Optimum, s, sd, sdd) -> np.ndarray:
    """τ along the profile from the robot's own inverse dynamics, shape (m, n)."""
    return np.array(
        [
            robot.inverse_dynamics(opt.a * s[k] + opt.b, opt.a * sd[k], opt.a * sdd[k])
            for k in range(len(s))
        ]
    )


def assert_time_optimal_and_admissible(robot: Robot, opt: Optimum) -> None:
    """Torques and joint velocities (the URDF's, the default limits) inside the limits, and
    (almost) always one joint on a limit: a torque limit, or a velocity limit on a coast."""
    span = robot.torque_max - robot.torque_min
    # at the nodes, away from the rest points (where the Coulomb term is undefined)
    inner = slice(1, -1)
    tau = torques(robot, opt, opt.s[inner], opt.sd[inner], opt.sdd[inner])
    excess = (np.maximum(tau - robot.torque_max, robot.torque_min - tau) / span).max(axis=1)
    qd = np.abs(np.outer(opt.sd[inner], opt.a))
    assert np.all(qd <= robot.velocity_max * (1 + 1e-9))
    coast = np.any(qd >= robot.velocity_max * (1 - 1e-9), axis=1)
    # 1e-4 of the span; 3e-4 within two nodes of a coast on a velocity limit (the chord s̈ of
    # the segment that meets the flat MVC; it shrinks as about N^-1.2)
    near = np.convolve(coast.astype(float), np.ones(5), mode="same") > 0
    assert excess[~near].max(initial=0.0) < 1e-4
    assert excess.max() < 3e-4
    gap = np.minimum(np.abs(tau - robot.torque_max), np.abs(tau - robot.torque_min)) / span
    on_limit = np.any(gap < 1e-3, axis=1) | coast
    assert on_limit.mean() > 0.98
    # between the nodes (constant s̈ per segment): within a small discretisation error
    t = np.linspace(0.0, opt.duration, 1201)[1:-1]
    s, sd, sdd = opt.at_time(t)
    tau = torques(robot, opt, s, sd, sdd)
    excess = np.maximum(tau - robot.torque_max, robot.torque_min - tau) / span
    assert excess.max() < 5e-3


# ---- the nominal model: the bang-bang profile of Section 3 ---------------------------------
def test_nominal_paper_example_is_the_closed_form() -> None:
    lim = np.array(PAPER_LIMITS)
    opt = time_optimal_line_nominal(PAPER_M_HAT, -lim, lim, [0.0, 0.0], list(PAPER_DQ))
    closed = bang_bang_duration(PAPER_M_HAT, -lim, lim, PAPER_DQ)
    assert closed == pytest.approx(0.37366, abs=1e-5)
    assert opt.duration == pytest.approx(closed, rel=1e-3)
    assert opt.duration == pytest.approx(closed, rel=1e-9)  # in fact to rounding
    assert opt.s0 == 1.0 and opt.sf == pytest.approx(1 + math.pi / 4)
    np.testing.assert_allclose(opt.a, [1.0, 1.0])
    np.testing.assert_allclose(opt.b, [-1.0, -1.0])
    # s̈ = s̈max = min(45/2, 4/0.1) = 22.5 until t_s = t_f / 2, then s̈min = −22.5
    s, sd, sdd = opt.at_time(np.array([0.25, 0.75]) * opt.duration)
    np.testing.assert_allclose(sdd, [22.5, -22.5], rtol=1e-9)


@pytest.mark.parametrize(
    ("m_hat", "tmin", "tmax", "q_start", "q_goal"),
    [
        ((2.0, 0.1), (-45.0, -4.0), (45.0, 4.0), (0.2, -0.3), (-0.9, 0.6)),  # a_1 < 0
        ((1.0, 0.5, 3.0), (-10.0, -2.0, -30.0), (20.0, 5.0, 12.0), (0, 0, 0), (1.0, -0.4, 2.5)),
        ((1.0, 0.5), (-3.0, -1.0), (7.0, 1.0), (0.0, 1.0), (2.0, 1.0)),  # joint 2 does not move
    ],
)
def test_nominal_general_matches_closed_form(m_hat, tmin, tmax, q_start, q_goal) -> None:
    opt = time_optimal_line_nominal(m_hat, tmin, tmax, q_start, q_goal, grid=400)
    closed = bang_bang_duration(m_hat, tmin, tmax, np.subtract(q_goal, q_start))
    assert opt.duration == pytest.approx(closed, rel=1e-9)
    assert opt.model == "nominal"


def test_nominal_through_the_robot_entry_point(two_link: Robot) -> None:
    opt = time_optimal_line(
        two_link, [0.0, 0.0], list(PAPER_DQ), model="nominal", m_hat=PAPER_M_HAT
    )
    assert opt.duration == pytest.approx(0.37366, abs=1e-5)


# ---- the true model -----------------------------------------------------------------------
def test_paper_arm_true_model(two_link: Robot) -> None:
    opt = time_optimal_line(two_link, [0.0, 0.0], list(PAPER_DQ))
    assert opt.model == "true"
    # gravity, friction and the ±4 N m joint make the true optimum slower than the nominal plan
    assert 0.5 < opt.duration < 0.65
    assert_time_optimal_and_admissible(two_link, opt)


def test_a_torque_margin_keeps_its_share_of_the_torque_left_after_the_statics(
    two_link: Robot,
) -> None:
    """``torque_margin`` m leaves (1 − m) of the torque the statics leave: against the
    Appendix's closed-form dynamics (tests/reference_two_link.py, not Pinocchio) the torque on
    the optimum, M q̈ + C q̇ + g + b q̇ + f_C, stays within G + (1 − m)(τ^lim − G), G = g +
    f_C sgn(a), at every node (to the chord error, 1e-3 of the limit) and rides it somewhere;
    the optimum is slower than without; m = 0 is the optimum itself, bit for bit. A goal held
    at 99 % of joint 1's limit (τ^max lowered to g(q_f)/0.99) still plans with m = 2 %,
    where 2 % off the whole limit cannot hold it (refused)."""
    import reference_two_link as ref

    m = 0.1
    start, goal = np.zeros(2), np.array(PAPER_DQ)
    full = time_optimal_line(two_link, start, goal)
    opt = time_optimal_line(two_link, start, goal, torque_margin=m)
    zero = time_optimal_line(two_link, start, goal, torque_margin=0.0)
    np.testing.assert_array_equal(zero.sd, full.sd)
    assert opt.duration > full.duration
    a = opt.a
    s, sd, sdd = opt.s[1:-1], opt.sd[1:-1], opt.sdd_segment[1:]
    tau = np.array(
        [
            ref.inverse_dynamics(opt.a * x + opt.b, a * v, a * u)
            for x, v, u in zip(s, sd, sdd, strict=True)
        ]
    )
    G = np.array([ref.gravity_torque(opt.a * x + opt.b) for x in s]) + ref.FC * np.sign(a)
    hi, lo = G + (1 - m) * (ref.TAU_MAX - G), G + (1 - m) * (ref.TAU_MIN - G)
    tol = 1e-3 * ref.TAU_MAX
    assert np.all(tau <= hi + tol) and np.all(tau >= lo - tol)
    assert np.any((tau >= hi - tol) | (tau <= lo + tol))
    # a goal held at 99 % of the limit
    near = np.array([1.0, 0.0])
    hold = two_link.gravity_torque(near)[0]
    limit = [hold / 0.99, 4.0]
    kept = time_optimal_line(two_link, start, near, torque_max=limit, torque_margin=0.02)
    assert kept.duration > time_optimal_line(two_link, start, near, torque_max=limit).duration
    with pytest.raises(InfeasibleError, match="cannot hold still"):
        time_optimal_line(two_link, start, near, torque_max=[0.98 * x for x in limit])
    for bad in (-0.1, 1.0, math.nan):
        with pytest.raises(SettingsError, match="torque_margin"):
            time_optimal_line(two_link, start, goal, torque_margin=bad)


def test_grid_convergence(two_link: Robot) -> None:
    coarse = time_optimal_line(two_link, [0.0, 0.0], list(PAPER_DQ), grid=300)
    fine = time_optimal_line(two_link, [0.0, 0.0], list(PAPER_DQ), grid=3000)
    default = time_optimal_line(two_link, [0.0, 0.0], list(PAPER_DQ))
    assert coarse.duration == pytest.approx(fine.duration, rel=1e-4)
    assert default.duration == pytest.approx(fine.duration, rel=1e-5)


@pytest.mark.parametrize(("q_start", "q_goal"), TWO_LINK_CASES)
def test_two_link_admissible(two_link: Robot, q_start, q_goal) -> None:
    assert_time_optimal_and_admissible(two_link, time_optimal_line(two_link, q_start, q_goal))


@pytest.mark.parametrize(("q_start", "q_goal"), UR5_CASES)
def test_ur5_admissible(ur5: Robot, q_start, q_goal) -> None:
    assert_time_optimal_and_admissible(ur5, time_optimal_line(ur5, q_start, q_goal))


@pytest.mark.parametrize(("q_start", "q_goal"), PANDA_CASES)
def test_panda_admissible(panda: Robot, q_start, q_goal) -> None:
    assert_time_optimal_and_admissible(panda, time_optimal_line(panda, q_start, q_goal))


def test_boundary_conditions_and_kinematics(ur5: Robot) -> None:
    q_start, q_goal = UR5_CASES[0]
    opt = time_optimal_line(ur5, q_start, q_goal, grid=500)
    n = opt.n_segments
    assert n >= 500  # plus a node at each switch point
    assert opt.t.shape == opt.s.shape == opt.sd.shape == opt.sdd.shape == (n + 1,)
    assert opt.sdd_segment.shape == (n,)
    assert opt.sd[0] == 0.0 and opt.sd[-1] == 0.0
    assert opt.s[0] == opt.s0 == 1.0 and opt.s[-1] == opt.sf
    assert opt.t[0] == 0.0 and opt.t[-1] == opt.duration
    assert np.all(np.diff(opt.t) > 0) and np.all(np.diff(opt.s) > 0)
    assert np.all(opt.sd[1:-1] > 0) and np.all(opt.sd <= opt.mvc * (1 + 1e-9))
    # at_time reproduces the nodes, holds still outside [0, t_f], and is continuous
    s, sd, _ = opt.at_time(opt.t[:-1])
    np.testing.assert_allclose(s, opt.s[:-1], atol=1e-12)
    np.testing.assert_allclose(sd, opt.sd[:-1], atol=1e-12)
    assert opt.at_time(-1.0) == (opt.s0, 0.0, 0.0)
    assert opt.at_time(opt.duration) == (opt.sf, 0.0, 0.0)
    assert opt.at_time(opt.duration + 1.0) == (opt.sf, 0.0, 0.0)
    tt = np.linspace(0.0, opt.duration, 20001)
    s, sd, sdd = opt.at_time(tt)
    assert np.all(np.diff(s) >= -1e-12)
    assert np.max(np.abs(np.diff(sd))) < 1e-2 * np.max(sd)
    # ṡ is the time derivative of s
    np.testing.assert_allclose(np.gradient(s, tt)[1:-1], sd[1:-1], atol=2e-3 * np.max(sd))
    q, qd, qdd = opt.joint_trajectory(np.array([0.0, opt.duration]))
    assert q.shape == qd.shape == qdd.shape == (2, 6)
    np.testing.assert_allclose(q[0], q_start, atol=1e-12)
    np.testing.assert_allclose(q[1], q_goal, atol=1e-12)


def test_zero_length_motion(two_link: Robot) -> None:
    opt = time_optimal_line(two_link, [0.3, -0.2], [0.3, -0.2])
    assert opt.duration == 0.0 and opt.n_segments == 0
    assert opt.at_time(0.5) == (1.0, 0.0, 0.0)
    s, sd, sdd = opt.at_time(np.array([0.0, 1.0]))
    np.testing.assert_array_equal(s, [1.0, 1.0])
    assert time_optimal_line_nominal(1.0, -1.0, 1.0, [0.0], [0.0]).duration == 0.0


def test_joint_that_does_not_move_stays_within_limits(ur5: Robot) -> None:
    q_start = [0.0, -1.0, 1.0, 0.0, 0.0, 0.0]
    q_goal = [1.5, -1.0, 1.0, 0.0, 0.0, 0.0]  # only the shoulder pan moves
    opt = time_optimal_line(ur5, q_start, q_goal)
    assert np.count_nonzero(opt.a) == 1
    assert_time_optimal_and_admissible(ur5, opt)


def test_line_dynamics_reproduce_inverse_dynamics(two_link: Robot) -> None:
    a, b = np.array([1.0, -0.5]), np.array([-1.0, 0.3])
    s = np.array([1.0, 1.4, 1.9])
    A, B, D, G = line_dynamics(two_link, a, b, s)
    for k, (sd, sdd) in enumerate([(0.5, 2.0), (1.5, -3.0), (2.0, 0.0)]):
        tau = two_link.inverse_dynamics(a * s[k] + b, a * sd, a * sdd)
        np.testing.assert_allclose(A[k] * sdd + B[k] * sd**2 + D[k] * sd + G[k], tau, atol=1e-10)


@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_inertial_rows_are_one_rnea_per_point_bit_for_bit(name: str) -> None:
    """inertial_rows' batched RNEAs give, at every point, the bits of the definition evaluated
    a point at a time, A = rnea(q, 0, q′) − g and B = rnea(q, q′, q″) − g, and their torque
    A s̈ + B ṡ² + g is the arm's inverse dynamics at q̇ = q′ ṡ, q̈ = q′ s̈ + q″ ṡ² (eq. (1)
    without friction); rows given as strided views are read the same."""
    import pinocchio as pin

    robot = load_robot(name, geometry=False)
    rng = np.random.default_rng(3)
    m, n = 41, robot.n
    q = rng.uniform(robot.q_lower, robot.q_upper, (2 * m, n))[::2]  # a strided view
    d1, d2 = rng.normal(size=(m, n)), 5.0 * rng.normal(size=(m, n))
    g = np.array([robot.gravity_torque(x) for x in q])
    A, B = inertial_rows(robot, q, d1, d2, g)
    data, zero = robot.model.createData(), np.zeros(n)
    for j in range(m):
        a = pin.rnea(robot.model, data, q[j], zero, d1[j]) - g[j]
        b = pin.rnea(robot.model, data, q[j], d1[j], d2[j]) - g[j]
        assert A[j].tobytes() == a.tobytes() and B[j].tobytes() == b.tobytes()
        sd, sdd = 0.7, -1.3
        tau = pin.rnea(robot.model, data, q[j], d1[j] * sd, d1[j] * sdd + d2[j] * sd**2)
        np.testing.assert_allclose(A[j] * sdd + B[j] * sd**2 + g[j], tau, rtol=1e-12, atol=1e-9)
    assert A.flags.c_contiguous and B.flags.c_contiguous


def test_singular_arc_on_a_zero_inertia_velocity_limit() -> None:
    """Joint 2 has A = 0 and bounds ṡ² ≤ c(s) only: the optimum must slide along that MVC.

    With |s̈| ≤ 1 the optimal x = ṡ² is the largest 2-Lipschitz function below c and zero at
    both ends; c has a dip with steep sides (a tangent point) and gentle parts (a sliding arc).
    """
    s0, sf = 1.0, 4.0

    def c(s):
        return 0.8 + 3.0 * (s - 2.5) ** 2

    def coefficients(s):
        m = s.size
        zero = np.zeros((m, 2))
        A = np.column_stack([np.ones(m), np.zeros(m)])
        B = np.column_stack([np.zeros(m), 1.0 / c(s)])
        return A, B, zero, zero

    opt = time_optimal_profile(coefficients, s0, sf, [-1.0, -1.0], [1.0, 1.0], grid=1000)
    ss = np.linspace(s0, sf, 60001)
    h = ss[1] - ss[0]
    x = np.minimum(c(ss), np.minimum(2 * (ss - s0), 2 * (sf - ss)))
    for i in range(1, x.size):
        x[i] = min(x[i], x[i - 1] + 2 * h)
    for i in range(x.size - 2, -1, -1):
        x[i] = min(x[i], x[i + 1] + 2 * h)
    sd = np.sqrt(x)
    reference = float(np.sum(2 * h / (sd[1:] + sd[:-1])))
    assert opt.duration == pytest.approx(reference, rel=1e-4)
    assert np.all(opt.sd**2 <= c(opt.s) * (1 + 1e-9))
    assert np.all(np.abs(opt.sdd_segment) <= 1 + 1e-6)


# ---- errors --------------------------------------------------------------------------------
def test_gravity_beyond_the_limits_is_infeasible(ur5: Robot) -> None:
    with pytest.raises(InfeasibleError, match="cannot hold still") as info:
        time_optimal_line(ur5, UR5_CASES[0][0], UR5_CASES[0][1], torque_max=50.0)
    assert info.value.joint == "shoulder_lift_joint"
    with pytest.raises(InfeasibleError):  # also for a motion of zero length
        time_optimal_line(ur5, UR5_CASES[0][0], UR5_CASES[0][0], torque_max=50.0)


def test_too_weak_to_pass_the_horizontal_is_infeasible(two_link: Robot) -> None:
    """Past q1 = π/2 gravity plus Coulomb friction (40.2 + 7.5 N m) exceed the 45 N m motor.

    The arm can hold still everywhere (static friction), but starting at q1 = 1 rad it cannot
    gather the speed to coast over the top; toppra agrees.
    """
    with pytest.raises(InfeasibleError, match="cannot drive the arm forward") as info:
        time_optimal_line(two_link, [1.0, 0.0], [1.6, 0.0])
    assert info.value.joint == "joint1"
    assert time_optimal_line(two_link, [0.0, 0.0], [1.6, 0.0]).duration > 0  # with a run-up
    if importlib.util.find_spec("toppra") is not None:
        with pytest.raises(InfeasibleError):
            toppra_duration(no_viscous(two_link), [1.0, 0.0], [1.6, 0.0])


def test_bad_settings(two_link: Robot) -> None:
    with pytest.raises(SettingsError):
        time_optimal_line(two_link, [0, 0], [1, 1], grid=1)
    with pytest.raises(SettingsError):
        time_optimal_line(two_link, [0, 0], [1, 1], model="bogus")  # type: ignore[arg-type]
    with pytest.raises(SettingsError):
        time_optimal_line(two_link, [0, 0], [1, 1], model="nominal")
    with pytest.raises(SettingsError):
        time_optimal_line(two_link, [0, 0], [1, 1], s0=0.0)
    with pytest.raises(SettingsError):
        time_optimal_line_nominal([1.0, -1.0], -1.0, 1.0, [0, 0], [1, 1])


# ---- cross-check with toppra ---------------------------------------------------------------
def _toppra_cases(request: pytest.FixtureRequest):
    return [
        ("ur5", request.getfixturevalue("ur5"), UR5_CASES),
        ("panda", request.getfixturevalue("panda"), PANDA_CASES),
        ("two_link_direct_drive", request.getfixturevalue("two_link"), TWO_LINK_CASES),
    ]


def test_agrees_with_toppra_without_viscous_friction(request: pytest.FixtureRequest) -> None:
    pytest.importorskip("toppra")
    for name, robot, cases in _toppra_cases(request):
        arm = no_viscous(robot)
        for q_start, q_goal in cases:
            ours = time_optimal_line(arm, q_start, q_goal).duration
            theirs = toppra_duration(arm, q_start, q_goal, gridpoints=1001)
            diff = 100.0 * (theirs - ours) / ours
            print(f"{name} {q_goal}: ours {ours:.6f} s, toppra {theirs:.6f} s ({diff:+.3f} %)")
            assert abs(diff) < 2.0, (name, q_goal, ours, theirs)


def test_report_toppra_on_the_paper_arm_with_viscous_friction(
    two_link: Robot, record_property: pytest.RecordProperty
) -> None:
    """toppra ignores viscous friction; report (not assert) how much that changes t_f."""
    pytest.importorskip("toppra")
    ours = time_optimal_line(two_link, [0.0, 0.0], list(PAPER_DQ)).duration
    theirs = toppra_duration(two_link, [0.0, 0.0], list(PAPER_DQ), gridpoints=1001)
    diff = 100.0 * (theirs - ours) / ours
    record_property("toppra_vs_true_optimum_viscous_percent", diff)
    print(
        f"paper arm with viscous friction: ours {ours:.5f} s, toppra {theirs:.5f} s ({diff:+.2f} %)"
    )
    assert theirs < ours  # without the viscous losses toppra can only be faster


# ---- kinematic limits ----------------------------------------------------------------------
@pytest.mark.parametrize(
    ("m_hat", "tmin", "tmax", "vmax", "amax", "q_start", "q_goal"),
    [
        # the paper's example with ṡ capped at 3 rad/s by joint 2: a coast
        ((2.0, 0.1), (-45.0, -4.0), (45.0, 4.0), (10.0, 3.0), None, (0, 0), PAPER_DQ),
        # asymmetric torque limits, a joint that does not move, acceleration limits
        (
            (1.0, 0.5, 3.0),
            (-10.0, -2.0, -30.0),
            (20.0, 5.0, 12.0),
            (0.5, 9.0, math.inf),
            (math.inf, 4.0, 3.0),
            (0, 0, 0),
            (1.0, 0.0, 2.5),
        ),
        # only the acceleration limits bind
        ((1.0, 0.5), (-3.0, -1.0), (7.0, 1.0), None, (0.5, 0.5), (0.0, 1.0), (2.0, -0.5)),
    ],
    ids=["coast", "coast_and_accel", "accel_only"],
)
def test_nominal_optimum_with_kinematic_limits_is_the_bang_coast_bang_plan(
    m_hat, tmin, tmax, vmax, amax, q_start, q_goal
) -> None:
    """The phase-plane optimum of the nominal model (MVC capped by the velocity limits, the
    acceleration limits as a row of the s̈ bounds) reproduces the closed-form bang–coast–bang
    plan of timescale.plan.bang_bang: two independent algorithms, one duration (to the grid's
    error); its ṡ never exceeds the cap."""
    from timescale.plan.bang_bang import plan_bang_bang
    from timescale.plan.limits import Limits
    from timescale.plan.path import LinePath

    n = len(m_hat)
    inf = np.full(n, math.inf)
    vm = inf if vmax is None else np.array(vmax, dtype=float)
    am = inf if amax is None else np.array(amax, dtype=float)
    opt = time_optimal_line_nominal(
        m_hat, tmin, tmax, q_start, q_goal, grid=600, velocity_max=vm, accel_max=am
    )
    lim = Limits(np.array(tmin, float), np.array(tmax, float), vm, am)
    plan = plan_bang_bang(
        LinePath.between(np.array(q_start, float), np.array(q_goal, float)), np.array(m_hat), lim
    )
    # to the grid's O(N^-2) error where the coast meets the braking curve between two nodes
    # (2.4e-7 at N = 600; the bang-bang corners are exact)
    assert opt.duration == pytest.approx(plan.duration, rel=1e-6)
    assert np.all(opt.sd <= lim.path_velocity_max(opt.a) * (1 + 1e-12))
    if vmax is not None:
        assert plan.t_coast > 0
    without = time_optimal_line_nominal(m_hat, tmin, tmax, q_start, q_goal, grid=600)
    assert without.duration < opt.duration  # the limits bind: they cost time


def test_true_optimum_respects_the_urdf_velocity_limits(ur5: Robot) -> None:
    """By default the exact-model optimum uses the URDF velocity limits: the UR5 move of the
    issue coasts at shoulder_pan's 3.15 rad/s (|a| = 1), and is slower than the torque-only
    optimum (0.2096 s)."""
    from timescale.plan.limits import Limits

    q_start, q_goal = UR5_TOPPRA_CASE
    opt = time_optimal_line(ur5, q_start, q_goal)
    assert np.max(np.abs(np.outer(opt.sd, opt.a)) / ur5.velocity_max) == pytest.approx(
        1.0, rel=1e-9
    )
    torque_only = Limits.torque_only(ur5.torque_min, ur5.torque_max)
    fast = time_optimal_line(ur5, q_start, q_goal, limits=torque_only)
    assert fast.duration == pytest.approx(0.2096, abs=1e-4)
    assert opt.duration > 1.5 * fast.duration
    assert_time_optimal_and_admissible(ur5, opt)


#: the issue's UR5 cross-check: today 0.2096 s (torque only), toppra with the URDF velocity
#: and torque limits 0.3236 s
UR5_TOPPRA_CASE = ((0.1, -1.3, 1.1, -1.2, -1.4, 0.2), (1.0, -1.9, 1.6, -0.5, -0.6, -0.4))


@pytest.mark.parametrize(
    "accel", [None, (8.0, 8.0, 8.0, 20.0, 20.0, 20.0)], ids=["velocity", "velocity_and_accel"]
)
def test_agrees_with_toppra_under_velocity_and_acceleration_limits(ur5: Robot, accel) -> None:
    """With toppra's JointVelocityConstraint (the URDF's velocity limits) and
    JointAccelerationConstraint next to its torque constraint, toppra and the phase-plane
    optimum agree within 0.5 % on the issue's UR5 move (0.3236 s with velocity limits)."""
    pytest.importorskip("toppra")
    from timescale.plan.limits import Limits

    arm = no_viscous(ur5)
    limits = Limits.from_robot(arm, accel_max=accel)
    q_start, q_goal = UR5_TOPPRA_CASE
    ours = time_optimal_line(arm, q_start, q_goal, limits=limits).duration
    theirs = toppra_duration(arm, q_start, q_goal, limits=limits, gridpoints=1001)
    print(f"UR5 {accel}: ours {ours:.6f} s, toppra {theirs:.6f} s")
    assert ours == pytest.approx(theirs, rel=5e-3)
    if accel is None:
        assert ours == pytest.approx(0.3236, abs=5e-4)


def test_compiled_and_plain_python_passes_give_the_same_numbers() -> None:
    """The phase-plane passes (plan/phase_plane.py) run compiled by Numba and, with
    TIMESCALE_NUMBA=0, as plain Python on lists: the same operations in the same order, so the
    exact optimum on UR5 (6 joints, velocity limits) and the defaults' nominal plan on the
    paper's arm (varying gravity, viscous friction) agree to the last bit."""
    import os
    import subprocess
    import sys

    code = (
        "import numpy as np, math\n"
        "from timescale.model.catalogue import load_robot\n"
        "from timescale.plan.optimum import time_optimal_line\n"
        "from timescale.experiment import Task, prepare\n"
        "u = load_robot('ur5', geometry=False)\n"
        f"o = time_optimal_line(u, {UR5_CASES[0][0]}, {UR5_CASES[0][1]})\n"
        "r = load_robot('two_link_direct_drive', geometry=False)\n"
        "p = prepare(Task(r, np.zeros(2), np.array([2 * math.pi / 5, -math.pi / 4])))[0]\n"
        "print(repr(o.sd.tolist()), repr(o.t.tolist()), repr(p.sd.tolist()), repr(p.t.tolist()))\n"
    )
    outs = []
    for flag in ("1", "0"):
        env = {**os.environ, "TIMESCALE_NUMBA": flag}
        run = subprocess.run(
            [sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True
        )
        outs.append(run.stdout)
    assert outs[0] == outs[1] and len(outs[0]) > 1000


def test_time_at_inverts_the_profile() -> None:
    """Optimum.time_at: on the paper's nominal optimum (bang-bang, s̈ = ±22.5 1/s²) the time at
    s is the closed form √(2 (s − s0)/22.5) before the midpoint, t_f − √(2 (sf − s)/22.5)
    after it (so t_f/2 at the midpoint); on the UR5's true optimum it inverts at_time
    (time_at(s(t)) = t) wherever ṡ > 0; s outside [s0, sf] is clipped to the ends."""
    lim = np.array(PAPER_LIMITS)
    opt = time_optimal_line_nominal(PAPER_M_HAT, -lim, lim, [0.0, 0.0], list(PAPER_DQ))
    s = np.linspace(opt.s0, opt.sf, 41)
    mid = 0.5 * (opt.s0 + opt.sf)
    closed = np.where(
        s <= mid,
        np.sqrt(2.0 * (s - opt.s0) / 22.5),
        opt.duration - np.sqrt(np.maximum(2.0 * (opt.sf - s) / 22.5, 0.0)),
    )
    np.testing.assert_allclose(opt.time_at(s), closed, atol=1e-9)
    assert opt.time_at(opt.s0 - 1.0) == 0.0 and opt.time_at(opt.sf + 1.0) == opt.duration
    ur5 = load_robot("ur5", geometry=False)
    true = time_optimal_line(ur5, *UR5_CASES[0])
    t = np.linspace(0.0, true.duration, 201)[1:-1]
    s_t, sd_t, _ = true.at_time(t)
    np.testing.assert_allclose(true.time_at(s_t), t, rtol=0, atol=1e-9 * true.duration)
    assert np.all(sd_t > 0)
