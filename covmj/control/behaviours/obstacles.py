"""External dynamic obstacles (paper §4.4): discs crossing the mission space from bottom to top.

A pool of obstacle bodies waits, parked far outside the mission space. Every 1 / ``rate`` seconds
between ``start_time`` and ``stop_time`` one is scheduled at a random x just below the bottom border
and drives straight up at ``speed``; past the top border it is parked again. Obstacles are
non-cooperative: they ignore everybody, and everybody avoids them fully (α = 1).

An explicit ``schedule`` (team name -> entries ``(t, x, speed)``: entry time s, x m along the bottom edge,
speed m/s) replaces the random stream: each entry enters at its time, at its x, at its speed, and nothing is
drawn from the run's generator. The Perturbation env's actions are such entries (``add_entry``), so an env
episode is a scenario file that ``covmj run`` reproduces.

Moving bodies is the simulation's business, not a behaviour's: ``preferred`` only decides (it draws the
entry x from the tick's generator, after sensing), and ``before_tick``, a hook the simulation calls at
the start of the next tick before sensing, places the decided obstacles one control period along their
path (where they would be had they entered at the scheduled time) and parks those that left.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass
from typing import Mapping, Protocol, Sequence

import numpy as np
from shapely.geometry import Polygon

from covmj.control.behaviours.base import Behaviour, Checks, RunSeries, Setup, TeamSpec, Tick
from covmj.control.behaviours.view import View

BLUE = (45, 95, 200)  # the paper's blue dynamic obstacles (Fig. 5)


@dataclass(frozen=True)
class Obstacles:
    """The scenario's ``[obstacles]`` table."""

    rate: float = 0.5  # obstacles injected per s
    speed: float = 0.08  # m/s, bottom to top
    start_time: float = 0.0  # s
    stop_time: float = 20.0  # s; injection stops then
    edge_margin: float = 0.1  # m kept from the side borders at entry
    after_convergence_of: str = ""  # a coverage team: start_time and stop_time count from when it first converged
    # (phase 2, as the paper frames §4.4; nothing enters if it never does); "": from the run's start
    # team name -> entries (t s, x m, speed m/s); given, it replaces the random stream (rate, start/stop unused)
    schedule: Mapping[str, tuple[tuple[float, float, float], ...]] | None = None


Entry = tuple[float, float, float]  # entry time (s), entry x (m) along the bottom edge, speed (m/s) upward
FREE_AFTER = 1.0  # s: a member that crossed is parked at the next tick; a pool counts it busy this much longer


_RATE_MAX = 1000.0  # obstacles per s: far beyond any pool of at most 10 000 (the pool check below)


class Placer(Protocol):
    """What ``before_tick`` needs of the simulation (``covmj.sim.Simulation`` is one)."""

    @property
    def time(self) -> float: ...

    def poses(self) -> np.ndarray: ...

    def place_agent(self, i: int, x: float, y: float, yaw: float, vx: float, vy: float) -> None: ...


