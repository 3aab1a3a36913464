"""Recording a run: a sink for plain data, one ``TickRecord`` per control tick, and the ``Result``.

The simulation hands the recorder a ``TickRecord`` after every tick and, at the end, the run's
metadata (``RunInfo``), its labelled collision events and each behaviour's metrics; the recorder
knows nothing of the simulation. ``Result.summary`` is the stable, documented dictionary written to
``summary.json`` (see ``docs/scenarios.md``, "Outputs"); ``Result.series`` holds the time series and
what a later re-render needs (per-agent state labels and the behaviours' drawings per tick, teams,
radii, the run's metadata), written to ``run.npz`` as plain arrays (it loads with ``allow_pickle=False``).
The pair is written as one folder swapped in with a rename, so an interrupted run never leaves a
half-written or mixed result.
"""

from __future__ import annotations

import json
import math
import os
import shutil
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from covmj import atomic
from covmj.control.causes import CAUSES
from covmj.drawn import Drawn, DrawnLog
from covmj.control.taxonomy import CLASSES, LabelledEvent
from covmj.metrics import curves, encounters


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
    | estimates | (n, 2)  | the noisy positions the controllers used this tick                |
    | drawn   | -         | team -> what a video shows of it now (``Behaviour.drawn()``)      |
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
    estimates: np.ndarray | None = None
    drawn: Drawn = field(default_factory=dict)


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
    collisions_by_kind: Mapping[str, int]  # every kind (zeros included), from the plant's collision counter
    physics: str = "mujoco"  # the plant that ran (covmj.plant.PLANTS)
    video_digest: str = ""  # what a video of the run takes from its scenario (covmj.drawn.video_digest)


RESULT_FILES = ("summary.json", "run.npz", "video.mp4", "scenario.toml")  # what a result folder may hold (Result.write
# replaces it); scenario.toml: the scenario of a run composed in code (an env episode, covmj.envs.episodes)


@dataclass
class Result:
    """What a run produced: ``summary`` (JSON-ready dict) and ``series`` (name -> ndarray).

    ``summary["status"]`` is ``"ok"`` for a completed run, ``"diverged"`` or ``"failed"`` (with
    ``summary["error"]``) for a run that stopped early; the series then end at the last good tick.
    """

    summary: dict[str, Any]
    series: dict[str, np.ndarray] = field(default_factory=dict)

    def write(self, out_dir: str | Path, *, extra: Mapping[str, str | Path] | None = None) -> Path:
        """Write ``summary.json`` and ``run.npz`` as one folder ``out_dir``; return it.

        The pair is written into a temporary folder beside ``out_dir`` and swapped in with one rename, so
        at every instant ``out_dir`` holds either the complete earlier pair or the complete new one (an
        interrupt leaves the earlier one and no temporaries). An existing ``out_dir`` is replaced as a
        whole; it must hold nothing but an earlier result (``RESULT_FILES``). ``extra`` maps further result
        files (``"video.mp4"``) to files that are moved into the folder with the pair.
        Files and folder follow the umask. ``summary.json`` is strict JSON (non-finite numbers are null).
        """
        out = Path(out_dir)
        check_result_dir(out)
        for name in extra or {}:
            if name not in RESULT_FILES[2:]:  # a name is a path: "../x" would land outside the folder
                raise ValueError(f"extra: expected one of {', '.join(RESULT_FILES[2:])}, got {name!r}")
        for key, array in self.series.items():
            if np.asarray(array).dtype.hasobject:  # np.save would pickle it; run.npz loads without pickle
                raise ValueError(f"series {key}: expected plain numbers or strings, got Python objects")
        text = json.dumps(strict_json(self.summary), indent=2, allow_nan=False)
        with atomic.temp_folder(out.parent, out.name) as tmp:
            with atomic.replacing(tmp / "run.npz") as f:
                np.savez_compressed(f, **self.series)
            atomic.write_text(tmp / "summary.json", text + "\n")
            for name, src in (extra or {}).items():
                shutil.move(os.fspath(src), tmp / name)  # may come from another file system
            atomic.swap_folder(tmp, out)
        return out


def check_result_dir(out: str | Path, what: str = "") -> None:
    """Raise ``ValueError`` unless ``out`` is absent, an empty folder, or a folder holding only a result."""
    atomic.check_replaceable_folder(out, RESULT_FILES, what)


