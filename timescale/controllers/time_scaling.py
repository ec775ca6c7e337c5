"""The paper's dynamic time scaling of trajectories, eqs. (25)–(35).

The reference is q_d(σ) with σ = c s (25)–(26); the tracking law (28) is

    τ_i = m̂_i a_i σ̈ + k_vi ė_pi + k_pi e_pi,   σ̈ = c̈ s + γ,   γ = 2 ċ ṡ + c s̈   (27)

so τ_i = A_i c̈ + B_i with A_i = m̂_i a_i s and B_i = m̂_i a_i γ + k_vi ė_pi + k_pi e_pi, and the
torque limits (2) bound c̈ joint by joint (the bounds before eq. 31, generalised to A_i < 0 and
A_i = 0 by :func:`timescale.controllers.base.affine_interval`); eqs. (31)–(32) intersect them.
The internal feedback (33)–(35): ċ' = c̈ = sat(u; c̈^min, c̈^max), u = −k_vc ċ + k_pc (1 − c),
with c(0) = 1, ċ(0) = 0 (eq. 34 saturates at the accelerations c̈^min, c̈^max; NOTES.md).
An empty c̈ interval takes the midpoint rule of :func:`timescale.controllers.base.saturate_in`.
After t_f the plan holds s = s_f, ṡ = s̈ = 0 while c returns to 1.

With a general nominal model (``timescale.nominal``) m̂ ∘ a becomes k(q, q̇) and h(q, q̇) is
added to B: the bounds then reflect the torque really left for acceleration.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from timescale.controllers.base import Controller, affine_interval, saturate_in


class TimeScalingController(Controller):
    """Eqs. (28), (31)–(35); internal state z = (c, ċ)."""

    scheme: ClassVar[str] = "time_scaling"
    n_states: ClassVar[int] = 2

    def initial_state(self) -> np.ndarray:
        return np.array([1.0, 0.0])

    def law(
        self, t: float, q: np.ndarray, v: np.ndarray, z: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        c, cd = float(z[0]), float(z[1])
        s, sd, sdd = self.plan.sample(t)
        sigma = c * s  # eq. (25)
        sigma_d = cd * s + c * sd
        gamma = 2.0 * cd * sd + c * sdd  # eq. (27)
        e = self.a * sigma + self.b - q  # eq. (29)
        ed = self.a * sigma_d - v  # eq. (30)
        fb = self.kv * ed + self.kp * e
        k, h = self.model.coefficients(q, v)
        B = k * gamma + h + fb
        lo, hi = affine_interval(k * s, B, self.torque_min, self.torque_max)  # eqs. (31)–(32)
        u = -self.gains.kvc * cd + self.gains.kpc * (1.0 - c)  # eq. (35)
        cdd, self.last_empty = saturate_in(u, lo, hi)  # eq. (34)
        tau = k * (cdd * s) + B  # eq. (28)
        return tau, np.array([cd, cdd])  # eq. (33)

    def reference(self, t: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        z = np.atleast_2d(z)
        s, sd, _ = self.plan.at_time(t)
        sigma = z[:, 0] * s
        sigma_d = z[:, 1] * s + z[:, 0] * sd
        return self.path(sigma), np.multiply.outer(sigma_d, self.a)

    def path_parameter(self, t: np.ndarray, z: np.ndarray) -> np.ndarray:
        return np.atleast_2d(z)[:, 0] * np.asarray(self.plan.at_time(t)[0])

    def scale(self, t: np.ndarray, z: np.ndarray) -> np.ndarray | None:
        return np.atleast_2d(z)[:, 0].copy()
