"""One point-to-point task, end to end: plan, controllers, simulations and the summary.

This is what the CLI, the paper reproduction, the benchmark and the sweeps run::

    task = Task(robot, start, goal, schemes=("tracking", "dahl_nielsen", "time_scaling"))
    report = run(task)
    report.summary["schemes"]["time_scaling"]["peak_error"]
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import partial
from typing import TYPE_CHECKING, Any

import numpy as np

from timescale.control import SCHEMES, Controller, Gains
from timescale.control.arrival import Arrival, ArrivalPart
from timescale.control.base import PAPER_ALPHA, ArmBound

if TYPE_CHECKING:
    from timescale.control.loop import LoopController
    from timescale.plan.optimum import Optimum
from timescale.exceptions import (
    ConfigurationError,
    InfeasibleError,
    SettingsError,
    TimescaleError,
)
from timescale.model.nominal import MODELS, make_model
from timescale.model.robot import Robot
from timescale.plan.bang_bang import estimate_nominal_inertia, plan_bang_bang
from timescale.plan.base import Plan
from timescale.plan.limits import Limits
from timescale.plan.line_plan import NominalPlan, plan_line, plan_path
from timescale.plan.optimum import DEFAULT_GRID, optimum_at_band
from timescale.plan.path import JointPath, LinePath
from timescale.sim.common import control_step
from timescale.sim.plant import Plant, make_plant
from timescale.sim.result import REST_SPEED, REST_WINDOW, SimulationResult
from timescale.sim.simulator import simulate

ALL_SCHEMES = tuple(SCHEMES)


#: the arrival stage of the defaults (friction compensation, damping after t_f, braking law)
DEFAULT_ARRIVAL = Arrival()
#: the default nominal model: the paper's diagonal m̂ plus the URDF's gravity (and, through
#: the arrival stage, its friction)
DEFAULT_MODEL = "diagonal+gravity"
#: the gain rules when ``Task.gains`` is None: "arm" (:meth:`Gains.for_arm`, the default) or
#: "bandwidth" (:meth:`Gains.from_bandwidth`, k_p = m̂ ω², the paper-style rule)
GAIN_RULES = ("arm", "bandwidth")
#: the integration step when none is given, unless the closed loop needs a smaller one [s]
DEFAULT_DT = 1e-4


#: the default share of each torque limit the followed optimum (``--plan optimum``) leaves to
#: feedback (:attr:`Task.optimum_margin`). The optimum rides a torque limit in every bang, so a
#: controller following it exactly has no torque left for the smallest correction: time
#: scaling's c̈ interval then pushes c off 1 (on talos, c = 1.015 at t_f while a joint rode its
#: limit braking), and the arm reached the goal band at 1.12 × the optimum. With 2 % left that
#: run took 1.01 ×. The cost is the bang phases' share of the torque left for acceleration:
#: little on a motion that coasts at a velocity limit (UR5: 0.9988 → 0.9992 × on a matrix
#: pair), 2.4 % on the paper arm's Section 6 line, where gravity and Coulomb friction take up to
#: 36.5 of joint 1's 45 N m.
OPTIMUM_MARGIN = 0.02

#: the path kinds of :attr:`Task.path` (``--path``)
PATHS = ("line", "blend", "spline")
#: the default ``max_deviation`` [rad] of a blended corner (:attr:`Task.max_deviation`,
#: ``--max-deviation``): MoveIt's default ``path_tolerance`` of the same Kunz–Stilman blend, and
#: the δ the plan layer's measurements used (README, "Paths through waypoints"); a corner's arc is
#: also capped at half of each neighbouring segment, so short segments get less
DEFAULT_MAX_DEVIATION = 0.1


@dataclass(frozen=True, eq=False)
class Task:
    """Settings of one run; SI units, joint arrays of shape (n,) in the robot's order.

    The defaults are those of ``timescale run`` (chosen on the arm matrix, ``timescale bench
    --arms``; see the README): the diagonal m̂ with the URDF's gravity (``diagonal+gravity``),
    the arrival stage (:data:`DEFAULT_ARRIVAL`) and gains that follow each joint's inertia and
    friction (:meth:`Gains.for_arm`). :meth:`paper_defaults` is the paper's configuration.

    ``nominal_inertia`` None estimates m̂ from the URDF
    (:func:`timescale.plan.bang_bang.estimate_nominal_inertia`); ``gains`` None takes the
    ``gain_rule`` ("arm": :meth:`Gains.for_arm`; "bandwidth": :meth:`Gains.from_bandwidth`);
    ``duration`` None simulates max(1 s, 2.5 t_f); ``dt`` None takes :data:`DEFAULT_DT`, or
    less where the motion is short (:func:`motion_dt`) or the closed loop fast (:func:`auto_dt`).
    ``controller_robot`` is the URDF model the controller's nominal model uses (default the
    plant itself); it only matters for the ``diagonal+gravity`` and ``full`` models.
    ``arrival`` (:class:`timescale.control.arrival.Arrival`) is the arrival stage: its friction
    compensation and damping join every scheme's law, its braking law and integral action are
    time scaling's; None is the paper's controller.
    Limits (:class:`timescale.plan.limits.Limits`, :func:`task_limits`): the robot's torque
    limits and URDF velocity limits, unless ``velocity_max`` [rad/s or m/s] (a scalar or one
    value per joint; inf: none) overrides the latter; ``accel_max`` [rad/s^2] (same form)
    adds joint acceleration limits (default none); ``velocity_scale`` ∈ (0, 1] scales the
    velocity limits like an industrial speed override. The plan, the optimum and every
    controller use these same limits.
    ``plant`` the true arm's simulator: "pinocchio" (eq. (1) with stick–slip friction, the
    default) or "mujoco" (the extra ``timescale[mujoco]``; needs a ``rate``), see
    :mod:`timescale.sim.plant`.
    ``plan`` "nominal" (the nominal model's time optimum: with ``derived_limits`` under the
    limits that follow the line, :func:`nominal_plan`; without, the paper's bang-bang s(t)) or
    "optimum": the exact-model time optimum along the same line, computed on the controller's
    URDF model (``controller_robot``, default the plant), as s(t) of ``tracking`` and
    ``time_scaling`` (:class:`timescale.plan.optimum.Optimum`, a
    :class:`~timescale.plan.base.Plan` itself); Dahl–Nielsen keeps the nominal plan, whose
    profile its velocity profile (42) is built from.
    ``optimum_margin`` ∈ [0, 1): with ``plan="optimum"``, the share of each torque limit the
    followed optimum leaves to feedback (default :data:`OPTIMUM_MARGIN`); the controllers and the
    actuators keep the full limits, and the optimum the summary and the benchmark compare
    against is the one without a margin.
    ``arm_bound`` joins every scheme's torque limits with the viability bound that keeps the
    true arm inside its velocity and position limits (:func:`arm_bound`,
    :class:`~timescale.control.base.ArmBound`; the paper's configuration has none).
    ``stop_at_rest`` ends each simulation once the arm has stayed at rest inside the goal band
    for :data:`REST_HOLD` seconds after the plan's t_f (:func:`at_rest_stop`).
    ``derived_limits`` plans with what the arm and its loop can do (:func:`nominal_plan`:
    gravity, Coulomb and viscous friction at each point of the line; :func:`derived_limits`:
    the following acceleration of the decoupled models); the velocity ratios of the summary
    stay measured against the task's own limits.
    ``via`` (shape (k, n), default none), ``path`` and ``max_deviation`` [rad]: the path through
    the waypoints start, via…, goal (:func:`task_path`): ``path`` "blend" (the default with via
    points; :class:`~timescale.plan.path.BlendedPath`, each corner within ``max_deviation`` of
    its waypoint, a scalar or one value per corner, default :data:`DEFAULT_MAX_DEVIATION`),
    "spline" (:class:`~timescale.plan.path.SplinePath`) or "line" (the default without via
    points: eq. (5); with via points the straight segments, stopping at each waypoint).
    ``start_velocity`` [rad/s or m/s] (shape (n,), default at rest): a start while moving. The
    path then leaves the start along q̇₀ (a blended lead-in, :func:`moving_start`) and the plan
    starts at ṡ(0) = |q̇₀|, so the reference's velocity at t = 0 is q̇₀ itself.

    Developer switches (for measurements and the paper's configuration; a user's run leaves
    them as they are): ``check_gravity`` False skips the check that the arm can hold still
    along the path (the paper's assumption (3), :func:`check_gravity_margin`); ``derived_limits``
    False plans under the task's own limits only (the paper's bang-bang s(t)); ``gain_rule``
    picks the gains' rule when ``gains`` is None; ``s0`` is the start of the path parameter
    (eq. (5)'s normalisation, NOTES.md; > 0); ``model_friction`` adds the URDF's friction to
    the ``diagonal+gravity`` and ``full`` models' feedforward, which the arrival's friction part
    replaces: asking for both is refused (:class:`~timescale.exceptions.SettingsError`).
    """

    robot: Robot
    start: np.ndarray
    goal: np.ndarray
    schemes: tuple[str, ...] = ("time_scaling",)
    nominal_inertia: np.ndarray | None = None
    gains: Gains | None = None
    model: str = DEFAULT_MODEL
    model_friction: bool = False
    controller_robot: Robot | None = None
    dt: float | None = None
    rate: float | None = None
    duration: float | None = None
    goal_tol: float = 1e-3
    s0: float = 1.0
    measurement_noise: tuple[float, float] = (0.0, 0.0)
    seed: int = 0
    check_gravity: bool = True
    arrival: Arrival | None = DEFAULT_ARRIVAL
    plan: str = "nominal"
    velocity_max: Any = None
    accel_max: Any = None
    velocity_scale: float = 1.0
    plant: str = "pinocchio"
    gain_rule: str = "arm"
    stop_at_rest: bool = False
    derived_limits: bool = True
    optimum_margin: float = OPTIMUM_MARGIN
    arm_bound: bool = True
    via: Any = ()
    path: str | None = None
    max_deviation: Any = DEFAULT_MAX_DEVIATION
    start_velocity: Any = None

    @classmethod
    def paper_defaults(cls, robot: Robot, start: np.ndarray, goal: np.ndarray, **kw: Any) -> Task:
        """The paper's configuration on any arm: the diagonal model (4) without gravity or
        friction, no arrival stage (eqs. 28, 33–35 as written), k_p = m̂ ω², k_v = 2 m̂ ω with
        ω = 40 rad/s (:meth:`Gains.from_bandwidth`), the nominal bang-bang plan under the
        task's own limits only (no :func:`derived_limits`), dt = 1e-4 s.
        Keywords override (e.g. ``gains=Gains.paper(2)`` for the paper's own arm)."""
        settings: dict[str, Any] = dict(
            model="diagonal",
            model_friction=False,
            arrival=None,
            gain_rule="bandwidth",
            plan="nominal",
            dt=DEFAULT_DT,
            derived_limits=False,
            arm_bound=False,
        )
        settings.update(kw)
        return cls(robot, start, goal, **settings)

    def __post_init__(self) -> None:
        check_model_friction(self.model_friction, self.arrival)

    def controller(self, scheme: str = "time_scaling") -> Controller:
        """The controller of ``scheme`` that :func:`run` would build for this task (its plan,
        model, gains and limits, :func:`setup`), sampled at ``rate`` (:data:`LOOP_RATE` when
        the task has none): what :meth:`LoopController.for_task
        <timescale.control.loop.LoopController.for_task>` and :meth:`SampledController.for_task
        <timescale.control.sampled.SampledController.for_task>` configure."""
        return self.replanner(scheme).controller

    def replanner(self, scheme: str = "time_scaling", grid: int | None = None) -> Replanner:
        """:meth:`controller`'s controller with what re-plans it for a new goal
        (:class:`Replanner`; ``grid``: its plans' phase-plane segments, default
        :data:`RETARGET_GRID`)."""
        if scheme not in SCHEMES:
            raise SettingsError("scheme", scheme, "expected one of " + ", ".join(SCHEMES))
        changes: dict[str, Any] = {"schemes": (scheme,)}
        if self.rate is None:
            changes["rate"] = LOOP_RATE
        task = dataclasses.replace(self, **changes)
        prepared = setup(task)
        grid = RETARGET_GRID if grid is None else grid
        return Replanner(task, prepared.arm, prepared.controllers[scheme], grid)


PLANS = ("nominal", "optimum")


def check_model_friction(model_friction: bool, arrival: Arrival | None) -> None:
    """Refuse ``model_friction`` with an arrival whose friction part is on: that part
    compensates the URDF's friction itself and replaces the nominal model's friction term
    (:func:`make_controller`), so ``model_friction`` would be dropped without a word."""
    if model_friction and arrival is not None and arrival.friction:
        raise SettingsError(
            "model_friction",
            True,
            "the arrival's friction part compensates the URDF friction and replaces this "
            "term: ask for one of them (an arrival without 'friction', or no model friction)",
        )


@dataclass(frozen=True, eq=False)
class Report:
    """What :func:`run` returns: the plan the controllers followed, the series per scheme and
    the JSON summary."""

    task: Task
    #: the plan tracking and time scaling followed: the nominal plan, or the exact-model
    #: optimum under ``plan="optimum"`` (Dahl–Nielsen follows the nominal plan always: ``plans``)
    plan: Plan
    nominal_inertia: np.ndarray
    gains: Gains
    results: dict[str, SimulationResult] = field(default_factory=dict)
    summary: dict[str, Any] = field(default_factory=dict)
    #: the plan each scheme followed
    plans: dict[str, Plan] = field(default_factory=dict)
    #: the nominal plan (m̂'s time optimum, the summary's ``plan``): ``plan`` itself unless
    #: ``plan="optimum"``
    nominal_plan: NominalPlan = field(kw_only=True)


def task_waypoints(task: Task) -> np.ndarray:
    """The task's waypoints start, via…, goal [rad or m], shape (k + 2, n), each checked
    against the arm (its length, finite values, the joint limits: one line naming the waypoint,
    1 = the start, and the joint), as :func:`~timescale.plan.path.check_waypoints` does."""
    from timescale.plan.path import check_waypoints

    robot = task.robot
    start = robot.check_configuration(task.start, "start")
    goal = robot.check_configuration(task.goal, "goal")
    via = [] if task.via is None else list(task.via)
    points = [start]
    for k, q in enumerate(via):
        points.append(robot.check_configuration(q, f"via point {k + 1} (waypoint {k + 2})"))
    points.append(goal)
    return check_waypoints(np.array(points), robot.q_lower, robot.q_upper, tuple(robot.joint_names))


def task_path(task: Task) -> JointPath:
    """The geometric path of the task (:attr:`Task.via`, :attr:`Task.path`,
    :attr:`Task.max_deviation`), built from :func:`task_waypoints` with the path objects' own
    checks (bad waypoints, deviations, a spline beyond the joint limits: one line each):

    - no via points: the straight line of eq. (5), :meth:`LinePath.between` (whatever ``path``
      says: through two points the blend and the spline are this line too);
    - "blend" (the default with via points): :meth:`BlendedPath.through` with ``max_deviation``;
    - "line" with via points: the straight segments, stopping at each waypoint
      (``max_deviation = 0`` at every corner);
    - "spline": :meth:`SplinePath.through`, refused where it leaves the joint limits.

    The same waypoints and deviation give the same path, bit for bit, as the public face's
    ``BlendedPath.through(waypoints, max_deviation=…)`` and ``SplinePath.through(waypoints)``
    with the arm's limits.

    Raises:
        SettingsError: an unknown ``path``.
        ConfigurationError: bad waypoints (naming the waypoint and the joint).
    """
    from timescale.plan.path import BlendedPath, SplinePath

    kind = task.path
    if kind is not None and kind not in PATHS:
        raise SettingsError("path", kind, "expected one of " + ", ".join(PATHS))
    robot = task.robot
    if start_speed(task) > 0.0:
        return moving_start(task)
    if task.via is None or len(task.via) == 0:  # a zero-length motion (goal = start) too
        start = robot.check_configuration(task.start, "start")
        return LinePath.between(start, robot.check_configuration(task.goal, "goal"), s0=task.s0)
    W = task_waypoints(task)
    names = tuple(robot.joint_names)
    lo, hi = robot.q_lower, robot.q_upper
    if kind == "spline":
        return SplinePath.through(W, s0=task.s0, lower=lo, upper=hi, joint_names=names)
    deviation = 0.0 if kind == "line" else task.max_deviation
    return BlendedPath.through(W, deviation, s0=task.s0, lower=lo, upper=hi, joint_names=names)


def start_velocity(task: Task) -> np.ndarray:
    """q̇₀ [rad/s or m/s], shape (n,): the task's ``start_velocity`` checked (its length,
    finite values: one line naming the joint), zeros at rest."""
    robot = task.robot
    if task.start_velocity is None:
        return np.zeros(robot.n)
    try:
        v = np.asarray(task.start_velocity, dtype=float).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise ConfigurationError("start_velocity", task.start_velocity, "not numbers") from exc
    if v.shape != (robot.n,):
        raise ConfigurationError(
            "start_velocity",
            v.tolist(),
            f"expected {robot.n} values for joints {', '.join(robot.joint_names)}",
        )
    for i, name in enumerate(robot.joint_names):
        if not math.isfinite(v[i]):
            raise ConfigurationError("start_velocity", v[i], "value is not finite", joint=name)
    return v


def start_speed(task: Task) -> float:
    """|q̇₀| [rad/s]: the path speed ṡ(0) of a start while moving (0 at rest); the paths
    through waypoints are parameterised by their arc length, |q_d′| = 1."""
    if task.start_velocity is None:
        return 0.0
    return float(np.linalg.norm(start_velocity(task)))


#: :func:`moving_start` takes the lead-in this many times the braking distance at the start
LEAD_IN_FACTOR = 2.0
#: :func:`moving_start` takes the torque left along the stretch the braking covers, d of the
#: lead-in: in at most this many passes, each on LEAD_IN_SPAN × the last d, until d fits
LEAD_IN_PASSES = 4
#: ... the stretch of the next pass over the last pass's d
LEAD_IN_SPAN = 1.5


def lead_in_deceleration(
    task: Task,
    q0: np.ndarray,
    u: np.ndarray,
    length: float,
    m_hat: np.ndarray,
    accel_max: np.ndarray,
) -> float:
    """β [rad/s²]: a deceleration along the straight lead-in q(s) = q₀ + s u, s ∈ [0,
    ``length``] [rad], u a unit vector (shape (n,)), that the moving start's plan can always
    use; the rate :func:`moving_start` sizes its lead-in with.

    On the line q′ = u, q″ = 0, so braking at s̈ = −β (ṡ > 0) puts in the plan's rows
    (:func:`~timescale.plan.line_plan.plan_path`): the acceleration rows |u_i| β ≤ α_i, and the
    torque rows m̂_i |u_i| β ≤ −τ_i^min + ĝ_i + f_Ci + b_i u_i ṡ for u_i > 0 (τ_i^max − ĝ_i +
    f_Ci − b_i u_i ṡ for u_i < 0: friction helps a braking joint). Both hold for every s on the
    lead-in when

        β = min_i min(α_i, τ_i^brake / m̂_i) / |u_i|,   τ_i^brake = min(τ_i^hold, min(τ_i^max,
        −τ_i^min) − f_Ci),

    τ_i^hold the torque left after gravity and Coulomb friction anywhere on the lead-in
    (:func:`holding_torque`; the controller's URDF model's gravity too where it has its own),
    below both sides' braking torque whatever ĝ the nominal model holds (the second term is
    the one of a model without gravity, ``diagonal``). ``m_hat`` [kg m²] and ``accel_max``
    [rad/s²] (shape (n,)) are the plan's own (:func:`moving_start` says which): with the
    defaults the following acceleration of :func:`derived_limits` (66 rad/s² along a UR3
    retarget's q̇₀ against the 2087 rad/s² its torque gives at q₀, which left the lead-in 16 ×
    too short to stop on). 0 where a moving joint has no torque left.
    """
    robot = task.robot
    line = LinePath.between(q0, q0 + length * u)
    hold = holding_torque(robot, line)
    believed = task.controller_robot
    if believed is not None and believed is not robot:
        hold = np.minimum(hold, holding_torque(believed, line))
    brake = np.minimum(hold, np.minimum(robot.torque_max, -robot.torque_min) - robot.coulomb)
    beta_i = np.minimum(np.maximum(brake, 0.0) / m_hat, accel_max)
    moving = np.abs(u) > 1e-12
    beta = float(np.min(beta_i[moving] / np.abs(u[moving])))
    return beta


def exact_deceleration(
    robot: Robot, q0: np.ndarray, u: np.ndarray, length: float, speed: float
) -> float:
    """β [rad/s²] along the same lead-in (:func:`lead_in_deceleration`'s arguments, ``speed`` =
    ṡ₀ [1/s]) for the exact-model optimum from that state (the yardstick of a retarget,
    :func:`retarget_optimum`), which brakes under the arm's own rows

        τ_i = −(M(q) u)_i β + e_i,  e_i = c_i(q, u) ṡ² + g_i + f_Ci sgn u_i + b_i u_i ṡ,

    c = C(q, u) u the velocity-product torque at unit speed (:meth:`Robot.coriolis`): every
    joint, moving or not, through the coupling (M u)_i, so β ≤ (e_i − τ_i^min)/(M u)_i where
    (M u)_i > 0 and (τ_i^max − e_i)/|(M u)_i| where < 0; taken at the stretch's ends and middle
    and at ṡ = 0, ṡ₀/2, ṡ₀. ≤ 0: a row is at its limit already at that speed."""
    exact = math.inf
    for x in (0.0, 0.5 * length, length) if length > 0 else (0.0,):
        q = q0 + x * u
        a = robot.mass_matrix(q) @ u
        c, g = robot.coriolis(q, u), robot.gravity_torque(q) + robot.coulomb * np.sign(u)
        coupled = np.abs(a) > 1e-12
        for sd in (0.0, 0.5 * speed, speed):
            e = c * sd * sd + g + robot.viscous * u * sd  # the row's torque at s̈ = 0
            room = np.where(a > 0, e - robot.torque_min, robot.torque_max - e)
            exact = min(exact, float(np.min(room[coupled] / np.abs(a[coupled]))))
    return exact


def moving_start(task: Task, arm: ArmPart | None = None) -> JointPath:
    """The path of a start while moving: a straight lead-in from q₀ along u = q̇₀/|q̇₀| to
    q₀ + ℓ u, then the task's waypoints (via…, goal), the corner at q₀ + ℓ u blended like the
    others (``max_deviation``; a :class:`~timescale.plan.path.BlendedPath`, whatever ``path``
    says). Its tangent at the start is u and its parameter the arc length, so a plan that starts
    at ṡ = |q̇₀| has the reference's q̇_d(0) = q̇₀ exactly.

    ℓ = :data:`LEAD_IN_FACTOR` × d, d = |q̇₀|² / (2 β) the distance to rest at the deceleration
    β that the plan can use anywhere on the lead-in (:func:`lead_in_deceleration`) with the
    plan's m̂ and acceleration limits: those of ``arm`` where given (a retarget,
    :class:`Replanner`; a first plan's second pass, :func:`_prepared`), else ``nominal_inertia``
    or the largest M_ii along the path itself (passes until the path's own
    :func:`~timescale.plan.bang_bang.estimate_nominal_inertia` is no larger: the m̂ that
    :func:`arm_part` estimates on it) and the task's own acceleration limits; and, where a
    lead-in inside the joint limits can take it, the exact model's deceleration too
    (:func:`exact_deceleration`), so that the exact optimum from that state, a retarget's
    yardstick, exists as well. A blend's arc begins at most
    half a segment before its corner (:class:`~timescale.plan.path.BlendedPath`), so the
    straight part left before it is ≥ ℓ/2 = d: braking as hard as β, the plan can always come to
    rest before the corner, and so the blended corner (or, where q̇₀ points back, a stop at
    q₀ + ℓ u: a 180° reversal, the braking phase) can always be planned. β is the least along
    the stretch the braking covers, [q₀, q₀ + d u]: passes (:data:`LEAD_IN_PASSES`), each on
    :data:`LEAD_IN_SPAN` × the last d, until d fits in the stretch its β was taken on (where
    gravity takes the torque fast along u, a stretch as long as ℓ would not converge: the
    paper's arm; not fitted after the passes, the plan says whether it can stop).
    ℓ is shortened to stay inside the joint limits; where a limit is nearer than d along u the
    arm cannot stop in time: one line naming the joint.

    **A start above a velocity limit** (|q̇₀,i| > v_i, e.g. under a lowered velocity scale):
    the lead-in is the same, and the plans along it start at ṡ₀ = |q̇₀| above their velocity
    cap and brake as hard as the torque (and acceleration) rows allow until they are inside
    it, then follow the usual optimum (:func:`timescale.plan.phase_plane.solve`; Ruckig
    documents the same behaviour). The braking distance at the rate β above is
    (ṡ₀² − ṡ_cap²)/(2 β), less than d. The verdict reports the start's excess and when the
    reference and the arm got inside (:func:`start_above_limits`).

    Raises:
        SettingsError: ``path="spline"`` or ``"line"`` with a start velocity (the lead-in is a
            blend); ConfigurationError: bad waypoints; InfeasibleError (naming the joint): a
            joint limit nearer along q̇₀ than the distance to rest.
    """

    if task.path in ("spline", "line"):
        raise SettingsError(
            "path", task.path, "a start while moving takes the blended lead-in (path 'blend')"
        )
    robot = task.robot
    W = task_waypoints(task)
    v = start_velocity(task)
    if arm is not None:
        return _lead_in(task, W, v, arm.m_hat, arm.limits.accel_max)
    accel = task_limits(task).accel_max
    m_hat = np.diag(robot.mass_matrix(W[0]))
    if task.nominal_inertia is not None:
        try:
            m_hat = np.broadcast_to(np.asarray(task.nominal_inertia, dtype=float), (robot.n,))
        except ValueError:  # arm_part says so in one line
            pass
        return _lead_in(task, W, v, m_hat, accel)
    for _ in range(LEAD_IN_PASSES):  # m̂ of the plan: the largest M_ii along the path it sizes
        path = _lead_in(task, W, v, m_hat, accel)
        seen = estimate_nominal_inertia(robot.mass_matrix, path)
        if np.all(seen <= m_hat):
            break
        m_hat = np.maximum(m_hat, seen)
    return path


def _lead_in(
    task: Task, W: np.ndarray, v: np.ndarray, m_hat: np.ndarray, accel_max: np.ndarray
) -> JointPath:
    """:func:`moving_start`'s path from the waypoints W (q₀ first) and q̇₀ = ``v``, its lead-in
    sized by the plan's m̂ and acceleration limits."""
    from timescale.plan.path import BlendedPath

    robot = task.robot
    w = float(np.linalg.norm(v))
    u = v / w
    q0 = W[0]
    moving = np.abs(u) > 1e-12
    with np.errstate(divide="ignore", invalid="ignore"):  # the room left to each limit along u
        room = np.where(
            u > 0, (robot.q_upper - q0) / u, np.where(u < 0, (robot.q_lower - q0) / u, np.inf)
        )
    k = int(np.argmin(np.where(moving, room, np.inf)))
    limit = float(room[k]) * (1.0 - 1e-9)
    for exact in (True, False):  # the arm's own rows too, unless no lead-in can take them
        span = 0.0  # the torque left is taken along [q₀, q₀ + span u]: span ≥ the d it gives
        for _ in range(LEAD_IN_PASSES):
            beta = lead_in_deceleration(task, q0, u, span, m_hat, accel_max)
            if exact:
                beta = min(beta, exact_deceleration(robot, q0, u, span, w))
            stop = w * w / (2.0 * beta) if beta > 0 else math.inf
            if stop <= span or span >= limit:
                break
            span = min(LEAD_IN_SPAN * stop, limit)
        if stop <= limit:
            break
    lead = min(LEAD_IN_FACTOR * stop, limit)
    if stop > limit:
        brake = (
            f"needs {stop:.3g} to stop at {beta:.4g}/s² (the plan's limits)"
            if beta > 0
            else f"has no torque left to brake within {span:.3g} along it (gravity takes it)"
        )
        raise InfeasibleError(
            robot.joint_names[k],
            float(q0[k]),
            f"moving at {v[k]:.6g} toward its limit {limit * u[k] + q0[k]:.6g}, {limit:.3g} "
            f"away along the start velocity, the arm {brake}: it cannot stop in time",
        )
    point = q0 + lead * u
    rest = [p for p in W[1:] if np.linalg.norm(p - point) > 1e-9 * (1.0 + lead)]
    points = np.array([q0, point, *rest])
    deviation = task.max_deviation
    if np.ndim(deviation) > 0:  # one per corner of the task: the lead-in's corner takes the first
        dev = np.asarray(deviation, dtype=float).reshape(-1)
        deviation = np.concatenate([dev[:1], dev])[: points.shape[0] - 2]
    names = tuple(robot.joint_names)
    return BlendedPath.through(
        points,
        deviation,
        s0=task.s0,
        lower=robot.q_lower,
        upper=robot.q_upper,
        joint_names=names,
    )


def _gravity_range(
    robot: Robot, path: JointPath, samples: int = 21
) -> tuple[np.ndarray, np.ndarray]:
    """(min, max) over ``samples`` points of the path of g(q) [N m], shape (n,) each."""
    ss = np.linspace(path.s0, path.sf, samples) if path.length > 0 else [path.s0]
    g = np.array([robot.gravity_torque(path(s)) for s in ss])
    return g.min(axis=0), g.max(axis=0)


def holding_torque(robot: Robot, path: JointPath) -> np.ndarray:
    """τ^hold [N m], shape (n,): what is left of each joint's torque range for acceleration and
    feedback once gravity and Coulomb friction are held anywhere on the path,
    min(τ^max − max g − f_C, −τ^min + min g − f_C); positive iff assumption (3) holds."""
    g_lo, g_hi = _gravity_range(robot, path)
    return np.minimum(
        robot.torque_max - g_hi - robot.coulomb, -robot.torque_min + g_lo - robot.coulomb
    )


def friction_speed(robot: Robot, path: LinePath, samples: int = 21) -> np.ndarray:
    """v_f [rad/s or m/s], shape (n,): per joint, the least over ``samples`` points of the line
    of the speed at which viscous friction takes all the torque left in the direction the joint
    moves: (τ_i^max − g_i(q) − f_Ci)/b_i for a_i > 0, (−τ_i^min + g_i(q) − f_Ci)/b_i for
    a_i < 0 (steady motion of joint i in eq. (1): τ_i = g_i + b_i q̇_i + f_Ci sgn q̇_i, its own
    velocity adding no Coriolis torque on a serial chain); inf where b_i = 0 or the joint does
    not move. :func:`friction_speed_along` gives it at each point of the line.

    The direction matters: :func:`holding_torque` takes the worse of both sides, which is the
    right margin for feedback but not for a speed: talos' arm_left_5_joint, moving up, can
    hold 1.5 rad/s where the two-sided margin said 1.16.
    """
    g_lo, g_hi = _gravity_range(robot, path, samples)  # the least over the line, per side
    return _friction_speed(robot, path, g_hi, g_lo)


def friction_speed_along(robot: Robot, path: LinePath, s: np.ndarray) -> np.ndarray:
    """v_f,i(s) [rad/s or m/s], shape (m, n): the friction speed of :func:`friction_speed` at
    each point q(s) of the line (s shape (m,)), not the least along it: the velocity cap of
    the nominal plan (:func:`timescale.plan.line_plan.plan_line`), which follows the line.

    A constant cap had to be the least along the line: a plan faster than the arm where it is
    weak makes time scaling's c̈ interval empty there (the torque for friction, gravity and
    feedback alone exceeds the limit, whatever σ̈), the arm falls behind and then catches up
    beyond its velocity limit (talos, with the median: 1.41 × its URDF limit). A cap that
    follows the line is nowhere faster than the arm and nowhere slower than it needs to be."""
    g = np.array([robot.gravity_torque(path(x)) for x in np.asarray(s, dtype=float)])
    return _friction_speed(robot, path, g.reshape(-1, robot.n), g.reshape(-1, robot.n))


def _friction_speed(
    robot: Robot, path: LinePath, g_up: np.ndarray, g_down: np.ndarray
) -> np.ndarray:
    """The friction speed law: max(torque left, 0)/b_i in the direction of motion, with the
    gravity g_up [N m] a joint moving up holds against and g_down one moving down (shape (n,)
    or (m, n)); inf where b_i = 0 or the joint does not move."""
    up = robot.torque_max - g_up - robot.coulomb
    down = -robot.torque_min + g_down - robot.coulomb
    left = np.where(path.a >= 0.0, up, down)
    b = np.asarray(robot.viscous, dtype=float)
    moves = (b > 0) & (path.a != 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(moves, np.maximum(left, 0.0) / np.where(moves, b, 1.0), np.inf)


def check_gravity_margin(robot: Robot, path: JointPath, samples: int = 21) -> None:
    """The paper's assumption (3), f_Ci + |g_i(q)| < τ_i^max, checked along the path.

    Raises :class:`InfeasibleError` naming the joint that cannot hold the arm (and move it
    against Coulomb friction) somewhere on the line. The τ^min side is checked alike.
    """
    g_lo, g_hi = _gravity_range(robot, path, samples)
    need_hi = g_hi + robot.coulomb
    need_lo = g_lo - robot.coulomb
    for i, name in enumerate(robot.joint_names):
        if need_hi[i] >= robot.torque_max[i]:
            raise InfeasibleError(
                name,
                float(robot.torque_max[i]),
                f"torque_max cannot hold the arm on the path: gravity + Coulomb friction need "
                f"{need_hi[i]:.4g} N m (assumption (3))",
            )
        if need_lo[i] <= robot.torque_min[i]:
            raise InfeasibleError(
                name,
                float(robot.torque_min[i]),
                f"torque_min cannot hold the arm on the path: gravity + Coulomb friction need "
                f"{need_lo[i]:.4g} N m (assumption (3))",
            )


#: RK4's stability limit on the negative real axis is |λ dt| ≈ 2.785; past it a run is wrong
RK4_STABILITY = 2.785


#: :func:`loop_rate` checks the path at this many points
LOOP_RATE_SAMPLES = 65


def loop_rate(
    robot: Robot, path: JointPath, gains: Gains, samples: int = LOOP_RATE_SAMPLES
) -> float:
    """The fastest rate ρ [1/s] of the PD loop M(q) ë + K_v ė + K_p e = 0 along the path.

    ρ is the largest eigenvalue modulus of the state matrix [[0, I], [−M⁻¹K_p, −M⁻¹K_v]],
    checked at ``samples`` points of the path. A joint's inertia can collapse over a short
    stretch of the line (a base axis while the arm folds onto it: gearbox_chain_5_seed2's
    M_00 falls to 0.016 kg m² from 4.2 within a tenth of its line); 5 points missed it there
    (ρ 3.9e3 against 1.2e5 1/s), the default step was 12 × beyond RK4's stability and joint 0
    chattered between its torque limits, throwing joint 2 to 1.32 × its velocity limit.
    """
    ss = np.linspace(path.s0, path.sf, samples) if path.length > 0 else [path.s0]
    n = path.n
    rho = 0.0
    for s in ss:
        Minv = np.linalg.inv(robot.mass_matrix(path(s)))
        state = np.zeros((2 * n, 2 * n))
        state[:n, n:] = np.eye(n)
        state[n:, :n] = -Minv * gains.kp[None, :]
        state[n:, n:] = -Minv * gains.kv[None, :]
        rho = max(rho, float(np.max(np.abs(np.linalg.eigvals(state)))))
    return rho


def check_step(robot: Robot, path: JointPath, gains: Gains, dt: float) -> None:
    """Refuse a step dt [s] that RK4 cannot integrate stably for this arm and these gains.

    If ρ dt (:func:`loop_rate`) exceeds RK4's stability limit, the simulated motion would be
    numerical garbage: raise :class:`SettingsError` with the largest safe dt.
    """
    rho = loop_rate(robot, path, gains)
    if rho * dt > RK4_STABILITY:
        raise SettingsError(
            "dt",
            dt,
            f"too large for this arm and gains: the closed loop's fastest mode is {rho:.3g} 1/s, "
            f"so RK4 needs dt <= {RK4_STABILITY / rho:.2g} s",
        )


def task_limits(task: Task) -> Limits:
    """The task's limits: the robot's torque and URDF velocity limits with the task's overrides.

    Raises:
        SettingsError: a wrong number of values, or a velocity scale outside (0, 1].
        LimitError (naming the joint): a velocity or acceleration limit that is NaN or ≤ 0.
    """
    return Limits.from_robot(task.robot, task.velocity_max, task.accel_max, task.velocity_scale)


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
) -> Gains:
    """The default gains for a loop sampled at ``rate`` [Hz]: ``gains(ceiling)`` builds them
    with every joint's ω_i (and the cap of its friction floor, ω_max) at most ``ceiling``
    [rad/s], a float or shape (n,) (:meth:`Gains.for_arm`). Continuous (no rate), or where
    the held loop at the goal is stable with ``gains(inf)`` (:func:`held_loop_radius`, M of the
    URDF at the goal), those; else the ceiling ω_i ≤ κ 0.5 / (r_i T), T = 1/rate,
    r_i = max(1, m̂_i (M⁻¹)_ii), with the largest κ of 1, 0.8, 0.8², … (:data:`SAMPLED_SHRINK`,
    :data:`SAMPLED_TRIES`) that makes the loop stable (the last tried if none does). Joints with
    r_i ω T ≤ 0.5 keep their gains at κ = 1.

    Why: the gains are set on the nominal joint, k_v,i = 2 m̂_i ω_i, but the velocity feedback
    on the true arm is q̈ = −M⁻¹ K_v q̇ + …, whose rates λ are the eigenvalues of K_v M⁻¹ (real,
    ≥ 0). Held over a period a rate λ maps to z ≈ 1 − λ T, unstable past λ T = 2; the bound is
    the nominal rule ω T ≤ :data:`SAMPLED_OMEGA_PERIOD` (r = 1) on the light direction of
    each joint (1/(M⁻¹)_ii is the inertia a torque on joint i meets), and κ < 1 where two
    light joints share one direction (their rates add). At the goal only, where the arm must
    come to rest (a loop unstable there cannot settle), and only where needed: bounding by the
    worst point of the line starved the gains of Panda pairs that pass near q_2 = 0 and
    arrived without it, and Gershgorin's row sums Σ_j |(M⁻¹)_ij| in place of the search left
    ω = 2.7 rad/s on a joint (a 500 Hz pair ending near q_4 = 0 that then stopped 0.43 rad
    short).
    The Panda's standard case (:func:`timescale.studies.arrival.standard_cases`) ends at
    q_2 = −0.4, where joints 1 and 3 are nearly aligned (m̂_i (M⁻¹)_ii = 7.9 and 7.2): radius
    1.16 at 1 kHz with ω = 73 rad/s, and joints 1 and 3 counter-rotated at the Nyquist rate
    (±0.47 rad/s, the torque saturating every other period) 2.1e-3 rad from the goal.
    """
    first = gains(math.inf)
    if rate is None or not (math.isfinite(rate) and rate > 0):
        return first
    mass = robot.mass_matrix(path.goal)
    period = 1.0 / rate
    light = (
        SAMPLED_OMEGA_PERIOD
        * rate
        / np.maximum(1.0, np.asarray(m_hat, dtype=float) * np.diag(np.linalg.inv(mass)))
    )
    chosen = first
    for k in range(SAMPLED_TRIES):
        if held_loop_radius(mass, chosen.kp, chosen.kv, period) < 1.0:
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


def prepare(task: Task) -> tuple[NominalPlan, np.ndarray, Gains]:
    """Validate the task and build the plan, m̂ and gains (Section 3; Steps 1–2 of Section 5).

    The plan: with ``derived_limits`` (the defaults) :func:`nominal_plan`, the nominal model's
    time optimum under limits that follow the line; without (the paper's configuration) the
    closed-form bang-bang plan of eqs. (12)–(20) under the task's own limits. The per-arm part
    (:func:`arm_part`) and the per-goal part (:func:`goal_path`, :func:`goal_plan`) are the
    ones a retarget reuses and repeats (:class:`Replanner`)."""
    _, arm, plan = _prepared(task)
    return plan, arm.m_hat, arm.gains_for(plan)


def _prepared(task: Task) -> tuple[JointPath, ArmPart, NominalPlan]:
    """:func:`prepare`'s parts: the settings checked, the path, the per-arm part, the plan."""
    robot = task.robot
    robot.check_configuration(task.start, "start")
    robot.check_configuration(task.goal, "goal")
    for s in task.schemes:
        if s not in SCHEMES:
            raise SettingsError("scheme", s, "expected one of " + ", ".join(SCHEMES))
    if task.model not in MODELS:
        raise SettingsError("model", task.model, "expected one of " + ", ".join(MODELS))
    if task.gain_rule not in GAIN_RULES:
        raise SettingsError("gain_rule", task.gain_rule, "expected one of " + ", ".join(GAIN_RULES))
    if not (math.isfinite(task.goal_tol) and task.goal_tol > 0):
        raise SettingsError("goal_tol", task.goal_tol, "the goal tolerance must be positive")
    if task.dt is not None and not (math.isfinite(task.dt) and task.dt > 0):
        raise SettingsError("dt", task.dt, "the integration step must be positive")
    path = goal_path(task)
    arm = arm_part(task, path)
    if start_speed(task) > 0.0:  # the lead-in sized again by the plan's own limits and m̂
        path = goal_path(task, arm)
    return path, arm, goal_plan(task, path, arm)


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


def arm_part(task: Task, path: JointPath) -> ArmPart:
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
        limits = derived_limits(limits, robot, path, m_hat, gains, task.model, False)
    tune = task.gains is None and task.gain_rule == "arm"
    return ArmPart(m_hat, gains, own, limits, tune)


def goal_path(task: Task, arm: ArmPart | None = None) -> JointPath:
    """The task's path (:func:`task_path`: its waypoints checked against the joint limits, a
    start while moving led in along q̇₀, its lead-in sized by the plan's limits and m̂ of
    ``arm`` where given: :func:`moving_start`) and, with ``check_gravity``, the paper's
    assumption (3) along it (:func:`check_gravity_margin`): the first of the per-goal part."""
    path = task_path(task) if arm is None or start_speed(task) == 0.0 else moving_start(task, arm)
    if task.check_gravity:
        check_gravity_margin(task.robot, path)
    return path


def goal_plan(task: Task, path: JointPath, arm: ArmPart, grid: int = DEFAULT_GRID) -> NominalPlan:
    """The nominal plan along ``path`` under the per-arm part's limits: with
    ``derived_limits`` :func:`nominal_plan` (the limits that follow the path), without it the
    closed form (:func:`quickest_plan`). ``grid``: the phase-plane segments, N (the plan's t_f
    converges as N⁻², :data:`RETARGET_GRID`)."""
    speed = start_speed(task)
    if task.derived_limits:
        return nominal_plan(task, path, arm.m_hat, arm.limits, grid)
    # the task's own limits, constant along the line: the closed form (the paper's plan)
    return quickest_plan(path, arm.m_hat, arm.limits, task.robot.joint_names, speed, grid)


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
        omega = np.sqrt(gains.kp / np.asarray(m_hat, dtype=float))
        follow = np.where(np.isfinite(vmax), vmax * omega / FOLLOW_CONSTANTS, np.inf)
        amax = np.minimum(amax, follow)
    return dataclasses.replace(limits, velocity_max=vmax, accel_max=amax)


def nominal_plan(
    task: Task, path: JointPath, m_hat: np.ndarray, limits: Limits, grid: int = DEFAULT_GRID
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
      past the friction speed of the point it is at (:func:`friction_speed_along`).

    Where the limits are constant along the line (no gravity in the model, no viscous
    friction) the result is the closed-form plan. ``grid``: the phase-plane segments N.

    Along a path ĝ is computed once per configuration: the passes ask for it at the nodes,
    again an ulp below the nodes where the curvature jumps (the same q but there) and at the
    plan's nodes (grid nodes again); the values asked twice are the first ones, bit for bit,
    and the second asks cost a dictionary look-up instead of a ``computeGeneralizedGravity``
    (UR5, a 5-waypoint path: 3964 calls → 1584).
    """
    robot = task.robot
    believed = task.controller_robot or robot
    if not isinstance(path, LinePath):  # the same rows along any path (plan_path)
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

        return plan_path(
            path,
            m_hat,
            limits,
            gravity=None if task.model == "diagonal" else gravity,
            coulomb=robot.coulomb,
            viscous=robot.viscous,
            start_speed=start_speed(task),
            grid=grid,
        )
    friction = robot.coulomb * np.sign(path.a)

    def offset(s: np.ndarray) -> np.ndarray:
        if task.model == "diagonal":
            return np.broadcast_to(friction, (s.size, robot.n))
        return np.array([believed.gravity_torque(path(x)) for x in s]) + friction

    return plan_line(path, m_hat, limits, torque_offset=offset, viscous=robot.viscous, grid=grid)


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
    task: Task, m_hat: np.ndarray, path: JointPath, limits: Limits | None = None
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
    nearly too weak at one point of the line crawled at 0.3 rad/s everywhere)."""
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


def make_controller(
    scheme: str,
    plan: Plan,
    gains: Gains,
    m_hat: np.ndarray,
    robot: Robot,
    model: str = "diagonal",
    model_friction: bool = False,
    controller_robot: Robot | None = None,
    arrival: Arrival | None = None,
    limits: Limits | None = None,
    arm: ArmBound | None = None,
) -> Controller:
    """The controller of ``scheme`` with its nominal model, under ``limits``.

    ``limits`` default: the plan's (a :class:`BangBangPlan` carries them), else the robot's
    torque and URDF velocity limits. ``arrival``: its friction and damping parts join every
    scheme, the others ``time_scaling`` only; its friction part replaces ``model_friction``
    (both at once: SettingsError, :func:`check_model_friction`).
    ``arm``: the viability bound on the true arm (:func:`arm_bound`), None: none.
    """
    check_model_friction(model_friction, arrival)
    believed = controller_robot or robot
    if limits is None:
        limits = getattr(plan, "limits", None) or Limits.from_robot(robot)
    parts: tuple[ArrivalPart, ...] = ()
    friction = model_friction
    if arrival is not None:
        parts = arrival.build(plan, m_hat, gains, believed, limits.torque_min, limits.torque_max)
        if not SCHEMES[scheme].stateful_parts:  # tracking, Dahl–Nielsen: the terms of their laws
            parts = tuple(p for p in parts if not (p.n_states or p.steers))
    path = plan.path  # a of eq. (5) on the line; along a path the kernels use M̂ q_d′(σ)
    a = path.a if isinstance(path, LinePath) else path(path.s0, 1)
    nominal = make_model(model, m_hat, a, believed, friction)
    return SCHEMES[scheme](plan, gains, nominal, limits, parts=parts, arm_bound=arm)


def check_plant(task: Task) -> Plant:
    """The task's plant (:func:`timescale.sim.plant.make_plant`), refused before any run if it
    is unknown, not installed, or cannot run the task's control mode."""
    plant = make_plant(task.robot, task.plant)
    if task.rate is None and not plant.continuous:
        raise SettingsError(
            "rate",
            None,
            f"the {plant.name} plant runs sampled control only: give a control rate [Hz]",
        )
    return plant


def default_duration(plan: Plan) -> float:
    """max(1 s, 2.5 t_f): time for the time-scaled motion to finish and settle."""
    return max(1.0, 2.5 * plan.duration)


@dataclass(frozen=True, eq=False)
class Setup:
    """Everything a task's simulations need, built and checked before any of them runs
    (:func:`setup`): the one preparation :func:`run` and :func:`run_batch` share."""

    plan: NominalPlan  #: the nominal plan
    m_hat: np.ndarray  #: m̂ [kg m^2], (n,)
    gains: Gains
    #: each scheme's controller, in the task's order
    controllers: dict[str, Controller]
    followed: Plan  #: the plan tracking and time scaling follow
    duration: float  #: simulated [s]
    dt: float  #: the integration step [s]
    velocity_max: np.ndarray  #: the task's own velocity limits, (n,): the ratios' reference
    plant_settings: dict[str, Any]  #: the plant's summary (checked before any run)
    #: the per-arm part, its gains those of the controllers (what a retarget keeps)
    arm: ArmPart
    notes: tuple[str, ...] = ()  #: one-line notes for the summary


def setup(task: Task) -> Setup:
    """Validate ``task`` and build its plans, gains, step, duration and controllers.

    Each scheme runs for the plan it follows (the optimum under ``plan="optimum"``, the
    nominal plan for Dahl–Nielsen, whose profile (42) is built from it): the default duration
    is :func:`default_duration` of the longest of them and a given one may not be shorter; the
    default step resolves each followed plan (:func:`motion_dt`, :func:`phase_dt`) and the
    closed loop (:func:`auto_dt`).
    """
    _, part, plan = _prepared(task)
    if task.plan not in PLANS:
        raise SettingsError("plan", task.plan, "expected one of " + ", ".join(PLANS))
    plant_settings = check_plant(task).summary()
    goal = goal_controllers(task, plan, part)
    m_hat, gains, followed, own = part.m_hat, goal.gains, goal.followed, part.own
    used = [plan if scheme == "dahl_nielsen" else followed for scheme in task.schemes]
    longest = max(used, key=lambda p: p.duration)
    duration = default_duration(longest) if task.duration is None else task.duration
    if not (math.isfinite(duration) and duration > 0):
        raise SettingsError("duration", duration, "the simulated duration must be positive")
    if duration < longest.duration:
        what = "planned motion" if longest is plan else "followed optimum"
        raise SettingsError(
            "duration", duration, f"shorter than the {what}'s t_f = {longest.duration:.4g} s"
        )
    wanted = phase_dt(used, own.velocity_max)
    ceiling = min(motion_dt(min(p.duration for p in used)), wanted)
    dt = auto_dt(task.robot, plan, gains, task.schemes, ceiling) if task.dt is None else task.dt
    dt = control_step(dt, task.rate)  # the step the runs take: a control period in whole steps
    check_step(task.robot, plan.path, gains, dt)
    notes: tuple[str, ...] = ()
    if task.dt is not None and task.dt > wanted:
        notes = (
            f"dt = {task.dt:.3g} s is coarse for this plan: a joint's reference reaches its "
            f"velocity limit in {STEPS_PER_PHASE * wanted:.3g} s; dt ≤ {wanted:.3g} s resolves it",
        )
    return Setup(
        plan=plan,
        m_hat=m_hat,
        gains=gains,
        controllers=goal.controllers,
        followed=followed,
        duration=duration,
        dt=dt,
        velocity_max=own.velocity_max,
        plant_settings=plant_settings,
        arm=dataclasses.replace(part, gains=gains, tune_alpha=False),
        notes=notes,
    )


@dataclass(frozen=True, eq=False)
class GoalPart:
    """The per-goal part of a task's setup past its nominal plan (:func:`goal_controllers`)."""

    gains: Gains  #: the per-arm part's gains for this plan (:meth:`ArmPart.gains_for`)
    followed: Plan  #: the plan tracking and time scaling follow
    controllers: dict[str, Controller]  #: each scheme's, in the task's order


def goal_controllers(task: Task, plan: NominalPlan, arm: ArmPart) -> GoalPart:
    """The controllers of ``task``'s schemes for the nominal ``plan`` (:func:`goal_plan`) with
    the per-arm part ``arm``: the followed plan (the plan itself, or under ``plan="optimum"``
    the exact model's optimum along its path, with :attr:`Task.optimum_margin` of the torque
    left to feedback), the arm bound along the path (:func:`arm_bound`) and each scheme's
    controller (:func:`make_controller`). :func:`setup` and a retarget (:class:`Replanner`)
    both build their controllers here."""
    m_hat, own = arm.m_hat, arm.own
    gains = arm.gains_for(plan)
    followed: Plan = plan
    followed_limits = plan.limits
    if task.plan == "optimum":
        from timescale.plan.optimum import time_optimal_line, time_optimal_path

        believed = task.controller_robot or task.robot
        limits = arm.limits  # the following acceleration only: the optimum knows friction
        margin = task.optimum_margin
        if not (math.isfinite(margin) and 0.0 <= margin < 1.0):
            raise SettingsError("optimum_margin", margin, "must be in [0, 1)")
        kept = dataclasses.replace(  # with feedback's share of the torque left out
            limits,
            torque_min=limits.torque_min * (1 - margin),
            torque_max=limits.torque_max * (1 - margin),
        )
        if isinstance(plan.path, LinePath):
            followed = time_optimal_line(
                believed, plan.path.start, plan.path.goal, s0=plan.path.s0, limits=kept
            )
        else:
            followed = time_optimal_path(
                believed, plan.path, limits=kept, start_speed=start_speed(task)
            )
        followed_limits = limits
    bound = arm_bound(task, m_hat, plan.path, own)
    controllers = {
        scheme: make_controller(
            scheme,
            plan if scheme == "dahl_nielsen" else followed,
            gains,
            m_hat,
            task.robot,
            task.model,
            task.model_friction,
            task.controller_robot,
            task.arrival,
            plan.limits if scheme == "dahl_nielsen" else followed_limits,
            bound,
        )
        for scheme in task.schemes
    }
    return GoalPart(gains, followed, controllers)


def report(task: Task, prepared: Setup, results: dict[str, SimulationResult]) -> Report:
    """The :class:`Report` of ``task`` from its simulations: the velocity ratios against the
    task's own limits, the summary with its notes and verdicts."""
    vmax = prepared.velocity_max
    results = {k: dataclasses.replace(r, velocity_max=vmax) for k, r in results.items()}
    plan, m_hat, gains = prepared.plan, prepared.m_hat, prepared.gains
    summary = make_summary(task, plan, m_hat, gains, results, prepared.dt)
    if prepared.notes:
        summary["notes"] = list(prepared.notes)
    summary["plant_settings"] = prepared.plant_settings
    summary["plan_followed_t_final"] = float(prepared.followed.duration)
    for scheme, block in summary["schemes"].items():
        block["verdict"] = verdict(task, gains, results[scheme], prepared.duration)
    plans = {scheme: c.plan for scheme, c in prepared.controllers.items()}
    return Report(task, prepared.followed, m_hat, gains, results, summary, plans, nominal_plan=plan)


def run(
    task: Task,
    progress: Callable[[str, float], None] | None = None,
) -> Report:
    """Plan, simulate every scheme of ``task`` on the true arm, and summarise.

    ``progress(scheme, fraction)`` is called during each simulation.
    """
    prepared = setup(task)
    results: dict[str, SimulationResult] = {}
    for scheme, ctrl in prepared.controllers.items():
        cb = None if progress is None else (lambda f, s=scheme: progress(s, f))
        stop = (
            at_rest_stop(prepared.plan.path.goal, task.goal_tol, ctrl.plan.duration)
            if task.stop_at_rest
            else None
        )
        results[scheme] = simulate(
            task.robot,
            ctrl,
            prepared.duration,
            dt=prepared.dt,
            rate=task.rate,
            v0=start_velocity(task),
            measurement_noise=task.measurement_noise,
            seed=task.seed,
            progress=cb,
            stop=stop,
            plant=task.plant,
        )
    return report(task, prepared, results)


@dataclass(frozen=True, eq=False)
class Retarget:
    """A new goal mid-run (``timescale run --retarget T:GOAL``): from ``time`` [s] on the run's
    clock, the goal is ``goal`` [rad or m], shape (n,)."""

    time: float
    goal: np.ndarray


def check_retargets(
    task: Task, retargets: Sequence[Retarget], what: str = "retarget"
) -> tuple[Retarget, ...]:
    """``retargets`` checked against ``task`` before anything is simulated, as a tuple (the
    messages name ``what`` and the retarget's number, 1 the first).

    Raises:
        SettingsError: a time that is not finite, ≤ 0, or not before the task's ``duration``
            (when given); times not in increasing order (refused, not sorted: a list typed out
            of order is more likely a typo than a wish); a task whose ``stop_at_rest`` would
            end the run before a retarget.
        ConfigurationError: a goal of the wrong length, not finite or outside the joint limits
            (naming the retarget, the joint and the value).
    """
    out: list[Retarget] = []
    last = 0.0
    for k, item in enumerate(retargets, start=1):
        t = item.time
        if not (isinstance(t, int | float) and math.isfinite(t) and t > 0):
            raise SettingsError(f"{what} {k} time", t, "must be a positive, finite time [s]")
        if task.duration is not None and t >= task.duration:
            raise SettingsError(
                f"{what} {k} time", t, f"not within the run's duration {task.duration:g} s"
            )
        if t <= last:
            raise SettingsError(
                f"{what} {k} time", t, f"retargets must come in increasing time (after {last:g} s)"
            )
        goal = task.robot.check_configuration(item.goal, f"{what} {k} goal")
        out.append(Retarget(float(t), goal))
        last = t
    if out and task.stop_at_rest:
        raise SettingsError(
            "stop_at_rest", True, "a run with retargets runs to its end (it may rest before one)"
        )
    return tuple(out)


#: a retarget's start velocity may exceed a limit by this share of it, from rounding
#: (:func:`into_velocity_caps`)
CAP_ROUNDING = 1e-12


def into_velocity_caps(velocity: np.ndarray, velocity_max: np.ndarray) -> np.ndarray:
    """A reference velocity q̇_d [rad/s], shape (n,), that rides a velocity limit to rounding,
    scaled into the limits ``velocity_max`` [rad/s]: where max_i |q̇_d,i| / v_max,i exceeds 1
    by at most :data:`CAP_ROUNDING`, q̇_d × (1 − CAP_ROUNDING) / that ratio (its direction kept,
    the lead-in of the moving start along it unchanged; its size moved by ≤ 2 CAP_ROUNDING
    v_max, ≤ 1e-11 rad/s on UR5); otherwise q̇_d as it is. A reference coasting at a joint's cap
    is there to rounding (UR5's elbow at 3.1500000000000004 rad/s against its 3.15; Panda's
    2.17500000000007 against 2.175 at a matrix pair's retarget), and the plan's start ṡ(0)²
    must not exceed the cap's at its first node. The one rule of both retargets: the loop's
    (:class:`Replanner`) and the simulated run's (:func:`retarget_task`)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        excess = float(np.max(np.abs(velocity) / velocity_max))
    if 1.0 < excess <= 1.0 + CAP_ROUNDING:
        return velocity * ((1.0 - CAP_ROUNDING) / excess)
    return velocity


def retarget_task(task: Task, q_d: np.ndarray, v_d: np.ndarray, goal: np.ndarray) -> Task:
    """The task of a retarget: from the reference's state (q_d [rad], q̇_d [rad/s], shape (n,))
    to ``goal``, the rest of ``task`` as given: a moving start (the lead-in along q̇_d,
    :func:`moving_start`; at rest where q̇_d = 0), no via points, the path's kind and the
    duration left to the default (the lead-in is a blend; the run decides how long it goes on).
    :meth:`LoopController.retarget <timescale.control.loop.LoopController.retarget>` builds the
    same start from its reference.

    A reference that rides a velocity limit is there to rounding: :func:`into_velocity_caps`
    takes it into the limits, as the loop's retarget does."""
    v = into_velocity_caps(np.array(v_d, dtype=float), task_limits(task).velocity_max)
    moving = bool(np.any(v != 0.0))
    return dataclasses.replace(
        task,
        start=np.array(q_d, dtype=float),
        start_velocity=v if moving else None,
        goal=np.array(goal, dtype=float),
        via=(),
        path=None,
        duration=None,
    )


def task_optimum(task: Task, path: JointPath | None = None) -> Optimum:
    """The exact-model time optimum along ``path`` (default the task's own,
    :func:`task_path`) under the task's own limits (not the plan's derived ones), from the
    task's start speed ṡ(0) = |q̇₀|: :func:`~timescale.plan.optimum.time_optimal_line` on the
    line from rest, :func:`~timescale.plan.optimum.time_optimal_path` along any other path or
    from a moving start. The yardstick of the summary's ``optimum``, of a retarget's and of the
    arm matrix's rows.

    Raises:
        InfeasibleError: there is none (naming the joint).
    """
    from timescale.plan.optimum import time_optimal_line, time_optimal_path

    path = task_path(task) if path is None else path
    limits = task_limits(task)
    speed = start_speed(task)
    if isinstance(path, LinePath) and speed == 0.0:
        return time_optimal_line(task.robot, path.start, path.goal, limits=limits)
    return time_optimal_path(task.robot, path, limits=limits, start_speed=speed)


def retarget_optimum(task: Task, path: JointPath) -> Optimum | None:
    """The exact-model time optimum along a retarget's ``path`` from ``task`` =
    :func:`retarget_task` (:func:`task_optimum`: from the reference's path speed
    ṡ(0) = |q̇_d|); None where there is none (an InfeasibleError, or a start too fast for the
    arm's own rows to stop on the path: the plan's lead-in is sized for the plan's, and for
    these where it can be, :func:`exact_deceleration`)."""
    try:
        return task_optimum(task, path)
    except InfeasibleError:
        return None
    except SettingsError as exc:  # the arm's own rows cannot stop from there on the path
        if exc.name == "start_speed":
            return None
        raise


def _segment_progress(
    progress: Callable[[str, float], None], scheme: str, k: int, segments: int, f: float
) -> None:
    """A segment's share ``f`` of its simulation as the share of the whole run (segment k of
    ``segments``)."""
    progress(scheme, (k + f) / segments)


def run_retargeted(
    task: Task,
    retargets: Sequence[Retarget],
    progress: Callable[[str, float], None] | None = None,
) -> Report:
    """:func:`run` with the goal changed mid-motion: at each retarget's time the controller
    re-plans from its reference's state, as :meth:`LoopController.retarget
    <timescale.control.loop.LoopController.retarget>` does, and the arm goes on to the new goal.

    Simulated in segments, each scheme on its own: the plant runs with the first plan's
    controller up to the first retarget (on the run's grid: the first sample at or after its
    time), then, from the same arm state (q, q̇), with the controller of the plan from the
    reference's (q_d, q̇_d) at that sample (:func:`retarget_task`), made by the loop's own
    :class:`Replanner`: the path, plan and arm bound of the new goal, on
    :data:`RETARGET_GRID`, with the first plan's gains, model, limits and step kept (a loop's
    stiffness and period do not change at a retarget), and so on: what the robot's loop would
    do with :meth:`LoopController.retarget`, simulated. The same simulator
    as :func:`run` (continuous or sampled, either plant), so every scheme and mode takes it.
    The segments are joined into one series per scheme (:func:`timescale.sim.retarget.join`),
    which the summary and the verdict judge against the last goal. The run lasts to the last
    retarget plus :func:`default_duration` of its plan (the rule of a run without retargets),
    or to the task's ``duration`` when given.

    Each scheme's summary block gets ``retargets``: per retarget its ``time`` [s] (the sample
    it took effect at), ``requested_time`` [s], ``goal``, the new plan's ``t_final`` [s],
    ``jump`` (the reference's largest position [rad] and velocity [rad/s] jump there, read from
    the series: :func:`timescale.sim.retarget.jumps`), ``time_to_goal`` (from the retarget to
    the new goal's ``goal_tol`` band for good, within its segment; None: not there by the next
    retarget or the end), ``optimum`` (:func:`retarget_optimum`: the exact optimum from the
    reference's state along the new path: its t_f [s]), ``time_to_goal_over_optimum``,
    ``optimum_at_band`` (when that optimum enters the same band for good [s],
    :func:`~timescale.plan.optimum.optimum_at_band`: nothing reaches the band sooner, so
    ``time_to_goal`` ≥ it, whereas ``time_to_goal`` < ``optimum`` can be, by the band's share of
    the way) and ``time_to_goal_over_optimum_at_band``. The optimum is
    taken from the reference's state, not the arm's: it is the state the new plan starts from
    (the arm is a tracking error away, and a minimum time from its own state would be along
    another path), so the ratio measures the plan and its following, as the run's
    ``time_to_goal_ratio`` does from the start. ``max_path_deviation`` is the largest over the
    segments, each against the path it followed, and ``waypoint_times`` the first segment's.

    Raises what :func:`run` and :func:`check_retargets` raise.
    """
    from timescale.sim.retarget import join, jumps

    checked = check_retargets(task, retargets)
    first = setup(dataclasses.replace(task, duration=None))  # the segments set their lengths
    results: dict[str, SimulationResult] = {}
    extra: dict[str, dict[str, Any]] = {}
    K = len(checked) + 1
    for scheme, ctrl in first.controllers.items():
        one = dataclasses.replace(task, schemes=(scheme,))
        replan = Replanner(one, first.arm, ctrl)
        offset = 0.0
        q0, v0 = None, start_velocity(task)
        parts: list[tuple[float, SimulationResult]] = []
        paths = [ctrl.path]
        moves: list[tuple[Task, Controller]] = []
        for k in range(K):
            if k < len(checked):
                length = checked[k].time - offset
            elif task.duration is not None:
                length = task.duration - offset
            else:
                length = first.duration if k == 0 else default_duration(ctrl.plan)  # setup's rule
            cb = None if progress is None else partial(_segment_progress, progress, scheme, k, K)
            res = simulate(
                task.robot,
                ctrl,
                max(length, first.dt),
                dt=first.dt,
                rate=task.rate,
                q0=q0,
                v0=v0,
                measurement_noise=task.measurement_noise,
                seed=task.seed + k,
                progress=cb,
                plant=task.plant,
            )
            parts.append((offset, res))
            if k == len(checked):
                break
            offset += float(res.t[-1])  # the retarget's sample, on the run's clock
            q0, v0 = res.q[-1], res.v[-1]
            moved = retarget_task(one, res.q_ref[-1], res.v_ref[-1], checked[k].goal)
            ctrl = replan(moved.start, moved.start_velocity, moved.goal)
            paths.append(ctrl.path)
            moves.append((moved, ctrl))
        whole = join(parts)
        results[scheme] = whole
        records = []
        for k, (moved, moved_ctrl) in enumerate(moves):
            at, seg = parts[k + 1]
            dq, dv = jumps(whole, at)
            ttg = seg.time_to_goal(task.goal_tol)  # on the segment's clock: from the retarget
            exact = retarget_optimum(moved, paths[k + 1])
            opt = None if exact is None else float(exact.duration)
            band = None if exact is None else optimum_at_band(exact, task.goal_tol)
            records.append(
                {
                    "time": at,
                    "requested_time": checked[k].time,
                    "goal": checked[k].goal.tolist(),
                    "t_final": float(moved_ctrl.plan.duration),
                    "jump": {"position": dq, "velocity": dv},
                    "time_to_goal": ttg,
                    "optimum": opt,
                    "time_to_goal_over_optimum": None if ttg is None or not opt else ttg / opt,
                    "optimum_at_band": band,
                    "time_to_goal_over_optimum_at_band": (
                        None if ttg is None or not band else ttg / band
                    ),
                }
            )
        extra[scheme] = {
            "retargets": records,
            "max_path_deviation": max(
                r.max_path_deviation(path) for (_, r), path in zip(parts, paths, strict=True)
            ),
            "waypoint_times": parts[0][1].waypoint_times(paths[0]),
        }
    longest = float(max(r.t[-1] for r in results.values()))
    done = report(task, dataclasses.replace(first, duration=longest), results)
    for scheme, block in done.summary["schemes"].items():
        mine = extra[scheme]
        block["retargets"] = mine["retargets"]
        if "max_path_deviation" in block:
            block["max_path_deviation"] = mine["max_path_deviation"]
            block["waypoint_times"] = mine["waypoint_times"]
        block["verdict"] = verdict(task, first.gains, results[scheme], longest)
    return done


def run_batch(
    tasks: Sequence[Task], backend: str = "auto", threads: int = 1
) -> list[Report | TimescaleError]:
    """:func:`run` of every task, their simulations in lockstep batches
    (:func:`timescale.sim.batch.simulate_batch`): the tasks that share a plant (the same
    ``Robot`` object), a duration and a step run together, whatever their goals, gains, models,
    noise, seeds and rates. Each task is prepared by the same :func:`setup` as :func:`run`, so
    each report is the one :func:`run` gives (``backend="loop"``: bit for bit; "pool": to
    rounding). A task that fails (bad settings, a run that diverged) gets its error in its
    place. Tasks with ``stop_at_rest``, the ``optimum`` plan or another plant run by :func:`run`.
    """
    from timescale.sim.batch import simulate_batch

    out: list[Report | TimescaleError | None] = [None] * len(tasks)
    groups: dict[tuple[int, float, float], list[tuple[int, Setup]]] = {}
    for i, task in enumerate(tasks):
        try:
            if (
                task.stop_at_rest
                or task.plan != "nominal"
                or task.plant != "pinocchio"
                or task.start_velocity is not None
            ):
                out[i] = run(task)
                continue
            prepared = setup(task)
        except TimescaleError as exc:
            out[i] = exc
            continue
        key = (id(task.robot), prepared.duration, prepared.dt)
        groups.setdefault(key, []).append((i, prepared))
    for (_, duration, dt), items in groups.items():
        robot = tasks[items[0][0]].robot
        ctrls = [c for _, p in items for c in p.controllers.values()]
        owners = [i for i, p in items for _ in p.controllers]
        results = simulate_batch(
            robot,
            ctrls,
            duration,
            dt=dt,
            rate=[tasks[i].rate for i in owners],
            measurement_noise=[tasks[i].measurement_noise for i in owners],
            seed=[tasks[i].seed for i in owners],
            backend=backend,
            threads=threads,
            errors="return",
        )
        k = 0
        for i, prepared in items:
            mine = results[k : k + len(prepared.controllers)]
            k += len(prepared.controllers)
            failed = [r for r in mine if isinstance(r, TimescaleError)]
            if failed:
                out[i] = failed[0]
                continue
            res = dict(zip(prepared.controllers, mine, strict=True))
            out[i] = report(tasks[i], prepared, res)  # type: ignore[arg-type]
    return [r for r in out if r is not None]


def make_summary(
    task: Task,
    plan: NominalPlan,
    m_hat: np.ndarray,
    gains: Gains,
    results: dict[str, SimulationResult],
    dt: float | None = None,
) -> dict[str, Any]:
    """The machine-readable summary (the schema in the README); ``dt`` [s] the step used."""
    robot = task.robot
    limits = task_limits(task)  # the task's own: what the velocity ratios are measured against
    planned = plan.limits or limits  # with derived_limits, the tighter ones the plan obeyed
    geometric = plan.path  # the path the arm should stay on (the line: eq. (5))
    return {
        "robot": robot.name,
        "source": robot.source,
        "joints": list(robot.joint_names),
        "start": plan.path.start.tolist(),
        **(
            {} if task.start_velocity is None else {"start_velocity": start_velocity(task).tolist()}
        ),
        "goal": plan.path.goal.tolist(),
        "torque_min": robot.torque_min.tolist(),
        "torque_max": robot.torque_max.tolist(),
        "velocity_max": limits.velocity_max.tolist(),
        "accel_max": limits.accel_max.tolist(),
        "velocity_scale": limits.velocity_scale,
        "velocity_unlimited": list(limits.velocity_unlimited),
        "plan_velocity_max": planned.velocity_max.tolist(),
        "plan_accel_max": planned.accel_max.tolist(),
        "gravity": robot.gravity,
        "nominal_inertia": m_hat.tolist(),
        "gains": gains.summary(),
        "model": task.model,
        "model_friction": task.model_friction,
        "arrival": None if task.arrival is None else task.arrival.summary(),
        "plan_source": task.plan,
        "plant": task.plant,
        "gain_rule": "given" if task.gains is not None else task.gain_rule,
        "dt": task.dt if dt is None else dt,
        "rate": task.rate,
        "plan": plan.summary(),
        "path": geometric.summary(),
        "schemes": {name: r.metrics(task.goal_tol, geometric) for name, r in results.items()},
    }


def verdict(task: Task, gains: Gains, result: SimulationResult, duration: float) -> dict[str, Any]:
    """Did the scheme arrive (at rest within ``goal_tol``, :meth:`SimulationResult.arrived`)?

    If not: the worst joint (largest |q_goal,i − q_i| at the end), its error, and the cause the
    statics of eq. (1) can name, with the option that would help, checked in this order:

    - still moving at the end (the mean |q̇| over the last 0.1 s > :data:`REST_SPEED`; for time
      scaling also c ≠ 1; a joint at its velocity limit is named): the run is too short, a
      longer ``--duration``;
    - at rest with the worst joint's torque at a limit: the limit holds it;
    - at rest: k_p e = g − ĝ + f with |f| ≤ f_C (Coulomb stick) gives the gravity offset
      (g − ĝ)/k_p (ĝ = 0 for the ``diagonal`` model) and the Coulomb dead band f_C/k_p (0 with
      the arrival stage's standstill friction compensation); whichever explains the error is
      named, or neither.

    Returns ``{"arrived", "joint", "error", "speed", "cause", "help", "line"}`` (``line``: the
    one-line message ``run`` prints; None when arrived).
    """
    robot = task.robot
    n = robot.n
    q = result.q[-1]
    err = np.abs(result.goal - q)
    speed = result.rest_speed()
    arrived = result.arrived(task.goal_tol)
    i = int(np.argmax(err)) if n else 0
    out: dict[str, Any] = {
        "arrived": arrived,
        "joint": robot.joint_names[i] if n else None,
        "error": float(err[i]) if n else 0.0,
        "speed": speed,
        "cause": None,
        "help": None,
        "line": None,
    }
    above = start_above_limits(task, result)
    if above is not None:
        out["start_above_limits"] = above
        if above["line"]:
            out["line"] = above["line"]
    if arrived or not n:
        return out
    unit = "m" if robot.joint_kinds[i] == "prismatic" else "rad"
    c_final = float(result.scale[-1]) if result.scheme == "time_scaling" else 1.0
    kp = float(gains.kp[i])
    tau = float(result.tau[-1, i])
    if speed > REST_SPEED or abs(c_final - 1.0) > 1e-6:
        j = max(0, int(np.searchsorted(result.t, result.t[-1] - REST_WINDOW)) - 1)
        fastest = int(np.argmax(np.abs(q - result.q[j])))
        moving = (
            f"still moving at the end of the run (|q̇| = {speed:.3g} on "
            f"{robot.joint_names[fastest]} at t = {result.t[-1]:.3g} s)"
        )
        vmax = np.asarray(result.velocity_max, dtype=float)
        at_limit = np.flatnonzero(np.abs(result.v[-1]) >= 0.99 * vmax)
        if at_limit.size:
            j = int(at_limit[0])
            moving += f", {robot.joint_names[j]} at its velocity limit {vmax[j]:.3g}"
        if result.scheme == "time_scaling" and abs(c_final - 1.0) > 1e-6:
            moving += f", time scaling's c = {c_final:.4g} not back to 1"
        cause = moving + ": the run is too short"
        hint = f"a longer --duration (now {duration:.3g} s)"
    elif tau >= robot.torque_max[i] - 1e-9 or tau <= robot.torque_min[i] + 1e-9:
        cause = f"its torque is held at the limit {tau:.4g} N m"
        hint = "more torque (--torque-max) or a goal the joint can hold (assumption (3))"
    else:
        g = robot.gravity_torque(q)[i]
        believed = task.controller_robot or robot
        g_hat = 0.0 if task.model == "diagonal" else float(believed.gravity_torque(q)[i])
        offset = abs(g - g_hat) / kp
        compensated = task.arrival is not None and task.arrival.friction
        band = 0.0 if compensated else float(robot.coulomb[i]) / kp
        slack = 1e-6 * err[i] + 1e-12
        if offset > 0 and err[i] <= offset + band + slack and offset >= band:
            cause = f"gravity offset g/k_p = {offset:.3g} {unit}" + (
                f" plus a Coulomb dead band of up to f_C/k_p = {band:.3g} {unit}" if band else ""
            )
            hint = (
                "--model diagonal+gravity (or full)"
                if task.model == "diagonal"
                else "--arrival all (integral action: the controller's gravity model is wrong)"
            )
        elif band > 0 and err[i] <= offset + band + slack:
            cause = f"Coulomb dead band f_C/k_p = {band:.3g} {unit}"
            hint = (
                "--arrival (friction compensation at standstill) or a larger --kp"
                if task.arrival is None
                else "the arrival stage's friction part (--arrival friction,...) or a larger --kp"
            )
        else:
            cause = (
                f"at rest, not explained by gravity (g/k_p = {offset:.3g} {unit}) or Coulomb "
                f"friction (f_C/k_p = {band:.3g} {unit})"
            )
            hint = "--arrival all (integral action) or --model full"
    out["cause"], out["help"] = cause, hint
    out["line"] = (
        f"{result.scheme} did not arrive: joint {robot.joint_names[i]} ends {err[i]:.3g} {unit} "
        f"from the goal ({cause}); try {hint}"
    ) + ("" if above is None or not above["line"] else "; " + above["line"])
    return out


#: a start above the limits: the reference is inside once |q̇_d,i| ≤ (1 + this) v_i on every
#: joint, and must stay so (the plan layer's bound on every reference)
INSIDE_TOLERANCE = 1e-9
#: ... and the arm, once inside, must stay within this × v_i (the arm matrix's bound on the
#: arm itself, which lags its reference)
ARM_INSIDE_RATIO = 1.05


def start_above_limits(task: Task, result: SimulationResult) -> dict[str, Any] | None:
    """The verdict's block for a start above a velocity limit (None for a start within them).

    The run necessarily begins beyond the limits (``max_velocity_ratio`` of the summary
    starts at the start's ratio), so it is judged from the moment the reference is back
    inside, max_i |q̇_d,i|/v_i ≤ 1 + :data:`INSIDE_TOLERANCE`: from then on the reference must
    stay within 1 + :data:`INSIDE_TOLERANCE` and the arm, which lags it, within
    :data:`ARM_INSIDE_RATIO`. Returns ``start_velocity_ratio`` (the start's max_i |q̇₀,i|/v_i),
    ``reference_inside_at`` [s] (None: never), ``max_reference_velocity_ratio_inside`` and
    ``max_velocity_ratio_inside`` (the reference's and the arm's largest ratio from then on),
    ``arm_inside_at`` [s] (the first time the arm itself is within 1 + :data:`INSIDE_TOLERANCE`;
    None: never), and ``line``: None, or the one line that says the motion left the limits
    again after it got inside."""
    limits = task_limits(task)
    v0 = start_velocity(task)
    start = float(np.max(limits.velocity_ratio(v0), initial=0.0))
    if start <= 1.0:
        return None
    ref = np.max(limits.velocity_ratio(result.v_ref), axis=1, initial=0.0)
    arm = np.max(limits.velocity_ratio(result.v), axis=1, initial=0.0)
    ref_in = np.flatnonzero(ref <= 1.0 + INSIDE_TOLERANCE)
    arm_in = np.flatnonzero(arm <= 1.0 + INSIDE_TOLERANCE)
    out: dict[str, Any] = {
        "start_velocity_ratio": start,
        "reference_inside_at": float(result.t[ref_in[0]]) if ref_in.size else None,
        "arm_inside_at": float(result.t[arm_in[0]]) if arm_in.size else None,
        "max_reference_velocity_ratio_inside": None,
        "max_velocity_ratio_inside": None,
        "line": None,
    }
    if not ref_in.size:
        return out
    k0 = int(ref_in[0])
    at = out["reference_inside_at"]
    problems = []
    for key, series, bound, what in (
        ("max_reference_velocity_ratio_inside", ref, 1.0 + INSIDE_TOLERANCE, "its reference"),
        ("max_velocity_ratio_inside", arm, ARM_INSIDE_RATIO, "the arm"),
    ):
        k = k0 + int(np.argmax(series[k0:]))
        out[key] = float(series[k])
        if series[k] > bound:
            who = "it" if key.startswith("max_reference") else "the reference"
            problems.append(
                f"{what} went beyond a velocity limit after {who} got inside at "
                f"t = {at:.4g} s ((1 + {series[k] - 1.0:.2g}) × v_max at t = {result.t[k]:.4g} s)"
            )
    if problems:
        out["line"] = f"{result.scheme} started at {start:.4g} × v_max: " + "; ".join(problems)
    return out


def parse_schemes(text: str | Sequence[str]) -> tuple[str, ...]:
    """'all', one name, or a comma list -> a tuple of scheme names (validated)."""
    items = [text] if isinstance(text, str) else list(text)
    names: list[str] = []
    for item in items:
        for part in item.split(","):
            part = part.strip()
            if part == "all":
                names.extend(ALL_SCHEMES)
            elif part in SCHEMES:
                names.append(part)
            else:
                raise SettingsError("scheme", part, "expected all or one of " + ", ".join(SCHEMES))
    return tuple(dict.fromkeys(names))


def loop_controller(
    task: Task, scheme: str = "time_scaling", path_tol: float = math.inf
) -> LoopController:
    """The controller of ``scheme`` for a loop the robot owns
    (:class:`~timescale.control.loop.LoopController`, ros2_control's configure step):
    :meth:`LoopController.for_task <timescale.control.loop.LoopController.for_task>`, the plan,
    model, gains and limits :func:`run` would use for ``task`` (:meth:`Task.controller`),
    sampled at ``task.rate`` (1 kHz when the task has none), with its goal band and
    ``path_tol`` [rad]."""
    from timescale.control.loop import LoopController

    return LoopController.for_task(task, scheme, path_tol)


#: the control rate [Hz] :func:`loop_controller` assumes for a task without one
LOOP_RATE = 1000.0


#: the phase-plane segments N of a retarget's plan (:class:`Replanner`), against
#: :data:`~timescale.plan.optimum.DEFAULT_GRID` for a task's own
RETARGET_GRID = 64


@dataclass(frozen=True, eq=False)
class Replanner:
    """A task's controller for one scheme, and the new controllers of a retarget
    (:meth:`LoopController.retarget <timescale.control.loop.LoopController.retarget>`):
    ``replanner(start, start_velocity, goal, via)`` re-plans only what a new goal changes.

    What a new goal changes, repeated here by the functions :func:`setup` calls: the path
    (:func:`goal_path`: a moving start's lead-in along q̇₀ blended into the waypoints, the
    waypoints' checks, the gravity margin (3) along it), the nominal plan along it
    (:func:`goal_plan`: the torque left after gravity and friction at each node, the velocity
    caps along the path), the arm bound's samples along the path (its torque left for braking,
    its coupling) and the controllers (:func:`goal_controllers`).

    What it keeps (:attr:`arm`, the task's :class:`ArmPart` from :func:`setup`): m̂ and the
    nominal model, the gains (a running loop's stiffness must not jump at a retarget, and its
    Dahl–Nielsen α stays the one it started with), the plan's limits (the following
    acceleration needs only the gains) and the rate. Nor does it repeat the checks of the step
    against the loop's rate (:func:`check_step`, :func:`auto_dt`): in a loop the robot owns the
    period, and those checks only size a simulation's integration step.

    The plan is computed on ``grid`` phase-plane segments (:data:`RETARGET_GRID`) instead of
    :data:`~timescale.plan.optimum.DEFAULT_GRID`: the passes' cost goes as N (and so do the
    gravity evaluations at the nodes), the t_f's error as N⁻²; the README's *Into a robot's
    loop* gives the difference measured on UR5 and on the paper's arm.
    """

    task: Task  #: the task the loop was configured from (one scheme, a rate)
    arm: ArmPart  #: the per-arm part kept across retargets
    controller: Controller  #: the task's own controller (its plan on the task's grid)
    grid: int = RETARGET_GRID  #: the phase-plane segments of a retarget's plan

    @property
    def scheme(self) -> str:
        return self.task.schemes[0]

    def __call__(
        self,
        start: np.ndarray,
        start_velocity: np.ndarray | None,
        goal: np.ndarray,
        via: Sequence[np.ndarray] = (),
    ) -> Controller:
        """The controller of a new goal (and via points) from ``start`` [rad] moving at
        ``start_velocity`` [rad/s] (None: at rest), shapes (n,): the task's, with these, built
        by the per-goal part only. Bad waypoints or a start velocity above a limit: one line
        (:func:`goal_path`), before anything is planned.

        A start velocity above a velocity limit to rounding (a reference coasting at a cap)
        is taken into the limits by :func:`into_velocity_caps`."""
        if start_velocity is not None:
            start_velocity = into_velocity_caps(start_velocity, self.arm.own.velocity_max)
        task = dataclasses.replace(
            self.task,
            start=start,
            start_velocity=start_velocity,
            goal=goal,
            via=list(via),
            # a moving start's lead-in is a blend, whatever path the task took (moving_start)
            path=self.task.path if start_velocity is None else None,
        )
        path = goal_path(task, self.arm)
        plan = goal_plan(task, path, self.arm, self.grid)
        return goal_controllers(task, plan, self.arm).controllers[self.scheme]
