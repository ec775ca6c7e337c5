"""The ``timescale`` command line, called as ``main([...])``: robots, run (on a name and on a URDF
path written here), the output files read back, the Meshcat page and viewer, paper, --help,
progress, and bad input (exit 2, one line, no traceback, no output file left behind).

Two arms are used:

* ``two_link_direct_drive`` by name (the paper's arm, vertical: its ±45/±4 N m limits are the
  paper's); the paper's controller has no gravity term and stops 0.009 rad short under gravity
  (README), so the goal-band runs add ``--model diagonal+gravity`` (the default arrival's
  friction part compensates the URDF friction);
* ``flat_arm``, a URDF written by the test, whose two revolute joints turn about the vertical
  axis, with ``<dynamics>`` damping and Coulomb friction: gravity does no work, so the paper's
  plain controller brings it to rest inside the friction dead band |k_p,i e_i| <= f_C,i.
"""

from __future__ import annotations

import base64
import contextlib
import json
import math
import os
import re
import signal
import subprocess
import sys
import urllib.error
import urllib.request
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from cli_call import call as _call

from timescale import cli
from timescale.cli import main
from timescale.show import viz

HAVE_CHROMIUM = os.path.isfile(viz.CHROMIUM) and os.access(viz.CHROMIUM, os.X_OK)
needs_chromium = pytest.mark.skipif(
    not HAVE_CHROMIUM,
    reason=f"headless Chromium not installed at {viz.CHROMIUM} (bash .ci/browser.sh installs it)",
)

#: The flat arm's limits [N m] and Coulomb friction [N m], as written in its <limit>/<dynamics>.
FLAT_EFFORT = (20.0, 5.0)
FLAT_FRICTION = (0.05, 0.01)
FLAT_ARM = f"""<?xml version="1.0"?>
<robot name="flat_arm">
  <link name="base"/>
  <link name="upper">
    <inertial><origin xyz="0.15 0 0"/><mass value="2.0"/>
      <inertia ixx="0.002" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.02"/></inertial>
    <visual><origin xyz="0.15 0 0" rpy="0 1.5708 0"/>
      <geometry><cylinder radius="0.03" length="0.3"/></geometry></visual>
  </link>
  <link name="fore">
    <inertial><origin xyz="0.1 0 0"/><mass value="0.8"/>
      <inertia ixx="0.0005" ixy="0" ixz="0" iyy="0.004" iyz="0" izz="0.004"/></inertial>
    <visual><origin xyz="0.1 0 0"/><geometry><box size="0.2 0.04 0.04"/></geometry></visual>
  </link>
  <joint name="shoulder" type="revolute">
    <parent link="base"/><child link="upper"/><origin xyz="0 0 0.1"/><axis xyz="0 0 1"/>
    <limit lower="-2.5" upper="2.5" effort="{FLAT_EFFORT[0]}" velocity="5"/>
    <dynamics damping="0.2" friction="{FLAT_FRICTION[0]}"/>
  </joint>
  <joint name="elbow" type="revolute">
    <parent link="upper"/><child link="fore"/><origin xyz="0.3 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.5" upper="2.5" effort="{FLAT_EFFORT[1]}" velocity="5"/>
    <dynamics damping="0.05" friction="{FLAT_FRICTION[1]}"/>
  </joint>
</robot>
"""
PAPER_EFFORT = (45.0, 4.0)  # Section 6
DT = ["--dt", "2e-4"]  # a fast, still accurate RK4 step [s]
SERIES = ("t", "q", "v", "tau_cmd", "tau", "q_ref", "v_ref", "error", "path_parameter")
SCHEMES = ("tracking", "dahl_nielsen", "time_scaling")


def _flat_arm(folder: Path) -> Path:
    path = folder / "flat_arm.urdf"
    path.write_text(FLAT_ARM, encoding="utf-8")
    return path


@dataclass
class Run:
    code: int
    out: str
    err: str
    files: dict[str, Path]
    goal: np.ndarray
    effort: np.ndarray


def _commands(html: str) -> list[dict[str, Any]]:
    """The meshcat commands an exported page replays (msgpack in base64 data: URLs)."""
    import umsgpack

    blobs = re.findall(r'fetch\("data:application/octet-binary;base64,([A-Za-z0-9+/=]+)"\)', html)
    return [umsgpack.unpackb(base64.b64decode(b)) for b in blobs]


def _arm_groups(html: str) -> dict[str, set[str]]:
    """scene group (one per arm) -> its parts (robot, goal, disc, label) in the page: the arms
    are the children of the one object at /meshcat/arms, their labels those at /meshcat/labels
    (nodes named ``<arm>__<part>``)."""
    groups: dict[str, set[str]] = {}
    for c in _commands(html):
        if c["type"] != "set_object" or c["path"] not in ("/meshcat/arms", "/meshcat/labels"):
            continue
        for node in c["object"]["object"].get("children", []):
            if "__" in node["name"]:  # a label
                arm, part = node["name"].split("__", 1)
                groups.setdefault(arm, set()).add(part)
                continue
            groups.setdefault(node["name"], set())
            for child in node.get("children", []):
                groups[node["name"]].add(child["name"].split("__", 1)[1])
    return groups


# ---- robots ---------------------------------------------------------------------------------
def test_robots_lists_the_project_and_example_robot_data_arms() -> None:
    """'timescale robots' lists two_link_direct_drive (robots/, 2 joints) and ur5
    (example-robot-data, 6 joints), one per line with its joint count."""
    code, out, err = _call(["robots"])
    assert code == 0 and "Traceback" not in err
    rows = {line.split()[0]: line.split()[1] for line in out.splitlines()[1:] if line.strip()}
    assert rows["two_link_direct_drive"] == "2"
    assert rows["ur5"] == "6"
    code, out, _ = _call(["robots", "-v", "ur5"])
    joints = re.findall(r"^\s+q(\d)\s+(\S+)\s", out, re.M)  # the --goal order, numbered
    assert [int(k) for k, _ in joints] == list(range(1, 7))
    assert joints[0][1] == "shoulder_pan_joint" and joints[-1][1] == "wrist_3_joint"


# ---- run: one run per robot, every output file ------------------------------------------------
RUNS = {
    "name": (
        ["two_link_direct_drive", "--goal", "pi/4,pi/4"] + ["--model", "diagonal+gravity"],
        (math.pi / 4, math.pi / 4),
        PAPER_EFFORT,
    ),
    "urdf": (["{flat_arm}", "--goal", "1.0,-0.8"], (1.0, -0.8), FLAT_EFFORT),
}


