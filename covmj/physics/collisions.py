"""Honest collision counting on MuJoCo's contact arrays: onsets per unordered agent pair, debounced.

A collision is the onset of contact (``dist <= 0``) between geoms of two agents, or of an agent and a wall
(all walls are one entity, ``WALL``), ending once the pair has been apart for ``debounce`` s; wheel-floor
contacts and an agent's own geoms never count. Each ``CollisionEvent`` has the time, pair, names, kind
(``robot-robot`` … ``obstacle-obstacle``, ``agent-wall``; categories from ``covmj.specs``), penetration
at onset and its maximum. ``min_clearance`` is the smallest body-to-body distance of the run, exact from
the force-free near contacts within ``world.clearance_margin`` and otherwise a centre-distance lower bound
(``min_clearance_exact`` says which). Details: docs/algorithms.md "Collisions". Call ``update()`` after
every ``world.step``, and ``reset()`` after ``world.reset()``.

| parameter   | unit | meaning                                                          |
|-------------|------|------------------------------------------------------------------|
| ``world``   | -    | the ``covmj.physics.world.World`` whose contacts are read         |
| ``debounce``| s    | a contact within this of the pair's last one is the same collision |
"""


from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np
from scipy.spatial import cKDTree

from covmj.physics import kernels
from covmj.physics.world import WALL, World
from covmj.specs import CATEGORIES

KINDS: tuple[str, ...] = tuple(
    f"{a}-{b}" for i, a in enumerate(CATEGORIES) for b in CATEGORIES[i:]
) + ("agent-wall",)

_SKIN = 0.2  # m, Verlet-list skin of the clearance lower bound (rebuilt after any agent moves SKIN / 2)
REBUILD_SHIFT = _SKIN / (2 * math.sqrt(2))  # m, the coordinate shift after which the Verlet list is rebuilt

__all__ = ["KINDS", "WALL", "CollisionCounter", "CollisionEvent"]


@dataclass
class CollisionEvent:
    """One collision.

    | field     | unit | meaning                                                          |
    |-----------|------|------------------------------------------------------------------|
    | t         | s    | world time of the update that saw the onset                      |
    | agents    | -    | ``(i, j)`` with ``i < j``, or ``(i, WALL)``                       |
    | names     | -    | the agents' names (``"wall"`` for the wall)                       |
    | kind      | -    | one of ``KINDS``                                                  |
    | depth     | m    | penetration at onset (>= 0)                                       |
    | max_depth | m    | largest penetration while the collision lasted (so far, if open)  |
    """

    t: float
    agents: tuple[int, int]
    names: tuple[str, str]
    kind: str
    depth: float
    max_depth: float


