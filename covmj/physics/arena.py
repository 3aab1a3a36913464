"""The mission space as a MuJoCo arena: floor, drawn border, optional walls, cameras, light.

``add_arena`` writes the static scene of an already validated mission space (``geometry.convex_polygon``,
which ``World`` calls) into a ``mujoco.MjSpec``.

| geom              | contype | conaffinity | group | purpose                                   |
|-------------------|---------|-------------|-------|-------------------------------------------|
| ``floor``         | 1       | 1           | 0     | wheels and casters roll on it             |
| ``border_<k>``    | 0       | 0           | 2     | the mission-space edge drawn on the floor |
| ``wall_<k>``      | 2       | 2           | 3     | physical wall along edge k (walls=True)   |
| ``wall_visual_<k>`` | 0     | 0           | 2     | what the wall looks like                  |
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from covmj.geometry import yaw_quat

# Walls: thick enough that a fast agent cannot tunnel through in one step, taller than every body
# collision geom (the human's is 1.7 m tall, but a 0.5 m wall already meets every body near the floor).
WALL_THICKNESS = 0.05  # m
WALL_HEIGHT = 0.5  # m
BORDER_WIDTH = 0.01  # m, width of the line drawn on the floor


@dataclass(frozen=True)
class Arena:
    """What ``add_arena`` added: names the world resolves to ids after compile."""

    wall_geoms: tuple[str, ...]
    camera: str


def _edge_box_pose(a: np.ndarray, b: np.ndarray, offset: float) -> tuple[list[float], list[float], float]:
    """Centre (x, y), quaternion and half length of a box along edge a->b, shifted ``offset`` to its right."""
    d = b - a
    length = float(np.hypot(*d))
    # Right-hand normal of a CCW edge points out of the polygon.
    normal = np.array([d[1], -d[0]]) / length
    centre = (a + b) / 2 + offset * normal
    quat = yaw_quat(math.atan2(d[1], d[0]))
    return [float(centre[0]), float(centre[1])], quat, length / 2


def add_arena(spec: mujoco.MjSpec, vertices: np.ndarray, *, walls: bool, margin: float) -> Arena:
    """Add floor, border lines, optional walls, cameras ``top`` (top-down) and ``perspective``, a light to ``spec``.

    Args:
        spec: the world spec being composed.
        vertices: ``(m, 2)`` counter-clockwise mission-space vertices (m).
        walls: add box walls (contype 2 / conaffinity 2) just outside each edge.
        margin: near-contact range (m); walls get ``gap = margin / 2`` (see ``covmj.physics.world``), never a force.
    """
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    centre, half = (lo + hi) / 2, (hi - lo) / 2
    # Large enough that parked agents (obstacle pools outside the mission space) still stand on it.
    floor_half = float(max(half.max() * 3.0, 1.0))

    tex = spec.add_texture(name="grid", type=mujoco.mjtTexture.mjTEXTURE_2D,
                           builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER, mark=mujoco.mjtMark.mjMARK_EDGE,
                           rgb1=[0.82, 0.82, 0.80], rgb2=[0.76, 0.76, 0.74], markrgb=[0.6, 0.6, 0.6],
                           width=300, height=300)
    mat = spec.add_material(name="floor", texrepeat=[2 * floor_half, 2 * floor_half], texuniform=False)
    mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = tex.name

    world = spec.worldbody
    world.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[floor_half, floor_half, 0.05],
                   pos=[float(centre[0]), float(centre[1]), 0.0], material="floor",
                   contype=1, conaffinity=1, group=0)

    m = len(vertices)
    for k in range(m):
        a, b = vertices[k], vertices[(k + 1) % m]
        # Border line inside the polygon, lengthened by its width so the corners close.
        xy, quat, half_len = _edge_box_pose(a, b, -BORDER_WIDTH / 2)
        world.add_geom(name=f"border_{k}", type=mujoco.mjtGeom.mjGEOM_BOX,
                       size=[half_len + BORDER_WIDTH / 2, BORDER_WIDTH / 2, 0.0005],
                       pos=[xy[0], xy[1], 0.0005], quat=quat, contype=0, conaffinity=0, group=2,
                       rgba=[0.85, 0.25, 0.1, 1.0])

    wall_names: list[str] = []
    if walls:
        for k in range(m):
            a, b = vertices[k], vertices[(k + 1) % m]
            # Inner face on the edge; lengthened by the thickness so neighbouring walls overlap at corners.
            xy, quat, half_len = _edge_box_pose(a, b, WALL_THICKNESS / 2)
            size = [half_len + WALL_THICKNESS, WALL_THICKNESS / 2, WALL_HEIGHT / 2]
            pos = [xy[0], xy[1], WALL_HEIGHT / 2]
            world.add_geom(name=f"wall_{k}", type=mujoco.mjtGeom.mjGEOM_BOX, size=size, pos=pos, quat=quat,
                           contype=2, conaffinity=2, condim=3, group=3, gap=margin / 2,
                           friction=[0.5, 0.005, 0.0001])
            world.add_geom(name=f"wall_visual_{k}", type=mujoco.mjtGeom.mjGEOM_BOX, size=size, pos=pos,
                           quat=quat, contype=0, conaffinity=0, group=2, rgba=[0.6, 0.62, 0.7, 0.5])
            wall_names.append(f"wall_{k}")

    # Top-down camera: image up = +y; high enough that the bounding box (+10 %) fits a 16:9 frame at
    # fovy 45° at the height of the wall tops (perspective makes them look larger than the floor).
    fovy = 45.0
    tan_half = math.tan(math.radians(fovy) / 2)
    height = 1.1 * max(half[1] / tan_half, half[0] / (tan_half * 16 / 9), 0.1) + (WALL_HEIGHT if walls else 0.05)
    world.add_camera(name="top", pos=[float(centre[0]), float(centre[1]), height], quat=[1, 0, 0, 0], fovy=fovy)
    # Perspective camera: in front of the space (-y side), 50° above the floor, looking at its centre, far
    # enough that the space fits a 16:9 frame (the near edge looks larger, so a little more than for top).
    elevation = math.radians(50.0)
    distance = 0.85 * max(half[0] / (tan_half * 16 / 9), half[1], 0.1) / tan_half
    up, back = [0.0, math.sin(elevation), math.cos(elevation)], [0.0, -math.cos(elevation), math.sin(elevation)]
    world.add_camera(name="perspective", fovy=fovy, xyaxes=[1.0, 0.0, 0.0, *up],
                     pos=[float(centre[0]), float(centre[1] + distance * back[1]), float(distance * back[2])])
    world.add_light(name="sun", pos=[float(centre[0]), float(centre[1]), height + 1.0], dir=[0, 0, -1],
                    type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL, diffuse=[0.7, 0.7, 0.7], castshadow=False)
    return Arena(wall_geoms=tuple(wall_names), camera="top")
