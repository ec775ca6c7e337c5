"""Tests of simulation results (timescale.sim.result): the metrics on hand-built series whose answers
are known by construction, time_to_goal semantics, and saving to .npz/.csv/.json — round trips,
atomicity (a failing writer leaves nothing behind) and the errors for unwritable places."""

from __future__ import annotations

import csv
import json
import math
import os
from pathlib import Path
from typing import IO, Any

import numpy as np
import pytest

from timescale.exceptions import OutputError
from timescale.sim.result import (
    GOAL_TOLERANCES,
    SimulationResult,
    atomic_write,
    check_writable,
    save_csv,
    save_json,
    save_npz,
    to_jsonable,
)

T = np.array([0.0, 0.1, 0.2, 0.3, 0.4, 0.5])
#: distance of joint 1 to the goal (joint 2 is always 1e-4 away)
DIST = np.array([1.0, 0.5, 0.0005, 0.002, 0.0009, 0.0001])


def synthetic(
    scheme: str = "time_scaling",
    dist: np.ndarray = DIST,
    t_final: float = 0.25,
) -> SimulationResult:
    """A two-joint result built by hand: goal (1, 2); joint 1 at 1 − dist, joint 2 at 2 − 1e-4;
    q_ref = q + (0.01 k, −0.02 k) for sample k; one clipped torque sample on joint 2."""
    m = T.size
    goal = np.array([1.0, 2.0])
    q = np.column_stack([goal[0] - dist, np.full(m, goal[1] - 1e-4)])
    k = np.arange(m, dtype=float)
    q_ref = q + np.column_stack([0.01 * k, -0.02 * k])
    tau = np.column_stack([np.linspace(-3.0, 5.0, m), np.full(m, 0.5)])
    tau_cmd = tau.copy()
    tau_cmd[2, 1] = 7.0  # clipped once, to the 0.5 sent
    scale = (
        np.array([1.0, 0.9, 0.8, 0.95, 1.0, 1.0])
        if scheme == "time_scaling"
        else np.full(m, np.nan)
    )
    return SimulationResult(
        scheme=scheme,
        joint_names=("j1", "j2"),
        t=T.copy(),
        q=q,
        v=np.zeros((m, 2)),
        tau_cmd=tau_cmd,
        tau=tau,
        q_ref=q_ref,
        v_ref=np.zeros((m, 2)),
        path_parameter=np.linspace(1.0, 2.0, m),
        scale=scale,
        empty=np.array([False, False, True, False, False, False]),
        start=np.array([0.0, 0.0]),
        goal=goal,
        torque_min=np.array([-10.0, -1.0]),
        torque_max=np.array([10.0, 1.0]),
        t_final=t_final,
        dt=0.1,
        rate=None,
    )


# ---- time_to_goal -----------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("tol", "expected"),
    [
        (1e-3, 0.4),  # last outside sample is t = 0.3 (0.002): arrived at the next, 0.4
        (3e-3, 0.2),  # inside from t = 0.2 on
        (0.5, 0.1),  # exactly 0.5 away at t = 0.1 (exact in binary): ≤ tol counts as inside
        (0.6, 0.1),
        (10.0, 0.0),  # always inside: the first sample
        (1e-5, None),  # still outside at the end: never arrived
    ],
)
def test_time_to_goal_is_first_time_after_which_it_stays_inside(
    tol: float, expected: float | None
) -> None:
    """time_to_goal(tol) = the earliest sample time from which max_i |q_goal,i − q_i| ≤ tol holds
    until the end; None when the last sample is outside. Joint 2 (1e-4 away) only matters for
    tolerances below 1e-4."""
    assert synthetic().time_to_goal(tol) == expected


def test_time_to_goal_uses_the_worst_joint() -> None:
    """With joint 1 exactly at the goal from t = 0.2, joint 2's constant 1e-4 offset decides:
    inside for tol ≥ 1e-4 (from 0.2), never for tol < 1e-4."""
    r = synthetic(dist=np.array([1.0, 0.5, 0.0, 0.0, 0.0, 0.0]))
    assert r.time_to_goal(2e-4) == 0.2
    assert r.time_to_goal(5e-5) is None


