"""The MuJoCo plant (``plant="mujoco"``, the optional extra ``timescale[mujoco]``).

A second, independent physics engine for the true arm: MuJoCo compiles the robot's URDF itself
and integrates it, driven by the same :class:`~timescale.control.sampled.SampledController`
as the Pinocchio plant (sampled control only: the torque is held over each step).

How the URDF becomes a MuJoCo model (:func:`mjcf_model`):

- geometry is stripped (``<visual>``, ``<collision>``: the plant needs no mesh), and so are
  ``<transmission>``, ``<gazebo>`` and ``<mimic>``; MuJoCo's URDF compiler runs with
  ``<compiler discardvisual="true" inertiafromgeom="false" fusestatic="true"/>``, so every
  body keeps the URDF's own ``<inertial>`` and links without a joint are fused into their parent
  (as Pinocchio's model merges them);
- the joints the project locks (:attr:`Robot.locked <timescale.model.robot.Robot.locked>`) are
  welded: made ``fixed`` at their locked value (the rotation, or translation, composed into the
  joint's ``<origin>``);
- joint limits and contacts are disabled (Pinocchio's ABA has neither), gravity is the robot's;
- if the robot's body inertias differ from the URDF's (a perturbed arm of
  :mod:`timescale.model.perturb`), the moving bodies' inertials are set from the robot.

Friction: MuJoCo's own, set from the robot (``robot.viscous``, ``robot.coulomb``): ``damping``
= b (a passive force −b q̇, evaluated at every RK4 stage) and ``frictionloss`` = f_C, which
MuJoCo treats as a soft constraint solved at every stage: a stuck joint creeps at a velocity set
by the constraint's regularisation. With MuJoCo's default friction solref (0.02 s, 1) and
solimp (0.9, 0.95, …) the paper's arm creeps ~5e-4 rad in 0.5 s at rest; the plant therefore
makes the friction constraint as hard as MuJoCo allows: solref = (2 dt, 1) (the shortest time
constant MuJoCo's docs advise, two steps) and solimp = (0.9999, 0.9999, 0.001, 0.5, 2), which
brings the creep to ~2e-8 rad in 0.5 s. Solver settings (:data:`SETTINGS`): integrator RK4,
timestep = the simulator's dt, Newton solver, tolerance 1e-12, 100 iterations.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np
import pinocchio as pin

from timescale.exceptions import RobotLoadError
from timescale.model.robot import Robot

if TYPE_CHECKING:  # plant.py imports this module lazily: no run-time import back
    from timescale.sim.plant import Inputs

#: the solver settings the plant runs with (stated in the summary)
SETTINGS: dict[str, Any] = {
    "integrator": "RK4",
    "solver": "Newton",
    "tolerance": 1e-12,
    "iterations": 100,
    "friction": "damping = b, frictionloss = f_C (soft constraint)",
    "friction_solref": ["2 dt", 1.0],
    "friction_solimp": [0.9999, 0.9999, 0.001, 0.5, 2.0],
}

#: MuJoCo's solimp for the friction constraints (its hardest impedance, d = 0.9999)
FRICTION_SOLIMP = (0.9999, 0.9999, 0.001, 0.5, 2.0)


def _axis(joint: ET.Element) -> np.ndarray:
    el = joint.find("axis")
    text = "1 0 0" if el is None else el.get("xyz", "1 0 0")
    axis = np.array([float(x) for x in text.split()])
    return axis / np.linalg.norm(axis)


def _origin(joint: ET.Element) -> pin.SE3:
    el = joint.find("origin")
    xyz = (
        np.zeros(3) if el is None else np.array([float(x) for x in el.get("xyz", "0 0 0").split()])
    )
    rpy = (
        np.zeros(3) if el is None else np.array([float(x) for x in el.get("rpy", "0 0 0").split()])
    )
    return pin.SE3(pin.rpy.rpyToMatrix(rpy), xyz)


def urdf_for_mujoco(robot: Robot) -> str:
    """The robot's URDF text as MuJoCo should compile it (see the module docstring)."""
    try:
        root = ET.parse(robot.source).getroot()
    except (OSError, ET.ParseError) as exc:
        raise RobotLoadError(robot.source, f"cannot be read for MuJoCo ({exc})") from None
    for link in root.iter("link"):
        for tag in ("visual", "collision"):
            for el in link.findall(tag):
                link.remove(el)
    for tag in ("transmission", "gazebo", "mujoco"):
        for el in root.findall(tag):
            root.remove(el)
    for joint in root.findall("joint"):
        for el in joint.findall("mimic"):
            joint.remove(el)
        name = joint.get("name", "")
        if name not in robot.locked:
            continue
        value = float(robot.locked[name])
        kind = joint.get("type", "")
        axis = _axis(joint)
        if kind == "prismatic":
            motion = pin.SE3(np.eye(3), value * axis)
        else:  # revolute or continuous
            motion = pin.SE3(pin.AngleAxis(value, axis).matrix(), np.zeros(3))
        placed = _origin(joint) * motion
        for el in joint.findall("origin"):
            joint.remove(el)
        origin = ET.SubElement(joint, "origin")
        origin.set("xyz", " ".join(repr(float(x)) for x in placed.translation))
        origin.set("rpy", " ".join(repr(float(x)) for x in pin.rpy.matrixToRpy(placed.rotation)))
        joint.set("type", "fixed")
        for tag in ("limit", "axis", "dynamics", "safety_controller", "calibration"):
            for el in joint.findall(tag):
                joint.remove(el)
    mj = ET.SubElement(root, "mujoco")
    ET.SubElement(mj, "compiler", discardvisual="true", inertiafromgeom="false", fusestatic="true")
    return ET.tostring(root, encoding="unicode")


