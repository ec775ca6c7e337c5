"""Tests of the waypoint files (timescale.plan.waypoints): CSV and both JSON forms give the same
array, a header or ``joint_names`` in another order puts the columns in the arm's order, and
every bad file is one WaypointFileError naming the file and, where the problem has one, its
line and column."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from timescale.exceptions import TimescaleError, WaypointFileError
from timescale.plan.path import BlendedPath
from timescale.plan.waypoints import load_waypoints, parse_waypoints

JOINTS = ("shoulder", "elbow", "wrist")
POINTS = [[0.0, 0.0, 0.0], [0.5, -0.25, 1.0], [1.0, 0.5, -0.5]]


def test_csv_and_both_json_forms_give_the_same_waypoints(tmp_path: Path) -> None:
    """One configuration per line (comments, blank lines), a header in another order, a JSON
    list of lists and a JSON object with joint_names in another order: the same (m, n) array
    in the arm's joint order, which a blended path accepts."""
    want = np.array(POINTS)
    csv = "# pick and place\n" + "\n".join(",".join(str(v) for v in p) for p in POINTS) + "\n\n"
    header = "wrist, shoulder, elbow\n" + "\n".join(f"{p[2]},{p[0]},{p[1]}" for p in POINTS)
    as_list = json.dumps(POINTS)
    as_object = json.dumps(
        {
            "joint_names": ["elbow", "wrist", "shoulder"],
            "points": [[p[1], p[2], p[0]] for p in POINTS],
        }
    )
    for k, text in enumerate((csv, header, as_list, as_object)):
        f = tmp_path / f"w{k}.txt"
        f.write_text(text)
        got = load_waypoints(f, JOINTS)
        np.testing.assert_array_equal(got, want)
    BlendedPath.through(got, 0.1, joint_names=JOINTS)


@pytest.mark.parametrize(
    ("text", "line", "column", "match"),
    [
        ("0,0,0\n0.5, x ,1\n", 2, 6, "'x' is not a number"),
        ("0,0,0\n0.5,1\n", 2, None, "expected 3 values"),
        ("0,0,0\n0,inf,0\n", 2, 3, "not finite"),
        (
            "shoulder,elbow,hand\n0,0,0\n",
            1,
            None,
            "not joints of the arm: 'hand'; missing: 'wrist'",
        ),
        ("shoulder,elbow,elbow\n0,0,0\n", 1, None, "named twice: 'elbow'"),
        ("[[0, 0, 0],\n [1, 2, 3],,]", 2, 12, "Expecting value"),
        ('[[0, 0, 0], [1, "a", 3]]', None, None, "point 2: expected a list of numbers"),
        ("[[0, 0, 0], [1, 2]]", None, None, "point 2: expected 3 values"),
        (
            '{"joint_names": ["shoulder", "elbow"], "points": [[0, 0]]}',
            None,
            None,
            "missing: 'wrist'",
        ),
        ('{"waypoints": [[0, 0, 0]]}', None, None, "unknown keys: waypoints"),
        ("# nothing\n\n", None, None, "no waypoints"),
    ],
)
def test_bad_files_name_the_line_and_column(
    text: str, line: int | None, column: int | None, match: str
) -> None:
    """Each bad file is a WaypointFileError (a TimescaleError: the CLI's one line and exit 2)
    with the file's name, the 1-based line and column where there is one, and the reason."""
    with pytest.raises(WaypointFileError, match=match) as info:
        parse_waypoints(text, JOINTS, "task.csv")
    err = info.value
    assert isinstance(err, TimescaleError)
    assert (err.line, err.column) == (line, column)
    assert str(err).startswith("waypoint file 'task.csv'")
    if line is not None:
        assert f"line {line}" in str(err)
    assert "\n" not in str(err)


def test_missing_file_is_one_line(tmp_path: Path) -> None:
    """A file that is not there: WaypointFileError naming it, no traceback of OSError."""
    with pytest.raises(WaypointFileError, match="cannot read it"):
        load_waypoints(tmp_path / "none.csv", JOINTS)
