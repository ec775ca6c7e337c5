"""Tests of the lockstep batch (timescale.sim.batch.simulate_batch, experiment.run_batch) and of
the sweep's batched cells: each batched run against the same run made alone by simulate()."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np
import pytest

from timescale import jit
from timescale.control import SCHEMES, Controller
from timescale.exceptions import SettingsError
from timescale.experiment import Task, make_controller, prepare, run, run_batch
from timescale.model.robot import Robot
from timescale.sim.batch import simulate_batch
from timescale.sim.result import SimulationResult
from timescale.sim.simulator import simulate
from timescale.studies import bench

pytestmark = pytest.mark.skipif(not jit.enabled(), reason="Numba is not installed")

FIELDS = ("t", "q", "v", "tau", "tau_cmd", "path_parameter", "scale", "empty")


def _mixed(robot: Robot, name: str, count: int) -> list[Callable[[], Controller]]:
    """Makers of ``count`` controllers on ``robot``: every scheme, goals along the bench motion,
    the three nominal models."""
    spec = bench.bench_arm(name)
    start, goal = (np.array(x) for x in spec.motions[0])
    m_hat = None if spec.nominal_inertia is None else np.array(spec.nominal_inertia)
    makers = []
    models = ("diagonal", "full", "diagonal", "diagonal+gravity")
    for i in range(count):
        g = start + (goal - start) * (0.55 + 0.45 * i / max(1, count - 1))
        model = models[i % len(models)]
        task = Task(
            robot,
            start,
            g,
            nominal_inertia=m_hat,
            gains=spec.gains(robot, start, g),
            arrival=None,
            dt=1e-4,
            model=model,
        )
        plan, m, gains = prepare(task)
        scheme = list(SCHEMES)[i % 3]
        makers.append(
            lambda s=scheme, p=plan, m=m, gn=gains, md=model: make_controller(
                s, p, gn, m, robot, md
            )
        )
    return makers


def _same(a: SimulationResult, b: SimulationResult, tol: float = 0.0) -> None:
    for field in FIELDS:
        x, y = np.asarray(getattr(a, field)), np.asarray(getattr(b, field))
        assert x.shape == y.shape, field
        if tol == 0.0 or x.dtype == bool:
            np.testing.assert_array_equal(x, y, err_msg=field)
        else:
            scale = max(1.0, float(np.nanmax(np.abs(y))))
            assert np.nanmax(np.abs(x - y)) <= tol * scale, field


#: the rates of the ten mixed runs: column i at RATES[(i + i // 3) % 3], so that with scheme
#: i % 3 every scheme runs at every rate (and each lockstep group holds all three schemes)
RATES = (None, 1000.0, 500.0)


@pytest.mark.parametrize("name", ["paper", "ur5"])
def test_loop_batch_equals_single_runs_bit_for_bit(name: str, arm: Callable[[str], Robot]) -> None:
    """Ten runs in lockstep (every scheme and nominal model, different goals, noise on some,
    seeds; every scheme continuous, at 1 kHz and at 500 Hz, three lockstep groups of three or
    four) with the loop backend: each equals simulate() of the same controller alone, bit for
    bit — on the paper's arm with its stick–slip friction events too. (One mixed batch covers
    what an all-continuous and an all-1 kHz batch did: the groups run apart.)"""
    robot = bench.bench_arm(name).load() if name == "paper" else arm(name)
    makers = _mixed(robot, name, 10)
    rates = [RATES[(i + i // 3) % 3] for i in range(10)]
    schemes = [list(SCHEMES)[i % 3] for i in range(10)]
    assert {(r, s) for r, s in zip(rates, schemes, strict=True)} == {
        (r, s) for r in RATES for s in SCHEMES
    }
    noise = [(1e-4, 1e-3) if i % 4 == 0 else (0.0, 0.0) for i in range(10)]
    batch = simulate_batch(
        robot,
        [mk() for mk in makers],
        0.25,
        rate=rates,
        measurement_noise=noise,
        seed=list(range(10)),
        backend="loop",
    )
    for i, mk in enumerate(makers):
        alone = simulate(robot, mk(), 0.25, rate=rates[i], measurement_noise=noise[i], seed=i)
        assert isinstance(batch[i], SimulationResult)
        assert batch[i].scheme == schemes[i]  # type: ignore[union-attr]
        _same(batch[i], alone)  # type: ignore[arg-type]


def test_pool_batch_equals_single_runs_to_rounding(arm: Callable[[str], Robot]) -> None:
    """The pool backend (Pinocchio's abaInParallel, WORLD convention): 16 UR5 runs equal their
    single runs to 1e-12 in q, q̇, σ and c; torques to 1e-9 of their scale (the k_p = m̂ ω² gains
    multiply the rounding difference)."""
    robot = arm("ur5")
    makers = _mixed(robot, "ur5", 16)
    batch = simulate_batch(robot, [mk() for mk in makers], 0.25, backend="pool")
    for i, mk in enumerate(makers):
        alone = simulate(robot, mk(), 0.25)
        b = batch[i]
        assert isinstance(b, SimulationResult)
        for field in ("q", "v", "path_parameter"):
            np.testing.assert_allclose(getattr(b, field), getattr(alone, field), rtol=0, atol=1e-12)
        scale = float(np.max(np.abs(alone.tau)))
        assert np.max(np.abs(b.tau - alone.tau)) <= 1e-9 * scale


def test_run_batch_equals_run_with_the_default_step(arm: Callable[[str], Robot]) -> None:
    """experiment.run_batch: each report is the one run() gives, summary included, on tasks
    whose step the defaults choose: finger_edu's placeholder limits give a motion of 2.4 ms,
    for which the step rule picks dt = t_f / 500 ≈ 4.8e-6 s where run_batch once picked its
    own 1e-4 s. Continuous, 1 kHz (the step shrunk to whole periods, the one the summary
    reports), noisy and diagonal+gravity tasks; a task with bad settings gets its error in its
    place. (4 ms runs: the lockstep loop itself is compared bit for bit with single runs
    over longer motions by the tests above and below; this one checks run_batch's setup and
    reports.)"""
    from timescale.experiment import DEFAULT_DT

    robot = arm("finger_edu")
    base = Task(robot, np.zeros(3), np.array([0.3, 0.2, 0.1]), schemes=tuple(SCHEMES))
    base = dataclasses.replace(base, duration=0.004)
    tasks = [
        base,
        dataclasses.replace(base, rate=1000.0),
        dataclasses.replace(base, measurement_noise=(1e-5, 1e-4), seed=4),
        dataclasses.replace(base, model="diagonal", rate=20000.0),
        dataclasses.replace(base, duration=0.001),  # shorter than t_f: refused
    ]
    reports = run_batch(tasks, backend="loop")
    assert isinstance(reports[-1], SettingsError)
    for task, rep in zip(tasks[:-1], reports[:-1], strict=True):
        alone = run(task)
        assert not isinstance(rep, Exception)
        assert rep.summary == alone.summary
        for scheme, res in alone.results.items():
            _same(rep.results[scheme], res)
            assert res.dt == rep.summary["dt"] < DEFAULT_DT / 10  # the step each run took
    assert reports[0].summary["dt"] == pytest.approx(2.38e-3 / 500, rel=0.01)  # type: ignore[union-attr]


def test_batch_settings_are_checked(
    paper_controller: Callable[[str], Controller], paper_robot: Robot
) -> None:
    """A bad backend, thread count or per-run list length raises SettingsError naming it; the
    same controller twice is refused; so is a bad start, rate or step of any one run."""
    a, b = paper_controller("tracking"), paper_controller("time_scaling")
    for kw, name in (
        ({"backend": "gpu"}, "backend"),
        ({"threads": 0}, "threads"),
        ({"rate": [None]}, "rate"),
        ({"seed": [1, 2, 3]}, "seed"),
    ):
        with pytest.raises(SettingsError, match=name):
            simulate_batch(paper_robot, [a, b], 0.1, **kw)  # type: ignore[arg-type]
    with pytest.raises(SettingsError, match="controllers"):
        simulate_batch(paper_robot, [a, a], 0.1)
    # a run's own settings, checked for every column before any runs (simulate()'s checks)
    for kw, name in (
        ({"q0": [np.zeros(3), np.zeros(3)]}, "q0"),
        ({"v0": np.array([0.0, np.nan])}, "v0"),
        ({"rate": [1000.0, -1.0]}, "rate"),
        ({"dt": 0.0}, "dt"),
    ):
        with pytest.raises(SettingsError, match=name):
            simulate_batch(paper_robot, [a, b], 0.1, **kw)  # type: ignore[arg-type]


def test_sweep_batches_equal_cells_run_one_by_one() -> None:
    """The sweep's batched cells (cells on one perturbed arm in one lockstep batch) give the
    rows of the cells run one by one, but for the timing column: two arms (payloads), each a
    batch of noisy and clean, continuous and 1 kHz cells. (One nominal model: batches that mix
    the models are compared with single runs bit for bit above.)"""
    from timescale.studies.sweep import SweepSpec, cells, run_cells

    spec = SweepSpec(
        "paper",
        payload=(0.0, 0.5),
        noise_q=(0.0, 1e-4),
        rate=(None, 1000.0),
        models=("diagonal+gravity",),
        duration=0.45,
        optimum=False,
    )
    todo = cells(spec)
    batched = run_cells(spec, todo)
    alone = run_cells(spec, todo, batch=False)
    for rows_b, rows_a in zip(batched, alone, strict=True):
        for rb, ra in zip(rows_b, rows_a, strict=True):
            assert {k: v for k, v in rb.items() if k != "seconds"} == {
                k: v for k, v in ra.items() if k != "seconds"
            }


def test_batch_with_a_binding_velocity_limit_equals_single_runs(paper_robot: Robot) -> None:
    """The paper's arm under 2 rad/s velocity limits (a bang–coast–bang plan whose velocity
    bound acts on time scaling's reference as c recovers): eight time-scaling runs in lockstep,
    goals along the line, continuous control, equal their single runs bit for bit (the steps
    across the plan's s̈ jumps are taken by the plant, split where the bound acted, in both), and
    their references stay within the limits."""
    from timescale.plan.limits import Limits

    robot = paper_robot
    start = np.zeros(2)
    limits = Limits(robot.torque_min, robot.torque_max, np.full(2, 2.0), np.full(2, np.inf))
    makers = []
    for i in range(8):
        goal = np.full(2, np.pi / 4) * (0.7 + 0.3 * i / 7)
        task = Task.paper_defaults(robot, start, goal, velocity_max=2.0)
        plan, m, gains = prepare(task)
        assert plan.t_coast > 0
        makers.append(
            lambda p=plan, m=m, gn=gains: make_controller(
                "time_scaling", p, gn, m, robot, "diagonal", limits=limits
            )
        )
    ctrls = [mk() for mk in makers]
    batch = simulate_batch(robot, ctrls, 0.6, backend="loop")
    assert sum(c.velocity_clips for c in ctrls) > 0  # the bound acted
    for i, mk in enumerate(makers):
        alone = simulate(robot, mk(), 0.6)
        assert isinstance(batch[i], SimulationResult)
        _same(batch[i], alone)  # type: ignore[arg-type]
        ratio = alone.velocity_ratios()[1]
        assert ratio is not None and ratio <= 1 + 1e-9


@pytest.mark.parametrize("name", ["paper", "ur5"])
def test_batch_with_the_default_arrival_parts_equals_single_runs(
    name: str, arm: Callable[[str], Robot]
) -> None:
    """The defaults of ``timescale run`` (diagonal+gravity or full, friction compensation,
    damping after t_f, the terminal braking law) run compiled in lockstep: nine runs (every
    scheme at every rate: continuous, 1 kHz, 500 Hz; goals along the motion, noise on some), through t_f
    and into the arrival, each equal simulate() of the same controller alone, bit for bit."""
    robot = bench.bench_arm(name).load() if name == "paper" else arm(name)
    start, goal = (np.array(x) for x in bench.bench_arm(name).motions[0])
    makers = []
    durations = []
    for i in range(9):
        g = start + (goal - start) * (0.6 + 0.4 * i / 8)
        task = Task(robot, start, g, dt=1e-4, model="full" if i % 4 == 3 else "diagonal+gravity")
        plan, m, gains = prepare(task)
        durations.append(plan.duration)
        scheme = list(SCHEMES)[i // 3]  # with rates[i % 3]: every scheme at every rate
        makers.append(
            lambda s=scheme, p=plan, m=m, gn=gains, t=task: make_controller(
                s, p, gn, m, robot, t.model, arrival=t.arrival
            )
        )
    assert all(mk().parts and mk().fast() is not None for mk in makers)
    duration = max(durations) + 0.05
    rates = [None, 1000.0, 500.0] * 3
    noise = [(1e-4, 1e-3) if i % 4 == 0 else (0.0, 0.0) for i in range(9)]
    batch = simulate_batch(
        robot,
        [mk() for mk in makers],
        duration,
        rate=rates,
        measurement_noise=noise,
        seed=list(range(9)),
        backend="loop",
    )
    for i, mk in enumerate(makers):
        alone = simulate(robot, mk(), duration, rate=rates[i], measurement_noise=noise[i], seed=i)
        assert isinstance(batch[i], SimulationResult)
        _same(batch[i], alone)  # type: ignore[arg-type]


def test_batch_along_a_path_across_its_breaks_equals_single_runs() -> None:
    """Time scaling, Dahl–Nielsen and tracking along the UR5's blended path at a lowered
    velocity limit, in lockstep, past both of the path's breaks (where the steps σ crosses one
    are redone in pieces, sim.common.PathBreaks): each run equals simulate() alone, bit for
    bit."""
    from timescale.model.catalogue import load_robot

    ur5 = load_robot("ur5")
    start = np.array([0.0, -1.2, 1.0, -1.0, -1.5, 0.0])
    via = np.array([0.4, -1.0, 0.6, -0.8, -1.2, 0.2])
    goal = np.array([0.8, -1.7, 1.0, -0.4, -1.1, -0.3])
    task = Task(ur5, start, goal, via=[via], velocity_scale=0.4)
    ctrls = [task.controller(s) for s in SCHEMES]
    batch = simulate_batch(ur5, ctrls, 0.6, dt=1e-4, backend="loop")
    for ctrl, got in zip(ctrls, batch, strict=True):
        alone = simulate(ur5, ctrl, 0.6, dt=1e-4)
        assert alone.path_parameter[-1] > ctrl.path.jumps[-1]  # both breaks crossed
        _same(got, alone)  # type: ignore[arg-type]
