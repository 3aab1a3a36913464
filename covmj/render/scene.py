"""What a video adds to the MuJoCo scene: floor patches (thin meshes, lit to show their colour) and
collision markers (geoms added after ``mjv_updateScene``)."""

from __future__ import annotations

from typing import Sequence

import mujoco
import numpy as np

from covmj.render.palette import RGB, rgba

_EYE = np.eye(3).ravel()


def _next_geom(scene: mujoco.MjvScene) -> mujoco.MjvGeom | None:
    if scene.ngeom >= scene.maxgeom:
        return None  # a full scene drops the overlay rather than fail the video
    geom = scene.geoms[scene.ngeom]
    scene.ngeom += 1
    return geom


def add_marker(scene: mujoco.MjvScene, pos: np.ndarray, radius: float, colour: RGB, alpha: float = 0.85) -> None:
    """A sphere of ``radius`` m at ``pos`` (the collision marker)."""
    geom = _next_geom(scene)
    if geom is None:
        return
    mujoco.mjv_initGeom(geom, mujoco.mjtGeom.mjGEOM_SPHERE, np.full(3, radius), np.asarray(pos, dtype=float),
                        _EYE, rgba(colour, alpha))
    geom.emission = 0.5


def add_floor_patch(spec: mujoco.MjSpec, name: str, polygon: Sequence[Sequence[float]]) -> None:
    """A convex polygon painted on the floor: a 0.2 mm thin prism (a mesh) with a matte material of its own,
    in the floor's geom group (the floor overlays still draw over it), below the border lines."""
    v = np.asarray(polygon, dtype=float)
    prism = np.vstack([np.column_stack([v, np.full(len(v), 0.0001)]), np.column_stack([v, np.full(len(v), 0.0003)])])
    spec.add_mesh(name=name, uservert=prism.ravel().tolist())
    spec.add_material(name=name, specular=0.0, shininess=0.0)
    spec.worldbody.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_MESH, meshname=name, material=name,
                            contype=0, conaffinity=0, group=0)


def light_patch(model: mujoco.MjModel, name: str, colour: RGB) -> None:
    """Give the patch's material the colour that shows as ``colour`` seen from above: divided by the light a
    horizontal surface gets (head light and every light's ambient and diffuse, all pointing down)."""
    head = model.vis.headlight
    light = float(head.ambient[0] + head.diffuse[0] + np.sum(model.light_ambient[:, 0] + model.light_diffuse[:, 0]))
    k = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_MATERIAL, name)
    model.mat_rgba[k] = np.clip(rgba(colour) / np.array([light, light, light, 1.0], dtype=np.float32), 0.0, 1.0)
