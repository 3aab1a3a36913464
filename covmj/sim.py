"""The simulation loop: one scenario, one seed, tick by tick, sequencing parts it is handed.

``Simulation`` owns nothing but its parts (built once by ``covmj.assembly.build``) and the tally. One tick,
``step()``, reads top to bottom:

    hooks.before_tick(sim)                  obstacle injection and parking, env actions (before sensing)
    state  = plant.observe()                true poses, velocities, parked agents at the tick's start
    plan   = control.plan(state)            sensing -> behaviours -> cooperation (α) -> ORCA -> TickPlan
    period = plant.advance(plan.v_safe)     one control period: tracking, physics, collision onsets
    labeller.label(period, plan)            taxonomy class + cause of each onset, after the period
    border.update(period.state)             centres leaving the mission space
    record = TickRecord(...)                -> recorder, then every listener (video, envs, ...)

A sweep, a Gymnasium env and a renderer all drive the same ``Simulation``: hooks given to
``Simulation(hooks=...)`` may move agents before a tick's sensing (``place_agent``), listeners given to
``Simulation(listeners=...)`` receive every tick's ``TickRecord``. ``run()`` drives it to the end and returns
a ``Result``. The plant is MuJoCo's (``physics="mujoco"``) or the paper's kinematics (``"kinematic"``).
"""

from __future__ import annotations

import math
import time
from typing import Any, Callable, Iterable, Mapping, Protocol

import numpy as np

from covmj import assembly, checks
from covmj.control.behaviours import Behaviour, RunSeries
from covmj.control.stack import TickPlan
from covmj.drawn import video_digest
from covmj.plant import Diverged, PlantState
from covmj.recorder import Result, RunInfo, TickRecord
from covmj.scenario import Scenario, check_duration

Listener = Callable[[TickRecord], None]


class Hook(Protocol):
    """Called at the start of every ``step()``, before sensing (like dm_control's ``Task.before_step``)."""

    def before_tick(self, sim: "Simulation") -> None: ...


