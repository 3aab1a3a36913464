"""ORCA (optimal reciprocal collision avoidance) exactly as RVO2 2.0.3 computes it, with extensions.

One call computes every agent's new velocity from the old state (RVO2 ``doStep``'s first loop; the
caller integrates). Agent-agent avoidance reproduces RVO2's ``Agent::computeNewVelocity``: the same
neighbours (the ``max_neighbors`` nearest with distance < ``neighbor_dist``, sorted by distance, from
RVO2's kd-tree), the same half-planes (cut-off circle, legs, exact tie to the right leg, collision
case with the time step), the same LP1/LP2/LP3 with lines in stored order (hard lines first, then
agent lines nearest first). Arithmetic is float64 where RVO2 uses float32 (agreement ~1e-6).

Extensions (none changes the RVO2 result when unused):

* ``responsibility`` α_ij: the line point is ``v_i + α_ij u`` (RVO2: α = 0.5). α_ij = 0 means i
  ignores j altogether: no half-plane, and j does **not** take one of i's ``max_neighbors`` slots.
* ``mission_space``: a convex polygon the agents must stay inside. Each border edge whose line is
  closer than ``τ_obst·v_max + r`` gives a hard line: with n_in the inward unit normal and ``dist``
  the signed distance of the agent to the edge's line, ``n_in·v >= (r - dist)/τ_obst`` (the disc
  stays at least r inside the edge for τ_obst), or ``(r - dist)/Δt`` once ``dist < r`` (pushed back
  to distance r within one step, like RVO2's collision branch). Edges farther away cannot be reached
  at ``|v| <= v_max`` within τ_obst, so leaving them out changes nothing (RVO2 prunes obstacles so).
  ``border_radii`` replaces r in these lines when the border needs another margin than the agents
  (e.g. a virtual border a sweeping robot's footprint may brush, while agents keep ε-enlarged radii).
* ``velocity_constraints[i]``: a convex polygon (any orientation, containing 0) of admissible
  velocities, e.g. the S_AHV polygon of :mod:`covmj.control.nonholonomic`; its edges become hard lines.

* ``evasion_horizon``: agents with non-cooperative neighbours (j ignores i: α_ji = 0 < α_ij, matrix
  α only) optimise toward the velocity of :func:`covmj.control.orca.evasion.evasion_target` instead of
  their preferred one when the preferred one runs into such a neighbour within the horizon; the
  half-planes are unchanged. ORCA alone tends to make an agent run ahead of a non-cooperative agent
  coming from behind, into the border, where it is pinned (docs/architecture.md).

Hard-line order is: velocity-constraint lines, then border lines nearest first (RVO2's obstacle
slot). LP3 keeps all hard lines hard; if the hard lines themselves conflict (a border push that the
velocity polygon forbids), LP3 keeps only the velocity-constraint lines hard and minimises the
largest violation of the border and agent lines together, so the velocity polygon is never left.
With ``border_hard=False`` (a virtual border, no walls) LP3 always softens the border with the agent
lines: an agent squeezed between the border and a non-cooperative agent steps over the line rather
than into the other agent; an agent already over the line is pulled back over τ_obst, not Δt.
Static polygonal obstacles (RVO2 ``addObstacle``) are not implemented.

Parameters shared by :func:`solve`, :func:`solve_with_info` and :func:`solve_qp_reference`:

=====================  ========  =================================================================
argument               unit      meaning
=====================  ========  =================================================================
positions              m         (n, 2) agent centres
velocities             m/s       (n, 2) current velocities
pref_velocities        m/s       (n, 2) preferred velocities
radii                  m         (n,) or scalar, >= 0; pairs use r_i + r_j
max_speeds             m/s       (n,) or scalar, >= 0
time_horizon           s         τ, scalar or (n,), > 0 (agent i's value for i's lines)
time_step              s         Δt, scalar > 0 (collision branch)
neighbor_dist          m         scalar or (n,), >= 0
max_neighbors          -         int or (n,) ints, >= 0 (0 disables agent avoidance)
responsibility         -         None (0.5), scalar or (n, n) α_ij in [0, 1]
time_horizon_obst      s         τ_obst for the border, default τ
mission_space          m         convex shapely Polygon or (m, 2) vertices, any orientation
velocity_constraints   m/s       None or a length-n sequence of None / convex (k, 2) polygons
                                 (or ``ConvexPolygon``: validated once, e.g. rotated S_AHV polygons)
border_radii           m         (n,) or scalar, >= 0: radius kept from the border (default radii)
border_hard            -         True: LP3 keeps border lines hard (walls, as RVO2's obstacles);
                                 False: a virtual border, softened with the agent lines in LP3
evasion_horizon        s         None (ORCA alone), scalar or (n,), > 0: look-ahead of the evasion
                                 planner toward non-cooperative neighbours
=====================  ========  =================================================================
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from covmj.control.orca import kernels as _k
from covmj.control.orca.inputs import ConvexPolygon, Prepared, prepare
from covmj.control.orca.reference import solve_qp_reference

__all__ = [
    "ConvexPolygon",
    "OrcaInfo",
    "linear_program1",
    "linear_program2",
    "linear_program3",
    "orca_line",
    "solve",
    "solve_qp_reference",
    "solve_with_info",
]


@dataclass(frozen=True)
class OrcaInfo:
    """Everything one ORCA step computed, per agent (for tests and debugging).

    Agent i's lines are ``line_points[i, :num_lines[i]]`` / ``line_directions[i, :num_lines[i]]``:
    first ``num_strict_lines[i]`` velocity-constraint lines, then border lines up to
    ``num_hard_lines[i]``, then one line per neighbour in ``neighbors[i, :num_neighbors[i]]`` order.
    """

    velocities: np.ndarray        #: (n, 2) new velocities (m/s)
    line_points: np.ndarray       #: (n, L, 2) line points p (m/s)
    line_directions: np.ndarray   #: (n, L, 2) unit directions d; feasible iff det(d, v - p) >= 0
    num_lines: np.ndarray         #: (n,) lines per agent
    num_strict_lines: np.ndarray  #: (n,) velocity-constraint lines
    num_hard_lines: np.ndarray    #: (n,) velocity-constraint + border lines
    neighbors: np.ndarray         #: (n, K) neighbour indices, nearest first, -1 padded
    num_neighbors: np.ndarray     #: (n,)
    used_lp3: np.ndarray          #: (n,) bool, LP2 was infeasible and LP3 ran
    max_penetration: np.ndarray   #: (n,) max(0, max_k det(d_k, p_k - v)) over all lines (m/s)

    def agent_lines(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        """Return agent i's ``(points, directions)``, each (num_lines[i], 2)."""
        k = int(self.num_lines[i])
        return self.line_points[i, :k], self.line_directions[i, :k]


