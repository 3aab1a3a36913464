"""The one place the envs touch ``Simulation``: the few views of a run an env needs beyond its public API.

``Simulation`` itself gives the envs what drives them: ``hooks`` (``before_tick(sim)`` before sensing),
``step(preferred=...)`` (a team's preferred velocities replaced for one tick), ``place_agent(...)`` and
``last_record``. ``Driver`` adds, without a second loop:

| addition                         | what it does                                                          |
|----------------------------------|-----------------------------------------------------------------------|
| ``set_sensing_noise(level)``     | change the noise amplitude between ticks (and ORCA's noise margin)    |
| ``behaviour_of[team]``           | the team's behaviour object (its agents, its streams' entry lines)    |
| ``collisions()``                 | ``(total, by_kind)`` so far, every kind present (zeros included)       |
| ``collision_events(start)``      | the labelled collision events from the ``start``-th on                |
| ``top_speeds(team)``, ``mission_region`` | the team's speed limits; the mission space for tessellations |
| ``in_game()``                    | mask of the agents not parked outside the mission space               |
"""

from __future__ import annotations

import dataclasses
import math
from typing import Iterable

import numpy as np

from covmj.geometry import ConvexPolygon
from covmj.scenario import Scenario
from covmj.sim import Hook, Simulation


class Driver(Simulation):
    """A ``Simulation`` with the views the envs need (see the module docstring)."""

    def __init__(self, scenario: Scenario, seed: int | None = None, avoidance: bool | None = None,
                 duration: float | None = None, listeners: Iterable = (), hooks: Iterable[Hook] = ()) -> None:
        super().__init__(scenario, seed=seed, avoidance=avoidance, duration=duration, listeners=listeners,
                         hooks=hooks)
        self.behaviour_of = {b.name: b for b in self.behaviours}  # team name -> its behaviour
        inflation = scenario.sensing.noise if scenario.avoidance.inflate_by_noise else 0.0
        self._radii_without_noise = self.avoiders.parameters.radii - inflation

    def set_sensing_noise(self, level: float) -> None:
        """Use noise amplitude ``level`` (m) from the next tick on; ORCA's noise margin follows it."""
        if not (math.isfinite(level) and level >= 0):
            raise ValueError(f"level: expected a number >= 0, got {level!r}")
        s = self.scenario
        self.scenario = dataclasses.replace(s, sensing=dataclasses.replace(s.sensing, noise=float(level)))
        if s.avoidance.inflate_by_noise:
            parameters = self.avoiders.parameters.replaced(radii=self._radii_without_noise + level)
            self.avoiders = dataclasses.replace(self.avoiders, parameters=parameters)

    def collision_events(self, start: int = 0) -> list:
        """The labelled collisions (``covmj.control.taxonomy.LabelledEvent``) from the ``start``-th on."""
        return self.events[start:]

    def top_speeds(self, team: str) -> np.ndarray:
        """Speed limits (k,) m/s of the team's agents, as ORCA caps them."""
        return self.avoiders.parameters.max_speeds[self.behaviour_of[team].agents].copy()

    @property
    def mission_region(self) -> ConvexPolygon:
        """The mission space as a validated ``geometry.ConvexPolygon`` (for tessellations)."""
        return self.mission_space

    def in_game(self) -> np.ndarray:
        """Mask (n,) of the agents in the game: not parked far outside the mission space."""
        return ~self.parked

    def collisions(self) -> tuple[int, dict[str, int]]:
        """Collisions so far: the total and the count of every kind (all kinds, zeros included)."""
        return len(self.events), self.collision_counts()
