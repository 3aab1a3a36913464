"""What a worker does with one task: load, run, hand back the result (or the error). Never writes files.

Workers only compute; the driver writes every run folder, so stopping workers at any moment
(Ctrl-C, a lost Ray node) can never leave a half-written folder behind.
"""

from __future__ import annotations

import os
import signal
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


def init_worker() -> None:
    """Make a pool worker ignore SIGINT (the driver stops it) and import the simulator once."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    import covmj.sim  # noqa: F401  (mujoco, numba kernels: once per worker, not once per task)


def execute(task: dict[str, Any]) -> Outcome:
    """Run one task; any exception becomes ``Outcome.error`` so one bad run never stops a sweep."""
    import covmj

    start, cpu = time.perf_counter(), time.process_time()
    try:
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