def mjcf_model(robot: Robot, dt: float = 1e-4) -> tuple[Any, bool]:
    """A compiled ``mujoco.MjModel`` of ``robot``: its URDF, locked joints welded, the robot's
    gravity and friction, limits and contacts off, RK4 at ``dt`` [s] (:data:`SETTINGS`); and
    whether the body inertials had to be taken from the robot (it differs from its URDF)."""
    import mujoco

    try:
        m = mujoco.MjModel.from_xml_string(urdf_for_mujoco(robot))
    except ValueError as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else "compile error"
        raise RobotLoadError(robot.source, f"MuJoCo cannot compile it: {first}") from None
    names = [m.joint(j).name for j in range(m.njnt)]
    if names != list(robot.joint_names) or m.nv != robot.n or m.nq != robot.n:
        raise RobotLoadError(
            robot.source,
            f"MuJoCo's joints {names} are not the controlled joints {list(robot.joint_names)}",
        )
    m.opt.timestep = dt
    m.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    m.opt.solver = mujoco.mjtSolver.mjSOL_NEWTON
    m.opt.tolerance = SETTINGS["tolerance"]
    m.opt.iterations = SETTINGS["iterations"]
    m.opt.gravity[:] = (0.0, 0.0, -robot.gravity)
    off = mujoco.mjtDisableBit
    m.opt.disableflags |= int(off.mjDSBL_LIMIT) | int(off.mjDSBL_CONTACT)
    m.opt.disableflags |= int(off.mjDSBL_AUTORESET)  # a NaN must reach the simulator's check
    m.dof_damping[:] = robot.viscous
    m.dof_frictionloss[:] = robot.coulomb
    m.dof_armature[:] = 0.0
    m.dof_solref[:] = (2.0 * dt, 1.0)
    m.dof_solimp[:] = FRICTION_SOLIMP
    return m, _set_inertias(m, robot)


def _body_inertia(m: Any, b: int) -> pin.Inertia:
    """Body b's inertia as a Pinocchio Inertia in the body frame (mass, CoM, inertia at CoM)."""
    R = pin.Quaternion(*m.body_iquat[b]).matrix()  # MuJoCo (w, x, y, z) = Pinocchio's order
    return pin.Inertia(
        float(m.body_mass[b]), m.body_ipos[b].copy(), R @ np.diag(m.body_inertia[b]) @ R.T
    )


