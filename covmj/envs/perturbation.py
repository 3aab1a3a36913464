"""``covmj/Perturbation-v0``: the agent is the experimenter of the paper's §4.4 (Fig. 5).

A team of 12 e-puck-sized robots deploys by Voronoi coverage (``scenarios/perturbation.toml``); every
decision step the policy says whether an obstacle enters, where along the bottom edge, how large, and
(optionally) the sensing-noise level. Obstacles cross bottom to top as in the scenario: non-cooperative,
avoided with α = 1. Full documentation (spaces, layout, reward, arguments): ``docs/envs.md``.

MuJoCo compiles geom sizes, so obstacles cannot grow: the env composes a pool of ``pool_size``
obstacles at each of ``size_levels`` radii spread evenly between the paper's small and large radius,
and the action's size picks the free obstacle of the closest radius.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

from covmj import checks
from covmj.control.behaviours import REGISTRY
from covmj.envs import _common
from covmj.render.camera import TopCamera
from covmj.scenario import Scenario, Team, agent_radius

ROBOT_MODELS = ("epuck_holonomic", "epuck")  # holonomic or differential-drive e-pucks
NOISE_RANGE = (0.01, 0.05)  # m, the paper's cases (i) and (ii)
ROBOT_TEAM = "robots"
_ENTRY_GAP = 0.5  # of the smaller radius, kept between a new obstacle and one still near the entry line
_RATIO_LIMIT = 1000.0  # H / bound is clipped here (a finite Box bound); deployed teams are near 1


@dataclass(frozen=True)
class Layout:
    """Where each part of the flat observation sits (slices into the vector)."""

    robots: slice  # (n_robots, 4): x, y (mission space -> [-1, 1]), vx, vy (/ top speed)
    obstacles: slice  # (pool, 4): x, y, radius / large radius, active mask (zeros when inactive)
    ratio: int  # H / lower bound
    time_left: int  # fraction of the episode left, 1 -> 0
    noise: int  # sensing-noise level, NOISE_RANGE -> [0, 1]
    size: int
    n_robots: int
    pool: int


def paper_scenario(case: str | None = None, **overrides: Any) -> Scenario:
    """``scenarios/perturbation.toml`` (a case of it), checked as ``covmj.load_scenario`` checks every file."""
    return _common.scenario("perturbation", case, **overrides)


def obstacle_team(scenario: Scenario) -> Team:
    """The scenario's obstacle pool (the team whose behaviour is the obstacle stream)."""
    return next(t for t in scenario.teams if REGISTRY[t.behaviour].starts_parked)


