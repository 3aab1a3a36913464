"""Honest collision counting on MuJoCo's contact arrays, with the onset rules of ``covmj.contacts``.

After every physics step ``CollisionCounter.update()`` scans ``data.contact``: geoms map to entities
(agents, the wall; the floor and an agent's own geoms never count) and ``covmj.contacts.OnsetBook`` turns
the touching pairs into ``CollisionEvent``s. Each onset is kept with the world's positions and velocities at
its step (``covmj.contacts.Onset``, taken by ``take_onsets()``), so its cause can be decided after the
control period without calling back into the loop. ``min_clearance`` is the smallest body-to-body distance
of the run, exact from the force-free near contacts within ``world.clearance_margin`` and otherwise a
centre-distance lower bound kept on a Verlet list (``min_clearance_exact`` says which). Details:
docs/algorithms.md "Collisions". Call ``reset()`` after ``world.reset()``.

The scan's state is public and plain (``clock``, ``verlet``, the book's pair tables) because the compiled
control period (``covmj.physics.period``) runs the same kernels on it: one state, two paths.

| parameter   | unit | meaning                                                          |
|-------------|------|------------------------------------------------------------------|
| ``world``   | -    | the ``covmj.physics.world.World`` whose contacts are read         |
| ``debounce``| s    | a contact within this of the pair's last one is the same collision |
"""


from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit
from scipy.spatial import cKDTree

from covmj.contacts import KINDS, WALL, CollisionEvent, Onset, OnsetBook, contact_onsets
from covmj.physics.world import World

__all__ = ["KINDS", "WALL", "CollisionCounter", "CollisionEvent", "VerletList", "clearance_bound"]

_SKIN = 0.2  # m, Verlet-list skin of the clearance lower bound (rebuilt after any agent moves SKIN / 2)
REBUILD_SHIFT = _SKIN / (2 * math.sqrt(2))  # m, the coordinate shift after which the Verlet list is rebuilt

#: Slots of ``CollisionCounter.clock``: time of the previous update (inf: none yet), the smallest agent-agent
#: contact distance (exact; inf: none), the smallest centre-distance lower bound before any near contact.
PREV_T, MIN_CONTACT, MIN_ESTIMATE = 0, 1, 2


class VerletList(NamedTuple):
    """The pairs (``i`` < ``j``, sorted) that can lower the clearance bound, their radius sums, and the
    positions ``xy`` (n, 2) when the list was built ((0, 2) before the first build)."""

    i: np.ndarray
    j: np.ndarray
    radius_sum: np.ndarray
    xy: np.ndarray

    @classmethod
    def empty(cls) -> "VerletList":
        return cls(np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64), np.zeros(0), np.zeros((0, 2)))


@njit(cache=True)
def clearance_bound(qpos, xy_qpos, xy_offset, verlet_i, verlet_j, radius_sum, verlet_xy, margin, clock):
    """Lower ``clock[MIN_ESTIMATE]`` by the pairs of the Verlet list; True when the list must be rebuilt first
    (none yet, or some coordinate moved ``REBUILD_SHIFT`` since it was built; then nothing is changed).

    Positions are ``qpos[xy_qpos] + xy_offset`` (``World.positions``). The bound is Python's
    ``max(min over pairs of |p_i - p_j| - (r_i + r_j), margin)``, NaN propagating as numpy's ``min`` does.
    """
    if verlet_xy.shape[0] == 0:
        return True
    for a in range(xy_qpos.shape[0]):
        for s in range(2):
            if abs(qpos[xy_qpos[a, s]] + xy_offset[a, s] - verlet_xy[a, s]) > REBUILD_SHIFT:
                return True
    if verlet_i.shape[0]:
        low = np.inf
        for p in range(verlet_i.shape[0]):
            i, j = verlet_i[p], verlet_j[p]
            b = math.hypot((qpos[xy_qpos[i, 0]] + xy_offset[i, 0]) - (qpos[xy_qpos[j, 0]] + xy_offset[j, 0]),
                           (qpos[xy_qpos[i, 1]] + xy_offset[i, 1]) - (qpos[xy_qpos[j, 1]] + xy_offset[j, 1])
                           ) - radius_sum[p]
            if b < low or math.isnan(b):
                low = b
                if math.isnan(b):
                    break
        bound = margin if margin > low else low
        if bound < clock[MIN_ESTIMATE]:
            clock[MIN_ESTIMATE] = bound
    return False


