"""``timescale bench``: how close to the optimum the schemes get, and what they cost to compute.

Two sections, printed as tables and, with ``--json FILE``, written as one JSON document.

**Motion quality** — for the paper's arm (Section 6), the UR5 and the Panda (7 arm joints), each
with fixed start/goal pairs (:data:`ARMS`), every scheme (tracking, eq. 22; Dahl–Nielsen,
eqs. 38–42; time scaling, eqs. 28–35) under every nominal model (diagonal, eq. 4;
diagonal+gravity; full) is simulated on the true arm (1) with the torque limits (2), and,
where :mod:`timescale.control.arrival` exists, the time-scaling scheme with the arrival option too.
Per row: time_to_goal at 1e-2, 1e-3 and 1e-4 rad [s] (the first time after which every joint
stays within the band until the end of the simulation; ``None``: never), its ratio to the
exact-model optimum (:func:`timescale.plan.optimum.time_optimal_line`, the true minimum time along
the same straight path), the peak tracking error max_i |e_pi| against the scheme's own
reference [rad], the final error [rad] and whether a torque ever left its limits.

**Compute cost** — for 2, 6 and 7 joints (paper arm, UR5, Panda) and for generated serial chains
of 20 and 50 joints (:func:`timescale.model.chain.serial_chain`), measured side by side in one process
(interleaved batches, median over batches, garbage collector off), as ratios, so they hold on a
noisy machine:

- one controller evaluation (``law`` + saturation, the continuous-time tick the simulator makes
  at every RK4 stage) and one sampled tick at 1 kHz (:meth:`Controller.torque
  <timescale.control.base.Controller.torque>`: advance the internal state over the period,
  evaluate the law, saturate), each divided by one bare ``pinocchio.rnea`` call on the same
  robot (target ≤ 5×);
- the simulator's plant-dynamics evaluation (ABA plus the URDF friction, eq. (1)) divided by one
  bare ``pinocchio.aba`` call (target ≤ 2.5×), and the simulator's whole cost per dynamics
  evaluation (integrator and logging included, with a controller that costs nothing);
- the closed-form planner (:func:`timescale.plan.bang_bang.plan_bang_bang`, eqs. 12–20) next to toppra
  on the same task (target: toppra / planner ≥ 100), and the exact-model phase-plane optimum;
- simulated seconds per wall second for 1 s of motion, per scheme.

The targets are printed beside the measured values; nothing here asserts a time.
toppra is optional (``pip install timescale[bench]``); without it its column says so.
"""

from __future__ import annotations

import dataclasses
import gc
import math
import os
import platform
import statistics
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import partial
from importlib import metadata
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from timescale.exceptions import SettingsError, TimescaleError

if TYPE_CHECKING:
    from timescale.control import Controller, Gains
    from timescale.model.robot import Robot

#: goal bands of time_to_goal [rad]
TOLERANCES = (1e-2, 1e-3, 1e-4)
#: the targets of the issue: printed beside the measurements, never asserted
TARGETS = {"tick_over_rnea": 5.0, "dynamics_over_aba": 2.5, "toppra_over_planner": 100.0}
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


def _paper_robot() -> Robot:
    from timescale.studies import paper

    return paper.paper_robot()


def _paper_gains(robot: Robot, start: np.ndarray, goal: np.ndarray) -> Gains:
    from timescale.control import Gains

    return Gains.paper(robot.n)


def _load(name: str) -> Callable[[], Robot]:
    def load() -> Robot:
        from timescale.model.robot import load_robot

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
    if name in ARMS:
        return ARMS[name]
    if name.startswith("chain") and name[5:].isdigit() and int(name[5:]) >= 1:
        n = int(name[5:])
        motion = ((0.0,) * n, (0.3,) * n)
        return BenchArm(name, _chain(n), (motion,), gains=_uniform_gains, cost_only=True)
    raise SettingsError("--robots", name, "expected paper, ur5, panda or chainN (N joints)")


# ---- motion quality ---------------------------------------------------------------------------
def _arrival_option() -> Any:
    """The default arrival option (all parts) if :mod:`timescale.control.arrival` and Task support it."""
    try:
        from timescale.control.arrival import Arrival
        from timescale.experiment import Task
    except ImportError:
        return None
    if "arrival" not in {f.name for f in dataclasses.fields(Task)}:
        return None
    return Arrival()


