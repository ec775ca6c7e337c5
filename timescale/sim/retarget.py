"""One run out of the segments of a run whose goal changed mid-motion (``run --retarget``).

A run with retargets is simulated in segments (:func:`timescale.experiment.run_retargeted`):
the plant runs with one controller up to the retarget's time, then from the same state (q, q̇)
with the controller of the new plan. :func:`join` makes them one
:class:`~timescale.sim.result.SimulationResult` on the run's clock, so the summary's metrics and
the verdict judge the whole run against the last goal.

The instant of each retarget is logged twice, as the last row of the segment before it (the
old plan's reference there, and the torque the old controller would have commanded, never
applied) and as the first row of the segment after it (the new plan's reference at the same
instant, the torque applied from then on): the reference's jump at a retarget is the
difference of the two rows (:func:`jumps`), read from the series alone.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any

import numpy as np

from timescale.sim.result import SimulationResult

#: the series of a SimulationResult that :func:`join` concatenates (rows: samples)
SERIES = (
    "q",
    "v",
    "tau_cmd",
    "tau",
    "q_ref",
    "v_ref",
    "path_parameter",
    "scale",
    "empty",
)


def join(parts: Sequence[tuple[float, SimulationResult]]) -> SimulationResult:
    """The run made of ``parts`` = (the segment's start on the run's clock [s], its result on
    its own clock), in order: times shifted by each offset, every series concatenated (the
    retarget instants logged twice, module docstring), the first segment's start, the last's
    goal, t_final the last plan's t_f on the run's clock, dt the smallest step [s]."""
    if not parts:
        raise ValueError("join needs at least one segment")
    first, last = parts[0][1], parts[-1][1]
    joined: dict[str, Any] = {
        name: np.concatenate([getattr(r, name) for _, r in parts]) for name in SERIES
    }
    return dataclasses.replace(
        last,
        t=np.concatenate([offset + r.t for offset, r in parts]),
        start=first.start,
        t_final=parts[-1][0] + last.t_final,
        dt=min(r.dt for _, r in parts),
        **joined,
    )


def jumps(result: SimulationResult, time: float) -> tuple[float, float]:
    """(max_i |Δq_d,i| [rad], max_i |Δq̇_d,i| [rad/s]): the reference's jump at the instant
    ``time`` [s] that ``result`` logs twice (a retarget's, :func:`join`), the row after
    against the row before; (nan, nan) if it logs no such pair."""
    at = np.flatnonzero((result.t[:-1] == time) & (result.t[1:] == time))
    if at.size == 0:
        return float("nan"), float("nan")
    k = int(at[0])
    dq = np.abs(result.q_ref[k + 1] - result.q_ref[k])
    dv = np.abs(result.v_ref[k + 1] - result.v_ref[k])
    return float(np.max(dq, initial=0.0)), float(np.max(dv, initial=0.0))
