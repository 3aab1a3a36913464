"""The sweep folder on disk: one complete folder per run, failed markers, nothing half-written.

Layout::

    DIR/manifest.json            the commands, the task list and each task's status, covmj's version
    DIR/runs.csv                 a row per run (see ``covmj.experiments.table``)
    DIR/runs/<id>/               summary.json, run.npz, task.json: exists only once complete
    DIR/runs/<id>.failed.json    the error of a run that failed (removed when a rerun succeeds)

A run folder is written as ``runs/.tmp-<id>`` and renamed, so a folder under its final name is complete.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any, Iterator

from covmj.experiments.worker import Outcome

RUNS = "runs"
_TMP = ".tmp-"
_FAILED = ".failed.json"


def run_dir(out: Path, task_id: str) -> Path:
    return out / RUNS / task_id


def is_done(out: Path, task_id: str) -> bool:
    return (run_dir(out, task_id) / "summary.json").is_file()


def write_json(path: Path, data: Any) -> None:
    """Write ``data`` as JSON atomically (temporary file, then rename)."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as f:
            json.dump(data, f, indent=2)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def write_outcome(out: Path, outcome: Outcome) -> None:
    """Store a finished task: its run folder (renamed into place when complete), or its failed marker."""
    from covmj.recorder import Result

    task_id = outcome.task["id"]
    runs = out / RUNS
    runs.mkdir(parents=True, exist_ok=True)
    marker = runs / f"{task_id}{_FAILED}"
    info = {"task": outcome.task, "task_wall_s": round(outcome.task_wall_s, 4),
            "task_cpu_s": round(outcome.task_cpu_s, 4), "worker_pid": outcome.pid}
    if outcome.error is not None:
        write_json(marker, {**info, "error": outcome.error, "traceback": outcome.trace})
        return
    tmp = runs / f"{_TMP}{task_id}"
    try:
        shutil.rmtree(tmp, ignore_errors=True)
        Result(summary=outcome.summary or {}, series=outcome.series).write(tmp)
        write_json(tmp / "task.json", info)
        os.rename(tmp, run_dir(out, task_id))
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    marker.unlink(missing_ok=True)


def clean_temp(out: Path) -> None:
    """Remove what an interrupted driver may have left: temporary run folders and files."""
    runs = out / RUNS
    if runs.is_dir():
        for p in runs.glob(f"{_TMP}*"):
            shutil.rmtree(p, ignore_errors=True)
    for p in list(out.glob(".*.tmp")) + (list(runs.glob(".*.tmp")) if runs.is_dir() else []):
        p.unlink(missing_ok=True)


def records(out: Path) -> Iterator[dict[str, Any]]:
    """Yield every stored run, sorted by id: ``task``, ``task_wall_s``, and ``summary`` + ``folder`` or ``error``."""
    runs = out / RUNS
    if not runs.is_dir():
        return
    found: dict[str, dict[str, Any]] = {}
    for marker in runs.glob(f"*{_FAILED}"):
        found[marker.name[: -len(_FAILED)]] = json.loads(marker.read_text())
    for folder in runs.iterdir():
        if folder.is_dir() and not folder.name.startswith(_TMP) and (folder / "summary.json").is_file():
            rec = json.loads((folder / "task.json").read_text())
            rec["summary"] = json.loads((folder / "summary.json").read_text())
            rec["folder"] = folder
            found[folder.name] = rec
    for key in sorted(found):
        yield found[key]
