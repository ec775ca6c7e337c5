"""The controller interface, the gains, and the torque-limit interval shared by all schemes.

A controller is a continuous-time law with an internal state z (c, ċ for time scaling; σ, σ̇
for Dahl–Nielsen; nothing for plain tracking)::

    law(t, q, v, z) -> (τ_cmd, ż)

The simulator integrates z together with the plant in continuous mode (no one-step lag). For a
sampled loop, :meth:`Controller.torque` keeps z inside and advances it between calls.
Every scheme applies the actuator saturation of eq. (2) to what it sends: :meth:`saturate`.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from timescale.exceptions import SettingsError
from timescale.model.nominal import NominalModel
from timescale.plan.base import Plan

#: The paper's gains, eq. (37) and Sections 6.2–6.3.
PAPER_KP = 4000.0
PAPER_KV = 10.0
PAPER_KPC = 2500.0
PAPER_KVC = 100.0
PAPER_ALPHA = 5000.0


@dataclass(frozen=True, eq=False)
class Gains:
    """Feedback gains.

    kp [N m/rad], kv [N m s/rad]: PD gains of eqs. (22), (28), (38), shape (n,).
    kpc [1/s^2], kvc [1/s]: the time-scaling internal feedback, eq. (35).
    alpha [1/rad]: Dahl and Nielsen's velocity-profile gain, eq. (41).
    """

    kp: np.ndarray
    kv: np.ndarray
    kpc: float = PAPER_KPC
    kvc: float = PAPER_KVC
    alpha: float = PAPER_ALPHA

    def __post_init__(self) -> None:
        kp = np.atleast_1d(np.asarray(self.kp, dtype=float))
        kv = np.atleast_1d(np.asarray(self.kv, dtype=float))
        object.__setattr__(self, "kp", kp)
        object.__setattr__(self, "kv", kv)
        for name, arr in (("kp", kp), ("kv", kv)):
            if not np.all(np.isfinite(arr)) or np.any(arr <= 0):
                raise SettingsError(name, arr.tolist(), "gains must be positive and finite")
        for name, val in (("kpc", self.kpc), ("kvc", self.kvc), ("alpha", self.alpha)):
            if not math.isfinite(val) or val <= 0:
                raise SettingsError(name, val, "gain must be positive and finite")

    @classmethod
    def paper(cls, n: int = 2) -> Gains:
        """The paper's gains: k_p = 4000, k_v = 10, k_pc = 2500, k_vc = 100, α = 5000."""
        return cls(np.full(n, PAPER_KP), np.full(n, PAPER_KV))

    @classmethod
    def from_bandwidth(
        cls, m_hat: np.ndarray, omega: float = 40.0, zeta: float = 1.0, **internal: float
    ) -> Gains:
        """k_p = m̂ ω², k_v = 2 ζ m̂ ω: the nominal loop (23) with bandwidth ω [rad/s], damping ζ.

        The default for arms other than the paper's; the internal-feedback gains keep the
        paper's values (a critically damped c loop at 50 rad/s) unless given.
        """
        m = np.asarray(m_hat, dtype=float)
        return cls(m * omega**2, 2.0 * zeta * m * omega, **internal)

    def broadcast(self, n: int) -> Gains:
        """The same gains with kp, kv of shape (n,)."""
        if self.kp.size not in (1, n) or self.kv.size not in (1, n):
            raise SettingsError(
                "kp/kv", [self.kp.tolist(), self.kv.tolist()], f"expected {n} values"
            )
        return Gains(
            np.broadcast_to(self.kp, (n,)).copy(),
            np.broadcast_to(self.kv, (n,)).copy(),
            self.kpc,
            self.kvc,
            self.alpha,
        )

    def summary(self) -> dict[str, Any]:
        """JSON-serialisable gains."""
        return {
            "kp": self.kp.tolist(),
            "kv": self.kv.tolist(),
            "kpc": self.kpc,
            "kvc": self.kvc,
            "alpha": self.alpha,
        }


