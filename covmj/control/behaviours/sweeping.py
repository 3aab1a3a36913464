"""Hybrid coverage by pairs (paper §4.3): pairs deploy as one entity, then sweep their fixed cell.

Phase 1: each pair is one generator (the midpoint of its members); the members drive toward their
cell's centroid side by side (offset ± ``pair_offset`` / 2 along x), avoiding each other and the
other pairs. Phase 2 (at convergence): the CVT is fixed and, in each cell, the first member follows
an inward spiral and the second back-and-forth passes (``sweeping.patterns``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np
from shapely.geometry import Polygon

from covmj.control import coverage, sweep
from covmj.control.behaviours.base import Checks, PathFollower, RunSeries, Setup, TeamSpec, Tick, go_to
from covmj.control.behaviours.coverage import Coverage, CoverageBehaviour
from covmj.control.behaviours.view import View, padded

_PATTERNS = {"spiral": sweep.spiral_path, "boustrophedon": sweep.boustrophedon_path}
_LABELS = {"spiral": "spiral", "boustrophedon": "back-and-forth"}
# Paper Fig. 4 right: each pair in its colours, the first member's set and the second's (red/blue, ...).
MEMBER_COLOURS = (((215, 40, 40), (140, 60, 190), (245, 130, 20)), ((40, 90, 220), (225, 200, 20), (40, 160, 60)))
DONE = ((150, 150, 150), 0.6)  # a robot whose path is done fades that far toward grey


@dataclass(frozen=True)
class Sweeping:
    """The scenario's ``[sweeping]`` table."""

    pass_spacing: float = 0.1  # m between spiral rings / back-and-forth passes
    speed: float = 0.15  # m/s along the sweep path
    waypoint_tolerance: float = 0.03  # m
    pair_offset: float = 0.2  # m between the two members of a pair while deploying
    overhang: float = 0.005  # m the footprint reaches past the cell border, so tracking leaves no gaps
    patterns: tuple[str, ...] = ("spiral", "boustrophedon")  # per pair member
    give_way: bool = True  # a member that finished its path gives way (the others ignore it); false: α = 0.5 for all
    deploy_by_law: bool = False  # true: members deploy by [coverage].law toward their offset centroid (eq. (2)
    # with the pair's cell mass under law = "gradient"); false: straight toward it at gain coverage.gain (covmj's)


