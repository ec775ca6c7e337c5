"""The arm's visual geometry as triangle meshes, read with trimesh and simplified to a budget.

Every visual geometry object of the robot becomes one :class:`LinkMesh`: its triangles in the
geometry object's frame (URDF mesh scale applied), one :class:`MeshPart` per colour, with
smooth-shading normals that keep creases sharp.

* Mesh files (Collada ``.dae`` through pycollada, STL, OBJ, ...) are read by
  :func:`trimesh.load`; a Collada file keeps its materials' colours, unless the URDF gives the
  link a ``<material>``. Each file is checked against the box of the triangles coal loaded for
  Pinocchio, so that it sits where Pinocchio's kinematics put it; a file trimesh cannot read,
  or that does not match, is drawn from coal's triangles instead.
* URDF primitives (box, sphere, cylinder, capsule, cone, ellipsoid) are tessellated by
  :mod:`trimesh.creation`. A robot without visual geometry is drawn as a stick figure.
* CAD exports carry far more triangles than a browser window shows (so101: 399k, z1: 244k),
  and software WebGL draws every one of them each frame, for each copy of the arm. If the arm
  has more than ``max_triangles`` in all, every part is decimated by the same factor with
  quadric edge collapse (``fast-simplification``), which keeps the silhouette. Where it
  stops early (it will not collapse an edge that folds a face, and so101's servo housings,
  full of screw holes, then keep a third of their faces), the part is clustered on a grid
  instead (vertices in one cell merged; :func:`cluster`).
* The goal ghost is the arm's own (decimated) surface pushed out along its normals by
  :data:`GHOST_INFLATION` of the arm's size: a translucent shell just outside the arm. Where the
  arm stands in its ghost (it has arrived, or a joint does not move) the shell is in front of
  the arm's surface everywhere, so the arm shows through an even tint; a ghost on the arm's
  very surface (or a coarser copy, whose faces cross the arm's) fought it for depth and showed
  as magenta speckles. The shell has the arm's triangles (the coarser copy had a third): a
  ``--scheme all`` page of so101 is 3.6 MB instead of 2.8 MB, of ur5 3.2 MB instead of 2.7 MB.

trimesh, pycollada and fast-simplification are imported inside these functions only.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from timescale.model.robot import Robot

#: Triangle budget of one arm (all its geometry): more is decimated to this. At 1024 x 768 a
#: link of a side-by-side view covers a few thousand pixels, so this is well beyond what shows.
DEFAULT_MAX_TRIANGLES = 60_000
#: How far the goal ghost's shell stands out of the arm's surface, as a fraction of the largest
#: link's size (its box diagonal) [–]: UR5 3.4 mm, so101 1 mm (at least :data:`_MIN_INFLATION`).
GHOST_INFLATION = 0.006
_MIN_INFLATION = 5e-4  # [m]
#: Parts this small (triangles) are never decimated (bolts, caps: decimating them shows).
_MIN_TRIANGLES = 400
#: Faces meeting at more than this angle [deg] get a hard edge (separate normals).
CREASE_ANGLE = 30.0
#: Colour of a part that has none (no URDF material, no colour in the file); Pinocchio's own
#: 0.9 grey is too pale on the light background.
DEFAULT_RGBA = (0.68, 0.70, 0.74, 1.0)
_PINOCCHIO_DEFAULT_RGBA = (0.9, 0.9, 0.9, 1.0)


@dataclass(frozen=True, eq=False)
class MeshPart:
    """Triangles of one colour, in their geometry object's frame."""

    vertices: np.ndarray  #: (k, 3) float32 [m], mesh scale applied
    faces: np.ndarray  #: (m, 3) uint32 indices into ``vertices``
    normals: np.ndarray | None  #: (k, 3) float32 unit normals, or None
    rgba: tuple[float, float, float, float]  #: colour, 4 floats in [0, 1]


