"""What a person sees, through ``timescale.cli.main([...])``: the run and sweep figures (title,
legend, limits, units, failures), figure formats by extension, the ``robots -v`` table, unknown
names, one-line errors naming the option or the file, the sweep's help and summary, series names
shared by the CSV and the .npz, start/goal echoed as typed, and zero-length motions.

The references are independent of the code under test: joint limits and friction are read from
the URDF text with ElementTree, the torque and velocity fractions drawn are recomputed from the
run's own series, and figure files are recognised by their format's magic bytes.
"""

from __future__ import annotations

import json
import math
import os
import re
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from test_cli import DT, FLAT_EFFORT, _call, _check_one_line_error, _flat_arm

from timescale.model.catalogue import robot_names

TWO_LINK = "two_link_direct_drive"
TWO_LINK_URDF = Path(__file__).resolve().parents[1] / "robots" / f"{TWO_LINK}.urdf"
needs_ur5 = pytest.mark.skipif("ur5" not in robot_names(), reason="example-robot-data missing")


def _svg_text(path: Path) -> list[str]:
    """Every text element of an SVG written with its text as text (svg.fonttype 'none')."""
    root = ET.parse(path).getroot()
    return [" ".join("".join(e.itertext()).split()) for e in root.iter() if e.tag.endswith("text")]


def _urdf_joints(path: Path) -> dict[str, dict[str, float]]:
    """Per revolute/prismatic joint of a URDF: lower, upper, velocity, effort, damping,
    friction, read straight from the XML."""
    out = {}
    for j in ET.parse(path).getroot().findall("joint"):
        if j.get("type") not in ("revolute", "prismatic"):
            continue
        limit, dyn = j.find("limit"), j.find("dynamics")
        assert limit is not None
        row = {k: float(limit.get(k, "nan")) for k in ("lower", "upper", "velocity", "effort")}
        for k in ("damping", "friction"):
            row[k] = float(dyn.get(k, "0")) if dyn is not None else 0.0
        out[str(j.get("name"))] = row
    return out


# ---- run --plot: the figure --------------------------------------------------------------------
def test_run_plot_title_legend_and_units_name_everything(tmp_path: Path) -> None:
    """--plot FILE.svg of --scheme all on a 2-joint URDF: the title gives the robot, the
    schemes, the nominal model and start → goal as typed; the legend has every joint with its
    torque and velocity limits (from the URDF) and keys for the goal, the limits, t_f and the
    goal band; every axis label carries a unit; one column title per scheme says when the arm
    entered the goal band, or that it never did."""
    urdf, svg = _flat_arm(tmp_path), tmp_path / "run.svg"
    argv = ["run", str(urdf), "--goal", "1.0,-0.8", "--start", "0.1,0.2", "--scheme", "all"]
    code, _, err = _call([*argv, *DT, "--no-optimum", "-q", "--plot", str(svg)])
    assert code == 0, err
    text = _svg_text(svg)
    title = " ".join(t for t in text if t.startswith("flat_arm:") or t.startswith("start ("))
    # the defaults of run (README): diagonal+gravity with the arrival stage
    assert (
        "flat_arm: tracking, dahl_nielsen, time_scaling, nominal model 'diagonal+gravity', "
        "arrival option" in title
    )
    assert "start (0.1, 0.2) → goal (1, -0.8) [rad]" in title
    limits = _urdf_joints(urdf)
    for i, name in enumerate(("shoulder", "elbow")):
        entry = f"q{i + 1} {name}: |τ| ≤ {limits[name]['effort']:g} N m, |q̇| ≤ "
        assert any(t.startswith(entry) and t.endswith(" rad/s") for t in text), entry
        assert f"{limits[name]['velocity']:g} rad/s" in " ".join(text)
    for key in ("goal q_goal", "limit (±1): velocity, torque", "goal band 0.001 rad"):
        assert key in text, key
    assert any(t.startswith("planned t_f = ") and t.endswith(" s") for t in text)
    for label in ("position q [rad]", "velocity q̇ / q̇_max [–]", "torque τ / its limit [–]"):
        assert label in text, label
    assert "to goal, tracking error [rad]" in text and "time scale c(t) [–]" in text
    assert text.count("t [s]") == 3  # each column keeps its time axis
    verdicts = [
        t for t in text if t.startswith("within 0.001 rad from t = ") or t.startswith("never")
    ]
    assert len(verdicts) == 3


