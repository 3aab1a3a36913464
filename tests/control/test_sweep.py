"""Tests for covmj.control.sweep: spiral and boustrophedon paths, swept area and fraction."""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from shapely.geometry import LineString, Polygon, box

from covmj.control import coverage as cv
from covmj.control import sweep as sw

QUAD = Polygon([(0, 0), (1.2, 0.1), (1, 0.9), (0.2, 1)])  # algorithms.md §4, area 0.9
# algorithms.md §4 table: coverage of the plain patterns (pass spacing not recorded there).
TABLE = {0.05: {"boustrophedon": 0.960, "spiral": 0.985}, 0.02: {"boustrophedon": 0.988, "spiral": 0.995}}
PLANNERS = {"spiral": sw.spiral_path, "boustrophedon": sw.boustrophedon_path}


def _coverage(path, r, cell):
    return sw.swept_area(path, r).intersection(cell).area / cell.area


def _ideal(cell, r):
    """The most a disc of radius r kept inside the cell can sweep: the cell's opening by r."""
    return cell.buffer(-r, join_style="mitre").buffer(r, quad_segs=32).area / cell.area


def _assert_path_ok(path, cell, r):
    assert path.ndim == 2 and path.shape[1] == 2 and np.all(np.isfinite(path))
    assert cell.buffer(-r + 1e-9).covers(LineString(path))
    covered = sw.swept_area(path, r).intersection(cell).area
    assert sw.path_length(path) >= (covered - np.pi * r**2) / (2 * r)


@pytest.mark.parametrize("r", [0.05, 0.02])
@pytest.mark.parametrize("name", sorted(PLANNERS))
@pytest.mark.parametrize("spacing", ["default", "2r"])
def test_table_quadrilateral(name, r, spacing):
    s = None if spacing == "default" else 2 * r
    path = PLANNERS[name](QUAD, r, s)
    _assert_path_ok(path, QUAD, r)
    cov = _coverage(path, r, QUAD)
    assert cov >= TABLE[r][name] - 2e-3
    assert cov <= _ideal(QUAD, r) + 1e-3


def test_plain_boustrophedon_matches_table():
    for r in (0.05, 0.02):
        path = sw.boustrophedon_path(QUAD, r, 2 * r, perimeter=False)
        _assert_path_ok(path, QUAD, r)
        assert _coverage(path, r, QUAD) >= TABLE[r]["boustrophedon"] - 2e-3


def _three_cell_cvt():
    square = box(0, 0, 1.2, 1.2)
    pts = np.random.default_rng(0).uniform(0, 1.2, (3, 2))
    for _ in range(150):
        pts = cv.lloyd_step(pts, square)
    return square, cv.voronoi_cells(pts, square)


@pytest.mark.parametrize("name", sorted(PLANNERS))
def test_sweeping_use_case_covers_the_square(name):
    """Paper Sect. 4.3: 6 Khepera III (r = 0.064 m), 1.2 m square, 3 CVT cells, one of each pattern per cell."""
    r = 0.064
    square, cells = _three_cell_cvt()
    paths = [PLANNERS[name](c, r) for c in cells]
    for path, cell in zip(paths, cells):
        _assert_path_ok(path, cell, r)
        cov = _coverage(path, r, cell)
        # 0.99 of a cell is out of reach here: the two cells with a 61 degree corner have ideal 0.9895.
        assert cov >= 0.98
        assert cov >= _ideal(cell, r) - 0.008
    assert sw.swept_fraction(paths, r, square) >= 0.98


def test_thin_cell_gets_a_core_segment():
    cell = box(0, 0, 1.0, 0.27)
    r = 0.05
    path = sw.spiral_path(cell, r)  # one ring at depth 0.05; the core deeper than 0.1 needs the final segment
    _assert_path_ok(path, cell, r)
    assert _coverage(path, r, cell) >= _ideal(cell, r) - 1e-3


