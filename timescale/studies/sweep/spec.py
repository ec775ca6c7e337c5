"""What a sweep runs: :class:`SweepSpec`, its :class:`Cell` s, their validation, and the
nominal arm and task every cell perturbs."""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, replace
from functools import lru_cache
from typing import Any

import numpy as np

from timescale.exceptions import SettingsError

#: The axes of model error a grid spans, with their nominal (no error) value; in the analysis
#: a continuous controller (rate None in a cell and empty in the CSV) counts as rate = inf Hz.
AXES: dict[str, float] = {
    "payload": 0.0,
    "mass_scale": 1.0,
    "friction_scale": 1.0,
    "noise_q": 0.0,
    "noise_v": 0.0,
    "rate": math.inf,
}

#: The paper's example as a sweep preset: robot, g, start, goal, m̂, gains, duration.
PAPER = "paper"


# ---- the specification ------------------------------------------------------------------------
@dataclass(frozen=True)
class SweepSpec:
    """What a sweep runs; SI units. Tuples of values span the grid (their Cartesian product).

    ``robot`` is a robot name, a URDF path, or ``"paper"`` (the Section 6 arm under g = 9.8,
    its start/goal, m̂ = (2.0, 0.1), the paper's gains and 1 s simulated, unless overridden).
    ``start`` None is the neutral pose; ``goal`` is required except for ``"paper"``.
    With ``monte_carlo`` = N > 0 the payload, mass and friction axes are not a grid but N random
    draws (payload uniform in [min, max] of ``payload``, each body's mass factor in
    [min, max] of ``mass_scale``, each joint's friction factor in [min, max] of
    ``friction_scale``), crossed with the noise and rate values. With ``design="axes"`` the
    grid is not a product: each axis is swept alone with the others at their nominal values
    (payload 0, factors 1, no noise, continuous control; :data:`AXES`), which is what
    :func:`tolerances` reads.
    """

    robot: str
    goal: tuple[float, ...] | None = None
    start: tuple[float, ...] | None = None
    schemes: tuple[str, ...] = ("tracking", "dahl_nielsen", "time_scaling")
    models: tuple[str, ...] = ("diagonal", "diagonal+gravity")
    payload: tuple[float, ...] = (0.0,)
    mass_scale: tuple[float, ...] = (1.0,)
    friction_scale: tuple[float, ...] = (1.0,)
    noise_q: tuple[float, ...] = (0.0,)
    noise_v: tuple[float, ...] = (0.0,)
    rate: tuple[float | None, ...] = (None,)
    monte_carlo: int = 0
    seed: int = 0
    dt: float = 1e-4
    duration: float | None = None
    goal_tol: float = 1e-3
    threshold: float = 0.01  #: peak-error bound [rad] of the ``ok`` column
    gravity: float | None = None  #: [m/s^2]; None: 9.81 (9.8 for "paper")
    nominal_inertia: tuple[float, ...] | None = None
    paper_gains: bool = False
    bandwidth: float | None = None  #: ω [rad/s] of Gains.from_bandwidth (None: its default 40)
    design: str = "grid"  #: "grid" (Cartesian product) or "axes" (one axis at a time)
    optimum: bool = True
    plant: str = "pinocchio"  #: the true arm's simulator (:mod:`timescale.sim.plant`)

    def fixed(self) -> dict[str, Any]:
        """The settings every cell shares (what ``sweep_id`` hashes)."""
        keys = ("robot", "goal", "start", "schemes", "models", "dt", "duration", "goal_tol")
        out = {k: getattr(self, k) for k in keys}
        out.update(
            threshold=self.threshold,
            gravity=self.gravity,
            nominal_inertia=self.nominal_inertia,
            paper_gains=self.paper_gains,
            bandwidth=self.bandwidth,
            optimum=self.optimum,
            plant=self.plant,
        )
        return out

    @property
    def sweep_id(self) -> str:
        """A short hash of :meth:`fixed`: rows of another sweep in the same file are refused."""
        return _digest(self.fixed())


