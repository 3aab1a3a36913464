"""The search: real runs, the same seed the same search, resumed to the identical result, failures penalised."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from covmj.experiments.tasks import fingerprint
from covmj.falsify.search import PENALTY, Runs, search, value
from covmj.falsify.space import space_of
from covmj.scenario import load_scenario
from tests.falsify.conftest import InlineBackend


def _runs(out: Path, scenario: Path, backend, objective: str = "clearance") -> Runs:
    return Runs(out, backend, str(scenario), None, fingerprint(scenario, "covmj"), objective)


def _search(out: Path, scenario: Path, backend, method: str = "cmaes", budget: int = 12, seed: int = 0):
    runs = _runs(out, scenario, backend)
    with backend:
        evals = search(space_of(load_scenario(scenario)), runs, method=method, budget=budget, seed=seed,
                       physics="kinematic")
    return runs, evals


def _trace(evals) -> list[tuple]:
    return [(e.index, e.phase, e.id, e.value) for e in evals]


def test_the_objectives() -> None:
    s = {"min_clearance_m": 0.02, "collisions": {"total": 2}, "coverage_cost_final": 0.3}
    assert value("clearance", s) == 0.02
    assert value("collisions", s) == pytest.approx(-2 + 0.5 * 0.3799, abs=1e-4)  # closer to contact ranks first
    assert value("collisions", {**s, "min_clearance_m": -0.01}) < value("collisions", s) < -1
    assert value("cost", s) == -0.3
    assert value("clearance", None) == PENALTY and value("clearance", {**s, "min_clearance_m": None}) == PENALTY


BUDGET = 16  # 4 uniform points, one CMA-ES generation of 11 (told), one more run


@pytest.fixture(scope="module")
def whole(tmp_path_factory, short_scenario):
    """A CMA-ES search and a random search (seed 0), uninterrupted, each in its folder."""
    base = tmp_path_factory.mktemp("searches")
    cma = _search(base / "cmaes", short_scenario, InlineBackend(), budget=BUDGET)
    rand = _search(base / "random", short_scenario, InlineBackend(), method="random", budget=BUDGET)
    return base, cma, rand


def test_a_rerun_replays_the_search_from_the_stored_runs(whole, short_scenario) -> None:
    base, (runs, first), _ = whole
    assert runs.ran == BUDGET and len(first) == BUDGET
    assert [e.phase for e in first[:5]] == ["warm-up"] * 4 + ["cmaes r0 g0"] and first[-1].phase == "cmaes r0 g1"
    again, second = _search(base / "cmaes", short_scenario, InlineBackend(), budget=BUDGET)
    assert again.ran == 0 and _trace(second) == _trace(first)


def test_an_interrupted_search_resumes_to_the_identical_result(whole, tmp_path, short_scenario) -> None:
    _, (_, first), _ = whole
    with pytest.raises(KeyboardInterrupt):
        _search(tmp_path, short_scenario, InlineBackend(stop_after=7), budget=BUDGET)
    assert len(list((tmp_path / "candidates").glob("*.json"))) == 7
    runs, resumed = _search(tmp_path, short_scenario, InlineBackend(), budget=BUDGET)
    assert runs.ran == BUDGET - 7 and _trace(resumed) == _trace(first)


def test_another_seed_is_another_search(whole, tmp_path, short_scenario) -> None:
    _, (_, first), _ = whole
    assert _search(tmp_path, short_scenario, InlineBackend(), budget=1, seed=1)[1][0].id != first[0].id


def test_cmaes_starts_from_the_random_search_s_first_quarter(whole) -> None:
    _, (_, cma), (_, rand) = whole
    assert [e.id for e in cma[:4]] == [e.id for e in rand[:4]]  # paired: the same points, the same runs
    assert {e.phase for e in rand} == {"random"}
    best = min(cma[:4], key=lambda e: (e.value, e.index))
    # CMA-ES moves the schedule only: the noise and the seed stay the warm start's
    assert {(e.candidate.seed, e.candidate.noise) for e in cma[4:]} == {(best.candidate.seed, best.candidate.noise)}
    assert len({json.dumps(e.candidate.schedule) for e in cma[4:]}) == BUDGET - 4


def test_a_failed_run_is_penalised_and_not_stored_so_that_it_runs_again(whole, tmp_path, short_scenario) -> None:
    _, _, (_, rand) = whole
    lost = rand[2].id
    runs, evals = _search(tmp_path, short_scenario, InlineBackend(fail={lost}), method="random", budget=4)
    assert runs.failed == 1 and evals[2].value == PENALTY and evals[2].error.startswith("WorkerLost")
    assert not (tmp_path / "candidates" / f"{lost}.json").exists()
    again, evals = _search(tmp_path, short_scenario, InlineBackend(), method="random", budget=4)
    assert again.ran == 1 and _trace(evals) == _trace(rand[:4])
    stored = json.loads((tmp_path / "candidates" / f"{lost}.json").read_text())
    assert stored["task"]["overrides"]["physics"] == {"plant": "kinematic"} and "summary" in stored


def test_a_space_without_a_schedule_is_searched_at_random_by_both_methods(tmp_path, short_scenario) -> None:
    def run(method: str):
        runs = Runs(tmp_path, InlineBackend(), str(short_scenario), "i", fingerprint(short_scenario, "covmj"),
                    "clearance")
        space = space_of(load_scenario(short_scenario, case="i"))  # no obstacles: the noise level and the seed
        assert space.dims == 2
        return runs, search(space, runs, method=method, budget=4, seed=0, physics="kinematic")

    _, rand = run("random")
    runs, cma = run("cmaes")
    assert runs.ran == 0 and [e.id for e in cma] == [e.id for e in rand]
    assert [e.phase for e in cma] == ["warm-up", "random", "random", "random"]
