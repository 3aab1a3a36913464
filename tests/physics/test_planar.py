"""The planar Khepera III (assets/khepera3/khepera3_planar.xml) against the wheeled model, same tracker."""

from __future__ import annotations

import math

import numpy as np
import pytest

from covmj.physics.actuation import Tracker
from covmj.physics.collisions import CollisionCounter
from covmj.physics.world import AgentConfig, World

ARENA = [[-3.0, -3.0], [3.0, -3.0], [3.0, 3.0], [-3.0, 3.0]]


def _drive(fidelity: str, wheel_speeds: tuple[float, float], seconds: float = 3.0) -> tuple[np.ndarray, float]:
    """Hold a wheel-speed reference; return the final pose and the largest sideways speed seen (m/s)."""
    world = World(ARENA, [AgentConfig("khepera3", 0.0, 0.0, 0.3, fidelity=fidelity)])
    tracker = Tracker(world)
    tracker.wheel_reference[:] = wheel_speeds
    sideways = 0.0
    for _ in range(round(seconds / world.ctrl_dt)):
        world.substeps(tracker.apply, lambda: None)
        vx, vy, _ = world.velocities()[0]
        yaw = world.poses()[0, 2]
        sideways = max(sideways, abs(-math.sin(yaw) * vx + math.cos(yaw) * vy))
    return world.poses()[0], sideways


@pytest.mark.parametrize("wheels", [(10.0, 10.0), (6.0, 10.0), (-8.0, 8.0), (0.0, 14.0)])
def test_planar_variant_follows_the_wheeled_model_within_two_percent(wheels):
    full, _ = _drive("full", wheels)
    planar, sideways = _drive("planar", wheels)
    travelled = 3.0 * 0.0212 * (abs(wheels[0]) + abs(wheels[1])) / 2  # arc length of the wheel-axle midpoint
    assert np.hypot(*(planar[:2] - full[:2])) <= 0.02 * max(travelled, 0.05)
    turned = 3.0 * 0.0212 * abs(wheels[1] - wheels[0]) / 0.0916
    assert abs(math.remainder(planar[2] - full[2], 2 * math.pi)) <= 0.02 * max(turned, 1.0)
    assert sideways < 0.01  # the lateral grip holds the wheels' direction (no crabbing)


def test_planar_wheel_space_inertia_and_gains_equal_the_wheeled_models():
    agents = [AgentConfig("khepera3", -1.0, 0.0, 0.4), AgentConfig("khepera3", 1.0, 0.0, -0.7, fidelity="planar")]
    tracker = Tracker(World(ARENA, agents))
    np.testing.assert_allclose(tracker.wheel_inertia[1], tracker.wheel_inertia[0], rtol=1e-4)
    np.testing.assert_allclose(tracker.kp[1], tracker.kp[0], rtol=1e-4)


def test_two_planar_robots_driven_head_on_collide_exactly_once():
    r = 0.064
    world = World(ARENA, [AgentConfig("khepera3", -r - 0.05, 0.0, 0.0, fidelity="planar"),
                          AgentConfig("khepera3", r + 0.05, 0.0, math.pi, fidelity="planar")])
    tracker, counter = Tracker(world), CollisionCounter(world)
    tracker.wheel_reference[:] = 7.0
    for _ in range(round(1.5 / world.ctrl_dt)):
        world.substeps(tracker.apply, counter.update)
    assert counter.total == 1 and counter.events[0].kind == "robot-robot"
    assert counter.events[0].max_depth < 0.01


def test_only_diff_drives_with_a_planar_file_take_fidelity_planar():
    with pytest.raises(ValueError, match=r"agents\[0\]\.fidelity: model 'epuck_holonomic' has no planar variant"):
        World(ARENA, [AgentConfig("epuck_holonomic", 0.0, 0.0, fidelity="planar")])
    with pytest.raises(ValueError, match=r"agents\[0\]\.fidelity: expected one of"):
        World(ARENA, [AgentConfig("khepera3", 0.0, 0.0, fidelity="low")])
