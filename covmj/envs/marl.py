"""The Coverage-v0 task with one agent per robot: a PettingZoo ``ParallelEnv``.

Each robot of the team is an agent. Its observation is local: its own position and its Voronoi
cell's centroid, and the relative positions and velocities of its ``neighbours`` nearest agents in the
game (any team, obstacles included). Its reward is its own cell's share of the coverage-cost decrease
minus the penalty for collisions it took part in. Needs ``pettingzoo`` (``pip install covmj[marl]``).
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from covmj import checks
from covmj.envs import _common
from covmj.envs.coverage import CoverageTask
from covmj.render.camera import TopCamera

_REL_LIMIT, _SPEED_RATIO_LIMIT = 2.5, 5.0  # neighbours: up to a diagonal away, faster than the agent


class CoverageParallelEnv(_common.TaskEnv, ParallelEnv):
    """PettingZoo parallel Coverage; arguments as ``covmj/Coverage-v0`` plus ``neighbours`` (k, default 3).

    Observation of one agent (float32): x, y, cx, cy (mission space -> [-1, 1]); then per neighbour,
    nearest first: dx, dy (same scale), vx, vy of the neighbour (/ the agent's top speed) and
    a mask (1 = a neighbour, 0 = padding, its other entries 0). Action: (2,) in [-1, 1], as Coverage-v0.
    """

    metadata = {"render_modes": ["rgb_array"], "name": "covmj_coverage_v1", "is_parallelizable": True, "render_fps": 20}

    def __init__(self, *, scenario: str = "recharging", case: str | None = None, team: str | None = None,
                 episode_seconds: float | None = None, decision_period: float | None = None,
                 avoidance: bool | None = None, collision_penalty: float = 1.0, neighbours: int = 3,
                 overrides: Mapping[str, Any] | None = None, render_mode: str | None = None,
                 width: int = 640, height: int = 360) -> None:
        self._remember(locals())
        neighbours = checks.integer(neighbours, "neighbours", low=0)
        self.render_mode = _common.check_render_mode(render_mode)
        self.task = CoverageTask(scenario=scenario, case=case, team=team, episode_seconds=episode_seconds,
                                 decision_period=decision_period, avoidance=avoidance,
                                 collision_penalty=collision_penalty, overrides=overrides)
        self.k = int(neighbours)
        self.possible_agents = [f"{self.task.team}_{m}" for m in range(self.task.count)]  # World's agent names
        self.agents: list[str] = []
        per = np.array([_REL_LIMIT, _REL_LIMIT, _SPEED_RATIO_LIMIT, _SPEED_RATIO_LIMIT, 1.0])
        high = np.concatenate([np.full(4, _common.POS_LIMIT), np.tile(per, self.k)])
        low = -high
        low[4 + 4::5] = 0.0  # masks
        self._obs_space = spaces.Box(low.astype(np.float32), high.astype(np.float32), dtype=np.float32)
        self._act_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        state_low, state_high = self.task.observation_bounds()  # Coverage-v0's observation: the whole team
        self.state_space = spaces.Box(state_low.astype(np.float32), state_high.astype(np.float32), dtype=np.float32)
        self.metadata = {**self.metadata, "render_fps": 1.0 / self.task.decision_period}
        self._rng = np.random.default_rng()
        self._video = TopCamera(width, height)

    def state(self) -> np.ndarray:
        """The global state for centralised critics (MAPPO, QMIX): Coverage-v0's observation of the whole team
        (per robot x, y, vx, vy, cx, cy; then the fraction of the episode left), ``state_space``."""
        return self.task.observation().astype(np.float32)

    def observation_space(self, agent: str) -> spaces.Box:
        return self._obs_space

    def action_space(self, agent: str) -> spaces.Box:
        return self._act_space

    def reset(self, seed: int | None = None, options: dict | None = None):
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        sim_seed = seed if seed is not None else int(self._rng.integers(2**31 - 1))
        out = self._begin(sim_seed, options)
        self._episode, self._actions = (sim_seed, None), []
        return out

    def step(self, actions: Mapping[str, np.ndarray]):
        out = self._advance(actions)
        self._actions.append({a: np.array(v, copy=True) for a, v in actions.items()})
        return out

    def _begin(self, seed: int, options: dict | None):
        self.task.reset(seed)
        self.agents = list(self.possible_agents)
        return self._observations(), {a: {"seed": seed} for a in self.agents}

    def _advance(self, actions: Mapping[str, np.ndarray]):
        action = np.zeros((self.task.count, 2))
        for m, name in enumerate(self.possible_agents):
            if name in actions:
                action[m] = np.asarray(actions[name], dtype=float).reshape(2)
        _, _, info, truncated, onsets = self.task.step(action)
        penalty = self.task.collision_penalty
        rewards = {a: float(self.task.cell_terms[m] - penalty * onsets[m]) for m, a in enumerate(self.possible_agents)}
        infos = {a: {"reward_coverage": float(self.task.cell_terms[m]),
                     "reward_collisions": -penalty * float(onsets[m]), "coverage_ratio": info["coverage_ratio"]}
                 for m, a in enumerate(self.possible_agents)}
        observations = self._observations()
        terminations = {a: False for a in self.agents}
        truncations = {a: truncated for a in self.agents}
        if truncated:
            self.agents = []
        return observations, rewards, terminations, truncations, infos

    def _observations(self) -> dict[str, np.ndarray]:
        task, sim = self.task, self.task.sim
        xy = sim.positions()
        vel = sim.velocities()
        present = sim.in_game()
        out = {}
        for m, name in enumerate(self.possible_agents):
            i = int(task.agents[m])
            o = np.zeros(self._obs_space.shape)
            o[0:2] = task.frame.positions(xy[i])
            o[2:4] = task.frame.positions(task.state.centroids[m])
            others = np.flatnonzero(present)
            others = others[others != i]
            if self.k and len(others):
                d = np.hypot(*(xy[others] - xy[i]).T)
                nearest = others[np.argsort(d, kind="stable")[:self.k]]
                rows = np.zeros((len(nearest), 5))
                rows[:, 0:2] = task.frame.lengths(xy[nearest] - xy[i])
                rows[:, 2:4] = vel[nearest] / task.speed[m]
                rows[:, 4] = 1.0
                o[4:4 + 5 * len(nearest)] = rows.reshape(-1)
            out[name] = np.clip(o, self._obs_space.low, self._obs_space.high).astype(np.float32)
        return out
