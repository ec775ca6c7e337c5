"""Tests of the end-to-end runner (timescale.experiment): the summary's schema on the paper's
run, the defaults (m̂ from the Appendix's closed-form M, bandwidth gains, duration), the
gravity-margin check of assumption (3), validation of the task, and scheme parsing."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import reference_two_link as ref

from timescale.control import SCHEMES, Gains
from timescale.exceptions import InfeasibleError, SettingsError, TimescaleError
from timescale.experiment import (
    ALL_SCHEMES,
    Report,
    Task,
    check_gravity_margin,
    default_duration,
    parse_schemes,
    prepare,
    run,
)
from timescale.model.robot import Robot
from timescale.plan.bang_bang import plan_bang_bang
from timescale.plan.limits import Limits
from timescale.plan.path import LinePath
from timescale.sim.result import save_json

GOAL = np.array([math.pi / 4, math.pi / 4])

#: the per-scheme fields of the summary (the README's schema)
SCHEME_FIELDS = {
    "peak_error",
    "peak_error_planned",
    "final_error",
    "time_to_goal",
    "goal_tol",
    "max_abs_torque",
    "saturated_fraction",
    "duration",
}
PLAN_FIELDS = {"s0", "sf", "a", "b", "sdd_max", "sdd_min", "t_switch", "t_final"}
TOP_FIELDS = {
    "robot",
    "joints",
    "start",
    "goal",
    "torque_min",
    "torque_max",
    "nominal_inertia",
    "gains",
    "plan",
    "schemes",
}


def _short_task(robot: Robot, **change: Any) -> Task:
    """The paper's task with the time-scaling scheme only, 0.4 s at dt = 2e-4 s, changed by ``change``."""
    base: dict[str, Any] = {
        "robot": robot,
        "start": np.zeros(2),
        "goal": GOAL,
        "schemes": ("time_scaling",),
        "nominal_inertia": np.array([2.0, 0.1]),
        "gains": Gains.paper(2),
        "duration": 0.4,
        "dt": 2e-4,
    }
    base.update(change)
    # the paper's configuration (the defaults of Task are chosen on the arm matrix)
    robot, start, goal = base.pop("robot"), base.pop("start"), base.pop("goal")
    return Task.paper_defaults(robot, start, goal, **base)


# ---- the summary -------------------------------------------------------------------------------
def test_summary_has_the_schema_fields_with_the_paper_values(paper_report: Report) -> None:
    """The paper's summary carries robot, joints, start, goal, limits, m̂, gains, the plan
    block and one block per scheme, with the Section 6 values where the paper states them."""
    s = paper_report.summary
    assert TOP_FIELDS <= set(s)
    assert s["robot"] == "two_link_direct_drive"
    assert s["joints"] == ["joint1", "joint2"]
    assert s["start"] == [0.0, 0.0]
    assert s["goal"] == pytest.approx([math.pi / 4, math.pi / 4])
    assert s["torque_min"] == [-45.0, -4.0] and s["torque_max"] == [45.0, 4.0]
    assert s["nominal_inertia"] == [2.0, 0.1]
    assert s["gains"]["kp"] == [4000.0, 4000.0] and s["gains"]["kv"] == [10.0, 10.0]
    assert (s["gains"]["kpc"], s["gains"]["kvc"], s["gains"]["alpha"]) == (2500.0, 100.0, 5000.0)
    plan = s["plan"]
    assert PLAN_FIELDS <= set(plan)
    assert (plan["s0"], plan["a"], plan["b"]) == (1.0, [1.0, 1.0], [-1.0, -1.0])
    assert plan["sf"] == pytest.approx(1 + math.pi / 4)
    assert (plan["sdd_max"], plan["sdd_min"]) == pytest.approx((22.5, -22.5))
    assert plan["t_switch"] == pytest.approx(0.1868, abs=5e-4)
    assert plan["t_final"] == pytest.approx(0.3737, abs=5e-4)
    assert set(s["schemes"]) == set(ALL_SCHEMES)
    for name, block in s["schemes"].items():
        assert SCHEME_FIELDS <= set(block), name
        for key in (
            "peak_error",
            "peak_error_planned",
            "final_error",
            "max_abs_torque",
            "saturated_fraction",
        ):
            assert len(block[key]) == 2, (name, key)
        assert block["duration"] == pytest.approx(1.0)
        assert ("c_min" in block) == (name == "time_scaling")
    assert s["schemes"]["time_scaling"]["c_min"] < 1.0


