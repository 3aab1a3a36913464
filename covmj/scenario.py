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
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, Mapping, Union, get_args, get_origin

from shapely.geometry import Point, Polygon

from covmj.paths import scenarios_dir
from covmj.specs import SPECS

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python 3.10 only
    import tomli as tomllib

Vec2 = tuple[float, float]
Pose = tuple[float, float, float]

BEHAVIOURS = ("coverage", "recharging", "pair_sweeping", "crossing", "obstacles", "idle")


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


@dataclass(frozen=True)
class Coverage:
    gain: float = 1.0  # 1/s, k of the coverage law v = k (c - p), saturated at the agent's speed
    mass_weighted: bool = False  # true: the paper's eq. (2), v = 2 k M (c - p) (k in 1/(m^2 s))
    converged_distance: float = 0.02  # m, max |c - p| for the team to count as converged
    converged_hold: float = 1.0  # s the criterion must hold before phase 2 starts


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
class Recharging:
    charging_area: tuple[Vec2, ...] = ()  # polygon inside the mission space (m)
    capacity: float = 1.0  # battery units
    drain_per_meter: float = 0.1  # units per m travelled
    drain_per_second: float = 0.005  # units per s spent sensing (running coverage)
    critical_level: float = 0.3  # units; below it the robot leaves to recharge
    charge_rate: float = 0.05  # units per s at the charging area
    initial_levels: tuple[float, ...] = ()  # per robot of the recharging team
    return_tolerance: float = 0.03  # m; back at the leaving point within it -> rejoin
    travel_fraction: float = 1.0  # away robots drive at this fraction of their top speed, in (0, 1]


@dataclass(frozen=True)
class Sweeping:
    pass_spacing: float = 0.1  # m between spiral rings / back-and-forth passes
    speed: float = 0.15  # m/s along the sweep path
    waypoint_tolerance: float = 0.03  # m
    pair_offset: float = 0.2  # m between the two members of a pair while deploying
    overhang: float = 0.005  # m the footprint reaches past the cell border, so tracking leaves no gaps
    patterns: tuple[str, ...] = ("spiral", "boustrophedon")  # per pair member


@dataclass(frozen=True)
class Crossing:
    roadmap_team: str = ""  # team whose Voronoi graph is the roadmap
    start_time: float | None = None  # s; None = when roadmap_team's coverage converges
    latest_start: float | None = None  # s; with start_time None: start then even if not converged
    goals: tuple[Vec2, ...] = ()  # one per crossing robot (m)
    speed: float = 0.5  # m/s along the roadmap
    goal_tolerance: float = 0.15  # m
    waypoint_tolerance: float = 0.15  # m
    replan_period: float = 1.0  # s between replanning on the current Voronoi graph


@dataclass(frozen=True)
class Obstacles:
    rate: float = 0.5  # obstacles injected per s
    speed: float = 0.08  # m/s, bottom to top
    start_time: float = 0.0  # s
    stop_time: float = 20.0  # s; injection stops then
    edge_margin: float = 0.1  # m kept from the side borders at entry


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

    def team(self, name: str) -> Team:
        for team in self.teams:
            if team.name == name:
                return team
        raise KeyError(name)

    def replace(self, **changes: Any) -> "Scenario":
        return dataclasses.replace(self, **changes)


_SECTIONS: dict[str, type] = {
    "scenario": ScenarioInfo,
    "physics": Physics,
    "mission_space": MissionSpace,
    "sensing": Sensing,
    "avoidance": Avoidance,
    "coverage": Coverage,
    "recharging": Recharging,
    "sweeping": Sweeping,
    "crossing": Crossing,
    "obstacles": Obstacles,
}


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


