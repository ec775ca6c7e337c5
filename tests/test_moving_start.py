"""A start while moving (issue 22, item 1): the lead-in path of :func:`experiment.moving_start`,
the phase-plane passes from ṡ(0) > 0 (toppra's ``sd_start`` as the independent reference),
and runs whose reference starts at the arm's own velocity and arrive within the limits; a
start above a (lowered) velocity limit, braked at the torque-limited rate (the closed form
ṡ² = ṡ₀² − 2 β s on the straight lead-in) until inside, then planned as usual."""

from __future__ import annotations

import dataclasses
import importlib.util

import numpy as np
import pytest

from timescale.exceptions import SettingsError
from timescale.experiment import Task, moving_start, prepare, run, start_above_limits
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
    move together from the first instant), stays within the velocity limits (1 + 1e-9, as
    along any path: tests/test_path_control.py), and the arm arrives; the summary's start is
    the start given, and its verdict has no block for a start above the limits."""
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
            assert ratio <= 1.0 + 1e-9, (name, ratio)
            assert res.arrived(task.goal_tol), (name, v0)
            assert "start_above_limits" not in rep.summary["schemes"][name]["verdict"]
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


#: a start above the limits: the velocity scale, and the start at 1.5 × the lowered cap along U
SCALE = 0.5
U = np.array([0.6, -0.5, 0.0, 0.4, 0.3, -0.2]) / np.linalg.norm([0.6, -0.5, 0.0, 0.4, 0.3, -0.2])


def _above(ur5) -> tuple[np.ndarray, float, float]:  # type: ignore[no-untyped-def]
    """(q̇₀, ṡ₀, ṡ_cap): q̇₀ = ṡ₀ U at 1.5 × the lowered limit's cap ṡ_cap along U."""
    vmax = SCALE * ur5.velocity_max
    moving = U != 0.0
    cap = float(np.min(vmax[moving] / np.abs(U[moving])))
    return 1.5 * cap * U, 1.5 * cap, cap


def test_a_start_above_the_limits_brakes_at_the_torque_rate_then_stays_inside(ur5) -> None:
    """From 1.5 × a lowered velocity limit (the paper's nominal plan: m̂ q̈ = τ, no gravity
    or friction) the plan's ṡ falls monotonically along the straight lead-in as the closed
    form ṡ² = ṡ₀² − 2 β (s − s0), β = min_i τ_i^max/(m̂_i |u_i|) the deceleration the torque
    gives (UR5's limits are symmetric), to 1e-9, until it is inside the cap; from then on
    |q_d,i′ ṡ| ≤ (1 + 1e-9) v_i at 20001 times, between the plan's nodes too."""
    v0, w, cap = _above(ur5)
    task = Task(ur5, START, GOAL, start_velocity=v0, velocity_scale=SCALE, derived_limits=False)
    plan, m_hat, _ = prepare(task)
    path = plan.path
    assert plan.sd[0] == pytest.approx(w, rel=1e-12)
    moving = U != 0.0
    beta = float(np.min(ur5.torque_max[moving] / (m_hat[moving] * np.abs(U[moving]))))
    k = int(np.flatnonzero(plan.sd <= cap)[0])  # the first node inside
    s_in = plan.s[k]
    assert 0 < k and s_in < path.bounds[1]  # braked on the straight lead-in
    braking = plan.sd[: k + 1]
    assert np.all(np.diff(braking) < 0.0)
    closed = w * w - 2.0 * beta * (plan.s[: k + 1] - path.s0)
    np.testing.assert_allclose(braking**2, closed, rtol=1e-9)
    t_in = float(plan.t[k])
    t = np.linspace(t_in, plan.duration, 20001)
    _, v, _ = plan.joint_trajectory(t)
    assert float(np.max(np.abs(v) / (SCALE * ur5.velocity_max))) <= 1.0 + 1e-9


