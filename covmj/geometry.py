"""Planar geometry every layer shares: the one convex polygon type, and small vector helpers.

``convex_polygon(value, name)`` is the only place a convex polygon is validated. It accepts a shapely
``Polygon``, an (m, 2) vertex array in either orientation, closed or not, or an existing
``ConvexPolygon`` (returned as is), and gives back a ``ConvexPolygon``: CCW vertices with repeated and
collinear ones removed, inward edge normals and offsets, area, centroid and diameter. Everything
downstream (coverage cells, ORCA's border and velocity polygons, sweep paths, scenario loading) takes a
``ConvexPolygon`` and trusts it. ``ConvexPolygon.rotated`` keeps a validated polygon valid, so a
robot-frame polygon that turns with its robot (S_AHV) is checked once, not every tick.

Pure numpy and shapely: importing this never loads MuJoCo.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Sequence, Union

import numpy as np
import shapely
from shapely.geometry import Polygon

__all__ = [
    "ConvexPolygon",
    "PolygonLike",
    "clip_halfplane",
    "convex_polygon",
    "polygon_moments",
    "saturate",
    "signed_area2",
    "wrap_angle",
    "yaw_from_quat",
    "yaw_quat",
]

# Relative tolerance (times the polygon's extent) for repeated and collinear vertices.
_TOL = 1e-9
_FAR = 1e100  # largest coordinate magnitude: its square, times the vertex count, stays finite


@dataclass(frozen=True, eq=False)
class ConvexPolygon:
    """A validated convex polygon; build it with ``convex_polygon``.

    Edge k runs from ``vertices[k]`` to ``vertices[k + 1]``; a point q is inside iff
    ``normals @ q >= offsets`` (``normals`` are the inward unit normals).

    | field      | shape  | meaning                                       |
    |------------|--------|-----------------------------------------------|
    | vertices   | (m, 2) | CCW, no repeated or collinear vertices (m)    |
    | normals    | (m, 2) | inward unit normal of edge k                  |
    | offsets    | (m,)   | ``normals[k] @ vertices[k]`` (m)              |
    | area       | -      | m²                                            |
    | diameter   | -      | largest vertex-to-vertex distance (m)         |
    | centroid   | (2,)   | area centroid (m)                             |
    """

    vertices: np.ndarray
    normals: np.ndarray
    offsets: np.ndarray
    area: float
    diameter: float
    centroid: np.ndarray

    @property
    def polygon(self) -> Polygon:
        """The shapely polygon (made on demand: the tick never needs it)."""
        return Polygon(self.vertices)

    @property
    def lines(self) -> np.ndarray:
        """Edges as directed lines ``[px, py, dx, dy]`` (unit d, inside on the left): ORCA's format."""
        d = np.roll(self.vertices, -1, axis=0) - self.vertices
        d = d / np.linalg.norm(d, axis=1)[:, None]
        return np.ascontiguousarray(np.hstack([self.vertices, d]))

    def signed_distances(self, points: np.ndarray) -> np.ndarray:
        """(n, m) distance of each point to each edge line, positive inside."""
        return points @ self.normals.T - self.offsets

    def contains(self, points: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """(n,) whether each point is inside, at least ``margin`` from every edge line."""
        return np.all(self.signed_distances(np.atleast_2d(points)) >= margin, axis=1)

    def clamp(self, points: np.ndarray) -> np.ndarray:
        """Replace points outside the polygon by their nearest point of it (a copy)."""
        points = np.array(points, dtype=float, copy=True)
        outside = np.any(self.signed_distances(points) < 0.0, axis=1)
        if np.any(outside):
            q = points[outside][:, None, :]  # (k, 1, 2)
            a = self.vertices[None, :, :]
            ab = np.roll(self.vertices, -1, axis=0)[None, :, :] - a
            t = np.clip(np.sum((q - a) * ab, axis=2) / np.sum(ab * ab, axis=2), 0.0, 1.0)
            foot = a + t[..., None] * ab  # nearest point on each edge segment
            best = np.argmin(np.sum((foot - q) ** 2, axis=2), axis=1)
            points[outside] = foot[np.arange(len(best)), best]
        return points

    def rotated(self, angle: float) -> "ConvexPolygon":
        """The polygon turned by ``angle`` (rad) about the origin; a rotation keeps it convex and CCW."""
        c, s = math.cos(angle), math.sin(angle)
        rot = np.array([[c, s], [-s, c]])  # row vectors: q @ rot turns q by +angle
        return ConvexPolygon(vertices=np.ascontiguousarray(self.vertices @ rot),
                             normals=np.ascontiguousarray(self.normals @ rot), offsets=self.offsets,
                             area=self.area, diameter=self.diameter, centroid=self.centroid @ rot)


PolygonLike = Union[ConvexPolygon, Polygon, np.ndarray, Sequence[Sequence[float]]]


def convex_polygon(value: Any, name: str = "polygon") -> ConvexPolygon:
    """Validate ``value`` as a convex polygon; raise ``ValueError`` naming ``name`` if it is not one.

    Refused: a non-polygon, an empty or holed shapely polygon, non-finite vertices, fewer than three
    distinct vertices, zero area, a non-convex or self-intersecting (winding more than once) boundary.
    """
    if isinstance(value, ConvexPolygon):
        return value
    if isinstance(value, shapely.Geometry):
        if not isinstance(value, Polygon):
            raise ValueError(f"{name}: expected a polygon, got a {value.geom_type}")
        if value.is_empty:
            raise ValueError(f"{name}: the polygon is empty")
        if len(value.interiors) > 0:
            raise ValueError(f"{name}: must be convex (this polygon has holes)")
        verts = np.asarray(value.exterior.coords, dtype=float)[:-1, :2]
    else:
        try:
            verts = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f"{name}: expected a polygon as a list of [x, y] vertices") from None
        if verts.ndim != 2 or verts.shape[1] != 2:
            raise ValueError(f"{name}: expected a list of [x, y] vertices, got an array of shape {verts.shape}")
    if not np.all(np.isfinite(verts)):
        raise ValueError(f"{name}: vertices must be finite (no NaN or inf)")
    if verts.size and np.abs(verts).max() > _FAR:  # areas and lengths square the coordinates
        raise ValueError(f"{name}: expected coordinates within ±{_FAR:g}, got {np.abs(verts).max():g}")
    if len(verts) >= 2 and np.allclose(verts[0], verts[-1]):
        verts = verts[:-1]  # a closed ring given as an array
    if len(verts) < 3:
        raise ValueError(f"{name}: expected at least 3 vertices, got {len(verts)}")
    scale = float(np.max(np.ptp(verts, axis=0)))  # 0 when all coincide: then none is kept below
    keep = np.linalg.norm(verts - np.roll(verts, 1, axis=0), axis=1) > _TOL * scale  # repeated vertices
    verts = verts[keep]
    if len(verts) < 3:
        raise ValueError(f"{name}: degenerate polygon (fewer than 3 distinct vertices)")
    area2 = signed_area2(verts)
    if abs(area2) <= 1e-12 * scale ** 2:
        raise ValueError(f"{name}: expected a simple polygon with positive area, got zero area")
    if area2 < 0:
        verts = verts[::-1].copy()
    edges = np.roll(verts, -1, axis=0) - verts
    nxt = np.roll(edges, -1, axis=0)
    cross = edges[:, 0] * nxt[:, 1] - edges[:, 1] * nxt[:, 0]
    lengths = np.linalg.norm(edges, axis=1)
    sin_turn = cross / (lengths * np.roll(lengths, -1))
    if np.any(sin_turn < -_TOL * 1e3):
        raise ValueError(f"{name}: expected a convex polygon (covmj's mission spaces are convex, paper Assumption 2)")
    turning = np.arctan2(cross, np.sum(edges * nxt, axis=1))
    if abs(np.sum(turning) - 2 * np.pi) > 1e-6:
        raise ValueError(f"{name}: expected a simple polygon (its boundary winds more than once)")
    # Collinear vertex k + 1 sits between edges k and k + 1: dropped, so no edge line appears twice
    # (the Voronoi mirror trick would reflect across it twice).
    verts = verts[~np.roll(np.abs(sin_turn) <= _TOL, 1)]
    if len(verts) < 3:
        raise ValueError(f"{name}: degenerate polygon (collinear vertices)")
    edges = np.roll(verts, -1, axis=0) - verts
    normals = np.column_stack([-edges[:, 1], edges[:, 0]]) / np.linalg.norm(edges, axis=1)[:, None]
    area, centroid, _ = polygon_moments(verts)
    diameter = _diameter(verts)
    return ConvexPolygon(vertices=np.ascontiguousarray(verts), normals=normals,
                         offsets=np.sum(normals * verts, axis=1), area=area, diameter=diameter, centroid=centroid)


