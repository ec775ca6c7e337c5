"""The robot: a fixed-base arm's joints, limits, friction and true dynamics.

The true arm is a Pinocchio model of the controlled joints only (the others locked with
:func:`pinocchio.buildReducedModel`), with the viscous and Coulomb friction of the URDF's
``<dynamics damping friction>`` tags added to what Pinocchio's RNEA/ABA compute, eq. (1):

    M(q) q̈ + C(q, q̇) q̇ + g(q) + f(q̇) = τ,     f_i(q̇) = b_i q̇_i + f_Ci sgn(q̇_i).

Loading it from a URDF is :mod:`timescale.model.urdf`; finding the URDF of a name is
:mod:`timescale.model.catalogue`.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pinocchio as pin

from timescale.exceptions import ConfigurationError, LimitError, SettingsError

#: Standard gravity [m/s^2]; the paper's example uses 9.8.
STANDARD_GRAVITY = 9.81


@dataclass(frozen=True, eq=False)
class Robot:
    """A fixed-base arm of ``n`` 1-DOF joints and its true dynamics.

    Joint-space arrays are 1-D of length ``n`` in the order of :attr:`joint_names`; SI units
    (rad or m, s, N m or N).
    """

    name: str
    source: str  #: the URDF file it came from
    model: pin.Model  #: reduced model: controlled joints only, nq == nv == n
    visual_model: pin.GeometryModel | None
    collision_model: pin.GeometryModel | None
    package_dirs: tuple[str, ...]
    joint_names: tuple[str, ...]
    joint_kinds: tuple[str, ...]  #: "revolute" or "prismatic" per joint
    q_lower: np.ndarray  #: position limits [rad or m], shape (n,)
    q_upper: np.ndarray
    torque_min: np.ndarray  #: τ^min of eq. (2) [N m], shape (n,)
    torque_max: np.ndarray  #: τ^max of eq. (2) [N m], shape (n,)
    viscous: np.ndarray  #: b_i [N m s/rad], shape (n,)
    coulomb: np.ndarray  #: f_Ci [N m], shape (n,)
    gravity: float  #: magnitude [m/s^2], along -z of the world frame
    locked: Mapping[str, float] = field(default_factory=dict)  #: locked joints and their value
    #: the URDF's ``<limit velocity>`` [rad/s or m/s], shape (n,); inf: no limit (``velocity="0"``
    #: in the URDF, see :func:`~timescale.model.catalogue.load_robot`). Default (empty): no limit on any joint.
    velocity_max: np.ndarray = field(default_factory=lambda: np.zeros(0))
    #: joints whose URDF gives ``velocity="0"``, taken as "not given": no velocity limit
    velocity_unlimited: tuple[str, ...] = ()
    data: pin.Data = field(init=False, repr=False)

    def __post_init__(self) -> None:
        self.model.gravity.linear = np.array([0.0, 0.0, -self.gravity])
        object.__setattr__(self, "data", self.model.createData())
        vmax = np.asarray(self.velocity_max, dtype=float).reshape(-1)
        if vmax.size == 0:
            vmax = np.full(self.model.nv, np.inf)
        object.__setattr__(self, "velocity_max", vmax.copy())

    # ---- sizes and configurations -------------------------------------------------------
    @property
    def n(self) -> int:
        """Number of controlled joints."""
        return int(self.model.nv)

    @property
    def is_serial(self) -> bool:
        """True for a chain: every joint's parent is the joint before it."""
        return all(self.model.parents[j] == j - 1 for j in range(1, self.model.njoints))

    def neutral(self) -> np.ndarray:
        """The zero configuration, moved inside the position limits where zero is outside."""
        q = np.zeros(self.n)
        return np.clip(q, self.q_lower, self.q_upper)

    def check_configuration(self, q: Any, what: str = "configuration") -> np.ndarray:
        """Return ``q`` as a float array of shape (n,), or raise :class:`ConfigurationError`."""
        try:
            arr = np.asarray(q, dtype=float).reshape(-1)
        except (TypeError, ValueError) as exc:
            raise ConfigurationError(what, q, "not a list of numbers") from exc
        if arr.shape != (self.n,):
            raise ConfigurationError(
                what,
                arr.tolist(),
                f"expected {self.n} values for joints {', '.join(self.joint_names)}",
            )
        tol = 1e-9
        for i, name in enumerate(self.joint_names):
            if not math.isfinite(arr[i]):
                raise ConfigurationError(what, arr[i], "value is not finite", joint=name)
            if arr[i] < self.q_lower[i] - tol or arr[i] > self.q_upper[i] + tol:
                raise ConfigurationError(
                    what,
                    arr[i],
                    f"outside the joint limits [{self.q_lower[i]:g}, {self.q_upper[i]:g}]",
                    joint=name,
                )
        return arr

    def with_torque_limits(self, torque_min: Any = None, torque_max: Any = None) -> Robot:
        """A copy with other torque limits [N m] (scalars broadcast; ``None`` keeps the current)."""
        tmin = (
            self.torque_min if torque_min is None else per_joint(torque_min, self.n, "torque_min")
        )
        tmax = (
            self.torque_max if torque_max is None else per_joint(torque_max, self.n, "torque_max")
        )
        check_torque_limits(self.joint_names, tmin, tmax)
        return dataclasses.replace(
            self, model=self.model.copy(), torque_min=tmin.copy(), torque_max=tmax.copy()
        )

    def with_velocity_limits(self, velocity_max: Any) -> Robot:
        """A copy with other velocity limits [rad/s or m/s] (scalar or shape (n,); inf: none).

        Raises:
            LimitError: a limit that is NaN or not positive, or the wrong number of values.
        """
        vmax = per_joint(velocity_max, self.n, "velocity_max")
        check_velocity_limits(self.joint_names, vmax)
        return dataclasses.replace(
            self, model=self.model.copy(), velocity_max=vmax.copy(), velocity_unlimited=()
        )

    def with_gravity(self, gravity: float) -> Robot:
        """A copy under another gravity magnitude [m/s^2]."""
        return dataclasses.replace(self, model=self.model.copy(), gravity=float(gravity))

    # ---- dynamics of the true arm, eq. (1) ---------------------------------------------
    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """M(q) [kg m^2], shape (n, n), symmetric (CRBA fills only the upper triangle): its
        copy, + 0.0 as the upper triangle's sum with the zeros of the lower had (−0.0 → 0.0),
        then the upper triangle put into the lower (a third of np.triu(M) + np.triu(M, 1).T's
        cost, the same bytes)."""
        M = pin.crba(self.model, self.data, q) + 0.0
        lower, upper = _triangles(M.shape[0])
        M[lower] = M[upper]
        return M

    def gravity_torque(self, q: np.ndarray) -> np.ndarray:
        """g(q) [N m], shape (n,)."""
        return pin.computeGeneralizedGravity(self.model, self.data, q).copy()

    def coriolis(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """C(q, q̇) q̇ [N m], shape (n,): RNEA at zero acceleration minus gravity."""
        h = pin.nonLinearEffects(self.model, self.data, q, v).copy()
        return h - self.gravity_torque(q)

    def coriolis_matrix(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """C(q, q̇) [kg m^2/s], shape (n, n), the Christoffel form (Ṁ − 2C skew-symmetric)."""
        return pin.computeCoriolisMatrix(self.model, self.data, q, v).copy()

    def friction_torque(self, v: np.ndarray) -> np.ndarray:
        """f(q̇) = b q̇ + f_C sgn(q̇) [N m], shape (n,)."""
        return self.viscous * v + self.coulomb * np.sign(v)

    def inverse_dynamics(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """τ = M q̈ + C q̇ + g + f [N m], shape (n,)."""
        return pin.rnea(self.model, self.data, q, v, a) + self.friction_torque(v)

    def forward_dynamics(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """q̈ = M⁻¹(τ − C q̇ − g − f) [rad/s^2], shape (n,), through ABA."""
        return pin.aba(self.model, self.data, q, v, tau - self.friction_torque(v)).copy()

    def potential_energy(self, q: np.ndarray) -> float:
        """Gravitational potential energy [J]."""
        return float(pin.computePotentialEnergy(self.model, self.data, q))

    def kinetic_energy(self, q: np.ndarray, v: np.ndarray) -> float:
        """Kinetic energy ½ q̇ᵀ M q̇ [J]."""
        return float(pin.computeKineticEnergy(self.model, self.data, q, v))

    def summary(self) -> dict[str, Any]:
        """A JSON-serialisable description (joints, limits, friction)."""
        return {
            "name": self.name,
            "source": self.source,
            "joints": list(self.joint_names),
            "q_lower": self.q_lower.tolist(),
            "q_upper": self.q_upper.tolist(),
            "torque_min": self.torque_min.tolist(),
            "torque_max": self.torque_max.tolist(),
            "velocity_max": self.velocity_max.tolist(),
            "velocity_unlimited": list(self.velocity_unlimited),
            "viscous": self.viscous.tolist(),
            "coulomb": self.coulomb.tolist(),
            "gravity": self.gravity,
            "locked": dict(self.locked),
        }


@functools.cache
def _triangles(n: int) -> tuple[tuple[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]:
    """The indices (i, j), i > j, of an (n, n) matrix's strict lower triangle and their
    mirrors (j, i) in the upper one (:meth:`Robot.mass_matrix`)."""
    i, j = np.tril_indices(n, -1)
    return (i, j), (j, i)


def per_joint(value: Any, n: int, what: str) -> np.ndarray:
    """``value`` (a number or n numbers) as shape (n,); :class:`SettingsError` naming ``what``
    (the setting, not a joint) otherwise."""
    try:
        arr = np.broadcast_to(np.asarray(value, dtype=float), (n,)).copy()
    except (TypeError, ValueError):
        shown = np.asarray(value).tolist() if np.ndim(value) else value
        raise SettingsError(what, shown, f"expected 1 or {n} values, one per joint") from None
    return arr


def check_torque_limits(
    names: Sequence[str], tmin: np.ndarray, tmax: np.ndarray, source: str = ""
) -> None:
    hint = f" in '{source}' (set an <limit effort> or override the torque limits)" if source else ""
    for i, jn in enumerate(names):
        if not (math.isfinite(tmax[i]) and math.isfinite(tmin[i])):
            raise LimitError(jn, (float(tmin[i]), float(tmax[i])), "torque limits must be finite")
        if tmax[i] <= 0:
            raise LimitError(jn, tmax[i], "torque_max must be positive" + hint)
        if tmin[i] >= tmax[i]:
            raise LimitError(
                jn, (float(tmin[i]), float(tmax[i])), "torque_min must be below torque_max"
            )
        if tmin[i] >= 0:
            raise LimitError(jn, tmin[i], "torque_min must be negative so the joint can brake")


def check_velocity_limits(names: Sequence[str], vmax: np.ndarray) -> None:
    for i, jn in enumerate(names):
        if not vmax[i] > 0:
            raise LimitError(jn, float(vmax[i]), "velocity_max must be positive (inf: no limit)")
