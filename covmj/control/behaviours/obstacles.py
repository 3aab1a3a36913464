"""External dynamic obstacles (paper §4.4): discs crossing the mission space from bottom to top.

A pool of obstacle bodies waits, parked far outside the mission space. Every 1 / ``rate`` seconds
between ``start_time`` and ``stop_time`` one is teleported just below the bottom border, at a random
x, and drives straight up at ``speed``; past the top border it is parked again. Obstacles are
non-cooperative: they ignore everybody, and everybody avoids them fully (α = 1).
"""

from __future__ import annotations

import math

import numpy as np
from shapely.geometry import Polygon

from covmj.control.behaviours.base import Behaviour, Tick
from covmj.scenario import Obstacles


class ObstacleStream(Behaviour):
    kind = "obstacles"

    def __init__(self, name: str, agents: np.ndarray, radius: float, params: Obstacles, region: Polygon,
                 parking: np.ndarray) -> None:
        super().__init__(name, agents)
        self.radius = radius
        self.ob = params
        self.parking = np.asarray(parking, dtype=float)
        minx, miny, maxx, maxy = region.bounds
        self.x_range = (minx + params.edge_margin + radius, maxx - params.edge_margin - radius)
        self.entry_y = miny - 2.0 * radius
        self.exit_y = maxy + 2.0 * radius
        self.active = np.zeros(len(self.agents), dtype=bool)
        self.injected = 0
        self.next_time = params.start_time

    def groups(self) -> list[str]:
        return [f"{self.name}/{k}" for k in range(len(self.agents))]

    def cooperation(self, cooperates: np.ndarray, groups: list[str]) -> None:
        cooperates[self.agents, :] = False

    def _inject(self, tick: Tick) -> None:
        free = np.flatnonzero(~self.active)
        if len(free) == 0:  # the scenario check sizes the pool; this only guards a too-long stop_time
            raise RuntimeError(f"teams.{self.name}: obstacle pool exhausted at t = {tick.t:.2f} s")
        k = int(free[0])
        x = self._entry_x(tick)
        tick.teleport(int(self.agents[k]), x, self.entry_y, math.pi / 2, 0.0, self.ob.speed)
        self.active[k] = True
        self.injected += 1

    def _entry_x(self, tick: Tick) -> float:
        """A random entry x that keeps the new obstacle clear of those still near the entry line.

        Obstacles move in parallel at one speed, so ones that start apart never touch.
        """
        near = self.active & (tick.poses[self.agents, 1] < self.entry_y + 2.5 * self.radius)
        taken = tick.poses[self.agents[near], 0]
        for _ in range(1000):
            x = float(tick.rng.uniform(*self.x_range))
            if np.all(np.abs(taken - x) >= 2.5 * self.radius):
                return x
        raise RuntimeError(f"teams.{self.name}: no free entry position at t = {tick.t:.2f} s; "
                           "lower obstacles.rate or raise obstacles.speed")

    def preferred(self, tick: Tick) -> np.ndarray:
        if self.ob.rate > 0:
            while tick.t >= self.next_time - 1e-9 and self.next_time < self.ob.stop_time - 1e-9:
                self._inject(tick)
                self.next_time += 1.0 / self.ob.rate
        ys = tick.poses[self.agents, 1]
        for k in np.flatnonzero(self.active & (ys > self.exit_y)):
            px, py = self.parking[k]
            tick.teleport(int(self.agents[k]), px, py, 0.0, 0.0, 0.0)
            self.active[k] = False
        v = np.zeros((len(self.agents), 2))
        v[self.active, 1] = self.ob.speed
        return v

    def metrics(self) -> dict:
        return {"obstacles_injected": self.injected}


class IdleBehaviour(Behaviour):
    """Agents that stand still (and still avoid others: they cooperate)."""

    kind = "idle"

    def preferred(self, tick: Tick) -> np.ndarray:
        return np.zeros((len(self.agents), 2))
