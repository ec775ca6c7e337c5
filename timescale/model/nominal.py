"""Nominal models: what the controller believes about the arm.

The paper's controller knows only the decoupled model m̂_i q̈_i = τ_i (eq. 4). Every controller
here writes its feedforward along the path as

    τ_ff = k(q, q̇) p̈ + h(q, q̇),      k, h of shape (n,),

where p̈ is the path acceleration the scheme commands (s̈ for eq. 22, σ̈ for eqs. 28 and 38).
The three models (hats: the controller's URDF model, which may differ from the plant):

- ``diagonal`` (the paper): k = m̂ ∘ a, h = 0;
- ``diagonal+gravity``: k = m̂ ∘ a, h = ĝ(q) [+ f̂(q̇)];
- ``full``: k = M̂(q) a, h = Ĉ(q, q̇) q̇ + ĝ(q) [+ f̂(q̇)], inverse dynamics on the URDF model,
  since on the path q̈_d = a p̈ (eq. 5) and M̂ q̈_d + Ĉ q̇ + ĝ + f̂ = (M̂ a) p̈ + h.

f̂(q̇) = b̂ ∘ q̇ + f̂_C ∘ sgn(q̇) is the URDF's friction (eq. 1), optional. h uses the *measured*
q̇ (not the reference a σ̇), so τ stays affine in p̈ and in c̈.

The c̈ bounds (31)–(32) for any of them. The time-scaling law (28) with a nominal model is

    τ = k σ̈ + h + K_v ė_p + K_p e_p,    σ̈ = c̈ s + γ,  γ = 2 ċ ṡ + c s̈      (27)

so τ_i = A_i c̈ + B_i with A_i = k_i s and B_i = k_i γ + h_i + k_vi ė_pi + k_pi e_pi, where
e_p, ė_p of eqs. (29)–(30) do not depend on c̈. The torque limits (2), τ_i^min ≤ τ_i ≤ τ_i^max,
are then one linear inequality in c̈ per joint:

    A_i > 0:  (τ_i^min − B_i)/A_i ≤ c̈ ≤ (τ_i^max − B_i)/A_i,
    A_i < 0:  (τ_i^max − B_i)/A_i ≤ c̈ ≤ (τ_i^min − B_i)/A_i   (dividing by A_i < 0 flips),
    A_i = 0:  no bound (c̈ cannot change τ_i; the joint's torque is B_i whatever c̈ is),

and eqs. (31)–(32) intersect them: c̈^max = min_i c̈_i^max, c̈^min = max_i c̈_i^min (an empty
interval when c̈^min > c̈^max). For ``diagonal`` with a_i > 0 this is the paper's bound before
eq. (31), c̈_i^max = (τ_i^max − m̂_i a_i γ − k_vi ė_pi − k_pi e_pi)/(m̂_i a_i s). For
``diagonal+gravity`` the numerator loses ĝ_i (+ f̂_i): the bounds reflect the torque really
left for acceleration once gravity (and friction) are held. For ``full`` A_i = (M̂(q) a)_i s,
which couples the joints: a joint that does not move (a_i = 0) still gets A_i ≠ 0 through
M̂_ij a_j and is bounded, and A_i may have either sign along the path. The same algebra gives
the s̈ interval of eq. (22) (s = 1, γ = 0 replaced by p̈ = s̈) and the σ̈ interval of eq. (40);
:func:`timescale.control.kernels.interval` computes all of them.

The controller's URDF model may differ from the plant (e.g. a wrong payload,
:func:`with_payload`): pass it as ``robot``.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Callable
from functools import partial
from typing import TYPE_CHECKING, ClassVar

import numpy as np
import pinocchio as pin

from timescale.exceptions import JointNameError, SettingsError

if TYPE_CHECKING:
    from timescale.model.robot import Robot

MODELS = ("diagonal", "diagonal+gravity", "full")


class NominalModel(ABC):
    """τ_ff = k p̈ + h; :meth:`coefficients` returns (k, h), each of shape (n,).

    The compiled laws (:class:`timescale.control.kernels.FastLaw`) take k, h once when
    ``constant``, else before each evaluation: h alone from :meth:`gravity_only` where the
    model gives that (k constant), else from :meth:`coefficients`.
    """

    name: str = ""
    #: k and h do not depend on the state (written once)
    constant: ClassVar[bool] = False

    def gravity_only(self) -> Callable[[np.ndarray], np.ndarray] | None:
        """h(q) [N m] as one call where k is constant and h is ĝ(q) alone, else None."""
        return None

    def inertia(self) -> np.ndarray | None:
        """m̂ [kg m^2], shape (n,), of a decoupled model (M̂ = diag m̂ along any path), None
        for a coupled one (:meth:`mass`)."""
        return None

    def mass(self, q: np.ndarray) -> np.ndarray:
        """M̂(q) [kg m^2], shape (n, n), of a coupled model at q [rad], its upper triangle
        (what CRBA fills; the kernels read only that): along a path the feedforward is
        M̂ q̈_d = (M̂ q_d′) σ̈ + (M̂ q_d″) σ̇² (:mod:`timescale.control.kernels`)."""
        raise NotImplementedError(f"the {self.name} model is decoupled: see inertia()")

    @abstractmethod
    def coefficients(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(k, h) [N m per unit p̈, N m] at the measured state q [rad], q̇ [rad/s]."""


