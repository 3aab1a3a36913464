"""A short perturbation scenario and an in-process backend: the search's logic on real runs, in seconds."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any, Iterator, Sequence

import pytest

from covmj.paths import scenarios_dir

REPO = Path(__file__).resolve().parents[2]


class InlineBackend:
    """The backends' interface, running each task in this process (``worker.execute``, as a pool worker does).

    ``stop_after``: raise ``KeyboardInterrupt`` once that many runs were handed back (an interrupt mid-search).
    """

    def __init__(self, stop_after: int | None = None, fail: set[str] = frozenset()) -> None:
        self.workers, self.stop_after, self.fail, self.ran = 1, stop_after, set(fail), 0

    def fit(self, tasks: int) -> None:
        pass

    def __enter__(self) -> "InlineBackend":
        return self

    def __exit__(self, *exc: Any) -> None:
        pass

    def map(self, tasks: Sequence[dict[str, Any]]) -> Iterator[Any]:
        from covmj.experiments.worker import Outcome, execute

        for task in tasks:
            if self.stop_after is not None and self.ran >= self.stop_after:
                raise KeyboardInterrupt()
            self.ran += 1
            if task["id"] in self.fail:
                yield Outcome(task, error="WorkerLost: the worker (pid 1) was killed by SIGKILL while running this task")
            else:
                yield execute(task)


@pytest.fixture(scope="session")
def short_scenario(tmp_path_factory) -> Path:
    """perturbation.toml in 6 s, obstacles entering in the first 4 s (base: 2 small ones; case vi: 4 large ones);
    a kinematic run takes about 0.1 s."""
    text = (scenarios_dir() / "perturbation.toml").read_text()
    text = re.sub(r"^duration = 40.0$", "duration = 6.0", text, flags=re.M)
    text = re.sub(r"^stop_time = 20.0$", "stop_time = 4.0", text, flags=re.M)
    text = re.sub(r'^name = "perturbation"$', 'name = "short"', text, flags=re.M)
    path = tmp_path_factory.mktemp("scenario") / "short.toml"
    path.write_text(text)
    return path