class PerturbationTask:
    """The Perturbation-v0 task without any RL library: ``reset(seed)``, ``step(action)``.

    Shared by the Gymnasium env and the dm_env env so both run the very same episode.
    """

    def __init__(self, *, episode_seconds: float = 40.0, decision_period: float = 1.0,
                 robots: str = "epuck_holonomic", control_noise: bool = True, sensing_noise: float = 0.01,
                 size_levels: int = 2, pool_size: int | None = None, collision_penalty: float = 1.0) -> None:
        self.episode_seconds = _common.positive(episode_seconds, "episode_seconds")
        if robots not in ROBOT_MODELS:
            raise ValueError(f"robots: expected one of {ROBOT_MODELS}, got {robots!r}")
        if not isinstance(control_noise, bool):
            raise ValueError(f"control_noise: expected True or False, got {control_noise!r}")
        lo, hi = NOISE_RANGE
        sensing_noise = _common.non_negative(sensing_noise, "sensing_noise")
        if not lo <= sensing_noise <= hi:
            raise ValueError(f"sensing_noise: expected a level in [{lo:g}, {hi:g}] m, got {sensing_noise:g}")
        size_levels = checks.integer(size_levels, "size_levels", low=1)
        self.collision_penalty = _common.non_negative(collision_penalty, "collision_penalty")
        self.control_noise, self.sensing_noise = control_noise, sensing_noise

        # Case (i) is the unperturbed base; the env, not the scenario's stream, decides entries.
        base = paper_scenario("i", duration=self.episode_seconds, obstacles={"rate": 0.0},
                              sensing={"noise": sensing_noise}, teams={ROBOT_TEAM: {"model": robots}})
        ctrl_dt = base.physics.ctrl_dt
        self.ticks = _common.whole_ticks(decision_period, ctrl_dt, "decision_period")
        self.decision_period = self.ticks * ctrl_dt
        pool = obstacle_team(base)
        small, large = agent_radius(pool), agent_radius(obstacle_team(paper_scenario("v")))  # the paper's two sizes
        self.radii = np.linspace(small, large, int(size_levels)) if size_levels > 1 else np.array([large])
        self.r_small, self.r_large = small, large
        self.speed = float(base.obstacles.speed)
        _, miny, _, maxy = base.region.bounds
        if pool_size is None:  # one entry every decision step, for a whole crossing of the largest obstacle
            crossing = (maxy - miny + 4 * large) / self.speed
            pool_size = math.ceil(crossing / self.decision_period) + 1
        if isinstance(pool_size, bool) or not isinstance(pool_size, (int, np.integer)) or pool_size < 1:
            raise ValueError(f"pool_size: expected an integer >= 1 or None, got {pool_size!r}")
        self.pool_size = int(pool_size)
        # One pool per size level (MuJoCo compiles geom sizes): radii between the two checked ones, pools sized
        # for one entry per decision step with injection off, so the scenario's checks hold as they are.
        pools = tuple(dataclasses.replace(pool, name=f"obstacles_{k}", radius=float(r), count=self.pool_size)
                      for k, r in enumerate(self.radii))
        self.scenario = base.replace(teams=tuple(t for t in base.teams if t is not pool) + pools)
        self.frame = _common.Frame(self.scenario.region.bounds)
        n_robots = next(t.count for t in self.scenario.teams if t.name == ROBOT_TEAM)
        pool = self.pool_size * len(self.radii)
        r_end = 4 * n_robots + 4 * pool
        self.layout = Layout(robots=slice(0, 4 * n_robots), obstacles=slice(4 * n_robots, r_end), ratio=r_end,
                             time_left=r_end + 1, noise=r_end + 2, size=r_end + 3, n_robots=n_robots, pool=pool)
        self.action_size = 4 if control_noise else 3
        self.sim = None

    # ------------------------------------------------------------------ bounds
    def observation_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        L = self.layout
        low, high = _common.perturbation_bounds(L)
        high[L.ratio] = _RATIO_LIMIT
        return low, high

    # ------------------------------------------------------------------ episode
    def reset(self, seed: int) -> np.ndarray:
        from covmj.sim import Simulation  # MuJoCo: only when an episode runs

        self.sim = sim = Simulation(self.scenario, seed=seed, duration=self.episode_seconds)
        robots = sim.behaviour(ROBOT_TEAM)
        self.robot_agents = robots.agents
        self.robot_speed = _common.top_speeds(sim, ROBOT_TEAM)
        streams = [sim.behaviour(f"obstacles_{k}") for k in range(len(self.radii))]
        self.streams = streams
        self.slot_level = np.repeat(np.arange(len(streams)), self.pool_size)
        self.slot_agent = np.concatenate([s.agents for s in streams])
        self.slot_radius = np.array([streams[k].radius for k in self.slot_level])
        self.parking = np.concatenate([s.parking for s in streams])
        self.exit_y = np.array([streams[k].exit_y for k in self.slot_level])
        self.active = np.zeros(len(self.slot_agent), dtype=bool)
        self.noise = self.sensing_noise
        cost, bound = sim.coverage_cost()
        self.ratio = float(cost / bound)
        return self.observation()

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, dict[str, Any], bool]:
        """Apply ``action`` for one decision step; return observation, reward, info, truncated."""
        sim = self.sim
        a = np.clip(checks.array(action, "action", (self.action_size,)), -1.0, 1.0)
        if self.control_noise:
            lo, hi = NOISE_RANGE
            self.noise = lo + (a[3] + 1) / 2 * (hi - lo)
            sim.set_sensing_noise(self.noise)
        entered = rejected = False
        if a[0] > 0:
            entered = self._enter(a[1], a[2])
            rejected = not entered
        events_before = len(sim.events)
        ratio_before = self.ratio
        for _ in range(self.ticks):
            if sim.done:
                break
            self._park_exited()
            sim.step(preferred=self._obstacle_velocities())
        rec = sim.last_record
        self.ratio = float(rec.cost / rec.bound)
        onsets = len(sim.events) - events_before
        total, by_kind = len(sim.events), sim.collision_counts()
        terms = {"reward_coverage": ratio_before - self.ratio, "reward_collisions": -self.collision_penalty * onsets}
        info = {**terms, "coverage_ratio": self.ratio, "coverage_cost": float(rec.cost), "time": sim.time,
                "sensing_noise": float(self.noise), "obstacles_active": int(self.active.sum()),
                "obstacle_entered": entered, "obstacle_rejected": rejected, "collisions_step": onsets,
                "collisions": total, "collisions_by_kind": by_kind}
        return self.observation(), float(sum(terms.values())), info, bool(sim.done)

    def _enter(self, where: float, size: float) -> bool:
        """Send in the free obstacle whose radius is closest to ``size``; False if none may enter."""
        wanted = self.r_small + (size + 1) / 2 * (self.r_large - self.r_small)
        free = np.flatnonzero(~self.active)
        if len(free) == 0:
            return False
        slot = int(free[np.argmin(np.abs(self.slot_radius[free] - wanted) + 1e-9 * free)])
        stream = self.streams[self.slot_level[slot]]
        x, y, r = self.entry_x(where, self.slot_radius[slot]), stream.entry_y, self.slot_radius[slot]
        others = np.flatnonzero(self.active)
        if not self.entry_clear(x, r, self.sim.positions()[self.slot_agent[others]], self.slot_radius[others]):
            return False  # it would overlap one still entering: obstacles never collide by our hand
        self.sim.place_agent(int(self.slot_agent[slot]), x, y, math.pi / 2, 0.0, self.speed)
        self.active[slot] = True
        return True

    def entry_x(self, where: float, radius: float) -> float:
        """Entry x (m) of ``where`` in [-1, 1] for an obstacle of ``radius``: the scenario's entry range."""
        minx, _, maxx, _ = self.scenario.region.bounds
        margin = self.scenario.obstacles.edge_margin + radius
        x0, x1 = minx + margin, maxx - margin
        return x0 + (float(where) + 1) / 2 * (x1 - x0)

    def entry_clear(self, x: float, radius: float, xy: np.ndarray, radii: np.ndarray) -> bool:
        """Whether a new obstacle at entry x is clear of active ones at ``xy`` (m) with ``radii``."""
        _, miny, _, _ = self.scenario.region.bounds
        y = miny - 2.0 * radius  # the scenario's entry line (ObstacleStream.entry_y)
        gap = np.hypot(xy[:, 0] - x, xy[:, 1] - y) - radius - radii
        return bool(np.all(gap >= _ENTRY_GAP * np.minimum(radius, radii)))

    def _park_exited(self) -> None:
        if not self.active.any():
            return
        ys = self.sim.positions()[self.slot_agent, 1]
        for slot in np.flatnonzero(self.active & (ys > self.exit_y)):
            px, py = self.parking[slot]
            self.sim.place_agent(int(self.slot_agent[slot]), px, py, 0.0, 0.0, 0.0)
            self.active[slot] = False

    def _obstacle_velocities(self) -> dict[str, np.ndarray]:
        out = {}
        for k, stream in enumerate(self.streams):
            v = np.zeros((self.pool_size, 2))
            v[self.active[k * self.pool_size:(k + 1) * self.pool_size], 1] = self.speed
            out[stream.name] = v
        return out

    def observation(self) -> np.ndarray:
        sim, L = self.sim, self.layout
        out = np.zeros(L.size)
        xy = sim.positions()
        vel = sim.velocities()
        robots = np.empty((L.n_robots, 4))
        robots[:, :2] = self.frame.positions(xy[self.robot_agents])
        robots[:, 2:] = vel[self.robot_agents] / self.robot_speed[:, None]
        out[L.robots] = robots.reshape(-1)
        obstacles = np.zeros((L.pool, 4))
        act = self.active
        obstacles[act, :2] = self.frame.positions(xy[self.slot_agent[act]])
        obstacles[act, 2] = self.slot_radius[act] / self.r_large
        obstacles[act, 3] = 1.0
        out[L.obstacles] = obstacles.reshape(-1)
        out[L.ratio] = self.ratio
        out[L.time_left] = max(0.0, 1.0 - sim.time / self.episode_seconds)
        lo, hi = NOISE_RANGE
        out[L.noise] = (self.noise - lo) / (hi - lo)
        low, high = self._bounds if hasattr(self, "_bounds") else self._cache_bounds()
        return np.clip(out, low, high)

    def _cache_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        self._bounds = self.observation_bounds()
        return self._bounds


