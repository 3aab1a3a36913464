"""The MuJoCo world: a mission-space arena plus agents attached from ``assets/<model>/`` with name prefixes.

Every id the control loop needs is looked up once after compile into numpy arrays; ``poses()``,
``velocities()`` and ``wheel_speeds()`` are vectorised reads of ``qpos``/``qvel`` (valid right after
``mj_step`` or ``set_pose``, no ``mj_forward`` needed).

World parameters:

| parameter          | unit | meaning                                                                     |
|--------------------|------|-----------------------------------------------------------------------------|
| ``mission_space``  | m    | convex polygon, ``(m, 2)`` vertices or shapely ``Polygon``                   |
| ``agents``         | -    | list of ``AgentConfig``                                                      |
| ``sim_dt``         | s    | physics step (``opt.timestep``)                                              |
| ``ctrl_dt``        | s    | control period, an integer multiple ``n_substeps`` of ``sim_dt``             |
| ``walls``          | -    | add physical walls along the edges (agent-wall collisions)                  |
| ``clearance_margin`` | m  | near-contact range: body geoms and walls get ``gap = clearance_margin / 2`` (MuJoCo sums both geoms' gaps), so pairs closer than this appear in ``data.contact`` with ``dist > 0`` and no force; ``CollisionCounter`` reads the clearance from them |

Agent naming: agent ``k`` gets ``AgentConfig.name`` or ``f"{model}_{i}"`` (i counts agents of that model);
its MJCF elements are prefixed ``f"{name}/"`` (e.g. ``khepera3_0/left_motor``).

Coordinates: wheeled diff drives carry a free joint ``root`` (pose from its position and quaternion);
holonomic agents and *planar* diff drives (``AgentConfig.fidelity = "planar"``: ``assets/<model>/<model>_planar.xml``,
no wheel-floor contact, see ``covmj.physics.kernels.planar_drive``) sit on world-aligned slides
``slide_x``/``slide_y`` and a hinge ``yaw``; their frame is attached at the start position without rotation
(so slides stay world-aligned) and the start yaw is put in ``qpos`` (keyframe ``start`` in ``to_xml()``).

Composition is linear in the number of agents: ``MjSpec.attach`` costs time in proportion to what the
parent already holds, so agents are attached to groups of about √n and the groups to the world
(1000 Khepera III: 12.8 s flat, about 2 s grouped); names and ids are those of a flat composition.
"""

from __future__ import annotations

import contextlib
import math
import warnings
from pathlib import Path
from typing import Callable, Iterator, Sequence

import mujoco
import numpy as np

from covmj import checks
from covmj.contacts import WALL  # agent_of_geom value of wall geoms (a collision's wall index)
from covmj.geometry import ConvexPolygon, convex_polygon, yaw_from_quat, yaw_quat
from covmj.paths import model_xml
from covmj.physics.arena import add_arena
from covmj.placement import AgentConfig, check_agents, check_placement  # AgentConfig re-exported here too
from covmj.plant import n_substeps  # noqa: F401 (re-exported: covmj.physics.world.n_substeps)
from covmj.specs import SPECS, ModelSpec

NOT_AGENT = -1  # agent_of_geom value of floor, border and other static geoms



def agent_xml(model: str, fidelity: str = "full") -> Path:
    """Return the MJCF file of ``model`` at ``fidelity`` (``"planar"``: ``assets/<model>/<model>_planar.xml``)."""
    path = model_xml(model)
    return path if fidelity == "full" else path.with_name(f"{model}_{fidelity}.xml")


_ARENA_FROM = 2000  # agents: from here on the arena is sized by _size_arena, below it by MuJoCo
_ARENA_PER_AGENT = 128 << 10  # bytes: contacts and constraint rows (10 000 touching discs used 20 KB each)


