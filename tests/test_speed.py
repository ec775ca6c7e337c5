"""Tests of the lean simulation path (timescale.jit, timescale.control.kernels, timescale.sim.lean).

The lean path must compute what the simulator's NumPy loop computes: the references are (1)
trajectories of the code at commit 00479ec, before the kernels existed
(tests/data/reference_00479ec.npz, made by tests/data/make_reference.py from an export of that
commit), and (2) the NumPy loop of today's code around the same kernels, run in the same test
with the compiled stages switched off (jit.disabled); and a tick of the sampled interface is the
advance then the law (_ticks_agree). Speed itself is
measured by ``timescale bench --only cost``, never asserted here.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from timescale import jit
from timescale.control import SCHEMES, Controller, Gains
from timescale.experiment import Task, make_controller, prepare
from timescale.model.nominal import Diagonal
from timescale.model.robot import Robot
from timescale.plan.bang_bang import plan_bang_bang
from timescale.plan.limits import Limits
from timescale.plan.path import LinePath
from timescale.sim.plant import PinocchioPlant
from timescale.sim.result import SimulationResult
from timescale.sim.simulator import simulate
from timescale.studies import bench

pytestmark = pytest.mark.skipif(not jit.enabled(), reason="Numba is not installed")

REFERENCE = Path(__file__).parent / "data" / "reference_00479ec.npz"
#: what the lean path must agree to with the references (it is bit-identical in practice)
TOL = 1e-12
FIELDS = ("q", "v", "tau", "tau_cmd", "path_parameter")


@cache
def _reference() -> dict[str, np.ndarray]:
    with np.load(REFERENCE) as data:
        return {k: data[k] for k in data.files}


def _old_semantics(
    robot: Robot,
    start: np.ndarray,
    goal: np.ndarray,
    scheme: str,
    model: str,
    m_hat: np.ndarray | None,
    gains: Gains | None,
    duration: float,
    rate: float | None = None,
) -> SimulationResult:
    """A run as commit 00479ec made it: no velocity limits (none derived either), no arrival
    stage, m̂-bandwidth gains, the ``sign`` friction plant, dt = 1e-4 s."""
    task = Task(
        robot=robot,
        start=start,
        goal=goal,
        schemes=(scheme,),
        nominal_inertia=m_hat,
        gains=gains,
        model=model,
        arrival=None,
        gain_rule="bandwidth",
        velocity_max=math.inf,
        derived_limits=False,
        dt=1e-4,
    )
    plan, m, g = prepare(task)
    ctrl = make_controller(scheme, plan, g, m, robot, model)
    plant = PinocchioPlant(robot, friction="sign")
    return simulate(robot, ctrl, duration, dt=1e-4, rate=rate, plant=plant)


def _compare(res: SimulationResult, key: str, until: float) -> None:
    ref = _reference()
    t = ref[f"{key}|t"]
    rows = np.flatnonzero(t <= until + 1e-12)
    idx = np.searchsorted(res.t, t[rows] - 1e-12)
    np.testing.assert_allclose(res.t[idx], t[rows], rtol=0, atol=1e-12)
    for field in FIELDS:
        want = ref[f"{key}|{field}"][rows]
        got = np.asarray(getattr(res, field))[idx]
        scale = max(1.0, float(np.max(np.abs(want))))
        assert np.max(np.abs(got - want)) <= TOL * scale, (key, field)


@pytest.mark.parametrize("rate", [None, 1000.0])
def test_lean_path_reproduces_section6_of_commit_00479ec(
    paper_robot: Robot, rate: float | None
) -> None:
    """The paper's Section 6 (every scheme, 1 s, continuous; tracking and time scaling sampled at
    1 kHz, whose sampled update did not change) on the lean path equals the trajectories that
    commit 00479ec computed, to 1e-12 at every stored sample (every 10 ms)."""
    from timescale.studies import paper

    schemes = tuple(SCHEMES) if rate is None else ("tracking", "time_scaling")
    for scheme in schemes:
        res = _old_semantics(
            paper_robot,
            np.array(paper.START),
            np.array(paper.GOAL),
            scheme,
            "diagonal",
            np.array(paper.NOMINAL_INERTIA),
            Gains.paper(2),
            paper.DURATION,
            rate,
        )
        _compare(res, f"paper6|{scheme}|{rate}", paper.DURATION)


@pytest.mark.parametrize("name", ["paper", "ur5", "panda"])
@pytest.mark.parametrize("model", ["diagonal", "diagonal+gravity", "full"])
def test_lean_path_reproduces_the_bench_motions_of_commit_00479ec(
    name: str, model: str, arm: Callable[[str], Robot]
) -> None:
    """Every bench motion × scheme under each nominal model: the first 0.4 s on the lean path
    (time scaling slowed, Dahl–Nielsen's profile, saturations, the motion's switch) equal
    commit 00479ec's run to 1e-12 at every stored sample."""
    spec = bench.bench_arm(name)
    robot = spec.load() if name == "paper" else arm(name)
    for k, (start, goal) in enumerate(spec.motions):
        s, g = np.array(start), np.array(goal)
        m_hat = None if spec.nominal_inertia is None else np.array(spec.nominal_inertia)
        for scheme in SCHEMES:
            res = _old_semantics(robot, s, g, scheme, model, m_hat, spec.gains(robot, s, g), 0.4)
            _compare(res, f"bench|{name}|{k}|{model}|paper|{scheme}", 0.4)


