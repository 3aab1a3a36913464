"""Curve figures of a run: values at times, area, settling, resampling and envelopes."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from covmj.metrics import curves


def _run(duration: float = 40.0, dt: float = 0.05) -> tuple[np.ndarray, np.ndarray]:
    t = dt * np.arange(1, round(duration / dt) + 1)
    return t, 1.08 + 30.0 * np.exp(-t / 2.0)  # H / bound falling from a corner start to a CVT


def test_value_at_takes_the_last_tick_at_or_before_and_nothing_past_the_run() -> None:
    t, y = _run()
    assert curves.value_at(t, y, 5.0) == y[99] and t[99] == pytest.approx(5.0)
    assert curves.value_at(t, y, 5.02) == y[99]
    assert math.isnan(curves.value_at(t, y, 40.05)) and math.isnan(curves.value_at(t, y, 0.0))


def test_area_is_the_trapezoid_integral() -> None:
    t, y = _run()
    assert curves.area(t, y) == pytest.approx(np.trapezoid(y, t), rel=1e-12)
    exact = 1.08 * (40 - 0.05) + 60.0 * (math.exp(-0.025) - math.exp(-20.0))
    assert curves.area(t, y) == pytest.approx(exact, rel=1e-3)


def test_settled_at_is_when_the_curve_stays_within_one_percent_of_its_end() -> None:
    t, y = _run()
    # 30 exp(-t/2) <= 0.01 * y_end  <=>  t >= 2 ln(30 / (0.01 y_end)), y_end ~ 1.08
    expect = 2 * math.log(30.0 / (0.01 * y[-1]))
    assert curves.settled_at(t, y) == pytest.approx(expect, abs=0.05)
    bumped = y.copy()
    bumped[600] = y[-1] * 1.02  # a perturbation at 30 s: settled only after it
    assert curves.settled_at(t, bumped) == pytest.approx(t[601])
    assert curves.settled_at(t, np.full_like(t, 2.0)) == t[0]


def test_summary_has_the_issue_s_figures_and_none_past_the_run() -> None:
    t, y = _run(30.0)
    s = curves.summary(t, y)
    assert set(s) == {"at", "area_s", "mean_second_half", "settled_at_s", "uncovered_s"} and s["uncovered_s"] == 0
    assert list(s["at"]) == ["5s", "10s", "20s", "40s"] and s["at"]["40s"] is None
    assert s["at"]["10s"] == pytest.approx(curves.value_at(t, y, 10.0))
    assert s["mean_second_half"] == pytest.approx(y[t >= 15.0 - 1e-9].mean(), abs=1e-6)
    empty = curves.summary(np.zeros(0), np.zeros(0))
    assert empty["area_s"] is None and empty["at"]["5s"] is None
    assert curves.summary(t, np.full_like(t, np.nan))["settled_at_s"] is None  # no coverage team


def test_ticks_without_a_covering_robot_are_bridged_and_counted() -> None:
    # Every recharging robot away for 2 s: H / bound undefined there; the figures read the curve across the gap.
    t, y = _run(30.0)
    gap = (t > 12.0) & (t <= 14.0)
    holed = np.where(gap, np.nan, y)
    s, full = curves.summary(t, holed), curves.summary(t, y)
    assert s["uncovered_s"] == pytest.approx(2.0)
    filled = np.interp(t, t[~gap], y[~gap])
    assert s["area_s"] == pytest.approx(curves.area(t, filled), abs=1e-4)
    assert s["area_s"] == pytest.approx(full["area_s"], rel=1e-3)  # a smooth curve: the bridge is close
    assert s["mean_second_half"] is not None and s["at"]["10s"] == full["at"]["10s"]


def test_resample_keeps_whole_seconds_only() -> None:
    t, y = _run(3.5)
    grid, v = curves.resample(t, y, 1.0)
    assert grid.tolist() == [1.0, 2.0, 3.0]
    assert v.tolist() == [curves.value_at(t, y, s) for s in (1.0, 2.0, 3.0)]


def test_envelope_is_the_t_interval_at_every_time_and_respects_a_floor() -> None:
    rng = np.random.default_rng(1)
    ys = 1.0 + np.abs(rng.normal(0, 0.05, size=(5, 20)))
    mean, lo, hi = curves.envelope(ys)
    low, high = stats.t.interval(0.95, 4, loc=ys[:, 3].mean(), scale=stats.sem(ys[:, 3]))
    assert (lo[3], hi[3]) == pytest.approx((low, high))
    _, floored, _ = curves.envelope(ys, floor=1.0)
    assert floored.min() >= 1.0 and (floored == np.maximum(lo, 1.0)).all()
    t, stacked = curves.stack([(np.arange(5.0), np.arange(5.0)), (np.arange(3.0), np.ones(3))])
    assert t.tolist() == [0, 1, 2] and stacked.shape == (2, 3)
