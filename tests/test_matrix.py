"""Tests of the arm matrix (``timescale bench --arms``, timescale.studies.bench.arms), as a few
fast regression cases; the full matrix is a benchmark, run by hand, never a timed test.

- the seeded pairs lie inside the joint limits, repeat for a seed, and a pair that breaks
  assumption (3) (checked here with the Appendix's closed-form gravity) is refused and
  counted apart;
- z1 and xarm7 pairs that the paper's configuration (the old defaults) left far from the goal
  arrive with the defaults, with the reference inside the velocity limits, no torque beyond a
  limit and never before 0.95 × the exact-model optimum; on the paper's arm the paper's
  configuration stops short of the band, with its cause line in the row.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import reference_two_link as ref

from timescale.cli import main
from timescale.model.robot import Robot, project_robots_dir
from timescale.sim.result import SimulationResult
from timescale.studies.bench.arms import draw_pairs

#: joint 1 of the paper's arm with 44 N m instead of 45: gravity (up to 40 N m) + f_C = 7.5 N m
#: cannot be held on much of the range
WEAK_EFFORT = 44.0


def _weak_arm(folder: Path) -> Path:
    text = (project_robots_dir() / "two_link_direct_drive.urdf").read_text()
    first = text.index('effort="45')
    end = text.index('"', first + len('effort="'))
    weak = folder / "weak_two_link.urdf"
    weak.write_text(text[:first] + f'effort="{WEAK_EFFORT:g}' + text[end:])
    return weak


def test_pairs_are_seeded_inside_the_limits_and_refusals_counted_apart(tmp_path: Path) -> None:
    """draw_pairs: the same seed draws the same pairs, inside the joint limits; a pair is refused
    exactly when f_C1 + max_line |g_1| ≥ τ_1^max (Appendix gravity, g = 9.81, 21 points along
    the line), with the one-line error of assumption (3) naming the joint; it keeps drawing
    until 3 pairs are feasible or 12 were drawn. The stream depends on the file's name, not on
    the temporary folder it sits in (it did once, and the count then varied between runs)."""
    urdf = str(_weak_arm(tmp_path))
    pairs = draw_pairs(urdf, 3, seed=0)
    assert pairs == draw_pairs(urdf, 3, seed=0)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    moved = draw_pairs(str(_weak_arm(elsewhere)), 3, seed=0)
    assert [(p.start, p.goal, p.refused) for p in moved] == [
        (p.start, p.goal, p.refused) for p in pairs
    ]
    assert pairs != draw_pairs(urdf, 3, seed=1)
    for seed in range(6):
        drawn = draw_pairs(urdf, 3, seed=seed)
        feasible = sum(p.refused is None for p in drawn)
        assert feasible == 3 or (feasible < 3 and len(drawn) == 12), (seed, feasible, len(drawn))
    assert sum(p.refused is None for p in pairs) == 3
    refused = [p for p in pairs if p.refused is not None]
    assert refused, "the weak joint should refuse some of the draws"
    for p in pairs:
        start, goal = np.array(p.start), np.array(p.goal)
        assert np.all(np.abs(start) <= math.pi) and np.all(np.abs(goal) <= math.pi)
        line = [start + s * (goal - start) for s in np.linspace(0.0, 1.0, 21)]
        g1 = max(abs(ref.gravity_torque(q, 9.81)[0]) for q in line)
        infeasible = g1 + ref.FC[0] >= WEAK_EFFORT
        assert (p.refused is not None) == infeasible, (p, g1)
        if p.refused is not None:
            assert "assumption (3)" in p.refused and "joint1" in p.refused


def _matrix(tmp_path: Path, robots: str, configs: str) -> tuple[dict[str, Any], str]:
    """``timescale bench --arms --robots ROBOTS --pairs 1 --configs CONFIGS --scheme
    time_scaling --workers 1 --json FILE``: (the JSON document, the printed text)."""
    out = tmp_path / "m.json"
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf), contextlib.redirect_stderr(io.StringIO()):
        code = main(
            [
                "bench", "--arms", "--robots", robots, "--pairs", "1",
                "--configs", configs, "--scheme", "time_scaling",
                "--workers", "1", "--json", str(out),
            ]
        )  # fmt: skip
    assert code == 0
    return json.loads(out.read_text()), buf.getvalue()


def test_z1_and_xarm7_arrive_with_the_defaults(tmp_path: Path, arm: Callable[[str], Robot]) -> None:
    """timescale bench --arms on one seeded pair of z1 and of xarm7, time scaling, the defaults
    (the paper's configuration, the old defaults of run, left both far from the goal: 97 and
    158 s of simulation to show it, so that contrast is kept on the paper's arm below): both
    arrive, the reference stays within the velocity limits (≤ 1 + 1e-9), no torque passes a
    limit, the band is not reached before 0.95 × the exact-model optimum; the JSON holds rows
    and a summary with the targets."""
    arm("z1"), arm("xarm7")  # skip without example-robot-data
    doc, text = _matrix(tmp_path, "z1,xarm7", "defaults")
    rows = {(r["robot"], r["config"]): r for r in doc["rows"]}
    assert set(rows) == {(a, "defaults") for a in ("z1", "xarm7")}
    for name in ("z1", "xarm7"):
        after = rows[(name, "defaults")]
        assert after["arrived"] is True and after["verdict"] is None
        assert after["max_reference_velocity_ratio"] <= 1 + 1e-9
        assert after["torque_ratio"] <= 1 + 1e-9
        assert after["ratio"] >= 0.95
    summary = doc["summary"]
    assert summary["by_scheme"]["defaults/time_scaling"]["arrived"] == 2
    assert summary["targets"]["defaults: time_scaling arrived share"]["met"] is True
    assert "Targets" in text and "z1" in text


def test_the_paper_configuration_leaves_the_paper_arm_short_with_a_cause_line() -> None:
    """A matrix pair of the paper's arm (the paper's own motion, (0, 0) → (π/4, π/4), g = 9.81)
    under the defaults and the paper's configuration, time scaling: with the paper's (diagonal
    model, no arrival parts) the arm stops short of the 1e-3 band (the gravity offset g/k_p
    and the Coulomb dead band f_C/k_p of joint 1) and its row carries the cause line naming
    the joint; with the defaults it arrives. Neither passes a velocity or torque limit."""
    from timescale.studies.bench.arms import Pair, run_pair

    pair = Pair("two_link_direct_drive", 0, (0.0, 0.0), (math.pi / 4, math.pi / 4))
    rows = {r["config"]: r for r in run_pair(pair, ["defaults", "paper"], ["time_scaling"])}
    assert set(rows) == {"defaults", "paper"}
    before, after = rows["paper"], rows["defaults"]
    assert before["arrived"] is False and before["time_to_band"] is None
    assert "time_scaling did not arrive: joint joint1" in before["verdict"]
    assert after["arrived"] is True and after["verdict"] is None
    for row in (before, after):
        assert row["max_reference_velocity_ratio"] <= 1 + 1e-9
        assert row["torque_ratio"] <= 1 + 1e-9


@pytest.mark.parametrize("bad", [["--configs", "fastest"], ["--pairs", "0"]])
def test_bad_matrix_options_are_one_line_errors(bad: list[str]) -> None:
    """An unknown configuration or no pairs: exit 2 with one line naming the option."""
    err = io.StringIO()
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
        code = main(["bench", "--arms", "--robots", "z1", *bad])
    assert code == 2
    assert err.getvalue().count("\n") == 1 and bad[0] in err.getvalue()


def _time_scaling_on_pair(
    robot: Robot, name: str, draw: int, **settings: Any
) -> tuple[SimulationResult, float]:
    """Time scaling on matrix pair ``draw`` (seed 0) of ``name`` with the defaults and
    ``settings``, into the 1e-3 band and at rest there: (its result, t@1e-3 / the exact-model
    optimum under the task's limits), after checking it arrived with no reference beyond a
    velocity limit and no torque beyond a limit."""
    from timescale.experiment import Task, run, task_limits
    from timescale.plan.optimum import time_optimal_line

    pair = next(p for p in draw_pairs(name, 3, seed=0) if p.draw == draw)
    assert pair.refused is None
    start, goal = np.array(pair.start), np.array(pair.goal)
    task = Task(robot, start, goal, goal_tol=1e-3, stop_at_rest=True, **settings)
    res = run(task).results["time_scaling"]
    optimum = time_optimal_line(robot, start, goal, limits=task_limits(task)).duration
    reached = res.time_to_goal(1e-3)
    assert reached is not None and res.arrived(1e-3)
    _, ref_ratio = res.velocity_ratios()
    assert ref_ratio is not None and ref_ratio <= 1 + 1e-9
    torque = np.maximum(res.tau / res.torque_max, res.tau / res.torque_min)
    assert float(np.max(torque)) <= 1 + 1e-9
    return res, reached / optimum


@pytest.mark.parametrize(
    ("name", "draw"), [("so101", 0), ("finger_edu", 0), ("finger_edu", 1), ("finger_edu", 2)]
)
def test_short_motions_reach_the_band_with_the_optimum(
    name: str, draw: int, arm: Callable[[str], Robot]
) -> None:
    """Matrix pairs (seed 0) of the two arms with the shortest motions, with the best options
    (--model full --plan optimum): so101's optimum takes 0.19 s, finger_edu's 1.4–7 ms (its
    URDF gives 1000 N m to a 5e-3 kg m² finger). The arm reaches the 1e-3 band within 1.05 × the
    exact-model optimum under the same limits, and ends at rest there, with no reference beyond
    a velocity limit and no torque beyond a limit. With the loops timed for a 1 s motion (the
    velocity bound's 1 ms bend, the braking law's 200 1/s) so101 and finger_edu's draw 1 took
    1.055 × and 13.3 ×. finger_edu's draw 0 took 1.14 × while the velocity barrier held the
    reference back where the optimum meets its velocity cap at full acceleration (see
    base.scale_velocity_interval), draw 2 1.20 × while the full model's loop was capped at
    1000 rad/s (experiment.motion_omega)."""
    _, ratio = _time_scaling_on_pair(
        arm(name), name, draw, schemes=("time_scaling",), model="full", plan="optimum"
    )
    assert ratio <= 1.05


def test_the_friction_speed_cap_is_taken_in_the_direction_of_motion(
    arm: Callable[[str], Robot],
) -> None:
    """talos' matrix pair 8 (seed 0) with the defaults: the nominal plan's friction-speed cap
    of arm_left_5_joint is the speed its torque holds moving up (1.5 rad/s,
    experiment.friction_speed), not the two-sided holding torque's 1.16 rad/s. Time scaling
    arrives within 1.3 × the optimum (1.58 × with the two-sided cap), the arm within 1.05 × its
    velocity limits, no reference beyond them and no torque beyond a limit."""
    res, ratio = _time_scaling_on_pair(
        arm("talos_left_arm"), "talos_left_arm", 8, schemes=("time_scaling",)
    )
    assert ratio <= 1.3
    arm_ratio, _ = res.velocity_ratios()
    assert arm_ratio is not None and arm_ratio <= 1.05
