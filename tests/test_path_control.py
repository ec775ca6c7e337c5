"""The three controllers along any path (issue 21, item 4): the laws of
:mod:`timescale.control.kernels` with q_d(σ) of a packed path (``PS[S_PATH]``), against
independent references: the line's own laws where the path is a straight line, the exact
inverse dynamics (zero tracking error with a perfect model: the curvature term K_c σ̇² is
right), the joints' velocity limits on the reference, and the simulator's two loops."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from timescale import jit
from timescale.control import kernels as K
from timescale.control.base import Gains
from timescale.experiment import Task, make_controller, run
from timescale.experiment.preparation import setup
from timescale.model.catalogue import load_robot
from timescale.plan.limits import Limits
from timescale.plan.line_plan import plan_path
from timescale.plan.path import BlendedPath, LinePath
from timescale.sim.simulator import simulate

SCHEMES = ("tracking", "dahl_nielsen", "time_scaling")
START = np.array([0.0, -1.2, 1.0, -1.0, -1.5, 0.0])
VIA = np.array([0.4, -1.0, 0.6, -0.8, -1.2, 0.2])
GOAL = np.array([0.8, -1.7, 1.0, -0.4, -1.1, -0.3])


@pytest.fixture(scope="module")
def ur5():
    return load_robot("ur5")


def _line_and_segment(q0: np.ndarray, q1: np.ndarray) -> tuple[LinePath, BlendedPath]:
    """The same straight line twice: as eq. (5)'s LinePath on the arc length (a = unit
    direction) and as a BlendedPath through its two ends (one straight segment of the packed
    path, evaluated by the path kernel)."""
    seg = BlendedPath.through(np.array([q0, q1]), 0.0)
    d = q1 - q0
    u = d / np.linalg.norm(d)
    line = LinePath(a=u, b=q0 - u * seg.s0, s0=seg.s0, sf=seg.sf)
    return line, seg


@pytest.mark.parametrize("model", ["diagonal", "diagonal+gravity", "full"])
@pytest.mark.parametrize("period", [None, 1e-3])
def test_a_straight_path_gives_the_lines_laws(ur5, model: str, period: float | None) -> None:
    """Along a straight segment of a packed path every scheme's torque, ż and interval equal
    those of the line's laws (the a σ + b arithmetic of eq. (5)) to rounding, with velocity and
    acceleration limits active, continuous and sampled: the path-mode kernels (K = M̂ q_d′,
    the joints' own velocity and acceleration rows) reduce to the line's (time scaling without
    its profile bound, which the line does not take: test below)."""
    line, seg = _line_and_segment(START, GOAL)
    m_hat = np.array([3.0, 3.0, 1.0, 0.2, 0.2, 0.1])
    limits = Limits.from_robot(ur5, accel_max=8.0, velocity_scale=0.5)
    plan_seg = plan_path(seg, m_hat, limits)  # the same profile on the line itself
    plan = dataclasses.replace(plan_seg, along=None, a=line.a, b=line.b)
    gains = Gains.from_bandwidth(m_hat, omega=30.0)
    rng = np.random.default_rng(4)
    for scheme in SCHEMES:
        a = make_controller(scheme, plan, gains, m_hat, ur5, model, limits=limits)
        b = make_controller(scheme, plan_seg, gains, m_hat, ur5, model, limits=limits)
        a.period = b.period = period
        if scheme == "time_scaling":  # the line has no profile bound: compare without it
            b._kernel.PS[K.S_NPROF] = 0.0
        for _ in range(20):
            t = float(rng.uniform(0.0, plan.duration))
            s = plan.sample(t)[0]
            q = line(s) + rng.normal(0.0, 0.02, 6)
            v = rng.normal(0.0, 0.5, 6)
            if scheme == "time_scaling":  # ahead of the plan: the line's relaxation is off
                z = np.array([rng.uniform(1.0, 1.1), rng.uniform(0.0, 0.5)])
            elif scheme == "dahl_nielsen":
                z = np.array([min(s, line.sf - 1e-3), rng.uniform(0.0, 1.5)])
            else:
                z = np.zeros(0)
            ta, za = a.law(t, q, v, z)
            tb, zb = b.law(t, q, v, z)
            scale = 1.0 + np.max(np.abs(ta))
            assert np.max(np.abs(ta - tb)) <= 1e-9 * scale, (scheme, t)
            assert np.allclose(za, zb, rtol=1e-9, atol=1e-9), (scheme, t)


def test_a_perfect_model_tracks_a_curved_path_exactly(ur5) -> None:
    """With the full model of the very arm (UR5: no friction) and no arm bound, τ = M̂ q̈_d +
    Ĉ q̇ + ĝ + feedback makes the error dynamics ë + K_v ė + K_p e = 0 from e(0) = 0: every
    scheme's peak error along a blended path stays at the integrator's error (first order in
    dt across the plan's s̈ jumps and the arcs' q_d″ jumps: 1.1e-5 rad at the default 1e-4 s,
    2.5e-6 rad at 2e-5 s), a hundred times below the ~1e-2 rad that leaving out the curvature
    term M̂ q_d″ σ̇² costs here (M̂ q_d″ σ̇² / k_p with σ̇ ≈ 3 rad/s on arcs of ~0.5 rad)."""
    task = Task(ur5, START, GOAL, via=[VIA], model="full", schemes=SCHEMES, arm_bound=False)
    rep = run(task)
    assert rep.plan.path.kind == "blend"
    for name, res in rep.results.items():
        err = np.max(np.abs(res.q - res.q_ref))
        assert err < 1e-4, (name, err)
        assert res.arrived(task.goal_tol), name


@pytest.mark.parametrize("rate", [None, 500.0])
def test_references_along_a_path_stay_within_the_joint_velocity_limits(ur5, rate) -> None:
    """At a lowered velocity scale the references of Dahl–Nielsen and time scaling along a
    blended path, and tracking's (the plan's own s(t)), keep |q̇_d,i| ≤ (1 + 1e-9) v_i on every
    joint, as on the line (the per-joint viability rows of kernels.path_bounds; sampled:
    σ̇_max at the path point a period on), and time scaling arrives. The plan's velocity cap
    holds between its grid nodes (optimum.velocity_cap): with the cap taken at the nodes only
    the plan ran at 1 + 4.3e-5 between two nodes of the arc here, and tracking's reference
    with it. Sampled at 500 Hz, the next-sample bound takes σ̇_max at the path point the held
    c̈ itself puts the next sample at (kernels.path_next_sample_interval): taken at the point
    c̈ = 0 would give, 1.8e-6 short of it where the cap falls at 4.5 /s, time scaling's
    reference reached 1 + 3.7e-6 at σ = 1.81, 0.018 before the arc's end."""
    task = Task(
        ur5,
        START,
        GOAL,
        via=[VIA],
        schemes=SCHEMES,
        velocity_scale=0.4,
        rate=rate,
    )
    rep = run(task)
    vmax = 0.4 * ur5.velocity_max
    for name, res in rep.results.items():
        ratio = float(np.max(np.abs(res.v_ref) / vmax))
        assert ratio <= 1.0 + 1e-9, (name, ratio)
    assert rep.results["time_scaling"].arrived(task.goal_tol)


