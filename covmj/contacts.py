"""What a collision is, whichever plant reports it: onsets per unordered entity pair, debounced, with a kind.

Both plants (``covmj.physics``, MuJoCo contacts; ``covmj.kinematic``, footprint overlaps) feed one
``OnsetBook`` the touching entity pairs of each physics step and get the same events back: a collision is
the onset of touching (``dist <= 0``) between two agents, or an agent and a wall (all walls are one entity),
ending once the pair has been apart for ``debounce`` s; an entity never collides with itself. Each
``CollisionEvent`` has the time, pair, names, kind (``robot-robot`` ... ``obstacle-obstacle``,
``agent-wall``; categories from ``covmj.specs``), penetration at onset and its maximum. Nothing here knows
MuJoCo: the scan (``contact_onsets``) sees arrays of entity pairs and distances.

| parameter    | unit | meaning                                                            |
|--------------|------|--------------------------------------------------------------------|
| ``debounce`` | s    | a contact within this of the pair's last one is the same collision |
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np
from numba import njit, types
from numba.typed import Dict

from covmj.specs import CATEGORIES

__all__ = ["KINDS", "WALL", "CollisionEvent", "Onset", "OnsetBook", "contact_onsets", "new_pair_table"]

#: Every collision kind, categories in ``covmj.specs.CATEGORIES`` order, then the wall.
KINDS: tuple[str, ...] = tuple(
    f"{a}-{b}" for i, a in enumerate(CATEGORIES) for b in CATEGORIES[i:]
) + ("agent-wall",)

WALL = -2  # the wall's index in a collision's ``agents`` (and in ``World.agent_of_geom``)


@dataclass
class CollisionEvent:
    """One collision.

    | field     | unit | meaning                                                          |
    |-----------|------|------------------------------------------------------------------|
    | t         | s    | time of the physics step that saw the onset                      |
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


@dataclass(frozen=True)
class Onset:
    """A new collision with the state of the world at its physics step: what its cause is decided on.

    ``positions`` and ``velocities`` are (n, 2) true centres (m) and world-frame velocities (m/s).
    """

    event: CollisionEvent
    positions: np.ndarray
    velocities: np.ndarray


def new_pair_table() -> Dict:
    """Return an empty typed dict pair key (int64) -> float64, the per-pair memory of ``contact_onsets``."""
    return Dict.empty(key_type=types.int64, value_type=types.float64)


@njit(cache=True)
def contact_onsets(geom, dist, entity_of_geom, n_entities, t, prev_t, debounce, last_touch, episode_depth):
    """Scan one step's contacts; return (onset keys, their previous episode depth, their depth, min agent dist).

    ``geom`` (ncon, 2) and ``dist`` (ncon,) are the step's contacts (MuJoCo's ``data.contact.geom`` / ``.dist``,
    or footprint pairs). Geoms map to entities (agents 0..n-1, the wall n = ``n_entities`` - 1, -1 for the
    floor and static geoms); a pair's key is ``lo * n_entities + hi``. Contacts with ``dist <= 0`` between two
    different entities touch: a pair not touching at the previous update (``last_touch < prev_t``) that has
    been apart ``debounce`` (1e-9 s slack) has an onset. ``last_touch`` and ``episode_depth`` (typed dicts,
    see ``new_pair_table``) are updated in place. Onset keys come sorted; the min distance covers
    agent-agent contacts (wall excluded; ``inf`` when there is none).
    """
    ncon = dist.shape[0]
    wall = n_entities - 1
    min_dist = np.inf
    keys = np.empty(ncon, dtype=np.int64)
    depths = np.empty(ncon)
    is_new = np.zeros(ncon, dtype=np.bool_)
    m = 0
    for c in range(ncon):
        a = entity_of_geom[geom[c, 0]]
        b = entity_of_geom[geom[c, 1]]
        if a < 0 or b < 0 or a == b:
            continue
        lo, hi = (a, b) if a < b else (b, a)
        d = dist[c]
        if hi < wall and d < min_dist:
            min_dist = d
        if d <= 0.0:
            key = lo * n_entities + hi
            last = last_touch.get(key, -np.inf)
            keys[m] = key
            depths[m] = -d
            # the values before this update decide, also for a pair with several contacts this step
            is_new[m] = (not last >= prev_t) and (t - last >= debounce - 1e-9)
            m += 1
    n_new = 0
    for k in range(m):
        if is_new[k]:
            n_new += 1
    onsets = np.unique(keys[:m][is_new[:m]]) if n_new else np.empty(0, dtype=np.int64)
    old_depth = np.empty(onsets.size)
    for k in range(onsets.size):  # a new episode of the pair starts at depth 0
        old_depth[k] = episode_depth.get(onsets[k], 0.0)
        episode_depth[onsets[k]] = 0.0
    for k in range(m):
        if depths[k] > episode_depth.get(keys[k], 0.0):
            episode_depth[keys[k]] = depths[k]
        elif keys[k] not in episode_depth:
            episode_depth[keys[k]] = 0.0
        last_touch[keys[k]] = t
    new_depth = np.empty(onsets.size)
    for k in range(onsets.size):
        new_depth[k] = episode_depth[onsets[k]]
    return onsets, old_depth, new_depth, min_dist


