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
- An empty σ̈ interval takes the midpoint (lo + hi)/2, see :func:`timescale.control.kernels.saturate_in`.

Along a path an empty interval is often a state the rule cannot mend (issue 21, talos' via
pair of the via matrix, seed 0, best options: empty for 0.28 s after an arc, the arm 0.091 rad
off the path). Joint i's torque row is τ_i = K_i σ̈ + B_i with K_i = (M̂ q_d′)_i and
B_i = K_c,i σ̇² + ĥ_i + feedback. At a turning point of a joint, q_d,i′(σ) → 0, K_i → 0 (there
joint 0, the one that sets the bound before it too), σ̈ stops acting on τ_i and
τ^min_i ≤ B_i ≤ τ^max_i becomes a bound on σ̇ alone, the model's maximum-velocity curve at σ.
Just before it, with K_i < 0 and τ_i at τ^max_i, the row's σ̈ ≥ (τ^max_i − B_i)/K_i is the
most braking the joint allows, and it rises to +∞ as K_i → 0: a reference that arrives above
that curve is forced to *accelerate* into the turn to keep the joint inside its limit. Once the
interval is empty no σ̈ keeps joint i on the path: it saturates and overshoots its extremum
q_d,i(σ) by what its torque cannot brake, whichever end or midpoint a rule takes, and as
q_d,i is extremal there no other path point is nearer. The remedy is upstream: a profile
whose braking the controller's torque rows allow, v_2(σ) ∈ [σ̈^min, σ̈^max] at the reference
on the path (σ̇ = v_1(σ); tests/test_path_control.py). The nominal plan (planned with the
diagonal m̂) asked more braking than the full model's row of joint 0 gives (σ̈ ≥ −7 1/s²
against v_2 ≈ −10.5 from s = 5.0 on), so σ̇ was 1.7 × v_1 at the arc and 2.4 × inside it.
Under ``plan="optimum"`` the profile is now the exact-model optimum's (its torque 2 % inside
the limits, :func:`timescale.experiment.preparation.goal_controllers`): on that pair 2.4e-5 rad off the
path, in the band at 2.514 s (was 2.624 s; the optimum 2.486 s). The midpoint rule stays (the
paper's line, ``timescale paper``'s series.csv, is unchanged).

With the coupled arm bound along a path (``--model full``: M̂(q) by CRBA, the projection of
:func:`timescale.control.kernels.arm_project`), σ̈'s interval is also taken within the bound's
acceleration box (:func:`timescale.control.kernels.arm_path_interval`: the box is linear in σ̈),
so the reference slows along the path where a joint meets its velocity box instead of the
projection moving that joint alone: xarm7's via pairs (best) 0.0093 → 3.9e-4 rad off the path
on seed 0 and 0.019 → 3.9e-4 on seed 3, for 1.002 → 1.047 and 1.008 → 1.118 × the optimum
(README). Where the box's interval and the torque interval do not
meet, σ̈ is held at the torque interval's end nearest to the box (the torque limits win;
within them, the box is preferred) and the projection guards the rest. Before, the torque
interval was left unchanged there: a jump of σ̈'s interval inside a RK4 step. The rule is
continuous, and it is the one copy time scaling's c̈ takes too (derivation:
:func:`~timescale.control.kernels.arm_path_interval`).
The narrowing acts only where the scheme's own nominal model is coupled (``full``; kernels
slot ``S_BOX``, set by :class:`~timescale.control.kernels.FastLaw`, which says why); a
decoupled model's command is guarded by the projection.

The arrival stage's stateless parts (``parts``: friction compensation in h, hence in the σ̈
bounds (40); damping after t_f in the feedback) add their terms; eq. (41) is left as it is.

Kinematic limits (not in the paper): the velocity profile gets the plan's coast at ṡ_max
(:meth:`DahlNielsenController.profile`), and σ̈ is clipped, after the torque interval (40),
into the acceleration cap |σ̈| ≤ min_i α_i/|a_i| and then into the velocity viability bound
σ̈ ∈ [−λ(σ̇_max + σ̇), λ(σ̇_max − σ̇)] of :func:`timescale.control.kernels.velocity_interval`
(the velocity bound wins, as for time scaling: :mod:`timescale.control.time_scaling`; such a
conflict counts as an empty interval). σ̇ is the
scheme's own state, so the bound acts on it directly, in continuous and sampled use alike (the
sampled advance integrates the same law in RK4 substeps).

