"""What Perturbation-v1 computes once per seed and keeps: the converged start and the unperturbed twin.

* ``converged_start``: the seed's deployment run (the episode's scenario from the file's start region, no
  obstacles, the lowest noise) stepped until the coverage team converges; its robots' poses then. An episode
  starts from them as explicit start poses, so the start is the same under either plant.
* ``twin``: the same episode with nothing perturbed (the same seed and start, no obstacles, the lowest noise):
  H / bound and the robots' smallest clearance at every decision step. A policy's reward is measured against
  it, so what the start contributes cancels.

Both are deterministic functions of their scenario table, seed and plant, so they are cached in this process
by those (``CACHE``); a cache miss costs one run.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from typing import Any, Callable, Mapping

import numpy as np

from covmj.envs.episodes import scenario_of

MAX_DEPLOY_SECONDS = 150.0  # s: a deployment that has not converged by then starts the episode as it stands


@dataclass(frozen=True)
class Start:
    """Robot poses (R, 3) at the end of a deployment run; ``converged_at`` (s) None if it never converged."""

    poses: np.ndarray
    converged_at: float | None


@dataclass(frozen=True)
class Twin:
    """The unperturbed episode after each step k = 0 .. K of the env (k = 0: the start)."""

    ratio: np.ndarray  # (K + 1,) H / bound
    clearance: np.ndarray  # (K + 1,) the robots' smallest clearance so far (m), sampled every control tick
    step_clearance: np.ndarray  # (K + 1,) their smallest clearance during step k (k = 0: at the start)
    collisions: np.ndarray  # (K + 1,) collision onsets so far


class RobotClearance:
    """A ``Simulation`` listener: the smallest footprint gap (m) between a robot and any other agent, over the
    control ticks so far (``least``) and since the last ``begin_step()`` (``step_least``), sampled at each tick's
    end (parked obstacles are 50 m away and never count)."""

    def __init__(self, robots: np.ndarray, radii: np.ndarray, poses: np.ndarray) -> None:
        self.robots = np.asarray(robots)
        self.radii = np.asarray(radii, dtype=float)
        n = len(self.radii)
        self._self = np.zeros((len(self.robots), n), dtype=bool)
        self._self[np.arange(len(self.robots)), self.robots] = True
        self.now = self.gap(poses)
        self.least = self.step_least = self.now

    def begin_step(self) -> None:
        self.step_least = np.inf

    def gap(self, poses: np.ndarray) -> float:
        xy = np.asarray(poses)[:, :2]
        d = np.hypot(*(xy[self.robots, None, :] - xy[None, :, :]).transpose(2, 0, 1))
        d -= self.radii[self.robots, None] + self.radii[None, :]
        d[self._self] = np.inf
        return float(d.min())

    def __call__(self, record: Any) -> None:
        self.now = self.gap(record.poses)
        self.least = min(self.least, self.now)
        self.step_least = min(self.step_least, self.now)


def key_of(table: Mapping[str, Any], *extra: Any) -> str:
    """A digest of a scenario table and what else decides a run (seed, plant)."""
    text = json.dumps([table, *extra], sort_keys=True, default=float)
    return hashlib.sha256(text.encode()).hexdigest()


CACHE: dict[str, Any] = {}  # key_of(...) -> Start or Twin, this process's


def cached(key: str, make: Callable[[], Any]) -> Any:
    if key not in CACHE:
        CACHE[key] = make()
    return CACHE[key]


def converged_start(table: Mapping[str, Any], seed: int, physics: str, robot_team: str) -> Start:
    """The robots' poses where the deployment run of ``table`` (a corner start, nothing perturbed) converges."""
    from covmj.sim import Simulation

    def make() -> Start:
        deploy = {**table, "scenario": {**table["scenario"], "duration": MAX_DEPLOY_SECONDS}}
        sim = Simulation(scenario_of(deploy, "deployment"), seed=seed, physics=physics)
        team = sim.behaviour(robot_team)
        while not sim.done and team.converged_at is None:
            sim.step()
        return Start(poses=sim.poses()[team.agents].copy(), converged_at=team.converged_at)

    return cached(key_of(table, seed, physics, "start"), make)


def twin(table: Mapping[str, Any], seed: int, physics: str, robot_team: str, step_ticks: tuple[int, ...]) -> Twin:
    """The unperturbed episode ``table`` (no entries, the lowest noise), read after each step of ``step_ticks``
    control ticks."""
    from covmj.sim import Simulation

    def make() -> Twin:
        sim = Simulation(scenario_of(table, "twin"), seed=seed, physics=physics)
        robots = sim.behaviour(robot_team).agents
        watch = RobotClearance(robots, sim.plant.agents.radii, sim.poses())
        sim.listeners.append(watch)
        cost, bound = sim.coverage_cost()
        ratio, clearance, step_clearance, collisions = [cost / bound], [watch.least], [watch.least], [0]
        for ticks in step_ticks:
            watch.begin_step()
            for _ in range(ticks):
                if sim.done:
                    break
                sim.step()
            rec = sim.last_record
            ratio.append(rec.cost / rec.bound)
            clearance.append(watch.least)
            step_clearance.append(watch.step_least)
            collisions.append(len(sim.events))
        return Twin(ratio=np.array(ratio), clearance=np.array(clearance), step_clearance=np.array(step_clearance),
                    collisions=np.array(collisions))

    return cached(key_of(table, seed, physics, list(step_ticks), "twin"), make)
