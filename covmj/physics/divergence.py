"""Divergence: a run whose physics went wrong stops and says when and who, rather than report numbers.

``DivergenceCheck(world)(t)`` runs once per control tick (a few numpy reductions) and raises ``Diverged``
when any of these holds since the last tick:

| sign                          | why it means the run is no longer physics                                   |
|-------------------------------|------------------------------------------------------------------------------|
| a MuJoCo warning counter rose | bad qpos / qvel / qacc / ctrl: MuJoCo *reset the data* (time back to 0)      |
| a non-finite qpos or qvel     | NaN or inf spreads to every agent through contacts and ORCA                  |
| a diff-drive base tilted      | beyond ``TILT_LIMIT_DEG``: it is falling or has flipped                      |
| a diff-drive base lifted      | more than ``LIFT_LIMIT`` x its wheel radius above its resting height         |

The limits are far from what normal runs show: in every bundled scenario at every physics step up to
0.05 s, with and without avoidance, tilts stay under 4 deg and no base rises 1.1 mm (docs/scenarios.md).
"""

from __future__ import annotations

import math
from contextlib import contextmanager
from typing import Iterator

import mujoco
import numpy as np

from covmj.physics.world import World
from covmj.plant import Diverged  # re-exported: covmj.physics.divergence.Diverged

TILT_LIMIT_DEG = 30.0  # deg between a diff-drive base's up axis and the world's
LIFT_LIMIT = 0.5  # wheel radii a diff-drive base may rise above its start height

# The warnings after which MuJoCo resets mjData (mj_checkPos/Vel/Acc) or zeroes the controls.
_RESETS = (mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL, mujoco.mjtWarning.mjWARN_BADQACC,
           mujoco.mjtWarning.mjWARN_BADCTRL)
_RESET_INDEX = np.array([int(w) for w in _RESETS])
_WHAT = {mujoco.mjtWarning.mjWARN_BADQPOS: "position", mujoco.mjtWarning.mjWARN_BADQVEL: "velocity",
         mujoco.mjtWarning.mjWARN_BADQACC: "acceleration", mujoco.mjtWarning.mjWARN_BADCTRL: "control"}


class DivergenceCheck:
    """Check a ``World`` for divergence once per control tick; see the module docstring."""

    def __init__(self, world: World) -> None:
        self.world = world
        m = world.model
        self._agent_of_dof = world.agent_of_dof
        qpos_agent = np.full(m.nq, -1, dtype=int)  # qpos and dof addresses differ (free joints: 7 vs 6)
        for j in range(m.njnt):
            size = {0: 7, 1: 4}.get(int(m.jnt_type[j]), 1)  # free, ball, slide/hinge
            qpos_agent[m.jnt_qposadr[j]:m.jnt_qposadr[j] + size] = world.agent_of_body[m.jnt_bodyid[j]]
        self._agent_of_qpos = qpos_agent
        self._counts = self._warnings()
        self._cos_tilt = math.cos(math.radians(TILT_LIMIT_DEG))
        dd = world.wheeled_index  # planar diff drives have no free base that could tilt or lift
        self._dd = dd
        self._z_limit = world.data.qpos[world.root_qpos + 2].copy() + LIFT_LIMIT * np.array(
            [world.specs[i].wheel_radius for i in dd], dtype=float)

    def _warnings(self) -> np.ndarray:
        return self.world.data.warning.number[_RESET_INDEX]  # one read of every counter (a copy)

    def __call__(self, t: float) -> None:
        """Raise ``Diverged`` (at time ``t``, s) if the world shows a sign of divergence."""
        data, w = self.world.data, self.world
        counts = self._warnings()
        if np.any(counts > self._counts):
            k = int(np.argmax(counts > self._counts))
            kind = _RESETS[k]
            dof = int(data.warning[int(kind)].lastinfo)
            table = self._agent_of_dof if kind != mujoco.mjtWarning.mjWARN_BADCTRL else None
            agent = self._name(table[dof] if table is not None and 0 <= dof < len(table) else -1)
            self._counts = counts
            raise Diverged(t, agent, f"MuJoCo found a non-finite or huge {_WHAT[kind]} (index {dof}) and reset "
                                     "the simulation")
        if not (np.isfinite(data.qpos).all() and np.isfinite(data.qvel).all()):
            bad_q = np.flatnonzero(~np.isfinite(data.qpos))
            agent = self._agent_of_qpos[bad_q[0]] if bad_q.size else \
                self._agent_of_dof[np.flatnonzero(~np.isfinite(data.qvel))[0]]
            raise Diverged(t, self._name(agent), "non-finite position or velocity")
        if self._dd.size:
            q = data.qpos[w.root_quat_qpos]
            up_z = 1.0 - 2.0 * (q[:, 1] ** 2 + q[:, 2] ** 2)  # z of the body's up axis in the world
            tilted = np.flatnonzero(up_z < self._cos_tilt)
            if tilted.size:
                j = int(tilted[0])
                angle = math.degrees(math.acos(max(-1.0, min(1.0, float(up_z[j])))))
                raise Diverged(t, self._name(self._dd[j]), f"base tilted {angle:.0f} deg (limit {TILT_LIMIT_DEG:g} "
                                                           "deg: it fell over)")
            z = data.qpos[w.root_qpos + 2]
            lifted = np.flatnonzero(z > self._z_limit)
            if lifted.size:
                j = int(lifted[0])
                raise Diverged(t, self._name(self._dd[j]), f"base {float(z[j] - self._z_limit[j]):.3g} m above its "
                                                           f"limit ({LIFT_LIMIT:g} wheel radii off the floor)")

    def _name(self, agent: int) -> str:
        return self.world.names[agent] if 0 <= agent < self.world.n else "(none identified)"


@contextmanager
def quiet_mujoco() -> Iterator[list[str]]:
    """Collect MuJoCo's warnings in a list instead of printing them and writing MUJOCO_LOG.TXT in the cwd.

    Process-wide while active (MuJoCo has one warning callback); the command line wraps a run in it.
    """
    seen: list[str] = []
    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(seen.append)
    try:
        yield seen
    finally:
        mujoco.set_mju_user_warning(previous)
