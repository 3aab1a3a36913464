"""ORCA (optimal reciprocal collision avoidance) as RVO2 2.0.3 computes it, with covmj's extensions.

One call computes every agent's new velocity from the old state (RVO2 ``doStep``'s first loop; the
caller integrates), reproducing RVO2's ``Agent::computeNewVelocity``: same neighbours, half-planes and
LP1/LP2/LP3, in float64 (RVO2: float32; agreement ~1e-6). A run builds its :class:`Parameters` once
with :func:`parameters` (RVO2's ``setAgentDefaults``: everything constant, validated there) and calls
:func:`new_velocities` each tick with the state only, which checks nothing; :func:`solve` does both in
one validated call. ``solver="qp"`` selects the cross-check instead of RVO2's linear programs: each
agent's half-planes as a quadratic program for OSQP (``qpsolvers``; slow, ORCA alone, NaN where the
half-planes leave nothing, for tests). The extensions (responsibility α, the mission-space border,
velocity polygons, the evasion planner) and their derivations are in docs/algorithms.md, section "ORCA".

=====================  ========  =================================================================
parameter              unit      meaning
=====================  ========  =================================================================
radii                  m         (n,) or scalar, >= 0; pairs use r_i + r_j
max_speeds             m/s       (n,) or scalar, >= 0
time_horizon           s         τ, scalar or (n,), > 0 (agent i's value for i's lines)
time_step              s         Δt, scalar > 0 (collision branch)
neighbor_dist          m         scalar or (n,), >= 0
max_neighbors          -         int or (n,) ints, >= 0 (0 disables agent avoidance)
time_horizon_obst      s         τ_obst for the border, scalar or (n,) > 0, default τ
mission_space          m         None, or a convex polygon agents stay inside (``geometry.convex_polygon``
                                 input: vertices in any orientation, shapely, ``ConvexPolygon``)
border_radii           m         (n,) or scalar, >= 0: radius kept from the border (default radii)
border_hard            -         True: LP3 keeps border lines hard (walls, as RVO2's obstacles);
                                 False: a virtual border: the footprint's lines (border_radii) are
                                 softened with the agent lines in LP3, hard lines keep the centre inside
evasion_horizon        s         None (ORCA alone), scalar or (n,), > 0: look-ahead of the evasion
                                 planner toward non-cooperative neighbours (j ignores i: α_ji = 0,
                                 or leaves i all of the pair's avoidance: α_ij = 1 > α_ji)
evasion_cooperative    s         scalar or (n,), >= 0 (default 0: not at all): how far ahead the
                                 planner's plans also must not drive into cooperative neighbours
solver                 -         "lp" (RVO2's linear programs) or "qp" (the OSQP cross-check)
=====================  ========  =================================================================

State, per tick (:func:`new_velocities` trusts it; :func:`solve` checks it):

=====================  ========  =================================================================
positions              m         (n, 2) agent centres
velocities             m/s       (n, 2) current velocities
pref_velocities        m/s       (n, 2) preferred velocities
responsibility         -         None (RVO2's 0.5), scalar or (n, n) α_ij in [0, 1]; α_ij = 0: i
                                 ignores j (no half-plane, no neighbour slot)
velocity_constraints   m/s       None or n entries of None / a convex polygon containing 0 of
                                 admissible velocities (``velocity_polygon``; e.g. rotated S_AHV)
=====================  ========  =================================================================
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from covmj.control.orca import kernels as _k
from covmj.control.orca.inputs import SOLVERS, Parameters, State, VelocityLines, checked_state, pack_state, \
    parameters, positions_count, velocity_polygon
from covmj.control.orca.kernels import HARD_CONFLICT, LP2_SOLVED, LP3_RAN
from covmj.control.orca.reference import solve_qp
from covmj.geometry import ConvexPolygon

__all__ = [
    "HARD_CONFLICT",
    "LP2_SOLVED",
    "LP3_RAN",
    "SOLVERS",
    "OrcaInfo",
    "Parameters",
    "VelocityLines",
    "linear_program1",
    "linear_program2",
    "linear_program3",
    "new_velocities",
    "new_velocities_with_info",
    "new_velocities_with_outcomes",
    "orca_line",
    "parameters",
    "solve",
    "solve_with_info",
    "velocity_polygon",
]


@dataclass(frozen=True)
class OrcaInfo:
    """Everything one ORCA step computed, per agent (for tests and debugging).

    Agent i's lines are ``line_points[i, :num_lines[i]]`` / ``line_directions[i, :num_lines[i]]``:
    first ``num_strict_lines[i]`` velocity-constraint lines, then border lines up to
    ``num_hard_lines[i]`` (a virtual border: the centre's), then (a virtual border only) the footprint's
    border lines, and last one line per neighbour in ``neighbors[i, :num_neighbors[i]]`` order (the
    final ``num_neighbors[i]`` lines).
    """

    velocities: np.ndarray        #: (n, 2) new velocities (m/s)
    line_points: np.ndarray       #: (n, L, 2) line points p (m/s)
    line_directions: np.ndarray   #: (n, L, 2) unit directions d; feasible iff det(d, v - p) >= 0
    num_lines: np.ndarray         #: (n,) lines per agent
    num_strict_lines: np.ndarray  #: (n,) velocity-constraint lines
    num_hard_lines: np.ndarray    #: (n,) velocity-constraint + hard border lines (LP3 keeps them)
    neighbors: np.ndarray         #: (n, K) neighbour indices, nearest first, -1 padded
    num_neighbors: np.ndarray     #: (n,)
    used_lp3: np.ndarray          #: (n,) bool, LP2 was infeasible and LP3 ran
    max_penetration: np.ndarray   #: (n,) max(0, max_k det(d_k, p_k - v)) over all lines (m/s)

    def agent_lines(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        """Return agent i's ``(points, directions)``, each (num_lines[i], 2)."""
        k = int(self.num_lines[i])
        return self.line_points[i, :k], self.line_directions[i, :k]


def _run(p: Parameters, st: State, record: bool, outcome: np.ndarray | None = None
         ) -> tuple[np.ndarray, tuple[np.ndarray, ...]]:
    n = p.n
    cap, k_max = _k.line_capacity(st.vc_start, p.max_neighbors, p.border_lines.shape[0]) if n else (1, 0)
    out_vel = np.zeros((n, 2))
    if record:
        out = (np.zeros((n, cap, 4)), np.zeros((n, 3), dtype=np.int64),
               np.full((n, k_max), -1, dtype=np.int64), np.zeros(n, dtype=np.bool_), np.zeros(n))
    else:
        out = _NO_RECORD
    if outcome is None:
        outcome = np.zeros(n, dtype=np.int8)
    _k.solve_all(st.pos, st.vel, st.pref, st.resp_mode, st.resp_scalar, st.resp_mat, st.vc_lines, st.vc_start,
                 p.kernel, record, out_vel, out, outcome)
    return out_vel, out


# The kernel's record slots when nothing is recorded (never written to).
_NO_RECORD = (np.zeros((1, 1, 4)), np.zeros((1, 3), dtype=np.int64), np.zeros((1, 1), dtype=np.int64),
              np.zeros(1, dtype=np.bool_), np.zeros(1))


def _velocities(p: Parameters, st: State) -> np.ndarray:
    return solve_qp(p, st) if p.solver == "qp" else _run(p, st, record=False)[0]


def _with_info(p: Parameters, st: State) -> OrcaInfo:
    if p.solver != "lp":
        raise ValueError(f"solver: only the 'lp' solver reports lines and neighbours, got {p.solver!r}")
    vel, (lines, counts, nbrs, lp3, pen) = _run(p, st, record=True)
    return OrcaInfo(velocities=vel, line_points=lines[:, :, :2].copy(),
                    line_directions=lines[:, :, 2:].copy(), num_lines=counts[:, 2].copy(),
                    num_strict_lines=counts[:, 0].copy(), num_hard_lines=counts[:, 1].copy(),
                    neighbors=nbrs, num_neighbors=(nbrs >= 0).sum(axis=1), used_lp3=lp3,
                    max_penetration=pen)


def new_velocities(params: Parameters, positions: np.ndarray, velocities: np.ndarray,
                   pref_velocities: np.ndarray, responsibility: float | np.ndarray | None = None,
                   velocity_polygons: Sequence[ConvexPolygon | None] | None = None) -> np.ndarray:
    """Return the new velocities (n, 2) for one tick's state; checks nothing (see the module docstring).

    ``responsibility`` must lie in [0, 1] (None: 0.5); ``velocity_polygons`` hold n entries of None or
    a :func:`velocity_polygon` (or a rotation of one).
    """
    return _velocities(params, pack_state(params, positions, velocities, pref_velocities, responsibility,
                                          velocity_polygons))


def new_velocities_with_outcomes(params: Parameters, positions: np.ndarray, velocities: np.ndarray,
                                 pref_velocities: np.ndarray, responsibility: float | np.ndarray | None = None,
                                 velocity_polygons: Sequence[ConvexPolygon | None] | VelocityLines | None = None,
                                 ) -> tuple[np.ndarray, np.ndarray]:
    """Like :func:`new_velocities` (``"lp"`` solver) but also return each agent's LP outcome (n,) int8:
    ``LP2_SOLVED`` (0), ``LP3_RAN`` (1: LP2 infeasible) or ``HARD_CONFLICT`` (2: the hard lines conflict).
    As cheap as :func:`new_velocities` (no lines are copied out); what ``covmj.control.causes`` reads."""
    outcome = np.zeros(params.n, dtype=np.int8)
    vel = _run(params, pack_state(params, positions, velocities, pref_velocities, responsibility,
                                  velocity_polygons), record=False, outcome=outcome)[0]
    return vel, outcome


def new_velocities_with_info(params: Parameters, positions: np.ndarray, velocities: np.ndarray,
                             pref_velocities: np.ndarray, responsibility: float | np.ndarray | None = None,
                             velocity_polygons: Sequence[ConvexPolygon | None] | None = None) -> OrcaInfo:
    """Like :func:`new_velocities` but return an :class:`OrcaInfo` (``"lp"`` solver only)."""
    return _with_info(params, pack_state(params, positions, velocities, pref_velocities, responsibility,
                                         velocity_polygons))


def _checked(positions: Any, velocities: Any, pref_velocities: Any, radii: Any, max_speeds: Any,
             responsibility: Any, velocity_constraints: Any, keywords: dict) -> tuple[Parameters, State]:
    p = parameters(positions_count(positions), radii, max_speeds, **keywords)
    return p, checked_state(p, positions, velocities, pref_velocities, responsibility, velocity_constraints)


def solve(positions: Any, velocities: Any, pref_velocities: Any, radii: Any, max_speeds: Any, *,
          responsibility: Any = None, velocity_constraints: Any = None, **keywords: Any) -> np.ndarray:
    """Return the new velocities (n, 2) of all agents, RVO2's ``computeNewVelocity`` for each.

    Checks every argument (one-line ValueError naming it). ``keywords`` are those of
    :func:`parameters` (``time_horizon``, ``time_step``, ``neighbor_dist``, ``max_neighbors`` required;
    see the module docstring's table). A run that calls ORCA every tick should build the parameters
    once and call :func:`new_velocities` instead.
    """
    return _velocities(*_checked(positions, velocities, pref_velocities, radii, max_speeds, responsibility,
                                 velocity_constraints, keywords))


def solve_with_info(positions: Any, velocities: Any, pref_velocities: Any, radii: Any, max_speeds: Any, *,
                    responsibility: Any = None, velocity_constraints: Any = None, **keywords: Any) -> OrcaInfo:
    """Like :func:`solve` but return an :class:`OrcaInfo` with the lines, neighbours and LP3 flags."""
    return _with_info(*_checked(positions, velocities, pref_velocities, radii, max_speeds, responsibility,
                                velocity_constraints, keywords))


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
