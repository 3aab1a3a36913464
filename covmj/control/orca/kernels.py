"""Compiled (numba) kernels of :mod:`covmj.control.orca`: RVO2's half-plane, its linear programs, a kd-tree.

Everything here follows RVO2 2.0.3 (``src/Agent.cc``, ``src/KdTree.cc``) step by step, in float64, and
``solve_all`` runs ``computeNewVelocity``'s sections as small functions (neighbour search, velocity-polygon
and border lines, agent lines, optimisation target, LP2/LP3). A line is one row ``[px, py, dx, dy]``: a
point ``p`` and a unit direction ``d``; a velocity ``v`` is feasible iff ``det(d, v - p) >= 0``. The
only arrays written to are the outputs and scratch buffers handed in, so the hot loop allocates nothing.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from covmj import jit_cache
from covmj.control.orca.evasion import evasion_target

# solve_all compiles evasion.py's planner into its own cache: drop it when either file changed.
jit_cache.drop_stale(__file__, ("kernels.py", "evasion.py"))

#: RVO2's ``RVO_EPSILON`` (parallel-line threshold of LP1 and LP3).
EPS = 1e-5
#: RVO2's ``RVO_MAX_LEAF_SIZE`` of the agent kd-tree.
MAX_LEAF_SIZE = 10
#: Per-agent outcomes of one ORCA solve (``solve_all``'s ``out_outcome``): LP2 found a velocity; LP2 was
#: infeasible and LP3 ran; LP3 ran because the hard lines (velocity polygon, border) conflicted.
LP2_SOLVED, LP3_RAN, HARD_CONFLICT = 0, 1, 2


@njit(cache=True)
def _det(ax, ay, bx, by):
    return ax * by - ay * bx


@njit(cache=True)
def orca_line(px, py, vx, vy, vax, vay, combined_radius, inv_tau, inv_dt, alpha, tie_sign):
    """Return RVO2's ORCA line ``(point_x, point_y, dir_x, dir_y)`` of agent A induced by agent B.

    ``(px, py)`` = p_B - p_A, ``(vx, vy)`` = v_A - v_B, ``(vax, vay)`` = v_A; ``inv_tau`` = 1/τ (agent
    A's time horizon), ``inv_dt`` = 1/Δt; ``alpha`` = A's responsibility (RVO2: 0.5). ``tie_sign`` (±1)
    picks the push direction when A and B coincide with equal velocities (RVO2 divides by zero there).
    """
    dist_sq = px * px + py * py
    r_sq = combined_radius * combined_radius
    if dist_sq > r_sq:
        # No collision: w is the vector from the cut-off circle's centre P/τ to V.
        wx = vx - inv_tau * px
        wy = vy - inv_tau * py
        w_len_sq = wx * wx + wy * wy
        dot = wx * px + wy * py
        if dot < 0.0 and dot * dot > r_sq * w_len_sq:
            # Project on the cut-off circle.
            w_len = math.sqrt(w_len_sq)
            ux = wx / w_len
            uy = wy / w_len
            dx = uy
            dy = -ux
            s = combined_radius * inv_tau - w_len
            du_x = s * ux
            du_y = s * uy
        else:
            # Project on a leg; an exact tie (det = 0, e.g. head-on) goes to the right leg as in RVO2.
            leg = math.sqrt(dist_sq - r_sq)
            if _det(px, py, wx, wy) > 0.0:
                dx = (px * leg - py * combined_radius) / dist_sq
                dy = (px * combined_radius + py * leg) / dist_sq
            else:
                dx = -(px * leg + py * combined_radius) / dist_sq
                dy = -(-px * combined_radius + py * leg) / dist_sq
            dv = vx * dx + vy * dy
            du_x = dv * dx - vx
            du_y = dv * dy - vy
    else:
        # Collision: the cut-off circle of the time step pushes the agents apart within one step.
        wx = vx - inv_dt * px
        wy = vy - inv_dt * py
        w_len = math.sqrt(wx * wx + wy * wy)
        if w_len > 0.0:
            ux = wx / w_len
            uy = wy / w_len
        else:
            ux = tie_sign
            uy = 0.0
        dx = uy
        dy = -ux
        s = combined_radius * inv_dt - w_len
        du_x = s * ux
        du_y = s * uy
    return vax + alpha * du_x, vay + alpha * du_y, dx, dy


@njit(cache=True)
def linear_program1(lines, line_no, radius, opt_x, opt_y, direction_opt):
    """Optimise on line ``line_no`` subject to lines ``[0, line_no)`` and ``|v| <= radius``.

    Returns ``(ok, x, y)``; ``ok`` is False when the constraints leave nothing on the line.
    """
    px = lines[line_no, 0]
    py = lines[line_no, 1]
    dx = lines[line_no, 2]
    dy = lines[line_no, 3]
    dot = px * dx + py * dy
    disc = dot * dot + radius * radius - (px * px + py * py)
    if disc < 0.0:
        return False, 0.0, 0.0
    sq = math.sqrt(disc)
    t_left = -dot - sq
    t_right = -dot + sq
    for i in range(line_no):
        den = _det(dx, dy, lines[i, 2], lines[i, 3])
        num = _det(lines[i, 2], lines[i, 3], px - lines[i, 0], py - lines[i, 1])
        if abs(den) <= EPS:
            # (Almost) parallel lines: either line i excludes all of this line or none of it.
            if num < 0.0:
                return False, 0.0, 0.0
            continue
        t = num / den
        if den >= 0.0:
            t_right = min(t_right, t)
        else:
            t_left = max(t_left, t)
        if t_left > t_right:
            return False, 0.0, 0.0
    if direction_opt:
        t = t_right if opt_x * dx + opt_y * dy > 0.0 else t_left
    else:
        t = dx * (opt_x - px) + dy * (opt_y - py)
        if t < t_left:
            t = t_left
        elif t > t_right:
            t = t_right
    return True, px + t * dx, py + t * dy


@njit(cache=True)
def linear_program2(lines, n_lines, radius, opt_x, opt_y, direction_opt):
    """Incremental 2-d LP over ``lines[:n_lines]`` in stored order (RVO2 does not shuffle).

    Returns ``(fail, x, y)``: ``fail == n_lines`` on success, else the index of the first line that
    could not be satisfied, with ``(x, y)`` the result before that line.
    """
    if direction_opt:
        # opt is a unit vector here.
        x = opt_x * radius
        y = opt_y * radius
    elif opt_x * opt_x + opt_y * opt_y > radius * radius:
        norm = math.sqrt(opt_x * opt_x + opt_y * opt_y)
        x = opt_x / norm * radius
        y = opt_y / norm * radius
    else:
        x = opt_x
        y = opt_y
    for i in range(n_lines):
        if _det(lines[i, 2], lines[i, 3], lines[i, 0] - x, lines[i, 1] - y) > 0.0:
            ok, nx, ny = linear_program1(lines, i, radius, opt_x, opt_y, direction_opt)
            if not ok:
                return i, x, y
            x = nx
            y = ny
    return n_lines, x, y


@njit(cache=True)
def linear_program3(lines, n_lines, n_hard, begin, radius, x, y, proj):
    """RVO2's fallback: keep lines ``[0, n_hard)`` hard, minimise the largest violation of the rest.

    ``(x, y)`` is LP2's partial result, ``begin`` the line LP2 failed on; ``proj`` is a scratch
    buffer with at least ``n_lines`` rows. Returns the new ``(x, y)``.
    """
    distance = 0.0
    for i in range(begin, n_lines):
        pix = lines[i, 0]
        piy = lines[i, 1]
        dix = lines[i, 2]
        diy = lines[i, 3]
        if _det(dix, diy, pix - x, piy - y) > distance:
            for k in range(n_hard):
                for c in range(4):
                    proj[k, c] = lines[k, c]
            m = n_hard
            for j in range(n_hard, i):
                djx = lines[j, 2]
                djy = lines[j, 3]
                determinant = _det(dix, diy, djx, djy)
                if abs(determinant) <= EPS:
                    if dix * djx + diy * djy > 0.0:
                        continue  # same direction: line j adds nothing
                    qx = 0.5 * (pix + lines[j, 0])
                    qy = 0.5 * (piy + lines[j, 1])
                else:
                    s = _det(djx, djy, pix - lines[j, 0], piy - lines[j, 1]) / determinant
                    qx = pix + s * dix
                    qy = piy + s * diy
                ex = djx - dix
                ey = djy - diy
                norm = math.sqrt(ex * ex + ey * ey)
                proj[m, 0] = qx
                proj[m, 1] = qy
                proj[m, 2] = ex / norm
                proj[m, 3] = ey / norm
                m += 1
            fail, nx, ny = linear_program2(proj, m, radius, -diy, dix, True)
            # A failure here is float noise (the old result is feasible by construction): keep it.
            if fail >= m:
                x = nx
                y = ny
            distance = _det(dix, diy, pix - x, piy - y)
    return x, y


@njit(cache=True)
def solve_lines(lines, n_lines, n_strict, n_hard, radius, opt_x, opt_y, proj):
    """RVO2's top level for one agent: LP2, then LP3 from the failing line.

    ``[0, n_strict)`` are the velocity-constraint lines (always hard), ``[n_strict, n_hard)`` the other
    hard lines (the mission border; for a virtual border, the lines that keep the centre inside, the
    footprint's lines following among the soft ones); when the hard lines themselves conflict, LP3 keeps
    only the strict ones hard. Returns ``(x, y, outcome)``:
    ``outcome`` is one of ``LP2_SOLVED``, ``LP3_RAN``, ``HARD_CONFLICT`` (LP3 ran because the hard lines
    themselves conflict).
    """
    fail, x, y = linear_program2(lines, n_lines, radius, opt_x, opt_y, False)
    if fail >= n_lines:
        return x, y, LP2_SOLVED
    keep = n_hard if fail >= n_hard else n_strict
    x, y = linear_program3(lines, n_lines, keep, fail, radius, x, y, proj)
    return x, y, LP3_RAN if fail >= n_hard else HARD_CONFLICT


# --------------------------------------------------------------------------------------- kd-tree


@njit(cache=True)
def build_tree(pos):
    """Build RVO2's agent kd-tree (midpoint split of the longer box side, leaves of <= 10 agents).

    Returns ``(order, node_int, node_box)``: ``order`` permutes agents so that node k holds
    ``order[begin:end]``; ``node_int[k] = (begin, end, left, right)``; ``node_box[k] = (minx, maxx,
    miny, maxy)``. Node numbering is RVO2's (left = k + 1, right = k + 2 * size(left)).
    """
    n = pos.shape[0]
    order = np.arange(n)
    n_nodes = max(2 * n - 1, 1)
    node_int = np.zeros((n_nodes, 4), dtype=np.int64)
    node_box = np.zeros((n_nodes, 4))
    if n == 0:
        return order, node_int, node_box
    stack = np.empty((n_nodes, 3), dtype=np.int64)
    stack[0, 0] = 0
    stack[0, 1] = n
    stack[0, 2] = 0
    sp = 1
    while sp > 0:
        sp -= 1
        b = stack[sp, 0]
        e = stack[sp, 1]
        node = stack[sp, 2]
        node_int[node, 0] = b
        node_int[node, 1] = e
        minx = maxx = pos[order[b], 0]
        miny = maxy = pos[order[b], 1]
        for k in range(b + 1, e):
            ax = pos[order[k], 0]
            ay = pos[order[k], 1]
            maxx = max(maxx, ax)
            minx = min(minx, ax)
            maxy = max(maxy, ay)
            miny = min(miny, ay)
        node_box[node, 0] = minx
        node_box[node, 1] = maxx
        node_box[node, 2] = miny
        node_box[node, 3] = maxy
        if e - b > MAX_LEAF_SIZE:
            axis = 0 if maxx - minx > maxy - miny else 1
            split = 0.5 * (maxx + minx) if axis == 0 else 0.5 * (maxy + miny)
            left = b
            right = e
            while left < right:
                while left < right and pos[order[left], axis] < split:
                    left += 1
                while right > left and pos[order[right - 1], axis] >= split:
                    right -= 1
                if left < right:
                    tmp = order[left]
                    order[left] = order[right - 1]
                    order[right - 1] = tmp
                    left += 1
                    right -= 1
            if left == b:
                left += 1
            node_int[node, 2] = node + 1
            node_int[node, 3] = node + 2 * (left - b)
            stack[sp, 0] = left
            stack[sp, 1] = e
            stack[sp, 2] = node_int[node, 3]
            stack[sp + 1, 0] = b
            stack[sp + 1, 1] = left
            stack[sp + 1, 2] = node + 1
            sp += 2
    return order, node_int, node_box


@njit(cache=True)
def _box_dist_sq(node_box, k, x, y):
    a = max(0.0, node_box[k, 0] - x)
    b = max(0.0, x - node_box[k, 1])
    c = max(0.0, node_box[k, 2] - y)
    d = max(0.0, y - node_box[k, 3])
    return a * a + b * b + c * c + d * d


@njit(cache=True)
def query_neighbors(i, pos, order, node_int, node_box, range_sq, max_neighbors,
                    resp_mode, resp_scalar, resp_mat, nb_idx, nb_d2, stack_node, stack_d2):
    """Fill ``nb_idx``/``nb_d2`` with the ``max_neighbors`` nearest agents with dist² < ``range_sq``.

    Mirrors RVO2's ``queryAgentTreeRecursive`` + ``insertAgentNeighbor``: nearer child first, the range
    shrinks to the farthest kept neighbour once the list is full, the list is sorted by distance.
    Agents that ``i`` ignores (α = 0: ``resp_mat[i, j]`` in matrix mode 1, else ``resp_scalar``) take
    no slot.
    Returns the number of neighbours.
    """
    if max_neighbors <= 0 or pos.shape[0] == 0 or (resp_mode == 0 and resp_scalar == 0.0):
        return 0
    x = pos[i, 0]
    y = pos[i, 1]
    count = 0
    stack_node[0] = 0
    stack_d2[0] = 0.0
    sp = 1
    while sp > 0:
        sp -= 1
        node = stack_node[sp]
        if stack_d2[sp] >= range_sq:
            continue
        b = node_int[node, 0]
        e = node_int[node, 1]
        if e - b <= MAX_LEAF_SIZE:
            for k in range(b, e):
                j = order[k]
                if j == i:
                    continue
                if resp_mode == 1 and resp_mat[i, j] == 0.0:
                    continue
                ddx = x - pos[j, 0]
                ddy = y - pos[j, 1]
                d2 = ddx * ddx + ddy * ddy
                if d2 < range_sq:
                    if count < max_neighbors:
                        count += 1
                    s = count - 1
                    while s != 0 and d2 < nb_d2[s - 1]:
                        nb_d2[s] = nb_d2[s - 1]
                        nb_idx[s] = nb_idx[s - 1]
                        s -= 1
                    nb_d2[s] = d2
                    nb_idx[s] = j
                    if count == max_neighbors:
                        range_sq = nb_d2[count - 1]
        else:
            left = node_int[node, 2]
            right = node_int[node, 3]
            dl = _box_dist_sq(node_box, left, x, y)
            dr = _box_dist_sq(node_box, right, x, y)
            # Push the farther child first so that the nearer one is visited first.
            if dl < dr:
                stack_node[sp] = right
                stack_d2[sp] = dr
                stack_node[sp + 1] = left
                stack_d2[sp + 1] = dl
            else:
                stack_node[sp] = left
                stack_d2[sp] = dl
                stack_node[sp + 1] = right
                stack_d2[sp + 1] = dr
            sp += 2
    return count


# ------------------------------------------------------------------- one agent's sections, whole step


@njit(cache=True)
def velocity_polygon_lines(lines, nl, vc_lines, begin, end):
    """Append the agent's velocity-polygon lines (rows ``begin:end``); return the new line count."""
    for k in range(begin, end):
        for c in range(4):
            lines[nl, c] = vc_lines[k, c]
        nl += 1
    return nl


@njit(cache=True)
def border_lines(lines, nl, px, py, border, rb, tau_obst, inv_dt, vmax, border_hard, border_d, border_k):
    """Append the border edges in reach, nearest first (RVO2's obstacle lines); return the line count.

    An edge farther than ``τ_obst·vmax + rb`` cannot be reached within τ_obst and gives no line.
    ``border_d``/``border_k`` are scratch buffers of at least ``len(border) + 1`` entries.
    """
    m = border.shape[0]
    count = 0
    reach = tau_obst * vmax + rb
    for e in range(m):
        dist = _det(border[e, 2], border[e, 3], px - border[e, 0], py - border[e, 1])
        if dist < reach:
            s = count
            count += 1
            while s != 0 and dist < border_d[s - 1]:
                border_d[s] = border_d[s - 1]
                border_k[s] = border_k[s - 1]
                s -= 1
            border_d[s] = dist
            border_k[s] = e
    for s in range(count):
        e = border_k[s]
        dist = border_d[s]
        # Inward normal n_in = (-d.y, d.x); constraint n_in·v >= (r - dist)/T, T = τ_obst, or the
        # time step once closer than r (pushed back to distance r within one step).
        # A virtual border (not border_hard) pulls back gently over τ_obst, never with 1/Δt.
        t_inv = 1.0 / tau_obst if (dist >= rb or not border_hard) else inv_dt
        c = (rb - dist) * t_inv
        lines[nl, 0] = -border[e, 3] * c
        lines[nl, 1] = border[e, 2] * c
        lines[nl, 2] = border[e, 2]
        lines[nl, 3] = border[e, 3]
        nl += 1
    return nl


@njit(cache=True)
def agent_lines(lines, nl, i, pos, vel, radii, inv_tau, inv_dt, resp_mode, resp_scalar, resp_mat, nb_idx, count):
    """Append agent i's ORCA line for each of its ``count`` neighbours ``nb_idx``; return the line count."""
    px = pos[i, 0]
    py = pos[i, 1]
    vx = vel[i, 0]
    vy = vel[i, 1]
    for s in range(count):
        j = nb_idx[s]
        alpha = resp_mat[i, j] if resp_mode == 1 else resp_scalar
        tie = 1.0 if i < j else -1.0
        qx, qy, dx, dy = orca_line(pos[j, 0] - px, pos[j, 1] - py, vx - vel[j, 0], vy - vel[j, 1],
                                   vx, vy, radii[i] + radii[j], inv_tau, inv_dt, alpha, tie)
        lines[nl, 0] = qx
        lines[nl, 1] = qy
        lines[nl, 2] = dx
        lines[nl, 3] = dy
        nl += 1
    return nl


@njit(cache=True)
def evasion_optimum(i, pos, vel, pref, radii, vmax, resp_mat, nb_idx, count, border, rb, horizon,
                    nc_pos, nc_vel, nc_rad, inset, co_pos, co_vel, co_rad, co_share, co_horizon):
    """The velocity agent i optimises toward: its preferred one, or the evasion planner's target when
    neighbours ignore it (α_ji = 0 < α_ij), or leave it all of the pair's avoidance (α_ij = 1 > α_ji);
    matrix α only. With ``co_horizon`` > 0 the other (cooperative) neighbours count in the plans' scores
    for ``co_horizon`` s. The rest are scratch buffers."""
    n_nc = 0
    n_co = 0
    for s in range(count):
        j = nb_idx[s]
        a_ij = resp_mat[i, j]
        a_ji = resp_mat[j, i]
        if a_ij > 0.0 and (a_ji == 0.0 or (a_ij >= 1.0 and a_ji < a_ij)):
            nc_pos[n_nc, 0] = pos[j, 0]
            nc_pos[n_nc, 1] = pos[j, 1]
            nc_vel[n_nc, 0] = vel[j, 0]
            nc_vel[n_nc, 1] = vel[j, 1]
            nc_rad[n_nc] = radii[i] + radii[j]
            n_nc += 1
        elif co_horizon > 0.0:
            co_pos[n_co, 0] = pos[j, 0]
            co_pos[n_co, 1] = pos[j, 1]
            co_vel[n_co, 0] = vel[j, 0]
            co_vel[n_co, 1] = vel[j, 1]
            co_rad[n_co] = radii[i] + radii[j]
            co_share[n_co] = a_ij
            n_co += 1
    if n_nc == 0:
        return pref[i, 0], pref[i, 1]
    for e in range(border.shape[0]):  # the border's edges moved inward by the border radius
        inset[e, 0] = border[e, 0] - border[e, 3] * rb
        inset[e, 1] = border[e, 1] + border[e, 2] * rb
        inset[e, 2] = border[e, 2]
        inset[e, 3] = border[e, 3]
    return evasion_target(pos[i, 0], pos[i, 1], pref[i, 0], pref[i, 1], vmax, nc_pos, nc_vel, nc_rad, n_nc,
                          inset, horizon, co_pos, co_vel, co_rad, co_share, n_co, co_horizon)


@njit(cache=True)
def record_agent(i, lines, nl, n_strict, n_hard, x, y, used, nb_idx, count, out):
    """Write agent i's lines, counts, neighbours, LP3 flag and largest penetration into ``out``."""
    out_lines, out_counts, out_nbrs, out_lp3, out_pen = out
    pen = 0.0
    for k in range(nl):
        for c in range(4):
            out_lines[i, k, c] = lines[k, c]
        pen = max(pen, _det(lines[k, 2], lines[k, 3], lines[k, 0] - x, lines[k, 1] - y))
    out_counts[i, 0] = n_strict
    out_counts[i, 1] = n_hard
    out_counts[i, 2] = nl
    for s in range(count):
        out_nbrs[i, s] = nb_idx[s]
    out_lp3[i] = used != LP2_SOLVED
    out_pen[i] = pen


class KernelParams(NamedTuple):
    """What ``solve_all`` takes from ``Parameters``, built once per run by field name (units as there)."""

    radii: np.ndarray  # (n,) m
    max_speeds: np.ndarray  # (n,) m/s
    inv_tau: np.ndarray  # (n,) 1/τ, 1/s
    tau_obst: np.ndarray  # (n,) s
    neighbor_dist: np.ndarray  # (n,) m
    max_neighbors: np.ndarray  # (n,) int64
    border_radii: np.ndarray  # (n,) m
    evasion_horizon: np.ndarray  # (n,) s; read only with ``evade``
    border: np.ndarray  # (m, 4) mission-space edges as lines
    inv_dt: float  # 1/Δt, 1/s
    border_hard: bool
    evade: bool
    evasion_cooperative: np.ndarray  # (n,) s


@njit(cache=True)
def line_capacity(vc_start, max_neighbors, n_border):
    """Lines one agent can have at most (velocity polygon + up to two per border edge + neighbours + 1), and
    the most neighbours of any agent: the sizes of ``solve_all``'s scratch and of the recorded lines."""
    max_vc = 0
    for i in range(vc_start.shape[0] - 1):
        max_vc = max(max_vc, vc_start[i + 1] - vc_start[i])
    k_max = 0
    for i in range(max_neighbors.shape[0]):
        k_max = max(k_max, max_neighbors[i])
    return max_vc + 2 * n_border + k_max + 1, k_max  # a virtual border gives up to two lines per edge


@njit(cache=True)
def solve_all(pos, vel, pref, resp_mode, resp_scalar, resp_mat, vc_lines, vc_start, params, record, out_vel, out,
              out_outcome):
    """Compute every agent's new velocity from the old state (RVO2 ``doStep``'s first loop).

    Per agent, RVO2's ``computeNewVelocity`` sections: neighbour search, hard lines (velocity polygon,
    then border), agent lines, the optimisation target (evasion), LP2/LP3. ``params`` is a
    ``KernelParams`` (``Parameters.kernel``); its ``border`` holds the (m, 4) mission-space edges of a
    CCW convex polygon (m may be 0). Agent i owns velocity-polygon rows
    ``vc_start[i]:vc_start[i+1]``. With ``record``, ``out`` = (lines, counts ``(n_strict, n_hard,
    n_lines)``, neighbours, LP3 flags, largest penetration) is filled. ``out_outcome`` (n,) int8 always
    receives each agent's ``LP2_SOLVED`` / ``LP3_RAN`` / ``HARD_CONFLICT`` (cheap: one byte per agent).
    """
    p = params
    radii, vmax, inv_tau, tau_obst, neighbor_dist = p.radii, p.max_speeds, p.inv_tau, p.tau_obst, p.neighbor_dist
    max_neighbors, border_radii, horizon, border, inv_dt = p.max_neighbors, p.border_radii, p.evasion_horizon, \
        p.border, p.inv_dt
    border_hard, evade, co_horizon = p.border_hard, p.evade, p.evasion_cooperative
    n = pos.shape[0]
    if n == 0:
        return
    order, node_int, node_box = build_tree(pos)
    n_cap, k_max = line_capacity(vc_start, max_neighbors, border.shape[0])
    m = border.shape[0]
    lines = np.zeros((n_cap, 4))
    proj = np.zeros((n_cap, 4))
    nb_idx = np.zeros(k_max + 1, dtype=np.int64)
    nb_d2 = np.zeros(k_max + 1)
    border_d = np.zeros(m + 1)
    border_k = np.zeros(m + 1, dtype=np.int64)
    stack_node = np.zeros(2 * n + 2, dtype=np.int64)
    stack_d2 = np.zeros(2 * n + 2)
    inset = np.zeros((m, 4))
    nc_pos = np.zeros((k_max + 1, 2))
    nc_vel = np.zeros((k_max + 1, 2))
    nc_rad = np.zeros(k_max + 1)
    co_pos = np.zeros((k_max + 1, 2))
    co_vel = np.zeros((k_max + 1, 2))
    co_rad = np.zeros(k_max + 1)
    co_share = np.zeros(k_max + 1)
    for i in range(n):
        rng = neighbor_dist[i]
        count = query_neighbors(i, pos, order, node_int, node_box, rng * rng, max_neighbors[i],
                                resp_mode, resp_scalar, resp_mat, nb_idx, nb_d2, stack_node, stack_d2)
        n_strict = velocity_polygon_lines(lines, 0, vc_lines, vc_start[i], vc_start[i + 1])
        if border_hard:
            n_hard = border_lines(lines, n_strict, pos[i, 0], pos[i, 1], border, border_radii[i], tau_obst[i],
                                  inv_dt, vmax[i], True, border_d, border_k)
            n_soft = n_hard
        else:  # a virtual border: the centre's lines hard, the footprint's softened with the agents' in LP3
            n_hard = border_lines(lines, n_strict, pos[i, 0], pos[i, 1], border, 0.0, tau_obst[i], inv_dt,
                                  vmax[i], True, border_d, border_k)
            n_soft = border_lines(lines, n_hard, pos[i, 0], pos[i, 1], border, border_radii[i], tau_obst[i],
                                  inv_dt, vmax[i], False, border_d, border_k)
        nl = agent_lines(lines, n_soft, i, pos, vel, radii, inv_tau[i], inv_dt, resp_mode, resp_scalar,
                         resp_mat, nb_idx, count)
        if evade and resp_mode == 1:
            opt_x, opt_y = evasion_optimum(i, pos, vel, pref, radii, vmax[i], resp_mat, nb_idx, count, border,
                                           border_radii[i], horizon[i], nc_pos, nc_vel, nc_rad, inset, co_pos,
                                           co_vel, co_rad, co_share, co_horizon[i])
        else:
            opt_x = pref[i, 0]
            opt_y = pref[i, 1]
        x, y, used = solve_lines(lines, nl, n_strict, n_hard, vmax[i], opt_x, opt_y, proj)
        out_vel[i, 0] = x
        out_vel[i, 1] = y
        out_outcome[i] = used
        if record:
            record_agent(i, lines, nl, n_strict, n_hard, x, y, used, nb_idx, count, out)
