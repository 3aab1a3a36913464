"""The tidy table: one CSV row per run, its parameters and the summary's scalar figures.

Columns: ``id, status, error``, the task's fields (``TASK_COLUMNS``: scenario, case, preset, avoidance,
seed, duration), one column per swept key (e.g. ``sensing.noise``), ``task_wall_s``, ``task_cpu_s``, then
the summary flattened with dotted names (``collisions.total``, ``coverage_ratio_final``,
``metrics.swept_fraction.spiral``, ``metrics.recharges.0``, ...), with every collision kind, cause and
taxonomy class after ``collisions.total`` (``collisions.by_kind.robot-robot``, ...: always all of them, 0
where a run had none, so that tables of different sweeps concatenate). Lists of numbers get their index; the
event list stays in summary.json. ``status`` is ``done`` (the run completed), ``diverged`` or ``failed``
(the task raised, or the run stopped early), with ``error`` saying why.
"""

from __future__ import annotations

import csv
import functools
from pathlib import Path
from typing import Any, Iterable

from covmj import atomic

TABLE = "runs.csv"
# Table column -> the task's field; a new task field (e.g. the plant) is one entry here.
TASK_COLUMNS = {"scenario": "name", "case": "case", "preset": "preset", "avoidance": "avoidance", "seed": "seed",
                "duration": "duration"}
_SKIP = {"collisions.events", "scenario", "case", "seed", "avoidance", "status", "error"}  # in the task's columns


@functools.lru_cache(maxsize=None)
def count_columns() -> tuple[str, ...]:
    """Every collision count column, whatever happened: each kind, cause and taxonomy class."""
    from covmj.control.causes import CAUSES
    from covmj.control.taxonomy import CLASSES
    from covmj.physics.collisions import KINDS

    return tuple([f"collisions.by_kind.{k}" for k in KINDS] + [f"collisions.by_cause.{c}" for c in CAUSES]
                 + [f"collisions.by_class.{c}" for c in CLASSES])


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
    summary = rec.get("summary")
    if summary is None:
        status, error = "failed", rec.get("error", "")
    else:
        run_status = summary.get("status", "ok")
        status, error = ("done", "") if run_status == "ok" else (run_status, summary.get("error", ""))
    out: dict[str, Any] = {"id": task["id"], "status": status, "error": error}
    for column, name in TASK_COLUMNS.items():
        out[column] = task.get(name)
    out["case"] = out["case"] or ""
    out.update(task["params"])
    out["task_wall_s"] = rec.get("task_wall_s", "")
    out["task_cpu_s"] = rec.get("task_cpu_s", "")
    if summary is not None:
        for key, value in flatten(summary).items():
            if key.startswith("collisions.by_"):
                continue
            out.setdefault(key, value)
            if key == "collisions.total":  # the counts follow the total, every one of them
                out.update(dict.fromkeys(count_columns(), 0))
        out.update({k: v for k, v in flatten(summary).items() if k.startswith("collisions.by_")})
        out.update({k: 0 for k in count_columns() if k not in out})
    return out


def write(out: Path, recs: Iterable[dict[str, Any]]) -> Path:
    """Write ``out/runs.csv`` atomically from the stored runs; return its path."""
    recs = list(recs)
    rows = [row(r) for r in recs]
    columns: dict[str, None] = dict.fromkeys(["id", "status", "error", *TASK_COLUMNS])
    for r in recs:
        columns.update(dict.fromkeys(r["task"]["params"]))
    columns.update(dict.fromkeys(["task_wall_s", "task_cpu_s"]))
    for r in rows:
        columns.update(dict.fromkeys(r))
    columns.update(dict.fromkeys(count_columns()))  # a table of failed runs only has them too
    path = out / TABLE
    with atomic.replacing(path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(columns), restval="")
        writer.writeheader()
        writer.writerows({k: _cell(v) for k, v in r.items()} for r in rows)
    return path


def _cell(value: Any) -> Any:
    # None -> empty (pandas reads NaN); booleans as true/false like the summary's JSON.
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    return value
