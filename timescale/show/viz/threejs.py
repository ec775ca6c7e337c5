"""A three.js JSON scene (the ``set_object`` payload of meshcat), built with shared geometry.

Meshcat 0.3.2 hands the object of a ``set_object`` command to three.js's ``ObjectLoader``
(r129): one JSON holds ``geometries``, ``materials``, ``textures`` and ``images`` lists and an
``object`` tree whose nodes name their geometry and material by uuid. Several nodes may name
the same geometry, which three.js then parses once and uploads to the GPU once. This is how
the arms side by side and their goal ghosts share one copy of each link's triangles.

Triangle meshes are sent compactly: positions as normalized int16 on a per-part grid (the
node's matrix maps the grid back to metres; 1/65534 of the part's size is below 10 µm for a
0.6 m link), normals as normalized int8, indices as uint16 when a part has fewer than 65 536
vertices: 12 bytes a vertex instead of 24.
Arrays travel as msgpack typed-array extensions, which meshcat's viewer decodes to typed arrays.
"""

from __future__ import annotations

import base64
import itertools
from typing import Any

import numpy as np

#: three.js constants (r129)
DOUBLE_SIDE = 2
FRONT_SIDE = 0
#: msgpack extension codes of meshcat's viewer (msgpack-lite) for typed arrays
_EXT = {
    np.dtype(np.int8): ("Int8Array", 0x11),
    np.dtype(np.uint8): ("Uint8Array", 0x12),
    np.dtype(np.int16): ("Int16Array", 0x13),
    np.dtype(np.uint16): ("Uint16Array", 0x14),
    np.dtype(np.int32): ("Int32Array", 0x15),
    np.dtype(np.uint32): ("Uint32Array", 0x16),
    np.dtype(np.float32): ("Float32Array", 0x17),
}


def typed_array(values: np.ndarray) -> Any:
    """A numpy array as a msgpack extension meshcat's viewer decodes to a JS typed array."""
    import umsgpack

    arr = np.ascontiguousarray(values)
    if arr.dtype == np.float64:
        arr = arr.astype(np.float32)
    _, code = _EXT[arr.dtype]
    return umsgpack.Ext(code, arr.reshape(-1).tobytes())


def attribute(values: np.ndarray, item_size: int, normalized: bool = False) -> dict[str, Any]:
    """A BufferGeometry attribute: ``values`` shape (k, item_size) (or (k,) for an index)."""
    arr = np.ascontiguousarray(values)
    if arr.dtype == np.float64:
        arr = arr.astype(np.float32)
    return {
        "itemSize": int(item_size),
        "type": _EXT[arr.dtype][0],
        "array": typed_array(arr),
        "normalized": bool(normalized),
    }


def column_major(T: np.ndarray) -> list[float]:
    """A 4x4 transform as the 16 column-major numbers three.js reads."""
    return [float(x) for x in np.asarray(T, dtype=float).reshape(4, 4).T.reshape(-1)]


def hex_colour(rgb: Any) -> int:
    """RGB floats in [0, 1] as 0xRRGGBB."""
    r, g, b = (int(round(float(np.clip(c, 0.0, 1.0)) * 255)) for c in list(rgb)[:3])
    return (r << 16) + (g << 8) + b


