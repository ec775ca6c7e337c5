"""The bad-input corpus: every case is rejected with a specific exception by the Python API and
with exit code 2 and a single ``timescale: error: ...`` line by the CLI, naming the problem,
without a traceback, and without leaving an output file behind.

The URDF cases are the paper's arm (``robots/two_link_direct_drive.urdf``) with one thing
broken; the task cases are the paper's arm with one bad setting. The torque limit too small to
hold the arm is the paper's assumption (3), f_Ci + max |g_i(q)| < τ_i^max along the path: from
(0, 0) to (0.5, 0.5) joint 1 needs f_C1 + g_1(0.5, 0.5) = 7.5 + (m1 lc1 + m2 l1) g sin 0.5
+ m2 lc2 g sin 1 ≈ 27.5 N m (Appendix), so τ_1^max = 10 N m must fail, naming joint1.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from timescale.cli import main
from timescale.control import Gains
from timescale.exceptions import (
    ConfigurationError,
    InfeasibleError,
    LimitError,
    MimicJointError,
    ModelError,
    RobotLoadError,
    SettingsError,
    TimescaleError,
    UnsupportedJointError,
    WaypointFileError,
)
from timescale.experiment import Task, prepare, run
from timescale.model.catalogue import load_robot

PAPER_URDF = Path(__file__).resolve().parents[1] / "robots" / "two_link_direct_drive.urdf"
TEXT = PAPER_URDF.read_text(encoding="utf-8")
GOAL = "0.5,0.5"
LINK2_INERTIAL = '<mass value="3.88"/>\n      <inertia ixx="0.09" ixy="0" ixz="0" iyy="0.09" iyz="0" izz="0.001"/>'
JOINT2_LIMIT = (
    '<limit lower="-3.141592653589793" upper="3.141592653589793" effort="4" velocity="10"/>'
)


def _variant(old: str, new: str) -> str:
    assert TEXT.count(old) == 1, old
    return TEXT.replace(old, new)


#: name -> broken URDF text (None: the file does not exist)
URDFS: dict[str, str | None] = {
    "missing": None,
    "malformed": TEXT[: len(TEXT) // 2],
    "not_a_robot": "<?xml version='1.0'?><sdf version='1.6'/>",
    "empty": "",
    "floating_base": _variant(
        '<joint name="world_joint" type="fixed">', '<joint name="world_joint" type="floating">'
    ),
    "continuous_joint": _variant(
        '<joint name="joint2" type="revolute">', '<joint name="joint2" type="continuous">'
    ),
    "spherical_joint": _variant(
        '<joint name="joint2" type="revolute">', '<joint name="joint2" type="spherical">'
    ),
    "negative_mass": _variant('<mass value="3.88"/>', '<mass value="-3.88"/>'),
    "zero_mass": _variant('<mass value="3.88"/>', '<mass value="0"/>'),
    "zero_mass_and_inertia": _variant(
        LINK2_INERTIAL,
        '<mass value="0"/>\n      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>',
    ),
    "negative_inertia": _variant('ixx="0.09"', 'ixx="-0.09"'),
    "no_limit": _variant(JOINT2_LIMIT, ""),
    "no_effort": _variant(JOINT2_LIMIT, JOINT2_LIMIT.replace('effort="4" ', "")),
    "zero_effort": _variant(JOINT2_LIMIT, JOINT2_LIMIT.replace('effort="4"', 'effort="0"')),
    "negative_velocity": _variant(
        JOINT2_LIMIT, JOINT2_LIMIT.replace('velocity="10"', 'velocity="-10"')
    ),
    # joint 2 follows joint 1: not an independent actuator, and joint 1 cannot move alone
    "mimic_joint": _variant(JOINT2_LIMIT, JOINT2_LIMIT + '\n    <mimic joint="joint1"/>'),
}


@dataclass(frozen=True)
class Case:
    """One bad input: the API call that must raise ``error`` matching ``match``, the CLI
    arguments (after ``run``) that must fail with a message containing ``match``."""

    name: str
    error: type[TimescaleError]
    match: str
    api: Callable[[Path], Any]
    cli: list[str] | None = field(default=None)
    cli_match: str | None = None  #: when the CLI names the problem differently (it parses text)


def _urdf(tmp: Path, name: str) -> Path:
    path = tmp / f"{name}.urdf"
    text = URDFS[name]
    if text is not None:
        path.write_text(text, encoding="utf-8")
    return path


def _load(name: str) -> Callable[[Path], Any]:
    return lambda tmp: load_robot(_urdf(tmp, name), geometry=False)


def _paper(**task: Any) -> Callable[[Path], Any]:
    """Run the paper's arm with one bad Task setting (API)."""

    def call(tmp: Path) -> Any:
        robot = load_robot(PAPER_URDF, gravity=9.8, geometry=False)
        kw: dict[str, Any] = {"start": np.zeros(2), "goal": np.array([0.5, 0.5])}
        kw.update(task)
        return run(Task(robot, **kw))

    return call