@dataclass(frozen=True, eq=False)
class LinkMesh:
    """One visual geometry object of the robot, ready to draw."""

    name: str  #: the geometry object's name
    index: int  #: its index in the geometry model (for its placement)
    moving: bool  #: attached to a joint (else to the fixed base)
    parts: tuple[MeshPart, ...]  #: one per colour
    ghost_parts: tuple[MeshPart, ...]  #: the same, pushed out along the normals: the ghost
    source: str  #: where the triangles come from: "file", "coal" or "primitive"
    triangles_in: int  #: triangles before simplification


def read_mesh(
    path: str | os.PathLike[str], *, scale: ArrayLike = (1.0, 1.0, 1.0)
) -> list[tuple[Any, tuple[float, ...] | None]]:
    """The triangle meshes of a mesh file, one per material, with each one's colour.

    Reads the file with :func:`trimesh.load` (Collada through pycollada), with the file's node
    transforms and units applied and then ``scale`` (the URDF mesh scale, shape (3,)). Returns
    ``(trimesh.Trimesh, rgba or None)`` pairs; ``None`` where the file gives no colour.
    Raises ValueError (or the reader's error) on a file it cannot read.
    """
    import trimesh

    loaded: Any = trimesh.load(os.fspath(path), force="scene")
    meshes = [g for g in loaded.dump() if isinstance(g, trimesh.Trimesh) and len(g.faces)]
    if not meshes:
        raise ValueError(f"no triangles in '{path}'")
    S = np.diag([*np.asarray(scale, dtype=float).reshape(3), 1.0])
    out = []
    for mesh in meshes:
        rgba = _file_colour(mesh)
        mesh = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)
        mesh.apply_transform(S)
        out.append((mesh, rgba))
    return out


def _file_colour(mesh: Any) -> tuple[float, ...] | None:
    """A trimesh mesh's own colour: its material's base colour, or its face/vertex colour."""
    visual = mesh.visual
    colour = None
    material = getattr(visual, "material", None)
    if material is not None:
        colour = getattr(material, "baseColorFactor", None)
        if colour is None:
            colour = getattr(material, "diffuse", None)
        image = getattr(material, "baseColorTexture", None) or getattr(material, "image", None)
        if colour is None and image is not None:
            return None  # a texture: no single colour
    elif getattr(visual, "kind", None) in ("face", "vertex"):
        colour = visual.main_color
    if colour is None:
        return None
    c = np.asarray(colour, dtype=float).reshape(-1)
    if c.size < 3:
        return None
    if np.issubdtype(np.asarray(colour).dtype, np.integer) or c.max() > 1.0:
        c = c / 255.0
    return (float(c[0]), float(c[1]), float(c[2]), 1.0 if c.size < 4 else float(c[3]))