class PairSweepingBehaviour(CoverageBehaviour):
    kind = "pair_sweeping"
    section, config = "sweeping", Sweeping

    @classmethod
    def check(cls, config: Sweeping, teams: Sequence[TeamSpec], region: Polygon, checks: Checks) -> None:
        for name in ("pass_spacing", "waypoint_tolerance", "pair_offset"):
            checks.length(getattr(config, name), f"sweeping.{name}")
        checks.speed(config.speed, "sweeping.speed")
        checks.length(config.overhang, "sweeping.overhang", zero=True)
        checks.require(len(config.patterns) >= 1, "sweeping.patterns",
                       "expected one pattern per pair member (at least one), got an empty array")
        minx, miny, maxx, maxy = region.bounds
        span = (len(config.patterns) - 1) * config.pair_offset  # a pair deploys side by side across it
        checks.require(span < min(maxx - minx, maxy - miny), "sweeping.pair_offset",
                       f"expected the pair's span ({len(config.patterns)} - 1) x pair_offset = {span:g} m to fit "
                       f"across the mission space ({min(maxx - minx, maxy - miny):g} m)")
        for team in cls.own(teams):  # closer passes only repeat the footprint (and cost memory as 1/spacing^2)
            checks.require(config.pass_spacing >= team.radius / 10, "sweeping.pass_spacing",
                           f"expected at least a tenth of the footprint radius ({team.radius / 10:g} m), got "
                           f"{config.pass_spacing:g}")
        for m, pattern in enumerate(config.patterns):
            checks.require(pattern in _PATTERNS, f"sweeping.patterns[{m}]",
                           f"expected 'spiral' or 'boustrophedon', got {pattern!r}")
        for team in cls.own(teams):
            checks.require(team.count % len(config.patterns) == 0, f"teams[{team.index}].count",
                           f"expected a multiple of the group size {len(config.patterns)}, got {team.count}")

    @classmethod
    def view(cls, config: Sweeping, count: int) -> View:
        size = len(config.patterns)
        members = tuple(MEMBER_COLOURS[m % size % 2][m // size % len(MEMBER_COLOURS[0])] for m in range(count))
        legend = tuple(dict.fromkeys((_LABELS[p], MEMBER_COLOURS[k % 2][0]) for k, p in enumerate(config.patterns)))
        return View(faded={"done": DONE}, members=members, legend=legend)

    @classmethod
    def build(cls, setup: Setup) -> "PairSweepingBehaviour":
        return cls(setup.name, setup.agents, setup.max_speeds, setup.radii[setup.agents], setup.coverage,
                   setup.config)

    def __init__(self, name: str, agents: np.ndarray, max_speeds: np.ndarray, radii: np.ndarray,
                 params: Coverage, sweeping: Sweeping) -> None:
        super().__init__(name, agents, max_speeds, params)
        self.sweeping = sweeping
        self.size = len(sweeping.patterns)
        self.pairs = np.arange(len(self.agents)).reshape(-1, self.size)  # member k of pair j: pairs[j, k]
        self.radii = np.asarray(radii, dtype=float)
        offsets = (np.arange(self.size) - (self.size - 1) / 2) * sweeping.pair_offset
        self.offsets = np.stack([offsets, np.zeros(self.size)], axis=1)
        self.followers: list[PathFollower] | None = None
        self.cells: list | None = None
        self._drawn_cells: dict[str, np.ndarray] = {}
        self._first_members = self.agents[self.pairs[:, 0]]  # each pair's cell is drawn in its first member's colour
        self.sweep_started_at: float | None = None
        self.patterns = [sweeping.patterns[k % self.size] for k in range(len(self.agents))]

    def groups(self) -> list[str]:
        # §4.3: the six robots form one covering team that subdivides into pairs; all of its contacts,
        # within a pair or between pairs, are intragroup (collision scenarios (3) and (6) of Fig. 1).
        return [self.name] * len(self.agents)

    def generator_positions(self, positions: np.ndarray) -> np.ndarray:
        return positions[self.agents][self.pairs].mean(axis=1)

    def _start_sweeping(self, tick: Tick, generators: np.ndarray) -> None:
        self.cells = coverage.voronoi_cells(generators, tick.region)
        self.followers = []
        for k in range(len(self.agents)):
            cell = self.cells[k // self.size]
            r = float(self.radii[k])
            path = _PATTERNS[self.patterns[k]](cell, r, self.sweeping.pass_spacing, offset=max(r - self.sweeping.overhang, 0.0))
            self.followers.append(PathFollower(path, self.sweeping.speed, self.sweeping.waypoint_tolerance, dt=tick.dt))
        self.sweep_started_at = tick.t
        rings = [np.asarray(c.exterior.coords) if not c.is_empty else np.zeros((0, 2)) for c in self.cells]
        self._drawn_cells = {"cells": padded(rings), "cell_agents": self._first_members}

    def cooperation(self, cooperates: np.ndarray, groups: list[str]) -> None:
        # A robot that finished its path gives way: robots still sweeping ignore it (it takes α = 1),
        # so a finished robot parked on its partner's remaining path cannot block it.
        if self.followers is None or not self.sweeping.give_way:
            return
        done = np.array([f.done for f in self.followers])
        if done.any() and not done.all():
            cooperates[np.ix_(self.agents[~done], self.agents[done])] = False

    @property
    def sweep_done(self) -> bool:
        return self.followers is not None and all(f.done for f in self.followers)

    def preferred(self, tick: Tick) -> np.ndarray:
        estimates = tick.estimates[self.agents]
        generators = estimates[self.pairs].mean(axis=1)
        v = np.zeros((len(self.agents), 2))
        if self.followers is None:
            state = coverage.coverage_state(generators, tick.region)
            self.last_state = state
            self.clock.update(tick.t, np.linalg.norm(state.centroids - state.points, axis=1))
            if self.sweeping.deploy_by_law:
                # member k of pair j is pairs[j, k] = j * size + k: targets and masses row by row
                targets = (state.centroids[:, None, :] + self.offsets[None]).reshape(-1, 2)
                masses = np.repeat(state.masses, self.size)
                v = coverage.law_velocity(estimates, targets, masses, float(self.params.gain), self.max_speeds,
                                          self.params.law)
            else:
                for j, members in enumerate(self.pairs):
                    for k, m in enumerate(members):
                        target = state.centroids[j] + self.offsets[k]
                        v[m] = go_to(estimates[m], target, self.max_speeds[m], self.params.gain)
            if self.converged_at is not None:
                self._start_sweeping(tick, state.points)
            return v
        for k, follower in enumerate(self.followers):
            v[k] = follower.velocity(estimates[k])
        return v

    def states(self) -> list[str]:
        if self.followers is None:
            return ["covering"] * len(self.agents)
        return ["done" if f.done else p for f, p in zip(self.followers, self.patterns)]

    def drawn(self) -> dict[str, np.ndarray]:
        if self.followers is None:  # deploying: one generator per pair, its members' midpoint
            return {"generators": self.agents[self.pairs], "cell_agents": self._first_members}
        sweeping = np.array([not f.done for f in self.followers])
        return {**self._drawn_cells, "footprints": self.agents[sweeping]}

    def metrics(self, run: RunSeries) -> dict:
        out = {"sweep_started_at": self.sweep_started_at, "sweep_done": self.sweep_done, "patterns": self.patterns}
        if self.sweep_started_at is not None:
            out["swept_fraction"] = self._swept_fractions(run)
        return out

    def _swept_fractions(self, run: RunSeries) -> dict[str, float]:
        """Fraction of the mission space each pattern's robots swept with their footprint since the sweep began."""
        after = run.t >= self.sweep_started_at
        fractions = {}
        for pattern in dict.fromkeys(self.patterns):
            members = [self.agents[k] for k in range(len(self.agents)) if self.patterns[k] == pattern]
            paths = [run.poses[after, i, :2].astype(float) for i in members]
            # A set's members are of one model; 0.5 mm simplification keeps this fast on long runs.
            fraction = sweep.swept_fraction(paths, float(run.radii[members[0]]), run.region, tolerance=5e-4)
            fractions[pattern] = round(fraction, 6)
        return fractions