def _limits(**limits: Any) -> Callable[[Path], Any]:
    def call(tmp: Path) -> Any:
        robot = load_robot(PAPER_URDF, geometry=False, **limits)
        return prepare(Task(robot, np.zeros(2), np.array([0.5, 0.5])))

    return call


DATA = Path(__file__).resolve().parent / "data"


def _file_task(name: str) -> Callable[[Path], Any]:
    """The paper's arm along the waypoints of tests/data/``name`` (API)."""

    def call(tmp: Path) -> Any:
        from timescale.plan.waypoints import load_waypoints

        robot = load_robot(PAPER_URDF, gravity=9.8, geometry=False)
        W = load_waypoints(DATA / name, tuple(robot.joint_names))
        if W.shape[0] < 2:
            raise SettingsError("--waypoints", str(DATA / name), "at least two waypoints")
        return prepare(Task(robot, W[0], W[-1], via=list(W[1:-1])))

    return call


def _cli_urdf(name: str) -> list[str]:
    return ["{tmp}/" + f"{name}.urdf", "--goal", GOAL]


def _cli_paper(*args: str) -> list[str]:
    return [str(PAPER_URDF), *args]


CASES = [
    # ---- URDF ------------------------------------------------------------------------------
    Case("missing", RobotLoadError, "no such file", _load("missing"), _cli_urdf("missing")),
    Case("malformed", RobotLoadError, "malformed XML", _load("malformed"), _cli_urdf("malformed")),
    Case(
        "not_a_robot", RobotLoadError, "not <robot>", _load("not_a_robot"), _cli_urdf("not_a_robot")
    ),
    Case("empty", RobotLoadError, "malformed XML", _load("empty"), _cli_urdf("empty")),
    Case(
        "floating_base",
        UnsupportedJointError,
        "'world_joint'.*floating",
        _load("floating_base"),
        _cli_urdf("floating_base"),
    ),
    Case(
        "continuous_joint",
        UnsupportedJointError,
        "'joint2'.*continuous",
        _load("continuous_joint"),
        _cli_urdf("continuous_joint"),
    ),
    Case(
        "spherical_joint",
        UnsupportedJointError,
        "'joint2'.*spherical",
        _load("spherical_joint"),
        _cli_urdf("spherical_joint"),
    ),
    Case(
        "negative_mass",
        ModelError,
        "'link2'.*mass",
        _load("negative_mass"),
        _cli_urdf("negative_mass"),
    ),
    Case("zero_mass", ModelError, "'link2'.*zero mass", _load("zero_mass"), _cli_urdf("zero_mass")),
    Case(
        "zero_mass_and_inertia",
        ModelError,
        "'joint2'.*not positive definite",
        _load("zero_mass_and_inertia"),
        _cli_urdf("zero_mass_and_inertia"),
    ),
    Case(
        "negative_inertia",
        ModelError,
        "'link2'.*positive semi-definite",
        _load("negative_inertia"),
        _cli_urdf("negative_inertia"),
    ),
    Case("no_limit", LimitError, "'joint2'.*effort", _load("no_limit"), _cli_urdf("no_limit")),
    Case("no_effort", LimitError, "'joint2'.*effort", _load("no_effort"), _cli_urdf("no_effort")),
    Case(
        "zero_effort",
        LimitError,
        "'joint2'.*torque_max must be positive",
        _load("zero_effort"),
        _cli_urdf("zero_effort"),
    ),
    Case(
        "negative_velocity",
        LimitError,
        "'joint2'.*<limit velocity>.*must be >= 0",
        _load("negative_velocity"),
        _cli_urdf("negative_velocity"),
    ),
    Case(
        "mimic_joint",
        MimicJointError,
        "'joint2'.*<mimic> of 'joint1'.*coupled joints are not supported",
        _load("mimic_joint"),
        _cli_urdf("mimic_joint"),
    ),
    # ---- goals -----------------------------------------------------------------------------
    Case(
        "goal_wrong_length",
        ConfigurationError,
        "goal: expected 2 values",
        _paper(goal=np.array([0.5, 0.5, 0.5])),
        _cli_paper("--goal", "0.5,0.5,0.5"),
    ),
    Case(
        "goal_nan",
        ConfigurationError,
        "goal joint 'joint1': value is not finite",
        _paper(goal=np.array([math.nan, 0.5])),
        _cli_paper("--goal", "nan,0.5"),
    ),
    Case(
        "goal_inf",
        ConfigurationError,
        "goal joint 'joint2': value is not finite",
        _paper(goal=np.array([0.5, math.inf])),
        _cli_paper("--goal", "0.5,inf"),
    ),
    Case(
        "goal_outside_limits",
        ConfigurationError,
        "goal joint 'joint1': outside the joint limits",
        _paper(goal=np.array([4.0, 0.5])),
        _cli_paper("--goal", "4,0.5"),
    ),
    Case(
        "goal_not_a_number",
        ConfigurationError,
        "goal: not a list of numbers",
        _paper(goal="abc"),
        _cli_paper("--goal", "pi/0,0.5"),
        cli_match="--goal: not a number",
    ),
    # ---- torque limits ---------------------------------------------------------------------
    Case(
        "torque_max_zero",
        LimitError,
        "'joint1'.*torque_max must be positive",
        _limits(torque_max=0.0),
        _cli_paper("--goal", GOAL, "--torque-max", "0"),
    ),
    Case(
        "torque_max_negative",
        LimitError,
        "'joint1'.*torque_max must be positive",
        _limits(torque_max=[-5.0, 4.0]),
        _cli_paper("--goal", GOAL, "--torque-max=-5,4"),
    ),
    Case(
        "torque_min_above_max",
        LimitError,
        "'joint1'.*torque_min must be below torque_max",
        _limits(torque_min=[50.0, 5.0], torque_max=[45.0, 4.0]),
        _cli_paper("--goal", GOAL, "--torque-max", "45,4", "--torque-min", "50,5"),
    ),
    Case(
        "torque_too_small_for_gravity",
        InfeasibleError,
        "'joint1'.*assumption \\(3\\)",
        _limits(torque_max=[10.0, 4.0]),
        _cli_paper("--goal", GOAL, "--torque-max", "10,4"),
    ),
    # ---- velocity and acceleration limits, speed override ------------------------------------
    *[
        Case(
            f"{what}_{label}",
            LimitError,
            f"'joint1'.*{what} must be positive",
            _paper(**{what: value}),
            _cli_paper("--goal", GOAL, f"--{what.replace('_', '-')}={text}"),
            cli_match=f"--{what.replace('_', '-')}: limits must be positive",
        )
        for what in ("velocity_max", "accel_max")
        for label, value, text in (
            ("zero", 0.0, "0"),
            ("negative", np.array([-1.0, 2.0]), "-1,2"),
            ("nan", np.array([math.nan, 2.0]), "nan,2"),
        )
    ],
    *[
        Case(
            f"{what}_wrong_length",
            SettingsError,
            f"{what}: expected 1 or 2 values",
            _paper(**{what: np.array([1.0, 2.0, 3.0])}),
            _cli_paper("--goal", GOAL, f"--{what.replace('_', '-')}", "1,2,3"),
            cli_match=f"--{what.replace('_', '-')}: expected 1 value or 2",
        )
        for what in ("velocity_max", "accel_max")
    ],
    *[
        Case(
            f"velocity_scale_{label}",
            SettingsError,
            "velocity_scale: the speed override must be in \\(0, 1\\]",
            _paper(velocity_scale=value),
            _cli_paper("--goal", GOAL, f"--velocity-scale={value}"),
            cli_match="--velocity-scale: must be in \\(0, 1\\]",
        )
        for label, value in (
            ("zero", 0.0),
            ("negative", -0.5),
            ("above_one", 1.5),
            ("nan", math.nan),
        )
    ],
    *[
        Case(
            f"optimum_margin_{label}",
            SettingsError,
            "optimum_margin: must be in \\[0, 1\\)",
            _paper(plan="optimum", optimum_margin=value),
            _cli_paper("--goal", GOAL, "--plan", "optimum", f"--optimum-margin={value}"),
            cli_match="--optimum-margin: must be in \\[0, 1\\)",
        )
        for label, value in (("negative", -0.1), ("one", 1.0), ("nan", math.nan))
    ],
    Case(
        "line_rows_unknown",
        SettingsError,
        "line_rows: expected one of nominal, both",
        _paper(line_rows="urdf"),
        None,  # argparse's choices refuse it on the command line
    ),
    # ---- settings --------------------------------------------------------------------------
    Case(  # the arrival's friction part would drop it without a word
        "model_friction_with_arrival_friction",
        SettingsError,
        "model_friction: the arrival's friction part .* ask for one of them",
        _paper(model_friction=True),
        _cli_paper("--goal", GOAL, "--model", "full", "--model-friction"),
        cli_match="--model-friction: the arrival's friction part",
    ),
    Case("s0_zero", SettingsError, "s0", _paper(s0=0.0), None),  # s0 is not a CLI option
    Case("s0_negative", SettingsError, "s0", _paper(s0=-1.0), None),
    Case(
        "kp_zero",
        SettingsError,
        "kp: gains must be positive",
        lambda tmp: Gains(np.array([0.0, 1.0]), np.array([1.0, 1.0])),
        _cli_paper("--goal", GOAL, "--kp", "0,1", "--kv", "1,1"),
    ),
    Case(
        "kv_negative",
        SettingsError,
        "kv: gains must be positive",
        lambda tmp: Gains(np.array([1.0, 1.0]), np.array([-1.0, 1.0])),
        _cli_paper("--goal", GOAL, "--kp", "1,1", "--kv=-1,1"),
    ),
    Case(
        "kvc_zero",
        SettingsError,
        "kvc: gain must be positive",
        lambda tmp: Gains(np.ones(2), np.ones(2), kvc=0.0),
        _cli_paper("--goal", GOAL, "--kvc", "0"),
    ),
    Case(
        "nominal_inertia_wrong_length",
        SettingsError,
        "nominal_inertia: expected 1 or 2 values",
        _paper(nominal_inertia=np.array([1.0, 2.0, 3.0])),
        _cli_paper("--goal", GOAL, "--nominal-inertia", "1,2,3"),
        cli_match="--nominal-inertia: expected 1 or 2 values",  # the option, as typed
    ),
    Case("dt_zero", SettingsError, "dt", _paper(dt=0.0), _cli_paper("--goal", GOAL, "--dt", "0")),
    Case(
        "dt_negative",
        SettingsError,
        "dt",
        _paper(dt=-1e-4),
        _cli_paper("--goal", GOAL, "--dt=-1e-4"),
    ),
    Case(
        "duration_shorter_than_plan",
        SettingsError,
        "duration: shorter than the planned motion",
        _paper(duration=0.1),
        _cli_paper("--goal", GOAL, "--duration", "0.1"),
    ),
    Case(
        "rate_zero",
        SettingsError,
        "rate",
        _paper(rate=0.0, duration=1.0),
        _cli_paper("--goal", GOAL, "--rate", "0"),
    ),
    # ---- paths through waypoints (issue 21, item 6) ------------------------------------------
    Case(
        "via_outside_limits",
        ConfigurationError,
        "via point 1 \\(waypoint 2\\) joint 'joint1': outside the joint limits",
        _paper(via=[[4.0, 0.1]]),
        _cli_paper("--goal", GOAL, "--via", "4,0.1"),
    ),
    Case(
        "via_duplicate",
        ConfigurationError,
        "waypoints 2 and 3: are the same configuration",
        _paper(via=[[0.2, 0.1], [0.2, 0.1]]),
        _cli_paper("--goal", GOAL, "--via", "0.2,0.1;0.2,0.1"),
    ),
    Case(
        "via_wrong_length",
        ConfigurationError,
        "via point 2 \\(waypoint 3\\): expected 2 values",
        _paper(via=[[0.2, 0.1], [0.3]]),
        _cli_paper("--goal", GOAL, "--via", "0.2,0.1;0.3"),
    ),
    Case(
        "max_deviation_negative",
        SettingsError,
        "max_deviation at corner 1 \\(waypoint 2\\): must be finite and ≥ 0",
        _paper(via=[[0.2, 0.1]], max_deviation=-0.01),
        _cli_paper("--goal", GOAL, "--via", "0.2,0.1", "--max-deviation=-0.01"),
    ),
    Case(
        "max_deviation_nan",
        SettingsError,
        "max_deviation at corner 2 \\(waypoint 3\\): must be finite",
        _paper(via=[[0.2, 0.1], [0.3, 0.4]], max_deviation=[0.1, math.nan]),
        _cli_paper("--goal", GOAL, "--via", "0.2,0.1;0.3,0.4", "--max-deviation", "0.1,nan"),
    ),
    Case(
        "max_deviation_per_corner_count",
        SettingsError,
        "max.deviation: expected one value or one per corner \\(1\\)",
        _paper(via=[[0.2, 0.1]], max_deviation=[0.1, 0.1]),
        _cli_paper("--goal", GOAL, "--via", "0.2,0.1", "--max-deviation", "0.1,0.1"),
    ),
    Case(
        "path_unknown",
        SettingsError,
        "path: expected one of line, blend, spline",
        _paper(via=[[0.2, 0.1]], path="polyline"),
        None,  # argparse's choices refuse it on the command line
    ),
    Case(
        "start_velocity_wrong_length",
        ConfigurationError,
        "start_velocity: expected 2 values",
        _paper(start_velocity=[1.0, 2.0, 3.0]),
        _cli_paper("--goal", GOAL, "--start-velocity", "1,2,3"),
    ),
    Case(
        "start_velocity_not_finite",
        ConfigurationError,
        "start_velocity joint 'joint2': value is not finite",
        _paper(start_velocity=[0.1, math.inf]),
        _cli_paper("--goal", GOAL, "--start-velocity", "0.1,inf"),
    ),
    Case(
        "start_velocity_with_spline",
        SettingsError,
        "path: a start while moving takes the blended lead-in",
        _paper(start_velocity=[1.0, 0.0], via=[[0.2, 0.1]], path="spline"),
        _cli_paper(
            "--goal", GOAL, "--via", "0.2,0.1", "--path", "spline", "--start-velocity", "1,0"
        ),
        cli_match="--path: a start while moving takes the blended lead-in",
    ),
    Case(
        "waypoint_file_bad_number",
        WaypointFileError,
        "waypoints_bad_number.csv', line 3, column 5: 'abc' is not a number",
        _file_task("waypoints_bad_number.csv"),
        _cli_paper("--waypoints", str(DATA / "waypoints_bad_number.csv")),
    ),
    Case(
        "waypoint_file_bad_names",
        WaypointFileError,
        "joint names do not match the arm's \\(joint1, joint2\\): not joints of the arm: 'elbow'",
        _file_task("waypoints_bad_names.json"),
        _cli_paper("--waypoints", str(DATA / "waypoints_bad_names.json")),
    ),
    Case(
        "waypoint_file_one_point",
        SettingsError,
        "--waypoints.*at least two waypoints",
        _file_task("waypoints_one_point.csv"),
        _cli_paper("--waypoints", str(DATA / "waypoints_one_point.csv")),
    ),
    Case(
        "gravity_nan",
        SettingsError,
        "gravity: must be a finite magnitude",
        lambda tmp: load_robot(PAPER_URDF, gravity=math.nan, geometry=False),
        _cli_paper("--goal", GOAL, "--gravity", "nan"),
    ),
    Case(
        "gravity_negative",
        SettingsError,
        "gravity: must be a finite magnitude >= 0",
        lambda tmp: load_robot(PAPER_URDF, gravity=-9.81, geometry=False),
        _cli_paper("--goal", GOAL, "--gravity=-9.81"),
    ),
]