def test_summary_is_plain_json(paper_report: Report, tmp_path: Path) -> None:
    """save_json writes the summary and it reads back equal (no numpy types, no NaN left)."""
    out = save_json(paper_report.summary, tmp_path / "summary.json")
    back = json.loads(out.read_text())
    assert back["plan"]["t_final"] == pytest.approx(paper_report.plan.duration)
    assert back["schemes"]["time_scaling"]["peak_error"] == pytest.approx(
        paper_report.summary["schemes"]["time_scaling"]["peak_error"]
    )


def test_peak_error_planned_is_the_peak_up_to_tf(paper_report: Report) -> None:
    """peak_error_planned = max |e_p| over t ≤ t_f, peak_error over the whole run (≥ it)."""
    for name, r in paper_report.results.items():
        block = paper_report.summary["schemes"][name]
        upto = r.t <= paper_report.plan.duration + 1e-12
        np.testing.assert_allclose(block["peak_error_planned"], np.abs(r.error[upto]).max(axis=0))
        assert np.all(np.array(block["peak_error"]) >= np.array(block["peak_error_planned"]))


# ---- defaults --------------------------------------------------------------------------------------
def test_default_nominal_inertia_and_gains(paper_robot: Robot) -> None:
    """Without m̂ or gains: m̂ = max diag M along the line (q2 ∈ [0, π/4] so M11 peaks at q2 = 0:
    m1 lc1² + m2 (l1 + lc2)² + I1 + I2; M22 = m2 lc2² + I2, Appendix); the "bandwidth" rule gives
    k_p = m̂ · 40², k_v = 2 m̂ · 40 (Gains.from_bandwidth)."""
    task = _short_task(paper_robot, nominal_inertia=None, gains=None, gain_rule="bandwidth")
    plan, m_hat, gains = prepare(task)
    m11 = ref.M1 * ref.LC1**2 + ref.M2 * (ref.L1 + ref.LC2) ** 2 + ref.I1 + ref.I2
    m22 = ref.M2 * ref.LC2**2 + ref.I2
    np.testing.assert_allclose(m_hat, [m11, m22], rtol=1e-9)
    np.testing.assert_allclose(gains.kp, m_hat * 1600.0)
    np.testing.assert_allclose(gains.kv, m_hat * 80.0)
    np.testing.assert_allclose(plan.m_hat, m_hat)


def test_default_gains_follow_inertia_and_friction(paper_robot: Robot) -> None:
    """The default "arm" rule (Gains.for_arm) on the paper's arm, recomputed from the Appendix's
    closed forms: k_p,i = max(m̂_i ω², min(f_Ci / (0.5 goal_tol), τ_i^hold / goal_tol)) with
    τ_i^hold = τ_i^max − max_path |g_i| − f_Ci (symmetric limits) and ω = max(100, min(1000,
    66.4 / t_f)) for the t_f of the plan under the URDF's own limits (experiment.motion_omega);
    the friction floor (1.5e4 and 3.4e3 N m/rad) is capped by the actuator (8.50e3 and 4.75e2
    N m/rad, where a goal-band error would saturate the joint), and so is the bandwidth,
    ω_i ≤ max(40, sqrt(τ_i^hold / (m̂_i δ))): the actuator decides on both joints of this 0.43 s
    motion (ω = 158 rad/s would saturate them); k_v = 2 sqrt(k_p m̂) (critical damping)."""
    defaults = {"nominal_inertia": None, "gains": None, "gain_rule": "arm", "derived_limits": True}
    plan, m_hat, gains = prepare(_short_task(paper_robot, **defaults))
    ss = np.linspace(0.0, 1.0, 21)
    g = np.array([ref.gravity_torque(s * GOAL, paper_robot.gravity) for s in ss])
    hold = ref.TAU_MAX - np.abs(g).max(axis=0) - ref.FC
    own = plan_bang_bang(plan.path, m_hat, Limits.from_robot(paper_robot))  # no derived limits
    omega = max(100.0, min(1000.0, 66.4 / own.duration))
    linear = np.minimum(omega, np.maximum(40.0, np.sqrt(hold / (m_hat * 1e-3))))
    capped = np.minimum(ref.FC / 0.5e-3, hold / 1e-3)
    expected = np.maximum(m_hat * linear**2, capped)
    np.testing.assert_allclose(gains.kp, expected, rtol=1e-9)
    np.testing.assert_allclose(gains.kv, 2.0 * np.sqrt(expected * m_hat), rtol=1e-12)
    np.testing.assert_allclose(gains.kp, hold / 1e-3, rtol=1e-9)  # the actuator decides
    assert np.all(m_hat * omega**2 > gains.kp)
    # a looser band lowers the floor below the cap on joint 1: f_C1 / (0.5 · 0.01) = 1500 N m/rad
    loose = prepare(_short_task(paper_robot, **defaults, goal_tol=0.01))[2]
    w1 = min(omega, max(40.0, math.sqrt(hold[0] / (m_hat[0] * 0.01))))
    assert loose.kp[0] == pytest.approx(max(m_hat[0] * w1**2, ref.FC[0] / 0.005), rel=1e-12)