def quality_rows(
    arm: BenchArm,
    motions: Sequence[int] | None = None,
    models: Sequence[str] = MODELS,
    dt: float = DT,
    min_duration: float = 2.0,
    arrival: bool = True,
    progress: Callable[[str], None] | None = None,
) -> list[dict[str, Any]]:
    """Simulate every scheme × model (and the arrival option) on ``arm``'s motions.

    Args:
        motions: indices into ``arm.motions`` (default all).
        models: the nominal models to run.
        dt: integration step [s].
        min_duration: simulated time is max(min_duration, 2.5 t_f) [s].
        arrival: also run time scaling with :class:`timescale.control.arrival.Arrival` (if present).

    Returns:
        One dict per (motion, scheme, model, law); see the module docstring.
    """
    from timescale.experiment import ALL_SCHEMES, Task, prepare, run
    from timescale.plan.optimum import time_optimal_line

    robot = arm.load()
    option = _arrival_option() if arrival else None
    rows: list[dict[str, Any]] = []
    for k in range(len(arm.motions)) if motions is None else motions:
        start, goal = (np.array(x, dtype=float) for x in arm.motions[k])
        label = f"{arm.name}#{k + 1}"
        note = None
        try:
            optimum: float | None = time_optimal_line(robot, start, goal).duration
        except TimescaleError as exc:
            optimum, note = None, f"no exact-model optimum: {exc}"
        base = Task(
            robot=robot,
            start=start,
            goal=goal,
            schemes=ALL_SCHEMES,
            nominal_inertia=None if arm.nominal_inertia is None else np.array(arm.nominal_inertia),
            gains=arm.gains(robot, start, goal),
            dt=dt,
        )
        t_final = prepare(base)[0].duration
        duration = max(min_duration, 2.5 * t_final)
        runs: list[tuple[Task, str]] = []
        for model in models:
            runs.append((dataclasses.replace(base, model=model, duration=duration), PAPER_LAW))
        if option is not None:
            law = "+".join(option.parts)
            for model in models:
                task = dataclasses.replace(
                    base,
                    model=model,
                    duration=duration,
                    schemes=("time_scaling",),
                    arrival=option,  # type: ignore[call-arg]
                )
                runs.append((task, law))
        for task, law in runs:
            if progress is not None:
                progress(f"{label} {task.model} {law}")
            common = {
                "robot": arm.name,
                "n": robot.n,
                "motion": label,
                "start": start.tolist(),
                "goal": goal.tolist(),
                "model": task.model,
                "law": law,
                "optimum": optimum,
                "t_final": t_final,
                "duration": duration,
                "dt": dt,
            }
            try:
                report = run(task)
            except TimescaleError as exc:
                for scheme in task.schemes:
                    rows.append({**common, "scheme": scheme, "error": str(exc)})
                continue
            for scheme, m in report.summary["schemes"].items():
                ttg = {_tol_key(t): m["time_to_goal_at"][_tol_key(t)] for t in TOLERANCES}
                rows.append(
                    {
                        **common,
                        "scheme": scheme,
                        "time_to_goal": ttg,
                        "time_to_goal_ratio": {k2: _ratio(v, optimum) for k2, v in ttg.items()},
                        "peak_error": float(max(m["peak_error"])),
                        "final_error": float(max(m["final_error"])),
                        "torque_violation": bool(m["torque_violation"]),
                        "note": note,
                    }
                )
    return rows


def _ratio(t: float | None, optimum: float | None) -> float | None:
    return None if t is None or optimum is None or optimum <= 0 else t / optimum


