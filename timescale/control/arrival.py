"""Arrival at the goal: friction compensation, integral action, damping and a braking law.

The paper's controller (28), (33)–(35) with the paper's nominal model stops short of the goal:
gravity g(q) is not in the feedforward (an offset of g/k_p, about 0.009 rad on the Appendix
arm), and even with ``diagonal+gravity`` Coulomb friction leaves a dead band of f_C/k_p
(0.0019 rad on joint 1). The paper's gains (37) damp the nominal loop m̂ s² + k_v s + k_p at
ζ = k_v / (2 sqrt(k_p m̂)) ≈ 0.06 on joint 1, so whatever error is left at the end of the
motion rings for seconds. And after t_f the time-scaling factor returns to 1 along the linear
loop (35), an exponential tail (a double pole at sqrt(k_pc) = 50 1/s) that keeps the reference
short of the goal long after the true arm could have arrived.

:class:`Arrival` is the option that addresses these (``None``: the paper's controller). Its
parts, each switchable, are built by :meth:`Arrival.build` as separate objects
(:class:`ArrivalPart`) that a controller holds as a tuple and calls through a small interface
— a feedforward term of h, a feedback term, an internal-state rate, a replacement of u of
eq. (35) — instead of flags tested inside its law. Friction compensation and damping are
terms every scheme's law has room for (tracking, Dahl–Nielsen, time scaling); the integral
state and the braking law are time scaling's only:

**friction** (default on) — viscous and Coulomb compensation from the controller's URDF model,

    f̂_i = b̂_i q̇_i + f̂_Ci φ_i,  φ_i = sgn(q̇_i)               if |q̇_i| > v_ε,
                                  φ_i = sat(e_pi / ε_f; −1, 1)  otherwise,

with e_p the position error of eq. (29). While the joint moves this is the URDF's f(q̇) of
eq. (1); at standstill, where sgn(q̇) is noise, it pushes towards the reference, so that any
feedback breaks the joint away and the Coulomb dead band shrinks from f_C/k_p to about ε_f
(default 1e-5 rad). (The sign of the position error, not of the feedback torque: at rest the
feedback may be holding a torque the model gets wrong, e.g. the integral term below holding a
wrong payload, and pushing with it would make the arm hunt.) f̂ joins h in the feedforward and in the c̈
bounds (31)–(32) like the nominal model's own friction term, which it replaces.
Near the goal f̂_C e_p/ε_f is a spring of stiffness f̂_C/ε_f; on a light joint (z1's wrist:
m̂ = 8e-4 kg m², f_C = 1 N m) it would ring at sqrt(f̂_C/(ε_f m̂)) ≈ 1.1e4 rad/s against the
sgn(q̇) of the true friction, a limit cycle of 5e-7 rad at 0.01 rad/s that never comes to
rest. So ε_f,i = max(ε_f, f̂_Ci/(m̂_i ω_f²)), ω_f = 2000 rad/s: the spring is no faster than
ω_f; and v_ε,i = max(v_ε, f̂_Ci/(m̂_i ω_f)): a joint slower than that is stopped by its Coulomb
friction within 1/ω_f, so the sign of its q̇ says nothing on the spring's time scale (and the
simulator's stick, sgn(q̇) switching from step to step, jitters q̇ by about f_C dt/M_ii, 0.1
rad/s on z1's wrist at dt = 1e-4 s). The paper's arm (at most 1.3e3 rad/s and 8.5e-3 rad/s),
UR5 and the Panda (no Coulomb friction) keep ε_f and v_ε.

**damping** (default on) — after t_f, k_v is raised to the critical damping of the nominal
loop, k_v,a = max(k_v, 2 ζ_a sqrt(k_p m̂)) with ζ_a = 1 (on ė_p, so a moving reference is
not braked). It changes nothing where the gains already are critically damped
(:meth:`Gains.from_bandwidth <timescale.control.base.Gains.from_bandwidth>`).

**integral** (default off) — integral action near the goal, ξ̇_i = e_pi and τ_I,i = k_Ii ξ_i
added to the feedback, with k_Ii = ρ k_v,a,i k_pi / m̂_i. The rule comes from the
Routh–Hurwitz condition of the nominal PID loop m̂ s³ + k_v s² + k_p s + k_I, stable iff
k_I < k_v k_p / m̂; for a critically damped PD (k_p = m̂ω², k_v = 2m̂ω) the default ρ = 0.1
puts the poles at −1.38ω and (−0.31 ± 0.22i)ω, well damped. Anti-windup: ξ integrates only
after t_f, while max_i |q_goal,i − q_i| ≤ the integral band (0.01 rad) and the arm has settled
(max_i |q̇_i| ≤ 0.01 rad/s, so transients are not integrated); a joint stops integrating while
its command is saturated in the direction e_pi pushes (conditional integration), and |τ_I,i| is
clamped to a fraction (0.5) of min(τ_i^max, −τ_i^min). ξ is part of the controller's internal
state z = (c, ċ, ξ_1, …, ξ_n). It is for persistent offsets the model does not know (a wrong
payload, friction the URDF gets wrong); with a right model it only adds a slow mode.

**terminal** (default on) — after t_f the plan holds s = s_f and the time-scaling factor alone
moves the reference, σ = c s_f: a rest-to-rest motion of the double integrator c̈ under the
bounds (31)–(32). The terminal law replaces u of eq. (35) by a braking-curve feedback on the
path left, D = s_f − σ. With A > 0 the braking path acceleration available now (from the
bounds, σ̈ = c̈ s + γ ∈ [c̈^min s + γ, c̈^max s + γ]: A = −(c̈^min s + γ) for D ≥ 0,
A = c̈^max s + γ for D < 0),

    σ̇*(D) = sgn(D) (sqrt(2 β A |D| + d²) − d),    d = β A / ω_0,
    σ̈*    = −g(D) σ̇*(D) + 2 ω_0 (σ̇*(D) − σ̇),      g(D) = dσ̇*/dD = β A / sqrt(2 β A |D| + d²),
    u     = (σ̈* − γ) / s,      c̈ = sat(u; c̈^min, c̈^max)   (eq. 34).

Along the curve σ̇ = σ̇*(D) the deceleration is g σ̇* ≤ β A, a fraction β (0.9) of what the
torque limits allow, so the reference brakes as late as the optimum would. Far from the goal
σ̇* grows as sqrt(2 β A |D|) (arrival in finite time instead of an exponential tail); near it
σ̇* ≈ ω_0 D and, after t_f (s = s_f, γ = 0, D = s_f (1 − c)), u ≈ ω_0² (1 − c) − 2 ω_0 ċ:
eq. (35) itself with k_pc = ω_0², k_vc = 2 ω_0, critically damped like the paper's choice
k_vc = 2 sqrt(k_pc). With ω_0 = sqrt(k_pc) = 50 the law is the paper's near the goal; the
default ω_0 = max(200 1/s, 100 / t_f) shortens the last tail fourfold on a plan of t_f ≥ 0.5 s
and keeps it within a few percent of t_f on a shorter one (the linear zone settles in about
4/ω_0: 20 ms at 200 1/s, which was 14 × the whole motion of finger_edu, t_f = 1.4 ms, and
10 % of so101's 0.2 s).

Before t_f, on the line, the terminal part also bounds c̈ by the **goal bound** (the kernels'
``goal_bound``): once the reference is past where the plan's last braking starts (s_b), its
speed stays under the plan's braking curve at the point it is at, σ̇ ≤ ṡ_p(σ), the viability
condition of the bound along a path (``profile_bound``). Eq. (35) pulls c back to 1 whatever
the plan's phase, so while the plan brakes and the torque interval holds c̈ up (the feedback
takes some of the braking torque), c rose above 1 and σ = c s ran past s_f as s reached it:
on the paper's arm, a 6 % motion whose goal needs 35 of joint 1's 45 N m to hold, c reached
1.107, σ went 0.15 rad past the goal and the arm was not back in the 1e-3 band 0.65 s after
t_f (3.3 × the optimum); with the bound σ stays at s_f (c ≤ 1 + 3e-7) and the arm is in the
band at 1.4 × the optimum. Along a path ``profile_bound`` already bounds the whole motion.

**online** (default off; a proposal) — the same braking law from t_0 on instead of eq. (35), so
c is free to exceed 1: the reference then runs as fast as the bounds (31)–(32) allow at every
instant rather than at the pace of the nominal plan, which matters where m̂ makes the plan
slower than the arm (UR5, the Panda).

The measurement the benchmark reports (the paper's law and this option side by side on the
paper's arm, UR5 and the Panda) is :mod:`timescale.studies.arrival`.

Where the terms are: every part's term is written once, in :mod:`timescale.control.kernels`
(compiled with Numba, plain Python without it); a part here holds its settings and packs them
into the kernel's arrays (:meth:`ArrivalPart.pack`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from timescale.exceptions import SettingsError

if TYPE_CHECKING:
    from timescale.control.base import Gains
    from timescale.model.robot import Robot
    from timescale.plan.base import Plan

#: the parts of the arrival option, in the order the CLI lists them
PARTS = ("friction", "damping", "integral", "terminal", "online")

#: the parts :class:`Arrival` enables by default (``--arrival`` without a value)
DEFAULT_PARTS = ("friction", "damping", "terminal")

#: a sampled controller integrates the braking law's free mode with RK4 substeps of at most
#: this [s] ...
BRAKING_STEP = 1e-4
#: ... and of at most this / its rate 2 ω_0 (well inside RK4's stability region)
BRAKING_STEP_RATE = 0.5


@dataclass(frozen=True)
class Arrival:
    """The arrival option of the time-scaling controller (see the module docstring).

    Attributes:
        friction: compensate the URDF's viscous and Coulomb friction, with standstill handling.
        damping: after t_f, raise k_v to at least ``damping_ratio`` times critical.
        integral: integral action near the goal, with anti-windup.
        terminal: the braking-curve law for c after t_f instead of eq. (35).
        online: the braking-curve law from t_0 on (c may exceed 1).
        friction_band: ε_f [rad], the position error below which the standstill Coulomb
            compensation is proportional instead of full.
        rest_velocity: v_ε [rad/s], below which a joint counts as at standstill.
        friction_omega: ω_f [rad/s]: on joint i, ε_f is raised to f̂_Ci / (m̂_i ω_f²) where
            the standstill compensation, a spring of stiffness f̂_Ci / ε_f, would otherwise be
            faster than ω_f on the joint's nominal inertia (a light wrist against its
            friction), and v_ε to f̂_Ci / (m̂_i ω_f).
        damping_ratio: ζ_a of the nominal loop m̂ s² + k_v s + k_p after t_f.
        integral_band: integrate only while max_i |q_goal,i − q_i| ≤ this [rad] ...
        integral_speed: ... and max_i |q̇_i| ≤ this [rad/s] (the arm has settled).
        integral_ratio: ρ in k_I = ρ k_v k_p / m̂ (Routh: stable for ρ < 1).
        integral_limit: |k_I ξ| ≤ this fraction of min(τ^max, −τ^min), per joint.
        terminal_omega: the floor of ω_0 [1/s], the braking law's linear zone ...
        terminal_periods: ... ω_0 = max(terminal_omega, terminal_periods / t_f).
        terminal_margin: β, the fraction of the available braking acceleration used.
    """

    friction: bool = True
    damping: bool = True
    integral: bool = False
    terminal: bool = True
    online: bool = False
    friction_band: float = 1e-5
    rest_velocity: float = 1e-2
    friction_omega: float = 2000.0
    damping_ratio: float = 1.0
    integral_band: float = 1e-2
    integral_speed: float = 1e-2
    integral_ratio: float = 0.1
    integral_limit: float = 0.5
    terminal_omega: float = 200.0
    terminal_margin: float = 0.9
    terminal_periods: float = 100.0

    def __post_init__(self) -> None:
        for name in (
            "friction_band",
            "rest_velocity",
            "friction_omega",
            "damping_ratio",
            "integral_band",
            "integral_speed",
            "terminal_omega",
            "terminal_periods",
        ):
            val = getattr(self, name)
            if not (isinstance(val, int | float) and math.isfinite(val) and val > 0):
                raise SettingsError(f"arrival {name}", val, "must be positive and finite")
        for name in ("integral_ratio", "integral_limit", "terminal_margin"):
            val = getattr(self, name)
            if not (isinstance(val, int | float) and math.isfinite(val) and 0 < val <= 1):
                raise SettingsError(f"arrival {name}", val, "must be in (0, 1]")

    @classmethod
    def only(cls, *parts: str, **settings: float) -> Arrival:
        """The option with exactly ``parts`` enabled, e.g. ``Arrival.only("friction")``."""
        for p in parts:
            if p not in PARTS:
                raise SettingsError("arrival part", p, "expected one of " + ", ".join(PARTS))
        flags: dict[str, Any] = {p: p in parts for p in PARTS}
        return cls(**flags, **settings)  # type: ignore[arg-type]

    @property
    def parts(self) -> tuple[str, ...]:
        """The enabled parts, e.g. ('friction', 'damping', 'terminal')."""
        return tuple(p for p in PARTS if getattr(self, p))

    def summary(self) -> dict[str, Any]:
        """JSON-serialisable settings."""
        return {
            "parts": list(self.parts),
            "friction_band": self.friction_band,
            "rest_velocity": self.rest_velocity,
            "friction_omega": self.friction_omega,
            "damping_ratio": self.damping_ratio,
            "integral_band": self.integral_band,
            "integral_speed": self.integral_speed,
            "integral_ratio": self.integral_ratio,
            "integral_limit": self.integral_limit,
            "terminal_omega": self.terminal_omega,
            "terminal_margin": self.terminal_margin,
            "terminal_periods": self.terminal_periods,
        }

    def terminal_omega_for(self, t_final: float) -> float:
        """ω_0 [1/s] of the braking law on a plan of duration ``t_final`` [s]."""
        if math.isfinite(t_final) and t_final > 0:
            return max(self.terminal_omega, self.terminal_periods / t_final)
        return self.terminal_omega

    def build(
        self,
        plan: Plan,
        m_hat: np.ndarray,
        gains: Gains,
        robot: Robot,
        torque_min: np.ndarray,
        torque_max: np.ndarray,
    ) -> tuple[ArrivalPart, ...]:
        """The runtime parts for one controller, in the order of :data:`PARTS`; ``robot`` is
        the controller's URDF model. The braking law is one part whether ``terminal``,
        ``online`` or both are enabled (``online`` steers from t_0, ``terminal`` after t_f)."""
        n = plan.path.n
        g = gains.broadcast(n)
        m = np.asarray(m_hat, dtype=float)
        damping = (
            np.maximum(0.0, 2.0 * self.damping_ratio * np.sqrt(g.kp * m) - g.kv)
            if self.damping
            else np.zeros(n)
        )
        parts: list[ArrivalPart] = []
        if self.friction:
            parts.append(
                FrictionCompensation(
                    robot.viscous,
                    robot.coulomb,
                    np.maximum(self.friction_band, robot.coulomb / (m * self.friction_omega**2)),
                    np.maximum(self.rest_velocity, robot.coulomb / (m * self.friction_omega)),
                )
            )
        if self.damping:
            parts.append(ExtraDamping(damping, plan.duration))
        if self.integral:
            parts.append(
                IntegralAction(
                    self,
                    plan,
                    m,
                    g.kp,
                    g.kv + damping,
                    np.asarray(torque_min, dtype=float),
                    np.asarray(torque_max, dtype=float),
                )
            )
        if self.terminal or self.online:
            parts.append(
                BrakingLaw(
                    plan.path.sf,
                    plan.duration,
                    self.terminal_omega_for(plan.duration),
                    self.terminal_margin,
                    from_start=self.online,
                )
            )
        return tuple(parts)


def parse_arrival(text: str | None) -> Arrival | None:
    """CLI text -> option. None, 'off' or 'none' -> None (the paper's controller); 'default' or
    'on' -> :data:`DEFAULT_PARTS`; 'all' -> every part but 'online'; otherwise a comma list of
    :data:`PARTS`, e.g. 'friction,integral'."""
    if text is None:
        return None
    text = text.strip()
    if text in ("off", "none"):
        return None
    if text in ("", "default", "on"):
        return Arrival()
    if text == "all":
        return Arrival(integral=True)
    parts = [p.strip() for p in text.split(",") if p.strip()]
    for p in parts:
        if p not in PARTS:
            raise SettingsError(
                "--arrival", p, "expected default, all, off or a list of " + ", ".join(PARTS)
            )
    return Arrival.only(*parts)


class ArrivalPart:
    """One concern of the arrival stage: a term of the compiled law, with its own numbers.

    A controller holds its parts as a tuple; each part writes its parameters into the kernel's
    arrays (:meth:`pack`, the rows and slots of :mod:`timescale.control.kernels`), where the
    law adds its term (the kernels' ``with_parts``, ``integral_rate``, ``braking_u``):

    - a feedforward term of h (friction compensation), so it also enters the c̈ (σ̈) bounds
      (31)–(32), like the model's own gravity and friction;
    - a feedback term added to k_v ė_p + k_p e_p (damping after t_f, integral action);
    - an internal state of the part (:attr:`n_states`: integral action's ξ, a slice of the
      controller's z after the scheme's own);
    - a replacement of u of eq. (35) (:attr:`steers`: the braking law; at most one part).

    The stateless parts apply to every scheme; a part with a state or one that steers, to the
    time-scaling scheme only. Each kind of part may appear once in a controller.
    """

    #: the name of the part (one of :data:`PARTS`, "braking" for terminal/online)
    name: str = ""
    #: size of the part's internal state
    n_states: int = 0
    #: whether the part replaces u of eq. (35) by its own c̈ law (time scaling only)
    steers: bool = False
    #: the fastest rate [1/s] of the c̈ law it steers with (0: it does not steer); a sampled
    #: controller's substeps resolve it
    steer_rate: float = 0.0

    @property
    def substep(self) -> float:
        """The longest RK4 substep [s] a sampled controller takes of the c̈ law the part
        steers with: min(BRAKING_STEP, BRAKING_STEP_RATE / steer_rate)."""
        rate = self.steer_rate
        return min(BRAKING_STEP, BRAKING_STEP_RATE / rate) if rate > 0 else BRAKING_STEP

    def pack(self, PJ: np.ndarray, PS: np.ndarray) -> None:
        """Write the part's numbers into the kernel's per-joint rows ``PJ`` and scalar slots
        ``PS`` (:class:`timescale.control.kernels.FastLaw`)."""
        from timescale.exceptions import SettingsError

        raise SettingsError("arrival", self.name, "has no term in the compiled laws (no pack)")


def _row(x: float | np.ndarray, n: int) -> np.ndarray:
    return np.broadcast_to(np.asarray(x, dtype=float), (n,))


class FrictionCompensation(ArrivalPart):
    """The URDF's viscous and Coulomb friction as feedforward, with standstill handling:
    f̂ = b̂ q̇ + f̂_C φ, φ = sgn(q̇) moving, sat(e_p/ε_f; −1, 1) at standstill (module docstring;
    the term is the kernels' ``friction_term``).

    Args:
        viscous, coulomb: b̂ [N m s/rad], f̂_C [N m] of the controller's model, shape (n,).
        band: ε_f [rad]; rest_velocity: v_ε [rad/s]; each a scalar or shape (n,).
    """

    name = "friction"

    def __init__(
        self,
        viscous: np.ndarray,
        coulomb: np.ndarray,
        band: float | np.ndarray,
        rest_velocity: float | np.ndarray,
    ) -> None:
        self.viscous = np.asarray(viscous, dtype=float).copy()
        self.coulomb = np.broadcast_to(np.asarray(coulomb, dtype=float), self.viscous.shape).copy()
        self.band = band
        self.rest_velocity = rest_velocity

    def pack(self, PJ: np.ndarray, PS: np.ndarray) -> None:
        import timescale.control.kernels as K

        n = PJ.shape[1]
        PS[K.S_FRIC] = 1.0
        PJ[K.J_FV] = self.viscous
        PJ[K.J_FC] = self.coulomb
        PJ[K.J_FBAND] = _row(self.band, n)
        PJ[K.J_FREST] = _row(self.rest_velocity, n)


class ExtraDamping(ArrivalPart):
    """After t_f, k_v raised to k_v,a = max(k_v, 2 ζ_a sqrt(k_p m̂)): the torque (k_v,a − k_v) ė_p.

    Args:
        extra: k_v,a − k_v ≥ 0 [N m s/rad], shape (n,); t_final: t_f [s].
    """

    name = "damping"

    def __init__(self, extra: np.ndarray, t_final: float) -> None:
        self.extra = np.asarray(extra, dtype=float).copy()
        self.t_final = t_final

    def pack(self, PJ: np.ndarray, PS: np.ndarray) -> None:
        import timescale.control.kernels as K

        PS[K.S_DAMP] = 1.0
        PS[K.S_DTF] = self.t_final
        PJ[K.J_DX] = self.extra


class IntegralAction(ArrivalPart):
    """Integral action near the goal with anti-windup: τ_I = k_I ∘ ξ, ξ̇ = e_p once settled near
    the goal after t_f (module docstring; the kernels' ``integral_rate``); its state is ξ,
    shape (n,). The torque limits of its conditional integration are the controller's.

    Args:
        option: the band, speed, ratio and limit settings.
        plan: t_f and the goal.
        m_hat: m̂, shape (n,); kp, kv_after: k_p and k_v,a (the damping after t_f), shape (n,).
        torque_min, torque_max: τ^min, τ^max [N m], shape (n,).
    """

    name = "integral"

    def __init__(
        self,
        option: Arrival,
        plan: Plan,
        m_hat: np.ndarray,
        kp: np.ndarray,
        kv_after: np.ndarray,
        torque_min: np.ndarray,
        torque_max: np.ndarray,
    ) -> None:
        self.n_states = plan.path.n
        self.goal = plan.path.goal.copy()
        self.t_final = plan.duration
        self.band = option.integral_band
        self.speed = option.integral_speed
        #: k_I = ρ k_v,a k_p / m̂ [N m/(rad s)], shape (n,)
        self.ki = option.integral_ratio * kv_after * kp / m_hat
        #: |ξ_i| ≤ xi_max_i [rad s] so that |k_I ξ| ≤ integral_limit · min(τ^max, −τ^min)
        self.xi_max = option.integral_limit * np.minimum(torque_max, -torque_min) / self.ki

    def pack(self, PJ: np.ndarray, PS: np.ndarray) -> None:
        import timescale.control.kernels as K

        PS[K.S_INT] = 1.0
        PS[K.S_ITF] = self.t_final
        PS[K.S_IBAND] = self.band
        PS[K.S_ISPEED] = self.speed
        PJ[K.J_KI] = self.ki
        PJ[K.J_XIMAX] = self.xi_max
        PJ[K.J_GOAL] = self.goal


class BrakingLaw(ArrivalPart):
    """The braking-curve law for c (module docstring, **terminal** and **online**): after t_f,
    or from t_0 on with ``from_start``, it replaces u of eq. (35) (the kernels'
    ``braking_accel``, ``braking_u``, ``braking_flow``).

    Args:
        sf: s_f of the path; t_final: t_f [s]; omega: ω_0 [1/s]; margin: β in (0, 1].
    """

    name = "braking"
    steers = True

    def __init__(
        self, sf: float, t_final: float, omega: float, margin: float, from_start: bool = False
    ) -> None:
        self.sf = sf
        self.t_final = t_final
        self.omega = omega
        self.margin = margin
        self.from_start = from_start
        self.steer_rate = 2.0 * omega  # the linear zone's u ≈ ω_0² (1 − c) − 2 ω_0 ċ

    def pack(self, PJ: np.ndarray, PS: np.ndarray) -> None:
        import timescale.control.kernels as K

        PS[K.S_BRAKE] = 1.0
        PS[K.S_BSF], PS[K.S_BTF] = self.sf, self.t_final
        PS[K.S_BW0], PS[K.S_BBETA] = self.omega, self.margin
        PS[K.S_BFROM] = 1.0 if self.from_start else 0.0
        PS[K.S_BSTEP] = self.substep

    def _slots(self) -> np.ndarray:
        import timescale.control.kernels as K

        PS = np.zeros(K.S_SIZE)
        self.pack(np.zeros((K.J_ROWS, 0)), PS)
        return PS

    def path_accel(self, sigma: float, sigma_d: float, brake: float) -> float:
        """σ̈* [1/s^2 in s-units] of the braking law at (σ, σ̇) with braking acceleration
        ``brake`` = A (the kernels' ``braking_path_accel``)."""
        import timescale.control.kernels as K

        return float(K.braking_path_accel(self._slots(), sigma, sigma_d, brake))

    def u(self, c: float, cd: float, s: float, sd: float, sdd: float, brake: float) -> float:
        """u = (σ̈* − γ)/s [1/s^2] of the braking law at (c, ċ), plan sample (s, ṡ, s̈) and
        braking acceleration A = ``brake`` (the kernels' ``braking_u``)."""
        import timescale.control.kernels as K

        return float(K.braking_u(self._slots(), c, cd, s, sd, sdd, brake))
