"""The avoidance stage of a run, built once: what each radius is made of, ORCA's parameters, the S_AHV polygons.

``Radii`` composes every agent's avoidance radius in one place, r′ = footprint + safety margin + ε (differential
drives in non-holonomic mode) + the sensing noise (when radii are inflated by it), and keeps the parts, so
the collision causes (``covmj.control.causes``) compare against the same allowances and a noise change
re-composes instead of subtracting. ``AvoidanceSetup`` holds ORCA's frozen ``Parameters`` and each
differential drive's S_AHV polygon in its body frame, turned by the heading every tick (``rotated``).
Nothing here touches the physics.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np

from covmj.control import nonholonomic, orca
from covmj.geometry import ConvexPolygon

__all__ = ["AvoidanceSetup", "Drive", "Radii", "build_avoidance"]


@dataclass(frozen=True)
class Radii:
    """Each agent's avoidance radius (m) and what it is made of.

    | field         | shape | meaning                                                                      |
    |---------------|-------|------------------------------------------------------------------------------|
    | footprint     | (n,)  | the body's radius (spec, or the obstacle's)                                  |
    | safety        | -     | ``avoidance.safety_margin``, added to every radius                           |
    | tracking      | (n,)  | ε (``avoidance.tracking_error``) of differential drives in non-holonomic mode |
    | sensing       | -     | the sensing noise amplitude when ``avoidance.inflate_by_noise``, else 0      |
    | border_margin | -     | ``avoidance.border_margin``: kept between a footprint and the border          |
    """

    footprint: np.ndarray
    safety: float
    tracking: np.ndarray
    sensing: float
    border_margin: float

    @property
    def avoidance(self) -> np.ndarray:
        """r′ = footprint + safety + ε + noise: what ORCA keeps between agents."""
        return self.footprint + self.safety + self.tracking + self.sensing

    @property
    def border(self) -> np.ndarray:
        """What each agent keeps from the virtual border: its footprint (+ the border margin), never < 0."""
        return np.maximum(self.footprint + self.border_margin, 0.0)

    @property
    def tracking_allowance(self) -> np.ndarray:
        """How far an agent may leave its holonomic plan before tracking is to blame: ε + safety margin."""
        return self.tracking + self.safety

    def with_sensing(self, noise: float, inflate: bool) -> "Radii":
        """The same radii for another sensing noise amplitude (m)."""
        return dataclasses.replace(self, sensing=float(noise) if inflate else 0.0)


@dataclass(frozen=True)
class Drive:
    """What the S_AHV polygon of a differential drive depends on: rim speed limit (m/s) and axle track (m)."""

    rim_speed: float
    axle_track: float


@dataclass(frozen=True)
class AvoidanceSetup:
    """What ORCA needs for the whole run, built once at start: its parameters, and the S_AHV polygon of
    each differential drive in its body frame (nonholonomic mode), turned by the heading every tick."""

    parameters: orca.Parameters
    body_polygons: dict[int, ConvexPolygon]
    rotation_groups: tuple[tuple[np.ndarray, ConvexPolygon], ...] = ()  # agents sharing one body polygon

    @cached_property
    def _line_layout(self) -> tuple[np.ndarray, tuple[np.ndarray, ...]]:
        """Where each agent's velocity lines go (``VelocityLines.start``) and each group's rows: the same every tick."""
        n = self.parameters.n
        counts = np.zeros(n, dtype=np.int64)
        for ids, body in self.rotation_groups:
            counts[ids] = len(body.vertices)
        start = np.zeros(n + 1, dtype=np.int64)
        np.cumsum(counts, out=start[1:])
        rows = tuple(start[ids][:, None] + np.arange(len(body.vertices)) for ids, body in self.rotation_groups)
        return start, rows

    def rotated(self, yaw: np.ndarray) -> orca.VelocityLines:
        """Every S_AHV turned by its robot's heading, as ORCA's stacked velocity lines: one group at a time.

        Each robot's rotation matrix is the one ``ConvexPolygon.rotated`` builds (``math`` cos/sin), numpy's
        stacked matmul rounds as one matmul per robot does, and the edge directions are computed as
        ``orca.pack_state`` computes them from polygons, so the lines are bit for bit those of the rotated
        polygons (without a polygon object per robot and tick: a fifth of the tick at 1000 robots).
        """
        start, group_rows = self._line_layout
        lines = np.empty((int(start[-1]), 4))
        for (ids, body), rows in zip(self.rotation_groups, group_rows):
            angles = yaw[ids].tolist()
            c = np.array([math.cos(a) for a in angles])
            s = np.array([math.sin(a) for a in angles])
            rots = np.empty((len(ids), 2, 2))
            rots[:, 0, 0], rots[:, 0, 1], rots[:, 1, 0], rots[:, 1, 1] = c, s, -s, c
            verts = np.matmul(body.vertices[None], rots)  # (g, k, 2)
            d = np.roll(verts, -1, axis=1) - verts
            d = d / np.linalg.norm(d, axis=2)[..., None]
            lines[rows, :2] = verts
            lines[rows, 2:] = d
        return orca.VelocityLines(lines, start)

    def with_radii(self, radii: Radii) -> "AvoidanceSetup":
        """The same setup with ORCA's radii re-composed (e.g. after a sensing-noise change)."""
        return dataclasses.replace(self, parameters=self.parameters.replaced(radii=radii.avoidance))


def build_avoidance(av: Any, radii: Radii, speeds: np.ndarray, drives: list[Drive | None], ctrl_dt: float,
                    mission_space: ConvexPolygon, walls: bool, bidirectional: bool) -> AvoidanceSetup:
    """The run's ``AvoidanceSetup`` from the scenario's ``[avoidance]`` table ``av``.

    ``drives[i]`` is agent i's ``Drive`` when it gets an S_AHV polygon (a differential drive in non-holonomic
    mode), else None; ``speeds`` (n,) are the agents' speed limits (m/s); ``walls``: the border is physical
    (never softened); ``bidirectional`` must match the tracking law.
    """
    polygons: dict[int, ConvexPolygon] = {}
    by_drive: dict[Drive, ConvexPolygon] = {}
    for i, drive in enumerate(drives):
        if drive is None:
            continue
        if drive not in by_drive:  # one polygon per kind of drive (a big team: 1000 alike)
            by_drive[drive] = orca.velocity_polygon(nonholonomic.body_frame_polygon(
                av.tracking_error, av.time_to_heading, drive.rim_speed, drive.axle_track,
                bidirectional=bidirectional), f"S_AHV of agent {i}")
        polygons[i] = by_drive[drive]
    parameters = orca.parameters(
        len(drives), radii.avoidance, speeds, time_horizon=av.time_horizon, time_step=ctrl_dt,
        neighbor_dist=av.neighbor_dist, max_neighbors=av.max_neighbors, time_horizon_obst=av.time_horizon_obst,
        mission_space=mission_space, border_radii=radii.border,  # the border is virtual: keep the footprint inside
        border_hard=walls or not av.soft_border,  # never overstep a wall
        evasion_horizon=av.evasion_horizon if av.evade_noncooperative else None,
        evasion_cooperative=av.evasion_cooperative_horizon if av.evade_noncooperative and
        av.evasion_counts_cooperative else 0.0)
    groups: dict[bytes, list[int]] = {}
    for i, body in polygons.items():
        groups.setdefault(body.vertices.tobytes() + body.normals.tobytes(), []).append(i)
    rotation_groups = tuple((np.array(ids), polygons[ids[0]]) for ids in groups.values())
    return AvoidanceSetup(parameters=parameters, body_polygons=polygons, rotation_groups=rotation_groups)
