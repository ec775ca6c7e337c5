"""Tests of the defaults of ``timescale run`` / ``Task`` and of the verdict on every run:

- the gain rule :meth:`Gains.for_arm` against its closed form (friction floor, actuator and
  step caps, critical damping);
- the arrival stage as parts a controller calls through one interface (a part's feedforward
  term reaches the torque exactly; a stateful part is refused where the scheme cannot
  integrate it; tracking and Dahl–Nielsen lose the Coulomb dead band with the friction part);
- ``arrived`` and the cause line (statics of eq. (1): gravity offset g/k_p, Coulomb dead band
  f_C/k_p; a run too short), ``--require-arrival`` (exit 3) and ``--paper-defaults``.

References: closed forms written out here, the Appendix model (tests/reference_two_link.py),
and the statics k_p e = g − ĝ + f, |f| ≤ f_C, at rest.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
import reference_two_link as ref
from cli_call import call as _call

from timescale.control import SCHEMES, Gains
from timescale.control.arrival import (
    Arrival,
    ArrivalPart,
    FrictionCompensation,
    IntegralAction,
)
from timescale.control.tracking import TrackingController
from timescale.exceptions import SettingsError
from timescale.experiment import Task, arm_part, prepare, run, task_path
from timescale.model.catalogue import load_robot
from timescale.model.nominal import Diagonal
from timescale.model.robot import Robot
from timescale.plan.bang_bang import BangBangPlan
from timescale.plan.limits import Limits
from timescale.plan.path import JointPath, LinePath
from timescale.sim.result import SimulationResult

GOAL = np.array([math.pi / 4, math.pi / 4])
PAPER = {"nominal_inertia": np.array([2.0, 0.1]), "gains": Gains.paper(2), "dt": 2e-4}


# ---- the gain rule ----------------------------------------------------------------------------
def test_for_arm_gains_closed_form() -> None:
    """k_p,i = max(m̂_i ω², min(f_Ci/(φ δ), τ_i^hold/δ, m̂_i ω_max²)), k_v,i = 2 sqrt(k_p,i m̂_i):
    joint 0 keeps the bandwidth gain (no friction), joint 1 takes the friction floor, joint 2
    the actuator cap, joint 3 the step cap; every joint is critically damped (ζ = 1)."""
    m = np.array([2.0, 0.01, 0.01, 1e-4])
    fc = np.array([0.0, 1.0, 1.0, 1.0])
    hold = np.array([100.0, 100.0, 0.5, 100.0])
    g = Gains.for_arm(m, fc, hold, goal_tol=1e-3, omega=40.0, omega_max=3000.0)
    expected = np.array([2.0 * 1600.0, 1.0 / 0.5e-3, 0.5 / 1e-3, 1e-4 * 3000.0**2])
    np.testing.assert_allclose(g.kp, expected, rtol=1e-12)
    np.testing.assert_allclose(g.kv / (2.0 * np.sqrt(g.kp * m)), 1.0, rtol=1e-12)
    # the friction floor keeps uncompensated Coulomb friction inside half the band where it wins
    assert fc[1] / g.kp[1] == pytest.approx(0.5e-3)


def test_short_plans_get_faster_velocity_bound_and_braking_law() -> None:
    """velocity_rate_for: λ = min(max(1000, 100/t_f), 0.1/dt), λ = 1000 1/s on plans of
    t_f ≥ 0.1 s as before; Arrival.terminal_omega_for: ω_0 = max(200, 100/t_f), 200 1/s from
    t_f = 0.5 s on; the braking part's steer_rate is 2 ω_0."""
    from timescale.control.arrival import BrakingLaw
    from timescale.control.base import velocity_rate_for

    assert velocity_rate_for(1e-4, 2.0) == 1000.0 == velocity_rate_for(1e-4, 0.1)
    assert velocity_rate_for(1e-6, 1e-3) == pytest.approx(1e5)
    assert velocity_rate_for(1e-5, 1e-3) == pytest.approx(1e4)  # the step's bound
    assert velocity_rate_for(None, 1e-3) == 1000.0  # sampled: the exact next-sample bound
    arrival = Arrival()
    assert arrival.terminal_omega_for(1.0) == 200.0 == arrival.terminal_omega_for(0.5)
    assert arrival.terminal_omega_for(1e-3) == pytest.approx(1e5)
    assert BrakingLaw(1.0, 1e-3, arrival.terminal_omega_for(1e-3), 0.9).steer_rate == (
        pytest.approx(2e5)
    )


