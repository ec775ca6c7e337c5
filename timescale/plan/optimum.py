"""The true time-optimal traversal of the straight joint path, by phase-plane integration.

Section 3 of the paper plans the point-to-point motion on the *nominal* model (4), where the
bang-bang profile (12)–(20) is optimal. This module computes what the *true* arm (1) could do on
the same path q(s) = a s + b of eq. (5), s ∈ [s0, sf], under the torque limits (2); it is the
benchmark that tells how far the nominal plan is from the real optimum.

On the path q̇ = a ṡ and q̈ = a s̈, so eq. (1) becomes, joint by joint,

    τ_i = A_i(s) s̈ + B_i(s) ṡ² + D_i ṡ + G_i(s),                                  (★)

    A = M(q) a,  B = C(q, a) a,  D_i = b_i a_i,  G = g(q) + f_C∘sgn(a),

(b_i, f_Ci the viscous and Coulomb friction of eq. (1)), the friction sign being that of forward
motion (ṡ > 0). Along any path q_d(s) (:func:`time_optimal_path`), q̇ = q′ ṡ and
q̈ = q′ s̈ + q″ ṡ² give the same form with A = M q′, B = M q″ + C(q, q′) q′, D = b∘q′,
G = g + f_C∘sgn(q′) (:func:`path_dynamics`), the velocity limits a cap min_i v_i/|q_i′(s)| that
varies along the path and the acceleration limits the rows −α_i ≤ q_i′ s̈ + q_i″ ṡ² ≤ α_i; a path
with rest points is solved piece by piece from rest to rest (:func:`solve_along`), and
:func:`~timescale.studies.bench.toppra.toppra_path_duration` gives toppra the same path object
(the benchmark's cross-check). For each (s, ṡ) the limits
τ_i^min ≤ τ_i ≤ τ_i^max give an interval [s̈_lo, s̈_hi] of admissible path accelerations (a joint
with A_i ≈ 0, a zero-inertia point, bounds ṡ only); where the interval is empty lies above the
maximum-velocity curve (MVC).

Kinematic limits (:class:`~timescale.plan.limits.Limits`): on the line q̇ = a ṡ and q̈ = a s̈,
so the joint velocity limits |q̇_i| ≤ v_i cap the MVC at ṡ_max = min_i v_i/|a_i| (a flat
stretch of the MVC, followed as a singular arc) and the acceleration limits |q̈_i| ≤ α_i add
the constant bounds |s̈| ≤ min_i α_i/|a_i| to [s̈_lo, s̈_hi] (one more row of the interval, with
no ṡ dependence). By default the robot's URDF velocity limits apply.

The algorithm is the reachability form of the Bobrow/Shin–McKay phase-plane method (as in
Pham's TOPP-RA), but with Runge–Kutta (RK4) steps instead of Euler steps and with the exact
nonlinear interval formulas (the viscous term makes them nonlinear in x), in the variable
x = ṡ² (dx/ds = 2 s̈), on a grid of N segments graded towards both rest points (see :func:`timescale.plan.phase_plane.grid`):

1. backward pass: the largest controllable x at each node, K_i = min(MVC_i, x reached by
   integrating the maximum deceleration dx/ds = 2 s̈_lo(s, x) backward from (s_{i+1}, K_{i+1})),
   with K_N = 0 (rest at s_f); this produces the deceleration curves that end at s_f and at the
   tangent/switch points of the MVC, and follows the MVC on its singular arcs;
2. forward pass: from rest at s0 integrate the maximum acceleration dx/ds = 2 s̈_hi(s, x) and
   clip to K: x_{i+1} = min(K_{i+1}, RK4 step from x_i). A switch point is where the clip
   becomes active; a node is inserted there (where the two curves' chords cross).

Between nodes the profile has constant s̈ (x linear in s), so segment i lasts
Δt_i = 2 Δs / (ṡ_i + ṡ_{i+1}). The duration converges as N⁻² (relative error ~1e-6 for the
paper's arm at the default N = 1000); on the nominal model (constant bounds) it is the closed form
t_f of eqs. (16)–(20) to rounding. The arm must be able to hold still on the path (the paper's
assumption (3), checked as |g(q(s))| within the limits); feasible islands at high speed above a
point where the arm cannot pass slowly are not explored. The cross-check against toppra is
:func:`~timescale.studies.bench.toppra.toppra_duration` (toppra is an optional dependency).
"""

from __future__ import annotations

import bisect
import dataclasses
import functools
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Literal, overload

import numpy as np
import pinocchio as pin

from timescale.exceptions import InfeasibleError, SettingsError
from timescale.model.robot import Robot
from timescale.plan.limits import Limits, joint_vector
from timescale.plan.path import JointPath, LinePath

#: Default number N of grid segments.
DEFAULT_GRID = 1000

__all__ = [
    "DEFAULT_GRID",
    "Optimum",
    "inertial_rows",
    "line_dynamics",
    "optimum_at_band",
    "path_dynamics",
    "solve_along",
    "time_optimal_line",
    "time_optimal_line_nominal",
    "time_optimal_path",
    "time_optimal_profile",
    "velocity_cap",
    "VelocityCaps",
]