def test_the_compiled_loop_and_the_numpy_loop_agree_along_a_path(ur5) -> None:
    """The simulator's compiled stages and its NumPy loop around the same kernels give the
    same run along a blended path (time scaling, the defaults' arm bound with M̂(q) itself)."""
    task = Task(ur5, START, GOAL, via=[VIA], schemes=("time_scaling",), duration=0.6)
    fast = run(task).results["time_scaling"]
    with jit.disabled():
        slow = run(task).results["time_scaling"]
    assert fast.q.shape == slow.q.shape
    assert np.max(np.abs(fast.q - slow.q)) <= 1e-9
    assert np.max(np.abs(fast.tau - slow.tau)) <= 1e-6 * (1 + np.max(np.abs(slow.tau)))


def test_a_stop_at_a_waypoint_passes_it_at_rest(ur5) -> None:
    """max_deviation = 0 stops the path at the waypoint (a rest point between two lines): the
    time-scaling reference passes through the waypoint itself, at rest there."""
    task = Task(ur5, START, GOAL, via=[VIA], max_deviation=0.0, schemes=("time_scaling",))
    rep = run(task)
    res = rep.results["time_scaling"]
    d = np.linalg.norm(res.q_ref - VIA, axis=1)
    k = int(np.argmin(d))
    assert d[k] < 1e-3
    assert float(np.max(np.abs(res.v_ref[k]))) < 0.05 * float(np.max(np.abs(res.v_ref)))
    assert res.arrived(task.goal_tol)
    assert math.isfinite(rep.plan.duration)


