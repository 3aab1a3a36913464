"""The report's input: a table of runs and their curves, from a sweep folder or from archived data.

A sweep folder (``covmj sweep``) holds ``runs.csv`` and a folder per run (``summary.json``, ``run.npz``); an
archive (``docs/data/``) holds ``runs.csv`` and ``curves.jsonl`` (each run's H and H / bound at every whole
second), small enough for a repository. ``load`` reads either into the same ``Group``s; every table of
``covmj report`` comes from ``runs.csv`` alone, so an archive regenerates them exactly. ``write`` makes an
archive from a sweep folder.

``runs.csv`` is read by column name, never by position, so a table with more or fewer columns (other
collision kinds, a status column per run) reads the same. A row is a complete run when its ``status`` is
``done`` or ``ok`` and its ``run_status`` (where the table has one) is ``ok``. The physics of a run is its
``physics`` (or ``plant``) column, else the swept key ``physics.plant``, else ``mujoco``.
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any, Iterable, Sequence

import numpy as np

from covmj.metrics import curves as curve_metrics

TABLE, CURVES = "runs.csv", "curves.jsonl"
DIMENSIONS = ("scenario", "case", "preset", "avoidance", "physics", "duration")
# Scenario sections: a column "<section>.<key>" is a swept key (``covmj sweep --set``), not a summary figure.
SECTIONS = ("scenario", "physics", "mission_space", "sensing", "avoidance", "coverage", "recharging", "sweeping",
            "crossing", "obstacles", "teams")
_PHYSICS_COLUMNS = ("physics", "plant")
_PHYSICS_KEY = "physics.plant"
STEP = 1.0  # s between the archived samples of a curve


def cell(text: str) -> Any:
    """A CSV cell as the table wrote it: "" -> None, true/false -> bool, numbers -> float, else the text."""
    if text == "":
        return None
    if text in ("true", "True"):
        return True
    if text in ("false", "False"):
        return False
    try:
        return float(text)
    except ValueError:
        return text


def physics_of(row: dict[str, Any]) -> str:
    for c in _PHYSICS_COLUMNS:
        if row.get(c) not in (None, ""):
            return str(row[c])
    return str(row.get(_PHYSICS_KEY) or "mujoco")


def swept_value(key: str, value: Any) -> Any:
    """A swept key's value as the sweep gave it: a table cell holds arrays and words as text."""
    if not isinstance(value, str):
        return value
    from covmj.experiments.tasks import parse_set

    try:
        return parse_set(f"{key}={value}")[1][0]
    except (ValueError, IndexError):
        return value


def swept_keys(columns: Iterable[str]) -> list[str]:
    """The columns that are swept scenario keys (``sensing.noise``, ``teams.robots.max_speed``), physics excluded."""
    return [c for c in columns if "." in c and c.split(".")[0] in SECTIONS and c != _PHYSICS_KEY]


def complete(row: dict[str, Any]) -> bool:
    return row.get("status") in ("done", "ok") and row.get("run_status") in (None, "ok")


