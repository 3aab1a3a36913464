"""``covmj/Perturbation-v1``: perturb a converged team (paper §4.4, phase 2), rewarded against its unperturbed twin.

The episode starts from the seed's converged team (``covmj.envs.phase2``): the deployment run of
``scenarios/perturbation.toml`` stepped until coverage converges, cached per seed. Every decision step the policy
says whether an obstacle enters, where along the bottom edge and how large; each entry is one entry of the
episode's explicit ``obstacles.schedule``, so the episode is a scenario file (``write_run``). The reward is
measured against the *twin*: the same seed and start with nothing perturbed (no obstacles, the lowest noise),
whose curve is cached per seed, so the start's share of the return cancels.

Two objectives, one env (``objective``):

* ``"coverage"`` (the paper's question): ``reward_coverage`` is the step's change of the advantage
  ``A = twin H/bound - H/bound``, so the return is the final advantage: > 0 when the perturbed team ends at a
  lower coverage cost than the unperturbed one; ``reward_collisions`` = -``collision_penalty`` per onset.
* ``"collision"`` (the adversarial reading): ``reward_clearance`` is the step's change of the closeness
  ``C = ln(twin's / own smallest clearance so far)`` (the robots' gap to anybody, each at least
  ``clearance_floor``), so the return is the closeness of the episode's closest call: how many e-folds closer to
  contact the robots came than unperturbed (halving the gap earns 0.69, from 40 cm or from 2 cm); it earns when
  a closer call happens. ``reward_collisions`` = +``collision_reward`` per onset.

Collisions, clearance and the advantage are in ``info`` either way. ``physics`` is ``"mujoco"`` or
``"kinematic"`` (the paper's physics, 2.4x the simulated seconds per CPU second here). Documentation: ``docs/envs.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

import gymnasium
import numpy as np
from gymnasium import spaces

from covmj import checks
from covmj.control.behaviours.obstacles import FREE_AFTER, crossing_gaps, crossing_time, on_their_way
from covmj.envs import _common, episodes, phase2
from covmj.envs.perturbation import NOISE_RANGE, ROBOT_MODELS, ROBOT_TEAM, obstacle_team, paper_scenario
from covmj.plant import PLANTS
from covmj.scenario import agent_radius

OBJECTIVES = ("coverage", "collision")
STARTS = ("converged", "deployment")
NAME = "perturbation-v1"
_ENTRY_GAP = 0.5  # of the smaller radius, kept between an entering obstacle and every other scheduled one
_RATIO_LIMIT = 1000.0  # H / bound and the advantage are clipped here (finite Box bounds)
_CLEARANCE_LIMIT = 50.0  # clearance / robot radius is clipped here in the observation


@dataclass(frozen=True)
class Layout:
    """Where each part of the flat observation sits."""

    robots: slice  # (n_robots, 4): x, y (mission space -> [-1, 1]), vx, vy (/ top speed)
    obstacles: slice  # (pool, 4): x, y, radius / large radius, active mask (zeros while parked)
    ratio: int  # H / lower bound
    advantage: int  # twin H / bound - H / bound now
    clearance: int  # the robots' smallest clearance so far / the robots' radius
    time_left: int  # fraction of the episode left, 1 -> 0
    noise: int  # sensing-noise level, NOISE_RANGE -> [0, 1]
    size: int
    n_robots: int
    pool: int

    def parts(self) -> list[tuple[str, slice, tuple[int, ...]]]:
        """(name, slice, shape) of each part, for structured observations (dm_env)."""
        one = lambda i: slice(i, i + 1)  # noqa: E731
        return [("robots", self.robots, (self.n_robots, 4)), ("obstacles", self.obstacles, (self.pool, 4)),
                ("coverage_ratio", one(self.ratio), (1,)), ("advantage", one(self.advantage), (1,)),
                ("clearance", one(self.clearance), (1,)), ("time_left", one(self.time_left), (1,)),
                ("sensing_noise", one(self.noise), (1,))]


@dataclass(frozen=True)
class Episode:
    """What one reset decided: the seed, the start, the noise, the paper case whose obstacles come along."""

    seed: int
    start: str  # "converged", "deployment" or "poses"
    noise: float
    case: str | None
    start_poses: np.ndarray | None
    converged_at: float | None  # s into the deployment run (None: it did not converge, or no deployment)


class PerturbationV1Task:
    """The Perturbation-v1 task without any RL library: ``reset(seed, options)``, ``step(action)``."""

    def __init__(self, *, objective: str = "coverage", physics: str = "mujoco", episode_seconds: float = 40.0,
                 perturb_seconds: float | None = None, decision_period: float = 1.0, robots: str = "epuck_holonomic",
                 sensing_noise: float = 0.01, start: str = "converged", case: str | None = None, size_levels: int = 2,
                 pool_size: int | None = None, collision_penalty: float = 1.0, collision_reward: float = 1.0,
                 clearance_floor: float = 0.001) -> None:
        if objective not in OBJECTIVES:
            raise ValueError(f"objective: expected one of {OBJECTIVES}, got {objective!r}")
        if physics not in PLANTS:
            raise ValueError(f"physics: expected one of {PLANTS}, got {physics!r}")
        if robots not in ROBOT_MODELS:
            raise ValueError(f"robots: expected one of {ROBOT_MODELS}, got {robots!r}")
        size_levels = checks.integer(size_levels, "size_levels", low=1)
        self.objective, self.physics, self.robots = objective, physics, robots
        self.episode_seconds = _common.positive(episode_seconds, "episode_seconds")
        self.sensing_noise = self._noise(sensing_noise, "sensing_noise")
        self.start = self._start_name(start, "start")
        self.case = self._case(case, "case")
        self.collision_penalty = _common.non_negative(collision_penalty, "collision_penalty")
        self.collision_reward = _common.non_negative(collision_reward, "collision_reward")

        base = paper_scenario("i")  # the unperturbed case: its numbers, checked as every scenario is
        ctrl_dt = base.physics.ctrl_dt
        self.ctrl_dt = ctrl_dt
        self.ticks = _common.whole_ticks(decision_period, ctrl_dt, "decision_period")
        self.decision_period = self.ticks * ctrl_dt
        total = _common.whole_ticks(self.episode_seconds, ctrl_dt, "episode_seconds")
        if perturb_seconds is None:  # the paper's: inject for the first half (20 s), read the cost at the end (40 s)
            act = int(round(total / 2))
        else:
            act = _common.whole_ticks(perturb_seconds, ctrl_dt, "perturb_seconds")
        if act > total:
            raise ValueError(f"perturb_seconds: expected at most episode_seconds = {self.episode_seconds:g} s, got "
                             f"{perturb_seconds:g}")
        self.perturb_seconds = act * ctrl_dt
        # Ticks of each step: decisions every decision_period while the policy perturbs, then the settling as one
        # last step (its action is not used), as the paper's runs inject for 20 s and settle until 40 s.
        acting = [self.ticks] * (act // self.ticks) + ([act % self.ticks] if act % self.ticks else [])
        self.step_ticks = tuple(acting + ([total - act] if total > act else []))
        self.acting_steps = len(acting)
        self.steps = len(self.step_ticks)
        small, large = agent_radius(obstacle_team(base)), agent_radius(obstacle_team(paper_scenario("v")))
        self.radii = np.linspace(small, large, int(size_levels)) if size_levels > 1 else np.array([large])
        self.r_small, self.r_large = small, large
        self.speed = float(base.obstacles.speed)
        self.region_bounds = base.region.bounds
        minx, miny, maxx, maxy = self.region_bounds
        if pool_size is None:  # one entry every decision step, for a whole crossing of the largest obstacle
            pool_size = math.ceil((crossing_time(large, self.speed, miny, maxy) + FREE_AFTER) / self.decision_period) + 1
        if isinstance(pool_size, bool) or not isinstance(pool_size, (int, np.integer)) or pool_size < 1:
            raise ValueError(f"pool_size: expected an integer >= 1 or None, got {pool_size!r}")
        self.pool_size = int(pool_size)
        self.pools = [(f"obstacles_{k}", float(r), self.pool_size) for k, r in enumerate(self.radii)]
        robot_team = next(t for t in base.teams if t.name == ROBOT_TEAM)
        self.n_robots = robot_team.count
        self.robot_radius = agent_radius(robot_team) if robots == robot_team.model else None
        self.clearance_floor = _common.positive(clearance_floor, "clearance_floor")
        self.clearance_unit = small  # the robots' (and small obstacles') radius: the observation's clearance unit
        self.base_table = episodes.bundled_table("perturbation")
        self.edge_margin = float(base.obstacles.edge_margin)
        self.frame = _common.Frame(self.region_bounds)
        pool = self.pool_size * len(self.radii)
        end = 4 * self.n_robots + 4 * pool
        self.layout = Layout(robots=slice(0, 4 * self.n_robots), obstacles=slice(4 * self.n_robots, end), ratio=end,
                             advantage=end + 1, clearance=end + 2, time_left=end + 3, noise=end + 4, size=end + 5,
                             n_robots=self.n_robots, pool=pool)
        self.action_size = 3
        self._bounds = self.observation_bounds()
        self.sim = None
        self.episode: Episode | None = None

    # ------------------------------------------------------------------ arguments and options
    @staticmethod
    def _noise(value: Any, name: str) -> float:
        lo, hi = NOISE_RANGE
        value = _common.non_negative(value, name)
        if not lo <= value <= hi:
            raise ValueError(f"{name}: expected a level in [{lo:g}, {hi:g}] m, got {value:g}")
        return value

    @staticmethod
    def _start_name(value: Any, name: str) -> str:
        if not isinstance(value, str) or value not in STARTS:
            raise ValueError(f"{name}: expected one of {STARTS} or (for reset options) robot poses, got {value!r}")
        return value

    @staticmethod
    def _case(value: Any, name: str) -> str | None:
        from covmj.envs.baselines import paper_cases

        cases = paper_cases()
        if value is not None and value not in cases:
            raise ValueError(f"{name}: expected None or one of {', '.join(cases)}, got {value!r}")
        return value

    def _poses(self, value: Any) -> np.ndarray:
        a = np.asarray(value, dtype=float)
        if a.ndim != 2 or a.shape[0] != self.n_robots or a.shape[1] not in (2, 3) or not np.all(np.isfinite(a)):
            raise ValueError(f"options.start: expected {STARTS} or finite robot poses of shape ({self.n_robots}, 2) "
                             f"or ({self.n_robots}, 3), got {np.shape(value)}")
        return a if a.shape[1] == 3 else np.column_stack([a, np.zeros(len(a))])

    def parse_options(self, seed: int, options: Mapping[str, Any] | None) -> Episode:
        """The episode that ``reset(seed, options)`` runs (options: ``case``, ``start``, ``noise``)."""
        options = dict(options or {})
        unknown = sorted(set(options) - {"case", "start", "noise"})
        if unknown:
            raise ValueError(f"options: unknown {', '.join(map(repr, unknown))}; expected case, start, noise")
        case = self._case(options.get("case", self.case), "options.case")
        if "noise" in options:
            noise = self._noise(options["noise"], "options.noise")
        elif case is not None and "case" in options:
            noise = _case_params(case).noise
        else:
            noise = self.sensing_noise if self.case is None else _case_params(self.case).noise
        start = options.get("start", self.start)
        poses = None
        if isinstance(start, str):
            start = self._start_name(start, "options.start")
        else:
            poses, start = self._poses(start), "poses"
        converged_at = None
        if start == "converged":
            found = phase2.converged_start(self._table(seed, NOISE_RANGE[0], None, {}), seed, self.physics, ROBOT_TEAM)
            poses, converged_at = found.poses, found.converged_at
        return Episode(seed=int(seed), start=start, noise=float(noise), case=case, start_poses=poses,
                       converged_at=converged_at)

    # ------------------------------------------------------------------ scenario tables
    def _table(self, seed: int, noise: float, start_poses: np.ndarray | None,
               schedule: Mapping[str, Any], duration: float | None = None) -> dict[str, Any]:
        return episodes.episode_table(self.base_table, name=NAME, seed=seed,
                                      duration=self.episode_seconds if duration is None else duration, noise=noise,
                                      physics=self.physics, robots=self.robots, robot_team=ROBOT_TEAM, pools=self.pools,
                                      start_poses=start_poses, schedule=schedule)

    def table(self, duration: float | None = None) -> dict[str, Any]:
        """The scenario table of the running episode: its start, its noise, every entry scheduled so far."""
        e = self.episode
        schedule = {s.name: list(s.entries) for s in self.streams}
        return self._table(e.seed, e.noise, e.start_poses, schedule, duration)

    def case_schedule(self, case: str, seed: int) -> dict[str, list[tuple[float, float, float]]]:
        """Paper case ``case``'s obstacles as entries: its rate and size from ``start_time`` to ``stop_time``,
        each at a random x (from a generator of ``seed`` and the case) clear of the others."""
        p = _case_params(case)
        out: dict[str, list] = {name: [] for name, _, _ in self.pools}
        if p.rate <= 0:
            return out
        level = int(np.argmin(np.abs(self.radii - p.radius)))
        rng = np.random.default_rng([int(seed), 1 + list(_cases()).index(case)])
        t, rows = p.start_time, np.zeros((0, 4))
        while t < min(p.stop_time, self.perturb_seconds) - 1e-9:
            for _ in range(1000):
                x = self.entry_x(float(rng.uniform(-1, 1)), self.radii[level])
                row = np.array([t, x, self.speed, self.radii[level]])
                if self._fits(row, rows, np.ones(len(rows), dtype=bool)):
                    out[self.pools[level][0]].append((float(t), float(x), self.speed))
                    rows = np.vstack([rows, row])
                    break
            t = round(t + 1.0 / p.rate, 9)
        return out

    def prepare(self, seeds: Any, options: Mapping[str, Any] | None = None) -> dict[str, Any]:
        """Compute (or find) the converged start and the twin of each seed now; return those cache entries
        (``phase2.CACHE``), e.g. to hand them to other processes."""
        before = set(phase2.CACHE)
        keys = []
        for seed in seeds:
            e = self.parse_options(int(seed), options)
            table = self._table(e.seed, NOISE_RANGE[0], e.start_poses, {})
            phase2.twin(table, e.seed, self.physics, ROBOT_TEAM, self.step_ticks)
            keys += [k for k in phase2.CACHE if k not in before]
            before = set(phase2.CACHE)
        return {k: phase2.CACHE[k] for k in keys}

    # ------------------------------------------------------------------ bounds
    def observation_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        L = self.layout
        low, high = _common.perturbation_bounds(L)
        high[L.ratio] = _RATIO_LIMIT
        low[L.advantage], high[L.advantage] = -_RATIO_LIMIT, _RATIO_LIMIT
        low[L.clearance], high[L.clearance] = 0.0, _CLEARANCE_LIMIT
        return low, high

    # ------------------------------------------------------------------ episode
    def reset(self, seed: int, options: Mapping[str, Any] | None = None) -> np.ndarray:
        from covmj.sim import Simulation  # the plant (MuJoCo or kinematic): only when an episode runs

        self.episode = e = self.parse_options(seed, options)
        schedule = self.case_schedule(e.case, e.seed) if e.case is not None else {}
        self.scenario = episodes.scenario_of(self._table(e.seed, e.noise, e.start_poses, schedule), NAME)
        self.twin = phase2.twin(self._table(e.seed, NOISE_RANGE[0], e.start_poses, {}), e.seed, self.physics,
                                ROBOT_TEAM, self.step_ticks)
        self.sim = sim = Simulation(self.scenario, seed=e.seed, physics=self.physics)
        self.robot_agents = sim.behaviour(ROBOT_TEAM).agents
        self.robot_speed = _common.top_speeds(sim, ROBOT_TEAM)
        self.streams = [sim.behaviour(name) for name, _, _ in self.pools]
        self.slot_agent = np.concatenate([s.agents for s in self.streams])
        self.slot_radius = np.repeat(self.radii, self.pool_size)
        self.watch = phase2.RobotClearance(self.robot_agents, sim.plant.agents.radii, sim.poses())
        sim.listeners.append(self.watch)
        self.k = 0
        cost, bound = sim.coverage_cost()
        self.ratio = float(cost / bound)
        self.advantage = float(self.twin.ratio[0] - self.ratio)  # 0: the same start
        self.closest = self.closeness(self.twin.clearance[0], self.watch.least)  # 0: the same start
        return self.observation()

    def closeness(self, twin: float, own: float) -> float:
        """ln(twin / own clearance), each at least ``clearance_floor``: how many e-folds closer to contact."""
        floor = self.clearance_floor
        return math.log(max(float(twin), floor) / max(float(own), floor))

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, dict[str, Any], bool]:
        """Apply ``action`` for one decision step; return observation, reward, info, truncated."""
        sim = self.sim
        a = np.clip(checks.array(action, "action", (self.action_size,)), -1.0, 1.0)
        entered = rejected = False
        if a[0] > 0 and self.k < self.acting_steps:
            entered = self._enter(a[1], a[2])
            rejected = not entered
        events_before = len(sim.events)
        self.watch.begin_step()
        for _ in range(self.step_ticks[min(self.k, self.steps - 1)]):
            if sim.done:
                break
            sim.step()
        self.k += 1
        rec = sim.last_record
        ratio_before, advantage_before = self.ratio, self.advantage
        k = min(self.k, len(self.twin.ratio) - 1)
        self.ratio = float(rec.cost / rec.bound)
        self.advantage = float(self.twin.ratio[k] - self.ratio)
        closest_before = self.closest
        self.closest = self.closeness(self.twin.clearance[k], self.watch.least)
        closeness_step = self.closeness(self.twin.step_clearance[k], self.watch.step_least)
        onsets = len(sim.events) - events_before
        if self.objective == "coverage":
            terms = {"reward_coverage": self.advantage - advantage_before,
                     "reward_collisions": -self.collision_penalty * onsets}
        else:
            terms = {"reward_clearance": self.closest - closest_before,
                     "reward_collisions": self.collision_reward * onsets}
        info = {**terms, "coverage_ratio": self.ratio, "coverage_cost": float(rec.cost),
                "twin_coverage_ratio": float(self.twin.ratio[k]), "coverage_advantage": self.advantage,
                "coverage_ratio_change": self.ratio - ratio_before,
                "clearance": float(self.watch.least), "clearance_step": float(self.watch.step_least),
                "twin_clearance": float(self.twin.clearance[k]), "twin_clearance_step": float(self.twin.step_clearance[k]),
                "closeness": self.closest, "closeness_step": closeness_step, "time": sim.time,
                "sensing_noise": float(self.episode.noise), "obstacles_active": int(sum(s.active.sum() for s in self.streams)),
                "obstacle_entered": entered, "obstacle_rejected": rejected, "collisions_step": onsets,
                "collisions": len(sim.events), "collisions_by_kind": sim.collision_counts(),
                "twin_collisions": int(self.twin.collisions[k])}
        return self.observation(), float(sum(terms.values())), info, bool(sim.done)

    # ------------------------------------------------------------------ entries
    def entry_x(self, where: float, radius: float) -> float:
        """Entry x (m) of ``where`` in [-1, 1] for an obstacle of ``radius``: the scenario's entry range."""
        minx, _, maxx, _ = self.region_bounds
        x0, x1 = minx + self.edge_margin + radius, maxx - self.edge_margin - radius
        return x0 + (float(where) + 1) / 2 * (x1 - x0)

    def entry_fits(self, where: float, radius: float) -> bool:
        """Whether an obstacle entering now at ``where`` (in [-1, 1]) would be taken at the radius level closest to
        ``radius`` itself (``step`` would otherwise try another level, or refuse it)."""
        return self._entry_row(where, int(np.argmin(np.abs(self.radii - radius))), *self._rows()) is not None

    def _rows(self) -> tuple[np.ndarray, list[int]]:
        """Every entry scheduled so far (rows t, x, speed, radius) and each row's pool level."""
        rows, levels = [], []
        for level, stream in enumerate(self.streams):
            rows += [(t, x, v, self.radii[level]) for t, x, v in stream.entries]
            levels += [level] * len(stream.entries)
        return np.array(rows, dtype=float).reshape(-1, 4), levels

    def _fits(self, row: np.ndarray, rows: np.ndarray, same: np.ndarray) -> bool:
        """Whether an entry ``row`` (t, x, speed, radius) keeps ``_ENTRY_GAP`` from every scheduled entry ``rows``
        and its pool (the rows where ``same``) still has a member free whenever one is needed."""
        _, miny, _, maxy = self.region_bounds
        if len(rows):
            gaps = crossing_gaps(np.repeat(row[None], len(rows), 0), rows, miny, maxy)
            if np.any(gaps < _ENTRY_GAP * np.minimum(row[3], rows[:, 3])):
                return False
        pool = np.vstack([rows[same], row[None]])
        ends = pool[:, 0] + crossing_time(pool[:, 3], pool[:, 2], miny, maxy) + FREE_AFTER
        return on_their_way(pool[:, 0], ends) <= self.pool_size

    def _entry_row(self, where: float, level: int, rows: np.ndarray, levels: list[int]) -> np.ndarray | None:
        """The entry (t, x, speed, radius) now at ``where`` on radius level ``level``, None if it does not fit."""
        r = self.radii[level]
        row = np.array([self.sim.time, self.entry_x(where, r), self.speed, r])
        return row if self._fits(row, rows, np.asarray(levels) == level) else None

    def _enter(self, where: float, size: float) -> bool:
        """Schedule an entry now at the closest radius level that takes it (another if that one cannot)."""
        wanted = self.r_small + (size + 1) / 2 * (self.r_large - self.r_small)
        rows, levels = self._rows()
        for level in np.argsort(np.abs(self.radii - wanted), kind="stable"):
            row = self._entry_row(where, int(level), rows, levels)
            if row is not None:
                self.streams[level].add_entry(self.sim.time, row[1], self.speed)
                return True
        return False

    # ------------------------------------------------------------------ observation
    def observation(self) -> np.ndarray:
        sim, L = self.sim, self.layout
        out = np.zeros(L.size)
        xy, vel = sim.positions(), sim.velocities()
        robots = np.empty((L.n_robots, 4))
        robots[:, :2] = self.frame.positions(xy[self.robot_agents])
        robots[:, 2:] = vel[self.robot_agents] / self.robot_speed[:, None]
        out[L.robots] = robots.reshape(-1)
        obstacles = np.zeros((L.pool, 4))
        act = np.concatenate([s.active for s in self.streams])
        obstacles[act, :2] = self.frame.positions(xy[self.slot_agent[act]])
        obstacles[act, 2] = self.slot_radius[act] / self.r_large
        obstacles[act, 3] = 1.0
        out[L.obstacles] = obstacles.reshape(-1)
        out[L.ratio] = self.ratio
        out[L.advantage] = self.advantage
        out[L.clearance] = max(self.watch.least, 0.0) / self.clearance_unit
        out[L.time_left] = max(0.0, 1.0 - sim.time / self.episode_seconds)
        lo, hi = NOISE_RANGE
        out[L.noise] = (self.episode.noise - lo) / (hi - lo)
        return np.clip(out, *self._bounds)

    # ------------------------------------------------------------------ the episode as a run folder
    def write_run(self, out_dir: str | Path) -> Path:
        """Write the episode so far as a run folder: ``scenario.toml`` (start, noise, every entry as
        ``obstacles.schedule``), ``summary.json``, ``run.npz``. ``covmj render`` draws it; ``covmj run
        DIR/scenario.toml`` (with this env's physics) runs it again, to the same summary."""
        sim = self.sim
        if sim is None or sim.tick_count == 0:
            raise ValueError("write_run: expected an episode with at least one step (reset and step first)")
        duration = round(round(sim.time / self.ctrl_dt) * self.ctrl_dt, 9)
        e = self.episode
        header = (f"covmj/Perturbation-v1 episode: seed {e.seed}, physics {self.physics!r}, start {e.start!r}"
                  f"{f', case {e.case}' if e.case else ''}, {duration:g} s.\n"
                  "Run it again: covmj run scenario.toml; draw it: covmj render (this folder).")
        return episodes.write_run(sim.result(), self.table(duration), out_dir, header)


