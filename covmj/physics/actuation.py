"""Actuation: safe holonomic velocities -> wheel-speed references -> motor torques (and forces).

At the control rate ``Tracker.plan`` turns each differential drive's holonomic velocity into a unicycle
command and wheel-speed references (the tracking law of ``covmj.control.tracking``); a holonomic agent
keeps its velocity as the reference. At every physics step ``Tracker.torques`` runs a PI per wheel,
saturated at the motor torque with anti-windup, and for holonomic bases a force
F = m (v_ref − v)/τ_v (plus the slides' viscous loss) and a yaw-holding PD. Gains come from the model:
both closed-loop poles at −ω_c on the wheel-space inertia diag(Aᵀ M A), ω_c = ``bandwidth_steps`` / sim_dt.
Derivations: docs/algorithms.md "Actuation". The per-tick and per-step calls trust their arrays; the
constructors and the public kinematics check theirs.

| parameter          | unit | meaning                                                            |
|--------------------|------|--------------------------------------------------------------------|
| ``time_to_heading``| s    | T of the tracking law                                               |
| ``bidirectional``  | -    | diff drives may reverse (must match the S_AHV polygons used)        |
| ``bandwidth_steps``| -    | loop bandwidth ω_c × sim_dt (default 0.1: 50 rad/s at 2 ms)         |
| ``stop_speed``     | m/s  | slower holonomic commands stop a diff drive                         |
"""


from __future__ import annotations

import math
from typing import TYPE_CHECKING, NamedTuple

import numpy as np


if TYPE_CHECKING:  # covmj.physics.world imports mujoco; the kinematic half of this module does not need it
    from covmj.physics.world import World

__all__ = [
    "ControlLayout",
    "HolonomicVelocityController",
    "Tracker",
    "TrackerGains",
    "TrackerState",
    "WheelSpeedPI",
    "holonomic_to_unicycle",
    "pi_gains",
    "unicycle_to_wheel_speeds",
]

from covmj.control.tracking import (DEFAULT_STOP_SPEED, _finite, _positive, holonomic_to_unicycle, unicycle_command,
                                    unicycle_to_wheel_speeds, wheel_speeds)
from covmj.geometry import saturate, wrap_angle
from covmj.physics import kernels


