"""Meshcat views of arm motions: a self-contained HTML export, a live viewer, a headless screenshot.

Every function takes the :class:`~timescale.model.robot.Robot` and a list of *tracks*, one per scheme
(e.g. tracking, dahl_nielsen, time_scaling): ``(t, q)`` with ``t`` [s] of shape (N,), strictly
increasing, and ``q`` [rad or m] of shape (N, n). The arms are drawn side by side along the world
y axis (one per track, each on a colour-coded disc under a label of the same colour), all on one
clock, and a translucent ghost of the arm (plus a small frame at its end effector) marks the goal.

* :func:`record_html` writes one self-contained HTML file (Meshcat's JavaScript, the meshes and a
  ``meshcat.animation`` clip resampled at ``fps``) that plays offline, looping, with Meshcat's
  animation controls ("Open Controls" → Animations: play, pause, scrub, time scale).
* :func:`view_live` streams the same scene to a live Meshcat server in real time until Ctrl-C.
* :func:`screenshot` renders an exported HTML file in real headless Chromium to a PNG.

Meshcat, Pinocchio's visualizer and matplotlib are imported lazily inside these functions, so
``import timescale`` (and even ``import timescale.show.viz``) stays light.

Implementation notes (meshcat 0.3.2, pinocchio 4.x):

* ``meshcat.Visualizer()`` starts a ZeroMQ/Tornado server as a subprocess; exporting needs no
  browser (``static_html()`` asks that server for the scene). The server is always killed and
  reaped afterwards (meshcat's own ``Visualizer.close()`` raises ``AttributeError`` in 0.3.2).
* Collada (``.dae``) meshes are *not* sent as Collada files: meshcat 0.3.2's in-browser loader
  drops parts of multi-material files (the UR5's black joint housings vanish), and the triangles
  coal loaded for Pinocchio are scrambled in the same parts. :func:`read_collada` reads them
  here instead (per material, with the file's colours and normals), checked against coal's box
  so that they sit where Pinocchio's kinematics put them; a file it cannot read falls back to
  coal's triangles. STL/OBJ meshes and URDF primitives go through
  :class:`pinocchio.visualize.MeshcatVisualizer` unchanged; meshes resolve through
  ``robot.package_dirs`` when the robot is loaded. A robot without visual geometry is drawn as a
  stick figure of its joints.
* Meshcat's own 20 m grid is replaced by a grid under the scene (its lines that pass behind the
  camera vanish in software WebGL), and the scene is shifted so that its centre is the point
  meshcat's orbit controls turn about.
"""

from __future__ import annotations

import contextlib
import io
import math
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import webbrowser
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from timescale.exceptions import TimescaleError

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from timescale.model.robot import Robot

#: Where :func:`screenshot` looks for Chromium (Debian's package; see ``.ci/browser.sh``).
CHROMIUM = "/usr/bin/chromium"

#: A colour: ``"#rrggbb"``, a matplotlib name (``"tab:red"``) or 3/4 floats in [0, 1].
Color = str | Sequence[float]

#: Scheme colours shared with :mod:`timescale.show.plots`.
SCHEME_COLORS: dict[str, str] = {
    "tracking": "tab:red",
    "dahl_nielsen": "tab:blue",
    "time_scaling": "tab:green",
}
_TAB10 = {
    "tab:blue": "#1f77b4",
    "tab:orange": "#ff7f0e",
    "tab:green": "#2ca02c",
    "tab:red": "#d62728",
    "tab:purple": "#9467bd",
    "tab:brown": "#8c564b",
    "tab:pink": "#e377c2",
    "tab:gray": "#7f7f7f",
    "tab:olive": "#bcbd22",
    "tab:cyan": "#17becf",
}
_CYCLE = ("tab:blue", "tab:red", "tab:green", "tab:purple", "tab:brown", "tab:pink")

#: The ghost marking the goal configuration: RGBA (gold, apart from the schemes' red/blue/green).
GHOST_RGBA = (0.98, 0.72, 0.10, 0.38)
#: Default background gradient (top, bottom), RGB in [0, 1].
DEFAULT_BACKGROUND = ((0.97, 0.98, 1.0), (0.70, 0.74, 0.80))
#: Colour given to Collada meshes that had no URDF colour (Pinocchio's 0.9 grey is too pale).
_DAE_DEFAULT_RGBA = (0.68, 0.70, 0.74, 1.0)

_VFOV_DEG = 75.0  # meshcat's default PerspectiveCamera
_ASPECT = 4.0 / 3.0  # framing is computed for the narrower of the usual windows
_ZMQ_TIMEOUT_MS = 120_000


class VizError(TimescaleError, ValueError):
    """Bad input to a viewer function (tracks, fps, goal, labels, colours)."""


class BrowserNotFoundError(TimescaleError, FileNotFoundError):
    """Headless Chromium is not installed where :func:`screenshot` looks."""


class ScreenshotError(TimescaleError, RuntimeError):
    """Chromium ran but produced no PNG (or timed out)."""


class MeshcatServerError(TimescaleError, RuntimeError):
    """The meshcat server subprocess did not start or did not answer."""


# ---- public API ---------------------------------------------------------------------------
def record_html(
    robot: Robot,
    tracks: Sequence[tuple[ArrayLike, ArrayLike]],
    path: str | os.PathLike[str],
    *,
    fps: float = 30.0,
    goal: ArrayLike | None = None,
    labels: Sequence[str] | None = None,
    offset: float | None = None,
    colors: Sequence[Color] | None = None,
    tint: bool | None = None,
    loop: bool = True,
    hold: float = 0.5,
    view: tuple[float, float] | None = None,
    background: Color | tuple[Color, Color] | None = None,
    grid: bool = True,
    title: str | None = None,
) -> Path:
    """Export the motion(s) as one self-contained HTML file that plays offline in a browser.

    Args:
        robot: the arm (its ``visual_model`` meshes resolve through ``robot.package_dirs``).
        tracks: one ``(t, q)`` per scheme: ``t`` [s] shape (N,) strictly increasing, ``q``
            [rad or m] shape (N, n). Shown side by side on one clock; a track that ends first
            holds its last configuration.
        path: the ``.html`` file to write (atomically: a temporary file in the same folder,
            then :func:`os.replace`; parent folders are created).
        fps: frame rate [1/s] of the animation the tracks are resampled at (linear interpolation).
        goal: goal configuration [rad or m], shape (n,): drawn as a translucent ghost of the arm
            with a small frame at its end effector, next to every arm. ``None``: no ghost.
        labels: one name per track (default: none for one track, "1", "2", ... otherwise).
        offset: spacing [m] of the arms along the world y axis; ``None`` picks one from the
            swept volume so the arms never overlap; ``0`` overlays them (then tinted).
        colors: one colour per track (default: the :data:`SCHEME_COLORS` of a label, else the
            tab10 cycle); used for the label, the disc under the base and a tint.
        tint: paint each arm in its colour (default: only when ``offset == 0`` and several
            tracks overlap); otherwise arms keep their URDF colours.
        loop: play in a loop (else once, then stop); either way it starts on load.
        hold: pause [s] at the start and at the end of the clip.
        view: camera ``(azimuth, elevation)`` [deg], azimuth from +x towards +y; default: a
            3/4 view, or square onto the plane of motion of an arm whose joint axes are all
            parallel and horizontal. The distance is chosen so that everything swept fits in a
            4:3 window.
        background: a colour, or ``(top, bottom)`` for a gradient; default light grey-blue.
        grid: show Meshcat's ground grid (at z = 0 of the robot's world).
        title: HTML page title and legend heading (default: the robot's name).

    Returns:
        The path written.

    Raises:
        VizError: on malformed tracks, goal, labels, colours or fps.
        MeshcatServerError: if the meshcat server subprocess fails.
    """
    fps = _check_fps(fps)
    checked = _check_tracks(robot, tracks)
    q_goal = None if goal is None else _check_goal(robot, goal)
    names = _labels(labels, len(checked))
    rgbs = _colors(colors, names, len(checked))
    times, frames = _resample(checked, fps, hold)
    out = Path(path)
    with _meshcat_session() as vis:
        scene = _Scene(
            vis, robot, frames, q_goal, names, rgbs, offset, tint, view, background, grid
        )
        scene.animate(times, fps, loop)
        html = _request_static_html(vis)
    html = _decorate_html(html, title or robot.name, names, rgbs, q_goal is not None)
    _atomic_write_text(out, html)
    return out


