"""Tests for covmj.control.coverage: cells, moments, cost, gradient, Lloyd, density quadrature, validation."""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from shapely.geometry import Polygon, box

from covmj.control import coverage as cv
from covmj.geometry import convex_polygon

SQUARE = box(0.0, 0.0, 1.0, 1.0)
QUAD = Polygon([(0, 0), (1.2, 0.1), (1, 0.9), (0.2, 1)])  # algorithms.md §4 example, area 0.9
TRIANGLE = Polygon([(0, 0), (2, 0), (0.3, 1.5)])
HEXAGON = Polygon([(np.cos(a), np.sin(a)) for a in np.linspace(0, 2 * np.pi, 7)[:-1]])

_rng = np.random.default_rng(7)
POINT_SETS = {
    "random12": _rng.random((12, 2)),
    "random40": _rng.random((40, 2)),
    "one": np.array([[0.3, 0.6]]),
    "two": np.array([[0.2, 0.3], [0.7, 0.8]]),
    "collinear_h": np.column_stack([np.linspace(0.1, 0.9, 6), np.full(6, 0.5)]),
    "collinear_diag": np.column_stack([np.linspace(0.1, 0.9, 5), np.linspace(0.1, 0.9, 5)]),
    "coincident2": np.array([[0.4, 0.4], [0.4, 0.4], [0.8, 0.2]]),
    "coincident3": np.array([[0.5, 0.5]] * 3 + [[0.1, 0.9]]),
    "all_coincident": np.array([[0.3, 0.3]] * 4),
    "near_1e-7": np.array([[0.5, 0.5], [0.5 + 1e-7, 0.5], [0.2, 0.7]]),
    "near_1e-11": np.array([[0.5, 0.5], [0.5 + 1e-11, 0.5 - 1e-11], [0.2, 0.7]]),
    "on_border": np.array([[0.0, 0.3], [0.5, 0.0], [1.0, 0.7], [0.4, 1.0], [0.5, 0.5]]),
    "at_vertices": np.array([[0, 0], [1, 0], [1, 1], [0, 1.0]]),
    "outside": np.array([[-0.2, 0.5], [1.3, 1.4], [0.5, 0.5], [0.5, -1e-3]]),
    "grid_cocircular": np.array([(x, y) for x in (0.25, 0.75) for y in (0.25, 0.75)]),
}


def _assert_partition(cells: list[Polygon], region: Polygon, n: int) -> None:
    assert len(cells) == n
    area = region.area
    areas = np.array([c.area for c in cells])
    assert np.all(areas > 0)
    assert abs(areas.sum() - area) <= 1e-9 * area
    assert abs(shapely.union_all(cells).area - area) <= 1e-9 * area
    for i in range(n):
        assert cells[i].difference(region).area <= 1e-12 * area
        for j in range(i + 1, n):
            assert cells[i].intersection(cells[j]).area <= 1e-12 * area


@pytest.mark.parametrize("name", sorted(POINT_SETS))
def test_cells_partition_the_square(name):
    pts = POINT_SETS[name]
    cells = cv.voronoi_cells(pts, SQUARE)
    _assert_partition(cells, SQUARE, len(pts))


@pytest.mark.parametrize("region", [QUAD, TRIANGLE, HEXAGON], ids=["quad", "triangle", "hexagon"])
def test_cells_partition_other_regions(region):
    rng = np.random.default_rng(3)
    lo, hi = np.array(region.bounds[:2]), np.array(region.bounds[2:])
    pts = lo + rng.random((25, 2)) * (hi - lo)  # some outside: clamped
    verts = np.asarray(region.exterior.coords)[:-1]
    pts = np.vstack([pts, verts, verts[:1]])  # vertices, one twice (coincident)
    _assert_partition(cv.voronoi_cells(pts, region), region, len(pts))


def test_cells_are_voronoi_cells():
    """Every point of cell i is at least as close to p_i as to any other generator."""
    rng = np.random.default_rng(11)
    pts = rng.random((15, 2))
    cells = cv.voronoi_cells(pts, SQUARE)
    for i, cell in enumerate(cells):
        q = np.asarray(cell.exterior.coords)
        d = np.linalg.norm(q[:, None, :] - pts[None, :, :], axis=2)
        assert np.all(d[:, i] <= d.min(axis=1) + 1e-12)
        assert cell.covers(shapely.Point(pts[i]))


