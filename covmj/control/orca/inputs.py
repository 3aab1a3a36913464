"""ORCA's inputs: the run's parameters, validated once, and the per-tick state, packed for the kernel.

``parameters(...)`` checks everything constant in a run and returns a frozen :class:`Parameters`
(RVO2's ``setAgentDefaults``); ``pack_state`` turns one tick's state into kernel arrays and checks
nothing; ``checked_state`` is the same with the checks, for the public :func:`covmj.control.orca.solve`.
"""

from __future__ import annotations

import inspect
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from covmj.control.orca.kernels import KernelParams
from covmj.geometry import ConvexPolygon, convex_polygon

#: Solvers a :class:`Parameters` may select: RVO2's linear programs, or the OSQP cross-check.
SOLVERS = ("lp", "qp")


@dataclass(frozen=True, eq=False)
class Parameters:
    """Everything constant in an ORCA run, validated by :func:`parameters`; the per-tick path trusts it.

    Per-agent fields are (n,) float64 arrays (``max_neighbors`` int64); see the module docstring of
    :mod:`covmj.control.orca` for units.
    """

    n: int
    radii: np.ndarray
    max_speeds: np.ndarray
    time_horizon: np.ndarray
    time_horizon_obst: np.ndarray
    time_step: float
    neighbor_dist: np.ndarray
    max_neighbors: np.ndarray
    mission_space: ConvexPolygon | None
    border_radii: np.ndarray
    border_hard: bool
    evasion_horizon: np.ndarray | None
    #: (n,) s, how long cooperative neighbours count in the evasion planner's scores (0: not at all).
    evasion_cooperative: np.ndarray
    solver: str
    #: The mission space's edges as kernel lines (m, 4); (0, 4) without one.
    border_lines: np.ndarray
    #: What :func:`covmj.control.orca.kernels.solve_all` takes from the parameters, built once.
    kernel: KernelParams

    def replaced(self, **changes: Any) -> "Parameters":
        """A copy with the named fields changed and validated again (e.g. ``solver="qp"``); the others,
        ``border_radii`` included, keep their values."""
        kept = {name: getattr(self, name) for name in inspect.signature(parameters).parameters if name != "n"}
        return parameters(self.n, **{**kept, **changes})


@dataclass(frozen=True, eq=False)
class State:
    """One tick's kernel inputs: contiguous float64 arrays; α as (mode, scalar, matrix)."""

    pos: np.ndarray
    vel: np.ndarray
    pref: np.ndarray
    resp_mode: int  # 0: one α for all pairs (``resp_scalar``); 1: the matrix ``resp_mat``
    resp_scalar: float
    resp_mat: np.ndarray
    vc_lines: np.ndarray  # stacked velocity-polygon lines, agent i owns rows vc_start[i]:vc_start[i+1]
    vc_start: np.ndarray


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


def parameters(n: int, radii: Any, max_speeds: Any, *, time_horizon: Any, time_step: float,
               neighbor_dist: Any, max_neighbors: Any, time_horizon_obst: Any = None,
               mission_space: Any = None, border_radii: Any = None, border_hard: bool = True,
               evasion_horizon: Any = None, evasion_cooperative: Any = 0.0, solver: str = "lp") -> Parameters:
    """Validate the constant inputs of ``n`` agents once (one-line ValueError naming the field)."""
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 0:
        raise ValueError(f"n: expected an integer >= 0, got {n!r}")
    n = int(n)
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
    region = None if mission_space is None else convex_polygon(mission_space, "mission_space")
    border = np.zeros((0, 4)) if region is None else region.lines
    rb = r if border_radii is None else _per_agent("border_radii", border_radii, n, positive=False)
    if not isinstance(border_hard, (bool, np.bool_)):
        raise ValueError(f"border_hard: expected a bool, got {border_hard!r}")
    horizon = None if evasion_horizon is None else _per_agent("evasion_horizon", evasion_horizon, n,
                                                              positive=True)
    co_horizon = _per_agent("evasion_cooperative", evasion_cooperative, n, positive=False)
    if solver not in SOLVERS:
        raise ValueError(f"solver: expected one of {SOLVERS}, got {solver!r}")
    if solver == "qp" and horizon is not None:
        raise ValueError("evasion_horizon: the 'qp' solver is ORCA alone; pass None")
    # The kernel never reads the horizon without evasion; any (n,) array fills the slot.
    kernel = KernelParams(radii=r, max_speeds=vmax, inv_tau=np.ascontiguousarray(1.0 / tau), tau_obst=tau_obst,
                          neighbor_dist=nd, max_neighbors=maxn, border_radii=rb,
                          evasion_horizon=tau if horizon is None else horizon, border=border, inv_dt=float(1.0 / dt),
                          border_hard=bool(border_hard), evade=horizon is not None, evasion_cooperative=co_horizon)
    return Parameters(n=n, radii=r, max_speeds=vmax, time_horizon=tau, time_horizon_obst=tau_obst,
                      time_step=float(dt), neighbor_dist=nd, max_neighbors=maxn, mission_space=region,
                      border_radii=rb, border_hard=bool(border_hard), evasion_horizon=horizon,
                      evasion_cooperative=co_horizon, solver=solver,
                      border_lines=border, kernel=kernel)


