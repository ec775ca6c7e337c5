"""Joint trajectories out, in the shape of a ROS ``trajectory_msgs/JointTrajectory``.

A position-controlled robot, a ROS tool (``rqt_joint_trajectory_controller``, a
``FollowJointTrajectory`` action client) or another simulator can replay what ``timescale``
planned or what its reference really did::

    {"joint_names": [...],
     "points": [{"positions": [...], "velocities": [...], "accelerations": [...],
                 "effort": [...], "time_from_start": {"sec": 0, "nanosec": 10000000}}, ...]}

Two trajectories per run (:func:`trajectories`):

- ``planned``: the plan the scheme follows, q_d(s(t)) with q̇_d = q_d′ ṡ and q̈_d = q_d′ s̈
  (exact, from the plan; no effort: the plan has no torque of the true arm);
- ``executed``, per scheme: the reference the controller really tracked, in real time: for time
  scaling q_d(c(t) s(t)), with c applied (the one to replay on a position-controlled robot: it
  already went as fast as the torque limits allowed), with the applied torque as ``effort``.
  Its positions and velocities are the logged reference, interpolated linearly at the output
  times; its accelerations are the derivative of the logged reference velocity (central
  differences on the log, then interpolated).

Sampled at ``rate`` [Hz] (default 100) from t = 0 to the end of the run, both ends included.

**A run whose goal changed** (``run --retarget``) followed one plan after another: the planned
trajectory is the first plan up to the first retarget, then each new plan from its retarget on,
sampled on its own clock (a new plan's t = 0 at its retarget), and the executed one is the
reference across them (its retarget instants, logged twice, read once: the new plan's, equal to
the old one's within the reference's jump). The document then has ``segments``, per scheme one
entry per plan (``time_from_start`` where it took over [s], its ``goal``, its ``t_final`` [s]);
the CSV a last column ``segment`` (0 the first plan, 1 the plan of the first retarget, …),
for executed rows too. With an operator's speed factor (``run --speed-factor``) the plan
followed is on the factor's clock, so the planned trajectory has f applied (not c), the
executed one both.
"""

from __future__ import annotations

import bisect
import csv
import io
import json
import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from timescale.exceptions import SettingsError
from timescale.sim.result import atomic_write

if TYPE_CHECKING:
    from timescale.plan.base import Plan
    from timescale.sim.result import SimulationResult

#: the default sampling rate of a written trajectory [Hz]
TRAJECTORY_RATE = 100.0
#: the file formats :func:`save_trajectories` writes, by extension
TRAJECTORY_FORMATS = (".json", ".csv")


def sample_times(duration: float, rate: float) -> np.ndarray:
    """0, 1/rate, …, and ``duration`` itself [s] (the last point is the end, not past it)."""
    if not (math.isfinite(rate) and rate > 0):
        raise SettingsError("trajectory_rate", rate, "the trajectory rate [Hz] must be positive")
    steps = max(1, math.ceil(duration * rate - 1e-9))
    t = np.arange(steps + 1, dtype=float) / rate
    t[-1] = max(duration, 0.0)
    return t


def _stamp(t: float) -> dict[str, int]:
    """A ROS Duration: whole seconds and nanoseconds."""
    ns = int(round(t * 1e9))
    return {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}


def joint_trajectory(
    joint_names: tuple[str, ...] | list[str],
    t: np.ndarray,
    positions: np.ndarray,
    velocities: np.ndarray,
    accelerations: np.ndarray,
    effort: np.ndarray | None = None,
) -> dict[str, Any]:
    """The JointTrajectory message as a dict: times t [s] (m,), arrays (m, n) in SI units."""
    points = []
    for k, tk in enumerate(np.asarray(t, dtype=float)):
        points.append(
            {
                "positions": positions[k].tolist(),
                "velocities": velocities[k].tolist(),
                "accelerations": accelerations[k].tolist(),
                "effort": [] if effort is None else effort[k].tolist(),
                "time_from_start": _stamp(float(tk)),
            }
        )
    return {"joint_names": list(joint_names), "points": points}


def planned(plan: Plan, joint_names: tuple[str, ...], t: np.ndarray) -> dict[str, Any]:
    """The plan's joint trajectory at times t [s]: q_d(s), q_d′ ṡ, q_d′ s̈ + q_d″ ṡ² (a ṡ, a s̈
    on the line, eq. 5)."""
    s, sd, sdd = (np.atleast_1d(np.asarray(x, dtype=float)) for x in plan.at_time(t))
    path = plan.path
    q = np.asarray(path(s), dtype=float).reshape(len(t), -1)
    a = getattr(path, "a", None)
    if a is not None:
        return joint_trajectory(joint_names, t, q, np.outer(sd, a), np.outer(sdd, a))
    d1 = np.asarray(path(s, 1), dtype=float).reshape(len(t), -1)
    d2 = np.asarray(path(s, 2), dtype=float).reshape(len(t), -1)
    return joint_trajectory(
        joint_names, t, q, d1 * sd[:, None], d1 * sdd[:, None] + d2 * (sd * sd)[:, None]
    )


