"""The toppra cross-check of the phase-plane optimum: toppra's time-optimal parameterisation of
the same path object, under the same torque, velocity and acceleration limits.

The benchmark (``timescale bench``: :mod:`~timescale.studies.bench.cost`,
:mod:`~timescale.studies.bench.path_cost`) times it beside the planners, and the tests of
:func:`~timescale.plan.optimum.time_optimal_path` use it as their independent reference. toppra
is an optional dependency (``pip install timescale[bench]``), imported on the first call.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pinocchio as pin

from timescale.exceptions import InfeasibleError, SettingsError
from timescale.model.robot import Robot
from timescale.plan.limits import Limits

# the optimum's reading of the limit overrides, so that toppra and the optimum solve one problem
from timescale.plan.optimum import _limits_for, _with_limits
from timescale.plan.path import JointPath, LinePath

__all__ = ["toppra_duration", "toppra_path_duration"]

#: a joint limit toppra is given where there is none (it wants finite bounds) [rad/s, rad/s^2]
_NO_BOUND = 1e9


def toppra_duration(
    robot: Robot,
    q_start: Any,
    q_goal: Any,
    *,
    torque_min: Any = None,
    torque_max: Any = None,
    gridpoints: int = 1001,
    s0: float = 1.0,
    limits: Limits | None = None,
) -> float:
    """Duration [s] of toppra's time-optimal parameterisation of the same straight path
    (:func:`toppra_path_duration` on the :class:`~timescale.plan.path.LinePath` the planner
    uses).

    Raises:
        ImportError: toppra is not installed. InfeasibleError: toppra found no profile.
    """
    qs = robot.check_configuration(q_start, "start")
    qg = robot.check_configuration(q_goal, "goal")
    path = LinePath.between(qs, qg, s0=s0)
    if path.sf == path.s0:
        return 0.0
    return toppra_path_duration(
        robot,
        path,
        torque_min=torque_min,
        torque_max=torque_max,
        gridpoints=gridpoints,
        limits=limits,
    )


def toppra_path_duration(
    robot: Robot,
    path: JointPath,
    *,
    torque_min: Any = None,
    torque_max: Any = None,
    gridpoints: int = 1001,
    limits: Limits | None = None,
    start_speed: float = 0.0,
) -> float:
    """Duration [s] of toppra's time-optimal parameterisation of ``path`` itself (from ṡ =
    ``start_speed`` at its start, toppra's ``sd_start``, to rest).

    toppra is given the project's own path object (behind toppra's ``AbstractGeometricPath``
    interface, which calls ``path(s, order)`` and ``path_interval``), and
    ``toppra.constraint.JointTorqueConstraint`` with Pinocchio's RNEA as inverse dynamics and
    the Coulomb coefficients as ``fs_coef``, plus ``JointVelocityConstraint`` and
    ``JointAccelerationConstraint`` for the finite velocity and acceleration limits of
    ``limits`` (default ``Limits.from_robot(robot)``: the URDF's velocity limits); toppra cannot
    model viscous friction, so the arm's b_i are ignored (zero them in ``robot`` for a
    like-for-like comparison). A path with rest points is parameterised piece by piece, each
    from rest to rest (the durations add up). toppra is an optional dependency
    (``pip install timescale[bench]``), imported here.

    Args:
        gridpoints: number of toppra grid points per piece (uniform in s, plus the points
            where the path's curvature jumps, :attr:`~timescale.plan.path.JointPath.breaks`, and
            :data:`~timescale.plan.phase_plane.MIN_STRETCH_SEGMENTS` segments between two of
            them, as the phase-plane grid has).

    Raises:
        ImportError: toppra is not installed. InfeasibleError: toppra found no profile.
    """
    import toppra
    import toppra.algorithm
    import toppra.constraint
    import toppra.interpolator

    from timescale.plan.phase_plane import MIN_STRETCH_SEGMENTS

    r = _with_limits(robot, torque_min, torque_max)
    lim = _limits_for(r, limits, torque_min, torque_max)
    if gridpoints < 3:
        raise SettingsError("gridpoints", gridpoints, "need at least 3")
    if path.sf == path.s0:
        return 0.0
    model = r.model
    data = model.createData()

    def inv_dyn(q: np.ndarray, v: np.ndarray, acc: np.ndarray) -> np.ndarray:
        return np.array(pin.rnea(model, data, q, v, acc))

    constraints: list[Any] = [
        toppra.constraint.JointTorqueConstraint(
            inv_dyn, np.column_stack([lim.torque_min, lim.torque_max]), r.coulomb
        )
    ]
    # toppra wants finite bounds: a joint without a limit gets one that never binds
    for bound, kind in (
        (lim.velocity_max, toppra.constraint.JointVelocityConstraint),
        (lim.accel_max, toppra.constraint.JointAccelerationConstraint),
    ):
        if np.any(np.isfinite(bound)):
            big = np.where(np.isfinite(bound), bound, _NO_BOUND)
            constraints.append(kind(np.column_stack([-big, big])))

    class _Same(toppra.interpolator.AbstractGeometricPath):  # type: ignore[misc]
        """toppra's view of one piece of the project's path: every call goes to it."""

        def __init__(self, piece: JointPath) -> None:
            self.piece = piece

        def __call__(self, s: Any, order: int = 0) -> np.ndarray:
            return self.piece(s, order)

        @property
        def dof(self) -> int:
            return self.piece.n

        @property
        def path_interval(self) -> np.ndarray:
            return self.piece.path_interval

    total = 0.0
    for k, piece in enumerate(path.pieces()):
        grid = np.linspace(piece.s0, piece.sf, int(gridpoints))
        if piece.breaks.size:  # each stretch between breaks resolved, as phase_plane.grid does
            ends = np.concatenate([[piece.s0], piece.breaks, [piece.sf]])
            fill = [
                np.linspace(a, b, MIN_STRETCH_SEGMENTS + 1)
                for a, b in zip(ends[:-1], ends[1:], strict=True)
            ]
            grid = np.unique(np.concatenate([grid, *fill]))
            grid[0], grid[-1] = piece.s0, piece.sf
        instance = toppra.algorithm.TOPPRA(constraints, _Same(piece), gridpoints=grid)
        traj = instance.compute_trajectory(float(start_speed) if k == 0 else 0.0, 0)
        if traj is None:
            raise InfeasibleError(
                "(path)", instance.problem_data.return_code, "toppra found no profile"
            )
        total += float(traj.duration)
    return total
