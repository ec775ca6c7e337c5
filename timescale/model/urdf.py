"""Loading a URDF file into a :class:`~timescale.model.robot.Robot`, and its checks.

The checks name what Pinocchio and urdfdom would reject with a generic message, or accept and
get wrong (a mass matrix that is not positive definite, a massless body with an inertia): each
raises a one-line error naming the file, link or joint.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from timescale.exceptions import (
    JointNameError,
    LimitError,
    MimicJointError,
    ModelError,
    RobotLoadError,
    SettingsError,
    UnsupportedJointError,
)
from timescale.model.robot import (
    STANDARD_GRAVITY,
    Robot,
    check_torque_limits,
    per_joint,
)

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


def check_gravity(gravity: Any) -> None:
    """Raise :class:`SettingsError` unless ``gravity`` is a finite magnitude >= 0 [m/s^2]."""
    if not (isinstance(gravity, int | float) and math.isfinite(gravity)) or gravity < 0:
        raise SettingsError("gravity", gravity, "must be a finite magnitude >= 0 [m/s^2]")


def load_urdf(
    path: Path,
    name: str,
    package_dirs: Sequence[str],
    joints: Sequence[str] | None = None,
    locked: Mapping[str, float] | None = None,
    torque_min: Any = None,
    torque_max: Any = None,
    gravity: float = STANDARD_GRAVITY,
    geometry: bool = True,
) -> Robot:
    """Load the arm of the URDF file ``path``, called ``name``, its meshes' ``package://`` URIs
    resolved under ``package_dirs``; the other arguments, the rules and the errors are those of
    :func:`~timescale.model.catalogue.load_robot`, which finds the file of a name and calls this.
    """
    check_gravity(gravity)
    text = _read_urdf(path)
    pkg = tuple(package_dirs)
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
    tmax = effort.copy() if torque_max is None else per_joint(torque_max, n, "torque_max")
    tmin = -effort.copy() if torque_min is None else per_joint(torque_min, n, "torque_min")
    if torque_max is not None and torque_min is None:
        tmin = -tmax.copy()
    check_torque_limits(names, tmin, tmax, str(path) if torque_max is None else "")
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
    """A LimitWarning (Python's default filter shows each message once per process), pointing
    at the caller of :func:`~timescale.model.catalogue.load_robot` for a velocity limit."""
    import warnings

    from timescale.exceptions import LimitWarning

    warnings.warn(message, LimitWarning, stacklevel=5)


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