# ----------------------------------------------------------------------------- loops (no MuJoCo)
def pi_gains(inertia: np.ndarray | float, bandwidth: float,
             damping_ratio: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Return (kp, ki) for J ω̇ = τ putting the closed-loop poles at ω_c (ζ = ``damping_ratio``).

    s² + (kp/J) s + ki/J = s² + 2ζω_c s + ω_c²: kp = 2ζω_c J (N m s/rad), ki = ω_c² J (N m/rad).
    """
    J = _positive(inertia, "inertia", "kg m^2")
    wc = float(_positive(bandwidth, "bandwidth", "rad/s"))
    zeta = float(_positive(damping_ratio, "damping_ratio", ""))
    return 2 * zeta * wc * J, wc ** 2 * J


class WheelSpeedPI:
    """PI on wheel speed, vectorized over (n, 2) wheels, saturated at the motor torque, anti-windup.

    τ = clip(kp e + ki ∫e, ±max_torque), e = reference − measured. Anti-windup by conditional
    integration: the integral does not grow while the output is saturated and the error pushes it
    further into saturation, so it recovers at once when the error changes sign.

    | argument     | unit        | shape               |
    |--------------|-------------|---------------------|
    | ``kp``       | N m s/rad   | broadcast to (n, 2) |
    | ``ki``       | N m/rad     | broadcast to (n, 2) |
    | ``max_torque`` | N m       | broadcast to (n, 2) |
    | ``dt``       | s           | physics step        |
    """

    def __init__(self, kp: np.ndarray, ki: np.ndarray, max_torque: np.ndarray, dt: float) -> None:
        kp, ki, tmax = (np.asarray(a, dtype=float) for a in (kp, ki, max_torque))
        shape = np.broadcast_shapes(np.shape(kp), np.shape(ki), np.shape(tmax))
        if len(shape) == 0 or shape[-1] != 2:
            # (n,) per-robot values apply to both wheels
            shape = np.broadcast_shapes(shape + (1,), (1, 2)) if len(shape) else (1, 2)
            kp, ki, tmax = (a.reshape(np.shape(a) + (1,)) if np.ndim(a) else a for a in (kp, ki, tmax))
        for name, a in (("kp", kp), ("ki", ki)):
            if not np.all(np.isfinite(a)) or np.any(a < 0):
                raise ValueError(f"{name}: expected finite gains >= 0, got {a!r}")
        if not np.all(np.isfinite(tmax)) or np.any(tmax <= 0):
            raise ValueError(f"max_torque: expected finite values > 0 N m, got {tmax!r}")
        self.kp = np.broadcast_to(kp, shape).copy()
        self.ki = np.broadcast_to(ki, shape).copy()
        self.max_torque = np.broadcast_to(tmax, shape).copy()
        self.dt = float(_positive(dt, "dt", "s"))
        self.integral = np.zeros(shape)

    def reset(self) -> None:
        """Zero the integrators."""
        self.integral[:] = 0.0

    def __call__(self, reference: np.ndarray, measured: np.ndarray) -> np.ndarray:
        """Advance one step; return the motor torques (n, 2) (N m) for (n, 2) float arrays (unchecked: per physics step)."""
        err = reference - measured
        trial = self.integral + err * self.dt
        raw = self.kp * err + self.ki * trial
        winding = (np.abs(raw) > self.max_torque) & (raw * err > 0)
        self.integral = np.where(winding, self.integral, trial)
        return np.clip(self.kp * err + self.ki * self.integral, -self.max_torque, self.max_torque)


class HolonomicVelocityController:
    """World-frame force F = m (v_ref − v)/τ_v + b v_ref (norm ≤ max_force) and a yaw-holding PD torque.

    b v_ref cancels the slides' viscous damping, so a constant reference is tracked without offset.
    Yaw: τ = I (ω_y² (yaw_ref − yaw) − 2 ω_y ω), clipped at ±max_yaw_torque (critically damped).

    | argument          | unit    | shape |
    |-------------------|---------|-------|
    | ``mass``          | kg      | (n,)  |
    | ``yaw_inertia``   | kg m²   | (n,)  |
    | ``max_force``     | N       | (n,)  |
    | ``max_yaw_torque``| N m     | (n,)  |
    | ``damping``       | N s/m   | (n,)  slide damping (feed-forward) |
    | ``time_constant`` | s       | scalar τ_v |
    | ``yaw_bandwidth`` | rad/s   | scalar ω_y |
    """

    def __init__(self, mass: np.ndarray, yaw_inertia: np.ndarray, max_force: np.ndarray,
                 max_yaw_torque: np.ndarray, *, damping: np.ndarray | float = 0.0,
                 time_constant: float = 0.02, yaw_bandwidth: float = 50.0) -> None:
        self.mass = np.atleast_1d(_positive(mass, "mass", "kg"))
        self.yaw_inertia = np.broadcast_to(_positive(yaw_inertia, "yaw_inertia", "kg m^2"), self.mass.shape)
        self.max_force = np.broadcast_to(_positive(max_force, "max_force", "N"), self.mass.shape)
        self.max_yaw_torque = np.broadcast_to(_positive(max_yaw_torque, "max_yaw_torque", "N m"),
                                              self.mass.shape)
        b = _finite(damping, "damping", "N s/m")
        if np.any(b < 0):
            raise ValueError(f"damping: expected values >= 0 N s/m, got {damping!r}")
        self.damping = np.broadcast_to(b, self.mass.shape)
        self.time_constant = float(_positive(time_constant, "time_constant", "s"))
        self.yaw_bandwidth = float(_positive(yaw_bandwidth, "yaw_bandwidth", "rad/s"))

    def __call__(self, v_ref: np.ndarray, yaw_ref: np.ndarray, velocities: np.ndarray,
                 yaw: np.ndarray) -> np.ndarray:
        """Return (n, 3) [force_x (N), force_y (N), torque_yaw (N m)].

        ``v_ref`` (n, 2), ``yaw_ref`` (n,), ``velocities`` (n, 3) [vx, vy, ω], ``yaw`` (n,): float arrays,
        unchecked (this runs every physics step).
        """
        vel = velocities
        force = (self.mass[:, None] * (v_ref - vel[:, :2]) / self.time_constant
                 + self.damping[:, None] * v_ref)
        force = saturate(force, self.max_force, np.hypot(force[:, 0], force[:, 1]))
        err = wrap_angle(yaw_ref - yaw)  # shortest way round
        wy = self.yaw_bandwidth
        torque = self.yaw_inertia * (wy ** 2 * err - 2 * wy * vel[:, 2])
        torque = np.clip(torque, -self.max_yaw_torque, self.max_yaw_torque)
        return np.concatenate([force, torque[:, None]], axis=1)


# ----------------------------------------------------------------------------- Tracker (MuJoCo)
def _wheel_space_inertia(world: World) -> np.ndarray:
    """Return (n_dd, 2) the diagonal of Aᵀ M A for every diff drive (kg m²), see the module docstring."""
    import mujoco  # the torque half needs MuJoCo; importing here keeps the kinematic half light

    m, d = world.model, world.data
    mujoco.mj_forward(m, d)
    out = np.zeros((len(world.diff_drive_index), 2))
    if len(world.diff_drive_index) == 0:
        return out
    owner = world.agent_of_dof
    ok = owner >= 0
    pl = world.planar_index
    if len(pl):  # planar variants: the base carries the wheels' inertia as armature, the axis is the axle midpoint
        r = np.array([world.specs[k].wheel_radius for k in pl])
        track = np.array([world.specs[k].axle_track for k in pl])
        yaw = world.poses()[pl, 2]
        for side, sign in ((0, -1.0), (1, 1.0)):
            qvel = np.zeros(m.nv)
            qvel[world.planar_qvel[:, 0]] = r / 2 * np.cos(yaw)
            qvel[world.planar_qvel[:, 1]] = r / 2 * np.sin(yaw)
            qvel[world.planar_qvel[:, 2]] = sign * r / track
            mq = np.zeros(m.nv)
            mujoco.mj_mulM(m, d, mq, qvel)
            out[world.dd_planar, side] = np.bincount(owner[ok], weights=(qvel * mq)[ok], minlength=world.n)[pl]
    dd = world.wheeled_index
    if len(dd) == 0:
        return out
    wheel_bodies = m.dof_bodyid[world.wheel_dofs]
    left, right = d.xpos[wheel_bodies[:, 0]], d.xpos[wheel_bodies[:, 1]]
    mid = 0.5 * (left + right)
    track = np.hypot(*(left - right)[:, :2].T)
    radius = np.array([world.specs[k].wheel_radius for k in dd])
    base = d.xpos[world.base_bodies[dd]]
    yaw = world.poses()[dd, 2]
    heading = np.stack([np.cos(yaw), np.sin(yaw)], axis=1)
    arm = (base - mid)[:, :2]  # base origin relative to the axle midpoint
    for side, sign in ((0, -1.0), (1, 1.0)):
        v = radius / 2  # forward speed per unit wheel speed of this wheel, the other held
        w = sign * radius / track  # yaw rate per unit wheel speed
        qvel = np.zeros(m.nv)
        lin = v[:, None] * heading + w[:, None] * np.stack([-arm[:, 1], arm[:, 0]], axis=1)
        qvel[world.root_qvel] = lin[:, 0]
        qvel[world.root_qvel + 1] = lin[:, 1]
        qvel[world.root_qvel + 5] = w  # free-joint angular velocity is in the (upright) body frame
        qvel[world.wheel_dofs[:, side]] = 1.0
        mq = np.zeros(m.nv)
        mujoco.mj_mulM(m, d, mq, qvel)
        # Aᵀ M A for this column: sum over the robot's dofs (robots are separate trees: no cross terms)
        per_dof = qvel * mq
        out[world.dd_wheeled, side] = np.bincount(owner[ok], weights=per_dof[ok], minlength=world.n)[dd]
    return out


class TrackerState(NamedTuple):
    """What the tracking loops carry from step to step; ``plan`` and the kernels write it in place.

    | field                | shape     | meaning                                                   |
    |----------------------|-----------|-----------------------------------------------------------|
    | wheel_reference      | (n_dd, 2) | wheel-speed references (rad/s), rows as ``diff_drive_index`` |
    | integral             | (n_dd, 2) | the wheel PIs' integrators (rad)                          |
    | velocity_reference   | (n_h, 2)  | holonomic velocity references (m/s)                       |
    | yaw_reference        | (n_h,)    | the yaw each holonomic base holds (rad)                   |
    | yaw                  | (n_h,)    | this step's wrapped yaw (scratch of the kernel)           |
    """

    wheel_reference: np.ndarray
    integral: np.ndarray
    velocity_reference: np.ndarray
    yaw_reference: np.ndarray
    yaw: np.ndarray


class TrackerGains(NamedTuple):
    """The tracking loops' constants, from the model (module docstring): the wheel PIs (n_dd, 2) and dt,
    the planar drives' wheel radius, half track, lateral mass and grip (n_p,), the holonomic force law
    (n_h,) and its time constant and yaw PD (ω_y², 2 ω_y)."""

    kp: np.ndarray
    ki: np.ndarray
    max_torque: np.ndarray
    dt: float
    planar_radius: np.ndarray
    planar_half_track: np.ndarray
    lateral_mass: np.ndarray
    lateral_grip: np.ndarray
    mass: np.ndarray
    yaw_inertia: np.ndarray
    max_force: np.ndarray
    max_yaw_torque: np.ndarray
    damping: np.ndarray
    time_constant: float
    yaw_bandwidth_sq: float
    two_yaw_bandwidth: float


class ControlLayout(NamedTuple):
    """Where each agent's joints and motors are in MuJoCo's arrays (``World``'s layout, as the kernels read it)."""

    dd_wheeled: np.ndarray  # (n_w,) rows of the diff-drive arrays that have wheels
    wheel_dofs: np.ndarray  # (n_w, 2)
    wheel_actuators: np.ndarray  # (n_w, 2)
    dd_planar: np.ndarray  # (n_p,) rows of the diff-drive arrays on a planar base
    planar_qpos: np.ndarray  # (n_p, 3)
    planar_qvel: np.ndarray  # (n_p, 3)
    planar_yaw_offset: np.ndarray  # (n_p,)
    planar_actuators: np.ndarray  # (n_p, 3)
    yaw_qpos: np.ndarray  # (n_h,) the holonomic bases' yaw hinges
    yaw_offset: np.ndarray  # (n_h,)
    base_qvel: np.ndarray  # (n_h, 3)
    base_actuators: np.ndarray  # (n_h, 3)

    @classmethod
    def of(cls, world: World) -> "ControlLayout":
        c = np.ascontiguousarray
        return cls(c(world.dd_wheeled), c(world.wheel_dofs), c(world.wheel_actuators), c(world.dd_planar),
                   c(world.planar_qpos), c(world.planar_qvel), c(world.planar_yaw_offset, dtype=float),
                   c(world.planar_actuators), c(world.base_qpos[:, 2]), c(world.yaw_offset, dtype=float),
                   c(world.base_qvel), c(world.base_actuators))


class Tracker:
    """Holonomic velocities -> ctrl for every agent of a ``covmj.physics.world.World``.

    ``plan(v_holonomic, poses)`` at the control rate; ``apply()`` at every physics step writes the full
    ctrl vector (``world.nu``; ``torques()`` returns a copy). Gains come from the model (module docstring).

    | argument           | unit | meaning                                                          |
    |--------------------|------|------------------------------------------------------------------|
    | ``time_to_heading``| s    | T of the tracking law                                             |
    | ``bidirectional``  | -    | diff drives may reverse (must match the S_AHV polygons used)      |
    | ``bandwidth_steps``| -    | loop bandwidth ω_c × sim_dt (poles at −ω_c)                       |
    | ``stop_speed``     | m/s  | slower holonomic commands stop a diff drive                       |

    Attributes: ``wheel_inertia`` (n_dd, 2) kg m², ``kp``/``ki`` (n_dd, 2), ``bandwidth`` rad/s, ``unicycle``
    (n_dd, 2) [v, ω] of the last plan; ``state`` (``TrackerState``), ``gains`` (``TrackerGains``) and
    ``layout`` (``ControlLayout``): what ``kernels.controls`` runs on, on the Python path and in the compiled
    control period (``covmj.physics.period``) alike.
    """

    def __init__(self, world: World, time_to_heading: float = 0.4, *, bidirectional: bool = True,
                 bandwidth_steps: float = 0.1, stop_speed: float = DEFAULT_STOP_SPEED) -> None:
        import mujoco

        self.world = world
        self.time_to_heading = float(_positive(time_to_heading, "time_to_heading", "s"))
        if not isinstance(bidirectional, bool):
            raise ValueError(f"bidirectional: expected a bool, got {bidirectional!r}")
        self.bidirectional = bidirectional
        bandwidth_steps = float(_positive(bandwidth_steps, "bandwidth_steps", ""))
        if bandwidth_steps > 0.5:
            raise ValueError(f"bandwidth_steps: expected a value in (0, 0.5] (ω_c sim_dt), got {bandwidth_steps}")
        if not (math.isfinite(stop_speed) and stop_speed >= 0):
            raise ValueError(f"stop_speed: expected a finite value >= 0 m/s, got {stop_speed!r}")
        self.stop_speed = float(stop_speed)
        self.bandwidth = bandwidth_steps / world.sim_dt
        m = world.model
        dd, ho, pl = world.diff_drive_index, world.holonomic_index, world.planar_index
        specs = world.specs

        self._r = np.array([specs[k].wheel_radius for k in dd])
        self._l = np.array([specs[k].axle_track for k in dd])
        self._wmax = np.array([specs[k].max_wheel_speed for k in dd])
        self._vw = self._r * self._wmax  # rim speed limit (m/s)
        self.wheel_inertia = _wheel_space_inertia(world)
        self.kp, self.ki = pi_gains(self.wheel_inertia, self.bandwidth) if len(dd) else (np.zeros((0, 2)),) * 2
        # torque limits: the wheel motors' ctrlrange; planar variants have no wheel motors, their spec's
        wheel_limit = np.array([[specs[k].max_torque] * 2 for k in dd], dtype=float).reshape(-1, 2)
        wheel_limit[world.dd_wheeled] = m.actuator_ctrlrange[world.wheel_actuators, 1]
        pi = WheelSpeedPI(self.kp, self.ki, wheel_limit if len(dd) else np.ones((0, 2)), world.sim_dt)
        lateral_mass = lateral_grip = np.zeros(0)
        if len(pl):
            mass = np.zeros(m.nv)
            mujoco.mj_forward(m, world.data)
            mujoco.mj_mulM(m, world.data, mass, _unit(m.nv, world.planar_qvel[:, 0]))
            lateral_mass = mass[world.planar_qvel[:, 0]]  # slides are isotropic: sideways = forward
            lateral_grip = np.array([float(m.numeric(f"{world.names[k]}/lateral_grip").data[0]) for k in pl])
        self.unicycle = np.zeros((len(dd), 2))

        mujoco.mj_forward(m, world.data)
        none = np.zeros(0)
        holo = None
        if len(ho):
            mass = np.zeros(m.nv)
            mujoco.mj_mulM(m, world.data, mass, _unit(m.nv, world.base_qvel[:, 0]))
            yaw_i = np.zeros(m.nv)
            mujoco.mj_mulM(m, world.data, yaw_i, _unit(m.nv, world.base_qvel[:, 2]))
            holo = HolonomicVelocityController(
                mass[world.base_qvel[:, 0]], yaw_i[world.base_qvel[:, 2]],
                m.actuator_ctrlrange[world.base_actuators[:, 0], 1],
                m.actuator_ctrlrange[world.base_actuators[:, 2], 1],
                damping=m.dof_damping[world.base_qvel[:, 0]],
                time_constant=1.0 / self.bandwidth, yaw_bandwidth=self.bandwidth)
        c = np.ascontiguousarray
        self.gains = TrackerGains(
            kp=pi.kp, ki=pi.ki, max_torque=pi.max_torque, dt=pi.dt, planar_radius=c(self._r[world.dd_planar]),
            planar_half_track=c(self._l[world.dd_planar] / 2), lateral_mass=c(lateral_mass, dtype=float),
            lateral_grip=c(lateral_grip, dtype=float),
            mass=c(holo.mass) if holo else none, yaw_inertia=c(holo.yaw_inertia) if holo else none,
            max_force=c(holo.max_force) if holo else none, max_yaw_torque=c(holo.max_yaw_torque) if holo else none,
            damping=c(holo.damping) if holo else none, time_constant=holo.time_constant if holo else 1.0,
            yaw_bandwidth_sq=holo.yaw_bandwidth ** 2 if holo else 0.0,
            two_yaw_bandwidth=2 * holo.yaw_bandwidth if holo else 0.0)
        self.layout = ControlLayout.of(world)
        self._holo_max_speed = np.array([specs[k].max_speed for k in ho])
        self.state = TrackerState(wheel_reference=np.zeros((len(dd), 2)), integral=pi.integral,
                                  velocity_reference=np.zeros((len(ho), 2)),
                                  yaw_reference=c(world.poses()[ho, 2]), yaw=np.empty(len(ho)))

    @property
    def wheel_reference(self) -> np.ndarray:
        """(n_dd, 2) wheel-speed references (rad/s) of the last plan (``state.wheel_reference``; writable)."""
        return self.state.wheel_reference

    @property
    def velocity_reference(self) -> np.ndarray:
        """(n_h, 2) holonomic velocity references (m/s) of the last plan."""
        return self.state.velocity_reference

    @property
    def yaw_reference(self) -> np.ndarray:
        """(n_h,) the yaw each holonomic base holds (rad)."""
        return self.state.yaw_reference

    def reset(self) -> None:
        """Zero references and integrators; hold the current yaw of holonomic agents."""
        s = self.state
        s.integral[:] = 0.0
        s.wheel_reference[:] = 0.0
        self.unicycle[:] = 0.0
        s.velocity_reference[:] = 0.0
        s.yaw_reference[:] = self.world.poses()[self.world.holonomic_index, 2]

    def plan(self, v_holonomic: np.ndarray, poses: np.ndarray) -> None:
        """Set the references for the coming control period.

        ``v_holonomic`` (n, 2) m/s and ``poses`` (n, 3) are float arrays from the simulation, unchecked:
        this runs every tick (``holonomic_to_unicycle`` is the checked entry for users).
        """
        dd, ho = self.world.diff_drive_index, self.world.holonomic_index
        if len(dd):
            lin, omega = unicycle_command(v_holonomic[dd], poses[dd, 2], self.time_to_heading, self._vw, self._l,
                                          self.bidirectional, self.stop_speed)
            self.unicycle = np.stack([lin, omega], axis=1)
            self.state.wheel_reference[:] = wheel_speeds(lin, omega, self._r, self._l, self._wmax)
        if len(ho):
            vh = v_holonomic[ho]
            self.state.velocity_reference[:] = saturate(vh, self._holo_max_speed, np.hypot(vh[:, 0], vh[:, 1]))

    def apply(self) -> None:
        """Write this physics step's controls into ``world.data.ctrl`` (N m for wheels, N / N m for bases).

        One compiled call (``kernels.controls``), the same the compiled control period makes each step.
        """
        d = self.world.data
        kernels.controls(d.qpos, d.qvel, d.ctrl, self.state, self.gains, self.layout)

    def torques(self) -> np.ndarray:
        """Return the ctrl vector (nu,) for the current physics step (``apply()``, then a copy of ``data.ctrl``)."""
        self.apply()
        return self.world.data.ctrl.copy()


def _unit(nv: int, index: np.ndarray) -> np.ndarray:
    vec = np.zeros(nv)
    vec[index] = 1.0
    return vec
