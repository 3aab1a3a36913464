"""What the envs share: argument checks, the mission-space frame, the episode seeds and rendering."""

from __future__ import annotations

import copy
import math
from typing import Any, Mapping

import numpy as np

from covmj.scenario import Scenario, ScenarioError, load_scenario

POS_LIMIT, VEL_LIMIT = 1.5, 2.0  # observation clips: entering obstacles and overshooting robots sit past ±1


def positive(value: Any, name: str) -> float:
    """``value`` as a float, or a one-line ValueError naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) \
            or not math.isfinite(value) or value <= 0:
        raise ValueError(f"{name}: expected a number > 0, got {value!r}")
    return float(value)


def non_negative(value: Any, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) \
            or not math.isfinite(value) or value < 0:
        raise ValueError(f"{name}: expected a number >= 0, got {value!r}")
    return float(value)


def whole_ticks(period: Any, ctrl_dt: float, name: str) -> int:
    """The number of control ticks in ``period`` (s); a ValueError unless it is a whole number >= 1."""
    period = positive(period, name)
    ticks = period / ctrl_dt
    if abs(ticks - round(ticks)) > 1e-6 or round(ticks) < 1:
        raise ValueError(f"{name}: expected a whole number of control ticks (a multiple of ctrl_dt = "
                         f"{ctrl_dt:g} s), got {period:g} s")
    return int(round(ticks))


def scenario(name: str, case: str | None, **overrides: Any) -> Scenario:
    """``load_scenario`` with its ``ScenarioError`` kept a one-line ``ValueError`` (it is one)."""
    if not isinstance(name, str) or not name:
        raise ValueError(f"scenario: expected a scenario name or path, got {name!r}")
    try:
        return load_scenario(name, case=case, **overrides)
    except ScenarioError as err:
        raise ValueError(str(err)) from None


def top_speeds(sim: Any, team: str) -> np.ndarray:
    """Speed limits (k,) m/s of the team's agents, as ORCA caps them."""
    return sim.control.setup.parameters.max_speeds[sim.behaviour(team).agents].copy()


class Frame:
    """Map the mission space's bounding box onto [-1, 1]^2 (x and y scaled separately)."""

    def __init__(self, region_bounds: tuple[float, float, float, float]) -> None:
        minx, miny, maxx, maxy = region_bounds
        self.centre = np.array([(minx + maxx) / 2, (miny + maxy) / 2])
        self.half = np.array([(maxx - minx) / 2, (maxy - miny) / 2])

    def positions(self, xy: np.ndarray) -> np.ndarray:
        return (np.asarray(xy) - self.centre) / self.half

    def lengths(self, d: np.ndarray) -> np.ndarray:
        return np.asarray(d) / self.half


def perturbation_bounds(layout: Any) -> tuple[np.ndarray, np.ndarray]:
    """Observation bounds of the Perturbation envs' robot rows and obstacle slots (the rest: [0, 1])."""
    L = layout
    low, high = np.zeros(L.size), np.ones(L.size)
    robots = np.tile([POS_LIMIT, POS_LIMIT, VEL_LIMIT, VEL_LIMIT], L.n_robots)
    low[L.robots], high[L.robots] = -robots, robots
    low[L.obstacles] = np.tile([-POS_LIMIT, -POS_LIMIT, 0.0, 0.0], L.pool)
    high[L.obstacles] = np.tile([POS_LIMIT, POS_LIMIT, 1.0, 1.0], L.pool)
    return low, high


def check_render_mode(render_mode: Any, allowed: tuple[str, ...] = ("rgb_array",)) -> str | None:
    if render_mode is not None and render_mode not in allowed:
        raise ValueError(f"render_mode: expected None or one of {allowed}, got {render_mode!r}")
    return render_mode


