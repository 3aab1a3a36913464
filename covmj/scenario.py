"""Scenario files: TOML in, a validated, frozen ``Scenario`` out.

A scenario file is data, never code. Every table maps onto one frozen dataclass below; an unknown key,
a wrong type or a bad value is a ``ScenarioError`` (a ``ValueError``) whose one-line message names the
file and the key, e.g. ``recharging.toml: avoidance.time_horizon: expected a number > 0, got -1``.
The format is documented in ``docs/scenarios.md``.

Named ``[cases.<name>]`` tables override parts of the file: a case is deep-merged onto the base
before validation, so a case is checked exactly like the base file.
"""

from __future__ import annotations

import collections.abc
import copy
import dataclasses
import math
import numbers
import sys
import types
import typing
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, Mapping, Sequence, Union, get_args, get_origin

import numpy as np
from shapely.geometry import Point, Polygon

from covmj.control.behaviours import REGISTRY, Coverage, Crossing, Obstacles, Recharging, Sweeping, TeamSpec
from covmj.paths import model_xml, scenarios_dir
from covmj.specs import SPECS

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python 3.10 only
    import tomli as tomllib

Vec2 = tuple[float, float]
Pose = tuple[float, float, float]

BEHAVIOURS = tuple(REGISTRY)  # the kinds a team's ``behaviour`` may name

# Limits a scenario is checked against (docs/scenarios.md, "Limits", says how each was chosen).
MAX_FILE_BYTES = 1 << 20  # a scenario file is at most 1 MiB (the bundled ones are < 4 KiB)
MAX_NESTING = 32  # tables, arrays and dotted-key parts nested; tomllib recurses (a 200 KB a.a.a... key: ~24 GB)
MAX_AGENTS = 10_000  # agents in a scenario, all teams together
SIM_DT_MAX = 0.005  # s: above it, contacts between our models penetrate deeper and bounce (docs/scenarios.md)
SIM_DT_MIN = 1e-4  # s: below it, one simulated minute takes more than 600 000 physics steps
MAX_DURATION = 86_400.0  # s of simulated time: one day
OBSTACLE_RADIUS_MIN = 0.005  # m: smaller discs are below MuJoCo's contact margins
MAX_EXTENT = 1000.0  # m across the mission space: at 1e6 m, qhull's Voronoi cells fail at robot scale
DISC_PACKING = math.pi / (2 * math.sqrt(3))  # 0.9069: the densest packing of equal discs in the plane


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
    soft_border: bool = False  # true: infeasible avoidance lets a footprint (not a centre) overhang the virtual border
    evade_noncooperative: bool = True  # plan ahead against agents that ignore the avoider (false: ORCA alone)
    evasion_horizon: float = 12.0  # s, how far ahead the evasion planner looks (long: dead ends show late)
    evasion_counts_cooperative: bool = True  # the planner's plans also must not drive into cooperative neighbours
    evasion_cooperative_horizon: float = 4.0  # s, how far ahead those neighbours count (they react: not long)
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
    fidelity: str = "full"  # "planar": the diff drive's planar variant (assets/<model>/<model>_planar.xml)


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
    text = read_text(file, where)
    depth, line = nesting_depth(text)
    if depth > MAX_NESTING:  # checked before tomllib, whose recursion on deep input costs gigabytes
        raise ScenarioError(f"{where}: line {line}: nested {depth} deep (tables, arrays and dotted keys); "
                            f"expected at most {MAX_NESTING}")
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ScenarioError(f"{where}: not valid TOML: {err}") from None
    except RecursionError:
        raise ScenarioError(f"{where}: nested too deeply to read (expected at most {MAX_NESTING} levels)") from None
    return scenario_from_dict(raw, where=where, case=case, path=str(file), **overrides)


def read_text(file: Path, where: str) -> str:
    """The UTF-8 text of a scenario file, at most ``MAX_FILE_BYTES``; one-line errors naming ``where``."""
    try:
        with open(file, "rb") as f:
            data = f.read(MAX_FILE_BYTES + 1)  # never more, whatever the file claims to be
    except OSError as err:
        raise ScenarioError(f"{where}: cannot read the file: {err.strerror or err}") from None
    if len(data) > MAX_FILE_BYTES:
        raise ScenarioError(f"{where}: file too large (more than {MAX_FILE_BYTES} bytes = 1 MiB; "
                            "scenario files are a few KiB)")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as err:
        line = data[:err.start].count(b"\n") + 1
        raise ScenarioError(f"{where}: line {line}: not UTF-8 text (byte 0x{data[err.start]:02x} at offset "
                            f"{err.start}); scenario files are TOML, UTF-8 encoded") from None


