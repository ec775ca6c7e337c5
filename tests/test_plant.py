"""Tests of the Pinocchio plant's stick–slip friction (timescale.sim.plant) against physics:

- a static hold: an arm whose gravity torque lies inside the Coulomb cone stays where it is
  (to 1e-9 rad over 10 s), where the former sgn(q̇) model creeps;
- a breakaway at the right torque: under a torque ramp the joint starts to move exactly when
  |τ − g| exceeds f_C, and then follows the 1-DOF equation of motion of the Appendix solved by
  SciPy to 1e-12;
- the constrained dynamics of the stuck set: the friction a stuck joint needs is the
  constraint force of eq. (1) with q̈_j = 0 (checked by RNEA), and the mode choice is the
  minimiser of the convex maximum-dissipation problem (checked by brute force);
- the event location's trial steps taken by the compiled stages (the lean loop's) give the
  plant's own steps bit for bit;
- convergence: halving dt changes the final errors of the paper's arm, where the arm ends up
  stuck, by < 1 % (the former model: up to 30 %).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import ClassVar

import numpy as np
import pytest

from timescale.control import Controller, Gains
from timescale.experiment import Task, run
from timescale.model.catalogue import load_robot
from timescale.model.nominal import Diagonal
from timescale.model.robot import Robot
from timescale.plan.bang_bang import plan_bang_bang
from timescale.plan.limits import Limits
from timescale.plan.path import LinePath
from timescale.sim.common import HeldSlip
from timescale.sim.plant import HeldTorque, PinocchioPlant, make_plant
from timescale.sim.result import SimulationResult
from timescale.sim.simulator import simulate

SimFn = Callable[..., SimulationResult]

#: Appendix, Table 1, and the friction coefficients (g = 9.8 m/s²)
M1, M2, L1, LC1, LC2, I1, I2, G = 23.90, 3.88, 0.45, 0.091, 0.048, 1.27, 0.09, 9.8
B1, FC1 = 2.288, 7.5


class OpenLoop(Controller):
    """τ(t) given as a function of time only (no feedback): the plant's behaviour alone."""

    scheme: ClassVar[str] = "open_loop"
    torque_of_time: Callable[[float], np.ndarray]

    def law(
        self, t: float, q: np.ndarray, v: np.ndarray, z: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        self.last_empty = False
        return self.torque_of_time(t), z

    def reference(self, t: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        m = np.size(t)
        return np.zeros((m, self.path.n)), np.zeros((m, self.path.n))


def open_loop(robot: Robot, q0: np.ndarray, tau: Callable[[float], np.ndarray]) -> OpenLoop:
    path = LinePath.between(q0, q0)
    limits = Limits.torque_only(robot.torque_min, robot.torque_max)
    plan = plan_bang_bang(path, np.ones(robot.n), limits)
    ctrl = OpenLoop(
        plan,
        Gains(np.ones(robot.n), np.ones(robot.n)),
        Diagonal(np.ones(robot.n), path.a),
        limits,
    )
    ctrl.torque_of_time = tau
    return ctrl


# ---- static hold -------------------------------------------------------------------------------
#: |g(q)| = (4.50, 0.71) N m at this pose, inside f_C = (7.5, 1.7): friction alone holds the arm
HOLD_POSE = np.array([0.1, 0.3])


@pytest.mark.parametrize("rate", [None, 1000.0])
def test_arm_inside_the_friction_cone_stays_put_bit_for_bit(
    paper_robot: Robot, rate: float | None
) -> None:
    """Zero torque at a pose where every |g_i(q)| < f_Ci: friction holds the arm, so it must
    not move. Every sample of 1 s (dt = 1e-4 s, 10^4 steps) is the pose it was released at,
    bit for bit, at exactly zero velocity, continuous or sampled; the former sgn(q̇) model lets
    it creep by more than 1e-6 rad within 1 s (what the issue measured).

    1 s checks what 10 s did (within 1e-9 rad, 10 times longer): the plant and the zero torque
    do not depend on time, so a step that returns the state it was given returns it forever;
    the bit-for-bit equality at every step is what makes that argument hold."""
    g = paper_robot.gravity_torque(HOLD_POSE)
    assert np.all(np.abs(g) < 0.7 * paper_robot.coulomb)  # the premise, from the model itself

    def zero(t: float) -> np.ndarray:
        return np.zeros(2)

    r = simulate(paper_robot, open_loop(paper_robot, HOLD_POSE, zero), 1.0, dt=1e-4, rate=rate)
    assert r.t[-1] == pytest.approx(1.0) and r.t.size >= 1001
    np.testing.assert_array_equal(r.q, np.broadcast_to(HOLD_POSE, r.q.shape))
    assert float(np.max(np.abs(r.v))) == 0.0
    sign = PinocchioPlant(paper_robot, friction="sign")
    r_old = simulate(
        paper_robot, open_loop(paper_robot, HOLD_POSE, zero), 1.0, dt=1e-4, rate=rate, plant=sign
    )
    assert float(np.max(np.abs(r_old.q - HOLD_POSE))) > 1e-6


def test_stuck_joint_holds_while_the_other_swings(paper_robot: Robot) -> None:
    """Joint 1 held by friction (its torque g_1 and the coupling of the swinging link 2 stay
    inside ±7.5 N m), joint 2 released at 3 rad/s with no torque: joint 1 does not move at all,
    and joint 2 follows its 1-DOF equation M_22 q̈_2 = −g_2 − b_2 q̇_2 − f_C2 sgn(q̇_2) (SciPy,
    1e-12) until its velocity reaches zero, where it sticks for good (|g_2| < f_C2 there).
    Tolerance 1e-8 rad: RK4 at dt = 1e-4 s and the located stop are far below it."""
    from scipy.integrate import solve_ivp

    q0 = np.array([0.1, 0.0])
    g1 = float(paper_robot.gravity_torque(q0)[0])

    def hold(t: float) -> np.ndarray:
        return np.array([g1, 0.0])

    r = simulate(
        paper_robot, open_loop(paper_robot, q0, hold), 1.0, dt=1e-4, v0=np.array([0.0, 3.0])
    )
    np.testing.assert_array_equal(r.q[:, 0], q0[0])
    np.testing.assert_array_equal(r.v[:, 0], 0.0)
    m22, b2, fc2 = M2 * LC2**2 + I2, 0.175, 1.7

    def one_dof(t: float, y: np.ndarray) -> list[float]:
        g2 = M2 * LC2 * G * math.sin(q0[0] + y[0])
        return [y[1], (-g2 - b2 * y[1] - fc2) / m22]

    def stops(t: float, y: np.ndarray) -> float:
        return float(y[1])

    stops.terminal = True  # type: ignore[attr-defined]
    ref = solve_ivp(
        one_dof, (0.0, 1.0), [0.0, 3.0], method="DOP853", events=stops, rtol=1e-12, atol=1e-14
    )
    t_stop, q_stop = float(ref.t_events[0][0]), float(ref.y_events[0][0][0])
    assert 0.1 < t_stop < 0.5 and q_stop > 0.1  # it really swung
    assert abs(M2 * LC2 * G * math.sin(q0[0] + q_stop)) < fc2  # and friction can hold it there
    moving = r.t < t_stop
    dense = solve_ivp(
        one_dof,
        (0.0, t_stop),
        [0.0, 3.0],
        method="DOP853",
        t_eval=r.t[moving],
        rtol=1e-12,
        atol=1e-14,
    )
    assert float(np.max(np.abs(r.q[moving, 1] - dense.y[0]))) <= 1e-8
    assert float(np.max(np.abs(r.q[~moving, 1] - q_stop))) <= 1e-8
    np.testing.assert_array_equal(r.v[~moving, 1], 0.0)


# ---- breakaway -----------------------------------------------------------------------------------
def _g1(q1: float) -> float:
    """g_1(q_1, q_2 = 0) of the Appendix [N m]."""
    return ((M1 * LC1 + M2 * L1) * G + M2 * LC2 * G) * math.sin(q1)


M11_Q2_0 = M1 * LC1**2 + M2 * (L1**2 + LC2**2 + 2 * L1 * LC2) + I1 + I2  #: M_11(q_2 = 0) [kg m²]


@pytest.mark.parametrize(("q10", "rate_nm_s"), [(0.0, 75.0), (0.1, 75.0), (0.1, -60.0)])
def test_breakaway_happens_when_torque_minus_gravity_exceeds_coulomb(
    paper_robot: Robot, q10: float, rate_nm_s: float
) -> None:
    """τ_1 = k t on joint 1 (τ_2 = 0), the arm at rest at (q10, 0): joint 1 starts to move at
    exactly t* = (g_1(q10) ± f_C1)/k, when |τ_1 − g_1| reaches f_C1, and then follows the 1-DOF
    equation M_11 q̈_1 = k t − g_1(q_1) − b_1 q̇_1 − f_C1 sgn(q̇_1) of the Appendix (joint 2
    stays stuck: the torque on it stays inside ±1.7 N m), solved by SciPy's DOP853 to 1e-12.

    Tolerance: 1e-9 rad against a motion of ~5e-3 rad. RK4's error at dt = 1e-4 s on this
    smooth motion is below 1e-12 rad; the breakaway instant is located to 1e-13 s, and a
    delay δ only shifts q_1 by ~k δ (t − t*)²/(2 M_11) ≈ 1e-15 rad. A breakaway one step
    late (the un-located alternative) would be off by k dt (t − t*)²/(2 M_11) ≈ 6e-8 rad."""
    from scipy.integrate import solve_ivp

    k = rate_nm_s
    q0 = np.array([q10, 0.0])
    t_star = (_g1(q10) + math.copysign(FC1, k)) / k
    assert 0.05 < t_star < 0.2

    def ramp(t: float) -> np.ndarray:
        return np.array([k * t, 0.0])

    duration = t_star + 0.1
    r = simulate(paper_robot, open_loop(paper_robot, q0, ramp), duration, dt=1e-4)
    before = r.t < t_star - 1e-12
    np.testing.assert_array_equal(r.q[before], np.broadcast_to(q0, r.q[before].shape))
    np.testing.assert_array_equal(r.q[:, 1], 0.0)  # joint 2 held throughout
    s = np.sign(k)

    def one_dof(t: float, y: np.ndarray) -> list[float]:
        return [y[1], (k * t - _g1(y[0]) - B1 * y[1] - FC1 * s) / M11_Q2_0]

    after = ~before
    ref = solve_ivp(
        one_dof,
        (t_star, r.t[-1]),
        [q10, 0.0],
        method="DOP853",
        t_eval=r.t[after],
        rtol=1e-12,
        atol=1e-14,
    )
    assert ref.success
    err = np.abs(r.q[after, 0] - ref.y[0])
    assert abs(ref.y[0, -1] - q10) > 1e-3  # it really moved
    assert float(np.max(err)) <= 1e-9, float(np.max(err))


# ---- the constrained dynamics ---------------------------------------------------------------------
@pytest.fixture(scope="module")
def panda_plant() -> PinocchioPlant:
    """The Panda's 7 arm joints with a Coulomb friction of 2 N m on each (the URDF has none)."""
    try:
        robot = load_robot("panda", geometry=False)
    except Exception as exc:  # example-robot-data without the Panda
        pytest.skip(str(exc))
    return PinocchioPlant(dataclasses.replace(robot, coulomb=np.full(robot.n, 2.0)))


def test_stuck_joints_friction_is_the_constraint_force_of_eq_1(panda_plant: PinocchioPlant) -> None:
    """In a mode with some joints stuck: q̈_j = 0 on them, and τ − f = RNEA(q, q̇, q̈) holds
    joint by joint, with f = b q̇ + f_C s on the slipping joints and f = λ on the stuck ones
    (Pinocchio's RNEA, an algorithm independent of the CRBA-based solve)."""
    import pinocchio as pin

    plant = panda_plant
    robot = plant.robot
    rng = np.random.default_rng(3)
    q = robot.neutral() + rng.uniform(-0.3, 0.3, robot.n)
    v = rng.uniform(-1.0, 1.0, robot.n)
    stuck = np.zeros(robot.n, dtype=bool)
    stuck[[1, 3, 4]] = True
    v[stuck] = 0.0
    sign = np.where(stuck, 0.0, np.sign(v))
    tau = rng.uniform(-5.0, 5.0, robot.n)
    a, lam = plant.accel(q, v, tau, sign, stuck)
    assert lam is not None
    np.testing.assert_array_equal(a[stuck], 0.0)
    f = robot.viscous * v + robot.coulomb * sign
    f[stuck] = lam
    rnea = pin.rnea(robot.model, robot.model.createData(), q, v, a)
    np.testing.assert_allclose(tau - f, rnea, rtol=0, atol=1e-9)


def _brute_force_minimiser(M: np.ndarray, r: np.ndarray, fc: np.ndarray) -> np.ndarray:
    """argmin_a ½ aᵀ M a − rᵀ a + Σ f_C |a_j| by enumeration: for every pattern s ∈ {0, ±1}^n
    the candidate a has a_j = 0 where s_j = 0 and solves the smooth problem (|a_j| → s_j a_j)
    elsewhere; the convex cost's minimiser is one of them, so the cheapest one is it."""
    n = r.size
    best, best_cost = np.zeros(n), math.inf
    for pattern in np.array(np.meshgrid(*[[0.0, 1.0, -1.0]] * n)).T.reshape(-1, n):
        free = pattern != 0
        a = np.zeros(n)
        if free.any():
            a[free] = np.linalg.solve(M[np.ix_(free, free)], (r - fc * pattern)[free])
        cost = 0.5 * a @ M @ a - r @ a + np.sum(fc * np.abs(a))
        if cost < best_cost:
            best, best_cost = a, cost
    return best


def test_mode_choice_is_the_maximum_dissipation_minimiser(panda_plant: PinocchioPlant) -> None:
    """At rest, the mode chosen (which joints stick, which slip which way) gives the q̈ that
    minimises ½ aᵀ M a − rᵀ a + Σ f_C |a_j| (r = τ − g), the strictly convex problem whose
    optimality conditions are Coulomb's law at q̇ = 0: checked against a brute-force search of
    all 3^7 sign patterns, for 20 random torques around g that stick some joints and not
    others."""
    plant = panda_plant
    robot = plant.robot
    rng = np.random.default_rng(11)
    n_stuck = []
    for _ in range(20):
        q = robot.neutral() + rng.uniform(-0.5, 0.5, robot.n)
        v = np.zeros(robot.n)
        g = robot.gravity_torque(q)
        tau = g + rng.uniform(-4.0, 4.0, robot.n)
        sign, stuck = plant.mode(q, v, tau)
        a = plant.accel(q, v, tau, sign, stuck)[0]
        expected = _brute_force_minimiser(robot.mass_matrix(q), tau - g, robot.coulomb)
        np.testing.assert_allclose(a, expected, rtol=0, atol=1e-9)
        n_stuck.append(0 if stuck is None else int(stuck.sum()))
    assert 0 < np.mean(n_stuck) < robot.n  # the draws really mix stuck and slipping joints


# ---- the event location's compiled trial steps ------------------------------------------------
def test_compiled_trial_steps_are_the_plants_own(panda_plant: PinocchioPlant) -> None:
    """Held-torque steps of 1e-3 s on the Panda with f_C = 2 N m from states where some
    velocities are small enough to reach zero inside the step and some joints are at rest
    (held, or released by the mode with q̇ = 0 and s = ±1): the plant's step with the trial
    steps of its event location taken by the sampled mode's compiled stages (HeldSlip) is its
    NumPy step (_rk4, _holds) to the last bit, with the same events located; the draws locate
    more than 40 events, so the bisections themselves are compared."""
    plant = panda_plant
    robot = plant.robot
    slip = HeldSlip(plant)
    rng = np.random.default_rng(5)
    events = 0
    for _ in range(40):
        q = robot.neutral() + rng.uniform(-0.5, 0.5, robot.n)
        v = rng.uniform(-0.02, 0.02, robot.n)
        v[rng.random(robot.n) < 0.3] = 0.0
        hold = HeldTorque(robot.gravity_torque(q) + rng.uniform(-4.0, 4.0, robot.n))
        x = np.concatenate((q, v))
        before = plant.events
        want = plant.advance(0.0, x.copy(), 1e-3, hold, hold.value)
        located = plant.events - before
        got = plant.advance(0.0, x.copy(), 1e-3, hold, hold.value, slip)
        np.testing.assert_array_equal(got, want)
        assert plant.events - before == 2 * located
        events += located
    assert events > 40, events


# ---- convergence ------------------------------------------------------------------------------------
@pytest.mark.parametrize("scheme", ["dahl_nielsen", "time_scaling"])
@pytest.mark.parametrize("rate", [None, 1000.0])
def test_halving_the_step_changes_final_errors_by_under_1_percent(
    paper_sim: SimFn, scheme: str, rate: float | None
) -> None:
    """The paper's arm ends the 1 s run stuck near the goal (friction holds it against the PD
    torque): dt = 1e-4 s and 5e-5 s give every joint's final error |q_goal − q(1 s)| within
    1 % (the former model's moved by up to 30 % between 1e-4 and 1e-5 s), and the arm is at
    rest (|q̇| ≤ 1e-6 rad/s: sampled, the slowly moving reference σ = c s can still nudge a
    joint past its friction now and then)."""
    coarse = paper_sim(scheme, dt=1e-4, rate=rate)
    fine = paper_sim(scheme, dt=5e-5, rate=rate)
    e_coarse = np.abs(coarse.goal - coarse.q[-1])
    e_fine = np.abs(fine.goal - fine.q[-1])
    assert np.all(np.abs(e_coarse / e_fine - 1.0) < 0.01), (e_coarse, e_fine)
    assert float(np.max(np.abs(fine.v[-1]))) <= 1e-6


def test_issue_run_converges_and_joint_1_does_not_creep() -> None:
    """The issue's `timescale run two_link_direct_drive --goal 0.785398,0.785398 --duration 3`:
    halving dt (1e-4 → 5e-5 s) changes joint 2's final error by < 1 % (the former model:
    12 %), and joint 1, whose remaining torque is inside its 7.5 N m of friction, does not move
    at all between t = 2 and 3 s (it crept 3.1e-4 rad between 2 and 4 s before)."""
    robot = load_robot("two_link_direct_drive", geometry=False)
    task = Task(robot, np.zeros(2), np.array([0.785398, 0.785398]), duration=3.0)
    finals = []
    for dt in (1e-4, 5e-5):
        r = run(dataclasses.replace(task, dt=dt)).results["time_scaling"]
        finals.append(np.abs(r.goal - r.q[-1]))
        late = r.t >= 2.0
        assert float(np.ptp(r.q[late, 0])) == 0.0
    assert np.all(np.abs(finals[0] / finals[1] - 1.0) < 0.01), finals


def test_make_plant_names_and_errors(paper_robot: Robot) -> None:
    """make_plant: "pinocchio" is the stick–slip plant; an unknown name is a SettingsError
    naming the plants there are; a Plant object is used as given."""
    from timescale.exceptions import SettingsError

    p = make_plant(paper_robot, "pinocchio")
    assert isinstance(p, PinocchioPlant) and p.friction == "stick_slip"
    assert make_plant(paper_robot, p) is p
    with pytest.raises(SettingsError, match="pinocchio, mujoco"):
        make_plant(paper_robot, "bullet")
    with pytest.raises(SettingsError, match="friction"):
        PinocchioPlant(paper_robot, friction="dahl")
