"""Compiled (numba) per-physics-step kernels: the wheel-speed PI, the holonomic force law, the contact scan.

The loop calls these once per physics step (25 times per control tick at 2 ms / 50 ms), so they are
written as plain loops over MuJoCo's own arrays (``data.qvel``, ``data.ctrl``, ``data.contact``) that
read and write in place: no temporary arrays, no fancy indexing, one call per step.

Each kernel computes *exactly* the arithmetic of the numpy reference it replaces, operation for
operation, so results do not change (tests compare them bit for bit):

- ``wheel_pi`` is ``covmj.physics.actuation.WheelSpeedPI.__call__`` (PI with conditional-integration
  anti-windup, saturated at the motor torque); ``planar_drive`` is the same PI for the planar
  diff-drive variant, its torques turned into base forces (no numpy reference: the variant is new);
- ``holonomic_control`` is ``covmj.physics.actuation.HolonomicVelocityController.__call__`` (force law
  with feed-forward and norm limit, yaw PD). Its yaw input stays a numpy computation: numpy's SIMD
  ``sin``/``cos`` round differently from the C library's that numba calls, so the wrapped yaw is handed in;
- ``contact_onsets`` is ``covmj.physics.collisions.CollisionCounter.update``/``_touch`` (entity pairs of
  touching contacts, onsets after ``debounce`` apart, episode depths), with the per-pair memory kept in
  dictionaries of the pairs that ever touched instead of (n + 1)² arrays.

No MuJoCo import: the kernels see arrays only.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, types
from numba.typed import Dict

__all__ = ["contact_onsets", "holonomic_control", "new_pair_table", "planar_drive", "wheel_pi"]


@njit(cache=True)
def _pi_step(err, kp, ki, tmax, dt, integral, j, s):
    """One wheel's PI step on speed error ``err``: update ``integral[j, s]``, return the torque (N m)."""
    trial = integral[j, s] + err * dt
    raw = kp * err + ki * trial
    # conditional integration: freeze the integral while saturated and pushed further in
    if not (abs(raw) > tmax and raw * err > 0):
        integral[j, s] = trial
    out = kp * err + ki * integral[j, s]
    if out < -tmax:
        return -tmax
    if out > tmax:
        return tmax
    return out


@njit(cache=True)
def wheel_pi(reference, rows, qvel, wheel_dofs, kp, ki, max_torque, dt, integral, ctrl, wheel_actuators):
    """Advance the wheel-speed PI of the wheels in ``rows`` one step; write their torques into ``ctrl`` (N m).

    ``reference``, ``kp``, ``ki``, ``max_torque``, ``integral`` are (n_dd, 2), of which rows ``rows`` (n_w,)
    run here; the measured speed of wheel (rows[t], s) is ``qvel[wheel_dofs[t, s]]`` and its torque goes to
    ``ctrl[wheel_actuators[t, s]]``. ``integral`` is updated in place.
    """
    for t in range(rows.shape[0]):
        j = rows[t]
        for s in range(2):
            err = reference[j, s] - qvel[wheel_dofs[t, s]]
            ctrl[wheel_actuators[t, s]] = _pi_step(err, kp[j, s], ki[j, s], max_torque[j, s], dt, integral, j, s)


@njit(cache=True)
def planar_drive(reference, rows, qpos, qvel, base_qpos, base_qvel, yaw_offset, radius, half_track, kp, ki,
                 max_torque, dt, integral, lateral_mass, lateral_grip, ctrl, base_actuators):
    """Wheel-speed PI of planar diff drives, its torques as base forces, plus the tyres' lateral grip.

    A planar diff drive (``assets/khepera3/khepera3_planar.xml``) has no wheel bodies: its wheel speeds
    are those of rolling without slip, ω = (v_forward ∓ ω_yaw L/2) / r, from the base velocity
    ``qvel[base_qvel[j]]`` = [vx, vy, ω_yaw]; the PI (as ``wheel_pi``) gives the torques τl, τr, applied
    as a forward force (τl + τr) / r and a yaw torque (τr − τl) (L/2) / r. The lateral force
    −m_lat v_lateral / dt cancels the sideways velocity within the step (the implicit integrator damps
    the slides, so it adds no energy) and is bounded by ``lateral_grip`` = μ m g: a robot pushed harder
    sideways slides, as a tyre does. ``reference``, ``kp``, ``ki``, ``max_torque``, ``integral`` are
    (n_dd, 2), of which rows ``rows`` (n_p,) run here; ``base_qpos``, ``base_qvel``, ``base_actuators`` (n_p, 3)
    and ``yaw_offset``, ``radius``, ``half_track``, ``lateral_mass``, ``lateral_grip`` (n_p,) are per planar robot.
    """
    for t in range(rows.shape[0]):
        j = rows[t]
        yaw = qpos[base_qpos[t, 2]] + yaw_offset[t]
        c = math.cos(yaw)
        s = math.sin(yaw)
        vx = qvel[base_qvel[t, 0]]
        vy = qvel[base_qvel[t, 1]]
        w = qvel[base_qvel[t, 2]]
        forward = c * vx + s * vy
        lateral = c * vy - s * vx
        r, half = radius[t], half_track[t]
        left = _pi_step(reference[j, 0] - (forward - w * half) / r, kp[j, 0], ki[j, 0], max_torque[j, 0], dt,
                        integral, j, 0)
        right = _pi_step(reference[j, 1] - (forward + w * half) / r, kp[j, 1], ki[j, 1], max_torque[j, 1], dt,
                         integral, j, 1)
        drive = (left + right) / r
        grip = -lateral_mass[t] * lateral / dt
        if grip > lateral_grip[t]:
            grip = lateral_grip[t]
        elif grip < -lateral_grip[t]:
            grip = -lateral_grip[t]
        ctrl[base_actuators[t, 0]] = c * drive - s * grip
        ctrl[base_actuators[t, 1]] = s * drive + c * grip
        ctrl[base_actuators[t, 2]] = (right - left) * half / r


