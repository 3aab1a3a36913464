"""The kinematic plant (the paper's physics): motion as commanded, footprint-overlap onsets, the same seam."""

from __future__ import annotations

import math

import numpy as np
import pytest

import covmj
from covmj.contacts import KINDS, WALL
from covmj.control.tracking import holonomic_to_unicycle, unicycle_to_wheel_speeds
from covmj.kinematic import KinematicPlant
from covmj.placement import AgentConfig
from covmj.sim import Simulation
from covmj.specs import SPECS

SQUARE = [[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]]


def _plant(agents, **kw) -> KinematicPlant:
    return KinematicPlant(SQUARE, agents, **kw)


def test_a_holonomic_agent_moves_at_its_safe_velocity_limited_at_its_top_speed() -> None:
    p = _plant([AgentConfig("epuck_holonomic", 0.5, 0.5), AgentConfig("epuck_holonomic", 1.5, 1.5)])
    top = SPECS["epuck_holonomic"].max_speed
    v = np.array([[0.05, -0.02], [3 * top, 0.0]])
    period = p.advance(v, p.poses())
    np.testing.assert_allclose(period.state.poses[0, :2], [0.5 + 0.05 * 0.05, 0.5 - 0.02 * 0.05], rtol=0, atol=1e-12)
    np.testing.assert_allclose(period.state.poses[1, :2], [1.5 + top * 0.05, 1.5], rtol=0, atol=1e-12)
    np.testing.assert_allclose(period.state.velocities, [[0.05, -0.02], [top, 0.0]])
    assert period.state.t == pytest.approx(0.05) and period.onsets == [] and period.diverged is None
    assert period.state.poses[0, 2] == 0.0  # the yaw is held, as the MuJoCo tracker's yaw PD holds it


def test_a_differential_drive_follows_the_tracking_law_on_an_exact_arc() -> None:
    name, T = "khepera3", 0.4
    s = SPECS[name]
    p = _plant([AgentConfig(name, 1.0, 1.0, 0.3)], time_to_heading=T)
    v_h = np.array([[0.0, 0.1]])  # to the left of its heading: it turns and slows (v*)
    lin, omega = holonomic_to_unicycle(v_h, np.array([0.3]), T, s.wheel_radius, s.axle_track, s.max_wheel_speed)
    wheels = unicycle_to_wheel_speeds(lin, omega, s.wheel_radius, s.axle_track, s.max_wheel_speed)
    v = s.wheel_radius * wheels.sum() / 2
    w = s.wheel_radius * (wheels[0, 1] - wheels[0, 0]) / s.axle_track
    state = p.advance(v_h, p.poses()).state
    h = 0.3 + w * 0.05
    expected = [1.0 + v / w * (math.sin(h) - math.sin(0.3)), 1.0 + v / w * (math.cos(0.3) - math.cos(h)), h]
    np.testing.assert_allclose(state.poses[0], expected, rtol=0, atol=1e-12)  # 25 arcs of 2 ms are one arc
    np.testing.assert_allclose(state.velocities[0], [v * math.cos(h), v * math.sin(h)], rtol=1e-12)
    assert 0 < v < 0.1 and w > 0


def test_two_discs_passing_through_each_other_collide_once_with_the_overlap_depth() -> None:
    r = SPECS["epuck_holonomic"].radius
    p = _plant([AgentConfig("epuck_holonomic", 0.5, 1.0), AgentConfig("epuck_holonomic", 1.5, 1.0)])
    v = np.array([[0.1, 0.0], [-0.1, 0.0]])
    onsets = []
    for _ in range(round(8.0 / p.ctrl_dt)):  # they meet after (1 - 2r) / 0.2 s, pass through, separate
        onsets += p.advance(v, p.poses()).onsets
    assert len(onsets) == 1 and p.collision_counts() == {k: int(k == "robot-robot") for k in KINDS}
    e = onsets[0].event
    assert e.agents == (0, 1) and e.kind == "robot-robot" and e.names == ("epuck_holonomic_0", "epuck_holonomic_1")
    assert e.t == pytest.approx((1.0 - 2 * r) / 0.2, abs=0.0021)  # the first 2 ms step with an overlap
    gap = onsets[0].positions[1, 0] - onsets[0].positions[0, 0]
    assert gap <= 2 * r and e.depth == pytest.approx(2 * r - gap)
    assert p.events[0].max_depth == pytest.approx(2 * r, abs=1e-9)  # centres crossed: the deepest overlap
    assert p.min_clearance() == pytest.approx(-2 * r, abs=1e-9)


