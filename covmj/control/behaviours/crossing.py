"""Pushing through a crowd (paper §4.2): robots cross the space along the Voronoi graph of a team.

The crossing robots wait until ``crossing.start_time`` (or until the roadmap team's coverage has
converged), then plan once on the Voronoi graph of that team's cells — a maximum-clearance roadmap —
from where they stand to their goal, and follow it, running ORCA like everybody else.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np
from shapely.geometry import Point, Polygon

from covmj.control import coverage, roadmap
from covmj.control.behaviours.base import Behaviour, Checks, PathFollower, RunSeries, Setup, TeamSpec, Tick
from covmj.control.behaviours.coverage import CoverageBehaviour
from covmj.control.behaviours.view import View, padded
from covmj.geometry import convex_polygon


GREY = (95, 95, 100)  # the paper's grey Pioneers (Fig. 4 left)
_STATE_COLOURS = {"crossing": GREY, "waiting": (170, 170, 175), "arrived": (40, 40, 45)}


@dataclass(frozen=True)
class Crossing:
    """The scenario's ``[crossing]`` table."""

    roadmap_team: str = ""  # team whose Voronoi graph is the roadmap
    start_time: float | None = None  # s; None = when roadmap_team's coverage converges
    latest_start: float | None = None  # s; with start_time None: start then even if not converged
    goals: tuple[tuple[float, float], ...] = ()  # one per crossing robot (m)
    speed: float = 0.5  # m/s along the roadmap
    goal_tolerance: float = 0.15  # m
    waypoint_tolerance: float = 0.15  # m
    replan_period: float = 1.0  # s between replanning on the current Voronoi graph