def view_live(
    robot: Robot,
    tracks: Sequence[tuple[ArrayLike, ArrayLike]],
    *,
    goal: ArrayLike | None = None,
    loop: bool = True,
    rate: float = 1.0,
    open_browser: bool = False,
    labels: Sequence[str] | None = None,
    offset: float | None = None,
    fps: float = 30.0,
    hold: float = 0.5,
    wait_for_browser: bool | None = None,
) -> None:
    """Play the motion(s) in a live Meshcat viewer in real time, looping until Ctrl-C.

    Starts a meshcat server, prints its URL, builds the same scene as :func:`record_html`
    (arms side by side, ghost at ``goal``) and streams the configurations at ``fps`` frames per
    second of motion time, ``rate`` times real time. Ctrl-C (``KeyboardInterrupt``) ends it
    cleanly; the server subprocess is always killed on exit.

    Args:
        robot: the arm.
        tracks: one ``(t [s] shape (N,), q shape (N, n))`` per scheme.
        goal: goal configuration shape (n,) drawn as a ghost, or ``None``.
        loop: replay forever (until Ctrl-C); else play once and return.
        rate: playback speed (1.0 = real time; 0.5 = slow motion).
        open_browser: also open the URL in the default web browser.
        labels, offset: as in :func:`record_html`.
        fps: frame rate [1/s] of the stream.
        hold: pause [s] at each end of every loop.
        wait_for_browser: block until a browser is connected before playing (default: only when
            ``loop`` is False, so a single run is not played to nobody).
    """
    fps = _check_fps(fps)
    if not (isinstance(rate, int | float) and math.isfinite(rate) and rate > 0):
        raise VizError(f"rate must be a positive number, got {rate!r}")
    checked = _check_tracks(robot, tracks)
    q_goal = None if goal is None else _check_goal(robot, goal)
    names = _labels(labels, len(checked))
    rgbs = _colors(None, names, len(checked))
    times, frames = _resample(checked, fps, hold)
    with _meshcat_session() as vis:
        url = vis.url()
        print(f"Meshcat viewer: {url}  (Ctrl-C to stop)", flush=True)
        if open_browser:
            webbrowser.open(url, new=2)
        try:
            scene = _Scene(vis, robot, frames, q_goal, names, rgbs, offset, None, None, None, True)
            if wait_for_browser if wait_for_browser is not None else not loop:
                print("waiting for a browser to connect ...", flush=True)
                vis.wait()
            dt = 1.0 / (fps * rate)
            while True:
                start = time.perf_counter()
                for k in range(len(times)):
                    scene.display(k)
                    delay = start + (k + 1) * dt - time.perf_counter()
                    if delay > 0:
                        time.sleep(delay)
                if not loop:
                    break
        except KeyboardInterrupt:
            print("\nstopped.", flush=True)


def screenshot(
    html_path: str | os.PathLike[str],
    png_path: str | os.PathLike[str],
    *,
    size: tuple[int, int] = (1024, 768),
    wait_ms: int = 1000,
    at: float | None = None,
    chromium: str | os.PathLike[str] | None = None,
    timeout: float = 180.0,
) -> Path:
    """Render an HTML file (e.g. from :func:`record_html`) in headless Chromium to a PNG.

    Runs real Chromium (``/usr/bin/chromium``, or ``chromium`` / ``$TIMESCALE_CHROMIUM``) with a
    fresh profile, WebGL on SwiftShader (software), no network services, and Chromium's virtual
    time: the page's clock (hence the animation) advances ``wait_ms`` of virtual time, however
    long the meshes take to parse, then the window is captured.

    Args:
        html_path: the page to render (a local file).
        png_path: the PNG to write (atomically; parent folders are created).
        size: window ``(width, height)`` [px].
        wait_ms: virtual time [ms] the page runs before the capture. A playing animation keeps
            Chromium rendering frames in software, so this costs wall time too.
        at: show the motion paused at this time [s] of the clip (through the ``#t=`` fragment
            that :func:`record_html` pages understand), for a reproducible picture; ``None``
            captures whatever the page shows after ``wait_ms`` (the animation playing).
        chromium: the Chromium executable (default :data:`CHROMIUM`).
        timeout: wall-clock limit [s] for Chromium.

    Returns:
        The PNG path.

    Raises:
        BrowserNotFoundError: if Chromium is not installed (``bash .ci/browser.sh`` installs it).
        ScreenshotError: if Chromium fails, times out or writes no PNG.
    """
    exe = _find_chromium(chromium)
    html = Path(html_path).resolve()
    if not html.is_file():
        raise FileNotFoundError(f"no such HTML file: '{html}'")
    width, height = (int(v) for v in size)
    if width <= 0 or height <= 0:
        raise VizError(f"size must be two positive integers, got {size!r}")
    out = Path(png_path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp_name = tempfile.mkstemp(prefix=f".{out.stem}.", suffix=".png", dir=out.parent)
    os.close(fd)
    tmp = Path(tmp_name)
    tmp.unlink()  # Chromium must create it: an empty file left behind would look like success
    try:
        with tempfile.TemporaryDirectory(prefix="timescale-chromium-") as profile:
            cmd = [
                exe,
                *chromium_flags(profile),
                f"--screenshot={tmp}",
                f"--window-size={width},{height}",
                f"--virtual-time-budget={int(wait_ms)}",
                html.as_uri() + ("" if at is None else f"#t={float(at):.6g}"),
            ]
            code, log = _run_chromium(cmd, timeout)
        if code != 0 or not tmp.is_file() or tmp.stat().st_size == 0:
            tail = "\n".join(log.strip().splitlines()[-8:])
            raise ScreenshotError(f"chromium exited with code {code} and wrote no PNG:\n{tail}")
        with tmp.open("rb") as fh:
            if fh.read(8) != b"\x89PNG\r\n\x1a\n":
                raise ScreenshotError(f"chromium wrote a file that is not a PNG: '{tmp}'")
        os.replace(tmp, out)
    finally:
        tmp.unlink(missing_ok=True)
    return out


def chromium_flags(profile_dir: str | os.PathLike[str]) -> list[str]:
    """The command-line flags :func:`screenshot` passes to headless Chromium.

    ``--use-angle=swiftshader --enable-unsafe-swiftshader`` give WebGL without a GPU (newer
    Chromium no longer falls back to SwiftShader for WebGL on its own);
    ``--run-all-compositor-stages-before-draw`` keeps virtual time from running while the page
    is still busy (without it, a scene that takes longer to load than the budget and then stops
    drawing, e.g. paused with ``at``, is never captured: Chromium waits forever); the rest keep
    Chromium off the network and out of the user's profile.
    """
    return [
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--use-angle=swiftshader",
        "--enable-unsafe-swiftshader",
        "--disable-quic",
        "--no-first-run",
        "--no-default-browser-check",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--disable-extensions",
        "--disable-dev-shm-usage",
        "--hide-scrollbars",
        "--force-device-scale-factor=1",
        "--run-all-compositor-stages-before-draw",
        f"--user-data-dir={os.fspath(profile_dir)}",
    ]


# ---- input checks -------------------------------------------------------------------------
def _check_fps(fps: float) -> float:
    try:
        value = float(fps)
    except (TypeError, ValueError):
        raise VizError(f"fps must be a positive number, got {fps!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise VizError(f"fps must be a positive number, got {fps!r}")
    return value


def _check_tracks(
    robot: Robot, tracks: Sequence[tuple[ArrayLike, ArrayLike]]
) -> list[tuple[np.ndarray, np.ndarray]]:
    first = tracks[0] if isinstance(tracks, tuple) and len(tracks) == 2 else None
    if isinstance(first, np.ndarray) and first.ndim == 1:
        raise VizError("tracks must be a list of (t, q) pairs; wrap a single one as [(t, q)]")
    if len(tracks) == 0:
        raise VizError("no tracks to show")
    out: list[tuple[np.ndarray, np.ndarray]] = []
    for i, item in enumerate(tracks):
        try:
            t_raw, q_raw = item
            t = np.asarray(t_raw, dtype=float)
            q = np.asarray(q_raw, dtype=float)
        except (TypeError, ValueError):
            raise VizError(f"track {i}: expected a pair (t, q) of numeric arrays") from None
        if q.ndim == 1 and robot.n == 1:
            q = q[:, None]
        if t.ndim != 1 or t.size == 0:
            raise VizError(f"track {i}: t must have shape (N,) with N >= 1, got {t.shape}")
        if q.shape != (t.size, robot.n):
            raise VizError(
                f"track {i}: q must have shape (N, n) = ({t.size}, {robot.n}), got {q.shape}"
            )
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(q))):
            raise VizError(f"track {i}: t and q must be finite")
        if t.size > 1 and not np.all(np.diff(t) > 0):
            raise VizError(f"track {i}: t must be strictly increasing")
        out.append((t, q))
    return out


