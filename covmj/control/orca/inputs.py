"""Input validation and preparation for :mod:`covmj.control.orca` (shapes, ranges, polygons to lines)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

# Relative tolerance of the convexity / contains-zero checks (polygons come from float arithmetic).
_GEOM_TOL = 1e-9


@dataclass(frozen=True)
class Prepared:
    """Validated, contiguous float64 inputs of one ORCA step."""

    pos: np.ndarray
    vel: np.ndarray
    pref: np.ndarray
    radii: np.ndarray
    vmax: np.ndarray
    inv_tau: np.ndarray
    tau_obst: np.ndarray
    neighbor_dist: np.ndarray
    max_neighbors: np.ndarray
    inv_dt: float
    resp_mode: int
    resp_scalar: float
    resp_mat: np.ndarray
    border: np.ndarray
    border_radii: np.ndarray
    border_hard: bool
    vc_lines: np.ndarray
    vc_start: np.ndarray
    evade: bool
    evasion_horizon: np.ndarray


def _vectors(name: str, value: Any, n: int | None) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.ndim != 2 or arr.shape[1] != 2 or (n is not None and arr.shape[0] != n):
        want = "(n, 2)" if n is None else f"({n}, 2)"
        raise ValueError(f"{name}: expected an array of shape {want}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: contains NaN or infinite values")
    return np.ascontiguousarray(arr)


def _per_agent(name: str, value: Any, n: int, *, positive: bool) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.shape != (n,):
        raise ValueError(f"{name}: expected a scalar or shape ({n},), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: contains NaN or infinite values")
    if positive and np.any(arr <= 0.0):
        raise ValueError(f"{name}: expected values > 0")
    if not positive and np.any(arr < 0.0):
        raise ValueError(f"{name}: expected values >= 0")
    return np.ascontiguousarray(arr)


def _max_neighbors(value: Any, n: int) -> np.ndarray:
    arr = np.asarray(value)
    if arr.ndim == 0:
        arr = np.full(n, arr)
    if arr.shape != (n,):
        raise ValueError(f"max_neighbors: expected an int or shape ({n},), got {arr.shape}")
    if arr.dtype.kind not in "iub" and not (arr.dtype.kind == "f" and np.all(np.isfinite(arr))
                                            and np.all(arr == np.round(arr))):
        raise ValueError("max_neighbors: expected non-negative integers")
    out = arr.astype(np.int64)
    if np.any(out < 0):
        raise ValueError("max_neighbors: expected non-negative integers")
    return np.ascontiguousarray(out)


def _responsibility(value: Any, n: int) -> tuple[int, float, np.ndarray]:
    if value is None:
        return 0, 0.5, np.zeros((1, 1))
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        a = float(arr)
        if not (0.0 <= a <= 1.0):  # also rejects NaN
            raise ValueError(f"responsibility: expected a value in [0, 1], got {a}")
        return 0, a, np.zeros((1, 1))
    if arr.shape != (n, n):
        raise ValueError(f"responsibility: expected a scalar or shape ({n}, {n}), got {arr.shape}")
    if not np.all((arr >= 0.0) & (arr <= 1.0)):
        raise ValueError("responsibility: expected values in [0, 1] (no NaN)")
    return 1, 0.0, np.ascontiguousarray(arr)


def convex_ccw(name: str, polygon: Any) -> np.ndarray:
    """Return the vertices (k, 2) of a convex polygon in counter-clockwise order.

    Accepts a shapely Polygon or a (k, 2) array in any orientation, closed or not; drops repeated
    and collinear vertices. Raises ValueError naming ``name`` if it is not a convex polygon.
    """
    if hasattr(polygon, "exterior"):
        if len(getattr(polygon, "interiors", [])) > 0:
            raise ValueError(f"{name}: expected a convex polygon without holes")
        polygon = np.asarray(polygon.exterior.coords, dtype=float)
    pts = np.asarray(polygon, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise ValueError(f"{name}: expected a polygon as a (k, 2) array, got shape {pts.shape}")
    if not np.all(np.isfinite(pts)):
        raise ValueError(f"{name}: contains NaN or infinite values")
    scale = max(float(np.max(np.abs(pts))) if pts.size else 0.0, 1e-300)
    # Drop consecutive duplicates (including the closing vertex).
    step = np.hypot(*(pts - np.roll(pts, 1, axis=0)).T) if len(pts) else np.zeros(0)
    pts = pts[step > _GEOM_TOL * scale].reshape(-1, 2)
    if len(pts) < 3:
        raise ValueError(f"{name}: expected a polygon with at least 3 distinct vertices")
    area2 = float(np.sum(pts[:, 0] * np.roll(pts[:, 1], -1) - np.roll(pts[:, 0], -1) * pts[:, 1]))
    if abs(area2) <= _GEOM_TOL * scale * scale:
        raise ValueError(f"{name}: polygon has zero area")
    if area2 < 0.0:
        pts = pts[::-1]
    e1 = np.roll(pts, -1, axis=0) - pts
    e0 = pts - np.roll(pts, 1, axis=0)
    turn = e0[:, 0] * e1[:, 1] - e0[:, 1] * e1[:, 0]
    if np.any(turn < -_GEOM_TOL * scale * scale):
        raise ValueError(f"{name}: polygon is not convex")
    pts = pts[turn > _GEOM_TOL * scale * scale]  # drop collinear vertices
    # A convex polygon turns once: the edge angles must sum to 2π (rejects self-intersecting stars).
    e = np.roll(pts, -1, axis=0) - pts
    ang = np.arctan2(e[:, 1], e[:, 0])
    total = np.sum(np.mod(np.roll(ang, -1) - ang, 2 * np.pi))
    if abs(total - 2 * np.pi) > 1e-6:
        raise ValueError(f"{name}: polygon is not convex (self-intersecting)")
    return np.ascontiguousarray(pts)


class ConvexPolygon:
    """A convex polygon validated once (CCW vertices, no repeats); ``rotated`` keeps it valid.

    Pass it in ``velocity_constraints`` to skip re-validating a polygon that only turns with its robot
    (the S_AHV polygon at each heading) every control tick.
    """

    __slots__ = ("vertices",)

    def __init__(self, polygon: Any, name: str = "polygon", *, _trusted: np.ndarray | None = None) -> None:
        self.vertices = _trusted if _trusted is not None else convex_ccw(name, polygon)

    def rotated(self, angle: float) -> "ConvexPolygon":
        """The polygon turned by ``angle`` (rad) about the origin (a rotation keeps it convex and CCW)."""
        c, s = np.cos(angle), np.sin(angle)
        return ConvexPolygon(None, _trusted=np.ascontiguousarray(self.vertices @ np.array([[c, s], [-s, c]])))


def polygon_lines(vertices: np.ndarray) -> np.ndarray:
    """Return the edges of a CCW polygon as lines ``[px, py, dx, dy]`` (inside = left of d)."""
    nxt = np.roll(vertices, -1, axis=0)
    d = nxt - vertices
    d = d / np.linalg.norm(d, axis=1)[:, None]
    return np.ascontiguousarray(np.hstack([vertices, d]))


def _velocity_constraints(value: Any, n: int) -> tuple[np.ndarray, np.ndarray]:
    start = np.zeros(n + 1, dtype=np.int64)
    if value is None:
        return np.zeros((0, 4)), start
    if len(value) != n:
        raise ValueError(f"velocity_constraints: expected a sequence of {n} entries, got {len(value)}")
    blocks = []
    for i, poly in enumerate(value):
        if poly is None:
            start[i + 1] = start[i]
            continue
        name = f"velocity_constraints[{i}]"
        verts = poly.vertices if isinstance(poly, ConvexPolygon) else convex_ccw(name, poly)
        lines = polygon_lines(verts)
        # 0 must be admissible (standing still is always possible), so LP3 has a feasible hard set.
        inside = lines[:, 2] * (0.0 - lines[:, 1]) - lines[:, 3] * (0.0 - lines[:, 0])
        scale = float(np.max(np.abs(verts)))
        if np.any(inside < -1e-9 * scale):
            raise ValueError(f"{name}: polygon must contain the zero velocity")
        blocks.append(lines)
        start[i + 1] = start[i] + len(lines)
    vc = np.vstack(blocks) if blocks else np.zeros((0, 4))
    return np.ascontiguousarray(vc), start


def prepare(positions: Any, velocities: Any, pref_velocities: Any, radii: Any, max_speeds: Any, *,
            time_horizon: Any, time_step: Any, neighbor_dist: Any, max_neighbors: Any,
            responsibility: Any = None, time_horizon_obst: Any = None, mission_space: Any = None,
            velocity_constraints: Any = None, border_radii: Any = None, border_hard: Any = True,
            evasion_horizon: Any = None) -> Prepared:
    """Validate every argument of :func:`covmj.control.orca.solve` (ValueError naming the argument)."""
    pos = _vectors("positions", positions, None)
    n = pos.shape[0]
    vel = _vectors("velocities", velocities, n)
    pref = _vectors("pref_velocities", pref_velocities, n)
    r = _per_agent("radii", radii, n, positive=False)
    vmax = _per_agent("max_speeds", max_speeds, n, positive=False)
    tau = _per_agent("time_horizon", time_horizon, n, positive=True)
    tau_obst = tau if time_horizon_obst is None else _per_agent(
        "time_horizon_obst", time_horizon_obst, n, positive=True)
    dt = np.asarray(time_step, dtype=float)
    if dt.ndim != 0 or not np.isfinite(dt) or dt <= 0.0:
        raise ValueError(f"time_step: expected a finite scalar > 0, got {time_step!r}")
    nd = _per_agent("neighbor_dist", neighbor_dist, n, positive=False)
    maxn = _max_neighbors(max_neighbors, n)
    mode, scalar, mat = _responsibility(responsibility, n)
    border = np.zeros((0, 4)) if mission_space is None else polygon_lines(
        convex_ccw("mission_space", mission_space))
    rb = r if border_radii is None else _per_agent("border_radii", border_radii, n, positive=False)
    if not isinstance(border_hard, (bool, np.bool_)):
        raise ValueError(f"border_hard: expected a bool, got {border_hard!r}")
    vc, start = _velocity_constraints(velocity_constraints, n)
    evade = evasion_horizon is not None
    horizon = tau if not evade else _per_agent("evasion_horizon", evasion_horizon, n, positive=True)
    return Prepared(pos, vel, pref, r, vmax, np.ascontiguousarray(1.0 / tau),
                    np.ascontiguousarray(tau_obst), nd, maxn, float(1.0 / dt), mode, scalar, mat,
                    border, rb, bool(border_hard), vc, start, evade, horizon)
