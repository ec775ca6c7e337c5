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

import copy
import math
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from timescale.control.arrival import ArrivalPart
from timescale.control.kernels import DAHL_NIELSEN, FastLaw
from timescale.exceptions import SettingsError
from timescale.model.nominal import NominalModel
from timescale.plan.base import Plan
from timescale.plan.limits import Limits
from timescale.plan.path import LinePath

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
        omega: float | np.ndarray = DEFAULT_OMEGA,
        omega_max: float | np.ndarray = math.inf,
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
          RK4 step or the sampling rate, see :func:`timescale.experiment.prepare`); ω and ω_max
          may be per joint, shape (n,) (:func:`timescale.experiment.sampled_gains`);
        - k_v,i = 2 ζ sqrt(k_p,i m̂_i): every joint's nominal loop critically damped (ζ = 1) at
          its own ω_i = sqrt(k_p,i / m̂_i);
        - the bandwidth itself is lowered where a goal-band error would saturate the joint,
          ω_i ≤ max(40 rad/s, sqrt(τ_i^hold / (m̂_i δ))) (:data:`DEFAULT_OMEGA`: never below the
          paper-era default): past it the loop near the goal is bang–bang. At ω = 158 rad/s on the
          paper arm's 0.43 s motion (k_p,2 δ = 2.5 N m against τ_2^hold = 0.47 N m) a 1 kHz
          loop held paused mid-path in a limit cycle at 0.42 rad/s; borinot_flying_arm_2, whose
          gravity takes nearly all the torque, ran at 932 rad/s in a ±0.3 rad relay oscillation.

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
        linear = np.sqrt(np.maximum(hold, 0.0) / (m * goal_tol))  # k_p δ = τ^hold
        base = m * np.minimum(omega, np.maximum(DEFAULT_OMEGA, linear)) ** 2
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

        v̄_i = min(v_i, sqrt(2 β_i d_i^+), κ d_i^+),   d_i^+ = q_i^upper − δ_i − q_i,
        v̲_i = max(−v_i, −sqrt(2 β_i d_i^−), −κ d_i^−),  d_i^− = q_i − q_i^lower − δ_i,

    with a margin δ_i ≥ 0 (below; beyond, d < 0, the cap is κ d: back inside). Along q̇_i ≤ sqrt(2 β d) the joint
    can still stop at the limit with deceleration β; the defaults take β_i from the torque left
    after gravity and Coulomb friction on the nominal joint (:func:`timescale.experiment.arm_bound`);
    β_i = 0: no position term.

    **The margin** δ_i. Where the model's acceleration is off by e_i (the true q̈_i =
    λ (v̄_i − q̇_i) + e_i while the bound holds), the bound is a velocity loop of gain λ around
    the cap, and on its linear part, with d_i the distance to the point the cap aims at,

        d̈_i + λ ḋ_i + λ κ d_i = −e_i,   so the joint settles at d_i = −e_i / (λ κ) = −e_i / (2 κ²)

    (ζ = 1/√2, κ = λ/2): beyond the limit by e_i / (2 κ²) whenever e_i pushes toward it. That is
    not a shortage of β: on the arm matrix's ``gearbox_chain_7_seed4`` (seed 0, pair 2,
    Dahl–Nielsen) joint 5 sat at its −28 N m limit while joint 4 braked and joint 1 held −1200 N m;
    the projection's M̂ (the table's end node, the arm past the goal: |M̂ − M| ≤ 0.69 kg m²) and
    ĥ (1.8 N m low on joint 5) promised −275 rad/s² and the true arm got −175, e ≈ 130 rad/s²
    against λ κ = 1.25e7 1/s²: 1.0e-5 rad beyond (1.9e-5 with ``--model full --plan optimum``);
    with β halved or quartered the arm still left the range (tracking 1.8e-5, 1.7e-5 rad). So the
    caps aim at q^upper − δ_i and q^lower + δ_i, δ_i = 3 β_i / (2 κ²)
    (:func:`~timescale.control.kernels.position_margin`): a model error up to 2 β_i with the
    approach's overshoot from the square root's branch (≤ 0.4 β / (2 κ²), measured;
    tests/test_arm_bound.py) stays inside; β_i is the error's scale because it is the
    acceleration the joint's own torque gives it, the order of what a mismodelled coupling
    gives it too (the case above: e ≈ 0.5 β). δ is at most
    ``ARM_MARGIN_MAX`` = 1e-4 rad (a goal at a limit is still reached within the 1e-3 band) and
    a quarter of the range; continuous, κ = 2500 1/s, it is 2.4e-7 β_i [rad], 6.4e-5 rad on that
    joint 5 (β = 265 rad/s²); sampled at 1 kHz, κ = 250 1/s, the cap 1e-4 rad takes over from
    β = 4.2 rad/s² up and covers e ≤ 12.5 rad/s² only. (κ is the box's own: λ_i/2 per joint,
    λ/2 with the mass table below.)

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
    Along a path that is not a line (no table, nowhere to interpolate along), ``mass_of``
    (q -> M̂(q) [kg m^2], shape (n, n), the controller's URDF; its upper triangle is read, what
    CRBA fills) gives M̂ at the measured q itself, one CRBA per evaluation
    (``FastLaw.refresh``); with neither, the per-joint box.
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
    mass_of: Callable[[np.ndarray], np.ndarray] | None = None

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