def test_default_bandwidth_is_capped_for_the_decoupled_models_only() -> None:
    """motion_omega: ω = max(100, min(1000, 66.4/t_f)) rad/s for the decoupled models, whose
    tracking errors saturate a joint above 1000 rad/s; max(100, 66.4/t_f) for the full model,
    whose feedforward leaves the loop little to correct. 66.4/t_f: the settle of a critically
    damped loop from 100 δ into δ, (1 + ω t) e^{−ω t} = 0.01, takes a tenth of t_f."""
    from timescale.experiment import MOTION_OMEGA_PERIODS, SETTLE_SHARE, motion_omega

    x = MOTION_OMEGA_PERIODS * SETTLE_SHARE  # ω t of the settle
    assert (1 + x) * math.exp(-x) == pytest.approx(0.01, rel=2e-3)
    for model in ("diagonal", "diagonal+gravity", "full"):
        assert motion_omega(2.0, model) == 100.0
        assert motion_omega(0.332, model) == pytest.approx(200.0)
        assert motion_omega(0.0664, model) == pytest.approx(1000.0)
    assert motion_omega(6.64e-3, "diagonal+gravity") == 1000.0 == motion_omega(2e-3, "diagonal")
    assert motion_omega(6.64e-3, "full") == pytest.approx(1e4)


def _panda_case() -> tuple[Robot, np.ndarray, np.ndarray]:
    from timescale.studies.arrival import standard_cases

    case = next(c for c in standard_cases() if c.name == "panda")
    return case.robot(), case.start, case.goal


def _zoh_radius(
    robot: Robot, q: np.ndarray, kp: np.ndarray, kv: np.ndarray, period: float
) -> float:
    """The spectral radius of the PD loop M(q) ë = −K_p e − K_v ė with the torque held over
    each period (exact zero-order-hold discretisation, scipy's expm of the augmented matrix)."""
    from scipy.linalg import expm

    n = robot.n
    m_inv = np.linalg.inv(robot.mass_matrix(q))
    aug = np.zeros((3 * n, 3 * n))
    aug[:n, n : 2 * n] = np.eye(n)
    aug[n : 2 * n, 2 * n :] = m_inv
    big = expm(aug * period)
    phi, gam = big[: 2 * n, : 2 * n], big[: 2 * n, 2 * n :]
    k = np.hstack([np.diag(kp), np.diag(kv)])
    return float(np.max(np.abs(np.linalg.eigvals(phi - gam @ k))))


def _critically_damped_into_band(e0: float, v0: float, omega: float, band: float) -> float:
    """When the critically damped e(t) = (e_0 + (ė_0 + ω e_0) t) e^{−ω t} (e_0 [rad], ė_0
    [rad/s], ω [rad/s]) enters |e| ≤ band for good [s] (0 if it never leaves it)."""
    t = np.linspace(0.0, 40.0 / omega, 200_001)
    e = (e0 + (v0 + omega * e0) * t) * np.exp(-omega * t)
    outside = np.flatnonzero(np.abs(e) > band)
    return 0.0 if outside.size == 0 else float(t[min(outside[-1] + 1, t.size - 1)])


def _settle_task(name: str) -> Task:
    """UR5's standard case (studies.arrival), or matrix pair 1 of ur3_gripper (seed 11,
    log-uniform: a 33 % motion that ends 1.9e-2 rad behind its arrived reference)."""
    from timescale.studies.arrival import standard_cases
    from timescale.studies.bench.arms import draw_pairs, pair_task

    if name == "ur5":
        case = next(c for c in standard_cases() if c.name == name)
        return Task(case.robot(), case.start, case.goal, goal_tol=1e-3, stop_at_rest=True)
    pair = [p for p in draw_pairs(name, 2, 11, "loguniform") if p.refused is None][1]
    return pair_task(pair, "defaults", ("time_scaling",))