def strict_json(value: Any) -> Any:
    """``value`` with non-finite floats as None and numpy scalars/arrays as Python values (strict JSON)."""
    if isinstance(value, dict):
        return {str(k): strict_json(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [strict_json(v) for v in value]
    if isinstance(value, np.ndarray):
        return strict_json(value.tolist())
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def on_grid(t: float | None, dt: float) -> float | None:
    """A time ``t`` (s) reached by adding ``dt`` steps, rounded to the control grid (42.55, not 42.550000000006)."""
    if t is None or not math.isfinite(t):
        return None
    return round(round(t / dt) * dt, 9)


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
        self.drawn = DrawnLog()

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
        self.drawn.add(record.drawn)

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
        out.update(self.drawn.arrays())
        return out

    def result(self, info: RunInfo, events: Sequence[LabelledEvent], metrics: dict[str, Any], *,
               status: str = "ok", error: str | None = None) -> Result:
        """The ``Result``: ``status`` "ok" for a completed run, "diverged" / "failed" (and ``error``) otherwise."""
        if status not in STATUSES:
            raise ValueError(f"status: expected one of {', '.join(STATUSES)}, got {status!r}")
        series = self.series()
        series.update(_metadata_arrays(info))
        by_kind = {kind: int(count) for kind, count in info.collisions_by_kind.items()}
        by_class = dict.fromkeys(CLASSES, 0)  # every class present, so tables and sums need no defaults
        by_class.update(Counter(e.class_name for e in events))
        cost = series["cost"]
        final_h = float(cost[-1]) if len(cost) else math.nan
        final_bound = float(series["bound"][-1]) if len(cost) else math.nan
        summary: dict[str, Any] = {
            "status": status,
            **({"error": error} if error is not None else {}),
            "scenario": info.scenario,
            "case": info.case,
            "seed": info.seed,
            "avoidance": info.avoidance,
            "physics": info.physics,
            "agents": len(self.names),
            "sim_time_s": round(info.sim_time, 6),
            "wall_time_s": round(info.wall_time, 3),
            "real_time_factor": round(info.sim_time / info.wall_time, 3) if info.wall_time > 0 else None,
            "collisions": {
                "total": len(events),
                "by_kind": by_kind,
                "by_cause": by_cause(events),
                "by_class": by_class,
                "events": [e.as_dict() for e in events],
            },
            "min_clearance_m": _finite_or_none(info.min_clearance),
            "boundary_violations": info.boundary_violations,
            "max_border_excursion_m": round(info.max_border_excursion, 6),
            "coverage_converged_at_s": on_grid(info.converged_at, info.ctrl_dt),
            "coverage_cost_final": _finite_or_none(final_h),
            "coverage_lower_bound": _finite_or_none(final_bound),
            "coverage_ratio_final": _finite_or_none(final_h / final_bound) if final_bound else None,
            "coverage_curve": _curve(series),  # H / bound at 5-40 s, area, second-half mean, settling time
            "collision_encounters": encounters.counts([(e.event.t, e.event.names) for e in events]),
            "metrics": _times_on_grid(dict(metrics), info.ctrl_dt),
        }
        return Result(summary=summary, series=series)


STATUSES = ("ok", "diverged", "failed")


def _curve(series: Mapping[str, np.ndarray]) -> dict[str, Any]:
    """``covmj.metrics.curves.summary`` of the run's H / bound (all None without a coverage team)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.asarray(series["cost"], dtype=float) / np.asarray(series["bound"], dtype=float)
    return curves.summary(np.asarray(series["t"], dtype=float), ratio)


def _times_on_grid(metrics: dict[str, Any], dt: float) -> dict[str, Any]:
    """Round the metrics that are times (keys ``*_at``: a tick's time, or a list of them) to the control grid."""
    out = {}
    for key, value in metrics.items():
        if key.endswith("_at") and isinstance(value, (list, tuple)):
            value = [on_grid(v, dt) if isinstance(v, float) else v for v in value]
        elif key.endswith("_at") and isinstance(value, float):
            value = on_grid(value, dt)
        out[key] = value
    return out


def by_cause(events: Sequence[LabelledEvent]) -> dict[str, int]:
    """Collision counts for every cause in ``covmj.control.causes.CAUSES`` (zeros included)."""
    counts = Counter(e.cause for e in events)
    return {c: int(counts.get(c, 0)) for c in CAUSES}


def _metadata_arrays(info: RunInfo) -> dict[str, np.ndarray]:
    """The run's metadata as 0-d arrays (no pickled objects in run.npz); no case is ""."""
    return {"scenario": np.asarray(info.scenario), "scenario_path": np.asarray(info.scenario_path),
            "case": np.asarray(info.case or ""), "seed": np.asarray(info.seed), "avoidance": np.asarray(info.avoidance),
            "duration": np.asarray(info.duration), "ctrl_dt": np.asarray(info.ctrl_dt),
            "physics": np.asarray(info.physics), "video_digest": np.asarray(info.video_digest)}


def _finite_or_none(x: float | None) -> float | None:
    return float(x) if x is not None and math.isfinite(x) else None
