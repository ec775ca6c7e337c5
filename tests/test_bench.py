"""Tests of ``timescale bench`` (timescale.studies.bench): the table's columns and the physics of its rows.

One ``timescale bench --quick --json FILE`` run is shared by the module. Nothing here asserts a
time: the compute-cost numbers are checked for presence and sign only.
"""

from __future__ import annotations

import contextlib
import importlib.util
import io
import json
import math
import re
import sys
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

from timescale.cli import main
from timescale.cli.common import add_optimum, print_summary
from timescale.exceptions import InfeasibleError
from timescale.plan.path import LinePath
from timescale.studies import bench

QUALITY_KEYS = {
    "robot",
    "n",
    "motion",
    "start",
    "goal",
    "scheme",
    "model",
    "law",
    "optimum",
    "t_final",
    "time_to_goal",
    "time_to_goal_ratio",
    "peak_error",
    "final_error",
    "torque_violation",
}
COST_KEYS = {
    "robot",
    "n",
    "rnea_us",
    "aba_us",
    "dynamics_us",
    "dynamics_over_aba",
    "sim_eval_us",
    "sim_eval_over_aba",
    "planner_us",
    "toppra_ms",
    "toppra_over_planner",
    "optimum_ms",
    "schemes",
}
SCHEME_COST_KEYS = {"law_us", "law_over_rnea", "tick_us", "tick_over_rnea", "sim_rate"}
BANDS = ("0.01", "0.001", "0.0001")
HAS_TOPPRA = importlib.util.find_spec("toppra") is not None


def _run(argv: list[str]) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    return code, out.getvalue(), err.getvalue()


@pytest.fixture(scope="module")
def quick(tmp_path_factory: pytest.TempPathFactory) -> tuple[int, str, dict[str, Any]]:
    """(exit code, printed table, JSON document) of ``timescale bench --quick --json FILE``."""
    path = tmp_path_factory.mktemp("bench") / "bench.json"
    code, text, _ = _run(["bench", "--quick", "--json", str(path)])
    return code, text, json.loads(path.read_text())


def test_quick_bench_prints_every_table_and_writes_the_json(quick) -> None:
    """--quick exits 0, prints the quality table and the four cost tables with their targets,
    and writes a JSON document with machine, settings, targets, quality and cost."""
    code, text, doc = quick
    assert code == 0
    for heading in (
        "Motion quality",
        "Controller cost",
        "Plant dynamics",
        "Simulation speed",
        "Lockstep batch",
        "Planning the same task",
    ):
        assert heading in text
    for column in ("ttg 0.0001 (ratio)", "peak e", "τ viol", "dyn×ABA", "toppra/planner"):
        assert column in text
    for target in (
        "tracking ≤ 3×, Dahl–Nielsen ≤ 10×, time scaling ≤ 5×",
        "target ≤ 2.5×",
        "target ≥ 5 for time scaling",
        "target ≥ 10×",
        "target toppra/planner ≥ 100",
    ):
        assert target in text
    assert {"machine", "settings", "targets", "quality", "cost"} <= set(doc)
    assert doc["targets"] == {
        "tick_over_rnea": 5.0,
        "tick_over_rnea_tracking": 3.0,
        "tick_over_rnea_dahl_nielsen": 10.0,
        "dynamics_over_aba": 2.5,
        "toppra_over_planner": 100.0,
        "sim_rate": 5.0,
        "batch_speedup": 10.0,
    }
    assert {"cpu", "cores", "python", "pinocchio"} <= set(doc["machine"])


