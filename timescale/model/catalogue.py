"""The catalogue of robot names: which URDF a name means, and loading an arm by name or path.

Names resolve to this project's ``robots/`` first (shipped in the wheel as ``timescale.robots``),
then to the URDFs of the ``example-robot-data`` package, found through its distribution metadata.
"""

from __future__ import annotations

import importlib.metadata
import importlib.resources
import os
import re
from collections.abc import Mapping, Sequence
from functools import cache, lru_cache
from pathlib import Path
from typing import Any

from timescale.exceptions import RobotLoadError, TimescaleError, UnknownRobotError
from timescale.model.robot import STANDARD_GRAVITY, Robot
from timescale.model.urdf import check_gravity, load_urdf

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


def project_robots_dir() -> Path:
    """The folder of this project's URDFs (``robots/``, installed as ``timescale.robots``).

    From an uninstalled source tree (``python -m pytest`` in a clone) the package data is not
    mapped yet: fall back to the ``robots/`` folder beside the package.
    """
    try:
        return Path(str(importlib.resources.files("timescale.robots")))
    except ModuleNotFoundError:
        return Path(__file__).resolve().parents[2] / "robots"  # timescale/model/catalogue.py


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
    check_gravity(gravity)  # before the name, as a bad setting is found before a bad file
    name, path = resolve(source)
    return load_urdf(
        path, name, _package_dirs(path), joints, locked, torque_min, torque_max, gravity, geometry
    )
