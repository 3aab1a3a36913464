"""covmj.geometry: the one convex-polygon validator, the polygon type's operations, the small helpers."""

from __future__ import annotations

import math

import numpy as np
import pytest
from shapely.geometry import Point, Polygon, box

from covmj.geometry import (ConvexPolygon, clip_halfplane, convex_polygon, polygon_moments, saturate,
                            signed_area2, wrap_angle, yaw_from_quat, yaw_quat)

SQUARE = [[0, 0], [1, 0], [1, 1], [0, 1]]
PENTAGRAM = [[math.cos(a), math.sin(a)] for a in np.pi / 2 + 2 * np.pi / 5 * np.array([0, 2, 4, 1, 3])]


@pytest.mark.parametrize(
    "value, message",
    [
        (Point(0, 0), r"expected a polygon, got a Point$"),
        (Polygon(), r"the polygon is empty$"),
        (box(0, 0, 3, 3).difference(box(1, 1, 2, 2)), r"must be convex \(this polygon has holes\)$"),
        ("square", r"expected a polygon as a list of \[x, y\] vertices$"),
        ([[0, 0, 0], [1, 0, 0], [0, 1, 0]], r"expected a list of \[x, y\] vertices, got an array of shape \(3, 3\)$"),
        ([[0, 0], [1, np.nan], [0, 1]], r"vertices must be finite \(no NaN or inf\)$"),
        ([[0, 0], [1, 0]], r"expected at least 3 vertices, got 2$"),
        ([[0, 0], [1, 0], [0, 0]], r"expected at least 3 vertices, got 2$"),  # a closed ring of two
        ([[2, 2], [2, 2], [2, 2], [2, 2]], r"degenerate polygon \(fewer than 3 distinct vertices\)$"),
        ([[0, 0], [0, 0], [1, 0], [1, 0]], r"degenerate polygon \(fewer than 3 distinct vertices\)$"),
        ([[0, 0], [1, 0], [2, 0]], r"expected a simple polygon with positive area, got zero area$"),
        ([[0, 0], [1, 1], [1, 0], [0, 1]], r"expected a simple polygon with positive area, got zero area$"),
        ([[0, 0], [2, 0], [1, 0.5], [2, 2], [0, 2]], r"expected a convex polygon \(.*Assumption 2\)$"),
        (PENTAGRAM, r"expected a simple polygon \(its boundary winds more than once\)$"),
    ],
)
def test_each_refusal_is_one_line_naming_the_field(value, message):
    with pytest.raises(ValueError, match="^mission_space: " + message) as info:
        convex_polygon(value, "mission_space")
    assert "\n" not in str(info.value)


def test_closing_vertex_is_dropped_not_refused():
    # The 4-row closed ring above is a triangle with its first vertex repeated: 3 vertices after closing.
    tri = convex_polygon([[0, 0], [1, 0], [1, 1], [0.5, 1.5], [0, 0]])
    assert len(tri.vertices) == 4


def test_accepted_forms_agree_and_are_ccw_without_repeats_or_collinear_vertices():
    cw_closed = np.array(SQUARE[::-1] + [SQUARE[-1]], dtype=float)
    with_extras = [[0, 0], [0.5, 0], [1, 0], [1, 0], [1, 1], [0, 1]]
    forms = [SQUARE, cw_closed, Polygon(SQUARE), with_extras]
    polys = [convex_polygon(f) for f in forms]
    for p in polys:
        assert len(p.vertices) == 4 and signed_area2(p.vertices) > 0
        assert p.area == pytest.approx(1.0) and p.diameter == pytest.approx(math.sqrt(2))
        np.testing.assert_allclose(p.centroid, [0.5, 0.5])
        assert Polygon(p.vertices).equals(box(0, 0, 1, 1))
        # inward unit normals: the centroid is inside every edge line, the vertices on their own
        np.testing.assert_allclose(np.linalg.norm(p.normals, axis=1), 1.0)
        assert np.all(p.signed_distances(p.centroid[None, :]) > 0)
    assert convex_polygon(polys[0]) is polys[0]  # already validated: returned as is


def test_lines_are_unit_directed_edges_with_the_inside_on_the_left():
    p = convex_polygon([[0, 0], [3, 0], [0, 2]])
    lines = p.lines
    np.testing.assert_array_equal(lines[:, :2], p.vertices)
    np.testing.assert_allclose(np.linalg.norm(lines[:, 2:], axis=1), 1.0)
    np.testing.assert_allclose(lines[:, :2] + lines[:, 2:] * np.linalg.norm(
        np.roll(p.vertices, -1, axis=0) - p.vertices, axis=1)[:, None], np.roll(p.vertices, -1, axis=0))
    rel = p.centroid - lines[:, :2]
    assert np.all(lines[:, 2] * rel[:, 1] - lines[:, 3] * rel[:, 0] > 0)