def test_quality_rows_cover_every_scheme_and_model_side_by_side(quick) -> None:
    """Each quick arm has a row per scheme; the paper's arm has every nominal model (diagonal,
    diagonal+gravity, full) with the paper's law, and arrival rows where timescale.control.arrival
    exists; every row carries the columns of the issue."""
    _, _, doc = quick
    rows = doc["quality"]
    assert {r["robot"] for r in rows} == set(bench.QUICK_QUALITY)
    for r in rows:
        assert QUALITY_KEYS <= set(r), r
        assert set(r["time_to_goal"]) == set(BANDS)
        assert set(r["time_to_goal_ratio"]) == set(BANDS)
    for arm in bench.QUICK_QUALITY:
        assert {r["scheme"] for r in rows if r["robot"] == arm} == set(bench.SCHEMES)
    paper = {
        (r["scheme"], r["model"]) for r in rows if r["robot"] == "paper" and r["law"] == "paper"
    }
    assert paper == {(s, m) for s in bench.SCHEMES for m in bench.MODELS}
    if bench._arrival_option() is not None:
        arrival = [r for r in rows if r["law"] != bench.PAPER_LAW]
        assert {r["model"] for r in arrival if r["robot"] == "paper"} == set(bench.MODELS)
        assert {r["scheme"] for r in arrival} == {"time_scaling"}


def test_no_scheme_reaches_the_goal_band_before_the_exact_model_optimum(quick) -> None:
    """Physics sanity: the optimum is the least time the true arm needs along the line under the
    torque limits, so no simulated scheme settles within 1e-4 rad of the goal before
    0.95 × that optimum (the 5 % allow for leaving the line)."""
    _, _, doc = quick
    checked = 0
    for r in doc["quality"]:
        t = r["time_to_goal"]["0.0001"]
        assert r["optimum"] is not None and r["optimum"] > 0
        if t is not None:
            assert t >= 0.95 * r["optimum"], r
            checked += 1
    assert checked > 0  # some scheme (full model, arrival) does reach the band


def test_narrower_goal_bands_are_reached_later(quick) -> None:
    """time_to_goal is the first time after which the arm stays in the band: a band inside
    another is entered no earlier (1e-2 ≤ 1e-3 ≤ 1e-4 rad), and never reaching a band means
    never reaching the narrower ones."""
    _, _, doc = quick
    for r in doc["quality"]:
        times = [r["time_to_goal"][b] for b in BANDS]
        for wide, narrow in zip(times, times[1:], strict=False):
            if wide is None:
                assert narrow is None, r
            elif narrow is not None:
                assert narrow >= wide, r


def test_ratio_is_time_to_goal_over_the_optimum(quick) -> None:
    """time_to_goal_ratio = time_to_goal / optimum duration, null where the band is never reached."""
    _, _, doc = quick
    for r in doc["quality"]:
        for b in BANDS:
            t, ratio = r["time_to_goal"][b], r["time_to_goal_ratio"][b]
            if t is None:
                assert ratio is None
            else:
                assert ratio == pytest.approx(t / r["optimum"], rel=1e-12)


def test_saturated_schemes_never_exceed_the_torque_limits(quick) -> None:
    """Every scheme applies the actuator saturation of eq. (2): no row reports an applied torque
    outside [τ^min, τ^max]."""
    _, _, doc = quick
    for r in doc["quality"]:
        assert r["torque_violation"] is False, r


def test_cost_rows_have_every_measurement_for_each_joint_count(quick) -> None:
    """The cost section has a row per quick robot with its joint count (paper 2, UR5 6), the
    bare RNEA/ABA costs, the ratios beside the targets, per-scheme law/tick/simulation speed, the
    same for ``timescale run``'s defaults (on the compiled path) and the planner next to toppra —
    all positive numbers (their size is not tested)."""
    _, _, doc = quick
    rows = {r["robot"]: r for r in doc["cost"]}
    assert set(rows) == set(bench.QUICK_COST)
    assert rows["paper"]["n"] == 2 and rows["ur5"]["n"] == 6
    for r in rows.values():
        assert COST_KEYS <= set(r), r
        for key in ("rnea_us", "aba_us", "dynamics_us", "dynamics_over_aba", "planner_us"):
            assert math.isfinite(r[key]) and r[key] > 0
        assert set(r["schemes"]) == set(bench.SCHEMES)
        for s in r["schemes"].values():
            assert SCHEME_COST_KEYS <= set(s)
            assert s["law_over_rnea"] > 0 and s["tick_over_rnea"] > 0
            assert s["sim_rate"] is not None and s["sim_rate"] > 0
        # timescale run's defaults beside the paper configuration, on the compiled path
        d = r["defaults"]
        assert d["model"] == "diagonal+gravity" and d["arrival"] == [
            "friction",
            "damping",
            "terminal",
        ]
        assert set(d["schemes"]) == set(bench.SCHEMES)
        for s in d["schemes"].values():
            assert s["sim_path"] == "lean"
            assert (
                s["sim_rate"] > 0 and s["tick_over_rnea"] > 0 and s["paper_over_defaults_cpu"] > 0
            )
        batch = r["batch"]
        assert {"size", "cell_rate", "single_rate", "speedup", "backend"} <= set(batch)
        assert batch["size"] == bench.BATCH and batch["backend"] in ("pool", "loop")
        assert batch["cell_rate"] > 0 and batch["single_rate"] > 0
        assert batch["speedup"] == pytest.approx(batch["cell_rate"] / batch["single_rate"])
        if HAS_TOPPRA:
            assert r["toppra_ms"] > 0 and r["toppra_over_planner"] > 0
        else:
            assert r["toppra_note"] == bench.TOPPRA_MISSING


