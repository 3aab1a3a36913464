"""covmj.physics.world on real MuJoCo: composition, ids, planar state, teleporting, options, errors, determinism."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
from shapely.geometry import Polygon

from covmj.specs import SPECS
from covmj.physics.world import NOT_AGENT, WALL, AgentConfig, World, n_substeps

SQUARE = [[-3.0, -3.0], [3.0, -3.0], [3.0, 3.0], [-3.0, 3.0]]
MODELS = sorted(SPECS)
DIFF_DRIVES = [m for m in MODELS if not SPECS[m].holonomic]
HOLONOMIC = [m for m in MODELS if SPECS[m].holonomic]


def one_of_each(yaw: float = 0.3) -> World:
    agents = [AgentConfig(m, -2.4 + 0.8 * i, 0.5 * (-1) ** i, yaw + 0.2 * i) for i, m in enumerate(MODELS)]
    return World(SQUARE, agents, walls=True)


def reference_poses(world: World) -> np.ndarray:
    """Planar poses from MuJoCo's own body frames (mj_kinematics), independent of world.poses()."""
    mujoco.mj_kinematics(world.model, world.data)
    out = []
    for b in world.base_bodies:
        xmat = world.data.xmat[b].reshape(3, 3)
        out.append([*world.data.xpos[b, :2], math.atan2(xmat[1, 0], xmat[0, 0])])
    return np.array(out)


def reference_velocities(world: World) -> np.ndarray:
    """World-frame (vx, vy, ω_z) of each base body from mj_objectVelocity."""
    mujoco.mj_forward(world.model, world.data)
    out, res = [], np.zeros(6)
    for b in world.base_bodies:
        mujoco.mj_objectVelocity(world.model, world.data, mujoco.mjtObj.mjOBJ_XBODY, b, res, 0)
        out.append([res[3], res[4], res[2]])
    return np.array(out)


def test_composes_every_model_with_prefixed_names_and_id_arrays():
    w = one_of_each()
    assert w.n == len(MODELS)
    assert w.names == [f"{m}_0" for m in MODELS]
    m = w.model
    # Every geom named "<agent>/..." maps to that agent; walls to WALL; the rest to NOT_AGENT.
    for g in range(m.ngeom):
        name = m.geom(g).name
        prefix = name.split("/", 1)[0]
        if prefix in w.names:
            assert w.agent_of_geom[g] == w.names.index(prefix), name
        elif name.startswith("wall_") and not name.startswith("wall_visual"):
            assert w.agent_of_geom[g] == WALL
        else:
            assert w.agent_of_geom[g] == NOT_AGENT, name
    assert (w.agent_of_geom == WALL).sum() == 4
    for j, k in enumerate(w.diff_drive_index):
        for side, act, dof in zip(("left", "right"), w.wheel_actuators[j], w.wheel_dofs[j]):
            assert m.actuator(act).name == f"{w.names[k]}/{side}_motor"
            assert m.jnt_dofadr[m.joint(f"{w.names[k]}/{side}_wheel").id] == dof
    for j, k in enumerate(w.holonomic_index):
        names = [m.actuator(a).name for a in w.base_actuators[j]]
        assert names == [f"{w.names[k]}/{a}" for a in ("force_x", "force_y", "torque_yaw")]
    assert list(w.holonomic) == [SPECS[mm].holonomic for mm in MODELS]
    assert w.categories == ["human" if mm == "human" else "obstacle" if mm == "obstacle" else "robot"
                            for mm in MODELS]
    assert w.nu == 2 * len(DIFF_DRIVES) + 3 * len(HOLONOMIC)


def test_global_options_camera_and_framebuffer():
    w = World(SQUARE, [AgentConfig("khepera3", 0.0, 0.0)], sim_dt=0.001, ctrl_dt=0.02)
    opt = w.model.opt
    assert opt.timestep == 0.001 and w.n_substeps == 20
    assert opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    assert opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
    assert opt.impratio == pytest.approx(10.0)
    assert np.allclose(opt.gravity, [0, 0, -9.81])
    assert (w.model.vis.global_.offwidth, w.model.vis.global_.offheight) == (1280, 720)
    # The top camera looks straight down and every vertex falls inside its 16:9 field of view.
    cam = w.model.camera("top")
    mujoco.mj_forward(w.model, w.data)
    pos, xmat = w.data.cam_xpos[cam.id], w.data.cam_xmat[cam.id].reshape(3, 3)
    assert np.allclose(xmat[:, 2], [0, 0, 1])  # camera looks along -z
    tan_half = math.tan(math.radians(cam.fovy[0]) / 2)
    for v in np.array(SQUARE):
        assert abs(v[1] - pos[1]) <= pos[2] * tan_half
        assert abs(v[0] - pos[0]) <= pos[2] * tan_half * 16 / 9
    assert w.model.nlight >= 1


