"""The simulation loop as users drive it: every bundled scenario runs, runs are deterministic, outputs are stable."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import covmj
from covmj.cli import main
from covmj.control.behaviours import REGISTRY, RunSeries
from covmj.scenario import bundled_scenarios, load_scenario
from covmj.sim import Simulation


def _scenario_cases():
    for path in bundled_scenarios():
        yield pytest.param(path, None, id=path.stem)
        for case in load_scenario(path).cases:
            yield pytest.param(path, case, id=f"{path.stem}-{case}")


def _without_wall_time(summary: dict) -> dict:
    return {k: v for k, v in summary.items() if k not in ("wall_time_s", "real_time_factor")}


@pytest.mark.parametrize("path,case", list(_scenario_cases()))
def test_every_scenario_runs_two_seconds_and_repeats_itself(path: Path, case: str | None) -> None:
    scenario = load_scenario(path, case=case)
    result = covmj.run(scenario, seed=0, duration=2.0)
    s = result.summary
    assert s["sim_time_s"] == pytest.approx(2.0, abs=1e-6)
    assert s["agents"] == sum(t.count for t in scenario.teams)
    assert result.series["poses"].shape == (40, s["agents"], 3)
    assert np.isfinite(result.series["poses"]).all()
    again = covmj.run(scenario, seed=0, duration=2.0)  # same seed, same run
    assert _without_wall_time(again.summary) == _without_wall_time(s)
    assert np.array_equal(again.series["poses"], result.series["poses"])


@pytest.mark.parametrize("kind", list(REGISTRY))
def test_every_registered_kind_loads_runs_one_second_and_summarises(kind: str) -> None:
    path = next((p for p in bundled_scenarios() if any(t.behaviour == kind for t in load_scenario(p).teams)), None)
    assert path is not None, f"no bundled scenario has a {kind!r} team"
    scenario = load_scenario(path)
    sim = Simulation(scenario, seed=0, duration=1.0)
    team = next(b for b in sim.behaviours if b.kind == kind)
    assert isinstance(team, REGISTRY[kind])
    result = sim.run()
    assert result.summary["sim_time_s"] == pytest.approx(1.0)
    assert isinstance(team.metrics(_run_series(sim)), dict)
    assert set(team.metrics(_run_series(sim))) <= set(result.summary["metrics"])
    states = result.series["states"][:, team.agents]
    assert states.shape == (20, len(team.agents)) and all(states.ravel())  # every member labelled every tick


def _run_series(sim: Simulation) -> RunSeries:
    series = sim.result().series
    primary = next((b for b in sim.behaviours if b.covers), None)
    return RunSeries(t=series["t"], poses=series["poses"], v_safe=series["v_safe"], cost=series["cost"],
                     bound=series["bound"], radii=sim.world.radii, region=sim.scenario.region,
                     coverage_agents=None if primary is None else primary.agents)


def test_same_seed_same_summary_and_other_seed_differs() -> None:
    scenario = load_scenario("perturbation", case="iv")
    a = covmj.run(scenario, seed=3, duration=4.0)
    b = covmj.run(scenario, seed=3, duration=4.0)
    c = covmj.run(scenario, seed=4, duration=4.0)
    assert _without_wall_time(a.summary) == _without_wall_time(b.summary)
    assert np.array_equal(a.series["poses"], b.series["poses"])
    assert not np.array_equal(a.series["poses"], c.series["poses"])


def test_listeners_receive_every_tick_record() -> None:
    seen = []
    sim = Simulation(load_scenario("sweeping"), seed=0, duration=1.0, listeners=[seen.append])
    sim.run()
    assert [r.tick for r in seen] == list(range(1, 21)) and seen[-1].t == pytest.approx(1.0)
    assert seen[-1] is sim.last_record
    np.testing.assert_array_equal(seen[-1].poses, sim.world.poses())
    assert len(seen[-1].states) == sim.world.n and seen[0].battery is None


def test_preferred_replaces_a_teams_output_for_one_tick() -> None:
    scenario = load_scenario("push_through")
    sim = Simulation(scenario, seed=0, duration=1.0, avoidance=False)
    robots = next(b for b in sim.behaviours if b.name == "pioneers")
    wanted = np.array([[0.1, 0.0], [0.0, -0.1]])
    record = sim.step(preferred={"pioneers": wanted})
    np.testing.assert_array_equal(record.v_pref[robots.agents], wanted)
    np.testing.assert_array_equal(record.v_safe[robots.agents], wanted)  # no avoidance: sent as given
    others = np.setdiff1d(np.arange(sim.world.n), robots.agents)
    assert np.any(record.v_pref[others] != 0)  # the other team still runs its behaviour
    with pytest.raises(ValueError, match=r"^preferred: unknown team 'nobody'"):
        sim.step(preferred={"nobody": wanted})
    with pytest.raises(ValueError, match=r"^preferred\['pioneers'\]: expected a finite \(2, 2\) array, got shape \(3, 2\)$"):
        sim.step(preferred={"pioneers": np.zeros((3, 2))})


def test_a_run_with_collisions_keeps_the_collision_invariant() -> None:
    # Without avoidance, the first obstacles run into the deploying robots within 5 s.
    s = covmj.run(load_scenario("perturbation", case="iv"), seed=0, duration=5.0, avoidance=False).summary
    col = s["collisions"]
    assert col["total"] > 0
    assert col["total"] == len(col["events"]) == sum(col["by_kind"].values()) == sum(col["by_class"].values())


def test_result_files_are_written_and_readable(tmp_path: Path) -> None:
    result = covmj.run(load_scenario("recharging"), seed=0, duration=1.0)
    result.write(tmp_path)
    summary = json.loads((tmp_path / "summary.json").read_text())
    for key in ("scenario", "case", "seed", "avoidance", "agents", "sim_time_s", "wall_time_s", "collisions",
                "min_clearance_m", "boundary_violations", "coverage_cost_final", "coverage_lower_bound",
                "coverage_ratio_final", "metrics"):
        assert key in summary
    assert set(summary["collisions"]) == {"total", "by_kind", "by_class", "by_cause", "events"}
    data = np.load(tmp_path / "run.npz")
    assert data["poses"].shape[0] == len(data["t"]) == 20
    assert not list(tmp_path.glob(".*.tmp"))  # atomic writes leave no temporaries


def test_cli_run_writes_summary_and_prints_table(tmp_path: Path, capsys) -> None:
    assert main(["run", "perturbation", "--case", "iii", "--duration", "1", "--seed", "2", "--quiet",
                 "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "collisions" in out and "perturbation (case iii)" in out
    assert json.loads((tmp_path / "summary.json").read_text())["seed"] == 2


def test_cli_bad_input_is_one_line_error(tmp_path: Path, capsys) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text('[mission_space]\npolygon = [[0, 0], [1, 0], [1, 1]]\n[[teams]]\nname = "a"\nmodel = "tank"\n'
                   'start_poses = [[0.5, 0.2, 0]]\n')
    assert main(["run", str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "bad.toml: teams[0].model: unknown model 'tank'" in err


@pytest.mark.parametrize("args,message", [(["--seed", "-1"], "--seed: expected an integer in [0, 9223372036854775807]"),
                                          (["--duration", "0"], "duration: expected a number > 0"),
                                          (["--case", "zz"], "case 'zz' not found")])
def test_cli_bad_arguments_are_one_line_errors(args, message, capsys) -> None:
    assert main(["run", "perturbation", "--quiet", *args]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and message in err


def test_cli_mjcf_writes_a_loadable_world(tmp_path: Path) -> None:
    import mujoco

    out = tmp_path / "world.xml"
    assert main(["mjcf", "push_through", "-o", str(out)]) == 0
    model = mujoco.MjModel.from_xml_path(str(out))
    assert model.nu == 12 * 3 + 2 * 2  # humans: force x, force y, yaw torque; Pioneers: two wheel motors


def test_cli_list_names_every_bundled_scenario_with_its_cases(capsys) -> None:
    assert main(["list"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in lines] == [p.stem for p in bundled_scenarios()]
    perturbation = next(line for line in lines if line.startswith("perturbation"))
    assert perturbation.endswith("cases: i, ii, iii, iv, v, vi")