def test_missing_toppra_is_reported_in_its_column(monkeypatch: pytest.MonkeyPatch) -> None:
    """Without toppra (an optional extra) the cost table says 'toppra not installed' in the
    toppra column instead of failing. (The lockstep batch of the row is cut from 64 runs to 2:
    it has nothing to do with toppra, and at 64 it made this the suite's slowest bench test.)"""
    from timescale.studies.bench import cost

    monkeypatch.setitem(sys.modules, "toppra", None)  # import toppra -> ImportError
    monkeypatch.setattr(cost, "BATCH", 2)
    code, text, _ = _run(["bench", "--quick", "--only", "cost", "--robots", "paper"])
    assert code == 0
    line = next(ln for ln in text.splitlines()[::-1] if ln.startswith("paper"))
    assert bench.TOPPRA_MISSING in line


def test_unknown_robot_is_a_one_line_error() -> None:
    """--robots with an unknown name exits 2 with one 'timescale: error:' line naming it."""
    code, out, err = _run(["bench", "--robots", "paper,nosuch"])
    assert code == 2
    assert err.count("\n") == 1 and "timescale: error:" in err and "nosuch" in err
    assert out == ""


def test_generated_chains_resolve_with_their_joint_count() -> None:
    """chainN names a generated serial chain of N joints for the cost section."""
    arm = bench.bench_arm("chain3")
    assert arm.cost_only
    robot = arm.load()
    assert robot.n == 3 and robot.is_serial
    start, goal = arm.motions[0]
    assert len(start) == len(goal) == 3


def test_uniform_chain_gains_bound_the_closed_loop_rate() -> None:
    """The chains' gains k_v = 2 ω μ with μ ≤ λ_min(M(q)) on the line keep every eigenvalue of
    M⁻¹ K_v at most 2ω = 80 1/s there (the RK4 step stays stable at dt = 1e-4 s)."""
    arm = bench.bench_arm("chain7")
    robot = arm.load()
    start, goal = (np.array(x) for x in arm.motions[0])
    gains = arm.gains(robot, start, goal)
    assert gains is not None
    for s in np.linspace(0.0, 1.0, 11):  # the points the gains were sized on
        M = robot.mass_matrix(start + s * (goal - start))
        lam = np.linalg.eigvals(np.linalg.solve(M, np.diag(gains.kv)))
        assert np.max(np.abs(lam)) <= 80.0 * (1 + 1e-9)


# ---- the summary's optimum (timescale run / paper) ---------------------------------------------
def _no_limits(monkeypatch: pytest.MonkeyPatch) -> None:
    """The fake report has no robot: the optimum (faked too) gets no task limits (patched where
    :func:`~timescale.experiment.runs.task_optimum` reads them)."""
    import timescale.experiment.runs

    monkeypatch.setattr(timescale.experiment.runs, "task_limits", lambda task: None)


