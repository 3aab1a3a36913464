"""Behaviours on their own (no physics): the recharging state machine, path following; and obstacle
injection through the simulation's before-tick hook, on real MuJoCo physics."""

from __future__ import annotations

import math

import numpy as np
import pytest
from shapely.geometry import Polygon

import covmj
from covmj.scenario.schema import all_sections
from covmj.control import coverage
from covmj.geometry import convex_polygon
from covmj.control.behaviours import (REGISTRY, Coverage, ObstacleStream, PathFollower, Recharging,
                                      RechargingBehaviour, Tick)
from covmj.sim import Simulation

SQUARE = ((0.0, 0.0), (1.2, 0.0), (1.2, 1.2), (0.0, 1.2))
REGION = convex_polygon(Polygon(SQUARE), "mission_space")


def _tick(t: float, positions: np.ndarray, dt: float = 0.05) -> Tick:
    poses = np.column_stack([positions, np.zeros(len(positions))])
    return Tick(t=t, dt=dt, estimates=positions.copy(), poses=poses, region=REGION, rng=np.random.default_rng(0))


def _recharging(levels=(0.3005, 1.0)) -> RechargingBehaviour:
    params = Recharging(charging_area=((0.0, 0.0), (1.2, 0.0), (1.2, 0.15), (0.0, 0.15)), drain_per_meter=0.0,
                        drain_per_second=0.02, critical_level=0.3, charge_rate=0.5, initial_levels=levels,
                        return_tolerance=0.03)
    return RechargingBehaviour("team", np.array([0, 1]), np.array([0.2, 0.2]), np.array([0.05, 0.05]),
                               Coverage(), params)


def test_away_share_gives_an_away_robot_a_share_of_avoiding_the_coverers() -> None:
    from dataclasses import replace

    b = _recharging()
    alpha = np.array([[0.0, 0.0], [1.0, 0.0]])  # robot 0 away: it ignores the coverer, which avoids it fully
    assert not b.edits_responsibility()  # all covering: nothing to edit
    b.preferred(_tick(0.0, np.array([[0.6, 0.8], [0.3, 0.5]])))  # robot 0 leaves
    assert b.edits_responsibility()
    b.responsibility(alpha)
    np.testing.assert_array_equal(alpha, [[0.0, 0.25], [1.0, 0.0]])  # the coverer still avoids it fully
    b.recharging = replace(b.recharging, away_share=0.0)  # the paper's: nothing edited
    assert not b.edits_responsibility()


def test_recharging_robot_leaves_charges_returns_and_rejoins() -> None:
    b = _recharging()
    p = np.array([[0.6, 0.8], [0.3, 0.5]])
    # Sensing drains 0.02/s: after one tick robot 0 is below 0.3 and leaves.
    b.preferred(_tick(0.0, p))
    assert b.states() == ["away", "covering"]
    assert b.groups() == ["team:away", "team"]
    coop = np.ones((2, 2), dtype=bool)
    b.cooperation(coop, b.groups())
    assert not coop[0, 1] and coop[1, 0]  # the away robot ignores the coverer; the coverer avoids it fully
    np.testing.assert_allclose(b.left_at[0], p[0])
    dock = b.dock[0].copy()
    assert dock[1] == pytest.approx(0.15 - 0.05)  # nearest point of the strip where the whole body fits
    # While away it drives toward the dock at travel_fraction of its speed and covers no more.
    v = b.preferred(_tick(0.05, p))
    assert v[0, 1] < 0 and np.linalg.norm(v[0]) == pytest.approx(0.2)
    assert not b.covering()[0]
    # At the dock it charges (no motion) until full, then returns.
    p[0] = dock
    b.preferred(_tick(0.1, p))
    assert b.states()[0] == "charging"
    t = 0.15
    while b.states()[0] == "charging":
        assert np.all(b.preferred(_tick(t, p))[0] == 0.0) or b.states()[0] != "charging"
        t += 0.05
        assert t < 10, "never finished charging"
    assert b.battery[0] == pytest.approx(1.0)
    assert b.recharges.tolist() == [1, 0]
    assert b.states()[0] == "away"  # returning
    p[0] = b.left_at[0] + 0.01
    b.preferred(_tick(t, p))
    assert b.states() == ["covering", "covering"]
    assert b.metrics(None)["recharges"] == [1, 0]


