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

The arrival stage's stateless parts (``parts``: friction compensation in h, hence in the σ̈
bounds (40); damping after t_f in the feedback) add their terms; eq. (41) is left as it is.

Kinematic limits (not in the paper): the velocity profile gets the plan's coast at ṡ_max
(:meth:`DahlNielsenController.profile`), and σ̈ is clipped, after the torque interval (40),
into the acceleration cap |σ̈| ≤ min_i α_i/|a_i| and then into the velocity viability bound
σ̈ ∈ [−λ(σ̇_max + σ̇), λ(σ̇_max − σ̇)] of :func:`timescale.control.base.velocity_interval`
(the velocity bound wins, as for time scaling: :mod:`timescale.control.time_scaling`; such a
conflict counts as an empty interval). σ̇ is the
scheme's own state, so the bound acts on it directly, in continuous and sampled use alike (the
sampled advance integrates the same law in RK4 substeps).

The scheme's own reference is q_d(σ(t)), Section 6.4.
"""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np

from timescale.control.base import (
    Controller,
    affine_interval,
    clip_into,
    rk4_substeps,
    saturate_in,
    velocity_interval,
)
from timescale.plan.bang_bang import BangBangPlan


class DahlNielsenController(Controller):
    """Eqs. (38)–(42); internal state z = (σ, σ̇), with σ(0) = s_0, σ̇(0) = v_1(s_0) = 0."""

    scheme: ClassVar[str] = "dahl_nielsen"
    #: the compiled form of this law (timescale.control.kernels), not inherited by subclasses
    kernel_scheme: ClassVar[int] = 1
    n_states: ClassVar[int] = 2
    #: the velocity profile (42) is built from the bang-bang plan's switch point and bounds
    plan: BangBangPlan

    @property
    def _kinematic(self) -> bool:
        return self.sd_max < math.inf or self.sdd_cap < math.inf

    def initial_state(self) -> np.ndarray:
        return np.array([self.plan.path.s0, 0.0])

    def profile(self, sigma: float) -> tuple[float, float]:
        """(v_1(σ)², v_2(σ)) of eq. (42) [1/s^2 in s-units], with the plan's coast.

        Under a velocity limit the plan is bang–coast–bang (:mod:`timescale.plan.bang_bang`)
        and the profile gets the same coast: v_1(σ) = ṡ_max and v_2(σ) = 0 for
        s_s < σ < s_b (s_b = s(t_b), where the braking branch sqrt(2 s̈^min (σ − s_f)) meets
        ṡ_max); with s_b = s_s (no velocity limit binding) it is eq. (42) exactly.
        """
        p = self.plan
        s0, sf = p.path.s0, p.path.sf
        if p.duration <= 0.0 or sigma < s0 or sigma > sf:
            return 0.0, 0.0
        if sigma <= p.s_switch:
            return 2.0 * p.sdd_max * (sigma - s0), p.sdd_max
        if sigma < p.s_brake:  # the coast at ṡ_max
            return p.sd_switch * p.sd_switch, 0.0
        return 2.0 * p.sdd_min * (sigma - sf), p.sdd_min

    def law(
        self, t: float, q: np.ndarray, v: np.ndarray, z: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        sigma, sigma_d = float(z[0]), float(z[1])
        sf = self.plan.path.sf
        k, h = self.model.coefficients(q, v)
        if sigma >= sf:  # the end of the path: hold the goal
            e = self.a * sf + self.b - q
            fb = self.part_feedback(t, e, -v, z, self.kv * (-v) + self.kp * e)
            self.last_empty = False
            hh = self.part_feedforward(t, q, v, e, h)
            return self.clip_command(hh + fb, self.arm_limits(hh, q, v)), np.zeros(2)
        sigma_dd, self.last_empty, fb, h, box = self._acceleration(t, q, v, z, k, h)
        tau = self.clip_command(k * sigma_dd + h + fb, box)  # eq. (38), within the arm's bound
        return tau, np.array([sigma_d, sigma_dd])

    def _acceleration(
        self,
        t: float,
        q: np.ndarray,
        v: np.ndarray,
        z: np.ndarray,
        k: np.ndarray,
        h: np.ndarray,
    ) -> tuple[float, bool, np.ndarray, np.ndarray, tuple[np.ndarray, ...] | None]:
        """σ̈ of eqs. (39)–(41) for σ < s_f, whether its interval was empty, the feedback and h
        (with the arrival parts' terms, which enter the σ̈ bounds of eq. (40)), and the box of
        the arm's viability bound (:class:`~timescale.control.base.ArmBound`), within which
        eq. (40) is taken."""
        sigma, sigma_d = float(z[0]), float(z[1])
        e = self.a * sigma + self.b - q  # e_p = q_d(σ) − q
        ed = self.a * sigma_d - v
        fb = self.part_feedback(t, e, ed, z, self.kv * ed + self.kp * e)
        h = self.part_feedforward(t, q, v, e, h)
        box = self.arm_limits(h, q, v)
        if box is None:
            lo, hi = affine_interval(k, h + fb, self.torque_min, self.torque_max)  # eq. (40)
        else:
            lo, hi = affine_interval(k, h + fb, box[2], box[3])
        v1_sq, v2 = self.profile(sigma)
        u = v2 + 0.5 * self.gains.alpha * (v1_sq - sigma_d * sigma_d)  # eq. (41)
        sigma_dd, empty = saturate_in(u, lo, hi, midpoint=True)
        if self._kinematic:  # the acceleration cap, then the velocity bound (module docstring)
            torque_dd = sigma_dd
            cap = self.sdd_cap
            sigma_dd = clip_into(sigma_dd, -cap, cap)
            v_lo, v_hi = velocity_interval(sigma_d, self.sd_max, self.velocity_rate)
            before = sigma_dd
            sigma_dd = clip_into(sigma_dd, v_lo, v_hi)
            if sigma_dd != before:
                self.velocity_clips += 1
            if sigma_dd != torque_dd and not lo <= sigma_dd <= hi:
                empty = True  # the combined interval (40) ∩ acceleration ∩ velocity is empty
        if sigma_d <= 0.0 and sigma_dd < 0.0:  # forward only
            sigma_dd = 0.0
        return sigma_dd, empty, fb, h, box

    def advance(
        self,
        t0: float,
        t1: float,
        q: np.ndarray,
        v: np.ndarray,
        z: np.ndarray,
        max_step: float = 1e-4,
    ) -> np.ndarray:
        """z(t1) from z(t0) over a period that starts with the measurement (q, q̇).

        RK4 substeps (≤ ``max_step``) of eqs. (39)–(41), with the measured position carried
        forward at the measured velocity, q̂(t) = q + q̇ (t − t0), and q̇ held. Holding q as well
        (zero-order hold) biases σ̈: in a saturated period σ̈ = (τ_j^lim − h_j − k_vj ė_pj −
        k_pj e_pj)/k_j ties σ to the arm with the stiffness k_pj/k_j (40 000 1/s² on the
        paper's joint 2), so a position that lags by q̇ (t − t0) holds σ back by about
        (k_p/k) q̇ T/2 in acceleration, of the order of σ̈ itself at 1 kHz. The sampled run then
        tracked a slower reference and its peak error was not the continuous one at any rate:
        1.254e-2, 1.090e-2, 6.39e-3, 7.99e-3, 9.05e-3 rad at 1, 2, 5, 10, 20 kHz against
        1.014e-2 continuous (joint 1, Section 6); carried forward the error is O(T²) and the
        table converges monotonically (tests/test_realtime.py).
        The nominal model's k(q, q̇), h(q, q̇) are those of the measurement (evaluated once).
        Eq. (41) is stiff (|∂σ̈/∂σ̇| = α σ̇ ≈ 2e4 1/s): RK4 steps of 1e-4 s resolve it (1e-5 s
        changes the table above by less than 1e-7 rad). The free mode σ̈ = v_2 + (α/2)(v_1(σ)²
        − σ̇²) has no closed form in t (with w = e^{ασ/2} it becomes ẅ = (α/2) v_2 w (1 + 2 ln w)
        on a branch of eq. (42)), so the update stays numerical; compiled
        (:mod:`timescale.control.kernels`) it costs a few µs per period.
        """
        k, h = self.model.coefficients(q, v)
        sf = self.plan.path.sf

        def rate(tau: float, z: np.ndarray) -> np.ndarray:  # tau: time into the period
            if float(z[0]) >= sf:
                self.last_empty = False
                return np.zeros(2)
            q_hat = q + v * tau
            sigma_dd, self.last_empty, _, _, _ = self._acceleration(t0 + tau, q_hat, v, z, k, h)
            return np.array([float(z[1]), sigma_dd])

        return rk4_substeps(rate, 0.0, t1 - t0, z, max_step)

    def reference(self, t: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        z = np.atleast_2d(z)
        sf = self.plan.path.sf
        sigma_d = np.where(z[:, 0] >= sf, 0.0, z[:, 1])
        return self.path(np.minimum(z[:, 0], sf)), np.multiply.outer(sigma_d, self.a)

    def path_parameter(self, t: np.ndarray, z: np.ndarray) -> np.ndarray:
        return np.minimum(np.atleast_2d(z)[:, 0], self.plan.path.sf)
