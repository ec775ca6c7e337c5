"""The offline page: one self-contained HTML file that plays the motion in a browser.

The page is meshcat's own static export (its JavaScript inlined, every command replayed from a
base64 ``data:`` URL), titled, with a small script that tells when the scene is complete
(``<body data-timescale-loaded="1">``) and shows a fixed instant when the URL ends in
``#t=<seconds>`` (for reproducible screenshots): ``t`` on the clock of the time readout, the
motion's own time (the clip begins with a hold of the start pose, so the clip's time, which
Meshcat's "Animations" controls show, is the readout's plus that hold). The legend and the
time readout are part of the scene (:mod:`timescale.show.viz.overlay`), so the live viewer
shows them too.
"""

from __future__ import annotations

import html as html_lib
import json
import os
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from timescale.show.viz.scene import (
    Color,
    Frames,
    build_scene,
    check_along,
    check_fps,
    check_goal,
    check_tracks,
    pick_colors,
    pick_labels,
    resample,
)

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from timescale.model.robot import Robot
    from timescale.plan.path import JointPath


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
    max_triangles: int | None = None,
    along: JointPath | None = None,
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
        goal: goal configuration [rad or m], shape (n,): drawn with every arm as a translucent
            magenta ghost of it (a shell just outside its surface, so an arm that has arrived
            shows through an even tint) with a small frame at its end effector. ``None``: no
            ghost.
        labels: one name per track (default: none for one track, "1", "2", ... otherwise).
        offset: spacing [m] of the arms along the world y axis; ``None`` picks one from the
            swept volume so the arms never overlap; ``0`` overlays them (then tinted).
        colors: one colour per track (default: the :data:`SCHEME_COLORS` of a label, else the
            tab10 cycle); used for the label, the disc under the base, the legend and a tint.
        tint: paint each arm in its colour (default: only when ``offset == 0`` and several
            tracks overlap); otherwise arms keep their URDF colours.
        loop: play in a loop (else once, then stop); either way it starts on load.
        hold: pause [s] at the start and at the end of the clip.
        view: camera ``(azimuth, elevation)`` [deg], azimuth from +x towards +y; default: a
            3/4 view, or square onto the plane of motion of an arm whose joint axes are all
            parallel and horizontal. The distance is chosen so that everything swept fits in a
            4:3 window.
        background: a colour, or ``(top, bottom)`` for a gradient; default light grey-blue.
        grid: draw a ground grid (at z = 0 of the robot's world).
        title: HTML page title and legend heading (default: the robot's name).
        max_triangles: triangle budget of one arm; more is decimated (default
            :data:`~timescale.show.viz.meshes.DEFAULT_MAX_TRIANGLES`).
        along: the geometric path the arms were to follow (a
            :class:`~timescale.plan.path.JointPath` of the robot's joints, e.g. a
            ``BlendedPath``): a fainter ghost at each via waypoint, the end effector's path
            along it (dashed, a dot at each waypoint) and each arm's executed end-effector
            trace (solid, in its colour). ``None``: none of them.

    Returns:
        The path written.

    Raises:
        VizError: on malformed tracks, goal, labels, colours, fps or path.
        MeshcatServerError: if the meshcat server subprocess fails.
    """
    from timescale.show.viz.server import meshcat_session, send, static_html

    fps = check_fps(fps)
    checked = check_tracks(robot, tracks)
    q_goal = None if goal is None else check_goal(robot, goal)
    geometric = check_along(robot, along)
    names = pick_labels(labels, len(checked))
    rgbs = pick_colors(colors, names, len(checked))
    frames = resample(checked, fps, hold)
    heading = title or robot.name
    scene = build_scene(
        robot,
        frames,
        q_goal,
        names,
        rgbs,
        offset=offset,
        tint=tint,
        view=view,
        background=background,
        grid=grid,
        title=heading,
        loop=loop,
        max_triangles=max_triangles,
        along=geometric,
    )
    with meshcat_session() as vis:
        send(vis, scene.commands)
        page = static_html(vis)
    page = decorate(page, heading, frames)
    return write_text(Path(path), page)


def write_text(path: Path, text: str) -> Path:
    """Write ``text`` (UTF-8) atomically, creating the parent folders."""
    from timescale.sim.result import atomic_write

    path.parent.mkdir(parents=True, exist_ok=True)
    data = text.encode("utf-8")
    return atomic_write(path, lambda fh: fh.write(data))


def decorate(page: str, title: str, frames: Frames) -> str:
    """Title the page and add the load/seek script (plain HTML, no external resources); the
    script seeks ``#t=`` on the readout's clock of ``frames`` (:func:`seek_frame`)."""
    safe_title = html_lib.escape(title)
    page = page.replace("<title>MeshCat</title>", f"<title>{safe_title} — timescale</title>", 1)
    page = _hook_loading(page)
    clock = json.dumps({"clock": [float(x) for x in frames.clock], "fps": float(frames.fps)})
    script = _SEEK_SCRIPT.replace("__CLOCK__", clock)
    idx = page.rfind("</body>")
    if idx < 0:
        return page + script
    return page[:idx] + script + "\n" + page[idx:]


def seek_frame(frames: Frames, t: float) -> int:
    """The frame ``#t=t`` shows: the first one whose readout time (``frames.clock`` [s], what
    the time readout spells) is nearest to ``t`` [s]. The page's script does the same."""
    clock = np.asarray(frames.clock, dtype=float)
    return int(np.argmin(np.abs(clock - float(t))))


# meshcat 0.3.2's static HTML replays each command through an asynchronous fetch() of a data:
# URL, all started at once: a small command may then be handled before a large one sent
# earlier, e.g. the animation before the arms it moves. The hook chains them, in order, and the
# last promise tells when the scene is complete.
_VIEWER_LINE = 'var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));'
_FETCH_OPEN = 'fetch("data:application/octet-binary;base64,'
_FETCH_CLOSE = "viewer.handle_command_bytearray(new Uint8Array(buffer)));"

#: After the whole scene is in: ``#t=1.5`` in the URL shows the motion paused at the frame whose
#: readout is nearest to 1.5 s (the first such frame: the end of the first hold at 0), and
#: ``<body data-timescale-loaded="1">`` marks a complete load. ``__CLOCK__`` is replaced by the
#: readout's time of every frame and the frame rate.
_SEEK_SCRIPT = """<script>
(function () {
  var timing = __CLOCK__;
  var done = window.__timescale_loading || Promise.resolve();
  done.then(function () {
    var m = /(?:^#|[#&])t=([-+0-9.eE]+)/.exec(window.location.hash);
    var animator = viewer.animator;
    if (m && animator && animator.actions.length) {
      var want = parseFloat(m[1]), best = 0;
      for (var k = 1; k < timing.clock.length; k++) {
        if (Math.abs(timing.clock[k] - want) < Math.abs(timing.clock[best] - want)) best = k;
      }
      animator.play();
      animator.seek(best / timing.fps);
      animator.pause();
    }
    viewer.set_dirty();
    document.body.setAttribute("data-timescale-loaded", "1");
  });
})();
</script>"""


def _hook_loading(page: str) -> str:
    opens, closes = page.count(_FETCH_OPEN), page.count(_FETCH_CLOSE)
    if opens == 0 or opens != closes or page.count(_VIEWER_LINE) != 1:
        return page  # not the layout we know: the seek script then runs at once
    page = page.replace(
        _VIEWER_LINE, _VIEWER_LINE + "\nvar __timescale_loading = Promise.resolve();", 1
    )
    page = page.replace(
        _FETCH_OPEN, "__timescale_loading = __timescale_loading.then(() => " + _FETCH_OPEN
    )
    return page.replace(_FETCH_CLOSE, _FETCH_CLOSE[:-1] + ");")
