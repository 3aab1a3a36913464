"""The simulation loop: one scenario, one seed, tick by tick.

``Simulation`` owns the world and every layer above it; ``step()`` advances one control period through
the pipeline of ``docs/architecture.md``: hooks (``before_tick``) -> sense -> behaviours ->
responsibilities -> ORCA -> tracking plan -> physics substeps with torques and collision counting ->
border check -> record. Each stage takes the previous stage's values. ``run()`` drives it to the end
and returns a ``Result``. A sweep, a Gymnasium env and a renderer all drive the same ``Simulation``:
hooks given to ``Simulation(hooks=...)`` may move agents before a tick's sensing (``place_agent``), and
listeners given to ``Simulation(listeners=...)`` receive every tick's ``TickRecord``.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from functools import cached_property
from typing import Callable, Iterable, Mapping, Protocol

import numpy as np
from shapely.geometry import Point

from covmj import checks
from covmj.control import causes, coverage, nonholonomic, orca, sensing, taxonomy
from covmj.geometry import ConvexPolygon, convex_polygon
from covmj.control.behaviours import REGISTRY, Behaviour, RunSeries, Setup, Tick
from covmj.physics.actuation import Tracker
from covmj.physics.collisions import CollisionCounter, CollisionEvent
from covmj.physics.divergence import DivergenceCheck, Diverged
from covmj.physics.period import control_period
from covmj.physics.placement import PARK_DISTANCE as _PARK_DISTANCE, StartPlacementError, place_agents
from covmj.physics.world import World
from covmj.recorder import Recorder, Result, RunInfo, TickRecord, on_grid
from covmj.scenario import Scenario, Team, agent_radius, check_duration
from covmj.specs import SPECS

Listener = Callable[[TickRecord], None]


class Hook(Protocol):
    """Called at the start of every ``step()``, before sensing (like dm_control's ``Task.before_step``)."""

    def before_tick(self, sim: "Simulation") -> None: ...


def _team_speed(team: Team) -> float:
    """Speed limit (m/s) of the team's agents: its own ``max_speed`` or its model's."""
    return team.max_speed if team.max_speed is not None else SPECS[team.model].max_speed


@dataclass(frozen=True)
class _AvoidanceSetup:
    """What ORCA needs for the whole run, built once at start: its parameters, and the S_AHV polygon of
    each differential drive in its body frame (nonholonomic mode), turned by the heading every tick."""

    parameters: orca.Parameters
    body_polygons: dict[int, ConvexPolygon]
    rotation_groups: tuple[tuple[np.ndarray, ConvexPolygon], ...] = ()  # agents sharing one body polygon

    @cached_property
    def _line_layout(self) -> tuple[np.ndarray, tuple[np.ndarray, ...]]:
        """Where each agent's velocity lines go (``VelocityLines.start``) and each group's rows: the same every tick."""
        n = self.parameters.n
        counts = np.zeros(n, dtype=np.int64)
        for ids, body in self.rotation_groups:
            counts[ids] = len(body.vertices)
        start = np.zeros(n + 1, dtype=np.int64)
        np.cumsum(counts, out=start[1:])
        rows = tuple(start[ids][:, None] + np.arange(len(body.vertices)) for ids, body in self.rotation_groups)
        return start, rows

    def rotated(self, yaw: np.ndarray) -> orca.VelocityLines:
        """Every S_AHV turned by its robot's heading, as ORCA's stacked velocity lines: one group at a time.

        Each robot's rotation matrix is the one ``ConvexPolygon.rotated`` builds (``math`` cos/sin), numpy's
        stacked matmul rounds as one matmul per robot does, and the edge directions are computed as
        ``orca.pack_state`` computes them from polygons, so the lines are bit for bit those of the rotated
        polygons (without a polygon object per robot and tick: a fifth of the tick at 1000 robots).
        """
        start, group_rows = self._line_layout
        lines = np.empty((int(start[-1]), 4))
        for (ids, body), rows in zip(self.rotation_groups, group_rows):
            angles = yaw[ids].tolist()
            c = np.array([math.cos(a) for a in angles])
            s = np.array([math.sin(a) for a in angles])
            rots = np.empty((len(ids), 2, 2))
            rots[:, 0, 0], rots[:, 0, 1], rots[:, 1, 0], rots[:, 1, 1] = c, s, -s, c
            verts = np.matmul(body.vertices[None], rots)  # (g, k, 2)
            d = np.roll(verts, -1, axis=1) - verts
            d = d / np.linalg.norm(d, axis=2)[..., None]
            lines[rows, :2] = verts
            lines[rows, 2:] = d
        return orca.VelocityLines(lines, start)


class _Tally:
    """What the run counts: ticks, loop time, border onsets (a centre leaving the space), largest excursion."""

    def __init__(self, n: int) -> None:
        self.ticks = 0
        self.wall_time = 0.0  # s spent in step(), listeners excluded
        self.outside = np.zeros(n, dtype=bool)
        self.violations = 0
        self.max_excursion = 0.0


class Simulation:
    """One run of a scenario; see the module docstring.

    Args:
        scenario: a validated ``Scenario`` (``covmj.load_scenario``).
        seed: seeds start placement, sensing noise and obstacle injection.
        avoidance: None = the scenario's ``avoidance.enabled``; False sends preferred velocities straight
            to tracking (the paper's "no collision avoidance" runs).
        duration: simulated seconds (default: the scenario's).
        listeners: called with the ``TickRecord`` of every control tick.
        hooks: objects whose ``before_tick(sim)`` runs at the start of every tick, before sensing (after the
            behaviours' own hooks, such as the obstacle stream's).

    Public state: ``scenario``, ``seed``, ``avoidance``, ``duration``, ``world``, ``behaviours`` (one per
    team, in team order), ``listeners``, ``hooks``, ``events`` (``taxonomy.LabelledEvent``), ``last_record``
    (the ``TickRecord`` of the last tick, None before the first), ``time``, ``done``, ``phase``. ``tracker``,
    ``avoiders``, ``estimates``, ``cooperates`` and ``parked`` are the avoidance stage's inputs.
    """

    def __init__(self, scenario: Scenario, seed: int | None = None, avoidance: bool | None = None,
                 duration: float | None = None, listeners: Iterable[Listener] = (),
                 hooks: Iterable[Hook] = ()) -> None:
        if not isinstance(scenario, Scenario):
            raise ValueError(f"scenario: expected a Scenario (covmj.load_scenario(...)), got {type(scenario).__name__}")
        if avoidance is not None and not isinstance(avoidance, (bool, np.bool_)):  # "no" would be truthy
            raise ValueError(f"avoidance: expected True, False or None, got {avoidance!r}")
        self.scenario = scenario
        self.seed = scenario.scenario.seed if seed is None else checks.seed(seed)
        self.avoidance = scenario.avoidance.enabled if avoidance is None else bool(avoidance)
        self.duration = scenario.duration if duration is None else check_duration(
            duration, scenario.physics.ctrl_dt, "duration")
        self._rng = np.random.default_rng(self.seed)
        self._cells = convex_polygon(scenario.region, "mission_space")  # validated once, reused every tick
        self._unparked = scenario.region.buffer(_PARK_DISTANCE / 2)  # an agent outside it is parked
        physics = scenario.physics
        self.world = World(scenario.mission_space.polygon, place_agents(scenario, self._rng), sim_dt=physics.sim_dt,
                           ctrl_dt=physics.ctrl_dt, walls=physics.walls)
        self.tracker = Tracker(self.world, time_to_heading=scenario.avoidance.time_to_heading)
        self.behaviours: list[Behaviour] = self._make_behaviours()
        self._primary = next((b for b in self.behaviours if b.covers), None)
        self.avoiders = self._avoider_params()
        n = self.world.n
        self._is_obstacle = np.array([c == "obstacle" for c in self.world.categories], dtype=bool)
        self.parked = np.array([not self._unparked.contains(Point(x, y)) for x, y in self.world.positions()])
        self.estimates = self.world.poses()[:, :2].copy()
        self.cooperates = taxonomy.Cooperation(n)
        self._groups: list[str] = list(self.world.teams)
        self._tally = _Tally(n)
        self._counter = CollisionCounter(self.world)
        # What the last τ of ticks knew, for the cause of each collision (covmj.control.causes).
        self._diagnostics = causes.diagnostics_for(
            scenario.avoidance, scenario.sensing.noise, ~self.world.holonomic & scenario.avoidance.nonholonomic,
            self.world.ctrl_dt, self.avoidance)
        self._lp_outcome: np.ndarray | None = None
        self._counter.subscribe(self._label_event)
        self._divergence = DivergenceCheck(self.world)
        self._period = control_period(self.world, self.tracker, self._counter)
        self._recorder = Recorder(self.world.names, self.world.teams, self.world.radii)
        self.events: list[taxonomy.LabelledEvent] = []
        self.hooks: list[Hook] = [b for b in self.behaviours if callable(getattr(b, "before_tick", None))]
        self.hooks.extend(hooks)
        self.listeners = list(listeners)
        self.last_record: TickRecord | None = None

    # ------------------------------------------------------------------ construction
    def _make_behaviours(self) -> list[Behaviour]:
        """One behaviour per team, from the registry; a behaviour that needs others' is made after them."""
        scenario, world = self.scenario, self.world
        starts = np.cumsum([0] + [t.count for t in scenario.teams])
        poses = world.poses()
        made: dict[str, Behaviour] = {}
        waiting = list(scenario.teams)
        while waiting:
            for team in waiting:
                cls = REGISTRY[team.behaviour]
                config = getattr(scenario, cls.section) if cls.section is not None else None
                if all(name in made for name in cls.requires(config)):
                    break
            else:  # the scenario check names only coverage teams as requirements, so this is a bug
                raise RuntimeError(f"teams {[t.name for t in waiting]}: circular behaviour requirements")
            k = scenario.teams.index(team)
            agents = np.arange(starts[k], starts[k + 1])
            made[team.name] = cls.build(Setup(
                name=team.name, agents=agents, max_speeds=np.full(team.count, _team_speed(team)),
                radius=agent_radius(team), radii=world.radii, poses=poses, region=scenario.region, coverage=scenario.coverage,
                config=config, teams=dict(made)))
            waiting.remove(team)
        return [made[t.name] for t in scenario.teams]

    def _avoider_params(self) -> _AvoidanceSetup:
        s, w = self.scenario, self.world
        av = s.avoidance
        speeds = np.concatenate([np.full(t.count, _team_speed(t)) for t in s.teams])
        nh = (~w.holonomic) & av.nonholonomic
        epsilon = np.where(nh, av.tracking_error, 0.0)
        radii = w.radii + av.safety_margin + epsilon + (s.sensing.noise if av.inflate_by_noise else 0.0)
        polygons, by_drive = {}, {}
        for i in np.flatnonzero(nh):
            spec = w.specs[i]
            drive = (spec.wheel_radius * spec.max_wheel_speed, spec.axle_track)
            if drive not in by_drive:  # one polygon per kind of drive (a big team: 1000 alike)
                by_drive[drive] = orca.velocity_polygon(nonholonomic.body_frame_polygon(
                    av.tracking_error, av.time_to_heading, *drive, bidirectional=self.tracker.bidirectional),
                    f"S_AHV of agent {i}")
            polygons[int(i)] = by_drive[drive]
        # The border is virtual: keep the footprint (not the ε- and noise-enlarged radius) inside it.
        border_radii = np.maximum(w.radii + av.border_margin, 0.0)
        parameters = orca.parameters(
            w.n, radii, speeds, time_horizon=av.time_horizon, time_step=w.ctrl_dt, neighbor_dist=av.neighbor_dist,
            max_neighbors=av.max_neighbors, time_horizon_obst=av.time_horizon_obst, mission_space=w.mission_space,
            border_radii=border_radii, border_hard=s.physics.walls or not av.soft_border,  # never overstep a wall
            evasion_horizon=av.evasion_horizon if av.evade_noncooperative else None,
            evasion_cooperative=av.evasion_cooperative_horizon if av.evade_noncooperative and
            av.evasion_counts_cooperative else 0.0)
        groups: dict[bytes, list[int]] = {}
        for i, body in polygons.items():
            groups.setdefault(body.vertices.tobytes() + body.normals.tobytes(), []).append(i)
        rotation_groups = tuple((np.array(ids), polygons[ids[0]]) for ids in groups.values())
        return _AvoidanceSetup(parameters=parameters, body_polygons=polygons, rotation_groups=rotation_groups)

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
        if self._primary is None or self._primary.converged_at is None:
            return 1
        return 2

    @property
    def mission_space(self) -> ConvexPolygon:
        """The mission space, validated once (``geometry.ConvexPolygon``)."""
        return self._cells

    def collision_counts(self) -> dict[str, int]:
        """Collisions so far by kind, every kind present (zeros included)."""
        return self._counter.by_kind()

    @property
    def tick_count(self) -> int:
        """Control ticks done so far."""
        return self._tally.ticks

    @property
    def wall_time(self) -> float:
        """Seconds spent in ``step()`` (hooks to recording; listeners excluded)."""
        return self._tally.wall_time

    def place_agent(self, i: int, x: float, y: float, yaw: float, vx: float, vy: float) -> None:
        """Move agent ``i`` to pose (x, y, yaw) with velocity (vx, vy); far outside the space it counts as parked.

        Meant for hooks (before a tick's sensing): parked agents are left out of avoidance and border checks.
        """
        if isinstance(i, bool) or not isinstance(i, (int, np.integer)) or not 0 <= i < self.world.n:
            raise ValueError(f"i: expected an agent index in [0, {self.world.n}), got {i!r}")
        values = (x, y, yaw, vx, vy)
        if not all(math.isfinite(v) for v in values):
            raise ValueError(f"x, y, yaw, vx, vy: expected finite numbers, got {values}")
        self.world.set_pose(int(i), x, y, yaw)
        self.world.set_velocity(int(i), vx, vy)
        self.parked[i] = not self._unparked.contains(Point(x, y))

    # ------------------------------------------------------------------ one control tick
    def step(self, preferred: Mapping[str, np.ndarray] | None = None) -> TickRecord:
        """Advance one control period; return its record (also ``last_record``).

        Args:
            preferred: team name -> (k, 2) velocities that replace that team's behaviour output for this
                tick (its ``preferred()`` still runs first, so its state advances).
        """
        overrides = self._check_overrides(preferred) if preferred else {}
        started = time.perf_counter()
        for hook in self.hooks:
            hook.before_tick(self)
        poses = self.world.poses()
        estimates, views = self._sense(poses)
        v_pref, groups = self._behave(poses, estimates, views, overrides)
        cooperates = self._cooperation(groups)
        self.estimates, self.cooperates, self._groups = estimates, cooperates, groups  # read by _avoid, labels
        velocities = self.world.velocities()[:, :2]  # at the tick's start: ORCA's input and the diagnostics'
        v_safe = self._avoid(poses, velocities, v_pref, views) if self.avoidance else v_pref.copy()
        self.tracker.plan(v_safe, poses)
        t_end = on_grid(self.world.time + self.world.ctrl_dt, self.world.ctrl_dt)
        self._diagnostics.begin_tick(self.time, poses[:, :2], velocities,
                                     causes.sensing_errors(poses[:, :2], estimates, views), v_safe,
                                     self._lp_outcome if self.avoidance else None, ~cooperates.non_reactive())
        try:
            self._physics()
        except ValueError:  # the collision counter sees time go back when MuJoCo reset a diverged state
            self._divergence(t_end)
            raise
        self._divergence(t_end)  # raises covmj.physics.divergence.Diverged; the tick is not recorded
        poses = self.world.poses()
        self._diagnostics.track(self.time, poses[:, :2])
        self._check_border(poses[:, :2])
        record = self._record(poses, v_pref, v_safe)
        self._tally.wall_time += time.perf_counter() - started  # listeners (e.g. video) are not the loop's time
        for listener in self.listeners:
            listener(record)
        return record

    def _check_overrides(self, preferred: Mapping[str, np.ndarray]) -> dict[int, np.ndarray]:
        """Map team names to behaviour indices; check each array's shape."""
        names = [b.name for b in self.behaviours]
        out = {}
        for name, v in preferred.items():
            if name not in names:
                raise ValueError(f"preferred: unknown team {name!r} (teams: {', '.join(names)})")
            k = names.index(name)
            v = np.asarray(v, dtype=float)
            size = len(self.behaviours[k].agents)
            if v.shape != (size, 2) or not np.all(np.isfinite(v)):
                raise ValueError(f"preferred[{name!r}]: expected a finite ({size}, 2) array, got shape {v.shape}")
            out[k] = v
        return out

    def _sense(self, poses: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        """Shared estimates (n, 2) and, without Assumption 3, per-observer views (n, n, 2)."""
        noise = self.scenario.sensing.noise
        estimates = sensing.observe(poses[:, :2], self._rng, noise)
        if self.scenario.sensing.shared_estimates:
            return estimates, None
        views = sensing.observe(poses[:, :2], self._rng, noise, shared=False)
        own = np.arange(self.world.n)
        views[own, own] = estimates  # an observer's view of itself is its own estimate
        return estimates, views

    def _behave(self, poses: np.ndarray, estimates: np.ndarray, views: np.ndarray | None,
                overrides: dict[int, np.ndarray]) -> tuple[np.ndarray, list[str]]:
        """Every team's preferred velocities (n, 2) and every agent's group now."""
        tick = Tick(t=self.world.time, dt=self.world.ctrl_dt, estimates=estimates, poses=poses, region=self._cells,
                    rng=self._rng, views=views)
        v_pref = np.zeros((self.world.n, 2))
        groups: list[str] = [""] * self.world.n
        for k, b in enumerate(self.behaviours):
            v_pref[b.agents] = b.preferred(tick)
            if k in overrides:
                v_pref[b.agents] = overrides[k]
            for i, g in zip(b.agents, b.groups()):
                groups[i] = g
        return v_pref, groups

    def _cooperation(self, groups: list[str]) -> taxonomy.Cooperation:
        """[i, j] true when i takes part in avoiding j; no (n, n) array while all cooperate."""
        cooperates = taxonomy.Cooperation(self.world.n)
        for b in self.behaviours:
            b.cooperation(cooperates, groups)
        return cooperates

    def _physics(self) -> None:
        """The control period's physics substeps: torques from the tracking plan, collisions counted.

        One compiled loop over the steps (``covmj.physics.period``), or the Python loop where it is not available.
        """
        self._period()

    def _avoid(self, poses: np.ndarray, velocities: np.ndarray, v_pref: np.ndarray,
               views: np.ndarray | None) -> np.ndarray:
        av, n, setup = self.scenario.avoidance, self.world.n, self.avoiders
        alpha = taxonomy.responsibility(self.cooperates, av.alpha_cooperative, av.alpha_noncooperative)
        editors = [b for b in self.behaviours if b.edits_responsibility()]  # e.g. recharging's away_share
        if self.parked.any() or editors:
            if np.ndim(alpha) == 0:
                alpha = taxonomy.responsibility(self.cooperates.matrix(), av.alpha_cooperative, av.alpha_noncooperative)
            for b in editors:
                b.responsibility(alpha)
            alpha[:, self.parked] = 0.0  # parked obstacles are out of the game
        polygons = setup.rotated(poses[:, 2])  # S_AHV turns with the robot's heading
        p = setup.parameters
        if views is None:
            v, outcome = orca.new_velocities_with_outcomes(p, self.estimates, velocities, v_pref, alpha, polygons)
        else:
            v, outcome = np.empty_like(v_pref), np.zeros(n, dtype=np.int8)
            for i in range(n):  # every observer solves with its own view (footnote 2 of the paper)
                vi, oi = orca.new_velocities_with_outcomes(p, views[i], velocities, v_pref, alpha, polygons)
                v[i], outcome[i] = vi[i], oi[i]
        self._lp_outcome = outcome
        non_reactive = self.cooperates.non_reactive()  # obstacles: they follow their own velocity
        v[non_reactive] = v_pref[non_reactive]
        return v

    def _check_border(self, positions: np.ndarray) -> None:
        """Count onsets of an agent's centre leaving the mission space; track the footprint's excursion.

        Checked once per control period (obstacles, which enter and leave on purpose, are exempt).
        """
        inside = ~self.parked & ~self._is_obstacle
        if not inside.any():
            return
        border = self._tally
        # Distance beyond the farthest-crossed edge line (negative: how far inside the nearest edge).
        outside_by = -self._cells.signed_distances(positions).min(axis=1)
        outside = (outside_by > 0) & inside
        border.violations += int(np.count_nonzero(outside & ~border.outside))
        border.outside = outside
        excursion = outside_by + self.world.radii
        border.max_excursion = max(border.max_excursion, float(np.max(np.where(inside, excursion, 0.0))))

    def _record(self, poses: np.ndarray, v_pref: np.ndarray, v_safe: np.ndarray) -> TickRecord:
        self._tally.ticks += 1
        h, bound = self._coverage_cost(poses[:, :2])
        states: list[str] = [""] * self.world.n
        batteries = []
        for b in self.behaviours:
            for i, label in zip(b.agents, b.states()):
                states[i] = label
            if (battery := b.batteries()) is not None:
                batteries.append(battery)
        record = TickRecord(tick=self._tally.ticks, t=self.world.time, poses=poses, v_pref=v_pref, v_safe=v_safe, cost=h,
                            bound=bound, phase=self.phase, states=tuple(states),
                            battery=np.concatenate(batteries) if batteries else None)
        self._recorder.record(record)
        self.last_record = record
        return record

    def _label_event(self, event: CollisionEvent) -> None:
        positions = self.world.positions()
        self._diagnostics.track(self.time, positions)
        why = self._diagnostics.explain(event.agents, positions, self.world.velocities()[:, :2],
                                        self.cooperates.matrix())  # rare: once per collision onset
        self.events.append(taxonomy.label(event, self._groups, self.cooperates, self.phase, why.cause,
                                          why.as_dict()))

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

    def result(self, status: str = "ok", error: str | None = None) -> Result:
        """The ``Result`` of the run so far: summary (with every behaviour's metrics) and series.

        After a run stopped early, pass ``status`` ("diverged" or "failed") and the ``error`` message: the
        result then holds the ticks up to the last good one.
        """
        series = self._recorder.series()
        run = RunSeries(t=series["t"], poses=series["poses"], v_safe=series["v_safe"], cost=series["cost"],
                        bound=series["bound"], radii=self.world.radii, region=self.scenario.region,
                        coverage_agents=self._primary.agents if self._primary is not None else None,
                        avoidance_radii=self.avoiders.parameters.radii)
        metrics: dict = {}
        for b in self.behaviours:
            metrics.update(b.metrics(run))
        s = self.scenario
        info = RunInfo(scenario=s.name, scenario_path=s.path, case=s.case, seed=self.seed, avoidance=self.avoidance,
                       duration=self.duration, ctrl_dt=self.world.ctrl_dt,
                       sim_time=self.time if status == "ok" else float(series["t"][-1]) if len(series["t"]) else 0.0,
                       wall_time=self._tally.wall_time, min_clearance=self._counter.min_clearance,
                       boundary_violations=self._tally.violations, max_border_excursion=self._tally.max_excursion,
                       converged_at=self._primary.converged_at if self._primary is not None else None)
        return self._recorder.result(info, self.events, metrics, status=status, error=error)

    def coverage_cost(self) -> tuple[float, float]:
        """H of the primary team's generators at their true positions, and its hexagon lower bound."""
        return self._coverage_cost(self.world.positions())

    def _coverage_cost(self, positions: np.ndarray) -> tuple[float, float]:
        if self._primary is None:
            return math.nan, math.nan
        generators = self._primary.generator_positions(positions)
        if len(generators) == 0:
            return math.nan, math.nan
        return coverage.cost(generators, self._cells), coverage.lower_bound(self._cells, len(generators))


def run(scenario: Scenario, seed: int | None = None, avoidance: bool | None = None,
        duration: float | None = None, *, progress: bool = False,
        listeners: Iterable[Listener] = (), hooks: Iterable[Hook] = ()) -> Result:
    """Run ``scenario`` headless and return its ``Result`` (see ``covmj.recorder``).

    Raises:
        covmj.physics.divergence.Diverged: the physics diverged; its ``result`` holds the run up to the last
            tick recorded (status "diverged"), as ``covmj run`` writes it.
    """
    sim = Simulation(scenario, seed=seed, avoidance=avoidance, duration=duration, listeners=listeners, hooks=hooks)
    try:
        return sim.run(progress)
    except Diverged as err:
        err.result = sim.result("diverged", str(err))
        raise
