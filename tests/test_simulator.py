"""Tests of the simulator (timescale.sim.simulator) on the paper's example and on 6- and 7-joint
arms: the paper's Section 6.4 error bounds, saturation, c(t), step-size convergence, sampled
control, and physical invariants of the integrator (energy conservation without friction,
dissipation with it, the PD/gravity steady state).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import Any, ClassVar

import numpy as np
import pytest

from timescale.control import SCHEMES, Controller, Gains
from timescale.exceptions import SettingsError, SimulationError
from timescale.experiment import Report, Task, run
from timescale.model.nominal import Diagonal
from timescale.model.robot import Robot
from timescale.plan.bang_bang import BangBangPlan, plan_bang_bang
from timescale.plan.limits import Limits
from timescale.plan.path import LinePath
from timescale.sim.result import SimulationResult
from timescale.sim.simulator import simulate

#: Section 6.4: Dahl–Nielsen and time scaling keep |e_p1| ≈ 0.01 rad, |e_p2| ≈ 0.001 rad;
#: we allow 20 % over the paper's one-digit values.
PAPER_BOUND = np.array([0.012, 0.0012])

SimFn = Callable[..., SimulationResult]
CtrlFn = Callable[[str], Controller]
ArmFn = Callable[[str], Robot]
ArmReport = tuple[Robot, Report]


class ZeroTorque(Controller):
    """A controller that sends nothing: the arm falls freely under gravity (and friction)."""

    scheme: ClassVar[str] = "zero"

    def law(
        self, t: float, q: np.ndarray, v: np.ndarray, z: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        self.last_empty = False
        return np.zeros(q.size), z

    def reference(self, t: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        m = np.size(t)
        return np.zeros((m, self.path.n)), np.zeros((m, self.path.n))


class NaNTorque(ZeroTorque):
    """A broken controller: NaN torques after 10 ms."""

    scheme: ClassVar[str] = "nan"

    def law(
        self, t: float, q: np.ndarray, v: np.ndarray, z: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        return np.full(q.size, math.nan if t > 0.01 else 0.0), z


def _zero_ctrl(robot: Robot, cls: type[ZeroTorque] = ZeroTorque) -> ZeroTorque:
    path = LinePath.between(np.zeros(robot.n), np.zeros(robot.n))
    limits = Limits.torque_only(robot.torque_min, robot.torque_max)
    plan = plan_bang_bang(path, np.ones(robot.n), limits)
    return cls(
        plan,
        Gains(np.ones(robot.n), np.ones(robot.n)),
        Diagonal(np.ones(robot.n), path.a),
        limits,
    )


def _energy(robot: Robot, r: SimulationResult) -> tuple[np.ndarray, np.ndarray]:
    ke = np.array([robot.kinetic_energy(q, v) for q, v in zip(r.q, r.v, strict=True)])
    pe = np.array([robot.potential_energy(q) for q in r.q])
    return ke + pe, ke


# ---- the paper's example ---------------------------------------------------------------------------
@pytest.mark.parametrize("scheme", ["time_scaling", "dahl_nielsen"])
def test_paper_peak_errors_within_section_6_4_bounds(paper_sim: SimFn, scheme: str) -> None:
    """Section 6.4: with Dahl–Nielsen and time scaling, |e_p1| ≤ 0.012 rad and |e_p2| ≤ 0.0012 rad
    over the whole 1 s run, each against its own reference (q_d(σ), q_d(c s))."""
    r = paper_sim(scheme)
    peak = np.abs(r.error).max(axis=0)
    assert np.all(peak <= PAPER_BOUND), peak


def test_paper_plain_tracking_is_far_worse(paper_sim: SimFn) -> None:
    """Section 6.4: plain tracking (22) under saturation errs by ~0.2 rad on joint 1, an order of
    magnitude more than the time-scaled schemes (joint 2 is worse still; see the README)."""
    peak = np.abs(paper_sim("tracking").error).max(axis=0)
    assert 0.15 <= peak[0] <= 0.25
    assert np.all(peak >= 10 * PAPER_BOUND)


@pytest.mark.parametrize("scheme", list(SCHEMES))
def test_paper_applied_torque_never_exceeds_limits(paper_sim: SimFn, scheme: str) -> None:
    """Eq. (2): every logged applied torque lies inside ±45, ±4 N m."""
    r = paper_sim(scheme)
    assert np.all(r.tau <= np.array([45.0, 4.0])) and np.all(r.tau >= -np.array([45.0, 4.0]))


def test_paper_time_scaling_commands_only_admissible_torque(paper_sim: SimFn) -> None:
    """Both joints move, so wherever the c̈ interval is not empty the time-scaling command of
    eq. (28) is already inside the limits: the actuator clip does nothing there."""
    r = paper_sim("time_scaling")
    ok = ~r.empty
    assert ok.mean() > 0.99
    assert np.all(np.abs(r.tau_cmd[ok] - r.tau[ok]) <= 1e-9)


def test_paper_scale_dips_and_returns_to_one(paper_sim: SimFn) -> None:
    """Fig. 7: c(t) starts at 1, dips below 1 while the torques saturate, and is back within
    1e-3 of 1 at the end of the 1 s run (the internal loop (35) converges once unsaturated)."""
    c = paper_sim("time_scaling").scale
    assert c[0] == 1.0
    assert c.min() < 0.95
    assert abs(c[-1] - 1.0) <= 1e-3


@pytest.mark.parametrize("scheme", list(SCHEMES))
def test_halving_the_step_changes_peak_errors_by_under_2_percent(
    paper_sim: SimFn, scheme: str
) -> None:
    """Convergence of the RK4 integration: dt = 1e-4 s and dt = 5e-5 s give every joint's peak
    error within 2 % of each other."""
    coarse = np.abs(paper_sim(scheme, dt=1e-4).error).max(axis=0)
    fine = np.abs(paper_sim(scheme, dt=5e-5).error).max(axis=0)
    change = np.abs(fine / coarse - 1.0)
    assert np.all(change < 0.02), change


@pytest.mark.parametrize("scheme", list(SCHEMES))
def test_sampled_control_at_1khz(paper_sim: SimFn, scheme: str) -> None:
    """A 1 kHz zero-order-hold loop runs: 1001 samples 1 ms apart, finite, inside the limits;
    the time-scaled schemes stay within twice the continuous Section 6.4 bounds and c returns
    to 1."""
    r = paper_sim(scheme, dt=1e-4, rate=1000.0)
    assert r.rate == 1000.0
    assert r.t.size == 1001
    np.testing.assert_allclose(np.diff(r.t), 1e-3, rtol=1e-9)
    assert np.all(np.isfinite(r.q)) and np.all(np.isfinite(r.tau))
    assert np.all(np.abs(r.tau) <= np.array([45.0, 4.0]))
    if scheme != "tracking":
        assert np.all(np.abs(r.error).max(axis=0) <= 2 * PAPER_BOUND)
    if scheme == "time_scaling":
        assert abs(r.scale[-1] - 1.0) <= 1e-3


def test_sampled_mode_shrinks_step_to_whole_periods(
    paper_robot: Robot, paper_controller: CtrlFn
) -> None:
    """A 3 kHz loop with dt = 1e-4 s: the step shrinks so that a control period is a whole
    number of steps (4 steps of 1/12 ms); samples are exactly 1/3000 s apart."""
    r = simulate(paper_robot, paper_controller("time_scaling"), 0.05, dt=1e-4, rate=3000.0)
    period = 1 / 3000
    assert period / r.dt == pytest.approx(round(period / r.dt), abs=1e-9)
    assert r.dt <= 1e-4
    np.testing.assert_allclose(np.diff(r.t), period, rtol=1e-9)


# ---- physical invariants ------------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["two_link_direct_drive", "ur5"])
def test_free_fall_without_friction_conserves_energy(
    name: str, paper_robot: Robot, arm: ArmFn
) -> None:
    """Zero torque on a frictionless arm: kinetic + potential energy stays constant to 1e-6 of
    the peak kinetic energy over 1 s with dt = 1e-4 s (the integrator adds or loses nothing)."""
    robot = paper_robot if name == "two_link_direct_drive" else arm(name)
    free = dataclasses.replace(
        robot, viscous=0 * robot.viscous, coulomb=0 * robot.coulomb, model=robot.model.copy()
    )
    rng = np.random.default_rng(7)
    q0 = rng.uniform(-1.0, 1.0, robot.n)
    v0 = rng.uniform(-2.0, 2.0, robot.n)
    r = simulate(free, _zero_ctrl(free), 1.0, dt=1e-4, q0=q0, v0=v0)
    energy, ke = _energy(free, r)
    assert ke.max() > 1.0
    assert np.max(np.abs(energy - energy[0])) <= 1e-6 * ke.max()
    np.testing.assert_array_equal(r.tau, 0.0)


def test_free_fall_with_friction_dissipates_energy(paper_robot: Robot) -> None:
    """With the Appendix friction, dE/dt = −q̇ᵀ (b q̇ + f_C sgn q̇) ≤ 0: the energy never rises and
    the arm loses most of its initial kinetic energy."""
    r = simulate(
        paper_robot,
        _zero_ctrl(paper_robot),
        1.0,
        dt=1e-4,
        q0=np.array([1.0, -0.5]),
        v0=np.array([2.0, 3.0]),
    )
    energy, ke = _energy(paper_robot, r)
    assert np.max(np.diff(energy)) <= 1e-9 * ke.max()
    assert energy[0] - energy[-1] > 0.5 * ke[0]


def test_zero_length_motion_holds_the_start(paper_robot: Robot) -> None:
    """start == goal at q = 0 (hanging, no gravity torque): every scheme keeps the arm there
    at rest exactly, with zero torque, and c ≡ 1."""
    for scheme, cls in SCHEMES.items():
        path = LinePath.between(np.zeros(2), np.zeros(2))
        limits = Limits.torque_only(paper_robot.torque_min, paper_robot.torque_max)
        plan = plan_bang_bang(path, np.array([2.0, 0.1]), limits)
        ctrl = cls(
            plan,
            Gains.paper(2),
            Diagonal(np.array([2.0, 0.1]), path.a),
            limits,
        )
        r = simulate(paper_robot, ctrl, 0.1, dt=2e-4)
        np.testing.assert_array_equal(r.q, 0.0, err_msg=scheme)
        np.testing.assert_array_equal(r.tau, 0.0, err_msg=scheme)
        if scheme == "time_scaling":
            np.testing.assert_array_equal(r.scale, 1.0)


# ---- settings and failures -----------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"duration": 1.0, "dt": 0.0}, "dt"),
        ({"duration": 1.0, "dt": -1e-4}, "dt"),
        ({"duration": 0.0, "dt": 1e-4}, "duration"),
        ({"duration": 1e-5, "dt": 1e-4}, "dt"),
        ({"duration": 1.0, "dt": 1e-4, "rate": 0.0}, "rate"),
        ({"duration": 1.0, "dt": 1e-4, "rate": -100.0}, "rate"),
        ({"duration": math.inf, "dt": 1e-4}, "duration"),
        ({"duration": 1.0, "dt": 1e-4, "q0": np.zeros(3)}, "q0"),
        ({"duration": 1.0, "dt": 1e-4, "q0": np.array([0.0, math.nan])}, "q0"),
        ({"duration": 1.0, "dt": 1e-4, "v0": np.zeros((2, 1))}, "v0"),
        ({"duration": 1.0, "dt": 1e-4, "v0": np.array([math.inf, 0.0])}, "v0"),
    ],
)
def test_bad_settings_raise_settings_error(
    paper_robot: Robot, paper_controller: CtrlFn, kwargs: dict[str, Any], name: str
) -> None:
    """Non-positive or non-finite step, duration or rate, a step longer than the run, or an
    initial state that is not one finite value per joint: SettingsError naming it, before the
    controller is touched (its state is as it was)."""
    ctrl = paper_controller("tracking")
    ctrl.velocity_rate = -1.0  # a mark: the set-up of a run would overwrite it
    with pytest.raises(SettingsError, match=name):
        simulate(paper_robot, ctrl, **kwargs)
    assert ctrl.velocity_rate == -1.0


def test_non_finite_state_raises_simulation_error(paper_robot: Robot) -> None:
    """A controller that sends NaN after 10 ms makes the state non-finite: SimulationError names
    the scheme and the first sample time at which it was seen, within two steps of 10 ms."""
    with pytest.raises(SimulationError, match="nan") as info:
        simulate(paper_robot, _zero_ctrl(paper_robot, NaNTorque), 0.1, dt=1e-3)
    assert 0.01 - 1e-12 <= info.value.time <= 0.012 + 1e-12


def test_measurement_noise_is_seeded(paper_robot: Robot, paper_controller: CtrlFn) -> None:
    """The same seed gives the same noisy run; another seed a different one; no noise none."""
    kw: dict[str, Any] = {"duration": 0.05, "dt": 2e-4, "measurement_noise": (1e-4, 1e-3)}
    a = simulate(paper_robot, paper_controller("time_scaling"), seed=1, **kw)
    b = simulate(paper_robot, paper_controller("time_scaling"), seed=1, **kw)
    c = simulate(paper_robot, paper_controller("time_scaling"), seed=2, **kw)
    np.testing.assert_array_equal(a.q, b.q)
    assert np.max(np.abs(a.q - c.q)) > 0


def test_progress_is_reported_up_to_one(paper_robot: Robot, paper_controller: CtrlFn) -> None:
    """progress() gets increasing fractions in [0, 1], ending at 1."""
    seen: list[float] = []
    simulate(paper_robot, paper_controller("tracking"), 0.05, dt=1e-4, progress=seen.append)
    assert seen[-1] == 1.0 and seen == sorted(seen) and 0.0 <= seen[0]


@pytest.mark.parametrize("rate", [None, 1000.0])
def test_stop_cuts_the_run_at_the_first_sample_it_accepts(
    paper_robot: Robot, paper_controller: CtrlFn, rate: float | None
) -> None:
    """stop(t, q, q̇) ends the run at the first logged sample where it is True: the result is
    the full run's series up to that sample, bit for bit, and stop saw the true state."""
    kw: dict[str, Any] = {"duration": 0.2, "dt": 1e-4, "rate": rate}
    full = simulate(paper_robot, paper_controller("time_scaling"), **kw)
    seen: list[tuple[float, np.ndarray]] = []

    def stop(t: float, q: np.ndarray, v: np.ndarray) -> bool:
        seen.append((t, q))
        return bool(abs(q[0] - full.start[0]) > 0.1)  # joint 1 a tenth of a radian on

    cut = simulate(paper_robot, paper_controller("time_scaling"), stop=stop, **kw)
    k = int(np.flatnonzero(np.abs(full.q[:, 0] - full.start[0]) > 0.1)[0])
    assert 0 < k < full.t.size - 1 and cut.t.size == k + 1 and len(seen) == k + 1
    for name in ("t", "q", "v", "tau", "tau_cmd", "q_ref", "scale", "path_parameter"):
        np.testing.assert_array_equal(getattr(cut, name), getattr(full, name)[: k + 1], name)
    np.testing.assert_array_equal(seen[-1][1], full.q[k])


