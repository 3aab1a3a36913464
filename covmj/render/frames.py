"""Frames of a run: a MuJoCo scene rendered offscreen from recorded poses, with the overlays drawn in.

``FrameRenderer`` owns a copy of the run's model (plus what only videos show: the teams' floor patches),
its own ``MjData`` and its own OpenGL context; it never touches the running simulation. Per frame it sets
every agent's recorded pose, calls ``mj_kinematics``, renders, and draws the overlays
(``covmj.render.layers``) of a ``covmj.render.playback.Playback``. ``covmj.render.video`` turns its
frames into videos.
"""

from __future__ import annotations

import gc
import math
import os
import sys
import warnings
from typing import Any

import mujoco
import numpy as np

from covmj.geometry import yaw_from_quat
from covmj.physics.world import World
from covmj.render import caption, layers, scene
from covmj.render.cast import Cast
from covmj.render.options import VideoOptions
from covmj.render.palette import CELL_EDGE, CENTROID, COLLISION_COLOURS, RGB, V_PREF, V_SAFE, mix, rgba
from covmj.render.playback import Playback, Row


_FLOOR_OVERLAYS = frozenset({"cells", "trails", "states", "collisions"})
_AWAY = 1.0e4  # m: where agents go while the empty scene's depth is taken


class RenderError(RuntimeError):
    """No OpenGL backend could start (the message names ``MUJOCO_GL`` and its choices)."""


def _first_sentence(text: str, most: int = 300) -> str:
    """The first sentence of a backend's error, whole (cut, if at all, at a word, marked with ...)."""
    line = " ".join(text.split())
    end = line.find(". ")
    sentence = line if end < 0 else line[:end + 1]
    return sentence if len(sentence) <= most else sentence[:most].rsplit(" ", 1)[0] + " ..."


def _headless_default() -> bool:
    """Whether to render through EGL although ``MUJOCO_GL`` is unset: no display to open a window on (MuJoCo's
    own default, GLFW, cannot start then) and PyOpenGL not yet bound to another platform in this process."""
    if os.environ.get("MUJOCO_GL") or os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"):
        return False
    return os.environ.get("PYOPENGL_PLATFORM", "egl").lower() == "egl" and (
        "OpenGL" not in sys.modules or "mujoco.egl" in sys.modules)


def _gl_context(width: int, height: int, model: mujoco.MjModel) -> tuple[Any, mujoco.MjrContext]:
    headless = _headless_default()
    backend = os.environ.get("MUJOCO_GL", "unset") + (", no display: tried EGL" if headless else "")
    cause, hook = None, sys.unraisablehook
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # glfw warns on stderr before failing; the error says it all
            if headless:  # what MUJOCO_GL=egl would pick; a video needs no setting on a headless machine
                from mujoco.egl import GLContext as HeadlessContext

                context = HeadlessContext(width, height)
            else:
                context = mujoco.GLContext(width, height)
            context.make_current()
            mjr = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_100)
    except Exception as err:  # each backend fails its own way (FatalError, NullFunctionError, RuntimeError...)
        cause = _first_sentence(str(err)) or type(err).__name__
        # A half-made GLContext fails again in __del__ when this traceback goes: keep that off stderr.
        sys.unraisablehook = lambda unraisable: None
    if cause is not None:
        gc.collect()
        sys.unraisablehook = hook
        raise RenderError(f"cannot start OpenGL rendering with MUJOCO_GL={backend} ({cause}); set MUJOCO_GL to "
                          "egl (headless), osmesa (software) or glfw (with a display)")
    mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, mjr)
    return context, mjr


