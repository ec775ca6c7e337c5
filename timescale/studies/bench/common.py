"""What the benchmark's sections share: constants, the benchmark arms and their tasks, the
machine description and small formatting helpers."""

from __future__ import annotations

import math
import os
import platform
from collections.abc import Callable
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from timescale.exceptions import SettingsError

if TYPE_CHECKING:
    from timescale.control import Gains
    from timescale.experiment import Task
    from timescale.model.robot import Robot

#: goal bands of time_to_goal [rad]
TOLERANCES = (1e-2, 1e-3, 1e-4)
#: the targets of the issue: printed beside the measurements, never asserted
TARGETS = {
    "tick_over_rnea": 5.0,  # time scaling's sampled tick at 1 kHz
    "tick_over_rnea_tracking": 3.0,
    "tick_over_rnea_dahl_nielsen": 10.0,
    "dynamics_over_aba": 2.5,
    "toppra_over_planner": 100.0,
    "sim_rate": 5.0,  # simulated seconds per wall second, time scaling, dt = 1e-4 s (UR5)
    "batch_speedup": 10.0,  # lockstep batch of 64 over the single-run path (UR5)
}
SCHEMES = ("tracking", "dahl_nielsen", "time_scaling")
MODELS = ("diagonal", "diagonal+gravity", "full")
#: the sampled controller rate of the tick measurement [Hz]
TICK_RATE = 1000.0
#: integration step of every simulation [s]
DT = 1e-4
#: the joint counts of the default cost section
COST_ROBOTS = ("paper", "ur5", "panda", "chain20", "chain50")
QUALITY_ROBOTS = ("paper", "ur5", "panda")
QUICK_QUALITY = ("paper", "ur5")
QUICK_COST = ("paper", "ur5")
TOPPRA_MISSING = "toppra not installed"

#: a scheme row with the arrival option of :mod:`timescale.control.arrival` (issue 6)
PAPER_LAW = "paper"


def _tol_key(tol: float) -> str:
    return f"{tol:g}"  # the keys of SimulationResult.metrics()["time_to_goal_at"]


# ---- the benchmark arms ---------------------------------------------------------------------
@dataclass(frozen=True)
class BenchArm:
    """An arm of the benchmark and its fixed motions (start, goal) [rad], shape (n,) each."""

    name: str
    load: Callable[[], Robot]
    motions: tuple[tuple[tuple[float, ...], tuple[float, ...]], ...]
    #: m̂ [kg m^2]; None: estimated from the URDF (max of diag M(q) along the line)
    nominal_inertia: tuple[float, ...] | None = None
    #: gains; None: Gains.from_bandwidth(m̂)
    gains: Callable[[Robot, np.ndarray, np.ndarray], Gains | None] = field(
        default=lambda robot, start, goal: None
    )
    #: simulated only for the cost section (the default gains do not suit it)
    cost_only: bool = False

    def task(self, robot: Robot, start: np.ndarray, goal: np.ndarray, **settings: Any) -> Task:
        """The arm's benchmark task for (start, goal) [rad], every scheme, in the paper's
        configuration (:meth:`Task.paper_defaults <timescale.experiment.Task.paper_defaults>`)
        with the arm's m̂ and gains; ``settings`` override (model, arrival, dt, ...)."""
        from timescale.experiment import ALL_SCHEMES, Task

        return Task.paper_defaults(
            robot,
            start,
            goal,
            schemes=ALL_SCHEMES,
            nominal_inertia=None
            if self.nominal_inertia is None
            else np.array(self.nominal_inertia),
            gains=self.gains(robot, start, goal),
            **settings,
        )


def _paper_robot() -> Robot:
    from timescale.studies import paper

    return paper.paper_robot()


def _paper_gains(robot: Robot, start: np.ndarray, goal: np.ndarray) -> Gains:
    from timescale.control import Gains

    return Gains.paper(robot.n)


def _load(name: str) -> Callable[[], Robot]:
    def load() -> Robot:
        from timescale.model.catalogue import load_robot

        return load_robot(name, geometry=False)

    return load


def _chain(n: int) -> Callable[[], Robot]:
    def load() -> Robot:
        return _serial_chain(n)

    return load


def _serial_chain(n: int) -> Robot:
    """The generated n-joint chain of :mod:`timescale.model.chain` (seed 0)."""
    from timescale.model.chain import serial_chain

    return serial_chain(n, seed=0)


