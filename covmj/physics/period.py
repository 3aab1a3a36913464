"""One control period as one compiled call: per physics step the controls, ``mj_step``, the contact scan.

``control_period(world, tracker, counter)`` returns the function that advances one control period
(``world.n_substeps`` physics steps). Where ``covmj.physics.native`` validated MuJoCo's entry points it is
``CompiledPeriod``: a numba loop that per step runs ``kernels.controls`` on the tracker's state, calls
``mj_step`` directly, reads ``ncon`` and the contacts in place, and runs the counter's scan
(``contacts.contact_onsets``) and clearance bound (``collisions.clearance_bound``) on the counter's state.
These are the very functions and the very state records the Python path (``World.substeps(tracker.apply,
counter.update)``) uses, so the two paths compute the same operations on the same values: results are
bit-identical (tests/physics/test_period.py). The loop returns to Python after a step where Python work is
due, and Python then finishes that step as ``CollisionCounter.update`` would: an onset (``counter.record``
keeps it with the world's state at that step), a Verlet-list rebuild of the clearance bound (a kd-tree), or
time going back (MuJoCo reset diverged data; the counter raises). Then it resumes. Otherwise, or with
``COVMJ_PYTHON_PERIOD=1`` in the environment, it is the Python path.

What it buys (docs/performance.md, "The compiled control period"): on perturbation (vi) the period costs
about as much as bare ``mj_step``; the Python loop around the same kernels costs half as much again.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Callable

import numpy as np
from numba import njit

from covmj import jit_cache
from covmj.contacts import contact_onsets
from covmj.physics import kernels
from covmj.physics.collisions import MIN_CONTACT, PREV_T, clearance_bound
from covmj.physics.native import Native, call_step, load_f64, load_i32, native

# The period kernel compiles functions of these files into its own cache: drop it when any changed. The
# counter's scan lives one package up (covmj/contacts.py): its digest is covmj/__pycache__'s.
jit_cache.drop_stale(__file__, ("period.py", "kernels.py", "native.py", "collisions.py", "../contacts.py"))

if TYPE_CHECKING:
    from covmj.physics.actuation import Tracker
    from covmj.physics.collisions import CollisionCounter
    from covmj.physics.world import World

__all__ = ["CompiledPeriod", "control_period"]

DONE, ONSET, REBUILD, TIME_BACK = 0, 1, 2, 3  # why the compiled loop returned


@njit(cache=True)
def _period(n_steps, step, model, data, time_at, ncon_at, dist_at, geom_at, stride, qpos, qvel, ctrl, tracker_state,
            gains, layout, entity_of_geom, n_entities, debounce, last_touch, episode_depth, clock, estimate, xy_qpos,
            xy_offset, verlet_i, verlet_j, radius_sum, verlet_xy, margin, geom_buf, dist_buf):
    """Run up to ``n_steps`` physics steps; return (steps run, why it returned, the last scan's onsets).

    ``clock`` is the counter's (``PREV_T``, ``MIN_CONTACT``, ``MIN_ESTIMATE``), updated in place; the pair
    tables are its book's; ``estimate`` says whether the clearance bound is kept (no near contact yet, n > 1).
    A step that returns early (ONSET, REBUILD) has run its scan but not the rest of its update; a TIME_BACK
    step has run no scan.
    """
    none = np.empty(0, dtype=np.int64)
    empty = np.empty(0)
    for k in range(n_steps):
        kernels.controls(qpos, qvel, ctrl, tracker_state, gains, layout)
        call_step(step, model, data)
        t = load_f64(time_at)
        prev_t = clock[PREV_T]
        if t < prev_t < np.inf:
            return k + 1, TIME_BACK, none, empty, empty
        ncon = load_i32(ncon_at)
        if ncon > 0:
            if ncon > dist_buf.shape[0]:
                geom_buf = np.empty((2 * ncon, 2), dtype=np.int32)
                dist_buf = np.empty(2 * ncon)
            for c in range(ncon):
                geom_buf[c, 0] = np.int32(load_i32(geom_at + c * stride))
                geom_buf[c, 1] = np.int32(load_i32(geom_at + c * stride + 4))
                dist_buf[c] = load_f64(dist_at + c * stride)
            onsets, old_depth, new_depth, min_dist = contact_onsets(
                geom_buf[:ncon], dist_buf[:ncon], entity_of_geom, n_entities, t, prev_t, debounce, last_touch,
                episode_depth)
            if min_dist < clock[MIN_CONTACT]:
                clock[MIN_CONTACT] = min_dist
            if onsets.size:
                return k + 1, ONSET, onsets, old_depth, new_depth
        if estimate and clock[MIN_CONTACT] == np.inf:
            if clearance_bound(qpos, xy_qpos, xy_offset, verlet_i, verlet_j, radius_sum, verlet_xy, margin, clock):
                return k + 1, REBUILD, none, empty, empty
        clock[PREV_T] = t
    return n_steps, DONE, none, empty, empty


class CompiledPeriod:
    """One control period of ``world`` as compiled calls (module docstring); call it once per tick."""

    def __init__(self, world: World, tracker: Tracker, counter: CollisionCounter, entry: Native) -> None:
        self.world, self.tracker, self.counter = world, tracker, counter
        d = world.data
        model_at, data_at, arena = entry.pointers(world.model, d)
        self._fixed = (entry.step, model_at, data_at, data_at + entry.time, data_at + entry.ncon, arena + entry.dist,
                       arena + entry.geom, entry.stride, d.qpos, d.qvel, d.ctrl)
        self._dist_at = arena + entry.dist
        self._geom = np.empty((64, 2), dtype=np.int32)
        self._dist = np.empty(64)

    def __call__(self) -> None:
        """Advance ``world.n_substeps`` physics steps with the tracker's controls, counting collisions."""
        c, w, tr = self.counter, self.world, self.tracker
        if w.data.ncon and w.data.contact.dist.ctypes.data != self._dist_at:
            raise RuntimeError("the contact array moved; this MuJoCo does not keep contacts at the arena start")
        book = c.book
        estimate = w.n > 1
        remaining = w.n_substeps
        while remaining:
            v = c.verlet  # a rebuild replaces it
            try:
                done, why, onsets, old_depth, new_depth = _period(
                    remaining, *self._fixed, tr.state, tr.gains, tr.layout, c.entity_of_geom, book.entities,
                    book.debounce, book.last_touch, book.episode_depth, c.clock, estimate, w.xy_qpos, w.xy_offset,
                    v.i, v.j, v.radius_sum, v.xy, c.margin, self._geom, self._dist)
            except SystemError as err:  # a Python signal handler raised while compiled code ran (SIGINT, SIGTERM)
                raised = err.__cause__ or err.__context__
                if raised is None or isinstance(raised, Exception):
                    raise
                raise raised from None  # what the Python loop would have raised, e.g. KeyboardInterrupt
            remaining -= done
            if why == TIME_BACK:
                c.update()  # raises ValueError as on the Python path
            elif why != DONE:  # the rest of this step's CollisionCounter.update
                t = w.time
                if why == ONSET:
                    c.record(t, onsets, old_depth, new_depth)
                c.finish(t)


def control_period(world: World, tracker: Tracker, counter: CollisionCounter) -> Callable[[], None]:
    """The function advancing one control period: compiled where possible, else ``World.substeps``."""
    entry = native()
    if entry is not None:
        return CompiledPeriod(world, tracker, counter, entry)
    return lambda: world.substeps(tracker.apply, counter.update)