@pytest.fixture(scope="module", params=sorted(RUNS))
def run_all_outputs(
    request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory
) -> Run:
    """'timescale run ROBOT --goal ... --json --npz --csv --plot --html' once per robot."""
    folder = tmp_path_factory.mktemp(f"run_{request.param}")
    args, goal, effort = RUNS[request.param]
    args = [a.replace("{flat_arm}", str(_flat_arm(folder))) for a in args]
    files = {k: folder / f"out.{k}" for k in ("json", "npz", "csv", "html")}
    files["plot"] = folder / "out.png"
    outputs = [x for k, p in files.items() for x in (f"--{k}", str(p))]
    code, out, err = _call(["run", *args, *DT, *outputs])
    return Run(code, out, err, files, np.array(goal), np.array(effort))


def test_run_prints_the_summary_and_the_files(run_all_outputs: Run) -> None:
    """Exit 0, no error output; the summary has the plan times and a time_scaling row with its
    peak error; every file is reported as written."""
    r = run_all_outputs
    assert r.code == 0, r.err
    assert r.err == ""  # not a terminal: no progress bar either
    assert re.search(r"plan: t_s = 0\.\d+ s, t_f = 0\.\d+ s", r.out)
    assert re.search(r"^time_scaling\s+\d\.\d+", r.out, re.M)
    for path in r.files.values():
        assert f"wrote {path}" in r.out
    assert f"open {r.files['html'].resolve().as_uri()}" in r.out


def test_run_says_where_the_friction_speed_lowered_the_plan(run_all_outputs: Run) -> None:
    """The summary names every joint whose planned velocity limit is below the task's (the
    derived friction speed), with both values as the JSON holds them, and no line where none
    is: the paper's arm (b = 2.288, 0.175 N m s/rad) has both joints lowered below 10 rad/s."""
    r = run_all_outputs
    doc = json.loads(r.files["json"].read_text())
    own, planned = np.array(doc["velocity_max"]), np.array(doc["plan_velocity_max"])
    lowered = [i for i in range(own.size) if planned[i] < own[i]]
    line = [x for x in r.out.splitlines() if "velocity limits lowered" in x]
    if not lowered:
        assert line == []
        return
    assert len(line) == 1
    for i in lowered:
        assert f"{doc['joints'][i]} {planned[i]:.4g} (limit {own[i]:.4g})" in line[0]
    if doc["robot"] == "two_link_direct_drive":
        assert lowered == [0, 1] and np.all(planned < 10.0)


def test_time_scaling_torques_stay_within_the_urdf_limits(run_all_outputs: Run) -> None:
    """Time scaling (eqs. 28-35) keeps the applied torque inside the URDF's <limit effort> on
    every joint at every sample, and the commanded one too wherever its c̈ interval (31)–(32)
    is not empty. On the paper's arm the defaults' plan rides the arm's own limits (both rows,
    t_f = the optimum's 0.572 s), and the interval is empty over the last ~57 ms of braking,
    where joint 2's feedback against the coupling the diagonal model leaves out needs more
    than its 4 N m (the command there up to 58.7 N m against 45 and 11.1 against 4): at most
    10 % of the run. On the nominal rows alone (``--line-rows nominal``) the plan is faster
    than the arm (0.428 s), c stretches it, and the command stays inside at every sample."""
    series = np.load(run_all_outputs.files["npz"])
    effort = run_all_outputs.effort * (1 + 1e-9)
    assert np.all(np.abs(series["time_scaling/tau"]).max(axis=0) <= effort)
    empty = series["time_scaling/empty"].astype(bool)
    commanded = np.abs(series["time_scaling/tau_cmd"])
    assert np.all(commanded[~empty] <= effort), commanded[~empty].max(axis=0)
    assert np.mean(empty) <= 0.1
    assert np.abs(series["time_scaling/tau"]).max(axis=0)[0] > 0.9 * run_all_outputs.effort[0]


def test_the_summary_names_the_line_rows_and_the_plan_says_what_it_obeys(
    run_all_outputs: Run,
) -> None:
    """The defaults plan the line on both rows: the JSON says ``line_rows`` "both" and the plan
    block's ``rows`` "both", and the printed summary says that the plan's t_f is the minimum time under both models' rows (not
    "of the nominal model m̂" alone, which it no longer is)."""
    doc = json.loads(run_all_outputs.files["json"].read_text())
    assert doc["line_rows"] == "both" and doc["plan"]["rows"] == "both"
    assert "for the nominal model m̂ and the URDF model at once" in run_all_outputs.out
    assert "under the torque rows of the nominal model m̂ and of the URDF model at once" in (
        run_all_outputs.out
    )


def test_time_scaling_command_stays_within_the_limits_on_the_nominal_rows() -> None:
    """The paper's arm, (0, 0) → (π/4, π/4) as ``timescale run`` with ``--line-rows nominal``:
    the nominal plan is faster than the arm, time scaling stretches it through c, and its
    c̈ interval is never empty, so the commanded torque (before the actuator) stays inside
    the URDF's limits at every sample, the paper's promise."""
    from timescale.experiment import Task, run
    from timescale.model.catalogue import load_robot

    robot = load_robot("two_link_direct_drive", geometry=False)
    task = Task(robot, np.zeros(2), np.full(2, math.pi / 4), line_rows="nominal", dt=2e-4)
    res = run(task).results["time_scaling"]
    assert not np.any(res.empty)
    assert np.all(res.tau_cmd <= robot.torque_max * (1 + 1e-9))
    assert np.all(res.tau_cmd >= robot.torque_min * (1 + 1e-9))


def test_arm_reaches_the_goal_band(run_all_outputs: Run) -> None:
    """The simulated arm ends, and stays over the last 10 % of the run, within the default goal
    band (1e-3 rad) of the goal given on the command line; the summary's time_to_goal exists."""
    series = np.load(run_all_outputs.files["npz"])
    q = series["time_scaling/q"]
    tail = q[int(0.9 * len(q)) :]
    assert np.abs(tail - run_all_outputs.goal).max() < 1e-3
    summary = json.loads(run_all_outputs.files["json"].read_text())
    ttg = summary["schemes"]["time_scaling"]["time_to_goal"]
    assert ttg is not None and summary["plan"]["t_final"] < ttg < series["time_scaling/t"][-1]


def test_flat_arm_stops_inside_the_friction_dead_band(tmp_path: Path) -> None:
    """In a horizontal plane the paper's controller (--paper-defaults: no gravity term, no
    friction compensation, bandwidth gains) leaves the arm at rest where the PD torque no longer
    beats Coulomb friction: |k_p,i e_i| <= f_C,i with f_C from the URDF's <dynamics friction>."""
    urdf, out = _flat_arm(tmp_path), tmp_path / "s.json"
    npz = tmp_path / "s.npz"
    argv = ["run", str(urdf), "--goal", "1.0,-0.8", *DT, "--paper-defaults"]
    code, _, err = _call([*argv, "--json", str(out), "--npz", str(npz)])
    assert code == 0, err
    kp = np.array(json.loads(out.read_text())["gains"]["kp"])
    series = np.load(npz)
    e = np.array([1.0, -0.8]) - series["time_scaling/q"][-1]
    assert np.abs(series["time_scaling/v"][-1]).max() < 1e-5  # at rest
    assert np.all(np.abs(kp * e) <= np.array(FLAT_FRICTION) * (1 + 1e-3)), kp * e


