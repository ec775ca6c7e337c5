"""The plan interface: a path parameter s(t) along a joint path (the straight line of eq. (5) or any other).

Every plan the controllers and the simulator accept — the paper's bang-bang plan
(:class:`~timescale.plan.bang_bang.BangBangPlan`) and the exact-model optimum
(:class:`~timescale.plan.optimum.Optimum`) — has this shape, like a toppra or ruckig trajectory:
a ``duration`` and the path parameter ``at_time(t)``, plus the path q_d(s) it runs along.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

if TYPE_CHECKING:
    from timescale.plan.path import JointPath


@runtime_checkable
class Plan(Protocol):
    """A rest-to-rest profile s(t) on ``path``, s(0) = s0, s(duration) = sf (eq. 6).

    Before t = 0 the plan rests at s0 and from ``duration`` on at sf (s̈ = ṡ = 0), as the
    paper holds s = s_f after t_f.
    """

    @property
    def path(self) -> JointPath:
        """The path q_d(s) the plan runs along (the straight line q_d(s) = a s + b of eq. (5),
        or any :class:`~timescale.plan.path.JointPath`)."""
        ...

    @property
    def duration(self) -> float:
        """t_f − t_0 [s]."""
        ...

    def sample(self, t: float) -> tuple[float, float, float]:
        """(s, ṡ, s̈) at one time t [s], as floats (the controllers' hot path)."""
        ...

    def at_time(self, t: Any) -> tuple[Any, Any, Any]:
        """(s, ṡ, s̈) at time(s) t [s]: floats for a float, arrays of t's shape for an array."""
        ...
