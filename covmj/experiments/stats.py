"""Confidence intervals on the mean: Student's t, as the paper's 95 % envelopes should be (n is small).

With n runs the half-width is t_{(1+c)/2, n-1} s / sqrt(n); for n = 4 that is 1.6x the normal
approximation 1.96 s / sqrt(n). Fewer than two finite samples give no interval (NaN bounds).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np
from scipy import stats


@dataclass(frozen=True)
class Interval:
    mean: float
    low: float
    high: float
    n: int

    def format(self, digits: int = 3) -> str:
        """``mean [low, high]`` (or just the mean when there is no interval)."""
        if self.n == 0:
            return "–"
        m = f"{self.mean:.{digits}g}"
        if math.isnan(self.low):
            return m
        return f"{m} [{self.low:.{digits}g}, {self.high:.{digits}g}]"


def t_interval(samples: Sequence[float], confidence: float = 0.95) -> Interval:
    """Return the mean of the finite ``samples`` and its two-sided t-interval."""
    x = np.asarray([s for s in samples if s is not None], dtype=float)
    x = x[np.isfinite(x)]
    n = len(x)
    if n == 0:
        return Interval(math.nan, math.nan, math.nan, 0)
    mean = float(x.mean())
    if n < 2:
        return Interval(mean, math.nan, math.nan, n)
    half = float(stats.t.ppf(0.5 + confidence / 2, n - 1) * x.std(ddof=1) / math.sqrt(n))
    return Interval(mean, mean - half, mean + half, n)


def envelope(curves: np.ndarray, confidence: float = 0.95) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return the pointwise mean and t-interval bounds of ``curves`` (runs x time); NaN bounds for one run."""
    curves = np.asarray(curves, dtype=float)
    n = curves.shape[0]
    mean = curves.mean(axis=0)
    if n < 2:
        nan = np.full_like(mean, np.nan)
        return mean, nan, nan
    half = stats.t.ppf(0.5 + confidence / 2, n - 1) * curves.std(axis=0, ddof=1) / math.sqrt(n)
    return mean, mean - half, mean + half