# ---- generality: 6- and 7-joint arms --------------------------------------------------------------------
#: start and goal [rad] per arm; each goal has joints moving both ways and one joint that stays
ARM_TASKS = {
    "ur5": (
        np.array([0.0, -1.2, 1.0, -1.0, -1.5, 0.0]),
        np.array([0.8, -1.7, 1.0, -0.4, -1.1, -0.3]),
    ),
    "panda": (
        np.array([0.0, -0.5, 0.0, -2.0, 0.0, 1.5, 0.8]),
        np.array([0.6, -0.9, 0.0, -1.5, 0.3, 1.2, 1.0]),
    ),
}


def steady_state_band(robot: Robot, goal: np.ndarray, kp: np.ndarray) -> np.ndarray:
    """The final-error band [rad] for the diagonal nominal model, which has no gravity term.

    At rest at q near the goal the PD torque k_p e must balance gravity, up to Coulomb
    friction (which can hold any residual below f_C): |k_pi e_i − g_i(q)| ≤ f_Ci, so
    |e_i| ≤ (|g_i(q_goal)| + f_Ci)/k_pi. The factor 1.2 covers g(q) ≠ g(q_goal) and what is
    left of the transient; 1e-3 rad is the goal tolerance."""
    return (np.abs(robot.gravity_torque(goal)) + robot.coulomb) / kp * 1.2 + 1e-3


