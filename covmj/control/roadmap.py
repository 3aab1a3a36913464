"""Roadmaps from a Voronoi tessellation: the Voronoi graph, the Delaunay graph, shortest paths on them.

The paper (Sect. 2.2, 4.2) uses the CVT's two graphs as roadmaps: the Voronoi graph (the cells' edges,
here with the region's border edges so a path can start and end on the border) keeps maximum clearance
from the generators (deployed robots or humans), and the Delaunay graph links generators whose cells are
neighbours. ``shortest_path`` connects start and goal to a graph and runs Dijkstra
(``scipy.sparse.csgraph``). Docs: docs/algorithms.md "Roadmap". Physics-free.

| argument      | unit | meaning                                                       |
|---------------|------|---------------------------------------------------------------|
| points        | m    | (n, 2) generators                                             |
| region        | m    | convex mission space (``geometry.ConvexPolygon`` or vertices) |
| start, goal   | m    | (2,) end points of a path                                     |
| min_clearance | m    | smallest distance a path's edges keep from the sites          |
"""


from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import shapely
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra
from scipy.spatial import cKDTree

from covmj.control.coverage import coverage_state
from covmj.geometry import PolygonLike, convex_polygon

__all__ = ["Graph", "voronoi_graph", "delaunay_graph", "shortest_path", "polyline_clearance"]


@dataclass(frozen=True, eq=False)
class Graph:
    """An undirected geometric graph.

    | field   | shape  | unit | meaning                                                              |
    |---------|--------|------|----------------------------------------------------------------------|
    | nodes   | (k, 2) | m    | node positions                                                       |
    | edges   | (e, 2) | -    | node index pairs, i < j, no duplicates                               |
    | lengths | (e,)   | m    | Euclidean edge lengths                                               |
    | faces   | list   | -    | Voronoi graph only: per cell, the node indices of its boundary (CCW) |
    | sites   | (n, 2) | m    | Voronoi graph only: the generators (the obstacles clearance is from) |
    """

    nodes: np.ndarray
    edges: np.ndarray
    lengths: np.ndarray
    faces: list[np.ndarray] = field(default_factory=list)
    sites: np.ndarray | None = None

    def adjacency(self) -> csr_matrix:
        """Symmetric (k, k) sparse matrix of edge lengths."""
        k = len(self.nodes)
        i, j = self.edges[:, 0], self.edges[:, 1]
        return csr_matrix(
            (np.concatenate([self.lengths, self.lengths]), (np.concatenate([i, j]), np.concatenate([j, i]))),
            shape=(k, k),
        )


def voronoi_graph(points: np.ndarray, region: PolygonLike) -> Graph:
    """The Voronoi graph of ``points`` in the convex ``region``: every cell edge, border edges included.

    Cell vertices closer than ``1e-9 * diam(region)`` are merged into one node.
    """
    reg = convex_polygon(region, "region")
    st = coverage_state(points, reg)
    cells = st.cells
    coords, owner = shapely.get_coordinates(cells, return_index=True)
    # Each ring is closed (last = first); drop the closing coordinate and remember each cell's run.
    keep = np.ones(len(coords), dtype=bool)
    last = np.flatnonzero(np.diff(np.append(owner, -1)) != 0)
    keep[last] = False
    coords, owner = coords[keep], owner[keep]
    node_of, nodes = _merge_close(coords, 1e-9 * reg.diameter)
    faces = [node_of[owner == i] for i in range(len(cells))]
    pairs = set()
    for face in faces:
        for a, b in zip(face, np.roll(face, -1)):
            if a != b:
                pairs.add((min(int(a), int(b)), max(int(a), int(b))))
    edges = np.array(sorted(pairs), dtype=int).reshape(-1, 2)
    lengths = np.linalg.norm(nodes[edges[:, 0]] - nodes[edges[:, 1]], axis=1)
    return Graph(nodes=nodes, edges=edges, lengths=lengths, faces=faces, sites=st.points.copy())


def delaunay_graph(points: np.ndarray, region: PolygonLike) -> Graph:
    """The Delaunay graph of ``points``: generators joined when their cells share an edge of positive length.

    Nodes are the generators after clamping into the region (``coverage_state``'s rule).
    """
    st = coverage_state(points, convex_polygon(region, "region"), with_neighbors=True)
    pairs = sorted({(min(i, j), max(i, j)) for i, nb in enumerate(st.neighbors) for j in nb})
    edges = np.array(pairs, dtype=int).reshape(-1, 2)
    lengths = np.linalg.norm(st.points[edges[:, 0]] - st.points[edges[:, 1]], axis=1)
    return Graph(nodes=st.points.copy(), edges=edges, lengths=lengths)


def _merge_close(coords: np.ndarray, tol: float) -> tuple[np.ndarray, np.ndarray]:
    """Node index per coordinate and the node positions (first occurrence wins)."""
    n = len(coords)
    parent = np.arange(n)
    for a, b in cKDTree(coords).query_pairs(tol, output_type="ndarray"):
        ra, rb = a, b
        while parent[ra] != ra:
            ra = parent[ra]
        while parent[rb] != rb:
            rb = parent[rb]
        if ra != rb:
            parent[max(ra, rb)] = min(ra, rb)
    root = parent.copy()
    for i in range(n):  # full path compression
        r = i
        while root[r] != r:
            r = root[r]
        root[i] = r
    uniq, node_of = np.unique(root, return_inverse=True)
    return node_of, coords[uniq]