def test_start_poses_and_poses_match_mujoco_body_frames_while_moving():
    w = one_of_each(yaw=0.4)
    expected = np.array([[a.x, a.y, a.yaw] for a in w.agents])
    assert np.allclose(w.poses(), expected, atol=1e-12)
    assert np.allclose(reference_poses(w), expected, atol=1e-12)
    rng = np.random.default_rng(1)
    lo, hi = w.model.actuator_ctrlrange.T
    ctrl = rng.uniform(0.3 * lo, 0.3 * hi)
    for _ in range(400):
        w.step(ctrl)
    poses = w.poses()
    assert np.ptp(poses[:, :2] - expected[:, :2]) > 1e-3  # they did move
    assert np.allclose(poses, reference_poses(w), atol=1e-9)
    assert np.allclose(w.velocities(), reference_velocities(w), atol=1e-9)
    assert w.time == pytest.approx(400 * w.sim_dt)
    assert not any(w.data.warning[i].number for i in range(len(w.data.warning)))  # menagerie's check


@pytest.mark.parametrize("model", DIFF_DRIVES)
def test_equal_positive_wheel_torques_drive_forward_along_the_heading(model):
    yaw = 0.7
    w = World(SQUARE, [AgentConfig(model, 0.0, 0.0, yaw)])
    for _ in range(250):
        w.step(np.full(2, 0.3 * SPECS[model].max_torque))
    x, y, heading = w.poses()[0]
    travelled = np.hypot(x, y)
    assert travelled > 0.01
    assert math.atan2(y, x) == pytest.approx(yaw, abs=0.02)  # no crabbing
    assert heading == pytest.approx(yaw, abs=0.02)
    assert np.all(w.wheel_speeds()[0] > 0)
    v = w.velocities()[0]
    # Rolling: forward speed = wheel radius x mean wheel speed (within 5 %, tyre slip/compliance).
    forward = v[0] * math.cos(yaw) + v[1] * math.sin(yaw)
    assert forward == pytest.approx(SPECS[model].wheel_radius * w.wheel_speeds()[0].mean(), rel=0.05)


@pytest.mark.parametrize("model", HOLONOMIC)
def test_holonomic_forces_act_along_world_axes_whatever_the_yaw(model):
    w = World(SQUARE, [AgentConfig(model, 0.0, 0.0, 1.2, radius=None)])
    fmax = SPECS[model].max_force
    for _ in range(100):
        w.step([0.0, 0.2 * fmax, 0.0])
    x, y, yaw = w.poses()[0]
    assert y > 1e-3 and abs(x) < 1e-9
    assert yaw == pytest.approx(1.2)
    assert w.velocities()[0, 1] > 0


def test_set_pose_and_set_velocity_teleport_every_kind():
    w = one_of_each()
    rng = np.random.default_rng(3)
    for i in range(w.n):
        x, y, yaw = rng.uniform(-2, 2), rng.uniform(-2, 2), rng.uniform(-3, 3)
        w.set_pose(i, x + 10.0, y, yaw)  # outside the mission space is allowed (parking)
        assert np.allclose(w.poses()[i], [x + 10.0, y, yaw])
        assert np.allclose(reference_poses(w)[i], [x + 10.0, y, yaw])
        w.set_velocity(i, 0.1, -0.05, 0.2)
        assert np.allclose(w.velocities()[i], [0.1, -0.05, 0.2])
        assert np.allclose(reference_velocities(w)[i], [0.1, -0.05, 0.2])
    dd = w.diff_drive_index[0]
    w.set_pose(dd, 0.0, -2.0, 0.0)
    w.set_velocity(dd, 0.1, 0.0, 0.0)
    assert np.allclose(w.wheel_speeds()[0], 0.1 / SPECS[w.models[dd]].wheel_radius)


def test_obstacle_radius_scales_the_disc():
    w = World(SQUARE, [AgentConfig("obstacle", 0.0, 0.0, radius=0.2), AgentConfig("obstacle", 1.0, 0.0)])
    assert w.radii.tolist() == [0.2, SPECS["obstacle"].radius]
    assert w.model.geom("obstacle_0/body").size[0] == pytest.approx(0.2)
    assert w.model.geom("obstacle_1/body").size[0] == pytest.approx(SPECS["obstacle"].radius)
    assert w.body_radii == pytest.approx(w.radii)