@pytest.fixture(scope="module", params=list(ARM_TASKS))
def arm_report(request: pytest.FixtureRequest, arm: ArmFn) -> ArmReport:
    robot = arm(request.param)
    start, goal = ARM_TASKS[request.param]
    return robot, run(Task(robot, start, goal, schemes=tuple(SCHEMES), dt=2e-4))


def test_arm_tasks_have_negative_and_still_joints(arm_report: ArmReport) -> None:
    """The generality tasks really include a_i < 0 and a_i = 0."""
    _, report = arm_report
    a = report.plan.path.a
    assert np.any(a < 0) and np.any(a == 0) and np.any(a > 0)


@pytest.mark.parametrize("scheme", list(SCHEMES))
def test_every_scheme_runs_on_arm_without_nan_inside_limits(
    arm_report: ArmReport, scheme: str
) -> None:
    """On UR5 (6 joints) and Panda (7 arm joints): every scheme runs, nothing is NaN, and the
    applied torques are inside the URDF effort limits."""
    robot, report = arm_report
    r = report.results[scheme]
    for arr in (r.q, r.v, r.tau, r.tau_cmd, r.q_ref):
        assert np.all(np.isfinite(arr))
    assert np.all(r.tau <= robot.torque_max) and np.all(r.tau >= robot.torque_min)


