"""The one place the envs touch ``Simulation``: a ``Driver`` with hooks, preferred-velocity overrides,
``place_agent`` and ``last_record``.

Until ``covmj.sim.Simulation`` offers these itself, ``Driver`` adds them in the smallest way on top of
today's ``Simulation`` (no second loop: ``step`` is ``Simulation.step``). Every env in ``covmj.envs``
drives a ``Driver``; nothing else in the package imports ``covmj.sim``.

| addition                         | what it does                                                          |
|----------------------------------|-----------------------------------------------------------------------|
| ``hooks``                        | objects with ``before_tick(sim)``, called at the start of ``step``     |
| ``step(preferred)``              | ``{team: (k, 2) array}`` replaces that team's behaviour output       |
| ``place_agent(i, x, y, yaw, vx, vy)`` | teleport an agent; updates which agents are parked             |
| ``last_record``                  | the last tick's recorded row (``t``, ``poses``, ``cost``, ``bound``…) |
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
from typing import Any, Iterable, Mapping, Protocol

import numpy as np

from covmj.scenario import Scenario
from covmj.sim import Simulation


class Hook(Protocol):
    def before_tick(self, sim: "Driver") -> None: ...


class Driver(Simulation):
    """A ``Simulation`` with the hooks the envs need (see the module docstring)."""

    def __init__(self, scenario: Scenario, seed: int | None = None, avoidance: bool | None = None,
                 duration: float | None = None, listeners: Iterable = (), hooks: Iterable[Hook] = ()) -> None:
        super().__init__(scenario, seed=seed, avoidance=avoidance, duration=duration, listeners=listeners)
        self.hooks = list(hooks)
        self.last_record: dict[str, Any] | None = None
        self._override: Mapping[str, np.ndarray] | None = None
        self.behaviour_of = {b.name: b for b in self.behaviours}  # team name -> its behaviour
        for b in self.behaviours:
            b.preferred = self._replacing(b)  # instance attribute: shadows the class method for this run only
        inflation = scenario.sensing.noise if scenario.avoidance.inflate_by_noise else 0.0
        self._radii_without_noise = self.avoiders.radii - inflation

    def _replacing(self, behaviour):
        own = behaviour.preferred

        def preferred(tick):
            v = own(tick)  # always run: the behaviour's state (clocks, batteries, paths) advances
            if self._override is not None and behaviour.name in self._override:
                return self._override[behaviour.name]
            return v
        return preferred

    def step(self, preferred: Mapping[str, np.ndarray] | None = None) -> None:
        """Advance one control period; ``preferred`` replaces those teams' preferred velocities."""
        if preferred:
            for name, v in preferred.items():
                if name not in self.behaviour_of:
                    raise ValueError(f"preferred: unknown team {name!r} (teams: {', '.join(self.behaviour_of)})")
                k = len(self.behaviour_of[name].agents)
                if np.shape(v) != (k, 2):
                    raise ValueError(f"preferred[{name!r}]: expected shape ({k}, 2), got {np.shape(v)}")
        for hook in self.hooks:
            hook.before_tick(self)
        self._override = preferred or None
        try:
            super().step()
        finally:
            self._override = None
        rows = self.recorder.rows
        self.last_record = {key: rows[key][-1] for key in rows}

    def place_agent(self, i: int, x: float, y: float, yaw: float, vx: float, vy: float) -> None:
        """Teleport agent ``i`` (m, m, rad, m/s, m/s); it is parked when far outside the mission space."""
        self._teleport(i, x, y, yaw, vx, vy)

    def set_sensing_noise(self, level: float) -> None:
        """Use noise amplitude ``level`` (m) from the next tick on; ORCA's noise margin follows it."""
        if not (math.isfinite(level) and level >= 0):
            raise ValueError(f"level: expected a number >= 0, got {level!r}")
        s = self.scenario
        self.scenario = dataclasses.replace(s, sensing=dataclasses.replace(s.sensing, noise=float(level)))
        if s.avoidance.inflate_by_noise:
            self.avoiders.radii = self._radii_without_noise + level

    def collision_events(self, start: int = 0) -> list:
        """The labelled collisions (``covmj.recorder.LabelledEvent``) from the ``start``-th on."""
        return self.events[start:]

    def top_speeds(self, team: str) -> np.ndarray:
        """Speed limits (k,) m/s of the team's agents, as ORCA caps them."""
        return self.avoiders.max_speeds[self.behaviour_of[team].agents].copy()

    @property
    def mission_region(self):
        """The mission space as a validated ``covmj.control.coverage.ConvexRegion`` (for tessellations)."""
        return self.cells_region

    def in_game(self) -> np.ndarray:
        """Mask (n,) of the agents in the game: not parked far outside the mission space."""
        return ~self.parked

    def collisions(self) -> tuple[int, dict[str, int]]:
        """Collisions so far: the total and the count of every kind (all kinds, zeros included)."""
        by_kind = self.counter.by_kind()
        return len(self.events), by_kind
