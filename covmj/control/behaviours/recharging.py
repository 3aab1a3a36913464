"""Recharging during persistent coverage (paper §4.1): on-off team members with batteries.

Each robot's battery drains per metre travelled and per second spent sensing (running coverage).
Below the critical level the robot leaves the team: it becomes external and non-cooperative toward
the coverers (they take α = 1 toward it, it ignores them), drives to the nearest point of the
charging area, charges to full, drives back to where it left and rejoins. Recharging robots still
avoid each other reciprocally (α = 0.5).
"""

from __future__ import annotations

import numpy as np
from shapely.geometry import Point, Polygon
from shapely.ops import nearest_points

from covmj.control.behaviours.base import Tick, go_to
from covmj.control.behaviours.coverage import CoverageBehaviour
from covmj.scenario import Coverage, Recharging

COVERING, TO_CHARGER, CHARGING, RETURNING = "covering", "to_charger", "charging", "returning"


class RechargingBehaviour(CoverageBehaviour):
    kind = "recharging"

    def __init__(self, name: str, agents: np.ndarray, max_speeds: np.ndarray, radii: np.ndarray,
                 params: Coverage, recharging: Recharging) -> None:
        super().__init__(name, agents, max_speeds, params)
        self.rc = recharging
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

    def _dock_point(self, position: np.ndarray, radius: float) -> np.ndarray:
        inner = self.area.buffer(-radius)
        target = inner if not inner.is_empty else self.area
        return np.array(nearest_points(target, Point(position))[0].coords[0])

    def preferred(self, tick: Tick) -> np.ndarray:
        true_xy = tick.poses[self.agents, :2]
        if self.last_true is not None:
            travelled = np.linalg.norm(true_xy - self.last_true, axis=1)
            self.battery -= self.rc.drain_per_meter * travelled
        self.last_true = true_xy.copy()
        sensing = self.covering()
        self.battery[sensing] -= self.rc.drain_per_second * tick.dt
        np.maximum(self.battery, 0.0, out=self.battery)  # an empty battery is flat, not negative

        estimates = tick.estimates[self.agents]
        for k in range(len(self.agents)):
            mode = self.mode[k]
            if mode == COVERING and self.battery[k] < self.rc.critical_level:
                self.mode[k] = TO_CHARGER
                self.left_at[k] = estimates[k]
                self.dock[k] = self._dock_point(estimates[k], self.radii[k])
            elif mode == TO_CHARGER and self.area.contains(Point(estimates[k])) and \
                    np.hypot(*(self.dock[k] - estimates[k])) < self.rc.return_tolerance:
                self.mode[k] = CHARGING
            elif mode == CHARGING:
                self.battery[k] = min(self.rc.capacity, self.battery[k] + self.rc.charge_rate * tick.dt)
                if self.battery[k] >= self.rc.capacity - 1e-12:
                    self.mode[k] = RETURNING
                    self.recharges[k] += 1
            elif mode == RETURNING and np.hypot(*(self.left_at[k] - estimates[k])) < self.rc.return_tolerance:
                self.mode[k] = COVERING

        v = self.coverage_velocities(tick)
        travel = self.rc.travel_fraction * self.max_speeds
        for k in range(len(self.agents)):
            if self.mode[k] == TO_CHARGER:
                v[k] = go_to(estimates[k], self.dock[k], travel[k])
            elif self.mode[k] == CHARGING:
                v[k] = 0.0
            elif self.mode[k] == RETURNING:
                v[k] = go_to(estimates[k], self.left_at[k], travel[k])
        return v

    def metrics(self) -> dict:
        return {"recharges": self.recharges.tolist(), "battery_final": self.battery.round(4).tolist()}
