"""Dahl and Nielsen's online time scaling with a velocity profile, eqs. (38)–(42).

τ_i = m̂_i a_i σ̈ + k_vi ė_pi + k_pi e_pi (38), with σ driven by the internal feedback
σ̈ = sat(u; σ̈^min, σ̈^max) (39)–(40), u = v_2(σ) + (α/2)(v_1(σ)² − σ̇²) (41), and the velocity
profile v_1 of the nominal plan with v_2 = v_1 dv_1/dσ (42). Per ``NOTES.md``, v_2 takes the
path *accelerations* s̈^max, s̈^min (the text writes ṡ), and the decelerating branch is
v_1(σ) = sqrt(2 s̈^min (σ − s_f)), continuous at s_s.

Two choices the paper leaves open, documented here:

- The path is traversed forward only: σ̇ does not become negative (σ̈ is set to 0 when σ̇ ≤ 0
  and σ̈ < 0). Without it, eq. (41) near s_f has u = s̈^min (1 − α (s_f − σ)) < 0 at σ̇ = 0 for
  s_f − σ < 1/α, and σ would run backwards.
- The reference stops at the goal: once σ reaches s_f, σ is held there at rest. Eq. (42) has
  v_1 = v_2 = 0 beyond s_f, so (41) only brakes as −(α/2) σ̇², with no position term: when the
  true arm cannot brake as hard as the nominal profile assumes, σ would run past the goal.
- An empty σ̈ interval takes the midpoint (lo + hi)/2, see :func:`timescale.control.base.saturate_in`.

The scheme's own reference is q_d(σ(t)), Section 6.4.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from timescale.control.base import Controller, affine_interval, rk4_substeps, saturate_in
from timescale.plan.bang_bang import BangBangPlan


class DahlNielsenController(Controller):
    """Eqs. (38)–(42); internal state z = (σ, σ̇), with σ(0) = s_0, σ̇(0) = v_1(s_0) = 0."""

    scheme: ClassVar[str] = "dahl_nielsen"
    n_states: ClassVar[int] = 2
    #: the velocity profile (42) is built from the bang-bang plan's switch point and bounds
    plan: BangBangPlan

    def initial_state(self) -> np.ndarray:
        return np.array([self.plan.path.s0, 0.0])

    def profile(self, sigma: float) -> tuple[float, float]:
        """(v_1(σ)², v_2(σ)) of eq. (42) [1/s^2 in s-units]."""
        p = self.plan
        s0, sf = p.path.s0, p.path.sf
        if p.duration <= 0.0 or sigma < s0 or sigma > sf:
            return 0.0, 0.0
        if sigma <= p.s_switch:
            return 2.0 * p.sdd_max * (sigma - s0), p.sdd_max
        return 2.0 * p.sdd_min * (sigma - sf), p.sdd_min

    def law(
        self, t: float, q: np.ndarray, v: np.ndarray, z: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        sigma, sigma_d = float(z[0]), float(z[1])
        sf = self.plan.path.sf
        k, h = self.model.coefficients(q, v)
        if sigma >= sf:  # the end of the path: hold the goal
            e = self.a * sf + self.b - q
            fb = self.kv * (-v) + self.kp * e
            self.last_empty = False
            return h + fb, np.zeros(2)
        sigma_dd, self.last_empty, fb = self._acceleration(q, v, sigma, sigma_d, k, h)
        tau = k * sigma_dd + h + fb  # eq. (38)
        return tau, np.array([sigma_d, sigma_dd])

    def _acceleration(
        self,
        q: np.ndarray,
        v: np.ndarray,
        sigma: float,
        sigma_d: float,
        k: np.ndarray,
        h: np.ndarray,
    ) -> tuple[float, bool, np.ndarray]:
        """σ̈ of eqs. (39)–(41) for σ < s_f, whether its interval was empty, and the feedback."""
        e = self.a * sigma + self.b - q  # e_p = q_d(σ) − q
        ed = self.a * sigma_d - v
        fb = self.kv * ed + self.kp * e
        lo, hi = affine_interval(k, h + fb, self.torque_min, self.torque_max)  # eq. (40)
        v1_sq, v2 = self.profile(sigma)
        u = v2 + 0.5 * self.gains.alpha * (v1_sq - sigma_d * sigma_d)  # eq. (41)
        sigma_dd, empty = saturate_in(u, lo, hi, midpoint=True)
        if sigma_d <= 0.0 and sigma_dd < 0.0:  # forward only
            sigma_dd = 0.0
        return sigma_dd, empty, fb

    def advance(
        self,
        t0: float,
        t1: float,
        q: np.ndarray,
        v: np.ndarray,
        z: np.ndarray,
        max_step: float = 1e-4,
    ) -> np.ndarray:
        """z(t1) from z(t0) with (q, v) held: the RK4 substeps of the base class.

        The same arithmetic as :meth:`Controller.advance`, but the nominal model's k(q, q̇),
        h(q, q̇) are evaluated once, since they depend on the held measurement only, and the
        torque is not formed: the stiff feedback (41) (α = 5000) needs substeps of ≤ 1e-4 s.
        """
        k, h = self.model.coefficients(q, v)
        sf = self.plan.path.sf

        def rate(t: float, z: np.ndarray) -> np.ndarray:  # autonomous: (41) has no t
            sigma, sigma_d = float(z[0]), float(z[1])
            if sigma >= sf:
                self.last_empty = False
                return np.zeros(2)
            sigma_dd, self.last_empty, _ = self._acceleration(q, v, sigma, sigma_d, k, h)
            return np.array([sigma_d, sigma_dd])

        return rk4_substeps(rate, t0, t1, z, max_step)

    def reference(self, t: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        z = np.atleast_2d(z)
        sf = self.plan.path.sf
        sigma_d = np.where(z[:, 0] >= sf, 0.0, z[:, 1])
        return self.path(np.minimum(z[:, 0], sf)), np.multiply.outer(sigma_d, self.a)

    def path_parameter(self, t: np.ndarray, z: np.ndarray) -> np.ndarray:
        return np.minimum(np.atleast_2d(z)[:, 0], self.plan.path.sf)
