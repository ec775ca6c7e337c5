"""The nominal plan under limits that vary along the line: the phase-plane time optimum of the
nominal model.

The paper's plan (:mod:`timescale.plan.bang_bang`) is optimal for the nominal model (4) under
constant limits. An arm in gravity, with friction, does not have constant limits along a
line: the torque left for acceleration after holding gravity and Coulomb friction, and the
speed at which viscous friction takes the rest (the friction speed), change with q(s). One
constant cap for the whole line (the least along it) makes ordinary goals crawl: on the
paper's arm, from 0 to (2π/5, −π/4), the friction speed at the line's weakest point is
0.039 rad/s on joint 1, and the plan took 32 s where the exact optimum takes 0.57 s.

The nominal plan here is the time optimum of the nominal model on the line, with the
friction the arm has (and the defaults' arrival stage feeds forward),

    τ_i = m̂_i a_i s̈ + b_i a_i ṡ + G_i(s),   G_i(s) = ĝ_i(q(s)) + f_Ci sgn(a_i),
    τ_i ∈ [τ_i^min, τ_i^max],   |a_i ṡ| ≤ v_max,i,   |a_i s̈| ≤ α_i,

(ĝ the controller model's gravity, 0 for the ``diagonal`` model; f_C, b the Coulomb and viscous
friction of the arm moving forward along the line). In the canonical form (C) of
:mod:`timescale.plan.phase_plane` a torque row is

    A_i = m̂_i a_i,  B_i = 0,  D_i = b_i a_i,  G_i(s),  lo_i = τ_i^min,  hi_i = τ_i^max,

so that, for A_i > 0 (lo and hi swap for A_i < 0),

    s̈ ∈ [(τ_i^min − G_i(s))/A_i − (b_i/m̂_i) ṡ,  (τ_i^max − G_i(s))/A_i − (b_i/m̂_i) ṡ];

the acceleration row is |s̈| ≤ min_i α_i/|a_i| and the velocity cap ṡ ≤ min_i v_max,i/|a_i|
(moving joints). The same backward/forward passes as the exact-model optimum solve it.

**The friction speed at each point.** The upper bound reaches s̈ = 0 where b_i |a_i| ṡ equals
the torque left after gravity and Coulomb friction, τ_i^max − G_i(s) for a joint moving up:
at the friction speed v_f,i(s) of that point (:func:`timescale.experiment.friction_speed_along`).
So the plan never speeds up past the friction speed of the point it is at, nor holds a speed
above it; it may still pass a point faster than that point's friction speed while it brakes
(s̈ < 0), as the arm can: friction and gravity help braking. A hard velocity cap at v_f(s)
forbade that, and on the goal above still gave 1.84 × the optimum (the plan had to slow to
the friction speed of the weak end before reaching it); with the viscous row the plan takes
1.0001 × the exact optimum there. Along the plan the nominal torque
m̂ a s̈ + b a ṡ + G(s) stays within [τ^min, τ^max] at every node (to the chord error of a
segment, O(1/N)).

Where the limits are constant along the line (G the same at every point, b = 0) the closed
form of eqs. (12)–(20) for the torque left τ − G is exact, and is the plan (:func:`plan_line`
returns a :class:`~timescale.plan.bang_bang.BangBangPlan` then); with G = 0 it is the paper's
plan under the task's limits, bit for bit.

**The URDF's rows and a torque margin** (``inertia``, ``torque_margin``; the defaults use
both, :func:`timescale.experiment.nominal_plan`). With ``inertia`` the rows are A_i = (M(q) a)_i
and B_i = (C(q, a) a)_i in place of m̂_i a_i and 0, the exact model's: the plan is then
:func:`~timescale.plan.optimum.time_optimal_line`'s for that model, and no closed form
applies. ``torque_margin`` m keeps (1 − m) of the torque left after G,
G + (1 − m)(τ^lim − G) (:func:`~timescale.plan.phase_plane.canonical_rows`; in the closed form
the room τ^lim − G scaled by 1 − m).

**The controllers' velocity bound.** The controllers bound the reference's path velocity by
one constant σ̇_max = min_i v_max,i/|a_i| from their :class:`~timescale.plan.limits.Limits`
(:attr:`LinePlan.limits`: the task's velocity limits). The plan respects the same cap, and its
friction speed that varies along s through the torque rows: ṡ(t) ≤ σ̇_max at every time. The
friction speed is not a limit the reference must obey (the arm cannot exceed it for lack of
torque, whatever the reference); the URDF's limits are, and the controllers enforce them with
σ̇_max, so the reference of a scheme that follows this plan stays within (1 + 1e-9) v_max.
"""

from __future__ import annotations

