"""Property tests (hypothesis) on random serial arms: 2–7 revolute joints with axes cycling
z, y, x, random link lengths, masses, inertias, viscous and Coulomb friction, and torque limits
that satisfy the paper's assumption (3) everywhere (:mod:`timescale.model.chain`), with random start
and goal configurations.

- the nominal plan (Section 3): boundary conditions (6), s(t_s), ṡ(t_s) continuous, its
  duration equal to the phase-plane optimum of the nominal model computed independently
  (:func:`timescale.plan.optimum.time_optimal_line` with ``model="nominal"``), and its nominal
  torques (15) inside the limits with the binding joint exactly on its limit;
- the time-scaling scheme (eqs. 28–35) on the true arm: the applied torque never leaves the
  limits (2), the commanded torque leaves them only at samples where the c̈ interval was empty
  (counted: ``pytest --hypothesis-show-statistics`` lists them as events), nothing is NaN;
- the time-scaling reference never exceeds a joint velocity limit (random limits that bind,
  continuous and sampled, with or without the online arrival law);
- c(t) > 0 and arrival in the goal band with the ``diagonal+gravity`` model, within t_f + 8 s
  (the goal band: the PD loop's static-friction dead band + 1e-3 rad). It took two fixes in
  the library and one in these tests to hold: the empty-interval midpoint rule drove c(t)
  through zero on about half of the arms (now c̈ = u,
  :func:`timescale.control.kernels.saturate_in`); a step of 5e-4 s that RK4 could not
  integrate on arms with light distal links (the library now refuses such a step, and the step
  here is the largest safe one); and gains chosen on the effective inertia 1/max (M⁻¹)_ii,
  which on a vertical first joint is tiny (k_p = 0.39 N m/rad on a two-link arm): those arms
  whirled for seconds. The gains here are the library's defaults, k_p = m̂ ω², m̂ = max M_ii.

Settling can take seconds: where a weak vertical first joint is spun up by the others (angular
momentum), every scheme overshoots by radians and the saturated PD loop rings, and c(t) rises
above 1 so that the reference runs past the goal (c up to 2.2, REGRESSIONS["first_joint_spun_up"]);
the slowest arm seen arrived 5.2 s after t_f (plain tracking 4.1 s). Runs stop early once the
arm has stayed in the band for 0.5 s (the simulator's ``stop``).

Examples are cheap (dt ≤ 5e-4 s, plan + 0.5 s simulated, t_f + 8 s for arrival); the examples are derandomised so CI
runs the same ones every time (set ``TIMESCALE_EXPLORE=1`` for fresh random examples).
"""

from __future__ import annotations

import dataclasses
import hashlib
import os
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import event as _hypothesis_event
from hypothesis import note as _hypothesis_note
from hypothesis import strategies as st
from hypothesis.control import currently_in_test_context

from timescale.control import Gains
from timescale.experiment import Report, Task, loop_rate, make_controller, prepare, run
from timescale.model.chain import ChainParameters, chain_from_values, chain_urdf
from timescale.model.robot import Robot
from timescale.sim.simulator import simulate

EXPLORE = bool(os.environ.get("TIMESCALE_EXPLORE"))
N_PLAN = 150  #: examples of the plan properties (no simulation)
N_SIM = 16  #: examples of the simulated time-scaling invariants (the N_GOAL runs check them too)
N_GOAL = 24  #: examples of the c > 0 / goal-band property (long runs: t_f + SETTLE)
SETTLE = 8.0  #: simulated time after t_f for the goal band [s]
DT = 5e-4
TOL = 1e-9


def event(value: str) -> None:
    """hypothesis.event inside a property test; a no-op in the plain regression tests."""
    if currently_in_test_context():
        _hypothesis_event(value)


def note(value: str) -> None:
    """hypothesis.note inside a property test; printed in the plain regression tests."""
    if currently_in_test_context():
        _hypothesis_note(value)
    else:
        print(value)


