"""What every behaviour shares: the tick context, the registry interface and a path follower.

A behaviour class declares what the scenario loader, the simulation and the recorder need from it:
``kind`` (the scenario's ``behaviour = "..."`` value), ``section`` and ``config`` (the scenario table it
reads and its frozen dataclass), ``check`` (the table's validation), ``requires`` and ``build`` (how it is
made from a scenario), ``metrics`` (its part of the summary) and ``view`` with ``drawn`` (what a video of
it shows, ``covmj.control.behaviours.view``). Defining the class registers it: ``REGISTRY`` maps each
``kind`` to its class, and nothing else lists them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, ClassVar, Mapping, Protocol, Sequence

import numpy as np
from shapely.geometry import Polygon

from covmj.control.behaviours.view import View
from covmj.geometry import ConvexPolygon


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
    | region     | -                | the mission space, a validated ``geometry.ConvexPolygon``     |
    """

    t: float
    dt: float
    estimates: np.ndarray
    poses: np.ndarray
    region: ConvexPolygon
    rng: np.random.Generator
    views: np.ndarray | None = None


class Checks(Protocol):
    """One-line scenario errors naming the file (bound by the loader) and the key."""

    def require(self, ok: bool, key: str, message: str) -> None: ...

    def positive(self, value: float, key: str) -> None: ...

    def non_negative(self, value: float, key: str) -> None: ...

    def polygon(self, vertices: Sequence[tuple[float, float]], key: str) -> Polygon: ...

    def in_range(self, value: float, key: str, low: float, high: float, **options: Any) -> float: ...

    def length(self, value: float, key: str, *, zero: bool = False) -> float:
        """A length in m, > 0 (>= 0 with ``zero``), within the scenario's limit."""

    def duration(self, value: float, key: str, *, zero: bool = True) -> float:
        """A time in s, >= 0 (> 0 without ``zero``), within the scenario's limit."""

    def speed(self, value: float, key: str) -> float:
        """A speed in m/s, > 0, within the scenario's limit."""


@dataclass(frozen=True)
class TeamSpec:
    """What a scenario says about one team, as a behaviour's ``check`` sees it."""

    index: int  # position in the scenario's [[teams]]
    name: str
    behaviour: str  # its kind
    covers: bool  # its behaviour is a coverage team's (it has generators)
    count: int
    radius: float  # footprint radius of one agent (m)


@dataclass(frozen=True)
class Setup:
    """What ``Behaviour.build`` gets: the team's agents and what the world knows about everybody.

    | field      | shape  | meaning                                                                |
    |------------|--------|------------------------------------------------------------------------|
    | name       | -      | the team's name                                                        |
    | agents     | (k,)   | global indices of its agents                                           |
    | max_speeds | (k,)   | speed limits of its agents (m/s)                                       |
    | radius     | -      | footprint radius of one of its agents (m)                              |
    | radii      | (n,)   | avoidance radii of all agents (m)                                      |
    | poses      | (n, 3) | start poses of all agents                                              |
    | region     | -      | the mission space (shapely)                                            |
    | coverage   | -      | the scenario's ``[coverage]`` table                                    |
    | config     | -      | the behaviour's own table (``section``), or None                       |
    | teams      | -      | behaviours already made, by team name (those ``requires`` named first) |
    """

    name: str
    agents: np.ndarray
    max_speeds: np.ndarray
    radius: float
    radii: np.ndarray
    poses: np.ndarray
    region: Polygon
    coverage: Any
    config: Any
    teams: Mapping[str, "Behaviour"]


@dataclass(frozen=True)
class RunSeries:
    """The whole run as recorded, for metrics computed at the end (swept area, settling).

    ``t`` (T,), ``poses`` (T, n, 3), ``v_safe`` (T, n, 2), ``cost`` and ``bound`` (T,) of the coverage team,
    ``radii`` (n,) footprint radii, ``region`` the mission space, ``coverage_agents`` the agents of the
    primary coverage team (None without one), ``avoidance_radii`` (n,) ORCA's radii r′ (None: unknown).
    """

    t: np.ndarray
    poses: np.ndarray
    v_safe: np.ndarray
    cost: np.ndarray
    bound: np.ndarray
    radii: np.ndarray
    region: Polygon
    coverage_agents: np.ndarray | None
    avoidance_radii: np.ndarray | None = None


