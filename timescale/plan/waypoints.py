"""Waypoint files: the configurations a path through waypoints passes (start and goal included).

Two formats, told apart by their first non-blank character:

- **CSV**, one configuration per line, one value per joint [rad or m], comma-separated
  (``#`` starts a comment; blank lines are skipped). An optional first row of joint names is
  a header: it must name the arm's joints, in any order (the columns are put in the arm's).
- **JSON**: a list of lists, ``[[q1, q2, ...], ...]``, or an object
  ``{"joint_names": [...], "points": [[...], ...]}`` (the names as for the CSV header).

Errors carry the file, the line and column (1-based), and one line of reason
(:class:`~timescale.exceptions.WaypointFileError`). Whether the points are inside the joint
limits, distinct and enough is the path's check (:func:`timescale.plan.path.check_waypoints`).
"""

from __future__ import annotations

import json
import math
import os
from typing import Any

import numpy as np

from timescale.exceptions import WaypointFileError

__all__ = ["load_waypoints", "parse_waypoints"]


def load_waypoints(path: str | os.PathLike[str], joint_names: tuple[str, ...]) -> np.ndarray:
    """The waypoints of the file at ``path`` as an array of shape (m, n), in the order of
    ``joint_names`` (the arm's n joints).

    Raises:
        WaypointFileError: the file cannot be read, does not parse (line, column), has rows of
            the wrong length or values that are not finite numbers, or joint names that are not
            the arm's.
    """
    name = os.fspath(path)
    try:
        with open(name, encoding="utf-8") as f:
            text = f.read()
    except OSError as exc:
        raise WaypointFileError(name, None, None, f"cannot read it ({exc.strerror})") from None
    except UnicodeDecodeError:
        raise WaypointFileError(name, None, None, "not a text file (UTF-8)") from None
    return parse_waypoints(text, joint_names, name)


def parse_waypoints(text: str, joint_names: tuple[str, ...], source: str = "<text>") -> np.ndarray:
    """:func:`load_waypoints` on the file's ``text``; ``source`` names it in messages."""
    stripped = text.lstrip()
    if stripped.startswith(("[", "{")):
        return _json(text, tuple(joint_names), source)
    return _csv(text, tuple(joint_names), source)


def _order(
    names: list[str], joint_names: tuple[str, ...], source: str, line: int | None
) -> np.ndarray:
    """The column of each of the arm's joints in a file naming ``names``."""
    unknown = [x for x in names if x not in joint_names]
    missing = [x for x in joint_names if x not in names]
    twice = sorted({x for x in names if names.count(x) > 1})
    if unknown or missing or twice:
        parts = []
        if unknown:
            parts.append("not joints of the arm: " + ", ".join(repr(x) for x in unknown))
        if missing:
            parts.append("missing: " + ", ".join(repr(x) for x in missing))
        if twice:
            parts.append("named twice: " + ", ".join(repr(x) for x in twice))
        raise WaypointFileError(
            source,
            line,
            None,
            "joint names do not match the arm's ("
            + ", ".join(joint_names)
            + "): "
            + "; ".join(parts),
        )
    return np.array([names.index(x) for x in joint_names])


def _csv(text: str, joint_names: tuple[str, ...], source: str) -> np.ndarray:
    n = len(joint_names)
    rows: list[list[float]] = []
    order: np.ndarray | None = None
    for lineno, raw in enumerate(text.splitlines(), start=1):
        body = raw.split("#", 1)[0]
        if not body.strip():
            continue
        fields = body.split(",")
        starts = [0]
        for f in fields[:-1]:
            starts.append(starts[-1] + len(f) + 1)
        values: list[float] = []
        bad: tuple[int, str] | None = None
        for f, at in zip(fields, starts, strict=True):
            token = f.strip()
            try:
                v = float(token)
            except ValueError:
                bad = bad or (at + len(f) - len(f.lstrip()) + 1, token)
                continue
            if not math.isfinite(v):
                raise WaypointFileError(
                    source, lineno, at + len(f) - len(f.lstrip()) + 1, f"'{token}' is not finite"
                )
            values.append(v)
        if bad is not None:
            if not rows and order is None and len(values) == 0:  # a header of joint names
                order = _order([f.strip() for f in fields], joint_names, source, lineno)
                continue
            col, token = bad
            raise WaypointFileError(source, lineno, col, f"'{token}' is not a number")
        if len(values) != n:
            raise WaypointFileError(
                source,
                lineno,
                None,
                f"expected {n} values (one per joint: {', '.join(joint_names)}), got {len(values)}",
            )
        rows.append(values)
    if not rows:
        raise WaypointFileError(source, None, None, "no waypoints in it")
    W = np.array(rows)
    return W if order is None else W[:, order]


def _json(text: str, joint_names: tuple[str, ...], source: str) -> np.ndarray:
    n = len(joint_names)
    try:
        doc: Any = json.loads(text)
    except json.JSONDecodeError as exc:
        raise WaypointFileError(source, exc.lineno, exc.colno, exc.msg) from None
    order = None
    if isinstance(doc, dict):
        extra = sorted(set(doc) - {"joint_names", "points"})
        if "points" not in doc or extra:
            raise WaypointFileError(
                source,
                None,
                None,
                'expected {"joint_names": [...], "points": [[...], ...]}'
                + (f" (unknown keys: {', '.join(extra)})" if extra else " (no 'points')"),
            )
        if "joint_names" in doc:
            names = doc["joint_names"]
            if not (isinstance(names, list) and all(isinstance(x, str) for x in names)):
                raise WaypointFileError(
                    source, None, None, "'joint_names' must be a list of strings"
                )
            order = _order(names, joint_names, source, None)
        points = doc["points"]
    else:
        points = doc
    if not isinstance(points, list) or not points:
        raise WaypointFileError(source, None, None, "expected a non-empty list of configurations")
    rows = []
    for k, p in enumerate(points):
        ok = isinstance(p, list) and all(
            isinstance(v, int | float) and not isinstance(v, bool) for v in p
        )
        if not ok:
            raise WaypointFileError(
                source, None, None, f"point {k + 1}: expected a list of numbers, got {p!r}"
            )
        if len(p) != n:
            raise WaypointFileError(
                source,
                None,
                None,
                f"point {k + 1}: expected {n} values (one per joint: {', '.join(joint_names)}), "
                f"got {len(p)}",
            )
        rows.append([float(v) for v in p])
    W = np.array(rows)
    if not np.all(np.isfinite(W)):
        k = int(np.argwhere(~np.isfinite(W))[0][0])
        raise WaypointFileError(source, None, None, f"point {k + 1}: values must be finite")
    return W if order is None else W[:, order]
