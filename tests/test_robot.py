"""Tests of the robot model layer (timescale.model.robot, .urdf, .catalogue): the paper's arm
against its closed form, physical sanity of every arm that loads, name resolution, joint
selection, limits and bad input.
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Callable
from functools import cache
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import reference_two_link as ref

from timescale.exceptions import (
    JointNameError,
    LimitError,
    ModelError,
    RobotLoadError,
    SettingsError,
    TimescaleError,
    UnknownRobotError,
    UnsupportedJointError,
)
from timescale.model.catalogue import load_robot, robot_names
from timescale.model.robot import STANDARD_GRAVITY, Robot

TWO_LINK = "two_link_direct_drive"
TWO_LINK_URDF = Path(__file__).resolve().parents[1] / "robots" / f"{TWO_LINK}.urdf"

#: Robots the sanity tests run on, with their number of controlled joints by default.
ARMS = {
    TWO_LINK: 2,
    "ur3": 6,
    "ur5": 6,
    "ur10": 6,
    "panda": 7,  # fingers locked by default
    "z1": 6,  # gripper locked by default
    "xarm7": 7,
}

N_CLOSED_FORM = 200  #: random states for the closed-form comparison
N_SANITY = 4  #: random states per robot for the physical sanity checks
RTOL = 1e-9


# ---- helpers -------------------------------------------------------------------------------
@cache
def _load_or_none(name: str) -> Robot | None:
    try:
        return load_robot(name, geometry=False)
    except (UnknownRobotError, RobotLoadError):
        return None


def _arm(name: str) -> Robot:
    robot = _load_or_none(name)
    if robot is None:
        pytest.skip(f"robot '{name}' is not available")
    return robot


def _rng(*key: object) -> np.random.Generator:
    return np.random.default_rng(zlib.crc32(repr(key).encode()))


def _random_q(robot: Robot, rng: np.random.Generator) -> np.ndarray:
    lo = np.maximum(robot.q_lower, -np.pi)
    hi = np.minimum(robot.q_upper, np.pi)
    return rng.uniform(lo, hi)


def _random_v(robot: Robot, rng: np.random.Generator, scale: float = 2.0) -> np.ndarray:
    """A velocity with every component nonzero (|v_i| >= 0.1 scale), so sgn(q̇) is defined."""
    mag = rng.uniform(0.1 * scale, scale, robot.n)
    return mag * rng.choice([-1.0, 1.0], robot.n)


def rel_err(actual: np.ndarray, expected: np.ndarray, floor: float = 1e-6) -> float:
    """max |actual − expected| / max(max |expected|, floor): relative error of a vector/matrix.

    The floor (in the quantity's SI unit) only matters when the expected value is ~0.
    """
    actual = np.asarray(actual, dtype=float)
    expected = np.asarray(expected, dtype=float)
    scale = max(float(np.max(np.abs(expected))), floor)
    return float(np.max(np.abs(actual - expected))) / scale


def _urdf(
    tmp_path: Path,
    *,
    name: str = "bad.urdf",
    joint2_type: str = "revolute",
    effort2: str = "4",
    mass2: str = "3.88",
    inertia2: str = 'ixx="0.09" ixy="0" ixz="0" iyy="0.09" iyz="0" izz="0.001"',
    root: str = "robot",
) -> Path:
    """A small two-link URDF with one thing to vary, written to tmp_path."""
    limit2 = (
        ""
        if joint2_type in ("floating", "fixed")
        else f'<limit lower="-3" upper="3" effort="{effort2}" velocity="10"/>'
    )
    if joint2_type == "continuous":
        limit2 = f'<limit effort="{effort2}" velocity="10"/>'
    text = f"""<?xml version="1.0"?>
<{root} name="small">
  <link name="base"/>
  <link name="link1">
    <inertial><origin xyz="0 0 -0.091"/><mass value="23.9"/>
      <inertia ixx="1.27" ixy="0" ixz="0" iyy="1.27" iyz="0" izz="0.01"/></inertial>
  </link>
  <link name="link2">
    <inertial><origin xyz="0 0 -0.048"/><mass value="{mass2}"/>
      <inertia {inertia2}/></inertial>
  </link>
  <joint name="joint1" type="revolute">
    <parent link="base"/><child link="link1"/><axis xyz="1 0 0"/>
    <limit lower="-3" upper="3" effort="45" velocity="10"/>
  </joint>
  <joint name="joint2" type="{joint2_type}">
    <parent link="link1"/><child link="link2"/><origin xyz="0 0 -0.45"/><axis xyz="1 0 0"/>
    {limit2}
  </joint>
</{root}>
"""
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


# ---- the paper's arm against the Appendix's closed form ----------------------------------------
@pytest.fixture(scope="module")
def two_link() -> Robot:
    return load_robot(TWO_LINK, gravity=ref.G)


def _two_link_states(n: int = N_CLOSED_FORM):
    """Seeded random (q, q̇, q̈, τ), q̇ with both components nonzero."""
    rng = np.random.default_rng(20060101)
    for _ in range(n):
        q = rng.uniform(-np.pi, np.pi, 2)
        v = rng.uniform(0.05, 6.0, 2) * rng.choice([-1.0, 1.0], 2)
        a = rng.uniform(-60.0, 60.0, 2)
        tau = rng.uniform(ref.TAU_MIN, ref.TAU_MAX)
        yield q, v, a, tau


#: quantity -> (timescale's value, closed-form value) for one state
CLOSED_FORM: dict[str, Callable[..., tuple[np.ndarray, np.ndarray]]] = {
    "mass_matrix": lambda r, q, v, a, t: (r.mass_matrix(q), ref.mass_matrix(q)),
    "coriolis_vector": lambda r, q, v, a, t: (r.coriolis(q, v), ref.coriolis_matrix(q, v) @ v),
    "coriolis_matrix": lambda r, q, v, a, t: (
        r.coriolis_matrix(q, v),
        ref.coriolis_matrix(q, v),
    ),
    "gravity_torque": lambda r, q, v, a, t: (r.gravity_torque(q), ref.gravity_torque(q)),
    "friction_torque": lambda r, q, v, a, t: (r.friction_torque(v), ref.friction_torque(v)),
    "forward_dynamics": lambda r, q, v, a, t: (
        r.forward_dynamics(q, v, t),
        ref.forward_dynamics(q, v, t),
    ),
    "inverse_dynamics": lambda r, q, v, a, t: (
        r.inverse_dynamics(q, v, a),
        ref.inverse_dynamics(q, v, a),
    ),
}


@pytest.mark.parametrize("quantity", list(CLOSED_FORM))
def test_two_link_urdf_matches_appendix_closed_form(two_link: Robot, quantity: str) -> None:
    """The Pinocchio model of robots/two_link_direct_drive.urdf reproduces the Appendix's M, C q̇,
    C, g, f, forward and inverse dynamics to 1e-9 relative on 200 seeded random states."""
    worst = 0.0
    for q, v, a, tau in _two_link_states():
        actual, expected = CLOSED_FORM[quantity](two_link, q, v, a, tau)
        assert np.shape(actual) == np.shape(expected)
        worst = max(worst, rel_err(actual, expected))
    assert worst < RTOL, f"{quantity}: max relative error {worst:.3e}"


def test_two_link_urdf_carries_table1_friction_and_section6_limits(two_link: Robot) -> None:
    """The URDF's joints, friction coefficients and torque limits are the paper's."""
    assert two_link.joint_names == ("joint1", "joint2")
    assert two_link.joint_kinds == ("revolute", "revolute")
    np.testing.assert_array_equal(two_link.viscous, ref.B)
    np.testing.assert_array_equal(two_link.coulomb, ref.FC)
    np.testing.assert_array_equal(two_link.torque_max, ref.TAU_MAX)
    np.testing.assert_array_equal(two_link.torque_min, ref.TAU_MIN)
    assert two_link.gravity == ref.G
    assert two_link.mass_matrix(np.zeros(2)).shape == (2, 2)


def test_two_link_hangs_down_at_zero_and_positive_q_swings_towards_plus_y(two_link: Robot) -> None:
    """Convention: at q = 0 the tip is l1 + l2 straight below joint1; q1 = π/2 puts the
    (straight) arm horizontal along +y; the arm stays in the y-z plane."""
    model = two_link.model
    data = model.createData()
    j1 = model.getJointId("joint1")
    tool = model.getFrameId("tool")

    def tip(q: np.ndarray) -> np.ndarray:
        pin.framesForwardKinematics(model, data, q)
        return data.oMf[tool].translation - data.oMi[j1].translation

    np.testing.assert_allclose(tip(np.zeros(2)), [0.0, 0.0, -(ref.L1 + ref.L2)], atol=1e-12)
    np.testing.assert_allclose(tip(np.array([np.pi / 2, 0.0])), [0, ref.L1 + ref.L2, 0], atol=1e-12)
    for q, *_ in _two_link_states(20):
        expected = [
            0.0,
            ref.L1 * np.sin(q[0]) + ref.L2 * np.sin(q[0] + q[1]),
            -ref.L1 * np.cos(q[0]) - ref.L2 * np.cos(q[0] + q[1]),
        ]
        np.testing.assert_allclose(tip(q), expected, atol=1e-12)


def test_two_link_only_joint_axis_inertia_enters_planar_dynamics(tmp_path: Path) -> None:
    """Changing the inertia components other than ixx (about the joint axis) of a link leaves the
    joint-space dynamics unchanged: the URDF's iyy, izz choice does not matter."""
    base = _urdf(tmp_path, name="base.urdf")
    other = _urdf(
        tmp_path,
        name="other.urdf",
        inertia2='ixx="0.09" ixy="0.002" ixz="-0.003" iyy="0.5" iyz="0.01" izz="0.3"',
    )
    r0 = load_robot(base, gravity=ref.G)
    r1 = load_robot(other, gravity=ref.G)
    for q, v, a, _ in _two_link_states(20):
        assert rel_err(r1.mass_matrix(q), r0.mass_matrix(q)) < RTOL
        assert rel_err(r1.coriolis(q, v), r0.coriolis(q, v)) < RTOL
        assert rel_err(r1.inverse_dynamics(q, v, a), r0.inverse_dynamics(q, v, a)) < RTOL
        assert rel_err(r1.mass_matrix(q), ref.mass_matrix(q)) < RTOL


def test_two_link_visual_geometry_loads_for_meshcat() -> None:
    """The default load of the paper's arm has visual geometry (links, joints, tool)."""
    robot = load_robot(TWO_LINK)
    assert robot.visual_model is not None
    assert robot.visual_model.ngeoms >= 5
    assert robot.gravity == STANDARD_GRAVITY


# ---- physical sanity of every arm that loads -------------------------------------------------
@pytest.fixture(params=list(ARMS))
def arm(request: pytest.FixtureRequest) -> Robot:
    return _arm(request.param)


def test_mass_matrix_is_crbas_upper_triangle_mirrored(arm: Robot) -> None:
    """M(q) is exactly symmetric, its upper triangle CRBA's (the bytes of the symmetrisation
    np.triu(M) + np.triu(M, 1).T it replaced, −0.0 made 0.0 as there), and its columns are the
    RNEA's M e_j = rnea(q, 0, e_j) − g(q) (an independent algorithm, to rounding)."""
    rng = _rng(arm.name, "Mtri")
    data = arm.model.createData()
    zero = np.zeros(arm.n)
    for _ in range(N_SANITY):
        q = _random_q(arm, rng)
        M = arm.mass_matrix(q)
        C = pin.crba(arm.model, data, q)
        assert M.tobytes() == M.T.tobytes()
        assert M.tobytes() == (np.triu(C) + np.triu(C, 1).T).tobytes()
        g = pin.computeGeneralizedGravity(arm.model, data, q).copy()
        for j, e in enumerate(np.eye(arm.n)):
            col = pin.rnea(arm.model, data, q, zero, e) - g
            np.testing.assert_allclose(M[:, j], col, rtol=0, atol=1e-12 * np.abs(M).max())


def test_mass_matrix_symmetric_positive_definite(arm: Robot) -> None:
    """M(q) is symmetric positive definite, and ½ q̇ᵀ M q̇ is the kinetic energy."""
    rng = _rng(arm.name, "M")
    for _ in range(N_SANITY):
        q, v = _random_q(arm, rng), _random_v(arm, rng)
        M = arm.mass_matrix(q)
        assert M.shape == (arm.n, arm.n)
        np.testing.assert_allclose(M, M.T, rtol=0, atol=1e-14 * np.abs(M).max())
        assert np.linalg.eigvalsh(M).min() > 0
        np.testing.assert_allclose(arm.kinetic_energy(q, v), 0.5 * v @ M @ v, rtol=1e-12)


def test_forward_and_inverse_dynamics_are_inverses(arm: Robot) -> None:
    """forward_dynamics(q, q̇, inverse_dynamics(q, q̇, q̈)) = q̈ and the other way round."""
    rng = _rng(arm.name, "fd-id")
    for _ in range(N_SANITY):
        q, v = _random_q(arm, rng), _random_v(arm, rng)
        a = rng.uniform(-5.0, 5.0, arm.n)
        tau = rng.uniform(arm.torque_min, arm.torque_max)
        assert rel_err(arm.forward_dynamics(q, v, arm.inverse_dynamics(q, v, a)), a) < 1e-8
        assert rel_err(arm.inverse_dynamics(q, v, arm.forward_dynamics(q, v, tau)), tau) < 1e-8


def test_gravity_torque_is_gradient_of_potential_energy(arm: Robot) -> None:
    """g(q) = ∂U/∂q, U = potential_energy, by central finite differences."""
    rng = _rng(arm.name, "g")
    h = 1e-5
    for _ in range(N_SANITY):
        q = _random_q(arm, rng)
        grad = np.empty(arm.n)
        for i in range(arm.n):
            e = np.zeros(arm.n)
            e[i] = h
            grad[i] = (arm.potential_energy(q + e) - arm.potential_energy(q - e)) / (2 * h)
        g = arm.gravity_torque(q)
        np.testing.assert_allclose(g, grad, rtol=0, atol=1e-6 * max(1.0, np.abs(g).max()))


def test_mdot_minus_two_c_is_skew_symmetric(arm: Robot) -> None:
    """Ṁ(q, q̇) − 2 C(q, q̇) is skew-symmetric (C from coriolis_matrix, Ṁ by central finite
    differences of M along q̇)."""
    rng = _rng(arm.name, "skew")
    h = 1e-6
    for _ in range(N_SANITY):
        q, v = _random_q(arm, rng), _random_v(arm, rng)
        m_dot = (arm.mass_matrix(q + h * v) - arm.mass_matrix(q - h * v)) / (2 * h)
        N = m_dot - 2.0 * arm.coriolis_matrix(q, v)
        scale = max(1.0, np.abs(m_dot).max(), np.abs(arm.coriolis_matrix(q, v)).max())
        np.testing.assert_allclose(N + N.T, 0.0, atol=1e-6 * scale)


def test_coriolis_vector_equals_coriolis_matrix_times_velocity(arm: Robot) -> None:
    """coriolis(q, q̇) (RNEA) equals coriolis_matrix(q, q̇) @ q̇."""
    rng = _rng(arm.name, "Cv")
    for _ in range(N_SANITY):
        q, v = _random_q(arm, rng), _random_v(arm, rng)
        Cv = arm.coriolis_matrix(q, v) @ v
        scale = max(1.0, np.abs(arm.gravity_torque(q)).max())
        np.testing.assert_allclose(arm.coriolis(q, v), Cv, rtol=1e-9, atol=1e-12 * scale)


# ---- loading ---------------------------------------------------------------------------------
@pytest.mark.parametrize(("name", "n"), list(ARMS.items()))
def test_name_resolves_to_a_loadable_arm(name: str, n: int) -> None:
    """Each known name loads (with geometry) into an arm with the expected number of joints."""
    if name not in robot_names():
        pytest.skip(f"robot '{name}' is not available")
    robot = load_robot(name)
    assert robot.name == name
    assert Path(robot.source).is_file()
    assert robot.n == n == len(robot.joint_names)
    assert set(robot.joint_kinds) <= {"revolute", "prismatic"}
    assert np.all(robot.torque_max > 0) and np.all(robot.torque_min < 0)


def test_project_robot_resolves_to_robots_folder() -> None:
    """two_link_direct_drive resolves to this project's robots/ file (installed as package data:
    the same file in an editable install, an identical copy in a wheel install)."""
    found = Path(robot_names()[TWO_LINK]).resolve()
    assert found.name == TWO_LINK_URDF.name
    assert found.read_bytes() == TWO_LINK_URDF.read_bytes()


def test_robot_names_lists_project_and_example_robot_data_arms() -> None:
    """robot_names() contains the project's arm and example-robot-data's ur5."""
    names = robot_names()
    assert TWO_LINK in names
    assert "ur5" in names
    assert all(Path(p).suffix == ".urdf" for p in names.values())


@pytest.mark.parametrize("as_path", [True, False], ids=["Path", "str"])
def test_urdf_file_path_loads(as_path: bool) -> None:
    """A path to a URDF file (Path or str) loads; its name is the file stem; same dynamics."""
    source = TWO_LINK_URDF if as_path else str(TWO_LINK_URDF)
    robot = load_robot(source, gravity=ref.G)
    assert robot.name == TWO_LINK
    assert Path(robot.source) == TWO_LINK_URDF
    q = np.array([0.3, -1.1])
    assert rel_err(robot.mass_matrix(q), ref.mass_matrix(q)) < RTOL
    assert rel_err(robot.gravity_torque(q), ref.gravity_torque(q)) < RTOL


def test_urdf_file_path_outside_the_project_loads(tmp_path: Path) -> None:
    """A URDF anywhere on disk loads by path, also when the name is not a known robot."""
    path = _urdf(tmp_path, name="my_arm.urdf")
    robot = load_robot(path)
    assert robot.name == "my_arm"
    assert robot.joint_names == ("joint1", "joint2")


def test_joint_selection_keeps_names_in_model_order() -> None:
    """joints=[...] controls exactly those joints, named as in the URDF, in the model's order
    (the order of the list does not matter)."""
    ur5 = _arm("ur5")
    chosen = ["shoulder_lift_joint", "elbow_joint", "wrist_2_joint"]
    robot = load_robot("ur5", joints=chosen, geometry=False)
    assert robot.joint_names == tuple(chosen)
    assert robot.n == 3
    assert set(robot.locked) == set(ur5.joint_names) - set(chosen)
    shuffled = load_robot("ur5", joints=list(reversed(chosen)), geometry=False)
    assert shuffled.joint_names == tuple(chosen)


def test_locked_joint_values_are_used_in_the_dynamics() -> None:
    """A locked joint is held at its given value: the reduced model's gravity torque equals the
    full model's at that configuration."""
    full = _arm("ur5")
    free = [n for n in full.joint_names if n != "elbow_joint"]
    robot = load_robot("ur5", joints=free, locked={"elbow_joint": 0.7}, geometry=False)
    assert robot.locked == {"elbow_joint": 0.7}
    assert robot.joint_names == tuple(free)
    rng = _rng("locked")
    q_free = _random_q(robot, rng)
    q_full = np.insert(q_free, full.joint_names.index("elbow_joint"), 0.7)
    expected = np.delete(full.gravity_torque(q_full), full.joint_names.index("elbow_joint"))
    assert rel_err(robot.gravity_torque(q_free), expected) < RTOL


def test_locked_default_is_zero_clipped_and_fingers_locked() -> None:
    """Panda's fingers are locked by default (at 0) and a locked value outside the joint's
    limits is clipped into them."""
    panda = _arm("panda")
    assert panda.n == 7
    assert set(panda.locked) == {"panda_finger_joint1", "panda_finger_joint2"}
    assert all(v == 0.0 for v in panda.locked.values())
    clipped = load_robot("panda", locked={"panda_finger_joint1": 1.0}, geometry=False)
    assert clipped.locked["panda_finger_joint1"] == pytest.approx(0.04)


def test_locked_unknown_joint_is_rejected() -> None:
    """locked={name: value} with a name the model does not have raises JointNameError."""
    with pytest.raises(JointNameError, match="no_such_joint"):
        load_robot(TWO_LINK, locked={"no_such_joint": 0.0})


def test_torque_limit_overrides_symmetric_scalar_and_asymmetric() -> None:
    """torque_max alone sets τ^min = −τ^max (scalars broadcast); τ^min and τ^max may differ
    in magnitude; with_torque_limits gives a copy with other limits."""
    r = load_robot(TWO_LINK, torque_max=10.0)
    np.testing.assert_array_equal(r.torque_max, [10.0, 10.0])
    np.testing.assert_array_equal(r.torque_min, [-10.0, -10.0])
    r = load_robot(TWO_LINK, torque_max=[30.0, 3.0])
    np.testing.assert_array_equal(r.torque_min, [-30.0, -3.0])
    r = load_robot(TWO_LINK, torque_min=[-20.0, -1.0], torque_max=[45.0, 4.0])
    np.testing.assert_array_equal(r.torque_min, [-20.0, -1.0])
    np.testing.assert_array_equal(r.torque_max, [45.0, 4.0])
    r = load_robot(TWO_LINK, torque_min=[-20.0, -1.0])  # τ^max from the URDF
    np.testing.assert_array_equal(r.torque_max, ref.TAU_MAX)
    r2 = r.with_torque_limits(torque_max=[50.0, 5.0])
    np.testing.assert_array_equal(r2.torque_max, [50.0, 5.0])
    np.testing.assert_array_equal(r2.torque_min, [-20.0, -1.0])
    np.testing.assert_array_equal(r.torque_max, ref.TAU_MAX)  # the original is unchanged


@pytest.mark.parametrize("name", [TWO_LINK, "ur5"])
def test_gravity_setting_scales_gravity_torque(name: str) -> None:
    """g(q) is proportional to the gravity magnitude (load_robot(gravity=...), with_gravity),
    zero without gravity; the default is 9.81."""
    if name not in robot_names():
        pytest.skip(f"robot '{name}' is not available")
    default = load_robot(name, geometry=False)
    assert default.gravity == STANDARD_GRAVITY
    paper = load_robot(name, gravity=9.8, geometry=False)
    zero = load_robot(name, gravity=0.0, geometry=False)
    doubled = paper.with_gravity(19.6)
    q = _random_q(default, _rng(name, "gravity"))
    g = paper.gravity_torque(q)
    assert np.abs(g).max() > 1e-3
    assert rel_err(default.gravity_torque(q), g * STANDARD_GRAVITY / 9.8) < RTOL
    assert rel_err(doubled.gravity_torque(q), 2.0 * g) < RTOL
    np.testing.assert_allclose(zero.gravity_torque(q), 0.0, atol=1e-12)
    assert paper.gravity_torque(q) == pytest.approx(g)  # with_gravity left the original alone


# ---- bad input: the exception type and a message naming the problem ------------------------
def test_missing_file_raises_robot_load_error(tmp_path: Path) -> None:
    """A URDF path that does not exist: RobotLoadError naming the file."""
    path = tmp_path / "nowhere.urdf"
    with pytest.raises(RobotLoadError) as info:
        load_robot(path)
    assert str(path) in str(info.value)
    assert "no such file" in str(info.value)


def test_malformed_xml_raises_robot_load_error(tmp_path: Path) -> None:
    """Malformed XML: RobotLoadError naming the file and saying it is malformed."""
    path = tmp_path / "broken.urdf"
    path.write_text('<robot name="x"><link name="a"></robot>', encoding="utf-8")
    with pytest.raises(RobotLoadError) as info:
        load_robot(path)
    assert str(path) in str(info.value)
    assert "malformed XML" in str(info.value)


def test_root_not_robot_raises_robot_load_error(tmp_path: Path) -> None:
    """A root element other than <robot>: RobotLoadError naming the file and the element."""
    path = _urdf(tmp_path, root="sdf")
    with pytest.raises(RobotLoadError) as info:
        load_robot(path)
    assert str(path) in str(info.value)
    assert "<sdf>" in str(info.value)


def test_unknown_robot_name_suggests_the_closest_arms() -> None:
    """An unknown name: UnknownRobotError naming it and offering the closest names that load as
    serial arms (difflib, or a name it begins), not every known name; a name far from all
    offers none. ``known`` still holds every name."""
    with pytest.raises(UnknownRobotError) as info:
        load_robot("two_link_direct_drvie")  # a typo
    assert info.value.suggestions[0] == TWO_LINK
    assert f"did you mean '{TWO_LINK}'" in str(info.value)
    with pytest.raises(UnknownRobotError) as info:
        load_robot("two_link")  # the start of a name
    assert info.value.suggestions == [TWO_LINK]
    with pytest.raises(UnknownRobotError) as info:
        load_robot("no_such_robot_xyz")
    msg = str(info.value)
    assert "no_such_robot_xyz" in msg and info.value.suggestions == []
    assert TWO_LINK not in msg and "\n" not in msg
    assert TWO_LINK in info.value.known
    for name in info.value.suggestions:
        assert load_robot(name, geometry=False).is_serial


def test_robot_names_match_ignoring_case() -> None:
    """'TWO_LINK_Direct_Drive' is the project's two_link_direct_drive (same URDF, same name)."""
    robot = load_robot("TWO_LINK_Direct_Drive", geometry=False)
    assert robot.name == TWO_LINK and Path(robot.source) == Path(robot_names()[TWO_LINK])


@pytest.mark.parametrize("joint_type", ["floating", "continuous"])
def test_unsupported_joint_type_raises(tmp_path: Path, joint_type: str) -> None:
    """A floating or continuous joint: UnsupportedJointError naming the joint, its type, the file."""
    path = _urdf(tmp_path, joint2_type=joint_type)
    with pytest.raises(UnsupportedJointError) as info:
        load_robot(path)
    msg = str(info.value)
    assert "joint2" in msg and joint_type in msg and str(path) in msg
    assert info.value.joint == "joint2"


def test_continuous_joint_can_be_locked_at_a_value(tmp_path: Path) -> None:
    """A continuous joint is only rejected when controlled: locked away, the arm loads, and a
    given lock value is used (g1 as in the closed form at that q2)."""
    path = _urdf(tmp_path, joint2_type="continuous")
    robot = load_robot(path, joints=["joint1"], gravity=ref.G)
    assert robot.joint_names == ("joint1",)
    assert robot.locked == {"joint2": 0.0}
    robot = load_robot(path, joints=["joint1"], locked={"joint2": 0.5}, gravity=ref.G)
    assert robot.locked == {"joint2": 0.5}
    q1 = np.array([0.3])
    expected = ref.gravity_torque(np.array([0.3, 0.5]))[:1]
    assert rel_err(robot.gravity_torque(q1), expected) < RTOL


def test_unknown_joint_name_raises_joint_name_error() -> None:
    """joints=[...] with a name the model does not have: JointNameError naming it and listing
    the model's joints."""
    with pytest.raises(JointNameError) as info:
        load_robot(TWO_LINK, joints=["joint1", "elbow"])
    msg = str(info.value)
    assert "'elbow'" in msg and "joint1" in msg and "joint2" in msg


def test_empty_joint_selection_raises_joint_name_error() -> None:
    """joints=[] selects nothing: JointNameError."""
    with pytest.raises(JointNameError):
        load_robot(TWO_LINK, joints=[])


@pytest.mark.parametrize("bad", [math.inf, math.nan, -math.inf])
def test_non_finite_torque_limit_raises_limit_error(bad: float) -> None:
    """A non-finite torque limit: LimitError naming the joint and saying 'finite'."""
    with pytest.raises(LimitError) as info:
        load_robot(TWO_LINK, torque_max=[bad, 4.0])
    assert "joint1" in str(info.value) and "finite" in str(info.value)
    with pytest.raises(LimitError) as info:
        load_robot(TWO_LINK, torque_min=[-45.0, bad], torque_max=[45.0, 4.0])
    assert "joint2" in str(info.value) and "finite" in str(info.value)


@pytest.mark.parametrize("bad", [0.0, -3.0])
def test_non_positive_torque_max_raises_limit_error(bad: float) -> None:
    """τ^max <= 0: LimitError naming the joint and the value."""
    with pytest.raises(LimitError) as info:
        load_robot(TWO_LINK, torque_min=[-45.0, -4.0], torque_max=[45.0, bad])
    msg = str(info.value)
    assert "joint2" in msg and "torque_max must be positive" in msg and f"{bad}" in msg


def test_torque_min_not_below_torque_max_raises_limit_error() -> None:
    """τ^min >= τ^max: LimitError naming the joint."""
    with pytest.raises(LimitError) as info:
        load_robot(TWO_LINK, torque_min=[-45.0, 5.0], torque_max=[45.0, 4.0])
    msg = str(info.value)
    assert "joint2" in msg and "torque_min must be below torque_max" in msg
    assert "(got (5.0, 4.0))" in msg  # plain numbers, not np.float64(...)
    with pytest.raises(LimitError, match="joint1"):
        load_robot(TWO_LINK).with_torque_limits(torque_min=[45.0, -4.0])


def test_non_negative_torque_min_raises_limit_error() -> None:
    """0 <= τ^min < τ^max: LimitError (the joint could not brake)."""
    with pytest.raises(LimitError, match="joint1.*negative"):
        load_robot(TWO_LINK, torque_min=[1.0, -4.0])


def test_wrong_length_torque_limit_raises_settings_error() -> None:
    """A torque-limit array of the wrong length: SettingsError naming the setting (not as if it
    were a joint) and saying how many values are expected."""
    with pytest.raises(SettingsError, match=r"^torque_max: expected 1 or 2 values") as info:
        load_robot(TWO_LINK, torque_max=[1.0, 2.0, 3.0])
    assert info.value.name == "torque_max" and info.value.value == [1.0, 2.0, 3.0]


def test_negative_mass_raises_model_error(tmp_path: Path) -> None:
    """A negative link mass: ModelError naming the link and the value."""
    path = _urdf(tmp_path, mass2="-1.5")
    with pytest.raises(ModelError) as info:
        load_robot(path)
    msg = str(info.value)
    assert "link2" in msg and "mass" in msg and "-1.5" in msg


def test_zero_effort_limit_raises_limit_error(tmp_path: Path) -> None:
    """A URDF without effort limits (effort 0) and no override: LimitError naming the joint and
    the file and suggesting an override; an override makes it load."""
    path = _urdf(tmp_path, effort2="0")
    with pytest.raises(LimitError) as info:
        load_robot(path)
    msg = str(info.value)
    assert "joint2" in msg and str(path) in msg and "effort" in msg
    robot = load_robot(path, torque_max=[45.0, 4.0])
    np.testing.assert_array_equal(robot.torque_max, [45.0, 4.0])


def test_all_load_errors_are_timescale_errors(tmp_path: Path) -> None:
    """Every load failure derives from TimescaleError (what the CLI catches)."""
    for source in (tmp_path / "missing.urdf", "no_such_robot_xyz", _urdf(tmp_path, mass2="-1")):
        with pytest.raises(TimescaleError):
            load_robot(source)


# ---- velocity limits and mimic joints ------------------------------------------------------------
def _text_variant(old: str, new: str) -> str:
    text = TWO_LINK_URDF.read_text(encoding="utf-8")
    assert text.count(old) == 1, old
    return text.replace(old, new)


def test_velocity_limits_are_the_urdf_values() -> None:
    """Robot.velocity_max is the URDF's <limit velocity> per joint, in the model's joint order
    (UR5: 3.15 rad/s on the three big joints, 3.2 on the wrist; the paper's arm: 10 rad/s)."""
    ur5 = _arm("ur5")
    np.testing.assert_array_equal(ur5.velocity_max, [3.15, 3.15, 3.15, 3.2, 3.2, 3.2])
    assert ur5.velocity_unlimited == ()
    np.testing.assert_array_equal(load_robot(TWO_LINK).velocity_max, [10.0, 10.0])
    panda = _arm("panda")  # the fingers (0.2 m/s) are locked: only the arm's joints remain
    np.testing.assert_array_equal(panda.velocity_max, [2.175] * 4 + [2.61] * 3)
    faster = ur5.with_velocity_limits(6.0)
    np.testing.assert_array_equal(faster.velocity_max, np.full(6, 6.0))
    with pytest.raises(LimitError, match="'wrist_3_joint'.*velocity_max must be positive"):
        ur5.with_velocity_limits([1, 1, 1, 1, 1, 0])


def test_velocity_zero_in_the_urdf_means_no_limit_with_a_warning(tmp_path: Path) -> None:
    """<limit velocity="0"> (some files' "not given", e.g. example-robot-data's double
    pendulum) is the documented rule: no velocity limit (inf, never 0 or a silently unlimited
    plan): the joint is listed in velocity_unlimited and summary(), and a LimitWarning names
    the file and the joint."""
    from timescale.exceptions import LimitWarning

    text = _text_variant('effort="4" velocity="10"', 'effort="4" velocity="0"')  # joint 2 only
    path = tmp_path / "zero_velocity.urdf"
    path.write_text(text, encoding="utf-8")
    with pytest.warns(LimitWarning, match=r"zero_velocity\.urdf.*joint2.*no velocity limit"):
        robot = load_robot(path, geometry=False)
    assert robot.velocity_max[0] == 10.0 and robot.velocity_max[1] == math.inf
    assert robot.velocity_unlimited == ("joint2",)
    assert robot.summary()["velocity_unlimited"] == ["joint2"]


def test_velocity_zero_is_reported_by_the_cli_and_the_summary(tmp_path: Path) -> None:
    """`timescale run` on such a file prints one 'timescale: note:' line naming the joint, the
    summary lists it under velocity_unlimited and the plan is torque-limited (finite)."""
    import contextlib
    import io
    import json

    from timescale.cli import main

    path = tmp_path / "zero_velocity.urdf"
    path.write_text(_text_variant('effort="4" velocity="10"', 'effort="4" velocity="0"'))
    out, err = io.StringIO(), io.StringIO()
    summary = tmp_path / "s.json"
    argv = ["run", str(path), "--goal", "0.5,0.5", "--dt", "2e-4", "--duration", "0.6"]
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main([*argv, "--no-optimum", "--json", str(summary)])
    assert code == 0, err.getvalue()
    notes = [ln for ln in err.getvalue().splitlines() if ln.strip()]
    assert len(notes) == 1 and notes[0].startswith("timescale: note: ") and "joint2" in notes[0]
    assert "no velocity limit on joint2" in out.getvalue()
    s = json.loads(summary.read_text())
    assert s["velocity_unlimited"] == ["joint2"] and s["velocity_max"] == [10.0, None]
    assert 0 < s["plan"]["t_final"] < 1 and s["plan"]["t_coast"] == 0.0


def _mimic_chain(tmp_path: Path, multiplier: float, offset: float) -> Path:
    """The paper's arm with a third, light link whose joint mimics joint 2."""
    link3 = f"""  <link name="link3">
    <inertial><origin xyz="0 0 -0.02"/><mass value="0.1"/>
      <inertia ixx="0.0001" ixy="0" ixz="0" iyy="0.0001" iyz="0" izz="0.0001"/></inertial>
  </link>
  <joint name="joint3" type="revolute">
    <parent link="link2"/><child link="link3"/><origin xyz="0 0 -0.2"/><axis xyz="1 0 0"/>
    <limit lower="-3" upper="3" effort="1" velocity="10"/>
    <mimic joint="joint2" multiplier="{multiplier}" offset="{offset}"/>
  </joint>
</robot>"""
    text = TWO_LINK_URDF.read_text(encoding="utf-8").replace("</robot>", link3)
    path = tmp_path / "mimic.urdf"
    path.write_text(text, encoding="utf-8")
    return path


def test_mimic_joint_is_locked_where_its_leader_is(tmp_path: Path) -> None:
    """A <mimic> joint is never an actuator: with its leader locked at 0.5 rad it is locked at
    multiplier · 0.5 + offset, and joint 1's gravity torque is the full (three-joint) model's
    at that pose (Pinocchio on the same file, mimic ignored)."""
    path = _mimic_chain(tmp_path, multiplier=-2.0, offset=0.1)
    robot = load_robot(path, joints=["joint1"], locked={"joint2": 0.5}, geometry=False)
    assert robot.joint_names == ("joint1",)
    assert robot.locked == {"joint2": 0.5, "joint3": pytest.approx(-0.9)}
    full = pin.buildModelFromUrdf(str(path))
    full.gravity.linear = np.array([0.0, 0.0, -robot.gravity])
    g_full = pin.computeGeneralizedGravity(full, full.createData(), np.array([0.3, 0.5, -0.9]))
    assert robot.gravity_torque(np.array([0.3]))[0] == pytest.approx(g_full[0], rel=1e-12)


@pytest.mark.parametrize(
    ("joints", "locked", "match"),
    [
        (None, None, "'joint3'.*<mimic> of 'joint2'.*'joint2' is controlled"),
        (["joint1", "joint3"], None, "'joint3'.*<mimic> of 'joint2'.*not an independent actuator"),
        (["joint1"], {"joint3": 0.2}, "'joint3'.*lock that joint instead"),
    ],
    ids=["leader_controlled_by_default", "mimic_selected", "mimic_given_a_lock_value"],
)
def test_mimic_joint_is_refused_where_it_would_act_alone(
    tmp_path: Path, joints: list[str] | None, locked: dict[str, float] | None, match: str
) -> None:
    """Driving a mimic joint on its own, or its leader without it, is refused with a
    MimicJointError naming the joint and its leader (coupled joints are not supported)."""
    from timescale.exceptions import MimicJointError

    path = _mimic_chain(tmp_path, multiplier=1.0, offset=0.0)
    with pytest.raises(MimicJointError, match=match) as info:
        load_robot(path, joints=joints, locked=locked, geometry=False)
    assert info.value.joint == "joint3" and info.value.leader == "joint2"
    assert "\n" not in str(info.value)


def test_panda_fingers_are_mimic_joints_locked_together() -> None:
    """panda_finger_joint2 mimics panda_finger_joint1 (example-robot-data's panda.urdf): both
    are locked by default and the second follows a lock value given to the first."""
    panda = load_robot("panda", locked={"panda_finger_joint1": 0.02}, geometry=False)
    assert panda.n == 7
    assert panda.locked == {"panda_finger_joint1": 0.02, "panda_finger_joint2": 0.02}


def test_mimic_of_the_only_controlled_joint_does_not_advise_locking_it(tmp_path: Path) -> None:
    """The paper's arm with joint 2 a <mimic> of joint 1: joint 1 is then the only controlled
    joint, and locking it would leave none, so the message says that instead of advising it."""
    from timescale.exceptions import MimicJointError

    path = tmp_path / "mimic2.urdf"
    limit2 = (
        '<limit lower="-3.141592653589793" upper="3.141592653589793" effort="4" velocity="10"/>'
    )
    path.write_text(_text_variant(limit2, limit2 + '\n    <mimic joint="joint1"/>'))
    with pytest.raises(MimicJointError, match="'joint2'.*<mimic> of 'joint1'") as info:
        load_robot(path, geometry=False)
    msg = str(info.value)
    assert "would leave no joint to control" in msg and "lock 'joint1'" not in msg


# ---- massless links with an inertia -------------------------------------------------------------
INERTIAL = (
    '<inertial><origin xyz="0 0 0.3"/><mass value="{m}"/>'
    '<inertia ixx="{i}" ixy="0" ixz="0" iyy="{i}" iyz="0" izz="{i}"/></inertial>'
)


def _with_inertial(tmp_path: Path, link: str, mass: float, inertia: float) -> Path:
    """The paper's arm with an <inertial> added to ``link`` (base_link, or tool: welded to link2)."""
    old = f'<link name="{link}">'
    path = tmp_path / f"{link}_{mass:g}_{inertia:g}.urdf"
    path.write_text(_text_variant(old, old + INERTIAL.format(m=mass, i=inertia)))
    return path


Q_TEST = [np.array([0.3, 0.7]), np.array([-1.2, 2.0]), np.zeros(2)]


def test_a_massless_base_welded_to_the_world_is_accepted_with_a_note(tmp_path: Path) -> None:
    """A zero-mass base link with an inertia tensor, welded to the world, does not move: the
    arm's M(q) and g(q) are bit-identical to those of the same file with a 0.01 kg base and to
    the file without it; it loads with one LimitWarning naming the link."""
    from timescale.exceptions import LimitWarning

    with pytest.warns(LimitWarning, match=r"link 'base_link'.*welded to the world") as notes:
        massless = load_robot(_with_inertial(tmp_path, "base_link", 0.0, 0.02), geometry=False)
    assert len(notes) == 1
    light = load_robot(_with_inertial(tmp_path, "base_link", 0.01, 0.02), geometry=False)
    plain = load_robot(TWO_LINK, geometry=False)
    for q in Q_TEST:
        for other in (light, plain):
            np.testing.assert_array_equal(massless.mass_matrix(q), other.mass_matrix(q))
            np.testing.assert_array_equal(massless.gravity_torque(q), other.gravity_torque(q))


def test_a_massless_fixed_child_is_merged_into_its_parent_as_pinocchio_does(
    tmp_path: Path,
) -> None:
    """A zero-mass link with an inertia welded to link 2 (the tool frame) is merged into link 2's
    body: a note names both, and the rotational inertia about joint 2's axis adds to the
    Appendix's M(q) (Table 1 closed form, tests/reference_two_link.py): M22 and M12 grow by
    exactly I = 0.02 kg m², M11 by I too, g(q) is unchanged (no mass)."""
    from timescale.exceptions import LimitWarning

    with pytest.warns(LimitWarning, match=r"link 'tool'.*welded to 'link2'.*merged"):
        robot = load_robot(_with_inertial(tmp_path, "tool", 0.0, 0.02), geometry=False)
    plain = load_robot(TWO_LINK, geometry=False)
    for q in Q_TEST:
        added = robot.mass_matrix(q) - ref.mass_matrix(q)
        np.testing.assert_allclose(added, np.full((2, 2), 0.02), rtol=0, atol=1e-9)
        np.testing.assert_allclose(robot.gravity_torque(q), plain.gravity_torque(q), atol=1e-12)


def test_a_moving_body_with_only_a_massless_inertia_is_refused(tmp_path: Path) -> None:
    """link2 of zero mass with its inertia (and nothing with mass welded to it) would be a
    rotating inertia that nothing carries: ModelError naming the link, as a link."""
    path = tmp_path / "link2_massless.urdf"
    path.write_text(_text_variant('<mass value="3.88"/>', '<mass value="0"/>'))
    with pytest.raises(ModelError, match=r"^link 'link2': zero mass with a non-zero rotational"):
        load_robot(path, geometry=False)