def _fake_report() -> SimpleNamespace:
    path = LinePath.between(np.zeros(2), np.ones(2))  # add_optimum takes the line's branch
    block = {
        "time_to_goal": 0.6,
        "time_to_goal_at": {"0.01": 0.5, "0.001": 0.6, "0.0001": None},
        "goal_tol": 1e-3,
        "peak_error": [0.01, 0.001],
        "final_error": [1e-4, 1e-5],
        "max_abs_torque": [40.0, 3.0],
        "saturated_fraction": [0.0, 0.1],
    }
    summary = {
        "robot": "two_link",
        "joints": ["j1", "j2"],
        "goal": [1.0, 1.0],
        "model": "diagonal",
        "rate": None,
        "nominal_inertia": [2.0, 0.1],
        "plan": {"t_switch": 0.2, "t_final": 0.4, "sdd_min": -1.0, "sdd_max": 1.0},
        "torque_max": [45.0, 4.0],
        "torque_min": [-45.0, -4.0],
        "schemes": {"time_scaling": block},
    }
    return SimpleNamespace(
        task=SimpleNamespace(robot=None, start_velocity=None),
        plan=SimpleNamespace(path=path),
        summary=summary,
    )


def test_optimum_and_ratio_join_the_summary(monkeypatch: pytest.MonkeyPatch) -> None:
    """add_optimum writes "optimum": {"duration"} and time_to_goal_ratio = time_to_goal /
    duration per scheme; print_summary shows both."""
    import timescale.plan.optimum

    line = LinePath.between(np.zeros(2), np.ones(2))
    optimum = SimpleNamespace(
        duration=0.5, geometry=line, time_at=lambda s: np.where(np.asarray(s) > 1.0, 0.5, 0.0)
    )
    monkeypatch.setattr(timescale.plan.optimum, "time_optimal_line", lambda *a, **k: optimum)
    _no_limits(monkeypatch)
    report = _fake_report()
    add_optimum(report)
    assert report.summary["optimum"] == {"duration": 0.5, "waypoint_times": [0.0, 0.5]}
    assert report.summary["schemes"]["time_scaling"]["time_to_goal_ratio"] == pytest.approx(1.2)
    out = io.StringIO()
    print_summary(report.summary, file=out)
    assert "0.5000 s" in out.getvalue() and "1.200" in out.getvalue()


