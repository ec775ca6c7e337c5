"""The set-up of a task: plans, duration, step and controllers (:func:`setup`, the one preparation
of ``run`` and ``run_batch``; its per-goal part :func:`goal_path`, :func:`goal_plan`,
:func:`goal_controllers`), :class:`Task` (the settings with what builds their controllers),
:func:`loop_controller` and :class:`Replanner` (a loop's retarget).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from timescale.control import SCHEMES, Controller, Gains
from timescale.control.arrival import Arrival, ArrivalPart
from timescale.control.base import ArmBound

if TYPE_CHECKING:
    from timescale.control.loop import LoopController
from timescale.exceptions import (
    SettingsError,
)
from timescale.experiment.defaults import (
    STEPS_PER_PHASE,
    ArmPart,
    arm_bound,
    arm_part,
    auto_dt,
    default_duration,
    motion_dt,
    nominal_plan,
    phase_dt,
    quickest_plan,
)
from timescale.experiment.path import moving_start, task_path
from timescale.experiment.statics import check_gravity_margin, check_step
from timescale.experiment.task import (
    DEFAULT_DT,
    GAIN_RULES,
    LINE_ROWS,
    PLANS,
    TaskSettings,
    check_model_friction,
    start_speed,
    task_limits,
)
from timescale.model.nominal import MODELS, make_model
from timescale.model.robot import Robot
from timescale.plan.base import Plan
from timescale.plan.limits import Limits
from timescale.plan.line_plan import NominalPlan
from timescale.plan.optimum import DEFAULT_GRID, check_torque_margin
from timescale.plan.path import JointPath, LinePath
from timescale.sim.common import control_step
from timescale.sim.plant import Plant, make_plant


@dataclass(frozen=True, eq=False)
class Task(TaskSettings):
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
    :class:`~timescale.plan.base.Plan` itself), and Dahl–Nielsen's velocity profile (42) is
    read off it (the nominal plan's, with the diagonal m̂, asked the full model for more braking
    than its torque rows allow: talos' σ̇ reached 2.4 × v_1 at a turn, 0.091 rad off the path).
    ``optimum_margin`` ∈ [0, 1): with ``plan="optimum"``, the share of the torque left after
    gravity and Coulomb friction that the followed optimum leaves to feedback (default
    :data:`OPTIMUM_MARGIN`), and with ``derived_limits`` the same share of the nominal plan
    (:func:`nominal_plan`, whose rows are the URDF's); the controllers and the actuators
    keep the full limits, and the optimum the summary and the benchmark compare against is
    the one without a margin.
    ``line_rows`` (one of :data:`LINE_ROWS`; with ``derived_limits``): the torque rows of the
    nominal plan on a straight line, "both" (the default: the nominal model's and the
    controller URDF's own at once, :func:`nominal_plan`, a reference the arm can follow where
    the coupling makes the nominal plan ask more than the arm has) or "nominal" (the nominal
    model's alone, the defaults before stop 32: the arm matrix's ``nominal_rows``
    configuration; the README's *The nominal plan*).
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

    @classmethod
    def paper_defaults(cls, robot: Robot, start: np.ndarray, goal: np.ndarray, **kw: Any) -> Task:
        """The paper's configuration on any arm: the diagonal model (4) without gravity or
        friction, no arrival stage (eqs. 28, 33–35 as written), k_p = m̂ ω², k_v = 2 m̂ ω with
        ω = 40 rad/s (:meth:`Gains.from_bandwidth`), the nominal bang-bang plan under the
        task's own limits only (no :func:`derived_limits`; ``line_rows="nominal"``), dt = 1e-4 s.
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
            line_rows="nominal",
        )
        settings.update(kw)
        return cls(robot, start, goal, **settings)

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
    if task.line_rows not in LINE_ROWS:
        raise SettingsError("line_rows", task.line_rows, "expected one of " + ", ".join(LINE_ROWS))
    if not (math.isfinite(task.goal_tol) and task.goal_tol > 0):
        raise SettingsError("goal_tol", task.goal_tol, "the goal tolerance must be positive")
    if task.dt is not None and not (math.isfinite(task.dt) and task.dt > 0):
        raise SettingsError("dt", task.dt, "the integration step must be positive")
    check_torque_margin(task.optimum_margin, "optimum_margin")  # before any plan is made
    path = goal_path(task)
    arm = arm_part(task, path)
    if start_speed(task) > 0.0:  # the lead-in sized again by the plan's own limits and m̂
        path = goal_path(task, arm)
    return path, arm, goal_plan(task, path, arm)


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


