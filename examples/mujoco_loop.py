"""Drop the time-scaling controller into MuJoCo's own loop, and into a loop whose period jitters.

The controller is a :class:`timescale.LoopController` (ros2_control's shape: configure from a
Task, ``activate`` from the measured state, ``update(time, period, q, v) -> tau`` every tick,
``deactivate``), built as ``timescale run`` builds it (``timescale.loop_controller(task)``:
the defaults, time scaling, at 1 kHz). Four runs of the same motion, each its own loop:

1. **pinocchio, fixed**: the Pinocchio plant (``timescale.make_plant``; ``plant.step(q, v, tau,
   dt)``, RK4 in substeps of at most 0.1 ms) updated every 1 ms: the reference run;
2. **pinocchio, jittered**: the same with each period drawn in [0.8, 1.2] ms and 1 % of the
   ticks missed (the torque held over two periods, the next update seeing their sum);
3. **mujoco, fixed**: MuJoCo's own loop: ``MjModel`` compiled from the arm's URDF
   (``timescale.mjcf_model``: the URDF's inertials, the robot's friction, RK4), one ``mj_step``
   of 1 ms per tick, ``update`` with the period measured on MuJoCo's clock (``data.time``),
   the torque written to ``data.qfrc_applied``; ``--view`` opens MuJoCo's passive viewer
   where a display exists and paces that run in real time (the model has no geometry, so
   the viewer is set to draw the bodies' inertia boxes; not tried on a machine without a
   display, where ``--view`` says so and runs without it);
4. **mujoco, jittered**: the same loop with ``model.opt.timestep`` redrawn at every tick as
   in 2;
5. **pinocchio, paused** and 6. **mujoco, paused**: the fixed-period loops with an operator's
   pause in the middle: ``ctrl.set_speed_factor(0.0)`` at 0.2 s, ``ctrl.set_speed_factor(1.0)``
   at 0.6 s (the external speed factor f: the plan's clock slows to a stop along the path at
   a bounded rate, then resumes; each run 0.4 s longer);
7. **pinocchio, retargeted** and 8. **mujoco, retargeted**: the fixed-period loops with a new
   goal in the middle: ``ctrl.retarget(goal)`` at 0.25 s (a new plan from the reference's
   state at the last update: its position and velocity go on without a jump), each run 0.4 s
   longer.

Each is compared against the fixed-period run on its own plant (the MuJoCo fixed run against
the Pinocchio one): arrival (the controller's state "arrived": in the goal band and at rest;
a retargeted run's at its new goal), time to goal (``timescale.time_to_goal``: in the goal
band for good; a paused run's against the fixed run's plus the pause; a retargeted run's from
the retarget), peak tracking error; for the paused runs also the arm's largest speed over the
last 0.1 s of the pause, for the retargeted ones the reference's jump at the retarget and the
new plan's t_f::

    python examples/mujoco_loop.py                     # UR5, 1.2 s
    python examples/mujoco_loop.py --robot panda --seconds 1.5
    python examples/mujoco_loop.py --view              # with MuJoCo's viewer (needs a display)

"""

from __future__ import annotations

import argparse
import math
import os
import time
from collections.abc import Callable

import numpy as np

from timescale import (
    LoopController,
    Task,
    loop_controller,
    make_plant,
    mjcf_model,
    standard_cases,
    time_to_goal,
)

PERIOD = 1e-3  # [s], 1 kHz
SUBSTEP = 1e-4  # the Pinocchio plant's largest integration step inside a period [s]
JITTER, MISSED = 0.2, 0.01  # ±20 % of the period, 1 % of the ticks missed
PAUSE = (0.2, 0.6)  # the operator's f* = 0 at 0.2 s and f* = 1 at 0.6 s [s]
RETARGET_AT = 0.25  # the new goal comes at this time [s] ...
#: ... and is this one, per arm [rad]: elsewhere than the first goal, inside the joint limits
NEW_GOALS = {
    "ur5": (0.5, -0.6, 1.0, -0.2, 0.4, 1.4),
    "panda": (0.3, 0.2, -0.4, -1.2, 0.5, 1.2, 0.2),
}


