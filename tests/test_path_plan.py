"""Tests of the plans along any path (timescale.plan.optimum.time_optimal_path, the nominal
timescale.plan.line_plan.plan_path, the canonical rows with the curvature term in
timescale.plan.phase_plane): on the line they are the line's planners bit for bit; a straight
blended path (the line by arc length) gives the line's optimum (the optimum does not depend on
the parameterisation); on every path family (line, blend, blend with stops, spline) of three
arms the exact optimum and the nominal plan agree with toppra given the same path object
within 0.5 %; the nominal plan keeps its torque, velocity and acceleration limits along the
path, and comes to rest at the path's rest points; with the URDF's inertial rows (the
defaults along a path) the true arm's inverse dynamics along the plan stays within its torque
limits, where the nominal rows m̂ q′, m̂ q″ leave it 11–54 % of the range beyond."""

from __future__ import annotations

import dataclasses
import importlib.util
from typing import Any

import numpy as np
import pytest

from timescale.exceptions import SettingsError
from timescale.model.catalogue import load_robot
from timescale.model.robot import Robot
from timescale.plan.bang_bang import BangBangPlan, plan_bang_bang
from timescale.plan.limits import Limits
from timescale.plan.line_plan import LinePlan, plan_line, plan_path
from timescale.plan.optimum import inertial_rows, time_optimal_line, time_optimal_path
from timescale.plan.path import BlendedPath, JointPath, LinePath, SplinePath
from timescale.studies.bench.toppra import toppra_path_duration

HAS_TOPPRA = importlib.util.find_spec("toppra") is not None
ARMS = {"ur5": {}, "panda": {}, "two_link_direct_drive": {"gravity": 9.8}}


def _arm(name: str) -> Robot:
    """The arm without viscous friction (toppra cannot model it)."""
    robot = load_robot(name, geometry=False, **ARMS[name])
    return dataclasses.replace(robot, viscous=np.zeros(robot.n), model=robot.model.copy())


def _waypoints(robot: Robot, m: int = 5, seed: int = 0) -> np.ndarray:
    """m waypoints drawn in the middle 40 % of each joint's range (±3 rad where unlimited)."""
    lo = np.where(np.isfinite(robot.q_lower), robot.q_lower, -3.0)
    hi = np.where(np.isfinite(robot.q_upper), robot.q_upper, 3.0)
    return lo + (hi - lo) * (0.3 + 0.4 * np.random.default_rng(seed).random((m, robot.n)))


def _families(robot: Robot) -> dict[str, JointPath]:
    W = _waypoints(robot)
    box = {"lower": robot.q_lower, "upper": robot.q_upper, "joint_names": robot.joint_names}
    return {
        "line": LinePath.between(W[0], W[-1]),
        "blend": BlendedPath.through(W, 0.1, **box),
        "stops": BlendedPath.through(W, 0.0, **box),
        "spline": SplinePath.through(W, **box),
    }


def _gravity(robot: Robot):
    return lambda q: np.array([robot.gravity_torque(x) for x in q])


# ---- the line, bit for bit -----------------------------------------------------------------
def test_line_through_the_path_interface_is_the_line_planners_bit_for_bit() -> None:
    """time_optimal_path on a LinePath is time_optimal_line's profile, and plan_path on it is
    plan_line's (the phase-plane plan under gravity and Coulomb friction, and the closed form
    where the limits are constant), every array equal."""
    robot = load_robot("two_link_direct_drive", gravity=9.8, geometry=False)
    q0, q1 = np.array([0.0, 0.0]), np.array([1.0, -0.5])
    line = LinePath.between(q0, q1)
    a, b = time_optimal_path(robot, line), time_optimal_line(robot, q0, q1)
    assert a.duration == b.duration
    for f in ("t", "s", "sd", "sdd_segment", "mvc", "a", "b"):
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f))
    limits = Limits.from_robot(robot)
    m_hat = np.array([2.0, 0.1])
    fc = robot.coulomb

    def offset(s: np.ndarray) -> np.ndarray:
        return np.array([robot.gravity_torque(x) for x in line(s)]) + fc * np.sign(line.a)

    p = plan_path(line, m_hat, limits, gravity=_gravity(robot), coulomb=fc, viscous=robot.viscous)
    q = plan_line(line, m_hat, limits, torque_offset=offset, viscous=robot.viscous)
    assert isinstance(p, LinePlan) and isinstance(q, LinePlan)
    for f in ("t", "s", "sd", "sdd_segment", "torque_offset"):
        np.testing.assert_array_equal(getattr(p, f), getattr(q, f))
    closed = plan_path(line, m_hat, limits)
    assert isinstance(closed, BangBangPlan)
    assert closed.t_final == plan_bang_bang(line, m_hat, limits).t_final


