"""The values of a scenario: ranges, limits and cross-checks, each a one-line error naming file and key.

Types are already right (``reading`` built the dataclasses); this checks what the values mean together:
the two rates, the mission space, radii and margins against the space, starts, and each behaviour's own
table (its class's ``check``, through the registry). The validators are ``covmj.checks``'; inside
``naming(where)`` their errors become ``ScenarioError``s that start with the file's name.
"""

from __future__ import annotations

import math
from contextlib import contextmanager
from typing import Any, Iterator, Sequence

import numpy as np
from shapely.geometry import Point, Polygon

from covmj import checks
from covmj.control.behaviours import REGISTRY, TeamSpec
from covmj.paths import model_xml
from covmj.scenario.schema import Scenario, ScenarioError, Team, agent_radius
from covmj.specs import SPECS

# Limits a scenario is checked against (docs/scenarios.md, "Limits", says how each was chosen).
MAX_AGENTS = 10_000  # agents in a scenario, all teams together
SIM_DT_MAX = 0.005  # s: above it, contacts between our models penetrate deeper and bounce (docs/scenarios.md)
SIM_DT_MIN = 1e-4  # s: below it, one simulated minute takes more than 600 000 physics steps
MAX_DURATION = 86_400.0  # s of simulated time: one day
OBSTACLE_RADIUS_MIN = 0.005  # m: smaller discs are below MuJoCo's contact margins
MAX_EXTENT = 1000.0  # m across the mission space: at 1e6 m, qhull's Voronoi cells fail at robot scale
MAX_SPEED = 10.0  # m/s: speeds a behaviour's table sets (the fastest model, the human, walks at 1.4 m/s)
MAX_CTRL_DT = 1.0  # s: a control period; agents then move blind for a second (the speed bound is tighter)
MAX_HORIZON = 3600.0  # s: ORCA's and the planner's horizons, the tracking time constant (an hour)
_EPS_MIN = 1e-4  # m: the smallest ε a differential drive tracks with (0 leaves S_AHV a segment)
DISC_PACKING = math.pi / (2 * math.sqrt(3))  # 0.9069: the densest packing of equal discs in the plane


@contextmanager
def naming(where: str) -> Iterator[None]:
    """Turn the ``ValueError``s of the block into ``ScenarioError``s that start with ``where`` (the file)."""
    try:
        yield
    except ScenarioError:
        raise
    except ValueError as err:
        raise ScenarioError(f"{where}: {err}") from None


def convex_polygon(vertices: Sequence[tuple[float, float]], where: str, key: str) -> Polygon:
    """Return the polygon of ``vertices`` or raise naming ``where`` and ``key`` if it is not a valid convex polygon."""
    with naming(where):
        return checks.polygon(list(vertices), key).polygon


def check_duration(value: Any, ctrl_dt: float, key: str) -> float:
    """Return ``value`` (s) if it is a whole number (>= 1) of control periods, at most a day; else raise naming ``key``."""
    checks.whole_multiple(value, ctrl_dt, key, step_key="physics.ctrl_dt", steps="control period",
                          most=MAX_DURATION)
    return float(value)


def check_counts(teams: Sequence[Team], where: str) -> None:
    """Agents per team and in all: first, since the later checks and the world cost time per agent."""
    with naming(where):
        for k, team in enumerate(teams):
            checks.integer(team.count, f"teams[{k}].count", low=1, high=MAX_AGENTS)
        total = sum(t.count for t in teams)
        checks.require(total <= MAX_AGENTS, "teams", f"expected at most {MAX_AGENTS} agents in all, got {total}")


def check_scenario(s: Scenario, where: str) -> None:
    """Check every value of ``s``; raise a ``ScenarioError`` naming ``where`` and the first bad key."""
    with naming(where):
        region = _check_basics(s)
        names = [t.name for t in s.teams]
        for k, team in enumerate(s.teams):
            _check_team(team, k, s, region)
            checks.require(names.count(team.name) == 1, f"teams[{k}].name", f"duplicate team name {team.name!r}")
        smallest = min(agent_radius(t) for t in s.teams)
        checks.require(s.avoidance.border_margin > -smallest, "avoidance.border_margin",
                       f"expected a number > -{smallest:g} (minus the smallest footprint radius), got "
                       f"{s.avoidance.border_margin:g}")
        _check_use_cases(s, region)  # before the cross-checks that read the behaviours' tables
        _check_space(s, region)
        _check_starts(s, region)


