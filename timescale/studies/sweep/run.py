"""Running a sweep: one cell, a batch of cells on one perturbed arm, and the back ends (this
process, a local process pool, a Dask cluster) that stream their rows into the table."""

from __future__ import annotations

import math
import os
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from timescale.exceptions import OutputError, SettingsError, TimescaleError
from timescale.studies.sweep.spec import PAPER, Cell, SweepSpec, _nominal, cells, validate
from timescale.studies.sweep.table import COLUMNS, _fmt_factor, _start_file, _write_rows, read_rows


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


# ---- cells -------------------------------------------------------------------------------------
#: at most this many cells go into one lockstep batch (a task of the back ends)
BATCH_CELLS = 16


def run_cell(spec: SweepSpec, cell: Cell) -> list[dict[str, Any]]:
    """Simulate every model × scheme of ``spec`` in ``cell``; one row each (see the module doc).

    Runs in a worker process (or a Dask worker): everything it needs is in its arguments.
    """
    return run_cells(spec, [cell])[0]


def run_cells(spec: SweepSpec, todo: list[Cell], batch: bool = True) -> list[list[dict[str, Any]]]:
    """The rows of every cell of ``todo`` (a list of rows per cell, in order).

    Cells on the same perturbed arm (payload, mass and friction factors) simulate together:
    every model × scheme × cell of such a group in one lockstep batch
    (:func:`timescale.experiment.run_batch`, bit for bit the runs :func:`run_cell` would make
    one by one); ``batch=False`` runs them one by one.
    """
    from timescale.experiment import prepare, run, run_batch
    from timescale.model.perturb import perturb

    robot, task = _nominal(spec)
    plan, m_hat, gains = prepare(task)
    plants: dict[str, Any] = {}
    optima: dict[str, float | None] = {}
    jobs: list[tuple[int, str, Any]] = []  # (cell index, model, Task)
    for c, cell in enumerate(todo):
        key = _arm_key(cell)
        if key not in plants:
            plants[key] = perturb(robot, cell.payload, cell.mass_scale, cell.friction_scale)
            optima[key] = _optimum(spec, plants[key], plan) if spec.optimum else None
        for model in spec.models:
            cell_task = replace(
                task,
                robot=plants[key],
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
            jobs.append((c, model, cell_task))
    t0 = time.perf_counter()
    if batch:
        reports: list[Any] = run_batch([j[2] for j in jobs])
    else:
        reports = []
        for j in jobs:
            try:
                reports.append(run(j[2]))
            except TimescaleError as exc:
                reports.append(exc)
    seconds = (time.perf_counter() - t0) / max(1, len(jobs) * len(spec.schemes))
    out: list[list[dict[str, Any]]] = [[] for _ in todo]
    for (c, model, _), report in zip(jobs, reports, strict=True):
        cell = todo[c]
        out[c].extend(_rows(spec, cell, robot, model, report, optima[_arm_key(cell)], seconds))
    return out


def _arm_key(cell: Cell) -> str:
    return repr((cell.payload, cell.mass_scale, cell.friction_scale))


def _optimum(spec: SweepSpec, plant: Any, plan: Any) -> float | None:
    """The exact-model time optimum of the perturbed arm on the line (None: none exists)."""
    try:
        from timescale.plan.optimum import time_optimal_line

        return time_optimal_line(plant, plan.path.start, plan.path.goal).duration
    except ImportError:  # the optimum module is optional
        return None
    except TimescaleError:  # the perturbed arm cannot hold still on the path: no optimum
        return None


def _rows(
    spec: SweepSpec,
    cell: Cell,
    robot: Any,
    model: str,
    report: Any,
    optimum: float | None,
    seconds: float,
) -> list[dict[str, Any]]:
    """The rows of one cell × model: one per scheme (a failed run: its error in ``failure``)."""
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
    if isinstance(report, TimescaleError):
        schemes: dict[str, Any] = {}
        error = str(report)
    else:
        schemes = report.summary["schemes"]
        error = ""
    rows = []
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
        row["seconds"] = round(seconds, 3)
        rows.append({k: row.get(k) for k in COLUMNS})
    return rows


def batches(todo: list[Cell], workers: int = 1, size: int = BATCH_CELLS) -> list[list[Cell]]:
    """``todo`` as the tasks of the back ends: cells grouped by perturbed arm, each group cut
    into pieces of at most ``size`` cells, and into at least ``workers`` pieces overall where
    there are cells enough (so every worker has one)."""
    groups: dict[str, list[Cell]] = {}
    for cell in todo:
        groups.setdefault(_arm_key(cell), []).append(cell)
    count = sum(math.ceil(len(g) / size) for g in groups.values())
    if count < workers:
        size = max(1, math.ceil(len(todo) / workers))
    out: list[list[Cell]] = []
    for g in groups.values():
        out.extend(g[i : i + size] for i in range(0, len(g), size))
    return out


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
) -> Iterator[list[list[dict[str, Any]]]]:
    """Batches of cells in this process (``workers=1``) or a local process pool."""
    n = workers or max(1, min(len(todo), os.cpu_count() or 1))
    if n == 1 or len(todo) <= 1:
        for piece in batches(todo):
            yield run_cells(spec, piece)
        return
    import multiprocessing
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

    ctx = multiprocessing.get_context("spawn" if sys.platform == "darwin" else "forkserver")
    pool = ProcessPoolExecutor(max_workers=n, mp_context=ctx)
    try:
        pending = {pool.submit(run_cells, spec, piece) for piece in batches(todo, n)}
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for f in done:
                yield f.result()
    finally:
        pool.shutdown(wait=False, cancel_futures=True)


def _dask(spec: SweepSpec, todo: list[Cell], client: Any) -> Iterator[list[list[dict[str, Any]]]]:
    """Batches of cells on a Dask cluster, one task each."""
    try:
        from distributed import as_completed
    except ImportError:  # pragma: no cover - depends on the optional extra
        raise SettingsError(
            "scheduler", "dask", "needs dask.distributed: pip install 'timescale[sweep]'"
        ) from None
    try:
        workers = max(1, len(client.scheduler_info().get("workers", {})))
    except (AttributeError, OSError, TypeError):
        workers = 1
    pieces = batches(todo, 2 * workers)
    futures = client.map(run_cells, [spec] * len(pieces), pieces, pure=False)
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
            k = 0
            for piece in stream:
                for cell_rows in piece:
                    rows.extend(cell_rows)
                    if fh is not None:
                        _write_rows(fh, cell_rows)
                k += len(piece)
                if fh is not None:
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
        from timescale.studies.sweep.plot import plot_sweep

        result.plot = plot_sweep(rows, plot, spec)
    return result
