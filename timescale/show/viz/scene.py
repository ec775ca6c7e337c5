"""The scene both views show, as a list of meshcat commands.

The arms are drawn side by side along the world y axis (one per track, each on a colour-coded
disc under a label of the same colour), all on one animation clock; a translucent ghost of the
arm (with a small frame at its end effector) marks the goal with each, a shell just outside the
arm's surface (:data:`~timescale.show.viz.meshes.GHOST_INFLATION`); a legend with a time
readout sits at the top of the window (:mod:`timescale.show.viz.overlay`).

The whole scene is sent as a handful of commands, the same for the exported page and the live
viewer: a few ``set_property`` (background, camera, meshcat's grid and axes hidden), the ground
grid, ONE ``set_object`` holding every arm and ghost (their links share one copy of each
mesh, :mod:`timescale.show.viz.threejs`), the legend (a child of the camera) and ONE
``set_animation`` whose clip moves each link of each arm (``<link>.position`` and
``<link>.quaternion`` tracks) and switches the readout's digits.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from timescale.exceptions import TimescaleError
from timescale.show.viz.threejs import (
    FRONT_SIDE,
    ThreeJson,
    column_major,
    hex_colour,
    typed_array,
)

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from timescale.model.robot import Robot
    from timescale.plan.path import JointPath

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

#: The ghost marking the goal configuration: RGBA. Magenta, apart from the schemes' red, blue
#: and green and from the arms' own greys, whites, blacks, golds and beiges.
GHOST_RGBA = (0.86, 0.18, 0.86, 0.42)
#: The ghosts at the via waypoints of a path: the goal's magenta, fainter, so that the goal
#: stays the one that stands out where several overlap.
VIA_GHOST_RGBA = (0.86, 0.18, 0.86, 0.2)
#: The end effector's path along the geometric path (dashed) and the dots at the waypoints:
#: a dark magenta, of the ghosts' family (what was asked for), apart from the schemes' colours
#: (what each arm did: its executed trace, solid, in its colour).
PATH_RGB = (0.55, 0.05, 0.55)
#: points of the geometric path whose end-effector positions make its line (plus the
#: waypoints and the path's breaks, where an arc meets a segment)
PATH_SAMPLES = 600
#: the executed trace: this many points between two frames (the joints interpolated linearly,
#: so that the tool's curve is smooth at 30 frames/s)
TRACE_REFINE = 4
#: Default background gradient (top, bottom), RGB in [0, 1].
DEFAULT_BACKGROUND = ((0.97, 0.98, 1.0), (0.70, 0.74, 0.80))
#: The help line of the legend.
HINT = "drag: orbit · scroll: zoom · Open Controls → Animations: play / pause / scrub"

_ASPECT = 4.0 / 3.0  # framing is computed for the narrower of the usual windows
#: meshcat path of the object holding every arm (animated through its descendants' names)
ARMS_PATH = "/meshcat/arms"
#: meshcat path of the arms' labels (PNG textures: not in the animated object, see overlay.Hud)
LABELS_PATH = "/meshcat/labels"
#: meshcat paths of the legend and of the time readout, children of meshcat's camera
LEGEND_PATH = "/Cameras/default/rotated/<object>/timescale_legend"
CLOCK_PATH = "/Cameras/default/rotated/<object>/timescale_clock"
#: where the meshcat server keeps the animation: a node of its own, created last, so that the
#: server replays it to a browser after every object it animates (it replays its tree depth
#: first, in creation order; the animation's own path is not used by the viewer)
ANIMATION_PATH = "/timescale_animation"


class VizError(TimescaleError, ValueError):
    """Bad input to a viewer function (tracks, fps, goal, labels, colours)."""


# ---- input checks -------------------------------------------------------------------------
def check_fps(fps: float, name: str = "fps") -> float:
    """``fps`` as a positive finite float, else :class:`VizError`."""
    try:
        value = float(fps)
    except (TypeError, ValueError):
        raise VizError(f"{name} must be a positive number, got {fps!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise VizError(f"{name} must be a positive number, got {fps!r}")
    return value


def check_tracks(
    robot: Robot, tracks: Sequence[tuple[ArrayLike, ArrayLike]]
) -> list[tuple[np.ndarray, np.ndarray]]:
    """Each ``(t, q)`` as float arrays, t shape (N,) strictly increasing, q shape (N, n)."""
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


def check_goal(robot: Robot, goal: ArrayLike) -> np.ndarray:
    """The goal as shape (n,) finite floats, else :class:`VizError`."""
    q = np.asarray(goal, dtype=float).reshape(-1)
    if q.shape != (robot.n,) or not np.all(np.isfinite(q)):
        raise VizError(f"goal must be {robot.n} finite numbers, got {np.asarray(goal).tolist()}")
    return q


def check_along(robot: Robot, along: JointPath | None) -> JointPath | None:
    """``along`` if it is a path of the robot's n joints (or None), else :class:`VizError`."""
    if along is None:
        return None
    if not (callable(along) and hasattr(along, "path_interval")):
        raise VizError(f"along must be a JointPath (path(s, order), path_interval), got {along!r}")
    n = int(np.asarray(along(along.s0)).size)
    if n != robot.n:
        raise VizError(f"along: a path of {n} joints, but the robot has {robot.n}")
    return along


