"""Voronoi coverage in a convex mission space: the cost H, its lower bound, the control law, Lloyd's step.

The paper's setting (Breitenmoser & Martinoli 2016, Sect. 3.1, after Cortés et al. 2004): the cost is
H(P) = Σ_i ∫_{V_i} ||q − p_i||² ρ(q) dq (eq. 1) over the Voronoi cells V_i of the generators clipped to the
mission space Q, and the preferred velocity descends it, v_i = 2 k M_i (c_i − p_i) (eq. 2), with M_i the
cell's mass and c_i its centroid; derivations in docs/algorithms.md "Coverage". The cells and their
moments come from ``covmj.control.voronoi``. Physics-free: importing this never loads MuJoCo.

| argument     | unit | meaning                                                                     |
|--------------|------|-----------------------------------------------------------------------------|
| points       | m    | (n, 2) generators, clamped into the region first                            |
| region       | m    | convex mission space: a ``geometry.ConvexPolygon``, shapely Polygon or vertices |
| density      | -    | None (ρ = 1), a number >= 0, or a vectorized ``rho(x, y)`` >= 0              |
| gain         | see ``coverage_velocity`` | k of the control law                              |
| max_speed    | m/s  | speed limit of the preferred velocities                                     |
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from shapely.geometry import Polygon

from covmj.geometry import ConvexPolygon, PolygonLike, convex_polygon, saturate
from covmj.control.voronoi import (Cells, Density, as_points, cell_moments, cell_polygons, check_density,
                                   check_subdivisions, moments, neighbor_sets, plain_moments, tessellate,
                                   voronoi_cells, voronoi_neighbors)

__all__ = [
    "ConvexPolygon",
    "CoverageState",
    "cell_moments",
    "centroids",
    "cost",
    "coverage_state",
    "coverage_velocity",
    "lloyd_step",
    "lower_bound",
    "voronoi_cells",
    "voronoi_neighbors",
]


_NO_NEIGHBOURS: frozenset[int] = frozenset()


@dataclass(frozen=True)
class CoverageState:
    """Everything one control tick needs from the tessellation, computed in one pass.

    | field      | shape  | unit  | meaning                                                     |
    |------------|--------|-------|-------------------------------------------------------------|
    | points     | (n, 2) | m     | generators after clamping into the region                   |
    | cells      | n      | -     | shapely Polygons, V_i ∩ Q, in input order (a partition of Q) |
    | masses     | (n,)   | m^2   | M_i = integral of rho over V_i (area for rho = 1)           |
    | centroids  | (n, 2) | m     | c_i (the generator itself for a zero-mass cell)             |
    | cell_costs | (n,)   | m^4   | integral over V_i of ||q - p_i||^2 rho                      |
    | cost       | float  | m^4   | H = sum of cell_costs (paper eq. 1)                          |
    | neighbors  | n sets | -     | Voronoi neighbours (cells sharing an edge of positive length) |
    """

    points: np.ndarray
    raw_cells: Cells = field(repr=False)  # the ragged arrays; ``cells`` builds shapely polygons on first use
    masses: np.ndarray
    centroids: np.ndarray
    cell_costs: np.ndarray
    cost: float
    neighbors: list[set[int]]

    @cached_property
    def cells(self) -> list[Polygon]:
        """The cells as shapely Polygons, built when first asked for (the control law never needs them)."""
        return cell_polygons(self.raw_cells)

    @property
    def gradient(self) -> np.ndarray:
        """dH/dp_i = 2 M_i (p_i - c_i), shape (n, 2)."""
        return 2.0 * self.masses[:, None] * (self.points - self.centroids)


def coverage_state(
    points: np.ndarray,
    region: PolygonLike,
    density: Density | float | None = None,
    *,
    subdivisions: int = 1,
    with_neighbors: bool = False,
) -> CoverageState:
    """Cells, masses, centroids and cost H of ``points`` in ``region`` with one tessellation.

    Args:
        points: (n, 2) generator positions (m); clamped into the region first.
        region: convex mission space (a ``geometry.ConvexPolygon``, shapely Polygon or (m, 2) vertices).
        density: None (rho = 1, exact moments), a number (constant rho) or a vectorized ``rho(x, y)``.
        subdivisions: quadrature refinement for a callable density (each fan triangle -> s^2 triangles).
        with_neighbors: also compute the Voronoi neighbour sets (else ``neighbors`` is a list of empty sets).
    """
    reg = convex_polygon(region, "region")
    given = as_points(points)
    density = check_density(density)
    subdivisions = check_subdivisions(subdivisions)
    plain = plain_moments(given, reg) if density is None and not with_neighbors else None
    if plain is not None:  # the per-tick case in one compiled call, the same bits as the general path
        pts = np.array(given, dtype=float, copy=True)  # what reg.clamp returns for points inside
        cells, masses, cents, costs = plain
    else:
        pts = reg.clamp(given)
        cells = tessellate(pts, reg, ridges=with_neighbors)
        masses, cents, costs = moments(cells, pts, density, subdivisions)
    # without neighbours, one shared empty set per cell (1000 fresh sets cost 2 ms a tick)
    nbrs = neighbor_sets(cells, len(pts), 1e-9 * reg.diameter) if with_neighbors else [_NO_NEIGHBOURS] * len(pts)
    return CoverageState(
        points=pts,
        raw_cells=cells,
        masses=masses,
        centroids=cents,
        cell_costs=costs,
        cost=float(np.sum(costs)),
        neighbors=nbrs,
    )


def centroids(
    points: np.ndarray, region: PolygonLike, density: Density | float | None = None, *, subdivisions: int = 1
) -> tuple[np.ndarray, np.ndarray]:
    """Centroids (n, 2) and masses (n,) of the Voronoi cells of ``points``."""
    st = coverage_state(points, region, density, subdivisions=subdivisions)
    return st.centroids, st.masses


def cost(points: np.ndarray, region: PolygonLike, density: Density | float | None = None, *, subdivisions: int = 1) -> float:
    """Coverage cost H of paper eq. (1) with f = d^2 (m^4 for rho = 1)."""
    return coverage_state(points, region, density, subdivisions=subdivisions).cost


def lower_bound(region: PolygonLike, n: int) -> float:
    """Hexagon-theorem lower bound 5 A^2 / (18 sqrt(3) n) on H for n points (rho = 1).

    Valid (Fejes Tóth; Newman 1982) for convex polygons with at most six sides. It is *not* a bound for
    every convex domain: a disc with n = 1 has H = A^2 / (2 pi) < 5 A^2 / (18 sqrt 3). A bound valid for any
    domain is A^2 / (2 pi n), 0.76 % weaker (docs/algorithms.md "Coverage"). Report H / lower_bound.
    """
    if not isinstance(n, (int, np.integer)) or isinstance(n, bool) or n < 1:
        raise ValueError(f"n: expected an integer >= 1, got {n!r}")
    reg = convex_polygon(region, "region")
    return 5.0 * reg.area**2 / (18.0 * np.sqrt(3.0) * int(n))


def coverage_velocity(
    points: np.ndarray,
    centroids: np.ndarray,
    masses: np.ndarray,
    gain: float,
    max_speed: float | np.ndarray,
    *,
    law: str = "gradient",
) -> np.ndarray:
    """Preferred velocities of the coverage control law, norm-clipped at each agent's speed.

    | argument        | unit              | meaning                                                    |
    |-----------------|-------------------|------------------------------------------------------------|
    | points          | m                 | (n, 2) positions p_i                                       |
    | centroids       | m                 | (n, 2) cell centroids c_i                                  |
    | masses          | m^2 (rho = 1)     | (n,) cell masses M_i                                       |
    | gain            | 1/(m^2 s) or 1/s  | k >= 0 (unit depends on ``law``)                           |
    | max_speed       | m/s               | scalar or (n,) speed limits; the result's norm is <= these |
    | law             | -                 | "gradient": paper eq. (2), v = -k dH/dp = 2 k M (c - p);   |
    |                 |                   | "centroid": Cortés et al. 2004, v = k (c - p)              |

    The default is the paper's law. Since M is an area, its k has unit 1/(m^2 s) and the speed scales with
    the cell size: choose k so that 2 k A/n is the wanted rate (1/s) for the deployed team; the saturation
    at ``max_speed`` keeps large early cells from commanding absurd speeds. ``law="centroid"`` gives
    a rate k (1/s) independent of the cell size. Both point along c - p, so both descend H.
    """
    if law not in ("gradient", "centroid"):
        raise ValueError(f"law: expected 'gradient' or 'centroid', got {law!r}")
    p = as_points(points, "points")
    c = as_points(centroids, "centroids")
    if c.shape != p.shape:
        raise ValueError(f"centroids: expected shape {p.shape}, got {c.shape}")
    m = np.asarray(masses, dtype=float)
    if m.shape != (len(p),):
        raise ValueError(f"masses: expected shape ({len(p)},), got {m.shape}")
    if not np.all(np.isfinite(m)) or np.any(m < 0):
        raise ValueError("masses: must be finite and >= 0")
    if not np.isfinite(gain) or gain < 0:
        raise ValueError(f"gain: expected a finite number >= 0, got {gain!r}")
    vmax = np.asarray(max_speed, dtype=float)
    if vmax.ndim == 0:
        vmax = np.full(len(p), float(vmax))
    if vmax.shape != (len(p),):
        raise ValueError(f"max_speed: expected a scalar or shape ({len(p)},), got {vmax.shape}")
    if not np.all(np.isfinite(vmax)) or np.any(vmax < 0):
        raise ValueError("max_speed: must be finite and >= 0")
    return law_velocity(p, c, m, gain, vmax, law)


def law_velocity(points: np.ndarray, centroids: np.ndarray, masses: np.ndarray, gain: float,
                 max_speed: np.ndarray, law: str) -> np.ndarray:
    """``coverage_velocity`` on arrays it would accept unchanged ((n, 2), (n, 2), (n,) and (n,) floats), unchecked.

    The per-tick entry (the coverage behaviours hand over their own cell moments).
    """
    v = gain * (centroids - points) if law == "centroid" else 2.0 * gain * masses[:, None] * (centroids - points)
    return saturate(v, max_speed)


def lloyd_step(
    points: np.ndarray, region: PolygonLike, step: float = 1.0, density: Density | float | None = None
) -> np.ndarray:
    """One (relaxed) Lloyd iteration p <- p + step (c - p).

    ``step`` in (0, 1] never increases H (each cell's cost is convex in its generator, then re-tessellating
    can only lower it); steps in (1, 2) over-relax and carry no such guarantee.
    """
    if not np.isfinite(step) or not 0.0 < step < 2.0:
        raise ValueError(f"step: expected a number in (0, 2), got {step!r}")
    st = coverage_state(points, region, density)
    return st.points + step * (st.centroids - st.points)
