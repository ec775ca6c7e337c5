"""The paper's dynamic time scaling of trajectories, eqs. (25)–(35).

The reference is q_d(σ) with σ = c s (25)–(26); the tracking law (28) is

    τ_i = m̂_i a_i σ̈ + k_vi ė_pi + k_pi e_pi,   σ̈ = c̈ s + γ,   γ = 2 ċ ṡ + c s̈   (27)

so τ_i = A_i c̈ + B_i with A_i = m̂_i a_i s and B_i = m̂_i a_i γ + k_vi ė_pi + k_pi e_pi, and the
torque limits (2) bound c̈ joint by joint (the bounds before eq. 31, generalised to A_i < 0 and
A_i = 0 by :func:`timescale.control.kernels.interval`); eqs. (31)–(32) intersect them.
The internal feedback (33)–(35): ċ' = c̈ = sat(u; c̈^min, c̈^max), u = −k_vc ċ + k_pc (1 − c),
with c(0) = 1, ċ(0) = 0 (eq. 34 saturates at the accelerations c̈^min, c̈^max; NOTES.md).
An empty c̈ interval takes the rule of :func:`timescale.control.kernels.saturate_in`.
After t_f the plan holds s = s_f, ṡ = s̈ = 0 while c returns to 1.

With a general nominal model (``timescale.model.nominal``) m̂ ∘ a becomes k(q, q̇) and h(q, q̇) is
added to B: the bounds then reflect the torque really left for acceleration (the derivation
is in :mod:`timescale.model.nominal`).

With the coupled arm bound along a path (``--model full``: M̂(q) by CRBA, the projection of
:func:`timescale.control.kernels.arm_project`) the interval (31)–(32) is also narrowed towards
the bound's acceleration box, which is linear in c̈ (q̈ = M̂⁻¹ (A c̈ + B − ĥ)):
:func:`timescale.control.kernels.arm_path_interval`, the rule Dahl–Nielsen's σ̈ takes. Where the
box's interval meets the torque interval, c̈ is saturated into their intersection, so that the
reference slows along the path where a joint meets its velocity box instead of the projection
moving that joint alone (a joint held at v_max while the others follow the curve took xarm7's
via pair, best options, 0.028 rad off the path); where they miss, into the torque interval's
end nearest to the box. The rule is continuous in the state (an intersection that switched off
where the two missed was a jump inside a RK4 step). A c̈ the box's end sets counts as a velocity
clip, as the box's rows are the arm's velocity viability bound: the simulator then splits a step
across the plan's s̈ jumps while it acts, as for the reference's own velocity bound (below). Held
just inside its cap by the box, where the barrier itself never clipped, a small via run's
reference went 1 + 9.9e-8 past v_max from one such unsplit step; now 1 + 4.4e-16. On the line
nothing changes.
The narrowing acts only where the scheme's own nominal model is coupled (``full``; kernels
slot ``S_BOX``, set by :class:`~timescale.control.kernels.FastLaw`, which says why); a
decoupled model's command is guarded by the projection.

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

- continuous mode: σ̈ ∈ [−λ(σ̇_max + σ̇), λ(σ̇_max − σ̇)] (:func:`~timescale.control.kernels.velocity_interval`:
  d/dt(σ̇_max − σ̇) ≥ −λ(σ̇_max − σ̇), so σ̇ never crosses σ̇_max; λ = min(max(1000,
  100/t_f), 0.1/dt) 1/s in the simulator, :func:`~timescale.control.base.velocity_rate_for`), i.e.

      c̈_v^max = (λ (σ̇_max − σ̇) − γ) / s,     c̈_v^min = (−λ (σ̇_max + σ̇) − γ) / s,

  with c̈_v^max raised to 0 behind the plan (c ≤ 1, ċ ≤ 0: there σ̇ ≤ ṡ ≤ σ̇_max whatever
  c̈ ≤ 0 does), so that following a plan that meets its cap at full acceleration stays allowed
  (:func:`~timescale.control.kernels.scale_velocity_interval`);

- sampled mode (period T, zero-order hold): the exact condition on the next sample,
  |σ̇(t+T)| ≤ σ̇_max with the held c̈ (:func:`~timescale.control.kernels.next_sample_interval`):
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

from typing import TYPE_CHECKING, ClassVar

import numpy as np

import timescale.control.kernels as K
from timescale.control.base import Controller, check_limits_argument
from timescale.exceptions import SettingsError

if TYPE_CHECKING:
    from collections.abc import Sequence

    from timescale.control.arrival import ArrivalPart
    from timescale.control.base import ArmBound, Gains
    from timescale.model.nominal import NominalModel
    from timescale.plan.base import Plan
    from timescale.plan.limits import Limits


class TimeScalingController(Controller):
    """Eqs. (28), (31)–(35); internal state z = (c, ċ), then the states of the arrival parts
    (ξ, shape (n,), with integral action)."""

    scheme: ClassVar[str] = "time_scaling"
    #: the law: :func:`timescale.control.kernels.ts_law`
    kernel_scheme: ClassVar[int | None] = K.TIME_SCALING
    n_states: ClassVar[int] = 2
    stateful_parts: ClassVar[bool] = True

    def __init__(
        self,
        plan: Plan,
        gains: Gains,
        model: NominalModel,
        limits: Limits,
        parts: Sequence[ArrivalPart] = (),
        arm_bound: ArmBound | None = None,
    ) -> None:
        check_limits_argument(limits)  # before the parts are read
        parts = tuple(parts)
        steering = [p for p in parts if p.steers]
        if len(steering) > 1:
            raise SettingsError(
                "arrival", [p.name for p in steering], "at most one part may replace eq. (35)"
            )
        super().__init__(plan, gains, model, limits, parts=parts, arm_bound=arm_bound)

    def initial_state(self) -> np.ndarray:
        z = np.zeros(self.n_states)
        z[0] = 1.0
        return z

    def cdd_interval(
        self, t: float, q: np.ndarray, v: np.ndarray, z: np.ndarray
    ) -> tuple[float, float]:
        """(c̈^min, c̈^max) of eqs. (31)–(32) [1/s^2] at time t [s], state (q, q̇), z = (c, ċ, …)
        (within the arm bound's box if any).

        Possibly lo > hi (empty) or infinite ends (no joint moves).
        """
        self.law(t, q, v, z)
        PS = self._kernel.PS
        return float(PS[K.S_HLO]), float(PS[K.S_HHI])

    def reference(self, t: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        z = np.atleast_2d(z)
        s, sd, _ = self.plan.at_time(t)
        sigma = z[:, 0] * s
        sigma_d = z[:, 1] * s + z[:, 0] * sd
        return self.path(sigma), self.path_velocity(sigma, sigma_d)

    def path_parameter(self, t: np.ndarray, z: np.ndarray) -> np.ndarray:
        return np.atleast_2d(z)[:, 0] * np.asarray(self.plan.at_time(t)[0])

    def scale(self, t: np.ndarray, z: np.ndarray) -> np.ndarray | None:
        return np.atleast_2d(z)[:, 0].copy()
