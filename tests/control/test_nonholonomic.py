"""covmj.control.nonholonomic: tracking error, V_H,max cases A–D, the inscribed S_AHV polygon (no MuJoCo)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from covmj.control import nonholonomic as nh
from covmj.specs import SPECS
from tracking_reference import epsilon_for

T = 0.4
ROBOTS = ["khepera3", "pioneer3dx", "epuck"]


def _robot(name: str) -> tuple[float, float]:
    s = SPECS[name]
    return s.wheel_radius * s.max_wheel_speed, s.axle_track


def _unicycle_error(v: float, omega: float, v_h: float, theta: float, T: float, t_end: float,
                    dt: float = 1e-4) -> np.ndarray:
    """Independent reference: integrate the arc-then-straight maneuver step by step (exact arc steps)."""
    x = y = h = 0.0
    out = []
    for k in range(1, int(round(t_end / dt)) + 1):
        t = k * dt
        if t <= T + 1e-12:
            w, lin = omega, v
        else:
            w, lin = 0.0, v_h
        if abs(w) > 1e-12:
            x += lin / w * (math.sin(h + w * dt) - math.sin(h))
            y += lin / w * (math.cos(h) - math.cos(h + w * dt))
        else:
            x += lin * dt * math.cos(h)
            y += lin * dt * math.sin(h)
        h += w * dt
        out.append(math.hypot(x - v_h * t * math.cos(theta), y - v_h * t * math.sin(theta)))
    return np.array(out)


# ----------------------------------------------------------------------------- error and v*
@pytest.mark.parametrize("theta", [0.2, 1.0, math.pi / 2, 2.5, 3.1])
def test_tracking_error_is_max_of_exact_arc_error(theta):
    v_h = 0.7
    eps = float(nh.tracking_error(v_h, theta, T))
    # algorithms.md's long form
    long = v_h * T * math.sqrt((2 * (1 - math.cos(theta)) - math.sin(theta) ** 2) / (2 * (1 - math.cos(theta))))
    assert eps == pytest.approx(long, rel=1e-12)
    t = np.linspace(0, 3 * T, 3001)
    err = nh.arc_tracking_error(t, v_h, theta, T)
    assert err.max() == pytest.approx(eps, rel=1e-12)  # reached at T ...
    assert np.all(err[t >= T] == pytest.approx(eps, rel=1e-9))  # ... and constant afterwards
    v_star = float(nh.optimal_linear_speed(v_h, theta))
    ref = _unicycle_error(v_star, theta / T, v_h, theta, T, 2 * T)
    assert ref.max() == pytest.approx(eps, rel=1e-6)


def test_optimal_linear_speed_minimises_error_and_has_no_nan():
    v_h = 1.3
    for theta in (0.3, 1.2, 2.0, 2.9):
        v_star = float(nh.optimal_linear_speed(v_h, theta))
        collvoid = v_h * theta * math.sin(theta) / (2 * (1 - math.cos(theta)))  # calcVstar
        assert v_star == pytest.approx(collvoid, rel=1e-12)
        # the error at T as a function of the arc speed is minimal at v*
        speeds = np.linspace(0, v_h, 2001)
        e_t = [float(nh.arc_tracking_error(T, v_h, theta, T, v=s)) for s in speeds]
        assert speeds[int(np.argmin(e_t))] == pytest.approx(v_star, abs=v_h / 1000)
    assert float(nh.optimal_linear_speed(v_h, 0.0)) == v_h
    small = nh.optimal_linear_speed(v_h, np.array([1e-300, 1e-12, -1e-8]))
    assert np.all(np.isfinite(small)) and np.allclose(small, v_h)


# ----------------------------------------------------------------------------- V_H,max cases
def test_case_a_straight_ahead_is_top_speed():
    vw, l = _robot("khepera3")
    assert float(nh.max_holonomic_speed(0.0, 0.05, T, vw, l)) == vw


def test_case_b_error_equals_eps():
    vw, l = _robot("pioneer3dx")
    eps, theta = 0.05, 1.2
    v = float(nh.max_holonomic_speed(theta, eps, T, vw, l, bidirectional=False))
    assert v == pytest.approx(eps / (T * math.sin(theta / 2)), rel=1e-12)
    # really case B: v* within the wheel limit with ω = θ/T
    assert float(nh.optimal_linear_speed(v, theta)) <= vw - 0.5 * l * theta / T
    assert float(nh.tracking_error(v, theta, T)) == pytest.approx(eps, rel=1e-12)


def test_case_c_root_gives_error_exactly_eps():
    vw, l = _robot("khepera3")
    eps, theta = 0.03, 0.5
    v_lim = vw - 0.5 * l * theta / T
    v_b = eps / (T * math.sin(theta / 2))
    assert float(nh.optimal_linear_speed(v_b, theta)) > v_lim  # really case C
    v = float(nh.max_holonomic_speed(theta, eps, T, vw, l))
    assert 0 < v < min(v_b, vw)
    t = np.linspace(0, 2 * T, 4001)
    err = nh.arc_tracking_error(t, v, theta, T, v=v_lim)
    assert float(nh.arc_tracking_error(T, v, theta, T, v=v_lim)) == pytest.approx(eps, abs=1e-9)
    assert err.max() <= eps + 1e-9  # the maximum is still at T
    assert _unicycle_error(v_lim, theta / T, v, theta, T, 2 * T).max() == pytest.approx(eps, rel=1e-6)
    # it is the quadratic's root T² v² + β v + γ = 0 (algorithms.md §2) ...
    beta = -2 * T ** 2 * v_lim * math.sin(theta) / theta
    gamma = 2 * T ** 2 * (1 - math.cos(theta)) * v_lim ** 2 / theta ** 2 - eps ** 2
    root = (-beta + math.sqrt(beta ** 2 - 4 * T ** 2 * gamma)) / (2 * T ** 2)
    assert v == pytest.approx(root, rel=1e-12)
    # ... and collvoid's expression (divides by 2γ with a = T²) is not
    collvoid = (-beta + math.sqrt(beta ** 2 - 4 * (T ** 2) ** 2 * gamma)) / (2 * gamma)
    assert abs(collvoid - v) > 0.1 * v


def test_case_d_turn_in_place():
    vw, l = _robot("khepera3")
    omega_max = 2 * vw / l
    theta = 3.0  # > ω_max T = 2.6 rad
    assert theta / T > omega_max
    v = float(nh.max_holonomic_speed(theta, 0.05, T, vw, l, bidirectional=False))
    assert v == pytest.approx(0.05 * omega_max / theta, rel=1e-12)
    # continuous at |θ| = ω_max T, where B/C meets D
    edge = omega_max * T
    below = float(nh.max_holonomic_speed(edge - 1e-9, 0.05, T, vw, l, bidirectional=False))
    above = float(nh.max_holonomic_speed(edge + 1e-9, 0.05, T, vw, l, bidirectional=False))
    assert below == pytest.approx(above, rel=1e-6)


@pytest.mark.parametrize("name", ROBOTS)
@pytest.mark.parametrize("bidirectional", [True, False])
def test_boundary_error_is_eps_and_error_grows_with_speed(name, bidirectional):
    vw, l = _robot(name)
    eps = 0.3 * vw * T  # a mix of cases B, C and D over the angles
    theta = np.linspace(-math.pi, math.pi, 721)[1:]
    vmax = nh.max_holonomic_speed(theta, eps, T, vw, l, bidirectional)
    assert np.all(np.isfinite(vmax)) and np.all(vmax > 0) and np.all(vmax <= vw)
    u = np.stack([np.cos(theta), np.sin(theta)], axis=1)
    on = epsilon_for(vmax[:, None] * u, 0.0, T, vw, l, bidirectional)
    uncapped = vmax < vw * (1 - 1e-12)
    assert uncapped.sum() > 100
    np.testing.assert_allclose(on[uncapped], eps, rtol=1e-9)
    assert np.all(on[~uncapped] <= eps * (1 + 1e-9))
    inside = epsilon_for(0.999 * vmax[:, None] * u, 0.0, T, vw, l, bidirectional)
    assert np.all(inside <= eps)
    outside = epsilon_for(1.001 * vmax[uncapped, None] * u[uncapped], 0.0, T, vw, l, bidirectional)
    assert np.all(outside > eps)


def test_bidirectional_set_is_point_symmetric_and_larger():
    vw, l = _robot("epuck")
    theta = np.linspace(-math.pi / 2, math.pi / 2, 181)
    a = nh.max_holonomic_speed(theta, 0.02, T, vw, l)
    b = nh.max_holonomic_speed(theta + math.pi, 0.02, T, vw, l)
    np.testing.assert_allclose(a, b, rtol=1e-12)
    full = np.linspace(-math.pi, math.pi, 361)
    assert np.all(nh.max_holonomic_speed(full, 0.02, T, vw, l)
                  >= nh.max_holonomic_speed(full, 0.02, T, vw, l, bidirectional=False) - 1e-15)


def test_effective_angle_reverses_behind():
    th, d = nh.effective_angle(np.array([0.0, 2.0, -2.0, math.pi, math.pi / 2]))
    np.testing.assert_allclose(th, [0.0, 2.0 - math.pi, math.pi - 2.0, 0.0, math.pi / 2], atol=1e-15)
    np.testing.assert_array_equal(d, [1, -1, -1, -1, 1])


# ----------------------------------------------------------------------------- polygon
def _polygon_checks(poly: np.ndarray, heading: float, eps: float, vw: float, l: float, bi: bool) -> None:
    assert poly.ndim == 2 and poly.shape[1] == 2 and len(poly) >= 3
    nxt = np.roll(poly, -1, axis=0)
    edges = nxt - poly
    turns = edges[:, 0] * np.roll(edges, -1, axis=0)[:, 1] - edges[:, 1] * np.roll(edges, -1, axis=0)[:, 0]
    assert np.all(turns > 0), "not strictly convex / CCW"
    # origin strictly inside: left of every edge
    assert np.all(edges[:, 0] * (-poly[:, 1]) - edges[:, 1] * (-poly[:, 0]) > 0)
    s = np.linspace(0, 1, 401)[:, None, None]
    pts = (poly[None] * (1 - s) + nxt[None] * s).reshape(-1, 2)
    assert np.all(nh.contains(pts, heading, eps, T, vw, l, bi, tol=0.0))


@pytest.mark.parametrize("name", ROBOTS)
@pytest.mark.parametrize("bidirectional", [True, False])
@pytest.mark.parametrize("eps_frac", [0.05, 0.3, 1.0])
def test_polygon_is_convex_and_inside_exact_set(name, bidirectional, eps_frac):
    vw, l = _robot(name)
    eps = eps_frac * vw * T
    heading = 0.7
    poly = nh.allowed_velocity_polygon(heading, eps, T, vw, l, bidirectional=bidirectional)
    assert len(poly) <= 16
    _polygon_checks(poly, heading, eps, vw, l, bidirectional)
    # it is not a trivially small polygon: compare with the exact area of S_AHV
    phi = np.linspace(-math.pi, math.pi, 20000, endpoint=False)
    exact = 0.5 * np.sum(nh.max_holonomic_speed(phi, eps, T, vw, l, bidirectional) ** 2) * (2 * math.pi / 20000)
    area = 0.5 * np.sum(poly[:, 0] * np.roll(poly[:, 1], -1) - np.roll(poly[:, 0], -1) * poly[:, 1])
    assert area > 0.6 * exact
    # world polygon = body polygon rotated by the heading
    body = nh.body_frame_polygon(eps, T, vw, l, bidirectional=bidirectional)
    c, s = math.cos(heading), math.sin(heading)
    np.testing.assert_allclose(poly, body @ np.array([[c, -s], [s, c]]).T, atol=1e-15)


def test_polygon_vertex_count_and_bigger_budget_is_not_worse():
    vw, l = _robot("khepera3")
    small = nh.body_frame_polygon(0.05, T, vw, l, n_vertices=6)
    big = nh.body_frame_polygon(0.05, T, vw, l, n_vertices=32)
    assert len(small) <= 6
    area = lambda p: 0.5 * np.sum(p[:, 0] * np.roll(p[:, 1], -1) - np.roll(p[:, 0], -1) * p[:, 1])  # noqa: E731
    assert area(big) >= area(small)
    _polygon_checks(small, 0.0, 0.05, vw, l, True)


@pytest.mark.parametrize("kwargs, field", [
    (dict(eps=0.0), "eps"), (dict(eps=-1.0), "eps"), (dict(T=0.0), "T"), (dict(wheel_speed_limit=float("nan")),
                                                                        "wheel_speed_limit"),
    (dict(axle_track=-0.1), "axle_track"), (dict(n_vertices=2), "n_vertices")])
def test_bad_input_raises(kwargs, field):
    args = dict(eps=0.05, T=T, wheel_speed_limit=0.3, axle_track=0.09)
    args.update(kwargs)
    with pytest.raises(ValueError, match=field):
        nh.body_frame_polygon(**args)


# ----------------------------------------------------------------------------- properties
finite = st.floats(-1e3, 1e3, allow_nan=False)
positive = st.floats(1e-3, 10.0)


@settings(max_examples=200, deadline=None)
@given(theta=finite, eps=positive, T_=positive, vw=positive, l=positive, bi=st.booleans(), vx=finite, vy=finite,
       heading=finite)
def test_kinematic_functions_never_nan(theta, eps, T_, vw, l, bi, vx, vy, heading):
    v = nh.max_holonomic_speed(theta, eps, T_, vw, l, bi)
    assert np.isfinite(v) and 0 < v <= vw
    e = epsilon_for(np.array([vx, vy]), heading, T_, vw, l, bi)
    assert np.isfinite(e) and e >= 0
    assert np.isfinite(nh.tracking_error(math.hypot(vx, vy), theta, T_))
    assert np.isfinite(nh.optimal_linear_speed(math.hypot(vx, vy), nh.effective_angle(theta, bi)[0]))
    assert epsilon_for(np.zeros(2), heading, T_, vw, l, bi) == 0.0
