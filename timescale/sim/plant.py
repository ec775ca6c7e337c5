"""The plant: the true arm the simulator integrates (dynamics + friction), behind one interface.

Every plant advances the integrated state ``x = (q, q̇, z)`` — joint positions and velocities of
the ``n`` controlled joints, then whatever else is integrated with them (the controller's
internal state in continuous mode, nothing in sampled mode) — by one step::

    x_next = plant.advance(t, x, h, inputs)        # inputs(t, x) -> (τ [N m], ż)

and, for a held torque, ``q, v = plant.step(q, v, tau, dt)``. Two plants:

- :class:`PinocchioPlant` (``"pinocchio"``, the default): eq. (1) on Pinocchio's ABA/CRBA with
  the URDF friction f_i = b_i q̇_i + f_Ci sgn(q̇_i), fixed-step RK4. Coulomb friction is a
  *stick–slip* model with event location (``friction="stick_slip"``, see below);
  ``friction="sign"`` is the former model (sgn(q̇) evaluated at every RK4 stage).
- :class:`timescale.sim.mujoco_plant.MujocoPlant` (``"mujoco"``, the optional extra
  ``timescale[mujoco]``): the URDF compiled by MuJoCo, stepped by MuJoCo, for a held torque
  only (sampled control).

Stick–slip (``friction="stick_slip"``)
--------------------------------------
Each joint with f_C > 0 is, over an integration step, in one *mode*: slipping with a fixed sign
s_j = ±1 (friction b_j q̇_j + f_Cj s_j, smooth), or stuck (q̇_j ≡ 0, q̈_j ≡ 0, its friction
torque λ_j the constraint force that holds it). Within a mode the dynamics are smooth and RK4
keeps its fourth order. A mode holds while its *guard* holds: s_j q̇_j > 0 for a slipping joint,
|λ_j| ≤ f_Cj for a stuck one. When a guard fails at the end of a step, the instant it failed is
located by bisection on the step length (RK4 re-run from the step's start, to
:data:`EVENT_TOL` [s]); the state is taken just past it, the velocity of a joint that reached
zero is set to exactly 0, the mode is chosen anew there and the rest of the step is integrated.

Choosing the mode at a state where some joints C have q̇_j = 0 is the constrained dynamics
M(q) q̈ + h(q, q̇) = τ − f, with, for j ∈ C, either q̈_j = 0 and |f_j| ≤ f_Cj (stuck) or
f_j = f_Cj sgn(q̈_j) (slipping away from rest). These are the optimality conditions of the
strictly convex problem min_a ½ aᵀ M a − rᵀ a + Σ_{j∈C} f_Cj |a_j| (r = τ − h − f of the other
joints; M is positive definite), so the mode is unique. :meth:`PinocchioPlant.mode` finds it by
an active-set loop — stick every j ∈ C; release the joint whose |λ_j| / f_Cj exceeds 1 most, in
the direction of λ_j; re-stick a released joint that would accelerate against its sign; repeat
— with an enumeration of the 3^|C| sign patterns as a fallback should the loop cycle.

Static and kinetic Coulomb levels are both f_C (eq. (1) has one f_C); a stuck joint's viscous
term is zero (q̇_j = 0). A joint without Coulomb friction has no modes and no guard.
"""

from __future__ import annotations

import bisect
import itertools
import math
from collections.abc import Callable
from typing import Any, ClassVar, Protocol

import numpy as np
import pinocchio as pin

from timescale.exceptions import SettingsError
from timescale.model.robot import Robot

#: Inputs of a step: ``inputs(t, x) -> (τ [N m] shape (n,), ż shape (x.size − 2n,))``.
Inputs = Callable[[float, np.ndarray], tuple[np.ndarray, np.ndarray]]

#: the names :func:`make_plant` accepts
PLANTS = ("pinocchio", "mujoco")

#: friction models of :class:`PinocchioPlant`
FRICTION_MODELS = ("stick_slip", "sign")

#: an event (a velocity reaching zero, a stuck joint's friction leaving ±f_C) is located to this
#: many seconds; a velocity error a·EVENT_TOL (≤ 1e-10 rad/s for |q̈| ≤ 1e3 rad/s²) follows
EVENT_TOL = 1e-13