# --------------------------------------------------------------------------------------------
# Typed construction: keys and types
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
            raise ScenarioError(f"{where}: {key}: expected one of {get_args(hint)}, got {value!r}")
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
    info, ph, av, se, co = s.scenario, s.physics, s.avoidance, s.sensing, s.coverage
    _positive(info.duration, where, "scenario.duration")
    _require(info.seed >= 0, where, "scenario.seed", f"expected an integer >= 0, got {info.seed}")
    _positive(ph.sim_dt, where, "physics.sim_dt")
    _positive(ph.ctrl_dt, where, "physics.ctrl_dt")
    ratio = ph.ctrl_dt / ph.sim_dt
    _require(abs(ratio - round(ratio)) < 1e-6 and round(ratio) >= 1, where, "physics.ctrl_dt",
             f"expected an integer multiple of physics.sim_dt = {ph.sim_dt:g}, got {ph.ctrl_dt:g}")
    region = convex_polygon(s.mission_space.polygon, where, "mission_space.polygon")
    _non_negative(se.noise, where, "sensing.noise")
    for name in ("time_horizon", "time_horizon_obst", "evasion_horizon", "neighbor_dist",
                 "time_to_heading"):
        _positive(getattr(av, name), where, f"avoidance.{name}")
    for name in ("tracking_error", "safety_margin"):
        _non_negative(getattr(av, name), where, f"avoidance.{name}")
    _require(av.max_neighbors >= 0, where, "avoidance.max_neighbors", f"expected >= 0, got {av.max_neighbors}")
    for name in ("alpha_cooperative", "alpha_noncooperative"):
        value = getattr(av, name)
        _require(0 <= value <= 1, where, f"avoidance.{name}", f"expected a number in [0, 1], got {value:g}")
    _positive(co.gain, where, "coverage.gain")
    _positive(co.converged_distance, where, "coverage.converged_distance")
    _non_negative(co.converged_hold, where, "coverage.converged_hold")

    names = [t.name for t in s.teams]
    for k, team in enumerate(s.teams):
        _check_team(team, k, s, region, where)
        _require(names.count(team.name) == 1, where, f"teams[{k}].name", f"duplicate team name {team.name!r}")
    smallest = min(agent_radius(t) for t in s.teams) 
    _require(av.border_margin > -smallest, where, "avoidance.border_margin",
             f"expected a number > -{smallest:g} (minus the smallest footprint radius), got {av.border_margin:g}")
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


