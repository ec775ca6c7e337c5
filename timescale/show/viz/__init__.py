"""Meshcat views of arm motions: a self-contained HTML page, a live viewer, a headless screenshot.

Every function takes the :class:`~timescale.model.robot.Robot` and a list of *tracks*, one per
scheme (e.g. tracking, dahl_nielsen, time_scaling): ``(t, q)`` with ``t`` [s] of shape (N,),
strictly increasing, and ``q`` [rad or m] of shape (N, n). The arms are drawn side by side
along the world y axis (one per track, each on a colour-coded disc under a label of the same
colour), all on one clock; a translucent magenta ghost of the arm (plus a small frame at its
end effector) marks the goal; a legend at the top names the arms and reads the time.

* :func:`record_html` writes one self-contained HTML file (Meshcat's JavaScript, the meshes and
  the animation) that plays offline, looping, with Meshcat's animation controls ("Open
  Controls" → Animations: play, pause, scrub, time scale).
* :func:`view_live` serves the same scene from a live Meshcat server until Ctrl-C.
* :func:`screenshot` renders a page (a file or the live viewer's URL) in real headless
  Chromium to a PNG.

The parts, by concern: :mod:`~.meshes` (the arm's geometry, read with trimesh and decimated),
:mod:`~.threejs` (the three.js JSON with shared geometry), :mod:`~.overlay` (legend, time
readout, labels), :mod:`~.scene` (input checks, the scene as meshcat commands),
:mod:`~.server` (the meshcat server subprocess), :mod:`~.html`, :mod:`~.live`,
:mod:`~.browser`. Meshcat, trimesh, Pinocchio's geometry and matplotlib are imported inside
the functions that use them, so ``import timescale.show.viz`` stays light.
"""

from __future__ import annotations

from timescale.show.viz.browser import (
    CHROMIUM,
    BrowserNotFoundError,
    ScreenshotError,
    chromium_flags,
    find_chromium,
    screenshot,
)
from timescale.show.viz.html import record_html
from timescale.show.viz.live import view_live
from timescale.show.viz.meshes import (
    DEFAULT_MAX_TRIANGLES,
    LinkMesh,
    MeshPart,
    arm_meshes,
    read_mesh,
)
from timescale.show.viz.scene import GHOST_RGBA, SCHEME_COLORS, Color, VizError, to_rgb
from timescale.show.viz.server import MeshcatServerError

__all__ = [
    "CHROMIUM",
    "DEFAULT_MAX_TRIANGLES",
    "GHOST_RGBA",
    "SCHEME_COLORS",
    "BrowserNotFoundError",
    "Color",
    "LinkMesh",
    "MeshPart",
    "MeshcatServerError",
    "ScreenshotError",
    "VizError",
    "arm_meshes",
    "chromium_flags",
    "find_chromium",
    "read_mesh",
    "record_html",
    "screenshot",
    "to_rgb",
    "view_live",
]