def test_coincident_cells_split_into_sectors():
    """Two coincident points split their cell by the line through them, perpendicular to angle 0."""
    cells = cv.voronoi_cells(np.array([[0.5, 0.5], [0.5, 0.5]]), SQUARE)
    assert cells[0].symmetric_difference(box(0.5, 0, 1, 1)).area < 1e-12
    assert cells[1].symmetric_difference(box(0, 0, 0.5, 1)).area < 1e-12
    assert cells[0].centroid.x > 0.5 > cells[1].centroid.x
    st = cv.coverage_state(np.array([[0.5, 0.5], [0.5, 0.5]]), SQUARE)
    v = cv.coverage_velocity(st.points, st.centroids, st.masses, gain=1.0, max_speed=1.0)
    assert v[0, 0] > 0 > v[1, 0]  # the law pulls the pair apart


def _triangle_polar(a, b, c, p):
    """Integral of ||q - p||^2 over triangle abc (closed form), independent of covmj's shoelace sums."""
    a, b, c = a - p, b - p, c - p
    area = 0.5 * abs((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]))
    return area / 6.0 * (a @ a + b @ b + c @ c + a @ b + b @ c + c @ a)


@pytest.mark.parametrize("name", ["random12", "two", "on_border", "coincident2"])
def test_cost_matches_triangulated_moments(name):
    pts = POINT_SETS[name]
    st = cv.coverage_state(pts, SQUARE)
    expected = 0.0
    for i, cell in enumerate(st.cells):
        for tri in shapely.get_parts(shapely.constrained_delaunay_triangles(cell)):
            a, b, c = np.asarray(tri.exterior.coords)[:3]
            expected += _triangle_polar(a, b, c, st.points[i])
    assert st.cost == pytest.approx(expected, rel=1e-12)
    assert cv.cost(pts, SQUARE) == pytest.approx(expected, rel=1e-12)


def test_cost_and_centroids_match_a_fine_grid():
    """H = integral of min_i ||q - p_i||^2: no tessellation in the reference."""
    rng = np.random.default_rng(5)
    pts = rng.random((12, 2))
    h = 1.0 / 800
    g = (np.arange(800) + 0.5) * h
    x, y = np.meshgrid(g, g)
    q = np.column_stack([x.ravel(), y.ravel()])
    d2 = ((q[:, None, :] - pts[None, :, :]) ** 2).sum(axis=2)
    owner = np.argmin(d2, axis=1)
    h_grid = d2[np.arange(len(q)), owner].sum() * h * h
    st = cv.coverage_state(pts, SQUARE)
    assert st.cost == pytest.approx(h_grid, rel=2e-5)
    for i in range(12):
        mine = q[owner == i]
        assert st.masses[i] == pytest.approx(len(mine) * h * h, abs=5e-3 * st.masses[i] + 1e-5)
        np.testing.assert_allclose(st.centroids[i], mine.mean(axis=0), atol=2e-3)


def test_closed_forms_in_the_square():
    assert cv.cost([[0.5, 0.5]], SQUARE) == pytest.approx(1 / 6, rel=1e-14)
    four = [(0.25, 0.25), (0.75, 0.25), (0.25, 0.75), (0.75, 0.75)]
    assert cv.cost(four, SQUARE) == pytest.approx(1 / 24, rel=1e-14)
    c, m = cv.centroids([[0.1, 0.2]], SQUARE)
    np.testing.assert_allclose(c, [[0.5, 0.5]], atol=1e-15)
    np.testing.assert_allclose(m, [1.0], rtol=1e-15)


def test_gradient_matches_finite_differences():
    rng = np.random.default_rng(2)
    pts = 0.1 + 0.8 * rng.random((8, 2))
    st = cv.coverage_state(pts, QUAD)
    eps = 1e-6
    fd = np.zeros_like(pts)
    for i in range(len(pts)):
        for k in range(2):
            plus, minus = pts.copy(), pts.copy()
            plus[i, k] += eps
            minus[i, k] -= eps
            fd[i, k] = (cv.cost(plus, QUAD) - cv.cost(minus, QUAD)) / (2 * eps)
    np.testing.assert_allclose(st.gradient, fd, rtol=1e-6, atol=1e-9)


