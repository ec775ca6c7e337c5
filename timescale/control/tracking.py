"""Plain trajectory tracking, eq. (22): τ_i = m̂_i q̈_ri + k_vi ė_pi + k_pi e_pi, saturated."""

from __future__ import annotations

from typing import ClassVar

import numpy as np

import timescale.control.kernels as K
from timescale.control.base import Controller


class TrackingController(Controller):
    """Eq. (22) on the nominal trajectory q_r(t) = a s(t) + b of eq. (21).

    With a general nominal model the feedforward is k s̈ + h (``timescale.model.nominal``); for the
    paper's ``diagonal`` model that is m̂ ∘ a s̈ = m̂ q̈_r exactly. The arrival stage's
    stateless parts (``parts``: friction compensation, damping after t_f) add their terms, and
    the command is clipped into the arm bound's box (:class:`~timescale.control.base.ArmBound`)
    if there is one.
    """

    scheme: ClassVar[str] = "tracking"
    #: the law: :func:`timescale.control.kernels.tracking_law`
    kernel_scheme: ClassVar[int | None] = K.TRACKING
    n_states: ClassVar[int] = 0

    def reference(self, t: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        s, sd, _ = self.plan.at_time(t)
        return self.path(s), self.path_velocity(s, sd)