@pytest.mark.parametrize("scheme", ["time_scaling", "dahl_nielsen"])
def test_time_scaled_schemes_reach_the_steady_state_band(
    arm_report: ArmReport, scheme: str
) -> None:
    """The time-scaled schemes end within the physical PD/gravity band of
    :func:`steady_state_band` of the goal on every joint (with m̂ and gains chosen by the
    library), and time scaling's c is back to 1."""
    robot, report = arm_report
    r = report.results[scheme]
    start, goal = ARM_TASKS[robot.name]
    band = steady_state_band(robot, goal, report.gains.kp)
    final = np.abs(goal - r.q[-1])
    assert np.all(final <= band), (final, band)
    assert np.max(np.abs(r.v[-1])) < 0.05
    if scheme == "time_scaling":
        assert abs(r.scale[-1] - 1.0) <= 1e-3
        assert not report.summary["schemes"][scheme]["torque_violation"]


def test_tracking_reaches_the_band_too(arm_report: ArmReport) -> None:
    """After the transient, plain tracking also settles in the same steady-state band."""
    robot, report = arm_report
    start, goal = ARM_TASKS[robot.name]
    band = steady_state_band(robot, goal, report.gains.kp)
    assert np.all(np.abs(goal - report.results["tracking"].q[-1]) <= band)


