"""The MJCF models in ``assets/``: files, names, bitmasks, agreement with the spec table, physics.

Every check compiles the real files with MuJoCo and steps real physics (no mocks). The contracts are
the ones of ``docs/architecture.md`` (names, contact bitmasks) and ``covmj/specs.py`` (numbers).
"""

from __future__ import annotations

import itertools

import mujoco
import numpy as np
import pytest

from covmj.paths import assets_dir, model_xml, scene_xml
from covmj.specs import SPECS, ModelSpec, spec

MODELS = sorted(SPECS)
DIFF_DRIVES = [name for name in MODELS if not SPECS[name].holonomic]
HOLONOMIC = [name for name in MODELS if SPECS[name].holonomic]

REL = 0.01  # the spec table and the MJCF agree within 1 %


# ---------------------------------------------------------------------------------------------- helpers

def _load(path) -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_path(str(path))


def _body_geoms(model: mujoco.MjModel) -> list[int]:
    """Ids of the body collision geoms: named ``body*`` by the contract."""
    return [g for g in range(model.ngeom) if model.geom(g).name.startswith("body")]


def _geoms_named(model: mujoco.MjModel, suffix: str) -> list[int]:
    return [g for g in range(model.ngeom) if model.geom(g).name.endswith(suffix)]


def _can_collide(model_a: mujoco.MjModel, ga: int, model_b: mujoco.MjModel, gb: int) -> bool:
    """MuJoCo's bitmask rule: (contype_a & conaffinity_b) or (contype_b & conaffinity_a)."""
    return bool((model_a.geom_contype[ga] & model_b.geom_conaffinity[gb])
                or (model_b.geom_contype[gb] & model_a.geom_conaffinity[ga]))


def _xy_extent(model: mujoco.MjModel, g: int) -> float:
    """Farthest xy distance from the base origin of geom ``g`` (a geom of the top-level body)."""
    pos = model.geom_pos[g]
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, model.geom_quat[g])
    rot = rot.reshape(3, 3)
    size = model.geom_size[g]
    kind = mujoco.mjtGeom(int(model.geom_type[g]))
    if kind == mujoco.mjtGeom.mjGEOM_BOX:
        corners = np.array(list(itertools.product(*[(-s, s) for s in size])))
        return float(np.max(np.linalg.norm((corners @ rot.T + pos)[:, :2], axis=1)))
    if kind in (mujoco.mjtGeom.mjGEOM_CYLINDER, mujoco.mjtGeom.mjGEOM_CAPSULE):
        # vertical ones only: a tilted one would need the full hull, and no model has one
        assert np.allclose(rot[:, 2], [0, 0, 1]), f"geom {model.geom(g).name} is not vertical"
        return float(np.linalg.norm(pos[:2]) + size[0])
    if kind == mujoco.mjtGeom.mjGEOM_SPHERE:
        return float(np.linalg.norm(pos[:2]) + size[0])
    raise AssertionError(f"geom type {kind} of {model.geom(g).name} not handled")


def _z_range_above_floor(model: mujoco.MjModel, geoms: list[int]) -> tuple[float, float]:
    """Lowest and highest z of ``geoms`` above the floor with the model at rest (qpos0)."""
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    lo, hi = np.inf, -np.inf
    for g in geoms:
        z, size, kind = data.geom_xpos[g][2], model.geom_size[g], mujoco.mjtGeom(int(model.geom_type[g]))
        if kind == mujoco.mjtGeom.mjGEOM_BOX or kind == mujoco.mjtGeom.mjGEOM_CYLINDER:
            half = size[2] if kind == mujoco.mjtGeom.mjGEOM_BOX else size[1]
        elif kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
            half = size[1] + size[0]
        else:
            half = size[0]
        lo, hi = min(lo, z - half), max(hi, z + half)
    return lo, hi


def _yaw(quat: np.ndarray) -> float:
    w, x, y, z = quat
    return float(np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)))


def _assert_no_warnings(data: mujoco.MjData, what: str) -> None:
    for i, warning in enumerate(data.warning):
        assert warning.number == 0, f"{what}: MuJoCo warning {mujoco.mjtWarning(i).name} ({warning.number}x)"


# ---------------------------------------------------------------------------------------------- files

def test_every_model_folder_has_its_three_files_and_a_spec_row():
    folders = sorted(p.name for p in assets_dir().iterdir() if p.is_dir())
    assert folders == MODELS
    for name in MODELS:
        for path in (model_xml(name), scene_xml(name), assets_dir() / name / "README.md"):
            assert path.is_file() and path.stat().st_size > 200, f"{path} missing or empty"


