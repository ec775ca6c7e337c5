"""Tests of the arm matrix along paths (``timescale bench --arms --via K``,
timescale.studies.bench.arms_via), as fast cases; the full matrix is a benchmark, run by hand.

- the via points are seeded (by the seed, the arm and the pair's draw alone), K per pair,
  inside each joint's range less the margin, between the line matrix's own start and goal;
- each blended corner lies within its max_deviation of its waypoint, by the path's summary
  and by the waypoint's distance to the path measured on the path itself;
- the plan layer's durations: the optimum along the stops is the sum of the straight
  segments' optima (each rest to rest), and the optimum agrees with toppra on the same path;
- the time the optimum enters the goal band along a path, against the bang-bang closed form;
- K = 0 is the line matrix, row for row;
- the command line: ``--via`` alone means 3, bad values are one-line errors;
- a small arm along a path through two via points arrives within the path and the limits.
"""

from __future__ import annotations

import contextlib
import importlib.util
import io
import math
from typing import Any

import numpy as np
import pytest

from timescale.cli import build_parser, main
from timescale.plan.path import BlendedPath
from timescale.studies.bench import arms_via
from timescale.studies.bench.arms import _box, _robot, chain_names, draw_pairs

HAS_TOPPRA = importlib.util.find_spec("toppra") is not None
#: a generated 3-joint arm: every pair feasible (assumption (3) holds on its whole box)
SMALL = chain_names(1, 0)[0]


def _inside(q: np.ndarray, lo: np.ndarray, hi: np.ndarray, margin: float) -> bool:
    span = hi - lo
    return bool(np.all(q >= lo + margin * span - 1e-12) and np.all(q <= hi - margin * span + 1e-12))


@pytest.mark.parametrize("name", [SMALL, "two_link_direct_drive"])
def test_via_points_are_seeded_and_inside_the_limits_less_the_margin(name: str) -> None:
    """draw_via_pairs: the same seed gives the same via points, another seed others; each
    pair the line matrix keeps has K of them, inside [q_lower + m Δ, q_upper − m Δ] (m = 0.2, Δ the range),
    between the line matrix's own start and goal (K = 0: the line matrix's pairs themselves);
    a pair's via points do not change when fewer pairs are drawn; a refused pair carries the
    one-line assumption (3) error."""
    lo, hi = _box(_robot(name))
    pairs = arms_via.draw_via_pairs(name, 3, 3, seed=0)
    assert pairs == arms_via.draw_via_pairs(name, 3, 3, seed=0)
    assert [p.via for p in pairs] != [p.via for p in arms_via.draw_via_pairs(name, 3, 3, seed=1)]
    line = draw_pairs(name, 3, seed=0, draw="loguniform")
    assert arms_via.draw_via_pairs(name, 3, 0, seed=0) == line
    assert [(p.draw, p.start, p.goal) for p in pairs] == [(p.draw, p.start, p.goal) for p in line]
    fewer = arms_via.draw_via_pairs(name, 1, 3, seed=0)
    assert fewer[0].via == pairs[0].via
    for p, q_line in zip(pairs, line, strict=True):
        if q_line.refused is not None:  # refused by the line matrix: as it was, no via points
            assert p == q_line
            continue
        assert len(p.via) == 3
        for q in p.via:
            assert _inside(np.array(q), lo, hi, arms_via.VIA_MARGIN), (p, q)
        if p.refused is not None:
            assert "assumption (3)" in p.refused
    if name == SMALL:
        assert all(p.refused is None for p in pairs)


def _record(name: str = SMALL, via: int = 3) -> dict[str, Any]:
    pair = next(p for p in arms_via.draw_via_pairs(name, 1, via, seed=0) if p.refused is None)
    return arms_via.plan_pair(pair)


def test_each_blended_corner_lies_within_max_deviation_of_its_waypoint() -> None:
    """plan_pair's corners on a seeded 3-via pair: each deviation (the path's closed form
    ℓ tan(α/4)) is ≤ max_deviation + 1e-9, and it is the waypoint's distance to the path,
    measured on the path itself: within 1e-9 of JointPath.closest, and within 1e-6 above the
    least distance to 200001 points spread along the path (a sampled minimum cannot be
    below the true one)."""
    rec = _record()
    path = arms_via.pair_paths(arms_via.draw_via_pairs(SMALL, 1, 3, seed=0)[0])["blend"]
    assert isinstance(path, BlendedPath)
    dense = path(np.linspace(path.s0, path.sf, 200001))
    W = np.array(rec["waypoints"])
    assert len(rec["corners"]) == 3
    for c in rec["corners"]:
        assert not c["stop"]
        assert c["max_deviation"] == pytest.approx(0.1)
        assert c["deviation"] <= c["max_deviation"] + 1e-9
        assert c["closest"] == pytest.approx(c["deviation"], abs=1e-9)
        sampled = float(np.min(np.linalg.norm(dense - W[c["waypoint"] - 1], axis=1)))
        assert c["deviation"] <= sampled + 1e-12 and sampled <= c["deviation"] + 1e-6
    assert rec["corner_excess"] == max(c["deviation"] - c["max_deviation"] for c in rec["corners"])