@pytest.mark.parametrize("model", MODELS)
def test_body_radii_enclose_the_collision_geoms_and_the_spec_radius_does_too(model):
    w = World(SQUARE, [AgentConfig(model, 0.5, -0.2, 0.9)])
    mujoco.mj_forward(w.model, w.data)
    group = np.array([0, 0, 0, 1, 0, 0], dtype=np.uint8)  # collision geoms only
    geomid = np.zeros(1, dtype=np.int32)
    farthest = 0.0
    # Independent reference: rays from 5 m out towards the pose point, at several heights.
    for angle in np.linspace(0, 2 * np.pi, 72, endpoint=False):
        direction = np.array([math.cos(angle), math.sin(angle), 0.0])
        for z in (0.01, 0.03, 0.06, 0.15):
            start = np.array([0.5, -0.2, z]) + 5.0 * direction
            dist = mujoco.mj_ray(w.model, w.data, start, -direction, group, 0, -1, geomid)
            # Only body* geoms count (sphere tyres may stick out sideways; they touch the floor only).
            if dist >= 0 and w.model.geom(geomid[0]).name.startswith(f"{w.names[0]}/body"):
                farthest = max(farthest, 5.0 - dist)
    assert farthest > 0.5 * w.body_radii[0]  # the rays did hit the body
    assert farthest <= w.body_radii[0] + 1e-9
    assert w.body_radii[0] <= SPECS[model].radius + 1e-4  # the spec's avoidance radius encloses the body


def test_to_xml_loads_as_the_same_model(tmp_path):
    w = one_of_each()
    path = tmp_path / "world.xml"
    path.write_text(w.to_xml())
    m = mujoco.MjModel.from_xml_path(str(path))
    a = w.model
    assert (m.nbody, m.ngeom, m.nu, m.nq, m.njnt) == (a.nbody, a.ngeom, a.nu, a.nq, a.njnt)
    # MJCF text rounds to 6 significant digits: same model up to that.
    for field in ("body_pos", "body_quat", "body_mass", "geom_size", "geom_pos", "geom_gap", "geom_margin",
                  "geom_friction", "geom_contype", "geom_conaffinity", "jnt_type", "dof_damping",
                  "actuator_ctrlrange", "actuator_gear"):
        assert np.allclose(getattr(m, field), getattr(a, field), atol=1e-6), field
    assert [m.geom(g).name for g in range(m.ngeom)] == [a.geom(g).name for g in range(a.ngeom)]
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.key("start").id)
    assert np.allclose(d.qpos, w.data.qpos, atol=1e-6)
    for _ in range(50):  # settling on the floor, no torques: the same motion
        mujoco.mj_step(m, d)
        w.step()
    assert np.allclose(d.qpos, w.data.qpos, atol=1e-5)
    assert not any(d.warning[i].number for i in range(len(d.warning)))


def test_same_torques_same_trajectory_bit_for_bit_and_reset_restores_the_start():
    def run(world: World, seed: int) -> np.ndarray:
        rng = np.random.default_rng(seed)
        lo, hi = world.model.actuator_ctrlrange.T
        for _ in range(300):
            world.step(rng.uniform(lo, hi))
        return world.data.qpos.copy()

    a, b = one_of_each(), one_of_each()
    qa = run(a, 0)
    assert np.array_equal(qa, run(b, 0))
    a.reset()
    assert a.time == 0.0
    assert np.array_equal(qa, run(a, 0))
    a.reset()
    assert not np.array_equal(qa, run(a, 5))  # other random torques, another path: the test can fail


def test_n_substeps_checks_the_ratio():
    assert n_substeps(0.002, 0.05) == 25
    assert n_substeps(0.001, 0.1) == 100  # 0.1 / 0.001 = 100.00000000000001
    with pytest.raises(ValueError, match="ctrl_dt"):
        n_substeps(0.002, 0.051)
    with pytest.raises(ValueError, match="ctrl_dt"):
        n_substeps(0.002, 0.001)