def test_runs_from_above_the_limits_arrive_and_the_verdict_says_when_they_got_inside(ur5) -> None:
    """The defaults from 1.5 × a lowered velocity limit: every scheme arrives with no torque
    beyond a limit; the verdict's ``start_above_limits`` gives the start's ratio (1.5), when
    the reference and the arm got inside and their largest ratios from the reference's time
    on (the arm's within 1.01), consistent with the series; tracking's
    reference (the plan's own s(t)) stays inside to 1e-9 from then on and its verdict has no
    line (a copy of its run with the reference at 1.01 v_max later on gets one). Dahl–Nielsen's and time scaling's references approach the cap from above at the
    velocity barrier's rate and stay within 1 + 1e-9 (a RK4 step across the path's break
    where the lead-in meets the arc left them 6.2e-6 over before the simulator split such
    steps: sim.common.PathBreaks); their verdict has a line only for a motion beyond a limit
    after it got inside."""
    v0, _, _ = _above(ur5)
    task = Task(
        ur5,
        START,
        GOAL,
        start_velocity=v0,
        velocity_scale=SCALE,
        schemes=("tracking", "dahl_nielsen", "time_scaling"),
    )
    rep = run(task)
    vmax = SCALE * ur5.velocity_max
    for name, res in rep.results.items():
        block = rep.summary["schemes"][name]
        assert res.arrived(task.goal_tol), name
        assert not block["torque_violation"], name
        np.testing.assert_allclose(res.v_ref[0], v0, atol=1e-9)
        above = block["verdict"]["start_above_limits"]
        assert above == start_above_limits(task, res)
        assert above["start_velocity_ratio"] == pytest.approx(1.5, rel=1e-12)
        ref = np.max(np.abs(res.v_ref) / vmax, axis=1)
        k = int(np.flatnonzero(ref <= 1.0 + 1e-9)[0])
        assert above["reference_inside_at"] == res.t[k] > 0.0
        assert above["max_reference_velocity_ratio_inside"] == float(ref[k:].max())
        assert above["arm_inside_at"] is not None
        arm = np.max(np.abs(res.v) / vmax, axis=1)
        assert above["max_velocity_ratio_inside"] == float(arm[k:].max()) <= 1.01, name
        if name == "tracking":
            assert ref[k:].max() <= 1.0 + 1e-9
            assert above["line"] is None
            late = res.v_ref.copy()  # the same run, beyond a limit again after it got inside
            j = (k + res.t.size) // 2
            late[j] = 1.01 * vmax
            wrong = start_above_limits(task, dataclasses.replace(res, v_ref=late))
            assert wrong is not None and wrong["line"] is not None
            assert "its reference went beyond a velocity limit after it got" in wrong["line"]
        else:
            assert ref[k:].max() <= 1.0 + 1e-9, (name, ref[k:].max())
            assert (above["line"] is None) == (ref[k:].max() <= 1.0 + 1e-9), name


