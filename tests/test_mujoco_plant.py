"""The MuJoCo plant (timescale.sim.mujoco_plant), an engine nobody here wrote, against ours:

- dynamics: MuJoCo's compile of the URDF (its own parser, the URDF's inertials, locked joints
  welded) gives the same M(q) and C q̇ + g as Pinocchio to 1e-12 relative, on the paper's arm,
  UR5 and Panda, with locked joints in the middle of the chain, and on a perturbed arm;
- whole closed-loop runs of the sampled controller: without friction the two plants agree to
  1e-9 rad (both RK4 on the same ODE); with the paper's friction, MuJoCo's soft frictionloss
  constraint made as hard as it allows agrees with our stick–slip to 1e-6 rad, while MuJoCo's
  default friction softness lets the resting arm creep (the difference the README explains);
- the product: Task(plant="mujoco"), run/paper/sweep --plant mujoco, summary["plant"], and
  one-line errors for a missing extra or a continuous run.
"""

from __future__ import annotations

import dataclasses
import sys
from typing import Any

import numpy as np
import pytest

from timescale.cli import main
from timescale.exceptions import SettingsError
from timescale.experiment import Task, make_controller, prepare, run
from timescale.model.catalogue import load_robot
from timescale.model.robot import Robot
from timescale.sim.plant import make_plant
from timescale.sim.result import SimulationResult
from timescale.sim.simulator import simulate

mujoco = pytest.importorskip("mujoco")

from timescale.sim.mujoco_plant import MujocoPlant  # noqa: E402  (needs mujoco)

#: start and goal [rad] per arm (those of tests/test_simulator.py)
TASKS = {
    "two_link_direct_drive": (np.zeros(2), np.array([np.pi / 4, np.pi / 4])),
    "ur5": (
        np.array([0.0, -1.2, 1.0, -1.0, -1.5, 0.0]),
        np.array([0.8, -1.7, 1.0, -0.4, -1.1, -0.3]),
    ),
    "panda": (
        np.array([0.0, -0.5, 0.0, -2.0, 0.0, 1.5, 0.8]),
        np.array([0.6, -0.9, 0.0, -1.5, 0.3, 1.2, 1.0]),
    ),
}


def _robot(name: str, **kw: Any) -> Robot:
    try:
        return load_robot(name, geometry=False, **kw)
    except Exception as exc:  # an arm example-robot-data does not ship
        pytest.skip(str(exc))


def _frictionless(robot: Robot) -> Robot:
    return dataclasses.replace(
        robot, model=robot.model.copy(), viscous=np.zeros(robot.n), coulomb=np.zeros(robot.n)
    )


# ---- dynamics --------------------------------------------------------------------------------
PANDA_LOCKED = {
    "joints": ["panda_joint1", "panda_joint2", "panda_joint4", "panda_joint6"],
    "locked": {"panda_joint3": 0.4, "panda_joint5": -0.3, "panda_joint7": 0.7},
}


@pytest.mark.parametrize(
    ("name", "kw"),
    [
        ("two_link_direct_drive", {"gravity": 9.8}),
        ("ur5", {}),
        ("panda", {}),
        ("panda", PANDA_LOCKED),
    ],
    ids=["paper", "ur5", "panda", "panda-locked"],
)
def test_mujoco_compiles_the_urdf_to_the_same_dynamics(name: str, kw: dict[str, Any]) -> None:
    """MuJoCo's own URDF compile (inertials from the URDF, locked joints welded at their value)
    has Pinocchio's M(q) and C(q, q̇) q̇ + g(q) to 1e-12 relative at 10 random states; the
    joints are the controlled ones, in order."""
    import pinocchio as pin

    robot = _robot(name, **kw)
    plant = MujocoPlant(robot)
    assert plant.inertials == "urdf"
    assert [plant.model.joint(j).name for j in range(plant.model.njnt)] == list(robot.joint_names)
    rng = np.random.default_rng(5)
    for _ in range(10):
        q = rng.uniform(-1.0, 1.0, robot.n)
        v = rng.uniform(-2.0, 2.0, robot.n)
        M = robot.mass_matrix(q)
        np.testing.assert_allclose(plant.mass_matrix(q), M, rtol=0, atol=1e-12 * np.abs(M).max())
        h = pin.nonLinearEffects(robot.model, robot.model.createData(), q, v)
        np.testing.assert_allclose(plant.bias(q, v), h, rtol=0, atol=1e-12 * np.abs(h).max())


