"""``timescale bench``: how close to the optimum the schemes get, and what they cost to compute.

Two sections, printed as tables and, with ``--json FILE``, written as one JSON document.

**Motion quality** — for the paper's arm (Section 6), the UR5 and the Panda (7 arm joints), each
with fixed start/goal pairs (:data:`ARMS`), every scheme (tracking, eq. 22; Dahl–Nielsen,
eqs. 38–42; time scaling, eqs. 28–35) under every nominal model (diagonal, eq. 4;
diagonal+gravity; full) is simulated on the true arm (1) with the torque limits (2), and,
where :mod:`timescale.control.arrival` exists, the time-scaling scheme with the arrival option too.
Per row: time_to_goal at 1e-2, 1e-3 and 1e-4 rad [s] (the first time after which every joint
stays within the band until the end of the simulation; ``None``: never), its ratio to the
exact-model optimum (:func:`timescale.plan.optimum.time_optimal_line`, the true minimum time along
the same straight path), the peak tracking error max_i |e_pi| against the scheme's own
reference [rad], the final error [rad] and whether a torque ever left its limits.

**Compute cost** — for 2, 6 and 7 joints (paper arm, UR5, Panda) and for generated serial chains
of 20 and 50 joints (:func:`timescale.model.chain.serial_chain`), measured side by side in one process
(interleaved batches, median over batches, garbage collector off), as ratios, so they hold on a
noisy machine:

- one controller evaluation (``law`` + saturation, the continuous-time tick the simulator makes
  at every RK4 stage) and one sampled tick at 1 kHz (:meth:`Controller.torque
  <timescale.control.base.Controller.torque>`: advance the internal state over the period,
  evaluate the law, saturate), each divided by one bare ``pinocchio.rnea`` call on the same
  robot (target ≤ 5×);
- the simulator's plant-dynamics evaluation (ABA plus the URDF friction, eq. (1)) divided by one
  bare ``pinocchio.aba`` call (target ≤ 2.5×), and the simulator's whole cost per dynamics
  evaluation (integrator and logging included, with a controller that costs nothing);
- the closed-form planner (:func:`timescale.plan.bang_bang.plan_bang_bang`, eqs. 12–20) next to toppra
  on the same task (target: toppra / planner ≥ 100), and the exact-model phase-plane optimum;
- simulated seconds per wall second for 1 s of motion, per scheme.

**Loop controller** — :mod:`timescale.studies.bench.loop`: the cost of
:meth:`LoopController.update <timescale.control.loop.LoopController.update>` on UR5 (the defaults,
time scaling, 1 kHz) against one bare ``pinocchio.rnea`` and the law's own tick, and the
jittered loops (±20 % period jitter, 1 % missed ticks) against the fixed period on the paper's
arm, UR5 and the Panda (``--quick``: UR5, one seed): arrival verdict and peak error.

The targets are printed beside the measured values; nothing here asserts a time.
toppra is optional (``pip install timescale[bench]``); without it its column says so.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import Any

from timescale.exceptions import SettingsError
from timescale.studies.bench.common import (
    ARMS,
    COST_ROBOTS,
    DT,
    MODELS,
    PAPER_LAW,
    QUALITY_ROBOTS,
    QUICK_COST,
    QUICK_QUALITY,
    SCHEMES,
    TARGETS,
    TICK_RATE,
    TOLERANCES,
    TOPPRA_MISSING,
    BenchArm,
    bench_arm,
    machine,
    missing_parts,
)
from timescale.studies.bench.cost import BATCH, cost_row, format_cost
from timescale.studies.bench.loop import format_loop, loop_section
from timescale.studies.bench.quality import _arrival_option, format_quality, quality_rows

__all__ = [
    "ARMS",
    "BATCH",
    "COST_ROBOTS",
    "DT",
    "MODELS",
    "PAPER_LAW",
    "QUALITY_ROBOTS",
    "QUICK_COST",
    "QUICK_QUALITY",
    "SCHEMES",
    "TARGETS",
    "TICK_RATE",
    "TOLERANCES",
    "TOPPRA_MISSING",
    "BenchArm",
    "_arrival_option",
    "bench_arm",
    "loop_section",
    "cost_row",
    "format_bench",
    "format_cost",
    "format_loop",
    "format_quality",
    "machine",
    "quality_rows",
    "run_bench",
]


def run_bench(
    robots: Sequence[str] | None = None,
    quick: bool = False,
    toppra: bool = True,
    sections: Sequence[str] = ("quality", "cost", "loop"),
    progress: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """Run the benchmark and return its document (what ``--json`` writes).

    Args:
        robots: arm names (:func:`bench_arm`); default paper, ur5, panda for the quality
            section and those plus chain20, chain50 for the cost section (``quick``: paper and
            ur5, one motion each, fewer models and shorter runs). Chains are in the cost section
            only.
        quick: the short version (about 35 s of CPU time with Numba, 160 s without, on a
            2-core AMD EPYC, and about 4 s more for the loop section, UR5 and one seed;
            ``wall_seconds`` says what it took).
        toppra: time toppra (if installed).
        sections: "quality", "cost" and/or "loop" (the loop section runs on the arms of
            :data:`~timescale.studies.bench.loop.LOOP_ROBOTS` among ``robots``).
    """
    from timescale.studies.bench.loop import LOOP_ROBOTS

    t_start = time.perf_counter()
    arms = None if robots is None else [bench_arm(r) for r in robots]
    loop_names = None if arms is None else [a.name for a in arms if a.name in LOOP_ROBOTS]
    if tuple(sections) == ("loop",) and loop_names == []:
        raise SettingsError(
            "--robots", ",".join(robots or ()), "the loop section runs on " + ", ".join(LOOP_ROBOTS)
        )
    doc: dict[str, Any] = {
        "machine": machine(),
        "settings": {
            "quick": quick,
            "dt": DT,
            "tolerances": list(TOLERANCES),
            "tick_rate": TICK_RATE,
        },
        "targets": dict(TARGETS),
        "quality": [],
        "cost": [],
    }
    if "quality" in sections:
        q_arms = (
            arms
            if arms is not None
            else [bench_arm(r) for r in (QUICK_QUALITY if quick else QUALITY_ROBOTS)]
        )
        for arm in q_arms:
            if arm.cost_only:
                continue
            doc["quality"] += quality_rows(
                arm,
                motions=[0] if quick else None,
                models=("diagonal", "full") if quick and arm.name != "paper" else MODELS,
                dt=2e-4 if quick else DT,
                min_duration=1.0 if quick else 2.0,
                progress=progress,
            )
        doc["settings"]["quality_dt"] = 2e-4 if quick else DT
    if "cost" in sections:
        c_arms = (
            arms
            if arms is not None
            else [bench_arm(r) for r in (QUICK_COST if quick else COST_ROBOTS)]
        )
        for arm in c_arms:
            doc["cost"].append(cost_row(arm, quick=quick, toppra=toppra, progress=progress))
    if "loop" in sections and loop_names != []:
        doc["loop"] = loop_section(loop_names, quick=quick, progress=progress)
    doc["wall_seconds"] = time.perf_counter() - t_start
    return doc


def format_bench(doc: dict[str, Any]) -> str:
    """The whole benchmark document as text: machine, quality table, cost tables."""
    m = doc["machine"]
    lines = [
        f"timescale bench{' --quick' if doc['settings']['quick'] else ''}: {m['cpu']}, "
        f"{m['cores']} cores, {m['platform']}; Python {m['python']}, pinocchio {m['pinocchio']}, "
        f"numpy {m['numpy']}, toppra {m['toppra'] or '(not installed)'}, "
        f"numba {m.get('numba') or '(not installed)'}",
    ]
    lines += [f"  missing: {part}" for part in missing_parts(m)]
    if doc["quality"]:
        lines += [
            "",
            "Motion quality: time to goal [s] within each band until the end, (ratio to the "
            "exact-model optimum t_opt along the same line); t_f = the nominal plan; peak e = "
            f"max |e_p| [rad]; dt = {doc['settings'].get('quality_dt', DT):g} s",
            format_quality(doc["quality"]),
        ]
    if doc["cost"]:
        lines += ["", format_cost(doc["cost"])]
    if doc.get("loop"):
        lines += ["", format_loop(doc["loop"])]
    lines += ["", f"({doc['wall_seconds']:.0f} s wall)"]
    return "\n".join(lines)
