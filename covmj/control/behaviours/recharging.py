"""Recharging during persistent coverage (paper §4.1): on-off team members with batteries.

Each robot's battery drains per metre travelled and per second spent sensing (running coverage).
Below the critical level the robot leaves the team: it becomes external and non-cooperative toward
the coverers (they take α = 1 toward it, it ignores them), drives to the nearest point of the
charging area, charges to full, drives back to where it left and rejoins. Recharging robots still
avoid each other reciprocally (α = 0.5). covmj's ``away_share`` > 0 (not the paper's) lets an away robot
keep that share of avoiding the coverers, who still avoid it fully.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np
from shapely.geometry import Point, Polygon
from shapely.ops import nearest_points

from covmj.control.behaviours.base import Checks, RunSeries, Setup, TeamSpec, Tick, go_to
from covmj.control.behaviours.coverage import Coverage, CoverageBehaviour
from covmj.control.behaviours.view import Patch, View

COVERING, TO_CHARGER, CHARGING, RETURNING = "covering", "to_charger", "charging", "returning"
_UNITS_MAX = 1e6  # battery units (and units per m or s): far beyond the 1.0 a battery holds by default
_STATES = {COVERING: "covering", TO_CHARGER: "away", CHARGING: "charging", RETURNING: "away"}
# Paper Fig. 3: red robots on their way, a blue charging strip (amber while charging: covmj's).
AWAY, CHARGING_COLOUR, CHARGER = (215, 35, 35), (245, 180, 0), (178, 206, 242)


@dataclass(frozen=True)
class Recharging:
    """The scenario's ``[recharging]`` table."""

    charging_area: tuple[tuple[float, float], ...] = ()  # polygon inside the mission space (m)
    capacity: float = 1.0  # battery units
    drain_per_meter: float = 0.1  # units per m travelled
    drain_per_second: float = 0.005  # units per s spent sensing (running coverage)
    critical_level: float = 0.3  # units; below it the robot leaves to recharge
    charge_rate: float = 0.05  # units per s at the charging area
    initial_levels: tuple[float, ...] = ()  # per robot of the recharging team
    return_tolerance: float = 0.03  # m; back at the leaving point within it -> rejoin
    travel_fraction: float = 1.0  # away robots drive at this fraction of their top speed, in (0, 1]
    away_share: float = 0.25  # α of an away robot toward the coverers (paper: 0, it ignores them), in [0, 0.5]


