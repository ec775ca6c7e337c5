"""A joint path as one flat array, and its evaluation as a scalar kernel (compiled with Numba).

Every :class:`~timescale.plan.path.JointPath` packs itself (:meth:`JointPath.packed
<timescale.plan.path.JointPath.packed>`) into a float64 array ``P`` that :func:`path_point`
evaluates at one s with no Python: q_d(s), q_d′(s) and q_d″(s) [rad, rad/s-unit,
rad/s-unit²]. :meth:`BlendedPath.__call__ <timescale.plan.path.BlendedPath.__call__>` and
:meth:`SplinePath.__call__ <timescale.plan.path.SplinePath.__call__>` are this kernel
(through :func:`path_points`), so the planners and the controllers evaluate a path with the
same arithmetic. Compiled with :func:`timescale.jit.njit` like the control laws (plain Python
with ``TIMESCALE_NUMBA=0``). The module is a leaf (NumPy and :mod:`timescale.jit` only) and
is imported lazily: ``import timescale`` does not import Numba.

Layout of ``P`` (``H_*`` header slots, then the segments):

- ``P[H_KIND]``: :data:`LINE`, :data:`ARCS` or :data:`CUBIC`; ``P[H_N]`` = n joints;
  ``P[H_K]`` = K segments; ``P[H_FIRST]``, ``P[H_LAST]``: the segments this path (or piece of
  a path, :meth:`~timescale.plan.path.JointPath.pieces`) uses, first ≤ k < last;
- ``P[HEAD : HEAD + K + 1]``: the segment bounds s_0 < … < s_K [s-units]; segment k covers
  [s_k, s_{k+1}), the last one also its end; an s outside [s_first, s_last] takes the nearest
  segment of the piece (extrapolation, as scipy's ``PPoly`` and ``numpy.searchsorted`` clipped);
- then one block per segment (:func:`block`), with σ = s − s_k:

  - :data:`LINE` (K = 1, eq. (5)): a (n), b (n): q = a s + b, q′ = a, q″ = 0 (s, not σ:
    the line's arithmetic of :class:`~timescale.plan.path.LinePath`, bit for bit);
  - :data:`ARCS` (a polyline with circular blends): r, then C (n), X (n), Y (n): a straight
    segment (r = inf) q = C + Y σ, q′ = Y, q″ = 0; an arc of radius r with θ = σ/r,
    q = C + r (X cos θ + Y sin θ), q′ = −X sin θ + Y cos θ, q″ = −(X cos θ + Y sin θ)/r;
  - :data:`CUBIC` (a piecewise cubic, e.g. scipy's ``CubicSpline.c``): c3 (n), c2 (n),
    c1 (n), c0 (n) with q = ((c3 σ + c2) σ + c1) σ + c0 (Horner), q′ = (3 c3 σ + 2 c2) σ + c1,
    q″ = 6 c3 σ + 2 c2.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from timescale.jit import njit

#: kind codes
LINE, ARCS, CUBIC = 0.0, 1.0, 2.0
#: header slots
H_KIND, H_N, H_K, H_FIRST, H_LAST = 0, 1, 2, 3, 4
HEAD = 5


def block(kind: float, n: int) -> int:
    """The size of one segment's block of ``P`` for ``kind`` and n joints."""
    if kind == LINE:
        return 2 * n
    if kind == ARCS:
        return 1 + 3 * n
    return 4 * n


def pack(
    kind: float, bounds: Any, blocks: Any, first: int = 0, last: int | None = None
) -> np.ndarray:
    """``P`` of a path: ``bounds`` shape (K + 1,) [s-units], ``blocks`` shape (K, block) laid
    out as the module docstring says; the piece uses segments first ≤ k < last (default all)."""
    bounds = np.asarray(bounds, dtype=float).reshape(-1)
    blocks = np.asarray(blocks, dtype=float)
    K = bounds.size - 1
    if blocks.ndim != 2 or blocks.shape[0] != K:
        raise ValueError(f"expected {K} segment blocks, not shape {blocks.shape}")
    n = {LINE: blocks.shape[1] // 2, ARCS: (blocks.shape[1] - 1) // 3}.get(
        kind, blocks.shape[1] // 4
    )
    if blocks.shape[1] != block(kind, n):
        raise ValueError(f"segment block of {blocks.shape[1]} values does not fit kind {kind}")
    head = np.array([kind, n, K, first, K if last is None else last], dtype=float)
    return np.ascontiguousarray(np.concatenate([head, bounds, blocks.reshape(-1)]))


