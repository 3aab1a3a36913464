"""What a worker does with one task: load, run, hand back the result (or the error). Never writes files.

Workers only compute; the driver writes every run folder, so stopping workers at any moment
(Ctrl-C, a lost Ray node) can never leave a half-written folder behind.
"""

from __future__ import annotations

import ctypes
import os
import signal
import sys
import threading
import time
import traceback
from dataclasses import dataclass, field
from typing import Any

import numpy as np


@dataclass
class Outcome:
    """A finished task: its summary and series, or the error; ``task_wall_s`` covers load + run, and
    ``task_cpu_s`` the worker's CPU time for them (what the run costs on an idle core)."""

    task: dict[str, Any]
    summary: dict[str, Any] | None = None
    series: dict[str, np.ndarray] = field(default_factory=dict)
    error: str | None = None
    trace: str | None = None
    task_wall_s: float = 0.0
    task_cpu_s: float = 0.0
    pid: int = 0


def serve(conn: Any, driver: int) -> None:
    """A pool worker's life: tasks from ``conn`` one at a time, each ``Outcome`` back; ends with the driver.

    ``None`` (or a closed pipe: the driver is gone) ends it; so does the driver's death at any moment,
    SIGKILL included (``die_with``).
    """
    init_worker(driver)
    while True:
        try:
            task = conn.recv()
        except (EOFError, OSError):
            return
        if task is None:
            return
        conn.send(execute(task))


def init_worker(driver: int | None = None) -> None:
    """Make a pool worker leave SIGINT and SIGTERM to the driver (which stops it), end with the driver
    ``driver`` (a pid) and import the simulator once."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    if driver is not None:
        die_with(driver)
    import covmj.sim  # noqa: F401  (mujoco, numba kernels: once per worker, not once per task)


_PR_SET_PDEATHSIG = 1


def die_with(driver: int, poll_s: float = 0.5) -> None:
    """End this process when the process ``driver`` (its parent) ends, however it ends.

    Linux sends SIGKILL at the parent's death (``PR_SET_PDEATHSIG``, cannot be caught); elsewhere, and for
    a parent that died before the call, a daemon thread checks the parent pid every ``poll_s`` seconds.
    """
    if sys.platform.startswith("linux"):
        try:
            ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
        except (OSError, AttributeError):  # pragma: no cover - no prctl: the thread below does it
            pass
    if os.getppid() != driver:  # the driver died before we got here (we were re-parented)
        os._exit(1)

    def watch() -> None:
        while True:
            time.sleep(poll_s)
            if os.getppid() != driver:
                os._exit(1)

    threading.Thread(target=watch, name="covmj-die-with-driver", daemon=True).start()


def execute(task: dict[str, Any]) -> Outcome:
    """Run one task; any exception becomes ``Outcome.error`` so one bad run never stops a sweep."""
    import covmj

    start, cpu = time.perf_counter(), time.process_time()
    try:
        _check_fingerprint(task)
        scenario = covmj.load_scenario(task["scenario"], case=task["case"], duration=task["duration"],
                                       **task["overrides"])
        result = covmj.run(scenario, seed=task["seed"], avoidance=task["avoidance"])
        out = Outcome(task, summary=result.summary, series=result.series)
    except Exception as err:  # recorded, reported, and the sweep goes on
        out = Outcome(task, error=f"{type(err).__name__}: {err}", trace=traceback.format_exc())
    out.task_wall_s = time.perf_counter() - start
    out.task_cpu_s = time.process_time() - cpu
    out.pid = os.getpid()
    return out


def _check_fingerprint(task: dict[str, Any]) -> None:
    """Refuse to run a task whose scenario file (or preset) changed after the sweep fingerprinted it."""
    from covmj.experiments.tasks import fingerprint

    if task.get("fingerprint") and fingerprint(task["scenario"], task["preset"]) != task["fingerprint"]:
        raise RuntimeError(f"{task['scenario']}: changed during the sweep (its content is not the one the sweep "
                           "started with)")
