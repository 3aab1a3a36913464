"""What a video draws on top of the MuJoCo scene: colours that mean something, and pure drawing functions.

Four surfaces, each suited to what it carries:

- the **floor layer** (``Layer``): shapes given in world coordinates on the floor, projected through the
  frame's camera (``Camera``) and drawn in screen space; ``covmj.render.frames`` puts them in only where the
  floor shows (the bare floor of the empty scene, found once from its depth buffer, where the frame still
  has the empty scene's colour), so they show in every camera and hide behind the bodies. Everything that
  lies on the floor goes there: Voronoi cells and centroids, swept and planned paths, trails, collision
  rings. Hundreds of scene geoms would cost more than the frame itself on a software OpenGL (each geom is a
  draw call of 20-250 us with llvmpipe), and a floor texture re-uploaded every frame costs about 10 ms.
- the **overhead layer**: velocity arrows at the height of the bodies' tops, projected through the same
  camera and drawn over the frame (they are above the bodies they belong to; a MuJoCo arrow geom costs
  about 0.3 ms on llvmpipe, one drawn here a few microseconds).
- the **scene**: the charging strip as a thin floor mesh (``covmj.render.frames``) and the collision
  markers (``add_marker``), geoms added after ``mjv_updateScene``.
- the **frame** (``draw_caption``): text drawn into the rendered RGB image from Pillow's font, glyph by
  glyph (MuJoCo's own overlay text has one fixed font and no colour swatches).

Colours follow the paper's figures where it gives them (Fig. 3-5): blue preferred and red ORCA velocities,
grey Voronoi cells, a blue charging strip, red recharging robots, blue humans and obstacles, the sweeping
pairs red/blue, violet/yellow, orange/green.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Iterable, Sequence

import mujoco
import numpy as np
from PIL import Image, ImageDraw, ImageFont

RGB = tuple[int, int, int]

OVERLAYS: tuple[str, ...] = ("cells", "velocities", "trails", "states", "collisions", "caption")

CELL_EDGE: RGB = (64, 74, 92)
CENTROID: RGB = (25, 25, 25)
CHARGING_STRIP: RGB = (178, 206, 242)
V_PREF: RGB = (30, 80, 235)
V_SAFE: RGB = (220, 25, 25)

# What an agent is doing (a behaviour's state label) -> colour; labels not listed take the team's colour.
STATE_COLOURS: dict[str, RGB] = {
    "away": (215, 35, 35),  # recharging robots on their way (paper Fig. 3b-c: red)
    "charging": (245, 180, 0),
    "crossing": (95, 95, 100),  # the paper's grey Pioneers
    "waiting": (170, 170, 175),
    "arrived": (40, 40, 45),
    "obstacle": (45, 95, 200),  # the paper's blue dynamic obstacles (Fig. 5)
    "parked": (45, 95, 200),
    "done": (150, 150, 150),
}
# Sweeping pairs (paper Fig. 4 right): the first member spirals, the second goes back and forth.
SPIRAL_COLOURS: tuple[RGB, ...] = ((215, 40, 40), (140, 60, 190), (245, 130, 20))
BACK_AND_FORTH_COLOURS: tuple[RGB, ...] = ((40, 90, 220), (225, 200, 20), (40, 160, 60))
# Team colours by the agents' category, in team order within a category.
TEAM_COLOURS: dict[str, tuple[RGB, ...]] = {
    "robot": ((45, 160, 75), (30, 150, 160), (150, 100, 50), (120, 120, 40)),
    "human": ((70, 120, 210), (110, 90, 200)),
    "obstacle": ((45, 95, 200), (90, 60, 160)),
}
COLLISION_COLOURS: dict[str, RGB] = {
    "robot-robot": (230, 20, 20),
    "robot-human": (220, 0, 200),
    "robot-obstacle": (255, 120, 0),
    "human-human": (130, 50, 220),
    "human-obstacle": (150, 90, 30),
    "obstacle-obstacle": (90, 90, 90),
    "agent-wall": (10, 10, 10),
}


def parse_overlays(text: str | Iterable[str] | None) -> frozenset[str]:
    """Return the set of overlays named by ``--overlays``: ``"all"`` (or None), ``"none"`` or a comma list.

    Raises:
        ValueError: naming ``overlays`` and the known names, for an unknown name.
    """
    if text is None:
        return frozenset(OVERLAYS)
    names = [n.strip() for n in (text.split(",") if isinstance(text, str) else text)]
    names = [n for n in names if n]
    if names in (["all"], []):
        return frozenset(OVERLAYS)
    if names == ["none"]:
        return frozenset()
    unknown = [n for n in names if n not in OVERLAYS]
    if unknown:
        raise ValueError(f"overlays: unknown {', '.join(map(repr, unknown))}; expected 'all', 'none' or a comma "
                         f"list of {', '.join(OVERLAYS)}")
    return frozenset(names)


def mix(colour: RGB, other: RGB, w: float) -> RGB:
    """``colour`` moved a fraction ``w`` toward ``other``."""
    return tuple(int(round(a + (b - a) * w)) for a, b in zip(colour, other))  # type: ignore[return-value]


def rgba(colour: RGB, alpha: float = 1.0) -> np.ndarray:
    """An 8-bit colour as MuJoCo's float32 rgba."""
    return np.array([*(c / 255.0 for c in colour), alpha], dtype=np.float32)