def test_lloyd_never_increases_cost():
    rng = np.random.default_rng(4)
    for trial in range(12):
        region = [SQUARE, QUAD, TRIANGLE][trial % 3]
        lo, hi = np.array(region.bounds[:2]), np.array(region.bounds[2:])
        pts = lo + rng.random((int(rng.integers(2, 15)), 2)) * (hi - lo)
        step = [1.0, 0.5, 0.2][trial % 3]
        h = cv.cost(pts, region)
        for _ in range(8):
            pts = cv.lloyd_step(pts, region, step=step)
            h_new = cv.cost(pts, region)
            assert h_new <= h * (1 + 1e-12)
            h = h_new


def test_twelve_points_converge_near_the_hexagon_bound():
    best = np.inf
    for seed in range(3):
        pts = np.random.default_rng(seed).random((12, 2))
        for _ in range(300):
            pts = cv.lloyd_step(pts, SQUARE)
        best = min(best, cv.cost(pts, SQUARE) / cv.lower_bound(SQUARE, 12))
    assert 1.0 <= best <= 1.1


def test_lower_bound_value_and_validation():
    assert cv.lower_bound(SQUARE, 1) == pytest.approx(5 / (18 * np.sqrt(3)))
    assert cv.lower_bound(QUAD, 10) == pytest.approx(5 * 0.9**2 / (18 * np.sqrt(3) * 10))
    # H of the regular hexagon about its centre equals the bound for n = 1 (the theorem is tight there).
    assert cv.cost([[0.0, 0.0]], HEXAGON) == pytest.approx(cv.lower_bound(HEXAGON, 1), rel=1e-12)
    for bad in (0, -3, 2.5, True):
        with pytest.raises(ValueError, match="^n:"):
            cv.lower_bound(SQUARE, bad)


def _shared_length(a: Polygon, b: Polygon, w: float = 1e-9) -> float:
    """Length of the common boundary, robust to 1e-16 coordinate noise: overlap of thin buffers / 2w."""
    return a.buffer(w).intersection(b.buffer(w)).area / (2 * w)


def test_neighbors():
    grid = POINT_SETS["grid_cocircular"]  # diagonal cells meet in a point only: not neighbours
    nb = cv.voronoi_neighbors(grid, SQUARE)
    assert nb == [{1, 2}, {0, 3}, {0, 3}, {1, 2}]
    rng = np.random.default_rng(9)
    pts = rng.random((20, 2))
    cells = cv.voronoi_cells(pts, SQUARE)
    nb = cv.voronoi_neighbors(pts, SQUARE)
    for i in range(20):
        for j in range(20):
            if i != j:
                assert (j in nb[i]) == (_shared_length(cells[i], cells[j]) > 1e-6)
    # Coincident members border each other and the cells around their shared cell.
    nb = cv.voronoi_neighbors(np.array([[0.5, 0.5], [0.5, 0.5], [0.9, 0.5]]), SQUARE)
    assert 1 in nb[0] and 0 in nb[1] and 2 in nb[0] and nb[2] == {0}


def test_state_neighbors_match_function():
    pts = POINT_SETS["random12"]
    assert cv.coverage_state(pts, SQUARE, with_neighbors=True).neighbors == cv.voronoi_neighbors(pts, SQUARE)