def nesting_depth(text: str) -> tuple[int, int]:
    """Return how deep TOML ``text`` nests (brackets, braces and dotted-key parts) and the deepest line.

    A linear scan that skips strings and comments: cheap enough to run before parsing untrusted text.
    """
    levels: list[tuple[str, int]] = []  # open brackets, each with the depth inside it
    dots, in_key, line = 0, True, 1
    deepest, deepest_line = 0, 1
    i, n = 0, len(text)
    while i < n:
        c = text[i]
        base = levels[-1][1] if levels else 0
        if c in "\"'":
            quote = text[i:i + 3] if text[i:i + 3] in ('"""', "'''") else c
            i += len(quote)
            while i < n and text[i:i + len(quote)] != quote and (len(quote) == 3 or text[i] != "\n"):
                if c == '"' and text[i] == "\\":
                    i += 1  # skip the escaped character
                line += text[i] == "\n" if i < n else 0
                i += 1
            i += len(quote)
            continue
        if c == "#":
            while i < n and text[i] != "\n":
                i += 1
            continue
        if c == "\n":
            line += 1
            if not levels:
                dots, in_key = 0, True
        elif c == "." and in_key:
            dots += 1
        elif c == "=":
            in_key = False  # the key's dots stay: a table value nests below them
        elif c in "[{":
            levels.append((c, base + dots + 1))
            dots, in_key = 0, in_key if c == "[" else True  # a table header's brackets hold a key
        elif c in "]}" and levels:
            levels.pop()
            dots, in_key = 0, in_key if c == "]" else False
        elif c == "," and levels and levels[-1][0] == "{":
            dots, in_key = 0, True
        depth = (levels[-1][1] if levels else 0) + dots
        if depth > deepest:
            deepest, deepest_line = depth, line
        i += 1
    return deepest, deepest_line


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
    _check_counts(built["teams"], where)  # first: later checks and the world cost time per agent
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
    if origin in (dict, collections.abc.Mapping):  # a table of named values (obstacles.schedule: team -> entries)
        if not isinstance(value, dict):
            raise ScenarioError(f"{where}: {key}: expected a table, got {_describe(value)}")
        return {name: _convert(v, get_args(hint)[1], where, f"{key}.{name}") for name, v in value.items()}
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
    _require(info.seed >= 0, where, "scenario.seed", f"expected an integer >= 0, got {info.seed}")
    _require(SIM_DT_MIN <= physics.sim_dt <= SIM_DT_MAX, where, "physics.sim_dt",
             f"expected a physics step in [{SIM_DT_MIN:g}, {SIM_DT_MAX:g}] s (above {SIM_DT_MAX:g} s contacts between "
             f"our models penetrate and bounce; below {SIM_DT_MIN:g} s a run takes hours), got {physics.sim_dt:g}")
    _positive(physics.ctrl_dt, where, "physics.ctrl_dt")
    ratio = physics.ctrl_dt / physics.sim_dt
    _require(abs(ratio - round(ratio)) < 1e-6 and round(ratio) >= 1, where, "physics.ctrl_dt",
             f"expected an integer multiple of physics.sim_dt = {physics.sim_dt:g}, got {physics.ctrl_dt:g}")
    try:
        check_duration(info.duration, physics.ctrl_dt, "scenario.duration")
    except ValueError as err:
        raise ScenarioError(f"{where}: {err}") from None
    region = convex_polygon(s.mission_space.polygon, where, "mission_space.polygon")
    minx, miny, maxx, maxy = region.bounds
    _require(max(maxx - minx, maxy - miny) <= MAX_EXTENT and max(map(abs, region.bounds)) <= 10 * MAX_EXTENT, where,
             "mission_space.polygon", f"expected a space at most {MAX_EXTENT:g} m across and within "
             f"{10 * MAX_EXTENT:g} m of the origin (coordinates beyond lose the precision robot-scale Voronoi "
             f"cells and contacts need), got bounds {tuple(round(b, 3) for b in region.bounds)}")
    _non_negative(s.sensing.noise, where, "sensing.noise")
    for name in ("time_horizon", "time_horizon_obst", "evasion_horizon", "evasion_cooperative_horizon",
                 "neighbor_dist", "time_to_heading"):
        _positive(getattr(avoidance, name), where, f"avoidance.{name}")
    for name in ("tracking_error", "safety_margin"):
        _non_negative(getattr(avoidance, name), where, f"avoidance.{name}")
    _require(0 <= avoidance.max_neighbors <= MAX_AGENTS, where, "avoidance.max_neighbors",
             f"expected an integer in [0, {MAX_AGENTS}] (the most agents a scenario holds), got {avoidance.max_neighbors}")
    for name in ("alpha_cooperative", "alpha_noncooperative"):
        value = getattr(avoidance, name)
        _require(0 <= value <= 1, where, f"avoidance.{name}", f"expected a number in [0, 1], got {value:g}")
    _require(0.5 <= avoidance.evasion_share < 1, where, "avoidance.evasion_share",
             f"expected a number in [0.5, 1), got {avoidance.evasion_share:g}")
    _positive(coverage.gain, where, "coverage.gain")
    _check_gain(s, region, where)
    _positive(coverage.converged_distance, where, "coverage.converged_distance")
    _non_negative(coverage.converged_hold, where, "coverage.converged_hold")

    names = [t.name for t in s.teams]
    for k, team in enumerate(s.teams):
        _check_team(team, k, s, region, where)
        _require(names.count(team.name) == 1, where, f"teams[{k}].name", f"duplicate team name {team.name!r}")
    smallest = min(agent_radius(t) for t in s.teams) 
    _require(avoidance.border_margin > -smallest, where, "avoidance.border_margin",
             f"expected a number > -{smallest:g} (minus the smallest footprint radius), got {avoidance.border_margin:g}")
    _check_space(s, region, where)
    _check_starts(s, region, where)
    _check_use_cases(s, region, where)


