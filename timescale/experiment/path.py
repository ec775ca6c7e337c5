"""The task's path: its waypoints, the line, blend or spline through them (:func:`task_path`),
and the lead-in of a start while moving (:func:`moving_start`), sized by the deceleration the
plan can use (:func:`lead_in_deceleration`) and the arm's own (:func:`exact_deceleration`).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    pass
from timescale.exceptions import (
    InfeasibleError,
    SettingsError,
)
from timescale.experiment.defaults import ArmPart
from timescale.experiment.statics import holding_torque
from timescale.experiment.task import PATHS, TaskSettings, start_speed, start_velocity, task_limits
from timescale.model.robot import Robot
from timescale.plan.bang_bang import estimate_nominal_inertia
from timescale.plan.path import JointPath, LinePath


def task_waypoints(task: TaskSettings) -> np.ndarray:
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


def task_path(task: TaskSettings) -> JointPath:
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


#: :func:`moving_start` takes the lead-in this many times the braking distance at the start
LEAD_IN_FACTOR = 2.0
#: the shortest lead-in [rad]: 2d is lost in the waypoints' rounding below |q̇₀| ≈ 1e-4 rad/s
#: (a retarget after the reference arrived reads q̇_d ≈ 1e-12 rad/s, d ≈ 1e-26 rad, and the
#: lead-in's corner fell on q₀); a longer lead-in only moves the corner
LEAD_IN_MIN = 1e-6
#: :func:`moving_start` sizes the plan's m̂ on its own lead-in in at most this many passes
LEAD_IN_PASSES = 4
#: :func:`moving_start` walks the stretch the braking covers in pieces, the first
#: LEAD_IN_PIECE × the distance to rest at the start's own deceleration long ...
LEAD_IN_PIECE = 0.5
#: ... each next one this many times the last (a stretch to a far joint limit in few pieces)
LEAD_IN_GROWTH = 1.5


def lead_in_deceleration(
    task: TaskSettings,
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
    points = (0.0, 0.5 * length, length) if length > 0 else (0.0,)
    a, c, g = (np.empty((len(points), robot.n)) for _ in range(3))
    for k, x in enumerate(points):  # the arm's terms at each point, shape (points, n)
        q = q0 + x * u
        a[k] = robot.mass_matrix(q) @ u
        c[k], g[k] = robot.coriolis(q, u), robot.gravity_torque(q) + robot.coulomb * np.sign(u)
    # every point at every speed in one go (speeds × points × n): the same products and sums
    # element by element as a point and a speed at a time, and the least of them is exact
    sd = np.array([0.0, 0.5 * speed, speed])[:, None, None]
    e = c * sd * sd + g + robot.viscous * u * sd  # the row's torque at s̈ = 0
    room = np.where(a > 0, e - robot.torque_min, robot.torque_max - e)
    coupled = np.abs(a) > 1e-12
    with np.errstate(divide="ignore", invalid="ignore"):  # the uncoupled rows are left out
        ratio = np.where(coupled, room / np.abs(a), math.inf)
    return float(np.min(ratio))


def moving_start(task: TaskSettings, arm: ArmPart | None = None) -> JointPath:
    """The path of a start while moving: a straight lead-in from q₀ along u = q̇₀/|q̇₀| to
    q₀ + ℓ u, then the task's waypoints (via…, goal), the corner at q₀ + ℓ u blended like the
    others (``max_deviation``; a :class:`~timescale.plan.path.BlendedPath`, whatever ``path``
    says). Its tangent at the start is u and its parameter the arc length, so a plan that starts
    at ṡ = |q̇₀| has the reference's q̇_d(0) = q̇₀ exactly.

    ℓ = :data:`LEAD_IN_FACTOR` × d, d the distance to rest from |q̇₀| at the deceleration β
    that the plan can use on the lead-in (:func:`lead_in_deceleration`) with the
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
    q₀ + ℓ u: a 180° reversal, the braking phase) can always be planned. β is not one number
    but the least on each piece of the stretch the braking covers (:func:`_braking_distance`),
    so that a torque that gravity takes along u (the paper's arm) shortens d where it must
    and no more.
    ℓ is at least :data:`LEAD_IN_MIN` (a start barely moving, a retarget after the reference
    arrived), and shortened to stay inside the joint limits; where a limit is nearer than d along u the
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
    task: TaskSettings, W: np.ndarray, v: np.ndarray, m_hat: np.ndarray, accel_max: np.ndarray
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
        stop, lead, span, beta = _braking_distance(task, q0, u, w, limit, m_hat, accel_max, exact)
        if stop <= limit:
            break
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
    lead = max(lead, min(LEAD_IN_MIN, limit))  # a lead-in the waypoints' rounding keeps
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


def _braking_distance(
    task: TaskSettings,
    q0: np.ndarray,
    u: np.ndarray,
    w: float,
    limit: float,
    m_hat: np.ndarray,
    accel_max: np.ndarray,
    exact: bool,
) -> tuple[float, float, float, float]:
    """(d, ℓ, span, β): the distance to rest d [rad] from ṡ = w [1/s] along q₀ + s u, braking
    at the least deceleration of each piece of the stretch it covers; the lead-in's length ℓ
    [rad]; the stretch walked [rad]; the last piece's β [rad/s²] (≤ 0: no torque left there,
    d = inf). Where the arm does not stop within ``limit`` [rad], d > ``limit`` is the
    distance at the last piece's β.

    Braking at s̈ = −β(s) takes ṡ² down by 2 ∫ β ds, so with β_k ≤ β on the piece
    [s_k, s_k+1] (:func:`lead_in_deceleration` on it, and :func:`exact_deceleration` where
    ``exact``), the plan's rows can always bring ṡ = w to rest by the first d where
    2 Σ β_k (s_k+1 − s_k) reaches w² (inside the last piece, at its constant β). One β, the
    least on the whole stretch, is the same bound with one piece: where gravity takes the
    torque fast along u it never converges (the paper's arm reversed at 2.45 rad/s by
    ``run two_link_direct_drive --goal 1.2,-0.785 --retarget 0.2:0.6,0.3``: 12.9 rad/s² at q₀,
    0.77 on the first 1.06 rad, none 1.2 rad along u, where gravity takes all of joint 1's
    45 N m), where the pieces stop it in 0.68 rad. The pieces are :data:`LEAD_IN_PIECE` ×
    w²/(2 β₀) long at first (β₀ at q₀), then :data:`LEAD_IN_GROWTH` × the last; d ≥ w²/(2 β₀).

    ℓ = min(:data:`LEAD_IN_FACTOR` d, ``limit``), walked on past d and cut where a piece has
    no torque left (that paper-arm start: 1.36 rad would end beyond 1.2 rad, where the plan
    could not hold the arm): still ≥ d, so a reversal stops on the lead-in."""

    def piece(x: float, length: float) -> float:
        q = q0 + x * u
        beta = lead_in_deceleration(task, q, u, length, m_hat, accel_max)
        if exact:
            beta = min(beta, exact_deceleration(task.robot, q, u, length, w))
        return beta

    beta = piece(0.0, 0.0)
    if beta <= 0:
        return math.inf, 0.0, 0.0, beta
    length = LEAD_IN_PIECE * w * w / (2.0 * beta)
    left, x, stop = w * w, 0.0, math.inf  # ṡ² still to brake, and where the piece starts
    while x < limit:
        length = min(length, limit - x)
        beta = piece(x, length)
        if beta <= 0:
            return (stop, x, x + length, beta) if x >= stop else (math.inf, x, x + length, beta)
        if stop == math.inf and 2.0 * beta * length >= left:
            stop = x + left / (2.0 * beta)
        elif stop == math.inf:
            left -= 2.0 * beta * length
        x += length
        if x >= LEAD_IN_FACTOR * stop:
            return stop, LEAD_IN_FACTOR * stop, x, beta
        length *= LEAD_IN_GROWTH
    if stop == math.inf:
        stop = limit + left / (2.0 * beta)
    return stop, min(LEAD_IN_FACTOR * stop, limit), x, beta
