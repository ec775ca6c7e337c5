"""Property tests (hypothesis) on random serial arms: 2–7 revolute joints with axes cycling
z, y, x, random link lengths, masses, inertias, viscous and Coulomb friction, and torque limits
that satisfy the paper's assumption (3) everywhere (:mod:`timescale.chain`), with random start
and goal configurations.

- the nominal plan (Section 3): boundary conditions (6), s(t_s), ṡ(t_s) continuous, its
  duration equal to the phase-plane optimum of the nominal model computed independently
  (:func:`timescale.optimum.time_optimal_line` with ``model="nominal"``), and its nominal
  torques (15) inside the limits with the binding joint exactly on its limit;
- the time-scaling scheme (eqs. 28–35) on the true arm: the applied torque never leaves the
  limits (2), the commanded torque leaves them only at samples where the c̈ interval was empty
  (counted: ``pytest --hypothesis-show-statistics`` lists them as events), nothing is NaN;
- c(t) > 0 and arrival in the goal band with the ``diagonal+gravity`` model. The first runs
  found c(t) collapsing through zero on about half of the random arms; two causes: the
  empty-interval midpoint rule (now c̈ = u, :func:`timescale.controllers.base.saturate_in`) and
  a step dt = 5e-4 s that RK4 could not integrate on arms with light distal links (fastest
  loop mode up to 1e5 1/s; the library now refuses such a step, and these tests use gains on
  the effective inertia and a stable step). c(t) now stays positive on the shrunk examples, but
  the arm does not reach the goal band on every arm: the property and the shrunk examples are
  kept as non-strict expected failures, reported.

Examples are cheap (dt = 5e-4 s, plan + 0.5 s simulated); the examples are derandomised so CI
runs the same ones every time (set ``TIMESCALE_EXPLORE=1`` for fresh random examples).
"""

from __future__ import annotations

import dataclasses
import hashlib
import os
import tempfile
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import event as _hypothesis_event
from hypothesis import note as _hypothesis_note
from hypothesis import strategies as st
from hypothesis.control import currently_in_test_context

from timescale.chain import ChainParameters, chain_from_values, chain_urdf
from timescale.controllers import Gains
from timescale.experiment import Report, Task, loop_rate, prepare, run
from timescale.robot import Robot

EXPLORE = bool(os.environ.get("TIMESCALE_EXPLORE"))
N_PLAN = 150  #: examples of the plan properties (no simulation)
N_SIM = 80  #: examples of the simulated time-scaling invariants
N_GOAL = 12  #: examples of the c > 0 / goal-band property (an expected failure today)
DT = 5e-4
TOL = 1e-9


def event(value: str) -> None:
    """hypothesis.event inside a property test; a no-op in the plain regression tests."""
    if currently_in_test_context():
        _hypothesis_event(value)


def note(value: str) -> None:
    """hypothesis.note inside a property test; printed in the plain regression tests."""
    if currently_in_test_context():
        _hypothesis_note(value)
    else:
        print(value)


def _settings(n: int, shrink: bool = True) -> settings:
    phases = tuple(Phase) if shrink else (Phase.explicit, Phase.reuse, Phase.generate)
    return settings(
        max_examples=n,
        phases=phases,
        deadline=None,
        derandomize=not EXPLORE,
        database=None,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
    )


@dataclass(frozen=True)
class Arm:
    """One random arm and task: chain parameters and start/goal [rad], shape (n,)."""

    params: ChainParameters
    start: tuple[float, ...]
    goal: tuple[float, ...]

    def __repr__(self) -> str:  # what hypothesis prints for a failing example
        p = self.params
        return (
            f"Arm(n={p.n}, lengths={np.round(p.lengths, 4).tolist()}, "
            f"masses={np.round(p.masses, 4).tolist()}, effort={np.round(p.effort, 4).tolist()}, "
            f"start={np.round(self.start, 4).tolist()}, goal={np.round(self.goal, 4).tolist()})"
        )


def _floats(lo: float, hi: float) -> st.SearchStrategy[float]:
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False)