#: at most this many events are handled inside one step; past them the step is finished in the
#: last mode without guards (never seen on the arms of the tests; counted in ``unresolved``)
MAX_EVENTS = 32

_EMPTY = np.zeros(0)

#: compiled trial steps of :meth:`PinocchioPlant.advance` in a mode where every joint with
#: Coulomb friction slips: ``slip(t, x, τ(t), sign, k1)`` [s, state, N m, ±1/0 shape (n,),
#: ẋ(t) shape x] -> ``trial(h) -> (x(t + h) by one RK4 step of h [s], guards hold there)``,
#: bit for bit :meth:`PinocchioPlant._rk4` and :meth:`PinocchioPlant._holds` in that mode
SlipTrial = Callable[
    [float, np.ndarray, np.ndarray, np.ndarray, np.ndarray],
    Callable[[float], tuple[np.ndarray, bool]],
]


class Plant(Protocol):
    """What the simulator needs of a plant."""

    name: ClassVar[str]  #: "pinocchio", "mujoco"
    robot: Robot
    n: int
    #: True: :meth:`advance` evaluates ``inputs`` at every stage (the continuous control law);
    #: False: it holds ``inputs(t, x)`` over the step (sampled control only)
    continuous: ClassVar[bool]

    def advance(
        self,
        t: float,
        x: np.ndarray,
        h: float,
        inputs: Inputs,
        first: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> np.ndarray:
        """x at t + h from x at t [s]; ``first`` = ``inputs(t, x)`` if already evaluated."""
        ...

    def step(
        self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, dt: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """(q, q̇) after ``dt`` [s] under the held torque ``tau`` [N m]."""
        ...

    def summary(self) -> dict[str, Any]:
        """JSON-serialisable settings: engine, friction model, integrator."""
        ...


def make_plant(robot: Robot, plant: str | Plant = "pinocchio") -> Plant:
    """The plant named ``plant`` ("pinocchio" or "mujoco") for ``robot``, or ``plant`` itself.

    Raises:
        SettingsError: an unknown name, or "mujoco" without MuJoCo installed (the message names
            the extra ``timescale[mujoco]``).
    """
    if not isinstance(plant, str):
        return plant
    if plant == "pinocchio":
        return PinocchioPlant(robot)  # type: ignore[return-value]  # ClassVar name/continuous
    if plant == "mujoco":
        try:
            import mujoco  # noqa: F401
        except ImportError:
            raise SettingsError(
                "plant", plant, "needs MuJoCo: pip install 'timescale[mujoco]'"
            ) from None
        from timescale.sim.mujoco_plant import MujocoPlant

        return MujocoPlant(robot)
    raise SettingsError("plant", plant, "expected one of " + ", ".join(PLANTS))


#: up to this many joints the friction of :func:`plant_dynamics` is computed on Python floats
_SMALL = 8


def plant_dynamics(robot: Robot) -> Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]:
    """q̈ = f(q, q̇, τ) of eq. (1) [rad/s^2], shape (n,), with f_C sgn(q̇) as a function.

    Pinocchio's ABA on ``robot.model`` with the URDF friction b q̇ + f_C sgn(q̇) taken off τ
    (the ``"sign"`` friction model: at q̇_j = 0 the Coulomb term is 0). The function keeps its
    own Pinocchio Data alive and leaves out the friction terms that are zero for this robot,
    so it costs little more than one bare ``pinocchio.aba`` call.
    """
    model, data = robot.model, robot.model.createData()
    aba, sign, array = pin.aba, np.sign, np.array
    b, fc = robot.viscous.copy(), robot.coulomb.copy()
    if np.any(b != 0) and np.any(fc != 0):
        if robot.n > _SMALL:
            return lambda q, v, tau: aba(model, data, q, v, tau - (b * v + fc * sign(v)))
        # few joints: the same arithmetic on Python floats beats five small numpy operations
        coef = list(zip(b.tolist(), fc.tolist(), strict=True))

        def small(q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
            f = [
                ti - (bi * vi + fi * ((vi > 0.0) - (vi < 0.0)))
                for ti, vi, (bi, fi) in zip(tau.tolist(), v.tolist(), coef, strict=True)
            ]
            return aba(model, data, q, v, array(f))

        return small
    if np.any(b != 0):
        return lambda q, v, tau: aba(model, data, q, v, tau - b * v)
    if np.any(fc != 0):
        return lambda q, v, tau: aba(model, data, q, v, tau - fc * sign(v))
    return lambda q, v, tau: aba(model, data, q, v, tau)


#: counters a plant may keep of its steps (restored when a step is redone in pieces)
PLANT_COUNTERS = ("events", "unresolved")

#: the system's input a plant integrates: (t, x) -> (τ applied, ż of the controller)
Flow = Callable[[float, np.ndarray], tuple[np.ndarray, np.ndarray]]


def plan_jumps(controller: Any) -> list[float]:
    """The times t > 0 [s] where the controller's plan's s̈ jumps (sorted), where a velocity
    bound on its reference may act (finite ``sd_max``); [] otherwise."""
    if not math.isfinite(getattr(controller, "sd_max", math.inf)):
        return []
    return sorted(b for b in getattr(controller.plan, "breakpoints", ()) if b > 0)


def jumps_in(jumps: list[float], t: float, h: float) -> list[float]:
    """The jumps strictly inside the step (t, t + h) (the optimum has one at every node)."""
    return jumps[bisect.bisect_right(jumps, t) : bisect.bisect_left(jumps, t + h)]


def split_advance(
    plant: Plant,
    flow: Flow,
    t: float,
    x: np.ndarray,
    first: tuple[np.ndarray, np.ndarray] | None,
    t_end: float,
    jumps: list[float],
) -> np.ndarray:
    """x(t_end) by plant steps over [t, b_1], [b_1⁺, b_2], …, [b_m⁺, t_end] that end on the jumps
    b_j of the plan's s̈ (each piece's stages see one side of a jump only: the plans give the
    left side at b_j, the right side from the next float after b_j on)."""
    a = t
    for b in [*jumps, t_end]:
        if b > a:
            x = plant.advance(a, x, b - a, flow, first)
        first = None
        if b < t_end:
            a = math.nextafter(b, math.inf)
    return x


def advance_across(
    plant: Plant,
    controller: Any,
    flow: Flow,
    t: float,
    x: np.ndarray,
    h: float,
    first: tuple[np.ndarray, np.ndarray] | None,
    jumps: list[float],
    clips: int,
) -> np.ndarray:
    """x(t + h) for a continuous step that crosses the plan's s̈ jumps ``jumps`` (in (t, t+h)).

    A RK4 step across a jump is first-order accurate only. Where the time-scaling reference's
    velocity bound acted during the step (``controller.velocity_clips`` moved on from
    ``clips``, its count at the start of the step, the evaluation at t included), the step is
    redone in pieces that end on the jumps (:func:`split_advance`); otherwise it is kept, so
    runs that never touch a velocity limit are bit for bit a plain RK4 run.
    """
    counts = {c: getattr(plant, c) for c in PLANT_COUNTERS if hasattr(plant, c)}
    x_next = plant.advance(t, x, h, flow, first)
    if getattr(controller, "velocity_clips", clips) != clips:
        for c, value in counts.items():
            setattr(plant, c, value)
        x_next = split_advance(plant, flow, t, x, first, t + h, jumps)
    return x_next


class HeldTorque:
    """``inputs`` of a step under a torque held constant (zero-order hold, nothing else)."""

    def __init__(self, tau: np.ndarray) -> None:
        self.value = (np.asarray(tau, dtype=float), _EMPTY)

    def __call__(self, t: float, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.value


class PinocchioPlant:
    """eq. (1) on Pinocchio with the URDF friction; RK4, stick–slip friction (module docstring).

    Args:
        robot: the true arm (its model, viscous b and Coulomb f_C).
        friction: ``"stick_slip"`` (default) or ``"sign"`` (f_C sgn(q̇) at every RK4 stage,
            the model before stick–slip: at rest it chatters and creeps).

    Attributes:
        events: how many events were located (diagnostics).
        unresolved: steps that hit :data:`MAX_EVENTS` (finished without guards).
    """

    name: ClassVar[str] = "pinocchio"
    continuous: ClassVar[bool] = True

    def __init__(self, robot: Robot, friction: str = "stick_slip") -> None:
        if friction not in FRICTION_MODELS:
            raise SettingsError("friction", friction, "expected " + " or ".join(FRICTION_MODELS))
        self.robot = robot
        self.n = robot.n
        self.friction = friction
        self.model = robot.model
        self.data = robot.model.createData()
        self.b = robot.viscous.astype(float).copy()
        self.fc = robot.coulomb.astype(float).copy()
        self.coulomb = self.fc > 0.0  #: joints with a Coulomb term (the others have no modes)
        self._any_coulomb = bool(np.any(self.coulomb))
        self._sign_accel = plant_dynamics(robot)
        self._lower = np.tril_indices(self.n, -1)
        self._cached_key: tuple[bytes, bytes] | None = None
        self._cached = (np.zeros((self.n, self.n)), np.zeros(self.n))
        self.events = 0
        self.unresolved = 0

    def summary(self) -> dict[str, Any]:
        """Engine, friction model and integrator, for the run's summary."""
        return {
            "name": self.name,
            "friction": self.friction,
            "integrator": "RK4"
            + (f", events located to {EVENT_TOL:g} s" if self.friction == "stick_slip" else ""),
        }

    # ---- dynamics in a mode --------------------------------------------------------------
    def _mass_bias(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """M(q) (symmetric; CRBA fills the upper triangle) and h = C q̇ + g, by Pinocchio."""
        key = (q.tobytes(), v.tobytes())
        if key == self._cached_key:  # a stuck arm: every stage has the same q and q̇ = 0
            return self._cached
        M = pin.crba(self.model, self.data, q).copy()
        M[self._lower] = M.T[self._lower]
        h = pin.nonLinearEffects(self.model, self.data, q, v).copy()
        self._cached_key, self._cached = key, (M, h)
        return M, h

    def accel(
        self,
        q: np.ndarray,
        v: np.ndarray,
        tau: np.ndarray,
        sign: np.ndarray,
        stuck: np.ndarray | None,
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """(q̈ [rad/s²], λ [N m] of the stuck joints or None) in the mode (sign, stuck).

        ``sign``: s_j of the slipping joints (0 for stuck joints and joints without Coulomb
        friction), shape (n,); ``stuck``: boolean mask, shape (n,), or None for none.
        """
        if stuck is None:
            return pin.aba(self.model, self.data, q, v, tau - (self.b * v + self.fc * sign)), None
        M, h = self._mass_bias(q, v)
        r = tau - h - self.b * v - self.fc * sign
        a, lam = _constrained(M, r, stuck)
        return a, lam[stuck]

    def mode(
        self, q: np.ndarray, v: np.ndarray, tau: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """The friction mode (sign, stuck) at (q, q̇) under τ: see the module docstring."""
        sign = np.sign(v) * self.coulomb
        cand = self.coulomb & (v == 0.0)
        if not cand.any():
            return sign, None
        M, h = self._mass_bias(q, v)
        r = tau - h - self.b * v - self.fc * sign  # candidates have v = 0, sign = 0
        stuck = cand.copy()
        s = np.zeros(self.n)
        k = int(cand.sum())
        for _ in range(4 * k + 4):
            a, lam = _constrained(M, r - self.fc * s, stuck)
            with np.errstate(over="ignore"):  # |λ| ≫ f_C (random arms) is inf: released alike
                over = np.where(stuck, np.abs(lam) / np.where(self.fc > 0, self.fc, 1.0), 0.0)
            against = cand & ~stuck & (s * a <= 0.0)
            if against.any():  # released, but would move against its sign: hold it again
                stuck |= against
                s[against] = 0.0
                continue
            if over.max() <= 1.0:
                return sign + s, (stuck if stuck.any() else None)
            j = int(np.argmax(over))
            stuck[j] = False
            s[j] = math.copysign(1.0, lam[j])
        return self._enumerate(M, r, cand, sign)

    def _enumerate(
        self, M: np.ndarray, r: np.ndarray, cand: np.ndarray, sign: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """The consistent pattern among all 3^|C| (the active-set loop cycled)."""
        idx = np.flatnonzero(cand)
        best, best_cost = None, math.inf
        for pattern in itertools.product((0.0, 1.0, -1.0), repeat=idx.size):
            s = np.zeros(self.n)
            s[idx] = pattern
            stuck = cand & (s == 0.0)
            a, lam = _constrained(M, r - self.fc * s, stuck)
            # the convex objective ½ aᵀ M a − rᵀ a + Σ f_C |a_j| is least at the solution
            cost = 0.5 * a @ M @ a - r @ a + float(np.sum(self.fc[idx] * np.abs(a[idx])))
            ok = np.all(np.abs(lam[stuck]) <= self.fc[stuck] * (1 + 1e-12)) and np.all(
                s[idx] * a[idx] >= 0.0
            )
            if ok and cost < best_cost:
                best, best_cost = s, cost
        s = np.zeros(self.n) if best is None else best
        stuck = cand & (s == 0.0)
        return sign + s, (stuck if stuck.any() else None)

    # ---- integration ---------------------------------------------------------------------
    def step(
        self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, dt: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """(q, q̇) after ``dt`` [s] under the held torque ``tau`` [N m], shape (n,) each."""
        x = np.concatenate((q, v))
        held = HeldTorque(tau)
        x = self.advance(0.0, x, dt, held, held.value)
        return x[: self.n].copy(), x[self.n :].copy()

    def advance(
        self,
        t: float,
        x: np.ndarray,
        h: float,
        inputs: Inputs,
        first: tuple[np.ndarray, np.ndarray] | None = None,
        slip: SlipTrial | None = None,
    ) -> np.ndarray:
        """One RK4 step of ``h`` [s] of x = (q, q̇, z) from t [s], events located inside it.

        ``slip``: the trial steps in a mode where every joint slips taken by compiled stages
        (:data:`SlipTrial`, the lean loop's; the same arithmetic, so the same bits); None: by
        :meth:`_rk4` and :meth:`_holds`. Each located event costs ≈ log2(h / EVENT_TOL) ≈ 30
        trials, which is why the lean loop passes its compiled ones.
        """
        if self.friction == "sign" or not self._any_coulomb:
            return self._rk4_sign(t, x, h, inputs, first)
        n = self.n
        for _ in range(MAX_EVENTS):
            tau0, zd0 = inputs(t, x) if first is None else first
            sign, stuck = self.mode(x[:n], x[n : 2 * n], tau0)
            d = self._flow(sign, stuck)
            k1 = d(x, tau0, zd0)
            if stuck is None and slip is not None:
                trial = slip(t, x, tau0, sign, k1)
            else:
                trial = self._trial(t, x, inputs, d, sign, stuck, k1)
            x1, ok = trial(h)
            if ok:
                return x1
            # the guard failed inside the step: bisect for the first instant it fails
            self.events += 1
            lo, hi, x_hi = 0.0, h, x1
            while hi - lo > EVENT_TOL:
                mid = 0.5 * (lo + hi)
                xm, ok = trial(mid)
                if ok:
                    lo = mid
                else:
                    hi, x_hi = mid, xm
            x_hi = x_hi.copy()
            v_hi = x_hi[n : 2 * n]
            crossed = (sign != 0.0) & (sign * v_hi <= 0.0)
            v_hi[crossed] = 0.0  # the velocity reached zero: exactly zero from here
            t, h, x, first = t + hi, h - hi, x_hi, None
            if h <= EVENT_TOL:
                return x
        self.unresolved += 1
        tau0, zd0 = inputs(t, x)
        sign, stuck = self.mode(x[:n], x[n : 2 * n], tau0)
        d = self._flow(sign, stuck)
        return self._rk4(t, x, h, inputs, d, stuck, d(x, tau0, zd0))

    def _trial(
        self,
        t: float,
        x: np.ndarray,
        inputs: Inputs,
        d: Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray],
        sign: np.ndarray,
        stuck: np.ndarray | None,
        k1: np.ndarray,
    ) -> Callable[[float], tuple[np.ndarray, bool]]:
        """The trial step of :meth:`advance` from (t, x) in the mode (sign, stuck): step length
        h [s] -> (x(t + h) by :meth:`_rk4`, whether the mode's guards hold there)."""

        def trial(h: float) -> tuple[np.ndarray, bool]:
            x1 = self._rk4(t, x, h, inputs, d, stuck, k1)
            return x1, self._holds(t + h, x1, inputs, sign, stuck)

        return trial

    def _flow(
        self, sign: np.ndarray, stuck: np.ndarray | None
    ) -> Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]:
        """ẋ = (q̇, q̈, ż) as a function of (x, τ, ż) in the mode (sign, stuck)."""
        n, n2, cat = self.n, 2 * self.n, np.concatenate
        if stuck is None:
            model, data, aba, b = self.model, self.data, pin.aba, self.b
            off = self.fc * sign

            def slipping(x: np.ndarray, tau: np.ndarray, zd: np.ndarray) -> np.ndarray:
                v = x[n:n2]
                return cat((v, aba(model, data, x[:n], v, tau - (b * v + off)), zd))

            return slipping

        if stuck.all():  # q̇ = q̈ = 0: nothing to compute for the arm
            rest = np.zeros(n2)

            def all_stuck(x: np.ndarray, tau: np.ndarray, zd: np.ndarray) -> np.ndarray:
                return cat((rest, zd))

            return all_stuck

        def some_stuck(x: np.ndarray, tau: np.ndarray, zd: np.ndarray) -> np.ndarray:
            v = x[n:n2]
            return cat((v, self.accel(x[:n], v, tau, sign, stuck)[0], zd))

        return some_stuck

    def _rk4(
        self,
        t: float,
        x: np.ndarray,
        h: float,
        inputs: Inputs,
        d: Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray],
        stuck: np.ndarray | None,
        k1: np.ndarray,
    ) -> np.ndarray:
        """Classical RK4 of ẋ = d(x, inputs(t, x)) in a fixed mode; k1 = ẋ(t, x) given."""
        hh = 0.5 * h
        xa = x + hh * k1
        k2 = d(xa, *inputs(t + hh, xa))
        xb = x + hh * k2
        k3 = d(xb, *inputs(t + hh, xb))
        xc = x + h * k3
        k4 = d(xc, *inputs(t + h, xc))
        out = x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        if stuck is not None:  # exact already (q̇ = q̈ = 0 at every stage); keep it bit-exact
            n = self.n
            out[:n][stuck] = x[:n][stuck]
            out[n : 2 * n][stuck] = 0.0
        return out

    def _holds(
        self,
        t: float,
        x: np.ndarray,
        inputs: Inputs,
        sign: np.ndarray,
        stuck: np.ndarray | None,
    ) -> bool:
        """The mode's guards at (t, x): slipping joints keep their sign, stuck ones |λ| ≤ f_C."""
        n = self.n
        v = x[n : 2 * n]
        slipping = sign != 0.0
        if np.any(sign[slipping] * v[slipping] <= 0.0):
            return False
        if stuck is None:
            return True
        tau = inputs(t, x)[0]
        lam = self.accel(x[:n], v, tau, sign, stuck)[1]
        assert lam is not None
        return bool(np.all(np.abs(lam) <= self.fc[stuck]))

    def _rk4_sign(
        self,
        t: float,
        x: np.ndarray,
        h: float,
        inputs: Inputs,
        first: tuple[np.ndarray, np.ndarray] | None,
    ) -> np.ndarray:
        """RK4 with f_C sgn(q̇) at every stage (``friction="sign"``, or no Coulomb at all)."""
        n, accel, cat = self.n, self._sign_accel, np.concatenate

        def d(x: np.ndarray, tau: np.ndarray, zd: np.ndarray) -> np.ndarray:
            return cat((x[n : 2 * n], accel(x[:n], x[n : 2 * n], tau), zd))

        hh = 0.5 * h
        k1 = d(x, *(inputs(t, x) if first is None else first))
        xa = x + hh * k1
        k2 = d(xa, *inputs(t + hh, xa))
        xb = x + hh * k2
        k3 = d(xb, *inputs(t + hh, xb))
        xc = x + h * k3
        k4 = d(xc, *inputs(t + h, xc))
        return x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def _constrained(M: np.ndarray, r: np.ndarray, stuck: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Solve M a = r − λ with a_j = 0 and λ_j free on ``stuck`` joints, λ = 0 elsewhere.

    Returns (a, λ), shape (n,) each: a_F = M_FF⁻¹ r_F, λ_S = r_S − M_SF a_F (λ = 0 on F).
    """
    free = ~stuck
    a = np.zeros(r.size)
    if free.any():
        a[free] = np.linalg.solve(M[np.ix_(free, free)], r[free])
    lam = np.where(stuck, r - M @ a, 0.0)
    return a, lam