def _diameter(verts: np.ndarray) -> float:
    """Largest vertex-to-vertex distance of a convex CCW polygon.

    All pairs for small polygons (m^2 memory); rotating calipers beyond (Shamos): the farthest pair is
    antipodal, and every antipodal pair is an edge's endpoint with the vertex farthest beyond that edge,
    found for all edges at once by a sorted search of the edge directions. O(m log m) time, O(m) memory.
    """
    m = len(verts)
    if m <= 64:
        return float(np.max(np.linalg.norm(verts[:, None, :] - verts[None, :, :], axis=2)))
    edges = np.roll(verts, -1, axis=0) - verts
    angle = np.unwrap(np.arctan2(edges[:, 1], edges[:, 0]))  # increasing: the polygon turns left
    # The vertex farthest beyond edge k, in its inward direction, starts the first edge turned by pi or more.
    opposite = np.searchsorted(angle, np.where(angle + np.pi < angle[0] + 2 * np.pi, angle + np.pi,
                                               angle + np.pi - 2 * np.pi)) % m
    ends = np.concatenate([np.arange(m), (np.arange(m) + 1) % m])
    far = np.concatenate([opposite, opposite])
    best = 0.0
    for shift in (-1, 0, 1):  # neighbours too: ties between parallel edges and rounding of the angles
        j = (far + shift) % m
        best = max(best, float(np.max(np.linalg.norm(verts[ends] - verts[j], axis=1))))
    return best