def test_the_optimum_does_not_depend_on_the_parameterisation() -> None:
    """The straight blended path (two waypoints, s the Euclidean arc length) and the LinePath
    (s the largest joint's travel) are the same curve: the exact optimum along them takes the
    same time (to 1e-9: the graded grids map onto each other), though s differs."""
    robot = load_robot("ur5", geometry=False)
    q0 = np.array([0.0, -1.57, 1.57, 0.0, 0.0, 0.0])
    q1 = np.array([1.0, -0.5, 0.5, 1.0, -1.0, 2.0])
    blend = BlendedPath.through([q0, q1], 0.1)
    line = time_optimal_line(robot, q0, q1)
    along = time_optimal_path(robot, blend)
    assert blend.length != pytest.approx(line.sf - line.s0)
    assert along.duration == pytest.approx(line.duration, rel=1e-9)


# ---- against toppra, on the same path object -----------------------------------------------
@pytest.mark.skipif(not HAS_TOPPRA, reason="toppra not installed (pip install timescale[bench])")
@pytest.mark.parametrize("name", list(ARMS))
def test_exact_optimum_agrees_with_toppra_on_every_path_family(name: str) -> None:
    """On each arm, along a line, a blended polyline (δ = 0.1 rad), the same polyline with a stop
    at every waypoint and a cubic spline through 5 waypoints, under the torque and URDF
    velocity limits (and, on the blend, a joint acceleration limit of 3 rad/s²): the
    phase-plane optimum of the true arm is within 0.5 % of toppra's duration on the same path
    object."""
    robot = _arm(name)
    limits = Limits.from_robot(robot)
    for kind, path in _families(robot).items():
        ours = time_optimal_path(robot, path, limits=limits).duration
        theirs = toppra_path_duration(robot, path, limits=limits)
        print(f"{name} {kind}: ours {ours:.6f} s, toppra {theirs:.6f} s")
        assert ours == pytest.approx(theirs, rel=5e-3), (name, kind)
    accel = Limits.from_robot(robot, accel_max=3.0)
    blend = _families(robot)["blend"]
    ours = time_optimal_path(robot, blend, limits=accel).duration
    # toppra's uniform grid converges slower at the acceleration rows' singular points (a
    # joint's q′ = 0 on an arc; on UR5 ours 9.0300, 9.0295 s at N = 1e3, 2e3, toppra 9.0611,
    # 9.0487 s at 1e3, 2e3 points): it gets 4001 points here
    theirs = toppra_path_duration(robot, blend, limits=accel, gridpoints=4001)
    assert ours > time_optimal_path(robot, blend, limits=limits).duration  # the limit binds
    assert ours == pytest.approx(theirs, rel=5e-3)


