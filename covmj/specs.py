"""The spec table: one row per model in ``assets/``, the numbers every layer agrees on.

The MJCF in ``assets/<model>/`` must agree with this table within 1 % (``tests/test_models.py``);
each number's source is in ``assets/<model>/README.md``.

| field            | unit   | meaning                                                                  |
|------------------|--------|--------------------------------------------------------------------------|
| kinematics       | -      | ``"diff_drive"`` (two torque-driven wheels) or ``"holonomic"`` (planar base) |
| category         | -      | ``"robot"``, ``"human"`` or ``"obstacle"``: the collision kinds it counts in |
| radius           | m      | footprint radius for avoidance: the circle enclosing the collision geoms  |
| height           | m      | top of the body collision geoms above the floor (drawing, cameras)        |
| mass             | kg     | total mass, wheels included                                               |
| max_speed        | m/s    | top linear speed (diff drive: wheel_radius * max_wheel_speed)             |
| wheel_radius     | m      | diff drive only                                                           |
| axle_track       | m      | distance between the wheel contact points, diff drive only                |
| max_wheel_speed  | rad/s  | wheel-speed limit of the speed controller, diff drive only                |
| max_torque       | N m    | wheel motor torque limit (= actuator ctrlrange), diff drive only          |
| max_force        | N      | planar force limit of the base actuators, holonomic only                  |
| max_yaw_torque   | N m    | yaw torque limit of the base, holonomic only                              |
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

Kinematics = Literal["diff_drive", "holonomic"]
Category = Literal["robot", "human", "obstacle"]
CATEGORIES: tuple[Category, ...] = ("robot", "human", "obstacle")  # the order collision kinds are named in


@dataclass(frozen=True)
class ModelSpec:
    """The numbers of one model; see the module docstring for units."""

    name: str
    kinematics: Kinematics
    radius: float
    height: float
    mass: float
    max_speed: float
    wheel_radius: float = 0.0
    axle_track: float = 0.0
    max_wheel_speed: float = 0.0
    max_torque: float = 0.0
    max_force: float = 0.0
    max_yaw_torque: float = 0.0
    category: Category = "robot"

    @property
    def holonomic(self) -> bool:
        return self.kinematics == "holonomic"


def _diff_drive(name: str, *, radius: float, height: float, mass: float, wheel_radius: float,
                axle_track: float, max_wheel_speed: float, max_torque: float) -> ModelSpec:
    return ModelSpec(name=name, kinematics="diff_drive", radius=radius, height=height, mass=mass,
                     max_speed=wheel_radius * max_wheel_speed, wheel_radius=wheel_radius,
                     axle_track=axle_track, max_wheel_speed=max_wheel_speed, max_torque=max_torque)


SPECS: dict[str, ModelSpec] = {
    spec.name: spec
    for spec in (
        # Khepera III: Webots Khepera3.proto geometry, masses and torque; the speed-regulated top
        # speed of the K-Team manual v2.2 (0.298 m/s) sets the wheel-speed limit.
        _diff_drive("khepera3", radius=0.064, height=0.07, mass=0.71, wheel_radius=0.0212,
                    axle_track=0.0916, max_wheel_speed=0.298 / 0.0212, max_torque=0.057),
        # Pioneer 3-DX: Webots Pioneer3dx.proto wheels (r 0.0975 m, track 0.33 m, 12.3 rad/s) and
        # 0.485 x 0.381 x 0.217 m body, 9 kg; the axle sits 4.25 cm ahead of the footprint's centre
        # (ARIA p3dx front/rear lengths), so the circle about the axle is set by the rear corners.
        # No public torque figure: 2 N m is chosen (README).
        _diff_drive("pioneer3dx", radius=0.2994, height=0.217, mass=9.0, wheel_radius=0.0975,
                    axle_track=0.33, max_wheel_speed=12.3, max_torque=2.0),
        # e-puck: e-puck.org wheels (41 mm, 53 mm apart), Webots E-puck.proto body and masses;
        # stepper limit 1000 steps/s = 6.28 rad/s. No public torque figure: 0.01 N m is chosen.
        _diff_drive("epuck", radius=0.037, height=0.0475, mass=0.16, wheel_radius=0.0205,
                    axle_track=0.053, max_wheel_speed=6.28, max_torque=0.01),
        ModelSpec("human", "holonomic", radius=0.3, height=1.7, mass=70.0, max_speed=1.3,
                  max_force=300.0, max_yaw_torque=50.0, category="human"),
        ModelSpec("epuck_holonomic", "holonomic", radius=0.037, height=0.0475, mass=0.16,
                  max_speed=0.13, max_force=1.0, max_yaw_torque=0.01),
        # Dynamic obstacle: a disc whose radius is chosen when composed; the row holds the default.
        ModelSpec("obstacle", "holonomic", radius=0.037, height=0.05, mass=0.16, max_speed=0.3,
                  max_force=2.0, max_yaw_torque=0.01, category="obstacle"),
    )
}


def spec(model: str) -> ModelSpec:
    """Return the spec of ``model``; raise ``ValueError`` naming the known models otherwise."""
    try:
        return SPECS[model]
    except KeyError:
        raise ValueError(f"unknown model {model!r}; expected one of {sorted(SPECS)}") from None
