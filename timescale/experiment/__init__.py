"""One point-to-point task, end to end: plan, controllers, simulations and the summary.

This is what the CLI, the paper reproduction, the benchmark and the sweeps run::

    task = Task(robot, start, goal, schemes=("tracking", "dahl_nielsen", "time_scaling"))
    report = run(task)
    report.summary["schemes"]["time_scaling"]["peak_error"]

The package's face: every public name of its modules, which import one another bottom to top
only (``tests/test_layout.py``), one concept each:

- :mod:`~timescale.experiment.task`: the settings (:class:`TaskSettings`), the defaults'
  constants, what is read straight off a task (start velocity and speed, :func:`task_limits`,
  the schemes);
- :mod:`~timescale.experiment.statics`: the statics along a path (holding torque, friction
  speed, gravity margin) and the step checks (loop rate, RK4's bound), which need no task;
- :mod:`~timescale.experiment.defaults`: the default rules (gains' bandwidth, derived limits,
  the nominal plan, step and duration, stop at rest, arm bound) and the per-arm part they make;
- :mod:`~timescale.experiment.path`: the task's path, the lead-in of a start while moving;
- :mod:`~timescale.experiment.preparation`: :func:`setup` (plans, step, controllers), the
  per-goal part, :class:`Task`, :func:`loop_controller` and :class:`Replanner`;
- :mod:`~timescale.experiment.summary`: the summary and the verdict;
- :mod:`~timescale.experiment.runs`: :func:`run` → :class:`Report`, :func:`run_batch`, the
  exact-model optimum of a task, and a run with new goals mid-motion.

Why :class:`Task` sits in ``preparation`` on top of :class:`TaskSettings`: its methods
(:meth:`Task.controller`, :meth:`Task.replanner`) build what :func:`setup` builds, and the
set-up reads a task through every module below it. A class that both the set-up and the
modules below it name, and whose methods call the set-up, would close an import cycle (a lazy
or a ``TYPE_CHECKING`` import counts as well). So the fields live in
:class:`~timescale.experiment.task.TaskSettings`, which the modules below the set-up name,
and :class:`Task` (the fields unchanged, plus :meth:`Task.paper_defaults`,
:meth:`Task.controller`, :meth:`Task.replanner`) lives beside :func:`setup` and
:class:`Replanner`; every :class:`Task` is a :class:`TaskSettings`, and the functions below
take either. Patch a function where it is called from (its module's name), not here.
"""

from timescale.experiment.defaults import (
    ARM_BRAKING_SHARE,
    DAHL_NIELSEN_RATE,
    DT_SAFETY,
    FOLLOW_CONSTANTS,
    MOTION_OMEGA_MAX,
    MOTION_OMEGA_MIN,
    MOTION_OMEGA_PERIODS,
    REST_HOLD,
    SAMPLED_OMEGA_PERIOD,
    SAMPLED_SHRINK,
    SAMPLED_TRIES,
    SETTLE_PERIODS,
    SETTLE_SHARE,
    STEPS_PER_MOTION,
    STEPS_PER_PHASE,
    ArmPart,
    arm_bound,
    arm_coupling,
    arm_part,
    at_rest_stop,
    auto_dt,
    dahl_nielsen_alpha,
    default_duration,
    derived_limits,
    held_loop_radius,
    motion_dt,
    motion_omega,
    nominal_plan,
    omega_max,
    phase_dt,
    phase_time,
    quickest_plan,
    sampled_gains,
)
from timescale.experiment.path import (
    LEAD_IN_FACTOR,
    LEAD_IN_PASSES,
    LEAD_IN_SPAN,
    exact_deceleration,
    lead_in_deceleration,
    moving_start,
    task_path,
    task_waypoints,
)
from timescale.experiment.preparation import (
    CAP_ROUNDING,
    LOOP_RATE,
    RETARGET_GRID,
    GoalPart,
    Replanner,
    Setup,
    Task,
    check_plant,
    goal_controllers,
    goal_path,
    goal_plan,
    into_velocity_caps,
    loop_controller,
    make_controller,
    moved_task,
    prepare,
    setup,
)
from timescale.experiment.runs import (
    Report,
    Retarget,
    check_retargets,
    report,
    retarget_optimum,
    retarget_task,
    run,
    run_batch,
    run_retargeted,
    task_optimum,
)
from timescale.experiment.statics import (
    LOOP_RATE_SAMPLES,
    RK4_STABILITY,
    check_gravity_margin,
    check_step,
    friction_speed,
    friction_speed_along,
    holding_torque,
    loop_rate,
)
from timescale.experiment.summary import (
    ARM_INSIDE_RATIO,
    INSIDE_TOLERANCE,
    make_summary,
    start_above_limits,
    verdict,
)
from timescale.experiment.task import (
    ALL_SCHEMES,
    DEFAULT_ARRIVAL,
    DEFAULT_DT,
    DEFAULT_MAX_DEVIATION,
    DEFAULT_MODEL,
    GAIN_RULES,
    OPTIMUM_MARGIN,
    PATHS,
    PLANS,
    TaskSettings,
    check_model_friction,
    parse_schemes,
    start_speed,
    start_velocity,
    task_limits,
)

