"""covmj.physics.collisions on real MuJoCo contacts: onsets per pair, kinds, debounce, depth and clearance.

Agents are driven without covmj.physics.actuation: diff drives by a proportional wheel-speed loop saturated at
the motor torque (what a motor driver does), holonomic agents by a proportional velocity loop on force.
"""

from __future__ import annotations

import itertools
import math

import mujoco
import numpy as np
import pytest

from covmj.physics.collisions import KINDS, WALL, CollisionCounter
from covmj.specs import SPECS
from covmj.physics.world import AgentConfig, World

ARENA = [[-2.0, -2.0], [2.0, -2.0], [2.0, 2.0], [-2.0, 2.0]]
MODELS = sorted(SPECS)


def drive(world: World, speeds: np.ndarray, omegas: np.ndarray | None = None) -> np.ndarray:
    """Control vector: diff drive i at forward speed speeds[i] (m/s) and turn rate omegas[i] (rad/s);
    holonomic i at speeds[i] along its start heading."""
    ctrl = np.zeros(world.nu)
    omegas = np.zeros(world.n) if omegas is None else omegas
    wheel = world.wheel_speeds()
    for j, i in enumerate(world.diff_drive_index):
        s = world.specs[i]
        ref = (speeds[i] + np.array([-1.0, 1.0]) * omegas[i] * s.axle_track / 2) / s.wheel_radius
        gain = s.max_torque / (0.2 * s.max_wheel_speed)
        ctrl[world.wheel_actuators[j]] = np.clip(gain * (ref - wheel[j]), -s.max_torque, s.max_torque)
    vel = world.velocities()
    for j, i in enumerate(world.holonomic_index):
        s = world.specs[i]
        yaw = world.agents[i].yaw
        ref = speeds[i] * np.array([math.cos(yaw), math.sin(yaw)])
        force = np.clip(s.mass / 0.1 * (ref - vel[i, :2]), -s.max_force, s.max_force)
        ctrl[world.base_actuators[j, :2]] = force
    return ctrl


def run(world: World, counter: CollisionCounter, seconds: float, speeds, omegas=None) -> None:
    speeds = np.asarray(speeds, dtype=float)
    for _ in range(round(seconds / world.sim_dt)):
        world.step(drive(world, speeds, omegas))
        counter.update()


def head_on(gap: float = 0.1) -> tuple[World, CollisionCounter]:
    r = SPECS["khepera3"].radius
    w = World(ARENA, [AgentConfig("khepera3", -r - gap / 2, 0.0, 0.0),
                      AgentConfig("khepera3", r + gap / 2, 0.0, math.pi)])
    return w, CollisionCounter(w)


def test_two_robots_driven_head_on_collide_exactly_once():
    w, c = head_on()
    run(w, c, 1.5, [0.15, 0.15])  # meet after ~0.35 s, then keep pushing for over a second
    assert c.total == 1
    assert c.by_kind() == {k: int(k == "robot-robot") for k in KINDS}
    (e,) = c.events
    (onset,) = c.take_onsets()
    assert onset.event is e and c.take_onsets() == []  # taken once
    assert e.agents == (0, 1) and e.names == ("khepera3_0", "khepera3_1") and e.kind == "robot-robot"
    assert 0.2 < e.t < 0.6
    assert 0.0 <= e.depth <= e.max_depth < 0.01
    assert c.min_clearance == pytest.approx(-e.max_depth)
    assert c.min_clearance_exact


def test_driven_apart_and_together_again_counts_two():
    w, c = head_on()
    run(w, c, 1.0, [0.15, 0.15])
    run(w, c, 1.0, [-0.15, -0.15])
    assert np.diff(w.poses()[:, 0])[0] > 2 * SPECS["khepera3"].radius + 0.1  # really apart
    run(w, c, 1.5, [0.15, 0.15])
    assert c.total == 2
    assert [e.kind for e in c.events] == ["robot-robot"] * 2
    assert c.events[1].t - c.events[0].t > 1.0


