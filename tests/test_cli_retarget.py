"""``timescale run --retarget T:GOAL``, called as ``main([...])`` on the paper's arm
(``two_link_direct_drive``, the defaults, (0, 0) → (π/4, π/4), at 0.15 s → (0.3, −0.4)):

- the saved series (``--npz``) hold the retarget's instant twice, and there the reference's
  position and velocity agree within 1e-9 (read from the file, not from the summary);
- every scheme ends within the goal band of the new goal, the applied torque inside the
  limits the URDF gives;
- ``--json`` carries each scheme's ``retargets`` (the README's keys) with t_f > 0 and the time
  to the new goal no shorter than the exact optimum from the reference's state; the run's own
  ``time_to_goal_ratio`` (against the first goal's optimum) is null;
- the text summary prints one line per scheme and retarget; the animation (``--html``) is
  written, the retarget's doubled instant shown once;
- a run without ``--retarget`` is the library's :func:`timescale.experiment.run` of the same
  task, its JSON byte for byte.

With via points (``--retarget "0.15:0.6,0.2;0.3,-0.4"``, time scaling, continuous control):

- the retarget's path (the report's second segment's plan) passes the via point at the
  distance of its blend's closed form ℓ tan(α/4), ℓ = min(half each segment, δ/tan(α/4)),
  at most ``max_deviation`` δ = 0.1 rad (``JointPath.closest`` against the formula from the
  waypoints alone);
- the reference goes on across the retarget without a jump (≤ 1e-9, from the saved series)
  and the arm arrives at the new goal; the summary's record carries the via points and the
  path's kind, the text line names them;
- ``--trajectory`` across the retarget: the executed positions and velocities at its samples
  are the saved reference's (to 1e-9), time_from_start increases strictly, the planned one is
  the first plan up to the retarget and the new plan (its own clock from 0 there) after, the
  document's ``segments`` and the CSV's ``segment`` column say which.

(The bad ``--retarget`` values are in ``tests/test_cli.py``'s bad-input table.)
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from cli_call import call as _call
from cli_call import call_keeping, npz_series

from timescale.model.catalogue import load_robot

ARGV = ["run", "two_link_direct_drive", "--goal", "pi/4,pi/4"]
RETARGET = "0.15:0.3,-0.4"
NEW_GOAL = np.array([0.3, -0.4])
KEYS = {
    "time",
    "requested_time",
    "goal",
    "t_final",
    "jump",
    "time_to_goal",
    "optimum",
    "time_to_goal_over_optimum",
    "optimum_at_band",
    "time_to_goal_over_optimum_at_band",
}


@pytest.fixture(scope="module")
def retargeted(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """Every scheme, continuous control, one retarget: the exit code, stdout, the JSON and the
    series."""
    folder = tmp_path_factory.mktemp("retarget")
    argv = [*ARGV, "--scheme", "all", "--retarget", RETARGET]
    argv += ["--json", str(folder / "s.json"), "--npz", str(folder / "s.npz")]
    argv += ["--html", str(folder / "s.html")]
    code, out, err = _call(argv)
    assert code == 0, err
    series = npz_series(folder / "s.npz")
    return {
        "html": folder / "s.html",
        "out": out,
        "summary": json.loads((folder / "s.json").read_text()),
        "series": series,
    }


def test_the_saved_reference_goes_on_without_a_jump(retargeted: dict[str, Any]) -> None:
    """In the .npz of every scheme exactly one instant is logged twice, at the retarget's time
    (0.15 s to a step), and the reference's q_d and q̇_d there agree within 1e-9 while moving."""
    series = retargeted["series"]
    for scheme in ("tracking", "dahl_nielsen", "time_scaling"):
        t = series[f"{scheme}/t"]
        (k,) = np.flatnonzero(t[1:] == t[:-1])
        assert 0.15 <= t[k] < 0.15 + 1e-3
        q_ref, v_ref = series[f"{scheme}/q_ref"], series[f"{scheme}/v_ref"]
        assert np.max(np.abs(q_ref[k + 1] - q_ref[k])) <= 1e-9
        assert np.max(np.abs(v_ref[k + 1] - v_ref[k])) <= 1e-9
        assert np.max(np.abs(v_ref[k])) > 0.1


def test_every_scheme_ends_at_the_new_goal_within_the_torque_limits(
    retargeted: dict[str, Any],
) -> None:
    """The last sample of each scheme is within the default 1e-3 band of the new goal, and the
    applied torque never leaves the URDF's limits (±45, ±4 N m)."""
    robot = load_robot("two_link_direct_drive", geometry=False)
    series = retargeted["series"]
    for scheme, block in retargeted["summary"]["schemes"].items():
        q = series[f"{scheme}/q"]
        tau = series[f"{scheme}/tau"]
        assert np.max(np.abs(q[-1] - NEW_GOAL)) <= 1e-3, scheme
        assert np.all(tau <= robot.torque_max + 1e-9) and np.all(tau >= robot.torque_min - 1e-9)
        assert block["arrived"], block["verdict"]


