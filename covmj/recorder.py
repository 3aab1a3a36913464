"""Recording a run: a sink for plain data, one ``TickRecord`` per control tick, and the ``Result``.

The simulation hands the recorder a ``TickRecord`` after every tick and, at the end, the run's
metadata (``RunInfo``), its labelled collision events and each behaviour's metrics; the recorder
knows nothing of the simulation. ``Result.summary`` is the stable, documented dictionary written to
``summary.json`` (see ``docs/scenarios.md``, "Outputs"); ``Result.series`` holds the time series and
what a later re-render needs (per-agent state labels per tick, teams, radii, the run's metadata),
written to ``run.npz`` as plain arrays (it loads with ``allow_pickle=False``). Both files are written
atomically (temporary file, then rename), so an interrupted run never leaves a half-written result.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from covmj.control.taxonomy import CLASSES, LabelledEvent


@dataclass(frozen=True)
class TickRecord:
    """What one control tick produced (plain arrays; what listeners receive).

    | field   | shape     | meaning                                                           |
    |---------|-----------|-------------------------------------------------------------------|
    | tick    | -         | ticks done so far (1 after the first)                             |
    | t       | -         | simulated time at the end of the tick (s)                         |
    | poses   | (n, 3)    | true poses x, y, yaw at the end of the tick                       |
    | v_pref  | (n, 2)    | the behaviours' preferred velocities                              |
    | v_safe  | (n, 2)    | the velocities sent to tracking (ORCA's, or v_pref without it)    |
    | cost    | -         | coverage cost H of the primary coverage team (nan without one)    |
    | bound   | -         | its hexagon lower bound                                           |
    | phase   | -         | 1 before the coverage team first converged, 2 after               |
    | states  | (n,)      | what each agent is doing ("covering", "charging", "obstacle", ...)|
    | battery | (k,)/None | battery levels of the agents that have one                        |
    """

    tick: int
    t: float
    poses: np.ndarray
    v_pref: np.ndarray
    v_safe: np.ndarray
    cost: float
    bound: float
    phase: int
    states: tuple[str, ...]
    battery: np.ndarray | None = None


@dataclass(frozen=True)
class RunInfo:
    """The run's metadata and end-of-run figures, handed to ``Recorder.result``."""

    scenario: str  # name
    scenario_path: str
    case: str | None
    seed: int
    avoidance: bool
    duration: float  # s asked for
    ctrl_dt: float  # s
    sim_time: float  # s simulated
    wall_time: float  # s spent in the loop
    min_clearance: float  # m, smallest gap seen between bodies (negative: penetration)
    boundary_violations: int
    max_border_excursion: float  # m
    converged_at: float | None  # s, when the coverage team first converged


@dataclass
class Result:
    """What a run produced: ``summary`` (JSON-ready dict) and ``series`` (name -> ndarray)."""

    summary: dict[str, Any]
    series: dict[str, np.ndarray] = field(default_factory=dict)

    def write(self, out_dir: str | Path) -> Path:
        """Write ``summary.json`` and ``run.npz`` into ``out_dir`` atomically; return the folder."""
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        _atomic_write(out / "run.npz", lambda f: np.savez_compressed(f, **self.series))
        _atomic_write(out / "summary.json",
                      lambda f: f.write(json.dumps(self.summary, indent=2, sort_keys=False).encode()))
        return out


def _atomic_write(path: Path, write) -> None:
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


_ROWS = ("t", "poses", "v_pref", "v_safe", "cost", "bound", "phase", "states")


class Recorder:
    """Collect one ``TickRecord`` per control tick; make the ``Result`` at the end.

    Args:
        names, teams: per agent, its name and its team's name.
        radii: (n,) footprint radii (m).
    """

    def __init__(self, names: Sequence[str], teams: Sequence[str], radii: np.ndarray) -> None:
        self.names, self.teams = list(names), list(teams)
        self.radii = np.asarray(radii, dtype=float)
        self.rows: dict[str, list] = {k: [] for k in _ROWS}
        self.battery: list[np.ndarray] = []

    def record(self, record: TickRecord) -> None:
        self.rows["t"].append(record.t)
        self.rows["poses"].append(record.poses.astype(np.float32))
        self.rows["v_pref"].append(record.v_pref.astype(np.float32))
        self.rows["v_safe"].append(record.v_safe.astype(np.float32))
        self.rows["cost"].append(record.cost)
        self.rows["bound"].append(record.bound)
        self.rows["phase"].append(record.phase)
        self.rows["states"].append(record.states)
        if record.battery is not None:
            self.battery.append(record.battery.copy())

    def series(self) -> dict[str, np.ndarray]:
        """The time series so far, plus who the agents are."""
        out = {k: np.asarray(v) for k, v in self.rows.items() if k != "states"}
        n = len(self.names)
        out["states"] = np.asarray(self.rows["states"], dtype=str).reshape(-1, n)
        if self.battery:
            out["battery"] = np.asarray(self.battery)
        out["names"] = np.asarray(self.names)
        out["teams"] = np.asarray(self.teams)
        out["radii"] = self.radii.copy()
        return out

    def result(self, info: RunInfo, events: Sequence[LabelledEvent], metrics: dict[str, Any]) -> Result:
        series = self.series()
        series.update(_metadata_arrays(info))
        counts = Counter(e.event.kind for e in events)
        by_class = dict.fromkeys(CLASSES, 0)  # every class present, so tables and sums need no defaults
        by_class.update(Counter(e.class_name for e in events))
        cost = series["cost"]
        final_h = float(cost[-1]) if len(cost) else math.nan
        final_bound = float(series["bound"][-1]) if len(cost) else math.nan
        summary = {
            "scenario": info.scenario,
            "case": info.case,
            "seed": info.seed,
            "avoidance": info.avoidance,
            "agents": len(self.names),
            "sim_time_s": round(info.sim_time, 6),
            "wall_time_s": round(info.wall_time, 3),
            "real_time_factor": round(info.sim_time / info.wall_time, 3) if info.wall_time > 0 else None,
            "collisions": {
                "total": len(events),
                "by_kind": dict(sorted(counts.items())),
                "by_class": by_class,
                "events": [e.as_dict() for e in events],
            },
            "min_clearance_m": _finite_or_none(info.min_clearance),
            "boundary_violations": info.boundary_violations,
            "max_border_excursion_m": round(info.max_border_excursion, 6),
            "coverage_converged_at_s": info.converged_at,
            "coverage_cost_final": _finite_or_none(final_h),
            "coverage_lower_bound": _finite_or_none(final_bound),
            "coverage_ratio_final": _finite_or_none(final_h / final_bound) if final_bound else None,
            "metrics": dict(metrics),
        }
        return Result(summary=summary, series=series)


def _metadata_arrays(info: RunInfo) -> dict[str, np.ndarray]:
    """The run's metadata as 0-d arrays (no pickled objects in run.npz); no case is ""."""
    return {"scenario": np.asarray(info.scenario), "scenario_path": np.asarray(info.scenario_path),
            "case": np.asarray(info.case or ""), "seed": np.asarray(info.seed), "avoidance": np.asarray(info.avoidance),
            "duration": np.asarray(info.duration), "ctrl_dt": np.asarray(info.ctrl_dt)}


def _finite_or_none(x: float | None) -> float | None:
    return float(x) if x is not None and math.isfinite(x) else None