def test_an_overlap_within_the_debounce_is_the_same_collision_and_after_it_a_new_one() -> None:
    r = SPECS["obstacle"].radius
    p = _plant([AgentConfig("obstacle", 1.0, 1.0), AgentConfig("obstacle", 1.0 + 2 * r + 0.001, 1.0)])
    still, apart, back = np.zeros((2, 2)), np.array([[0.0, 0.0], [0.1, 0.0]]), np.array([[0.0, 0.0], [-0.1, 0.0]])
    counts = []
    for v, ticks in ((back, 1), (apart, 1), (back, 1), (still, 2), (apart, 4), (still, 4), (back, 4)):
        for _ in range(ticks):
            p.advance(v, p.poses())
        counts.append(p.book.total)
    # touch; apart for less than 0.1 s and back: one collision; apart 0.2 s then back: a second one
    assert counts[0] == 1 and counts[2] == 1 and counts[-1] == 2


def test_walls_count_agent_wall_onsets_only_where_the_scenario_has_walls() -> None:
    for walls, expected in ((True, 1), (False, 0)):
        p = _plant([AgentConfig("epuck_holonomic", 0.2, 1.0)], walls=walls)
        for _ in range(60):
            p.advance(np.array([[-0.1, 0.0]]), p.poses())
        assert p.book.total == expected
        if walls:
            assert p.events[0].agents == (0, WALL) and p.events[0].kind == "agent-wall"


def test_placement_checks_and_parking_are_the_worlds() -> None:
    with pytest.raises(ValueError, match=r"^agents\[1\]: footprint overlaps agents\[0\] at start"):
        _plant([AgentConfig("khepera3", 1.0, 1.0), AgentConfig("khepera3", 1.05, 1.0)])
    with pytest.raises(ValueError, match=r"^agents\[0\]\.model: unknown model 'tank'"):
        _plant([AgentConfig("tank", 1.0, 1.0)])
    p = _plant([AgentConfig("obstacle", -60.0, -60.0, parked=True), AgentConfig("khepera3", 1.0, 1.0)])
    assert p.parked.tolist() == [True, False]
    p.place(0, 1.5, 1.5, 0.0, 0.0, 0.1)
    assert p.parked.tolist() == [False, False] and np.allclose(p.poses()[0, :2], [1.5, 1.5])


def test_recharging_without_avoidance_overlaps_and_with_it_is_clean() -> None:
    sc = covmj.load_scenario("recharging")
    off = covmj.run(sc, seed=0, avoidance=False, physics="kinematic").summary
    assert off["collisions"]["total"] > 0 and off["min_clearance_m"] < 0
    assert set(off["collisions"]["by_cause"]) and off["collisions"]["by_cause"]["no-avoidance"] == off["collisions"]["total"]
    on = covmj.run(sc, seed=0, physics="kinematic").summary
    assert on["collisions"]["total"] == 0 and on["min_clearance_m"] > 0
    assert on["metrics"]["recharges"] == [2, 2, 2, 2]


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(10))
def test_recharging_with_avoidance_is_collision_free_under_the_kinematic_plant(seed: int) -> None:
    s = covmj.run(covmj.load_scenario("recharging"), seed=seed, physics="kinematic").summary
    assert s["collisions"]["total"] == 0, s["collisions"]["events"][:3]


def test_the_same_control_stack_runs_above_both_plants() -> None:
    sc = covmj.load_scenario("perturbation", case="vi")
    k = Simulation(sc, seed=3, duration=2.0, physics="kinematic")
    m = Simulation(sc, seed=3, duration=2.0)
    assert type(k.control) is type(m.control) and type(k.labeller) is type(m.labeller)
    # One seed, one start: placement draws first, whatever the plant.
    np.testing.assert_array_equal(k.poses()[:, :2], m.poses()[:, :2])
    a, b = k.run().summary, m.run().summary
    assert a["agents"] == b["agents"] and set(a) == set(b)
    assert abs(a["coverage_ratio_final"] - b["coverage_ratio_final"]) < 0.2  # the same team, two physics
    with pytest.raises(AttributeError, match="no MuJoCo world"):
        k.world


