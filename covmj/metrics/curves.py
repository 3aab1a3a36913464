"""The coverage cost as a curve: what a run's H / bound did over time, and envelopes over seeds.

The paper judges coverage on curves (Fig. 3f: "minimized faster and reaches lower levels"; Fig. 5: cost per
time with 95 % envelopes), so a run's final value alone does not say it. Per run:

| figure             | meaning                                                                          |
|--------------------|----------------------------------------------------------------------------------|
| ``at``             | H / bound at 5, 10, 20 and 40 s (the last sample at or before; None past the run) |
| ``area_s``         | the area under H / bound over the run (s): low when the cost fell fast and stayed low |
| ``mean_second_half`` | the mean H / bound over the run's second half: the level a persistent task holds, not one instant |
| ``settled_at_s``   | the first time from which H / bound stays within 1 % of its final value          |
| ``uncovered_s``    | how long no robot covered (every recharging robot away: H undefined); the figures above bridge those ticks by linear interpolation |

Times are those of the recorded ticks (the end of each control period). All functions take plain arrays.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np
from scipy import stats

TIMES = (5.0, 10.0, 20.0, 40.0)  # s: the instants the summary reads
SETTLED = 0.01  # relative distance from the final value that counts as settled


def label(t: float) -> str:
    """A time's key in the summary: ``5s``, ``0.5s``."""
    return f"{t:g}s"


def value_at(t: np.ndarray, y: np.ndarray, at: float) -> float:
    """The last sample of ``y`` at or before time ``at``; NaN before the first or past the last sample."""
    t = np.asarray(t, dtype=float)
    if not len(t) or at > t[-1] + 1e-9 or at < t[0] - 1e-9:
        return math.nan
    return float(np.asarray(y, dtype=float)[np.searchsorted(t, at + 1e-9) - 1])


def area(t: np.ndarray, y: np.ndarray) -> float:
    """The area under ``y`` over the samples' span (trapezoids), in the units of t times y."""
    t, y = np.asarray(t, dtype=float), np.asarray(y, dtype=float)
    if len(t) < 2:
        return math.nan
    return float(np.sum((y[1:] + y[:-1]) * np.diff(t)) / 2)


def mean_between(t: np.ndarray, y: np.ndarray, start: float, end: float = math.inf) -> float:
    """The mean of the samples of ``y`` with ``start <= t <= end`` (ticks are evenly spaced); NaN if none."""
    t, y = np.asarray(t, dtype=float), np.asarray(y, dtype=float)
    keep = (t >= start - 1e-9) & (t <= end + 1e-9)
    return float(y[keep].mean()) if keep.any() else math.nan


def settled_at(t: np.ndarray, y: np.ndarray, tolerance: float = SETTLED) -> float:
    """The first time from which ``y`` stays within ``tolerance`` (relative) of its last value; NaN if empty."""
    t, y = np.asarray(t, dtype=float), np.asarray(y, dtype=float)
    if not len(t) or not np.isfinite(y[-1]):
        return math.nan
    outside = np.flatnonzero(~(np.abs(y - y[-1]) <= tolerance * abs(y[-1])))
    return float(t[0] if not len(outside) else t[min(outside[-1] + 1, len(t) - 1)])


def summary(t: np.ndarray, ratio: np.ndarray, times: Sequence[float] = TIMES) -> dict:
    """The per-run curve figures of the module docstring (JSON-ready; None where a run has no such value).

    Ticks where H / bound is undefined (no robot covering) are bridged by linear interpolation between the
    defined ones, so a run where everybody was away for a while still has its curve; ``uncovered_s`` says how
    long that was. A run without any defined tick (no coverage team) has None everywhere.
    """
    t, ratio = np.asarray(t, dtype=float), np.asarray(ratio, dtype=float)

    def clean(x: float, digits: int = 6) -> float | None:
        return round(float(x), digits) if math.isfinite(x) else None

    defined = np.isfinite(ratio)
    if not len(t) or not defined.any():
        return {"at": {label(s): None for s in times}, "area_s": None, "mean_second_half": None, "settled_at_s": None,
                "uncovered_s": None}
    filled = ratio if defined.all() else np.interp(t, t[defined], ratio[defined])
    dt = float(np.median(np.diff(t))) if len(t) > 1 else float(t[0])
    return {"at": {label(s): clean(value_at(t, filled, s)) for s in times},
            "area_s": clean(area(t, filled), 4),
            "mean_second_half": clean(mean_between(t, filled, t[-1] / 2)),
            "settled_at_s": clean(settled_at(t, filled), 4),
            "uncovered_s": round(float((~defined).sum()) * dt, 4)}


def resample(t: np.ndarray, y: np.ndarray, step: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """``y`` at every whole ``step`` (s) the run reached: times k * step, k >= 1, and the last sample at or before."""
    t, y = np.asarray(t, dtype=float), np.asarray(y, dtype=float)
    if not len(t):
        return np.zeros(0), np.zeros(0)
    grid = step * np.arange(1, int(math.floor(t[-1] / step + 1e-9)) + 1)
    grid = grid[grid >= t[0] - 1e-9]
    return grid, y[np.searchsorted(t, grid + 1e-9) - 1]


def stack(curves: Sequence[tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, np.ndarray]:
    """Curves ``(t, y)`` of several runs on the shortest run's times: ``t`` (T,) and ``y`` (runs, T).

    Every run must sample the same times up to its end (runs of one setting do: one control period).
    """
    if not curves:
        return np.zeros(0), np.zeros((0, 0))
    t = min((np.asarray(c[0], dtype=float) for c in curves), key=len)
    return t, np.asarray([np.asarray(y, dtype=float)[: len(t)] for _, y in curves])


def envelope(curves: np.ndarray, confidence: float = 0.95,
             floor: float = -math.inf) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The pointwise mean of ``curves`` (runs x time) and its t-interval bounds (NaN for one run), the lower
    bound cut at ``floor`` (e.g. 1 for H / bound, which the hexagon theorem keeps at or above 1)."""
    curves = np.asarray(curves, dtype=float)
    n = curves.shape[0]
    mean = curves.mean(axis=0)
    if n < 2:
        nan = np.full_like(mean, np.nan)
        return mean, nan, nan
    half = stats.t.ppf(0.5 + confidence / 2, n - 1) * curves.std(axis=0, ddof=1) / math.sqrt(n)
    return mean, np.maximum(mean - half, floor), mean + half