# ------------------------------------------------------------------------------------------ density
def test_constant_density_reproduces_exact_moments():
    pts = POINT_SETS["random12"]
    exact = cv.coverage_state(pts, QUAD)
    for rho in (lambda x, y: np.full_like(x, 2.5), 2.5):
        st = cv.coverage_state(pts, QUAD, density=rho)
        np.testing.assert_allclose(st.masses, 2.5 * exact.masses, rtol=1e-12)
        np.testing.assert_allclose(st.centroids, exact.centroids, rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(st.cell_costs, 2.5 * exact.cell_costs, rtol=1e-11)


def _poly_rho(x, y):
    return 1.0 + x + 2.0 * y**2 + x * y**2  # total degree 3


def _square_integral(coef):
    """Exact integral over [0,1]^2 of sum c * x^a y^b for {(a, b): c}."""
    return sum(c / ((a + 1) * (b + 1)) for (a, b), c in coef.items())


def test_cubic_density_is_integrated_exactly():
    rho = {(0, 0): 1.0, (1, 0): 1.0, (0, 2): 2.0, (1, 2): 1.0}
    # One generator: its cell is the square, so H has a closed form from monomial integrals.
    p = np.array([0.3, 0.7])
    integrand = {}
    for (a, b), c in rho.items():  # rho * ((x - px)^2 + (y - py)^2)
        for (da, db), cc in {(2, 0): 1, (1, 0): -2 * p[0], (0, 0): p @ p, (0, 2): 1, (0, 1): -2 * p[1]}.items():
            integrand[(a + da, b + db)] = integrand.get((a + da, b + db), 0.0) + c * cc
    st = cv.coverage_state(p[None, :], SQUARE, density=_poly_rho)
    assert st.cost == pytest.approx(_square_integral(integrand), rel=1e-13)
    # Many generators: masses and first moments must add up to the square's integrals.
    pts = POINT_SETS["random40"]
    st = cv.coverage_state(pts, SQUARE, density=_poly_rho)
    mass = _square_integral(rho)
    mx = _square_integral({(a + 1, b): c for (a, b), c in rho.items()})
    my = _square_integral({(a, b + 1): c for (a, b), c in rho.items()})
    assert st.masses.sum() == pytest.approx(mass, rel=1e-13)
    assert (st.masses * st.centroids[:, 0]).sum() == pytest.approx(mx, rel=1e-13)
    assert (st.masses * st.centroids[:, 1]).sum() == pytest.approx(my, rel=1e-13)


def test_gaussian_density_converges_with_subdivision():
    def rho(x, y):
        return np.exp(-((x - 0.3) ** 2 + (y - 0.6) ** 2) / (2 * 0.08**2))

    pts = POINT_SETS["random12"]
    ref = cv.coverage_state(pts, SQUARE, density=rho, subdivisions=24)
    errs = [abs(cv.cost(pts, SQUARE, density=rho, subdivisions=s) - ref.cost) for s in (1, 2, 4, 8)]
    assert errs[0] > errs[1] > errs[2] > errs[3]
    assert errs[3] < 1e-6 * ref.cost
    # Independent check: midpoint grid of min_i ||q - p_i||^2 rho(q).
    h = 1.0 / 800
    g = (np.arange(800) + 0.5) * h
    x, y = np.meshgrid(g, g)
    q = np.column_stack([x.ravel(), y.ravel()])
    d2 = ((q[:, None, :] - pts[None, :, :]) ** 2).sum(axis=2).min(axis=1)
    assert ref.cost == pytest.approx((d2 * rho(q[:, 0], q[:, 1])).sum() * h * h, rel=1e-4)


def test_density_gradient_is_2m_p_minus_c():
    def rho(x, y):
        return 1.0 + 3.0 * np.exp(-((x - 0.7) ** 2 + (y - 0.2) ** 2) / 0.05)

    pts = 0.1 + 0.8 * np.random.default_rng(8).random((6, 2))
    st = cv.coverage_state(pts, SQUARE, density=rho, subdivisions=6)
    eps = 1e-6
    for i in range(len(pts)):
        for k in range(2):
            plus, minus = pts.copy(), pts.copy()
            plus[i, k] += eps
            minus[i, k] -= eps
            fd = (cv.cost(plus, SQUARE, rho, subdivisions=6) - cv.cost(minus, SQUARE, rho, subdivisions=6)) / (2 * eps)
            assert st.gradient[i, k] == pytest.approx(fd, rel=1e-4, abs=1e-7)


def test_cell_moments_of_given_cells():
    pts = POINT_SETS["random12"]
    st = cv.coverage_state(pts, QUAD)
    m, c, h = cv.cell_moments(st.cells, st.points)
    np.testing.assert_allclose(m, st.masses, rtol=1e-12)
    np.testing.assert_allclose(c, st.centroids, rtol=1e-12)
    np.testing.assert_allclose(h, st.cell_costs, rtol=1e-11)
    with pytest.raises(ValueError, match="^cells:"):
        cv.cell_moments(st.cells[:-1], st.points)


# ------------------------------------------------------------------------------------- control law
def test_coverage_velocity_paper_and_normalized_forms():
    p = np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 0.0]])
    c = np.array([[0.1, 0.0], [1.0, 0.5], [2.0, 0.0]])
    m = np.array([0.5, 2.0, 1.0])
    v = cv.coverage_velocity(p, c, m, gain=1.0, max_speed=10.0)
    np.testing.assert_allclose(v, 2.0 * m[:, None] * (c - p))  # unsaturated: v = -k grad H
    v = cv.coverage_velocity(p, c, m, gain=1.0, max_speed=np.array([10.0, 0.3, 1.0]))
    assert np.linalg.norm(v[1]) == pytest.approx(0.3)
    np.testing.assert_allclose(v[1] / np.linalg.norm(v[1]), [0.0, -1.0])
    np.testing.assert_allclose(v[2], 0.0)
    vn = cv.coverage_velocity(p, c, m, gain=2.0, max_speed=10.0, law="centroid")
    np.testing.assert_allclose(vn, 2.0 * (c - p))