def arm_meshes(
    robot: Robot, max_triangles: int = DEFAULT_MAX_TRIANGLES
) -> tuple[Any, list[LinkMesh]]:
    """The geometry model to place and the meshes to draw, simplified to ``max_triangles``,
    each with its ghost's shell (:data:`GHOST_INFLATION`).

    Returns ``(geometry_model, links)``: the robot's visual model (or a stick figure of its
    joints if it has none) and one :class:`LinkMesh` per geometry object it can draw, in the
    model's order. Geometry of a kind it cannot tessellate (a plane, a height field) is left out.
    """
    import trimesh

    vm = robot.visual_model
    gmodel = _stick_figure(robot.model) if vm is None or vm.ngeoms == 0 else vm
    loaded: list[tuple[int, Any, str, list[tuple[Any, tuple[float, ...]]]]] = []
    for k, go in enumerate(gmodel.geometryObjects):
        got = _geometry_meshes(go)
        if got is not None:
            loaded.append((k, go, got[0], got[1]))
    total = sum(len(m.faces) for _, _, _, pieces in loaded for m, _ in pieces)
    factor = min(1.0, max_triangles / max(total, 1))
    sizes = [
        float(np.linalg.norm(np.ptp(np.vstack([m.vertices for m, _ in pieces]), axis=0)))
        for _, _, _, pieces in loaded
    ]
    inflation = max(_MIN_INFLATION, GHOST_INFLATION * max(sizes, default=0.0))
    links = []
    for k, go, source, pieces in loaded:
        by_colour: dict[tuple[float, ...], list[Any]] = {}
        for mesh, rgba in pieces:
            by_colour.setdefault(rgba, []).append(mesh)
        parts: list[MeshPart] = []
        ghost_parts: list[MeshPart] = []
        for rgba, meshes in by_colour.items():
            key = _cache_key(go, source, rgba, factor, inflation)
            pair = _CACHE.get(key) if key is not None else None
            if pair is None and key is not None:
                pair = _disk_get(key)
            if pair is None:
                mesh = meshes[0] if len(meshes) == 1 else trimesh.util.concatenate(meshes)
                pair = _part_and_ghost(mesh, rgba, factor, inflation)
                if key is not None and pair is not None:
                    _disk_put(key, pair)
            if key is not None:
                if len(_CACHE) > 512:
                    _CACHE.clear()
                _CACHE[key] = pair
            if pair is not None:
                parts.append(pair[0])
                ghost_parts.append(pair[1])
        if parts:
            links.append(
                LinkMesh(
                    name=str(go.name),
                    index=k,
                    moving=int(go.parentJoint) != 0,
                    parts=tuple(parts),
                    ghost_parts=tuple(ghost_parts),
                    source=source,
                    triangles_in=sum(len(m.faces) for m, _ in pieces),
                )
            )
    return gmodel, links


def _geometry_meshes(go: Any) -> tuple[str, list[tuple[Any, tuple[float, ...]]]] | None:
    """``(source, [(trimesh, rgba)])`` of one geometry object, or None if it cannot be drawn."""
    geom = go.geometry
    kind = type(geom).__name__
    urdf_rgba = tuple(float(c) for c in go.meshColor)
    override = bool(go.overrideMaterial)
    fallback = DEFAULT_RGBA if np.allclose(urdf_rgba, _PINOCCHIO_DEFAULT_RGBA) else urdf_rgba
    if kind.startswith("BVHModel") or kind.startswith("Convex"):
        path = str(go.meshPath or "")
        if path and os.path.isfile(path):
            pieces = _matching_file(go, path)
            if pieces is not None:
                return "file", [
                    (m, urdf_rgba if override else (rgba or fallback)) for m, rgba in pieces
                ]
        mesh = _coal_mesh(geom)
        return None if mesh is None else ("coal", [(mesh, fallback)])
    mesh = _primitive(geom)
    return None if mesh is None else ("primitive", [(mesh, urdf_rgba)])


def _matching_file(go: Any, path: str) -> list[tuple[Any, tuple[float, ...] | None]] | None:
    """The file's meshes if trimesh reads it and its box matches coal's triangles, else None."""
    try:
        pieces = read_mesh(path, scale=np.asarray(go.meshScale, dtype=float))
    except Exception:  # noqa: BLE001 - any reader failure: draw coal's triangles instead
        return None
    geom = go.geometry
    geom.computeLocalAABB()
    want_lo, want_hi = np.array(geom.aabb_local.min_), np.array(geom.aabb_local.max_)
    allv = np.vstack([m.vertices for m, _ in pieces])
    tol = 0.02 * float(np.linalg.norm(want_hi - want_lo)) + 1e-3
    if np.all(np.abs(allv.min(axis=0) - want_lo) < tol) and np.all(
        np.abs(allv.max(axis=0) - want_hi) < tol
    ):
        return pieces
    return None


def _coal_mesh(geom: Any) -> Any:
    """coal's own triangles of a BVH model or convex (already scaled), as a trimesh mesh."""
    import trimesh

    try:
        vertices = np.asarray(geom.vertices(), dtype=float).reshape(-1, 3)
        n = int(geom.num_tris)
        faces = np.array(
            [[int(geom.tri_indices(i)[j]) for j in range(3)] for i in range(n)], dtype=np.int64
        ).reshape(-1, 3)
    except (AttributeError, TypeError, RuntimeError):
        return None
    if len(faces) == 0:
        return None
    return trimesh.Trimesh(vertices, faces, process=False)