@njit
def segment(P: Any, s: float) -> int:
    """The segment k of ``P`` that s lies on: the largest first ≤ k < last with s_k ≤ s
    (``numpy.searchsorted(bounds, s, side="right") − 1`` clipped into [first, last − 1])."""
    lo = int(P[H_FIRST])
    hi = int(P[H_LAST]) - 1
    while lo < hi:  # the answer is in [lo, hi]
        mid = (lo + hi + 1) // 2
        if P[HEAD + mid] <= s:
            lo = mid
        else:
            hi = mid - 1
    return lo


@njit
def path_point(P: Any, s: float, q: Any, dq: Any, ddq: Any) -> None:
    """q_d(s) into ``q``, q_d′(s) into ``dq`` and q_d″(s) into ``ddq`` (each shape (n,)) of the
    packed path ``P`` at the path parameter s [s-units]."""
    kind = P[H_KIND]
    n = int(P[H_N])
    K = int(P[H_K])
    k = segment(P, s)
    w = 2 * n if kind == LINE else (1 + 3 * n if kind == ARCS else 4 * n)
    o = HEAD + K + 1 + k * w
    if kind == LINE:
        for i in range(n):
            a = P[o + i]
            q[i] = s * a + P[o + n + i]
            dq[i] = a
            ddq[i] = 0.0
        return
    sig = s - P[HEAD + k]
    if kind == ARCS:
        r = P[o]
        if math.isinf(r):
            for i in range(n):
                y = P[o + 1 + 2 * n + i]
                q[i] = P[o + 1 + i] + y * sig
                dq[i] = y
                ddq[i] = 0.0
            return
        theta = sig / r
        cos = math.cos(theta)
        sin = math.sin(theta)
        for i in range(n):
            x = P[o + 1 + n + i]
            y = P[o + 1 + 2 * n + i]
            u = x * cos + y * sin
            q[i] = P[o + 1 + i] + r * u
            dq[i] = -x * sin + y * cos
            ddq[i] = -u / r
        return
    for i in range(n):
        c3 = P[o + i]
        c2 = P[o + n + i]
        c1 = P[o + 2 * n + i]
        q[i] = ((c3 * sig + c2) * sig + c1) * sig + P[o + 3 * n + i]
        dq[i] = (3.0 * c3 * sig + 2.0 * c2) * sig + c1
        ddq[i] = 6.0 * c3 * sig + 2.0 * c2


@njit
def path_points(P: Any, s: Any, q: Any, dq: Any, ddq: Any) -> None:
    """:func:`path_point` at each s[j] (shape (m,)) into q[j], dq[j], ddq[j] (shape (m, n)
    each): q_d, q_d′ and q_d″, the one pass that computes all three."""
    for j in range(s.size):
        path_point(P, s[j], q[j], dq[j], ddq[j])


def evaluate_all(P: np.ndarray, s: float | np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(path(s), path(s, 1), path(s, 2))`` of a packed path in one pass: each shape (n,) for
    a scalar s, (m, n) for shape (m,)."""
    s_arr = np.asarray(s, dtype=float)
    flat = np.ascontiguousarray(s_arr.reshape(-1))
    n = int(P[H_N])
    q, dq, ddq = (np.empty((flat.size, n)) for _ in range(3))
    path_points(P, flat, q, dq, ddq)
    shape = s_arr.shape + (n,)
    return q.reshape(shape), dq.reshape(shape), ddq.reshape(shape)


def evaluate(P: np.ndarray, s: float | np.ndarray, order: int) -> np.ndarray:
    """``path(s, order)`` of a packed path: shape (n,) for a scalar s, (m, n) for shape (m,)
    (:func:`evaluate_all`'s, the order asked)."""
    if order not in (0, 1, 2):
        raise ValueError(f"order must be 0, 1 or 2, not {order}")
    return evaluate_all(P, s)[order]