@pytest.mark.parametrize("name", ["ur5", "ur3_gripper"])
def test_the_settle_after_t_f_is_the_critically_damped_loop_at_omega(name: str) -> None:
    """The defaults' time into the 1e-3 band after t_f is the settle of each joint's nominal
    loop, critically damped at its ω_i = sqrt(k_p,i / m̂_i): from the arm's error and velocity
    at t_f, the closed form e(t) = (e_0 + (ė_0 + ω e_0) t) e^{−ω t} enters the band within 20 %
    (+ 1 ms) of the measured time (time scaling, the reference arrived at t_f: c = 1; the
    coupled arm's M_ii ≤ m̂ makes its loop no slower than the nominal one). A slow mode after
    t_f (friction creep, integral windup, c still moving, a joint at a torque limit) would
    take longer. This is what sets the defaults' bandwidth (experiment.motion_omega)."""
    rep = run(_settle_task(name))
    res, t_f = rep.results["time_scaling"], rep.plan.duration
    k = int(np.searchsorted(res.t, t_f))
    assert res.scale[k] == pytest.approx(1.0, abs=1e-4)
    e0, v0 = (res.q - res.goal)[k], res.v[k]
    omega = np.sqrt(rep.gains.kp / rep.nominal_inertia)
    predicted = max(
        _critically_damped_into_band(e0[i], v0[i], omega[i], 1e-3) for i in range(omega.size)
    )
    measured = rep.summary["schemes"]["time_scaling"]["time_to_goal_at"]["0.001"] - t_f
    assert measured <= 1.2 * predicted + 1e-3


def _path_radii(
    robot: Robot, path: JointPath, kp: np.ndarray, kv: np.ndarray, period: float, points: int
) -> np.ndarray:
    """_zoh_radius at ``points`` evenly spaced points of ``path``."""
    ss = np.linspace(path.s0, path.sf, points)
    return np.array([_zoh_radius(robot, path(s), kp, kv, period) for s in ss])


@pytest.mark.parametrize("name", ["panda", "ur5"])
def test_sampled_default_gains_keep_the_held_loop_stable_along_the_path(name: str) -> None:
    """At 1 kHz the default gains keep the coupled arm's zero-order-hold PD loop stable
    wherever on its path the arm may be held (a paused loop stops mid-path): spectral radius
    < 1 at 129 points of the path (exact discretisation by scipy's expm, M(q) of the URDF,
    not m̂; experiment.sampled_gains checks 65 with its own closed form), where the
    continuous defaults' gains are unstable (the Panda's standard goal, joints 1 and 3 nearly
    aligned; UR5's standard path, shoulder, elbow and wrist 1 on parallel axes, where the
    paused example loop chattered at the sample rate). Only the light joints are slowed, to
    ω_i r_i T ≤ 0.5 κ, r_i = max(1, max along the path of m̂_i (M⁻¹)_ii), with one κ of 1,
    0.8, 0.8², … for all (the search of sampled_gains): every joint past that is slowed to
    it, every other keeps its continuous gains."""
    from timescale.studies.arrival import standard_cases

    if name == "panda":
        robot, start, goal = _panda_case()
    else:
        case = next(c for c in standard_cases() if c.name == name)
        robot, start, goal = case.robot(), case.start, case.goal
    plan, m_hat, sampled = prepare(Task(robot, start, goal, rate=1000.0))
    _, _, continuous = prepare(Task(robot, start, goal))
    period = 1e-3
    assert np.max(_path_radii(robot, plan.path, continuous.kp, continuous.kv, period, 129)) > 1.05
    assert np.max(_path_radii(robot, plan.path, sampled.kp, sampled.kv, period, 129)) < 1.0
    omega = np.sqrt(sampled.kp / m_hat)
    ss = np.linspace(plan.path.s0, plan.path.sf, 65)
    rho = np.max(
        [m_hat * np.diag(np.linalg.inv(robot.mass_matrix(plan.path(s)))) for s in ss], axis=0
    )
    rho = np.maximum(1.0, rho)
    assert np.all(omega * rho * period <= 0.5 * (1 + 1e-12))
    slowed = sampled.kp < continuous.kp * (1 - 1e-12)
    assert np.any(slowed)
    kappa = omega[slowed] * rho[slowed] * period / 0.5
    assert kappa == pytest.approx(np.full(kappa.size, kappa[0]))
    assert np.log(kappa[0]) / np.log(0.8) == pytest.approx(round(np.log(kappa[0]) / np.log(0.8)))
    omega_c = np.sqrt(continuous.kp / m_hat)
    assert np.array_equal(slowed, omega_c * rho * period > 0.5 * kappa[0] * (1 + 1e-12))
    if name == "panda":
        assert slowed[0] and slowed[2]  # the aligned pair


