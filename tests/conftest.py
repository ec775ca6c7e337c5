"""Shared fixtures: the paper's arm, path and plan (Section 6), cached paper simulations, and
loaders for other arms that skip when example-robot-data does not provide them.

Under pytest-xdist (``-n``, on by default in pyproject.toml) the controller process compiles
the Numba kernels once before the workers start (:func:`warm_kernels`, in two processes), so
the workers load them from Numba's on-disk cache instead of each compiling them (56 s of CPU
in a fresh environment, 2026-12-25); the tests that share an expensive module fixture are kept
on one worker (:data:`SHARED_FIXTURES`), so that the fixture is built once; and the longest
tests are handed out first (:data:`SLOW_FIRST`), so that the workers finish together.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from functools import cache
from typing import Any

import numpy as np
import pytest

from timescale.control import SCHEMES, Controller, Gains
from timescale.exceptions import RobotLoadError, UnknownRobotError
from timescale.experiment import Report, Task, run
from timescale.model.catalogue import load_robot
from timescale.model.nominal import Diagonal
from timescale.model.robot import Robot
from timescale.plan.bang_bang import BangBangPlan, plan_bang_bang
from timescale.plan.limits import Limits
from timescale.plan.path import LinePath
from timescale.sim.result import SimulationResult
from timescale.sim.simulator import simulate
from timescale.studies.paper import paper_task

#: Section 6: m̂ [kg m^2], start and goal [rad], simulated time [s], g [m/s^2]
PAPER_M_HAT = np.array([2.0, 0.1])
PAPER_START = np.array([0.0, 0.0])
PAPER_GOAL = np.array([math.pi / 4, math.pi / 4])
PAPER_DURATION = 1.0
PAPER_GRAVITY = 9.8


def warm_kernels(rates: tuple[float | None, ...] = (None, 1000.0)) -> None:
    """Run every compiled path once on the paper's arm (a few ms of motion): the continuous
    (rate None) and the sampled single run (``rates``), with the paper's configuration and
    with the defaults (arrival parts, diagonal+gravity), and the lockstep batch of all three
    schemes; Numba writes what it compiles to its on-disk cache. Without Numba (or
    ``TIMESCALE_NUMBA=0``) nothing runs."""
    import dataclasses

    from timescale import jit
    from timescale.experiment import Task, make_controller, prepare
    from timescale.sim.batch import simulate_batch

    if not jit.enabled():
        return
    robot = load_robot("two_link_direct_drive", geometry=False)
    start, goal = np.zeros(2), np.array([0.3, 0.2])
    for rate in rates:
        for task in (
            Task(robot, start, goal, rate=rate),
            Task.paper_defaults(robot, start, goal, rate=rate),
        ):
            plan, m_hat, gains = prepare(task)
            run(dataclasses.replace(task, duration=plan.duration + 0.05))
            controllers = [
                make_controller(s, plan, gains, m_hat, robot, task.model, arrival=task.arrival)
                for s in SCHEMES
            ]
            simulate_batch(robot, controllers, 0.02, rate=rate, backend="loop")


def _xdist_controller(config: pytest.Config) -> bool:
    """True in the controller process of an xdist run with workers (not in a worker, not
    with ``-n 0`` or ``-p no:xdist``)."""
    if hasattr(config, "workerinput") or not config.pluginmanager.hasplugin("xdist"):
        return False
    return bool(getattr(config.option, "numprocesses", None))


def pytest_configure(config: pytest.Config) -> None:
    """Compile the kernels in the controller before the xdist workers start, when the whole
    suite runs (plain ``pytest``: the test paths of pyproject.toml); a run of chosen files
    leaves it to the workers, which mostly find the kernels cached already.

    The sampled half compiles in a second process while the controller compiles the
    continuous half: the workers have not started yet, so the second core is free (cold, one
    process: 56 s of user CPU; two: 40 and 34 s, the laws they share compiled by both; warm:
    2 s). The workers then only load them: the velocity-limit property, run after the warm-up
    with NUMBA_DEBUG_CACHE=1, saved no kernel. Numba replaces its cache files atomically; if
    the second process fails, the workers compile what it left out."""
    if _xdist_controller(config) and config.args_source == pytest.Config.ArgsSource.TESTPATHS:
        import subprocess
        import sys

        sampled = subprocess.Popen([sys.executable, __file__, "sampled"])
        warm_kernels((None,))
        sampled.wait()


#: (test module, module-scoped fixture) pairs whose fixture is a long run shared by the
#: module's tests: under ``--dist loadgroup`` every test that uses it goes to one worker
SHARED_FIXTURES = {
    ("test_bench.py", "quick"),
    ("test_bench_arms_via.py", "small_run"),
    ("test_sweep.py", "small_rows"),
    ("test_simulator.py", "arm_report"),
    ("test_cli.py", "run_all_outputs"),
    ("test_cli.py", "all_schemes_page"),
    ("test_cli.py", "via_run"),
    ("test_cli_retarget.py", "retargeted"),
    ("test_retarget.py", "continuous"),
    ("test_viz.py", "ur5_page"),
    ("test_cli_speed_factor.py", "paused"),
    ("test_plots.py", "so101_report"),
}

#: session fixtures of this file that are long runs read by tests of several modules: every
#: test that uses one goes to one worker (else each worker runs it: paper_report, 1.2 s)
SHARED_SESSION_FIXTURES = {"paper_report"}


#: The suite's longest tests (``--durations`` of a whole run, slowest first, file::test without
#: parameters): they are collected first, so that under xdist (which hands the tests out in
#: collection order, each worker a few at a time) they start early and the two workers finish
#: together, instead of one of them running a 30 s page test alone at the end. A test that
#: shares a module fixture of :data:`SHARED_FIXTURES` (or an xdist group of its own) brings its
#: whole group, ranked here by the group's total: the so101 page tests' group (86 s under load)
#: is the longest unit, the quick bench's the fourth. A test missing from the list runs where
#: it is collected; a stale name here costs nothing. Order of 2026-12-25 (per-test wall time of
#: two half-suite runs on the shared machine, load average 4-6, so the relative order, not the
#: seconds, is what carries over).
SLOW_FIRST = (
    "test_viz.py::test_largest_arm_page_is_small_and_renders_three_arms",
    "test_viz.py::test_ghost_reads_as_a_ghost_once_the_arm_has_arrived",
    "test_viz.py::test_fragment_seeks_the_clock_of_the_readout",
    "test_bench.py::test_quick_bench_prints_every_table_and_writes_the_json",
    "test_viz.py::test_screenshot_shows_the_tool_path_and_the_waypoint_ghosts",
    "test_examples.py::test_page_sizes_prints_the_size_of_the_page_it_wrote",
    "test_examples.py::test_viewer_media_renders_its_two_pictures",
    "test_cli_speed_factor.py::test_f_follows_each_set_point_at_the_rate_limit",
    "test_properties.py::test_time_scaling_reference_never_exceeds_a_velocity_limit",
    "test_bench_arms_retarget.py::test_a_small_arm_arrives_at_its_new_goal_without_a_jump",
    "test_viz.py::test_screenshot_follows_the_animation",
    "test_batch.py::test_sweep_batches_equal_cells_run_one_by_one",
    "test_plots.py::test_legend_entries_are_distinct_and_name_the_accel_limit",
    "test_batch.py::test_batch_with_the_default_arrival_parts_equals_single_runs",
    "test_plant.py::test_issue_run_converges_and_joint_1_does_not_creep",
    "test_bench_arms_via.py::test_a_small_arm_follows_its_path_through_two_via_points",
    "test_matrix.py::test_the_matrix_runs_the_generated_arms_as_their_own_group_and_prints_every_target",
    "test_loop.py::test_a_pause_holds_the_arm_on_its_path_and_resumes",
    "test_viz.py::test_live_viewer_in_chromium_shows_the_exported_scene",
    "test_cli.py::test_scheme_all_page_renders_three_arms_in_chromium",
    "test_speed.py::test_tick_with_arrival_parts_is_the_advance_then_the_law",
    "test_cli_ux.py::test_plot_format_follows_the_extension",
    "test_sweep.py::test_dask_local_cluster_gives_the_same_rows",
    "test_batch.py::test_loop_batch_equals_single_runs_bit_for_bit",
    "test_loop.py::test_retarget_mid_motion_continues_the_reference_and_arrives",
    "test_speed.py::test_lean_path_equals_the_numpy_path",
    "test_speed.py::test_lean_path_with_the_default_arrival_parts_equals_the_numpy_path",
    "test_cli.py::test_run_along_a_blend_summarises_the_path",
    "test_properties.py::test_time_scaling_respects_the_limits_and_stays_finite",
    "test_properties.py::test_time_scaling_scale_stays_positive_and_reaches_the_goal",
    "test_moving_start.py::test_runs_start_at_the_arms_velocity_and_arrive_within_the_limits",
    "test_cli_ux.py::test_run_plot_title_legend_and_units_name_everything",
    "test_plant.py::test_halving_the_step_changes_final_errors_by_under_1_percent",
    "test_bench_arms_via.py::test_no_configuration_runs_the_plan_layer_alone_and_counts_every_pair",
    "test_plots.py::test_c_axis_shows_the_paper_dip_whole",
    "test_retarget.py::test_the_reference_goes_on_without_a_jump",
    "test_numerics.py::test_halving_the_step_changes_every_metric_by_less_than_2_percent",
    "test_retarget.py::test_up_to_the_retarget_it_is_the_run_without_one",
    "test_cli.py::test_view_loops_until_interrupted_and_stops_its_server",
    "test_paper.py::test_example_script_runs_into_the_given_folder",
    "test_cli.py::test_run_prints_the_summary_and_the_files",
    "test_numerics.py::test_a_long_run_of_time_scaling_stays_finite_bounded_and_at_the_goal",
    "test_matrix.py::test_z1_and_xarm7_arrive_with_the_defaults",
    "test_examples.py::test_mujoco_loop_arrives_in_every_loop",
)


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Mark the users of :data:`SHARED_FIXTURES` with one xdist group per fixture (and per
    parameter of a parametrized one: each parameter is its own run), and those of
    :data:`SHARED_SESSION_FIXTURES` with one group per fixture whatever their module; in an
    xdist worker, put the tests of :data:`SLOW_FIRST` first, in its order (the others keep
    theirs)."""
    for item in items:
        module = item.path.name
        callspec = getattr(item, "callspec", None)
        for name in getattr(item, "fixturenames", ()):
            if name in SHARED_SESSION_FIXTURES:
                item.add_marker(pytest.mark.xdist_group(f"session:{name}"))
            elif (module, name) in SHARED_FIXTURES:
                param = callspec.params.get(name, "") if callspec is not None else ""
                # no "]" in the name: xdist ignores a group that a "]" follows (parameter ids)
                group = f"{module}:{name}:{param}".replace("]", ")")
                item.add_marker(pytest.mark.xdist_group(group))
    if not hasattr(config, "workerinput"):
        # one process balances nothing, and a module's tests kept together share its fixtures
        return
    rank = {name: i for i, name in enumerate(SLOW_FIRST)}
    last = len(SLOW_FIRST)

    # a stable sort: the same order in every worker, as xdist requires
    def key(item: pytest.Item) -> int:
        return rank.get(f"{item.path.name}::{getattr(item, 'originalname', item.name)}", last)

    items.sort(key=key)


