"""What is drawn over the scene: the legend with its time readout (a head-up display fixed to
the camera), and the label above each arm.

The head-up display (HUD) is a child of meshcat's camera, so it stays put while the view is
orbited or zoomed, and it is part of the scene itself: the exported page and the live viewer
(meshcat's own page, which takes no extra HTML) show the same legend. It sits at the top centre
of the window, so that it does not depend on the window's aspect ratio.

The time readout is animated like the arms: each digit position holds ten glyph planes, and the
animation clip switches their ``visible`` flag (three.js ``BooleanKeyframeTrack``), so the
readout follows the animation clock, its pauses, scrubbing and time scale, with no JavaScript.

Images are drawn with Pillow in the DejaVu fonts shipped with matplotlib.
"""

from __future__ import annotations

import io
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from timescale.show.viz.threejs import ThreeJson

#: meshcat's default camera: vertical field of view [deg]
VFOV_DEG = 75.0
#: the HUD is laid out in pixels of a window this tall, then scales with the window
_DESIGN_HEIGHT_PX = 768.0
#: images are drawn at this many pixels per design pixel (crisp on larger windows)
_SUPERSAMPLE = 2
_HUD_DISTANCE = 1.0  # [m] in front of the camera; drawn on top of everything anyway
_TOP_MARGIN_PX = 26.0  # below meshcat's "Open Controls" bar
_RENDER_ORDER = 1000
_LINEAR = 1006  # three.js LinearFilter (a DataTexture defaults to NearestFilter)


@dataclass(frozen=True)
class Hud:
    """The HUD as two ``set_object`` payloads (camera frame) and the readout's tracks.

    The legend panel is a PNG, which three.js decodes asynchronously: the object only enters
    the scene once the image is decoded. The readout is animated, so it must be in the scene
    when the animation binds its tracks to node names; its glyphs are therefore sent as raw
    RGBA pixels (a ``DataTexture``, built at once) in an object of its own.
    """

    legend: dict[str, Any]  #: the panel (title, entries, hint)
    clock: dict[str, Any]  #: the readout's glyph planes
    tracks: list[dict[str, Any]]  #: ``.visible`` tracks of the glyphs (key times in frames)


_FONT_FILES = {
    "bold": "DejaVuSans-Bold.ttf",
    "regular": "DejaVuSans.ttf",
    "mono": "DejaVuSansMono-Bold.ttf",
}


def _font(kind: str, size_px: float) -> Any:
    """A DejaVu font (``bold``, ``regular`` or ``mono``) of ``size_px`` design pixels."""
    import importlib.util
    from pathlib import Path

    from PIL import ImageFont

    size = int(round(size_px * _SUPERSAMPLE))
    spec = importlib.util.find_spec("matplotlib")  # its fonts, without importing it (slow)
    for folder in (spec.submodule_search_locations or []) if spec else []:
        path = Path(folder) / "mpl-data" / "fonts" / "ttf" / _FONT_FILES[kind]
        if path.is_file():
            return ImageFont.truetype(str(path), size)
    from matplotlib import font_manager

    family, weight = {
        "bold": ("DejaVu Sans", "bold"),
        "regular": ("DejaVu Sans", "normal"),
        "mono": ("DejaVu Sans Mono", "bold"),
    }[kind]
    found = font_manager.findfont(
        font_manager.FontProperties(family=family, weight=weight), fallback_to_default=True
    )
    return ImageFont.truetype(found, size)


def _png(image: Any) -> bytes:
    buf = io.BytesIO()
    image.save(buf, format="PNG", optimize=True)
    return buf.getvalue()


def _pow2(n: float) -> int:
    return 1 << max(0, int(math.ceil(math.log2(max(n, 1.0)))))


def _rgb255(rgb: Any) -> tuple[int, int, int]:
    r, g, b = (int(round(float(np.clip(c, 0, 1)) * 255)) for c in list(rgb)[:3])
    return (r, g, b)


def readout_digits(duration: float) -> int:
    """Integer digits the readout needs for times up to ``duration`` [s] (at least 1)."""
    return max(1, len(str(int(math.floor(max(duration, 0.0) + 0.005)))))