def _check_goal(robot: Robot, goal: ArrayLike) -> np.ndarray:
    q = np.asarray(goal, dtype=float).reshape(-1)
    if q.shape != (robot.n,) or not np.all(np.isfinite(q)):
        raise VizError(f"goal must be {robot.n} finite numbers, got {np.asarray(goal).tolist()}")
    return q


def _labels(labels: Sequence[str] | None, count: int) -> list[str]:
    if labels is None:
        return [""] if count == 1 else [str(i + 1) for i in range(count)]
    if isinstance(labels, str) or len(labels) != count:
        raise VizError(f"labels must be a list of {count} names, got {labels!r}")
    return [str(x) for x in labels]


def _colors(colors: Sequence[Color] | None, names: Sequence[str], count: int) -> list[np.ndarray]:
    if colors is None:
        picked: list[Color] = []
        used: set[str] = set()
        for name in names:
            c = SCHEME_COLORS.get(name)
            if c is None or c in used:
                c = next((x for x in _CYCLE if x not in used), _CYCLE[len(picked) % len(_CYCLE)])
            used.add(c)
            picked.append(c)
        return [to_rgb(c) for c in picked]
    if isinstance(colors, str) or len(colors) != count:
        raise VizError(f"colors must be a list of {count} colours, got {colors!r}")
    return [to_rgb(c) for c in colors]


def to_rgb(color: Color) -> np.ndarray:
    """A colour (``"#rrggbb"``, ``"tab:red"``, any matplotlib name, or floats) as RGB, shape (3,)."""
    if isinstance(color, str):
        text = _TAB10.get(color, color)
        m = re.fullmatch(r"#?([0-9a-fA-F]{6})", text)
        if m:
            return np.array([int(m.group(1)[i : i + 2], 16) / 255.0 for i in (0, 2, 4)])
        try:
            from matplotlib.colors import to_rgb as mpl_to_rgb

            return np.array(mpl_to_rgb(text), dtype=float)
        except (ImportError, ValueError):
            raise VizError(f"unknown colour {color!r}") from None
    arr = np.asarray(color, dtype=float).reshape(-1)
    if arr.size not in (3, 4) or not np.all((arr >= 0) & (arr <= 1)):
        raise VizError(f"a colour is 3 or 4 numbers in [0, 1], got {list(arr)}")
    return arr[:3].copy()


# ---- resampling ---------------------------------------------------------------------------
def _resample(
    tracks: Sequence[tuple[np.ndarray, np.ndarray]], fps: float, hold: float
) -> tuple[np.ndarray, list[np.ndarray]]:
    """Common frame times [s] (K,) from 0, and each track's q at them, shape (K, n).

    The clock starts at the earliest ``t[0]``; ``hold`` [s] of stillness precede and follow.
    """
    if not (math.isfinite(hold) and hold >= 0):
        raise VizError(f"hold must be a non-negative number of seconds, got {hold!r}")
    t0 = min(float(t[0]) for t, _ in tracks)
    t1 = max(float(t[-1]) for t, _ in tracks)
    duration = (t1 - t0) + 2.0 * hold
    count = max(int(math.ceil(duration * fps - 1e-9)), 0) + 1
    if count > 200_000:
        raise VizError(f"{count} frames at fps={fps:g}: lower fps or shorten the tracks")
    times = np.arange(count) / fps
    motion_t = times + t0 - hold
    frames = []
    for t, q in tracks:
        if t.size == 1:
            frames.append(np.repeat(q[:1], count, axis=0))
            continue
        cols = [np.interp(motion_t, t, q[:, j]) for j in range(q.shape[1])]
        frames.append(np.stack(cols, axis=1))
    return times, frames


# ---- meshcat server -----------------------------------------------------------------------
@contextlib.contextmanager
def _meshcat_session() -> Iterator[Any]:
    """A ``meshcat.Visualizer`` on its own server subprocess, killed and reaped on exit."""
    _import_meshcat()
    import meshcat
    import zmq

    try:
        with contextlib.redirect_stdout(io.StringIO()):  # meshcat prints its URL on start
            vis = meshcat.Visualizer()
    except RuntimeError as exc:
        raise MeshcatServerError(f"the meshcat server did not start: {exc}") from None
    window = vis.window
    try:
        window.zmq_socket.setsockopt(zmq.RCVTIMEO, _ZMQ_TIMEOUT_MS)
        window.zmq_socket.setsockopt(zmq.SNDTIMEO, _ZMQ_TIMEOUT_MS)
        yield vis
    except zmq.Again:
        raise MeshcatServerError(
            f"the meshcat server did not answer within {_ZMQ_TIMEOUT_MS / 1000:g} s"
        ) from None
    finally:
        _shutdown(window)


def _shutdown(window: Any) -> None:
    with contextlib.suppress(Exception):
        window.zmq_socket.close(linger=0)
    proc = getattr(window, "server_proc", None)
    if proc is None:
        return
    if proc.poll() is None:
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(proc.pid, signal.SIGKILL)  # meshcat starts it in a session of its own
        with contextlib.suppress(ProcessLookupError):
            proc.kill()
    with contextlib.suppress(subprocess.TimeoutExpired):
        proc.wait(timeout=10)
    for stream in (proc.stdout, proc.stderr):
        if stream is not None:
            with contextlib.suppress(OSError):
                stream.close()


def _request_static_html(vis: Any) -> str:
    html = vis.static_html()
    if not isinstance(html, str) or "MeshCat.Viewer" not in html:
        raise MeshcatServerError("the meshcat server returned no scene")
    return html


