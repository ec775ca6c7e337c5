"""The time-optimal path parameter s(t) for the nominal model (Section 3), under torque,
velocity and acceleration limits: bang–bang (12)–(20), or bang–coast–bang.

For the decoupled nominal model m̂_i q̈_i = τ_i (eq. 4) on the path q_d(s) = a s + b (eq. 5),
τ_i = m̂_i a_i s̈ (eq. 9) and the admissible s̈ is the intersection over joints of eq. (10).
For a_i > 0 the bounds are τ_i^min/(m̂_i a_i) ≤ s̈ ≤ τ_i^max/(m̂_i a_i); for a_i < 0 the
inequality flips and τ^min, τ^max swap roles; a joint with a_i = 0 does not move and bounds
nothing. Pontryagin gives the bang-bang law (12) with s̈^max, s̈^min of eqs. (13)–(14), and the
switching time solves eqs. (17)–(20) in closed form:

    ṡ_s = sqrt(2 (s_f − s_0) / (1/s̈^max + 1/|s̈^min|)),   t_s = ṡ_s / s̈^max,
    t_f = t_s + ṡ_s / |s̈^min|,   s_s = s_0 + ṡ_s² / (2 s̈^max).

Kinematic limits (:class:`~timescale.plan.limits.Limits`), which the paper does not have:
|q̇_i| ≤ v_i and |q̈_i| ≤ α_i become |ṡ| ≤ ṡ_max = min_i v_i/|a_i| and
|s̈| ≤ s̈_acc = min_i α_i/|a_i| on the line (moving joints only). The acceleration limit caps
eqs. (13)–(14) alongside the torque: s̈^max = min(eq. 13, s̈_acc), s̈^min = max(eq. 14, −s̈_acc).
The velocity limit is a state constraint on the double integrator (11); the minimum-time
rest-to-rest motion under ṡ ≤ ṡ_max and s̈ ∈ [s̈^min, s̈^max] is bang–coast–bang (Pontryagin with
the state constraint; any profile that reaches ṡ_max earlier or leaves it later breaks one of the
bounds): if the bang–bang peak ṡ_s above is at most ṡ_max, the plan is the bang–bang one,
unchanged (bit for bit); otherwise

    accelerate at s̈^max to ṡ_max:   t_s = ṡ_max / s̈^max,       s_s = s_0 + ṡ_max² / (2 s̈^max),
    coast at ṡ_max:                 t_c = (s_f − s_0 − ṡ_max²/(2 s̈^max) − ṡ_max²/(2 |s̈^min|)) / ṡ_max,
    brake at s̈^min to rest:         t_b = t_s + t_c,  t_f = t_b + ṡ_max / |s̈^min|,

with ṡ_s = ṡ_max (the coast length is ≥ 0 exactly when the bang–bang peak exceeds ṡ_max).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from timescale.exceptions import InfeasibleError, SettingsError
from timescale.plan.limits import Limits
from timescale.plan.path import JointPath, LinePath


def acceleration_bounds(
    a: np.ndarray,
    m_hat: np.ndarray,
    torque_min: np.ndarray,
    torque_max: np.ndarray,
    accel_max: np.ndarray | None = None,
) -> tuple[float, float]:
    """(s̈^min, s̈^max) of eqs. (13)–(14), generalised to a_i < 0 and a_i = 0, and capped by
    the joint acceleration limits α_i [rad/s^2] (shape (n,), inf: none) at ∓min_i α_i/|a_i|.

    Returns (−inf, inf) when no joint moves.
    """
    k = m_hat * a  # τ_i = k_i s̈, eq. (9)
    moving = k != 0
    if not np.any(moving):
        return -math.inf, math.inf
    with np.errstate(divide="ignore"):
        hi = np.where(k > 0, torque_max / k, torque_min / k)[moving]
        lo = np.where(k > 0, torque_min / k, torque_max / k)[moving]
    sdd_min, sdd_max = float(np.max(lo)), float(np.min(hi))
    if accel_max is not None:
        cap = _path_bound(np.asarray(accel_max, dtype=float), a)
        if cap < sdd_max:
            sdd_max = cap
        if -cap > sdd_min:
            sdd_min = -cap
    return sdd_min, sdd_max


def _path_bound(limit: np.ndarray, a: np.ndarray) -> float:
    """min over a_i ≠ 0 of limit_i / |a_i| (inf if none)."""
    mag = np.abs(a)
    moving = mag > 0
    if not np.any(moving):
        return math.inf
    return float(np.min(limit[moving] / mag[moving]))


@dataclass(frozen=True, eq=False)
class BangBangPlan:
    """s(t) of eq. (16) with an optional coast: s̈ = s̈^max on [0, t_s], ṡ = ṡ_max on
    (t_s, t_b] (bang–coast–bang only; t_b = t_s otherwise), s̈ = s̈^min on (t_b, t_f], then
    hold s_f.

    Times [s] are measured from t_0 = 0. ``at_time`` returns (s, ṡ, s̈) like ruckig's
    trajectory; ``joints_at_time`` the nominal trajectory q_r(t) = a s(t) + b of eq. (21).
    """

    path: LinePath
    m_hat: np.ndarray  #: nominal inertias m̂ [kg m^2], shape (n,)
    torque_min: np.ndarray  #: [N m], shape (n,)
    torque_max: np.ndarray  #: [N m], shape (n,)
    sdd_max: float  #: eq. (13), capped by the acceleration limits [1/s^2]
    sdd_min: float  #: eq. (14), capped by the acceleration limits [1/s^2]
    t_switch: float  #: t_s, the end of the acceleration phase [s]
    duration: float  #: t_f [s]
    s_switch: float  #: s_s = s(t_s)
    sd_switch: float  #: ṡ_s = ṡ(t_s), the peak path velocity [1/s]
    t_coast: float = 0.0  #: length of the coast at ṡ_max [s]; 0: bang–bang
    sd_max: float = math.inf  #: ṡ_max = min_i v_i/|a_i| [1/s]; inf: no velocity limit
    limits: Limits | None = None  #: the limits the plan was made under

    @property
    def t_final(self) -> float:
        """t_f [s], the same as :attr:`duration`."""
        return self.duration

    @property
    def t_brake(self) -> float:
        """t_b = t_s + t_coast [s], the start of the deceleration phase."""
        return self.t_switch + self.t_coast

    @property
    def breakpoints(self) -> tuple[float, ...]:
        """The times [s] where s̈ jumps: t_s, t_b (if there is a coast) and t_f; () at rest."""
        if self.duration <= 0:
            return ()
        return tuple(sorted({self.t_switch, self.t_brake, self.duration}))

    @property
    def s_brake(self) -> float:
        """s(t_b), where the deceleration starts (s_s for a bang–bang plan)."""
        return self.s_switch + self.sd_switch * self.t_coast

    def at_time(self, t: float | np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(s, ṡ, s̈) at time(s) t [s], eq. (16); before 0 the start, after t_f the goal at rest."""
        t_arr = np.asarray(t, dtype=float)
        s0, ts, tf = self.path.s0, self.t_switch, self.duration
        tb = self.t_brake
        if tf <= 0:  # zero-length motion: rest at s0 (s̈^max = inf there, so no arithmetic)
            rest = np.zeros_like(t_arr)
            return np.full_like(t_arr, s0), rest, rest.copy()
        t1 = np.clip(t_arr, 0.0, ts)
        t2 = np.clip(t_arr - tb, 0.0, tf - tb)
        s = s0 + 0.5 * self.sdd_max * t1**2 + self.sd_switch * t2 + 0.5 * self.sdd_min * t2**2
        sd = np.where(t_arr <= ts, self.sdd_max * t1, self.sd_switch + self.sdd_min * t2)
        sdd = np.where(
            (t_arr >= 0) & (t_arr <= ts), self.sdd_max, np.where(t_arr <= tf, self.sdd_min, 0.0)
        )
        if self.t_coast > 0.0:  # the coast (t_s, t_b]: ṡ = ṡ_max, s̈ = 0
            tc = np.clip(t_arr - ts, 0.0, self.t_coast)
            s = s + self.sd_switch * tc
            sdd = np.where((t_arr > ts) & (t_arr <= tb), 0.0, sdd)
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
            tb = self.t_brake
            if t <= tb:  # coast (never for a bang–bang plan: t_b = t_s)
                return self.s_switch + self.sd_switch * (t - ts), self.sd_switch, 0.0
            d = t - tb
            return (
                self.s_brake + self.sd_switch * d + 0.5 * self.sdd_min * d * d,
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
        """The JSON "plan" block: s0, sf, a, b, sdd_max, sdd_min, t_switch, t_final, ..., and
        the velocity cap sd_max (None: no limit), t_coast, t_brake, s_brake and the phases
        [start, end] [s] of accelerate / coast / brake."""
        joint = None
        if self.limits is not None and self.t_coast > 0:
            joint = self.limits.binding_velocity_joint(self.path.a)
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
            "sd_max": _finite_or_none(self.sd_max),
            "t_coast": self.t_coast,
            "t_brake": self.t_brake,
            "s_brake": self.s_brake,
            "profile": "bang-coast-bang" if self.t_coast > 0 else "bang-bang",
            "velocity_limited_by": joint,
            "phases": {
                "accelerate": [0.0, self.t_switch],
                "coast": [self.t_switch, self.t_brake],
                "brake": [self.t_brake, self.duration],
            },
        }


