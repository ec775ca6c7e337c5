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
                            the torque limits, not read from outside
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

What this does not do yet (issue 22): start from a moving state, retarget the goal, an external
speed factor, ``cancel``; those need changes of the laws.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, ClassVar, Protocol

import numpy as np

from timescale.control.base import Controller
from timescale.exceptions import ConfigurationError, SettingsError

if TYPE_CHECKING:
    from timescale.model.robot import Robot


_F64 = np.dtype(np.float64)


class Configurable(Protocol):
    """What :meth:`LoopController.for_task` needs of a task
    (:class:`timescale.experiment.Task` is one): its robot, goal band, control rate, and the
    controller ``run`` would build for one of its schemes."""

    @property
    def robot(self) -> Robot: ...

    @property
    def goal_tol(self) -> float: ...

    @property
    def rate(self) -> float | None: ...

    def controller(self, scheme: str = ...) -> Controller: ...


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


class LoopController:
    """One scheme's controller, driven by a loop with its own clock (ros2_control's shape).

    Args:
        controller: any scheme (time scaling for a speed-scaling factor c ≠ 1).
        goal_tol: "arrived" needs max_i |q_goal,i − q_i| ≤ goal_tol [rad or m] …
        rest_tol: … and max_i |q̇_i| ≤ rest_tol [rad/s or m/s], after the plan's t_f.
        path_tol: "aborted" once max_i |e_p,i| (the arm against the scheme's reference) exceeds
            it [rad or m]; inf: never.
        joint_names: the joints' names, for the messages (default: none).

    States: ``inactive`` (before :meth:`activate`, after :meth:`deactivate`), ``moving`` (the
    plan's clock before t_f), ``settling`` (after t_f, not yet at the goal), ``arrived`` (within
    ``goal_tol`` and at rest, not latched: a push away returns to ``settling``), ``aborted``
    (the arm left the path tolerance; :meth:`update` then refuses to move it).
    """

    STATES: ClassVar[tuple[str, ...]] = ("inactive", "moving", "settling", "arrived", "aborted")

    def __init__(
        self,
        controller: Controller,
        goal_tol: float = 1e-3,
        rest_tol: float = 1e-2,
        path_tol: float = math.inf,
        joint_names: Sequence[str] = (),
    ) -> None:
        for name, val in (("goal_tol", goal_tol), ("rest_tol", rest_tol), ("path_tol", path_tol)):
            if not (isinstance(val, int | float) and val > 0 and not math.isnan(val)):
                raise SettingsError(name, val, "must be positive")
        self.controller = controller
        n = self.n = controller.path.n
        self.joint_names = tuple(joint_names)
        self.goal = controller.path.goal.copy()
        self.goal_tol = float(goal_tol)
        self.rest_tol = float(rest_tol)
        self.path_tol = float(path_tol)
        self.state = "inactive"
        self.t0 = 0.0
        #: the clock of the last update [s], None before the first
        self.time: float | None = None
        self._t_final = float(controller.plan.duration)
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
        controller.warm_up()

    @classmethod
    def for_task(
        cls, task: Configurable, scheme: str = "time_scaling", path_tol: float = math.inf
    ) -> LoopController:
        """ros2_control's configure step: the controller of ``scheme`` with the plan, model,
        gains and limits ``run`` would use for ``task``, sampled at ``task.rate`` (1 kHz when
        the task has none), its goal band ``task.goal_tol`` and ``path_tol`` [rad]."""
        return cls(
            task.controller(scheme),
            goal_tol=task.goal_tol,
            path_tol=path_tol,
            joint_names=task.robot.joint_names,
        )

    # ---- lifecycle --------------------------------------------------------------------------
    def activate(self, time: float, q: np.ndarray, v: np.ndarray) -> None:
        """Start the plan's clock at ``time`` [s] from the measured state (q [rad], q̇ [rad/s])."""
        time = _finite_time(time)
        _, q_new, v_new = self._buffers[1 - self._current]
        joint_values(q, self.n, "q", self.joint_names, q_new)
        joint_values(v, self.n, "v", self.joint_names, v_new)
        self._current = 1 - self._current
        self.controller.reset()
        self.t0 = time
        self.time = None
        self._deactivated = False
        self.state = "moving"

    def deactivate(self) -> None:
        """Stop: :meth:`update` refuses to run until :meth:`activate` is called again."""
        self.state = "inactive"
        self._deactivated = True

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
        np.copyto(self._tau, ctrl.torque(t, q, v))
        self.time = time
        if self.path_tol < math.inf and self._path_error() > self.path_tol:
            self.state = "aborted"
        elif t < self._t_final:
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
        """The plan's clock at the last update [s] (0 before the first)."""
        return 0.0 if self.time is None else self.time - self.t0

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
        q_d, v_d = self.controller.reference(
            np.array([self.plan_time]), self.controller.state[None, :]
        )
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
