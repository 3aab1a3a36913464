"""Non-holonomic ORCA for differential drives: tracking error, allowed holonomic velocities S_AHV.

After Alonso-Mora, Breitenmoser, Rufli, Beardsley, Siegwart (DARS 2010): a differential drive tracks a
holonomic velocity v_H by the arc ω = θ/T at the optimal speed v* = v_H (θ/2) cot(θ/2) (θ the angle of
v_H to the heading, or to heading + π when reversing is closer: ``bidirectional``, covmj's default),
within an error ε = v_H T |sin(θ/2)|; avoidance then treats it as holonomic with radius r + ε and
restricts v_H to S_AHV, the velocities it can track within ε under the wheel limit |v| + (l/2)|ω| ≤ v_w.
``max_holonomic_speed`` is S_AHV's boundary (cases A–D), ``allowed_velocity_polygon`` a convex polygon
inscribed in it. Derivations: docs/algorithms.md "Non-holonomic ORCA". Never imports MuJoCo.

| symbol / argument     | unit  | meaning                                                         |
|-----------------------|-------|-----------------------------------------------------------------|
| ``v_h``               | m/s   | holonomic speed |v_H| (or a (..., 2) velocity where stated)       |
| ``theta``             | rad   | angle of v_H relative to the heading, in (−π, π]                 |
| ``T``                 | s     | time to heading (collvoid default 0.4 s)                         |
| ``eps``               | m     | allowed tracking error ε                                         |
| ``wheel_speed_limit`` | m/s   | linear wheel rim speed limit v_w = wheel radius × max wheel speed |
| ``axle_track``        | m     | distance l between the wheels                                    |
| ``bidirectional``     | -     | the robot may reverse (S_AHV is then point-symmetric)            |
"""


from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from covmj.geometry import signed_area2, wrap_angle

__all__ = [
    "allowed_velocity_polygon",
    "arc_tracking_error",
    "body_frame_polygon",
    "contains",
    "effective_angle",
    "max_holonomic_speed",
    "optimal_linear_speed",
    "tracking_error",
]

_TINY_ANGLE = 1e-9  # |θ| below this is "straight ahead" (case A)


# ----------------------------------------------------------------------------- validation
def _positive(value: float, name: str, unit: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected a number in {unit}, got {value!r}") from None
    if not math.isfinite(v) or v <= 0.0:
        raise ValueError(f"{name}: expected a finite value > 0 {unit}, got {value!r}")
    return v


def positive_array(value: object, name: str, unit: str) -> np.ndarray:
    a = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(a)) or np.any(a <= 0.0):
        raise ValueError(f"{name}: expected finite values > 0 {unit}, got {value!r}")
    return a


def finite_array(value: object, name: str, unit: str) -> np.ndarray:
    a = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: expected finite values in {unit}, got {value!r}")
    return a


# ----------------------------------------------------------------------------- small helpers
def _sinc(x: np.ndarray) -> np.ndarray:
    """sin(x)/x with the x → 0 limit (numpy's sinc is sin(πx)/(πx))."""
    return np.sinc(x / np.pi)


