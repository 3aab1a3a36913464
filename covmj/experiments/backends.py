"""Where tasks run: a local process pool (default) or Ray. Both yield ``Outcome``s as they finish.

A backend is used as a context manager; leaving it by an exception (KeyboardInterrupt included)
stops its workers at once, leaving the driver to clean up.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
from multiprocessing.connection import wait
from typing import Any, Iterator, Sequence

from covmj.experiments.worker import Outcome, execute, serve


_THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS")


def cpus() -> int:
    """The CPUs this process may run on (its affinity mask, not the machine's count)."""
    try:
        return len(os.sched_getaffinity(0)) or 1
    except AttributeError:  # pragma: no cover - no sched_getaffinity (macOS)
        return os.cpu_count() or 1


def max_workers() -> int:
    """The most parallel runs this machine is asked for: 4 per CPU (each worker holds MuJoCo and numba,
    about 0.22 GB after a run; more than a few per core only costs memory)."""
    return 4 * cpus()


class PoolBackend:
    """Local worker processes (spawn: no forked MuJoCo or numba state), one task at a time each.

    Each worker has its own pipe, and the driver watches the pipes and the processes together: a worker
    that dies (the OOM killer, a crash in native code) makes its task a failed run and is replaced, so
    the sweep never waits for it. Workers end with the driver, however it ends (``worker.die_with``).
    """

    def __init__(self, workers: int, keep: bool = False) -> None:
        self.workers = workers
        self.keep = keep  # idle workers wait for the next ``map`` (a search's next batch) until the backend exits
        self._ctx = multiprocessing.get_context("spawn")
        self._procs: list[Any] = []
        self._idle: list[Any] = []

    def fit(self, tasks: int) -> None:
        """Start no more workers than there are ``tasks``."""
        self.workers = max(1, min(self.workers, tasks))

    def __enter__(self) -> "PoolBackend":
        return self

    def _start(self) -> Any:
        parent, child = self._ctx.Pipe()
        proc = self._ctx.Process(target=serve, args=(child, os.getpid()), daemon=True, name="covmj-worker")
        # One run per core: BLAS/OpenMP/numba thread pools of K workers would otherwise oversubscribe the
        # cores (Ray sets OMP_NUM_THREADS=1 for the same reason). Spawned children copy os.environ when
        # started, so it is set only around the start; a value the user set is kept.
        added = {k: "1" for k in _THREAD_VARS if k not in os.environ}
        os.environ.update(added)
        try:
            proc.start()
        finally:
            for k in added:
                del os.environ[k]
        child.close()
        proc.conn = parent
        self._procs.append(proc)
        return proc

    def map(self, tasks: Sequence[dict[str, Any]]) -> Iterator[Outcome]:
        todo = list(reversed(tasks))  # popped from the end: in the given order
        busy: dict[Any, dict[str, Any]] = {}  # worker -> its task
        idle, self._idle = self._idle, []
        idle += [self._start() for _ in range(min(self.workers, len(todo)) - len(idle))]
        while todo or busy:
            while todo and idle:
                proc = idle.pop()
                busy[proc] = todo.pop()
                try:
                    proc.conn.send(busy[proc])
                except OSError:  # it died already: its sentinel says so below
                    pass
            ready = set(wait([p.conn for p in busy] + [p.sentinel for p in busy]))
            for proc in [p for p in busy if p.conn in ready or p.sentinel in ready]:
                task = busy.pop(proc)
                outcome = self._receive(proc) if proc.conn in ready else None
                alive = proc.sentinel not in ready and outcome is not None
                if not alive:
                    proc.join(timeout=5)  # dying: let it end, for its exit status
                    self._drop(proc)
                    if todo:
                        idle.append(self._start())
                elif todo or busy or self.keep:
                    idle.append(proc)
                else:
                    self._drop(proc, stop=True)
                yield outcome or Outcome(task, error=f"WorkerLost: the worker (pid {proc.pid}) "
                                                     f"{_death(proc.exitcode)} while running this task", pid=proc.pid)
        if self.keep:
            self._idle = idle
            return
        for proc in idle:
            self._drop(proc, stop=True)

    @staticmethod
    def _receive(proc: Any) -> Outcome | None:
        try:
            return proc.conn.recv()
        except (EOFError, OSError):  # it died before or while sending
            return None

    def _drop(self, proc: Any, stop: bool = False) -> None:
        """End a worker: asked to (``stop``: it is idle and ends by itself), else at once."""
        if stop:
            try:
                proc.conn.send(None)
            except OSError:
                pass
            proc.join(timeout=10)
        if proc.is_alive():
            proc.kill()  # workers write nothing: killing one loses only its run in progress
            proc.join()
        proc.conn.close()
        self._procs.remove(proc)

    def __exit__(self, exc_type, exc, tb) -> None:
        self._idle = []
        for proc in list(self._procs):  # after an exception (Ctrl-C included): at once
            self._drop(proc, stop=exc_type is None)


def _death(code: int | None) -> str:
    if code is not None and code < 0:
        try:
            return f"was killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"was killed by signal {-code}"
    return f"exited with status {code}"


class RayBackend:
    """Ray: a local instance (``address`` None, ``workers`` CPUs) or an existing cluster (``auto``, HOST:PORT)."""

    def __init__(self, workers: int, address: str | None = None) -> None:
        try:
            import ray
        except ImportError:
            raise ValueError("--ray: ray is not installed (pip install 'covmj[ray]')") from None
        self.ray = ray
        self.workers = workers
        self.address = address
        self._pending: list[Any] = []

    def fit(self, tasks: int) -> None:
        """A local instance gets no more CPUs than there are ``tasks``; a cluster is what it is."""
        if self.address is None:
            self.workers = max(1, min(self.workers, tasks))

    def __enter__(self) -> "RayBackend":
        kwargs: dict[str, Any] = dict(include_dashboard=False, log_to_driver=False, logging_level="error")
        # Workers must import the same covmj as the driver (a checkout on PYTHONPATH, not only an install).
        path = os.environ.get("PYTHONPATH")
        if path:
            kwargs["runtime_env"] = {"env_vars": {"PYTHONPATH": path}}
        if self.address is None:
            self.ray.init(address="local", num_cpus=self.workers, **kwargs)  # never a running cluster
        else:
            _probe(self.address)
            try:
                self.ray.init(address=self.address, **kwargs)
            except ConnectionError as err:
                raise ValueError(f"--ray {self.address}: no Ray cluster there ({err})") from None
        return self

    def map(self, tasks: Sequence[dict[str, Any]]) -> Iterator[Outcome]:
        remote = self.ray.remote(num_cpus=1, max_retries=0)(execute)
        refs = {remote.remote(t): t for t in tasks}
        self._pending = list(refs)
        while self._pending:
            done, self._pending = self.ray.wait(self._pending, num_returns=1)
            try:
                yield self.ray.get(done[0])
            except self.ray.exceptions.RayError as err:  # a lost worker or node: that run failed, not the sweep
                yield Outcome(refs[done[0]], error=f"{type(err).__name__}: {str(err).splitlines()[0]}")

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is not None:
            for ref in self._pending:
                self.ray.cancel(ref, force=True)
        self.ray.shutdown()


def _probe(address: str) -> None:
    """Fail at once on a HOST:PORT nobody listens on (ray.init would retry for minutes)."""
    import socket

    host, sep, port = address.rpartition(":")
    if not sep or address.startswith(("ray://", "auto")):
        return
    try:
        socket.create_connection((host, int(port)), timeout=5).close()
    except (OSError, ValueError) as err:
        raise ValueError(f"--ray {address}: no Ray cluster there ({err})") from None


def backend(workers: int | None = None, ray: bool = False, address: str | None = None) -> PoolBackend | RayBackend:
    """Return the backend the command line asked for: ``workers`` parallel runs (default: the CPUs;
    never more than the tasks), at most ``max_workers()`` on this machine."""
    if workers is None:
        workers = cpus()
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f"--workers: expected an integer >= 1, got {workers}")
    if workers > max_workers() and not (ray and address):  # a cluster's size is its own
        raise ValueError(f"--workers: {workers} is more than this machine can run ({max_workers()} at most: "
                         f"4 per CPU, {cpus()} CPUs)")
    return RayBackend(workers, address) if ray else PoolBackend(workers)