def test_a_kinematic_run_is_deterministic_and_its_clearance_exact() -> None:
    sc = covmj.load_scenario("perturbation", case="iv")
    a = covmj.run(sc, seed=5, duration=10.0, avoidance=False, physics="kinematic")
    b = covmj.run(sc, seed=5, duration=10.0, avoidance=False, physics="kinematic")
    assert a.summary["collisions"] == b.summary["collisions"]
    np.testing.assert_array_equal(a.series["poses"], b.series["poses"])
    # The plant's clearance is the smallest gap over every physics step: at most the one at the recorded ticks.
    poses, radii, states = a.series["poses"].astype(float), a.series["radii"], a.series["states"]
    best = math.inf
    for t in range(len(poses)):
        live = np.flatnonzero(states[t] != "parked")
        xy = poses[t, live, :2]
        d = np.hypot(*(xy[:, None] - xy[None]).transpose(2, 0, 1)) - radii[live][:, None] - radii[live][None]
        d[np.diag_indices(len(live))] = math.inf
        best = min(best, float(d.min()))
    assert a.summary["min_clearance_m"] <= best + 1e-6  # float32 poses
    assert a.summary["min_clearance_m"] > best - 0.13 * 0.05 * 2  # at most a period's travel below it


def test_an_unknown_plant_is_a_one_line_error() -> None:
    with pytest.raises(ValueError, match="^physics: expected one of mujoco, kinematic, got 'bullet'$"):
        Simulation(covmj.load_scenario("smoke_mixed"), physics="bullet")


def test_the_scenario_names_its_plant_and_a_bad_one_is_a_one_line_error() -> None:
    from typing import get_args, get_type_hints

    from covmj.plant import PLANTS
    from covmj.scenario import ScenarioError
    from covmj.scenario.schema import Physics

    from covmj import cli

    assert get_args(get_type_hints(Physics)["plant"]) == PLANTS == cli.PLANTS  # schema, seam and CLI agree
    sc = covmj.load_scenario("smoke_mixed", physics={"plant": "kinematic"}, duration=0.5)
    result = covmj.run(sc, seed=0)
    assert result.summary["physics"] == "kinematic" and str(result.series["physics"]) == "kinematic"
    assert covmj.run(covmj.load_scenario("smoke_mixed", duration=0.5), seed=0).summary["physics"] == "mujoco"
    with pytest.raises(ScenarioError, match=r"^smoke_mixed.toml: physics.plant: expected one of 'mujoco', 'kinematic', "
                                            r"got 'bullet'$"):
        covmj.load_scenario("smoke_mixed", physics={"plant": "bullet"})


def test_covmj_run_and_sweep_take_the_plant(tmp_path) -> None:
    import csv
    import json
    import subprocess
    import sys

    run = subprocess.run([sys.executable, "-m", "covmj", "run", "recharging", "--physics", "kinematic", "--no-avoidance",
                          "--duration", "30", "--quiet", "--out", str(tmp_path / "k")], capture_output=True, text=True,
                         timeout=600)
    assert run.returncode == 0, run.stderr[-500:]
    summary = json.loads((tmp_path / "k" / "summary.json").read_text())
    assert summary["physics"] == "kinematic" and summary["collisions"]["total"] > 0
    bad = subprocess.run([sys.executable, "-m", "covmj", "run", "recharging", "--physics", "bullet"],
                         capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and "--physics" in bad.stderr and "Traceback" not in bad.stderr
    from covmj.experiments import tasks

    todo = tasks.expand("smoke_mixed", physics=["kinematic", "mujoco"], runs=2, duration=1.0)
    assert sorted({t.params["physics.plant"] for t in todo}) == ["kinematic", "mujoco"] and len(todo) == 4
    assert all(t.overrides["physics"]["plant"] == t.params["physics.plant"] for t in todo)
    sweep = subprocess.run([sys.executable, "-m", "covmj", "sweep", "smoke_mixed", "--runs", "1", "--duration", "1",
                            "--physics", "kinematic", "--physics", "mujoco", "--workers", "1", "--quiet", "--out",
                            str(tmp_path / "sw")], capture_output=True, text=True, timeout=600)
    assert sweep.returncode == 0, sweep.stderr[-500:]
    rows = list(csv.DictReader(open(tmp_path / "sw" / "runs.csv")))
    assert sorted(r["physics"] for r in rows) == ["kinematic", "mujoco"]