def test_battery_drains_per_metre_and_never_goes_negative() -> None:
    params = Recharging(charging_area=((0.0, 0.0), (1.2, 0.0), (1.2, 0.15), (0.0, 0.15)), drain_per_meter=1.0,
                        drain_per_second=0.0, critical_level=0.0, initial_levels=(0.5,))
    b = RechargingBehaviour("team", np.array([0]), np.array([0.2]), np.array([0.05]), Coverage(), params)
    b.preferred(_tick(0.0, np.array([[0.5, 0.5]])))
    b.preferred(_tick(0.05, np.array([[0.5, 0.8]])))  # 0.3 m travelled
    assert b.battery[0] == pytest.approx(0.2)
    b.preferred(_tick(0.1, np.array([[0.5, 0.3]])))  # 0.5 m more: would be -0.3
    assert b.battery[0] == 0.0


def test_path_follower_visits_every_point_in_order_and_gives_up_on_a_blocked_one() -> None:
    path = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]])
    follower = PathFollower(path, speed=0.5, tolerance=0.1, dt=0.05)
    position, visited = np.array([0.0, 0.0]), []
    for _ in range(200):
        v = follower.velocity(position)
        visited.append(follower.index)
        position = position + v * 0.05
        if follower.done:
            break
    assert follower.done and follower.skipped == 0
    assert visited == sorted(visited)  # never goes back
    assert np.hypot(*(position - path[-1])) < 0.1
    # A point the agent cannot get closer to is skipped after stall_time.
    blocked = PathFollower(np.array([[0.0, 0.0], [0.0, 1.0], [0.0, 2.0]]), speed=0.5, tolerance=0.3, dt=0.5,
                           stall_time=1.0)
    start = blocked.index
    for _ in range(4):
        blocked.velocity(np.array([5.0, 0.0]))  # stuck far away
    assert blocked.skipped >= 1 and blocked.index > start


def test_obstacles_are_placed_by_the_hook_before_sensing_and_parked_after_leaving() -> None:
    scenario = covmj.load_scenario("perturbation", case="iv", obstacles={"speed": 0.3},
                                   teams={"obstacles": {"count": 12}})
    sim = Simulation(scenario, seed=0, duration=12.0)
    stream = next(b for b in sim.behaviours if isinstance(b, ObstacleStream))
    assert stream in sim.hooks  # behaviours that move agents do it through the hook mechanism
    first = stream.agents[0]
    record = sim.step()  # t = 0: the first obstacle is decided (and active), not yet moved
    assert stream.active[0] and len(stream.pending) == 1 and (not sim.in_game()[first])
    assert record.states[first] == "obstacle"
    sim.step()  # its hook placed it below the border, one control period along its path
    x, y = sim.last_record.poses[first, :2]
    assert sim.in_game()[first]
    assert stream.x_range[0] <= x <= stream.x_range[1]
    dt = scenario.physics.ctrl_dt
    assert y == pytest.approx(stream.entry_y + 0.3 * dt + 0.3 * dt, abs=0.01)  # placed, then one period of motion
    while stream.active[0]:
        sim.step()
        assert sim.time < 9.0, "the first obstacle never left"
    # Up 2.15 m at 0.3 m/s: it left at the top after about 7.2 s and was parked again.
    assert sim.time == pytest.approx(7.2, abs=0.1)
    assert (not sim.in_game()[first]) and stream.injected == 8
    assert sim.last_record.states[first] == "parked"
    assert np.allclose(sim.world.poses()[first, :2], stream.parking[0], atol=0.05)


def test_every_registered_kind_declares_its_table() -> None:
    for kind, cls in REGISTRY.items():
        assert cls.kind == kind
        assert (cls.section is None) == (cls.config is None), kind
        if cls.section is not None:  # the scenario reads the table the class names, typed as its config
            assert all_sections()[cls.section] is cls.config, kind