def _report(robot_name: str, goal: list[float], start: list[float], schemes: str) -> Any:
    from timescale.experiment import Task, parse_schemes, run
    from timescale.model.catalogue import load_robot

    robot = load_robot(robot_name, geometry=False)
    task = Task(robot, np.array(start), np.array(goal), schemes=parse_schemes(schemes), dt=2e-4)
    return run(task)


@needs_ur5
def test_six_joint_figure_draws_goal_torque_and_velocity_limits_per_joint() -> None:
    """UR5, three schemes: in every scheme's column the position panel has each joint's goal
    as a horizontal line at the goal value; the torque panel draws τ/limit (recomputed from the
    series: the applied torque never exceeds ±1) with the ±1 limit lines; the velocity panel
    draws q̇/q̇_max with q̇_max the URDF's <limit velocity> of each joint; all six joints are in
    the legend; c(t) only under time scaling."""
    from timescale.show.plots import overview

    goal, start = [0.8, -1.7, 1, -0.4, -1.1, -0.3], [0, -1.2, 1, -1, -1.5, 0]
    report = _report("ur5", goal, start, "all")
    robot = report.task.robot
    fig = overview(report.results, robot=robot, model="diagonal")
    rows = fig.axes_by_row
    urdf = _urdf_joints(Path(robot.source))
    vmax = np.array([urdf[n]["velocity"] for n in robot.joint_names])
    assert len(rows["q"]) == 3 and [a.get_visible() for a in rows["c"]] == [True] * 3
    for k, (scheme, r) in enumerate(report.results.items()):
        flat = {
            round(float(line.get_ydata()[0]), 12)
            for line in rows["q"][k].get_lines()
            if len(set(np.atleast_1d(line.get_ydata()))) == 1 and line.get_linestyle() == ":"
        }
        assert {round(g, 12) for g in goal} <= flat, scheme
        tau_lines = [ln for ln in rows["tau"][k].get_lines() if len(ln.get_xdata()) == len(r.t)]
        frac = np.where(r.tau >= 0, r.tau / r.torque_max, r.tau / -r.torque_min)
        drawn = np.column_stack([ln.get_ydata() for ln in tau_lines[:6]])
        np.testing.assert_allclose(drawn, frac, rtol=1e-12)
        assert np.abs(drawn).max() <= 1 + 1e-9
        v_lines = [ln for ln in rows["v"][k].get_lines() if len(ln.get_xdata()) == len(r.t)]
        np.testing.assert_allclose(
            np.column_stack([ln.get_ydata() for ln in v_lines[:6]]), r.v / vmax, rtol=1e-12
        )
        for panel in ("tau", "v"):
            levels = {
                float(np.atleast_1d(ln.get_ydata())[0])
                for ln in rows[panel][k].get_lines()
                if ln.get_linestyle() == "-."
            }
            assert {-1.0, 1.0} <= levels, (scheme, panel)
    legend_text = " ".join(t.get_text() for leg in fig.legends for t in leg.get_texts())
    legend_text += " ".join(
        t.get_text() for ax in fig.axes if ax.get_legend() for t in ax.get_legend().get_texts()
    )
    for i, name in enumerate(robot.joint_names):
        assert f"q{i + 1} {name}:" in legend_text
    assert rows["c"][0].axison is False and rows["c"][2].get_ylabel() == "time scale c(t) [–]"
    import matplotlib.pyplot as plt

    plt.close(fig)


def test_coinciding_joints_stay_visible() -> None:
    """The paper's arm to (π/4, π/4) moves both joints alike: the joints' curves are drawn
    with different widths (joint 1 widest) so the one drawn last does not hide the other."""
    from timescale.show.plots import overview

    report = _report(TWO_LINK, [math.pi / 4, math.pi / 4], [0.0, 0.0], "time_scaling")
    fig = overview(report.results)
    lines = [ln for ln in fig.axes_by_row["q"][0].get_lines() if ln.get_linestyle() == "-"]
    assert lines[0].get_linewidth() > lines[1].get_linewidth()
    import matplotlib.pyplot as plt

    plt.close(fig)


# ---- figure formats -------------------------------------------------------------------------
MAGIC = {".png": b"\x89PNG\r\n\x1a\n", ".svg": b"<?xml", ".pdf": b"%PDF-", ".jpg": b"\xff\xd8\xff"}


