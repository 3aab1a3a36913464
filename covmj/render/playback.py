"""What a video shows at each tick, derived from the recorded data alone (never from a live simulation).

``Row`` is one control tick as ``run.npz`` stores it (poses and velocities as float32, so a live render and
a re-render see the same numbers); ``rows_of`` reads them back. ``Collision`` is one summary event.
``Cast`` holds who is who (teams, colours, the coverage team's layout) from the scenario and the world;
``Playback`` keeps what depends on the past — trails, swept paths, the sweeping pairs' fixed cells, the
Pioneers' planned paths, collision markers — and must see every row, in order, rendered or not.

What is recomputed rather than recorded (same numbers live and re-rendered, but not the controllers' own):
- cells and centroids: the Voronoi cells of the coverage team's *true* recorded positions (the controllers
  use noisy estimates); a sweeping team's fixed cells are those of the pair midpoints on the tick before
  the first member starts its sweep pattern.
- the push-through path: planned on the Voronoi graph of the roadmap team's true positions when the
  crossing starts and every ``crossing.replan_period`` after, with the planner's clearance rule.
- the collision point: on the segment between the two agents' centres at the first record after the
  onset, split in the ratio of their radii (for a wall: the nearest border point).
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field
from typing import Any, Iterable, Iterator, Mapping, Sequence

import numpy as np
from shapely.geometry import Polygon

from covmj.control import coverage, roadmap, voronoi
from covmj.control.behaviours.crossing import plan_path
from covmj.geometry import convex_polygon
from covmj.render import layers, palette as ov

WALL = -2  # the wall's index in a collision (``covmj.physics.world.WALL``)
MARKER_SECONDS = 1.0  # s a collision marker stays after the onset
_SWEEP_STATES = ("spiral", "boustrophedon")
_COVERING_KINDS = ("coverage", "recharging", "pair_sweeping")


@dataclass(frozen=True)
class Row:
    """One control tick as recorded (``tick`` counts from 1)."""

    tick: int
    t: float
    poses: np.ndarray  # (n, 3) x, y, yaw
    v_pref: np.ndarray  # (n, 2)
    v_safe: np.ndarray  # (n, 2)
    cost: float
    bound: float
    states: tuple[str, ...]

    @classmethod
    def of(cls, record: Any, tick: int | None = None) -> "Row":
        """A row from a live tick record, rounded as ``run.npz`` stores it (float32 poses and velocities)."""
        return cls(tick=int(getattr(record, "tick", tick)), t=float(record.t),
                   poses=np.asarray(record.poses, dtype=np.float32).astype(float),
                   v_pref=np.asarray(record.v_pref, dtype=np.float32).astype(float),
                   v_safe=np.asarray(record.v_safe, dtype=np.float32).astype(float),
                   cost=float(record.cost), bound=float(record.bound),
                   states=tuple(str(s) for s in getattr(record, "states", ()) or ()))


def rows_of(series: Mapping[str, np.ndarray]) -> Iterator[Row]:
    """The rows of a recorded run (``run.npz`` loaded as a mapping)."""
    t = np.asarray(series["t"], dtype=float)
    states = series.get("states")
    n = np.asarray(series["poses"]).shape[1]
    for k in range(len(t)):
        labels = tuple(str(s) for s in states[k]) if states is not None else ("",) * n
        yield Row(tick=k + 1, t=float(t[k]), poses=np.asarray(series["poses"][k], dtype=float),
                  v_pref=np.asarray(series["v_pref"][k], dtype=float),
                  v_safe=np.asarray(series["v_safe"][k], dtype=float),
                  cost=float(series["cost"][k]), bound=float(series["bound"][k]), states=labels)


@dataclass(frozen=True)
class Collision:
    """One collision as ``summary.json`` lists it: onset time (s, 6 decimals), agent indices, kind."""

    t: float
    agents: tuple[int, int]  # (i, j) or (i, WALL)
    kind: str


def collisions_of_summary(summary: Mapping[str, Any], names: Sequence[str]) -> list[Collision]:
    """The collisions of a ``summary.json``; agent names are matched to ``names`` ("wall" is the wall)."""
    index = {name: k for k, name in enumerate(names)}
    out = []
    for e in summary.get("collisions", {}).get("events", []):
        a, b = (index.get(name, WALL) if name == "wall" or name in index else None for name in e["agents"])
        if a is None or b is None:
            raise ValueError(f"summary.json: collision agents {e['agents']} are not agents of the run")
        out.append(Collision(t=float(e["t"]), agents=(a, b), kind=str(e["kind"])))
    return out


def collision_of_event(event: Any) -> Collision:
    """A live ``LabelledEvent`` (or ``CollisionEvent``) as the summary will list it (time to 6 decimals)."""
    e = getattr(event, "event", event)
    return Collision(t=round(float(e.t), 6), agents=(int(e.agents[0]), int(e.agents[1])), kind=str(e.kind))


# ------------------------------------------------------------------------------------------ who is who
class Cast:
    """Who the agents are and how they look, from the scenario and the (rendering) world.

    Args:
        scenario: the run's ``Scenario``.
        names, teams, categories: per agent (a ``World``'s lists).
        radii: (n,) footprint radii (m).
    """

    def __init__(self, scenario: Any, names: Sequence[str], teams: Sequence[str], categories: Sequence[str],
                 radii: np.ndarray) -> None:
        self.scenario = scenario
        self.names, self.teams, self.categories = list(names), list(teams), list(categories)
        self.radii = np.asarray(radii, dtype=float)
        self.n = len(self.names)
        self.region = Polygon(scenario.mission_space.polygon)
        self.cells_region = convex_polygon(self.region, "mission_space")  # validated once, not per frame
        self.vertices = np.asarray(scenario.mission_space.polygon, dtype=float)
        lo, hi = self.vertices.min(axis=0), self.vertices.max(axis=0)
        self.diagonal = float(np.hypot(*(hi - lo)))
        self.team_agents: dict[str, np.ndarray] = {}
        self.team_kind: dict[str, str] = {}
        start = 0
        for team in scenario.teams:
            self.team_agents[team.name] = np.arange(start, start + team.count)
            self.team_kind[team.name] = team.behaviour
            start += team.count
        self.coverage_team = next((t.name for t in scenario.teams if t.behaviour in _COVERING_KINDS), None)
        self.pair_size = len(scenario.sweeping.patterns) if getattr(scenario, "sweeping", None) else 1
        self.base = self._base_colours()

    def _base_colours(self) -> list[ov.RGB]:
        out: list[ov.RGB] = [(128, 128, 128)] * self.n
        seen: Counter[str] = Counter()
        for name, agents in self.team_agents.items():
            category = self.categories[agents[0]] if len(agents) else "robot"
            palette = ov.TEAM_COLOURS.get(category, ov.TEAM_COLOURS["robot"])
            colour = palette[seen[category] % len(palette)]
            seen[category] += 1
            for m, i in enumerate(agents):
                if self.team_kind[name] == "pair_sweeping":
                    pair, member = divmod(m, self.pair_size)
                    sets = (ov.SPIRAL_COLOURS, ov.BACK_AND_FORTH_COLOURS)
                    palette_m = sets[member % 2]
                    out[i] = palette_m[pair % len(palette_m)]
                elif self.team_kind[name] == "crossing":
                    out[i] = ov.STATE_COLOURS["crossing"]
                else:
                    out[i] = colour
        return out

    def colour(self, i: int, state: str) -> ov.RGB:
        """The colour agent ``i`` shows in ``state``: its state's colour, else its team's (or pair member's)."""
        if self.team_kind.get(self.teams[i]) == "pair_sweeping":
            return ov.mix(self.base[i], ov.STATE_COLOURS["done"], 0.6) if state == "done" else self.base[i]
        return ov.STATE_COLOURS.get(state, self.base[i])

    def legend(self, overlays: frozenset[str]) -> list[tuple[str, ov.RGB]]:
        """Swatches for the caption's second line."""
        out: list[tuple[str, ov.RGB]] = []
        if "states" in overlays:
            for name, agents in self.team_agents.items():
                kind, first = self.team_kind[name], self.base[agents[0]] if len(agents) else (128, 128, 128)
                if kind == "recharging":
                    out += [("covering", first), ("away", ov.STATE_COLOURS["away"]),
                            ("charging", ov.STATE_COLOURS["charging"]), ("charger", ov.CHARGING_STRIP)]
                elif kind == "pair_sweeping":
                    out += [("spiral", ov.SPIRAL_COLOURS[0]), ("back-and-forth", ov.BACK_AND_FORTH_COLOURS[0])]
                elif kind == "crossing":
                    out += [(name, ov.STATE_COLOURS["crossing"])]
                elif kind == "obstacles":
                    out += [("obstacles", ov.STATE_COLOURS["obstacle"])]
                else:
                    out += [(name, first)]
        if "velocities" in overlays:
            out += [("v pref", ov.V_PREF), ("v ORCA", ov.V_SAFE)]
        if "cells" in overlays and self.coverage_team is not None:
            out += [("cells", ov.CELL_EDGE)]
        return out


# ------------------------------------------------------------------------------------------ the past
@dataclass
class _Marker:
    t: float
    position: np.ndarray  # (2,)
    kind: str
    agents: tuple[int, int]


@dataclass
class _Crossing:
    agents: np.ndarray
    goals: np.ndarray
    clearance: np.ndarray
    roadmap_agents: np.ndarray
    period: float
    next_plan: float | None = None
    paths: list[np.ndarray] = field(default_factory=list)


class Playback:
    """Everything drawn that depends on earlier rows; feed it every row in order with ``update``.

    Args:
        cast: who is who.
        layer: the floor layer whose lasting part gets the charging strip and swept paths (None: no drawing).
        overlays: the overlays drawn (``overlays.parse_overlays``).
        ctrl_dt: control period (s).
        trail_seconds: how far back trails reach (s).
    """

    def __init__(self, cast: Cast, layer: layers.Layer | None, overlays: frozenset[str], ctrl_dt: float,
                 trail_seconds: float = 3.0) -> None:
        self.cast, self.layer, self.overlays = cast, layer, overlays
        self.ctrl_dt = float(ctrl_dt)
        self.row: Row | None = None
        self.previous: Row | None = None
        self.trail_len = max(2, int(round(trail_seconds / ctrl_dt)) + 1)
        self.trail = np.full((self.trail_len, cast.n, 2), np.nan)
        self._trail_k = 0
        self.counts: Counter[str] = Counter()
        self.markers: list[_Marker] = []
        self._pending: list[Collision] = []
        self.fixed_cells: list[Polygon] | None = None
        self._cells_key: tuple | None = None
        self._cells: coverage.CoverageState | None = None
        self._fixed: tuple[list[Polygon], np.ndarray] | None = None
        self._rings: tuple | None = None
        self.crossing = self._crossing_plan()

    def _crossing_plan(self) -> _Crossing | None:
        cr = getattr(self.cast.scenario, "crossing", None)
        team = next((name for name, kind in self.cast.team_kind.items() if kind == "crossing"), None)
        if cr is None or team is None or cr.roadmap_team not in self.cast.team_agents:
            return None
        agents, others = self.cast.team_agents[team], self.cast.team_agents[cr.roadmap_team]
        radii = self.cast.radii
        return _Crossing(agents=agents, goals=np.asarray(cr.goals, dtype=float),
                         clearance=radii[agents] + radii[others].max(), roadmap_agents=others,
                         period=float(cr.replan_period))

    # ---------------------------------------------------------------------------------------- feeding
    def add_collisions(self, collisions: Iterable[Collision]) -> None:
        """Collisions to mark when their onset comes (all of a recorded run at once, or live as they occur)."""
        self._pending.extend(collisions)
        self._pending.sort(key=lambda c: c.t)

    def update(self, row: Row) -> None:
        """Take the next row: advance trails, swept paths, plans and markers."""
        self.previous, self.row = self.row, row
        self.trail[self._trail_k % self.trail_len] = row.poses[:, :2]
        self._trail_k += 1
        while self._pending and self._pending[0].t <= row.t + 1e-9:
            c = self._pending.pop(0)
            self.counts[c.kind] += 1
            self.markers.append(_Marker(t=c.t, position=self._contact(c, row), kind=c.kind, agents=c.agents))
        self.markers = [m for m in self.markers if row.t - m.t < MARKER_SECONDS - 1e-9]
        if "cells" in self.overlays:
            self._sweep(row)
            self._replan(row)

    def _contact(self, c: Collision, row: Row) -> np.ndarray:
        i, j = c.agents
        p = row.poses[i, :2]
        if j == WALL:
            # Nearest point of the border to the agent's centre.
            from shapely.geometry import Point

            q = self.cast.region.exterior.interpolate(self.cast.region.exterior.project(Point(p)))
            return np.array([q.x, q.y])
        ri, rj = self.cast.radii[i], self.cast.radii[j]
        return p + (row.poses[j, :2] - p) * (ri / (ri + rj) if ri + rj > 0 else 0.5)

    def _sweep(self, row: Row) -> None:
        team = self.cast.coverage_team
        if team is None or self.cast.team_kind[team] != "pair_sweeping" or not row.states:
            return
        agents = self.cast.team_agents[team]
        sweeping = [k for k, i in enumerate(agents) if row.states[i] in _SWEEP_STATES]
        if sweeping and self.fixed_cells is None:
            before = self.previous if self.previous is not None else row
            self.fixed_cells = voronoi.voronoi_cells(self._midpoints(before, agents), self.cast.cells_region)
        if self.layer is None or self.previous is None:
            return
        for k in sweeping:
            i = agents[k]
            seg = np.stack([self.previous.poses[i, :2], row.poses[i, :2]])
            self.layer.touch(layers.band(self.layer.lasting_draw, self.layer, seg, self.cast.base[i],
                                     2 * self.cast.radii[i], alpha=90))

    def _midpoints(self, row: Row, agents: np.ndarray) -> np.ndarray:
        return row.poses[agents, :2].reshape(-1, self.cast.pair_size, 2).mean(axis=1)

    def _replan(self, row: Row) -> None:
        cr = self.crossing
        if cr is None or not row.states:
            return
        crossing = any(row.states[i] == "crossing" for i in cr.agents)
        if not crossing or (cr.next_plan is not None and row.t < cr.next_plan - 1e-9):
            return
        sites = row.poses[cr.roadmap_agents, :2]
        graph = roadmap.voronoi_graph(sites, self.cast.cells_region)
        cr.paths = [_plan(graph, row.poses[i, :2], cr.goals[k], cr.clearance[k]) for k, i in enumerate(cr.agents)]
        cr.next_plan = row.t + cr.period

    # ---------------------------------------------------------------------------------------- reading
    def cells(self) -> tuple[list[Polygon], np.ndarray] | None:
        """The coverage team's cells and centroids now (None without a coverage team or generators)."""
        found = self._cell_state()
        if found is None:
            return None
        return (found.cells, found.centroids) if isinstance(found, coverage.CoverageState) else found

    def cell_rings(self) -> tuple[list[tuple[int, np.ndarray]], np.ndarray] | None:
        """What a frame draws of ``cells()``: (cell index, closed ring (k, 2)) of each non-empty cell (the
        coordinates of its polygon's exterior, without building the polygon), and the centroids."""
        found = self._cell_state()
        if found is None:
            return None
        if self._rings is None or self._rings[0] is not found:
            if isinstance(found, coverage.CoverageState):
                raw, centroids = found.raw_cells, found.centroids
                rings = [(k, np.vstack([raw.verts[a:b], raw.verts[a:a + 1]]))
                         for k, (a, b) in enumerate(zip(raw.start[:-1].tolist(), raw.start[1:].tolist())) if b - a >= 3]
            else:
                polygons, centroids = found
                rings = [(k, np.asarray(c.exterior.coords)) for k, c in enumerate(polygons) if not c.is_empty]
            self._rings = (found, rings, centroids)
        return self._rings[1], self._rings[2]

    def _cell_state(self) -> coverage.CoverageState | tuple[list[Polygon], np.ndarray] | None:
        """The coverage state of the cells now, or a sweeping team's fixed cells and no centroids (cached)."""
        team, row = self.cast.coverage_team, self.row
        if team is None or row is None:
            return None
        agents = self.cast.team_agents[team]
        kind = self.cast.team_kind[team]
        if kind == "pair_sweeping":
            if self.fixed_cells is not None:
                if self._fixed is None or self._fixed[0] is not self.fixed_cells:
                    self._fixed = (self.fixed_cells, np.empty((0, 2)))
                return self._fixed
            gens = self._midpoints(row, agents)
        elif kind == "recharging" and row.states:
            gens = row.poses[[i for i in agents if row.states[i] == "covering"], :2]
        else:
            gens = row.poses[agents, :2]
        if len(gens) == 0:
            return None
        # Generators that stood still (to a tenth of a millimetre) keep their cells: no new tessellation.
        key = (kind, np.round(gens, 4).tobytes())
        if key != self._cells_key:
            self._cells_key, self._cells = key, coverage.coverage_state(gens, self.cast.cells_region)
        return self._cells

    def trails(self) -> Iterator[tuple[int, np.ndarray]]:
        """(agent, (k, 2) positions oldest first) for each agent, split where it jumped (teleported)."""
        k = min(self._trail_k, self.trail_len)
        order = (np.arange(self._trail_k - k, self._trail_k)) % self.trail_len
        pts = self.trail[order]
        if k < 2:
            return
        step = np.diff(pts, axis=0)
        jumped = np.hypot(step[..., 0], step[..., 1]) > 0.25 * self.cast.diagonal  # (k - 1, n)
        split = jumped.any(axis=0).tolist()
        for i in range(self.cast.n):
            p = pts[:, i]
            if not split[i]:
                yield i, p
                continue
            for piece in np.split(p, np.flatnonzero(jumped[:, i]) + 1):
                if len(piece) >= 2:
                    yield i, piece

    def planned_paths(self) -> list[tuple[int, np.ndarray]]:
        """(agent, path) of each crossing robot still crossing."""
        cr, row = self.crossing, self.row
        if cr is None or row is None or not row.states:
            return []
        return [(int(i), p) for i, p in zip(cr.agents, cr.paths) if row.states[i] == "crossing"]

    def ratio(self) -> float:
        row = self.row
        return row.cost / row.bound if row is not None and row.bound and math.isfinite(row.bound) else math.nan


def _plan(graph: roadmap.Graph, start: np.ndarray, goal: np.ndarray, clearance: float) -> np.ndarray:
    """The crossing planner's own rule (``crossing.plan_path``); a straight line where no path exists,
    so that a drawing never fails where the run itself went on."""
    try:
        return plan_path(graph, start, goal, clearance)
    except ValueError:
        return np.stack([start, goal])
