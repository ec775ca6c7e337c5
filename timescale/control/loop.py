"""A controller for a loop the robot owns, shaped like a ros2_control controller.

::

    ctrl = LoopController.for_task(task)                   # configure: plan, model, gains, limits
    ctrl.activate(time=clock(), q=q0, v=v0)                # from the current state
    while ctrl.state in ("moving", "settling"):
        q, v = robot.read()                                # state interfaces: position, velocity
        now = clock()
        robot.write(ctrl.update(now, now - last, q, v))    # command interface: effort
        last = now
    ctrl.deactivate()

The mapping onto ros2_control (a bridge that calls Python from a ``ControllerInterface``, or a
simulator's loop, drives it without glue; the README's *Into a robot's loop* says the same):

=========================  ================================================================
ros2_control                ``LoopController``
=========================  ================================================================
``on_configure``            :meth:`LoopController.for_task` (or
                            :func:`timescale.experiment.loop_controller`): the URDF, the joint
                            names, the task's plan, model, gains and limits, as ``run`` uses
                            them
``on_activate``             :meth:`activate` (time [s], the measured q, q̇)
``update(time, period)``    :meth:`update` (time, period [s], q [rad], q̇ [rad/s]) → τ [N m]
``on_deactivate``           :meth:`deactivate`
state interfaces            ``position``, ``velocity`` of each joint (the q, q̇ passed in)
command interface           ``effort`` of each joint (the τ returned)
``speed_scaling_factor``    :attr:`speed_scaling_factor`: c of eqs. (25)–(35), computed from
                            the torque limits, not read from outside; an operator's factor
                            read from outside is :meth:`set_speed_factor` (f, composed with c)
=========================  ================================================================

:meth:`update` uses the *measured* period: the internal state (c, ċ for time scaling) is advanced
from the previous update to ``time`` with the previous measurement held, whatever the interval
(a jittered or a missed tick only changes the interval), exactly as in
:class:`~timescale.control.sampled.SampledController`, and the reference's next-sample velocity
bound looks ``period`` ahead.

Allocation: in steady state :meth:`update` makes no allocation of its own (the measurement is
checked and copied into buffers made at construction, the state decided with NumPy's ``out=``
forms, the torque written into one buffer that every call returns; ``tests/test_loop.py``
measures it with tracemalloc). What the scheme's law allocates inside
:meth:`Controller.torque <timescale.control.base.Controller.torque>` is the law's (the compiled
law's call and its output copies, a few hundred bytes per tick, freed at once;
``timescale bench`` prints it). The reference, the error, c and ċ are computed when read, so a
loop that does not read them pays nothing for them; with a finite ``path_tol`` every update
evaluates the reference to decide ``aborted`` (a few small arrays).

**The external speed factor** f ∈ [0, 1] (:meth:`set_speed_factor`: an operator's override,
ros2_control's speed scaling read from outside) warps the plan's clock: the plan is sampled at
τ(t) with τ̇ = f (:func:`~timescale.control.kernels.plan_clock`), so the sample the law sees is
(s(τ), f ṡ(τ), f² s̈(τ) + ḟ ṡ(τ)) (:func:`~timescale.control.kernels.warp_sample`;
ros2_controllers #1906's s₂(t) = s₁(τ), v₂ = v₁ τ̇, a₂ = a₁ τ̇² + v₁ τ̈), and time scaling's c
acts on top of it (σ = c s(τ), eq. 25). f follows the set point f* at a bounded rate
|ḟ| ≤ r (``speed_factor_rate``), see :class:`LoopController`. The plan's times (the states
``moving``/``settling``, the arrival parts' t_f: damping, integral action, the braking law) are
on the plan clock τ (:attr:`plan_time`): a paused arm is ``moving``, not ``settling``.
:meth:`cancel` brakes along the path (f* = 0) and holds. With f = 1 throughout nothing of this
runs: the torques are those without the factor, bit for bit.

**A new goal mid-motion** (:meth:`retarget`): a new plan from the reference's state (q_d,
q̇_d), a path that leaves q_d along q̇_d (the moving start of
:func:`timescale.experiment.moving_start`), a new controller whose clock starts at the
retarget; the reference's position and velocity go on without a jump. Not while a speed
factor acts, nor after :meth:`cancel`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any, ClassVar, Protocol

import numpy as np

import timescale.control.kernels as K
from timescale import jit
from timescale.control.base import Controller
from timescale.exceptions import ConfigurationError, SettingsError

if TYPE_CHECKING:
    from timescale.model.robot import Robot
    from timescale.plan.base import Plan
    from timescale.plan.path import JointPath


_F64 = np.dtype(np.float64)


class Replanning(Protocol):
    """A task's controller and its re-planning for a new goal
    (:class:`timescale.experiment.Replanner` is one): :meth:`LoopController.retarget` calls it
    with the reference's state as the new start."""

    @property
    def controller(self) -> Controller: ...

    def __call__(
        self,
        start: np.ndarray,
        start_velocity: np.ndarray | None,
        goal: np.ndarray,
        via: Sequence[np.ndarray] = ...,
    ) -> Controller: ...