@pytest.mark.parametrize("name", sorted(PLANNERS))
def test_random_convex_cells(name):
    rng = np.random.default_rng(6)
    for _ in range(6):
        cell = shapely.MultiPoint(rng.random((8, 2))).convex_hull
        r = float(rng.uniform(0.01, 0.04))
        path = PLANNERS[name](cell, r)
        _assert_path_ok(path, cell, r)
        assert _coverage(path, r, cell) >= _ideal(cell, r) - 0.02


@pytest.mark.parametrize("name", sorted(PLANNERS))
def test_cell_smaller_than_footprint_gives_its_centroid(name):
    cell = box(0, 0, 0.05, 0.05)
    path = PLANNERS[name](cell, 0.1)
    np.testing.assert_allclose(path, [[0.025, 0.025]])


def test_swept_area_closed_form():
    r, length = 0.1, 2.0
    a = sw.swept_area(np.array([[0, 0], [length, 0]]), r).area
    assert a == pytest.approx(2 * r * length + np.pi * r**2, rel=2e-3)
    assert sw.swept_area(np.array([[1.0, 1.0]]), r).area == pytest.approx(np.pi * r**2, rel=2e-3)


def test_swept_fraction():
    region = box(0, 0, 1, 1)
    left = np.array([[0.25, -1.0], [0.25, 2.0]])
    right = np.array([[0.75, -1.0], [0.75, 2.0]])
    assert sw.swept_fraction([left], 0.25, region) == pytest.approx(0.5, rel=1e-9)
    assert sw.swept_fraction([left, right], 0.25, region) == pytest.approx(1.0, rel=1e-9)
    assert sw.swept_fraction([left, left], 0.25, region) == pytest.approx(0.5, rel=1e-9)  # union, not sum


def test_validation():
    with pytest.raises(ValueError, match="^spacing:"):
        sw.spiral_path(QUAD, 0.05, 0.11)
    with pytest.raises(ValueError, match="^footprint_radius:"):
        sw.boustrophedon_path(QUAD, 0.0)
    with pytest.raises(ValueError, match="^cell: expected a convex polygon"):
        sw.spiral_path(Polygon([(0, 0), (2, 0), (2, 2), (1, 0.5), (0, 2)]), 0.05)
    with pytest.raises(ValueError, match="^cell: expected a shapely Polygon, got ndarray$"):
        sw.boustrophedon_path(np.asarray(QUAD.exterior.coords), 0.05)
    with pytest.raises(ValueError, match="^cell: the polygon is empty$"):
        sw.boustrophedon_path(Polygon(), 0.05)
    with pytest.raises(ValueError, match="^offset:"):
        sw.spiral_path(QUAD, 0.05, offset=-0.1)
    with pytest.raises(ValueError, match="^path:"):
        sw.swept_area(np.zeros((0, 2)), 0.1)
    with pytest.raises(ValueError, match="^radius:"):
        sw.swept_area(np.zeros((2, 2)), -0.1)
    with pytest.raises(ValueError, match="^region:"):
        sw.swept_fraction([np.zeros((2, 2))], 0.1, Polygon())


def test_simplified_swept_area_stays_within_the_tolerance_band() -> None:
    # A long, finely sampled wiggly trajectory, as the recorder produces at 20 Hz.
    t = np.linspace(0, 20, 4000)
    path = np.stack([0.05 * t, 0.3 + 0.1 * np.sin(3 * t)], axis=1)
    exact = sw.swept_area(path, 0.05)
    quick = sw.swept_area(path, 0.05, tolerance=5e-4)
    # The simplified path is within 0.5 mm of the original, so the sets differ only in a thin band.
    assert abs(quick.area - exact.area) <= 5e-4 * exact.length
    assert exact.buffer(5e-4 + 1e-9).contains(quick) and quick.buffer(5e-4 + 1e-9).contains(exact)
    with pytest.raises(ValueError, match="tolerance"):
        sw.swept_area(path, 0.05, tolerance=-1.0)
