"""The tracking law's error bound, as the tests use it to check S_AHV (moved here from the library: only
tests called it). ``epsilon_for`` is the error the saturated law makes over one time to heading."""

from __future__ import annotations

import numpy as np

from covmj.control.nonholonomic import finite_array, positive_array, _sinc, effective_angle, optimal_linear_speed


def epsilon_for(v_h: np.ndarray, heading: np.ndarray | float, T: float, wheel_speed_limit: float,
                axle_track: float, bidirectional: bool = True) -> np.ndarray:
    """Return the tracking-error bound (m) of the saturated law for holonomic velocities ``v_h`` (..., 2).

    It is the error at t = T of the arc the law commits to (with the linear speed the wheel limits
    leave), or v_H |θ| / ω_max when the robot must turn in place (case D). For v_H inside S_AHV(ε) it
    is ≤ ε and equals ε on the boundary (``max_holonomic_speed``). Above the top speed v_w the robot
    keeps losing ground after T; the value is then the error at T. ``heading`` and the robot parameters broadcast
    against ``v_h[..., 0]``.
    """
    T = positive_array(T, "T", "s")
    vw = positive_array(wheel_speed_limit, "wheel_speed_limit", "m/s")
    l = positive_array(axle_track, "axle_track", "m")
    v = finite_array(v_h, "v_h", "m/s")
    if v.shape[-1:] != (2,):
        raise ValueError(f"v_h: expected shape (..., 2), got {v.shape}")
    speed = np.hypot(v[..., 0], v[..., 1])
    theta = np.arctan2(v[..., 1], v[..., 0]) - finite_array(heading, "heading", "rad")
    th, _ = effective_angle(theta, bidirectional)
    a = np.abs(th)
    omega_max = 2 * vw / l
    v_lim = np.maximum(vw - 0.5 * l * np.minimum(a / T, omega_max), 0.0)
    lin = np.minimum(optimal_linear_speed(speed, a), v_lim)
    # e(T) = |lin T (sinc a, (a/2) sinc²(a/2)) − v_H T (cos a, sin a)|
    ex = lin * _sinc(a) - speed * np.cos(a)
    ey = lin * (a / 2) * _sinc(a / 2) ** 2 - speed * np.sin(a)
    arc = T * np.hypot(ex, ey)
    return np.where(a / T > omega_max, speed * a / omega_max, arc)


def enlarged_radius(radius: np.ndarray | float, eps: np.ndarray | float) -> np.ndarray:
    """Return r' = r + ε (m): the radius avoidance uses for a robot that tracks within ε."""
    return np.asarray(radius, dtype=float) + np.asarray(eps, dtype=float)