@pytest.mark.skipif(not HAS_TOPPRA, reason="toppra not installed (pip install timescale[bench])")
@pytest.mark.parametrize("name", ["ur5", "two_link_direct_drive"])
def test_nominal_plan_along_a_path_agrees_with_toppra_on_the_nominal_model(name: str) -> None:
    """The nominal plan m̂ q̈ + ĝ(q) + f_C sgn(q̇) = τ along the blended and the spline path,
    under the torque, velocity and acceleration limits (2 rad/s²), against toppra with the
    same model as its inverse dynamics on the same path object: within 0.5 %."""
    import toppra
    import toppra.algorithm
    import toppra.constraint
    import toppra.interpolator

    robot = _arm(name)
    m_hat = np.diag(robot.mass_matrix(robot.neutral()))
    limits = Limits.from_robot(robot, accel_max=2.0)
    fams = _families(robot)

    def inv_dyn(q: np.ndarray, v: np.ndarray, acc: np.ndarray) -> np.ndarray:
        return m_hat * acc + robot.gravity_torque(q)

    big = 1e9
    cons = [
        toppra.constraint.JointTorqueConstraint(
            inv_dyn, np.column_stack([limits.torque_min, limits.torque_max]), robot.coulomb
        ),
        toppra.constraint.JointVelocityConstraint(
            np.column_stack([-limits.velocity_max, limits.velocity_max])
        ),
        toppra.constraint.JointAccelerationConstraint(
            np.column_stack([-limits.accel_max, limits.accel_max])
        ),
    ]
    assert np.all(limits.velocity_max < big)

    class Same(toppra.interpolator.AbstractGeometricPath):  # type: ignore[misc]
        def __init__(self, p: JointPath) -> None:
            self.p = p

        def __call__(self, s, order=0):
            return self.p(s, order)

        @property
        def dof(self) -> int:
            return self.p.n

        @property
        def path_interval(self) -> np.ndarray:
            return self.p.path_interval

    for kind in ("blend", "spline"):
        path = fams[kind]
        plan = plan_path(path, m_hat, limits, gravity=_gravity(robot), coulomb=robot.coulomb)
        grid = np.linspace(path.s0, path.sf, 1001)
        if path.breaks.size:
            ends = np.concatenate([[path.s0], path.breaks, [path.sf]])
            fill = [np.linspace(a, b, 17) for a, b in zip(ends[:-1], ends[1:], strict=True)]
            grid = np.unique(np.concatenate([grid, *fill]))
        traj = toppra.algorithm.TOPPRA(cons, Same(path), gridpoints=grid).compute_trajectory(0, 0)
        print(f"{name} {kind}: nominal plan {plan.duration:.6f} s, toppra {traj.duration:.6f} s")
        assert plan.duration == pytest.approx(traj.duration, rel=5e-3), (name, kind)


# ---- what the plan along a path keeps --------------------------------------------------------
def test_nominal_plan_keeps_its_limits_along_the_path_and_stops_at_rest_points() -> None:
    """Along the UR5's blended path with a stop at waypoint 3: the nominal torque
    m̂ (q′ s̈ + q″ ṡ²) + ĝ + f_C sgn(q′) stays within the torque limits at the nodes (to 1 % of
    the range), the joint speeds |q′ ṡ| within the velocity limits (1 + 1e-9), the
    accelerations |q′ s̈ + q″ ṡ²| within α to the chord error of a segment, O(1/N): 3 % at
    N = 1000 (next to a joint's q′ = 0 on an arc, where the plan rides the MVC), less than
    0.6 × that at N = 2000; ṡ = 0 at the rest point, which is a node of the plan, and the
    reference's q̇ is the time derivative of its q."""
    robot = _arm("ur5")
    W = _waypoints(robot)
    path = BlendedPath.through(W, [0.1, 0.0, 0.1])
    m_hat = np.diag(robot.mass_matrix(robot.neutral()))
    limits = Limits.from_robot(robot, accel_max=2.0)
    plan = plan_path(path, m_hat, limits, gravity=_gravity(robot), coulomb=robot.coulomb)
    assert isinstance(plan, LinePlan) and plan.along is path
    tau = plan.nominal_torque()[1:-1]
    span = limits.torque_max - limits.torque_min
    assert np.all(tau <= limits.torque_max + 0.01 * span)
    assert np.all(tau >= limits.torque_min - 0.01 * span)
    qd = path(plan.s, 1) * plan.sd[:, None]
    assert np.all(np.abs(qd) <= limits.velocity_max * (1 + 1e-9))

    def excess(p: LinePlan) -> float:
        u = np.append(p.sdd_segment, 0.0)
        acc = path(p.s, 1) * u[:, None] + path(p.s, 2) * (p.sd**2)[:, None]
        return float(np.max(np.abs(acc[:-1]))) / 2.0 - 1.0

    fine = plan_path(path, m_hat, limits, gravity=_gravity(robot), coulomb=robot.coulomb, grid=2000)
    assert excess(plan) <= 0.03
    assert excess(fine) <= 0.6 * max(excess(plan), 1e-9)
    (rest,) = path.rests
    k = int(np.flatnonzero(plan.s == rest)[0])
    assert plan.sd[k] == 0.0 and 0 < k < plan.s.size - 1
    t = np.linspace(0.01, plan.duration - 0.01, 400)
    h = 1e-6
    q_p, _, _ = plan.joints_at_time(t + h)
    q_m, _, _ = plan.joints_at_time(t - h)
    _, v, _ = plan.joints_at_time(t)
    np.testing.assert_allclose((q_p - q_m) / (2 * h), v, atol=1e-5)
    assert plan.summary()["path"]["corners"][1]["stop"] is True