@dataclass(frozen=True, eq=False)
class Setup:
    """Everything a task's simulations need, built and checked before any of them runs
    (:func:`setup`): the one preparation :func:`run` and :func:`run_batch` share."""

    plan: NominalPlan  #: the nominal plan
    m_hat: np.ndarray  #: m̂ [kg m^2], (n,)
    gains: Gains
    #: each scheme's controller, in the task's order
    controllers: dict[str, Controller]
    followed: Plan  #: the plan every scheme follows (Dahl–Nielsen: its profile (42))
    duration: float  #: simulated [s]
    dt: float  #: the integration step [s]
    velocity_max: np.ndarray  #: the task's own velocity limits, (n,): the ratios' reference
    plant_settings: dict[str, Any]  #: the plant's summary (checked before any run)
    #: the per-arm part, its gains those of the controllers (what a retarget keeps)
    arm: ArmPart
    notes: tuple[str, ...] = ()  #: one-line notes for the summary


def setup(task: Task) -> Setup:
    """Validate ``task`` and build its plans, gains, step, duration and controllers.

    Each scheme runs for the plan it follows (the optimum under ``plan="optimum"``, Dahl–Nielsen's
    profile (42) read off it too): the default duration is :func:`default_duration` of the
    longest of the followed plan and, with Dahl–Nielsen in the task, the nominal plan, and a
    given one may not be shorter; the default step resolves both (:func:`motion_dt`,
    :func:`phase_dt`) and the closed loop (:func:`auto_dt`); the nominal plan is kept in both
    for Dahl–Nielsen, as when it followed that plan, so that no run's step changes.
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
    followed: Plan  #: the plan every scheme follows (Dahl–Nielsen: its profile (42))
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
        margin = task.optimum_margin  # feedback's share (checked with the task: _prepared)
        if isinstance(plan.path, LinePath):
            followed = time_optimal_line(
                believed,
                plan.path.start,
                plan.path.goal,
                s0=plan.path.s0,
                limits=limits,
                torque_margin=margin,
            )
        else:
            followed = time_optimal_path(
                believed,
                plan.path,
                limits=limits,
                start_speed=start_speed(task),
                torque_margin=margin,
            )
        followed_limits = limits
    bound = arm_bound(task, m_hat, plan.path, own)
    controllers = {
        scheme: make_controller(
            scheme,
            followed,
            gains,
            m_hat,
            task.robot,
            task.model,
            task.model_friction,
            task.controller_robot,
            task.arrival,
            followed_limits,
            bound,
        )
        for scheme in task.schemes
    }
    return GoalPart(gains, followed, controllers)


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


def moved_task(
    task: Task,
    start: np.ndarray,
    start_velocity: np.ndarray | None,
    goal: np.ndarray,
    via: Sequence[np.ndarray] = (),
    velocity_max: np.ndarray | None = None,
) -> Task:
    """``task`` from ``start`` [rad] moving at ``start_velocity`` [rad/s] (None or zeros: at
    rest), shapes (n,), to ``goal`` through ``via``: the one rule of both retargets (the loop's,
    :class:`Replanner`, and the simulated run's, :func:`~timescale.experiment.runs.retarget_task`).
    The start velocity is taken into ``velocity_max`` (default the task's own limits) to
    rounding by :func:`into_velocity_caps`, and a moving start's path is the blended lead-in
    (``path=None``: :func:`moving_start`, whatever path the task took)."""
    v = None
    if start_velocity is not None:
        vmax = task_limits(task).velocity_max if velocity_max is None else velocity_max
        v = into_velocity_caps(np.array(start_velocity, dtype=float), vmax)
        if not np.any(v != 0.0):
            v = None
    return dataclasses.replace(
        task,
        start=np.array(start, dtype=float),
        start_velocity=v,
        goal=np.array(goal, dtype=float),
        via=list(via),
        path=task.path if v is None else None,
    )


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

        The task is :func:`moved_task`'s (a start velocity above a limit to rounding taken
        into it, a moving start's path the blended lead-in)."""
        task = moved_task(self.task, start, start_velocity, goal, via, self.arm.own.velocity_max)
        path = goal_path(task, self.arm)
        plan = goal_plan(task, path, self.arm, self.grid)
        return goal_controllers(task, plan, self.arm).controllers[self.scheme]