@njit(cache=True)
def holonomic_control(v_ref, yaw_ref, yaw, qvel, base_qvel, mass, yaw_inertia, max_force, max_yaw_torque,
                      damping, time_constant, wy_sq, two_wy, ctrl, base_actuators):
    """Write [force_x, force_y, torque_yaw] of every holonomic base into ``ctrl``.

    ``v_ref`` (n_h, 2) m/s, ``yaw_ref`` and ``yaw`` (n_h,) rad (``yaw`` wrapped to (-π, π] by the
    caller), velocities ``qvel[base_qvel[j]]`` = [vx, vy, ω]; ``wy_sq`` = ω_y², ``two_wy`` = 2 ω_y
    (precomputed as the reference computes them).
    """
    two_pi = 2 * np.pi
    for j in range(v_ref.shape[0]):
        vx = qvel[base_qvel[j, 0]]
        vy = qvel[base_qvel[j, 1]]
        w = qvel[base_qvel[j, 2]]
        fx = mass[j] * (v_ref[j, 0] - vx) / time_constant + damping[j] * v_ref[j, 0]
        fy = mass[j] * (v_ref[j, 1] - vy) / time_constant + damping[j] * v_ref[j, 1]
        norm = math.hypot(fx, fy)
        scale = max_force[j] / max(norm, 1e-300)
        if scale > 1.0:
            scale = 1.0
        err = yaw_ref[j] - yaw[j]
        err = np.pi - np.mod(np.pi - err, two_pi)  # shortest way round (numba's np.mod is numpy's)
        torque = yaw_inertia[j] * (wy_sq * err - two_wy * w)
        tmax = max_yaw_torque[j]
        if torque < -tmax:
            torque = -tmax
        elif torque > tmax:
            torque = tmax
        ctrl[base_actuators[j, 0]] = fx * scale
        ctrl[base_actuators[j, 1]] = fy * scale
        ctrl[base_actuators[j, 2]] = torque


def new_pair_table() -> Dict:
    """Return an empty typed dict pair key (int64) -> float64, the per-pair memory of ``contact_onsets``."""
    return Dict.empty(key_type=types.int64, value_type=types.float64)


@njit(cache=True)
def contact_onsets(geom, dist, entity_of_geom, n_entities, t, prev_t, debounce, last_touch, episode_depth):
    """Scan one step's contacts; return (onset keys, their previous episode depth, their depth, min agent dist).

    ``geom`` (ncon, 2) and ``dist`` (ncon,) are ``data.contact.geom`` / ``.dist``. Geoms map to entities
    (agents 0..n-1, the wall n = ``n_entities`` - 1, -1 for the floor and static geoms); a pair's key is
    ``lo * n_entities + hi``. Contacts with ``dist <= 0`` between two different entities touch: a pair not
    touching at the previous update (``last_touch < prev_t``) that has been apart ``debounce`` (1e-9 s
    slack) has an onset. ``last_touch`` and ``episode_depth`` (typed dicts, see ``new_pair_table``) are
    updated in place. Onset keys come sorted; the min distance covers agent-agent contacts (wall
    excluded; ``inf`` when there is none).
    """
    ncon = dist.shape[0]
    wall = n_entities - 1
    min_dist = np.inf
    keys = np.empty(ncon, dtype=np.int64)
    depths = np.empty(ncon)
    is_new = np.zeros(ncon, dtype=np.bool_)
    m = 0
    for c in range(ncon):
        a = entity_of_geom[geom[c, 0]]
        b = entity_of_geom[geom[c, 1]]
        if a < 0 or b < 0 or a == b:
            continue
        lo, hi = (a, b) if a < b else (b, a)
        d = dist[c]
        if hi < wall and d < min_dist:
            min_dist = d
        if d <= 0.0:
            key = lo * n_entities + hi
            last = last_touch.get(key, -np.inf)
            keys[m] = key
            depths[m] = -d
            # the values before this update decide, also for a pair with several contacts this step
            is_new[m] = (not last >= prev_t) and (t - last >= debounce - 1e-9)
            m += 1
    n_new = 0
    for k in range(m):
        if is_new[k]:
            n_new += 1
    onsets = np.unique(keys[:m][is_new[:m]]) if n_new else np.empty(0, dtype=np.int64)
    old_depth = np.empty(onsets.size)
    for k in range(onsets.size):  # a new episode of the pair starts at depth 0
        old_depth[k] = episode_depth.get(onsets[k], 0.0)
        episode_depth[onsets[k]] = 0.0
    for k in range(m):
        if depths[k] > episode_depth.get(keys[k], 0.0):
            episode_depth[keys[k]] = depths[k]
        elif keys[k] not in episode_depth:
            episode_depth[keys[k]] = 0.0
        last_touch[keys[k]] = t
    new_depth = np.empty(onsets.size)
    for k in range(onsets.size):
        new_depth[k] = episode_depth[onsets[k]]
    return onsets, old_depth, new_depth, min_dist
