"""``timescale bench --arms``: the acceptance matrix of ``timescale run`` on real arms.

Two row groups of serial arms:

- ``robots``: every serial arm that ``timescale robots`` lists (or the names and URDF files of
  ``--robots``);
- ``chains``: generated arms the defaults were never tuned on
  (:func:`timescale.model.chain.gearbox_chain_parameters`: realistic masses, gear boxes whose
  Coulomb and viscous friction scale with their rated torque, URDF-style velocity and
  position limits), ``gearbox_chain_<n>_seed<k>`` with n = 3 + k mod 5 joints.

Each arm gets seeded random start/goal pairs inside its joint limits ([−π, π] for a joint
without limits), drawn one of two ways (:data:`DRAWS`):

- ``loguniform`` (the default): a motion size s, log-uniform in [:data:`SIZE_RANGE`] (2 % to
  100 %), per pair; every joint moves s × its range (q_upper − q_lower) in a random direction,
  from a start drawn uniformly where the whole motion fits inside the limits. Short motions
  are as common as long ones on a log scale;
- ``uniform``: start and goal independently uniform inside the limits (the first draw of this
  matrix: mostly long motions, a third of the range on average).

Every pair is run with every scheme under one or more *configurations*:

- ``defaults``: the defaults of ``timescale run`` / :class:`~timescale.experiment.Task`;
- ``best``: the defaults with ``--model full --plan optimum``;
- ``paper``: the paper's configuration (:meth:`Task.paper_defaults
  <timescale.experiment.Task.paper_defaults>`, ``--paper-defaults``; what ``run`` did before
  its defaults were chosen on this matrix), shown for comparison and judged by no target;
- ``nominal_rows``: the defaults with the line planned on the nominal model's torque rows alone
  (``--line-rows nominal``, the defaults before stop 32), for comparison, judged by no target.

A pair whose straight line breaks the arm's own assumption (3) (gravity and Coulomb friction
beyond a torque limit somewhere on the line) is refused with the task's one-line error and
counted apart; the next seeded draw replaces it, so every arm runs ``pairs`` pairs per seed (at
most ``4 × pairs`` draws). Each run stops early once the arm has been at rest in the goal band
for :data:`~timescale.experiment.REST_HOLD` after t_f (the verdict is the same as for the full
duration, which ``run`` simulates; the measured times are those of the full run, cut short).

One row per (arm, seed, pair, configuration, scheme): ``arrived`` (at rest, |q̇| ≤ 1e-3, within
1e-3 rad of the goal at the end), the cause line when not, max_i,t |q̇_i|/v_max,i of the arm
and of the scheme's reference, how far the arm went outside its position limits
(``max_position_violation`` [rad or m], 0 inside), max_i,t |τ_i|/τ_i^limit, the time into the
1e-3 rad band and its ratio to the exact-model time optimum with the same torque and velocity
limits (:func:`timescale.plan.optimum.time_optimal_line`). The summary checks the targets of
:data:`TARGETS` on all rows and on each group, measured and printed, never asserted.
"""

from __future__ import annotations

import functools
import math
import os
import re
import statistics
import sys
import time
import zlib
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from timescale.exceptions import (
    InfeasibleError,
    RobotLoadError,
    SettingsError,
    TimescaleError,
    UnknownRobotError,
)
from timescale.plan.optimum import optimum_at_band
from timescale.studies.bench.common import _f

if TYPE_CHECKING:
    from timescale.experiment import Task
    from timescale.model.robot import Robot
    from timescale.plan.optimum import Optimum