def _check_use_cases(s: Scenario, region: Polygon, where: str) -> None:
    behaviours = {t.behaviour for t in s.teams}
    needs = {"recharging": "recharging", "pair_sweeping": "sweeping", "crossing": "crossing",
             "obstacles": "obstacles"}
    for behaviour, section in needs.items():
        if behaviour in behaviours:
            _require(getattr(s, section) is not None, where, section,
                     f"missing table: teams with behaviour {behaviour!r} need [{section}]")
    if s.recharging is not None and "recharging" in behaviours:
        rc = s.recharging
        area = convex_polygon(rc.charging_area, where, "recharging.charging_area")
        _require(region.buffer(1e-9).contains(area), where, "recharging.charging_area",
                 "expected a polygon inside the mission space")
        for name in ("capacity", "charge_rate"):
            _positive(getattr(rc, name), where, f"recharging.{name}")
        for name in ("drain_per_meter", "drain_per_second", "return_tolerance"):
            _non_negative(getattr(rc, name), where, f"recharging.{name}")
        _require(0 < rc.travel_fraction <= 1, where, "recharging.travel_fraction",
                 f"expected a fraction in (0, 1], got {rc.travel_fraction:g}")
        _require(0 <= rc.critical_level < rc.capacity, where, "recharging.critical_level",
                 f"expected a level in [0, capacity = {rc.capacity:g}), got {rc.critical_level:g}")
        count = sum(t.count for t in s.teams if t.behaviour == "recharging")
        _require(len(rc.initial_levels) == count, where, "recharging.initial_levels",
                 f"expected {count} levels (one per recharging robot), got {len(rc.initial_levels)}")
        for m, level in enumerate(rc.initial_levels):
            _require(0 <= level <= rc.capacity, where, f"recharging.initial_levels[{m}]",
                     f"expected a level in [0, {rc.capacity:g}], got {level:g}")
    if s.sweeping is not None and "pair_sweeping" in behaviours:
        sw = s.sweeping
        for name in ("pass_spacing", "speed", "waypoint_tolerance", "pair_offset"):
            _positive(getattr(sw, name), where, f"sweeping.{name}")
        _non_negative(sw.overhang, where, "sweeping.overhang")
        for m, pattern in enumerate(sw.patterns):
            _require(pattern in ("spiral", "boustrophedon"), where, f"sweeping.patterns[{m}]",
                     f"expected 'spiral' or 'boustrophedon', got {pattern!r}")
        for k, team in enumerate(s.teams):
            if team.behaviour == "pair_sweeping":
                _require(team.count % len(sw.patterns) == 0, where, f"teams[{k}].count",
                         f"expected a multiple of the group size {len(sw.patterns)}, got {team.count}")
    if s.crossing is not None and "crossing" in behaviours:
        cr = s.crossing
        roadmap = [t for t in s.teams if t.name == cr.roadmap_team]
        _require(bool(roadmap) and roadmap[0].behaviour in ("coverage", "recharging"), where,
                 "crossing.roadmap_team", f"expected the name of a coverage team, got {cr.roadmap_team!r}")
        count = sum(t.count for t in s.teams if t.behaviour == "crossing")
        _require(len(cr.goals) == count, where, "crossing.goals",
                 f"expected {count} goals (one per crossing robot), got {len(cr.goals)}")
        for m, (x, y) in enumerate(cr.goals):
            _require(region.contains(Point(x, y)), where, f"crossing.goals[{m}]",
                     f"goal ({x:g}, {y:g}) is not inside the mission space")
        for name in ("speed", "goal_tolerance", "waypoint_tolerance", "replan_period"):
            _positive(getattr(cr, name), where, f"crossing.{name}")
        if cr.start_time is not None:
            _non_negative(cr.start_time, where, "crossing.start_time")
        if cr.latest_start is not None:
            _non_negative(cr.latest_start, where, "crossing.latest_start")
    if s.obstacles is not None and "obstacles" in behaviours:
        ob = s.obstacles
        _non_negative(ob.rate, where, "obstacles.rate")
        _positive(ob.speed, where, "obstacles.speed")
        _non_negative(ob.start_time, where, "obstacles.start_time")
        _non_negative(ob.edge_margin, where, "obstacles.edge_margin")
        _require(ob.stop_time >= ob.start_time, where, "obstacles.stop_time",
                 f"expected >= obstacles.start_time = {ob.start_time:g}, got {ob.stop_time:g}")
        minx, miny, maxx, maxy = region.bounds
        for k, team in enumerate(s.teams):
            if team.behaviour != "obstacles":
                continue
            r = agent_radius(team)
            crossing_time = (maxy - miny + 4 * r) / ob.speed
            # at most this many are on their way at once (injection ends at stop_time)
            needed = math.ceil(ob.rate * min(crossing_time + 1.0, ob.stop_time - ob.start_time)) + 1
            _require(team.count >= needed, where, f"teams[{k}].count",
                     f"a pool of {team.count} obstacles is too small for rate {ob.rate:g}/s and a "
                     f"{crossing_time:.0f} s crossing; expected >= {needed}")


def bundled_scenarios() -> list[Path]:
    """Return the bundled scenario files, sorted by name."""
    return sorted(scenarios_dir().glob("*.toml"))


__all__ = [
    "Avoidance", "Coverage", "Crossing", "MissionSpace", "Obstacles", "Physics", "Recharging", "Scenario",
    "ScenarioError", "ScenarioInfo", "Sensing", "Sweeping", "Team", "agent_radius", "bundled_scenarios",
    "convex_polygon", "load_scenario", "resolve_path", "scenario_from_dict",
]