def _settings(n: int, shrink: bool = True) -> settings:
    phases = tuple(Phase) if shrink else (Phase.explicit, Phase.reuse, Phase.generate)
    return settings(
        max_examples=n,
        phases=phases,
        deadline=None,
        derandomize=not EXPLORE,
        database=None,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
    )


@dataclass(frozen=True)
class Arm:
    """One random arm and task: chain parameters and start/goal [rad], shape (n,)."""

    params: ChainParameters
    start: tuple[float, ...]
    goal: tuple[float, ...]

    def __repr__(self) -> str:  # what hypothesis prints for a failing example
        p = self.params
        return (
            f"Arm(n={p.n}, lengths={np.round(p.lengths, 4).tolist()}, "
            f"masses={np.round(p.masses, 4).tolist()}, effort={np.round(p.effort, 4).tolist()}, "
            f"start={np.round(self.start, 4).tolist()}, goal={np.round(self.goal, 4).tolist()})"
        )


def _floats(lo: float, hi: float) -> st.SearchStrategy[float]:
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False)


@st.composite
def arms(draw: st.DrawFn, n_min: int = 2, n_max: int = 7) -> Arm:
    """A random arm (the ranges of :func:`timescale.model.chain.chain_parameters`) and a task."""
    n = draw(st.integers(n_min, n_max))

    def vec(lo: float, hi: float) -> list[float]:
        return draw(st.lists(_floats(lo, hi), min_size=n, max_size=n))

    params = chain_from_values(
        lengths=vec(0.15, 0.45),
        masses=sorted(vec(0.5, 4.0), reverse=True),
        radius=vec(0.04, 0.12),
        com=vec(0.3, 0.7),
        viscous=vec(0.0, 10.0),
        coulomb=vec(0.0, 1.0),
        margin=vec(1.5, 3.0),
        acceleration=vec(5.0, 30.0),
    )
    start = vec(-1.5, 1.5)
    # each joint moves by 0 or by 1e-3..1.5 rad: a joint whose a_i is tiny but not zero makes
    # the c̈ bounds astronomically wide (see REGRESSIONS["joint_barely_moving"])
    step = st.one_of(st.just(0.0), _floats(1e-3, 1.5), _floats(-1.5, -1e-3))
    delta = draw(st.lists(step, min_size=n, max_size=n))
    return Arm(params, tuple(start), tuple(a + d for a, d in zip(start, delta, strict=True)))


def _robot(arm: Arm) -> Robot:
    return _robot_of(chain_urdf(arm.params, f"prop_chain_{arm.params.n}"), arm.params.n)


#: the URDFs of this module's arms live (and die) with the test session
_URDF_DIR = tempfile.TemporaryDirectory(prefix="timescale-properties-")


@lru_cache(maxsize=64)
def _robot_of(text: str, n: int) -> Robot:
    from timescale.model.catalogue import load_robot

    digest = hashlib.sha1(text.encode()).hexdigest()[:16]
    path = Path(_URDF_DIR.name) / digest / f"prop_chain_{n}.urdf"
    path.parent.mkdir(exist_ok=True)
    path.write_text(text, encoding="utf-8")
    return load_robot(path, geometry=False)


def _task(arm: Arm, **kw: object) -> Task:
    """The paper's configuration on the random arm (the properties below are the paper's plan
    and laws; the defaults of run are measured on the arm matrix, tests/test_matrix.py)."""
    return Task.paper_defaults(_robot(arm), np.array(arm.start), np.array(arm.goal), **kw)


