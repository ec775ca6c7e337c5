"""The time-optimal bang-bang path parameter s(t) for the nominal model (Section 3).

For the decoupled nominal model m̂_i q̈_i = τ_i (eq. 4) on the path q_d(s) = a s + b (eq. 5),
τ_i = m̂_i a_i s̈ (eq. 9) and the admissible s̈ is the intersection over joints of eq. (10).
For a_i > 0 the bounds are τ_i^min/(m̂_i a_i) ≤ s̈ ≤ τ_i^max/(m̂_i a_i); for a_i < 0 the
inequality flips and τ^min, τ^max swap roles; a joint with a_i = 0 does not move and bounds
nothing. Pontryagin gives the bang-bang law (12) with s̈^max, s̈^min of eqs. (13)–(14), and the
switching time solves eqs. (17)–(20) in closed form:

    ṡ_s = sqrt(2 (s_f − s_0) / (1/s̈^max + 1/|s̈^min|)),   t_s = ṡ_s / s̈^max,
    t_f = t_s + ṡ_s / |s̈^min|,   s_s = s_0 + ṡ_s² / (2 s̈^max).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from timescale.exceptions import InfeasibleError, SettingsError
from timescale.plan.path import LinePath


def acceleration_bounds(
    a: np.ndarray, m_hat: np.ndarray, torque_min: np.ndarray, torque_max: np.ndarray
) -> tuple[float, float]:
    """(s̈^min, s̈^max) of eqs. (13)–(14), generalised to a_i < 0 and a_i = 0.

    Returns (−inf, inf) when no joint moves.
    """
    k = m_hat * a  # τ_i = k_i s̈, eq. (9)
    moving = k != 0
    if not np.any(moving):
        return -math.inf, math.inf
    with np.errstate(divide="ignore"):
        hi = np.where(k > 0, torque_max / k, torque_min / k)[moving]
        lo = np.where(k > 0, torque_min / k, torque_max / k)[moving]
    return float(np.max(lo)), float(np.min(hi))


@dataclass(frozen=True, eq=False)
class BangBangPlan:
    """s(t) of eq. (16): s̈ = s̈^max on [0, t_s], s̈ = s̈^min on (t_s, t_f], then hold s_f.

    Times [s] are measured from t_0 = 0. ``at_time`` returns (s, ṡ, s̈) like ruckig's
    trajectory; ``joints_at_time`` the nominal trajectory q_r(t) = a s(t) + b of eq. (21).
    """

    path: LinePath
    m_hat: np.ndarray  #: nominal inertias m̂ [kg m^2], shape (n,)
    torque_min: np.ndarray  #: [N m], shape (n,)
    torque_max: np.ndarray  #: [N m], shape (n,)
    sdd_max: float  #: eq. (13) [1/s^2]
    sdd_min: float  #: eq. (14) [1/s^2]
    t_switch: float  #: t_s [s]
    duration: float  #: t_f [s]
    s_switch: float  #: s_s = s(t_s)
    sd_switch: float  #: ṡ_s = ṡ(t_s) [1/s]

    @property
    def t_final(self) -> float:
        """t_f [s], the same as :attr:`duration`."""
        return self.duration

    def at_time(self, t: float | np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(s, ṡ, s̈) at time(s) t [s], eq. (16); before 0 the start, after t_f the goal at rest."""
        t_arr = np.asarray(t, dtype=float)
        s0, ts, tf = self.path.s0, self.t_switch, self.duration
        if tf <= 0:  # zero-length motion: rest at s0 (s̈^max = inf there, so no arithmetic)
            rest = np.zeros_like(t_arr)
            return np.full_like(t_arr, s0), rest, rest.copy()
        t1 = np.clip(t_arr, 0.0, ts)
        t2 = np.clip(t_arr - ts, 0.0, tf - ts)
        s = s0 + 0.5 * self.sdd_max * t1**2 + self.sd_switch * t2 + 0.5 * self.sdd_min * t2**2
        sd = np.where(t_arr <= ts, self.sdd_max * t1, self.sd_switch + self.sdd_min * t2)
        sdd = np.where(
            (t_arr >= 0) & (t_arr <= ts), self.sdd_max, np.where(t_arr <= tf, self.sdd_min, 0.0)
        )
        inside = (t_arr >= 0) & (t_arr <= tf)
        sd = np.where(inside, sd, 0.0)
        sdd = np.where(inside, sdd, 0.0)
        if t_arr.ndim == 0:
            return np.asarray(float(s)), np.asarray(float(sd)), np.asarray(float(sdd))
        return s, sd, sdd

    def sample(self, t: float) -> tuple[float, float, float]:
        """(s, ṡ, s̈) at one time t [s] as floats: the allocation-free path for control loops."""
        ts, tf = self.t_switch, self.duration
        if t <= 0.0 or tf <= 0.0:
            return self.path.s0, 0.0, (self.sdd_max if t == 0.0 and tf > 0.0 else 0.0)
        if t <= ts:
            return self.path.s0 + 0.5 * self.sdd_max * t * t, self.sdd_max * t, self.sdd_max
        if t <= tf:
            d = t - ts
            return (
                self.s_switch + self.sd_switch * d + 0.5 * self.sdd_min * d * d,
                self.sd_switch + self.sdd_min * d,
                self.sdd_min,
            )
        return self.path.sf, 0.0, 0.0

    def joints_at_time(self, t: float | np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q_r, q̇_r, q̈_r) of eq. (21); shape (n,) for scalar t, else (len(t), n)."""
        s, sd, sdd = self.at_time(t)
        a = self.path.a
        return self.path(s), np.multiply.outer(sd, a), np.multiply.outer(sdd, a)

    def nominal_torque(self, t: float | np.ndarray) -> np.ndarray:
        """τ_i = m̂_i a_i s̈(t) of eq. (15), the nominal model's time-optimal torques [N m]."""
        _, _, sdd = self.at_time(t)
        return np.multiply.outer(sdd, self.m_hat * self.path.a)

    def summary(self) -> dict[str, object]:
        """The JSON "plan" block: s0, sf, a, b, sdd_max, sdd_min, t_switch, t_final, ..."""
        return {
            "s0": self.path.s0,
            "sf": self.path.sf,
            "a": self.path.a.tolist(),
            "b": self.path.b.tolist(),
            "sdd_max": _finite_or_none(self.sdd_max),
            "sdd_min": _finite_or_none(self.sdd_min),
            "t_switch": self.t_switch,
            "t_final": self.duration,
            "s_switch": self.s_switch,
            "sd_switch": self.sd_switch,
        }


