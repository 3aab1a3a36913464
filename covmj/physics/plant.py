"""The MuJoCo plant: rigid bodies driven by wheel torques and base forces, collisions from MuJoCo's contacts.

``MujocoPlant`` is one ``covmj.plant.Plant``: the composed ``World``, the ``Tracker`` (safe holonomic
velocities -> wheel-speed references at the control rate -> PI torques at the physics rate), the
``CollisionCounter`` and the ``DivergenceCheck``, advanced one control period per ``advance`` by the
compiled period (``covmj.physics.period``). It is handed its world; ``MujocoPlant.build`` makes one from
placed agents. The state at a period's end is read once and handed out again by ``observe`` until the next
period or ``place``: move agents through ``place`` (``Simulation.place_agent``), not by writing ``world.data``.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from covmj.geometry import ConvexPolygon
from covmj.physics.actuation import Tracker
from covmj.physics.collisions import CollisionCounter
from covmj.physics.divergence import DivergenceCheck
from covmj.physics.period import control_period
from covmj.physics.world import World
from covmj.placement import AgentConfig, parked_mask
from covmj.plant import Agents, Diverged, Period, PlantState
from covmj.recorder import on_grid

__all__ = ["MujocoPlant"]


class MujocoPlant:
    """The agents as MuJoCo bodies (module docstring).

    Args:
        world: the composed world; tracker, counter: its tracking loops and collision counter.

    Attributes: ``world``, ``tracker``, ``counter``, ``agents`` (``covmj.plant.Agents``), ``mission_space``,
    ``ctrl_dt``, ``parked`` (n,) bool.
    """

    kind = "mujoco"

    def __init__(self, world: World, tracker: Tracker, counter: CollisionCounter) -> None:
        self.world, self.tracker, self.counter = world, tracker, counter
        self.agents = Agents(names=tuple(world.names), models=tuple(world.models), teams=tuple(world.teams),
                             categories=tuple(world.categories), specs=tuple(world.specs), radii=world.radii,
                             body_radii=world.body_radii, holonomic=world.holonomic)
        self.mission_space: ConvexPolygon = world.mission_space
        self.ctrl_dt = world.ctrl_dt
        self.parked = parked_mask(world.mission_space.polygon, world.positions())
        self._state: PlantState | None = None  # the state after the last period, until something moves an agent
        self._divergence = DivergenceCheck(world)
        self.period = control_period(world, tracker, counter)  # compiled where possible (public: tests swap it)

    @classmethod
    def build(cls, mission_space: object, agents: Sequence[AgentConfig], *, sim_dt: float, ctrl_dt: float,
              walls: bool, time_to_heading: float) -> "MujocoPlant":
        """Compose the world of ``agents`` and its tracker and counter."""
        world = World(mission_space, agents, sim_dt=sim_dt, ctrl_dt=ctrl_dt, walls=walls)
        return cls(world, Tracker(world, time_to_heading=time_to_heading), CollisionCounter(world))

    @property
    def time(self) -> float:
        return self.world.time

    def observe(self) -> PlantState:
        if self._state is None:  # nothing ran since the last period's end state was read: it is still the state
            w = self.world
            self._state = PlantState(t=w.time, poses=w.poses(), velocities=w.velocities()[:, :2],
                                     parked=self.parked.copy())
        return self._state

    def poses(self) -> np.ndarray:
        return self.world.poses()

    def velocities(self) -> np.ndarray:
        return self.world.velocities()[:, :2]

    def advance(self, v_safe: np.ndarray, poses: np.ndarray) -> Period:
        """Plan the tracking, run one control period (compiled), check for divergence."""
        w = self.world
        t_end = on_grid(w.time + w.ctrl_dt, w.ctrl_dt)
        self.tracker.plan(v_safe, poses)
        self._state = None
        diverged = None
        try:
            self.period()
        except ValueError:  # the collision counter sees time go back when MuJoCo reset a diverged state
            diverged = self._diverged(t_end)
            if diverged is None:
                raise
        else:
            diverged = self._diverged(t_end)
        return Period(state=self.observe(), onsets=self.counter.take_onsets(), diverged=diverged)

    def _diverged(self, t: float) -> Diverged | None:
        try:
            self._divergence(t)
        except Diverged as err:
            return err
        return None

    def place(self, i: int, x: float, y: float, yaw: float, vx: float, vy: float) -> None:
        self._state = None
        self.world.set_pose(i, x, y, yaw)
        self.world.set_velocity(i, vx, vy)
        self.parked[i] = parked_mask(self.mission_space.polygon, np.array([[x, y]]))[0]

    def min_clearance(self) -> float:
        return self.counter.min_clearance

    def collision_counts(self) -> dict[str, int]:
        return self.counter.by_kind()

