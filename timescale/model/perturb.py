"""Model error: a perturbed copy of an arm, to be the *plant* while the controller keeps the URDF.

The controller's nominal model (m̂, and ĝ / M̂ for the ``diagonal+gravity`` / ``full`` models) is
built from the unperturbed :class:`~timescale.model.robot.Robot`; the simulator integrates the
perturbed one. :func:`perturb` never touches its input: it returns a new Robot with its own
Pinocchio model (``robot.model.copy()``), whose body inertias (``pin.Inertia`` objects of
``model.inertias``) and friction are changed:

- ``payload``: a mass Δm = payload × m_last [kg] on the last moving body (the last joint's body,
  with the fixed links after it merged in by the reduced model). For ``payload > 0`` it is a
  point mass at ``payload_point`` (default: that body's centre of mass), so the body's
  rotational inertia about its centre of mass grows by the parallel-axis term only; for
  ``payload < 0`` (down to −1, exclusive) the body becomes uniformly lighter: its mass and
  rotational inertia are scaled by (1 + payload), centre of mass unchanged.
- ``mass_scale``: each body's mass *and* rotational inertia scaled by the factor (uniform
  density change: the inertia stays physical), a scalar or one factor per joint, shape (n,).
- ``friction_scale``: viscous b_i and Coulomb f_Ci of eq. (1) scaled by the factor(s).

Torque limits, joint limits and gravity are kept.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from timescale.exceptions import SettingsError
from timescale.model.robot import Robot


@dataclass(frozen=True)
class Perturbation:
    """One model error; SI units, factors dimensionless. The identity is ``Perturbation()``.

    ``mass_scale`` and ``friction_scale`` are scalars or tuples of one factor per joint.
    """

    payload: float = 0.0  #: Δm / m_last, in (−1, ∞)
    mass_scale: float | tuple[float, ...] = 1.0
    friction_scale: float | tuple[float, ...] = 1.0
    payload_point: tuple[float, float, float] | None = None  #: [m], in the last body's frame

    def apply(self, robot: Robot) -> Robot:
        """The perturbed copy of ``robot`` (see :func:`perturb`)."""
        return perturb(
            robot,
            payload=self.payload,
            mass_scale=self.mass_scale,
            friction_scale=self.friction_scale,
            payload_point=self.payload_point,
        )

    @property
    def is_identity(self) -> bool:
        """True when :meth:`apply` returns an arm with the same dynamics."""
        return (
            self.payload == 0.0
            and bool(np.all(np.asarray(self.mass_scale) == 1.0))
            and bool(np.all(np.asarray(self.friction_scale) == 1.0))
        )


def _factors(value: Any, n: int, what: str, allow_zero: bool) -> np.ndarray:
    try:
        arr = np.broadcast_to(np.asarray(value, dtype=float), (n,)).copy()
    except (TypeError, ValueError):
        raise SettingsError(what, value, f"expected a number or {n} numbers") from None
    low_ok = arr >= 0 if allow_zero else arr > 0
    if not (np.all(np.isfinite(arr)) and np.all(low_ok)):
        sign = "non-negative" if allow_zero else "positive"
        raise SettingsError(what, arr.tolist(), f"scale factors must be finite and {sign}")
    return arr


def _scaled(inertia: pin.Inertia, k: float) -> pin.Inertia:
    """The same body with mass and rotational inertia times k, centre of mass unchanged."""
    return pin.Inertia(k * inertia.mass, inertia.lever.copy(), k * inertia.inertia.copy())


def perturb(
    robot: Robot,
    payload: float = 0.0,
    mass_scale: float | Sequence[float] = 1.0,
    friction_scale: float | Sequence[float] = 1.0,
    payload_point: Sequence[float] | None = None,
) -> Robot:
    """A copy of ``robot`` with model error (module docstring); ``robot`` is not modified.

    Args:
        robot: the nominal arm (what the controller is told).
        payload: Δm / m_last, > −1: +1.0 doubles the last body's mass, −0.5 halves it.
        mass_scale: factor(s) > 0 on each body's mass and rotational inertia, shape () or (n,).
        friction_scale: factor(s) ≥ 0 on b_i and f_Ci, shape () or (n,).
        payload_point: where a positive payload sits [m], in the last body's frame; default its
            centre of mass.

    Raises:
        SettingsError: a payload ≤ −1 or non-finite, a non-positive mass factor, a negative
            friction factor, a wrong number of factors.
    """
    n = robot.n
    if not (isinstance(payload, int | float | np.floating) and math.isfinite(payload)):
        raise SettingsError("payload", payload, "must be a finite number")
    if payload <= -1.0:
        raise SettingsError("payload", payload, "must be > -1 (a body cannot lose all its mass)")
    ks = _factors(mass_scale, n, "mass_scale", allow_zero=False)
    kf = _factors(friction_scale, n, "friction_scale", allow_zero=True)
    model = robot.model.copy()
    for j in range(1, model.njoints):
        model.inertias[j] = _scaled(model.inertias[j], float(ks[j - 1]))
    last = model.njoints - 1
    body = model.inertias[last]
    if payload < 0:
        model.inertias[last] = _scaled(body, 1.0 + payload)
    elif payload > 0:
        if payload_point is None:
            point = body.lever.copy()
        else:
            point = np.asarray(payload_point, dtype=float).reshape(3)
        extra = pin.Inertia(payload * body.mass, point, np.zeros((3, 3)))
        model.inertias[last] = body + extra
    return dataclasses.replace(
        robot,
        model=model,
        viscous=robot.viscous * kf,
        coulomb=robot.coulomb * kf,
    )


def random_perturbation(
    n: int,
    rng: np.random.Generator,
    payload: tuple[float, float] = (-0.5, 1.0),
    mass: float = 0.3,
    friction: tuple[float, float] = (0.0, 2.0),
) -> Perturbation:
    """A Monte Carlo draw: payload ∈ ``payload``, each body's factor ∈ [1 − mass, 1 + mass],
    each joint's friction factor ∈ ``friction`` (all uniform)."""
    return Perturbation(
        payload=float(rng.uniform(*payload)),
        mass_scale=tuple(float(x) for x in rng.uniform(1.0 - mass, 1.0 + mass, n)),
        friction_scale=tuple(float(x) for x in rng.uniform(*friction, n)),
    )