class FrameRenderer:
    """Render ``Playback`` states of one world into RGB frames (own model copy, own ``MjData``, own GL context).

    Args:
        world: the run's world rebuilt (``render_world``); only its spec and index arrays are read.
        cast: who is who (``playback.Cast``).
        options: ``VideoOptions``.
    """

    def __init__(self, world: World, cast: Cast, options: VideoOptions) -> None:
        self.world, self.cast, self.options = world, cast, options
        self.overlays = options.overlays
        spec = world.spec.copy()
        spec.visual.global_.offwidth = max(options.width, spec.visual.global_.offwidth)
        spec.visual.global_.offheight = max(options.height, spec.visual.global_.offheight)
        top = next(c for c in spec.cameras if c.name == "top")
        # Metres per screen pixel on the floor under the top camera: arrow and marker sizes follow.
        self.pixel = 2 * float(top.pos[2]) * math.tan(math.radians(top.fovy) / 2) / options.height
        patches = cast.patches if "states" in self.overlays else ()
        for k, patch in enumerate(patches):
            scene.add_floor_patch(spec, f"covmj_patch_{k}", patch.vertices)
        self.model = spec.compile()
        for k, patch in enumerate(patches):
            scene.light_patch(self.model, f"covmj_patch_{k}", patch.colour)
        self.data = mujoco.MjData(self.model)
        self._pose_layout()
        self._cover_geoms, self.tops = self._agent_geoms()
        self._rgba = self.model.geom_rgba.copy()
        self._colours: dict[RGB, np.ndarray] = {}  # state colours as MuJoCo rgba
        self._gl, self._mjr = _gl_context(options.width, options.height, self.model)
        self.scene = mujoco.MjvScene(self.model, maxgeom=self.model.ngeom + 4 * world.n + 256)
        self.option = mujoco.MjvOption()
        self.camera = mujoco.MjvCamera()
        self.camera.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self.camera.fixedcamid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_CAMERA, options.camera)
        self.viewport = mujoco.MjrRect(0, 0, options.width, options.height)
        self._rgb = np.empty((options.height, options.width, 3), dtype=np.uint8)
        self._depth = np.empty((options.height, options.width), dtype=np.float32)
        camera = self._camera_model()
        self.layer: layers.Layer | None = None
        if self.overlays & _FLOOR_OVERLAYS:
            self.layer = layers.Layer(camera)
            self._bare_floor = self._static_floor()
        self.overhead = layers.Layer(camera)
        self.arrow_seconds = layers.arrow_scale(cast.diagonal, float(np.max(world.max_speeds)) if world.n else 1.0)

    # ---------------------------------------------------------------------------------------- building
    def _camera_model(self) -> layers.Camera:
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_camlight(self.model, self.data)
        k = self.camera.fixedcamid
        return layers.Camera(self.data.cam_xpos[k], self.data.cam_xmat[k], float(self.model.cam_fovy[k]),
                         self.options.width, self.options.height)

    def _static_floor(self) -> np.ndarray:
        """Where the bare floor shows in the scene without agents (not under a border line or wall), top row first.

        The camera is fixed, so this holds for every frame; what agents or markers hide is taken out per frame
        (where a pixel no longer has the empty scene's colour).
        """
        self.set_poses(np.full((self.world.n, 3), _AWAY))
        empty = self._draw(self.option, depth=True).copy()
        self._empty = self._rgb[::-1].copy()  # the empty scene's colours, top row first
        self._ground = self._empty.copy()
        self._ground_drawn = np.zeros(self._empty.shape[:2], dtype=bool)
        self._lasting = np.zeros(0, dtype=np.intp)  # the pixels drawn on for good (flat indices, top row first)
        floor_only = mujoco.MjvOption()
        floor_only.geomgroup[:] = 0
        floor_only.geomgroup[0] = 1  # the floor plane; border lines and walls are in group 2
        bare = self._draw(floor_only, depth=True)
        return (bare == empty)[::-1].copy()

    def _draw(self, option: mujoco.MjvOption, depth: bool = False) -> np.ndarray:
        """Render the current data with ``option``; return the depth buffer (or the RGB one), bottom row first."""
        self._gl.make_current()
        mujoco.mjv_updateScene(self.model, self.data, option, None, self.camera, mujoco.mjtCatBit.mjCAT_ALL,
                               self.scene)
        mujoco.mjr_render(self.viewport, self.scene, self._mjr)
        mujoco.mjr_readPixels(self._rgb, self._depth if depth else None, self.viewport, self._mjr)
        return self._depth if depth else self._rgb

    def _pose_layout(self) -> None:
        """Where each agent's pose goes in qpos (the ``World`` layout, read off this model at qpos0)."""
        w, m, d = self.world, self.model, self.data
        mujoco.mj_resetData(m, d)
        mujoco.mj_kinematics(m, d)
        # holonomic agents and planar diff drives share the planar base (slides and a yaw hinge)
        ho = np.concatenate([w.holonomic_index, w.planar_index])
        self._ho_index = ho
        self._ho_qpos = np.concatenate([w.base_qpos, w.planar_qpos]).reshape(-1, 3)
        self._ho_offset = d.xpos[w.base_bodies[ho], :2].copy()
        self._ho_yaw = yaw_from_quat(d.xquat[w.base_bodies[ho]]) if len(ho) else np.zeros(0)
        self._root_z = m.qpos0[w.root_qpos + 2].copy()

    def _agent_geoms(self) -> tuple[list[np.ndarray], np.ndarray]:
        """Per agent, the visual geoms that show its colour from above (its top cover), and its top height (m).

        The cover is the highest visual geom of the agent's base body at least half the agent's width (a
        Khepera's top, a Pioneer's plate, a human's shoulders), with every base geom of the same colour.
        """
        m, d, w = self.model, self.data, self.world
        mujoco.mj_kinematics(m, d)
        aabb = m.geom_aabb.reshape(-1, 6)
        covers, tops = [], np.zeros(w.n)
        for i in range(w.n):
            base = w.base_bodies[i]
            geoms = np.flatnonzero((m.body_rootid[m.geom_bodyid] == base) & (m.geom_group == 2))
            if len(geoms) == 0:
                covers.append(np.zeros(0, dtype=int))
                continue
            rot = d.geom_xmat[geoms].reshape(-1, 3, 3)
            centre = d.geom_xpos[geoms] + np.einsum("gij,gj->gi", rot, aabb[geoms, :3])
            half = np.einsum("gij,gj->gi", np.abs(rot), aabb[geoms, 3:])
            top = centre[:, 2] + half[:, 2]
            base_z = d.xpos[base, 2]
            tops[i] = float(top.max() - base_z)
            wide = (half[:, :2].max(axis=1) >= 0.5 * w.radii[i]) & (m.geom_bodyid[geoms] == base)
            if not wide.any():
                covers.append(np.zeros(0, dtype=int))
                continue
            best = geoms[wide][np.argmax(top[wide])]
            same = geoms[wide & np.all(m.geom_rgba[geoms] == m.geom_rgba[best], axis=1)]
            covers.append(same)
        return covers, tops

    # ---------------------------------------------------------------------------------------- one frame
    def set_poses(self, poses: np.ndarray) -> None:
        """Put every agent at its recorded (x, y, yaw) in this renderer's own data."""
        w, qpos = self.world, self.data.qpos
        dd, ho = w.wheeled_index, self._ho_index
        if len(dd):
            p = poses[dd]
            adr = w.root_qpos
            qpos[adr], qpos[adr + 1], qpos[adr + 2] = p[:, 0], p[:, 1], self._root_z
            qpos[adr + 3], qpos[adr + 4], qpos[adr + 5], qpos[adr + 6] = \
                np.cos(p[:, 2] / 2), 0.0, 0.0, np.sin(p[:, 2] / 2)
        if len(ho):
            p = poses[ho]
            adr = self._ho_qpos
            qpos[adr[:, 0]] = p[:, 0] - self._ho_offset[:, 0]
            qpos[adr[:, 1]] = p[:, 1] - self._ho_offset[:, 1]
            qpos[adr[:, 2]] = p[:, 2] - self._ho_yaw
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_camlight(self.model, self.data)

    def render(self, playback: Playback) -> np.ndarray:
        """The frame (height, width, 3) uint8 of the playback's current row."""
        row = playback.row
        if row is None:
            raise ValueError("playback: has no row yet")
        self._gl.make_current()  # several renderers may live in one process
        self.set_poses(row.poses)
        if "states" in self.overlays and row.states:
            for i, geoms in enumerate(self._cover_geoms):
                colour = self.cast.colour(i, row.states[i])
                if colour not in self._colours:
                    self._colours[colour] = rgba(colour)
                self.model.geom_rgba[geoms] = self._colours[colour]
        mujoco.mjv_updateScene(self.model, self.data, self.option, None, self.camera, mujoco.mjtCatBit.mjCAT_ALL,
                               self.scene)
        if "collisions" in self.overlays:
            for mk in playback.markers:
                i, j = mk.agents
                z = self.tops[i] if j < 0 else min(self.tops[i], self.tops[j])
                r = 0.6 * (self.cast.radii[i] if j < 0 else min(self.cast.radii[i], self.cast.radii[j]))
                scene.add_marker(self.scene, np.array([*mk.position, z]), max(r, 3 * self.pixel),
                              COLLISION_COLOURS.get(mk.kind, (0, 0, 0)))
        mujoco.mjr_render(self.viewport, self.scene, self._mjr)
        mujoco.mjr_readPixels(self._rgb, None, self.viewport, self._mjr)
        frame = np.flipud(self._rgb).copy()
        if self.layer is not None:
            self._floor(frame, playback)
        if "velocities" in self.overlays:
            box = self._arrows(row)
            if box is not None:
                k, rgb, alpha = self.overhead.drawn(box)
                layers.paint(frame.reshape(-1, 3), k, rgb, alpha)
        if "caption" in self.overlays:
            frame = caption.draw_caption(frame, caption.caption(self.cast, playback), self.cast.legend(self.overlays))
        return frame

    def _floor(self, frame: np.ndarray, pb: Playback) -> None:
        """Put the floor shapes into ``frame`` where the floor shows (pixel by pixel: lines are sparse).

        The ground (the empty scene's floor with the lasting shapes blended in) is kept up to date where the
        lasting shapes changed; a frame copies the ground's drawn pixels, then blends its own shapes over the
        ground, wherever the bare floor showed in the empty scene and no agent hides it now: where the frame
        has the empty scene's colour (the floor looks the same with or without agents: no shadows, no
        reflections), so that shapes go behind the bodies' true outlines at no cost beyond the test.
        """
        layer = self.layer
        assert layer is not None and pb.row is not None
        changed = layer.take_changes()
        if changed is not None:
            x0, y0, x1, y1 = changed
            lasting = layer.lasting_array(changed)
            ground = self._empty[y0:y1, x0:x1].copy()
            layers.blend(ground, lasting)
            self._ground[y0:y1, x0:x1] = ground
            new = (lasting[..., 3] > 0) & ~self._ground_drawn[y0:y1, x0:x1]
            self._ground_drawn[y0:y1, x0:x1] |= new
            r, c = np.nonzero(new)
            self._lasting = np.concatenate([self._lasting, (r + y0) * self.options.width + c + x0])
        self._paint(pb)
        out, ground, empty = frame.reshape(-1, 3), self._ground.reshape(-1, 3), self._empty.reshape(-1, 3)
        shown = self._bare_floor.reshape(-1)

        def showing(k: np.ndarray) -> np.ndarray:
            """Which of the pixels ``k`` show the bare floor now: floor in the empty scene and, in this frame,
            its colour there (no agent or marker in front of it: the floor has no shadows or reflections)."""
            mask = shown[k]
            mask[mask] = (out.take(k[mask], axis=0) == empty.take(k[mask], axis=0)).all(axis=1)
            return mask

        lasting = self._lasting[showing(self._lasting)]  # both tests on this frame before drawing into it
        box = layer.box()
        if box is not None:
            k, rgb, alpha = layer.drawn(box)
            keep = showing(k)
            k = k[keep]
        if len(lasting):
            layers.paint(out, lasting, ground.take(lasting, axis=0))
        if box is not None:
            layers.paint(out, k, layers.mix_pixels(ground.take(k, axis=0), rgb[keep], alpha[keep]))

    def _visible(self, row: Row) -> np.ndarray:
        """Agents near the mission space (parked obstacle pools wait far outside it)."""
        centre = self.world.mission_space.vertices.mean(axis=0)
        return np.flatnonzero(np.hypot(*(row.poses[:, :2] - centre).T) <= 2 * self.cast.diagonal)

    def _paint(self, pb: Playback) -> None:
        """Draw this frame's floor shapes into the layer (widths in pixels)."""
        layer, cast = self.layer, self.cast
        assert layer is not None and pb.row is not None
        layer.begin()
        draw = layer.draw
        if "trails" in self.overlays:
            trails = list(pb.trails())
            states = pb.row.states
            layer.add(layers.polylines(draw, layer, [pts for _, pts in trails],
                                       [cast.colour(i, states[i] if states else "") for i, _ in trails], 2, alpha=170))
        if "cells" in self.overlays:
            cells = pb.cell_rings()
            if cells is not None:
                rings, centroids, owners = cells
                # Cells that have owners in their colours, a little wider; the others grey.
                colours = [CELL_EDGE if owners is None else cast.base[owners[k]] for k, _ in rings]
                layer.add(layers.polylines(draw, layer, [ring for _, ring in rings], colours,
                                           2 if owners is None else 3))
                layer.add(layers.crosses(draw, layer, centroids, 4, CENTROID, 1.5))
            states = pb.row.states
            for i, path in pb.planned_paths():
                colour = mix(cast.colour(i, states[i] if states else ""), (0, 0, 0), 0.3)
                layer.add(layers.polyline(draw, layer, path, colour, 3))
                layer.add(layers.ring(draw, layer, path[-1], 2 * float(cast.radii[i]) / 3, colour, 2))
        if "collisions" in self.overlays:
            for mk in pb.markers:
                layer.add(layers.ring(draw, layer, mk.position, 1.6 * float(cast.radii[mk.agents[0]]),
                                      COLLISION_COLOURS.get(mk.kind, (0, 0, 0)), 3))

    def _arrows(self, row: Row) -> tuple[int, int, int, int] | None:
        """Draw the velocity arrows into the overhead layer; return what it covers (None: nothing)."""
        layer, scale = self.overhead, self.arrow_seconds
        layer.begin()
        agents = self._visible(row)
        # The paper's look: a thick red ORCA arrow, a thin blue preferred one on top (both show if equal);
        # per agent the ORCA arrow, then the preferred one.
        start = np.column_stack([row.poses[agents, :2], self.tops[agents] + 2 * self.pixel]).repeat(2, axis=0)
        v = np.stack([row.v_safe[agents], row.v_pref[agents]], axis=1).reshape(-1, 2)
        end = start + np.column_stack([v * scale, np.zeros(len(v))])
        layer.add(layers.arrows(layer.draw, layer, start, end, [V_SAFE, V_PREF] * len(agents),
                            np.tile([3.0, 1.0], len(agents))))
        return layer.box()

    def close(self) -> None:
        if self._mjr is not None:
            self._mjr.free()
            self._mjr = None
        if self._gl is not None:
            self._gl.free()
            self._gl = None