# ---- the plan ---------------------------------------------------------------------------------
@_settings(N_PLAN)
@given(arm=arms())
def test_plan_meets_boundary_conditions_and_sits_on_the_torque_limits(arm: Arm) -> None:
    """Eq. (6): s(0) = s0, ṡ(0) = 0, s(t_f) = s_f, ṡ(t_f) = 0 (and rest after t_f); s and ṡ are
    continuous at t_s; t_f equals the nominal model's phase-plane optimum (an independent
    algorithm; both under the URDF's 10 rad/s velocity limits, which add a coast where they
    bind); eq. (15): τ_i = m̂_i a_i s̈ stays in [τ_i^min, τ_i^max] and the binding joint
    is exactly on its limit while accelerating and while braking."""
    robot = _robot(arm)
    plan, m_hat, _ = prepare(_task(arm))
    path = plan.path
    s, sd, _ = plan.at_time(np.array([0.0, plan.duration, plan.duration + 1.0]))
    assert s[0] == pytest.approx(path.s0, abs=1e-12) and sd[0] == 0.0
    assert s[1] == pytest.approx(path.sf, rel=1e-12) and abs(sd[1]) < 1e-9 * max(1, plan.sd_switch)
    assert s[2] == pytest.approx(path.sf, rel=1e-14) and sd[2] == 0.0
    eps = 1e-9 * plan.duration
    left, right = plan.at_time(np.array([plan.t_switch - eps, plan.t_switch + eps]))[:2]
    assert left[1] - left[0] == pytest.approx(0.0, abs=1e-6)
    assert right[1] - right[0] == pytest.approx(0.0, abs=1e-6 * max(1.0, plan.sd_switch))
    assert np.allclose(path(path.sf), arm.goal, atol=1e-12)

    from timescale.plan.optimum import time_optimal_line

    nominal = time_optimal_line(robot, arm.start, arm.goal, model="nominal", m_hat=m_hat)
    assert plan.duration == pytest.approx(nominal.duration, rel=1e-6)

    k = m_hat * path.a
    if path.length == 0:  # nothing moves: the plan is to stay, no torque sits on a limit
        assert plan.duration == 0.0
        return
    # the acceleration and braking phases (the URDF's 10 rad/s may add a coast between them,
    # where s̈ = 0 and no torque is on a limit)
    for t in (0.5 * plan.t_switch, 0.5 * (plan.t_brake + plan.duration)):
        tau = plan.nominal_torque(t)
        assert np.all(tau <= robot.torque_max * (1 + TOL)) and np.all(
            tau >= robot.torque_min * (1 + TOL)
        )
        moving = k != 0
        limit = np.where(tau > 0, robot.torque_max, robot.torque_min)
        use = np.where(moving, tau / limit, 0.0)
        assert float(np.max(use)) == pytest.approx(1.0, rel=1e-12)


# ---- the simulated time-scaling scheme ------------------------------------------------------------
def _simulate(arm: Arm, extra: float = 0.5, settle: bool = False) -> Report:
    """The time-scaling run of one random arm with the library's default gains, t_f + ``extra``
    [s] simulated with the largest step RK4 can integrate (at most 5e-4 s); with ``settle``
    the run ends early, once the arm has stayed in the goal band (:func:`_goal_band`) for
    DWELL seconds.

    Light distal links make M⁻¹ large, and with k_p = m̂ ω² (m̂ = max M_ii) the PD loop's
    fastest mode ρ reaches 1e5 1/s on some arms; dt = min(5e-4, 2/ρ) keeps ρ dt below RK4's
    limit 2.785 (the library refuses a larger step: experiment.check_step).
    """
    robot = _robot(arm)
    plan, m_hat, gains = prepare(_task(arm))
    dt = min(DT, 2.0 / loop_rate(robot, plan.path, gains))
    task = _task(
        arm,
        schemes=("time_scaling",),
        model="diagonal+gravity",
        dt=dt,
        duration=plan.duration + extra,
    )
    if not settle:
        return run(task)
    ctrl = make_controller("time_scaling", plan, gains, m_hat, robot, task.model)
    stop = _settled(plan.path.goal, _goal_band(robot, gains))
    result = simulate(robot, ctrl, plan.duration + extra, dt=dt, stop=stop)
    return Report(task, plan, m_hat, gains, {"time_scaling": result}, nominal_plan=plan)


#: how long the arm stays in the goal band before a settling run ends [s]
DWELL = 0.5


