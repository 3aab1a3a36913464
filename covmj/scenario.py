"""Scenario files: TOML in, a validated, frozen ``Scenario`` out.

A scenario file is data, never code. Every table maps onto one frozen dataclass below; an unknown key,
a wrong type or a bad value is a ``ScenarioError`` (a ``ValueError``) whose one-line message names the
file and the key, e.g. ``recharging.toml: avoidance.time_horizon: expected a number > 0, got -1``.
The format is documented in ``docs/scenarios.md``.

Named ``[cases.<name>]`` tables override parts of the file: a case is deep-merged onto the base
before validation, so a case is checked exactly like the base file.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import sys
import types
import typing
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, Mapping, Sequence, Union, get_args, get_origin

from shapely.geometry import Point, Polygon

from covmj.control.behaviours import REGISTRY, Coverage, Crossing, Obstacles, Recharging, Sweeping, TeamSpec
from covmj.paths import scenarios_dir
from covmj.specs import SPECS

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python 3.10 only
    import tomli as tomllib

Vec2 = tuple[float, float]
Pose = tuple[float, float, float]

BEHAVIOURS = tuple(REGISTRY)  # the kinds a team's ``behaviour`` may name


class ScenarioError(ValueError):
    """A scenario file (or override) is invalid; the message names the file and the key."""


# --------------------------------------------------------------------------------------------
# The sections. Defaults are what a user gets when a key is left out; units in the comments.
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ScenarioInfo:
    name: str = ""
    description: str = ""
    duration: float = 60.0  # s of simulated time
    seed: int = 0  # default seed when the caller gives none


@dataclass(frozen=True)
class Physics:
    sim_dt: float = 0.002  # s, MuJoCo timestep
    ctrl_dt: float = 0.05  # s, control period; an integer multiple of sim_dt
    walls: bool = False  # physical walls along the mission-space border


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
    soft_border: bool = False  # true: when avoidance is infeasible, overstep the (virtual) border, not hit agents
    evade_noncooperative: bool = True  # plan ahead against agents that ignore the avoider (false: ORCA alone)
    evasion_horizon: float = 12.0  # s, how far ahead the evasion planner looks (long: dead ends show late)
    # Anti-squeeze trials (covmj.control.squeeze), off: measured no better (docs/reproduction.md, "Collision study")
    share_evasion: bool = False  # cooperative neighbours of an evading robot take the larger share of avoidance
    evasion_share: float = 0.8  # that share, α of the neighbour toward the evader, in [0.5, 1)
    yield_in_lp3: bool = False  # no coverage pull for the close cooperative neighbours of a robot in LP3


@dataclass(frozen=True)
class Team:
    name: str
    model: str
    count: int = 1
    behaviour: str = "coverage"
    cooperative: bool = True
    max_speed: float | None = None  # m/s, defaults to the model's spec
    radius: float | None = None  # m, obstacles only
    start_region: tuple[Vec2, ...] | None = None  # polygon to sample start positions in
    start_poses: tuple[Pose, ...] | None = None  # explicit (x, y, yaw) per agent
    start_yaw: float | None = None  # rad for sampled starts; None = random


@dataclass(frozen=True)
class Scenario:
    """A validated scenario. ``path`` and ``case`` say where it came from."""

    scenario: ScenarioInfo
    mission_space: MissionSpace
    teams: tuple[Team, ...]
    physics: Physics = field(default_factory=Physics)
    sensing: Sensing = field(default_factory=Sensing)
    avoidance: Avoidance = field(default_factory=Avoidance)
    coverage: Coverage = field(default_factory=Coverage)
    recharging: Recharging | None = None
    sweeping: Sweeping | None = None
    crossing: Crossing | None = None
    obstacles: Obstacles | None = None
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

    def replace(self, **changes: Any) -> "Scenario":
        return dataclasses.replace(self, **changes)


_SECTIONS: dict[str, type] = {
    "scenario": ScenarioInfo,
    "physics": Physics,
    "mission_space": MissionSpace,
    "sensing": Sensing,
    "avoidance": Avoidance,
    # the behaviours' own tables, from the registry
    **{cls.section: cls.config for cls in REGISTRY.values() if cls.section is not None and cls.config is not None},
}
# Every behaviour table is a field of Scenario (typed there for users); the registry says which exist.
assert set(_SECTIONS) <= {f.name for f in dataclasses.fields(Scenario)}, "a registered section lacks a Scenario field"


# --------------------------------------------------------------------------------------------
# Loading
# --------------------------------------------------------------------------------------------


def resolve_path(path: str | Path) -> Path:
    """Find a scenario by path, or by name among the bundled ones (``recharging`` -> recharging.toml)."""
    candidate = Path(path)
    if candidate.is_file():
        return candidate
    bundled = scenarios_dir() / candidate.name
    for option in (bundled, bundled.with_suffix(".toml")):
        if option.is_file():
            return option
    known = sorted(p.stem for p in scenarios_dir().glob("*.toml"))
    raise ScenarioError(f"{path}: no such scenario file (bundled scenarios: {', '.join(known)})")


def load_scenario(path: str | Path, case: str | None = None, **overrides: Any) -> Scenario:
    """Load and validate a scenario file.

    Args:
        path: a TOML file, or the name of a bundled scenario (``"recharging"``).
        case: the name of a ``[cases.<name>]`` table to merge onto the base.
        overrides: top-level tables (or ``duration`` / ``seed``) merged last, e.g.
            ``load_scenario("perturbation", case="ii", sensing={"noise": 0.02}, duration=10)``.
    """
    file = resolve_path(path)
    where = file.name
    try:
        raw = tomllib.loads(file.read_text())
    except tomllib.TOMLDecodeError as err:
        raise ScenarioError(f"{where}: not valid TOML: {err}") from None
    return scenario_from_dict(raw, where=where, case=case, path=str(file), **overrides)


def scenario_from_dict(raw: Mapping[str, Any], *, where: str = "<scenario>", case: str | None = None,
                       path: str = "", **overrides: Any) -> Scenario:
    """Validate a scenario given as nested dicts (what ``tomllib`` returns)."""
    data = copy.deepcopy(dict(raw))
    cases = data.pop("cases", {})
    if not isinstance(cases, dict):
        raise ScenarioError(f"{where}: cases: expected a table of named cases")
    if case is not None:
        if case not in cases:
            raise ScenarioError(f"{where}: case {case!r} not found (cases: {', '.join(cases) or 'none'})")
        if not isinstance(cases[case], dict):
            raise ScenarioError(f"{where}: cases.{case}: expected a table")
        if "cases" in cases[case]:
            raise ScenarioError(f"{where}: cases.{case}.cases: cases cannot be nested")
        data = _deep_merge(data, cases[case], where, f"cases.{case}")
    for key in ("duration", "seed"):
        if key in overrides:
            value = overrides.pop(key)
            if value is not None:
                data.setdefault("scenario", {})[key] = value
    data = _deep_merge(data, overrides, where, "override")
    _upgrade(data, where)

    allowed = set(_SECTIONS) | {"teams"}
    for key in data:
        if key not in allowed:
            raise ScenarioError(f"{where}: {key}: unknown table (expected one of {', '.join(sorted(allowed))})")
    built: dict[str, Any] = {}
    for key, cls in _SECTIONS.items():
        if key in data:
            built[key] = _build(cls, data[key], where, key)
    if "mission_space" not in built:
        raise ScenarioError(f"{where}: mission_space: missing table (expected mission_space.polygon)")
    if "scenario" not in built:
        built["scenario"] = ScenarioInfo()
    teams_raw = data.get("teams")
    if not isinstance(teams_raw, list) or not teams_raw:
        raise ScenarioError(f"{where}: teams: expected at least one [[teams]] table")
    built["teams"] = tuple(_build(Team, t, where, f"teams[{k}]") for k, t in enumerate(teams_raw))
    scenario = Scenario(**built, cases=tuple(cases), path=path, case=case)
    _check(scenario, where)
    return scenario


def _deep_merge(base: dict, extra: Mapping[str, Any], where: str, label: str) -> dict:
    out = dict(base)
    for key, value in extra.items():
        if key == "teams" and isinstance(value, dict):
            # A case overrides teams by name: [cases.x.teams.<team name>] key = value.
            teams = [dict(t) for t in out.get("teams", [])]
            for team_name, team_changes in value.items():
                matches = [t for t in teams if t.get("name") == team_name]
                if not matches or not isinstance(team_changes, dict):
                    raise ScenarioError(f"{where}: {label}.teams.{team_name}: no team of that name to override")
                matches[0].update(team_changes)
            out["teams"] = teams
        elif isinstance(value, Mapping) and isinstance(out.get(key), dict):
            out[key] = _deep_merge(out[key], value, where, f"{label}.{key}")
        else:
            out[key] = copy.deepcopy(value)
    return out


def _upgrade(data: dict, where: str) -> None:
    """Read deprecated keys into their new names (with one warning line each)."""
    coverage = data.get("coverage")
    if isinstance(coverage, dict) and "mass_weighted" in coverage:
        value = coverage.pop("mass_weighted")
        warnings.warn(f"{where}: coverage.mass_weighted is deprecated: write coverage.law = \"gradient\" "
                      f"(was true) or \"centroid\" (was false)", FutureWarning, stacklevel=4)
        if not isinstance(value, bool):
            raise ScenarioError(f"{where}: coverage.mass_weighted: expected true or false, got {_describe(value)}")
        if "law" in coverage:
            raise ScenarioError(f"{where}: coverage.mass_weighted: give coverage.law alone (it replaces this key)")
        coverage["law"] = "gradient" if value else "centroid"


# --------------------------------------------------------------------------------------------
# Typed construction: keys and types
#
# Kept by hand rather than with pydantic 2: TOML gives arrays where the dataclasses hold tuples, which
# pydantic's strict mode rejects and its lax mode accepts together with "1" for 1.0 and 1 for true; and
# its errors (several lines, its own wording) would need rewriting into our one-line "FILE: KEY:
# expected ..." messages. The ~50 lines below do both directly.
# --------------------------------------------------------------------------------------------


def _build(cls: type, table: Any, where: str, key: str) -> Any:
    if not isinstance(table, dict):
        raise ScenarioError(f"{where}: {key}: expected a table, got {_describe(table)}")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    for name in table:
        if name not in fields:
            raise ScenarioError(
                f"{where}: {key}.{name}: unknown key (expected one of {', '.join(fields)})")
    values = {}
    for name, f in fields.items():
        if name in table:
            values[name] = _convert(table[name], hints[name], where, f"{key}.{name}")
        elif f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            raise ScenarioError(f"{where}: {key}.{name}: missing required key")
    return cls(**values)


def _convert(value: Any, hint: Any, where: str, key: str) -> Any:
    origin = get_origin(hint)
    if origin in (Union, types.UnionType):
        options = [a for a in get_args(hint) if a is not type(None)]
        return _convert(value, options[0], where, key)
    if hint is bool:
        if not isinstance(value, bool):
            raise ScenarioError(f"{where}: {key}: expected true or false, got {_describe(value)}")
        return value
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ScenarioError(f"{where}: {key}: expected an integer, got {_describe(value)}")
        return value
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise ScenarioError(f"{where}: {key}: expected a finite number, got {_describe(value)}")
        return float(value)
    if hint is str:
        if not isinstance(value, str):
            raise ScenarioError(f"{where}: {key}: expected a string, got {_describe(value)}")
        return value
    if origin is Literal:
        if value not in get_args(hint):
            raise ScenarioError(f"{where}: {key}: expected one of {', '.join(map(repr, get_args(hint)))}, "
                                f"got {_describe(value)}")
        return value
    if origin is tuple:
        args = get_args(hint)
        if not isinstance(value, list):
            raise ScenarioError(f"{where}: {key}: expected an array, got {_describe(value)}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_convert(v, args[0], where, f"{key}[{k}]") for k, v in enumerate(value))
        if len(value) != len(args):
            raise ScenarioError(f"{where}: {key}: expected {len(args)} numbers, got {len(value)}")
        return tuple(_convert(v, a, where, f"{key}[{k}]") for k, (v, a) in enumerate(zip(value, args)))
    raise TypeError(f"unsupported field type {hint!r}")  # a bug in this module, not in the file


def _describe(value: Any) -> str:
    if isinstance(value, dict):
        return "a table"
    if isinstance(value, list):
        return "an array"
    return repr(value)


# --------------------------------------------------------------------------------------------
# Values: ranges and cross-checks
# --------------------------------------------------------------------------------------------


def _require(ok: bool, where: str, key: str, message: str) -> None:
    if not ok:
        raise ScenarioError(f"{where}: {key}: {message}")


def _positive(value: float, where: str, key: str) -> None:
    _require(value > 0, where, key, f"expected a number > 0, got {value:g}")


def _non_negative(value: float, where: str, key: str) -> None:
    _require(value >= 0, where, key, f"expected a number >= 0, got {value:g}")


def convex_polygon(vertices: tuple[Vec2, ...], where: str, key: str) -> Polygon:
    """Return the polygon of ``vertices`` or raise naming ``key`` if it is not a valid convex polygon."""
    from covmj import geometry  # the one validator; imported here so this change stays inside the function

    try:
        return geometry.convex_polygon(vertices, key).polygon
    except ValueError as exc:
        raise ScenarioError(f"{where}: {exc}") from None


def _check(s: Scenario, where: str) -> None:
    info, physics, avoidance, coverage = s.scenario, s.physics, s.avoidance, s.coverage
    _positive(info.duration, where, "scenario.duration")
    _require(info.seed >= 0, where, "scenario.seed", f"expected an integer >= 0, got {info.seed}")
    _positive(physics.sim_dt, where, "physics.sim_dt")
    _positive(physics.ctrl_dt, where, "physics.ctrl_dt")
    ratio = physics.ctrl_dt / physics.sim_dt
    _require(abs(ratio - round(ratio)) < 1e-6 and round(ratio) >= 1, where, "physics.ctrl_dt",
             f"expected an integer multiple of physics.sim_dt = {physics.sim_dt:g}, got {physics.ctrl_dt:g}")
    region = convex_polygon(s.mission_space.polygon, where, "mission_space.polygon")
    _non_negative(s.sensing.noise, where, "sensing.noise")
    for name in ("time_horizon", "time_horizon_obst", "evasion_horizon", "neighbor_dist",
                 "time_to_heading"):
        _positive(getattr(avoidance, name), where, f"avoidance.{name}")
    for name in ("tracking_error", "safety_margin"):
        _non_negative(getattr(avoidance, name), where, f"avoidance.{name}")
    _require(avoidance.max_neighbors >= 0, where, "avoidance.max_neighbors",
             f"expected >= 0, got {avoidance.max_neighbors}")
    for name in ("alpha_cooperative", "alpha_noncooperative"):
        value = getattr(avoidance, name)
        _require(0 <= value <= 1, where, f"avoidance.{name}", f"expected a number in [0, 1], got {value:g}")
    _require(0.5 <= avoidance.evasion_share < 1, where, "avoidance.evasion_share",
             f"expected a number in [0.5, 1), got {avoidance.evasion_share:g}")
    _positive(coverage.gain, where, "coverage.gain")
    _positive(coverage.converged_distance, where, "coverage.converged_distance")
    _non_negative(coverage.converged_hold, where, "coverage.converged_hold")

    names = [t.name for t in s.teams]
    for k, team in enumerate(s.teams):
        _check_team(team, k, s, region, where)
        _require(names.count(team.name) == 1, where, f"teams[{k}].name", f"duplicate team name {team.name!r}")
    smallest = min(agent_radius(t) for t in s.teams) 
    _require(avoidance.border_margin > -smallest, where, "avoidance.border_margin",
             f"expected a number > -{smallest:g} (minus the smallest footprint radius), got {avoidance.border_margin:g}")
    _check_starts(s, region, where)
    _check_use_cases(s, region, where)


def _check_team(team: Team, k: int, s: Scenario, region: Polygon, where: str) -> None:
    key = f"teams[{k}]"
    _require(bool(team.name), where, f"{key}.name", "expected a non-empty name")
    _require(team.model in SPECS, where, f"{key}.model",
             f"unknown model {team.model!r} (expected one of {', '.join(sorted(SPECS))})")
    _require(team.behaviour in BEHAVIOURS, where, f"{key}.behaviour",
             f"unknown behaviour {team.behaviour!r} (expected one of {', '.join(BEHAVIOURS)})")
    _require(team.count >= 1, where, f"{key}.count", f"expected an integer >= 1, got {team.count}")
    if team.max_speed is not None:
        _positive(team.max_speed, where, f"{key}.max_speed")
        if team.model in SPECS:  # the tracking layer cannot go faster than the model (no silent clamping)
            top = SPECS[team.model].max_speed
            _require(team.max_speed <= top * (1 + 1e-9), where, f"{key}.max_speed",
                     f"expected at most the {team.model}'s top speed {top:.4g} m/s, got {team.max_speed:g}")
    if team.radius is not None:
        _require(team.model == "obstacle", where, f"{key}.radius", "only obstacle teams take a radius")
        _positive(team.radius, where, f"{key}.radius")
    if team.behaviour == "obstacles":
        _require(team.model == "obstacle", where, f"{key}.model", "the obstacles behaviour needs model 'obstacle'")
        return
    _require((team.start_region is None) != (team.start_poses is None), where, f"{key}.start_region",
             "expected exactly one of start_region and start_poses")
    if team.start_region is not None:
        start = convex_polygon(team.start_region, where, f"{key}.start_region")
        _require(region.buffer(1e-9).contains(start), where, f"{key}.start_region",
                 "expected a region inside the mission space")
    if team.start_poses is not None:
        _require(len(team.start_poses) == team.count, where, f"{key}.start_poses",
                 f"expected {team.count} poses (one per agent), got {len(team.start_poses)}")


def agent_radius(team: Team) -> float:
    """Footprint radius of one agent of ``team`` (m)."""
    return team.radius if team.radius is not None else SPECS[team.model].radius


def _check_starts(s: Scenario, region: Polygon, where: str) -> None:
    placed: list[tuple[str, Point, float]] = []
    for k, team in enumerate(s.teams):
        if team.start_poses is None:
            continue
        r = agent_radius(team)
        for m, (x, y, _) in enumerate(team.start_poses):
            key = f"teams[{k}].start_poses[{m}]"
            here = Point(x, y)
            _require(region.buffer(1e-9).contains(here.buffer(r, quad_segs=16)), where, key,
                     f"agent at ({x:g}, {y:g}) with radius {r:g} is not inside the mission space")
            for other_key, other, other_r in placed:
                _require(here.distance(other) >= r + other_r, where, key,
                         f"agent at ({x:g}, {y:g}) overlaps {other_key}")
            placed.append((key, here, r))


class _Checks:
    """The ``Checks`` a behaviour's ``check`` raises through: errors name this file."""

    def __init__(self, where: str) -> None:
        self.where = where

    def require(self, ok: bool, key: str, message: str) -> None:
        _require(ok, self.where, key, message)

    def positive(self, value: float, key: str) -> None:
        _positive(value, self.where, key)

    def non_negative(self, value: float, key: str) -> None:
        _non_negative(value, self.where, key)

    def polygon(self, vertices: Sequence[tuple[float, float]], key: str) -> Polygon:
        return convex_polygon(tuple(vertices), self.where, key)