def _run(p: Prepared, record: bool) -> tuple[np.ndarray, tuple[np.ndarray, ...]]:
    n = p.pos.shape[0]
    k_max = int(p.max_neighbors.max()) if n else 0
    max_vc = int(np.max(np.diff(p.vc_start))) if n else 0
    cap = max_vc + p.border.shape[0] + k_max + 1
    out_vel = np.zeros((n, 2))
    if record:
        out = (np.zeros((n, cap, 4)), np.zeros((n, 3), dtype=np.int64),
               np.full((n, k_max), -1, dtype=np.int64), np.zeros(n, dtype=np.bool_), np.zeros(n))
    else:
        out = (np.zeros((1, 1, 4)), np.zeros((1, 3), dtype=np.int64), np.zeros((1, 1), dtype=np.int64),
               np.zeros(1, dtype=np.bool_), np.zeros(1))
    _k.solve_all(p.pos, p.vel, p.pref, p.radii, p.vmax, p.inv_tau, p.tau_obst, p.neighbor_dist,
                 p.max_neighbors, p.inv_dt, p.resp_mode, p.resp_scalar, p.resp_mat, p.border,
                 p.border_radii, p.border_hard, p.vc_lines, p.vc_start, p.evade, p.evasion_horizon, record,
                 out_vel, *out)
    return out_vel, out


def solve(positions: Any, velocities: Any, pref_velocities: Any, radii: Any, max_speeds: Any, *,
          time_horizon: Any, time_step: float, neighbor_dist: Any, max_neighbors: Any,
          responsibility: Any = None, time_horizon_obst: Any = None, mission_space: Any = None,
          obstacles: Any = None, velocity_constraints: Any = None, border_radii: Any = None,
          border_hard: bool = True, evasion_horizon: Any = None) -> np.ndarray:
    """Return the new velocities (n, 2) of all agents, RVO2's ``computeNewVelocity`` for each.

    See the module docstring for the parameter table. ``obstacles`` (static polygons) is not
    implemented and must be None.
    """
    p = _prepare(**locals())
    vel, _ = _run(p, record=False)
    return vel