class ObstacleStream(Behaviour):
    kind = "obstacles"
    section, config = "obstacles", Obstacles
    reactive = False
    starts_parked = True

    @classmethod
    def requires(cls, config: Obstacles) -> tuple[str, ...]:
        return (config.after_convergence_of,) if config.after_convergence_of else ()

    @classmethod
    def check(cls, config: Obstacles, teams: Sequence[TeamSpec], region: Polygon, checks: Checks) -> None:
        checks.non_negative(config.rate, "obstacles.rate", most=_RATE_MAX, unit="/s")
        checks.speed(config.speed, "obstacles.speed")
        checks.duration(config.start_time, "obstacles.start_time")
        checks.duration(config.stop_time, "obstacles.stop_time")
        checks.length(config.edge_margin, "obstacles.edge_margin", zero=True)
        checks.require(config.stop_time >= config.start_time, "obstacles.stop_time",
                       f"expected >= obstacles.start_time = {config.start_time:g}, got {config.stop_time:g}")
        minx, miny, maxx, maxy = region.bounds
        for team in cls.own(teams):  # they enter between the side margins: room for one at least
            room = (maxx - minx) / 2 - team.radius
            checks.require(config.edge_margin < room, "obstacles.edge_margin",
                           f"expected less than {room:.4g} m (obstacles of radius {team.radius:g} m enter between "
                           f"the margins, across the space's {maxx - minx:g} m), got {config.edge_margin:g}")
        if config.schedule is not None:
            checks.require(not config.after_convergence_of, "obstacles.after_convergence_of",
                           "expected no team with obstacles.schedule (a schedule's entry times are the run's)")
            cls._check_schedule(config, cls.own(teams), region, checks)
            return  # the random stream is off: its rate sizes no pool
        for team in cls.own(teams):
            crossing_time = (maxy - miny + 4 * team.radius) / config.speed
            # at most this many are on their way at once (injection ends at stop_time)
            needed = math.ceil(config.rate * min(crossing_time + 1.0, config.stop_time - config.start_time)) + 1
            checks.require(team.count >= needed, f"teams[{team.index}].count",
                           f"a pool of {team.count} obstacles is too small for rate {config.rate:g}/s and a "
                           f"{crossing_time:.0f} s crossing; expected >= {needed}")
        if config.after_convergence_of:
            clock = [t for t in teams if t.name == config.after_convergence_of]
            checks.require(bool(clock) and clock[0].covers, "obstacles.after_convergence_of",
                           f"expected the name of a coverage team or \"\", got {config.after_convergence_of!r}")

    @classmethod
    def _check_schedule(cls, config: Obstacles, own: Sequence[TeamSpec], region: Polygon, checks: Checks) -> None:
        """Each entry inside the entry range of its team at a speed up to ``obstacles.speed``; no two obstacles
        ever overlap; each team's pool holds the obstacles on their way at once."""
        minx, miny, maxx, maxy = region.bounds
        teams = {t.name: t for t in own}
        rows = []  # (t, x, speed, radius, key) of every entry, all teams
        for name, entries in config.schedule.items():
            checks.require(name in teams, f"obstacles.schedule.{name}",
                           f"expected the name of an obstacles team ({', '.join(teams) or 'none'})")
            team = teams[name]
            x0, x1 = minx + config.edge_margin + team.radius, maxx - config.edge_margin - team.radius
            for k, (t, x, speed) in enumerate(entries):
                key = f"obstacles.schedule.{name}[{k}]"
                checks.require(t >= 0, key, f"expected an entry time >= 0 s, got {t:g}")
                checks.duration(t, key)  # and within the scenario's limit on times
                checks.require(x0 <= x <= x1, key, f"expected an entry x in [{x0:.4g}, {x1:.4g}] m (inside "
                               f"obstacles.edge_margin for radius {team.radius:g} m), got {x:g}")
                checks.require(0 < speed <= config.speed, key,
                               f"expected a speed in (0, obstacles.speed = {config.speed:g}] m/s, got {speed:g}")
                rows.append((t, x, speed, team.radius, key, name))
        if not rows:
            return
        cols = np.array([row[:4] for row in rows])  # t, x, speed, radius
        t_end = cols[:, 0] + crossing_time(cols[:, 3], cols[:, 2], miny, maxy) + FREE_AFTER
        for name, team in teams.items():
            mine = np.array([row[5] == name for row in rows])
            needed = on_their_way(cols[mine, 0], t_end[mine])
            checks.require(team.count >= needed, f"teams[{team.index}].count",
                           f"a pool of {team.count} obstacles is too small for obstacles.schedule.{name}: "
                           f"{needed} are on their way at once")
        i, j = np.triu_indices(len(rows), 1)
        gaps = crossing_gaps(cols[i], cols[j], miny, maxy)
        for k in np.flatnonzero(gaps <= 0):
            checks.require(False, rows[j[k]][4], f"expected obstacles that never overlap: this one meets "
                           f"{rows[i[k]][4]} (entering at {cols[i[k], 0]:g} s, x {cols[i[k], 1]:g} m)")

    @classmethod
    def view(cls, config: Obstacles, count: int) -> View:
        return View(colours={"obstacle": BLUE, "parked": BLUE}, legend=(("obstacles", BLUE),))

    @classmethod
    def build(cls, setup: Setup) -> "ObstacleStream":
        clock = setup.teams[setup.config.after_convergence_of] if setup.config.after_convergence_of else None
        return cls(setup.name, setup.agents, setup.radius, setup.config, setup.region, setup.poses[setup.agents, :2],
                   clock)

    def __init__(self, name: str, agents: np.ndarray, radius: float, params: Obstacles, region: Polygon,
                 parking: np.ndarray, clock: Behaviour | None = None) -> None:
        super().__init__(name, agents)
        self.clock = clock  # the team whose convergence starts the stream (None: the run's start does)
        self.origin: float | None = 0.0 if clock is None else None  # when the stream's times count from
        self.radius = radius
        self.params = params
        self.parking = np.asarray(parking, dtype=float)
        minx, miny, maxx, maxy = region.bounds
        self.x_range = (minx + params.edge_margin + radius, maxx - params.edge_margin - radius)
        self.entry_y = miny - 2.0 * radius
        self.exit_y = maxy + 2.0 * radius
        self.active = np.zeros(len(self.agents), dtype=bool)
        self.injected = 0
        self.next_time = params.start_time
        self.pending: list[tuple[int, float, float]] = []  # (member, x, y) decided, to be placed next tick
        self.speeds = np.full(len(self.agents), float(params.speed))  # m/s of each member on its way
        schedule = params.schedule
        self.scheduled = schedule is not None  # explicit entries replace the random stream
        self.entries: list[Entry] = sorted(tuple(map(float, e)) for e in (schedule or {}).get(name, ()))
        self.placed = 0  # entries of ``entries`` placed so far (they are placed in time order)

    def groups(self) -> list[str]:
        return [f"{self.name}/{k}" for k in range(len(self.agents))]

    def cooperation(self, cooperates: np.ndarray, groups: list[str]) -> None:
        cooperates[self.agents, :] = False

    def _inject(self, tick: Tick) -> None:
        free = np.flatnonzero(~self.active)
        if len(free) == 0:  # the scenario check sizes the pool; this only guards a too-long stop_time
            raise RuntimeError(f"teams.{self.name}: obstacle pool exhausted at t = {tick.t:.2f} s")
        k = int(free[0])
        self.pending.append((k, self._entry_x(tick), self.entry_y + self.params.speed * tick.dt))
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

    def add_entry(self, t: float, x: float, speed: float) -> None:
        """Schedule one more entry, not before one already placed, as the Perturbation env's actions do.

        The entries stay sorted, as a scenario's schedule is, so the same schedule read from a file places
        the same members. The caller checks what ``Obstacles.schedule`` would: the entry range, a free
        member, no overlap.
        """
        if not self.scheduled:
            raise RuntimeError(f"teams.{self.name}: entries are added to a schedule, not to the random stream")
        if self.placed and t < self.entries[self.placed - 1][0]:
            raise ValueError(f"t: expected at or after the last placed entry ({self.entries[self.placed - 1][0]:g} s), "
                             f"got {t:g}")
        bisect.insort(self.entries, (float(t), float(x), float(speed)), lo=self.placed)

    def before_tick(self, sim: Placer) -> None:
        """Place the obstacles decided last tick; park those past the top border; then place the scheduled
        entries that are due, each where it would be had it entered at its time."""
        for k, x, y in self.pending:
            sim.place_agent(int(self.agents[k]), x, y, math.pi / 2, 0.0, self.params.speed)
        self.pending = []
        ys = sim.poses()[self.agents, 1]
        for k in np.flatnonzero(self.active & (ys > self.exit_y)):
            px, py = self.parking[k]
            sim.place_agent(int(self.agents[k]), px, py, 0.0, 0.0, 0.0)
            self.active[k] = False
        now = sim.time
        while self.placed < len(self.entries) and self.entries[self.placed][0] <= now + 1e-9:
            t, x, speed = self.entries[self.placed]
            free = np.flatnonzero(~self.active)
            if len(free) == 0:  # the scenario check sizes the pool for a schedule; an added entry is checked
                raise RuntimeError(f"teams.{self.name}: obstacle pool exhausted at t = {now:.2f} s")
            k = int(free[0])
            sim.place_agent(int(self.agents[k]), x, self.entry_y + speed * max(now - t, 0.0), math.pi / 2, 0.0, speed)
            self.active[k], self.speeds[k] = True, speed
            self.placed += 1
            self.injected += 1

    def preferred(self, tick: Tick) -> np.ndarray:
        if self.origin is None and self.clock is not None and self.clock.converged_at is not None:
            self.origin = self.clock.converged_at
            self.next_time += self.origin
        if self.params.rate > 0 and not self.scheduled and self.origin is not None:
            stop = self.origin + self.params.stop_time
            while tick.t >= self.next_time - 1e-9 and self.next_time < stop - 1e-9:
                self._inject(tick)
                self.next_time += 1.0 / self.params.rate
        v = np.zeros((len(self.agents), 2))
        v[self.active, 1] = self.speeds[self.active]
        return v

    def states(self) -> list[str]:
        return ["obstacle" if active else "parked" for active in self.active]

    def metrics(self, run: RunSeries) -> dict:
        out: dict = {"obstacles_injected": self.injected}
        if self.clock is not None:
            out["injection_started_at"] = None if self.origin is None else self.origin + self.params.start_time
        if run.coverage_agents is not None and len(run.t):  # a run that failed at its first tick has no series
            out["settling"] = self._settling(run)
        return out

    def _settling(self, run: RunSeries) -> dict:
        """How the coverage team settles once injection stops (a schedule's: its last entry): cost ratio, speed."""
        t = run.t
        if self.scheduled:
            stop = self.entries[-1][0] if self.entries else 0.0
        else:
            stop = (self.origin if self.origin is not None else math.inf) + self.params.stop_time
        mask = t >= stop
        speed = np.linalg.norm(run.v_safe[:, run.coverage_agents], axis=2).mean(axis=1)
        ratio = run.cost / run.bound
        at_stop = ratio[np.argmax(mask)] if mask.any() else math.nan
        last = t >= t[-1] - 5.0 if len(t) else mask
        return {
            "cost_ratio_at_stop": _finite_or_none(float(at_stop)),
            "cost_ratio_final": _finite_or_none(float(ratio[-1])) if len(ratio) else None,
            "mean_speed_last_5s": round(float(speed[last].mean()), 6) if len(t) else None,
            "mean_speed_at_stop": round(float(speed[mask][:20].mean()), 6) if mask.any() else None,
        }