class Diagonal(NominalModel):
    """The paper's nominal model (4): k = m̂ ∘ a, h = 0."""

    name = "diagonal"
    constant = True

    def __init__(self, m_hat: np.ndarray, a: np.ndarray) -> None:
        self.m_hat = np.asarray(m_hat, dtype=float)
        self.k = self.m_hat * np.asarray(a, dtype=float)
        self.h = np.zeros_like(self.k)

    def inertia(self) -> np.ndarray | None:
        return self.m_hat

    def coefficients(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.k, self.h


class DiagonalGravity(NominalModel):
    """k = m̂ ∘ a, h = ĝ(q) (+ f̂(q̇) if ``friction``) from the controller's URDF model."""

    name = "diagonal+gravity"

    def __init__(self, m_hat: np.ndarray, a: np.ndarray, robot: Robot, friction: bool = False):
        self.m_hat = np.asarray(m_hat, dtype=float)
        self.k = self.m_hat * np.asarray(a, dtype=float)
        self.model = robot.model.copy()
        self.model.gravity.linear = np.array([0.0, 0.0, -robot.gravity])
        self.data = self.model.createData()
        self.friction = friction
        self.viscous = robot.viscous.copy()
        self.coulomb = robot.coulomb.copy()

    def inertia(self) -> np.ndarray | None:
        return self.m_hat

    def gravity_only(self) -> Callable[[np.ndarray], np.ndarray] | None:
        """ĝ(q), the very Pinocchio call of :meth:`coefficients` (without the friction)."""
        if self.friction:
            return None
        return partial(pin.computeGeneralizedGravity, self.model, self.data)

    def coefficients(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        h = pin.computeGeneralizedGravity(self.model, self.data, q)
        if self.friction:
            h = h + self.viscous * v + self.coulomb * np.sign(v)
        return self.k, h


class Full(NominalModel):
    """k = M̂(q) a, h = Ĉ(q, q̇) q̇ + ĝ(q) (+ f̂(q̇)): inverse dynamics on the URDF model."""

    name = "full"

    def __init__(self, a: np.ndarray, robot: Robot, friction: bool = False) -> None:
        self.a = np.asarray(a, dtype=float)
        self.model = robot.model.copy()
        self.model.gravity.linear = np.array([0.0, 0.0, -robot.gravity])
        self.data = self.model.createData()
        self.zero = np.zeros(self.a.size)
        self.friction = friction
        self.viscous = robot.viscous.copy()
        self.coulomb = robot.coulomb.copy()

    def mass(self, q: np.ndarray) -> np.ndarray:
        return pin.crba(self.model, self.data, q)  # type: ignore[no-any-return]

    def coefficients(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        h = pin.rnea(self.model, self.data, q, v, self.zero).copy()  # C q̇ + g
        # M a by RNEA's linearity in q̈: rnea(q, v, a) − rnea(q, v, 0); cheaper than CRBA
        k = pin.rnea(self.model, self.data, q, v, self.a) - h
        if self.friction:
            h = h + self.viscous * v + self.coulomb * np.sign(v)
        return k, h


def make_model(
    name: str,
    m_hat: np.ndarray,
    a: np.ndarray,
    robot: Robot | None = None,
    friction: bool = False,
) -> NominalModel:
    """Build the nominal model called ``name`` (one of :data:`MODELS`)."""
    if name == "diagonal":
        return Diagonal(m_hat, a)
    if name not in MODELS:
        raise SettingsError("model", name, "expected one of " + ", ".join(MODELS))
    if robot is None:
        raise SettingsError("model", name, "needs the controller's URDF model (robot)")
    if name == "diagonal+gravity":
        return DiagonalGravity(m_hat, a, robot, friction)
    return Full(a, robot, friction)


def with_payload(
    robot: Robot,
    mass: float,
    com: np.ndarray | tuple[float, float, float] = (0.0, 0.0, 0.0),
    joint: str | None = None,
) -> Robot:
    """A copy of ``robot`` carrying a point mass: the controller's model with a payload.

    ``mass`` [kg] (negative to remove mass the model has) is attached rigidly to the body of
    ``joint`` (default the last joint) at ``com`` [m] in that joint's frame. Use it as the
    controller's URDF model (``Task(controller_robot=...)``) to give ``diagonal+gravity`` or
    ``full`` a deliberately wrong payload, or as the plant to load the arm.

    Raises:
        SettingsError: a non-finite mass or position, or a body left with negative mass.
        JointNameError: ``joint`` is not one of the robot's joints.
    """
    import dataclasses

    com_arr = np.asarray(com, dtype=float).reshape(-1)
    if not math.isfinite(mass) or com_arr.shape != (3,) or not np.all(np.isfinite(com_arr)):
        raise SettingsError("payload", (mass, com_arr.tolist()), "mass and com must be finite")
    if joint is None:
        jid = robot.model.njoints - 1
    elif joint in robot.joint_names:
        jid = robot.model.getJointId(joint)
    else:
        raise JointNameError(joint, robot.joint_names)
    model = robot.model.copy()
    old = model.inertias[jid]
    if old.mass + mass < 0:
        raise SettingsError(
            "payload", mass, f"leaves body of joint '{model.names[jid]}' with negative mass"
        )
    model.inertias[jid] = old + pin.Inertia(float(mass), com_arr, np.zeros((3, 3)))
    return dataclasses.replace(robot, model=model)