def _case_id(case: dict[str, Any]) -> str:
    """A parametrized case's test id: its settings, or "plain"."""
    return ",".join(f"{k}={v}" for k, v in case.items()) or "plain"


def _simulate_case(
    robot: Robot, ctrl: Controller, duration: float, case: dict[str, Any], seed: int
) -> SimulationResult:
    """simulate at dt = 1e-4 s with a case's ``rate`` and ``measurement_noise`` (if any)."""
    return simulate(
        robot,
        ctrl,
        duration,
        dt=1e-4,
        rate=case.get("rate"),
        measurement_noise=case.get("measurement_noise", (0.0, 0.0)),
        seed=seed,
    )


def _pair(run: Callable[[], SimulationResult]) -> tuple[SimulationResult, SimulationResult]:
    lean = run()
    with jit.disabled():
        numpy = run()
    return lean, numpy


def _assert_same(a: SimulationResult, b: SimulationResult) -> None:
    assert a.t.shape == b.t.shape
    for field in (*FIELDS, "t", "empty", "scale"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field), err_msg=field)


CASES = [
    {},
    {"rate": 1000.0},
    {"rate": 2000.0, "measurement_noise": (1e-4, 1e-3)},
    {"model": "full", "measurement_noise": (1e-4, 1e-3)},
    {"model": "diagonal+gravity", "rate": 500.0},
]


@pytest.mark.parametrize("name", ["paper", "ur5", "panda"])
@pytest.mark.parametrize("case", CASES, ids=_case_id)
def test_lean_path_equals_the_numpy_path(
    name: str, case: dict, arm: Callable[[str], Robot]
) -> None:
    """Today's laws, plant and limits (URDF velocity limits, the stick–slip plant with its events
    on the paper's arm): every scheme, continuous and sampled, with measurement noise and every
    nominal model, gives the same series bit for bit on the lean path as on the NumPy path."""
    spec = bench.bench_arm(name)
    robot = spec.load() if name == "paper" else arm(name)
    start, goal = (np.array(x) for x in spec.motions[0])
    task = Task(
        robot=robot,
        start=start,
        goal=goal,
        nominal_inertia=None if spec.nominal_inertia is None else np.array(spec.nominal_inertia),
        gains=spec.gains(robot, start, goal),
        arrival=None,
        dt=1e-4,
        **{k: v for k, v in case.items() if k == "model"},
    )
    plan, m_hat, gains = prepare(task)
    for scheme in SCHEMES:

        def run(scheme: str = scheme) -> SimulationResult:
            ctrl = make_controller(scheme, plan, gains, m_hat, robot, task.model)
            return _simulate_case(robot, ctrl, 0.3, case, seed=3)

        lean, numpy = _pair(run)
        _assert_same(lean, numpy)


