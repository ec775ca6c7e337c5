"""The kinematic and actuator limits of one task, shared by the plan, the optimum and the controllers.

:class:`Limits` holds, per joint (shape (n,), the robot's joint order):

- τ^min, τ^max [N m, N for prismatic joints]: the torque space (2) of the paper;
- v_max [rad/s, m/s]: |q̇_i| ≤ v_max,i, from the URDF's ``<limit velocity>`` (times an optional
  speed override ``velocity_scale`` ∈ (0, 1], as on an industrial controller);
- α_max [rad/s², m/s²]: |q̈_i| ≤ α_max,i (there is no URDF tag for it: none by default).

``inf`` means no limit. On the straight path q_d(s) = a s + b of eq. (5), q̇ = a ṡ and q̈ = a s̈,
so the joint limits become limits on the path parameter:

    |ṡ| ≤ ṡ_max = min_i v_max,i / |a_i|,     |s̈| ≤ s̈_acc = min_i α_max,i / |a_i|,

over the joints that move (a_i ≠ 0; a joint that does not move is bound by neither).
(:meth:`Limits.path_velocity_max`, :meth:`Limits.path_accel_max`.)

On any path q_d(s) (:mod:`timescale.plan.path`) q̇ = q_d′(s) ṡ, so the velocity limits cap ṡ
at ṡ_max(s) = min_i v_max,i / |q_d,i′(s)| point by point (:meth:`Limits.path_velocity_max_along`;
the planners take the cap that also holds between their grid nodes,
:func:`timescale.plan.optimum.velocity_cap`);
the acceleration limits, with q̈ = q_d′ s̈ + q_d″ ṡ², are rows of the canonical form of
:mod:`timescale.plan.phase_plane` with a ṡ² term (:func:`~timescale.plan.phase_plane.canonical_rows`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from timescale.exceptions import LimitError, SettingsError

if TYPE_CHECKING:
    from timescale.model.robot import Robot

__all__ = ["Limits", "joint_vector"]


def joint_vector(value: Any, n: int, what: str) -> np.ndarray:
    """A scalar or n values -> float array of shape (n,); SettingsError naming ``what`` else."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise SettingsError(what, value, f"expected a number or {n} numbers") from None
    if arr.ndim > 1 or (arr.ndim == 1 and arr.size not in (1, n)):
        raise SettingsError(
            what, np.ravel(arr).tolist(), f"expected 1 or {n} values (one per joint)"
        )
    return np.broadcast_to(arr.reshape(-1) if arr.ndim else arr, (n,)).astype(float).copy()