def _settled(goal: np.ndarray, band: float) -> Callable[[float, np.ndarray, np.ndarray], bool]:
    """A simulator ``stop``: True once max_i |q_i − goal_i| ≤ band has held for DWELL s."""
    entered: list[float] = []

    def stop(t: float, q: np.ndarray, v: np.ndarray) -> bool:
        if float(np.max(np.abs(q - goal))) > band:
            entered.clear()
            return False
        if not entered:
            entered.append(t)
        return t - entered[0] >= DWELL

    return stop


@_settings(N_SIM)
@given(arm=arms())
def test_time_scaling_respects_the_limits_and_stays_finite(arm: Arm) -> None:
    """Eq. (2) on the applied torque at every sample; a commanded torque outside the limits of a
    moving joint only where the c̈ interval of eqs. (31)–(32) was empty (with the URDF's joint
    velocity limits folded in: where the velocity bound on the reference overrides the torque
    interval, that counts as empty); q, q̇, τ and c(t)
    finite. A joint that does not move along the path (A_i = m̂_i a_i s = 0, or below 1e-12
    max_j |A_j| as the controller rounds it) bounds no c̈ (NOTES.md): its torque is feedback
    only and may be clipped with the interval non-empty.

    On N_SIM = 16 arms (t_f + 0.5 s each; 40 before, most of their time the plant's own
    steps where a joint is stuck): the same invariants are asserted on N_GOAL = 24 other
    arms over their whole run, the motion and up to 8 s of arrival
    (:func:`test_time_scaling_scale_stays_positive_and_reaches_the_goal`), and on the four
    regressions, so the property is checked on 44 arms with every assertion it had."""
    _check_invariants(arm, _simulate(arm))


def _check_invariants(arm: Arm, report: Report) -> None:
    robot = _robot(arm)
    r = report.results["time_scaling"]
    k = np.abs(report.nominal_inertia * report.plan.path.a)  # |A_i| / s of the diagonal model
    moving = k > 1e-12 * float(np.max(k, initial=0.0))
    for name in ("q", "v", "tau", "tau_cmd", "scale"):
        assert np.all(np.isfinite(getattr(r, name))), name
    assert np.all(r.tau <= robot.torque_max + TOL) and np.all(r.tau >= robot.torque_min - TOL)
    beyond = (r.tau_cmd > robot.torque_max + TOL) | (r.tau_cmd < robot.torque_min - TOL)
    outside = np.any(beyond[:, moving], axis=1)
    if np.any(beyond[:, ~moving]):
        event("a joint with a_i = 0 clipped")
    assert not np.any(outside & ~r.empty), (
        "commanded torque beyond a limit with a non-empty interval"
    )
    share = float(np.mean(r.empty))
    event(f"empty c̈ interval: {'none' if share == 0 else '<10%' if share < 0.1 else '>=10%'}")
    note(f"empty at {int(np.sum(r.empty))} of {r.empty.size} samples; c_min = {r.scale.min():.4g}")


def _goal_band(robot: Robot, gains: Gains) -> float:
    """The band PD + exact gravity can reach under Coulomb friction: |k_pi e_i| ≤ f_Ci at rest,
    so max_i f_Ci / k_pi, doubled, plus the default goal tolerance 1e-3 rad."""
    return 1e-3 + 2.0 * float(np.max(robot.coulomb / gains.kp))


#: c is a speed factor: above this the reference would run ten times faster than planned
C_MAX = 10.0


def _check_scale_and_goal(arm: Arm, invariants: bool = False) -> None:
    robot = _robot(arm)
    plan = prepare(_task(arm))[0]
    report = _simulate(arm, extra=SETTLE, settle=True)
    if invariants:
        _check_invariants(arm, report)
    r = report.results["time_scaling"]
    assert float(np.min(r.scale)) > 0.0, f"c(t) reached {np.min(r.scale):.4g}"
    assert float(np.max(r.scale)) <= C_MAX, f"c(t) reached {np.max(r.scale):.4g}"
    band = _goal_band(robot, report.gains)
    arrived = r.time_to_goal(band)
    assert arrived is not None, f"not within {band:.3g} rad of the goal by t_f + {SETTLE} s"
    late = arrived - plan.duration
    event(f"in the goal band {'< 1' if late < 1 else '1-3' if late < 3 else '>= 3'} s after t_f")
    note(f"in the goal band {late:.3g} s after t_f = {plan.duration:.3g} s")


