"""The tidy table: one CSV row per run, its parameters and the summary's scalar figures.

Columns: ``id, status, error, scenario, case, preset, avoidance, seed, duration``, one column per swept
key (e.g. ``sensing.noise``), ``task_wall_s``, ``task_cpu_s``, then the summary flattened with dotted names
(``collisions.total``, ``collisions.by_kind.robot-robot``, ``coverage_ratio_final``,
``metrics.swept_fraction.spiral``, ``metrics.recharges.0``, ...). Lists of numbers get their index;
collision counts absent from a run are 0; the event list stays in summary.json.
"""

from __future__ import annotations

import csv
import os
import tempfile
from pathlib import Path
from typing import Any, Iterable

TABLE = "runs.csv"
_TASK_COLUMNS = ("id", "status", "error", "scenario", "case", "preset", "avoidance", "seed", "duration")
_SKIP = {"collisions.events", "scenario", "case", "seed", "avoidance"}  # events: not scalar; rest: in task columns


def flatten(value: Any, prefix: str = "") -> dict[str, Any]:
    """Return the scalar leaves of nested dicts and lists under dotted names."""
    if isinstance(value, dict):
        items = value.items()
    elif isinstance(value, (list, tuple)):
        items = ((str(k), v) for k, v in enumerate(value))
    else:
        return {prefix: value}
    out: dict[str, Any] = {}
    for k, v in items:
        name = f"{prefix}.{k}" if prefix else str(k)
        if name not in _SKIP:
            out.update(flatten(v, name))
    return out


def row(rec: dict[str, Any]) -> dict[str, Any]:
    """Return the table row of one stored run (see ``covmj.experiments.store.records``)."""
    task = rec["task"]
    out: dict[str, Any] = {"id": task["id"], "status": "failed" if "error" in rec else "done",
                           "error": rec.get("error", ""), "scenario": task["name"], "case": task["case"] or "",
                           "preset": task["preset"], "avoidance": task["avoidance"], "seed": task["seed"],
                           "duration": task["duration"] if task["duration"] is not None else ""}
    out.update(task["params"])
    out["task_wall_s"] = rec.get("task_wall_s", "")
    out["task_cpu_s"] = rec.get("task_cpu_s", "")
    if "summary" in rec:
        for key, value in flatten(rec["summary"]).items():
            if key in ("status", "error"):  # the run's own status ("ok"), beside the task's ("done")
                out[f"run_{key}"] = value
            elif key not in out:  # the task's columns already say scenario, case, seed, avoidance
                out[key] = value
    return out


def write(out: Path, recs: Iterable[dict[str, Any]]) -> Path:
    """Write ``out/runs.csv`` atomically from the stored runs; return its path."""
    rows = [row(r) for r in recs]
    columns: dict[str, None] = dict.fromkeys(_TASK_COLUMNS)
    for r in rows:
        columns.update(dict.fromkeys(r))
    for r in rows:
        if r["status"] == "done":
            for c in columns:
                if c.startswith(("collisions.by_kind.", "collisions.by_class.")):
                    r.setdefault(c, 0)
    path = out / TABLE
    fd, tmp = tempfile.mkstemp(dir=out, prefix=f".{TABLE}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=list(columns), restval="")
            writer.writeheader()
            writer.writerows({k: _cell(v) for k, v in r.items()} for r in rows)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def _cell(value: Any) -> Any:
    # None -> empty (pandas reads NaN); booleans as true/false like the summary's JSON.
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    return value