# ---- compute cost -----------------------------------------------------------------------------
def _hold_controller(
    plan: Any, gains: Gains, model: Any, tmin: np.ndarray, tmax: np.ndarray, tau: np.ndarray
) -> Controller:
    """A controller that costs nothing: a constant torque ``tau`` (clipped to the limits).

    Used to measure what the simulator itself costs per dynamics evaluation.
    """
    from timescale.control.tracking import TrackingController

    held = np.clip(tau, tmin, tmax)

    class Hold(TrackingController):
        def law(
            self, t: float, q: np.ndarray, v: np.ndarray, z: np.ndarray
        ) -> tuple[np.ndarray, np.ndarray]:
            return held, z

        def saturate(self, tau: np.ndarray) -> np.ndarray:
            return tau

    return Hold(plan, gains, model, tmin, tmax)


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

    from timescale.experiment import ALL_SCHEMES, Task, make_controller, prepare
    from timescale.model.nominal import make_model
    from timescale.plan.bang_bang import plan_bang_bang
    from timescale.sim.simulator import simulate

    rounds = 41 if quick else 201
    sim_seconds = 0.25 if quick else 1.0
    robot = arm.load()
    n = robot.n
    start, goal = (np.array(x, dtype=float) for x in arm.motions[0])
    task = Task(
        robot=robot,
        start=start,
        goal=goal,
        schemes=ALL_SCHEMES,
        nominal_inertia=None if arm.nominal_inertia is None else np.array(arm.nominal_inertia),
        gains=arm.gains(robot, start, goal),
    )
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
        where = [0]

        def tick_batch(ctrl: Controller = ticker, where: list[int] = where) -> None:
            i = where[0]
            if i + chunk > n_ticks:
                ctrl.reset()
                i = 0
            torque = ctrl.torque
            for t, q, v in ticks[i : i + chunk]:
                torque(t, q, v)
            where[0] = i + chunk

        batches[f"law:{scheme}"] = (law_batch, count)
        batches[f"tick:{scheme}"] = (tick_batch, chunk)
    dyn, dyn_source = _plant_dynamics(robot)

    def aba_batch() -> None:
        for q, v, tau in zip(qs, vs, taus, strict=True):
            aba(model, data, q, v, tau)

    def dyn_batch() -> None:
        for q, v, tau in zip(qs, vs, taus, strict=True):
            dyn(q, v, tau)

    batches["aba"] = (aba_batch, count)
    batches["dynamics"] = (dyn_batch, count)
    path, tmin, tmax, names = plan.path, robot.torque_min, robot.torque_max, robot.joint_names

    def plan_batch() -> None:
        for _ in range(4):
            plan_bang_bang(path, m_hat, tmin, tmax, names)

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
            wall, cpu = _timed(partial(simulate, robot, ctrl, sim_seconds, dt=DT), 1)
            c["sim_rate"], c["sim_rate_cpu"] = sim_seconds / wall, sim_seconds / cpu
        except TimescaleError as exc:
            c["sim_rate"] = c["sim_rate_cpu"] = None
            c["sim_error"] = str(exc)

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
            from timescale.plan.optimum import toppra_duration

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


# ---- the whole benchmark --------------------------------------------------------------------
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

    return {
        "cpu": cpu,
        "cores": os.cpu_count(),
        "platform": platform.platform(),
        "python": platform.python_version(),
        "pinocchio": version("pin"),
        "numpy": version("numpy"),
        "toppra": version("toppra"),
        "timescale": version("timescale"),
    }


