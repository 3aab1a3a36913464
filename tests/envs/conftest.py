"""What the env tests share: running code that renders in a fresh interpreter under EGL."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path
from typing import Callable

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def run_under_egl() -> Callable[[str], None]:
    """Run ``code`` with ``MUJOCO_GL=egl`` in a new process (MuJoCo reads it at its first import); skip the test
    where no EGL backend starts, fail with the child's stderr otherwise."""

    def run(code: str) -> None:
        env = {**os.environ, "PYTHONPATH": str(ROOT), "MUJOCO_GL": "egl"}
        done = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
        if done.returncode and any(s in done.stderr for s in ("EGL", "OpenGL", "mjr_makeContext", "GLFW")):
            pytest.skip(f"no EGL backend can start here: {done.stderr.strip().splitlines()[-1]}")
        assert done.returncode == 0, done.stderr

    return run
