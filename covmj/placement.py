"""Start placement: one ``AgentConfig`` per agent, explicit poses first, then seeded random starts.

``place_agents`` takes plain team specs (``TeamStart``), not a scenario: every plant places its agents with
it, so a MuJoCo run, a kinematic run and a re-render of either start from the same poses. Pools (obstacles
injected later) start parked ``PARK_DISTANCE`` outside the mission space. Random starts are drawn uniformly
in each team's start region (shrunk by the footprint) until they clear every placed disc by 1 cm; a team
that cannot be placed is a ``StartPlacementError`` naming its start region. The same teams and seed give
the same placement. Nothing here needs MuJoCo.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np
from scipy.spatial import cKDTree
from shapely.geometry import Point, Polygon

from covmj import checks
from covmj.specs import SPECS

__all__ = ["FIDELITIES", "PARK_DISTANCE", "AgentConfig", "StartPlacementError", "TeamStart", "check_agents",
           "check_placement", "parked_mask", "place_agents"]

PARK_DISTANCE = 50.0  # m outside the mission space where obstacle pools wait (beyond any neighbor_dist)


@dataclass(frozen=True)
class AgentConfig:
    """One agent to place in the world.

    | field    | unit | meaning                                                               |
    |----------|------|-----------------------------------------------------------------------|
    | model    | -    | a key of ``covmj.specs.SPECS`` (folder in ``assets/``)                 |
    | x, y     | m    | start position                                                        |
    | yaw      | rad  | start heading                                                         |
    | name     | -    | unique name (MJCF prefix ``name/``); default ``f"{model}_{i}"``       |
    | team     | -    | team label (taxonomy)                                                 |
    | radius   | m    | obstacle only: disc radius (default: the spec's)                      |
    | parked   | -    | may start outside the mission space (obstacle pools injected later)   |
    | fidelity | -    | ``"full"`` (the model file) or ``"planar"`` (diff drives with a ``<model>_planar.xml``) |
    """

    model: str
    x: float
    y: float
    yaw: float = 0.0
    name: str | None = None
    team: str = "team"
    radius: float | None = None
    parked: bool = False
    fidelity: str = "full"


@dataclass(frozen=True)
class TeamStart:
    """How one team starts (from a scenario's ``[[teams]]``; ``covmj.assembly`` makes them).

    ``radius`` is one agent's footprint (m), ``obstacle_radius`` the scenario's radius of an obstacle team
    (None: the model's); ``pool``: its agents wait parked outside until something places them.
    """

    name: str
    model: str
    count: int
    radius: float
    obstacle_radius: float | None = None
    fidelity: str = "full"
    start_region: tuple | None = None
    start_poses: tuple | None = None
    start_yaw: float | None = None
    pool: bool = False


FIDELITIES = ("full", "planar")  # the model file, or a diff drive's planar variant (no wheel-floor contact)


def check_agents(agents: Sequence[AgentConfig]) -> tuple[list[str], np.ndarray]:
    """Validate the agents' fields; return the resolved names and avoidance radii."""
    names: list[str] = []
    radii = np.zeros(len(agents))
    per_model: dict[str, int] = {}
    seen: dict[str, int] = {}
    for k, a in enumerate(agents):
        if not isinstance(a, AgentConfig):
            raise ValueError(f"agents[{k}]: expected an AgentConfig, got {type(a).__name__}")
        if a.model not in SPECS:
            raise ValueError(f"agents[{k}].model: unknown model {a.model!r}; expected one of {sorted(SPECS)}")
        for field in ("x", "y", "yaw"):
            value = getattr(a, field)
            if not isinstance(value, (int, float, np.floating, np.integer)) or not math.isfinite(value):
                raise ValueError(f"agents[{k}].{field}: expected a finite number, got {value!r}")
        if a.radius is not None:
            if a.model != "obstacle":
                raise ValueError(f"agents[{k}].radius: only obstacles take a radius (model is {a.model!r})")
            radii[k] = checks.positive(a.radius, f"agents[{k}].radius", unit=" m")
        else:
            radii[k] = SPECS[a.model].radius
        if not isinstance(a.team, str) or not a.team:
            raise ValueError(f"agents[{k}].team: expected a non-empty string, got {a.team!r}")
        if a.fidelity not in FIDELITIES:
            raise ValueError(f"agents[{k}].fidelity: expected one of {FIDELITIES}, got {a.fidelity!r}")
        if a.fidelity == "planar" and SPECS[a.model].holonomic:
            raise ValueError(f"agents[{k}].fidelity: model {a.model!r} has no planar variant (diff drives with "
                             f"assets/{a.model}/{a.model}_planar.xml only)")
        if a.name is None:
            name = f"{a.model}_{per_model.get(a.model, 0)}"
        elif not isinstance(a.name, str) or not a.name or "/" in a.name:
            raise ValueError(f"agents[{k}].name: expected a non-empty string without '/', got {a.name!r}")
        else:
            name = a.name
        per_model[a.model] = per_model.get(a.model, 0) + 1
        if name in seen:
            raise ValueError(f"agents[{k}].name: {name!r} is already the name of agents[{seen[name]}]")
        seen[name] = k
        names.append(name)

    return names, radii


def check_placement(agents: Sequence[AgentConfig], polygon: Polygon, radii: np.ndarray) -> None:
    """Raise if a footprint circle (``radii``) leaves the mission space or overlaps another at start."""
    for k, a in enumerate(agents):
        if a.parked:
            continue
        p = Point(a.x, a.y)
        # 1e-9 m slack: an agent exactly touching the border is inside.
        if not polygon.covers(p) or polygon.exterior.distance(p) < radii[k] - 1e-9:
            raise ValueError(f"agents[{k}]: footprint (x={a.x}, y={a.y}, radius={radii[k]:.4g}) is not inside "
                             "mission_space")
    if len(agents) > 1:
        # Candidate pairs from a kd-tree (memory linear in n), then the exact test; the first overlap in
        # (i, j) order is the one reported, as a full pairwise scan would.
        xy = np.array([[a.x, a.y] for a in agents], dtype=float)
        pairs = cKDTree(xy).query_pairs(2 * float(radii.max()), output_type="ndarray")
        if len(pairs):
            i, j = pairs[:, 0], pairs[:, 1]
            d = np.hypot(*(xy[i] - xy[j]).T)
            bad = np.flatnonzero(d < radii[i] + radii[j] - 1e-9)
            if len(bad):
                first = bad[np.lexsort((j[bad], i[bad]))[0]]
                a, b = int(i[first]), int(j[first])
                raise ValueError(f"agents[{b}]: footprint overlaps agents[{a}] at start "
                                 f"(distance {d[first]:.4g} m < {radii[a] + radii[b]:.4g} m)")


def parked_mask(region: Polygon, xy: np.ndarray) -> np.ndarray:
    """(n,) True for the agents at ``xy`` (n, 2) waiting far outside ``region`` (beyond half ``PARK_DISTANCE``)."""
    unparked = region.buffer(PARK_DISTANCE / 2)
    return np.array([not unparked.contains(Point(x, y)) for x, y in xy], dtype=bool)


class StartPlacementError(ValueError):
    """Random start positions could not be found without overlaps."""


def place_agents(teams: list[TeamStart], region: Polygon, rng: np.random.Generator,
                 where: str = "<scenario>") -> list[AgentConfig]:
    """Return one ``AgentConfig`` per agent: explicit poses first, then non-overlapping random starts.

    ``where`` names the scenario in a ``StartPlacementError``.
    """
    minx, miny, _, _ = region.bounds
    placed = _Placed()  # x, y, r of agents inside the mission space
    configs: dict[tuple[int, int], AgentConfig] = {}
    for k, team in enumerate(teams):
        if team.start_poses is not None:
            r = team.radius
            for m, (x, y, yaw) in enumerate(team.start_poses):
                configs[(k, m)] = _config(team, m, x, y, yaw)
                placed.append((x, y, r))
    parked = 0
    for k, team in enumerate(teams):
        r = team.radius
        if team.pool:
            for m in range(team.count):
                x, y = minx - PARK_DISTANCE - 4 * r * parked, miny - PARK_DISTANCE
                configs[(k, m)] = _config(team, m, x, y, 0.0, parked=True)
                parked += 1
            continue
        if team.start_region is None:
            continue
        area = _shrink(team.start_region, r)
        bx0, by0, bx1, by1 = area.bounds
        for m in range(team.count):
            for _ in range(20000):
                x, y = rng.uniform(bx0, bx1), rng.uniform(by0, by1)
                if area.contains(Point(x, y)) and placed.clear(x, y, r):
                    break
            else:
                raise StartPlacementError(
                    f"{where}: teams.{team.name}.start_region: no room for "
                    f"{team.count} agents of radius {r:g} m without overlaps")
            yaw = team.start_yaw if team.start_yaw is not None else float(rng.uniform(-math.pi, math.pi))
            configs[(k, m)] = _config(team, m, x, y, yaw)
            placed.append((x, y, r))
    return [configs[(k, m)] for k, team in enumerate(teams) for m in range(team.count)]


class _Placed:
    """Discs placed so far, in a grid of cells, so a new start checks only the discs near it.

    The test is the one of a scan over all discs, ``hypot(x - px, y - py) >= r + pr + 0.01`` for each, so the
    draws and starts are the same; looking in the cells within r + r_max + 0.01 finds every disc it can fail on.
    """

    _CELL = 0.5  # m

    def __init__(self) -> None:
        self._cells: dict[tuple[int, int], list[tuple[float, float, float]]] = {}
        self._r_max = 0.0

    def append(self, disc: tuple[float, float, float]) -> None:
        x, y, r = disc
        self._cells.setdefault((math.floor(x / self._CELL), math.floor(y / self._CELL)), []).append(disc)
        self._r_max = max(self._r_max, r)

    def clear(self, x: float, y: float, r: float) -> bool:
        reach = r + self._r_max + 0.01
        c = self._CELL
        for cx in range(math.floor((x - reach) / c), math.floor((x + reach) / c) + 1):
            for cy in range(math.floor((y - reach) / c), math.floor((y + reach) / c) + 1):
                for px, py, pr in self._cells.get((cx, cy), ()):
                    if not math.hypot(x - px, y - py) >= r + pr + 0.01:
                        return False
        return True


def _shrink(vertices: tuple, r: float) -> Polygon:
    """The region where the centre of a disc of radius r keeps the disc inside ``vertices``."""
    poly = Polygon(vertices).buffer(-r)
    return poly if not poly.is_empty else Polygon(vertices)


def _config(team: TeamStart, m: int, x: float, y: float, yaw: float, parked: bool = False) -> AgentConfig:
    return AgentConfig(model=team.model, x=float(x), y=float(y), yaw=float(yaw), name=f"{team.name}_{m}",
                       team=team.name, radius=team.obstacle_radius, parked=parked, fidelity=team.fidelity)