def path_configurations(along: JointPath) -> np.ndarray:
    """Configurations along the geometric path [rad or m], shape (K, n): :data:`PATH_SAMPLES`
    points evenly in s, the waypoints' path points and the path's breaks and rest points, in
    order of s (:func:`~timescale.sim.result.waypoint_parameters`)."""
    from timescale.sim.result import waypoint_parameters

    s = np.unique(
        np.concatenate(
            [
                np.linspace(along.s0, along.sf, PATH_SAMPLES),
                waypoint_parameters(along),
                np.asarray(along.breaks, dtype=float),
                np.asarray(along.rests, dtype=float),
            ]
        ).clip(along.s0, along.sf)
    )
    return np.asarray(along(s), dtype=float)


def pick_labels(labels: Sequence[str] | None, count: int) -> list[str]:
    """One name per track (default: none for one track, "1", "2", ... otherwise)."""
    if labels is None:
        return [""] if count == 1 else [str(i + 1) for i in range(count)]
    if isinstance(labels, str) or len(labels) != count:
        raise VizError(f"labels must be a list of {count} names, got {labels!r}")
    return [str(x) for x in labels]


def pick_colors(
    colors: Sequence[Color] | None, names: Sequence[str], count: int
) -> list[np.ndarray]:
    """One RGB (3,) per track: the given colours, else a scheme's colour, else the tab10 cycle."""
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


def background_colours(
    background: Color | tuple[Color, Color] | None,
) -> tuple[np.ndarray, np.ndarray]:
    """``(top, bottom)`` RGB of the background gradient."""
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


# ---- resampling ---------------------------------------------------------------------------
@dataclass(frozen=True)
class Frames:
    """The tracks on one clock: what the animation shows."""

    times: np.ndarray  #: (K,) clip time [s] of each frame, from 0 at ``fps``
    clock: np.ndarray  #: (K,) motion time [s] the readout shows (0 during the first hold)
    q: list[np.ndarray]  #: per track, (K, n) configurations at ``times``
    fps: float  #: frames per second [1/s]


def resample(tracks: Sequence[tuple[np.ndarray, np.ndarray]], fps: float, hold: float) -> Frames:
    """Common frame times [s] from 0, and each track's q at them (linear interpolation).

    The clock starts at the earliest ``t[0]``; ``hold`` [s] of stillness precede and follow;
    a track that ends first holds its last configuration.
    """
    if not (isinstance(hold, int | float) and math.isfinite(hold) and hold >= 0):
        raise VizError(f"hold must be a non-negative number of seconds, got {hold!r}")
    t0 = min(float(t[0]) for t, _ in tracks)
    t1 = max(float(t[-1]) for t, _ in tracks)
    duration = (t1 - t0) + 2.0 * hold
    count = max(int(math.ceil(duration * fps - 1e-9)), 0) + 1
    if count > 200_000:
        raise VizError(f"{count} frames at fps={fps:g}: lower fps or shorten the tracks")
    times = np.arange(count) / fps
    motion_t = times + t0 - hold
    q = []
    for t, qs in tracks:
        if t.size == 1:
            q.append(np.repeat(qs[:1], count, axis=0))
            continue
        cols = [np.interp(motion_t, t, qs[:, j]) for j in range(qs.shape[1])]
        q.append(np.stack(cols, axis=1))
    clock = np.clip(times - hold, 0.0, t1 - t0)
    return Frames(times, clock, q, float(fps))