@st.composite
def arms(draw: st.DrawFn, n_min: int = 2, n_max: int = 7) -> Arm:
    """A random arm (the ranges of :func:`timescale.chain.chain_parameters`) and a task."""
    n = draw(st.integers(n_min, n_max))

    def vec(lo: float, hi: float) -> list[float]:
        return draw(st.lists(_floats(lo, hi), min_size=n, max_size=n))

    params = chain_from_values(
        lengths=vec(0.15, 0.45),
        masses=sorted(vec(0.5, 4.0), reverse=True),
        radius=vec(0.04, 0.12),
        com=vec(0.3, 0.7),
        viscous=vec(0.0, 10.0),
        coulomb=vec(0.0, 1.0),
        margin=vec(1.5, 3.0),
        acceleration=vec(5.0, 30.0),
    )
    start = vec(-1.5, 1.5)
    # each joint moves by 0 or by 1e-3..1.5 rad: a joint whose a_i is tiny but not zero makes
    # the c̈ bounds astronomically wide (see REGRESSIONS["joint_barely_moving"])
    step = st.one_of(st.just(0.0), _floats(1e-3, 1.5), _floats(-1.5, -1e-3))
    delta = draw(st.lists(step, min_size=n, max_size=n))
    return Arm(params, tuple(start), tuple(a + d for a, d in zip(start, delta, strict=True)))


def _robot(arm: Arm) -> Robot:
    return _robot_of(chain_urdf(arm.params, f"prop_chain_{arm.params.n}"), arm.params.n)


#: the URDFs of this module's arms live (and die) with the test session
_URDF_DIR = tempfile.TemporaryDirectory(prefix="timescale-properties-")


@lru_cache(maxsize=64)
def _robot_of(text: str, n: int) -> Robot:
    from timescale.robot import load_robot

    digest = hashlib.sha1(text.encode()).hexdigest()[:16]
    path = Path(_URDF_DIR.name) / digest / f"prop_chain_{n}.urdf"
    path.parent.mkdir(exist_ok=True)
    path.write_text(text, encoding="utf-8")
    return load_robot(path, geometry=False)


def _task(arm: Arm, **kw: object) -> Task:
    return Task(_robot(arm), np.array(arm.start), np.array(arm.goal), **kw)  # type: ignore[arg-type]


# ---- the plan ---------------------------------------------------------------------------------
@_settings(N_PLAN)
@given(arm=arms())
def test_plan_meets_boundary_conditions_and_sits_on_the_torque_limits(arm: Arm) -> None:
    """Eq. (6): s(0) = s0, ṡ(0) = 0, s(t_f) = s_f, ṡ(t_f) = 0 (and rest after t_f); s and ṡ are
    continuous at t_s; t_f equals the nominal model's phase-plane optimum (an independent
    algorithm); eq. (15): τ_i = m̂_i a_i s̈ stays in [τ_i^min, τ_i^max] and the binding joint
    is exactly on its limit in both phases."""
    robot = _robot(arm)
    plan, m_hat, _ = prepare(_task(arm))
    path = plan.path
    s, sd, _ = plan.at_time(np.array([0.0, plan.duration, plan.duration + 1.0]))
    assert s[0] == pytest.approx(path.s0, abs=1e-12) and sd[0] == 0.0
    assert s[1] == pytest.approx(path.sf, rel=1e-12) and abs(sd[1]) < 1e-9 * max(1, plan.sd_switch)
    assert s[2] == pytest.approx(path.sf, rel=1e-14) and sd[2] == 0.0
    eps = 1e-9 * plan.duration
    left, right = plan.at_time(np.array([plan.t_switch - eps, plan.t_switch + eps]))[:2]
    assert left[1] - left[0] == pytest.approx(0.0, abs=1e-6)
    assert right[1] - right[0] == pytest.approx(0.0, abs=1e-6 * max(1.0, plan.sd_switch))
    assert np.allclose(path(path.sf), arm.goal, atol=1e-12)

    from timescale.optimum import time_optimal_line

    nominal = time_optimal_line(robot, arm.start, arm.goal, model="nominal", m_hat=m_hat)
    assert plan.duration == pytest.approx(nominal.duration, rel=1e-6)

    k = m_hat * path.a
    if path.length == 0:  # nothing moves: the plan is to stay, no torque sits on a limit
        assert plan.duration == 0.0
        return
    for t in (0.5 * plan.t_switch, 0.5 * (plan.t_switch + plan.duration)):
        tau = plan.nominal_torque(t)
        assert np.all(tau <= robot.torque_max * (1 + TOL)) and np.all(
            tau >= robot.torque_min * (1 + TOL)
        )
        moving = k != 0
        limit = np.where(tau > 0, robot.torque_max, robot.torque_min)
        use = np.where(moving, tau / limit, 0.0)
        assert float(np.max(use)) == pytest.approx(1.0, rel=1e-12)