class Configurable(Protocol):
    """What :meth:`LoopController.for_task` needs of a task
    (:class:`timescale.experiment.Task` is one): its robot, goal band, control rate, the
    controller ``run`` would build for one of its schemes, and that controller with its
    re-planning (:class:`Replanning`)."""

    @property
    def robot(self) -> Robot: ...

    @property
    def goal_tol(self) -> float: ...

    @property
    def rate(self) -> float | None: ...

    def controller(self, scheme: str = ...) -> Controller: ...

    def replanner(self, scheme: str = ...) -> Replanning: ...


def joint_values(
    x: object,
    n: int,
    what: str,
    names: Sequence[str] = (),
    out: np.ndarray | None = None,
    scratch: np.ndarray | None = None,
) -> np.ndarray:
    """``x`` as a float array of shape (n,), checked: the wrong length or a value that is not
    finite is a :class:`ConfigurationError` naming it (and the joint, where ``names`` are
    given). With ``out`` (shape (n,), float64), the values are copied into it and it is
    returned; with ``scratch`` too (a 0-d float64 array), nothing is allocated for a float64
    array of the right shape."""
    arr = x if type(x) is np.ndarray and x.dtype == np.float64 else np.asarray(x, dtype=float)
    if arr.shape != (n,):
        raise ConfigurationError(what, list(np.ravel(arr)), f"expected {n} values")
    if out is None:
        out = arr
    else:
        np.copyto(out, arr)
    if scratch is None:
        square = float(np.dot(out, out))
    else:
        np.dot(out, out, out=scratch)
        square = scratch.item()
    if not math.isfinite(square):  # NaN or ±inf (or a |value| beyond 1e154 rad)
        bad = np.flatnonzero(~np.isfinite(out))
        if bad.size:
            i = int(bad[0])
            joint = names[i] if i < len(names) else None
            raise ConfigurationError(
                what, float(out[i]), f"values must be finite (value {i})", joint=joint
            )
    return out


def stop_rate(plan: Plan) -> float:
    """The default rate limit r [1/s] of the external speed factor: 1 / (t_f − t_peak), t_peak
    the last time the plan's ṡ is at its peak (on 1001 samples of [0, t_f]; the switch time t_s
    of a bang-bang plan, the end of the coast of a plan that coasts at its velocity cap). A
    pause from the peak speed then decelerates the path at r ṡ_peak, the plan's own mean
    deceleration from its peak to the goal, and takes as long as that braking.
    Shorter or longer is a choice (``speed_factor_rate``): time scaling holds the torque limits
    whatever r is (:class:`LoopController`)."""
    t_f = float(plan.duration)
    if not (math.isfinite(t_f) and t_f > 0.0):
        return 1.0
    times = np.linspace(0.0, t_f, 1001)
    _, sd, _ = plan.at_time(times)
    last = int(np.flatnonzero(sd >= (1.0 - 1e-9) * np.max(sd))[-1])
    stop = t_f - float(times[last])
    return 1.0 / max(stop, 1e-3 * t_f)


def pack_ramp(PS: np.ndarray, t: float, tau: float, f: float, target: float, rate: float) -> None:
    """Start the plan clock's ramp (kernels.plan_clock) in the slots PS: from τ(t) = ``tau``
    [s] and f(t) = ``f`` at t [s] toward the set point ``target`` at the rate limit ``rate``
    [1/s] (LoopController.set_speed_factor; the segmented runs' FactorPlan)."""
    PS[K.S_WT] = t
    PS[K.S_WTAU] = tau
    PS[K.S_WF] = f
    PS[K.S_WFT] = target
    PS[K.S_WRATE] = rate
    PS[K.S_WARP] = 1.0


def sample_at_times(sample: Any, t: object) -> tuple[Any, Any, Any]:
    """(s, ṡ, s̈) of a plan's scalar ``sample(t)`` at the time(s) t [s]: floats for a float,
    arrays of t's shape else (WarpedPlan, the segmented runs' FactorPlan)."""
    arr = np.asarray(t, dtype=float)
    if arr.ndim == 0:
        return sample(float(arr))  # type: ignore[no-any-return]
    out = np.array([sample(float(x)) for x in arr.ravel()]).reshape(arr.shape + (3,))
    return out[..., 0], out[..., 1], out[..., 2]