# ---- camera -------------------------------------------------------------------------------
def plane_normal(robot: Robot) -> np.ndarray | None:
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


def frame_camera(
    points: np.ndarray, azimuth: float, elevation: float, fill: float = 0.9
) -> tuple[np.ndarray, np.ndarray]:
    """Where to look and from where, to fit ``points`` (M, 3) [m] in meshcat's window.

    The camera looks along ``-(cos el cos az, cos el sin az, sin el)`` (angles [rad]), with
    meshcat's vertical field of view and a 4:3 window; ``fill`` is the fraction of the
    half-width and half-height the points may use. Returns the target (3,) and the camera
    position relative to it (3,) [m].
    """
    from timescale.show.viz.overlay import VFOV_DEG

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
    # a fifth of the height is kept free at the top, for the legend and meshcat's controls bar
    b_top = b.max() + (b.max() - b.min()) / 4.0
    target = (
        right * (a.min() + a.max()) / 2 + up * (b.min() + b_top) / 2 + u * (c.min() + c.max()) / 2
    )
    rel = np.vstack([points, target + up * (b_top - float(target @ up))]) - target
    a, b, c = rel @ right, rel @ up, rel @ u
    tan_v = math.tan(math.radians(VFOV_DEG) / 2.0) * fill
    tan_h = tan_v * _ASPECT
    dist = max(0.3, float(np.max(c + np.abs(a) / tan_h)), float(np.max(c + np.abs(b) / tan_v)))
    return target, dist * u


def _translation(v: ArrayLike) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = np.asarray(v, dtype=float)
    return T


def _slug(text: str) -> str:
    """A name three.js animation tracks can address (no ``. / : [ ]``)."""
    return re.sub(r"[^A-Za-z0-9_-]+", "_", text).strip("_") or "arm"


# ---- the scene ----------------------------------------------------------------------------
@dataclass(frozen=True)
class Scene:
    """Everything a view sends, and what it is made of (for tests and reports)."""

    commands: list[dict[str, Any]]  #: meshcat commands, in the order to send them
    arm_names: list[str]  #: the group name of each arm ("arm0_tracking", ...)
    triangles: int  #: triangles of one copy of the arm
    geometries: int  #: geometries sent (each shared by every copy)


class _Kinematics:
    """Placements of the robot's geometry objects at a configuration."""

    def __init__(self, robot: Robot, gmodel: Any) -> None:
        self.model = robot.model
        self.data = robot.model.createData()
        self.gmodel = gmodel
        self.gdata = gmodel.createData()

    def placements(self, q: np.ndarray) -> list[Any]:
        import pinocchio as pin

        pin.forwardKinematics(self.model, self.data, q)
        pin.updateGeometryPlacements(self.model, self.data, self.gmodel, self.gdata)
        return [M.copy() for M in self.gdata.oMg]  # copies: the next call overwrites gdata

    def tip(self, q: np.ndarray) -> np.ndarray:
        """4x4 placement of the last joint's frame (the end effector) at ``q``."""
        import pinocchio as pin

        last = self.model.njoints - 1
        fid = max(
            (i for i, f in enumerate(self.model.frames) if f.parentJoint == last), default=None
        )
        pin.forwardKinematics(self.model, self.data, q)
        if fid is None:
            return np.asarray(self.data.oMi[last].homogeneous)
        pin.updateFramePlacements(self.model, self.data)
        return np.asarray(self.data.oMf[fid].homogeneous)

    def tips(self, qs: np.ndarray) -> np.ndarray:
        """Positions [m] of the end effector (:meth:`tip`) at configurations ``qs`` (m, n):
        shape (m, 3), by Pinocchio's forward kinematics on the robot's model."""
        return np.array([self.tip(q)[:3, 3] for q in qs]).reshape(-1, 3)

    def swept_points(self, qs: np.ndarray) -> np.ndarray:
        """Corners [m] of every geometry's box over configurations ``qs`` (m, n): (M, 3)."""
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
            for M, corners in zip(self.placements(q), boxes, strict=True):
                pts.append(corners @ np.asarray(M.rotation).T + np.asarray(M.translation))
        return np.vstack(pts)