def test_stopping_at_every_waypoint_takes_the_sum_of_the_segments_optima() -> None:
    """The plan layer's optimum along the stops (max_deviation = 0: each segment from rest to
    rest) is the sum of time_optimal_line's optima of the straight segments between the
    waypoints (the line's own code), within 1e-4 relative; the blend's saving is 1 − blend /
    stops of the recorded durations."""
    from timescale.experiment import task_limits
    from timescale.plan.optimum import time_optimal_line
    from timescale.studies.bench.arms import pair_task

    pair = arms_via.draw_via_pairs(SMALL, 1, 3, seed=0)[0]
    rec = arms_via.plan_pair(pair)
    robot = _robot(SMALL)
    limits = task_limits(pair_task(pair, "defaults", ("time_scaling",)))
    W = np.array(rec["waypoints"])
    legs = sum(
        time_optimal_line(robot, W[k], W[k + 1], limits=limits).duration for k in range(len(W) - 1)
    )
    stops = rec["durations"]["stops"]["optimum"]
    assert stops == pytest.approx(legs, rel=1e-4)
    for planner in ("nominal", "optimum"):
        d = rec["durations"]
        assert rec["saving"][planner] == pytest.approx(
            1.0 - d["blend"][planner] / d["stops"][planner], rel=1e-12
        )


@pytest.mark.skipif(not HAS_TOPPRA, reason="toppra not installed")
def test_the_optimum_agrees_with_toppra_on_both_paths() -> None:
    """The planners' cost on the same path objects, the arm without viscous friction: the
    optimum and toppra (an independent solver) agree within 0.5 % along the blend and along
    the stops (issue 21, item 3), and each planner has a positive CPU time."""
    rec = _record()
    for kind in arms_via.PATH_KINDS:
        opt, top = rec["cost"][kind]["optimum"][0], rec["cost"][kind]["toppra"][0]
        assert abs(opt / top - 1.0) <= 5e-3, (kind, opt, top)
        assert rec["optimum_vs_toppra"][kind] == pytest.approx(opt / top - 1.0)
        assert all(rec["cost"][kind][k][1] > 0 for k in ("nominal", "optimum", "toppra"))
    assert rec["errors"] == []


def test_the_optimum_enters_the_band_along_a_path_as_the_bang_bang_closed_form() -> None:
    """optimum_at_band along a path (the general branch, on the path itself): the nominal
    plan (no gravity or friction, |τ_i| ≤ (45, 4) N m, m̂ = (2, 0.1)) along a BlendedPath from
    0 to (π/4, π/4): s is the arc length, q′ = (1, 1)/√2, so s̈ ≤ A = min_i τ_i √2 / m̂_i and
    t_f = 2 √(L/A), L = π √2 / 4; the arm is within δ of the goal once s_f − s ≤ δ √2, from
    t_f − √(2 δ √2 / A)."""
    from timescale.plan.limits import Limits
    from timescale.plan.line_plan import plan_path
    from timescale.plan.optimum import optimum_at_band

    goal = np.full(2, math.pi / 4)
    path = BlendedPath.through(np.array([np.zeros(2), goal]), 0.1)
    m_hat = np.array([2.0, 0.1])
    tmax = np.array([45.0, 4.0])
    limits = Limits(
        torque_min=-tmax,
        torque_max=tmax,
        velocity_max=np.full(2, np.inf),
        accel_max=np.full(2, np.inf),
    )
    plan = plan_path(path, m_hat, limits, grid=4000)
    accel = float(np.min(tmax * math.sqrt(2.0) / m_hat))
    t_f = 2.0 * math.sqrt(path.length / accel)
    assert plan.along is path and plan.duration == pytest.approx(t_f, rel=1e-4)
    for band in (1e-3, 1e-2):
        expected = t_f - math.sqrt(2.0 * band * math.sqrt(2.0) / accel)
        assert optimum_at_band(plan, band) == pytest.approx(expected, rel=1e-4), band
    assert optimum_at_band(plan, 1.0) == 0.0