class CrossingBehaviour(Behaviour):
    """Crossing robots cooperate with everybody (α = 0.5 for all, paper §4.2)."""

    kind = "crossing"
    section, config = "crossing", Crossing
    state = "crossing"

    @classmethod
    def requires(cls, config: Crossing) -> tuple[str, ...]:
        return (config.roadmap_team,)

    @classmethod
    def check(cls, config: Crossing, teams: Sequence[TeamSpec], region: Polygon, checks: Checks) -> None:
        roadmap_team = [t for t in teams if t.name == config.roadmap_team]
        checks.require(bool(roadmap_team) and roadmap_team[0].covers, "crossing.roadmap_team",
                       f"expected the name of a coverage team, got {config.roadmap_team!r}")
        count = sum(t.count for t in cls.own(teams))
        checks.require(len(config.goals) == count, "crossing.goals",
                       f"expected {count} goals (one per crossing robot), got {len(config.goals)}")
        for m, (x, y) in enumerate(config.goals):
            checks.require(region.contains(Point(x, y)), f"crossing.goals[{m}]",
                           f"goal ({x:g}, {y:g}) is not inside the mission space")
        checks.speed(config.speed, "crossing.speed")
        for name in ("goal_tolerance", "waypoint_tolerance"):
            checks.length(getattr(config, name), f"crossing.{name}")
        checks.duration(config.replan_period, "crossing.replan_period", zero=False)
        for name in ("start_time", "latest_start"):
            if getattr(config, name) is not None:
                checks.duration(getattr(config, name), f"crossing.{name}")

    @classmethod
    def view(cls, config: Crossing, count: int) -> View:
        return View(colours=_STATE_COLOURS, members=(GREY,) * count)

    @classmethod
    def build(cls, setup: Setup) -> "CrossingBehaviour":
        roadmap_team = setup.teams[setup.config.roadmap_team]
        # Plan paths that clear the roadmap team by one of their bodies plus the robot's own.
        clearance = setup.radii[setup.agents] + setup.radii[roadmap_team.agents].max()
        return cls(setup.name, setup.agents, setup.config, roadmap_team, clearance, setup.radii[setup.agents])

    def __init__(self, name: str, agents: np.ndarray, crossing: Crossing, roadmap_team: CoverageBehaviour,
                 clearance: np.ndarray, radii: np.ndarray) -> None:
        super().__init__(name, agents)
        self.clearance = np.asarray(clearance, dtype=float)  # wanted path clearance from the generators, per robot
        self.radii = np.asarray(radii, dtype=float)
        self.path_clearance: list[float] = []
        self.crossing = crossing
        self.roadmap_team = roadmap_team
        self.goals = np.array(crossing.goals, dtype=float)
        self.followers: list[PathFollower] | None = None
        self.started_at: float | None = None
        self._next_plan = 0.0
        self.paths: list[np.ndarray] = []
        self._drawn_paths = np.zeros((0, 0, 2))  # self.paths NaN-padded, for drawn()
        self.reached = np.zeros(len(self.agents), dtype=bool)
        self.reached_at: list[float | None] = [None] * len(self.agents)

    def _ready(self, t: float) -> bool:
        if self.crossing.start_time is not None:
            return t >= self.crossing.start_time - 1e-9
        if self.crossing.latest_start is not None and t >= self.crossing.latest_start - 1e-9:
            return True  # a crowd kept from converging by the robots themselves must not stall the crossing
        return self.roadmap_team.converged_at is not None

    def preferred(self, tick: Tick) -> np.ndarray:
        estimates = tick.estimates[self.agents]
        v = np.zeros((len(self.agents), 2))
        if self.followers is None and not self._ready(tick.t):
            return v
        if self.followers is None or tick.t >= self._next_plan - 1e-9:
            self._replan(tick, estimates)
        for k, follower in enumerate(self.followers):
            if not self.reached[k] and np.hypot(*(self.goals[k] - estimates[k])) < self.crossing.goal_tolerance:
                self.reached[k], self.reached_at[k] = True, tick.t
            v[k] = 0.0 if self.reached[k] else follower.velocity(estimates[k])
        return v

    def _replan(self, tick: Tick, estimates: np.ndarray) -> None:
        """Plan every robot's path from where it is on the roadmap team's current Voronoi graph.

        The crowd gives way and closes up again, so the graph moves: replanning every
        ``crossing.replan_period`` keeps the robots on the current maximum-clearance roadmap (keeping
        an old path, even with hysteresis, made them wait longer behind people who had moved into it).
        """
        generators = self.roadmap_team.generator_positions(tick.estimates)
        graph = roadmap.voronoi_graph(generators, tick.region)
        self.paths = [self._inside(plan_path(graph, estimates[k], self.goals[k], self.clearance[k]),
                                   tick.region, self.radii[k]) for k in range(len(self.agents))]
        if self.followers is None:
            self.started_at = tick.t
            self.path_clearance = [round(roadmap.polyline_clearance(p, generators), 4) for p in self.paths]
        self.followers = [PathFollower(p, self.crossing.speed, self.crossing.waypoint_tolerance, dt=tick.dt) for p in self.paths]
        self._drawn_paths = padded(self.paths)
        self._next_plan = tick.t + self.crossing.replan_period

    @staticmethod
    def _inside(path: np.ndarray, region, radius: float) -> np.ndarray:
        """Move waypoints on or near the border (the roadmap includes border edges) to where the robot fits."""
        inner = region.polygon.buffer(-radius)
        if inner.is_empty:
            return path
        inner_region = convex_polygon(inner, "crossing region")
        return inner_region.clamp(path)

    def states(self) -> list[str]:
        if self.followers is None:
            return ["waiting"] * len(self.agents)
        return ["arrived" if reached else "crossing" for reached in self.reached]

    def drawn(self) -> dict[str, np.ndarray]:
        # The paths being followed, of the robots still on their way.
        if self.followers is None:
            return {}
        going = ~self.reached
        return {"paths": self._drawn_paths[going], "path_agents": self.agents[going]}

    def metrics(self, run: RunSeries) -> dict:
        return {"reached_goal": self.reached.tolist(), "reached_at": self.reached_at,
                "crossing_started_at": self.started_at, "path_clearance_m": self.path_clearance}


def plan_path(graph: roadmap.Graph, start: np.ndarray, goal: np.ndarray, clearance: float) -> np.ndarray:
    """The shortest roadmap path keeping ``clearance`` from the generators, relaxed (halved) while none exists.

    Raises ``ValueError`` (``roadmap.shortest_path``'s) when start and goal are not connected at all.
    """
    while clearance > 1e-3:
        try:
            return roadmap.shortest_path(graph, start, goal, min_clearance=clearance)
        except ValueError:
            clearance /= 2
    return roadmap.shortest_path(graph, start, goal)
