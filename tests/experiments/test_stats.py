"""Intervals on the mean against scipy.stats.t.interval."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from covmj.experiments.stats import envelope, t_interval


@pytest.mark.parametrize("n", [2, 3, 4, 10, 15, 40])
@pytest.mark.parametrize("confidence", [0.9, 0.95, 0.99])
def test_t_interval_matches_scipy(n: int, confidence: float) -> None:
    rng = np.random.default_rng(n)
    for _ in range(5):
        x = rng.normal(rng.uniform(-5, 5), rng.uniform(0.1, 3), size=n)
        low, high = stats.t.interval(confidence, n - 1, loc=x.mean(), scale=stats.sem(x))
        iv = t_interval(x.tolist(), confidence)
        assert (iv.mean, iv.low, iv.high, iv.n) == pytest.approx((x.mean(), low, high, n), rel=1e-12)


def test_t_interval_is_wider_than_the_normal_approximation_for_four_runs() -> None:
    x = [1.0, 2.0, 4.0, 3.5]
    iv = t_interval(x)
    normal = 1.96 * np.std(x, ddof=1) / 2
    assert (iv.high - iv.mean) / normal == pytest.approx(3.182446 / 1.96, rel=1e-5)


def test_t_interval_drops_missing_values_and_has_no_bounds_below_two() -> None:
    assert t_interval([2.0, None, math.nan]).n == 1
    one = t_interval([2.0])
    assert one.mean == 2.0 and math.isnan(one.low) and math.isnan(one.high)
    assert t_interval([]).n == 0 and t_interval([]).format() == "–"
    assert t_interval([1.0, 3.0]).format() == f"2 [{2 - 12.706 :.3g}, {2 + 12.706:.3g}]"


def test_envelope_is_the_interval_at_every_time() -> None:
    rng = np.random.default_rng(7)
    curves = rng.normal(size=(6, 50))
    mean, lo, hi = envelope(curves)
    for k in (0, 17, 49):
        iv = t_interval(curves[:, k].tolist())
        assert (mean[k], lo[k], hi[k]) == pytest.approx((iv.mean, iv.low, iv.high), rel=1e-12)
    _, lo1, _ = envelope(curves[:1])
    assert np.isnan(lo1).all()
