"""Behaviours: each team's preferred velocities, one object per team.

Every behaviour derives from ``Behaviour``: ``name``, ``agents`` (global indices), ``kind``, ``converged_at``, and
``preferred(tick) -> (k, 2)``, ``groups() -> list[str]`` (the group of each member now: on-off members
change group), ``cooperation(cooperates, groups)`` (edit the (n, n) cooperation matrix in place) and
``metrics() -> dict``.
"""

from covmj.control.behaviours.base import Behaviour, PathFollower, Tick
from covmj.control.behaviours.coverage import CoverageBehaviour
from covmj.control.behaviours.crossing import CrossingBehaviour
from covmj.control.behaviours.obstacles import IdleBehaviour, ObstacleStream
from covmj.control.behaviours.recharging import RechargingBehaviour
from covmj.control.behaviours.sweeping import PairSweepingBehaviour

__all__ = ["Behaviour", "CoverageBehaviour", "CrossingBehaviour", "IdleBehaviour", "ObstacleStream", "PairSweepingBehaviour",
           "PathFollower", "RechargingBehaviour", "Tick"]