def hud(
    title: str,
    labels: Sequence[str],
    rgbs: Sequence[Any],
    ghost_rgb: Any | None,
    clock: np.ndarray,
    hint: str,
    more: Sequence[tuple[str, Any]] = (),
) -> Hud:
    """The legend panel (title, time readout, one entry per named arm, the ghost, a hint).

    Args:
        title: the first line, before the time readout (the robot's name).
        labels, rgbs: name and RGB colour of each arm (unnamed arms get no entry).
        ghost_rgb: colour of the goal ghost's entry, or None (no ghost).
        clock: the time [s] to show at each animation frame, shape (K,).
        hint: a small line of help under the entries.
        more: further (name, RGB) entries after the ghost's (the waypoints' ghosts, the path).
    """
    from PIL import Image, ImageDraw

    S = _SUPERSAMPLE
    f_title, f_entry, f_hint, f_mono = (
        _font("bold", 15),
        _font("regular", 13),
        _font("regular", 11),
        _font("mono", 15),
    )
    n_int = readout_digits(float(np.max(clock)) if clock.size else 0.0)
    cells = "#" * n_int + ".##"
    readout = "t = " + cells + " s"
    cell_w = f_mono.getlength("0")
    pad, gap, swatch = 10 * S, 6 * S, 11 * S

    # line 1: title · readout (monospace) ; line 2: entries ; line 3: hint
    title_text = f"{title}  ·  " if title else ""
    w_title = f_title.getlength(title_text)
    w_readout = cell_w * len(readout)
    entries = [(name, rgb) for name, rgb in zip(labels, rgbs, strict=True) if name]
    if ghost_rgb is not None:
        entries.append(("goal (ghost)", ghost_rgb))
    entries += list(more)
    w_entries = sum(swatch + gap + f_entry.getlength(n) for n, _ in entries) + 3 * gap * max(
        len(entries) - 1, 0
    )
    w_hint = f_hint.getlength(hint)
    h1, h2, h3 = 22 * S, 20 * S if entries else 0, 16 * S if hint else 0
    width = 2 * pad + max(w_title + w_readout, w_entries, w_hint)
    height = 2 * pad + h1 + h2 + h3
    W, H = _pow2(width), _pow2(height)
    image = Image.new("RGBA", (W, H), (0, 0, 0, 0))
    draw = ImageDraw.Draw(image)
    draw.rounded_rectangle([0, 0, width - 1, height - 1], radius=5 * S, fill=(255, 255, 255, 200))
    ink = (34, 34, 34, 255)
    x1 = (width - (w_title + w_readout)) / 2.0
    y = pad
    draw.text((x1, y + h1 / 2), title_text, font=f_title, fill=ink, anchor="lm")
    x_readout = x1 + w_title
    static = "".join(" " if c == "#" else c for c in readout)
    draw.text((x_readout, y + h1 / 2), static, font=f_mono, fill=ink, anchor="lm")
    y += h1
    if entries:
        x = (width - w_entries) / 2.0
        for name, rgb in entries:
            top = y + (h2 - swatch) / 2
            draw.rectangle([x, top, x + swatch, top + swatch], fill=(*_rgb255(rgb), 255))
            x += swatch + gap
            draw.text((x, y + h2 / 2), name, font=f_entry, fill=ink, anchor="lm")
            x += f_entry.getlength(name) + 3 * gap
        y += h2
    if hint:
        draw.text(
            ((width - w_hint) / 2.0, y + h3 / 2),
            hint,
            font=f_hint,
            fill=(90, 90, 90, 255),
            anchor="lm",
        )

    # glyph atlas: 0-9 in cells of the readout's size
    cell_h = h1
    atlas_w, atlas_h = _pow2(10 * cell_w), _pow2(cell_h)
    atlas = Image.new("RGBA", (atlas_w, atlas_h), (0, 0, 0, 0))
    adraw = ImageDraw.Draw(atlas)
    slot = atlas_w / 10.0
    for g in range(10):
        adraw.text((g * slot + slot / 2, atlas_h / 2), str(g), font=f_mono, fill=ink, anchor="mm")

    # camera-frame geometry: design px -> metres at the HUD distance
    unit = 2.0 * _HUD_DISTANCE * math.tan(math.radians(VFOV_DEG) / 2.0) / _DESIGN_HEIGHT_PX / S
    top_y = _HUD_DISTANCE * math.tan(math.radians(VFOV_DEG) / 2.0) - _TOP_MARGIN_PX * S * unit
    left_x = -width / 2.0 * unit

    def place(x_px: float, y_px: float) -> np.ndarray:
        """Centre of an image pixel position (x right, y down) in the camera frame."""
        T = np.eye(4)
        T[:3, 3] = [left_x + x_px * unit, top_y - y_px * unit, -_HUD_DISTANCE]
        return T

    basic = {"transparent": True, "depthTest": False, "depthWrite": False}
    legend = ThreeJson("timescale-legend")
    panel = legend.node(
        "Mesh",
        "hud_panel",
        place(W / 2.0, H / 2.0),
        geometry=legend.plane(W * unit, H * unit),
        material=legend.material("MeshBasicMaterial", map=legend.png_texture(_png(image)), **basic),
        renderOrder=_RENDER_ORDER,
        frustumCulled=False,
    )

    js = ThreeJson("timescale-clock")
    atlas_image = js.raw_image(np.asarray(atlas, dtype=np.uint8))
    glyph_geometry = js.plane(slot * unit, atlas_h * unit)
    glyph_material = []
    for g in range(10):
        tex = js.texture(
            atlas_image,
            repeat=[1.0 / 10.0, 1.0],
            offset=[g / 10.0, 0.0],
            minFilter=_LINEAR,
            magFilter=_LINEAR,
        )
        glyph_material.append(js.material("MeshBasicMaterial", map=tex, **basic))

    # which glyph each cell shows at each frame (-1: blank, a leading zero)
    hundredths = np.round(np.asarray(clock, dtype=float) * 100.0).astype(np.int64).clip(0)
    digits = []
    for p in range(n_int):
        power = 10 ** (n_int - 1 - p)
        d = (hundredths // 100 // power) % 10
        if p < n_int - 1:
            d = np.where(hundredths // 100 < power, -1, d)
        digits.append(d)
    digits += [(hundredths // 10) % 10, hundredths % 10]
    cell_x = [
        x_readout + (len("t = ") + i + (1 if i >= n_int else 0)) * cell_w + cell_w / 2
        for i in range(n_int + 2)
    ]
    glyphs = []
    tracks = []
    frames = np.arange(len(hundredths), dtype=np.float32)
    for p, (d, cx) in enumerate(zip(digits, cell_x, strict=True)):
        for g in range(10):
            on = d == g
            name = f"hud_digit{p}_{g}"
            glyphs.append(
                js.node(
                    "Mesh",
                    name,
                    place(cx, pad + h1 / 2),
                    geometry=glyph_geometry,
                    material=glyph_material[g],
                    renderOrder=_RENDER_ORDER + 1,
                    frustumCulled=False,
                    visible=bool(on[0]) if on.size else g == 0,
                )
            )
            if on.size:
                change = np.flatnonzero(np.diff(on.astype(np.int8))) + 1
                keys = np.unique(np.r_[0, change, len(on) - 1])
                # a glyph switches half a frame early: the readout shows the nearest frame's
                # time, which the arms (interpolated between frames) are closest to
                times = np.maximum(frames[keys] - 0.5, 0.0)
                times[-1] = frames[-1]  # the clip's end, as the arms' tracks
                tracks.append(
                    {
                        "name": f"{name}.visible",
                        "type": "bool",
                        "times": [float(x) for x in times],
                        "values": [bool(on[k]) for k in keys],
                    }
                )
    return Hud(
        legend.payload(legend.node("Group", "timescale_legend", children=[panel])),
        js.payload(js.node("Group", "timescale_clock", children=glyphs)),
        tracks,
    )


def label_png(text: str, rgb: Any) -> bytes:
    """A transparent 512x128 PNG of ``text`` in bold, centred, in colour ``rgb``."""
    from PIL import Image, ImageDraw

    # 300/len points at 128 dpi, between 10 and 30 points: long names get a smaller font
    points = max(10.0, min(30.0, 300.0 / max(len(text), 1)))
    font = _font("bold", points * 128.0 / 72.0 / _SUPERSAMPLE)
    image = Image.new("RGBA", (512, 128), (0, 0, 0, 0))
    ImageDraw.Draw(image).text((256, 64), text, font=font, fill=(*_rgb255(rgb), 255), anchor="mm")
    return _png(image)


__all__ = ["VFOV_DEG", "Hud", "hud", "label_png", "readout_digits"]
