"""The examples (``examples/*.py``): each imports only the public face (``from timescale import
…``, the names of ``timescale.__all__``) and each runs, here or in the test named in
:data:`RUN_ELSEWHERE`, and prints or writes what its docstring says.

- realtime_loop.py drives the sampled controller against its own stand-in arm (RK4 on
  Pinocchio's ABA, not the library's plant): with the arrival option the arm ends within the
  loop's goal tolerance of the goal, at rest;
- viewer_media.py renders its two pictures in headless Chromium at the sizes it names, with
  the schemes' colours and the goal ghost's magenta on them;
- page_sizes.py prints, for one arm, the size of the page it wrote (checked against the file);
- mujoco_loop.py drives the loop controller in MuJoCo's own loop and on the Pinocchio plant,
  at the fixed and at a jittered period, with a pause and with a retarget in the middle: on
  UR5 every run arrives, the jittered ones with the peak error within 10 % of the fixed run's,
  MuJoCo's within 0.1 % of Pinocchio's, the paused ones later by the pause (within 30 ms) and
  at rest at its end, the retargeted ones at the new goal without a jump in the reference and
  as ``run --retarget`` does, and the fixed Pinocchio loop gives what ``timescale.run`` gives
  for the same task at 1 kHz;
- pick_and_place.py plans the Panda through five waypoints: each path's time optimum agrees
  with toppra on the same path within 0.5 %, each blended corner within its max_deviation.
"""

from __future__ import annotations

import ast
import dataclasses
import re
import runpy
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest

import timescale

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
TESTS = Path(__file__).resolve().parent

#: examples run by another test file (which names the example's path)
RUN_ELSEWHERE = {"paper_section6.py": "test_paper.py"}
#: examples run by this file
RUN_HERE = {
    "realtime_loop.py",
    "viewer_media.py",
    "page_sizes.py",
    "mujoco_loop.py",
    "pick_and_place.py",
}

needs_chromium = pytest.mark.skipif(
    shutil.which("chromium") is None and not Path("/usr/bin/chromium").exists(),
    reason="Chromium is not installed (bash .ci/browser.sh)",
)


def _timescale_imports(tree: ast.Module) -> list[tuple[str, list[str], bool]]:
    """(module, names, fallback) of every ``timescale`` import of a parsed file, at any depth;
    ``fallback``: inside an ``except ImportError:`` handler (an older checkout's spelling)."""
    found: list[tuple[str, list[str], bool]] = []

    def visit(node: ast.AST, fallback: bool) -> None:
        if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("timescale"):
            found.append((node.module or "", [a.name for a in node.names], fallback))
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.name.startswith("timescale"):
                    found.append((a.name, [], fallback))
        for child in ast.iter_child_nodes(node):
            inside = fallback or (
                isinstance(node, ast.ExceptHandler)
                and isinstance(node.type, ast.Name)
                and node.type.id == "ImportError"
            )
            visit(child, inside)

    visit(tree, False)
    return found


def test_import_checker_sees_deep_imports() -> None:
    """The checker itself: a deep ``from timescale.x import y`` and ``import timescale.x`` are
    seen (with their names), at module level and inside functions; the ``except ImportError``
    fallback is marked as one."""
    tree = ast.parse(
        "import timescale.cli\n"
        "from timescale import run\n"
        "def f():\n"
        "    from timescale.model.catalogue import load_robot\n"
        "    try:\n"
        "        from timescale import screenshot\n"
        "    except ImportError:\n"
        "        from timescale.show.viz import screenshot\n"
    )
    assert _timescale_imports(tree) == [
        ("timescale.cli", [], False),
        ("timescale", ["run"], False),
        ("timescale.model.catalogue", ["load_robot"], False),
        ("timescale", ["screenshot"], False),
        ("timescale.show.viz", ["screenshot"], True),
    ]


@pytest.mark.parametrize("path", sorted(EXAMPLES.glob("*.py")), ids=lambda p: p.name)
def test_example_imports_only_the_public_face(path: Path) -> None:
    """Every timescale import of the example is ``from timescale import <names of __all__>``
    (a fallback for an older checkout, inside ``except ImportError:``, aside)."""
    imports = _timescale_imports(ast.parse(path.read_text(encoding="utf-8")))
    assert imports, f"{path.name} does not use timescale"
    deep = [m for m, _, fallback in imports if m != "timescale" and not fallback]
    assert deep == [], f"{path.name} imports below the public face: {deep}"
    names = {n for m, ns, fallback in imports if m == "timescale" for n in ns}
    assert names <= set(timescale.__all__), names - set(timescale.__all__)


