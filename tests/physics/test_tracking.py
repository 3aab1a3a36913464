"""covmj.physics.actuation: the tracking law (kinematic, no MuJoCo) and the torque loops in real MuJoCo worlds."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from covmj.control import nonholonomic as nh
from covmj.specs import SPECS
from tracking_reference import epsilon_for
from covmj.physics.actuation import (HolonomicVelocityController, WheelSpeedPI, holonomic_to_unicycle, pi_gains,
                            unicycle_to_wheel_speeds)

T = 0.4
CTRL_DT = 0.05
ROBOTS = ["khepera3", "pioneer3dx", "epuck"]


def _params(name: str) -> tuple[float, float, float]:
    s = SPECS[name]
    return s.wheel_radius, s.axle_track, s.max_wheel_speed


def _arc_step(x: np.ndarray, y: np.ndarray, h: np.ndarray, v: np.ndarray, w: np.ndarray, dt: float):
    """Exact unicycle step for constant (v, ω) (vectorized)."""
    turning = np.abs(w) > 1e-12
    ws = np.where(turning, w, 1.0)
    dx = np.where(turning, v / ws * (np.sin(h + w * dt) - np.sin(h)), v * dt * np.cos(h))
    dy = np.where(turning, v / ws * (np.cos(h) - np.cos(h + w * dt)), v * dt * np.sin(h))
    return x + dx, y + dy, h + w * dt


def _replanned_run(v_h: np.ndarray, name: str, ctrl_dt: float, t_end: float, dt: float):
    """Simulate the memoryless law: every ctrl_dt recompute (v, ω) from the heading, hold it for the period.

    Returns per-period max deviation from the holonomic path started at that tick, the bound
    ``epsilon_for`` at each tick, and the deviation from the path started at t = 0.
    """
    r, l, wmax = _params(name)
    n = len(v_h)
    x, y, h = np.zeros(n), np.zeros(n), np.zeros(n)
    sub = int(round(ctrl_dt / dt))
    per_dev, bounds, from_start = [], [], np.zeros(n)
    t = 0.0
    for _ in range(int(round(t_end / ctrl_dt))):
        v, w = holonomic_to_unicycle(v_h, h, T, r, l, wmax)
        bounds.append(epsilon_for(v_h, h, T, r * wmax, l))
        x0, y0 = x.copy(), y.copy()
        dev = np.zeros(n)
        for k in range(1, sub + 1):
            x, y, h = _arc_step(x, y, h, v, w, dt)
            dev = np.maximum(dev, np.hypot(x - x0 - v_h[:, 0] * k * dt, y - y0 - v_h[:, 1] * k * dt))
            from_start = np.maximum(from_start, np.hypot(x - v_h[:, 0] * (t + k * dt), y - v_h[:, 1] * (t + k * dt)))
        t += ctrl_dt
        per_dev.append(dev)
    return np.array(per_dev), np.array(bounds), from_start, np.stack([x, y, h], axis=1)


# ----------------------------------------------------------------------------- kinematic law
@pytest.mark.parametrize("name", ROBOTS)
def test_law_is_the_arc_and_respects_wheel_limits(name):
    r, l, wmax = _params(name)
    vw = r * wmax
    theta = np.linspace(-math.pi, math.pi, 361)[1:]
    speed = 0.3 * vw
    v_h = speed * np.stack([np.cos(theta), np.sin(theta)], axis=1)
    v, w = holonomic_to_unicycle(v_h, np.zeros_like(theta), T, r, l, wmax)
    assert np.all(np.abs(v) + 0.5 * l * np.abs(w) <= vw * (1 + 1e-12))
    th_eff, direction = nh.effective_angle(theta)
    free = np.abs(th_eff) / T < 2 * vw / l  # ω = θ/T reachable
    np.testing.assert_allclose(w[free], th_eff[free] / T, rtol=1e-12)
    unsat = free & (nh.optimal_linear_speed(speed, th_eff) <= vw - 0.5 * l * np.abs(th_eff) / T)
    assert unsat.sum() > 100
    np.testing.assert_allclose(v[unsat], direction[unsat] * nh.optimal_linear_speed(speed, th_eff[unsat]),
                               rtol=1e-12)
    assert np.all(v[np.abs(theta) > math.pi / 2] <= 0)  # reverses for targets behind
    wheels = unicycle_to_wheel_speeds(v, w, r, l, wmax)
    assert np.all(np.abs(wheels) <= wmax)
    # wheel speeds give back (v, ω)
    np.testing.assert_allclose(r * wheels.mean(axis=1), v, atol=1e-12)
    np.testing.assert_allclose(r * (wheels[:, 1] - wheels[:, 0]) / l, w, atol=1e-9)


def test_stop_below_stop_speed_and_zero_is_finite():
    r, l, wmax = _params("khepera3")
    v, w = holonomic_to_unicycle(np.array([[0.0, 0.0], [0.0, 5e-4], [0.0, 0.05]]), np.zeros(3), T, r, l, wmax)
    assert v[0] == w[0] == 0.0 and v[1] == w[1] == 0.0
    assert w[2] > 0


@pytest.mark.parametrize("name", ROBOTS)
def test_replanned_tracking_stays_within_eps_of_each_ticks_holonomic_path(name):
    """Memoryless law, replanned every 50 ms, exact unicycle steps of 1 ms, many θ in (−π, π].

    Within each control period the robot must stay within ε(v_H, θ_k) of the holonomic path started at
    that tick (the guarantee ORCA's r + ε relies on) and ε(θ_k) never grows for a constant command.
    Integration slack 1e-9 m (exact arc steps: only rounding). Speeds: inside S_AHV (0.3 v_w), on its
    boundary for ε = 0.2 v_w T (saturated cases C and D included) and above top speed (1.3 v_w).
    """
    r, l, wmax = _params(name)
    vw = r * wmax
    theta = np.linspace(-math.pi, math.pi, 73)[1:]
    u = np.stack([np.cos(theta), np.sin(theta)], axis=1)
    boundary = nh.max_holonomic_speed(theta, 0.2 * vw * T, T, vw, l)
    v_h = np.concatenate([0.3 * vw * u, boundary[:, None] * u, 1.3 * vw * u])
    per_dev, bounds, _, final = _replanned_run(v_h, name, CTRL_DT, 3.0, 1e-3)
    assert np.all(per_dev <= bounds + 1e-9)
    assert np.all(np.diff(bounds, axis=0) <= 1e-12)
    # on the boundary the first period's bound is the allowed error
    np.testing.assert_array_less(bounds[0, 72:144], 0.2 * vw * T * (1 + 1e-9))
    # and the heading has converged to v_H (or its reverse) by the end
    th_final, _ = nh.effective_angle(theta - final[:, 2][:72])
    assert np.all(np.abs(th_final) < 0.02)


def test_from_start_deviation_matches_continuous_replanning_limit():
    """With ctrl_dt → 0 the heading error decays as θ0 e^{−t/T}; integrating the error rate gives the
    final offset from the path started at t = 0: lateral v_H T (θ0 + sin θ0)/2, along-track
    v_H T (ln(2 sin(θ0/2)/θ0) + (cos θ0 − 1)/2). Unsaturated speeds only. This is why a replanned law
    strays more than one arc's ε from the *first* tick's path."""
    r, l, wmax = _params("khepera3")
    theta0 = np.array([0.4, 0.9, 1.3, math.pi / 2])
    v_h = 0.08 * np.stack([np.cos(theta0), np.sin(theta0)], axis=1)
    _, _, from_start, _ = _replanned_run(v_h, "khepera3", 1e-3, 4.0, 1e-4)
    lat = 0.08 * T * (theta0 + np.sin(theta0)) / 2
    along = 0.08 * T * (np.log(2 * np.sin(theta0 / 2) / theta0) + (np.cos(theta0) - 1) / 2)
    np.testing.assert_allclose(from_start, np.hypot(lat, along), rtol=0.01)
    assert np.all(from_start > 1.5 * nh.tracking_error(0.08, theta0, T))


finite = st.floats(-1e3, 1e3, allow_nan=False)


@settings(max_examples=200, deadline=None)
@given(vx=finite, vy=finite, heading=finite, T_=st.floats(1e-3, 10.0), r=st.floats(1e-3, 1.0),
       l=st.floats(1e-3, 2.0), wmax=st.floats(1e-2, 100.0), bi=st.booleans(),
       zero=st.booleans())
def test_law_never_nan_and_wheels_within_limits(vx, vy, heading, T_, r, l, wmax, bi, zero):
    v_h = np.array([[0.0, 0.0] if zero else [vx, vy]])
    v, w = holonomic_to_unicycle(v_h, np.array([heading]), T_, r, l, wmax, bidirectional=bi)
    assert np.all(np.isfinite(v)) and np.all(np.isfinite(w))
    assert abs(v[0]) + 0.5 * l * abs(w[0]) <= r * wmax * (1 + 1e-9)
    wheels = unicycle_to_wheel_speeds(v, w, r, l, wmax)
    assert np.all(np.isfinite(wheels)) and np.all(np.abs(wheels) <= wmax)


@settings(max_examples=100, deadline=None)
@given(v=finite, w=finite, r=st.floats(1e-3, 1.0), l=st.floats(1e-3, 2.0), wmax=st.floats(1e-2, 100.0))
def test_wheel_speeds_saturate_keeping_curvature(v, w, r, l, wmax):
    wheels = unicycle_to_wheel_speeds(np.array([v]), np.array([w]), r, l, wmax)[0]
    assert np.all(np.abs(wheels) <= wmax)
    raw = np.array([(v - w * l / 2) / r, (v + w * l / 2) / r])
    # same direction in wheel space (curvature kept): wheels = raw * s, 0 < s <= 1
    assert abs(raw[0] * wheels[1] - raw[1] * wheels[0]) <= 1e-9 * max(1.0, np.abs(raw).max() * wmax)


def test_bad_shapes_raise():
    with pytest.raises(ValueError, match="^v_h: "):
        holonomic_to_unicycle(np.zeros(2), np.zeros(1), T, 0.02, 0.09, 10.0)
    with pytest.raises(ValueError, match="^heading: "):
        holonomic_to_unicycle(np.zeros((2, 2)), np.zeros(3), T, 0.02, 0.09, 10.0)
    with pytest.raises(ValueError, match="^T: "):
        holonomic_to_unicycle(np.zeros((1, 2)), np.zeros(1), 0.0, 0.02, 0.09, 10.0)
    with pytest.raises(ValueError, match="^v_h: "):
        holonomic_to_unicycle(np.array([[np.nan, 0.0]]), np.zeros(1), T, 0.02, 0.09, 10.0)


# ----------------------------------------------------------------------------- loops without MuJoCo
def test_pi_anti_windup_recovers_faster_than_plain_pi():
    """J ω̇ = τ with a torque limit: a long saturated run-up must not overshoot like a winding PI."""
    J, dt, tmax = 1e-3, 2e-3, 0.02
    kp, ki = pi_gains(J, 50.0)

    def run(anti_windup: bool) -> tuple[float, float]:
        pi = WheelSpeedPI(kp, ki, tmax, dt)
        w, peak = 0.0, 0.0
        for _ in range(2000):
            if anti_windup:
                tau = pi(np.full((1, 2), 30.0), np.full((1, 2), w))[0, 0]
            else:
                err = 30.0 - w
                pi.integral += err * dt
                tau = float(np.clip(kp * err + ki * pi.integral[0, 0], -tmax, tmax))
            w += tau / J * dt
            peak = max(peak, w)
        return peak, w

    peak, final = run(True)
    assert peak < 30.0 * 1.02 and final == pytest.approx(30.0, rel=1e-3)
    assert run(False)[0] > 30.0 * 1.2


def test_holonomic_controller_force_limit_and_yaw_hold():
    ctl = HolonomicVelocityController(np.array([70.0]), np.array([3.0]), np.array([300.0]), np.array([50.0]),
                                      damping=1.0, time_constant=0.02)
    out = ctl(np.array([[1.0, 1.0]]), np.array([0.0]), np.zeros((1, 3)), np.array([0.1]))
    assert np.hypot(*out[0, :2]) == pytest.approx(300.0)  # saturated by norm, direction kept
    assert out[0, 0] == pytest.approx(out[0, 1])
    assert out[0, 2] < 0  # turns back toward the held yaw
    still = ctl(np.array([[0.5, 0.0]]), np.array([0.0]), np.array([[0.5, 0.0, 0.0]]), np.array([0.0]))
    assert still[0, 0] == pytest.approx(0.5)  # only the damping feed-forward at the reference


# ----------------------------------------------------------------------------- physics (real MuJoCo)
DIRECTIONS = {"ahead": 0.0, "45deg": 45.0, "sideways": 90.0, "behind": 180.0}
START_YAW = 0.3
SLACK = 2e-3  # m, documented in the test below


@pytest.fixture(scope="module")
def driven():
    """One world: each diff drive in 4 directions at 0.6 top speed plus one over top speed, 2 holonomic."""
    from covmj.physics.actuation import Tracker
    from covmj.physics.world import AgentConfig, World

    agents, cmd, label = [], [], []
    for i, name in enumerate(ROBOTS):
        top = SPECS[name].max_speed
        for j, (tag, deg) in enumerate(list(DIRECTIONS.items()) + [("top", 0.0)]):
            agents.append(AgentConfig(name, -20.0 + 8 * j, -16.0 + 8 * i, START_YAW))
            a = START_YAW + math.radians(deg)
            speed = 1.5 * top if tag == "top" else 0.6 * top
            cmd.append(speed * np.array([math.cos(a), math.sin(a)]))
            label.append((name, tag))
    for j, (name, vel) in enumerate([("human", (0.8, 0.6)), ("epuck_holonomic", (-0.06, 0.08))]):
        agents.append(AgentConfig(name, -20.0 + 8 * j, 12.0, 0.0))
        cmd.append(np.array(vel))
        label.append((name, "holonomic"))
    cmd = np.array(cmd)
    world = World(np.array([[-26.0, -26.0], [26.0, -26.0], [26.0, 26.0], [-26.0, 26.0]]), agents)
    tracker = Tracker(world, T)
    ns = world.n_substeps
    excess = np.full(world.n, -np.inf)
    poses, vels, ctrl_max = [world.poses()], [world.velocities()], np.zeros(world.model.nu)
    for _ in range(60):  # 3 s
        p0, v0 = world.poses(), world.velocities()
        tracker.plan(cmd, p0)
        eps = np.zeros(world.n)  # the law's bound for the diff drives; holonomic agents track exactly
        dd = world.diff_drive_index
        vw = np.array([SPECS[world.models[k]].wheel_radius * SPECS[world.models[k]].max_wheel_speed for k in dd])
        track = np.array([SPECS[world.models[k]].axle_track for k in dd])
        eps[dd] = epsilon_for(cmd[dd], p0[dd, 2], T, vw, track, tracker.bidirectional)
        # slack: the law assumes the robot already drives its linear speed; what it lacks at the tick
        # (e.g. starting from rest, bounded by the motor torque) costs at most that deficit × period.
        fwd = v0[:, 0] * np.cos(p0[:, 2]) + v0[:, 1] * np.sin(p0[:, 2])
        deficit = np.zeros(world.n)
        deficit[world.diff_drive_index] = np.abs(tracker.unicycle[:, 0] - fwd[world.diff_drive_index])
        deficit[world.holonomic_index] = np.hypot(*(cmd - v0[:, :2])[world.holonomic_index].T)
        for k in range(1, ns + 1):
            ctrl = tracker.torques()
            ctrl_max = np.maximum(ctrl_max, np.abs(ctrl))
            world.step(ctrl)
            p = world.poses()
            dev = np.hypot(*(p[:, :2] - p0[:, :2] - cmd * k * world.sim_dt).T)
            excess = np.maximum(excess, dev - eps - deficit * world.ctrl_dt)
            poses.append(p)
            vels.append(world.velocities())
    return dict(world=world, tracker=tracker, cmd=cmd, label=label, excess=excess, poses=np.array(poses),
                vels=np.array(vels), ctrl_max=ctrl_max)


def _window(d, t0=2.0):
    dt = d["world"].sim_dt
    k0 = int(round(t0 / dt))
    p = d["poses"]
    mean_v = (p[-1, :, :2] - p[k0, :, :2]) / ((len(p) - 1 - k0) * dt)
    return k0, mean_v


def test_physical_deviation_within_eps_plus_slack(driven):
    """Per control period, deviation from that tick's holonomic path ≤ ε(v_H, θ_k) + deficit·ctrl_dt
    + SLACK (2 mm: the wheel loop's lag inside a period, measured ≤ 1.5 mm on the Pioneer reversing)."""
    for k, lab in enumerate(driven["label"]):
        assert driven["excess"][k] <= SLACK, (lab, driven["excess"][k])


def test_physical_velocity_after_turn_and_top_speed(driven):
    """Mean velocity over t ∈ [2, 3] s (after the turn) within 5 % of the command (of the top speed
    when commanded above it); holonomic agents too."""
    _, mean_v = _window(driven)
    w = driven["world"]
    for k, (name, tag) in enumerate(driven["label"]):
        target = driven["cmd"][k]
        if tag == "top":
            target = target / np.linalg.norm(target) * SPECS[name].max_speed
        err = np.linalg.norm(mean_v[k] - target) / np.linalg.norm(target)
        assert err < 0.05, (name, tag, err)
    assert np.all(driven["ctrl_max"] <= w.model.actuator_ctrlrange[:, 1] + 1e-12)


def test_no_sideways_drift_when_driving_straight(driven):
    """Body-frame lateral velocity below 0.5 % of the top speed on the straight runs (after 0.5 s)."""
    w = driven["world"]
    k0 = int(round(0.5 / w.sim_dt))
    for k, (name, tag) in enumerate(driven["label"]):
        if tag not in ("ahead", "behind", "top"):
            continue
        yaw = driven["poses"][k0:, k, 2]
        v = driven["vels"][k0:, k]
        lateral = -np.sin(yaw) * v[:, 0] + np.cos(yaw) * v[:, 1]
        assert np.abs(lateral).max() < 0.005 * SPECS[name].max_speed, (name, tag)


def test_gains_derived_from_model(driven):
    """kp = 2 ω_c J, ki = ω_c² J with J ≥ the wheel's own inertia + armature + m r²/4."""
    tr, w = driven["tracker"], driven["world"]
    assert tr.bandwidth == pytest.approx(0.1 / w.sim_dt)
    for j, k in enumerate(w.diff_drive_index):
        s = w.specs[k]
        J = tr.wheel_inertia[j]
        assert np.all(J > s.mass * s.wheel_radius ** 2 / 4)
        assert np.all(J < s.mass * s.wheel_radius ** 2)
        np.testing.assert_allclose(tr.kp[j], 2 * tr.bandwidth * J)
        np.testing.assert_allclose(tr.ki[j], tr.bandwidth ** 2 * J)


def test_tracker_checks_its_public_entries_and_plan_matches_the_checked_kinematics(driven):
    tr, w = driven["tracker"], driven["world"]
    n = w.n
    with pytest.raises(ValueError, match="^v_h: expected shape"):
        holonomic_to_unicycle(np.zeros((2, 3)), np.zeros(2), 0.4, 0.02, 0.09, 14.0)
    # plan() trusts its arrays (per tick) but computes what the checked public functions give.
    rng = np.random.default_rng(3)
    v, poses = rng.uniform(-0.2, 0.2, (n, 2)), w.poses()
    tr.plan(v, poses)
    dd = w.diff_drive_index
    r = np.array([w.specs[k].wheel_radius for k in dd])
    l = np.array([w.specs[k].axle_track for k in dd])
    wmax = np.array([w.specs[k].max_wheel_speed for k in dd])
    lin, omega = holonomic_to_unicycle(v[dd], poses[dd, 2], tr.time_to_heading, r, l, wmax)
    np.testing.assert_array_equal(tr.unicycle, np.stack([lin, omega], axis=1))
    np.testing.assert_array_equal(tr.wheel_reference, unicycle_to_wheel_speeds(lin, omega, r, l, wmax))
