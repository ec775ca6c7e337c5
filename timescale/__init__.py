"""timescale: minimum-time point-to-point motion of serial arms under torque limits, tracked
with the dynamic time-scaling of trajectories (Moreno-Valenzuela, ISA Transactions 2006).

The public API is importable from here (``from timescale import load_robot, Task, run``).
The names are resolved on first use, so ``import timescale`` stays light: Pinocchio, SciPy
and the viewer load only when something that needs them is touched.
"""

from __future__ import annotations

from importlib import import_module
from importlib.metadata import PackageNotFoundError, version
from typing import TYPE_CHECKING, Any

from timescale.exceptions import TimescaleError

try:
    __version__ = version("timescale")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0"

#: public name -> the module that defines it
_PUBLIC = {
    "load_robot": "timescale.model.robot",
    "Robot": "timescale.model.robot",
    "LinePath": "timescale.plan.path",
    "Limits": "timescale.plan.limits",
    "Plan": "timescale.plan.base",
    "BangBangPlan": "timescale.plan.bang_bang",
    "plan_bang_bang": "timescale.plan.bang_bang",
    "Optimum": "timescale.plan.optimum",
    "time_optimal_line": "timescale.plan.optimum",
    "Controller": "timescale.control.base",
    "Gains": "timescale.control.base",
    "TrackingController": "timescale.control.tracking",
    "DahlNielsenController": "timescale.control.dahl_nielsen",
    "TimeScalingController": "timescale.control.time_scaling",
    "Arrival": "timescale.control.arrival",
    "SampledController": "timescale.control.sampled",
    "simulate": "timescale.sim.simulator",
    "SimulationResult": "timescale.sim.result",
    "Task": "timescale.experiment",
    "Report": "timescale.experiment",
    "run": "timescale.experiment",
}

__all__ = [
    "Arrival",
    "BangBangPlan",
    "Controller",
    "DahlNielsenController",
    "Gains",
    "Limits",
    "LinePath",
    "Optimum",
    "Plan",
    "Report",
    "Robot",
    "SampledController",
    "SimulationResult",
    "Task",
    "TimeScalingController",
    "TimescaleError",
    "TrackingController",
    "__version__",
    "load_robot",
    "plan_bang_bang",
    "run",
    "simulate",
    "time_optimal_line",
]

if TYPE_CHECKING:
    from timescale.control.arrival import Arrival
    from timescale.control.base import Controller, Gains
    from timescale.control.dahl_nielsen import DahlNielsenController
    from timescale.control.sampled import SampledController
    from timescale.control.time_scaling import TimeScalingController
    from timescale.control.tracking import TrackingController
    from timescale.experiment import Report, Task, run
    from timescale.model.robot import Robot, load_robot
    from timescale.plan.bang_bang import BangBangPlan, plan_bang_bang
    from timescale.plan.base import Plan
    from timescale.plan.limits import Limits
    from timescale.plan.optimum import Optimum, time_optimal_line
    from timescale.plan.path import LinePath
    from timescale.sim.result import SimulationResult
    from timescale.sim.simulator import simulate


def __getattr__(name: str) -> Any:
    """Import a public name's module on first use (PEP 562)."""
    module = _PUBLIC.get(name)
    if module is None:
        raise AttributeError(f"module 'timescale' has no attribute {name!r}")
    value = getattr(import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(__all__)