@pytest.mark.parametrize("name", MODELS)
def test_model_compiles_standalone_and_scene_includes_it(name):
    alone = _load(model_xml(name))
    scene = _load(scene_xml(name))
    assert alone.nbody == scene.nbody and alone.nu == scene.nu
    assert scene.geom("floor").id >= 0
    # the world's options, which the models are tuned for, are the scene's
    assert scene.opt.timestep == pytest.approx(0.002)
    assert scene.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
    assert scene.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST


def test_spec_rejects_unknown_model():
    with pytest.raises(ValueError, match="unknown model 'khepera4'"):
        spec("khepera4")


# ---------------------------------------------------------------------------------------------- names

@pytest.mark.parametrize("name", MODELS)
def test_everything_is_named(name):
    model = _load(model_xml(name))
    kinds = [(mujoco.mjtObj.mjOBJ_BODY, model.nbody, 1), (mujoco.mjtObj.mjOBJ_JOINT, model.njnt, 0),
             (mujoco.mjtObj.mjOBJ_GEOM, model.ngeom, 0), (mujoco.mjtObj.mjOBJ_ACTUATOR, model.nu, 0)]
    for obj, count, first in kinds:
        for i in range(first, count):  # body 0 is the world
            assert mujoco.mj_id2name(model, obj, i), f"{name}: unnamed {obj.name} {i}"


@pytest.mark.parametrize("name", MODELS)
def test_naming_contract(name):
    model = _load(model_xml(name))
    top = [b for b in range(1, model.nbody) if model.body_parentid[b] == 0]
    assert [model.body(b).name for b in top] == ["base"]
    base = model.body("base").id
    assert _body_geoms(model), "no body* collision geom"
    assert all(model.geom_bodyid[g] == base for g in _body_geoms(model))
    J = mujoco.mjtJoint
    if SPECS[name].holonomic:
        expected = {"slide_x": (J.mjJNT_SLIDE, [1, 0, 0]), "slide_y": (J.mjJNT_SLIDE, [0, 1, 0]),
                    "yaw": (J.mjJNT_HINGE, [0, 0, 1])}
        # slides first: their axes stay the world's x / y whatever the yaw
        assert [model.joint(j).name for j in range(model.njnt)] == list(expected)
        actuators = {"force_x": "slide_x", "force_y": "slide_y", "torque_yaw": "yaw"}
    else:
        expected = {"root": (J.mjJNT_FREE, None), "left_wheel": (J.mjJNT_HINGE, [0, 1, 0]),
                    "right_wheel": (J.mjJNT_HINGE, [0, 1, 0])}
        actuators = {"left_motor": "left_wheel", "right_motor": "right_wheel"}
        assert model.joint("root").bodyid[0] == base
    assert sorted(model.joint(j).name for j in range(model.njnt)) == sorted(expected)
    for joint, (kind, axis) in expected.items():
        assert model.joint(joint).type[0] == kind
        if axis is not None:
            np.testing.assert_allclose(model.joint(joint).axis, axis)
    assert sorted(model.actuator(a).name for a in range(model.nu)) == sorted(actuators)
    for actuator, joint in actuators.items():
        act = model.actuator(actuator)
        assert act.trnid[0] == model.joint(joint).id
        assert act.trntype[0] == mujoco.mjtTrn.mjTRN_JOINT
        # a plain `motor`: force = gear * ctrl, gear 1, no bias
        assert act.gaintype[0] == mujoco.mjtGain.mjGAIN_FIXED and act.gainprm[0] == 1.0
        assert act.biastype[0] == mujoco.mjtBias.mjBIAS_NONE
        assert act.gear[0] == 1.0
        assert act.ctrllimited[0] and act.forcelimited[0]


# ---------------------------------------------------------------------------------------------- bitmasks

@pytest.mark.parametrize("name", MODELS)
def test_geom_classes_follow_the_bitmask_contract(name):
    model = _load(model_xml(name))
    bodies = set(_body_geoms(model))
    wheels = set(_geoms_named(model, "_tire"))
    for g in range(model.ngeom):
        label = f"{name}/{model.geom(g).name}"
        contact = (int(model.geom_contype[g]), int(model.geom_conaffinity[g]))
        if g in bodies:
            assert contact == (2, 2) and model.geom_group[g] == 3, label
        elif contact == (0, 0):
            assert model.geom_group[g] == 2, label  # visual
        else:
            assert contact == (1, 0) and model.geom_group[g] == 3, label  # wheel or caster
    if SPECS[name].holonomic:
        assert not wheels
    else:
        assert len(wheels) == 2


