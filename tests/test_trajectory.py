"""Tests of timescale.sim.trajectory: the ROS JointTrajectory shape, the planned trajectory
against the closed form of the paper's plan (eq. 36), the executed reference of a run, and the
JSON/CSV files written atomically."""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest

from timescale.exceptions import SettingsError
from timescale.sim.trajectory import (
    planned,
    sample_times,
    save_trajectories,
    trajectories,
)


def test_sample_times_include_both_ends() -> None:
    t = sample_times(0.3737, 100.0)
    assert t[0] == 0.0 and t[-1] == 0.3737 and t.size == 39
    np.testing.assert_allclose(np.diff(t[:-1]), 0.01)
    with pytest.raises(SettingsError, match="trajectory_rate"):
        sample_times(1.0, 0.0)


def test_planned_is_the_closed_form_of_section_6(paper_plan) -> None:  # type: ignore[no-untyped-def]
    """Eq. (36): s(t) = 1 + 11.25 t² up to t_s, q_d = s − 1 on both joints, q̇_d = 22.5 t,
    q̈_d = ±22.5; the stamps are ROS Durations (sec, nanosec)."""
    ts = paper_plan.t_switch
    t = np.array([0.0, 0.1, ts, 0.3])
    doc = planned(paper_plan, ("joint1", "joint2"), t)
    assert doc["joint_names"] == ["joint1", "joint2"]
    p = doc["points"]
    assert p[1]["positions"] == pytest.approx([11.25 * 0.01] * 2, rel=1e-3)
    assert p[1]["velocities"] == pytest.approx([2.25] * 2, rel=1e-3)
    assert p[1]["accelerations"] == pytest.approx([22.5] * 2, rel=1e-3)
    assert p[2]["positions"] == pytest.approx([math.pi / 8] * 2, rel=1e-3)
    assert p[3]["accelerations"] == pytest.approx([-22.5] * 2, rel=1e-3)
    assert p[1]["time_from_start"] == {"sec": 0, "nanosec": 100_000_000}
    assert p[0]["effort"] == []


def test_executed_tracking_reference_is_its_plan_and_files_round_trip(  # type: ignore[no-untyped-def]
    paper_sim, paper_plan, tmp_path
) -> None:
    """Plain tracking's reference is the plan itself: the executed trajectory's positions and
    velocities equal the planned ones to the log's interpolation error, its effort is the
    applied torque within ±45, ±4 N m; the JSON and CSV files hold the same points."""
    res = paper_sim("tracking")
    doc = trajectories({"tracking": paper_plan}, {"tracking": res}, rate=50.0)
    plan_pts = doc["planned"]["tracking"]["points"]
    exe_pts = doc["executed"]["tracking"]["points"]
    assert len(plan_pts) == len(exe_pts) == 51
    q_plan = np.array([p["positions"] for p in plan_pts])
    q_exe = np.array([p["positions"] for p in exe_pts])
    np.testing.assert_allclose(q_exe, q_plan, atol=1e-6)
    v_exe = np.array([p["velocities"] for p in exe_pts])
    np.testing.assert_allclose(v_exe, [p["velocities"] for p in plan_pts], atol=1e-6)
    effort = np.array([p["effort"] for p in exe_pts])
    assert np.all(np.abs(effort) <= [45.0, 4.0])
    path = save_trajectories(doc, tmp_path / "traj.json")
    assert json.loads(path.read_text())["executed"]["tracking"]["points"][10] == exe_pts[10]
    path = save_trajectories(doc, tmp_path / "traj.csv")
    rows = list(csv.DictReader(path.open()))
    assert len(rows) == 102 and rows[0]["kind"] == "planned" and rows[51]["kind"] == "executed"
    assert float(rows[60]["position_joint1"]) == pytest.approx(q_exe[9, 0])
    with pytest.raises(SettingsError, match="json or .csv"):
        save_trajectories(doc, tmp_path / "traj.txt")
    assert not (tmp_path / "traj.txt").exists()
