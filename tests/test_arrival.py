"""Tests of the arrival option (timescale.control.arrival): reaching and staying in the 1e-4 rad goal band
with the gravity-aware models, the statics of the dead band it removes, the integral action on
a persistent offset, the braking law's closed forms, and the option's plumbing (Task, CLI).

References: statics at rest (k_p e_p = g(q) + friction, |friction| ≤ f_C), the closed forms
derived in the module docstring, and the torque limits of eq. (2).
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
import reference_two_link as ref

from timescale.cli import main
from timescale.control import Gains
from timescale.control.arrival import (
    DEFAULT_PARTS,
    PARTS,
    Arrival,
    BrakingLaw,
    parse_arrival,
)
from timescale.exceptions import SettingsError
from timescale.experiment import Task, run
from timescale.model.nominal import with_payload
from timescale.model.robot import Robot
from timescale.plan.bang_bang import BangBangPlan
from timescale.plan.base import Plan
from timescale.sim.result import SimulationResult
from timescale.studies.arrival import ArmCase, format_arrival_table, measure, standard_cases

#: simulated time per arm [s]: long enough to arrive and to show that the arm stays
DURATION = {"paper": 1.2, "ur5": 0.9, "panda": 0.8}


def _case(name: str) -> ArmCase:
    return next(c for c in standard_cases() if c.name == name)


def _robot(name: str, paper_robot: Robot, arm: Callable[[str], Robot]) -> Robot:
    return paper_robot if name == "paper" else arm(name)


def _run(
    name: str,
    robot: Robot,
    model: str,
    arrival: Arrival | None,
    duration: float | None = None,
    rate: float | None = None,
    controller_robot: Robot | None = None,
) -> SimulationResult:
    case = _case(name)
    # the paper's configuration but for the model and the arrival option measured here (the
    # measurement of timescale.studies.arrival; the Task defaults are chosen on the arm matrix)
    task = Task.paper_defaults(
        robot,
        case.start,
        case.goal,
        nominal_inertia=case.nominal_inertia,
        gains=case.gains(),
        model=model,
        arrival=arrival,
        duration=DURATION[name] if duration is None else duration,
        dt=2e-4,
        rate=rate,
        controller_robot=controller_robot,
    )
    return run(task).results["time_scaling"]


@pytest.mark.parametrize("model", ["diagonal+gravity", "full"])
@pytest.mark.parametrize("name", ["paper", "ur5", "panda"])
def test_arrival_reaches_the_1e4_band_and_stays_at_rest(
    name: str, model: str, paper_robot: Robot, arm: Callable[[str], Robot]
) -> None:
    """With diagonal+gravity or full and the arrival option, time scaling brings the paper's
    arm, UR5 and the Panda within 1e-4 rad of the goal (every joint) and keeps them there, at
    rest (|q̇| ≤ 5e-3 rad/s over the last 0.1 s), and the torque it commands stays inside the
    limits of eq. (2) whenever the c̈ interval is not empty."""
    res = _run(name, _robot(name, paper_robot, arm), model, Arrival())
    arrived = res.time_to_goal(1e-4)
    assert arrived is not None, f"final distance {np.max(np.abs(res.goal - res.q[-1])):.2e}"
    assert arrived <= res.t[-1] - 0.1
    last = res.t >= res.t[-1] - 0.1
    assert np.max(np.abs(res.v[last])) <= 5e-3
    ok = ~res.empty
    assert np.all(res.tau_cmd[ok] <= res.torque_max + 1e-6)
    assert np.all(res.tau_cmd[ok] >= res.torque_min - 1e-6)


def test_sampled_arrival_at_1khz(paper_robot: Robot) -> None:
    """The same at 1 kHz under zero-order hold (exact update of c, ċ): the paper's arm with the
    full model reaches and keeps the 1e-4 rad band."""
    res = _run("paper", paper_robot, "full", Arrival(), rate=1000.0)
    arrived = res.time_to_goal(1e-4)
    assert arrived is not None and arrived <= res.t[-1] - 0.1


@pytest.mark.parametrize(
    "model, arrival, lo, hi",
    [
        # no gravity in the model: k_p e_p = g(q) + f with |f| ≤ f_C at rest
        ("diagonal", None, -1.0, 1.0),
        # gravity held: the Coulomb dead band, |k_p e_p| ≤ f_C
        ("diagonal+gravity", None, -1.0, 1.0),
        # friction compensated at standstill: far inside the dead band
        ("diagonal+gravity", Arrival.only("friction", "damping"), -0.05, 0.05),
    ],
    ids=["diagonal", "diagonal+gravity", "friction"],
)
def test_final_offset_obeys_the_statics(
    model: str, arrival: Arrival | None, lo: float, hi: float, paper_robot: Robot
) -> None:
    """At rest on the goal (c = 1), the statics of eq. (1) give k_p e_p − ĝ(q) − (friction
    compensation) = g(q) + f, |f_i| ≤ f_Ci: the residual r_i = (k_p e_p,i + ĝ_i − g_i(q))/f_Ci
    lies in [−1, 1] for the paper's controller (so the arm stops g/k_p ≈ 0.009 rad short with
    the diagonal model and within the dead band f_C/k_p with diagonal+gravity), and near 0 with
    the arrival option's friction compensation (the dead band is gone)."""
    res = _run("paper", paper_robot, model, arrival, duration=1.5)
    assert np.max(np.abs(res.v[-1])) < 1e-2
    assert res.scale[-1] == pytest.approx(1.0, abs=1e-9)
    q = res.q[-1]
    g_true = ref.gravity_torque(q, paper_robot.gravity)
    g_hat = np.zeros(2) if model == "diagonal" else g_true
    e = res.goal - q
    residual = (4000.0 * e + g_hat - g_true) / ref.FC
    assert np.all(residual >= lo - 1e-3) and np.all(residual <= hi + 1e-3), residual
    if model == "diagonal":
        # the offset the issue describes: about g_1(q_goal)/k_p = 0.009 rad, short of the goal
        assert e[0] == pytest.approx(ref.gravity_torque(res.goal)[0] / 4000.0, abs=ref.FC[0] / 4000)