def test_time_scaling_along_a_path_keeps_the_plans_speed_where_it_is(ur5) -> None:
    """Ahead of the plan (c > 1, ċ > 0) on a blended path, time scaling's c̈ never exceeds the
    profile bound σ̈ ≤ λ (v(σ) − σ̇) + s̈_p(σ) min(σ̇/v, 1) (kernels.profile_bound), v(σ) the
    plan's own speed at the reference's path point, computed here from the plan's nodes."""
    task = Task(ur5, START, GOAL, via=[VIA], schemes=("time_scaling",))
    ctrl = task.controller("time_scaling")
    plan = ctrl.plan
    rate = ctrl.velocity_rate
    rng = np.random.default_rng(7)
    bound_hit = 0
    for _ in range(40):
        t = float(rng.uniform(0.05, 0.9 * plan.duration))
        s, sd, sdd = plan.sample(t)
        c, cd = float(rng.uniform(1.0, 1.05)), float(rng.uniform(0.0, 1.0))
        sigma, sigma_d = c * s, cd * s + c * sd
        q = ctrl.path(sigma)
        v = ctrl.path(sigma, 1) * sigma_d
        _, zd = ctrl.law(t, q, v, np.array([c, cd]))
        k = int(np.searchsorted(plan.s, sigma, side="right")) - 1
        k = min(max(k, 0), plan.s.size - 2)
        u = plan.sdd_segment[k]
        vp = math.sqrt(max(plan.sd[k] ** 2 + 2.0 * u * (sigma - plan.s[k]), 0.0))
        term = u * min(sigma_d / vp, 1.0) if vp > 0 else u
        hi = (rate * (vp - sigma_d) + term - (2.0 * cd * sd + c * sdd)) / s
        assert zd[1] <= hi + 1e-9 * (1.0 + abs(hi))
        bound_hit += abs(zd[1] - hi) <= 1e-9 * (1.0 + abs(hi))
    assert bound_hit > 10  # the bound acts ahead of the plan


def test_the_sampled_bound_meets_the_cap_at_the_next_samples_own_path_point(ur5) -> None:
    """kernels.path_next_sample_interval: with c̈ held at its upper end over one period, the
    next sample's σ and σ̇ (the zero-order hold's closed form c + ċ T + c̈ T²/2, ċ + c̈ T)
    put the fastest joint's reference velocity |q_d,i′(σ(t+T))| σ̇(t+T) at its limit v_i to
    1e-12, the path evaluated by BlendedPath itself; at the lower end at −v_i. Where the cap
    falls along the arc, the bound taken at the C = 0 point (the old one) misses by over 1e-7."""
    path = BlendedPath.through(np.array([START, VIA, GOAL]), 0.1)
    P = path.packed()
    n = 6
    vlim = 0.4 * ur5.velocity_max
    arc = int(np.flatnonzero(np.isfinite(path.radius))[0])
    grid = np.linspace(path.bounds[arc], path.bounds[arc + 1], 401)

    def cap(s: np.ndarray) -> np.ndarray:
        return np.min(vlim / np.abs(np.atleast_2d(path(s, 1))), axis=1)

    slope = np.gradient(cap(grid), grid)
    k = int(np.argmin(slope))
    assert slope[k] < -1.0  # the cap falls along the arc
    PJ = np.zeros((K.J_ROWS + 2 * n, n))
    PJ[K.J_VLIM] = vlim
    PS = np.zeros(K.S_SIZE + P.size)
    PS[K.S_POFF] = K.S_SIZE
    PS[K.S_SIZE :] = P
    T, c, cd = 2e-3, 0.999, 0.01
    s1 = float(grid[k]) / (c + cd * T)
    for sd1 in (0.9 * float(cap(grid[k])[0]), 0.95 * float(cap(grid[k])[0])):
        lo, hi = K.path_next_sample_interval(PJ, PS, c, cd, s1, sd1, T, math.inf)
        for C, sign in ((hi, 1.0), (lo, -1.0)):
            sig1 = (c + cd * T + 0.5 * C * T * T) * s1
            sigd1 = (cd + C * T) * s1 + (c + cd * T + 0.5 * C * T * T) * sd1
            w = np.abs(path(sig1, 1)) * abs(sigd1) / vlim
            assert math.copysign(1.0, sigd1) == sign
            assert abs(float(np.max(w)) - 1.0) <= 1e-12, (sd1, sign, float(np.max(w)) - 1.0)
        # the bound with the cap where C = 0 would put the sample (the sampled bound before):
        # C > 0 carries the sample further, where the cap is lower
        p = cd * s1 + (c + cd * T) * sd1
        q = T * s1 + 0.5 * T * T * sd1
        old = (float(cap((c + cd * T) * s1)[0]) - p) / q
        sig1 = (c + cd * T + 0.5 * old * T * T) * s1
        sigd1 = p + old * q
        assert float(np.max(np.abs(path(sig1, 1)) * sigd1 / vlim)) - 1.0 > 1e-7


