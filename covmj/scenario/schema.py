"""The scenario's sections as frozen dataclasses: what each key means, its default and unit.

The behaviours' own tables (``[recharging]``, ``[sweeping]``, ...) are not listed here: each behaviour
class in ``covmj.control.behaviours.REGISTRY`` names its ``section`` and its ``config`` dataclass, and
``Scenario.sections`` holds the ones a file gave. ``scenario.section(Recharging)`` (typed) or
``scenario.recharging`` reads one; None when the file has no such table. ``[coverage]`` is the one
behaviour table every scenario has (the coverage law all coverage kinds share), so it is a field.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, Mapping, TypeVar, overload

from shapely.geometry import Polygon

from covmj.control.behaviours import REGISTRY, Coverage
from covmj.specs import SPECS

Vec2 = tuple[float, float]
Pose = tuple[float, float, float]
T = TypeVar("T")

BEHAVIOURS = tuple(REGISTRY)  # the kinds a team's ``behaviour`` may name


class ScenarioError(ValueError):
    """A scenario file (or override) is invalid; the message names the file and the key."""


# Defaults are what a user gets when a key is left out; units in the comments.


@dataclass(frozen=True)
class ScenarioInfo:
    name: str = ""
    description: str = ""
    duration: float = 60.0  # s of simulated time
    seed: int = 0  # default seed when the caller gives none


@dataclass(frozen=True)
class Physics:
    sim_dt: float = 0.002  # s, physics step (MuJoCo's timestep; the kinematic plant's integration step)
    ctrl_dt: float = 0.05  # s, control period; an integer multiple of sim_dt
    walls: bool = False  # physical walls along the mission-space border
    # the plant (covmj.plant.PLANTS): MuJoCo bodies, or the paper's kinematics (no bodies; overlaps count)
    plant: Literal["mujoco", "kinematic"] = "mujoco"


@dataclass(frozen=True)
class MissionSpace:
    polygon: tuple[Vec2, ...] = ()  # convex polygon vertices (m)


@dataclass(frozen=True)
class Sensing:
    noise: float = 0.0  # m, maximum amplitude of the uniform-in-disc position noise
    shared_estimates: bool = True  # paper Assumption 3: one estimate per robot, shared by all


@dataclass(frozen=True)
class Avoidance:
    enabled: bool = True  # false: preferred velocities go straight to tracking
    time_horizon: float = 2.0  # s, ORCA τ between agents
    time_horizon_obst: float = 0.5  # s, ORCA τ against the mission-space border
    neighbor_dist: float = 2.0  # m
    max_neighbors: int = 10
    alpha_cooperative: float = 0.5  # responsibility toward cooperative agents
    alpha_noncooperative: float = 1.0  # responsibility toward non-cooperative agents
    nonholonomic: bool = True  # S_AHV constraints and ε-enlarged radii for differential drives
    time_to_heading: float = 0.4  # s, T of the holonomic tracking controller
    tracking_error: float = 0.01  # m, ε allowed for differential drives
    safety_margin: float = 0.005  # m added to every radius
    inflate_by_noise: bool = True  # add the sensing noise amplitude to every radius
    border_margin: float = 0.0  # m kept between a footprint and the mission-space border (< 0: may overhang)
    soft_border: bool = False  # true: infeasible avoidance lets a footprint (not a centre) overhang the virtual border
    evade_noncooperative: bool = True  # plan ahead against agents that ignore the avoider (false: ORCA alone)
    evasion_horizon: float = 12.0  # s, how far ahead the evasion planner looks (long: dead ends show late)
    evasion_counts_cooperative: bool = True  # the planner's plans also must not drive into cooperative neighbours
    evasion_cooperative_horizon: float = 4.0  # s, how far ahead those neighbours count (they react: not long)


@dataclass(frozen=True)
class Team:
    name: str
    model: str
    count: int = 1
    behaviour: str = "coverage"
    max_speed: float | None = None  # m/s, defaults to the model's spec
    radius: float | None = None  # m, obstacles only
    start_region: tuple[Vec2, ...] | None = None  # polygon to sample start positions in
    start_poses: tuple[Pose, ...] | None = None  # explicit (x, y, yaw) per agent
    start_yaw: float | None = None  # rad for sampled starts; None = random
    fidelity: str = "full"  # "planar": the diff drive's planar variant (assets/<model>/<model>_planar.xml)


def agent_radius(team: Team) -> float:
    """Footprint radius of one agent of ``team`` (m)."""
    return team.radius if team.radius is not None else SPECS[team.model].radius


@dataclass(frozen=True)
class Scenario:
    """A validated scenario. ``path`` and ``case`` say where it came from.

    ``sections`` maps a behaviour table's name (``"recharging"``) to its config (``Recharging``), for the
    tables the file gave; read one with ``section(Recharging)`` or ``scenario.recharging`` (None if absent).
    """

    scenario: ScenarioInfo
    mission_space: MissionSpace
    teams: tuple[Team, ...]
    physics: Physics = field(default_factory=Physics)
    sensing: Sensing = field(default_factory=Sensing)
    avoidance: Avoidance = field(default_factory=Avoidance)
    coverage: Coverage = field(default_factory=Coverage)
    sections: Mapping[str, Any] = field(default_factory=dict)
    cases: tuple[str, ...] = ()
    path: str = ""
    case: str | None = None

    @property
    def name(self) -> str:
        return self.scenario.name or Path(self.path).stem

    @property
    def duration(self) -> float:
        return self.scenario.duration

    @property
    def region(self) -> Polygon:
        return Polygon(self.mission_space.polygon)

    @overload
    def section(self, which: type[T]) -> T | None: ...

    @overload
    def section(self, which: str) -> Any: ...

    def section(self, which: Any) -> Any:
        """The behaviour table ``which`` (its name, or its config class), or None if the file has none."""
        name = which if isinstance(which, str) else _section_of(which)
        if name in _FIELDS:
            return getattr(self, name)
        if name not in behaviour_sections():
            raise KeyError(f"{name!r}: no behaviour reads such a table (known: {', '.join(all_sections())})")
        return self.sections.get(name)

    def __getattr__(self, name: str) -> Any:
        # Only reached when normal lookup fails: the behaviour tables by name (scenario.recharging).
        if not name.startswith("_") and name in behaviour_sections():
            return self.__dict__.get("sections", {}).get(name)
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    def replace(self, **changes: Any) -> "Scenario":
        """A copy with fields, or behaviour tables by name (``obstacles=Obstacles(...)``, None removes), changed."""
        tables = {k: changes.pop(k) for k in list(changes) if k in behaviour_sections()}
        if tables:
            sections = {**changes.get("sections", self.sections), **tables}
            changes["sections"] = {k: v for k, v in sections.items() if v is not None}
        return dataclasses.replace(self, **changes)


_FIELDS = frozenset(f.name for f in dataclasses.fields(Scenario))
SECTIONS: dict[str, type] = {  # every top-level table but [[teams]] and [cases], with its dataclass
    "scenario": ScenarioInfo, "physics": Physics, "mission_space": MissionSpace, "sensing": Sensing,
    "avoidance": Avoidance,
}


def behaviour_sections() -> dict[str, type]:
    """The behaviours' own tables that are not ``Scenario`` fields, name -> config, from the registry."""
    return {cls.section: cls.config for cls in REGISTRY.values()
            if cls.section is not None and cls.config is not None and cls.section not in _FIELDS}


def all_sections() -> dict[str, type]:
    """Every table a scenario file may hold but [[teams]] and [cases]: the fixed ones and the registry's."""
    return {**SECTIONS, **{cls.section: cls.config for cls in REGISTRY.values()
                           if cls.section is not None and cls.config is not None}}


def _section_of(config: type) -> str:
    for name, cls in all_sections().items():
        if cls is config:
            return name
    raise KeyError(f"{getattr(config, '__name__', config)!r}: no behaviour reads a table of this type")
