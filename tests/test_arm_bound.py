"""Tests of the arm's viability bound (timescale.control.base.ArmBound): its torque box against
the closed form, and on the paper's arm driven far past its limits, the true arm kept inside
its velocity and position limits in every scheme, continuous and sampled, where the same runs
without the bound leave them; the lean loop's compiled stages and the simulator's NumPy loop
(the same kernels) agree bit for bit with it. The coupling-aware part (``ArmBound.mass``): its
projection against a general QP solver, and matrix runs that left the velocity limits through
the coupling M_ij kept inside them."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import PAPER_M_HAT, _paper_robot

from timescale import jit
from timescale.control import SCHEMES
from timescale.control.base import ArmBound, Gains
from timescale.control.kernels import (
    ARM_MARGIN_MAX,
    arm_limits,
    arm_project,
    arm_rate,
    braking_cap,
    mass_at,
    position_margin,
)
from timescale.exceptions import SettingsError
from timescale.model.nominal import Diagonal
from timescale.plan.bang_bang import plan_bang_bang
from timescale.plan.limits import Limits
from timescale.plan.path import LinePath
from timescale.sim.simulator import simulate

#: the arm's own velocity limit in these tests [rad/s]; the plan, made without it, asks 4.2
V_ARM = 1.5


def test_box_is_the_closed_form() -> None:
    """Per joint: [ĥ + m̂ λ_i (v̲ − q̇), ĥ + m̂ λ_i (v̄ − q̇)] with v̄ = min(v, sqrt(2 β d), κ d),
    d = q^upper − δ − q,
    λ_i = λ/ρ_i, κ = λ_i/2, then clipped into [τ^min, τ^max], written out by hand for three joints: one far
    from its limits, one near its upper position limit, one beyond its velocity limit."""
    m = np.array([2.0, 0.5, 1.0])
    vmax = np.array([3.0, 3.0, 1.0])
    beta = np.array([10.0, 10.0, 0.0])
    qlo = np.array([-1.0, -1.0, -1.0])
    qhi = np.array([1.0, 1.0, 1.0])
    tmin = np.array([-45.0, -45.0, -5.0])
    tmax = np.array([45.0, 45.0, 5.0])
    h = np.array([1.0, -2.0, 0.5])
    q = np.array([0.0, 0.99, 0.0])
    v = np.array([2.5, 1.0, 1.2])
    rate = 1000.0
    out = [np.zeros(3) for _ in range(4)]
    rho = np.array([1.0, 1.0, 2.0])  # joint 2 moves twice as easily as its m̂ says
    arm_limits(m, rho, vmax, beta, qlo, qhi, tmin, tmax, h, q, v, rate, *out)
    vlo, vhi, elo, ehi = out
    # joint 0: the velocity cap 3 (sqrt(2·10·1) = 4.47 and 500·1 are larger)
    assert vhi[0] == pytest.approx(1.0 + 2.0 * 1000.0 * (3.0 - 2.5))
    assert vlo[0] == pytest.approx(1.0 + 2.0 * 1000.0 * (-3.0 - 2.5))
    assert (elo[0], ehi[0]) == (-45.0, 45.0)
    # joint 1: 0.01 rad below its upper limit, braking toward δ = 3 β / (2 κ²) = 6e-5 rad short
    # of it: v̄ = min(3, sqrt(2 β (0.01 − δ)), κ (0.01 − δ)) = 0.4459
    assert position_margin(10.0, 500.0, 2.0) == pytest.approx(6e-5)
    assert vhi[1] == pytest.approx(-2.0 + 0.5 * 1000.0 * (math.sqrt(20.0 * (0.01 - 6e-5)) - 1.0))
    assert ehi[1] == -45.0  # 1 rad/s toward it: brake as hard as the limit allows
    # joint 2: no position term (β = 0), ρ = 2 (λ/2), 0.2 rad/s beyond its limit: the box's
    # top is below τ^min, and the torque limit wins
    assert vhi[2] == pytest.approx(0.5 + 500.0 * (1.0 - 1.2))
    assert ehi[2] == -5.0 and elo[2] == -5.0
    assert braking_cap(-0.01, 10.0, 500.0) == pytest.approx(-5.0)  # beyond: back inside
    assert braking_cap(1e-6, 10.0, 500.0) == pytest.approx(5e-4)  # κ d near the limit
    assert arm_rate(1000.0, 0.0) == 5000.0 and arm_rate(1000.0, 1e-3) == 500.0


def _pushed_joint(error: float, beta: float, rate: float, seconds: float) -> np.ndarray:
    """q(t) [rad] of one joint (m = m̂ = 1 kg m², limits ±1 rad, ĥ = 0) whose command pushes it
    into its upper limit at the torque limit 100 N m, while the true arm has a torque m e the
    model does not know (e = ``error`` [rad/s^2] toward the limit): the command clipped into
    the bound's box (:func:`arm_limits`, β = ``beta``, λ = ``rate``), RK4 at 2e-5 s from rest
    at 0.99 rad. The bound's velocity loop of gain λ makes it the closed loop
    d̈ + λ ḋ + λ κ d = −e on the linear part of the cap (d = q^upper − δ − q, κ = λ/2)."""
    one = np.ones(1)
    box = [np.zeros(1) for _ in range(4)]

    def accel(q: float, v: float) -> float:
        arm_limits(
            one,
            one,
            np.full(1, 10.0),
            np.full(1, beta),
            -one,
            one,
            -100.0 * one,
            100.0 * one,
            np.zeros(1),
            np.full(1, q),
            np.full(1, v),
            rate,
            *box,
        )
        tau = min(max(100.0, box[2][0]), box[3][0])
        return tau + error

    h = 2e-5
    q, v = 0.99, 0.0
    out = np.empty(int(round(seconds / h)))
    for k in range(out.size):
        k1 = (v, accel(q, v))
        k2 = (v + 0.5 * h * k1[1], accel(q + 0.5 * h * k1[0], v + 0.5 * h * k1[1]))
        k3 = (v + 0.5 * h * k2[1], accel(q + 0.5 * h * k2[0], v + 0.5 * h * k2[1]))
        k4 = (v + h * k3[1], accel(q + h * k3[0], v + h * k3[1]))
        q += h / 6.0 * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0])
        v += h / 6.0 * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1])
        out[k] = q
    return out


def test_a_model_error_does_not_push_a_joint_past_its_limit() -> None:
    """The position rows' margin δ (:func:`position_margin`) against the closed form of the
    offset a model acceleration error e leaves: one joint pushed into its upper limit settles
    at q^upper − q = δ − e / (λ κ) (the equilibrium of d̈ + λ ḋ + λ κ d = −e), and for every
    e ≤ 2 β the joint never leaves its range, the approach from the braking curve included.
    Without the margin (δ = 0, the rule before issue 20) it settled e / (λ κ) beyond the limit
    (3e-5 rad at e = 15 rad/s²; gearbox_chain_7_seed4's joint 5 1.0e-5 rad, e ≈ 130 rad/s² of
    M̂'s and ĥ's error while a neighbour braked at 1200 N m). An error of 4 β, past what δ
    covers, settles where the closed form says, e / (λ κ) − δ beyond."""
    beta, rate = 10.0, 1000.0
    kappa = rate / 2.0
    delta = position_margin(beta, kappa, 2.0)
    assert delta == pytest.approx(3.0 * beta / (2.0 * kappa**2)) and delta < ARM_MARGIN_MAX
    for error in (0.0, 15.0, 2.0 * beta, 4.0 * beta):
        q = _pushed_joint(error, beta, rate, 0.08)
        settled = 1.0 - q[-1]
        assert settled == pytest.approx(delta - error / (rate * kappa), abs=1e-9)
        if error <= 2.0 * beta:
            assert np.max(q) <= 1.0  # the approach's overshoot included


def test_bad_bound_is_refused() -> None:
    with pytest.raises(SettingsError, match="inertia"):
        ArmBound(np.array([1.0, 0.0]), 1.0, -1.0, 1.0, 0.0)
    with pytest.raises(SettingsError, match="lower"):
        ArmBound(np.array([1.0]), 1.0, 1.0, -1.0, 0.0)


def _paper(scheme: str, bound: ArmBound | None):
    """The paper's Section 6 task and controller of ``scheme`` (gains (37)), the plan made
    with the torque limits only (ṡ peaks at 4.2 1/s), and ``bound`` on the arm."""
    robot = _paper_robot()
    path = LinePath.between(np.zeros(2), np.full(2, math.pi / 4))
    limits = Limits.torque_only(robot.torque_min, robot.torque_max)
    plan = plan_bang_bang(path, PAPER_M_HAT, limits)
    model = Diagonal(PAPER_M_HAT, path.a)
    ctrl = SCHEMES[scheme](plan, Gains.paper(2), model, limits, arm_bound=bound)
    return robot, ctrl


def _bound(upper: np.ndarray | None = None, coupled: bool = False) -> ArmBound:
    """The bound on the paper's arm; ``coupled``: with the URDF's M along its line (9 nodes)."""
    robot = _paper_robot()
    mass = ends = None
    if coupled:
        path = LinePath.between(np.zeros(2), np.full(2, math.pi / 4))
        mass = np.stack([robot.mass_matrix(path(s)) for s in np.linspace(path.s0, path.sf, 9)])
        ends = (path(path.s0), path(path.sf))
    return ArmBound(
        PAPER_M_HAT,
        np.full(2, V_ARM),
        robot.q_lower,
        robot.q_upper if upper is None else upper,
        np.array([10.0, 10.0]),
        mass=mass,
        mass_from=None if ends is None else ends[0],
        mass_to=None if ends is None else ends[1],
    )


@pytest.mark.parametrize("rate", [None, 1000.0], ids=["continuous", "sampled_1kHz"])
@pytest.mark.parametrize("scheme", ["tracking", "dahl_nielsen", "time_scaling"])
def test_the_arm_stays_within_its_velocity_limits(scheme: str, rate: float | None) -> None:
    """A plan that asks 4.2 rad/s of an arm whose own limit is 1.5 rad/s: without the bound the
    true arm runs past 2 rad/s in every scheme; with it, max_t |q̇_i| ≤ 1.01 × 2.5 on both joints in
    every scheme continuous, ≤ 1.02 × sampled at 1 kHz (λ = 500 1/s there: joint 2's coupling
    torque while joint 1 accelerates over m̂_2 λ = 50 N m s/rad), and the applied
    torque stays inside ±45, ±4 N m."""
    robot, free = _paper(scheme, None)
    res = simulate(robot, free, 0.45, dt=1e-4, rate=rate)
    assert np.max(np.abs(res.v)) > 1.3 * V_ARM
    robot, ctrl = _paper(scheme, _bound())
    res = simulate(robot, ctrl, 0.45, dt=1e-4, rate=rate)
    assert np.max(np.abs(res.v)) <= (1.01 if rate is None else 1.02) * V_ARM
    assert np.all(res.tau <= robot.torque_max + 1e-12)
    assert np.all(res.tau >= robot.torque_min - 1e-12)


@pytest.mark.parametrize("rate", [None, 1000.0], ids=["continuous", "sampled_1kHz"])
def test_the_arm_stays_within_its_position_limits(rate: float | None) -> None:
    """Plain tracking with the paper's gains overshoots joint 2's goal π/4 by 0.28 rad (Section
    6.4's failure of eq. (22)); with an upper limit 0.02 rad above the goal in the bound, joint
    2 stays below it to 1e-3 rad."""
    robot, free = _paper("tracking", None)
    res = simulate(robot, free, 1.0, dt=1e-4, rate=rate)
    upper = np.array([math.pi, math.pi / 4 + 0.02])
    assert np.max(res.q[:, 1]) > upper[1] + 0.1
    robot, ctrl = _paper("tracking", _bound(upper))
    res = simulate(robot, ctrl, 1.0, dt=1e-4, rate=rate)
    assert np.max(res.q[:, 1]) <= upper[1] + 1e-3


@pytest.mark.skipif(not jit.enabled(), reason="Numba is not installed")
@pytest.mark.parametrize(
    ("scheme", "rate", "coupled"),
    [
        ("tracking", 1000.0, False),
        ("dahl_nielsen", None, False),
        ("time_scaling", None, False),
        ("time_scaling", 1e3, False),
        ("tracking", None, True),
        ("dahl_nielsen", 1e3, True),
        ("time_scaling", None, True),
    ],
)
def test_lean_loop_with_the_bound_is_the_numpy_loop(
    scheme: str, rate: float | None, coupled: bool
) -> None:
    """The lean loop's compiled stages and the simulator's NumPy loop around Controller.law
    give the same series to the last bit with the bound active (it acts from t ≈ 0.1 s on),
    with and without its mass table."""
    robot, ctrl = _paper(scheme, _bound(coupled=coupled))
    fast = simulate(robot, ctrl, 0.25, dt=1e-4, rate=rate)
    robot, ctrl = _paper(scheme, _bound(coupled=coupled))
    with jit.disabled():
        slow = simulate(robot, ctrl, 0.25, dt=1e-4, rate=rate)
    np.testing.assert_array_equal(fast.q, slow.q)
    np.testing.assert_array_equal(fast.tau, slow.tau)


def test_coupling_is_the_inverse_inertia_diagonal_against_m_hat(arm) -> None:  # type: ignore[no-untyped-def]
    """ρ_i = max(1, max over the line of m̂_i (M⁻¹)_ii): on the Panda with joints 1 and 3 in
    line (q_2 = 0) they move together, their difference has little inertia and ρ ≫ 1 on both;
    on the paper's two-link arm, computed by hand from the Appendix's M(q) at the line's ends
    and middle."""
    from conftest import _paper_robot

    from timescale.experiment import arm_coupling
    from timescale.plan.path import LinePath

    panda = arm("panda")
    q = np.array([0.0, 0.0, 0.0, -1.5, 0.0, 1.5, 0.0])
    path = LinePath.between(q, q + np.array([0.5, 0.0, 0.5, 0.0, 0.0, 0.0, 0.0]))
    m = np.array([panda.mass_matrix(q)[i, i] for i in range(7)])
    rho = arm_coupling(panda, path, m, samples=3)
    assert rho[0] > 10 and rho[2] > 10 and np.all(rho >= 1.0)
    robot = _paper_robot()
    path = LinePath.between(np.zeros(2), np.full(2, math.pi / 4))
    m_hat = PAPER_M_HAT
    want = np.ones(2)
    for s in np.linspace(path.s0, path.sf, 5):
        M = robot.mass_matrix(path(s))
        inv_diag = np.array([M[1, 1], M[0, 0]]) / (M[0, 0] * M[1, 1] - M[0, 1] ** 2)
        want = np.maximum(want, m_hat * inv_diag)
    np.testing.assert_allclose(arm_coupling(robot, path, m_hat), want, rtol=1e-12)


def _nearest(
    M: np.ndarray,
    h: np.ndarray,
    tmin: np.ndarray,
    tmax: np.ndarray,
    alo: np.ndarray,
    ahi: np.ndarray,
    x0: np.ndarray,
) -> np.ndarray | None:
    """The reference: argmin (x − x0)ᵀ M (x − x0) with alo ≤ x ≤ ahi, τ^min ≤ M x + h ≤ τ^max,
    by SciPy's SLSQP; None where it finds no feasible point (the two sets do not meet)."""
    from scipy.optimize import minimize

    def rows(x: np.ndarray) -> np.ndarray:
        tau = M @ x + h
        return np.concatenate([x - alo, ahi - x, tmax - tau, tau - tmin])

    ref = minimize(
        lambda x: float((x - x0) @ M @ (x - x0)),
        np.clip(x0, alo, ahi),
        jac=lambda x: 2 * M @ (x - x0),
        constraints=[{"type": "ineq", "fun": rows}],
        method="SLSQP",
        options={"ftol": 1e-14, "maxiter": 500},
    )
    if not ref.success or np.min(rows(ref.x)) < -1e-8:
        return None
    return np.asarray(ref.x)


def test_projection_is_the_nearest_feasible_acceleration() -> None:
    """arm_project: a command whose acceleration M̂⁻¹(sat(τ) − ĥ) lies in the box is left as it
    is; otherwise the result's acceleration is the one nearest to the saturated command's (in
    the metric of M) within the box and the torque limits: SciPy's SLSQP on that programme gives
    the same to 1e-6 of the box's width, on random coupled 4-joint mass matrices."""
    rng = np.random.default_rng(3)
    compared = 0
    for _ in range(100):
        L = rng.normal(size=(4, 4))
        M = L @ L.T + 0.2 * np.eye(4)
        h = rng.normal(size=4)
        tmax = rng.uniform(5.0, 20.0, 4)
        tmin = -tmax
        alo = -rng.uniform(0.5, 30.0, 4)
        ahi = rng.uniform(0.5, 30.0, 4)
        tau = rng.normal(scale=15.0, size=4)
        out = tau.copy()
        moved = arm_project(M, h, tmin, tmax, alo, ahi, out)
        x0 = np.linalg.solve(M, np.clip(tau, tmin, tmax) - h)
        if np.all((alo <= x0) & (x0 <= ahi)):
            assert not moved and np.array_equal(out, tau)
            continue
        assert moved
        want = _nearest(M, h, tmin, tmax, alo, ahi, x0)
        if want is None:
            continue  # the box and the torque limits do not meet: nothing to compare
        compared += 1
        x = np.linalg.solve(M, out - h)
        np.testing.assert_allclose(x, want, atol=1e-6 * float(np.max(ahi - alo)))
    assert compared >= 10  # the comparison did happen


def test_mass_table_is_interpolated_along_the_line() -> None:
    """mass_at: at a node of the line M̂ is that node's matrix; half way between two nodes their
    mean; off the line, the matrix of q's orthogonal projection onto it; beyond its ends, the
    end's."""
    a = np.array([[2.0, 0.5], [0.5, 1.0]])
    b = np.array([[4.0, -0.5], [-0.5, 3.0]])
    c = np.array([[1.0, 0.0], [0.0, 1.0]])
    table = np.concatenate([a, b, c])  # nodes at u = 0, 0.5, 1 of the line (0, 0) → (2, 0)
    start, end = np.zeros(2), np.array([2.0, 0.0])
    out = np.zeros((2, 2))
    for q, want in [
        ((1.0, 0.0), b),
        ((0.5, 0.7), (a + b) / 2),
        ((3.0, -1.0), c),
        ((-1.0, 0.0), a),
    ]:
        mass_at(table, start, end, np.array(q), out)
        np.testing.assert_allclose(out, want, rtol=1e-15)


#: matrix runs (arm, seed, pair, scheme, a bound on t@1e-3 / the exact optimum's t_f) of the
#: defaults whose true arm left its velocity limits through the coupling with the per-joint box
#: alone: twodofs 1.027 × (t 1.40 ×), xarm7 1.021 × (t 1.19 ×; 1.69 × while c̈ was still taken
#: within the per-joint box, the arm held at 0.69 × v_max)
COUPLED_CASES = [("twodofs", 0, 1, "time_scaling", 1.45), ("xarm7", 0, 1, "time_scaling", 1.25)]


@pytest.mark.parametrize(("name", "seed", "draw", "scheme", "slowest"), COUPLED_CASES)
def test_a_coupled_matrix_run_stays_within_its_velocity_limits(
    name: str, seed: int, draw: int, scheme: str, slowest: float
) -> None:
    """On matrix pairs of the defaults where a joint was pushed past its limit by a neighbour's
    torque through M_ij (measured on the plant's true velocity), the bound with the URDF's M
    along the line keeps the arm within 1.01 × v_max, and the arm arrives within ``slowest`` ×
    the exact optimum's t_f (toppra-checked phase plane, the task's own limits)."""
    import dataclasses

    from timescale.experiment import Task, run, task_limits
    from timescale.plan.optimum import time_optimal_line
    from timescale.studies.bench.arms import _robot, draw_pairs

    pair = next(p for p in draw_pairs(name, 3, seed, "loguniform") if p.draw == draw)
    robot = _robot(name)
    task = Task(robot, np.array(pair.start), np.array(pair.goal), schemes=(scheme,))
    task = dataclasses.replace(task, goal_tol=1e-3, stop_at_rest=True)
    report = run(task)
    block = report.summary["schemes"][scheme]
    assert block["max_velocity_ratio"] <= 1.01
    assert block["arrived"]
    path = report.plan.path
    optimum = time_optimal_line(robot, path.start, path.goal, limits=task_limits(task))
    assert block["time_to_goal_at"]["0.001"] <= slowest * optimum.duration


def test_projection_says_when_the_box_and_the_torque_limits_do_not_meet() -> None:
    """arm_project's status: 0 for a command already inside, 1 for a projection onto a point of
    both sets, 2 where no torque within the limits gives an acceleration in the box (one joint,
    M = 1, ĥ = 0: |τ| ≤ 1 gives |q̈| ≤ 1, and the box asks for q̈ ∈ [5, 6]); arm_command then
    falls back on the per-joint box."""
    M, h = np.eye(1), np.zeros(1)
    tmin, tmax = np.array([-1.0]), np.array([1.0])
    tau = np.array([0.5])
    assert arm_project(M, h, tmin, tmax, np.array([-2.0]), np.array([2.0]), tau) == 0
    tau = np.array([0.9])
    assert arm_project(M, h, tmin, tmax, np.array([-2.0]), np.array([0.25]), tau) == 1
    np.testing.assert_allclose(tau, [0.25], atol=1e-9)
    tau = np.array([0.9])
    assert arm_project(M, h, tmin, tmax, np.array([5.0]), np.array([6.0]), tau) == 2


def test_finger_edu_pair_that_diverged_stays_near_its_velocity_limits() -> None:
    """finger_edu (seed 3, pair 2 of the arm matrix), Dahl–Nielsen with the defaults: joint 1
    saturates at −1000 N m and drives joint 0 through the coupling, where the projection found no
    command inside both sets; its compromise pushed joint 0 on to 14 × v_max (1.2e4 rad off after
    1 s). With the per-joint box deciding there, the true arm stays within 1.01 × v_max over the
    motion (t_f = 7.0 ms)."""
    from timescale import Task, load_robot, run

    robot = load_robot("finger_edu", geometry=False)
    start = [-1.4062104414868075, -0.6890036555235364, -2.676585226617659]
    goal = [0.6178428968187026, 1.3350496827819738, 1.371521450006246]
    rep = run(Task(robot, start=start, goal=goal, schemes=("dahl_nielsen",), duration=0.03))
    res = rep.results["dahl_nielsen"]
    assert np.max(np.abs(res.v) / robot.velocity_max) <= 1.01


def test_the_gearbox_pair_that_left_its_range_stays_inside() -> None:
    """gearbox_chain_7_seed4 (seed 0, pair 2 of the arm matrix's log-uniform draw), Dahl–Nielsen
    with ``--model full --plan optimum``: joint 5's goal is 0.069 rad below its upper limit; the
    arm overshoots it, joint 5 at its −28 N m limit while joint 4 brakes, and the model error of
    the projection (e ≈ 240 rad/s² here) held it 1.9e-5 rad beyond the limit. With the margin the
    true arm stays inside every position limit and still arrives."""
    from timescale.experiment import run
    from timescale.studies.bench.arms import draw_pairs, pair_task

    pair = draw_pairs("gearbox_chain_7_seed4", 3, 0, "loguniform")[2]
    report = run(pair_task(pair, "best", ("dahl_nielsen",)))
    block = report.summary["schemes"]["dahl_nielsen"]
    assert block["max_position_violation"] == 0.0
    assert block["arrived"]