@cache
def _paper_robot() -> Robot:
    return load_robot("two_link_direct_drive", gravity=PAPER_GRAVITY, geometry=False)


@cache
def _paper_plan() -> BangBangPlan:
    robot = _paper_robot()
    path = LinePath.between(PAPER_START, PAPER_GOAL)
    return plan_bang_bang(path, PAPER_M_HAT, Limits.torque_only(robot.torque_min, robot.torque_max))


def make_paper_controller(scheme: str, plan: BangBangPlan | None = None) -> Controller:
    """The paper's controller of ``scheme``: diagonal nominal model, gains (37), k_vc = 100,
    k_pc = 2500, α = 5000, saturating at ±45, ±4 N m."""
    robot = _paper_robot()
    plan = _paper_plan() if plan is None else plan
    model = Diagonal(PAPER_M_HAT, plan.path.a)
    limits = Limits.torque_only(robot.torque_min, robot.torque_max)
    return SCHEMES[scheme](plan, Gains.paper(2), model, limits)


def controller_snapshot(ctrl: Controller) -> dict[str, Any]:
    """Every attribute of ``ctrl`` as it is now, to compare after a run: arrays copied, numbers
    and strings as they are, its kernels' (``FastLaw``) attributes one level down the same way,
    any other object by identity."""

    def one(value: Any, deep: bool) -> Any:
        if isinstance(value, np.ndarray):
            return ("array", value.copy())
        if value is None or isinstance(value, bool | int | float | str):
            return ("value", value)
        if deep and hasattr(value, "__dict__") and type(value).__name__ == "FastLaw":
            return ("kernel", id(value), {k: one(v, False) for k, v in vars(value).items()})
        return ("object", id(value))

    return {k: one(v, True) for k, v in vars(ctrl).items()}


