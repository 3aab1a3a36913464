"""Recording a run: time series at the control rate, labelled collision events, and the ``Result``.

``Result.summary`` is the stable, documented dictionary written to ``summary.json`` (see
``docs/scenarios.md``, "Outputs"); ``Result.series`` holds the time series written to ``run.npz``.
Both files are written atomically (temporary file, then rename), so an interrupted run never
leaves a half-written result behind.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from covmj.control import sweep
from covmj.control.behaviours import ObstacleStream, PairSweepingBehaviour
from covmj.physics.collisions import CollisionEvent

if TYPE_CHECKING:  # pragma: no cover
    from covmj.sim import Simulation


@dataclass(frozen=True)
class LabelledEvent:
    """A collision with the paper's taxonomy: coverage phase, relation, cooperativeness."""

    event: CollisionEvent
    phase: int
    relation: str  # "intragroup", "intergroup" or "agent-wall"
    cooperative: bool

    def as_dict(self) -> dict[str, Any]:
        e = self.event
        return {"t": round(float(e.t), 6), "agents": list(e.names), "kind": e.kind, "phase": self.phase,
                "relation": self.relation, "cooperative": self.cooperative, "depth_m": round(float(e.depth), 6)}


@dataclass
class Result:
    """What a run produced: ``summary`` (JSON-ready dict) and ``series`` (name -> ndarray)."""

    summary: dict[str, Any]
    series: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def collisions(self) -> int:
        return int(self.summary["collisions"]["total"])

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


class Recorder:
    """Collect one row per control tick from a ``Simulation``."""

    def __init__(self, sim: "Simulation") -> None:
        self.sim = sim
        self.rows: dict[str, list] = {k: [] for k in ("t", "poses", "v_pref", "v_safe", "cost", "bound", "phase")}
        self.battery: list[np.ndarray] = []

    def record(self) -> None:
        sim = self.sim
        self.rows["t"].append(sim.time)
        self.rows["poses"].append(sim.world.poses().astype(np.float32))
        self.rows["v_pref"].append(sim.v_pref.astype(np.float32))
        self.rows["v_safe"].append(sim.v_safe.astype(np.float32))
        h, bound = sim.coverage_cost()
        self.rows["cost"].append(h)
        self.rows["bound"].append(bound)
        self.rows["phase"].append(sim.phase)
        for b in sim.behaviours:
            if hasattr(b, "battery"):
                self.battery.append(b.battery.copy())

    def series(self) -> dict[str, np.ndarray]:
        out = {k: np.asarray(v) for k, v in self.rows.items()}
        if self.battery:
            out["battery"] = np.asarray(self.battery)
        out["names"] = np.asarray(self.sim.world.names)
        return out

    def result(self) -> Result:
        sim = self.sim
        series = self.series()
        counts = Counter(e.event.kind for e in sim.events)
        cost = series["cost"]
        final_h = float(cost[-1]) if len(cost) else math.nan
        final_bound = float(series["bound"][-1]) if len(cost) else math.nan
        metrics: dict[str, Any] = {}
        for b in sim.behaviours:
            metrics.update(b.metrics())
        metrics.update(_use_case_metrics(sim, series))
        primary = sim.primary
        summary = {
            "scenario": sim.scenario.name,
            "case": sim.scenario.case,
            "seed": sim.seed,
            "avoidance": sim.avoidance,
            "agents": sim.world.n,
            "sim_time_s": round(sim.time, 6),
            "wall_time_s": round(sim.wall_time, 3),
            "real_time_factor": round(sim.time / sim.wall_time, 3) if sim.wall_time > 0 else None,
            "collisions": {
                "total": len(sim.events),
                "by_kind": dict(sorted(counts.items())),
                "events": [e.as_dict() for e in sim.events],
            },
            "min_clearance_m": _finite_or_none(sim.counter.min_clearance),
            "boundary_violations": sim.boundary_violations,
            "max_border_excursion_m": round(sim.max_border_excursion, 6),
            "coverage_converged_at_s": primary.converged_at if primary is not None else None,
            "coverage_cost_final": _finite_or_none(final_h),
            "coverage_lower_bound": _finite_or_none(final_bound),
            "coverage_ratio_final": _finite_or_none(final_h / final_bound) if final_bound else None,
            "metrics": metrics,
        }
        return Result(summary=summary, series=series)


def _finite_or_none(x: float) -> float | None:
    return float(x) if x is not None and math.isfinite(x) else None


def _use_case_metrics(sim: "Simulation", series: dict[str, np.ndarray]) -> dict[str, Any]:
    """Metrics computed from the whole run: swept fractions, settling after perturbation."""
    out: dict[str, Any] = {}
    t, poses = series["t"], series["poses"]
    for b in sim.behaviours:
        if isinstance(b, PairSweepingBehaviour) and b.sweep_started_at is not None:
            after = t >= b.sweep_started_at
            fractions = {}
            for pattern in dict.fromkeys(b.patterns):
                members = [b.agents[k] for k in range(len(b.agents)) if b.patterns[k] == pattern]
                paths = [poses[after, i, :2].astype(float) for i in members]
                # A set's members are of one model; 0.5 mm simplification keeps this fast on long runs.
                fraction = sweep.swept_fraction(paths, float(sim.world.radii[members[0]]), sim.region,
                                                tolerance=5e-4)
                fractions[pattern] = round(fraction, 6)
            out["swept_fraction"] = fractions
        if isinstance(b, ObstacleStream) and sim.primary is not None:
            stop = b.ob.stop_time
            mask = t >= stop
            members = sim.primary.agents
            v = series["v_safe"][:, members]
            speed = np.linalg.norm(v, axis=2).mean(axis=1)
            ratio = series["cost"] / series["bound"]
            at_stop = ratio[np.argmax(mask)] if mask.any() else math.nan
            last = t >= t[-1] - 5.0 if len(t) else mask
            out["settling"] = {
                "cost_ratio_at_stop": _finite_or_none(float(at_stop)),
                "cost_ratio_final": _finite_or_none(float(ratio[-1])) if len(ratio) else None,
                "mean_speed_last_5s": round(float(speed[last].mean()), 6) if len(t) else None,
                "mean_speed_at_stop": round(float(speed[mask][:20].mean()), 6) if mask.any() else None,
            }
    return out