# ---- the result ---------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class Optimum:
    """A time-optimal profile s(t) on the straight path q(s) = a s + b, eq. (5).

    The profile is stored at the ``N + 1`` nodes of the grid in s (graded towards both ends, plus
    one node at each switch point, so N may exceed the ``grid`` asked for); between two nodes the
    path acceleration is constant (:attr:`sdd_segment`), so :meth:`at_time` is exact
    kinematics. s has the units of the joint with the largest travel [rad] (|a_i| ≤ 1).
    A zero-length motion has one node and ``duration == 0``.
    """

    duration: float  #: t_f − t_0 [s]
    t: np.ndarray  #: node times [s], shape (N+1,), t[0] = 0, t[-1] = duration
    s: np.ndarray  #: node path parameters [rad], shape (N+1,), s[0] = s0, s[-1] = sf
    sd: np.ndarray  #: ṡ at the nodes [rad/s], shape (N+1,), sd[0] = sd[-1] = 0
    sdd: np.ndarray  #: s̈ at the nodes [rad/s^2], shape (N+1,): mean of the adjacent segments
    sdd_segment: np.ndarray  #: constant s̈ on each segment [rad/s^2], shape (N,)
    s0: float  #: start of the path [rad]
    sf: float  #: end of the path [rad]
    a: np.ndarray  #: path direction of eq. (5), shape (n,)
    b: np.ndarray  #: path offset of eq. (5) [rad], shape (n,)
    model: str  #: "true", "nominal" or "custom"
    #: the maximum-velocity curve ṡ_max(s) at the nodes [rad/s], shape (N+1,); inf: no bound
    mvc: np.ndarray = field(repr=False)
    #: the start and goal exactly as given [rad], shape (n,) (None: a s0 + b, a sf + b)
    q_start: np.ndarray | None = field(default=None, repr=False, kw_only=True)
    q_goal: np.ndarray | None = field(default=None, repr=False, kw_only=True)
    #: the path the profile runs along when it is not the straight line (then ``a`` and ``b``
    #: are NaN: use :attr:`geometry`); None: the line q_d(s) = a s + b
    along: JointPath | None = field(default=None, repr=False, kw_only=True)

    @property
    def path(self) -> JointPath:
        """The path q_d(s), s ∈ [s0, sf], this profile runs along: the straight path
        q_d(s) = a s + b of eq. (5) (its start and goal the ones given, not a s0 + b rounded),
        or the path through waypoints it was planned on (``along``)."""
        if self.along is not None:
            return self.along
        return LinePath(
            a=self.a, b=self.b, s0=self.s0, sf=self.sf, q_start=self.q_start, q_goal=self.q_goal
        )

    @property
    def geometry(self) -> JointPath:
        """The path q_d(s) the profile runs along, whatever its kind (:attr:`path`)."""
        return self.path

    def sample(self, t: float) -> tuple[float, float, float]:
        """(s, ṡ, s̈) at one time t [s] as floats (the :class:`~timescale.plan.base.Plan` hot
        path): :meth:`at_time` of a scalar, the same numbers, on Python floats (a bisection of
        the node times instead of NumPy's, a tenth of the cost)."""
        t = float(t)
        if t < 0.0:
            return self.s0, 0.0, 0.0
        if t >= self.duration:
            return self.sf, 0.0, 0.0
        times, s, sd, u = self._lists
        if not u:
            return self.sf, 0.0, 0.0
        k = min(max(bisect.bisect_left(times, t) - 1, 0), len(u) - 1)
        tau = t - times[k]
        uk = u[k]
        return s[k] + sd[k] * tau + 0.5 * uk * tau**2, max(sd[k] + uk * tau, 0.0), uk

    @functools.cached_property
    def _lists(self) -> tuple[list[float], list[float], list[float], list[float]]:
        """t, s, ṡ at the nodes and s̈ per segment as Python lists, for :meth:`sample`."""
        return self.t.tolist(), self.s.tolist(), self.sd.tolist(), self.sdd_segment.tolist()

    @property
    def breakpoints(self) -> tuple[float, ...]:
        """The times [s] where s̈ jumps: the nodes between segments of different s̈, and t_f;
        () at rest. (The simulator redoes a step across one where a velocity bound acted.)"""
        if self.duration <= 0 or self.n_segments == 0:
            return ()
        u = self.sdd_segment
        inner = self.t[1:-1][u[1:] != u[:-1]]
        return (*(float(x) for x in inner), float(self.duration))

    @property
    def n_segments(self) -> int:
        """Number N of grid segments (0 for a zero-length motion)."""
        return int(self.s.size - 1)

    @overload
    def at_time(self, t: float) -> tuple[float, float, float]: ...

    @overload
    def at_time(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]: ...

    def at_time(self, t: Any) -> tuple[Any, Any, Any]:
        """(s, ṡ, s̈) at time(s) ``t`` [s] (scalar, or any array shape).

        Before t = 0 the profile is at rest at s0, from ``duration`` on at rest at sf
        (s̈ = 0 there, as the paper holds s = s_f after t_f); on [0, t_f) s̈ is the constant of
        the segment holding t, the segment (t_k, t_k+1] (the first one at t = 0).
        """
        tt = np.asarray(t, dtype=float)
        scalar = tt.ndim == 0
        tt = np.atleast_1d(tt)
        s = np.empty_like(tt)
        sd = np.zeros_like(tt)
        sdd = np.zeros_like(tt)
        before = tt < 0.0
        after = tt >= self.duration
        s[before] = self.s0
        s[after & ~before] = self.sf
        inside = ~(before | after)
        if np.any(inside) and self.n_segments > 0:
            ti = tt[inside]
            # at a node, the segment that ends there (as BangBangPlan.sample at t_s), so that
            # a step that ends on a jump of s̈ sees its left side only (simulator._split_step)
            k = np.clip(np.searchsorted(self.t, ti, side="left") - 1, 0, self.n_segments - 1)
            tau = ti - self.t[k]
            u = self.sdd_segment[k]
            s[inside] = self.s[k] + self.sd[k] * tau + 0.5 * u * tau**2
            sd[inside] = np.maximum(self.sd[k] + u * tau, 0.0)
            sdd[inside] = u
        if scalar:
            return float(s[0]), float(sd[0]), float(sdd[0])
        shape = np.shape(t)
        return s.reshape(shape), sd.reshape(shape), sdd.reshape(shape)

    def time_at(self, s: Any) -> np.ndarray:
        """The first time [s] the profile reaches path point(s) ``s`` (clipped into [s0, sf]),
        shape of ``s``: the inverse of :meth:`at_time`'s s(t), exact on the constant-s̈
        segments. On the segment (s_k, s_k+1] with ṡ_k and s̈ = u, Δ = s − s_k is reached after
        τ = 2Δ / (ṡ_k + √(ṡ_k² + 2 u Δ)) (the root of u τ²/2 + ṡ_k τ = Δ in the form without
        cancellation, also for u = 0). The time the reference passes a waypoint is this at the
        path's closest point to it (``BlendedPath.corner_s``, ``SplinePath.knots``)."""
        ss = np.clip(np.asarray(s, dtype=float), self.s0, self.sf)
        flat = ss.reshape(-1)
        if self.n_segments == 0:
            return np.zeros(ss.shape)
        k = np.clip(np.searchsorted(self.s, flat, side="left") - 1, 0, self.n_segments - 1)
        delta = np.maximum(flat - self.s[k], 0.0)
        v0 = self.sd[k]
        root = np.sqrt(np.maximum(v0 * v0 + 2.0 * self.sdd_segment[k] * delta, 0.0))
        den = v0 + root
        tau = np.where(den > 0.0, 2.0 * delta / np.where(den > 0.0, den, 1.0), 0.0)
        seg = self.t[k + 1] - self.t[k]
        out = self.t[k] + np.minimum(tau, seg)
        return out.reshape(ss.shape)

    def joint_trajectory(self, t: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q, q̇, q̈) [rad, rad/s, rad/s^2] at times ``t`` [s] (shape (m,)), each shape (m, n)."""
        s, sd, sdd = self.at_time(np.atleast_1d(np.asarray(t, dtype=float)))
        if self.along is not None:  # q̇ = q′ ṡ, q̈ = q′ s̈ + q″ ṡ²
            p = self.along
            d1, d2 = p(s, 1), p(s, 2)
            return p(s), d1 * sd[:, None], d1 * sdd[:, None] + d2 * (sd * sd)[:, None]
        return (
            np.outer(s, self.a) + self.b,
            np.outer(sd, self.a),
            np.outer(sdd, self.a),
        )


# ---- the coefficients of (★) ---------------------------------------------------------------
def line_dynamics(
    robot: Robot, a: np.ndarray, b: np.ndarray, s: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Coefficients of τ = A s̈ + B ṡ² + D ṡ + G along q(s) = a s + b, for ṡ > 0.

    Args:
        robot: the true arm, eq. (1).
        a, b: the path of eq. (5), shape (n,) each.
        s: path parameters [rad], shape (m,).

    Returns:
        A = M(q) a [N m s^2/rad], B = C(q, a) a [N m s^2/rad^2], D_i = b_i a_i (viscous b_i)
        [N m s/rad],
        G = g(q) + f_C∘sgn(a) [N m], each shape (m, n).
    """
    model = robot.model
    data = model.createData()  # not robot.data: keep this safe alongside other users
    s = np.asarray(s, dtype=float).reshape(-1)
    m, n = s.size, robot.n
    A = np.empty((m, n))
    B = np.empty((m, n))
    G = np.empty((m, n))
    zero = np.zeros(n)
    qs = np.outer(s, a) + b
    for j in range(m):
        q = qs[j]
        G[j] = pin.computeGeneralizedGravity(model, data, q)
        A[j] = pin.rnea(model, data, q, zero, a)  # M a + g
        B[j] = pin.nonLinearEffects(model, data, q, a)  # C(q, a) a + g
    A -= G
    B -= G
    D = np.broadcast_to(robot.viscous * a, (m, n)).copy()
    G_c = G + robot.coulomb * np.sign(a)
    return A, B, D, G_c


