"""A controller for a loop the robot owns, shaped like a ros2_control controller.

::

    ctrl = timescale.loop_controller(task)                 # configure: plan, model, gains, limits
    ctrl.activate(time=clock(), q=q0, v=v0)                # from the current state
    while ctrl.state in ("moving", "settling"):
        q, v = robot.read()                                # state interfaces: position, velocity
        now = clock()
        robot.write(ctrl.update(now, now - last, q, v))    # command interface: effort
        last = now
    ctrl.deactivate()

The mapping onto ros2_control (a bridge that calls Python from a ``ControllerInterface``, or a
simulator's loop, drives it without glue):

=========================  ================================================================
ros2_control                ``LoopController``
=========================  ================================================================
``on_configure``            :func:`timescale.experiment.loop_controller` (URDF, joint names,
                            the task's plan, model, gains and limits, as ``run`` uses them)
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
bound looks ``period`` ahead. What this does not do yet (issue 22): start from a moving state,
retarget the goal, an external speed factor, ``cancel``.
"""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np

from timescale.control.base import Controller
from timescale.exceptions import ConfigurationError, SettingsError


class LoopController:
    """One scheme's controller, driven by a loop with its own clock (ros2_control's shape).

    Args:
        controller: any scheme (time scaling for a speed-scaling factor c ≠ 1).
        goal_tol: "arrived" needs max_i |q_goal,i − q_i| ≤ goal_tol [rad or m] …
        rest_tol: … and max_i |q̇_i| ≤ rest_tol [rad/s or m/s], after the plan's t_f.
        path_tol: "aborted" once max_i |e_p,i| (the arm against the scheme's reference) exceeds
            it [rad or m]; inf: never.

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
    ) -> None:
        for name, val in (("goal_tol", goal_tol), ("rest_tol", rest_tol), ("path_tol", path_tol)):
            if not (isinstance(val, int | float) and val > 0 and not math.isnan(val)):
                raise SettingsError(name, val, "must be positive")
        self.controller = controller
        self.n = controller.path.n
        self.goal = controller.path.goal.copy()
        self.goal_tol = float(goal_tol)
        self.rest_tol = float(rest_tol)
        self.path_tol = float(path_tol)
        self.state = "inactive"
        self.t0 = 0.0
        self.time: float | None = None
        self.torque = np.zeros(self.n)
        self.error = np.zeros(self.n)
        controller.warm_up()

    # ---- lifecycle --------------------------------------------------------------------------
    def activate(self, time: float, q: np.ndarray, v: np.ndarray) -> None:
        """Start the plan's clock at ``time`` [s] from the measured state (q [rad], q̇ [rad/s])."""
        if not math.isfinite(time):
            raise ConfigurationError("time", time, "must be finite")
        self._measure(q, v)
        self.controller.reset()
        self.t0 = float(time)
        self.time = None
        self.state = "moving"

    def deactivate(self) -> None:
        """Stop: :meth:`update` refuses to run until :meth:`activate` is called again."""
        self.state = "inactive"

    # ---- the loop ---------------------------------------------------------------------------
    def update(self, time: float, period: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """The torque τ [N m], shape (n,), to hold until the next update, from the clock ``time``
        [s], the measured ``period`` since the last update [s] and the measured joint positions
        q [rad] and velocities q̇ [rad/s], shape (n,) each.

        Raises:
            ConfigurationError: inactive or aborted, a period ≤ 0 or not finite, a time that
                goes back, q or q̇ of the wrong shape or not finite.
        """
        if self.state in ("inactive", "aborted"):
            raise ConfigurationError(
                "update",
                self.state,
                "the controller is " + self.state + ": activate it before driving it",
            )
        if not (math.isfinite(period) and period > 0):
            raise ConfigurationError("period", period, "must be positive and finite [s]")
        if not math.isfinite(time) or (self.time is not None and time < self.time):
            raise ConfigurationError("time", time, "must be finite and never go back [s]")
        q, v = self._measure(q, v)
        ctrl = self.controller
        ctrl.period = float(period)  # the next-sample velocity bound looks one period ahead
        t = time - self.t0
        self.torque = ctrl.torque(t, q, v)
        self.time = float(time)
        q_d, _ = self.desired
        self.error = q_d - q
        if float(np.max(np.abs(self.error), initial=0.0)) > self.path_tol:
            self.state = "aborted"
        elif t < ctrl.plan.duration:
            self.state = "moving"
        elif (
            float(np.max(np.abs(self.goal - q), initial=0.0)) <= self.goal_tol
            and float(np.max(np.abs(v), initial=0.0)) <= self.rest_tol
        ):
            self.state = "arrived"
        else:
            self.state = "settling"
        return self.torque

    # ---- what the loop can read -------------------------------------------------------------
    @property
    def plan_time(self) -> float:
        """The plan's clock at the last update [s] (0 before the first)."""
        return 0.0 if self.time is None else self.time - self.t0

    @property
    def speed_scaling_factor(self) -> float:
        """c at the last update (eq. 25; 1 for the schemes without time scaling)."""
        z = self.controller.state
        return float(z[0]) if self.controller.scheme == "time_scaling" else 1.0

    @property
    def speed_scaling_rate(self) -> float:
        """ċ at the last update [1/s] (0 for the schemes without time scaling)."""
        z = self.controller.state
        return float(z[1]) if self.controller.scheme == "time_scaling" else 0.0

    @property
    def desired(self) -> tuple[np.ndarray, np.ndarray]:
        """The scheme's reference (q_d [rad], q̇_d [rad/s]) at the last update, shape (n,) each."""
        q_d, v_d = self.controller.reference(
            np.array([self.plan_time]), self.controller.state[None, :]
        )
        return q_d[0], v_d[0]

    def _measure(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        out = []
        for x, what in ((q, "q"), (v, "v")):
            arr = np.asarray(x, dtype=float)
            if arr.shape != (self.n,):
                raise ConfigurationError(what, list(np.ravel(arr)), f"expected {self.n} values")
            if not np.all(np.isfinite(arr)):
                raise ConfigurationError(what, list(arr), "values must be finite")
            out.append(arr)
        return out[0], out[1]
