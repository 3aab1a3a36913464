"""Voronoi coverage in a convex mission space: cells, cell moments, the cost H, the control law.

Physics-free: arrays and shapely polygons only (never imports MuJoCo). The paper's setting
(Breitenmoser & Martinoli 2016, Sect. 3.1, after Cortés et al. 2004) is

    H(P) = sum_i  integral over V_i of ||q - p_i||^2 rho(q) dq                      (eq. 1, f = d^2)
    grad_{p_i} H = -2 M_i (c_i - p_i),     v_i_pref = -k grad_{p_i} H = 2 k M_i (c_i - p_i)   (eq. 2)

with V_i the Voronoi cell of p_i clipped to the mission space Q, M_i = integral of rho over V_i
(an area for rho = 1) and c_i the cell's centroid.

How the cells are computed (``shared/reference/algorithms.md`` §3, the *mirror trick*): every generator is
reflected across every edge line of Q and ``scipy.spatial.Voronoi`` is run on the n (m + 1) sites; the
regions of the original generators are then exactly V_i ∩ Q, bounded, with no clipping step.

Rules for awkward inputs (all deterministic):

* **Outside points** are clamped to their nearest point of Q (noisy estimates can lie slightly outside);
  every result is for the clamped points, returned as ``CoverageState.points``.
* **Border points**: the mirror trick needs generators strictly inside, so for the *tessellation only* a
  generator closer than ``1e-6 * diam(Q)`` to the border is pulled toward the centroid of Q until it is
  that far inside. Cells therefore move by at most that distance; costs and centroids use the clamped points.
* **Coincident points** (closer than ``1e-9 * diam(Q)`` after that pull, transitively): the group shares the
  cell of its first member (lowest index), which is split into k sectors around that member's position:
  member t (t-th in input order) gets the cone around direction angle 2 pi t / k. This is the limit of the
  Voronoi cells of ``p + eps (cos 2 pi t/k, sin 2 pi t/k)`` as eps -> 0, so the cells stay a partition of Q,
  every member gets a cell of positive area, and coverage control pulls the members apart.
* **Density**: ``None`` means rho = 1 and exact polygon moments; a callable ``rho(x, y)`` (vectorized: takes
  and returns arrays of one shape, values >= 0) is integrated with a 7-point degree-5 Gauss rule on a fan
  triangulation of each cell, each fan triangle split into ``subdivisions**2`` congruent triangles. The rule
  is exact when rho is a polynomial of total degree <= 3 (so rho d^2 has degree <= 5); for smooth rho the
  error falls like h^6 with the sub-triangle size h. A cell of zero mass gets its generator as centroid.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import chain
from typing import Callable, Sequence, Union

import numpy as np
import shapely
from scipy.spatial import QhullError, Voronoi, cKDTree
from shapely.geometry import Polygon

Density = Callable[[np.ndarray, np.ndarray], np.ndarray]
RegionLike = Union["ConvexRegion", Polygon, np.ndarray, Sequence[Sequence[float]]]

# Relative tolerances (times the region's diameter); see the module docstring.
_BORDER_PULL = 1e-6
_COINCIDENT = 1e-9
_CONVEX_TOL = 1e-9

__all__ = [
    "ConvexRegion",
    "CoverageState",
    "as_region",
    "voronoi_cells",
    "voronoi_neighbors",
    "coverage_state",
    "cell_moments",
    "centroids",
    "cost",
    "lower_bound",
    "coverage_velocity",
    "lloyd_step",
    "polygon_moments",
]


# --------------------------------------------------------------------------------------------- region
@dataclass(frozen=True, eq=False)
class ConvexRegion:
    """A validated convex polygon: CCW vertices without repeated or collinear ones.

    Edge k runs from ``vertices[k]`` to ``vertices[k + 1]``; a point q is inside iff
    ``normals @ q >= offsets`` (``normals`` are the inward unit normals).
    """

    polygon: Polygon
    vertices: np.ndarray
    normals: np.ndarray
    offsets: np.ndarray
    area: float
    diameter: float
    centroid: np.ndarray

    def signed_distances(self, points: np.ndarray) -> np.ndarray:
        """(n, m) distance of each point to each edge line, positive inside."""
        return points @ self.normals.T - self.offsets

    def clamp(self, points: np.ndarray) -> np.ndarray:
        """Replace points outside the region by their nearest point of the region (a copy)."""
        points = np.array(points, dtype=float, copy=True)
        outside = np.any(self.signed_distances(points) < 0.0, axis=1)
        if np.any(outside):
            q = points[outside][:, None, :]  # (k, 1, 2)
            a = self.vertices[None, :, :]
            b = np.roll(self.vertices, -1, axis=0)[None, :, :]
            ab = b - a
            t = np.clip(np.sum((q - a) * ab, axis=2) / np.sum(ab * ab, axis=2), 0.0, 1.0)
            foot = a + t[..., None] * ab  # nearest point on each edge segment
            best = np.argmin(np.sum((foot - q) ** 2, axis=2), axis=1)
            points[outside] = foot[np.arange(len(best)), best]
        return points


def as_region(region: RegionLike, name: str = "region") -> ConvexRegion:
    """Validate ``region`` (shapely Polygon or (m, 2) vertex array) as a convex polygon.

    Raises ValueError naming ``name`` for a non-polygon, empty, degenerate, non-finite or non-convex region.
    """
    if isinstance(region, ConvexRegion):
        return region
    if isinstance(region, shapely.Geometry):
        if not isinstance(region, Polygon):
            raise ValueError(f"{name}: expected a shapely Polygon, got {region.geom_type}")
        if region.is_empty:
            raise ValueError(f"{name}: the polygon is empty")
        if len(region.interiors) > 0:
            raise ValueError(f"{name}: must be convex (this polygon has holes)")
        verts = np.asarray(region.exterior.coords, dtype=float)[:-1, :2]
    else:
        try:
            verts = np.asarray(region, dtype=float)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{name}: expected a shapely Polygon or an (m, 2) vertex array") from exc
        if verts.ndim != 2 or verts.shape[1] != 2:
            raise ValueError(f"{name}: expected an (m, 2) vertex array, got shape {verts.shape}")
    if not np.all(np.isfinite(verts)):
        raise ValueError(f"{name}: vertices must be finite")
    if len(verts) >= 2 and np.allclose(verts[0], verts[-1]):
        verts = verts[:-1]  # a closed ring given as an array
    if len(verts) < 3:
        raise ValueError(f"{name}: needs at least 3 vertices, got {len(verts)}")
    scale = float(np.max(np.ptp(verts, axis=0)))
    if scale <= 0.0:
        raise ValueError(f"{name}: degenerate polygon (all vertices coincide)")
    # Drop repeated consecutive vertices.
    keep = np.linalg.norm(verts - np.roll(verts, 1, axis=0), axis=1) > _CONVEX_TOL * scale
    verts = verts[keep]
    if len(verts) < 3:
        raise ValueError(f"{name}: degenerate polygon (fewer than 3 distinct vertices)")
    area2 = _signed_area2(verts)
    if abs(area2) <= 1e-12 * scale**2:
        raise ValueError(f"{name}: degenerate polygon (zero area)")
    if area2 < 0:
        verts = verts[::-1].copy()
    edges = np.roll(verts, -1, axis=0) - verts
    cross = edges[:, 0] * np.roll(edges, -1, axis=0)[:, 1] - edges[:, 1] * np.roll(edges, -1, axis=0)[:, 0]
    lengths = np.linalg.norm(edges, axis=1)
    sin_turn = cross / (lengths * np.roll(lengths, -1))
    if np.any(sin_turn < -_CONVEX_TOL * 1e3):
        raise ValueError(f"{name}: must be a convex polygon")
    turning = np.arctan2(cross, np.sum(edges * np.roll(edges, -1, axis=0), axis=1))
    if abs(np.sum(turning) - 2 * np.pi) > 1e-6:
        raise ValueError(f"{name}: must be a simple convex polygon (its boundary winds more than once)")
    # Drop collinear vertices (vertex k + 1 sits between edges k and k + 1): the mirror trick must not
    # reflect across the same line twice.
    straight = np.abs(sin_turn) <= _CONVEX_TOL
    verts = verts[~np.roll(straight, 1)]
    if len(verts) < 3:
        raise ValueError(f"{name}: degenerate polygon (collinear vertices)")
    edges = np.roll(verts, -1, axis=0) - verts
    lengths = np.linalg.norm(edges, axis=1)
    normals = np.column_stack([-edges[:, 1], edges[:, 0]]) / lengths[:, None]
    offsets = np.sum(normals * verts, axis=1)
    area, cx, cy = _moments_about(verts, np.zeros(2))[:3]
    diameter = float(np.max(np.linalg.norm(verts[:, None, :] - verts[None, :, :], axis=2)))
    return ConvexRegion(
        polygon=Polygon(verts),
        vertices=verts,
        normals=normals,
        offsets=offsets,
        area=float(area),
        diameter=diameter,
        centroid=np.array([cx, cy]),
    )


def _signed_area2(verts: np.ndarray) -> float:
    x, y = verts[:, 0], verts[:, 1]
    return float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def _moments_about(verts: np.ndarray, p: np.ndarray) -> tuple[float, float, float, float]:
    """Area, centroid (x, y) and polar moment about p of one CCW polygon (exact)."""
    x, y = verts[:, 0] - p[0], verts[:, 1] - p[1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    c = x * yn - xn * y
    area = 0.5 * np.sum(c)
    if area <= 0.0:
        return 0.0, float(p[0]), float(p[1]), 0.0
    cx = np.sum((x + xn) * c) / (6.0 * area)
    cy = np.sum((y + yn) * c) / (6.0 * area)
    polar = np.sum((x * x + x * xn + xn * xn + y * y + y * yn + yn * yn) * c) / 12.0
    return float(area), float(cx + p[0]), float(cy + p[1]), float(polar)


def polygon_moments(polygon: Polygon | np.ndarray, about: Sequence[float] = (0.0, 0.0)) -> tuple[float, np.ndarray, float]:
    """Exact area, centroid (2,) and polar second moment about ``about`` of a simple polygon.

    The polar moment is integral of ||q - about||^2 dq, the cell cost for rho = 1 (algorithms.md §3).
    """
    if isinstance(polygon, Polygon):
        if polygon.is_empty:
            return 0.0, np.asarray(about, dtype=float).copy(), 0.0
        verts = np.asarray(shapely.orient_polygons(polygon).exterior.coords)[:-1, :2]
    else:
        verts = np.asarray(polygon, dtype=float)
        if _signed_area2(verts) < 0:
            verts = verts[::-1]
    area, cx, cy, polar = _moments_about(verts, np.asarray(about, dtype=float))
    return area, np.array([cx, cy]), polar


# ----------------------------------------------------------------------------------- validation helpers
def _as_points(points: np.ndarray | Sequence[Sequence[float]], name: str = "points") -> np.ndarray:
    try:
        arr = np.asarray(points, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name}: expected an (n, 2) array of floats") from exc
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise ValueError(f"{name}: expected shape (n, 2), got {arr.shape}")
    if arr.shape[0] < 1:
        raise ValueError(f"{name}: needs at least one point")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: must be finite (no NaN or inf)")
    return arr


def _check_density(density: Density | float | None) -> Density | float | None:
    if density is None or callable(density):
        return density
    if isinstance(density, (int, float)) and np.isfinite(density) and density >= 0:
        return float(density)
    raise ValueError("density: expected None, a non-negative number or a callable rho(x, y)")


# ------------------------------------------------------------------------------------- tessellation
@dataclass(frozen=True)
class _Cells:
    """Cells as ragged arrays: cell i has CCW vertices ``verts[start[i]:start[i + 1]]``."""

    verts: np.ndarray  # (K, 2)
    start: np.ndarray  # (n + 1,)
    ridges: np.ndarray  # (r, 2) candidate neighbour pairs (input indices)
    ridge_lengths: np.ndarray  # (r,) shared-edge length, NaN where it must be measured on the cells


def _tessellate(points: np.ndarray, reg: ConvexRegion) -> _Cells:
    """Cells of the (already clamped) points, in input order."""
    n = len(points)
    gen = _pull_inside(points, reg)
    rep, groups = _coincident_groups(gen, _COINCIDENT * reg.diameter)
    uniq = np.flatnonzero(rep == np.arange(n))  # first member of each group, in input order
    u = len(uniq)
    sites = gen[uniq]
    if u == 1:
        verts, ustart = reg.vertices.copy(), np.array([0, len(reg.vertices)])
        ridges, lengths = np.empty((0, 2), dtype=int), np.empty(0)
    else:
        verts, ustart, local_ridges, lengths = _mirror_voronoi(sites, reg)
        ridges = uniq[local_ridges]
    if len(groups) == 0:
        return _Cells(verts, ustart, ridges, lengths)
    verts_list = [verts[ustart[k]:ustart[k + 1]] for k in range(u)]
    # Split shared cells among coincident members (sector rule, module docstring).
    per_point: list[np.ndarray] = [np.empty((0, 2))] * n
    for k, i in enumerate(uniq):
        per_point[i] = verts_list[k]
    extra = []
    for members in groups:
        p = gen[members[0]]
        cell = per_point[members[0]]
        kk = len(members)
        dirs = np.column_stack([np.cos(2 * np.pi * np.arange(kk) / kk), np.sin(2 * np.pi * np.arange(kk) / kk)])
        for t, j in enumerate(members):
            piece = cell
            for s in range(kk):
                if s != t:
                    normal = dirs[t] - dirs[s]
                    piece = _clip_halfplane(piece, normal, float(normal @ p))
            per_point[j] = piece
        # Members of a group may border each other (measured on the pieces later).
        extra.extend((a, b) for a in members for b in members if b > a)
    # Candidate pairs between pieces: every member of one shared cell with every member of an adjacent one.
    members_of = {g[0]: g for g in groups}
    for ra, rb in ridges.tolist():
        if ra in members_of or rb in members_of:
            extra.extend((a, b) for a in members_of.get(ra, [ra]) for b in members_of.get(rb, [rb]))
    extra_arr = np.asarray(extra, dtype=int).reshape(-1, 2)
    in_group = np.zeros(n, dtype=bool)
    in_group[[j for g in groups for j in g]] = True
    plain = ~(in_group[ridges[:, 0]] | in_group[ridges[:, 1]])
    ridges = np.vstack([ridges[plain], extra_arr])
    lengths = np.concatenate([lengths[plain], np.full(len(extra_arr), np.nan)])
    verts = np.vstack(per_point)
    start = np.concatenate([[0], np.cumsum([len(v) for v in per_point])])
    return _Cells(verts, start, ridges, lengths)


def _mirror_voronoi(sites: np.ndarray, reg: ConvexRegion) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Cells V_i ∩ Q of distinct interior sites by the mirror trick, as ragged arrays, plus ridges.

    Mirrors only matter for cells that reach the border, so to keep qhull's input small a site is first
    reflected only across edges closer than a few typical cell sizes; a cell that then comes out
    unbounded or reaching outside Q (it would be exact otherwise: inside Q a mirror is never closer than
    its original) gets all its mirrors and qhull runs again, the last try with every mirror.
    """
    u = len(sites)
    d = reg.signed_distances(sites)  # (u, m)
    need = d < 3.0 * np.sqrt(reg.area / u)
    tol = 1e-9 * reg.diameter
    for attempt in range(3):
        if attempt == 2:
            need[:] = True
        i_idx, e_idx = np.nonzero(need)
        mirrors = sites[i_idx] - 2.0 * d[i_idx, e_idx, None] * reg.normals[e_idx]
        try:
            vor = Voronoi(np.vstack([sites, mirrors]))
        except QhullError:  # e.g. collinear sites and too few mirrors to lift them
            need[:] = True
            continue
        regions = [vor.regions[k] for k in vor.point_region[:u]]
        lens = np.fromiter(map(len, regions), dtype=int, count=u)
        flat = np.fromiter(chain.from_iterable(regions), dtype=int, count=int(lens.sum()))
        ids = np.repeat(np.arange(u), lens)
        verts = vor.vertices[np.maximum(flat, 0)]
        outside = (flat < 0) | np.any(reg.signed_distances(verts) < -tol, axis=1)
        bad = (np.bincount(ids, outside, minlength=u) > 0) | (lens < 3)
        if not np.any(bad):
            break
        need[bad] = True
    else:  # pragma: no cover - qhull precision failure with every mirror present
        raise RuntimeError("voronoi: qhull returned an unbounded cell for an interior generator")
    # A bisector with a mirror of a generator pulled close to the border is the edge line only up to
    # rounding (~1e-16 / distance); project vertices that came out marginally outside back onto Q.
    for _ in range(2):
        dist = reg.signed_distances(verts)
        if not np.any(dist < 0):
            break
        verts = verts - (np.minimum(dist, 0.0) @ reg.normals)
    # Order each cell's vertices CCW by angle about the cell's vertex mean (convex, so this is exact).
    cx = np.bincount(ids, verts[:, 0], minlength=u) / lens
    cy = np.bincount(ids, verts[:, 1], minlength=u) / lens
    ang = np.arctan2(verts[:, 1] - cy[ids], verts[:, 0] - cx[ids])
    verts = verts[np.lexsort((ang, ids))]
    start = np.concatenate([[0], np.cumsum(lens)])
    rp = vor.ridge_points
    inner = (rp[:, 0] < u) & (rp[:, 1] < u)
    rv = np.asarray(vor.ridge_vertices, dtype=int)[inner]
    lengths = np.linalg.norm(vor.vertices[rv[:, 0]] - vor.vertices[rv[:, 1]], axis=1)
    return verts, start, rp[inner], lengths


