"""The Meshcat layer: self-contained HTML export, real headless-Chromium rendering, live viewer.

The browser tests run Debian's Chromium (``/usr/bin/chromium``, installed by ``.ci/browser.sh``)
on the exported file, with no mock: they skip only when Chromium is absent.
"""

from __future__ import annotations

import base64
import os
import re
import subprocess
import sys
import urllib.request
from pathlib import Path

import numpy as np
import pytest

from timescale.model.robot import load_robot, robot_names
from timescale.show import viz

HAVE_CHROMIUM = os.path.isfile(viz.CHROMIUM) and os.access(viz.CHROMIUM, os.X_OK)
needs_chromium = pytest.mark.skipif(
    not HAVE_CHROMIUM,
    reason=f"headless Chromium not installed at {viz.CHROMIUM} (bash .ci/browser.sh installs it)",
)
ROBOTS = ["ur5"] + (["two_link_direct_drive"] if "two_link_direct_drive" in robot_names() else [])
FPS = 20.0
BACKGROUND = (0.20, 0.40, 0.60)  # uniform, so "background" is one colour in the screenshot


def _goal(robot) -> tuple[np.ndarray, np.ndarray]:
    if robot.name == "ur5":
        return np.array([-0.4, -1.75, 1.9, -1.7, -1.57, 0.0]), np.array(
            [1.3, -0.75, 1.0, -1.8, -1.57, 0.6]
        )
    q0 = robot.neutral()
    return q0, np.clip(q0 + 0.9, robot.q_lower, robot.q_upper)


def _move(q0: np.ndarray, q1: np.ndarray, duration: float, n: int = 41):
    """A smooth rest-to-rest move: t [s] shape (n,), q shape (n, len(q0))."""
    t = np.linspace(0.0, duration, n)
    s = (1.0 - np.cos(np.pi * t / duration)) / 2.0
    return t, q0 + s[:, None] * (q1 - q0)


def _commands(html: str) -> list[dict]:
    """The meshcat commands replayed by an exported page (msgpack in base64 data: URLs)."""
    import umsgpack

    blobs = re.findall(r'fetch\("data:application/octet-binary;base64,([A-Za-z0-9+/=]+)"\)', html)
    return [umsgpack.unpackb(base64.b64decode(b)) for b in blobs]


@pytest.fixture(scope="module")
def robots() -> dict:
    return {name: load_robot(name) for name in ROBOTS}


@pytest.fixture(scope="module")
def ur5_page(tmp_path_factory, robots) -> Path:
    """ur5 moving to a goal (ghost shown), on a uniform background without grid."""
    robot = robots["ur5"]
    q0, q1 = _goal(robot)
    path = tmp_path_factory.mktemp("viz") / "ur5.html"
    return viz.record_html(
        robot, [_move(q0, q1, 1.5)], path, fps=FPS, goal=q1, background=BACKGROUND, grid=False
    )