def affine_interval(
    A: np.ndarray, B: np.ndarray, torque_min: np.ndarray, torque_max: np.ndarray
) -> tuple[float, float]:
    """The interval of x for which τ = A x + B lies inside [τ^min, τ^max] for every joint.

    Generalises the bounds before eqs. (31)–(32) and of eq. (40): for A_i > 0,
    (τ_i^min − B_i)/A_i ≤ x ≤ (τ_i^max − B_i)/A_i; for A_i < 0 the roles of τ^min and τ^max
    swap; a joint with A_i = 0 cannot be helped by x and bounds nothing. Returns (lo, hi),
    possibly with lo > hi (empty) or infinite ends.
    """
    lo = -math.inf
    hi = math.inf
    # on Python floats: the same IEEE arithmetic, without a numpy scalar per element
    try:
        rows = zip(A.tolist(), B.tolist(), torque_min.tolist(), torque_max.tolist(), strict=True)
    except AttributeError:  # sequences rather than arrays
        rows = zip(list(A), list(B), list(torque_min), list(torque_max), strict=True)
    for ai, bi, t_lo, t_hi in rows:  # "if x > lo: lo = x" is max(lo, x), NaN included
        if ai > 0.0:
            x = (t_lo - bi) / ai
            if x > lo:
                lo = x
            x = (t_hi - bi) / ai
            if x < hi:
                hi = x
        elif ai < 0.0:
            x = (t_hi - bi) / ai
            if x > lo:
                lo = x
            x = (t_lo - bi) / ai
            if x < hi:
                hi = x
    return lo, hi


def saturate_in(u: float, lo: float, hi: float, midpoint: bool = False) -> tuple[float, bool]:
    """sat(u; lo, hi) of eq. (34)/(40), and whether the interval was empty.

    The rule for an empty interval (lo > hi: feedback alone already saturates a joint, a case
    the paper leaves open) — no value keeps every torque inside its limits; the actuator
    saturation clips the torque sent in any case:

    - time scaling (default): c̈ = u of eq. (35): the internal feedback does not chase the
      crossed bounds. We first took the midpoint; on random arms (tests/test_properties.py) it
      kept driving c̈ down while the interval stayed empty during braking, and c(t) went
      through zero (the reference ran backwards) on about half of them; u does not.
    - Dahl–Nielsen (``midpoint=True``): σ̈ = (lo + hi)/2, the value that minimises the larger
      violation. Its u of eq. (41) is a stiff velocity-profile tracker (α = 5000): falling back
      to it made the sampled scheme run away (1 kHz paper example: peak error 0.2 rad against
      0.0125 rad with the midpoint).
    """
    if lo > hi:
        return (0.5 * (lo + hi) if midpoint else u), True
    if u < lo:
        return lo, False
    if u > hi:
        return hi, False
    return u, False