def signed_area2(verts: np.ndarray) -> float:
    """Twice the signed area of a polygon (positive for CCW vertices)."""
    x, y = verts[:, 0], verts[:, 1]
    return float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def polygon_moments(verts: np.ndarray, about: Sequence[float] = (0.0, 0.0)) -> tuple[float, np.ndarray, float]:
    """Exact area, centroid (2,) and polar second moment ∫‖q − about‖² dq of a CCW polygon.

    A polygon of non-positive area gives (0, ``about``, 0). The formulas are in docs/algorithms.md.
    """
    p = np.asarray(about, dtype=float)
    x, y = verts[:, 0] - p[0], verts[:, 1] - p[1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    c = x * yn - xn * y
    area = 0.5 * float(np.sum(c))
    if area <= 0.0:
        return 0.0, p.copy(), 0.0
    cx = np.sum((x + xn) * c) / (6.0 * area)
    cy = np.sum((y + yn) * c) / (6.0 * area)
    polar = np.sum((x * x + x * xn + xn * xn + y * y + y * yn + yn * yn) * c) / 12.0
    return area, np.array([cx + p[0], cy + p[1]]), float(polar)


def clip_halfplane(verts: np.ndarray, normal: np.ndarray, offset: float) -> np.ndarray:
    """Sutherland–Hodgman: the part of a convex CCW polygon where ``normal @ q >= offset``.

    Returns an empty (0, 2) array when fewer than three vertices remain.
    """
    if len(verts) == 0:
        return verts
    s = verts @ normal - offset
    out = []
    k = len(verts)
    for i in range(k):
        j = (i + 1) % k
        if s[i] >= 0:
            out.append(verts[i])
        if (s[i] >= 0) != (s[j] >= 0):
            t = s[i] / (s[i] - s[j])
            out.append(verts[i] + t * (verts[j] - verts[i]))
    return np.asarray(out).reshape(-1, 2) if len(out) >= 3 else np.empty((0, 2))


def wrap_angle(angle: np.ndarray | float) -> np.ndarray:
    """Angles wrapped to (−π, π]."""
    return np.pi - np.mod(np.pi - np.asarray(angle), 2 * np.pi)


def saturate(v: np.ndarray, max_speed: np.ndarray | float, speed: np.ndarray | None = None) -> np.ndarray:
    """Clip the norm of each row of ``v`` at ``max_speed`` (direction kept).

    ``speed``: the rows' norms if the caller has them (the torque loop passes ``np.hypot``'s, whose
    rounding its results were recorded with); default ``np.linalg.norm``.
    """
    if speed is None:
        speed = np.linalg.norm(v, axis=-1)
    scale = np.where(speed > max_speed, max_speed / np.maximum(speed, 1e-300), 1.0)
    return v * scale[..., None]


def yaw_from_quat(q: np.ndarray) -> np.ndarray:
    """Yaw (rad) of unit quaternions ``q`` (..., 4) (an array) in MuJoCo's (w, x, y, z) order."""
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]  # not np.moveaxis: this runs every physics step
    return np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def yaw_quat(yaw: float) -> list[float]:
    """The (w, x, y, z) quaternion of a rotation by ``yaw`` about z."""
    return [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]