def _check_basics(s: Scenario) -> Polygon:
    """The scenario's own tables: seed, rates, duration, the mission space, sensing, avoidance, coverage."""
    info, physics, avoidance, coverage = s.scenario, s.physics, s.avoidance, s.coverage
    checks.seed(info.seed, "scenario.seed")
    if info.name:  # it names the default output folder
        checks.plain_name(info.name, "scenario.name")
    checks.require(SIM_DT_MIN <= checks.finite(physics.sim_dt, "physics.sim_dt") <= SIM_DT_MAX, "physics.sim_dt",
                   f"expected a physics step in [{SIM_DT_MIN:g}, {SIM_DT_MAX:g}] s (above {SIM_DT_MAX:g} s contacts "
                   f"between our models penetrate and bounce; below {SIM_DT_MIN:g} s a run takes hours), got "
                   f"{physics.sim_dt:g}")
    dt = physics.ctrl_dt
    checks.whole_multiple(dt, physics.sim_dt, "physics.ctrl_dt", step_key="physics.sim_dt", steps="physics step",
                          most=MAX_CTRL_DT)
    check_duration(info.duration, dt, "scenario.duration")
    region = checks.polygon(list(s.mission_space.polygon), "mission_space.polygon", bound=10 * MAX_EXTENT).polygon
    minx, miny, maxx, maxy = region.bounds
    checks.require(max(maxx - minx, maxy - miny) <= MAX_EXTENT and max(map(abs, region.bounds)) <= 10 * MAX_EXTENT,
                   "mission_space.polygon", f"expected a space at most {MAX_EXTENT:g} m across and within "
                   f"{10 * MAX_EXTENT:g} m of the origin (coordinates beyond lose the precision robot-scale Voronoi "
                   f"cells and contacts need), got bounds {tuple(round(b, 3) for b in region.bounds)}")
    checks.non_negative(s.sensing.noise, "sensing.noise", most=MAX_EXTENT, unit=" m")
    # A horizon or time constant shorter than the control period acts on nothing ORCA sees (RVO2: τ >= Δt).
    for name in ("time_horizon", "time_horizon_obst", "evasion_horizon", "evasion_cooperative_horizon"):
        checks.in_range(getattr(avoidance, name), f"avoidance.{name}", dt, MAX_HORIZON, what="a time", unit=" s",
                        why=f"at least one control period, physics.ctrl_dt = {dt:g} s")
    checks.in_range(avoidance.time_to_heading, "avoidance.time_to_heading", physics.sim_dt, MAX_HORIZON,
                    what="a time", unit=" s", why=f"at least one physics step, physics.sim_dt = {physics.sim_dt:g} s")
    checks.positive(avoidance.neighbor_dist, "avoidance.neighbor_dist", most=MAX_EXTENT, unit=" m")
    for name in ("tracking_error", "safety_margin"):
        checks.non_negative(getattr(avoidance, name), f"avoidance.{name}", most=MAX_EXTENT, unit=" m")
    checks.in_range(avoidance.border_margin, "avoidance.border_margin", -MAX_EXTENT, MAX_EXTENT, what="a length",
                    unit=" m")
    checks.integer(avoidance.max_neighbors, "avoidance.max_neighbors", low=0, high=MAX_AGENTS)
    for name in ("alpha_cooperative", "alpha_noncooperative"):
        checks.in_range(getattr(avoidance, name), f"avoidance.{name}", 0, 1)
    checks.positive(coverage.gain, "coverage.gain")
    _check_gain(s, region)
    checks.positive(coverage.converged_distance, "coverage.converged_distance", most=MAX_EXTENT, unit=" m")
    checks.non_negative(coverage.converged_hold, "coverage.converged_hold", most=MAX_DURATION, unit=" s")
    return region


def _team_speed(team: Team) -> float:
    return team.max_speed if team.max_speed is not None else SPECS[team.model].max_speed


def _check_gain(s: Scenario, region: Polygon) -> None:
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
    checks.require(coverage.gain <= top, "coverage.gain",
                   f"expected at most {top:.4g} {unit} ({why} <= 2: a larger gain overshoots the centroid every "
                   f"control period of {dt:g} s), got {coverage.gain:g}")


