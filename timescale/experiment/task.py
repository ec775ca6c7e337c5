"""A task's settings and what is read straight off them: :class:`TaskSettings` (the fields of
:class:`~timescale.experiment.preparation.Task`), the defaults' constants, the start velocity and speed,
the limits (:func:`task_limits`) and the schemes.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from timescale.control import SCHEMES, Gains
from timescale.control.arrival import Arrival

if TYPE_CHECKING:
    pass
from timescale.exceptions import (
    ConfigurationError,
    SettingsError,
)
from timescale.model.robot import Robot
from timescale.plan.limits import Limits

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


#: the default share of the torque left after gravity and Coulomb friction that a plan riding
#: the arm's limits leaves to feedback (:attr:`Task.optimum_margin`): the followed optimum
#: (``--plan optimum``) and the defaults' nominal plan, whose rows are the URDF's
#: (:func:`~timescale.experiment.defaults.nominal_plan`); each keeps G + (1 − m)(τ^lim − G)
#: (:func:`~timescale.plan.phase_plane.canonical_rows`). The optimum rides a torque limit in
#: every bang, so a controller following it exactly has no torque left for the smallest
#: correction: time scaling's c̈ interval then pushes c off 1 (on talos, c = 1.015 at t_f while
#: a joint rode its limit braking), and the arm reached the goal band at 1.12 × the optimum.
#: With 2 % left that run took 1.01 ×. Taken off what the statics leave, not off the whole
#: limit: a goal held within 2 % of a limit still plans (the paper arm's matrix pairs whose
#: goals hold at more than 98 % of joint 1's 45 N m were refused), and the cost is the share
#: of the dynamic torque alone: the paper arm's Section 6 optimum is 1.0107 × the exact one
#: (2.4 % off the whole limit took 1.0235 ×, gravity and Coulomb friction taking up to 36.5 of
#: joint 1's 45 N m).
OPTIMUM_MARGIN = 0.02

#: the path kinds of :attr:`Task.path` (``--path``)
PATHS = ("line", "blend", "spline")
#: the default ``max_deviation`` [rad] of a blended corner (:attr:`Task.max_deviation`,
#: ``--max-deviation``): MoveIt's default ``path_tolerance`` of the same Kunz–Stilman blend, and
#: the δ the plan layer's measurements used (README, "Paths through waypoints"); a corner's arc is
#: also capped at half of each neighbouring segment, so short segments get less
DEFAULT_MAX_DEVIATION = 0.1


@dataclass(frozen=True, eq=False)
class TaskSettings:
    """The settings of one run, the fields of :class:`Task` (see there): what the modules below
    the set-up read of a task. :class:`Task` adds what builds its controllers and plans
    (:meth:`Task.controller`, :meth:`Task.replanner`, :meth:`Task.paper_defaults`), which
    needs the set-up (:mod:`timescale.experiment.preparation`) that reads these fields."""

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
    line_rows: str = "both"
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

    def __post_init__(self) -> None:
        check_model_friction(self.model_friction, self.arrival)


PLANS = ("nominal", "optimum")
#: the torque rows of the defaults' nominal plan on a line (:attr:`Task.line_rows`)
LINE_ROWS = ("nominal", "both")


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


def start_velocity(task: TaskSettings) -> np.ndarray:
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


def start_speed(task: TaskSettings) -> float:
    """|q̇₀| [rad/s]: the path speed ṡ(0) of a start while moving (0 at rest); the paths
    through waypoints are parameterised by their arc length, |q_d′| = 1."""
    if task.start_velocity is None:
        return 0.0
    return float(np.linalg.norm(start_velocity(task)))


def task_limits(task: TaskSettings) -> Limits:
    """The task's limits: the robot's torque and URDF velocity limits with the task's overrides.

    Raises:
        SettingsError: a wrong number of values, or a velocity scale outside (0, 1].
        LimitError (naming the joint): a velocity or acceleration limit that is NaN or ≤ 0.
    """
    return Limits.from_robot(task.robot, task.velocity_max, task.accel_max, task.velocity_scale)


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