#: the configurations the matrix can run (module docstring)
CONFIGS = ("defaults", "best", "paper", "nominal_rows")
#: shown for comparison and judged by no target: the paper's configuration, the plan of before
UNJUDGED = ("paper", "nominal_rows")
#: what each configuration sets on top of the Task defaults (``nominal_rows``: the defaults
#: with the line planned on the nominal model's torque rows alone, ``--line-rows nominal``,
#: the defaults before stop 32)
CONFIG_SETTINGS: dict[str, dict[str, Any]] = {
    "defaults": {},
    "best": {"model": "full", "plan": "optimum"},
    "nominal_rows": {"line_rows": "nominal"},
}
#: the goal band of the verdict and of the time measured [rad]
BAND = 1e-3
#: the targets (issue 20): measured and printed beside the numbers, never asserted
TARGETS = {
    "time_scaling_arrived_share": 0.98,  # time scaling arrives on ≥ 98 % of pairs (defaults)
    "reference_velocity_ratio": 1.0 + 1e-9,  # no reference beyond a velocity limit, ever
    "arm_velocity_ratio_tight": 1.01,  # the true arm ≤ 1.01 × its velocity limits ...
    "arm_velocity_share_tight": 0.99,  # ... on ≥ 99 % of runs, every scheme (defaults)
    "arm_velocity_ratio": 1.05,  # and ≤ 1.05 × ...
    "arm_velocity_share": 1.0,  # ... on every run, every scheme (defaults)
    "position_violation": 0.0,  # the true arm never outside its position limits [rad or m]
    "torque_ratio": 1.0 + 1e-9,  # no applied torque beyond a limit
    "median_ratio_defaults": 1.15,  # median t@1e-3 / optimum with the defaults ...
    "median_ratio_defaults_per_arm": 1.3,  # ... on every arm ...
    "max_ratio_defaults": 2.0,  # ... and no single run above
    "median_ratio_best_per_arm": 1.05,  # --model full --plan optimum: every arm's median ...
    "max_ratio_best": 1.2,  # ... no single run above ...
    "arm_velocity_share_best_tight": 1.0,  # ... the arm ≤ 1.01 × v_max on every run
}
#: how the pairs are drawn (module docstring); the first is the default
DRAWS = ("loguniform", "uniform")
#: the motion sizes of the log-uniform draw, as fractions of each joint's range
SIZE_RANGE = (0.02, 1.0)
#: the row groups: the named robots and URDF files, and the generated arms
GROUPS = ("robots", "chains")
#: the generated arms of the matrix by default (seeds 0..4: 3 to 7 joints)
DEFAULT_CHAINS = 5
#: a generated arm's name: gearbox_chain_<n>_seed<k>
CHAIN_NAME = re.compile(r"^gearbox_chain_(\d+)_seed(\d+)$")
#: the scheme the arrival and time targets are judged on
PRODUCT = "time_scaling"


def serial_arm_names() -> list[str]:
    """The names ``timescale robots`` lists: every known robot that loads as a serial arm."""
    from timescale.model.catalogue import load_robot, robot_names

    names = []
    for name in robot_names():
        try:
            robot = load_robot(name, geometry=False)
        except TimescaleError:
            continue
        if robot.is_serial:
            names.append(name)
    return names


def chain_names(count: int, first_seed: int = 0) -> list[str]:
    """The names of ``count`` generated arms with seeds ``first_seed``, ``first_seed`` + 1, …;
    seed k has n = 3 + k mod 5 joints."""
    return [f"gearbox_chain_{3 + k % 5}_seed{k}" for k in range(first_seed, first_seed + count)]


def group_of(name: str) -> str:
    """The row group of an arm name: ``chains`` for a generated arm, else ``robots``."""
    return "chains" if CHAIN_NAME.match(name) else "robots"


@lru_cache(maxsize=32)
def _robot(name: str) -> Robot:
    from timescale.model.catalogue import load_robot

    match = CHAIN_NAME.match(name)
    if match:
        from timescale.model.chain import gearbox_chain

        return gearbox_chain(int(match.group(1)), int(match.group(2)))
    return load_robot(name, geometry=False)


def _stream_key(name: str) -> str:
    """The part of an arm's name that seeds its pairs: a URDF path's file name, else the name."""
    return Path(name).name if name.endswith(".urdf") else name


def label(name: str) -> str:
    """How the tables print an arm, in 22 characters: a URDF path as its folder and file name
    (``kuka_iiwa/model.urdf``), or its file name where that is too long; a name as it is."""
    if name.endswith(".urdf"):
        p = Path(name)
        both = f"{p.parent.name}/{p.name}"
        name = both if p.parent.name and len(both) <= 22 else p.name
    return name if len(name) <= 22 else name[:10] + "…" + name[-11:]


def _box(robot: Robot) -> tuple[np.ndarray, np.ndarray]:
    lo = np.where(np.isfinite(robot.q_lower), robot.q_lower, -math.pi)
    hi = np.where(np.isfinite(robot.q_upper), robot.q_upper, math.pi)
    return lo, hi


@dataclass(frozen=True)
class Pair:
    """One drawn start/goal pair [rad], shape (n,) each; ``refused``: the one-line error of a
    pair the arm's own limits cannot do (assumption (3)), else None; ``size``: the drawn motion
    size s (a fraction of each joint's range) of the log-uniform draw, None for ``uniform``;
    ``via``: the waypoints between them (the task's path through them is blended with the
    defaults' ``max_deviation``), none for the straight line."""

    arm: str
    draw: int
    start: tuple[float, ...]
    goal: tuple[float, ...]
    refused: str | None = None
    seed: int = 0
    size: float | None = None
    #: the via points between start and goal [rad], shape (k, n) (``--via``,
    #: :mod:`timescale.studies.bench.arms_via`); () for the straight line
    via: tuple[tuple[float, ...], ...] = ()


