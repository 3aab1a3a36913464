"""Collision onsets as encounters: one pair's onsets close in time are one encounter.

covmj counts a collision at every onset of contact (debounced: a pair must be apart a short while before
the next onset counts), so two bodies that bump, part and bump again within a second count twice. An
encounter merges the onsets of one unordered pair (an agent and the wall count as a pair) in which each
onset follows the previous one of that pair by at most ``window`` seconds. The window is a choice; the
summary counts encounters for ``WINDOWS`` so a reader sees how much the count depends on it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Iterable, Mapping, Sequence

WINDOWS = (0.1, 0.5, 2.0)  # s


@dataclass(frozen=True)
class Encounter:
    agents: tuple[str, str]  # the pair, sorted
    start: float  # s, its first onset
    end: float  # s, its last onset
    onsets: int


def window_key(window: float) -> str:
    """A window's key in the summary: ``100ms``, ``2000ms``."""
    return f"{round(window * 1000):d}ms"


def onsets_of(events: Iterable[Mapping[str, Any]]) -> list[tuple[float, tuple[str, str]]]:
    """``(t, pair)`` of summary-style events (``{"t": ..., "agents": [a, b], ...}``)."""
    return [(float(e["t"]), tuple(e["agents"])) for e in events]


def encounters(onsets: Iterable[tuple[float, Sequence[str]]], window: float) -> list[Encounter]:
    """Merge the onsets ``(t, (a, b))`` of each pair that follow the pair's previous onset within ``window`` s."""
    if not window >= 0:
        raise ValueError(f"window: expected a number of seconds >= 0, got {window!r}")
    by_pair: dict[tuple[str, str], list[float]] = {}
    for t, pair in onsets:
        a, b = sorted(str(x) for x in pair)
        by_pair.setdefault((a, b), []).append(float(t))
    out = []
    for pair, times in by_pair.items():
        times.sort()
        start = last = times[0]
        count = 1
        for t in times[1:]:
            if t - last <= window + 1e-9:
                last, count = t, count + 1
            else:
                out.append(Encounter(pair, start, last, count))
                start = last = t
                count = 1
        out.append(Encounter(pair, start, last, count))
    return sorted(out, key=lambda e: (e.start, e.agents))


def counts(onsets: Sequence[tuple[float, Sequence[str]]], windows: Sequence[float] = WINDOWS) -> dict[str, int]:
    """Encounters for each window, keyed ``window_key(w)``."""
    return {window_key(w): len(encounters(onsets, w)) for w in windows}