@dataclass
class Run:
    row: dict[str, Any]
    folder: Path | None = None  # the run's folder in a sweep (None in an archive)
    archived: dict[str, Any] | None = None  # its curves.jsonl record

    @property
    def id(self) -> str:
        return str(self.row["id"])

    @property
    def seed(self) -> int:
        return int(self.row["seed"])

    @cached_property
    def series(self) -> dict[str, np.ndarray]:
        """``t``, ``cost``, ``bound`` (and, in a sweep folder, everything in run.npz: ``poses``, ``names``, ...)."""
        if self.folder is not None and (self.folder / "run.npz").is_file():
            with np.load(self.folder / "run.npz") as npz:
                return {k: npz[k] for k in npz.files}
        if self.archived is not None:
            ratio = np.asarray(self.archived["ratio"], dtype=float)
            cost = np.asarray(self.archived["cost"], dtype=float)
            t = self.archived["step"] * np.arange(1, len(ratio) + 1)
            with np.errstate(divide="ignore", invalid="ignore"):
                out = {"t": t, "cost": cost, "bound": cost / ratio}
            if "onsets" in self.archived:
                out["onsets"] = np.asarray(self.archived["onsets"], dtype=float)
            return out
        return {"t": np.zeros(0), "cost": np.zeros(0), "bound": np.zeros(0)}

    @cached_property
    def summary(self) -> dict[str, Any] | None:
        """summary.json (with the collision events) in a sweep folder; None in an archive."""
        if self.folder is not None and (self.folder / "summary.json").is_file():
            return json.loads((self.folder / "summary.json").read_text())
        return None

    def scenario(self) -> Any:
        """The scenario this run ran: the bundled file's case with its preset, swept values and physics."""
        from covmj.experiments import presets
        from covmj.experiments.tasks import merge, nested
        from covmj.scenario import load_scenario

        r = self.row
        case = r.get("case") or None
        base = load_scenario(r["scenario"], case=case)
        overrides = merge(presets.for_scenario(str(r.get("preset") or "covmj"), base), presets.physics(physics_of(r)))
        for key in swept_keys(r):
            if r[key] is not None:
                overrides = merge(overrides, nested(key, swept_value(key, r[key])))
        duration = r.get("duration") or None
        return load_scenario(r["scenario"], case=case, duration=duration, **overrides)


