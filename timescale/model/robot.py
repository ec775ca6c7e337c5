"""Robot models: loading a URDF by path or name, joint selection, limits, friction, true dynamics.

The true arm is a Pinocchio model of the controlled joints only (the others locked with
:func:`pinocchio.buildReducedModel`), with the viscous and Coulomb friction of the URDF's
``<dynamics damping friction>`` tags added to what Pinocchio's RNEA/ABA compute, eq. (1):

    M(q) q̈ + C(q, q̇) q̇ + g(q) + f(q̇) = τ,     f_i(q̇) = b_i q̇_i + f_Ci sgn(q̇_i).

Names resolve to this project's ``robots/`` first (shipped in the wheel as ``timescale.robots``),
then to the URDFs of the ``example-robot-data`` package, found through its distribution metadata.
"""

from __future__ import annotations

import dataclasses
import importlib.metadata
import importlib.resources
import math
import os
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import cache, lru_cache
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from timescale.exceptions import (
    ConfigurationError,
    JointNameError,
    LimitError,
    MimicJointError,
    ModelError,
    RobotLoadError,
    SettingsError,
    TimescaleError,
    UnknownRobotError,
    UnsupportedJointError,
)

#: Standard gravity [m/s^2]; the paper's example uses 9.8.
STANDARD_GRAVITY = 9.81

_REVOLUTE = ("JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned")
_PRISMATIC = ("JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned")
_URDF_TYPE = {  # Pinocchio's joint model -> the URDF word a user recognises
    "JointModelRUBX": "continuous",
    "JointModelRUBY": "continuous",
    "JointModelRUBZ": "continuous",
    "JointModelRevoluteUnboundedUnaligned": "continuous",
    "JointModelFreeFlyer": "floating",
    "JointModelPlanar": "planar",
    "JointModelSpherical": "spherical",
    "JointModelSphericalZYX": "spherical",
    "JointModelComposite": "composite",
}

#: Joints locked by default when no ``joints`` are selected: grippers are not part of the arm.
_DEFAULT_LOCK = re.compile(r"finger|gripper", re.IGNORECASE)

_ERD = "example-robot-data"
#: Short names for the arms of example-robot-data whose file stem is not the obvious name.
_ERD_ALIASES = {
    "ur3": "ur_description/urdf/ur3_robot.urdf",
    "ur5": "ur_description/urdf/ur5_robot.urdf",
    "ur10": "ur_description/urdf/ur10_robot.urdf",
    "panda": "panda_description/urdf/panda.urdf",
    "z1": "z1_description/urdf/z1.urdf",
    "kinova": "kinova_description/robots/kinova.urdf",
    "xarm7": "xarm_description/urdf/xarm7.urdf",
}


