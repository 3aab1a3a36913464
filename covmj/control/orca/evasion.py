"""Compiled (numba) kernels of the evasion planner: where to aim when non-cooperative agents come.

Against an agent that ignores it, ORCA's half-plane often says "run ahead of it", which in a bounded
space ends pinned at the border. The planner scores straight-line plans "drive at u, then wait at the
border" by their first contact with non-cooperative neighbours that keep their velocities, keeps the
preferred velocity when its plan is safe for the horizon, and otherwise hands ORCA the latest-contact
candidate as its optimisation target (the half-planes still hold). The derivation is in
docs/algorithms.md, section "ORCA".

==================  =====  ====================================================================
constant            unit   meaning
==================  =====  ====================================================================
DIRECTIONS          -      candidate directions, evenly spaced (16: every 22.5 degrees)
SPEED_FRACTIONS     -      fractions of the agent's top speed tried in every direction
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
def plan_contact_time(px, py, ux, uy, others_pos, others_vel, others_radius, n_others, inset_lines,
                      horizon):
    """First contact time (s, ``horizon`` if none sooner) of the plan "drive at u, then wait at the
    border" against agents that keep their velocities; ``others_radius`` are combined radii."""
    t_stop = min(time_to_border(px, py, ux, uy, inset_lines), horizon)
    sx = px + ux * t_stop
    sy = py + uy * t_stop
    best = math.inf
    for k in range(n_others):
        ox = others_pos[k, 0]
        oy = others_pos[k, 1]
        vx = others_vel[k, 0]
        vy = others_vel[k, 1]
        rr = others_radius[k]
        t = first_contact(px - ox, py - oy, ux - vx, uy - vy, rr, t_stop)
        if t == math.inf and t_stop < horizon:
            t2 = first_contact(sx - ox - vx * t_stop, sy - oy - vy * t_stop, -vx, -vy, rr, horizon - t_stop)
            if t2 < math.inf:
                t = t_stop + t2
        best = min(best, t)
    return min(best, horizon)


@njit(cache=True)
def evasion_target(px, py, pref_x, pref_y, vmax, others_pos, others_vel, others_radius, n_others,
                   inset_lines, horizon):
    """Return the velocity ORCA should aim for: the preferred one if its plan is safe for ``horizon``,
    else the candidate plan whose first contact is latest (ties: nearest the preferred velocity)."""
    if n_others == 0:
        return pref_x, pref_y
    if plan_contact_time(px, py, pref_x, pref_y, others_pos, others_vel, others_radius, n_others,
                         inset_lines, horizon) >= horizon:
        return pref_x, pref_y
    best_t = plan_contact_time(px, py, 0.0, 0.0, others_pos, others_vel, others_radius, n_others,
                               inset_lines, horizon)
    best_x = 0.0
    best_y = 0.0
    best_d = pref_x * pref_x + pref_y * pref_y
    for a in range(DIRECTIONS):
        ang = 2.0 * math.pi * a / DIRECTIONS
        cx = math.cos(ang)
        cy = math.sin(ang)
        for f in SPEED_FRACTIONS:
            ux = cx * f * vmax
            uy = cy * f * vmax
            t = plan_contact_time(px, py, ux, uy, others_pos, others_vel, others_radius, n_others,
                                  inset_lines, horizon)
            d = (ux - pref_x) ** 2 + (uy - pref_y) ** 2
            if t > best_t + 1e-9 or (abs(t - best_t) <= 1e-9 and d < best_d):
                best_t = t
                best_x = ux
                best_y = uy
                best_d = d
    return best_x, best_y