def assert_same_snapshot(before: dict[str, Any], after: dict[str, Any], where: str = "") -> None:
    """``after`` is ``before`` attribute by attribute (arrays bit for bit, NaN equal to NaN)."""

    def same(a: Any, b: Any, name: str) -> None:
        assert a[0] == b[0], name
        if a[0] == "array":
            np.testing.assert_array_equal(a[1], b[1], err_msg=name)
        elif a[0] == "kernel":
            assert a[1] == b[1], name
            assert a[2].keys() == b[2].keys(), name
            for k in a[2]:
                same(a[2][k], b[2][k], f"{name}.{k}")
        else:
            assert a[1] == b[1] or (a[1] != a[1] and b[1] != b[1]), name

    assert before.keys() == after.keys(), where
    for name in before:
        same(before[name], after[name], f"{where}{name}")


@cache
def _paper_sim(scheme: str, dt: float, rate: float | None) -> SimulationResult:
    return simulate(_paper_robot(), make_paper_controller(scheme), PAPER_DURATION, dt=dt, rate=rate)


@pytest.fixture(scope="session")
def paper_robot() -> Robot:
    """The Appendix arm under g = 9.8 m/s² (the plant of Section 6)."""
    return _paper_robot()


@pytest.fixture(scope="session")
def paper_plan() -> BangBangPlan:
    """The time-optimal plan of Section 6: (0, 0) → (π/4, π/4), m̂ = (2, 0.1), ±45, ±4 N m."""
    return _paper_plan()


