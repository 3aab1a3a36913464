"""Behaviours: each team's preferred velocities, one object per team, and the registry of them.

Every behaviour derives from ``Behaviour`` (see ``base``): ``name``, ``agents`` (global indices), ``kind``,
``converged_at``, and ``preferred(tick) -> (k, 2)``, ``groups() -> list[str]`` (the group of each member
now: on-off members change group), ``cooperation(cooperates, groups)`` (edit the (n, n) cooperation
matrix in place), ``states()``, ``drawn()`` and ``metrics(run)``; its class says how it is checked and made
from a scenario. Defining the class registers it: ``REGISTRY`` maps each kind (a scenario's
``behaviour = "..."``) to its class, and every module of this package is imported here, so a new behaviour
is one class in one new file. The scenario loader, the simulation and the recorder read the registry.
"""

import importlib
import pkgutil

from covmj.control.behaviours.base import REGISTRY, Behaviour, PathFollower, RunSeries, Setup, TeamSpec, Tick

for _module in pkgutil.iter_modules(__path__):  # each file's classes register themselves
    importlib.import_module(f"{__name__}.{_module.name}")

from covmj.control.behaviours.coverage import Coverage, CoverageBehaviour  # noqa: E402 (the public names)
from covmj.control.behaviours.crossing import Crossing, CrossingBehaviour  # noqa: E402
from covmj.control.behaviours.idle import IdleBehaviour  # noqa: E402
from covmj.control.behaviours.obstacles import Obstacles, ObstacleStream  # noqa: E402
from covmj.control.behaviours.recharging import Recharging, RechargingBehaviour  # noqa: E402
from covmj.control.behaviours.sweeping import PairSweepingBehaviour, Sweeping  # noqa: E402

__all__ = ["REGISTRY", "Behaviour", "Coverage", "CoverageBehaviour", "Crossing", "CrossingBehaviour", "IdleBehaviour",
           "ObstacleStream", "Obstacles", "PairSweepingBehaviour", "PathFollower", "Recharging", "RechargingBehaviour",
           "RunSeries", "Setup", "Sweeping", "TeamSpec", "Tick"]