# ---- metrics -----------------------------------------------------------------------------------
def test_metrics_on_hand_built_series() -> None:
    """Every metric against its value by construction: peak |e| = (0.05, 0.10) at the last sample,
    planned (t ≤ t_f = 0.25) (0.02, 0.04); final error; max |τ| = (5, 0.5); saturated fraction
    1/6 on joint 2 only; duration 0.5 s; c_min 0.8 and c_final 1 for time scaling."""
    m = synthetic().metrics(goal_tol=1e-3)
    np.testing.assert_allclose(m["peak_error"], [0.05, 0.10], rtol=1e-12)
    np.testing.assert_allclose(m["peak_error_planned"], [0.02, 0.04], rtol=1e-12)
    np.testing.assert_allclose(m["final_error"], [1e-4, 1e-4], rtol=1e-9)
    assert m["time_to_goal"] == 0.4
    assert m["goal_tol"] == 1e-3
    assert set(m["time_to_goal_at"]) == {f"{t:g}" for t in GOAL_TOLERANCES}
    assert m["time_to_goal_at"]["0.001"] == 0.4
    assert m["time_to_goal_at"]["0.0001"] == 0.5
    np.testing.assert_allclose(m["max_abs_torque"], [5.0, 0.5])
    np.testing.assert_allclose(m["saturated_fraction"], [0.0, 1 / 6])
    assert m["torque_violation"] is False
    assert m["empty_interval_fraction"] == pytest.approx(1 / 6)
    assert m["duration"] == pytest.approx(0.5)
    assert m["c_min"] == 0.8
    assert m["c_final"] == 1.0
    json.dumps(m)  # plain JSON types


def test_metrics_flag_violations_and_omit_c_for_other_schemes() -> None:
    """A logged torque past a limit sets torque_violation; c_min only exists for time scaling."""
    r = synthetic(scheme="tracking")
    m = r.metrics()
    assert "c_min" not in m and "c_final" not in m
    r.tau[0, 0] = 10.5
    assert r.metrics()["torque_violation"] is True


# ---- saving ------------------------------------------------------------------------------------
def _results() -> dict[str, SimulationResult]:
    return {"tracking": synthetic("tracking"), "time_scaling": synthetic("time_scaling")}


def test_save_npz_round_trip(tmp_path: Path) -> None:
    """Every series comes back bit-for-bit under ``<scheme>/<series>``."""
    results = _results()
    out = save_npz(results, tmp_path / "runs.npz")
    with np.load(out) as data:
        for name, r in results.items():
            for key, arr in r.arrays().items():
                np.testing.assert_array_equal(data[f"{name}/{key}"], arr)
        assert list(data[f"{name}/joint_names"]) == ["j1", "j2"]


def test_save_csv_round_trip(tmp_path: Path) -> None:
    """One row per (scheme, sample) with the header of csv_columns; values to 10 digits; NaN
    scale c(t) of the non-time-scaling schemes reads back as NaN; the series are named as in
    the .npz ('scale', not 'c')."""
    results = _results()
    out = save_csv(results, tmp_path / "runs.csv")
    with open(out, newline="") as fh:
        rows = list(csv.reader(fh))
    header, body = rows[0], rows[1:]
    names, _ = results["tracking"].csv_columns()
    assert header == ["scheme", *names]
    assert "q[j1]" in header and "scale" in header and "c" not in header
    assert len(body) == 2 * T.size
    for name, r in results.items():
        mine = np.array([[float(x) for x in row[1:]] for row in body if row[0] == name])
        np.testing.assert_allclose(mine, r.csv_columns()[1], rtol=1e-9, atol=1e-15)
    c_col = header.index("scale")
    assert all(math.isnan(float(row[c_col])) for row in body if row[0] == "tracking")


def test_save_json_round_trip_with_numpy_and_nan(tmp_path: Path) -> None:
    """numpy scalars and arrays become plain JSON; NaN and inf become null; nesting is kept."""
    summary = {
        "a": np.float64(1.5),
        "b": np.arange(3),
        "c": [math.nan, math.inf, 2.0],
        "d": {"e": (np.int64(4), np.bool_(True))},
    }
    out = save_json(summary, tmp_path / "summary.json")
    back = json.loads(out.read_text())
    assert back == {"a": 1.5, "b": [0, 1, 2], "c": [None, None, 2.0], "d": {"e": [4, True]}}
    assert back == to_jsonable(summary)


def _leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


def test_failing_writer_leaves_no_file_and_keeps_the_old_one(tmp_path: Path) -> None:
    """atomic_write: a writer that raises after writing half leaves no new file, no temporary
    file, and an existing target untouched; the writer's error propagates."""

    def half_then_fail(fh: IO[bytes]) -> None:
        fh.write(b"half")
        raise RuntimeError("disk on fire")

    with pytest.raises(RuntimeError, match="disk on fire"):
        atomic_write(tmp_path / "new.json", half_then_fail)
    assert _leftovers(tmp_path) == []
    old = tmp_path / "old.json"
    old.write_text("previous")
    with pytest.raises(RuntimeError):
        atomic_write(old, half_then_fail)
    assert old.read_text() == "previous"
    assert _leftovers(tmp_path) == ["old.json"]


