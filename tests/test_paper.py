"""Tests of the Section 6 reproduction (timescale.studies.paper) and of the tutorial script
examples/paper_section6.py: the task carries the paper's settings, the table compares with the
numbers printed in the paper's text, and the example runs end to end into a given folder."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from timescale.experiment import Report
from timescale.studies.paper import (
    EXPLANATIONS,
    PAPER_NUMBERS,
    format_table,
    paper_robot,
    paper_task,
    reproduction_rows,
)

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "paper_section6.py"

#: the numbers as printed in the paper's text (eq. 36, Secs. 6.2 and 6.4), with the unit of
#: their last printed digit
PRINTED = {
    "t_switch": (0.1868, 1e-4),
    "t_final": (0.3736, 1e-4),
    "half_sdd_max": (11.25, 1e-2),
    "half_sdd_min": (-11.25, 1e-2),
    "sd_switch": (4.2, 1e-1),
    "s_switch": (1.39, 1e-2),
    "sf": (1.78, 1e-2),
    "sdd_max": (22.5, 1e-1),
    "sdd_min": (-22.5, 1e-1),
    "tracking_e1": (0.2, 1e-1),
    "tracking_e2": (0.11, 1e-2),
    "dahl_nielsen_e1": (0.01, 1e-2),
    "dahl_nielsen_e2": (0.001, 1e-3),
    "time_scaling_e1": (0.01, 1e-2),
    "time_scaling_e2": (0.001, 1e-3),
}
PLAN_KEYS = [k for k in PRINTED if not k.endswith(("_e1", "_e2"))]


def test_paper_task_has_the_section_6_settings() -> None:
    """Section 6 / Appendix: g = 9.8, limits ±45, ±4 N m, m̂ = (2, 0.1), (0, 0) → (π/4, π/4),
    k_p = 4000, k_v = 10, k_pc = 2500, k_vc = 100, α = 5000, all three schemes, 1 s."""
    robot = paper_robot()
    assert robot.gravity == 9.8
    np.testing.assert_array_equal(robot.torque_max, [45.0, 4.0])
    np.testing.assert_array_equal(robot.torque_min, [-45.0, -4.0])
    task = paper_task(robot)
    np.testing.assert_array_equal(task.start, [0.0, 0.0])
    np.testing.assert_allclose(task.goal, [math.pi / 4, math.pi / 4], rtol=1e-15)
    assert task.nominal_inertia is not None
    np.testing.assert_array_equal(task.nominal_inertia, [2.0, 0.1])
    g = task.gains
    assert g is not None
    np.testing.assert_array_equal(g.kp, [4000.0, 4000.0])
    np.testing.assert_array_equal(g.kv, [10.0, 10.0])
    assert (g.kpc, g.kvc, g.alpha) == (2500.0, 100.0, 5000.0)
    assert set(task.schemes) == {"tracking", "dahl_nielsen", "time_scaling"}
    assert task.duration == 1.0
    assert task.model == "diagonal"


def test_paper_numbers_are_the_printed_ones() -> None:
    """The table compares with exactly the values printed in the paper's text."""
    assert {p.key: p.paper for p in PAPER_NUMBERS} == {k: v for k, (v, _) in PRINTED.items()}


@pytest.mark.parametrize("key", PLAN_KEYS)
def test_plan_numbers_agree_to_the_printed_digits(paper_report: Report, key: str) -> None:
    """Eq. (36) and Sec. 6.2: each plan number is within one unit of the paper's last printed
    digit (the paper truncates some: t_f = 0.37366 is printed 0.3736, s_f = 1.7854 as 1.78)."""
    row = {r["key"]: r for r in reproduction_rows(paper_report)}[key]
    value, unit = PRINTED[key]
    assert abs(row["ours"] - value) < unit, row


def test_reproduction_rows_within_10_percent_or_explained(paper_report: Report) -> None:
    """Every row of the table is within 10 % of the paper or carries the documented reason; the
    only one outside is plain tracking's joint 2 (coupling; README), and its note is shown."""
    rows = reproduction_rows(paper_report)
    assert {r["key"] for r in rows} == set(PRINTED)
    outside = {r["key"] for r in rows if abs(r["rel_diff"]) > 0.10}
    assert outside == {"tracking_e2"}
    for r in rows:
        assert r["rel_diff"] == pytest.approx((r["ours"] - r["paper"]) / abs(r["paper"]))
        if r["key"] in outside:
            assert r["note"] == EXPLANATIONS[r["key"]]
        else:
            assert r["note"] == ""
    table = format_table(rows)
    for r in rows:
        assert r["label"] in table
    assert EXPLANATIONS["tracking_e2"] in table
    assert len(table.splitlines()) == len(rows) + 1


def test_time_scaled_schemes_reproduce_the_peak_errors(paper_report: Report) -> None:
    """Section 6.4: Dahl–Nielsen and time scaling peak at 0.01 rad (joint 1) and 0.001 rad
    (joint 2), within 10 %; plain tracking's joint 1 at 0.2 rad within 10 %."""
    ours = {r["key"]: r["ours"] for r in reproduction_rows(paper_report)}
    for scheme in ("dahl_nielsen", "time_scaling"):
        assert ours[f"{scheme}_e1"] == pytest.approx(0.01, rel=0.10)
        assert ours[f"{scheme}_e2"] == pytest.approx(0.001, rel=0.10)
    assert ours["tracking_e1"] == pytest.approx(0.2, rel=0.10)


