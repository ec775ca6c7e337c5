"""Plain trajectory tracking, eq. (22): τ_i = m̂_i q̈_ri + k_vi ė_pi + k_pi e_pi, saturated."""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from timescale.control.base import Controller


class TrackingController(Controller):
    """Eq. (22) on the nominal trajectory q_r(t) = a s(t) + b of eq. (21).

    With a general nominal model the feedforward is k s̈ + h (``timescale.model.nominal``); for the
    paper's ``diagonal`` model that is m̂ ∘ a s̈ = m̂ q̈_r exactly. The arrival stage's
    stateless parts (``parts``: friction compensation, damping after t_f) add their terms.
    """

    scheme: ClassVar[str] = "tracking"
    #: the compiled form of this law (timescale.control.kernels), not inherited by subclasses
    kernel_scheme: ClassVar[int] = 0
    n_states: ClassVar[int] = 0

    def law(
        self, t: float, q: np.ndarray, v: np.ndarray, z: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        s, sd, sdd = self.plan.sample(t)
        e = self.a * s + self.b - q  # e_p = q_r − q
        ed = self.a * sd - v  # ė_p = q̇_r − q̇
        k, h = self.model.coefficients(q, v)
        self.last_empty = False
        tau = k * sdd + h + self.kv * ed + self.kp * e
        # the arrival parts' terms (friction compensation, damping after t_f), if any
        tau = self.part_feedforward(t, q, v, e, self.part_feedback(t, e, ed, z, tau))
        if self.arm_bound is not None:  # the arm's viability bound (base.ArmBound)
            tau = self.clip_command(
                tau, self.arm_limits(self.part_feedforward(t, q, v, e, h), q, v)
            )
        return tau, z

    def reference(self, t: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        s, sd, _ = self.plan.at_time(t)
        return self.path(s), np.multiply.outer(sd, self.a)
