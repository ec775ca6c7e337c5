"""The figures of timescale.show.plots: ``timescale run --plot`` (the overview) and the paper's
Figs. 3–7, checked on the matplotlib objects (axis limits, tick labels, legends) and on the
pixels Agg draws.

The runs are real: so101 from rest to (0.5, -0.5, 0.5, -0.5, 0.5) rad (a plan of about 0.07 s
in a 1 s run, c(t) within 0.01 of 1), and the paper's Section 6.
"""

from __future__ import annotations

from functools import cache
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from timescale.experiment import Report

matplotlib = pytest.importorskip("matplotlib")
matplotlib.use("Agg", force=True)
import matplotlib.pyplot as plt  # noqa: E402

from timescale.show import plots  # noqa: E402

SO101_GOAL = np.array([0.5, -0.5, 0.5, -0.5, 0.5])
GOAL_TOL = 1e-3


@cache
def _so101(accel_max: float | None = None) -> Report:
    from timescale.exceptions import RobotLoadError, UnknownRobotError
    from timescale.experiment import Task, parse_schemes, run
    from timescale.model.catalogue import load_robot

    try:
        robot = load_robot("so101", geometry=False)
    except (UnknownRobotError, RobotLoadError):
        pytest.skip("so101 (example-robot-data) is not available")
    task = Task(
        robot,
        np.zeros(robot.n),
        SO101_GOAL,
        schemes=parse_schemes("all"),
        accel_max=accel_max,
        goal_tol=GOAL_TOL,
    )
    return run(task)


@pytest.fixture(scope="module")
def so101_report() -> Report:
    """``_so101()``: the module's so101 run, made once; its tests stay on one xdist worker
    (tests/conftest.py, SHARED_FIXTURES), where each worker made it before."""
    return _so101()


def _overview(report: Report, **kw: Any) -> Any:
    fig = plots.overview(
        report.results, robot=report.task.robot, goal_tol=report.task.goal_tol, **kw
    )
    fig.canvas.draw()  # tick labels and offset texts exist once drawn
    return fig


def _legend_entries(fig: Any) -> list[tuple[tuple[Any, ...], str]]:
    """(the artists drawn as the entry's key, its label) of every legend of the figure (the
    figure's and the axes'), read from what the legend draws."""
    from matplotlib.offsetbox import DrawingArea, TextArea

    legends = list(fig.legends) + [ax.get_legend() for ax in fig.axes if ax.get_legend()]
    out = []
    for leg in legends:
        for column in leg._legend_handle_box.get_children():
            for entry in column.get_children():
                key, text = entry.get_children()
                assert isinstance(key, DrawingArea) and isinstance(text, TextArea)
                drawn = tuple(a for a in key.get_children() if a.get_visible())
                out.append((drawn, text.get_text()))
    return out


def test_c_axis_is_fixed_and_honest_when_c_barely_moves(so101_report: Report) -> None:
    """so101's c(t) stays within 0.01 of 1 (the issue saw 1e-5, drawn by matplotlib's own
    scale and offset notation as a fall to -0.05): its axis is [0.9, 1.02] (so the curve reads
    nearly flat at 1, not as a fall), the ticks are the values themselves (no '+1' offset, no
    '1e-5' factor at the axis's end), and no other linear axis has an offset text either."""
    report = so101_report
    c = report.results["time_scaling"].scale
    assert 0 < np.max(np.abs(c - 1)) < 0.01
    fig = _overview(report)
    (ax_c,) = [ax for ax in fig.axes_by_row["c"] if ax.axison]
    assert ax_c.get_ylim() == pytest.approx((0.9, 1.02))
    for ax in fig.axes:
        if not ax.axison:
            continue
        for axis in (ax.xaxis, ax.yaxis):
            assert axis.get_offset_text().get_text() == "", (ax.get_ylabel(), axis)
    labels = [t.get_text() for t in ax_c.get_yticklabels()]
    assert "1.00" in labels and not any("e" in x.lower() for x in labels)
    plt.close(fig)


