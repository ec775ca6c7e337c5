"""Nominal models: what the controller believes about the arm.

The paper's controller knows only the decoupled model m̂_i q̈_i = τ_i (eq. 4). Every controller
here writes its feedforward along the path as

    τ_ff = k(q, q̇) p̈ + h(q, q̇),      k, h of shape (n,),

where p̈ is the path acceleration the scheme commands (s̈ for eq. 22, σ̈ for eqs. 28 and 38).
The three models:

- ``diagonal`` (the paper): k = m̂ ∘ a, h = 0;
- ``diagonal+gravity``: k = m̂ ∘ a, h = ĝ(q) [+ f̂(q̇)] from the controller's URDF model;
- ``full``: k = M̂(q) a, h = Ĉ(q, q̇) q̇ + ĝ(q) [+ f̂(q̇)], inverse dynamics on the URDF model.

Because τ is affine in p̈, the torque limits of eq. (2) turn into an interval of p̈ (and of c̈)
for every model alike (see :mod:`timescale.controllers.base`). The controller's URDF model may
differ from the plant (e.g. a wrong payload): pass it as ``robot``.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from timescale.exceptions import SettingsError

if TYPE_CHECKING:
    from timescale.robot import Robot

MODELS = ("diagonal", "diagonal+gravity", "full")


class NominalModel(ABC):
    """τ_ff = k p̈ + h; :meth:`coefficients` returns (k, h), each of shape (n,)."""

    name: str = ""

    @abstractmethod
    def coefficients(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(k, h) [N m per unit p̈, N m] at the measured state q [rad], q̇ [rad/s]."""


class Diagonal(NominalModel):
    """The paper's nominal model (4): k = m̂ ∘ a, h = 0."""

    name = "diagonal"

    def __init__(self, m_hat: np.ndarray, a: np.ndarray) -> None:
        self.k = np.asarray(m_hat, dtype=float) * np.asarray(a, dtype=float)
        self.h = np.zeros_like(self.k)

    def coefficients(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.k, self.h


class DiagonalGravity(NominalModel):
    """k = m̂ ∘ a, h = ĝ(q) (+ f̂(q̇) if ``friction``) from the controller's URDF model."""

    name = "diagonal+gravity"

    def __init__(self, m_hat: np.ndarray, a: np.ndarray, robot: Robot, friction: bool = False):
        self.k = np.asarray(m_hat, dtype=float) * np.asarray(a, dtype=float)
        self.model = robot.model.copy()
        self.model.gravity.linear = np.array([0.0, 0.0, -robot.gravity])
        self.data = self.model.createData()
        self.friction = friction
        self.viscous = robot.viscous.copy()
        self.coulomb = robot.coulomb.copy()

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