def test_integral_action_removes_a_persistent_offset(paper_robot: Robot) -> None:
    """The controller's model carries a 0.5 kg payload at the tip the arm does not have (the
    gravity it holds is wrong by Δg ≈ 3.8 and 2.2 N m): with friction compensation alone the
    arm settles on the side Δg pushes it to, more than 3e-4 rad off the goal (statics: within
    the friction band of Δg/k_p ≈ 9e-4, 5e-4 rad); with integral action near the goal it ends
    within 1e-4 rad."""
    wrong = with_payload(paper_robot, 0.5, (0.0, 0.0, -ref.L2))
    g_err = wrong.gravity_torque(_case("paper").goal) - paper_robot.gravity_torque(
        _case("paper").goal
    )
    parts = ("friction", "damping", "terminal")
    without = _run(
        "paper", paper_robot, "diagonal+gravity", Arrival.only(*parts), 1.5, controller_robot=wrong
    )
    off = without.goal - without.q[-1]
    assert np.max(np.abs(off)) > 3e-4
    assert np.all(np.sign(-off) == np.sign(g_err))  # pushed the way the wrong gravity pushes
    assert np.all(np.abs(4000.0 * off + g_err) <= ref.FC + 1e-6)  # statics, |f| ≤ f_C
    with_i = _run(
        "paper",
        paper_robot,
        "diagonal+gravity",
        Arrival.only(*parts, "integral"),
        1.5,
        controller_robot=wrong,
    )
    assert np.max(np.abs(with_i.goal - with_i.q[-1])) < 1e-4


