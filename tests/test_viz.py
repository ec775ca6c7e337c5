"""The Meshcat layer: meshes, the shared-geometry scene, the HTML export, the live viewer, all
checked in real headless Chromium.

The browser tests run Debian's Chromium (``/usr/bin/chromium``, installed by ``bash
.ci/browser.sh`` or ``apt-get install chromium``) on the exported file or the live server's URL,
with no mock: they skip only when Chromium is absent.
"""

from __future__ import annotations

import base64
import contextlib
import os
import re
import signal
import subprocess
import sys
import urllib.error
import urllib.request
from collections.abc import Iterator
from functools import cache
from pathlib import Path

import numpy as np
import pytest

from timescale.exceptions import OutputError
from timescale.model.catalogue import load_robot, robot_names
from timescale.model.robot import Robot
from timescale.show import viz
from timescale.show.viz import meshes, scene, server, threejs

HAVE_CHROMIUM = os.path.isfile(viz.CHROMIUM) and os.access(viz.CHROMIUM, os.X_OK)
needs_chromium = pytest.mark.skipif(
    not HAVE_CHROMIUM,
    reason=f"headless Chromium not installed at {viz.CHROMIUM}: run `bash .ci/browser.sh` "
    "(Debian: apt-get install chromium)",
)
ROBOTS = ["ur5"] + (["two_link_direct_drive"] if "two_link_direct_drive" in robot_names() else [])
SCHEMES = ["tracking", "dahl_nielsen", "time_scaling"]
#: the arm with the most triangles of ``timescale robots`` (398 884; z1 is next with 244 392)
LARGEST = "so101"
#: its tests run on one xdist worker, which loads it once (:func:`_arm`: 3–4 s of CPU a load)
ON_LARGEST = pytest.mark.xdist_group("test_viz.py:largest")
FPS = 20.0
BACKGROUND = (0.20, 0.40, 0.60)  # uniform, so "background" is one colour in the screenshot
MAGENTA = np.array(viz.GHOST_RGBA[:3])


def _goal(robot) -> tuple[np.ndarray, np.ndarray]:
    if robot.name == "ur5":
        return np.array([-0.4, -1.75, 1.9, -1.7, -1.57, 0.0]), np.array(
            [1.3, -0.75, 1.0, -1.8, -1.57, 0.6]
        )
    q0 = np.clip(robot.neutral(), robot.q_lower, robot.q_upper)
    return q0, np.clip(q0 + 0.6, robot.q_lower, robot.q_upper)


def _move(q0: np.ndarray, q1: np.ndarray, duration: float, n: int = 41):
    """A smooth rest-to-rest move: t [s] shape (n,), q shape (n, len(q0))."""
    t = np.linspace(0.0, duration, n)
    s = (1.0 - np.cos(np.pi * t / duration)) / 2.0
    return t, q0 + s[:, None] * (q1 - q0)


def _three(robot):
    """Three moves to one goal, 1.0, 1.2 and 1.4 s long (like ``--scheme all``)."""
    q0, q1 = _goal(robot)
    return [_move(q0, q1, d) for d in (1.0, 1.2, 1.4)], q1


def _commands(html: str) -> list[dict]:
    """The meshcat commands replayed by an exported page (msgpack in base64 data: URLs)."""
    import umsgpack

    blobs = re.findall(r'fetch\("data:application/octet-binary;base64,([A-Za-z0-9+/=]+)"\)', html)
    return [umsgpack.unpackb(base64.b64decode(b)) for b in blobs]


def _walk(node: dict) -> Iterator[dict]:
    yield node
    for child in node.get("children", []):
        yield from _walk(child)


def _object(cmds: list[dict], path: str) -> dict:
    (payload,) = [c["object"] for c in cmds if c["type"] == "set_object" and c["path"] == path]
    return payload


@cache
def _arm(name: str) -> Robot:
    """``load_robot(name)`` (meshes included), once per process: the tests only read it."""
    return load_robot(name)


@pytest.fixture(scope="module")
def robots() -> dict:
    return {name: _arm(name) for name in ROBOTS}


@pytest.fixture(scope="module")
def ur5_page(tmp_path_factory, robots) -> Path:
    """ur5 moving to a goal (ghost shown), on a uniform background without grid."""
    robot = robots["ur5"]
    q0, q1 = _goal(robot)
    path = tmp_path_factory.mktemp("viz") / "ur5.html"
    return viz.record_html(
        robot, [_move(q0, q1, 1.5)], path, fps=FPS, goal=q1, background=BACKGROUND, grid=False
    )


@contextlib.contextmanager
def _tracking_servers(monkeypatch) -> Iterator[list]:
    """The meshcat server subprocesses the code under test shuts down."""
    servers: list = []
    shutdown = server.shutdown
    monkeypatch.setattr(server, "shutdown", lambda w: (servers.append(w.server_proc), shutdown(w)))
    yield servers


