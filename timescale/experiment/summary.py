"""The summary and the verdict of a run (:func:`make_summary`, :func:`verdict`), with the block
for a start above the velocity limits (:func:`start_above_limits`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from timescale.control import Gains

if TYPE_CHECKING:
    pass
from timescale.experiment.task import TaskSettings, start_velocity, task_limits
from timescale.plan.line_plan import NominalPlan
from timescale.sim.result import REST_SPEED, REST_WINDOW, SimulationResult


def make_summary(
    task: TaskSettings,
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
        "line_rows": task.line_rows,
        "plant": task.plant,
        "gain_rule": "given" if task.gains is not None else task.gain_rule,
        "dt": task.dt if dt is None else dt,
        "rate": task.rate,
        "plan": plan.summary(),
        "path": geometric.summary(),
        "schemes": {name: r.metrics(task.goal_tol, geometric) for name, r in results.items()},
    }


def verdict(
    task: TaskSettings, gains: Gains, result: SimulationResult, duration: float
) -> dict[str, Any]:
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


def start_above_limits(task: TaskSettings, result: SimulationResult) -> dict[str, Any] | None:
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