@pytest.fixture(scope="session")
def paper_controller() -> Callable[[str], Controller]:
    """A factory: scheme name -> a fresh controller of the paper's example."""
    return make_paper_controller


@pytest.fixture(scope="session")
def paper_sim() -> Callable[..., SimulationResult]:
    """``paper_sim(scheme, dt=1e-4, rate=None)``: the 1 s Section 6 simulation, cached per
    session (each is run once however many tests read it)."""

    def get(scheme: str, dt: float = 1e-4, rate: float | None = None) -> SimulationResult:
        return _paper_sim(scheme, dt, rate)

    return get


@cache
def _arm_or_none(name: str) -> Robot | None:
    try:
        return load_robot(name, geometry=False)
    except (UnknownRobotError, RobotLoadError):  # not installed: the test skips
        return None


@pytest.fixture(scope="session")
def arm() -> Callable[[str], Robot]:
    """``arm(name)``: a robot from example-robot-data (default joints, g = 9.81), or skip."""

    def get(name: str) -> Robot:
        robot = _arm_or_none(name)
        if robot is None:
            pytest.skip(f"robot '{name}' is not available")
        return robot

    return get


@pytest.fixture(scope="session")
def paper_report() -> Report:
    """``run(paper_task())``: the Section 6 reproduction as the CLI runs it (all three schemes,
    dt = 1e-4 s, 1 s), once per session."""
    return run(paper_task(_paper_robot()))


def _short_paper_task(robot: Robot, **change: Any) -> Task:
    """The paper's task with the time-scaling scheme only, 0.4 s at dt = 2e-4 s, changed by ``change``."""
    base: dict[str, Any] = {
        "robot": robot,
        "start": np.zeros(2),
        "goal": PAPER_GOAL,
        "schemes": ("time_scaling",),
        "nominal_inertia": np.array([2.0, 0.1]),
        "gains": Gains.paper(2),
        "duration": 0.4,
        "dt": 2e-4,
    }
    base.update(change)
    # the paper's configuration (the defaults of Task are chosen on the arm matrix)
    robot, start, goal = base.pop("robot"), base.pop("start"), base.pop("goal")
    return Task.paper_defaults(robot, start, goal, **base)


@pytest.fixture(scope="session")
def short_task() -> Callable[..., Task]:
    """``short_task(robot, **change)``: the paper's task (:meth:`Task.paper_defaults`, start 0,
    goal (π/4, π/4), m̂ = (2, 0.1), gains (37)) with the time-scaling scheme only, 0.4 s at
    dt = 2e-4 s, its fields changed by ``change``."""
    return _short_paper_task


def arm_line_torque(robot: Robot, plan: Any) -> np.ndarray:
    """The true arm's torque along a line plan at its nodes [N m], shape (N+1, n): Pinocchio's
    RNEA at q(s), q̇ = a ṡ, q̈ = a s̈ (s̈ of the segment that starts at each node, the last
    node's of the last segment) plus the URDF's friction b q̇ + f_C sgn(a): what the arm itself
    needs to follow the plan, independent of the planner's rows."""
    import pinocchio as pin

    a = plan.path.a
    u = np.append(plan.sdd_segment, plan.sdd_segment[-1:]) if plan.sdd_segment.size else plan.sdd
    data = robot.model.createData()
    out = np.array(
        [
            pin.rnea(robot.model, data, plan.path(s), a * sd, a * sdd)
            for s, sd, sdd in zip(plan.s, plan.sd, u, strict=True)
        ]
    )
    return out + np.outer(plan.sd, robot.viscous * a) + robot.coulomb * np.sign(a)


if __name__ == "__main__":  # the second process of pytest_configure's warm-up
    warm_kernels((1000.0,))