def _size_arena(spec: mujoco.MjSpec, n: int) -> None:
    """Size MuJoCo's arena for a large world: the broad phase's body pairs plus a share per agent.

    MuJoCo's own estimate grows as nv^2 (9.8 GB at 5000 holonomic agents, 39 GB at 10 000, where compiling
    failed with "Could not allocate memory"); what a step needs is the broad phase's nbody (nbody - 1) / 2
    int pairs (reserved, not touched unless used) and a few constraint rows per contact.
    """
    if n >= _ARENA_FROM:
        nbody = len(spec.bodies)
        spec.memory = 2 * nbody * nbody + _ARENA_PER_AGENT * n + (64 << 20)


def _check_planar_files(agents: Sequence[AgentConfig]) -> None:
    """A planar diff drive needs its model's planar variant (``assets/<model>/<model>_planar.xml``)."""
    for k, a in enumerate(agents):
        if a.fidelity == "planar" and not agent_xml(a.model, "planar").is_file():
            raise ValueError(f"agents[{k}].fidelity: model {a.model!r} has no planar variant (diff drives with "
                             f"assets/{a.model}/{a.model}_planar.xml only)")


def _body_radii(model: mujoco.MjModel, data: mujoco.MjData, base_bodies: np.ndarray,
                agent_of_geom: np.ndarray) -> np.ndarray:
    """Radius of the circle about each agent's pose point enclosing its ``body*`` collision geoms (m).

    Needs ``mj_kinematics``. Boxes use their corners, upright cylinders/capsules their radius, anything
    else its bounding sphere (conservative).
    """
    out = np.zeros(len(base_bodies))
    for g in range(model.ngeom):
        k = agent_of_geom[g]
        if k < 0 or not model.geom(g).name.split("/", 1)[-1].startswith("body"):
            continue
        centre = data.geom_xpos[g, :2] - data.xpos[base_bodies[k], :2]
        rot = data.geom_xmat[g].reshape(3, 3)
        size, kind = model.geom_size[g], int(model.geom_type[g])
        upright = abs(rot[2, 2]) > 1 - 1e-9
        if kind == int(mujoco.mjtGeom.mjGEOM_BOX):
            corners = np.array([[sx * size[0], sy * size[1], sz * size[2]]
                                for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) @ rot.T
            r = float(np.hypot(*(centre + corners[:, :2]).T).max())
        elif kind in (int(mujoco.mjtGeom.mjGEOM_CYLINDER), int(mujoco.mjtGeom.mjGEOM_CAPSULE)) and upright:
            r = float(np.hypot(*centre)) + size[0]
        else:
            r = float(np.hypot(*centre)) + model.geom_rbound[g]
        out[k] = max(out[k], r)
    return out


def _load_agent(model: str, radius: float, margin: float, field: str, fidelity: str = "full") -> mujoco.MjSpec:
    """Load one model's spec, give its body geoms the clearance margin, scale an obstacle to ``radius``."""
    path = agent_xml(model, fidelity)
    if not path.is_file():
        raise ValueError(f"{field}: model file {path} is missing")
    child = mujoco.MjSpec.from_file(str(path))
    scale = radius / SPECS[model].radius
    n_body = 0
    for geom in child.geoms:
        if model == "obstacle" and scale != 1.0:
            # A disc of another radius: scale radial sizes and horizontal offsets, keep heights.
            geom.size[0] *= scale
            if geom.type == mujoco.mjtGeom.mjGEOM_BOX:
                geom.size[1] *= scale
            geom.pos[0] *= scale
            geom.pos[1] *= scale
        if geom.name.startswith("body"):
            # MuJoCo >= 4 sums the two geoms' gaps and reports contacts with margin < dist <= margin + gap as
            # inactive (no force, efc_address = -1): half the clearance margin each gives near-contacts up to it.
            geom.gap = margin / 2
            n_body += 1
    if n_body == 0:
        raise ValueError(f"{field}: model {model!r} has no collision geom named 'body*'")
    return child


_EMPTY_PREFIX = "Attaching a spec with an empty prefix"


@contextlib.contextmanager
def _grouped() -> Iterator[None]:
    """Silence MuJoCo's warning that a group attached with an empty prefix "may prevent the model from being
    saved": the agents' own prefixes keep every name unique, and ``to_xml()`` round trips (tests).

    MuJoCo raises it twice, as a Python warning and through ``mju_user_warning``; other warnings pass on.
    """
    previous = mujoco.get_mju_user_warning()

    def handler(message: str) -> None:
        if _EMPTY_PREFIX not in message:
            if previous is not None:
                previous(message)
            else:
                warnings.warn(f"MuJoCo: {message}", RuntimeWarning, stacklevel=2)

    mujoco.set_mju_user_warning(handler)
    try:
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message=_EMPTY_PREFIX)
            yield
    finally:
        mujoco.set_mju_user_warning(previous)