def _check_use_cases(s: Scenario, region: Polygon, where: str) -> None:
    """Each behaviour the teams name checks its own table (the registry says which and how)."""
    specs = [TeamSpec(index=k, name=t.name, behaviour=t.behaviour, covers=REGISTRY[t.behaviour].covers,
                      count=t.count, radius=agent_radius(t)) for k, t in enumerate(s.teams)]
    checks = _Checks(where)
    for kind in dict.fromkeys(t.behaviour for t in s.teams):
        cls = REGISTRY[kind]
        config = getattr(s, cls.section) if cls.section is not None else None
        _require(cls.section is None or config is not None, where, str(cls.section),
                 f"missing table: teams with behaviour {kind!r} need [{cls.section}]")
        cls.check(config, specs, region, checks)


def bundled_scenarios() -> list[Path]:
    """Return the bundled scenario files, sorted by name."""
    return sorted(scenarios_dir().glob("*.toml"))


__all__ = [
    "Avoidance", "Coverage", "Crossing", "MissionSpace", "Obstacles", "Physics", "Recharging", "Scenario",
    "ScenarioError", "ScenarioInfo", "Sensing", "Sweeping", "Team", "agent_radius", "bundled_scenarios",
    "convex_polygon", "load_scenario", "resolve_path", "scenario_from_dict",
]