class ThreeJson:
    """Collects geometries, materials, textures and images for one ``set_object`` payload."""

    def __init__(self, prefix: str) -> None:
        self.prefix = prefix
        self._count = itertools.count()
        self.geometries: list[dict[str, Any]] = []
        self.materials: list[dict[str, Any]] = []
        self.textures: list[dict[str, Any]] = []
        self.images: list[dict[str, Any]] = []
        self._material_keys: dict[Any, str] = {}

    def uuid(self, kind: str) -> str:
        """A uuid unique in the page and the same from run to run (reproducible pages)."""
        return f"{self.prefix}-{kind}-{next(self._count)}"

    # -- geometries
    def mesh(
        self, vertices: np.ndarray, faces: np.ndarray, normals: np.ndarray | None
    ) -> tuple[str, np.ndarray]:
        """Add a quantized triangle mesh; returns its uuid and the 4x4 matrix that maps the
        normalized int16 grid back to the vertices' frame (to put on the mesh node).

        Positions and normals are sent with four components (the fourth is 0): headless
        Chromium's software WebGL converts three-component 8- and 16-bit vertex formats on
        every draw, which made a playing page about 4 times slower to render than with
        float32; four-component ones it reads as they are.
        """
        v = np.asarray(vertices, dtype=float)
        lo, hi = v.min(axis=0), v.max(axis=0)
        centre = (lo + hi) / 2.0
        half = float(np.max(hi - lo)) / 2.0 or 1e-6
        grid = np.zeros((len(v), 4), dtype=np.int16)
        grid[:, :3] = np.round((v - centre) / half * 32767.0).clip(-32767, 32767)
        attrs = {"position": attribute(grid, 4, normalized=True)}
        if normals is not None:
            n = np.asarray(normals, dtype=float)
            n = n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
            n8 = np.zeros((len(n), 4), dtype=np.int8)
            n8[:, :3] = np.round(n * 127.0)
            attrs["normal"] = attribute(n8, 4, normalized=True)
        index_type = np.uint16 if len(v) <= 65535 else np.uint32
        index = attribute(np.asarray(faces).reshape(-1).astype(index_type), 1)
        uid = self.uuid("geometry")
        self.geometries.append(
            {"uuid": uid, "type": "BufferGeometry", "data": {"attributes": attrs, "index": index}}
        )
        M = np.diag([half, half, half, 1.0])
        M[:3, 3] = centre
        return uid, M

    def lines(self, points: np.ndarray, colours: np.ndarray | None = None) -> str:
        """Add line segments: ``points`` shape (2m, 3) [m], pairs; ``colours`` (2m, 3) or None."""
        attrs = {"position": attribute(np.asarray(points, dtype=np.float32), 3)}
        if colours is not None:
            attrs["color"] = attribute(np.asarray(colours, dtype=np.float32), 3)
        uid = self.uuid("geometry")
        self.geometries.append(
            {"uuid": uid, "type": "BufferGeometry", "data": {"attributes": attrs}}
        )
        return uid

    def polyline(self, points: np.ndarray, dashed: bool = False) -> str:
        """Add a line through ``points`` (shape (m, 3) [m], in order) for a ``Line`` node;
        ``dashed``: with the ``lineDistance`` attribute (the length along the line [m]) that
        a ``LineDashedMaterial`` reads (three.js computes it only when asked in JavaScript)."""
        pts = np.asarray(points, dtype=np.float32)
        attrs = {"position": attribute(pts, 3)}
        if dashed:
            along = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))]
            attrs["lineDistance"] = attribute(along.astype(np.float32), 1)
        uid = self.uuid("geometry")
        self.geometries.append(
            {"uuid": uid, "type": "BufferGeometry", "data": {"attributes": attrs}}
        )
        return uid

    def plane(self, width: float, height: float) -> str:
        """A width x height [m] rectangle in the local x-y plane, facing +z."""
        uid = self.uuid("geometry")
        self.geometries.append(
            {
                "uuid": uid,
                "type": "PlaneGeometry",
                "width": float(width),
                "height": float(height),
                "widthSegments": 1,
                "heightSegments": 1,
            }
        )
        return uid

    def cylinder(self, radius: float, height: float, segments: int = 64) -> str:
        """A cylinder along the local y axis (three.js's convention)."""
        uid = self.uuid("geometry")
        self.geometries.append(
            {
                "uuid": uid,
                "type": "CylinderGeometry",
                "radiusTop": float(radius),
                "radiusBottom": float(radius),
                "height": float(height),
                "radialSegments": int(segments),
                "heightSegments": 1,
                "openEnded": False,
            }
        )
        return uid

    # -- materials and textures
    def material(self, kind: str, **props: Any) -> str:
        """A material (``MeshPhongMaterial``, ``MeshBasicMaterial``, ``LineBasicMaterial``...);
        the same kind and properties give the same uuid."""
        key = (kind, tuple(sorted((k, repr(v)) for k, v in props.items())))
        if key in self._material_keys:
            return self._material_keys[key]
        uid = self.uuid("material")
        self.materials.append({"uuid": uid, "type": kind, **props})
        self._material_keys[key] = uid
        return uid

    def phong(self, rgba: Any, side: int = DOUBLE_SIDE, **extra: Any) -> str:
        """A lit material of colour ``rgba`` (translucent when its alpha is below 1)."""
        alpha = float(rgba[3]) if len(rgba) > 3 else 1.0
        return self.material(
            "MeshPhongMaterial",
            color=hex_colour(rgba),
            opacity=alpha,
            transparent=alpha < 1.0,
            side=side,
            **extra,
        )

    def png_texture(self, png: bytes, **props: Any) -> str:
        """A texture of a PNG image (clamped at its edges)."""
        image = self.uuid("image")
        self.images.append(
            {"uuid": image, "url": "data:image/png;base64," + base64.b64encode(png).decode("ascii")}
        )
        return self.texture(image, **props)

    def raw_image(self, rgba: np.ndarray) -> str:
        """An image of raw pixels, shape (h, w, 4) uint8, top row first. three.js builds a
        ``DataTexture`` of it at once (a PNG is decoded asynchronously, so the object holding
        it joins the scene later)."""
        h, w = rgba.shape[:2]
        image = self.uuid("image")
        flipped = np.ascontiguousarray(rgba[::-1])  # a DataTexture's first row is at v = 0
        self.images.append(
            {
                "uuid": image,
                "url": {
                    "data": typed_array(flipped),
                    "type": "Uint8Array",
                    "width": w,
                    "height": h,
                },
            }
        )
        return image

    def texture(self, image: str, **props: Any) -> str:
        uid = self.uuid("texture")
        self.textures.append(
            {"uuid": uid, "image": image, "wrap": [1001, 1001], "repeat": [1, 1], **props}
        )
        return uid

    # -- the payload
    def payload(self, root: dict[str, Any]) -> dict[str, Any]:
        """The ``object`` of a ``set_object`` command with ``root`` as its object tree."""
        out: dict[str, Any] = {
            "metadata": {"version": 4.5, "type": "Object", "generator": "timescale"},
            "geometries": self.geometries,
            "materials": self.materials,
            "object": root,
        }
        if self.textures:
            out["textures"] = self.textures
        if self.images:
            out["images"] = self.images
        return out

    def node(
        self,
        kind: str,
        name: str,
        matrix: np.ndarray | None = None,
        *,
        geometry: str | None = None,
        material: str | None = None,
        children: list[dict[str, Any]] | None = None,
        **extra: Any,
    ) -> dict[str, Any]:
        """An object of the tree (``Group``, ``Mesh``, ``LineSegments``)."""
        out: dict[str, Any] = {
            "uuid": self.uuid("object"),
            "type": kind,
            "name": name,
            "matrix": column_major(np.eye(4) if matrix is None else matrix),
        }
        if geometry is not None:
            out["geometry"] = geometry
        if material is not None:
            out["material"] = material
        if children:
            out["children"] = children
        out.update(extra)
        return out