def check_duration(value: Any, ctrl_dt: float, key: str) -> float:
    """Return ``value`` (s) if it is a whole number (>= 1) of control periods; else raise naming ``key``.

    Refused rather than rounded: a run of 0.07 s with a 0.05 s period would silently be 0.05 or 0.1 s.
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value):
        raise ValueError(f"{key}: expected a finite number of seconds, got {value!r}")
    if not value > 0:
        raise ValueError(f"{key}: expected a number > 0, got {value:g}")
    if value > MAX_DURATION:
        raise ValueError(f"{key}: expected at most {MAX_DURATION:g} s (one simulated day), got {value:g}")
    ticks = round(value / ctrl_dt)
    if ticks < 1:
        raise ValueError(f"{key}: expected at least one control period (physics.ctrl_dt = {ctrl_dt:g} s), "
                         f"got {value:g}")
    if abs(ticks * ctrl_dt - value) > 1e-9 * max(1.0, value):
        below, above = math.floor(value / ctrl_dt) * ctrl_dt, math.ceil(value / ctrl_dt) * ctrl_dt
        raise ValueError(f"{key}: expected a whole number of control periods (physics.ctrl_dt = {ctrl_dt:g} s), "
                         f"e.g. {max(below, ctrl_dt):.10g} or {above:.10g}, got {value:g}")
    return float(value)


def _check_counts(teams: Sequence[Team], where: str) -> None:
    total = 0
    for k, team in enumerate(teams):
        _require(1 <= team.count <= MAX_AGENTS, where, f"teams[{k}].count",
                 f"expected an integer in [1, {MAX_AGENTS}], got {team.count}")
        total += team.count
    _require(total <= MAX_AGENTS, where, "teams", f"expected at most {MAX_AGENTS} agents in all, got {total}")


def _team_speed(team: Team) -> float:
    return team.max_speed if team.max_speed is not None else SPECS[team.model].max_speed


def _check_gain(s: Scenario, region: Polygon, where: str) -> None:
    """The coverage law's gain must keep a control period's step short of overshooting the centroid twice.

    centroid: v = k (c - p), so a period moves k * ctrl_dt of the way: above 2 the discrete law diverges
    (and k * diameter overflows long before 1e308). gradient: v = 2 k M (c - p), with M the cell's mass:
    the mean cell (area / covering agents) sets the bound.
    """
    coverage, dt = s.coverage, s.physics.ctrl_dt
    if coverage.law == "centroid":
        top, unit, why = 2.0 / dt, "1/s", "k * ctrl_dt"
    else:
        covering = sum(t.count for t in s.teams if t.behaviour in REGISTRY and REGISTRY[t.behaviour].covers) or 1
        top, unit, why = covering / (region.area * dt), "1/(m^2 s)", "2 k * (area / covering agents) * ctrl_dt"
    _require(coverage.gain <= top, where, "coverage.gain",
             f"expected at most {top:.4g} {unit} ({why} <= 2: a larger gain overshoots the centroid every "
             f"control period of {dt:g} s), got {coverage.gain:g}")


def _check_space(s: Scenario, region: Polygon, where: str) -> None:
    """Radii, margins and noise against the mission space; the control period against speed and size.

    An area bound: discs of the radius avoidance keeps cannot cover more than ``DISC_PACKING`` of the
    space left inside the border margin. Each term is added in turn and the first that breaks it is named.
    """
    from shapely.ops import polylabel

    av, noise = s.avoidance, s.sensing.noise
    inradius = region.exterior.distance(polylabel(region, tolerance=1e-4))
    inside = [(k, t) for k, t in enumerate(s.teams) if t.behaviour != "obstacles"]
    for k, team in enumerate(s.teams):
        r = agent_radius(team)
        key = f"teams[{k}].radius" if team.radius is not None else f"teams[{k}].model"
        _require(r <= inradius, where, key, f"a footprint of radius {r:g} m does not fit in the mission space "
                                             f"(its inscribed circle has radius {inradius:.4g} m)")
        speed = s.obstacles.speed if team.behaviour == "obstacles" and s.obstacles is not None else _team_speed(team)
        _require(speed * s.physics.ctrl_dt <= r, where, "physics.ctrl_dt",
                 f"expected at most {r / speed:.4g} s: team {team.name!r} would move more than its radius "
                 f"{r:g} m per control period at {speed:g} m/s and pass through others between ticks, got "
                 f"{s.physics.ctrl_dt:g}")
    diff_drives = [agent_radius(t) for _, t in inside if not SPECS[t.model].holonomic]
    if diff_drives and av.nonholonomic:
        _require(av.tracking_error <= min(diff_drives), where, "avoidance.tracking_error",
                 f"expected at most {min(diff_drives):g} m, the smallest differential drive's radius (ε is added "
                 f"to its radius and bounds its tracking error), got {av.tracking_error:g}")
    margin = max(av.border_margin, 0.0)
    _require(margin < inradius - max((agent_radius(t) for _, t in inside), default=0.0), where,
             "avoidance.border_margin", f"expected less than {inradius - max((agent_radius(t) for _, t in inside), default=0.0):.4g} m "
             f"(the mission space's inscribed radius {inradius:.4g} m less the largest footprint), got {av.border_margin:g}")
    terms = [("teams", "the footprints", lambda t: 0.0),
             ("avoidance.tracking_error", "ε", lambda t: av.tracking_error
              if av.nonholonomic and not SPECS[t.model].holonomic else 0.0),
             ("avoidance.safety_margin", "the safety margin", lambda t: av.safety_margin),
             ("sensing.noise", "the noise", lambda t: noise if av.inflate_by_noise else 0.0)]
    room = region.buffer(-margin).area if margin else region.area
    extra = [0.0] * len(inside)
    for key, what, term in terms:
        extra = [e + term(t) for e, (_, t) in zip(extra, inside)]
        need = sum(math.pi * (agent_radius(t) + e) ** 2 * t.count for e, (_, t) in zip(extra, inside))
        _require(need <= DISC_PACKING * room, where, key,
                 f"with {what} the agents need {need:.4g} m^2 of discs, more than {DISC_PACKING:.1%} of the "
                 f"{room:.4g} m^2 inside the border margin (no packing of discs covers more)")


def _check_team(team: Team, k: int, s: Scenario, region: Polygon, where: str) -> None:
    key = f"teams[{k}]"
    _require(bool(team.name), where, f"{key}.name", "expected a non-empty name")
    _require("/" not in team.name and team.name.isprintable(), where, f"{key}.name",
             f"expected a name without '/' or control characters (agents are named <team>_<k> inside MuJoCo, "
             f"which uses '/'), got {team.name!r}")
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
        top = _obstacle_radius_max(s, region)
        _require(OBSTACLE_RADIUS_MIN <= team.radius <= top, where, f"{key}.radius",
                 f"expected a radius in [{OBSTACLE_RADIUS_MIN:g}, {top:.4g}] m (smaller discs slip through MuJoCo's "
                 f"contacts; larger ones do not fit across the mission space inside obstacles.edge_margin), "
                 f"got {team.radius:g}")
    _require(team.fidelity in ("full", "planar"), where, f"{key}.fidelity",
             f"expected 'full' or 'planar', got {team.fidelity!r}")
    if team.fidelity == "planar" and team.model in SPECS:
        planar = model_xml(team.model).with_name(f"{team.model}_planar.xml")
        _require(not SPECS[team.model].holonomic and planar.is_file(), where, f"{key}.fidelity",
                 f"model {team.model!r} has no planar variant (a diff drive with assets/{team.model}/"
                 f"{team.model}_planar.xml)")
    if team.behaviour == "obstacles":
        _require(team.model == "obstacle", where, f"{key}.model", "the obstacles behaviour needs model 'obstacle'")
        return
    _require((team.start_region is None) != (team.start_poses is None), where, f"{key}.start_region",
             "expected exactly one of start_region and start_poses")
    if team.start_region is not None:
        start = convex_polygon(team.start_region, where, f"{key}.start_region")
        _require(region.buffer(1e-9).contains(start), where, f"{key}.start_region",
                 "expected a region inside the mission space")
        r = agent_radius(team) if team.model in SPECS else 0.0
        centres = start.buffer(-r)  # where a centre keeps the footprint inside the region
        _require(not centres.is_empty, where, f"{key}.start_region",
                 f"too small for one footprint of radius {r:g} m")
        # Placement keeps 1 cm between footprints: discs of r + 5 mm in the region's footprint reach.
        room = centres.buffer(r + 0.005).area
        need = team.count * math.pi * (r + 0.005) ** 2
        _require(need <= DISC_PACKING * room, where, f"{key}.start_region",
                 f"too small for {team.count} footprints of radius {r:g} m ({need:.3g} m^2 of discs; at most "
                 f"{DISC_PACKING:.1%} of its {room:.3g} m^2 can hold them)")
    if team.start_poses is not None:
        _require(len(team.start_poses) == team.count, where, f"{key}.start_poses",
                 f"expected {team.count} poses (one per agent), got {len(team.start_poses)}")
        for m, (_, _, yaw) in enumerate(team.start_poses):
            # A holonomic base's yaw is a hinge angle: huge values lose all precision in MuJoCo's state.
            _require(abs(yaw) <= 2 * math.pi, where, f"{key}.start_poses[{m}]",
                     f"expected a yaw in [-2 pi, 2 pi] rad, got {yaw:g}")
    if team.start_yaw is not None:
        _require(abs(team.start_yaw) <= 2 * math.pi, where, f"{key}.start_yaw",
                 f"expected a yaw in [-2 pi, 2 pi] rad, got {team.start_yaw:g}")


def _obstacle_radius_max(s: Scenario, region: Polygon) -> float:
    """Largest obstacle radius: obstacles enter across the space's width, inside ``obstacles.edge_margin``."""
    minx, _, maxx, _ = region.bounds
    edge = s.obstacles.edge_margin if s.obstacles is not None else 0.0
    return max((maxx - minx - 2 * max(edge, 0.0)) / 2 * 0.999, 0.0)