def test_coverage_velocity_descends_cost():
    pts = POINT_SETS["random12"]
    st = cv.coverage_state(pts, SQUARE)
    v = cv.coverage_velocity(st.points, st.centroids, st.masses, gain=0.5, max_speed=0.2)
    assert np.all(np.linalg.norm(v, axis=1) <= 0.2 + 1e-12)
    assert cv.cost(st.points + 0.01 * v, SQUARE) < st.cost


@pytest.mark.parametrize(
    "kwargs, arg",
    [
        (dict(centroids=np.zeros((2, 2))), "centroids"),
        (dict(masses=np.ones(2)), "masses"),
        (dict(masses=-np.ones(3)), "masses"),
        (dict(gain=-1.0), "gain"),
        (dict(gain=float("nan")), "gain"),
        (dict(max_speed=np.ones(2)), "max_speed"),
        (dict(max_speed=-1.0), "max_speed"),
        (dict(points=np.full((3, 2), np.nan)), "points"),
    ],
)
def test_coverage_velocity_validation(kwargs, arg):
    args = dict(points=np.zeros((3, 2)), centroids=np.ones((3, 2)), masses=np.ones(3), gain=1.0, max_speed=1.0)
    args.update(kwargs)
    with pytest.raises(ValueError, match=f"^{arg}:"):
        cv.coverage_velocity(**args)


# --------------------------------------------------------------------------------------- validation
@pytest.mark.parametrize(
    "region",
    [
        Polygon([(0, 0), (2, 0), (2, 2), (1, 0.5), (0, 2)]),  # non-convex
        Polygon([(np.cos(a), np.sin(a)) for a in np.linspace(0, 4 * np.pi, 6)[:-1]]),  # pentagram
        Polygon(),
        Polygon([(0, 0), (1, 1), (2, 2)]),  # zero area
        box(0, 0, 3, 3).difference(box(1, 1, 2, 2)),  # hole
        shapely.MultiPoint([(0, 0), (1, 1)]),
        np.array([[0, 0], [1, 0]]),
        np.array([[0, 0], [1, 0], [np.nan, 1]]),
        np.zeros((4, 3)),
        "square",
    ],
)
def test_invalid_region_raises(region):
    with pytest.raises(ValueError, match="^region:"):
        cv.coverage_state([[0.5, 0.5]], region)


@pytest.mark.parametrize(
    "points", [np.zeros((0, 2)), np.zeros((3,)), np.zeros((3, 3)), [[0.1, np.nan]], [[np.inf, 0.0]], "ab"]
)
def test_invalid_points_raise(points):
    with pytest.raises(ValueError, match="^points:"):
        cv.voronoi_cells(points, SQUARE)


def test_invalid_density_raises():
    with pytest.raises(ValueError, match="^density:"):
        cv.cost([[0.5, 0.5]], SQUARE, density=lambda x, y: x - 0.5)
    with pytest.raises(ValueError, match="^density:"):
        cv.cost([[0.5, 0.5]], SQUARE, density=-1.0)
    with pytest.raises(ValueError, match="^density:"):
        cv.cost([[0.5, 0.5]], SQUARE, density=lambda x, y: np.ones(3))
    with pytest.raises(ValueError, match="^subdivisions:"):
        cv.cost([[0.5, 0.5]], SQUARE, density=lambda x, y: x, subdivisions=0)
    with pytest.raises(ValueError, match="^step:"):
        cv.lloyd_step([[0.5, 0.5]], SQUARE, step=0.0)


def test_array_region_and_convex_region_agree():
    pts = POINT_SETS["random12"]
    verts = np.asarray(QUAD.exterior.coords)[::-1]  # clockwise and closed: both accepted
    reg = convex_polygon(verts)
    assert reg.area == pytest.approx(0.9)
    assert cv.cost(pts, verts) == pytest.approx(cv.cost(pts, QUAD), rel=1e-12)
    assert cv.cost(pts, reg) == pytest.approx(cv.cost(pts, QUAD), rel=1e-12)
    # Collinear extra vertices are dropped, not reflected across twice.
    sq = convex_polygon([(0, 0), (0.5, 0), (1, 0), (1, 1), (0, 1)])
    assert len(sq.vertices) == 4


