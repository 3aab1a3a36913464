"""The simulation loop as users drive it: every bundled scenario runs, runs are deterministic, outputs are stable."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import covmj
from covmj.cli import main
from covmj.scenario import bundled_scenarios, load_scenario
from covmj.sim import Simulation


def _scenario_cases():
    for path in bundled_scenarios():
        yield pytest.param(path, None, id=path.stem)
        for case in load_scenario(path).cases:
            yield pytest.param(path, case, id=f"{path.stem}-{case}")


@pytest.mark.parametrize("path,case", list(_scenario_cases()))
def test_every_scenario_runs_two_seconds(path: Path, case: str | None) -> None:
    result = covmj.run(load_scenario(path, case=case), seed=0, duration=2.0)
    s = result.summary
    assert s["sim_time_s"] == pytest.approx(2.0, abs=1e-6)
    assert s["agents"] == sum(t.count for t in load_scenario(path, case=case).teams)
    assert result.series["poses"].shape == (40, s["agents"], 3)
    assert np.isfinite(result.series["poses"]).all()


def _without_wall_time(summary: dict) -> dict:
    return {k: v for k, v in summary.items() if k not in ("wall_time_s", "real_time_factor")}


def test_same_seed_same_summary_and_other_seed_differs() -> None:
    scenario = load_scenario("perturbation", case="iv")
    a = covmj.run(scenario, seed=3, duration=4.0)
    b = covmj.run(scenario, seed=3, duration=4.0)
    c = covmj.run(scenario, seed=4, duration=4.0)
    assert _without_wall_time(a.summary) == _without_wall_time(b.summary)
    assert np.array_equal(a.series["poses"], b.series["poses"])
    assert not np.array_equal(a.series["poses"], c.series["poses"])


def test_listeners_see_every_tick() -> None:
    seen = []
    sim = Simulation(load_scenario("sweeping"), seed=0, duration=1.0, listeners=[lambda s: seen.append(s.time)])
    sim.run()
    assert len(seen) == 20 and seen[-1] == pytest.approx(1.0)


def test_result_files_are_written_and_readable(tmp_path: Path) -> None:
    result = covmj.run(load_scenario("recharging"), seed=0, duration=1.0)
    result.write(tmp_path)
    summary = json.loads((tmp_path / "summary.json").read_text())
    for key in ("scenario", "case", "seed", "avoidance", "agents", "sim_time_s", "wall_time_s", "collisions",
                "min_clearance_m", "boundary_violations", "coverage_cost_final", "coverage_lower_bound",
                "coverage_ratio_final", "metrics"):
        assert key in summary
    assert set(summary["collisions"]) == {"total", "by_kind", "events"}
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


@pytest.mark.parametrize("args,message", [(["--seed", "-1"], "seed: expected an integer >= 0"),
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


def test_cli_help_lists_commands(capsys) -> None:
    with pytest.raises(SystemExit) as info:
        main(["--help"])
    assert info.value.code == 0
    out = capsys.readouterr().out
    assert "run" in out and "mjcf" in out and "list" in out
