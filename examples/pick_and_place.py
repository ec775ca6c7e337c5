"""Pick and place on the Franka Panda through five waypoints: the path and its time optimum.

The motion: from above the pick point down to it, back up, over to the place point and down
(five configurations, start and goal included). It builds the path the way ``timescale run
panda --waypoints FILE`` does, from the public face only:

- ``BlendedPath.through``: straight segments with each corner blended by a circular arc
  within ``max_deviation`` of its waypoint (0.05 rad here), inside the joint limits;
- the same waypoints with ``max_deviation = 0``: straight segments, stopping at every
  waypoint;
- ``SplinePath.through``: the cubic spline through them (refused if it left a joint limit);

and prints, for each path, its parameter range (the blend's arc length in joint space), how
close it passes each corner's waypoint, the exact-model time optimum along it
(``time_optimal_path``: the Panda's URDF dynamics under its torque and velocity limits) and
when the optimum passes each waypoint (its closest path point: ``Optimum.time_at``). It also
prints what the blend saves against stopping.

Then it runs the blended motion: ``Task(robot, start, goal, via=..., max_deviation=...)``
with the defaults' time-scaling controller on the simulated arm (Pinocchio, the URDF's
dynamics), and prints whether it arrived, its time to the goal against the optimum along the
same path, its peak tracking error, the true arm's largest distance from the geometric path
(``path.closest``) and its largest velocity against the limits.

Run: ``python examples/pick_and_place.py``.
"""

from __future__ import annotations

import numpy as np

from timescale import BlendedPath, SplinePath, Task, load_robot, run, time_optimal_path

#: above the pick point, at it, lifted, above the place point, at it [rad]
WAYPOINTS = np.array(
    [
        [0.0, -0.3, 0.0, -2.2, 0.0, 1.9, 0.8],
        [0.0, 0.1, 0.0, -2.0, 0.0, 2.1, 0.8],
        [0.0, -0.3, 0.0, -2.2, 0.0, 1.9, 0.8],
        [1.2, -0.3, 0.0, -2.2, 0.0, 1.9, 0.8],
        [1.2, 0.1, 0.0, -2.0, 0.0, 2.1, 0.8],
    ]
)
MAX_DEVIATION = 0.05  # [rad]


def main() -> dict[str, float]:
    """Plan along each path; print and return the optimum durations [s] by path name."""
    robot = load_robot("panda", geometry=False)
    limits = {"lower": robot.q_lower, "upper": robot.q_upper, "joint_names": robot.joint_names}
    paths = {
        "blend": BlendedPath.through(WAYPOINTS, MAX_DEVIATION, **limits),
        "stops": BlendedPath.through(WAYPOINTS, 0.0, **limits),
        "spline": SplinePath.through(WAYPOINTS, **limits),
    }
    durations: dict[str, float] = {}
    for name, path in paths.items():
        optimum = time_optimal_path(robot, path)
        durations[name] = optimum.duration
        if isinstance(path, BlendedPath):
            corners = ", ".join(
                f"{c['deviation']:.3f}" + (" (stop)" if c["stop"] else "")
                for c in path.summary()["corners"]
            )
        else:  # the spline passes through its waypoints: their distance to it at the knots
            corners = ", ".join(f"{d:.1e}" for d in path.closest(WAYPOINTS[1:-1])[1])
        at = path.corner_s if isinstance(path, BlendedPath) else path.knots
        print(
            f"{name:6s}: s range {path.length:.3f} rad, corners 2-4 within {corners} rad of "
            f"their waypoints; time optimum {optimum.duration:.4f} s, passing the waypoints "
            f"at t = {', '.join(f'{x:.3f}' for x in optimum.time_at(at))} s"
        )
        for note in getattr(path, "notes", ()):
            print(f"        note: {note}")
    saved = 1.0 - durations["blend"] / durations["stops"]
    print(f"the blend saves {100 * saved:.1f} % of the time of stopping at every waypoint")
    # the blended motion, tracked by time scaling on the simulated arm
    task = Task(
        robot,
        WAYPOINTS[0],
        WAYPOINTS[-1],
        via=list(WAYPOINTS[1:-1]),
        max_deviation=MAX_DEVIATION,
        schemes=("time_scaling",),
    )
    report = run(task)
    result = report.results["time_scaling"]
    metrics = report.summary["schemes"]["time_scaling"]
    path = report.plan.path
    deviation = float(np.max(path.closest(result.q[::10])[1]))
    speed = float(np.max(np.abs(result.v) / robot.velocity_max))
    reference = float(np.max(np.abs(result.v_ref) / robot.velocity_max))
    ttg = metrics["time_to_goal"]
    print(
        f"time scaling along the blend: arrived {metrics['arrived']}, at the goal's 1e-3 band "
        f"after {ttg:.4f} s = {ttg / durations['blend']:.3f} × the optimum; peak error "
        f"{max(metrics['peak_error']):.4f} rad; the arm at most {deviation:.4f} rad from the "
        f"path; max |q̇|/v_max {speed:.3f} (reference {reference:.6f})"
    )
    durations.update(
        time_to_goal=ttg,
        path_deviation=deviation,
        speed_ratio=speed,
        reference_ratio=reference,
        arrived=float(metrics["arrived"]),
    )
    return durations


if __name__ == "__main__":
    main()