# ---- the scene ----------------------------------------------------------------------------
def _import_meshcat() -> None:
    """Import meshcat without its pyzmq deprecation warning (zmq.eventloop.ioloop)."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        import meshcat.servers.zmqserver  # noqa: F401


def _meshcat_parts() -> dict[str, Any]:
    """Meshcat/Pinocchio classes, imported on first use (kept out of ``import timescale``)."""
    _import_meshcat()
    import meshcat.geometry as mg
    import pinocchio as pin
    from meshcat.animation import Animation, AnimationClip, AnimationTrack
    from pinocchio.visualize import MeshcatVisualizer

    class PlaneGeometry(mg.Geometry):  # type: ignore[misc]
        """three.js PlaneGeometry: a width x height rectangle in the local x-y plane."""

        def __init__(self, width: float, height: float) -> None:
            super().__init__()
            self.width = width
            self.height = height

        def lower(self, object_data: Any) -> dict[str, Any]:
            return {
                "uuid": self.uuid,
                "type": "PlaneGeometry",
                "width": self.width,
                "height": self.height,
                "widthSegments": 1,
                "heightSegments": 1,
            }

    class MeshGeometry(mg.Geometry):  # type: ignore[misc]
        """An indexed triangle mesh with optional per-vertex normals (three.js BufferGeometry)."""

        def __init__(
            self, vertices: np.ndarray, faces: np.ndarray, normals: np.ndarray | None
        ) -> None:
            super().__init__()
            self.vertices = np.asarray(vertices, dtype=np.float32)
            self.faces = np.asarray(faces, dtype=np.uint32)
            self.normals = None if normals is None else np.asarray(normals, dtype=np.float32)

        def lower(self, object_data: Any) -> dict[str, Any]:
            attrs = {"position": mg.pack_numpy_array(self.vertices.T)}
            if self.normals is not None:
                attrs["normal"] = mg.pack_numpy_array(self.normals.T)
            return {
                "uuid": self.uuid,
                "type": "BufferGeometry",
                "data": {"attributes": attrs, "index": mg.pack_numpy_array(self.faces.T)},
            }

    return {
        "MeshGeometry": MeshGeometry,
        "mg": mg,
        "pin": pin,
        "Animation": Animation,
        "AnimationClip": AnimationClip,
        "AnimationTrack": AnimationTrack,
        "MeshcatVisualizer": MeshcatVisualizer,
        "PlaneGeometry": PlaneGeometry,
    }


@dataclass
class _Node:
    name: str  # meshcat path below /meshcat
    index: int  # geometry index in the display model
    scale: np.ndarray  # mesh scale (3,) that set_transform applies (1 where baked in)
    moving: bool  # attached to a joint (else to the fixed base)


@dataclass
class _Arm:
    nodes: list[_Node]
    frames: np.ndarray  # (K, n)


@dataclass
class MeshPart:
    """One material group of a Collada mesh, in its geometry object's frame."""

    vertices: np.ndarray  # (k, 3) [m], mesh scale applied
    normals: np.ndarray | None  # (k, 3) unit, or None (the browser computes them)
    faces: np.ndarray  # (m, 3) vertex indices
    rgba: tuple[float, ...]  # 4 floats in [0, 1]


