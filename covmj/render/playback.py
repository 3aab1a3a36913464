"""What a video shows at each tick, derived from the recorded data alone (never from a live simulation).

``Row`` is one control tick as ``run.npz`` stores it (poses and velocities as float32, so a live render and
a re-render see the same numbers; the behaviours' drawings, ``covmj.drawn``, unrounded); ``rows_of`` reads
them back. ``Collision`` is one summary event. ``Playback`` keeps what depends on the past — trails, the
footprints marked on the floor, collision markers — and must see every row, in order, rendered or not.

What is drawn comes from the rows: the coverage team's cells are the Voronoi cells of its drawn generators
at their *true* recorded positions (the controllers use noisy estimates), or the fixed cells it drew;
planned paths and footprints are those the behaviours drew. Computed here: the collision point, on the
segment between the two agents' centres at the first record after the onset, split in the ratio of their
radii (for a wall: the nearest border point).
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field
from typing import Any, Iterable, Iterator, Mapping, Sequence

import numpy as np
from shapely.geometry import Polygon

from covmj.control import coverage
from covmj.drawn import plain_tick, read
from covmj.render import layers
from covmj.render.cast import Cast

WALL = -2  # the wall's index in a collision (``covmj.physics.world.WALL``)
MARKER_SECONDS = 1.0  # s a collision marker stays after the onset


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
    drawn: Mapping[str, Mapping[str, np.ndarray]] = field(default_factory=dict)  # team -> name -> array

    @classmethod
    def of(cls, record: Any, tick: int | None = None) -> "Row":
        """A row from a live tick record, rounded as ``run.npz`` stores it (float32 poses and velocities)."""
        return cls(tick=int(getattr(record, "tick", tick)), t=float(record.t),
                   poses=np.asarray(record.poses, dtype=np.float32).astype(float),
                   v_pref=np.asarray(record.v_pref, dtype=np.float32).astype(float),
                   v_safe=np.asarray(record.v_safe, dtype=np.float32).astype(float),
                   cost=float(record.cost), bound=float(record.bound),
                   states=tuple(str(s) for s in getattr(record, "states", ()) or ()),
                   drawn=plain_tick(getattr(record, "drawn", None) or {}))


def rows_of(series: Mapping[str, np.ndarray], drawn: Sequence[Mapping] | None = None) -> Iterator[Row]:
    """The rows of a recorded run (``run.npz`` loaded as a mapping; ``drawn``: its drawings read already)."""
    t = np.asarray(series["t"], dtype=float)
    states = series.get("states")
    n = np.asarray(series["poses"]).shape[1]
    if drawn is None:
        drawn = read(series, len(t)) if "drawn_team" in series else [{}] * len(t)
    for k in range(len(t)):
        labels = tuple(str(s) for s in states[k]) if states is not None else ("",) * n
        yield Row(tick=k + 1, t=float(t[k]), poses=np.asarray(series["poses"][k], dtype=float),
                  v_pref=np.asarray(series["v_pref"][k], dtype=float),
                  v_safe=np.asarray(series["v_safe"][k], dtype=float),
                  cost=float(series["cost"][k]), bound=float(series["bound"][k]), states=labels, drawn=drawn[k])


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
            raise ValueError(f"collisions.events: agents {e['agents']} are not agents of the run")
        out.append(Collision(t=float(e["t"]), agents=(a, b), kind=str(e["kind"])))
    return out


def collision_of_event(event: Any) -> Collision:
    """A live ``LabelledEvent`` (or ``CollisionEvent``) as the summary will list it (time to 6 decimals)."""
    e = getattr(event, "event", event)
    return Collision(t=round(float(e.t), 6), agents=(int(e.agents[0]), int(e.agents[1])), kind=str(e.kind))


# ------------------------------------------------------------------------------------------ the past
@dataclass
class _Marker:
    t: float
    position: np.ndarray  # (2,)
    kind: str
    agents: tuple[int, int]


class Playback:
    """Everything drawn that depends on earlier rows; feed it every row in order with ``update``.

    Args:
        cast: who is who.
        layer: the floor layer whose lasting part gets the footprints (None: no drawing).
        overlays: the overlays drawn (``options.parse_overlays``).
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
        self._cells_key: bytes | None = None
        self._cells: coverage.CoverageState | _Fixed | None = None
        self._rings: tuple | None = None

    # ---------------------------------------------------------------------------------------- feeding
    def add_collisions(self, collisions: Iterable[Collision]) -> None:
        """Collisions to mark when their onset comes (all of a recorded run at once, or live as they occur)."""
        self._pending.extend(collisions)
        self._pending.sort(key=lambda c: c.t)

    def update(self, row: Row) -> None:
        """Take the next row: advance trails, footprints and markers."""
        self.previous, self.row = self.row, row
        self.trail[self._trail_k % self.trail_len] = row.poses[:, :2]
        self._trail_k += 1
        while self._pending and self._pending[0].t <= row.t + 1e-9:
            c = self._pending.pop(0)
            self.counts[c.kind] += 1
            self.markers.append(_Marker(t=c.t, position=self._contact(c, row), kind=c.kind, agents=c.agents))
        self.markers = [m for m in self.markers if row.t - m.t < MARKER_SECONDS - 1e-9]
        if "cells" in self.overlays and self.layer is not None and self.previous is not None:
            self._footprints(row, self.previous, self.layer)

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

    def _footprints(self, row: Row, previous: Row, layer: layers.Layer) -> None:
        """Mark the floor for good where the drawn footprints went since the last row."""
        for drawn in self._drawn(row):  # in team order, whatever order the row lists them in
            for i in drawn.get("footprints", ()):
                seg = np.stack([previous.poses[i, :2], row.poses[i, :2]])
                layer.touch(layers.band(layer.lasting_draw, layer, seg, self.cast.base[i], 2 * self.cast.radii[i],
                                        alpha=90))

    # ---------------------------------------------------------------------------------------- reading
    def cells(self) -> tuple[list[Polygon], np.ndarray] | None:
        """The coverage team's cells and centroids now (None without a coverage team or generators)."""
        found = self._cell_state()
        if found is None:
            return None
        return (found.cells, found.centroids) if isinstance(found, coverage.CoverageState) else \
            (found.polygons, np.empty((0, 2)))

    def cell_rings(self) -> tuple[list[tuple[int, np.ndarray]], np.ndarray, np.ndarray | None] | None:
        """What a frame draws of ``cells()``: (cell index, closed ring (k, 2)) of each non-empty cell (the
        coordinates of its polygon's exterior, without building the polygon), the centroids (none for fixed
        cells), and the agent whose colour each cell is drawn in (None: grey)."""
        found = self._cell_state()
        if found is None:
            return None
        owners = self.row.drawn[self.cast.coverage_team].get("cell_agents")  # type: ignore[union-attr]
        if isinstance(found, _Fixed):
            return found.rings, np.empty((0, 2)), owners
        if self._rings is None or self._rings[0] is not found:
            raw = found.raw_cells
            rings = [(k, np.vstack([raw.verts[a:b], raw.verts[a:a + 1]]))
                     for k, (a, b) in enumerate(zip(raw.start[:-1].tolist(), raw.start[1:].tolist())) if b - a >= 3]
            self._rings = (found, rings)
        return self._rings[1], found.centroids, owners

    def _cell_state(self) -> coverage.CoverageState | _Fixed | None:
        """The coverage team's cells now: of its drawn generators, or the fixed cells it drew (cached)."""
        team, row = self.cast.coverage_team, self.row
        if team is None or row is None:
            return None
        drawn = row.drawn.get(team, {})
        if "cells" in drawn:
            cells = drawn["cells"]
            key = b"cells" + bytes(str(cells.shape), "ascii") + cells.tobytes()
            if key != self._cells_key:
                self._cells_key, self._cells = key, _Fixed.of(cells)
            return self._cells
        groups = drawn.get("generators")
        if groups is None or len(groups) == 0:
            return None
        gens = row.poses[groups, :2].mean(axis=1)
        # Generators that stood still (to a tenth of a millimetre) keep their cells: no new tessellation.
        key = b"generators" + np.round(gens, 4).tobytes()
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
        """(agent, path (k, 2)) of each path the behaviours drew now."""
        out: list[tuple[int, np.ndarray]] = []
        for drawn in self._drawn(self.row):
            if "paths" in drawn:
                for i, path in zip(drawn["path_agents"].tolist(), drawn["paths"]):
                    path = path[~np.isnan(path[:, 0])]
                    if len(path):
                        out.append((i, path))
        return out

    def _drawn(self, row: Row | None) -> list[Mapping[str, np.ndarray]]:
        return [row.drawn[team] for team in self.cast.team_agents if team in row.drawn] if row is not None else []

    def ratio(self) -> float:
        row = self.row
        return row.cost / row.bound if row is not None and row.bound and math.isfinite(row.bound) else math.nan



@dataclass(frozen=True)
class _Fixed:
    """Fixed cells as drawn: their rings (cell index, closed ring) and polygons."""

    rings: list[tuple[int, np.ndarray]]
    polygons: list[Polygon]

    @classmethod
    def of(cls, cells: np.ndarray) -> "_Fixed":
        rings = [(k, ring[~np.isnan(ring[:, 0])]) for k, ring in enumerate(cells)]
        rings = [(k, ring) for k, ring in rings if len(ring) >= 3]
        return cls(rings, [Polygon(ring) for _, ring in rings])