class Operator:
    """The operator's speed factor: f* = 0 at ``pause[0]``, 1 at ``pause[1]`` [s] (None: never);
    and a new goal ``retarget`` = (time [s], goal [rad]) (None: none)."""

    def __init__(
        self,
        pause: tuple[float, float] | None,
        retarget: tuple[float, np.ndarray] | None = None,
    ) -> None:
        self.pause = pause
        self.done = 0  # set points given so far
        self.retarget = retarget
        #: when the new plan started (the last update before the retarget) [s], its t_f [s]
        #: and the reference's jump there (max |Δq_d| [rad], max |Δq̇_d| [rad/s]); None: not yet
        self.retargeted: tuple[float, float, float, float] | None = None

    def __call__(self, ctrl: LoopController, t: float) -> None:
        """Before the update at time t [s]: the set point or the new goal due by then, if any."""
        if self.pause is not None and self.done < 2 and t >= self.pause[self.done] - 1e-9:
            ctrl.set_speed_factor(0.0 if self.done == 0 else 1.0)
            self.done += 1
        if self.retarget is not None and self.retargeted is None and t >= self.retarget[0] - 1e-9:
            q_d, v_d = ctrl.desired  # the reference at the last update ...
            t_final = ctrl.retarget(self.retarget[1])
            q_new, v_new = ctrl.desired  # ... and the new plan's at the same instant
            self.retargeted = (
                float(ctrl.t0),
                t_final,
                float(np.max(np.abs(q_new - q_d))),
                float(np.max(np.abs(v_new - v_d))),
            )


def periods(jitter: float, missed: float, seed: int) -> Callable[[], float]:
    """The loop's clock: each call the time to the next update [s]: T (1 + j u), u uniform in
    [−1, 1], and with probability ``missed`` a second such interval (a missed tick)."""
    rng = np.random.default_rng(seed)

    def next_period() -> float:
        dt = PERIOD * (1.0 + jitter * rng.uniform(-1.0, 1.0))
        if rng.uniform() < missed:
            dt += PERIOD * (1.0 + jitter * rng.uniform(-1.0, 1.0))
        return dt

    return next_period


class Record:
    """What a loop saw at each update: its time, the measured q, the peak tracking error."""

    def __init__(self) -> None:
        self.t: list[float] = []
        self.q: list[np.ndarray] = []
        self.v: list[np.ndarray] = []
        self.peak = 0.0
        self.longest = 0.0
        self.state = "inactive"  # the controller's state at the last update

    def add(
        self, ctrl: LoopController, t: float, period: float, q: np.ndarray, v: np.ndarray
    ) -> None:
        self.t.append(t)
        self.q.append(np.array(q))
        self.v.append(np.array(v))
        self.peak = max(self.peak, float(np.max(np.abs(ctrl.error))))
        self.longest = max(self.longest, period)
        self.state = ctrl.state

    def speed_between(self, t0: float, t1: float) -> float:
        """The arm's largest joint speed max |q̇_i| over the updates in [t0, t1) [rad/s]."""
        t = np.array(self.t)
        return float(np.max(np.abs(np.array(self.v)[(t >= t0) & (t < t1)])))

    def row(self, ctrl: LoopController, label: str) -> dict[str, object]:
        t_goal = time_to_goal(np.array(self.t), np.array(self.q), ctrl.goal, ctrl.goal_tol)
        return {
            "run": label,
            "state": self.state,
            "arrived": self.state == "arrived",
            "t_goal": t_goal,
            "peak": self.peak,
            "final": float(np.max(np.abs(ctrl.goal - self.q[-1]))),
            "updates": len(self.t),
            "longest": self.longest,
        }


def pinocchio_loop(
    ctrl: LoopController,
    task: Task,
    seconds: float,
    next_period: Callable[[], float],
    operator: Operator | None = None,
) -> Record:
    """The arm on the Pinocchio plant, the controller updated at the times ``next_period`` draws
    (and given the ``operator``'s speed factor)."""
    operator = operator or Operator(None)
    plant = make_plant(task.robot, "pinocchio")
    q, v = np.array(task.start, dtype=float), np.zeros(task.robot.n)
    ctrl.activate(0.0, q, v)
    rec = Record()
    t = 0.0
    tau = ctrl.update(t, PERIOD, q, v)
    rec.add(ctrl, t, PERIOD, q, v)
    while t < seconds:
        dt = next_period()
        steps = max(1, math.ceil(dt / SUBSTEP - 1e-9))
        for _ in range(steps):  # the robot moves under the held torque until the next tick
            q, v = plant.step(q, v, tau, dt / steps)
        t += dt
        operator(ctrl, t)
        tau = ctrl.update(t, dt, q, v)
        rec.add(ctrl, t, dt, q, v)
    ctrl.deactivate()
    return rec


