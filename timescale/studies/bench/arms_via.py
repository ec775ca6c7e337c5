"""``timescale bench --arms --via K``: the arm matrix along paths through waypoints (issue 21,
item 7).

The pairs are the line matrix's (:func:`~timescale.studies.bench.arms.draw_pairs`: the same
arms, seeds, draws and refusals). Each feasible pair gets K via points between its start and
goal, drawn by :func:`~timescale.studies.bench.path_cost.draw_points` (uniform in the joint box
less :data:`VIA_MARGIN` of each range at both ends, redrawn where gravity and Coulomb friction
take 80 % of a torque limit) from a stream seeded by (seed, the arm's name, the pair's draw),
so a pair's via points do not depend on the other arms or pairs. The task's path through
start, via points and goal is the defaults' blended path
(:class:`~timescale.plan.path.BlendedPath`, ``max_deviation`` =
:data:`~timescale.experiment.DEFAULT_MAX_DEVIATION`), built by the task itself
(:func:`~timescale.experiment.task_path`). A path that breaks assumption (3) at one of :data:`VIA_SAMPLES` points
(:func:`~timescale.experiment.check_gravity_margin`) gets new via points, up to
:data:`VIA_ATTEMPTS` times, and is refused after that (counted apart, not replaced). K = 0 is
the line matrix itself, row for row.

Every pair runs with every scheme under the configurations, as in the line matrix and by the
same code (:func:`~timescale.studies.bench.arms.run_pair`: ``run`` of the task, the exact
optimum along the task's own path as the yardstick, one row per run and scheme). Each row
adds ``max_path_deviation`` [rad]: the true arm's largest joint-space distance from the
geometric path over the run (the summary's,
:meth:`~timescale.sim.result.SimulationResult.max_path_deviation`).

Per pair, and computable without a run (the plan layer), :func:`plan_pair` records:

- each corner's deviation (the path's summary) against its ``max_deviation``, and the
  waypoint's distance to the path (:meth:`~timescale.plan.path.JointPath.closest`, the
  independent measure of the same number);
- what the blend saves against stopping at every waypoint (the same waypoints,
  ``max_deviation = 0``): 1 − blend/stops of the nominal plan's duration and of the exact
  optimum's, on the true arm (with its viscous friction);
- the planners' cost (:func:`~timescale.studies.bench.path_cost.planner_costs`): the nominal
  plan, the exact optimum and toppra on the same path objects, on the arm without viscous
  friction (toppra cannot model it), and the optimum's duration over toppra's.

The summary is the line matrix's (:func:`~timescale.studies.bench.arms.summarize`) with the
targets of issue 21 (:data:`VIA_TARGETS`), plus the path deviation per configuration and
scheme, the corners, the savings and the planners' cost, each with its target where the issue
sets one (:data:`PATH_TARGETS`); measured and printed, never asserted.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import statistics
import time
import zlib
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from timescale.exceptions import SettingsError, TimescaleError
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
    group_of,
    label,
    matrix_arms,
    matrix_settings,
    pair_task,
    refused_lines,
    refused_records,
    row_lines,
    run_pair,
    sort_rows,
    summarize,
    summarize_groups,
)
from timescale.studies.bench.common import _f

#: via points per task when ``--via`` is given without a value
DEFAULT_VIA = 3
#: the share of each joint's range kept clear of the via points at both ends (the middle 60 %,
#: as the planners' study draws its waypoints: :mod:`timescale.studies.bench.path_cost`)
VIA_MARGIN = 0.2
#: draws of a pair's via points before a path that breaks assumption (3) is refused
VIA_ATTEMPTS = 4
#: the points of a pair's blended path where the draw checks assumption (3): a path through
#: three via points is 5–10 × the line's length, which the line's check samples at 21
VIA_SAMPLES = 201
#: the last word of a pair's via-point seed (its stream is apart from the pairs' own)
VIA_STREAM = 21
#: the line matrix's targets with issue 21's values where it sets its own: time scaling
#: arrives on ≥ 95 %, its median t@1e-3 / optimum ≤ 1.3 (defaults); every arm's median
#: ≤ 1.05 (best); the velocity, torque and position targets as on the line
VIA_TARGETS = {**TARGETS, "time_scaling_arrived_share": 0.95, "median_ratio_defaults": 1.3}
#: the targets on the path itself (issue 21, item 7)
PATH_TARGETS = {
    "corner_excess": 1e-9,  # each corner's deviation ≤ its max_deviation + this [rad]
    "path_deviation_defaults": 1e-2,  # the true arm's max_path_deviation [rad] ≤ this ...
    "path_deviation_best": 2e-3,  # ... (≤ this with the best options) ...
    "path_deviation_share": 0.95,  # ... on ≥ this share of the time-scaling runs
    "optimum_vs_toppra": 5e-3,  # |optimum / toppra − 1| on every path (item 3)
}
#: the two paths through each pair's waypoints the plan layer compares
PATH_KINDS = ("blend", "stops")
#: the planners' grid: N segments per piece, toppra's points per piece
GRID, GRIDPOINTS = 1000, 1001


def draw_via_pairs(
    name: str,
    pairs: int,
    via: int,
    seed: int = 0,
    draw: str = "loguniform",
    margin: float = VIA_MARGIN,
) -> list[Pair]:
    """The line matrix's pairs of arm ``name`` (:func:`draw_pairs`), each feasible one with
    ``via`` via points [rad] (module docstring); a pair whose blended path breaks assumption
    (3) after :data:`VIA_ATTEMPTS` draws is refused with that error. ``via = 0``: the line
    matrix's pairs themselves."""
    from timescale.experiment import check_gravity_margin, task_path
    from timescale.studies.bench.path_cost import draw_points

    if via < 0:
        raise SettingsError("--via", via, "must be 0 or more")
    line = draw_pairs(name, pairs, seed, draw)
    if via == 0:
        return line
    robot = _robot(name)
    key = zlib.crc32(_stream_key(name).encode())
    out: list[Pair] = []
    for p in line:
        if p.refused is not None:
            out.append(p)
            continue
        rng = np.random.default_rng([seed, key, p.draw, VIA_STREAM])
        refused: str | None = None
        for _ in range(VIA_ATTEMPTS):
            points = draw_points(robot, rng, via, margin)
            drawn = dataclasses.replace(p, via=tuple(tuple(v) for v in points.tolist()))
            try:
                path = task_path(pair_task(drawn, "defaults", (PRODUCT,)))
                check_gravity_margin(robot, path, samples=VIA_SAMPLES)
            except TimescaleError as exc:
                refused = str(exc)
                continue
            refused = None
            break
        out.append(dataclasses.replace(drawn, refused=refused))
    return out


