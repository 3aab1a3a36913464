"""Voronoi cells of generators in a convex mission space, their moments and neighbours.

The cells V_i ∩ Q come from one ``scipy.spatial.Voronoi`` call on the generators and their mirror images
across Q's edge lines (the *mirror trick*, docs/algorithms.md "Voronoi cells"); outside points are clamped
into Q, generators on the border are pulled 1e-6 diam(Q) inside for the tessellation only, and
coincident generators split their shared cell into equal sectors, so the cells always partition Q.
Moments are exact for rho = 1 and a subdivided 7-point degree-5 Gauss rule for a callable density
(exact for a polynomial rho of degree <= 3). Physics-free: numpy, scipy and shapely only.

| argument     | unit | meaning                                                                     |
|--------------|------|-----------------------------------------------------------------------------|
| points       | m    | (n, 2) generators                                                           |
| region       | m    | convex mission space: a ``geometry.ConvexPolygon``, shapely Polygon or vertices |
| density      | -    | None (rho = 1), a number >= 0, or a vectorized ``rho(x, y)`` >= 0           |
| subdivisions | -    | each fan triangle of a cell -> subdivisions² triangles for a callable density |
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from itertools import chain
from typing import Callable, Sequence

import numpy as np
import shapely
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import Delaunay, QhullError, Voronoi, cKDTree
from shapely.geometry import Polygon

from covmj.control.clipped_cells import clip_cells, exact_moments, plain_cells
from covmj.geometry import ConvexPolygon, PolygonLike, clip_halfplane, convex_polygon

Density = Callable[[np.ndarray, np.ndarray], np.ndarray]

# Relative tolerances (times the region's diameter); see the module docstring.
_BORDER_PULL = 1e-6
_COINCIDENT = 1e-9

__all__ = ["Density", "cell_moments", "voronoi_cells", "voronoi_neighbors"]


# ----------------------------------------------------------------------------------- validation helpers
def as_points(points: np.ndarray | Sequence[Sequence[float]], name: str = "points") -> np.ndarray:
    """Validate (n >= 1, 2) finite points; the one check of generator arrays for this package."""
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


def check_density(density: Density | float | None) -> Density | float | None:
    if density is None or callable(density):
        return density
    if isinstance(density, (int, float)) and np.isfinite(density) and density >= 0:
        return float(density)
    raise ValueError("density: expected None, a non-negative number or a callable rho(x, y)")


def check_subdivisions(subdivisions: int) -> int:
    if not isinstance(subdivisions, (int, np.integer)) or isinstance(subdivisions, bool) or subdivisions < 1:
        raise ValueError(f"subdivisions: expected an integer >= 1, got {subdivisions!r}")
    return int(subdivisions)


# ------------------------------------------------------------------------------------- tessellation
@dataclass(frozen=True)
class Cells:
    """Cells as ragged arrays: cell i has CCW vertices ``verts[start[i]:start[i + 1]]``."""

    verts: np.ndarray  # (K, 2)
    start: np.ndarray  # (n + 1,)
    ridges: np.ndarray  # (r, 2) candidate neighbour pairs (input indices)
    ridge_lengths: np.ndarray  # (r,) shared-edge length, NaN where it must be measured on the cells


def tessellate(points: np.ndarray, reg: ConvexPolygon, ridges: bool = True) -> Cells:
    """Cells of the (already clamped) points, in input order.

    ``ridges=False``: the caller needs no neighbour pairs (moments only), so the cells come from half-plane
    clipping (``covmj.control.clipped_cells``; 10-30x faster than the mirror trick), ``ridges`` empty.
    """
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
        clipped = None if ridges else _clipped_voronoi(sites, reg)
        if clipped is None:
            verts, ustart, local_ridges, lengths = _cells_and_ridges(sites, reg)
            ridges = uniq[local_ridges]
        else:
            (verts, ustart), ridges, lengths = clipped, np.empty((0, 2), dtype=int), np.empty(0)
    if len(groups) == 0:
        return Cells(verts, ustart, ridges, lengths)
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
                    piece = clip_halfplane(piece, normal, float(normal @ p))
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
    return Cells(verts, start, ridges, lengths)


_ALL_PAIRS = 32  # up to this many sites, each cell is clipped by all the others (u² clips of a few vertices)


def _cells_and_ridges(sites: np.ndarray, reg: ConvexPolygon) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Cells of distinct interior sites with their ridges: the mirror trick, unless qhull is at its precision.

    Sites ~1e-8 apart along a line (clamped onto one edge, then pulled in) can get one cell between two of
    them (the cells then add up to more than the region), and mirrors across nearly parallel edges can leave a
    cell unbounded. Half-plane clipping is exact there; the pairs whose cells' boxes touch become ridges with
    NaN lengths, which ``neighbor_sets`` measures on the cells.
    """
    mirrored = _mirror_voronoi(sites, reg)
    if mirrored is not None:
        masses = _exact_moments(Cells(*mirrored), sites)[0]
        if abs(masses.sum() - reg.area) <= 1e-9 * reg.area:
            return mirrored
    exact = _clipped_voronoi(sites, reg)
    if exact is None:
        if mirrored is None:
            raise RuntimeError("voronoi: qhull returned an unbounded cell for an interior generator")
        return mirrored
    verts, start = exact
    tol = 1e-9 * reg.diameter
    lo = np.minimum.reduceat(verts, start[:-1]) - tol  # each cell's bounding box
    hi = np.maximum.reduceat(verts, start[:-1]) + tol
    meet = np.all((lo[:, None, :] <= hi[None, :, :]) & (lo[None, :, :] <= hi[:, None, :]), axis=2)
    pairs = np.argwhere(np.triu(meet, 1))
    return verts, start, pairs, np.full(len(pairs), np.nan)


