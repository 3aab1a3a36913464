"""docs/make_reproduction.py: the study's tasks, the physics dimension, the plan and the generated blocks."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def mr():
    spec = importlib.util.spec_from_file_location("make_reproduction", REPO / "docs" / "make_reproduction.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["make_reproduction"] = module  # its dataclasses look their module up
    spec.loader.exec_module(module)
    return module


def test_tasks_cover_every_column_once_and_physics_is_a_swept_key(mr) -> None:
    todo, skipped = mr.study_tasks(2, 5.0, {"mujoco"})
    assert len({t.id for t in todo}) == len(todo)  # shared settings run once
    assert {t.preset for t in todo} == {"covmj", "paper"}
    assert not any("physics.plant" in t.params for t in todo)  # MuJoCo runs keep their ids
    assert skipped and all("kinematic" in s for s in skipped)
    estimates = [mr.estimate(t) for t in todo]
    assert estimates == sorted(estimates, reverse=True)  # longest first
    kin = mr.expand(mr.STUDY[0], "paper", "kinematic", 1, 5.0) if mr.presets.plant_available("kinematic") else None
    if kin is not None:  # once the plant exists its runs carry physics.plant
        assert all(t.params["physics.plant"] == "kinematic" for t in kin)
    plan = mr.plan(todo, 2)
    assert plan.splitlines()[-1].startswith(f"{len(todo)} runs, about ")


def test_the_ledger_goes_first_and_every_block_is_replaced_in_place(mr) -> None:
    doc = "# Title\n\nhand text\n"
    once = mr.splice(doc, "ledger", "L1")
    assert once.startswith("# Title\n\n<!-- LEDGER: begin") and "hand text" in once
    twice = mr.splice(mr.splice(once, "results", "R1"), "ledger", "L2")
    assert "L1" not in twice and "L2" in twice and twice.index("L2") < twice.index("hand text") < twice.index("R1")
    assert mr.splice(twice, "results", "R2").count("GENERATED: begin") == 1