def mujoco_loop(
    ctrl: LoopController,
    task: Task,
    seconds: float,
    next_period: Callable[[], float],
    view: bool = False,
    operator: Operator | None = None,
) -> Record:
    """The arm in MuJoCo's own loop: one ``mj_step`` of the drawn period per tick, ``update``
    with the period measured on MuJoCo's clock, the torque into ``qfrc_applied`` (and the
    ``operator``'s speed factor given before each update)."""
    import mujoco

    operator = operator or Operator(None)

    model, _ = mjcf_model(task.robot, dt=PERIOD)
    data = mujoco.MjData(model)
    data.qpos[:] = task.start
    data.qvel[:] = 0.0
    lo, hi = task.robot.torque_min, task.robot.torque_max
    viewer = None
    if view:
        import mujoco.viewer

        viewer = mujoco.viewer.launch_passive(model, data)
        viewer.opt.flags[mujoco.mjtVisFlag.mjVIS_INERTIA] = True
    ctrl.activate(data.time, data.qpos, data.qvel)
    rec = Record()
    last = data.time
    wall = time.perf_counter()
    try:
        while data.time < seconds:
            period = data.time - last if rec.t else PERIOD
            operator(ctrl, data.time)
            tau = ctrl.update(data.time, period, data.qpos, data.qvel)
            rec.add(ctrl, data.time, period, data.qpos, data.qvel)
            last = data.time
            data.qfrc_applied[:] = np.clip(tau, lo, hi)  # the actuators' limits
            model.opt.timestep = next_period()
            mujoco.mj_step(model, data)
            if viewer is not None:
                if not viewer.is_running():
                    break
                viewer.sync()
                wait = wall + data.time - time.perf_counter()  # real time
                if wait > 0:
                    time.sleep(wait)
    finally:
        if viewer is not None:
            viewer.close()
    ctrl.deactivate()
    return rec