@pytest.mark.parametrize("angle", [0.0, 0.3, -2.0, math.pi, 5.0])
def test_rotated_is_valid_and_equals_validating_the_rotated_vertices(angle):
    p = convex_polygon([[0.2, -0.1], [1.5, 0.3], [1.1, 1.4], [-0.3, 0.9]])
    r = p.rotated(angle)
    c, s = math.cos(angle), math.sin(angle)
    turned = p.vertices @ np.array([[c, -s], [s, c]]).T
    q = convex_polygon(turned)
    for field in ("vertices", "normals", "offsets", "centroid"):
        np.testing.assert_allclose(getattr(r, field), getattr(q, field), atol=1e-12)
    assert r.area == pytest.approx(q.area, rel=1e-12) and r.diameter == pytest.approx(q.diameter, rel=1e-12)
    assert signed_area2(r.vertices) > 0
    assert np.all(r.contains(r.centroid))


def test_clamp_keeps_inside_points_and_moves_outside_ones_to_the_nearest_boundary_point():
    p = convex_polygon([[0, 0], [2, 0], [1, 1.5]])
    inside = np.array([[1.0, 0.5], [0.0, 0.0], [1.0, 1.5]])
    np.testing.assert_array_equal(p.clamp(inside), inside)
    outside = np.array([[3.0, -1.0], [1.0, 5.0], [-1.0, 0.2], [1.0, -0.3], [2.0, 1.0]])
    got = p.clamp(outside)
    shape = Polygon(p.vertices)
    for q, g in zip(outside, got):
        assert shape.exterior.distance(Point(g)) < 1e-12  # on the boundary
        assert np.hypot(*(g - q)) == pytest.approx(shape.exterior.distance(Point(q)), rel=1e-12)
    np.testing.assert_allclose(got[3], [1.0, 0.0])  # straight up onto the bottom edge
    np.testing.assert_array_equal(outside[0], [3.0, -1.0])  # a copy: the input is untouched


def _hexagon(side: float) -> np.ndarray:
    a = np.arange(6) * np.pi / 3
    return side * np.column_stack([np.cos(a), np.sin(a)])


@pytest.mark.parametrize(
    "verts, about, area, centroid, polar",
    [
        # unit square about a corner: ∫∫ x² + y² = 2/3
        (np.array(SQUARE, float), (0, 0), 1.0, (0.5, 0.5), 2 / 3),
        # rectangle w x h about its centre: w h (w² + h²) / 12
        (np.array([[0, 0], [3, 0], [3, 2], [0, 2]], float), (1.5, 1.0), 6.0, (1.5, 1.0), 6 * (9 + 4) / 12),
        # right triangle (0,0), (a,0), (0,b) about the right angle: a b (a² + b²) / 12
        (np.array([[0, 0], [4, 0], [0, 3]], float), (0, 0), 6.0, (4 / 3, 1.0), 4 * 3 * (16 + 9) / 12),
        # regular hexagon of side s about its centre: (5 √3 / 8) s⁴
        (_hexagon(2.0), (0, 0), 1.5 * math.sqrt(3) * 4, (0, 0), 5 * math.sqrt(3) / 8 * 16),
    ],
)
def test_moments_equal_the_exact_integrals(verts, about, area, centroid, polar):
    a, c, j = polygon_moments(verts, about)
    assert a == pytest.approx(area, rel=1e-12)
    np.testing.assert_allclose(c, centroid, atol=1e-12)
    assert j == pytest.approx(polar, rel=1e-12)


def test_moments_of_a_clockwise_polygon_are_zero():
    a, c, j = polygon_moments(np.array(SQUARE[::-1], float), (0.2, 0.3))
    assert a == 0.0 and j == 0.0 and np.array_equal(c, [0.2, 0.3])


def test_clip_halfplane_keeps_the_inner_side():
    sq = np.array(SQUARE, float)
    half = clip_halfplane(sq, np.array([1.0, 0.0]), 0.25)  # x >= 0.25
    assert Polygon(half).equals(box(0.25, 0, 1, 1))
    assert clip_halfplane(sq, np.array([1.0, 0.0]), 2.0).shape == (0, 2)  # nothing left


def test_small_helpers():
    np.testing.assert_allclose(wrap_angle([3 * np.pi, -np.pi, 0.5, -7.0]), [np.pi, np.pi, 0.5, -7.0 + 2 * np.pi])
    yaws = np.array([-3.0, -0.5, 0.0, 1.0, 3.1])
    np.testing.assert_allclose(yaw_from_quat(np.array([yaw_quat(y) for y in yaws])), yaws, atol=1e-15)
    v = np.array([[3.0, 4.0], [0.3, 0.4], [0.0, 0.0]])
    out = saturate(v, np.array([1.0, 1.0, 1.0]))
    np.testing.assert_allclose(out, [[0.6, 0.8], [0.3, 0.4], [0.0, 0.0]])
    assert isinstance(convex_polygon(SQUARE), ConvexPolygon)