def _primitive(geom: Any) -> Any:
    """A URDF/coal primitive tessellated by trimesh, centred as coal has it; else None."""
    import trimesh.creation as tc

    kind = type(geom).__name__
    if kind == "Box":
        return tc.box(extents=2.0 * np.asarray(geom.halfSide, dtype=float))
    if kind == "Sphere":
        return tc.icosphere(subdivisions=3, radius=float(geom.radius))
    if kind == "Ellipsoid":
        mesh = tc.icosphere(subdivisions=3, radius=1.0)
        mesh.apply_scale(np.asarray(geom.radii, dtype=float))
        return mesh
    if kind == "Cylinder":
        return tc.cylinder(
            radius=float(geom.radius), height=2.0 * float(geom.halfLength), sections=48
        )
    if kind == "Capsule":
        return tc.capsule(
            height=2.0 * float(geom.halfLength), radius=float(geom.radius), count=[32, 16]
        )
    if kind == "Cone":  # trimesh's base is at z = 0, coal's cone is centred
        mesh = tc.cone(radius=float(geom.radius), height=2.0 * float(geom.halfLength), sections=48)
        mesh.apply_translation([0.0, 0.0, -float(geom.halfLength)])
        return mesh
    return None


#: decimated parts of mesh files, by file (path, time, size), scale, colour, factor and the
#: ghost's inflation: a run that writes the page and then opens the viewer decimates once
_CACHE: dict[tuple[Any, ...], tuple[MeshPart, MeshPart] | None] = {}


def _cache_key(
    go: Any, source: str, rgba: tuple[float, ...], factor: float, inflation: float
) -> tuple[Any, ...] | None:
    if source != "file":
        return None
    try:
        st = os.stat(go.meshPath)
    except OSError:
        return None
    scale = tuple(float(x) for x in go.meshScale)
    return (str(go.meshPath), st.st_mtime_ns, st.st_size, scale, rgba, factor, inflation)


#: the folder of the decimated parts kept between runs (:func:`mesh_cache_dir`)
CACHE_ENV = "TIMESCALE_MESH_CACHE"
#: bump when the decimation, the shading or the ghost's shell change: old entries are ignored
_DISK_VERSION = 2
_HASHES: dict[tuple[str, int, int], str] = {}


def mesh_cache_dir() -> Path | None:
    """Where the decimated parts of mesh files are kept between runs: ``$TIMESCALE_MESH_CACHE``
    (``0`` or ``off``: nowhere), else ``$XDG_CACHE_HOME/timescale/meshes``, else
    ``~/.cache/timescale/meshes``. Decimating so101's 399k triangles takes about 4 s; a page of
    an arm seen before reads the result instead (one .npz per part, keyed by the file's
    content, scale, colour, budget factor and ghost inflation)."""
    env = os.environ.get(CACHE_ENV)
    if env is not None:
        return None if env.strip().lower() in ("", "0", "off", "no") else Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "timescale" / "meshes"


def _disk_name(key: tuple[Any, ...]) -> str | None:
    """The cache file's name for an in-memory key: the file's content hash, not its path."""
    import hashlib

    path, mtime, size = str(key[0]), int(key[1]), int(key[2])
    digest = _HASHES.get((path, mtime, size))
    if digest is None:
        try:
            with open(path, "rb") as fh:
                digest = hashlib.sha256(fh.read()).hexdigest()
        except OSError:
            return None
        _HASHES[(path, mtime, size)] = digest
    rest = repr((_DISK_VERSION, digest, *key[3:])).encode()
    return hashlib.sha256(rest).hexdigest()[:40] + ".npz"