def crossing_time(radius: np.ndarray | float, speed: np.ndarray | float, miny: float, maxy: float) -> np.ndarray:
    """Seconds from entry (2 r below the bottom edge) until the obstacle has left (2 r past the top edge)."""
    return (maxy - miny + 4.0 * np.asarray(radius, dtype=float)) / np.asarray(speed, dtype=float)


def on_their_way(starts: np.ndarray, ends: np.ndarray) -> int:
    """The most members of a pool busy at once, entering at ``starts`` and free again at ``ends`` (s)."""
    return max((int(np.sum((starts <= s) & (ends > s))) for s in starts), default=0)


def crossing_gaps(a: np.ndarray, b: np.ndarray, miny: float, maxy: float) -> np.ndarray:
    """The smallest footprint gap (m) of each pair of scheduled obstacles ``a[k]``, ``b[k]`` (rows: entry time s,
    x m, speed m/s, radius m) while both cross; inf for pairs never in at once.

    Each moves on a vertical line, so the y gap of a pair is linear in time while both are in: its smallest
    size over that interval is at an end, or 0 where it changes sign.
    """
    a, b = np.atleast_2d(a), np.atleast_2d(b)
    t_a, t_b = a[:, 0], b[:, 0]
    start = np.maximum(t_a, t_b)
    end = np.minimum(t_a + crossing_time(a[:, 3], a[:, 2], miny, maxy), t_b + crossing_time(b[:, 3], b[:, 2], miny, maxy))

    def dy(t: np.ndarray) -> np.ndarray:  # y_a - y_b at time t; each enters 2 r below the bottom edge
        return (miny - 2 * a[:, 3] + a[:, 2] * (t - t_a)) - (miny - 2 * b[:, 3] + b[:, 2] * (t - t_b))

    first, last = dy(start), dy(end)
    closest = np.where(first * last <= 0, 0.0, np.minimum(np.abs(first), np.abs(last)))
    gap = np.hypot(a[:, 1] - b[:, 1], closest) - a[:, 3] - b[:, 3]
    return np.where(start < end, gap, np.inf)


def _finite_or_none(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None
