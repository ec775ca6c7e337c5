"""``timescale bench --arms --retarget``: the arm matrix with a new goal mid-motion (issue 22,
item 6).

The pairs are the line matrix's (:func:`~timescale.studies.bench.arms.draw_pairs`: the same
arms, seeds, draws and refusals). Each feasible pair gets a retarget, drawn from a stream
seeded by (seed, the arm's name, the pair's draw), so it does not depend on the other arms or
pairs: a time T = u × the first plan's t_f with u uniform in :data:`RETARGET_WINDOW`, and a new
goal drawn like the matrix along paths draws its via points
(:func:`~timescale.studies.bench.path_cost.draw_points`: uniform in the joint box less
:data:`~timescale.studies.bench.arms_via.VIA_MARGIN` of each range at both ends, redrawn where
gravity and Coulomb friction take 80 % of a torque limit, and where the straight line to it
from the first plan's configuration at T breaks the arm's assumption (3), as a line pair would:
after :data:`RETARGET_DRAWS` such goals the pair is refused and counted apart, with its error).

Each pair runs as ``timescale run --retarget T:GOAL`` does
(:func:`~timescale.experiment.run_retargeted`) with the task the line matrix runs for it
(:func:`~timescale.studies.bench.arms.pair_task`; not stopped at rest: a run with retargets
runs to its end), under each configuration (default the defaults) and scheme (default time
scaling). One row per run and scheme, with the line matrix's fields
(:func:`~timescale.studies.bench.arms.run_fields`: arrival at the new goal, the velocity,
position and torque limits over the whole run), where ``time_to_band`` is the time from the
retarget to the new goal's 1e-3 band, ``optimum`` the exact-model optimum from the reference's
state at the retarget along the new path, ``ratio`` theirs; and the retarget's own: its time,
the new goal, the new plan's t_f, the reference's jump there (read from the series).

The summary is the line matrix's (:func:`~timescale.studies.bench.arms.summarize`) with
:data:`RETARGET_TARGETS` (issue 22: time scaling arrives at the new goal on ≥ 95 %, its median
time to it ≤ 1.3 × the optimum from that state) and the reference's largest jump (≤ 1e-9);
measured and printed, never asserted.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import time
import zlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from timescale.exceptions import TimescaleError
from timescale.studies.bench.arms import (
    PRODUCT,
    ROW_HEADER,
    TARGETS,
    Pair,
    _robot,
    _stream_key,
    _summary_lines,
    check_options,
    draw_and_run,
    draw_pairs,
    matrix_arms,
    matrix_settings,
    pair_record,
    pair_task,
    refused_lines,
    refused_records,
    row_lines,
    run_fields,
    sort_rows,
    summarize,
    summarize_groups,
)
from timescale.studies.bench.arms_via import VIA_MARGIN
from timescale.studies.bench.common import _f

#: the retarget's time is u × the first plan's t_f, u uniform in this window
RETARGET_WINDOW = (0.2, 0.8)
#: the last word of a pair's retarget seed (its stream is apart from the pairs' own)
RETARGET_STREAM = 22
#: the line matrix's targets with issue 22's values: time scaling arrives at the new goal on
#: ≥ 95 %, its median time from the retarget to the new goal's band ≤ 1.3 × the exact optimum
#: from that state (defaults); the velocity, torque and position targets as on the line
RETARGET_TARGETS = {**TARGETS, "time_scaling_arrived_share": 0.95, "median_ratio_defaults": 1.3}
#: a pair's new goal is drawn up to this many times until the line to it keeps assumption (3)
RETARGET_DRAWS = 4
#: the reference's largest position [rad] and velocity [rad/s] jump at a retarget
JUMP_TARGET = 1e-9


@dataclass(frozen=True)
class RetargetPair(Pair):
    """A line matrix pair with its retarget: at ``fraction`` × the first plan's t_f the goal
    becomes ``new_goal`` [rad], shape (n,)."""

    fraction: float = 0.5
    new_goal: tuple[float, ...] = ()


def draw_retarget_pairs(
    name: str, pairs: int, seed: int = 0, draw: str = "loguniform"
) -> list[RetargetPair]:
    """The line matrix's pairs of arm ``name`` (:func:`draw_pairs`), each with its retarget
    (module docstring); a refused pair keeps its refusal."""
    from timescale.studies.bench.path_cost import draw_points

    robot = _robot(name)
    key = zlib.crc32(_stream_key(name).encode())
    out = []
    for p in draw_pairs(name, pairs, seed, draw):
        rng = np.random.default_rng([seed, key, p.draw, RETARGET_STREAM])
        fraction = float(rng.uniform(*RETARGET_WINDOW))
        goal = draw_points(robot, rng, 1, VIA_MARGIN)[0]
        fields = {f.name: getattr(p, f.name) for f in dataclasses.fields(Pair)}
        if p.refused is None:
            fields["refused"], goal = _holdable_goal(p, fraction, goal, rng)
        out.append(RetargetPair(**fields, fraction=fraction, new_goal=tuple(goal.tolist())))
    return out


def _holdable_goal(
    pair: Pair, fraction: float, goal: np.ndarray, rng: np.random.Generator
) -> tuple[str | None, np.ndarray]:
    """(None, the new goal [rad]) where the straight line to it from the first plan's q at the
    retarget (the nominal plan of the defaults at ``fraction`` × its t_f) keeps the arm's own
    assumption (3), as the line matrix asks of its pairs (:func:`draw_pairs`); else the next
    goal of ``rng``, up to :data:`RETARGET_DRAWS` of them, and after that (the one-line error,
    the last goal): a task the method refuses wherever it starts, counted apart like a refused
    pair. The paper's arm at seed 1 asks for a goal 45.6 N m of gravity and Coulomb friction
    away for a 45 N m joint 1."""
    from timescale.experiment import check_gravity_margin, prepare
    from timescale.plan.path import LinePath
    from timescale.studies.bench.path_cost import draw_points

    robot = _robot(pair.arm)
    try:
        plan = prepare(pair_task(pair, "defaults", ("time_scaling",)))[0]
    except TimescaleError:  # the run says why, in its row
        return None, goal
    there = plan.path(plan.sample(fraction * plan.duration)[0], 0)
    for k in range(RETARGET_DRAWS):
        if k:
            goal = draw_points(robot, rng, 1, VIA_MARGIN)[0]
        try:
            check_gravity_margin(robot, LinePath.between(np.asarray(there), goal))
            return None, goal
        except TimescaleError as exc:
            refused = str(exc)
    return refused, goal


def run_retarget_pair(
    pair: RetargetPair, configs: Sequence[str], schemes: Sequence[str]
) -> list[dict[str, Any]]:
    """Run ``pair`` with its retarget under each configuration with every scheme: one row per
    (config, scheme) (module docstring). Runs in a worker process: everything it needs is in
    its arguments."""
    from timescale.experiment import Retarget, prepare, run_retargeted

    base = pair_record(pair)
    rows: list[dict[str, Any]] = []
    for config in configs:
        task = dataclasses.replace(pair_task(pair, config, schemes), stop_at_rest=False)
        t0 = time.perf_counter()
        try:
            t_final = prepare(task)[0].duration  # the first plan's t_f (the nominal plan)
            at = pair.fraction * t_final
            report = run_retargeted(task, [Retarget(at, np.array(pair.new_goal))])
        except TimescaleError as exc:
            for scheme in schemes:
                rows.append({**base, "config": config, "scheme": scheme, "error": str(exc)})
            continue
        wall = time.perf_counter() - t0
        for scheme, m in report.summary["schemes"].items():
            (rec,) = m["retargets"]
            rows.append(
                {
                    **base,
                    "config": config,
                    "scheme": scheme,
                    **run_fields(m, report.results[scheme]),
                    "time_to_band": rec["time_to_goal"],
                    "optimum": rec["optimum"],
                    "ratio": rec["time_to_goal_over_optimum"],
                    "optimum_at_band": rec["optimum_at_band"],
                    "ratio_at_band": rec["time_to_goal_over_optimum_at_band"],
                    "retarget_time": rec["time"],
                    "retarget_fraction": pair.fraction,
                    "new_goal": list(pair.new_goal),
                    "jump_position": rec["jump"]["position"],
                    "jump_velocity": rec["jump"]["velocity"],
                    "t_final": t_final,
                    "retarget_t_final": rec["t_final"],
                    "dt": report.summary["dt"],
                    "simulated": float(report.results[scheme].t[-1]),
                    "seconds": wall / len(schemes),
                }
            )
    return rows


def summarize_retargets(
    rows: Sequence[dict[str, Any]],
    refused: Sequence[dict[str, Any]],
    configs: Sequence[str],
    schemes: Sequence[str],
) -> dict[str, Any]:
    """:func:`~timescale.studies.bench.arms.summarize` with :data:`RETARGET_TARGETS`, the
    arrival target judged on every drawn retarget (a run that failed did not arrive; the
    by-scheme block's ``arrived_share`` is of the runs that ran, ``arrived_of_drawn`` of all),
    plus ``jump``: the reference's largest position and velocity jump over every run, and its
    target (:data:`JUMP_TARGET`)."""
    out = summarize(rows, refused, configs, schemes, targets=RETARGET_TARGETS)
    ok = [r for r in rows if "error" not in r]
    # a retarget the run refused (a new plan that cannot be made from the reference's state)
    # did not arrive: the arrival share counts every drawn retarget, errors included
    judged = [c for c in configs if c != "paper"]
    main = "defaults" if "defaults" in configs else (judged[0] if judged else None)
    mine = [r for r in rows if r["config"] == main and r["scheme"] == PRODUCT]
    if mine:
        share = sum(bool(r.get("arrived")) for r in mine) / len(mine)
        limit = RETARGET_TARGETS["time_scaling_arrived_share"]
        out["targets"][f"{main}: {PRODUCT} arrived share"] = {
            "value": share,
            "limit": limit,
            "below": False,
            "met": share >= limit,
        }
        if f"{main}/{PRODUCT}" in out["by_scheme"]:
            out["by_scheme"][f"{main}/{PRODUCT}"]["arrived_of_drawn"] = share
    jump = max((max(r["jump_position"], r["jump_velocity"]) for r in ok), default=None)
    out["jump"] = {
        "position": max((r["jump_position"] for r in ok), default=None),
        "velocity": max((r["jump_velocity"] for r in ok), default=None),
    }
    if jump is not None:
        out["targets"]["every run and scheme: the reference's jump at the retarget"] = {
            "value": jump,
            "limit": JUMP_TARGET,
            "below": True,
            "met": not math.isnan(jump) and jump <= JUMP_TARGET,
        }
    return out


def run_retarget_matrix(
    arms: Sequence[str] | None = None,
    pairs: int = 1,
    seed: int | Sequence[int] = 0,
    configs: Sequence[str] = ("defaults",),
    schemes: Sequence[str] = (PRODUCT,),
    workers: int | None = None,
    progress: Callable[[str], None] | None = None,
    draw: str = "loguniform",
    chains: int | None = None,
    chain_seed: int = 0,
) -> dict[str, Any]:
    """Run the retarget matrix and return its document (what ``--json`` writes): settings,
    refused pairs, rows (one per run and scheme), summary (:func:`summarize_retargets`, per
    group too) and wall time [s]. The arguments are
    :func:`~timescale.studies.bench.arms.run_matrix`'s."""
    seeds, n_chains = check_options(arms, pairs, seed, configs, draw, chains, chain_seed)
    t_start = time.perf_counter()
    names = matrix_arms(arms, n_chains, chain_seed)
    drawn, done, n_workers = draw_and_run(
        names,
        seeds,
        lambda name, k: draw_retarget_pairs(name, pairs, k, draw),
        functools.partial(run_retarget_pair, configs=configs, schemes=schemes),
        workers,
        progress,
    )
    rows = [r for _, chunk in done for r in chunk]
    sort_rows(rows, names, seeds, configs, schemes)
    doc: dict[str, Any] = {
        "settings": {
            **matrix_settings(
                names, pairs, seeds, draw, n_chains, chain_seed, configs, schemes, n_workers
            ),
            "retarget_window": list(RETARGET_WINDOW),
            "new_goal_margin": VIA_MARGIN,
        },
        "targets": {**RETARGET_TARGETS, "jump": JUMP_TARGET},
        "refused": refused_records(drawn),
        "rows": rows,
    }
    summarize_groups(doc, names, lambda r, x, _: summarize_retargets(r, x, configs, schemes))
    doc["wall_seconds"] = time.perf_counter() - t_start
    return doc


def format_retarget_matrix(doc: dict[str, Any]) -> str:
    """The retarget matrix as text: one row per run and scheme (the line matrix's columns, the
    time ones from the retarget on, then the retarget's time and the reference's jump), the
    refused pairs, the summaries with the largest jump."""
    st = doc["settings"]
    seeds = ", ".join(str(k) for k in st["seeds"])
    lo, hi = st["retarget_window"]
    lines = [
        f"Retarget matrix: {len(st['arms'])} arms ({st['chains']} generated) × {st['pairs']} "
        f"pairs per seed (seeds {seeds}; the line matrix's {st['draw']} pairs), each retargeted "
        f"at U({lo:g}, {hi:g}) × its plan's t_f to a goal uniform in the middle "
        f"{100 * (1 - 2 * st['new_goal_margin']):g} % of each joint's range; configs "
        f"{', '.join(st['configs'])}; band {st['band']:g} rad; t@band from the retarget / the "
        "exact optimum from the reference's state there; jump: the reference's at the retarget",
        ROW_HEADER + f" {'T':>6s} {'jump':>7s}",
    ]
    for r in doc["rows"]:
        extra = ""
        if "error" not in r:
            jump = max(r["jump_position"], r["jump_velocity"])
            extra = f" {r['retarget_time']:6.3f} {_f(jump, '7.1e'):>7s}"
        lines += row_lines(r, extra)
    lines += refused_lines(doc["refused"])
    s = doc["summary"]
    blocks = [("All arms", s), *((f"Group '{g}' alone", b) for g, b in s.get("groups", {}).items())]
    for title, b in blocks:
        common = _summary_lines(b, title)
        at = next(i for i, x in enumerate(common) if x.startswith("Targets"))
        j = b["jump"]
        jump = [
            f"the reference's largest jump at a retarget: {_f(j['position'], '.2g')} rad, "
            f"{_f(j['velocity'], '.2g')} rad/s"
        ]
        lines += common[:at] + jump + common[at:]
    lines.append(f"({doc['wall_seconds']:.0f} s wall, {st['workers']} workers)")
    return "\n".join(lines)
