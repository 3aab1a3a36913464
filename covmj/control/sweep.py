"""Sweep paths that cover a convex cell with a disc footprint, and the area they sweep.

For the paper's sweeping use case (Sect. 4.3) each Voronoi cell is swept by two robots, one on an inward
spiral, one back and forth (boustrophedon); a disc of radius r whose centre follows a path sweeps
``LineString(path).buffer(r)``. Both planners keep the path inside ``cell.buffer(-offset)`` (default
offset r: the band reaches the border, the disc never leaves its cell) with rings or passes at most
``spacing`` apart (<= 2 r leaves no gaps; the default 1.7 r leaves 15 % overlap for tracking error). A cell
too small for the footprint gives a one-point path at its centroid. Derivations: docs/algorithms.md
"Sweep paths". Physics-free.

| argument         | unit | meaning                                                       |
|------------------|------|---------------------------------------------------------------|
| cell             | m    | convex shapely Polygon (checked by ``geometry.convex_polygon``) |
| footprint_radius | m    | r, the radius of the swept disc (use r - tracking error)       |
| spacing          | m    | distance between rings or passes, in (0, 2r]; default 1.7 r   |
| offset           | m    | distance of the outermost ring from the border; default r     |
"""

from __future__ import annotations

from typing import Iterable

import numpy as np
import shapely
from shapely.geometry import LineString, Point, Polygon
from shapely.ops import nearest_points

from covmj.geometry import convex_polygon

__all__ = ["spiral_path", "boustrophedon_path", "swept_area", "swept_fraction", "path_length", "DEFAULT_SPACING"]

DEFAULT_SPACING = 1.7  # pass spacing, in footprint radii


def _check(cell: Polygon, footprint_radius: float, spacing: float | None, offset: float | None) -> tuple[float, float]:
    if not isinstance(cell, Polygon):
        raise ValueError(f"cell: expected a shapely Polygon, got {type(cell).__name__}")
    convex_polygon(cell, "cell")  # refuses empty, degenerate and non-convex cells; the planners keep ``cell``
    r = float(footprint_radius)
    if not np.isfinite(r) or r <= 0:
        raise ValueError(f"footprint_radius: expected a number > 0, got {footprint_radius!r}")
    s = DEFAULT_SPACING * r if spacing is None else float(spacing)
    if not np.isfinite(s) or not 0 < s <= 2 * r:
        raise ValueError(f"spacing: expected 0 < spacing <= 2 * footprint_radius = {2 * r}, got {spacing!r}")
    off = r if offset is None else float(offset)
    if not np.isfinite(off) or off < 0:
        raise ValueError(f"offset: expected a number >= 0, got {offset!r}")
    return s, off


def _ring(poly: Polygon) -> np.ndarray:
    """CCW exterior vertices without the closing repeat."""
    return np.asarray(shapely.orient_polygons(poly).exterior.coords)[:-1, :2]


def _inner(cell: Polygon, d: float) -> Polygon | None:
    """The inner parallel polygon at distance d (exact for convex cells with mitre joins)."""
    g = cell.buffer(-d, join_style="mitre") if d > 0 else cell
    if g.is_empty or g.area <= 1e-12 * cell.area:
        return None
    if not isinstance(g, Polygon):  # numerical slivers of a convex cell: keep the largest piece
        g = max(g.geoms, key=lambda p: p.area)
    return g


def spiral_path(
    cell: Polygon, footprint_radius: float, spacing: float | None = None, *, offset: float | None = None
) -> np.ndarray:
    """Inward spiral covering the convex ``cell``, shape (m, 2).

    Ring k is the boundary of ``cell.buffer(-(offset + k * spacing), join_style='mitre')``; each ring is
    walked once CCW starting at its vertex nearest the end of the previous one. When the last ring leaves
    a core farther than r from it, a final segment along the core's long axis sweeps it.

    | argument         | unit | meaning                                                       |
    |------------------|------|---------------------------------------------------------------|
    | footprint_radius | m    | r, the radius of the swept disc (use r - tracking error)       |
    | spacing          | m    | distance between rings, in (0, 2r]; default 1.7 r              |
    | offset           | m    | distance of the outermost ring from the border; default r     |
    """
    s, off = _check(cell, footprint_radius, spacing, offset)
    r = float(footprint_radius)
    first = _inner(cell, off)
    if first is None:
        return np.asarray(cell.centroid.coords)[:1]
    pieces: list[np.ndarray] = []
    here = None
    d, ring_poly = off, first
    while ring_poly is not None:
        verts = _ring(ring_poly)
        k0 = 0 if here is None else int(np.argmin(np.linalg.norm(verts - here, axis=1)))
        loop = np.vstack([np.roll(verts, -k0, axis=0), verts[k0]])
        pieces.append(loop)
        here = loop[-1]
        last_poly, last_d = ring_poly, d
        d += s
        ring_poly = _inner(cell, d)
    core = _inner(cell, last_d + r)  # points farther than r from the last ring, inside it
    if core is not None:
        seg = _long_axis(core)
        if np.linalg.norm(seg[0] - here) > np.linalg.norm(seg[1] - here):
            seg = seg[::-1]
        # The axis ends lie within r of the core, hence inside the last ring's polygon (module docstring).
        seg = np.array([_nearest_in(last_poly, q) for q in seg])
        pieces.append(seg)
    return _dedupe(np.vstack(pieces))


