"""The default rules: the gain bandwidth (:func:`motion_omega`, :func:`sampled_gains`,
Dahl–Nielsen's α), the derived limits and the nominal plan, the step and duration
(:func:`motion_dt`, :func:`phase_dt`, :func:`auto_dt`, :func:`default_duration`), the stop at rest,
the arm bound; and the per-arm part they make (:class:`ArmPart`, :func:`arm_part`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import partial
from typing import TYPE_CHECKING, Any

import numpy as np

from timescale.control import Gains
from timescale.control.base import PAPER_ALPHA, ArmBound

if TYPE_CHECKING:
    pass
from timescale.exceptions import (
    SettingsError,
)
from timescale.experiment.statics import (
    LOOP_RATE_SAMPLES,
    RK4_STABILITY,
    friction_speed,
    holding_torque,
    loop_rate,
)
from timescale.experiment.task import (
    DEFAULT_DT,
    DEFAULT_MODEL,
    TaskSettings,
    start_speed,
    start_velocity,
    task_limits,
)
from timescale.model.robot import Robot
from timescale.plan.bang_bang import estimate_nominal_inertia, plan_bang_bang
from timescale.plan.base import Plan
from timescale.plan.limits import Limits
from timescale.plan.line_plan import NominalPlan, plan_line, plan_path
from timescale.plan.optimum import DEFAULT_GRID, inertial_rows
from timescale.plan.path import JointPath, LinePath
from timescale.sim.result import REST_SPEED

#: the sampled loop's gains keep ω T ≤ this (T the control period): a zero-order-hold PD on
#: the nominal double integrator m̂ ë = −k_p e − k_v ė is well inside its stability region there
SAMPLED_OMEGA_PERIOD = 0.5


def omega_max(dt: float, rate: float | None) -> float:
    """ω_max [rad/s] of :meth:`Gains.for_arm`: a joint's loop ω_i = sqrt(k_p,i/m̂_i) with its
    critically damped double pole at −ω_i stays well inside RK4's stability limit at step dt
    [s] (ω dt ≤ 2.785 / 2) and, when sampled at ``rate`` [Hz], ω T ≤ 0.5."""
    bound = RK4_STABILITY / (2.0 * dt)
    if rate is not None and math.isfinite(rate) and rate > 0:
        bound = min(bound, SAMPLED_OMEGA_PERIOD * rate)
    return bound


#: :func:`sampled_gains` lowers the light joints' bound by this factor per try ...
SAMPLED_SHRINK = 0.8
#: ... for at most this many tries (0.8^10 ≈ 0.11)
SAMPLED_TRIES = 12


def held_loop_radius(
    mass_matrix: np.ndarray, kp: np.ndarray, kv: np.ndarray, period: float
) -> float:
    """The spectral radius of the PD loop M ë = −K_p e − K_v ė with the torque held over each
    period T [s] (zero-order hold; M [kg m²] (n, n), k_p, k_v (n,)): x_{k+1} = (Φ − Γ K) x_k with
    the exact double-integrator Φ = [[I, T I], [0, I]], Γ = [[T²/2 M⁻¹], [T M⁻¹]]; < 1: stable."""
    n = len(kp)
    m_inv = np.linalg.inv(mass_matrix)
    step = np.eye(2 * n)
    step[:n, n:] = period * np.eye(n)
    gain = np.vstack([0.5 * period**2 * m_inv, period * m_inv]) @ np.hstack(
        [np.diag(kp), np.diag(kv)]
    )
    return float(np.max(np.abs(np.linalg.eigvals(step - gain))))


def sampled_gains(
    robot: Robot,
    path: JointPath,
    m_hat: np.ndarray,
    rate: float | None,
    gains: Callable[[float | np.ndarray], Gains],
    samples: int = LOOP_RATE_SAMPLES,
) -> Gains:
    """The default gains for a loop sampled at ``rate`` [Hz]: ``gains(ceiling)`` builds them
    with every joint's ω_i (and the cap of its friction floor, ω_max) at most ``ceiling``
    [rad/s], a float or shape (n,) (:meth:`Gains.for_arm`). Continuous (no rate), or where
    the held loop is stable with ``gains(inf)`` at every one of ``samples`` points of the path
    (:func:`held_loop_radius`, M(q) of the URDF there), those; else the ceiling
    ω_i ≤ κ 0.5 / (r_i T), T = 1/rate, r_i = max(1, max along the path of m̂_i (M⁻¹)_ii),
    with the largest κ of 1, 0.8, 0.8², … (:data:`SAMPLED_SHRINK`, :data:`SAMPLED_TRIES`) that
    makes the loop stable at every point (the last tried if none does). Joints with
    r_i ω T ≤ 0.5 keep their gains at κ = 1.

    Why: the gains are set on the nominal joint, k_v,i = 2 m̂_i ω_i, but the velocity feedback
    on the true arm is q̈ = −M⁻¹ K_v q̇ + …, whose rates λ are the eigenvalues of K_v M⁻¹ (real,
    ≥ 0). Held over a period a rate λ maps to z ≈ 1 − λ T, unstable past λ T = 2 (a real pole
    leaving through −1: a period-2 oscillation at the sample rate); since λ_max ≥
    max_i k_v,i (M⁻¹)_ii = 2 ω_i m̂_i (M⁻¹)_ii, the bound is the nominal rule
    ω T ≤ :data:`SAMPLED_OMEGA_PERIOD` (r = 1) on the light direction of each joint
    (1/(M⁻¹)_ii is the inertia a torque on joint i meets), and κ < 1 where two light joints
    share one direction (their rates add).

    **Along the path, not at the goal only.** The arm can be held anywhere on its path: a
    paused loop (:meth:`LoopController.set_speed_factor` 0) stops mid-path and stays there, a
    retarget starts from where it is. The same sampling as the continuous step's check
    (:func:`loop_rate`, :data:`LOOP_RATE_SAMPLES` points). At the goal only it left UR5's
    standard case, held at 1 kHz mid-path by ``examples/mujoco_loop.py`` with
    ω = 145 rad/s, at radius 1.109 (0.926 at the goal): K_v M⁻¹ T had the eigenvalue 2.105
    in the direction of the shoulder, elbow and wrist 1 (parallel axes), and the paused elbow
    chattered at ±0.234 rad/s alternating every tick (7.5e-3 at the old 20 / t_f). The Panda's
    standard case (:func:`timescale.studies.arrival.standard_cases`) ends at q_2 = −0.4, where
    joints 1 and 3 are nearly aligned (m̂_i (M⁻¹)_ii = 7.9 and 7.2): at the goal only, radius
    1.16 at 1 kHz with ω = 73 rad/s, and joints 1 and 3 counter-rotated at the Nyquist rate
    (±0.47 rad/s, the torque saturating every other period) 2.1e-3 rad from the goal.
    Gershgorin's row sums Σ_j |(M⁻¹)_ij| in place of the search left ω = 2.7 rad/s on a joint
    (a 500 Hz pair ending near q_4 = 0 that then stopped 0.43 rad short).
    """
    first = gains(math.inf)
    if rate is None or not (math.isfinite(rate) and rate > 0):
        return first
    ss = np.linspace(path.s0, path.sf, samples) if path.length > 0 else [path.s0]
    masses = [robot.mass_matrix(path(s)) for s in ss]
    period = 1.0 / rate
    m = np.asarray(m_hat, dtype=float)
    r = np.ones(m.size)
    for mass in masses:
        r = np.maximum(r, m * np.diag(np.linalg.inv(mass)))
    light = SAMPLED_OMEGA_PERIOD * rate / r

    def stable(g: Gains) -> bool:
        return all(held_loop_radius(mass, g.kp, g.kv, period) < 1.0 for mass in masses)

    chosen = first
    for k in range(SAMPLED_TRIES):
        if stable(chosen):
            break
        chosen = gains(SAMPLED_SHRINK**k * light)
    return chosen


#: the rate α σ̇ [1/s] of Dahl–Nielsen's internal loop (41) the default α keeps to
DAHL_NIELSEN_RATE = 1e4


def dahl_nielsen_alpha(plan: NominalPlan) -> float:
    """The default α [1/rad] of eq. (41): the paper's 5000, lowered so that α ṡ_max ≤ 1e4 1/s.

    Linearised about the profile, (41) gives d(σ̇ − v_1)/dt ≈ −α σ̇ (σ̇ − v_1): a loop of rate
    α σ̇ (2.1e4 1/s at the paper's peak ṡ = 4.2 1/s). On a fast arm it grows with ṡ_max
    (z1: ṡ up to 15 1/s without velocity limits, 1e5 1/s; the flying arms' "velocity 10000"
    more) and then sets the integration step (RK4: dt ≤ 2.785 / (α ṡ)), not the motion;
    1e4 1/s is still a hundred times faster than the PD loop (ω ≈ 40–4000 rad/s).
    """
    peak = abs(float(plan.sd_switch))
    if not peak > 0:
        return PAPER_ALPHA
    return min(PAPER_ALPHA, DAHL_NIELSEN_RATE / peak)


@dataclass(frozen=True, eq=False)
class ArmPart:
    """The per-arm part of a task's setup: what depends on the arm, its nominal model, its loop
    and the task's limits, not on where the arm goes (:func:`arm_part`). A running loop keeps
    it across retargets (:class:`Replanner`): its stiffness and its model must not jump."""

    m_hat: np.ndarray  #: m̂ [kg m^2], shape (n,)
    gains: Gains  #: the loop's gains (α: see ``tune_alpha``)
    own: Limits  #: the task's own limits (:func:`task_limits`)
    #: the plan's limits: ``own`` with the following acceleration of :func:`derived_limits`
    #: (which needs the gains, not the path), or ``own`` without ``derived_limits``
    limits: Limits
    #: the default gains' Dahl–Nielsen α follows each plan (:func:`dahl_nielsen_alpha`);
    #: False: ``gains`` as they are (given ones, or a running loop's)
    tune_alpha: bool = False

    def gains_for(self, plan: NominalPlan) -> Gains:
        """The gains a controller of ``plan`` uses: ``gains`` with α of the plan where
        ``tune_alpha``, broadcast to the n joints."""
        gains = self.gains
        if self.tune_alpha:
            gains = dataclasses.replace(gains, alpha=dahl_nielsen_alpha(plan))
        return gains.broadcast(self.m_hat.size)


def arm_part(task: TaskSettings, path: JointPath) -> ArmPart:
    """m̂ (given, or estimated along ``path``: :func:`estimate_nominal_inertia`), the gains
    (given, or the ``gain_rule``'s, sampled at ``rate``: :func:`sampled_gains`), the task's
    limits and the plan's (:func:`derived_limits`): :func:`setup`'s part that a retarget keeps.
    m̂ and the default gains are chosen on the task's own path (its inertia, its torque left
    for feedback, its quickest motion's bandwidth) and then held by the loop."""
    robot = task.robot
    speed = start_speed(task)  # ṡ(0) of a start while moving (0: from rest)
    if task.nominal_inertia is None:
        m_hat = estimate_nominal_inertia(robot.mass_matrix, path)
    else:
        try:
            m_hat = np.broadcast_to(np.asarray(task.nominal_inertia, dtype=float), (robot.n,))
        except ValueError:
            raise SettingsError(
                "nominal_inertia",
                np.asarray(task.nominal_inertia).tolist(),
                f"expected 1 or {robot.n} values",
            ) from None
        m_hat = m_hat.copy()
    for i, name in enumerate(robot.joint_names):  # before any rule divides by it
        if not (math.isfinite(m_hat[i]) and m_hat[i] > 0):
            raise SettingsError(f"nominal_inertia of '{name}'", m_hat[i], "must be positive")
    own = limits = task_limits(task)
    hold = holding_torque(robot, path)
    if task.gains is not None:
        gains = task.gains.broadcast(robot.n)
    elif task.gain_rule == "bandwidth":
        gains = Gains.from_bandwidth(m_hat)
    else:
        quickest = quickest_plan(path, m_hat, limits, robot.joint_names, speed).duration
        omega = motion_omega(quickest, task.model)
        cap = omega_max(motion_dt(quickest) if task.dt is None else task.dt, task.rate)

        def arm_gains(ceiling: float | np.ndarray) -> Gains:
            return Gains.for_arm(
                m_hat,
                robot.coulomb,
                hold,
                task.goal_tol,
                omega=np.minimum(omega, ceiling),
                omega_max=np.minimum(cap, ceiling),
            )

        gains = sampled_gains(robot, path, m_hat, task.rate, arm_gains)
    if task.derived_limits:  # the following acceleration only: no path in it
        excess = np.maximum(np.abs(start_velocity(task)) - own.velocity_max, 0.0)
        limits = derived_limits(
            limits, robot, path, m_hat, gains, task.model, False, excess=excess, holding=hold
        )
    tune = task.gains is None and task.gain_rule == "arm"
    return ArmPart(m_hat, gains, own, limits, tune)


def quickest_plan(
    path: JointPath,
    m_hat: np.ndarray,
    limits: Limits,
    joint_names: Sequence[str],
    start_speed: float = 0.0,
    grid: int = DEFAULT_GRID,
) -> NominalPlan:
    """The nominal model's (4) time optimum under ``limits`` alone (no gravity, no friction):
    the closed-form bang-bang plan of eqs. (12)–(20) on the line, :func:`plan_path` (its
    phase-plane generalisation, with the curvature term) along any other path or from
    ṡ(0) = ``start_speed`` > 0."""
    if isinstance(path, LinePath) and start_speed == 0.0:
        return plan_bang_bang(path, m_hat, limits, joint_names=tuple(joint_names))
    return plan_path(path, m_hat, limits, start_speed=start_speed, grid=grid)


#: κ of :func:`derived_limits`: a decoupled model's plan reaches a joint's velocity limit in
#: no less than κ time constants 1/ω_i of the joint's loop
FOLLOW_CONSTANTS = 3.0


def derived_limits(
    limits: Limits,
    robot: Robot,
    path: JointPath,
    m_hat: np.ndarray,
    gains: Gains,
    model: str,
    with_friction_speed: bool = False,
    excess: np.ndarray | None = None,
    holding: np.ndarray | None = None,
) -> Limits:
    """The defaults' limits: the task's, tightened where the arm or its loop cannot do more.

    - **Friction speed** (only with ``with_friction_speed``): v_max,i ← min(v_max,i, v_f,i),
      v_f,i the least along ``path`` of the speed at which b_i q̇_i takes all the torque left
      once gravity and Coulomb friction are held (:func:`friction_speed`). One cap for the whole
      line: the defaults no longer take it (it made ordinary goals crawl: 57 × the optimum on
      the paper's arm); their plan, :func:`nominal_plan`, has the viscous friction in its torque
      rows, which makes the friction speed of each point a limit on speeding up there. Without
      either, the nominal model (4) knows no friction and may plan a speed the arm never
      reaches (the hextilt flying arm: b = 0.1 N m s/rad, τ^max = 0.3 N m, v_f ≈ 2 rad/s
      against no URDF limit), and time scaling stretches it far past t_f.
    - **Following acceleration** (decoupled models, ``diagonal`` and ``diagonal+gravity``
      only): α_max,i ← min(α_max,i, v_max,i ω_i / κ), ω_i = sqrt(k_p,i / m̂_i), κ =
      :data:`FOLLOW_CONSTANTS`: the plan takes at least κ loop time constants to reach a
      joint's velocity limit. With m̂_i = max M_ii along the line, a bang of t_s ≪ 1/ω_i
      (UR3: 4 ms against 25 ms) drives a joint whose true M_ii is smaller, or that the
      others' accelerations push through the coupling M_ij q̈_j, past the reference before
      its PD reacts: the arm overshot its velocity limit by up to 2.4× on the arm matrix.
      The ``full`` model feeds M̂ a σ̈ forward and needs no such bound. Measured again once the
      arm's viability bound (:func:`arm_bound`) guarded the arm itself: without the cap the
      defaults' median time to the band went from 1.106 to 1.094 × the optimum on 12 pairs of
      six arms (seed 1), but the arm ran at up to 1.39 × v_max (so101, Dahl–Nielsen) and 8 of
      36 runs above 1.01 × instead of 3: the bound cannot undo a bang that outruns the loop.
    - **From above a velocity limit** (``excess``: Δv_i = |q̇₀,i| − v_i > 0 at the start
      [rad/s], shape (n,); ``holding``: τ_i^hold [N m] of :func:`holding_torque`): the ω_i of
      the following acceleration is at most the loop's linear range, ω_i ≤ τ_i^hold /
      (2 m̂_i Δv_i). The reference is brought to its cap within a few milliseconds (the
      velocity barrier) while the arm is still at q̇₀, so the loop sees the velocity error Δv_i
      at once, and its damping alone asks k_v,i Δv_i = 2 m̂_i ω_i Δv_i of torque; past
      τ_i^hold the joint is at its torque limit, the loop no longer linear, and what it follows
      is what its torque gives, not its bandwidth. UR5 from 1.5 × a halved limit
      (tests/test_moving_start.py): at ω = 129 rad/s, 2 m̂_0 ω Δv_0 = 359 N m against
      τ^hold = 150 N m; the plan braked at s̈ = −102.6 1/s², past the −94.4 that the arm's own
      rows allow there (:func:`~timescale.experiment.path.exact_deceleration`), the shoulder
      pan stayed at its torque limit for 11 ms, and time scaling's reference (c = 0.994 after
      the barrier's kick) was inside 0.5 ms before the arm: the arm at 1.020 × v_max there.
      With ω_0 ≤ 54 and ω_1 ≤ 45 rad/s (the shoulder's linear ranges) the plan brakes at
      s̈ = −44.7 1/s², 47 % of what the arm's rows allow, and the arm stays within 1.00055 ×
      once its reference is inside (main, at ω = 40 rad/s: the same). At rest (Δv = 0)
      nothing changes.

    Only finite velocity limits give an acceleration bound: the task's (URDF) ones, as the
    defaults call it (``with_friction_speed=False``, for the nominal plan and for the
    exact-model optimum of ``--plan optimum`` alike, whose dynamics hold the friction and the
    gravity at each point of the line).
    """
    vmax = np.asarray(limits.velocity_max, dtype=float)
    if with_friction_speed and isinstance(path, LinePath):  # a cap for the line's direction
        v_f = friction_speed(robot, path)
        vmax = np.minimum(vmax, np.where(v_f > 0, v_f, np.inf))
    amax = np.asarray(limits.accel_max, dtype=float)
    if model in ("diagonal", "diagonal+gravity"):
        m = np.asarray(m_hat, dtype=float)
        omega = np.sqrt(gains.kp / m)
        if excess is not None and holding is not None and np.any(excess > 0):
            hold = np.asarray(holding, dtype=float)
            with np.errstate(divide="ignore"):  # k_v Δv ≤ τ^hold: the loop's linear range
                linear = np.where(hold > 0, hold, np.inf) / (2.0 * m * excess)
            omega = np.minimum(omega, linear)  # (τ^hold ≤ 0: refused, assumption (3))
        follow = np.where(np.isfinite(vmax), vmax * omega / FOLLOW_CONSTANTS, np.inf)
        amax = np.minimum(amax, follow)
    return dataclasses.replace(limits, velocity_max=vmax, accel_max=amax)


def nominal_plan(
    task: TaskSettings, path: JointPath, m_hat: np.ndarray, limits: Limits, grid: int = DEFAULT_GRID
) -> NominalPlan:
    """The defaults' nominal plan (:func:`timescale.plan.line_plan.plan_line`): the nominal
    model's time optimum on ``path`` under ``limits`` (the task's, with the following
    acceleration of :func:`derived_limits`) and the limits that vary along the line:

    - the torque left after gravity and Coulomb friction at each point, τ^max − ĝ(q(s)) − f_C
      and τ^min − ĝ(q(s)) − f_C for a joint moving up (f_C's sign flips for one moving down),
      ĝ the gravity of the controller's URDF model where the nominal model has it
      (``diagonal+gravity``, ``full``; 0 for ``diagonal``, whose controller does not feed
      gravity forward);
    - the viscous friction b q̇ = b a ṡ in the same torque rows (the plant's URDF friction, the
      one :func:`friction_speed` and the arrival stage use), so that the plan never speeds up
      past the friction speed of the point it is at (:func:`friction_speed_along`);
    - on the line with ``task.line_rows == "both"`` (the default), two sets of torque rows at once
      (``plan_line``'s ``stack``): the nominal model's, A = m̂ a, B = 0, and the URDF's, A =
      M(q) a, B = C(q, a) a of the controller's URDF model, both under the full torque left.
      The nominal rows keep every command the decoupled controller computes for the reference
      inside the limits (its feedforward is m̂ q̈_d + ĝ); the URDF's keep the reference one the
      arm itself can follow. Where the coupling raises the torque a joint needs, (M a)_i >
      m̂_i a_i, a plan on the nominal rows alone asks more than the arm has: on ``timescale
      bench --arms --seed 17`` borinot_flying_arm_2's pair 1 (t_f = 0.207 s against the
      arm's optimum of 0.224 s; (M a)_1 up to 1.36 × m̂_1 a_1) overshot joint 1's position
      limit by 0.77 rad (time scaling) and 0.88 rad (Dahl–Nielsen) at its full 2.5 N m, and
      gearbox_chain_7_seed4's pair 1 braked late and came back at 1.06 × v_max; on both rows
      neither happens (the README's *The nominal plan*, stop 32). The cost: on the paper's
      arm, whose 4 N m joint 2 the coupling dominates, time scaling's c̈ interval (31)–(32)
      is then empty over the last 57 ms of braking on (π/4, π/4) (the command, before the
      actuator's saturation, 58.7 N m against 45 and 11.1 against 4), where on the nominal
      rows alone (``line_rows="nominal"``) the plan is faster than the arm (t_f = 0.428 s
      against 0.572 s) and c stretches it, as the paper intends. The URDF's rows alone, under
      a margin of 2 %, were measured at stops 30–31 and not taken (issue 20's goal (2π/5,
      −π/4) 1.35 × the optimum; 1.18 × on both rows without the margin).

    Where the limits are constant along the line (no gravity in the model, no viscous
    friction) the nominal rows alone give the closed-form plan; with the URDF's beside them
    (``line_rows="both"``) the plan is the phase-plane one (``timescale paper`` and
    ``--paper-defaults`` do not come here: :func:`~timescale.experiment.preparation.goal_plan`).
    ``grid``: the phase-plane segments N.

    Along a path other than the line the torque rows are the URDF's own, A = M(q) q′ and
    B = M(q) q″ + C(q, q′) q′ of the controller's URDF model (``inertia`` of
    :func:`~timescale.plan.line_plan.plan_path`, which derives and measures the choice), under
    1 − :attr:`~timescale.experiment.task.Task.optimum_margin` of the torque the statics leave
    (2 %: the room feedback needs, as under ``plan="optimum"``); the plan keeps the full
    limits for the controllers. With m̂ q″ alone the plan passed the blend arcs faster than
    the arm can (talos_left_arm: 1.64 × a torque limit, 0.13 rad from the path).

    ĝ is computed once per configuration: the passes ask for it at the nodes, along a path
    again an ulp below the nodes where the curvature jumps (the same q but there) and at the
    plan's nodes (grid nodes again); the values asked twice are the first ones, bit for bit,
    and the second asks cost a dictionary look-up instead of a ``computeGeneralizedGravity``
    (UR5, a 5-waypoint path: 3964 calls → 1584).
    """
    robot = task.robot
    believed = task.controller_robot or robot
    known: dict[bytes, np.ndarray] = {}

    def gravity(Q: np.ndarray) -> np.ndarray:
        out = np.empty(Q.shape)
        for j, x in enumerate(Q):
            key = x.tobytes()
            g = known.get(key)
            if g is None:
                g = known[key] = believed.gravity_torque(x)
            out[j] = g
        return out

    def inertia(Q: np.ndarray, D1: np.ndarray, D2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return inertial_rows(believed, Q, D1, D2, gravity(Q))

    if not isinstance(path, LinePath):  # the same rows along any path (plan_path)
        common: dict[str, Any] = {
            "gravity": None if task.model == "diagonal" else gravity,
            "coulomb": robot.coulomb,
            "viscous": robot.viscous,
            "start_speed": start_speed(task),
            "grid": grid,
        }
        margin = task.optimum_margin  # checked with the task (preparation._prepared)
        try:
            return plan_path(path, m_hat, limits, inertia=inertia, torque_margin=margin, **common)
        except SettingsError as exc:
            # a moving start's lead-in is sized on the nominal rows under the full limits
            # (experiment.path.moving_start); the URDF's rows under the margin may brake less
            # there (talos_left_arm, retarget matrix seed 2: "too fast to stop on the path"),
            # so that lead-in is planned on the rows it was sized on
            if exc.name != "start_speed" or common["start_speed"] == 0.0:
                raise
            return plan_path(path, m_hat, limits, **common)
    friction = robot.coulomb * np.sign(path.a)

    def offset(s: np.ndarray) -> np.ndarray:
        if task.model == "diagonal":
            return np.broadcast_to(friction, (s.size, robot.n))
        return gravity(path(s)) + friction

    both: dict[str, Any] = {"inertia": inertia, "stack": True} if task.line_rows == "both" else {}
    return plan_line(
        path, m_hat, limits, torque_offset=offset, viscous=robot.viscous, grid=grid, **both
    )


#: ω t of a critically damped loop's settle from 100 δ into δ: (1 + x) e^{−x} ≤ 0.01 at x = 6.64
SETTLE_PERIODS = 6.64
#: :func:`motion_omega` keeps that settle within this share of t_f ...
SETTLE_SHARE = 0.1
#: ... so ω t_f ≥ this (66.4)
MOTION_OMEGA_PERIODS = SETTLE_PERIODS / SETTLE_SHARE
#: :func:`motion_omega` stays below this [rad/s] (the decoupled models)
MOTION_OMEGA_MAX = 1000.0
#: :func:`motion_omega`'s floor [rad/s]: ω T = 0.1 at a robot's 1 kHz loop (T = 1 ms)
MOTION_OMEGA_MIN = 100.0


def motion_omega(t_final: float, model: str = DEFAULT_MODEL) -> float:
    """The bandwidth ω [rad/s] of the default gains: max(100 rad/s, min(1000 rad/s, 66 / t_f))
    with t_f [s] the nominal plan's duration under the task's own limits; for the ``full``
    model max(100 rad/s, 66 / t_f) (:meth:`Gains.for_arm` still bounds it by the integration).

    What the arm does after t_f is the loop's settle. The reference has arrived (c = 1), and
    the arm lags it by the tracking error the decoupled model leaves, e_f ≈ d / (m̂ ω²) with d
    the torque it does not know (the coupling M_ij q̈_j, M_ii < m̂ on the braking joints). A
    critically damped loop closes e_f to the band δ in x / ω, (1 + x) e^{−x} = δ / e_f:
    x = 3.9 for e_f = 10 δ, 6.6 (:data:`SETTLE_PERIODS`) for 100 δ. Measured on 15 matrix
    pairs (UR5, Panda, so101, ur3_gripper, gearbox_chain_5_seed2; seed 11, never in the
    matrix) at the old ω = max(40, min(1000, 20 / t_f)): e_f = 2e-3 … 8e-2 rad at t_f, on the
    wrist or the forearm, 0.1–0.2 s of exponential settle at 40 rad/s after plans within 1.00 –
    1.12 × the optimum, so the settle was most of the 1.2–1.6 × of those runs. Both factors
    fall with ω (e_f as 1/ω², the settle as ln(e_f / δ) / ω). Hence:

    - **66 / t_f** (:data:`SETTLE_PERIODS` / :data:`SETTLE_SHARE`): the settle of an error of
      100 δ, 6.6 / ω, is at most a tenth of the motion (it was a third at 20 / t_f);
    - **the floor 100 rad/s** sets the settle of a long motion (66 ms at most, 6.6 / ω), where
      a share of t_f would let the loop slow without limit. Nothing in the arm bounds ω there:
      the PD on a mechanical arm is passive, stable at any gain in continuous time; RK4 takes
      ω dt ≤ 1.39 (1.4e4 rad/s at 1e-4 s; :func:`auto_dt` shortens the step where the coupled
      loop is faster, :func:`loop_rate`), and a controller held at a robot's 1 kHz keeps
      ω T = 0.1, a fifth of the nominal joint's held bound ω T ≤ 0.5
      (:data:`SAMPLED_OMEGA_PERIOD`), which leaves room for the light directions of the coupled
      M (m̂_i (M⁻¹)_ii up to 5); past that, :func:`sampled_gains` lowers the joints that need
      it. The following acceleration v_i ω_i / 3 (:func:`derived_limits`) rises with ω, so the
      plan's cost of following, about 3 / ω on a velocity-limited motion, falls from 75 to 30 ms.
      At 100 rad/s the same 15 pairs took a median 1.04 × the optimum (1.25 × before), with
      the arm's largest velocity ratio unchanged (1.005 ×).
      Per joint, :meth:`Gains.for_arm` keeps ω_i ≤ max(40, sqrt(τ_i^hold / (m̂_i δ))), where a
      goal-band error takes the joint's holding torque.

    Above 1000 rad/s (finger_edu) every tracking error saturates the joint (k_p e > τ^max for
    e > τ^max / (m̂ ω²)), time scaling's c̈ interval empties and c falls (0.6 at 3000 rad/s):
    the arm arrived 34 × later than the optimum at 14000 rad/s, 6 × at 1000 rad/s. That is a
    decoupled model's error, which feedback must take up; the ``full`` model's feedforward
    leaves feedback only the model's small errors, and there the cap only slowed the last
    approach: on finger_edu's matrix pair 2 the arm lagged its arrived reference by 1e-3 rad at
    1000 rad/s and reached the band at 1.20 × the optimum, at 1.02 × with 20 / t_f = 2760
    rad/s (no other arm of the matrix has t_f < 66 ms, where the two rules differ).
    """
    if not (math.isfinite(t_final) and t_final > 0):
        return MOTION_OMEGA_MIN
    cap = math.inf if model == "full" else MOTION_OMEGA_MAX
    return max(MOTION_OMEGA_MIN, min(cap, MOTION_OMEGA_PERIODS / t_final))


#: a default step resolves the nominal motion in at least this many steps
STEPS_PER_MOTION = 500


def motion_dt(t_final: float) -> float:
    """The default step's ceiling [s]: :data:`DEFAULT_DT`, or t_f / 500 for a motion shorter
    than 0.05 s (finger_edu's placeholder limits, 1000 N m on 5e-3 kg m², give t_f ≈ 2 ms: 20
    steps of 1e-4 s would not resolve it, nor its time into the goal band)."""
    if not (math.isfinite(t_final) and t_final > 0):
        return DEFAULT_DT
    return min(DEFAULT_DT, t_final / STEPS_PER_MOTION)


#: a default step resolves the time a reference takes to reach a velocity limit in this many steps
STEPS_PER_PHASE = 20


def phase_time(plan: Plan, velocity_max: np.ndarray) -> float:
    """The shortest time [s] in which a joint's reference can go from rest to its velocity
    limit on ``plan``: min_i v_i / (|a_i| max_t |s̈(t)|), v [rad/s] shape (n,) (inf: none).

    A step longer than a tenth of it lets a joint cross its limit between two steps before any
    bound sees it: on a 6-joint arm the optimum reached v_max in 0.24 ms, 2.4 steps of 1e-4 s,
    and the arm ran at 1.11 × v_max; at 2e-5 s (12 steps), at 1.001 ×."""
    if not plan.duration > 0:
        return math.inf
    t = np.linspace(0.0, plan.duration, 2001)
    peak = float(np.max(np.abs(np.asarray(plan.at_time(t)[2], dtype=float))))
    path = plan.path  # the largest |q_d,i′| along it (a_i on the line)
    acc = np.max(np.abs(path(np.linspace(path.s0, path.sf, 201), 1)), axis=0) * peak
    with np.errstate(divide="ignore", invalid="ignore"):
        times = np.where(acc > 0, np.asarray(velocity_max, dtype=float) / acc, math.inf)
    return float(np.min(times, initial=math.inf))


def phase_dt(plans: Sequence[Plan], velocity_max: np.ndarray) -> float:
    """The default step's ceiling [s] from the plans' phases: :func:`phase_time` / 20."""
    return min((phase_time(p, velocity_max) for p in plans), default=math.inf) / STEPS_PER_PHASE


#: the share of RK4's stability limit :func:`auto_dt` uses
DT_SAFETY = 0.5


def auto_dt(
    robot: Robot, plan: NominalPlan, gains: Gains, schemes: Sequence[str], ceiling: float
) -> float:
    """The integration step [s] of a task without one: ``ceiling``, or less where the closed
    loop is faster: dt ≤ ``DT_SAFETY`` · 2.785 / ρ with ρ the PD loop's fastest mode
    (:func:`loop_rate`, the plant's viscous friction added to K_v) and, for Dahl–Nielsen, its
    internal loop (41), whose linearisation has rate α σ̇ ≤ α ṡ_max (ṡ_max = the plan's ṡ at t_s)."""
    viscous = Gains(
        gains.kp, gains.kv + np.maximum(robot.viscous, 0.0), gains.kpc, gains.kvc, gains.alpha
    )
    rho = loop_rate(robot, plan.path, viscous)
    if "dahl_nielsen" in schemes:
        rho = max(rho, gains.alpha * abs(plan.sd_switch))
    if rho <= 0:
        return ceiling
    return min(ceiling, DT_SAFETY * RK4_STABILITY / rho)


#: :func:`at_rest_stop` ends a run after the arm has been at rest in the band this long [s]
REST_HOLD = 0.1


def at_rest_stop(
    goal: np.ndarray, goal_tol: float, t_final: float, hold: float = REST_HOLD
) -> Callable[[float, np.ndarray, np.ndarray], bool]:
    """A ``stop(t, q, q̇)`` for :func:`simulate`: True once, after t_f [s], the arm has been
    within ``goal_tol`` of ``goal`` and at rest for ``hold`` seconds: every joint within
    :data:`REST_SPEED` / 10 × ``hold`` of where it was when the hold began (stricter than the
    verdict, so a slow creep is not cut short; a position test, for the reason given in
    :meth:`SimulationResult.rest_speed`)."""
    held: list[tuple[float, np.ndarray] | None] = [None]
    drift = REST_SPEED / 10.0 * hold

    def stop(t: float, q: np.ndarray, v: np.ndarray) -> bool:
        first = held[0]
        if t < t_final or np.max(np.abs(goal - q)) > goal_tol:
            held[0] = None
            return False
        if first is None or np.max(np.abs(q - first[1])) > drift:
            held[0] = (t, q.copy())
            return False
        return t - first[0] >= hold

    return stop


#: :func:`arm_bound` brakes toward a position limit with at least this share of the torque limit
ARM_BRAKING_SHARE = 0.5


def arm_coupling(robot: Robot, path: JointPath, m_hat: np.ndarray, samples: int = 5) -> np.ndarray:
    """ρ_i = max(1, max along ``path`` of m̂_i (M(q)⁻¹)_ii), shape (n,): how much faster than on
    the nominal joint a torque on joint i moves it, at ``samples`` points of the line (the
    arm bound's rate is divided by it: :class:`~timescale.control.base.ArmBound`)."""
    ss = np.linspace(path.s0, path.sf, samples) if path.length > 0 else [path.s0]
    m = np.asarray(m_hat, dtype=float)
    rho = np.ones(path.n)
    for s in ss:
        rho = np.maximum(rho, m * np.diag(np.linalg.inv(robot.mass_matrix(path(s)))))
    return rho


def arm_bound(
    task: TaskSettings, m_hat: np.ndarray, path: JointPath, limits: Limits | None = None
) -> ArmBound | None:
    """The defaults' viability bound on the true arm (:class:`~timescale.control.base.ArmBound`),
    or None where ``task.arm_bound`` is off: the task's own velocity limits (URDF or
    ``velocity_max``, with ``velocity_scale``; not the plan's derived ones; ``limits``: those,
    if already built), the URDF's position limits, m̂, the coupling ρ of :func:`arm_coupling`
    along ``path``, and the braking deceleration toward a position limit

        β_i = max(τ_i^hold, 0.5 min(τ_i^max, −τ_i^min)) / m̂_i   (capped by an acceleration limit),

    τ^hold the torque left after gravity and Coulomb friction along the line
    (:func:`holding_torque`). The plan brakes toward its goal with up to the torque left; a
    curve that stops at the position limit with the same deceleration lies above the plan's
    wherever the goal is inside the range, so the bound only acts on an arm that overshoots.
    (Half the torque limit throughout made finger_edu's matrix pair 2, whose goal is 0.19 rad
    from a limit, brake early: 1.09 × the optimum instead of 1.004 ×.) Where gravity takes most
    of a joint's torque, τ^hold ≈ 0, half the torque limit is the floor (with τ^hold alone a joint
    nearly too weak at one point of the line crawled at 0.3 rad/s everywhere). The curve aims a
    margin δ_i ∝ β_i inside each limit (:class:`~timescale.control.base.ArmBound`): not a
    smaller β, since what carried gearbox_chain_7_seed4's joint 5 past its limit was the
    model's acceleration error, which holds a joint beyond the aim point whatever β is
    (β halved: tracking 1.8e-5 rad outside instead of Dahl–Nielsen's 1.0e-5)."""
    if not task.arm_bound:
        return None
    own = task_limits(task) if limits is None else limits
    m = np.asarray(m_hat, dtype=float)
    torque = np.maximum(np.minimum(own.torque_max, -own.torque_min), 0.0)
    brake = np.maximum(holding_torque(task.robot, path), ARM_BRAKING_SHARE * torque)
    beta = np.minimum(brake / m, own.accel_max)
    from timescale.control.kernels import ARM_NODES

    believed = task.controller_robot or task.robot
    common: dict[str, Any] = dict(
        inertia=m,
        velocity_max=own.velocity_max,
        lower=task.robot.q_lower,
        upper=task.robot.q_upper,
        braking=np.where(np.isfinite(beta), beta, 0.0),
        coupling=arm_coupling(task.robot, path, m),
    )
    if not isinstance(path, LinePath):  # no line to interpolate along: M̂ at the measured q
        import pinocchio as pin  # CRBA's upper triangle, on data of the bound's own

        model = believed.model
        return ArmBound(**common, mass_of=partial(pin.crba, model, model.createData()))
    ss = np.linspace(path.s0, path.sf, ARM_NODES)
    return ArmBound(
        **common,
        mass=np.stack([believed.mass_matrix(path(s)) for s in ss]),
        mass_from=path(path.s0),
        mass_to=path(path.sf),
    )


def default_duration(plan: Plan) -> float:
    """max(1 s, 2.5 t_f): time for the time-scaled motion to finish and settle."""
    return max(1.0, 2.5 * plan.duration)
