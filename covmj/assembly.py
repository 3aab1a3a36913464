"""The one factory: a validated ``Scenario`` and a seed in, the parts a ``Simulation`` sequences out.

``build(scenario, seed, avoidance, physics)`` places the agents (``covmj.placement``), builds the plant
(MuJoCo bodies or the paper's kinematics), the behaviours (from the registry), what the avoidance radii are
made of, ORCA's setup, the control stack, the collision labelling, the border watch and the recorder, in
that order (the seeded generator draws the starts first, then sensing and the behaviours tick by tick).
Everything a run is made of is decided here, once; the loop itself only sequences.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from covmj.control import causes
from covmj.control.avoidance import Drive, Radii, build_avoidance
from covmj.control.behaviours import REGISTRY, Behaviour, Setup
from covmj.control.labelling import Labeller
from covmj.control.stack import ControlStack, Sensing
from covmj.geometry import convex_polygon
from covmj.metrics.border import BorderWatch
from covmj.placement import AgentConfig, TeamStart, place_agents
from covmj.plant import PLANTS, Plant
from covmj.recorder import Recorder
from covmj.scenario import Scenario, Team, agent_radius
from covmj.specs import SPECS

__all__ = ["Parts", "build", "start_configs", "team_speed"]


@dataclass
class Parts:
    """What one run is made of (``build`` makes them; ``covmj.sim.Simulation`` sequences them)."""

    plant: Plant
    control: ControlStack
    labeller: Labeller
    border: BorderWatch
    recorder: Recorder
    hooks: list[Any]  # the behaviours that move agents themselves (``before_tick``), run before sensing


def team_speed(team: Team) -> float:
    """Speed limit (m/s) of the team's agents: its own ``max_speed`` or its model's."""
    return team.max_speed if team.max_speed is not None else SPECS[team.model].max_speed


def team_starts(scenario: Scenario) -> list[TeamStart]:
    """How each team of ``scenario`` starts, as ``covmj.placement.place_agents`` takes it."""
    return [TeamStart(name=t.name, model=t.model, count=t.count, radius=agent_radius(t), obstacle_radius=t.radius,
                      fidelity=t.fidelity, start_region=t.start_region, start_poses=t.start_poses,
                      start_yaw=t.start_yaw, pool=REGISTRY[t.behaviour].starts_parked) for t in scenario.teams]


def start_configs(scenario: Scenario, rng: np.random.Generator) -> list[AgentConfig]:
    """The agents of ``scenario`` at their starts, drawn from ``rng`` (a run's own generator, first thing)."""
    return place_agents(team_starts(scenario), scenario.region, rng, where=scenario.path or scenario.name)


def build(scenario: Scenario, seed: int, avoidance: bool, physics: str = "mujoco") -> Parts:
    """Make every part of one run of ``scenario`` (module docstring); ``physics`` is one of ``PLANTS``."""
    if physics not in PLANTS:
        raise ValueError(f"physics: expected one of {', '.join(PLANTS)}, got {physics!r}")
    rng = np.random.default_rng(seed)
    cells = convex_polygon(scenario.region, "mission_space")  # validated once, reused every tick
    agents = start_configs(scenario, rng)
    plant = _plant(scenario, agents, physics)
    av = scenario.avoidance
    behaviours = _behaviours(scenario, plant)
    nonholonomic = ~plant.agents.holonomic & av.nonholonomic  # these get ε and an S_AHV polygon
    radii = Radii(footprint=plant.agents.radii, safety=av.safety_margin,
                  tracking=np.where(nonholonomic, av.tracking_error, 0.0),
                  sensing=scenario.sensing.noise if av.inflate_by_noise else 0.0, border_margin=av.border_margin)
    speeds = np.concatenate([np.full(t.count, team_speed(t)) for t in scenario.teams])
    specs = plant.agents.specs
    drives = [Drive(specs[i].wheel_radius * specs[i].max_wheel_speed, specs[i].axle_track) if nonholonomic[i]
              else None for i in range(plant.agents.n)]
    setup = build_avoidance(av, radii, speeds, drives, plant.ctrl_dt, plant.mission_space, scenario.physics.walls,
                            bidirectional=True)  # the tracking law may reverse (Tracker's and the kinematics')
    control = ControlStack(behaviours, rng, cells, plant.ctrl_dt,
                           Sensing(scenario.sensing.noise, scenario.sensing.shared_estimates), setup, avoidance,
                           radii, (av.alpha_cooperative, av.alpha_noncooperative), av.inflate_by_noise)
    # What the last τ of ticks knew, for the cause of each collision (covmj.control.causes).
    labeller = Labeller(causes.diagnostics_for(radii, av.neighbor_dist, av.time_horizon, plant.ctrl_dt, avoidance))
    exempt = np.array([c == "obstacle" for c in plant.agents.categories], dtype=bool)
    border = BorderWatch(cells, plant.agents.radii, exempt)
    recorder = Recorder(plant.agents.names, plant.agents.teams, plant.agents.radii)
    hooks = [b for b in behaviours if callable(getattr(b, "before_tick", None))]
    return Parts(plant=plant, control=control, labeller=labeller, border=border, recorder=recorder, hooks=hooks)


def _plant(scenario: Scenario, agents: list[AgentConfig], physics: str) -> Plant:
    ph = scenario.physics
    if physics == "kinematic":
        from covmj.kinematic import KinematicPlant

        return KinematicPlant.build(scenario.mission_space.polygon, agents, sim_dt=ph.sim_dt, ctrl_dt=ph.ctrl_dt,
                                    walls=ph.walls, time_to_heading=scenario.avoidance.time_to_heading)
    from covmj.physics.plant import MujocoPlant  # MuJoCo only when a MuJoCo run is built

    return MujocoPlant.build(scenario.mission_space.polygon, agents, sim_dt=ph.sim_dt, ctrl_dt=ph.ctrl_dt,
                             walls=ph.walls, time_to_heading=scenario.avoidance.time_to_heading)


def _behaviours(scenario: Scenario, plant: Plant) -> list[Behaviour]:
    """One behaviour per team, from the registry; a behaviour that needs others' is made after them."""
    starts = np.cumsum([0] + [t.count for t in scenario.teams])
    poses = plant.poses()
    made: dict[str, Behaviour] = {}
    waiting = list(scenario.teams)
    while waiting:
        for team in waiting:
            cls = REGISTRY[team.behaviour]
            config = getattr(scenario, cls.section) if cls.section is not None else None
            if all(name in made for name in cls.requires(config)):
                break
        else:  # the scenario check names only coverage teams as requirements, so this is a bug
            raise RuntimeError(f"teams {[t.name for t in waiting]}: circular behaviour requirements")
        k = scenario.teams.index(team)
        agents = np.arange(starts[k], starts[k + 1])
        made[team.name] = cls.build(Setup(
            name=team.name, agents=agents, max_speeds=np.full(team.count, team_speed(team)),
            radius=agent_radius(team), radii=plant.agents.radii, poses=poses, region=scenario.region,
            coverage=scenario.coverage, config=config, teams=dict(made)))
        waiting.remove(team)
    return [made[t.name] for t in scenario.teams]
