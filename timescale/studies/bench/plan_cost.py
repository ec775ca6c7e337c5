"""What the defaults' nominal plan costs: the phase-plane optimum of the nominal model under
limits that follow the line (timescale.plan.line_plan), on UR5 and the other arms named.

    python -m timescale.studies.bench.plan_cost [ROBOT ...] [--grid N] [--rounds R]

Prints, per arm, the median CPU time [ms] of each part over R rounds, for one matrix pair
(`timescale bench --arms` seed 0, the first pair the arm can hold): the compiled backward/forward passes alone
(phase_plane.solve), the canonical rows with the MVC (phase_plane.canonical_rows), the
gravity ĝ(q(s)) at the 2N + 1 grid points (Pinocchio), and the whole plan_line call as
prepare() makes it (all of these, plus the assembly of the plan). Numba compiles (or loads
from its cache) before the first round; TIMESCALE_NUMBA=0 times the plain-Python passes.
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable

import numpy as np

from timescale.exceptions import TimescaleError
from timescale.experiment import Task, derived_limits, prepare, task_limits
from timescale.model.catalogue import load_robot
from timescale.plan import phase_plane
from timescale.plan.line_plan import plan_line
from timescale.plan.path import LinePath
from timescale.studies.bench.arms import draw_pairs


def _median_ms(fn: Callable[[], object], rounds: int) -> float:
    times = []
    for _ in range(rounds):
        t = time.process_time()
        fn()
        times.append(time.process_time() - t)
    return 1e3 * statistics.median(times)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("robots", nargs="*", default=["ur5", "panda", "two_link_direct_drive"])
    parser.add_argument("--grid", type=int, default=1000)
    parser.add_argument("--rounds", type=int, default=50)
    args = parser.parse_args(argv)
    from timescale import jit

    print(
        f"line plan, N = {args.grid} segments ({2 * args.grid + 1} grid points), median CPU ms "
        f"of {args.rounds} rounds, Numba {'on' if jit.enabled() else 'off'} [target passes ≤ 2 ms]"
    )
    print(f"{'robot':24s} {'n':>2s} {'passes':>7s} {'rows':>7s} {'gravity':>8s} {'plan_line':>9s}")
    for name in args.robots:
        print(_time_arm(name, args.grid, args.rounds))


def _time_arm(name: str, segments: int, rounds: int) -> str:
    """The table row of arm ``name``."""
    robot = load_robot(name, geometry=False)
    for pair in draw_pairs(name, 3, seed=0):  # the first the arm can hold (assumption 3)
        task = Task(robot, np.array(pair.start), np.array(pair.goal))
        try:
            _, m_hat, gains = prepare(task)  # also compiles or loads the passes
            break
        except TimescaleError:
            continue
    path = LinePath.between(task.start, task.goal)
    limits = derived_limits(task_limits(task), robot, path, m_hat, gains, task.model, False)
    friction = robot.coulomb * np.sign(path.a)

    def offset(s: np.ndarray) -> np.ndarray:
        return np.array([robot.gravity_torque(path(x)) for x in s]) + friction

    nodes, dsdxi = phase_plane.grid(path.s0, path.sf, segments)
    G = offset(nodes)
    shape = G.shape

    def rows() -> phase_plane.Canonical:
        return phase_plane.canonical_rows(
            nodes,
            np.broadcast_to(m_hat * path.a, shape),
            np.zeros(shape),
            np.broadcast_to(robot.viscous * path.a, shape),
            G,
            limits.torque_min,
            limits.torque_max,
            limits.joint_names,
            limits.path_velocity_max(path.a),
            limits.path_accel_max(path.a),
        )

    canon = rows()
    passes = _median_ms(lambda: phase_plane.solve(nodes, dsdxi, canon), rounds)
    rows_ms = _median_ms(rows, rounds)
    gravity = _median_ms(lambda: offset(nodes), max(5, rounds // 10))
    whole = _median_ms(
        lambda: plan_line(
            path, m_hat, limits, torque_offset=offset, viscous=robot.viscous, grid=segments
        ),
        max(5, rounds // 10),
    )
    return f"{name:24s} {robot.n:2d} {passes:7.3f} {rows_ms:7.3f} {gravity:8.3f} {whole:9.3f}"


if __name__ == "__main__":
    main()