def _finite_or_none(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def plan_bang_bang(
    path: LinePath,
    m_hat: np.ndarray,
    torque_min: np.ndarray,
    torque_max: np.ndarray,
    joint_names: tuple[str, ...] | None = None,
) -> BangBangPlan:
    """The time-optimal s(t) of eqs. (12)–(20) for the nominal model (4) on ``path``.

    Args:
        path: the straight path, eq. (5).
        m_hat: nominal inertias m̂ [kg m^2 or kg], shape (n,), positive.
        torque_min, torque_max: τ^min < 0 < τ^max [N m], shape (n,).
        joint_names: for error messages.

    Raises:
        SettingsError: a non-positive or non-finite m̂.
        InfeasibleError: a moving joint whose limits do not straddle zero.
    """
    n = path.n
    names = joint_names or tuple(f"joint {i}" for i in range(n))
    m_hat = np.asarray(m_hat, dtype=float).reshape(-1)
    tmin = np.asarray(torque_min, dtype=float).reshape(-1)
    tmax = np.asarray(torque_max, dtype=float).reshape(-1)
    if m_hat.shape != (n,):
        raise SettingsError("nominal_inertia", list(m_hat), f"expected {n} values")
    for i in range(n):
        if not (math.isfinite(m_hat[i]) and m_hat[i] > 0):
            raise SettingsError(f"nominal_inertia of '{names[i]}'", m_hat[i], "must be positive")
        if path.a[i] != 0 and not (tmin[i] < 0 < tmax[i]):
            raise InfeasibleError(
                names[i], (tmin[i], tmax[i]), "torque limits must straddle 0 to start and stop"
            )
    sdd_min, sdd_max = acceleration_bounds(path.a, m_hat, tmin, tmax)
    length = path.length
    if length <= 0:  # zero-length motion: the plan is to stay
        return BangBangPlan(path, m_hat, tmin, tmax, sdd_max, sdd_min, 0.0, 0.0, path.s0, 0.0)
    sd_s = math.sqrt(2.0 * length / (1.0 / sdd_max + 1.0 / -sdd_min))  # eqs. (17)–(20)
    t_s = sd_s / sdd_max  # eq. (18)
    t_f = t_s + sd_s / -sdd_min  # eq. (19)
    s_s = path.s0 + 0.5 * sdd_max * t_s**2  # eq. (20)
    return BangBangPlan(path, m_hat, tmin, tmax, sdd_max, sdd_min, t_s, t_f, s_s, sd_s)


def estimate_nominal_inertia(
    mass_matrix: Callable[[np.ndarray], np.ndarray], path: LinePath, samples: int = 11
) -> np.ndarray:
    """m̂_i = max over ``samples`` points of the path of M_ii(q_d(s)) [kg m^2], shape (n,).

    The rule for arms without a user-given m̂: the largest diagonal inertia each joint sees
    along the straight line, so the nominal plan asks no more acceleration than the heaviest
    pose allows (the paper's m̂ are in the same spirit: rough, diagonal, constant).
    ``mass_matrix`` is a callable q -> M(q), e.g. :meth:`timescale.model.robot.Robot.mass_matrix`.
    """
    ss = np.linspace(path.s0, path.sf, max(2, samples)) if path.length > 0 else [path.s0]
    diag = np.array([np.diag(mass_matrix(path(s))) for s in ss])
    return diag.max(axis=0)