def test_every_example_is_run_by_a_test() -> None:
    """Each file of examples/ is run here or by the test file that names it."""
    assert {p.name for p in EXAMPLES.glob("*.py")} == RUN_HERE | set(RUN_ELSEWHERE)
    for example, test_file in RUN_ELSEWHERE.items():
        assert example in (TESTS / test_file).read_text(encoding="utf-8"), (example, test_file)


def _run_main(
    name: str, argv: list[str], monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture
) -> str:
    """Run examples/``name`` as ``python examples/name argv…`` would, in this process; its
    printed output."""
    path = EXAMPLES / name
    monkeypatch.setattr(sys, "argv", [str(path), *argv])
    with pytest.raises(SystemExit) as done:
        runpy.run_path(str(path), run_name="__main__")
        raise SystemExit(0)  # a main() that returns instead of exiting
    assert done.value.code in (0, None), capsys.readouterr().err
    return capsys.readouterr().out


def test_realtime_loop_brings_its_arm_to_the_goal(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture
) -> None:
    """``realtime_loop.py --model full --arrival --no-pace`` on the paper's arm at 1 kHz: its
    stand-in arm (its own RK4 on ABA) is within the 1e-4 rad goal tolerance and at rest after
    the plan's t_f, and ends within that tolerance of the goal; no deadline is counted when the
    loop is not paced."""
    out = _run_main(
        "realtime_loop.py", ["--model", "full", "--arrival", "--no-pace"], monkeypatch, capsys
    )
    t_f = float(re.search(r"plan t_f = ([0-9.]+) s", out).group(1))  # type: ignore[union-attr]
    done = re.search(r"at rest\) at t = ([0-9.]+) s", out)
    assert done is not None, out
    assert float(done.group(1)) >= t_f
    assert "deadline misses: 0" in out
    final = float(re.search(r"final distance to the goal: (\S+) rad", out).group(1))  # type: ignore[union-attr]
    assert final <= 1e-4


