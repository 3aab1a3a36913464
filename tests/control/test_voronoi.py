"""The clipping tessellation (covmj.control.clipped_cells) against the mirror trick on the same inputs."""

from __future__ import annotations

import numpy as np
import pytest

from covmj.control import voronoi
from covmj.geometry import convex_polygon

HEXAGON = [[1.0, 0.0], [0.5, 0.866], [-0.5, 0.866], [-1.0, 0.0], [-0.5, -0.866], [0.5, -0.866]]
SQUARE = [[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]]


def _moments_both_ways(points, region):
    reg = convex_polygon(region, "region")
    pts = reg.clamp(np.asarray(points, dtype=float))
    mirror = voronoi.tessellate(pts, reg, ridges=True)
    clipped = voronoi.tessellate(pts, reg, ridges=False)
    assert len(clipped.start) == len(pts) + 1
    return voronoi._exact_moments(mirror, pts), voronoi._exact_moments(clipped, pts), reg


@pytest.mark.parametrize("n", [2, 3, 4, 12, 100, 1000])
@pytest.mark.parametrize("region", [SQUARE, HEXAGON], ids=["square", "hexagon"])
def test_clipped_cells_equal_the_mirror_tricks(n, region):
    rng = np.random.default_rng(n)
    lo, hi = np.min(region, axis=0), np.max(region, axis=0)
    pts = rng.uniform(lo, hi, (n, 2))
    (ma, ca, ha), (mb, cb, hb), reg = _moments_both_ways(pts, region)
    assert len(voronoi.tessellate(reg.clamp(pts), reg, ridges=False).ridges) == 0  # the clipping path ran
    np.testing.assert_allclose(mb, ma, rtol=0, atol=1e-12 * reg.area)
    np.testing.assert_allclose(cb, ca, rtol=0, atol=1e-12 * reg.diameter)
    np.testing.assert_allclose(hb, ha, rtol=0, atol=1e-12 * reg.area * reg.diameter ** 2)
    assert mb.sum() == pytest.approx(reg.area, rel=1e-12)  # a partition


def test_clipped_cells_handle_border_collinear_and_coincident_generators():
    # on the border and in corners (pulled inside), three collinear (no Delaunay: the mirror trick),
    # and a coincident pair (one shared cell split in sectors)
    for pts in ([[0.0, 0.0], [2.0, 2.0], [0.0, 1.0], [1.0, 1.0]],
                [[0.5, 1.0], [1.0, 1.0], [1.5, 1.0], [1.7, 1.0]],
                [[0.5, 0.5], [0.5, 0.5], [1.5, 1.5], [1.0, 0.2], [0.3, 1.8]]):
        (ma, ca, _), (mb, cb, _), reg = _moments_both_ways(pts, SQUARE)
        np.testing.assert_allclose(mb, ma, atol=1e-12)
        np.testing.assert_allclose(cb, ca, atol=1e-12)


def test_compiled_moments_equal_the_numpy_reference_bit_for_bit():
    rng = np.random.default_rng(7)
    for n in (1, 2, 5, 12, 300):
        reg = convex_polygon(HEXAGON, "region")
        pts = reg.clamp(rng.uniform(-1, 1, (n, 2)))
        for cells in (voronoi.tessellate(pts, reg, ridges=True), voronoi.tessellate(pts, reg, ridges=False)):
            for got, want in zip(voronoi._exact_moments(cells, pts), voronoi._exact_moments_numpy(cells, pts)):
                np.testing.assert_array_equal(got, want)


def test_the_one_call_path_gives_the_general_paths_cells_and_moments_to_the_bit():
    # Points inside, outside (clamped), on the border (pulled in), coincident and far apart; 2..32 of them.
    from covmj.control import coverage
    from covmj.control.voronoi import as_points, moments, plain_moments, tessellate

    rng = np.random.default_rng(5)
    used = 0
    for region in ([[0, 0], [2, 0], [2, 2], [0, 2]], [[10.0, 3.0], [13.0, 3.5], [12.0, 6.0], [9.5, 5.0]]):
        reg = convex_polygon(region)
        lo, hi = reg.vertices.min(axis=0), reg.vertices.max(axis=0)
        for trial in range(400):
            n = int(rng.integers(2, 33))
            p = rng.uniform(lo - 0.1, hi + 0.1, (n, 2)) if trial % 3 else reg.centroid + 0.3 * rng.uniform(-1, 1, (n, 2))
            if trial % 7 == 0:
                p[1] = p[0] + 1e-10
            if trial % 11 == 0:
                p[0] = reg.vertices[0]
            st = coverage.coverage_state(p, reg)
            pts = reg.clamp(as_points(p))
            cells = tessellate(pts, reg, ridges=False)
            m, c, h = moments(cells, pts, None, 1)
            used += plain_moments(as_points(p), reg) is not None
            np.testing.assert_array_equal(st.points, pts)
            np.testing.assert_array_equal(st.raw_cells.verts, cells.verts)
            np.testing.assert_array_equal(st.raw_cells.start, cells.start)
            for got, want in ((st.masses, m), (st.centroids, c), (st.cell_costs, h)):
                np.testing.assert_array_equal(got, want)
    assert 200 < used < 700  # both paths ran