def test_summary_along_a_path_prints_the_deviation_and_the_waypoint_times(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Along a blend, print_summary names the path where it gives the optimum, and prints per
    scheme its max_path_deviation and when its reference passed each waypoint ("never" for
    None), then the optimum's times; along the line it prints neither line."""
    report = _fake_report()
    block = report.summary["schemes"]["time_scaling"]
    block.update(max_path_deviation=0.0123, waypoint_times=[0.0, 0.41, None])
    report.summary.update(
        path={"kind": "blend"}, optimum={"duration": 0.5, "waypoint_times": [0.0, 0.3, 0.5]}
    )
    block["time_to_goal_ratio"] = 1.2
    out = io.StringIO()
    print_summary(report.summary, file=out)
    text = out.getvalue()
    assert "exact-model optimum along the blend path: 0.5000 s" in text
    assert re.search(
        r"^time_scaling +max \|q − path\| 0.0123 rad; reference at the waypoints: "
        r"0.000, 0.410, never s$",
        text,
        re.M,
    )
    assert re.search(r"^optimum +at the waypoints: 0.000, 0.300, 0.500 s$", text, re.M)
    report.summary["path"] = {"kind": "line"}
    out = io.StringIO()
    print_summary(report.summary, file=out)
    assert "along the line" in out.getvalue() and "max |q − path|" not in out.getvalue()


def test_infeasible_optimum_is_recorded_as_null_with_a_note(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """When the exact-model optimum does not exist (InfeasibleError), the run is not failed:
    "optimum" is {"duration": null, "note": ...}, every ratio null, and the summary prints."""
    import timescale.plan.optimum

    def infeasible(*a: Any, **k: Any) -> None:
        raise InfeasibleError("joint2", 5.0, "cannot hold the arm")

    monkeypatch.setattr(timescale.plan.optimum, "time_optimal_line", infeasible)
    _no_limits(monkeypatch)
    report = _fake_report()
    add_optimum(report)
    opt = report.summary["optimum"]
    assert opt["duration"] is None and "joint2" in opt["note"]
    assert report.summary["schemes"]["time_scaling"]["time_to_goal_ratio"] is None
    json.dumps(report.summary)
    out = io.StringIO()
    print_summary(report.summary, file=out)
    assert "optimum along the line: none" in out.getvalue()


def test_format_bench_handles_empty_sections() -> None:
    """format_bench renders a document with empty sections (e.g. --only cost with no rows)."""
    doc = {
        "machine": bench.machine(),
        "settings": {"quick": True},
        "quality": [],
        "cost": [],
        "wall_seconds": 0.0,
    }
    assert "timescale bench --quick" in bench.format_bench(doc)


def test_bench_is_registered_in_the_cli() -> None:
    """'timescale bench --help' exists (registered by add_parser) and lists its options."""
    out = io.StringIO()
    with contextlib.redirect_stdout(out), pytest.raises(SystemExit) as exc:
        main(["bench", "--help"])
    assert exc.value.code == 0
    for option in ("--quick", "--json", "--robots", "--no-toppra", "--only"):
        assert option in out.getvalue()


def test_json_path_is_checked_before_any_work(tmp_path: Path) -> None:
    """A --json path in a missing folder fails at once with exit code 2."""
    code, _, err = _run(["bench", "--quick", "--json", str(tmp_path / "nope" / "b.json")])
    assert code == 2 and "nope" in err


def test_loop_section_measures_update_and_the_jittered_loop(quick) -> None:
    """The loop section of --quick: the cost of LoopController.update on UR5 beside one RNEA and
    the law's tick (positive, present: no time is asserted), the peak bytes of one update; the
    UR5 loop at the fixed period and, jittered (±20 %, 1 % missed), one seed: both arrive (the
    controller's state at the end), the jittered run missed ticks and saw a period above
    1.6 ms, and its peak error is within 10 % of the fixed run's (issue 22's criterion)."""
    _, text, doc = quick
    assert "Loop controller (LoopController.update" in text
    assert "Jittered loops on the Pinocchio plant" in text
    loop = doc["loop"]
    cost = loop["cost"]
    assert cost["robot"] == "ur5" and cost["n"] == 6
    for key in ("rnea_us", "update_us", "tick_us", "update_over_rnea", "update_over_tick"):
        assert cost[key] > 0, key
    assert cost["update_peak_bytes"] >= 0
    (row,) = loop["jitter_runs"]
    assert row["robot"] == "ur5"
    fixed, (jittered,) = row["fixed"], row["jittered"]
    assert fixed["arrived"] and jittered["arrived"] and jittered["verdict_unchanged"]
    assert fixed["missed_ticks"] == 0 and fixed["longest_period"] == pytest.approx(1e-3)
    assert jittered["missed_ticks"] > 0 and jittered["longest_period"] > 1.6e-3
    assert jittered["peak_ratio"] == pytest.approx(jittered["peak_error"] / fixed["peak_error"])
    assert abs(jittered["peak_ratio"] - 1) <= 0.10 and jittered["peak_within"]
    assert fixed["time_to_goal"] is not None and fixed["time_to_goal"] > fixed["t_final"]


def test_drive_loop_refuses_a_jitter_outside_its_range() -> None:
    """drive_loop's jitter and missed-tick probability must lie in [0, 1): one-line errors."""
    from timescale.exceptions import SettingsError
    from timescale.studies.bench.loop import drive_loop

    for kw in ({"jitter": 1.0}, {"jitter": -0.1}, {"missed": 1.5}):
        with pytest.raises(SettingsError, match="must be in \\[0, 1\\)"):
            drive_loop(None, None, np.zeros(2), 1.0, **kw)  # type: ignore[arg-type]


def test_loop_section_alone_refuses_arms_it_does_not_run() -> None:
    """--only loop with arms none of which the loop section runs on (a generated chain): exit
    2 and one line naming the arms it runs on, before any work."""
    code, out, err = _run(["bench", "--only", "loop", "--robots", "chain20"])
    assert code == 2 and out == ""
    assert err.strip().splitlines() == [
        "timescale: error: --robots: the loop section runs on paper, ur5, panda (got chain20)"
    ]