@_settings(N_GOAL)
@given(arm=arms())
def test_time_scaling_scale_stays_positive_and_reaches_the_goal(arm: Arm) -> None:
    """With the diagonal+gravity model: 0 < c(t) ≤ 10 throughout and the arm inside the goal
    band (static-friction dead band + 1e-3 rad) within t_f + 8 s; and the invariants of
    :func:`test_time_scaling_respects_the_limits_and_stays_finite` over the whole run, through
    the arrival (so that property is checked on N_SIM + N_GOAL arms; it had 80 short runs of
    its own, a third of the suite's time, before)."""
    _check_scale_and_goal(arm, invariants=True)


# ---- the velocity limits -----------------------------------------------------------------------
N_VELOCITY = 30  #: examples of the reference-velocity property


@dataclass(frozen=True)
class VelocityCase:
    """A random arm and task, velocity limits as fractions of each joint's unlimited plan
    peak |a_i| ṡ_s (below 1: the limit binds), and how the time-scaling scheme runs."""

    arm: Arm
    fractions: tuple[float, ...]
    rate: float | None
    online: bool


@st.composite
def velocity_cases(draw: st.DrawFn) -> VelocityCase:
    arm = draw(arms())
    n = arm.params.n
    fractions = tuple(draw(st.lists(_floats(0.3, 1.3), min_size=n, max_size=n)))
    return VelocityCase(
        arm, fractions, draw(st.sampled_from([None, 1000.0, 250.0])), draw(st.booleans())
    )


@_settings(N_VELOCITY)
@given(case=velocity_cases())
def test_time_scaling_reference_never_exceeds_a_velocity_limit(case: VelocityCase) -> None:
    """On random arms with random joint velocity limits (30–130 % of each joint's peak speed in
    the torque-only plan, so that they bind on most arms), continuous or sampled (1 kHz, 250 Hz),
    with the paper's internal feedback or the online arrival law (c free to exceed 1): the
    reference q̇_d = a (ċ s + c ṡ) never exceeds a velocity limit, max_i |q̇_d,i| / v_i ≤
    1 + 1e-9 at every sample; the plan itself (bang–coast–bang) stays within them; the applied
    torque stays within its limits."""
    from timescale.control.arrival import Arrival

    arm = case.arm
    robot = _robot(arm)
    free, _, _ = prepare(_task(arm, velocity_max=np.inf))
    peak = np.abs(free.path.a) * free.sd_switch
    vmax = np.where(peak > 0, np.array(case.fractions) * peak, 1.0)
    plan, m_hat, gains = prepare(_task(arm, velocity_max=vmax))
    t = np.linspace(0.0, plan.duration, 501)
    assert np.all(np.abs(plan.joints_at_time(t)[1]) <= vmax * (1 + 1e-12))
    dt = min(DT, 2.0 / loop_rate(robot, plan.path, gains))
    task = _task(
        arm,
        schemes=("time_scaling",),
        model="diagonal+gravity",
        dt=dt,
        rate=case.rate,
        duration=plan.duration + 0.5,
        velocity_max=vmax,
        arrival=Arrival(online=True) if case.online else None,
    )
    r = run(task).results["time_scaling"]
    ratio = r.velocity_ratios()[1]
    assert ratio is not None and ratio <= 1 + 1e-9, ratio
    assert np.all(r.tau <= robot.torque_max + TOL) and np.all(r.tau >= robot.torque_min - TOL)
    event(f"coast: {plan.t_coast > 0}; reference on its cap: {ratio > 1 - 1e-6}")
    note(f"ratio {ratio!r}, c in [{np.min(r.scale):.4g}, {np.max(r.scale):.4g}]")