def effective_angle(theta: np.ndarray | float, bidirectional: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Return (θ_eff, direction): the angle to track and +1 (forward) / −1 (reverse).

    Forward only: θ_eff = wrap(θ), direction +1. Bidirectional: when |θ| > π/2 the robot drives in
    reverse, θ_eff = wrap(θ − π) ∈ (−π/2, π/2), direction −1 (|θ| = π/2 exactly stays forward).
    """
    return effective_angle_unchecked(finite_array(theta, "theta", "rad"), bidirectional)


def effective_angle_unchecked(theta: np.ndarray, bidirectional: bool) -> tuple[np.ndarray, np.ndarray]:
    """``effective_angle`` for finite float arrays, unchecked: the per-tick path of ``covmj.control.tracking``."""
    th = wrap_angle(theta)
    if not bidirectional:
        return th, np.ones_like(th)
    back = np.abs(th) > np.pi / 2
    return np.where(back, wrap_angle(th - np.pi), th), np.where(back, -1.0, 1.0)


def tracking_error(v_h: np.ndarray | float, theta: np.ndarray | float, T: float) -> np.ndarray:
    """Return ε = v_H T |sin(θ/2)| (m), the maximum error of the unsaturated arc law (vectorized)."""
    T = _positive(T, "T", "s")
    return np.abs(np.asarray(v_h, dtype=float)) * T * np.abs(np.sin(np.asarray(theta, dtype=float) / 2))


def optimal_linear_speed(v_h: np.ndarray | float, theta: np.ndarray | float) -> np.ndarray:
    """Return v* = v_H (θ/2) cot(θ/2) (m/s), the arc speed minimising the error; θ → 0 gives v_H."""
    half = np.asarray(theta, dtype=float) / 2
    # (θ/2) cot(θ/2) = cos(θ/2) / sinc(θ/2): no 0/0 at θ = 0, and 0 at θ = ±π.
    return np.asarray(v_h, dtype=float) * np.cos(half) / _sinc(half)


def arc_tracking_error(t: np.ndarray | float, v_h: float, theta: float, T: float,
                       v: float | None = None) -> np.ndarray:
    """Return the exact error |p(t) − v_H t û(θ)| (m) of the arc-then-straight maneuver at times ``t``.

    The robot drives ω = θ/T at linear speed ``v`` (default v*) for t ≤ T, then straight at v_H
    (heading now along v_H). The ideal holonomic path starts at the same point. For tests and plots.
    """
    T = _positive(T, "T", "s")
    t = np.asarray(t, dtype=float)
    speed = float(optimal_linear_speed(v_h, theta)) if v is None else float(v)
    omega = theta / T
    ta = np.minimum(t, T)
    # arc displacement (v/ω)(sin ωt, 1 − cos ωt) written with sinc for ω → 0
    px = speed * ta * _sinc(omega * ta)
    py = speed * ta * (omega * ta / 2) * _sinc(omega * ta / 2) ** 2
    tb = np.maximum(t - T, 0.0)
    px = px + v_h * tb * math.cos(theta)
    py = py + v_h * tb * math.sin(theta)
    return np.hypot(px - v_h * t * math.cos(theta), py - v_h * t * math.sin(theta))


# ----------------------------------------------------------------------------- S_AHV boundary
def max_holonomic_speed(theta: np.ndarray | float, eps: float, T: float, wheel_speed_limit: float,
                        axle_track: float, bidirectional: bool = True) -> np.ndarray:
    """Return V_H,max(θ) (m/s): the top holonomic speed at angle θ tracked within ``eps``.

    Cases A–D of the module docstring, evaluated elementwise (all arguments broadcast); always in
    (0, v_w] for ε > 0.
    """
    eps = positive_array(eps, "eps", "m")
    T = positive_array(T, "T", "s")
    vw = positive_array(wheel_speed_limit, "wheel_speed_limit", "m/s")
    l = positive_array(axle_track, "axle_track", "m")
    th, _ = effective_angle(theta, bidirectional)
    a = np.abs(th)
    omega_max = 2 * vw / l
    omega = a / T
    turn_in_place = omega > omega_max  # case D
    v_lim = np.maximum(vw - 0.5 * l * np.minimum(omega, omega_max), 0.0)  # v_max,ω

    s_half = np.sin(a / 2)
    with np.errstate(divide="ignore"):
        v_b = np.where(s_half > 0, eps / (T * s_half), np.inf)  # case B (inf at θ = 0: case A)
    v_b = np.minimum(v_b, vw)
    saturated = optimal_linear_speed(v_b, a) > v_lim  # case C: v* would exceed v_max,ω
    disc = (eps / T) ** 2 - v_lim ** 2 * (_sinc(a / 2) ** 2 - _sinc(a) ** 2)
    v_c = v_lim * _sinc(a) + np.sqrt(np.maximum(disc, 0.0))
    v_d = eps * omega_max / np.maximum(a, _TINY_ANGLE)
    out = np.where(turn_in_place, v_d, np.where(saturated, v_c, v_b))
    return np.minimum(out, vw)


def contains(vel: np.ndarray, heading: np.ndarray | float, eps: float, T: float, wheel_speed_limit: float,
             axle_track: float, bidirectional: bool = True, tol: float = 1e-12) -> np.ndarray:
    """Return whether world-frame velocities ``vel`` (..., 2) lie in the exact S_AHV (bool array)."""
    v = finite_array(vel, "vel", "m/s")
    if v.shape[-1:] != (2,):
        raise ValueError(f"vel: expected shape (..., 2), got {v.shape}")
    speed = np.hypot(v[..., 0], v[..., 1])
    theta = np.arctan2(v[..., 1], v[..., 0]) - finite_array(heading, "heading", "rad")
    vmax = max_holonomic_speed(theta, eps, T, wheel_speed_limit, axle_track, bidirectional)
    return speed <= vmax + tol


# ----------------------------------------------------------------------------- inscribed polygon
def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def _area(p: np.ndarray) -> float:
    return 0.5 * signed_area2(p)


def _clip(poly: np.ndarray, point: np.ndarray, direction: np.ndarray) -> np.ndarray:
    """Keep the part of ``poly`` left of the line ``point + t direction`` (Sutherland–Hodgman, one edge).

    Exact for our polygons: they are star-shaped about the origin and the origin is on the kept side,
    so the result is star-shaped too (one piece, no bridges). Not ``geometry.clip_halfplane``: the
    cut passes through a vertex of ``poly``, and this form gives that vertex a side of exactly 0 (kept),
    where ``normal @ q - offset`` rounds it either way and convexification can then cycle.
    """
    s = _cross(direction, poly - point)  # > 0: left (kept)
    out: list[np.ndarray] = []
    n = len(poly)
    for k in range(n):
        a, b, sa, sb = poly[k], poly[(k + 1) % n], s[k], s[(k + 1) % n]
        if sa >= 0:
            out.append(a)
        if (sa >= 0) != (sb >= 0):
            out.append(a + (b - a) * (sa / (sa - sb)))
    return np.array(out)


def _clean(poly: np.ndarray, tol: float) -> np.ndarray:
    """Drop repeated and collinear vertices (|sin of the turn angle| ≤ tol)."""
    while len(poly) > 3:
        prev, nxt = np.roll(poly, 1, axis=0), np.roll(poly, -1, axis=0)
        seg = np.hypot(*(poly - prev).T) * np.hypot(*(nxt - poly).T)
        flat = np.abs(_cross(poly - prev, nxt - poly)) <= tol * seg
        if not flat.any() or (~flat).sum() < 3:
            return poly
        poly = poly[~flat]
    return poly


def _convexify(poly: np.ndarray) -> np.ndarray:
    """Cut a star-shaped CCW polygon down to a convex one inside it.

    While a reflex vertex remains, take the reflex vertex nearest the origin (the deepest dent) and cut
    with a line through it, keeping the origin's side. Candidate directions: its two edges, their
    bisector and the perpendicular to its radius; the cut that keeps the most area wins. A line through
    a reflex vertex with a direction between its edges' keeps the origin strictly inside (the origin is
    left of both edges), and every cut turns that vertex convex and adds only convex vertices, so the
    loop ends.
    """
    for _ in range(4 * len(poly)):
        poly = _clean(poly, 1e-12)
        prev, nxt = np.roll(poly, 1, axis=0), np.roll(poly, -1, axis=0)
        d_in, d_out = poly - prev, nxt - poly
        d_in = d_in / np.hypot(*d_in.T)[:, None]
        d_out = d_out / np.hypot(*d_out.T)[:, None]
        reflex = np.flatnonzero(_cross(d_in, d_out) < -1e-12)
        if len(reflex) == 0:
            return poly
        k = reflex[np.argmin(np.hypot(*poly[reflex].T))]
        p = poly[k]
        bis = d_in[k] + d_out[k]
        tangent = np.array([-p[1], p[0]])
        best, best_area = None, -1.0
        for d in (d_in[k], d_out[k], bis, tangent):
            d = d / np.hypot(*d)
            if _cross(d, -p) <= 0:  # origin would not be on the kept side
                continue
            cut = _clip(poly, p, d)
            if len(cut) >= 3 and _area(cut) > best_area:
                best, best_area = cut, _area(cut)
        if best is None:  # unreachable for star-shaped input; fail safe rather than loop
            raise RuntimeError("S_AHV polygon: no admissible cut at a reflex vertex")
        poly = best
    raise RuntimeError("S_AHV polygon: convexification did not terminate")


def _decimate(poly: np.ndarray, n_vertices: int) -> np.ndarray:
    """Drop vertices of a convex polygon, least area lost first, down to ``n_vertices``.

    The hull of a subset of a convex polygon's vertices lies inside it, so this never leaves the set.
    Each round drops up to 1/8 of the vertices, cheapest first and never two neighbours (so each loss
    is exact); a removal that would bring an edge within 1e-9 of the origin is skipped.
    """
    poly = poly.copy()
    while len(poly) > n_vertices:
        prev, nxt = np.roll(poly, 1, axis=0), np.roll(poly, -1, axis=0)
        loss = 0.5 * _cross(poly - prev, nxt - poly)
        chord = nxt - prev  # the new edge prev -> nxt must keep the origin strictly left of it
        margin = _cross(chord, -prev) / np.maximum(np.hypot(chord[:, 0], chord[:, 1]), 1e-300)
        loss = np.where(margin > 1e-9, loss, np.inf)
        budget = max(1, min(len(poly) - n_vertices, len(poly) // 8))
        drop = np.zeros(len(poly), dtype=bool)
        taken = 0
        for k in np.argsort(loss, kind="stable"):
            if taken == budget or not np.isfinite(loss[k]):
                break
            if drop[k - 1] or drop[(k + 1) % len(poly)]:
                continue
            drop[k] = True
            taken += 1
        if taken == 0:
            break
        poly = poly[~drop]
    return poly


def _kink_angles(eps: float, T: float, vw: float, l: float, bidirectional: bool) -> np.ndarray:
    """Angles in [−π, π) where V_H,max(θ) has a corner: case borders, the top-speed cap, ±π/2, π."""
    edge = 2 * vw / l * T  # |θ| = ω_max T: B/C meets D
    base = [0.0, edge, -edge, np.pi / 2, -np.pi / 2, -np.pi]
    if bidirectional:
        base += [edge - np.pi, np.pi - edge]
    # where the cap v_w starts or ends: bisect the grid cells where "r < v_w" flips
    grid = np.linspace(-np.pi, np.pi, 2049)
    below = max_holonomic_speed(grid, eps, T, vw, l, bidirectional) < vw
    cells = np.flatnonzero(below[:-1] != below[1:])
    lo, hi = grid[cells], grid[cells + 1]
    lo_below = below[cells]
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        m_below = max_holonomic_speed(mid, eps, T, vw, l, bidirectional) < vw
        same = m_below == lo_below
        lo, hi = np.where(same, mid, lo), np.where(same, hi, mid)
    angles = wrap_angle(np.concatenate([np.array(base), lo, hi]))
    return np.unique(np.where(angles >= np.pi, angles - 2 * np.pi, angles))


def _radial(poly: np.ndarray, phi: np.ndarray) -> np.ndarray:
    """Distance from the origin to the boundary of a convex polygon (origin inside) along angles ``phi``."""
    d = np.roll(poly, -1, axis=0) - poly
    normal = np.stack([d[:, 1], -d[:, 0]], axis=1) / np.hypot(d[:, 0], d[:, 1])[:, None]  # outward (CCW)
    support = np.sum(normal * poly, axis=1)  # > 0: origin inside
    cos = np.stack([np.cos(phi), np.sin(phi)], axis=1) @ normal.T  # (m, k)
    with np.errstate(divide="ignore"):
        t = np.where(cos > 0, support[None, :] / cos, np.inf)
    return t.min(axis=1)


@lru_cache(maxsize=256)
def _body_frame_polygon_cached(eps: float, T: float, vw: float, l: float, bidirectional: bool,
                               n_vertices: int, n_samples: int) -> np.ndarray:
    kinks = _kink_angles(eps, T, vw, l, bidirectional)
    phi = np.unique(np.concatenate([np.linspace(-np.pi, np.pi, n_samples, endpoint=False), kinks]))
    rho = max_holonomic_speed(phi, eps, T, vw, l, bidirectional)
    star = rho[:, None] * np.stack([np.cos(phi), np.sin(phi)], axis=1)
    poly = _decimate(_convexify(star), n_vertices)

    # Compare the polygon's radial function with the exact one on a fine angle grid that includes every
    # corner of V_H,max and every vertex (the sampled star's chords can sag outside a concave stretch);
    # scale the polygon about the origin by the worst ratio.
    check = np.concatenate([np.linspace(-np.pi, np.pi, 8192, endpoint=False), kinks,
                            np.arctan2(poly[:, 1], poly[:, 0])])
    ratio = max_holonomic_speed(check, eps, T, vw, l, bidirectional) / _radial(poly, check)
    poly = poly * (min(1.0, float(ratio.min())) * (1 - 1e-9))
    poly.setflags(write=False)
    return poly


def body_frame_polygon(eps: float, T: float, wheel_speed_limit: float, axle_track: float, *,
                       bidirectional: bool = True, n_vertices: int = 16, n_samples: int = 360) -> np.ndarray:
    """Return a convex CCW polygon (k, 2), k ≤ ``n_vertices``, inscribed in S_AHV for heading 0 (m/s).

    Construction (each step stays inside the previous set):
    1. ``n_samples`` radial samples V_H,max(φ_k) û(φ_k) at equal angles plus the corners of V_H,max
       (case borders |θ| = ω_max T, the ends of the top-speed cap, 0, ±π/2, π): a star-shaped polygon
       whose vertices lie on the exact boundary.
    2. Convexify by cutting at reflex vertices (``_convexify``): S_AHV has dents, e.g. at ±π/2 where the
       forward and reverse branches meet (bidirectional) or behind the robot (forward only); a cut there
       gives collvoid's lateral strip / rear line, chosen by area.
    3. Keep the ``n_vertices`` vertices that preserve the most area (hull of a subset of a convex
       polygon's vertices: inside it).
    4. Compare the polygon's radial function with V_H,max on 8192 angles plus all corners and vertices;
       scale about the origin by the worst ratio if it pokes out (this removes the sag of step 1's
       chords), and by 1 − 1e-9. Between check angles both radial functions are smooth, so what a
       finer check could still find is of second order in the 0.04° spacing.
    The result contains the origin strictly (V_H,max > 0 everywhere for ε > 0). Cached per argument set;
    the returned array is read-only.
    """
    eps = _positive(eps, "eps", "m")
    T = _positive(T, "T", "s")
    vw = _positive(wheel_speed_limit, "wheel_speed_limit", "m/s")
    l = _positive(axle_track, "axle_track", "m")
    if not isinstance(n_vertices, (int, np.integer)) or n_vertices < 3:
        raise ValueError(f"n_vertices: expected an int >= 3, got {n_vertices!r}")
    if not isinstance(n_samples, (int, np.integer)) or n_samples < 8:
        raise ValueError(f"n_samples: expected an int >= 8, got {n_samples!r}")
    return _body_frame_polygon_cached(eps, T, vw, l, bool(bidirectional), int(n_vertices), int(n_samples))


def allowed_velocity_polygon(heading: float, eps: float, T: float, wheel_speed_limit: float,
                             axle_track: float, *, bidirectional: bool = True, n_vertices: int = 16,
                             n_samples: int = 360) -> np.ndarray:
    """Return the convex CCW polygon (k, 2) inscribed in S_AHV, in world-frame velocity space (m/s).

    ``body_frame_polygon`` rotated by ``heading`` (rad); it contains the origin. Feed it to
    ``orca.solve(velocity_constraints=...)``.
    """
    h = float(finite_array(heading, "heading", "rad"))
    body = body_frame_polygon(eps, T, wheel_speed_limit, axle_track, bidirectional=bidirectional,
                              n_vertices=n_vertices, n_samples=n_samples)
    c, s = math.cos(h), math.sin(h)
    return body @ np.array([[c, s], [-s, c]])
