"""Where tasks run: a local process pool (default) or Ray. Both yield ``Outcome``s as they finish.

A backend is used as a context manager; leaving it by an exception (KeyboardInterrupt included)
stops its workers at once, leaving the driver to clean up.
"""

from __future__ import annotations

import multiprocessing
import os
from typing import Any, Iterator, Sequence

from covmj.experiments.worker import Outcome, execute, init_worker


_THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS")


class PoolBackend:
    """A ``multiprocessing`` pool (spawn: no forked MuJoCo or numba state); nothing to start."""

    def __init__(self, workers: int) -> None:
        self.workers = workers
        self._pool: Any = None

    def __enter__(self) -> "PoolBackend":
        ctx = multiprocessing.get_context("spawn")
        # One run per core: BLAS/OpenMP/numba thread pools of K workers would otherwise oversubscribe the
        # cores (Ray sets OMP_NUM_THREADS=1 for the same reason). Spawned children copy os.environ when
        # started, so it is set only around the pool's start; a value the user set is kept.
        added = {k: "1" for k in _THREAD_VARS if k not in os.environ}
        os.environ.update(added)
        try:
            self._pool = ctx.Pool(self.workers, initializer=init_worker)
        finally:
            for k in added:
                del os.environ[k]
        return self

    def map(self, tasks: Sequence[dict[str, Any]]) -> Iterator[Outcome]:
        # chunksize 1: runs last seconds to minutes, and a finished run must reach the driver at once.
        yield from self._pool.imap_unordered(execute, tasks, chunksize=1)

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self._pool.close()
        else:
            self._pool.terminate()
        self._pool.join()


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


def backend(workers: int, ray: bool = False, address: str | None = None) -> PoolBackend | RayBackend:
    """Return the backend the command line asked for."""
    if workers < 1:
        raise ValueError(f"--workers: expected an integer >= 1, got {workers}")
    return RayBackend(workers, address) if ray else PoolBackend(workers)