@pytest.mark.parametrize("name", MODELS)
def test_floor_touches_wheels_only(name):
    scene = _load(scene_xml(name))
    floor = scene.geom("floor").id
    for g in range(scene.ngeom):
        if g == floor:
            continue
        collides = _can_collide(scene, g, scene, floor)
        is_support = scene.geom_contype[g] == 1 and scene.geom_conaffinity[g] == 0
        assert collides == is_support, scene.geom(g).name
    for g in _body_geoms(scene):
        assert not _can_collide(scene, g, scene, floor)
    for g in _geoms_named(scene, "_tire"):
        assert _can_collide(scene, g, scene, floor)


@pytest.mark.parametrize("name_a,name_b", list(itertools.combinations_with_replacement(MODELS, 2)))
def test_every_pair_of_bodies_can_collide_and_overlaps_in_height(name_a, name_b):
    a, b = _load(model_xml(name_a)), _load(model_xml(name_b))
    for ga, gb in itertools.product(_body_geoms(a), _body_geoms(b)):
        assert _can_collide(a, ga, b, gb)
    # no agent can slip under another: their body geoms share a height band above the floor
    lo_a, hi_a = _z_range_above_floor(a, _body_geoms(a))
    lo_b, hi_b = _z_range_above_floor(b, _body_geoms(b))
    assert min(hi_a, hi_b) - max(lo_a, lo_b) > 0.02
    # wheels of one never touch the body of the other
    for ga, gb in itertools.product(_geoms_named(a, "_tire"), _body_geoms(b)):
        assert not _can_collide(a, ga, b, gb)


@pytest.mark.parametrize("name", MODELS)
def test_body_geoms_sit_above_the_floor(name):
    model = _load(model_xml(name))
    lo, hi = _z_range_above_floor(model, _body_geoms(model))
    assert 0.001 < lo < 0.01
    assert hi == pytest.approx(SPECS[name].height, rel=REL)


# ---------------------------------------------------------------------------------------------- numbers

@pytest.mark.parametrize("name", MODELS)
def test_mjcf_agrees_with_the_spec_table(name):
    s: ModelSpec = SPECS[name]
    model = _load(model_xml(name))
    base = model.body("base").id
    assert model.body_subtreemass[base] == pytest.approx(s.mass, rel=REL)
    radius = max(_xy_extent(model, g) for g in _body_geoms(model))
    assert radius == pytest.approx(s.radius, rel=REL)
    if s.holonomic:
        for actuator, limit in (("force_x", s.max_force), ("force_y", s.max_force),
                                ("torque_yaw", s.max_yaw_torque)):
            np.testing.assert_allclose(model.actuator(actuator).ctrlrange, [-limit, limit], rtol=REL)
            np.testing.assert_allclose(model.actuator(actuator).forcerange, [-limit, limit], rtol=REL)
        return
    for tire in ("left_tire", "right_tire"):
        assert model.geom(tire).size[0] == pytest.approx(s.wheel_radius, rel=REL)
    left, right = model.body("left_wheel"), model.body("right_wheel")
    np.testing.assert_allclose(left.pos[[0, 2]], 0.0, atol=1e-9)  # base origin on the axle
    np.testing.assert_allclose(left.pos, right.pos * [1, -1, 1], atol=1e-9)  # midpoint
    assert left.pos[1] - right.pos[1] == pytest.approx(s.axle_track, rel=REL)
    assert model.body("base").pos[2] == pytest.approx(s.wheel_radius, rel=REL)  # rests on its wheels
    for motor in ("left_motor", "right_motor"):
        np.testing.assert_allclose(model.actuator(motor).ctrlrange, [-s.max_torque, s.max_torque], rtol=REL)
        np.testing.assert_allclose(model.actuator(motor).forcerange, [-s.max_torque, s.max_torque], rtol=REL)
    assert s.max_speed == pytest.approx(s.wheel_radius * s.max_wheel_speed)
    # the gearbox-reflected rotor inertia dominates the bare wheel's
    for joint in ("left_wheel", "right_wheel"):
        dof = model.joint(joint).dofadr[0]
        wheel_inertia = model.body(joint).inertia[1]
        assert model.dof_armature[dof] > wheel_inertia
        assert model.dof_damping[dof] * s.max_wheel_speed < 0.1 * s.max_torque  # small


# ---------------------------------------------------------------------------------------------- physics