class RechargingBehaviour(CoverageBehaviour):
    kind = "recharging"
    section, config = "recharging", Recharging

    @classmethod
    def check(cls, config: Recharging, teams: Sequence[TeamSpec], region: Polygon, checks: Checks) -> None:
        area = checks.polygon(config.charging_area, "recharging.charging_area")
        checks.require(region.buffer(1e-9).contains(area), "recharging.charging_area",
                       "expected a polygon inside the mission space")
        for name in ("capacity", "charge_rate"):  # battery units (per s): bounded so that sums stay finite
            checks.positive(getattr(config, name), f"recharging.{name}", most=_UNITS_MAX)
        for name in ("drain_per_meter", "drain_per_second"):
            checks.non_negative(getattr(config, name), f"recharging.{name}", most=_UNITS_MAX)
        checks.length(config.return_tolerance, "recharging.return_tolerance", zero=True)
        checks.require(0 <= config.away_share <= 0.5, "recharging.away_share",
                       f"expected a share in [0, 0.5], got {config.away_share:g}")
        checks.require(0 < config.travel_fraction <= 1, "recharging.travel_fraction",
                       f"expected a fraction in (0, 1], got {config.travel_fraction:g}")
        checks.require(0 <= config.critical_level < config.capacity, "recharging.critical_level",
                       f"expected a level in [0, capacity = {config.capacity:g}), got {config.critical_level:g}")
        count = sum(t.count for t in cls.own(teams))
        checks.require(len(config.initial_levels) == count, "recharging.initial_levels",
                       f"expected {count} levels (one per recharging robot), got {len(config.initial_levels)}")
        for m, level in enumerate(config.initial_levels):
            checks.require(0 <= level <= config.capacity, f"recharging.initial_levels[{m}]",
                           f"expected a level in [0, {config.capacity:g}], got {level:g}")

    @classmethod
    def view(cls, config: Recharging, count: int) -> View:
        return View(colours={"away": AWAY, "charging": CHARGING_COLOUR},
                    legend=(("covering", None), ("away", AWAY), ("charging", CHARGING_COLOUR), ("charger", CHARGER)),
                    patches=(Patch(tuple(config.charging_area), CHARGER),))

    @classmethod
    def build(cls, setup: Setup) -> "RechargingBehaviour":
        return cls(setup.name, setup.agents, setup.max_speeds, setup.radii[setup.agents], setup.coverage,
                   setup.config)

    def __init__(self, name: str, agents: np.ndarray, max_speeds: np.ndarray, radii: np.ndarray,
                 params: Coverage, recharging: Recharging) -> None:
        super().__init__(name, agents, max_speeds, params)
        self.recharging = recharging
        self.area = Polygon(recharging.charging_area)
        self.radii = np.asarray(radii, dtype=float)
        self.battery = np.array(recharging.initial_levels, dtype=float)
        self.mode = [COVERING] * len(self.agents)
        self.left_at = np.zeros((len(self.agents), 2))
        self.dock = np.zeros((len(self.agents), 2))
        self.recharges = np.zeros(len(self.agents), dtype=int)
        self.last_true: np.ndarray | None = None

    def covering(self) -> np.ndarray:
        return np.array([m == COVERING for m in self.mode])

    def groups(self) -> list[str]:
        return [self.name if m == COVERING else f"{self.name}:away" for m in self.mode]

    def cooperation(self, cooperates: np.ndarray, groups: list[str]) -> None:
        # An away robot ignores the coverers of its team; it still avoids other away robots.
        coverers = self.agents[self.covering()]
        for k, i in enumerate(self.agents):
            if self.mode[k] != COVERING:
                cooperates[i, coverers] = False

    def _away(self) -> np.ndarray:
        return np.array([m != COVERING for m in self.mode])

    def edits_responsibility(self) -> bool:
        return self.recharging.away_share > 0 and bool(self._away().any())

    def responsibility(self, alpha: np.ndarray) -> None:
        # covmj's ``away_share``: an away robot takes that share of avoiding the coverers; they still avoid
        # it fully (α = 1), so the pair's avoidance sums to more than 1 (the paper: away robots ignore them).
        away = self._away()
        if self.recharging.away_share > 0 and away.any():
            alpha[np.ix_(self.agents[away], self.agents[~away])] = self.recharging.away_share

    def _dock_point(self, position: np.ndarray, radius: float) -> np.ndarray:
        inner = self.area.buffer(-radius)
        target = inner if not inner.is_empty else self.area
        return np.array(nearest_points(target, Point(position))[0].coords[0])

    def preferred(self, tick: Tick) -> np.ndarray:
        true_xy = tick.poses[self.agents, :2]
        if self.last_true is not None:
            travelled = np.linalg.norm(true_xy - self.last_true, axis=1)
            self.battery -= self.recharging.drain_per_meter * travelled
        self.last_true = true_xy.copy()
        sensing = self.covering()
        self.battery[sensing] -= self.recharging.drain_per_second * tick.dt
        np.maximum(self.battery, 0.0, out=self.battery)  # an empty battery is flat, not negative

        estimates = tick.estimates[self.agents]
        for k in range(len(self.agents)):
            mode = self.mode[k]
            if mode == COVERING and self.battery[k] < self.recharging.critical_level:
                self.mode[k] = TO_CHARGER
                self.left_at[k] = estimates[k]
                self.dock[k] = self._dock_point(estimates[k], self.radii[k])
            elif mode == TO_CHARGER and self.area.contains(Point(estimates[k])) and \
                    np.hypot(*(self.dock[k] - estimates[k])) < self.recharging.return_tolerance:
                self.mode[k] = CHARGING
            elif mode == CHARGING:
                self.battery[k] = min(self.recharging.capacity, self.battery[k] + self.recharging.charge_rate * tick.dt)
                if self.battery[k] >= self.recharging.capacity - 1e-12:
                    self.mode[k] = RETURNING
                    self.recharges[k] += 1
            elif mode == RETURNING and np.hypot(*(self.left_at[k] - estimates[k])) < self.recharging.return_tolerance:
                self.mode[k] = COVERING

        v = self.coverage_velocities(tick)
        travel = self.recharging.travel_fraction * self.max_speeds
        for k in range(len(self.agents)):
            if self.mode[k] == TO_CHARGER:
                v[k] = go_to(estimates[k], self.dock[k], travel[k])
            elif self.mode[k] == CHARGING:
                v[k] = 0.0
            elif self.mode[k] == RETURNING:
                v[k] = go_to(estimates[k], self.left_at[k], travel[k])
        return v

    def batteries(self) -> np.ndarray:
        return self.battery

    def states(self) -> list[str]:
        return [_STATES[m] for m in self.mode]

    def metrics(self, run: RunSeries) -> dict:
        return {**super().metrics(run), "recharges": self.recharges.tolist(),
                "battery_final": self.battery.round(4).tolist()}