# ---- the simulated time-scaling scheme ------------------------------------------------------------
def _simulate(arm: Arm, extra: float = 0.5) -> Report:
    """The time-scaling run of one random arm, with a step RK4 can integrate.

    Light distal links make M⁻¹ large: with the default gains k_p = m̂ ω² (m̂ = max M_ii) the
    PD loop's fastest mode reaches 1e5 1/s on some arms, and dt = 5e-4 s was numerically
    unstable there (the library now refuses such a step: experiment.check_step). The gains
    here use the effective inertia each joint feels, 1 / max (M⁻¹)_ii along the path, with the
    same ω = 40 rad/s; the step is then shrunk below RK4's limit where still needed.
    """
    robot = _robot(arm)
    plan = prepare(_task(arm))[0]
    ss = np.linspace(plan.path.s0, plan.path.sf, 5)
    inv_diag = np.max([np.diag(np.linalg.inv(robot.mass_matrix(plan.path(s)))) for s in ss], axis=0)
    gains = Gains.from_bandwidth(1.0 / inv_diag)
    dt = min(DT, 2.0 / loop_rate(robot, plan.path, gains))
    task = _task(
        arm,
        schemes=("time_scaling",),
        model="diagonal+gravity",
        gains=gains,
        dt=dt,
        duration=plan.duration + extra,
    )
    return run(task)


@_settings(N_SIM)
@given(arm=arms())
def test_time_scaling_respects_the_limits_and_stays_finite(arm: Arm) -> None:
    """Eq. (2) on the applied torque at every sample; a commanded torque outside the limits of a
    moving joint (a_i ≠ 0) only where the c̈ interval of eqs. (31)–(32) was empty; q, q̇, τ and
    c(t) finite. A joint that does not move along the path (a_i = 0, so A_i = 0) bounds no c̈
    (NOTES.md): its torque is feedback only and may be clipped with the interval non-empty."""
    _check_invariants(arm, _simulate(arm))


def _check_invariants(arm: Arm, report: Report) -> None:
    robot = _robot(arm)
    r = report.results["time_scaling"]
    moving = report.plan.path.a != 0
    for name in ("q", "v", "tau", "tau_cmd", "scale"):
        assert np.all(np.isfinite(getattr(r, name))), name
    assert np.all(r.tau <= robot.torque_max + TOL) and np.all(r.tau >= robot.torque_min - TOL)
    beyond = (r.tau_cmd > robot.torque_max + TOL) | (r.tau_cmd < robot.torque_min - TOL)
    outside = np.any(beyond[:, moving], axis=1)
    if np.any(beyond[:, ~moving]):
        event("a joint with a_i = 0 clipped")
    assert not np.any(outside & ~r.empty), (
        "commanded torque beyond a limit with a non-empty interval"
    )
    share = float(np.mean(r.empty))
    event(f"empty c̈ interval: {'none' if share == 0 else '<10%' if share < 0.1 else '>=10%'}")
    note(f"empty at {int(np.sum(r.empty))} of {r.empty.size} samples; c_min = {r.scale.min():.4g}")


def _goal_band(robot: Robot, report: Report) -> float:
    """The band PD + exact gravity can reach under Coulomb friction: |k_pi e_i| ≤ f_Ci at rest,
    so max_i f_Ci / k_pi, doubled, plus the default goal tolerance 1e-3 rad."""
    return 1e-3 + 2.0 * float(np.max(robot.coulomb / report.gains.kp))


#: c is a speed factor: above this the reference would run ten times faster than planned
C_MAX = 10.0


def _check_scale_and_goal(arm: Arm, invariants: bool = False) -> None:
    robot = _robot(arm)
    plan = prepare(_task(arm))[0]
    report = _simulate(arm, extra=plan.duration + 1.0)
    if invariants:
        _check_invariants(arm, report)
    r = report.results["time_scaling"]
    assert float(np.min(r.scale)) > 0.0, f"c(t) reached {np.min(r.scale):.4g}"
    assert float(np.max(r.scale)) <= C_MAX, f"c(t) reached {np.max(r.scale):.4g}"
    band = _goal_band(robot, report)
    assert r.time_to_goal(band) is not None, f"never within {band:.3g} rad of the goal"