def test_a_start_above_the_limits_follows_within_the_loops_linear_range() -> None:
    """derived_limits' following acceleration from above a velocity limit, recomputed from its
    closed form: α_i = v_i min(ω_i, τ_i^hold / (2 m̂_i Δv_i)) / 3 with Δv_i = |q̇₀,i| − v_i > 0
    (the loop's damping k_v Δv within the torque left), v_i ω_i / 3 on the joints inside
    their limits; at rest the same task's limits are v_i ω_i / 3 on every joint."""
    from timescale.experiment.statics import holding_torque

    robot = load_robot("ur5", geometry=False)
    start = np.array([0.0, -1.2, 1.0, -1.0, -1.5, 0.0])
    goal = np.array([0.8, -1.7, 1.0, -0.4, -1.1, -0.3])
    vmax = 0.5 * robot.velocity_max
    v0 = np.array([1.5, -0.5, 0.0, 0.0, 0.0, 0.0]) * vmax  # joint 0 at 1.5 × its limit
    task = Task(robot, start, goal, start_velocity=v0, velocity_scale=0.5)
    arm = arm_part(task, task_path(task))
    omega = np.sqrt(arm.gains.kp / arm.m_hat)
    hold = holding_torque(robot, task_path(task))
    linear = hold[0] / (2.0 * arm.m_hat[0] * 0.5 * vmax[0])
    assert linear < omega[0]  # the linear range decides on joint 0
    expected = vmax * omega / 3.0
    expected[0] = vmax[0] * linear / 3.0
    np.testing.assert_allclose(arm.limits.accel_max, expected, rtol=1e-12)
    at_rest = arm_part(dataclasses.replace(task, start_velocity=None), task_path(task))
    np.testing.assert_allclose(
        at_rest.limits.accel_max, vmax * np.sqrt(at_rest.gains.kp / at_rest.m_hat) / 3.0, rtol=1e-12
    )


def test_panda_standard_case_arrives_at_1khz_and_rests() -> None:
    """The Panda's standard case (studies.arrival) under the defaults at --rate 1000: the
    plant's true state ends inside the 1e-3 rad band and at rest; before the sampled bound it
    ended 2.1e-3 rad away on joint 3, in a limit cycle of ±0.47 rad/s at the Nyquist rate."""
    robot, start, goal = _panda_case()
    res = run(Task(robot, start, goal, rate=1000.0, duration=1.0)).results["time_scaling"]
    assert res.arrived(1e-3)
    assert np.max(np.abs(goal - res.q[-1])) < 1e-4
    last = res.t >= res.t[-1] - 0.2
    assert np.max(np.abs(res.v[last])) < 1e-3  # the sampled true velocity, not a mean
    t3 = res.time_to_goal(1e-3)
    assert t3 is not None and t3 < 0.45


def test_default_gains_keep_the_coulomb_dead_band_inside_the_band(
    arm: Callable[[str], Robot],
) -> None:
    """On z1 (f_C = 1 or 2 N m on every joint, wrists of 1e-3 kg m²) the default gains make the
    uncompensated dead band f_C/k_p at most half the goal band on every joint, where the
    bandwidth rule k_p = m̂ 40² left z1's wrist at f_C/k_p ≈ 0.8 rad."""
    robot = arm("z1")
    start, goal = robot.neutral(), np.clip(np.full(6, 0.5), robot.q_lower, robot.q_upper)
    task = Task(robot, start, goal)
    _, m_hat, gains = prepare(task)
    assert np.all(robot.coulomb / gains.kp <= 0.5 * task.goal_tol + 1e-15)
    old = Gains.from_bandwidth(m_hat)
    assert np.max(robot.coulomb / old.kp) > 0.5