@pytest.mark.parametrize("name", MODELS)
def test_scene_steps_two_seconds_of_random_controls_without_warnings(name):
    model = _load(scene_xml(name))
    data = mujoco.MjData(model)
    rng = np.random.default_rng(0)
    lo, hi = model.actuator_ctrlrange.T
    for step in range(int(2.0 / model.opt.timestep)):
        if step % 25 == 0:  # a new random command every 50 ms, as a controller would
            data.ctrl[:] = rng.uniform(lo, hi)
        mujoco.mj_step(model, data)
    _assert_no_warnings(data, name)
    assert np.all(np.isfinite(data.qpos)) and np.all(np.isfinite(data.qvel))
    if SPECS[name].holonomic:
        assert data.ncon == 0  # gravity-free planar base: never touches the floor
    else:
        assert abs(data.qpos[2] - SPECS[name].wheel_radius) < 0.005  # still on its wheels


def _settled(name: str) -> tuple[mujoco.MjModel, mujoco.MjData]:
    model = _load(scene_xml(name))
    data = mujoco.MjData(model)
    for _ in range(250):  # 0.5 s: let the contacts settle
        mujoco.mj_step(model, data)
    return model, data


def _drive(model, data, torques, s: ModelSpec, t_max=2.0):
    """Apply constant wheel torques until t_max or until a wheel reaches the wheel-speed limit.

    Stopping at the limit keeps the check inside the envelope the speed controller will use.
    """
    data.ctrl[:] = torques
    t0, lateral = data.time, 0.0
    while data.time - t0 < t_max and np.max(np.abs(data.qvel[6:8])) < s.max_wheel_speed:
        mujoco.mj_step(model, data)
        rot = data.xmat[1].reshape(3, 3)
        lateral = max(lateral, abs((rot.T @ data.qvel[:3])[1]))  # sideways speed of the axle midpoint
    return data.time - t0, lateral


@pytest.mark.parametrize("name", DIFF_DRIVES)
def test_equal_torques_drive_straight_forward(name):
    s = SPECS[name]
    model, data = _settled(name)
    start, yaw0 = data.qpos[:2].copy(), _yaw(data.qpos[3:7])
    duration, lateral = _drive(model, data, [0.3 * s.max_torque] * 2, s)
    moved = data.qpos[:2] - start
    assert moved[0] > 0.5 * s.max_speed * duration * 0.5  # forward along +x: positive wheel speed
    assert abs(moved[1]) < 0.01 * moved[0]
    assert abs(_yaw(data.qpos[3:7]) - yaw0) < 0.01
    assert lateral < 0.01 * s.max_speed
    assert data.qvel[6] > 0 and data.qvel[7] > 0
    _assert_no_warnings(data, name)


@pytest.mark.parametrize("name", DIFF_DRIVES)
@pytest.mark.parametrize("direction", [1, -1])
def test_opposite_torques_turn_in_place(name, direction):
    """Opposite torques spin the robot about its axle midpoint, up to the centre-of-mass drift.

    With the centre of mass behind the axle by d (the Pioneer's, whose caster carries part of the
    weight) opposite torques give no net wheel force to pull it round the midpoint: along the body x
    axis M_eff dv/dt = -m d ω², so under open-loop torques the midpoint backs off (a speed loop
    corrects it). The test integrates that closed form along the measured yaw rate and compares.
    """
    s = SPECS[name]
    model, data = _settled(name)
    start, yaw0 = data.qpos[:2].copy(), _yaw(data.qpos[3:7])
    base = model.body("base")
    dofs = [model.joint(j).dofadr[0] for j in ("left_wheel", "right_wheel")]
    wheel_inertia = sum(model.dof_armature[d] + model.body(j).inertia[1]
                        for d, j in zip(dofs, ("left_wheel", "right_wheel")))
    m_eff = model.body_subtreemass[base.id] + wheel_inertia / s.wheel_radius**2
    m_d = base.mass[0] * base.ipos[0]  # first moment of the mass about the axle (wheels sit on it)
    torque = 0.3 * s.max_torque * direction
    data.ctrl[:] = [-torque, torque]
    v, predicted, lateral, dt = 0.0, np.zeros(2), 0.0, model.opt.timestep
    while data.time < 2.5 and np.max(np.abs(data.qvel[6:8])) < s.max_wheel_speed:
        mujoco.mj_step(model, data)
        rot = data.xmat[1].reshape(3, 3)
        v += m_d * data.qvel[5] ** 2 / m_eff * dt  # ipos[0] < 0: backs off; > 0: moves forward
        predicted += v * rot[:2, 0] * dt
        lateral = max(lateral, abs((rot.T @ data.qvel[:3])[1]))
    turned = _yaw(data.qpos[3:7]) - yaw0
    assert np.sign(turned) == direction and abs(turned) > 0.05  # right wheel forward: turns left (+z)
    moved = data.qpos[:2] - start
    assert np.linalg.norm(moved - predicted) < 0.002 + 0.25 * np.linalg.norm(predicted)
    assert lateral < 0.05 * s.max_speed
    _assert_no_warnings(data, name)