Sampled use (:meth:`Controller.advance <timescale.control.base.Controller.advance>`, the
kernels' ``dn_advance``): z(t1) from z(t0) over a period that starts with the measurement (q, q̇).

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
on a branch of eq. (42)), so the update stays numerical; compiled it costs a few µs
per period.

The scheme's own reference is q_d(σ(t)), Section 6.4. The law is written once, in
:mod:`timescale.control.kernels` (``dn_law``, ``dn_acceleration``, ``dn_advance``).
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

import timescale.control.kernels as K
from timescale.control.base import Controller
from timescale.plan.line_plan import NominalPlan
from timescale.plan.optimum import Optimum


class DahlNielsenController(Controller):
    """Eqs. (38)–(42); internal state z = (σ, σ̇), with σ(0) = s_0, σ̇(0) = v_1(s_0) = 0."""

    scheme: ClassVar[str] = "dahl_nielsen"
    #: the law: :func:`timescale.control.kernels.dn_law`
    kernel_scheme: ClassVar[int | None] = K.DAHL_NIELSEN
    n_states: ClassVar[int] = 2
    #: the velocity profile (42) is built from the bang-bang plan's switch point and bounds, or
    #: read off a phase-plane profile: the nominal plan's where it has limits along the line,
    #: the exact-model optimum's under ``plan="optimum"``
    plan: NominalPlan | Optimum

    def initial_state(self) -> np.ndarray:
        # (σ, σ̇) = (s0, ṡ(0)): the plan's own start (ṡ(0) > 0 for a start while moving)
        return np.array([self.plan.path.s0, float(self.plan.sample(0.0)[1])])

    def profile(self, sigma: float) -> tuple[float, float]:
        """(v_1(σ)², v_2(σ)) of eq. (42) [1/s^2 in s-units], with the plan's coast (the kernels'
        ``dn_profile``).

        Under a velocity limit the plan is bang–coast–bang (:mod:`timescale.plan.bang_bang`)
        and the profile gets the same coast: v_1(σ) = ṡ_max and v_2(σ) = 0 for
        s_s < σ < s_b (s_b = s(t_b), where the braking branch sqrt(2 s̈^min (σ − s_f)) meets
        ṡ_max); with s_b = s_s (no velocity limit binding) it is eq. (42) exactly. On a
        phase-plane plan (an :class:`~timescale.plan.optimum.Optimum`: the defaults'
        :class:`~timescale.plan.line_plan.LinePlan`, or the exact-model optimum of
        ``plan="optimum"``) v_1(σ)² is the plan's ṡ² at s = σ and v_2 its s̈ there
        (:meth:`LinePlan.profile_at`), the same definition v_2 = v_1 dv_1/dσ.
        """
        v1_sq, v2 = K.dn_profile(self._kernel.PS, float(sigma))
        return float(v1_sq), float(v2)

    def sdd_interval(
        self, t: float, q: np.ndarray, v: np.ndarray, z: np.ndarray
    ) -> tuple[float, float]:
        """(σ̈^min, σ̈^max) of eq. (40) [1/s^2] at time t [s], state (q, q̇), z = (σ, σ̇) with
        σ < s_f (within the arm bound's box if any); possibly empty (lo > hi)."""
        self.law(t, q, v, z)
        PS = self._kernel.PS
        return float(PS[K.S_HLO]), float(PS[K.S_HHI])

    def reference(self, t: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        z = np.atleast_2d(z)
        sf = self.plan.path.sf
        sigma_d = np.where(z[:, 0] >= sf, 0.0, z[:, 1])
        sigma = np.minimum(z[:, 0], sf)
        return self.path(sigma), self.path_velocity(sigma, sigma_d)

    def path_parameter(self, t: np.ndarray, z: np.ndarray) -> np.ndarray:
        return np.minimum(np.atleast_2d(z)[:, 0], self.plan.path.sf)