class CollisionCounter:
    """Count collisions of a ``World``; see the module docstring.

    Args:
        world: the world whose ``data.contact`` is read.
        debounce: time (s) a pair must have been apart before a new contact counts again.

    State (public, shared with the compiled period): ``book`` (``OnsetBook``: events, counts, pair tables),
    ``clock`` (3,) (``PREV_T``, ``MIN_CONTACT``, ``MIN_ESTIMATE``), ``verlet`` (``VerletList``),
    ``entity_of_geom`` (ngeom,) (agents 0..n-1, the wall n, -1 for the floor and static geoms), ``margin`` (m).
    """

    def __init__(self, world: World, debounce: float = 0.1) -> None:
        self.world = world
        self.book = OnsetBook(world.names, world.categories, debounce)
        n = world.n
        self.entity_of_geom = np.where(world.agent_of_geom == WALL, n, world.agent_of_geom)
        self.body_radii = np.asarray(world.body_radii, dtype=float)
        self.margin = float(world.clearance_margin)
        self.reset()

    @property
    def debounce(self) -> float:
        return self.book.debounce

    def reset(self) -> None:
        """Forget all events, open collisions, pending onsets and the clearance."""
        self.book.reset()
        self.clock = np.full(3, math.inf)
        self.verlet = VerletList.empty()
        self._pending: list[Onset] = []

    def update(self) -> None:
        """Read the contacts of the last physics step; record onsets, depths and clearance."""
        data, clock, book = self.world.data, self.clock, self.book
        if data.time < clock[PREV_T] < math.inf:
            raise ValueError(f"world time went back from {clock[PREV_T]} s to {data.time} s; call "
                             "counter.reset() after world.reset()")
        t = float(data.time)
        if data.ncon:
            contact = data.contact
            onsets, old_depth, depth, min_dist = contact_onsets(
                contact.geom, contact.dist, self.entity_of_geom, book.entities, t, clock[PREV_T], book.debounce,
                book.last_touch, book.episode_depth)
            if min_dist < clock[MIN_CONTACT]:
                clock[MIN_CONTACT] = min_dist
            if onsets.size:
                self.record(t, onsets, old_depth, depth)
        self.finish(t)

    def record(self, t: float, onsets: np.ndarray, old_depth: np.ndarray, depth: np.ndarray) -> None:
        """Take one step's onsets: new events, each kept with the world's state at this step."""
        events = self.book.record(t, onsets, old_depth, depth)
        positions, velocities = self.world.positions(), self.world.velocities()[:, :2]
        self._pending.extend(Onset(e, positions, velocities) for e in events)

    def finish(self, t: float) -> None:
        """End the update of the step at time ``t``: the clearance bound, then the step's time."""
        w, clock = self.world, self.clock
        if clock[MIN_CONTACT] == math.inf and w.n > 1:
            v = self.verlet
            if clearance_bound(w.data.qpos, w.xy_qpos, w.xy_offset, v.i, v.j, v.radius_sum, v.xy, self.margin, clock):
                self._rebuild()
        clock[PREV_T] = t

    def take_onsets(self) -> list[Onset]:
        """The onsets since the last call (with the state at their step), oldest first."""
        out, self._pending = self._pending, []
        return out

    def _rebuild(self) -> None:
        """Build the Verlet list again: the pairs whose bound is within SKIN of the running minimum.

        No pair has ever been within the margin, so every distance exceeds it: the bound is clipped there.
        A pair's bound changes by at most twice the largest displacement since the list was built; pairs
        left off had a bound >= running minimum + SKIN, so until some agent has moved SKIN / 2 none of them
        can go below the running minimum.
        """
        xy = self.world.positions()
        i, j, radius_sum = self._candidate_pairs(xy)
        d = xy[i] - xy[j]
        bound = np.hypot(d[:, 0], d[:, 1]) - radius_sum
        clock = self.clock
        clock[MIN_ESTIMATE] = min(clock[MIN_ESTIMATE], max(float(bound.min()), self.margin))
        near = bound < clock[MIN_ESTIMATE] + _SKIN
        self.verlet = VerletList(i[near], j[near], radius_sum[near], xy)

    def _candidate_pairs(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Pairs (i < j, sorted) that can be on the Verlet list: a kd-tree query instead of all n² pairs.

        The smallest bound is at most D − 2 r_min (D: the closest centre distance), so the running minimum
        after this rebuild is at most T = max(D − 2 r_min, margin) and the list keeps pairs with
        bound < T + SKIN, whose centres are closer than T + SKIN + 2 r_max: querying that range finds the
        same pairs as the full scan.
        """
        r = self.body_radii
        closest = float(cKDTree(xy).query(xy, k=2)[0][:, 1].min())
        reach = max(closest - 2 * float(r.min()), self.margin) + _SKIN + 2 * float(r.max())
        pairs = cKDTree(xy).query_pairs(reach, output_type="ndarray")  # holds the closest pair at least
        pairs = pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]
        i, j = pairs[:, 0], pairs[:, 1]
        return i, j, r[i] + r[j]

    # ------------------------------------------------------------------ results
    @property
    def events(self) -> list[CollisionEvent]:
        """All collisions so far, oldest first (``max_depth`` brought up to date)."""
        return self.book.events

    @property
    def total(self) -> int:
        """Number of collisions so far."""
        return self.book.total

    def by_kind(self) -> dict[str, int]:
        """Collision counts for every kind in ``KINDS`` (zeros included)."""
        return self.book.by_kind()

    @property
    def min_clearance(self) -> float:
        """Smallest body-to-body distance between two agents so far (m; ``inf`` with < 2 agents)."""
        return float(min(self.clock[MIN_CONTACT], self.clock[MIN_ESTIMATE]))

    @property
    def min_clearance_exact(self) -> bool:
        """True when ``min_clearance`` comes from MuJoCo's contact distances, False for the lower bound."""
        return bool(self.clock[MIN_CONTACT] <= self.clock[MIN_ESTIMATE])
