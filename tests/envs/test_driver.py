"""The adapter the envs drive: hooks, preferred-velocity overrides, place_agent, last_record."""

from __future__ import annotations

import numpy as np
import pytest

import covmj
from covmj.envs._driver import Driver


@pytest.fixture
def sim() -> Driver:
    return Driver(covmj.load_scenario("perturbation", case="i"), seed=0, duration=1.0)


def test_hooks_run_before_each_tick_and_last_record_is_the_tick(sim: Driver) -> None:
    seen = []

    class Hook:
        def before_tick(self, s):
            seen.append((s.time, s.tick_count))

    sim.hooks.append(Hook())
    sim.step()
    sim.step()
    assert seen == [(0.0, 0), (pytest.approx(sim.world.ctrl_dt), 1)]
    assert sim.last_record["t"] == pytest.approx(2 * sim.world.ctrl_dt)
    assert np.array_equal(sim.last_record["poses"], sim.world.poses().astype(np.float32))


def test_preferred_replaces_a_team_output_and_is_checked(sim: Driver) -> None:
    robots = sim.behaviour_of["robots"]
    v = np.tile([0.05, 0.0], (len(robots.agents), 1))
    sim.step(preferred={"robots": v})
    assert np.allclose(sim.v_pref[robots.agents], v)
    assert robots.last_state is not None  # its own law still ran (it is None until the first tick)
    with pytest.raises(ValueError, match="unknown team 'nobody'"):
        sim.step(preferred={"nobody": v})
    with pytest.raises(ValueError, match=r"expected shape \(12, 2\)"):
        sim.step(preferred={"robots": v[:3]})


def test_place_agent_moves_and_parks(sim: Driver) -> None:
    i = int(sim.behaviour_of["obstacles"].agents[0])
    assert not sim.in_game()[i]
    sim.place_agent(i, 1.0, -0.1, np.pi / 2, 0.0, 0.12)
    assert sim.in_game()[i] and np.allclose(sim.world.positions()[i], [1.0, -0.1])
    sim.place_agent(i, -60.0, -60.0, 0.0, 0.0, 0.0)
    assert not sim.in_game()[i]