def test_derived_limits_follow_the_line_and_keep_the_following_acceleration(
    paper_robot: Robot,
) -> None:
    """The defaults' plan on the paper's arm, from the Appendix: the controllers keep the URDF's
    10 rad/s (the friction speed is no longer one cap for the whole line) and, the model being
    decoupled, α_max,i = v_max,i ω_i / 3 with ω_i = sqrt(k_p,i / m̂_i); the plan itself is the
    phase-plane optimum of the nominal model with gravity, Coulomb and viscous friction
    (LinePlan). The paper's configuration keeps the closed-form plan under the URDF's velocity
    limits and no acceleration limit; the full model no acceleration limit either."""
    from timescale.plan.line_plan import LinePlan

    plan, m_hat, gains = prepare(Task(paper_robot, np.zeros(2), GOAL))
    assert isinstance(plan, LinePlan)
    np.testing.assert_array_equal(plan.limits.velocity_max, [10.0, 10.0])
    np.testing.assert_allclose(
        plan.limits.accel_max, 10.0 * np.sqrt(gains.kp / m_hat) / 3.0, rtol=1e-12
    )
    paper = prepare(Task.paper_defaults(paper_robot, np.zeros(2), GOAL))[0]
    assert type(paper) is BangBangPlan
    np.testing.assert_array_equal(paper.limits.velocity_max, [10.0, 10.0])
    assert np.all(np.isinf(paper.limits.accel_max))
    full = prepare(Task(paper_robot, np.zeros(2), GOAL, model="full"))[0]
    np.testing.assert_array_equal(full.limits.velocity_max, [10.0, 10.0])
    assert np.all(np.isinf(full.limits.accel_max))


def test_default_plan_never_speeds_up_past_the_friction_speed_at_its_point(
    paper_robot: Robot,
) -> None:
    """On the issue's goal (2π/5, −π/4) the friction speed of joint 1 falls from 16 rad/s at
    the start to 0.056 rad/s at the goal (the Appendix model at g = 9.8 m/s²: (τ^max − g(q) −
    f_C)/b; 0.039 rad/s at the 9.81 of ``timescale run``). The
    defaults' plan may be faster than the friction speed of a point only while it brakes
    there (s̈ < 0: friction and gravity help, as the arm can), never accelerating or holding
    speed; and it is within 2 % of the exact-model optimum, where one cap for the line (the
    least) made it 57 × slower: never faster (it obeys the arm's own rows, the optimum's), at
    most 2 % slower (it obeys the nominal model's rows too: 1.018 × here)."""
    from timescale.experiment import friction_speed_along
    from timescale.plan.optimum import time_optimal_line

    goal = np.array([2 * math.pi / 5, -math.pi / 4])
    plan = prepare(Task(paper_robot, np.zeros(2), goal))[0]
    path = plan.path
    s = plan.s[:-1]  # each segment's start node and its s̈
    g = np.array([ref.gravity_torque(path(x), paper_robot.gravity) for x in s])
    v_f = (ref.TAU_MAX - g - ref.FC) / ref.B  # both joints: joint 1 moves up, joint 2 down...
    v_f[:, 1] = (-ref.TAU_MIN[1] + g[:, 1] - ref.FC[1]) / ref.B[1]  # ...joint 2 moves down
    np.testing.assert_allclose(friction_speed_along(paper_robot, path, s), v_f, rtol=1e-9)
    assert v_f[0, 0] > 15.0 and np.min(v_f[:, 0]) < 0.06  # the least: 0.056 rad/s
    speed = np.abs(np.outer(plan.sd[:-1], path.a))
    faster = np.any(speed > v_f * (1 + 1e-9), axis=1)
    assert np.count_nonzero(faster) > 10  # it does brake through the weak end of the line
    assert np.all(plan.sdd_segment[faster] < 0.0)
    exact = time_optimal_line(paper_robot, np.zeros(2), goal).duration
    assert exact * (1 - 1e-3) <= plan.duration <= 1.02 * exact