@pytest.mark.skipif(not HAS_TOPPRA, reason="toppra not installed (pip install timescale[bench])")
def test_the_optimum_from_above_the_limits_brakes_then_agrees_with_toppra(ur5) -> None:
    """The exact-model optimum from 1.5 × a lowered velocity limit: toppra refuses a start
    above its velocity constraint ("not controllable"), so it is compared from the state
    where the optimum got inside the cap: the rest of the optimum from (s_in, ṡ_in) agrees
    with toppra's from ``sd_start`` = ṡ_in on the same path from s_in within 0.5 % (4e-6
    here); before it, ṡ falls monotonically, under the rows' hardest braking (some torque at
    its limit at every node of the braking, to 1e-3 of the range: the segment's chord s̈
    against the node's own, 1.6e-4 here)."""
    robot = dataclasses.replace(ur5, viscous=np.zeros(ur5.n), model=ur5.model.copy())
    v0, w, cap = _above(robot)
    limits = Limits.from_robot(robot, velocity_scale=SCALE)
    path = moving_start(Task(robot, START, GOAL, start_velocity=v0, velocity_scale=SCALE))
    opt = time_optimal_path(robot, path, limits=limits, start_speed=w)
    with pytest.raises(Exception, match="toppra found no profile"):
        toppra_path_duration(robot, path, limits=limits, start_speed=w)
    k = int(np.flatnonzero(opt.sd <= cap)[0])
    assert k > 0 and np.all(np.diff(opt.sd[: k + 1]) < 0.0)
    rest = dataclasses.replace(path, s0=float(opt.s[k]))
    ref = toppra_path_duration(robot, rest, limits=limits, start_speed=float(opt.sd[k]))
    assert abs((opt.duration - opt.t[k]) / ref - 1.0) < 5e-3
    # the braking: the torque τ = A s̈ + B ṡ² + D ṡ + G of some joint at a limit
    from timescale.plan.optimum import path_dynamics

    s = opt.s[:k]
    A, B, D, G = path_dynamics(robot, path, s)
    u = opt.sdd_segment[:k, None]
    tau = A * u + B * (opt.sd[:k, None] ** 2) + D * opt.sd[:k, None] + G
    span = robot.torque_max - robot.torque_min
    gap = np.minimum(robot.torque_max - tau, tau - robot.torque_min) / span
    assert np.all(gap.min(axis=1) <= 1e-3)


def test_bad_start_velocity_is_still_one_line(ur5) -> None:
    """A start velocity that is not finite or of the wrong length is refused with one line,
    above the limits or not."""
    from timescale.exceptions import ConfigurationError

    bad = np.array([np.nan, 0, 0, 0, 0, 0])
    with pytest.raises(ConfigurationError, match="start_velocity.*not finite"):
        prepare(Task(ur5, START, GOAL, start_velocity=bad, velocity_scale=SCALE))
    with pytest.raises(ConfigurationError, match="start_velocity.*expected 6 values"):
        prepare(Task(ur5, START, GOAL, start_velocity=np.ones(5) * 10, velocity_scale=SCALE))


#: the arms of the plan-exists property: a light one (UR3, whose plan brakes at the following
#: acceleration, 30 × below what its torque gives), UR5 and Panda
PROPERTY_ARMS = ("ur3", "ur5", "panda")


def _pointwise_stop(task: Task, arm, q0: np.ndarray, v0: np.ndarray) -> float:
    """The distance to rest [rad] from ṡ = |q̇₀| along the straight lead-in u = q̇₀/|q̇₀|,
    braking at the plan's deceleration point by point (lead_in_deceleration on a zero-length
    stretch at each of 400 points; the trapezoid rule for 2 ∫ β ds = ṡ₀²): the independent
    reference for the pieces of :func:`moving_start`, which take β's least on each piece and
    so stop no sooner."""
    from timescale.experiment import lead_in_deceleration

    w = float(np.linalg.norm(v0))
    u = v0 / w
    beta0 = lead_in_deceleration(task, q0, u, 0.0, arm.m_hat, arm.limits.accel_max)
    s = np.linspace(0.0, 4.0 * w * w / (2.0 * beta0), 401)
    beta = [
        lead_in_deceleration(task, q0 + x * u, u, 0.0, arm.m_hat, arm.limits.accel_max) for x in s
    ]
    spent = np.concatenate([[0.0], np.cumsum(np.diff(s) * (np.array(beta[1:]) + beta[:-1]))])
    return float(np.interp(w * w, spent, s))