class PerturbationEnv(_common.TaskEnv, gymnasium.Env):
    """``covmj/Perturbation-v0``; arguments and spaces in ``docs/envs.md``.

    | argument          | unit | default             | meaning                                                  |
    |-------------------|------|---------------------|----------------------------------------------------------|
    | episode_seconds   | s    | 40.0                | simulated time until truncation (the paper's runs)       |
    | decision_period   | s    | 1.0                 | one action per this much simulated time (whole ticks)    |
    | robots            | -    | "epuck_holonomic"   | robot model: "epuck_holonomic" or differential "epuck"   |
    | control_noise     | -    | True                | action[3] sets the sensing noise in [0.01, 0.05] m       |
    | sensing_noise     | m    | 0.01                | the level at reset (and throughout if not controlled)    |
    | size_levels       | -    | 2                   | obstacle radii between the paper's small and large       |
    | pool_size         | -    | None (enough)       | obstacles per radius; None: one per step for a crossing  |
    | collision_penalty | -    | 1.0                 | reward lost per collision onset                          |
    | render_mode       | -    | None                | "rgb_array": the top camera                              |
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 1}

    def __init__(self, *, episode_seconds: float = 40.0, decision_period: float = 1.0,
                 robots: str = "epuck_holonomic", control_noise: bool = True, sensing_noise: float = 0.01,
                 size_levels: int = 2, pool_size: int | None = None, collision_penalty: float = 1.0,
                 render_mode: str | None = None, width: int = 640, height: int = 360) -> None:
        self._remember(locals())
        self.render_mode = _common.check_render_mode(render_mode)
        self.task = PerturbationTask(episode_seconds=episode_seconds, decision_period=decision_period, robots=robots,
                                     control_noise=control_noise, sensing_noise=sensing_noise,
                                     size_levels=size_levels, pool_size=pool_size,
                                     collision_penalty=collision_penalty)
        self.metadata = {**self.metadata, "render_fps": 1.0 / self.task.decision_period}
        low, high = self.task.observation_bounds()
        self.observation_space = spaces.Box(low.astype(np.float32), high.astype(np.float32), dtype=np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(self.task.action_size,), dtype=np.float32)
        self._video = TopCamera(width, height)

    def _begin(self, seed: int, options: dict | None) -> tuple[np.ndarray, dict]:
        obs = self.task.reset(seed)  # v0 reads no options (Perturbation-v1 does)
        return obs.astype(np.float32), {"coverage_ratio": float(self.task.ratio), "seed": seed}

    def _advance(self, action) -> tuple:
        obs, reward, info, truncated = self.task.step(action)
        return obs.astype(np.float32), reward, False, truncated, info