def _attach(graph: Graph, q: np.ndarray) -> np.ndarray:
    """Nodes that ``q`` connects to: all nodes of the Voronoi cell containing it, else the nearest node."""
    if graph.faces:
        best, best_d = None, np.inf
        for face in graph.faces:
            if len(face) < 3:
                continue
            d = shapely.distance(shapely.Polygon(graph.nodes[face]), shapely.Point(q))
            if d < best_d:
                best, best_d = face, d
                if d == 0.0:
                    break
        if best is not None:
            return np.unique(best)  # the cell is convex, so q sees every vertex of it
    return np.array([int(np.argmin(np.linalg.norm(graph.nodes - q, axis=1)))])


def shortest_path(graph: Graph, start: np.ndarray, goal: np.ndarray, *, min_clearance: float = 0.0) -> np.ndarray:
    """Shortest polyline from ``start`` to ``goal`` through ``graph``, both ends included, shape (m, 2).

    Start and goal are joined to every vertex of the Voronoi cell that contains them (a Voronoi graph:
    the cells are convex, so every vertex is visible) or to their nearest node (any other graph, e.g.
    the Delaunay graph, where the nearest generator is the one whose cell contains the point).

    ``min_clearance`` (m; Voronoi graph only, it needs ``graph.sites``) drops every edge and link that
    passes closer than that to a site, so the result is the shortest path keeping that clearance, e.g.
    the robot's radius plus a human's. The shortest path alone does not maximise clearance: it may run
    along the border or cut past a generator near its start. Raises ValueError if the goal cannot be
    reached.
    """
    s = _as_xy(start, "start")
    g = _as_xy(goal, "goal")
    if len(graph.nodes) == 0:
        raise ValueError("graph: has no nodes")
    if not np.isfinite(min_clearance) or min_clearance < 0:
        raise ValueError(f"min_clearance: expected a finite number >= 0, got {min_clearance!r}")
    if min_clearance > 0 and graph.sites is None:
        raise ValueError("min_clearance: needs a graph with sites (a Voronoi graph)")
    k = len(graph.nodes)
    s_nb, g_nb = _attach(graph, s), _attach(graph, g)
    # Undirected edge list: the graph's edges, start (node k) and goal (node k + 1) links.
    i = np.concatenate([graph.edges[:, 0], np.full(len(s_nb), k), np.full(len(g_nb), k + 1)])
    j = np.concatenate([graph.edges[:, 1], s_nb, g_nb])
    # A tiny floor keeps zero-length links (start on a node) as edges: csgraph drops explicit zeros.
    xy = np.vstack([graph.nodes, s, g])
    w = np.maximum(np.linalg.norm(xy[i] - xy[j], axis=1), 1e-15)
    if min_clearance > 0:
        ok = _segment_clearance(xy[i], xy[j], graph.sites) >= min_clearance
        i, j, w = i[ok], j[ok], w[ok]
    adj = csr_matrix((np.concatenate([w, w]), (np.concatenate([i, j]), np.concatenate([j, i]))), shape=(k + 2, k + 2))
    dist, pred = dijkstra(adj, directed=True, indices=k, return_predecessors=True)
    if not np.isfinite(dist[k + 1]):
        raise ValueError("goal: not reachable from start on this graph")
    order = [k + 1]
    while order[-1] != k:
        order.append(int(pred[order[-1]]))
    order.reverse()
    pts = np.vstack([s, graph.nodes[order[1:-1]], g]) if len(order) > 2 else np.vstack([s, g])
    return pts


def polyline_clearance(path: np.ndarray, points: np.ndarray) -> float:
    """Smallest distance (m) from any segment of the polyline ``path`` (m, 2) to any of ``points`` (n, 2)."""
    p = np.asarray(path, dtype=float)
    q = np.asarray(points, dtype=float)
    if p.ndim != 2 or p.shape[1] != 2 or len(p) < 1 or not np.all(np.isfinite(p)):
        raise ValueError(f"path: expected a finite (m, 2) array with m >= 1, got shape {p.shape}")
    if q.ndim != 2 or q.shape[1] != 2 or len(q) < 1 or not np.all(np.isfinite(q)):
        raise ValueError(f"points: expected a finite (n, 2) array with n >= 1, got shape {q.shape}")
    if len(p) == 1:
        return float(np.min(np.linalg.norm(q - p[0], axis=1)))
    return float(np.min(_segment_clearance(p[:-1], p[1:], q)))


def _segment_clearance(a: np.ndarray, b: np.ndarray, q: np.ndarray) -> np.ndarray:
    """(s,) distance of each segment a[k]-b[k] to the nearest of the points q."""
    a, b = a[:, None, :], b[:, None, :]
    ab = b - a
    denom = np.sum(ab * ab, axis=2)
    t = np.clip(np.sum((q[None] - a) * ab, axis=2) / np.where(denom > 0, denom, 1.0), 0.0, 1.0)
    foot = a + t[..., None] * ab
    return np.sqrt(np.min(np.sum((foot - q[None]) ** 2, axis=2), axis=1))


def _as_xy(q: np.ndarray, name: str) -> np.ndarray:
    arr = np.asarray(q, dtype=float)
    if arr.shape != (2,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: expected a finite (2,) point, got {arr!r}")
    return arr