def test_default_duration_and_progress(paper_robot: Robot) -> None:
    """duration None simulates max(1 s, 2.5 t_f): 1 s for the paper's t_f = 0.37 s, 2.5 t_f for a
    slow plan (t_f > 0.4 s); progress(scheme, fraction) reaches 1 for each scheme."""
    seen: dict[str, float] = {}
    report = run(
        _short_task(paper_robot, schemes=("tracking", "time_scaling"), duration=None, dt=1e-3),
        progress=lambda s, f: seen.__setitem__(s, f),
    )
    assert seen == {"tracking": 1.0, "time_scaling": 1.0}
    assert report.results["tracking"].duration == pytest.approx(1.0)
    path = LinePath.between(np.zeros(2), GOAL)
    slow = plan_bang_bang(path, np.array([2.0, 0.1]), -np.array([0.5, 0.05]), np.array([0.5, 0.05]))
    assert slow.duration > 0.4
    assert default_duration(slow) == pytest.approx(2.5 * slow.duration)


# ---- validation ------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("change", "match"),
    [
        ({"schemes": ("time_scaling", "magic")}, "scheme"),
        ({"model": "psychic"}, "model"),
        ({"goal_tol": 0.0}, "goal_tol"),
        ({"goal_tol": math.nan}, "goal_tol"),
        ({"duration": 0.2}, "duration"),
        ({"duration": -1.0}, "duration"),
        ({"goal": np.array([0.1, 0.2, 0.3])}, "goal"),
        ({"s0": 0.0}, "s0"),
        ({"nominal_inertia": np.array([2.0, -0.1])}, "nominal_inertia"),
    ],
)
def test_bad_tasks_raise_one_line_timescale_errors(
    paper_robot: Robot, change: dict[str, Any], match: str
) -> None:
    """Every bad setting raises a TimescaleError whose one-line message names it; a duration
    shorter than t_f = 0.37 s is refused."""
    with pytest.raises(TimescaleError, match=match) as info:
        run(_short_task(paper_robot, **change))
    assert "\n" not in str(info.value)


def test_gravity_margin_assumption_3(paper_robot: Robot) -> None:
    """Assumption (3), f_Ci + |g_i(q)| < τ_i^max along the path: with τ_1^max = 20 N m joint 1
    cannot hold the arm at q1 = π/4 (g_1 ≈ 21.5 N m by the Appendix, plus 7.5 N m Coulomb), so
    InfeasibleError names joint1; with the paper's ±45 N m the check passes; check_gravity=False
    skips it."""
    g_goal = ref.gravity_torque(GOAL)
    assert g_goal[0] + ref.FC[0] > 20.0
    weak = paper_robot.with_torque_limits(
        torque_min=-np.array([20.0, 4.0]), torque_max=np.array([20.0, 4.0])
    )
    path = LinePath.between(np.zeros(2), GOAL)
    with pytest.raises(InfeasibleError, match="joint1"):
        check_gravity_margin(weak, path)
    check_gravity_margin(paper_robot, path)
    plan, _, _ = prepare(_short_task(weak, check_gravity=False))
    assert plan.duration > 0


def test_parse_schemes() -> None:
    """'all' expands in order, comma lists are split and de-duplicated, unknown names raise."""
    assert parse_schemes("all") == tuple(SCHEMES)
    assert parse_schemes("time_scaling, tracking,time_scaling") == ("time_scaling", "tracking")
    assert parse_schemes(["tracking", "all"]) == ("tracking", "dahl_nielsen", "time_scaling")
    with pytest.raises(SettingsError, match="nonsense"):
        parse_schemes("tracking,nonsense")