def test_c_axis_shows_the_paper_dip_whole(paper_report: Report) -> None:
    """The paper's c(t) dips to 0.76: the overview's and Fig. 7's c axis hold all of c and 1.02,
    and go below 0.9 only as far as c does (2 % margin)."""
    c = paper_report.results["time_scaling"].scale
    lo, hi = float(np.nanmin(c)), float(np.nanmax(c))
    assert 0.75 < lo < 0.77 and hi <= 1.0 + 1e-9
    fig = _overview(paper_report)
    (ax_c,) = [ax for ax in fig.axes_by_row["c"] if ax.axison]
    fig7 = plots.scale_plot(paper_report.results["time_scaling"])
    for ax in (ax_c, fig7.axes[0]):
        bottom, top = ax.get_ylim()
        assert bottom < lo and lo - bottom <= 0.02 * (1.02 - lo) + 1e-12 and top == 1.02
        assert ax.yaxis.get_offset_text().get_text() == ""
    plt.close(fig)
    plt.close(fig7)


def test_time_axis_fits_the_motion_and_its_settling(so101_report: Report) -> None:
    """so101's plan is about 0.07 s of a 1 s run: the time axis ends before 0.2 s, after each
    scheme's planned t_f and its time to goal at goal_tol/10 (the settling shown in row 4),
    and the title says how much of the 1 s run is shown."""
    report = so101_report
    fig = _overview(report)
    lo, hi = fig.axes_by_row["q"][0].get_xlim()
    assert lo == 0.0 and hi < 0.2
    for r in report.results.values():
        settled = r.time_to_goal(GOAL_TOL / 10)
        assert settled is not None and r.t_final < settled <= hi
    assert all(ax.get_xlim() == (lo, hi) for ax in fig.axes if ax.axison)
    assert f"t shown to {hi:.3g} s of the 1 s run (settled)" in fig.get_suptitle()
    plt.close(fig)


def test_time_axis_keeps_a_run_that_does_not_settle(paper_report: Report) -> None:
    """Plain tracking on the paper's arm still swings at 1 s (|e_p2| 0.4 rad): the axis is the
    whole run and the title does not claim it settled."""
    fig = _overview(paper_report)
    assert fig.axes_by_row["q"][0].get_xlim() == (0.0, pytest.approx(1.0))
    assert "settled" not in fig.get_suptitle()
    plt.close(fig)


def _style(drawn: tuple[Any, ...]) -> tuple[Any, ...]:
    """What a legend key looks like: each drawn line's colour, style and width."""
    from matplotlib.colors import to_rgba

    return tuple(
        (to_rgba(a.get_color()), a.get_linestyle(), round(a.get_linewidth(), 2))
        for a in drawn
        if a.get_alpha() != 0.0
    )


def test_legend_entries_are_distinct_and_name_the_accel_limit(so101_report: Report) -> None:
    """No two entries of the overview's legends look alike (colour, line style, width; the
    'measured' entry is the joints' colours side by side); with accel_max = 30 rad/s² every
    joint's entry gives |q̈| ≤ 30, without it none does."""
    report = so101_report
    fig = _overview(report)
    entries = _legend_entries(fig)
    styles = [_style(h) for h, lab in entries if lab]
    labels = [lab for _, lab in entries if lab]
    assert len(labels) == 5 + 9  # the joints and the lines
    dupes = [lab for lab, st in zip(labels, styles, strict=True) if styles.count(st) > 1]
    assert not dupes
    assert not any("q̈" in lab for _, lab in entries)
    plt.close(fig)
    fast = _so101(30.0)
    fig = _overview(fast, accel_max=fast.summary["accel_max"])
    joints = [lab for _, lab in _legend_entries(fig) if lab.startswith("q") and ":" in lab]
    assert len(joints) == 5 and all("|q̈| ≤ 30 rad/s²" in lab for lab in joints)
    plt.close(fig)


def _pixels(fig: Any) -> np.ndarray:
    fig.canvas.draw()
    return np.asarray(fig.canvas.buffer_rgba())[..., :3].astype(int)


def test_dashed_reference_shows_where_tracking_is_tight(so101_report: Report) -> None:
    """so101 tracks its reference within 0.01 rad (less than a line's width): the reference
    lines, drawn over the measured ones in a darker shade, change hundreds of the q panels'
    pixels when they are hidden (drawn under, in the joint's own colour, they changed none)."""
    report = so101_report
    assert max(float(np.max(np.abs(r.error))) for r in report.results.values()) < 0.011
    fig = _overview(report)
    refs = [
        ln
        for ax in fig.axes_by_row["q"]
        for ln in ax.get_lines()
        if ln.get_linestyle() == "--" and len(ln.get_xdata()) == len(report.results["tracking"].t)
    ]
    assert len(refs) == 3 * 5
    shown = _pixels(fig)
    for ln in refs:
        ln.set_visible(False)
    hidden = _pixels(fig)
    changed = np.any(shown != hidden, axis=2)
    per_panel = []
    for ax in fig.axes_by_row["q"]:
        x0, y0, x1, y1 = ax.get_window_extent().bounds
        rows = slice(int(shown.shape[0] - y0 - y1), int(shown.shape[0] - y0))
        per_panel.append(int(changed[rows, int(x0) : int(x0 + x1)].sum()))
    assert min(per_panel) > 300, per_panel
    plt.close(fig)