def _disk_get(key: tuple[Any, ...]) -> tuple[MeshPart, MeshPart] | None:
    """The part and ghost kept for ``key``, or None (no cache, no entry, an unreadable one)."""
    folder = mesh_cache_dir()
    name = None if folder is None else _disk_name(key)
    if folder is None or name is None:
        return None
    try:
        with np.load(folder / name) as z:
            rgba = tuple(float(x) for x in z["rgba"])
            pair = tuple(
                MeshPart(
                    vertices=z[f"{k}_v"].astype(np.float32),
                    faces=z[f"{k}_f"].astype(np.uint32),
                    normals=z[f"{k}_n"].astype(np.float32),
                    rgba=(rgba[0], rgba[1], rgba[2], rgba[3]),
                )
                for k in ("part", "ghost")
            )
    except (OSError, KeyError, ValueError, IndexError):
        return None
    return pair[0], pair[1]


def _disk_put(key: tuple[Any, ...], pair: tuple[MeshPart, MeshPart]) -> None:
    """Keep ``pair`` for ``key`` (atomically); a cache that cannot be written is skipped."""
    import tempfile

    folder = mesh_cache_dir()
    name = None if folder is None else _disk_name(key)
    if folder is None or name is None:
        return
    arrays: dict[str, np.ndarray] = {"rgba": np.asarray(pair[0].rgba, dtype=float)}
    for k, part in zip(("part", "ghost"), pair, strict=True):
        arrays[f"{k}_v"], arrays[f"{k}_f"] = part.vertices, part.faces
        arrays[f"{k}_n"] = (
            part.normals if part.normals is not None else np.zeros_like(part.vertices)
        )
    tmp = None
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=".part.", suffix=".npz", dir=folder)
        with os.fdopen(fd, "wb") as fh:
            np.savez(fh, **arrays)  # type: ignore[arg-type]
        os.replace(tmp, folder / name)
        tmp = None
    except OSError:
        pass
    finally:
        if tmp is not None:
            Path(tmp).unlink(missing_ok=True)


def _part_and_ghost(
    mesh: Any, rgba: tuple[float, ...], factor: float, inflation: float
) -> tuple[MeshPart, MeshPart] | None:
    """One colour of a link: the arm's part and the ghost's, the same triangles and shading
    with every vertex pushed out by ``inflation`` [m] along the normal of the connected
    (welded) surface at its position, so the shell has no cracks at the creases the shading
    splits into separate vertices."""
    welded = _weld(mesh)
    if len(welded.faces) == 0:
        return None
    fine, _ = _decimate(welded, factor)
    part = _shade(fine, rgba)
    # each shaded vertex is a copy of one welded vertex: find it by its (float32) position
    where = {
        row.tobytes(): k
        for k, row in enumerate(np.ascontiguousarray(fine.vertices, dtype=np.float32))
    }
    source = np.array([where[row.tobytes()] for row in part.vertices], dtype=np.int64)
    push = inflation * np.asarray(fine.vertex_normals, dtype=float)[source]
    ghost = MeshPart(
        vertices=(part.vertices + push).astype(np.float32),
        faces=part.faces,
        normals=part.normals,
        rgba=part.rgba,
    )
    return part, ghost


def _weld(mesh: Any) -> Any:
    """A copy with coincident vertices merged (decimation needs the faces connected) and
    degenerate faces dropped."""
    import trimesh

    mesh = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)
    mesh.merge_vertices(merge_tex=True, merge_norm=True)
    mesh.update_faces(mesh.nondegenerate_faces())
    mesh.remove_unreferenced_vertices()
    return mesh