def _profile_outside_interval(controller, points: int = 200) -> int:
    """How many of ``points`` path points σ the profile's v_2(σ) of eq. (42) lies outside the
    σ̈ interval (40) of ``controller`` (Dahl–Nielsen) at the reference itself: q = q_d(σ),
    q̇ = q_d′(σ) v_1(σ) on the path, σ̇ = v_1(σ) (the torque rows of its nominal model)."""
    path = controller.plan.path
    out = 0
    for s in np.linspace(path.s0, path.sf, points)[1:-1]:
        v1_sq, v2 = controller.profile(s)
        sd = math.sqrt(v1_sq)
        lo, hi = controller.sdd_interval(0.0, path(s), path(s, 1) * sd, np.array([s, sd]))
        out += not (lo - 1e-9 <= v2 <= hi + 1e-9)
    return out


def test_dahl_nielsen_under_plan_optimum_follows_a_profile_its_model_can_brake_along() -> None:
    """With ``--model full --plan optimum`` (the best options) Dahl–Nielsen's velocity profile
    (42) is the followed exact-model optimum's, and along the whole path the profile's own
    path acceleration v_2 lies inside the full model's σ̈ interval (40) at the reference on the
    path: the torque rows of the controller's URDF model, an independent reference for what
    the profile asks. A plan on the diagonal rows m̂ q′, m̂ q″ (the defaults' plan along a
    path before it took the URDF's rows) fails that on this talos via pair (seed 0
    of the via matrix) at a quarter of the points: it brakes harder into a turn of joint 0
    than that joint's torque allows, so σ̇ ran to 2.4 × v_1, the σ̈ interval emptied where
    q_d,0′ → 0 (its curvature torque K_c,0 σ̇² past τ^max, which σ̈ cannot change there) and
    the arm left the path by 0.091 rad (now 2.4e-5 rad: README)."""
    robot = load_robot("talos_left_arm")
    start = np.array([1.1967, -1.0888, -1.7711, 0.1545, -0.4094, -0.3207])
    via = np.array(
        [
            [1.8690, 0.1821, -1.8154, 0.8086, 0.5365, 0.3350],
            [2.2132, 1.0842, -1.6014, 0.4789, -0.1837, 0.0250],
            [0.9891, -1.0204, -0.9609, 0.0123, 0.3400, -0.2035],
        ]
    )
    goal = np.array([1.8365, -2.1745, -2.2946, -0.9700, -1.0298, -0.6309])
    task = Task(
        robot, start, goal, via=via, schemes=("dahl_nielsen",), model="full", plan="optimum"
    )
    prepared = setup(task)
    dn = prepared.controllers["dahl_nielsen"]
    assert dn.plan is prepared.followed
    assert _profile_outside_interval(dn) == 0
    diagonal = plan_path(
        dn.plan.path, prepared.m_hat, prepared.plan.limits,
        gravity=lambda Q: np.array([robot.gravity_torque(x) for x in Q]),
        coulomb=robot.coulomb, viscous=robot.viscous,
    )  # fmt: skip
    nominal = make_controller(
        "dahl_nielsen", diagonal, prepared.gains, prepared.m_hat, robot, "full",
        arrival=task.arrival, limits=prepared.plan.limits, arm=dn.arm_bound,
    )  # fmt: skip
    assert _profile_outside_interval(nominal) > 20


