"""Drive the time-scaling controller from a paced real-time loop, as on a robot.

The simulator stands in for the robot: every period the loop reads (q, q̇) from it, calls
``SampledController.step(q, q̇)`` and writes the torque back; the "robot" then integrates its
dynamics (Pinocchio ABA with the URDF friction, RK4 substeps) over one period with the torque
held. The loop is paced with ``time.perf_counter`` (sleep, then spin for the last 0.3 ms),
and every period whose work (controller step + the simulated arm's integration, both on this
thread) ends after its deadline is counted as a miss::

    python examples/realtime_loop.py                      # the paper's arm, 1 kHz, paper's law
    python examples/realtime_loop.py --model full --arrival
    python examples/realtime_loop.py --robot ur5 --model diagonal+gravity --arrival --rate 500
    python examples/realtime_loop.py --no-pace            # as fast as possible (no deadlines)

On a real arm, replace ``SimulatedArm`` by the robot's driver: ``read()`` returns the measured
joint positions [rad] and velocities [rad/s], ``write(tau)`` sends torques [N m].
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import pinocchio as pin

from timescale import (
    Arrival,
    Robot,
    SampledController,
    Task,
    make_controller,
    prepare,
    standard_cases,
)


class SimulatedArm:
    """A stand-in for the robot: the true dynamics of eq. (1), advanced one period at a time."""

    def __init__(self, robot: Robot, q0: np.ndarray, period: float, substeps: int = 5) -> None:
        self.robot = robot
        self.data = robot.model.createData()
        self.q = np.array(q0, dtype=float)
        self.v = np.zeros(robot.n)
        self.tau = np.zeros(robot.n)
        self.h = period / substeps
        self.substeps = substeps

    def read(self) -> tuple[np.ndarray, np.ndarray]:
        """The measured joint positions [rad] and velocities [rad/s]."""
        return self.q.copy(), self.v.copy()

    def write(self, tau: np.ndarray) -> None:
        """The torque [N m] to hold from now on."""
        self.tau = np.asarray(tau, dtype=float).copy()

    def advance(self) -> None:
        """Integrate the arm over one period with the torque held (RK4)."""
        r, h, tau = self.robot, self.h, self.tau

        def acc(q: np.ndarray, v: np.ndarray) -> np.ndarray:
            return pin.aba(r.model, self.data, q, v, tau - r.viscous * v - r.coulomb * np.sign(v))

        q, v = self.q, self.v
        for _ in range(self.substeps):
            a1 = acc(q, v)
            q2, v2 = q + h / 2 * v, v + h / 2 * a1
            a2 = acc(q2, v2)
            q3, v3 = q + h / 2 * v2, v + h / 2 * a2
            a3 = acc(q3, v3)
            q4, v4 = q + h * v3, v + h * a3
            a4 = acc(q4, v4)
            q = q + h / 6 * (v + 2 * v2 + 2 * v3 + v4)
            v = v + h / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
        self.q, self.v = q, v


def wait_until(deadline: float, spin: float = 3e-4) -> None:
    """Sleep until ``spin`` seconds before the deadline, then busy-wait (perf_counter clock)."""
    remaining = deadline - time.perf_counter()
    if remaining > spin:
        time.sleep(remaining - spin)
    while time.perf_counter() < deadline:
        pass


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="paper", choices=[c.name for c in standard_cases()])
    parser.add_argument("--model", default="diagonal", help="diagonal | diagonal+gravity | full")
    parser.add_argument("--arrival", action="store_true", help="enable the arrival option")
    parser.add_argument("--rate", type=float, default=1000.0, help="control rate [Hz]")
    parser.add_argument("--duration", type=float, default=1.5, help="longest run [s]")
    parser.add_argument("--goal-tol", type=float, default=1e-4, help="done band [rad]")
    parser.add_argument("--no-pace", action="store_true", help="do not wait for the clock")
    parser.add_argument(
        "--substeps", type=int, default=5, help="RK4 steps of the simulated arm per period"
    )
    args = parser.parse_args()

    case = next(c for c in standard_cases() if c.name == args.robot)
    robot = case.robot()
    task = Task(
        robot,
        case.start,
        case.goal,
        nominal_inertia=case.nominal_inertia,
        gains=case.gains(),
        model=args.model,
        arrival=Arrival() if args.arrival else None,
    )
    plan, m_hat, gains = prepare(task)
    controller = make_controller(
        "time_scaling", plan, gains, m_hat, robot, args.model, arrival=task.arrival
    )
    period = 1.0 / args.rate
    loop = SampledController(controller, period, goal_tol=args.goal_tol, rest_tol=1e-2)
    arm = SimulatedArm(robot, case.start, period, max(1, args.substeps))

    steps = int(round(args.duration / period))
    misses = 0
    step_times = []
    done_at = None
    start = time.perf_counter()
    deadline = start
    periods = 0
    for _ in range(steps):
        periods += 1
        deadline += period
        q, v = arm.read()
        t0 = time.perf_counter()
        tau = loop.step(q, v)
        step_times.append(time.perf_counter() - t0)
        arm.write(tau)
        arm.advance()  # the robot moves during the period (here: simulated, on this thread)
        if loop.done and done_at is None:
            done_at = loop.t
        if done_at is not None and loop.t is not None and loop.t >= done_at + 0.1:
            break  # done for 0.1 s: the motion is over
        if not args.no_pace:
            if time.perf_counter() > deadline:
                misses += 1
                deadline = time.perf_counter()  # resynchronise instead of catching up
            else:
                wait_until(deadline)
    wall = time.perf_counter() - start
    st = np.array(step_times) * 1e6
    q, _ = arm.read()
    print(
        f"{args.robot}: model {args.model}, {'arrival' if args.arrival else 'paper law'}, "
        f"{args.rate:g} Hz, plan t_f = {plan.duration:.4f} s"
    )
    print(f"periods run: {periods} in {wall:.3f} s wall; deadline misses: {misses}")
    print(f"controller step: mean {st.mean():.0f} µs, max {st.max():.0f} µs")
    print(
        "done (within {:g} rad, at rest) at t = {}".format(
            args.goal_tol, "never" if done_at is None else f"{done_at:.4f} s"
        )
    )
    print(f"final distance to the goal: {np.max(np.abs(plan.path.goal - q)):.2e} rad")


if __name__ == "__main__":
    main()