#: kind -> class of every behaviour defined (``Behaviour.__init_subclass__`` fills it).
REGISTRY: dict[str, type["Behaviour"]] = {}


class Behaviour:
    """What every team's behaviour provides; the defaults suit a team that always cooperates.

    Subclasses set ``kind`` (and ``section``/``config`` when they read a scenario table), implement
    ``build`` and ``preferred``; they override ``groups`` for on-off members, ``cooperation`` for agents
    that ignore others, ``states`` to label what each member is doing, and ``metrics``.
    """

    kind: ClassVar[str] = "behaviour"
    section: ClassVar[str | None] = None  # the scenario table this behaviour reads, e.g. "recharging"
    config: ClassVar[type | None] = None  # the frozen dataclass of that table
    covers: ClassVar[bool] = False  # a coverage team: its generators define the run's coverage cost and phase
    reactive: ClassVar[bool] = True  # false: its agents follow their own velocity whatever others do (obstacles)
    starts_parked: ClassVar[bool] = False  # a pool: its agents wait far outside until the behaviour places them
    state: ClassVar[str] = "idle"  # the label of every member when ``states`` is not overridden
    converged_at: float | None = None  # coverage teams: when they first converged (phase 1 -> 2)

    def __init_subclass__(cls, **kwargs: Any) -> None:
        """Register a class that names its own ``kind`` (a subclass that inherits one is not a new kind)."""
        super().__init_subclass__(**kwargs)
        if "kind" in cls.__dict__:
            if cls.kind in REGISTRY:
                raise TypeError(f"behaviour kind {cls.kind!r} is defined twice: {REGISTRY[cls.kind].__qualname__} "
                                f"and {cls.__qualname__}")
            REGISTRY[cls.kind] = cls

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

    def edits_responsibility(self) -> bool:
        """True when ``responsibility`` would change α this tick (the simulation then builds the matrix)."""
        return False

    def responsibility(self, alpha: np.ndarray) -> None:
        """Edit the (n, n) matrix α (from ``cooperation`` and ``[avoidance]``) in place; default: keep it."""

    @classmethod
    def requires(cls, config: Any) -> tuple[str, ...]:
        """Names of the teams whose behaviours ``build`` needs made first."""
        return ()

    @classmethod
    def check(cls, config: Any, teams: Sequence[TeamSpec], region: Polygon, checks: Checks) -> None:
        """Validate the behaviour's table, given all the scenario's ``teams``; raise through ``checks``."""

    @classmethod
    def build(cls, setup: Setup) -> "Behaviour":
        """Make the team's behaviour from the scenario."""
        return cls(setup.name, setup.agents)

    @classmethod
    def own(cls, teams: Sequence[TeamSpec]) -> list[TeamSpec]:
        """The teams among ``teams`` that run this behaviour."""
        return [t for t in teams if t.behaviour == cls.kind]

    def states(self) -> list[str]:
        """What each member is doing now (recorded per tick, e.g. "covering", "charging")."""
        return [self.state] * len(self.agents)

    @classmethod
    def view(cls, config: Any, count: int) -> View:
        """How the team of ``count`` agents looks in a video, from the behaviour's table (``view.View``)."""
        return View()

    def drawn(self) -> Mapping[str, np.ndarray]:
        """What a video shows of the team at this tick beyond poses and states (names: ``view.DRAWN``)."""
        return {}

    def batteries(self) -> np.ndarray | None:
        """Battery levels of the members (recorded per tick), or None for a team without batteries."""
        return None

    def metrics(self, run: RunSeries) -> dict:
        """Use-case metrics for the summary, from the behaviour's state and the recorded run."""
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