def check_limits_argument(limits: Any) -> None:
    """Refuse a constructor's ``limits`` that is not a :class:`~timescale.plan.limits.Limits`,
    before anything reads it or the ``parts`` after it: the constructors took
    ``(torque_min, torque_max)`` there once, and that form would land the second array in
    ``parts``."""
    if not isinstance(limits, Limits):
        shown = np.asarray(limits).tolist() if isinstance(limits, np.ndarray | list) else limits
        raise SettingsError(
            "limits",
            shown,
            "expected a Limits (torque limits alone: Limits.torque_only(torque_min, torque_max))",
        )


class Controller(ABC):
    """Base of the three schemes: the law, its internal state, and saturation.

    The law of each scheme is written once, in :mod:`timescale.control.kernels` (compiled with
    Numba when it is installed, plain Python otherwise); :meth:`law`, :meth:`advance` and
    :meth:`torque` are thin wrappers that write the nominal model's k, h at the measurement
    into the kernel's arrays and call it. A scheme declares its kernel (``kernel_scheme``), its
    reference and its initial state; a subclass may give a :meth:`law` of its own (then
    :meth:`torque` evaluates it, and it keeps no internal state of its own).

    ``limits`` (:class:`~timescale.plan.limits.Limits`) are the torque limits of eq. (2) the
    command saturates at, and the velocity and acceleration limits the reference keeps to;
    torque limits alone are ``Limits.torque_only(torque_min, torque_max)`` (the constructors
    took the two arrays once: they now refuse them with a one-line error saying this).

    ``parts`` (:class:`~timescale.control.arrival.ArrivalPart`) are the arrival stage's terms,
    each packed into the kernel's arrays by the part itself. A part with a state of its own
    (integral action) or one that replaces the internal feedback (the braking law) needs a
    scheme that integrates it (``stateful_parts``: time scaling); its state follows the
    scheme's own in z.
    """

    scheme: ClassVar[str] = ""
    #: the scheme's code in :mod:`timescale.control.kernels` (None: a law of the class's own)
    kernel_scheme: ClassVar[int | None] = None
    #: internal state size (the scheme's own; an instance adds its parts' states)
    n_states: ClassVar[int] = 0
    #: whether the scheme integrates parts' states and lets a part steer its internal feedback
    stateful_parts: ClassVar[bool] = False

    def __init__(
        self,
        plan: Plan,
        gains: Gains,
        model: NominalModel,
        limits: Limits,
        parts: tuple[ArrivalPart, ...] = (),
        arm_bound: ArmBound | None = None,
    ) -> None:
        check_limits_argument(limits)
        self.parts = tuple(parts)
        names = [p.name for p in self.parts]
        if len(set(names)) != len(names):
            raise SettingsError("arrival", names, "each part at most once")
        offset = type(self).n_states
        for p in self.parts:
            if (p.n_states or p.steers) and not self.stateful_parts:
                raise SettingsError(
                    "arrival", p.name, f"applies to time scaling only, not to {self.scheme}"
                )
            offset += p.n_states
        if offset != type(self).n_states:
            self.n_states = offset  # type: ignore[misc]
        self.plan = plan
        self.path = plan.path
        n = plan.path.n
        self.gains = gains.broadcast(n)
        self.kp = self.gains.kp
        self.kv = self.gains.kv
        self.model = model
        if limits.n != n:
            raise SettingsError("limits", limits.n, f"expected limits for {n} joints")
        #: the torque, velocity and acceleration limits (inf: none)
        self.limits = limits
        if arm_bound is not None and arm_bound.n != n:
            raise SettingsError("arm_bound", arm_bound.n, f"expected a bound for {n} joints")
        #: the viability bound on the true arm's velocities and positions (None: none)
        self.arm_bound = arm_bound
        self.torque_min = limits.torque_min.copy()
        self.torque_max = limits.torque_max.copy()
        path = plan.path
        if isinstance(path, LinePath):
            #: a, b of the line q_d = a σ + b, eq. (5) (None along any other path)
            self.a: np.ndarray | None = path.a
            self.b: np.ndarray | None = path.b
            #: σ̇_max = min_i v_i/|a_i| [1/s]: the reference's path-velocity cap (inf: none)
            self.sd_max = limits.path_velocity_max(path.a)
            #: σ̈ cap min_i α_i/|a_i| [1/s^2] from the acceleration limits (inf: none)
            self.sdd_cap = limits.path_accel_max(path.a)
        else:  # the kernels bound each joint at the path point (kernels.path_bounds); these
            # two are the least along the path, finite where some joint has a limit
            self.a = self.b = None
            dq = path(np.linspace(path.s0, path.sf, 201), 1)
            self.sd_max = float(np.min(limits.path_velocity_max_along(dq)))
            with np.errstate(divide="ignore"):
                acc = np.where(np.abs(dq) > 0, limits.accel_max / np.abs(dq), math.inf)
            self.sdd_cap = float(np.min(acc)) if acc.size else math.inf
        #: λ of the velocity viability bound [1/s] (:func:`velocity_rate_for`)
        self.velocity_rate = VELOCITY_RATE
        #: the control period T [s] when driven by a sampled loop
        #: (:class:`~timescale.control.sampled.SampledController` sets it), None: continuous
        self.period: float | None = None
        self.empty_count = 0
        #: set by every :meth:`law` call: the path-acceleration interval was empty
        self.last_empty = False
        #: the torque before saturation at the last :meth:`torque` call [N m]
        self.last_command = np.zeros(n)
        self._t: float | None = None
        self._z = self.initial_state()
        #: the kernel of :meth:`law` and :meth:`advance` (None: the class's own law)
        self._kernel: Any = None
        #: that of :meth:`torque` and the simulator's compiled stages, built at the first use
        self._fast: Any = None
        code = self._own_kernel()
        if code is not None:
            self._kernel = FastLaw(self, code)

    def _own_kernel(self) -> int | None:
        """The kernel code of this scheme, None where the class has a law of its own."""
        if type(self).law is not Controller.law:
            return None
        return type(self).kernel_scheme

    def _synced(self, f: FastLaw) -> FastLaw:
        """``f`` with this controller's period and velocity rate (the simulator sets them)."""
        if f.period != self.period:
            f.set_period(self.period)
        if f.velocity_rate != self.velocity_rate:
            f.set_velocity_rate(self.velocity_rate)
        return f

    @property
    def velocity_clips(self) -> int:
        """How many law evaluations had their path acceleration clipped by the velocity bound."""
        return sum(f.velocity_clips for f in (self._kernel, self._fast) if f)

    # ---- the continuous law ---------------------------------------------------------------
    def initial_state(self) -> np.ndarray:
        """z(t_0), shape (n_states,)."""
        return np.zeros(self.n_states)

    def law(
        self, t: float, q: np.ndarray, v: np.ndarray, z: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """(τ_cmd before saturation [N m], shape (n,); ż, shape (n_states,)) at time t [s],
        measured q [rad], q̇ [rad/s], internal state z: the scheme's kernel."""
        f = self._synced(self._kernel)
        self.last_empty = f.evaluate(t, _f64(q), _f64(v), _f64(z))
        return f.tc.copy(), f.zd.copy()

    @abstractmethod
    def reference(self, t: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The scheme's own reference (q_d, q̇_d), shape (m, n), for times t (m,), states z (m, k)."""

    def path_velocity(self, sigma: np.ndarray, sigma_d: np.ndarray) -> np.ndarray:
        """q̇_d = q_d′(σ) σ̇ [rad/s], shape (m, n), at path points σ with path velocities σ̇,
        shape (m,) each (a σ̇ on the line)."""
        if self.a is not None:
            return np.multiply.outer(sigma_d, self.a)
        sigma = np.atleast_1d(np.asarray(sigma, dtype=float))
        return self.path(sigma, 1) * np.asarray(sigma_d, dtype=float).reshape(-1, 1)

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
    def copy(self) -> Controller:
        """An independent controller of the same settings (plan, gains, model, limits, parts,
        arm bound, period, velocity rate), at z(t_0): what :func:`~timescale.sim.simulator.simulate`
        and :class:`~timescale.control.sampled.SampledController` drive, so that the controller
        they are given is left as it was. The settings are shared (none is changed by a run);
        the state, the last command and the kernel's arrays are its own."""
        new = copy.copy(self)
        new.last_command = self.last_command.copy()
        new._fast = None
        if self._kernel is not None:
            new._kernel = FastLaw(new, self._kernel.scheme)
        new.reset()
        return new

    def reset(self) -> None:
        """Forget the internal state and the clock: back to z(t_0)."""
        self._t = None
        self._z = self.initial_state()
        self.empty_count = 0
        if self._fast:
            self._fast.restart()

    @property
    def state(self) -> np.ndarray:
        """The internal state z at the last :meth:`torque` call, shape (n_states,)."""
        return self._z.copy()

    def fast(self) -> Any:
        """The kernel (:class:`timescale.control.kernels.FastLaw`) this controller's
        :meth:`torque` ticks and the simulator's compiled stages run, or None for a class with
        a law of its own. Built on the first call (compiled with Numba at its first tick)."""
        if self._kernel is None:
            return None
        if self._fast is None:
            self._fast = FastLaw(self, self._kernel.scheme)
        return self._synced(self._fast)

    def warm_up(self) -> None:
        """Compile (or load from Numba's cache) what :meth:`torque` runs, so that the first
        tick of a real-time loop is as fast as the others: two ticks of the controller's own
        kernel (its entry point made once, here), whose arrays (PJ, PS, ż: all a tick
        writes) are then put back as they were, bit for bit. The state is left as it was."""
        fast = self.fast()
        if fast is None:
            return
        # its own law, not a scratch FastLaw: the scratch's entry point was typed by Numba and
        # then the law's own again at its first tick (a retarget's warm-up on UR5: 0.31 →
        # 0.20 ms of CPU, and no typing left for the first tick)
        kept = [(x, x.copy()) for x in (fast.PJ, fast.PS, fast.zd)]
        z = self.initial_state()
        start = self.path.start
        fast.tick(z, 0.0, start, start * 0)
        fast.tick(z, 1e-3, start, start * 0)
        for now, before in kept:
            now[...] = before

    def torque(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """The saturated torque [N m] to apply from time t [s] on, for a sampled loop.

        The internal state is first advanced from the previous call to t with the previous
        measurement held (zero-order hold, :meth:`advance`), then the law is evaluated at
        (t, q, v): one call of the kernels' ``tick``.
        """
        q = _f64(q)
        v = _f64(v)
        fast = self.fast()
        if fast is None:  # a law of the class's own, no internal state
            self._t = t
            tau, _ = self.law(t, q, v, self._z)
            self.last_command = tau
            if self.last_empty:
                self.empty_count += 1
            return self.saturate(tau)
        if q.shape != (fast.n,) or v.shape != (fast.n,):
            raise SettingsError("q/v", [q.shape, v.shape], f"expected {fast.n} values each")
        fast.refresh(q, v, hold=True)  # k, h at the new measurement; the held one's kept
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
        """z(t1) from z(t0) with the measurement (q, q̇) of t0 held (the scheme's update over a
        sampled period; Dahl–Nielsen's RK4 substeps are at most ``max_step`` [s])."""
        if self._kernel is None:
            if self.n_states:
                raise NotImplementedError(f"{type(self).__name__} has a state and no advance")
            return np.array(z, dtype=float)
        f = self._synced(self._kernel)
        out, empty = f.advance(t0, t1, _f64(q), _f64(v), _f64(z), max_step)
        if f.scheme == DAHL_NIELSEN:
            self.last_empty = empty
        return out  # type: ignore[no-any-return]


def _f64(x: np.ndarray) -> np.ndarray:
    """x as a float64 C-contiguous array (itself where it is one already)."""
    if type(x) is not np.ndarray or x.dtype != _F64 or not x.flags.c_contiguous:
        return np.ascontiguousarray(x, dtype=float)
    return x


def describe(controller: Controller) -> dict[str, Any]:
    """The scheme name, gains and nominal model of a controller (for summaries)."""
    return {
        "scheme": controller.scheme,
        "model": controller.model.name,
        "gains": controller.gains.summary(),
    }