def _check_space(s: Scenario, region: Polygon) -> None:
    """Radii, margins and noise against the mission space; the control period against speed and size.

    An area bound: discs of the radius avoidance keeps cannot cover more than ``DISC_PACKING`` of the
    space left inside the border margin. Each term is added in turn and the first that breaks it is named.
    """
    from shapely.ops import polylabel

    av, noise = s.avoidance, s.sensing.noise
    inradius = region.exterior.distance(polylabel(region, tolerance=1e-4))
    inside = [(k, t) for k, t in enumerate(s.teams) if t.behaviour != "obstacles"]
    obstacles = s.section("obstacles")
    for k, team in enumerate(s.teams):
        r = agent_radius(team)
        key = f"teams[{k}].radius" if team.radius is not None else f"teams[{k}].model"
        checks.require(r <= inradius, key, f"a footprint of radius {r:g} m does not fit in the mission space "
                                           f"(its inscribed circle has radius {inradius:.4g} m)")
        speed = obstacles.speed if team.behaviour == "obstacles" and obstacles is not None else _team_speed(team)
        checks.require(speed * s.physics.ctrl_dt <= r, "physics.ctrl_dt",
                       f"expected at most {r / max(speed, 1e-300):.4g} s: team {team.name!r} would move more than its radius "
                       f"{r:g} m per control period at {speed:g} m/s and pass through others between ticks, got "
                       f"{s.physics.ctrl_dt:g}")
    diff_drives = [agent_radius(t) for _, t in inside if not SPECS[t.model].holonomic]
    if diff_drives and av.nonholonomic:
        checks.require(av.tracking_error >= _EPS_MIN, "avoidance.tracking_error",
                       f"expected at least {_EPS_MIN:g} m with differential drives and avoidance.nonholonomic (ε is "
                       f"the tracking error they are allowed: with less they may not move off their heading), got "
                       f"{av.tracking_error:g}")
        checks.require(av.tracking_error <= min(diff_drives), "avoidance.tracking_error",
                       f"expected at most {min(diff_drives):g} m, the smallest differential drive's radius (ε is added "
                       f"to its radius and bounds its tracking error), got {av.tracking_error:g}")
    margin = max(av.border_margin, 0.0)
    largest = max((agent_radius(t) for _, t in inside), default=0.0)
    checks.require(margin < inradius - largest, "avoidance.border_margin",
                   f"expected less than {inradius - largest:.4g} m (the mission space's inscribed radius "
                   f"{inradius:.4g} m less the largest footprint), got {av.border_margin:g}")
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
        checks.require(need <= DISC_PACKING * room, key,
                       f"with {what} the agents need {need:.4g} m^2 of discs, more than {DISC_PACKING:.1%} of the "
                       f"{room:.4g} m^2 inside the border margin (no packing of discs covers more)")


def _check_team(team: Team, k: int, s: Scenario, region: Polygon) -> None:
    key = f"teams[{k}]"
    checks.require(bool(team.name), f"{key}.name", "expected a non-empty name")
    checks.require("/" not in team.name and team.name.isprintable(), f"{key}.name",
                   f"expected a name without '/' or control characters (agents are named <team>_<k> inside MuJoCo, "
                   f"which uses '/'), got {team.name!r}")
    checks.require(team.model in SPECS, f"{key}.model",
                   f"unknown model {team.model!r} (expected one of {', '.join(sorted(SPECS))})")
    checks.require(team.behaviour in REGISTRY, f"{key}.behaviour",
                   f"unknown behaviour {team.behaviour!r} (expected one of {', '.join(REGISTRY)})")
    checks.integer(team.count, f"{key}.count", low=1)
    if team.max_speed is not None:
        checks.positive(team.max_speed, f"{key}.max_speed")
        top = SPECS[team.model].max_speed  # the tracking layer cannot go faster than the model (no silent clamping)
        checks.require(team.max_speed <= top * (1 + 1e-9), f"{key}.max_speed",
                       f"expected at most the {team.model}'s top speed {top:.4g} m/s, got {team.max_speed:g}")
    if team.radius is not None:
        checks.require(team.model == "obstacle", f"{key}.radius", "only obstacle teams take a radius")
        top = _obstacle_radius_max(region)
        checks.require(OBSTACLE_RADIUS_MIN <= team.radius <= top, f"{key}.radius",
                       f"expected a radius in [{OBSTACLE_RADIUS_MIN:g}, {top:.4g}] m (smaller discs slip through "
                       f"MuJoCo's contacts; larger ones do not fit across the mission space), got {team.radius:g}")
    checks.require(team.fidelity in ("full", "planar"), f"{key}.fidelity",
                   f"expected 'full' or 'planar', got {team.fidelity!r}")
    if team.fidelity == "planar":
        planar = model_xml(team.model).with_name(f"{team.model}_planar.xml")
        checks.require(not SPECS[team.model].holonomic and planar.is_file(), f"{key}.fidelity",
                       f"model {team.model!r} has no planar variant (a diff drive with assets/{team.model}/"
                       f"{team.model}_planar.xml)")
    if team.behaviour == "obstacles":
        checks.require(team.model == "obstacle", f"{key}.model", "the obstacles behaviour needs model 'obstacle'")
        return
    checks.require((team.start_region is None) != (team.start_poses is None), f"{key}.start_region",
                   "expected exactly one of start_region and start_poses")
    if team.start_region is not None:
        _check_start_region(team, key, region)
    if team.start_poses is not None:
        checks.require(len(team.start_poses) == team.count, f"{key}.start_poses",
                       f"expected {team.count} poses (one per agent), got {len(team.start_poses)}")
        checks.points([p[:2] for p in team.start_poses], f"{key}.start_poses", most=MAX_AGENTS, bound=10 * MAX_EXTENT)
        for m, (_, _, yaw) in enumerate(team.start_poses):
            # A holonomic base's yaw is a hinge angle: huge values lose all precision in MuJoCo's state.
            checks.in_range(yaw, f"{key}.start_poses[{m}]", -2 * math.pi, 2 * math.pi, what="a yaw", unit=" rad")
    if team.start_yaw is not None:
        checks.in_range(team.start_yaw, f"{key}.start_yaw", -2 * math.pi, 2 * math.pi, what="a yaw", unit=" rad")


