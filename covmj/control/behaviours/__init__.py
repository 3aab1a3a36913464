"""Behaviours: each team's preferred velocities, one object per team, and the registry of them.

Every behaviour derives from ``Behaviour`` (see ``base``): ``name``, ``agents`` (global indices), ``kind``,
``converged_at``, and ``preferred(tick) -> (k, 2)``, ``groups() -> list[str]`` (the group of each member
now: on-off members change group), ``cooperation(cooperates, groups)`` (edit the (n, n) cooperation
matrix in place), ``states()`` and ``metrics(run)``; its class says how it is checked and made from a
scenario. ``REGISTRY`` maps each kind (a scenario's ``behaviour = "..."``) to its class: the scenario
loader, the simulation and the recorder read it, so adding a behaviour means adding it here.
"""

from covmj.control.behaviours.base import Behaviour, PathFollower, RunSeries, Setup, TeamSpec, Tick
from covmj.control.behaviours.coverage import Coverage, CoverageBehaviour
from covmj.control.behaviours.crossing import Crossing, CrossingBehaviour
from covmj.control.behaviours.idle import IdleBehaviour
from covmj.control.behaviours.obstacles import Obstacles, ObstacleStream
from covmj.control.behaviours.recharging import Recharging, RechargingBehaviour
from covmj.control.behaviours.sweeping import PairSweepingBehaviour, Sweeping

REGISTRY: dict[str, type[Behaviour]] = {cls.kind: cls for cls in (
    CoverageBehaviour, RechargingBehaviour, PairSweepingBehaviour, CrossingBehaviour, ObstacleStream, IdleBehaviour)}

__all__ = ["REGISTRY", "Behaviour", "Coverage", "CoverageBehaviour", "Crossing", "CrossingBehaviour", "IdleBehaviour",
           "ObstacleStream", "Obstacles", "PairSweepingBehaviour", "PathFollower", "Recharging", "RechargingBehaviour",
           "RunSeries", "Setup", "Sweeping", "TeamSpec", "Tick"]