def pair_paths(pair: Pair) -> dict[str, Any]:
    """The paths through ``pair``'s waypoints, as its task builds them
    (:func:`~timescale.experiment.task_path`): ``blend`` (the defaults' ``max_deviation``)
    and ``stops`` (the same waypoints, ``max_deviation = 0``); both the line without via
    points."""
    from timescale.experiment import task_path

    task = pair_task(pair, "defaults", (PRODUCT,))
    return {"blend": task_path(task), "stops": task_path(dataclasses.replace(task, path="line"))}


def _value(result: tuple[Any, float]) -> float | None:
    value = result[0]
    return None if isinstance(value, BaseException) else float(value)


def plan_pair(pair: Pair, grid: int = GRID, gridpoints: int = GRIDPOINTS) -> dict[str, Any]:
    """The plan layer's record of ``pair`` (module docstring): waypoints, corners, the
    durations along the blend and the stops and what the blend saves, the planners' cost."""
    from timescale.experiment import task_limits
    from timescale.plan.bang_bang import estimate_nominal_inertia
    from timescale.studies.bench.path_cost import planner_costs, without_viscous

    robot = _robot(pair.arm)
    W = np.array([pair.start, *pair.via, pair.goal])
    paths = pair_paths(pair)
    blend = paths["blend"]
    limits = task_limits(pair_task(pair, "defaults", (PRODUCT,)))
    corners = []
    for c in blend.summary().get("corners", []):
        _, gap = blend.closest(W[c["waypoint"] - 1])
        corners.append({**c, "closest": float(gap[0])})
    excess = [c["deviation"] - c["max_deviation"] for c in corners if not c["stop"]]
    m_hat = estimate_nominal_inertia(robot.mass_matrix, blend)  # the defaults' rule, on the path
    free = without_viscous(robot)
    durations: dict[str, dict[str, float | None]] = {}
    cost: dict[str, dict[str, list[float | None]]] = {}
    vs_toppra: dict[str, float | None] = {}
    errors: list[str] = []
    for kind, path in paths.items():
        # the true arm, viscous friction included: what the savings are
        true = planner_costs(
            robot, path, limits, m_hat, grid=grid, planners=("nominal", "optimum"), rounds=1
        )
        durations[kind] = {k: _value(v) for k, v in true.items()}
        # without viscous friction: the problem toppra solves too, timed
        timed = planner_costs(free, path, limits, m_hat, grid=grid, gridpoints=gridpoints)
        cost[kind] = {
            k: [_value(v), v[1] if math.isfinite(v[1]) else None] for k, v in timed.items()
        }
        for k, v in (*true.items(), *timed.items()):
            if isinstance(v[0], BaseException):
                errors.append(f"{kind} {k}: {v[0]}")
        opt, top = cost[kind]["optimum"][0], cost[kind]["toppra"][0]
        vs_toppra[kind] = None if opt is None or not top else opt / top - 1.0
    saving = {}
    for planner in ("nominal", "optimum"):
        b, s = durations["blend"][planner], durations["stops"][planner]
        saving[planner] = None if b is None or not s else 1.0 - b / s
    return {
        "robot": pair.arm,
        "group": group_of(pair.arm),
        "n": robot.n,
        "seed": pair.seed,
        "draw": pair.draw,
        "size": pair.size,
        "via": len(pair.via),
        "waypoints": W.tolist(),
        "kind": blend.kind,
        "length": {kind: float(p.length) for kind, p in paths.items()},
        "corners": corners,
        "corner_excess": max(excess) if excess else None,
        "notes": list(blend.summary().get("notes", [])),
        "durations": durations,
        "saving": saving,
        "cost": cost,
        "optimum_vs_toppra": vs_toppra,
        "errors": errors,
    }


