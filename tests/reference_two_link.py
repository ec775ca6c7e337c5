"""Closed-form dynamics of the paper's two-link direct-drive arm (Appendix, Table 1).

Written from the paper's formulas, independently of Pinocchio and of the URDF, so that the tests
can check the URDF model against it:

    M(q) q̈ + C(q, q̇) q̇ + g(q) + f(q̇) = τ                                          eq. (1)

q = 0 is both links hanging straight down; gravity torques go as sin q1 and sin(q1 + q2).
"""

from __future__ import annotations

import numpy as np

# ---- Table 1 ----------------------------------------------------------------------------
L1 = 0.45  #: length of link 1 [m]
L2 = 0.45  #: length of link 2 [m] (does not enter the dynamics)
LC1 = 0.091  #: joint 1 to the centre of mass of link 1 [m]
LC2 = 0.048  #: joint 2 to the centre of mass of link 2 [m]
M1 = 23.90  #: mass of link 1 [kg]
M2 = 3.88  #: mass of link 2 [kg]
I1 = 1.27  #: inertia of link 1 about its centre of mass [kg m^2]
I2 = 0.09  #: inertia of link 2 about its centre of mass [kg m^2]
G = 9.8  #: gravity acceleration [m/s^2]

# ---- Appendix: friction; Section 6: torque limits ---------------------------------------
B = np.array([2.288, 0.175])  #: viscous friction b_i [N m s/rad]
FC = np.array([7.5, 1.7])  #: Coulomb friction f_Ci [N m]
TAU_MAX = np.array([45.0, 4.0])  #: τ^max [N m]
TAU_MIN = -TAU_MAX  #: τ^min [N m]


def mass_matrix(q: np.ndarray) -> np.ndarray:
    """M(q) [kg m^2] of the Appendix."""
    c2 = np.cos(q[1])
    m11 = M1 * LC1**2 + M2 * (L1**2 + LC2**2 + 2.0 * L1 * LC2 * c2) + I1 + I2
    m12 = M2 * (LC2**2 + L1 * LC2 * c2) + I2
    m22 = M2 * LC2**2 + I2
    return np.array([[m11, m12], [m12, m22]])


def coriolis_matrix(q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """C(q, q̇) [kg m^2/s] of the Appendix."""
    h = M2 * L1 * LC2 * np.sin(q[1])
    return np.array(
        [
            [-h * qd[1], -h * (qd[0] + qd[1])],
            [h * qd[0], 0.0],
        ]
    )


def gravity_torque(q: np.ndarray, g: float = G) -> np.ndarray:
    """g(q) [N m] of the Appendix."""
    s1 = np.sin(q[0])
    s12 = np.sin(q[0] + q[1])
    return np.array(
        [
            (M1 * LC1 + M2 * L1) * g * s1 + M2 * LC2 * g * s12,
            M2 * LC2 * g * s12,
        ]
    )


def friction_torque(qd: np.ndarray) -> np.ndarray:
    """f(q̇) = b q̇ + f_C sgn(q̇) [N m] of the Appendix."""
    return B * qd + FC * np.sign(qd)


def inverse_dynamics(q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, g: float = G) -> np.ndarray:
    """τ = M q̈ + C q̇ + g + f [N m], eq. (1)."""
    return (
        mass_matrix(q) @ qdd
        + coriolis_matrix(q, qd) @ qd
        + gravity_torque(q, g)
        + friction_torque(qd)
    )


def forward_dynamics(q: np.ndarray, qd: np.ndarray, tau: np.ndarray, g: float = G) -> np.ndarray:
    """q̈ = M⁻¹ (τ − C q̇ − g − f) [rad/s^2], eq. (1)."""
    rhs = tau - coriolis_matrix(q, qd) @ qd - gravity_torque(q, g) - friction_torque(qd)
    return np.linalg.solve(mass_matrix(q), rhs)