def _uniform_gains(robot: Robot, start: np.ndarray, goal: np.ndarray) -> Gains:
    """k_p = μ ω², k_v = 2 μ ω on every joint, μ = min over the line of λ_min(M(q)), ω = 40 rad/s.

    The default m̂-based gains make a long chain's closed loop stiff: the largest eigenvalue of
    M⁻¹ K_v grows with the condition number of M (1e5–1e8 1/s for 20–50 joints), beyond what
    RK4 at dt = 1e-4 s integrates. With these gains it is at most 2ω, so the simulation of the
    cost section runs, though the chain then does not track the plan: it is only the load.
    """
    from timescale.control import Gains

    mu = min(
        float(np.linalg.eigvalsh(robot.mass_matrix(start + s * (goal - start))).min())
        for s in np.linspace(0.0, 1.0, 11)
    )
    omega = 40.0
    return Gains(np.full(robot.n, mu * omega**2), np.full(robot.n, 2.0 * mu * omega))


#: the paper's arm (Section 6, m̂ and gains of the paper), UR5 and Panda (default m̂ and gains)
ARMS: dict[str, BenchArm] = {
    "paper": BenchArm(
        "paper",
        _paper_robot,
        (
            ((0.0, 0.0), (math.pi / 4, math.pi / 4)),  # Section 6
            ((0.0, 0.0), (-1.0, 2.0)),
        ),
        nominal_inertia=(2.0, 0.1),
        gains=_paper_gains,
    ),
    "ur5": BenchArm(
        "ur5",
        _load("ur5"),
        (
            ((0.0,) * 6, (1.0, -1.0, 1.2, -0.8, 1.0, 1.0)),
            ((0.0,) * 6, (2.0, -1.0, 1.5, -1.0, 1.0, 0.5)),
        ),
    ),
    "panda": BenchArm(
        "panda",
        _load("panda"),
        (
            ((0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785), (0.5, -0.4, 0.3, -1.9, 0.4, 1.9, 1.2)),
            ((0.0, -0.5, 0.0, -2.0, 0.0, 1.5, 0.5), (1.5, 0.5, -1.0, -1.0, 1.0, 2.5, -1.0)),
        ),
    ),
}


def bench_arm(name: str) -> BenchArm:
    """The arm called ``name``: one of :data:`ARMS`, or ``chainN`` (a generated N-joint chain).

    Raises:
        SettingsError: an unknown name.
    """
    from timescale.studies.paper import ROBOT

    key = name.casefold()
    key = "paper" if key == ROBOT else key  # the paper's arm under either of its names
    if key in ARMS:
        return ARMS[key]
    if name.startswith("chain") and name[5:].isdigit() and int(name[5:]) >= 1:
        n = int(name[5:])
        motion = ((0.0,) * n, (0.3,) * n)
        return BenchArm(name, _chain(n), (motion,), gains=_uniform_gains, cost_only=True)
    raise SettingsError(
        "--robots", name, f"expected paper (or {ROBOT}), ur5, panda or chainN (N joints)"
    )


def _ratio(t: float | None, optimum: float | None) -> float | None:
    return None if t is None or optimum is None or optimum <= 0 else t / optimum


# ---- printing ---------------------------------------------------------------------------------
def _f(x: float | None, fmt: str, none: str = "-") -> str:
    return none if x is None else format(x, fmt)


def machine() -> dict[str, Any]:
    """Where the benchmark ran: CPU, cores, OS, Python and library versions."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass

    def version(dist: str) -> str | None:
        try:
            return metadata.version(dist)
        except metadata.PackageNotFoundError:
            return None

    from timescale import jit

    return {
        "cpu": cpu,
        "cores": os.cpu_count(),
        "platform": platform.platform(),
        "python": platform.python_version(),
        "pinocchio": version("pin"),
        "numpy": version("numpy"),
        "toppra": version("toppra"),
        "numba": version("numba"),
        "numba_used": jit.enabled(),  # False also where TIMESCALE_NUMBA=0 switched it off
        "timescale": version("timescale"),
    }


#: the optional parts the benchmark measures or uses, and the extra that installs each
OPTIONAL_PARTS = {
    "numba": ("fast", "a dependency: the compiled control laws and simulator loop"),
    "toppra": ("bench", "the planner's comparison with toppra"),
}


def missing_parts(m: dict[str, Any]) -> list[str]:
    """One phrase per optional part absent from :func:`machine`'s ``m`` (or switched off), with
    the command that installs it: what the benchmark's header names."""
    out = []
    for dist, (extra, what) in OPTIONAL_PARTS.items():
        if m.get(dist) is None:
            out.append(f"{dist} not installed ({what}: pip install 'timescale[{extra}]')")
        elif dist == "numba" and m.get("numba_used") is False:
            out.append(
                "numba switched off by TIMESCALE_NUMBA=0 (the same laws run as plain Python, slower)"
            )
    return out