@lru_cache(maxsize=64)
def _all_pairs(u: int) -> tuple[np.ndarray, np.ndarray]:
    """CSR neighbour lists in which every one of u sites neighbours every other."""
    others = np.array([j for i in range(u) for j in range(u) if j != i], dtype=np.int32)
    return np.arange(0, u * (u - 1) + 1, u - 1, dtype=np.int32), others


def _clipped_voronoi(sites: np.ndarray, reg: ConvexPolygon) -> tuple[np.ndarray, np.ndarray] | None:
    """Cells of distinct interior sites by clipping with Delaunay neighbours (ragged verts, start), or None
    when qhull cannot triangulate them (collinear sites): the mirror trick handles those."""
    u = len(sites)
    if u <= _ALL_PAIRS:  # clipping by every other site is cheaper than triangulating (and needs no qhull)
        indptr, indices = _all_pairs(u)
    else:
        try:
            indptr, indices = Delaunay(sites).vertex_neighbor_vertices
        except QhullError:
            return None
    verts, counts = clip_cells(sites, reg.vertices, indptr, indices)
    if np.any(counts < 3):  # rounding emptied a cell (not seen in practice): let qhull decide
        return None
    return verts, np.concatenate([[0], np.cumsum(counts)])


def plain_moments(points: np.ndarray, reg: ConvexPolygon) -> tuple[Cells, np.ndarray, np.ndarray, np.ndarray] | None:
    """Cells, masses, centroids and costs (rho = 1) of validated points in one compiled call, or None.

    The common case of ``tessellate(reg.clamp(points), reg, ridges=False)`` and ``moments(..., None, 1)``:
    at most ``_ALL_PAIRS`` points, all clearly inside (clamping and ``_pull_inside`` would not move them)
    and clearly apart (``_coincident_groups`` would find no group). "Clearly": a margin of 1e-9 of the
    region's scale over those tests' thresholds, far above the rounding in which this call's distances
    can differ from numpy's (a matmul and an einsum there). None sends the caller down the general path,
    whose results these are to the bit (tests/control/test_voronoi.py).
    """
    u = len(points)
    if not 2 <= u <= _ALL_PAIRS:
        return None
    margin = 1e-9 * (reg.diameter + float(np.abs(reg.offsets).max()))
    apart = 1.01 * _COINCIDENT * reg.diameter
    indptr, indices = _all_pairs(u)
    ok, verts, start, masses, cents, costs = plain_cells(np.ascontiguousarray(points), reg.vertices, reg.normals,
                                                         reg.offsets, _BORDER_PULL * reg.diameter + margin,
                                                         apart * apart * (1.0 + 1e-6) + margin * margin,
                                                         indptr, indices)
    if not ok:
        return None
    return Cells(verts, start, np.empty((0, 2), dtype=int), np.empty(0)), masses, cents, costs


