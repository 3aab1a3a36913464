"""The collision study's tables: exact intervals, encounters, the latest row per run, rows of an older preset."""

from __future__ import annotations

from benchmarks import collision_study as study


def _row(case: str, method: str, seed: int, events: list[tuple[float, str, str]], **extra) -> dict:
    evs = [{"t": t, "agents": [a, b], "kind": "robot-robot" if b.startswith("r") else "robot-obstacle",
            "cause": "infeasible", "depth_m": 1e-4} for t, a, b in events]
    kinds: dict[str, int] = {}
    for e in evs:
        kinds[e["kind"]] = kinds.get(e["kind"], 0) + 1
    row = {"case": case, "method": method, "seed": seed, "total": len(evs), "by_kind": kinds,
           "by_cause": {"infeasible": len(evs), "unexplained": 0}, "max_depth_m": 1e-4 if evs else 0.0,
           "boundary_violations": 0, "max_border_excursion_m": 0.0, "events": evs,
           "overrides": study.overrides(case, method)}
    row.update(extra)
    return row


def test_report_gives_exact_intervals_encounters_and_judges_targets_on_them() -> None:
    rows = [_row("vi", "covmj", s, []) for s in range(98)]
    rows += [_row("vi", "covmj", 98, [(1.0, "r_0", "o_1"), (1.5, "r_0", "o_1"), (9.0, "r_0", "o_1")]),
             _row("vi", "covmj", 99, [(2.0, "r_0", "r_1")])]
    text = study.report(rows, window=2.0)
    line = next(x for x in text.splitlines() if x.startswith("| vi | covmj | mujoco | 100"))
    cells = [c.strip() for c in line.strip("|").split("|")]
    assert cells[4] == "2 [0.2, 7.0 %]"  # Clopper-Pearson of 2 in 100
    assert cells[5] == "1 [0.0, 5.4 %]"
    assert cells[8] == "3"  # 4 onsets, the first two of one pair within 2 s: 3 encounters
    target = next(x for x in text.splitlines() if x.startswith("| vi | mujoco | 100 |"))
    assert "2 [0.2, 7.0 %]: undecided" in target and "1 [0.0, 5.4 %]: undecided" in target
    assert "older preset" not in text


def test_the_latest_row_of_a_run_counts_and_rows_of_an_older_preset_are_named() -> None:
    old = _row("iv", "paper", 1000, [(1.0, "r_0", "o_1")])
    del old["overrides"]  # a row from before rows carried their overrides: the paper's avoidance switches only
    assert study.stale(old)
    new = _row("iv", "paper", 1000, [])
    assert not study.stale(new)
    assert study.latest([old, new]) == [new]
    legacy_covmj = _row("iv", "covmj", 1000, [])
    del legacy_covmj["overrides"]
    assert not study.stale(legacy_covmj)  # covmj's method was the scenario file then as now
    assert "1 of 1 rows were recorded with other overrides" in study.report([old])
    assert study.overrides("recharging-half", "paper")["recharging"]["travel_fraction"] == 0.5  # the case wins
    assert study.overrides("recharging-half", "paper")["coverage"]["law"] == "gradient"  # the whole preset