@dataclass(frozen=True, eq=False)
class Limits:
    """Torque, velocity and acceleration limits per joint, shape (n,) each; ``inf``: no limit.

    Build it with :meth:`from_robot` (the URDF's effort and velocity limits, with overrides) or
    :meth:`torque_only` (the paper's case: torque limits alone).

    Raises (on construction):
        SettingsError: arrays of different lengths, a velocity scale outside (0, 1].
        LimitError (naming the joint): a velocity or acceleration limit that is NaN or not
            positive.
    """

    torque_min: np.ndarray  #: τ^min [N m], shape (n,)
    torque_max: np.ndarray  #: τ^max [N m], shape (n,)
    velocity_max: np.ndarray  #: v_max [rad/s or m/s], shape (n,), already scaled; inf: none
    accel_max: np.ndarray  #: α_max [rad/s^2 or m/s^2], shape (n,); inf: none
    joint_names: tuple[str, ...] = ()  #: for messages and summaries
    velocity_scale: float = 1.0  #: the speed override the velocity limits were scaled by
    #: joints whose URDF said ``velocity="0"``: taken as "not given", so no velocity limit
    velocity_unlimited: tuple[str, ...] = field(default=())

    def __post_init__(self) -> None:
        arrays = {}
        for name in ("torque_min", "torque_max", "velocity_max", "accel_max"):
            arr = np.atleast_1d(np.asarray(getattr(self, name), dtype=float)).reshape(-1).copy()
            arr.setflags(write=False)
            arrays[name] = arr
            object.__setattr__(self, name, arr)
        n = arrays["torque_max"].size
        for name, arr in arrays.items():
            if arr.size != n:
                raise SettingsError(name, arr.tolist(), f"expected {n} values (one per joint)")
        names = tuple(self.joint_names) or tuple(f"joint{i + 1}" for i in range(n))
        if len(names) != n:
            raise SettingsError("joint_names", list(names), f"expected {n} names")
        object.__setattr__(self, "joint_names", names)
        scale = self.velocity_scale
        if not (isinstance(scale, int | float) and math.isfinite(scale) and 0 < scale <= 1):
            raise SettingsError("velocity_scale", scale, "the speed override must be in (0, 1]")
        for what, arr in (
            ("velocity_max", arrays["velocity_max"]),
            ("accel_max", arrays["accel_max"]),
        ):
            for i in range(n):
                if not arr[i] > 0:  # NaN too
                    raise LimitError(
                        names[i], float(arr[i]), f"{what} must be positive (inf: no limit)"
                    )

    # ---- construction -------------------------------------------------------------------
    @classmethod
    def torque_only(
        cls, torque_min: Any, torque_max: Any, joint_names: tuple[str, ...] = ()
    ) -> Limits:
        """Torque limits [N m] alone (no velocity or acceleration limit): the paper's setting."""
        tmax = np.atleast_1d(np.asarray(torque_max, dtype=float)).reshape(-1)
        n = tmax.size
        tmin = joint_vector(torque_min, n, "torque_min")
        inf = np.full(n, math.inf)
        return cls(tmin, tmax, inf, inf.copy(), tuple(joint_names))

    @classmethod
    def from_robot(
        cls,
        robot: Robot,
        velocity_max: Any = None,
        accel_max: Any = None,
        velocity_scale: float = 1.0,
    ) -> Limits:
        """The robot's torque limits and URDF velocity limits, with overrides.

        Args:
            robot: its ``torque_min``, ``torque_max`` [N m] and ``velocity_max`` [rad/s] (inf
                where the URDF gives ``velocity="0"``, see :func:`~timescale.model.robot.load_robot`).
            velocity_max: override of v_max [rad/s or m/s], a scalar or one value per joint;
                inf removes a limit. Default: the URDF's.
            accel_max: α_max [rad/s^2 or m/s^2], a scalar or one value per joint. Default: none.
            velocity_scale: speed override f ∈ (0, 1]: the velocity limits used are f v_max
                (a joint without a velocity limit stays without one).
        """
        n = robot.n
        names = robot.joint_names
        vmax = (
            np.asarray(robot.velocity_max, dtype=float).copy()
            if velocity_max is None
            else joint_vector(velocity_max, n, "velocity_max")
        )
        unlimited = robot.velocity_unlimited if velocity_max is None else ()
        amax = (
            np.full(n, math.inf) if accel_max is None else joint_vector(accel_max, n, "accel_max")
        )
        if not (
            isinstance(velocity_scale, int | float)
            and math.isfinite(velocity_scale)
            and 0 < velocity_scale <= 1
        ):
            raise SettingsError(
                "velocity_scale", velocity_scale, "the speed override must be in (0, 1]"
            )
        # check before scaling, so that the message shows the value given
        cls(robot.torque_min, robot.torque_max, vmax, amax, names)
        return cls(
            robot.torque_min.copy(),
            robot.torque_max.copy(),
            vmax * velocity_scale if velocity_scale != 1.0 else vmax,
            amax,
            names,
            float(velocity_scale),
            tuple(unlimited),
        )

    # ---- use ----------------------------------------------------------------------------
    @property
    def n(self) -> int:
        """Number of joints."""
        return int(self.torque_max.size)

    @property
    def has_velocity_limits(self) -> bool:
        """Some joint has a finite velocity limit."""
        return bool(np.any(np.isfinite(self.velocity_max)))

    def path_velocity_max(self, a: np.ndarray) -> float:
        """ṡ_max = min over moving joints of v_max,i / |a_i| [1/s in s-units]; inf if none binds."""
        return _path_bound(self.velocity_max, a)

    def path_velocity_max_along(self, dq: np.ndarray) -> np.ndarray:
        """ṡ_max(s) = min over joints with q_d,i′(s) ≠ 0 of v_max,i / |q_d,i′(s)| [1/s], one value
        per row of ``dq`` = q_d′ at the path's points (shape (m, n)); inf where none binds."""
        d = np.abs(np.asarray(dq, dtype=float))
        with np.errstate(divide="ignore"):
            ratio = np.where(d > 0, self.velocity_max[None, :] / np.where(d > 0, d, 1.0), math.inf)
        return np.min(ratio, axis=1) if ratio.shape[1] else np.full(ratio.shape[0], math.inf)

    def path_accel_max(self, a: np.ndarray) -> float:
        """s̈_acc = min over moving joints of α_max,i / |a_i| [1/s^2 in s-units]; inf if none."""
        return _path_bound(self.accel_max, a)

    def binding_velocity_joint(self, a: np.ndarray) -> str | None:
        """The joint whose velocity limit sets ṡ_max on direction ``a``, or None."""
        return _binding(self.velocity_max, a, self.joint_names)

    def velocity_ratio(self, v: np.ndarray) -> np.ndarray:
        """|q̇_i| / v_max,i, same shape as ``v`` (…, n); 0 where a joint has no limit."""
        with np.errstate(divide="ignore", invalid="ignore"):
            r = np.abs(np.asarray(v, dtype=float)) / self.velocity_max
        return np.where(np.isfinite(self.velocity_max), r, 0.0)

    def summary(self) -> dict[str, Any]:
        """JSON-serialisable limits (inf becomes None in JSON: no limit)."""
        return {
            "torque_min": self.torque_min.tolist(),
            "torque_max": self.torque_max.tolist(),
            "velocity_max": self.velocity_max.tolist(),
            "accel_max": self.accel_max.tolist(),
            "velocity_scale": self.velocity_scale,
            "velocity_unlimited": list(self.velocity_unlimited),
        }


def _path_bound(limit: np.ndarray, a: np.ndarray) -> float:
    a = np.abs(np.asarray(a, dtype=float))
    moving = a > 0
    if not np.any(moving):
        return math.inf
    return float(np.min(limit[moving] / a[moving]))


def _binding(limit: np.ndarray, a: np.ndarray, names: tuple[str, ...]) -> str | None:
    a = np.abs(np.asarray(a, dtype=float))
    moving = (a > 0) & np.isfinite(limit)
    if not np.any(moving):
        return None
    ratio = np.where(moving, limit / np.where(moving, a, 1.0), math.inf)
    return names[int(np.argmin(ratio))]