def test_plan_optimum_follows_the_exact_model_optimum_and_arrives() -> None:
    """Task(plan="optimum"): tracking and time scaling follow the exact-model optimum of the
    same line with optimum_margin (2 %) of each torque limit left to feedback (their t_final
    is the phase-plane optimum's duration at 0.98 × the limits, computed here independently;
    with optimum_margin=0, the exact optimum's), while the controllers keep the full limits;
    Dahl–Nielsen keeps the nominal bang-bang plan (its profile (42) needs it); ``Report.plan``
    is the optimum they followed and ``Report.nominal_plan`` the nominal plan; with the full
    model and arrival the time-scaling arm reaches the 1e-4 rad band with no torque over a
    limit."""
    from timescale.control.arrival import Arrival
    from timescale.plan.optimum import time_optimal_line
    from timescale.studies.paper import paper_task

    base = paper_task()
    task = dataclasses.replace(base, model="full", arrival=Arrival(), plan="optimum")
    assert task.optimum_margin == 0.02
    report = run(task)
    robot = base.robot
    optimum = time_optimal_line(robot, base.start, base.goal)
    kept = time_optimal_line(
        robot, base.start, base.goal, torque_min=0.98 * robot.torque_min,
        torque_max=0.98 * robot.torque_max,
    )  # fmt: skip
    ts = report.results["time_scaling"]
    assert ts.t_final == pytest.approx(kept.duration, rel=1e-9)
    # less torque, a slower optimum: +2.4 % here, where gravity and Coulomb friction take up to
    # 36.5 of joint 1's 45 N m and the 0.9 N m kept is up to 11 % of what is left to accelerate
    assert optimum.duration < kept.duration < 1.05 * optimum.duration
    assert report.results["tracking"].t_final == pytest.approx(kept.duration, rel=1e-9)
    np.testing.assert_array_equal(ts.torque_max, robot.torque_max)
    np.testing.assert_array_equal(ts.torque_min, robot.torque_min)
    exact = run(dataclasses.replace(task, schemes=("time_scaling",), optimum_margin=0.0))
    assert exact.results["time_scaling"].t_final == pytest.approx(optimum.duration, rel=1e-9)
    assert report.results["dahl_nielsen"].t_final == pytest.approx(report.nominal_plan.duration)
    # Report.plan is the plan the controllers followed; the nominal plan stays reachable
    assert report.plan is report.plans["time_scaling"] is report.plans["tracking"]
    assert report.plan.duration == pytest.approx(kept.duration, rel=1e-9)
    assert report.plans["dahl_nielsen"] is report.nominal_plan
    assert report.summary["plan_followed_t_final"] == report.plan.duration
    assert np.all(ts.tau <= ts.torque_max + 1e-9) and np.all(ts.tau >= ts.torque_min - 1e-9)
    assert ts.time_to_goal(1e-4) is not None
    assert report.summary["plan_source"] == "optimum"


def test_unknown_plan_is_refused() -> None:
    """A plan other than nominal/optimum raises SettingsError naming it."""
    from timescale.studies.paper import paper_task

    with pytest.raises(SettingsError, match="plan"):
        run(dataclasses.replace(paper_task(), plan="fastest"))


# ---- the task's path through waypoints (issue 21, item 5) -------------------------------------
def _ur5_waypoints() -> np.ndarray:
    return np.array(
        [
            [0.0, -1.2, 1.0, -0.5, 0.3, 0.0],
            [0.6, -1.0, 0.8, -0.7, 0.5, 0.2],
            [1.0, -0.6, 1.2, -0.3, 0.1, 0.4],
            [1.4, -0.9, 0.6, -0.6, 0.4, -0.2],
        ]
    )