def _long_axis(poly: Polygon) -> np.ndarray:
    """The mid-line segment of a thin convex polygon, across its minimum-width direction, (2, 2)."""
    verts = _ring(poly)
    u, n = _min_width_frame(verts)
    t, h = verts @ u, verts @ n
    mid = 0.5 * (h.min() + h.max())
    return np.array([t.min() * u + mid * n, t.max() * u + mid * n])


def _nearest_in(poly: Polygon, q: np.ndarray) -> np.ndarray:
    if poly.covers(Point(q)):
        return q
    return np.asarray(nearest_points(poly, Point(q))[0].coords)[0]


def _min_width_frame(verts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit vectors (u, n): u along the hull edge of minimum width (rotating calipers), n normal to it."""
    hull = _ring(Polygon(verts).convex_hull) if len(verts) >= 3 else verts
    best, best_w = None, np.inf
    for k in range(len(hull)):
        e = hull[(k + 1) % len(hull)] - hull[k]
        le = np.hypot(*e)
        if le <= 0:
            continue
        u = e / le
        n = np.array([-u[1], u[0]])
        w = np.ptp(hull @ n)
        if w < best_w - 1e-12:
            best, best_w = (u, n), w
    if best is None:
        return np.array([1.0, 0.0]), np.array([0.0, 1.0])
    return best


def boustrophedon_path(
    cell: Polygon,
    footprint_radius: float,
    spacing: float | None = None,
    *,
    offset: float | None = None,
    perimeter: bool = True,
) -> np.ndarray:
    """Back-and-forth passes covering the convex ``cell``, shape (m, 2).

    Passes run parallel to the edge of minimum width (rotating calipers: fewest passes and turns) of the
    swept polygon, at ``ceil(width / spacing) + 1`` evenly spaced levels from one side of it to the other,
    shifted inward by 1e-9 of its size so no pass lies exactly on an edge (a degenerate intersection).
    Each turn follows the polygon's boundary; corners on the side that does not turn get a short spur.

    With ``perimeter`` (default) the path first walks once around ``cell.buffer(-offset)`` and then
    sweeps ``cell.buffer(-(offset + spacing))``: the loop reaches the whole border, which plain passes
    cannot (between two pass ends on the side that does not turn they leave lens-shaped gaps, worst on
    slanted sides). ``perimeter=False`` gives the plain pattern inside ``cell.buffer(-offset)``.
    Other arguments as in ``spiral_path``.
    """
    s, off = _check(cell, footprint_radius, spacing, offset)
    outer = _inner(cell, off)
    if outer is None:
        return np.asarray(cell.centroid.coords)[:1]
    swept = _inner(cell, off + s) if perimeter else None
    if swept is None:  # plain pattern, or a cell too thin for a loop plus passes
        return _dedupe(_passes(outer, s))
    passes = _passes(swept, s)
    ring = _ring(outer)
    k0 = int(np.argmin(np.linalg.norm(ring - passes[0], axis=1)))
    loop = np.vstack([np.roll(ring, -k0, axis=0), ring[k0]])
    return _dedupe(np.vstack([loop, passes]))


def _passes(poly: Polygon, s: float) -> np.ndarray:
    """Back-and-forth passes at spacing <= s across the convex polygon ``poly`` (m, 2)."""
    verts = _ring(poly)
    u, n = _min_width_frame(verts)
    uv = np.column_stack([verts @ u, verts @ n])  # the polygon in the sweep frame: passes at constant v
    v_lo, v_hi = uv[:, 1].min(), uv[:, 1].max()
    eps = 1e-9 * max(1.0, float(np.ptp(uv)))
    width = v_hi - v_lo
    if width <= 2 * eps:
        levels = np.array([0.5 * (v_lo + v_hi)])
    else:
        levels = np.linspace(v_lo + eps, v_hi - eps, int(np.ceil((width - 2 * eps) / s)) + 1)
    spans = [_chord(uv, v) for v in levels]

    def side(lo: float, hi: float, right: bool) -> list[np.ndarray]:
        """Vertices of the inner polygon's right (or left) chain with lo < v < hi, by increasing v."""
        pick = []
        for q in uv[(uv[:, 1] > lo) & (uv[:, 1] < hi)]:
            c = _chord(uv, q[1])
            if c is not None and (abs(q[0] - c[1]) < abs(q[0] - c[0])) == right:
                pick.append(q)
        return sorted(pick, key=lambda q: q[1])

    # Pass k runs left to right for even k. The turn to pass k + 1 follows the chain on the side where
    # pass k ended; the other chain's vertices in that gap get a short out-and-back spur at the end of
    # pass k + 1, so corners on the non-turning side are swept as well.
    out: list[np.ndarray] = []
    prev_v = None
    for k, (v, span) in enumerate(zip(levels, spans)):
        if span is None:
            continue
        a, b = span
        right_end = k % 2 == 0
        start, end = (np.array([a, v]), np.array([b, v])) if right_end else (np.array([b, v]), np.array([a, v]))
        if prev_v is not None:
            out.extend(side(prev_v, v, right=not right_end))  # turn along the side pass k - 1 ended on
        out.append(start)
        out.append(end)
        if prev_v is not None:
            spur = side(prev_v, v, right=right_end)
            out.extend(spur[::-1])
            if spur:
                out.append(end)
        prev_v = v
    path_uv = np.asarray(out)
    return path_uv[:, :1] * u + path_uv[:, 1:] * n


def _chord(uv: np.ndarray, v: float) -> tuple[float, float] | None:
    """[u_min, u_max] of the convex polygon ``uv`` on the line of constant v, None if it misses."""
    a, b = uv, np.roll(uv, -1, axis=0)
    cross = ((a[:, 1] <= v) & (b[:, 1] >= v)) | ((a[:, 1] >= v) & (b[:, 1] <= v))
    if not np.any(cross):
        return None
    a, b = a[cross], b[cross]
    dv = b[:, 1] - a[:, 1]
    flat = np.abs(dv) <= 1e-15
    t = np.where(flat, 0.0, (v - a[:, 1]) / np.where(flat, 1.0, dv))
    us = np.concatenate([a[:, 0] + t * (b[:, 0] - a[:, 0]), a[flat, 0], b[flat, 0]])
    return float(us.min()), float(us.max())


def _dedupe(path: np.ndarray) -> np.ndarray:
    keep = np.ones(len(path), dtype=bool)
    keep[1:] = np.linalg.norm(np.diff(path, axis=0), axis=1) > 1e-12
    return path[keep]


def path_length(path: np.ndarray) -> float:
    """Length (m) of a polyline (m, 2)."""
    p = np.asarray(path, dtype=float)
    return float(np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1))) if len(p) > 1 else 0.0