@pytest.mark.parametrize("name", PROPERTY_ARMS)
def test_a_moving_start_can_always_be_planned_where_no_joint_limit_cuts_it(name: str) -> None:
    """Property, over 6 random moving starts per arm (q₀ and the goal uniform in the middle
    80 % of each joint's range, q̇₀ a random direction at up to every joint's velocity limit):
    the loop's re-plan (:class:`~timescale.experiment.Replanner`, the plan's own following
    acceleration) and a first plan from that state (:func:`prepare`) both exist, start at
    ṡ(0) = |q̇₀| with q̇_d(0) = q̇₀, and their lead-in is at least twice the distance to rest
    at the plan's deceleration along it; the only refusal allowed is a joint limit nearer along
    q̇₀ than that distance, and it names the joint."""
    from timescale.exceptions import InfeasibleError
    from timescale.experiment import (
        LEAD_IN_FACTOR,
        Replanner,
        setup,
        task_limits,
    )

    robot = load_robot(name, geometry=False)
    lo, hi = robot.q_lower, robot.q_upper
    lo, hi = np.where(np.isfinite(lo), lo, -np.pi), np.where(np.isfinite(hi), hi, np.pi)
    mid, half = (lo + hi) / 2, 0.4 * (hi - lo)
    rng = np.random.default_rng([22, robot.n])
    base = Task(robot, mid - 0.3 * half, mid + 0.3 * half)
    first = setup(base)
    replan = Replanner(base, first.arm, first.controllers["time_scaling"])
    vmax = task_limits(base).velocity_max
    planned = 0
    for _ in range(6):
        q0 = mid + half * rng.uniform(-1, 1, robot.n)
        goal = mid + half * rng.uniform(-1, 1, robot.n)
        u = rng.normal(size=robot.n)
        v0 = u / np.max(np.abs(u) / vmax) * rng.uniform(0.3, 1.0)  # inside every limit
        w = float(np.linalg.norm(v0))
        try:
            ctrl = replan(q0, v0, goal)
        except InfeasibleError as exc:  # cut by a joint limit: one line naming it
            assert "cannot stop in time" in str(exc) and exc.joint in robot.joint_names
            continue
        path = ctrl.path
        np.testing.assert_allclose(path(path.s0, 1) * w, v0, rtol=0, atol=1e-12)
        assert ctrl.plan.sd[0] == pytest.approx(w, rel=1e-12)
        lead = float(np.linalg.norm(path.waypoints[1] - q0))  # the lead-in's corner
        assert lead >= LEAD_IN_FACTOR * _pointwise_stop(base, first.arm, q0, v0) * (1 - 1e-3)
        plan = prepare(dataclasses.replace(base, start=q0, start_velocity=v0, goal=goal))[0]
        assert plan.sd[0] == pytest.approx(w, rel=1e-12)
        planned += 1
    assert planned >= 4  # the box's middle leaves room to stop, most of the time


def test_a_reversal_that_gravity_hampers_plans_and_arrives() -> None:
    """The paper's arm at 2.45 rad/s toward its joint limit, retargeted back (``run
    two_link_direct_drive --goal 1.2,-0.785 --retarget 0.2:0.6,0.3``): one deceleration for the
    whole braking stretch never converged there (gravity takes all of joint 1's torque 1.2 rad
    along q̇₀) and the retarget was refused, "cannot stop in time", though the arm brakes at
    ≥ 21 rad/s² along it. The lead-in, its deceleration taken piece by piece, stops the
    reference on a stretch where the torque still holds the arm: the plan exists, starts at the
    arm's velocity, and every scheme arrives at the new goal within the torque limits."""
    from timescale.model.catalogue import load_robot as load

    robot = load("two_link_direct_drive", geometry=False)
    first = run(Task(robot, np.zeros(2), np.array([1.2, -0.785]), schemes=("time_scaling",)))
    res = first.results["time_scaling"]
    k = int(np.searchsorted(res.t, 0.2))
    q0, v0 = res.q_ref[k], res.v_ref[k]
    assert np.linalg.norm(v0) > 2.0
    moved = dataclasses.replace(first.task, start=q0, start_velocity=v0, goal=np.array([0.6, 0.3]))
    rep = run(moved)
    assert rep.plan.sd[0] == pytest.approx(float(np.linalg.norm(v0)), rel=1e-12)
    for name, out in rep.results.items():
        block = rep.summary["schemes"][name]
        assert block["arrived"], name
        assert np.all(np.abs(out.tau) <= robot.torque_max * (1 + 1e-12)), name


