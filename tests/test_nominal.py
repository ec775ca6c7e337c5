"""Tests of the nominal models (timescale.model.nominal) and of the c̈ bounds (31)–(32) they give.

The references are independent of the code under test: the Appendix closed form of
``reference_two_link`` for the paper's arm, and Pinocchio's CRBA mass matrix, Coriolis matrix
and generalised gravity (not the RNEA the models use) for UR5 and the Panda. The c̈ interval
the controller computes is compared with a brute-force scan: the set of c̈ whose torque of
eq. (28), written out by hand, is inside the limits of eq. (2).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest
import reference_two_link as ref

from timescale.control import Gains, TimeScalingController
from timescale.exceptions import JointNameError, SettingsError
from timescale.model.nominal import MODELS, Full, make_model, with_payload
from timescale.model.robot import Robot
from timescale.plan.bang_bang import BangBangPlan, estimate_nominal_inertia, plan_bang_bang
from timescale.plan.limits import Limits
from timescale.plan.path import LinePath

#: (arm, start, goal): the paper's task, a UR5 move with joints moving backwards (a_i < 0) and
#: a Panda move; the Panda's joint 3 does not move (a_3 = 0)
ARMS = {
    "paper": (np.zeros(2), np.full(2, math.pi / 4)),
    "ur5": (np.zeros(6), np.array([1.0, -1.0, 1.2, -0.8, 1.0, 1.0])),
    "panda": (
        np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]),
        np.array([0.5, -0.4, 0.0, -1.9, 0.4, 1.9, 1.2]),
    ),
}


def _robot(name: str, paper_robot: Robot, arm: Callable[[str], Robot]) -> Robot:
    return paper_robot if name == "paper" else arm(name)


def _setup(name: str, robot: Robot) -> tuple[BangBangPlan, np.ndarray, Gains]:
    start, goal = ARMS[name]
    path = LinePath.between(start, goal)
    if name == "paper":
        m_hat, gains = np.array([2.0, 0.1]), Gains.paper(2)
    else:
        m_hat = estimate_nominal_inertia(robot.mass_matrix, path)
        gains = Gains.from_bandwidth(m_hat)
    limits = Limits.torque_only(robot.torque_min, robot.torque_max)
    return plan_bang_bang(path, m_hat, limits), m_hat, gains


def _model_terms(
    name: str, model: str, friction: bool, robot: Robot, m_hat: np.ndarray, a: np.ndarray
) -> Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]:
    """(q, q̇) -> (K, H) with τ_ff = K p̈ + H, K (n,), from the independent references."""

    def terms(q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if name == "paper":
            M = ref.mass_matrix(q)
            Cv = ref.coriolis_matrix(q, v) @ v
            g = ref.gravity_torque(q, robot.gravity)
            f = ref.friction_torque(v)
        else:
            M = robot.mass_matrix(q)  # CRBA
            Cv = robot.coriolis_matrix(q, v) @ v
            g = robot.gravity_torque(q)
            f = robot.viscous * v + robot.coulomb * np.sign(v)
        f = f if friction else np.zeros_like(f)
        if model == "diagonal":
            return m_hat * a, np.zeros_like(a)
        if model == "diagonal+gravity":
            return m_hat * a, g + f
        return M @ a, Cv + g + f

    return terms


def _scan(
    torque: Callable[[np.ndarray], np.ndarray],
    tmin: np.ndarray,
    tmax: np.ndarray,
    span: float,
    points: int = 200_001,
) -> tuple[float, float]:
    """{x ∈ [−span, span] : τ_min ≤ torque(x) ≤ τ_max} by a fine scan refined by bisection at
    both ends; (nan, nan) if no sample is feasible."""
    x = np.linspace(-span, span, points)
    ok = np.all((torque(x) >= tmin - 1e-9) & (torque(x) <= tmax + 1e-9), axis=1)
    if not ok.any():
        return math.nan, math.nan
    idx = np.flatnonzero(ok)
    assert idx[0] > 0 and idx[-1] < points - 1, "the feasible set reaches the end of the scan"
    assert np.all(np.diff(idx) == 1), "the feasible set is not an interval"

    def feasible(v: float) -> bool:
        t = torque(np.array([v]))[0]
        return bool(np.all(t >= tmin - 1e-9) and np.all(t <= tmax + 1e-9))

    def refine(bad: float, good: float) -> float:
        for _ in range(60):
            mid = 0.5 * (bad + good)
            good, bad = (mid, bad) if feasible(mid) else (good, mid)
        return good

    return refine(x[idx[0] - 1], x[idx[0]]), refine(x[idx[-1] + 1], x[idx[-1]])


@pytest.mark.parametrize("friction", [False, True], ids=["no-friction", "friction"])
@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("name", list(ARMS))
def test_cdd_interval_equals_brute_force_set(
    name: str,
    model: str,
    friction: bool,
    paper_robot: Robot,
    arm: Callable[[str], Robot],
) -> None:
    """For random states (t, q, q̇, c, ċ), the c̈ interval of eqs. (31)–(32) the time-scaling
    controller computes equals the set of c̈ for which the torque of eq. (28) — k σ̈ + h + K_v ė_p
    + K_p e_p with σ̈ = c̈ s + γ, the model's k, h from the independent references — is inside
    the limits of eq. (2) for every joint; an empty interval (c̈^min > c̈^max) exactly when no
    c̈ is feasible. Joints with k_i = 0 (diagonal, a_i = 0) are excluded: c̈ cannot move them."""
    if model == "diagonal" and friction:
        pytest.skip("the diagonal model has no friction term")
    robot = _robot(name, paper_robot, arm)
    plan, m_hat, gains = _setup(name, robot)
    a, b = plan.path.a, plan.path.b
    nominal = make_model(model, m_hat, a, robot, friction)
    limits = Limits.torque_only(robot.torque_min, robot.torque_max)
    ctrl = TimeScalingController(plan, gains, nominal, limits)
    terms = _model_terms(name, model, friction, robot, m_hat, a)
    rng = np.random.default_rng(abs(hash((name, model, friction))) % 2**32)
    noise = 0.2 * np.min(robot.torque_max) / np.max(gains.kp)  # feedback of ~20 % of a limit
    checked = empties = 0
    for _ in range(12):
        t = rng.uniform(0.0, 1.3 * plan.duration)
        c, cd = rng.uniform(0.6, 1.1), rng.uniform(-1.0, 1.0)
        s, sd, sdd = (float(x) for x in plan.at_time(t))
        sigma, sigma_d = c * s, cd * s + c * sd
        q = a * sigma + b + rng.normal(0.0, noise, a.size)
        v = a * sigma_d + rng.normal(0.0, 0.05, a.size)
        gamma = 2 * cd * sd + c * sdd  # eq. (27)
        fb = gains.kv * (a * sigma_d - v) + gains.kp * (a * sigma + b - q)  # eqs. (29)–(30)
        K, H = terms(q, v)
        keep = np.abs(K) > 1e-12
        tmin, tmax = robot.torque_min[keep], robot.torque_max[keep]

        def torque(
            x: np.ndarray,
            s: float = s,
            gamma: float = gamma,
            K: np.ndarray = K,
            H: np.ndarray = H,
            fb: np.ndarray = fb,
            keep: np.ndarray = keep,
        ) -> np.ndarray:
            sigma_dd = np.asarray(x)[:, None] * s + gamma
            return (sigma_dd * K + H + fb)[:, keep]  # eq. (28)

        lo, hi = ctrl.cdd_interval(t, q, v, np.array([c, cd]))
        span = 4.0 * max(1.0, *(abs(x) for x in (lo, hi) if math.isfinite(x)))
        blo, bhi = _scan(torque, tmin, tmax, span)
        if math.isnan(blo):
            assert lo > hi, f"no feasible c̈ but the interval is [{lo}, {hi}]"
            empties += 1
            continue
        assert lo <= hi
        assert lo == pytest.approx(blo, rel=1e-7, abs=1e-7 * span)
        assert hi == pytest.approx(bhi, rel=1e-7, abs=1e-7 * span)
        checked += 1
    assert checked >= 3, f"only {checked} non-empty states (and {empties} empty) were checked"


def test_paper_interval_at_t0_is_the_papers_closed_form(paper_robot: Robot) -> None:
    """At t = 0 (c = 1, ċ = 0, at rest at the start, e_p = 0) the bound before eq. (31) is
    c̈_i^max = (τ_i^max − m̂_i a_i s̈_max)/(m̂_i a_i s_0): (45 − 2·22.5)/2 = 0 and
    (4 − 0.1·22.5)/0.1 = 17.5, so c̈^max = 0; c̈^min = max(−90/2, −6.25/0.1) = −45. g(0) = 0,
    so diagonal+gravity and diagonal agree there."""
    plan, m_hat, gains = _setup("paper", paper_robot)
    for model in ("diagonal", "diagonal+gravity"):
        nominal = make_model(model, m_hat, plan.path.a, paper_robot)
        limits = Limits.torque_only(paper_robot.torque_min, paper_robot.torque_max)
        ctrl = TimeScalingController(plan, gains, nominal, limits)
        lo, hi = ctrl.cdd_interval(0.0, np.zeros(2), np.zeros(2), np.array([1.0, 0.0]))
        assert lo == pytest.approx(-45.0, abs=1e-9)
        assert hi == pytest.approx(0.0, abs=1e-9)


def test_full_model_coefficients_are_the_appendix_inverse_dynamics(paper_robot: Robot) -> None:
    """The full model's k = M(q) a and h = C(q, q̇) q̇ + g(q) [+ f(q̇)] equal the Appendix closed
    form (eq. 1) at random states, with and without the URDF friction."""
    a = np.array([1.0, 1.0])
    rng = np.random.default_rng(3)
    for friction in (False, True):
        model = Full(a, paper_robot, friction)
        for _ in range(5):
            q, v = rng.uniform(-2, 2, 2), rng.uniform(-3, 3, 2)
            k, h = model.coefficients(q, v)
            f = ref.friction_torque(v) if friction else 0.0
            np.testing.assert_allclose(k, ref.mass_matrix(q) @ a, rtol=1e-10)
            expected = ref.coriolis_matrix(q, v) @ v + ref.gravity_torque(q) + f
            np.testing.assert_allclose(h, expected, rtol=1e-10, atol=1e-10)


def test_gravity_model_holds_the_arm_at_rest(paper_robot: Robot) -> None:
    """diagonal+gravity at rest on the reference (e_p = 0, c = 1, after t_f): the torque sent is
    the Appendix gravity g(q_goal), the torque that holds the arm still; the paper's diagonal
    model sends 0 there."""
    plan, m_hat, gains = _setup("paper", paper_robot)
    goal = plan.path.goal
    t = plan.duration + 0.1
    for model, expected in (
        ("diagonal+gravity", ref.gravity_torque(goal)),
        ("diagonal", np.zeros(2)),
    ):
        nominal = make_model(model, m_hat, plan.path.a, paper_robot)
        limits = Limits.torque_only(paper_robot.torque_min, paper_robot.torque_max)
        ctrl = TimeScalingController(plan, gains, nominal, limits)
        tau, _ = ctrl.law(t, goal, np.zeros(2), np.array([1.0, 0.0]))
        np.testing.assert_allclose(tau, expected, atol=1e-9)


def test_with_payload_adds_the_point_mass_of_the_closed_form(paper_robot: Robot) -> None:
    """A point mass m at the tip of link 2 (l_2 = 0.45 m down the link) adds, by hand,
    m(l1² + l2² + 2 l1 l2 cos q2), m(l2² + l1 l2 cos q2), m l2² to M11, M12, M22 and
    m g (l1 sin q1 + l2 sin(q1 + q2)), m g l2 sin(q1 + q2) to g(q); the plant is unchanged."""
    m, l1, l2, g = 1.5, ref.L1, ref.L2, paper_robot.gravity
    loaded = with_payload(paper_robot, m, (0.0, 0.0, -l2))
    q = np.array([0.4, -0.7])
    c2, s1, s12 = math.cos(q[1]), math.sin(q[0]), math.sin(q[0] + q[1])
    dM = m * np.array(
        [[l1**2 + l2**2 + 2 * l1 * l2 * c2, l2**2 + l1 * l2 * c2], [l2**2 + l1 * l2 * c2, l2**2]]
    )
    np.testing.assert_allclose(loaded.mass_matrix(q), ref.mass_matrix(q) + dM, rtol=1e-10)
    dg = m * g * np.array([l1 * s1 + l2 * s12, l2 * s12])
    np.testing.assert_allclose(loaded.gravity_torque(q), ref.gravity_torque(q, g) + dg, rtol=1e-10)
    np.testing.assert_allclose(paper_robot.gravity_torque(q), ref.gravity_torque(q, g), rtol=1e-10)
    # the controller believes the payload: its full model differs from the plant by exactly it
    k, h = Full(np.ones(2), loaded).coefficients(q, np.zeros(2))
    np.testing.assert_allclose(h, ref.gravity_torque(q, g) + dg, rtol=1e-10)
    np.testing.assert_allclose(k, (ref.mass_matrix(q) + dM) @ np.ones(2), rtol=1e-10)


def test_bad_models_and_payloads_raise(paper_robot: Robot) -> None:
    """An unknown model name, a URDF model missing, a non-finite payload, a payload removing
    more mass than the body has and an unknown joint each raise a one-line TimescaleError."""
    a = np.ones(2)
    with pytest.raises(SettingsError, match="expected one of"):
        make_model("exact", np.ones(2), a, paper_robot)
    with pytest.raises(SettingsError, match="URDF model"):
        make_model("full", np.ones(2), a, None)
    with pytest.raises(SettingsError, match="finite"):
        with_payload(paper_robot, math.nan)
    with pytest.raises(SettingsError, match="negative mass"):
        with_payload(paper_robot, -100.0)
    with pytest.raises(JointNameError):
        with_payload(paper_robot, 1.0, joint="elbow")