# ---- shrunk counterexamples ---------------------------------------------------------------------
def _regression(
    lengths: list[float],
    masses: list[float],
    start: list[float],
    goal: list[float],
    **values: float,
) -> Arm:
    return Arm(chain_from_values(lengths, masses, **values), tuple(start), tuple(goal))  # type: ignore[arg-type]


#: Failing examples, kept as regressions: hypothesis shrank the first three, each broke a
#: property above before the fix its comment names; the last one sets the arrival window.
REGRESSIONS = {
    # two equal links (0.25 m, 1 kg, r = L/16, centre of mass mid-link), no friction,
    # τ^max = 2 (f_C + G) + 5 max M_ii = (0.105, 2.557) N m: c(t) falls to −2.96 while braking
    # (the c̈ interval is empty on 53 % of the samples)
    "two_links_c_crosses_zero": _regression(
        [0.25, 0.25],
        [1.0, 1.0],
        [0.0, 1.5],
        [1.0, 0.0],
        radius=0.0625,
        com=0.5,
        viscous=0.0,
        coulomb=0.0,
        margin=2.0,
        acceleration=5.0,
    ),
    # six joints, two of them moving by 1 rad: under the soft effective-inertia gains of an
    # earlier version (k_p = 1.5 N m/rad on the vertical joint 1) the error grew to 4.4 rad and
    # the arm never settled; with the default gains it arrives 0.45 s after t_f
    "six_joints_never_settles": Arm(
        dataclasses.replace(
            chain_from_values(
                [0.2576, 0.3405, 0.3617, 0.15, 0.1615, 0.1725],
                [2.0, 1.8756, 1.0, 1.0, 0.5, 0.5],
                radius=[0.0625, 0.0625, 0.0625, 0.0625, 0.0469, 0.0625],
                com=[0.5, 0.625, 0.5, 0.5, 0.5, 0.375],
            ),
            effort=np.array([15.9698995, 63.0932411, 28.5986419, 7.5641276, 3.1670048, 0.6513347]),
        ),
        (0.0,) * 6,
        (1.0, 1.0, 0.0, 0.0, 0.0, 0.0),
    ),
    # four equal links, joint 3 moves by 9e-251 rad (a_3 ≈ 9e-251): its bounds on c̈ are
    # ±1e251-wide, the empty-interval midpoint is astronomic and c(t) reached 1e243 (the
    # controller now rounds such an A_i to 0: it is a joint that does not move)
    "joint_barely_moving": Arm(
        ChainParameters(
            lengths=np.full(4, 0.25),
            masses=np.ones(4),
            radii=np.full(4, 0.015625),
            com=np.full(4, 0.125),
            damping=np.zeros(4),
            friction=np.zeros(4),
            effort=np.array([7.04624935, 24.88591553, 10.64394368, 2.45311035]),
            gravity_bound=np.array([0.0, 11.03625, 4.905, 1.22625]),
        ),
        (0.0, 0.0, 0.0, 0.0),
        (1.0, 1.0, 8.965556263453007e-251, 0.0),
    ),
    # a weak vertical first joint (τ^max = 11.4 N m) that the other three spin up as they fold
    # in (a rounded example, not a shrunk one): every scheme overshoots by radians; c rises to
    # 2.2 while joint 1 is saturated, so the reference q_d(c s) runs past the goal; the arm
    # arrives 3.4 s after t_f (plain tracking 2.0 s): a window of 2 t_f + 1 s missed it
    "first_joint_spun_up": _regression(
        [0.16, 0.24, 0.33, 0.29],
        [3.5, 2.9, 2.6, 1.3],
        [0.0, -1.48, 1.35, 0.0],
        [-1.45, -2.48, -0.1, -1.45],
        radius=0.0625,
        com=0.5,
        margin=2.0,
        acceleration=10.0,
    ),
}


@pytest.mark.parametrize("name", sorted(REGRESSIONS))
def test_regression_scale_stays_positive_and_reaches_the_goal(name: str) -> None:
    """The shrunk counterexamples, kept as regressions: every invariant above, 0 < c(t) ≤ 10,
    and the goal band reached."""
    _check_scale_and_goal(REGRESSIONS[name], invariants=True)