class EnvVideo:
    """``render()`` of the envs: covmj's ``Video`` (the overlays of ``covmj run --video``) fed every tick record.

    A frame every ``every`` control ticks, ``fps`` frames per simulated second; MuJoCo (for drawing only, under
    either plant) is loaded at the first episode rendered.
    """

    def __init__(self, fps: Any, ctrl_dt: float, width: int, height: int) -> None:
        from covmj.render.options import MAX_FPS, VideoOptions  # no MuJoCo

        fps = positive(fps, "render_fps")
        every = round(1.0 / (fps * ctrl_dt))
        if every < 1 or abs(every * fps * ctrl_dt - 1.0) > 1e-6:
            raise ValueError(f"render_fps: expected 1 / (a whole number of control ticks of {ctrl_dt:g} s), at most "
                             f"{1 / ctrl_dt:g}, got {fps:g}")
        self.every, self.fps = every, 1.0 / (every * ctrl_dt)
        self.options = VideoOptions(width=width, height=height, speed=every * ctrl_dt * MAX_FPS)
        self.video: Any = None
        self.frames: list[np.ndarray] = []

    def attach(self, sim: Any) -> None:
        """Film ``sim`` from now on; its first frame is the state now (before the first tick)."""
        from covmj.drawn import plain_tick
        from covmj.render.playback import Row
        from covmj.render.video import VideoRecorder

        self.close()
        self.video = VideoRecorder(sim.scenario, sim.seed, None, self.options, events=sim.events, duration=sim.duration)
        sim.listeners.append(self._take)
        n = sim.plant.agents.n
        cost, bound = sim.coverage_cost()
        self.frames = [self.video.add(Row(tick=0, t=sim.time, poses=sim.poses(), v_pref=np.zeros((n, 2)),
                                          v_safe=np.zeros((n, 2)), cost=cost, bound=bound,
                                          states=tuple(sim.control.states()), drawn=plain_tick(sim.control.drawn())))]

    def _take(self, record: Any) -> None:
        before = self.video.frames
        self.video(record)
        if self.video.frames > before:
            self.frames.append(self.video.last_frame)

    def render(self, mode: str | None) -> Any:
        if mode is None or self.video is None:
            return None
        if mode == "rgb_array":
            return self.video.last_frame
        frames, self.frames = self.frames, []
        return frames

    def close(self) -> None:
        if self.video is not None:
            self.video.close(keep=False)
        self.video, self.frames = None, []


class TaskEnv:
    """What the Gymnasium envs share over their task (a mixin): episode seeds, options, rendering, closing, and
    pickling and deep copies after ``reset``.

    A subclass calls ``_remember(locals())`` first in ``__init__`` and implements ``_begin(seed, options)``
    (the task's reset) and ``_advance(action)`` (one step). An episode is a function of its seed, options and
    actions, so a copy is made by replaying them: ``get_state()`` is that recipe (plain data), ``set_state``
    replays it (as many steps of simulation as the episode had), and pickling uses the two.
    """

    task: Any
    render_mode: str | None
    _video: Any = None  # EnvVideo, or a TopCamera for the v0 envs

    def _remember(self, args: Mapping[str, Any]) -> None:
        self._init = {k: v for k, v in args.items() if k not in ("self", "__class__")}
        self._episode: tuple[int, Any] | None = None
        self._actions: list[np.ndarray] = []

    def _episode_seed(self, seed: int | None) -> int:
        """The Simulation's seed: the env seed itself, or one drawn from the env's generator."""
        return seed if seed is not None else int(self.np_random.integers(2**31 - 1))

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)  # type: ignore[misc]  (gymnasium.Env's: seeds np_random)
        sim_seed = self._episode_seed(seed)
        out = self._open(sim_seed, options)
        self._episode, self._actions = (sim_seed, copy.deepcopy(options)), []
        return out

    def _open(self, seed: int, options: Mapping[str, Any] | None) -> tuple[np.ndarray, dict]:
        """The task's reset, then the video (v1 envs, when rendering) filming the episode's simulation."""
        out = self._begin(seed, options)
        if self.render_mode is not None and isinstance(self._video, EnvVideo):
            self._video.attach(self.task.sim)
        return out

    def step(self, action):
        out = self._advance(action)
        self._actions.append(np.array(action, copy=True))
        return out

    def _begin(self, seed: int, options: Mapping[str, Any] | None) -> tuple[np.ndarray, dict]:
        raise NotImplementedError

    def _advance(self, action: Any) -> tuple:
        raise NotImplementedError

    # ------------------------------------------------------------------ copies
    def get_state(self) -> dict[str, Any]:
        """The env as plain data: its arguments, generator, and the episode's seed, options and actions."""
        return {"init": dict(self._init), "np_random": getattr(self, "_np_random", None),
                "np_random_seed": getattr(self, "_np_random_seed", None), "rng": getattr(self, "_rng", None),
                "spec": getattr(self, "spec", None), "episode": self._episode, "actions": list(self._actions)}

    def set_state(self, state: Mapping[str, Any]) -> None:
        """Make this env the one ``get_state`` described: same arguments, then the episode replayed."""
        self.__init__(**state["init"])  # type: ignore[misc]
        for key in ("np_random", "np_random_seed", "rng"):
            if state[key] is not None:
                setattr(self, f"_{key}", state[key])
        if state["spec"] is not None:
            self.spec = state["spec"]
        if state["episode"] is not None:
            seed, options = state["episode"]
            self._open(seed, copy.deepcopy(options))
            for action in state["actions"]:
                self._advance(action)
            self._episode, self._actions = (seed, options), list(state["actions"])

    def __getstate__(self) -> dict[str, Any]:
        return self.get_state()

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.set_state(state)

    def render(self):
        if isinstance(self._video, EnvVideo):
            return self._video.render(self.render_mode)
        if self.render_mode == "rgb_array":
            return self._video.render(self.task.sim.world)
        return None

    def close(self) -> None:
        if self._video is not None:
            self._video.close()