def _kind_table(categories: Sequence[str]) -> tuple[np.ndarray, np.ndarray]:
    """Each entity's category index (the wall last) and the kind index of every pair of categories."""
    nc = len(CATEGORIES)
    table = np.full((nc + 1, nc + 1), KINDS.index("agent-wall"), dtype=int)
    for a in range(nc):
        for b in range(nc):
            table[a, b] = KINDS.index(f"{CATEGORIES[min(a, b)]}-{CATEGORIES[max(a, b)]}")
    return np.array([CATEGORIES.index(c) for c in categories] + [nc], dtype=int), table


class OnsetBook:
    """The collisions of a run: onset keys of ``contact_onsets`` in, ``CollisionEvent``s and counts out.

    Memory is per entity and per pair that ever touched (``last_touch``, ``episode_depth``), never per
    entity pair: it stays linear in n.

    Args:
        names: the agents' names; categories: their categories (``covmj.specs.CATEGORIES``).
        debounce: time (s) a pair must have been apart before a new contact counts again.
    """

    def __init__(self, names: Sequence[str], categories: Sequence[str], debounce: float = 0.1) -> None:
        try:
            debounce = float(debounce)
        except (TypeError, ValueError):
            raise ValueError(f"debounce: expected a number of seconds, got {debounce!r}") from None
        if not math.isfinite(debounce) or debounce < 0.0:
            raise ValueError(f"debounce: expected a finite value >= 0 s, got {debounce!r}")
        self.debounce = debounce
        self.entities = len(names) + 1  # agents 0..n-1, the wall n
        self.names = list(names) + ["wall"]
        self.category, self.kind_table = _kind_table(categories)
        self.reset()

    def reset(self) -> None:
        """Forget every event and open collision."""
        # pair key lo * entities + hi -> time of its last touch / deepest penetration of its current episode
        self.last_touch = new_pair_table()
        self.episode_depth = new_pair_table()
        self._open: dict[int, CollisionEvent] = {}
        self._events: list[CollisionEvent] = []
        self.counts = np.zeros(len(KINDS), dtype=int)

    def record(self, t: float, onsets: np.ndarray, old_depth: np.ndarray, depth: np.ndarray) -> list[CollisionEvent]:
        """Take one step's onsets (``contact_onsets``' first three results); return their new events."""
        new = []
        for key, old, d in zip(onsets.tolist(), old_depth.tolist(), depth.tolist()):
            previous = self._open.get(key)  # the pair's previous collision ends with its episode
            if previous is not None:
                previous.max_depth = old
            i, j = divmod(key, self.entities)
            kind = int(self.kind_table[self.category[i], self.category[j]])
            agents = (i, WALL) if j == self.entities - 1 else (i, j)
            event = CollisionEvent(t=t, agents=agents, names=(self.names[i], self.names[j]), kind=KINDS[kind],
                                   depth=d, max_depth=d)
            self._open[key] = event
            self._events.append(event)
            self.counts[kind] += 1
            new.append(event)
        return new

    @property
    def events(self) -> list[CollisionEvent]:
        """All collisions so far, oldest first (``max_depth`` brought up to date)."""
        for key, event in self._open.items():
            event.max_depth = float(self.episode_depth[key])
        return list(self._events)

    @property
    def total(self) -> int:
        """Number of collisions so far."""
        return len(self._events)

    def by_kind(self) -> dict[str, int]:
        """Collision counts for every kind in ``KINDS`` (zeros included)."""
        return {k: int(c) for k, c in zip(KINDS, self.counts)}