class WarpedPlan:
    """``plan`` seen on the plan clock τ̇ = f of an external speed factor: ``sample(t)`` is the
    plan's sample at τ(t) composed with f(t), ḟ(t) (:func:`~timescale.control.kernels.warp_sample`),
    the clock read from the kernel's ``PS`` (:func:`~timescale.control.kernels.plan_clock`).
    A :class:`~timescale.plan.base.Plan` (``duration`` is the plan's t_f on its own clock):
    ``FastLaw.put_sample`` samples it for a plan the kernels do not evaluate themselves, and
    the scheme's ``reference`` reads it (:attr:`LoopController.desired`)."""

    def __init__(self, plan: Plan, PS: np.ndarray) -> None:
        self.plan = plan
        self.PS = PS
        # the compiled entry points (Numba's dispatcher types every argument of every call)
        self._clock = jit.entry(K.plan_clock, PS, 0.0)
        self._warp = jit.entry(K.warp_sample, 0.0, 0.0, 0.0, 0.0, 0.0)

    @property
    def path(self) -> JointPath:
        return self.plan.path

    @property
    def duration(self) -> float:
        return self.plan.duration

    def sample(self, t: float) -> tuple[float, float, float]:
        """(s, ṡ, s̈) at time t [s] on the warped clock [1, 1/s, 1/s^2]."""
        tau, f, fd = self._clock(self.PS, float(t))
        s, sd, sdd = self.plan.sample(tau)
        return self._warp(float(s), float(sd), float(sdd), f, fd)  # type: ignore[no-any-return]

    def at_time(self, t: object) -> tuple[object, object, object]:
        """(s, ṡ, s̈) at the time(s) t [s]: floats for a float, arrays of t's shape else."""
        return sample_at_times(self.sample, t)