def run_via_pair(
    pair: Pair, configs: Sequence[str], schemes: Sequence[str]
) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """(:func:`plan_pair`, :func:`~timescale.studies.bench.arms.run_pair`) of ``pair``: runs in
    a worker process, everything it needs in its arguments."""
    return plan_pair(pair), run_pair(pair, configs, schemes)


def _stats(values: Sequence[float | None]) -> dict[str, Any]:
    """n, median, min and max of the values that are not None."""
    xs = [x for x in values if x is not None]
    if not xs:
        return {"n": 0, "median": None, "min": None, "max": None}
    return {"n": len(xs), "median": statistics.median(xs), "min": min(xs), "max": max(xs)}


def _path_limit(config: str) -> float:
    """The max_path_deviation target of ``config`` [rad]: the best options' or the defaults'."""
    key = "path_deviation_best" if config == "best" else "path_deviation_defaults"
    return PATH_TARGETS[key]


def summarize_via(
    rows: Sequence[dict[str, Any]],
    refused: Sequence[dict[str, Any]],
    plans: Sequence[dict[str, Any]],
    configs: Sequence[str],
    schemes: Sequence[str],
) -> dict[str, Any]:
    """:func:`~timescale.studies.bench.arms.summarize` with :data:`VIA_TARGETS`, plus
    ``path_deviation`` per (config, scheme) (runs measured, the share within the config's
    target, the largest), ``corners`` (how many, the largest excess over max_deviation, the
    largest gap between the summary's deviation and the waypoint's distance to the path),
    ``saving`` (per planner: n, median, min, max of 1 − blend/stops), ``planners`` (per path
    kind and planner: the median CPU ms, and the largest |optimum/toppra − 1|), and their
    targets (:data:`PATH_TARGETS`) among the others."""
    out = summarize(rows, refused, configs, schemes, targets=VIA_TARGETS)
    ok = [r for r in rows if "error" not in r]
    deviation: dict[str, Any] = {}
    for config in configs:
        for scheme in schemes:
            dev = [
                r["max_path_deviation"]
                for r in ok
                if r["config"] == config and r["scheme"] == scheme and "max_path_deviation" in r
            ]
            if not dev:
                continue
            limit = _path_limit(config)
            deviation[f"{config}/{scheme}"] = {
                "runs": len(dev),
                "limit": limit,
                "within": sum(x <= limit for x in dev) / len(dev),
                "max": max(dev),
                "median": statistics.median(dev),
            }
    out["path_deviation"] = deviation
    corners = [c for p in plans for c in p["corners"]]
    blended = [c for c in corners if not c["stop"]]
    out["corners"] = {
        "count": len(corners),
        "stops": len(corners) - len(blended),
        "max_excess": max((c["deviation"] - c["max_deviation"] for c in blended), default=None),
        "max_deviation": max((c["deviation"] for c in blended), default=None),
        "closest_vs_summary": max(
            (abs(c["closest"] - c["deviation"]) for c in corners), default=None
        ),
    }
    out["saving"] = {k: _stats([p["saving"][k] for p in plans]) for k in ("nominal", "optimum")}
    planners: dict[str, Any] = {}
    for kind in PATH_KINDS:
        ms = {
            k: _stats([p["cost"][kind][k][1] for p in plans if p["cost"][kind][k][0] is not None])
            for k in ("nominal", "optimum", "toppra")
        }
        gaps = [abs(x) for p in plans if (x := p["optimum_vs_toppra"][kind]) is not None]
        planners[kind] = {
            "median_ms": {k: v["median"] for k, v in ms.items()},
            "max_optimum_vs_toppra": max(gaps, default=None),
            "paths": len(gaps),
        }
    out["planners"] = planners
    out["plan_errors"] = sum(len(p["errors"]) for p in plans)
    t = out["targets"]

    def target(key: str, value: float | None, limit: float, below: bool = True) -> None:
        met = value is not None and (value <= limit if below else value >= limit)
        t[key] = {"value": value, "limit": limit, "below": below, "met": met}

    if blended:
        target(
            "every corner: deviation − max_deviation [rad]",
            out["corners"]["max_excess"],
            PATH_TARGETS["corner_excess"],
        )
    for config in configs:
        block = deviation.get(f"{config}/{PRODUCT}")
        if config != "paper" and block is not None:
            target(
                f"{config}: {PRODUCT} max_path_deviation ≤ {block['limit']:g} rad (share of runs)",
                block["within"],
                PATH_TARGETS["path_deviation_share"],
                below=False,
            )
    gaps = [v["max_optimum_vs_toppra"] for v in planners.values()]
    if any(g is not None for g in gaps):
        target(
            "every path: |optimum / toppra − 1|",
            max(g for g in gaps if g is not None),
            PATH_TARGETS["optimum_vs_toppra"],
        )
    return out