@dataclass
class Group:
    """The runs of one setting (scenario, case, preset, avoidance, physics, swept values); seeds vary."""

    key: tuple
    setting: dict[str, Any]
    runs: list[Run] = field(default_factory=list)
    label: str = ""

    def values(self, column: str) -> list[float]:
        """The numeric values of a column over the runs (a prefix ending in "." averages the columns under it)."""
        return [v for _, v in self.by_seed(column)]

    def by_seed(self, column: str) -> list[tuple[int, float]]:
        """(seed, value) of the runs that have a number in ``column``."""
        out = []
        for run in self.runs:
            if column.endswith("."):
                xs = [v for k, v in run.row.items() if k.startswith(column) and _number(v)]
                if xs:
                    out.append((run.seed, float(np.mean(xs))))
            elif _number(run.row.get(column)):
                out.append((run.seed, float(run.row[column])))
        return out

    def count(self, column: str) -> list[float]:
        """A count per run: a missing cell is 0 (a table writes no column for a kind no run had)."""
        return [float(run.row.get(column) or 0) for run in self.runs]

    def onsets(self) -> tuple[np.ndarray, np.ndarray]:
        """Time and the (runs x time) collision onsets so far, on the shortest run's times (a sweep folder's
        runs from their events at each tick, an archive's at each second)."""
        def one(r: Run) -> tuple[np.ndarray, np.ndarray]:
            s = r.series
            if "onsets" in s:
                return s["t"], s["onsets"]
            if r.summary is None:  # an archived run without onsets had none
                return s["t"], np.zeros(len(s["t"]))
            events = r.summary["collisions"]["events"]
            return s["t"], np.asarray(onsets_by(s["t"], [e["t"] for e in events]), dtype=float)
        return curve_metrics.stack([one(r) for r in self.runs])

    def curves(self, name: str = "cost", ratio: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """Time and the (runs x time) array of H (or H / bound), on the shortest run's times."""
        def one(r: Run) -> tuple[np.ndarray, np.ndarray]:
            s = r.series
            with np.errstate(divide="ignore", invalid="ignore"):
                return s["t"], s[name] / (s["bound"] if ratio else 1.0)
        return curve_metrics.stack([one(r) for r in self.runs])


def _number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def read_table(path: Path) -> list[dict[str, Any]]:
    with open(path, newline="") as f:
        return [{k: cell(v) for k, v in row.items()} for row in csv.DictReader(f)]


def read_curves(path: Path) -> dict[str, dict[str, Any]]:
    if not path.is_file():
        return {}
    return {rec["id"]: rec for rec in map(json.loads, path.read_text().splitlines()) if rec}


def is_input(folder: Path) -> bool:
    """A folder ``load`` reads: a sweep folder or an archive (both hold runs.csv)."""
    return (folder / TABLE).is_file()


def load(folder: Path) -> tuple[list[Group], list[dict[str, Any]]]:
    """The groups of complete runs (in a stable order) and the rows of the others (failed, diverged)."""
    rows = read_table(folder / TABLE)
    archived = read_curves(folder / CURVES)
    runs_dir = folder / "runs"
    groups: dict[tuple, Group] = {}
    failed = []
    keys = swept_keys(dict.fromkeys(k for r in rows for k in r))
    for row in rows:
        if not complete(row):
            failed.append(row)
            continue
        setting = {"scenario": row["scenario"], "case": row.get("case") or None, "preset": row.get("preset") or "covmj",
                   "avoidance": bool(row.get("avoidance", True)), "physics": physics_of(row),
                   "duration": row.get("duration") or None, **{k: row.get(k) for k in keys}}
        key = tuple((k, repr(v)) for k, v in setting.items())
        folder_of = runs_dir / str(row["id"]) if (runs_dir / str(row["id"])).is_dir() else None
        groups.setdefault(key, Group(key, setting)).runs.append(Run(row, folder_of, archived.get(str(row["id"]))))
    ordered = sorted(groups.values(), key=lambda g: (g.setting["scenario"], g.setting["case"] or "",
                                                     g.setting["preset"] != "paper", g.setting["physics"] != "kinematic",
                                                     not g.setting["avoidance"], g.key))
    for g in ordered:
        g.runs.sort(key=lambda r: r.seed)
    return ordered, failed


def onsets_by(grid: np.ndarray, times: Sequence[float]) -> list[int]:
    """How many of the onset ``times`` happened at or before each time of ``grid``."""
    return np.searchsorted(np.sort(np.asarray(times, dtype=float)), np.asarray(grid) + 1e-9, side="right").tolist()


def _round(values: np.ndarray, digits: int = 5) -> list[float | None]:
    return [None if not math.isfinite(v) else float(f"{v:.{digits}g}") for v in values.tolist()]


def write(sweep: Path, dest: Path, extra: dict[str, Any] | None = None) -> tuple[Path, Path]:
    """Archive a sweep folder into ``dest``: its runs.csv (with a ``physics`` column if it lacks one, and the
    ``extra`` columns given) and curves.jsonl (H and H / bound of every complete run at each whole second)."""
    dest.mkdir(parents=True, exist_ok=True)
    with open(sweep / TABLE, newline="") as f:
        reader = csv.DictReader(f)
        columns = list(reader.fieldnames or [])
        rows = list(reader)
    added = [c for c in (extra or {}) if c not in columns]
    if not any(c in columns for c in _PHYSICS_COLUMNS):
        added.insert(0, "physics")
        for r in rows:
            r["physics"] = physics_of({k: cell(v) for k, v in r.items()})
    for k, v in (extra or {}).items():
        for r in rows:
            r.setdefault(k, v)
    table = dest / TABLE
    with open(table, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=columns + added, restval="")
        writer.writeheader()
        writer.writerows(rows)
    lines = []
    for r in rows:
        folder = sweep / "runs" / r["id"]
        if not (folder / "run.npz").is_file():
            continue
        with np.load(folder / "run.npz") as npz:
            t, cost, bound = npz["t"], npz["cost"].astype(float), npz["bound"].astype(float)
        with np.errstate(divide="ignore", invalid="ignore"):
            grid, ratio = curve_metrics.resample(t, cost / bound, STEP)
        _, raw = curve_metrics.resample(t, cost, STEP)
        if not len(grid) or not np.isfinite(ratio).any():
            continue
        record = {"id": r["id"], "step": STEP, "ratio": _round(ratio), "cost": _round(raw)}
        if (folder / "summary.json").is_file():  # onsets so far at each second: Fig. 3e over time
            events = json.loads((folder / "summary.json").read_text())["collisions"]["events"]
            if events:  # none: the figure reads zeros
                record["onsets"] = onsets_by(grid, [e["t"] for e in events])
        lines.append(json.dumps(record, separators=(",", ":")))
    path = dest / CURVES
    path.write_text("\n".join(lines) + ("\n" if lines else ""))
    return table, path


__all__ = ["DIMENSIONS", "Group", "Run", "is_input", "load", "write", "physics_of", "swept_keys", "cell"]