def _pull_inside(points: np.ndarray, reg: ConvexRegion) -> np.ndarray:
    """Move points closer than delta to the border toward the region centroid until delta inside."""
    delta = _BORDER_PULL * reg.diameter
    d = reg.signed_distances(points)  # (n, m), >= 0 for clamped points
    near = np.any(d < delta, axis=1)
    if not np.any(near):
        return points
    dc = reg.signed_distances(reg.centroid[None, :])[0]  # > delta for any non-degenerate region
    # Distance to edge e along p + t (c - p) is d_e + t (dc_e - d_e); the smallest t making all >= delta:
    with np.errstate(divide="ignore", invalid="ignore"):
        t_need = np.where(d[near] < delta, (delta - d[near]) / (dc[None, :] - d[near]), 0.0)
    t = np.clip(np.max(t_need, axis=1), 0.0, 1.0)
    out = points.copy()
    out[near] = points[near] + t[:, None] * (reg.centroid[None, :] - points[near])
    return out


def _coincident_groups(points: np.ndarray, tol: float) -> tuple[np.ndarray, list[list[int]]]:
    """Representative (lowest index of its group) per point, and the groups of size > 1."""
    n = len(points)
    rep = np.arange(n)
    if n < 2:
        return rep, []
    pairs = cKDTree(points).query_pairs(tol, output_type="ndarray")
    if len(pairs) == 0:
        return rep, []
    parent = list(range(n))

    def find(a: int) -> int:
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    for a, b in pairs:
        ra, rb = find(int(a)), find(int(b))
        if ra != rb:
            parent[max(ra, rb)] = min(ra, rb)
    rep = np.array([find(i) for i in range(n)])
    groups = [list(np.flatnonzero(rep == r)) for r in np.unique(rep)]
    return rep, [g for g in groups if len(g) > 1]