class LoopController:
    """One scheme's controller, driven by a loop with its own clock (ros2_control's shape).

    Args:
        controller: any scheme (time scaling for a speed-scaling factor c ≠ 1).
        goal_tol: "arrived" needs max_i |q_goal,i − q_i| ≤ goal_tol [rad or m] …
        rest_tol: … and max_i |q̇_i| ≤ rest_tol [rad/s or m/s], after the plan's t_f.
        path_tol: "aborted" once max_i |e_p,i| (the arm against the scheme's reference) exceeds
            it [rad or m]; inf: never.
        joint_names: the joints' names, for the messages (default: none).
        speed_factor_rate: r [1/s], the rate limit of the external speed factor (|ḟ| ≤ r);
            None: :func:`stop_rate` of the plan.

    States: ``inactive`` (before :meth:`activate`, after :meth:`deactivate`), ``moving`` (the
    plan's clock τ before t_f, paused or not), ``settling`` (τ ≥ t_f, not yet at the goal),
    ``arrived`` (within ``goal_tol`` and at rest, not latched: a push away returns to
    ``settling``), ``aborted`` (the arm left the path tolerance; :meth:`update` then refuses to
    move it), ``stopping`` (after :meth:`cancel`, until f = 0 and the arm is within
    ``goal_tol`` of the held point and at rest within ``rest_tol``), ``cancelled`` (there:
    holding, not latched; :meth:`update` keeps holding, :meth:`set_speed_factor` is refused
    until :meth:`activate`).

    **The external speed factor** f (:meth:`set_speed_factor`). The plan is sampled on the
    clock τ̇ = f (module docstring). f follows its set point f* with a rate limit, |ḟ| ≤ r,
    reaching it in |f* − f| / r (:func:`~timescale.control.kernels.plan_clock`). Why a rate
    limit: the reference's velocity is q̇_d = a σ̇, σ̇ = ċ s + c f ṡ(τ) (eqs. 25–26 on the warped
    sample), continuous where f is; a step of f would step it by a c ṡ Δf. Its acceleration
    σ̈ = c̈ s + γ, γ = 2 ċ f ṡ + c (f² s̈ + ḟ ṡ) (27), takes bounded jumps (±r c ṡ at the ramp's
    ends), as the bang-bang plan's own s̈ does at its switch; a smooth filter would remove those
    too but reaches f* = 0 only asymptotically (a pause that never quite stops). The torque:
    with time scaling the c̈ interval (31)–(32) is computed from this sample, so the command
    τ = A c̈ + B stays inside the torque limits whatever f does, wherever the interval is not
    empty (the laws' rule, as without the factor); where the ramp asks more deceleration than
    the torque leaves (a pause during the plan's own full-torque braking) c takes the
    difference: c̈ held at its bound, c rises above 1 and the reference σ = c s(τ) brakes at the
    torque limit past s(τ_pause), then c's loop (35) brings it back to s(τ_pause) along the
    path; where the ramp up after a pause asks more acceleration than the torque leaves (a
    pause in the plan's own full-torque acceleration) c falls below 1 instead, and the arm
    arrives later than by the pause alone (``README``: +0.16 s on the paper's arm, none on
    UR5). And while c < 1 (the reference behind the plan, eq. 25), f = 0 freezes the plan
    point s(τ_p) but not c: the reference goes on to s(τ_p) at the pace of c's loop (35), so a
    pause takes 1/r and c's return to take hold. Plain tracking (22) reads the same sample,
    its feedforward k (f² s̈ + ḟ ṡ) + h: it knows no torque limit (the actuator's saturation (2)
    clips it, as without the factor), and the extra path acceleration is at most r ṡ. Dahl–Nielsen's reference runs on its own
    velocity profile (42) over the path, not on the plan's clock: the factor is refused for it.

    **cancel** (:meth:`cancel`). ``decelerate=True`` sets f* = 0 at the rate r: the reference
    decelerates along the path, σ̇ = c f ṡ(τ) + ċ s going to 0 as f does, the torque within the
    limits as for a pause (time scaling's c̈ interval), and the plan clock stops at τ_c, where
    f reaches 0; the arm then holds s(τ_c) (c → 1, eq. 35) — the point the reference stopped at
    (or, where the braking asked more than the torque allows, the point c brings it back to).
    ``decelerate=False``: f = 0 at once, the reference's path point held where it is (its
    velocity steps to ċ s: the arm brakes with what its torque leaves and is pulled back to that
    point).
    """

    STATES: ClassVar[tuple[str, ...]] = (
        "inactive",
        "moving",
        "settling",
        "arrived",
        "aborted",
        "stopping",
        "cancelled",
    )

    def __init__(
        self,
        controller: Controller,
        goal_tol: float = 1e-3,
        rest_tol: float = 1e-2,
        path_tol: float = math.inf,
        joint_names: Sequence[str] = (),
        speed_factor_rate: float | None = None,
    ) -> None:
        for name, val in (("goal_tol", goal_tol), ("rest_tol", rest_tol), ("path_tol", path_tol)):
            if not (isinstance(val, int | float) and val > 0 and not math.isnan(val)):
                raise SettingsError(name, val, "must be positive")
        if speed_factor_rate is None:
            speed_factor_rate = stop_rate(controller.plan)
        if not _positive(speed_factor_rate):
            raise SettingsError(
                "speed_factor_rate", speed_factor_rate, "must be positive and finite [1/s]"
            )
        n = self.n = controller.path.n
        self.joint_names = tuple(joint_names)
        self.goal_tol = float(goal_tol)
        self.rest_tol = float(rest_tol)
        self.path_tol = float(path_tol)
        self.state = "inactive"
        self.t0 = 0.0
        #: the clock of the last update [s], None before the first
        self.time: float | None = None
        self._deactivated = False
        # the buffers update() works in (it allocates nothing of its own in steady state)
        self._shape = (n,)
        # two measurement buffers (q, q̇ in one array, and views of its halves): a new
        # measurement is written into the spare one and becomes the current one only once
        # it passed its checks, so a refused one leaves the last good measurement as it was
        self._buffers = tuple((b, b[:n], b[n:]) for b in (np.zeros(2 * n), np.zeros(2 * n)))
        self._current = 0
        self._tau = np.zeros(n)  # the torque every update returns, written in place
        self._work = np.zeros(n)
        self._goal_band = np.full(n, self.goal_tol)
        self._rest_band = np.full(n, self.rest_tol)
        self._zeros = np.zeros(n)
        self._ones = np.ones(n)
        self._excess = np.zeros(())
        self.speed_factor_rate = float(speed_factor_rate)
        self._warped = False  # the plan is on the clock τ (kernels.S_WARP)
        self._install(controller)
        #: what :meth:`retarget` re-plans with (:meth:`for_task`)
        self._replan: Replanning | None = None
        #: one record per :meth:`retarget`: time [s], goal, via points, the new plan's t_f [s]
        self.retargets: list[dict[str, Any]] = []
        self._target = 1.0  # f*
        self._pending = False  # a new set point, seen at the next update
        self._jump = False  # cancel(decelerate=False): f = 0 at the next update
        self._cancelled = False
        self._hold = np.zeros(n)  # the path point a cancel holds, q_d(s(τ_c)) [rad]
        self._held = False  # f reached 0 after cancel: _hold is set

    def _install(self, controller: Controller) -> None:
        """Make ``controller`` the one :meth:`update` drives (construction, :meth:`retarget`):
        its goal and t_f, its compiled tick warmed up, the plan clock's slots of its kernel."""
        self.controller = controller
        self.goal = controller.path.goal.copy()
        self._t_final = float(controller.plan.duration)
        controller.warm_up()
        # the external speed factor: the plan clock lives in the slots of the kernel that
        # Controller.torque ticks (kernels.plan_clock); None for a law of the class's own
        self._fast = controller.fast()
        self._view: WarpedPlan | None = None
        self._warped = False
        if self._fast is not None:
            PS = self._fast.PS
            self._view = WarpedPlan(controller.plan, PS)
            self._plan_sample = self._fast.sample
            # the arrival parts' t_f (damping, braking law, integral action) as packed: on the
            # plan clock, kernels.clock_update shifts them by t − τ at every update
            PS[K.S_WDTF], PS[K.S_WBTF], PS[K.S_WITF] = PS[K.S_DTF], PS[K.S_BTF], PS[K.S_ITF]
            # the compiled entry point: Numba's dispatcher allocates as it types the arguments
            self._clock_update = jit.entry(K.clock_update, PS, 0.0)

    @classmethod
    def for_task(
        cls, task: Configurable, scheme: str = "time_scaling", path_tol: float = math.inf
    ) -> LoopController:
        """ros2_control's configure step: the controller of ``scheme`` with the plan, model,
        gains and limits ``run`` would use for ``task``, sampled at ``task.rate`` (1 kHz when
        the task has none), its goal band ``task.goal_tol`` and ``path_tol`` [rad]. The task
        is kept, with the parts of its setup that do not depend on the goal: :meth:`retarget`
        re-plans from them (:class:`Replanning`)."""
        return cls.from_replanner(
            task.replanner(scheme), task.goal_tol, path_tol, task.robot.joint_names
        )

    @classmethod
    def from_replanner(
        cls,
        replan: Replanning,
        goal_tol: float = 1e-3,
        path_tol: float = math.inf,
        joint_names: Sequence[str] = (),
    ) -> LoopController:
        """A loop on ``replan``'s controller that :meth:`retarget` re-plans with (``replan``:
        :meth:`Task.replanner <timescale.experiment.Task.replanner>`, built once; the
        controller is reset at :meth:`activate`, so loops made from one replanner may run one
        after another, not at once)."""
        loop = cls(replan.controller, goal_tol=goal_tol, path_tol=path_tol, joint_names=joint_names)
        loop._replan = replan
        return loop

    def retarget(self, goal: np.ndarray, via: Sequence[np.ndarray] | None = None) -> float:
        """A new goal (and via points) from now on: the new plan starts from the reference's
        state at the last update, so the reference's position and velocity go on without a
        jump. Returns the new plan's t_f [s].

        The reference (q_d, q̇_d) of the last update (:attr:`desired`) becomes the start and
        the start velocity of the task (``Task(start=q_d, start_velocity=q̇_d, goal=goal,
        via=via)``, the rest of the task as given to :meth:`for_task`): a path that leaves q_d
        along q̇_d (:func:`timescale.experiment.moving_start`) and a plan that starts at
        ṡ(0) = |q̇_d|, so q_d,new(0) = q_d and q̇_d,new(0) = q̇_d. Only what the goal changes is
        built anew (:class:`timescale.experiment.Replanner`: the path, the plan on
        :data:`~timescale.experiment.RETARGET_GRID` segments, the arm bound along the path, the
        scheme's controller); the loop's gains, nominal model and rate are kept: its stiffness
        does not jump. The new controller's clock starts at the last update; time scaling's c
        starts again at 1 with ċ = 0, which keeps σ̇ = ṡ(0) = |q̇_d| (c itself is a ratio to the
        plan it scales, not a state of the arm). Recorded in :attr:`retargets`. Its cost on UR5
        is in the README's *Into a robot's loop* (``timescale bench --only loop``).

        Raises:
            ConfigurationError: before the first update, not active, aborted or cancelled, a
                controller not built by :meth:`for_task`, while the speed factor is not 1 (the
                reference's velocity is on the warped clock: resume first), a goal or via point
                outside the joint limits (the task's own checks, one line naming the joint).
        """
        state = self.state
        if state in ("inactive", "aborted"):
            self._refuse(state)
        if self._replan is None:
            raise ConfigurationError(
                "retarget", None, "needs a controller built by for_task (it plans from the task)"
            )
        if self.time is None:
            raise ConfigurationError("retarget", None, "update at least once before retargeting")
        if self._cancelled:
            raise ConfigurationError("retarget", state, "the motion was cancelled")
        if self._pending or self._target != 1.0 or self.speed_factor != 1.0:
            raise ConfigurationError(
                "retarget",
                self.speed_factor,
                "while an external speed factor acts: set it back to 1 first",
            )
        q_d, v_d = self.desired
        via_points = [] if via is None else list(via)
        # at rest where q̇_d = 0: the replanner's rule (experiment.preparation.moved_task)
        controller = self._replan(
            q_d.copy(), v_d.copy(), np.asarray(goal, dtype=float).copy(), via_points
        )
        controller.reset()
        self._install(controller)
        self.t0 = self.time
        self.state = "moving"
        self.retargets.append(
            {
                "time": float(self.time),
                "goal": self.goal.tolist(),
                "via": [np.asarray(x, dtype=float).tolist() for x in via_points],
                "t_final": self._t_final,
            }
        )
        return self._t_final

    # ---- lifecycle --------------------------------------------------------------------------
    def activate(self, time: float, q: np.ndarray, v: np.ndarray) -> None:
        """Start the plan's clock at ``time`` [s] from the measured state (q [rad], q̇ [rad/s])."""
        time = _finite_time(time)
        _, q_new, v_new = self._buffers[1 - self._current]
        joint_values(q, self.n, "q", self.joint_names, q_new)
        joint_values(v, self.n, "v", self.joint_names, v_new)
        self._current = 1 - self._current
        self.controller.reset()
        self._unwarp()
        self.t0 = time
        self.time = None
        self._deactivated = False
        self.state = "moving"

    def deactivate(self) -> None:
        """Stop: :meth:`update` refuses to run until :meth:`activate` is called again."""
        self.state = "inactive"
        self._deactivated = True

    def set_speed_factor(self, factor: float) -> None:
        """The operator's speed factor f* ∈ [0, 1] (0: pause along the path, 1: the plan's
        speed), followed by f from the next :meth:`update` on at the rate limit
        ``speed_factor_rate`` (:class:`LoopController`). :meth:`activate` sets it back to 1.

        Raises:
            ConfigurationError: not a finite number in [0, 1]; the controller is cancelled,
                inactive or aborted; the scheme cannot take it (Dahl–Nielsen, a law of its
                own).
        """
        if not (_number(factor) and 0.0 <= factor <= 1.0):  # NaN fails too
            raise ConfigurationError(
                "speed_factor", factor, "must be a finite number in [0, 1] (0 pauses, 1: the plan)"
            )
        self._may_warp("speed_factor", factor)
        if self._cancelled:
            raise ConfigurationError(
                "speed_factor",
                factor,
                "the controller was cancelled (it holds): activate it again before moving it",
            )
        self._target = float(factor)
        self._pending = True

    def cancel(self, decelerate: bool = True) -> None:
        """Stop the motion and hold (:class:`LoopController`): ``decelerate`` brakes along the
        path (f* = 0 at the rate limit), else the reference's path point is held at once
        (f = 0 at the next :meth:`update`). The state is ``stopping``, then ``cancelled``;
        :meth:`update` keeps holding until :meth:`activate` or :meth:`deactivate`.

        Raises:
            ConfigurationError: the controller is inactive or aborted; the scheme cannot take
                the factor (Dahl–Nielsen, a law of its own).
        """
        self._may_warp("cancel", decelerate)
        self._cancelled = True
        self._target = 0.0
        self._pending = True
        if not decelerate:
            self._jump = True

    def _may_warp(self, what: str, value: object) -> None:
        """Refuse a speed factor where it cannot act (one line)."""
        state = self.state
        if state == "inactive" or state == "aborted":
            self._refuse(state)
        if self._fast is None or self.controller.scheme == "dahl_nielsen":
            raise ConfigurationError(
                what,
                value,
                f"{self.controller.scheme or type(self.controller).__name__} does not run on "
                "the plan's clock (Dahl–Nielsen follows its own profile (42)): no speed factor",
            )

    def _rebase(self, t: float) -> None:
        """Start f's ramp toward the set point at t [s] (kernels.plan_clock), from τ(t), f(t)."""
        self._pending = False
        fast = self._fast
        if fast is None:
            return
        PS = fast.PS
        if self._warped:
            tau, f, _ = K.plan_clock(PS, t)
        elif self._target == 1.0 and not self._jump:
            return  # f = 1 throughout: the plan's own clock, bit for bit
        else:
            tau, f = t, 1.0
        if self._jump:
            f = 0.0
            self._jump = False
        pack_ramp(PS, t, tau, f, self._target, self.speed_factor_rate)
        if not fast.bang_bang:  # FastLaw.put_sample samples the plan on the clock
            fast.sample = self._view.sample  # type: ignore[union-attr]
        self._warped = True

    def _unwarp(self) -> None:
        """Back to the plan's own clock, f = f* = 1, not cancelled (activate)."""
        self._target = 1.0
        self._pending = self._jump = self._cancelled = self._held = False
        if self._warped and self._fast is not None:
            PS = self._fast.PS
            PS[K.S_WARP] = 0.0
            PS[K.S_DTF], PS[K.S_BTF], PS[K.S_ITF] = PS[K.S_WDTF], PS[K.S_WBTF], PS[K.S_WITF]
            self._fast.sample = self._plan_sample
        self._warped = False

    # ---- the loop ---------------------------------------------------------------------------
    def update(self, time: float, period: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """The torque τ [N m], shape (n,), to hold until the next update, from the clock ``time``
        [s], the measured ``period`` since the last update [s] and the measured joint positions
        q [rad] and velocities q̇ [rad/s], shape (n,) each.

        The array returned is the same at every call, overwritten by the next one (copy it to
        keep it).

        Raises:
            ConfigurationError: not activated, deactivated or aborted; a period ≤ 0 or not
                finite; a time that is not finite, before :meth:`activate` or that goes back;
                q or q̇ of the wrong shape or not finite.
        """
        state = self.state
        if state == "inactive" or state == "aborted":
            self._refuse(state)
        if not _positive(period):
            raise ConfigurationError("period", period, "must be positive and finite [s]")
        if not _number(time) or not math.isfinite(time) or time < self.t0:
            raise ConfigurationError(
                "time", time, f"must be finite and not before activate's {self.t0:g} s [s]"
            )
        last = self.time
        if last is not None and time < last:
            raise ConfigurationError("time", time, f"must never go back (last {last:g} s) [s]")
        shape = self._shape
        qv_new, q_new, v_new = self._buffers[1 - self._current]
        if (
            type(q) is np.ndarray
            and type(v) is np.ndarray
            and q.dtype == _F64
            and v.dtype == _F64
            and q.shape == shape
            and v.shape == shape
        ):  # the loop's usual case: one copy each and one finiteness test for both
            np.copyto(q_new, q)
            np.copyto(v_new, v)
            np.dot(qv_new, qv_new, out=self._excess)
            if not math.isfinite(self._excess.item()):  # which one: the check says it
                joint_values(q, self.n, "q", self.joint_names)
                joint_values(v, self.n, "v", self.joint_names)
        else:
            joint_values(q, self.n, "q", self.joint_names, q_new, self._excess)
            joint_values(v, self.n, "v", self.joint_names, v_new, self._excess)
        self._current = 1 - self._current  # the new measurement passed: it is the current one
        q, v = q_new, v_new
        ctrl = self.controller
        ctrl.period = period  # the next-sample velocity bound looks one period ahead
        t = time - self.t0
        if self._pending:
            self._rebase(t)
        if self._warped:  # the plan's times on its clock τ (1: τ ≥ t_f, + 2: f = 0)
            phase = self._clock_update(self._fast.PS, t)  # type: ignore[union-attr]
        else:
            phase = 0 if t < self._t_final else 1
        np.copyto(self._tau, ctrl.torque(t, q, v))
        self.time = time
        if self.path_tol < math.inf and self._path_error() > self.path_tol:
            self.state = "aborted"
        elif self._cancelled:
            self.state = "cancelled" if phase >= 2 and self._holding(q, v) else "stopping"
        elif phase & 1 == 0:
            self.state = "moving"
        elif self._within_bands(q, v):
            self.state = "arrived"
        else:
            self.state = "settling"
        return self._tau

    def _within_bands(self, q: np.ndarray, v: np.ndarray) -> bool:
        """max_i |q_goal,i − q_i| ≤ goal_tol and max_i |q̇_i| ≤ rest_tol, without an allocation
        (NumPy's reductions allocate; a dot product into a 0-d array does not)."""
        return self._within(q, self.goal, self.goal_tol, self._goal_band) and self._within(
            v, self._zeros, self.rest_tol, self._rest_band
        )

    def _holding(self, q: np.ndarray, v: np.ndarray) -> bool:
        """After a cancel, with f = 0: the arm within the bands of the held point q_d(s(τ_c))
        (where c returns to, eq. 35) and at rest."""
        if not self._held:  # the plan clock just stopped at τ_c
            s = self.controller.plan.sample(self.plan_time)[0]
            np.copyto(self._hold, self.controller.path(np.array([s]))[0])
            self._held = True
        return self._within(q, self._hold, self.goal_tol, self._goal_band) and self._within(
            v, self._zeros, self.rest_tol, self._rest_band
        )

    def _within(self, x: np.ndarray, ref: np.ndarray, tol: float, band: np.ndarray) -> bool:
        """max_i |ref_i − x_i| ≤ tol (``band``: tol for every joint). The Euclidean norm of
        the difference decides alone where it can (max_i |d_i| ≤ ‖d‖₂ ≤ sqrt(n) max_i |d_i|);
        between the two, Σ_i max(|d_i| − tol, 0) = 0 does."""
        w, excess = self._work, self._excess
        np.subtract(ref, x, out=w)
        np.dot(w, w, out=excess)
        square = excess.item()
        if square <= tol * tol:
            return True
        if square > self.n * tol * tol:
            return False
        np.abs(w, out=w)
        np.subtract(w, band, out=w)
        np.maximum(w, self._zeros, out=w)
        np.dot(w, self._ones, out=excess)
        return excess.item() == 0.0  # type: ignore[no-any-return]

    def _refuse(self, state: str) -> None:
        if state == "aborted":
            why = (
                f"the controller aborted: the arm left the path tolerance {self.path_tol:g} at "
                f"t = {self.plan_time:g} s; activate it again before driving it"
            )
        elif self._deactivated:
            why = "the controller was deactivated: activate it again before driving it"
        else:
            why = "the controller is inactive: activate(time, q, v) it before driving it"
        raise ConfigurationError("update", state, why)

    # ---- what the loop can read -------------------------------------------------------------
    @property
    def plan_time(self) -> float:
        """The plan's clock τ at the last update [s] (0 before the first): the time since
        :meth:`activate` while the speed factor stayed 1, less where it was lower."""
        if self.time is None:
            return 0.0
        if self._warped:
            return float(self._fast.PS[K.S_WNOW])  # type: ignore[union-attr]
        return self.time - self.t0

    @property
    def speed_factor(self) -> float:
        """The external speed factor f at the last update (1 unless set, :meth:`set_speed_factor`)."""
        if self.time is None or not self._warped:
            return 1.0
        return float(self._fast.PS[K.S_WFNOW])  # type: ignore[union-attr]

    @property
    def speed_factor_target(self) -> float:
        """Its set point f* (0 after :meth:`cancel`)."""
        return self._target

    @property
    def torque(self) -> np.ndarray:
        """The torque of the last update [N m], shape (n,) (zeros before the first)."""
        return self._tau.copy()

    @property
    def position(self) -> np.ndarray:
        """The joint positions measured at the last update [rad], shape (n,)."""
        return self._buffers[self._current][1].copy()

    @property
    def velocity(self) -> np.ndarray:
        """The joint velocities measured at the last update [rad/s], shape (n,)."""
        return self._buffers[self._current][2].copy()

    @property
    def speed_scaling_factor(self) -> float:
        """c at the last update (eq. 25; 1 for the schemes without time scaling)."""
        if self.controller.scheme != "time_scaling":
            return 1.0
        return float(self.controller.state[0])

    @property
    def speed_scaling_rate(self) -> float:
        """ċ at the last update [1/s] (0 for the schemes without time scaling)."""
        if self.controller.scheme != "time_scaling":
            return 0.0
        return float(self.controller.state[1])

    @property
    def desired(self) -> tuple[np.ndarray, np.ndarray]:
        """The scheme's reference (q_d [rad], q̇_d [rad/s]) at the last update, shape (n,) each
        (:meth:`Controller.reference <timescale.control.base.Controller.reference>`)."""
        ctrl = self.controller
        t = np.array([0.0 if self.time is None else self.time - self.t0])
        if not self._warped:
            q_d, v_d = ctrl.reference(t, ctrl.state[None, :])
            return q_d[0], v_d[0]
        plan = ctrl.plan
        ctrl.plan = self._view  # type: ignore[assignment]  # the scheme's reference on the clock
        try:
            q_d, v_d = ctrl.reference(t, ctrl.state[None, :])
        finally:
            ctrl.plan = plan
        return q_d[0], v_d[0]

    @property
    def error(self) -> np.ndarray:
        """e_p = q_d − q at the last update [rad], shape (n,), against the scheme's own
        reference (:attr:`desired`)."""
        return self.desired[0] - self._buffers[self._current][1]

    def _path_error(self) -> float:
        return float(np.max(np.abs(self.error), initial=0.0))


def _number(x: object) -> bool:
    """A real number (bool aside), without an allocation for a float."""
    return type(x) is float or (
        isinstance(x, int | np.integer | np.floating) and type(x) is not bool
    )


def _positive(x: object) -> bool:
    """A positive, finite number."""
    return _number(x) and 0.0 < x < math.inf  # type: ignore[operator]  # NaN fails too


def _finite_time(time: float) -> float:
    if not _number(time) or not math.isfinite(time):
        raise ConfigurationError("time", time, "must be a finite number [s]")
    return float(time)
