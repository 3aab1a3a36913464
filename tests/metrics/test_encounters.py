"""One pair's onsets within a window are one encounter."""

from __future__ import annotations

import pytest

from covmj.metrics.encounters import WINDOWS, counts, encounters, onsets_of, window_key


def test_onsets_of_one_pair_merge_within_the_window_and_chain() -> None:
    onsets = [(1.0, ("a", "b")), (1.3, ("b", "a")), (1.9, ("a", "b")), (5.0, ("a", "b")), (1.1, ("a", "c"))]
    found = encounters(onsets, 0.6)
    assert [(e.agents, e.start, e.end, e.onsets) for e in found] == [
        (("a", "b"), 1.0, 1.9, 3), (("a", "c"), 1.1, 1.1, 1), (("a", "b"), 5.0, 5.0, 1)]
    assert len(encounters(onsets, 0.1)) == 5  # nothing within 0.1 s
    assert len(encounters(onsets, 5.0)) == 2  # one per pair
    assert sum(e.onsets for e in encounters(onsets, 0.5)) == len(onsets)


def test_counts_for_the_summary_windows_and_summary_events() -> None:
    events = [{"t": 0.0, "agents": ["r_0", "wall"]}, {"t": 0.3, "agents": ["r_0", "wall"]},
              {"t": 1.0, "agents": ["r_0", "wall"]}, {"t": 4.0, "agents": ["r_0", "r_1"]}]
    assert WINDOWS == (0.1, 0.5, 2.0)
    assert counts(onsets_of(events)) == {"100ms": 4, "500ms": 3, "2000ms": 2}
    assert window_key(0.25) == "250ms" and counts([]) == {"100ms": 0, "500ms": 0, "2000ms": 0}
    with pytest.raises(ValueError, match="window"):
        encounters([], -1.0)
