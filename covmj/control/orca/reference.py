"""The ``solver="qp"`` cross-check of ORCA: each agent's half-planes as a quadratic program for OSQP.

It shares nothing with the compiled solver but the inputs: neighbours come from a brute-force distance
sort, half-planes from a vectorised numpy construction, and the optimum from
``qpsolvers.solve_qp(..., solver="osqp")``. Slow (one QP per agent); for tests and debugging.
"""

from __future__ import annotations

import numpy as np

from covmj.control.orca.inputs import Parameters, State

#: Sides of the regular polygon inscribed in the speed disc (inradius v_max cos(π/720), 9.5e-6·v_max short).
SPEED_POLYGON_SIDES = 720


def _agent_lines_numpy(i: int, p: Parameters, st: State, nbrs: np.ndarray) -> np.ndarray:
    """Return (k, 4) lines [px, py, dx, dy] of agent i against ``nbrs`` (RVO2's geometry)."""
    if len(nbrs) == 0:
        return np.zeros((0, 4))
    rel_p = st.pos[nbrs] - st.pos[i]
    rel_v = st.vel[i] - st.vel[nbrs]
    big_r = p.radii[i] + p.radii[nbrs]
    dist = np.linalg.norm(rel_p, axis=1)
    inv_tau = 1.0 / p.time_horizon[i]
    colliding = dist <= big_r
    # Cut-off centre: P/τ, or P/Δt when already overlapping.
    inv_t = np.where(colliding, 1.0 / p.time_step, inv_tau)
    w = rel_v - inv_t[:, None] * rel_p
    w_len = np.linalg.norm(w, axis=1)
    w_dot_p = np.sum(w * rel_p, axis=1)
    on_circle = colliding | ((w_dot_p < 0) & (w_dot_p ** 2 > big_r ** 2 * w_len ** 2))
    safe_len = np.where(w_len > 0, w_len, 1.0)
    unit_w = np.where((w_len > 0)[:, None], w / safe_len[:, None],
                      np.where((nbrs > i)[:, None], [1.0, 0.0], [-1.0, 0.0]))
    d_circle = np.stack([unit_w[:, 1], -unit_w[:, 0]], axis=1)
    u_circle = (big_r * inv_t - w_len)[:, None] * unit_w
    # Legs: P rotated by ±θ with sin θ = R/|P|; the right leg is reversed so that "left" is safe.
    safe_dist = np.where(colliding, 1.0, dist)
    sin_t = np.where(colliding, 0.0, big_r / safe_dist)
    cos_t = np.sqrt(np.maximum(0.0, 1.0 - sin_t ** 2))
    e = rel_p / safe_dist[:, None]
    left = np.stack([e[:, 0] * cos_t - e[:, 1] * sin_t, e[:, 0] * sin_t + e[:, 1] * cos_t], axis=1)
    right = -np.stack([e[:, 0] * cos_t + e[:, 1] * sin_t, -e[:, 0] * sin_t + e[:, 1] * cos_t], axis=1)
    is_left = (rel_p[:, 0] * w[:, 1] - rel_p[:, 1] * w[:, 0]) > 0
    d_leg = np.where(is_left[:, None], left, right)
    u_leg = np.sum(rel_v * d_leg, axis=1)[:, None] * d_leg - rel_v
    d = np.where(on_circle[:, None], d_circle, d_leg)
    u = np.where(on_circle[:, None], u_circle, u_leg)
    if st.resp_mode == 1:
        alpha = st.resp_mat[i, nbrs]
    else:
        alpha = np.full(len(nbrs), st.resp_scalar)
    point = st.vel[i] + alpha[:, None] * u
    return np.hstack([point, d])


def reference_lines(i: int, p: Parameters, st: State) -> tuple[np.ndarray, np.ndarray]:
    """Return agent i's ``(lines (k, 4), neighbours)`` built by brute force."""
    n = st.pos.shape[0]
    lines = [st.vc_lines[st.vc_start[i]:st.vc_start[i + 1]]]
    if len(p.border_lines):
        a, dd = p.border_lines[:, :2], p.border_lines[:, 2:]
        dist = dd[:, 0] * (st.pos[i, 1] - a[:, 1]) - dd[:, 1] * (st.pos[i, 0] - a[:, 0])
        # A wall: the footprint's lines, hard. A virtual border: the centre's (hard), then the footprint's.
        sets = [(p.border_radii[i], True)] if p.border_hard else [(0.0, True), (p.border_radii[i], False)]
        for rb, hard in sets:
            near = np.flatnonzero(dist < p.time_horizon_obst[i] * p.max_speeds[i] + rb)
            near = near[np.argsort(dist[near], kind="stable")]
            t = np.where((dist[near] >= rb) | (not hard), p.time_horizon_obst[i], p.time_step)
            c = (rb - dist[near]) / t
            inward = np.stack([-dd[near, 1], dd[near, 0]], axis=1)
            lines.append(np.hstack([inward * c[:, None], dd[near]]))
    d2 = np.sum((st.pos - st.pos[i]) ** 2, axis=1)
    ok = d2 < p.neighbor_dist[i] ** 2
    ok[i] = False
    if st.resp_mode == 1:
        ok &= st.resp_mat[i] > 0
    elif st.resp_scalar == 0:
        ok[:] = False
    cand = np.flatnonzero(ok)
    nbrs = cand[np.argsort(d2[cand], kind="stable")][: p.max_neighbors[i]] if n else cand
    lines.append(_agent_lines_numpy(i, p, st, nbrs))
    return np.vstack(lines), nbrs


def solve_qp(p: Parameters, st: State) -> np.ndarray:
    """Solve min ||v - v_pref||² over ORCA's half-planes and |v| <= v_max with OSQP, per agent.

    The speed disc is replaced by the inscribed regular polygon with ``SPEED_POLYGON_SIDES`` sides.
    Rows whose QP is infeasible (where the ``"lp"`` solver falls back to LP3) are NaN.
    """
    from qpsolvers import solve_qp as qp
    from scipy import sparse

    n = st.pos.shape[0]
    ang = 2 * np.pi * (np.arange(SPEED_POLYGON_SIDES) + 0.5) / SPEED_POLYGON_SIDES
    normals = np.stack([np.cos(ang), np.sin(ang)], axis=1)
    out = np.full((n, 2), np.nan)
    for i in range(n):
        lines, _ = reference_lines(i, p, st)
        # det(d, v - p) >= 0  <=>  [d.y, -d.x]·v <= d.y p.x - d.x p.y
        g_lines = np.stack([lines[:, 3], -lines[:, 2]], axis=1)
        h_lines = lines[:, 3] * lines[:, 0] - lines[:, 2] * lines[:, 1]
        g = np.vstack([g_lines, normals])
        h = np.concatenate([h_lines, np.full(len(normals), p.max_speeds[i] * np.cos(np.pi / len(normals)))])
        v = qp(sparse.csc_matrix(2.0 * np.eye(2)), -2.0 * st.pref[i], sparse.csc_matrix(g), h,
               solver="osqp", eps_abs=1e-10, eps_rel=1e-10, max_iter=200000, polishing=True, verbose=False)
        if v is not None and np.all(np.isfinite(v)):
            # OSQP reports "solved" for slightly infeasible problems: accept only what satisfies all.
            if np.all(g @ v <= h + 1e-7):
                out[i] = v
    return out
