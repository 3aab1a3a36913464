"""``covmj/Coverage-v0``: learn the coverage law of one team on top of safe avoidance.

The action replaces the team's preferred velocities (its behaviour's output) every control tick; they
then go through ORCA (with the scenario's α and non-holonomic constraints), tracking and MuJoCo physics
exactly as the coverage law's output would. ``CoverageTask`` is shared with the PettingZoo env
(``covmj.envs.marl``). Full documentation: ``docs/envs.md``.
"""

from __future__ import annotations

from typing import Any, Mapping

import gymnasium
import numpy as np
from gymnasium import spaces

from covmj import checks
from covmj.control import coverage
from covmj.control.behaviours import REGISTRY
from covmj.control.behaviours.base import saturate
from covmj.envs import _common
from covmj.plant import PLANTS
from covmj.render.camera import TopCamera



class CoverageTask:
    """One team's preferred velocities as the action; ``reset(seed)``, ``step(action)``, no RL library.

    Observation (float64, robot-major): per robot x, y (mission space -> [-1, 1]), vx, vy (/ top speed),
    cx, cy (its Voronoi cell's centroid, same frame); then the fraction of the episode left.
    """

    def __init__(self, *, scenario: str = "recharging", case: str | None = None, team: str | None = None,
                 episode_seconds: float | None = None, decision_period: float | None = None,
                 avoidance: bool | None = None, collision_penalty: float = 1.0,
                 overrides: Mapping[str, Any] | None = None, physics: str | None = None) -> None:
        if physics is not None and physics not in PLANTS:
            raise ValueError(f"physics: expected None or one of {PLANTS}, got {physics!r}")
        self.physics = physics
        if overrides is not None and not isinstance(overrides, Mapping):
            raise ValueError(f"overrides: expected a mapping of scenario tables, got {overrides!r}")
        if episode_seconds is not None:
            episode_seconds = _common.positive(episode_seconds, "episode_seconds")
        self.scenario = _common.scenario(scenario, case, **dict(overrides or {}))
        self.episode_seconds = episode_seconds if episode_seconds is not None else self.scenario.duration
        ctrl_dt = self.scenario.physics.ctrl_dt
        self.ticks = 1 if decision_period is None else _common.whole_ticks(decision_period, ctrl_dt, "decision_period")
        self.decision_period = self.ticks * ctrl_dt
        if avoidance is not None and not isinstance(avoidance, bool):
            raise ValueError(f"avoidance: expected None, True or False, got {avoidance!r}")
        self.avoidance = avoidance
        self.collision_penalty = _common.non_negative(collision_penalty, "collision_penalty")
        steerable = [t.name for t in self.scenario.teams if REGISTRY[t.behaviour].reactive]
        if team is None:
            first = [t.name for t in self.scenario.teams if REGISTRY[t.behaviour].covers]
            if not first:
                raise ValueError(f"team: {self.scenario.name} has no coverage team; name one of {steerable}")
            team = first[0]
        if team not in steerable:
            names = [t.name for t in self.scenario.teams]
            why = "an obstacles team follows its own velocity" if team in names else "unknown team"
            raise ValueError(f"team: expected one of {steerable}, got {team!r} ({why})")
        self.team = team
        self.count = next(t.count for t in self.scenario.teams if t.name == team)
        self.frame = _common.Frame(self.scenario.region.bounds)
        self.sim = None

    # ------------------------------------------------------------------ bounds
    def observation_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        pos, vel = _common.POS_LIMIT, _common.VEL_LIMIT
        per = np.array([pos, pos, vel, vel, pos, pos])
        high = np.concatenate([np.tile(per, self.count), [1.0]])
        low = -high
        low[-1] = 0.0
        return low, high

    # ------------------------------------------------------------------ episode
    def reset(self, seed: int) -> np.ndarray:
        from covmj.sim import Simulation  # MuJoCo: only when an episode runs

        self.sim = sim = Simulation(self.scenario, seed=seed, avoidance=self.avoidance, duration=self.episode_seconds,
                                    physics=self.physics)
        self.agents = sim.behaviour(self.team).agents
        self.speed = _common.top_speeds(sim, self.team)
        self.bound = coverage.lower_bound(sim.mission_space, self.count)
        self._bounds = self.observation_bounds()
        self.state = coverage.coverage_state(sim.positions()[self.agents], sim.mission_space)
        return self.observation()

    def velocities(self, action: np.ndarray) -> np.ndarray:
        """Preferred velocities (k, 2) m/s from an action in [-1, 1]: scaled, norm-clipped at top speed."""
        a = np.clip(checks.array(action, "action", (self.count, 2)), -1.0, 1.0)
        return saturate(a * self.speed[:, None], self.speed)

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, dict[str, Any], bool, np.ndarray]:
        """One decision step; returns observation, reward, info, truncated and each robot's collision onsets."""
        sim = self.sim
        v = self.velocities(action)
        before_events = len(sim.events)
        cells_before = self.state.cell_costs
        for _ in range(self.ticks):
            if sim.done:
                break
            sim.step(preferred={self.team: v})
        self.state = coverage.coverage_state(sim.positions()[self.agents], sim.mission_space)
        onsets = np.zeros(self.count, dtype=int)
        index = {int(i): k for k, i in enumerate(self.agents)}
        new_events = sim.events[before_events:]
        for e in new_events:
            for i in e.event.agents:
                if int(i) in index:
                    onsets[index[int(i)]] += 1
        team_onsets = sum(1 for e in new_events if any(int(i) in index for i in e.event.agents))
        self.cell_terms = (cells_before - self.state.cell_costs) / self.bound
        terms = {"reward_coverage": float(self.cell_terms.sum()),
                 "reward_collisions": -self.collision_penalty * team_onsets}
        total, by_kind = len(sim.events), sim.collision_counts()
        info = {**terms, "coverage_cost": self.state.cost, "coverage_ratio": self.state.cost / self.bound,
                "time": sim.time, "collisions_step": team_onsets, "collisions": total, "collisions_by_kind": by_kind}
        return self.observation(), float(sum(terms.values())), info, bool(sim.done), onsets

    def observation(self) -> np.ndarray:
        sim = self.sim
        out = np.empty((self.count, 6))
        out[:, 0:2] = self.frame.positions(sim.positions()[self.agents])
        out[:, 2:4] = sim.velocities()[self.agents] / self.speed[:, None]
        out[:, 4:6] = self.frame.positions(self.state.centroids)
        flat = np.concatenate([out.reshape(-1), [max(0.0, 1.0 - sim.time / self.episode_seconds)]])
        return np.clip(flat, *self._bounds)