def test_the_json_carries_each_retarget(retargeted: dict[str, Any]) -> None:
    """Each scheme's block has ``retargets`` with one record of the README's keys: the goal as
    typed, t_f > 0, the jump ≤ 1e-9, the time to the new goal no shorter than the exact
    optimum's own time into the band (to a step);
    the run's time_to_goal_ratio is null (its optimum is the first goal's)."""
    summary = retargeted["summary"]
    assert summary["optimum"]["duration"] > 0
    for scheme, block in summary["schemes"].items():
        (rec,) = block["retargets"]
        assert set(rec) == KEYS
        assert rec["goal"] == NEW_GOAL.tolist() and rec["requested_time"] == 0.15
        assert rec["t_final"] > 0
        assert max(rec["jump"].values()) <= 1e-9
        assert rec["time_to_goal"] >= rec["optimum_at_band"] - summary["dt"], (scheme, rec)
        assert block["time_to_goal_ratio"] is None
        assert block["time_to_goal"] > rec["time"] + rec["time_to_goal"] - 1e-12


def test_the_text_summary_has_one_line_per_retarget(retargeted: dict[str, Any]) -> None:
    """The plan preview names the retarget; one summary line per scheme gives its time, t_f,
    the jump and the ratio to the optimum."""
    out = retargeted["out"]
    assert "retarget at 0.15 s to [ 0.3, -0.4]" in out
    lines = [line for line in out.splitlines() if " retarget at 0.1500 s " in line]
    assert [line.split()[0] for line in lines] == ["tracking", "dahl_nielsen", "time_scaling"]
    for line in lines:
        assert "plan t_f = " in line and "reference jump" in line and "× the optimum" in line


def test_without_retarget_the_summary_is_the_librarys_run(tmp_path: Path) -> None:
    """``run`` without ``--retarget`` writes the JSON that experiment.run of the same task,
    with the optimum added and saved by the same writer, gives: byte for byte."""
    from timescale.cli.common import add_optimum
    from timescale.experiment import Task, run
    from timescale.sim.result import save_json

    code, _, err = _call([*ARGV, "-q", "--json", str(tmp_path / "cli.json")])
    assert code == 0, err
    robot = load_robot("two_link_direct_drive", geometry=False)
    report = run(Task(robot, np.zeros(2), np.array([math.pi / 4, math.pi / 4])))
    add_optimum(report)
    save_json(report.summary, tmp_path / "lib.json")
    assert (tmp_path / "cli.json").read_bytes() == (tmp_path / "lib.json").read_bytes()
    assert (
        "retargets"
        not in json.loads((tmp_path / "cli.json").read_text())["schemes"]["time_scaling"]
    )


def test_the_animation_is_written(retargeted: dict[str, Any]) -> None:
    """--html with --retarget writes the page (its player needs strictly increasing times: the
    retarget's instant, logged twice, is animated once) and names it."""
    page = retargeted["html"]
    assert page.stat().st_size > 100_000 and f"wrote {page}" in retargeted["out"]
    assert "<html" in page.read_text()[:2000].lower()


VIA_RETARGET = "0.15:0.6,0.2;0.3,-0.4"
VIA = np.array([0.6, 0.2])


