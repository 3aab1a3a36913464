"""Shared small sweeps: real MuJoCo runs, a few simulated seconds each."""

from __future__ import annotations

import json
import os
import signal
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import pytest

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def cli_env() -> dict[str, str]:
    """The environment for ``python -m covmj`` (and ``ray start``) in a subprocess: this checkout first."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(REPO), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    return env


@pytest.fixture(scope="session")
def cli():
    """``cli("sweep", ...)`` -> the argv of ``python -m covmj sweep ...``."""
    return lambda *args: [sys.executable, "-m", "covmj", *args]


def _summaries(folder: Path) -> dict[str, dict]:
    out = {}
    for f in sorted(folder.glob("runs/*/summary.json")):
        s = json.loads(f.read_text())
        out[f.parent.name] = {k: v for k, v in s.items() if k not in ("wall_time_s", "real_time_factor")}
    return out


@pytest.fixture(scope="session")
def summaries():
    """``summaries(folder)`` -> run id -> summary without the wall-clock fields (those always differ)."""
    return _summaries


@pytest.fixture(scope="session")
def pool_sweep(tmp_path_factory) -> Path:
    """Perturbation case (i), seeds 0-2, 1.5 s, on the local pool (2 workers)."""
    from covmj.experiments.backends import PoolBackend
    from covmj.experiments.sweep import run_sweep
    from covmj.experiments.tasks import expand

    out = tmp_path_factory.mktemp("pool")
    run_sweep(expand("perturbation", cases=["i"], runs=3, duration=1.5), out, PoolBackend(2), quiet=True)
    return out


class InstantBackend:
    """A backend that runs nothing: each task "finishes" at once with a small summary (seed-dependent)."""

    workers = 1

    def __init__(self, fail: set[int] = frozenset(), then=None) -> None:
        self.fail, self.then, self.ran = fail, then, []

    def fit(self, tasks: int) -> None:
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        pass

    def map(self, tasks):
        import numpy as np

        from covmj.experiments.worker import Outcome

        for task in tasks:
            self.ran.append(task["id"])
            if task["seed"] in self.fail:
                yield Outcome(task, error="RuntimeError: planned", trace="Traceback: planned", pid=1)
            else:
                summary = {"status": "ok", "seed": task["seed"], "collisions": {"total": 0, "by_kind": {}},
                           "coverage_cost_final": 1.0 + task["seed"]}
                yield Outcome(task, summary=summary, series={"t": np.arange(3.0)}, task_wall_s=0.1, pid=1)
            if self.then is not None:
                self.then(task)


@pytest.fixture
def instant():
    """``instant(fail={seeds}, then=callback)`` -> a backend that fakes runs (store and bookkeeping only)."""
    return InstantBackend


def _children(pid: int) -> set[int]:
    try:
        return {int(c) for c in Path(f"/proc/{pid}/task/{pid}/children").read_text().split()}
    except OSError:
        return set()


def _alive(pid: int) -> bool:
    try:  # a zombie has ended (where nobody reaps it, it stays listed)
        return Path(f"/proc/{pid}/stat").read_text().rsplit(") ", 1)[1][0] != "Z"
    except OSError:
        return False


def _outlived(pids: set[int], seconds: float = 10.0) -> list[int]:
    """Wait up to ``seconds`` for ``pids`` to end; SIGKILL those still alive (the caller's own) and return them."""
    deadline = time.time() + seconds
    while time.time() < deadline and any(_alive(p) for p in pids):
        time.sleep(0.1)
    left = [p for p in pids if _alive(p)]
    for p in left:
        os.kill(p, signal.SIGKILL)
    return left


@pytest.fixture(scope="session")
def processes():
    """``children(pid)`` -> its child pids; ``alive(pid)``; ``outlived(pids)`` -> those alive after 10 s (killed)."""
    if not Path("/proc/self/task").is_dir():
        pytest.skip("needs Linux /proc")
    return SimpleNamespace(children=_children, alive=_alive, outlived=_outlived)
