"""The error hierarchy of timescale.

Every error the library raises on bad input derives from :class:`TimescaleError`, carries the
offending values as attributes and has a one-line message naming the problem (file, joint,
value), so that the CLI can print ``error: <message>`` and exit non-zero without a traceback.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any


class TimescaleError(Exception):
    """Base class of every error timescale raises on bad input."""


class RobotLoadError(TimescaleError):
    """A URDF file is missing, unreadable or malformed."""

    def __init__(self, path: str, reason: str) -> None:
        self.path = path
        self.reason = reason
        super().__init__(f"cannot load URDF '{path}': {reason}")


class UnknownRobotError(TimescaleError):
    """A robot name is neither in ``robots/`` nor in the example-robot-data package.

    ``suggestions`` are the closest known names (may be empty); ``known`` every known name.
    """

    def __init__(
        self, name: str, known: Sequence[str], suggestions: Sequence[str] | None = None
    ) -> None:
        self.name = name
        self.known = list(known)
        self.suggestions = list(suggestions or [])
        quoted = [repr(x) for x in self.suggestions]
        hint = ""
        if quoted:
            listed = quoted[0] if len(quoted) == 1 else ", ".join(quoted[:-1]) + " or " + quoted[-1]
            hint = f": did you mean {listed}?"
        super().__init__(
            f"unknown robot '{name}'{hint} (not a file, not a known name; 'timescale robots' "
            "lists the arms)"
        )


class UnsupportedJointError(TimescaleError):
    """The model has a joint that is not a 1-DOF revolute or prismatic joint."""

    def __init__(self, joint: str, joint_type: str, source: str = "") -> None:
        self.joint = joint
        self.joint_type = joint_type
        self.source = source
        where = f" in '{source}'" if source else ""
        super().__init__(
            f"joint '{joint}'{where} is of type {joint_type}; only 1-DOF revolute and "
            "prismatic joints on a fixed base are supported"
        )


class MimicJointError(UnsupportedJointError):
    """A URDF ``<mimic>`` joint would be driven as an independent actuator, or left behind while
    the joint it follows moves."""

    def __init__(self, joint: str, leader: str, reason: str, source: str = "") -> None:
        self.joint = joint
        self.joint_type = "mimic"
        self.leader = leader
        self.reason = reason
        self.source = source
        where = f" in '{source}'" if source else ""
        TimescaleError.__init__(
            self, f"joint '{joint}'{where} is a <mimic> of '{leader}': {reason}"
        )


class JointNameError(TimescaleError):
    """A joint name given by the user does not exist in the model."""

    def __init__(self, joint: str, available: Sequence[str]) -> None:
        self.joint = joint
        self.available = list(available)
        super().__init__(
            f"no joint named '{joint}'; the model's joints are: " + ", ".join(self.available)
        )


class LimitError(TimescaleError):
    """A torque (or other) limit is non-finite, non-positive or inverted."""

    def __init__(self, joint: str, value: Any, reason: str) -> None:
        self.joint = joint
        self.value = value
        self.reason = reason
        super().__init__(f"joint '{joint}': {reason} (got {value})")


class ModelError(TimescaleError):
    """The robot's inertial parameters are not physical (e.g. zero or negative mass).

    ``body`` is the name of what the message is about, ``kind`` what it is in the URDF: a
    ``"link"`` (its ``<inertial>``) or a ``"joint"`` (the mass matrix beyond it).
    """

    def __init__(self, body: str, value: Any, reason: str, kind: str = "link") -> None:
        self.body = body
        self.value = value
        self.reason = reason
        self.kind = kind
        super().__init__(f"{kind} '{body}': {reason} (got {value})")


class ConfigurationError(TimescaleError):
    """A joint configuration (start or goal) has the wrong length, non-finite or out-of-limit values."""

    def __init__(self, what: str, value: Any, reason: str, joint: str | None = None) -> None:
        self.what = what
        self.value = value
        self.joint = joint
        self.reason = reason
        on = f" joint '{joint}'" if joint else ""
        super().__init__(f"{what}{on}: {reason} (got {value})")


class SettingsError(TimescaleError):
    """A numerical setting (gain, step, rate, duration, tolerance, inertia) is invalid."""

    def __init__(self, name: str, value: Any, reason: str) -> None:
        self.name = name
        self.value = value  #: None: the setting was not given (the message then says no "got")
        self.reason = reason
        super().__init__(f"{name}: {reason}" + ("" if value is None else f" (got {value})"))


class InfeasibleError(TimescaleError):
    """The task cannot be done under the torque limits (e.g. the paper's assumption (3) fails)."""

    def __init__(self, joint: str, value: Any, reason: str) -> None:
        self.joint = joint
        self.value = value
        self.reason = reason
        super().__init__(f"joint '{joint}': {reason} (got {value})")


class LimitWarning(UserWarning):
    """A limit was read by a documented rule the user should know about (e.g. a URDF
    ``<limit velocity="0">`` taken as "no velocity limit")."""


class OutputError(TimescaleError):
    """An output file cannot be written (missing directory, no permission)."""

    def __init__(self, path: str, reason: str) -> None:
        self.path = path
        self.reason = reason
        super().__init__(f"cannot write '{path}': {reason}")


class SimulationError(TimescaleError):
    """The simulation diverged (a non-finite state)."""

    def __init__(self, scheme: str, time: float, reason: str) -> None:
        self.scheme = scheme
        self.time = time
        self.reason = reason
        super().__init__(f"simulation of '{scheme}' failed at t = {time:.6g} s: {reason}")


class WaypointFileError(TimescaleError):
    """A waypoint file does not parse, or its joint names do not match the arm's.

    ``line`` and ``column`` are 1-based (None where the problem has no place in the file, such
    as a missing joint name).
    """

    def __init__(self, path: str, line: int | None, column: int | None, reason: str) -> None:
        self.path = path
        self.line = line
        self.column = column
        self.reason = reason
        where = (
            ""
            if line is None
            else f", line {line}" + ("" if column is None else f", column {column}")
        )
        super().__init__(f"waypoint file '{path}'{where}: {reason}")