def test_successful_write_replaces_the_file(tmp_path: Path) -> None:
    """A good writer replaces the target's contents and leaves nothing else."""
    target = tmp_path / "x.bin"
    target.write_bytes(b"old")
    atomic_write(target, lambda fh: fh.write(b"new"))
    assert target.read_bytes() == b"new"
    assert _leftovers(tmp_path) == ["x.bin"]


def test_saved_file_has_the_permissions_of_a_plain_open(tmp_path: Path) -> None:
    """The atomic write does not make results private: the saved file gets the same mode as a
    file created by open() in the same folder (0o666 less the umask)."""
    plain = tmp_path / "plain.txt"
    plain.write_text("x")
    out = save_json({"a": 1}, tmp_path / "summary.json")
    assert (out.stat().st_mode & 0o777) == (plain.stat().st_mode & 0o777)


@pytest.mark.parametrize("saver", ["npz", "csv", "json"])
def test_missing_folder_raises_output_error(tmp_path: Path, saver: str) -> None:
    """Saving into a folder that does not exist raises OutputError naming the path."""
    target = tmp_path / "nope" / f"out.{saver}"
    with pytest.raises(OutputError, match="nope"):
        if saver == "npz":
            save_npz(_results(), target)
        elif saver == "csv":
            save_csv(_results(), target)
        else:
            save_json({"a": 1}, target)
    assert not (tmp_path / "nope").exists()


def test_check_writable(tmp_path: Path) -> None:
    """check_writable: fine for a new file in an existing folder; OutputError for a missing
    folder and for a directory as target."""
    assert check_writable(tmp_path / "a.json") == tmp_path / "a.json"
    with pytest.raises(OutputError, match="does not exist"):
        check_writable(tmp_path / "missing" / "a.json")
    with pytest.raises(OutputError, match="directory"):
        check_writable(tmp_path)
    assert list(tmp_path.iterdir()) == []  # the check's own files are gone again


@pytest.mark.skipif(not Path("/proc/self").is_dir(), reason="needs Linux's /proc")
def test_check_writable_creates_the_file_itself() -> None:
    """/proc takes no new file although its folder passes os.access for root: the check creates
    the file itself, so it fails there before any work; a device (/dev/null) is refused too,
    since the atomic rename would replace it."""
    with pytest.raises(OutputError, match=r"'/proc/x\.json': cannot create it"):
        check_writable("/proc/x.json")
    with pytest.raises(OutputError, match="not a regular file"):
        check_writable("/dev/null")


def test_check_writable_checks_the_extension(tmp_path: Path) -> None:
    """With suffixes, a file name of another extension is refused (any case accepted)."""
    assert check_writable(tmp_path / "a.HTML", (".html",)) == tmp_path / "a.HTML"
    with pytest.raises(OutputError, match=r"expected a \.html file name, not '\.txt'"):
        check_writable(tmp_path / "a.txt", (".html",))


def test_check_writable_read_only_folder(tmp_path: Path) -> None:
    """A read-only folder raises OutputError (skipped where permissions do not apply, e.g. root)."""
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        if os.access(ro, os.W_OK):
            pytest.skip("running with permissions that ignore read-only folders (root)")
        with pytest.raises(OutputError, match="cannot create it"):
            check_writable(ro / "a.json")
    finally:
        ro.chmod(0o700)


def test_velocity_ratios_against_the_limits_by_hand() -> None:
    """max_velocity_ratio and max_reference_velocity_ratio are max_t,i |q̇_i|/v_i of the true
    arm and of the reference, over the joints that have a limit (v = (2, inf): joint 2 counts
    for nothing); without any limit both are None; velocity_max defaults to inf and is saved."""
    import dataclasses

    base = synthetic("time_scaling")
    m = base.t.size
    v = np.zeros((m, 2))
    v[3] = [-1.5, 40.0]
    v_ref = np.zeros((m, 2))
    v_ref[2] = [2.0, -99.0]
    r = dataclasses.replace(base, v=v, v_ref=v_ref, velocity_max=np.array([2.0, np.inf]))
    block = r.metrics()
    assert block["max_velocity_ratio"] == 0.75
    assert block["max_reference_velocity_ratio"] == 1.0
    assert block["peak_velocity"] == [1.5, 40.0]
    np.testing.assert_array_equal(r.arrays()["velocity_max"], [2.0, np.inf])
    unlimited = dataclasses.replace(base, v=v, v_ref=v_ref)
    np.testing.assert_array_equal(unlimited.velocity_max, [np.inf, np.inf])
    assert unlimited.metrics()["max_velocity_ratio"] is None
    assert unlimited.metrics()["max_reference_velocity_ratio"] is None