class _Scene:
    """Arms side by side, ghosts, labels, discs and camera, loaded into a meshcat Visualizer."""

    def __init__(
        self,
        vis: Any,
        robot: Robot,
        frames: Sequence[np.ndarray],
        goal: np.ndarray | None,
        labels: Sequence[str],
        rgbs: Sequence[np.ndarray],
        offset: float | None,
        tint: bool | None,
        view: tuple[float, float] | None,
        background: Color | tuple[Color, Color] | None,
        grid: bool,
    ) -> None:
        parts = _meshcat_parts()
        self.parts = parts
        self.vis = vis
        self.model = robot.model
        self.data = robot.model.createData()
        self.gmodel, self.mesh_parts = _display_geometry(robot)
        self.gdata = self.gmodel.createData()
        count = len(frames)

        # points swept by one arm's geometry (robot frame): the spacing along y, the framing
        clouds = [self._swept_points(f) for f in frames]
        if goal is not None:
            clouds.append(self._swept_points(goal[None, :]))
        cloud = np.vstack(clouds)
        lo, hi = cloud.min(axis=0), cloud.max(axis=0)
        size = float(np.max(hi - lo))
        if offset is None:
            spacing = float(hi[1] - lo[1]) + max(0.15, 0.15 * size)
        else:
            spacing = float(offset)
            if not math.isfinite(spacing):
                raise VizError(f"offset must be a finite number of metres, got {offset!r}")
        shifts = [np.array([0.0, (i - (count - 1) / 2.0) * spacing, 0.0]) for i in range(count)]
        tinted = (count > 1 and spacing == 0.0) if tint is None else bool(tint)
        reach = max(float(np.max(np.abs(np.r_[lo[:2], hi[:2]]))), 0.1)
        disc_radius = float(np.clip(0.3 * reach, 0.12, 0.4))
        label_w = float(np.clip(0.9 * spacing if spacing > 0 else 0.8, 0.4, 1.2))
        label_z = float(hi[2]) + 0.04 * size + 0.04

        if view is None:
            normal = _plane_normal(robot)
            if normal is not None:  # a planar arm: look square at its plane of motion
                view = (math.degrees(math.atan2(normal[1], normal[0])), 8.0)
            else:
                view = (35.0, 22.0) if count == 1 else (20.0, 20.0)
        azimuth, elevation = (math.radians(float(v)) for v in view)
        right = np.array([-math.sin(azimuth), math.cos(azimuth), 0.0])

        # everything drawn, in the robot's world frame, for the framing
        pts = [cloud + s for s in shifts]
        for i, s in enumerate(shifts):
            ring = [[disc_radius * c, disc_radius * d, 0.0] for c in (-1, 1) for d in (-1, 1)]
            pts.append(np.array(ring) + s)
            if labels[i]:
                top = np.array([0.0, 0.0, label_z + label_w / 4.0])
                pts.append(np.array([top + s + right * label_w / 2, top + s - right * label_w / 2]))
        everything = np.vstack(pts)
        target, cam = _frame_camera(everything, azimuth, elevation)

        # the whole scene is shifted so that the target is the world origin, which is the
        # point meshcat's orbit controls look at and turn about
        vis.set_transform(_translation(-target))
        # meshcat's own 20 m grid is hidden: its lines that pass behind the camera vanish in
        # software WebGL; a grid under the scene replaces it
        vis["/Grid"].set_property("visible", False)
        vis["/Axes"].set_property("visible", False)
        if grid:
            self._ground_grid(everything)
        top_rgb, bottom_rgb = _background(background)
        vis["/Background"].set_property("top_color", [float(x) for x in top_rgb])
        vis["/Background"].set_property("bottom_color", [float(x) for x in bottom_rgb])
        # the camera lives in meshcat's y-up "rotated" frame: (x, y, z)_world -> (x, z, -y)
        vis["/Cameras/default/rotated/<object>"].set_property(
            "position", [float(cam[0]), float(cam[2]), float(-cam[1])]
        )

        mg = parts["mg"]
        self.arms: list[_Arm] = []
        for i in range(count):
            root = f"arm{i}" + (f"_{_slug(labels[i])}" if labels[i] else "")
            vis[root].set_transform(_translation(shifts[i]))
            color = (*map(float, rgbs[i]), 1.0) if tinted else None
            nodes = self._load(f"{root}/robot", color)
            self.arms.append(_Arm(nodes, frames[i]))
            self._pose(nodes, frames[i][0])
            if goal is not None:
                ghost = self._load(f"{root}/goal", GHOST_RGBA, moving_only=True)
                self._pose(ghost, goal)
                tip = self._tip_placement(goal)
                vis[f"{root}/goal/target"].set_object(mg.triad(0.12 * max(reach, 0.3)))
                vis[f"{root}/goal/target"].set_transform(tip)
            if count > 1 or labels[i]:
                disc = mg.Cylinder(0.004, radius=disc_radius)
                vis[f"{root}/disc"].set_object(
                    disc, mg.MeshPhongMaterial(color=_hex(rgbs[i]), opacity=0.85)
                )
                vis[f"{root}/disc"].set_transform(_rot_x_90() @ _translation([0, 0.002, 0]))
            if labels[i]:
                self._label(f"{root}/label", labels[i], rgbs[i], label_z, label_w, azimuth)

    # -- geometry helpers
    def _load(
        self, root: str, color: tuple[float, ...] | None, moving_only: bool = False
    ) -> list[_Node]:
        """Send one copy of the arm under ``root``; ``color`` (RGBA) overrides the materials.

        Primitives, STL/OBJ and unreadable Collada meshes go through Pinocchio's
        ``MeshcatVisualizer``; Collada meshes read here are sent one node child per material.
        """
        pin, mg = self.parts["pin"], self.parts["mg"]
        nodes: list[_Node] = []
        to_pinocchio = pin.GeometryModel()
        for k, go in enumerate(self.gmodel.geometryObjects):
            moving = go.parentJoint != 0
            if moving_only and not moving:
                continue  # the ghost: no second copy of the fixed base
            name = f"{root}/visuals/{go.name}"
            parts = self.mesh_parts.get(go.name)
            if parts is None:
                to_pinocchio.addGeometryObject(go)
                nodes.append(_Node(name, k, np.array(go.meshScale, dtype=float), moving))
                continue
            nodes.append(_Node(name, k, np.ones(3), moving))
            for j, part in enumerate(parts):
                rgba = part.rgba if color is None else color
                material = mg.MeshPhongMaterial(
                    color=_hex(np.asarray(rgba[:3])),
                    opacity=float(rgba[3]),
                    transparent=bool(rgba[3] < 1.0),
                )
                geometry = self.parts["MeshGeometry"](part.vertices, part.faces, part.normals)
                self.vis[name if j == 0 else f"{name}/part{j}"].set_object(geometry, material)
        if to_pinocchio.ngeoms:
            viz = self.parts["MeshcatVisualizer"](self.model, None, to_pinocchio)
            viz.initViewer(viewer=self.vis)
            with _quiet_warnings():
                viz.loadViewerModel(
                    rootNodeName=root, visual_color=None if color is None else list(color)
                )
        return nodes

    def _pose(self, nodes: Sequence[_Node], q: np.ndarray) -> None:
        """Place ``nodes`` at configuration ``q`` (one set_transform each)."""
        oMg = self._placements(q)
        for node in nodes:
            T = np.asarray(oMg[node.index].homogeneous) @ np.diag([*node.scale, 1.0])
            self.vis[node.name].set_transform(T)

    def _placements(self, q: np.ndarray) -> list[Any]:
        pin = self.parts["pin"]
        pin.forwardKinematics(self.model, self.data, q)
        pin.updateGeometryPlacements(self.model, self.data, self.gmodel, self.gdata)
        return list(self.gdata.oMg)

    def _swept_points(self, qs: np.ndarray) -> np.ndarray:
        """Corners [m] of every geometry's box over configurations ``qs`` (m, n): shape (M, 3)."""
        boxes = []
        for go in self.gmodel.geometryObjects:
            geom = go.geometry
            geom.computeLocalAABB()
            a, b = np.array(geom.aabb_local.min_), np.array(geom.aabb_local.max_)
            if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))) or np.any(b - a > 1e3):
                a, b = -np.full(3, 0.02), np.full(3, 0.02)
            boxes.append(
                np.array(
                    [[x, y, z] for x in (a[0], b[0]) for y in (a[1], b[1]) for z in (a[2], b[2])]
                )
            )
        step = max(1, len(qs) // 120)
        pts = []
        for q in [*qs[::step], qs[-1]]:
            for M, corners in zip(self._placements(q), boxes, strict=True):
                pts.append(corners @ np.asarray(M.rotation).T + np.asarray(M.translation))
        return np.vstack(pts)

    def _ground_grid(self, points: np.ndarray) -> None:
        """Grey lines at z = 0 under the scene, on a round spacing, a margin around ``points``."""
        mg = self.parts["mg"]
        lo, hi = points[:, :2].min(axis=0), points[:, :2].max(axis=0)
        margin = 0.1 * float(np.max(hi - lo)) + 0.15
        lo, hi = lo - margin, hi + margin
        step = next(d for d in (0.1, 0.25, 0.5, 1.0, 2.0, 5.0) if np.max(hi - lo) / d <= 40)
        lo, hi = np.floor(lo / step) * step, np.ceil(hi / step) * step
        segs = []
        for x in np.arange(lo[0], hi[0] + step / 2, step):
            segs += [[x, lo[1], 0.0], [x, hi[1], 0.0]]
        for y in np.arange(lo[1], hi[1] + step / 2, step):
            segs += [[lo[0], y, 0.0], [hi[0], y, 0.0]]
        geometry = mg.PointsGeometry(np.array(segs, dtype=np.float32).T)
        material = mg.LineBasicMaterial(color=0x8A8F99, transparent=True, opacity=0.6)
        self.vis["ground_grid"].set_object(mg.LineSegments(geometry, material))

    def _tip_placement(self, q: np.ndarray) -> np.ndarray:
        pin = self.parts["pin"]
        last = self.model.njoints - 1
        fid = max(
            (i for i, f in enumerate(self.model.frames) if f.parentJoint == last), default=None
        )
        pin.forwardKinematics(self.model, self.data, q)
        if fid is None:
            return np.asarray(self.data.oMi[last].homogeneous)
        pin.updateFramePlacements(self.model, self.data)
        return np.asarray(self.data.oMf[fid].homogeneous)

    def _label(
        self,
        node: str,
        text: str,
        rgb: np.ndarray,
        z: float,
        width: float,
        azimuth: float,
    ) -> None:
        mg = self.parts["mg"]
        height = width / 4.0
        png = _label_png(text, rgb)
        texture = mg.ImageTexture(image=mg.PngImage(png), wrap=[1001, 1001], repeat=[1, 1])
        material = mg.MeshBasicMaterial(map=texture, transparent=True, opacity=1.0)
        self.vis[node].set_object(self.parts["PlaneGeometry"](width, height), material)
        right = np.array([-math.sin(azimuth), math.cos(azimuth), 0.0])
        normal = np.array([math.cos(azimuth), math.sin(azimuth), 0.0])
        T = np.eye(4)
        T[:3, 0], T[:3, 1], T[:3, 2] = right, [0.0, 0.0, 1.0], normal
        T[:3, 3] = [0.0, 0.0, z + height / 2.0]
        self.vis[node].set_transform(T)

    # -- motion
    def display(self, k: int) -> None:
        """Show frame ``k`` of every arm (live viewer)."""
        for arm in self.arms:
            self._pose(arm.nodes, arm.frames[k])

    def animate(self, times: np.ndarray, fps: float, loop: bool) -> None:
        """Send every arm's motion as one meshcat animation clip per moving geometry."""
        p = self.parts
        anim = p["Animation"](default_framerate=fps)
        keys = [int(round(t * fps)) for t in times]
        for arm in self.arms:
            moving = [(node.name, node.index) for node in arm.nodes if node.moving]
            pos: dict[str, list[list[float]]] = {name: [] for name, _ in moving}
            quat: dict[str, list[list[float]]] = {name: [] for name, _ in moving}
            for q in arm.frames:
                oMg = self._placements(q)
                for name, k in moving:
                    M = oMg[k]
                    pos[name].append([float(x) for x in M.translation])
                    xyzw = [float(x) for x in p["pin"].Quaternion(M.rotation).coeffs()]
                    prev = quat[name][-1] if quat[name] else None
                    if prev is not None and float(np.dot(prev, xyzw)) < 0.0:
                        xyzw = [-x for x in xyzw]  # keep the sign continuous for slerp
                    quat[name].append(xyzw)
            for name, _ in moving:
                tracks = {
                    "position": p["AnimationTrack"]("position", "vector3", list(keys), pos[name]),
                    "quaternion": p["AnimationTrack"](
                        "quaternion", "quaternion", list(keys), quat[name]
                    ),
                }
                anim.clips[self.vis[name].path] = p["AnimationClip"](tracks=tracks, fps=fps)
        repetitions = 1_000_000_000 if loop else 1
        self.vis.set_animation(anim, play=True, repetitions=repetitions)


def _display_geometry(robot: Robot) -> tuple[Any, dict[str, list[MeshPart]]]:
    """The visual model to draw, and the Collada meshes read here (by geometry name).

    A Collada file is read by :func:`read_collada` and kept only if its box matches the one of
    the triangles coal loaded (so it sits where Pinocchio's collision and kinematics say);
    otherwise those triangles are drawn (``meshPath`` cleared, so Pinocchio's visualizer sends
    them rather than the file). Without visual geometry: a stick figure.
    """
    vm = robot.visual_model
    if vm is None or vm.ngeoms == 0:
        return _stick_figure(robot.model), {}
    gm = vm.copy()
    parts: dict[str, list[MeshPart]] = {}
    for go in gm.geometryObjects:
        is_dae = Path(go.meshPath).suffix.lower() == ".dae"
        if not (is_dae and type(go.geometry).__name__.startswith("BVHModel")):
            continue
        default = None if not np.allclose(go.meshColor, [0.9, 0.9, 0.9, 1.0]) else _DAE_DEFAULT_RGBA
        read = _collada_matching(go, default)
        if read is not None:
            if go.overrideMaterial:  # the URDF gave a <material>: it wins over the file's
                rgba = tuple(float(c) for c in go.meshColor)
                read = [MeshPart(p.vertices, p.normals, p.faces, rgba) for p in read]
            parts[go.name] = read
            continue
        go.meshPath = ""  # pinocchio then sends the coal triangles (already scaled)
        go.meshScale = np.ones(3)
        if default is not None:
            go.meshColor = np.array(default)
    return gm, parts


def _collada_matching(go: Any, default_rgba: tuple[float, ...] | None) -> list[MeshPart] | None:
    """The Collada mesh of geometry object ``go`` if it matches coal's triangles, else None."""
    geom = go.geometry
    geom.computeLocalAABB()
    want_lo, want_hi = np.array(geom.aabb_local.min_), np.array(geom.aabb_local.max_)
    tol = 0.02 * float(np.linalg.norm(want_hi - want_lo)) + 1e-3
    scale = np.asarray(go.meshScale, dtype=float)
    for use_unit in (True, False):
        try:
            parts = read_collada(go.meshPath, scale=scale, use_unit=use_unit)
        except (OSError, ValueError, KeyError, IndexError, SyntaxError):
            return None
        if not parts:
            return None
        allv = np.vstack([p.vertices for p in parts])
        if np.all(np.abs(allv.min(axis=0) - want_lo) < tol) and np.all(
            np.abs(allv.max(axis=0) - want_hi) < tol
        ):
            if default_rgba is not None and all(p.rgba == _NO_COLOUR for p in parts):
                parts = [MeshPart(p.vertices, p.normals, p.faces, default_rgba) for p in parts]
            return [
                p
                if p.rgba != _NO_COLOUR
                else MeshPart(p.vertices, p.normals, p.faces, _DAE_DEFAULT_RGBA)
                for p in parts
            ]
    return None


_NO_COLOUR = (-1.0, -1.0, -1.0, -1.0)


def read_collada(
    path: str | os.PathLike[str], *, scale: ArrayLike = (1.0, 1.0, 1.0), use_unit: bool = True
) -> list[MeshPart]:
    """Triangles of a Collada (``.dae``) file, one part per material, in the file's frame.

    Reads ``<triangles>`` and ``<polylist>`` of the geometries instanced in the visual scene,
    applies the node transforms (``matrix``/``translate``/``rotate``/``scale``), the
    ``<unit meter>`` (if ``use_unit``) and ``scale`` (the URDF mesh scale), and takes each
    material's diffuse colour (a texture counts as no colour). Vertices [m] come with the file's
    normals. Raises ValueError (or an XML error) on what it cannot read.
    """
    import xml.etree.ElementTree as ET

    root = ET.parse(os.fspath(path)).getroot()
    for el in root.iter():
        if isinstance(el.tag, str) and "}" in el.tag:
            el.tag = el.tag.split("}", 1)[1]
    ids = {el.get("id"): el for el in root.iter() if el.get("id")}

    def floats(el: Any) -> np.ndarray:
        return np.array((el.text or "").split(), dtype=float)

    def ref(url: str | None) -> Any:
        if not url or not url.startswith("#") or url[1:] not in ids:
            raise ValueError(f"unresolved reference {url!r}")
        return ids[url[1:]]

    def source_array(url: str | None) -> np.ndarray:
        src = ref(url)
        if src.tag == "vertices":
            pos = next(i for i in src.findall("input") if i.get("semantic") == "POSITION")
            return source_array(pos.get("source"))
        arr = floats(src.find("float_array"))
        acc = src.find("technique_common/accessor")
        stride = int(acc.get("stride", "3")) if acc is not None else 3
        return arr.reshape(-1, stride)[:, :3]

    def colour(material_id: str | None) -> tuple[float, float, float, float]:
        if material_id is None or material_id not in ids:
            return _NO_COLOUR
        inst = ids[material_id].find("instance_effect")
        effect = ids.get((inst.get("url") or "#")[1:]) if inst is not None else None
        if effect is None:
            return _NO_COLOUR
        for shader in ("phong", "lambert", "blinn", "constant"):
            node = effect.find(f"profile_COMMON/technique/{shader}")
            if node is None:
                continue
            for key in ("diffuse", "emission"):
                col = node.find(f"{key}/color")
                if col is not None:
                    v = floats(col)
                    if v.size >= 3 and (key == "diffuse" or np.any(v[:3] > 0)):
                        return (float(v[0]), float(v[1]), float(v[2]), 1.0)
        return _NO_COLOUR

    unit = 1.0
    unit_el = root.find("asset/unit")
    if use_unit and unit_el is not None:
        unit = float(unit_el.get("meter", "1"))
    up = (root.findtext("asset/up_axis") or "Z_UP").strip().upper()
    base = np.eye(4)
    base[:3, :3] *= unit
    if up == "Y_UP":  # Collada's y-up to the z-up of a URDF link frame
        base = base @ np.array([[1.0, 0, 0, 0], [0, 0, -1.0, 0], [0, 1.0, 0, 0], [0, 0, 0, 1.0]])
    elif up == "X_UP":
        base = base @ np.array([[0, -1.0, 0, 0], [1.0, 0, 0, 0], [0, 0, 1.0, 0], [0, 0, 0, 1.0]])
    base = np.diag([*np.asarray(scale, dtype=float).reshape(3), 1.0]) @ base

    scene_url = root.find("scene/instance_visual_scene")
    scene = (
        ref(scene_url.get("url"))
        if scene_url is not None
        else root.find("library_visual_scenes/visual_scene")
    )
    if scene is None:
        raise ValueError("no visual scene")

    groups: dict[tuple[float, ...], list[tuple[np.ndarray, np.ndarray | None, np.ndarray]]] = {}

    def local_transform(node: Any) -> np.ndarray:
        T = np.eye(4)
        for child in node:
            if child.tag == "matrix":
                T = T @ floats(child).reshape(4, 4)
            elif child.tag == "translate":
                M = np.eye(4)
                M[:3, 3] = floats(child)[:3]
                T = T @ M
            elif child.tag == "rotate":
                ax, ang = floats(child)[:3], math.radians(float(floats(child)[3]))
                n = ax / (np.linalg.norm(ax) or 1.0)
                K = np.array([[0, -n[2], n[1]], [n[2], 0, -n[0]], [-n[1], n[0], 0]])
                M = np.eye(4)
                M[:3, :3] = np.eye(3) + math.sin(ang) * K + (1 - math.cos(ang)) * K @ K
                T = T @ M
            elif child.tag == "scale":
                T = T @ np.diag([*floats(child)[:3], 1.0])
        return T

    def add_geometry(geometry: Any, T: np.ndarray, binds: dict[str, str]) -> None:
        mesh = geometry.find("mesh")
        if mesh is None:
            return
        R = T[:3, :3]
        normal_map = np.linalg.inv(R).T if abs(np.linalg.det(R)) > 1e-12 else None
        for prim in mesh:
            if prim.tag not in ("triangles", "polylist"):
                continue
            inputs = prim.findall("input")
            stride = max(int(i.get("offset", "0")) for i in inputs) + 1
            v_in = next(i for i in inputs if i.get("semantic") == "VERTEX")
            n_in = next((i for i in inputs if i.get("semantic") == "NORMAL"), None)
            idx = np.array((prim.findtext("p") or "").split(), dtype=np.int64).reshape(-1, stride)
            if prim.tag == "polylist":
                counts = np.array((prim.findtext("vcount") or "").split(), dtype=np.int64)
                starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
                tri = [
                    [s0, s0 + j, s0 + j + 1]
                    for s0, c in zip(starts, counts, strict=True)
                    for j in range(1, int(c) - 1)
                ]
                idx = idx[np.array(tri, dtype=np.int64).reshape(-1)]
            pos = source_array(v_in.get("source"))
            cols = [int(v_in.get("offset", "0"))]
            nrm = None
            if n_in is not None:
                nrm = source_array(n_in.get("source"))
                cols.append(int(n_in.get("offset", "0")))
            keys, inverse = np.unique(idx[:, cols], axis=0, return_inverse=True)
            faces = inverse.reshape(-1, 3)
            verts = pos[keys[:, 0]] @ R.T + T[:3, 3]
            normals = None
            if nrm is not None and normal_map is not None:
                normals = nrm[keys[:, 1]] @ normal_map.T
                normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-12)
            material = prim.get("material")
            rgba = colour(binds.get(material or "", material))
            groups.setdefault(rgba, []).append((verts, normals, faces))

    def walk(node: Any, T: np.ndarray) -> None:
        T = T @ local_transform(node)
        for inst in node.findall("instance_geometry"):
            binds = {
                m.get("symbol", ""): (m.get("target") or "#")[1:]
                for m in inst.findall("bind_material/technique_common/instance_material")
            }
            add_geometry(ref(inst.get("url")), T, binds)
        for inst in node.findall("instance_node"):
            walk(ref(inst.get("url")), T)
        for child in node.findall("node"):
            walk(child, T)

    for top in scene.findall("node"):
        walk(top, base)
    out = []
    for rgba, pieces in groups.items():
        offsets = np.cumsum([0] + [len(v) for v, _, _ in pieces[:-1]])
        vertices = np.vstack([v for v, _, _ in pieces]).astype(np.float32)
        faces = np.vstack([f + o for (_, _, f), o in zip(pieces, offsets, strict=True)])
        normals = None
        if all(n is not None for _, n, _ in pieces):
            normals = np.vstack([n for _, n, _ in pieces if n is not None]).astype(np.float32)
        out.append(MeshPart(vertices, normals, faces.astype(np.uint32), rgba))
    return out


