"""A validated scenario written back as one TOML file reads back as the same scenario."""

from __future__ import annotations

import pytest

from covmj.falsify.toml_file import scenario_text
from covmj.scenario import bundled_scenarios, load_scenario

CASES = [(p.stem, c) for p in bundled_scenarios() for c in (None, *load_scenario(p).cases)]


@pytest.mark.parametrize("name, case", CASES)
def test_every_bundled_scenario_and_case_reads_back_the_same(name: str, case: str | None, tmp_path) -> None:
    scenario = load_scenario(name, case=case)
    path = tmp_path / "back.toml"
    path.write_text(scenario_text(scenario, name="back", seed=7, header="a comment\nof two lines"))
    back = load_scenario(path)
    assert back.scenario.name == "back" and back.scenario.seed == 7 and back.cases == () and back.case is None
    assert back.replace(scenario=scenario.scenario, path=scenario.path, cases=scenario.cases, case=case) == scenario


def test_a_schedule_noise_and_odd_names_are_written_as_toml(tmp_path) -> None:
    scenario = load_scenario("perturbation", case="iii", sensing={"noise": 0.012345},
                             obstacles={"schedule": {"obstacles": [[0.5, 1.0, 0.1], [3.0, 0.3, 0.12]]}})
    text = scenario_text(scenario, name="x", seed=1)
    assert "[obstacles.schedule]" in text and "obstacles = [[0.5, 1.0, 0.1], [3.0, 0.3, 0.12]]" in text
    path = tmp_path / "x.toml"
    path.write_text(text)
    assert load_scenario(path).obstacles.schedule == {"obstacles": ((0.5, 1.0, 0.1), (3.0, 0.3, 0.12))}
    assert load_scenario(path).sensing.noise == 0.012345