def _without_times(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    return [{k: v for k, v in r.items() if k != "seconds"} for r in rows]


def test_no_via_points_is_the_line_matrix_row_for_row() -> None:
    """run_via_matrix with K = 0 on the paper's arm (one log-uniform pair, time scaling, the
    defaults) gives the line matrix's rows (run_matrix), every value equal but the wall time,
    and the same per-scheme summary; its plan record has no corners and saves nothing."""
    from timescale.studies.bench.arms import run_matrix

    options: dict[str, Any] = dict(
        pairs=1, seed=[0], configs=("defaults",), schemes=("time_scaling",), workers=1
    )
    line = run_matrix(["two_link_direct_drive"], **options)
    via = arms_via.run_via_matrix(["two_link_direct_drive"], via=0, **options)
    assert line["rows"] and "error" not in line["rows"][0]
    assert _without_times(via["rows"]) == _without_times(line["rows"])
    assert via["summary"]["by_scheme"] == line["summary"]["by_scheme"]
    (plan,) = via["plans"]
    assert plan["corners"] == [] and plan["saving"]["optimum"] == 0.0
    assert "Arm matrix along paths" in arms_via.format_via_matrix(via)


def test_no_configuration_runs_the_plan_layer_alone_and_counts_every_pair() -> None:
    """run_via_matrix with no configuration (``--configs ''``): no rows, one plan record per
    feasible pair, and each summary (all arms, and each group) counts the plans of its own
    arms: as many savings as pairs, three corners per pair."""
    doc = arms_via.run_via_matrix(["two_link_direct_drive"], via=3, pairs=2, configs=(), chains=1)
    assert doc["rows"] == []
    plans = doc["plans"]
    feasible = len(plans)
    assert feasible == sum(1 for p in plans if p["via"] == 3) >= 2
    summary = doc["summary"]
    assert summary["saving"]["optimum"]["n"] == feasible
    assert summary["corners"]["count"] == 3 * feasible
    for group, block in summary["groups"].items():
        mine = [p for p in plans if p["group"] == group]
        assert mine and block["corners"]["count"] == 3 * len(mine), group


def test_via_alone_means_three_and_bad_values_are_one_line_errors() -> None:
    """``--via`` with no value is K = 3, ``--via 5`` is 5, no ``--via`` is the line matrix
    (None); a negative K, or --via without --arms: exit 2 with one line naming --via, before
    any run."""
    parser = build_parser()
    assert parser.parse_args(["bench", "--arms", "--via"]).via == arms_via.DEFAULT_VIA == 3
    assert parser.parse_args(["bench", "--arms", "--via", "5"]).via == 5
    assert parser.parse_args(["bench", "--arms"]).via is None
    for bad in (["--arms", "--via", "-1"], ["--via", "2"]):
        err = io.StringIO()
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
            code = main(["bench", "--robots", "two_link_direct_drive", *bad])
        assert code == 2, bad
        assert err.getvalue().count("\n") == 1 and "--via" in err.getvalue(), err.getvalue()


@pytest.fixture(scope="module")
def small_run() -> dict[str, Any]:
    """run_via_matrix with K = 2 on one pair of a 3-joint generated arm (``timescale bench
    --arms --via 2 --chains 1`` without the named arms), time scaling, the defaults and the
    best options (about 11 s of CPU)."""
    return arms_via.run_via_matrix(
        [], via=2, pairs=1, chains=1, schemes=("time_scaling",), workers=1
    )


def test_a_small_arm_follows_its_path_through_two_via_points(small_run: dict[str, Any]) -> None:
    """The small run along a blended path through two via points: every run arrives, with no
    torque beyond a limit; the defaults' reference stays within the velocity limits
    (1 + 1e-9); the true arm stays within 1e-2 rad (defaults) and 2e-3 rad (best) of the
    path, and does not reach the band
    before 0.95 × the exact optimum along the same path; the document has the plans and the
    targets of the path, and prints them."""
    doc = small_run
    rows = doc["rows"]
    assert {(r["robot"], r["config"]) for r in rows} == {(SMALL, "defaults"), (SMALL, "best")}
    for r in rows:
        assert "error" not in r, r
        assert r["arrived"] is True, r["verdict"]
        assert r["torque_ratio"] <= 1 + 1e-9
        if r["config"] == "defaults":
            assert r["max_reference_velocity_ratio"] <= 1 + 1e-9
        limit = 2e-3 if r["config"] == "best" else 1e-2
        assert r["max_path_deviation"] <= limit, r
        assert r["ratio"] >= 0.95
    assert len(doc["plans"]) == 1 and len(doc["plans"][0]["corners"]) == 2
    targets = doc["summary"]["targets"]
    assert "every corner: deviation − max_deviation [rad]" in targets
    text = arms_via.format_via_matrix(doc)
    for key in targets:
        assert key in text


def test_the_best_options_reference_stays_within_the_velocity_limits(
    small_run: dict[str, Any],
) -> None:
    """The small run with the best options (``--model full --plan optimum``): time scaling's
    reference within the velocity limits (1 + 1e-9), issue 21's target on every run. (A RK4
    step across the path's break at s = 7.0211, where a segment meets an arc, took it to
    1 + 1.3e-4 before the simulator split such steps where σ crosses: sim.common.PathBreaks.)"""
    (best,) = [r for r in small_run["rows"] if r["config"] == "best"]
    assert best["max_reference_velocity_ratio"] <= 1 + 1e-9
