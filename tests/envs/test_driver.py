"""The adapter the envs drive: hooks, preferred-velocity overrides, place_agent, last_record."""

from __future__ import annotations

import numpy as np
import pytest

import covmj
from covmj.envs._driver import Driver
from covmj.physics.collisions import KINDS


@pytest.fixture
def sim() -> Driver:
    return Driver(covmj.load_scenario("perturbation", case="i"), seed=0, duration=1.0)


def test_sensing_noise_moves_orca_radii_with_it(sim: Driver) -> None:
    before = sim.avoiders.parameters.radii.copy()
    base = sim.scenario.sensing.noise
    sim.set_sensing_noise(base + 0.02)
    assert sim.scenario.sensing.noise == pytest.approx(base + 0.02)
    if sim.scenario.avoidance.inflate_by_noise:
        assert np.allclose(sim.avoiders.parameters.radii, before + 0.02)
    with pytest.raises(ValueError, match="level: expected a number >= 0"):
        sim.set_sensing_noise(-1.0)


def test_collisions_and_speeds_read_the_run(sim: Driver) -> None:
    robots = sim.behaviour_of["robots"]
    v = np.tile([0.05, 0.0], (len(robots.agents), 1))
    record = sim.step(preferred={"robots": v})
    assert np.allclose(record.v_pref[robots.agents], v)
    total, by_kind = sim.collisions()
    assert total == len(sim.collision_events()) == sum(by_kind.values())
    assert set(by_kind) == set(KINDS)
    assert np.all(sim.top_speeds("robots") > 0) and len(sim.top_speeds("robots")) == len(robots.agents)
    assert sim.mission_region.area == pytest.approx(sim.scenario.region.area)


def test_place_agent_moves_and_parks(sim: Driver) -> None:
    i = int(sim.behaviour_of["obstacles"].agents[0])
    assert not sim.in_game()[i]
    sim.place_agent(i, 1.0, -0.1, np.pi / 2, 0.0, 0.12)
    assert sim.in_game()[i] and np.allclose(sim.world.positions()[i], [1.0, -0.1])
    sim.place_agent(i, -60.0, -60.0, 0.0, 0.0, 0.0)
    assert not sim.in_game()[i]