def run_via_matrix(
    arms: Sequence[str] | None = None,
    via: int = DEFAULT_VIA,
    pairs: int = 3,
    seed: int | Sequence[int] = 0,
    configs: Sequence[str] = ("defaults", "best"),
    schemes: Sequence[str] = ("tracking", "dahl_nielsen", "time_scaling"),
    workers: int | None = None,
    progress: Callable[[str], None] | None = None,
    draw: str = "loguniform",
    chains: int | None = None,
    chain_seed: int = 0,
) -> dict[str, Any]:
    """Run the matrix along paths through ``via`` via points per task and return its document
    (what ``--json`` writes): settings, refused pairs, ``plans`` (one :func:`plan_pair` record
    per pair), rows (one per run and scheme, as the line matrix's), summary
    (:func:`summarize_via`, per group too) and wall time [s]. The other arguments are
    :func:`~timescale.studies.bench.arms.run_matrix`'s."""
    seeds, n_chains = check_options(arms, pairs, seed, configs, draw, chains, chain_seed)
    if via < 0:
        raise SettingsError("--via", via, "must be 0 or more")
    t_start = time.perf_counter()
    names = matrix_arms(arms, n_chains, chain_seed)
    drawn, done, n_workers = draw_and_run(
        names,
        seeds,
        lambda name, k: draw_via_pairs(name, pairs, via, k, draw),
        functools.partial(run_via_pair, configs=configs, schemes=schemes),
        workers,
        progress,
    )
    rows = [r for _, (_, chunk) in done for r in chunk]
    sort_rows(rows, names, seeds, configs, schemes)
    order = {n: i for i, n in enumerate(names)}
    plans = sorted(
        (plan for _, (plan, _) in done),
        key=lambda p: (order[p["robot"]], seeds.index(p["seed"]), p["draw"]),
    )
    doc: dict[str, Any] = {
        "settings": {
            **matrix_settings(
                names, pairs, seeds, draw, n_chains, chain_seed, configs, schemes, n_workers
            ),
            "via": via,
            "via_margin": VIA_MARGIN,
            "max_deviation": _default_deviation(),
        },
        "targets": {**VIA_TARGETS, **PATH_TARGETS},
        "refused": refused_records(drawn),
        "plans": plans,
        "rows": rows,
    }

    def summary(
        group_rows: Sequence[dict[str, Any]],
        group_refused: Sequence[dict[str, Any]],
        group: str | None,
    ) -> dict[str, Any]:
        mine = [p for p in plans if group is None or p["group"] == group]
        return summarize_via(group_rows, group_refused, mine, configs, schemes)

    summarize_groups(doc, names, summary)
    doc["wall_seconds"] = time.perf_counter() - t_start
    return doc


