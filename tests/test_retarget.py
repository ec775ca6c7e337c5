"""A run whose goal changes mid-motion (:func:`timescale.experiment.run_retargeted`, joined by
:mod:`timescale.sim.retarget`), on the paper's arm (``two_link_direct_drive``, g = 9.8) with
the defaults, from (0, 0) towards (π/4, π/4) and, from 0.15 s on, to (0.3, −0.4):

- the reference's position and velocity are continuous at the retarget (≤ 1e-9, read from the
  series' two rows of the retarget's instant, not from the controller's records), and the new
  plan starts at the old reference's state;
- up to the retarget the run is the run without a retarget, bit for bit;
- every scheme, continuous and sampled, arrives at the new goal within the torque, velocity
  and position limits;
- each retarget's record is sane: t_f > 0, its time the first sample at or after the one asked
  for, the time to the new goal no shorter than the exact optimum from the reference's state;
- the run lasts to the last retarget plus ``default_duration`` of its plan (the rule of a run
  without retargets);
- a reference at a velocity limit to rounding starts the new plan at the limit, one beyond it
  stays beyond (a start above the limits, which the plan brakes from);
- the retarget matrix's UR3 retarget, once refused (a lead-in too short for the plan to brake
  on), plans and arrives within the limits.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from timescale.control import SCHEMES
from timescale.exceptions import ConfigurationError, InfeasibleError, SettingsError
from timescale.experiment import (
    Report,
    Retarget,
    Task,
    check_retargets,
    default_duration,
    retarget_task,
    run,
    run_retargeted,
    task_limits,
    task_path,
)
from timescale.model.robot import Robot
from timescale.sim.retarget import join, jumps

GOAL = np.array([math.pi / 4, math.pi / 4])
NEW_GOAL = np.array([0.3, -0.4])
AT = 0.15  # [s], about a third of the first plan's 0.43 s


def _task(robot: Robot, **kw: object) -> Task:
    return Task(robot, np.zeros(2), GOAL, **kw)  # type: ignore[arg-type]


@pytest.fixture(scope="module")
def continuous(paper_robot: Robot) -> Report:
    """Every scheme, continuous control, one retarget."""
    task = _task(paper_robot, schemes=tuple(SCHEMES))
    return run_retargeted(task, [Retarget(AT, NEW_GOAL)])


@pytest.fixture(scope="module")
def sampled(paper_robot: Robot) -> Report:
    """Time scaling at 1 kHz, two retargets (the second back towards the first goal)."""
    task = _task(paper_robot, rate=1000.0)
    return run_retargeted(task, [Retarget(AT, NEW_GOAL), Retarget(0.4, np.array([0.6, 0.2]))])


def _instants(t: np.ndarray) -> np.ndarray:
    """The rows k whose time is logged again at k + 1 (a retarget's instant)."""
    return np.flatnonzero(t[1:] == t[:-1])


@pytest.mark.parametrize("which", ["continuous", "sampled"])
def test_the_reference_goes_on_without_a_jump(which: str, request: pytest.FixtureRequest) -> None:
    """At each retarget the series holds the instant twice (the old plan's reference, then the
    new one's); their positions and velocities agree within 1e-9, for every scheme, and the
    summary's ``jump`` is that difference."""
    rep: Report = request.getfixturevalue(which)
    for scheme, res in rep.results.items():
        rows = _instants(res.t)
        records = rep.summary["schemes"][scheme]["retargets"]
        assert rows.size == len(records) >= 1
        for k, rec in zip(rows, records, strict=True):
            assert res.t[k] == rec["time"]
            dq = float(np.max(np.abs(res.q_ref[k + 1] - res.q_ref[k])))
            dv = float(np.max(np.abs(res.v_ref[k + 1] - res.v_ref[k])))
            assert dq <= 1e-9 and dv <= 1e-9, (scheme, dq, dv)
            assert float(np.max(np.abs(res.v_ref[k]))) > 0.1  # a retarget while moving
            assert rec["jump"] == {"position": dq, "velocity": dv}
            # the arm's own state is one state, continued: q, q̇ logged alike in both rows
            assert np.array_equal(res.q[k], res.q[k + 1])
            assert np.array_equal(res.v[k], res.v[k + 1])


def test_up_to_the_retarget_it_is_the_run_without_one(
    paper_robot: Robot, continuous: Report
) -> None:
    """Time scaling's rows before the retarget are those of :func:`run` without it, bit for bit
    (the same setup, step and simulator)."""
    plain = run(_task(paper_robot)).results["time_scaling"]
    res = continuous.results["time_scaling"]
    k = int(_instants(res.t)[0]) + 1
    assert np.array_equal(res.t[:k], plain.t[:k])
    assert np.array_equal(res.q[:k], plain.q[:k])
    assert np.array_equal(res.tau[:k], plain.tau[:k])


@pytest.mark.parametrize("which", ["continuous", "sampled"])
def test_every_scheme_arrives_at_the_new_goal_within_the_limits(
    which: str, request: pytest.FixtureRequest, paper_robot: Robot
) -> None:
    """The arm ends at rest within the goal band of the last retarget's goal (the summary's
    verdict, and the last sample against the goal typed), with the applied torque inside the
    robot's limits, the velocities within 1 % of theirs and no position limit crossed."""
    rep: Report = request.getfixturevalue(which)
    last = rep.summary["schemes"]["time_scaling"]["retargets"][-1]["goal"]
    for scheme, block in rep.summary["schemes"].items():
        res = rep.results[scheme]
        assert block["arrived"] and block["verdict"]["arrived"], (scheme, block["verdict"])
        assert float(np.max(np.abs(res.q[-1] - np.array(last)))) <= rep.task.goal_tol
        assert np.all(res.tau <= paper_robot.torque_max + 1e-9)
        assert np.all(res.tau >= paper_robot.torque_min - 1e-9)
        assert block["max_velocity_ratio"] <= 1.01
        assert block["max_position_violation"] == 0.0


@pytest.mark.parametrize("which", ["continuous", "sampled"])
def test_each_retarget_record_is_sane(which: str, request: pytest.FixtureRequest) -> None:
    """Per retarget: the goal as given, its time the first sample at or after the one asked
    for, t_f > 0, and nothing beats the exact optimum from the reference's state
    into the goal band (time_to_goal ≥ optimum_at_band, to a step of the series; the ratios
    are the times over the optimum's t_f and over its own time into the band);
    None only for a retarget whose goal the next one replaced before the arm got there."""
    rep: Report = request.getfixturevalue(which)
    for scheme, block in rep.summary["schemes"].items():
        step = rep.results[scheme].dt if rep.task.rate is None else 1.0 / rep.task.rate
        dt = rep.results[scheme].dt
        for j, rec in enumerate(block["retargets"], start=1):
            assert rec["requested_time"] <= rec["time"] < rec["requested_time"] + step + 1e-12
            assert rec["t_final"] > 0
            assert rec["optimum"] > 0
            ratio = rec["time_to_goal_over_optimum"]
            if ratio is None:  # not in the band for good before the next retarget came
                assert j < len(block["retargets"]) and rec["time_to_goal"] is None
                continue
            assert 0 < rec["optimum_at_band"] <= rec["optimum"]
            assert rec["time_to_goal"] >= rec["optimum_at_band"] - dt, (scheme, rec)
            assert ratio == pytest.approx(rec["time_to_goal"] / rec["optimum"], rel=1e-12)
            at_band = rec["time_to_goal_over_optimum_at_band"]
            assert at_band == pytest.approx(rec["time_to_goal"] / rec["optimum_at_band"])
            assert ratio < 3.0  # and the arm does get there, not only eventually
    assert rep.summary["schemes"]["time_scaling"]["retargets"][0]["goal"] == NEW_GOAL.tolist()


def test_the_run_lasts_to_the_last_retarget_plus_the_default_duration(sampled: Report) -> None:
    """Without a duration the run ends at the last retarget plus max(1 s, 2.5 t_f) of its plan
    (:func:`default_duration`), to a control period."""
    res = sampled.results["time_scaling"]
    rec = sampled.summary["schemes"]["time_scaling"]["retargets"][-1]

    class _Plan:
        duration = rec["t_final"]

    want = rec["time"] + default_duration(_Plan())  # type: ignore[arg-type]
    assert want <= res.t[-1] < want + 1e-3 + 1e-12


def test_bad_retargets_are_refused_before_any_simulation(paper_robot: Robot) -> None:
    """One line each: a time ≤ 0, not finite, not within the given duration, out of order; a
    goal of the wrong length or outside the joint limits (the joint named)."""
    task = _task(paper_robot, duration=1.0)
    cases: list[tuple[list[Retarget], type[Exception], str]] = [
        ([Retarget(0.0, NEW_GOAL)], SettingsError, "retarget 1 time: must be a positive"),
        ([Retarget(math.inf, NEW_GOAL)], SettingsError, "must be a positive, finite"),
        ([Retarget(1.0, NEW_GOAL)], SettingsError, "not within the run's duration 1 s"),
        (
            [Retarget(0.3, NEW_GOAL), Retarget(0.3, GOAL)],
            SettingsError,
            "retarget 2 time: retargets must come in increasing time",
        ),
        ([Retarget(0.2, np.zeros(3))], ConfigurationError, "retarget 1 goal: expected 2 values"),
        (
            [Retarget(0.2, np.array([0.0, 4.0]))],
            ConfigurationError,
            "retarget 1 goal joint 'joint2': outside the joint limits",
        ),
    ]
    for items, error, match in cases:
        with pytest.raises(error, match=match):
            check_retargets(task, items)
        with pytest.raises(error, match=match):
            run_retargeted(task, items)
    with pytest.raises(SettingsError, match="stop_at_rest"):
        check_retargets(dataclasses.replace(task, stop_at_rest=True), [Retarget(0.2, GOAL)])


def test_join_shifts_and_concatenates_and_jumps_reads_the_doubled_instant(
    continuous: Report,
) -> None:
    """join of a run cut in two at row k (the second part on its own clock, its first row the
    cut's instant again) gives the run back with that row doubled; jumps reads 0 there and NaN
    at an instant logged once."""
    res = continuous.results["tracking"]
    k = 500
    t0 = float(res.t[k])
    cut = {
        name: (getattr(res, name)[: k + 1], getattr(res, name)[k:])
        for name in ("q", "v", "tau_cmd", "tau", "q_ref", "v_ref", "path_parameter", "scale")
    }
    cut["empty"] = (res.empty[: k + 1], res.empty[k:])
    first = dataclasses.replace(res, t=res.t[: k + 1], **{n: a for n, (a, _) in cut.items()})
    second = dataclasses.replace(res, t=res.t[k:] - t0, **{n: b for n, (_, b) in cut.items()})
    whole = join([(0.0, first), (t0, second)])
    assert whole.t.size == res.t.size + 1
    assert np.allclose(np.delete(whole.t, k), res.t, rtol=0, atol=1e-12)
    assert np.array_equal(np.delete(whole.q, k, axis=0), res.q)
    assert jumps(whole, whole.t[k]) == (0.0, 0.0)
    assert all(math.isnan(x) for x in jumps(whole, float(whole.t[3])))
    assert whole.t_final == t0 + res.t_final and whole.goal is res.goal


def test_a_reference_at_a_velocity_limit_to_rounding_starts_at_the_limit(
    paper_robot: Robot,
) -> None:
    """retarget_task: a q̇_d beyond v_max,i by 3e-14 (a reference riding the limit, to
    rounding) is scaled into the limits, its direction kept (the lead-in along it unchanged) and
    its size moved by ≤ 2e-12 relative, and the moving start is then planned; one beyond it by
    1e-6 stays as it was (a start above the limits, which the plan brakes), its lead-in from
    q_d too. Under a velocity scale of 0.1 (1 rad/s): at the full 10 rad/s the arm has no room
    to stop before joint1's limit (the moving start's other refusal)."""
    task = _task(paper_robot, velocity_scale=0.1)
    vmax = task_limits(task).velocity_max
    q_d = np.array([0.3, 0.2])
    riding = np.array([-vmax[0] * (1 + 3e-14), 0.5])
    rounded = retarget_task(task, q_d, riding, NEW_GOAL)
    v = rounded.start_velocity
    assert np.all(np.abs(v) <= vmax)
    assert np.max(np.abs(v / np.linalg.norm(v) - riding / np.linalg.norm(riding))) <= 1e-15
    assert abs(np.linalg.norm(v) / np.linalg.norm(riding) - 1.0) <= 2e-12
    assert task_path(rounded).start.tolist() == q_d.tolist()
    beyond = retarget_task(task, q_d, np.array([vmax[0] * (1 + 1e-6), 0.5]), NEW_GOAL)
    assert beyond.start_velocity[0] == vmax[0] * (1 + 1e-6)
    assert task_path(beyond).start.tolist() == q_d.tolist()
    with pytest.raises(InfeasibleError, match="joint1.*cannot stop in time"):
        task_path(retarget_task(task, q_d, np.array([-10.0, 0.5]), NEW_GOAL))


def test_the_matrix_retarget_once_refused_on_ur3_now_plans_and_arrives() -> None:
    """The retarget matrix's UR3 pair (seed 0: 4.95 rad/s at the retarget), refused before
    ("too fast to stop on the path": a lead-in of 0.012 rad sized by the torque at q₀, 2087
    rad/s², where the plan brakes at its following acceleration, 66 rad/s², over 0.19 rad),
    now plans (the lead-in sized by the plan's own deceleration) and arrives at the new goal:
    the reference within the velocity limits, no position violation, |τ| within the limits, the
    reference's jump at the retarget ≤ 1e-9 and its time to the goal no shorter than the
    exact optimum's time into the band."""
    from timescale.studies.bench.arms_retarget import draw_retarget_pairs, run_retarget_pair

    (pair,) = draw_retarget_pairs("ur3", 1, 0)
    (row,) = run_retarget_pair(pair, ("defaults",), ("time_scaling",))
    assert "error" not in row, row.get("error")
    assert row["arrived"]
    assert row["max_reference_velocity_ratio"] <= 1.0 + 1e-9
    assert row["max_position_violation"] == 0.0
    assert row["torque_ratio"] <= 1.0 + 1e-12
    assert max(row["jump_position"], row["jump_velocity"]) <= 1e-9
    assert row["time_to_band"] >= row["optimum_at_band"]


def test_the_page_draws_no_planned_path_for_a_retargeted_run(
    continuous: Report, paper_robot: Robot
) -> None:
    """The Meshcat page (``--html``, ``--view``) draws the plan's path for a plain run and none
    for a retargeted one, whose first path ends at the goal it gave up mid-motion."""
    from timescale.cli.common import _page_path

    assert _page_path(continuous) is None
    plain = run(_task(paper_robot, schemes=("time_scaling",)))
    drawn = _page_path(plain)
    assert drawn is not None and np.array_equal(
        drawn(drawn.path_interval), plain.plan.path(plain.plan.path.path_interval)
    )