@pytest.mark.parametrize(("name", "draw"), [("talos_left_arm", 8), ("two_link_direct_drive", 9)])
def test_friction_speed_is_where_the_joint_runs_out_of_torque(
    name: str, draw: int, arm: Callable[[str], Robot]
) -> None:
    """friction_speed against Pinocchio's RNEA with the URDF's friction: joint i alone moving
    at v_f,i in its direction along the line needs exactly its torque limit at the line's
    worst sample, and no more than it at any other (steady motion, q̈ = 0). On talos' matrix
    pair 8, arm_left_5_joint moving up has 1.5 rad/s where the two-sided holding torque gave
    1.16 rad/s."""
    from timescale.experiment import friction_speed, holding_torque
    from timescale.studies.bench.arms import draw_pairs

    robot = arm(name)
    pair = next(p for p in draw_pairs(name, 3, seed=0) if p.draw == draw)
    path = LinePath.between(np.array(pair.start), np.array(pair.goal))
    v_f = friction_speed(robot, path)
    ss = np.linspace(path.s0, path.sf, 21)
    for i in range(robot.n):
        if not (robot.viscous[i] > 0 and path.a[i] != 0):
            assert v_f[i] == math.inf
            continue
        v = np.zeros(robot.n)
        v[i] = math.copysign(v_f[i], path.a[i])
        need = np.array([robot.inverse_dynamics(path(s), v, np.zeros(robot.n))[i] for s in ss])
        limit = robot.torque_max[i] if path.a[i] > 0 else robot.torque_min[i]
        slack = (limit - need) * math.copysign(1.0, path.a[i])  # ≥ 0: the torque suffices
        assert np.min(slack) == pytest.approx(0.0, abs=1e-9 * abs(limit))
        assert np.all(slack >= -1e-9 * abs(limit))
    if name == "talos_left_arm":
        j = robot.joint_names.index("arm_left_5_joint")
        two_sided = holding_torque(robot, path)[j] / robot.viscous[j]
        assert v_f[j] == pytest.approx(1.50, abs=0.01) and two_sided == pytest.approx(
            1.16, abs=0.01
        )


# ---- parts ------------------------------------------------------------------------------------
class _Unknown(ArrivalPart):
    """A part with no term in the compiled laws (no ``pack``)."""

    name = "unknown"


def test_a_part_is_a_term_of_the_law(paper_plan: BangBangPlan, paper_robot: Robot) -> None:
    """A part's feedforward term is added to the tracking law (22) unchanged: with viscous
    friction compensation alone (f̂_C = 0), τ(with part) − τ(without) = b̂ ∘ q̇ at several
    states; a part the kernels have no term for is refused, naming it; a stateful part
    (integral action) is refused by a scheme that cannot integrate it, naming the part."""
    model = Diagonal(paper_plan.m_hat, paper_plan.path.a)
    b_hat = np.array([0.3, -0.2])
    limits = Limits.torque_only(paper_robot.torque_min, paper_robot.torque_max)
    args = (paper_plan, Gains.paper(2), model, limits)
    bare = TrackingController(*args)
    pushed = TrackingController(
        *args, parts=(FrictionCompensation(b_hat, np.zeros(2), 1e-5, 1e-2),)
    )
    rng = np.random.default_rng(1)
    for t in (0.0, 0.1, 0.3, 0.5):
        q, v = rng.normal(size=2), rng.normal(size=2)
        diff = pushed.law(t, q, v, np.zeros(0))[0] - bare.law(t, q, v, np.zeros(0))[0]
        np.testing.assert_allclose(diff, b_hat * v, rtol=0, atol=1e-12)
    with pytest.raises(SettingsError, match="unknown"):
        TrackingController(*args, parts=(_Unknown(),))
    integral = IntegralAction(
        Arrival(integral=True),
        paper_plan,
        paper_plan.m_hat,
        np.full(2, 4000.0),
        np.full(2, 10.0),
        paper_robot.torque_min,
        paper_robot.torque_max,
    )
    with pytest.raises(SettingsError, match="integral"):
        TrackingController(*args, parts=(integral,))


@pytest.mark.parametrize("scheme", ["tracking", "dahl_nielsen"])
def test_friction_part_removes_the_dead_band_of_every_scheme(
    scheme: str, paper_robot: Robot
) -> None:
    """Tracking and Dahl–Nielsen with diagonal+gravity and the bandwidth gains (k_p = m̂ 40²):
    without the arrival stage they stop inside the Coulomb dead band, |k_p e| ≤ f_C (statics),
    and more than 5e-4 rad from the goal; with its friction part (the term time scaling has
    too) the band shrinks to the statics of the standstill compensation on the stick–slip
    plant: a stuck joint breaks away only when (k_p + f̂_C/ε_f) |e| ≥ f_C, so it ends within
    f_C/(k_p + f_C/ε_f) ≈ ε_f = 1e-5 rad, 50 × closer than without."""
    kp = np.array([2.0, 0.1]) * 1600.0
    ends = {}
    for label, arrival in (("without", None), ("with", Arrival.only("friction", "damping"))):
        task = Task.paper_defaults(
            paper_robot,
            np.zeros(2),
            GOAL,
            schemes=(scheme,),
            model="diagonal+gravity",
            nominal_inertia=np.array([2.0, 0.1]),
            duration=1.5,
            dt=2e-4,
            arrival=arrival,
        )
        res = run(task).results[scheme]
        ends[label] = np.abs(res.goal - res.q[-1])
    assert np.all(kp * ends["without"] <= ref.FC + 1e-6)
    assert np.max(ends["without"]) > 5e-4
    eps = Arrival().friction_band
    assert np.all(ends["with"] <= ref.FC / (kp + ref.FC / eps) * (1 + 1e-9))
    assert np.max(ends["with"]) < np.max(ends["without"]) / 50