# ---- light import -----------------------------------------------------------------------
def test_import_stays_light() -> None:
    """Importing the package and the viewer loads none of the heavy viewer libraries."""
    heavy = ("meshcat", "pinocchio.visualize", "matplotlib", "zmq", "trimesh", "PIL", "umsgpack")
    code = (
        "import sys, timescale, timescale.show.viz;"
        f"print([m for m in {heavy!r} if m in sys.modules])"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


# ---- meshes -------------------------------------------------------------------------------
def test_mesh_files_read_by_trimesh_sit_where_coal_has_them(robots) -> None:
    """Every UR5 Collada file read by trimesh/pycollada has the box of the triangles coal loaded
    for Pinocchio, per-material colours from the file (grey tubes, black joints, blue caps),
    and about coal's triangle count (assimp drops a few degenerate ones)."""
    robot = robots["ur5"]
    colours = set()
    for go in robot.visual_model.geometryObjects:
        pieces = viz.read_mesh(go.meshPath, scale=go.meshScale)
        verts = np.vstack([m.vertices for m, _ in pieces])
        go.geometry.computeLocalAABB()
        assert np.allclose(verts.min(axis=0), go.geometry.aabb_local.min_, atol=1e-4)
        assert np.allclose(verts.max(axis=0), go.geometry.aabb_local.max_, atol=1e-4)
        faces = sum(len(m.faces) for m, _ in pieces)
        assert abs(faces - go.geometry.num_tris) <= 0.01 * go.geometry.num_tris
        colours |= {rgba for _, rgba in pieces}
    assert None not in colours and len(colours) >= 3


@pytest.mark.parametrize("name", ["ur5", pytest.param(LARGEST, marks=ON_LARGEST)])
def test_decimated_arm_keeps_its_shape(name) -> None:
    """Decimated to the triangle budget, each link keeps its box (within 3 % of its size) and
    its surface area (within 8 %), and every part has unit normals, one per vertex."""
    robot = _arm(name)
    _, links = meshes.arm_meshes(robot)
    _, full = meshes.arm_meshes(robot, max_triangles=10**9)
    before = sum(link.triangles_in for link in links)
    after = meshes.triangle_count(links)
    print(f"\n{name}: {before} -> {after} triangles")
    # quadric decimation stops early where every collapse would fold a face (so101)
    assert after < before and after <= max(1.05 * meshes.DEFAULT_MAX_TRIANGLES, 0.35 * before)
    for small, big in zip(links, full, strict=True):
        assert small.name == big.name and small.source == big.source == "file"
        v_small = np.vstack([p.vertices for p in small.parts])
        v_big = np.vstack([p.vertices for p in big.parts])
        size = float(np.linalg.norm(v_big.max(axis=0) - v_big.min(axis=0)))
        assert np.allclose(v_small.min(axis=0), v_big.min(axis=0), atol=0.03 * size)
        assert np.allclose(v_small.max(axis=0), v_big.max(axis=0), atol=0.03 * size)
        area = [sum(_area(p) for p in link.parts) for link in (small, big)]
        assert abs(area[0] - area[1]) <= 0.08 * area[1], (small.name, area)
        for p in small.parts:
            assert p.normals is not None and p.normals.shape == p.vertices.shape
            assert np.allclose(np.linalg.norm(p.normals, axis=1), 1.0, atol=1e-3)


def test_decimated_parts_are_kept_between_runs(tmp_path, monkeypatch) -> None:
    """With $TIMESCALE_MESH_CACHE set, the first arm_meshes writes one file per part; a later
    one (the in-memory cache emptied, as in a new process) reads them: the same vertices,
    faces and normals, bit for bit, in less time. A damaged file is decimated again, and
    TIMESCALE_MESH_CACHE=0 writes nothing."""
    import time

    robot = _arm("ur5")
    monkeypatch.setenv(meshes.CACHE_ENV, str(tmp_path / "cache"))
    monkeypatch.setattr(meshes, "_CACHE", {})
    t0 = time.perf_counter()
    _, first = meshes.arm_meshes(robot)
    cold = time.perf_counter() - t0
    files = sorted((tmp_path / "cache").glob("*.npz"))
    assert len(files) == sum(len(link.parts) for link in first if link.source == "file") > 0
    monkeypatch.setattr(meshes, "_CACHE", {})
    t0 = time.perf_counter()
    _, again = meshes.arm_meshes(robot)
    warm = time.perf_counter() - t0
    print(f"\nur5 meshes: {cold:.2f} s decimated, {warm:.2f} s from the cache")
    assert warm < cold
    for a, b in zip(first, again, strict=True):
        for pa, pb in zip(a.parts + a.ghost_parts, b.parts + b.ghost_parts, strict=True):
            assert np.array_equal(pa.vertices, pb.vertices) and np.array_equal(pa.faces, pb.faces)
            assert np.array_equal(pa.normals, pb.normals) and pa.rgba == pb.rgba
    files[0].write_bytes(b"not an npz")
    monkeypatch.setattr(meshes, "_CACHE", {})
    _, mended = meshes.arm_meshes(robot)
    assert meshes.triangle_count(mended) == meshes.triangle_count(first)
    assert np.load(files[0])["part_v"].size > 0  # written again
    monkeypatch.setenv(meshes.CACHE_ENV, "0")
    monkeypatch.setattr(meshes, "_CACHE", {})
    meshes.arm_meshes(robot)
    assert sorted((tmp_path / "cache").glob("*.npz")) == files


def _area(part: meshes.MeshPart) -> float:
    a, b, c = (part.vertices[part.faces[:, k]].astype(float) for k in range(3))
    return float(0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1).sum())


