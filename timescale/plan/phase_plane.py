"""The one phase-plane algorithm: constraints → canonical form → backward/forward passes.

Every time-optimal profile s(t) of this package along the straight path q(s) = a s + b of
eq. (5), or along any path q_d(s) (:mod:`timescale.plan.path`) — the exact-model optimum of
:mod:`timescale.plan.optimum` and the nominal plan under limits that vary along the path
(:mod:`timescale.plan.line_plan`) — is computed here, in toppra's shape: each constraint is
brought to the **canonical form**

    lo_k ≤ A_k(s) s̈ + B_k(s) ṡ² + D_k(s) ṡ + G_k(s) ≤ hi_k,       k = 1 … K,           (C)

plus a cap ṡ ≤ ṡ_cap(s) (the velocity limits, a function of s), and one algorithm solves it.
With x = ṡ² and y = ṡ = √x (forward motion), a row with A_k > 0 reads

    s̈ ∈ [P_lo,k − Q_k x − R_k y,  P_hi,k − Q_k x − R_k y],
    P_lo,k = (lo_k − G_k)/A_k,  P_hi,k = (hi_k − G_k)/A_k,  Q_k = B_k/A_k,  R_k = D_k/A_k,

and with A_k < 0 lo_k and hi_k swap roles (:func:`canonical_rows`). A row with A_k ≈ 0 (a
zero-inertia point) bounds x only. Where the rows are

- **torque** rows: τ_i = A_i s̈ + B_i ṡ² + D_i ṡ + G_i ∈ [τ_i^min, τ_i^max], joint by joint
  (the true arm (1): A = M(q) a, B = C(q, a) a, D = b∘a, G = g(q) + f_C∘sgn(a); the nominal
  model: A = m̂∘a, B = D = 0, G = ĝ(q(s)) + f_C∘sgn(a));
- **acceleration** rows: |a_i s̈| ≤ α_i, i.e. one row s̈ ∈ [−s̈_acc, s̈_acc],
  s̈_acc = min_i α_i/|a_i| (A = 1, B = D = G = 0);
- **velocity** limits: |a_i ṡ| ≤ v_i(s) caps the maximum-velocity curve (MVC) at
  ṡ_cap(s) = min_i v_i(s)/|a_i| (a flat stretch of the MVC, followed as a singular arc).

**Along a curved path** q̇ = q′ ṡ and q̈ = q′ s̈ + q″ ṡ² (q′ = dq_d/ds, q″ = d²q_d/ds²), so the
curvature adds a ṡ² term to every row: the true arm's torque row is A = M q′,
B = M q″ + C(q, q′) q′, D = b∘q′, G = g + f_C∘sgn(q′); the nominal model's A = m̂∘q′,
B = m̂∘q″, D = b∘q′, G = ĝ + f_C∘sgn(q′); the acceleration rows become one row per joint,
−α_i ≤ q_i′ s̈ + q_i″ ṡ² ≤ α_i (``accel`` of :func:`canonical_rows`: A = q′, B = q″; where
q_i′ = 0 the row is zero-inertia and bounds ṡ² ≤ α_i/|q_i″|); the velocity cap varies along the
path, ṡ_cap(s) = min_i v_i/|q_i′(s)| (taken so that it holds between the grid nodes too:
:func:`timescale.plan.optimum.velocity_cap`). On the line q′ = a, q″ = 0: the rows above. Where q″
jumps (a blend's arc meets a line) the grid has a node, whose rows are those of both sides
(:meth:`Canonical.join`), and the grid resolves each stretch between such breaks
(:func:`grid`).

The MVC is the first √x where the interval empties (some lower bound exceeds some upper bound,
or a zero-inertia row leaves its limits), capped by ṡ_cap. The passes, in x on a grid of N
segments graded towards both rest points (:func:`grid`), with Runge–Kutta (RK4) steps of
dx/dξ = 2 s̈ ds/dξ:

1. backward pass: the largest controllable x at each node, K_i = min(MVC_i, x reached by
   integrating the maximum deceleration backward from (s_{i+1}, K_{i+1})), K_N = 0;
2. forward pass: from rest at s0 the maximum acceleration, clipped to K; where the clip starts
   inside a segment (a switch point) a node is inserted where the two chords cross.

The passes are compiled (:func:`timescale.jit.njit`; plain Python on lists when Numba is off,
the same numbers in the same order), and so is the rows' assembly (:func:`canonical_rows`). On
N = 1000 segments of UR5 the passes take 0.28 ms and the canonical rows with the MVC 0.31–0.55
ms of CPU (0.49–0.75 ms with the rows assembled by NumPy; a machine at load 8.5, two runs each:
`python -m timescale.studies.bench.plan_cost ur5 panda --rounds 100`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from timescale.exceptions import InfeasibleError, SettingsError
from timescale.jit import _numba, njit

#: |A_k| below this fraction of the largest |A| on the path counts as a zero-inertia point: the
#: row then bounds ṡ only.
ZERO_INERTIA = 1e-9
#: the least number of grid segments between two breaks of a path's curvature (:func:`grid`)
MIN_STRETCH_SEGMENTS = 16
#: below this N, :func:`grid`'s floor per stretch is N/8 (at least 2) instead: a grid asked to
#: be coarse (a retarget's plan, N = 64) stays coarse on a path with many breaks (a blend
#: turning by π has 16 stretches: 256 segments at the floor of 16)
COARSE_SEGMENTS = 8 * MIN_STRETCH_SEGMENTS

__all__ = ["Canonical", "Profile", "canonical_rows", "grid", "solve"]


@dataclass(frozen=True, eq=False)
class Canonical:
    """Constraints (C) on the nodes of a grid, as s̈ bounds P − Q x − R √x per row.

    Arrays of shape (J, K): J nodes, K rows; ``regular`` False where A_k ≈ 0 (the row then has
    P_lo = −inf, P_hi = inf, Q = R = 0 and bounds x through :attr:`x_mvc` only).
    """

    P_lo: np.ndarray  #: lower bound at x = 0 [1/s^2 in s-units]
    P_hi: np.ndarray  #: upper bound at x = 0 [1/s^2]
    Q: np.ndarray  #: coefficient of x = ṡ² [1/s-unit]
    R: np.ndarray  #: coefficient of ṡ [1/s]
    regular: np.ndarray  #: bool, A_k not ≈ 0
    x_mvc: np.ndarray  #: the MVC ṡ_max(s)² at the nodes, shape (J,); inf: no bound
    names: tuple[str, ...]  #: one per row, for messages
    #: the rows' own MVC², without the velocity cap, shape (J,) (None: :attr:`x_mvc`): where a
    #: start above the velocity limits may brake (:func:`solve`)
    x_rows: np.ndarray | None = None

    @property
    def x_torque(self) -> np.ndarray:
        """The rows' own MVC² (:attr:`x_rows`, or :attr:`x_mvc` where none was given)."""
        return self.x_mvc if self.x_rows is None else self.x_rows

    def join(self, other: Canonical) -> Canonical:
        """Both sets of rows at once (on the same nodes): the intersection of the constraints,
        the lower of the two MVCs. (A path's rows from both sides of the nodes where its
        curvature jumps: :func:`timescale.plan.optimum.solve_along`.)"""
        return Canonical(
            np.hstack([self.P_lo, other.P_lo]),
            np.hstack([self.P_hi, other.P_hi]),
            np.hstack([self.Q, other.Q]),
            np.hstack([self.R, other.R]),
            np.hstack([self.regular, other.regular]),
            np.minimum(self.x_mvc, other.x_mvc),
            (*self.names, *other.names),
            np.minimum(self.x_torque, other.x_torque),
        )