def test_dahl_nielsen_keeps_the_arm_bounds_command_along_the_path(ur5) -> None:
    """With the coupled arm bound (``--model full``: M̂(q) by CRBA) Dahl–Nielsen's command is
    a path acceleration: τ_cmd − B ∥ K with B = M q_d″ σ̇² + h(q, q̇) + k_p e + k_v ė and
    K = M q_d′ from the URDF's own dynamics (Pinocchio, an independent reference), at states on
    the path with the joint that sets σ̇_max at its velocity limit or 0.2 % over it. The bound
    then slows the reference along the path (its σ̈ interval within the acceleration box,
    kernels.arm_path_interval) instead of the projection moving the command joint by joint in
    the kinetic-energy metric, which on these states left up to 0.50 of |τ| off that direction
    (29 of 108) and took xarm7's via pair 0.028 rad off the path."""
    task = Task(
        ur5, START, GOAL, via=np.array([VIA]), schemes=("dahl_nielsen",), model="full",
        plan="optimum", arrival=None,
    )  # fmt: skip
    dn = setup(task).controllers["dahl_nielsen"]
    path = dn.plan.path
    vmax = dn.limits.velocity_max
    for s in np.linspace(path.s0, path.sf, 60)[3:-3]:
        d1, d2 = path(s, 1), path(s, 2)
        j = int(np.argmax(np.abs(d1) / vmax))
        sd = vmax[j] / abs(d1[j])
        v1_sq, _ = dn.profile(s)
        if v1_sq > 0.0:  # at most the profile's speed: the profile asks to speed up
            sd = min(sd, 0.999 * math.sqrt(v1_sq))
        for over in (1.0, 1.002):
            q = path(s)
            v = d1 * sd
            v[j] *= over
            tau, _ = dn.law(0.0, q, v, np.array([s, sd]))
            M = ur5.mass_matrix(q)
            B = (
                M @ d2 * sd**2
                + ur5.inverse_dynamics(q, v, np.zeros(6))
                + dn.gains.kv * (d1 * sd - v)
            )
            k = M @ d1
            x = float(k @ (tau - B) / (k @ k))
            assert np.linalg.norm(tau - B - k * x) <= 1e-9 * (1.0 + np.linalg.norm(tau))


def test_time_scaling_with_the_best_options_stays_on_the_path_under_the_coupled_bound() -> None:
    """With ``--model full --plan optimum`` (the coupled arm bound along a path) time scaling's
    c̈ interval (31)–(32) is narrowed towards the bound's acceleration box
    (kernels.arm_path_interval), so where a joint meets its velocity box the reference slows
    along the path instead of the projection moving that joint alone: the true arm (the
    simulated URDF, its distance to the geometric path by JointPath.closest) stays within
    issue 21's 2e-3 rad over the first 0.4 s of xarm7's via pair (seed 0 of the via matrix,
    one via point), and its reference within the velocity limits (1 + 1e-9). With the c̈
    interval taken within the torque limits alone it left the path by 2e-3 rad at 0.18 s and
    by 5.1e-3 rad at 0.4 s (0.027 rad by 1.95 s): joint 4 at v_max while the others followed
    the curve."""
    robot = load_robot("xarm7")
    start = np.array([-3.6982, -0.7636, 6.1018, 1.1335, 4.8207, -1.5695, -5.3924])
    via = np.array([[2.4046, -0.4400, 1.4136, 2.3418, -1.3652, 0.1479, -2.8567]])
    goal = np.array([-4.7918, -0.4022, 5.0082, 1.4920, 5.9143, -1.1488, -4.2988])
    task = Task(
        robot, start, goal, via=via, schemes=("time_scaling",), model="full", plan="optimum"
    )  # fmt: skip
    prepared = setup(task)  # the run's controller and step, simulated for 0.4 s of its 4.3 s
    ctrl = prepared.controllers["time_scaling"]
    res = simulate(robot, ctrl, 0.4, dt=prepared.dt)
    assert res.t[-1] >= 0.4 - 1e-9
    assert res.max_path_deviation(prepared.plan.path) <= 2e-3
    assert float(np.max(np.abs(res.v_ref) / robot.velocity_max)) <= 1.0 + 1e-9
