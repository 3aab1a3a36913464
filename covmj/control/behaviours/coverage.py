"""Voronoi (CVT) coverage of a team, paper §3.1: every member drives toward its cell's centroid."""

from __future__ import annotations

import numpy as np

from covmj.control import coverage
from covmj.control.behaviours.base import Behaviour, Tick
from covmj.scenario import Coverage


class ConvergenceClock:
    """Say when a team first converged: all |c - p| below a distance for a hold time (phase 1 -> 2)."""

    def __init__(self, distance: float, hold: float) -> None:
        self.distance, self.hold = distance, hold
        self.since: float | None = None
        self.converged_at: float | None = None

    def update(self, t: float, gaps: np.ndarray) -> None:
        if self.converged_at is not None:
            return
        if len(gaps) and float(np.max(gaps)) < self.distance:
            self.since = t if self.since is None else self.since
            if t - self.since >= self.hold - 1e-9:
                self.converged_at = t
        else:
            self.since = None


class CoverageBehaviour(Behaviour):
    """A coverage team. Subclasses choose who the generators are (``covering``, ``generator_positions``)."""

    kind = "coverage"

    def __init__(self, name: str, agents: np.ndarray, max_speeds: np.ndarray, params: Coverage) -> None:
        super().__init__(name, agents)
        self.max_speeds = np.asarray(max_speeds, dtype=float)
        self.params = params
        self.clock = ConvergenceClock(params.converged_distance, params.converged_hold)
        self.last_state: coverage.CoverageState | None = None

    @property
    def converged_at(self) -> float | None:
        return self.clock.converged_at

    # --- who covers -------------------------------------------------------------------------
    def covering(self) -> np.ndarray:
        """Mask over ``agents`` of the members that are generators now (all, for plain coverage)."""
        return np.ones(len(self.agents), dtype=bool)

    def generator_positions(self, positions: np.ndarray) -> np.ndarray:
        """Generators of the team's tessellation from all agents' positions (n, 2)."""
        return positions[self.agents[self.covering()]]

    # --- control ----------------------------------------------------------------------------
    def coverage_velocities(self, tick: Tick) -> np.ndarray:
        """Eq. (2) for the covering members, (k, 2); zero rows for the others."""
        members = np.flatnonzero(self.covering())
        v = np.zeros((len(self.agents), 2))
        if len(members) == 0:
            return v
        ids = self.agents[members]
        if tick.views is None:
            state = coverage.coverage_state(tick.estimates[ids], tick.region)
            centroids, masses, points = state.centroids, state.masses, state.points
            self.last_state = state
        else:
            # Footnote 2 of the paper: every robot tessellates its own view; cells may overlap.
            centroids, points, masses = np.empty((len(ids), 2)), np.empty((len(ids), 2)), np.empty(len(ids))
            for k, i in enumerate(ids):
                state = coverage.coverage_state(tick.views[i][ids], tick.region)
                centroids[k], masses[k], points[k] = state.centroids[k], state.masses[k], state.points[k]
        v[members] = coverage.coverage_velocity(points, centroids, masses, self.params.gain,
                                                self.max_speeds[members],
                                                mass_normalized=not self.params.mass_weighted)
        self.clock.update(tick.t, np.linalg.norm(centroids - points, axis=1))
        return v

    def preferred(self, tick: Tick) -> np.ndarray:
        return self.coverage_velocities(tick)