def _draw_one(
    rng: np.random.Generator, lo: np.ndarray, hi: np.ndarray, draw: str
) -> tuple[np.ndarray, np.ndarray, float | None]:
    """(start, goal, size) of one draw inside [lo, hi] (module docstring)."""
    if draw == "uniform":
        return rng.uniform(lo, hi), rng.uniform(lo, hi), None
    low, high = SIZE_RANGE
    size = float(math.exp(rng.uniform(math.log(low), math.log(high))))
    step = size * (hi - lo)
    sign = np.where(rng.uniform(size=lo.size) < 0.5, -1.0, 1.0)
    base = rng.uniform(lo, hi - step)  # the lower end of the motion: the whole of it fits
    start = np.where(sign > 0, base, base + step)
    goal = np.where(sign > 0, base + step, base)
    return np.clip(start, lo, hi), np.clip(goal, lo, hi), size


def draw_pairs(name: str, pairs: int, seed: int = 0, draw: str = "uniform") -> list[Pair]:
    """Seeded pairs inside the joint limits of arm ``name`` (drawn as ``draw`` of
    :data:`DRAWS` says; ``uniform`` here, the draw of the pairs that the tests and the README
    name as "matrix pair k (seed 0)"; the matrix itself draws ``loguniform`` by default) until ``pairs`` of them are feasible (assumption (3) along the line)
    or ``4 × pairs`` were drawn; refused ones are returned too, with their error. The stream
    depends on (seed, the arm's name) only: for a URDF path, its file name, so a file drawn
    from a temporary folder gives the same pairs wherever the folder is."""
    from timescale.experiment import check_gravity_margin
    from timescale.plan.path import LinePath

    if draw not in DRAWS:
        raise SettingsError("--draw", draw, "expected " + " or ".join(DRAWS))
    robot = _robot(name)
    lo, hi = _box(robot)
    rng = np.random.default_rng([seed, zlib.crc32(_stream_key(name).encode())])
    out: list[Pair] = []
    ok = 0
    for k in range(4 * pairs):
        if ok >= pairs:
            break
        start, goal, size = _draw_one(rng, lo, hi, draw)
        refused = None
        try:
            check_gravity_margin(robot, LinePath.between(start, goal))
            ok += 1
        except InfeasibleError as exc:
            refused = str(exc)
        out.append(Pair(name, k, tuple(start.tolist()), tuple(goal.tolist()), refused, seed, size))
    return out


def _torque_ratio(tau: np.ndarray, tmin: np.ndarray, tmax: np.ndarray) -> float:
    """max_i,t of τ_i/τ_i^max (τ_i > 0) or τ_i/τ_i^min (τ_i < 0): 1 at a limit."""
    up = np.max(tau / tmax[None, :], initial=0.0)
    down = np.max(tau / tmin[None, :], initial=0.0)
    return float(max(up, down))


def pair_task(pair: Pair, config: str, schemes: Sequence[str]) -> Task:
    """The task the matrix runs for ``pair`` under ``config`` (module docstring), into the
    1e-3 band and stopped at rest there; through ``pair.via`` on the defaults' blended path."""
    from timescale.experiment import Task

    robot = _robot(pair.arm)
    start, goal = np.array(pair.start), np.array(pair.goal)
    along: dict[str, Any] = {"via": np.array(pair.via)} if pair.via else {}
    if config == "paper":
        task = Task.paper_defaults(robot, start, goal, schemes=tuple(schemes), **along)
    else:
        task = Task(robot, start, goal, schemes=tuple(schemes), **CONFIG_SETTINGS[config], **along)
    return _with(task, goal_tol=BAND, stop_at_rest=True)


def exact_optimum(task: Task) -> Optimum:
    """The yardstick of a task's rows: the exact-model optimum along the task's own path
    (:func:`~timescale.experiment.task_path`) under the task's own limits, not the derived
    ones: :func:`~timescale.plan.optimum.time_optimal_line` on the line,
    :func:`~timescale.plan.optimum.time_optimal_path` along a path through via points."""
    from timescale.experiment import task_optimum

    return task_optimum(task)


def run_pair(pair: Pair, configs: Sequence[str], schemes: Sequence[str]) -> list[dict[str, Any]]:
    """Run ``pair`` under each configuration with every scheme: one row per (config, scheme),
    against :func:`exact_optimum` of the task; a pair with via points (the matrix along paths,
    :mod:`~timescale.studies.bench.arms_via`) adds ``via`` and the true arm's
    ``max_path_deviation`` [rad] (the summary's:
    :meth:`~timescale.sim.result.SimulationResult.max_path_deviation`).

    Runs in a worker process: everything it needs is in its arguments.
    """
    from timescale.experiment import run

    base = pair_record(pair)
    rows: list[dict[str, Any]] = []
    optimum: float | None = None
    at_band: float | None = None
    optimum_note = None
    for config in configs:
        task = pair_task(pair, config, schemes)
        t0 = time.perf_counter()
        try:
            report = run(task)
        except TimescaleError as exc:
            for scheme in schemes:
                rows.append({**base, "config": config, "scheme": scheme, "error": str(exc)})
            continue
        wall = time.perf_counter() - t0
        if optimum is None and optimum_note is None:
            try:
                exact = exact_optimum(task)
                optimum, at_band = exact.duration, optimum_at_band(exact, BAND)
            except TimescaleError as exc:
                optimum_note = str(exc)
        for scheme, m in report.summary["schemes"].items():
            res = report.results[scheme]
            ttg = m["time_to_goal_at"][f"{BAND:g}"]
            rows.append(
                {
                    **base,
                    "config": config,
                    "scheme": scheme,
                    **run_fields(m, res),
                    "time_to_band": ttg,
                    "optimum": optimum,
                    "optimum_note": optimum_note,
                    "ratio": None if ttg is None or not optimum else ttg / optimum,
                    "optimum_at_band": at_band,
                    "ratio_at_band": None if ttg is None or not at_band else ttg / at_band,
                    "t_final": report.nominal_plan.duration,
                    "dt": report.summary["dt"],
                    "simulated": float(res.t[-1]),
                    "seconds": wall / len(schemes),
                }
            )
            if pair.via:
                rows[-1]["max_path_deviation"] = m["max_path_deviation"]
    return rows


