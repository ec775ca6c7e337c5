"""What the planners cost along paths through waypoints, per path family, against toppra on the
same path object.

    python -m timescale.studies.bench.path_cost [ROBOT ...] [--via K] [--deviation R]
        [--seed S] [--grid N] [--gridpoints P]

For each arm: K random via points and a start and goal (seeded, uniform in the joint box
less ``--margin`` of each range at both ends, redrawn until the arm can hold still and start
at every waypoint), and along the four paths through
them — the straight line start → goal, the blended polyline (``BlendedPath.through``,
max_deviation R), the same polyline stopping at every waypoint (max_deviation 0) and the cubic
spline (``SplinePath.through``; refused where it leaves the joint limits) — the duration [s]
and CPU time [ms, the least of two calls] of:

- the defaults' nominal plan (:func:`timescale.experiment.nominal_plan`, m̂ the largest
  diagonal inertia along the line, ĝ the URDF's gravity, under the torque and URDF velocity
  limits): along a path the URDF's rows M q′ s̈ + (M q″ + C(q, q′) q′) ṡ² + ĝ(q) + f_C
  sgn(q̇) under 98 % of the torque the statics leave, on the line m̂ a s̈ + ĝ(q) + f_C sgn(a);
- the exact-model optimum (``time_optimal_path``), the yardstick;
- toppra (``toppra_path_duration``) on the same path object, with the same limits.

The arm has no viscous friction here (toppra cannot model it), so optimum and toppra solve
the same problem: "opt/toppra" is their duration ratio minus 1. "blend saves" is the blended
path's optimum against stopping at every waypoint (1 − blend/stops). N = ``--grid`` segments
per piece, P = ``--gridpoints`` toppra grid points per piece.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import time
import zlib
from collections.abc import Callable
from typing import Any

import numpy as np

from timescale.exceptions import TimescaleError
from timescale.model.catalogue import load_robot
from timescale.model.robot import Robot
from timescale.plan.bang_bang import estimate_nominal_inertia
from timescale.plan.limits import Limits
from timescale.plan.optimum import time_optimal_path
from timescale.plan.path import BlendedPath, JointPath, LinePath, SplinePath
from timescale.studies.bench.toppra import toppra_path_duration

DEFAULT_ROBOTS = ("ur5", "panda", "two_link_direct_drive")


def _timed(fn: Callable[[], Any], rounds: int = 2) -> tuple[Any, float]:
    """(fn(), its least CPU time over ``rounds`` calls [ms]: the first may load compiled code);
    the error instead of the result where it refuses."""
    best = float("inf")
    out: Any = None
    for _ in range(rounds):
        t = time.process_time()
        try:
            out = fn()
        except TimescaleError as exc:
            out = exc
        best = min(best, 1e3 * (time.process_time() - t))
    return out, best


def draw_points(robot: Robot, rng: np.random.Generator, count: int, margin: float) -> np.ndarray:
    """``count`` configurations [rad], shape (count, n): uniform in the joint box (±π where a
    joint has no limit) less ``margin`` of its range at each end, each redrawn (up to 50 times)
    until gravity and Coulomb friction take less than 80 % of every torque limit there (the
    last draw is kept otherwise). The waypoints of this study and the via points of
    ``timescale bench --arms --via`` (:mod:`timescale.studies.bench.arms_via`)."""
    lo = np.where(np.isfinite(robot.q_lower), robot.q_lower, -np.pi)
    hi = np.where(np.isfinite(robot.q_upper), robot.q_upper, np.pi)
    lo, hi = lo + margin * (hi - lo), hi - margin * (hi - lo)
    out = []
    for _ in range(count):
        for _ in range(50):
            q = lo + (hi - lo) * rng.random(robot.n)
            g = np.abs(robot.gravity_torque(q)) + robot.coulomb
            if np.all(g < 0.8 * np.minimum(-robot.torque_min, robot.torque_max)):
                break
        out.append(q)
    return np.array(out).reshape(count, robot.n)


def draw_waypoints(robot: Robot, name: str, via: int, seed: int, margin: float) -> np.ndarray:
    """start, ``via`` points and goal [rad], shape (via + 2, n): :func:`draw_points`, seeded by
    (seed, name)."""
    rng = np.random.default_rng([seed, zlib.crc32(name.encode())])
    return draw_points(robot, rng, via + 2, margin)


def without_viscous(robot: Robot) -> Robot:
    """``robot`` with no viscous friction (toppra cannot model it: with b = 0 the optimum and
    toppra solve the same problem)."""
    return dataclasses.replace(robot, viscous=np.zeros(robot.n), model=robot.model.copy())


#: the planners :func:`planner_costs` runs, in order
PLANNERS = ("nominal", "optimum", "toppra")


def planner_costs(
    robot: Robot,
    path: JointPath,
    limits: Limits,
    m_hat: np.ndarray,
    *,
    grid: int = 1000,
    gridpoints: int = 1001,
    planners: tuple[str, ...] = PLANNERS,
    rounds: int = 2,
) -> dict[str, tuple[Any, float]]:
    """Per planner of ``planners``: (its duration along ``path`` [s], or its error, its least
    CPU time over ``rounds`` calls [ms]):

    - ``nominal``: the defaults' plan (:func:`timescale.experiment.nominal_plan`) with m̂ =
      ``m_hat``, the URDF's gravity ĝ, the arm's Coulomb and viscous friction;
    - ``optimum``: :func:`time_optimal_path`, the true arm (the yardstick);
    - ``toppra``: :func:`toppra_path_duration` on the same path object (ignores viscous
      friction: compare on :func:`without_viscous`); an ImportError when toppra is missing.
    """
    from timescale.experiment import Task, nominal_plan

    task = Task(robot, path.start, path.goal)  # the defaults: model, margin, at rest

    def nominal() -> float:
        return nominal_plan(task, path, m_hat, limits, grid).duration

    def optimum() -> float:
        return time_optimal_path(robot, path, limits=limits, grid=grid).duration

    def toppra() -> float:
        return toppra_path_duration(robot, path, limits=limits, gridpoints=gridpoints)

    makers = {"nominal": nominal, "optimum": optimum, "toppra": toppra}
    out: dict[str, tuple[Any, float]] = {}
    for name in planners:
        try:
            out[name] = _timed(makers[name], rounds)
        except ImportError as exc:
            out[name] = (exc, math.nan)
    return out


def families(robot: Robot, W: np.ndarray, deviation: float) -> dict[str, JointPath | str]:
    """The four paths through ``W`` (a refused one: its one-line error)."""
    lo, hi, names = robot.q_lower, robot.q_upper, robot.joint_names
    out: dict[str, JointPath | str] = {"line": LinePath.between(W[0], W[-1])}
    makers: tuple[tuple[str, Callable[[], JointPath]], ...] = (
        ("blend", lambda: BlendedPath.through(W, deviation, lower=lo, upper=hi, joint_names=names)),
        ("stops", lambda: BlendedPath.through(W, 0.0, lower=lo, upper=hi, joint_names=names)),
        ("spline", lambda: SplinePath.through(W, lower=lo, upper=hi, joint_names=names)),
    )
    for kind, make in makers:
        try:
            out[kind] = make()
        except TimescaleError as exc:
            out[kind] = str(exc)
    return out


def arm_rows(
    name: str, via: int, deviation: float, seed: int, grid: int, gridpoints: int, margin: float
) -> tuple[int, list[tuple[str, float | None, Any]]]:
    """The table rows of arm ``name``: (path kind, length, (duration, ms) of nominal, optimum,
    toppra, or the error)."""
    robot = without_viscous(load_robot(name, geometry=False))
    W = draw_waypoints(robot, name, via, seed, margin)
    limits = Limits.from_robot(robot)
    m_hat = estimate_nominal_inertia(robot.mass_matrix, LinePath.between(W[0], W[-1]))
    # compile (or load) the passes before timing
    time_optimal_path(robot, LinePath.between(W[0], W[-1]), limits=limits, grid=grid)
    rows: list[tuple[str, float | None, Any]] = []
    for kind, path in families(robot, W, deviation).items():
        if isinstance(path, str):
            rows.append((kind, None, path))
            continue
        costs = planner_costs(robot, path, limits, m_hat, grid=grid, gridpoints=gridpoints)
        rows.append((kind, path.length, tuple(costs[p] for p in PLANNERS)))
    return robot.n, rows


_errors: list[str] = []


def _cell(result: tuple[Any, float]) -> str:
    value, ms = result
    if isinstance(value, Exception):
        _errors.append(str(value))
        return f"{'refused*':>9s} {ms:7.1f}"
    return f"{value:9.4f} {ms:7.1f}"


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("robots", nargs="*", default=list(DEFAULT_ROBOTS))
    parser.add_argument("--via", type=int, default=3, help="via points per task (default 3)")
    parser.add_argument("--deviation", type=float, default=0.1, help="max_deviation [rad]")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--grid", type=int, default=1000)
    parser.add_argument("--gridpoints", type=int, default=1001)
    parser.add_argument(
        "--margin", type=float, default=0.2, help="share of each joint's range kept clear"
    )
    args = parser.parse_args(argv)
    from timescale import jit

    print(
        f"paths through {args.via} via points (seed {args.seed}), max_deviation "
        f"{args.deviation} rad; N = {args.grid}, toppra {args.gridpoints} points per piece; "
        f"CPU ms; Numba {'on' if jit.enabled() else 'off'}"
    )
    print(
        f"{'robot':22s} {'path':6s} {'s range':>7s} {'nominal s':>9s} {'ms':>7s} "
        f"{'optimum s':>9s} {'ms':>7s} {'toppra s':>9s} {'ms':>7s} {'opt/toppra':>10s}"
    )
    worst = 0.0
    for name in args.robots:
        n, rows = arm_rows(
            name, args.via, args.deviation, args.seed, args.grid, args.gridpoints, args.margin
        )
        optima: dict[str, float] = {}
        for kind, length, cells in rows:
            if isinstance(cells, str):
                print(f"{name:22s} {kind:6s} refused: {cells}")
                continue
            nominal, optimum, toppra = cells
            ratio = ""
            if not isinstance(optimum[0], Exception) and not isinstance(toppra[0], Exception):
                ratio = f"{optimum[0] / toppra[0] - 1.0:+10.2e}"
                worst = max(worst, abs(optimum[0] / toppra[0] - 1.0))
                optima[kind] = optimum[0]
            print(
                f"{name:22s} {kind:6s} {length:7.2f} {_cell(nominal)} {_cell(optimum)} "
                f"{_cell(toppra)} {ratio}"
            )
        if "blend" in optima and "stops" in optima:
            print(f"{name:22s} blend saves {1.0 - optima['blend'] / optima['stops']:+.1%} of stops")
        for err in _errors:
            print(f"{'':22s} * {err}")
        _errors.clear()
    print(f"largest |optimum/toppra − 1|: {worst:.2e}")


if __name__ == "__main__":
    main()
