"""The perturbation space: every point is a run the scenario format accepts, within the scenario's ranges."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import covmj
from covmj.control.behaviours.obstacles import crossing_gaps
from covmj.falsify.space import GAP, space_of
from covmj.falsify.toml_file import scenario_text
from covmj.paths import scenarios_dir
from covmj.scenario import load_scenario


def _points(space, n: int, seed: int = 0) -> list[np.ndarray]:
    return [np.zeros(space.dims), np.ones(space.dims), np.full(space.dims, 0.5)] + \
        list(np.random.default_rng(seed).random((n, space.dims)))


def test_the_space_of_perturbation_vi_is_its_stream_noise_levels_and_seeds() -> None:
    space = space_of(load_scenario("perturbation", case="vi"))
    assert space.slots == 20 and space.dims == 20 * 3 + 2  # rate 1/s for 20 s; t, x, speed each; noise; seed
    assert space.times == (0.0, 20.0) and space.speeds == (0.06, 0.12)
    assert space.noise == (0.01, 0.05)  # cases (i) and (ii) of the file
    assert space.seeds == (0, 100)
    assert [(t.name, t.radius, t.count) for t in space.teams] == [("obstacles", 0.074, 24)]
    assert space.teams[0].x_range == pytest.approx((0.124, 1.876))


def test_every_point_is_a_run_the_scenario_accepts_and_obstacles_keep_their_gap() -> None:
    base = load_scenario("perturbation", case="vi")
    space = space_of(base)
    for point in _points(space, 25):
        cand = space.candidate(point)
        scenario = load_scenario("perturbation", case="vi", **cand.overrides())  # the schedule check passes
        entries = np.array([[*e, 0.074] for e in scenario.obstacles.schedule["obstacles"]])
        assert len(entries) + cand.dropped == space.slots
        assert 0.01 <= cand.noise <= 0.05 and 0 <= cand.seed < 100
        assert np.all((entries[:, 2] >= 0.06) & (entries[:, 2] <= 0.12))
        assert np.all((entries[:, 0] >= 0) & (entries[:, 0] <= 20))
        i, j = np.triu_indices(len(entries), 1)
        assert np.all(crossing_gaps(entries[i], entries[j], 0.0, 2.0) > GAP * 2 * 0.074)


def test_the_same_point_is_the_same_candidate_and_ends_are_the_ranges_ends() -> None:
    space = space_of(load_scenario("perturbation", case="vi"))
    point = np.random.default_rng(3).random(space.dims)
    assert space.candidate(point) == space.candidate(point.copy())
    low = space.candidate(np.zeros(space.dims))
    assert low.noise == 0.01 and low.seed == 0 and low.schedule["obstacles"][0] == [0.0, 0.124, 0.06]
    high = space.candidate(np.ones(space.dims))
    assert high.noise == 0.05 and high.seed == 99 and high.schedule["obstacles"][0] == [20.0, 1.876, 0.12]
    with pytest.raises(ValueError, match="point: expected 62 numbers"):
        space.candidate(np.zeros(3))


def test_recharging_searches_its_start_seed_and_a_noise_range_when_asked() -> None:
    base = load_scenario("recharging")
    assert space_of(base).dims == 1 and space_of(base).noise == (0.01, 0.01)  # one level in the file
    space = space_of(base, noise=(0.01, 0.05), seeds=20)
    assert space.dims == 2 and space.slots == 0
    cand = space.candidate([1.0, 0.5])
    assert cand.schedule is None and cand.noise == 0.05 and cand.seed == 10
    assert cand.overrides() == {"sensing": {"noise": 0.05}}


def test_several_obstacle_teams_make_the_radius_a_choice_per_entry(tmp_path: Path) -> None:
    text = (scenarios_dir() / "perturbation.toml").read_text().split("[obstacles]")[0]
    text += '[[teams]]\nname = "large"\nmodel = "obstacle"\ncount = 12\nbehaviour = "obstacles"\nradius = 0.074\n\n'
    text += "[obstacles]\nrate = 0.5\nspeed = 0.12\nstop_time = 10.0\nedge_margin = 0.05\n"
    path = tmp_path / "two.toml"
    path.write_text(text)
    space = space_of(load_scenario(path))
    assert [t.name for t in space.teams] == ["obstacles", "large"] and space.slots == 10 and space.per_slot == 4
    seen = {"obstacles": 0, "large": 0}
    for point in _points(space, 20):
        cand = space.candidate(point)
        load_scenario(path, **cand.overrides())
        for team, (lo, hi) in (("obstacles", space.teams[0].x_range), ("large", space.teams[1].x_range)):
            seen[team] += len(cand.schedule[team])
            assert all(lo <= x <= hi for _, x, _ in cand.schedule[team])
    assert seen["obstacles"] and seen["large"]


def test_a_scenario_with_nothing_to_search_is_a_one_line_error(tmp_path: Path) -> None:
    path = tmp_path / "still.toml"
    path.write_text('[scenario]\nname = "still"\n[mission_space]\npolygon = [[0, 0], [1, 0], [1, 1], [0, 1]]\n'
                    '[[teams]]\nname = "a"\nmodel = "epuck_holonomic"\ncount = 1\nstart_poses = [[0.5, 0.5, 0.0]]\n')
    with pytest.raises(ValueError) as err:
        space_of(load_scenario(path))
    assert str(err.value) == ("still: nothing to search (no obstacle stream, one noise level, and no start placed "
                              "from a seed)")


def test_the_written_file_of_a_candidate_is_that_run(short_scenario: Path, tmp_path: Path) -> None:
    base = load_scenario(short_scenario)
    space = space_of(base)
    cand = space.candidate(np.random.default_rng(1).random(space.dims))
    scenario = load_scenario(short_scenario, physics={"plant": "kinematic"}, **cand.overrides())
    path = tmp_path / "found.toml"
    path.write_text(scenario_text(scenario, name="found", seed=cand.seed))
    a = covmj.run(scenario, seed=cand.seed).summary
    b = covmj.run(load_scenario(path)).summary
    drop = ("wall_time_s", "real_time_factor", "scenario")
    assert {k: v for k, v in a.items() if k not in drop} == {k: v for k, v in b.items() if k not in drop}