def _plane_normal(robot: Robot) -> np.ndarray | None:
    """The common joint axis (world, unit, towards +x or +y) of an arm whose revolute joints are
    all parallel and horizontal, i.e. that moves in a vertical plane; else ``None``."""
    import pinocchio as pin

    model = robot.model
    if any(kind != "revolute" for kind in robot.joint_kinds):
        return None
    data = model.createData()
    pin.forwardKinematics(model, data, robot.neutral())
    axes = []
    for j in range(1, model.njoints):
        jm = model.joints[j]
        short = jm.shortname()
        local = {"X": [1.0, 0, 0], "Y": [0, 1.0, 0], "Z": [0, 0, 1.0]}.get(short[-1])
        if short.startswith("JointModelRevoluteUnaligned") or short.startswith("JointModelRUBU"):
            local = list(jm.extract().axis)
        if local is None:
            return None
        axes.append(np.asarray(data.oMi[j].rotation) @ np.asarray(local, dtype=float))
    a = axes[0] / np.linalg.norm(axes[0])
    if any(abs(abs(float(a @ (b / np.linalg.norm(b)))) - 1.0) > 1e-6 for b in axes[1:]):
        return None
    if abs(a[2]) > 0.5:
        return None  # vertical axes (a SCARA-like arm): the usual 3/4 view shows it best
    return a if (a[0] > 1e-9 or (abs(a[0]) <= 1e-9 and a[1] > 0)) else -a