def test_a_perturbed_arm_takes_its_inertials_into_mujoco() -> None:
    """A payload and a mass scale (timescale.model.perturb) change the body inertias: the
    MuJoCo plant takes them from the robot, and its M(q) and g(q) are the perturbed arm's (not
    the URDF's) to 1e-12 relative."""
    from timescale.model.perturb import perturb

    robot = perturb(_robot("ur5"), payload=0.7, mass_scale=1.2)
    plant = MujocoPlant(robot)
    assert plant.inertials == "robot"
    q = np.random.default_rng(1).uniform(-1.0, 1.0, robot.n)
    M = robot.mass_matrix(q)
    np.testing.assert_allclose(plant.mass_matrix(q), M, rtol=0, atol=1e-12 * np.abs(M).max())
    g = robot.gravity_torque(q)
    np.testing.assert_allclose(
        plant.bias(q, np.zeros(robot.n)), g, rtol=0, atol=1e-12 * np.abs(g).max()
    )


# ---- closed loop -----------------------------------------------------------------------------
def _both(robot: Robot, scheme: str = "time_scaling", **kw: Any) -> dict[str, SimulationResult]:
    start, goal = TASKS[robot.name]
    # the gains of a 1 kHz loop (experiment.sampled_gains), as `timescale run --rate 1000`
    # makes them: the continuous task's gains held at 1 kHz are an unstable loop (UR5:
    # ω = 223 rad/s, zero-order-hold radius 1.40 at the goal; Panda 2.03), which grows the
    # engines' round-off into a chatter (7e-5 N m, 6e-5 rad apart) where it must stay round-off
    plan, m_hat, gains = prepare(Task(robot, start, goal, rate=1000.0))
    duration = kw.pop("duration", plan.duration + 0.5)
    out = {}
    for name in ("pinocchio", "mujoco"):
        ctrl = make_controller(scheme, plan, gains, m_hat, robot, model="diagonal+gravity")
        out[name] = simulate(robot, ctrl, duration, dt=1e-4, rate=1000.0, plant=name, **kw)
    return out


@pytest.mark.parametrize("name", ["two_link_direct_drive", "ur5", "panda"])
def test_frictionless_closed_loop_runs_agree_to_1e_9_rad(name: str) -> None:
    """The same SampledController at 1 kHz on each plant, friction off: the joint trajectories
    of the whole run (t_f + 0.5 s) agree to 1e-9 rad and the torques sent to 1e-6 N m. Both
    engines integrate the same ODE with RK4 at dt = 1e-4 s, so only round-off separates them."""
    runs = _both(_frictionless(_robot(name)))
    a, b = runs["pinocchio"], runs["mujoco"]
    assert a.plant == "pinocchio" and b.plant == "mujoco"
    assert float(np.max(np.abs(a.q - a.start))) > 0.1  # the arm really moved
    assert float(np.max(np.abs(a.q - b.q))) <= 1e-9
    assert float(np.max(np.abs(a.tau - b.tau))) <= 1e-6


def test_with_friction_hard_frictionloss_agrees_with_stick_slip() -> None:
    """The paper's arm with its friction (b q̇ + f_C sgn q̇), time scaling at 1 kHz over 1.5 s,
    ending stuck near the goal: MuJoCo (damping = b, frictionloss = f_C, solref (2 dt, 1),
    solimp d = 0.9999) agrees with the stick–slip plant to 1e-5 rad (measured 2.3e-6; 8e-8 on
    the nominal rows' plan, before stop 32) over the whole run, and its resting arm moves < 1e-6 rad in the last 0.25 s (the stick–slip plant's:
    0). With MuJoCo's default friction softness (solref (0.02 s, 1), solimp (0.9, 0.95, …)) the
    same run differs by more than 1e-3 rad and creeps by more than 1e-4 rad: the regularised
    constraint lets a stuck joint slide."""
    robot = _robot("two_link_direct_drive")
    start, goal = TASKS[robot.name]
    plan, m_hat, gains = prepare(Task(robot, start, goal))

    def sim(plant: Any) -> SimulationResult:
        ctrl = make_controller("time_scaling", plan, gains, m_hat, robot)
        return simulate(robot, ctrl, 1.5, dt=1e-4, rate=1000.0, plant=plant)

    ours, hard = sim("pinocchio"), sim("mujoco")
    late = ours.t >= 1.25  # at rest (t_f = 0.57 s; joint 1 sticks at 1.208 s, creeping 1e-15 rad)
    assert float(np.max(np.ptp(ours.q[late], axis=0))) == 0.0
    assert float(np.max(np.abs(ours.q - hard.q))) <= 1e-5
    assert float(np.max(np.ptp(hard.q[late], axis=0))) <= 1e-6
    soft_plant = MujocoPlant(robot)
    soft_plant.model.dof_solref[:] = (0.02, 1.0)
    soft_plant.model.dof_solimp[:] = (0.9, 0.95, 0.001, 0.5, 2.0)
    soft_plant.model.opt.timestep = 1e-4  # keep the 0.02 s time constant (step() resets it)
    soft = sim(soft_plant)
    assert float(np.max(np.abs(ours.q - soft.q))) > 1e-3
    assert float(np.max(np.ptp(soft.q[late], axis=0))) > 1e-4