def _law(paper_plan: BangBangPlan, paper_robot: Robot, **kw: float) -> BrakingLaw:
    parts = Arrival(**kw).build(  # type: ignore[arg-type]
        paper_plan,
        paper_plan.m_hat,
        Gains.paper(2),
        paper_robot,
        paper_robot.torque_min,
        paper_robot.torque_max,
    )
    return next(p for p in parts if isinstance(p, BrakingLaw))


def test_braking_law_near_the_goal_is_eq35_with_omega0(
    paper_robot: Robot, paper_plan: BangBangPlan
) -> None:
    """After t_f (s = s_f, ṡ = s̈ = 0), for |1 − c| small against the braking zone, the braking
    law's u equals ω_0² (1 − c) − 2 ω_0 ċ (eq. 35 with k_pc = ω_0², k_vc = 2 ω_0) to first order;
    with ω_0 = 50 that is the paper's own k_pc = 2500, k_vc = 100."""
    sf = paper_plan.path.sf
    for w0 in (50.0, 200.0):
        # terminal_periods ≈ 0: ω_0 is the floor itself, not 100 / t_f (270 1/s here)
        law = _law(paper_plan, paper_robot, terminal_omega=w0, terminal_periods=1e-9)
        assert law.omega == w0
        for e, cd in ((1e-7, 0.0), (-2e-7, 1e-6), (5e-8, -3e-6)):
            u = law.u(1.0 - e, cd, sf, 0.0, 0.0, 10.0)
            assert u == pytest.approx(w0**2 * e - 2 * w0 * cd, rel=1e-3, abs=1e-9)


def test_braking_law_on_its_curve_decelerates_at_beta_a(
    paper_robot: Robot, paper_plan: BangBangPlan
) -> None:
    """On the braking curve σ̇ = σ̇*(D) = sqrt(2 β A D + d²) − d far from the goal (D ≫ d²/βA),
    σ̈* = −β A (1 − d / sqrt(2 β A D + d²)) → −β A: the reference brakes at the fraction β of
    the available deceleration A."""
    law = _law(paper_plan, paper_robot)
    beta, w0, sf, A = 0.9, law.omega, paper_plan.path.sf, 12.0
    assert w0 == pytest.approx(100.0 / paper_plan.duration)  # max(200, 100 / t_f), t_f = 0.37 s
    d = beta * A / w0
    for D in (0.2, 0.5, 1.0):
        root = math.sqrt(2 * beta * A * D + d * d)
        sdd = law.path_accel(sf - D, root - d, A)
        assert sdd == pytest.approx(-beta * A * (1 - d / root), rel=1e-12)
        assert -beta * A <= sdd < -0.95 * beta * A


def test_paper_defaults_task_is_the_papers_controller(paper_robot: Robot) -> None:
    """In the paper's configuration (Task.paper_defaults; the default Task has the arrival stage
    since the defaults were chosen on the arm matrix) the time-scaling controller has the
    paper's state (c, ċ) and the summary says so (arrival: null); with the option the summary
    lists the parts."""
    case = _case("paper")
    base = dict(
        nominal_inertia=case.nominal_inertia,
        gains=case.gains(),
        duration=0.4,
        dt=2e-4,
    )
    rep = run(Task.paper_defaults(paper_robot, case.start, case.goal, **base))
    assert rep.summary["arrival"] is None
    assert rep.results["time_scaling"].scale.shape == rep.results["time_scaling"].t.shape
    rep = run(
        Task.paper_defaults(
            paper_robot, case.start, case.goal, arrival=Arrival(integral=True), **base
        )
    )
    assert rep.summary["arrival"]["parts"] == ["friction", "damping", "integral", "terminal"]


