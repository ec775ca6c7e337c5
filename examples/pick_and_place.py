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

The controllers do not follow a path through waypoints yet (issue 21, item 4): ``Task(...,
via=...)`` says so. This script plans; it does not simulate.

Run: ``python examples/pick_and_place.py``.
"""

from __future__ import annotations

import numpy as np

from timescale import BlendedPath, SplinePath, load_robot, time_optimal_path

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
    return durations


if __name__ == "__main__":
    main()