def test_empty_world_and_shapely_and_triangle_mission_spaces():
    w = World(Polygon([(0, 0), (4, 0), (0, 3)]), [], walls=True)
    assert w.poses().shape == (0, 3) and w.velocities().shape == (0, 3) and w.wheel_speeds().shape == (0, 2)
    assert (w.agent_of_geom == WALL).sum() == 3
    w.step()
    # clockwise input, a repeated closing vertex and a collinear vertex are normalised away
    w2 = World([[0, 0], [0, 3], [4, 0], [2, 0], [0, 0]], [AgentConfig("epuck", 1.0, 0.5)], walls=True)
    assert (w2.agent_of_geom == WALL).sum() == 3
    assert Polygon(w2.mission_space.vertices).exterior.is_ccw


K = AgentConfig("khepera3", 0.0, 0.0)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"mission_space": [[0, 0], [1, 0]]}, "mission_space"),
        ({"mission_space": [[0, 0], [1, 1], [1, 0], [0, 1]]}, "mission_space"),  # bow tie
        ({"mission_space": [[0, 0], [1, 0], [2, 0]]}, "mission_space"),  # zero area
        ({"mission_space": [[0, 0], [1, np.nan], [0, 1]]}, "mission_space"),
        ({"mission_space": [[0, 0], [2, 0], [1, 0.5], [2, 2], [0, 2]]}, "mission_space"),  # non-convex
        ({"mission_space": "square"}, "mission_space"),
        ({"sim_dt": 0.0}, "sim_dt"),
        ({"sim_dt": -0.001}, "sim_dt"),
        ({"ctrl_dt": 0.0507}, "ctrl_dt"),
        ({"agents": [AgentConfig("roomba", 0, 0)]}, r"agents\[0\]\.model"),
        ({"agents": [K, AgentConfig("khepera3", 0.5, 0.5), AgentConfig("khepera3", 5, 0)]}, r"agents\[2\]"),
        ({"agents": [K, AgentConfig("khepera3", 0.1, 0.0)]}, r"agents\[1\]"),  # overlap
        ({"agents": [K, AgentConfig("obstacle", 1, 1, radius=-0.1)]}, r"agents\[1\]\.radius"),
        ({"agents": [AgentConfig("khepera3", 0, 0, radius=0.1)]}, r"agents\[0\]\.radius"),
        ({"agents": [K, AgentConfig("epuck", 1, 1, name="khepera3_0")]}, r"agents\[1\]\.name"),
        ({"agents": [AgentConfig("epuck", 1, 1, name="a/b")]}, r"agents\[0\]\.name"),
        ({"agents": [AgentConfig("epuck", float("nan"), 1)]}, r"agents\[0\]\.x"),
        ({"agents": [("khepera3", 0, 0)]}, r"agents\[0\]"),
        ({"clearance_margin": -0.1}, "clearance_margin"),
    ],
)
def test_bad_inputs_raise_one_line_errors_naming_the_field(kwargs, field):
    args = {"mission_space": [[-1, -1], [1, -1], [1, 1], [-1, 1]], "agents": [K], **kwargs}
    with pytest.raises(ValueError, match=f"^{field}: ") as info:
        World(args.pop("mission_space"), args.pop("agents"), **args)
    assert "\n" not in str(info.value)


def test_parked_agents_may_start_outside_and_set_pose_checks_its_index():
    w = World(SQUARE, [K, AgentConfig("obstacle", 10.0, 0.0, parked=True)])
    assert w.poses()[1, 0] == 10.0
    with pytest.raises(ValueError, match=r"^i: expected an agent index in \[0, 2\), got 2$"):
        w.set_pose(2, 0, 0)
    with pytest.raises(ValueError, match="^yaw: expected a finite number, got inf$"):
        w.set_pose(0, 0, 0, float("inf"))


def test_positions_are_the_pose_positions():
    w = one_of_each()
    for _ in range(50):
        w.step(0.2 * w.model.actuator_ctrlrange[:, 1])
    assert np.array_equal(w.positions(), w.poses()[:, :2])


def test_mission_space_is_one_validated_polygon_and_categories_come_from_the_spec_table():
    from covmj.geometry import ConvexPolygon
    from covmj.specs import CATEGORIES

    w = one_of_each()
    assert isinstance(w.mission_space, ConvexPolygon)
    assert Polygon(w.mission_space.vertices).equals(Polygon(SQUARE))
    assert w.categories == [SPECS[m].category for m in w.models]
    assert {m: s.category for m, s in SPECS.items() if s.category != "robot"} == {"human": "human",
                                                                                 "obstacle": "obstacle"}
    assert set(s.category for s in SPECS.values()) <= set(CATEGORIES)
    assert not hasattr(w, "rng") and not hasattr(w, "camera_top") and not hasattr(w, "polygon")