CLI_CASES = [c for c in CASES if c.cli is not None]


def test_the_corpus_is_large_enough() -> None:
    """The issue asks for at least 15 bad inputs, run through the API and the CLI."""
    assert len(CASES) >= 15
    assert len(CLI_CASES) >= 15
    assert len({c.name for c in CASES}) == len(CASES)


@pytest.mark.parametrize("case", CASES, ids=lambda c: c.name)
def test_api_raises_a_specific_one_line_error(case: Case, tmp_path: Path) -> None:
    """The API raises the case's own TimescaleError subclass, with a one-line message that
    names the problem (the file, joint or setting)."""
    with pytest.raises(case.error) as info:
        case.api(tmp_path)
    message = str(info.value)
    assert "\n" not in message
    assert _search(case.match, message), message
    if case.name in URDFS:
        assert f"{case.name}.urdf" in message or "link2" in message or "joint" in message


def _search(pattern: str, text: str) -> bool:
    import re

    return re.search(pattern, text) is not None


@pytest.mark.parametrize("case", CLI_CASES, ids=lambda c: c.name)
def test_cli_prints_one_line_and_exits_nonzero_without_output(
    case: Case, tmp_path: Path, capfd: pytest.CaptureFixture[str]
) -> None:
    """``timescale run`` exits with 2 and prints exactly one stderr line ``timescale: error:``
    naming the problem (captured at the file-descriptor level, so C++ messages of urdfdom
    count too); no traceback; none of the requested output files exists afterwards."""
    inputs = tmp_path / "inputs"
    inputs.mkdir()
    if case.name in URDFS:
        _urdf(inputs, case.name)
    out = tmp_path / "out"
    out.mkdir()
    argv = [a.replace("{tmp}", str(inputs)) for a in case.cli or []]
    outputs = ["--json", "s.json", "--csv", "s.csv", "--npz", "s.npz", "--plot", "s.png"]
    argv = ["run", *argv, *[a if a.startswith("--") else str(out / a) for a in outputs]]
    argv += ["--no-optimum", "--quiet"]
    code = main(argv)
    captured = capfd.readouterr()
    assert code == 2
    lines = [line for line in captured.err.splitlines() if line.strip()]
    assert len(lines) == 1, captured.err
    assert lines[0].startswith("timescale: error: ")
    assert "Traceback" not in captured.err + captured.out
    assert _search(case.cli_match or case.match, lines[0]), lines[0]
    assert sorted(p.name for p in out.iterdir()) == []  # no partial or temporary file


