"""What the behaviours draw per tick: kept in run.npz as flat plain arrays and read back the same, tick by tick,
and what the bundled behaviours put there (their own paths and cells, not a video's re-planning)."""

from __future__ import annotations

import numpy as np
import pytest

import covmj
from covmj.drawn import DrawnLog, read, video_digest
from covmj.render.playback import Row, rows_of


def _same(a: dict, b: dict) -> bool:
    """The same drawings (in any order)."""
    return a.keys() == b.keys() and all(a[t].keys() == b[t].keys() and all(
        a[t][k].dtype == b[t][k].dtype and a[t][k].shape == b[t][k].shape and
        np.array_equal(a[t][k], b[t][k], equal_nan=True) for k in a[t]) for t in a)


def test_drawings_are_kept_once_per_change_and_read_back_per_tick(tmp_path) -> None:
    path = np.array([[0.0, 0.0], [1.0, 2.0], [np.nan, np.nan]])
    ticks = [{"a": {"generators": np.array([[0], [1]])}},
             {"a": {"generators": np.array([[0], [1]])}, "b": {"paths": path[None]}},
             {"a": {"generators": np.array([[1]])}, "b": {"paths": path[None].copy()}},
             {"b": {"paths": np.zeros((0, 0, 2))}},
             {}]
    log = DrawnLog()
    for t in ticks:
        log.add(t)
    arrays = log.arrays()
    assert arrays["drawn_team"].tolist() == ["a", "b"] and arrays["drawn_name"].tolist() == ["generators", "paths"]
    assert arrays["drawn_0_tick"].tolist() == [0, 0, 1, -1, -1]  # the same value twice is kept once
    assert arrays["drawn_1_tick"].tolist() == [-1, 0, 0, 1, -1]
    assert arrays["drawn_1_shape"].tolist() == [[1, 3, 2], [0, 0, 2]]
    np.savez(tmp_path / "d.npz", **arrays)
    with np.load(tmp_path / "d.npz", allow_pickle=False) as z:
        back = read({k: z[k] for k in z.files}, len(ticks))
    for want, got in zip(ticks, back):
        want = {team: {k: np.asarray(v, dtype=np.float64 if np.asarray(v).dtype.kind == "f" else np.int64)
                       for k, v in named.items()} for team, named in want.items()}
        assert _same(want, got)


def test_drawings_keep_their_kind_and_dimensions() -> None:
    log = DrawnLog()
    log.add({"a": {"x": np.array([1, 2])}})
    with pytest.raises(ValueError, match="dimensions"):
        log.add({"a": {"x": np.array([[1, 2]])}})
    with pytest.raises(TypeError):  # a float where integers were drawn (numpy's casting error)
        log.add({"a": {"x": np.array([0.5])}})
    with pytest.raises(ValueError, match="expected numbers"):
        DrawnLog().add({"a": {"x": np.array(["s"])}})


@pytest.mark.parametrize("key, value, message", [
    ("drawn_0_tick", np.array([0, 5]), r"drawn_0_tick: expected 2 indices in \[-1, 1\)"),
    ("drawn_0_tick", np.array([0]), "drawn_0_tick: expected 2 indices"),
    ("drawn_0_data", np.zeros(3), "drawn_0_data, drawn_0_shape: expected values and shapes that fit"),
    ("drawn_0_shape", np.array([2, 1]), "drawn_0_data, drawn_0_shape"),
    ("drawn_name", np.array(["x", "y"]), "drawn_team, drawn_name: expected two strings arrays of one length"),
])
def test_read_names_the_array_that_does_not_fit(key, value, message) -> None:
    log = DrawnLog()
    log.add({"a": {"x": np.array([[1], [2]])}})
    log.add({"a": {"x": np.array([[1], [2]])}})
    arrays = log.arrays()
    arrays[key] = value
    with pytest.raises(ValueError, match=message):
        read(arrays, 2)


def _live_and_recorded(name: str, duration: float):
    from covmj.sim import Simulation

    sim = Simulation(covmj.load_scenario(name), seed=0, duration=duration)
    live: list[Row] = []
    sim.listeners.append(lambda record: live.append(Row.of(record)))
    result = sim.run()
    return sim, live, list(rows_of(result.series))


def test_the_crossing_robots_draw_the_paths_they_follow_and_a_rerender_reads_the_same() -> None:
    sim, live, recorded = _live_and_recorded("push_through", 11.0)
    crossing = next(b for b in sim.behaviours if b.name == "pioneers")
    assert crossing.started_at is not None  # the crossing started within the run
    assert all(_same(a.drawn, b.drawn) for a, b in zip(live, recorded)) and len(live) == len(recorded) == 220
    last = recorded[-1].drawn["pioneers"]
    going = np.flatnonzero(~crossing.reached)
    np.testing.assert_array_equal(last["path_agents"], crossing.agents[going])
    for k, path in zip(going, last["paths"]):
        np.testing.assert_array_equal(path[~np.isnan(path[:, 0])], crossing.paths[k])  # the behaviour's own path
    before = [r for r in recorded if r.t <= crossing.started_at + 1e-9]  # records end their tick
    assert before and all("pioneers" not in r.drawn for r in before)  # nothing drawn while waiting
    assert all(r.drawn["humans"]["generators"].tolist() == [[i] for i in range(12)] for r in recorded)


def test_sweeping_pairs_draw_their_generators_then_their_fixed_cells_and_footprints() -> None:
    sim, live, recorded = _live_and_recorded("sweeping", 8.0)
    team = sim.behaviours[0]
    assert team.sweep_started_at is not None
    assert all(_same(a.drawn, b.drawn) for a, b in zip(live, recorded))
    for row in recorded:
        drawn = row.drawn[team.name]
        np.testing.assert_array_equal(drawn["cell_agents"], team.agents[team.pairs[:, 0]])
        if row.t <= team.sweep_started_at + 1e-9:  # the record ends the tick that started the sweep
            np.testing.assert_array_equal(drawn["generators"], team.agents[team.pairs])
            assert "cells" not in drawn
        else:
            assert "generators" not in drawn
            for cell, ring in zip(team.cells, drawn["cells"]):  # the cells the pairs sweep
                np.testing.assert_array_equal(ring[~np.isnan(ring[:, 0])], np.asarray(cell.exterior.coords))
            sweeping = [i for i, s in zip(team.agents, row.states[:len(team.agents)]) if s in team.patterns]
            assert drawn["footprints"].tolist() == sweeping


def test_the_video_digest_follows_what_a_video_draws_and_nothing_else() -> None:
    base = covmj.load_scenario("recharging")
    assert video_digest(base) == video_digest(covmj.load_scenario("recharging", sensing={"noise": 0.02}))
    assert video_digest(base) == video_digest(base.replace(scenario=base.scenario.__class__(
        name=base.scenario.name, description="other", duration=3.0, seed=7)))
    strip = [[0.0, 0.0], [1.2, 0.0], [1.2, 0.3], [0.0, 0.3]]
    assert video_digest(base) != video_digest(covmj.load_scenario("recharging", recharging={"charging_area": strip}))
    assert video_digest(base) != video_digest(base.replace(mission_space=base.mission_space.__class__(
        polygon=((0.0, 0.0), (1.3, 0.0), (1.3, 1.2), (0.0, 1.2)))))