# ---- the verdict -----------------------------------------------------------------------------
def _result(q_end: np.ndarray, v_end: np.ndarray, goal: np.ndarray) -> SimulationResult:
    """A two-sample series ending at (q_end, v_end) 10 ms after a sample at q_end − v_end·0.01."""
    n = goal.size
    t = np.array([0.0, 0.01])
    q = np.vstack([q_end - v_end * 0.01, q_end])
    v = np.vstack([v_end, v_end])
    z = np.zeros((2, n))
    return SimulationResult(
        "tracking",
        tuple(f"j{i}" for i in range(n)),
        t,
        q,
        v,
        z,
        z,
        q,
        v,
        np.zeros(2),
        np.full(2, np.nan),
        np.zeros(2, dtype=bool),
        np.zeros(n),
        goal,
        -np.ones(n),
        np.ones(n),
        0.0,
        1e-3,
        None,
    )


def test_arrived_means_at_rest_inside_the_band() -> None:
    """arrived ⇔ max |q_goal − q(T)| ≤ goal_tol and the mean speed over the last 0.1 s (here the
    whole 10 ms series) ≤ 1e-3 rad/s:
    inside and still: yes; inside but moving at 2e-3 rad/s: no; at rest outside: no."""
    goal = np.zeros(2)
    assert _result(np.array([5e-4, -5e-4]), np.zeros(2), goal).arrived(1e-3)
    assert not _result(np.array([5e-4, 0.0]), np.array([2e-3, 0.0]), goal).arrived(1e-3)
    assert not _result(np.array([2e-3, 0.0]), np.zeros(2), goal).arrived(1e-3)
    assert _result(np.array([2e-3, 0.0]), np.zeros(2), goal).arrived(1e-2)


def test_verdict_names_the_gravity_offset(paper_robot: Robot) -> None:
    """The paper's configuration (no gravity in the model) stops g/k_p short: the verdict is
    not arrived, names joint1 and the gravity offset g_1(q)/k_p = 0.0072 rad (Appendix g at
    the final q) and points to --model diagonal+gravity."""
    report = run(Task.paper_defaults(paper_robot, np.zeros(2), GOAL, duration=1.0, **PAPER))
    block = report.summary["schemes"]["time_scaling"]
    v = block["verdict"]
    assert block["arrived"] is False and v["arrived"] is False
    assert v["joint"] == "joint1"
    q_end = report.results["time_scaling"].q[-1]
    offset = abs(ref.gravity_torque(q_end, paper_robot.gravity)[0]) / 4000.0
    assert f"g/k_p = {offset:.3g} rad" in v["line"]
    assert "--model diagonal+gravity" in v["line"]


def test_verdict_names_the_coulomb_dead_band(paper_robot: Robot) -> None:
    """diagonal+gravity without the arrival stage, 1e-4 rad band: joint1 rests inside the dead
    band f_C1/k_p = 7.5/4000 = 1.9e-3 rad but outside the band; the line names it."""
    task = Task.paper_defaults(
        paper_robot,
        np.zeros(2),
        GOAL,
        duration=1.0,
        model="diagonal+gravity",
        goal_tol=1e-4,
        **PAPER,
    )
    v = run(task).summary["schemes"]["time_scaling"]["verdict"]
    assert v["arrived"] is False and v["joint"] == "joint1"
    assert f"f_C/k_p = {ref.FC[0] / 4000.0:.3g} rad" in v["line"]
    assert "--arrival" in v["line"]


