"""One control period as one compiled call: per physics step the controls, ``mj_step``, the contact scan.

``control_period(world, tracker, counter)`` returns the function that advances one control period
(``world.n_substeps`` physics steps). Where ``covmj.physics.native`` validated MuJoCo's and numpy's entry
points it is ``CompiledPeriod``: a numba loop that per step runs the ``Tracker.apply`` kernels (the
holonomic yaw wrapped by numpy's own loops), calls ``mj_step`` directly, reads ``ncon`` and the contacts
in place and runs ``CollisionCounter.update``'s scan and clearance bound. It returns to Python after a
step where Python work is due, and Python then finishes that step's update as ``CollisionCounter.update``
would: an onset (events, subscribers, who see the world at that step), a Verlet-list rebuild of the
clearance bound (a kd-tree), or time going back (MuJoCo reset diverged data; the counter raises). Then it
resumes. Every step computes what the Python path (``World.substeps(tracker.apply, counter.update)``)
computes, the same operations on the same values: results are bit-identical (tests/physics/test_period.py).
Otherwise, or with ``COVMJ_PYTHON_PERIOD=1`` in the environment, it is the Python path.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Callable

import numpy as np
from numba import njit

from covmj import jit_cache
from covmj.physics import kernels
from covmj.physics.collisions import REBUILD_SHIFT
from covmj.physics.native import Native, call_step, call_ufunc, load_f64, load_i32, native

# The period kernel compiles kernels.py's and native.py's functions into its own cache: drop it when any changed.
jit_cache.drop_stale(__file__, ("period.py", "kernels.py", "native.py"))

if TYPE_CHECKING:
    from covmj.physics.actuation import Tracker
    from covmj.physics.collisions import CollisionCounter
    from covmj.physics.world import World

__all__ = ["CompiledPeriod", "control_period"]

DONE, ONSET, REBUILD, TIME_BACK = 0, 1, 2, 3  # why the compiled loop returned


@njit(cache=True)
def _period(n_steps, step, model, data, time_at, ncon_at, dist_at, geom_at, stride, wheel, planar, holonomic,
            yaw_wrap, count, last_touch, episode_depth, estimate, state, geom_buf, dist_buf):
    """Run up to ``n_steps`` physics steps; return (steps run, why it returned, the last scan's onsets).

    ``state`` = [prev_t, min_contact, min_estimate] of the counter, updated in place; ``count``,
    ``last_touch`` and ``episode_depth`` are ``kernels.contact_onsets``' arguments, ``estimate`` the Verlet
    list of ``CollisionCounter._update_estimate`` (None once a contact gave the exact clearance). A step that returns
    early (ONSET, REBUILD) has run its scan but not the rest of its update; a TIME_BACK step has run no scan.
    """
    none = np.empty(0, dtype=np.int64)
    empty = np.empty(0)
    for k in range(n_steps):
        if wheel is not None:
            kernels.wheel_pi(*wheel)
        if planar is not None:
            kernels.planar_drive(*planar)
        if holonomic is not None:
            qpos, yaw_qpos, yaw_offset, yaw, sin_fn, cos_fn, atan2_fn, sin_args, cos_args, atan2_args, dims, steps2, \
                steps3 = yaw_wrap
            for j in range(yaw.shape[0]):
                yaw[j] = qpos[yaw_qpos[j]] + yaw_offset[j]
            call_ufunc(sin_fn, sin_args.ctypes.data, dims.ctypes.data, steps2.ctypes.data)
            call_ufunc(cos_fn, cos_args.ctypes.data, dims.ctypes.data, steps2.ctypes.data)
            call_ufunc(atan2_fn, atan2_args.ctypes.data, dims.ctypes.data, steps3.ctypes.data)
            kernels.holonomic_control(*holonomic)
        call_step(step, model, data)
        t = load_f64(time_at)
        prev_t = state[0]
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
            entity_of_geom, n_entities, debounce = count
            onsets, old_depth, new_depth, min_dist = kernels.contact_onsets(
                geom_buf[:ncon], dist_buf[:ncon], entity_of_geom, n_entities, t, prev_t, debounce, last_touch,
                episode_depth)
            if min_dist < state[1]:
                state[1] = min_dist
            if onsets.size:
                return k + 1, ONSET, onsets, old_depth, new_depth
        if estimate is not None and state[1] == np.inf:
            qpos, xy_qpos, xy_offset, list_i, list_j, radius_sum, list_xy, margin = estimate
            if list_xy.shape[0] == 0:
                return k + 1, REBUILD, none, empty, empty
            for a in range(xy_qpos.shape[0]):
                for s in range(2):
                    if abs(qpos[xy_qpos[a, s]] + xy_offset[a, s] - list_xy[a, s]) > REBUILD_SHIFT:
                        return k + 1, REBUILD, none, empty, empty
            if list_i.shape[0]:
                low = np.inf  # bound.min() of CollisionCounter._pair_bounds, NaN propagating as numpy's
                for p in range(list_i.shape[0]):
                    i, j = list_i[p], list_j[p]
                    b = math.hypot((qpos[xy_qpos[i, 0]] + xy_offset[i, 0]) - (qpos[xy_qpos[j, 0]] + xy_offset[j, 0]),
                                   (qpos[xy_qpos[i, 1]] + xy_offset[i, 1]) - (qpos[xy_qpos[j, 1]] + xy_offset[j, 1])
                                   ) - radius_sum[p]
                    if b < low or math.isnan(b):
                        low = b
                        if math.isnan(b):
                            break
                bound = margin if margin > low else low  # Python's max(low, margin)
                if bound < state[2]:  # Python's min(min_estimate, bound)
                    state[2] = bound
        state[0] = t
    return n_steps, DONE, none, empty, empty


class CompiledPeriod:
    """One control period of ``world`` as compiled calls (module docstring); call it once per tick."""

    def __init__(self, world: World, tracker: Tracker, counter: CollisionCounter, entry: Native) -> None:
        self.world, self.tracker, self.counter = world, tracker, counter
        d = world.data
        arena = entry.arena_address(d)
        self._fixed = (entry.step, world.model._address, d._address, d._address + entry.time,
                       d._address + entry.ncon, arena + entry.dist, arena + entry.geom, entry.stride)
        self._dist_at = arena + entry.dist
        self._yaw_wrap = None
        if tracker._holo is not None:
            yaw, sin, cos = tracker._yaw_buffers
            address = [np.array([a.ctypes.data for a in arrays], dtype=np.intp)
                       for arrays in ((yaw, sin), (yaw, cos), (sin, cos, yaw))]
            self._yaw_wrap = (d.qpos, tracker._yaw_qpos, np.ascontiguousarray(world._yaw_offset, dtype=float), yaw,
                              entry.sin, entry.cos, entry.arctan2, *address, np.array([yaw.size], dtype=np.intp),
                              np.full(2, 8, dtype=np.intp), np.full(3, 8, dtype=np.intp))
        self._geom = np.empty((64, 2), dtype=np.int32)
        self._dist = np.empty(64)
        self._state = np.empty(3)

    def __call__(self) -> None:
        """Advance ``world.n_substeps`` physics steps with the tracker's controls, counting collisions."""
        c, w, state = self.counter, self.world, self._state
        if w.data.ncon and w.data.contact.dist.ctypes.data != self._dist_at:
            raise RuntimeError("the contact array moved; this MuJoCo does not keep contacts at the arena start")
        wheel, planar, holonomic = self.tracker.kernel_arguments()
        count = (c._entity_of_geom, c._e, c.debounce)  # the typed dicts go alone: numba types a tuple holding one slowly
        remaining = w.n_substeps
        while remaining:
            estimate = None
            if c._min_contact == math.inf and w.n > 1:
                list_xy = c._list_xy if c._list_xy is not None else np.zeros((0, 2))
                estimate = (w.data.qpos, w._xy_qpos, w._xy_offset, *c._list, list_xy, c._margin)
            state[:] = (c._prev_t, c._min_contact, c._min_estimate)
            try:
                done, why, onsets, old_depth, new_depth = _period(
                    remaining, *self._fixed, wheel, planar, holonomic, self._yaw_wrap, count, c._last_touch,
                    c._episode_depth, estimate, state, self._geom, self._dist)
            except SystemError as err:  # a Python signal handler raised while compiled code ran (SIGINT, SIGTERM)
                raised = err.__cause__ or err.__context__
                if raised is None or isinstance(raised, Exception):
                    raise
                raise raised from None  # what the Python loop would have raised, e.g. KeyboardInterrupt
            c._prev_t, c._min_contact, c._min_estimate = float(state[0]), float(state[1]), float(state[2])
            remaining -= done
            if why == TIME_BACK:
                c.update()  # raises ValueError as on the Python path
            elif why != DONE:  # the rest of this step's CollisionCounter.update
                t = w.time
                c._contacts(t, onsets, old_depth, new_depth, math.inf)
                c._finish(t)


def control_period(world: World, tracker: Tracker, counter: CollisionCounter) -> Callable[[], None]:
    """The function advancing one control period: compiled where possible, else ``World.substeps``."""
    entry = native()
    if entry is not None:
        return CompiledPeriod(world, tracker, counter, entry)
    return lambda: world.substeps(tracker.apply, counter.update)