def _clip_halfplane(verts: np.ndarray, normal: np.ndarray, offset: float) -> np.ndarray:
    """Sutherland-Hodgman: the part of a convex CCW polygon with normal @ q >= offset."""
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


def _to_polygons(cells: _Cells) -> list[Polygon]:
    n = len(cells.start) - 1
    counts = np.diff(cells.start)
    polys: list[Polygon] = [Polygon()] * n
    ok = np.flatnonzero(counts >= 3)
    if len(ok) == 0:
        return polys
    mask = np.repeat(counts >= 3, counts)
    ids = np.repeat(np.arange(n), counts)[mask]
    # shapely closes each ring itself; `indices` must be consecutive integers from 0.
    rings = shapely.linearrings(cells.verts[mask], indices=np.searchsorted(ok, ids))
    for i, poly in zip(ok, shapely.polygons(rings)):
        polys[i] = poly
    return polys


# ------------------------------------------------------------------------------------------ moments
def _exact_moments(cells: _Cells, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Masses, centroids and costs for rho = 1, all cells at once (vertices taken relative to p_i)."""
    n = len(points)
    counts = np.diff(cells.start)
    ids = np.repeat(np.arange(n), counts)
    rel = cells.verts - points[ids]
    nxt = np.arange(len(rel)) + 1
    nxt[cells.start[1:][counts > 0] - 1] = cells.start[:-1][counts > 0]
    x, y = rel[:, 0], rel[:, 1]
    xn, yn = x[nxt], y[nxt]
    c = x * yn - xn * y
    area = 0.5 * np.bincount(ids, c, minlength=n)
    sx = np.bincount(ids, (x + xn) * c, minlength=n) / 6.0
    sy = np.bincount(ids, (y + yn) * c, minlength=n) / 6.0
    polar = np.bincount(ids, (x * x + x * xn + xn * xn + y * y + y * yn + yn * yn) * c, minlength=n) / 12.0
    cent = points.copy()
    pos = area > 0
    cent[pos, 0] += sx[pos] / area[pos]
    cent[pos, 1] += sy[pos] / area[pos]
    return np.maximum(area, 0.0), cent, np.maximum(polar, 0.0)


# 7-point degree-5 rule on the reference triangle (Radon 1948; Stroud T2:5-1): barycentric nodes, weights.
_S15 = np.sqrt(15.0)
_A1, _B1 = (6 - _S15) / 21, (9 + 2 * _S15) / 21
_A2, _B2 = (6 + _S15) / 21, (9 - 2 * _S15) / 21
_GAUSS7_BARY = np.array(
    [[1 / 3, 1 / 3, 1 / 3], [_A1, _A1, _B1], [_A1, _B1, _A1], [_B1, _A1, _A1],
     [_A2, _A2, _B2], [_A2, _B2, _A2], [_B2, _A2, _A2]]
)
_GAUSS7_W = np.array([9 / 40] + [(155 - _S15) / 1200] * 3 + [(155 + _S15) / 1200] * 3)


def _subdivided_rule(s: int) -> tuple[np.ndarray, np.ndarray]:
    """Barycentric nodes (q, 3) and weights (q,) of the 7-point rule on s^2 congruent sub-triangles."""
    corners = []
    for i in range(s):
        for j in range(s - i):
            a, b, c = (i, j), (i + 1, j), (i, j + 1)
            corners.append((a, b, c))
            if j < s - i - 1:
                corners.append(((i + 1, j), (i + 1, j + 1), (i, j + 1)))
    nodes, weights = [], []
    for tri in corners:
        bary = np.array([[u / s, v / s, 1 - (u + v) / s] for u, v in tri])  # (3, 3) sub-triangle corners
        nodes.append(_GAUSS7_BARY @ bary)
        weights.append(_GAUSS7_W / s**2)
    return np.vstack(nodes), np.concatenate(weights)


def _density_moments(
    cells: _Cells, points: np.ndarray, density: Density, subdivisions: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    n = len(points)
    counts = np.diff(cells.start)
    # Fan triangles (v0, v_j, v_{j+1}) for j = 1 .. k-2 of every cell with k >= 3 vertices.
    first = np.repeat(cells.start[:-1], np.maximum(counts - 2, 0))
    local = np.concatenate([np.arange(1, k - 1) for k in counts if k >= 3]) if np.any(counts >= 3) else np.empty(0, int)
    cell_of_tri = np.repeat(np.arange(n), np.maximum(counts - 2, 0))
    if len(first) == 0:
        return np.zeros(n), points.copy(), np.zeros(n)
    a = cells.verts[first] - points[cell_of_tri]
    b = cells.verts[first + local] - points[cell_of_tri]
    c = cells.verts[first + local + 1] - points[cell_of_tri]
    tri_area = 0.5 * ((b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0]))
    bary, w = _subdivided_rule(subdivisions)
    # Quadrature nodes relative to the generator (T, q, 2): relative coordinates avoid cancellation in H.
    rel = bary[None, :, 0, None] * a[:, None, :] + bary[None, :, 1, None] * b[:, None, :] + bary[None, :, 2, None] * c[:, None, :]
    absolute = rel + points[cell_of_tri][:, None, :]
    rho = np.asarray(density(absolute[..., 0], absolute[..., 1]), dtype=float)
    try:
        rho = np.broadcast_to(rho, absolute.shape[:2])
    except ValueError as exc:
        raise ValueError("density: rho(x, y) must return an array of the shape of x") from exc
    if not np.all(np.isfinite(rho)) or np.any(rho < 0):
        raise ValueError("density: rho(x, y) must return finite values >= 0")
    wt = rho * w[None, :] * tri_area[:, None]  # (T, q)
    mass = np.bincount(cell_of_tri, wt.sum(axis=1), minlength=n)
    fx = np.bincount(cell_of_tri, (wt * rel[..., 0]).sum(axis=1), minlength=n)
    fy = np.bincount(cell_of_tri, (wt * rel[..., 1]).sum(axis=1), minlength=n)
    polar = np.bincount(cell_of_tri, (wt * (rel[..., 0] ** 2 + rel[..., 1] ** 2)).sum(axis=1), minlength=n)
    cent = points.copy()
    pos = mass > 0
    cent[pos, 0] += fx[pos] / mass[pos]
    cent[pos, 1] += fy[pos] / mass[pos]
    return mass, cent, polar


def _moments(cells: _Cells, points: np.ndarray, density, subdivisions: int):
    if density is None:
        return _exact_moments(cells, points)
    if isinstance(density, float):
        m, c, h = _exact_moments(cells, points)
        return density * m, c, density * h
    return _density_moments(cells, points, density, subdivisions)


def _check_subdivisions(subdivisions: int) -> int:
    if not isinstance(subdivisions, (int, np.integer)) or isinstance(subdivisions, bool) or subdivisions < 1:
        raise ValueError(f"subdivisions: expected an integer >= 1, got {subdivisions!r}")
    return int(subdivisions)


# ------------------------------------------------------------------------------------------ public API
@dataclass(frozen=True)
class CoverageState:
    """Everything one control tick needs from the tessellation, computed in one pass.

    | field      | shape  | unit  | meaning                                                     |
    |------------|--------|-------|-------------------------------------------------------------|
    | points     | (n, 2) | m     | generators after clamping into the region                   |
    | cells      | n      | -     | shapely Polygons, V_i ∩ Q, in input order (a partition of Q) |
    | masses     | (n,)   | m^2   | M_i = integral of rho over V_i (area for rho = 1)           |
    | centroids  | (n, 2) | m     | c_i (the generator itself for a zero-mass cell)             |
    | cell_costs | (n,)   | m^4   | integral over V_i of ||q - p_i||^2 rho                      |
    | cost       | float  | m^4   | H = sum of cell_costs (paper eq. 1)                          |
    | neighbors  | n sets | -     | Voronoi neighbours (cells sharing an edge of positive length) |
    """

    points: np.ndarray
    cells: list[Polygon]
    masses: np.ndarray
    centroids: np.ndarray
    cell_costs: np.ndarray
    cost: float
    neighbors: list[set[int]]

    @property
    def gradient(self) -> np.ndarray:
        """dH/dp_i = 2 M_i (p_i - c_i), shape (n, 2)."""
        return 2.0 * self.masses[:, None] * (self.points - self.centroids)


def _neighbors(cells: _Cells, n: int, tol: float) -> list[set[int]]:
    out: list[set[int]] = [set() for _ in range(n)]
    for (a, b), length in zip(cells.ridges.tolist(), cells.ridge_lengths.tolist()):
        if a == b:
            continue
        if np.isnan(length):  # a pair involving a split (coincident) cell: measure on the pieces
            va = cells.verts[cells.start[a]:cells.start[a + 1]]
            vb = cells.verts[cells.start[b]:cells.start[b + 1]]
            length = _shared_edge_length(va, vb, tol)
        if length > tol:
            out[a].add(b)
            out[b].add(a)
    return out


def _shared_edge_length(va: np.ndarray, vb: np.ndarray, tol: float) -> float:
    """Length of the common boundary of two convex polygons that do not overlap (0 if they only touch)."""
    if len(va) < 3 or len(vb) < 3:
        return 0.0
    best = 0.0
    for i in range(len(va)):
        p, q = va[i], va[(i + 1) % len(va)]
        e = q - p
        le = float(np.hypot(*e))
        if le <= tol:
            continue
        u = e / le
        nrm = np.array([-u[1], u[0]])
        # Vertices of b on this edge's line, projected onto it.
        on = np.abs((vb - p) @ nrm) <= tol
        if np.count_nonzero(on) < 2:
            continue
        t = (vb[on] - p) @ u
        lo, hi = max(0.0, float(t.min())), min(le, float(t.max()))
        best = max(best, hi - lo)
    return best


def coverage_state(
    points: np.ndarray,
    region: RegionLike,
    density: Density | float | None = None,
    *,
    subdivisions: int = 1,
    with_neighbors: bool = False,
) -> CoverageState:
    """Cells, masses, centroids and cost H of ``points`` in ``region`` with one tessellation.

    Args:
        points: (n, 2) generator positions (m); clamped into the region first.
        region: convex mission space (shapely Polygon, (m, 2) vertices, or a ``ConvexRegion``).
        density: None (rho = 1, exact moments), a number (constant rho) or a vectorized ``rho(x, y)``.
        subdivisions: quadrature refinement for a callable density (each fan triangle -> s^2 triangles).
        with_neighbors: also compute the Voronoi neighbour sets (else ``neighbors`` is a list of empty sets).
    """
    reg = as_region(region)
    pts = reg.clamp(_as_points(points))
    density = _check_density(density)
    subdivisions = _check_subdivisions(subdivisions)
    cells = _tessellate(pts, reg)
    masses, cents, costs = _moments(cells, pts, density, subdivisions)
    nbrs = _neighbors(cells, len(pts), 1e-9 * reg.diameter) if with_neighbors else [set() for _ in pts]
    return CoverageState(
        points=pts,
        cells=_to_polygons(cells),
        masses=masses,
        centroids=cents,
        cell_costs=costs,
        cost=float(np.sum(costs)),
        neighbors=nbrs,
    )


def voronoi_cells(points: np.ndarray, region: RegionLike) -> list[Polygon]:
    """Voronoi cells of ``points`` clipped to the convex ``region``, one per point, in input order.

    The cells partition the region (tie and clamping rules in the module docstring).
    """
    reg = as_region(region)
    return _to_polygons(_tessellate(reg.clamp(_as_points(points)), reg))


def voronoi_neighbors(points: np.ndarray, region: RegionLike) -> list[set[int]]:
    """For each point, the indices of the points whose cells share an edge of positive length with its cell."""
    reg = as_region(region)
    pts = reg.clamp(_as_points(points))
    return _neighbors(_tessellate(pts, reg), len(pts), 1e-9 * reg.diameter)


def cell_moments(
    cells: Sequence[Polygon],
    points: np.ndarray,
    density: Density | float | None = None,
    *,
    subdivisions: int = 1,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Masses (n,), centroids (n, 2) and costs (n,) of given convex cells about their generators.

    Use this when the cells are already known (e.g. a fixed CVT); ``coverage_state`` does it all at once.
    """
    pts = _as_points(points)
    if len(cells) != len(pts):
        raise ValueError(f"cells: expected {len(pts)} cells (one per point), got {len(cells)}")
    vs = []
    for k, cell in enumerate(cells):
        if not isinstance(cell, Polygon):
            raise ValueError(f"cells: item {k} is not a shapely Polygon")
        vs.append(np.empty((0, 2)) if cell.is_empty else np.asarray(shapely.orient_polygons(cell).exterior.coords)[:-1, :2])
    start = np.concatenate([[0], np.cumsum([len(v) for v in vs])])
    packed = _Cells(np.vstack(vs), start, np.empty((0, 2), int), np.empty(0))
    return _moments(packed, pts, _check_density(density), _check_subdivisions(subdivisions))


def centroids(
    points: np.ndarray, region: RegionLike, density: Density | float | None = None, *, subdivisions: int = 1
) -> tuple[np.ndarray, np.ndarray]:
    """Centroids (n, 2) and masses (n,) of the Voronoi cells of ``points``."""
    st = coverage_state(points, region, density, subdivisions=subdivisions)
    return st.centroids, st.masses


def cost(points: np.ndarray, region: RegionLike, density: Density | float | None = None, *, subdivisions: int = 1) -> float:
    """Coverage cost H of paper eq. (1) with f = d^2 (m^4 for rho = 1)."""
    return coverage_state(points, region, density, subdivisions=subdivisions).cost


def lower_bound(region: RegionLike, n: int) -> float:
    """Hexagon-theorem lower bound 5 A^2 / (18 sqrt(3) n) on H for n points (rho = 1).

    Valid (Fejes Tóth; Newman 1982) for convex polygons with at most six sides. It is *not* a bound for
    every convex domain: a disc with n = 1 has H = A^2 / (2 pi) < 5 A^2 / (18 sqrt 3). A bound valid for any
    domain is A^2 / (2 pi n), 0.76 % weaker (algorithms.md §3). Report H / lower_bound.
    """
    if not isinstance(n, (int, np.integer)) or isinstance(n, bool) or n < 1:
        raise ValueError(f"n: expected an integer >= 1, got {n!r}")
    reg = as_region(region)
    return 5.0 * reg.area**2 / (18.0 * np.sqrt(3.0) * int(n))


def coverage_velocity(
    points: np.ndarray,
    centroids: np.ndarray,
    masses: np.ndarray,
    gain: float,
    max_speed: float | np.ndarray,
    *,
    law: str = "gradient",
) -> np.ndarray:
    """Preferred velocities of the coverage control law, norm-clipped at each agent's speed.

    | argument        | unit              | meaning                                                    |
    |-----------------|-------------------|------------------------------------------------------------|
    | points          | m                 | (n, 2) positions p_i                                       |
    | centroids       | m                 | (n, 2) cell centroids c_i                                  |
    | masses          | m^2 (rho = 1)     | (n,) cell masses M_i                                       |
    | gain            | 1/(m^2 s) or 1/s  | k >= 0 (unit depends on ``law``)                           |
    | max_speed       | m/s               | scalar or (n,) speed limits; the result's norm is <= these |
    | law             | -                 | "gradient": paper eq. (2), v = -k dH/dp = 2 k M (c - p);   |
    |                 |                   | "centroid": Cortés et al. 2004, v = k (c - p)              |

    The default is the paper's law. Since M is an area, its k has unit 1/(m^2 s) and the speed scales with
    the cell size: choose k so that 2 k A/n is the wanted rate (1/s) for the deployed team; the saturation
    at ``max_speed`` keeps large early cells from commanding absurd speeds. ``law="centroid"`` gives
    a rate k (1/s) independent of the cell size. Both point along c - p, so both descend H.
    """
    if law not in ("gradient", "centroid"):
        raise ValueError(f"law: expected 'gradient' or 'centroid', got {law!r}")
    p = _as_points(points, "points")
    c = _as_points(centroids, "centroids")
    if c.shape != p.shape:
        raise ValueError(f"centroids: expected shape {p.shape}, got {c.shape}")
    m = np.asarray(masses, dtype=float)
    if m.shape != (len(p),):
        raise ValueError(f"masses: expected shape ({len(p)},), got {m.shape}")
    if not np.all(np.isfinite(m)) or np.any(m < 0):
        raise ValueError("masses: must be finite and >= 0")
    if not np.isfinite(gain) or gain < 0:
        raise ValueError(f"gain: expected a finite number >= 0, got {gain!r}")
    vmax = np.asarray(max_speed, dtype=float)
    if vmax.ndim == 0:
        vmax = np.full(len(p), float(vmax))
    if vmax.shape != (len(p),):
        raise ValueError(f"max_speed: expected a scalar or shape ({len(p)},), got {vmax.shape}")
    if not np.all(np.isfinite(vmax)) or np.any(vmax < 0):
        raise ValueError("max_speed: must be finite and >= 0")
    v = gain * (c - p) if law == "centroid" else 2.0 * gain * m[:, None] * (c - p)
    speed = np.linalg.norm(v, axis=1)
    scale = np.where(speed > vmax, vmax / np.where(speed > 0, speed, 1.0), 1.0)
    return v * scale[:, None]


def lloyd_step(
    points: np.ndarray, region: RegionLike, step: float = 1.0, density: Density | float | None = None
) -> np.ndarray:
    """One (relaxed) Lloyd iteration p <- p + step (c - p).

    ``step`` in (0, 1] never increases H (each cell's cost is convex in its generator, then re-tessellating
    can only lower it); steps in (1, 2) over-relax and carry no such guarantee.
    """
    if not np.isfinite(step) or not 0.0 < step < 2.0:
        raise ValueError(f"step: expected a number in (0, 2), got {step!r}")
    st = coverage_state(points, region, density)
    return st.points + step * (st.centroids - st.points)
