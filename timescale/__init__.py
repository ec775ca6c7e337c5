"""timescale: minimum-time point-to-point motion of serial arms under torque limits, tracked
with the dynamic time-scaling of trajectories (Moreno-Valenzuela, ISA Transactions 2006).

The public API is importable from here (``from timescale import load_robot, Task, run``), and
it is what the examples (``examples/*.py``) use, nothing deeper (tests/test_examples.py):

* the arm: ``load_robot``, ``Robot``; what the controller believes of it: ``Diagonal`` (the
  paper's m̂_i a_i s̈), ``DiagonalGravity``, ``Full``;
* the plan: ``LinePath``, ``Limits``, ``Plan``, ``BangBangPlan``, ``plan_bang_bang``,
  ``Optimum``, ``time_optimal_line``, ``LinePlan``, ``plan_line`` (the nominal plan under
  limits that follow the line); paths through waypoints: ``JointPath`` (the interface),
  ``BlendedPath``, ``SplinePath``, ``load_waypoints``, and their plans ``plan_path`` (nominal)
  and ``time_optimal_path`` (the exact model);
* the controllers: ``Controller``, ``Gains``, ``TrackingController``,
  ``DahlNielsenController``, ``TimeScalingController``, ``Arrival``, ``ArmBound`` (the true
  arm kept inside its limits), ``SampledController``, ``LoopController`` (a robot's loop:
  ``update(time, period, q, v)``) and ``loop_controller(task)``;
* simulation: ``simulate``, ``SimulationResult``, ``time_to_goal``; the true arm for a loop of
  one's own: ``make_plant`` (``plant.step(q, v, tau, dt)``) and ``mjcf_model`` (the
  ``mujoco.MjModel`` the MuJoCo plant compiles from the URDF);
* a task end to end: ``Task``, ``run`` → ``Report``, and its steps ``prepare`` (plan, m̂,
  gains), ``make_controller``, ``make_summary``;
* the paper's Section 6: ``paper_task``, ``reproduction_rows``, ``format_table``; the
  arrival measurement's arms: ``standard_cases``;
* pictures: ``error_figure``, ``scale_figure`` (matplotlib), ``record_html``, ``screenshot``,
  ``ScreenshotError`` (Meshcat page, headless Chromium); the command line: ``main(argv)``.

The names are resolved on first use, so ``import timescale`` stays light: Pinocchio, SciPy,
matplotlib and the viewer load only when something that needs them is touched.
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
    "load_robot": "timescale.model.catalogue",
    "Robot": "timescale.model.robot",
    "Diagonal": "timescale.model.nominal",
    "DiagonalGravity": "timescale.model.nominal",
    "Full": "timescale.model.nominal",
    "LinePath": "timescale.plan.path",
    "JointPath": "timescale.plan.path",
    "BlendedPath": "timescale.plan.path",
    "SplinePath": "timescale.plan.path",
    "load_waypoints": "timescale.plan.waypoints",
    "Limits": "timescale.plan.limits",
    "Plan": "timescale.plan.base",
    "BangBangPlan": "timescale.plan.bang_bang",
    "plan_bang_bang": "timescale.plan.bang_bang",
    "Optimum": "timescale.plan.optimum",
    "time_optimal_line": "timescale.plan.optimum",
    "time_optimal_path": "timescale.plan.optimum",
    "LinePlan": "timescale.plan.line_plan",
    "plan_line": "timescale.plan.line_plan",
    "plan_path": "timescale.plan.line_plan",
    "Controller": "timescale.control.base",
    "Gains": "timescale.control.base",
    "TrackingController": "timescale.control.tracking",
    "DahlNielsenController": "timescale.control.dahl_nielsen",
    "TimeScalingController": "timescale.control.time_scaling",
    "Arrival": "timescale.control.arrival",
    "SampledController": "timescale.control.sampled",
    "LoopController": "timescale.control.loop",
    "ArmBound": "timescale.control.base",
    "simulate": "timescale.sim.simulator",
    "make_plant": "timescale.sim.plant",
    "mjcf_model": "timescale.sim.mujoco_plant",
    "time_to_goal": "timescale.sim.result",
    "SimulationResult": "timescale.sim.result",
    "Task": "timescale.experiment",
    "Report": "timescale.experiment",
    "run": "timescale.experiment",
    "prepare": "timescale.experiment",
    "make_controller": "timescale.experiment",
    "make_summary": "timescale.experiment",
    "loop_controller": "timescale.experiment",
    "paper_task": "timescale.studies.paper",
    "reproduction_rows": "timescale.studies.paper",
    "format_table": "timescale.studies.paper",
    "standard_cases": "timescale.studies.arrival",
    "error_figure": "timescale.show.plots",
    "scale_figure": "timescale.show.plots",
    "record_html": "timescale.show.viz",
    "screenshot": "timescale.show.viz",
    "ScreenshotError": "timescale.show.viz",
    "main": "timescale.cli",
}

__all__ = [
    "ArmBound",
    "Arrival",
    "BangBangPlan",
    "BlendedPath",
    "Controller",
    "DahlNielsenController",
    "Diagonal",
    "DiagonalGravity",
    "Full",
    "Gains",
    "JointPath",
    "Limits",
    "LinePath",
    "LinePlan",
    "LoopController",
    "Optimum",
    "Plan",
    "Report",
    "Robot",
    "SampledController",
    "ScreenshotError",
    "SimulationResult",
    "SplinePath",
    "Task",
    "TimeScalingController",
    "TimescaleError",
    "TrackingController",
    "__version__",
    "error_figure",
    "format_table",
    "load_robot",
    "load_waypoints",
    "loop_controller",
    "main",
    "make_controller",
    "make_plant",
    "make_summary",
    "mjcf_model",
    "paper_task",
    "plan_bang_bang",
    "plan_line",
    "plan_path",
    "prepare",
    "record_html",
    "reproduction_rows",
    "run",
    "scale_figure",
    "screenshot",
    "simulate",
    "standard_cases",
    "time_optimal_line",
    "time_optimal_path",
    "time_to_goal",
]

if TYPE_CHECKING:
    from timescale.cli import main
    from timescale.control.arrival import Arrival
    from timescale.control.base import ArmBound, Controller, Gains
    from timescale.control.dahl_nielsen import DahlNielsenController
    from timescale.control.loop import LoopController
    from timescale.control.sampled import SampledController
    from timescale.control.time_scaling import TimeScalingController
    from timescale.control.tracking import TrackingController
    from timescale.experiment import (
        Report,
        Task,
        loop_controller,
        make_controller,
        make_summary,
        prepare,
        run,
    )
    from timescale.model.catalogue import load_robot
    from timescale.model.nominal import Diagonal, DiagonalGravity, Full
    from timescale.model.robot import Robot
    from timescale.plan.bang_bang import BangBangPlan, plan_bang_bang
    from timescale.plan.base import Plan
    from timescale.plan.limits import Limits
    from timescale.plan.line_plan import LinePlan, plan_line, plan_path
    from timescale.plan.optimum import Optimum, time_optimal_line, time_optimal_path
    from timescale.plan.path import BlendedPath, JointPath, LinePath, SplinePath
    from timescale.plan.waypoints import load_waypoints
    from timescale.show.plots import error_figure, scale_figure
    from timescale.show.viz import ScreenshotError, record_html, screenshot
    from timescale.sim.mujoco_plant import mjcf_model
    from timescale.sim.plant import make_plant
    from timescale.sim.result import SimulationResult, time_to_goal
    from timescale.sim.simulator import simulate
    from timescale.studies.arrival import standard_cases
    from timescale.studies.paper import format_table, paper_task, reproduction_rows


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
