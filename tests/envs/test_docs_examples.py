"""The examples of docs/envs.md run as written (slow: they run whole episodes)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

DOC = Path(__file__).resolve().parents[2] / "docs" / "envs.md"
EXAMPLES = [block for block in re.findall(r"```python\n(.*?)```", DOC.read_text(), re.S) if "print(" in block]


def test_every_env_has_an_example() -> None:
    assert len(EXAMPLES) == 6


@pytest.mark.slow
@pytest.mark.parametrize("code", EXAMPLES, ids=["perturbation-v1", "rehearsal", "perturbation-v0", "coverage",
                                            "pettingzoo", "dm_env"])
def test_example_runs(code: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)  # an example may write a run folder
    exec(compile(code, str(DOC), "exec"), {})