class Controller(ABC):
    """Base of the three schemes: a continuous law with internal state, and saturation.

    Subclasses implement :meth:`law`, :meth:`reference` and, if they have internal state,
    :meth:`initial_state`.
    """

    scheme: ClassVar[str] = ""
    #: internal state size
    n_states: ClassVar[int] = 0

    def __init__(
        self,
        plan: Plan,
        gains: Gains,
        model: NominalModel,
        torque_min: np.ndarray,
        torque_max: np.ndarray,
    ) -> None:
        self.plan = plan
        self.path = plan.path
        n = plan.path.n
        self.gains = gains.broadcast(n)
        self.kp = self.gains.kp
        self.kv = self.gains.kv
        self.model = model
        self.torque_min = np.asarray(torque_min, dtype=float).copy()
        self.torque_max = np.asarray(torque_max, dtype=float).copy()
        self.a = plan.path.a
        self.b = plan.path.b
        self.empty_count = 0
        #: set by every :meth:`law` call: the path-acceleration interval was empty
        self.last_empty = False
        #: the torque before saturation at the last :meth:`torque` call [N m]
        self.last_command = np.zeros(n)
        self._t: float | None = None
        self._z = self.initial_state()
        self._q_held: np.ndarray | None = None
        self._v_held: np.ndarray | None = None

    # ---- the continuous law ---------------------------------------------------------------
    def initial_state(self) -> np.ndarray:
        """z(t_0), shape (n_states,)."""
        return np.zeros(self.n_states)

    @abstractmethod
    def law(
        self, t: float, q: np.ndarray, v: np.ndarray, z: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """(τ_cmd before saturation [N m], shape (n,); ż, shape (n_states,)) at time t [s]."""

    @abstractmethod
    def reference(self, t: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The scheme's own reference (q_d, q̇_d), shape (m, n), for times t (m,), states z (m, k)."""

    def path_parameter(self, t: np.ndarray, z: np.ndarray) -> np.ndarray:
        """The path parameter the reference is evaluated at (s, σ or c s), shape (m,)."""
        return np.asarray(self.plan.at_time(t)[0])

    def scale(self, t: np.ndarray, z: np.ndarray) -> np.ndarray | None:
        """c(t) for time scaling; ``None`` for the schemes that have no c."""
        return None

    def saturate(self, tau: np.ndarray) -> np.ndarray:
        """The actuator saturation of eq. (2): clip each τ_i into [τ_i^min, τ_i^max]."""
        return np.minimum(np.maximum(tau, self.torque_min), self.torque_max)

    # ---- the stateful, sampled use ----------------------------------------------------------
    def reset(self) -> None:
        """Forget the internal state and the clock: back to z(t_0)."""
        self._t = None
        self._z = self.initial_state()
        self._q_held = None
        self._v_held = None
        self.empty_count = 0

    @property
    def state(self) -> np.ndarray:
        """The internal state z at the last :meth:`torque` call, shape (n_states,)."""
        return self._z.copy()

    def torque(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """The saturated torque [N m] to apply from time t [s] on, for a sampled loop.

        The internal state is first advanced from the previous call to t with the previous
        measurement held (zero-order hold), then the law is evaluated at (t, q, v).
        """
        if self._t is not None and t > self._t and self.n_states:
            assert self._q_held is not None and self._v_held is not None
            self._z = self.advance(self._t, t, self._q_held, self._v_held, self._z)
        self._t = t
        self._q_held = np.array(q, dtype=float)
        self._v_held = np.array(v, dtype=float)
        tau, _ = self.law(t, self._q_held, self._v_held, self._z)
        self.last_command = tau
        if self.last_empty:
            self.empty_count += 1
        return self.saturate(tau)

    def advance(
        self,
        t0: float,
        t1: float,
        q: np.ndarray,
        v: np.ndarray,
        z: np.ndarray,
        max_step: float = 1e-4,
    ) -> np.ndarray:
        """z(t1) from z(t0) with the measurement (q, v) held: RK4 substeps of ż from :meth:`law`."""
        return rk4_substeps(lambda t, z: self.law(t, q, v, z)[1], t0, t1, z, max_step)


def rk4_substeps(
    rate: Callable[[float, np.ndarray], np.ndarray],
    t0: float,
    t1: float,
    z: np.ndarray,
    max_step: float,
) -> np.ndarray:
    """z(t1) from z(t0) under ż = rate(t, z): equal RK4 substeps [s] of at most ``max_step``."""
    steps = max(1, math.ceil((t1 - t0) / max_step - 1e-9))
    h = (t1 - t0) / steps
    t = t0
    for _ in range(steps):
        k1 = rate(t, z)
        k2 = rate(t + h / 2, z + h / 2 * k1)
        k3 = rate(t + h / 2, z + h / 2 * k2)
        k4 = rate(t + h, z + h * k3)
        z = z + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        t += h
    return z


def describe(controller: Controller) -> dict[str, Any]:
    """The scheme name, gains and nominal model of a controller (for summaries)."""
    return {
        "scheme": controller.scheme,
        "model": controller.model.name,
        "gains": controller.gains.summary(),
    }