def pair_record(pair: Pair) -> dict[str, Any]:
    """What every row of ``pair`` starts with: the arm, its group and joints, the draw, start,
    goal (and via points)."""
    base: dict[str, Any] = {
        "robot": pair.arm,
        "group": group_of(pair.arm),
        "n": _robot(pair.arm).n,
        "seed": pair.seed,
        "draw": pair.draw,
        "size": pair.size,
        "start": list(pair.start),
        "goal": list(pair.goal),
    }
    if pair.via:
        base["via"] = [list(v) for v in pair.via]
    return base


def run_fields(block: dict[str, Any], result: Any) -> dict[str, Any]:
    """A row's verdict and limit fields, from a scheme's summary ``block`` and its
    :class:`~timescale.sim.result.SimulationResult`: arrived, the verdict's line, the arm's and
    the reference's velocity ratios and position violations, max |τ|/τ_limit."""
    return {
        "arrived": bool(block["arrived"]),
        "verdict": block["verdict"]["line"],
        "max_velocity_ratio": block["max_velocity_ratio"],
        "max_reference_velocity_ratio": block["max_reference_velocity_ratio"],
        "max_position_violation": block["max_position_violation"],
        "max_reference_position_violation": block["max_reference_position_violation"],
        "torque_ratio": _torque_ratio(result.tau, result.torque_min, result.torque_max),
    }


def _with(task: Any, **changes: Any) -> Any:
    import dataclasses

    return dataclasses.replace(task, **changes)


def _jobs(
    pairs: Sequence[Pair], work: Callable[[Pair], Any], workers: int
) -> Iterator[tuple[Pair, Any]]:
    """(pair, ``work(pair)``) for every pair that is not refused, as they finish: in this
    process for one worker, else in a process pool (``work`` must pickle: a module-level
    function, or a :func:`functools.partial` of one)."""
    todo = [p for p in pairs if p.refused is None]
    if workers <= 1 or len(todo) <= 1:
        for p in todo:
            yield p, work(p)
        return
    import multiprocessing
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

    ctx = multiprocessing.get_context("spawn" if sys.platform == "darwin" else "forkserver")
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=ctx)
    try:
        owner = {pool.submit(work, p): p for p in todo}
        pending = set(owner)
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for f in done:
                yield owner[f], f.result()
    finally:
        pool.shutdown(wait=False, cancel_futures=True)


def check_options(
    arms: Sequence[str] | None,
    pairs: int,
    seed: int | Sequence[int],
    configs: Sequence[str],
    draw: str,
    chains: int | None,
    chain_seed: int,
) -> tuple[list[int], int]:
    """The options of :func:`run_matrix` checked (one-line errors naming the option): (the
    seeds as a list, the number of generated arms)."""
    for c in configs:
        if c not in CONFIGS:
            raise SettingsError("--configs", c, "expected " + ", ".join(CONFIGS))
    if pairs < 1:
        raise SettingsError("--pairs", pairs, "must be at least 1")
    if draw not in DRAWS:
        raise SettingsError("--draw", draw, "expected " + " or ".join(DRAWS))
    seeds = [seed] if isinstance(seed, int) else list(seed)
    if not seeds or any(k < 0 for k in seeds):
        raise SettingsError("--seed", seeds, "expected one or more seeds, each 0 or more")
    n_chains = (DEFAULT_CHAINS if arms is None else 0) if chains is None else chains
    if n_chains < 0:
        raise SettingsError("--chains", n_chains, "must be 0 or more")
    if chain_seed < 0:
        raise SettingsError("--chain-seed", chain_seed, "must be 0 or more")
    return seeds, n_chains