def test_paper_figures_explain_every_line_and_keep_the_data_clear(
    paper_report: Report, tmp_path: Path
) -> None:
    """Figs. 3–7: at 150 dpi or more; each legend lies outside its axes (so it covers no
    curve, e.g. τ1's +45 N m limit line near t = 0.95 s) and names the dotted goal and limit
    lines and the dashed planned t_f line."""
    from PIL import Image

    results = paper_report.results
    figs = {
        "fig3": plots.scheme_plot(results["tracking"]),
        "fig5": plots.scheme_plot(results["time_scaling"]),
        "fig6": plots.error_plot(results),
        "fig7": plots.scale_plot(results["time_scaling"]),
    }
    for name, fig in figs.items():
        fig.canvas.draw()
        with_legend = [ax for ax in fig.axes if ax.get_legend() is not None]
        assert len(with_legend) == (1 if name in ("fig6", "fig7") else 2), name
        for ax in with_legend:
            leg = ax.get_legend()
            box = leg.get_window_extent()
            assert box.x0 >= ax.get_window_extent().x1, name  # right of the data
            assert "planned t_f = 0.3737 s" in [t.get_text() for t in leg.get_texts()]
    texts = [[t.get_text() for t in ax.get_legend().get_texts()] for ax in figs["fig3"].axes]
    assert "goal (dotted)" in texts[0] and "reference q_d (dashed)" in texts[0]
    assert "torque limits (dotted)" in texts[1]
    assert any("|τ| ≤ 45 N m" in x for x in texts[1])
    for fig in figs.values():
        plt.close(fig)
    png = plots.scheme_figure(results["tracking"], tmp_path / "fig3.png")
    with Image.open(png) as im:
        assert round(im.info["dpi"][0]) == plots.PAPER_DPI  # PNG stores dots per metre
        assert plots.PAPER_DPI >= 150 and im.size[0] >= 9 * 150 - 1


# ---- a run along a path through waypoints ----------------------------------------------------
#: three joints through four waypoints: two corners blended (δ = 0.1 and 0.05 rad)
WAYPOINTS = np.array([[0.0, 0.0, 0.0], [1.0, 0.2, -0.3], [1.2, 1.0, 0.1], [0.4, 1.3, 0.9]])


def _along_blend(lag: float = 0.0) -> tuple[Any, dict[str, Any]]:
    """(the blended path, results of tracking and time scaling built by hand along it: the
    reference follows the nominal plan's s(t) along the path, ``lag`` [s] behind for time
    scaling; the arm 0.02 s behind the plan). No controller runs."""
    from timescale.plan.limits import Limits
    from timescale.plan.line_plan import plan_path
    from timescale.plan.path import BlendedPath
    from timescale.sim.result import SimulationResult

    path = BlendedPath.through(WAYPOINTS, (0.1, 0.05))
    plan = plan_path(path, np.ones(3), Limits.torque_only(-np.full(3, 5.0), np.full(3, 5.0)))
    t = np.arange(0.0, plan.duration + 0.5, 1e-3)
    m = t.size
    results = {}
    for scheme, late in (("tracking", 0.0), ("time_scaling", lag)):
        s = plan.at_time(np.maximum(t - late, 0.0))[0]
        q = path(plan.at_time(np.maximum(t - late - 0.02, 0.0))[0])
        results[scheme] = SimulationResult(
            scheme=scheme,
            joint_names=("a", "b", "c"),
            t=t,
            q=q,
            v=np.gradient(q, t, axis=0),
            tau_cmd=np.zeros((m, 3)),
            tau=np.zeros((m, 3)),
            q_ref=path(s),
            v_ref=np.zeros((m, 3)),
            path_parameter=s,
            scale=np.ones(m) if scheme == "time_scaling" else np.full(m, np.nan),
            empty=np.zeros(m, bool),
            start=path.start,
            goal=path.goal,
            torque_min=-np.full(3, 5.0),
            torque_max=np.full(3, 5.0),
            t_final=plan.duration,
            dt=1e-3,
            rate=None,
        )
    return path, results


