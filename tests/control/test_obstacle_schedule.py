"""``[obstacles] schedule``: explicit entries replace the random stream, validated like every other key."""

from __future__ import annotations

import numpy as np
import pytest

import covmj
from covmj.control.behaviours.obstacles import crossing_gaps, crossing_time, on_their_way
from covmj.scenario import ScenarioError
from covmj.sim import Simulation

ENTRIES = [[1.0, 0.5, 0.12], [0.0, 1.5, 0.1]]


def _load(schedule, **tables):
    return covmj.load_scenario("perturbation", case="iii", duration=4.0, obstacles={"schedule": schedule}, **tables)


def test_a_schedule_is_read_as_team_entries() -> None:
    s = _load({"obstacles": ENTRIES})
    assert s.obstacles.schedule == {"obstacles": ((1.0, 0.5, 0.12), (0.0, 1.5, 0.1))}
    assert covmj.load_scenario("perturbation").obstacles.schedule is None


def test_each_entry_enters_at_its_time_place_and_speed_and_nothing_else_does() -> None:
    sim = Simulation(_load({"obstacles": ENTRIES}), seed=0, physics="kinematic")
    stream = sim.behaviour("obstacles")
    seen = {}
    while not sim.done:
        sim.step()
        seen[round(sim.time, 6)] = sim.positions()[stream.agents].copy(), stream.active.copy()
    entry_y = -2 * 0.037
    xy, active = seen[0.05]  # entered at 0 s at 0.1 m/s: one tick up
    assert active.sum() == 1 and xy[0] == pytest.approx([1.5, entry_y + 0.1 * 0.05])
    xy, active = seen[1.05]  # the second member entered at 1 s at 0.12 m/s
    assert active.sum() == 2 and xy[1] == pytest.approx([0.5, entry_y + 0.12 * 0.05])
    assert xy[0] == pytest.approx([1.5, entry_y + 0.1 * 1.05])
    assert sim.result().summary["metrics"]["obstacles_injected"] == 2


def test_a_schedule_replaces_the_random_stream_and_draws_nothing_from_the_run_generator() -> None:
    def run(rate):
        s = covmj.load_scenario("perturbation", case="iii", duration=3.0,
                                obstacles={"rate": rate, "schedule": {"obstacles": ENTRIES}})
        return covmj.run(s, seed=2, physics="kinematic").series["poses"]

    assert np.array_equal(run(0.5), run(0.0))


def test_an_entry_between_ticks_starts_where_it_would_be() -> None:
    sim = Simulation(_load({"obstacles": [[0.03, 1.0, 0.12]]}), seed=0, physics="kinematic")
    stream = sim.behaviour("obstacles")
    sim.step()
    assert not stream.active.any()
    sim.step()  # placed at the tick at 0.05 s, 0.02 s along its path, then moved one tick
    assert sim.positions()[stream.agents[0], 1] == pytest.approx(-0.074 + 0.12 * (0.02 + 0.05))


@pytest.mark.parametrize("schedule, message", [
    ({"obstacles": [[1.0, 0.01, 0.12]]}, "obstacles.schedule.obstacles[0]: expected an entry x in [0.087, 1.913] m"),
    ({"nobody": []}, "obstacles.schedule.nobody: expected the name of an obstacles team (obstacles)"),
    ({"obstacles": [[1.0, 0.5, 0.2]]}, "obstacles.schedule.obstacles[0]: expected a speed in (0, obstacles.speed"),
    ({"obstacles": [[1.0, 0.5, 0.0]]}, "expected a speed in (0, obstacles.speed = 0.12] m/s, got 0"),
    ({"obstacles": [[-1.0, 0.5, 0.12]]}, "obstacles.schedule.obstacles[0]: expected an entry time >= 0 s, got -1"),
    ({"obstacles": [[1.0, 0.5]]}, "obstacles.schedule.obstacles[0]: expected 3 numbers, got 2"),
    ({"obstacles": [[1.0, "a", 0.12]]}, "obstacles.schedule.obstacles[0][1]: expected a finite number"),
    ([[1.0, 0.5, 0.12]], "obstacles.schedule: expected a table, got an array"),
    ({"obstacles": [[1.0, 0.5, 0.12], [1.1, 0.52, 0.12]]},
     "obstacles.schedule.obstacles[1]: expected obstacles that never overlap: this one meets "
     "obstacles.schedule.obstacles[0] (entering at 1 s, x 0.5 m)"),
    ({"obstacles": [[1.0, 0.5, 0.06], [3.0, 0.55, 0.12]]}, "expected obstacles that never overlap"),  # catches up
    ({"obstacles": [[float(t), 0.1 + 0.09 * (t % 20), 0.12] for t in range(30)]},
     "teams[1].count: a pool of 10 obstacles is too small for obstacles.schedule.obstacles: 19 are on their way"),
])
def test_a_bad_schedule_is_a_one_line_error_naming_the_entry(schedule, message: str) -> None:
    with pytest.raises(ScenarioError) as err:
        _load(schedule, teams={"obstacles": {"count": 10}})
    assert message in str(err.value) and "\n" not in str(err.value)


def test_parallel_entries_side_by_side_and_one_after_another_are_fine() -> None:
    _load({"obstacles": [[0.0, 0.5, 0.12], [0.0, 0.6, 0.12], [0.7, 0.5, 0.12]]})  # 0.026 m apart; 0.084 m behind


def test_crossing_helpers() -> None:
    assert crossing_time(0.037, 0.12, 0.0, 2.0) == pytest.approx((2 + 4 * 0.037) / 0.12)
    assert on_their_way(np.array([0.0, 1.0, 5.0]), np.array([2.0, 3.0, 6.0])) == 2
    a = np.array([[0.0, 1.0, 0.1, 0.05]])
    assert crossing_gaps(a, np.array([[0.0, 1.3, 0.1, 0.05]]), 0, 2)[0] == pytest.approx(0.2)
    assert crossing_gaps(a, np.array([[100.0, 1.0, 0.1, 0.05]]), 0, 2)[0] == np.inf  # never in together
    assert crossing_gaps(a, np.array([[5.0, 1.0, 0.2, 0.05]]), 0, 2)[0] < 0  # the faster one runs into it