# ----------------------------------------------------------------------------------- property based
@st.composite
def _region_and_points(draw):
    m = draw(st.integers(3, 8))
    verts = np.array(draw(st.lists(st.tuples(st.floats(-5, 5), st.floats(-5, 5)), min_size=m, max_size=m)))
    hull = shapely.MultiPoint(verts).convex_hull
    span = np.ptp(verts, axis=0).max() if len(verts) else 0.0
    if not isinstance(hull, Polygon) or hull.area < 1e-2 * max(span, 1e-9) ** 2 or hull.area < 1e-3:
        hull = box(-1, -1, 1, 1)
    n = draw(st.integers(1, 25))
    lo, hi = np.array(hull.bounds[:2]), np.array(hull.bounds[2:])
    raw = np.array(draw(st.lists(st.tuples(st.floats(0, 1), st.floats(0, 1)), min_size=n, max_size=n)))
    pts = lo - 0.1 * (hi - lo) + raw * 1.2 * (hi - lo)  # some outside, some on a grid of repeats
    if draw(st.booleans()):
        pts = np.vstack([pts, pts[: max(1, n // 3)]])  # coincident copies
    return hull, pts


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_region_and_points())
def test_property_valid_input_gives_a_partition(data):
    region, pts = data
    st_ = cv.coverage_state(pts, region, with_neighbors=True)
    assert np.all(np.isfinite(st_.masses)) and np.all(np.isfinite(st_.centroids)) and np.isfinite(st_.cost)
    reg = convex_polygon(region)
    # covmj's region merges vertices closer than 1e-9 of its span (a 1e-9 sliver of it can go): the cells
    # partition that region, to 1e-9 of its area
    span = float(np.max(np.ptp(np.asarray(region.exterior.coords), axis=0)))
    assert abs(reg.area - region.area) <= 1e-9 * span**2
    assert abs(st_.masses.sum() - reg.area) <= 1e-9 * reg.area
    assert st_.cost >= 0.0
    assert np.all(reg.signed_distances(st_.centroids) >= -1e-9 * reg.diameter)
    assert all(i not in nb for i, nb in enumerate(st_.neighbors))


def test_sites_a_hair_apart_on_one_edge_still_partition_the_region():
    """Hypothesis found it: three points outside a triangle clamp onto one edge 3e-8 apart (distinct sites, not a
    coincident group); qhull's mirror Voronoi gave two of them one cell (masses summing to 1.0245 of the area)."""
    region = Polygon([(0, -1), (-2, 0), (0, 0)])
    pts = np.array([[-2.2, -1.1], [-2.2, -1.09999986], [-2.2, -1.09999993]])
    st_ = cv.coverage_state(pts, region, with_neighbors=True)
    assert abs(st_.masses.sum() - region.area) <= 1e-9 * region.area
    assert np.allclose(st_.masses, cv.coverage_state(pts, region).masses, rtol=0, atol=1e-12)  # the clipped path
    assert st_.neighbors == [{2}, {2}, {0, 1}]  # the middle one's sliver separates the other two


@settings(max_examples=30, deadline=None)
@given(st.integers(1, 6), st.integers(0, 5), st.sampled_from(["shape", "nan", "nonconvex"]))
def test_property_invalid_input_names_the_argument(n, bad_row, kind):
    pts = np.random.default_rng(n).random((n, 2))
    region = SQUARE
    if kind == "shape":
        pts = np.hstack([pts, pts[:, :1]])
        arg = "points"
    elif kind == "nan":
        pts[bad_row % n, 0] = np.nan
        arg = "points"
    else:
        region = Polygon([(0, 0), (1, 0), (1, 1), (0.5, 0.2 + 0.1 * bad_row), (0, 1)])
        arg = "region"
    with pytest.raises(ValueError, match=f"^{arg}:"):
        cv.coverage_state(pts, region)


def test_neighbors_between_two_coincident_groups():
    pts = np.array([[0.5, 0.3], [0.5, 0.3], [0.5, 0.7], [0.5, 0.7]])  # pieces: right/left halves of each
    cells = cv.voronoi_cells(pts, SQUARE)
    nb = cv.voronoi_neighbors(pts, SQUARE)
    for i in range(4):
        for j in range(4):
            if i != j:
                assert (j in nb[i]) == (_shared_length(cells[i], cells[j]) > 1e-6)
    assert nb[1] == {0, 3} and nb[0] == {1, 2}  # the two left pieces (non-first members) share y = 0.5