def _diamonds(ax: Any) -> list[tuple[float, float, Any]]:
    """(t, value, colour) of every diamond marker drawn on ``ax``."""
    return [
        (float(line.get_xdata()[0]), float(line.get_ydata()[0]), line.get_markerfacecolor())
        for line in ax.get_lines()
        if line.get_marker() == "D"
    ]


def test_overview_marks_each_via_waypoint_when_the_reference_passes_it(tmp_path: Path) -> None:
    """Along a blend, each scheme's position panel has, for each via waypoint k (not the start
    nor the goal), a vertical line at the time its reference passes the waypoint's path point
    (waypoint_times: later for the scheme that lags by 0.1 s) and one diamond per joint at
    (that time, q_k,i) in the joint's colour; the legend names the mark, the title the path;
    overview_figure writes the PNG. Without a path (or on the line) nothing is marked."""
    from matplotlib.colors import to_rgba

    path, results = _along_blend(lag=0.1)
    fig = plots.overview(results, goal_tol=GOAL_TOL, along=path)
    for ax, (scheme, r) in zip(fig.axes_by_row["q"], results.items(), strict=True):
        times = r.waypoint_times(path)[1:-1]
        expected = {
            (round(t, 9), round(float(WAYPOINTS[k + 1, i]), 9), to_rgba(f"C{i}"))
            for k, t in enumerate(times)
            for i in range(3)
        }
        got = {(round(t, 9), round(v, 9), to_rgba(c)) for t, v, c in _diamonds(ax)}
        assert got == expected, scheme
        verticals = [
            float(line.get_xdata()[0])
            for line in ax.get_lines()
            if line.get_color() == "0.55" and line.get_linestyle() == "-"
        ]
        assert verticals == pytest.approx(times)
    lagged = results["time_scaling"].waypoint_times(path)[1]
    assert lagged == pytest.approx(results["tracking"].waypoint_times(path)[1] + 0.1, abs=2e-3)
    labels = [lab for _, lab in _legend_entries(fig)]
    assert "waypoint k: the reference passes it, its values q_k" in labels
    assert "via 2 waypoints (blend)" in fig._suptitle.get_text()
    plt.close(fig)
    out = plots.overview_figure(results, tmp_path / "blend.png", along=path)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    from timescale.plan.path import LinePath

    for along in (None, LinePath.between(WAYPOINTS[0], WAYPOINTS[-1])):
        fig = plots.overview(results, goal_tol=GOAL_TOL, along=along)
        assert not any(_diamonds(ax) for ax in fig.axes_by_row["q"])
        plt.close(fig)


def test_overview_marks_each_retarget_on_every_panel_and_names_the_earlier_goals() -> None:
    """With retargets (``run --retarget``: the series' goal is the last one), every panel of
    every scheme has a vertical line at each retarget's time (and none without), the legend
    names the mark, and the title says which goal held until when."""
    _, results = _along_blend(lag=0.0)
    marks = [(0.2, np.array([0.1, 0.2, 0.3])), (0.5, np.array([0.4, 0.5, 0.6]))]

    def retarget_lines(ax: Any) -> list[float]:
        return [
            float(line.get_xdata()[0])
            for line in ax.get_lines()
            if line.get_color() == "tab:purple" and line.get_linestyle() == "-."
        ]

    fig = plots.overview(results, goal_tol=GOAL_TOL, retargets=marks)
    panels = [ax for axs in fig.axes_by_row.values() for ax in axs if ax.axison]
    assert panels and all(retarget_lines(ax) == [0.2, 0.5] for ax in panels)
    labels = [lab for _, lab in _legend_entries(fig)]
    assert "retarget: the goal changes, a new plan from the reference" in labels
    title = fig._suptitle.get_text()
    assert "goal (0.1, 0.2, 0.3) until 0.2 s, (0.4, 0.5, 0.6) until 0.5 s" in title
    plt.close(fig)
    fig = plots.overview(results, goal_tol=GOAL_TOL)
    assert not any(retarget_lines(ax) for axs in fig.axes_by_row.values() for ax in axs)
    plt.close(fig)
