"""The compute-cost section of ``timescale bench``: controller law and tick, plant dynamics,
simulator and planners, as ratios measured side by side in one process."""

from __future__ import annotations

import gc
import math
import statistics
import time
from collections.abc import Callable, Sequence
from functools import partial
from typing import TYPE_CHECKING, Any

import numpy as np

from timescale.exceptions import TimescaleError
from timescale.studies.bench.common import (
    DT,
    SCHEMES,
    TARGETS,
    TICK_RATE,
    TOPPRA_MISSING,
    BenchArm,
    _f,
)

if TYPE_CHECKING:
    from timescale.control import Controller, Gains
    from timescale.model.robot import Robot


# ---- compute cost -----------------------------------------------------------------------------
def _hold_controller(
    plan: Any, gains: Gains, model: Any, tmin: np.ndarray, tmax: np.ndarray, tau: np.ndarray
) -> Controller:
    """A controller that costs nothing: a constant torque ``tau`` (clipped to the limits).

    Used to measure what the simulator itself costs per dynamics evaluation.
    """
    from timescale.control.tracking import TrackingController
    from timescale.plan.limits import Limits

    held = np.clip(tau, tmin, tmax)

    class Hold(TrackingController):
        def law(
            self, t: float, q: np.ndarray, v: np.ndarray, z: np.ndarray
        ) -> tuple[np.ndarray, np.ndarray]:
            return held, z

        def saturate(self, tau: np.ndarray) -> np.ndarray:
            return tau

    return Hold(plan, gains, model, Limits.torque_only(tmin, tmax))


def _per_call(
    batches: dict[str, tuple[Callable[[], object], int]], rounds: int, target: float = 2e-4
) -> dict[str, float]:
    """Median seconds per call of each batch function, measured in interleaved rounds.

    ``batches`` maps a name to (fn, calls): one ``fn()`` makes ``calls`` calls. Each fn is
    repeated so one sample lasts about ``target`` seconds (long enough that the cold start after
    the other fns' samples does not count, short next to a scheduler time slice, so most samples
    run undisturbed and the median ignores the others). Every round takes one sample of every
    fn, so slow phases of a noisy machine hit all alike. The garbage collector is off.
    """
    reps: dict[str, int] = {}
    for name, (fn, _) in batches.items():
        fn()  # warm up
        t0 = time.perf_counter()
        fn()
        reps[name] = max(1, round(target / max(time.perf_counter() - t0, 1e-9)))
    samples: dict[str, list[float]] = {name: [] for name in batches}
    clock = time.perf_counter
    enabled = gc.isenabled()
    gc.disable()
    try:
        for _ in range(rounds):
            for name, (fn, calls) in batches.items():
                r = reps[name]
                t0 = clock()
                for _ in range(r):
                    fn()
                samples[name].append((clock() - t0) / (r * calls))
    finally:
        if enabled:
            gc.enable()
    return {name: statistics.median(v) for name, v in samples.items()}


def _timed(fn: Callable[[], object], repeat: int) -> tuple[float, float]:
    """(median wall seconds, median CPU seconds of this process) of ``repeat`` calls of ``fn``."""
    walls, cpus = [], []
    for _ in range(repeat):
        w0, c0 = time.perf_counter(), time.process_time()
        fn()
        cpus.append(time.process_time() - c0)
        walls.append(time.perf_counter() - w0)
    return statistics.median(walls), statistics.median(cpus)