def test_inertial_rows_are_the_mass_matrix_and_coriolis_terms() -> None:
    """inertial_rows (two RNEAs per point) against CRBA's M(q) and the Christoffel C(q, q′):
    A = M(q) q′, B = M(q) q″ + C(q, q′) q′ on the UR5 and the Panda at random q, q′, q″."""
    rng = np.random.default_rng(0)
    for name in ("ur5", "panda"):
        robot = _arm(name)
        q, d1, d2 = (_waypoints(robot, 4, seed) for seed in (1, 2, 3))
        d1, d2 = d1 - d1.mean(axis=0), rng.normal(size=q.shape)
        G = np.array([robot.gravity_torque(x) for x in q])
        A, B = inertial_rows(robot, q, d1, d2, G)
        for j in range(q.shape[0]):
            M = robot.mass_matrix(q[j])
            C = robot.coriolis_matrix(q[j], d1[j])
            np.testing.assert_allclose(A[j], M @ d1[j], rtol=1e-10, atol=1e-10)
            np.testing.assert_allclose(B[j], M @ d2[j] + C @ d1[j], rtol=1e-10, atol=1e-10)


def _true_torque(robot: Robot, plan: LinePlan) -> np.ndarray:
    """The true arm's torque M q̈ + C q̇ + g + friction (robot.inverse_dynamics) at the plan's
    nodes, q̇ = q′ ṡ, q̈ = q′ s̈ + q″ ṡ² with s̈ of the segment that starts at each node."""
    path = plan.path
    u = np.append(plan.sdd_segment, plan.sdd_segment[-1:])
    d1, d2 = path(plan.s, 1), path(plan.s, 2)
    q, qd = path(plan.s), d1 * plan.sd[:, None]
    qdd = d1 * u[:, None] + d2 * (plan.sd**2)[:, None]
    return np.array([robot.inverse_dynamics(q[k], qd[k], qdd[k]) for k in range(q.shape[0])])


