"""covmj: multi-robot coverage with reciprocal collision avoidance on MuJoCo physics.

Main entry points::

    scenario = covmj.load_scenario("recharging")          # or a path to a .toml file
    result = covmj.run(scenario, seed=0, avoidance=True)  # -> covmj.recorder.Result
    result.summary["collisions"]["total"]

Importing covmj has no side effects: it never sets ``MUJOCO_GL``. For headless video set
``MUJOCO_GL=egl`` (or ``osmesa``) in your environment before mujoco is first imported. The physics
half (``run``, ``Simulation``, ``World``) is imported lazily, so the controller layer
(``covmj.control.coverage``, ``covmj.control.orca``, ...) can be used without loading MuJoCo.
"""

from __future__ import annotations

from typing import Any

from covmj.scenario import Scenario, ScenarioError, load_scenario
from covmj.specs import SPECS, ModelSpec, spec

__all__ = ["SPECS", "ModelSpec", "Result", "Scenario", "ScenarioError", "Simulation", "World", "load_scenario", "run",
           "spec"]
__version__ = "0.1.0"

_LAZY = {"run": "covmj.sim", "Simulation": "covmj.sim", "World": "covmj.physics.world", "Result": "covmj.recorder"}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'covmj' has no attribute {name!r}")


# Gymnasium ids covmj/Perturbation-v0 and covmj/Coverage-v0 (string entry points: MuJoCo is not imported here).
from covmj.envs import register_envs as _register_envs  # noqa: E402

_register_envs()