def _cases() -> dict:
    from covmj.envs.baselines import paper_cases

    return paper_cases()


def _case_params(case: str) -> Any:
    return _cases()[case]


class PerturbationV1Env(_common.TaskEnv, gymnasium.Env):
    """``covmj/Perturbation-v1``; arguments, spaces, reward and options in ``docs/envs.md``.

    | argument          | unit | default           | meaning                                                        |
    |-------------------|------|-------------------|----------------------------------------------------------------|
    | objective         | -    | "coverage"        | "coverage": end below the twin's H/bound; "collision": contact  |
    | physics           | -    | "mujoco"          | the plant: "mujoco" or "kinematic" (the paper's physics)        |
    | episode_seconds   | s    | 40.0              | simulated time from the start until truncation                  |
    | perturb_seconds   | s    | None (half: 20.0) | the policy acts until then; the rest is one settling step       |
    | decision_period   | s    | 1.0               | one action per this much simulated time (whole ticks)           |
    | robots            | -    | "epuck_holonomic" | "epuck_holonomic" or the differential-drive "epuck"             |
    | sensing_noise     | m    | 0.01              | the episode's noise (reset option ``noise``), in [0.01, 0.05]   |
    | start             | -    | "converged"       | "converged" (phase 2) or "deployment" (the corner start)        |
    | case              | -    | None              | a paper case whose noise and obstacles come with every episode  |
    | size_levels       | -    | 2                 | obstacle radii between the paper's small and large              |
    | pool_size         | -    | None (enough)     | obstacles per radius                                            |
    | collision_penalty | -    | 1.0               | "coverage": reward lost per collision onset                     |
    | collision_reward  | -    | 1.0               | "collision": reward per collision onset                         |
    | clearance_floor   | m    | 0.001             | "collision": gaps below it (and contact) count as this one      |
    | render_mode       | -    | None              | "rgb_array" (the frame now) or "rgb_array_list" (every frame)   |
    | render_fps        | 1/s  | 10                | frames per simulated second (whole ticks per frame)             |
    """

    metadata = {"render_modes": ["rgb_array", "rgb_array_list"], "render_fps": 10}

    def __init__(self, *, objective: str = "coverage", physics: str = "mujoco", episode_seconds: float = 40.0,
                 perturb_seconds: float | None = None, decision_period: float = 1.0, robots: str = "epuck_holonomic",
                 sensing_noise: float = 0.01, start: str = "converged", case: str | None = None, size_levels: int = 2,
                 pool_size: int | None = None, collision_penalty: float = 1.0, collision_reward: float = 1.0,
                 clearance_floor: float = 0.001, render_mode: str | None = None, render_fps: float = 10.0,
                 width: int = 640, height: int = 360) -> None:
        self._remember(locals())
        self.render_mode = _common.check_render_mode(render_mode, ("rgb_array", "rgb_array_list"))
        self.task = PerturbationV1Task(objective=objective, physics=physics, episode_seconds=episode_seconds,
                                       perturb_seconds=perturb_seconds, decision_period=decision_period, robots=robots, sensing_noise=sensing_noise,
                                       start=start, case=case, size_levels=size_levels, pool_size=pool_size,
                                       collision_penalty=collision_penalty, collision_reward=collision_reward,
                                       clearance_floor=clearance_floor)
        self._video = _common.EnvVideo(render_fps, self.task.ctrl_dt, width, height)
        self.metadata = {**self.metadata, "render_fps": self._video.fps}
        low, high = self.task.observation_bounds()
        self.observation_space = spaces.Box(low.astype(np.float32), high.astype(np.float32), dtype=np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(self.task.action_size,), dtype=np.float32)

    def _begin(self, seed: int, options: Mapping[str, Any] | None) -> tuple[np.ndarray, dict]:
        obs = self.task.reset(seed, options)
        e = self.task.episode
        return obs.astype(np.float32), {"coverage_ratio": self.task.ratio, "seed": seed, "start": e.start,
                                         "start_converged_at": e.converged_at, "case": e.case,
                                         "sensing_noise": e.noise, "clearance": self.task.watch.least}

    def _advance(self, action) -> tuple:
        obs, reward, info, truncated = self.task.step(action)
        return obs.astype(np.float32), reward, False, truncated, info

    def write_run(self, out_dir: str | Path) -> Path:
        """The episode so far as a run folder (``PerturbationV1Task.write_run``)."""
        return self.task.write_run(out_dir)