# ---- along the geometric path: max_path_deviation, waypoint times ----------------------------
#: a 3-joint path through four waypoints, two blended corners (δ = 0.1, 0.05 rad) and one stop
WAYPOINTS = np.array([[0.0, 0.0, 0.0], [1.0, 0.2, -0.3], [1.2, 1.0, 0.1], [0.4, 1.3, 0.9]])


def _blend(deviation: Any = (0.1, 0.05)) -> Any:
    from timescale.plan.path import BlendedPath

    return BlendedPath.through(WAYPOINTS, deviation)


def _brute_distance(path: Any, q: np.ndarray, nodes: int = 400_001) -> np.ndarray:
    """min over a dense grid of s of |q_j − q_d(s)|: the reference distance (its error is the
    grid's, ≤ h |q′| / 2 with h = length / nodes)."""
    grid = path(np.linspace(path.s0, path.sf, nodes))
    return np.array([np.min(np.linalg.norm(grid - x, axis=1)) for x in q])


def _along(path: Any, s: np.ndarray, q: np.ndarray | None = None) -> SimulationResult:
    """A result whose reference runs along ``path`` at path parameters ``s`` (shape (m,)) over
    t = 0, 1e-3, … [s], the arm at ``q`` (default: on the path, at the reference)."""
    m = s.size
    q_ref = path(s)
    arm = q_ref.copy() if q is None else q
    n = q_ref.shape[1]
    return SimulationResult(
        scheme="tracking",
        joint_names=tuple(f"j{i + 1}" for i in range(n)),
        t=np.arange(m) * 1e-3,
        q=arm,
        v=np.zeros((m, n)),
        tau_cmd=np.zeros((m, n)),
        tau=np.zeros((m, n)),
        q_ref=q_ref,
        v_ref=np.zeros((m, n)),
        path_parameter=s,
        scale=np.full(m, np.nan),
        empty=np.zeros(m, bool),
        start=path.start,
        goal=path.goal,
        torque_min=np.full(n, -1.0),
        torque_max=np.full(n, 1.0),
        t_final=(m - 1) * 1e-3,
        dt=1e-3,
        rate=None,
    )


def test_max_path_deviation_matches_a_brute_force_distance() -> None:
    """max_path_deviation of states near a blended path (random offsets of 0.01–0.2 rad, near
    the arcs, the corners and the ends) is the largest distance to a dense grid of the path,
    within the grid's resolution; each state's distance too."""
    from timescale.sim.result import max_path_deviation

    path = _blend()
    rng = np.random.default_rng(3)
    s = np.r_[path.s0, path.corner_s[1:-1], rng.uniform(path.s0, path.sf, 9), path.sf]
    q = path(s) + rng.normal(size=(s.size, 3)) * rng.uniform(0.01, 0.2, (s.size, 1))
    brute = _brute_distance(path, q)
    h = path.length / 400_000
    assert np.allclose(path.closest(q)[1], brute, atol=h)
    assert max_path_deviation(q, path) == pytest.approx(float(brute.max()), abs=h)


def test_max_path_deviation_of_states_on_the_path_is_zero() -> None:
    """States exactly on the path (at its corners' arcs, its rest point, its ends) are at
    distance 0 (to rounding), on a blend with a stop and on the straight line."""
    from timescale.plan.path import LinePath
    from timescale.sim.result import max_path_deviation

    for path in (_blend((0.1, 0.0)), LinePath.between(WAYPOINTS[0], WAYPOINTS[-1])):
        s = np.linspace(path.s0, path.sf, 2001)
        assert max_path_deviation(path(s), path) <= 1e-12