class _Tally:
    """What the loop counts about itself: ticks, the wall time of ``step()`` and of the plant in it."""

    def __init__(self) -> None:
        self.ticks = 0
        self.wall_time = 0.0  # s spent in step(), listeners excluded
        self.plant_time = 0.0  # s of it spent inside plant.advance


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
        physics: the plant, ``"mujoco"`` or ``"kinematic"`` (default: the scenario's ``physics.plant``).

    Parts (public): ``plant`` (``covmj.plant.Plant``), ``control`` (``covmj.control.stack.ControlStack``),
    ``labeller`` (its ``events`` are the run's ``taxonomy.LabelledEvent``s), ``border``, ``recorder``;
    ``scenario``, ``seed``, ``duration``, ``listeners``, ``hooks``, ``last_record`` (the ``TickRecord`` of the
    last tick, None before the first).
    """

    def __init__(self, scenario: Scenario, seed: int | None = None, avoidance: bool | None = None,
                 duration: float | None = None, listeners: Iterable[Listener] = (), hooks: Iterable[Hook] = (),
                 *, physics: str | None = None) -> None:
        if not isinstance(scenario, Scenario):
            raise ValueError(f"scenario: expected a Scenario (covmj.load_scenario(...)), got {type(scenario).__name__}")
        if avoidance is not None and not isinstance(avoidance, (bool, np.bool_)):  # "no" would be truthy
            raise ValueError(f"avoidance: expected True, False or None, got {avoidance!r}")
        self.scenario = scenario
        self.seed = scenario.scenario.seed if seed is None else checks.seed(seed)
        self.duration = scenario.duration if duration is None else check_duration(
            duration, scenario.physics.ctrl_dt, "duration")
        parts = assembly.build(scenario, self.seed, scenario.avoidance.enabled if avoidance is None else bool(avoidance),
                               scenario.physics.plant if physics is None else physics)
        self.plant, self.control, self.labeller = parts.plant, parts.control, parts.labeller
        self.border, self.recorder = parts.border, parts.recorder
        self.hooks: list[Hook] = [*parts.hooks, *hooks]
        self.listeners = list(listeners)
        self.last_record: TickRecord | None = None
        self.tally = _Tally()

    # ------------------------------------------------------------------ one control tick
    def step(self, preferred: Mapping[str, np.ndarray] | None = None) -> TickRecord:
        """Advance one control period; return its record (also ``last_record``).

        Args:
            preferred: team name -> (k, 2) velocities that replace that team's behaviour output for this
                tick (its ``preferred()`` still runs first, so its state advances).
        """
        overrides = self.control.check_overrides(preferred) if preferred else {}
        started = time.perf_counter()
        for hook in self.hooks:
            hook.before_tick(self)
        state = self.plant.observe()
        plan = self.control.plan(state, overrides)
        self.labeller.begin_tick(state, plan)
        entered = time.perf_counter()
        period = self.plant.advance(plan.v_safe, state.poses)
        self.tally.plant_time += time.perf_counter() - entered
        self.labeller.label(period, plan)
        if period.diverged is not None:
            raise period.diverged  # the tick is not recorded; its collisions are (they happened)
        self.border.update(period.state.poses[:, :2], period.state.parked)
        record = self._record(period.state, plan)
        self.recorder.record(record)
        self.last_record = record
        self.tally.wall_time += time.perf_counter() - started  # listeners (e.g. video) are not the loop's time
        for listener in self.listeners:
            listener(record)
        return record

    def _record(self, state: PlantState, plan: TickPlan) -> TickRecord:
        self.tally.ticks += 1
        h, bound = self.control.coverage_cost(state.poses[:, :2])
        c = self.control
        return TickRecord(tick=self.tally.ticks, t=state.t, poses=state.poses, v_pref=plan.v_pref, v_safe=plan.v_safe,
                          cost=h, bound=bound, phase=c.phase, states=c.states(), battery=c.batteries(),
                          estimates=plan.estimates, drawn=c.drawn())

    # ------------------------------------------------------------------ the whole run
    def run(self, progress: bool = False) -> Result:
        """Step until ``duration``; return the ``Result``."""
        n_ticks = int(round(self.duration / self.plant.ctrl_dt))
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
        series = self.recorder.series()
        c, primary = self.control, self.control.primary
        run = RunSeries(t=series["t"], poses=series["poses"], v_safe=series["v_safe"], cost=series["cost"],
                        bound=series["bound"], radii=self.plant.agents.radii, region=self.scenario.region,
                        coverage_agents=primary.agents if primary is not None else None,
                        avoidance_radii=c.setup.parameters.radii)
        metrics: dict = {}
        for b in c.behaviours:
            metrics.update(b.metrics(run))
        s = self.scenario
        info = RunInfo(scenario=s.name, scenario_path=s.path, case=s.case, seed=self.seed, avoidance=self.avoidance,
                       duration=self.duration, ctrl_dt=self.plant.ctrl_dt,
                       sim_time=self.time if status == "ok" else float(series["t"][-1]) if len(series["t"]) else 0.0,
                       wall_time=self.tally.wall_time, min_clearance=self.plant.min_clearance(),
                       boundary_violations=self.border.violations, max_border_excursion=self.border.max_excursion,
                       converged_at=primary.converged_at if primary is not None else None,
                       collisions_by_kind=self.plant.collision_counts(), physics=self.plant.kind,
                       video_digest=video_digest(s))
        return self.recorder.result(info, self.events, metrics, status=status, error=error)

    # ------------------------------------------------------------------ views of the run (read-only)
    @property
    def avoidance(self) -> bool:
        """Whether ORCA runs (False: the paper's "no collision avoidance" runs)."""
        return self.control.avoid

    @property
    def time(self) -> float:
        return self.plant.time

    @property
    def done(self) -> bool:
        return self.time >= self.duration - 1e-9

    @property
    def phase(self) -> int:
        """1 before the primary coverage team first converged, 2 after (paper §2.1)."""
        return self.control.phase

    @property
    def behaviours(self) -> list[Behaviour]:
        """One behaviour per team, in team order."""
        return self.control.behaviours

    @property
    def events(self) -> list:
        """The labelled collisions so far (``covmj.control.taxonomy.LabelledEvent``), oldest first."""
        return self.labeller.events

    @property
    def world(self) -> Any:
        """The MuJoCo ``World`` of a MuJoCo run (for exports and renderers); the kinematic plant has none."""
        world = getattr(self.plant, "world", None)
        if world is None:
            raise AttributeError(f"the {type(self.plant).__name__} has no MuJoCo world (physics='kinematic')")
        return world

    @property
    def mission_space(self) -> Any:
        """The mission space, validated once (``geometry.ConvexPolygon``)."""
        return self.control.mission_space

    @property
    def tick_count(self) -> int:
        """Control ticks done so far."""
        return self.tally.ticks

    @property
    def wall_time(self) -> float:
        """Seconds spent in ``step()`` (hooks to recording; listeners excluded)."""
        return self.tally.wall_time

    @property
    def plant_time(self) -> float:
        """Seconds of ``wall_time`` spent inside the plant (tracking, physics, contact scans)."""
        return self.tally.plant_time

    def poses(self) -> np.ndarray:
        """(n, 3) true poses now."""
        return self.plant.poses()

    def positions(self) -> np.ndarray:
        """(n, 2) true positions now."""
        return self.plant.poses()[:, :2]

    def velocities(self) -> np.ndarray:
        """(n, 2) true world-frame velocities now."""
        return self.plant.velocities()

    def in_game(self) -> np.ndarray:
        """Mask (n,) of the agents in the game: not parked far outside the mission space."""
        return ~self.plant.parked

    def collision_counts(self) -> dict[str, int]:
        """Collisions so far by kind, every kind present (zeros included)."""
        return self.plant.collision_counts()

    def coverage_cost(self) -> tuple[float, float]:
        """H of the primary team's generators at their true positions, and its hexagon lower bound."""
        return self.control.coverage_cost(self.positions())

    def behaviour(self, team: str) -> Behaviour:
        """The behaviour of team ``team``."""
        return self.control.behaviour(team)

    # ------------------------------------------------------------------ what hooks and envs may change
    def place_agent(self, i: int, x: float, y: float, yaw: float, vx: float, vy: float) -> None:
        """Move agent ``i`` to pose (x, y, yaw) with velocity (vx, vy); far outside the space it counts as parked.

        Meant for hooks (before a tick's sensing): parked agents are left out of avoidance and border checks.
        """
        n = self.plant.agents.n
        if isinstance(i, bool) or not isinstance(i, (int, np.integer)) or not 0 <= i < n:
            raise ValueError(f"i: expected an agent index in [0, {n}), got {i!r}")
        values = (x, y, yaw, vx, vy)
        if not all(isinstance(v, (int, float, np.integer, np.floating)) and math.isfinite(v) for v in values):
            raise ValueError(f"x, y, yaw, vx, vy: expected finite numbers, got {values}")
        self.plant.place(int(i), float(x), float(y), float(yaw), float(vx), float(vy))

    def set_sensing_noise(self, level: float) -> None:
        """Use noise amplitude ``level`` (m) from the next tick on; ORCA's noise margin and the collision
        causes' sensing allowance follow it."""
        self.control.set_sensing_noise(level)
        self.labeller.set_sensing_allowance(self.control.radii.sensing)


def run(scenario: Scenario, seed: int | None = None, avoidance: bool | None = None,
        duration: float | None = None, *, progress: bool = False,
        listeners: Iterable[Listener] = (), hooks: Iterable[Hook] = (), physics: str | None = None) -> Result:
    """Run ``scenario`` headless and return its ``Result`` (see ``covmj.recorder``).

    Raises:
        covmj.plant.Diverged: the physics diverged; its ``result`` holds the run up to the last tick
            recorded (status "diverged"), as ``covmj run`` writes it.
    """
    sim = Simulation(scenario, seed=seed, avoidance=avoidance, duration=duration, listeners=listeners, hooks=hooks,
                     physics=physics)
    try:
        return sim.run(progress)
    except Diverged as err:
        err.result = sim.result("diverged", str(err))
        raise