def test_plan_uses_the_arm_limits(arm_report: ArmReport) -> None:
    """The nominal torques m̂ a s̈ of the arm's plan stay inside every limit (eq. 15), and the
    accelerating phase is on a constraint: a torque limit, or (with the default derived limits)
    the plan's acceleration limit |a_i| s̈_max = a_max,i of some joint. For the defaults' plan
    that follows the line (LinePlan) the torques are m̂ a s̈ + b a ṡ + ĝ + f_C at every node
    and the true arm's own (RNEA plus friction), both inside, one of them on the limit."""
    robot, report = arm_report
    plan = report.plan
    if not isinstance(plan, BangBangPlan):  # the defaults' plan that follows the line
        from conftest import arm_line_torque

        from timescale.plan.line_plan import LinePlan

        assert isinstance(plan, LinePlan)
        every = plan.nominal_torque()  # m̂ a s̈ + b a ṡ + ĝ + f_C at every node
        own = arm_line_torque(robot, plan)  # the true arm's, by RNEA: the plan's other rows
        # to 1e-3 of the range: a segment's s̈ is the chord of the curve whose bound moves along it
        span = robot.torque_max - robot.torque_min
        gap = np.full(robot.n, np.inf)
        for torque in (every, own):
            assert np.all(torque <= robot.torque_max + 1e-3 * span)
            assert np.all(torque >= robot.torque_min - 1e-3 * span)
            first = torque[0]  # at rest: the first segment accelerates on a torque or accel limit
            to_limit = np.minimum(
                np.abs(first - robot.torque_max), np.abs(first - robot.torque_min)
            )
            gap = np.minimum(gap, to_limit / span)
        accel = np.abs(plan.path.a) * abs(plan.sdd_segment[0])
        accel_gap = np.abs(accel - plan.limits.accel_max) / plan.limits.accel_max
        assert min(gap.min(), accel_gap.min()) < 1e-3, (gap, accel_gap)
        return
    tau = plan.nominal_torque(np.array([0.5 * plan.t_switch]))[0]
    assert np.all(tau <= robot.torque_max + 1e-9) and np.all(tau >= robot.torque_min - 1e-9)
    gap = np.minimum(np.abs(tau - robot.torque_max), np.abs(tau - robot.torque_min))
    assert plan.limits is not None
    accel = np.abs(plan.path.a) * plan.sdd_max
    assert np.all(accel <= plan.limits.accel_max * (1 + 1e-12))
    accel_gap = np.abs(accel - plan.limits.accel_max) / plan.limits.accel_max
    assert min(gap.min(), accel_gap.min()) < 1e-9, (gap, accel_gap)