def build_scene(
    robot: Robot,
    frames: Frames,
    goal: np.ndarray | None,
    labels: Sequence[str],
    rgbs: Sequence[np.ndarray],
    *,
    offset: float | None = None,
    tint: bool | None = None,
    view: tuple[float, float] | None = None,
    background: Color | tuple[Color, Color] | None = None,
    grid: bool = True,
    title: str = "",
    loop: bool = True,
    rate: float = 1.0,
    max_triangles: int | None = None,
    along: JointPath | None = None,
) -> Scene:
    """The meshcat commands of the scene (see the module's docstring).

    Args:
        robot: the arm; frames: the tracks on one clock (:func:`resample`).
        goal: goal configuration (n,) for the ghosts, or None.
        along: the geometric path the arms were to follow (a
            :class:`~timescale.plan.path.JointPath`), or None. With it, each arm gets a
            fainter ghost (:data:`VIA_GHOST_RGBA`) at each via waypoint (those between the
            start and the goal), the end effector's path along it as a dashed line with a dot
            at each waypoint (:data:`PATH_RGB`; forward kinematics of
            :func:`path_configurations`), and its own executed end-effector trace, solid, in
            its colour.
        labels, rgbs: name and RGB colour (3,) of each arm.
        offset: spacing [m] of the arms along y (None: from the swept volume; 0: overlaid).
        tint: paint each arm in its colour (default: when overlaid).
        view: camera ``(azimuth, elevation)`` [deg] (None: a 3/4 view, or square onto the
            plane of motion of a planar arm).
        background: a colour or a ``(top, bottom)`` gradient; grid: draw the ground grid.
        title: the legend's first line.
        loop: the animation repeats (else plays once and stops on its last frame).
        rate: playback speed (1.0 = real time).
        max_triangles: triangle budget of one arm (:data:`~.meshes.DEFAULT_MAX_TRIANGLES`).
    """
    import timescale.show.viz.meshes as meshes
    import timescale.show.viz.overlay as overlay

    budget = meshes.DEFAULT_MAX_TRIANGLES if max_triangles is None else int(max_triangles)
    gmodel, links = meshes.arm_meshes(robot, budget)
    kin = _Kinematics(robot, gmodel)
    count = len(frames.q)

    # along a path: the via waypoints' ghosts, the tool's path and each arm's executed trace
    if along is not None:
        from timescale.sim.result import path_waypoints

        waypoints = path_waypoints(along)
        vias = waypoints[1:-1]
        tool_path = kin.tips(path_configurations(along))
        tool_waypoints = kin.tips(waypoints)
        traces = [kin.tips(_refine(f, TRACE_REFINE)) for f in frames.q]
    else:
        vias = np.zeros((0, robot.n))
        tool_path = tool_waypoints = np.zeros((0, 3))
        traces = []

    # points swept by one arm's geometry (robot frame): the spacing along y, the framing
    clouds = [kin.swept_points(f) for f in frames.q]
    if goal is not None:
        clouds.append(kin.swept_points(goal[None, :]))
    if vias.size:
        clouds.append(kin.swept_points(vias))
    clouds.append(tool_path)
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
        normal = plane_normal(robot)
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
    target, cam = frame_camera(everything, azimuth, elevation)

    commands: list[dict[str, Any]] = []

    def prop(path: str, key: str, value: Any) -> None:
        commands.append({"type": "set_property", "path": path, "property": key, "value": value})

    # the whole scene is shifted so that the target is the world origin, which is the point
    # meshcat's orbit controls look at and turn about
    commands.append(
        {"type": "set_transform", "path": "/meshcat", "matrix": column_major(_translation(-target))}
    )
    # meshcat's own 20 m grid is hidden: its lines that pass behind the camera vanish in
    # software WebGL; a grid under the scene replaces it
    prop("/Grid", "visible", False)
    prop("/Axes", "visible", False)
    top_rgb, bottom_rgb = background_colours(background)
    prop("/Background", "top_color", [float(x) for x in top_rgb])
    prop("/Background", "bottom_color", [float(x) for x in bottom_rgb])
    # the camera lives in meshcat's y-up "rotated" frame: (x, y, z)_world -> (x, z, -y)
    prop(
        "/Cameras/default/rotated/<object>",
        "position",
        [float(cam[0]), float(cam[2]), float(-cam[1])],
    )
    if grid:
        commands.append(_ground_grid(everything))

    # ---- the arms: one object, every copy naming the same geometries
    js = ThreeJson("timescale")
    shared: list[list[tuple[str, np.ndarray, Any]]] = []  # per link: (geometry, matrix, rgba)
    ghostly: list[list[tuple[str, np.ndarray]]] = []  # per link: the ghost's (geometry, matrix)
    for link in links:
        shared.append([(*js.mesh(p.vertices, p.faces, p.normals), p.rgba) for p in link.parts])
        if (goal is None and not vias.size) or not link.moving:
            ghostly.append([])
        else:
            ghostly.append([js.mesh(p.vertices, p.faces, p.normals) for p in link.ghost_parts])
    # the ghost is a shell just outside the arm's surface (meshes.GHOST_INFLATION): where the
    # arm stands in it, the arm (opaque, drawn first) shows through an even tint
    ghost_material = js.phong(GHOST_RGBA, side=FRONT_SIDE)
    via_material = js.phong(VIA_GHOST_RGBA, side=FRONT_SIDE)
    frame0 = [kin.placements(f[0]) for f in frames.q]
    goal_placements = None if goal is None else kin.placements(goal)
    via_placements = [kin.placements(q) for q in vias]
    if tool_path.size:
        dash = 0.015 * max(size, 0.3)
        path_line = js.polyline(tool_path, dashed=True)
        path_material = js.material(
            "LineDashedMaterial",
            color=hex_colour(PATH_RGB),
            dashSize=dash,
            gapSize=0.6 * dash,
            scale=1.0,
        )
        dots = js.polyline(tool_waypoints)
        dot_material = js.material(
            "PointsMaterial", color=hex_colour(PATH_RGB), size=9, sizeAttenuation=False
        )

    def ghost(tag: str, placements: list[Any], material: str) -> list[dict[str, Any]]:
        """The ghost's links (moving ones: no second copy of the fixed base) at ``placements``."""
        nodes = []
        for link, ghost_parts in zip(links, ghostly, strict=True):
            if not link.moving:
                continue
            name = f"{tag}__{_slug(link.name)}"
            meshes_ = [
                js.node("Mesh", f"{name}__part{j}", M, geometry=geometry, material=material)
                for j, (geometry, M) in enumerate(ghost_parts)
            ]
            placement = np.asarray(placements[link.index].homogeneous)
            nodes.append(js.node("Group", name, placement, children=meshes_))
        return nodes

    triad = _triad(js, 0.12 * max(reach, 0.3)) if goal is not None else None
    disc = js.cylinder(disc_radius, 0.004) if (count > 1 or any(labels)) else None

    arm_names = []
    arm_nodes = []
    moving: list[tuple[int, str, int]] = []  # (arm, link node name, geometry index)
    for i in range(count):
        arm = f"arm{i}" + (f"_{_slug(labels[i])}" if labels[i] else "")
        arm_names.append(arm)
        tint_material = js.phong((*map(float, rgbs[i]), 1.0)) if tinted else None
        robot_links = []
        for link, parts in zip(links, shared, strict=True):
            name = f"{arm}__robot__{_slug(link.name)}"
            meshes_ = [
                js.node(
                    "Mesh",
                    f"{name}__part{j}",
                    M,
                    geometry=geometry,
                    material=tint_material or js.phong(rgba),
                )
                for j, (geometry, M, rgba) in enumerate(parts)
            ]
            placement = np.asarray(frame0[i][link.index].homogeneous)
            robot_links.append(js.node("Group", name, placement, children=meshes_))
            if link.moving:
                moving.append((i, name, link.index))
        children = [js.node("Group", f"{arm}__robot", children=robot_links)]
        for k, placements in enumerate(via_placements):  # waypoint k + 2 (1 = the start)
            tag = f"{arm}__via{k + 2}"
            children.append(js.node("Group", tag, children=ghost(tag, placements, via_material)))
        if tool_path.size:
            children.append(
                js.node("Line", f"{arm}__path", geometry=path_line, material=path_material)
            )
            children.append(
                js.node("Points", f"{arm}__waypoints", geometry=dots, material=dot_material)
            )
            trace_material = js.material("LineBasicMaterial", color=hex_colour(rgbs[i]))
            children.append(
                js.node(
                    "Line",
                    f"{arm}__trace",
                    geometry=js.polyline(traces[i]),
                    material=trace_material,
                )
            )
        if goal_placements is not None:
            ghost_links = ghost(f"{arm}__goal", goal_placements, ghost_material)
            assert triad is not None and goal is not None
            ghost_links.append(
                js.node(
                    "LineSegments",
                    f"{arm}__goal__target",
                    kin.tip(goal),
                    geometry=triad[0],
                    material=triad[1],
                )
            )
            children.append(js.node("Group", f"{arm}__goal", children=ghost_links))
        if disc is not None:
            R = np.eye(4)
            R[1:3, 1:3] = [[0.0, -1.0], [1.0, 0.0]]  # three.js cylinders are along y
            R[2, 3] = 0.002
            children.append(
                js.node(
                    "Mesh",
                    f"{arm}__disc",
                    R,
                    geometry=disc,
                    material=js.phong((*map(float, rgbs[i]), 0.85)),
                )
            )
        arm_nodes.append(js.node("Group", arm, _translation(shifts[i]), children=children))
    root = js.node("Group", "arms", children=arm_nodes)
    commands.append({"type": "set_object", "path": ARMS_PATH, "object": js.payload(root)})
    numbers = len(vias) > 0  # each via waypoint's number (1 = the start) by its dot
    if any(labels) or numbers:
        lj = ThreeJson("timescale-labels")
        nodes = [
            _label(lj, f"{arm}__label", labels[i], rgbs[i], label_z, label_w, azimuth, shifts[i])
            for i, arm in enumerate(arm_names)
            if labels[i]
        ]
        number_w = 0.4 * max(size, 0.3)  # its digit is about a tenth of that tall
        for i, arm in enumerate(arm_names):
            for k in range(1, len(vias) + 1) if numbers else ():
                x, y, z = tool_waypoints[k]
                nodes.append(
                    _label(
                        lj,
                        f"{arm}__number{k + 1}",
                        str(k + 1),
                        np.asarray(PATH_RGB),
                        float(z) + 0.01 * size,
                        number_w,
                        azimuth,
                        shifts[i] + np.array([x, y, 0.0]),
                    )
                )
        root = lj.node("Group", "labels", children=nodes)
        commands.append({"type": "set_object", "path": LABELS_PATH, "object": lj.payload(root)})

    # ---- the legend with the time readout
    more: list[tuple[str, Any]] = []
    if vias.size:
        faint = np.asarray(GHOST_RGBA[:3]) * VIA_GHOST_RGBA[3] + (1 - VIA_GHOST_RGBA[3])
        more.append(("waypoints (ghosts)", faint))  # as it looks over a white background
    if tool_path.size:
        more.append(("tool path (dashed)", PATH_RGB))
    hud = overlay.hud(
        title,
        labels,
        rgbs,
        None if goal is None else GHOST_RGBA[:3],
        frames.clock,
        HINT,
        more,
    )
    commands.append({"type": "set_object", "path": LEGEND_PATH, "object": hud.legend})
    commands.append({"type": "set_object", "path": CLOCK_PATH, "object": hud.clock})

    # ---- the animation: one clip for the arms, one for the readout, on one clock
    commands.append(
        _animation(kin, frames, moving, hud.tracks, loop=loop, rate=check_fps(rate, "rate"))
    )
    return Scene(commands, arm_names, meshes.triangle_count(links), len(js.geometries))


