"""``PoolBackend(keep=True)``: a search's batches share the pool's workers; they still end with the backend."""

from __future__ import annotations

import os
import time

from covmj.experiments.backends import PoolBackend


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split()[2] != "Z"  # a zombie has ended
    except OSError:
        return False


def test_kept_workers_serve_every_batch_and_end_with_the_backend() -> None:
    task = {"id": "x", "scenario": "/nonexistent/nothing.toml", "case": None, "duration": None, "overrides": {},
            "seed": 0, "avoidance": None, "preset": "covmj"}
    backend = PoolBackend(1, keep=True)
    with backend:
        first = [o for o in backend.map([task, task])]
        second = [o for o in backend.map([task])]
        assert all(o.error and "no such scenario" in o.error for o in first + second)
        pids = {o.pid for o in first + second}
        assert len(pids) == 1 and _alive(next(iter(pids)))
    deadline = time.time() + 10
    while _alive(next(iter(pids))) and time.time() < deadline:
        time.sleep(0.1)
    assert not _alive(next(iter(pids)))
