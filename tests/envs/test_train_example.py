"""examples/train_perturber.py trains, evaluates and writes its results (a smoke run of a few hundred steps)."""

from __future__ import annotations

import csv
import importlib.util
import json
import sys
from pathlib import Path

import pytest

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "train_perturber.py"


def test_train_perturber_smoke(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    pytest.importorskip("stable_baselines3", reason="examples/train_perturber.py needs stable-baselines3: "
                        "pip install 'covmj[rl]'")
    spec = importlib.util.spec_from_file_location("train_perturber", EXAMPLE)
    example = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, "train_perturber", example)  # its worker functions go to processes by name
    spec.loader.exec_module(example)
    assert example.main(["--smoke", "--quiet", "--out", str(tmp_path)]) == 0
    verdict = json.loads((tmp_path / "verdict.json").read_text())
    assert verdict["env_steps"] >= 256 and verdict["objective"] == "coverage"
    with open(tmp_path / "learning.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) >= 256 // 8 - 2 and {"coverage_ratio", "collisions", "clearance"} <= set(rows[0])
    with open(tmp_path / "evaluation.csv") as f:
        policies = {r["policy"] for r in csv.DictReader(f)}
    assert policies == {"trained", "nothing", "random", "(i)", "(ii)", "(iii)", "(iv)", "(v)", "(vi)",
                        "squeeze (scripted)"}
    assert "paired" in (tmp_path / "comparison.md").read_text()
    assert (tmp_path / "model.zip").is_file() and (tmp_path / "learning.png").is_file()
