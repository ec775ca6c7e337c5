"""The controller object a robot loop drives at a fixed period: ``step(q, q̇) -> τ``.

::

    ctrl = SampledController(controller, period=1e-3)      # 1 kHz
    while not ctrl.done:
        q, v = robot.read()
        robot.write(ctrl.step(q, v))                       # then wait for the next period

:class:`SampledController` keeps the clock (t_k = t_0 + k T) and, through the wrapped
:class:`~timescale.control.base.Controller`, the internal state: (c, ċ) for time scaling
(plus ξ with the integral arrival option), (σ, σ̇) for Dahl–Nielsen, nothing for tracking.
At each call it advances the internal state from the previous sample to t_k with the previous
measurement held (zero-order hold: the torque and the measurement are constant over a period,
as on a real sampled loop), then evaluates the law at (t_k, q_k, q̇_k) and returns the
saturated torque of eq. (2), to be held until the next call.

What is exact in the advance (:meth:`TimeScalingController.advance
<timescale.control.time_scaling.TimeScalingController.advance>`): for the time-scaling
internal feedback (33)–(35) the mode of the period's start — free (c̈ = u of eq. 35 inside
[c̈^min, c̈^max]), saturated (c̈ at a bound) or empty (c̈ = u, the empty-interval rule of :func:`~timescale.control.kernels.saturate_in`) — is kept for the
period, and within that mode the ODE is solved exactly: the free mode is the linear system
c̈ = −k_vc ċ + k_pc (1 − c), solved in closed form (critically damped, under- or over-damped
alike, via e^{MT}); a saturated or empty period has a constant c̈ and is integrated as such.
Not exact: the bounds themselves move within a period (s, ṡ, s̈ advance with the clock while
the measurement is held), and a mode change inside a period is seen at the next sample only;
the arrival option's nonlinear braking law (:mod:`timescale.control.arrival`) uses RK4 substeps
(≤ 1e-4 s) in its free mode, and its integral state ξ is advanced exactly (ξ̇ is constant
for a held measurement);
Dahl–Nielsen's nonlinear feedback (39)–(41) uses RK4 substeps (≤ 1e-4 s) of its law with the
measured position carried forward at the measured velocity, q̂ = q + q̇ (t − t_k)
(:meth:`DahlNielsenController.advance
<timescale.control.dahl_nielsen.DahlNielsenController.advance>`; holding q made σ lag and the
sampled peak error miss the continuous one at every rate).

One tick (advance, law, saturation) is one call of the kernels (:func:`timescale.control.kernels.tick`,
compiled with Numba, plain Python with ``TIMESCALE_NUMBA=0``), arrival parts included; the
constructor compiles it, or loads it from Numba's cache, so that the first tick of a loop is not
the slow one.

The period is also handed to the controller (``controller.period``): time scaling bounds the
c̈ it holds over a period so that the reference's velocity at the next sample stays within the
joint velocity limits (:func:`~timescale.control.kernels.next_sample_interval`).

The simulator's sampled mode (:func:`timescale.sim.simulator.simulate` with ``rate``) drives this
same object, so what is simulated is what runs on the robot.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from timescale.control.base import Controller
from timescale.control.loop import Configurable, joint_values
from timescale.exceptions import SettingsError

#: default control rate [Hz]
DEFAULT_RATE = 1000.0


class SampledController:
    """A controller sampled every ``period`` seconds, with its clock and internal state inside.

    Args:
        controller: any scheme; this object drives a copy of it (:meth:`Controller.copy
            <timescale.control.base.Controller.copy>`, :attr:`controller`), so the one given is
            left as it was.
        period: control period T [s] (default 1 ms, i.e. 1 kHz).
        goal_tol: :attr:`done` needs max_i |q_goal,i − q_i| ≤ goal_tol [rad or m].
        rest_tol: and max_i |q̇_i| ≤ rest_tol [rad/s or m/s].
        t0: the clock at the first :meth:`step` [s], the plan's t_0 = 0 by default.
        copy: False drives ``controller`` itself (the simulator's loops, which drive a copy of
            their own already).

    Raises:
        SettingsError: a non-positive or non-finite period or tolerance.
    """

    def __init__(
        self,
        controller: Controller,
        period: float = 1.0 / DEFAULT_RATE,
        goal_tol: float = 1e-3,
        rest_tol: float = 1e-2,
        t0: float = 0.0,
        copy: bool = True,
    ) -> None:
        for name, val in (("period", period), ("goal_tol", goal_tol), ("rest_tol", rest_tol)):
            if not (isinstance(val, int | float) and math.isfinite(val) and val > 0):
                raise SettingsError(name, val, "must be positive and finite")
        if not math.isfinite(t0):
            raise SettingsError("t0", t0, "must be finite")
        if copy:
            controller = controller.copy()
        #: the controller this loop drives (its state, last command, counters)
        self.controller = controller
        self.period = float(period)
        # the controller's bounds on the reference look one period ahead (velocity limits)
        controller.period = self.period
        self.goal_tol = float(goal_tol)
        self.rest_tol = float(rest_tol)
        self.goal = controller.path.goal.copy()
        self.n = controller.path.n
        self.t0 = float(t0)
        self.reset(t0)
        # compile (or load) the controller's compiled law now, not at the first tick
        controller.warm_up()

    @classmethod
    def at_rate(
        cls, controller: Controller, rate: float = DEFAULT_RATE, **kw: Any
    ) -> SampledController:
        """The same, given the rate [Hz] instead of the period."""
        if not (math.isfinite(rate) and rate > 0):
            raise SettingsError("rate", rate, "the control rate must be positive [Hz]")
        return cls(controller, 1.0 / rate, **kw)

    @classmethod
    def for_task(cls, task: Configurable, scheme: str = "time_scaling") -> SampledController:
        """The controller of ``scheme`` that ``run`` would build for ``task`` (plan, model,
        gains, limits), sampled at ``task.rate`` (1 kHz when the task has none), with its goal
        band ``task.goal_tol``: :meth:`step` then gives, bit for bit, the torques of
        :meth:`LoopController.update <timescale.control.loop.LoopController.update>` at the
        nominal period (``tests/test_loop.py``)."""
        rate = DEFAULT_RATE if task.rate is None else task.rate
        return cls.at_rate(task.controller(scheme), rate, goal_tol=task.goal_tol)

    @property
    def rate(self) -> float:
        """1 / period [Hz]."""
        return 1.0 / self.period

    def reset(self, t0: float | None = None) -> None:
        """Back to the start: clock t_0 (default the one given at construction), z(t_0)."""
        if t0 is not None:
            self.t0 = float(t0)
        self.controller.reset()
        self.samples = 0
        #: the time of the last :meth:`step` [s], None before the first
        self.t: float | None = None
        self.last_command = np.zeros(self.n)
        self.last_torque = np.zeros(self.n)
        self.distance = math.inf
        self.speed = math.inf
        self._done = False

    @property
    def next_time(self) -> float:
        """The clock of the next :meth:`step`: t_0 + k T [s]."""
        return self.t0 + self.samples * self.period

    @property
    def state(self) -> np.ndarray:
        """The internal state z used at the last step (c, ċ, … for time scaling)."""
        return self.controller.state

    @property
    def done(self) -> bool:
        """At the last step the plan was over (t ≥ t_f), the arm within ``goal_tol`` of the goal
        and at rest (every |q̇_i| ≤ ``rest_tol``). Not latched: a push away clears it."""
        return self._done

    def step(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """The torque τ [N m], shape (n,), to hold for the next period, from the measured joint
        positions q [rad] and velocities q̇ [rad/s], shape (n,) each: the torque of
        :meth:`LoopController.update <timescale.control.loop.LoopController.update>` at the
        clock t_k = t_0 + k T with the nominal period T (a fresh array at every call).

        Raises:
            ConfigurationError: q or q̇ of the wrong shape or not finite.
        """
        q = self._check(q, "q")
        v = self._check(v, "v")
        t = self.next_time
        tau = self.controller.torque(t, q, v)
        self.samples += 1
        self.t = t
        self.last_command = self.controller.last_command
        self.last_torque = tau
        self.distance = float(np.max(np.abs(self.goal - q))) if self.n else 0.0
        self.speed = float(np.max(np.abs(v))) if self.n else 0.0
        self._done = (
            t >= self.controller.plan.duration
            and self.distance <= self.goal_tol
            and self.speed <= self.rest_tol
        )
        return tau

    def _check(self, x: np.ndarray, what: str) -> np.ndarray:
        return joint_values(x, self.n, what)