def test_mujoco_loop_arrives_in_every_loop(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture
) -> None:
    """``mujoco_loop.py`` (UR5, 1.2 s, headless): eight rows — Pinocchio and MuJoCo, fixed,
    ±20 % / 1 % missed, paused (f* = 0 from 0.2 to 0.6 s) and retargeted (a new goal at
    0.25 s) — each "arrived" with the same
    verdict as its fixed-period run, the jittered peak error within 10 % of it, the MuJoCo
    loop's within 0.1 % of the Pinocchio loop's and its time to goal within 1 ms; the jittered
    loops saw a missed tick (a period over 1.6 ms); a paused loop arrives later than its fixed
    run by the 400 ms pause to within 30 ms, the arm at rest (< 0.02 rad/s) at the pause's end,
    MuJoCo's and Pinocchio's paused runs within 1 ms of each other. The fixed Pinocchio loop's time to goal and peak error are those of
    ``timescale.run`` on the same task at 1 kHz (the simulator driving SampledController), to
    the printed digits. A retargeted loop's reference goes on without a jump (≤ 1e-9), its arm
    ends at the new goal (within the band, the final distance printed), MuJoCo's and
    Pinocchio's within 1 ms of each other, and both within 3 ms (peak error within 1 %) of
    ``timescale run --retarget 0.25:GOAL`` at 1 kHz (experiment.run_retargeted: the simulator
    in segments, the plan from the reference at the 0.25 s sample, where the loop's starts at
    its last update, 0.249 s)."""
    pytest.importorskip("mujoco")
    from timescale import Task, run, standard_cases

    out = _run_main("mujoco_loop.py", [], monkeypatch, capsys)
    rows = {}
    for line in out.splitlines():
        m = re.match(
            r"(\w+, \w+)\s+(\d+)\s+([0-9.]+)ms\s+(\w+)\s+(\S+)\s+(\S+)\s+(\S+)\s+(.*)$", line
        )
        if m:
            rows[m.group(1)] = m.groups()
    assert set(rows) == {
        "pinocchio, fixed",
        "pinocchio, jittered",
        "mujoco, fixed",
        "mujoco, jittered",
        "pinocchio, paused",
        "mujoco, paused",
        "pinocchio, retargeted",
        "mujoco, retargeted",
    }, out
    t_goal = {k: float(r[4]) for k, r in rows.items()}
    peak = {k: float(r[5]) for k, r in rows.items()}
    assert all(r[3] == "arrived" for r in rows.values()), out
    for plant in ("pinocchio", "mujoco"):
        assert float(rows[f"{plant}, fixed"][2]) == pytest.approx(1.0)
        assert float(rows[f"{plant}, jittered"][2]) > 1.6  # a missed tick
        assert abs(peak[f"{plant}, jittered"] / peak[f"{plant}, fixed"] - 1) <= 0.10
        assert "same verdict" in rows[f"{plant}, jittered"][7]
    assert abs(peak["mujoco, fixed"] / peak["pinocchio, fixed"] - 1) <= 1e-3
    for plant in ("pinocchio", "mujoco"):
        late = t_goal[f"{plant}, paused"] - t_goal[f"{plant}, fixed"]
        assert abs(late - 0.4) <= 0.03 and "same verdict" in rows[f"{plant}, paused"][7]
        m = re.search(rf"^{plant}, paused: .* pause's last 0.1 s (\S+) rad/s$", out, re.M)
        assert m and float(m.group(1)) < 0.02, out
    assert abs(t_goal["mujoco, paused"] - t_goal["pinocchio, paused"]) <= 1e-3
    assert abs(t_goal["mujoco, fixed"] - t_goal["pinocchio, fixed"]) <= 1e-3
    case = next(c for c in standard_cases() if c.name == "ur5")
    task = Task(case.robot(), case.start, case.goal, rate=1000.0, duration=1.2)
    ref = run(task).summary["schemes"]["time_scaling"]
    assert t_goal["pinocchio, fixed"] == pytest.approx(ref["time_to_goal"], abs=1e-4)
    assert peak["pinocchio, fixed"] == pytest.approx(max(ref["peak_error"]), rel=1e-3)
    from timescale.experiment import Retarget, run_retargeted

    from_at = {}
    for plant in ("pinocchio", "mujoco"):
        row = rows[f"{plant}, retargeted"]
        assert "same verdict" in row[7] and float(row[6]) <= task.goal_tol
        m = re.search(
            rf"^{plant}, retargeted: at (\S+) s to .* jump there (\S+) rad, (\S+) rad/s$", out, re.M
        )
        assert m and float(m.group(2)) <= 1e-9 and float(m.group(3)) <= 1e-9, out
        from_at[plant] = float(m.group(1))
    new_goal = np.array(runpy.run_path(str(EXAMPLES / "mujoco_loop.py"))["NEW_GOALS"]["ur5"])
    longer = dataclasses.replace(task, duration=1.6)
    cli = run_retargeted(longer, [Retarget(0.25, new_goal)]).summary["schemes"]["time_scaling"]
    assert abs(t_goal["mujoco, retargeted"] - t_goal["pinocchio, retargeted"]) <= 1e-3
    # 3 ms: the loop re-plans from its reference 1 ms earlier, and the lead-in, sized by the
    # plan's own deceleration (0.7030 s against 0.7050 s; 0.6980 against 0.6990 before it)
    assert t_goal["pinocchio, retargeted"] == pytest.approx(cli["time_to_goal"], abs=3e-3)
    assert peak["pinocchio, retargeted"] == pytest.approx(max(cli["peak_error"]), rel=1e-2)
    assert from_at["pinocchio"] == pytest.approx(0.249, abs=1e-6)


def _pixels(png: Path) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.open(png).convert("RGB"), dtype=int)


def _colour_share(png: Path, rgb: tuple[int, int, int], tol: int = 40) -> float:
    """The share of the picture's pixels within ``tol`` (per channel) of ``rgb``."""
    return float(np.mean(np.all(np.abs(_pixels(png) - np.array(rgb)) <= tol, axis=-1)))


def _magenta_share(png: Path) -> float:
    """The share of magenta pixels (red and blue both 40 above green), whatever their shade:
    the goal ghost is translucent magenta over the scene."""
    r, g, b = np.moveaxis(_pixels(png), -1, 0)
    return float(np.mean((r > g + 40) & (b > g + 40)))


