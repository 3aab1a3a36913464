"""scenarios/large_coverage.toml: 1000 planar Khepera III and its 5000-agent case load; a scaled copy runs."""

from __future__ import annotations

import pytest

import covmj
from benchmarks.__main__ import scaled_scenario
from covmj.scenario import ScenarioError
from covmj.sim import Simulation


def test_large_coverage_is_1000_planar_kheperas_and_the_case_5000_holonomic_robots():
    sc = covmj.load_scenario("large_coverage")
    (team,) = sc.teams
    assert (team.model, team.fidelity, team.count, team.behaviour) == ("khepera3", "planar", 1000, "coverage")
    big = covmj.load_scenario("large_coverage", case="holonomic5000")
    assert (big.teams[0].model, big.teams[0].count) == ("epuck_holonomic", 5000)
    # the same area per robot: 19² / 1000 and 42.4² / 5000 m²
    assert sc.region.area / 1000 == pytest.approx(big.region.area / 5000, rel=0.01)


def test_fidelity_is_checked_at_the_door():
    with pytest.raises(ScenarioError, match=r"teams\[0\]\.fidelity: expected 'full' or 'planar'"):
        covmj.load_scenario("large_coverage", teams=[{"name": "t", "model": "khepera3", "fidelity": "coarse",
                                                      "start_region": [[0, 0], [1, 0], [1, 1], [0, 1]]}])
    with pytest.raises(ScenarioError, match=r"teams\[0\]\.fidelity: model 'human' has no planar variant"):
        covmj.load_scenario("large_coverage", teams=[{"name": "t", "model": "human", "fidelity": "planar",
                                                      "start_region": [[0, 0], [9, 0], [9, 9], [0, 9]]}])


def test_a_scaled_copy_runs_with_planar_robots_and_counts_its_agents():
    sim = Simulation(scaled_scenario(9, duration=0.5), seed=1)
    result = sim.run()
    assert result.summary["agents"] == 9 and sim.world.planar.all()
    assert result.summary["sim_time_s"] == pytest.approx(0.5)