@pytest.mark.parametrize("name", list(ARMS))
def test_with_the_urdfs_rows_the_true_arm_keeps_its_torque_limits_along_the_plan(name: str) -> None:
    """Along a blended path (δ = 0.1 rad) through 5 waypoints, the plan with the URDF's
    inertial rows (A = M q′, B = M q″ + C(q, q′) q′, ĝ, f_C) keeps the true arm's torque, by
    its inverse dynamics on (q_d, q̇_d, q̈_d) of the plan at the nodes, within the limits to
    the chord error of a segment (3 % of the range at N = 1000; the nodes where B jumps at an
    arc's ends take the next segment's s̈); its own :meth:`LinePlan.nominal_torque` is that
    torque (1e-9 of the range), and its duration is the exact optimum's (the same rows). The
    nominal rows m̂ q′, m̂ q″ (m̂ = max M_ii along the path) leave the true torque more than
    10 % of the range beyond a limit on each arm (the case the rows fix). The summary says
    which rows ("rows": "urdf" or "nominal")."""
    robot = _arm(name)
    path = BlendedPath.through(_waypoints(robot), 0.1)
    Q = path(np.linspace(path.s0, path.sf, 50))
    m_hat = np.max([np.diag(robot.mass_matrix(x)) for x in Q], axis=0)
    limits = Limits.from_robot(robot)
    gravity = _gravity(robot)
    span = limits.torque_max - limits.torque_min

    def rows(q: np.ndarray, d1: np.ndarray, d2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return inertial_rows(robot, q, d1, d2, gravity(q))

    def excess(plan: LinePlan) -> tuple[float, np.ndarray]:
        tau = _true_torque(robot, plan)[1:-1]  # the ends at rest: sgn(q̇) = 0 there, not sgn(q′)
        over = np.maximum(tau - limits.torque_max, limits.torque_min - tau) / span
        return float(np.max(over)), tau

    kw: dict[str, Any] = {"gravity": gravity, "coulomb": robot.coulomb}
    plan = plan_path(path, m_hat, limits, inertia=rows, **kw)
    assert isinstance(plan, LinePlan) and plan.inertial is not None
    over, tau = excess(plan)
    assert over <= 0.03, over
    assert np.max(np.abs(plan.nominal_torque()[1:-1] - tau) / span) <= 1e-9
    opt = time_optimal_path(robot, path, limits=limits)
    assert plan.duration == pytest.approx(opt.duration, rel=1e-9)
    nominal_rows = plan_path(path, m_hat, limits, **kw)
    nominal, _ = excess(nominal_rows)
    assert nominal > 0.1, nominal
    assert plan.summary()["rows"] == "urdf" and nominal_rows.summary()["rows"] == "nominal"


@pytest.mark.parametrize("name", list(ARMS))
def test_with_the_urdfs_rows_a_line_from_rest_is_the_exact_optimum_of_the_line(name: str) -> None:
    """On a LinePath from rest the URDF's rows (A = M a, B = C(q, a) a) give a
    :class:`LinePlan` of the line itself (a and b kept, no ``along``: the line's controllers
    and goal bound apply) whose :meth:`LinePlan.nominal_torque` is the true arm's inverse
    dynamics on the plan at the nodes (1e-8 of the range), and whose duration is
    :func:`time_optimal_line`'s (the same rows), also with a torque margin m, under which the
    true torque stays within G + (1 − m)(τ^lim − G) (to the chord error, 1e-3 of the range)
    and rides it somewhere. Without ``inertia`` the line keeps the nominal rows."""
    robot = _arm(name)
    W = _waypoints(robot)
    line = LinePath.between(W[0], W[-1])
    limits, gravity = Limits.from_robot(robot), _gravity(robot)
    m_hat = np.max([np.diag(robot.mass_matrix(x)) for x in line(np.linspace(1, line.sf, 9))], 0)
    span = limits.torque_max - limits.torque_min

    def rows(q: np.ndarray, d1: np.ndarray, d2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return inertial_rows(robot, q, d1, d2, gravity(q))

    kw: dict[str, Any] = {"gravity": gravity, "coulomb": robot.coulomb, "viscous": robot.viscous}
    for margin in (0.0, 0.05):
        plan = plan_path(line, m_hat, limits, inertia=rows, torque_margin=margin, **kw)
        assert isinstance(plan, LinePlan) and plan.along is None and plan.inertial is not None
        np.testing.assert_array_equal(plan.a, line.a)
        tau = _true_torque(robot, plan)[1:-1]  # the ends at rest: sgn(q̇) = 0 there
        # 1e-8: G is interpolated at the switch nodes the passes insert (≤ 3e-9 here)
        assert np.max(np.abs(plan.nominal_torque()[1:-1] - tau) / span) <= 1e-8
        opt = time_optimal_line(robot, W[0], W[-1], limits=limits, torque_margin=margin)
        assert plan.duration == pytest.approx(opt.duration, rel=1e-9)
        G = plan.torque_offset[1:-1]
        lo, hi = (
            G + (1 - margin) * (limits.torque_min - G),
            G + (1 - margin) * (limits.torque_max - G),
        )
        assert np.all(tau <= hi + 1e-3 * span) and np.all(tau >= lo - 1e-3 * span)
        assert np.any((tau >= hi - 1e-3 * span) | (tau <= lo + 1e-3 * span))
    nominal = plan_path(line, m_hat, limits, **kw)
    assert nominal.inertial is None and nominal.duration != plan.duration


@pytest.mark.parametrize("kind", ["blend", "spline"])
def test_plans_keep_the_velocity_limits_between_their_nodes(kind: str, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    """Along the UR5's blend and the Panda's spline at a lowered velocity scale (0.3, so the
    plans ride the limits on the curved stretches), the nominal plan and the exact optimum keep
    |q_i′(s(t)) ṡ(t)| ≤ (1 + 1e-9) v_i at 20001 times, between the grid nodes too: the cap of
    :func:`optimum.velocity_cap` bounds |q′| over each segment. The pointwise cap at the nodes
    alone lets the same plans exceed the limit between nodes by more than 1e-6 (checked here
    too, so the test can tell). The cap costs O(1/N²) in time, like the passes' own error:
    0.0002 % on this blend and 0.003 % on this spline at N = 1000; the bound here is 0.05 %."""
    from timescale.plan import optimum

    name = "ur5" if kind == "blend" else "panda"
    robot = _arm(name)
    path = _families(robot)[kind]
    limits = Limits.from_robot(robot, velocity_scale=0.3)
    m_hat = np.diag(robot.mass_matrix(robot.neutral()))

    def worst(plan: Any) -> float:
        _, v, _ = plan.joint_trajectory(np.linspace(0.0, plan.duration, 20001))
        return float(np.max(np.abs(v) / limits.velocity_max)) - 1.0

    plans = {
        "nominal": lambda: plan_path(path, m_hat, limits, gravity=_gravity(robot)),
        "optimum": lambda: time_optimal_path(robot, path, limits=limits),
    }
    segment_cap = {what: make() for what, make in plans.items()}
    monkeypatch.setattr(  # the cap at the nodes only, as before: the pointwise one
        optimum, "_node_caps", lambda start, stop, pointwise: pointwise
    )
    for what, make in plans.items():
        plan, at_nodes = segment_cap[what], make()
        assert worst(plan) <= 1e-9, (what, worst(plan))
        assert worst(at_nodes) > 1e-6, (what, worst(at_nodes))
        assert at_nodes.duration < plan.duration <= 1.0005 * at_nodes.duration


def test_the_velocity_cap_is_the_pointwise_one_where_q_prime_is_constant() -> None:
    """``optimum.velocity_cap`` on the line, and on a blend's straight stretches (nodes and
    midpoints), is min_i v_i/|q_i′| of ``Limits.path_velocity_max_along`` bit for bit (q′ is
    constant there: no margin is needed); on the arc it is lower, by less than 1e-3 at the
    grid's nodes (a second-order margin)."""
    from timescale.plan import phase_plane
    from timescale.plan.optimum import velocity_cap

    robot = _arm("ur5")
    lim = Limits.from_robot(robot, velocity_scale=0.3)
    line = LinePath.between(np.zeros(6), np.array([0.5, -0.4, 0.3, 0.2, 0.1, 0.0]))
    nodes, _ = phase_plane.grid(line.s0, line.sf, 1000)
    assert np.array_equal(
        velocity_cap(lim, line, nodes), lim.path_velocity_max_along(line(nodes, 1))
    )
    W = np.array([np.zeros(6), [0.5, -0.4, 0.3, 0.2, 0.1, 0.0], [0.9, 0.1, 0.3, -0.2, 0.1, 0.3]])
    blend = BlendedPath.through(W, 0.1)
    nodes, _ = phase_plane.grid(blend.s0, blend.sf, 1000, blend.breaks)
    cap = velocity_cap(lim, blend, nodes)
    pointwise = lim.path_velocity_max_along(blend(nodes, 1))
    straight = (nodes < blend.bounds[1]) | (nodes > blend.bounds[2])
    assert np.array_equal(cap[straight], pointwise[straight])
    arc = ~straight
    arc[1::2] = False  # the grid's nodes (a midpoint takes its segment's ends' values)
    assert np.all(cap[arc] <= pointwise[arc]) and np.all(cap[arc] > (1 - 1e-3) * pointwise[arc])
    assert np.any(cap[arc] < pointwise[arc])


@pytest.mark.parametrize("kind", ["blend", "spline"])
def test_the_velocity_cap_below_the_breaks_is_the_cap_of_that_grid(kind: str) -> None:
    """``VelocityCaps.below`` (the cap of the rows an ulp below a path's breaks, which
    recomputes only the segments a moved node ends) is ``velocity_cap`` of the grid with those
    nodes moved, bit for bit, on the UR5's blend and the Panda's spline with a node moved at
    every break and at some midpoints, under a lowered velocity scale and without velocity
    limits; and it differs from the grid's own cap somewhere (the test can tell)."""
    from timescale.plan import phase_plane
    from timescale.plan.optimum import VelocityCaps, velocity_cap

    robot = _arm("ur5" if kind == "blend" else "panda")
    path = _families(robot)[kind]
    nodes, _ = phase_plane.grid(path.s0, path.sf, 64, path.breaks)
    moved = np.isin(nodes, path.breaks)
    moved[1::14] = True  # some midpoints too
    assert moved[::2].sum() >= 3
    left = np.where(moved, np.nextafter(nodes, -np.inf), nodes)
    scaled = Limits.from_robot(robot, velocity_scale=0.3)
    unlimited = dataclasses.replace(scaled, velocity_max=np.full(robot.n, np.inf))
    for lim in (scaled, unlimited):
        caps = VelocityCaps.along(lim, path, nodes)
        assert caps.cap.tobytes() == velocity_cap(lim, path, nodes).tobytes()
        assert caps.below(moved).tobytes() == velocity_cap(lim, path, left).tobytes()
    caps = VelocityCaps.along(scaled, path, nodes)
    assert not np.array_equal(caps.below(moved), caps.cap)


def test_a_plan_along_a_path_gives_that_path() -> None:
    """A plan along another path hands out that path (``.path``, the Plan protocol's, which
    the controllers follow; ``.geometry`` the same), not a line's a, b."""
    robot = _arm("two_link_direct_drive")
    path = BlendedPath.through([[0.0, 0.0], [0.5, 0.2], [0.8, 0.8]], 0.05)
    opt = time_optimal_path(robot, path)
    assert opt.geometry is path
    assert opt.path is path
    q, v, _ = opt.joint_trajectory(np.array([0.0, opt.duration]))
    np.testing.assert_allclose(q, [[0.0, 0.0], [0.8, 0.8]], atol=1e-12)
    np.testing.assert_allclose(v, 0.0, atol=1e-12)


@pytest.mark.skipif(not HAS_TOPPRA, reason="toppra not installed (pip install timescale[bench])")
def test_the_path_cost_study_prints_each_family_against_toppra(capsys) -> None:  # type: ignore[no-untyped-def]
    """``python -m timescale.studies.bench.path_cost``: on the paper's arm one row per path
    family (line, blend, stops, spline) with the three durations and CPU times, the optimum
    within 0.5 % of toppra on each, and what the blend saves against the stops."""
    from timescale.studies.bench.path_cost import main

    main(["two_link_direct_drive"])
    lines = capsys.readouterr().out.splitlines()
    rows = {
        r.split()[1]: r.split() for r in lines[2:] if r.startswith("two_link") and "saves" not in r
    }
    assert {"line", "blend", "stops", "spline"} <= set(rows)
    for kind in ("line", "blend", "stops", "spline"):
        cells = rows[kind]
        assert all(float(x) > 0 for x in cells[2:9]), cells
        assert abs(float(cells[9])) < 5e-3, cells
    assert any(r.startswith("two_link_direct_drive  blend saves") for r in lines)


def test_bad_input_along_a_path_is_one_line() -> None:
    """A path of the wrong size, a non-positive m̂, Coulomb friction of the wrong shape,
    inertial rows of the wrong shape: a SettingsError naming it; a path on which gravity exceeds a torque limit: InfeasibleError
    naming the joint, for the exact optimum and for the nominal plan alike."""
    from timescale.exceptions import InfeasibleError

    robot = _arm("two_link_direct_drive")
    path = BlendedPath.through([[0.0, 0.0], [1.2, 0.3], [1.5, 1.0]], 0.05)
    limits = Limits.from_robot(robot)
    with pytest.raises(SettingsError, match="path"):
        time_optimal_path(robot, BlendedPath.through([[0.0] * 3, [1.0] * 3], 0.1))
    with pytest.raises(SettingsError, match="nominal_inertia of 'joint2'"):
        plan_path(path, np.array([1.0, 0.0]), limits)
    with pytest.raises(SettingsError, match="coulomb"):
        plan_path(path, np.ones(2), limits, coulomb=np.ones(3))
    with pytest.raises(SettingsError, match=r"inertia \(B\)") as bad:
        plan_path(path, np.ones(2), limits, inertia=lambda q, d1, d2: (d1, d2[:, :1]))
    assert "\n" not in str(bad.value)
    weak = Limits(
        np.array([-45.0, -0.5]),
        np.array([45.0, 0.5]),
        limits.velocity_max,
        limits.accel_max,
        robot.joint_names,
    )
    for call in (
        lambda: time_optimal_path(robot, path, limits=weak),
        lambda: plan_path(path, np.ones(2), weak, gravity=_gravity(robot)),
    ):
        with pytest.raises(InfeasibleError) as info:
            call()
        assert info.value.joint == "joint2" and "\n" not in str(info.value)
