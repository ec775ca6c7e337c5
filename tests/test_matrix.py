"""Tests of the arm matrix (``timescale bench --arms``, timescale.studies.bench.arms), as a few
fast regression cases; the full matrix is a benchmark, run by hand, never a timed test.

- the seeded pairs lie inside the joint limits, repeat for a seed, and a pair that breaks
  assumption (3) (checked here with the Appendix's closed-form gravity) is refused and
  counted apart;
- z1 and xarm7 pairs that the paper's configuration (the old defaults) left far from the goal
  arrive with the defaults, with the reference inside the velocity limits, no torque beyond a
  limit and never before 0.95 × the exact-model optimum; on the paper's arm the paper's
  configuration stops short of the band, with its cause line in the row.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import reference_two_link as ref

from timescale.cli import main
from timescale.model.catalogue import project_robots_dir
from timescale.model.robot import Robot
from timescale.sim.result import SimulationResult
from timescale.studies.bench.arms import draw_pairs

#: joint 1 of the paper's arm with 44 N m instead of 45: gravity (up to 40 N m) + f_C = 7.5 N m
#: cannot be held on much of the range
WEAK_EFFORT = 44.0


def _weak_arm(folder: Path) -> Path:
    text = (project_robots_dir() / "two_link_direct_drive.urdf").read_text()
    first = text.index('effort="45')
    end = text.index('"', first + len('effort="'))
    weak = folder / "weak_two_link.urdf"
    weak.write_text(text[:first] + f'effort="{WEAK_EFFORT:g}' + text[end:])
    return weak


def test_pairs_are_seeded_inside_the_limits_and_refusals_counted_apart(tmp_path: Path) -> None:
    """draw_pairs: the same seed draws the same pairs, inside the joint limits; a pair is refused
    exactly when f_C1 + max_line |g_1| ≥ τ_1^max (Appendix gravity, g = 9.81, 21 points along
    the line), with the one-line error of assumption (3) naming the joint; it keeps drawing
    until 3 pairs are feasible or 12 were drawn. The stream depends on the file's name, not on
    the temporary folder it sits in (it did once, and the count then varied between runs)."""
    urdf = str(_weak_arm(tmp_path))
    pairs = draw_pairs(urdf, 3, seed=0)
    assert pairs == draw_pairs(urdf, 3, seed=0)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    moved = draw_pairs(str(_weak_arm(elsewhere)), 3, seed=0)
    assert [(p.start, p.goal, p.refused) for p in moved] == [
        (p.start, p.goal, p.refused) for p in pairs
    ]
    assert pairs != draw_pairs(urdf, 3, seed=1)
    for seed in range(6):
        drawn = draw_pairs(urdf, 3, seed=seed)
        feasible = sum(p.refused is None for p in drawn)
        assert feasible == 3 or (feasible < 3 and len(drawn) == 12), (seed, feasible, len(drawn))
    assert sum(p.refused is None for p in pairs) == 3
    refused = [p for p in pairs if p.refused is not None]
    assert refused, "the weak joint should refuse some of the draws"
    for p in pairs:
        start, goal = np.array(p.start), np.array(p.goal)
        assert np.all(np.abs(start) <= math.pi) and np.all(np.abs(goal) <= math.pi)
        line = [start + s * (goal - start) for s in np.linspace(0.0, 1.0, 21)]
        g1 = max(abs(ref.gravity_torque(q, 9.81)[0]) for q in line)
        infeasible = g1 + ref.FC[0] >= WEAK_EFFORT
        assert (p.refused is not None) == infeasible, (p, g1)
        if p.refused is not None:
            assert "assumption (3)" in p.refused and "joint1" in p.refused


def _matrix(tmp_path: Path, robots: str, configs: str) -> tuple[dict[str, Any], str]:
    """``timescale bench --arms --robots ROBOTS --pairs 1 --configs CONFIGS --scheme
    time_scaling --workers 1 --json FILE``: (the JSON document, the printed text)."""
    out = tmp_path / "m.json"
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf), contextlib.redirect_stderr(io.StringIO()):
        code = main(
            [
                "bench", "--arms", "--robots", robots, "--pairs", "1",
                "--configs", configs, "--scheme", "time_scaling",
                "--workers", "1", "--draw", "uniform", "--json", str(out),
            ]
        )  # fmt: skip
    assert code == 0
    return json.loads(out.read_text()), buf.getvalue()


def test_z1_and_xarm7_arrive_with_the_defaults(tmp_path: Path, arm: Callable[[str], Robot]) -> None:
    """timescale bench --arms on one seeded pair (the uniform draw) of z1 and of xarm7, time
    scaling, the defaults (the paper's configuration, the old defaults of run, left both far from the goal: 97 and
    158 s of simulation to show it, so that contrast is kept on the paper's arm below): both
    arrive, the reference stays within the velocity limits (≤ 1 + 1e-9), no torque passes a
    limit, the band is not reached before 0.95 × the exact-model optimum; the JSON holds rows
    and a summary with the targets."""
    arm("z1"), arm("xarm7")  # skip without example-robot-data
    doc, text = _matrix(tmp_path, "z1,xarm7", "defaults")
    rows = {(r["robot"], r["config"]): r for r in doc["rows"]}
    assert set(rows) == {(a, "defaults") for a in ("z1", "xarm7")}
    for name in ("z1", "xarm7"):
        after = rows[(name, "defaults")]
        assert after["arrived"] is True and after["verdict"] is None
        assert after["max_reference_velocity_ratio"] <= 1 + 1e-9
        assert after["torque_ratio"] <= 1 + 1e-9
        assert after["ratio"] >= 0.95
    summary = doc["summary"]
    assert summary["by_scheme"]["defaults/time_scaling"]["arrived"] == 2
    assert summary["targets"]["defaults: time_scaling arrived share"]["met"] is True
    assert "Targets" in text and "z1" in text


def test_the_paper_configuration_leaves_the_paper_arm_short_with_a_cause_line() -> None:
    """A matrix pair of the paper's arm (the paper's own motion, (0, 0) → (π/4, π/4), g = 9.81)
    under the defaults and the paper's configuration, time scaling: with the paper's (diagonal
    model, no arrival parts) the arm stops short of the 1e-3 band (the gravity offset g/k_p
    and the Coulomb dead band f_C/k_p of joint 1) and its row carries the cause line naming
    the joint; with the defaults it arrives. Neither passes a velocity or torque limit."""
    from timescale.studies.bench.arms import Pair, run_pair

    pair = Pair("two_link_direct_drive", 0, (0.0, 0.0), (math.pi / 4, math.pi / 4))
    rows = {r["config"]: r for r in run_pair(pair, ["defaults", "paper"], ["time_scaling"])}
    assert set(rows) == {"defaults", "paper"}
    before, after = rows["paper"], rows["defaults"]
    assert before["arrived"] is False and before["time_to_band"] is None
    assert "time_scaling did not arrive: joint joint1" in before["verdict"]
    assert after["arrived"] is True and after["verdict"] is None
    for row in (before, after):
        assert row["max_reference_velocity_ratio"] <= 1 + 1e-9
        assert row["torque_ratio"] <= 1 + 1e-9


@pytest.mark.parametrize("bad", [["--configs", "fastest"], ["--pairs", "0"]])
def test_bad_matrix_options_are_one_line_errors(bad: list[str]) -> None:
    """An unknown configuration or no pairs: exit 2 with one line naming the option."""
    err = io.StringIO()
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
        code = main(["bench", "--arms", "--robots", "z1", *bad])
    assert code == 2
    assert err.getvalue().count("\n") == 1 and bad[0] in err.getvalue()


def _time_scaling_on_pair(
    robot: Robot, name: str, draw: int, **settings: Any
) -> tuple[SimulationResult, float]:
    """Time scaling on matrix pair ``draw`` (seed 0) of ``name`` with the defaults and
    ``settings``, into the 1e-3 band and at rest there: (its result, t@1e-3 / the exact-model
    optimum under the task's limits), after checking it arrived with no reference beyond a
    velocity limit and no torque beyond a limit."""
    from timescale.experiment import Task, run, task_limits
    from timescale.plan.optimum import time_optimal_line

    pair = next(p for p in draw_pairs(name, 3, seed=0) if p.draw == draw)
    assert pair.refused is None
    start, goal = np.array(pair.start), np.array(pair.goal)
    task = Task(robot, start, goal, goal_tol=1e-3, stop_at_rest=True, **settings)
    res = run(task).results["time_scaling"]
    optimum = time_optimal_line(robot, start, goal, limits=task_limits(task)).duration
    reached = res.time_to_goal(1e-3)
    assert reached is not None and res.arrived(1e-3)
    _, ref_ratio = res.velocity_ratios()
    assert ref_ratio is not None and ref_ratio <= 1 + 1e-9
    torque = np.maximum(res.tau / res.torque_max, res.tau / res.torque_min)
    assert float(np.max(torque)) <= 1 + 1e-9
    return res, reached / optimum


@pytest.mark.parametrize(
    ("name", "draw"), [("so101", 0), ("finger_edu", 0), ("finger_edu", 1), ("finger_edu", 2)]
)
def test_short_motions_reach_the_band_with_the_optimum(
    name: str, draw: int, arm: Callable[[str], Robot]
) -> None:
    """Matrix pairs (seed 0) of the two arms with the shortest motions, with the best options
    (--model full --plan optimum): so101's optimum takes 0.19 s, finger_edu's 1.4–7 ms (its
    URDF gives 1000 N m to a 5e-3 kg m² finger). The arm reaches the 1e-3 band within 1.05 × the
    exact-model optimum under the same limits, and ends at rest there, with no reference beyond
    a velocity limit and no torque beyond a limit. With the loops timed for a 1 s motion (the
    velocity bound's 1 ms bend, the braking law's 200 1/s) so101 and finger_edu's draw 1 took
    1.055 × and 13.3 ×. finger_edu's draw 0 took 1.14 × while the velocity barrier held the
    reference back where the optimum meets its velocity cap at full acceleration (see
    kernels.scale_velocity_interval), draw 2 1.20 × while the full model's loop was capped at
    1000 rad/s (experiment.motion_omega)."""
    _, ratio = _time_scaling_on_pair(
        arm(name), name, draw, schemes=("time_scaling",), model="full", plan="optimum"
    )
    assert ratio <= 1.05


def test_the_friction_speed_cap_is_taken_in_the_direction_of_motion(
    arm: Callable[[str], Robot],
) -> None:
    """talos' matrix pair 8 (seed 0) with the defaults: the nominal plan's friction-speed cap
    of arm_left_5_joint is the speed its torque holds moving up (1.5 rad/s,
    experiment.friction_speed), not the two-sided holding torque's 1.16 rad/s. Time scaling
    arrives within 1.3 × the optimum (1.58 × with the two-sided cap), the arm within 1.05 × its
    velocity limits, no reference beyond them and no torque beyond a limit."""
    res, ratio = _time_scaling_on_pair(
        arm("talos_left_arm"), "talos_left_arm", 8, schemes=("time_scaling",)
    )
    assert ratio <= 1.3
    arm_ratio, _ = res.velocity_ratios()
    assert arm_ratio is not None and arm_ratio <= 1.05


# ---- issue 20: position limits, the log-uniform draw, the generated arms, the targets ---------
def _series(
    q: np.ndarray, lower: Any, upper: Any, q_ref: np.ndarray | None = None
) -> SimulationResult:
    """A hand-made result with joint positions ``q`` (m, n), reference ``q_ref`` (default
    ``q``) and these position limits."""
    m, n = q.shape
    zeros = np.zeros((m, n))
    return SimulationResult(
        scheme="tracking",
        joint_names=tuple(f"j{i + 1}" for i in range(n)),
        t=np.linspace(0.0, 1.0, m),
        q=q,
        v=zeros,
        tau_cmd=zeros,
        tau=zeros,
        q_ref=q if q_ref is None else q_ref,
        v_ref=zeros,
        path_parameter=np.linspace(1.0, 2.0, m),
        scale=np.full(m, np.nan),
        empty=np.zeros(m, dtype=bool),
        start=q[0],
        goal=q[-1],
        torque_min=np.full(n, -1.0),
        torque_max=np.full(n, 1.0),
        t_final=1.0,
        dt=1.0 / (m - 1),
        rate=None,
        position_lower=None if lower is None else np.asarray(lower, dtype=float),
        position_upper=None if upper is None else np.asarray(upper, dtype=float),
    )


def test_max_position_violation_of_a_hand_made_series() -> None:
    """max_position_violation is max_i,t of how far q_i is outside [q_lower,i, q_upper,i]:
    joint 1 runs 1.2 sin(π t / 2) up to 1.2 against an upper limit of 1 (0.2 out), joint 2
    runs down to −0.85 against a lower limit of −0.5 (0.35 out): 0.35. Inside the limits, or
    with no limits, it is 0; a series that only touches a limit is 0 too. A reference 0.1
    rad ahead on joint 1 and 0.05 on joint 2 is measured apart (0.3 and 0.4 out: 0.4)."""
    t = np.linspace(0.0, 2.0, 201)
    q = np.column_stack([1.2 * np.sin(math.pi * t / 2), -0.85 * t / 2])
    out = _series(q, [-1.0, -0.5], [1.0, 0.5])
    assert out.position_violations()[0] == pytest.approx(0.35, abs=1e-12)
    assert out.metrics()["max_position_violation"] == pytest.approx(0.35, abs=1e-12)
    ahead = _series(q, [-1.0, -0.5], [1.0, 0.5], q_ref=q + np.array([0.1, -0.05]))
    assert ahead.position_violations() == pytest.approx((0.35, 0.4), abs=1e-12)
    assert ahead.metrics()["max_reference_position_violation"] == pytest.approx(0.4, abs=1e-12)
    upper_only = _series(q[:, :1], [-1.0], [1.0])
    assert upper_only.metrics()["max_position_violation"] == pytest.approx(0.2, abs=1e-12)
    assert _series(q, [-1.3, -1.0], [1.3, 1.0]).metrics()["max_position_violation"] == 0.0
    assert _series(q, None, None).metrics()["max_position_violation"] == 0.0
    touching = _series(q, [-1.3, -0.85], [1.2, 1.0])
    assert touching.metrics()["max_position_violation"] == 0.0


def test_a_simulated_arm_is_measured_against_its_own_position_limits(
    paper_robot: Robot, paper_controller: Callable[[str], Any]
) -> None:
    """The simulator hands the plant's position limits to the result: the paper's motion to
    π/4 on an arm whose URDF range ends at 0.7 rad goes 0.085 rad or more past it, and the
    metric is exactly max_t q_i(t) − 0.7 of the simulated series (worst joint)."""
    import dataclasses

    from timescale.sim.simulator import simulate

    narrow = dataclasses.replace(paper_robot, q_upper=np.array([0.7, 0.7]))
    res = simulate(narrow, paper_controller("tracking"), 0.6)
    assert np.array_equal(res.position_upper, [0.7, 0.7])
    assert np.array_equal(res.position_lower, paper_robot.q_lower)
    by_hand = float(np.max(res.q) - 0.7)
    assert by_hand >= math.pi / 4 - 0.7 - 1e-3
    assert res.metrics()["max_position_violation"] == by_hand


def test_the_matrix_draws_motion_sizes_log_uniformly_inside_the_limits() -> None:
    """draw="loguniform" (the matrix's default): per pair one size s, every joint moving
    s × its range |q_upper − q_lower|; start and goal inside the limits; ln s uniform on
    [ln 0.02, ln 1], checked with the Kolmogorov–Smirnov distance of 400 sizes against the
    log-uniform CDF F(s) = ln(s/0.02)/ln 50 (bound 1.63/√N: α = 0.01). The old uniform draw,
    per joint |U − U'| of the range, is far from that CDF (distance > 0.2), so the bound can
    fail."""
    from timescale.studies.bench.arms import SIZE_RANGE, _robot, chain_names

    name = chain_names(1, 2)[0]  # a 5-joint generated arm: no refusals (assumption (3) holds)
    robot = _robot(name)
    lo, hi = robot.q_lower, robot.q_upper
    assert np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))
    pairs = draw_pairs(name, 400, seed=3, draw="loguniform")
    assert len(pairs) == 400 and all(p.refused is None for p in pairs)

    def ks(sizes: np.ndarray) -> float:
        x = np.sort(np.log(sizes / SIZE_RANGE[0]) / np.log(SIZE_RANGE[1] / SIZE_RANGE[0]))
        k = np.arange(1, x.size + 1)
        return float(max(np.max(k / x.size - x), np.max(x - (k - 1) / x.size)))

    sizes = []
    for p in pairs:
        start, goal = np.array(p.start), np.array(p.goal)
        assert np.all(start >= lo) and np.all(start <= hi)
        assert np.all(goal >= lo) and np.all(goal <= hi)
        fraction = np.abs(goal - start) / (hi - lo)
        assert np.allclose(fraction, fraction[0], rtol=0, atol=1e-12), fraction
        assert p.size == pytest.approx(fraction[0], abs=1e-12)
        sizes.append(fraction[0])
    sizes_arr = np.array(sizes)
    assert np.all((sizes_arr >= SIZE_RANGE[0] - 1e-12) & (sizes_arr <= SIZE_RANGE[1] + 1e-12))
    assert ks(sizes_arr) <= 1.63 / math.sqrt(sizes_arr.size)
    old = draw_pairs(name, 400, seed=3, draw="uniform")
    joint1 = np.array([abs(p.goal[0] - p.start[0]) for p in old]) / (hi[0] - lo[0])
    assert ks(np.maximum(joint1, SIZE_RANGE[0])) > 0.2


def test_generated_gear_box_arms_hold_assumption_3_with_friction_scaled_by_the_gear() -> None:
    """gearbox_chain_parameters, 3 to 7 joints: the URDF loads back with the drawn limits;
    Coulomb friction is 2–8 % of the rated torque, viscous friction at top speed 2–10 %; the
    rated torques are gear sizes; the velocity limits are 2–3.2 rad/s on the first three
    joints and 3–6.3 rad/s on the wrist; and assumption (3), f_C,i + |g_i(q)| < τ_i^max,
    holds at 300 random configurations inside the limits (pinocchio's gravity, independently
    of the bound the sizing used)."""
    import pinocchio as pin

    from timescale.model.chain import GEAR_SIZES, gearbox_chain, gearbox_chain_parameters

    rng = np.random.default_rng(0)
    for seed in range(5):
        n = 3 + seed
        p = gearbox_chain_parameters(n, seed)
        robot = gearbox_chain(n, seed)
        assert robot.is_serial and robot.n == n
        assert np.allclose(robot.torque_max, p.effort) and np.allclose(robot.coulomb, p.friction)
        assert np.allclose(robot.velocity_max, p.velocity)
        assert np.allclose(robot.q_lower, p.lower) and np.allclose(robot.q_upper, p.upper)
        assert np.all(robot.q_lower < robot.q_upper)
        assert all(e in GEAR_SIZES or e % 100 == 0 for e in p.effort)
        phi = p.friction / p.effort
        beta = p.damping * p.velocity / p.effort
        assert np.all((phi >= 0.02) & (phi <= 0.08)), phi
        assert np.all((beta >= 0.02) & (beta <= 0.1)), beta
        assert np.all((p.velocity[:3] >= 2.0) & (p.velocity[:3] <= 3.2))
        assert np.all((p.velocity[3:] >= 3.0) & (p.velocity[3:] <= 6.3))
        data = robot.model.createData()
        for _ in range(300):
            q = rng.uniform(robot.q_lower, robot.q_upper)
            g = pin.computeGeneralizedGravity(robot.model, data, q)
            assert np.all(np.abs(g) + robot.coulomb < robot.torque_max), (seed, q, g)


def test_the_matrix_runs_the_generated_arms_as_their_own_group_and_prints_every_target() -> None:
    """run_matrix on the paper's arm plus one generated arm (``chains=1``), one log-uniform
    pair, time scaling and tracking with the defaults: rows of both groups; each row carries
    the arm's position-limit excursion; the summary has a block per group; every target of
    the judged configuration is printed with its measured value, which is the one recomputed
    here from the rows (arrived share, the share within 1.01 × and 1.05 × v_max, the largest
    excursion and torque ratio, the worst per-arm median)."""
    from timescale.studies.bench.arms import format_matrix, run_matrix

    doc = run_matrix(
        ["two_link_direct_drive"],
        pairs=1,
        seed=[0],
        configs=("defaults",),
        schemes=("tracking", "time_scaling"),
        workers=1,
        chains=1,
    )
    rows = doc["rows"]
    assert doc["settings"]["draw"] == "loguniform"
    assert {(r["robot"], r["group"]) for r in rows} == {
        ("two_link_direct_drive", "robots"),
        ("gearbox_chain_3_seed0", "chains"),
    }
    assert all(r["max_position_violation"] >= 0.0 and r["size"] is not None for r in rows)
    for r in rows:  # the band-to-band ratio: the optimum enters the band before its t_f
        assert 0.0 < r["optimum_at_band"] < r["optimum"]
        assert r["ratio_at_band"] == pytest.approx(r["time_to_band"] / r["optimum_at_band"])
    summary = doc["summary"]
    assert set(summary["groups"]) == {"robots", "chains"}
    t = summary["targets"]
    ts = [r for r in rows if r["scheme"] == "time_scaling"]
    assert t["defaults: time_scaling arrived share"]["value"] == sum(
        r["arrived"] for r in ts
    ) / len(ts)
    for scheme in ("tracking", "time_scaling"):
        sel = [r["max_velocity_ratio"] for r in rows if r["scheme"] == scheme]
        tight = t[f"defaults/{scheme}: arm ≤ 1.01 v_max (share of runs)"]
        assert tight["value"] == sum(x <= 1.01 for x in sel) / len(sel)
        loose = t[f"defaults/{scheme}: arm ≤ 1.05 v_max (share of runs)"]
        assert loose["value"] == sum(x <= 1.05 for x in sel) / len(sel)
        assert loose["met"] == (loose["value"] >= 1.0)
    violation = t["every run and scheme: max position violation [rad or m]"]
    assert violation["value"] == max(r["max_position_violation"] for r in rows)
    assert violation["met"] == (violation["value"] <= 0.0)
    torque = t["every run and scheme: max |τ|/τ_limit"]
    assert torque["value"] == max(r["torque_ratio"] for r in rows)
    worst = t["defaults: time_scaling worst per-arm median t@1e-3 / optimum"]
    assert worst["value"] == max(r["ratio"] for r in ts)  # one pair per arm: its median
    text = format_matrix(doc)
    for key in t:
        assert key in text
    assert "Group 'chains' alone" in text and "gearbox_chain_3_seed0" in text


@pytest.mark.parametrize(
    "bad", [["--seed", "0,x"], ["--seed", "-1"], ["--chains", "-1"], ["--chain-seed", "-2"]]
)
def test_bad_seed_and_chain_options_are_one_line_errors(bad: list[str]) -> None:
    """A seed list that is not integers, a negative seed or a negative chain count: exit 2
    with one line naming the option, before any arm is run."""
    err = io.StringIO()
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
        code = main(["bench", "--arms", "--robots", "two_link_direct_drive", *bad])
    assert code == 2
    assert err.getvalue().count("\n") == 1 and bad[0] in err.getvalue()


def test_a_urdf_that_does_not_load_is_named_before_any_run(tmp_path: Path) -> None:
    """--robots with a good arm and a URDF whose link 2 has zero mass but a rotational inertia
    (as pybullet_data's kuka_iiwa/model.urdf has on its base): exit 2, one line naming that
    file and the body, before any pair is run."""
    text = (project_robots_dir() / "two_link_direct_drive.urdf").read_text()
    bad = tmp_path / "massless_link.urdf"
    bad.write_text(text.replace('<mass value="3.88"/>', '<mass value="0"/>'))
    err, out = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(["bench", "--arms", "--robots", f"two_link_direct_drive,{bad}"])
    assert code == 2
    assert err.getvalue().count("\n") == 1, err.getvalue()
    assert str(bad) in err.getvalue() and "zero mass" in err.getvalue()
    assert out.getvalue() == ""


def test_the_optimum_enters_the_band_when_the_closed_form_bang_bang_does() -> None:
    """optimum_at_band on the paper's example (Section 6), nominal model, no velocity limits:
    the bang-bang profile brakes at s̈ = −A, A = min(45/2, 4/0.1) = 22.5 rad/s², so it is
    within δ of the goal from t_f − sqrt(2 δ / A), t_f = 2 sqrt((π/4) / A) = 0.37366 s
    (eq. (36)); δ = 1e-3 rad gives 0.36423 s. A band wider than the motion is entered at 0."""
    from timescale.plan.optimum import optimum_at_band, time_optimal_line_nominal

    start, goal = np.zeros(2), np.full(2, math.pi / 4)
    opt = time_optimal_line_nominal([2.0, 0.1], [-45.0, -4.0], [45.0, 4.0], start, goal)
    accel = min(45.0 / 2.0, 4.0 / 0.1)
    t_f = 2.0 * math.sqrt((math.pi / 4) / accel)
    assert opt.duration == pytest.approx(t_f, rel=1e-9)
    for band in (1e-3, 1e-2, 0.1):
        expected = t_f - math.sqrt(2.0 * band / accel)
        assert optimum_at_band(opt, band) == pytest.approx(expected, abs=1e-9), band
    assert optimum_at_band(opt, 1.0) == 0.0