def _default_deviation() -> float:
    from timescale.experiment import DEFAULT_MAX_DEVIATION

    return float(DEFAULT_MAX_DEVIATION)


def _plan_lines(plans: Sequence[dict[str, Any]]) -> list[str]:
    """One line per pair: corners, the durations along the blend and the stops, the savings,
    the planners' CPU ms on the blend and the optimum against toppra."""
    lines = [
        "",
        "Plans per pair (true arm: nominal plan and exact optimum along the blend and the stops; "
        "CPU ms and opt/toppra on the arm without viscous friction, along the blend)",
        f"{'robot':22s} {'seed':>4s} {'#':>2s} {'corners':>7s} {'dev max':>7s} "
        f"{'opt blend':>9s} {'opt stops':>9s} {'saves':>6s} {'nom saves':>9s} "
        f"{'nom ms':>7s} {'opt ms':>7s} {'toppra ms':>9s} {'opt/toppra':>10s}",
    ]
    for p in plans:
        ms = p["cost"]["blend"]
        devs = [c["deviation"] for c in p["corners"] if not c["stop"]]
        lines.append(
            f"{label(p['robot']):22s} {p['seed']:4d} {p['draw']:2d} {len(p['corners']):7d} "
            f"{_f(max(devs) if devs else None, '7.4f'):>7s} "
            f"{_f(p['durations']['blend']['optimum'], '9.4f'):>9s} "
            f"{_f(p['durations']['stops']['optimum'], '9.4f'):>9s} "
            f"{_pct1(p['saving']['optimum']):>6s} {_pct1(p['saving']['nominal']):>9s} "
            f"{_f(ms['nominal'][1], '7.1f'):>7s} {_f(ms['optimum'][1], '7.1f'):>7s} "
            f"{_f(ms['toppra'][1], '9.1f'):>9s} "
            f"{_f(p['optimum_vs_toppra']['blend'], '+10.2e'):>10s}"
        )
        for note in p["notes"]:
            lines.append("    " + note)
        for err in p["errors"]:
            lines.append("    " + err)
    return lines


