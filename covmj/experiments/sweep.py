"""Run a sweep: skip finished runs, run the rest on a backend, store each as it ends, keep the manifest.

Resumable by construction: a run is finished when its folder exists (folders appear complete, see
``store``), so the same command again runs only what is missing or failed, after any kill. Ctrl-C (or
SIGTERM) stops the workers, rewrites table and manifest from what is complete and raises
``SweepInterrupted`` saying how many runs are there.
"""

from __future__ import annotations

import sys
import time
import warnings
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Sequence

from covmj import atomic
from covmj.experiments import store, table
from covmj.experiments.backends import PoolBackend, RayBackend
from covmj.experiments.tasks import Task

MANIFEST = store.MANIFEST


class SweepInterrupted(Exception):
    """Ctrl-C or SIGTERM during a sweep; the folder holds only complete runs."""


@dataclass(frozen=True)
class SweepResult:
    total: int
    skipped: int  # finished before this invocation
    ran: int
    failed: int
    wall_s: float
    task_wall_s: float  # sum over this invocation's runs (load + run, inside the workers)


def run_sweep(tasks: Sequence[Task], out: Path, backend: PoolBackend | RayBackend, *, quiet: bool = False,
              command: Sequence[str] = ()) -> SweepResult:
    """Run every task of ``tasks`` not yet finished in ``out``; return the counts.

    Raises ``ValueError`` (one line) for a folder that is not a sweep folder, one another sweep holds, or
    one whose runs were made from other contents of a scenario file or preset than ``tasks``.
    """
    store.check_folder(out)
    out.mkdir(parents=True, exist_ok=True)
    with store.locked(out):
        for note in store.repair(out):
            warnings.warn(note, stacklevel=2)
        _check_fingerprints(out, tasks)
        return _run(tasks, out, backend, quiet, command)


def _run(tasks: Sequence[Task], out: Path, backend: PoolBackend | RayBackend, quiet: bool,
         command: Sequence[str]) -> SweepResult:
    pending = [t for t in tasks if not store.is_done(out, t.id)]
    backend.fit(len(pending))
    start = time.perf_counter()
    ran = failed = 0
    busy = 0.0
    invocation = {"command": list(command), "started": datetime.now(timezone.utc).isoformat(timespec="seconds"),
                  "backend": type(backend).__name__, "workers": backend.workers,
                  "skipped": len(tasks) - len(pending)}
    bar = None
    try:
        _write_manifest(out, tasks, invocation)
        if not quiet:
            from tqdm import tqdm

            bar = tqdm(total=len(tasks), initial=len(tasks) - len(pending), unit="run", desc="sweep",
                       file=sys.stderr, dynamic_ncols=True)
        if pending:
            with backend:
                for outcome in backend.map([t.as_dict() for t in pending]):
                    with atomic.deferred_interrupts():  # a run being stored is stored (and counted) first
                        store.write_outcome(out, outcome)
                        ran += 1
                        failed += outcome.error is not None
                        busy += outcome.task_wall_s
                    if bar is not None:
                        bar.set_postfix(failed=failed, refresh=False)
                        bar.update(1)
    except (Exception, SystemExit):
        raise
    except BaseException:  # Ctrl-C, SIGTERM (the command line raises its own exception for it), ...
        complete = sum(store.is_done(out, t.id) for t in tasks)
        raise SweepInterrupted(f"interrupted: {complete} of {len(tasks)} runs complete in {out} ({ran} stored by "
                               "this call); the same command again resumes") from None
    finally:
        if bar is not None:
            bar.close()
        wall = time.perf_counter() - start
        invocation.update(ran=ran, failed=failed, wall_s=round(wall, 3), task_wall_s=round(busy, 3))
        with atomic.deferred_interrupts():  # a second Ctrl-C must not cut the bookkeeping short
            table.write(out, store.records(out))
            _write_manifest(out, tasks, invocation)
    return SweepResult(len(tasks), len(tasks) - len(pending), ran, failed, wall, busy)


def _check_fingerprints(out: Path, tasks: Sequence[Task]) -> None:
    """Refuse tasks whose scenario file or preset content differs from the complete runs' of the same
    scenario and preset in ``out`` (one setting would mix two versions)."""
    current = {(t.name, t.preset): t for t in tasks}
    stale: dict[tuple[str, str], int] = {}
    for rec in store.records(out, summaries=False):
        task = rec["task"]
        key = (task.get("name"), task.get("preset"))
        if "error" not in rec and key in current and task.get("fingerprint", "") != current[key].fingerprint:
            stale[key] = stale.get(key, 0) + 1
    if stale:
        (name, preset), n = next(iter(stale.items()))
        raise ValueError(f"--out {out}: its {n} complete run(s) of {name} with preset {preset} were made from other "
                         f"contents of {current[name, preset].scenario} or of the preset (or by a covmj without "
                         "fingerprints); sweep into a new folder, or move those runs away")


def _write_manifest(out: Path, tasks: Sequence[Task], invocation: dict[str, Any]) -> None:
    """Merge this invocation's tasks and status into ``out/manifest.json`` (earlier tasks are kept)."""
    import covmj

    old = store.read_manifest(out)
    history = [i for i in old.get("invocations", []) if i.get("started") != invocation["started"]]
    entries = {t["id"]: t for t in old.get("tasks", [])}
    stored = {r["task"]["id"]: r for r in store.records(out, summaries=False)}
    for t in tasks:
        entries[t.id] = t.as_dict()
    for task_id, entry in entries.items():
        rec = stored.get(task_id)
        entry["status"] = "pending" if rec is None else ("failed" if "error" in rec else "done")
        entry["error"] = rec.get("error") if rec else None
        entry["task_wall_s"] = rec.get("task_wall_s") if rec else None
    store.write_json(out / MANIFEST, {"covmj_version": covmj.__version__, "command": list(invocation["command"]),
                                      "invocations": history + [invocation], "tasks": list(entries.values())})
