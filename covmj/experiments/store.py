"""The sweep folder on disk: one complete folder per run, failed markers, nothing half-written, one user.

Layout::

    DIR/manifest.json            the commands, the task list and each task's status, covmj's version
    DIR/runs.csv                 a row per run (see ``covmj.experiments.table``)
    DIR/runs/<id>/               summary.json, run.npz, task.json: exists only once complete
    DIR/runs/<id>.failed.json    the error of a run that failed (removed when a rerun succeeds)
    DIR/broken/                  what a resume found unreadable (a truncated summary.json, a corrupt
                                 manifest), moved aside and named in a warning; those runs run again

A run folder is built under a temporary name and renamed, so a folder under its final name is complete.
Every temporary name is covmj's own (``covmj.atomic``), so a resume after a kill removes exactly those.
One sweep at a time holds a folder (``locked``); a folder that is neither empty nor a sweep folder is
refused, so a sweep never touches a user's files.
"""

from __future__ import annotations

import errno
import json
import os
import re
import shutil
import zipfile
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Iterator

from covmj import atomic
from covmj.experiments.worker import Outcome

RUNS = "runs"
MANIFEST = "manifest.json"
BROKEN = "broken"
RUN_FILES = ("run.npz", "summary.json", "task.json")
_FAILED = ".failed.json"
_PID = ".covmj-sweep.pid"  # who holds the lock (the lock itself is flock on the folder: gone with its process)
# Temporaries of covmj versions before covmj.atomic: mkstemp/mkdtemp names ".<name>.XXXXXXXX.tmp" (and
# ".old.tmp") beside a manifest, a table, a marker or a run folder, and the run folders ".tmp-<id>".
_OLD_TOP = re.compile(r"\.(manifest\.json|runs\.csv)\..+\.tmp")
_OLD_RUNS = re.compile(r"\.tmp-.+|\..+\.tmp")


def run_dir(out: Path, task_id: str) -> Path:
    return out / RUNS / task_id


def is_done(out: Path, task_id: str) -> bool:
    return (run_dir(out, task_id) / "summary.json").is_file()


def write_json(path: Path, data: Any) -> None:
    """Write ``data`` as JSON atomically (covmj's temporary name, fsync, rename; the umask applies)."""
    atomic.write_text(path, json.dumps(data, indent=2) + "\n")


def read_json(path: Path) -> Any:
    """Read a JSON file; a file that cannot be read is a ``ValueError`` naming it."""
    try:
        return json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise ValueError(f"{path}: unreadable ({getattr(err, 'strerror', None) or err})") from None


def read_manifest(out: Path) -> dict[str, Any]:
    """Return ``out/manifest.json`` ({} where there is none); raise ``ValueError`` naming it unless covmj wrote it."""
    path = out / MANIFEST
    if not path.exists():
        return {}
    data = read_json(path)
    if not isinstance(data, dict) or "covmj_version" not in data or not isinstance(data.get("tasks", []), list):
        raise ValueError(f"{path}: not a covmj sweep manifest")
    return data


def check_folder(out: Path) -> None:
    """Raise ``ValueError`` unless ``out`` is absent, empty (but for covmj's leftovers) or a sweep folder.

    Nothing is written. A folder with other files is never a sweep folder: a sweep would mix its files
    with them, and its clean-up must touch nothing it did not write.
    """
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {out}: is a file, not a folder")
    if not out.is_dir():
        return
    others = sorted(p.name for p in out.iterdir() if not _leftover(p.name, top=True) and p.name != _PID)
    if not others:
        return
    if not (out / MANIFEST).is_file():
        shown = ", ".join(others[:3]) + (", ..." if len(others) > 3 else "")
        raise ValueError(f"--out {out}: not a sweep folder (no {MANIFEST}; it holds {shown}); expected a new "
                         "or empty folder, or one that covmj sweep wrote")
    try:
        read_manifest(out)
    except ValueError as err:
        if not (out / RUNS).is_dir():  # nothing of a sweep beside it: someone else's manifest.json
            raise ValueError(f"--out {out}: not a sweep folder ({err})") from None


