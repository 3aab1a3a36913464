"""Differential-drive kinematics of tracking: a holonomic velocity -> a unicycle command -> wheel speeds.

The non-holonomic ORCA tracking law (``covmj.control.nonholonomic``): an arc with ω = θ/T, the optimal
linear speed v*, the wheel limits and reverse driving. Pure numpy; the torque loops that follow these
references at the physics rate are in ``covmj.physics.actuation``.
"""

from __future__ import annotations

import math

import numpy as np

from covmj.control import nonholonomic as nh

__all__ = ["DEFAULT_STOP_SPEED", "holonomic_to_unicycle", "unicycle_command", "unicycle_to_wheel_speeds",
           "wheel_speeds"]

DEFAULT_STOP_SPEED = 1e-3  # m/s: holonomic commands slower than this stop the robot (no spinning in place)


# The checks of this module are the non-holonomic ones (one wording for the whole law).
_finite = nh.finite_array
_positive = nh.positive_array


# ----------------------------------------------------------------------------- kinematics (no MuJoCo)
def holonomic_to_unicycle(v_h: np.ndarray, heading: np.ndarray, T: float, wheel_radius: np.ndarray | float,
                          axle_track: np.ndarray | float, max_wheel_speed: np.ndarray | float, *,
                          bidirectional: bool = True,
                          stop_speed: float = DEFAULT_STOP_SPEED) -> tuple[np.ndarray, np.ndarray]:
    """Return the unicycle command (v (n,) m/s, ω (n,) rad/s) that tracks ``v_h`` (n, 2) m/s.

    θ = angle of v_H relative to the heading (or to heading + π when ``bidirectional`` and that is
    closer: the robot reverses, v < 0). Then ω = θ/T and v = v* = |v_H| (θ/2) cot(θ/2), saturated as
    ``max_holonomic_speed`` assumes: ω is kept (clipped at ω_max = 2 v_w / l) and |v| at
    v_w − (l/2)|ω|, with v_w = wheel_radius × max_wheel_speed, so |v| + (l/2)|ω| ≤ v_w.
    |v_H| ≤ ``stop_speed`` gives (0, 0).

    | argument          | unit  | shape         |
    |-------------------|-------|---------------|
    | ``v_h``           | m/s   | (n, 2) world  |
    | ``heading``       | rad   | (n,)          |
    | ``T``             | s     | scalar        |
    | ``wheel_radius``  | m     | (n,) or scalar|
    | ``axle_track``    | m     | (n,) or scalar|
    | ``max_wheel_speed`` | rad/s | (n,) or scalar|
    """
    v = _finite(v_h, "v_h", "m/s")
    if v.ndim != 2 or v.shape[1] != 2:
        raise ValueError(f"v_h: expected shape (n, 2), got {v.shape}")
    h = _finite(heading, "heading", "rad")
    if h.shape != (len(v),):
        raise ValueError(f"heading: expected shape ({len(v)},), got {h.shape}")
    T = float(_positive(T, "T", "s"))
    vw = _positive(wheel_radius, "wheel_radius", "m") * _positive(max_wheel_speed, "max_wheel_speed", "rad/s")
    l = _positive(axle_track, "axle_track", "m")
    if not (math.isfinite(stop_speed) and stop_speed >= 0):
        raise ValueError(f"stop_speed: expected a finite value >= 0 m/s, got {stop_speed!r}")
    return unicycle_command(v, h, T, vw, l, bidirectional, stop_speed)


def unicycle_command(v: np.ndarray, heading: np.ndarray, T: float, vw: np.ndarray, l: np.ndarray,
                     bidirectional: bool, stop_speed: float) -> tuple[np.ndarray, np.ndarray]:
    """``holonomic_to_unicycle`` for inputs already checked, with the rim speed limit ``vw`` (m/s).

    No validation: the per-tick path (``covmj.physics.actuation.Tracker.plan``), whose arrays come from
    the simulation and whose parameters its constructor checked.
    """
    speed = np.hypot(v[:, 0], v[:, 1])
    theta, direction = nh.effective_angle_unchecked(np.arctan2(v[:, 1], v[:, 0]) - heading, bidirectional)
    omega_max = 2 * vw / l
    omega = np.clip(theta / T, -omega_max, omega_max)
    v_lim = np.maximum(vw - 0.5 * l * np.abs(omega), 0.0)
    lin = direction * np.minimum(nh.optimal_linear_speed(speed, theta), v_lim)
    moving = speed > stop_speed
    return np.where(moving, lin, 0.0), np.where(moving, omega, 0.0)


def unicycle_to_wheel_speeds(v: np.ndarray, omega: np.ndarray, wheel_radius: np.ndarray | float,
                             axle_track: np.ndarray | float,
                             max_wheel_speed: np.ndarray | float) -> np.ndarray:
    """Return wheel angular speeds (n, 2) [left, right] (rad/s) for the unicycle command (v, ω).

    v_L,R = v ∓ ω l/2, divided by the wheel radius. If a wheel would exceed ``max_wheel_speed`` both
    are scaled by the same factor, which keeps the curvature ω/v (the path) and slows down along it.
    """
    v = np.atleast_1d(_finite(v, "v", "m/s"))
    omega = np.atleast_1d(_finite(omega, "omega", "rad/s"))
    if v.shape != omega.shape or v.ndim != 1:
        raise ValueError(f"omega: expected the shape of v {v.shape}, got {omega.shape}")
    r = _positive(wheel_radius, "wheel_radius", "m")
    l = _positive(axle_track, "axle_track", "m")
    w_max = _positive(max_wheel_speed, "max_wheel_speed", "rad/s")
    return wheel_speeds(v, omega, r, l, w_max)


def wheel_speeds(v: np.ndarray, omega: np.ndarray, r: np.ndarray, l: np.ndarray,
                 w_max: np.ndarray) -> np.ndarray:
    """``unicycle_to_wheel_speeds`` for (n,) float arrays already checked (the per-tick path)."""
    half = 0.5 * omega * l
    wheels = np.stack([(v - half) / r, (v + half) / r], axis=1)
    peak = np.max(np.abs(wheels), axis=1)
    scale = np.where(peak > w_max, w_max / np.maximum(peak, 1e-300), 1.0)
    wheels = wheels * scale[:, None]
    # rounding can leave 1 ulp above the limit; clip so "within limits" holds exactly
    w_max_b = np.broadcast_to(w_max, peak.shape)[:, None]
    return np.clip(wheels, -w_max_b, w_max_b)