def _check_start_region(team: Team, key: str, region: Polygon) -> None:
    start = checks.polygon(list(team.start_region), f"{key}.start_region", bound=10 * MAX_EXTENT).polygon
    checks.require(region.buffer(1e-9).contains(start), f"{key}.start_region", "expected a region inside the mission space")
    r = agent_radius(team)
    centres = start.buffer(-r)  # where a centre keeps the footprint inside the region
    checks.require(not centres.is_empty, f"{key}.start_region", f"too small for one footprint of radius {r:g} m")
    # Placement keeps 1 cm between footprints: discs of r + 5 mm in the region's footprint reach.
    room = centres.buffer(r + 0.005).area
    need = team.count * math.pi * (r + 0.005) ** 2
    checks.require(need <= DISC_PACKING * room, f"{key}.start_region",
                   f"too small for {team.count} footprints of radius {r:g} m ({need:.3g} m^2 of discs; at most "
                   f"{DISC_PACKING:.1%} of its {room:.3g} m^2 can hold them)")


def _obstacle_radius_max(region: Polygon) -> float:
    """Largest obstacle radius: obstacles enter across the space's width (the obstacles table checks its margin)."""
    minx, _, maxx, _ = region.bounds
    return max((maxx - minx) / 2 * 0.999, 0.0)


def _check_starts(s: Scenario, region: Polygon) -> None:
    keys, xy, radii = [], [], []
    for k, team in enumerate(s.teams):
        if team.start_poses is None:
            continue
        r = agent_radius(team)
        for m, (x, y, _) in enumerate(team.start_poses):
            key = f"teams[{k}].start_poses[{m}]"
            checks.require(region.buffer(1e-9).contains(Point(x, y).buffer(r, quad_segs=16)), key,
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
            checks.require(False, keys[first], f"agent at ({x:g}, {y:g}) overlaps {keys[other]}")


class _Checks:
    """The ``Checks`` a behaviour's ``check`` raises through (``covmj.checks``; the file is named around it),
    with the scenario's limits on lengths, times and speeds."""

    require = staticmethod(checks.require)
    positive = staticmethod(checks.positive)
    non_negative = staticmethod(checks.non_negative)
    in_range = staticmethod(checks.in_range)
    integer = staticmethod(checks.integer)

    @staticmethod
    def polygon(vertices: Sequence[tuple[float, float]], key: str) -> Polygon:
        return checks.polygon(list(vertices), key, bound=10 * MAX_EXTENT).polygon

    @staticmethod
    def length(value: float, key: str, *, zero: bool = False) -> float:
        """A length in m: > 0 (>= 0 with ``zero``), at most ``MAX_EXTENT``."""
        test = checks.non_negative if zero else checks.positive
        return test(value, key, most=MAX_EXTENT, unit=" m")

    @staticmethod
    def duration(value: float, key: str, *, zero: bool = True) -> float:
        """A time in s: >= 0 (> 0 without ``zero``), at most ``MAX_DURATION``."""
        test = checks.non_negative if zero else checks.positive
        return test(value, key, most=MAX_DURATION, unit=" s")

    @staticmethod
    def speed(value: float, key: str) -> float:
        """A speed in m/s: > 0, at most ``MAX_SPEED``."""
        return checks.positive(value, key, most=MAX_SPEED, unit=" m/s")


def _check_use_cases(s: Scenario, region: Polygon) -> None:
    """Each behaviour the teams name checks its own table (the registry says which and how)."""
    specs = [TeamSpec(index=k, name=t.name, behaviour=t.behaviour, covers=REGISTRY[t.behaviour].covers,
                      count=t.count, radius=agent_radius(t)) for k, t in enumerate(s.teams)]
    for kind in dict.fromkeys(t.behaviour for t in s.teams):
        cls = REGISTRY[kind]
        config = s.section(cls.section) if cls.section is not None else None
        checks.require(cls.section is None or config is not None, str(cls.section),
                       f"missing table: teams with behaviour {kind!r} need [{cls.section}]")
        cls.check(config, specs, region, _Checks())