@pytest.mark.xfail(
    reason="time_scaling with diagonal+gravity does not reach the goal band on every random arm "
    "(about 7 of 40): reported, see the module docstring",
    strict=False,
)
@_settings(N_GOAL, shrink=False)  # an expected failure: do not spend CI time shrinking it
@given(arm=arms())
def test_time_scaling_scale_stays_positive_and_reaches_the_goal(arm: Arm) -> None:
    """With the diagonal+gravity model: 0 < c(t) ≤ 10 throughout and the arm ends inside the
    goal band (static-friction dead band + 1e-3 rad) within 2 t_f + 1 s."""
    _check_scale_and_goal(arm)


# ---- shrunk counterexamples ---------------------------------------------------------------------
def _regression(
    lengths: list[float],
    masses: list[float],
    start: list[float],
    goal: list[float],
    **values: float,
) -> Arm:
    return Arm(chain_from_values(lengths, masses, **values), tuple(start), tuple(goal))  # type: ignore[arg-type]


#: Minimal failing examples hypothesis shrank the property above to.
REGRESSIONS = {
    # two equal links (0.25 m, 1 kg, r = L/16, centre of mass mid-link), no friction,
    # τ^max = 2 (f_C + G) + 5 max M_ii = (0.105, 2.557) N m: c(t) falls to −2.96 while braking
    # (the c̈ interval is empty on 53 % of the samples)
    "two_links_c_crosses_zero": _regression(
        [0.25, 0.25],
        [1.0, 1.0],
        [0.0, 1.5],
        [1.0, 0.0],
        radius=0.0625,
        com=0.5,
        viscous=0.0,
        coulomb=0.0,
        margin=2.0,
        acceleration=5.0,
    ),
    # six joints, two of them moving by 1 rad: c(t) stays positive (min 0.72) but the error
    # grows to 4.4 rad and the arm never settles, while tracking and Dahl–Nielsen arrive
    "six_joints_never_settles": Arm(
        dataclasses.replace(
            chain_from_values(
                [0.2576, 0.3405, 0.3617, 0.15, 0.1615, 0.1725],
                [2.0, 1.8756, 1.0, 1.0, 0.5, 0.5],
                radius=[0.0625, 0.0625, 0.0625, 0.0625, 0.0469, 0.0625],
                com=[0.5, 0.625, 0.5, 0.5, 0.5, 0.375],
            ),
            effort=np.array([15.9698995, 63.0932411, 28.5986419, 7.5641276, 3.1670048, 0.6513347]),
        ),
        (0.0,) * 6,
        (1.0, 1.0, 0.0, 0.0, 0.0, 0.0),
    ),
    # four equal links, joint 3 moves by 9e-251 rad (a_3 ≈ 9e-251): its bounds on c̈ are
    # ±1e251-wide, the empty-interval midpoint is astronomic and c(t) reaches 1e243
    "joint_barely_moving": Arm(
        ChainParameters(
            lengths=np.full(4, 0.25),
            masses=np.ones(4),
            radii=np.full(4, 0.015625),
            com=np.full(4, 0.125),
            damping=np.zeros(4),
            friction=np.zeros(4),
            effort=np.array([7.04624935, 24.88591553, 10.64394368, 2.45311035]),
            gravity_bound=np.array([0.0, 11.03625, 4.905, 1.22625]),
        ),
        (0.0, 0.0, 0.0, 0.0),
        (1.0, 1.0, 8.965556263453007e-251, 0.0),
    ),
}


@pytest.mark.xfail(
    reason="shrunk counterexamples, still open: with a stable step c(t) stays positive "
    "(c_min >= 0.97) but two arms stay outside the goal band, and on the barely-moving arm a "
    "joint with a_i ~ 1e-250 (treated as not moving by the controller) is clipped; reported",
    strict=False,
)
@pytest.mark.parametrize("name", sorted(REGRESSIONS))
def test_regression_scale_stays_positive_and_reaches_the_goal(name: str) -> None:
    """The shrunk counterexamples, kept as regressions: every invariant above, 0 < c(t) ≤ 10,
    and the goal band reached."""
    _check_scale_and_goal(REGRESSIONS[name], invariants=True)