@pytest.fixture(scope="module")
def via_run(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """Time scaling, continuous control, a retarget through one via point, with its report
    (kept from the CLI's own call of run_retargeted), JSON, series, trajectory and stdout."""
    import timescale.experiment as experiment

    folder = tmp_path_factory.mktemp("via")
    argv = [*ARGV, "--retarget", VIA_RETARGET, "--json", str(folder / "s.json")]
    argv += ["--npz", str(folder / "s.npz"), "--trajectory", str(folder / "t.json")]
    code, out, err, reports = call_keeping(argv, experiment, "run_retargeted")
    assert code == 0, err
    series = npz_series(folder / "s.npz")
    return {
        "out": out,
        "report": reports[0],
        "summary": json.loads((folder / "s.json").read_text()),
        "series": series,
        "trajectory": json.loads((folder / "t.json").read_text()),
        "folder": folder,
    }


def _blend_deviation(W: np.ndarray, k: int, delta: float) -> float:
    """The closed form of a blended corner's distance from its waypoint W[k]: ℓ tan(α/4) with
    α the turn between the segments and ℓ = min(half of each segment, δ / tan(α/4))."""
    a, b = W[k] - W[k - 1], W[k + 1] - W[k]
    alpha = math.acos(float(np.clip(a @ b / (np.linalg.norm(a) * np.linalg.norm(b)), -1, 1)))
    ell = min(0.5 * np.linalg.norm(a), 0.5 * np.linalg.norm(b), delta / math.tan(alpha / 4))
    return float(ell * math.tan(alpha / 4))


def test_the_retargets_path_passes_its_via_point_within_max_deviation(
    via_run: dict[str, Any],
) -> None:
    """The new plan's path is a blend from the reference through the via point to the new
    goal; its closest point to the via lies at the corner's closed-form distance (≤ 0.1)."""
    (_, first), (start, second) = via_run["report"].segments["time_scaling"]
    path = second.path
    assert path.kind == "blend" and start == pytest.approx(0.15, abs=1e-3)
    W = np.asarray(path.waypoints)
    assert np.array_equal(W[-2], VIA) and np.array_equal(W[-1], NEW_GOAL)
    _, d = path.closest(VIA)
    expected = _blend_deviation(W, W.shape[0] - 2, 0.1)
    assert float(d[0]) == pytest.approx(expected, abs=1e-9)
    assert float(d[0]) <= 0.1 + 1e-12


def test_the_via_retarget_is_continuous_arrives_and_is_recorded(via_run: dict[str, Any]) -> None:
    """The retarget's instant is logged twice with the reference's q_d, q̇_d equal within
    1e-9 there; the arm ends within the band of the new goal; the record has the via point and
    the path's kind (and the README's keys); the text line names the via point."""
    series = via_run["series"]
    t = series["time_scaling/t"]
    (k,) = np.flatnonzero(t[1:] == t[:-1])
    for name in ("q_ref", "v_ref"):
        x = series[f"time_scaling/{name}"]
        assert np.max(np.abs(x[k + 1] - x[k])) <= 1e-9
    assert np.max(np.abs(series["time_scaling/q"][-1] - NEW_GOAL)) <= 1e-3
    (rec,) = via_run["summary"]["schemes"]["time_scaling"]["retargets"]
    assert set(rec) == KEYS | {"via", "path"}
    assert rec["via"] == [VIA.tolist()] and rec["path"] == "blend"
    assert max(rec["jump"].values()) <= 1e-9
    assert "via [0.6, 0.2] (blend): plan t_f = " in via_run["out"]


def test_the_trajectory_across_a_retarget_replays_the_reference(via_run: dict[str, Any]) -> None:
    """Executed: positions and velocities at its samples = the saved reference's (1e-9),
    strictly increasing stamps; planned: the first plan before the retarget, the new plan's
    q_d(s(t − t_r)) after (its start at the retarget is the reference there), ``segments``
    and the CSV's last column say which plan each row follows."""
    from timescale.sim.trajectory import planned, save_trajectories

    doc, series, report = via_run["trajectory"], via_run["series"], via_run["report"]
    (first_at, first), (at, second) = report.segments["time_scaling"]
    assert [s["time_from_start"] for s in doc["segments"]["time_scaling"]] == [first_at, at]
    points = doc["executed"]["time_scaling"]["points"]
    stamps = np.array(
        [p["time_from_start"]["sec"] + 1e-9 * p["time_from_start"]["nanosec"] for p in points]
    )
    assert np.all(np.diff(stamps) > 0) and stamps[-1] == pytest.approx(series["time_scaling/t"][-1])
    t = series["time_scaling/t"]
    once = np.r_[t[1:] != t[:-1], True]
    k = np.searchsorted(t[once], stamps - 1e-9)
    assert np.max(np.abs(t[once][k] - stamps)) <= 1e-9
    for key, name in (("positions", "q_ref"), ("velocities", "v_ref")):
        got = np.array([p[key] for p in points])
        assert np.max(np.abs(got - series[f"time_scaling/{name}"][once][k])) <= 1e-9, key
    plan_points = doc["planned"]["time_scaling"]["points"]
    names = ("joint1", "joint2")
    after = stamps >= at
    own = planned(second, names, stamps[after] - at)["points"]
    before = planned(first, names, stamps[~after])["points"]
    for mine, theirs in zip(plan_points, before + own, strict=True):  # stamps: to the ns
        assert np.max(np.abs(np.subtract(mine["positions"], theirs["positions"]))) <= 1e-9
    csv_file = save_trajectories(doc, via_run["folder"] / "t.csv")
    rows = csv_file.read_text().splitlines()
    assert rows[0].endswith(",segment")
    segs = [int(r.rsplit(",", 1)[1]) for r in rows[1:] if r.startswith("planned,")]
    assert segs == [int(a) for a in after]