def _pct1(share: float | None) -> str:
    return "-" if share is None else f"{100 * share:+.1f}%"


def _via_lines(s: dict[str, Any]) -> list[str]:
    """The parts of a summary the line matrix has not: path deviation, corners, savings,
    planners' cost."""
    lines = [
        "max_path_deviation (the true arm's largest distance from the path [rad]): "
        "share of runs within the config's target, median, max"
    ]
    for key, b in s["path_deviation"].items():
        lines.append(
            f"  {key:28s} {b['runs']:4d} runs  ≤ {b['limit']:g}: {100 * b['within']:3.0f}%  "
            f"median {b['median']:.3g}  max {b['max']:.3g}"
        )
    c = s["corners"]
    lines.append(
        f"corners: {c['count']} ({c['stops']} stops); largest deviation "
        f"{_f(c['max_deviation'], '.4g')} rad, largest excess over max_deviation "
        f"{_f(c['max_excess'], '.3g')}; |closest − summary| ≤ {_f(c['closest_vs_summary'], '.2g')}"
    )
    for k, v in s["saving"].items():
        lines.append(
            f"blend vs stopping at every waypoint, {k}: saves median {_pct1(v['median'])} "
            f"(range {_pct1(v['min'])} … {_pct1(v['max'])}, {v['n']} pairs)"
        )
    for kind, v in s["planners"].items():
        ms = v["median_ms"]
        lines.append(
            f"planners along the {kind} ({v['paths']} paths): median CPU ms nominal "
            f"{_f(ms['nominal'], '.1f')}, optimum {_f(ms['optimum'], '.1f')}, toppra "
            f"{_f(ms['toppra'], '.1f')}; max |optimum/toppra − 1| "
            f"{_f(v['max_optimum_vs_toppra'], '.2e')}"
        )
    if s["plan_errors"]:
        lines.append(f"plan-layer errors: {s['plan_errors']} (listed under their pairs)")
    return lines


def format_via_matrix(doc: dict[str, Any]) -> str:
    """The matrix along paths as text: one row per run and scheme (with its path deviation),
    one line per pair's plans, the refused pairs, the summaries."""
    st = doc["settings"]
    seeds = ", ".join(str(k) for k in st["seeds"])
    lines = [
        f"Arm matrix along paths: {len(st['arms'])} arms ({st['chains']} generated) × "
        f"{st['pairs']} pairs per seed (seeds {seeds}; the line matrix's {st['draw']} pairs) "
        f"through {st['via']} via points each (uniform in the middle "
        f"{100 * (1 - 2 * st['via_margin']):g} % of each joint's range), blended with "
        f"max_deviation {st['max_deviation']:g} rad; configs {', '.join(st['configs'])}; band "
        f"{st['band']:g} rad; t@band / the exact optimum along the same path",
        ROW_HEADER + f" {'path dev':>8s}",
    ]
    for r in doc["rows"]:
        lines += row_lines(r, f" {_f(r.get('max_path_deviation'), '8.2g'):>8s}")
    lines += _plan_lines(doc["plans"])
    lines += refused_lines(doc["refused"])
    s = doc["summary"]
    blocks = [("All arms", s), *((f"Group '{g}' alone", b) for g, b in s.get("groups", {}).items())]
    for title, b in blocks:
        common = _summary_lines(b, title)
        at = next(i for i, x in enumerate(common) if x.startswith("Targets"))
        lines += common[:at] + _via_lines(b) + common[at:]
    lines.append(f"({doc['wall_seconds']:.0f} s wall, {st['workers']} workers)")
    return "\n".join(lines)