def _mirror_voronoi(sites: np.ndarray, reg: ConvexPolygon) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                                    np.ndarray] | None:
    """Cells V_i ∩ Q of distinct interior sites by the mirror trick, as ragged arrays, plus ridges; None when
    qhull leaves a cell unbounded even with every mirror (the caller clips half-planes instead).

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
    else:  # qhull precision failure with every mirror present (e.g. nearly parallel edges)
        return None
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


def _pull_inside(points: np.ndarray, reg: ConvexPolygon) -> np.ndarray:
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
    if n <= 64:  # small teams: all pairs in numpy beat building a kd-tree; only a near pair goes on to it
        diff = points[:, None, :] - points[None, :, :]
        d2 = np.einsum("ijk,ijk->ij", diff, diff)
        np.fill_diagonal(d2, np.inf)
        if d2.min() > (1.01 * tol) ** 2:
            return rep, []
    pairs = cKDTree(points).query_pairs(tol, output_type="ndarray")
    if len(pairs) == 0:
        return rep, []
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    _, label = connected_components(graph, directed=False)
    # Components are labelled in order of their lowest member, so the first index of each label is its rep.
    first = np.full(label.max() + 1, n)
    np.minimum.at(first, label, np.arange(n))
    rep = first[label]
    groups = [list(np.flatnonzero(rep == r)) for r in np.unique(rep)]
    return rep, [g for g in groups if len(g) > 1]


def cell_polygons(cells: Cells) -> list[Polygon]:
    """The cells as shapely Polygons (empty ones for cells of fewer than three vertices)."""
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
def _exact_moments(cells: Cells, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Masses, centroids and costs for rho = 1, all cells at once (vertices taken relative to p_i).

    Compiled (``clipped_cells.exact_moments``): the numpy version's arithmetic in the same order.
    """
    return exact_moments(np.ascontiguousarray(cells.verts, dtype=float), np.ascontiguousarray(cells.start),
                         np.ascontiguousarray(points, dtype=float))


def _exact_moments_numpy(cells: Cells, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The reference of ``_exact_moments`` (tests compare the two bit for bit)."""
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
    cells: Cells, points: np.ndarray, density: Density, subdivisions: int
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


def moments(cells: Cells, points: np.ndarray, density: Density | float | None,
            subdivisions: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Masses, centroids and costs about the generators of every cell (density as ``check_density`` left it)."""
    if density is None:
        return _exact_moments(cells, points)
    if isinstance(density, float):
        m, c, h = _exact_moments(cells, points)
        return density * m, c, density * h
    return _density_moments(cells, points, density, subdivisions)


def neighbor_sets(cells: Cells, n: int, tol: float) -> list[set[int]]:
    """Per cell, the cells sharing an edge longer than ``tol`` with it."""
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


def voronoi_cells(points: np.ndarray, region: PolygonLike) -> list[Polygon]:
    """Voronoi cells of ``points`` clipped to the convex ``region``, one per point, in input order.

    The cells partition the region (tie and clamping rules in the module docstring).
    """
    reg = convex_polygon(region, "region")
    return cell_polygons(tessellate(reg.clamp(as_points(points)), reg))


def voronoi_neighbors(points: np.ndarray, region: PolygonLike) -> list[set[int]]:
    """For each point, the indices of the points whose cells share an edge of positive length with its cell."""
    reg = convex_polygon(region, "region")
    pts = reg.clamp(as_points(points))
    return neighbor_sets(tessellate(pts, reg), len(pts), 1e-9 * reg.diameter)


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
    pts = as_points(points)
    if len(cells) != len(pts):
        raise ValueError(f"cells: expected {len(pts)} cells (one per point), got {len(cells)}")
    vs = []
    for k, cell in enumerate(cells):
        if not isinstance(cell, Polygon):
            raise ValueError(f"cells: item {k} is not a shapely Polygon")
        vs.append(np.empty((0, 2)) if cell.is_empty else np.asarray(shapely.orient_polygons(cell).exterior.coords)[:-1, :2])
    start = np.concatenate([[0], np.cumsum([len(v) for v in vs])])
    packed = Cells(np.vstack(vs), start, np.empty((0, 2), int), np.empty(0))
    return moments(packed, pts, check_density(density), check_subdivisions(subdivisions))