def test_parse_arrival_and_validation() -> None:
    """CLI words map to parts ('default' = friction, damping, terminal; 'all' adds integral;
    'off' is the paper's controller); unknown parts and bad settings raise SettingsError."""
    assert parse_arrival(None) is None and parse_arrival("off") is None
    assert parse_arrival("default") == Arrival() and Arrival().parts == DEFAULT_PARTS
    assert parse_arrival("all") == Arrival(integral=True)
    assert parse_arrival("integral, terminal").parts == ("integral", "terminal")  # type: ignore[union-attr]
    assert set(PARTS) >= set(DEFAULT_PARTS)
    with pytest.raises(SettingsError, match="--arrival"):
        parse_arrival("friction,magic")
    for bad in (
        {"terminal_omega": 0.0},
        {"terminal_margin": 1.5},
        {"integral_ratio": -0.1},
        {"friction_band": math.nan},
    ):
        with pytest.raises(SettingsError, match="arrival"):
            Arrival(**bad)  # type: ignore[arg-type]


def test_cli_run_records_the_arrival_option(tmp_path: Path) -> None:
    """timescale run ... --model full --rate 1000 --arrival writes a summary that records the
    model, the rate and the arrival parts."""
    out = tmp_path / "s.json"
    code = main(
        [
            "run",
            "two_link_direct_drive",
            "--goal",
            "pi/4,pi/4",
            "--nominal-inertia",
            "2,0.1",
            "--gravity",
            "9.8",
            "--model",
            "full",
            "--rate",
            "1000",
            "--arrival",
            "--paper-defaults",  # the paper's gains and plan (t_f = 0.374 s), as before
            "--duration",
            "0.4",
            "--no-optimum",
            "--quiet",
            "--json",
            str(out),
        ]
    )
    assert code == 0
    summary = json.loads(out.read_text())
    assert summary["model"] == "full" and summary["rate"] == 1000.0
    assert summary["arrival"]["parts"] == list(DEFAULT_PARTS)


def test_measure_row_is_consistent(paper_robot: Robot) -> None:
    """A row of the benchmark table: its ratios are time_to_goal / optimum, and the formatted
    table names the arm, the model and the law."""
    row = measure(
        _case("paper"), "full", Arrival(), duration=0.8, dt=2e-4, optimum=0.5, robot=paper_robot
    )
    assert row["ratio_1e-4"] == pytest.approx(row["time_to_goal_1e-4"] / 0.5)
    assert row["ratio_1e-3"] == pytest.approx(row["time_to_goal_1e-3"] / 0.5)
    assert row["torque_violation"] is False
    text = format_arrival_table([row])
    assert "paper" in text and "full" in text and "friction+damping+terminal" in text


def test_optimum_plan_is_feasible_for_the_exact_model(paper_robot: Robot) -> None:
    """With the exact-model optimum as s(t) (OptimumPlan), the full model and the arrival option,
    the profile is one the arm can follow: time scaling barely slows it (c ≥ 0.99 throughout,
    where the nominal plan drives c down to about 0.76), and the arm reaches the 1e-4 rad band;
    the plan's samples are the optimum's own (s, ṡ, s̈)."""
    from timescale.plan.optimum import time_optimal_line

    case = _case("paper")
    opt = time_optimal_line(paper_robot, case.start, case.goal)
    row = measure(case, "full", Arrival(), dt=2e-4, duration=1.0, optimum=opt, robot=paper_robot)
    assert row["c_min"] < 0.8  # the nominal plan is too fast for the arm
    row = measure(
        case,
        "full",
        Arrival(),
        dt=2e-4,
        duration=1.0,
        optimum=opt,
        robot=paper_robot,
        plan="optimum",
    )
    assert row["c_min"] >= 0.99
    assert row["time_to_goal_1e-4"] is not None and row["torque_violation"] is False
    assert isinstance(opt, Plan)
    nominal = run(Task(paper_robot, case.start, case.goal, schemes=("tracking",))).plan
    np.testing.assert_allclose(opt.path.a, nominal.path.a, rtol=0, atol=0)
    assert (opt.path.s0, opt.path.sf) == (nominal.path.s0, nominal.path.sf)
    for t in (0.0, 0.1, 0.3, opt.duration, opt.duration + 1.0):
        np.testing.assert_allclose(opt.sample(t), opt.at_time(t), rtol=1e-12)