def path_dynamics(
    robot: Robot,
    path: JointPath,
    s: np.ndarray,
    derivatives: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Coefficients of τ = A s̈ + B ṡ² + D ṡ + G along any path q_d(s), for ṡ > 0 (★ with
    curvature).

    With q̇ = q′ ṡ and q̈ = q′ s̈ + q″ ṡ² (q′ = dq_d/ds, q″ = d²q_d/ds²), eq. (1) is

        τ = M(q) q′ s̈ + (M(q) q″ + C(q, q′) q′) ṡ² + b∘q′ ṡ + g(q) + f_C∘sgn(q′),

    since C(q, q′ ṡ) q′ ṡ = C(q, q′) q′ ṡ²: A = M q′, B = M q″ + C(q, q′) q′ (one RNEA,
    rnea(q, q′, q″) − g), D = b∘q′, G = g + f_C∘sgn(q′). On a :class:`LinePath` (q″ = 0,
    q′ = a) this is :func:`line_dynamics`, which it calls (the line's numbers bit for bit).

    Args:
        robot: the true arm, eq. (1).
        path: any :class:`~timescale.plan.path.JointPath` (C¹ on the interval of ``s``).
        s: path parameters [s-units], shape (m,).
        derivatives: ``path.derivatives(s)`` where the caller has it already (q_d, q_d′,
            q_d″, shape (m, n) each); None: evaluated here.

    Returns:
        A, B, D, G, each shape (m, n) (units as :func:`line_dynamics`).
    """
    s = np.asarray(s, dtype=float).reshape(-1)
    if isinstance(path, LinePath):
        return line_dynamics(robot, path.a, path.b, s)
    return _dynamics_at(robot, *(path.derivatives(s) if derivatives is None else derivatives))


def _dynamics_at(
    robot: Robot, qs: np.ndarray, d1: np.ndarray, d2: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`path_dynamics` from q_d, q_d′, q_d″ at the points, shape (m, n) each."""
    model = robot.model
    data = model.createData()
    m, n = qs.shape
    G = np.empty((m, n))
    for j in range(m):
        G[j] = pin.computeGeneralizedGravity(model, data, qs[j])
    A, B = inertial_rows(robot, qs, d1, d2, G)
    D = robot.viscous * d1
    G_c = G + robot.coulomb * np.sign(d1)
    return A, B, D, G_c


def inertial_rows(
    robot: Robot, q: np.ndarray, d1: np.ndarray, d2: np.ndarray, gravity: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The s̈ and ṡ² coefficients of eq. (1) along a path, A = M(q) q′ and B = M(q) q″ +
    C(q, q′) q′ [N m] (per unit s̈ and ṡ², s-units 1/s²), each by one RNEA per point:
    A = rnea(q, 0, q′) − g(q) and B = rnea(q, q′, q″) − g(q) (:func:`path_dynamics`).

    The RNEAs of all the points are one call each, Pinocchio's ``rneaInParallel`` (on one
    thread, its own ``ModelPool``: safe alongside other users of ``robot.data``), which runs
    ``pinocchio.rnea`` on each column: the same numbers bit for bit (tests/test_optimum.py),
    without a Python call per point (UR5, the 767 points of a retarget's plan along a
    5-waypoint path: the RNEAs take 1.3 ms of CPU instead of 2.3).

    Args:
        robot: the arm whose URDF dynamics are used.
        q, d1, d2: q_d(s), q_d′(s), q_d″(s) at m points, shape (m, n) each.
        gravity: g(q) [N m] at the same points, shape (m, n) (the caller has it already).

    Returns:
        (A, B) [N m], shape (m, n) each.
    """
    pool = pin.ModelPool(robot.model, 1)
    m, n = np.shape(q)
    A = np.empty((m, n))
    B = np.empty((m, n))
    # (n, m) column-major views of the (m, n) rows: Eigen maps them without a copy, and the
    # results land in A, B in place
    Q, V = np.asarray(q, dtype=float).T, np.asarray(d1, dtype=float).T
    pin.rneaInParallel(1, pool, Q, np.zeros((n, m), order="F"), V, A.T)  # M q′ + g
    pin.rneaInParallel(1, pool, Q, V, np.asarray(d2, dtype=float).T, B.T)  # M q″ + C q′ + g
    A -= gravity
    B -= gravity
    return A, B


def solve_along(
    path: JointPath,
    samples_of: Callable[[JointPath, np.ndarray], tuple[np.ndarray, ...]],
    rows_of: Callable[[JointPath, np.ndarray, tuple[np.ndarray, ...], np.ndarray], Any],
    limits: Limits,
    grid: int = DEFAULT_GRID,
    start_speed: float = 0.0,
) -> Any:
    """The phase-plane passes (:func:`timescale.plan.phase_plane.solve`) along ``path``, piece
    by piece: each C¹ piece between rest points (:meth:`~timescale.plan.path.JointPath.pieces`) on
    its own graded grid of ``grid`` segments (a node at each of the piece's breaks, where the
    rows are those of both sides), from rest to rest; the profiles joined at the rest points
    (ṡ = 0 there on both sides). ``samples_of(piece, s)`` gives what the rows need at each of
    the points ``s`` alone (arrays with one row per point: q′, q″, the dynamics, checked
    there), ``rows_of(piece, nodes, samples, cap)`` the
    :class:`~timescale.plan.phase_plane.Canonical` rows of a piece at its 2N + 1 grid points
    from them under the velocity cap ``cap`` of ``limits`` there (:func:`velocity_cap`, the
    one that needs a point's neighbours, made here).
    The first piece starts at ṡ = ``start_speed`` [1/s in s-units] (a start while moving).
    Returns the joined :class:`~timescale.plan.phase_plane.Profile`."""
    from timescale.plan import phase_plane

    parts = []
    for k, piece in enumerate(path.pieces()):
        breaks = piece.breaks
        nodes, dsdxi = phase_plane.grid(piece.s0, piece.sf, grid, breaks)
        samples = samples_of(piece, nodes)
        caps = VelocityCaps.along(limits, piece, nodes)
        rows = rows_of(piece, nodes, samples, caps.cap)
        at_break = np.isin(nodes, breaks)
        if np.any(at_break):
            # a node where q″ jumps ends one segment and starts the next: it must keep the
            # limits of both sides (the left one is the path just below the node, an ulp
            # away). Elsewhere the left points are the nodes themselves, whose samples (and
            # segments' caps) are known: only the breaks' are evaluated (the same values, a
            # point at a time)
            left = np.where(at_break, np.nextafter(nodes, -np.inf), nodes)
            below = samples_of(piece, left[at_break])
            both = []
            for here, there in zip(samples, below, strict=True):
                here = here.copy()
                here[at_break] = there
                both.append(here)
            rows = rows.join(rows_of(piece, left, tuple(both), caps.below(at_break)))
        parts.append(phase_plane.solve(nodes, dsdxi, rows, start_speed if k == 0 else 0.0))
    if len(parts) == 1:
        return parts[0]
    s = np.concatenate([parts[0].s, *(p.s[1:] for p in parts[1:])])
    x = np.concatenate([parts[0].x, *(p.x[1:] for p in parts[1:])])
    mvc = np.concatenate([parts[0].mvc, *(p.mvc[1:] for p in parts[1:])])
    return phase_plane.Profile(s, x, mvc)


# ---- the public planners -------------------------------------------------------------------
def time_optimal_line(
    robot: Robot,
    q_start: Any,
    q_goal: Any,
    *,
    torque_min: Any = None,
    torque_max: Any = None,
    model: Literal["true", "nominal"] = "true",
    m_hat: Any = None,
    grid: int = DEFAULT_GRID,
    s0: float = 1.0,
    limits: Limits | None = None,
    torque_margin: float = 0.0,
) -> Optimum:
    """Minimum-time traversal of the straight path from ``q_start`` to ``q_goal``.

    Args:
        robot: the arm; its torque limits and URDF velocity limits are used unless overridden.
        limits: the task's :class:`~timescale.plan.limits.Limits` (torque, velocity,
            acceleration), e.g. the plan's; default ``Limits.from_robot(robot)`` (with the
            ``torque_min``/``torque_max`` overrides below).
        q_start, q_goal: configurations [rad or m], shape (n,), inside the joint limits.
        torque_min, torque_max: overrides of τ^min, τ^max [N m] (scalar or shape (n,));
            ``torque_max`` alone means τ^min = −τ^max, as in :func:`~timescale.model.robot.load_robot`.
        model: "true" — the full dynamics (1) with friction; "nominal" — the decoupled model
            (4), M = diag(m_hat), no gravity, Coriolis or friction (then the result is the
            bang-bang profile (12)–(20)).
        m_hat: the nominal inertias m̂_i [N m s^2/rad], shape (n,) (required for "nominal").
        grid: number N of grid segments (the duration's error goes as N⁻²; the cost as N).
        s0: start of the path parameter (eq. (5) needs s0 > 0); sf = s0 + max_i |Δq_i|.
        torque_margin: the share m ∈ [0, 1) of the torque left after gravity and Coulomb
            friction that the optimum leaves to feedback, (1 − m)(τ^max − G) at each point
            (:func:`~timescale.plan.phase_plane.canonical_rows`; 0: the limits themselves; the
            "true" model only).

    Returns:
        the :class:`Optimum` profile; ṡ = 0 at both ends.

    Raises:
        ConfigurationError: bad start/goal; SettingsError: bad grid, s0, model or m_hat;
        LimitError: bad torque limits; InfeasibleError (naming the joint): the arm cannot hold
        still somewhere on the path (gravity beyond the limits), or cannot start, pass or stop.
    """
    qs = robot.check_configuration(q_start, "start")
    qg = robot.check_configuration(q_goal, "goal")
    r = _with_limits(robot, torque_min, torque_max)
    lim = _limits_for(r, limits, torque_min, torque_max)
    if model == "nominal":
        if m_hat is None:
            raise SettingsError("m_hat", None, "the nominal model needs the inertias m_hat")
        return time_optimal_line_nominal(
            m_hat,
            lim.torque_min,
            lim.torque_max,
            qs,
            qg,
            grid=grid,
            s0=s0,
            names=r.joint_names,
            velocity_max=lim.velocity_max,
            accel_max=lim.accel_max,
        )
    if model != "true":
        raise SettingsError("model", model, "expected 'true' or 'nominal'")
    return _true_optimum(r, LinePath.between(qs, qg, s0=s0), lim, grid, torque_margin=torque_margin)


def time_optimal_path(
    robot: Robot,
    path: JointPath,
    *,
    limits: Limits | None = None,
    torque_min: Any = None,
    torque_max: Any = None,
    grid: int = DEFAULT_GRID,
    start_speed: float = 0.0,
    torque_margin: float = 0.0,
) -> Optimum:
    """Minimum-time traversal of any path (:func:`time_optimal_line`, generalised) by the true
    arm (1) under its torque, velocity and acceleration limits.

    The torque rows are those of :func:`path_dynamics`, τ = M q′ s̈ + (M q″ + C(q, q′) q′) ṡ²
    + b∘q′ ṡ + g + f_C∘sgn(q′); the velocity limits cap ṡ at min_i v_i/|q_i′(s)|, held
    between the grid nodes too (:func:`velocity_cap`); the acceleration limits are the rows −α_i ≤ q_i′ s̈ + q_i″ ṡ² ≤ α_i of the canonical
    form (their own ṡ² term: the path's curvature). One phase-plane algorithm
    (:mod:`timescale.plan.phase_plane`) solves it, on each C¹ piece between rest points from
    rest to rest (:func:`solve_along`). On a :class:`~timescale.plan.path.LinePath` it is
    :func:`time_optimal_line`'s computation, bit for bit.

    Args:
        robot: the arm; its torque limits and URDF velocity limits unless overridden.
        path: any :class:`~timescale.plan.path.JointPath` inside the joint limits.
        limits, torque_min, torque_max: as for :func:`time_optimal_line`.
        grid: number N of grid segments per piece.
        start_speed: ṡ at the start [1/s in s-units] (0: from rest; a start while moving:
            the arm's q̇ = q_d′(s0) ṡ there; above the velocity cap it first brakes as hard
            as the torque allows, :func:`timescale.plan.phase_plane.solve`); it ends at rest.
        torque_margin: as for :func:`time_optimal_line`.

    Returns:
        the :class:`Optimum`; on a path other than the line ``along`` is the path and ``a``,
        ``b`` are NaN (the profile's joints: :meth:`Optimum.joint_trajectory`).

    Raises:
        SettingsError: bad grid, limits of the wrong size; LimitError: bad torque limits;
        InfeasibleError (naming the joint): as :func:`time_optimal_line`.
    """
    r = _with_limits(robot, torque_min, torque_max)
    lim = _limits_for(r, limits, torque_min, torque_max)
    if path.n != r.n:
        raise SettingsError("path", path.n, f"expected a path of {r.n} joints")
    return _true_optimum(r, path, lim, grid, _start_speed(start_speed), torque_margin)


def _start_speed(x: Any) -> float:
    """A start speed ṡ_0 ≥ 0 [1/s] checked (one line naming it)."""
    if not (isinstance(x, int | float) and math.isfinite(x) and x >= 0):
        raise SettingsError("start_speed", x, "the path speed at the start must be finite, ≥ 0")
    return float(x)


def _true_optimum(
    r: Robot,
    path: JointPath,
    lim: Limits,
    grid: int,
    start_speed: float = 0.0,
    torque_margin: float = 0.0,
) -> Optimum:
    """The true arm's optimum along ``path`` (limits already resolved), from ṡ = start_speed,
    with ``torque_margin`` of the torque left after the statics left out."""
    _check_grid(grid)
    torque_margin = check_torque_margin(torque_margin)
    tmin, tmax = lim.torque_min, lim.torque_max
    s0 = path.s0
    if isinstance(path, LinePath) and start_speed == 0.0:
        a, b, sf = path.a, path.b, path.sf
        sd_cap, sdd_cap = lim.path_velocity_max(a), lim.path_accel_max(a)
        if sf == s0:
            qs = path.start
            _check_hold(
                r.gravity_torque(qs)[None, :],
                np.array([s0]),
                qs[None, :],
                tmin,
                tmax,
                r.joint_names,
            )
            return _rest(s0, a, b, "true")
        nodes, dsdxi = _grid(s0, sf, grid)
        A, B, D, G = line_dynamics(r, a, b, nodes)
        hold = G - r.coulomb * np.sign(a)
        _check_hold(hold, nodes, np.outer(nodes, a) + b, tmin, tmax, r.joint_names)
        return _profile(
            nodes,
            dsdxi,
            A,
            B,
            D,
            G,
            tmin,
            tmax,
            r.joint_names,
            a,
            b,
            "true",
            sd_cap,
            sdd_cap,
            torque_margin,
        )
    from timescale.plan import phase_plane

    def samples_of(piece: JointPath, s: np.ndarray) -> tuple[np.ndarray, ...]:
        q, d1, d2 = piece.derivatives(s)  # one pass of the path for the three orders
        A, B, D, G = path_dynamics(r, piece, s, (q, d1, d2))
        _check_hold(G - r.coulomb * np.sign(d1), s, q, tmin, tmax, r.joint_names)
        return A, B, D, G, d1, d2

    def rows_of(
        piece: JointPath, nodes: np.ndarray, samples: tuple[np.ndarray, ...], cap: np.ndarray
    ) -> Any:
        A, B, D, G, d1, d2 = samples
        return phase_plane.canonical_rows(
            nodes,
            A,
            B,
            D,
            G,
            tmin,
            tmax,
            r.joint_names,
            cap,
            math.inf,
            _accel_rows(lim, d1, d2),
            torque_margin,
        )

    prof = solve_along(path, samples_of, rows_of, lim, grid, start_speed)
    return _along_optimum(prof, path, "true")


def check_torque_margin(margin: Any, name: str = "torque_margin") -> float:
    """A torque margin m ∈ [0, 1) checked (one line naming ``name``): the share of the torque
    left after the statics that a plan leaves to feedback
    (:func:`~timescale.plan.phase_plane.canonical_rows`)."""
    if not (isinstance(margin, int | float) and math.isfinite(margin) and 0.0 <= margin < 1.0):
        raise SettingsError(name, margin, "must be in [0, 1)")
    return float(margin)


def velocity_cap(lim: Limits, piece: JointPath, nodes: np.ndarray) -> np.ndarray:
    """The velocity limits' cap ṡ ≤ ṡ_cap [1/s] at the 2N + 1 points ``nodes`` of a grid
    (:func:`timescale.plan.phase_plane.grid`) along ``piece``, such that the profile keeps
    |q_i′(s) ṡ| ≤ v_i at every s between the grid nodes too, not only at them.

    Between two grid nodes s_k, s_{k+1} (even points, h = s_{k+1} − s_k) the passes' profile
    has constant s̈, so x = ṡ² is *linear* in s. Joint i's limit is x(s) ≤ C_i(s) =
    v_i²/q_i′(s)². A linear x stays below C_i on the segment if it is below, at both ends,
    one linear function ℓ that is itself below C_i on the segment. Two such ℓ:

    - the constant v_i²/Q_i², Q_i = max |q_i′| over the segment
      (:meth:`~timescale.plan.path.JointPath.speed_bound`, exact by the arcs' geometry and the
      spline's quadratic q′); first order: it lies O(h/r) below C_i;
    - the chord of C_i less its convexity, C_i(s_e) − h² M_i/8 at each end s_e, with
      M_i ≥ C_i″ on the segment (C(s) ≥ chord(s) − M (s − s_k)(s_{k+1} − s)/2). With
      w = |q_i′|, C_i″ = v_i² (6 w′²/w⁴ − 2 w″/w³) ≤ v_i² (6 D2²/m⁴ + 2 D3/m³), from
      m = min |q_i′|, D2 = max |q_i″|, D3 = max |q_i‴| on the segment
      (:meth:`~timescale.plan.path.JointPath.derivative_bounds`); none where m = 0.
      Second order: O(h²), like the passes themselves.

    Per segment and joint the one whose worse end loses less, relative to C_i there, is taken:
    the chord loses h² M_i/8 at both ends, the constant loses max C_i − v_i²/Q_i² at the end
    where C_i is larger (so a joint whose |q_i′| grows fast across a tight segment keeps the
    constant, exact where it binds). The cap at node k is the least over the joints and the
    two segments that meet there, √ of it; the midpoint of a segment takes the smaller of the
    segment's own two end values. A switch node that the forward
    pass inserts inside a segment lies on the chord of two values below ℓ, so below ℓ too.
    Where q′ is constant on a segment (the line, a straight stretch of a blend) M = 0 and the
    cap is the pointwise min_i v_i/|q_i′| of :meth:`Limits.path_velocity_max_along`, the same
    numbers. What it costs in time, against the cap at the nodes alone (which let the profile
    run up to 4.3e-5 over between nodes), where a plan rides a velocity limit on a curve
    (velocity scale 0.3): 0.0002 % on the UR5's blend and 0.003 % on the Panda's spline at
    N = 1000, 0.001 % at N = 2000 (tests/test_path_plan.py; with the constant bound alone it
    was 0.61 % and 0.31 %, first order).
    """
    return VelocityCaps.along(lim, piece, nodes).cap


@dataclass(frozen=True, eq=False)
class VelocityCaps:
    """:func:`velocity_cap` at the 2N + 1 points of a grid, with what it was made of: the caps
    each of the N segments puts on its two end nodes (``start``, ``stop``) and the pointwise
    cap at every point, so that the cap of the same grid with a few nodes moved (the rows an
    ulp below a path's breaks, :func:`solve_along`) recomputes only the segments those nodes
    end (:meth:`below`): every value is a segment's or a point's own, so the others are the
    same numbers."""

    lim: Limits  #: the limits
    piece: JointPath  #: the path (piece) the grid lies on
    nodes: np.ndarray  #: the grid's points [s-units], shape (2N+1,)
    speed: np.ndarray  #: |q′| at the grid's nodes (the even points), shape (N+1, n)
    #: the cap [1/s] each segment puts on its first node, shape (N,) (None: no velocity limits)
    start: np.ndarray | None
    stop: np.ndarray | None  #: … and on its last node, shape (N,)
    pointwise: np.ndarray  #: min_i v_i/|q_i′| at every point [1/s], shape (2N+1,)
    cap: np.ndarray  #: the cap at every point [1/s], shape (2N+1,) (:func:`velocity_cap`)

    @classmethod
    def along(cls, lim: Limits, piece: JointPath, nodes: np.ndarray) -> VelocityCaps:
        """The caps of the grid ``nodes`` along ``piece``."""
        d1 = piece(nodes, 1)
        pointwise = lim.path_velocity_max_along(d1)
        w = np.abs(d1[::2])
        even = nodes[::2]
        start, stop = _segment_caps(lim, piece, even[:-1], even[1:], w[:-1], w[1:])
        return cls(lim, piece, nodes, w, start, stop, pointwise, _node_caps(start, stop, pointwise))

    def below(self, moved: np.ndarray) -> np.ndarray:
        """The cap at the grid's points with those at ``moved`` (a mask, shape (2N+1,)) taken an
        ulp below (``nextafter(s, −inf)``): the pointwise cap there and the segments that end at
        a moved node anew, the rest as they are."""
        at = np.flatnonzero(moved)
        left = np.nextafter(self.nodes[at], -np.inf)
        d1 = self.piece(left, 1)
        pointwise = self.pointwise.copy()
        pointwise[at] = self.lim.path_velocity_max_along(d1)
        if self.start is None or self.stop is None:  # no velocity limits: the pointwise cap
            return pointwise
        on_node = at % 2 == 0  # the moved nodes among the grid's nodes (not midpoints)
        node = at[on_node] // 2
        even = self.nodes[::2].copy()
        even[node] = left[on_node]
        w = self.speed.copy()
        w[node] = np.abs(d1[on_node])
        seg = np.unique(np.concatenate([node - 1, node]))  # the segments they end
        seg = seg[(seg >= 0) & (seg < self.start.size)]
        start, stop = self.start.copy(), self.stop.copy()
        start[seg], stop[seg] = _segment_caps(
            self.lim, self.piece, even[seg], even[seg + 1], w[seg], w[seg + 1]
        )
        return _node_caps(start, stop, pointwise)


def _segment_caps(
    lim: Limits,
    piece: JointPath,
    lo: np.ndarray,
    hi: np.ndarray,
    w_lo: np.ndarray,
    w_hi: np.ndarray,
) -> tuple[np.ndarray | None, np.ndarray | None]:
    """The caps [1/s] that the segments [lo_k, hi_k] (shape (m,)) put on their first and last
    node (:func:`velocity_cap`'s two linear bounds, joint by joint, the least over the joints),
    from |q′| at their ends (``w_lo``, ``w_hi``, shape (m, n)); (None, None) without velocity
    limits."""
    if not lim.has_velocity_limits:
        return None, None
    v = lim.velocity_max[None, :]
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        Q, bounds = piece.interval_bounds(lo, hi)  # speed_bound, derivative_bounds: one pass
        flat = np.where(Q > 0.0, (v / np.where(Q > 0.0, Q, 1.0)) ** 2, math.inf)  # (m, n)
        e_lo, e_hi = (
            np.where(w > 0.0, v / np.where(w > 0.0, w, 1.0), math.inf) for w in (w_lo, w_hi)
        )
        if bounds is None:
            left, right = flat, flat
        else:
            m, D2, D3 = bounds
            nonzero = m > 0.0  # q_i′ keeps off 0 on the segment
            mm = np.where(nonzero, m, 1.0)
            M = np.where(nonzero, v * v * (6.0 * D2 * D2 / mm**4 + 2.0 * D3 / mm**3), math.inf)
            M = np.where((D2 == 0.0) & (D3 == 0.0) & nonzero, 0.0, M)
            drop = (hi - lo)[:, None] ** 2 * M / 8.0
            cl, cr = e_lo**2 - drop, e_hi**2 - drop  # C_i = v_i²/q_i′² (inf² = inf at q_i′ = 0)
            chord = cl + cr > 2.0 * flat
            left, right = np.where(chord, cl, flat), np.where(chord, cr, flat)
            straight = M == 0.0  # the pointwise cap, the same numbers (and no √ of a square)
    ratio_l = np.sqrt(np.maximum(left, 0.0))
    ratio_r = np.sqrt(np.maximum(right, 0.0))
    if bounds is not None:
        ratio_l = np.where(straight, e_lo, ratio_l)
        ratio_r = np.where(straight, e_hi, ratio_r)
    return ratio_l.min(axis=1), ratio_r.min(axis=1)


def _node_caps(
    start: np.ndarray | None, stop: np.ndarray | None, pointwise: np.ndarray
) -> np.ndarray:
    """The cap at the 2N + 1 points from the segments' (:func:`_segment_caps`): at a node the
    lower of the two segments that meet there, at a midpoint its segment's lower end value;
    none above the pointwise cap."""
    if start is None or stop is None:
        return pointwise  # inf everywhere without velocity limits
    cap = np.empty(pointwise.size)
    cap[2:-1:2] = np.minimum(stop[:-1], start[1:])
    cap[0], cap[-1] = start[0], stop[-1]
    cap[1::2] = np.minimum(start, stop)
    return np.minimum(cap, pointwise)


def _accel_rows(
    lim: Limits, d1: np.ndarray, d2: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """The acceleration-limit rows (q′, q″, α) of :func:`~timescale.plan.phase_plane.canonical_rows`
    on a curved path; None without acceleration limits."""
    return (d1, d2, lim.accel_max) if np.any(np.isfinite(lim.accel_max)) else None


def _along_optimum(prof: Any, path: JointPath, model: str) -> Optimum:
    """The :class:`Optimum` of a profile along a path other than the line."""
    nan = np.full(path.n, math.nan)
    opt = profile_to_optimum(prof, nan, nan.copy(), model)
    return dataclasses.replace(opt, along=path, q_start=path.start, q_goal=path.goal)


def time_optimal_line_nominal(
    m_hat: Any,
    torque_min: Any,
    torque_max: Any,
    q_start: Any,
    q_goal: Any,
    *,
    grid: int = DEFAULT_GRID,
    s0: float = 1.0,
    names: tuple[str, ...] | None = None,
    velocity_max: Any = None,
    accel_max: Any = None,
) -> Optimum:
    """Phase-plane optimum on the decoupled nominal model (4), m̂_i q̈_i = τ_i.

    The same algorithm as :func:`time_optimal_line` with A = m̂∘a and B = D = G = 0; it must
    reproduce the bang-bang duration of eqs. (13)–(20) (0.37366 s for the paper's example),
    and the bang–coast–bang one of :mod:`timescale.plan.bang_bang` under velocity limits.

    Args:
        m_hat: nominal inertias [N m s^2/rad], scalar or shape (n,), positive.
        torque_min, torque_max: τ^min < 0 < τ^max [N m], scalar or shape (n,).
        q_start, q_goal: shape (n,) [rad].
        grid, s0: as for :func:`time_optimal_line`.
        names: joint names for error messages (default "joint1", "joint2", ...).
        velocity_max, accel_max: joint limits v_i [rad/s], α_i [rad/s^2], scalar or shape
            (n,); None or inf: none.
    """
    path = LinePath.between(q_start, q_goal, s0=s0)  # checks shapes, finiteness and s0
    n = path.n
    mh = _vector(m_hat, n, "m_hat")
    if np.any(~np.isfinite(mh)) or np.any(mh <= 0):
        raise SettingsError("m_hat", list(mh), "nominal inertias must be positive and finite")
    tmin = _vector(torque_min, n, "torque_min")
    tmax = _vector(torque_max, n, "torque_max")
    if (
        np.any(~np.isfinite(tmin))
        or np.any(~np.isfinite(tmax))
        or np.any(tmin >= 0)
        or np.any(tmax <= 0)
    ):
        raise SettingsError(
            "torque limits", (list(tmin), list(tmax)), "need τ^min < 0 < τ^max, finite"
        )
    _check_grid(grid)
    names = names or tuple(f"joint{i + 1}" for i in range(n))
    inf = np.full(n, math.inf)
    lim = Limits(
        tmin,
        tmax,
        inf if velocity_max is None else joint_vector(velocity_max, n, "velocity_max"),
        inf if accel_max is None else joint_vector(accel_max, n, "accel_max"),
        names,
    )
    a, b, sf = path.a, path.b, path.sf
    if sf == s0:
        return _rest(s0, a, b, "nominal")
    nodes, dsdxi = _grid(s0, sf, grid)
    m = nodes.size
    A = np.broadcast_to(mh * a, (m, n)).copy()
    Z = np.zeros((m, n))
    return _profile(
        nodes,
        dsdxi,
        A,
        Z,
        Z,
        Z,
        tmin,
        tmax,
        names,
        a,
        b,
        "nominal",
        lim.path_velocity_max(a),
        lim.path_accel_max(a),
    )


def time_optimal_profile(
    coefficients: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]],
    s0: float,
    sf: float,
    torque_min: Any,
    torque_max: Any,
    *,
    grid: int = DEFAULT_GRID,
    names: tuple[str, ...] | None = None,
    a: np.ndarray | None = None,
    b: np.ndarray | None = None,
    model: str = "custom",
    sd_max: float = math.inf,
    sdd_cap: float = math.inf,
) -> Optimum:
    """Time-optimal s(t) from rest at s0 to rest at sf for any dynamics of the form (★).

    The engine behind :func:`time_optimal_line` and :func:`time_optimal_line_nominal`.

    Args:
        coefficients: s [rad], shape (m,) -> (A, B, D, G), each shape (m, n), such that the
            torques are τ = A s̈ + B ṡ² + D ṡ + G for ṡ > 0.
        s0, sf: the path interval, s0 < sf [rad].
        torque_min, torque_max: τ^min < τ^max [N m], scalar or shape (n,).
        grid: number N of segments (nodes at s(ξ) for ξ uniform, graded towards both ends).
        names: joint names for error messages; a, b: stored in the result (the straight path of
            eq. (5); zeros if not given).
        sd_max: a cap on ṡ [1/s] (velocity limits; inf: none); sdd_cap: |s̈| ≤ sdd_cap
            [1/s^2] (acceleration limits; inf: none).

    Raises:
        InfeasibleError: no admissible profile (the arm cannot start, pass or stop).
    """
    _check_grid(grid)
    if not (math.isfinite(s0) and math.isfinite(sf) and sf > s0):
        raise SettingsError("sf", sf, f"the path interval must be finite with sf > s0 = {s0}")
    nodes, dsdxi = _grid(float(s0), float(sf), grid)
    A, B, D, G = (np.asarray(c, dtype=float) for c in coefficients(nodes))
    n = A.shape[1]
    tmin = _vector(torque_min, n, "torque_min")
    tmax = _vector(torque_max, n, "torque_max")
    if np.any(tmin >= tmax):
        raise SettingsError("torque limits", (list(tmin), list(tmax)), "need τ^min < τ^max")
    names = names or tuple(f"joint{i + 1}" for i in range(n))
    a_ = np.zeros(n) if a is None else np.asarray(a, dtype=float)
    b_ = np.zeros(n) if b is None else np.asarray(b, dtype=float)
    return _profile(nodes, dsdxi, A, B, D, G, tmin, tmax, names, a_, b_, model, sd_max, sdd_cap)


# ---- internals -----------------------------------------------------------------------------
def optimum_at_band(opt: Optimum, band: float) -> float:
    """When the exact optimum ``opt`` enters the goal band for good [s]: the first t after
    which max_i |q_goal,i − q_i(t)| ≤ ``band`` [rad].

    On the line it is the first t with max_i |a_i| (s_f − s(t)) ≤ ``band`` (s rises
    monotonically; bisection on :meth:`Optimum.at_time` to 1e-12 of t_f). Along another path
    (:attr:`Optimum.along`) the distance is not monotone in s: the last node of the profile
    outside the band is found on the path itself, and the crossing is bisected on the segment
    after it.

    The yardstick of a time to the goal's band (the arm matrix's ``ratio_at_band``, a
    retarget's ``time_to_goal_over_optimum_at_band``), not t_f: on a short motion the band is a fair share of the way (on a 0.1 rad motion braking at full
    torque, the last 1e-3 rad take ~10 % of the braking), and t@band / t_f can fall below 1
    for an arm that follows the optimum exactly.
    """
    if opt.duration <= 0:
        return 0.0
    path = opt.along
    if path is None:
        reach = float(np.max(np.abs(opt.a), initial=0.0))
        if reach * (opt.sf - opt.s0) <= band:
            return 0.0
        target = opt.sf - band / reach

        def inside(t: float) -> bool:
            return float(opt.at_time(t)[0]) >= target

        lo, hi = 0.0, float(opt.duration)
    else:
        goal = path.goal

        def far(s: Any) -> np.ndarray:
            return np.asarray(np.max(np.abs(np.atleast_2d(path(s)) - goal), axis=1))

        outside = np.flatnonzero(far(opt.s) > band)
        if outside.size == 0:
            return 0.0
        k = int(outside[-1])

        def inside(t: float) -> bool:
            return bool(far(opt.at_time(t)[0])[0] <= band)

        lo, hi = float(opt.t[k]), float(opt.t[min(k + 1, opt.t.size - 1)])
    while hi - lo > 1e-12 * opt.duration:
        mid = 0.5 * (lo + hi)
        if inside(mid):
            hi = mid
        else:
            lo = mid
    return hi


def _limits_for(robot: Robot, limits: Limits | None, torque_min: Any, torque_max: Any) -> Limits:
    """``limits``, or the robot's (torque overrides already applied to ``robot``)."""
    if limits is None:
        return Limits.from_robot(robot)
    if limits.n != robot.n:
        raise SettingsError("limits", limits.n, f"expected limits for {robot.n} joints")
    if torque_min is not None or torque_max is not None:  # the explicit torque overrides win
        return Limits(
            robot.torque_min,
            robot.torque_max,
            limits.velocity_max,
            limits.accel_max,
            limits.joint_names,
            limits.velocity_scale,
            limits.velocity_unlimited,
        )
    return limits


def _with_limits(robot: Robot, torque_min: Any, torque_max: Any) -> Robot:
    """The robot under overridden limits; ``torque_max`` alone means ±torque_max (as load_robot)."""
    if torque_min is None and torque_max is None:
        return robot
    if torque_min is None:
        torque_min = -np.asarray(torque_max, dtype=float)
    return robot.with_torque_limits(torque_min, torque_max)


def _vector(value: Any, n: int, what: str) -> np.ndarray:
    try:
        return np.broadcast_to(np.asarray(value, dtype=float), (n,)).copy()
    except (TypeError, ValueError):
        raise SettingsError(what, value, f"expected a number or {n} numbers") from None


def _grid(s0: float, sf: float, grid: int) -> tuple[np.ndarray, np.ndarray]:
    """The graded grid of :func:`timescale.plan.phase_plane.grid`."""
    from timescale.plan import phase_plane

    return phase_plane.grid(s0, sf, grid)


def _check_grid(grid: Any) -> None:
    if isinstance(grid, bool) or not isinstance(grid, int | np.integer) or grid < 2:
        raise SettingsError("grid", grid, "the number of segments must be an integer ≥ 2")


def _line(qs: np.ndarray, qg: np.ndarray, s0: float) -> tuple[np.ndarray, np.ndarray, float]:
    """a, b, sf of eq. (5) with the default normalisation (NOTES.md), as the planner's path."""
    path = LinePath.between(qs, qg, s0=s0)
    return path.a, path.b, path.sf


def _rest(s0: float, a: np.ndarray, b: np.ndarray, model: str) -> Optimum:
    one = np.array([s0])
    zero = np.zeros(1)
    return Optimum(
        0.0,
        zero.copy(),
        one,
        zero.copy(),
        zero.copy(),
        np.zeros(0),
        s0,
        s0,
        a,
        b,
        model,
        np.zeros(1),
    )


def _check_hold(
    g: np.ndarray,
    s: np.ndarray,
    q: np.ndarray,
    tmin: np.ndarray,
    tmax: np.ndarray,
    names: tuple[str, ...],
) -> None:
    """InfeasibleError if the gravity torque g(q(s)) (shape (m, n)) leaves [τ^min, τ^max]."""
    bad = (g > tmax) | (g < tmin)
    if np.any(bad):
        j, i = np.argwhere(bad)[0]
        lim = (tmin[i], tmax[i])
        raise InfeasibleError(
            names[i],
            float(g[j, i]),
            f"the gravity torque at s = {s[j]:.6g} (q = {np.round(q[j], 4).tolist()}) is beyond the "
            f"torque limits [{lim[0]:g}, {lim[1]:g}] N m: the arm cannot hold still on the path",
        )


def _profile(
    nodes: np.ndarray,
    dsdxi: np.ndarray,
    A: np.ndarray,
    B: np.ndarray,
    D: np.ndarray,
    G: np.ndarray,
    tmin: np.ndarray,
    tmax: np.ndarray,
    names: tuple[str, ...],
    a: np.ndarray,
    b: np.ndarray,
    model: str,
    sd_max: float | np.ndarray = math.inf,
    sdd_cap: float = math.inf,
    torque_margin: float = 0.0,
) -> Optimum:
    """Phase-plane optimum for (★) given on ``nodes`` (2N+1 points: grid nodes and midpoints).

    ``nodes`` = s(ξ) on a uniform ξ grid (:func:`timescale.plan.phase_plane.grid`), ``dsdxi`` = ds/dξ there; A, B, D, G
    have shape (2N+1, n). The passes integrate dx/dξ = 2 s̈ ds/dξ. ``sd_max`` caps the MVC
    (velocity limits), ``sdd_cap`` adds |s̈| ≤ sdd_cap (acceleration limits) as one more row
    of the bounds; ``torque_margin`` leaves that share of the torque left after G out
    (:func:`~timescale.plan.phase_plane.canonical_rows`). Returns the Optimum on the N+1 even
    nodes.
    """
    from timescale.plan import phase_plane

    rows = phase_plane.canonical_rows(
        nodes, A, B, D, G, tmin, tmax, names, sd_max, sdd_cap, torque_margin=torque_margin
    )
    prof = phase_plane.solve(nodes, dsdxi, rows)
    return profile_to_optimum(prof, a, b, model)


def profile_to_optimum(prof: Any, a: np.ndarray, b: np.ndarray, model: str) -> Optimum:
    """The :class:`Optimum` of the passes' ``prof`` (:class:`timescale.plan.phase_plane.Profile`):
    node times from constant s̈ on each segment, Δt_i = 2 Δs / (ṡ_i + ṡ_{i+1})."""
    s, X, mvc = prof.s, prof.x, prof.mvc
    ds = np.diff(s)
    sd = np.sqrt(X)
    dt = 2.0 * ds / (sd[:-1] + sd[1:])
    t = np.concatenate([[0.0], np.cumsum(dt)])
    u = (X[1:] - X[:-1]) / (2.0 * ds)
    sdd = np.empty(s.size)
    sdd[0], sdd[-1] = u[0], u[-1]
    sdd[1:-1] = 0.5 * (u[:-1] + u[1:])
    return Optimum(
        duration=float(t[-1]),
        t=t,
        s=s,
        sd=sd,
        sdd=sdd,
        sdd_segment=u,
        s0=float(s[0]),
        sf=float(s[-1]),
        a=a,
        b=b,
        model=model,
        mvc=mvc,
    )