def test_max_depth_matches_mujoco_geom_distance():
    w, c = head_on()
    g1, g2 = (w.model.geom(f"khepera3_{i}/body").id for i in (0, 1))
    deepest = 0.0
    for _ in range(600):
        w.step(drive(w, np.array([0.25, 0.25])))
        c.update()
        # Independent reference: MuJoCo's signed distance between the two body geoms at the same kinematics.
        deepest = max(deepest, -mujoco.mj_geomDistance(w.model, w.data, g1, g2, 0.1, None))
    (e,) = c.events
    assert deepest > 1e-4
    assert e.max_depth == pytest.approx(deepest, abs=2e-5)


def test_side_by_side_not_touching_counts_zero_and_measures_the_gap():
    r = SPECS["khepera3"].radius
    gap = 0.02  # inside the 0.05 m clearance margin: MuJoCo reports it as a force-free contact
    w = World(ARENA, [AgentConfig("khepera3", -1.0, 0.0), AgentConfig("khepera3", -1.0, 2 * r + gap)])
    c = CollisionCounter(w)
    run(w, c, 3.0, [0.2, 0.2])
    assert w.poses()[0, 0] > -0.6  # they drove
    assert c.total == 0
    assert c.min_clearance == pytest.approx(gap, abs=2e-3)  # tiny drift from tyre compliance
    assert c.min_clearance_exact


def test_far_apart_clearance_is_the_centre_distance_lower_bound():
    r = SPECS["khepera3"].radius
    w = World(ARENA, [AgentConfig("khepera3", -1.0, -1.0), AgentConfig("khepera3", 1.0, 1.0)])
    c = CollisionCounter(w)
    c.update()
    assert not c.min_clearance_exact
    assert c.min_clearance == pytest.approx(math.hypot(2.0, 2.0) - 2 * r)


def test_one_robot_driving_alone_for_ten_seconds_counts_zero():
    w = World(ARENA, [AgentConfig("khepera3", 0.0, -1.0)], walls=True)
    c = CollisionCounter(w)
    run(w, c, 10.0, [0.2], [0.2])  # a circle of radius 1 m
    travelled = np.hypot(*w.poses()[0, :2])
    assert travelled > 0.1
    assert c.total == 0 and c.events == [] and c.min_clearance == math.inf
    # The contact list was not empty: the wheels (and casters) touched the floor all along.
    floor = w.model.geom("floor").id
    assert w.data.ncon >= 2 and np.all(np.any(w.data.contact.geom == floor, axis=1))


def test_robot_pushed_into_a_wall_counts_one_agent_wall():
    w = World(ARENA, [AgentConfig("khepera3", 1.5, 0.0, 0.0)], walls=True)
    c = CollisionCounter(w)
    run(w, c, 3.0, [0.15])
    assert c.total == 1
    (e,) = c.events
    assert e.kind == "agent-wall" and e.agents == (0, WALL) and e.names == ("khepera3_0", "wall")
    assert c.by_kind()["agent-wall"] == 1
    assert w.poses()[0, 0] == pytest.approx(2.0 - SPECS["khepera3"].radius, abs=0.01)  # the wall held
    assert c.min_clearance == math.inf  # walls are not agents


def test_without_walls_the_robot_leaves_and_nothing_counts():
    w = World(ARENA, [AgentConfig("khepera3", 1.5, 0.0, 0.0)], walls=False)
    c = CollisionCounter(w)
    run(w, c, 3.0, [0.25])
    assert w.poses()[0, 0] > 2.0 and c.total == 0


