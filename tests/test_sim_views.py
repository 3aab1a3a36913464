"""What envs and hooks use of a Simulation: noise changes, overrides, collisions, speeds, place_agent."""

from __future__ import annotations

import numpy as np
import pytest

import covmj
from covmj.contacts import KINDS
from covmj.sim import Simulation


@pytest.fixture
def sim() -> Simulation:
    return Simulation(covmj.load_scenario("perturbation", case="i"), seed=0, duration=1.0)


def test_sensing_noise_moves_orca_radii_and_the_sensing_allowance_with_it(sim: Simulation) -> None:
    before = sim.control.setup.parameters.radii.copy()
    base = sim.control.sensing.noise
    sim.set_sensing_noise(base + 0.02)
    assert sim.control.sensing.noise == pytest.approx(base + 0.02)
    assert sim.scenario.avoidance.inflate_by_noise
    # Re-composed from the parts (footprint + safety + eps + noise), not shifted: equal up to rounding.
    np.testing.assert_allclose(sim.control.setup.parameters.radii, before + 0.02, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(sim.labeller.diagnostics.allowances.sensing, base + 0.02)
    with pytest.raises(ValueError, match="level: expected a number >= 0"):
        sim.set_sensing_noise(-1.0)


def test_collisions_and_speeds_read_the_run(sim: Simulation) -> None:
    robots = sim.behaviour("robots")
    v = np.tile([0.05, 0.0], (len(robots.agents), 1))
    record = sim.step(preferred={"robots": v})
    assert np.allclose(record.v_pref[robots.agents], v)
    by_kind = sim.collision_counts()
    assert len(sim.events) == sum(by_kind.values())
    assert set(by_kind) == set(KINDS)
    speeds = sim.control.setup.parameters.max_speeds[robots.agents]
    assert np.all(speeds > 0) and len(speeds) == len(robots.agents)
    assert sim.mission_space.polygon.area == pytest.approx(sim.scenario.region.area)
    with pytest.raises(ValueError, match="^team: unknown team 'nobody'"):
        sim.behaviour("nobody")


def test_place_agent_moves_and_parks(sim: Simulation) -> None:
    i = int(sim.behaviour("obstacles").agents[0])
    assert not sim.in_game()[i]
    sim.place_agent(i, 1.0, -0.1, np.pi / 2, 0.0, 0.12)
    assert sim.in_game()[i] and np.allclose(sim.positions()[i], [1.0, -0.1])
    sim.place_agent(i, -60.0, -60.0, 0.0, 0.0, 0.0)
    assert not sim.in_game()[i]