def _animation(
    kin: _Kinematics,
    frames: Frames,
    moving: Sequence[tuple[int, str, int]],
    hud_tracks: list[dict[str, Any]],
    *,
    loop: bool,
    rate: float,
) -> dict[str, Any]:
    """The ``set_animation`` command: key times in frames, ``fps`` scaled by ``rate``."""
    import pinocchio as pin

    keys = np.arange(len(frames.times), dtype=np.float32)
    pos = {name: np.empty((len(keys), 3), np.float32) for _, name, _ in moving}
    quat = {name: np.empty((len(keys), 4), np.float32) for _, name, _ in moving}
    by_arm: dict[int, list[tuple[str, int]]] = {}
    for i, name, index in moving:
        by_arm.setdefault(i, []).append((name, index))
    for i, nodes in by_arm.items():
        for k, q in enumerate(frames.q[i]):
            oMg = kin.placements(q)
            for name, index in nodes:
                M = oMg[index]
                pos[name][k] = np.asarray(M.translation)
                xyzw = np.asarray(pin.Quaternion(M.rotation).coeffs())
                if k and float(np.dot(quat[name][k - 1], xyzw)) < 0.0:
                    xyzw = -xyzw  # keep the sign continuous for slerp
                quat[name][k] = xyzw
    times = typed_array(keys)
    arm_tracks = []
    for _, name, _ in moving:
        arm_tracks.append(
            {
                "name": f"{name}.position",
                "type": "vector3",
                "times": times,
                "values": typed_array(pos[name]),
            }
        )
        arm_tracks.append(
            {
                "name": f"{name}.quaternion",
                "type": "quaternion",
                "times": times,
                "values": typed_array(quat[name]),
            }
        )
    fps = frames.fps * rate
    clips = [{"path": ARMS_PATH, "clip": {"fps": fps, "name": "default", "tracks": arm_tracks}}]
    if hud_tracks:
        clips.append(
            {"path": CLOCK_PATH, "clip": {"fps": fps, "name": "default", "tracks": hud_tracks}}
        )
    return {
        "type": "set_animation",
        "path": ANIMATION_PATH,
        "animations": clips,
        "options": {"play": True, "repetitions": 1_000_000_000 if loop else 1},
    }


