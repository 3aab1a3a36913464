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
  with feed-forward and norm limit, yaw PD) on a yaw already wrapped to (-π, π].

``controls`` runs all three for one physics step on the tracker's state (``actuation.TrackerState``): it is
the one function both the Python path (``Tracker.apply``) and the compiled control period call, so the two
cannot drift apart. It wraps the holonomic yaw with the C library's ``sin``/``cos``/``atan2`` (numba's),
not numpy's SIMD loops, whose last bits can differ; measured on every bundled scenario, no result moved
(docs/performance.md, "The compiled control period"). No MuJoCo import: the kernels see arrays only.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["controls", "holonomic_control", "planar_drive", "wheel_pi"]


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


@njit(cache=True)
def controls(qpos, qvel, ctrl, state, gains, layout):
    """Write one physics step's controls of every agent into ``ctrl`` and advance the loops' state.

    ``state``, ``gains`` and ``layout`` are ``covmj.physics.actuation``'s ``TrackerState``, ``TrackerGains``
    and ``ControlLayout``; ``qpos``, ``qvel``, ``ctrl`` are MuJoCo's arrays, read and written in place.
    """
    s, g, lay = state, gains, layout
    wheel_pi(s.wheel_reference, lay.dd_wheeled, qvel, lay.wheel_dofs, g.kp, g.ki, g.max_torque, g.dt, s.integral,
             ctrl, lay.wheel_actuators)
    planar_drive(s.wheel_reference, lay.dd_planar, qpos, qvel, lay.planar_qpos, lay.planar_qvel, lay.planar_yaw_offset,
                 g.planar_radius, g.planar_half_track, g.kp, g.ki, g.max_torque, g.dt, s.integral, g.lateral_mass,
                 g.lateral_grip, ctrl, lay.planar_actuators)
    for j in range(lay.yaw_qpos.shape[0]):
        yaw = qpos[lay.yaw_qpos[j]] + lay.yaw_offset[j]
        s.yaw[j] = math.atan2(math.sin(yaw), math.cos(yaw))
    holonomic_control(s.velocity_reference, s.yaw_reference, s.yaw, qvel, lay.base_qvel, g.mass, g.yaw_inertia,
                      g.max_force, g.max_yaw_torque, g.damping, g.time_constant, g.yaw_bandwidth_sq,
                      g.two_yaw_bandwidth, ctrl, lay.base_actuators)