def _prepare(*, obstacles: Any, **arguments: Any) -> Prepared:
    """Validate the arguments shared by :func:`solve` and :func:`solve_with_info`."""
    if obstacles is not None:
        raise ValueError("obstacles: static polygonal obstacles are not implemented; pass None")
    return prepare(**arguments)


def solve_with_info(positions: Any, velocities: Any, pref_velocities: Any, radii: Any,
                    max_speeds: Any, *, time_horizon: Any, time_step: float, neighbor_dist: Any,
                    max_neighbors: Any, responsibility: Any = None, time_horizon_obst: Any = None,
                    mission_space: Any = None, obstacles: Any = None,
                    velocity_constraints: Any = None, border_radii: Any = None,
                    border_hard: bool = True, evasion_horizon: Any = None) -> OrcaInfo:
    """Like :func:`solve` but return an :class:`OrcaInfo` with the lines, neighbours and LP3 flags."""
    p = _prepare(**locals())
    vel, (lines, counts, nbrs, lp3, pen) = _run(p, record=True)
    return OrcaInfo(velocities=vel, line_points=lines[:, :, :2].copy(),
                    line_directions=lines[:, :, 2:].copy(), num_lines=counts[:, 2].copy(),
                    num_strict_lines=counts[:, 0].copy(), num_hard_lines=counts[:, 1].copy(),
                    neighbors=nbrs, num_neighbors=(nbrs >= 0).sum(axis=1), used_lp3=lp3,
                    max_penetration=pen)


# ------------------------------------------------------------- the pure pieces, callable from Python


def orca_line(relative_position: Any, relative_velocity: Any, velocity: Any, combined_radius: float,
              *, time_horizon: float, time_step: float, responsibility: float = 0.5
              ) -> tuple[np.ndarray, np.ndarray]:
    """Return agent A's ORCA line ``(point, direction)`` induced by B (RVO2's construction).

    ``relative_position`` = p_B - p_A (m), ``relative_velocity`` = v_A - v_B (m/s), ``velocity`` = v_A
    (m/s), ``combined_radius`` = r_A + r_B (m), ``time_horizon`` τ (s), ``time_step`` Δt (s).
    """
    px, py = (float(c) for c in relative_position)
    vx, vy = (float(c) for c in relative_velocity)
    ax, ay = (float(c) for c in velocity)
    qx, qy, dx, dy = _k.orca_line(px, py, vx, vy, ax, ay, float(combined_radius), 1.0 / time_horizon,
                                  1.0 / time_step, float(responsibility), 1.0)
    return np.array([qx, qy]), np.array([dx, dy])


def _lines(lines: Any) -> np.ndarray:
    arr = np.ascontiguousarray(np.asarray(lines, dtype=float).reshape(-1, 4))
    return arr


def linear_program1(lines: Any, line_no: int, radius: float, opt_velocity: Any,
                    direction_opt: bool = False) -> np.ndarray | None:
    """RVO2's LP1 on line ``line_no`` of ``lines`` (rows [px, py, dx, dy]); None when infeasible."""
    ok, x, y = _k.linear_program1(_lines(lines), int(line_no), float(radius), float(opt_velocity[0]),
                                  float(opt_velocity[1]), bool(direction_opt))
    return np.array([x, y]) if ok else None


def linear_program2(lines: Any, radius: float, opt_velocity: Any,
                    direction_opt: bool = False) -> tuple[int, np.ndarray]:
    """RVO2's LP2: return ``(fail, v)``; ``fail == len(lines)`` on success."""
    arr = _lines(lines)
    fail, x, y = _k.linear_program2(arr, arr.shape[0], float(radius), float(opt_velocity[0]),
                                    float(opt_velocity[1]), bool(direction_opt))
    return int(fail), np.array([x, y])


def linear_program3(lines: Any, num_hard_lines: int, begin_line: int, radius: float,
                    velocity: Any) -> np.ndarray:
    """RVO2's LP3 from ``begin_line`` with the first ``num_hard_lines`` kept hard; return v."""
    arr = _lines(lines)
    proj = np.zeros_like(arr)
    x, y = _k.linear_program3(arr, arr.shape[0], int(num_hard_lines), int(begin_line), float(radius),
                              float(velocity[0]), float(velocity[1]), proj)
    return np.array([x, y])