def test_lean_path_takes_the_plants_stick_slip_events(
    paper_robot: Robot, paper_controller: Callable[[str], Controller]
) -> None:
    """The paper's arm has Coulomb friction: its first step starts at rest (a stuck candidate)
    and velocities cross zero during the motion and while it settles (located events). Those
    steps are the plant's own code, the others compiled; over 1 s (motion and hold) the series
    equal the NumPy loop's bit for bit, and the plant did locate events."""
    plants = []

    def run(scheme: str) -> SimulationResult:
        plant = PinocchioPlant(paper_robot)
        plants.append(plant)
        return simulate(paper_robot, paper_controller(scheme), 1.0, plant=plant)

    for scheme in SCHEMES:
        lean, numpy = _pair(lambda scheme=scheme: run(scheme))
        _assert_same(lean, numpy)
    assert all(p.events > 0 for p in plants)


def _three_joint(scheme: str, velocity: float = math.inf) -> Controller:
    """test_controllers' task: a_2 < 0, a_3 = 0, asymmetric torque limits; optional velocity
    limits (then the plan has a coast and the bounds on the reference act)."""
    start, goal = np.array([0.2, 0.5, -0.3]), np.array([0.9, 0.1, -0.3])
    m_hat = np.array([1.5, 0.8, 0.3])
    limits = Limits(
        torque_min=np.array([-30.0, -12.0, -5.0]),
        torque_max=np.array([40.0, 10.0, 6.0]),
        velocity_max=np.full(3, velocity),
        accel_max=np.full(3, math.inf),
        joint_names=("a", "b", "c"),
    )
    plan = plan_bang_bang(LinePath.between(start, goal), m_hat, limits)
    gains = Gains(np.array([400.0, 300.0, 200.0]), np.array([20.0, 15.0, 10.0]))
    return SCHEMES[scheme](plan, gains, Diagonal(m_hat, plan.path.a), limits)


def _ticks_agree(
    fast: Controller, ref: Controller, period: float, ticks: int, rng: np.random.Generator
) -> None:
    """``ticks`` sampled ticks of ``fast`` (one kernel call per tick) against the definition
    of the sampled interface on ``ref``: z advanced from the previous tick with its measurement
    held (:meth:`Controller.advance`), then the law at the new measurement
    (:meth:`Controller.law`) and the saturation (2); on the same noisy measurements around the
    reference, a reset, and the same ticks again: torques, commands, empty flags and internal
    states equal bit for bit."""
    from timescale.control.sampled import SampledController

    loop = SampledController(fast, period)
    fast = loop.controller  # the copy the loop drives
    ref.period = period
    plan = fast.plan
    z = ref.initial_state()
    prev: tuple[float, np.ndarray, np.ndarray] | None = None
    empties = 0
    for k in range(2 * ticks):
        if k == ticks:
            loop.reset()
            z, prev = ref.initial_state(), None
        t = (k % ticks) * period
        s, sd, _ = (float(x) for x in plan.at_time(t))
        q = plan.path(s) + rng.normal(0.0, 0.02, 3)
        v = plan.path.a * sd + rng.normal(0.0, 0.3, 3)
        tau_fast = loop.step(q, v)
        if prev is not None:
            z = ref.advance(prev[0], t, prev[1], prev[2], z)
        tc, _ = ref.law(t, q, v, z)
        empties += ref.last_empty and k >= ticks
        np.testing.assert_array_equal(tau_fast, ref.saturate(tc))
        np.testing.assert_array_equal(fast.last_command, tc)
        np.testing.assert_array_equal(fast.state, z)
        assert fast.last_empty == ref.last_empty
        prev = (t, q, v)
    assert fast.empty_count == empties