def test_goal_bound_keeps_a_saturated_reference_short_of_the_goal() -> None:
    """The braking law's goal bound (kernels.goal_bound): σ ≤ s_f although the torque limit
    holds c̈ above the plan's braking. The paper's arm on the line matrix's seed-0 pair 1 (a 6 %
    motion whose goal needs 35 of joint 1's 45 N m to hold): without the bound c rose to 1.107
    and σ ran 0.15 rad past s_f, out of the 1e-3 band until after 1 s (3.3 × the optimum). The
    reference: the plan's own s_f; the yardstick: the exact optimum along the same line."""
    from timescale.studies.bench import arms

    pair = arms.draw_pairs("two_link_direct_drive", 3, 0, "loguniform")[1]
    task = arms.pair_task(pair, "defaults", ("time_scaling",))
    report = run(task)
    res = report.results["time_scaling"]
    sf = report.plan.path.sf
    assert float(np.max(res.path_parameter)) <= sf + 1e-5 * abs(sf)
    assert float(np.max(res.scale)) <= 1.0 + 1e-5
    assert res.arrived
    optimum = arms.exact_optimum(task).duration
    assert res.time_to_goal(arms.BAND) <= 1.5 * optimum


def test_goal_bound_on_the_plans_own_braking_is_the_plans_deceleration() -> None:
    """On the plan itself (c = 1: σ = s, σ̇ = ṡ) past where its last braking starts, the goal
    bound (kernels.goal_bound) is σ̈ ≤ s̈ of the plan, i.e. c̈ ≤ 0: it holds a reference back
    only where it would outrun the plan's braking. Checked against the plan's own time-domain
    sample on a bang-bang plan (closed form) and on a phase-plane plan (torque left varying
    along the line); before s_b, or without the braking law, it bounds nothing."""
    import timescale.control.kernels as K
    from timescale.control import SCHEMES
    from timescale.model.nominal import Diagonal
    from timescale.plan.bang_bang import plan_bang_bang
    from timescale.plan.limits import Limits
    from timescale.plan.line_plan import plan_line
    from timescale.plan.path import LinePath

    start, goal = np.array([0.2, 0.5]), np.array([0.9, 0.1])
    m_hat = np.array([1.5, 0.8])
    limits = Limits.torque_only(np.array([-30.0, -12.0]), np.array([40.0, 10.0]))
    path = LinePath.between(start, goal)
    gains = Gains(np.array([400.0, 300.0]), np.array([20.0, 15.0]), kpc=2500.0, kvc=100.0)

    def offset(s: np.ndarray) -> np.ndarray:  # a gravity-like torque that varies along the line
        return np.outer(np.sin(3.0 * np.asarray(s)), np.array([9.0, 2.0]))

    plans = (
        plan_bang_bang(path, m_hat, limits),
        plan_line(path, m_hat, limits, torque_offset=offset),
    )
    for plan in plans:
        tf = plan.duration
        law = BrakingLaw(path.sf, tf, 200.0, 0.9)
        ctrl = SCHEMES["time_scaling"](plan, gains, Diagonal(m_hat, path.a), limits, parts=(law,))
        PS = ctrl._kernel.PS
        s_b = K.last_braking(plan)
        assert PS[K.S_BGOAL] == s_b < path.sf
        checked = 0
        for t in np.linspace(0.0, tf, 41)[1:-1]:
            s, sd, sdd = plan.sample(float(t))
            bound = K.goal_bound(PS, s, sd, 1000.0)
            if s < s_b:
                assert bound == math.inf
            elif sdd < 0.0:
                assert bound == pytest.approx(sdd, rel=1e-9, abs=1e-9)
                checked += 1
        assert checked >= 3
        bare = SCHEMES["time_scaling"](plan, gains, Diagonal(m_hat, path.a), limits)
        assert bare._kernel.PS[K.S_BGOAL] == math.inf