def matrix_arms(arms: Sequence[str] | None, n_chains: int, chain_seed: int) -> list[str]:
    """The matrix's arm names (``arms``, default :func:`serial_arm_names`, then the generated
    ones), each loaded, or a one-line error naming it, before any run."""
    names = serial_arm_names() if arms is None else list(arms)
    names += [c for c in chain_names(n_chains, chain_seed) if c not in names]
    for name in names:
        try:
            _robot(name)
        except (RobotLoadError, UnknownRobotError):
            raise
        except TimescaleError as exc:
            raise RobotLoadError(name, str(exc)) from None
    return names


def draw_and_run(
    names: Sequence[str],
    seeds: Sequence[int],
    drawer: Callable[[str, int], Sequence[Pair]],
    work: Callable[[Pair], Any],
    workers: int | None,
    progress: Callable[[str], None] | None,
) -> tuple[list[Pair], list[tuple[Pair, Any]], int]:
    """What every matrix does with its pairs: ``drawer(name, seed)`` draws each arm's pairs
    for each seed (seed by seed, arm by arm), and :func:`run_pairs` runs the feasible ones on
    ``workers`` processes (default min(2, cores)). Returns the drawn pairs, the (pair, result)
    list and the worker count."""
    drawn = [p for k in seeds for name in names for p in drawer(name, k)]
    n_workers = workers or max(1, min(2, os.cpu_count() or 1))
    return drawn, run_pairs(drawn, work, n_workers, progress), n_workers


def run_pairs(
    drawn: Sequence[Pair],
    work: Callable[[Pair], Any],
    workers: int,
    progress: Callable[[str], None] | None,
) -> list[tuple[Pair, Any]]:
    """:func:`_jobs` of every feasible pair, with a progress line per finished pair."""
    out: list[tuple[Pair, Any]] = []
    todo = sum(p.refused is None for p in drawn)
    for k, done in enumerate(_jobs(drawn, work, workers), 1):
        out.append(done)
        if progress is not None:
            progress(f"{k}/{todo} pairs ({label(done[0].arm)})")
    return out


def sort_rows(
    rows: list[dict[str, Any]],
    names: Sequence[str],
    seeds: Sequence[int],
    configs: Sequence[str],
    schemes: Sequence[str],
) -> None:
    """Sort ``rows`` in place: by arm (in ``names`` order), seed, draw, config, scheme."""
    order = {n: i for i, n in enumerate(names)}
    rows.sort(
        key=lambda r: (
            order[r["robot"]],
            seeds.index(r["seed"]),
            r["draw"],
            list(configs).index(r["config"]),
            list(schemes).index(r["scheme"]),
        )
    )


def refused_records(drawn: Sequence[Pair]) -> list[dict[str, Any]]:
    """The refused pairs of ``drawn``, as the document lists them."""
    return [
        {
            "robot": p.arm,
            "group": group_of(p.arm),
            "seed": p.seed,
            "draw": p.draw,
            "start": p.start,
            "goal": p.goal,
            **({"via": [list(v) for v in p.via]} if p.via else {}),
            "error": p.refused,
        }
        for p in drawn
        if p.refused is not None
    ]


def summarize_groups(
    doc: dict[str, Any],
    names: Sequence[str],
    summarize_rows: Callable[
        [Sequence[dict[str, Any]], Sequence[dict[str, Any]], str | None], dict[str, Any]
    ],
) -> None:
    """``doc["summary"]``: ``summarize_rows(rows, refused, None)`` of all rows, and
    ``summarize_rows(its rows, its refused pairs, group)`` of each row group apart (``groups``)
    when the arms fall in more than one."""
    rows, refused = doc["rows"], doc["refused"]
    doc["summary"] = summarize_rows(rows, refused, None)
    groups = [g for g in GROUPS if any(group_of(n) == g for n in names)]
    if len(groups) > 1:
        doc["summary"]["groups"] = {
            g: summarize_rows(
                [r for r in rows if r["group"] == g],
                [r for r in refused if r["group"] == g],
                g,
            )
            for g in groups
        }


