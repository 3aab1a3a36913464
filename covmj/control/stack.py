"""The control stack: from the true state at a tick's start to the tick's plan, with no physics in it.

``ControlStack.plan(state, overrides)`` is the paper's controller layer for one control tick, in order:
sensing (noisy estimates, Assumption 3 or per-observer views) -> behaviours (each team's preferred
velocities and groups) -> cooperation (who avoids whom, α) -> avoidance (ORCA with the S_AHV polygons,
or the preferred velocities straight through without avoidance). It returns a ``TickPlan``: plain arrays
that the plant tracks and that the labelling, recording and listeners read; nothing is kept mid-tick for
anyone to read back. The stack owns the run's random generator after placement (sensing, behaviours'
draws), so a seed gives one run whatever plant is below.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np

from covmj.control import coverage, orca, sensing, taxonomy
from covmj.control.avoidance import AvoidanceSetup, Radii
from covmj.control.behaviours import Behaviour, Tick
from covmj.geometry import ConvexPolygon
from covmj.plant import PlantState

__all__ = ["ControlStack", "Sensing", "TickPlan"]


@dataclass(frozen=True)
class TickPlan:
    """What the control stack decided for one tick.

    | field      | shape            | meaning                                                             |
    |------------|------------------|---------------------------------------------------------------------|
    | t          | -                | time of the tick's start (s)                                        |
    | estimates  | (n, 2)           | shared noisy positions (m)                                          |
    | views      | (n, n, 2) / None | per-observer estimates without Assumption 3                         |
    | v_pref     | (n, 2)           | the behaviours' preferred velocities (m/s)                          |
    | v_safe     | (n, 2)           | what goes to tracking: ORCA's velocities, or v_pref without avoidance |
    | groups     | (n,)             | each agent's group now (on-off members change group)                |
    | cooperates | -                | ``taxonomy.Cooperation``: i takes part in avoiding j                  |
    | outcome    | (n,) / None      | ORCA's LP outcome per agent (``orca.LP2_SOLVED`` ...); None without avoidance |
    | phase      | -                | 1 before the primary coverage team first converged, 2 after          |
    """

    t: float
    estimates: np.ndarray
    views: np.ndarray | None
    v_pref: np.ndarray
    v_safe: np.ndarray
    groups: list[str]
    cooperates: taxonomy.Cooperation
    outcome: np.ndarray | None
    phase: int


@dataclass(frozen=True)
class Sensing:
    """The sensing model: noise amplitude (m) and whether all observers share one estimate (Assumption 3)."""

    noise: float
    shared: bool = True


class ControlStack:
    """Sensing, behaviours, cooperation and avoidance for one run (module docstring).

    Args:
        behaviours: one per team, in team order.
        rng: the run's generator (after placement drew from it).
        mission_space: validated once.
        ctrl_dt: control period (s).
        sensing: the sensing model.
        setup: the ORCA setup (built whether or not it runs: its radii and speeds describe the run).
        avoid: False runs without collision avoidance (the paper's "no collision avoidance" runs): the
            preferred velocities go straight to tracking.
        radii: what the avoidance radii are made of (for noise changes); alphas: (α toward cooperative,
            α toward non-cooperative agents); inflate_by_noise: the radii follow the noise amplitude.
    """

    def __init__(self, behaviours: Sequence[Behaviour], rng: np.random.Generator, mission_space: ConvexPolygon,
                 ctrl_dt: float, sensing: Sensing, setup: AvoidanceSetup, avoid: bool, radii: Radii,
                 alphas: tuple[float, float] = (0.5, 1.0), inflate_by_noise: bool = True) -> None:
        self.behaviours = list(behaviours)
        self.primary = next((b for b in self.behaviours if b.covers), None)  # its generators give H and the phase
        self.rng = rng
        self.mission_space = mission_space
        self.ctrl_dt = float(ctrl_dt)
        self.sensing = sensing
        self.setup = setup
        self.avoid = bool(avoid)
        self.radii = radii
        self.alphas = alphas
        self.inflate_by_noise = inflate_by_noise
        self.n = len(radii.footprint)

    # ------------------------------------------------------------------ the tick
    def plan(self, state: PlantState, overrides: Mapping[int, np.ndarray] | None = None) -> TickPlan:
        """The plan of the tick starting in ``state``; ``overrides``: behaviour index -> (k, 2) velocities that
        replace that team's preferred ones (``check_overrides`` makes them from team names)."""
        poses = state.poses
        estimates, views = self._sense(poses)
        v_pref, groups = self._behave(state, estimates, views, overrides or {})
        cooperates = self._cooperation(groups)
        if self.avoid:
            v_safe, outcome = self._avoid(state, estimates, views, v_pref, cooperates)
        else:
            v_safe, outcome = v_pref.copy(), None
        return TickPlan(t=state.t, estimates=estimates, views=views, v_pref=v_pref, v_safe=v_safe, groups=groups,
                        cooperates=cooperates, outcome=outcome, phase=self.phase)

    def _sense(self, poses: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        """Shared estimates (n, 2) and, without Assumption 3, per-observer views (n, n, 2)."""
        noise = self.sensing.noise
        estimates = sensing.observe(poses[:, :2], self.rng, noise)
        if self.sensing.shared:
            return estimates, None
        views = sensing.observe(poses[:, :2], self.rng, noise, shared=False)
        own = np.arange(self.n)
        views[own, own] = estimates  # an observer's view of itself is its own estimate
        return estimates, views

    def _behave(self, state: PlantState, estimates: np.ndarray, views: np.ndarray | None,
                overrides: Mapping[int, np.ndarray]) -> tuple[np.ndarray, list[str]]:
        """Every team's preferred velocities (n, 2) and every agent's group now."""
        tick = Tick(t=state.t, dt=self.ctrl_dt, estimates=estimates, poses=state.poses, region=self.mission_space,
                    rng=self.rng, views=views)
        v_pref = np.zeros((self.n, 2))
        groups: list[str] = [""] * self.n
        for k, b in enumerate(self.behaviours):
            v_pref[b.agents] = b.preferred(tick)
            if k in overrides:
                v_pref[b.agents] = overrides[k]
            for i, g in zip(b.agents, b.groups()):
                groups[i] = g
        return v_pref, groups

    def _cooperation(self, groups: list[str]) -> taxonomy.Cooperation:
        """[i, j] true when i takes part in avoiding j; no (n, n) array while all cooperate."""
        cooperates = taxonomy.Cooperation(self.n)
        for b in self.behaviours:
            b.cooperation(cooperates, groups)
        return cooperates

    def _avoid(self, state: PlantState, estimates: np.ndarray, views: np.ndarray | None, v_pref: np.ndarray,
               cooperates: taxonomy.Cooperation) -> tuple[np.ndarray, np.ndarray]:
        """ORCA's velocities and LP outcomes; agents that cooperate with nobody keep their own velocity."""
        setup = self.setup
        alpha = taxonomy.responsibility(cooperates, *self.alphas)
        editors = [b for b in self.behaviours if b.edits_responsibility()]  # e.g. recharging's away_share
        parked = state.parked
        if parked.any() or editors:
            if np.ndim(alpha) == 0:
                alpha = taxonomy.responsibility(cooperates.matrix(), *self.alphas)
            for b in editors:
                b.responsibility(alpha)
            alpha[:, parked] = 0.0  # parked obstacles are out of the game
        polygons = setup.rotated(state.poses[:, 2])  # S_AHV turns with the robot's heading
        p, velocities = setup.parameters, state.velocities
        if views is None:
            v, outcome = orca.new_velocities_with_outcomes(p, estimates, velocities, v_pref, alpha, polygons)
        else:
            v, outcome = np.empty_like(v_pref), np.zeros(self.n, dtype=np.int8)
            for i in range(self.n):  # every observer solves with its own view (footnote 2 of the paper)
                vi, oi = orca.new_velocities_with_outcomes(p, views[i], velocities, v_pref, alpha, polygons)
                v[i], outcome[i] = vi[i], oi[i]
        non_reactive = cooperates.non_reactive()  # obstacles: they follow their own velocity
        v[non_reactive] = v_pref[non_reactive]
        return v, outcome

    # ------------------------------------------------------------------ what the stack knows
    @property
    def phase(self) -> int:
        """1 before the primary coverage team first converged, 2 after (paper §2.1)."""
        return 1 if self.primary is None or self.primary.converged_at is None else 2

    def check_overrides(self, preferred: Mapping[str, Any]) -> dict[int, np.ndarray]:
        """Map team names to behaviour indices; check each array's shape (one-line ValueError)."""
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

    def behaviour(self, team: str) -> Behaviour:
        """The behaviour of team ``team`` (ValueError naming the teams when there is none)."""
        for b in self.behaviours:
            if b.name == team:
                return b
        raise ValueError(f"team: unknown team {team!r} (teams: {', '.join(b.name for b in self.behaviours)})")

    def states(self) -> tuple[str, ...]:
        """What each agent is doing now ("covering", "charging", "obstacle", ...)."""
        states: list[str] = [""] * self.n
        for b in self.behaviours:
            for i, label in zip(b.agents, b.states()):
                states[i] = label
        return tuple(states)

    def batteries(self) -> np.ndarray | None:
        """Battery levels of the agents that have one, in team order (None when no team has batteries)."""
        levels = [battery for b in self.behaviours if (battery := b.batteries()) is not None]
        return np.concatenate(levels) if levels else None

    def drawn(self) -> dict[str, Mapping[str, np.ndarray]]:
        """What each team shows in a video at this tick (``Behaviour.drawn``), by team name."""
        return {b.name: b.drawn() for b in self.behaviours}

    def coverage_cost(self, positions: np.ndarray) -> tuple[float, float]:
        """H of the primary team's generators at ``positions`` (n, 2) and its hexagon lower bound (nan, nan
        without a coverage team or generator)."""
        if self.primary is None:
            return math.nan, math.nan
        generators = self.primary.generator_positions(positions)
        if len(generators) == 0:
            return math.nan, math.nan
        return coverage.cost(generators, self.mission_space), coverage.lower_bound(self.mission_space, len(generators))

    def set_sensing_noise(self, level: float) -> None:
        """Use noise amplitude ``level`` (m) from the next tick on; ORCA's noise margin follows it."""
        if not (isinstance(level, (int, float, np.floating)) and math.isfinite(level) and level >= 0):
            raise ValueError(f"level: expected a number >= 0, got {level!r}")
        self.sensing = Sensing(noise=float(level), shared=self.sensing.shared)
        self.radii = self.radii.with_sensing(level, self.inflate_by_noise)
        if self.inflate_by_noise:
            self.setup = self.setup.with_radii(self.radii)