def agent_radius(team: Team) -> float:
    """Footprint radius of one agent of ``team`` (m)."""
    return team.radius if team.radius is not None else SPECS[team.model].radius


def _check_starts(s: Scenario, region: Polygon, where: str) -> None:
    keys, xy, radii = [], [], []
    for k, team in enumerate(s.teams):
        if team.start_poses is None:
            continue
        r = agent_radius(team)
        for m, (x, y, _) in enumerate(team.start_poses):
            key = f"teams[{k}].start_poses[{m}]"
            _require(region.buffer(1e-9).contains(Point(x, y).buffer(r, quad_segs=16)), where, key,
                     f"agent at ({x:g}, {y:g}) with radius {r:g} is not inside the mission space")
            keys.append(key)
            xy.append((x, y))
            radii.append(r)
    if len(xy) < 2:
        return
    from scipy.spatial import cKDTree  # pairs within the largest contact distance: O(n log n) for 10 000 agents

    points, radii_arr = np.asarray(xy), np.asarray(radii)
    pairs = cKDTree(points).query_pairs(2 * radii_arr.max(), output_type="ndarray")
    if len(pairs):
        i, j = pairs.min(axis=1), pairs.max(axis=1)
        overlap = np.hypot(*(points[i] - points[j]).T) < radii_arr[i] + radii_arr[j]
        if overlap.any():
            order = np.lexsort((i[overlap], j[overlap]))  # the first agent (in file order) that overlaps another
            first, other = j[overlap][order[0]], i[overlap][order[0]]
            x, y = xy[first]
            _require(False, where, keys[first], f"agent at ({x:g}, {y:g}) overlaps {keys[other]}")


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
    "check_duration", "convex_polygon", "load_scenario", "nesting_depth", "read_text", "resolve_path",
    "scenario_from_dict", "MAX_AGENTS", "MAX_FILE_BYTES", "MAX_NESTING", "SIM_DT_MAX", "SIM_DT_MIN",
]