# ---- the sweep command ------------------------------------------------------------------------
SWEEP_CASES = {
    "payload_minus_one": (["paper", "--payload=-1"], "payload: must be > -1"),
    "mass_scale_zero": (["paper", "--mass-scale", "0,1"], "--mass-scale: factors must be positive"),
    "friction_negative": (
        ["paper", "--friction-scale=-1"],
        "--friction-scale: must be non-negative",
    ),
    "noise_negative": (["paper", "--noise-q=-0.1"], "--noise-q: noise must be non-negative"),
    "rate_zero": (["paper", "--rate", "0"], "rate: control rates must be positive"),
    "bad_range": (["paper", "--payload", "0:1:x"], "--payload: expected LO:HI:N"),
    "workers_zero": (["paper", "--workers", "0"], "--workers: must be at least 1"),
    "goal_missing": ([str(PAPER_URDF)], "--goal: give the goal"),
    "goal_wrong_length": ([str(PAPER_URDF), "--goal", "1,2,3"], "goal: expected 2 values"),
    "duration_short": (["paper", "--duration", "0.1"], "duration: shorter than the planned"),
    "unknown_model": (["paper", "--model", "exact"], "model: expected one of"),
}


@pytest.mark.parametrize("name", sorted(SWEEP_CASES))
def test_sweep_cli_rejects_bad_settings_before_writing(
    name: str, tmp_path: Path, capfd: pytest.CaptureFixture[str]
) -> None:
    """``timescale sweep`` validates every setting before the first cell: exit 2, one line,
    no CSV and no plot written."""
    args, match = SWEEP_CASES[name]
    out = tmp_path / "sweep.csv"
    code = main(["sweep", *args, "--out", str(out), "--plot", str(tmp_path / "s.png"), "-q"])
    captured = capfd.readouterr()
    assert code == 2
    lines = [line for line in captured.err.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("timescale: error: "), captured.err
    assert match in lines[0], lines[0]
    assert "Traceback" not in captured.err
    assert list(tmp_path.iterdir()) == []


def test_sweep_refuses_a_file_of_another_sweep(tmp_path: Path) -> None:
    """Resuming into a CSV written by a sweep with other fixed settings is refused (it would
    mix two experiments in one table), and the file is left as it was."""
    from timescale.exceptions import OutputError
    from timescale.studies.sweep import COLUMNS, SweepSpec, run_sweep

    out = tmp_path / "sweep.csv"
    row = ",".join(["other", "cell"] + [""] * (len(COLUMNS) - 2))
    text = ",".join(COLUMNS) + "\n" + row + "\n"
    out.write_text(text)
    spec = SweepSpec("paper", schemes=("time_scaling",), models=("diagonal",))
    with pytest.raises(OutputError, match="other fixed settings"):
        run_sweep(spec, out, workers=1, progress=False)
    assert out.read_text() == text


@pytest.mark.parametrize(
    "extra", [[], ["--via", "0.2,0.1", "--path", "spline"]], ids=["no_via", "spline"]
)
def test_max_deviation_without_corners_is_refused(
    extra: list[str], capfd: pytest.CaptureFixture[str]
) -> None:
    """``run --max-deviation`` where the path has no blended corner (no via points, or a
    spline) is refused with one line and exit 2 rather than ignored."""
    code = main(["run", str(PAPER_URDF), "--goal", GOAL, "--max-deviation", "0.1", *extra])
    lines = [ln for ln in capfd.readouterr().err.splitlines() if ln.strip()]
    assert code == 2 and len(lines) == 1
    assert lines[0].startswith("timescale: error: --max-deviation: only a blended path has")
