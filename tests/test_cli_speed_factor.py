"""``timescale run --speed-factor T:F`` on the paper's arm (``two_link_direct_drive``, the
defaults, (0, 0) → (π/4, π/4), continuous control), paused at 0.1 s (F = 0) and resumed at
0.6 s (F = 1), for time scaling and plain tracking:

- f follows the set point at the loop's rate limit r = ``stop_rate`` of the plan: each change
  reaches its factor |ΔF| / r after its time (the closed form of a rate limit), recorded in the
  summary; f in the plot's last row and in the report;
- f = 0 holds the reference still: plain tracking's reference velocity is 0 (≤ 1e-9) from when
  f reaches 0 to the resume; time scaling's path point σ = c s(τ) stops too, its velocity
  decaying with c's loop (35) to ≤ 1e-9 by the end of the pause; no sample-to-sample jump of
  the reference's velocity anywhere (a step of f would jump it by a ṡ ΔF);
- within the limits: time scaling's commanded torque never leaves the torque limits (its c̈
  interval is computed from the warped sample), the reference never beyond a velocity limit;
- the arm resumes and arrives, and the plan's end moves by the pause (the clock's integral);
- ``--trajectory`` writes the executed reference (f and c applied) that the series hold at
  its samples (to 1e-9), the planned one with f applied: still during the pause.

(The bad ``--speed-factor`` values are in ``tests/test_cli.py``'s bad-input table.)
"""

from __future__ import annotations

import json
from typing import Any

import numpy as np
import pytest
from cli_call import call_keeping, npz_series

from timescale.model.catalogue import load_robot

ARGV = ["run", "two_link_direct_drive", "--goal", "pi/4,pi/4"]
PAUSE, RESUME = 0.1, 0.6