@pytest.mark.parametrize("scheme", list(SCHEMES))
@pytest.mark.parametrize("velocity", [math.inf, 0.9], ids=["torque only", "velocity limits"])
@pytest.mark.parametrize("period", [1e-3, 2.5e-4])
def test_tick_is_the_advance_then_the_law(scheme: str, velocity: float, period: float) -> None:
    """Controller.torque (one kernel tick: advance over the period, law, saturation) is
    advance-then-law-then-saturate of the sampled interface, bit for bit, over 400 ticks of
    noisy measurements around the reference, with a reset in the middle (_ticks_agree)."""

    rng = np.random.default_rng(7)
    fast, ref = _three_joint(scheme, velocity), _three_joint(scheme, velocity)
    _ticks_agree(fast, ref, period, 200, rng)


# ---- the arrival parts of the defaults (friction compensation, damping, braking law) ----------
def _default_task(name: str, robot: Robot, **kw: object) -> Task:
    """``timescale run``'s defaults on the first bench motion of ``name``: diagonal+gravity,
    the arrival stage (friction, damping, terminal), the arm gain rule; dt = 1e-4 s."""
    start, goal = (np.array(x) for x in bench.bench_arm(name).motions[0])
    return Task(robot=robot, start=start, goal=goal, dt=1e-4, **kw)  # type: ignore[arg-type]


DEFAULT_CASES = [
    {},
    {"rate": 1000.0},
    {"model": "full", "measurement_noise": (1e-4, 1e-3)},
]


@pytest.mark.parametrize("name", ["paper", "ur5", "panda"])
@pytest.mark.parametrize("case", DEFAULT_CASES, ids=_case_id)
def test_lean_path_with_the_default_arrival_parts_equals_the_numpy_path(
    name: str, case: dict, arm: Callable[[str], Robot]
) -> None:
    """The defaults of ``timescale run`` (friction compensation with its standstill handling,
    damping after t_f, the terminal braking law for time scaling; diagonal+gravity or the full
    model) run compiled, and every scheme, continuous or sampled at 1 kHz, through t_f and
    0.12 s of arrival, gives the NumPy path's series bit for bit (on the paper's arm with its
    stick–slip events, on UR5 and the Panda)."""
    robot = bench.bench_arm(name).load() if name == "paper" else arm(name)
    task = _default_task(name, robot, **{k: v for k, v in case.items() if k == "model"})
    plan, m_hat, gains = prepare(task)
    duration = plan.duration + 0.12
    for scheme in SCHEMES:

        def make(scheme: str = scheme) -> Controller:
            return make_controller(
                scheme, plan, gains, m_hat, robot, task.model, arrival=task.arrival
            )

        ctrl = make()
        want = {"friction", "damping"} | ({"braking"} if scheme == "time_scaling" else set())
        assert {p.name for p in ctrl.parts} == want
        assert ctrl.fast() is not None  # the compiled law, not the NumPy fallback

        def run(make: Callable[[], Controller] = make) -> SimulationResult:
            return _simulate_case(robot, make(), duration, case, seed=5)

        lean, numpy = _pair(run)
        _assert_same(lean, numpy)


def _three_joint_parts(scheme: str, velocity: float, online: bool) -> Controller:
    """_three_joint with arrival parts whose every branch the ticks below reach: Coulomb
    friction with a standstill band of 0.02 rad and rest velocities that the measured q̇ crosses,
    damping after t_f and, for time scaling, the braking law (after t_f, or ``online``)."""
    from timescale.control.arrival import BrakingLaw, ExtraDamping, FrictionCompensation

    base = _three_joint(scheme, velocity)
    plan = base.plan
    tf = plan.duration
    parts: list = [
        FrictionCompensation(
            np.array([0.3, 0.1, 0.05]), np.array([0.5, 0.2, 0.0]), 0.02, np.array([0.4, 0.3, 0.2])
        ),
        ExtraDamping(np.array([5.0, 3.0, 0.0]), tf),
    ]
    if scheme == "time_scaling":
        parts.append(BrakingLaw(plan.path.sf, tf, max(200.0, 100.0 / tf), 0.9, online))
    return SCHEMES[scheme](plan, base.gains, base.model, base.limits, parts=tuple(parts))