def _refine(qs: np.ndarray, factor: int) -> np.ndarray:
    """``qs`` (K, n) with ``factor`` − 1 configurations linearly between each two, (F, n)."""
    if qs.shape[0] < 2 or factor <= 1:
        return qs
    u = np.linspace(0.0, qs.shape[0] - 1.0, (qs.shape[0] - 1) * factor + 1)
    return np.stack([np.interp(u, np.arange(qs.shape[0]), qs[:, j]) for j in range(qs.shape[1])], 1)


def _ground_grid(points: np.ndarray) -> dict[str, Any]:
    """Grey lines at z = 0 under the scene, on a round spacing, a margin around ``points``."""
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
    js = ThreeJson("timescale-grid")
    geometry = js.lines(np.array(segs))
    material = js.material("LineBasicMaterial", color=0x8A8F99, transparent=True, opacity=0.6)
    root = js.node("LineSegments", "ground_grid", geometry=geometry, material=material)
    return {"type": "set_object", "path": "/meshcat/ground_grid", "object": js.payload(root)}


def _triad(js: ThreeJson, length: float) -> tuple[str, str]:
    """Red, green, blue axes of ``length`` [m]: (geometry, material) uuids."""
    pts = np.array([[0, 0, 0], [1, 0, 0], [0, 0, 0], [0, 1, 0], [0, 0, 0], [0, 0, 1]]) * length
    cols = np.array([[1, 0, 0], [1, 0.6, 0], [0, 1, 0], [0.6, 1, 0], [0, 0, 1], [0, 0.6, 1]])
    return js.lines(pts, cols), js.material("LineBasicMaterial", vertexColors=True)


def _label(
    js: ThreeJson,
    name: str,
    text: str,
    rgb: np.ndarray,
    z: float,
    width: float,
    azimuth: float,
    shift: np.ndarray,
) -> dict[str, Any]:
    """A plane with ``text`` in colour ``rgb``, above the arm, facing the camera's azimuth."""
    from timescale.show.viz.overlay import label_png

    height = width / 4.0
    texture = js.png_texture(label_png(text, rgb))
    material = js.material("MeshBasicMaterial", map=texture, transparent=True, opacity=1.0, side=2)
    right = np.array([-math.sin(azimuth), math.cos(azimuth), 0.0])
    normal = np.array([math.cos(azimuth), math.sin(azimuth), 0.0])
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2] = right, [0.0, 0.0, 1.0], normal
    T[:3, 3] = shift + np.array([0.0, 0.0, z + height / 2.0])
    return js.node("Mesh", name, T, geometry=js.plane(width, height), material=material)
