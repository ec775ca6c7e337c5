"""The live viewer: the scene on a meshcat server, played by the browser until Ctrl-C.

The server receives the same commands as the exported page (:func:`~.scene.build_scene`)
before its URL is printed, and replays them to every browser that connects, so each one shows
the whole scene (all arms, labels, legend, ghosts, the same camera) and plays the animation
itself, in real time (or ``rate`` times it), looping. Python only keeps the server alive.

Streaming a transform per link and frame from Python instead (one ZeroMQ round trip each:
6 to 17 links x 3 arms x 30 frames/s) fell behind in the browser and kept the CPU busy.
"""

from __future__ import annotations

import time
import webbrowser
from collections.abc import Sequence
from typing import TYPE_CHECKING

from timescale.show.viz.scene import (
    Color,
    VizError,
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

#: how the viewer waits (a name of its own, so that a test can interrupt it)
_sleep = time.sleep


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
    colors: Sequence[Color] | None = None,
    fps: float = 30.0,
    hold: float = 0.5,
    wait_for_browser: bool | None = None,
    view: tuple[float, float] | None = None,
    max_triangles: int | None = None,
    along: JointPath | None = None,
) -> None:
    """Play the motion(s) in a live Meshcat viewer in real time, looping until Ctrl-C.

    Starts a meshcat server, loads the scene of :func:`~timescale.show.viz.record_html` into
    it (arms side by side, labels, legend with the time readout, ghost at ``goal``), prints its
    URL and serves it until Ctrl-C (``KeyboardInterrupt``), which ends it cleanly; the server
    subprocess is always killed on exit.

    Args:
        robot: the arm.
        tracks: one ``(t [s] shape (N,), q shape (N, n))`` per scheme.
        goal: goal configuration shape (n,) drawn as a ghost, or ``None``.
        loop: replay forever (until Ctrl-C); else play once (``duration / rate`` of wall time
            after the browser connected, see ``wait_for_browser``) and return.
        rate: playback speed (1.0 = real time; 0.5 = slow motion). The readout shows the time
            of the motion.
        open_browser: also open the URL in the default web browser.
        labels, offset, colors, view, max_triangles, along: as in
            :func:`~timescale.show.viz.record_html`.
        fps: frame rate [1/s] of the animation.
        hold: pause [s] at each end of every loop.
        wait_for_browser: with ``loop=False``, wait for a browser to connect before the one
            play starts counting (default: yes, so a single run is not played to nobody).
    """
    from timescale.show.viz.server import meshcat_session, send

    fps = check_fps(fps)
    rate = check_fps(rate, "rate")
    if not isinstance(rate, float):
        raise VizError(f"rate must be a positive number, got {rate!r}")
    checked = check_tracks(robot, tracks)
    q_goal = None if goal is None else check_goal(robot, goal)
    geometric = check_along(robot, along)
    names = pick_labels(labels, len(checked))
    rgbs = pick_colors(colors, names, len(checked))
    frames = resample(checked, fps, hold)
    scene = build_scene(
        robot,
        frames,
        q_goal,
        names,
        rgbs,
        offset=offset,
        view=view,
        title=robot.name,
        loop=loop,
        rate=rate,
        max_triangles=max_triangles,
        along=geometric,
    )
    with meshcat_session() as vis:
        send(vis, scene.commands)  # before the URL is out: every browser gets the whole scene
        url = vis.url()
        try:  # the URL inside: a Ctrl-C or kill right after it is printed still stops cleanly
            print(f"Meshcat viewer: {url}  (Ctrl-C to stop)", flush=True)
            if open_browser:
                webbrowser.open(url, new=2)
            if loop:
                while True:
                    _sleep(3600.0)
            if wait_for_browser is None or wait_for_browser:
                print("waiting for a browser to connect ...", flush=True)
                vis.wait()
            duration = float(frames.times[-1]) / rate
            _sleep(duration + 0.5)
        except KeyboardInterrupt:
            print("\nstopped.", flush=True)
