"""dm_env environments (the interface of dm_control, Acme and friends): ``load("perturbation", ...)``.

A ``dm_env.Environment`` written directly, not dm_control's ``control.Environment``: that class's
Physics/Task split steps physics as ``task.before_step(action); physics.step(n_sub_steps)``, with the
controls fixed over the substeps. One covmj control tick is more than that: sensing, behaviours,
ORCA and tracking plan the tick, then the tracker recomputes wheel torques at *every* physics substep
and the collision counter reads every substep's contacts (``Simulation.step``). Fitting it into a
``Physics.step`` would mean a second copy of the loop; a ``Physics`` wrapper that called
``Simulation.step`` would need ``Simulation`` to hand over a dm_control ``Physics`` built on its own
``MjData`` (not available today). So the task classes shared with the Gymnasium envs
(``PerturbationTask``, ``CoverageTask``) play dm_control's Task role, and ``Simulation`` its Physics.

Observations are dicts of arrays (dm_control style); an episode ends by truncation (discount 1).
"""

from __future__ import annotations

from collections import OrderedDict
from typing import Any

import dm_env
import numpy as np
from dm_env import specs

from covmj.envs.coverage import CoverageTask
from covmj.envs.perturbation import PerturbationTask
from covmj.envs.perturbation_v1 import PerturbationV1Task

TASKS = ("perturbation", "perturbation-v1", "coverage")


class TaskEnvironment(dm_env.Environment):
    """A ``dm_env.Environment`` over a covmj task; a fresh episode seed from ``seed`` at every reset."""

    def __init__(self, task: PerturbationTask | PerturbationV1Task | CoverageTask, seed: int | None = None) -> None:
        self._task = task
        self._rng = np.random.default_rng(seed)
        self._reset_next = True
        self._obs_spec = self._make_obs_spec()

    @property
    def task(self) -> PerturbationTask | PerturbationV1Task | CoverageTask:
        return self._task

    def reset(self) -> dm_env.TimeStep:
        self._reset_next = False
        flat = self._task.reset(int(self._rng.integers(2**31 - 1)))
        return dm_env.restart(self._structure(flat))

    def step(self, action) -> dm_env.TimeStep:
        if self._reset_next:
            return self.reset()
        flat, reward, _, truncated, *_ = self._task.step(action)
        obs = self._structure(flat)
        if truncated:
            self._reset_next = True
            return dm_env.truncation(reward, obs)
        return dm_env.transition(reward, obs)

    # ------------------------------------------------------------------ specs
    def _parts(self) -> list[tuple[str, Any, tuple[int, ...]]]:
        t = self._task
        if isinstance(t, PerturbationV1Task):
            return t.layout.parts()
        if isinstance(t, PerturbationTask):
            L = t.layout
            return [("robots", L.robots, (L.n_robots, 4)), ("obstacles", L.obstacles, (L.pool, 4)),
                    ("coverage_ratio", slice(L.ratio, L.ratio + 1), (1,)),
                    ("time_left", slice(L.time_left, L.time_left + 1), (1,)),
                    ("sensing_noise", slice(L.noise, L.noise + 1), (1,))]
        n = 6 * t.count
        return [("robots", slice(0, n), (t.count, 6)), ("time_left", slice(n, n + 1), (1,))]

    def _make_obs_spec(self) -> "OrderedDict[str, specs.BoundedArray]":
        low, high = self._task.observation_bounds()
        return OrderedDict((name, specs.BoundedArray(shape, np.float64, low[sl].reshape(shape), high[sl].reshape(shape),
                                                     name=name)) for name, sl, shape in self._parts())

    def _structure(self, flat: np.ndarray) -> "OrderedDict[str, np.ndarray]":
        return OrderedDict((name, np.asarray(flat[sl], dtype=np.float64).reshape(shape))
                           for name, sl, shape in self._parts())

    def observation_spec(self):
        return self._obs_spec

    def action_spec(self) -> specs.BoundedArray:
        t = self._task
        shape = (t.action_size,) if isinstance(t, (PerturbationTask, PerturbationV1Task)) else (t.count, 2)
        return specs.BoundedArray(shape, np.float64, -1.0, 1.0, name="action")

    def reward_spec(self) -> specs.Array:
        return specs.Array((), np.float64, name="reward")

    def discount_spec(self) -> specs.BoundedArray:
        return specs.BoundedArray((), np.float64, 0.0, 1.0, name="discount")

    def close(self) -> None:
        pass


def load(name: str, seed: int | None = None, **kwargs: Any) -> TaskEnvironment:
    """The dm_env environment ``name`` ("perturbation", "perturbation-v1" or "coverage"); ``kwargs`` as the
    Gymnasium env's (Perturbation-v1: its task's, without rendering)."""
    if name == "perturbation":
        return TaskEnvironment(PerturbationTask(**kwargs), seed)
    if name == "perturbation-v1":
        return TaskEnvironment(PerturbationV1Task(**kwargs), seed)
    if name == "coverage":
        return TaskEnvironment(CoverageTask(**kwargs), seed)
    raise ValueError(f"name: expected one of {TASKS}, got {name!r}")
