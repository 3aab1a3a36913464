"""Compiled (numba) kernels of the evasion planner: where to aim when non-cooperative agents come.

Against an agent that ignores it, ORCA's half-plane often says "run ahead of it", which in a bounded
space ends pinned at the border. The planner scores straight-line plans "drive at u, then wait at the
border" by their first contact with non-cooperative neighbours that keep their velocities, keeps the
preferred velocity when its plan is safe for the horizon, and otherwise hands ORCA the latest-contact
candidate as its optimisation target (the half-planes still hold). With ``co_horizon`` > 0 (the
scenario's ``evasion_counts_cooperative``) the candidates near the latest contact also compete on how soon
they drive into a cooperative neighbour, so that a robot does not escape into the next one of a column.
The derivation is in docs/algorithms.md, section "ORCA".

==================  =====  ====================================================================
constant            unit   meaning
==================  =====  ====================================================================
DIRECTIONS          -      candidate directions, evenly spaced (16: every 22.5 degrees)
SPEED_FRACTIONS     -      fractions of the agent's top speed tried in every direction
TOLERANCE           s      candidates this close to the latest first contact compete on cooperative
                           neighbours too (``co_horizon`` > 0)
==================  =====  ====================================================================
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

#: Directions tried per speed (every 360 / 16 = 22.5 degrees).
DIRECTIONS = 16
#: Fractions of the top speed tried in every direction.
SPEED_FRACTIONS = (0.35, 0.7, 1.0)
#: s: candidates whose first contact with non-cooperative agents is this close to the latest one also
#: compete on how soon they drive into cooperative neighbours (when those count).
TOLERANCE = 1.0


@njit(cache=True)
def first_contact(qx, qy, wx, wy, radius, duration):
    """Earliest s in [0, duration] with |q + w s| < radius (s = 0 when already closer); inf if none."""
    c = qx * qx + qy * qy - radius * radius
    if c < 0.0:
        return 0.0
    a = wx * wx + wy * wy
    b = qx * wx + qy * wy
    if a <= 0.0 or b >= 0.0:
        return math.inf
    disc = b * b - a * c
    if disc < 0.0:
        return math.inf
    s = (-b - math.sqrt(disc)) / a
    return s if s <= duration else math.inf


@njit(cache=True)
def first_approach(qx, qy, wx, wy, radius, duration):
    """As ``first_contact``, but a pair already closer than ``radius`` counts only while it closes in
    (0 if q·w < 0, else inf): cooperative neighbours packed within the inflated radii block only the
    plans that drive into them."""
    if qx * qx + qy * qy < radius * radius:
        return 0.0 if qx * wx + qy * wy < 0.0 else math.inf
    return first_contact(qx, qy, wx, wy, radius, duration)


@njit(cache=True)
def time_to_border(px, py, ux, uy, inset_lines):
    """How long centre p moving at u stays inside the polygon of ``inset_lines`` ([px, py, dx, dy],
    inside = left of d); 0 when it is outside and moving further out, inf without a border."""
    t = math.inf
    for e in range(inset_lines.shape[0]):
        nx = -inset_lines[e, 3]
        ny = inset_lines[e, 2]
        dist = nx * (px - inset_lines[e, 0]) + ny * (py - inset_lines[e, 1])
        rate = nx * ux + ny * uy
        if rate < 0.0:
            t = min(t, max(dist, 0.0) / -rate)
    return t


@njit(cache=True)
def _meet(qx, qy, wx, wy, radius, duration, approach):
    return first_approach(qx, qy, wx, wy, radius, duration) if approach else \
        first_contact(qx, qy, wx, wy, radius, duration)


@njit(cache=True)
def contact_time(px, py, ux, uy, pos, vel, radius, share, n, inset_lines, horizon, approach):
    """When (s; inf if not within ``horizon``) the plan "drive at u, then wait at the border" first meets one
    of the ``n`` agents at ``pos`` that keep their velocities ``vel``; ``radius`` are combined radii.

    Each agent's time is divided by the planner's ``share`` of that pair's avoidance: a cooperative neighbour
    gives way by the rest (with α = 0.5 contact comes at the earliest twice as late); a non-cooperative one
    leaves it all (share 1). ``approach``: a pair already closer than its radius counts only while it closes
    in (``first_approach``: cooperative neighbours packed within the inflated radii), else at once.
    """
    t_stop = min(time_to_border(px, py, ux, uy, inset_lines), horizon)
    sx = px + ux * t_stop
    sy = py + uy * t_stop
    best = math.inf
    for k in range(n):
        ox = pos[k, 0]
        oy = pos[k, 1]
        vx = vel[k, 0]
        vy = vel[k, 1]
        t = _meet(px - ox, py - oy, ux - vx, uy - vy, radius[k], t_stop, approach)
        if t == math.inf and t_stop < horizon:  # the waiting leg, from the stop at the border
            t2 = _meet(sx - ox - vx * t_stop, sy - oy - vy * t_stop, -vx, -vy, radius[k], horizon - t_stop, approach)
            if t2 < math.inf:
                t = t_stop + t2
        best = min(best, t / share[k])
    return best


@njit(cache=True)
def evasion_target(px, py, pref_x, pref_y, vmax, others_pos, others_vel, others_radius, n_others,
                   inset_lines, horizon, co_pos, co_vel, co_radius, co_share, n_co, co_horizon):
    """Return the velocity ORCA should aim for: the preferred one if its plan is safe from the
    non-cooperative agents for ``horizon``, else the candidate plan whose first contact with them is
    latest (ties: nearest the preferred velocity). With ``co_horizon`` > 0 and cooperative neighbours,
    every candidate within ``TOLERANCE`` s of that latest contact competes on the earlier of its contact
    and how soon it drives into a cooperative neighbour (``contact_time``, within ``co_horizon``)."""
    if n_others == 0:
        return pref_x, pref_y
    alone = np.ones(n_others)  # non-cooperative agents leave the planner all of the avoidance
    if contact_time(px, py, pref_x, pref_y, others_pos, others_vel, others_radius, alone, n_others, inset_lines,
                    horizon, False) >= horizon:
        return pref_x, pref_y
    m = DIRECTIONS * len(SPEED_FRACTIONS) + 1
    cand_x = np.zeros(m)  # candidate 0: stand still
    cand_y = np.zeros(m)
    t_nc = np.empty(m)
    k = 1
    for a in range(DIRECTIONS):
        ang = 2.0 * math.pi * a / DIRECTIONS
        cx = math.cos(ang)
        cy = math.sin(ang)
        for f in SPEED_FRACTIONS:
            cand_x[k] = cx * f * vmax
            cand_y[k] = cy * f * vmax
            k += 1
    for k in range(m):
        t_nc[k] = min(contact_time(px, py, cand_x[k], cand_y[k], others_pos, others_vel, others_radius, alone,
                                   n_others, inset_lines, horizon, False), horizon)
    score = t_nc
    if co_horizon > 0.0 and n_co > 0:
        latest = t_nc.max()
        score = np.full(m, -1.0)  # out of the running
        for k in range(m):
            if t_nc[k] >= latest - TOLERANCE:
                score[k] = min(t_nc[k], contact_time(px, py, cand_x[k], cand_y[k], co_pos, co_vel, co_radius,
                                                     co_share, n_co, inset_lines, co_horizon, True))
    best = 0
    best_d = pref_x * pref_x + pref_y * pref_y
    for k in range(1, m):
        d = (cand_x[k] - pref_x) ** 2 + (cand_y[k] - pref_y) ** 2
        if score[k] > score[best] + 1e-9 or (abs(score[k] - score[best]) <= 1e-9 and d < best_d):
            best = k
            best_d = d
    return cand_x[best], cand_y[best]