# ---- the controller given is left as it was -----------------------------------------------------
@pytest.mark.parametrize("rate", [None, 1000.0], ids=["continuous", "sampled"])
@pytest.mark.parametrize("scheme", sorted(SCHEMES))
def test_simulate_leaves_the_controller_it_is_given_as_it_was(
    paper_robot: Robot, scheme: str, rate: float | None
) -> None:
    """simulate drives a copy of the controller: every attribute of the one given (its state and
    clock, last command, period, velocity-bound rate, counters, its kernel's arrays) is the same
    after a run as before, even with a state of its own from ticks before the run; and the run
    starts from z(t_0) regardless: the same series, bit for bit, as a fresh controller's."""
    from conftest import assert_same_snapshot, controller_snapshot, make_paper_controller

    ctrl = make_paper_controller(scheme)
    q0 = ctrl.path.start
    for k in range(3):  # a state and a clock of its own
        ctrl.torque(1e-3 * k, q0 + 1e-3 * k, np.full(2, 0.1))
    before = controller_snapshot(ctrl)
    ran = simulate(paper_robot, ctrl, 0.05, dt=2e-4, rate=rate)
    assert_same_snapshot(before, controller_snapshot(ctrl), f"{scheme}: ")
    fresh = simulate(paper_robot, make_paper_controller(scheme), 0.05, dt=2e-4, rate=rate)
    for name in ("q", "v", "tau", "tau_cmd", "path_parameter"):
        np.testing.assert_array_equal(getattr(ran, name), getattr(fresh, name), err_msg=name)


