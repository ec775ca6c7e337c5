"""Tests of the run's JSON summary (timescale.experiment.summary): its schema on the paper's run,
with the Section 6 values where the paper states them, plain JSON, and the peak error up to t_f."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from timescale.experiment import (
    ALL_SCHEMES,
    Report,
)
from timescale.sim.result import save_json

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