@needs_chromium
def test_viewer_media_renders_its_two_pictures(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture
) -> None:
    """``viewer_media.py OUT``: ur5_viewer.png (1024 x 768) with the magenta goal ghost on it,
    paper_animation.png (1000 x 700) with the three schemes' label colours (matplotlib's
    tab:red, tab:blue, tab:green) on it."""
    from PIL import Image

    out = _run_main("viewer_media.py", [str(tmp_path)], monkeypatch, capsys)
    ur5, paper = tmp_path / "ur5_viewer.png", tmp_path / "paper_animation.png"
    assert str(ur5) in out and str(paper) in out
    assert Image.open(ur5).size == (1024, 768)
    assert Image.open(paper).size == (1000, 700)
    assert _magenta_share(ur5) > 0.01  # the ghost
    for rgb in ((214, 39, 40), (31, 119, 180), (44, 160, 44)):
        assert _colour_share(paper, rgb) > 0.002, rgb


@needs_chromium
def test_page_sizes_prints_the_size_of_the_page_it_wrote(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture
) -> None:
    """``page_sizes.py two_link_direct_drive --keep DIR``: one row for the arm whose MB column
    is the written page's size (to its printed 0.1 MB), with both render times (no timeout)."""
    out = _run_main(
        "page_sizes.py",
        ["two_link_direct_drive", "--timeout", "300", "--keep", str(tmp_path)],
        monkeypatch,
        capsys,
    )
    row = next(line for line in out.splitlines() if line.startswith("two_link_direct_drive"))
    numbers = [float(x) for x in row.split("|")[1].split()]
    assert len(numbers) == 5, row  # MB, write, paused, playing, cpu
    page = tmp_path / "after" / "two_link_direct_drive.html"
    assert numbers[0] == pytest.approx(page.stat().st_size / 1e6, abs=0.051)
    assert all(x > 0 for x in numbers[1:])
    for key in ("paused", "playing"):
        assert (tmp_path / "after" / f"two_link_direct_drive_{key}.png").stat().st_size > 0


def test_pick_and_place_plans_and_runs_through_five_waypoints(
    capsys: pytest.CaptureFixture,
) -> None:
    """``pick_and_place.py``: the time optimum along the blend, the stops and the spline agree
    with toppra on the same path objects (an independent solver) within 0.5 %, and it passes
    the waypoints in order, from t = 0 to its duration; the blend's
    corners pass within 0.05 rad of their waypoints and it stops at the 180° reversal (with the
    note); the printed durations are those it returns."""
    from timescale.studies.bench.toppra import toppra_path_duration

    module = runpy.run_path(str(EXAMPLES / "pick_and_place.py"))
    durations = module["main"]()
    out = capsys.readouterr().out
    robot = timescale.load_robot("panda", geometry=False)
    W = module["WAYPOINTS"]
    lim = {"lower": robot.q_lower, "upper": robot.q_upper, "joint_names": robot.joint_names}
    paths = {
        "blend": timescale.BlendedPath.through(W, module["MAX_DEVIATION"], **lim),
        "stops": timescale.BlendedPath.through(W, 0.0, **lim),
        "spline": timescale.SplinePath.through(W, **lim),
    }
    for name, path in paths.items():
        assert f"time optimum {durations[name]:.4f} s" in out
        toppra = toppra_path_duration(robot, path)
        assert abs(durations[name] / toppra - 1.0) < 5e-3, (name, durations[name], toppra)
        line = next(ln for ln in out.splitlines() if ln.startswith(f"{name:6s}:"))
        passing = [float(x) for x in line.split("at t = ")[1].rstrip(" s").split(", ")]
        assert passing[0] == 0.0 and passing[-1] == pytest.approx(durations[name], abs=1e-3)
        assert all(b > a for a, b in zip(passing, passing[1:], strict=False))
    blend = paths["blend"]
    assert np.all(blend.corner_deviation <= module["MAX_DEVIATION"] + 1e-12)
    assert len(blend.rests) == 1 and "turns back on itself" in out
    assert durations["blend"] < durations["stops"]
    # the simulated motion along the blend: it arrives, no sooner than the exact optimum's
    # own time to reach the goal band allows (the optimum ends at rest on the goal), with the
    # reference inside the velocity limits (tests/test_path_control.py says why 1e-4)
    assert durations["arrived"] == 1.0 and "arrived True" in out
    assert durations["time_to_goal"] > 0.9 * durations["blend"]
    assert durations["reference_ratio"] <= 1.0 + 1e-4
    assert durations["path_deviation"] < 0.05