def test_json_parses_to_the_schema(run_all_outputs: Run) -> None:
    """--json holds the README's summary schema, in SI units and the joint order of 'joints'."""
    s = json.loads(run_all_outputs.files["json"].read_text(encoding="utf-8"))
    top = {"robot", "source", "joints", "start", "goal", "torque_min", "torque_max", "gravity"}
    top |= {"nominal_inertia", "gains", "model", "dt", "rate", "plan", "schemes", "optimum"}
    assert top <= set(s)
    assert set(s["gains"]) >= {"kp", "kv", "kpc", "kvc", "alpha"}
    plan_keys = {"s0", "sf", "a", "b", "sdd_max", "sdd_min", "t_switch", "t_final"}
    assert plan_keys | {"s_switch", "sd_switch"} <= set(s["plan"])
    assert list(s["schemes"]) == ["time_scaling"]
    block = s["schemes"]["time_scaling"]
    keys = {"peak_error", "peak_error_planned", "final_error", "time_to_goal", "goal_tol"}
    keys |= {"time_to_goal_at", "time_to_goal_ratio", "max_abs_torque", "torque_violation"}
    keys |= {"saturated_fraction", "empty_interval_fraction", "duration", "dt", "rate"}
    assert keys | {"c_min", "c_final"} <= set(block)
    assert set(block["time_to_goal_at"]) == {"0.01", "0.001", "0.0001"}
    n = len(s["joints"])
    assert n == 2 and np.allclose(s["goal"], run_all_outputs.goal)
    assert np.allclose(s["torque_max"], run_all_outputs.effort)
    assert len(block["peak_error"]) == n and s["dt"] == 2e-4
    plan = s["plan"]
    assert {"sd_max", "t_coast", "t_brake", "s_brake", "phases", "profile"} <= set(plan)
    assert {"velocity_max", "accel_max", "velocity_scale", "velocity_unlimited"} <= set(s)
    assert {"max_velocity_ratio", "max_reference_velocity_ratio", "peak_velocity"} <= set(block)
    assert math.isclose(plan["t_brake"], plan["t_switch"] + plan["t_coast"], rel_tol=1e-12)
    assert 0 < plan["t_switch"] <= plan["t_brake"] < plan["t_final"]
    assert block["max_reference_velocity_ratio"] <= 1 + 1e-9
    if plan["profile"] == "phase-plane":  # the defaults' plan under gravity and friction
        assert plan["sd_switch"] <= plan["sd_max"] * (1 + 1e-12)
        return
    # the closed form under symmetric, constant limits: the braking phase mirrors the
    # acceleration phase (eqs. 18-19), around the coast at ṡ_max if a velocity limit binds
    braking = plan["t_final"] - plan["t_brake"]
    assert math.isclose(braking, plan["t_switch"], rel_tol=1e-9)
    if plan["t_coast"] > 0:
        assert plan["sd_switch"] == plan["sd_max"]


def test_npz_has_the_arrays(run_all_outputs: Run) -> None:
    """--npz holds '<scheme>/<series>' arrays: N samples 2e-4 s apart over the run, (N, 2) joint
    arrays, c(t) for time scaling."""
    series = np.load(run_all_outputs.files["npz"])
    assert {f"time_scaling/{k}" for k in (*SERIES, "scale", "empty")} <= set(series.files)
    t = series["time_scaling/t"]
    assert t[0] == 0.0 and np.allclose(np.diff(t), 2e-4) and t[-1] >= 1.0 - 1e-9
    for k in ("q", "v", "tau_cmd", "tau", "q_ref", "v_ref", "error"):
        assert series[f"time_scaling/{k}"].shape == (len(t), 2), k
    assert np.all(series["time_scaling/scale"] > 0)


