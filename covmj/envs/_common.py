"""What the envs share: argument checks, the mission-space frame, the episode seeds and rendering."""

from __future__ import annotations

import math
from typing import Any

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


def check_render_mode(render_mode: Any, allowed: tuple[str, ...] = ("rgb_array",)) -> str | None:
    if render_mode is not None and render_mode not in allowed:
        raise ValueError(f"render_mode: expected None or one of {allowed}, got {render_mode!r}")
    return render_mode


class TaskEnv:
    """What the Gymnasium envs share over their task: episode seeds, rendering, closing (a mixin)."""

    task: Any
    render_mode: str | None
    _camera: Any  # covmj.render.camera.TopCamera

    def _episode_seed(self, seed: int | None) -> int:
        """The Simulation's seed: the env seed itself, or one drawn from the env's generator."""
        return seed if seed is not None else int(self.np_random.integers(2**31 - 1))

    def render(self):
        if self.render_mode == "rgb_array":
            return self._camera.render(self.task.sim.world)
        return None

    def close(self) -> None:
        self._camera.close()