@pytest.fixture(scope="module")
def paused(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """Time scaling and tracking, paused and resumed: exit code, stdout, JSON, series, the
    trajectory file and the figure."""
    folder = tmp_path_factory.mktemp("speed")
    argv = [*ARGV, "--scheme", "time_scaling,tracking"]
    argv += ["--speed-factor", f"{PAUSE}:0", "--speed-factor", f"{RESUME}:1"]
    argv += ["--json", str(folder / "s.json"), "--npz", str(folder / "s.npz")]
    argv += ["--trajectory", str(folder / "t.json"), "--plot", str(folder / "s.png")]
    import timescale.show.plots as plots

    code, out, err, figures = call_keeping(argv, plots, "overview")
    assert code == 0, err
    series = npz_series(folder / "s.npz")
    from timescale.control.loop import stop_rate
    from timescale.experiment import Task, prepare

    robot = load_robot("two_link_direct_drive", geometry=False)
    plan = prepare(Task(robot, np.zeros(2), np.array([np.pi / 4, np.pi / 4])))[0]
    return {
        "reach": 1.0 / stop_rate(plan),  # |ΔF| / r for a change of 1 [s]
        "out": out,
        "summary": json.loads((folder / "s.json").read_text()),
        "series": series,
        "trajectory": json.loads((folder / "t.json").read_text()),
        "plot": folder / "s.png",
        "figure": figures[0],
    }


def test_f_follows_each_set_point_at_the_rate_limit(paused: dict[str, Any]) -> None:
    """Each change is recorded at its time (on the grid), from the f it found to its factor,
    reached |ΔF| / r later (r the plan's stop_rate, 1/(t_f − t_peak)); the text says so."""
    from timescale.control.loop import stop_rate
    from timescale.experiment import Task, prepare

    robot = load_robot("two_link_direct_drive", geometry=False)
    plan = prepare(Task(robot, np.zeros(2), np.array([np.pi / 4, np.pi / 4])))[0]
    r = stop_rate(plan)
    for block in paused["summary"]["schemes"].values():
        factor = block["speed_factor"]
        assert factor["rate"] == pytest.approx(r, rel=1e-12)
        pause, resume = factor["changes"]
        assert (pause["requested_time"], pause["from"], pause["factor"]) == (PAUSE, 1.0, 0.0)
        assert (resume["requested_time"], resume["from"], resume["factor"]) == (RESUME, 0.0, 1.0)
        for change in (pause, resume):
            assert change["time"] == pytest.approx(change["requested_time"], abs=1e-12)
            assert change["reached"] - change["time"] == pytest.approx(1.0 / r, abs=1e-9)
        assert block["time_to_goal_ratio"] is None  # the pause is in the time
    out = paused["out"].splitlines()
    assert "  speed factor 0 from 0.1 s (f follows at the loop's rate limit)" in out
    lines = [line for line in out if line.startswith("time_scaling   speed factor ")]
    there = f"1 → 0 at {PAUSE:.4f} s: f there at {PAUSE + 1.0 / r:.4f} s"
    assert len(lines) == 2 and there in lines[0], lines


def test_a_pause_holds_the_reference_still_without_a_jump(paused: dict[str, Any]) -> None:
    """From when f reaches 0 to the resume, tracking's reference velocity is ≤ 1e-9 and its
    position fixed; time scaling's path point moves by ≤ 1e-6 over the pause's last 0.2 s and
    its velocity is ≤ 1e-9 at the end; the reference velocity never changes by more than
    0.01 rad/s from one 1e-4 s step to the next (a jump of f would change it by a ṡ ≈ 0.3)."""
    series, summary = paused["series"], paused["summary"]
    for scheme in ("tracking", "time_scaling"):
        t, v_ref = series[f"{scheme}/t"], series[f"{scheme}/v_ref"]
        q_ref = series[f"{scheme}/q_ref"]
        reached = summary["schemes"][scheme]["speed_factor"]["changes"][0]["reached"]
        held = (t >= reached) & (t < RESUME)
        assert held.sum() > 3000
        late = held & (t >= RESUME - 0.2)
        if scheme == "tracking":
            assert np.max(np.abs(v_ref[held])) <= 1e-9
            assert np.ptp(q_ref[held], axis=0).max() <= 1e-12
        else:
            assert np.ptp(q_ref[late], axis=0).max() <= 1e-6
            assert np.max(np.abs(v_ref[held][-1])) <= 1e-9
        assert np.max(np.abs(np.diff(v_ref, axis=0))) <= 0.01, scheme


def test_time_scaling_keeps_its_limits_and_both_arrive(paused: dict[str, Any]) -> None:
    """Time scaling's commanded torque (before the actuator's clip) stays inside ±45, ±4 N m
    through the pause and the resume; no reference beyond a velocity limit; both schemes arrive
    at the goal, and the plan's clock reaches t_f later than the plan's t_f by the time f
    spent below 1, (RESUME + 1/(2r)) − (PAUSE + 1/(2r)) = 0.5 s."""
    robot = load_robot("two_link_direct_drive", geometry=False)
    tau_cmd = paused["series"]["time_scaling/tau_cmd"]
    assert np.all(tau_cmd <= robot.torque_max + 1e-9) and np.all(tau_cmd >= robot.torque_min - 1e-9)
    summary = paused["summary"]
    for scheme, block in summary["schemes"].items():
        assert block["arrived"], block["verdict"]
        assert block["max_reference_velocity_ratio"] <= 1.0 + 1e-9
        delay = block["speed_factor"]["plan_end"] - summary["plan"]["t_final"]
        assert delay == pytest.approx(RESUME - PAUSE, abs=1e-9), scheme


def test_the_trajectory_file_replays_the_executed_reference(paused: dict[str, Any]) -> None:
    """The executed trajectory's positions and velocities at its 100 Hz samples are the saved
    reference's at those times (to 1e-9), time_from_start increases strictly, and the planned
    one (f applied, no c) is still during the pause."""
    doc, series = paused["trajectory"], paused["series"]
    for scheme, traj in doc["executed"].items():
        stamps = np.array(
            [
                p["time_from_start"]["sec"] + 1e-9 * p["time_from_start"]["nanosec"]
                for p in traj["points"]
            ]
        )
        assert np.all(np.diff(stamps) > 0)
        t = series[f"{scheme}/t"]
        k = np.searchsorted(t, stamps - 1e-9)
        assert np.max(np.abs(t[k] - stamps)) <= 1e-9  # the samples are logged instants
        q = np.array([p["positions"] for p in traj["points"]])
        v = np.array([p["velocities"] for p in traj["points"]])
        assert np.max(np.abs(q - series[f"{scheme}/q_ref"][k])) <= 1e-9
        assert np.max(np.abs(v - series[f"{scheme}/v_ref"][k])) <= 1e-9
        planned = doc["planned"][scheme]["points"]
        held = PAUSE + paused["reach"]
        during = [p for p, s in zip(planned, stamps, strict=True) if held <= s < RESUME]
        assert during and max(abs(x) for p in during for x in p["velocities"]) <= 1e-12


def test_the_figure_draws_f_beside_c(paused: dict[str, Any]) -> None:
    """The plot's last row carries f in each scheme's cell (orange, dashed: the series of
    every sample, 1 before the pause, 0 while held, 1 after the resume), c beside it for time
    scaling."""
    assert paused["plot"].stat().st_size > 10_000
    fig, series = paused["figure"], paused["series"]
    for ax, scheme in zip(fig.axes_by_row["c"], ("time_scaling", "tracking"), strict=True):
        (f_line,) = [line for line in ax.get_lines() if line.get_color() == "tab:orange"]
        assert f_line.get_linestyle() == "--"
        t, f = np.asarray(f_line.get_xdata()), np.asarray(f_line.get_ydata())
        assert np.array_equal(t, series[f"{scheme}/t"])
        held, back = PAUSE + paused["reach"], RESUME + paused["reach"]
        assert np.all(f[t <= PAUSE] == 1.0) and np.all(f[(t >= held) & (t <= RESUME)] == 0.0)
        assert np.all(f[t >= back] == 1.0) and np.all((f >= 0) & (f <= 1))
        greens = [line for line in ax.get_lines() if line.get_color() == "tab:green"]
        assert len(greens) == (scheme == "time_scaling")