class World:
    """A compiled MuJoCo world of agents in a convex mission space; see the module docstring.

    The constructor is a door users open directly, so it checks everything once (mission space, the
    ctrl_dt multiple, agent fields, obstacle-only radius, start placement with the body radii only the
    compiled model knows); ``step`` and the state reads trust their inputs.

    Attributes (all fixed after construction):
        model, data: the compiled ``MjModel`` / ``MjData``.
        n, names, models, teams, categories, specs: per-agent facts (lists of length n).
        radii (n,): avoidance radii (spec, or the obstacle's); body_radii (n,): circle about the pose
            point enclosing the body collision geoms (start checks, clearance bound).
        max_speeds (n,), holonomic (n,) bool.
        diff_drive_index (n_dd,), holonomic_index (n_h,): agent indices of each kind.
        planar (n,) bool: planar diff drives (``fidelity = "planar"``).
        wheeled_index (n_w,), planar_index (n_p,): the diff drives with wheel joints / on a planar base.
        wheel_actuators (n_w, 2) [left, right]; base_actuators (n_h, 3) [force_x, force_y, torque_yaw];
        planar_actuators (n_p, 3) likewise; root_qpos/root_qvel (n_w,), base_qpos/base_qvel (n_h, 3),
        planar_qpos/planar_qvel (n_p, 3): addresses of each kind's joints.
        wheel_dofs (n_w, 2): qvel addresses of the wheel joints.
        agent_of_body (nbody,), agent_of_dof (nv,): the agent owning each body / dof, ``NOT_AGENT`` (-1) for none.
        agent_of_geom (ngeom,): agent index, ``NOT_AGENT`` (-1) or ``WALL`` (-2).
        xy_qpos (n, 2) and xy_offset (n, 2): position = ``qpos[xy_qpos] + xy_offset`` (``positions()``);
        yaw_offset (n_h,), planar_yaw_offset (n_p,): a planar base's yaw = its hinge's qpos + the offset;
        root_quat_qpos (n_w, 4): qpos addresses of the wheeled bases' quaternions; dd_wheeled (n_w,),
        dd_planar (n_p,): rows of ``wheel_speeds()`` (aligned with diff_drive_index) of each kind. These are
        the state layout the compiled control period (``covmj.physics.period``) reads too.
        mission_space: the validated ``geometry.ConvexPolygon`` (``vertices`` is a shortcut to its vertices).
        n_substeps: control period / physics step.
        spec: the composed ``mujoco.MjSpec`` (keyframe ``start`` holds the start state).
    """

    def __init__(self, mission_space: object, agents: Sequence[AgentConfig], *, sim_dt: float = 0.002,
                 ctrl_dt: float = 0.05, walls: bool = False, clearance_margin: float = 0.05) -> None:
        self.mission_space: ConvexPolygon = convex_polygon(mission_space, "mission_space")
        self.n_substeps = n_substeps(sim_dt, ctrl_dt)
        self.sim_dt = float(sim_dt)
        self.ctrl_dt = float(ctrl_dt)
        if clearance_margin != 0.0:
            clearance_margin = checks.positive(clearance_margin, "clearance_margin", unit=" m")
        self.clearance_margin = float(clearance_margin)
        if not isinstance(walls, bool):
            raise ValueError(f"walls: expected a bool, got {walls!r}")
        agents = list(agents)
        self.names, self.radii = check_agents(agents)
        _check_planar_files(agents)
        self.n = len(agents)
        self.agents = tuple(agents)
        self.models = [a.model for a in agents]
        self.teams = [a.team for a in agents]
        self.categories = [SPECS[a.model].category for a in agents]
        self.specs: list[ModelSpec] = [SPECS[a.model] for a in agents]
        self.holonomic = np.array([s.holonomic for s in self.specs], dtype=bool)
        self.max_speeds = np.array([s.max_speed for s in self.specs], dtype=float)
        self.planar = np.array([a.fidelity == "planar" for a in agents], dtype=bool)
        self.diff_drive_index = np.flatnonzero(~self.holonomic)
        self.wheeled_index = np.flatnonzero(~self.holonomic & ~self.planar)
        self.planar_index = np.flatnonzero(self.planar)
        self.holonomic_index = np.flatnonzero(self.holonomic)
        # rows of wheel_speeds() (aligned with diff_drive_index) that are wheeled / planar
        self.dd_wheeled = np.searchsorted(self.diff_drive_index, self.wheeled_index)
        self.dd_planar = np.searchsorted(self.diff_drive_index, self.planar_index)
        self.walls = walls

        self.spec = self._compose(agents)
        _size_arena(self.spec, self.n)
        # The start keyframe is compiled now (qpos0) and filled in once the start state is known, in the
        # model and in the spec alike: one compile instead of two (half a second at 1000 robots).
        self._key = self.spec.add_key(name="start")
        with _grouped():
            self.model = self.spec.compile()
        self.data = mujoco.MjData(self.model)
        self._resolve_ids()
        self._set_start_state()
        # The avoidance radius of a model need not enclose its body about the pose point (the Pioneer's
        # footprint is centred behind its axle): start checks and the clearance bound use the enclosing one.
        self.body_radii = _body_radii(self.model, self.data, self.base_bodies, self.agent_of_geom)
        check_placement(agents, self.mission_space.polygon, self.body_radii)

    # ------------------------------------------------------------------ building
    def _compose(self, agents: Sequence[AgentConfig]) -> mujoco.MjSpec:
        spec = mujoco.MjSpec()
        spec.modelname = "covmj_world"
        opt = spec.option
        # Options recommended by the model READMEs (assets/*/scene.xml): elliptic cones and a high
        # impratio stop wheeled robots from crabbing sideways on soft contacts (MuJoCo issue #57).
        opt.timestep = self.sim_dt
        opt.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
        opt.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
        opt.impratio = 10.0
        opt.gravity = [0.0, 0.0, -9.81]
        spec.visual.global_.offwidth = 1280
        spec.visual.global_.offheight = 720
        spec.visual.headlight.ambient = [0.3, 0.3, 0.3]
        spec.visual.headlight.diffuse = [0.5, 0.5, 0.5]
        spec.stat.extent = float(max(np.ptp(self.mission_space.vertices, axis=0).max(), 0.5))
        self.arena = add_arena(spec, self.mission_space.vertices, walls=self.walls, margin=self.clearance_margin)

        # attach() takes time in proportion to the parent's size: attaching agents one by one to the world
        # is quadratic in n (1000 Khepera III: 12.8 s). Groups of about √n agents, attached to the world
        # with an empty prefix, make it O(n √n) and keep every name and id of the flat composition.
        group_size = max(8, math.isqrt(max(len(agents), 1)))
        groups = []
        templates: dict[tuple[str, str, float], mujoco.MjSpec] = {}
        for start in range(0, len(agents), group_size):
            group = spec if len(agents) <= group_size else mujoco.MjSpec()
            for k in range(start, min(start + group_size, len(agents))):
                a = agents[k]
                key = (a.model, a.fidelity, float(self.radii[k]))
                if key not in templates:  # parse each model once: copying a spec is 30x faster than parsing
                    templates[key] = _load_agent(a.model, key[2], self.clearance_margin, f"agents[{k}].model",
                                                 a.fidelity)
                child = templates[key].copy()
                if self.holonomic[k] or self.planar[k]:
                    # No rotation: the slides must stay world-aligned; the start yaw goes into qpos.
                    frame = group.worldbody.add_frame(pos=[a.x, a.y, 0.0])
                else:
                    frame = group.worldbody.add_frame(pos=[a.x, a.y, 0.0], quat=yaw_quat(a.yaw))
                group.attach(child, prefix=f"{self.names[k]}/", frame=frame)
            if group is not spec:
                groups.append(group)
        with _grouped():
            for group in groups:
                spec.attach(group, prefix="", frame=spec.worldbody.add_frame())
        return spec

    def _id(self, obj: mujoco.mjtObj, name: str, k: int) -> int:
        i = mujoco.mj_name2id(self.model, obj, name)
        if i < 0:
            raise ValueError(f"agents[{k}].model: model {self.models[k]!r} lacks {obj.name[6:].lower()} "
                             f"{name.split('/', 1)[1]!r} (see docs/architecture.md)")
        return i

    def _resolve_ids(self) -> None:
        m = self.model
        J, A, B = mujoco.mjtObj.mjOBJ_JOINT, mujoco.mjtObj.mjOBJ_ACTUATOR, mujoco.mjtObj.mjOBJ_BODY
        self.base_bodies = np.array([self._id(B, f"{nm}/base", k) for k, nm in enumerate(self.names)], dtype=int)
        dd, ho = self.wheeled_index, self.holonomic_index
        root = [self._id(J, f"{self.names[k]}/root", k) for k in dd]
        self.root_qpos = np.array(m.jnt_qposadr[root], dtype=int).reshape(-1)
        self.root_qvel = np.array(m.jnt_dofadr[root], dtype=int).reshape(-1)
        wheels = [[self._id(J, f"{self.names[k]}/{side}_wheel", k) for side in ("left", "right")] for k in dd]
        self.wheel_dofs = np.array(m.jnt_dofadr[np.array(wheels, dtype=int)], dtype=int).reshape(-1, 2)
        self.wheel_actuators = np.array(
            [[self._id(A, f"{self.names[k]}/{side}_motor", k) for side in ("left", "right")] for k in dd],
            dtype=int).reshape(-1, 2)
        # Holonomic agents and planar diff drives share the planar base (slides, yaw hinge, three motors).
        self._slide_index = np.flatnonzero(self.holonomic | self.planar)
        sl = self._slide_index
        base = [[self._id(J, f"{self.names[k]}/{j}", k) for j in ("slide_x", "slide_y", "yaw")] for k in sl]
        base = np.array(base, dtype=int).reshape(-1, 3)
        self._base_joints = base
        slide_qpos = np.array(m.jnt_qposadr[base], dtype=int).reshape(-1, 3)
        slide_qvel = np.array(m.jnt_dofadr[base], dtype=int).reshape(-1, 3)
        slide_act = np.array(
            [[self._id(A, f"{self.names[k]}/{a}", k) for a in ("force_x", "force_y", "torque_yaw")] for k in sl],
            dtype=int).reshape(-1, 3)
        self._slide_holo = np.searchsorted(sl, ho)  # rows of the slide arrays that are holonomic / planar
        self._slide_planar = np.searchsorted(sl, self.planar_index)
        self.base_qpos, self.base_qvel, self.base_actuators = (a[self._slide_holo] for a in
                                                               (slide_qpos, slide_qvel, slide_act))
        self.planar_qpos, self.planar_qvel, self.planar_actuators = (a[self._slide_planar] for a in
                                                                     (slide_qpos, slide_qvel, slide_act))
        self._slide_qpos = slide_qpos

        # geom and dof -> agent through the root body of their body (agents hang directly off the world).
        self.agent_of_body = np.full(m.nbody, NOT_AGENT, dtype=int)
        self.agent_of_body[self.base_bodies] = np.arange(self.n)
        self.agent_of_body = self.agent_of_body[m.body_rootid]
        self.agent_of_geom = self.agent_of_body[m.geom_bodyid]
        self.agent_of_dof = self.agent_of_body[m.dof_bodyid]
        self.wall_geoms = np.array([mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, g)
                                    for g in self.arena.wall_geoms], dtype=int)
        self.agent_of_geom[self.wall_geoms] = WALL

    def _set_start_state(self) -> None:
        """Compute the start qpos, the holonomic slide offsets, and check the holonomic joint axes."""
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        mujoco.mj_kinematics(m, d)
        sl = self._slide_index
        # Pose of a planar base = base position at zero slides + slide values; yaw = yaw0 + hinge.
        slide_offset = d.xpos[self.base_bodies[sl], :2].copy()
        slide_yaw_offset = yaw_from_quat(d.xquat[self.base_bodies[sl]])
        self._base_offset, self.yaw_offset = slide_offset[self._slide_holo], slide_yaw_offset[self._slide_holo]
        self.planar_yaw_offset = slide_yaw_offset[self._slide_planar]
        self._root_z = d.qpos[self.root_qpos + 2].copy()
        qpos = m.qpos0.copy()
        for j, k in enumerate(sl):
            qpos[self._slide_qpos[j, 2]] = self.agents[k].yaw - slide_yaw_offset[j]
        # Slides must stay world-aligned whatever the yaw (slides before the hinge in the body).
        d.qpos[:] = qpos
        d.qpos[self._slide_qpos[:, 2]] += 1.0
        mujoco.mj_kinematics(m, d)
        for j, k in enumerate(sl):
            jx, jy, jz = d.xaxis[self._base_joints[j]]
            if not (np.allclose(jx, [1, 0, 0], atol=1e-9) and np.allclose(jy, [0, 1, 0], atol=1e-9)
                    and np.allclose(jz, [0, 0, 1], atol=1e-9)):
                raise ValueError(f"agents[{k}].model: {self.models[k]!r} slide_x/slide_y/yaw are not world "
                                 "x/y/z axes (slides must precede the yaw hinge)")
        self._qpos_start = qpos
        # Index arrays of the planar state, so poses()/positions()/velocities() are a few fancy reads.
        self.xy_qpos = np.zeros((self.n, 2), dtype=int)
        self.xy_qpos[self.wheeled_index] = self.root_qpos[:, None] + np.arange(2)
        self.xy_qpos[sl] = self._slide_qpos[:, :2]
        self.xy_offset = np.zeros((self.n, 2))
        self.xy_offset[sl] = slide_offset
        self._slide_offset = slide_offset
        self.root_quat_qpos = self.root_qpos[:, None] + np.arange(3, 7)
        self._root_qvel6 = self.root_qvel[:, None] + np.arange(6)
        # The start keyframe, so that model, to_xml() and the viewer all know the start state.
        self._start_key = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_KEY, "start")
        self.model.key_qpos[self._start_key] = qpos
        self._key.qpos = qpos
        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Restore the start state (time 0)."""
        mujoco.mj_resetDataKeyframe(self.model, self.data, self._start_key)
        mujoco.mj_forward(self.model, self.data)

    @property
    def time(self) -> float:
        """Simulation time (s)."""
        return float(self.data.time)

    @property
    def nu(self) -> int:
        """Number of actuators (length of ``ctrl``)."""
        return int(self.model.nu)

    def step(self, ctrl: np.ndarray | None = None) -> None:
        """Advance one physics step (``sim_dt``) with ``data.ctrl[:] = ctrl`` (``None``: keep the last)."""
        if ctrl is not None:
            self.data.ctrl[:] = ctrl
        mujoco.mj_step(self.model, self.data)

    def substeps(self, before: Callable[[], None], after: Callable[[], None]) -> None:
        """Advance one control period: ``n_substeps`` times ``before()``, ``mj_step``, ``after()``.

        ``before`` writes ``data.ctrl`` (``Tracker.apply``), ``after`` reads the step's contacts
        (``CollisionCounter.update``); the loop holds no other Python work.
        """
        model, data, step = self.model, self.data, mujoco.mj_step
        for _ in range(self.n_substeps):
            before()
            step(model, data)
            after()

    def positions(self) -> np.ndarray:
        """Return the planar positions ``(n, 2)`` (m); cheaper than ``poses()[:, :2]``."""
        return self.data.qpos[self.xy_qpos] + self.xy_offset

    def poses(self) -> np.ndarray:
        """Return the planar poses ``(n, 3)``: x (m), y (m), yaw (rad, in (-pi, pi])."""
        qpos = self.data.qpos
        out = np.empty((self.n, 3))
        out[:, :2] = qpos[self.xy_qpos] + self.xy_offset
        if len(self.root_qpos):
            out[self.wheeled_index, 2] = yaw_from_quat(qpos[self.root_quat_qpos])
        if len(self.base_qpos):
            out[self.holonomic_index, 2] = self.holonomic_yaws()
        if len(self.planar_qpos):
            yaw = qpos[self.planar_qpos[:, 2]] + self.planar_yaw_offset
            out[self.planar_index, 2] = np.arctan2(np.sin(yaw), np.cos(yaw))
        return out

    def holonomic_yaws(self) -> np.ndarray:
        """Return the yaw (rad, in (-pi, pi]) of the holonomic agents ``(n_h,)``, as ``poses()`` has it."""
        yaw = self.data.qpos[self.base_qpos[:, 2]] + self.yaw_offset
        return np.arctan2(np.sin(yaw), np.cos(yaw))  # not wrap_angle: its rounding differs in the last bit

    def velocities(self) -> np.ndarray:
        """Return world-frame planar velocities ``(n, 3)``: vx (m/s), vy (m/s), yaw rate ω (rad/s)."""
        out = np.empty((self.n, 3))
        if len(self.root_qpos):
            v = self.data.qvel[self._root_qvel6]
            w, x, y, z = self.data.qpos[self.root_quat_qpos].T
            # Free joint: linear velocity in world frame, angular in body frame; world ω_z = (R ω)_z.
            r20, r21, r22 = 2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)
            out[self.wheeled_index, 0:2] = v[:, 0:2]
            out[self.wheeled_index, 2] = r20 * v[:, 3] + r21 * v[:, 4] + r22 * v[:, 5]
        if len(self.base_qvel):
            out[self.holonomic_index] = self.data.qvel[self.base_qvel]
        if len(self.planar_qvel):
            out[self.planar_index] = self.data.qvel[self.planar_qvel]
        return out

    def wheel_speeds(self) -> np.ndarray:
        """Return wheel speeds ``(n_dd, 2)`` [left, right] (rad/s; positive drives forward) of the diff drives.

        Wheeled models: the wheel joints' speeds. Planar variants: the speeds of wheels rolling without slip,
        (v_forward ∓ ω L/2) / r.
        """
        if not len(self.planar_index):
            return self.data.qvel[self.wheel_dofs]
        out = np.empty((len(self.diff_drive_index), 2))
        out[self.dd_wheeled] = self.data.qvel[self.wheel_dofs]
        vel = self.data.qvel[self.planar_qvel]
        yaw = self.data.qpos[self.planar_qpos[:, 2]] + self.planar_yaw_offset
        forward = np.cos(yaw) * vel[:, 0] + np.sin(yaw) * vel[:, 1]
        r = np.array([self.specs[k].wheel_radius for k in self.planar_index])
        half = np.array([self.specs[k].axle_track / 2 for k in self.planar_index]) * vel[:, 2]
        out[self.dd_planar] = np.stack([(forward - half) / r, (forward + half) / r], axis=1)
        return out

    def _agent(self, i: int) -> int:
        if not isinstance(i, (int, np.integer)) or not 0 <= i < self.n:
            raise ValueError(f"i: expected an agent index in [0, {self.n}), got {i!r}")
        return int(i)

    def set_pose(self, i: int, x: float, y: float, yaw: float = 0.0) -> None:
        """Teleport agent ``i`` to ``(x, y, yaw)`` (m, m, rad), anywhere (also outside the mission space).

        Velocities are kept; ``mj_forward`` is run so positions, contacts and rendering are current.
        """
        i = self._agent(i)
        for field, value in (("x", x), ("y", y), ("yaw", yaw)):
            if not math.isfinite(value):
                raise ValueError(f"{field}: expected a finite number, got {value!r}")
        qpos = self.data.qpos
        if self.holonomic[i] or self.planar[i]:
            j = int(np.searchsorted(self._slide_index, i))
            adr = self._slide_qpos[j]
            qpos[adr[0]] = x - self._slide_offset[j, 0]
            qpos[adr[1]] = y - self._slide_offset[j, 1]
            qpos[adr[2]] = yaw - self._yaw_offset_of(i)
        else:
            j = int(np.searchsorted(self.wheeled_index, i))
            adr = self.root_qpos[j]
            qpos[adr:adr + 3] = [x, y, self._root_z[j]]
            qpos[adr + 3:adr + 7] = yaw_quat(yaw)
        mujoco.mj_forward(self.model, self.data)

    def set_velocity(self, i: int, vx: float, vy: float, omega: float = 0.0) -> None:
        """Set agent ``i``'s world-frame velocity (m/s, m/s, rad/s).

        Diff drives also get the rolling wheel speeds of the forward component (the sideways component
        is left to friction). ``mj_forward`` is run.
        """
        i = self._agent(i)
        for field, value in (("vx", vx), ("vy", vy), ("omega", omega)):
            if not math.isfinite(value):
                raise ValueError(f"{field}: expected a finite number, got {value!r}")
        qvel = self.data.qvel
        if self.holonomic[i]:
            j = int(np.searchsorted(self.holonomic_index, i))
            qvel[self.base_qvel[j]] = [vx, vy, omega]
        elif self.planar[i]:  # no wheels to spin; the lateral grip cancels the sideways part at the next step
            j = int(np.searchsorted(self.planar_index, i))
            qvel[self.planar_qvel[j]] = [vx, vy, omega]
        else:
            j = int(np.searchsorted(self.wheeled_index, i))
            adr = self.root_qvel[j]
            yaw = self.poses()[i, 2]
            qvel[adr:adr + 6] = [vx, vy, 0.0, 0.0, 0.0, omega]  # ω about body z (upright robot)
            s = self.specs[i]
            forward = vx * math.cos(yaw) + vy * math.sin(yaw)
            half = omega * s.axle_track / 2
            qvel[self.wheel_dofs[j]] = [(forward - half) / s.wheel_radius, (forward + half) / s.wheel_radius]
        mujoco.mj_forward(self.model, self.data)

    def _yaw_offset_of(self, i: int) -> float:
        if self.holonomic[i]:
            return float(self.yaw_offset[int(np.searchsorted(self.holonomic_index, i))])
        return float(self.planar_yaw_offset[int(np.searchsorted(self.planar_index, i))])

    def to_xml(self) -> str:
        """Return the composed world as MJCF text (``python -m mujoco.viewer`` loads it; keyframe ``start``)."""
        with _grouped():
            return self.spec.to_xml()
