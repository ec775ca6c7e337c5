"""Robustness sweeps (timescale.studies.sweep) and model error (timescale.model.perturb).

- perturb: closed forms of the dynamics' linearity in the inertial parameters (g(q) and M(q)
  scale with a uniform mass factor; a payload adds its weight's torque), the nominal arm is
  left untouched, friction scales;
- the sweep: the nominal cell reproduces the paper's Section 6 numbers, a heavier arm's exact
  optimum is slower (physics), the table is tidy, an interrupted sweep keeps its cells and
  resumes without recomputing them, local processes and a Dask LocalCluster give the same rows
  as the in-process run, the CLI writes the CSV and the plot;
- tolerances(): hand-made rows with a known answer.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
import pytest

from timescale.cli import main
from timescale.model.catalogue import load_robot
from timescale.model.perturb import Perturbation, perturb
from timescale.model.robot import Robot
from timescale.studies.sweep import (
    COLUMNS,
    Cell,
    SweepSpec,
    cells,
    read_rows,
    run_sweep,
    tolerances,
)

#: a cheap sweep of the paper's arm: one scheme, one model, 5e-4 s steps, 1 s simulated
SMALL = SweepSpec(
    "paper",
    schemes=("time_scaling",),
    models=("diagonal",),
    payload=(0.0, 0.25),
    mass_scale=(1.0, 1.2),
    dt=5e-4,
)
#: Section 6.4: the time-scaling scheme's peak error on joint 1 (ours 0.0103 rad, tests/test_paper)
PAPER_TS_PEAK = 0.0103


@pytest.fixture(scope="module")
def paper_arm() -> Robot:
    return load_robot("two_link_direct_drive", gravity=9.8, geometry=False)


# ---- perturb --------------------------------------------------------------------------------
def test_uniform_mass_scale_scales_gravity_and_inertia(paper_arm: Robot) -> None:
    """g(q) and M(q) are linear in the masses and inertias: scaling every body by k scales both
    by k exactly; the nominal arm is not modified."""
    before = [paper_arm.model.inertias[j].mass for j in range(1, paper_arm.model.njoints)]
    heavy = perturb(paper_arm, mass_scale=1.3)
    q = np.array([0.7, -0.4])
    assert np.allclose(heavy.gravity_torque(q), 1.3 * paper_arm.gravity_torque(q), rtol=1e-12)
    assert np.allclose(heavy.mass_matrix(q), 1.3 * paper_arm.mass_matrix(q), rtol=1e-12)
    after = [paper_arm.model.inertias[j].mass for j in range(1, paper_arm.model.njoints)]
    assert before == after
    assert heavy.model is not paper_arm.model


def test_payload_adds_its_weight_at_the_centre_of_mass(paper_arm: Robot) -> None:
    """A payload Δm = p m_2 at link 2's centre of mass (lc2 = 0.048 m from joint 2, Table 1)
    adds Δm g lc2 sin(q1 + q2) to g_2 and the same plus Δm g l1 sin q1 to g_1 (Appendix)."""
    p, m2, l1, lc2, g = 0.5, 3.88, 0.45, 0.048, 9.8
    loaded = perturb(paper_arm, payload=p)
    q = np.array([0.6, 0.3])
    dm = p * m2
    extra2 = dm * g * lc2 * math.sin(q[0] + q[1])
    extra1 = extra2 + dm * g * l1 * math.sin(q[0])
    dg = loaded.gravity_torque(q) - paper_arm.gravity_torque(q)
    assert dg == pytest.approx([extra1, extra2], rel=1e-9)
    total = pin.computeTotalMass(loaded.model) - pin.computeTotalMass(paper_arm.model)
    assert total == pytest.approx(dm, rel=1e-12)


def test_negative_payload_lightens_and_friction_scales(paper_arm: Robot) -> None:
    """payload −0.5 halves link 2 (mass and rotational inertia); friction ×0 removes it."""
    light = perturb(paper_arm, payload=-0.5, friction_scale=0.0)
    assert light.model.inertias[2].mass == pytest.approx(0.5 * 3.88)
    assert np.allclose(light.model.inertias[2].inertia, 0.5 * paper_arm.model.inertias[2].inertia)
    assert np.all(light.viscous == 0) and np.all(light.coulomb == 0)
    assert np.allclose(paper_arm.coulomb, [7.5, 1.7])
    assert Perturbation().is_identity and not Perturbation(payload=0.1).is_identity


@pytest.mark.parametrize(
    "kw",
    [{"payload": -1.0}, {"payload": math.nan}, {"mass_scale": 0.0}, {"friction_scale": -0.1}],
    ids=lambda kw: next(iter(kw)),
)
def test_perturb_rejects_unphysical_errors(paper_arm: Robot, kw: dict[str, Any]) -> None:
    """No body may lose all its mass; factors must be positive (mass) or non-negative (friction)."""
    from timescale.exceptions import SettingsError

    with pytest.raises(SettingsError):
        perturb(paper_arm, **kw)


# ---- the sweep --------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def small_rows(tmp_path_factory: pytest.TempPathFactory) -> list[dict[str, Any]]:
    out = tmp_path_factory.mktemp("sweep") / "small.csv"
    return run_sweep(SMALL, out, workers=1, progress=False).rows


def _cell(rows: list[dict[str, Any]], payload: float, mass: float) -> dict[str, Any]:
    (row,) = [r for r in rows if r["payload"] == payload and r["mass_scale"] == mass]
    return row


def test_sweep_table_is_tidy_and_the_nominal_cell_is_the_paper(
    small_rows: list[dict[str, Any]],
) -> None:
    """One row per cell × model × scheme with every column; the unperturbed cell is the paper's
    Section 6 run: peak error 0.0103 rad, the goal reached, no torque violation."""
    assert len(small_rows) == 4
    assert all(set(r) == set(COLUMNS) for r in small_rows)
    nominal = _cell(small_rows, 0.0, 1.0)
    assert nominal["peak_error"] == pytest.approx(PAPER_TS_PEAK, rel=0.03)
    assert nominal["torque_violation"] is False
    assert nominal["failure"] == ""
    assert nominal["ok"] == (nominal["reached"] and nominal["peak_error"] <= 0.01)


def test_heavier_true_arm_has_a_slower_exact_optimum(small_rows: list[dict[str, Any]]) -> None:
    """Physics: under the same torque limits a heavier arm cannot traverse the line faster, so
    the exact-model optimum of the perturbed (true) arm grows with payload and mass."""
    nominal = _cell(small_rows, 0.0, 1.0)["optimum"]
    assert nominal is not None and nominal > 0
    assert _cell(small_rows, 0.25, 1.0)["optimum"] > nominal
    assert _cell(small_rows, 0.0, 1.2)["optimum"] > nominal
    for r in small_rows:
        if r["time_to_goal"] is not None:
            assert r["time_to_goal_ratio"] == pytest.approx(r["time_to_goal"] / r["optimum"])


def test_interrupted_sweep_keeps_its_cells_and_resumes(tmp_path: Path) -> None:
    """A sweep stopped after its first cell (Ctrl-C) leaves that cell's rows in the CSV; a cut
    last line is dropped; running it again computes only the missing cells and the table ends
    up with every cell exactly once."""
    out = tmp_path / "sweep.csv"
    calls: list[int] = []

    def interrupt(done: int) -> None:
        calls.append(done)
        if done == 1:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_sweep(SMALL, out, workers=1, progress=interrupt)
    kept = read_rows(out)
    assert len(kept) == 1
    with out.open("a") as fh:  # a row cut short by the interruption
        fh.write(kept[0]["sweep_id"] + "," + kept[0]["cell_id"] + ",paper,diag")
    again = run_sweep(SMALL, out, workers=1, progress=False)
    assert (again.skipped, again.computed) == (1, 3)
    rows = read_rows(out)
    assert sorted(r["cell_id"] for r in rows) == sorted(c.cell_id for c in cells(SMALL))
    third = run_sweep(SMALL, out, workers=1, progress=False)
    assert (third.skipped, third.computed) == (4, 0)
    with out.open(newline="") as fh:
        assert sum(1 for _ in csv.reader(fh)) == 1 + 4


def _numbers(rows: list[dict[str, Any]]) -> dict[str, tuple[Any, ...]]:
    keys = ("peak_error", "time_to_goal", "optimum", "reached", "ok")
    return {r["cell_id"]: tuple(r[k] for k in keys) for r in rows}


def test_process_pool_gives_the_rows_of_the_in_process_run(
    small_rows: list[dict[str, Any]], tmp_path: Path
) -> None:
    """Two local worker processes compute exactly the numbers of the in-process run."""
    rows = run_sweep(SMALL, tmp_path / "pool.csv", workers=2, progress=False).rows
    assert _numbers(rows) == _numbers(small_rows)


def test_dask_local_cluster_gives_the_same_rows(
    small_rows: list[dict[str, Any]], tmp_path: Path
) -> None:
    """On a dask.distributed LocalCluster, through its address (what --scheduler takes), the
    sweep computes the same rows as in process."""
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, dashboard_address=None, processes=True
    ) as cluster:
        result = run_sweep(
            SMALL, tmp_path / "dask.csv", scheduler=cluster.scheduler_address, progress=False
        )
        assert _numbers(result.rows) == _numbers(small_rows)
        with distributed.Client(cluster) as client:  # the API's client= path
            again = run_sweep(SMALL, None, client=client, progress=False)
        assert _numbers(again.rows) == _numbers(small_rows)


def test_cli_sweep_writes_the_table_and_the_plot(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """``timescale sweep`` exits 0, writes one CSV row per cell × model × scheme, a PNG, and
    prints the tolerance table."""
    out, png = tmp_path / "s.csv", tmp_path / "s.png"
    argv = ["sweep", "paper", "--scheme", "time_scaling", "--model", "diagonal"]
    argv += ["--payload", "0:0.25:2", "--dt", "5e-4", "--workers", "1", "--no-optimum"]
    argv += ["--out", str(out), "--plot", str(png)]
    assert main(argv) == 0
    text = capsys.readouterr().out
    assert "tolerated model error" in text and "time_scaling" in text
    assert len(read_rows(out)) == 2
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_monte_carlo_cells_are_reproducible_and_in_range() -> None:
    """N draws × the noise/rate values; the same seed gives the same cells; every per-body
    factor lies in [min, max] of its axis."""
    spec = SweepSpec(
        "paper",
        payload=(-0.5, 1.0),
        mass_scale=(0.7, 1.3),
        friction_scale=(0.0, 2.0),
        noise_q=(0.0, 1e-4),
        monte_carlo=5,
        seed=3,
    )
    first, second = cells(spec), cells(spec)
    assert len(first) == 10
    assert [c.cell_id for c in first] == [c.cell_id for c in second]
    for c in first:
        assert -0.5 <= c.payload <= 1.0
        assert isinstance(c.mass_scale, tuple) and all(0.7 <= m <= 1.3 for m in c.mass_scale)
        assert isinstance(c.friction_scale, tuple)
        assert all(0.0 <= f <= 2.0 for f in c.friction_scale)


def test_axes_design_sweeps_one_axis_at_a_time() -> None:
    """design="axes": each value of each axis with the others nominal, the nominal cell once."""
    spec = SweepSpec("paper", payload=(-0.5, 0.0, 0.5), mass_scale=(0.8, 1.0), design="axes")
    got = {(c.payload, c.mass_scale) for c in cells(spec)}
    assert got == {(-0.5, 1.0), (0.0, 1.0), (0.5, 1.0), (0.0, 0.8)}
    assert Cell().cell_id in {c.cell_id for c in cells(spec)}


def test_tolerances_read_the_widest_passing_interval_around_nominal() -> None:
    """Hand-made rows: a scheme that passes at payload −0.5…0.5 but not at 1.0 tolerates
    [−0.5, 0.5]; one that fails at nominal tolerates nothing (None); one that passes down to
    1 kHz but not at 500 Hz tolerates rates [1000, inf] (inf: continuous)."""

    def row(scheme: str, payload: float, ok: bool) -> dict[str, Any]:
        base: dict[str, Any] = {k: None for k in COLUMNS}
        base.update(
            model="diagonal",
            scheme=scheme,
            payload=payload,
            mass_scale=1.0,
            friction_scale=1.0,
            noise_q=0.0,
            noise_v=0.0,
            rate=None,
            ok=ok,
        )
        return base

    rows = [row("a", p, p <= 0.5) for p in (-0.5, 0.0, 0.5, 1.0)]
    rows += [row("b", p, p != 0.0) for p in (-0.5, 0.0, 0.5)]
    rows += [row("c", p, p != -0.25) for p in (-0.5, -0.25, 0.0, 1.0)]
    tol = tolerances(rows, "payload")
    assert tol[("diagonal", "a")] == (-0.5, 0.5)
    assert tol[("diagonal", "b")] is None
    assert tol[("diagonal", "c")] == (0.0, 1.0)
    # the control rate: continuous (None) is the nominal, read as inf Hz
    rated = [row("d", 0.0, True)]
    for hz, ok in ((2000.0, True), (1000.0, True), (500.0, False)):
        rated.append(dict(row("d", 0.0, ok), rate=hz))
    assert tolerances(rated, "rate")[("diagonal", "d")] == (1000.0, math.inf)
