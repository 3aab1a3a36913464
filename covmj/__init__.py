"""covmj: multi-robot coverage with reciprocal collision avoidance on MuJoCo physics.

Main entry points::

    scenario = covmj.load_scenario("recharging")          # or a path to a .toml file
    result = covmj.run(scenario, seed=0, avoidance=True)  # -> covmj.recorder.Result
    result.summary["collisions"]["total"]

Importing covmj has no side effects: it never sets ``MUJOCO_GL``. A video with ``MUJOCO_GL`` unset on a
machine without a display renders through EGL (what ``MUJOCO_GL=egl`` picks); elsewhere set ``MUJOCO_GL``
(``egl``, ``osmesa``, ``glfw``) in your environment before mujoco is first imported. The physics
half (``run``, ``Simulation``, ``World``) is imported lazily, so the controller layer
(``covmj.control.coverage``, ``covmj.control.orca``, ...) can be used without loading MuJoCo.
"""

from __future__ import annotations

import os
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # imported lazily below: ``import covmj`` (and the command line's start) stays light
    from covmj.recorder import Result
    from covmj.specs import SPECS, ModelSpec, spec
    from covmj.scenario import Scenario, ScenarioError, load_scenario
    from covmj.sim import Simulation
    from covmj.physics.world import World

__all__ = ["SPECS", "ModelSpec", "Result", "Scenario", "ScenarioError", "Simulation", "World", "load_scenario", "run",
           "spec"]
__version__ = "0.1.0"

_LAZY = {"SPECS": "covmj.specs", "ModelSpec": "covmj.specs", "spec": "covmj.specs", "Simulation": "covmj.sim", "World": "covmj.physics.world", "Result": "covmj.recorder",
         "Scenario": "covmj.scenario", "ScenarioError": "covmj.scenario", "load_scenario": "covmj.scenario"}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'covmj' has no attribute {name!r}")


def run(scenario: "Scenario | str | os.PathLike[str]", seed: int | None = None, avoidance: bool | None = None,
        duration: float | None = None, **options: Any) -> "Result":
    """Run ``scenario`` (a ``Scenario``, or a scenario file or bundled name to load) headless; return its ``Result``.

    ``seed``: an integer in [0, 2**63) (None: the file's); ``avoidance``: True, False or None (the file's);
    ``duration``: simulated seconds, a whole number of control periods (None: the file's). The other
    options are ``covmj.sim.run``'s (``progress``, ``listeners``, ``hooks``).
    """
    from covmj.scenario import Scenario, load_scenario
    from covmj.sim import run as run_simulation

    if isinstance(scenario, (str, os.PathLike)):
        scenario = load_scenario(scenario)
    if not isinstance(scenario, Scenario):
        raise ValueError(f"scenario: expected a Scenario (covmj.load_scenario(...)) or a scenario file or name, got "
                         f"{type(scenario).__name__}")
    return run_simulation(scenario, seed, avoidance, duration, **options)


# Gymnasium ids covmj/Perturbation-v0 and covmj/Coverage-v0 (string entry points: MuJoCo is not imported here).
# Registered now if gymnasium is loaded, else the moment it is: importing gymnasium costs ~0.15 s, which the
# command line (which needs no env) must not pay before its signal handlers are in place.
class _RegisterOnGymnasium:
    """A ``sys.meta_path`` finder that registers covmj's ids right after gymnasium is first imported."""

    def find_spec(self, name: str, path: Any, target: Any = None) -> Any:
        if name != "gymnasium":
            return None
        import importlib.util
        import sys

        sys.meta_path.remove(self)
        found = importlib.util.find_spec(name)
        if found is not None and found.loader is not None and hasattr(found.loader, "exec_module"):
            load = found.loader.exec_module

            def exec_module(module: Any) -> None:
                load(module)
                from covmj.envs import register_envs

                register_envs()

            found.loader.exec_module = exec_module  # this spec's own loader: nothing shared is changed
        return found


def _register_envs() -> None:
    import sys

    if "gymnasium" in sys.modules:
        from covmj.envs import register_envs

        register_envs()
    elif not any(isinstance(f, _RegisterOnGymnasium) for f in sys.meta_path):
        sys.meta_path.insert(0, _RegisterOnGymnasium())


_register_envs()