def test_task_path_is_the_public_faces_path_bit_for_bit() -> None:
    """Task(start, goal, via, path, max_deviation) and ``timescale run --via/--waypoints`` build
    the same path as ``BlendedPath.through`` / ``SplinePath.through`` of the public face with
    the arm's limits: the same packed arrays, bit for bit; the blend is the default with via
    points, each corner within its max_deviation (default 0.1 rad); 'line' with via points
    stops at every waypoint; without via points the task's path is the straight line."""
    from timescale import BlendedPath, SplinePath
    from timescale.cli import build_parser
    from timescale.cli.run import _task_from_args
    from timescale.experiment import DEFAULT_MAX_DEVIATION, task_path
    from timescale.model.catalogue import load_robot
    from timescale.plan.path import LinePath

    robot = load_robot("ur5", geometry=False)
    W = _ur5_waypoints()
    lim = {"lower": robot.q_lower, "upper": robot.q_upper, "joint_names": robot.joint_names}
    task = Task(robot, W[0], W[-1], via=W[1:-1])
    blend = task_path(task)
    ref = BlendedPath.through(W, DEFAULT_MAX_DEVIATION, **lim)
    assert blend.kind == "blend" and np.array_equal(blend.packed(), ref.packed())
    assert np.all(blend.corner_deviation <= DEFAULT_MAX_DEVIATION + 1e-12)
    assert np.max(blend.corner_deviation) > 0.5 * DEFAULT_MAX_DEVIATION  # the arcs are real
    spline = task_path(dataclasses.replace(task, path="spline"))
    assert np.array_equal(spline.packed(), SplinePath.through(W, **lim).packed())
    stops = task_path(dataclasses.replace(task, path="line", max_deviation=0.3))
    assert isinstance(stops, BlendedPath) and len(stops.rests) == W.shape[0] - 2
    assert np.max(np.abs(stops(np.array(stops.rests)) - W[1:-1])) < 1e-12
    line = task_path(Task(robot, W[0], W[-1], path="blend"))
    assert isinstance(line, LinePath)
    assert np.array_equal(line.a, LinePath.between(W[0], W[-1]).a)

    def q(row: np.ndarray) -> str:
        return ",".join(repr(float(x)) for x in row)

    via = ";".join(q(r) for r in W[1:-1])
    args = build_parser().parse_args(
        ["run", "ur5", "--start", q(W[0]), "--via", via, "--goal", q(W[-1])]
        + ["--max-deviation", "0.05,0"]
    )
    cli = task_path(_task_from_args(args))
    ref = BlendedPath.through(W, [0.05, 0.0], **lim)
    assert np.array_equal(cli.packed(), ref.packed()) and len(cli.rests) == 1


def test_task_path_without_via_points_allows_a_zero_length_motion() -> None:
    """goal = start without via points is the zero-length line (NOTES.md: it must work), while
    a via point equal to its neighbour is refused as a zero-length segment."""
    from timescale.exceptions import ConfigurationError
    from timescale.experiment import task_path
    from timescale.model.catalogue import load_robot

    robot = load_robot("ur5", geometry=False)
    q = _ur5_waypoints()[0]
    line = task_path(Task(robot, q, q))
    assert line.length == 0.0 and np.array_equal(line.start, q)
    with pytest.raises(ConfigurationError, match="waypoints 2 and 3: are the same"):
        task_path(Task(robot, q, q + 0.1, via=[q + 0.05, q + 0.05]))


def test_default_step_is_stable_where_an_inertia_collapses_on_the_line() -> None:
    """The default dt keeps RK4 stable for the closed loop's fastest mode along the whole line,
    checked against a dense reference (513 points): on gearbox_chain_5_seed2's matrix pair 0
    (seed 0) the base joint's inertia falls from 4.2 to 0.016 kg m^2 over a tenth of the line,
    which 5 points missed (the loop rate seen was 3.9e3 of 1.2e5 1/s: dt 12 × too coarse)."""
    from timescale.experiment import RK4_STABILITY, Task, loop_rate, setup
    from timescale.studies.bench.arms import _robot, draw_pairs

    name = "gearbox_chain_5_seed2"
    pair = next(p for p in draw_pairs(name, 3, 0, "loguniform") if p.draw == 0)
    robot = _robot(name)
    prepared = setup(Task(robot, np.array(pair.start), np.array(pair.goal)))
    g = prepared.gains
    viscous = Gains(g.kp, g.kv + np.maximum(robot.viscous, 0.0), g.kpc, g.kvc, g.alpha)
    dense = loop_rate(robot, prepared.plan.path, viscous, samples=513)
    assert loop_rate(robot, prepared.plan.path, viscous, samples=5) < 0.1 * dense  # the trap
    assert dense * prepared.dt <= RK4_STABILITY