def test_verdict_says_when_the_run_is_too_short(paper_robot: Robot) -> None:
    """The defaults arrive on the paper's arm given time; cut at t_f + 0.03 s the arm is still
    moving: not arrived, "the run is too short", try a longer --duration."""
    task = Task(paper_robot, np.zeros(2), GOAL, dt=2e-4)
    t_f = prepare(task)[0].duration
    v = run(Task(paper_robot, np.zeros(2), GOAL, dt=2e-4, duration=t_f + 0.03)).summary["schemes"][
        "time_scaling"
    ]["verdict"]
    assert v["arrived"] is False
    assert "the run is too short" in v["line"] and "--duration" in v["line"]
    assert run(task).summary["schemes"]["time_scaling"]["arrived"] is True


# ---- the CLI ---------------------------------------------------------------------------------
def test_require_arrival_exits_3_with_the_cause_line(tmp_path: Path) -> None:
    """--paper-defaults on the paper's arm does not arrive: with --require-arrival ``run``
    prints the cause line and exits 3, without it exits 0; the defaults arrive and exit 0.
    The summary records the configuration (model, arrival, gain rule)."""
    common = [
        "run",
        "two_link_direct_drive",
        "--goal",
        "pi/4,pi/4",
        "--gravity",
        "9.8",
        "--dt",
        "2e-4",
        "--duration",
        "1",
        "--no-optimum",
    ]
    out = tmp_path / "s.json"
    code, text, _ = _call([*common, "--paper-defaults", "--require-arrival", "--json", str(out)])
    assert code == 3
    assert "time_scaling did not arrive: joint joint1" in text
    summary = json.loads(out.read_text())
    assert summary["model"] == "diagonal" and summary["arrival"] is None
    assert summary["gain_rule"] == "bandwidth"
    code, _, _ = _call([*common, "--paper-defaults"])
    assert code == 0
    code, text, _ = _call([*common, "--require-arrival", "--json", str(out)])
    assert code == 0 and "did not arrive" not in text
    summary = json.loads(out.read_text())
    assert summary["model"] == "diagonal+gravity" and summary["gain_rule"] == "arm"
    assert summary["arrival"]["parts"] == ["friction", "damping", "terminal"]
    assert summary["schemes"]["time_scaling"]["arrived"] is True


@pytest.mark.parametrize(
    ("name", "check", "schemes"),
    [
        ("borinot_flying_arm_2", "position", tuple(SCHEMES)),
        ("gearbox_chain_7_seed4", "velocity", ("time_scaling",)),  # 7 joints: one scheme
    ],
)
def test_both_rows_keep_a_coupled_pair_inside_the_arms_limits(
    name: str, check: str, schemes: tuple[str, ...]
) -> None:
    """Two pairs of the arm matrix (seed 17, pair 1) where the nominal plan asks more than the
    arm has: on the nominal rows alone (``line_rows="nominal"``, the bench's ``nominal_rows``,
    the defaults before stop 32) borinot_flying_arm_2's link 2 swings with link 1 ((M a)_1 up
    to 1.36 × m̂_1 a_1; t_f 0.207 s against the arm's optimum 0.224 s) and joint 1 ran
    0.74–0.88 rad past its position limit at its full 2.5 N m in every scheme;
    gearbox_chain_7_seed4's joints 3, 4 and 6 fell 0.1–0.5 rad behind while braking and came
    back at 1.05–1.06 × v_max (time scaling 1.061 ×, checked here). With the defaults (both
    rows at once) the plan is one the arm can follow: every scheme arrives, inside every
    position limit, within 1.01 × the velocity limits (the property is the rows', not the
    pair's: on the nominal rows the same pair leaves them)."""
    from timescale.experiment import run
    from timescale.studies.bench.arms import draw_pairs, pair_task

    pair = draw_pairs(name, 3, 17, "loguniform")[1]
    left = 0
    for config in ("nominal_rows", "defaults"):
        blocks = run(pair_task(pair, config, schemes)).summary["schemes"].values()
        for block in blocks:
            inside = (
                block["max_position_violation"] == 0.0
                if check == "position"
                else block["max_velocity_ratio"] <= 1.01
            )
            if config == "defaults":
                assert inside and block["arrived"], block["verdict"]
            else:
                left += not inside
    assert left == len(schemes)
