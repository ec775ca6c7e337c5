"""Robustness sweeps: every scheme and nominal model against a grid (or Monte Carlo) of model error.

A *cell* is one true arm and one sensing/control setting: a :class:`~timescale.model.perturb.Perturbation`
of the URDF arm (payload on the last body, mass/inertia scale, friction scale), sensor noise on
q [rad] and q̇ [rad/s], and a control rate [Hz] (or continuous). In every cell each nominal
model × scheme is simulated on the perturbed arm, while the controller keeps the *unperturbed*
URDF (m̂ and the plan from it; ĝ, M̂ of ``diagonal+gravity`` / ``full`` from it too). One row of
the tidy table per cell × scheme × model:

    peak_error [rad]         max over joints and time of |e_p| against the scheme's reference
    time_to_goal [s]         when the arm enters the goal band (goal_tol) for good (empty: never)
    optimum [s]              the exact-model time-optimal duration of the *perturbed* arm on the
                             same line (:func:`timescale.plan.optimum.time_optimal_line`)
    time_to_goal_ratio       time_to_goal / optimum (≥ 1 up to the goal band)
    torque_violation         the applied torque ever left [τ^min, τ^max] (a bug if true)
    saturated_fraction       largest fraction of samples any joint's command was clipped
    failure                  "" or why the cell failed (assumption (3) fails for the
                             perturbed arm, the simulation diverged)
    ok                       peak_error ≤ threshold and the goal reached and no failure

Rows are appended to the CSV as cells finish, so an interrupted sweep keeps what it computed;
running it again with the same settings skips the cells already in the file (``resume``).
The cells run in parallel: locally in a process pool by default, or on a Dask cluster
(``client=`` a :class:`distributed.Client`, or ``scheduler="tcp://..."``; dask.distributed is
the optional ``sweep`` extra and is imported only then).

    >>> spec = SweepSpec("paper", payload=(-0.5, 0.0, 0.5, 1.0), schemes=("time_scaling",))
    >>> result = run_sweep(spec, "sweep.csv")                    # doctest: +SKIP
    >>> tolerances(result.rows, "payload")                        # doctest: +SKIP
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import math
import os
import sys
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import asdict, dataclass, field, replace
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from timescale.exceptions import OutputError, SettingsError, TimescaleError

#: The result columns, in order (the CSV header).
COLUMNS = (
    "sweep_id",
    "cell_id",
    "robot",
    "model",
    "scheme",
    "sample",
    "payload",
    "mass_scale",
    "friction_scale",
    "noise_q",
    "noise_v",
    "rate",
    "peak_error",
    "peak_error_planned",
    "final_error",
    "time_to_goal",
    "optimum",
    "time_to_goal_ratio",
    "reached",
    "torque_violation",
    "saturated_fraction",
    "empty_fraction",
    "c_min",
    "failure",
    "ok",
    "seconds",
)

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


@dataclass
class SweepResult:
    """What :func:`run_sweep` returns: every row (old and new) and where they were written."""

    spec: SweepSpec
    rows: list[dict[str, Any]]
    path: Path | None
    computed: int = 0  #: cells computed by this call
    skipped: int = 0  #: cells found already in the file
    plot: Path | None = None
    extra: dict[str, Any] = field(default_factory=dict)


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
    from timescale.model.robot import load_robot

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
            Task(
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
    task = Task(
        robot=robot,
        start=_start(robot, start),
        goal=np.asarray(goal, dtype=float),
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


# ---- one cell -----------------------------------------------------------------------------------
def run_cell(spec: SweepSpec, cell: Cell) -> list[dict[str, Any]]:
    """Simulate every model × scheme of ``spec`` in ``cell``; one row each (see the module doc).

    Runs in a worker process (or a Dask worker): everything it needs is in its arguments.
    """
    from timescale.experiment import prepare, run
    from timescale.model.perturb import perturb

    robot, task = _nominal(spec)
    plan, m_hat, gains = prepare(task)
    plant = perturb(robot, cell.payload, cell.mass_scale, cell.friction_scale)
    optimum: float | None = None
    if spec.optimum:
        try:
            from timescale.plan.optimum import time_optimal_line

            optimum = time_optimal_line(plant, plan.path.start, plan.path.goal).duration
        except ImportError:  # the optimum module is optional
            optimum = None
        except TimescaleError:  # the perturbed arm cannot hold still on the path: no optimum
            optimum = None
    base = {
        "sweep_id": spec.sweep_id,
        "cell_id": cell.cell_id,
        "robot": robot.name if spec.robot != PAPER else PAPER,
        "sample": cell.sample,
        "payload": cell.payload,
        "mass_scale": _fmt_factor(cell.mass_scale),
        "friction_scale": _fmt_factor(cell.friction_scale),
        "noise_q": cell.noise_q,
        "noise_v": cell.noise_v,
        "rate": cell.rate,
        "optimum": optimum,
    }
    rows: list[dict[str, Any]] = []
    for model in spec.models:
        t_model = time.perf_counter()
        cell_task = replace(
            task,
            robot=plant,
            controller_robot=robot,
            nominal_inertia=m_hat,
            gains=gains,
            model=model,
            rate=cell.rate,
            measurement_noise=(cell.noise_q, cell.noise_v),
            seed=spec.seed,
            duration=task.duration,
            check_gravity=False,  # the true arm may violate (3): the simulation tells
        )
        try:
            report = run(cell_task)
            schemes: dict[str, Any] = report.summary["schemes"]
            error = ""
        except TimescaleError as exc:
            schemes = {}
            error = str(exc)
        for scheme in spec.schemes:
            row = dict(base, model=model, scheme=scheme)
            if scheme in schemes:
                m = schemes[scheme]
                ttg = m["time_to_goal"]
                peak = float(max(m["peak_error"]))
                row.update(
                    peak_error=peak,
                    peak_error_planned=max(m["peak_error_planned"]),
                    final_error=max(m["final_error"]),
                    time_to_goal=ttg,
                    time_to_goal_ratio=(
                        None if ttg is None or not optimum else ttg / optimum  # type: ignore[operator]
                    ),
                    reached=ttg is not None,
                    torque_violation=bool(m["torque_violation"]),
                    saturated_fraction=max(m["saturated_fraction"]),
                    empty_fraction=m["empty_interval_fraction"],
                    c_min=m.get("c_min"),
                    failure="",
                )
                row["ok"] = bool(ttg is not None and peak <= spec.threshold)
            else:
                row.update(reached=False, torque_violation=False, failure=error, ok=False)
            row["seconds"] = round((time.perf_counter() - t_model) / len(spec.schemes), 3)
            rows.append({k: row.get(k) for k in COLUMNS})
    return rows


def _fmt_factor(value: float | tuple[float, ...]) -> float | str:
    if isinstance(value, tuple):
        return ";".join(f"{v:.6g}" for v in value)
    return float(value)


# ---- the CSV -------------------------------------------------------------------------------------
def _cell_text(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else ""
    return str(value)


def _parse(key: str, text: str) -> Any:
    if key in ("sweep_id", "cell_id", "robot", "model", "scheme", "failure"):
        return text
    if key in ("reached", "torque_violation", "ok"):
        return text == "true"
    if key in ("mass_scale", "friction_scale") and ";" in text:
        return text
    if text == "":
        return None
    if key == "sample":
        return int(text)
    return float(text)


def read_rows(path: str | os.PathLike[str]) -> list[dict[str, Any]]:
    """The complete rows of a sweep CSV (a line cut short by an interruption is dropped)."""
    p = Path(path)
    if not p.is_file():
        return []
    with p.open(newline="", encoding="utf-8") as fh:
        text = fh.read()
    if not text.strip():
        return []
    if not text.endswith("\n"):  # the last line was being written when the sweep stopped
        text = text[: text.rfind("\n") + 1]
    reader = csv.reader(io.StringIO(text))
    try:
        header = next(reader)
    except StopIteration:
        return []
    if tuple(header) != COLUMNS:
        raise OutputError(str(p), "is not a sweep table of this version (other columns)")
    rows = []
    for rec in reader:
        if len(rec) != len(COLUMNS):
            continue
        try:
            rows.append({k: _parse(k, v) for k, v in zip(COLUMNS, rec, strict=True)})
        except ValueError:
            continue
    return rows


def _write_rows(fh: Any, rows: Iterable[dict[str, Any]]) -> None:
    w = csv.writer(fh, lineterminator="\n")
    for row in rows:
        w.writerow([_cell_text(row.get(k)) for k in COLUMNS])


def _start_file(path: Path, keep: list[dict[str, Any]]) -> None:
    """(Re)write ``path`` atomically with the header and the rows kept from a previous run."""
    from timescale.sim.result import atomic_write

    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow(COLUMNS)
    _write_rows(buf, keep)
    data = buf.getvalue().encode()
    atomic_write(path, lambda fh: fh.write(data))


# ---- running ---------------------------------------------------------------------------------------
def _bar(total: int) -> Callable[[int], None]:
    start = time.perf_counter()

    def show(done: int) -> None:
        frac = done / total if total else 1.0
        bar = "#" * int(30 * frac)
        eta = (time.perf_counter() - start) / done * (total - done) if done else 0.0
        sys.stderr.write(f"\r  sweep [{bar:30s}] {done}/{total} cells, ~{eta:.0f} s left ")
        if done >= total:
            sys.stderr.write("\n")
        sys.stderr.flush()

    return show


def _local(
    spec: SweepSpec, todo: list[Cell], workers: int | None
) -> Iterator[list[dict[str, Any]]]:
    if workers == 1 or len(todo) <= 1:
        for cell in todo:
            yield run_cell(spec, cell)
        return
    import multiprocessing
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

    ctx = multiprocessing.get_context("spawn" if sys.platform == "darwin" else "forkserver")
    n = workers or max(1, min(len(todo), os.cpu_count() or 1))
    pool = ProcessPoolExecutor(max_workers=n, mp_context=ctx)
    try:
        pending = {pool.submit(run_cell, spec, c) for c in todo}
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for f in done:
                yield f.result()
    finally:
        pool.shutdown(wait=False, cancel_futures=True)


def _dask(spec: SweepSpec, todo: list[Cell], client: Any) -> Iterator[list[dict[str, Any]]]:
    try:
        from distributed import as_completed
    except ImportError:  # pragma: no cover - depends on the optional extra
        raise SettingsError(
            "scheduler", "dask", "needs dask.distributed: pip install 'timescale[sweep]'"
        ) from None
    futures = client.map(run_cell, [spec] * len(todo), todo, pure=False)
    try:
        for fut in as_completed(futures):
            yield fut.result()
    finally:
        client.cancel(futures)


def connect(scheduler: str) -> Any:
    """A :class:`distributed.Client` of the running Dask cluster at ``scheduler`` (tcp://host:port)."""
    try:
        from distributed import Client
    except ImportError:
        raise SettingsError(
            "--scheduler", scheduler, "needs dask.distributed: pip install 'timescale[sweep]'"
        ) from None
    try:
        return Client(scheduler, timeout="10s")
    except (OSError, TimeoutError) as exc:
        raise SettingsError("--scheduler", scheduler, f"cannot connect ({exc})") from None


def run_sweep(
    spec: SweepSpec,
    out: str | os.PathLike[str] | None = None,
    *,
    workers: int | None = None,
    client: Any = None,
    scheduler: str | None = None,
    progress: bool | Callable[[int], None] | None = None,
    resume: bool = True,
    plot: str | os.PathLike[str] | None = None,
) -> SweepResult:
    """Run the cells of ``spec`` (those not already in ``out``) and return every row.

    Args:
        spec: the sweep.
        out: the CSV, appended to cell by cell (None: keep the rows in memory only).
        workers: local processes (default: one per CPU; 1 runs in this process).
        client: a ``distributed.Client`` to run the cells on (takes precedence).
        scheduler: the address of a Dask scheduler (``tcp://host:port``) to connect to.
        progress: True for a progress bar on stderr, or a callable(cells_done); default: a bar
            if stderr is a terminal.
        resume: keep the rows of ``spec`` already in ``out`` and skip their cells; False
            starts the file afresh.
        plot: also write :func:`plot_sweep` of the rows to this PNG.

    Raises:
        TimescaleError subclasses for bad settings (before anything is written),
        OutputError if ``out`` holds rows of another sweep or is not writable.
    """
    validate(spec)
    all_cells = cells(spec)
    path = None if out is None else Path(out)
    kept: list[dict[str, Any]] = []
    if path is not None:
        from timescale.sim.result import check_figure, check_writable

        check_writable(path)
        if plot is not None:
            check_figure(plot)
        if resume and path.exists():
            old = read_rows(path)
            foreign = {r["sweep_id"] for r in old} - {spec.sweep_id}
            if foreign:
                raise OutputError(
                    str(path),
                    "holds rows of a sweep with other fixed settings; "
                    "use another file or start afresh (--overwrite)",
                )
            wanted = {c.cell_id for c in all_cells}
            per_cell: dict[str, int] = {}
            for r in old:
                per_cell[r["cell_id"]] = per_cell.get(r["cell_id"], 0) + 1
            complete = {
                cid
                for cid, k in per_cell.items()
                if k == len(spec.schemes) * len(spec.models) and cid in wanted
            }
            kept = [r for r in old if r["cell_id"] in complete]
    done_ids = {r["cell_id"] for r in kept}
    todo = [c for c in all_cells if c.cell_id not in done_ids]
    if path is not None:
        _start_file(path, kept)
    show: Callable[[int], None] | None
    if progress is None:
        progress = sys.stderr.isatty()
    if progress is True:
        show = _bar(len(all_cells))
    elif callable(progress):
        show = progress
    else:
        show = None
    rows = list(kept)
    if show is not None:
        show(len(done_ids))
    own_client = None
    if client is None and scheduler is not None:
        client = own_client = connect(scheduler)
    try:
        stream = _dask(spec, todo, client) if client is not None else _local(spec, todo, workers)
        fh = None if path is None else path.open("a", newline="", encoding="utf-8")
        try:
            for k, cell_rows in enumerate(stream, start=1):
                rows.extend(cell_rows)
                if fh is not None:
                    _write_rows(fh, cell_rows)
                    fh.flush()
                    os.fsync(fh.fileno())
                if show is not None:
                    show(len(done_ids) + k)
        finally:
            if fh is not None:
                fh.close()
    finally:
        if own_client is not None:
            own_client.close()
    result = SweepResult(spec, rows, path, computed=len(todo), skipped=len(done_ids))
    if plot is not None:
        result.plot = plot_sweep(rows, plot, spec)
    return result


# ---- analysis ----------------------------------------------------------------------------------------
def _axis_value(row: dict[str, Any], axis: str) -> float | None:
    v = row.get(axis)
    if isinstance(v, str):  # a Monte Carlo per-joint factor list: its mean
        return float(np.mean([float(x) for x in v.split(";")]))
    if v is None:
        return math.inf if axis == "rate" else None
    return float(v)


def _others_nominal(row: dict[str, Any], axis: str) -> bool:
    """True if every axis but ``axis`` is at its nominal value in ``row``."""
    for k, v in AXES.items():
        if k == axis:
            continue
        if _axis_value(row, k) != v:
            return False
    return True


def tolerances(
    rows: Sequence[dict[str, Any]], axis: str
) -> dict[tuple[str, str], tuple[float, float] | None]:
    """Per (model, scheme): the widest interval [lo, hi] of ``axis`` around its nominal value
    in which every cell with the other axes at their nominal values is ``ok``.

    None if even the nominal cell fails (or is not in ``rows``). An end equal to the largest
    (smallest) value swept means "at least that much": the sweep did not find the limit.
    """
    if axis not in AXES:
        raise SettingsError("axis", axis, "expected one of " + ", ".join(AXES))
    nominal = AXES[axis]

    def at_nominal(r: dict[str, Any]) -> bool:
        return _others_nominal(r, axis)

    out: dict[tuple[str, str], tuple[float, float] | None] = {}
    keys = sorted({(r["model"], r["scheme"]) for r in rows})
    for key in keys:
        sel = [r for r in rows if (r["model"], r["scheme"]) == key and at_nominal(r)]
        ok_by_value: dict[float, bool] = {}
        for r in sel:
            x = _axis_value(r, axis)
            if x is None:
                continue
            ok_by_value[x] = ok_by_value.get(x, True) and bool(r["ok"])
        nom = float(nominal)
        if not ok_by_value.get(nom, False):
            out[key] = None
            continue
        xs = sorted(ok_by_value)
        i = xs.index(nom)
        lo = hi = i
        while lo > 0 and ok_by_value[xs[lo - 1]]:
            lo -= 1
        while hi < len(xs) - 1 and ok_by_value[xs[hi + 1]]:
            hi += 1
        out[key] = (xs[lo], xs[hi])
    return out


def varied_axes(rows: Sequence[dict[str, Any]]) -> list[str]:
    """The axes that take more than one value in ``rows``."""
    out = []
    for axis in AXES:
        values = {_axis_value(r, axis) for r in rows}
        if len(values) > 1:
            out.append(axis)
    return out


def format_tolerances(
    rows: Sequence[dict[str, Any]], threshold: float, goal_tol: float | None = None
) -> str:
    """A text table of :func:`tolerances` over every varied axis; the heading states the
    criterion: the peak-error ``threshold`` [rad] and the goal band ``goal_tol`` [rad or m]
    "reached" was judged by (when given)."""
    axes = varied_axes(rows) or ["payload"]
    reached = (
        "the goal reached"
        if goal_tol is None
        else f"the goal reached: within {goal_tol:g} rad of it for good (--goal-tol)"
    )
    lines = [
        f"tolerated model error (peak |e_p| <= {threshold:g} rad and {reached}; others at nominal):"
    ]
    keys = sorted({(r["model"], r["scheme"]) for r in rows})
    width = max((len(f"{m} / {s}") for m, s in keys), default=10)
    lines.append(f"  {'model / scheme':{width}s}  " + "  ".join(f"{a:>22s}" for a in axes))
    tol = {a: tolerances(rows, a) for a in axes}
    for key in keys:
        cells_txt = []
        for a in axes:
            t = tol[a].get(key)
            cells_txt.append(f"{'fails at nominal' if t is None else f'[{t[0]:g}, {t[1]:g}]':>22s}")
        lines.append(f"  {key[0] + ' / ' + key[1]:{width}s}  " + "  ".join(cells_txt))
    return "\n".join(lines)


#: what each axis sweeps, and its unit, for the figure's x axes
AXIS_LABELS = {
    "payload": "payload on the last link [× its mass]",
    "mass_scale": "mass and inertia of every link [× URDF]",
    "friction_scale": "viscous and Coulomb friction [× URDF]",
    "noise_q": "sensor noise on q, std [rad]",
    "noise_v": "sensor noise on q̇, std [rad/s]",
    "rate": "control rate [Hz]",
}
#: the schemes' colours (as in the paper figures) and the models' line styles and markers
_SCHEME_COLORS = {"tracking": "tab:red", "dahl_nielsen": "tab:blue", "time_scaling": "tab:green"}
_MODEL_STYLES = {
    "diagonal": ("-", "o"),
    "diagonal+gravity": ("--", "s"),
    "full": (":", "^"),
}


def _worst(at: Sequence[dict[str, Any]]) -> tuple[float, float, str]:
    """(worst peak error [rad], worst time-to-goal ratio, verdict) over the cells ``at`` one
    axis value: verdict "failed" if some run failed, "missed" if some never reached the goal
    band, else "" (the ratio is then the worst one)."""
    pe = [r["peak_error"] for r in at if r["peak_error"] is not None]
    rt = [r["time_to_goal_ratio"] for r in at if r["time_to_goal_ratio"] is not None]
    if any(r["failure"] for r in at):
        verdict = "failed"
    elif not all(r["reached"] for r in at):
        verdict = "missed"
    else:
        verdict = ""
    return (max(pe) if pe else math.nan, max(rt) if rt else math.nan, verdict)


def plot_sweep(
    rows: Sequence[dict[str, Any]], path: str | os.PathLike[str], spec: SweepSpec | None = None
) -> Path:
    """Write :func:`sweep_figure` of ``rows`` to ``path`` atomically, in the format of its
    extension (.png, .svg, .pdf, .jpg; another is refused before anything is drawn)."""
    from timescale.show.plots import save_figure
    from timescale.sim.result import figure_format

    figure_format(path)
    return save_figure(sweep_figure(rows, spec), path)


def sweep_figure(rows: Sequence[dict[str, Any]], spec: SweepSpec | None = None) -> Any:
    """Peak error and time-to-goal ratio against each varied axis, one line per model × scheme.

    Each point is the worst cell at that axis value (max over the other axes; for a sweep of
    ``design="axes"`` only the cells with the other axes nominal). Colour is the scheme, line
    style and marker the nominal model; the lines are spread sideways by a few per cent of the
    axis so that coinciding ones stay visible. The peak-error threshold and the optimum
    (ratio 1) are drawn and labelled; a value where some cell never reached the goal band, or
    failed, has no ratio: it is marked in a band above the ratios ("goal not reached",
    "failed"), never as a ratio. x axes say what they sweep, with its unit (:data:`AXIS_LABELS`);
    a continuous controller sits at the right end of the rate axis. Returns the matplotlib
    Figure (row 0: peak error, row 1: ratio; one column per axis).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    axes_names = varied_axes(rows) or ["payload"]
    threshold = spec.threshold if spec is not None else 0.01
    goal_tol = spec.goal_tol if spec is not None else None
    keys = sorted({(r["model"], r["scheme"]) for r in rows})
    fig, axs = plt.subplots(
        2,
        len(axes_names),
        figsize=(max(9.0, 5.2 * len(axes_names)), 8.0 + 0.1 * len(keys)),
        squeeze=False,
        layout="constrained",
    )
    styles: dict[tuple[str, str], dict[str, Any]] = {}
    for k, key in enumerate(keys):
        ls, marker = _MODEL_STYLES.get(key[0], ("-.", "D"))
        color = _SCHEME_COLORS.get(key[1], f"C{k}")
        styles[key] = {
            "color": color,
            "ls": ls,
            "marker": marker,
            "ms": 5,
            "lw": 1.3,
            "mfc": color if key[0] == "diagonal" else "white",
        }
    for j, axis in enumerate(axes_names):
        top, bottom = axs[0, j], axs[1, j]
        finite = [x for r in rows if (x := _axis_value(r, axis)) is not None and math.isfinite(x)]
        is_rate = axis == "rate"
        cont_x = (2.0 * max(finite) if finite else 1e4) if is_rate else None
        span = (max(finite) - min(finite)) if len(set(finite)) > 1 else 1.0
        marks: list[tuple[int, float, str]] = []  # (line, x, verdict) drawn in the band
        ratios_seen: list[float] = []
        for k, key in enumerate(keys):
            sel = [r for r in rows if (r["model"], r["scheme"]) == key]
            if spec is not None and spec.design == "axes":
                sel = [r for r in sel if _others_nominal(r, axis)]
            xs = sorted({x for r in sel if (x := _axis_value(r, axis)) is not None})
            if not is_rate:
                xs = [x for x in xs if math.isfinite(x)]
            if not xs:
                continue
            dodge = (k - (len(keys) - 1) / 2) * 0.006  # a fraction of the axis
            px, peak, ratio = [], [], []
            for x in xs:
                pe, rt, verdict = _worst([r for r in sel if _axis_value(r, axis) == x])
                xp = x if math.isfinite(x) else float(cont_x or 0.0)
                xp = xp * (1 + 4 * dodge) if is_rate else xp + dodge * span
                px.append(xp)
                peak.append(pe)
                ratio.append(math.nan if verdict else rt)
                if verdict:
                    marks.append((k, xp, verdict))
                elif math.isfinite(rt):
                    ratios_seen.append(rt)
            top.plot(px, peak, **styles[key])
            bottom.plot(px, ratio, **styles[key])
            failed = [x for x, pe in zip(px, peak, strict=True) if not math.isfinite(pe)]
            if failed:  # no peak error to draw: an X at the top edge
                top.plot(
                    failed,
                    [0.97] * len(failed),
                    "X",
                    color=styles[key]["color"],
                    ms=8,
                    transform=top.get_xaxis_transform(),
                    clip_on=False,
                )
        top.set_yscale("log")
        top.axhline(threshold, ls="--", color="k", lw=0.9)
        top.set_ylabel("peak tracking error max |e_p| [rad]")
        bottom.axhline(1.0, ls=":", color="k", lw=0.9)
        bottom.set_ylabel("time to goal / optimum [–]")
        # the band above the ratios: one row per line; a value with a cell that never reached
        # the goal band shows the line's marker there, a failed run an X
        lo, hi = min([1.0, *ratios_seen]), max([1.0, *ratios_seen])
        row_h = 0.07 * max(hi - lo, 0.05)
        band_lo = hi + 1.5 * row_h
        band_hi = band_lo + row_h * len(keys)
        bottom.axhspan(band_lo, band_hi, color="0.92", zorder=0, lw=0)
        for k, xp, verdict in marks:
            y = band_lo + (len(keys) - k - 0.5) * row_h
            st = styles[keys[k]]
            if verdict == "missed":
                bottom.plot(
                    [xp], [y], ls="", marker=st["marker"], color=st["color"], mfc=st["mfc"], ms=6
                )
            else:
                bottom.plot([xp], [y], ls="", marker="X", color=st["color"], ms=8)
        from matplotlib.ticker import MaxNLocator

        ticks = [t for t in MaxNLocator(5).tick_values(lo, hi) if lo - row_h <= t <= hi + row_h]
        bottom.set_yticks(
            [*ticks, (band_lo + band_hi) / 2], [f"{t:g}" for t in ticks] + ["goal not\nreached"]
        )
        bottom.set_ylim(lo - row_h, band_hi)
        for ax in (top, bottom):
            if is_rate:
                ax.set_xscale("log")
            ax.grid(True, which="both", alpha=0.3)
        if cont_x is not None:
            values = sorted(set(finite))
            for ax in (top, bottom):
                ax.set_xticks([*values, cont_x], [f"{x:g}" for x in values] + ["continuous"])
                ax.minorticks_off()
        label = AXIS_LABELS.get(axis, axis)
        if spec is not None and spec.monte_carlo and axis in ("mass_scale", "friction_scale"):
            label += " (mean of each draw)"
        bottom.set_xlabel(label)
    band = f"{goal_tol:g} rad band" if goal_tol is not None else "goal band"
    handles: list[Any] = [
        Line2D([], [], **styles[key], label=f"{key[1]} ({key[0]} model)") for key in keys
    ]
    handles += [
        Line2D([], [], ls="--", color="k", lw=0.9, label=f"threshold {threshold:g} rad (ok below)"),
        Line2D([], [], ls=":", color="k", lw=0.9, label="the perturbed arm's optimum (ratio 1)"),
        Line2D(
            [],
            [],
            ls="",
            marker="s",
            color="0.88",
            ms=10,
            label=f"grey band, one row per line: the line's marker where a cell never got\n"
            f"within the {band} for good, X where a run failed (the CSV says why)",
        ),
    ]
    fig.legend(handles=handles, loc="outside lower center", ncol=2, fontsize=8, frameon=False)
    robot = "" if spec is None else f" of {spec.robot}"
    fig.suptitle(
        f"Robustness sweep{robot} — the worst cell at each value; ok = peak error ≤ "
        f"{threshold:g} rad and within the {band} for good\n(the plant is perturbed, the "
        "controller keeps the URDF model; lines spread sideways a little so that coinciding "
        "ones stay visible)",
        fontsize=10,
    )
    return fig