# ---- light import -----------------------------------------------------------------------
def test_import_stays_light() -> None:
    code = (
        "import sys, timescale, timescale.show.viz;"
        "print([m for m in ('meshcat', 'pinocchio.visualize', 'matplotlib', 'zmq') "
        "if m in sys.modules])"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


# ---- HTML export --------------------------------------------------------------------------
@pytest.mark.parametrize("name", ROBOTS)
def test_record_html_is_self_contained(tmp_path, robots, monkeypatch, name) -> None:
    robot = robots[name]
    q0, q1 = _goal(robot)
    servers = []
    shutdown = viz._shutdown
    monkeypatch.setattr(viz, "_shutdown", lambda w: (servers.append(w.server_proc), shutdown(w)))
    tracks = [_move(q0, q1, 1.0), _move(q0, q1, 1.4)]
    labels = ["tracking", "time_scaling"]
    out = viz.record_html(
        robot, tracks, tmp_path / "sub" / "m.html", fps=FPS, goal=q1, labels=labels
    )

    assert out == tmp_path / "sub" / "m.html" and out.is_file()
    assert sorted(p.name for p in out.parent.iterdir()) == ["m.html"]  # no temp file left
    html = out.read_text(encoding="utf-8")
    # Meshcat's viewer JavaScript is inlined, nothing is loaded from elsewhere
    assert "MeshCat.Viewer" in html and "THREE" in html and len(html) > 500_000
    assert not re.search(r"<script[^>]+src=|<link[^>]+href=|<img[^>]+src=|@import", html)
    assert not re.search(r'(src|href)\s*=\s*["\']?(https?:)?//', html)
    fetched = re.findall(r'fetch\("([^"]{0,40})', html)
    assert fetched and all(f.startswith("data:") for f in fetched)
    assert f"<title>{robot.name}" in html and "tracking" in html and "time_scaling" in html

    # the animation: one clip per moving geometry of each arm, one key per frame at FPS
    cmds = _commands(html)
    kinds = [c["type"] for c in cmds]
    assert kinds.count("set_animation") == 1
    anim = next(c for c in cmds if c["type"] == "set_animation")
    moving = sum(1 for go in robot.visual_model.geometryObjects if go.parentJoint != 0)
    assert len(anim["animations"]) == len(tracks) * moving
    frames = int(np.ceil((1.4 + 2 * 0.5) * FPS)) + 1  # the longer track and the holds
    for a in anim["animations"]:
        assert a["clip"]["fps"] == FPS
        by_name = {t["name"]: t for t in a["clip"]["tracks"]}
        assert set(by_name) == {".position", ".quaternion"}
        assert len(by_name[".position"]["keys"]) == frames
    # the arms and the ghosts carry meshes (Collada read here, or Pinocchio's primitives)
    objects = [c["path"] for c in cmds if c["type"] == "set_object"]
    assert sum("/goal/visuals/" in p for p in objects) >= len(tracks) * moving
    assert sum("/robot/visuals/" in p for p in objects) >= len(tracks) * robot.visual_model.ngeoms

    # the meshcat server subprocess was killed and reaped
    assert len(servers) == 1 and servers[0].returncode is not None
    assert not os.path.exists(f"/proc/{servers[0].pid}")


def test_meshcat_session_kills_its_server() -> None:
    with viz._meshcat_session() as vis:
        proc = vis.window.server_proc
        assert proc.poll() is None
        assert vis.url().startswith("http://127.0.0.1:")
    assert proc.returncode is not None and not os.path.exists(f"/proc/{proc.pid}")


def test_failed_write_leaves_no_file(tmp_path, robots, monkeypatch) -> None:
    robot = robots[ROBOTS[-1]]
    q0, q1 = _goal(robot)
    target = tmp_path / "out.html"
    target.write_text("previous")

    def boom(src, dst):
        raise OSError("disk full")

    monkeypatch.setattr(viz.os, "replace", boom)
    with pytest.raises(OSError, match="disk full"):
        viz.record_html(robot, [_move(q0, q1, 0.5, 11)], target, fps=10)
    assert target.read_text() == "previous"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.html"]


@pytest.mark.parametrize(
    "tracks, message",
    [
        ([], "no tracks"),
        ([(np.array([0.0, 1.0]), np.zeros((2, 3)))], "shape"),
        ([(np.array([0.0, 0.0]), np.zeros((2, 6)))], "strictly increasing"),
        ([(np.array([0.0, np.nan]), np.zeros((2, 6)))], "finite"),
    ],
)
def test_record_html_rejects_bad_tracks(tmp_path, robots, tracks, message) -> None:
    with pytest.raises(viz.VizError, match=message):
        viz.record_html(robots["ur5"], tracks, tmp_path / "x.html")
    assert not (tmp_path / "x.html").exists()


def test_record_html_rejects_bad_options(tmp_path, robots) -> None:
    robot = robots["ur5"]
    track = _move(*_goal(robot), 0.5, 11)
    with pytest.raises(viz.VizError, match="labels"):
        viz.record_html(robot, [track], tmp_path / "x.html", labels=["a", "b"])
    with pytest.raises(viz.VizError, match="fps"):
        viz.record_html(robot, [track], tmp_path / "x.html", fps=0)
    with pytest.raises(viz.VizError, match="goal"):
        viz.record_html(robot, [track], tmp_path / "x.html", goal=[0.0, 1.0])
    with pytest.raises(viz.VizError, match="list of"):
        viz.record_html(robot, track, tmp_path / "x.html")  # type: ignore[arg-type]


def test_collada_reader_matches_coal(robots) -> None:
    """The UR5 meshes read here sit exactly where coal's triangles are, with the file's colours."""
    robot = robots["ur5"]
    for go in robot.visual_model.geometryObjects:
        parts = viz.read_collada(go.meshPath, scale=go.meshScale)
        verts = np.vstack([p.vertices for p in parts])
        go.geometry.computeLocalAABB()
        assert np.allclose(verts.min(axis=0), go.geometry.aabb_local.min_, atol=1e-4)
        assert np.allclose(verts.max(axis=0), go.geometry.aabb_local.max_, atol=1e-4)
        assert all(p.normals is not None and p.normals.shape == p.vertices.shape for p in parts)
        faces = sum(len(p.faces) for p in parts)  # assimp drops a few degenerate triangles
        assert abs(faces - go.geometry.num_tris) <= 0.01 * go.geometry.num_tris
    colours = {
        p.rgba for go in robot.visual_model.geometryObjects for p in viz.read_collada(go.meshPath)
    }
    assert len(colours) >= 3  # grey tubes, black joints, blue caps


# ---- real headless Chromium ------------------------------------------------------------------
def _pixels(png: Path) -> np.ndarray:
    import matplotlib.image as mpimg

    img = mpimg.imread(png)
    assert img.dtype == np.float32 and img.ndim == 3 and img.shape[2] in (3, 4)
    return img[..., :3]


def _background_mask(img: np.ndarray) -> np.ndarray:
    return np.all(np.abs(img - np.array(BACKGROUND, dtype=np.float32)) < 4.5 / 255, axis=2)


@needs_chromium
def test_screenshot_shows_the_arm(ur5_page, tmp_path) -> None:
    png = viz.screenshot(ur5_page, tmp_path / "shot.png", size=(800, 600), at=0.9)
    assert png == tmp_path / "shot.png" and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    img = _pixels(png)
    assert img.shape[:2] == (600, 800)
    scene = img[130:, :]  # below the legend and meshcat's "Open Controls" bar
    bg = _background_mask(scene)
    n_bg, n_other = int(bg.sum()), int((~bg).sum())
    print(f"\nscreenshot: {n_other} of {bg.size} scene pixels differ from the background")
    assert n_bg > 0.30 * bg.size, "WebGL did not paint the scene's background"
    assert n_other > 0.03 * bg.size, "the arm is not visible"
    # the arm's black joints and the gold ghost are both on screen
    dark = np.all(scene < 0.12, axis=2).sum()
    gold = ((scene[..., 0] > scene[..., 2] + 0.15) & (scene[..., 1] > scene[..., 2])).sum()
    assert dark > 500 and gold > 500


@needs_chromium
def test_screenshot_follows_the_animation(ur5_page, tmp_path) -> None:
    early = _pixels(viz.screenshot(ur5_page, tmp_path / "a.png", size=(640, 480), at=0.2))
    late = _pixels(viz.screenshot(ur5_page, tmp_path / "b.png", size=(640, 480), at=2.4))
    changed = np.any(np.abs(early - late) > 0.1, axis=2).mean()
    assert changed > 0.02  # the arm moved between the two instants


def test_screenshot_without_chromium(tmp_path, ur5_page) -> None:
    with pytest.raises(viz.BrowserNotFoundError, match="browser.sh"):
        viz.screenshot(ur5_page, tmp_path / "x.png", chromium=tmp_path / "no-chromium")
    assert not (tmp_path / "x.png").exists()


# ---- live viewer --------------------------------------------------------------------------
def test_view_live_plays_once(robots, monkeypatch, capsys) -> None:
    robot = robots[ROBOTS[-1]]
    servers = []
    shutdown = viz._shutdown
    monkeypatch.setattr(viz, "_shutdown", lambda w: (servers.append(w.server_proc), shutdown(w)))
    viz.view_live(
        robot, [_move(*_goal(robot), 0.5, 11)], loop=False, rate=10.0, wait_for_browser=False
    )
    assert "Meshcat viewer: http://127.0.0.1:" in capsys.readouterr().out
    assert servers and servers[0].returncode is not None


def test_view_live_loops_until_ctrl_c(robots, monkeypatch, capsys) -> None:
    """Replays past the end until KeyboardInterrupt, which ends it cleanly; the page is served."""
    robot = robots[ROBOTS[-1]]
    servers, calls, pages = [], [], []
    shutdown = viz._shutdown
    monkeypatch.setattr(viz, "_shutdown", lambda w: (servers.append(w.server_proc), shutdown(w)))
    display = viz._Scene.display

    def counting(self, k):
        if not calls:
            url = self.vis.url()
            pages.append(urllib.request.urlopen(url, timeout=10).read().decode("utf-8", "replace"))
        calls.append(k)
        if len(calls) >= 60:
            raise KeyboardInterrupt
        display(self, k)

    monkeypatch.setattr(viz._Scene, "display", counting)
    track = _move(*_goal(robot), 0.5, 11)
    viz.view_live(robot, [track], goal=track[1][-1], loop=True, rate=20.0, fps=FPS)
    frames_per_loop = int(np.ceil((0.5 + 2 * 0.5) * FPS)) + 1
    assert len(calls) == 60 > frames_per_loop and calls.count(0) >= 2  # it looped
    assert "MeshCat" in pages[0] or "main.min.js" in pages[0]
    assert "stopped" in capsys.readouterr().out
    assert servers and servers[0].returncode is not None
