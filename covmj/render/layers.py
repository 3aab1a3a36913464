"""The floor and overhead layers a video draws on, and the pure drawing and compositing functions.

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

The other two surfaces are the scene (``covmj.render.scene``: floor patches, collision markers) and the
frame itself (``covmj.render.caption``).
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np
from PIL import Image, ImageDraw

from covmj.render.palette import RGB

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


def arrow_scale(diagonal: float, max_speed: float) -> float:
    """Seconds of motion an arrow shows: the fastest agent's arrow is a fifth of the space's diagonal."""
    return 0.2 * diagonal / max_speed if max_speed > 0 and math.isfinite(max_speed) else 1.0
