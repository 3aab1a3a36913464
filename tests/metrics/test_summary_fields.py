"""A run's summary carries its curve figures and encounter counts, computed from its own series and events."""

from __future__ import annotations

import numpy as np

import covmj
from covmj.metrics import curves, encounters


def test_summary_curve_and_encounters_are_those_of_the_series_and_events() -> None:
    # Without avoidance the first obstacles of (iv) run into the deploying robots within 5 s.
    result = covmj.run(covmj.load_scenario("perturbation", case="iv"), seed=0, duration=6.0, avoidance=False)
    s, series = result.summary, result.series
    assert s["coverage_curve"] == curves.summary(series["t"], series["cost"] / series["bound"])
    assert s["coverage_curve"]["at"]["5s"] is not None and s["coverage_curve"]["at"]["10s"] is None
    events = s["collisions"]["events"]
    assert s["collisions"]["total"] > 0
    assert s["collision_encounters"] == encounters.counts(encounters.onsets_of(events))
    got = [s["collision_encounters"][encounters.window_key(w)] for w in encounters.WINDOWS]
    assert got == sorted(got, reverse=True) and got[0] <= s["collisions"]["total"]
    assert np.isfinite(s["coverage_curve"]["area_s"])