# ------------------------------------------------------------------------------------------ floor layer
class Camera:
    """A fixed MuJoCo camera as a pinhole: world points to pixel coordinates of a ``width`` x ``height`` frame.

    MuJoCo's fixed cameras look along their local -z with +y up and ``fovy`` the vertical field of view.
    """

    def __init__(self, pos: np.ndarray, xmat: np.ndarray, fovy: float, width: int, height: int) -> None:
        self.pos = np.asarray(pos, dtype=float).copy()
        self.rot = np.asarray(xmat, dtype=float).reshape(3, 3).copy()  # columns: camera axes in the world
        self.width, self.height = int(width), int(height)
        self.focal = (height / 2) / math.tan(math.radians(fovy) / 2)  # px

    def project(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pixel coordinates (k, 2) (x right, y down; pixel centres at +0.5) and depths (k,) (m) of points.

        ``points`` are (k, 2) on the floor (z = 0) or (k, 3).
        """
        p = np.asarray(points, dtype=float)
        p = p.reshape(-1, p.shape[-1] if p.ndim else 2)
        # Camera-frame coordinates, element by element (the same bits whichever points share the call).
        r = self.rot
        dx, dy = p[:, 0] - self.pos[0], p[:, 1] - self.pos[1]
        dz = p[:, 2] - self.pos[2] if p.shape[1] == 3 else np.full(len(p), -self.pos[2])
        cx = dx * r[0, 0] + dy * r[1, 0] + dz * r[2, 0]
        cy = dx * r[0, 1] + dy * r[1, 1] + dz * r[2, 1]
        depth = -(dx * r[0, 2] + dy * r[1, 2] + dz * r[2, 2])
        safe = np.where(depth > 1e-6, depth, np.nan)
        px = np.empty((len(p), 2))
        px[:, 0] = self.width / 2 + self.focal * cx / safe
        px[:, 1] = self.height / 2 - self.focal * cy / safe
        return px, depth


Box = tuple[int, int, int, int]  # x0, y0, x1, y1 pixels (PIL's bounding box)


def union(a: Box | None, b: Box | None) -> Box | None:
    """The bounding box of two boxes (either may be None)."""
    if a is None or b is None:
        return a if b is None else b
    return (min(a[0], b[0]), min(a[1], b[1]), max(a[2], b[2]), max(a[3], b[3]))


class Layer:
    """Shapes on the floor, drawn in screen space: RGBA images the renderer blends in where the floor shows.

    ``lasting`` keeps what stays (charging strip, swept paths; whoever draws there calls ``touch`` with the
    box the drawing functions return); ``image`` holds this frame's shapes (``begin`` clears it).
    Widths are in pixels unless the function says metres.
    """

    def __init__(self, camera: Camera) -> None:
        self.camera = camera
        size = (camera.width, camera.height)
        self.lasting = Image.new("RGBA", size, (0, 0, 0, 0))
        self.lasting_draw = ImageDraw.Draw(self.lasting)
        # This frame's shapes as one byte per pixel, an index into the layer's own palette (0: nothing):
        # a quarter of the bytes to read back per frame than RGBA.
        self.image = Image.new("L", size, 0)
        self.draw = ImageDraw.Draw(self.image)
        self.draw.covmj_ink = self.ink  # type: ignore[attr-defined]
        self._inks: dict[tuple[RGB, int], int] = {}
        self._rgb = np.zeros((256, 3), dtype=np.uint8)
        self._alpha = np.zeros(256, dtype=np.uint8)
        self._drawn: Box | None = None
        self._frame_box: Box | None = None
        self._dirty: Box | None = None

    def begin(self) -> None:
        """Start a frame: clear what the last one drew."""
        if self._drawn is not None:
            self.image.paste(0, self._drawn)

    def add(self, box: Box | None) -> None:
        """Note that this frame drew within ``box`` (what the drawing functions return)."""
        self._frame_box = union(self._frame_box, box)

    def box(self) -> Box | None:
        """The bounding box of this frame's shapes, clipped to the frame (None: nothing)."""
        box, self._frame_box = self._frame_box, None
        if box is not None:
            w, h = self.image.size
            box = (max(box[0], 0), max(box[1], 0), min(box[2], w), min(box[3], h))
            box = box if box[0] < box[2] and box[1] < box[3] else None
        self._drawn = box
        return box

    def touch(self, box: Box | None) -> None:
        """Note that ``lasting`` changed within ``box``."""
        self._dirty = union(self._dirty, box)

    def take_changes(self) -> Box | None:
        """Where ``lasting`` changed since the last call."""
        box, self._dirty = self._dirty, None
        if box is None:
            return None
        w, h = self.lasting.size
        box = (max(box[0], 0), max(box[1], 0), min(box[2], w), min(box[3], h))
        return box if box[0] < box[2] and box[1] < box[3] else None

    def pixels(self, points: np.ndarray) -> list[list[tuple[float, float]]]:
        """Runs of pixel coordinates of ``points`` (PIL's convention: integers are pixel centres), split at
        points behind the camera."""
        px, depth = self.camera.project(points)
        px = px - 0.5
        front = depth > 1e-3
        if front.all():  # the usual case: nothing behind the camera
            return [list(map(tuple, px.tolist()))]
        runs, run = [], []
        for (x, y), ok in zip(px.tolist(), front.tolist()):
            if ok:
                run.append((x, y))
            elif run:
                runs.append(run)
                run = []
        if run:
            runs.append(run)
        return runs

    def metres(self, point: np.ndarray, metres: float) -> float:
        """How many pixels ``metres`` spans at ``point``."""
        _, depth = self.camera.project(np.asarray(point, dtype=float)[None])
        return metres * self.camera.focal / max(float(depth[0]), 1e-6)

    def ink(self, colour: RGB, alpha: int) -> int:
        """The palette index of ``colour`` at opacity ``alpha`` (0-255), added on first use."""
        key = (tuple(colour), int(alpha))
        if key not in self._inks:
            if len(self._inks) >= 255:
                raise ValueError("overlays: more than 255 colours in one layer")
            k = len(self._inks) + 1
            self._inks[key] = k
            self._rgb[k], self._alpha[k] = key[0], key[1]
        return self._inks[key]

    def drawn(self, box: Box) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """This frame's drawn pixels within ``box``: their indices in the frame's pixels flattened (row-major),
        colours (k, 3), opacities (k,)."""
        x0, y0, x1, y1 = box
        index = pixels_of(self.image.crop(box))
        k = flat_nonzero(index)
        ink = index[k]
        rows, cols = np.divmod(k, x1 - x0)
        return (rows + y0) * self.camera.width + (cols + x0), self._rgb[ink], self._alpha[ink]

    def lasting_array(self, box: Box) -> np.ndarray:
        """The lasting shapes within ``box`` as an (h, w, 4) uint8 RGBA array."""
        return np.asarray(self.lasting.crop(box))


def pixels_of(image: Image.Image) -> np.ndarray:
    """A one-byte-per-pixel image's pixels, row-major and read-only: (w * h,) uint8.

    ``np.frombuffer(image.tobytes())`` takes a third to a tenth of the time of ``np.asarray(image)``.
    """
    return np.frombuffer(image.tobytes(), dtype=np.uint8)


def flat_nonzero(a: np.ndarray) -> np.ndarray:
    """``np.flatnonzero`` of a C-contiguous uint8 array, fast where few bytes are set (lines on a layer):
    eight bytes are tested at a time, and only the words with a set byte are looked into."""
    flat = a.reshape(-1)
    m = len(flat) // 8 * 8
    words = np.flatnonzero(flat[:m].view(np.uint64))
    k = (words[:, None] * 8 + np.arange(8)).reshape(-1)
    k = k[flat[k] != 0]
    return np.concatenate([k, np.flatnonzero(flat[m:]) + m]) if m < len(flat) else k


def _extent(runs: list[list[tuple[float, float]]], width: float) -> Box | None:
    pts = [p for run in runs for p in run]
    if not pts:
        return None
    xy = np.asarray(pts)
    m = width / 2 + 2
    lo, hi = np.floor(xy.min(axis=0) - m), np.ceil(xy.max(axis=0) + m)
    return (int(lo[0]), int(lo[1]), int(hi[0]) + 1, int(hi[1]) + 1)


def _fill(draw: ImageDraw.ImageDraw, colour: RGB, alpha: int) -> int | tuple[int, int, int, int]:
    """What ``draw`` paints ``colour`` at ``alpha`` with: a palette index on a frame layer, else RGBA."""
    ink = getattr(draw, "covmj_ink", None)
    return ink(colour, alpha) if ink is not None else (*colour, alpha)


def polyline(draw: ImageDraw.ImageDraw, layer: Layer, points: np.ndarray, colour: RGB, width: float,
             closed: bool = False, alpha: int = 255) -> Box | None:
    """A polyline through ``points`` (k, 2 or 3) (m), ``width`` px wide, with round joints; returns its box."""
    pts = np.asarray(points, dtype=float)
    if closed and len(pts) > 2:
        pts = np.vstack([pts, pts[:1]])
    runs = layer.pixels(pts)
    for run in runs:
        if len(run) >= 2:
            draw.line(_line_coords(np.asarray(run), width), fill=_fill(draw, colour, alpha),
                      width=max(1, int(round(width))), joint="curve")
    return _extent(runs, width)


def _box(lo: np.ndarray, hi: np.ndarray, margin: np.ndarray | float) -> Box | None:
    """The union of the boxes [lo - margin, hi + margin] (k, 2) as ``_extent`` makes them (None: k = 0)."""
    if not len(lo):
        return None
    a = np.floor(lo - np.reshape(margin, (-1, 1))).min(axis=0)
    b = np.ceil(hi + np.reshape(margin, (-1, 1))).max(axis=0)
    return (int(a[0]), int(a[1]), int(b[0]) + 1, int(b[1]) + 1)


def polylines(draw: ImageDraw.ImageDraw, layer: Layer, lines: Sequence[np.ndarray], colours: Sequence[RGB],
              width: float, alpha: int = 255) -> Box | None:
    """``polyline`` for each of ``lines`` in its colour, with one projection for all their points; returns
    the union of their boxes.

    Per frame there are as many lines as agents (trails) and cells: one projection instead of one per line
    saves most of their cost.
    """
    pts = [np.asarray(q, dtype=float) for q in lines]
    if not pts:
        return None
    px, depth = layer.camera.project(np.concatenate(pts))
    if not np.all(depth > 1e-3):  # some point behind the camera: split the lines there, one by one
        box = None
        for q, colour in zip(pts, colours):
            box = union(box, polyline(draw, layer, q, colour, width, alpha=alpha))
        return box
    px -= 0.5
    xy = _line_coords(px, width)
    w = max(1, int(round(width)))
    k = 0
    for q, colour in zip(pts, colours):
        n = len(q)
        if n >= 2:
            draw.line(xy[k:k + n], fill=_fill(draw, colour, alpha), width=w, joint="curve")
        k += n
    return _box(px.min(axis=0)[None], px.max(axis=0)[None], width / 2 + 2)


def _line_coords(px: np.ndarray, width: float) -> np.ndarray | list[tuple[float, float]]:
    """Pixel coordinates (k, 2) as ``ImageDraw.line`` takes them, cheaply where that gives the same pixels.

    Pillow draws lines up to 4 px wide between the coordinates truncated to integers, with no joints, and
    reads a buffer as float32 pairs: truncated first, the coordinates are exact in float32, and handing
    them over costs no Python float per point (a list of tuples of a trail costs more than drawing it).
    Wider lines get round joints computed in Python from the list.
    """
    if max(1, int(round(width))) <= 4:
        return np.ascontiguousarray(np.trunc(px), dtype=np.float32)
    return list(map(tuple, px.tolist()))


def band(draw: ImageDraw.ImageDraw, layer: Layer, points: np.ndarray, colour: RGB, width_m: float,
         alpha: int = 255) -> Box | None:
    """A polyline ``width_m`` metres wide (as seen at its first point), e.g. the footprint a robot swept."""
    pts = np.asarray(points, dtype=float)
    if not len(pts):
        return None
    return polyline(draw, layer, pts, colour, layer.metres(pts[0], width_m), alpha=alpha)


def polygon(draw: ImageDraw.ImageDraw, layer: Layer, vertices: np.ndarray, colour: RGB,
            alpha: int = 255) -> Box | None:
    """A filled polygon on the floor; returns its box."""
    runs = layer.pixels(vertices)
    for run in runs:
        if len(run) >= 3:
            draw.polygon(run, fill=_fill(draw, colour, alpha))
    return _extent(runs, 0.0)


def ring(draw: ImageDraw.ImageDraw, layer: Layer, centre: np.ndarray, radius_m: float, colour: RGB,
         width: float, fill: bool = False) -> Box | None:
    """A circle of ``radius_m`` metres about ``centre`` on the floor (an ellipse in perspective), outlined."""
    a = np.linspace(0.0, 2 * np.pi, 33)
    c = np.asarray(centre, dtype=float)
    pts = np.column_stack([c[0] + radius_m * np.cos(a), c[1] + radius_m * np.sin(a)])
    return polygon(draw, layer, pts, colour) if fill else polyline(draw, layer, pts, colour, width)


def crosses(draw: ImageDraw.ImageDraw, layer: Layer, centres: np.ndarray, size: float, colour: RGB,
            width: float) -> Box | None:
    """An ``x`` of half-size ``size`` px on the floor at each of ``centres`` (k, 2) (the centroid marks)."""
    if len(centres) == 0:
        return None
    w = max(1, int(round(width)))
    runs = layer.pixels(np.asarray(centres, dtype=float))
    for x, y in (p for run in runs for p in run):
        draw.line([(x - size, y - size), (x + size, y + size)], fill=_fill(draw, colour, 255), width=w)
        draw.line([(x - size, y + size), (x + size, y - size)], fill=_fill(draw, colour, 255), width=w)
    return _extent(runs, 2 * size + width)


def arrows(draw: ImageDraw.ImageDraw, layer: Layer, starts: np.ndarray, ends: np.ndarray, colours: Sequence[RGB],
           widths: np.ndarray) -> Box | None:
    """An arrow from each of ``starts`` (k, 3) to ``ends`` (k, 3) (m) seen through the layer's camera, in its
    colour and ``widths`` px thick, drawn in order (none where shorter than a pixel or behind the camera),
    with the geometry of all of them computed at once; returns the union of their boxes."""
    k = len(starts)
    if k == 0:
        return None
    px, depth = layer.camera.project(np.concatenate([starts, ends]))
    px -= 0.5
    p0, p1 = px[:k], px[k:]
    d = p1 - p0
    length = np.hypot(d[:, 0], d[:, 1])
    ok = (depth[:k] > 1e-3) & (depth[k:] > 1e-3) & ~(length < 1.0)
    if not ok.any():
        return None
    p0, p1, d, length = p0[ok], p1[ok], d[ok], length[ok, None]
    width = np.asarray(widths, dtype=float)[ok]
    u, n = d / length, np.column_stack([-d[:, 1], d[:, 0]]) / length
    head = np.minimum(length[:, 0] * 0.45, 3.0 * width + 3.0)
    base = p1 - u * head[:, None]
    wing = n * (1.2 * width + 2.0)[:, None]
    left, right = base + wing, base - wing
    colours = [c for c, keep in zip(colours, ok.tolist()) if keep]
    for c, w, a, b, tip, l, r in zip(colours, width.tolist(), p0.tolist(), base.tolist(), p1.tolist(), left.tolist(),
                                     right.tolist()):
        ink = _fill(draw, c, 255)
        draw.line([tuple(a), tuple(b)], fill=ink, width=max(1, int(round(w))))
        draw.polygon([tuple(tip), tuple(l), tuple(r)], fill=ink)
    corners = np.stack([p0, p1, left, right])
    return _box(corners.min(axis=0), corners.max(axis=0), width / 2 + 2)


def mix_pixels(under: np.ndarray, colour: np.ndarray, alpha: np.ndarray) -> np.ndarray:
    """``colour`` (k, 3) over ``under`` (k, 3) with opacity ``alpha`` (k,) 0-255, as uint8 (k, 3)."""
    a = alpha.astype(np.uint16)[:, None]
    a += a >> 7  # 0..255 -> 0..256, so that ">> 8" below divides exactly at both ends
    return ((under.astype(np.uint16) * (256 - a) + colour.astype(np.uint16) * a) >> 8).astype(np.uint8)


def paint(pixels: np.ndarray, k: np.ndarray, colour: np.ndarray, alpha: np.ndarray | None = None) -> None:
    """Set the pixels ``k`` of ``pixels`` ((n, 3) uint8, C-contiguous) to ``colour`` (k, 3), or with ``alpha``
    blend it over them (``mix_pixels``), in place.

    Indexing (n, 3) rows with ``take`` and writing them as 3-byte items with ``put`` takes a fifth of the
    time of ``pixels[k]`` both ways.
    """
    if alpha is not None:
        colour = mix_pixels(pixels.take(k, axis=0), colour, alpha)
    pixels.view("V3").reshape(-1).put(k, np.ascontiguousarray(colour, dtype=np.uint8).view("V3").reshape(-1))


def blend(frame: np.ndarray, layer: np.ndarray) -> None:
    """Blend an RGBA ``layer`` into ``frame`` (same height and width) in place, touching only drawn pixels."""
    rows, cols = np.nonzero(layer[..., 3])
    if len(rows):
        frame[rows, cols] = mix_pixels(frame[rows, cols], layer[rows, cols, :3], layer[rows, cols, 3])


# ------------------------------------------------------------------------------------------ scene geoms
_EYE = np.eye(3).ravel()


def _next_geom(scene: mujoco.MjvScene) -> mujoco.MjvGeom | None:
    if scene.ngeom >= scene.maxgeom:
        return None  # a full scene drops the overlay rather than fail the video
    geom = scene.geoms[scene.ngeom]
    scene.ngeom += 1
    return geom


def add_marker(scene: mujoco.MjvScene, pos: np.ndarray, radius: float, colour: RGB, alpha: float = 0.85) -> None:
    """A sphere of ``radius`` m at ``pos`` (the collision marker)."""
    geom = _next_geom(scene)
    if geom is None:
        return
    mujoco.mjv_initGeom(geom, mujoco.mjtGeom.mjGEOM_SPHERE, np.full(3, radius), np.asarray(pos, dtype=float),
                        _EYE, rgba(colour, alpha))
    geom.emission = 0.5


# ------------------------------------------------------------------------------------------ caption
_FONTS: dict[int, ImageFont.FreeTypeFont | ImageFont.ImageFont] = {}


def font(size: int) -> ImageFont.FreeTypeFont | ImageFont.ImageFont:
    """Pillow's bundled font at ``size`` px (cached)."""
    if size not in _FONTS:
        _FONTS[size] = ImageFont.load_default(size=size)
    return _FONTS[size]


def _darken(strip: np.ndarray) -> np.ndarray:
    """A darkened copy of a strip of the frame (still see-through) to write on."""
    out = strip.astype(np.uint16)
    out *= 2
    out //= 7  # in place: a third of the time of the same arithmetic making new arrays
    return out.astype(np.uint8)


_LEGENDS: dict[tuple, np.ndarray] = {}
_LEGEND_PIXELS: dict[tuple, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}


def _legend_pixels(legend: tuple[tuple[str, RGB], ...], width: int, size: int, pad: int) -> tuple[np.ndarray, ...]:
    """The legend sprite's drawn pixels: flat indices into its strip, colours (k, 3), opacities (k,); cached."""
    key = (legend, width, size, pad)
    if key not in _LEGEND_PIXELS:
        sprite = _legend_sprite(legend, width, size, pad)
        k = np.flatnonzero(sprite[..., 3])
        flat = sprite.reshape(-1, 4)
        _LEGEND_PIXELS[key] = (k, flat[k, :3].copy(), flat[k, 3].copy())
    return _LEGEND_PIXELS[key]


def _legend_sprite(legend: tuple[tuple[str, RGB], ...], width: int, size: int, pad: int) -> np.ndarray:
    """The legend line as an RGBA strip (drawn once per legend and frame size; cached)."""
    key = (legend, width, size, pad)
    if key not in _LEGENDS:
        sprite = Image.new("RGBA", (width, size + 2 * pad), (0, 0, 0, 0))
        draw = ImageDraw.Draw(sprite)
        x = pad
        for label, colour in legend:
            step = size + pad + int(draw.textlength(label, font=font(size))) + 2 * pad
            if x + step > width:
                break
            draw.rectangle((x, pad + 1, x + size - 2, pad + size - 1), fill=(*colour, 255))
            draw.text((x + size + pad, pad), label, fill=(230, 230, 230, 255), font=font(size))
            x += step
        _LEGENDS[key] = np.asarray(sprite)
    return _LEGENDS[key]


_GLYPHS: dict[tuple[str, int], tuple[np.ndarray, float]] = {}
_WORDS: dict[tuple[str, int], tuple[np.ndarray, float]] = {}


def _glyph(ch: str, size: int) -> tuple[np.ndarray, float]:
    """A character's coverage mask (size + size // 2, w) uint8 and its advance (px); cached."""
    key = (ch, size)
    if key not in _GLYPHS:
        f = font(size)
        advance = float(f.getlength(ch))
        image = Image.new("L", (int(math.ceil(advance)) + 2, size + size // 2), 0)
        ImageDraw.Draw(image).text((0, 0), ch, fill=255, font=f)
        _GLYPHS[key] = (np.asarray(image), advance)
    return _GLYPHS[key]


def _word(word: str, size: int) -> tuple[np.ndarray, float]:
    """A word's coverage mask, composed from its glyphs, and its advance (px); cached (numbers change, the
    words around them do not)."""
    key = (word, size)
    if key not in _WORDS:
        if len(_WORDS) > 4096:
            _WORDS.clear()
        glyphs = [_glyph(ch, size) for ch in word]
        advance = sum(g[1] for g in glyphs)
        mask = np.zeros((size + size // 2, int(math.ceil(advance)) + 2), dtype=np.uint8)
        x = 0.0
        for g, a in glyphs:
            x0 = int(round(x))
            np.maximum(mask[:, x0:x0 + g.shape[1]], g[:, :mask.shape[1] - x0], out=mask[:, x0:x0 + g.shape[1]])
            x += a
        _WORDS[key] = (mask, advance)
    return _WORDS[key]


def _write(strip: np.ndarray, text: str, x: float, y: int, size: int, colour: RGB) -> None:
    """Write ``text`` into ``strip`` (h, w, 3) in place at (x, y), word by word from the cache.

    Rendering a whole caption line with FreeType every frame costs more than the frame's other overlays;
    the words' masks are put side by side into one mask (words do not overlap: a space parts them), blended
    in once.
    """
    h, w = strip.shape[:2]
    gh = min(size + size // 2, h - y)
    if gh <= 0:
        return
    line = np.zeros((gh, w), dtype=np.uint8)
    space = _glyph(" ", size)[1]
    start, end = w, 0
    for k, word in enumerate(text.split(" ")):
        if k:
            x += space
        if not word:
            continue
        mask, advance = _word(word, size)
        x0 = int(round(x))
        gw = min(mask.shape[1], w - x0)
        if gw <= 0:
            break
        np.maximum(line[:, x0:x0 + gw], mask[:gh, :gw], out=line[:, x0:x0 + gw])
        start, end = min(start, x0), max(end, x0 + gw)
        x += advance
    if end <= start:
        return
    a = line[:, start:end, None].astype(np.uint16)
    box = strip[y:y + gh, start:end]
    out = box.astype(np.uint16)
    out *= 255 - a
    out += np.array(colour, dtype=np.uint16) * a
    out += 127
    out //= 255
    box[...] = out


def draw_caption(frame: np.ndarray, text: str, legend: Sequence[tuple[str, RGB]] = ()) -> np.ndarray:
    """Draw ``text`` in a dark band at the top of ``frame`` (h, w, 3) and ``legend`` swatches at the bottom.

    Changes ``frame`` in place and returns it.
    """
    h, w = frame.shape[:2]
    size = max(9, h // 30)
    pad = max(2, size // 4)
    height = size + 2 * pad
    frame[:height] = _darken(frame[:height])
    _write(frame[:height], text, pad, pad, size, (255, 255, 255))
    if legend:
        strip = _darken(frame[h - height:])
        k, colour, alpha = _legend_pixels(tuple(legend), w, size, pad)
        paint(strip.reshape(-1, 3), k, colour, alpha)
        frame[h - height:] = strip
    return frame


def arrow_scale(diagonal: float, max_speed: float) -> float:
    """Seconds of motion an arrow shows: the fastest agent's arrow is a fifth of the space's diagonal."""
    return 0.2 * diagonal / max_speed if max_speed > 0 and math.isfinite(max_speed) else 1.0


MAX_FPS = 25.0  # frames per second at most: the frame interval is the fewest ticks that keep below it
CAMERAS = ("top", "perspective")


@dataclass(frozen=True)
class VideoOptions:
    """How a video looks.

    | option   | unit | meaning                                                                        |
    |----------|------|--------------------------------------------------------------------------------|
    | width    | px   | frame width (even, 16-4096)                                                    |
    | height   | px   | frame height (even, 16-4096)                                                   |
    | speed    | -    | playback speed-up over simulated time; frames come every ``every(ctrl_dt)``    |
    |          |      | ticks at ``fps(ctrl_dt)`` frames per second (at most ``MAX_FPS``)              |
    | camera   | -    | ``top`` or ``perspective``                                                     |
    | overlays | -    | names from ``OVERLAYS`` (``parse_overlays``)                 |
    """

    width: int = 640
    height: int = 360
    speed: float = 4.0
    camera: str = "top"
    overlays: frozenset[str] = field(default_factory=lambda: frozenset(OVERLAYS))

    def __post_init__(self) -> None:
        for name in ("width", "height"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or not 16 <= v <= 4096 or v % 2:
                raise ValueError(f"{name}: expected an even number of pixels in [16, 4096], got {v!r}")
        if isinstance(self.speed, bool) or not isinstance(self.speed, (int, float)) or not \
                (math.isfinite(self.speed) and self.speed > 0):
            raise ValueError(f"speed: expected a playback speed-up > 0, got {self.speed!r}")
        if self.camera not in CAMERAS:
            raise ValueError(f"camera: expected one of {', '.join(CAMERAS)}, got {self.camera!r}")
        object.__setattr__(self, "overlays", parse_overlays(self.overlays))

    def every(self, ctrl_dt: float) -> int:
        """Control ticks per frame: the fewest that keep the frame rate at or below ``MAX_FPS``."""
        return max(1, math.ceil(self.speed / (ctrl_dt * MAX_FPS) - 1e-9))

    def fps(self, ctrl_dt: float) -> float:
        """Frames per second of playback."""
        return self.speed / (self.every(ctrl_dt) * ctrl_dt)