@dataclass(frozen=True, eq=False)
class Profile:
    """The passes' result on the N + 1 even nodes (plus any inserted switch nodes)."""

    s: np.ndarray  #: node path parameters, shape (M,)
    x: np.ndarray  #: ṡ² at the nodes, shape (M,)
    mvc: np.ndarray  #: ṡ_max at the nodes, shape (M,); inf: no bound


def grid(
    s0: float, sf: float, segments: int, breaks: np.ndarray | tuple[float, ...] = ()
) -> tuple[np.ndarray, np.ndarray]:
    """Nodes and midpoints s(ξ) [rad], shape (2N+1,), and ds/dξ, for ξ uniform in [0, 1].

    s = s0 + (sf − s0) w(ξ) with the smoothstep w = ξ²(3 − 2ξ): near both ends σ = |s − s_end|
    goes as ξ², which makes x = ṡ² ≈ c σ + e σ^{3/2} (the σ^{3/2} from viscous friction) and
    dt = ds/√x smooth in ξ, so the scheme keeps second order up to the rest points.

    ``breaks``: interior points where the path's curvature q″ jumps (a blend's arc ends). Each
    becomes a grid node, and each stretch between breaks gets at least
    max(:data:`MIN_STRETCH_SEGMENTS`, N/64) segments (a short arc is resolved, not stepped
    over, and refined as N grows; max(2, N/8) for N < :data:`COARSE_SEGMENTS`): ξ is
    first mapped by the monotone C¹ interpolant φ (PCHIP) of the node positions the breaks are
    given to their smoothstep preimages, s = s0 + (sf − s0) w(φ(ξ)), so ds/dξ stays continuous
    (N grows by what the minimum adds). Without breaks: the grid above, bit for bit.
    """
    inner = np.asarray(breaks, dtype=float).reshape(-1)
    inner = inner[(inner > s0) & (inner < sf)]
    if inner.size == 0:
        xi = np.linspace(0.0, 1.0, 2 * segments + 1)
        L = sf - s0
        s = s0 + L * xi * xi * (3.0 - 2.0 * xi)
        s[0], s[-1] = s0, sf
        return s, 6.0 * L * xi * (1.0 - xi)
    from scipy.interpolate import PchipInterpolator

    L = sf - s0
    y = (np.unique(inner) - s0) / L
    xb = 0.5 - np.sin(np.arcsin(1.0 - 2.0 * y) / 3.0)  # w⁻¹(y)
    knots_xi = np.concatenate([[0.0], xb, [1.0]])
    least = max(MIN_STRETCH_SEGMENTS, segments // 64)  # grows with N: the arcs refine too
    if segments < COARSE_SEGMENTS:  # a coarse grid asked for (a retarget's): a coarse floor
        least = max(2, segments // 8)
    counts = np.maximum(least, np.round(segments * np.diff(knots_xi))).astype(int)
    total = int(counts.sum())
    at = np.concatenate([[0], np.cumsum(counts)]) / total
    phi = PchipInterpolator(at, knots_xi)
    xi = np.linspace(0.0, 1.0, 2 * total + 1)
    u = np.clip(phi(xi), 0.0, 1.0)
    du = phi(xi, 1)
    s = s0 + L * u * u * (3.0 - 2.0 * u)
    s[0], s[-1] = s0, sf
    s[2 * np.cumsum(counts)[:-1]] = np.unique(inner)  # the breaks are nodes, exactly
    return s, 6.0 * L * u * (1.0 - u) * du


@njit
def _exit(c2: float, c1: float, c0: float) -> float:
    """The smallest y ≥ 0 where c2 y² + c1 y + c0 > 0 (c0 ≤ 0), inf where never."""
    if not math.isfinite(c0):
        return math.inf
    # the square root only where a root is taken (most pairs of rows have none)
    if c1 > 0.0:
        disc = c1 * c1 - 4.0 * c2 * c0
        if not (disc > 0.0 or c2 >= 0.0):
            return math.inf
        y = -2.0 * c0 / (c1 + math.sqrt(disc if disc > 0.0 else 0.0))  # the root near zero
    elif c1 <= 0.0 and c2 > 0.0:
        disc = c1 * c1 - 4.0 * c2 * c0
        y = (-c1 + math.sqrt(disc if disc > 0.0 else 0.0)) / (2.0 * c2)  # the positive root
    else:
        return math.inf
    return y if y > 0.0 else 0.0


@njit
def _pair_exits(P_lo: Any, P_hi: Any, Q: Any, R: Any, y: Any) -> tuple[int, int, int, int]:
    """y[j] = the first ṡ at node j where a lower bound P_lo,k − Q_k x − R_k ṡ exceeds an upper
    one P_hi,m − Q_m x − R_m ṡ, over all pairs (k, m); or (1, j, k, m) for the first pair that
    conflicts already at rest (beyond a 1e-12 relative tolerance), else (0, 0, 0, 0)."""
    for j in range(len(y)):
        lo, hi, q, r = P_lo[j], P_hi[j], Q[j], R[j]
        best = math.inf
        for k in range(len(lo)):
            for m in range(len(hi)):
                a0 = lo[k] - hi[m]
                tol = 1e-12 * (1.0 + abs(lo[k]) + abs(hi[m]))
                if a0 > (tol if math.isfinite(tol) else 0.0):
                    return 1, j, k, m
                e = _exit(-(q[k] - q[m]), -(r[k] - r[m]), a0 if a0 < 0.0 else 0.0)
                if e < best:
                    best = e
        y[j] = best
    return 0, 0, 0, 0


def canonical_rows(
    nodes: np.ndarray,
    A: np.ndarray,
    B: np.ndarray,
    D: np.ndarray,
    G: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    names: tuple[str, ...],
    sd_cap: float | np.ndarray = math.inf,
    sdd_cap: float = math.inf,
    accel: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
    torque_margin: float = 0.0,
) -> Canonical:
    """The canonical form of the torque rows (C) (A, B, D, G of shape (J, n) on ``nodes``,
    limits lo < hi of shape (n,)), plus the acceleration row |s̈| ≤ ``sdd_cap`` [1/s^2] and the
    velocity cap ṡ ≤ ``sd_cap`` [1/s] (a scalar or one value per node), with the MVC.

    ``torque_margin`` m ∈ [0, 1): the share of the torque left after the statics that the
    rows leave out, the room a plan that rides the limits leaves to feedback. The rows become

        (1 − m)(lo − G) ≤ A s̈ + B ṡ² + D ṡ ≤ (1 − m)(hi − G),

    which is (C) with A, B, D scaled by 1/(1 − m) and G, lo, hi as given. Taken off the whole
    limit instead, lo(1 − m) ≤ … + G, a point where G holds within m of a limit (the paper
    arm's goal at 44.87 of 45 N m) would have no torque left to hold, and the plan is refused
    there although the arm can hold and move; taken off what the statics leave, the plan is
    slower in proportion to the dynamic torque only, and m = 0 is (C) itself, bit for bit.

    ``accel`` = (q′, q″, α): the joint acceleration limits on a curved path, q′ and q″ of shape
    (J, n) at the nodes, α [rad/s^2] of shape (n,): the rows −α_i ≤ q_i′ s̈ + q_i″ ṡ² ≤ α_i
    (A = q′, B = q″, D = G = 0; only the joints with a finite α_i), their own zero-inertia
    test (|q_i′| ≈ 0: the row bounds ṡ² ≤ α_i/|q_i″| through the MVC). On the line use
    ``sdd_cap`` instead (q″ = 0 there, and the rows fold into one).

    The rows are assembled, and the zero-inertia rows' bounds on ṡ found, by the compiled
    :func:`_assemble` (one scalar loop; plain Python on lists when Numba is off), the pairs'
    by :func:`_pair_exits`: the two calls of a retarget's plan on UR5 (N = 64 along a
    blend, 277 points) take 0.26 ms of CPU, 0.74 ms with the NumPy assembly it replaced,
    the same numbers (most of what is left is the pairs' loop, 12 × 12 rows a point).

    Raises:
        InfeasibleError: two rows conflict at rest somewhere (no s̈ keeps both within their
            limits at low speed), or a zero-inertia row is beyond its limits at rest.
    """
    J, n = A.shape
    if torque_margin:  # (1 − m) of the torque left after G: the dynamic rows scaled by 1/(1 − m)
        keep = 1.0 - torque_margin
        A, B, D = A / keep, B / keep, D / keep
    if accel is not None:
        dq, ddq, alpha = (np.asarray(x, dtype=float) for x in accel)
    else:
        dq, ddq, alpha = np.zeros((J, 0)), np.zeros((J, 0)), np.zeros(0)
    cols = np.flatnonzero(np.isfinite(alpha))  # the joints with an acceleration limit
    Aa, Ba, amax = dq[:, cols], ddq[:, cols], alpha[cols]
    scalar = math.isfinite(sdd_cap)
    width = n + int(scalar) + cols.size
    P_lo, P_hi, Q, R = (np.empty((J, width)) for _ in range(4))
    regular = np.empty((J, width), dtype=np.bool_)
    y_sing = np.empty(J)
    given = (A, B, D, G, lo, hi, Aa, Ba, amax)
    ins: tuple[Any, ...]
    if _numba():
        ins = tuple(np.ascontiguousarray(x, dtype=float) for x in given)
    else:  # plain Python: lists are faster to index than arrays
        ins = tuple(np.asarray(x, dtype=float).tolist() for x in given)
    status, j, i = _assemble(*ins, float(sdd_cap), scalar, P_lo, P_hi, Q, R, regular, y_sing)
    if scalar:
        names = (*names, "(acceleration limit)")
    if cols.size:
        names = (*names, *(f"{names[c]} (acceleration limit)" for c in cols))
    # maximum-velocity curve: the first √x where some lo_k exceeds some hi_m, or where a
    # zero-inertia row's torque B x + D √x + G leaves its limits (_assemble's y_sing)
    y_pair = np.empty(J)
    rows = (P_lo, P_hi, Q, R)
    pair, jp, k, m = _pair_exits(*(x if _numba() else x.tolist() for x in rows), y_pair)
    if pair:
        raise InfeasibleError(
            names[k],
            float(nodes[jp]),
            f"no path acceleration keeps joints '{names[k]}' and '{names[m]}' within their "
            f"torque limits at low speed at s = {nodes[jp]:.6g}: the arm cannot pass there",
        )
    if status:
        col = i if i < n else n + int(scalar) + i - n  # the row's column of names
        at = float(G[j, i]) if i < n else 0.0
        raise InfeasibleError(
            names[col], at, f"the torque at rest at s = {nodes[j]:.6g} is beyond the limits"
        )
    y_rows = np.minimum(y_pair, y_sing)
    y_mvc = np.minimum(y_rows, sd_cap)  # the velocity limits cap it
    return Canonical(P_lo, P_hi, Q, R, regular, y_mvc**2, names, y_rows**2)


@njit
def _assemble(
    A: Any,
    B: Any,
    D: Any,
    G: Any,
    lo: Any,
    hi: Any,
    Aa: Any,
    Ba: Any,
    amax: Any,
    sdd_cap: float,
    scalar: bool,
    P_lo: Any,
    P_hi: Any,
    Q: Any,
    R: Any,
    regular: Any,
    y_sing: Any,
) -> tuple[int, int, int]:
    """:func:`canonical_rows`' rows, written into P_lo, P_hi, Q, R, regular (J, K), and the
    first ṡ at each node where a zero-inertia row leaves its limits, into y_sing (J,).

    Columns: the n torque rows (A, B, D, G; lo, hi), then with ``scalar`` the acceleration
    row −sdd_cap ≤ s̈ ≤ sdd_cap, then one row per column of Aa = q′ (J, m), Ba = q″ (J, m),
    limits ±amax (m,). A row is regular where |A_k| > :data:`ZERO_INERTIA` × the largest |A|
    of its group (torque, acceleration); there s̈ ∈ [(lo − G)/A, (hi − G)/A] (lo and hi
    swapped for A < 0) less (B/A) x + (D/A) √x; a zero-inertia row bounds √x where its torque
    B x + D √x + G leaves [lo, hi] (:func:`_exit` of each side). Returns (0, 0, 0), or
    (1, node, column) for the first zero-inertia row beyond its limits at rest (a column
    ≥ n: of the acceleration rows, counted from n), the torque rows' side G − hi first."""
    J = len(A)
    n = len(lo)
    m = len(amax)
    first = n + (1 if scalar else 0)
    scale = 0.0
    scale_a = 0.0
    for j in range(J):
        a, aa = A[j], Aa[j]
        for i in range(n):
            if abs(a[i]) > scale:
                scale = abs(a[i])
        for i in range(m):
            if abs(aa[i]) > scale_a:
                scale_a = abs(aa[i])
        y_sing[j] = math.inf
    tiny = ZERO_INERTIA * scale
    tiny_a = ZERO_INERTIA * scale_a
    for j in range(J):
        a, b, d, g = A[j], B[j], D[j], G[j]
        pl, ph, q, r, reg = P_lo[j], P_hi[j], Q[j], R[j], regular[j]
        for i in range(n):
            if abs(a[i]) > tiny:
                inv = 1.0 / a[i]
                low, high = (lo[i], hi[i]) if a[i] > 0 else (hi[i], lo[i])
                pl[i] = (low - g[i]) * inv
                ph[i] = (high - g[i]) * inv
                q[i] = b[i] * inv
                r[i] = d[i] * inv
                reg[i] = True
            else:
                pl[i], ph[i], q[i], r[i], reg[i] = -math.inf, math.inf, 0.0, 0.0, False
        if scalar:  # the acceleration limits on the line: −cap ≤ s̈ ≤ cap, independent of ṡ
            pl[n], ph[n], q[n], r[n], reg[n] = -sdd_cap, sdd_cap, 0.0, 0.0, True
        aa, ba = Aa[j], Ba[j]
        for i in range(m):
            c = first + i
            if abs(aa[i]) > tiny_a:
                inv = 1.0 / aa[i]
                low, high = (-amax[i], amax[i]) if aa[i] > 0 else (amax[i], -amax[i])
                pl[c], ph[c], q[c], r[c], reg[c] = low * inv, high * inv, ba[i] * inv, 0.0, True
            else:
                pl[c], ph[c], q[c], r[c], reg[c] = -math.inf, math.inf, 0.0, 0.0, False
    # the zero-inertia rows, group by group (torque, acceleration), each side in turn over
    # every node: the first conflict at rest in that order is the one reported
    for group in range(2):
        width = n if group == 0 else m
        for side in range(2):
            for j in range(J):
                for i in range(width):
                    if group == 0:
                        if abs(A[j][i]) > tiny:
                            continue
                        c2, c1, g, top = B[j][i], D[j][i], G[j][i], hi[i]
                        c0 = g - top if side == 0 else lo[i] - g
                    else:
                        if abs(Aa[j][i]) > tiny_a:
                            continue
                        c2, c1, g, top = Ba[j][i], 0.0, 0.0, amax[i]
                        c0 = g - top if side == 0 else -top - g
                    if side == 1:
                        c2, c1 = -c2, -c1
                    if c0 > 1e-12 * (1.0 + abs(g) + abs(top)):
                        return 1, j, i if group == 0 else n + i
                    e = _exit(c2, c1, c0 if not (c0 > 0.0) else 0.0)
                    if e < y_sing[j]:
                        y_sing[j] = e
    return 0, 0, 0


# ---- the compiled passes -----------------------------------------------------------------
# Written on indexable rows (row[k]) so that the same source runs compiled on arrays and, where
# Numba is off, as plain Python on lists (faster there than NumPy on ≤ ~10 values).


@njit
def _rate(P: Any, Q: Any, R: Any, two_w: Any, x_cap: Any, j: int, x: float, up: bool) -> float:
    """dx/dξ at node j under the maximum deceleration (``up`` False) or acceleration (True).

    x is first clipped to the node's MVC: beyond it the bounds mean nothing, and next to a
    zero-inertia point (A_k → 0) they jump to ±huge there."""
    cap = x_cap[j]
    if x > cap:
        x = cap
    y = math.sqrt(x) if x > 0.0 else 0.0
    p, q, r = P[j], Q[j], R[j]
    best = p[0] - q[0] * x - r[0] * y
    for k in range(1, len(p)):
        v = p[k] - q[k] * x - r[k] * y
        if (v < best) if up else (v > best):
            best = v
    return two_w[j] * best  # type: ignore[no-any-return]


@njit
def _brake(P: Any, Q: Any, R: Any, two_w: Any, x_cap: Any, j: int, x: float, h: float) -> float:
    """x at node j + 2 braking hardest from x at node j (one RK4 step forward)."""
    k1 = _rate(P, Q, R, two_w, x_cap, j, x, False)
    k2 = _rate(P, Q, R, two_w, x_cap, j + 1, x + 0.5 * h * k1, False)
    k3 = _rate(P, Q, R, two_w, x_cap, j + 1, x + 0.5 * h * k2, False)
    k4 = _rate(P, Q, R, two_w, x_cap, j + 2, x + h * k3, False)
    return x + h * (k1 + 2.0 * k2 + 2.0 * k3 + k4) / 6.0


@njit
def _passes(
    PL: Any,
    PH: Any,
    Q: Any,
    R: Any,
    REG: Any,
    two_w: Any,
    x_cap: Any,
    x_rows: Any,
    N: int,
    K: Any,
    X: Any,
    SW: Any,
    x0: float,
) -> tuple[int, int, int]:
    """The backward pass into K (N + 1,), the forward pass into X (N + 1,) from x = ṡ² = ``x0``
    at the first node (0: from rest), the switch points into SW (N, 3) rows (segment, θ, x).
    Above K_0 (a start beyond the velocity cap) the forward pass first brakes hardest under
    the rows alone (their own MVC ``x_rows``, no velocity cap) until it is at or below K.
    Returns (status, node, switches): status 0 done, 1 cannot keep the arm at rest at ``node``,
    2 cannot drive it forward at ``node``, 3 ``x0`` above K_0 and braking hardest does not
    bring it down to K (the arm cannot stop in time from that speed), or beyond the rows' MVC."""
    h = 1.0 / N  # step in ξ
    K[N] = 0.0
    for i in range(N - 1, -1, -1):
        j = 2 * i
        x = K[i + 1]
        k1 = _rate(PL, Q, R, two_w, x_cap, j + 2, x, False)
        k2 = _rate(PL, Q, R, two_w, x_cap, j + 1, x - 0.5 * h * k1, False)
        k3 = _rate(PL, Q, R, two_w, x_cap, j + 1, x - 0.5 * h * k2, False)
        k4 = _rate(PL, Q, R, two_w, x_cap, j, x - h * k3, False)
        y = x - h * (k1 + 2.0 * k2 + 2.0 * k3 + k4) / 6.0
        if y > x_cap[j]:
            # capped by the MVC: keep the cap only if braking from it lands in K_{i+1} (the
            # one-step map need not be monotone next to zero-inertia points); else bisect
            y = x_cap[j]
            tol = 1e-9 * (1.0 + x)
            if _brake(PL, Q, R, two_w, x_cap, j, y, h) > x + tol:
                lo_x, hi_x = 0.0, y
                for _ in range(60):
                    mid = 0.5 * (lo_x + hi_x)
                    if _brake(PL, Q, R, two_w, x_cap, j, mid, h) > x + tol:
                        hi_x = mid
                    else:
                        lo_x = mid
                    if hi_x - lo_x <= 1e-12 * (1.0 + hi_x):
                        break
                y = lo_x
        if y < 0.0:
            # the arm cannot brake at speed here (the velocity terms push it on); if it can stay
            # at rest (s̈_lo ≤ 0 at ṡ = 0, as when gravity is within the limits) the optimum
            # comes to rest at this node, else nothing here is controllable
            row, reg = PL[j], REG[j]
            lo_rest = row[0]
            big = 0.0
            for k in range(len(row)):
                if row[k] > lo_rest:
                    lo_rest = row[k]
                if reg[k] and abs(row[k]) > big:
                    big = abs(row[k])
            if lo_rest > 1e-9 * (1.0 + big):
                return 1, j, 0
            y = 0.0
        K[i] = y

    first = 0
    if x0 > K[0] * (1.0 + 1e-9) + 1e-12:
        # above the controllable set (beyond the velocity cap): the hardest braking the rows
        # allow, dx/dξ = 2 s̈_lo(s, x) ds/dξ, until x meets K (from there the usual pass)
        x = x0
        while x > K[first]:
            j = 2 * first
            if first == N or x > x_rows[j] * (1.0 + 1e-9) + 1e-12:
                return 3, j, 0
            X[first] = x
            k1 = _rate(PL, Q, R, two_w, x_rows, j, x, False)
            k2 = _rate(PL, Q, R, two_w, x_rows, j + 1, x + 0.5 * h * k1, False)
            k3 = _rate(PL, Q, R, two_w, x_rows, j + 1, x + 0.5 * h * k2, False)
            k4 = _rate(PL, Q, R, two_w, x_rows, j + 2, x + h * k3, False)
            x = x + h * (k1 + 2.0 * k2 + 2.0 * k3 + k4) / 6.0
            first += 1
            if x <= 0.0:
                return 3, j, 0
        X[first] = x
    else:
        X[0] = min(x0, K[0])
    count = 0
    for i in range(first, N):
        j = 2 * i
        x = X[i]
        k1 = _rate(PH, Q, R, two_w, x_cap, j, x, True)
        k2 = _rate(PH, Q, R, two_w, x_cap, j + 1, x + 0.5 * h * k1, True)
        k3 = _rate(PH, Q, R, two_w, x_cap, j + 1, x + 0.5 * h * k2, True)
        k4 = _rate(PH, Q, R, two_w, x_cap, j + 2, x + h * k3, True)
        z = x + h * (k1 + 2.0 * k2 + 2.0 * k3 + k4) / 6.0
        if z > K[i + 1] and x < K[i]:
            theta = (K[i] - x) / ((z - x) - (K[i + 1] - K[i]))
            if 1e-9 < theta < 1.0 - 1e-9:
                SW[count, 0] = i
                SW[count, 1] = theta
                SW[count, 2] = x + theta * (z - x)
                count += 1
        if z <= 0.0 and i < N - 1:
            X[i] = x
            return 2, j, count
        X[i + 1] = max(min(z, K[i + 1]), 0.0)
    X[N] = 0.0
    return 0, 0, count


def solve(
    nodes: np.ndarray, dsdxi: np.ndarray, rows: Canonical, start_speed: float = 0.0
) -> Profile:
    """The time-optimal x = ṡ² for the constraints ``rows`` on ``nodes`` (2N+1 points from
    :func:`grid`, ``dsdxi`` = ds/dξ there): the backward and forward passes, switch nodes
    inserted; from ṡ = ``start_speed`` [1/s in s-units] at the first node (0: from rest) to
    rest at the last.

    A start at speed is the forward pass from x_0 = ṡ_0² instead of 0: the backward pass K
    is the largest x from which the arm can still come to rest at the end within every limit,
    so from x_0 ≤ K_0 the pass is the usual one.

    **A start above the velocity limits** (x_0 > K_0 because ṡ_0 is beyond the velocity cap,
    a lowered velocity scale; issue 22): the arm is first brought inside the limits as fast as
    its torque (and acceleration) rows allow, then planned. The forward pass brakes hardest,
    dx/dξ = 2 s̈_lo(s, x) ds/dξ with s̈_lo = max_k (P_lo,k − Q_k x − R_k √x) of the rows
    alone (their own MVC, :attr:`Canonical.x_rows`; the velocity cap is what it is above),
    from (s0, x_0) until it meets K at a node, and the usual forward pass runs from there.
    Braking hardest is the fastest way down to the cap (any other admissible s̈ leaves x
    higher at every s, by comparison of the two ODEs), and once x ≤ K the profile stays
    within the cap, between the nodes too (:func:`timescale.plan.optimum.velocity_cap`). On
    a straight stretch with constant rows (the nominal model without gravity or friction,
    s̈_lo = −β) it is the closed form x(s) = ṡ_0² − 2 β (s − s0) (tests/test_moving_start.py).

    Raises:
        InfeasibleError (naming the row): the arm cannot stay at rest or cannot be driven
            forward somewhere on the path. SettingsError: it cannot stop in time from
            ``start_speed`` (braking hardest does not reach K before the end, or the start is
            beyond the rows' own MVC).
    """
    J = nodes.size
    N = (J - 1) // 2
    K = np.empty(N + 1)
    X = np.empty(N + 1)
    SW = np.empty((N, 3))
    arrays = (
        rows.P_lo,
        rows.P_hi,
        rows.Q,
        rows.R,
        rows.regular,
        2.0 * dsdxi,
        rows.x_mvc,
        rows.x_torque,
    )
    args: tuple[Any, ...]
    if _numba():
        args = tuple(np.ascontiguousarray(a) for a in arrays)
    else:  # plain Python: lists are faster to index than arrays
        args = tuple(a.tolist() for a in arrays)
    x0 = float(start_speed) ** 2
    status, j, count = _passes(*args, N, K, X, SW, x0)
    names = rows.names
    if status == 3:
        raise SettingsError(
            "start_speed",
            float(start_speed),
            f"too fast to stop on the path: braking as hard as the limits allow from there does "
            f"not bring the arm within them in time (it can come to rest at the path's end from "
            f"ṡ ≤ {math.sqrt(max(K[0], 0.0)):.6g} at its start, within the velocity limits)",
        )
    if status == 1:
        k = int(np.argmax(rows.P_lo[j]))
        raise InfeasibleError(
            names[k],
            float(nodes[j]),
            f"joint '{names[k]}' cannot keep the arm at rest at s = {nodes[j]:.6g}",
        )
    if status == 2:
        x = float(X[j // 2])
        k = int(np.argmin(rows.P_hi[j] - rows.Q[j] * x - rows.R[j] * math.sqrt(max(x, 0.0))))
        raise InfeasibleError(
            names[k],
            float(nodes[j]),
            f"joint '{names[k]}' cannot drive the arm forward along the path at s = {nodes[j]:.6g}",
        )
    s = nodes[::2].copy()
    mvc = np.sqrt(rows.x_mvc[::2])
    if count:
        seg = SW[:count, 0].astype(int)
        s_ins = s[seg] + SW[:count, 1] * (s[seg + 1] - s[seg])
        mvc = np.insert(mvc, seg + 1, np.interp(s_ins, s, mvc))
        X = np.insert(X, seg + 1, SW[:count, 2])
        s = np.insert(s, seg + 1, s_ins)
    return Profile(s, X, mvc)