def test_primitives_are_tessellated_where_coal_has_them(robots) -> None:
    """The two-link arm's URDF boxes, cylinders and spheres fill coal's boxes of them."""
    if "two_link_direct_drive" not in robots:
        pytest.skip("robots/two_link_direct_drive.urdf not found")
    robot = robots["two_link_direct_drive"]
    _, links = meshes.arm_meshes(robot)
    assert {link.source for link in links} == {"primitive"}
    for link in links:
        go = robot.visual_model.geometryObjects[link.index]
        go.geometry.computeLocalAABB()
        v = np.vstack([p.vertices for p in link.parts])
        assert np.allclose(v.min(axis=0), go.geometry.aabb_local.min_, atol=2e-3)
        assert np.allclose(v.max(axis=0), go.geometry.aabb_local.max_, atol=2e-3)


def test_quantized_mesh_decodes_to_the_vertices() -> None:
    """The int16 grid times the node matrix gives back every vertex within half a grid step
    (< 10 µm for a 0.6 m part), int8 normals within 1 degree, uint16 indices unchanged."""
    rng = np.random.default_rng(1)
    v = rng.uniform([-0.1, -0.05, 0.0], [0.5, 0.05, 0.2], size=(500, 3))
    n = rng.normal(size=(500, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    f = rng.integers(0, 500, size=(300, 3))
    js = threejs.ThreeJson("t")
    _, M = js.mesh(v, f, n)
    data = js.geometries[0]["data"]
    position, normal = data["attributes"]["position"], data["attributes"]["normal"]
    assert position["normalized"] and normal["normalized"]  # the GPU reads them as [-1, 1]
    grid = np.frombuffer(position["array"].data, np.int16).reshape(-1, 4) / 32767.0
    assert np.all(grid[:, 3] == 0)
    back = grid[:, :3] @ M[:3, :3].T + M[:3, 3]
    step = M[0, 0] / 32767.0
    assert np.max(np.abs(back - v)) <= step / 2 + 1e-12 and step < 10e-6
    n8 = np.frombuffer(normal["array"].data, np.int8).reshape(-1, 4)[:, :3] / 127
    cos = np.sum(n8 * n, axis=1) / np.linalg.norm(n8, axis=1)
    assert np.degrees(np.arccos(np.clip(cos, -1, 1))).max() < 1.0
    assert data["index"]["type"] == "Uint16Array"
    assert np.array_equal(np.frombuffer(data["index"]["array"].data, np.uint16), f.reshape(-1))


# ---- HTML export --------------------------------------------------------------------------
@pytest.mark.parametrize("name", ROBOTS)
def test_record_html_is_self_contained(tmp_path, robots, monkeypatch, name) -> None:
    """One file, nothing loaded from elsewhere; every arm and ghost names the same geometries
    (sent once); one animation: a position and a quaternion track per moving link of each
    arm, one key per frame at FPS; the meshcat server was killed and reaped."""
    robot = robots[name]
    q0, q1 = _goal(robot)
    tracks = [_move(q0, q1, 1.0), _move(q0, q1, 1.4)]
    with _tracking_servers(monkeypatch) as servers:
        out = viz.record_html(
            robot, tracks, tmp_path / "sub" / "m.html", fps=FPS, goal=q1, labels=SCHEMES[:2]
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
    assert f"<title>{robot.name}" in html

    cmds = _commands(html)
    arms = _object(cmds, scene.ARMS_PATH)
    uses: dict[str, dict[str, int]] = {"robot": {}, "goal": {}}
    for node in _walk(arms["object"]):
        kind = next((k for k in uses if f"__{k}__" in node["name"]), None)
        if node["type"] == "Mesh" and kind is not None:
            uses[kind][node["geometry"]] = uses[kind].get(node["geometry"], 0) + 1
    _, links = meshes.arm_meshes(robot)
    n_parts = sum(len(link.parts) for link in links)
    n_moving = sum(len(link.ghost_parts) for link in links if link.moving)
    # each geometry is in the page once and named by every copy: both arms, both ghosts
    assert len(uses["robot"]) == n_parts and set(uses["robot"].values()) == {len(tracks)}
    assert len(uses["goal"]) == n_moving and set(uses["goal"].values()) == {len(tracks)}
    sent = {g["uuid"] for g in arms["geometries"]}
    assert sent == set(uses["robot"]) | set(uses["goal"]) | {  # + the disc and the triad
        n["geometry"] for n in _walk(arms["object"]) if n["name"].endswith(("__disc", "__target"))
    }

    (anim,) = [c for c in cmds if c["type"] == "set_animation"]
    clips = {a["path"]: a["clip"] for a in anim["animations"]}
    assert set(clips) == {scene.ARMS_PATH, scene.CLOCK_PATH}
    frames = int(np.ceil((1.4 + 2 * 0.5) * FPS)) + 1  # the longer track and the holds
    moving = sum(1 for link in links if link.moving)
    arm_tracks = clips[scene.ARMS_PATH]["tracks"]
    assert clips[scene.ARMS_PATH]["fps"] == FPS
    assert len(arm_tracks) == 2 * len(tracks) * moving
    for track in arm_tracks:
        assert track["name"].endswith((".position", ".quaternion"))
        assert len(track["times"].data) == 4 * frames  # float32 key times, one per frame
    assert not os.path.exists(f"/proc/{servers[0].pid}") and servers[0].returncode is not None


def test_page_size_barely_grows_with_the_number_of_arms(tmp_path, robots) -> None:
    """The meshes are in the page once: three UR5 side by side (with three ghosts) add less
    than 0.5 MB (their animation, labels) to the page of one."""
    robot = robots["ur5"]
    tracks, goal = _three(robot)
    one = viz.record_html(robot, tracks[:1], tmp_path / "one.html", goal=goal)
    three = viz.record_html(robot, tracks, tmp_path / "three.html", goal=goal, labels=SCHEMES)
    sizes = [one.stat().st_size / 1e6, three.stat().st_size / 1e6]
    print(f"\nur5 page: {sizes[0]:.2f} MB with one arm, {sizes[1]:.2f} MB with three")
    assert sizes[1] - sizes[0] < 0.5


def test_time_readout_spells_the_motion_time(robots) -> None:
    """At every frame, the readout's visible glyphs spell the motion time (0 during the first
    hold, then clip time minus the hold, the duration during the last) to 0.01 s."""
    robot = robots["ur5"]
    tracks, goal = _three(robot)
    frames = scene.resample(scene.check_tracks(robot, tracks), FPS, 0.5)
    built = scene.build_scene(robot, frames, goal, SCHEMES, scene.pick_colors(None, SCHEMES, 3))
    (anim,) = [c for c in built.commands if c["type"] == "set_animation"]
    clock_tracks = next(a for a in anim["animations"] if a["path"] == scene.CLOCK_PATH)["clip"]
    by_cell: dict[int, list[tuple[int, dict]]] = {}
    for track in clock_tracks["tracks"]:
        cell, glyph = map(
            int, re.fullmatch(r"hud_digit(\d+)_(\d)\.visible", track["name"]).groups()
        )
        by_cell.setdefault(cell, []).append((glyph, track))
    for k in range(len(frames.times)):
        shown = ""
        for cell in sorted(by_cell):
            on = [
                g
                for g, tr in by_cell[cell]
                if tr["values"][int(np.searchsorted(tr["times"], k, side="right")) - 1]
            ]
            assert len(on) <= 1
            shown += str(on[0]) if on else ""
        expected = np.clip(frames.times[k] - 0.5, 0.0, 1.4)
        assert int(shown) == round(expected * 100), (k, shown, expected)


def test_failed_write_leaves_no_file(tmp_path, robots, monkeypatch) -> None:
    """A failing rename: an OutputError naming the file and the reason, the previous file as
    it was and no temporary file."""
    robot = robots[ROBOTS[-1]]
    q0, q1 = _goal(robot)
    target = tmp_path / "out.html"
    target.write_text("previous")

    def boom(src, dst):
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", boom)
    with pytest.raises(OutputError, match=r"cannot write '.*out\.html': disk full"):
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
    with pytest.raises(viz.VizError, match="rate"):
        viz.view_live(robot, [track], rate=0.0)
    assert not (tmp_path / "x.html").exists()


def test_meshcat_session_kills_its_server() -> None:
    with server.meshcat_session() as vis:
        proc = vis.window.server_proc
        assert proc.poll() is None
        assert vis.url().startswith("http://127.0.0.1:")
    assert proc.returncode is not None and not os.path.exists(f"/proc/{proc.pid}")


# ---- real headless Chromium ------------------------------------------------------------------
def _pixels(png: Path) -> np.ndarray:
    import matplotlib.image as mpimg

    img = mpimg.imread(png)
    assert img.dtype == np.float32 and img.ndim == 3 and img.shape[2] in (3, 4)
    return img[..., :3]


def _near(img: np.ndarray, rgb, tol: float = 0.12) -> np.ndarray:
    return np.all(np.abs(img - np.asarray(rgb, dtype=np.float32)) < tol, axis=2)


def _ghostly(img: np.ndarray) -> np.ndarray:
    """Magenta-ish pixels: red and blue well above green (the ghost over any arm colour)."""
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    return (r > g + 0.15) & (b > g + 0.15)


def _legend_shown(img: np.ndarray) -> bool:
    """The legend's light translucent panel covers most of the top centre."""
    h, w = img.shape[:2]
    panel = img[int(0.06 * h) : int(0.12 * h), int(0.35 * w) : int(0.65 * w)]
    return bool(np.mean(np.min(panel, axis=2) > 0.75) > 0.5)


def _three_arms_visible(img: np.ndarray) -> list[tuple[int, float]]:
    """Per scheme colour (its disc and label), the pixel count and mean column below the
    legend; asserts each colour shows and that they come left to right in the schemes' order."""
    scene_px = img[img.shape[0] // 6 :, :]
    cols = np.arange(scene_px.shape[1])
    table = []
    for name in SCHEMES:
        near = _near(scene_px, viz.to_rgb(viz.SCHEME_COLORS[name]))
        count = int(near.sum())
        assert count > 300, (name, count)
        table.append((count, float((near.sum(axis=0) * cols).sum() / count)))
    xs = [x for _, x in table]
    assert xs == sorted(xs) and xs[2] - xs[0] > 0.3 * scene_px.shape[1], table
    return table


@pytest.fixture(scope="module")
def ur5_shot(ur5_page, tmp_path_factory) -> tuple[Path, Path]:
    """(the PNG asked for, the path screenshot returned): :func:`ur5_page` paused at 0.9 s,
    800 x 600, in headless Chromium; one launch that the two tests below read."""
    target = tmp_path_factory.mktemp("shot") / "shot.png"
    return target, viz.screenshot(ur5_page, target, size=(800, 600), at=0.9)


@needs_chromium
def test_screenshot_shows_the_arm(ur5_shot) -> None:
    """The UR5's black joints, the magenta ghost and the legend are on screen (0.9 s into the
    motion)."""
    target, png = ur5_shot
    assert png == target and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    img = _pixels(png)
    assert img.shape[:2] == (600, 800)
    bg = _near(img, BACKGROUND, 4.5 / 255)
    print(f"\nscreenshot: {int((~bg).sum())} of {bg.size} pixels differ from the background")
    assert bg.sum() > 0.30 * bg.size, "WebGL did not paint the scene's background"
    assert (~bg).sum() > 0.03 * bg.size, "the arm is not visible"
    dark = np.all(img < 0.12, axis=2)[120:].sum()
    assert dark > 500 and _ghostly(img[120:]).sum() > 500
    assert _legend_shown(img)


@needs_chromium
def test_screenshot_follows_the_animation(ur5_page, ur5_shot, tmp_path) -> None:
    """The arm and the readout change between two instants of the motion: 0.45 s against the
    0.9 s of :func:`test_screenshot_shows_the_arm`'s picture (the same page and size; its own
    pair of shots, at 0 and 1.37 s, took a Chromium launch more). 0.45 s is a frame of the
    20 fps page, and its readout differs from 0.90 s in two digits (0.00 s would differ in one:
    31 pixels, under the threshold that three digits passed)."""
    early = _pixels(viz.screenshot(ur5_page, tmp_path / "a.png", size=(800, 600), at=0.45))
    late = _pixels(ur5_shot[1])
    changed = np.any(np.abs(early - late) > 0.1, axis=2)
    print(f"\nchanged: {changed[100:].mean():.3f} of the scene, {changed[:80, 250:550].sum()} px")
    assert changed[100:].mean() > 0.02  # the arm moved between the two instants
    assert changed[:80, 250:550].sum() > 40  # and the readout at the top: 0.45 s, 0.90 s


def _step(q0: np.ndarray, q1: np.ndarray, jump: float, end: float):
    """The arm at q0 until ``jump`` [s], then at q1 until ``end`` [s] (a 10 ms switch)."""
    t = np.array([0.0, jump, jump + 0.01, end])
    return t, np.vstack([q0, q0, q1, q1])


@needs_chromium
def test_fragment_seeks_the_clock_of_the_readout(robots, tmp_path) -> None:
    """``#t=X`` shows the motion at X on the readout's clock, not X into the clip (which
    starts with a 0.5 s hold): the UR5 sits at q0 until 0.6 s, then at q1. Below the legend,
    #t=0.5 looks like #t=0.3 (q0) and #t=0.7 like #t=1.1 (q1), and the two poses differ; at the
    top, the readout of #t=0.7 is that of a page whose motion ends at 0.7 s, seen after its
    end (the readout then holds the motion's duration)."""
    robot = robots["ur5"]
    q0, q1 = _goal(robot)
    opts = {"fps": FPS, "background": BACKGROUND, "grid": False}
    page = viz.record_html(robot, [_step(q0, q1, 0.6, 1.2)], tmp_path / "step.html", **opts)
    shots = {
        at: _pixels(viz.screenshot(page, tmp_path / f"{at}.png", size=(640, 480), at=at))
        for at in (0.3, 0.5, 0.7, 1.1)
    }

    def differ(a: np.ndarray, b: np.ndarray) -> int:
        return int(np.any(np.abs(a - b) > 0.1, axis=2).sum())

    scene_rows = slice(110, None)
    assert differ(shots[0.3][scene_rows], shots[1.1][scene_rows]) > 2000  # two poses
    assert differ(shots[0.5][scene_rows], shots[0.3][scene_rows]) < 50
    assert differ(shots[0.7][scene_rows], shots[1.1][scene_rows]) < 50
    short = viz.record_html(robot, [_step(q0, q1, 0.6, 0.7)], tmp_path / "short.html", **opts)
    ended = _pixels(viz.screenshot(short, tmp_path / "ended.png", size=(640, 480), at=5.0))
    readout = (slice(15, 45), slice(160, 480))
    assert differ(shots[0.7][readout], ended[readout]) < 10
    assert differ(shots[0.5][readout], ended[readout]) > 20  # 0.50 s is not 0.70 s


@needs_chromium
@pytest.mark.parametrize("name", ["ur5", pytest.param(LARGEST, marks=ON_LARGEST)])
def test_ghost_reads_as_a_ghost_once_the_arm_has_arrived(tmp_path, name) -> None:
    """The arm ends exactly at the goal: against the same page without a ghost, the ghost's
    shell tints the arm's moving links evenly (the fixed base has no ghost): at least 60 % of
    the arm's pixels, in patches with few tinted/untinted borders between neighbouring arm
    pixels (fewer than 1 per 10 tinted pixels). A ghost on the arm's own surface, or a coarser
    copy crossing it, showed as scattered magenta speckles on so101 and not at all on the UR5.
    Off the arm it changes nearly nothing: the shell stands a few mm out of the arm."""
    robot = _arm(name)
    q0, q1 = _goal(robot)
    track = [_move(q0, q1, 0.5, 11)]
    opts = {"fps": FPS, "background": BACKGROUND, "grid": False}
    with_ghost = viz.record_html(robot, track, tmp_path / "ghost.html", goal=q1, **opts)
    without = viz.record_html(robot, track, tmp_path / "plain.html", **opts)
    a = _pixels(viz.screenshot(with_ghost, tmp_path / "a.png", size=(800, 600), at=5.0))[120:]
    b = _pixels(viz.screenshot(without, tmp_path / "b.png", size=(800, 600), at=5.0))[120:]
    arm = ~_near(b, BACKGROUND, 4.5 / 255)
    tinted = np.any(np.abs(a - b) > 0.03, axis=2)
    share = float(tinted[arm].mean())
    borders = sum(
        int(((x != y) & arm_x & arm_y).sum())
        for x, y, arm_x, arm_y in (
            (tinted[1:], tinted[:-1], arm[1:], arm[:-1]),
            (tinted[:, 1:], tinted[:, :-1], arm[:, 1:], arm[:, :-1]),
        )
    )
    per_tinted = borders / max(int((tinted & arm).sum()), 1)
    print(f"\n{name}: {int(arm.sum())} arm pixels, {share:.1%} tinted, {per_tinted:.3f} borders")
    assert arm.sum() > 2000 and share >= 0.6 and per_tinted < 0.1
    assert tinted[~arm].mean() < 0.05  # the shell stands a few mm out of the arm, no more


def test_screenshot_without_chromium(tmp_path, ur5_page) -> None:
    with pytest.raises(viz.BrowserNotFoundError, match="browser.sh"):
        viz.screenshot(ur5_page, tmp_path / "x.png", chromium=tmp_path / "no-chromium")
    assert not (tmp_path / "x.png").exists()


@needs_chromium
@ON_LARGEST
def test_largest_arm_page_is_small_and_renders_three_arms(tmp_path) -> None:
    """The --scheme all page of the arm with the most triangles is at most 15 MB, and headless
    Chromium shows its three arms (red, blue, green discs and labels from left to right) with
    their magenta goal ghosts. (Its render time is measured by
    examples/page_sizes.py, not here.)"""
    robot = _arm(LARGEST)
    tracks, goal = _three(robot)
    page = viz.record_html(robot, tracks, tmp_path / "page.html", goal=goal, labels=SCHEMES)
    mb = page.stat().st_size / 1e6
    print(f"\n{LARGEST} --scheme all page: {mb:.1f} MB")
    assert mb <= 15.0
    img = _pixels(viz.screenshot(page, tmp_path / "page.png", size=(800, 600), at=0.9))
    print(_three_arms_visible(img))
    thirds = np.array_split(np.arange(img.shape[1]), 3)
    assert all(_ghostly(img[100:, cols]).sum() > 200 for cols in thirds)


# ---- live viewer --------------------------------------------------------------------------
def test_view_live_plays_once(robots, monkeypatch, capsys) -> None:
    """loop=False: the server gets the whole scene, the call returns after the motion (at
    rate 10) and the server is killed."""
    robot = robots[ROBOTS[-1]]
    with _tracking_servers(monkeypatch) as servers:
        viz.view_live(
            robot, [_move(*_goal(robot), 0.5, 11)], loop=False, rate=10.0, wait_for_browser=False
        )
    assert "Meshcat viewer: http://127.0.0.1:" in capsys.readouterr().out
    assert servers and servers[0].returncode is not None


def test_view_live_loops_until_ctrl_c(robots, monkeypatch, capsys) -> None:
    """It serves the page until KeyboardInterrupt, which ends it cleanly and kills the server."""
    from timescale.show.viz import live

    robot = robots[ROBOTS[-1]]
    pages: list[str] = []

    def interrupted(seconds: float) -> None:
        url = re.search(r"(http://\S+)", capsys.readouterr().out).group(1)
        pages.append(urllib.request.urlopen(url, timeout=10).read().decode("utf-8", "replace"))
        raise KeyboardInterrupt

    monkeypatch.setattr(live, "_sleep", interrupted)
    with _tracking_servers(monkeypatch) as servers:
        track = _move(*_goal(robot), 0.5, 11)
        viz.view_live(robot, [track], goal=track[1][-1], loop=True, fps=FPS)
    assert "main.min.js" in pages[0] or "MeshCat" in pages[0]
    assert "stopped" in capsys.readouterr().out
    assert servers and servers[0].returncode is not None


_LIVE = """
import signal, sys
signal.signal(signal.SIGINT, signal.default_int_handler)
import numpy as np
from timescale.model.catalogue import load_robot
from timescale.show.viz import view_live
robot = load_robot("ur5")
q0 = np.array([0.0, -1.2, 1.0, -1.0, -1.5, 0.0])
q1 = np.array([0.8, -1.7, 1.0, -0.4, -1.1, -0.3])
tracks = []
for d in (1.0, 1.2, 1.4):
    t = np.linspace(0.0, d, 41)
    s = (1.0 - np.cos(np.pi * t / d)) / 2.0
    tracks.append((t, q0 + s[:, None] * (q1 - q0)))
view_live(robot, tracks, goal=q1, labels=["tracking", "dahl_nielsen", "time_scaling"])
"""


def _serving(url: str) -> bool:
    try:
        with urllib.request.urlopen(url, timeout=5):
            return True
    except (urllib.error.URLError, ConnectionError, TimeoutError):
        return False


@needs_chromium
def test_live_viewer_in_chromium_shows_the_exported_scene(tmp_path) -> None:
    """view_live on the UR5 (three schemes), screenshotted in headless Chromium at the printed
    URL: the three arms with their red, blue and green discs and labels from left to right, the
    magenta ghosts, the legend; then SIGINT ends it (exit 0, 'stopped.') and
    the server no longer answers."""
    proc = subprocess.Popen(
        [sys.executable, "-c", _LIVE],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    try:
        assert proc.stdout is not None
        url = None
        for line in proc.stdout:
            m = re.search(r"Meshcat viewer: (\S+)", line)
            if m:
                url = m.group(1)
                break
        assert url is not None, proc.stderr.read() if proc.stderr else ""
        # about 1 s into the clip (0.5 s into the motion), the ghosts stand apart from the arms.
        # The live page gets its scene over the websocket in real time while Chromium runs on
        # virtual time: on a loaded machine the camera framing may not have arrived after 1 s,
        # so longer looks are allowed before the checks fail (the framing missing after 4 s:
        # once in five full-suite runs, the arms 150 px apart where they stand 240+ apart).
        waits = (1000, 4000, 10000)
        for attempt, wait in enumerate(waits):
            png = viz.screenshot(url, tmp_path / "live.png", size=(800, 600), wait_ms=wait)
            img = _pixels(png)
            try:
                print(_three_arms_visible(img))
                assert _ghostly(img[100:]).sum() > 500
                assert _legend_shown(img)
                break
            except AssertionError:
                if attempt == len(waits) - 1:
                    raise
        assert proc.poll() is None  # still serving
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    assert proc.returncode == 0, err
    assert "stopped." in out and "Traceback" not in err
    assert not _serving(url)


# ---- along a path through waypoints -------------------------------------------------------
#: the UR5 through two via waypoints (blended corners, δ = 0.1 rad)
UR5_WAYPOINTS = np.array(
    [
        [0.0, -1.2, 1.0, -1.0, -1.5, 0.0],
        [0.5, -1.6, 1.4, -1.2, -1.5, 0.2],
        [1.2, -1.3, 0.9, -0.8, -1.3, 0.1],
        [0.8, -1.7, 1.0, -0.4, -1.1, -0.3],
    ]
)


def _ur5_blend():
    """(the blended path, two 2 s tracks along it: one on it, one 0.04 rad off it mid-way)."""
    from timescale.plan.path import BlendedPath

    path = BlendedPath.through(UR5_WAYPOINTS, 0.1)
    t = np.linspace(0.0, 2.5, 151)
    u = np.clip(t / 2.0, 0.0, 1.0)
    q = path(path.s0 + (1.0 - np.cos(np.pi * u)) / 2.0 * path.length)
    off = 0.04 * np.sin(np.pi * u)[:, None] * np.array([1.0, 0.5, -0.5, 0.0, 0.0, 0.0])
    return path, [(t, q), (t, q + off)]


def _floats(attribute: dict) -> np.ndarray:
    return np.frombuffer(attribute["array"].data, np.float32).reshape(-1, attribute["itemSize"])


def _tool(robot, qs: np.ndarray) -> np.ndarray:
    """The UR5's tool0 frame position [m] at each configuration, by Pinocchio directly."""
    import pinocchio as pin

    model, data = robot.model, robot.model.createData()
    fid = model.getFrameId("tool0")
    out = []
    for q in qs:
        pin.framesForwardKinematics(model, data, q)
        out.append(np.array(data.oMf[fid].translation))
    return np.array(out)


def test_path_scene_has_a_ghost_per_waypoint_and_the_tool_path(robots) -> None:
    """With ``along`` (a blend through four waypoints), every arm has one ghost per via waypoint
    (every moving link, placed where Pinocchio puts it at that waypoint; the goal ghost at the
    goal), the tool's path as a dashed line through the tool positions of the path's points
    (tool0 by Pinocchio's forward kinematics: the start, the goal and the blended corners'
    closest points among them), a dot at each waypoint's tool position, and its executed trace
    from its first to its last tool position. Without ``along`` none of them."""
    import pinocchio as pin

    robot = robots["ur5"]
    path, tracks = _ur5_blend()
    frames = scene.resample(scene.check_tracks(robot, tracks), FPS, 0.5)
    rgbs = scene.pick_colors(None, SCHEMES[:2], 2)
    goal = UR5_WAYPOINTS[-1]
    built = scene.build_scene(robot, frames, goal, SCHEMES[:2], rgbs, along=path)
    payload = _object(built.commands, scene.ARMS_PATH)
    geometry = {g["uuid"]: g for g in payload["geometries"]}
    material = {m["uuid"]: m for m in payload["materials"]}
    gmodel, links = meshes.arm_meshes(robot)
    gdata = gmodel.createData()
    data = robot.model.createData()

    def placed_at(q: np.ndarray) -> dict[str, np.ndarray]:
        pin.forwardKinematics(robot.model, data, q)
        pin.updateGeometryPlacements(robot.model, data, gmodel, gdata)
        return {
            scene._slug(link.name): np.array(gdata.oMg[link.index].homogeneous)
            for link in links
            if link.moving
        }

    configurations = scene.path_configurations(path)
    assert configurations.shape[0] >= scene.PATH_SAMPLES
    for s_k in path.corner_s:  # every waypoint's path point is among them
        assert np.min(np.linalg.norm(configurations - path(s_k), axis=1)) < 1e-12
    tool_path = _tool(robot, configurations)
    arms = payload["object"]["children"]
    assert [a["name"] for a in arms] == built.arm_names
    for arm, (_, q) in zip(arms, tracks, strict=True):
        parts = {c["name"].split("__", 1)[1]: c for c in arm["children"]}
        assert {"via2", "via3", "goal", "path", "waypoints", "trace"} <= set(parts)
        assert not any(p.startswith("via") for p in parts if p not in ("via2", "via3"))
        for tag, q_k in (("via2", UR5_WAYPOINTS[1]), ("via3", UR5_WAYPOINTS[2]), ("goal", goal)):
            want = placed_at(q_k)
            ghost_links = [c for c in parts[tag]["children"] if c["type"] == "Group"]
            assert len(ghost_links) == len(want)
            for node in ghost_links:
                got = np.array(node["matrix"]).reshape(4, 4).T
                assert np.allclose(got, want[node["name"].split("__")[-1]], atol=1e-9), tag
        line = parts["path"]
        assert line["type"] == "Line"
        assert material[line["material"]]["type"] == "LineDashedMaterial"
        attrs = geometry[line["geometry"]]["data"]["attributes"]
        assert np.allclose(_floats(attrs["position"]), tool_path, atol=2e-6)
        along = _floats(attrs["lineDistance"])[:, 0]
        assert along[0] == 0 and np.all(np.diff(along) >= 0)
        dots = parts["waypoints"]
        assert dots["type"] == "Points"
        dot_xyz = _floats(geometry[dots["geometry"]]["data"]["attributes"]["position"])
        assert np.allclose(dot_xyz, _tool(robot, UR5_WAYPOINTS), atol=2e-6)
        trace = _floats(geometry[parts["trace"]["geometry"]]["data"]["attributes"]["position"])
        assert np.allclose(trace[[0, -1]], _tool(robot, q[[0, -1]]), atol=2e-6)
        assert trace.shape[0] == (frames.times.size - 1) * scene.TRACE_REFINE + 1
    numbers = _object(built.commands, scene.LABELS_PATH)["object"]["children"]
    assert sorted(n["name"] for n in numbers if "__number" in n["name"]) == sorted(
        f"{arm}__number{k}" for arm in built.arm_names for k in (2, 3)
    )
    plain = scene.build_scene(robot, frames, goal, SCHEMES[:2], rgbs)
    for arm in _object(plain.commands, scene.ARMS_PATH)["object"]["children"]:
        parts = {c["name"].split("__", 1)[1] for c in arm["children"]}
        assert not parts & {"via2", "via3", "path", "waypoints", "trace"}


def test_bad_path_for_the_page_is_refused(tmp_path, robots) -> None:
    """A path of another number of joints, or something that is not a path, is a VizError
    before any page is written."""
    from timescale.plan.path import LinePath

    robot = robots["ur5"]
    path, tracks = _ur5_blend()
    with pytest.raises(viz.VizError, match="a path of 2 joints, but the robot has 6"):
        viz.record_html(robot, tracks, tmp_path / "x.html", along=LinePath.between([0, 0], [1, 1]))
    with pytest.raises(viz.VizError, match="along must be a JointPath"):
        viz.record_html(robot, tracks, tmp_path / "x.html", along=UR5_WAYPOINTS)
    assert not (tmp_path / "x.html").exists()


@needs_chromium
def test_screenshot_shows_the_tool_path_and_the_waypoint_ghosts(tmp_path, robots) -> None:
    """In Chromium, the page along the blend shows the tool's dashed path (pixels of
    PATH_RGB) and the waypoints' ghosts (magenta-ish) where the same page without the path
    shows the background; both at the end of the motion, the arm in its goal ghost."""
    robot = robots["ur5"]
    path, tracks = _ur5_blend()
    opts = {"fps": FPS, "background": BACKGROUND, "grid": False, "goal": UR5_WAYPOINTS[-1]}
    with_path = viz.record_html(robot, tracks[:1], tmp_path / "path.html", along=path, **opts)
    without = viz.record_html(robot, tracks[:1], tmp_path / "plain.html", **opts)
    a = _pixels(viz.screenshot(with_path, tmp_path / "a.png", size=(800, 600), at=5.0))[120:]
    b = _pixels(viz.screenshot(without, tmp_path / "b.png", size=(800, 600), at=5.0))[120:]
    free = _near(b, BACKGROUND, 4.5 / 255)  # nothing drawn there without the path
    line = int((_near(a, scene.PATH_RGB, 0.1) & free).sum())
    ghosts = int((_ghostly(a) & free).sum())
    print(f"\non the plain page's background: {line} path pixels, {ghosts} ghost pixels")
    assert line > 150 and ghosts > 2000  # measured: 609 and 4915
