"""Tests of the task's path (timescale.experiment.path): through via points it is the public face's
blended or spline path bit for bit, from the CLI too; without via points the straight line."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from timescale.experiment import (
    Task,
)
from timescale.plan.path import LinePath


def _ur5_waypoints() -> np.ndarray:
    return np.array(
        [
            [0.0, -1.2, 1.0, -0.5, 0.3, 0.0],
            [0.6, -1.0, 0.8, -0.7, 0.5, 0.2],
            [1.0, -0.6, 1.2, -0.3, 0.1, 0.4],
            [1.4, -0.9, 0.6, -0.6, 0.4, -0.2],
        ]
    )


def test_task_path_is_the_public_faces_path_bit_for_bit() -> None:
    """Task(start, goal, via, path, max_deviation) and ``timescale run --via/--waypoints`` build
    the same path as ``BlendedPath.through`` / ``SplinePath.through`` of the public face with
    the arm's limits: the same packed arrays, bit for bit; the blend is the default with via
    points, each corner within its max_deviation (default 0.1 rad); 'line' with via points
    stops at every waypoint; without via points the task's path is the straight line."""
    from timescale import BlendedPath, SplinePath
    from timescale.cli import build_parser
    from timescale.cli.run import _task_from_args
    from timescale.experiment import DEFAULT_MAX_DEVIATION, task_path
    from timescale.model.catalogue import load_robot

    robot = load_robot("ur5", geometry=False)
    W = _ur5_waypoints()
    lim = {"lower": robot.q_lower, "upper": robot.q_upper, "joint_names": robot.joint_names}
    task = Task(robot, W[0], W[-1], via=W[1:-1])
    blend = task_path(task)
    ref = BlendedPath.through(W, DEFAULT_MAX_DEVIATION, **lim)
    assert blend.kind == "blend" and np.array_equal(blend.packed(), ref.packed())
    assert np.all(blend.corner_deviation <= DEFAULT_MAX_DEVIATION + 1e-12)
    assert np.max(blend.corner_deviation) > 0.5 * DEFAULT_MAX_DEVIATION  # the arcs are real
    spline = task_path(dataclasses.replace(task, path="spline"))
    assert np.array_equal(spline.packed(), SplinePath.through(W, **lim).packed())
    stops = task_path(dataclasses.replace(task, path="line", max_deviation=0.3))
    assert isinstance(stops, BlendedPath) and len(stops.rests) == W.shape[0] - 2
    assert np.max(np.abs(stops(np.array(stops.rests)) - W[1:-1])) < 1e-12
    line = task_path(Task(robot, W[0], W[-1], path="blend"))
    assert isinstance(line, LinePath)
    assert np.array_equal(line.a, LinePath.between(W[0], W[-1]).a)

    def q(row: np.ndarray) -> str:
        return ",".join(repr(float(x)) for x in row)

    via = ";".join(q(r) for r in W[1:-1])
    args = build_parser().parse_args(
        ["run", "ur5", "--start", q(W[0]), "--via", via, "--goal", q(W[-1])]
        + ["--max-deviation", "0.05,0"]
    )
    cli = task_path(_task_from_args(args))
    ref = BlendedPath.through(W, [0.05, 0.0], **lim)
    assert np.array_equal(cli.packed(), ref.packed()) and len(cli.rests) == 1


def test_task_path_without_via_points_allows_a_zero_length_motion() -> None:
    """goal = start without via points is the zero-length line (NOTES.md: it must work), while
    a via point equal to its neighbour is refused as a zero-length segment."""
    from timescale.exceptions import ConfigurationError
    from timescale.experiment import task_path
    from timescale.model.catalogue import load_robot

    robot = load_robot("ur5", geometry=False)
    q = _ur5_waypoints()[0]
    line = task_path(Task(robot, q, q))
    assert line.length == 0.0 and np.array_equal(line.start, q)
    with pytest.raises(ConfigurationError, match="waypoints 2 and 3: are the same"):
        task_path(Task(robot, q, q + 0.1, via=[q + 0.05, q + 0.05]))