def run_bench(
    robots: Sequence[str] | None = None,
    quick: bool = False,
    toppra: bool = True,
    sections: Sequence[str] = ("quality", "cost"),
    progress: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """Run the benchmark and return its document (what ``--json`` writes).

    Args:
        robots: arm names (:func:`bench_arm`); default paper, ur5, panda for the quality
            section and those plus chain20, chain50 for the cost section (``quick``: paper and
            ur5, one motion each, fewer models and shorter runs). Chains are in the cost section
            only.
        quick: the short version (under a minute).
        toppra: time toppra (if installed).
        sections: "quality" and/or "cost".
    """
    t_start = time.perf_counter()
    arms = None if robots is None else [bench_arm(r) for r in robots]
    doc: dict[str, Any] = {
        "machine": machine(),
        "settings": {
            "quick": quick,
            "dt": DT,
            "tolerances": list(TOLERANCES),
            "tick_rate": TICK_RATE,
        },
        "targets": dict(TARGETS),
        "quality": [],
        "cost": [],
    }
    if "quality" in sections:
        q_arms = (
            arms
            if arms is not None
            else [bench_arm(r) for r in (QUICK_QUALITY if quick else QUALITY_ROBOTS)]
        )
        for arm in q_arms:
            if arm.cost_only:
                continue
            doc["quality"] += quality_rows(
                arm,
                motions=[0] if quick else None,
                models=("diagonal", "full") if quick and arm.name != "paper" else MODELS,
                dt=2e-4 if quick else DT,
                min_duration=1.0 if quick else 2.0,
                progress=progress,
            )
        doc["settings"]["quality_dt"] = 2e-4 if quick else DT
    if "cost" in sections:
        c_arms = (
            arms
            if arms is not None
            else [bench_arm(r) for r in (QUICK_COST if quick else COST_ROBOTS)]
        )
        for arm in c_arms:
            doc["cost"].append(cost_row(arm, quick=quick, toppra=toppra, progress=progress))
    doc["wall_seconds"] = time.perf_counter() - t_start
    return doc


# ---- printing ---------------------------------------------------------------------------------
def _f(x: float | None, fmt: str, none: str = "-") -> str:
    return none if x is None else format(x, fmt)


def format_quality(rows: Sequence[dict[str, Any]]) -> str:
    """The motion-quality rows as an aligned table."""
    head = (
        f"{'motion':9s} {'scheme':13s} {'model':16s} {'law':8s} {'t_opt':>6s} {'t_f':>6s} "
        + " ".join(f"{'ttg ' + _tol_key(t) + ' (ratio)':>17s}" for t in TOLERANCES)
        + f" {'peak e':>8s} {'final e':>8s} {'τ viol':>6s}"
    )
    lines = [head]
    for r in rows:
        law = "paper" if r["law"] == PAPER_LAW else "arrival"
        first = (
            f"{r['motion']:9s} {r['scheme']:13s} {r['model']:16s} {law:8s} "
            f"{_f(r['optimum'], '6.4f'):>6s} {r['t_final']:6.4f} "
        )
        if "error" in r:
            lines.append(first + f"failed: {r['error']}")
            continue
        cells = []
        for t in TOLERANCES:
            k = _tol_key(t)
            ttg, ratio = r["time_to_goal"][k], r["time_to_goal_ratio"][k]
            cells.append(
                f"{'never':>17s}" if ttg is None else f"{ttg:8.4f} ({_f(ratio, '5.3f'):>5s})  "
            )
        lines.append(
            first
            + " ".join(cells)
            + f" {r['peak_error']:8.2e} {r['final_error']:8.2e} "
            + f"{'YES' if r['torque_violation'] else 'no':>6s}"
        )
    return "\n".join(lines)


def format_cost(rows: Sequence[dict[str, Any]]) -> str:
    """The compute-cost rows as three aligned tables (controller, dynamics, planner)."""
    t = TARGETS
    out = []
    head = f"{'robot':8s} {'n':>3s} {'RNEA µs':>8s} " + " ".join(
        f"{s + ' law':>18s} {s + ' tick':>19s}" for s in SCHEMES
    )
    out.append(
        f"Controller cost: µs and × one bare pinocchio.rnea [target ≤ {t['tick_over_rnea']:g}×]; "
        f"law = one evaluation + saturation, tick = Controller.torque at {TICK_RATE:g} Hz"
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
        f"of motion, dt = {DT:g} s, continuous control law, diagonal model"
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


def format_bench(doc: dict[str, Any]) -> str:
    """The whole benchmark document as text: machine, quality table, cost tables."""
    m = doc["machine"]
    lines = [
        f"timescale bench{' --quick' if doc['settings']['quick'] else ''}: {m['cpu']}, "
        f"{m['cores']} cores, {m['platform']}; Python {m['python']}, pinocchio {m['pinocchio']}, "
        f"numpy {m['numpy']}, toppra {m['toppra'] or '(not installed)'}",
    ]
    if doc["quality"]:
        lines += [
            "",
            "Motion quality: time to goal [s] within each band until the end, (ratio to the "
            "exact-model optimum t_opt along the same line); t_f = the nominal plan; peak e = "
            f"max |e_p| [rad]; dt = {doc['settings'].get('quality_dt', DT):g} s",
            format_quality(doc["quality"]),
        ]
    if doc["cost"]:
        lines += ["", format_cost(doc["cost"])]
    lines += ["", f"({doc['wall_seconds']:.0f} s wall)"]
    return "\n".join(lines)