def _finite_or_none(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def plan_bang_bang(
    path: LinePath,
    m_hat: np.ndarray,
    limits: Limits,
    *arrays: Any,
    joint_names: tuple[str, ...] | None = None,
) -> BangBangPlan:
    """The time-optimal s(t) of eqs. (12)–(20) for the nominal model (4) on ``path``, with the
    coast at ṡ_max when a velocity limit binds (module docstring).

    Args:
        path: the straight path, eq. (5).
        m_hat: nominal inertias m̂ [kg m^2 or kg], shape (n,), positive.
        limits: the torque, velocity and acceleration limits; torque limits alone (the paper's
            case) are ``Limits.torque_only(tau_min, tau_max)``.
        joint_names: for error messages (default: the limits' names).

    The form the README showed before, ``plan_bang_bang(path, m_hat, tau_min, tau_max)``
    (τ^min < 0, τ^max > 0 [N m], shape (n,); optionally the joint names after them), still
    gives the same plan, with a :class:`DeprecationWarning` naming ``Limits.torque_only``.

    Raises:
        SettingsError: a non-positive or non-finite m̂; ``limits`` that are neither a
            :class:`~timescale.plan.limits.Limits` nor the two arrays of the old form.
        InfeasibleError: a moving joint whose limits do not straddle zero.
    """
    n = path.n
    if not isinstance(limits, Limits) or arrays:
        limits, joint_names = _torque_arrays(limits, arrays, joint_names)
    if limits.n != n:
        raise SettingsError("limits", limits.n, f"expected limits for {n} joints")
    names = joint_names or limits.joint_names
    m_hat = np.asarray(m_hat, dtype=float).reshape(-1)
    tmin = limits.torque_min.copy()
    tmax = limits.torque_max.copy()
    if m_hat.shape != (n,):
        raise SettingsError("nominal_inertia", list(m_hat), f"expected {n} values")
    for i in range(n):
        if not (math.isfinite(m_hat[i]) and m_hat[i] > 0):
            raise SettingsError(f"nominal_inertia of '{names[i]}'", m_hat[i], "must be positive")
        if path.a[i] != 0 and not (tmin[i] < 0 < tmax[i]):
            raise InfeasibleError(
                names[i], (tmin[i], tmax[i]), "torque limits must straddle 0 to start and stop"
            )
    sdd_min, sdd_max = acceleration_bounds(path.a, m_hat, tmin, tmax, limits.accel_max)
    sd_cap = limits.path_velocity_max(path.a)
    length = path.length
    if length <= 0:  # zero-length motion: the plan is to stay
        return BangBangPlan(
            path, m_hat, tmin, tmax, sdd_max, sdd_min, 0.0, 0.0, path.s0, 0.0, 0.0, sd_cap, limits
        )
    sd_s = math.sqrt(2.0 * length / (1.0 / sdd_max + 1.0 / -sdd_min))  # eqs. (17)–(20)
    if sd_s <= sd_cap:  # bang–bang: the paper's plan
        t_s = sd_s / sdd_max  # eq. (18)
        t_f = t_s + sd_s / -sdd_min  # eq. (19)
        s_s = path.s0 + 0.5 * sdd_max * t_s**2  # eq. (20)
        return BangBangPlan(
            path, m_hat, tmin, tmax, sdd_max, sdd_min, t_s, t_f, s_s, sd_s, 0.0, sd_cap, limits
        )
    # bang–coast–bang: accelerate to ṡ_max, coast, brake (module docstring)
    sd_s = sd_cap
    t_s = sd_s / sdd_max
    s_s = path.s0 + 0.5 * sdd_max * t_s**2
    t_dec = sd_s / -sdd_min
    s_dec = 0.5 * sd_s * t_dec  # the braking distance ṡ_max² / (2 |s̈^min|)
    t_c = max(0.0, (path.sf - s_s - s_dec) / sd_s)
    t_f = t_s + t_c + t_dec
    return BangBangPlan(
        path, m_hat, tmin, tmax, sdd_max, sdd_min, t_s, t_f, s_s, sd_s, t_c, sd_cap, limits
    )


def _torque_arrays(
    torque_min: Any, rest: tuple[Any, ...], joint_names: tuple[str, ...] | None
) -> tuple[Limits, tuple[str, ...] | None]:
    """The old call ``plan_bang_bang(path, m_hat, tau_min, tau_max[, joint_names])`` as
    ``Limits.torque_only(tau_min, tau_max)`` and the names, with a DeprecationWarning; a
    ``limits`` that is not a Limits otherwise, or a Limits with arrays after it, is refused
    with a one-line SettingsError (before anything reads it)."""
    if isinstance(torque_min, Limits):
        raise SettingsError(
            "limits",
            f"a Limits and {len(rest)} more",
            "a Limits holds the torque limits: give it alone",
        )
    if len(rest) not in (1, 2) or (len(rest) == 2 and joint_names is not None):
        shown = torque_min.tolist() if isinstance(torque_min, np.ndarray) else torque_min
        raise SettingsError(
            "limits",
            shown,
            "expected a Limits (torque limits alone: Limits.torque_only(tau_min, tau_max))",
        )
    warnings.warn(
        "plan_bang_bang(path, m_hat, tau_min, tau_max) is deprecated: pass "
        "Limits.torque_only(tau_min, tau_max) as its limits",
        DeprecationWarning,
        stacklevel=3,
    )
    names = tuple(rest[1]) if len(rest) == 2 else joint_names
    return Limits.torque_only(torque_min, rest[0], tuple(names or ())), names


def estimate_nominal_inertia(
    mass_matrix: Callable[[np.ndarray], np.ndarray], path: JointPath, samples: int = 11
) -> np.ndarray:
    """m̂_i = max over ``samples`` points of the path of M_ii(q_d(s)) [kg m^2], shape (n,) (any
    :class:`~timescale.plan.path.JointPath`; the defaults' rule samples the line).

    The rule for arms without a user-given m̂: the largest diagonal inertia each joint sees
    along the straight line, so the nominal plan asks no more acceleration than the heaviest
    pose allows (the paper's m̂ are in the same spirit: rough, diagonal, constant).
    ``mass_matrix`` is a callable q -> M(q), e.g. :meth:`timescale.model.robot.Robot.mass_matrix`.
    """
    ss = np.linspace(path.s0, path.sf, max(2, samples)) if path.length > 0 else [path.s0]
    diag = np.array([np.diag(mass_matrix(path(s))) for s in ss])
    return diag.max(axis=0)