@pytest.mark.parametrize(
    ("robot", "other", "kind"),
    [("pioneer3dx", "human", "robot-human"), ("epuck", "obstacle", "robot-obstacle"),
     ("epuck_holonomic", "obstacle", "robot-obstacle"), ("human", "human", "human-human")],
)
def test_driven_into_another_kind_counts_with_its_kind(robot, other, kind):
    ra, rb = SPECS[robot].radius, SPECS[other].radius
    w = World(ARENA, [AgentConfig(robot, -ra - 0.1, 0.0, 0.0), AgentConfig(other, rb + 0.1, 0.0, 0.0)])
    c = CollisionCounter(w)
    speed = min(0.3, SPECS[robot].max_speed)
    run(w, c, 2.0, [speed, 0.0])
    assert c.total == 1
    (e,) = c.events
    assert e.kind == kind and e.agents == (0, 1)
    assert c.by_kind()[kind] == 1 and sum(c.by_kind().values()) == 1
    assert w.poses()[1, 0] > rb + 0.1 + 1e-3  # the other was pushed: a real contact force


@pytest.mark.parametrize(("a", "b"), list(itertools.combinations_with_replacement(MODELS, 2)))
def test_every_pair_of_models_can_touch(a, b):
    w = World(ARENA, [AgentConfig(a, -1.0, 0.0), AgentConfig(b, 1.0, 0.0)])
    c = CollisionCounter(w)
    c.update()
    assert c.total == 0
    # Overlap them slightly (teleport), then let MuJoCo find the contact.
    w.set_pose(1, -1.0 + 0.5 * min(SPECS[a].radius, SPECS[b].radius), 0.0, 0.0)
    w.step()
    c.update()
    assert c.total == 1 and c.events[0].agents == (0, 1)
    cats = sorted((w.categories[0], w.categories[1]), key=["robot", "human", "obstacle"].index)
    assert c.events[0].kind == f"{cats[0]}-{cats[1]}"


def test_flicker_within_the_debounce_counts_once_and_after_it_twice():
    r = SPECS["obstacle"].radius
    w = World(ARENA, [AgentConfig("obstacle", 0.0, 0.0), AgentConfig("obstacle", 1.0, 0.0)])
    c = CollisionCounter(w, debounce=0.1)
    touching, apart = 2 * r - 0.002, 2 * r + 0.2

    def hold(x: float, seconds: float) -> None:
        for _ in range(round(seconds / w.sim_dt)):
            w.set_pose(1, x, 0.0)
            w.set_velocity(1, 0.0, 0.0)
            w.set_pose(0, 0.0, 0.0)
            w.set_velocity(0, 0.0, 0.0)
            w.step()
            c.update()

    for _ in range(5):  # bouncing: touch 10 ms, apart 40 ms, five times
        hold(touching, 0.01)
        hold(apart, 0.04)
    assert c.total == 1
    hold(apart, 0.2)  # apart for longer than the debounce
    hold(touching, 0.01)
    assert c.total == 2
    assert all(e.kind == "obstacle-obstacle" for e in c.events)


def test_debounce_zero_counts_every_separation_but_not_a_lasting_contact():
    r = SPECS["obstacle"].radius
    w = World(ARENA, [AgentConfig("obstacle", 0.0, 0.0), AgentConfig("obstacle", 1.0, 0.0)])
    c = CollisionCounter(w, debounce=0.0)
    for x in [2 * r - 0.002] * 5 + [1.0] + [2 * r - 0.002] * 3:
        w.set_pose(1, x, 0.0)
        w.set_velocity(1, 0.0, 0.0)
        w.step()
        c.update()
    assert c.total == 2


def test_reset_and_bad_debounce():
    w, c = head_on()
    run(w, c, 1.0, [0.15, 0.15])
    assert c.total == 1
    w.reset()
    with pytest.raises(ValueError, match="reset"):
        c.update()  # the world went back in time without the counter
    c.reset()
    assert c.total == 0 and c.events == [] and c.min_clearance == math.inf and c.take_onsets() == []
    run(w, c, 1.0, [0.15, 0.15])
    assert c.total == 1 and len(c.take_onsets()) == 1
    for bad in (-0.1, float("nan"), "soon"):
        with pytest.raises(ValueError, match="debounce"):
            CollisionCounter(w, debounce=bad)