@contextmanager
def locked(out: Path) -> Iterator[None]:
    """Hold ``out`` for this sweep; raise ``ValueError`` (one line, the holder's pid) if another holds it.

    The lock is ``flock`` on the folder itself, so the kernel drops it when its process ends, however
    (a stale lock of a dead process is simply free); the pid file beside it only names the holder.
    """
    import fcntl

    fd = os.open(out, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as err:
            if err.errno not in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                raise
            try:
                holder = int((out / _PID).read_text().strip())
            except (OSError, ValueError):
                holder = "unknown"
            raise ValueError(f"{out} is in use by another sweep (pid {holder})") from None
        pid_file = out / _PID
        atomic.write_text(pid_file, f"{os.getpid()}\n")
        try:
            yield
        finally:
            pid_file.unlink(missing_ok=True)
    finally:
        os.close(fd)  # releases the lock


def repair(out: Path) -> list[str]:
    """Make a held sweep folder resumable; return one line per thing moved aside.

    Removes covmj's own leftovers (by name, files and folders, nothing else); moves a run folder or marker
    that cannot be read, and a manifest covmj cannot read, into ``out/broken/`` (so they are kept and
    those runs run again); drops the failed marker of a run that is complete.
    """
    notes: list[str] = []
    runs = out / RUNS
    for folder, top in ((out, True), (runs, False)):
        if folder.is_dir():
            for p in folder.iterdir():
                if _leftover(p.name, top):
                    _remove(p)
    try:
        read_manifest(out)
    except ValueError as err:
        kept = _aside(out, out / MANIFEST, copy=True)
        write_json(out / MANIFEST, {"covmj_version": "", "tasks": []})  # a manifest at every instant
        notes.append(f"{err}; kept as {kept}, the manifest is rebuilt from the runs")
    if not runs.is_dir():
        return notes
    for p in sorted(runs.iterdir()):
        if p.name.endswith(_FAILED) and p.is_file():
            if run_dir(out, p.name[: -len(_FAILED)]).is_dir():
                p.unlink()  # the run was stored, then the driver ended before it removed the marker
                continue
            why = _unreadable(p)
        elif p.is_dir() and not p.is_symlink() and any((p / f).exists() for f in RUN_FILES):
            why = _broken_run(p)
        else:
            continue  # not covmj's: left alone
        if why:
            notes.append(f"{why}; moved to {_aside(out, p)}, it runs again")
    return notes


def write_outcome(out: Path, outcome: Outcome) -> None:
    """Store a finished task: its run folder (renamed into place when complete), or its failed marker.

    An interrupt meanwhile leaves only covmj's temporaries (``repair`` removes them); the sweep holds
    interrupts until the store ends (a few tenths of a second).
    """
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
    with atomic.temp_folder(runs, task_id) as tmp:
        Result(summary=outcome.summary or {}, series=outcome.series).write(tmp)  # the pair, as covmj run
        write_json(tmp / "task.json", info)
        atomic.swap_folder(tmp, run_dir(out, task_id))
    marker.unlink(missing_ok=True)


def records(out: Path, summaries: bool = True) -> Iterator[dict[str, Any]]:
    """Yield every stored run, sorted by id: ``task``, ``task_wall_s``, and ``summary`` + ``folder`` or ``error``.

    ``summaries=False`` leaves out the summaries (cheaper: the tasks only). A file that cannot be read is a
    ``ValueError`` naming it (``repair`` moves such runs aside first).
    """
    runs = out / RUNS
    if not runs.is_dir():
        return
    found: dict[str, dict[str, Any]] = {}
    for marker in runs.glob(f"*{_FAILED}"):
        found[marker.name[: -len(_FAILED)]] = _record(marker)
    for folder in runs.iterdir():
        if folder.is_dir() and not _leftover(folder.name, False) and (folder / "summary.json").is_file():
            rec = _record(folder / "task.json")
            if summaries:
                rec["summary"] = _record(folder / "summary.json")
            rec["folder"] = folder
            found[folder.name] = rec
    for key in sorted(found):
        yield found[key]


def _record(path: Path) -> dict[str, Any]:
    data = read_json(path)
    if not isinstance(data, dict):
        raise ValueError(f"{path}: expected a JSON object, got {type(data).__name__}")
    return data


def _unreadable(path: Path) -> str | None:
    try:
        _record(path)
    except ValueError as err:
        return str(err)
    return None


def _broken_run(folder: Path) -> str | None:
    """Why a run folder cannot be used (a file missing or unreadable, another task's), or None."""
    for name in RUN_FILES:
        if not (folder / name).is_file():
            return f"{folder}: {name} is missing"
    why = _unreadable(folder / "summary.json") or _unreadable(folder / "task.json")
    if why:
        return why
    task = _record(folder / "task.json").get("task")
    if not isinstance(task, dict) or task.get("id") != folder.name:
        return f"{folder / 'task.json'}: not this run's task"
    try:
        with zipfile.ZipFile(folder / "run.npz") as z:  # reads the central directory: a truncated file fails
            z.namelist()
    except (OSError, zipfile.BadZipFile) as err:
        return f"{folder / 'run.npz'}: unreadable ({err})"
    return None


def _aside(out: Path, path: Path, copy: bool = False) -> Path:
    """Move (or copy) ``path`` into ``out/broken/`` under a free name; return where it went."""
    broken = out / BROKEN
    broken.mkdir(exist_ok=True)
    target, k = broken / path.name, 1
    while target.exists():
        target, k = broken / f"{path.name}.{k}", k + 1
    if copy:
        shutil.copy2(path, target)
    else:
        os.rename(path, target)
    return target


def _leftover(name: str, top: bool) -> bool:
    """Whether ``name`` (in the sweep folder, or in ``runs/``) is a temporary a store of covmj's left."""
    return atomic.is_leftover(name) or bool((_OLD_TOP if top else _OLD_RUNS).fullmatch(name))


def _remove(path: Path) -> None:
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path, ignore_errors=True)
    else:
        path.unlink(missing_ok=True)