@dataclass(frozen=True)
class Cell:
    """One true arm and one sensing/control setting of a sweep."""

    payload: float = 0.0
    mass_scale: float | tuple[float, ...] = 1.0
    friction_scale: float | tuple[float, ...] = 1.0
    noise_q: float = 0.0
    noise_v: float = 0.0
    rate: float | None = None
    sample: int = -1  #: Monte Carlo draw number, −1 on a grid

    @property
    def cell_id(self) -> str:
        """A short hash of the cell's values."""
        return _digest(asdict(self))


def _digest(obj: Any) -> str:
    return hashlib.sha1(json.dumps(obj, sort_keys=True, default=str).encode()).hexdigest()[:12]


# ---- building the cells -------------------------------------------------------------------------
def cells(spec: SweepSpec) -> list[Cell]:
    """The cells of ``spec``: the Cartesian grid, or Monte Carlo draws × noise × rate."""
    import itertools

    from timescale.model.perturb import random_perturbation

    tail = list(itertools.product(spec.noise_q, spec.noise_v, spec.rate))
    out: list[Cell] = []
    if spec.monte_carlo > 0:
        n = _nominal(spec)[0].n
        rng = np.random.default_rng(spec.seed)
        p_lo, p_hi = min(spec.payload), max(spec.payload)
        m_lo, m_hi = min(spec.mass_scale), max(spec.mass_scale)
        f_lo, f_hi = min(spec.friction_scale), max(spec.friction_scale)
        for k in range(spec.monte_carlo):
            draw = random_perturbation(n, rng, (p_lo, p_hi), 0.0, (f_lo, f_hi))
            masses = tuple(float(x) for x in rng.uniform(m_lo, m_hi, n))
            for nq, nv, rate in tail:
                out.append(Cell(draw.payload, masses, draw.friction_scale, nq, nv, rate, sample=k))
        return out
    if spec.design == "axes":
        seen: set[str] = set()
        for axis in AXES:
            for value in getattr(spec, axis):
                if value == AXES[axis] or (axis == "rate" and value is None):
                    value = None if axis == "rate" else AXES[axis]
                kw: dict[str, Any] = {axis: value if value is None else float(value)}
                cell = Cell(**kw)
                if cell.cell_id not in seen:
                    seen.add(cell.cell_id)
                    out.append(cell)
        return out
    for p, m, f in itertools.product(spec.payload, spec.mass_scale, spec.friction_scale):
        for nq, nv, rate in tail:
            out.append(Cell(float(p), float(m), float(f), float(nq), float(nv), rate))
    return out


