"""The simulation loop: one scenario, one seed, tick by tick.

``Simulation`` owns the world and every layer above it; ``step()`` advances one control period
(sense -> behaviours -> responsibilities -> ORCA -> tracking plan -> physics substeps with torque
control and collision counting -> recording). ``run()`` drives it to the end and returns a
``Result``. A sweep, a Gymnasium env and a renderer all drive the same ``Simulation``: listeners
given to ``Simulation(listeners=...)`` are called after every control tick with the simulation.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Callable, Iterable

import numpy as np
from shapely.geometry import Point, Polygon

from covmj.control import coverage, nonholonomic, orca, sensing, taxonomy
from covmj.geometry import ConvexPolygon
from covmj.control.behaviours import (CoverageBehaviour, CrossingBehaviour, IdleBehaviour, ObstacleStream,
                              PairSweepingBehaviour, RechargingBehaviour, Tick)
from covmj.physics.collisions import CollisionCounter, CollisionEvent
from covmj.recorder import LabelledEvent, Recorder, Result
from covmj.scenario import Scenario, Team, agent_radius
from covmj.specs import SPECS
from covmj.physics.actuation import Tracker
from covmj.physics.world import WALL, AgentConfig, World

Listener = Callable[["Simulation"], None]

_PARK_DISTANCE = 50.0  # m outside the mission space where obstacle pools wait (beyond any neighbor_dist)
_COVERAGE_KINDS = ("coverage", "recharging", "pair_sweeping")


class StartPlacementError(ValueError):
    """Random start positions could not be found without overlaps."""


def place_agents(scenario: Scenario, rng: np.random.Generator) -> list[AgentConfig]:
    """Return one ``AgentConfig`` per agent: explicit poses first, then non-overlapping random starts."""
    region = scenario.region
    minx, miny, _, _ = region.bounds
    placed: list[tuple[float, float, float]] = []  # x, y, r of agents inside the mission space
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
                x, y = minx - _PARK_DISTANCE - 4 * r * parked, miny - _PARK_DISTANCE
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
                if area.contains(Point(x, y)) and all(math.hypot(x - px, y - py) >= r + pr + 0.01
                                                      for px, py, pr in placed):
                    break
            else:
                raise StartPlacementError(
                    f"{scenario.path or scenario.name}: teams.{team.name}.start_region: no room for "
                    f"{team.count} agents of radius {r:g} m without overlaps")
            yaw = team.start_yaw if team.start_yaw is not None else float(rng.uniform(-math.pi, math.pi))
            configs[(k, m)] = _config(team, m, x, y, yaw)
            placed.append((x, y, r))
    return [configs[(k, m)] for k, team in enumerate(scenario.teams) for m in range(team.count)]


def _shrink(vertices: tuple, r: float) -> Polygon:
    """The region where the centre of a disc of radius r keeps the disc inside ``vertices``."""
    poly = Polygon(vertices).buffer(-r)
    return poly if not poly.is_empty else Polygon(vertices)


def _team_speed(team: Team) -> float:
    """Speed limit (m/s) of the team's agents: its own ``max_speed`` or its model's."""
    return team.max_speed if team.max_speed is not None else SPECS[team.model].max_speed


def _config(team: Team, m: int, x: float, y: float, yaw: float, parked: bool = False) -> AgentConfig:
    return AgentConfig(model=team.model, x=float(x), y=float(y), yaw=float(yaw), name=f"{team.name}_{m}",
                       team=team.name, radius=team.radius, parked=parked)


@dataclass(frozen=True)
class _AvoidanceSetup:
    """What ORCA needs for the whole run, built once at start: its parameters, and the S_AHV polygon of
    each differential drive in its body frame (nonholonomic mode), turned by the heading every tick."""

    parameters: orca.Parameters
    body_polygons: dict[int, ConvexPolygon]


class Simulation:
    """One run of a scenario; see the module docstring.

    Args:
        scenario: a validated ``Scenario`` (``covmj.load_scenario``).
        seed: seeds start placement, sensing noise and obstacle injection.
        avoidance: None = the scenario's ``avoidance.enabled``; False sends preferred velocities straight
            to tracking (the paper's "no collision avoidance" runs).
        duration: simulated seconds (default: the scenario's).
        listeners: called with the simulation after every control tick.
    """

    def __init__(self, scenario: Scenario, seed: int | None = None, avoidance: bool | None = None,
                 duration: float | None = None, listeners: Iterable[Listener] = ()) -> None:
        self.scenario = scenario
        if seed is not None and (isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0):
            raise ValueError(f"seed: expected an integer >= 0, got {seed!r}")
        self.seed = scenario.scenario.seed if seed is None else int(seed)
        self.avoidance = scenario.avoidance.enabled if avoidance is None else bool(avoidance)
        self.duration = scenario.duration if duration is None else float(duration)
        if not self.duration > 0:
            raise ValueError(f"duration: expected a number > 0, got {duration}")
        self.rng = np.random.default_rng(self.seed)
        self.region = scenario.region
        self.cells_region = coverage.as_region(self.region, "mission_space")  # validated once, reused every tick
        ph = scenario.physics
        self.world = World(scenario.mission_space.polygon, place_agents(scenario, self.rng), sim_dt=ph.sim_dt,
                           ctrl_dt=ph.ctrl_dt, walls=ph.walls, seed=self.seed)
        self.tracker = Tracker(self.world, time_to_heading=scenario.avoidance.time_to_heading)
        self.counter = CollisionCounter(self.world)
        self.behaviours = self._make_behaviours()
        self.primary = next((b for b in self.behaviours if b.kind in _COVERAGE_KINDS), None)
        self.avoiders = self._avoider_params()
        n = self.world.n
        self.is_obstacle = np.array([c == "obstacle" for c in self.world.categories], dtype=bool)
        self.parked = np.zeros(n, dtype=bool)
        for b in self.behaviours:
            if isinstance(b, ObstacleStream):
                self.parked[b.agents] = True
        self.cooperates = np.ones((n, n), dtype=bool)
        self.groups: list[str] = list(self.world.teams)
        self.v_pref = np.zeros((n, 2))
        self.v_safe = np.zeros((n, 2))
        self.estimates = self.world.poses()[:, :2].copy()
        self.tick_count = 0
        self.recorder = Recorder(self)
        self.events: list[LabelledEvent] = []
        self.counter.subscribe(self._label_event)
        self.listeners = list(listeners)
        self.wall_time = 0.0
        self._outside = np.zeros(n, dtype=bool)
        self.boundary_violations = 0
        self.max_border_excursion = 0.0

    # ------------------------------------------------------------------ construction
    def _make_behaviours(self) -> list:
        s, w = self.scenario, self.world
        out, by_name, start = [], {}, 0
        for team in s.teams:
            agents = np.arange(start, start + team.count)
            start += team.count
            speeds = np.full(team.count, _team_speed(team))
            radii = w.radii[agents]
            if team.behaviour == "coverage":
                b = CoverageBehaviour(team.name, agents, speeds, s.coverage)
            elif team.behaviour == "recharging":
                b = RechargingBehaviour(team.name, agents, speeds, radii, s.coverage, s.recharging)
            elif team.behaviour == "pair_sweeping":
                b = PairSweepingBehaviour(team.name, agents, speeds, radii, s.coverage, s.sweeping)
            elif team.behaviour == "crossing":
                b = None  # needs its roadmap team; made below
            elif team.behaviour == "obstacles":
                parking = w.poses()[agents, :2]
                b = ObstacleStream(team.name, agents, agent_radius(team), s.obstacles, self.region, parking)
            else:
                b = IdleBehaviour(team.name, agents)
            by_name[team.name] = (team, agents, b)
            out.append((team, agents, b))
        made = []
        for team, agents, b in out:
            if b is None:
                roadmap_agents = by_name[s.crossing.roadmap_team][1]
                # Plan paths that clear the roadmap team by one of their bodies plus the robot's own.
                clearance = w.radii[agents] + w.radii[roadmap_agents].max()
                b = CrossingBehaviour(team.name, agents, s.crossing, by_name[s.crossing.roadmap_team][2], clearance,
                                      w.radii[agents])
            made.append(b)
        return made

    def _avoider_params(self) -> _AvoidanceSetup:
        s, w = self.scenario, self.world
        av = s.avoidance
        speeds = np.concatenate([np.full(t.count, _team_speed(t)) for t in s.teams])
        nh = (~w.holonomic) & av.nonholonomic
        epsilon = np.where(nh, av.tracking_error, 0.0)
        radii = w.radii + av.safety_margin + epsilon + (s.sensing.noise if av.inflate_by_noise else 0.0)
        polygons = {}
        for i in np.flatnonzero(nh):
            spec = w.specs[i]
            polygons[int(i)] = orca.velocity_polygon(nonholonomic.body_frame_polygon(
                av.tracking_error, av.time_to_heading, spec.wheel_radius * spec.max_wheel_speed, spec.axle_track,
                bidirectional=self.tracker.bidirectional), f"S_AHV of agent {i}")
        # The border is virtual: keep the footprint (not the ε- and noise-enlarged radius) inside it.
        border_radii = np.maximum(w.radii + av.border_margin, 0.0)
        parameters = orca.parameters(
            w.n, radii, speeds, time_horizon=av.time_horizon, time_step=w.ctrl_dt, neighbor_dist=av.neighbor_dist,
            max_neighbors=av.max_neighbors, time_horizon_obst=av.time_horizon_obst, mission_space=w.vertices,
            border_radii=border_radii, border_hard=s.physics.walls or not av.soft_border,  # never overstep a wall
            evasion_horizon=av.evasion_horizon if av.evade_noncooperative else None)
        return _AvoidanceSetup(parameters=parameters, body_polygons=polygons)

    # ------------------------------------------------------------------ state
    @property
    def time(self) -> float:
        return self.world.time

    @property
    def done(self) -> bool:
        return self.time >= self.duration - 1e-9

    @property
    def phase(self) -> int:
        """1 before the primary coverage team first converged, 2 after (paper §2.1)."""
        if self.primary is None or self.primary.converged_at is None:
            return 1
        return 2

    def coverage_generators(self, positions: np.ndarray) -> np.ndarray | None:
        if self.primary is None:
            return None
        return self.primary.generator_positions(positions)

    # ------------------------------------------------------------------ one control tick
    def _teleport(self, i: int, x: float, y: float, yaw: float, vx: float, vy: float) -> None:
        self.world.set_pose(i, x, y, yaw)
        self.world.set_velocity(i, vx, vy)
        self.parked[i] = not self.region.buffer(_PARK_DISTANCE / 2).contains(Point(x, y))

    def step(self) -> None:
        """Advance one control period."""
        started = time.perf_counter()
        s, w = self.scenario, self.world
        poses = w.poses()
        self.estimates = sensing.observe(poses[:, :2], self.rng, s.sensing.noise)
        views = None
        if not s.sensing.shared_estimates:
            views = sensing.observe(poses[:, :2], self.rng, s.sensing.noise, shared=False)
            own = np.arange(w.n)
            views[own, own] = self.estimates  # an observer's view of itself is its own estimate
        tick = Tick(t=w.time, dt=w.ctrl_dt, estimates=self.estimates, poses=poses, region=self.cells_region,
                    rng=self.rng, views=views, teleport=self._teleport)
        v_pref = np.zeros((w.n, 2))
        groups: list[str] = [""] * w.n
        for b in self.behaviours:
            v_pref[b.agents] = b.preferred(tick)
            for i, g in zip(b.agents, b.groups()):
                groups[i] = g
        self.groups = groups
        cooperates = np.ones((w.n, w.n), dtype=bool)
        for b in self.behaviours:
            b.cooperation(cooperates, groups)
        self.cooperates = cooperates
        self.v_pref = v_pref
        self.v_safe = self._avoid(w.poses(), v_pref, views) if self.avoidance else v_pref.copy()
        self.tracker.plan(self.v_safe, w.poses())
        for _ in range(w.n_substeps):
            w.step(self.tracker.torques())
            self.counter.update()
        self._check_border()
        self.tick_count += 1
        self.recorder.record()
        self.wall_time += time.perf_counter() - started  # listeners (e.g. video) are not the loop's time
        for listener in self.listeners:
            listener(self)

    def _avoid(self, poses: np.ndarray, v_pref: np.ndarray, views: np.ndarray | None) -> np.ndarray:
        av, n, setup = self.scenario.avoidance, self.world.n, self.avoiders
        velocities = self.world.velocities()[:, :2]
        alpha = taxonomy.responsibility(self.cooperates, av.alpha_cooperative, av.alpha_noncooperative)
        alpha[:, self.parked] = 0.0  # parked obstacles are out of the game
        polygons: list[ConvexPolygon | None] = [None] * n
        for i, body in setup.body_polygons.items():  # S_AHV turns with the robot's heading
            polygons[i] = body.rotated(poses[i, 2])
        p = setup.parameters
        if views is None:
            v = orca.new_velocities(p, self.estimates, velocities, v_pref, alpha, polygons)
        else:
            v = np.empty_like(v_pref)
            for i in range(n):  # every observer solves with its own view (footnote 2 of the paper)
                v[i] = orca.new_velocities(p, views[i], velocities, v_pref, alpha, polygons)[i]
        non_reactive = ~self.cooperates.any(axis=1)  # obstacles: they follow their own velocity
        v[non_reactive] = v_pref[non_reactive]
        return v

    def _check_border(self) -> None:
        """Count onsets of an agent's centre leaving the mission space; track the footprint's excursion.

        Checked once per control period (obstacles, which enter and leave on purpose, are exempt).
        """
        inside = ~self.parked & ~self.is_obstacle
        if not inside.any():
            return
        # Distance beyond the farthest-crossed edge line (negative: how far inside the nearest edge).
        outside_by = -self.cells_region.signed_distances(self.world.positions()).min(axis=1)
        outside = (outside_by > 0) & inside
        self.boundary_violations += int(np.count_nonzero(outside & ~self._outside))
        self._outside = outside
        excursion = outside_by + self.world.radii
        self.max_border_excursion = max(self.max_border_excursion, float(np.max(np.where(inside, excursion, 0.0))))

    def _label_event(self, event: CollisionEvent) -> None:
        i, j = event.agents
        if j == WALL:
            relation, cooperative = "agent-wall", False
        else:
            relation = taxonomy.relation(self.groups[i], self.groups[j])
            cooperative = bool(self.cooperates[i, j] and self.cooperates[j, i])
        self.events.append(LabelledEvent(event=event, phase=self.phase, relation=relation, cooperative=cooperative))

    # ------------------------------------------------------------------ the whole run
    def run(self, progress: bool = False) -> Result:
        """Step until ``duration``; return the ``Result``."""
        n_ticks = int(round(self.duration / self.world.ctrl_dt))
        bar = None
        if progress:
            from tqdm import tqdm

            bar = tqdm(total=n_ticks, unit="tick", desc=self.scenario.name, leave=False)
        while not self.done:
            self.step()
            if bar is not None:
                bar.update(1)
        if bar is not None:
            bar.close()
        return self.result()

    def result(self) -> Result:
        return self.recorder.result()

    def coverage_cost(self) -> tuple[float, float]:
        """H of the primary team's generators at their true positions, and its hexagon lower bound."""
        gens = self.coverage_generators(self.world.poses()[:, :2])
        if gens is None or len(gens) == 0:
            return math.nan, math.nan
        return coverage.cost(gens, self.cells_region), coverage.lower_bound(self.cells_region, len(gens))


def run(scenario: Scenario, seed: int | None = None, avoidance: bool | None = None,
        duration: float | None = None, *, progress: bool = False,
        listeners: Iterable[Listener] = ()) -> Result:
    """Run ``scenario`` headless and return its ``Result`` (see ``covmj.recorder``)."""
    return Simulation(scenario, seed=seed, avoidance=avoidance, duration=duration, listeners=listeners).run(progress)