class CollisionCounter:
    """Count collisions of a ``World``; see the module docstring.

    Args:
        world: the world whose ``data.contact`` is read.
        debounce: time (s) a pair must have been apart before a new contact counts again.
    """

    def __init__(self, world: World, debounce: float = 0.1) -> None:
        try:
            debounce = float(debounce)
        except (TypeError, ValueError):
            raise ValueError(f"debounce: expected a number of seconds, got {debounce!r}") from None
        if not math.isfinite(debounce) or debounce < 0.0:
            raise ValueError(f"debounce: expected a finite value >= 0 s, got {debounce!r}")
        self.world = world
        self.debounce = debounce
        n = world.n
        self._e = n + 1  # entities: agents 0..n-1, the wall n
        # Contact geoms -> entity; the floor and other static geoms stay -1.
        self._entity_of_geom = np.where(world.agent_of_geom == WALL, n, world.agent_of_geom)
        # Kind of every entity pair from a (categories + wall)^2 table.
        nc = len(CATEGORIES)
        table = np.full((nc + 1, nc + 1), KINDS.index("agent-wall"), dtype=int)
        for a in range(nc):
            for b in range(nc):
                table[a, b] = KINDS.index(f"{CATEGORIES[min(a, b)]}-{CATEGORIES[max(a, b)]}")
        # Per entity and per kind pair, never per entity pair: memory stays linear in n.
        self._category = np.array([CATEGORIES.index(c) for c in world.categories] + [nc], dtype=int)
        self._kind_table = table
        self._names = list(world.names) + ["wall"]
        self._radii = np.asarray(world.body_radii, dtype=float)
        self._margin = float(world.clearance_margin)
        self._subscribers: list[Callable[[CollisionEvent], None]] = []
        self.reset()

    def reset(self) -> None:
        """Forget all events, open collisions and the clearance (subscribers stay)."""
        # pair key lo * (n + 1) + hi -> time of its last touch / deepest penetration of its current episode,
        # for the pairs that ever touched (covmj.physics.kernels.contact_onsets)
        self._last_touch = kernels.new_pair_table()
        self._episode_depth = kernels.new_pair_table()
        self._open: dict[int, CollisionEvent] = {}
        self._events: list[CollisionEvent] = []
        self._counts = np.zeros(len(KINDS), dtype=int)
        self._min_contact = math.inf  # min dist over reported agent-agent contacts (exact)
        self._min_estimate = math.inf  # min centre-distance lower bound (before any near contact)
        self._prev_t = math.inf  # time of the previous update (inf: none yet)
        self._list_xy: np.ndarray | None = None  # positions when the Verlet list was built
        self._list: tuple[np.ndarray, np.ndarray, np.ndarray] = (np.zeros(0, int), np.zeros(0, int), np.zeros(0))

    def subscribe(self, callback: Callable[[CollisionEvent], None]) -> Callable[[], None]:
        """Call ``callback(event)`` at each new collision; return a function that unsubscribes it."""
        self._subscribers.append(callback)
        return lambda: self._subscribers.remove(callback)

    def update(self) -> None:
        """Read the contacts of the last physics step; record onsets, depths and clearance."""
        data = self.world.data
        if data.time < self._prev_t < math.inf:
            raise ValueError(f"world time went back from {self._prev_t} s to {data.time} s; call "
                             "counter.reset() after world.reset()")
        t = float(data.time)
        if data.ncon:
            contact = data.contact
            self._contacts(t, *kernels.contact_onsets(
                contact.geom, contact.dist, self._entity_of_geom, self._e, t, self._prev_t, self.debounce,
                self._last_touch, self._episode_depth))
        self._finish(t)

    def _contacts(self, t: float, onsets: np.ndarray, old_depth: np.ndarray, depth: np.ndarray,
                  min_dist: float) -> None:
        """Take in one step's scan (``kernels.contact_onsets``' result): clearance, onsets, events."""
        if min_dist < self._min_contact:
            self._min_contact = float(min_dist)
        for key, old, new in zip(onsets.tolist(), old_depth.tolist(), depth.tolist()):
            previous = self._open.get(key)  # the pair's previous collision ends with its episode
            if previous is not None:
                previous.max_depth = old
            self._onset(key, new, t)

    def _finish(self, t: float) -> None:
        """End the update of the step at time ``t``: the clearance bound, then the step's time."""
        if self._min_contact == math.inf and self.world.n > 1:
            self._update_estimate()
        self._prev_t = t

    def _update_estimate(self) -> None:
        """Lower the centre-distance bound; only pairs on a Verlet list can lower it before a rebuild.

        No pair has ever been within the margin, so every distance exceeds it: the bound is clipped there.
        A pair's bound changes by at most twice the largest displacement since the list was built; pairs
        left off had a bound >= running minimum + SKIN, so until some agent has moved SKIN / 2 none of them
        can go below the running minimum.
        """
        xy = self.world.positions()
        # Rebuild once some coordinate moved SKIN / (2 sqrt 2): then no agent has moved more than SKIN / 2.
        if self._list_xy is None or np.abs(xy - self._list_xy).max() > REBUILD_SHIFT:
            i, j, radius_sum = self._candidate_pairs(xy)
            bound = self._pair_bounds(xy, i, j, radius_sum)
            self._min_estimate = min(self._min_estimate, max(float(bound.min()), self._margin))
            near = bound < self._min_estimate + _SKIN
            self._list = (i[near], j[near], radius_sum[near])
            self._list_xy = xy
        elif len(self._list[0]):
            bound = self._pair_bounds(xy, *self._list)
            self._min_estimate = min(self._min_estimate, max(float(bound.min()), self._margin))

    def _candidate_pairs(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Pairs (i < j, sorted) that can be on the Verlet list: a kd-tree query instead of all n² pairs.

        The smallest bound is at most D − 2 r_min (D: the closest centre distance), so the running minimum
        after this rebuild is at most T = max(D − 2 r_min, margin) and the list keeps pairs with
        bound < T + SKIN, whose centres are closer than T + SKIN + 2 r_max: querying that range finds the
        same pairs as the full scan.
        """
        r = self._radii
        closest = float(cKDTree(xy).query(xy, k=2)[0][:, 1].min())
        reach = max(closest - 2 * float(r.min()), self._margin) + _SKIN + 2 * float(r.max())
        pairs = cKDTree(xy).query_pairs(reach, output_type="ndarray")  # holds the closest pair at least
        pairs = pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]
        i, j = pairs[:, 0], pairs[:, 1]
        return i, j, r[i] + r[j]

    @staticmethod
    def _pair_bounds(xy: np.ndarray, i: np.ndarray, j: np.ndarray, radius_sum: np.ndarray) -> np.ndarray:
        d = xy[i] - xy[j]
        return np.hypot(d[:, 0], d[:, 1]) - radius_sum

    def _onset(self, key: int, depth: float, t: float) -> None:
        i, j = divmod(key, self._e)
        kind = int(self._kind_table[self._category[i], self._category[j]])
        agents = (i, WALL) if j == self._e - 1 else (i, j)
        event = CollisionEvent(t=t, agents=agents, names=(self._names[i], self._names[j]), kind=KINDS[kind],
                               depth=depth, max_depth=depth)
        self._open[key] = event
        self._events.append(event)
        self._counts[kind] += 1
        for callback in list(self._subscribers):
            callback(event)

    # ------------------------------------------------------------------ results
    @property
    def events(self) -> list[CollisionEvent]:
        """All collisions so far, oldest first (``max_depth`` brought up to date)."""
        for key, event in self._open.items():
            event.max_depth = float(self._episode_depth[key])
        return list(self._events)

    @property
    def total(self) -> int:
        """Number of collisions so far."""
        return len(self._events)

    def by_kind(self) -> dict[str, int]:
        """Collision counts for every kind in ``KINDS`` (zeros included)."""
        return {k: int(c) for k, c in zip(KINDS, self._counts)}

    @property
    def min_clearance(self) -> float:
        """Smallest body-to-body distance between two agents so far (m; ``inf`` with < 2 agents)."""
        return min(self._min_contact, self._min_estimate)

    @property
    def min_clearance_exact(self) -> bool:
        """True when ``min_clearance`` comes from MuJoCo's contact distances, False for the lower bound."""
        return self._min_contact <= self._min_estimate
