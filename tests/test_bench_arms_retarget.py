"""Tests of the retarget matrix (``timescale bench --arms --retarget``,
timescale.studies.bench.arms_retarget), as fast cases; the full matrix is a benchmark, run by
hand.

- the retargets are seeded (by the seed, the arm and the pair's draw alone): the time's
  fraction inside U(0.2, 0.8), the new goal inside each joint's range less the margin, on the
  line matrix's own pairs;
- a small arm's rows (both run: the first was refused before the lead-in was sized by the
  plan's deceleration): arrived at the new goal, the reference's jump ≤ 1e-9, the time from the
  retarget no shorter than the exact optimum, the retarget at the fraction of the first plan;
  the summary judges the issue's targets and the jump, the text has the row and the targets;
- a new goal the arm cannot hold on the line to it from the retarget (assumption (3)) is
  redrawn, and the pair refused after RETARGET_DRAWS such goals, as a line pair is;
- the command line: ``--retarget`` only with ``--arms`` and not with ``--via``, one line each.
"""

from __future__ import annotations

import contextlib
import io
from typing import Any

import numpy as np
import pytest

from timescale.cli import main
from timescale.studies.bench import arms_retarget
from timescale.studies.bench.arms import _box, _robot, chain_names, draw_pairs
from timescale.studies.bench.arms_via import VIA_MARGIN

#: a generated 3-joint arm: every pair feasible (assumption (3) holds on its whole box)
SMALL = chain_names(1, 0)[0]


def test_retargets_are_seeded_inside_the_window_and_the_limits() -> None:
    """The same seed gives the same retargets, another seed others; each pair is the line
    matrix's (its draw, start and goal), its fraction in [0.2, 0.8], its new goal inside
    [q_lower + m Δ, q_upper − m Δ]; a pair's retarget does not change when fewer are drawn."""
    lo, hi = _box(_robot(SMALL))
    pairs = arms_retarget.draw_retarget_pairs(SMALL, 3, seed=0)
    assert pairs == arms_retarget.draw_retarget_pairs(SMALL, 3, seed=0)
    other = arms_retarget.draw_retarget_pairs(SMALL, 3, seed=1)
    assert [p.new_goal for p in pairs] != [p.new_goal for p in other]
    line = draw_pairs(SMALL, 3, seed=0, draw="loguniform")
    assert [(p.draw, p.start, p.goal) for p in pairs] == [(p.draw, p.start, p.goal) for p in line]
    assert arms_retarget.draw_retarget_pairs(SMALL, 1, seed=0)[0] == pairs[0]
    span = hi - lo
    for p in pairs:
        assert 0.2 <= p.fraction <= 0.8
        goal = np.array(p.new_goal)
        assert np.all(goal >= lo + VIA_MARGIN * span - 1e-12)
        assert np.all(goal <= hi - VIA_MARGIN * span + 1e-12)


@pytest.fixture(scope="module")
def small_doc() -> dict[str, Any]:
    """The matrix on the small arm, two pairs, in this process (the first one's retarget was
    refused while the lead-in was sized by the torque at q₀ alone: README, the retarget
    matrix)."""
    return arms_retarget.run_retarget_matrix([SMALL], pairs=2, workers=1)


def test_a_small_arm_arrives_at_its_new_goal_without_a_jump(small_doc: dict[str, Any]) -> None:
    """Both rows (defaults, time scaling; the first one's retarget refused before the moving
    start's lead-in was sized by the plan's own deceleration): arrived, jump ≤ 1e-9, t@band
    from the retarget ≥ the exact optimum's own time into the band from the reference's state,
    the retarget at the drawn fraction of the first plan's t_f (to a step), the torque within
    its limits; no error; the summary's targets include the jump's and the issue's 95 % and
    1.3, and the text shows them."""
    assert small_doc["summary"]["errors"] == 0
    for row in small_doc["rows"]:
        assert "error" not in row, row
        assert (row["config"], row["scheme"]) == ("defaults", "time_scaling")
        assert row["arrived"], row["verdict"]
        assert max(row["jump_position"], row["jump_velocity"]) <= 1e-9
        assert row["ratio"] == row["time_to_band"] / row["optimum"]
        assert row["time_to_band"] >= row["optimum_at_band"] - row["dt"]  # nothing beats it
        at = row["retarget_fraction"] * row["t_final"]
        assert at <= row["retarget_time"] < at + row["dt"] + 1e-12
        assert row["torque_ratio"] <= 1 + 1e-9
    targets = small_doc["summary"]["targets"]
    jump = targets["every run and scheme: the reference's jump at the retarget"]
    assert jump["met"] and jump["limit"] == 1e-9
    arrived = targets["defaults: time_scaling arrived share"]
    assert arrived["limit"] == 0.95
    assert arrived["value"] == 1.0 and arrived["met"]  # of every drawn retarget
    assert small_doc["summary"]["by_scheme"]["defaults/time_scaling"]["arrived_share"] == 1.0
    assert targets["defaults: time_scaling median t@1e-3 / optimum"]["limit"] == 1.3
    text = arms_retarget.format_retarget_matrix(small_doc)
    assert "Retarget matrix: 1 arms" in text and "the reference's largest jump" in text
    assert "defaults: time_scaling arrived share: 1 (target ≥ 0.95) met" in text


@pytest.mark.parametrize(
    ("argv", "match"),
    [
        (["bench", "--retarget"], "--retarget: only with --arms"),
        (["bench", "--arms", "--retarget", "--via", "2"], "--retarget: not with --via"),
    ],
)
def test_bad_retarget_options_are_one_line_errors(argv: list[str], match: str) -> None:
    """--retarget without --arms, or with --via: exit 2 and one line naming it."""
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = main(argv)
    lines = err.getvalue().strip().splitlines()
    assert code == 2 and len(lines) == 1 and match in lines[0], err.getvalue()


def test_a_new_goal_the_arm_cannot_hold_on_the_way_is_redrawn_then_refused() -> None:
    """The paper's arm (45 N m at joint 1, stretched where gravity takes nearly all of it):
    every retarget pair the matrix keeps has a new goal whose straight line from the first
    plan's q at the retarget keeps assumption (3) (check_gravity_margin, the line matrix's own
    test of its pairs); seed 1's pair finds none in RETARGET_DRAWS goals and is refused with
    the one-line error naming joint 1, as a refused line pair is, its start and goal those of
    the line matrix."""
    from timescale.experiment import check_gravity_margin, prepare
    from timescale.plan.path import LinePath
    from timescale.studies.bench.arms import pair_task

    name = "two_link_direct_drive"
    robot = _robot(name)
    kept, refused = 0, 0
    for seed in (0, 1, 2):
        line = [p for p in draw_pairs(name, 1, seed, "loguniform")]
        pairs = arms_retarget.draw_retarget_pairs(name, 1, seed)
        assert [(p.start, p.goal) for p in pairs] == [(p.start, p.goal) for p in line]
        for p, q in zip(pairs, line, strict=True):
            if q.refused is not None:
                assert p.refused == q.refused
                continue
            plan = prepare(pair_task(p, "defaults", ("time_scaling",)))[0]
            there = np.asarray(plan.path(plan.sample(p.fraction * plan.duration)[0], 0))
            if p.refused is None:
                check_gravity_margin(robot, LinePath.between(there, np.array(p.new_goal)))
                kept += 1
            else:
                assert seed == 1 and "joint1" in p.refused and "assumption (3)" in p.refused
                refused += 1
                with pytest.raises(Exception, match="assumption"):
                    check_gravity_margin(robot, LinePath.between(there, np.array(p.new_goal)))
    assert kept >= 1 and refused == 1