def test_a_step_across_a_path_break_is_as_accurate_as_ten_smaller_ones() -> None:
    """A continuous RK4 step during which σ crosses a path break (the UR5's blended path, where
    its first segment meets the arc: q_d″ jumps, and so do the laws' ż and the arm's q̈) is
    split there (sim.common.PathBreaks): the state (q, q̇, z) after one step of h = 1e-4 s
    equals ten such steps of h/10 to 1e-7 (measured ≤ 2e-8), for time scaling and
    Dahl–Nielsen, the break 0.3 and 0.7 of the way through the step. The plain RK4 step is
    first-order accurate there: ≥ 1e-4 off (measured 7.6e-4 to 1.9e-3 in q̇ or σ̇)."""
    from timescale.experiment import make_controller
    from timescale.experiment.preparation import setup
    from timescale.model.catalogue import load_robot
    from timescale.plan.line_plan import plan_path
    from timescale.sim.common import LawFlow, Noise, PathBreaks, ready, schedule
    from timescale.sim.plant import PinocchioPlant

    ur5 = load_robot("ur5")
    start = np.array([0.0, -1.2, 1.0, -1.0, -1.5, 0.0])
    via = np.array([0.4, -1.0, 0.6, -0.8, -1.2, 0.2])
    goal = np.array([0.8, -1.7, 1.0, -0.4, -1.1, -0.3])
    task = Task(ur5, start, goal, via=[via], schemes=("dahl_nielsen", "time_scaling"))
    prepared = setup(task)
    # a plan on the nominal rows m̂ q′, m̂ q″, whose s̈ is constant across this break: the
    # defaults' plan along a path (the URDF's rows) changes s̈ at its nodes, each a kink of
    # time scaling's profile bound inside the step, which no split at the break removes
    # (1.1e-6 here)
    nominal = plan_path(
        prepared.plan.path, prepared.m_hat, prepared.plan.limits,
        gravity=lambda Q: np.array([ur5.gravity_torque(x) for x in Q]),
        coulomb=ur5.coulomb, viscous=ur5.viscous,
    )  # fmt: skip
    h = 1e-4
    for name in ("time_scaling", "dahl_nielsen"):
        ctrl = make_controller(
            name, nominal, prepared.gains, prepared.m_hat, ur5, task.model,
            arrival=task.arrival, limits=prepared.plan.limits,
            arm=prepared.controllers[name].arm_bound,
        )  # fmt: skip
        plan, path = ctrl.plan, ctrl.path
        grid = schedule(plan.duration, h, None)
        ready(ctrl, grid)
        breaks = PathBreaks(ctrl, grid, ur5.n)
        assert breaks.on
        plant = PinocchioPlant(ur5)
        flow = LawFlow(ctrl, Noise((0.0, 0.0), 0, ur5.n), ur5.n)
        b = float(path.jumps[0])
        times = np.linspace(0.0, plan.duration, 200001)
        t_cross = float(np.interp(b, plan.at_time(times)[0], times))
        for frac in (0.3, 0.7):
            t0 = t_cross - frac * h
            s, sd = (float(v[0]) for v in plan.at_time(np.array([t0]))[:2])
            z = np.array([1.0, 0.0]) if name == "time_scaling" else np.array([s, sd])
            x0 = np.concatenate([path(s), path(s, 1) * sd, z])  # on the plan, before b
            split = breaks.advance(plant, flow, t0, x0, h, None)
            assert breaks.exact_sigma(t0, x0) < b < breaks.exact_sigma(t0 + h, split)
            fine = x0
            for j in range(10):
                fine = breaks.advance(plant, flow, t0 + j * h / 10, fine, h / 10, None)
            plain = plant.advance(t0, x0, h, flow)
            assert np.max(np.abs(split - fine)) <= 1e-7, (name, frac)
            assert np.max(np.abs(plain - fine)) >= 1e-4, (name, frac)
