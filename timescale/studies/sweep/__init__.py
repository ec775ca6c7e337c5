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
The cells that share a perturbed arm simulate together, every model × scheme × cell of them in
one lockstep batch (:func:`timescale.sim.batch.simulate_batch`); the batches run in parallel:
locally in a process pool by default, or on a Dask cluster
(``client=`` a :class:`distributed.Client`, or ``scheduler="tcp://..."``; dask.distributed is
the optional ``sweep`` extra and is imported only then).

    >>> spec = SweepSpec("paper", payload=(-0.5, 0.0, 0.5, 1.0), schemes=("time_scaling",))
    >>> result = run_sweep(spec, "sweep.csv")                    # doctest: +SKIP
    >>> tolerances(result.rows, "payload")                        # doctest: +SKIP
"""

from __future__ import annotations

from timescale.studies.sweep.analysis import format_tolerances, tolerances, varied_axes
from timescale.studies.sweep.plot import AXIS_LABELS, plot_sweep, sweep_figure
from timescale.studies.sweep.run import SweepResult, connect, run_cell, run_cells, run_sweep
from timescale.studies.sweep.spec import AXES, PAPER, Cell, SweepSpec, cells, validate
from timescale.studies.sweep.table import COLUMNS, read_rows

__all__ = [
    "AXES",
    "AXIS_LABELS",
    "COLUMNS",
    "PAPER",
    "Cell",
    "SweepResult",
    "SweepSpec",
    "cells",
    "connect",
    "format_tolerances",
    "plot_sweep",
    "read_rows",
    "run_cell",
    "run_cells",
    "run_sweep",
    "sweep_figure",
    "tolerances",
    "validate",
    "varied_axes",
]
