"""The paper's physics: agents move as their commands say, with no bodies; a collision is a footprint overlap.

``KinematicPlant`` is the second ``covmj.plant.Plant``, the simulation of Breitenmoser & Martinoli's §4: a
holonomic agent moves at its safe velocity (norm-limited at its top speed, as the MuJoCo tracker limits
its reference), a differential drive by unicycle kinematics under the same tracking law as the MuJoCo
tracker (``covmj.control.tracking``: the arc law, v* and the wheel-speed limits), its wheels reaching their
references at once. Each physics step (``sim_dt``) moves every agent exactly along its arc; nothing pushes
anybody: bodies pass through each other. A collision is the onset of an overlap of two footprints (discs
of the agents' radii about their pose points), or of a footprint and the border where the scenario has
walls, counted with the onset rules of ``covmj.contacts`` (the same debounce, kinds, classes and causes as
MuJoCo's contacts). ``min_clearance`` is exact: the smallest footprint gap of the run.

The per-period work is one compiled call: candidate pairs (those that can come within reach in the period)
are found once per period, then each physics step moves the agents and scans only those pairs, so a tick's
plant costs a few per cent of MuJoCo's. Nothing here imports MuJoCo.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np
from numba import njit

from covmj.contacts import OnsetBook, Onset, contact_onsets
from covmj.control.tracking import DEFAULT_STOP_SPEED, unicycle_command, wheel_speeds
from covmj.geometry import ConvexPolygon, convex_polygon
from covmj.placement import AgentConfig, check_agents, check_placement, parked_mask
from covmj.plant import Agents, Diverged, Period, PlantState, n_substeps
from covmj.specs import SPECS

__all__ = ["KinematicPlant"]

_REACH_MARGIN = 0.05  # m beyond the period's travel: pairs this close are scanned every physics step


@njit(cache=True)
def _inside(x, y, lines):
    """Distance of (x, y) inside the convex polygon of ``lines`` (to the nearest edge line; < 0 outside)."""
    inside = np.inf
    for e in range(lines.shape[0]):
        inside = min(inside, -lines[e, 3] * (x - lines[e, 0]) + lines[e, 2] * (y - lines[e, 1]))
    return inside


@njit(cache=True)
def _candidates(pose, radii, speeds, dt_period, walls, wall_lines, clock):
    """Pairs (i < j) that can overlap within the period, the agents that can reach a wall, and ``clock[2]``
    lowered to the smallest footprint gap now (over all pairs: the clearance stays exact)."""
    n = pose.shape[0]
    pairs = np.empty((max(n * (n - 1) // 2, 1), 2), dtype=np.int64)
    k = 0
    for i in range(n):
        for j in range(i + 1, n):
            dx, dy = pose[i, 0] - pose[j, 0], pose[i, 1] - pose[j, 1]
            d2 = dx * dx + dy * dy
            contact = radii[i] + radii[j]
            reach = contact + (speeds[i] + speeds[j]) * dt_period + _REACH_MARGIN
            if d2 < reach * reach:
                pairs[k, 0], pairs[k, 1] = i, j
                k += 1
            closer = clock[2] + contact  # only a pair this close can lower the smallest gap: its root
            if closer > 0.0 and d2 < closer * closer or closer <= 0.0 and d2 <= 0.0 or math.isnan(d2):
                clock[2] = min(clock[2], math.hypot(dx, dy) - contact)
    pairs = pairs[:k]
    near = np.zeros(n, dtype=np.bool_)
    if walls:
        for i in range(n):
            near[i] = _inside(pose[i, 0], pose[i, 1], wall_lines) - radii[i] < speeds[i] * dt_period + _REACH_MARGIN
    return pairs, np.flatnonzero(near)


@njit(cache=True)
def _steps(n_steps, sim_dt, pose, lin, omega, holo, vel, radii, pairs, near_wall, wall_lines, wall, clock, geom_buf,
           dist_buf):
    """Run up to ``n_steps`` physics steps; return (steps run, how many entity pairs touch after the last).

    ``clock`` = [time, previous step's time, min gap], updated in place. Returns after the first step where
    some pair touches (``geom_buf[:m]`` / ``dist_buf[:m]``, the wall as entity ``wall``) with ``clock[1]``
    left at the step before, for the caller's onset scan; else after all of them.
    """
    for k in range(n_steps):
        for i in range(pose.shape[0]):
            if holo[i]:
                pose[i, 0] += vel[i, 0] * sim_dt
                pose[i, 1] += vel[i, 1] * sim_dt
            elif omega[i] != 0.0:  # an exact arc
                h = pose[i, 2]
                pose[i, 0] += lin[i] / omega[i] * (math.sin(h + omega[i] * sim_dt) - math.sin(h))
                pose[i, 1] += lin[i] / omega[i] * (math.cos(h) - math.cos(h + omega[i] * sim_dt))
                pose[i, 2] = h + omega[i] * sim_dt
            else:
                pose[i, 0] += lin[i] * sim_dt * math.cos(pose[i, 2])
                pose[i, 1] += lin[i] * sim_dt * math.sin(pose[i, 2])
        clock[0] += sim_dt
        m = 0  # the touching pairs of this step (scanning the others would change nothing)
        for p in range(pairs.shape[0]):
            i, j = pairs[p, 0], pairs[p, 1]
            d = math.hypot(pose[i, 0] - pose[j, 0], pose[i, 1] - pose[j, 1]) - radii[i] - radii[j]
            clock[2] = min(clock[2], d)
            if d <= 0.0:
                geom_buf[m, 0], geom_buf[m, 1] = i, j
                dist_buf[m] = d
                m += 1
        for q in range(near_wall.shape[0]):
            i = near_wall[q]
            d = _inside(pose[i, 0], pose[i, 1], wall_lines) - radii[i]
            if d <= 0.0:
                geom_buf[m, 0], geom_buf[m, 1] = i, wall
                dist_buf[m] = d
                m += 1
        if m:
            return k + 1, m
        clock[1] = clock[0]
    return n_steps, 0


@njit(cache=True)
def _holonomic_velocities(v_safe, index, top_speed, vel, speeds):
    """Holonomic agents move at their safe velocity, its norm limited at the top speed (``geometry.saturate``)."""
    for k in range(index.shape[0]):
        i = index[k]
        speed = math.hypot(v_safe[i, 0], v_safe[i, 1])
        scale = top_speed[k] / max(speed, 1e-300) if speed > top_speed[k] else 1.0
        vel[i, 0] = v_safe[i, 0] * scale
        vel[i, 1] = v_safe[i, 1] * scale
        speeds[i] = speed * scale


class KinematicPlant:
    """The agents as discs that move as commanded (module docstring).

    Args:
        mission_space: the convex mission space; agents: placed agents (``covmj.placement.place_agents``).
        sim_dt, ctrl_dt: physics step and control period (s; an integer multiple); walls: the border is a wall
            (footprint-border overlaps are agent-wall collisions); time_to_heading: T of the tracking law (s).
    """

    kind = "kinematic"

    def __init__(self, mission_space: object, agents: Sequence[AgentConfig], *, sim_dt: float = 0.002,
                 ctrl_dt: float = 0.05, walls: bool = False, time_to_heading: float = 0.4,
                 debounce: float = 0.1) -> None:
        self.mission_space: ConvexPolygon = convex_polygon(mission_space, "mission_space")
        self.n_substeps = n_substeps(sim_dt, ctrl_dt)
        self.sim_dt, self.ctrl_dt = float(sim_dt), float(ctrl_dt)
        agents = list(agents)
        names, radii = check_agents(agents)
        check_placement(agents, self.mission_space.polygon, radii)
        specs = tuple(SPECS[a.model] for a in agents)
        holonomic = np.array([s.holonomic for s in specs], dtype=bool)
        self.agents = Agents(names=tuple(names), models=tuple(a.model for a in agents),
                             teams=tuple(a.team for a in agents), categories=tuple(s.category for s in specs),
                             specs=specs, radii=radii, body_radii=radii, holonomic=holonomic)
        self.walls = bool(walls)
        self.time_to_heading = float(time_to_heading)
        dd = np.flatnonzero(~holonomic)
        self._dd = dd
        self._r = np.array([specs[k].wheel_radius for k in dd])
        self._l = np.array([specs[k].axle_track for k in dd])
        self._wmax = np.array([specs[k].max_wheel_speed for k in dd])
        self._vw = self._r * self._wmax  # rim speed limit (m/s)
        self._holo = np.flatnonzero(holonomic)
        self._holo_speed = np.array([specs[k].max_speed for k in self._holo])
        self._speeds = np.zeros(len(agents))  # each agent's speed in the period (m/s): how far it can reach
        self._pose = np.array([[a.x, a.y, math.atan2(math.sin(a.yaw), math.cos(a.yaw))] for a in agents], dtype=float)
        self._vel = np.zeros((len(agents), 2))  # world-frame velocity of the last step
        self._lin = np.zeros(len(agents))  # forward speed (diff drives)
        self._omega = np.zeros(len(agents))
        self.parked = parked_mask(self.mission_space.polygon, self._pose[:, :2])
        self.book = OnsetBook(names, self.agents.categories, debounce)
        self._clock = np.array([0.0, math.inf, math.inf])  # time, previous step's time, min gap
        self._wall_lines = np.ascontiguousarray(self.mission_space.lines)
        self._entity = np.arange(self.book.entities)  # the scan's pairs are of entities already
        self._geom = np.empty((64, 2), dtype=np.int64)
        self._dist = np.empty(64)

    @classmethod
    def build(cls, mission_space: object, agents: Sequence[AgentConfig], *, sim_dt: float, ctrl_dt: float,
              walls: bool, time_to_heading: float) -> "KinematicPlant":
        return cls(mission_space, agents, sim_dt=sim_dt, ctrl_dt=ctrl_dt, walls=walls, time_to_heading=time_to_heading)

    # ------------------------------------------------------------------ state
    @property
    def time(self) -> float:
        return float(self._clock[0])

    def poses(self) -> np.ndarray:
        return self._pose.copy()

    def velocities(self) -> np.ndarray:
        return self._vel.copy()

    def observe(self) -> PlantState:
        return PlantState(t=self.time, poses=self._pose.copy(), velocities=self._vel.copy(), parked=self.parked.copy())

    def place(self, i: int, x: float, y: float, yaw: float, vx: float, vy: float) -> None:
        self._pose[i] = (x, y, math.atan2(math.sin(yaw), math.cos(yaw)))
        self._vel[i] = (vx, vy)
        self.parked[i] = parked_mask(self.mission_space.polygon, np.array([[x, y]]))[0]

    # ------------------------------------------------------------------ one control period
    def _commands(self, v_safe: np.ndarray, poses: np.ndarray) -> None:
        """Each agent's motion over the period: holonomic velocities limited at the top speed; diff drives'
        (v, ω) from the tracking law with the wheels at their references (curvature kept at the limits)."""
        _holonomic_velocities(v_safe, self._holo, self._holo_speed, self._vel, self._speeds)
        dd = self._dd
        if len(dd):
            lin, omega = unicycle_command(v_safe[dd], poses[dd, 2], self.time_to_heading, self._vw, self._l, True,
                                          DEFAULT_STOP_SPEED)
            wheels = wheel_speeds(lin, omega, self._r, self._l, self._wmax)  # the wheels follow at once
            self._lin[dd] = self._r * (wheels[:, 0] + wheels[:, 1]) / 2
            self._omega[dd] = self._r * (wheels[:, 1] - wheels[:, 0]) / self._l
            self._speeds[dd] = np.abs(self._lin[dd])

    def advance(self, v_safe: np.ndarray, poses: np.ndarray) -> Period:
        """One control period: the commands, then ``n_substeps`` exact steps with the overlap scan (compiled)."""
        self._commands(v_safe, poses)
        pose, clock = self._pose, self._clock
        pairs, near_wall = _candidates(pose, self.agents.radii, self._speeds, self.ctrl_dt, self.walls,
                                       self._wall_lines, clock)
        size = len(pairs) + len(near_wall)
        if size > len(self._dist):
            self._geom, self._dist = np.empty((2 * size, 2), dtype=np.int64), np.empty(2 * size)
        book, holo = self.book, self.agents.holonomic
        onsets: list[Onset] = []
        remaining = self.n_substeps
        while remaining:
            done, m = _steps(remaining, self.sim_dt, pose, self._lin, self._omega, holo, self._vel, self.agents.radii,
                             pairs, near_wall, self._wall_lines, book.entities - 1, clock, self._geom, self._dist)
            remaining -= done
            if m:  # some pair touches: the onset rules, from the state at this step
                t = float(clock[0])
                keys, old_depth, new_depth, _ = contact_onsets(self._geom[:m], self._dist[:m], self._entity,
                                                               book.entities, t, clock[1], book.debounce,
                                                               book.last_touch, book.episode_depth)
                clock[1] = t
                if keys.size:
                    positions, velocities = pose[:, :2].copy(), self._world_velocities()
                    onsets += [Onset(e, positions, velocities) for e in book.record(t, keys, old_depth, new_depth)]
        self._vel[~holo] = self._world_velocities()[~holo]
        np.arctan2(np.sin(pose[:, 2]), np.cos(pose[:, 2]), out=pose[:, 2])  # headings in (-π, π]
        diverged = None
        if not np.isfinite(pose).all():
            bad = int(np.flatnonzero(~np.isfinite(pose).all(axis=1))[0])
            diverged = Diverged(self.time, self.agents.names[bad], "non-finite position or heading")
        return Period(state=self.observe(), onsets=onsets, diverged=diverged)

    def _world_velocities(self) -> np.ndarray:
        out = self._vel.copy()
        dd = self._dd
        if len(dd):
            h = self._pose[dd, 2]
            out[dd, 0] = self._lin[dd] * np.cos(h)
            out[dd, 1] = self._lin[dd] * np.sin(h)
        return out

    # ------------------------------------------------------------------ results
    def min_clearance(self) -> float:
        """Smallest footprint gap between two agents so far (m; negative: overlap; exact)."""
        return float(self._clock[2])

    def collision_counts(self) -> dict[str, int]:
        return self.book.by_kind()

    @property
    def events(self) -> list:
        return self.book.events
