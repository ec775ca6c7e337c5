"""The paper's dynamic time scaling of trajectories, eqs. (25)–(35).

The reference is q_d(σ) with σ = c s (25)–(26); the tracking law (28) is

    τ_i = m̂_i a_i σ̈ + k_vi ė_pi + k_pi e_pi,   σ̈ = c̈ s + γ,   γ = 2 ċ ṡ + c s̈   (27)

so τ_i = A_i c̈ + B_i with A_i = m̂_i a_i s and B_i = m̂_i a_i γ + k_vi ė_pi + k_pi e_pi, and the
torque limits (2) bound c̈ joint by joint (the bounds before eq. 31, generalised to A_i < 0 and
A_i = 0 by :func:`timescale.control.base.affine_interval`); eqs. (31)–(32) intersect them.
The internal feedback (33)–(35): ċ' = c̈ = sat(u; c̈^min, c̈^max), u = −k_vc ċ + k_pc (1 − c),
with c(0) = 1, ċ(0) = 0 (eq. 34 saturates at the accelerations c̈^min, c̈^max; NOTES.md).
An empty c̈ interval takes the rule of :func:`timescale.control.base.saturate_in`.
After t_f the plan holds s = s_f, ṡ = s̈ = 0 while c returns to 1.

With a general nominal model (``timescale.model.nominal``) m̂ ∘ a becomes k(q, q̇) and h(q, q̇) is
added to B: the bounds then reflect the torque really left for acceleration (the derivation
is in :mod:`timescale.model.nominal`).

The optional arrival stage (:mod:`timescale.control.arrival`) is a tuple of parts the controller
calls through one small interface (:class:`~timescale.control.arrival.ArrivalPart`): friction
compensation (a feedforward term of h), damping after t_f and integral action (feedback terms;
the integral part has a state ξ, part of z), and a braking-curve law that replaces u after t_f
(or from t_0 on). Without parts this is the paper's controller.

Velocity and acceleration limits (not in the paper). The reference velocity is
q̇_d = a σ̇ with σ̇ = ċ s + c ṡ, which exceeds the plan's ṡ whenever ċ > 0 (c recovering towards
1 after a slow-down, or running past 1 under the online arrival law). |q̇_d,i| ≤ v_i for every
joint is |σ̇| ≤ σ̇_max = min_i v_i/|a_i| (the plan's ṡ_max), a state constraint; σ̇ is driven by
σ̈ = c̈ s + γ (27), so a bound on σ̈ that keeps the constraint viable is, with s > 0, a bound on
c̈ that joins the interval (31)–(32):

- continuous mode: σ̈ ∈ [−λ(σ̇_max + σ̇), λ(σ̇_max − σ̇)] (:func:`~timescale.control.base.velocity_interval`:
  d/dt(σ̇_max − σ̇) ≥ −λ(σ̇_max − σ̇), so σ̇ never crosses σ̇_max; λ = min(max(1000,
  100/t_f), 0.1/dt) 1/s in the simulator, :func:`~timescale.control.base.velocity_rate_for`), i.e.

      c̈_v^max = (λ (σ̇_max − σ̇) − γ) / s,     c̈_v^min = (−λ (σ̇_max + σ̇) − γ) / s,

  with c̈_v^max raised to 0 behind the plan (c ≤ 1, ċ ≤ 0: there σ̇ ≤ ṡ ≤ σ̇_max whatever
  c̈ ≤ 0 does), so that following a plan that meets its cap at full acceleration stays allowed
  (:func:`~timescale.control.base.scale_velocity_interval`);

- sampled mode (period T, zero-order hold): the exact condition on the next sample,
  |σ̇(t+T)| ≤ σ̇_max with the held c̈ (:func:`~timescale.control.base.next_sample_interval`):
  a saturated period's c̈ is clipped into it; a free period (the linear flow, or the braking
  law) whose flow would end beyond ±σ̇_max becomes a held one at the bound, so that
  σ̇(t+T) = ±σ̇_max.

The acceleration limits |q̈_d,i| ≤ α_i bound σ̈ alike: c̈ ∈ [(−s̈_acc − γ)/s, (s̈_acc − γ)/s]
with s̈_acc = min_i α_i/|a_i| (at the period's start in sampled mode). c̈ is first saturated into
the torque interval (31)–(32) (with its empty-interval rule), then clipped into the acceleration
bound, then into the velocity bound. Where they conflict (the combined interval is empty:
counted as an empty interval, ``empty_interval_fraction``) the velocity bound wins: the torque
limits are enforced anyway by the actuator saturation (2), physically, on whatever is commanded,
while a reference beyond a joint's velocity limit would be followed by the arm; the
acceleration limit, a planning choice like the velocity one, yields to it (the velocity
interval contains σ̈ = 0 while |σ̇| ≤ σ̇_max, so the two only conflict in sampled mode).

The guarantee: max_i |q̇_d,i| / v_i ≤ 1 + 1e-9 at every logged sample, continuous or sampled
(tests/test_properties.py on random arms with binding limits, tests/test_controllers.py).
Sampled, it is exact to rounding (≤ 1 + 2e-15 measured) and holds at the control samples, the
reference the loop uses, not between them. Continuous, the exact flow never crosses the limit;
what remains is the RK4 error of the simulator, kept small by λ dt ≤ 0.1
(:func:`~timescale.control.base.velocity_rate_for`) and by redoing the steps that cross a jump
of the plan's s̈ while the bound acts (:mod:`timescale.sim.simulator`): ≤ 1 + 4e-11 measured
on 100 random arms. With no velocity limit binding (the paper's arm: 10 rad/s against a peak of
4.2) nothing changes, bit for bit.

Sampled use: :meth:`TimeScalingController.advance` integrates (33)–(35) exactly over a period
with the measurement held, in the mode (free, saturated, empty) of the period's start:

- free (c̈^min ≤ u ≤ c̈^max) under eq. (35): the linear ODE c̈ = −k_vc ċ + k_pc (1 − c) is solved
  in closed form, (c − 1, ċ)(t0 + T) = e^{M T} (c − 1, ċ)(t0), M = [[0, 1], [−k_pc, −k_vc]],
  e^{MT} = e^{μT} (C I + S (M − μ I)), μ = −k_vc/2, δ² = k_vc²/4 − k_pc, and C = cosh δT,
  S = sinh(δT)/δ (over-damped), C = cos ωT, S = sin(ωT)/ω with ω² = −δ² (under-damped),
  C = 1, S = T (critically damped, the paper's k_vc = 2 sqrt(k_pc)); a series in δ²T² near 0;
- saturated or empty: c̈ is the constant of the period's start, c += ċ T + c̈ T²/2, ċ += c̈ T;
- under the arrival option's braking law (nonlinear), free or saturated: RK4 substeps of at
  most min(1e-4 s, 0.25/ω_0) of c̈ = sat(u; c̈^min, c̈^max) with the bounds and the braking acceleration of the
  period's start held (holding c̈ for a whole period would overshoot its stiff velocity loop);
- a part's state (the arrival option's integral ξ): x += T ẋ, exact for a held measurement,
  then clamped by the part.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from timescale.control.arrival import hooks
from timescale.control.base import (
    Controller,
    affine_interval,
    clip_into,
    next_sample_interval,
    saturate_in,
    scale_velocity_interval,
)
from timescale.exceptions import SettingsError

if TYPE_CHECKING:
    from collections.abc import Sequence

    from timescale.control.arrival import ArrivalPart
    from timescale.control.base import ArmBound, Gains
    from timescale.model.nominal import NominalModel
    from timescale.plan.base import Plan
    from timescale.plan.limits import Limits

#: |A_i| below this fraction of max_j |A_j| counts as A_i = 0 in the c̈ bounds
_NEGLIGIBLE = 1e-12


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    """Bit-for-bit equal arrays (cheaper than np.array_equal; stricter on -0.0 and NaN, which
    only means the law is evaluated again)."""
    return a.shape == b.shape and a.tobytes() == b.tobytes()


def linear_flow(kpc: float, kvc: float, x: float, y: float, dt: float) -> tuple[float, float]:
    """Exact solution of ẍ = −k_pc x − k_vc ẋ over dt [s] from (x, ẋ) = (x, y).

    Used with x = c − 1, y = ċ: the free mode of eqs. (34)–(35).
    """
    mu = -0.5 * kvc
    delta2 = 0.25 * kvc * kvc - kpc
    z = delta2 * dt * dt
    if abs(z) < 1e-6:  # cosh/cos and sinh/sin series, exact to O(z^3)
        cc = 1.0 + z / 2.0 + z * z / 24.0
        ss = dt * (1.0 + z / 6.0 + z * z / 120.0)
    elif delta2 > 0:
        dl = math.sqrt(delta2)
        cc = math.cosh(dl * dt)
        ss = math.sinh(dl * dt) / dl
    else:
        om = math.sqrt(-delta2)
        cc = math.cos(om * dt)
        ss = math.sin(om * dt) / om
    ex = math.exp(mu * dt)
    x1 = ex * (cc * x + ss * (0.5 * kvc * x + y))
    y1 = ex * (cc * y + ss * (-kpc * x - 0.5 * kvc * y))
    return x1, y1


class TimeScalingController(Controller):
    """Eqs. (28), (31)–(35); internal state z = (c, ċ), then the states of the arrival parts
    (ξ, shape (n,), with integral action)."""

    scheme: ClassVar[str] = "time_scaling"
    #: the compiled form of this law (timescale.control.kernels), not inherited by subclasses
    kernel_scheme: ClassVar[int] = 2
    n_states: ClassVar[int] = 2
    stateful_parts: ClassVar[bool] = True
    #: the part that replaces u of eq. (35), or None (the paper's internal feedback)
    _steer: ArrivalPart | None

    def __init__(
        self,
        plan: Plan,
        gains: Gains,
        model: NominalModel,
        torque_min: np.ndarray | Limits,
        torque_max: np.ndarray | None = None,
        parts: Sequence[ArrivalPart] = (),
        arm_bound: ArmBound | None = None,
    ) -> None:
        parts = tuple(parts)
        steering = [p for p in parts if "steers" in hooks(p)]
        if len(steering) > 1:
            raise SettingsError(
                "arrival", [p.name for p in steering], "at most one part may replace eq. (35)"
            )
        self._steer = steering[0] if steering else None
        # the mode of the last law() call: (t, q, v, z, c̈, kind, (A, c̈^min, c̈^max), ẋ per part)
        self._mode: tuple[
            float,
            np.ndarray,
            np.ndarray,
            np.ndarray,
            float,
            str,
            tuple[float, ...],
            tuple[np.ndarray, ...],
        ]
        self._mode = (math.nan, np.zeros(0), np.zeros(0), np.zeros(0), 0.0, "", (), ())
        super().__init__(
            plan, gains, model, torque_min, torque_max, parts=parts, arm_bound=arm_bound
        )
        self._kinematic = self.sd_max < math.inf or self.sdd_cap < math.inf

    def initial_state(self) -> np.ndarray:
        z = np.zeros(self.n_states)
        z[0] = 1.0
        return z

    def _terms(
        self, t: float, q: np.ndarray, v: np.ndarray, z: np.ndarray
    ) -> tuple[
        np.ndarray,
        np.ndarray,
        tuple[float, float, float],
        float,
        float,
        np.ndarray,
        tuple[np.ndarray, ...] | None,
    ]:
        """(k s, B, (s, ṡ, s̈), c̈^min, c̈^max, e_p, the arm bound's box): τ = (k s) c̈ + B, the
        bounds (31)–(32), within the box of :class:`~timescale.control.base.ArmBound` if any."""
        c, cd = float(z[0]), float(z[1])
        s, sd, sdd = self.plan.sample(t)
        sigma = c * s  # eq. (25)
        sigma_d = cd * s + c * sd
        gamma = 2.0 * cd * sd + c * sdd  # eq. (27)
        e = self.a * sigma + self.b - q  # eq. (29)
        ed = self.a * sigma_d - v  # eq. (30)
        k, h = self.model.coefficients(q, v)
        fb = self.part_feedback(t, e, ed, z, self.kv * ed + self.kp * e)
        h = self.part_feedforward(t, q, v, e, h)
        B = k * gamma + h + fb
        A = k * s
        # a joint whose A_i is a rounding error next to the others' (a_i ~ 1e-250) cannot be
        # moved by c̈ either: it bounds nothing, like A_i = 0 (else its ±1e250 bound empties
        # the interval)
        big = float(np.max(np.abs(A))) if A.size else 0.0
        if big > 0.0:
            A = np.where(np.abs(A) > _NEGLIGIBLE * big, A, 0.0)
        box = self.arm_limits(h, q, v)
        if box is None:
            lo, hi = affine_interval(A, B, self.torque_min, self.torque_max)  # eqs. (31)–(32)
        else:  # within the arm's viability bound
            lo, hi = affine_interval(A, B, box[2], box[3])
        return A, B, (s, sd, sdd), lo, hi, e, box

    def cdd_interval(
        self, t: float, q: np.ndarray, v: np.ndarray, z: np.ndarray
    ) -> tuple[float, float]:
        """(c̈^min, c̈^max) of eqs. (31)–(32) [1/s^2] at time t [s], state (q, q̇), z = (c, ċ, …).

        Possibly lo > hi (empty) or infinite ends (no joint moves).
        """
        _, _, _, lo, hi, _, _ = self._terms(t, q, v, z)
        return lo, hi

    def law(
        self, t: float, q: np.ndarray, v: np.ndarray, z: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        c, cd = float(z[0]), float(z[1])
        A, B, (s, sd, sdd), lo, hi, e, box = self._terms(t, q, v, z)
        brake = 0.0
        steer = self._steer
        if steer is not None and steer.steers(t):
            gamma = 2.0 * cd * sd + c * sdd
            brake = steer.braking(c * s, s, gamma, lo, hi)
            u = steer.u(c, cd, s, sd, sdd, brake)
            kind = "braking"
        else:
            u = -self.gains.kvc * cd + self.gains.kpc * (1.0 - c)  # eq. (35)
            kind = "linear"
        cdd, self.last_empty = saturate_in(u, lo, hi)  # eq. (34)
        if kind == "linear" and cdd != u:
            kind = "held"
        if self._kinematic:
            torque_cdd = cdd
            cdd, kind = self._kinematic_bounds(t, c, cd, s, sd, sdd, cdd, kind, (brake, lo, hi))
            # the kinematic bounds took c̈ out of the torque interval: the combined interval,
            # (31)–(32) ∩ acceleration ∩ velocity, was empty
            if cdd != torque_cdd and not lo <= cdd <= hi:
                self.last_empty = True
        tau = self.clip_command(A * cdd + B, box)  # eq. (28), within the arm's bound
        zd = np.empty(self.n_states)
        zd[0] = cd  # eq. (33)
        zd[1] = cdd
        rates = []
        for part, sl in self._stateful:
            xd = part.rate(t, q, v, e, tau, z[sl])
            zd[sl] = xd
            rates.append(xd)
        self._mode = (t, q.copy(), v.copy(), z.copy(), cdd, kind, (brake, lo, hi), tuple(rates))
        return tau, zd

    def _kinematic_bounds(
        self,
        t: float,
        c: float,
        cd: float,
        s: float,
        sd: float,
        sdd: float,
        cdd: float,
        kind: str,
        held: tuple[float, float, float],
    ) -> tuple[float, str]:
        """c̈ and its mode after the acceleration and velocity bounds on the reference (the
        module docstring, "Velocity and acceleration limits"): clipped into the σ̈ cap, then
        into the velocity bound, which wins over both the torque interval and the σ̈ cap."""
        gamma = 2.0 * cd * sd + c * sdd  # eq. (27)
        x = cdd
        cap = self.sdd_cap
        if cap < math.inf:  # |a_i σ̈| ≤ α_i: σ̈ = c̈ s + γ ∈ [−cap, cap]
            x = clip_into(x, (-cap - gamma) / s, (cap - gamma) / s)
        if self.sd_max < math.inf:
            if self.period is None:  # continuous: the viability bound, λ (σ̇_max ∓ σ̇)
                before = x
                x = clip_into(
                    x,
                    *scale_velocity_interval(c, cd, s, sd, gamma, self.sd_max, self.velocity_rate),
                )
                if x != before:
                    self.velocity_clips += 1
            else:  # sampled: σ̇ at the next sample, under the mode the period will run in
                period = self.period
                s1, sd1, _ = self.plan.sample(t + period)
                n_lo, n_hi = next_sample_interval(c, cd, s1, sd1, period, self.sd_max)
                if x != cdd or kind == "held":
                    x = clip_into(x, n_lo, n_hi)
                else:  # free or braking: where would its flow put σ̇ at t + T?
                    if kind == "linear":
                        x1, cd1 = linear_flow(self.gains.kpc, self.gains.kvc, c - 1.0, cd, period)
                        c1 = 1.0 + x1
                    else:
                        c1, cd1 = self._braking_flow(t, c, cd, held, period)
                    sigma_d1 = cd1 * s1 + c1 * sd1
                    if sigma_d1 > self.sd_max:
                        x = n_hi
                    elif sigma_d1 < -self.sd_max:
                        x = n_lo
        if x != cdd:
            return x, "held"
        return cdd, kind

    def advance(
        self,
        t0: float,
        t1: float,
        q: np.ndarray,
        v: np.ndarray,
        z: np.ndarray,
        max_step: float = 1e-4,
    ) -> np.ndarray:
        """z(t1) from z(t0) with (q, v) held: the exact zero-order-hold update (module docstring).

        The mode (free under eq. (35) or the terminal law, saturated, empty) is the one of
        t0 and is kept for the whole interval.
        """
        dt = t1 - t0
        z = np.asarray(z, dtype=float)
        if not dt > 0:
            return z.copy()
        mode = self._mode
        if not (mode[0] == t0 and _same(mode[3], z) and _same(mode[1], q) and _same(mode[2], v)):
            self.law(t0, q, v, z)
            mode = self._mode
        _, _, _, _, cdd, kind, held, rates = mode
        c, cd = float(z[0]), float(z[1])
        if kind == "linear":
            x1, cd1 = linear_flow(self.gains.kpc, self.gains.kvc, c - 1.0, cd, dt)
            c1 = 1.0 + x1
        elif kind == "braking":
            c1, cd1 = self._braking_flow(t0, c, cd, held, dt)
        else:  # saturated or empty: c̈ held
            c1 = c + cd * dt + 0.5 * cdd * dt * dt
            cd1 = cd + cdd * dt
        out = z.copy()
        out[0], out[1] = c1, cd1
        for (part, sl), xd in zip(self._stateful, rates, strict=True):
            out[sl] = part.clamp(z[sl] + dt * xd)
        return out

    def _braking_flow(
        self, t: float, c: float, cd: float, held: tuple[float, ...], dt: float
    ) -> tuple[float, float]:
        """RK4 substeps of c̈ = sat(u(c, ċ, s(t)); c̈^min, c̈^max) of the braking law, with the
        braking A and the bounds of the period's start held."""
        assert self._steer is not None
        law = self._steer.u
        sample = self.plan.sample
        brake, lo, hi = held

        def f(t: float, c: float, cd: float) -> float:
            s, sd, sdd = sample(t)
            u = law(c, cd, s, sd, sdd, brake)
            return u if lo > hi else min(max(u, lo), hi)  # empty: u (saturate_in's rule)

        steps = max(1, math.ceil(dt / self._steer.substep - 1e-9))
        h = dt / steps
        for _ in range(steps):
            k1c, k1v = cd, f(t, c, cd)
            k2c = cd + 0.5 * h * k1v
            k2v = f(t + 0.5 * h, c + 0.5 * h * k1c, k2c)
            k3c = cd + 0.5 * h * k2v
            k3v = f(t + 0.5 * h, c + 0.5 * h * k2c, k3c)
            k4c = cd + h * k3v
            k4v = f(t + h, c + h * k3c, k4c)
            c += h / 6.0 * (k1c + 2 * k2c + 2 * k3c + k4c)
            cd += h / 6.0 * (k1v + 2 * k2v + 2 * k3v + k4v)
            t += h
        return c, cd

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