class CoverageEnv(_common.TaskEnv, gymnasium.Env):
    """``covmj/Coverage-v0``; arguments and spaces in ``docs/envs.md``.

    | argument          | unit | default      | meaning                                                         |
    |-------------------|------|--------------|-----------------------------------------------------------------|
    | scenario          | -    | "recharging" | a bundled scenario name or a .toml path                         |
    | case              | -    | None         | a ``[cases.<name>]`` of the file                                |
    | team              | -    | None         | the team steered (None: the first coverage team)                |
    | episode_seconds   | s    | None         | simulated time until truncation (None: the scenario's duration) |
    | decision_period   | s    | None         | one action per this much time, whole ticks (None: one tick)     |
    | avoidance         | -    | None         | None: the scenario's; False: no ORCA                            |
    | collision_penalty | -    | 1.0          | reward lost per collision onset involving the team              |
    | overrides         | -    | None         | scenario tables merged last (``load_scenario(**overrides)``)    |
    | render_mode       | -    | None         | "rgb_array": the top camera                                     |
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 20}

    def __init__(self, *, scenario: str = "recharging", case: str | None = None, team: str | None = None,
                 episode_seconds: float | None = None, decision_period: float | None = None,
                 avoidance: bool | None = None, collision_penalty: float = 1.0,
                 overrides: Mapping[str, Any] | None = None, render_mode: str | None = None,
                 width: int = 640, height: int = 360) -> None:
        self._remember(locals())
        self.render_mode = _common.check_render_mode(render_mode)
        self.task = CoverageTask(scenario=scenario, case=case, team=team, episode_seconds=episode_seconds,
                                 decision_period=decision_period, avoidance=avoidance,
                                 collision_penalty=collision_penalty, overrides=overrides)
        self.metadata = {**self.metadata, "render_fps": 1.0 / self.task.decision_period}
        self._spaces(np.float64)
        self._video = TopCamera(width, height)

    def _spaces(self, dtype: Any) -> None:
        """The task's observation bounds and a (team size, 2) action box in ``dtype`` (v0: float64, v1: float32)."""
        low, high = self.task.observation_bounds()
        self.observation_space = spaces.Box(low.astype(dtype), high.astype(dtype), dtype=dtype)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(self.task.count, 2), dtype=dtype)

    def _begin(self, seed: int, options: dict | None) -> tuple[np.ndarray, dict]:
        obs = self.task.reset(seed)
        return self._typed(obs), {"coverage_ratio": float(self.task.state.cost / self.task.bound), "seed": seed}

    def _advance(self, action) -> tuple:
        obs, reward, info, truncated, _ = self.task.step(action)
        return self._typed(obs), reward, False, truncated, info

    def _typed(self, obs: np.ndarray) -> np.ndarray:
        """The observation in the space's dtype (v0: float64, as the task computes it; v1: float32)."""
        return obs if obs.dtype == self.observation_space.dtype else obs.astype(self.observation_space.dtype)


class CoverageV1Env(CoverageEnv):
    """``covmj/Coverage-v1``: Coverage-v0 with ``float32`` spaces, a 0.5 s decision period by default (420 steps
    for ``recharging``), ``physics`` (``"mujoco"`` or ``"kinematic"``; None: the scenario's) and ``render()`` with
    the overlays of ``covmj run --video`` (``render_mode`` ``"rgb_array"`` or ``"rgb_array_list"``, ``render_fps``
    frames per simulated second). Arguments otherwise as Coverage-v0 (``docs/envs.md``).
    """

    metadata = {"render_modes": ["rgb_array", "rgb_array_list"], "render_fps": 10}

    def __init__(self, *, scenario: str = "recharging", case: str | None = None, team: str | None = None,
                 episode_seconds: float | None = None, decision_period: float | None = 0.5,
                 avoidance: bool | None = None, collision_penalty: float = 1.0,
                 overrides: Mapping[str, Any] | None = None, physics: str | None = None,
                 render_mode: str | None = None, render_fps: float = 10.0, width: int = 640, height: int = 360) -> None:
        self._remember(locals())
        self.render_mode = _common.check_render_mode(render_mode, ("rgb_array", "rgb_array_list"))
        self.task = CoverageTask(scenario=scenario, case=case, team=team, episode_seconds=episode_seconds,
                                 decision_period=decision_period, avoidance=avoidance,
                                 collision_penalty=collision_penalty, overrides=overrides, physics=physics)
        self._video = _common.EnvVideo(render_fps, self.task.scenario.physics.ctrl_dt, width, height)
        self.metadata = {**self.metadata, "render_fps": self._video.fps}
        self._spaces(np.float32)

