"""Tests for covmj.control.roadmap: Voronoi and Delaunay graphs, shortest paths, clearance."""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from scipy.sparse.csgraph import connected_components
from shapely.geometry import LineString, box

from covmj.control import coverage as cv
from covmj.geometry import convex_polygon
from covmj.control import roadmap as rm

SQUARE = box(0, 0, 1, 1)
ARENA = box(0, 0, 4, 6)  # the push-through mission space (paper Sect. 4.2)


def _crowd() -> np.ndarray:
    """A jittered grid of 'humans' with a column on the straight line x = 2."""
    rng = np.random.default_rng(0)
    grid = np.array([(x, y) for x in (0.4, 1.2, 2.0, 2.8, 3.6) for y in (1.0, 2.0, 3.0, 4.0, 5.0)])
    return grid + rng.uniform(-0.1, 0.1, grid.shape)


def test_voronoi_graph_is_the_union_of_cell_boundaries():
    pts = np.random.default_rng(1).random((15, 2))
    g = rm.voronoi_graph(pts, SQUARE)
    cells = cv.voronoi_cells(pts, SQUARE)
    # Interior edges are shared by two cells, border edges belong to one: total = (sum perimeters + border)/2.
    expected = (sum(c.length for c in cells) + SQUARE.length) / 2
    assert g.lengths.sum() == pytest.approx(expected, rel=1e-9)
    assert shapely.union_all([LineString(g.nodes[e]) for e in g.edges]).length == pytest.approx(expected, rel=1e-9)
    for corner in [(0, 0), (1, 0), (1, 1), (0, 1)]:
        assert np.min(np.linalg.norm(g.nodes - corner, axis=1)) < 1e-12
    assert connected_components(g.adjacency(), directed=False)[0] == 1
    assert len({tuple(e) for e in g.edges}) == len(g.edges) and np.all(g.edges[:, 0] < g.edges[:, 1])
    # Interior Voronoi vertices are equidistant from at least three generators.
    d = np.sort(np.linalg.norm(g.nodes[:, None] - pts[None], axis=2), axis=1)
    on_border = np.any(convex_polygon(SQUARE).signed_distances(g.nodes) < 1e-9, axis=1)
    assert np.all(np.abs(d[~on_border, 2] - d[~on_border, 0]) < 1e-9)


def test_delaunay_graph_links_voronoi_neighbours():
    grid = np.array([(x, y) for x in (0.25, 0.75) for y in (0.25, 0.75)])
    g = rm.delaunay_graph(grid, SQUARE)
    assert {tuple(e) for e in g.edges} == {(0, 1), (0, 2), (1, 3), (2, 3)}  # no diagonals: they touch in a point
    np.testing.assert_allclose(g.lengths, 0.5)
    pts = np.random.default_rng(2).random((20, 2))
    g = rm.delaunay_graph(pts, SQUARE)
    nb = cv.voronoi_neighbors(pts, SQUARE)
    assert {tuple(e) for e in g.edges} == {(i, j) for i in range(20) for j in nb[i] if i < j}


def test_shortest_path_hand_checked():
    g = rm.voronoi_graph(np.array([[0.25, 0.5], [0.75, 0.5]]), SQUARE)  # two rectangles split at x = 0.5
    path = rm.shortest_path(g, np.array([0.1, 0.1]), np.array([0.9, 0.8]))
    # Via (0.5, 0): 0.412 + 0.894 = 1.306 beats via (0.5, 1): 0.985 + 0.447 = 1.432.
    np.testing.assert_allclose(path, [[0.1, 0.1], [0.5, 0.0], [0.9, 0.8]], atol=1e-12)