def _set_inertias(m: Any, robot: Robot) -> bool:
    """Keep MuJoCo's inertials where they match the robot's; otherwise (a perturbed robot)
    write the robot's into the body of each joint (principal axes by eigendecomposition).
    True if any was written."""
    import mujoco

    changed = False
    for j in range(m.njnt):
        b = int(m.jnt_bodyid[j])
        mine = robot.model.inertias[j + 1]
        theirs = _body_inertia(m, b)
        scale = max(1.0, float(np.max(np.abs(mine.matrix()))))
        if np.max(np.abs(mine.matrix() - theirs.matrix())) <= 1e-9 * scale:
            continue
        changed = True
        w, V = np.linalg.eigh(mine.inertia)
        if np.linalg.det(V) < 0:
            V[:, 0] = -V[:, 0]
        q = pin.Quaternion(V)
        m.body_mass[b] = mine.mass
        m.body_ipos[b] = mine.lever
        m.body_inertia[b] = np.maximum(w, 0.0)
        m.body_iquat[b] = (q.w, q.x, q.y, q.z)
    if changed:
        mujoco.mj_setConst(m, mujoco.MjData(m))
    return changed


class MujocoPlant:
    """The true arm simulated by MuJoCo (module docstring), for a torque held over each step.

    ``advance`` evaluates ``inputs`` once, at the step's start, and holds that torque (clipped
    to the robot's [τ^min, τ^max]) over the step; the simulator therefore runs it in sampled
    mode only (:attr:`continuous` is False).
    """

    name: ClassVar[str] = "mujoco"
    continuous: ClassVar[bool] = False

    def __init__(self, robot: Robot, dt: float = 1e-4) -> None:
        import mujoco

        self._mj = mujoco
        self.robot = robot
        self.n = robot.n
        self.model, from_robot = mjcf_model(robot, dt)
        #: where the inertials come from: "urdf" (MuJoCo's compiler) or "robot" (perturbed)
        self.inertials = "robot" if from_robot else "urdf"
        self.data = mujoco.MjData(self.model)
        self._lo = robot.torque_min.copy()
        self._hi = robot.torque_max.copy()

    def summary(self) -> dict[str, Any]:
        """Engine, version, friction model and solver settings, for the run's summary."""
        return {
            "name": self.name,
            "version": self._mj.__version__,
            "inertials": self.inertials,
            **SETTINGS,
        }

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """MuJoCo's M(q) [kg m²], shape (n, n) (for cross-checks)."""
        d = self.data
        d.qpos[:] = q
        d.qvel[:] = 0.0
        self._mj.mj_forward(self.model, d)
        M = np.zeros((self.n, self.n))
        self._mj.mj_fullM(self.model, d, M)
        return M

    def bias(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """MuJoCo's C(q, q̇) q̇ + g(q) [N m], shape (n,) (``qfrc_bias``)."""
        d = self.data
        d.qpos[:] = q
        d.qvel[:] = v
        self._mj.mj_forward(self.model, d)
        return d.qfrc_bias.copy()

    def step(
        self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, dt: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """(q, q̇) after one MuJoCo step of ``dt`` [s] under the held torque ``tau`` [N m]."""
        m, d = self.model, self.data
        if m.opt.timestep != dt:  # the friction constraint's time constant follows the step
            m.opt.timestep = dt
            m.dof_solref[:, 0] = 2.0 * dt
        d.qpos[:] = q
        d.qvel[:] = v
        d.qfrc_applied[:] = np.clip(tau, self._lo, self._hi)
        self._mj.mj_step(m, d)
        return d.qpos.copy(), d.qvel.copy()

    def advance(
        self,
        t: float,
        x: np.ndarray,
        h: float,
        inputs: Inputs,
        first: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> np.ndarray:
        """x = (q, q̇) after ``h`` [s] under the torque ``inputs(t, x)`` held over the step."""
        n = self.n
        tau = (inputs(t, x) if first is None else first)[0]
        q, v = self.step(x[:n], x[n : 2 * n], tau, h)
        out = np.concatenate((q, v))
        if not math.isfinite(out @ out):
            out[:] = math.nan
        return out