def run_matrix(
    arms: Sequence[str] | None = None,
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
    """Run the matrix and return its document (what ``--json`` writes): settings, refused
    pairs, rows (one per run and scheme), summary (:func:`summarize`) and wall time [s].

    Args:
        arms: robot names or URDF files (default :func:`serial_arm_names`).
        pairs: feasible pairs per arm and seed (at least 1).
        seed: of the pair draws, or several: each seed draws its own ``pairs`` pairs.
        configs: a subset of :data:`CONFIGS`.
        workers: processes (default min(2, CPUs)); 1 runs in this process.
        draw: how pairs are drawn, one of :data:`DRAWS`.
        chains: generated arms added as the ``chains`` group (:func:`chain_names`); default
            :data:`DEFAULT_CHAINS` when ``arms`` is None, else none.
        chain_seed: the seed of the first generated arm.
    """
    seeds, n_chains = check_options(arms, pairs, seed, configs, draw, chains, chain_seed)
    t_start = time.perf_counter()
    names = matrix_arms(arms, n_chains, chain_seed)
    drawn, done, n_workers = draw_and_run(
        names,
        seeds,
        functools.partial(_draw_line, pairs=pairs, draw=draw),
        functools.partial(run_pair, configs=configs, schemes=schemes),
        workers,
        progress,
    )
    rows = [r for _, chunk in done for r in chunk]
    sort_rows(rows, names, seeds, configs, schemes)
    doc: dict[str, Any] = {
        "settings": matrix_settings(
            names, pairs, seeds, draw, n_chains, chain_seed, configs, schemes, n_workers
        ),
        "targets": dict(TARGETS),
        "refused": refused_records(drawn),
        "rows": rows,
    }
    summarize_groups(doc, names, lambda r, x, _: summarize(r, x, configs, schemes))
    doc["wall_seconds"] = time.perf_counter() - t_start
    return doc


def _draw_line(name: str, seed: int, pairs: int, draw: str) -> list[Pair]:
    return draw_pairs(name, pairs, seed, draw)


def matrix_settings(
    names: Sequence[str],
    pairs: int,
    seeds: Sequence[int],
    draw: str,
    n_chains: int,
    chain_seed: int,
    configs: Sequence[str],
    schemes: Sequence[str],
    n_workers: int,
) -> dict[str, Any]:
    """The ``settings`` of a matrix document (:func:`run_matrix`, and the matrix along paths
    which adds its own)."""
    return {
        "arms": list(names),
        "pairs": pairs,
        "seeds": list(seeds),
        "draw": draw,
        "size_range": list(SIZE_RANGE) if draw == "loguniform" else None,
        "chains": n_chains,
        "chain_seed": chain_seed,
        "configs": list(configs),
        "schemes": list(schemes),
        "band": BAND,
        "workers": n_workers,
    }


def _share(flags: Sequence[bool]) -> float | None:
    return None if not flags else sum(flags) / len(flags)


def _median(values: Sequence[float | None]) -> float | None:
    """The median with "never arrived" (None) counted as +inf; None for no values."""
    if not values:
        return None
    return statistics.median([math.inf if v is None else v for v in values])


def _within(values: Sequence[float | None], limit: float) -> float | None:
    """The share of values ≤ ``limit`` (None, no velocity limit at all, counts as within)."""
    return _share([x is None or x <= limit for x in values])


def summarize(
    rows: Sequence[dict[str, Any]],
    refused: Sequence[dict[str, Any]],
    configs: Sequence[str],
    schemes: Sequence[str],
    targets: dict[str, float] | None = None,
) -> dict[str, Any]:
    """Per (config, scheme): runs, arrived share, shares within the velocity and torque
    targets, the largest position violation, median and max ratio; per (config, arm) for time
    scaling: arrived count, median and max ratio; and each target of :data:`TARGETS` with its
    measured value and whether it is met (``targets``, default :data:`TARGETS`; the matrix
    along paths has its own values, :data:`~timescale.studies.bench.arms_via.VIA_TARGETS`). The
    ``paper`` configuration is judged by none."""
    bounds = TARGETS if targets is None else targets
    ok = [r for r in rows if "error" not in r]
    out: dict[str, Any] = {
        "refused": len(refused),
        "errors": sum("error" in r for r in rows),
        "by_scheme": {},
        "by_arm": {},
        "targets": {},
    }
    for config in configs:
        for scheme in schemes:
            sel = [r for r in ok if r["config"] == config and r["scheme"] == scheme]
            if not sel:
                continue
            ref = [r["max_reference_velocity_ratio"] for r in sel]
            arm = [r["max_velocity_ratio"] for r in sel]
            out["by_scheme"][f"{config}/{scheme}"] = {
                "runs": len(sel),
                "arrived": sum(r["arrived"] for r in sel),
                "arrived_share": _share([r["arrived"] for r in sel]),
                "reference_within": _within(ref, bounds["reference_velocity_ratio"]),
                "max_reference_velocity_ratio": max(
                    (x for x in ref if x is not None), default=None
                ),
                "arm_within_tight": _within(arm, bounds["arm_velocity_ratio_tight"]),
                "arm_within": _within(arm, bounds["arm_velocity_ratio"]),
                "max_velocity_ratio": max((x for x in arm if x is not None), default=None),
                "max_position_violation": max(r["max_position_violation"] for r in sel),
                "max_reference_position_violation": max(
                    r.get("max_reference_position_violation", 0.0) for r in sel
                ),
                "max_torque_ratio": max(r["torque_ratio"] for r in sel),
                "median_ratio": _median([r["ratio"] for r in sel]),
                "median_ratio_at_band": _median([r.get("ratio_at_band") for r in sel]),
                "max_ratio": max(
                    (math.inf if r["ratio"] is None else r["ratio"] for r in sel), default=None
                ),
            }
        arms: dict[str, Any] = {}
        for r in ok:
            if r["config"] == config and r["scheme"] == PRODUCT:
                a = arms.setdefault(r["robot"], {"runs": 0, "arrived": 0, "ratios": []})
                a["runs"] += 1
                a["arrived"] += int(r["arrived"])
                a["ratios"].append(r["ratio"])
        for a in arms.values():
            ratios = a.pop("ratios")
            a["median_ratio"] = _median(ratios)
            a["max_ratio"] = max(math.inf if x is None else x for x in ratios)
        out["by_arm"][config] = arms
    t = out["targets"]

    def target(key: str, value: float | None, limit: float, below: bool = True) -> None:
        met = value is not None and (value <= limit if below else value >= limit)
        t[key] = {"value": value, "limit": limit, "below": below, "met": met}

    def block(config: str, scheme: str) -> dict[str, Any] | None:
        b: dict[str, Any] | None = out["by_scheme"].get(f"{config}/{scheme}")
        return b

    def worst_arm_median(config: str) -> float | None:
        per_arm = [a["median_ratio"] for a in out["by_arm"].get(config, {}).values()]
        return max(per_arm) if per_arm else None

    judged = [c for c in configs if c not in UNJUDGED]
    main = "defaults" if "defaults" in configs else (judged[0] if judged else None)
    product = None if main is None else block(main, PRODUCT)
    if main is not None and product is not None:
        target(
            f"{main}: {PRODUCT} arrived share",
            product["arrived_share"],
            bounds["time_scaling_arrived_share"],
            below=False,
        )
        target(
            f"{main}: {PRODUCT} median t@1e-3 / optimum",
            product["median_ratio"],
            bounds["median_ratio_defaults"],
        )
        target(
            f"{main}: {PRODUCT} worst per-arm median t@1e-3 / optimum",
            worst_arm_median(main),
            bounds["median_ratio_defaults_per_arm"],
        )
        target(
            f"{main}: {PRODUCT} worst run t@1e-3 / optimum",
            product["max_ratio"],
            bounds["max_ratio_defaults"],
        )
    if main is not None:
        for scheme in schemes:
            b = block(main, scheme)
            if b is None:
                continue
            target(
                f"{main}/{scheme}: arm ≤ 1.01 v_max (share of runs)",
                b["arm_within_tight"],
                bounds["arm_velocity_share_tight"],
                below=False,
            )
            target(
                f"{main}/{scheme}: arm ≤ 1.05 v_max (share of runs)",
                b["arm_within"],
                bounds["arm_velocity_share"],
                below=False,
            )
    judged_rows = [r for r in ok if r["config"] not in UNJUDGED]
    if judged_rows:
        target(
            "every run and scheme: reference velocity ratio ≤ 1 + 1e-9 (share)",
            _within(
                [r["max_reference_velocity_ratio"] for r in judged_rows],
                bounds["reference_velocity_ratio"],
            ),
            1.0,
            below=False,
        )
        target(
            "every run and scheme: max position violation [rad or m]",
            max(r["max_position_violation"] for r in judged_rows),
            bounds["position_violation"],
        )
        target(
            "every run and scheme: max |τ|/τ_limit",
            max(r["torque_ratio"] for r in judged_rows),
            bounds["torque_ratio"],
        )
    if "best" in configs and out["by_arm"].get("best"):
        target(
            f"best: {PRODUCT} worst per-arm median t@1e-3 / optimum",
            worst_arm_median("best"),
            bounds["median_ratio_best_per_arm"],
        )
        best = block("best", PRODUCT)
        target(
            f"best: {PRODUCT} worst run t@1e-3 / optimum",
            None if best is None else best["max_ratio"],
            bounds["max_ratio_best"],
        )
        for scheme in schemes:
            b = block("best", scheme)
            if b is not None:
                target(
                    f"best/{scheme}: arm ≤ 1.01 v_max (share of runs)",
                    b["arm_within_tight"],
                    bounds["arm_velocity_share_best_tight"],
                    below=False,
                )
    return out


def _pct(share: float | None) -> str:
    return "-" if share is None else f"{100 * share:.0f}%"


def _summary_lines(s: dict[str, Any], title: str) -> list[str]:
    """The by-scheme table, the per-arm medians and the targets of one summary."""
    lines = [
        "",
        title,
        f"{'config/scheme':28s} {'runs':>4s} {'arrived':>9s} {'ref ≤1':>7s} {'arm ≤1.01':>9s} "
        f"{'arm ≤1.05':>9s} {'max v arm':>9s} {'max pos':>8s} {'ref pos':>8s} {'max τ':>6s} "
        f"{'median':>7s} "
        f"{'max':>7s} {'med b/b':>7s}",
    ]
    for key, b in s["by_scheme"].items():
        lines.append(
            f"{key:28s} {b['runs']:4d} {b['arrived']:4d} ({100 * b['arrived_share']:3.0f}%) "
            f"{_pct(b['reference_within']):>7s} {_pct(b['arm_within_tight']):>9s} "
            f"{_pct(b['arm_within']):>9s} {_f(b['max_velocity_ratio'], '9.3f'):>9s} "
            f"{b['max_position_violation']:8.2g} {b['max_reference_position_violation']:8.2g} "
            f"{b['max_torque_ratio']:6.3f} "
            f"{_f(b['median_ratio'], '7.3f'):>7s} {_f(b['max_ratio'], '7.3f'):>7s} "
            f"{_f(b['median_ratio_at_band'], '7.3f'):>7s}"
        )
    lines.append(
        "(max pos, ref pos: the arm's and the reference's largest excursion outside the "
        "position limits [rad or m]; median, max: t@band / the optimum's t_f, what the targets "
        "judge; med b/b: t@band / the optimum's own time into the band)"
    )
    for config, arms in s["by_arm"].items():
        lines.append(f"{config}, {PRODUCT}, per arm: arrived/runs, median and max t@band / optimum")
        for name, a in arms.items():
            lines.append(
                f"  {label(name):22s} {a['arrived']}/{a['runs']}  {_f(a['median_ratio'], '6.3f'):>6s}  "
                f"{_f(a['max_ratio'], '6.3f'):>6s}"
            )
    lines.append(
        f"Targets (measured, not asserted); refused pairs: {s['refused']}, errors: {s['errors']}"
    )
    for key, t in s["targets"].items():
        lines.append(
            f"  {key}: {_f(t['value'], '.4g')} (target {'≤' if t['below'] else '≥'} "
            f"{t['limit']:g}) {'met' if t['met'] else 'NOT MET'}"
        )
    return lines


ROW_HEADER = (
    f"{'robot':22s} {'seed':>4s} {'#':>2s} {'size':>5s} {'config':8s} {'scheme':13s} "
    f"{'arrived':>7s} {'v arm':>6s} {'v ref':>6s} {'pos':>7s} {'τ':>5s} {'t@band':>7s} "
    f"{'t_opt':>6s} {'ratio':>6s}"
)


def row_lines(r: dict[str, Any], extra: str = "") -> list[str]:
    """One run's line of the table (:data:`ROW_HEADER`), ``extra`` appended, and its verdict's
    cause line when it did not arrive."""
    head = (
        f"{label(r['robot']):22s} {r['seed']:4d} {r['draw']:2d} {_f(r['size'], '5.3f'):>5s} "
        f"{r['config']:8s} {r['scheme']:13s} "
    )
    if "error" in r:
        return [head + f"failed: {r['error']}"]
    lines = [
        head + f"{'yes' if r['arrived'] else 'NO':>7s} {_f(r['max_velocity_ratio'], '6.3f'):>6s} "
        f"{_f(r['max_reference_velocity_ratio'], '6.3f'):>6s} "
        f"{r['max_position_violation']:7.2g} {r['torque_ratio']:5.3f} "
        f"{_f(r['time_to_band'], '7.4f', 'never'):>7s} {_f(r['optimum'], '6.4f'):>6s} "
        f"{_f(r['ratio'], '6.3f'):>6s}" + extra
    ]
    if r["verdict"]:
        lines.append("    " + r["verdict"])
    return lines


def refused_lines(refused: Sequence[dict[str, Any]]) -> list[str]:
    """The refused pairs, one line each (none: no lines)."""
    if not refused:
        return []
    lines = ["", f"Refused pairs ({len(refused)}, assumption (3), counted apart):"]
    for p in refused:
        lines.append(f"  {label(p['robot'])} seed {p['seed']} draw {p['draw']}: {p['error']}")
    return lines


def format_matrix(doc: dict[str, Any]) -> str:
    """The matrix as text: one row per run and scheme, the refused pairs, the summaries."""
    st = doc["settings"]
    seeds = ", ".join(str(k) for k in st["seeds"])
    size = (
        f"log-uniform sizes {100 * st['size_range'][0]:g}–{100 * st['size_range'][1]:g} % of "
        "each joint's range"
        if st["draw"] == "loguniform"
        else "uniform start and goal"
    )
    lines = [
        f"Arm matrix: {len(st['arms'])} arms ({st['chains']} generated) × {st['pairs']} seeded "
        f"pairs per seed (seeds {seeds}; {size}), configs {', '.join(st['configs'])}; band "
        f"{st['band']:g} rad; v/v_max of the arm and the reference, the arm's largest excursion "
        "outside its position limits, |τ|/τ_limit, t@band / optimum (torque + velocity limits)",
        ROW_HEADER,
    ]
    for r in doc["rows"]:
        lines += row_lines(r)
    lines += refused_lines(doc["refused"])
    s = doc["summary"]
    lines += _summary_lines(s, "All arms")
    for group, g in s.get("groups", {}).items():
        lines += _summary_lines(g, f"Group '{group}' alone")
    lines.append(f"({doc['wall_seconds']:.0f} s wall, {st['workers']} workers)")
    return "\n".join(lines)
