"""Voronoi (CVT) coverage of a team, paper §3.1: every member drives toward its cell's centroid."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from covmj.control import coverage
from covmj.control.behaviours.base import Behaviour, RunSeries, Setup, Tick


@dataclass(frozen=True)
class Coverage:
    """The scenario's ``[coverage]`` table (every coverage-based behaviour reads it)."""

    gain: float = 1.0  # k of the coverage law, saturated at the agent's speed
    law: Literal["centroid", "gradient"] = "centroid"  # centroid: v = k (c - p), k in 1/s; gradient: the
    # paper's eq. (2), v = 2 k M (c - p), k in 1/(m^2 s)
    converged_distance: float = 0.02  # m, max |c - p| for the team to count as converged
    converged_hold: float = 1.0  # s the criterion must hold before phase 2 starts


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
    section, config = "coverage", Coverage
    covers = True
    state = "covering"

    @classmethod
    def build(cls, setup: Setup) -> "CoverageBehaviour":
        return cls(setup.name, setup.agents, setup.max_speeds, setup.coverage)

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
        v[members] = coverage.law_velocity(points, centroids, masses, float(self.params.gain),
                                           self.max_speeds[members], self.params.law)
        self.clock.update(tick.t, np.linalg.norm(centroids - points, axis=1))
        return v

    def preferred(self, tick: Tick) -> np.ndarray:
        return self.coverage_velocities(tick)

    def drawn(self) -> dict[str, np.ndarray]:
        # Each covering member is one generator (a video tessellates their true positions).
        return {"generators": self.agents[self.covering()][:, None]}

    def metrics(self, run: RunSeries) -> dict:
        offset = centroid_offset(self, run)
        return {} if offset is None else {"centroid_offset": offset}


def centroid_offset(team: CoverageBehaviour, run: RunSeries) -> dict | None:
    """Paper §3.3: with ORCA, a converged team stays off its centroids by at most (r′ᵢ + r′ⱼ)/2.

    Read at the run's last tick on true positions, over the members covering then, whether or not the team
    met its convergence test (a test tighter than the bound would make the check hold by construction):
    ``max_m`` the largest |cᵢ − pᵢ|, ``bound_m`` the worst case, max (r′ᵢ + r′ⱼ)/2 over two of them;
    ``within``: max_m ≤ bound_m; ``converged``: the team met its test during the run.
    None when fewer than two members cover or ORCA's radii are unknown.
    """
    members = team.agents[team.covering()]
    if getattr(run, "avoidance_radii", None) is None or len(members) < 2 or not len(run.t):
        return None
    points = run.poses[-1, members, :2].astype(float)
    state = coverage.coverage_state(points, run.region)
    offset = float(np.max(np.linalg.norm(state.centroids - state.points, axis=1)))
    r = np.sort(np.asarray(run.avoidance_radii, dtype=float)[members])
    bound = float(r[-1] + r[-2]) / 2.0
    return {"max_m": round(offset, 6), "bound_m": round(bound, 6), "within": offset <= bound,
            "converged": team.converged_at is not None}
