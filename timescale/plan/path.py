"""The straight joint path q_d(s) = a s + b of eq. (5).

Callable as ``path(s, order)`` like a toppra path: ``order`` 0 gives q_d(s), 1 gives dq_d/ds = a,
2 gives d²q_d/ds² = 0. ``s`` may be a scalar (result shape (n,)) or an array of shape (m,)
(result shape (m, n)).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from timescale.exceptions import ConfigurationError, SettingsError


@dataclass(frozen=True, eq=False)
class LinePath:
    """q_d(s) = a s + b, s ∈ [s0, sf], eq. (5), with 0 < s0 ≤ sf.

    Build it with :meth:`between`; the default normalisation (``NOTES.md``) keeps the paper's
    example exact: s0 = 1, sf = s0 + max_i |Δq_i|, a = Δq / max_i |Δq_i|, b = q_start − a s0,
    so the fastest-moving joint has |a_i| = 1 and s is measured in that joint's units [rad].
    """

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
        """q_d(s) (order 0), a (order 1) or 0 (order 2); shape (n,) or (len(s), n)."""
        s_arr = np.asarray(s, dtype=float)
        if order == 0:
            return np.multiply.outer(s_arr, self.a) + self.b
        if order == 1:
            return np.broadcast_to(self.a, s_arr.shape + self.a.shape).copy()
        if order == 2:
            return np.zeros(s_arr.shape + self.a.shape)
        raise ValueError(f"order must be 0, 1 or 2, not {order}")
