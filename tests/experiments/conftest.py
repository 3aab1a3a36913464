"""Shared small sweeps: real MuJoCo runs, a few simulated seconds each."""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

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