def test_csv_has_one_row_per_sample(run_all_outputs: Run) -> None:
    """--csv: a header starting 'scheme,t', one numeric row per sample whose t column equals the
    .npz time axis."""
    lines = run_all_outputs.files["csv"].read_text().splitlines()
    header = lines[0].split(",")
    assert header[:2] == ["scheme", "t"]
    rows = [line.split(",") for line in lines[1:]]
    t = np.load(run_all_outputs.files["npz"])["time_scaling/t"]
    assert len(rows) == len(t)
    assert all(len(r) == len(header) and r[0] == "time_scaling" for r in rows)
    assert np.allclose([float(r[1]) for r in rows], t)
    assert all(math.isfinite(float(x)) for x in rows[len(rows) // 2][1:])


def test_plot_is_a_png_that_decodes(run_all_outputs: Run) -> None:
    """--plot writes a PNG that decodes to a non-blank image."""
    import matplotlib.image as mpimg

    path = run_all_outputs.files["plot"]
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    img = mpimg.imread(path)
    assert img.ndim == 3 and img.shape[0] > 300 and img.shape[1] > 300
    assert float(img[..., :3].std()) > 0.05


def test_html_contains_the_animation(run_all_outputs: Run) -> None:
    """--html writes one self-contained Meshcat page: the viewer inlined, one animation, the arm
    and its magenta goal ghost in one group."""
    html = run_all_outputs.files["html"].read_text(encoding="utf-8")
    assert "MeshCat.Viewer" in html and not re.search(r"<script[^>]+src=", html)
    kinds = [c["type"] for c in _commands(html)]
    assert kinds.count("set_animation") == 1
    groups = _arm_groups(html)
    assert list(groups) == ["arm0_time_scaling"]
    assert {"robot", "goal"} <= groups["arm0_time_scaling"]


def test_run_without_outputs_only_prints(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """With no output option and no viewer, run prints the summary and creates no file."""
    urdf = _flat_arm(tmp_path)
    work = tmp_path / "cwd"
    work.mkdir()
    monkeypatch.chdir(work)
    code, out, err = _call(["run", str(urdf), "--goal", "0.5,0.5", *DT, "--no-optimum"])
    assert code == 0 and err == ""
    assert "plan: t_s" in out and re.search(r"^time_scaling\s", out, re.M)
    assert "wrote" not in out and list(work.iterdir()) == []


def test_values_may_start_with_a_minus_sign(tmp_path: Path) -> None:
    """'--goal -0.5,-pi/8 --start -0.1,0' are joint values, not unknown options; pi/8 is
    π/8 rad."""
    urdf, out = _flat_arm(tmp_path), tmp_path / "s.json"
    argv = ["run", str(urdf), "--goal", "-0.5,-pi/8", "--start", "-0.1,0", *DT, "-q"]
    code, stdout, err = _call([*argv, "--no-optimum", "--json", str(out)])
    assert code == 0 and stdout == "" and err == ""
    summary = json.loads(out.read_text())
    assert np.allclose(summary["goal"], [-0.5, -math.pi / 8])
    assert np.allclose(summary["start"], [-0.1, 0.0])


# ---- the Meshcat page of --scheme all -----------------------------------------------------------
@pytest.fixture(scope="module")
def all_schemes_page(tmp_path_factory: pytest.TempPathFactory) -> Path:
    page = tmp_path_factory.mktemp("page") / "all.html"
    argv = ["run", "two_link_direct_drive", "--goal", "pi/4,pi/4", "--scheme", "all", *DT]
    code, _, err = _call([*argv, "--no-optimum", "--quiet", "--html", str(page)])
    assert code == 0, err
    return page


def test_scheme_all_page_has_three_arms(all_schemes_page: Path) -> None:
    """--scheme all --html: three arm groups, one per scheme in the summary's order, each with
    the arm, its goal ghost, a disc and a label; the animation moves the links of each arm."""
    html = all_schemes_page.read_text(encoding="utf-8")
    groups = _arm_groups(html)
    assert list(groups) == [f"arm{i}_{s}" for i, s in enumerate(SCHEMES)]
    assert all({"robot", "goal", "disc", "label"} <= children for children in groups.values())
    anim = next(c for c in _commands(html) if c["type"] == "set_animation")
    moved = {
        t["name"].split("__", 1)[0]
        for a in anim["animations"]
        for t in a["clip"]["tracks"]
        if "__robot__" in t["name"]
    }
    assert moved == set(groups)


@needs_chromium
def test_scheme_all_page_renders_three_arms_in_chromium(
    all_schemes_page: Path, tmp_path: Path
) -> None:
    """Real headless Chromium, paused mid-motion (#t=0.25: 0.25 s into the motion, the clock
    of the page's readout):
    the red, blue and green discs/labels of tracking, dahl_nielsen, time_scaling sit in the left,
    middle and right thirds of the picture, and each third shows an orange forearm link."""
    import matplotlib.image as mpimg

    png = viz.screenshot(all_schemes_page, tmp_path / "all.png", size=(800, 600), at=0.25)
    scene = mpimg.imread(png)[130:, :, :3]  # below the legend
    thirds = np.array_split(np.arange(scene.shape[1]), 3)
    for k, scheme in enumerate(SCHEMES):
        rgb = viz.to_rgb(viz.SCHEME_COLORS[scheme])
        near = np.all(np.abs(scene - rgb) < 0.12, axis=2)
        counts = [int(near[:, cols].sum()) for cols in thirds]
        assert counts[k] > 200 and counts[k] > 5 * max(np.delete(counts, k)), (scheme, counts)
    r, g, b = scene[..., 0], scene[..., 1], scene[..., 2]
    orange = (r > 0.6) & (g > 0.3) & (g < 0.7) & (b < 0.25)  # link 2 (the ghost is magenta)
    assert all(orange[:, cols].sum() > 100 for cols in thirds)


# ---- --view ---------------------------------------------------------------------------------------
def test_view_plays_every_scheme_after_the_files_are_written(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """--view hands the live viewer all three runs side by side, labelled, with the goal for the
    ghost, and only once the requested files exist."""
    calls: list[dict[str, Any]] = []
    out = tmp_path / "s.json"

    def fake_view_live(robot: Any, tracks: Any, **kw: Any) -> None:
        calls.append({"robot": robot, "tracks": tracks, "exists": out.is_file(), **kw})

    monkeypatch.setattr(viz, "view_live", fake_view_live)
    argv = ["run", "two_link_direct_drive", "--goal", "0.5,-0.3", "--scheme", "all", *DT]
    code, _, err = _call([*argv, "--no-optimum", "--view", "--json", str(out)])
    assert code == 0, err
    (call,) = calls
    assert call["exists"] and call["labels"] == list(SCHEMES)
    assert np.allclose(call["goal"], [0.5, -0.3])
    assert call["robot"].visual_model is not None  # meshes loaded for the viewer
    assert len(call["tracks"]) == 3
    for t, q in call["tracks"]:
        assert q.shape == (len(t), 2) and t[0] == 0.0 and np.allclose(q[0], 0.0)  # from start


_CHILD = (
    "import signal, sys; signal.signal(signal.SIGINT, signal.default_int_handler); "
    "from timescale.cli import main; sys.exit(main(sys.argv[1:]))"
)


@contextlib.contextmanager
def _child(argv: list[str], cwd: Path) -> Iterator[subprocess.Popen[str]]:
    """The CLI in its own process group; whatever happens, it is killed by its id at the end.
    It runs in ``cwd`` (not the repository), so it imports the installed package as a user's
    shell would."""
    proc = subprocess.Popen(
        [sys.executable, "-c", _CHILD, *argv],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
        cwd=cwd,
    )
    try:
        yield proc
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)


def _serving(url: str) -> bool:
    try:
        with urllib.request.urlopen(url, timeout=5):
            return True
    except (urllib.error.URLError, ConnectionError, TimeoutError):
        return False


@pytest.mark.parametrize("sig", ["SIGINT", "SIGTERM"])
def test_view_loops_until_interrupted_and_stops_its_server(sig: str, tmp_path: Path) -> None:
    """--view prints the viewer URL, serves the page and keeps playing; Ctrl-C (SIGINT) or a
    plain 'kill' (SIGTERM) ends it with exit 0 and 'stopped.', no traceback, and the meshcat
    server stops answering (it is shut down, not orphaned)."""
    argv = ["run", "two_link_direct_drive", "--goal", "0.5,0.5", *DT, "--no-optimum", "--view"]
    with _child(argv, tmp_path) as proc:
        assert proc.stdout is not None
        url = None
        for line in proc.stdout:
            m = re.search(r"Meshcat viewer: (\S+)", line)
            if m:
                url = m.group(1)
                break
        assert url is not None, proc.stderr.read() if proc.stderr else ""
        assert _serving(url)
        assert proc.poll() is None  # still playing: it loops until told to stop
        proc.send_signal(getattr(signal, sig))
        out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    assert "stopped." in out and "Traceback" not in err
    assert not _serving(url)


# ---- paper ------------------------------------------------------------------------------------
def test_paper_writes_its_files_and_the_html_asked_for(tmp_path: Path) -> None:
    """paper --html FILE writes FILE as well as DIR/animation.html (the same page, three arms),
    next to the summary with the paper's t_s = 0.1868 s and t_f = 0.3737 s (eq. 36)."""
    out, page = tmp_path / "paper", tmp_path / "extra" / "page.html"
    page.parent.mkdir()
    code, stdout, err = _call(
        ["paper", "--out", str(out), "--html", str(page), *DT, "--no-optimum", "--quiet"]
    )
    assert code == 0 and stdout == "" and err == ""
    names = {p.name for p in out.iterdir()}
    assert {"summary.json", "series.npz", "series.csv", "animation.html"} <= names
    assert {f"fig{k}_" for k in range(3, 8)} <= {n[:5] for n in names if n.endswith(".png")}
    assert page.read_bytes() == (out / "animation.html").read_bytes()
    assert list(_arm_groups(page.read_text(encoding="utf-8"))) == [
        f"arm{i}_{s}" for i, s in enumerate(SCHEMES)
    ]
    plan = json.loads((out / "summary.json").read_text())["plan"]
    assert round(plan["t_switch"], 4) == 0.1868 and round(plan["t_final"], 4) == 0.3737


def test_paper_html_into_a_missing_folder_fails_before_any_work(tmp_path: Path) -> None:
    """paper --html in a folder that does not exist: exit 2, one line, and --out is not made."""
    out = tmp_path / "paper"
    code, _, err = _call(["paper", "--out", str(out), "--html", str(tmp_path / "no" / "p.html")])
    assert code == 2 and err.count("\n") == 1 and "folder" in err
    assert not out.exists()


# ---- --help -------------------------------------------------------------------------------------
#: options whose values carry a unit in their help, as '[...]'
UNITS = {
    "run": (
        "--goal --start --lock --torque-max --torque-min --nominal-inertia --kp --kv --kpc "
        "--kvc --alpha --gravity --dt --rate --duration --goal-tol"
    ).split(),
    "paper": ["--dt", "--rate"],
    "robots": [],
    "sweep": (
        "--goal --start --payload --mass-scale --friction-scale --noise-q --noise-v --rate "
        "--dt --duration --goal-tol --threshold --gravity --bandwidth"
    ).split(),
}


def _subparser(command: str) -> Any:
    parser = cli.build_parser()
    sub: Any = next(a for a in parser._actions if a.dest == "command")
    return sub.choices[command]


@pytest.mark.parametrize("command", sorted(UNITS))
def test_help_documents_every_option(command: str) -> None:
    """'timescale COMMAND --help' exits 0 and lists every option of COMMAND with a help text;
    every option that takes a value says its default (or that it is required), and the physical
    ones their unit."""
    code, out, _ = _call([command, "--help"])
    assert code == 0
    flat = re.sub(r"\s+", "", out)  # argparse wraps lines, also after hyphens
    for action in _subparser(command)._actions:
        if not action.option_strings or action.dest == "help":
            continue
        assert all(s in out for s in action.option_strings)
        text = " ".join((action.help or "").split())
        assert text and re.sub(r"\s+", "", text) in flat, action.option_strings
        takes_value = action.nargs != 0
        if takes_value and action.dest not in {"json", "npz", "csv", "plot", "html"}:
            assert "default" in text or "required" in text, action.option_strings
        if action.option_strings[0] in UNITS[command]:
            assert re.search(r"\[[^\]]+\]", text), action.option_strings


# ---- progress --------------------------------------------------------------------------------------
def test_progress_bar_only_for_long_work(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """The bar of a simulation appears only once it has run PROGRESS_DELAY; a short one draws
    nothing; off a terminal (or with --quiet) there is no progress at all."""
    now = [100.0]
    monkeypatch.setattr(cli.common.time, "perf_counter", lambda: now[0])
    show = cli.progress(True)
    assert show is not None and cli.progress(False) is None
    show("short", 0.0)
    now[0] += 0.5 * cli.PROGRESS_DELAY
    show("short", 1.0)
    assert capsys.readouterr().err == ""
    show("long", 0.0)
    now[0] += 2 * cli.PROGRESS_DELAY
    show("long", 0.5)
    show("long", 1.0)
    err = capsys.readouterr().err
    assert "long" in err and " 50%" in err and "100%" in err and err.endswith("\n")
    assert "#" * 30 in err


def test_a_closed_pipe_ends_quietly(tmp_path: Path) -> None:
    """'timescale robots | head -0': the reader is gone; exit 141 (SIGPIPE) without a traceback."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "timescale", "robots", "--all", "-v"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        cwd=tmp_path,
    )
    assert proc.stdout is not None and proc.stderr is not None
    proc.stdout.close()
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=120) == 141 and err == ""


# ---- bad input -------------------------------------------------------------------------------------
BAD = {
    "unknown_robot": (["no_such_robot", "--goal", "1"], "unknown robot 'no_such_robot'"),
    "missing_urdf": (["{tmp}/missing.urdf", "--goal", "1"], "missing.urdf'.*no such file"),
    "malformed_urdf": (["{tmp}/malformed.urdf", "--goal", "1"], "malformed XML"),
    "binary_urdf": (["{tmp}/binary.urdf", "--goal", "1"], "binary.urdf'.*not a text file"),
    "goal_missing": (["{flat}"], "--goal: give the goal"),
    "goal_too_many": (["{flat}", "--goal", "0.1,0.2,0.3"], "expected 2 values"),
    "goal_too_few": (["{flat}", "--goal", "0.1"], "expected 2 values"),
    "goal_not_a_number": (["{flat}", "--goal", "0.1,abc"], "--goal: not a number"),
    "goal_empty_value": (["{flat}", "--goal", "0.1,,0.2"], "--goal: empty value at position 2"),
    "goal_trailing_comma": (["{flat}", "--goal", "pi/2,"], "--goal: empty value at position 2"),
    "goal_missing_says_where_joints_are": (
        ["{flat}"],
        r"--goal: give the goal.*robots -v .*flat_arm\.urdf'[^(]*$",
    ),
    "html_not_html": (["{flat}", "--goal", "1,0", "--html", "{tmp}/x.txt"], r"x\.txt'.*\.html"),
    "goal_outside_limits": (["{flat}", "--goal", "3,0"], "'shoulder': outside the joint limits"),
    "start_outside_limits": (["{flat}", "--goal", "0,0", "--start", "0,-2.6"], "'elbow'"),
    "torque_zero": (["{flat}", "--goal", "1,0", "--torque-max", "20,0"], "'elbow'.*positive"),
    "torque_negative": (["{flat}", "--goal", "1,0", "--torque-max=-1"], "torque_max.*positive"),
    "dt_negative": (["{flat}", "--goal", "1,0", "--dt=-1e-4"], "--dt: must be positive"),
    "dt_not_a_number": (["{flat}", "--goal", "1,0", "--dt", "fast"], "--dt: invalid float"),
    "duration_negative": (["{flat}", "--goal", "1,0", "--duration=-1"], "--duration: must be"),
    "scheme_unknown": (["{flat}", "--goal", "1,0", "--scheme", "pid"], "scheme: expected"),
    "joint_unknown": (["{flat}", "--goal", "1", "--joints", "wrist"], "no joint named 'wrist'"),
    "kp_wrong_length": (["{flat}", "--goal", "1,0", "--kp", "1,2,3"], "expected 2 values"),
    "retarget_time_zero": (
        ["{flat}", "--goal", "1,0", "--retarget", "0:0.5,0"],
        "--retarget 1 time: must be a positive, finite time",
    ),
    "retarget_time_nan": (
        ["{flat}", "--goal", "1,0", "--retarget", "nan:0.5,0"],
        "--retarget 1 time: must be a positive, finite time",
    ),
    "retarget_time_negative": (
        ["{flat}", "--goal", "1,0", "--retarget", "-0.2:0.5,0"],
        "--retarget 1 time: must be a positive, finite time",
    ),
    "retarget_beyond_duration": (
        ["{flat}", "--goal", "1,0", "--duration", "1", "--retarget", "1.5:0.5,0"],
        "--retarget 1 time: not within the run's duration 1 s",
    ),
    "retarget_out_of_order": (
        ["{flat}", "--goal", "1,0", "--retarget", "0.4:0.5,0", "--retarget", "0.2:0,0"],
        "--retarget 2 time: retargets must come in increasing time",
    ),
    "retarget_goal_wrong_length": (
        ["{flat}", "--goal", "1,0", "--retarget", "0.2:0.5,0,0"],
        "--retarget 1 goal: expected 2 values",
    ),
    "retarget_goal_outside_limits": (
        ["{flat}", "--goal", "1,0", "--retarget", "0.2:3,0"],
        "--retarget 1 goal joint 'shoulder': outside the joint limits",
    ),
    "retarget_not_time_and_goal": (
        ["{flat}", "--goal", "1,0", "--retarget", "0.2"],
        "--retarget 1: expected T:GOAL",
    ),
    "retarget_via_outside_limits": (
        ["{flat}", "--goal", "1,0", "--retarget", "0.2:3,0;0.5,0"],
        "--retarget 1 via point 1 joint 'shoulder': outside the joint limits",
    ),
    "retarget_via_wrong_length": (
        ["{flat}", "--goal", "1,0", "--retarget", "0.2:0.5;0.5,0"],
        "--retarget 1 via point 1: expected 2 values",
    ),
    "retarget_via_empty": (
        ["{flat}", "--goal", "1,0", "--retarget", "0.2:;0.5,0"],
        "--retarget 1: via point 1 is empty",
    ),
    "retarget_goal_empty_after_via": (
        ["{flat}", "--goal", "1,0", "--retarget", "0.2:0.5,0;"],
        "--retarget 1: the goal is empty",
    ),
    "retarget_no_point_after_time": (
        ["{flat}", "--goal", "1,0", "--retarget", "0.2:"],
        "--retarget 1: expected T:GOAL or T:Q1;…;GOAL",
    ),
    "retarget_via_with_deviation_per_corner": (
        ["{flat}", "--goal", "1,0", "--via", "0.3,0.2;0.6,-0.2", "--max-deviation", "0.05,0.05"]
        + ["--retarget", "0.2:0.3,0.2;0.5,0"],
        "--max-deviation: one value per corner of the first path does not fit --retarget 1",
    ),
    "speed_factor_not_time_and_factor": (
        ["{flat}", "--goal", "1,0", "--speed-factor", "0.2"],
        "--speed-factor 1: expected T:F",
    ),
    "speed_factor_above_one": (
        ["{flat}", "--goal", "1,0", "--speed-factor", "0.2:1.5"],
        r"--speed-factor 1 factor: must be in \[0, 1\]",
    ),
    "speed_factor_negative": (
        ["{flat}", "--goal", "1,0", "--speed-factor", "0.2:-0.1"],
        r"--speed-factor 1 factor: must be in \[0, 1\]",
    ),
    "speed_factor_nan": (
        ["{flat}", "--goal", "1,0", "--speed-factor", "0.2:nan"],
        r"--speed-factor 1 factor: must be in \[0, 1\]",
    ),
    "speed_factor_time_negative": (
        ["{flat}", "--goal", "1,0", "--speed-factor", "-0.1:0.5"],
        "--speed-factor 1 time: must be a finite time ≥ 0",
    ),
    "speed_factor_beyond_duration": (
        ["{flat}", "--goal", "1,0", "--duration", "1", "--speed-factor", "1:0.5"],
        "--speed-factor 1 time: not within the run's duration 1 s",
    ),
    "speed_factor_out_of_order": (
        ["{flat}", "--goal", "1,0", "--speed-factor", "0.4:0", "--speed-factor", "0.2:1"],
        "--speed-factor 2 time: changes must come in increasing time",
    ),
    "speed_factor_ends_paused": (
        ["{flat}", "--goal", "1,0", "--speed-factor", "0.2:0"],
        "--speed-factor 1 factor: the run would end paused and never arrive",
    ),
    "speed_factor_with_dahl_nielsen": (
        ["{flat}", "--goal", "1,0", "--scheme", "all", "--speed-factor", "0.2:0.5"],
        "scheme: a --speed-factor warps the plan's clock, and Dahl–Nielsen",
    ),
    "speed_factor_after_the_plan": (
        ["{flat}", "--goal", "1,0", "--duration", "20", "--speed-factor", "15:0.5"],
        "speed factor 1 time: the plan has ended by then",
    ),
    "retarget_while_paused": (
        ["{flat}", "--goal", "1,0", "--speed-factor", "0.1:0", "--retarget", "0.3:0.5,0"]
        + ["--speed-factor", "0.5:1"],
        "retarget 1 time: the --speed-factor is 0 then",
    ),
    "retarget_before_f_is_back": (
        ["{flat}", "--goal", "1,0", "--speed-factor", "0.1:0.5", "--speed-factor", "0.3:1"]
        + ["--retarget", "0.3001:0.5,0"],
        "retarget 1 time: the speed factor is 0.5.* on its way back to 1",
    ),
}
OUTPUTS = ("json", "npz", "csv", "plot", "html")


def _out_name(kind: str) -> str:
    """s.json, s.npz, ...; the figure as s.png (its format follows the extension)."""
    return "s.png" if kind == "plot" else f"s.{kind}"


BAD.update(
    {
        f"{kind}_in_missing_folder": (
            ["{flat}", "--goal", "1,0", f"--{kind}", "{tmp}/no/such/folder/out"],
            "folder .*folder' does not exist",
        )
        for kind in OUTPUTS
    }
)


def _inputs(folder: Path) -> dict[str, str]:
    (folder / "malformed.urdf").write_text(FLAT_ARM[: len(FLAT_ARM) // 2])
    (folder / "binary.urdf").write_bytes(bytes(range(256)) * 4)
    return {"{tmp}": str(folder), "{flat}": str(_flat_arm(folder))}


def _check_one_line_error(code: int, out: str, err: str, match: str) -> str:
    assert code == 2, (out, err)
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    assert lines[0].startswith("timescale: error: ") and "Traceback" not in err + out
    assert re.search(match, lines[0]), lines[0]
    return lines[0]


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_input_exits_2_with_one_line_and_no_file(
    case: str, tmp_path: Path, capfd: pytest.CaptureFixture[str]
) -> None:
    """Bad input: exit 2, exactly one 'timescale: error: ...' line on stderr (captured at the file
    descriptor, so urdfdom's C++ messages would count) naming the problem, no traceback, and none
    of the five requested output files (nor a temporary one) in the output folder."""
    inputs = tmp_path / "in"
    inputs.mkdir()
    subst = _inputs(inputs)
    args, match = BAD[case]
    argv = []
    for a in args:
        for key, value in subst.items():
            a = a.replace(key, value)
        argv.append(a)
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    outputs = [x for k in OUTPUTS for x in (f"--{k}", str(out_dir / _out_name(k)))]
    # a bad output path given later on the line overrides the good one of the same kind
    try:
        code = main(["run", *outputs, *argv, "--no-optimum"])
    except SystemExit as exc:  # argparse's own checks (e.g. --dt fast)
        code = int(exc.code or 0)
    captured = capfd.readouterr()
    _check_one_line_error(code, captured.out, captured.err, match)
    assert list(out_dir.iterdir()) == []


def test_a_step_too_large_for_the_gains_is_refused_and_writes_no_file(tmp_path: Path) -> None:
    """Gains far too stiff for the step would make RK4 blow up: the run is refused before it
    starts (the loop's fastest mode against RK4's stability limit, experiment.check_step),
    with a one-line message giving the largest safe dt, and the folder stays empty although
    all five outputs were asked for."""
    urdf = _flat_arm(tmp_path)
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    outputs = [x for k in OUTPUTS for x in (f"--{k}", str(out_dir / _out_name(k)))]
    argv = ["run", str(urdf), "--goal", "1,0", "--dt", "0.05", "--kp", "1e8", "--kv", "1e8"]
    code, out, err = _call([*argv, "--scheme", "all", *outputs])
    line = _check_one_line_error(code, out, err, r"dt: too large for this arm and gains")
    assert "RK4 needs dt <=" in line
    assert list(out_dir.iterdir()) == []


@pytest.mark.parametrize("failure", [viz.MeshcatServerError("no server"), KeyboardInterrupt()])
def test_a_failed_html_export_keeps_the_files_already_written(
    failure: BaseException, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The HTML page is written last; if it fails (the meshcat server does not start) or the user
    presses Ctrl-C while it is exported, the JSON/NPZ/CSV/PNG written just before are kept,
    whole (the JSON parses), and named: 'wrote FILE' each, and the one error line (or the
    interruption's note) lists them. No page and no temporary file is left."""

    def broken(*args: Any, **kwargs: Any) -> Path:
        raise failure

    monkeypatch.setattr(viz, "record_html", broken)
    urdf = _flat_arm(tmp_path)
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    outputs = [x for k in OUTPUTS for x in (f"--{k}", str(out_dir / _out_name(k)))]
    code, out, err = _call(["run", str(urdf), "--goal", "1,0", *DT, "--no-optimum", *outputs])
    kept = [out_dir / _out_name(k) for k in OUTPUTS if k != "html"]
    if isinstance(failure, KeyboardInterrupt):
        assert code == 130
        assert err.splitlines()[-1] == "timescale: interrupted"
        assert all(str(p) in err.splitlines()[0] for p in kept), err
    else:
        line = _check_one_line_error(code, out, err, r"cannot write '.*s\.html': no server")
        assert all(str(p) in line.split("written and kept:")[1] for p in kept), line
    assert sorted(out_dir.iterdir()) == sorted(kept)
    for p in kept:
        assert f"wrote {p}" in out
    assert json.loads((out_dir / "s.json").read_text())["joints"] == ["shoulder", "elbow"]


def test_an_output_that_cannot_be_created_fails_before_any_work(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """/proc takes no new file although os.access says its folder is writable (for root): the
    run stops before it plans or simulates (experiment.run is never called), with one line
    naming the file, and the other outputs asked for are not created either."""
    if not Path("/proc/self").is_dir():
        pytest.skip("needs Linux's /proc")
    import timescale.experiment as experiment

    def never(*args: Any, **kwargs: Any) -> Any:
        raise AssertionError("the run started although an output cannot be written")

    monkeypatch.setattr(experiment, "run", never)
    urdf = _flat_arm(tmp_path)
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    argv = ["run", str(urdf), "--goal", "1,0", "--json", str(out_dir / "a.json")]
    argv += ["--plot", str(out_dir / "a.png"), "--html", "/proc/x.html"]
    code, out, err = _call(argv)
    _check_one_line_error(code, out, err, r"cannot write '/proc/x\.html': cannot create it")
    assert out == "" and list(out_dir.iterdir()) == []


# ---- trajectories out (issue 22 item 5) and the step note ------------------------------------
def test_trajectory_file_is_a_joint_trajectory_per_scheme(tmp_path: Path) -> None:
    """--trajectory FILE.json: per scheme the planned and the executed joint trajectory in ROS
    JointTrajectory shape, sampled at --trajectory-rate over the run, t_f of the plan inside;
    the executed reference ends at the goal, its effort within the paper's ±45, ±4 N m."""
    path = tmp_path / "traj.json"
    code, out, err = _call(
        ["run", "paper", "--scheme", "time_scaling", "--trajectory", str(path)]
        + ["--trajectory-rate", "50"]
    )
    assert code == 0, err
    doc = json.loads(path.read_text())
    assert doc["rate"] == 50.0
    planned = doc["planned"]["time_scaling"]
    executed = doc["executed"]["time_scaling"]
    assert planned["joint_names"] == ["joint1", "joint2"]
    assert len(planned["points"]) == len(executed["points"]) == 51  # 1 s at 50 Hz, both ends
    last = executed["points"][-1]
    assert last["time_from_start"] == {"sec": 1, "nanosec": 0}
    np.testing.assert_allclose(last["positions"], [math.pi / 4] * 2, atol=2e-3)
    effort = np.array([p["effort"] for p in executed["points"]])
    assert np.all(np.abs(effort) <= np.array(PAPER_EFFORT) + 1e-9)
    assert set(planned["points"][0]) == {
        "positions",
        "velocities",
        "accelerations",
        "effort",
        "time_from_start",
    }


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--trajectory", "x.txt"], "expected a .json or .csv"),
        (["--trajectory", "x.json", "--trajectory-rate", "0"], "--trajectory-rate"),
    ],
)
def test_bad_trajectory_options_fail_before_any_work(
    args: list[str], needle: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from timescale import experiment

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(experiment, "run", lambda *a, **k: pytest.fail("ran"))
    code, out, err = _call(["run", "paper", *args])
    assert code == 2 and needle in err and len(err.strip().splitlines()) == 1
    assert not list(tmp_path.iterdir())


def test_a_coarse_step_gets_a_note(tmp_path: Path) -> None:
    """The paper's arm capped at 0.2 rad/s: its reference reaches the cap in 0.2/22.5 = 8.9 ms,
    so --dt 5e-4 s (18 steps) is noted as coarse (dt ≤ 4.4e-4 s resolves it)."""
    code, out, err = _call(
        ["run", "paper", "--scheme", "tracking", "--velocity-max", "0.2", "--dt", "5e-4"]
        + ["--duration", "6"]
    )
    assert code == 0, err
    notes = [line for line in out.splitlines() if line.startswith("note: dt = 0.0005 s")]
    assert len(notes) == 1 and "dt ≤ 0.000444 s" in notes[0]


# ---- a run along a blended path through waypoints -------------------------------------------
#: the UR5 from a start through two via points to a goal, each corner blended (δ = 0.1 rad)
UR5_WAYPOINTS = np.array(
    [
        [0.0, -1.2, 1.0, -1.0, -1.5, 0.0],
        [0.2, -1.35, 1.15, -1.1, -1.5, 0.1],
        [0.4, -1.25, 1.0, -0.9, -1.4, 0.05],
        [0.5, -1.4, 1.05, -0.8, -1.3, -0.1],
    ]
)


def _q(q: np.ndarray) -> str:
    return ",".join(f"{x:g}" for x in q)


@pytest.fixture(scope="module")
def via_run(tmp_path_factory: pytest.TempPathFactory) -> Run:
    """'timescale run ur5 --start Q0 --via "Q1;Q2" --goal Q3 --scheme tracking,time_scaling'
    with --json, --npz, --plot and --html."""
    folder = tmp_path_factory.mktemp("via")
    files = {k: folder / f"out.{k}" for k in ("json", "npz", "html")}
    files["plot"] = folder / "out.png"
    outputs = [x for k, p in files.items() for x in (f"--{k}", str(p))]
    via = ";".join(_q(q) for q in UR5_WAYPOINTS[1:-1])
    argv = ["run", "ur5", "--start", _q(UR5_WAYPOINTS[0]), "--via", via]
    argv += ["--goal", _q(UR5_WAYPOINTS[-1]), "--scheme", "tracking,time_scaling"]
    code, out, err = _call([*argv, *outputs])
    return Run(code, out, err, files, UR5_WAYPOINTS[-1], np.zeros(6))


def test_run_along_a_blend_summarises_the_path(via_run: Run) -> None:
    """The summary of a UR5 run with --via: the path's kind and its two corners within 0.1
    rad; per scheme max_path_deviation equal to the largest distance of the saved states from
    the same blend built from the public face (every state through closest, and a dense grid at
    the farthest state); tracking's reference passes the waypoints when the nominal plan's
    exact inverse time_at says (to a sample; the goal at t_f); the optimum's waypoint times
    run from 0 to its duration, which time_to_goal_ratio divides by; the printout has a path
    line per scheme."""
    from timescale import BlendedPath
    from timescale.experiment import Task, setup
    from timescale.model.catalogue import load_robot

    r = via_run
    assert r.code == 0, r.err
    doc = json.loads(r.files["json"].read_text())
    assert doc["path"]["kind"] == "blend"
    corners = doc["path"]["corners"]
    assert [c["waypoint"] for c in corners] == [2, 3]
    assert all(0 < c["deviation"] <= 0.1 + 1e-12 and not c["stop"] for c in corners)
    path = BlendedPath.through(UR5_WAYPOINTS, 0.1)
    series = np.load(r.files["npz"])
    grid = path(np.linspace(path.s0, path.sf, 200_001))
    for scheme in ("tracking", "time_scaling"):
        block = doc["schemes"][scheme]
        q = series[f"{scheme}/q"]
        d = np.concatenate([path.closest(q[j : j + 2000])[1] for j in range(0, len(q), 2000)])
        assert block["max_path_deviation"] == pytest.approx(float(d.max()), rel=1e-12)
        far = q[int(np.argmax(d))]
        brute = float(np.min(np.linalg.norm(grid - far, axis=1)))
        assert block["max_path_deviation"] == pytest.approx(brute, abs=path.length / 2e5)
        assert 1e-4 < block["max_path_deviation"] < 0.1  # it does stray, and not far
        assert re.search(rf"^{scheme} +max \|q − path\| ", r.out, re.M)
    robot = load_robot("ur5", geometry=False)
    task = Task(robot, UR5_WAYPOINTS[0], UR5_WAYPOINTS[-1], via=UR5_WAYPOINTS[1:-1])
    plan = setup(task).plan
    dt = float(np.diff(series["tracking/t"][:2])[0])
    planned = plan.time_at(path.corner_s)
    got = np.array(doc["schemes"]["tracking"]["waypoint_times"], dtype=float)
    assert got[0] == 0.0 and np.allclose(got[1:-1], planned[1:-1], atol=dt)
    assert planned[-1] <= got[-1] <= planned[-1] + dt and planned[-1] == pytest.approx(
        doc["plan"]["t_final"]
    )
    opt = doc["optimum"]
    times = np.array(opt["waypoint_times"])
    assert times[0] == 0.0 and times[-1] == pytest.approx(opt["duration"], rel=1e-12)
    assert np.all(np.diff(times) > 0)
    for block in doc["schemes"].values():
        assert block["time_to_goal_ratio"] == pytest.approx(block["time_to_goal"] / opt["duration"])


def test_run_along_a_blend_draws_the_waypoints(via_run: Run) -> None:
    """--plot and --html of the --via run: the figure is written, and each arm of the page has
    a ghost at each of the two via waypoints, the tool's path, the waypoint dots and its
    executed trace."""
    r = via_run
    assert r.code == 0, r.err
    assert r.files["plot"].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    groups = _arm_groups(r.files["html"].read_text(encoding="utf-8"))
    assert list(groups) == ["arm0_tracking", "arm1_time_scaling"]
    for parts in groups.values():
        assert {"robot", "goal", "via2", "via3", "path", "waypoints", "trace"} <= parts