def validate(spec: SweepSpec) -> None:
    """Check ``spec`` before any work (raises a :class:`TimescaleError` naming the problem)."""
    from timescale.experiment import ALL_SCHEMES, prepare
    from timescale.model.nominal import MODELS

    for s in spec.schemes:
        if s not in ALL_SCHEMES:
            raise SettingsError("scheme", s, "expected one of " + ", ".join(ALL_SCHEMES))
    for m in spec.models:
        if m not in MODELS:
            raise SettingsError("model", m, "expected one of " + ", ".join(MODELS))
    if not spec.schemes or not spec.models:
        raise SettingsError("schemes/models", (spec.schemes, spec.models), "give at least one")
    for name in ("payload", "mass_scale", "friction_scale", "noise_q", "noise_v", "rate"):
        values = getattr(spec, name)
        if not values:
            raise SettingsError(name, values, "give at least one value")
        for v in values:
            if v is None and name == "rate":
                continue
            if not (isinstance(v, int | float) and math.isfinite(v)):
                raise SettingsError(name, v, "values must be finite numbers")
    if any(p <= -1 for p in spec.payload):
        raise SettingsError("payload", min(spec.payload), "must be > -1 (fraction of the mass)")
    if any(m <= 0 for m in spec.mass_scale):
        raise SettingsError("mass_scale", min(spec.mass_scale), "factors must be positive")
    if any(f < 0 for f in spec.friction_scale):
        raise SettingsError("friction_scale", min(spec.friction_scale), "must be non-negative")
    for name in ("noise_q", "noise_v"):
        if any(v < 0 for v in getattr(spec, name)):
            raise SettingsError(name, min(getattr(spec, name)), "noise must be non-negative")
    if any(r is not None and r <= 0 for r in spec.rate):
        raise SettingsError("rate", spec.rate, "control rates must be positive [Hz]")
    if spec.design not in ("grid", "axes"):
        raise SettingsError("design", spec.design, "expected 'grid' or 'axes'")
    if spec.bandwidth is not None and not (math.isfinite(spec.bandwidth) and spec.bandwidth > 0):
        raise SettingsError("bandwidth", spec.bandwidth, "must be positive [rad/s]")
    if not (isinstance(spec.monte_carlo, int) and spec.monte_carlo >= 0):
        raise SettingsError("monte_carlo", spec.monte_carlo, "must be a non-negative integer")
    for name in ("dt", "goal_tol", "threshold"):
        v = getattr(spec, name)
        if not (math.isfinite(v) and v > 0):
            raise SettingsError(name, v, "must be positive")
    if spec.duration is not None and not (math.isfinite(spec.duration) and spec.duration > 0):
        raise SettingsError("duration", spec.duration, "must be positive")
    robot, task = _nominal(spec)
    plan = prepare(task)[0]  # start/goal, limits, assumption (3) on the nominal arm
    from timescale.experiment import check_plant

    for rate in spec.rate:  # the plant exists, is installed, and can run every control mode
        check_plant(replace(task, rate=rate))
    if spec.duration is not None and spec.duration < plan.duration:
        raise SettingsError(
            "duration",
            spec.duration,
            f"shorter than the planned motion t_f = {plan.duration:.4g} s",
        )


@lru_cache(maxsize=8)
def _load(robot: str, gravity: float) -> Any:
    from timescale.model.catalogue import load_robot

    return load_robot(robot, gravity=gravity, geometry=False)


def _nominal(spec: SweepSpec) -> tuple[Any, Any]:
    """(the unperturbed Robot, the Task on it with every scheme) of ``spec``."""
    from timescale.control import Gains
    from timescale.experiment import Task
    from timescale.studies import paper

    is_paper = spec.robot == PAPER
    gravity = spec.gravity if spec.gravity is not None else (paper.GRAVITY if is_paper else 9.81)
    robot = _load(paper.ROBOT if is_paper else spec.robot, float(gravity))
    goal = spec.goal if spec.goal is not None else (paper.GOAL if is_paper else None)
    if goal is None:
        raise SettingsError("goal", None, "give the goal configuration")
    start = spec.start if spec.start is not None else (paper.START if is_paper else None)
    m_hat = spec.nominal_inertia or (paper.NOMINAL_INERTIA if is_paper else None)
    gains = Gains.paper(robot.n) if (spec.paper_gains or is_paper) else None
    if spec.bandwidth is not None:
        from timescale.experiment import prepare

        m_nom = prepare(
            Task.paper_defaults(
                robot,
                _start(robot, start),
                np.asarray(goal, dtype=float),
                nominal_inertia=None if m_hat is None else np.asarray(m_hat),
            )
        )[1]
        gains = Gains.from_bandwidth(m_nom, spec.bandwidth)
    duration = (
        spec.duration if spec.duration is not None else (paper.DURATION if is_paper else None)
    )
    task = Task.paper_defaults(
        robot,
        _start(robot, start),
        np.asarray(goal, dtype=float),
        schemes=tuple(spec.schemes),
        nominal_inertia=None if m_hat is None else np.asarray(m_hat, dtype=float),
        gains=gains,
        dt=spec.dt,
        duration=duration,
        goal_tol=spec.goal_tol,
        plant=spec.plant,
    )
    return robot, task


def _start(robot: Any, start: Sequence[float] | None) -> np.ndarray:
    return np.asarray(robot.neutral() if start is None else start, dtype=float)
