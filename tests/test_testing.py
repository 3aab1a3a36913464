"""covmj.testing.assert_collisions and the pytest plugin's covmj_run fixture."""

from __future__ import annotations

import re

import numpy as np
import pytest

from covmj.scenario import scenario_from_dict
from covmj.sim import Simulation
from covmj.testing import assert_collisions, format_event

pytest_plugins = ["pytester"]


def _head_on(avoidance: bool) -> dict:
    """A real run: two e-pucks driven head-on for 6 s (one collision without avoidance, none with)."""
    raw = {"scenario": {"name": "head_on", "duration": 6.0},
           "mission_space": {"polygon": [[0, 0], [2, 0], [2, 2], [0, 2]]},
           "sensing": {"noise": 0.0},
           "teams": [{"name": "a", "model": "epuck_holonomic", "behaviour": "idle", "start_poses": [[0.6, 1.0, 0.0]]},
                     {"name": "b", "model": "epuck_holonomic", "behaviour": "idle", "start_poses": [[1.4, 1.0, 3.14]]}]}
    sim = Simulation(scenario_from_dict(raw), seed=0, avoidance=avoidance)
    v = {"a": np.array([[0.1, 0.0]]), "b": np.array([[-0.1, 0.0]])}
    while not sim.done:
        sim.step(v)
    return sim.result().summary


@pytest.fixture(scope="module")
def crash() -> dict:
    return _head_on(avoidance=False)


def test_a_clean_run_passes_and_a_collision_fails_listing_the_event(crash: dict) -> None:
    assert_collisions(_head_on(avoidance=True))
    event = crash["collisions"]["events"][0]
    with pytest.raises(AssertionError) as info:
        assert_collisions(crash)
    text = str(info.value)
    assert text.splitlines()[0] == "head_on seed 0:"
    assert "1 collisions, expected at most 0:" in text
    line = re.escape(f"t = {event['t']:.3f} s  a_0 / b_0  robot-robot  cause no-avoidance  depth ")
    assert re.search(line + r"\d+\.\d{3} mm$", text, re.MULTILINE), text
    assert format_event(event) in text


def test_bounds_by_kind_and_by_cause(crash: dict) -> None:
    assert_collisions(crash, total=1, kinds={"robot-robot": 1}, causes=("no-avoidance",))
    with pytest.raises(AssertionError, match=r"1 collisions of kind 'robot-robot', expected at most 0"):
        assert_collisions(crash, total=None, kinds={"robot-robot": 0})
    with pytest.raises(AssertionError, match=r"1 collisions of a cause other than infeasible, sensing:\n    t = "):
        assert_collisions(crash, total=None, causes=["infeasible", "sensing"])


@pytest.mark.parametrize("kwargs,message", [
    ({"total": -1}, r"^total: expected an integer >= 0 or None, got -1$"),
    ({"kinds": {"robot-rabbit": 0}}, r"^kinds: unknown kind 'robot-rabbit' \(expected one of robot-robot, "),
    ({"causes": "infeasible"}, r"^causes: expected a mapping of causes to counts or a sequence of causes, "),
    ({"causes": {"infeasible": 1.5}}, r"^causes\['infeasible'\]: expected an integer >= 0, got 1.5$"),
])
def test_bad_bounds_are_one_line_errors(crash: dict, kwargs, message) -> None:
    with pytest.raises(ValueError, match=message):
        assert_collisions(crash, **kwargs)


def test_a_result_that_is_not_one_is_a_one_line_error() -> None:
    with pytest.raises(ValueError, match=r"^result: expected a covmj Result or its summary dict, got list$"):
        assert_collisions([])


def test_the_plugin_fixture_runs_a_scenario_once_per_session(pytester: pytest.Pytester) -> None:
    pytester.makepyfile(test_user="""
        from covmj.testing import assert_collisions

        def test_first(covmj_run, covmj_runs):
            result = covmj_run("perturbation", seed=3, case="i", duration=0.5)
            assert result.summary["seed"] == 3 and result.summary["case"] == "i"
            assert_collisions(result, total=0)
            assert covmj_runs.runs == 1

        def test_again_from_the_cache(covmj_run, covmj_runs):
            first = covmj_run("perturbation", seed=3, case="i", duration=0.5)
            assert covmj_run("perturbation", seed=3, case="i", duration=0.5) is first
            assert covmj_runs.runs == 1
            covmj_run("perturbation", seed=4, case="i", duration=0.5)
            assert covmj_runs.runs == 2
    """)
    outcome = pytester.runpytest_inprocess("-p", "covmj.pytest_plugin", "-q")
    outcome.assert_outcomes(passed=2)
