"""Generate ``reference_00479ec.npz``: trajectories of the code at commit 00479ec.

The lean simulation path must reproduce these to 1e-12 (tests/test_speed.py). Run it against an
export of that commit, never against the working tree::

    git archive 00479ec | tar -x -C /tmp/ref00479ec
    PYTHONPATH=/tmp/ref00479ec python tests/data/make_reference.py tests/data/reference_00479ec.npz

Cases: the paper's Section 6 (every scheme, continuous, and tracking/time scaling sampled at
1 kHz) and every bench motion of ``timescale bench`` (paper, UR5, Panda; every scheme × nominal
model), as the bench quality section ran them then. Every
``EVERY``-th logged sample is stored (q, q̇, τ, τ_cmd, the path parameter, c).
"""

from __future__ import annotations

import dataclasses
import subprocess
import sys

import numpy as np

EVERY = 100


def main(out: str) -> None:
    from timescale.experiment import ALL_SCHEMES, Task, prepare, run
    from timescale.studies import bench, paper

    store: dict[str, np.ndarray] = {}

    def keep(name: str, res: object) -> None:
        idx = np.unique(np.r_[np.arange(0, res.t.size, EVERY), res.t.size - 1])  # type: ignore[attr-defined]
        for field in ("t", "q", "v", "tau", "tau_cmd", "path_parameter", "scale"):
            store[f"{name}|{field}"] = np.asarray(getattr(res, field))[idx]
        print(name, res.t.size, flush=True)  # type: ignore[attr-defined]

    robot = paper.paper_robot()
    for rate in (None, 1000.0):
        task = paper.paper_task(robot, rate=rate)
        if rate is not None:
            task = dataclasses.replace(task, schemes=("tracking", "time_scaling"))
        report = run(task)
        for scheme, res in report.results.items():
            keep(f"paper6|{scheme}|{rate}", res)
    for name in ("paper", "ur5", "panda"):
        arm = bench.bench_arm(name)
        robot = arm.load()
        for k, (start, goal) in enumerate(arm.motions):
            start, goal = np.array(start), np.array(goal)
            base = Task(
                robot=robot,
                start=start,
                goal=goal,
                schemes=ALL_SCHEMES,
                nominal_inertia=None
                if arm.nominal_inertia is None
                else np.array(arm.nominal_inertia),
                gains=arm.gains(robot, start, goal),
                dt=bench.DT,
            )
            duration = max(2.0, 2.5 * prepare(base)[0].duration)
            for model in bench.MODELS:
                report = run(dataclasses.replace(base, model=model, duration=duration))
                for scheme, res in report.results.items():
                    keep(f"bench|{name}|{k}|{model}|paper|{scheme}", res)
    commit = subprocess.run(
        ["git", "-C", "/work/main", "rev-parse", "00479ec"], capture_output=True, text=True
    ).stdout.strip()
    store["__commit__"] = np.array(commit)
    np.savez_compressed(out, **store)


if __name__ == "__main__":
    main(sys.argv[1])