def _decimate(mesh: Any, factor: float, stuck: bool = False) -> tuple[Any, bool]:
    """``mesh`` reduced to ``factor`` of its faces (at least :data:`_MIN_TRIANGLES`), and
    whether quadric collapse got stuck (then, or if ``stuck`` already, it is clustered)."""
    if factor >= 1.0 or len(mesh.faces) <= _MIN_TRIANGLES:
        return mesh, stuck
    target = max(_MIN_TRIANGLES, int(math.ceil(factor * len(mesh.faces))))
    if target >= len(mesh.faces):
        return mesh, stuck
    if not stuck:
        import fast_simplification
        import trimesh

        points, triangles = fast_simplification.simplify(
            np.asarray(mesh.vertices, dtype=np.float64),
            np.asarray(mesh.faces, dtype=np.int64),
            target_count=target,
        )
        if 0 < len(triangles) <= 1.25 * target:
            return trimesh.Trimesh(points, triangles, process=False), False
    clustered = cluster(mesh, target)
    return (clustered if len(clustered.faces) else mesh), True


def _shade(mesh: Any, rgba: tuple[float, ...]) -> MeshPart:
    """Smooth-shading normals, split where faces meet at more than :data:`CREASE_ANGLE`."""
    import trimesh

    smooth = trimesh.graph.smooth_shade(mesh, angle=math.radians(CREASE_ANGLE))
    normals = np.array(smooth.vertex_normals, dtype=float)
    length = np.linalg.norm(normals, axis=1)
    bad = ~(np.abs(length - 1.0) < 1e-3)
    if np.any(bad):  # a vertex whose faces cancel out: take the normal of one of them
        first = np.full(len(normals), -1)
        first[smooth.faces[::-1].reshape(-1)] = np.repeat(np.arange(len(smooth.faces))[::-1], 3)
        face_normals = np.asarray(smooth.face_normals, dtype=float)
        normals[bad] = face_normals[first[bad]]
        length = np.linalg.norm(normals, axis=1)
        normals[~(length > 0.5)] = [0.0, 0.0, 1.0]
    return MeshPart(
        vertices=np.asarray(smooth.vertices, dtype=np.float32),
        faces=np.asarray(smooth.faces, dtype=np.uint32),
        normals=np.asarray(normals, dtype=np.float32),
        rgba=(float(rgba[0]), float(rgba[1]), float(rgba[2]), float(rgba[3])),
    )


def cluster(mesh: Any, target: int) -> Any:
    """``mesh`` with its vertices merged on a cubic grid, to about ``target`` faces or fewer.

    Vertex clustering: the vertices in one cell become their mean; faces that lose a corner,
    and duplicates, are dropped. The cell starts at a third of the side of a triangle of the
    wanted size (``sqrt(2 area / target)``) and grows by 30 % until at most 1.1 ``target``
    faces remain (8 tries).
    """
    import trimesh

    v = np.asarray(mesh.vertices, dtype=float)
    f = np.asarray(mesh.faces, dtype=np.int64)
    cell = math.sqrt(2.0 * float(mesh.area) / max(target, 1)) / 3.0
    best = mesh
    for _ in range(8):
        if cell <= 0.0:
            break
        keys = np.floor((v - v.min(axis=0)) / cell).astype(np.int64)
        _, inverse, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
        inverse = inverse.reshape(-1)
        merged = np.zeros((len(counts), 3))
        np.add.at(merged, inverse, v)
        merged /= counts[:, None]
        faces = inverse[f]
        keep = (faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2])
        keep &= faces[:, 0] != faces[:, 2]
        faces = faces[keep]
        _, first = np.unique(np.sort(faces, axis=1), axis=0, return_index=True)
        faces = faces[np.sort(first)]
        if len(faces) == 0:
            break
        best = trimesh.Trimesh(merged, faces, process=False)
        best.update_faces(best.nondegenerate_faces())  # slivers flattened by the merge
        best.remove_unreferenced_vertices()
        if len(faces) <= 1.1 * target:
            break
        cell *= 1.3
    return best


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


def triangle_count(links: list[LinkMesh], ghost: bool = False) -> int:
    """Triangles drawn for one copy of the arm (or of its ghost: moving links only)."""
    if ghost:
        return sum(len(p.faces) for link in links if link.moving for p in link.ghost_parts)
    return sum(len(p.faces) for link in links for p in link.parts)
