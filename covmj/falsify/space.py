"""A scenario's perturbation space: a point of the unit cube -> one run's obstacle schedule, noise and seed.

What a falsifier may change is what the scenario file leaves to chance: its obstacle stream (entry times in
``[obstacles.start_time, stop_time]``, positions along the bottom edge within ``obstacles.edge_margin``,
speeds in ``[speed / 2, speed]``, and, where the scenario has several obstacles teams, which team an entry
belongs to: its radius, since MuJoCo compiles sizes), the sensing noise level (between the lowest and the
highest level the file's base and cases give, or a range asked for) and the start placement seed. The stream's
count of entries (``rate x (stop_time - start_time)`` per team) is the number of slots.

Every point maps to a schedule the scenario format accepts (``obstacles.schedule``): entries are taken in time
order and one that would come closer than ``GAP`` of the radii to an obstacle taken before, or find its
team's pool busy, is left out. ``GAP`` is the random stream's own entry rule (centres 2.5 r apart: a gap of
r / 2), so obstacles never set a run's minimum clearance below that: a lower one involves a robot.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from covmj.control.behaviours.obstacles import FREE_AFTER, Obstacles, crossing_gaps, crossing_time
from covmj.scenario import Scenario, load_scenario

GAP = 0.25  # x (r_a + r_b): the smallest footprint gap kept between two obstacles (the stream's 2.5 r centres)
SLOWEST = 0.5  # x obstacles.speed: the slowest entry speed searched
SEEDS = 100  # start placement seeds searched by default: seed0 ... seed0 + SEEDS - 1
_DIGITS = {"t": 3, "x": 4, "speed": 4, "noise": 5}  # rounding of what a schedule file holds (ms, 0.1 mm, ...)


@dataclass(frozen=True)
class ObstacleTeam:
    name: str
    radius: float  # m
    count: int  # the pool
    x_range: tuple[float, float]  # m, entry positions the schedule check allows for this radius


@dataclass(frozen=True)
class Candidate:
    """One point of the space as a run: the schedule (team -> entries [t, x, speed]), the noise, the seed."""

    schedule: dict[str, list[list[float]]] | None  # None: the scenario has no obstacles teams
    noise: float
    seed: int
    dropped: int = 0  # slots left out (too close to an earlier obstacle, or their pool busy)

    def overrides(self) -> dict[str, Any]:
        """The scenario overrides of this candidate (``load_scenario(path, case, **overrides)``)."""
        out: dict[str, Any] = {"sensing": {"noise": self.noise}}
        if self.schedule is not None:
            out["obstacles"] = {"schedule": self.schedule}
        return out

    def entries(self) -> int:
        return sum(len(v) for v in (self.schedule or {}).values())


@dataclass(frozen=True)
class Space:
    """The perturbation space of one scenario (and case): ``dims`` coordinates in [0, 1] each."""

    teams: tuple[ObstacleTeam, ...]
    slots: int  # obstacle entries a point places at most
    times: tuple[float, float]  # s
    speeds: tuple[float, float]  # m/s
    noise: tuple[float, float]  # m; lo == hi: not searched
    seeds: tuple[int, int]  # first seed, how many; 1: not searched
    bottom: float  # m, the mission space's lowest y
    top: float  # m, its highest

    @property
    def team_gene(self) -> bool:
        return len(self.teams) > 1

    @property
    def per_slot(self) -> int:
        return 3 + self.team_gene

    @property
    def dims(self) -> int:
        return self.slots * self.per_slot + (self.noise[1] > self.noise[0]) + (self.seeds[1] > 1)

    def describe(self) -> dict[str, Any]:
        """The space as plain data (for the report)."""
        return {"dims": self.dims, "slots": self.slots, "teams": [{**t.__dict__, "x_range": list(t.x_range)} for t in self.teams],
                "times_s": list(self.times), "speeds_m_s": list(self.speeds), "noise_m": list(self.noise),
                "seeds": list(self.seeds), "obstacle_gap": f"{GAP:g} x (r_a + r_b)"}

    def candidate(self, point: Sequence[float]) -> Candidate:
        """The run at ``point`` (``dims`` numbers, each clipped to [0, 1])."""
        u = np.clip(np.asarray(point, dtype=float), 0.0, 1.0)
        if u.shape != (self.dims,):
            raise ValueError(f"point: expected {self.dims} numbers, got shape {u.shape}")
        k = self.slots * self.per_slot
        genes = u[:k].reshape(self.slots, self.per_slot)
        rest = list(u[k:])
        noise = self.noise[0]
        if self.noise[1] > self.noise[0]:
            noise = _scaled(rest.pop(0), *self.noise, _DIGITS["noise"])
        seed = self.seeds[0]
        if self.seeds[1] > 1:
            seed += min(int(rest.pop(0) * self.seeds[1]), self.seeds[1] - 1)
        if not self.teams:
            return Candidate(None, noise, seed)
        rows = []  # (t, x, speed, team index) of every slot
        for g in genes:
            team = min(int(g[3] * len(self.teams)), len(self.teams) - 1) if self.team_gene else 0
            rows.append((_scaled(g[0], *self.times, _DIGITS["t"]), _scaled(g[1], *self.teams[team].x_range, _DIGITS["x"]),
                         _scaled(g[2], *self.speeds, _DIGITS["speed"]), team))
        kept = self._feasible(sorted(rows, key=lambda r: r[0]))
        schedule: dict[str, list[list[float]]] = {t.name: [] for t in self.teams}
        for t, x, speed, team in kept:
            schedule[self.teams[team].name].append([t, x, speed])
        return Candidate(schedule, noise, seed, dropped=len(rows) - len(kept))

    def _feasible(self, rows: list[tuple[float, float, float, int]]) -> list[tuple[float, float, float, int]]:
        """The entries of ``rows`` (in time order) kept: none too close to one kept before, pools not exceeded."""
        kept: list[tuple[float, float, float, int]] = []
        cols = np.empty((0, 4))  # t, x, speed, radius of those kept
        ends = np.empty(0)  # when each kept one frees its pool member (s)
        teams = np.empty(0, dtype=int)
        for t, x, speed, team in rows:
            r = self.teams[team].radius
            row = np.array([[t, x, speed, r]])
            if len(kept):
                gaps = crossing_gaps(np.repeat(row, len(kept), axis=0), cols, self.bottom, self.top)
                if np.any(gaps <= GAP * (r + cols[:, 3])):
                    continue
                busy = np.sum((teams == team) & (cols[:, 0] <= t) & (ends > t))
                if busy + 1 > self.teams[team].count:
                    continue
            kept.append((t, x, speed, team))
            cols = np.vstack([cols, row])
            ends = np.append(ends, t + float(crossing_time(r, speed, self.bottom, self.top)) + FREE_AFTER)
            teams = np.append(teams, team)
        return kept


def _scaled(u: float, lo: float, hi: float, digits: int) -> float:
    """``lo + u (hi - lo)`` rounded to ``digits`` decimals, kept within [lo, hi] (the bounds themselves at the ends)."""
    return min(max(round(lo + float(u) * (hi - lo), digits), lo), hi)


def stream_slots(scenario: Scenario) -> int:
    """Entries the scenario's random stream makes per obstacles team (its schedule's, if it has one)."""
    cfg = scenario.obstacles or Obstacles()
    if cfg.rate <= 0 or cfg.stop_time <= cfg.start_time:
        return 0
    return math.ceil((cfg.stop_time - cfg.start_time) * cfg.rate - 1e-9)


def space_of(scenario: Scenario, *, noise: tuple[float, float] | None = None, seeds: int = SEEDS) -> Space:
    """The perturbation space of a loaded scenario (case applied).

    ``noise``: the range of noise levels searched (default: the lowest and the highest level of the file's
    base and cases); ``seeds``: how many start placement seeds, from the scenario's own seed on. A scenario
    whose agents all start at given poses and that has no noise to draw searches no seed.

    Raises ``ValueError`` (one line) when there is nothing to search.
    """
    cfg = scenario.obstacles or Obstacles()  # an obstacles team without the table streams by its defaults
    minx, miny, maxx, maxy = scenario.region.bounds
    teams = tuple(ObstacleTeam(t.name, float(t.radius if t.radius is not None else _spec_radius(t.model)), t.count,
                               _x_range(cfg.edge_margin, t.radius if t.radius is not None else _spec_radius(t.model),
                                        minx, maxx))
                  for t in scenario.teams if t.behaviour == "obstacles")
    if cfg.schedule is not None:
        slots = sum(len(v) for v in cfg.schedule.values())
        times = (0.0, max((e[0] for v in cfg.schedule.values() for e in v), default=0.0))
    else:
        slots = stream_slots(scenario) * len(teams)
        times = (cfg.start_time, cfg.stop_time)
    if not slots:
        teams, times = (), (0.0, 0.0)
    levels = noise if noise is not None else file_noise_levels(scenario)
    placed = any(t.start_region is not None for t in scenario.teams)
    seed_count = seeds if (placed or levels[1] > 0) else 1
    space = Space(teams=teams, slots=slots, times=(float(times[0]), float(times[1])),
                  speeds=(SLOWEST * cfg.speed, cfg.speed) if slots else (0.0, 0.0),
                  noise=(float(levels[0]), float(levels[1])), seeds=(scenario.scenario.seed, seed_count),
                  bottom=miny, top=maxy)
    if space.dims == 0:
        raise ValueError(f"{scenario.name}{f' case {scenario.case}' if scenario.case else ''}: nothing to search "
                         "(no obstacle stream, one noise level, and no start placed from a seed)")
    return space


def _x_range(edge_margin: float, radius: float, minx: float, maxx: float) -> tuple[float, float]:
    # the same expressions as ObstacleStream's schedule check, so that its ends pass it exactly
    return (minx + edge_margin + radius, maxx - edge_margin - radius)


def _spec_radius(model: str) -> float:
    from covmj.specs import SPECS

    return SPECS[model].radius


def file_noise_levels(scenario: Scenario) -> tuple[float, float]:
    """The lowest and the highest ``sensing.noise`` of the scenario's file: its base and every case."""
    levels = [scenario.sensing.noise]
    if scenario.path:
        for case in (None, *scenario.cases):
            levels.append(load_scenario(scenario.path, case=case).sensing.noise)
    return min(levels), max(levels)
