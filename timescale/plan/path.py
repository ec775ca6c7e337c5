"""Joint paths q_d(s), s ∈ [s0, sf]: the straight line of eq. (5), and paths through waypoints.

Every path is callable as ``path(s, order)`` like a toppra path (toppra accepts any object with
``__call__(s, order)`` and ``path_interval``): ``order`` 0 gives q_d(s), 1 gives q_d′(s) =
dq_d/ds, 2 gives q_d″(s) = d²q_d/ds². ``s`` may be a scalar (result shape (n,)) or an array of
shape (m,) (result shape (m, n)). The interface is :class:`JointPath`; the implementations:

- :class:`LinePath`: q_d(s) = a s + b, eq. (5), with the normalisation of ``NOTES.md``
  (q_d′ = a, q_d″ = 0);
- :class:`BlendedPath`: the polyline through waypoints with circular corner blends as in
  Kunz and Stilman (C¹, bounded curvature, each corner within ``max_deviation`` of its
  waypoint; ``max_deviation = 0``: the path stops at the waypoint);
- :class:`SplinePath`: the cubic spline through the waypoints on a chord-length parameter.

Along a path the joint velocity and acceleration are q̇ = q_d′(s) ṡ and
q̈ = q_d′(s) s̈ + q_d″(s) ṡ² (the curvature term q_d″ ṡ², zero on the line). A path may have
*rest points* (:attr:`JointPath.rests`, interior s where ṡ must be 0: a corner passed at
``max_deviation = 0``); between them it is C¹, and :meth:`JointPath.pieces` gives the C¹ pieces.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Iterator
from dataclasses import dataclass, field, replace
from functools import cached_property
from typing import Any, ClassVar

import numpy as np

from timescale.exceptions import ConfigurationError, SettingsError

__all__ = ["BlendedPath", "JointPath", "KernelPath", "LinePath", "SplinePath", "check_waypoints"]


class JointPath(ABC):
    """A joint path q_d(s), s ∈ [s0, sf], s0 > 0, callable as ``path(s, order)`` (order 0, 1, 2).

    Subclasses hold ``s0`` and ``sf`` [s-units] and implement :meth:`__call__`; q_d must be C¹
    on each of :meth:`pieces`, with rest points (ṡ = 0) between pieces.
    """

    kind: ClassVar[str] = "path"  #: "line", "blend" or "spline" (summaries, messages)
    s0: float  #: start of the path parameter [s-units], > 0 (the c̈ bounds divide by s)
    sf: float  #: end of the path parameter [s-units], ≥ s0

    @abstractmethod
    def __call__(self, s: float | np.ndarray, order: int = 0) -> np.ndarray:
        """q_d(s) [rad or m] (order 0), q_d′(s) (1) or q_d″(s) (2); shape (n,) or (len(s), n)."""

    def derivatives(self, s: float | np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q_d(s), q_d′(s), q_d″(s)), each as ``path(s, order)`` gives it: the three orders
        at the same points, which the planners need together (a family evaluated by the path
        kernel computes them in one pass, :func:`~timescale.plan.path_kernel.evaluate_all`)."""
        return self(s), self(s, 1), self(s, 2)

    @property
    def path_interval(self) -> np.ndarray:
        """[s0, sf], as toppra names it."""
        return np.array([self.s0, self.sf])

    @property
    def n(self) -> int:
        """Number of joints."""
        return int(np.asarray(self(self.s0)).size)

    @property
    def length(self) -> float:
        """sf − s0 [s-units]."""
        return self.sf - self.s0

    @property
    def start(self) -> np.ndarray:
        """q_d(s0), shape (n,)."""
        return np.asarray(self(self.s0), dtype=float)

    @property
    def goal(self) -> np.ndarray:
        """q_d(sf), shape (n,)."""
        return np.asarray(self(self.sf), dtype=float)

    @property
    def rests(self) -> tuple[float, ...]:
        """Interior path points s0 < s < sf where the path stops (ṡ = 0); () for a C¹ path."""
        return ()

    @property
    def breaks(self) -> np.ndarray:
        """Interior s the planners' grids put a node at, sorted: where q_d″ jumps (the path is
        C¹ but not C² there) and where a joint's q_d,i′ crosses 0 (its acceleration row
        −α_i ≤ q_i′ s̈ + q_i″ ṡ² ≤ α_i is singular there, and the maximum-velocity curve dips
        to √(α_i/|q_i″|)); empty if none."""
        return np.zeros(0)

    @property
    def jumps(self) -> np.ndarray:
        """Interior s where q_d′ or q_d″ jumps, sorted (a subset of :attr:`breaks`): where a
        fixed integration step across is first-order accurate only, so the simulator splits a
        step where the reference's σ crosses one (:class:`~timescale.sim.common.PathBreaks`);
        empty for a C² path."""
        return np.zeros(0)

    @abstractmethod
    def packed(self) -> np.ndarray:
        """The path as the flat float64 array ``P`` of :mod:`timescale.plan.path_kernel`, which
        :func:`~timescale.plan.path_kernel.path_point` evaluates in compiled code (the
        controllers' kernels); the same array for every call (do not write into it)."""

    def pieces(self) -> tuple[JointPath, ...]:
        """The C¹ pieces between the rest points, in order, each a :class:`JointPath` on its own
        sub-interval (evaluated with the one-sided derivatives of that piece at its ends)."""
        return (self,)

    def summary(self) -> dict[str, Any]:
        """JSON-serialisable: the kind and the interval of the path."""
        return {"kind": self.kind, "s0": self.s0, "sf": self.sf, "length": self.length}

    def speed_bound(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """max |q_d,i′(s)| over each interval s ∈ [lo_j, hi_j] (lo ≤ hi, shape (m,)), shape
        (m, n): what a velocity cap ṡ ≤ v_i / |q_i′| needs to hold *between* the grid nodes
        of a plan, not only at them (:func:`timescale.plan.optimum.velocity_cap`).

        Exact for the line, the blend and the spline (their methods). For any other path
        this default is a first-order bound: the larger end value plus half the interval times
        the larger |q_i″| at its ends, |q_i′(s)| ≤ |q_i′(end)| + |s − end| max|q_i″| from the
        nearer end, exact where q″ is constant on the interval and conservative by O(h²)
        otherwise."""
        lo = np.asarray(lo, dtype=float).reshape(-1)
        hi = np.asarray(hi, dtype=float).reshape(-1)
        ends = np.maximum(np.abs(self(lo, 1)), np.abs(self(hi, 1)))
        curv = np.maximum(np.abs(self(lo, 2)), np.abs(self(hi, 2)))
        return ends + 0.5 * (hi - lo)[:, None] * curv

    def derivative_bounds(
        self, lo: np.ndarray, hi: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """(min |q_i′|, max |q_i″|, max |q_i‴|) over each interval [lo_j, hi_j], each shape
        (m, n), for the velocity cap's second-order term
        (:func:`timescale.plan.optimum.velocity_cap`); None where the path gives none (then
        the cap takes :meth:`speed_bound` alone)."""
        return None

    def interval_bounds(
        self, lo: np.ndarray, hi: np.ndarray
    ) -> tuple[np.ndarray, tuple[np.ndarray, np.ndarray, np.ndarray] | None]:
        """(:meth:`speed_bound`, :meth:`derivative_bounds`) over the same intervals, the two
        that :func:`~timescale.plan.optimum.velocity_cap` needs, the same numbers; a family
        computes them in one pass where they share their work (the blend and the spline: the
        end values, the segments met, the arcs' angles)."""
        return self.speed_bound(lo, hi), self.derivative_bounds(lo, hi)

    def closest(self, q: Any, nodes: int = 2000) -> tuple[np.ndarray, np.ndarray]:
        """(s*, d): for each configuration q_j (shape (m, n), or (n,)) the path point s* of the
        geometric path closest to it and the joint-space distance d_j = |q_j − q_d(s*)| [rad]
        (the ``max_path_deviation`` of a run is max_j d_j over the arm's states).

        The nearest of ``nodes`` points spread evenly over [s0, sf] (plus the path's
        :attr:`breaks` and rest points) starts Newton's iteration on
        g(s) = (q_d(s) − q)·q_d′(s) = 0 (g′ = |q_d′|² + (q_d − q)·q_d″), kept inside the two
        node intervals around it; the ends are candidates too, and the least distance wins."""
        Q = np.atleast_2d(np.asarray(q, dtype=float))
        grid = np.unique(
            np.concatenate([np.linspace(self.s0, self.sf, max(2, nodes)), self.breaks, self.rests])
        )
        P = self(grid)
        d2 = np.einsum("jn,jn->j", Q, Q)[:, None] - 2.0 * Q @ P.T + np.einsum("kn,kn->k", P, P)
        k = np.argmin(d2, axis=1)
        lo = grid[np.maximum(k - 1, 0)]
        hi = grid[np.minimum(k + 1, grid.size - 1)]
        s = grid[k].copy()
        for _ in range(30):
            r = self(s) - Q
            d1 = self(s, 1)
            g = np.einsum("jn,jn->j", r, d1)
            dg = np.einsum("jn,jn->j", d1, d1) + np.einsum("jn,jn->j", r, self(s, 2))
            step = np.where(dg > 0.0, g / np.where(dg > 0.0, dg, 1.0), 0.0)
            s_new = np.clip(s - step, lo, hi)
            if np.all(np.abs(s_new - s) <= 1e-15 * (1.0 + np.abs(s))):
                s = s_new
                break
            s = s_new
        cands = np.stack([s, grid[k], lo, hi], axis=1)
        dist = np.linalg.norm(self(cands) - Q[:, None, :], axis=2)
        best = np.argmin(dist, axis=1)
        rows = np.arange(Q.shape[0])
        s_best, d_best = cands[rows, best], dist[rows, best]
        if np.ndim(q) == 1:
            return s_best[:1], d_best[:1]
        return s_best, d_best


@dataclass(frozen=True, eq=False)
class LinePath(JointPath):
    """q_d(s) = a s + b, s ∈ [s0, sf], eq. (5), with 0 < s0 ≤ sf.

    Build it with :meth:`between`; the default normalisation (``NOTES.md``) keeps the paper's
    example exact: s0 = 1, sf = s0 + max_i |Δq_i|, a = Δq / max_i |Δq_i|, b = q_start − a s0,
    so the fastest-moving joint has |a_i| = 1 and s is measured in that joint's units [rad].
    """

    kind: ClassVar[str] = "line"

    a: np.ndarray  #: shape (n,)
    b: np.ndarray  #: shape (n,)
    s0: float
    sf: float
    #: the end points as given to :meth:`between` [rad or m], shape (n,): a s0 + b and a sf + b
    #: in exact arithmetic, but in floating point a s_f + b may differ from the goal in the
    #: last bit (0.3 comes back as 0.29999999999999993); None: computed from a, b
    q_start: np.ndarray | None = field(default=None, repr=False)
    q_goal: np.ndarray | None = field(default=None, repr=False)

    @classmethod
    def between(cls, q_start: np.ndarray, q_goal: np.ndarray, s0: float = 1.0) -> LinePath:
        """The straight path from ``q_start`` to ``q_goal`` (shape (n,) each) [rad or m].

        Raises:
            SettingsError: if ``s0`` ≤ 0 (the c̈ bounds of eqs. (31)–(32) divide by s).
            ConfigurationError: if the shapes differ or a value is not finite.
        """
        if not np.isfinite(s0) or s0 <= 0:
            raise SettingsError("s0", s0, "the path must start at s0 > 0 (eq. 5)")
        qs = np.asarray(q_start, dtype=float).reshape(-1)
        qg = np.asarray(q_goal, dtype=float).reshape(-1)
        if qs.shape != qg.shape:
            raise ConfigurationError("goal", list(qg), f"expected {qs.size} values")
        for what, q in (("start", qs), ("goal", qg)):
            if not np.all(np.isfinite(q)):
                raise ConfigurationError(what, list(q), "values must be finite")
        dq = qg - qs
        span = float(np.max(np.abs(dq))) if dq.size else 0.0
        a = dq / span if span > 0 else np.zeros_like(dq)
        b = qs - a * s0
        return cls(a=a, b=b, s0=float(s0), sf=float(s0) + span, q_start=qs.copy(), q_goal=qg.copy())

    @property
    def n(self) -> int:
        """Number of joints."""
        return int(self.a.size)

    @property
    def path_interval(self) -> np.ndarray:
        """[s0, sf], as toppra names it."""
        return np.array([self.s0, self.sf])

    @property
    def length(self) -> float:
        """sf − s0 = max_i |Δq_i| [rad or m]."""
        return self.sf - self.s0

    @property
    def start(self) -> np.ndarray:
        """q_d(s0), shape (n,): the start exactly as given to :meth:`between`."""
        return self.a * self.s0 + self.b if self.q_start is None else self.q_start.copy()

    @property
    def goal(self) -> np.ndarray:
        """q_d(sf), shape (n,): the goal exactly as given to :meth:`between`."""
        return self.a * self.sf + self.b if self.q_goal is None else self.q_goal.copy()

    def __call__(self, s: float | np.ndarray, order: int = 0) -> np.ndarray:
        """q_d(s) (order 0), a (order 1) or 0 (order 2); shape (n,) or (len(s), n). (NumPy here:
        the line's arithmetic s a + b of every plan and of ``timescale paper``, which the
        kernel's line, :func:`~timescale.plan.path_kernel.path_point`, repeats bit for bit.)"""
        s_arr = np.asarray(s, dtype=float)
        if order == 0:
            return np.multiply.outer(s_arr, self.a) + self.b
        if order == 1:
            return np.broadcast_to(self.a, s_arr.shape + self.a.shape).copy()
        if order == 2:
            return np.zeros(s_arr.shape + self.a.shape)
        raise ValueError(f"order must be 0, 1 or 2, not {order}")

    def speed_bound(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """|a|, shape (m, n): q_d′ = a is constant, so its value at the nodes is its bound
        between them (a plan's velocity cap on the line is unchanged, bit for bit)."""
        m = np.asarray(lo, dtype=float).reshape(-1).size
        return np.broadcast_to(np.abs(self.a), (m, self.a.size)).copy()

    def derivative_bounds(
        self, lo: np.ndarray, hi: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(|a|, 0, 0): q′ is constant, q″ = q‴ = 0."""
        d = self.speed_bound(lo, hi)
        return d, np.zeros_like(d), np.zeros_like(d)

    def packed(self) -> np.ndarray:
        """``P`` of :mod:`timescale.plan.path_kernel`: one LINE segment [s0, sf] holding a, b."""
        return self._packed

    @cached_property
    def _packed(self) -> np.ndarray:
        from timescale.plan import path_kernel as pk

        return pk.pack(pk.LINE, [self.s0, self.sf], np.concatenate([self.a, self.b])[None, :])


# ---- waypoints -----------------------------------------------------------------------------
#: two consecutive waypoints closer than this (Euclidean, relative to 1 + |q|) are duplicates
DUPLICATE_TOLERANCE = 1e-12
#: a corner turning by more than π − this [rad] is a reversal: no blend exists, the path stops
REVERSAL_TOLERANCE = 1e-9
#: a corner turning by less than this [rad] is straight: no blend is needed, nor a stop
STRAIGHT_TOLERANCE = 1e-12
#: an arc's turn [rad] per stretch of the planners' grids (:attr:`BlendedPath.breaks`)
ARC_TURN = 0.2


def check_waypoints(
    waypoints: Any,
    lower: Any = None,
    upper: Any = None,
    joint_names: tuple[str, ...] | None = None,
) -> np.ndarray:
    """``waypoints`` as a float array of shape (m, n), m ≥ 2, start and goal included.

    Args:
        waypoints: m configurations [rad or m] of n joints each.
        lower, upper: the joint position limits [rad or m], shape (n,) (None: none).
        joint_names: for messages (default "joint1", ...).

    Raises:
        ConfigurationError: not an (m, n) array of numbers, fewer than two waypoints, a value
            that is not finite or outside the joint limits (naming the waypoint, 1 = the
            start, and the joint), two consecutive waypoints that are the same configuration
            (refused rather than dropped: a per-corner ``max_deviation`` would then refer to
            the wrong corners).
    """
    try:
        W = np.asarray(waypoints, dtype=float)
    except (TypeError, ValueError):
        raise ConfigurationError("waypoints", waypoints, "not a list of configurations") from None
    if W.ndim != 2 or W.shape[1] == 0:
        raise ConfigurationError(
            "waypoints", list(W.shape), "expected shape (m, n): m configurations of n joints"
        )
    m, n = W.shape
    names = joint_names or tuple(f"joint{i + 1}" for i in range(n))
    if len(names) != n:
        raise ConfigurationError(
            "waypoints", n, f"expected {len(names)} values per waypoint ({', '.join(names)})"
        )
    if m < 2:
        raise ConfigurationError("waypoints", m, "need at least two waypoints (start and goal)")
    lo = np.full(n, -math.inf) if lower is None else np.asarray(lower, dtype=float).reshape(-1)
    hi = np.full(n, math.inf) if upper is None else np.asarray(upper, dtype=float).reshape(-1)
    tol = 1e-9
    for k in range(m):
        for i in range(n):
            v = W[k, i]
            if not math.isfinite(v):
                raise ConfigurationError(f"waypoint {k + 1}", v, "value is not finite", names[i])
            if v < lo[i] - tol or v > hi[i] + tol:
                raise ConfigurationError(
                    f"waypoint {k + 1}",
                    v,
                    f"outside the joint limits [{lo[i]:g}, {hi[i]:g}]",
                    names[i],
                )
    for k in range(m - 1):
        gap = float(np.linalg.norm(W[k + 1] - W[k]))
        if gap <= DUPLICATE_TOLERANCE * (1.0 + float(np.linalg.norm(W[k]))):
            raise ConfigurationError(
                f"waypoints {k + 1} and {k + 2}",
                W[k].tolist(),
                "are the same configuration (a zero-length segment): remove one",
            )
    return W.copy()


def _arc_d1(x: np.ndarray, y: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """An arc's q′ = −x sin θ + y cos θ at θ (the kernel's formula, :mod:`path_kernel`, on
    arrays: the bounds of :meth:`BlendedPath.speed_bound`)."""
    return -x * np.sin(theta) + y * np.cos(theta)


def _cubic_d1(c: np.ndarray, sigma: np.ndarray) -> np.ndarray:
    """A cubic piece's q′ = (3 c3 σ + 2 c2) σ + c1 at σ, c = (c3, c2, c1, c0) of one interval
    (the kernel's Horner form, on arrays: the bounds of :meth:`SplinePath.speed_bound`)."""
    return (3.0 * c[0] * sigma + 2.0 * c[1]) * sigma + c[2]


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


def _deviations(value: Any, corners: int) -> np.ndarray:
    """max_deviation as one value per corner [rad], each finite and ≥ 0."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise SettingsError("max_deviation", value, "expected a number") from None
    if arr.ndim > 1 or (arr.ndim == 1 and arr.size not in (1, corners)):
        raise SettingsError(
            "max_deviation",
            np.ravel(arr).tolist(),
            f"expected one value or one per corner ({corners})",
        )
    dev = np.broadcast_to(arr.reshape(-1) if arr.ndim else arr, (corners,)).astype(float)
    for k in range(corners):
        if not (math.isfinite(dev[k]) and dev[k] >= 0.0):
            raise SettingsError(
                f"max_deviation at corner {k + 1} (waypoint {k + 2})",
                float(dev[k]),
                "must be finite and ≥ 0 [rad]",
            )
    return dev.copy()


class KernelPath(JointPath):
    """A path that the compiled path kernel evaluates (the blend and the spline):
    ``path(s, order)`` and :meth:`derivatives` are :func:`~timescale.plan.path_kernel.path_point`
    on :meth:`packed`, the array the controllers' kernels read, so the planners and the
    controllers see the same numbers."""

    def __call__(self, s: float | np.ndarray, order: int = 0) -> np.ndarray:
        """q_d(s) (order 0), q_d′(s) (1), q_d″(s) (2); shape (n,) or (len(s), n), by the
        compiled kernel on :meth:`packed`."""
        from timescale.plan.path_kernel import evaluate

        return evaluate(self.packed(), s, order)

    def derivatives(self, s: float | np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q_d(s), q_d′(s), q_d″(s)) in one pass of the kernel (the same numbers as three
        calls)."""
        from timescale.plan.path_kernel import evaluate_all

        return evaluate_all(self.packed(), s)


@dataclass(frozen=True, eq=False)
class BlendedPath(KernelPath):
    """The polyline through waypoints, each corner blended by a circular arc (Kunz–Stilman).

    Build it with :meth:`through`. s is the Euclidean arc length in joint space [rad, or m
    for prismatic joints] from s0 (default 1, as the line's s0). The path is a sequence of
    straight segments and arcs (the blend of T. Kunz and M. Stilman, "Time-optimal trajectory
    generation for path following with bounded acceleration and velocity", RSS 2012, Sec.
    IV; MoveIt's ``time_optimal_trajectory_generation.cpp``, ``CircularPathSegment``): at a
    corner q_k with incoming and outgoing unit directions y_in, y_out turning by
    α = ∠(y_in, y_out), the arc is tangent to both segments at distance ℓ from the corner,

        ℓ = min(|q_k − q_{k−1}|/2, |q_{k+1} − q_k|/2, δ_k / tan(α/4)),
        r = ℓ / tan(α/2),   centre c = q_k + r/cos(α/2) · (y_out − y_in)/|y_out − y_in|,

    (Kunz–Stilman write ℓ ≤ δ sin(α/2)/(1 − cos(α/2)), the same number), so the path's closest
    point to q_k (the arc's midpoint) lies at distance r/cos(α/2) − r = ℓ tan(α/4) ≤ δ_k
    (:attr:`corner_deviation`), with equality unless half a neighbouring segment is shorter.
    The arc q(σ) = c + r (x cos(σ/r) + y sin(σ/r)), σ ∈ [0, r α], x = (q_k − ℓ y_in − c)/r,
    y = y_in, leaves and enters the segments with their directions: q′ is continuous (C¹)
    and |q′| = 1, q″ = −(q − c)/r² on the arc (curvature 1/r) and 0 on the lines, so q″ jumps
    at the arc's ends (:attr:`breaks`). The arcs stay in the box of the waypoints (each lies
    in the triangle of its corner and tangent points), so the path is inside the joint limits
    wherever the waypoints are.

    **Rest points.** ``max_deviation = 0`` at a corner means stop there: the two segments meet
    at the waypoint with no arc, the path is only C⁰ there, and the corner is a rest point
    (:attr:`rests`, ṡ = 0; :meth:`pieces` are the stretches between them, each planned from rest
    to rest). A corner that turns back on itself (α = π, a 180° reversal) has no blend: with
    ``max_deviation > 0`` the path stops there too, and says so in :attr:`notes`. A straight
    corner (α = 0) needs neither a blend nor a stop.
    """

    kind: ClassVar[str] = "blend"

    waypoints: np.ndarray  #: the waypoints given [rad or m], shape (m, n)
    max_deviation: np.ndarray  #: δ_k asked for at each corner [rad], shape (m − 2,)
    s0: float
    sf: float
    #: segment k covers [bounds[k], bounds[k + 1]], shape (K + 1,)
    bounds: np.ndarray = field(repr=False)
    #: a line's start point, or an arc's centre c, shape (K, n)
    origin: np.ndarray = field(repr=False)
    ux: np.ndarray = field(repr=False)  #: an arc's x (zeros on a line), shape (K, n)
    uy: np.ndarray = field(repr=False)  #: a line's direction, an arc's y, shape (K, n)
    radius: np.ndarray = field(repr=False)  #: an arc's r [rad]; inf on a line, shape (K,)
    corner_s: np.ndarray = field(repr=False)  #: s of the path's closest point to each waypoint
    corner_deviation: np.ndarray = field(repr=False)  #: ℓ tan(α/4) per corner [rad], (m − 2,)
    rest_points: tuple[float, ...] = ()  #: :attr:`rests`
    notes: tuple[str, ...] = ()  #: what the construction decided for the user (reversals)
    #: the segments this (piece of the) path evaluates: [first, last)
    first: int = 0
    last: int = -1

    @classmethod
    def through(
        cls,
        waypoints: Any,
        max_deviation: Any,
        *,
        s0: float = 1.0,
        lower: Any = None,
        upper: Any = None,
        joint_names: tuple[str, ...] | None = None,
    ) -> BlendedPath:
        """The blended polyline through ``waypoints`` (shape (m, n), start and goal included).

        Args:
            max_deviation: δ [rad], a scalar or one value per corner (m − 2), finite, ≥ 0;
                0 stops at that waypoint.
            s0: the path parameter at the start (> 0).
            lower, upper, joint_names: the joint position limits and names, to check the
                waypoints against (:func:`check_waypoints`).

        Raises:
            ConfigurationError: bad waypoints (:func:`check_waypoints`).
            SettingsError: a negative, non-finite or wrongly sized ``max_deviation``, s0 ≤ 0.
        """
        if not (math.isfinite(s0) and s0 > 0):
            raise SettingsError("s0", s0, "the path must start at s0 > 0 (eq. 5)")
        W = check_waypoints(waypoints, lower, upper, joint_names)
        m, n = W.shape
        dev = _deviations(max_deviation, m - 2)
        seg = np.diff(W, axis=0)
        L = np.linalg.norm(seg, axis=1)
        Y = seg / L[:, None]
        origin: list[np.ndarray] = []
        ux: list[np.ndarray] = []
        uy: list[np.ndarray] = []
        radius: list[float] = []
        lengths: list[float] = []
        rests: list[float] = []
        notes: list[str] = []
        corner_s = [float(s0)]
        corner_dev = np.zeros(m - 2)
        zero = np.zeros(n)
        s = float(s0)
        bounds = [s]  # accumulated as s is, so that rest points are bounds exactly
        point = W[0]  # where the next line starts
        done = 0.0  # how much of the current segment the previous blend took (its ℓ)

        def line(to_go: float, k: int) -> None:
            nonlocal s
            if to_go > 1e-15 * (1.0 + L[k]):
                origin.append(point.copy())
                ux.append(zero)
                uy.append(Y[k])
                radius.append(math.inf)
                lengths.append(to_go)
                s += to_go
                bounds.append(s)

        for k in range(1, m - 1):
            y_in, y_out = Y[k - 1], Y[k]
            alpha = 2.0 * math.atan2(
                float(np.linalg.norm(y_out - y_in)), float(np.linalg.norm(y_out + y_in))
            )
            reversal = alpha >= math.pi - REVERSAL_TOLERANCE
            if alpha <= STRAIGHT_TOLERANCE or dev[k - 1] == 0.0 or reversal:
                line(L[k - 1] - done, k - 1)  # to the waypoint itself
                corner_s.append(s)
                point, done = W[k], 0.0
                if alpha > STRAIGHT_TOLERANCE:
                    rests.append(s)
                    if reversal and dev[k - 1] > 0.0:
                        notes.append(
                            f"waypoint {k + 1}: the path turns back on itself (180°), no blend "
                            "exists: it stops there"
                        )
                continue
            ell = min(0.5 * L[k - 1], 0.5 * L[k], dev[k - 1] / math.tan(0.25 * alpha))
            r = ell / math.tan(0.5 * alpha)
            line(L[k - 1] - done - ell, k - 1)
            c = W[k] + _unit(y_out - y_in) * (r / math.cos(0.5 * alpha))
            origin.append(c)
            ux.append(_unit(W[k] - ell * y_in - c))
            uy.append(y_in.copy())
            radius.append(r)
            lengths.append(r * alpha)
            corner_s.append(s + 0.5 * r * alpha)
            corner_dev[k - 1] = ell * math.tan(0.25 * alpha)
            s += r * alpha
            bounds.append(s)
            point, done = W[k] + ell * y_out, ell
        line(L[m - 2] - done, m - 2)
        corner_s.append(s)
        sf = bounds[-1]
        return cls(
            waypoints=W,
            max_deviation=dev,
            s0=float(s0),
            sf=sf,
            bounds=np.array(bounds),
            origin=np.array(origin),
            ux=np.array(ux),
            uy=np.array(uy),
            radius=np.array(radius),
            corner_s=np.array(corner_s),
            corner_deviation=corner_dev,
            rest_points=tuple(rests),
            notes=tuple(notes),
            first=0,
            last=len(lengths),
        )

    @property
    def start(self) -> np.ndarray:
        """q_d(s0): the first waypoint as given (of this piece: where it starts)."""
        if self.first == 0:
            return self.waypoints[0].copy()
        return np.asarray(self(self.s0), dtype=float)

    @property
    def goal(self) -> np.ndarray:
        """q_d(sf): the last waypoint as given (of this piece: where it ends)."""
        if self.last == self.radius.size:
            return self.waypoints[-1].copy()
        return np.asarray(self(self.sf), dtype=float)

    @property
    def n(self) -> int:
        """Number of joints."""
        return int(self.waypoints.shape[1])

    @property
    def rests(self) -> tuple[float, ...]:
        """The corners where the path stops (``max_deviation = 0`` or a reversal) [s-units]."""
        return self.rest_points

    @property
    def breaks(self) -> np.ndarray:
        """The segment ends inside [s0, sf] (q″ jumps where a line meets an arc), the points
        of the arcs where a joint's q_i′ = −x_i sin θ + y_i cos θ crosses 0 (θ = atan(y_i/x_i)
        mod π, inside (0, α)), and points every :data:`ARC_TURN` of an arc's turn (on a tight
        arc the torque rows' B = M q″ + C q′ turn with q′: the grid resolves the turn, not
        only the arc's length)."""
        out = [self.bounds[self.first + 1 : self.last]]
        for k in range(self.first, self.last):
            r = self.radius[k]
            if not math.isfinite(r):
                continue
            span = (self.bounds[k + 1] - self.bounds[k]) / r  # α
            theta = np.mod(np.arctan2(self.uy[k], self.ux[k]), math.pi)
            inside = (theta > 1e-9 * span) & (theta < span * (1 - 1e-9))
            out.append(self.bounds[k] + r * theta[inside])
            pieces = math.ceil(span / ARC_TURN)  # a grid stretch per ARC_TURN of the turn
            out.append(self.bounds[k] + r * span * np.arange(1, pieces) / pieces)
        return np.unique(np.concatenate(out))

    @property
    def jumps(self) -> np.ndarray:
        """The segment ends inside the (piece of the) path: q″ jumps where a line meets an arc
        (0 ↔ −(q − c)/r²), q′ at a rest point."""
        return self.bounds[self.first + 1 : self.last].copy()

    def speed_bound(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """max |q_i′(s)| over each [lo_j, hi_j], shape (m, n), exact by the arcs' geometry.

        On a straight segment q′ = y is constant. On an arc, with θ = (s − s_k)/r,
        q_i′(θ) = −x_i sin θ + y_i cos θ = ρ_i cos(θ − θ_i*) with ρ_i = √(x_i² + y_i²) and
        θ_i* = atan2(−x_i, y_i): |q_i′| peaks at ρ_i where θ − θ_i* is a multiple of π, and is
        monotone between two such points. So over [θ_a, θ_b] the largest |q_i′| is ρ_i if
        some θ_i* + mπ lies in it, else the larger of |q_i′(θ_a)|, |q_i′(θ_b)|. The interval
        is cut at the segment bounds it crosses, and the kernel's own values at lo and hi are
        included (the bound is never below what the planners evaluate at the nodes)."""
        return self.interval_bounds(lo, hi)[0]

    def derivative_bounds(
        self, lo: np.ndarray, hi: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(min |q_i′|, max |q_i″|, max |q_i‴|) over each [lo_j, hi_j], shape (m, n) each: on a
        straight segment (|y_i|, 0, 0); on an arc q_i′ = ρ_i cos(θ − θ_i*) (:meth:`speed_bound`)
        so |q_i″| ≤ ρ_i/r and |q_i‴| ≤ ρ_i/r², and min |q_i′| is 0 where some
        θ_i* + π/2 + mπ lies in [θ_a, θ_b] (q_i′ crosses 0), else the smaller end value."""
        return self.interval_bounds(lo, hi)[1]

    def interval_bounds(
        self, lo: np.ndarray, hi: np.ndarray
    ) -> tuple[np.ndarray, tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """:meth:`speed_bound` and :meth:`derivative_bounds` in one pass over the segments (the
        one copy of both): the end values |q_i′(lo)|, |q_i′(hi)|, the segments met and, on an
        arc, |q_i′| at θ_a, θ_b, ρ_i and θ_i* serve the two."""
        lo = np.asarray(lo, dtype=float).reshape(-1)
        hi = np.asarray(hi, dtype=float).reshape(-1)
        at_lo, at_hi = np.abs(self(lo, 1)), np.abs(self(hi, 1))
        top = np.maximum(at_lo, at_hi)
        low = np.minimum(at_lo, at_hi)
        d2 = np.zeros_like(low)
        d3 = np.zeros_like(low)
        for over, x, y, r, ta, tb in self._segments_over(lo, hi):
            if x is None:  # a straight segment
                top[over] = np.maximum(top[over], np.abs(y))
                low[over] = np.minimum(low[over], np.abs(y))
                continue
            fa, fb = np.abs(_arc_d1(x, y, ta)), np.abs(_arc_d1(x, y, tb))
            star = np.arctan2(-x, y)
            rho = np.hypot(x, y)
            first_peak = star + np.ceil((ta - star) / math.pi) * math.pi  # the first ≥ θ_a
            peak = np.where(first_peak <= tb, rho, 0.0)
            top[over] = np.maximum(top[over], np.maximum(np.maximum(fa, fb), peak))
            zero = star + 0.5 * math.pi  # where q_i′ crosses 0
            first_zero = zero + np.ceil((ta - zero) / math.pi) * math.pi
            low[over] = np.minimum(low[over], np.where(first_zero <= tb, 0.0, np.minimum(fa, fb)))
            d2[over] = np.maximum(d2[over], rho / r)
            d3[over] = np.maximum(d3[over], rho / (r * r))
        return top, (low, d2, d3)

    def _segments_over(self, lo: np.ndarray, hi: np.ndarray) -> Iterator[tuple[Any, ...]]:
        """The segments that the intervals [lo_j, hi_j] (shape (m,)) meet, for the bounds of
        :meth:`speed_bound` and :meth:`derivative_bounds`: per segment k, ``(over, x, y, r,
        θ_a, θ_b)`` with ``over`` the mask of the intervals that meet it, its unit vectors
        x, y (shape (n,); x is None on a straight segment, whose direction is y) and radius r,
        and on an arc the angles [rad] of each met interval's ends on it, shape (m_k, 1)."""
        for k in range(self.first, self.last):
            a = np.maximum(lo, self.bounds[k])
            b = np.minimum(hi, self.bounds[k + 1])
            over = a <= b
            if not np.any(over):
                continue
            r = self.radius[k]
            y = self.uy[k]
            if not math.isfinite(r):
                yield over, None, y, r, None, None
                continue
            ta = ((a[over] - self.bounds[k]) / r)[:, None]
            tb = ((b[over] - self.bounds[k]) / r)[:, None]
            yield over, self.ux[k], y, r, ta, tb

    @property
    def curvature_max(self) -> float:
        """The largest curvature |q″| = 1/r on the path [1/rad]; 0 without arcs."""
        r = self.radius[self.first : self.last]
        return float(np.max(1.0 / r)) if r.size else 0.0

    def pieces(self) -> tuple[JointPath, ...]:
        """The stretches between rest points, each a :class:`BlendedPath` on its segments."""
        if not self.rest_points:
            return (self,)
        cuts = [self.first]
        for r in self.rest_points:
            cuts.append(int(np.searchsorted(self.bounds, r)))
        cuts.append(self.last)
        return tuple(
            replace(
                self,
                s0=float(self.bounds[a]),
                sf=float(self.bounds[b]),
                rest_points=(),
                first=a,
                last=b,
            )
            for a, b in zip(cuts[:-1], cuts[1:], strict=True)
        )

    def packed(self) -> np.ndarray:
        """``P`` of :mod:`timescale.plan.path_kernel` (kind ARCS): the bounds, and per segment
        r (inf on a line), the origin C, x and y; the piece's segments first ≤ k < last. At a
        segment end the kernel gives the next segment's value (the same for orders 0 and 1:
        C¹), except at the end of this path (or piece), which takes its last segment's."""
        return self._packed

    @cached_property
    def _packed(self) -> np.ndarray:
        from timescale.plan import path_kernel as pk

        blocks = np.concatenate([self.radius[:, None], self.origin, self.ux, self.uy], axis=1)
        return pk.pack(pk.ARCS, self.bounds, blocks, self.first, self.last)

    def summary(self) -> dict[str, Any]:
        """JSON-serialisable: the kind, length, and per corner the deviation asked for and
        reached [rad], its path point and whether the path stops there."""
        rests = set(self.rest_points)
        return {
            **super().summary(),
            "waypoints": self.waypoints.tolist(),
            "corners": [
                {
                    "waypoint": k + 2,
                    "max_deviation": float(self.max_deviation[k]),
                    "deviation": float(self.corner_deviation[k]),
                    "s": float(self.corner_s[k + 1]),
                    "stop": float(self.corner_s[k + 1]) in rests,
                }
                for k in range(self.max_deviation.size)
            ],
            "notes": list(self.notes),
        }


@dataclass(frozen=True, eq=False)
class SplinePath(KernelPath):
    """The cubic spline through the waypoints, on a chord-length parameter (as toppra's
    ``SplineInterpolator`` and its users build it).

    Build it with :meth:`through`: knots s_k = s0 + Σ_{j<k} |q_{j+1} − q_j| (the Euclidean
    chord lengths in joint space [rad]), q_d(s_k) = q_k exactly, C² between (scipy's
    ``CubicSpline``, "not-a-knot" ends by default, or "natural"). A spline can overshoot
    between waypoints: :meth:`through` refuses one that leaves the joint limits, naming the
    joint and by how much (its extrema on each interval are the roots of the quadratic q_d′).
    """

    kind: ClassVar[str] = "spline"

    waypoints: np.ndarray  #: the waypoints [rad or m], shape (m, n)
    knots: np.ndarray  #: s at each waypoint, shape (m,); knots[0] = s0, knots[-1] = sf
    s0: float
    sf: float
    spline: Any = field(repr=False)  #: the ``scipy.interpolate.CubicSpline``
    bc_type: str = "not-a-knot"

    @classmethod
    def through(
        cls,
        waypoints: Any,
        *,
        s0: float = 1.0,
        lower: Any = None,
        upper: Any = None,
        joint_names: tuple[str, ...] | None = None,
        bc_type: str = "not-a-knot",
    ) -> SplinePath:
        """The cubic spline through ``waypoints`` (shape (m, n), start and goal included).

        Args:
            s0: the path parameter at the start (> 0).
            lower, upper: the joint position limits [rad or m], shape (n,): the waypoints and
                the whole spline must lie within them (None: unchecked).
            joint_names: for messages.
            bc_type: "not-a-knot" (toppra's default) or "natural" (q_d″ = 0 at both ends).

        Raises:
            ConfigurationError: bad waypoints (:func:`check_waypoints`), or the spline leaves
                the joint limits between two waypoints (the joint, the waypoints, the amount).
            SettingsError: s0 ≤ 0, an unknown ``bc_type``.
        """
        from scipy.interpolate import CubicSpline

        if not (math.isfinite(s0) and s0 > 0):
            raise SettingsError("s0", s0, "the path must start at s0 > 0 (eq. 5)")
        if bc_type not in ("not-a-knot", "natural"):
            raise SettingsError("bc_type", bc_type, "expected 'not-a-knot' or 'natural'")
        W = check_waypoints(waypoints, lower, upper, joint_names)
        m, n = W.shape
        names = joint_names or tuple(f"joint{i + 1}" for i in range(n))
        knots = float(s0) + np.concatenate(
            [[0.0], np.cumsum(np.linalg.norm(np.diff(W, axis=0), axis=1))]
        )
        spline = CubicSpline(knots, W, axis=0, bc_type=bc_type)
        path = cls(W, knots, float(s0), float(knots[-1]), spline, bc_type)
        if lower is not None or upper is not None:
            lo = np.full(n, -math.inf) if lower is None else np.asarray(lower, dtype=float)
            hi = np.full(n, math.inf) if upper is None else np.asarray(upper, dtype=float)
            path._check_inside(lo.reshape(-1), hi.reshape(-1), names)
        return path

    def extrema(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(q_min, s_min, q_max, s_max), each shape (m − 1, n): the least and largest value of
        each joint on each interval between waypoints, and where [s-units] (the ends, or a
        root of q_d′ inside)."""
        c = self.spline.c  # (4, m − 1, n): q = c0 t³ + c1 t² + c2 t + c3, t = s − s_k
        h = np.diff(self.knots)
        m1, n = c.shape[1], c.shape[2]
        qmin = np.empty((m1, n))
        qmax = np.empty((m1, n))
        smin = np.empty((m1, n))
        smax = np.empty((m1, n))
        for k in range(m1):
            for i in range(n):
                a3, a2, a1, a0 = c[:, k, i]
                ts = [0.0, float(h[k])]
                for t in np.roots([3.0 * a3, 2.0 * a2, a1]) if (a3 or a2) else []:
                    if abs(t.imag) < 1e-12 and 0.0 < t.real < h[k]:
                        ts.append(float(t.real))
                tt = np.array(ts)
                v = ((a3 * tt + a2) * tt + a1) * tt + a0
                j_lo, j_hi = int(np.argmin(v)), int(np.argmax(v))
                qmin[k, i], smin[k, i] = v[j_lo], self.knots[k] + tt[j_lo]
                qmax[k, i], smax[k, i] = v[j_hi], self.knots[k] + tt[j_hi]
        return qmin, smin, qmax, smax

    @property
    def breaks(self) -> np.ndarray:
        """The points where a joint's q_i′ crosses 0 (the roots of the quadratic q_i′ on each
        interval), sorted."""
        c = self.spline.c
        h = np.diff(self.knots)
        out = []
        for k in range(c.shape[1]):
            for i in range(c.shape[2]):
                a3, a2, a1 = c[0, k, i], c[1, k, i], c[2, k, i]
                for t in np.roots([3.0 * a3, 2.0 * a2, a1]) if (a3 or a2) else []:
                    if abs(t.imag) < 1e-12 and 1e-9 * h[k] < t.real < h[k] * (1 - 1e-9):
                        out.append(self.knots[k] + float(t.real))
        return np.unique(np.array(out, dtype=float))

    def _knots_over(self, lo: np.ndarray, hi: np.ndarray) -> Iterator[tuple[Any, ...]]:
        """The knot intervals that the intervals [lo_j, hi_j] (shape (m,)) meet, for the bounds
        of :meth:`speed_bound` and :meth:`derivative_bounds`: per knot interval k,
        ``(over, c_k, σ_a, σ_b)`` with ``over`` the mask of the intervals that meet it, its
        cubic's coefficients c_k (shape (4, n), highest power first) and each met interval's
        ends σ = s − s_k on it, shape (m_k, 1) (the first and last pieces extend beyond the
        knots, as the spline does)."""
        c = np.asarray(self.spline.c, dtype=float)
        K = c.shape[1]
        for k in range(K):
            a = np.maximum(lo, self.knots[k]) if k > 0 else lo
            b = np.minimum(hi, self.knots[k + 1]) if k < K - 1 else hi
            over = a <= b
            if not np.any(over):
                continue
            yield (
                over,
                c[:, k],
                (a[over] - self.knots[k])[:, None],
                (b[over] - self.knots[k])[:, None],
            )

    def speed_bound(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """max |q_i′(s)| over each [lo_j, hi_j], shape (m, n), exact: on each knot interval
        q_i′ = 3 c3 σ² + 2 c2 σ + c1 (σ = s − s_k) is a quadratic, whose largest |value| over
        [σ_a, σ_b] is at an end or at its vertex σ* = −c2/(3 c3) when that lies inside."""
        return self.interval_bounds(lo, hi)[0]

    def derivative_bounds(
        self, lo: np.ndarray, hi: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(min |q_i′|, max |q_i″|, max |q_i‴|) over each [lo_j, hi_j], shape (m, n) each: on a
        knot interval q_i′ is the quadratic of :meth:`speed_bound` (its least |value|: 0 where
        it has a root inside, else at an end or the vertex), q_i″ = 6 c3 σ + 2 c2 is linear (its
        largest |value| at an end) and q_i‴ = 6 c3 constant."""
        return self.interval_bounds(lo, hi)[1]

    def interval_bounds(
        self, lo: np.ndarray, hi: np.ndarray
    ) -> tuple[np.ndarray, tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """:meth:`speed_bound` and :meth:`derivative_bounds` in one pass over the knots (the one
        copy of both): the end values q_i′(lo), q_i′(hi), the knot intervals met and q_i′ at
        σ_a, σ_b and at the vertex serve the two."""
        lo = np.asarray(lo, dtype=float).reshape(-1)
        hi = np.asarray(hi, dtype=float).reshape(-1)
        at_lo, at_hi = np.abs(self(lo, 1)), np.abs(self(hi, 1))
        top = np.maximum(at_lo, at_hi)
        low = np.minimum(at_lo, at_hi)
        d2 = np.maximum(np.abs(self(lo, 2)), np.abs(self(hi, 2)))
        d3 = np.zeros_like(low)
        for over, ck, sa, sb in self._knots_over(lo, hi):
            c3, c2 = ck[0], ck[1]
            fa, fb = _cubic_d1(ck, sa), _cubic_d1(ck, sb)
            with np.errstate(divide="ignore", invalid="ignore"):
                star = np.where(c3 != 0.0, -c2 / (3.0 * np.where(c3 != 0.0, c3, 1.0)), np.nan)
            inside = (star > sa) & (star < sb)
            fv = _cubic_d1(ck, np.where(inside, star, sa))  # q_i′ at the vertex where inside
            best = np.maximum(np.abs(fa), np.abs(fb))
            top[over] = np.maximum(top[over], np.where(inside, np.maximum(best, np.abs(fv)), best))
            least = np.minimum(np.abs(fa), np.abs(fb))
            least = np.where(inside, np.minimum(least, np.abs(fv)), least)
            root = (fa * fb <= 0.0) | (inside & (fa * fv <= 0.0))  # q_i′ crosses 0 inside
            low[over] = np.minimum(low[over], np.where(root, 0.0, least))
            ea = np.abs(6.0 * c3 * sa + 2.0 * c2)
            eb = np.abs(6.0 * c3 * sb + 2.0 * c2)
            d2[over] = np.maximum(d2[over], np.maximum(ea, eb))
            d3[over] = np.maximum(
                d3[over], np.broadcast_to(np.abs(6.0 * c3), sa.shape[:1] + c3.shape)
            )
        return top, (low, d2, d3)

    def _check_inside(self, lo: np.ndarray, hi: np.ndarray, names: tuple[str, ...]) -> None:
        """ConfigurationError at the spline's largest excursion beyond [lo, hi] (1e-9 slack)."""
        qmin, smin, qmax, smax = self.extrema()
        below = lo[None, :] - qmin
        above = qmax - hi[None, :]
        worst = np.maximum(below, above)
        k, i = np.unravel_index(int(np.argmax(worst)), worst.shape)
        if worst[k, i] > 1e-9:
            if above[k, i] >= below[k, i]:
                peak, s, side = qmax[k, i], smax[k, i], f"above its upper limit {hi[i]:g}"
            else:
                peak, s, side = qmin[k, i], smin[k, i], f"below its lower limit {lo[i]:g}"
            raise ConfigurationError(
                f"spline between waypoints {k + 1} and {k + 2}",
                round(float(peak), 6),
                f"goes {worst[k, i]:.4g} {side} at s = {s:.6g} (use the blended path, or add "
                "a waypoint there)",
                names[i],
            )

    @property
    def start(self) -> np.ndarray:
        """The first waypoint as given."""
        return self.waypoints[0].copy()

    @property
    def goal(self) -> np.ndarray:
        """The last waypoint as given."""
        return self.waypoints[-1].copy()

    @property
    def n(self) -> int:
        """Number of joints."""
        return int(self.waypoints.shape[1])

    def packed(self) -> np.ndarray:
        """``P`` of :mod:`timescale.plan.path_kernel` (kind CUBIC): the knots, and per interval
        the coefficients of scipy's ``CubicSpline.c`` (highest power first), evaluated by
        Horner's rule in σ = s − s_k (the same polynomial as ``spline(s, nu=order)``, within
        rounding: tests/test_path_kernel.py holds them to 1e-12)."""
        return self._packed

    @cached_property
    def _packed(self) -> np.ndarray:
        from timescale.plan import path_kernel as pk

        c = np.asarray(self.spline.c, dtype=float)  # (4, m − 1, n)
        blocks = np.concatenate([c[0], c[1], c[2], c[3]], axis=1)
        return pk.pack(pk.CUBIC, self.knots, blocks)

    def summary(self) -> dict[str, Any]:
        """JSON-serialisable: the kind, length, waypoints and their knots."""
        return {
            **super().summary(),
            "waypoints": self.waypoints.tolist(),
            "knots": self.knots.tolist(),
            "bc_type": self.bc_type,
        }
