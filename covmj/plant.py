"""The plant seam: what advances the agents one control period under the control stack's velocities.

A ``Simulation`` (``covmj.sim``) is handed a plant and calls it twice a tick: ``observe()`` for the true
state at the tick's start, ``advance(v_safe, poses)`` for one control period under the safe holonomic
velocities, which returns a ``Period``: the state at its end, the collision onsets in it (each with the
world's state at its step, ``covmj.contacts.Onset``) and whether the physics diverged. Everything above the
plant (sensing, behaviours, cooperation, ORCA, labelling, recording) is the same whatever plant runs, so a
difference between two plants is the physics, not the method.

Two plants implement ``Plant``: ``covmj.physics.plant.MujocoPlant`` (MuJoCo bodies, wheel torques, contacts)
and ``covmj.kinematic.KinematicPlant`` (the paper's physics: agents move as commanded, no bodies; a
collision is the onset of a footprint overlap). Nothing here imports MuJoCo.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol, Sequence

import numpy as np

from covmj import checks
from covmj.contacts import Onset
from covmj.geometry import ConvexPolygon
from covmj.specs import ModelSpec

__all__ = ["Agents", "Diverged", "Period", "Plant", "PlantState", "PLANTS", "n_substeps"]

#: The plants a scenario's ``physics.plant`` (and ``--physics``) may name.
PLANTS = ("mujoco", "kinematic")


def n_substeps(sim_dt: float, ctrl_dt: float) -> int:
    """Physics steps per control period, ``ctrl_dt / sim_dt``; a one-line error unless it is a whole number >= 1."""
    return checks.whole_multiple(ctrl_dt, checks.positive(sim_dt, "sim_dt", unit=" s"), "ctrl_dt", step_key="sim_dt",
                                 steps="physics step")


@dataclass(frozen=True)
class Agents:
    """Who is who, the same for every plant (in placement order).

    | field       | shape | meaning                                                                 |
    |-------------|-------|-------------------------------------------------------------------------|
    | names       | (n,)  | unique agent names (``<team>_<k>``)                                      |
    | models      | (n,)  | keys of ``covmj.specs.SPECS``                                            |
    | teams       | (n,)  | team names                                                              |
    | categories  | (n,)  | ``robot`` / ``human`` / ``obstacle``                                    |
    | specs       | (n,)  | the models' ``ModelSpec``                                               |
    | radii       | (n,)  | footprint radii (m): the spec's, or the obstacle's                       |
    | body_radii  | (n,)  | circle about the pose point enclosing the body (m): start checks, clearance |
    | holonomic   | (n,)  | bool: a holonomic base (else a differential drive)                        |
    """

    names: tuple[str, ...]
    models: tuple[str, ...]
    teams: tuple[str, ...]
    categories: tuple[str, ...]
    specs: tuple[ModelSpec, ...]
    radii: np.ndarray
    body_radii: np.ndarray
    holonomic: np.ndarray

    @property
    def n(self) -> int:
        return len(self.names)


@dataclass(frozen=True)
class PlantState:
    """The true state at one instant.

    ``t`` (s); ``poses`` (n, 3) x, y (m), yaw (rad, in (-π, π]); ``velocities`` (n, 2) world-frame (m/s);
    ``parked`` (n,) bool: waiting far outside the mission space (obstacle pools), out of avoidance and border
    checks.
    """

    t: float
    poses: np.ndarray
    velocities: np.ndarray
    parked: np.ndarray

    def __post_init__(self) -> None:
        for array in (self.poses, self.velocities, self.parked):
            array.flags.writeable = False  # a plant may hand the same state to the next tick: nobody edits it


class Diverged(RuntimeError):
    """The physics of a run diverged at time ``t`` (s); ``agent`` names the agent it showed in first.
    ``result``: the run up to then (a ``covmj.recorder.Result``), where ``covmj.run`` raised it; else None."""

    def __init__(self, t: float, agent: str, reason: str) -> None:
        self.t, self.agent, self.reason = t, agent, reason
        self.result: Any = None
        super().__init__(f"diverged at t = {t:g} s: agent {agent}: {reason}")


@dataclass(frozen=True)
class Period:
    """What one control period did: the state at its end, its collision onsets (oldest first, each with the
    state at its step), and ``diverged`` (a ``Diverged`` to raise once the onsets are labelled, or None)."""

    state: PlantState
    onsets: Sequence[Onset]
    diverged: Diverged | None = None


class Plant(Protocol):
    """What a ``Simulation`` needs of the physics below the control stack (module docstring)."""

    kind: str  # one of PLANTS
    agents: Agents
    mission_space: ConvexPolygon
    ctrl_dt: float
    parked: np.ndarray  # (n,) bool, as ``PlantState.parked``; ``place`` keeps it

    @property
    def time(self) -> float: ...

    def observe(self) -> PlantState:
        """The true state now."""
        ...

    def advance(self, v_safe: np.ndarray, poses: np.ndarray) -> Period:
        """One control period under the safe holonomic velocities (n, 2), planned at ``poses`` (n, 3)."""
        ...

    def poses(self) -> np.ndarray:
        """(n, 3) true poses now (cheap: for hooks between ticks)."""
        ...

    def velocities(self) -> np.ndarray:
        """(n, 2) true world-frame velocities now."""
        ...

    def place(self, i: int, x: float, y: float, yaw: float, vx: float, vy: float) -> None:
        """Teleport agent ``i`` (checked by the caller); far outside the space it counts as parked."""
        ...

    def min_clearance(self) -> float:
        """Smallest body-to-body distance between two agents so far (m; negative: penetration)."""
        ...

    def collision_counts(self) -> dict[str, int]:
        """Collisions so far, for every kind in ``covmj.contacts.KINDS`` (zeros included)."""
        ...
