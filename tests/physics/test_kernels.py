"""covmj.physics.kernels against the numpy references they replace, bit for bit, on real MuJoCo data."""

from __future__ import annotations

import math

import numpy as np

from covmj import contacts
from covmj.physics import kernels
from covmj.physics.actuation import HolonomicVelocityController, WheelSpeedPI
from covmj.physics.collisions import MIN_CONTACT, CollisionCounter
from covmj.physics.world import AgentConfig, World

ARENA = [[-0.45, -0.45], [0.45, -0.45], [0.45, 0.45], [-0.45, 0.45]]


def test_wheel_pi_equals_wheel_speed_pi_bit_for_bit_through_saturation():
    rng = np.random.default_rng(0)
    n, dt = 7, 0.002
    kp, ki = rng.uniform(0.001, 0.01, (n, 2)), rng.uniform(0.01, 0.5, (n, 2))
    tmax = rng.uniform(0.005, 0.06, (n, 2))
    ref_pi = WheelSpeedPI(kp, ki, tmax, dt)
    integral = np.zeros((n, 2))
    dofs = rng.permutation(3 * n)[:2 * n].reshape(n, 2)  # scattered, as wheel dofs are in qvel
    acts = rng.permutation(2 * n).reshape(n, 2)
    ctrl = np.zeros(2 * n)
    saturated = 0
    reference = np.zeros((n, 2))
    for step in range(400):
        if step % 50 == 0:  # steps in the reference drive the loop into saturation and back
            reference = rng.uniform(-20, 20, (n, 2))
        qvel = rng.normal(0.0, 5.0, 3 * n)
        expected = ref_pi(reference, qvel[dofs])
        kernels.wheel_pi(reference, np.arange(n), qvel, dofs, kp, ki, tmax, dt, integral, ctrl, acts)
        np.testing.assert_array_equal(ctrl[acts], expected)
        np.testing.assert_array_equal(integral, ref_pi.integral)
        saturated += int(np.count_nonzero(np.abs(expected) == tmax))
    assert saturated > 100  # the anti-windup branch was exercised


def test_holonomic_control_equals_the_force_law_and_yaw_pd_bit_for_bit():
    rng = np.random.default_rng(1)
    n = 9
    mass, inertia = rng.uniform(0.1, 80, n), rng.uniform(1e-5, 5, n)
    fmax, tmax, damping = rng.uniform(0.5, 300, n), rng.uniform(0.005, 50, n), rng.uniform(0, 0.1, n)
    ref = HolonomicVelocityController(mass, inertia, fmax, tmax, damping=damping, time_constant=0.02,
                                      yaw_bandwidth=50.0)
    qvel_index = rng.permutation(4 * n)[:3 * n].reshape(n, 3)
    acts = rng.permutation(3 * n).reshape(n, 3)
    ctrl = np.zeros(3 * n)
    for _ in range(300):
        v_ref, yaw_ref = rng.normal(0, 1, (n, 2)), rng.uniform(-4, 4, n)
        qvel = rng.normal(0, 1, 4 * n)
        raw_yaw = rng.uniform(-20, 20, n)
        yaw = np.arctan2(np.sin(raw_yaw), np.cos(raw_yaw))
        expected = ref(v_ref, yaw_ref, qvel[qvel_index], yaw)
        kernels.holonomic_control(v_ref, yaw_ref, yaw, qvel, qvel_index, ref.mass, ref.yaw_inertia, ref.max_force,
                                  ref.max_yaw_torque, ref.damping, ref.time_constant, ref.yaw_bandwidth ** 2,
                                  2 * ref.yaw_bandwidth, ctrl, acts)
        np.testing.assert_array_equal(ctrl[acts], expected)


def test_contact_onsets_match_the_counter_on_a_crowded_walled_world():
    # Six Kheperas driving in circles inside walls: robot-robot and robot-wall contacts, bouncing, repeats.
    rng = np.random.default_rng(2)
    xy = [(-0.3, -0.3), (0.0, -0.3), (0.3, -0.3), (-0.3, 0.15), (0.0, 0.15), (0.3, 0.15)]
    world = World(ARENA, [AgentConfig("khepera3", x, y, float(rng.uniform(-math.pi, math.pi))) for x, y in xy],
                  walls=True)
    counter = CollisionCounter(world)
    reference = rng.uniform(4.0, 14.0, (world.n, 2))
    ent = np.where(world.agent_of_geom == -2, world.n, world.agent_of_geom)
    last, depth = contacts.new_pair_table(), contacts.new_pair_table()
    got: list[tuple[float, int, float]] = []
    prev_t, min_dist = math.inf, math.inf
    for step in range(4000):
        if step % 250 == 0:
            reference = rng.uniform(-14.0, 14.0, (world.n, 2))
        ctrl = np.zeros(world.nu)
        ctrl[world.wheel_actuators] = np.clip(0.02 * (reference - world.wheel_speeds()), -0.057, 0.057)
        world.step(ctrl)
        counter.update()
        c = world.data.contact
        t = world.time
        onsets, _, new_depth, d = contacts.contact_onsets(c.geom, c.dist, ent, world.n + 1, t, prev_t,
                                                          counter.debounce, last, depth)
        prev_t, min_dist = t, min(min_dist, d)
        got += [(t, int(k), float(v)) for k, v in zip(onsets, new_depth)]
    e = world.n + 1
    expected = [(ev.t, ev.agents[0] * e + (world.n if ev.agents[1] == -2 else ev.agents[1]), ev.depth)
                for ev in counter.events]
    assert len(expected) >= 5 and any(k % e == world.n for _, k, _ in got)  # robots and walls met
    assert got == expected
    assert min_dist == counter.clock[MIN_CONTACT]
    latest = {ev.agents: ev for ev in counter.events}  # the pair's last episode is the one still in the table
    for (i, j), ev in latest.items():
        assert depth[i * e + (world.n if j == -2 else j)] == ev.max_depth
