"""MuJoCo's C entry points, callable from compiled (numba) code, found and checked once.

A whole control period runs as one compiled call (``covmj.physics.period``): it calls ``mj_step`` of
``libmujoco`` directly and reads ``mjData.time``, ``mjData.ncon`` and the contact array in place. What
it needs is looked up here and *validated against the Python bindings* on a small probe model (a box on
a plane, stepped): the ``mj_step`` symbol, the byte offsets of ``time``, ``ncon`` and ``arena`` inside
``mjData``, where ``data.contact``'s ``dist`` and ``geom`` fields lie (contacts are the first thing in
the arena) and their stride. The raw ``mjModel*`` / ``mjData*`` come from the bindings' ``_address``
(the maintainers' answer for C interop, google-deepmind/mujoco#2564), read in ``raw_pointers`` only.

``native()`` returns a ``Native`` or None when anything does not validate; callers then keep the Python
path (``World.substeps``). Nothing here raises on a mismatch.

An ``mju_error`` inside ``mj_step`` (MuJoCo's fatal errors: stack or arena exhaustion, a broken model or
plugin) cannot become a Python exception on this path: the bindings turn it into one only around their
own wrappers, so the process ends instead. MuJoCo's warnings (bad qpos / qvel / qacc, contact or
constraint buffer full) are counters and the data reset it does on bad values keeps its meaning:
``covmj.physics.divergence`` reads the counters after the period, and the period stops at once when the
time goes back (the collision counter then raises as on the Python path).
"""

from __future__ import annotations

import ctypes
import glob
import os
from dataclasses import dataclass
from functools import lru_cache

import mujoco
import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

__all__ = ["Native", "call_step", "load_f64", "load_i32", "native"]

_I8P = ir.IntType(8).as_pointer()


# ----------------------------------------------------------------------------- compiled primitives
@intrinsic
def call_step(typingctx, fn, model, data):
    """Call the C function at address ``fn`` as ``void f(void *model, void *data)`` (``mj_step``)."""
    def codegen(context, builder, signature, args):
        fnty = ir.FunctionType(ir.VoidType(), [_I8P, _I8P])
        f = builder.inttoptr(args[0], fnty.as_pointer())
        builder.call(f, [builder.inttoptr(args[1], _I8P), builder.inttoptr(args[2], _I8P)])
        return context.get_dummy_value()
    return types.void(types.intp, types.intp, types.intp), codegen


@intrinsic
def load_i32(typingctx, address):
    """The int32 at ``address``."""
    def codegen(context, builder, signature, args):
        return builder.sext(builder.load(builder.inttoptr(args[0], ir.IntType(32).as_pointer())), ir.IntType(64))
    return types.int64(types.intp), codegen


@intrinsic
def load_f64(typingctx, address):
    """The float64 at ``address``."""
    def codegen(context, builder, signature, args):
        return builder.load(builder.inttoptr(args[0], ir.DoubleType().as_pointer()))
    return types.float64(types.intp), codegen


@njit(cache=True)
def _probe_steps(step, model, data, n, ncon_address, time_address, out):
    """Run ``n`` mj_steps through ``step``; record what the offsets read after each (ncon, time)."""
    for k in range(n):
        call_step(step, model, data)
        out[k, 0] = load_i32(ncon_address)
        out[k, 1] = load_f64(time_address)


# ----------------------------------------------------------------------------- look-up and validation
@dataclass(frozen=True)
class Native:
    """Addresses and offsets for the compiled period (validated; see the module docstring).

    ``step``: address of ``mj_step``; ``time``, ``ncon``, ``arena``: byte offsets inside ``mjData``;
    ``dist``, ``geom``: byte offsets of contact 0's fields from the arena start; ``stride``: bytes per contact.
    """

    step: int
    time: int
    ncon: int
    arena: int
    dist: int
    geom: int
    stride: int

    def pointers(self, model: mujoco.MjModel, data: mujoco.MjData) -> tuple[int, int, int]:
        """The raw ``mjModel*`` and ``mjData*`` of the bindings' objects, and where ``data``'s arena (and so
        its contact array) starts."""
        model_at, data_at = raw_pointers(model, data)
        return model_at, data_at, ctypes.c_void_p.from_address(data_at + self.arena).value or 0


def raw_pointers(model: mujoco.MjModel, data: mujoco.MjData) -> tuple[int, int]:
    """The ``mjModel*`` and ``mjData*`` behind the bindings' objects (their ``_address``: there is no public
    spelling; the maintainers point C interop to it, google-deepmind/mujoco#2564)."""
    return model._address, data._address  # noqa: SLF001


_PROBE = """<mujoco><option timestep="0.002"/><worldbody><geom type="plane" size="1 1 0.1"/>
<body pos="0 0 0.3"><freejoint/><geom type="box" size="0.05 0.05 0.05"/></body></worldbody></mujoco>"""


def _validated() -> Native | None:
    files = sorted(glob.glob(os.path.join(os.path.dirname(mujoco.__file__), "libmujoco.so*")))
    if not files:
        return None
    lib = ctypes.CDLL(files[-1])
    step = ctypes.cast(lib.mj_step, ctypes.c_void_p).value
    m = mujoco.MjModel.from_xml_string(_PROBE)
    d = mujoco.MjData(m)
    model_at, base = raw_pointers(m, d)
    time = d.energy.ctypes.data - 8 - base  # time precedes energy[2]
    ncon = d.timer.duration.ctypes.data + int(mujoco.mjtTimer.mjNTIMER) * d.timer.duration.strides[0] - base
    arena = time + 8 + 16 + 8  # time, energy[2], buffer, arena
    if not (0 < ncon < time) or not d.contact.dist.size == 0:
        return None
    d.time = 1234.5678
    if ctypes.c_double.from_address(base + time).value != 1234.5678:
        return None
    d.time = 0.0
    # Falls onto the plane: no contacts first, then 4 (a resting box); both readings must follow the bindings.
    ref = mujoco.MjData(m)
    out = np.zeros((1, 2))
    native_ncon, python_ncon, times = [], [], []
    for _ in range(400):
        _probe_steps(step, model_at, base, 1, base + ncon, base + time, out)
        mujoco.mj_step(m, ref)
        native_ncon.append(int(out[0, 0]))
        python_ncon.append(int(d.ncon))
        times.append((out[0, 1], d.time, ref.time))
        if not (np.array_equal(d.qpos, ref.qpos) and np.array_equal(d.qvel, ref.qvel)):
            return None
    if native_ncon != python_ncon or len(set(native_ncon)) < 2 or any(a != b or a != c for a, b, c in times):
        return None
    start = ctypes.c_void_p.from_address(base + arena).value or 0
    c = d.contact
    dist, geom, stride = c.dist.ctypes.data - start, c.geom.ctypes.data - start, c.dist.strides[0]
    if not (0 <= dist < stride and 0 <= geom < stride and c.geom.strides == (stride, 4) and c.geom.dtype == np.int32
            and d.ncon > 1 and c.dist.dtype == np.float64):
        return None
    return Native(step, time, ncon, arena, dist, geom, stride)


@lru_cache(maxsize=1)
def native() -> Native | None:
    """The validated entry points of this process's MuJoCo, or None (use the Python path)."""
    if os.environ.get("COVMJ_PYTHON_PERIOD"):  # forces the Python path (tests, debugging)
        return None
    try:
        return _validated()
    except Exception:  # noqa: BLE001 - any failure to find or check an entry point means: the Python path
        return None
