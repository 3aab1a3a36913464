"""What every behaviour shares: the tick context and a path follower."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np
from covmj.control.coverage import ConvexRegion


@dataclass
class Tick:
    """What a behaviour sees at one control tick.

    | field      | shape            | meaning                                                        |
    |------------|------------------|----------------------------------------------------------------|
    | t          | -                | simulated time (s)                                             |
    | dt         | -                | control period (s)                                             |
    | estimates  | (n, 2)           | shared noisy positions (paper Assumption 3)                   |
    | views      | (n, n, 2) / None | per-observer estimates when Assumption 3 is dropped            |
    | poses      | (n, 3)           | true poses x, y, yaw (for odometry and bookkeeping only)       |
    | region     | -                | the mission space, a validated ``coverage.ConvexRegion``       |
    """

    t: float
    dt: float
    estimates: np.ndarray
    poses: np.ndarray
    region: ConvexRegion
    rng: np.random.Generator
    views: np.ndarray | None = None
    teleport: Callable[[int, float, float, float, float, float], None] | None = None

    def view_of(self, observer: int) -> np.ndarray:
        """Positions of all agents as ``observer`` sees them."""
        return self.estimates if self.views is None else self.views[observer]


class Behaviour:
    """What every team's behaviour provides; the defaults suit a team that always cooperates.

    Subclasses set ``kind`` and implement ``preferred``; they override ``groups`` for on-off members
    and ``cooperation`` for agents that ignore others.
    """

    kind = "behaviour"
    converged_at: float | None = None  # coverage teams: when they first converged (phase 1 -> 2)

    def __init__(self, name: str, agents: np.ndarray) -> None:
        self.name = name
        self.agents = np.asarray(agents, dtype=int)

    def preferred(self, tick: Tick) -> np.ndarray:
        """Preferred velocities (k, 2) of the team's agents at this tick."""
        raise NotImplementedError

    def groups(self) -> list[str]:
        """The group of each member now (the taxonomy's intra/intergroup)."""
        return [self.name] * len(self.agents)

    def cooperation(self, cooperates: np.ndarray, groups: list[str]) -> None:
        """Edit the (n, n) matrix ``cooperates[i, j]`` (i takes part in avoiding j); default: all cooperate."""

    def metrics(self) -> dict:
        """Use-case metrics for the summary."""
        return {}


def saturate(v: np.ndarray, max_speed: np.ndarray | float) -> np.ndarray:
    """Clip the norm of each row of ``v`` at ``max_speed``."""
    speed = np.linalg.norm(v, axis=-1)
    limit = np.broadcast_to(np.asarray(max_speed, dtype=float), speed.shape)
    scale = np.where(speed > limit, limit / np.maximum(speed, 1e-300), 1.0)
    return v * scale[..., None]


def go_to(position: np.ndarray, target: np.ndarray, speed: float, gain: float = 2.0) -> np.ndarray:
    """Velocity toward ``target``: proportional near it, ``speed`` far from it."""
    return saturate(gain * (np.asarray(target) - np.asarray(position)), speed)


def resample(path: np.ndarray, step: float) -> np.ndarray:
    """Return the polyline ``path`` resampled at spacing ``step`` (vertices kept)."""
    path = np.asarray(path, dtype=float)
    out = [path[:1]]
    for a, b in zip(path[:-1], path[1:]):
        length = float(np.hypot(*(b - a)))
        k = max(1, int(np.ceil(length / step)))
        out.append(a + (b - a) * (np.arange(1, k + 1) / k)[:, None])
    return np.vstack(out)


@dataclass
class PathFollower:
    """Follow a polyline point by point: each point must be passed within ``tolerance``.

    Points are visited in order even after an avoidance manoeuvre pushed the agent off the path, so a
    sweep path is traced completely (what the swept-area metric needs). A point the agent has not got
    closer to for ``stall_time`` seconds (blocked by others or by the border) is given up, so a
    follower never waits forever; ``skipped`` counts them.
    """

    path: np.ndarray
    speed: float
    tolerance: float
    dt: float = 0.05
    stall_time: float = 5.0
    index: int = 0
    skipped: int = 0
    _best: float = field(default=np.inf, repr=False)
    _stalled: float = field(default=0.0, repr=False)

    def __post_init__(self) -> None:
        self.path = resample(self.path, self.tolerance)

    @property
    def done(self) -> bool:
        return self.index >= len(self.path)

    def _advance(self) -> None:
        self.index += 1
        self._best, self._stalled = np.inf, 0.0

    def velocity(self, position: np.ndarray) -> np.ndarray:
        while not self.done and np.hypot(*(self.path[self.index] - position)) < self.tolerance:
            self._advance()
        if self.done or self.index == len(self.path) - 1:
            return go_to(position, self.path[-1], self.speed)
        distance = float(np.hypot(*(self.path[self.index] - position)))
        if distance < self._best - 1e-3:
            self._best, self._stalled = distance, 0.0
        else:
            self._stalled += self.dt
            if self._stalled >= self.stall_time:
                self.skipped += 1
                self._advance()
        direction = self.path[min(self.index, len(self.path) - 1)] - position
        return direction / max(np.hypot(*direction), 1e-12) * self.speed