@pytest.mark.parametrize("ext", sorted(MAGIC))
def test_plot_format_follows_the_extension(ext: str, tmp_path: Path) -> None:
    """--plot out.EXT writes that format (its magic bytes), not PNG bytes under another name."""
    urdf, fig = _flat_arm(tmp_path), tmp_path / f"out{ext}"
    code, _, err = _call(
        ["run", str(urdf), "--goal", "0.5,0.5", *DT, "--no-optimum", "-q", "--plot", str(fig)]
    )
    assert code == 0, err
    assert fig.read_bytes().startswith(MAGIC[ext])


@pytest.mark.parametrize("command", ["run", "sweep"])
def test_an_unknown_figure_format_is_refused_before_any_simulation(
    command: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """--plot out.gif (or no extension): exit 2, one line naming the file and the formats that
    work, before any simulation runs (the simulation entry point is replaced by one that fails),
    and no file written."""
    import timescale.cli.sweep
    import timescale.experiment

    def no_work(*args: Any, **kwargs: Any) -> Any:
        raise AssertionError("a simulation ran")

    monkeypatch.setattr(timescale.experiment, "run", no_work)
    monkeypatch.setattr(timescale.cli.sweep, "run_sweep", no_work)
    urdf = _flat_arm(tmp_path)
    for name in ("out.gif", "out"):
        fig = tmp_path / name
        if command == "run":
            argv = ["run", str(urdf), "--goal", "0.5,0.5", "--plot", str(fig)]
        else:
            argv = ["sweep", "paper", "--out", str(tmp_path / "s.csv"), "--plot", str(fig)]
        code, out, err = _call(argv)
        line = _check_one_line_error(
            code, out, err, r"a figure must be \.png, \.svg, \.pdf or \.jpg"
        )
        assert str(fig) in line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["flat_arm.urdf"]


# ---- the sweep figure and summary -------------------------------------------------------------
def _row(
    model: str,
    scheme: str,
    payload: float,
    peak: float | None,
    ratio: float | None,
    failure: str = "",
) -> dict[str, Any]:
    from timescale.studies.sweep import COLUMNS

    row: dict[str, Any] = dict.fromkeys(COLUMNS)
    row.update(
        model=model,
        scheme=scheme,
        payload=payload,
        mass_scale=1.0,
        friction_scale=1.0,
        noise_q=0.0,
        noise_v=0.0,
        rate=None,
        peak_error=peak,
        time_to_goal_ratio=ratio,
        reached=ratio is not None,
        failure=failure,
        ok=False,
    )
    return row


def test_sweep_figure_marks_failures_as_failures_and_labels_its_axes() -> None:
    """Two lines with identical numbers, one payload value where a run never reached the goal
    band and one where it failed: no ratio is drawn at those values (no point at 1.00, which
    would read "optimal"), each is marked in the band above every ratio drawn; the identical
    lines differ in line style and marker and are spread sideways; the x axis says what it
    sweeps and its unit; threshold and optimum lines are labelled in the legend."""
    from timescale.studies.sweep import SweepSpec, sweep_figure

    rows = []
    for model in ("diagonal", "diagonal+gravity"):  # the same numbers for both models
        rows += [
            _row(model, "time_scaling", 0.0, 0.004, 1.10),
            _row(model, "time_scaling", 0.5, 0.006, None),  # never reached the band
            _row(model, "time_scaling", 1.0, None, None, failure="diverged"),
        ]
    spec = SweepSpec("paper", payload=(0.0, 1.0), design="axes", threshold=0.01, goal_tol=0.002)
    fig = sweep_figure(rows, spec)
    top, bottom = fig.axes[0], fig.axes[1]
    assert bottom.get_xlabel() == "payload on the last link [× its mass]"
    ratio_lines = [ln for ln in bottom.get_lines() if len(ln.get_xdata()) == 3]
    assert len(ratio_lines) == 2
    for ln in ratio_lines:
        y = np.asarray(ln.get_ydata(), dtype=float)
        assert y[0] == pytest.approx(1.10) and np.isnan(y[1]) and np.isnan(y[2])
    a, b = ratio_lines
    assert (a.get_linestyle(), a.get_marker()) != (b.get_linestyle(), b.get_marker())
    assert not np.allclose(a.get_xdata(), b.get_xdata())  # dodged, not on top of each other
    marks = [ln for ln in bottom.get_lines() if len(ln.get_xdata()) == 1]
    assert len(marks) == 4  # 2 lines × (missed, failed)
    assert all(float(ln.get_ydata()[0]) > 1.10 for ln in marks)
    assert all(
        float(ln.get_ydata()[0]) != 1.0 for ln in bottom.get_lines() if len(ln.get_xdata()) == 1
    )
    legend = [t.get_text() for t in fig.legends[0].get_texts()]
    assert "threshold 0.01 rad (ok below)" in legend
    assert "the perturbed arm's optimum (ratio 1)" in legend
    assert any("0.002 rad band" in t for t in legend)
    assert top.get_ylabel() == "peak tracking error max |e_p| [rad]"
    import matplotlib.pyplot as plt

    plt.close(fig)


def test_cli_sweep_names_the_band_and_writes_a_labelled_svg(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """'timescale sweep ... --goal-tol 0.01 --plot s.svg': the printed summary states the band
    "reached" was judged by (0.01 rad) and the figure's x axis the swept quantity and unit."""
    from timescale.cli import main

    out, svg = tmp_path / "s.csv", tmp_path / "s.svg"
    argv = ["sweep", "paper", "--scheme", "time_scaling", "--model", "diagonal"]
    argv += ["--payload", "0:0.25:2", "--dt", "5e-4", "--workers", "1", "--no-optimum"]
    argv += ["--goal-tol", "0.01", "--out", str(out), "--plot", str(svg)]
    assert main(argv) == 0
    text = capsys.readouterr().out
    assert "the goal reached: within 0.01 rad of it for good" in text
    labels = _svg_text(svg)
    assert "payload on the last link [× its mass]" in labels
    assert "threshold 0.01 rad (ok below)" in labels


# ---- robots -v ------------------------------------------------------------------------------------
def test_robots_verbose_shows_limits_and_friction_per_joint(tmp_path: Path) -> None:
    """'robots -v NAME URDF' prints, per robot, a table with units in the header and per joint
    the position range, velocity and effort limits, viscous and Coulomb friction, equal (to
    the 4 digits printed) to the URDF's <limit> and <dynamics>."""
    flat = _flat_arm(tmp_path)
    code, out, err = _call(["robots", "-v", TWO_LINK, str(flat)])
    assert code == 0, err
    for unit in (
        "position [rad]",
        "velocity [rad/s]",
        "effort [N m]",
        "viscous [N m s/rad]",
        "Coulomb [N m]",
    ):
        assert out.count(unit) == 2, unit
    for urdf in (TWO_LINK_URDF, flat):
        for name, ref in _urdf_joints(urdf).items():
            line = next(ln for ln in out.splitlines() if re.match(rf"\s+q\d+\s+{name}\s", ln))
            m = re.search(r"\[(\S+), (\S+)\]\s+(\S+)\s+±(\S+)\s+(\S+)\s+(\S+)$", line)
            assert m, line
            lo, hi, vel, eff, visc, coul = (float(x) for x in m.groups())
            for got, want in (
                (lo, ref["lower"]),
                (hi, ref["upper"]),
                (vel, ref["velocity"]),
                (eff, ref["effort"]),
                (visc, ref["damping"]),
                (coul, ref["friction"]),
            ):
                assert got == pytest.approx(want, rel=1e-3, abs=1e-12), (name, line)


# ---- names --------------------------------------------------------------------------------------
def test_unknown_robot_gets_did_you_mean_and_case_is_ignored(tmp_path: Path) -> None:
    """A mistyped name: exit 2, one short line with 'did you mean' and the closest arm, not a
    list of every name (no trees such as 'anymal'); the name in capitals is found."""
    code, out, err = _call(["run", "two_link_direct_drvie", "--goal", "0,0"])
    line = _check_one_line_error(code, out, err, f"did you mean '{TWO_LINK}'")
    assert len(line) < 200 and "anymal" not in line
    summary = tmp_path / "s.json"
    argv = ["run", TWO_LINK.upper(), "--goal", "0.1,0.1", *DT, "--no-optimum", "-q"]
    code, _, err = _call([*argv, "--json", str(summary)])
    assert code == 0, err
    assert json.loads(summary.read_text())["robot"] == TWO_LINK
    if "ur5" in robot_names():
        code, out, err = _call(["run", "ur55", "--goal", "0"])
        assert "did you mean 'ur5'" in _check_one_line_error(code, out, err, "unknown robot")
        code, out, err = _call(["robots", "UR5"])
        assert code == 0 and re.search(r"^ur5\s+6\s", out, re.M), out


# ---- errors -------------------------------------------------------------------------------------
@pytest.mark.skipif(not os.path.isdir("/proc"), reason="no /proc")
def test_paper_out_where_no_folder_can_be_made_is_one_line() -> None:
    """'paper --out /proc/nope': exit 2 and one line naming the folder, not a traceback."""
    code, out, err = _call(["paper", "--out", "/proc/nope", "--no-html"])
    _check_one_line_error(code, out, err, r"'/proc/nope'")


@pytest.mark.parametrize("command", ["paper", "run", "sweep"])
def test_an_output_path_through_a_file_says_it_is_a_file(command: str, tmp_path: Path) -> None:
    """An output inside 'my_arm.urdf/...' where my_arm.urdf is a file: the error says it is a
    file, not that a folder 'does not exist'."""
    blocker = tmp_path / "my_arm.urdf"
    blocker.write_text("<robot/>")
    target = str(blocker / "sub" / "x.json")
    argv = {
        "paper": ["paper", "--out", str(blocker / "sub")],
        "run": ["run", str(_flat_arm(tmp_path)), "--goal", "0.5,0.5", "--json", target],
        "sweep": ["sweep", "paper", "--out", str(blocker / "s.csv")],
    }[command]
    code, out, err = _call(argv)
    line = _check_one_line_error(code, out, err, f"'{re.escape(str(blocker))}' is a file")
    assert "does not exist" not in line


@pytest.mark.parametrize("option", ["--torque-max", "--torque-min"])
def test_a_per_joint_option_of_the_wrong_length_names_the_option(
    option: str, tmp_path: Path
) -> None:
    """Three torque limits for a two-joint arm: the error names the option as typed and the
    count it needs, not "joint 'torque_max'"."""
    argv = ["run", str(_flat_arm(tmp_path)), "--goal", "0.5,0.5", f"{option}=-40,8,1"]
    code, out, err = _call(argv)
    line = _check_one_line_error(code, out, err, f"{option}: expected 1 or 2 values")
    assert "joint 'torque" not in line and "-40,8,1" in line


# ---- files: names and values ---------------------------------------------------------------------
def test_csv_and_npz_name_the_series_alike(tmp_path: Path) -> None:
    """Every series of the CSV header (without its [joint] suffix) is a key of the .npz; the
    time-scaling factor is 'scale' in both."""
    csv_path, npz_path = tmp_path / "s.csv", tmp_path / "s.npz"
    argv = ["run", str(_flat_arm(tmp_path)), "--goal", "0.5,0.5", *DT, "--no-optimum", "-q"]
    assert _call([*argv, "--csv", str(csv_path), "--npz", str(npz_path)])[0] == 0
    header = csv_path.read_text().splitlines()[0].split(",")[1:]
    names = {h.split("[")[0] for h in header}
    keys = {k.split("/", 1)[1] for k in np.load(npz_path).files}
    assert names <= keys and "scale" in names and "c" not in names


def test_json_echoes_start_and_goal_as_typed(tmp_path: Path) -> None:
    """--start 0,0 --goal 0.1,0.3: the summary (and the .npz) hold 0.1 and 0.3 exactly, where
    a s_f + b of the path would give 0.30000000000000004."""
    from timescale.plan.path import LinePath

    naive = LinePath.between(np.zeros(2), np.array([0.1, 0.3]))
    assert (naive.a * naive.sf + naive.b).tolist() != [0.1, 0.3]  # the test can fail
    out, npz = tmp_path / "s.json", tmp_path / "s.npz"
    argv = ["run", str(_flat_arm(tmp_path)), "--start", "0,0", "--goal", "0.1,0.3", *DT]
    assert _call([*argv, "--no-optimum", "-q", "--json", str(out), "--npz", str(npz)])[0] == 0
    summary = json.loads(out.read_text())
    assert summary["goal"] == [0.1, 0.3] and summary["start"] == [0.0, 0.0]
    text = json.dumps({k: v for k, v in summary.items() if k != "path"})  # (its length: sf − s0)
    assert "0.3000000" not in text and "0.2999999" not in text
    assert np.load(npz)["time_scaling/goal"].tolist() == [0.1, 0.3]


def test_zero_length_motion_arrives_or_says_why(tmp_path: Path) -> None:
    """goal = start: with gravity compensated the arm is held and reported arrived (time to
    goal 0); with the paper's diagonal model (--paper-defaults) it sags and the summary says by
    how much (the JSON's peak error) and why (no gravity term), instead of a bare 'never'. The
    figure is written too."""
    base = ["run", TWO_LINK, "--start", "0.5,0.5", "--goal", "0.5,0.5", *DT, "--no-optimum"]
    held, png = tmp_path / "held.json", tmp_path / "held.png"
    code, out, err = _call(
        [*base, "--model", "diagonal+gravity", "--json", str(held), "--plot", str(png)]
    )
    assert code == 0, err
    assert "zero-length motion (goal = start)" in out
    assert "arrived (stayed within 0.001 rad of the goal): time_scaling" in out
    block = json.loads(held.read_text())["schemes"]["time_scaling"]
    assert block["time_to_goal"] == 0.0 and max(block["final_error"]) < 1e-3
    assert png.read_bytes()[:8] == MAGIC[".png"]
    sag = tmp_path / "sag.json"
    code, out, err = _call([*base, "--paper-defaults", "--json", str(sag)])
    assert code == 0, err
    drift = max(json.loads(sag.read_text())["schemes"]["time_scaling"]["peak_error"])
    assert drift > 1e-3
    line = next(ln for ln in out.splitlines() if "not arrived" in ln)
    assert f"drift up to {drift:.3g} rad" in line and "no gravity term" in line


def test_flat_arm_torque_limits_are_the_urdf_efforts(tmp_path: Path) -> None:
    """The flat arm written by the tests has the efforts FLAT_EFFORT: the URDF reader used as
    the reference above agrees with the constants of test_cli (a check of the reference)."""
    efforts = [j["effort"] for j in _urdf_joints(_flat_arm(tmp_path)).values()]
    assert efforts == list(FLAT_EFFORT)


# ---- robots -v on files that do not load as they are ------------------------------------------
def test_robots_verbose_on_a_file_that_is_not_a_urdf_exits_2(tmp_path: Path) -> None:
    """'robots -v FILE' where FILE is not XML: exit 2, as 'run FILE' does, with one error line
    naming the file and the reason, and nothing on stdout."""
    bad = tmp_path / "notes.urdf"
    bad.write_text("this is not XML\n")
    code, out, err = _call(["robots", "-v", str(bad)])
    _check_one_line_error(code, out, err, rf"'{re.escape(str(bad))}': malformed XML")
    assert out == ""
    code, out, err = _call(["run", str(bad), "--goal", "0"])
    _check_one_line_error(code, out, err, "malformed XML")


def test_robots_verbose_lists_the_joints_of_a_file_whose_efforts_are_all_zero(
    tmp_path: Path,
) -> None:
    """A URDF whose <limit effort> are all 0 cannot run as it is, but 'robots -v' still lists its
    joints in order (names and limits as in the XML, effort ±0) and says to give --torque-max
    with one value per joint; 'run' with --torque-max in that order then runs."""
    text = re.sub(r'effort="[^"]*"', 'effort="0"', TWO_LINK_URDF.read_text())
    urdf = tmp_path / "no_effort.urdf"
    urdf.write_text(text)
    code, out, err = _call(["robots", "-v", str(urdf)])
    assert code == 0, err
    rows = [ln.split() for ln in out.splitlines() if re.match(r"\s+q\d+\s", ln)]
    assert [r[1] for r in rows] == list(_urdf_joints(urdf))
    assert all(r[6] == "±0" for r in rows), rows
    assert "--torque-max with 2 values, one per joint in this order" in out
    code, out, err = _call(["run", str(urdf), "--goal", "0.1,0.1", "--torque-max", "45,4", *DT])
    assert code == 0, err


# ---- run: the plan first, the times, one closing line; 'paper' as a robot name -----------------
def test_run_prints_the_plan_before_it_simulates(monkeypatch: pytest.MonkeyPatch) -> None:
    """Before the simulation starts, 'run' has printed the plan: its t_f, and the joint whose
    limit caps it. Paper arm, Section 6 task: s̈_max = min(45 / (2.0 · 1), 4 / (0.1 · 1)) =
    22.5 is joint 1's torque (eq. 13, a_i = 1), t_f = 2 sqrt((s_f − s_0) / 22.5) = 0.3736 s."""
    import sys

    import timescale.experiment as experiment

    seen: list[str] = []

    def stop_at_start(*args: Any, **kwargs: Any) -> Any:
        seen.append(sys.stdout.getvalue())  # type: ignore[attr-defined]
        raise KeyboardInterrupt

    monkeypatch.setattr(experiment, "run", stop_at_start)
    code, out, _ = _call(["run", "paper"])
    assert code == 130 and seen == [out]
    first, second = out.splitlines()[:2]
    m = re.match(
        r"plan: t_f = (\d\.\d+) s \(bang-bang for the nominal model m̂\); simulating 1 s$", first
    )
    assert m, first
    assert float(m.group(1)) == pytest.approx(2 * math.sqrt((math.pi / 4) / 22.5), abs=1e-4)
    assert second == "  capped accelerating and braking by joint1's torque [-45, 45] N m"


def test_run_paper_is_the_section_6_task_and_ends_with_one_line(tmp_path: Path) -> None:
    """'run paper' (a name, as 'bench --robots paper' and 'sweep paper' take it) is the paper's
    Section 6 task: g = 9.8, m̂ = (2.0, 0.1), gains (37), t_s = 0.1868 s (eq. 36). Its output ends
    with the times (simulating, writing the one file, the whole command; the first two add up to
    no more than the last) and one closing line whose worst
    limit ratios are the JSON's peak |q̇_i|/v_max,i and |τ_i|/τ_max,i."""
    js = tmp_path / "s.json"
    code, out, err = _call(["run", "paper", "--dt", "2e-4", "--json", str(js)])
    assert code == 0, err
    s = json.loads(js.read_text())
    assert s["gravity"] == 9.8 and s["nominal_inertia"] == [2.0, 0.1]
    assert s["gains"]["kp"] == [4000.0, 4000.0] and s["gains"]["kv"] == [10.0, 10.0]
    assert round(s["plan"]["t_switch"], 4) == 0.1868
    lines = out.splitlines()
    m = re.fullmatch(
        r"\((\d+\.\d) s simulating, (\d+\.\d) s writing 1 file; (\d+\.\d) s wall in all, "
        r"loading included\)",
        lines[-2],
    )
    assert m, lines[-2]
    simulating, writing, wall = (float(x) for x in m.groups())
    assert simulating + writing <= wall + 0.1
    block = s["schemes"]["time_scaling"]
    v = max(np.array(block["peak_velocity"]) / np.array(s["velocity_max"]))
    tau = max(np.array(block["max_abs_torque"]) / np.array(s["torque_max"]))
    assert not block["arrived"]  # the paper's controller: no gravity term
    assert lines[-1].startswith("result: time_scaling did not arrive (see above); ")
    assert f"|q̇|/v_max {v:.3f} (" in lines[-1] and f"|τ|/τ_max {tau:.3f} (" in lines[-1]


README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_run_example_prints_what_the_readme_shows() -> None:
    """The README's '$ timescale run paper ...' example, run as written: every line it shows
    (but '…' and the wall time) is printed as shown, and the commands of its Use block name
    'run paper' as the paper's task."""
    text = README.read_text(encoding="utf-8")
    use = text.split("## Use", 1)[1].split("```bash", 1)[1].split("```", 1)[0]
    assert re.search(r"^timescale run paper\s+# the paper's Section 6 task", use, re.M)
    m = re.search(r"```\n\$ (timescale run paper[^\n]*)\n(.*?)```", text, re.S)
    assert m, "the README's example of 'run paper' output"
    argv = m.group(1).split()[1:]
    shown = [x for x in m.group(2).splitlines() if x not in ("…",) and "s wall in all" not in x]
    code, out, err = _call(argv)
    assert code == 0, err
    printed = out.splitlines()
    for line in shown:
        if line.startswith("result:"):  # the numbers, to the digits shown
            assert printed[-1] == line, (printed[-1], line)
        else:
            assert line in printed, line


def test_paper_checks_each_of_its_files_before_any_work(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """'paper --out DIR' where one of the files it writes cannot be (a folder named
    fig5_time_scaling.png sits in DIR): exit 2 with one line naming that file, before the run
    starts (experiment.run is never called), and DIR holds only what was there."""
    import timescale.experiment as experiment

    def never(*args: Any, **kwargs: Any) -> Any:
        raise AssertionError("the run started although an output cannot be written")

    monkeypatch.setattr(experiment, "run", never)
    out = tmp_path / "p"
    (out / "fig5_time_scaling.png").mkdir(parents=True)
    code, stdout, err = _call(["paper", "--out", str(out)])
    _check_one_line_error(code, stdout, err, r"fig5_time_scaling\.png': is a directory")
    assert [p.name for p in out.iterdir()] == ["fig5_time_scaling.png"]


def test_help_wording_names_defaults_and_choices() -> None:
    """Help texts say what a default is (no '(default: default)'), sweep --model lists its
    choices, and sweep's --start default is worded as run's (the same rule, robot.neutral)."""
    from test_cli import _subparser

    def helps(command: str) -> dict[str, str]:
        return {
            a.option_strings[0]: a.help or ""
            for a in _subparser(command)._actions
            if a.option_strings
        }

    run_help, sweep_help = helps("run"), helps("sweep")
    assert all("(default: default)" not in h for h in (*run_help.values(), *sweep_help.values()))
    assert "diagonal, diagonal+gravity, full" in sweep_help["--model"]
    assert "zero, clipped into the joint limits" in run_help["--start"]
    assert "zero, clipped into the joint limits" in sweep_help["--start"]


def test_a_seven_joint_summary_keeps_each_vector_on_one_line() -> None:
    """print_summary writes goal and m̂ of a 7-joint arm on one line each (numpy wrapped them),
    to 4 decimals."""
    from timescale.cli.common import _vector

    seven = [0.1234567, 2.345678, 0.0123, 1.5, 0.25, 3.75, 0.015625]
    text = _vector(seven)
    assert "\n" not in text and text.count(",") == 6
    assert np.allclose([float(x) for x in text.strip("[]").split(",")], seven, rtol=0, atol=5e-5)


def test_bench_header_names_every_missing_optional_part_with_its_install_command() -> None:
    """The benchmark's header line names numba's and toppra's versions; each one missing is
    named on a line of its own with the pip command of the extra that brings it (pyproject's
    [project.optional-dependencies], read here as TOML), and Numba switched off says so."""
    import tomllib

    from timescale.studies.bench import format_bench, machine

    extras = tomllib.loads((README.parent / "pyproject.toml").read_text())["project"][
        "optional-dependencies"
    ]
    doc = {"machine": machine(), "settings": {"quick": True}, "quality": [], "cost": []}
    doc["wall_seconds"] = 1.0
    for numba, toppra, used in (
        (None, None, False),
        ("0.60", "0.6.10", False),
        ("0.60", None, True),
    ):
        doc["machine"] = {**machine(), "numba": numba, "toppra": toppra, "numba_used": used}
        lines = format_bench(doc).splitlines()
        assert f"numba {numba or '(not installed)'}" in lines[0]
        missing = [x for x in lines if x.startswith("  missing: ")]
        want = [d for d, v in (("numba", numba), ("toppra", toppra)) if v is None]
        assert [x.split()[1] for x in missing if "not installed" in x] == want
        for x in missing:
            name = x.split()[1]
            if "not installed" in x:
                extra = re.search(r"pip install 'timescale\[(\w+)\]'", x)
                assert extra and any(d.startswith(name) for d in extras[extra.group(1)]), x
        assert any("TIMESCALE_NUMBA=0" in x for x in missing) == (numba is not None and not used)


def test_readme_paper_defaults_example_prints_what_the_readme_says() -> None:
    """The README's '--paper-defaults' line of its Use block, run as written: m̂ and t_s are the
    values the README gives for it (the paper's law with the URDF's m̂ and g = 9.81), not the
    paper's (2.0, 0.1) and 0.1868 s, which 'run paper' prints."""
    text = README.read_text(encoding="utf-8")
    use = text.split("## Use", 1)[1].split("```bash", 1)[1].split("```", 1)[0]
    line = next(x for x in use.splitlines() if "--paper-defaults" in x)
    argv = line.split("#", 1)[0].split()[1:]
    flat = " ".join(text.split())
    assert "m̂ the largest diagonal of M(q) along the line, (2.52, 0.099) there" in flat
    assert "hence t_s = 0.2097 s" in flat
    code, out, err = _call(argv)
    assert code == 0, err
    m = re.search(r"^nominal m̂ \[(\S+), (\S+)\]$", out, re.M)
    assert m, out
    assert (round(float(m.group(1)), 2), round(float(m.group(2)), 3)) == (2.52, 0.099)
    assert re.search(r"^plan: t_s = 0\.2097 s", out, re.M), out


def test_the_paper_arm_has_one_set_of_names_in_every_command() -> None:
    """'paper' and 'two_link_direct_drive' (any case) name the same arm in bench --robots, as
    'paper' does in run, robots and sweep; an unknown bench name lists both."""
    from timescale.exceptions import SettingsError
    from timescale.studies.bench import bench_arm

    assert bench_arm("two_link_direct_drive") is bench_arm("paper") is bench_arm("PAPER")
    with pytest.raises(SettingsError, match=r"paper \(or two_link_direct_drive\)"):
        bench_arm("paper_arm")
    code, out, err = _call(["robots", "paper"])
    assert code == 0 and re.search(rf"^{TWO_LINK}\s+2\s", out, re.M), out + err