def _stick_figure(model: Any) -> Any:
    """Spheres at the joints and cylinders between them, for a robot without visual meshes."""
    import coal
    import pinocchio as pin

    gm = pin.GeometryModel()
    lengths = [
        float(np.linalg.norm(model.jointPlacements[j].translation)) for j in range(1, model.njoints)
    ]
    scale = max(sum(lengths), 0.2)
    radius = 0.025 * scale
    blue = np.array([0.25, 0.45, 0.75, 1.0])
    dark = np.array([0.15, 0.15, 0.17, 1.0])
    for j in range(1, model.njoints):
        sphere = pin.GeometryObject(f"joint{j}", j, pin.SE3.Identity(), coal.Sphere(1.6 * radius))
        sphere.meshColor = dark
        gm.addGeometryObject(sphere)
        vec = np.asarray(model.jointPlacements[j].translation)
        length = float(np.linalg.norm(vec))
        if length < 1e-6:
            continue
        rot = pin.Quaternion.FromTwoVectors(np.array([0.0, 0.0, 1.0]), vec / length)
        place = pin.SE3(rot.toRotationMatrix(), vec / 2.0)
        parent = int(model.parents[j])
        link = pin.GeometryObject(f"link{j}", parent, place, coal.Cylinder(radius, length))
        link.meshColor = blue
        gm.addGeometryObject(link)
    return gm


# ---- small geometry / colour / file helpers ---------------------------------------------------
def _frame_camera(
    points: np.ndarray, azimuth: float, elevation: float, fill: float = 0.9
) -> tuple[np.ndarray, np.ndarray]:
    """Where to look and from where, to fit ``points`` (M, 3) [m] in meshcat's window.

    The camera looks along ``-(cos el cos az, cos el sin az, sin el)``, with meshcat's vertical
    field of view and a 4:3 window; ``fill`` is the fraction of the half-width and half-height
    the points may use. Returns the target (3,) and the camera position relative to it (3,).
    """
    u = np.array(
        [
            math.cos(elevation) * math.cos(azimuth),
            math.cos(elevation) * math.sin(azimuth),
            math.sin(elevation),
        ]
    )
    right = np.cross(-u, [0.0, 0.0, 1.0])
    right = right / (np.linalg.norm(right) or 1.0)
    up = np.cross(right, -u)
    a, b, c = points @ right, points @ up, points @ u
    # a seventh of the height is kept free at the top, for the legend and meshcat's controls bar
    b_top = b.max() + (b.max() - b.min()) / 6.0
    target = (
        right * (a.min() + a.max()) / 2 + up * (b.min() + b_top) / 2 + u * (c.min() + c.max()) / 2
    )
    rel = np.vstack([points, target + up * (b_top - float(target @ up))]) - target
    a, b, c = rel @ right, rel @ up, rel @ u
    tan_v = math.tan(math.radians(_VFOV_DEG) / 2.0) * fill
    tan_h = tan_v * _ASPECT
    dist = max(0.3, float(np.max(c + np.abs(a) / tan_h)), float(np.max(c + np.abs(b) / tan_v)))
    return target, dist * u


def _translation(v: ArrayLike) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = np.asarray(v, dtype=float)
    return T


def _rot_x_90() -> np.ndarray:
    """meshcat cylinders are along y (three.js); this stands them on the x-y plane."""
    T = np.eye(4)
    T[1:3, 1:3] = [[0.0, -1.0], [1.0, 0.0]]
    return T


def _hex(rgb: np.ndarray) -> int:
    r, g, b = (int(round(float(c) * 255)) for c in rgb[:3])
    return (r << 16) + (g << 8) + b


