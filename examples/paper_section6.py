"""Reproduce Section 6 of the paper through the Python API, step by step.

    python examples/paper_section6.py [output-folder]      (default: ./paper-out)

The paper (Moreno-Valenzuela, "Time-scaling of trajectories for point-to-point robotic tasks",
ISA Transactions 2006) moves a two-link direct-drive arm from q = (0, 0) to (π/4, π/4) rad in
minimum time under torque limits of ±45 and ±4 N m, and compares three controllers: plain
trajectory tracking (eq. 22), Dahl and Nielsen's scheme (eqs. 38–42) and the proposed dynamic
time scaling (eqs. 28, 33–35). This script does the same, then prints the comparison table and
saves a figure of the tracking errors and of c(t) (the paper's Figs. 6 and 7).

``timescale paper`` runs the same thing from the command line; this file shows the pieces.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

from timescale import (
    DahlNielsenController,
    Diagonal,
    Gains,
    Limits,
    LinePath,
    Report,
    TimeScalingController,
    TrackingController,
    error_figure,
    format_table,
    load_robot,
    make_summary,
    paper_task,
    plan_bang_bang,
    reproduction_rows,
    scale_figure,
    simulate,
)


def main(out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)

    # 1. The true arm: the Appendix model (Table 1 and its friction), shipped as a URDF.
    #    The paper uses g = 9.8 m/s²; the torque limits ±45, ±4 N m are the URDF's efforts.
    robot = load_robot("two_link_direct_drive", gravity=9.8)

    # 2. The straight path q_d(s) = a s + b of eq. (5). The normalisation makes the paper's
    #    path exact: a = (1, 1), b = (-1, -1), s from 1 to 1 + π/4.
    path = LinePath.between(np.array([0.0, 0.0]), np.array([math.pi / 4, math.pi / 4]))

    # 3. The time-optimal plan for the nominal model m̂_i q̈_i = τ_i (eq. 4) with the paper's
    #    m̂ = (2.0, 0.1): bang-bang s̈ (eq. 12), switching at t_s = 0.1868 s, arriving at t_f.
    #    The paper has torque limits alone (no velocity or acceleration limit).
    m_hat = np.array([2.0, 0.1])
    limits = Limits.torque_only(robot.torque_min, robot.torque_max, robot.joint_names)
    plan = plan_bang_bang(path, m_hat, limits)
    print(
        f"plan: s_dd_max = {plan.sdd_max:g}, t_s = {plan.t_switch:.4f} s, "
        f"t_f = {plan.duration:.4f} s"
    )

    # 4. The three controllers. All use the paper's gains (eq. 37: k_p = 4000, k_v = 10;
    #    k_pc = 2500, k_vc = 100 for time scaling; α = 5000 for Dahl-Nielsen), the same
    #    diagonal nominal model (feedforward m̂ ∘ a times the path acceleration), and all
    #    saturate what they send at the plan's torque limits (eq. 2).
    gains = Gains.paper(2)
    nominal = Diagonal(m_hat, path.a)
    controllers = [
        TrackingController(plan, gains, nominal, limits),
        DahlNielsenController(plan, gains, nominal, limits),
        TimeScalingController(plan, gains, nominal, limits),
    ]

    # 5. Simulate each on the true arm for 1 s (RK4, dt = 1e-4 s, continuous control as in the
    #    paper; pass rate=1000.0 for a 1 kHz sampled controller instead).
    results = {c.scheme: simulate(robot, c, duration=1.0, dt=1e-4) for c in controllers}

    # 6. Compare with the paper: pack everything into a Report (what timescale.run returns) so
    #    that the paper helpers (reproduction_rows, format_table) can build the table.
    task = paper_task(robot)
    summary = make_summary(task, plan, m_hat, gains, results)
    report = Report(task, plan, m_hat, gains, results, summary, nominal_plan=plan)
    print()
    print(format_table(reproduction_rows(report)))

    # 7. The tracking errors (each against its scheme's own reference, Section 6.4) and the
    #    time-scaling factor c(t): it dips below 1 while the torques saturate, then returns to 1.
    ts = summary["schemes"]["time_scaling"]
    print(f"\ntime scaling: c_min = {ts['c_min']:.3f}, final c = {ts['c_final']:.6f}")
    figures = [
        error_figure(results, out / "errors.png"),
        scale_figure(results["time_scaling"], out / "scale.png"),
    ]
    for f in figures:
        print(f"wrote {f}")


if __name__ == "__main__":
    main(Path(sys.argv[1] if len(sys.argv) > 1 else "paper-out"))