def _plant_dynamics(
    robot: Robot,
) -> tuple[Callable[[np.ndarray, np.ndarray, np.ndarray], Any], str]:
    """The simulator's plant-dynamics function q̈ = f(q, q̇, τ) and where it came from."""
    from timescale.sim import simulator

    make = getattr(simulator, "plant_dynamics", None)
    if make is not None:
        return make(robot), "timescale.sim.simulator.plant_dynamics"
    import pinocchio as pin  # the formula simulate() used inline before plant_dynamics existed

    model, data = robot.model, robot.model.createData()
    b, fc = robot.viscous, robot.coulomb

    def accel(q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> Any:
        return pin.aba(model, data, q, v, tau - (b * v + fc * np.sign(v)))

    return accel, "replica of simulate()'s inline ABA + friction"


def cost_row(
    arm: BenchArm,
    quick: bool = False,
    toppra: bool = True,
    progress: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """The compute-cost measurements of one arm (its first motion); see the module docstring.

    Short calls (RNEA, ABA, the dynamics function, controller law and tick, the planner) are
    timed by :func:`_per_call`; simulations, toppra and the optimum by wall clock and by this
    process's CPU time (``*_cpu``), which a loaded machine does not inflate.
    """
    import pinocchio as pin

    from timescale.experiment import make_controller, prepare
    from timescale.model.nominal import make_model
    from timescale.plan.bang_bang import plan_bang_bang
    from timescale.plan.limits import Limits
    from timescale.sim.simulator import simulate

    rounds = 41 if quick else 201
    sim_seconds = 0.25 if quick else 1.0
    robot = arm.load()
    n = robot.n
    start, goal = (np.array(x, dtype=float) for x in arm.motions[0])
    task = arm.task(robot, start, goal)
    plan, m_hat, gains = prepare(task)
    row: dict[str, Any] = {
        "robot": arm.name,
        "n": n,
        "start": start.tolist(),
        "goal": goal.tolist(),
    }

    # states along the nominal motion: q_r(t) + a small offset, q̇_r(t), q̈_r(t) (eq. 21)
    count = 16
    times = np.linspace(0.0, 1.2 * plan.duration, count)
    q_r, v_r, a_r = plan.joints_at_time(times)
    offset = 1e-3 * np.cos(np.arange(n))
    qs = [np.ascontiguousarray(q + offset) for q in q_r]
    vs = [np.ascontiguousarray(v) for v in v_r]
    accs = [np.ascontiguousarray(a) for a in a_r]
    model, data = robot.model, robot.model.createData()
    rnea, aba = pin.rnea, pin.aba

    def rnea_batch() -> None:
        for q, v, a in zip(qs, vs, accs, strict=True):
            rnea(model, data, q, v, a)

    batches: dict[str, tuple[Callable[[], object], int]] = {"rnea": (rnea_batch, count)}
    # the sampled ticks: t_k = k T over the motion, measured in chunks that keep the state
    period = 1.0 / TICK_RATE
    n_ticks = max(8, int(1.2 * plan.duration / period))
    tick_t = [k * period for k in range(n_ticks)]
    tq, tv, _ = plan.joints_at_time(np.array(tick_t))
    ticks = [
        (t, np.ascontiguousarray(q + offset), np.ascontiguousarray(v))
        for t, q, v in zip(tick_t, tq, tv, strict=True)
    ]
    chunk = 4
    # the defaults of ``timescale run`` on the same motion: their ticks beside the paper's
    defaults = _defaults_setup(robot, start, goal)
    default_ctrls: dict[str, Controller] = {}
    if not isinstance(defaults, str):
        d_task, d_plan, d_m, d_gains = defaults
        d_t = [k * period for k in range(max(8, int(1.2 * d_plan.duration / period)))]
        dq, dv, _ = d_plan.joints_at_time(np.array(d_t))
        d_ticks = [
            (t, np.ascontiguousarray(q + offset), np.ascontiguousarray(v))
            for t, q, v in zip(d_t, dq, dv, strict=True)
        ]
        for scheme in SCHEMES:
            d_ctrl = make_controller(
                scheme, d_plan, d_gains, d_m, robot, d_task.model, arrival=d_task.arrival
            )
            default_ctrls[scheme] = d_ctrl
            d_ticker = make_controller(
                scheme, d_plan, d_gains, d_m, robot, d_task.model, arrival=d_task.arrival
            )
            d_ticker.reset()
            batches[f"dtick:{scheme}"] = (_tick_batch(d_ticker, d_ticks, chunk), chunk)
    taus: list[np.ndarray] = []
    for scheme in SCHEMES:
        ctrl = make_controller(scheme, plan, gains, m_hat, robot, "diagonal")
        ctrl.reset()
        states = []
        for t, q, v in zip(times, qs, vs, strict=True):
            ctrl.torque(float(t), q, v)
            states.append((float(t), q, v, ctrl.state))
        if scheme == "time_scaling":
            taus = [ctrl.saturate(ctrl.law(*s)[0]) for s in states]

        def law_batch(ctrl: Controller = ctrl, states: list[Any] = states) -> None:
            law, sat = ctrl.law, ctrl.saturate
            for t, q, v, z in states:
                sat(law(t, q, v, z)[0])

        ticker = make_controller(scheme, plan, gains, m_hat, robot, "diagonal")
        ticker.reset()
        batches[f"law:{scheme}"] = (law_batch, count)
        batches[f"tick:{scheme}"] = (_tick_batch(ticker, ticks, chunk), chunk)
    dyn, dyn_source = _plant_dynamics(robot)

    def aba_batch() -> None:
        for q, v, tau in zip(qs, vs, taus, strict=True):
            aba(model, data, q, v, tau)

    def dyn_batch() -> None:
        for q, v, tau in zip(qs, vs, taus, strict=True):
            dyn(q, v, tau)

    batches["aba"] = (aba_batch, count)
    batches["dynamics"] = (dyn_batch, count)
    from timescale.plan.path import LinePath

    path, names = plan.path, robot.joint_names
    assert isinstance(path, LinePath)  # the cost study's tasks are lines
    tmin, tmax = robot.torque_min, robot.torque_max
    # the task's limits (toppra gets the same: torque and velocity)
    limits = plan.limits or Limits.torque_only(tmin, tmax, names)

    def plan_batch() -> None:
        for _ in range(4):
            plan_bang_bang(path, m_hat, limits, joint_names=names)

    batches["planner"] = (plan_batch, 4)
    if progress is not None:
        progress(f"{arm.name}: timing calls")
    med = _per_call(batches, rounds)
    us = {k: 1e6 * v for k, v in med.items()}
    row["rnea_us"] = us["rnea"]
    row["aba_us"] = us["aba"]
    row["dynamics_us"] = us["dynamics"]
    row["dynamics_over_aba"] = med["dynamics"] / med["aba"]
    row["dynamics_source"] = dyn_source
    row["tick_rate"] = TICK_RATE
    row["schemes"] = {
        s: {
            "law_us": us[f"law:{s}"],
            "law_over_rnea": med[f"law:{s}"] / med["rnea"],
            "tick_us": us[f"tick:{s}"],
            "tick_over_rnea": med[f"tick:{s}"] / med["rnea"],
        }
        for s in SCHEMES
    }

    # the simulator's own cost per dynamics evaluation (a controller that costs nothing)
    if progress is not None:
        progress(f"{arm.name}: simulator")
    hold = _hold_controller(
        plan, gains, make_model("diagonal", m_hat, path.a), tmin, tmax, robot.gravity_torque(start)
    )
    hold_time = 0.05 if quick else 0.2
    evals = 4 * math.ceil(hold_time / DT - 1e-9)
    wall, cpu = _timed(lambda: simulate(robot, hold, hold_time, dt=DT), 3)
    row["sim_eval_us"] = 1e6 * wall / evals
    row["sim_eval_us_cpu"] = 1e6 * cpu / evals
    row["sim_eval_over_aba"] = row["sim_eval_us_cpu"] / us["aba"]

    # simulated seconds per wall second, per scheme
    row["sim_seconds"] = sim_seconds
    for scheme in SCHEMES:
        if progress is not None:
            progress(f"{arm.name}: simulate {scheme}")
        ctrl = make_controller(scheme, plan, gains, m_hat, robot, "diagonal")
        c = row["schemes"][scheme]
        try:
            simulate(robot, ctrl, 0.01, dt=DT)  # compile or load the kernels first
            c["sim_path"] = "lean" if ctrl.fast() is not None else "numpy"
            wall, cpu = _timed(partial(simulate, robot, ctrl, sim_seconds, dt=DT), 1)
            c["sim_rate"], c["sim_rate_cpu"] = sim_seconds / wall, sim_seconds / cpu
        except TimescaleError as exc:
            c["sim_rate"] = c["sim_rate_cpu"] = None
            c["sim_error"] = str(exc)

    # the defaults' simulated seconds per second, beside the paper configuration's above
    row["defaults"] = _defaults_cost(robot, defaults, default_ctrls, sim_seconds, us, med, row)

    # the lockstep batch: BATCH runs of time scaling to goals along the motion, one plant
    if progress is not None:
        progress(f"{arm.name}: batch of {BATCH}")
    row["batch"] = _batch_cost(robot, plan, gains, m_hat, sim_seconds, row["schemes"])

    # planners: closed form, toppra, the exact-model optimum
    if progress is not None:
        progress(f"{arm.name}: planners")
    row["planner_us"] = us["planner"]
    row["toppra_ms"] = row["toppra_ms_cpu"] = row["toppra_over_planner"] = None
    row["toppra_note"] = None
    if not toppra:
        row["toppra_note"] = "skipped (--no-toppra)"
    else:
        try:
            from timescale.studies.bench.toppra import toppra_duration

            toppra_duration(robot, start, goal)  # warm-up (imports, first-call setup)
            wall, cpu = _timed(lambda: toppra_duration(robot, start, goal), 1 if quick else 3)
            row["toppra_ms"], row["toppra_ms_cpu"] = 1e3 * wall, 1e3 * cpu
            row["toppra_over_planner"] = cpu / med["planner"]
        except ImportError:
            row["toppra_note"] = TOPPRA_MISSING
        except TimescaleError as exc:
            row["toppra_note"] = f"toppra failed: {exc}"
    row["optimum_ms"] = None
    try:
        from timescale.plan.optimum import time_optimal_line

        _, cpu = _timed(lambda: time_optimal_line(robot, start, goal), 1 if quick else 3)
        row["optimum_ms"] = 1e3 * cpu
    except (ImportError, TimescaleError) as exc:
        row["optimum_note"] = str(exc)
    return row


def _tick_batch(
    ctrl: Controller, ticks: list[tuple[float, np.ndarray, np.ndarray]], chunk: int
) -> Callable[[], None]:
    """One sample of the sampled ticks: ``chunk`` Controller.torque calls along ``ticks``,
    resuming where the last sample stopped (a reset at the end)."""
    where = [0]

    def tick_batch() -> None:
        i = where[0]
        if i + chunk > len(ticks):
            ctrl.reset()
            i = 0
        torque = ctrl.torque
        for t, q, v in ticks[i : i + chunk]:
            torque(t, q, v)
        where[0] = i + chunk

    return tick_batch


def _defaults_setup(robot: Robot, start: np.ndarray, goal: np.ndarray) -> Any:
    """(task, plan, m̂, gains) of ``timescale run``'s defaults (:class:`Task`: diagonal+gravity,
    the arrival stage, the arm gain rule) on the motion, dt = DT; or the error's text."""
    from timescale.experiment import ALL_SCHEMES, Task, prepare

    try:
        task = Task(robot, start, goal, schemes=ALL_SCHEMES, dt=DT)
        plan, m_hat, gains = prepare(task)
    except TimescaleError as exc:
        return str(exc)
    return task, plan, m_hat, gains


def _defaults_cost(
    robot: Robot,
    defaults: Any,
    ctrls: dict[str, Controller],
    sim_seconds: float,
    us: dict[str, float],
    med: dict[str, float],
    row: dict[str, Any],
) -> dict[str, Any]:
    """The ``defaults`` block of a cost row: per scheme the 1 kHz tick (µs, × RNEA, measured with
    the paper configuration's) and simulated seconds per wall (CPU) second, continuous,
    dt = DT, with the paper configuration's rate over it (``paper_over_defaults``)."""
    from timescale.sim.simulator import simulate

    if isinstance(defaults, str):
        return {"error": defaults}
    task = defaults[0]
    out: dict[str, Any] = {
        "model": task.model,
        "arrival": None if task.arrival is None else list(task.arrival.parts),
        "schemes": {},
    }
    for scheme, ctrl in ctrls.items():
        c: dict[str, Any] = {
            "tick_us": us[f"dtick:{scheme}"],
            "tick_over_rnea": med[f"dtick:{scheme}"] / med["rnea"],
        }
        try:
            simulate(robot, ctrl, 0.01, dt=DT)  # compile or load the kernels first
            c["sim_path"] = "lean" if ctrl.fast() is not None else "numpy"
            wall, cpu = _timed(partial(simulate, robot, ctrl, sim_seconds, dt=DT), 1)
            c["sim_rate"], c["sim_rate_cpu"] = sim_seconds / wall, sim_seconds / cpu
            paper = row["schemes"][scheme].get("sim_rate_cpu")
            c["paper_over_defaults_cpu"] = None if not paper else paper / c["sim_rate_cpu"]
        except TimescaleError as exc:
            c["sim_rate"] = c["sim_rate_cpu"] = c["paper_over_defaults_cpu"] = None
            c["sim_error"] = str(exc)
        out["schemes"][scheme] = c
    return out


#: runs in the batch of the cost section (the issue's B = 64)
BATCH = 64


def _batch_cost(
    robot: Robot,
    plan: Any,
    gains: Gains,
    m_hat: np.ndarray,
    sim_seconds: float,
    schemes: dict[str, Any],
) -> dict[str, Any]:
    """Throughput of :func:`timescale.sim.batch.simulate_batch`: ``BATCH`` time-scaling runs
    (continuous, diagonal model, goals spread along the motion) in cell-simulated seconds per
    wall (and CPU) second, against the single-run path's rate measured just before, for the
    pool backend (``abaInParallel``, 1 thread) and the loop backend (bare ABA per column)."""
    from timescale.experiment import make_controller
    from timescale.plan.bang_bang import plan_bang_bang
    from timescale.plan.path import LinePath
    from timescale.sim.batch import simulate_batch

    path = plan.path
    plans = [
        plan_bang_bang(
            LinePath.between(path.start, path.start + f * (path.goal - path.start)),
            m_hat,
            plan.limits,
            joint_names=robot.joint_names,
        )
        for f in np.linspace(0.6, 1.0, BATCH)
    ]

    def controllers() -> list[Any]:
        return [make_controller("time_scaling", p, gains, m_hat, robot, "diagonal") for p in plans]

    single = schemes["time_scaling"]
    out: dict[str, Any] = {
        "size": BATCH,
        "scheme": "time_scaling",
        "single_rate": single.get("sim_rate"),
        "single_rate_cpu": single.get("sim_rate_cpu"),
    }
    for backend in ("pool", "loop"):
        try:
            simulate_batch(robot, controllers()[:2], 0.01, dt=DT, backend=backend)  # warm up
            ctrls = controllers()
            wall, cpu = _timed(
                partial(simulate_batch, robot, ctrls, sim_seconds, DT, backend=backend), 1
            )
        except TimescaleError as exc:
            out[backend] = {"error": str(exc)}
            continue
        rate, rate_cpu = BATCH * sim_seconds / wall, BATCH * sim_seconds / cpu
        out[backend] = {
            "cell_rate": rate,
            "cell_rate_cpu": rate_cpu,
            "speedup": None if not out["single_rate"] else rate / out["single_rate"],
            "speedup_cpu": None
            if not out["single_rate_cpu"]
            else rate_cpu / out["single_rate_cpu"],
        }
    # the floor of any batch: Pinocchio's own ABA per column (abaInParallel, no Python per call)
    import pinocchio as pin

    n = robot.n
    pool = pin.ModelPool(robot.model, 1)
    Q = np.asfortranarray(np.repeat(path.start[:, None], BATCH, axis=1))
    V, T, A = (np.zeros((n, BATCH), order="F") for _ in range(3))
    wall, cpu = _timed(lambda: [pin.abaInParallel(1, pool, Q, V, T, A) for _ in range(200)], 3)
    out["aba_pool_us"] = 1e6 * cpu / (200 * BATCH)
    best = max(
        ("pool", "loop"),
        key=lambda b: out[b].get("cell_rate_cpu") or 0.0,
    )
    out["backend"] = best
    for key in ("cell_rate", "cell_rate_cpu", "speedup", "speedup_cpu"):
        out[key] = out[best].get(key)
    return out


def format_cost(rows: Sequence[dict[str, Any]]) -> str:
    """The compute-cost rows as three aligned tables (controller, dynamics, planner)."""
    t = TARGETS
    out = []
    head = f"{'robot':8s} {'n':>3s} {'RNEA µs':>8s} " + " ".join(
        f"{s + ' law':>18s} {s + ' tick':>19s}" for s in SCHEMES
    )
    out.append(
        "Controller cost: µs and × one bare pinocchio.rnea [tick targets: tracking ≤ "
        f"{t['tick_over_rnea_tracking']:g}×, Dahl–Nielsen ≤ {t['tick_over_rnea_dahl_nielsen']:g}×, "
        f"time scaling ≤ {t['tick_over_rnea']:g}×]; law = one Controller.law + saturation, "
        f"tick = Controller.torque at {TICK_RATE:g} Hz (both the kernels: compiled with Numba, "
        "plain Python with TIMESCALE_NUMBA=0)"
    )
    out.append(head)
    for r in rows:
        cells = []
        for s in SCHEMES:
            c = r["schemes"][s]
            cells.append(f"{c['law_us']:8.1f} ({c['law_over_rnea']:6.1f}×)")
            cells.append(f"{c['tick_us']:9.1f} ({c['tick_over_rnea']:6.1f}×)")
        out.append(
            f"{r['robot']:8s} {r['n']:3d} {r['rnea_us']:8.2f} "
            + " ".join(f"{c:>18s}" for c in cells)
        )
        d = r.get("defaults") or {}
        if d.get("schemes"):  # the defaults' ticks (their law is not timed alone)
            cells = []
            for s in SCHEMES:
                c = d["schemes"][s]
                cells.append(f"{'-':>18s}")
                cells.append(f"{c['tick_us']:9.1f} ({c['tick_over_rnea']:6.1f}×)")
            out.append(f"{'  defaults':12s} {'':8s} " + " ".join(f"{c:>18s}" for c in cells))
    out.append("")
    out.append(
        f"Plant dynamics: one evaluation (ABA + friction) × one bare pinocchio.aba "
        f"[target ≤ {t['dynamics_over_aba']:g}×]; sim/eval = the simulator's whole cost per "
        "evaluation (RK4, logging; a controller that costs nothing), CPU time"
    )
    out.append(
        f"{'robot':8s} {'n':>3s} {'ABA µs':>7s} {'dyn µs':>7s} {'dyn×ABA':>8s} "
        f"{'sim/eval µs':>11s} {'×ABA':>6s}"
    )
    for r in rows:
        out.append(
            f"{r['robot']:8s} {r['n']:3d} {r['aba_us']:7.2f} {r['dynamics_us']:7.2f} "
            f"{r['dynamics_over_aba']:7.2f}× {r['sim_eval_us_cpu']:11.2f} "
            f"{r['sim_eval_over_aba']:5.1f}×"
        )
    out.append("")
    secs = rows[0]["sim_seconds"] if rows else 1.0
    out.append(
        f"Simulation speed: simulated seconds per wall second (per CPU second) over {secs:g} s "
        f"of motion, dt = {DT:g} s, continuous control law, diagonal model "
        f"[target ≥ {t['sim_rate']:g} for time scaling]; 'defaults': timescale run's defaults "
        "(diagonal+gravity, arrival friction/damping/terminal, arm gains)"
    )
    out.append(f"{'robot':8s} {'n':>3s} " + " ".join(f"{s:>18s}" for s in SCHEMES))
    for r in rows:
        cells = []
        for s in SCHEMES:
            c = r["schemes"][s]
            if c.get("sim_rate") is None:
                cells.append(f"{'failed':>18s}")
            else:
                cells.append(f"{c['sim_rate']:8.3f} ({c['sim_rate_cpu']:6.3f})")
        out.append(f"{r['robot']:8s} {r['n']:3d} " + " ".join(f"{c:>18s}" for c in cells))
        d = r.get("defaults") or {}
        if d.get("schemes"):  # timescale run's defaults on the same motion
            cells = []
            for s in SCHEMES:
                c = d["schemes"][s]
                cells.append(
                    f"{'failed':>18s}"
                    if c.get("sim_rate") is None
                    else f"{c['sim_rate']:8.3f} ({c['sim_rate_cpu']:6.3f})"
                )
            out.append(f"{'  defaults':12s} " + " ".join(f"{c:>18s}" for c in cells))
    out.append("")
    out.append(
        f"Lockstep batch: {BATCH} time-scaling runs on one plant (goals along the motion), "
        "cell-simulated seconds per wall second (per CPU second), against the single run above "
        f"[target ≥ {t.get('batch_speedup', 10.0):g}×]; pool = Pinocchio abaInParallel "
        "(1 thread), loop = one bare ABA per column (bit-identical to single runs); ABA/column = "
        "abaInParallel's own cost per column, the floor of any batch (CPU time)"
    )
    out.append(
        f"{'robot':8s} {'n':>3s} {'single':>16s} {'pool':>16s} {'× single':>16s} "
        f"{'loop':>16s} {'× single':>16s} {'ABA/column':>16s}"
    )
    for r in rows:
        bt = r.get("batch")
        if not bt:
            continue
        cells = [f"{_f(bt['single_rate'], '7.2f')} ({_f(bt['single_rate_cpu'], '6.2f')})"]
        for b in ("pool", "loop"):
            d = bt.get(b, {})
            cells.append(f"{_f(d.get('cell_rate'), '7.2f')} ({_f(d.get('cell_rate_cpu'), '6.2f')})")
            cells.append(f"{_f(d.get('speedup'), '6.2f')}× ({_f(d.get('speedup_cpu'), '5.2f')}×)")
        cells.append(f"{_f(bt.get('aba_pool_us'), '6.2f')} µs")
        out.append(f"{r['robot']:8s} {r['n']:3d} " + " ".join(f"{c:>16s}" for c in cells))
    out.append("")
    out.append(
        f"Planning the same task: closed-form bang-bang planner (eqs. 12–20) vs toppra (1001 grid "
        f"points) [target toppra/planner ≥ {t['toppra_over_planner']:g}]; the exact-model "
        "optimum (phase plane, N = 1000) for reference; CPU time"
    )
    out.append(
        f"{'robot':8s} {'n':>3s} {'planner µs':>10s} {'toppra ms':>10s} {'toppra/planner':>14s} "
        f"{'optimum ms':>10s}"
    )
    for r in rows:
        if r["toppra_ms"] is None:
            tp, ratio = r["toppra_note"] or "-", ""
        else:
            tp, ratio = f"{r['toppra_ms_cpu']:10.2f}", f"{r['toppra_over_planner']:13.0f}×"
        out.append(
            f"{r['robot']:8s} {r['n']:3d} {r['planner_us']:10.2f} {tp:>10s} {ratio:>14s} "
            f"{_f(r['optimum_ms'], '10.1f'):>10s}"
        )
    return "\n".join(out)