def _background(
    background: Color | tuple[Color, Color] | None,
) -> tuple[np.ndarray, np.ndarray]:
    if background is None:
        return np.array(DEFAULT_BACKGROUND[0]), np.array(DEFAULT_BACKGROUND[1])
    if (
        isinstance(background, tuple)
        and len(background) == 2
        and not isinstance(background[0], int | float)
    ):
        return to_rgb(background[0]), to_rgb(background[1])
    rgb = to_rgb(background)  # type: ignore[arg-type]
    return rgb, rgb.copy()


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", text).strip("_") or "arm"


def _label_png(text: str, rgb: np.ndarray) -> bytes:
    """A transparent 512x128 PNG of ``text`` in colour ``rgb`` (matplotlib's Agg, no pyplot)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(4.0, 1.0), dpi=128)
    FigureCanvasAgg(fig)
    fig.text(
        0.5,
        0.5,
        text,
        ha="center",
        va="center",
        color=tuple(float(c) for c in rgb[:3]),
        fontsize=max(10.0, min(30.0, 300.0 / max(len(text), 1))),
        fontweight="bold",
    )
    buf = io.BytesIO()
    fig.savefig(buf, format="png", transparent=True)
    return buf.getvalue()


@contextlib.contextmanager
def _quiet_warnings() -> Iterator[None]:
    import warnings

    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*deprecated.*")
        yield


def _decorate_html(
    html: str, title: str, labels: Sequence[str], rgbs: Sequence[np.ndarray], ghost: bool
) -> str:
    """Title the page and add a small legend (plain HTML, no external resources)."""
    import html as html_lib

    safe_title = html_lib.escape(title)
    html = html.replace("<title>MeshCat</title>", f"<title>{safe_title} — timescale</title>", 1)
    rows = []
    for name, rgb in zip(labels, rgbs, strict=True):
        if name:
            rows.append(
                f'<div><span style="display:inline-block;width:0.9em;height:0.9em;'
                f'background:#{_hex(rgb):06x};margin-right:0.4em;vertical-align:-0.1em"></span>'
                f"{html_lib.escape(name)}</div>"
            )
    if ghost:
        rows.append('<div style="opacity:0.75">translucent gold: goal configuration</div>')
    rows.append(
        '<div style="opacity:0.6;font-size:0.85em">drag: orbit · scroll: zoom · '
        "Open Controls → Animations: play / pause / scrub</div>"
    )
    legend = (
        '<div id="timescale-legend" style="position:absolute;left:10px;top:10px;'
        "padding:6px 10px;background:rgba(255,255,255,0.75);border-radius:4px;"
        'font:13px/1.45 sans-serif;color:#222;pointer-events:none">'
        f'<div style="font-weight:bold">{safe_title}</div>{"".join(rows)}</div>'
    )
    html = _hook_loading(html)
    idx = html.rfind("</body>")
    if idx < 0:
        return html + legend + _SEEK_SCRIPT
    return html[:idx] + legend + "\n" + _SEEK_SCRIPT + "\n" + html[idx:]


# meshcat 0.3.2's static HTML replays each command through an asynchronous fetch() of a data:
# URL; collecting those promises tells when the scene is complete.
_VIEWER_LINE = 'var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));'
_FETCH_OPEN = 'fetch("data:application/octet-binary;base64,'
_FETCH_CLOSE = "viewer.handle_command_bytearray(new Uint8Array(buffer)));"

#: After the whole scene is in: ``#t=1.5`` in the URL shows the motion paused at 1.5 s, and
#: ``<body data-timescale-loaded="1">`` marks a complete load.
_SEEK_SCRIPT = """<script>
(function () {
  var pending = window.__timescale_loading || [];
  Promise.all(pending).then(function () {
    var m = /(?:^#|[#&])t=([-+0-9.eE]+)/.exec(window.location.hash);
    var animator = viewer.animator;
    if (m && animator && animator.actions.length) {
      animator.play();
      animator.seek(parseFloat(m[1]));
      animator.pause();
    }
    viewer.set_dirty();
    document.body.setAttribute("data-timescale-loaded", "1");
  });
})();
</script>"""


def _hook_loading(html: str) -> str:
    opens, closes = html.count(_FETCH_OPEN), html.count(_FETCH_CLOSE)
    if opens == 0 or opens != closes or html.count(_VIEWER_LINE) != 1:
        return html  # not the layout we know: the seek script then runs at once
    html = html.replace(_VIEWER_LINE, _VIEWER_LINE + "\nvar __timescale_loading = [];", 1)
    html = html.replace(_FETCH_OPEN, "__timescale_loading.push(" + _FETCH_OPEN)
    return html.replace(_FETCH_CLOSE, _FETCH_CLOSE[:-1] + ");")


def _atomic_write_text(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` via a temporary file in the same folder and :func:`os.replace`."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def _find_chromium(chromium: str | os.PathLike[str] | None) -> str:
    candidates = [os.fspath(chromium)] if chromium is not None else []
    if chromium is None:
        env = os.environ.get("TIMESCALE_CHROMIUM")
        if env:
            candidates.append(env)
        candidates.append(CHROMIUM)
        found = shutil.which("chromium")
        if found:
            candidates.append(found)
    for c in candidates:
        if os.path.isfile(c) and os.access(c, os.X_OK):
            return c
    raise BrowserNotFoundError(
        f"headless Chromium not found (looked for {', '.join(candidates) or CHROMIUM}); "
        "install it with `bash .ci/browser.sh` (Debian: apt-get install chromium)"
    )


def _run_chromium(cmd: Sequence[str], timeout: float) -> tuple[int, str]:
    """Run Chromium in a session of its own; on timeout kill its whole process group."""
    with tempfile.TemporaryFile() as log:
        proc = subprocess.Popen(
            list(cmd),
            stdin=subprocess.DEVNULL,
            stdout=log,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
        try:
            code = proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            code = -9
        finally:
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.killpg(proc.pid, signal.SIGKILL)  # helpers (zygote, GPU) that outlived it
            proc.wait()
        log.seek(0)
        text = log.read().decode("utf-8", "replace")
    if code == -9:
        text += f"\n(timed out after {timeout:g} s)"
    return code, text


__all__ = [
    "CHROMIUM",
    "GHOST_RGBA",
    "SCHEME_COLORS",
    "BrowserNotFoundError",
    "MeshPart",
    "MeshcatServerError",
    "ScreenshotError",
    "VizError",
    "chromium_flags",
    "read_collada",
    "record_html",
    "screenshot",
    "to_rgb",
    "view_live",
]


def _demo(argv: Sequence[str]) -> None:
    """``python -m timescale.show.viz [ROBOT] [OUT.png] [OUT.html]``: a smooth move to a goal,
    exported to HTML (a temporary file unless OUT.html is given) and captured mid-motion in
    headless Chromium; this is how ``examples/media/ur5_viewer.png`` is made."""
    from timescale.model.robot import load_robot

    robot = load_robot(argv[0] if argv else "ur5")
    png = Path(argv[1] if len(argv) > 1 else f"{robot.name}_viewer.png")
    if robot.name == "ur5":
        q0 = np.array([-0.4, -1.75, 1.9, -1.7, -1.57, 0.0])
        q1 = np.array([1.3, -0.75, 1.0, -1.8, -1.57, 0.6])
    else:
        q0 = robot.neutral()
        q1 = np.clip(q0 + 0.9, robot.q_lower, robot.q_upper)
    t = np.linspace(0.0, 2.0, 201)
    s = (1.0 - np.cos(np.pi * t / 2.0)) / 2.0
    tracks = [(t, q0 + s[:, None] * (q1 - q0))]
    with tempfile.TemporaryDirectory(prefix="timescale-viz-") as tmp:
        html = Path(argv[2]) if len(argv) > 2 else Path(tmp) / f"{robot.name}.html"
        record_html(robot, tracks, html, goal=q1)
        print(screenshot(html, png, at=1.2))


if __name__ == "__main__":  # pragma: no cover
    _demo(sys.argv[1:])
