"""The covmj pytest plugin (entry point ``pytest11``): the ``covmj_run`` fixture.

``covmj_run(scenario, seed=..., case=..., duration=..., avoidance=...)`` runs a scenario (a bundled name
or a TOML path) headless and returns its ``covmj.Result``; a run asked for twice with the same arguments
in one pytest session is computed once. Pair it with ``covmj.testing.assert_collisions``::

    def test_no_collisions(covmj_run):
        result = covmj_run("perturbation", seed=3, case="iv", duration=10)
        assert_collisions(result, total=0)
"""

from __future__ import annotations

from typing import Any, Callable

import pytest

RunKey = tuple[str, int | None, str | None, float | None, bool | None]


class RunCache:
    """Runs by (scenario, seed, case, duration, avoidance), computed on first use."""

    def __init__(self) -> None:
        self.results: dict[RunKey, Any] = {}
        self.runs = 0  # how many runs were actually computed

    def __call__(self, scenario: str, seed: int | None = None, case: str | None = None,
                 duration: float | None = None, avoidance: bool | None = None) -> Any:
        from covmj.scenario import load_scenario
        from covmj.sim import run

        key = (str(scenario), seed, case, None if duration is None else float(duration), avoidance)
        if key not in self.results:
            self.results[key] = run(load_scenario(scenario, case=case), seed=seed, avoidance=avoidance,
                                    duration=duration)
            self.runs += 1
        return self.results[key]


@pytest.fixture(scope="session")
def covmj_runs() -> RunCache:
    """The session's cache of runs (``covmj_run`` reads it; ``.runs`` counts computed runs)."""
    return RunCache()


@pytest.fixture
def covmj_run(covmj_runs: RunCache) -> Callable[..., Any]:
    """``covmj_run(scenario, seed=None, case=None, duration=None, avoidance=None) -> covmj.Result``, cached
    within the session."""
    return covmj_runs