def test_shortest_path_follows_graph_edges():
    pts = _crowd()
    g = rm.voronoi_graph(pts, ARENA)
    start, goal = np.array([2.0, 0.0]), np.array([2.0, 6.0])
    path = rm.shortest_path(g, start, goal)
    np.testing.assert_allclose(path[0], start)
    np.testing.assert_allclose(path[-1], goal)
    edges = {tuple(e) for e in g.edges}
    idx = [int(np.argmin(np.linalg.norm(g.nodes - q, axis=1))) for q in path[1:-1]]
    for a, b in zip(idx[:-1], idx[1:]):
        assert (min(a, b), max(a, b)) in edges
    assert ARENA.buffer(1e-9).covers(LineString(path))
    length = np.sum(np.linalg.norm(np.diff(path, axis=0), axis=1))
    assert length >= 6.0


def test_voronoi_path_keeps_clearance_from_the_crowd():
    pts = _crowd()
    g = rm.voronoi_graph(pts, ARENA)
    start, goal = np.array([2.0, 0.0]), np.array([2.0, 6.0])
    straight = rm.polyline_clearance(np.vstack([start, goal]), pts)
    need = 0.3  # e.g. robot radius + human radius + margin
    assert straight < need  # the straight line walks into the column at x = 2
    path = rm.shortest_path(g, start, goal, min_clearance=need)
    assert rm.polyline_clearance(path, pts) >= need
    assert rm.polyline_clearance(path, pts) > straight
    with pytest.raises(ValueError, match="^goal:"):
        rm.shortest_path(g, start, goal, min_clearance=2.0)  # nobody fits through


def test_delaunay_path_hops_between_neighbours():
    pts = np.random.default_rng(4).random((25, 2))
    g = rm.delaunay_graph(pts, SQUARE)
    path = rm.shortest_path(g, pts[0] + 1e-3, pts[7] - 1e-3)
    nodes = path[1:-1]
    ids = [int(np.argmin(np.linalg.norm(pts - q, axis=1))) for q in nodes]
    assert ids[0] == int(np.argmin(np.linalg.norm(pts - (pts[0] + 1e-3), axis=1)))
    nb = cv.voronoi_neighbors(pts, SQUARE)
    for a, b in zip(ids[:-1], ids[1:]):
        assert b in nb[a]


def test_polyline_clearance_matches_dense_sampling():
    rng = np.random.default_rng(5)
    path = rng.random((6, 2))
    pts = rng.random((30, 2))
    t = np.linspace(0, 1, 4001)[:, None]
    dense = np.vstack([a + t * (b - a) for a, b in zip(path[:-1], path[1:])])
    ref = np.min(np.linalg.norm(dense[:, None] - pts[None], axis=2))
    assert rm.polyline_clearance(path, pts) == pytest.approx(ref, abs=5e-4)
    assert rm.polyline_clearance(path, pts) <= ref + 1e-15
    assert rm.polyline_clearance(path[:1], pts) == pytest.approx(np.min(np.linalg.norm(pts - path[0], axis=1)))


def test_validation():
    g = rm.voronoi_graph(np.array([[0.3, 0.3], [0.7, 0.6]]), SQUARE)
    with pytest.raises(ValueError, match="^start:"):
        rm.shortest_path(g, np.array([np.nan, 0.0]), np.array([0.5, 0.5]))
    with pytest.raises(ValueError, match="^goal:"):
        rm.shortest_path(g, np.array([0.1, 0.0]), np.zeros(3))
    with pytest.raises(ValueError, match="^min_clearance:"):
        rm.shortest_path(g, np.array([0.1, 0.0]), np.array([0.5, 0.5]), min_clearance=-1.0)
    d = rm.delaunay_graph(np.array([[0.3, 0.3], [0.7, 0.6]]), SQUARE)
    with pytest.raises(ValueError, match="^min_clearance:"):
        rm.shortest_path(d, np.array([0.1, 0.0]), np.array([0.5, 0.5]), min_clearance=0.1)
    with pytest.raises(ValueError, match="^path:"):
        rm.polyline_clearance(np.zeros((0, 2)), np.zeros((1, 2)))
    with pytest.raises(ValueError, match="^region:"):
        rm.voronoi_graph(np.array([[0.3, 0.3]]), box(0, 0, 1, 1).union(box(1, 0, 2, 0.2)))