def test_a_start_barely_moving_gets_the_shortest_lead_in_and_plans(ur5) -> None:
    """A retarget after the reference arrived reads q̇_d ≈ 1e-12 rad/s of rounding: the
    lead-in 2 |q̇₀|²/(2β) ≈ 1e-26 rad put its corner on q₀ ("waypoints 1 and 2 are the same
    configuration"). The lead-in is at least LEAD_IN_MIN long, leaves q₀ along q̇₀, and the
    plan starts at ṡ(0) = |q̇₀|; the same retarget at 1 kHz on the paper's arm, after its
    reference arrived, plans and arrives at the new goal without a jump."""
    from timescale.experiment import LEAD_IN_MIN, Retarget, run_retargeted

    v0 = 1e-12 * np.array([-0.65, 0.41, 0.0, -0.49, -0.33, 0.24])
    task = Task(ur5, START, GOAL, start_velocity=v0)
    path = moving_start(task)
    assert np.linalg.norm(path.waypoints[1] - START) == pytest.approx(LEAD_IN_MIN, rel=1e-9)
    u = v0 / np.linalg.norm(v0)
    np.testing.assert_allclose(path(path.s0, 1), u, atol=1e-12)
    plan = prepare(task)[0]
    assert plan.sd[0] == pytest.approx(float(np.linalg.norm(v0)), rel=1e-9)

    robot = load_robot("two_link_direct_drive", geometry=False)
    first = Task(robot, np.zeros(2), np.array([0.6, -0.4]), rate=1000.0, schemes=("time_scaling",))
    rep = run_retargeted(first, [Retarget(0.8, np.array([0.2, 0.3]))])
    block = rep.summary["schemes"]["time_scaling"]
    assert block["arrived"]
    (rec,) = block["retargets"]
    assert max(rec["jump"]["position"], rec["jump"]["velocity"]) <= 1e-9


def test_the_exact_deceleration_is_the_largest_the_arms_torque_rows_allow(ur5) -> None:
    """``exact_deceleration``'s β is the largest rate at which the arm, moving along u at the
    stretch's ends and middle at ṡ ∈ {0, ṡ₀/2, ṡ₀} and braking at q̈ = −β u, needs a torque
    within its limits (:meth:`Robot.inverse_dynamics`, the URDF's RNEA, with Coulomb friction
    in the direction of motion at ṡ = 0 too): every such torque inside them to rounding at β,
    one of them outside at 1.001 β."""
    from timescale.experiment import exact_deceleration

    robot = ur5
    q0 = np.array([0.3, -1.1, 1.2, -0.9, 0.6, 0.2])
    u = np.array([0.5, -0.3, 0.6, 0.2, -0.4, 0.3])
    u /= np.linalg.norm(u)
    length, speed = 0.4, 2.0
    beta = exact_deceleration(robot, q0, u, length, speed)
    assert 0.0 < beta < np.inf

    def worst(rate: float) -> float:  # the largest torque over its limit [N m] (< 0: inside)
        out = -np.inf
        for x in (0.0, 0.5 * length, length):
            q = q0 + x * u
            for sd in (0.0, 0.5 * speed, speed):
                tau = robot.inverse_dynamics(q, sd * u, -rate * u)
                tau += robot.coulomb * np.sign(u) * (sd == 0.0)  # sgn(q̇) = sgn(u) braking
                out = max(out, float(np.max(tau - robot.torque_max)))
                out = max(out, float(np.max(robot.torque_min - tau)))
        return out

    assert worst(beta) <= 1e-9 * float(np.max(robot.torque_max))
    assert worst(1.001 * beta) > 0.0