import bisect
import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from timescale.exceptions import InfeasibleError, SettingsError
from timescale.plan.bang_bang import BangBangPlan, plan_bang_bang
from timescale.plan.limits import Limits
from timescale.plan.optimum import DEFAULT_GRID, Optimum, profile_to_optimum
from timescale.plan.path import JointPath, LinePath

__all__ = ["LinePlan", "NominalPlan", "plan_line", "plan_path"]

#: s [s-units] (m,) -> an array of shape (m, n) [N m or rad/s]
AlongLine = Callable[[np.ndarray], np.ndarray]
#: (q_d, q_d′, q_d″) at m points, shape (m, n) each -> (A, B), the s̈ and ṡ² coefficients of
#: the torque rows [N m], shape (m, n) each (:func:`plan_path`'s ``inertia``)
InertialRows = Callable[[np.ndarray, np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]


@dataclass(frozen=True, eq=False)
class LinePlan(Optimum):
    """The nominal plan of :func:`plan_line` where the limits vary along the line: a
    phase-plane profile (an :class:`~timescale.plan.optimum.Optimum`, so a
    :class:`~timescale.plan.base.Plan`) with what the controllers and the summary need.

    Phases, for the summary: *accelerate* up to the end of the first run of segments with
    s̈ > 0 (t_s), *brake* from the start of the last run with s̈ < 0 (t_b), and in between
    whatever the varying limits ask (following the velocity cap, or the torque where gravity
    changes along the line).
    """

    m_hat: np.ndarray  #: nominal inertias m̂ [kg m^2], shape (n,)
    #: the limits the controllers work under: the task's torque and velocity limits and the
    #: acceleration limits the plan obeyed (constant along the line)
    limits: Limits
    #: G(s) = ĝ(q(s)) + f_C sgn(a) at the nodes [N m], shape (N+1, n)
    torque_offset: np.ndarray
    #: the viscous friction b [N m s/rad] of the torque rows, shape (n,)
    viscous: np.ndarray
    #: along a path planned with :func:`plan_path`'s ``inertia``: its rows (A, B) [N m] at the
    #: nodes, shape (N+1, n) each (None: m̂ q′ and m̂ q″, the nominal model's)
    inertial: tuple[np.ndarray, np.ndarray] | None = None
    #: on a line planned with :func:`plan_line`'s ``stack``: the URDF's rows were obeyed beside
    #: the nominal ones (the summary's ``rows`` "both")
    stacked: bool = False

    @property
    def t_final(self) -> float:
        """t_f [s], the same as :attr:`duration`."""
        return self.duration

    @property
    def rows(self) -> str:
        """Whose torque rows the plan obeyed: "nominal" (m̂'s), "urdf" (:attr:`inertial`) or
        "both" (:attr:`stacked`)."""
        return "both" if self.stacked else "nominal" if self.inertial is None else "urdf"

    @property
    def sd_switch(self) -> float:
        """The peak path velocity max ṡ [1/s] (as :attr:`BangBangPlan.sd_switch`)."""
        return float(np.max(self.sd)) if self.sd.size else 0.0

    @property
    def _phase_nodes(self) -> tuple[int, int]:
        """(k_s, k_b): the nodes that end the acceleration and start the braking phase."""
        u = self.sdd_segment
        if u.size == 0:
            return 0, 0
        not_up = np.flatnonzero(u <= 0.0)
        k_s = int(not_up[0]) if not_up.size else u.size
        not_down = np.flatnonzero(u >= 0.0)
        k_b = int(not_down[-1]) + 1 if not_down.size else 0
        return k_s, max(k_s, k_b)

    @property
    def t_switch(self) -> float:
        """t_s [s]: the end of the acceleration phase."""
        return float(self.t[self._phase_nodes[0]])

    @property
    def t_brake(self) -> float:
        """t_b [s]: the start of the braking phase."""
        return float(self.t[self._phase_nodes[1]])

    @property
    def s_switch(self) -> float:
        """s(t_s), where the acceleration phase ends."""
        return float(self.s[self._phase_nodes[0]])

    @property
    def s_brake(self) -> float:
        """s(t_b), where the braking phase starts."""
        return float(self.s[self._phase_nodes[1]])

    @property
    def sdd_max(self) -> float:
        """The largest s̈ of the plan [1/s^2] (0 at rest)."""
        return float(np.max(self.sdd_segment)) if self.n_segments else 0.0

    @property
    def sdd_min(self) -> float:
        """The smallest s̈ of the plan [1/s^2] (0 at rest)."""
        return float(np.min(self.sdd_segment)) if self.n_segments else 0.0

    def profile_at(self, sigma: float) -> tuple[float, float]:
        """(ṡ², s̈) of the plan at path point σ [s-units]: x is linear in s on each segment
        (constant s̈), so this is exact; (0, 0) outside [s0, sf]. (Dahl–Nielsen's v_1², v_2
        of eq. (42) on this plan.)"""
        if self.n_segments == 0 or sigma < self.s0 or sigma > self.sf:
            return 0.0, 0.0
        _, s, sd, u = self._lists
        k = min(bisect.bisect_right(s, sigma) - 1, len(u) - 1)
        x = sd[k] * sd[k] + 2.0 * u[k] * (sigma - s[k])
        return max(x, 0.0), u[k]

    def joints_at_time(self, t: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q_r, q̇_r, q̈_r) of eq. (21); shape (n,) for scalar t, else (len(t), n). Along a
        path other than the line q̇_r = q′ ṡ, q̈_r = q′ s̈ + q″ ṡ²."""
        s, sd, sdd = self.at_time(np.asarray(t, dtype=float))
        if self.along is not None:
            p = self.along
            d1 = p(s, 1)
            return (
                p(s),
                d1 * np.expand_dims(sd, -1),
                d1 * np.expand_dims(sdd, -1) + p(s, 2) * np.expand_dims(sd * sd, -1),
            )
        a = self.a
        return self.path(s), np.multiply.outer(sd, a), np.multiply.outer(sdd, a)

    def nominal_torque(self) -> np.ndarray:
        """τ = m̂ a s̈ + b a ṡ + G(s) [N m] at the nodes, shape (N+1, n), with s̈ of the
        segment that starts at each node (the last node: of the last segment); along another
        path τ = m̂ (q′ s̈ + q″ ṡ²) + b q′ ṡ + G(s), or A(s) s̈ + B(s) ṡ² + b q′ ṡ + G(s) with
        the :attr:`inertial` rows the plan was made with."""
        u = np.append(self.sdd_segment, self.sdd_segment[-1:]) if self.n_segments else self.sdd
        if self.along is not None:
            d1 = self.along(self.s, 1)
            x = (self.sd * self.sd)[:, None]
            if self.inertial is None:
                acc = d1 * u[:, None] + self.along(self.s, 2) * x
                inertial = self.m_hat * acc
            else:
                A, B = self.inertial
                inertial = A * u[:, None] + B * x
            return inertial + self.viscous * d1 * self.sd[:, None] + self.torque_offset
        viscous = np.multiply.outer(self.sd, self.viscous * self.a)
        if self.inertial is None:
            return np.multiply.outer(u, self.m_hat * self.a) + viscous + self.torque_offset
        A, B = self.inertial
        return A * u[:, None] + B * (self.sd * self.sd)[:, None] + viscous + self.torque_offset

    def capped_by(self) -> list[str]:
        """The joints whose velocity limit the plan rides somewhere (ṡ |a_i| within 1e-6 of
        v_max,i at a node; ṡ |q_i′(s)| along another path), in joint order."""
        vmax = self.limits.velocity_max
        if self.along is not None:
            d1 = np.abs(self.along(self.s, 1))
            speed = d1 * self.sd[:, None]
            at_cap = (speed >= (1.0 - 1e-6) * vmax) & np.isfinite(vmax) & (d1 > 0.0)
            return [self.limits.joint_names[i] for i in np.flatnonzero(np.any(at_cap, axis=0))]
        speed = np.multiply.outer(self.sd, np.abs(self.a))
        at_cap = (speed >= (1.0 - 1e-6) * vmax) & np.isfinite(vmax) & (self.a != 0.0)
        return [self.limits.joint_names[i] for i in np.flatnonzero(np.any(at_cap, axis=0))]

    def summary(self) -> dict[str, object]:
        """The JSON "plan" block, with the keys of :meth:`BangBangPlan.summary` (their phase
        meaning in the class docstring; ``sd_max`` the controllers' constant cap σ̇_max, None:
        none) plus ``grid``: the number of segments."""
        along = self.along
        if along is None:
            cap = self.limits.path_velocity_max(self.a)
        else:
            cap = float(np.min(self.limits.path_velocity_max_along(along(self.s, 1))))
        by = self.capped_by()
        return {
            "s0": self.s0,
            "sf": self.sf,
            "a": self.a.tolist() if along is None else None,
            "b": self.b.tolist() if along is None else None,
            "sdd_max": self.sdd_max,
            "sdd_min": self.sdd_min,
            "t_switch": self.t_switch,
            "t_final": self.duration,
            "s_switch": self.s_switch,
            "sd_switch": self.sd_switch,
            "sd_max": cap if math.isfinite(cap) else None,
            "t_coast": self.t_brake - self.t_switch,
            "t_brake": self.t_brake,
            "s_brake": self.s_brake,
            "profile": "phase-plane",
            "velocity_limited_by": ", ".join(by) if by else None,
            "grid": self.n_segments,
            **({} if along is None else {"path": along.summary()}),
            # whose torque rows the plan obeyed: along a path, and on a line planned on both
            **({} if along is None and not self.stacked else {"rows": self.rows}),
            "phases": {
                "accelerate": [0.0, self.t_switch],
                "coast": [self.t_switch, self.t_brake],
                "brake": [self.t_brake, self.duration],
            },
        }


#: the nominal plan: closed form where the limits are constant along the line, else phase plane
NominalPlan = BangBangPlan | LinePlan


def plan_line(
    path: LinePath,
    m_hat: np.ndarray,
    limits: Limits,
    *,
    torque_offset: AlongLine | None = None,
    viscous: np.ndarray | None = None,
    grid: int = DEFAULT_GRID,
    inertia: InertialRows | None = None,
    torque_margin: float = 0.0,
    stack: bool = False,
) -> NominalPlan:
    """The nominal model's time-optimal s(t) on ``path`` under limits that vary along it
    (module docstring).

    Args:
        path: the straight path, eq. (5).
        m_hat: nominal inertias m̂ [kg m^2 or kg], shape (n,), positive.
        limits: the task's torque, velocity and acceleration limits (constant along the line);
            the plan's :attr:`LinePlan.limits`, what the controllers work under.
        torque_offset: s (m,) -> G(s) [N m], shape (m, n): the torque the nominal model spends
            at rest-speed on each joint at q(s) (ĝ(q(s)) + f_C sgn(a)); None: 0.
        viscous: b [N m s/rad], shape (n,): the viscous friction the torque must also meet,
            b_i q̇_i = b_i a_i ṡ (the D term of the canonical form); None: none.
        grid: number N of grid segments for the phase-plane plan.
        inertia: the URDF's rows in place of A = m̂ a, B = 0 (:func:`plan_path`'s
            ``inertia``, called with q′ = a and q″ = 0: A = M(q) a, B = C(q, a) a).
        torque_margin: the share m ∈ [0, 1) of the torque left after G that the plan leaves
            to feedback, (1 − m)(τ^max − G) (:func:`~timescale.plan.phase_plane.canonical_rows`);
            with ``stack``, on the ``inertia`` rows only.
        stack: with ``inertia``, obey the nominal rows A = m̂ a, B = 0 (under the full torque
            left) beside the URDF's, both sets at once (:meth:`Canonical.join
            <timescale.plan.phase_plane.Canonical.join>`): a reference the decoupled
            controller's feedforward keeps inside the limits and the arm can follow
            (:func:`timescale.experiment.defaults.nominal_plan`); the plan is then a nominal
            one (no :attr:`LinePlan.inertial`: the controllers and :meth:`LinePlan.nominal_torque`
            read m̂).

    Returns:
        the closed-form :class:`~timescale.plan.bang_bang.BangBangPlan` (its ``limits`` the
        given ones) where G is the same at every node, there is no viscous friction and the
        rows are the nominal ones alone, else a :class:`LinePlan`.

    Raises:
        SettingsError: a non-positive m̂, offsets or caps of the wrong shape.
        InfeasibleError (naming the joint): a moving joint whose torque left at some point of
            the line does not straddle 0 (it cannot hold the arm there, assumption (3)).
    """
    from timescale.plan import phase_plane
    from timescale.plan.optimum import _check_grid, check_torque_margin

    n = path.n
    names = limits.joint_names
    m_hat = _check_m_hat(m_hat, n, names)
    _check_grid(grid)
    keep = 1.0 - check_torque_margin(torque_margin)
    if path.length <= 0:
        return plan_bang_bang(path, m_hat, limits)
    nodes, dsdxi = phase_plane.grid(path.s0, path.sf, grid)
    G = _along(torque_offset, nodes, n, 0.0, "torque_offset")
    b = np.zeros(n) if viscous is None else np.asarray(viscous, dtype=float).reshape(-1)
    if b.shape != (n,) or not np.all(np.isfinite(b) & (b >= 0)):
        raise SettingsError("viscous", list(b), f"expected {n} values ≥ 0")
    _check_straddle(G, path.a != 0.0, limits, nodes)  # the torque left must straddle 0
    D = b * path.a
    constant = inertia is None and np.all(G == G[0]) and np.all(D == 0.0)
    if constant:  # constant limits: the closed form is exact
        room = Limits(
            keep * (limits.torque_min - G[0]),
            keep * (limits.torque_max - G[0]),
            limits.velocity_max,
            limits.accel_max,
            names,
            limits.velocity_scale,
            limits.velocity_unlimited,
        )
        # the controllers keep the task's limits; the plan obeyed the room
        return dataclasses.replace(plan_bang_bang(path, m_hat, room), limits=limits)
    shape = G.shape
    if inertia is None:
        A, B = np.broadcast_to(m_hat * path.a, shape), np.zeros(shape)
    else:
        q = path(nodes)
        A, B = _rows(inertia, q, np.broadcast_to(path.a, shape), np.zeros(shape))

    def canonical(A: np.ndarray, B: np.ndarray, margin: float) -> phase_plane.Canonical:
        return phase_plane.canonical_rows(
            nodes,
            A,
            B,
            np.broadcast_to(D, shape),
            G,
            limits.torque_min,
            limits.torque_max,
            names,
            limits.path_velocity_max(path.a),
            limits.path_accel_max(path.a),
            torque_margin=margin,
        )

    rows = canonical(A, B, torque_margin)
    if stack and inertia is not None:
        nominal = np.broadcast_to(m_hat * path.a, shape)
        rows = canonical(nominal, np.zeros(shape), 0.0).join(rows)
    opt = profile_to_optimum(phase_plane.solve(nodes, dsdxi, rows), path.a, path.b, "nominal")
    at = _node_rows(opt.s, nodes)
    return LinePlan(
        duration=opt.duration,
        t=opt.t,
        s=opt.s,
        sd=opt.sd,
        sdd=opt.sdd,
        sdd_segment=opt.sdd_segment,
        s0=opt.s0,
        sf=opt.sf,
        a=opt.a,
        b=opt.b,
        model="nominal",
        mvc=opt.mvc,
        m_hat=m_hat.copy(),
        limits=limits,
        torque_offset=_rows_at(G, nodes, opt.s, at),
        viscous=b,
        q_start=path.start,
        q_goal=path.goal,
        inertial=None
        if inertia is None or stack
        else _line_rows(inertia, path, nodes, A, B, opt.s),
        stacked=stack and inertia is not None,
    )


def _line_rows(
    inertia: InertialRows,
    path: LinePath,
    nodes: np.ndarray,
    A: np.ndarray,
    B: np.ndarray,
    s: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """The line's URDF rows (A, B) at the plan's nodes ``s``: :func:`_at_nodes` with the
    grid's rows ``A``, ``B`` on ``nodes`` (``inertia`` at the switch nodes the passes
    inserted, where q′ = a and q″ = 0)."""

    def rows(q: np.ndarray, d1: np.ndarray, d2: np.ndarray) -> tuple[np.ndarray, ...]:
        return _rows(inertia, q, d1, d2)

    A_s, B_s = _at_nodes(s, path, rows, path, nodes, (A, B))
    return A_s, B_s


def plan_path(
    path: JointPath,
    m_hat: np.ndarray,
    limits: Limits,
    *,
    gravity: Callable[[np.ndarray], np.ndarray] | None = None,
    coulomb: np.ndarray | None = None,
    viscous: np.ndarray | None = None,
    inertia: InertialRows | None = None,
    grid: int = DEFAULT_GRID,
    start_speed: float = 0.0,
    torque_margin: float = 0.0,
) -> NominalPlan:
    """The time-optimal s(t) along any path (:func:`plan_line`, generalised) of the nominal
    model, or of the URDF's rows with ``inertia``.

    On a path q_d(s) with q′ = dq_d/ds and q″ = d²q_d/ds², q̇ = q′ ṡ and q̈ = q′ s̈ + q″ ṡ², so
    the nominal torque m̂_i q̈_i + b_i q̇_i + ĝ_i(q) + f_Ci sgn(q̇_i) is the canonical row (C) of
    :mod:`timescale.plan.phase_plane` with the curvature term m̂ q″ ṡ²:

        A_i = m̂_i q_i′(s),  B_i = m̂_i q_i″(s),  D_i = b_i q_i′(s),
        G_i = ĝ_i(q_d(s)) + f_Ci sgn(q_i′(s)),  lo_i = τ_i^min,  hi_i = τ_i^max;

    the velocity limits cap ṡ at min_i v_i/|q_i′(s)|, held between the grid nodes too
    (:func:`~timescale.plan.optimum.velocity_cap`)
    and the acceleration limits are the rows −α_i ≤ q_i′ s̈ + q_i″ ṡ² ≤ α_i. On the line (q′ = a,
    q″ = 0) these are :func:`plan_line`'s rows, and a :class:`~timescale.plan.path.LinePath` is
    planned by :func:`plan_line` itself (its closed form where the limits are constant, its
    numbers bit for bit). Other paths: the same passes on each C¹ piece between rest points
    (:func:`~timescale.plan.optimum.solve_along`), a :class:`LinePlan` whose ``along`` is the
    path.

    **The URDF's inertial rows** (``inertia``, the defaults along a path:
    :func:`timescale.experiment.nominal_plan`). The true arm (1) on the path needs

        τ = M(q) q′ s̈ + (M(q) q″ + C(q, q′) q′) ṡ² + b∘q′ ṡ + g(q) + f_C∘sgn(q′)

    (:func:`~timescale.plan.optimum.path_dynamics`). The nominal rows keep only the diagonal,
    A_i = m̂_i q_i′, B_i = m̂_i q_i″. On a line (q″ = 0, q′ = a constant) that leaves out
    Σ_{j≠i} M_ij a_j s̈ and C(q, a) a ṡ², which the paper's controllers were built to absorb.
    On a blended arc q′ turns within a short s, so q″ is large, and the missing coupling
    M_ij q_j″ ṡ² and Coriolis C(q, q′) q′ ṡ² can outweigh the diagonal term. A plan on the
    nominal rows then passes the arcs faster than the arm can. The true arm's torque along the
    plan of the talos_left_arm via pair (``timescale bench --arms --via 3``, seed 0) reaches
    1.64 × joint 0's limit. The arm saturates and leaves the path: 0.088–0.13 rad. ``inertia(q, q′, q″) -> (A, B)`` replaces both rows.
    Measured on that pair (max_path_deviation of tracking, Dahl–Nielsen and time scaling):

    - B alone from the URDF, A = m̂ q′ (curvature and Coriolis only): 1.65 × the limit,
      0.140 / 0.132 / 0.118 rad. The coupling M_ij q_j′ s̈ while braking into an arc matters as
      much as the ṡ² term.
    - A = M(q) q′ and B = M(q) q″ + C(q, q′) q′
      (:func:`~timescale.plan.optimum.inertial_rows`): the rows are the exact model's, so the
      plan is the time optimum of the URDF model (1.0000 × :func:`time_optimal_path`). The true
      torque along it stays within 1.02 × (chord error) and the deviation is 0.013 / 0.028 /
      0.013 rad. The plan rides the limits and leaves no torque to feedback.
    - The same rows under (1 − 2 %) of the torque limits, the defaults
      (:attr:`~timescale.experiment.task.Task.optimum_margin`, the room ``plan="optimum"``
      leaves to feedback too): 1.0135 × the optimum's duration, the true torque within
      1.002 ×, and 0.0056 / 0.0124 / 0.0092 rad; time scaling reaches the band at 1.130 × the
      optimum (1.059 × without the margin, 1.049 × on the nominal rows; 1.130 × under
      ``plan="optimum"`` too: presumably its c̈ interval, on m̂, judges the braking harder).

    So the defaults take the exact rows with the margin: the plan is one the arm can follow,
    derived rather than tuned, the exact optimum under 98 % of the torque (the margin since
    taken off the torque left after the statics, ``torque_margin``), at about twice the
    nominal rows' cost (one more RNEA
    pair per grid point: 29–43 ms CPU against 13–27 ms on the via subset's blends, about the
    exact optimum's). A torque margin on the arcs alone was not tried: it needs a threshold
    for what an arc is, and the coupling that mattered is in A. On a :class:`LinePath` from
    rest ``inertia`` goes to :func:`plan_line`, whose plan stays the line's (its a and b; the
    defaults use these rows there too, :func:`timescale.experiment.nominal_plan` says why);
    without it the line keeps the nominal rows, the paper's plan.

    With ``inertia`` the controllers' own nominal model (m̂, their c̈ interval) is unchanged;
    the plan they follow is one the arm can follow. m̂ stays in the plan for the gains and
    Dahl–Nielsen's α. The rows are stored (:attr:`LinePlan.inertial`), and
    :meth:`LinePlan.nominal_torque` evaluates the torque the plan was made with.

    Args:
        path: any :class:`~timescale.plan.path.JointPath`.
        m_hat: nominal inertias m̂ [kg m^2 or kg], shape (n,), positive.
        limits: the task's torque, velocity and acceleration limits.
        gravity: q (m, n) -> ĝ(q) [N m], shape (m, n): the nominal model's gravity (None: 0).
        coulomb: f_C [N m], shape (n,): the Coulomb friction the torque also meets (None: 0).
        viscous: b [N m s/rad], shape (n,) (None: 0).
        inertia: (q_d, q_d′, q_d″), each shape (m, n) -> (A, B) [N m], each shape (m, n): the
            s̈ and ṡ² coefficients of the torque rows in place of m̂ q′ and m̂ q″ (None: those;
            on a :class:`~timescale.plan.path.LinePath` from rest :func:`plan_line`'s).
        grid: number N of grid segments per piece.
        start_speed: ṡ at the start [1/s in s-units] (0: from rest; a start while moving,
            :func:`timescale.experiment.moving_start`; above the velocity cap it first brakes
            as hard as the torque allows, :func:`timescale.plan.phase_plane.solve`); it ends
            at rest. A line from rest is
            :func:`plan_line`'s; at speed it takes the general rows.
        torque_margin: the share m ∈ [0, 1) of the torque left after G that the plan leaves
            to feedback (:func:`~timescale.plan.phase_plane.canonical_rows`).

    Raises:
        SettingsError: a non-positive m̂, friction of the wrong shape, ``inertia`` rows of
            the wrong shape or not finite, a bad start speed;
            InfeasibleError: too fast at the start to come to rest on the path.
        InfeasibleError (naming the joint): a moving joint whose torque left at some point
            does not straddle 0 (it cannot hold the arm there, assumption (3)).
    """
    from timescale.plan import phase_plane
    from timescale.plan.optimum import (
        _accel_rows,
        _along_optimum,
        _check_grid,
        _start_speed,
        check_torque_margin,
        solve_along,
    )

    n = path.n
    names = limits.joint_names
    fc = np.zeros(n) if coulomb is None else np.asarray(coulomb, dtype=float).reshape(-1)
    if fc.shape != (n,) or not np.all(np.isfinite(fc) & (fc >= 0)):
        raise SettingsError("coulomb", list(fc), f"expected {n} values ≥ 0")

    def offset(q: np.ndarray, d1: np.ndarray) -> np.ndarray:
        g = np.zeros_like(q) if gravity is None else np.asarray(gravity(q), dtype=float)
        if g.shape != q.shape:
            raise SettingsError("gravity", list(g.shape), f"expected shape {q.shape}")
        return g + fc * np.sign(d1)

    start_speed = _start_speed(start_speed)
    check_torque_margin(torque_margin)
    if isinstance(path, LinePath) and start_speed == 0.0:
        line = path

        def along_line(s: np.ndarray) -> np.ndarray:
            q = line(s)
            return offset(q, np.broadcast_to(line.a, q.shape))

        return plan_line(
            path,
            m_hat,
            limits,
            torque_offset=along_line,
            viscous=viscous,
            grid=grid,
            inertia=inertia,
            torque_margin=torque_margin,
        )
    m_hat = _check_m_hat(m_hat, n, names)
    _check_grid(grid)
    b = np.zeros(n) if viscous is None else np.asarray(viscous, dtype=float).reshape(-1)
    if b.shape != (n,) or not np.all(np.isfinite(b) & (b >= 0)):
        raise SettingsError("viscous", list(b), f"expected {n} values ≥ 0")

    #: the first piece's grid and its samples (G, A, B), kept for the plan's nodes
    first: list[tuple[JointPath, np.ndarray, tuple[np.ndarray, ...]]] = []

    def at(q: np.ndarray, d1: np.ndarray, d2: np.ndarray) -> tuple[np.ndarray, ...]:
        if inertia is None:
            return (offset(q, d1),)
        return (offset(q, d1), *_rows(inertia, q, d1, d2))

    def samples_of(piece: JointPath, s: np.ndarray) -> tuple[np.ndarray, ...]:
        q, d1, d2 = piece.derivatives(s)  # one pass of the path for the three orders
        here = at(q, d1, d2)
        G = here[0]
        _check_straddle(G, d1 != 0.0, limits, s)
        if not first:
            first.append((piece, s, here))
        if inertia is None:
            return d1, d2, G, m_hat * d1, m_hat * d2
        return d1, d2, G, here[1], here[2]

    def rows_of(
        piece: JointPath, nodes: np.ndarray, samples: tuple[np.ndarray, ...], cap: np.ndarray
    ) -> Any:
        d1, d2, G, A, B = samples
        return phase_plane.canonical_rows(
            nodes,
            A,
            B,
            b * d1,
            G,
            limits.torque_min,
            limits.torque_max,
            names,
            cap,
            math.inf,
            _accel_rows(limits, d1, d2),
            torque_margin,
        )

    prof = solve_along(path, samples_of, rows_of, limits, grid, start_speed)
    opt = _along_optimum(prof, path, "nominal")
    G, *AB = _at_nodes(opt.s, path, at, *first[0])
    return LinePlan(
        **{f.name: getattr(opt, f.name) for f in dataclasses.fields(Optimum)},
        m_hat=m_hat.copy(),
        limits=limits,
        torque_offset=G,
        viscous=b,
        inertial=(AB[0], AB[1]) if AB else None,
    )


def _rows(
    inertia: InertialRows, q: np.ndarray, d1: np.ndarray, d2: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """``inertia(q, d1, d2)`` as two float arrays of q's shape, checked (finite)."""
    A, B = (np.asarray(x, dtype=float) for x in inertia(q, d1, d2))
    for what, x in (("A", A), ("B", B)):
        if x.shape != q.shape or not np.all(np.isfinite(x)):
            raise SettingsError(
                f"inertia ({what})", list(x.shape), f"expected finite, shape {q.shape}"
            )
    return A, B


def _at_nodes(
    s: np.ndarray,
    path: JointPath,
    at: Callable[[np.ndarray, np.ndarray, np.ndarray], tuple[np.ndarray, ...]],
    piece: JointPath,
    nodes: np.ndarray,
    known: tuple[np.ndarray, ...],
) -> tuple[np.ndarray, ...]:
    """``at(q_d(s), q_d′(s), q_d″(s))`` (G, and A, B with the URDF's rows) at the plan's nodes
    ``s``, each shape (M, n): a path of one piece (``piece`` is ``path``) has them at its grid
    ``nodes`` already (``known``, the same point, the same numbers), so only the switch nodes
    the passes inserted are evaluated; a path of several pieces is evaluated whole (at a rest
    point the path takes the next piece's segment, the piece its own)."""
    if piece is not path:
        return at(path(s), path(s, 1), path(s, 2))
    idx = _node_rows(s, nodes)
    fresh = idx < 0
    new = at(path(s[fresh]), path(s[fresh], 1), path(s[fresh], 2)) if np.any(fresh) else ()
    out = []
    for k, values in enumerate(known):
        x = np.empty((s.size, values.shape[1]))
        x[~fresh] = values[idx[~fresh]]
        if new:
            x[fresh] = new[k]
        out.append(x)
    return tuple(out)


def _check_m_hat(m_hat: Any, n: int, names: tuple[str, ...]) -> np.ndarray:
    """m̂ as a float array of shape (n,), each finite and > 0."""
    m_hat = np.asarray(m_hat, dtype=float).reshape(-1)
    if m_hat.shape != (n,):
        raise SettingsError("nominal_inertia", list(m_hat), f"expected {n} values")
    for i in range(n):
        if not (math.isfinite(m_hat[i]) and m_hat[i] > 0):
            raise SettingsError(f"nominal_inertia of '{names[i]}'", m_hat[i], "must be positive")
    return m_hat


def _check_straddle(G: np.ndarray, moving: np.ndarray, limits: Limits, nodes: np.ndarray) -> None:
    """InfeasibleError where a moving joint's torque left τ^min − G, τ^max − G does not
    straddle 0 (``moving`` of G's shape (J, n), or (n,) for every node)."""
    names = limits.joint_names
    moving = np.broadcast_to(moving, G.shape)
    bad = moving & ~((limits.torque_min - G < 0.0) & (limits.torque_max - G > 0.0))
    if np.any(bad):
        i = int(np.flatnonzero(np.any(bad, axis=0))[0])
        j = int(np.flatnonzero(bad[:, i])[0])
        raise InfeasibleError(
            names[i],
            float(G[j, i]),
            f"gravity and Coulomb friction take {G[j, i]:.4g} N m at s = {nodes[j]:.6g}, "
            f"beyond the torque limits [{limits.torque_min[i]:g}, {limits.torque_max[i]:g}] "
            "N m: the arm cannot hold still there (assumption (3))",
        )


def _along(
    fn: AlongLine | None, nodes: np.ndarray, n: int, default: float, what: str
) -> np.ndarray:
    """fn(nodes) as a float array of shape (J, n), or ``default`` everywhere for None."""
    if fn is None:
        return np.full((nodes.size, n), default)
    out = np.asarray(fn(nodes), dtype=float)
    if out.shape != (nodes.size, n):
        raise SettingsError(what, list(out.shape), f"expected shape ({nodes.size}, {n})")
    return out


def _node_rows(s: np.ndarray, nodes: np.ndarray) -> np.ndarray:
    """For each of the plan's nodes ``s``: its index in the grid ``nodes``, or −1 for an
    inserted switch node."""
    idx = np.searchsorted(nodes, s)
    idx = np.clip(idx, 0, nodes.size - 1)
    return np.where(nodes[idx] == s, idx, -1)


def _rows_at(values: np.ndarray, nodes: np.ndarray, s: np.ndarray, keep: np.ndarray) -> np.ndarray:
    """``values`` (J, n) on the grid at the plan's nodes ``s``: the grid's own rows where a node
    is a grid node, linear interpolation at inserted switch nodes."""
    out = np.empty((s.size, values.shape[1]))
    grid_node = keep >= 0
    out[grid_node] = values[keep[grid_node]]
    for j in np.flatnonzero(~grid_node):
        for i in range(values.shape[1]):
            out[j, i] = np.interp(s[j], nodes, values[:, i])
    return out