def velocity_polygon(value: Any, name: str = "velocity polygon") -> ConvexPolygon:
    """Validate an admissible-velocity polygon: convex and containing 0 (standing still is possible,
    so LP3 always has a feasible hard set). Rotations of the result keep both properties."""
    poly = convex_polygon(value, name)
    scale = float(np.max(np.abs(poly.vertices)))
    if np.any(poly.offsets > 1e-9 * scale):  # inside iff normals @ q >= offsets; q = 0 gives 0
        raise ValueError(f"{name}: polygon must contain the zero velocity")
    return poly


def _responsibility(value: Any) -> tuple[int, float, np.ndarray]:
    if value is None:
        return 0, 0.5, np.zeros((1, 1))
    if np.ndim(value) == 0:
        return 0, float(value), np.zeros((1, 1))
    return 1, 0.0, np.ascontiguousarray(value, dtype=float)


@dataclass(frozen=True, eq=False)
class VelocityLines:
    """Velocity polygons already in the kernel's form: ``lines`` (rows [px, py, dx, dy]) of which agent i owns
    ``start[i]:start[i + 1]``, as :func:`pack_state` builds them from polygons (a caller that turns many
    polygons per tick, the simulation, stacks them itself without making a polygon object per agent)."""

    lines: np.ndarray
    start: np.ndarray


def _velocity_lines(polygons: Sequence[ConvexPolygon | None] | VelocityLines | None,
                    n: int) -> tuple[np.ndarray, np.ndarray]:
    if isinstance(polygons, VelocityLines):
        return polygons.lines, polygons.start
    start = np.zeros(n + 1, dtype=np.int64)
    if polygons is None:
        return np.zeros((0, 4)), start
    blocks = [p.vertices for p in polygons if p is not None]
    if not blocks:
        return np.zeros((0, 4)), start
    start[1:] = np.cumsum([0 if p is None else len(p.vertices) for p in polygons])
    # ConvexPolygon.lines for all polygons at once (the same arithmetic row by row).
    verts = np.concatenate(blocks)
    nxt = np.arange(1, len(verts) + 1)
    ends = start[1:][np.diff(start) > 0]
    nxt[ends - 1] = start[:-1][np.diff(start) > 0]
    d = verts[nxt] - verts
    d = d / np.linalg.norm(d, axis=1)[:, None]
    return np.ascontiguousarray(np.hstack([verts, d])), start


def pack_state(params: Parameters, positions: np.ndarray, velocities: np.ndarray,
               pref_velocities: np.ndarray, responsibility: float | np.ndarray | None = None,
               velocity_polygons: Sequence[ConvexPolygon | None] | VelocityLines | None = None) -> State:
    """Arrange one tick's state for the kernel; trusts shapes, values and polygons."""
    mode, scalar, mat = _responsibility(responsibility)
    vc, start = _velocity_lines(velocity_polygons, params.n)
    as_f = np.ascontiguousarray
    return State(as_f(positions, dtype=float), as_f(velocities, dtype=float), as_f(pref_velocities, dtype=float),
                 mode, scalar, mat, vc, start)


def _vectors(name: str, value: Any, n: int | None) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.ndim != 2 or arr.shape[1] != 2 or (n is not None and arr.shape[0] != n):
        want = "(n, 2)" if n is None else f"({n}, 2)"
        raise ValueError(f"{name}: expected an array of shape {want}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: contains NaN or infinite values")
    return arr


def checked_responsibility(value: Any, n: int) -> float | np.ndarray | None:
    """Validate α: None (RVO2's 0.5), a scalar or an (n, n) matrix, every value in [0, 1]."""
    if value is None:
        return None
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        a = float(arr)
        if not (0.0 <= a <= 1.0):  # also rejects NaN
            raise ValueError(f"responsibility: expected a value in [0, 1], got {a}")
        return a
    if arr.shape != (n, n):
        raise ValueError(f"responsibility: expected a scalar or shape ({n}, {n}), got {arr.shape}")
    if not np.all((arr >= 0.0) & (arr <= 1.0)):
        raise ValueError("responsibility: expected values in [0, 1] (no NaN)")
    return arr


def checked_polygons(value: Any, n: int) -> list[ConvexPolygon | None] | None:
    """Validate ``velocity_constraints``: None or n entries of None / a velocity polygon."""
    if value is None:
        return None
    if len(value) != n:
        raise ValueError(f"velocity_constraints: expected a sequence of {n} entries, got {len(value)}")
    return [None if p is None else velocity_polygon(p, f"velocity_constraints[{i}]") for i, p in enumerate(value)]


def positions_count(positions: Any) -> int:
    """The number of agents of a public call (validating ``positions``' shape)."""
    return _vectors("positions", positions, None).shape[0]


def checked_state(params: Parameters, positions: Any, velocities: Any, pref_velocities: Any,
                  responsibility: Any = None, velocity_constraints: Any = None) -> State:
    """:func:`pack_state` after checking every argument (ValueError naming it)."""
    n = params.n
    return pack_state(params, _vectors("positions", positions, n), _vectors("velocities", velocities, n),
                      _vectors("pref_velocities", pref_velocities, n), checked_responsibility(responsibility, n),
                      checked_polygons(velocity_constraints, n))