def piecewise(
    segments: Sequence[tuple[float, Plan]], joint_names: tuple[str, ...], t: np.ndarray
) -> dict[str, Any]:
    """The planned trajectory of plans that took over one after another, ``segments`` =
    ((from [s] on the run's clock, plan), …) in order: at each time t [s] the last plan that
    took over by then, sampled at t − its start (:func:`planned`)."""
    starts = np.array([start for start, _ in segments])
    which = np.searchsorted(starts, t, side="right") - 1
    which = np.maximum(which, 0)
    pieces = [
        planned(plan, joint_names, t[which == k] - start)
        for k, (start, plan) in enumerate(segments)
        if np.any(which == k)
    ]
    points = [p for piece in pieces for p in piece["points"]]
    for p, tk in zip(points, t, strict=True):  # on the run's clock
        p["time_from_start"] = _stamp(float(tk))
    return {"joint_names": list(joint_names), "points": points}


def executed(result: SimulationResult, t: np.ndarray) -> dict[str, Any]:
    """The scheme's own reference as the run logged it (c applied), at times t [s], with the
    applied torque as effort. An instant logged twice (a retarget's, :mod:`timescale.sim.retarget`)
    is read once, the row after (the new plan's)."""
    once = np.r_[result.t[1:] != result.t[:-1], True]
    times = result.t[once]
    q_ref, v_ref, tau = result.q_ref[once], result.v_ref[once], result.tau[once]

    def at(series: np.ndarray) -> np.ndarray:
        return np.column_stack([np.interp(t, times, series[:, j]) for j in range(series.shape[1])])

    acc = np.gradient(v_ref, times, axis=0) if times.size > 1 else np.zeros_like(v_ref)
    return joint_trajectory(result.joint_names, t, at(q_ref), at(v_ref), at(acc), at(tau))


def trajectories(
    plans: dict[str, Plan],
    results: dict[str, SimulationResult],
    rate: float = TRAJECTORY_RATE,
    segments: dict[str, Sequence[tuple[float, Plan]]] | None = None,
) -> dict[str, Any]:
    """{"rate": rate, "planned": {scheme: JointTrajectory}, "executed": {scheme: JointTrajectory}}:
    each scheme's followed plan and its executed reference, sampled at ``rate`` [Hz] over its
    run. With ``segments`` of more than one plan (per scheme ((from [s], plan), …): a run with
    retargets) the planned trajectory is :func:`piecewise` and the document has ``segments``
    (module docstring); a scheme's single segment is its plan (``plans`` then unused)."""
    out: dict[str, Any] = {"rate": rate, "planned": {}, "executed": {}}
    several = {s: list(seg) for s, seg in (segments or {}).items() if len(seg) > 1}
    for scheme, res in results.items():
        t = sample_times(float(res.t[-1]), rate)
        mine = (segments or {}).get(scheme)
        if scheme in several:
            out["planned"][scheme] = piecewise(several[scheme], res.joint_names, t)
        else:
            plan = mine[0][1] if mine else plans[scheme]
            out["planned"][scheme] = planned(plan, res.joint_names, t)
        out["executed"][scheme] = executed(res, t)
    if several:
        out["segments"] = {
            scheme: [
                {
                    "time_from_start": float(start),
                    "goal": plan.path.goal.tolist(),
                    "t_final": float(plan.duration),
                }
                for start, plan in seg
            ]
            for scheme, seg in several.items()
        }
    return out


def check_trajectory_file(path: str | os.PathLike[str]) -> str:
    """The format of ``path`` (".json" or ".csv"), or a one-line error naming it."""
    ext = Path(path).suffix.lower()
    if ext not in TRAJECTORY_FORMATS:
        raise SettingsError(
            "trajectory", str(path), "expected a .json or .csv file (ROS JointTrajectory shape)"
        )
    return ext


def save_trajectories(doc: dict[str, Any], path: str | os.PathLike[str]) -> Path:
    """Write :func:`trajectories`' output atomically: JSON as it is, or CSV with one row per
    point: kind (planned/executed), scheme, time_from_start [s], then positions, velocities,
    accelerations and effort per joint (effort empty for a plan)."""
    if check_trajectory_file(path) == ".json":
        text = json.dumps(doc)
        return atomic_write(path, lambda fh: fh.write(text.encode()))
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    names: list[str] = []
    for kind in ("planned", "executed"):
        for traj in doc[kind].values():
            names = traj["joint_names"]
            break
    cols = ["kind", "scheme", "time_from_start"]
    for what in ("position", "velocity", "acceleration", "effort"):
        cols += [f"{what}_{name}" for name in names]
    segments = doc.get("segments")
    if segments:  # which plan each row belongs to (module docstring)
        cols.append("segment")
    writer.writerow(cols)
    for kind in ("planned", "executed"):
        for scheme, traj in doc[kind].items():
            starts = [s["time_from_start"] for s in (segments or {}).get(scheme, [])]
            for p in traj["points"]:
                stamp = p["time_from_start"]
                t = stamp["sec"] + stamp["nanosec"] * 1e-9
                effort = p["effort"] or [""] * len(names)
                row = (
                    [kind, scheme, f"{t:.9f}"]
                    + [repr(x) for x in p["positions"] + p["velocities"] + p["accelerations"]]
                    + [x if x == "" else repr(x) for x in effort]
                )
                if segments:
                    row.append(str(max(bisect.bisect_right(starts, t + 5e-10) - 1, 0)))
                writer.writerow(row)
    data = buf.getvalue().encode()
    return atomic_write(path, lambda fh: fh.write(data))
