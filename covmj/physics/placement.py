"""Start placement: one ``AgentConfig`` per agent of a scenario, explicit poses first, then seeded random starts.

Obstacle pools start parked ``PARK_DISTANCE`` outside the mission space. Random starts are drawn
uniformly in each team's start region (shrunk by the footprint) until they clear every placed disc by
1 cm; a team that cannot be placed is a ``StartPlacementError`` naming its start region. The same
scenario and seed give the same placement, so a run and its re-render compose the same world.
"""

from __future__ import annotations

import math

import numpy as np
from shapely.geometry import Point, Polygon

from covmj.physics.world import AgentConfig
from covmj.scenario import Scenario, Team, agent_radius

__all__ = ["PARK_DISTANCE", "StartPlacementError", "place_agents"]

PARK_DISTANCE = 50.0  # m outside the mission space where obstacle pools wait (beyond any neighbor_dist)


class StartPlacementError(ValueError):
    """Random start positions could not be found without overlaps."""


def place_agents(scenario: Scenario, rng: np.random.Generator) -> list[AgentConfig]:
    """Return one ``AgentConfig`` per agent: explicit poses first, then non-overlapping random starts."""
    region = scenario.region
    minx, miny, _, _ = region.bounds
    placed = _Placed()  # x, y, r of agents inside the mission space
    configs: dict[tuple[int, int], AgentConfig] = {}
    for k, team in enumerate(scenario.teams):
        if team.start_poses is not None:
            r = agent_radius(team)
            for m, (x, y, yaw) in enumerate(team.start_poses):
                configs[(k, m)] = _config(team, m, x, y, yaw)
                placed.append((x, y, r))
    parked = 0
    for k, team in enumerate(scenario.teams):
        r = agent_radius(team)
        if team.behaviour == "obstacles":
            for m in range(team.count):
                x, y = minx - PARK_DISTANCE - 4 * r * parked, miny - PARK_DISTANCE
                configs[(k, m)] = _config(team, m, x, y, 0.0, parked=True)
                parked += 1
            continue
        if team.start_region is None:
            continue
        area = _shrink(team.start_region, r)
        bx0, by0, bx1, by1 = area.bounds
        for m in range(team.count):
            for _ in range(20000):
                x, y = rng.uniform(bx0, bx1), rng.uniform(by0, by1)
                if area.contains(Point(x, y)) and placed.clear(x, y, r):
                    break
            else:
                raise StartPlacementError(
                    f"{scenario.path or scenario.name}: teams.{team.name}.start_region: no room for "
                    f"{team.count} agents of radius {r:g} m without overlaps")
            yaw = team.start_yaw if team.start_yaw is not None else float(rng.uniform(-math.pi, math.pi))
            configs[(k, m)] = _config(team, m, x, y, yaw)
            placed.append((x, y, r))
    return [configs[(k, m)] for k, team in enumerate(scenario.teams) for m in range(team.count)]


class _Placed:
    """Discs placed so far, in a grid of cells, so a new start checks only the discs near it.

    The test is the one of a scan over all discs, ``hypot(x - px, y - py) >= r + pr + 0.01`` for each, so the
    draws and starts are the same; looking in the cells within r + r_max + 0.01 finds every disc it can fail on.
    """

    _CELL = 0.5  # m

    def __init__(self) -> None:
        self._cells: dict[tuple[int, int], list[tuple[float, float, float]]] = {}
        self._r_max = 0.0

    def append(self, disc: tuple[float, float, float]) -> None:
        x, y, r = disc
        self._cells.setdefault((math.floor(x / self._CELL), math.floor(y / self._CELL)), []).append(disc)
        self._r_max = max(self._r_max, r)

    def clear(self, x: float, y: float, r: float) -> bool:
        reach = r + self._r_max + 0.01
        c = self._CELL
        for cx in range(math.floor((x - reach) / c), math.floor((x + reach) / c) + 1):
            for cy in range(math.floor((y - reach) / c), math.floor((y + reach) / c) + 1):
                for px, py, pr in self._cells.get((cx, cy), ()):
                    if not math.hypot(x - px, y - py) >= r + pr + 0.01:
                        return False
        return True


def _shrink(vertices: tuple, r: float) -> Polygon:
    """The region where the centre of a disc of radius r keeps the disc inside ``vertices``."""
    poly = Polygon(vertices).buffer(-r)
    return poly if not poly.is_empty else Polygon(vertices)


def _config(team: Team, m: int, x: float, y: float, yaw: float, parked: bool = False) -> AgentConfig:
    return AgentConfig(model=team.model, x=float(x), y=float(y), yaw=float(yaw), name=f"{team.name}_{m}",
                       team=team.name, radius=team.radius, parked=parked, fidelity=team.fidelity)