@pytest.mark.parametrize(
    ("scheme", "online"),
    [(s, False) for s in SCHEMES] + [("time_scaling", True)],
    ids=[*SCHEMES, "time_scaling-online"],
)
@pytest.mark.parametrize("velocity", [math.inf, 0.9], ids=["torque only", "velocity limits"])
@pytest.mark.parametrize("period", [1e-3, 2.5e-4])
def test_tick_with_arrival_parts_is_the_advance_then_the_law(
    scheme: str, online: bool, velocity: float, period: float
) -> None:
    """Controller.torque with friction compensation (moving and standstill), damping after t_f
    and the braking law (terminal, or online from t_0) is advance-then-law-then-saturate, bit
    for bit, over 1.6 t_f of noisy measurements around the reference, with a reset in the
    middle (_ticks_agree)."""

    rng = np.random.default_rng(11)
    fast = _three_joint_parts(scheme, velocity, online)
    ref = _three_joint_parts(scheme, velocity, online)
    assert fast.fast() is not None
    _ticks_agree(fast, ref, period, math.ceil(1.6 * fast.plan.duration / period), rng)


def test_integral_action_runs_on_the_kernels(paper_robot: Robot) -> None:
    """Integral action (a state ξ of its own, in z after (c, ċ)) is in the kernels: the lean
    loop's compiled stages give the series of the simulator's NumPy loop around the same law
    bit for bit, continuous and sampled; sampled, ξ moved after t_f, and each tick's update is
    ξ += T ξ̇ with ξ̇ = e_p = q_d(c s_f) − q of the settled arm (the kernels' integral_rate),
    on every joint whose command is not saturated in the direction e_p pushes (and 0 on one
    that is: the anti-windup's conditional integration)."""
    from timescale.control.arrival import Arrival
    from timescale.control.sampled import SampledController

    task = _default_task("paper", paper_robot, arrival=Arrival(integral=True))
    plan, m_hat, gains = prepare(task)

    def make() -> Controller:
        return make_controller(
            "time_scaling", plan, gains, m_hat, paper_robot, task.model, arrival=task.arrival
        )

    assert "integral" in {p.name for p in make().parts}
    assert make().fast() is not None
    for rate in (None, 1000.0):
        ctrls: list[Controller] = []

        def run(rate: float | None = rate, ctrls: list[Controller] = ctrls) -> SimulationResult:
            ctrls.append(make())
            return simulate(paper_robot, ctrls[-1], 0.8, rate=rate)

        lean, numpy = _pair(run)
        _assert_same(lean, numpy)
        if rate is not None:  # the run reached the integrating phase: ξ moved, so the command
            # differs from that of the same run without integral action (simulate drives a copy
            # of the controller: its state is not read back here)
            plain = make_controller(
                "time_scaling", plan, gains, m_hat, paper_robot, task.model, arrival=Arrival()
            )
            assert "integral" not in {p.name for p in plain.parts}
            without = simulate(paper_robot, plain, 0.8, rate=rate)
            assert np.any(lean.tau_cmd != without.tau_cmd)
    # one tick of a settled arm near the goal after t_f: ξ̇ = e_p exactly
    ctrl = make()
    loop = SampledController(ctrl, 1e-3, t0=plan.duration + 0.1)
    ctrl = loop.controller  # the copy the loop drives
    sf, goal = plan.path.sf, plan.path.goal
    q = goal + np.array([2e-3, -1e-3])
    v = np.zeros(2)
    first = loop.step(q, v)
    c = ctrl.state[0]
    loop.step(q, v)
    e = plan.path(c * sf) - q  # eq. (29) at the first tick's c, the mode of its period
    # conditional integration: a joint whose command is saturated in the direction its e_p
    # pushes does not integrate (here joint 1, at τ^min with e_1 < 0: the first tick's c̈
    # moves c from 1 while joint 2 rides its 4 N m); the other integrates exactly
    pushed = ((first >= ctrl.torque_max) & (e > 0)) | ((first <= ctrl.torque_min) & (e < 0))
    assert np.any(~pushed)
    want = np.where(pushed, 0.0, 1e-3 * e)
    np.testing.assert_allclose(ctrl.state[2:], want, rtol=1e-12, atol=0)