def test_near_contacts_exert_no_force():
    """Gap contacts (0 < dist < clearance_margin) must not change the motion: compare with no margin."""

    def trajectory(margin: float) -> tuple[np.ndarray, float]:
        r = SPECS["khepera3"].radius
        w = World(ARENA, [AgentConfig("khepera3", -1.0, 0.0), AgentConfig("khepera3", -0.8, 2 * r + 0.01)],
                  clearance_margin=margin)
        c = CollisionCounter(w)
        run(w, c, 2.0, [0.25, 0.05])  # the first overtakes the second 1 cm apart
        assert w.poses()[0, 0] > w.poses()[1, 0] + 0.1
        return w.data.qpos.copy(), c.min_clearance

    with_margin, clearance = trajectory(0.05)
    without, _ = trajectory(0.0)
    assert 0.0 < clearance < 0.02  # near-contacts were reported ...
    assert np.array_equal(with_margin, without)  # ... and changed nothing, bit for bit


def test_same_seed_same_events():
    def events() -> list[tuple[float, tuple[int, int], float]]:
        w, c = head_on()
        run(w, c, 1.0, [0.15, 0.15])
        run(w, c, 1.0, [-0.15, -0.15])
        run(w, c, 1.5, [0.15, 0.15])
        return [(e.t, e.agents, e.max_depth) for e in c.events]

    first = events()
    assert len(first) == 2 and first == events()


def test_clearance_lower_bound_tracks_the_brute_force_minimum_while_agents_pass():
    """Two rows of discs pass each other 12.6 cm apart (beyond the margin): the Verlet-listed bound
    equals a brute-force min over all pairs and steps, and the closed form."""
    r = SPECS["obstacle"].radius
    xs = [-1.5, -1.0, -0.5]
    agents = [AgentConfig("obstacle", x, 0.0) for x in xs] + [AgentConfig("obstacle", -x, 0.2) for x in xs]
    w = World(ARENA, agents)
    c = CollisionCounter(w)
    for i in range(w.n):
        w.set_velocity(i, 0.6 if i < 3 else -0.6, 0.0)
    brute = math.inf
    for _ in range(2000):
        w.step()
        c.update()
        xy = w.positions()
        d = np.hypot(*(xy[:, None, :] - xy[None, :, :]).transpose(2, 0, 1)) - 2 * r
        brute = min(brute, d[np.triu_indices(w.n, 1)].min())
    assert w.positions()[:3, 0].min() > w.positions()[3:, 0].max()  # every pair did pass
    assert not c.min_clearance_exact and c.total == 0
    assert c.min_clearance == pytest.approx(brute, abs=1e-12)
    assert c.min_clearance == pytest.approx(0.2 - 2 * r, abs=1e-3)


def test_a_graze_shorter_than_one_control_period_is_counted():
    # An obstacle coasting past another with 0.3 mm of overlap touches it for a few physics steps: fewer
    # than one control period, so only a counter that reads every physics step sees it.
    r = SPECS["obstacle"].radius
    w = World(ARENA, [AgentConfig("obstacle", 0.0, 0.0), AgentConfig("obstacle", -0.5, 2 * r - 0.0003)])
    c = CollisionCounter(w)
    w.set_velocity(1, 0.3, 0.0)
    touching = []
    for step in range(round(4.0 / w.sim_dt)):
        w.step(np.zeros(w.nu))
        c.update()
        if np.any(w.data.contact.dist[:w.data.ncon] <= 0.0):
            touching.append(step)
    assert 0 < len(touching) < w.n_substeps and touching[-1] - touching[0] < w.n_substeps
    assert c.total == 1 and c.events[0].agents == (0, 1) and c.events[0].kind == "obstacle-obstacle"