def compare(
    row: dict[str, object],
    ref: dict[str, object],
    pause: float = 0.0,
    retarget: float | None = None,
) -> str:
    """Against the fixed-period run ``ref``: the verdict, Δ time to goal [ms] (less ``pause``
    [s], a paused run's; a retargeted run's time to its new goal from the ``retarget`` [s]
    instead), peak ratio."""
    if row is ref:
        return "(reference)"
    same = "same verdict" if row["arrived"] == ref["arrived"] else "VERDICT CHANGED"
    t, t_ref = row["t_goal"], ref["t_goal"]
    ratio = row["peak"] / ref["peak"]  # type: ignore[operator]
    if retarget is not None:
        after = "never" if t is None else f"{1e3 * (t - retarget):.1f} ms after the retarget"  # type: ignore[operator]
        return f"{same}, at the new goal {after}, peak × {ratio:.3f}"
    dt = "-" if t is None or t_ref is None else f"{1e3 * (t - t_ref - pause):+.1f} ms"  # type: ignore[operator]
    less = f" beyond the {1e3 * pause:.0f} ms pause" if pause else ""
    return f"{same}, t_goal {dt}{less}, peak × {ratio:.3f}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="ur5", choices=["ur5", "panda"])
    parser.add_argument("--seconds", type=float, default=1.2, help="simulated time [s]")
    parser.add_argument("--seed", type=int, default=0, help="seed of the jittered periods")
    parser.add_argument(
        "--view", action="store_true", help="MuJoCo's passive viewer (needs a display)"
    )
    args = parser.parse_args()
    if not (math.isfinite(args.seconds) and args.seconds > 0):
        parser.error(f"--seconds must be positive (got {args.seconds})")
    view = args.view and bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    if args.view and not view:
        print("no display: running without the viewer")

    case = next(c for c in standard_cases() if c.name == args.robot)
    task = Task(case.robot(), case.start, case.goal, rate=1.0 / PERIOD)
    ctrl = loop_controller(task)  # configure: plan, model, gains, limits as `run` builds them
    print(
        f"{args.robot}: time scaling, timescale run's defaults, {1 / PERIOD:g} Hz; plan t_f = "
        f"{ctrl.controller.plan.duration:.4f} s; goal band {ctrl.goal_tol:g} rad; "
        f"{args.seconds:g} s per run; jitter ±{100 * JITTER:g} %, {100 * MISSED:g} % missed, "
        f"seed {args.seed}"
    )
    fixed = periods(0.0, 0.0, args.seed)
    jittered = periods(JITTER, MISSED, args.seed)
    pin_fixed = pinocchio_loop(ctrl, task, args.seconds, fixed).row(ctrl, "pinocchio, fixed")
    pin_jit = pinocchio_loop(ctrl, task, args.seconds, jittered).row(ctrl, "pinocchio, jittered")
    mj_fixed = mujoco_loop(ctrl, task, args.seconds, periods(0.0, 0.0, args.seed), view)
    mj_fixed_row = mj_fixed.row(ctrl, "mujoco, fixed")
    mj_jit = mujoco_loop(ctrl, task, args.seconds, periods(JITTER, MISSED, args.seed))
    mj_jit_row = mj_jit.row(ctrl, "mujoco, jittered")
    pause = PAUSE[1] - PAUSE[0]
    longer = args.seconds + pause
    pin_paused = pinocchio_loop(ctrl, task, longer, fixed, Operator(PAUSE))
    mj_paused = mujoco_loop(
        ctrl, task, longer, periods(0.0, 0.0, args.seed), False, Operator(PAUSE)
    )
    new_goal = np.array(NEW_GOALS[args.robot])
    # a retarget replaces the controller's plan: each retargeted run configures its own
    retargets, retargeted = [], []
    for label, loop in (("pinocchio", pinocchio_loop), ("mujoco", mujoco_loop)):
        mine = loop_controller(task)
        operator = Operator(None, (RETARGET_AT, new_goal))
        rec = loop(mine, task, longer, periods(0.0, 0.0, args.seed), operator=operator)  # type: ignore[operator]
        retargets.append((label, operator))
        retargeted.append(rec.row(mine, f"{label}, retargeted"))
    rows: list[tuple[dict[str, object], dict[str, object], float, float | None]] = [
        (pin_fixed, pin_fixed, 0.0, None),
        (pin_jit, pin_fixed, 0.0, None),
        (mj_fixed_row, pin_fixed, 0.0, None),
        (mj_jit_row, mj_fixed_row, 0.0, None),
        (pin_paused.row(ctrl, "pinocchio, paused"), pin_fixed, pause, None),
        (mj_paused.row(ctrl, "mujoco, paused"), mj_fixed_row, pause, None),
    ]
    for row, ref, (_, operator) in zip(
        retargeted, (pin_fixed, mj_fixed_row), retargets, strict=True
    ):
        assert operator.retargeted is not None
        rows.append((row, ref, 0.0, operator.retargeted[0]))
    print(
        f"{'run':20s} {'updates':>7s} {'longest':>8s} {'state':>8s} {'t_goal s':>9s} "
        f"{'peak e rad':>10s} {'final rad':>9s}  against the fixed period"
    )
    for row, ref, paused, at in rows:
        t_goal = "never" if row["t_goal"] is None else f"{row['t_goal']:.4f}"
        print(
            f"{row['run']:20s} {row['updates']:7d} {1e3 * row['longest']:6.2f}ms "  # type: ignore[operator]
            f"{row['state']:>8s} {t_goal:>9s} {row['peak']:10.3e} {row['final']:9.1e}  "
            f"{compare(row, ref, paused, at)}"
        )
    for rec, label in ((pin_paused, "pinocchio"), (mj_paused, "mujoco")):
        print(
            f"{label}, paused: f* = 0 at {PAUSE[0]:g} s, 1 at {PAUSE[1]:g} s (rate limit "
            f"{ctrl.speed_factor_rate:.3g} 1/s); the arm's largest speed over the pause's last "
            f"0.1 s {rec.speed_between(PAUSE[1] - 0.1, PAUSE[1]):.1e} rad/s"
        )
    for label, operator in retargets:
        at, t_final, dq, dv = operator.retargeted  # type: ignore[misc]
        print(
            f"{label}, retargeted: at {at:.3f} s to {np.array2string(new_goal, separator=', ')}; "
            f"new plan t_f = {t_final:.4f} s; the reference's jump there {dq:.1e} rad, "
            f"{dv:.1e} rad/s"
        )


if __name__ == "__main__":
    main()