__all__ = [
    "ALL_SCHEMES",
    "arm_bound",
    "ARM_BRAKING_SHARE",
    "arm_coupling",
    "ARM_INSIDE_RATIO",
    "arm_part",
    "ArmPart",
    "at_rest_stop",
    "auto_dt",
    "CAP_ROUNDING",
    "check_gravity_margin",
    "check_model_friction",
    "check_plant",
    "check_retargets",
    "check_step",
    "dahl_nielsen_alpha",
    "DAHL_NIELSEN_RATE",
    "DEFAULT_ARRIVAL",
    "DEFAULT_DT",
    "default_duration",
    "DEFAULT_MAX_DEVIATION",
    "DEFAULT_MODEL",
    "derived_limits",
    "DT_SAFETY",
    "exact_deceleration",
    "FOLLOW_CONSTANTS",
    "friction_speed",
    "friction_speed_along",
    "GAIN_RULES",
    "goal_controllers",
    "goal_path",
    "goal_plan",
    "GoalPart",
    "held_loop_radius",
    "holding_torque",
    "INSIDE_TOLERANCE",
    "into_velocity_caps",
    "moved_task",
    "lead_in_deceleration",
    "LEAD_IN_FACTOR",
    "LEAD_IN_PASSES",
    "LEAD_IN_SPAN",
    "loop_controller",
    "loop_rate",
    "LOOP_RATE",
    "LOOP_RATE_SAMPLES",
    "make_controller",
    "make_summary",
    "motion_dt",
    "motion_omega",
    "MOTION_OMEGA_MAX",
    "MOTION_OMEGA_MIN",
    "MOTION_OMEGA_PERIODS",
    "moving_start",
    "nominal_plan",
    "omega_max",
    "OPTIMUM_MARGIN",
    "parse_schemes",
    "PATHS",
    "phase_dt",
    "phase_time",
    "PLANS",
    "prepare",
    "quickest_plan",
    "Replanner",
    "Report",
    "report",
    "REST_HOLD",
    "Retarget",
    "RETARGET_GRID",
    "retarget_optimum",
    "retarget_task",
    "RK4_STABILITY",
    "run",
    "run_batch",
    "run_retargeted",
    "sampled_gains",
    "SAMPLED_OMEGA_PERIOD",
    "SAMPLED_SHRINK",
    "SAMPLED_TRIES",
    "SETTLE_PERIODS",
    "SETTLE_SHARE",
    "Setup",
    "setup",
    "start_above_limits",
    "start_speed",
    "start_velocity",
    "STEPS_PER_MOTION",
    "STEPS_PER_PHASE",
    "Task",
    "task_limits",
    "task_optimum",
    "task_path",
    "task_waypoints",
    "TaskSettings",
    "verdict",
]