@pytest.mark.parametrize("name", DIFF_DRIVES)
def test_full_torque_reaches_the_wheel_speed_limit(name):
    s = SPECS[name]
    model, data = _settled(name)
    duration, _ = _drive(model, data, [s.max_torque] * 2, s, t_max=1.0)
    assert np.max(np.abs(data.qvel[6:8])) >= s.max_wheel_speed, f"{name} too weak for its inertia"
    assert duration < 1.0


@pytest.mark.parametrize("name", DIFF_DRIVES)
def test_tyres_roll_without_slipping_at_70_percent_torque(name):
    """The speed loop's working range: ground speed = rim speed (wheel joint + body pitch rate) * r."""
    s = SPECS[name]
    model, data = _settled(name)
    data.ctrl[:] = 0.7 * s.max_torque
    worst = 0.0
    while np.max(np.abs(data.qvel[6:8])) < s.max_wheel_speed:
        mujoco.mj_step(model, data)
        rot = data.xmat[1].reshape(3, 3)
        ground = (rot.T @ data.qvel[:3])[0]
        rim = s.wheel_radius * (data.qvel[6:8].mean() + data.qvel[4])  # free-joint ω is body-frame
        worst = max(worst, abs(rim - ground))
    assert worst < 0.02 * s.max_speed


@pytest.mark.parametrize("name", HOLONOMIC)
def test_holonomic_forces_act_along_world_axes(name):
    s = SPECS[name]
    model = _load(scene_xml(name))
    data = mujoco.MjData(model)
    data.qpos[model.joint("yaw").qposadr[0]] = np.pi / 2  # turned: the force must still act along world x
    data.ctrl[model.actuator("force_x").id] = s.max_force
    for _ in range(250):
        mujoco.mj_step(model, data)
    x, y = data.qpos[model.joint("slide_x").qposadr[0]], data.qpos[model.joint("slide_y").qposadr[0]]
    expected = 0.5 * s.max_force / s.mass * data.time**2  # damping is small: nearly free acceleration
    assert x == pytest.approx(expected, rel=0.05)
    assert abs(y) < 1e-9
    assert data.ncon == 0
    _assert_no_warnings(data, name)


def test_obstacle_radius_and_mass_are_set_when_composed():
    """The documented way: set size[0] of geoms `body` and `visual` (and optionally the mass) in MjSpec."""
    child = mujoco.MjSpec.from_file(str(model_xml("obstacle")))
    for geom in ("body", "visual"):
        child.geom(geom).size[0] = 0.25
    model = child.compile()
    assert max(_xy_extent(model, g) for g in _body_geoms(model)) == pytest.approx(0.25)
    base = model.body("base")
    assert model.body_subtreemass[base.id] == pytest.approx(SPECS["obstacle"].mass)
    assert base.inertia[2] == pytest.approx(0.5 * SPECS["obstacle"].mass * 0.25**2, rel=1e-6)
    child.geom("body").mass = 2.0
    assert child.compile().body_subtreemass[base.id] == pytest.approx(2.0)


def test_attached_agents_touch_each_other_but_not_the_floor():
    """Compose two agents with MjSpec attach (as covmj.physics.world does) and let their bodies meet."""
    world = mujoco.MjSpec.from_file(str(scene_xml("khepera3")))  # floor, options, light
    for body in list(world.worldbody.bodies):
        world.delete(body)
    placements = [("khepera3", "a/", 0.0), ("epuck_holonomic", "b/", SPECS["khepera3"].radius + 0.037 - 0.002)]
    for name, prefix, x in placements:
        child = mujoco.MjSpec.from_file(str(model_xml(name)))
        frame = world.worldbody.add_frame(pos=[x, 0, 0])
        frame.attach_body(child.body("base"), prefix, "")
    model = world.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    pairs = {tuple(sorted((model.geom(c.geom1).name, model.geom(c.geom2).name))) for c in data.contact}
    assert ("a/body", "b/body") in pairs
    assert not any("floor" in pair and any(n.endswith("body") for n in pair) for pair in pairs)
    assert any(pair == ("a/left_tire", "floor") for pair in pairs)