def test_example_script_runs_into_the_given_folder(tmp_path: Path) -> None:
    """examples/paper_section6.py OUT runs with exit 0, prints the plan and the table, and
    writes its figures (PNG files) into OUT, which it creates."""
    out = tmp_path / "figures"
    proc = subprocess.run(
        [sys.executable, str(EXAMPLE), str(out)],
        capture_output=True,
        text=True,
        timeout=600,
        cwd=tmp_path,
    )
    assert proc.returncode == 0, proc.stderr
    assert "t_s = 0.1868 s" in proc.stdout
    assert "time scaling: peak |e_p1| [rad]" in proc.stdout
    pngs = sorted(out.glob("*.png"))
    assert [p.name for p in pngs] == ["errors.png", "scale.png"]
    for p in pngs:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not (tmp_path / "paper-out").exists()


def test_reproduction_markdown_explains_every_row_it_marks(paper_report: Report) -> None:
    """reproduction.md's table marks a row '(see below)' only where an explanation follows in the
    same text: one bullet per marked row, naming the row and giving its documented reason."""
    from timescale.studies.paper import format_markdown

    rows = reproduction_rows(paper_report)
    text = format_markdown(rows)
    table, _, below = text.partition("\n\n")
    marked = [
        r
        for r in rows
        if "(see below)"
        in next(x for x in table.splitlines() if r["label"].replace("|", "\\|") in x)
    ]
    assert [r["key"] for r in marked] == ["tracking_e2"]
    bullets = [x for x in below.splitlines() if x.startswith("- ")]
    assert len(bullets) == len(marked)
    for r, bullet in zip(marked, bullets, strict=True):
        assert r["label"] in bullet and EXPLANATIONS[r["key"]] in bullet


def test_paper_command_prints_the_verdicts_and_what_the_optimum_is(tmp_path: Path) -> None:
    """'timescale paper' prints, as 'run' does, one verdict line per scheme that did not arrive
    (the paper's controller has no gravity term: all three stop short), saying why; and the
    exact-model optimum's line says it is not the plan's t_f (0.5717 s against 0.3737 s for the
    Section 6 task, eq. 36); the last line gives the time, the writing of the files counted."""
    import json

    from test_cli import _call

    out = tmp_path / "p"
    code, stdout, err = _call(["paper", "--out", str(out), "--no-html", "--dt", "2e-4"])
    assert code == 0, err
    summary = json.loads((out / "summary.json").read_text())
    missed = [s for s, b in summary["schemes"].items() if not b["arrived"]]
    assert missed == ["tracking", "dahl_nielsen", "time_scaling"]
    for scheme in missed:
        line = summary["schemes"][scheme]["verdict"]["line"]
        assert line.startswith(f"{scheme} did not arrive: joint ") and line in stdout.splitlines()
    opt = next(x for x in stdout.splitlines() if x.startswith("exact-model optimum"))
    assert f"{summary['optimum']['duration']:.4f} s" in opt and "not the plan" in opt
    assert f"t_f = {summary['plan']['t_final']:.4f} s" in opt
    assert abs(summary["plan"]["t_final"] - 0.3736) < 1e-4
    assert summary["optimum"]["duration"] > summary["plan"]["t_final"]
    md = (out / "reproduction.md").read_text()
    assert "(see below)" in md and EXPLANATIONS["tracking_e2"] in md
    import re

    last = stdout.splitlines()[-1]  # the time, writing counted: 9 files without the page
    m = re.fullmatch(r"\((\S+) s simulating, (\S+) s writing 9 files; (\S+) s wall in all\)", last)
    assert m, last
    # each time is printed to 0.1 s: their rounding errors add up to at most 0.15 s
    assert float(m.group(1)) + float(m.group(2)) <= float(m.group(3)) + 0.15


def test_paper_keeps_the_files_written_when_one_fails(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """If one of paper's files cannot be written at the end (fig7 here, its writer refused), the
    others are still written, whole, and kept; the one error line names the file that failed
    and every file that was written."""
    import json

    from test_cli import _call, _check_one_line_error

    from timescale.exceptions import OutputError
    from timescale.show import plots

    def refused(result: object, path: Path) -> Path:
        raise OutputError(str(path), "no space left on device")

    monkeypatch.setattr(plots, "scale_figure", refused)
    out = tmp_path / "p"
    argv = ["paper", "--out", str(out), "--no-html", "--no-optimum", "--dt", "2e-4"]
    code, stdout, err = _call(argv)
    line = _check_one_line_error(code, stdout, err, r"fig7_scale\.png': no space left on device")
    kept = sorted(p.name for p in out.iterdir())
    assert kept == sorted(
        ["summary.json", "series.npz", "series.csv", "reproduction.md"]
        + [f"fig{k}" for k in ("3_tracking.png", "4_dahl_nielsen.png", "5_time_scaling.png")]
        + ["fig6_errors.png"]
    )
    for name in kept:
        assert str(out / name) in line.split("written and kept:")[1]
    assert json.loads((out / "summary.json").read_text())["robot"] == "two_link_direct_drive"
