"""The local pool: a lost worker is a failed run, its size is bounded, its workers never outlive the driver."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from covmj.experiments import backends
from covmj.experiments.backends import PoolBackend
from covmj.experiments.tasks import expand


def test_a_killed_worker_is_a_failed_run_and_the_others_finish(tmp_path: Path) -> None:
    # A short first run, a long second one: when the first ends, the other worker is inside the second.
    tasks = [t.as_dict() for t in expand("recharging", runs=1, duration=2.0)
             + expand("recharging", runs=2, seed0=1, duration=100.0)]
    outcomes = []
    with PoolBackend(2) as pool:
        for outcome in pool.map(tasks):
            outcomes.append(outcome)
            if len(outcomes) == 1:  # the OOM killer strikes
                victim = next(p for p in pool._procs if p.pid != outcome.pid)
                os.kill(victim.pid, signal.SIGKILL)
    assert sorted(o.task["seed"] for o in outcomes) == [0, 1, 2]  # no wait at 2 of 3
    lost = [o for o in outcomes if o.error]
    assert len(lost) == 1 and lost[0].task["seed"] == 1
    assert lost[0].error == f"WorkerLost: the worker (pid {victim.pid}) was killed by SIGKILL while running this task"
    assert all(o.summary["status"] == "ok" for o in outcomes if not o.error)


def test_the_pool_is_no_larger_than_its_work_and_bounded() -> None:
    pool = backends.backend(None)
    assert pool.workers == backends.cpus()
    pool.fit(1)
    assert pool.workers == 1
    assert backends.backend(backends.max_workers()).workers == backends.max_workers()
    for bad, message in ((0, "expected an integer >= 1, got 0"), (100000, "100000 is more than this machine can run")):
        with pytest.raises(ValueError, match=f"--workers: {message}"):
            backends.backend(bad)


def test_workers_end_with_their_driver_whatever_ends_it(tmp_path: Path, cli_env, processes) -> None:
    driver = textwrap.dedent("""
        import sys
        from covmj.experiments.backends import PoolBackend
        from covmj.experiments.tasks import expand
        with PoolBackend(2) as pool:
            for outcome in pool.map([t.as_dict() for t in expand("recharging", runs=4, duration=200.0)]):
                pass
    """)
    for sig in (signal.SIGKILL, signal.SIGTERM, signal.SIGSEGV):
        p = subprocess.Popen([sys.executable, "-c", driver], env=cli_env, stderr=subprocess.DEVNULL)
        deadline = time.time() + 60
        while time.time() < deadline and len(processes.children(p.pid)) < 3:  # the resource tracker and 2 workers
            time.sleep(0.05)
        workers = processes.children(p.pid)
        assert len(workers) >= 3, "the workers did not start"
        time.sleep(1)  # inside their first task, or importing
        p.send_signal(sig)
        p.wait(timeout=30)
        left = processes.outlived(workers)
        assert not left, f"{len(left)} worker(s) outlived a driver ended by {sig.name} by 10 s"
