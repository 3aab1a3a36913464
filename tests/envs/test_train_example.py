"""examples/train_perturber.py trains, evaluates and writes its results (smoke runs of a few hundred steps):
CMA-ES over a Lane or a Hopper policy (core dependencies only) and stable-baselines3 PPO (the ``rl`` extra)."""

from __future__ import annotations

import csv
import importlib.util
import json
import sys
from pathlib import Path

import pytest

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "train_perturber.py"
POLICIES = {"trained", "nothing", "random", "(i)", "(ii)", "(iii)", "(iv)", "(v)", "(vi)", "squeeze (scripted)"}


def run_example(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, *argv: str) -> dict:
    spec = importlib.util.spec_from_file_location("train_perturber", EXAMPLE)
    example = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, "train_perturber", example)  # its worker functions go to processes by name
    spec.loader.exec_module(example)
    assert example.main(["--smoke", "--quiet", "--out", str(tmp_path), *argv]) == 0
    verdict = json.loads((tmp_path / "verdict.json").read_text())
    assert verdict["env_steps"] >= 256
    with open(tmp_path / "learning.csv") as f:
        rows = list(csv.DictReader(f))
    assert {"coverage_ratio", "collisions", "clearance"} <= set(rows[0])
    assert sum(int(r["env_steps"]) > 0 for r in rows) == len(rows)
    with open(tmp_path / "evaluation.csv") as f:
        assert {r["policy"] for r in csv.DictReader(f)} == POLICIES | ({"rehearsal"} if "--rehearse" in argv else set())
    assert "paired" in (tmp_path / "comparison.md").read_text() and (tmp_path / "learning.png").is_file()
    return verdict


def test_cmaes_smoke(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    verdict = run_example(tmp_path, monkeypatch, "--objective", "collision")
    assert verdict["algo"] == "cmaes" and verdict["objective"] == "collision" and verdict["generations"] >= 2
    theta = json.loads((tmp_path / "policy.json").read_text())
    assert theta == verdict["theta"] and theta.pop("family") == "lane"
    assert set(theta) == {"border", "height", "speed", "offset", "size", "enter", "late"}
    assert any(v != 0 for v in theta.values())  # the search moved from zeros


def test_cmaes_smoke_of_the_hopper_family(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    verdict = run_example(tmp_path, monkeypatch, "--objective", "coverage", "--family", "hopper")
    theta = json.loads((tmp_path / "policy.json").read_text())
    assert verdict["family"] == theta.pop("family") == "hopper"
    assert set(theta) == {"accept", "settle", "burst", "rate", "large", "latest"}
    assert any(v != 0 for v in theta.values())


def test_ppo_smoke(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    pytest.importorskip("stable_baselines3", reason="examples/train_perturber.py --algo ppo needs stable-baselines3: "
                        "pip install 'covmj[rl]'")
    verdict = run_example(tmp_path, monkeypatch, "--algo", "ppo")
    assert verdict["algo"] == "ppo" and verdict["objective"] == "coverage"
    assert (tmp_path / "model.zip").is_file()


def test_cmaes_smoke_with_the_rehearsing_perturber(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    run_example(tmp_path, monkeypatch, "--objective", "coverage", "--rehearse", "1")
    with open(tmp_path / "evaluation.csv") as f:
        mine = [r for r in csv.DictReader(f) if r["policy"] == "rehearsal"]
    names = {"nothing", "trained"} | {f"({c}) #{k}" for k, c in enumerate(("iii", "iv", "v", "vi"), start=1)}
    assert len(mine) == 1 and mine[0]["played"] in names  # the trained policy, one draw of (iii)-(vi), or nothing
    text = (tmp_path / "comparison.md").read_text()
    assert "differences are rehearsal - policy" in text and "the rehearsal played:" in text


def test_the_trained_hopper_plays_in_each_evaluation_env(monkeypatch: pytest.MonkeyPatch) -> None:
    """A Hopper asks its env's task where an entry fits: the example makes the trained one again for each env it
    plays in (it was made with a training env that never ran an episode)."""
    import gymnasium

    from covmj.envs.baselines import Hopper

    spec = importlib.util.spec_from_file_location("train_perturber", EXAMPLE)
    example = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(example)
    kwargs = {"physics": "kinematic", "objective": "coverage", "episode_seconds": 6.0, "perturb_seconds": 6.0,
              "max_episode_steps": -1}
    shaking = Hopper(gymnasium.make(example.ENV_ID, **kwargs), (-3, 0, 0, 40, 0, 0))  # shakes at once, every step
    monkeypatch.setattr(example, "_TRAINED", shaking)
    rows = {r["policy"]: r for r in example._evaluate((kwargs, 0))}
    assert rows["trained"]["final_ratio"] != rows["nothing"]["final_ratio"]