def test_max_path_deviation_is_a_known_offset() -> None:
    """A state pushed by δ off the path along a normal is δ away: off the line by δ n (n ⊥ the
    line), and off a blend's arc by δ radially outwards, (r + δ)/r (q − c) + c (the arc's
    closest point to it is on the same radius, the segments are farther)."""
    from timescale.plan.path import LinePath
    from timescale.sim.result import max_path_deviation

    line = LinePath.between(WAYPOINTS[0], WAYPOINTS[-1])
    a = line.a / np.linalg.norm(line.a)
    normal = np.cross(a, [0.0, 0.0, 1.0])
    normal /= np.linalg.norm(normal)
    s = np.linspace(line.s0 + 0.1, line.sf - 0.1, 50)
    for delta in (1e-4, 0.03):
        assert max_path_deviation(line(s) + delta * normal, line) == pytest.approx(delta, rel=1e-9)
    path = _blend()
    k = int(np.flatnonzero(np.isfinite(path.radius))[0])  # the first arc
    r, c = path.radius[k], path.origin[k]
    on = path(np.linspace(path.bounds[k], path.bounds[k + 1], 21))
    delta = 0.2 * r
    off = c + (on - c) * (r + delta) / r
    assert max_path_deviation(off, path) == pytest.approx(delta, rel=1e-9)


def test_max_path_deviation_prunes_without_changing_the_answer() -> None:
    """The Lipschitz pruning of max_path_deviation gives the largest of every state's own
    closest() distance, on a run-like trace of 5000 states wobbling about the blend."""
    from timescale.sim.result import max_path_deviation

    path = _blend()
    s = np.linspace(path.s0, path.sf, 5000)
    wobble = 0.02 * np.sin(np.linspace(0.0, 40.0, s.size))[:, None] * np.array([1.0, -0.5, 0.3])
    q = path(s) + wobble
    every = np.concatenate([path.closest(q[j : j + 500])[1] for j in range(0, s.size, 500)])
    assert max_path_deviation(q, path) == pytest.approx(float(every.max()), rel=1e-12)
    assert max_path_deviation(q[:1], path) == pytest.approx(float(every[0]), rel=1e-12)


def test_waypoint_times_on_the_line_are_the_start_and_t_f() -> None:
    """Along the line a reference s(t) of the bang-bang plan passes the start at t = 0 and the
    goal at t_f (within one 1e-3 s sample: the goal is reached at the sample at or after t_f);
    the metrics hold them with max_path_deviation 0 for an arm on the reference."""
    from timescale.plan.bang_bang import plan_bang_bang
    from timescale.plan.limits import Limits
    from timescale.plan.path import LinePath

    line = LinePath.between(WAYPOINTS[0], WAYPOINTS[-1])
    plan = plan_bang_bang(line, np.ones(3), Limits.torque_only(-np.full(3, 5.0), np.full(3, 5.0)))
    t = np.arange(0.0, plan.duration + 0.2, 1e-3)
    r = _along(line, plan.at_time(t)[0])
    start, goal = r.waypoint_times(line)
    assert start == 0.0
    assert goal is not None and plan.duration <= goal <= plan.duration + 1e-3
    block = r.metrics(1e-3, line)
    assert block["waypoint_times"] == [start, goal]
    assert block["max_path_deviation"] <= 1e-12
    assert "max_path_deviation" not in r.metrics(1e-3)  # no path given: the line's keys only


def test_waypoint_times_along_a_blend_are_the_plans_own() -> None:
    """Along a blend built by hand, a reference that follows the nominal plan's s(t) passes
    each waypoint's path point (the arc's midpoint at a blended corner) when the plan's exact
    inverse time_at says, to well within a 1e-3 s sample (the goal, reached at rest, at the
    sample at or after it); a reference that stops short never
    passes the last ones (None)."""
    from timescale.plan.limits import Limits
    from timescale.plan.line_plan import plan_path
    from timescale.sim.result import waypoint_parameters

    path = _blend()
    plan = plan_path(path, np.ones(3), Limits.torque_only(-np.full(3, 5.0), np.full(3, 5.0)))
    t = np.arange(0.0, plan.duration + 0.2, 1e-3)
    s = plan.at_time(t)[0]
    r = _along(path, s)
    s_k = waypoint_parameters(path)
    assert np.array_equal(s_k, path.corner_s)
    expected = plan.time_at(s_k)
    got = np.array(r.waypoint_times(path), dtype=float)
    assert np.allclose(got[:-1], expected[:-1], atol=1e-5)
    assert expected[-1] <= got[-1] <= expected[-1] + 1e-3  # at rest at s_f: ≤ a sample late
    short = _along(path, np.minimum(s, 0.5 * (s_k[1] + s_k[2])))
    assert short.waypoint_times(path)[2:] == [None, None]