def test_a_hook_runs_before_sensing_and_place_agent_parks_far_agents() -> None:
    scenario = covmj.load_scenario("recharging")
    seen = []

    class Nudge:
        def before_tick(self, sim: Simulation) -> None:
            seen.append(sim.time)
            if len(seen) == 2:
                sim.place_agent(0, 0.6, 0.6, 0.0, 0.0, 0.0)
            if len(seen) == 3:
                sim.place_agent(1, -45.0, -45.0, 0.0, 0.0, 0.0)

    sim = Simulation(scenario, seed=0, duration=1.0, hooks=[Nudge()])
    sim.step()
    sim.step()
    assert seen == [0.0, pytest.approx(0.05)]
    # The estimate the behaviours saw this tick is of the placed pose (noise 0.01 m).
    assert np.hypot(*(sim.last_record.estimates[0] - [0.6, 0.6])) <= 0.01 + 1e-12
    sim.step()
    assert (~sim.in_game()).tolist() == [False, True, False, False]
    with pytest.raises(ValueError, match=r"^i: expected an agent index in \[0, 4\), got 7$"):
        sim.place_agent(7, 0.0, 0.0, 0.0, 0.0, 0.0)
    with pytest.raises(ValueError, match=r"expected finite numbers"):
        sim.place_agent(0, math.nan, 0.0, 0.0, 0.0, 0.0)


CROWDED = """
[scenario]
name = "crowded"
duration = 10.0
[mission_space]
polygon = [[0.0, 0.0], [0.4, 0.0], [0.4, 0.4], [0.0, 0.4]]
[sensing]
noise = 0.0
[avoidance]
tracking_error = 0.01
safety_margin = 0.03
[coverage]
converged_distance = 0.05
[[teams]]
name = "k"
model = "khepera3"
count = 4
behaviour = "coverage"
start_poses = [[0.08, 0.08, 0.0], [0.32, 0.08, 0.0], [0.08, 0.32, 0.0], [0.32, 0.32, 0.0]]
"""


def test_orca_keeps_a_crowded_team_off_its_centroids_within_the_section_3_3_bound(tmp_path) -> None:
    # Four Kheperas (r' = 0.064 + 3 cm margin + ε 1 cm) in a 0.4 m square: the centroids are 0.2 m apart,
    # less than r'_i + r'_j, so ORCA must hold each robot off its centroid, by at most (r'_i + r'_j) / 2.
    path = tmp_path / "crowded.toml"
    path.write_text(CROWDED)
    sim = Simulation(covmj.load_scenario(path), seed=0)
    s = sim.run().summary
    offset = s["metrics"]["centroid_offset"]
    r = sim.control.setup.parameters.radii
    assert offset["bound_m"] == pytest.approx(r.max(), abs=1e-6)
    # r'_i + r'_j = 0.208 m against 0.2 m between centroids: each robot is held about 4 mm off (ORCA's
    # half-planes leave a little more); without avoidance the offset is about 1 mm.
    assert 0.003 < offset["max_m"] <= offset["bound_m"] and offset["within"] is True
    assert s["collisions"]["total"] == 0


def test_sweeping_pairs_are_one_group_as_section_4_3_has_it() -> None:
    # A contact between members of two different pairs is intragroup and cooperative (Fig. 1, (3), (6)).
    from covmj.control.taxonomy import Cooperation, label
    from covmj.physics.collisions import CollisionEvent

    sim = Simulation(covmj.load_scenario("sweeping"), seed=0, duration=1.0)
    team = sim.behaviours[0]
    assert set(team.groups()) == {team.name}
    a, b = int(team.pairs[0, 0]), int(team.pairs[1, 1])
    bump = CollisionEvent(t=0.1, agents=(a, b), names=("x", "y"), kind="robot-robot", depth=0.001, max_depth=0.001)
    labelled = label(bump, team.groups(), Cooperation(sim.plant.agents.n), phase=2)
    assert (labelled.relation, labelled.cooperative, labelled.class_name) == (
        "intragroup", True, "phase2/intragroup/cooperative")


def test_a_recharging_robot_leaves_during_deployment_as_section_4_1_has_it() -> None:
    # §4.1: robots leave to recharge "during deployment and after convergence"; the bundled battery levels
    # send the fourth robot off before the team first converges.
    result = covmj.run(covmj.load_scenario("recharging"), seed=0, duration=12.0)
    converged = result.summary["coverage_converged_at_s"]
    away = (result.series["states"] != "covering").any(axis=1)
    assert converged is not None and away.any()
    assert result.series["t"][np.argmax(away)] < converged
    assert (result.series["phase"][away] == 1).any()