def swept_area(path: np.ndarray, radius: float, *, quad_segs: int = 16, tolerance: float = 0.0):
    """The set swept by a disc of ``radius`` (m) whose centre follows ``path`` (m, 2): a shapely geometry.

    ``tolerance`` (m) > 0 first simplifies the path (Douglas-Peucker) so that long recorded trajectories
    buffer fast; the swept set's border then moves by at most ``tolerance``.
    """
    p = np.asarray(path, dtype=float)
    if p.ndim != 2 or p.shape[1] != 2 or len(p) < 1 or not np.all(np.isfinite(p)):
        raise ValueError(f"path: expected a finite (m, 2) array with m >= 1, got shape {p.shape}")
    if not np.isfinite(radius) or radius <= 0:
        raise ValueError(f"radius: expected a number > 0, got {radius!r}")
    if not np.isfinite(tolerance) or tolerance < 0:
        raise ValueError(f"tolerance: expected a number >= 0, got {tolerance!r}")
    p = _dedupe(p)
    geom = Point(p[0]) if len(p) == 1 else LineString(p)
    if tolerance > 0:
        geom = geom.simplify(tolerance, preserve_topology=False)
    return geom.buffer(radius, quad_segs=quad_segs)


def swept_fraction(paths: Iterable[np.ndarray], radius: float, region: Polygon, *, tolerance: float = 0.0) -> float:
    """area(union of the paths' swept sets ∩ region) / area(region); ``tolerance`` as in ``swept_area``."""
    if not isinstance(region, Polygon) or region.is_empty or region.area <= 0:
        raise ValueError("region: expected a non-empty shapely Polygon")
    swept = [swept_area(p, radius, tolerance=tolerance) for p in paths]
    if not swept:
        return 0.0
    return float(shapely.union_all(swept).intersection(region).area / region.area)
