"""Voronoi cells by half-plane clipping (numba): the region cut by the bisectors of each site's neighbours.

For distinct sites strictly inside a convex region Q, V_i ∩ Q is Q clipped by the half-planes
{q : (q − p_i)·(p_j − p_i) ≤ |p_j − p_i|²/2} of the sites j adjacent to i in the Delaunay triangulation
(a Voronoi cell's edges are bisectors with its Delaunay neighbours, so no other site can cut it).

Against the mirror trick + qhull Voronoi (``covmj.control.voronoi``), this runs qhull on the n sites
alone (no n (m + 1) mirror sites, no unbounded regions to repair) and does about six clips of a polygon
of a few vertices per cell in compiled code: 1000 cells in about 3 ms instead of 18. It gives no ridge
lengths, so the mirror trick stays the path for ``voronoi_neighbors``. Physics-free: numpy and numba.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["clip_cells"]


@njit(cache=True)
def _clip(xs, ys, k, nx, ny, off, ox, oy):
    """Clip the CCW polygon (xs[:k], ys[:k]) to nx x + ny y <= off into (ox, oy); return its size (0: empty)."""
    out = 0
    for a in range(k):
        b = a + 1 if a + 1 < k else 0
        sa = nx * xs[a] + ny * ys[a] - off
        sb = nx * xs[b] + ny * ys[b] - off
        if sa <= 0.0:
            ox[out] = xs[a]
            oy[out] = ys[a]
            out += 1
        if (sa <= 0.0) != (sb <= 0.0):
            t = sa / (sa - sb)
            if 0.0 < t < 1.0:  # t = 0 or 1 would repeat a kept vertex
                ox[out] = xs[a] + t * (xs[b] - xs[a])
                oy[out] = ys[a] + t * (ys[b] - ys[a])
                out += 1
    return out if out >= 3 else 0


@njit(cache=True)
def clip_cells(sites, region, indptr, indices):
    """Cells of ``sites`` (u, 2) in the CCW convex ``region`` (m, 2); site i's neighbours are
    ``indices[indptr[i]:indptr[i + 1]]`` (scipy's ``Delaunay.vertex_neighbor_vertices``).

    Returns (verts (K, 2), counts (u,)): cell i is the next ``counts[i]`` vertices, CCW.
    """
    u = sites.shape[0]
    m = region.shape[0]
    size = m + 2 * (indptr[u] - indptr[0]) // max(u, 1) + 64  # a cell has at most m + (its neighbours) vertices
    counts = np.zeros(u, dtype=np.int64)
    out = np.empty((u * 8 + 16, 2))
    used = 0
    for i in range(u):
        deg = indptr[i + 1] - indptr[i]
        cap = m + deg + 2
        if cap < size:
            cap = size
        xs = np.empty(cap)
        ys = np.empty(cap)
        bx = np.empty(cap)
        by = np.empty(cap)
        px, py = sites[i, 0], sites[i, 1]
        k = m
        for v in range(m):
            xs[v] = region[v, 0]
            ys[v] = region[v, 1]
        for t in range(indptr[i], indptr[i + 1]):
            j = indices[t]
            nx, ny = sites[j, 0] - px, sites[j, 1] - py
            off = nx * px + ny * py + 0.5 * (nx * nx + ny * ny)
            k = _clip(xs, ys, k, nx, ny, off, bx, by)
            if k == 0:
                break
            for v in range(k):
                xs[v] = bx[v]
                ys[v] = by[v]
        if used + k > out.shape[0]:
            grown = np.empty((2 * out.shape[0] + k, 2))
            grown[:used] = out[:used]
            out = grown
        for v in range(k):
            out[used + v, 0] = xs[v]
            out[used + v, 1] = ys[v]
        used += k
        counts[i] = k
    return out[:used], counts


@njit(cache=True)
def exact_moments(verts, start, points):
    """Masses, centroids and polar moments about the generators of CCW cells (rho = 1), per cell.

    The arithmetic of ``covmj.control.voronoi``'s numpy version term by term, summed vertex by vertex in
    the same order (as ``np.bincount`` does), so the results are the same to the last bit.
    """
    n = points.shape[0]
    area = np.zeros(n)
    cent = points.copy()
    polar = np.zeros(n)
    for i in range(n):
        a, b = start[i], start[i + 1]
        px, py = points[i, 0], points[i, 1]
        sc = 0.0
        sx = 0.0
        sy = 0.0
        sp = 0.0
        for v in range(a, b):
            w = v + 1 if v + 1 < b else a
            x = verts[v, 0] - px
            y = verts[v, 1] - py
            xn = verts[w, 0] - px
            yn = verts[w, 1] - py
            c = x * yn - xn * y
            sc += c
            sx += (x + xn) * c
            sy += (y + yn) * c
            sp += (x * x + x * xn + xn * xn + y * y + y * yn + yn * yn) * c
        ar = 0.5 * sc
        if ar > 0:
            cent[i, 0] += (sx / 6.0) / ar
            cent[i, 1] += (sy / 6.0) / ar
        area[i] = ar if ar >= 0.0 else 0.0
        pm = sp / 12.0
        polar[i] = pm if pm >= 0.0 else 0.0
    return area, cent, polar


@njit(cache=True)
def plain_cells(points, region, normals, offsets, clear, apart_sq, indptr, indices):
    """Cells and moments (rho = 1) of points that need none of the tessellation's special cases, in one call.

    Returns (ok, verts, start, masses, centroids, costs). ``ok`` is False, and nothing else is computed, unless
    every point is more than ``clear`` inside every edge line (``offsets`` - ``normals`` · p; no clamping, no
    pull from the border), every pair is more than √``apart_sq`` apart (no coincident generators) and every
    cell keeps three vertices. The caller chooses ``clear`` and ``apart_sq`` with a margin over its own tests'
    thresholds, so that where ``ok`` is True those tests would have found nothing either; the cells
    (``clip_cells``) and moments (``exact_moments``) are then the ones the general path computes.
    """
    n = points.shape[0]
    no = (False, np.empty((0, 2)), np.empty(0, dtype=np.int64), np.empty(0), np.empty((0, 2)), np.empty(0))
    for i in range(n):
        for e in range(normals.shape[0]):
            if points[i, 0] * normals[e, 0] + points[i, 1] * normals[e, 1] - offsets[e] <= clear:
                return no
    for i in range(n):
        for j in range(i + 1, n):
            dx = points[i, 0] - points[j, 0]
            dy = points[i, 1] - points[j, 1]
            if dx * dx + dy * dy <= apart_sq:
                return no
    verts, counts = clip_cells(points, region, indptr, indices)
    start = np.zeros(n + 1, dtype=np.int64)
    for i in range(n):
        if counts[i] < 3:
            return no
        start[i + 1] = start[i] + counts[i]
    masses, centroids, costs = exact_moments(verts, start, points)
    return True, verts, start, masses, centroids, costs
