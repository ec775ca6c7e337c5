"""The controller interface, the gains, and the torque-limit interval shared by all schemes.

A controller is a continuous-time law with an internal state z (c, ċ for time scaling; σ, σ̇
for Dahl–Nielsen; nothing for plain tracking)::

    law(t, q, v, z) -> (τ_cmd, ż)

The simulator integrates z together with the plant in continuous mode (no one-step lag). For a
sampled loop, :meth:`Controller.torque` keeps z inside and advances it between calls.
Every scheme applies the actuator saturation of eq. (2) to what it sends: :meth:`saturate`.

The limits a controller works under are one :class:`~timescale.plan.limits.Limits` (torque,
velocity, acceleration), the same object the plan was made with. Torque saturation is physical
(the actuator clips whatever is asked); the velocity and acceleration limits bound the
reference the schemes generate online (:func:`velocity_interval`, :func:`next_sample_interval`).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from timescale import jit
from timescale.control.arrival import ArrivalPart, hooks
from timescale.exceptions import SettingsError
from timescale.model.nominal import NominalModel
from timescale.plan.base import Plan
from timescale.plan.limits import Limits

_NO_STATE = slice(0, 0)
_F64 = np.dtype(np.float64)

#: The paper's gains, eq. (37) and Sections 6.2–6.3.
PAPER_KP = 4000.0
PAPER_KV = 10.0
PAPER_KPC = 2500.0
PAPER_KVC = 100.0
PAPER_ALPHA = 5000.0

#: ω [rad/s] of the bandwidth rule k_p = m̂ ω² (:meth:`Gains.from_bandwidth`, :meth:`Gains.for_arm`)
DEFAULT_OMEGA = 40.0
#: φ of :meth:`Gains.for_arm`: uncompensated Coulomb friction may hold a joint at most φ goal_tol off
FRICTION_BAND_SHARE = 0.5

#: λ [1/s] of the velocity viability bound σ̈ ≤ λ (σ̇_max − σ̇) in continuous mode
#: (:func:`velocity_interval`): the reference bends onto its velocity cap over about 1/λ = 1 ms
VELOCITY_RATE = 1000.0

#: an integrator of step h resolves the bound with λ h ≤ this (:func:`velocity_rate_for`)
VELOCITY_RATE_STEP = 0.1
#: λ t_f ≥ this on a short plan (:func:`velocity_rate_for`): the bend onto the cap ≤ 1 % of t_f
VELOCITY_RATE_PERIODS = 100.0


def velocity_rate_for(step: float | None, duration: float | None = None) -> float:
    """λ [1/s] for an integrator of step ``step`` [s] and a plan of ``duration`` [s]:
    min(max(VELOCITY_RATE, VELOCITY_RATE_PERIODS / duration), 0.1 / step).

    The bound makes the margin y = σ̇_max − σ̇ decay as e^{−λt} once active, a stiff mode of
    rate λ whose direction in the state (c, ċ) turns with s(t), ṡ(t): RK4 on it is not exact
    and its error grows as about (λ h)^4 (on a random arm, riding the cap: 1e-8 of σ̇_max at
    λ h = 0.5, 6e-10 at 0.2, none at 0.1; 1.6e-4 at 1.5). λ h ≤ 0.1 keeps it below the 1e-9
    the guarantee allows (tests/test_properties.py).

    The bound also throttles a plan that accelerates into its velocity cap: near the cap it
    allows σ̈ ≤ λ (σ̇_max − σ̇), so the reference bends onto the cap over about 1/λ. On a plan
    of t_f ≥ 0.1 s the 1 ms of λ = 1000 1/s costs nothing; on a plan of milliseconds
    (finger_edu's placeholder limits: t_f = 1.4 ms, coasting at 1000 1/s after s̈ = 1.3e6
    1/s²) it held σ̈ below the plan's from t = 0, so c fell to 0.48 and the reference went back
    behind the start. λ t_f ≥ ``VELOCITY_RATE_PERIODS`` keeps the bend within 1 % of t_f.
    ``step`` None (sampled control, whose bound is exact): λ for the step ≤ 1e-4 s of the
    substeps, VELOCITY_RATE.
    """
    if step is None or not step > 0:
        return VELOCITY_RATE
    wanted = VELOCITY_RATE
    if duration is not None and math.isfinite(duration) and duration > 0:
        wanted = max(VELOCITY_RATE, VELOCITY_RATE_PERIODS / duration)
    return min(wanted, VELOCITY_RATE_STEP / step)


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
        cls,
        m_hat: np.ndarray,
        omega: float = DEFAULT_OMEGA,
        zeta: float = 1.0,
        **internal: float,
    ) -> Gains:
        """k_p = m̂ ω², k_v = 2 ζ m̂ ω: the nominal loop (23) with bandwidth ω [rad/s], damping ζ.

        The default for arms other than the paper's; the internal-feedback gains keep the
        paper's values (a critically damped c loop at 50 rad/s) unless given.
        """
        m = np.asarray(m_hat, dtype=float)
        return cls(m * omega**2, 2.0 * zeta * m * omega, **internal)

    @classmethod
    def for_arm(
        cls,
        m_hat: np.ndarray,
        coulomb: np.ndarray,
        holding: np.ndarray,
        goal_tol: float,
        omega: float = DEFAULT_OMEGA,
        omega_max: float = math.inf,
        band_share: float = FRICTION_BAND_SHARE,
        zeta: float = 1.0,
        **internal: float,
    ) -> Gains:
        """The default gains of ``timescale run``: the bandwidth rule, raised where Coulomb
        friction could hold a joint outside the goal band, and bounded.

        Per joint i (m̂_i [kg m^2], f_Ci [N m], goal band δ = ``goal_tol`` [rad], φ = ``band_share``):

        - k_p,i ≥ m̂_i ω² (the nominal loop (23) with bandwidth ω, as :meth:`from_bandwidth`);
        - k_p,i ≥ f_Ci / (φ δ): at rest, |k_p,i e_i| ≤ f_Ci is all Coulomb friction can hold
          against the feedback (statics of eq. (1)), so even with *no* friction compensation
          the dead band f_Ci / k_p,i is at most φ δ, inside the band;
        - that friction floor is capped by the actuator, k_p,i ≤ τ_i^hold / δ with τ_i^hold
          (``holding``) the torque left after gravity and Coulomb friction (assumption (3)): a
          goal-band error alone must not saturate the joint, or the loop near the goal would be
          bang–bang; and by the integration, m̂_i ω_i² ≤ m̂_i ω_max² (ω_max [rad/s] from the
          RK4 step or the sampling rate, see :func:`timescale.experiment.prepare`);
        - k_v,i = 2 ζ sqrt(k_p,i m̂_i): every joint's nominal loop critically damped (ζ = 1) at
          its own ω_i = sqrt(k_p,i / m̂_i).

        Where the caps win (τ^hold / δ < f_C / (φ δ): an actuator weak against its friction),
        the arrival stage's friction compensation is what removes the dead band.

        k_pc, k_vc (35) stay the paper's 2500 and 100 (``internal`` overrides). A c loop scaled
        with ω (ω_c = 1.25 ω, the paper's ratio) was tried on the arm matrix: so101 reached the
        band at 0.99 × the optimum instead of 1.02 ×, but a 0.2 s motion of the paper's arm at
        1.35 × instead of 0.97 ×: c reached t_f still rising fast, and the braking law after t_f
        could not stop the reference before it overshot the goal by 0.03 rad.
        Arrays have shape (n,).
        """
        m = np.asarray(m_hat, dtype=float)
        fc = np.broadcast_to(np.asarray(coulomb, dtype=float), m.shape)
        hold = np.broadcast_to(np.asarray(holding, dtype=float), m.shape)
        base = m * omega**2
        floor = fc / (band_share * goal_tol)
        cap = np.minimum(np.maximum(hold, 0.0) / goal_tol, m * omega_max**2)
        kp = np.maximum(base, np.minimum(floor, cap))
        return cls(kp, 2.0 * zeta * np.sqrt(kp * m), **internal)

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


@dataclass(frozen=True, eq=False)
class ArmBound:
    """The viability bound that keeps the *true arm* inside its velocity and position limits.

    The reference's velocity bound (:func:`velocity_interval`) keeps q̇_d within v; the arm
    itself may still cross it, by the coupling the decoupled model does not know or the catch-up
    of a tracking error (on the arm matrix up to 1.16 × v_max with time scaling and 1.7 × with
    plain tracking). This bound acts on the arm's own measured state. Per joint i, with the
    controller's nominal acceleration m̂_i q̈_i = τ_i − ĥ_i (ĥ: the nominal model's h plus the
    arrival parts' feedforward, the torque the controller believes holds the joint), the
    viability (control-barrier) condition of the reference's bound, on q̇_i:

        q̈_i ≤ λ (v̄_i − q̇_i),   q̈_i ≥ λ (v̲_i − q̇_i),   i.e.
        τ_i ∈ [ĥ_i + m̂_i λ (v̲_i − q̇_i), ĥ_i + m̂_i λ (v̄_i − q̇_i)],

    along which d/dt (v̄_i − q̇_i) ≥ −λ (v̄_i − q̇_i) where the model is right: a joint inside
    the bound approaches it exponentially and never crosses it. Where the model is wrong (the
    coupling M_ij q̈_j, a wrong m̂_i) the bound is a velocity loop of gain m̂_i λ that acts only
    near the limit, so the arm's excess is the model's error over m̂_i λ, not an integral of it
    (a wrist of m̂ = 4e-5 kg m² pushed by its neighbours ran at 1.09 × v_max with the PD's own
    k_v = m̂ · 80 1/s as the gain; λ is the reference bound's, ≥ 1000 1/s).
    λ: continuous, 5 × the reference bound's rate (:func:`velocity_rate_for`: λ dt ≤ 0.5);
    sampled with period T, at most 0.5 / T (:func:`timescale.control.kernels.arm_rate`), so
    the held correction m̂ λ T (v − q̇) takes at most half the excess per period on the nominal
    joint. On the true arm the bound's rate on joint i is m̂_i λ (M⁻¹)_ii, which exceeds λ
    where the joint's effective inertia 1/(M⁻¹)_ii is far below m̂_i: two joints whose axes
    line up (the Panda's 1 and 3 near q_2 = 0, ρ = 62) move together through M_ij, and their
    difference has almost no inertia. There the box chattered between the torque limits at
    every step (λ dt ρ = 31, far past RK4's stability) and the joint ran at 1.08 × v_max. So
    joint i's rate is λ / ρ_i, ρ_i = max(1, max along the line of m̂_i (M⁻¹)_ii) (``coupling``),
    which keeps λ_i dt ρ_i ≤ 0.5 as on a nominal joint.

    The position limits enter as a cap on the velocity toward them, the braking curve of a
    deceleration β_i [rad/s^2] (``braking``), linear within the last κ = λ/2 of it:

        v̄_i = min(v_i, sqrt(2 β_i d_i^+), κ d_i^+),   d_i^+ = q_i^upper − q_i,
        v̲_i = max(−v_i, −sqrt(2 β_i d_i^−), −κ d_i^−),  d_i^− = q_i − q_i^lower,

    (beyond a limit, d < 0, the cap is κ d: back inside). Along q̇_i ≤ sqrt(2 β d) the joint
    can still stop at the limit with deceleration β; the defaults take β_i as half the
    acceleration the torque left after gravity and Coulomb friction gives the nominal joint
    (:func:`timescale.experiment.arm_bound`); β_i = 0: no position term.
    v̲_i < v̄_i whenever q_i^lower < q_i^upper, so the box is never empty; its clip into the
    torque limits [τ^min, τ^max] may be a single point, a limit: **torque limits win** where the
    two conflict (they are physical; a command beyond them is clipped by the actuator anyway),
    and within them the velocity bound is preferred to the scheme's own feedback.

    Every scheme joins the box with its torque limits: time scaling's c̈ interval (31)–(32) and
    Dahl–Nielsen's σ̈ interval (40) are taken within the box clipped into [τ^min, τ^max], so c
    (σ) slows the reference down rather than letting feedback push the arm across a limit, and
    each scheme's command is clipped into the box before the actuator saturation (2), in
    continuous and sampled mode alike (clip(clip(τ, box), [τ^min, τ^max]) is the clip into the
    box within the limits). Arrays of shape (n,): ``inertia`` m̂ [kg m^2] (> 0),
    ``velocity_max`` [rad/s] (inf: none), ``lower``, ``upper`` [rad] (±inf: none), ``braking``
    β [rad/s^2] (≥ 0), ``coupling`` ρ (≥ 1).

    **The coupling** (``mass``). The box above is per joint: the true arm's q̈_i also holds
    Σ_j≠i (M⁻¹)_ij (τ_j − h_j), the neighbours' torque through the inertia coupling, which the
    diagonal model cannot see. On the matrix that pushed joints past their limits with their own
    torque near zero (twodofs 1.027 ×, xarm7's aligned joints 0 and 2 1.13 ×, z1's wrist 1.05 ×)
    or at their own torque limit while a stronger neighbour braked (a 28 N m wrist thrown to
    2.46 × v_max by a 100 N m elbow, gearbox_chain_7_seed4). With ``mass``, the URDF's mass
    matrix M̂ at ``ARM_NODES`` points evenly spaced on the line from ``mass_from`` to
    ``mass_to`` [rad] (shape (K, n, n) or (K n, n) [kg m^2]), the bound is taken on the
    accelerations themselves, q̈ = M̂⁻¹ (τ − ĥ), M̂ interpolated at the measured q's projection
    onto the line (:func:`~timescale.control.kernels.mass_at`):

        q̈_i ∈ [λ (v̲_i − q̇_i), λ (v̄_i − q̇_i)]  for every i  (κ = λ/2; no ρ: M̂ has the coupling)

    and the command is left as it is when its saturated torque's q̈ is inside; else τ = M̂ x + ĥ
    with x the acceleration nearest to it inside that box and inside the torque limits
    τ^min ≤ M̂ x + ĥ ≤ τ^max, a quadratic programme of n unknowns and 4 n rows
    (:func:`~timescale.control.kernels.arm_project`, Hildreth's row-action method). This can
    hold a joint at its torque limit inside its velocity limit by taking torque from its
    neighbours. Torque limits still win where the two sets do not meet. Which model: the
    controller's own URDF (``controller_robot``, else the robot), which the defaults' controller
    already evaluates for ĝ(q) at every tick, at fixed points of the planned line (the measured
    state picks the point, not the true arm's M(q)). With the table, c̈'s and σ̈'s intervals are
    taken within the torque limits alone: the per-joint box there held xarm7's reference at 0.63 ×
    v_max (c down to 0.79), and the projection now guards the arm. ``mass`` None: the per-joint box alone (the clip into it).
    """

    inertia: np.ndarray
    velocity_max: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    braking: np.ndarray
    coupling: np.ndarray | float = 1.0
    mass: np.ndarray | None = None
    mass_from: np.ndarray | None = None
    mass_to: np.ndarray | None = None

    def __post_init__(self) -> None:
        n = np.asarray(self.inertia).size
        for name in ("inertia", "velocity_max", "lower", "upper", "braking", "coupling"):
            arr = np.ascontiguousarray(np.broadcast_to(getattr(self, name), (n,)), dtype=float)
            object.__setattr__(self, name, arr)
        if self.mass is not None:
            table = np.ascontiguousarray(self.mass, dtype=float)
            if table.ndim == 3:  # (K, n, n): node k's M̂ in rows k n … k n + n − 1
                table = table.reshape(-1, table.shape[-1])
            if (
                table.ndim != 2
                or table.shape[1] != n
                or table.shape[0] % max(n, 1)
                or (table.shape[0] < n)
            ):
                raise SettingsError(
                    "arm_bound.mass", list(table.shape), f"expected (K, {n}, {n}) mass matrices"
                )
            if not np.all(np.isfinite(table)):
                raise SettingsError("arm_bound.mass", "non-finite", "must be finite")
            object.__setattr__(self, "mass", table)
            for name in ("mass_from", "mass_to"):
                value = getattr(self, name)
                if value is None:
                    raise SettingsError(f"arm_bound.{name}", None, "give it with mass")
                arr = np.ascontiguousarray(np.broadcast_to(value, (n,)), dtype=float)
                if not np.all(np.isfinite(arr)):
                    raise SettingsError(f"arm_bound.{name}", arr.tolist(), "must be finite")
                object.__setattr__(self, name, arr)
        if not np.all(np.isfinite(self.inertia) & (self.inertia > 0)):
            raise SettingsError("arm_bound.inertia", self.inertia.tolist(), "must be positive")
        if np.any(np.isnan(self.velocity_max)) or np.any(self.velocity_max <= 0):
            raise SettingsError(
                "arm_bound.velocity_max", self.velocity_max.tolist(), "must be positive"
            )
        if not np.all(self.lower <= self.upper):
            raise SettingsError(
                "arm_bound.lower/upper",
                [self.lower.tolist(), self.upper.tolist()],
                "lower must not be above upper",
            )
        if not np.all(np.isfinite(self.braking) & (self.braking >= 0)):
            raise SettingsError("arm_bound.braking", self.braking.tolist(), "must be ≥ 0")
        rho = np.asarray(self.coupling)
        if not np.all(np.isfinite(rho) & (rho >= 1.0)):
            raise SettingsError("arm_bound.coupling", rho.tolist(), "must be ≥ 1")

    @property
    def n(self) -> int:
        return int(self.inertia.size)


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


def velocity_interval(sigma_d: float, sd_max: float, rate: float) -> tuple[float, float]:
    """The path accelerations σ̈ that keep |σ̇| ≤ σ̇_max viable in continuous time [1/s^2].

    The reference velocity of joint i is q̇_d,i = a_i σ̇, so |q̇_d,i| ≤ v_i for every joint is
    |σ̇| ≤ σ̇_max = min_i v_i/|a_i| (``sd_max``; the plan's ṡ_max). σ̇ is driven by σ̈ alone,
    so the velocity bound is a state constraint of a single integrator. A bound that acts only
    on the boundary (σ̈ ≤ 0 once σ̇ = σ̇_max) is discontinuous and an integrator steps over it;
    the viability (control-barrier) condition

        σ̈ ≤ λ (σ̇_max − σ̇),     σ̈ ≥ −λ (σ̇_max + σ̇),     λ = ``rate`` > 0,

    is Lipschitz in the state, holds at every point of the set, and along any solution gives
    d/dt (σ̇_max − σ̇) ≥ −λ (σ̇_max − σ̇), hence σ̇_max − σ̇(t) ≥ (σ̇_max − σ̇(t_0)) e^{−λ(t−t_0)}
    ≥ 0 (and alike for −σ̇_max): a reference that starts within the bound never leaves it. It is
    the one-step braking condition σ̇ + h σ̈ ≤ σ̇_max with horizon h = 1/λ. On a RK4 step h
    where the bound holds with equality at every stage, the margin y = σ̇_max − σ̇ is multiplied
    by R(−λh) = Σ_{k≤4} (−λh)^k/k!, which is positive for every h (the degree-4 Taylor
    polynomial of e^x has no real root), so the step keeps y ≥ 0 too. The interval is never
    empty when |σ̇| ≤ σ̇_max (its width is 2 λ σ̇_max). Returns (lo, hi); (−inf, inf) without a
    velocity limit. Where the bound is active the reference approaches its cap exponentially
    (over about 1/λ) instead of hitting it. The R(−λh) argument holds for a state the bound
    acts on directly (Dahl–Nielsen's σ̇); for time scaling σ̇ = ċ s + c ṡ is not a state and RK4
    adds an error that grows as (λ h)^4, which is why the simulator uses
    λ = :func:`velocity_rate_for` (dt), and a step across a jump of the plan's s̈ is only
    first-order accurate, which is why the simulator splits such steps while the bound acts.
    """
    if not math.isfinite(sd_max):
        return -math.inf, math.inf
    return -rate * (sd_max + sigma_d), rate * (sd_max - sigma_d)


def scale_velocity_interval(
    c: float, cd: float, s: float, sd: float, gamma: float, sd_max: float, rate: float
) -> tuple[float, float]:
    """The c̈ [1/s^2] of time scaling that keep |σ̇| ≤ σ̇_max viable in continuous time.

    σ̈ = c̈ s + γ (27) in :func:`velocity_interval`, c = ``c``, ċ = ``cd``, s, ṡ = ``s``,
    ``sd`` of the plan (s > 0), γ = 2 ċ ṡ + c s̈; and one relaxation the barrier does not need:
    behind the plan (c ≤ 1, ċ ≤ 0, ṡ ≥ 0), σ̇ = ċ s + c ṡ ≤ ṡ ≤ σ̇_max, and c̈ ≤ 0 keeps
    ċ ≤ 0 and c ≤ 1, so that set is invariant under any c̈ ≤ 0: there c̈^max is raised to 0
    where the barrier asks less (if that leaves the interval non-empty). The bound there is the
    plan's own ṡ ≤ σ̇_max at each instant, not a rate the integrator must resolve; with it the
    arm matrix measured |σ̇| ≤ (1 + 4.9e-11) σ̇_max, and tests/test_properties.py holds random
    arms to 1 + 1e-9.

    Why: a plan that reaches σ̇_max at full acceleration (the exact-model optimum, where its
    profile meets the velocity-limit curve) closes the margin σ̇_max − ṡ at the rate s̈, faster
    than λ (σ̇_max − ṡ) in its last 1/λ. On the plan itself (c = 1, ċ = 0) the barrier then
    forced c̈ < 0, and the velocity it took, about s̈/λ, was given back only at the pace of
    c's loop (35): on finger_edu's 1.4 ms optimum c fell to 0.991 by t_f and the arm reached
    the goal band at 1.14 × the optimum; with the relaxation, at 0.98 ×.
    Returns (lo, hi); (−inf, inf) without a velocity limit.
    """
    if not math.isfinite(sd_max):
        return -math.inf, math.inf
    v_lo, v_hi = velocity_interval(cd * s + c * sd, sd_max, rate)
    lo = (v_lo - gamma) / s
    hi = (v_hi - gamma) / s
    if hi < 0.0 and lo <= 0.0 and c <= 1.0 and cd <= 0.0 and sd >= 0.0:
        hi = 0.0
    return lo, hi


def next_sample_interval(
    c: float, cd: float, s1: float, sd1: float, period: float, sd_max: float
) -> tuple[float, float]:
    """The held time-scaling accelerations c̈ [1/s^2] that put σ̇ of the next sample within ±σ̇_max.

    Sampled mode (zero-order hold, period T): over [t, t + T] a held c̈ = C gives
    ċ(t+T) = ċ + C T and c(t+T) = c + ċ T + C T²/2, so with the plan's (s_1, ṡ_1) at t + T,

        σ̇(t+T) = ċ(t+T) s_1 + c(t+T) ṡ_1 = P + C Q,
        P = ċ s_1 + (c + ċ T) ṡ_1,   Q = T s_1 + T² ṡ_1 / 2 > 0   (s_1 ≥ s_0 > 0, ṡ_1 ≥ 0),

    and |σ̇(t+T)| ≤ σ̇_max is (−σ̇_max − P)/Q ≤ C ≤ (σ̇_max − P)/Q: the exact condition of the next
    instant the loop sees (never empty: its width is 2 σ̇_max / Q). Returns (lo, hi).
    """
    if not math.isfinite(sd_max):
        return -math.inf, math.inf
    p = cd * s1 + (c + cd * period) * sd1
    q = period * s1 + 0.5 * period * period * sd1
    return (-sd_max - p) / q, (sd_max - p) / q


def clip_into(x: float, lo: float, hi: float) -> float:
    """x clipped into [lo, hi] (a non-empty interval)."""
    if x < lo:
        return lo
    if x > hi:
        return hi
    return x


class Controller(ABC):
    """Base of the three schemes: a continuous law with internal state, and saturation.

    Subclasses implement :meth:`law`, :meth:`reference` and, if they have internal state,
    :meth:`initial_state`.

    ``parts`` (:class:`~timescale.control.arrival.ArrivalPart`) are the arrival stage's terms:
    a law adds :meth:`part_feedforward` to h and :meth:`part_feedback` to its PD feedback.
    A part with a state of its own (integral action) or one that replaces the internal
    feedback (the braking law) needs a scheme that integrates it (``stateful_parts``: time
    scaling); its state follows the scheme's own in z.
    """

    scheme: ClassVar[str] = ""
    #: internal state size (the scheme's own; an instance adds its parts' states)
    n_states: ClassVar[int] = 0
    #: whether the scheme integrates parts' states and lets a part steer its internal feedback
    stateful_parts: ClassVar[bool] = False

    def __init__(
        self,
        plan: Plan,
        gains: Gains,
        model: NominalModel,
        torque_min: np.ndarray | Limits,
        torque_max: np.ndarray | None = None,
        parts: tuple[ArrivalPart, ...] = (),
        arm_bound: ArmBound | None = None,
    ) -> None:
        self.parts = tuple(parts)
        own = type(self).n_states
        offset = own
        stateful: list[tuple[ArrivalPart, slice]] = []
        for p in self.parts:
            needs = hooks(p) & {"rate", "steers"}
            if needs and not self.stateful_parts:
                raise SettingsError(
                    "arrival", p.name, f"applies to time scaling only, not to {self.scheme}"
                )
            if "rate" in needs:
                stateful.append((p, slice(offset, offset + p.n_states)))
                offset += p.n_states
        if offset != own:
            self.n_states = offset  # type: ignore[misc]
        #: the stateful parts and their slices of z
        self._stateful = tuple(stateful)
        own_slice = {id(p): sl for p, sl in stateful}
        self._ff_parts = tuple(p for p in self.parts if "feedforward" in hooks(p))
        self._fb_parts = tuple(
            (p, own_slice.get(id(p), _NO_STATE)) for p in self.parts if "feedback" in hooks(p)
        )
        self.plan = plan
        self.path = plan.path
        n = plan.path.n
        self.gains = gains.broadcast(n)
        self.kp = self.gains.kp
        self.kv = self.gains.kv
        self.model = model
        if isinstance(torque_min, Limits):
            limits = torque_min
        else:
            if torque_max is None:
                raise SettingsError("torque_max", None, "give torque_max with torque_min")
            limits = Limits.torque_only(torque_min, torque_max)
        if limits.n != n:
            raise SettingsError("limits", limits.n, f"expected limits for {n} joints")
        #: the torque, velocity and acceleration limits (inf: none)
        self.limits = limits
        if arm_bound is not None and arm_bound.n != n:
            raise SettingsError("arm_bound", arm_bound.n, f"expected a bound for {n} joints")
        #: the viability bound on the true arm's velocities and positions (None: none)
        self.arm_bound = arm_bound
        # its torque box at the last law evaluation: (vlo, vhi, elo, ehi), see arm_limits
        self._box = np.zeros((6, n))  # and (alo, ahi): the acceleration box
        self._mass = np.zeros((n, n))  # M̂ at the last law evaluation's q (ArmBound.mass)
        self.torque_min = limits.torque_min.copy()
        self.torque_max = limits.torque_max.copy()
        self.a = plan.path.a
        self.b = plan.path.b
        #: σ̇_max = min_i v_i/|a_i| [1/s]: the reference's path-velocity cap (inf: none)
        self.sd_max = limits.path_velocity_max(self.a)
        #: σ̈ cap min_i α_i/|a_i| [1/s^2] from the acceleration limits (inf: none)
        self.sdd_cap = limits.path_accel_max(self.a)
        #: λ of :func:`velocity_interval` [1/s]
        self.velocity_rate = VELOCITY_RATE
        #: the control period T [s] when driven by a sampled loop
        #: (:class:`~timescale.control.sampled.SampledController` sets it), None: continuous
        self.period: float | None = None
        #: how many law evaluations had their path acceleration clipped by the velocity bound
        self.velocity_clips = 0
        self.empty_count = 0
        #: set by every :meth:`law` call: the path-acceleration interval was empty
        self.last_empty = False
        #: the torque before saturation at the last :meth:`torque` call [N m]
        self.last_command = np.zeros(n)
        self._t: float | None = None
        self._z = self.initial_state()
        self._q_held: np.ndarray | None = None
        self._v_held: np.ndarray | None = None
        #: the compiled law (timescale.control.kernels.FastLaw), built at the first torque()
        self._fast: Any = None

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

    def part_feedforward(
        self, t: float, q: np.ndarray, v: np.ndarray, e: np.ndarray, h: np.ndarray
    ) -> np.ndarray:
        """h [N m] plus every part's feedforward term at time t [s], state (q, q̇), error e_p."""
        for p in self._ff_parts:
            h = h + p.feedforward(t, q, v, e)
        return h

    def part_feedback(
        self, t: float, e: np.ndarray, ed: np.ndarray, z: np.ndarray, fb: np.ndarray
    ) -> np.ndarray:
        """The PD feedback ``fb`` [N m] plus every part's feedback term (a stateful part sees
        its slice of z)."""
        for p, sl in self._fb_parts:
            term = p.feedback(t, e, ed, z[sl])
            if term is not None:
                fb = fb + term
        return fb

    def path_parameter(self, t: np.ndarray, z: np.ndarray) -> np.ndarray:
        """The path parameter the reference is evaluated at (s, σ or c s), shape (m,)."""
        return np.asarray(self.plan.at_time(t)[0])

    def scale(self, t: np.ndarray, z: np.ndarray) -> np.ndarray | None:
        """c(t) for time scaling; ``None`` for the schemes that have no c."""
        return None

    def arm_limits(
        self, h: np.ndarray, q: np.ndarray, v: np.ndarray
    ) -> tuple[np.ndarray, ...] | None:
        """The torque box of :class:`ArmBound` at the measured (q, q̇) [rad, rad/s], with ĥ = ``h``
        [N m] (the model's h plus the parts' feedforward): (lo, hi) and (lo, hi) within the
        torque limits, each of shape (n,); with the bound's mass table (``ArmBound.mass``)
        followed by what :meth:`clip_command` projects with: the acceleration box (lo, hi)
        [rad/s^2], M̂ at q [kg m^2], ĥ and the torque limits. None without a bound. The
        arithmetic is the kernels' (:func:`~timescale.control.kernels.arm_limits`,
        :func:`~timescale.control.kernels.arm_accelerations`,
        :func:`~timescale.control.kernels.mass_at`) itself."""
        bound = self.arm_bound
        if bound is None:
            return None
        from timescale.control.kernels import arm_limits, arm_rate

        box = self._box
        hh = np.ascontiguousarray(h, dtype=float)
        qq = np.ascontiguousarray(q, dtype=float)
        vv = np.ascontiguousarray(v, dtype=float)
        rate = arm_rate(self.velocity_rate, 0.0 if self.period is None else self.period)
        arm_limits(
            bound.inertia,
            bound.coupling,
            bound.velocity_max,
            bound.braking,
            bound.lower,
            bound.upper,
            self.torque_min,
            self.torque_max,
            hh,
            qq,
            vv,
            rate,
            box[0],
            box[1],
            box[2],
            box[3],
        )
        out = (box[0].copy(), box[1].copy(), box[2].copy(), box[3].copy())
        if bound.mass is None:
            return out
        from timescale.control.kernels import arm_accelerations, mass_at

        arm_accelerations(
            bound.velocity_max,
            bound.braking,
            bound.lower,
            bound.upper,
            qq,
            vv,
            rate,
            box[4],
            box[5],
        )
        mass_at(bound.mass, bound.mass_from, bound.mass_to, qq, self._mass)
        # the projection guards the arm: c̈, σ̈ are taken within the torque limits only
        out = (out[0], out[1], self.torque_min.copy(), self.torque_max.copy())
        extra = (box[4].copy(), box[5].copy(), self._mass.copy(), hh.copy())
        return out + extra + (self.torque_min, self.torque_max)

    @staticmethod
    def clip_command(tau: np.ndarray, box: tuple[np.ndarray, ...] | None) -> np.ndarray:
        """τ within the arm bound (:meth:`arm_limits`; ``None``: τ as it is): clipped into the
        torque box, or, with the bound's mass table, projected by
        :func:`~timescale.control.kernels.arm_project` (the kernels' own arithmetic)."""
        if box is None:
            return tau
        out = np.array(tau, dtype=float)
        if len(box) > 4:
            from timescale.control.kernels import arm_project

            alo, ahi, mass, h, tmin, tmax = box[4:10]
            arm_project(mass, h, tmin, tmax, alo, ahi, out)
            return out
        from timescale.control.kernels import clip_rows

        clip_rows(out, box[0], box[1])
        return out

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
        if getattr(self, "_fast", None):
            self._fast.restart()

    @property
    def state(self) -> np.ndarray:
        """The internal state z at the last :meth:`torque` call, shape (n_states,)."""
        return self._z.copy()

    def fast(self) -> Any:
        """The compiled law (:class:`timescale.control.kernels.FastLaw`) this controller's
        :meth:`torque` runs, or None where only the NumPy code applies (no Numba, a subclass
        with a law of its own, an option the kernels lack). Compiles on the first call."""
        f = self._fast
        if f is None:
            if not jit.enabled():
                return None
            from timescale.control.kernels import fast_law

            f = self._fast = fast_law(self) or False
        if not f or jit.off():
            return None
        if f.period != self.period:
            f.set_period(self.period)
        if f.velocity_rate != self.velocity_rate:  # the simulator may set λ for its step
            f.set_velocity_rate(self.velocity_rate)
        return f

    def warm_up(self) -> None:
        """Compile (or load from Numba's cache) what :meth:`torque` runs, so that the first
        tick of a real-time loop is as fast as the others. The state is left as it was."""
        fast = self.fast()
        if fast is None:
            return
        from timescale.control.kernels import FastLaw

        scratch = FastLaw(self, fast.scheme)
        z = self.initial_state()
        start = self.path.start
        scratch.tick(z, 0.0, start, start * 0)
        scratch.tick(z, 1e-3, start, start * 0)

    def torque(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """The saturated torque [N m] to apply from time t [s] on, for a sampled loop.

        The internal state is first advanced from the previous call to t with the previous
        measurement held (zero-order hold), then the law is evaluated at (t, q, v).
        """
        fast = self.fast()
        if fast is not None:
            if type(q) is not np.ndarray or q.dtype != _F64 or not q.flags.c_contiguous:
                q = np.ascontiguousarray(q, dtype=float)
            if type(v) is not np.ndarray or v.dtype != _F64 or not v.flags.c_contiguous:
                v = np.ascontiguousarray(v, dtype=float)
            if q.shape == v.shape == (fast.n,):
                return self._fast_torque(fast, t, q, v)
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

    def _fast_torque(self, fast: Any, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """:meth:`torque` by the compiled law: the same numbers in one call (q, q̇ float64,
        contiguous, shape (n,))."""
        if not fast.constant_model:  # k, h at the new measurement; those of the held one kept
            import timescale.control.kernels as K

            PJ = fast.PJ
            PJ[K.J_HO] = PJ[K.J_H]
            if fast.gravity is not None:  # diagonal+gravity: k constant, h = ĝ(q)
                PJ[K.J_H] = fast.gravity(q)
            else:
                PJ[K.J_KO] = PJ[K.J_K]
                k, h = self.model.coefficients(q, v)
                PJ[K.J_K] = k
                PJ[K.J_H] = h
        if not fast.bang_bang:
            fast.put_sample(t)
        empty = fast.tick(self._z, t, q, v)
        self._t = t
        self.last_empty = empty
        self.last_command = fast.tc.copy()
        if empty:
            self.empty_count += 1
        return fast.ta.copy()  # type: ignore[no-any-return]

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
