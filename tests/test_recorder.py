"""The recorder as a sink for plain data: records in, series, summary and files out (no simulation)."""

from __future__ import annotations

import ast
import json
import math
from pathlib import Path

import numpy as np
import pytest

import covmj
from covmj.control.taxonomy import CLASSES, LabelledEvent, label
from covmj.contacts import KINDS, WALL, CollisionEvent
from covmj.recorder import Recorder, RunInfo, TickRecord

NAMES, TEAMS = ["a_0", "a_1", "ob_0"], ["a", "a", "ob"]


def _records(n_ticks: int = 4) -> list[TickRecord]:
    out = []
    for k in range(n_ticks):
        poses = np.full((3, 3), float(k))
        out.append(TickRecord(tick=k + 1, t=0.05 * (k + 1), poses=poses, v_pref=np.ones((3, 2)), v_safe=np.zeros((3, 2)),
                              cost=2.0 - 0.1 * k, bound=1.0, phase=1 if k < 2 else 2,
                              states=("covering", "charging" if k else "away", "obstacle"),
                              battery=np.array([1.0 - 0.1 * k, 0.5])))
    return out


def _info(**changes) -> RunInfo:
    values = dict(scenario="demo", scenario_path="/x/demo.toml", case=None, seed=3, avoidance=False, duration=0.2,
                  ctrl_dt=0.05, sim_time=0.2, wall_time=0.1, min_clearance=-0.002, boundary_violations=1,
                  max_border_excursion=0.01, converged_at=None,
                  collisions_by_kind={k: int(k in ("agent-wall", "robot-obstacle", "robot-robot")) for k in KINDS})
    values.update(changes)
    return RunInfo(**values)


def _events() -> list[LabelledEvent]:
    groups, coop = ["a", "a", "ob/0"], np.ones((3, 3), dtype=bool)
    coop[2, :] = False
    hit = CollisionEvent(t=0.1, agents=(0, 2), names=("a_0", "ob_0"), kind="robot-obstacle", depth=0.002, max_depth=0.002)
    bump = CollisionEvent(t=0.15, agents=(0, 1), names=("a_0", "a_1"), kind="robot-robot", depth=0.001, max_depth=0.001)
    wall = CollisionEvent(t=0.2, agents=(1, WALL), names=("a_1", "wall"), kind="agent-wall", depth=0.0, max_depth=0.0)
    return [label(e, groups, coop, phase=1) for e in (hit, bump, wall)]


def test_series_hold_every_record_and_who_the_agents_are() -> None:
    recorder = Recorder(NAMES, TEAMS, np.array([0.1, 0.1, 0.05]))
    for r in _records():
        recorder.record(r)
    s = recorder.series()
    assert s["poses"].shape == (4, 3, 3) and s["poses"].dtype == np.float32
    assert s["t"].tolist() == pytest.approx([0.05, 0.1, 0.15, 0.2])
    assert s["phase"].tolist() == [1, 1, 2, 2]
    assert s["states"].shape == (4, 3) and s["states"][0].tolist() == ["covering", "away", "obstacle"]
    assert s["states"][1, 1] == "charging"
    assert s["battery"].shape == (4, 2) and s["battery"][3, 0] == pytest.approx(0.7)
    assert s["teams"].tolist() == TEAMS and s["names"].tolist() == NAMES
    np.testing.assert_array_equal(s["radii"], [0.1, 0.1, 0.05])


def test_summary_counts_and_labels_events() -> None:
    recorder = Recorder(NAMES, TEAMS, np.array([0.1, 0.1, 0.05]))
    for r in _records():
        recorder.record(r)
    events = _events()
    result = recorder.result(_info(), events, {"recharges": [1, 0]})
    col = result.summary["collisions"]
    assert col["total"] == len(col["events"]) == sum(col["by_kind"].values()) == 3
    assert col["by_kind"] == {k: int(k in ("agent-wall", "robot-obstacle", "robot-robot")) for k in KINDS}
    assert list(col["by_class"]) == list(CLASSES) and sum(col["by_class"].values()) == col["total"]
    assert {k: n for k, n in col["by_class"].items() if n} == {
        "phase1/intergroup/noncooperative": 1, "phase1/intragroup/cooperative": 1,
        "phase1/agent-wall/noncooperative": 1}
    labels = [(e["relation"], e["cooperative"]) for e in col["events"]]
    assert labels == [("intergroup", False), ("intragroup", True), ("agent-wall", False)]
    s = result.summary
    assert (s["seed"], s["avoidance"], s["agents"], s["boundary_violations"]) == (3, False, 3, 1)
    assert s["coverage_cost_final"] == pytest.approx(1.7) and s["coverage_ratio_final"] == pytest.approx(1.7)
    assert s["min_clearance_m"] == -0.002 and s["metrics"] == {"recharges": [1, 0]}
    assert s["real_time_factor"] == pytest.approx(2.0)


def test_no_coverage_team_gives_null_costs_and_empty_run_is_valid() -> None:
    recorder = Recorder(NAMES, TEAMS, np.zeros(3))
    record = _records(1)[0]
    recorder.record(TickRecord(**{**record.__dict__, "cost": math.nan, "bound": math.nan, "battery": None}))
    s = recorder.result(_info(min_clearance=math.inf, wall_time=0.0), [], {}).summary
    assert s["coverage_cost_final"] is None and s["coverage_ratio_final"] is None
    assert s["min_clearance_m"] is None and s["real_time_factor"] is None
    assert "battery" not in recorder.series()
    empty = Recorder(NAMES, TEAMS, np.zeros(3)).result(_info(), [], {})
    assert empty.series["states"].shape == (0, 3) and empty.summary["coverage_cost_final"] is None


def test_run_npz_loads_without_pickle_and_holds_what_a_rerender_needs(tmp_path: Path) -> None:
    recorder = Recorder(NAMES, TEAMS, np.array([0.1, 0.1, 0.05]))
    for r in _records():
        recorder.record(r)
    recorder.result(_info(case="iv"), _events(), {}).write(tmp_path)
    with np.load(tmp_path / "run.npz", allow_pickle=False) as data:
        assert data["states"].shape == (4, 3) and data["teams"].tolist() == TEAMS
        assert (str(data["scenario"]), str(data["scenario_path"]), str(data["case"])) == ("demo", "/x/demo.toml", "iv")
        assert (int(data["seed"]), bool(data["avoidance"]), float(data["duration"]), float(data["ctrl_dt"])) == \
            (3, False, 0.2, 0.05)
    assert json.loads((tmp_path / "summary.json").read_text())["collisions"]["total"] == 3
    assert not list(tmp_path.glob(".*.tmp"))


def test_a_real_run_writes_states_for_every_agent(tmp_path: Path) -> None:
    result = covmj.run(covmj.load_scenario("smoke_mixed"), seed=0, duration=0.5)
    result.write(tmp_path)
    with np.load(tmp_path / "run.npz", allow_pickle=False) as data:
        states = data["states"]
        assert states.shape == (10, len(data["names"]))
        teams = data["teams"]
        assert set(states[:, teams == "obstacles"].ravel()) <= {"obstacle", "parked"}
        assert set(states[:, teams != "obstacles"].ravel()) <= {"covering", "idle"}
        assert str(data["scenario"]) == "smoke_mixed" and str(data["case"]) == ""


def test_recorder_imports_nothing_from_sim() -> None:
    tree = ast.parse(Path(covmj.__file__).with_name("recorder.py").read_text())
    imported = {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)} | \
        {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
    assert not any(m and (m == "covmj.sim" or m.startswith("covmj.physics")) for m in imported), imported