@dataclass(frozen=True, eq=False)
class Robot:
    """A fixed-base arm of ``n`` 1-DOF joints and its true dynamics.

    Joint-space arrays are 1-D of length ``n`` in the order of :attr:`joint_names`; SI units
    (rad or m, s, N m or N).
    """

    name: str
    source: str  #: the URDF file it came from
    model: pin.Model  #: reduced model: controlled joints only, nq == nv == n
    visual_model: pin.GeometryModel | None
    collision_model: pin.GeometryModel | None
    package_dirs: tuple[str, ...]
    joint_names: tuple[str, ...]
    joint_kinds: tuple[str, ...]  #: "revolute" or "prismatic" per joint
    q_lower: np.ndarray  #: position limits [rad or m], shape (n,)
    q_upper: np.ndarray
    torque_min: np.ndarray  #: τ^min of eq. (2) [N m], shape (n,)
    torque_max: np.ndarray  #: τ^max of eq. (2) [N m], shape (n,)
    viscous: np.ndarray  #: b_i [N m s/rad], shape (n,)
    coulomb: np.ndarray  #: f_Ci [N m], shape (n,)
    gravity: float  #: magnitude [m/s^2], along -z of the world frame
    locked: Mapping[str, float] = field(default_factory=dict)  #: locked joints and their value
    #: the URDF's ``<limit velocity>`` [rad/s or m/s], shape (n,); inf: no limit (``velocity="0"``
    #: in the URDF, see :func:`load_robot`). Default (empty): no limit on any joint.
    velocity_max: np.ndarray = field(default_factory=lambda: np.zeros(0))
    #: joints whose URDF gives ``velocity="0"``, taken as "not given": no velocity limit
    velocity_unlimited: tuple[str, ...] = ()
    data: pin.Data = field(init=False, repr=False)

    def __post_init__(self) -> None:
        self.model.gravity.linear = np.array([0.0, 0.0, -self.gravity])
        object.__setattr__(self, "data", self.model.createData())
        vmax = np.asarray(self.velocity_max, dtype=float).reshape(-1)
        if vmax.size == 0:
            vmax = np.full(self.model.nv, np.inf)
        object.__setattr__(self, "velocity_max", vmax.copy())

    # ---- sizes and configurations -------------------------------------------------------
    @property
    def n(self) -> int:
        """Number of controlled joints."""
        return int(self.model.nv)

    @property
    def is_serial(self) -> bool:
        """True for a chain: every joint's parent is the joint before it."""
        return all(self.model.parents[j] == j - 1 for j in range(1, self.model.njoints))

    def neutral(self) -> np.ndarray:
        """The zero configuration, moved inside the position limits where zero is outside."""
        q = np.zeros(self.n)
        return np.clip(q, self.q_lower, self.q_upper)

    def check_configuration(self, q: Any, what: str = "configuration") -> np.ndarray:
        """Return ``q`` as a float array of shape (n,), or raise :class:`ConfigurationError`."""
        try:
            arr = np.asarray(q, dtype=float).reshape(-1)
        except (TypeError, ValueError) as exc:
            raise ConfigurationError(what, q, "not a list of numbers") from exc
        if arr.shape != (self.n,):
            raise ConfigurationError(
                what,
                arr.tolist(),
                f"expected {self.n} values for joints {', '.join(self.joint_names)}",
            )
        tol = 1e-9
        for i, name in enumerate(self.joint_names):
            if not math.isfinite(arr[i]):
                raise ConfigurationError(what, arr[i], "value is not finite", joint=name)
            if arr[i] < self.q_lower[i] - tol or arr[i] > self.q_upper[i] + tol:
                raise ConfigurationError(
                    what,
                    arr[i],
                    f"outside the joint limits [{self.q_lower[i]:g}, {self.q_upper[i]:g}]",
                    joint=name,
                )
        return arr

    def with_torque_limits(self, torque_min: Any = None, torque_max: Any = None) -> Robot:
        """A copy with other torque limits [N m] (scalars broadcast; ``None`` keeps the current)."""
        tmin = (
            self.torque_min if torque_min is None else _broadcast(torque_min, self.n, "torque_min")
        )
        tmax = (
            self.torque_max if torque_max is None else _broadcast(torque_max, self.n, "torque_max")
        )
        _check_torque_limits(self.joint_names, tmin, tmax)
        return dataclasses.replace(
            self, model=self.model.copy(), torque_min=tmin.copy(), torque_max=tmax.copy()
        )

    def with_velocity_limits(self, velocity_max: Any) -> Robot:
        """A copy with other velocity limits [rad/s or m/s] (scalar or shape (n,); inf: none).

        Raises:
            LimitError: a limit that is NaN or not positive, or the wrong number of values.
        """
        vmax = _broadcast(velocity_max, self.n, "velocity_max")
        _check_velocity_limits(self.joint_names, vmax)
        return dataclasses.replace(
            self, model=self.model.copy(), velocity_max=vmax.copy(), velocity_unlimited=()
        )

    def with_gravity(self, gravity: float) -> Robot:
        """A copy under another gravity magnitude [m/s^2]."""
        return dataclasses.replace(self, model=self.model.copy(), gravity=float(gravity))

    # ---- dynamics of the true arm, eq. (1) ---------------------------------------------
    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """M(q) [kg m^2], shape (n, n), symmetric (CRBA fills only the upper triangle)."""
        M = pin.crba(self.model, self.data, q)
        return np.triu(M) + np.triu(M, 1).T

    def gravity_torque(self, q: np.ndarray) -> np.ndarray:
        """g(q) [N m], shape (n,)."""
        return pin.computeGeneralizedGravity(self.model, self.data, q).copy()

    def coriolis(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """C(q, q̇) q̇ [N m], shape (n,): RNEA at zero acceleration minus gravity."""
        h = pin.nonLinearEffects(self.model, self.data, q, v).copy()
        return h - self.gravity_torque(q)

    def coriolis_matrix(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """C(q, q̇) [kg m^2/s], shape (n, n), the Christoffel form (Ṁ − 2C skew-symmetric)."""
        return pin.computeCoriolisMatrix(self.model, self.data, q, v).copy()

    def friction_torque(self, v: np.ndarray) -> np.ndarray:
        """f(q̇) = b q̇ + f_C sgn(q̇) [N m], shape (n,)."""
        return self.viscous * v + self.coulomb * np.sign(v)

    def inverse_dynamics(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """τ = M q̈ + C q̇ + g + f [N m], shape (n,)."""
        return pin.rnea(self.model, self.data, q, v, a) + self.friction_torque(v)

    def forward_dynamics(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """q̈ = M⁻¹(τ − C q̇ − g − f) [rad/s^2], shape (n,), through ABA."""
        return pin.aba(self.model, self.data, q, v, tau - self.friction_torque(v)).copy()

    def potential_energy(self, q: np.ndarray) -> float:
        """Gravitational potential energy [J]."""
        return float(pin.computePotentialEnergy(self.model, self.data, q))

    def kinetic_energy(self, q: np.ndarray, v: np.ndarray) -> float:
        """Kinetic energy ½ q̇ᵀ M q̇ [J]."""
        return float(pin.computeKineticEnergy(self.model, self.data, q, v))

    def summary(self) -> dict[str, Any]:
        """A JSON-serialisable description (joints, limits, friction)."""
        return {
            "name": self.name,
            "source": self.source,
            "joints": list(self.joint_names),
            "q_lower": self.q_lower.tolist(),
            "q_upper": self.q_upper.tolist(),
            "torque_min": self.torque_min.tolist(),
            "torque_max": self.torque_max.tolist(),
            "velocity_max": self.velocity_max.tolist(),
            "velocity_unlimited": list(self.velocity_unlimited),
            "viscous": self.viscous.tolist(),
            "coulomb": self.coulomb.tolist(),
            "gravity": self.gravity,
            "locked": dict(self.locked),
        }


# ---- name resolution --------------------------------------------------------------------
def project_robots_dir() -> Path:
    """The folder of this project's URDFs (``robots/``, installed as ``timescale.robots``).

    From an uninstalled source tree (``python -m pytest`` in a clone) the package data is not
    mapped yet: fall back to the ``robots/`` folder beside the package.
    """
    try:
        return Path(str(importlib.resources.files("timescale.robots")))
    except ModuleNotFoundError:
        return Path(__file__).resolve().parents[2] / "robots"  # timescale/model/robot.py


def example_robot_data_dir() -> Path | None:
    """The ``robots`` folder of the installed example-robot-data package, or ``None``."""
    try:
        dist = importlib.metadata.distribution(_ERD)
    except importlib.metadata.PackageNotFoundError:
        return None
    for f in dist.files or ():
        parts = Path(str(f)).parts
        if "share" in parts and _ERD in parts:
            i = parts.index(_ERD)
            if i + 1 < len(parts) and parts[i + 1] == "robots":
                return Path(str(dist.locate_file(Path(*parts[: i + 2]))))
    return None


@lru_cache(maxsize=1)
def robot_names() -> dict[str, str]:
    """Map every known robot name to its URDF path: ``robots/`` first, then example-robot-data."""
    names: dict[str, str] = {}
    for p in sorted(project_robots_dir().glob("*.urdf")):
        names[p.stem] = str(p)
    erd = example_robot_data_dir()
    if erd is not None:
        for alias, rel in _ERD_ALIASES.items():
            if alias not in names and (erd / rel).is_file():
                names[alias] = str(erd / rel)
        for p in sorted(erd.rglob("*.urdf")):
            key = re.sub(r"[^a-z0-9]+", "_", p.stem.lower()).strip("_")
            key = re.sub(r"_robot$", "", key)
            if key in names:
                key = f"{p.parts[len(erd.parts)].removesuffix('_description')}_{key}"
            if key not in names and str(p) not in names.values():
                names[key] = str(p)
    return names


def _package_dirs(urdf: Path) -> tuple[str, ...]:
    """Folders under which ``package://`` mesh URIs of this URDF resolve."""
    dirs = [str(urdf.parent), str(urdf.parent.parent)]
    erd = example_robot_data_dir()
    if erd is not None:
        dirs.insert(0, str(erd.parent.parent))  # .../share, holding example-robot-data/
    return tuple(dict.fromkeys(dirs))


def resolve(source: str | os.PathLike[str]) -> tuple[str, Path]:
    """Return (name, URDF path) for a robot name or a URDF file path.

    A name is matched exactly, then (if no file of that name exists) ignoring case: ``UR5``
    is ``ur5``. An unknown name raises :class:`UnknownRobotError` with the closest serial arms.
    """
    text = os.fspath(source)
    names = robot_names()
    if text in names:
        return text, Path(names[text])
    p = Path(text).expanduser()
    if p.suffix.lower() == ".urdf" or os.sep in text or p.exists():
        if p.is_dir():
            raise RobotLoadError(text, "is a directory, not a URDF file")
        if not p.is_file():
            raise RobotLoadError(text, "no such file")
        return p.stem, p
    folded = {k.casefold(): k for k in names}
    if text.casefold() in folded:
        key = folded[text.casefold()]
        return key, Path(names[key])
    raise UnknownRobotError(text, sorted(names), suggest_names(text))


def suggest_names(text: str, limit: int = 3) -> list[str]:
    """The known names closest to ``text`` (:func:`difflib.get_close_matches`, ignoring case)
    that load as serial arms, best first: what 'did you mean' offers for a mistyped name."""
    import difflib

    names = robot_names()
    folded = {k.casefold(): k for k in names}
    want = text.casefold()
    close = difflib.get_close_matches(want, list(folded), n=4 * limit, cutoff=0.6)
    starts = sorted((k for k in folded if k.startswith(want)), key=len) if want else []
    out: list[str] = []
    for key in dict.fromkeys(close + starts):  # a typo first, then a name it begins
        if is_serial_arm(folded[key]):
            out.append(folded[key])
        if len(out) == limit:
            break
    return out


@cache
def is_serial_arm(name: str) -> bool:
    """True if the known robot ``name`` loads as a serial arm (what ``timescale robots`` lists)."""
    try:
        return load_robot(name, geometry=False).is_serial
    except TimescaleError:
        return False


# ---- loading ----------------------------------------------------------------------------
def load_robot(
    source: str | os.PathLike[str],
    joints: Sequence[str] | None = None,
    locked: Mapping[str, float] | None = None,
    torque_min: Any = None,
    torque_max: Any = None,
    gravity: float = STANDARD_GRAVITY,
    geometry: bool = True,
) -> Robot:
    """Load a fixed-base arm from a URDF path or a robot name.

    Args:
        source: a name from :func:`robot_names` or a path to a ``.urdf`` file.
        joints: the controlled joints, in the model's order; the others are locked. Default:
            every joint except grippers and fingers (names matching ``finger|gripper``).
        locked: values [rad or m] of locked joints (default 0, clipped into their limits).
        torque_min, torque_max: overrides of τ^min, τ^max [N m] (scalar or shape (n,));
            default ∓ the URDF ``effort``.
        gravity: magnitude [m/s^2], along −z of the world.
        geometry: also load the visual and collision geometry (for Meshcat).

    Velocity limits: :attr:`Robot.velocity_max` is the URDF's ``<limit velocity>``; a joint
    with ``velocity="0"`` (some files' way of saying "not given") gets none (inf), is listed in
    :attr:`Robot.velocity_unlimited`, and a :class:`~timescale.exceptions.LimitWarning` names it.

    Mimic joints (``<mimic joint="leader" multiplier offset>``) are not independent actuators:
    they are never controlled, and are locked at multiplier · q_leader + offset with their
    leader locked (panda's second finger follows the first, both locked by default). A
    selected mimic joint, a controlled leader of a mimic joint, or a ``locked`` value for a
    mimic joint raise :class:`~timescale.exceptions.MimicJointError` naming the joint.

    Raises:
        RobotLoadError, UnknownRobotError, UnsupportedJointError, MimicJointError,
        JointNameError, LimitError, ModelError: with a one-line message naming the file,
        joint or value.
    """
    if not (isinstance(gravity, int | float) and math.isfinite(gravity)) or gravity < 0:
        raise SettingsError("gravity", gravity, "must be a finite magnitude >= 0 [m/s^2]")
    name, path = resolve(source)
    text = _read_urdf(path)
    pkg = _package_dirs(path)
    full, visual, collision = _build(path, text, pkg, geometry)
    all_names = [full.names[j] for j in range(1, full.njoints)]

    for j in range(1, full.njoints):
        if full.joints[j].nv == 6 or full.joints[j].shortname() == "JointModelFreeFlyer":
            raise UnsupportedJointError(full.names[j], "floating (a floating base)", str(path))

    mimics = {k: v for k, v in _mimic_joints(text, path).items() if k in all_names}
    if joints is None:
        selected = [n for n in all_names if not _DEFAULT_LOCK.search(n) and n not in mimics] or [
            n for n in all_names if n not in mimics
        ]
    else:
        for jn in joints:
            if jn not in all_names:
                raise JointNameError(jn, all_names)
        selected = [n for n in all_names if n in set(joints)]
    for jn, (leader, _, _) in mimics.items():
        if jn in selected:
            raise MimicJointError(
                jn,
                leader,
                "it follows that joint and is not an independent actuator; leave it out of "
                "the controlled joints (it is then locked where its leader is)",
                str(path),
            )
        if leader in selected and len(selected) == 1:  # locking it leaves nothing to move
            raise MimicJointError(
                jn,
                leader,
                f"'{leader}' is the only controlled joint and coupled joints are not "
                "supported, so locking it would leave no joint to control (without the "
                "<mimic> tag both joints are driven independently)",
                str(path),
            )
        if leader in selected:
            raise MimicJointError(
                jn,
                leader,
                f"'{leader}' is controlled but coupled joints are not supported; lock "
                f"'{leader}' too (leave it out of the controlled joints)",
                str(path),
            )
    for jn in selected:
        kind = full.joints[full.getJointId(jn)].shortname()
        if kind not in _REVOLUTE + _PRISMATIC:
            raise UnsupportedJointError(jn, _URDF_TYPE.get(kind, kind), str(path))
    if not selected:
        if not all_names:
            raise RobotLoadError(str(path), "has no movable joint")
        raise JointNameError("(none)", all_names)

    lock_values = dict(locked or {})
    for jn in lock_values:
        if jn not in all_names:
            raise JointNameError(jn, all_names)
        if jn in mimics:
            raise MimicJointError(
                jn,
                mimics[jn][0],
                f"its value follows '{mimics[jn][0]}'; lock that joint instead",
                str(path),
            )
    q_ref = pin.neutral(full)
    lock_ids: list[int] = []
    locked_out: dict[str, float] = {}
    # leaders first, so that a mimic joint is locked where its leader is:
    # q_mimic = multiplier · q_leader + offset (the URDF's <mimic> rule)
    order = [jn for jn in all_names if jn not in mimics] + [jn for jn in all_names if jn in mimics]
    for jn in order:
        if jn in selected:
            continue
        jid = full.getJointId(jn)
        lock_ids.append(jid)
        jm = full.joints[jid]
        if jn in mimics:
            leader, multiplier, offset = mimics[jn]
            lock_values[jn] = multiplier * locked_out.get(leader, 0.0) + offset
        if jm.nq == 1:
            lo, hi = full.lowerPositionLimit[jm.idx_q], full.upperPositionLimit[jm.idx_q]
            val = float(lock_values.get(jn, 0.0))
            if hi > lo:
                val = float(np.clip(val, lo, hi))
            q_ref[jm.idx_q] = val
            locked_out[jn] = val
        elif jm.nq == 2 and jm.nv == 1:  # continuous joint: Pinocchio's q is (cos θ, sin θ)
            val = float(lock_values.get(jn, 0.0))
            q_ref[jm.idx_q : jm.idx_q + 2] = (math.cos(val), math.sin(val))
            locked_out[jn] = val
    try:
        if not lock_ids:
            model = full
        elif visual is not None and collision is not None:
            model, (visual, collision) = _reduce_with_geometry(
                full, visual, collision, lock_ids, q_ref
            )
        else:
            model = pin.buildReducedModel(full, lock_ids, q_ref)
    except (ValueError, RuntimeError) as exc:
        raise RobotLoadError(str(path), f"cannot lock joints: {str(exc).splitlines()[0]}") from None

    names = tuple(model.names[j] for j in range(1, model.njoints))
    kinds = tuple(
        "revolute" if model.joints[j].shortname() in _REVOLUTE else "prismatic"
        for j in range(1, model.njoints)
    )
    n = model.nv
    lower = np.array(model.lowerPositionLimit, dtype=float)
    upper = np.array(model.upperPositionLimit, dtype=float)
    for i in range(n):  # a URDF without <limit lower upper> gives 0, 0: treat as unlimited
        if not upper[i] > lower[i]:
            lower[i], upper[i] = -np.inf, np.inf
    effort = np.array(model.effortLimit, dtype=float)
    tmax = effort.copy() if torque_max is None else _broadcast(torque_max, n, "torque_max")
    tmin = -effort.copy() if torque_min is None else _broadcast(torque_min, n, "torque_min")
    if torque_max is not None and torque_min is None:
        tmin = -tmax.copy()
    _check_torque_limits(names, tmin, tmax, str(path) if torque_max is None else "")
    _check_inertia(model, path)
    vmax, unlimited = _velocity_limits(names, np.array(model.velocityLimit, dtype=float), path)

    robot = Robot(
        name=name,
        source=str(path),
        model=model,
        visual_model=visual,
        collision_model=collision,
        package_dirs=pkg,
        joint_names=names,
        joint_kinds=kinds,
        q_lower=lower,
        q_upper=upper,
        torque_min=tmin,
        torque_max=tmax,
        viscous=np.array(model.damping, dtype=float),
        coulomb=np.array(model.friction, dtype=float),
        gravity=float(gravity),
        locked=locked_out,
        velocity_max=vmax,
        velocity_unlimited=unlimited,
    )
    try:
        np.linalg.cholesky(robot.mass_matrix(robot.neutral()))
    except np.linalg.LinAlgError:
        diag = np.diag(robot.mass_matrix(robot.neutral()))
        weak = [i for i in range(n) if not diag[i] > 1e-12 * max(1.0, float(np.max(diag)))]
        raise ModelError(
            names[weak[0] if weak else -1],
            "singular",
            "the mass matrix is not positive definite (zero mass and inertia beyond this joint?)",
            kind="joint",
        ) from None
    return robot


def _read_urdf(path: Path) -> str:
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise RobotLoadError(str(path), exc.strerror or str(exc)) from None
    except UnicodeDecodeError:
        raise RobotLoadError(str(path), "not a text file") from None
    import xml.etree.ElementTree as ET

    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise RobotLoadError(str(path), f"malformed XML ({exc})") from None
    if root.tag != "robot":
        raise RobotLoadError(str(path), f"root element is <{root.tag}>, not <robot>")
    for j in root.iter("joint"):
        jtype = j.get("type", "")
        if jtype in ("floating", "planar"):
            raise UnsupportedJointError(j.get("name", "?"), jtype, str(path))
    _check_urdf_joints(root, path)
    massless: list[str] = []
    for link in root.iter("link"):
        inertial = link.find("inertial")
        if inertial is None:
            continue
        mass = inertial.find("mass")
        if mass is not None:
            try:
                m = float(mass.get("value", "nan"))
            except ValueError:
                raise RobotLoadError(
                    str(path), f"link '{link.get('name')}' has a non-numeric mass"
                ) from None
            if not math.isfinite(m) or m < 0:
                raise ModelError(link.get("name", "?"), m, "mass must be finite and non-negative")
        else:
            m = math.nan
        inertia = inertial.find("inertia")
        if inertia is not None:
            try:
                vals = {
                    k: float(inertia.get(k, "0"))
                    for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
                }
            except ValueError:
                raise RobotLoadError(
                    str(path), f"link '{link.get('name')}' has a non-numeric inertia"
                ) from None
            inertia_mat = np.array(
                [
                    [vals["ixx"], vals["ixy"], vals["ixz"]],
                    [vals["ixy"], vals["iyy"], vals["iyz"]],
                    [vals["ixz"], vals["iyz"], vals["izz"]],
                ]
            )
            if (
                not np.all(np.isfinite(inertia_mat))
                or np.linalg.eigvalsh(inertia_mat).min() < -1e-12
            ):
                raise ModelError(
                    link.get("name", "?"), vals, "rotational inertia must be positive semi-definite"
                )
            if m == 0 and np.any(inertia_mat != 0):
                massless.append(link.get("name", "?"))
    _check_massless_inertia(root, massless, path)
    return text


def _check_massless_inertia(root: Any, links: Sequence[str], path: Path) -> None:
    """Links of zero mass with a rotational inertia: accepted, with a one-line note, where they
    do not change the dynamics or are merged into a body with mass, refused where they would
    make M(q) wrong.

    Pinocchio builds one body per moving joint and merges every link welded to it by fixed
    joints into that body (masses, centres of mass and inertias added). So a massless link with
    an inertia is

    - welded to the world (the root link, or fixed to it): it never moves, and M(q), g(q) are
      the same as without it: accepted;
    - welded to a body that has mass (its own links' masses add up to > 0): its inertia is merged
      into that body, which is physical (a body of positive mass may have any positive
      semi-definite inertia): accepted, as Pinocchio does;
    - the only inertia of a body without mass: a rotating inertia nothing carries, which a
      mistyped or half-exported file gives: refused (ModelError naming the link).
    """
    if not links:
        return
    parent: dict[str, tuple[str, str]] = {}  # child link -> (parent link, joint type)
    for j in root.findall("joint"):
        p, c = j.find("parent"), j.find("child")
        if p is not None and c is not None:
            parent[c.get("link", "")] = (p.get("link", ""), j.get("type", ""))
    mass: dict[str, float] = {}
    for link in root.iter("link"):
        m = link.find("inertial/mass")
        try:
            mass[link.get("name", "?")] = 0.0 if m is None else float(m.get("value", "0"))
        except ValueError:
            mass[link.get("name", "?")] = 0.0

    def body(name: str) -> str | None:
        """The link whose joint moves ``name`` (through fixed joints); None: the world."""
        seen = set()
        while name in parent and name not in seen:
            seen.add(name)
            up, kind = parent[name]
            if kind != "fixed":
                return name
            name = up
        return None

    for name in links:
        owner = body(name)
        if owner is None:
            _warn(
                f"'{path}': link '{name}' has zero mass and a rotational inertia; it is "
                "welded to the world, so it does not move and is ignored"
            )
            continue
        carried = sum(m for link, m in mass.items() if body(link) == owner)
        if not carried > 0:
            raise ModelError(
                name,
                0.0,
                "zero mass with a non-zero rotational inertia, and no link of the body it "
                f"belongs to ('{owner}' and the links welded to it) has mass",
            )
        _warn(
            f"'{path}': link '{name}' has zero mass and a rotational inertia; it is welded to "
            f"'{owner}', whose body carries {carried:.4g} kg, and merged into it as "
            "Pinocchio does"
        )


#: The joint types of the URDF specification (urdfdom rejects any other).
_URDF_JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed", "floating", "planar")


def _check_urdf_joints(root: Any, path: Path) -> None:
    """Name what urdfdom would reject with a generic message: joint types, <limit>, no links."""
    if root.find("link") is None:
        raise RobotLoadError(str(path), "no <link> elements")
    for j in root.findall("joint"):  # top level only: <transmission> has <joint> children too
        name, jtype = j.get("name", "?"), j.get("type", "")
        if jtype in ("spherical", "ball"):
            raise UnsupportedJointError(name, "spherical", str(path))
        if jtype not in _URDF_JOINT_TYPES:
            raise RobotLoadError(str(path), f"joint '{name}' has an unknown type '{jtype}'")
        if jtype in ("revolute", "prismatic"):
            limit = j.find("limit")
            for attr in ("effort", "velocity"):
                value = None if limit is None else limit.get(attr)
                if value is None:
                    raise LimitError(
                        name,
                        None,
                        f"no <limit {attr}=...> in '{path}' (URDF requires effort and velocity "
                        f"on {jtype} joints)",
                    )
                try:
                    number = float(value)
                except ValueError:
                    raise LimitError(name, value, f"<limit {attr}> is not a number") from None
                if attr == "velocity" and not number >= 0:  # NaN too (0: see _velocity_limits)
                    raise LimitError(name, number, f"<limit velocity> in '{path}' must be >= 0")


def _build(
    path: Path, text: str, pkg: tuple[str, ...], geometry: bool
) -> tuple[pin.Model, pin.GeometryModel | None, pin.GeometryModel | None]:
    try:
        if geometry:
            model, collision, visual = pin.buildModelsFromUrdf(str(path), package_dirs=list(pkg))
            return model, visual, collision
        return pin.buildModelFromXML(text), None, None
    except (ValueError, RuntimeError, OSError) as first:
        exc: Exception = first
        if geometry:  # meshes that do not resolve must not stop the dynamics from loading
            try:
                return pin.buildModelFromXML(text), None, None
            except (ValueError, RuntimeError) as second:
                exc = second
        msg = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise RobotLoadError(str(path), msg) from None


def _reduce_with_geometry(
    full: pin.Model,
    visual: pin.GeometryModel,
    collision: pin.GeometryModel,
    lock_ids: list[int],
    q_ref: np.ndarray,
) -> tuple[pin.Model, tuple[pin.GeometryModel, pin.GeometryModel]]:
    model, geoms = pin.buildReducedModel(full, [visual, collision], lock_ids, q_ref)
    return model, (geoms[0], geoms[1])


def _broadcast(value: Any, n: int, what: str) -> np.ndarray:
    """``value`` (a number or n numbers) as shape (n,); :class:`SettingsError` naming ``what``
    (the setting, not a joint) otherwise."""
    try:
        arr = np.broadcast_to(np.asarray(value, dtype=float), (n,)).copy()
    except (TypeError, ValueError):
        shown = np.asarray(value).tolist() if np.ndim(value) else value
        raise SettingsError(what, shown, f"expected 1 or {n} values, one per joint") from None
    return arr


def _check_torque_limits(
    names: Sequence[str], tmin: np.ndarray, tmax: np.ndarray, source: str = ""
) -> None:
    hint = f" in '{source}' (set an <limit effort> or override the torque limits)" if source else ""
    for i, jn in enumerate(names):
        if not (math.isfinite(tmax[i]) and math.isfinite(tmin[i])):
            raise LimitError(jn, (float(tmin[i]), float(tmax[i])), "torque limits must be finite")
        if tmax[i] <= 0:
            raise LimitError(jn, tmax[i], "torque_max must be positive" + hint)
        if tmin[i] >= tmax[i]:
            raise LimitError(
                jn, (float(tmin[i]), float(tmax[i])), "torque_min must be below torque_max"
            )
        if tmin[i] >= 0:
            raise LimitError(jn, tmin[i], "torque_min must be negative so the joint can brake")


def _velocity_limits(
    names: Sequence[str], velocity: np.ndarray, path: Path
) -> tuple[np.ndarray, tuple[str, ...]]:
    """v_max [rad/s or m/s] from the URDF's ``<limit velocity>``, and the joints without one.

    The rule for ``velocity="0"``: some URDFs (example-robot-data's double pendulum, files
    exported from CAD) write 0 for "not given", and a joint that may not move at all cannot be
    the intent of a motion planner's input. Such a joint gets no velocity limit (inf), it is
    listed in :attr:`Robot.velocity_unlimited` (the run's summary and the CLI say so), and a
    :class:`~timescale.exceptions.LimitWarning` naming the joints is issued.
    A negative or NaN velocity is refused (LimitError).
    """
    vmax = velocity.astype(float).copy()
    unlimited = []
    for i, jn in enumerate(names):
        if not (vmax[i] >= 0):
            raise LimitError(jn, float(vmax[i]), f"<limit velocity> in '{path}' must be >= 0")
        if vmax[i] == 0:
            vmax[i] = np.inf
            unlimited.append(jn)
    if unlimited:
        _warn(
            f"'{path}': <limit velocity=\"0\"> on joint(s) {', '.join(unlimited)} taken as no "
            "velocity limit (override with --velocity-max / Task.velocity_max)",
        )
    return vmax, tuple(unlimited)


def _warn(message: str) -> None:
    """A LimitWarning (Python's default filter shows each message once per process)."""
    import warnings

    from timescale.exceptions import LimitWarning

    warnings.warn(message, LimitWarning, stacklevel=4)


def _check_velocity_limits(names: Sequence[str], vmax: np.ndarray) -> None:
    for i, jn in enumerate(names):
        if not vmax[i] > 0:
            raise LimitError(jn, float(vmax[i]), "velocity_max must be positive (inf: no limit)")


def _mimic_joints(text: str, path: Path) -> dict[str, tuple[str, float, float]]:
    """{joint: (leader, multiplier, offset)} of the URDF's ``<mimic>`` tags (top-level joints)."""
    import xml.etree.ElementTree as ET

    out: dict[str, tuple[str, float, float]] = {}
    for j in ET.fromstring(text).findall("joint"):
        mimic = j.find("mimic")
        if mimic is None:
            continue
        try:
            mult = float(mimic.get("multiplier", "1"))
            off = float(mimic.get("offset", "0"))
        except ValueError:
            raise RobotLoadError(
                str(path), f"joint '{j.get('name')}' has a non-numeric <mimic>"
            ) from None
        out[j.get("name", "?")] = (mimic.get("joint", "?"), mult, off)
    return out


def _check_inertia(model: pin.Model, path: Path) -> None:
    for j in range(1, model.njoints):
        inertia = model.inertias[j]
        if not math.isfinite(inertia.mass) or inertia.mass < 0:
            raise ModelError(
                model.names[j], inertia.mass, f"negative mass in '{path}'", kind="joint"
            )