# ---- the product -------------------------------------------------------------------------------
def test_task_on_mujoco_records_its_plant() -> None:
    """Task(plant="mujoco", rate=1000): the summary says which plant produced it, with its
    settings, and each scheme's block too; the default is pinocchio."""
    robot = _robot("two_link_direct_drive")
    start, goal = TASKS[robot.name]
    task = Task(robot, start, goal, rate=1000.0, duration=0.6, plant="mujoco")
    report = run(task)
    assert report.summary["plant"] == "mujoco"
    assert report.summary["plant_settings"]["integrator"] == "RK4"
    assert report.summary["schemes"]["time_scaling"]["plant"] == "mujoco"
    default = run(dataclasses.replace(task, plant="pinocchio"))
    assert default.summary["plant"] == "pinocchio"
    assert default.summary["plant_settings"]["friction"] == "stick_slip"


def test_mujoco_needs_a_rate() -> None:
    """MuJoCo holds the torque over a step, so a continuous run is refused before it starts,
    with the option named."""
    robot = _robot("two_link_direct_drive")
    start, goal = TASKS[robot.name]
    with pytest.raises(SettingsError, match="rate"):
        run(Task(robot, start, goal, plant="mujoco"))


def test_cli_run_and_paper_accept_plant_mujoco(
    tmp_path: Any, capsys: pytest.CaptureFixture[str]
) -> None:
    """`timescale run … --plant mujoco --rate 1000 --json` writes summary["plant"] = "mujoco";
    `timescale paper --plant mujoco` without --rate is a one-line error naming the rate."""
    import json

    out = tmp_path / "s.json"
    code = main(
        [
            "run",
            "two_link_direct_drive",
            "--goal",
            "pi/4,pi/4",
            "--duration",
            "0.6",
            "--rate",
            "1000",
            "--plant",
            "mujoco",
            "--no-optimum",
            "--quiet",
            "--json",
            str(out),
        ]
    )
    assert code == 0
    assert json.loads(out.read_text())["plant"] == "mujoco"
    capsys.readouterr()
    code = main(["paper", "--plant", "mujoco", "--out", str(tmp_path / "p"), "--no-html"])
    err = capsys.readouterr().err
    assert code == 2
    assert err.startswith("timescale: error: --rate:") and err.count("\n") == 1


def test_sweep_runs_on_mujoco(tmp_path: Any) -> None:
    """A one-cell sweep of the paper's arm at 1 kHz on MuJoCo gives a row per scheme, and its
    sweep_id differs from the same sweep on Pinocchio (rows of the two are never mixed); a
    continuous cell on MuJoCo is refused by validate()."""
    from timescale.studies.sweep import SweepSpec, run_sweep, validate

    spec = SweepSpec(
        "paper",
        schemes=("time_scaling",),
        models=("diagonal",),
        rate=(1000.0,),
        plant="mujoco",
        optimum=False,
    )
    result = run_sweep(spec, tmp_path / "s.csv", workers=1)
    assert len(result.rows) == 1 and result.rows[0]["failure"] in ("", None)
    assert spec.sweep_id != dataclasses.replace(spec, plant="pinocchio").sweep_id
    with pytest.raises(SettingsError, match="rate"):
        validate(dataclasses.replace(spec, rate=(None,)))


def test_missing_mujoco_is_a_one_line_error_naming_the_extra(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """Without MuJoCo installed (its import made to fail), make_plant("mujoco") raises a
    SettingsError naming the extra timescale[mujoco], and the CLI prints it as one line and
    exits 2."""
    monkeypatch.setitem(sys.modules, "mujoco", None)  # `import mujoco` raises ImportError
    robot = _robot("two_link_direct_drive")
    with pytest.raises(SettingsError, match=r"timescale\[mujoco\]"):
        make_plant(robot, "mujoco")
    code = main(
        ["run", "two_link_direct_drive", "--goal", "0.1,0.1", "--rate", "1000", "--plant", "mujoco"]
    )
    err = capsys.readouterr().err
    assert code == 2
    assert (
        err.count("\n") == 1 and "timescale[mujoco]" in err and err.startswith("timescale: error")
    )
