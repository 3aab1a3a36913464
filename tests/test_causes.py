"""Collision causes on constructed scenes: each scene produces one cause, and only that rule holds.

Real MuJoCo physics throughout; the scenes are small scenario dicts with explicit start poses, driven by
preferred velocities (``Simulation.step(preferred=...)``).
"""

from __future__ import annotations

import numpy as np
import pytest

from covmj.control.behaviours import IdleBehaviour
from covmj.control.causes import CAUSES, Allowances, Diagnostics, window_ticks
from covmj.scenario import scenario_from_dict
from covmj.sim import Simulation


class Ignorer(IdleBehaviour):
    """A team that ignores everybody (α = 0 on its side) and follows its own velocity."""

    reactive = False

    def cooperation(self, cooperates: np.ndarray, groups: list[str]) -> None:
        cooperates[self.agents, :] = False


def scene(teams: list[dict], avoidance: dict | None = None, noise: float = 0.0, side: float = 2.0,
          walls: bool = False) -> dict:
    return {"scenario": {"name": "scene", "duration": 30.0},
            "physics": {"sim_dt": 0.002, "ctrl_dt": 0.05, "walls": walls},
            "mission_space": {"polygon": [[0, 0], [side, 0], [side, side], [0, side]]},
            "sensing": {"noise": noise},
            "avoidance": {"time_horizon": 1.5, "neighbor_dist": 1.0, **(avoidance or {})},
            "teams": [{"behaviour": "idle", "model": "epuck_holonomic", **t} for t in teams]}


def team(name: str, *poses: tuple[float, float, float], **extra) -> dict:
    return {"name": name, "count": len(poses), "start_poses": [list(p) for p in poses], **extra}


def drive(raw: dict, velocities: dict[str, list], seconds: float, seed: int = 0, avoidance: bool | None = None,
          ignorers: tuple[str, ...] = (), listener=None) -> Simulation:
    """Run the scene with constant preferred velocities per team until the first collision (or ``seconds``)."""
    sim = Simulation(scenario_from_dict(raw), seed=seed, avoidance=avoidance)
    for k, b in enumerate(sim.behaviours):
        if b.name in ignorers:
            sim.behaviours[k] = Ignorer(b.name, b.agents)
    if listener is not None:
        sim.listeners.append(lambda record: listener(sim, record))
    preferred = {name: np.asarray(v, dtype=float) for name, v in velocities.items()}
    while sim.time < seconds and not sim.events:
        sim.step(preferred)
    return sim


def only(sim: Simulation) -> tuple[str, tuple[str, ...]]:
    assert sim.events, "the scene produced no collision"
    event = sim.events[0]
    return event.cause, tuple(event.evidence["holds"])


def heavier(sim: Simulation, agent: str, factor: float) -> None:
    """Multiply the mass of ``agent``'s bodies (its motors can no longer follow the plan)."""
    import mujoco

    m = sim.world.model
    names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b) or "" for b in range(m.nbody)]
    bodies = [b for b, name in enumerate(names) if name.startswith(f"{agent}/")]
    assert bodies
    m.body_mass[bodies] *= factor


def test_without_avoidance_a_head_on_collision_is_no_avoidance() -> None:
    raw = scene([team("a", (0.6, 1.0, 0.0)), team("b", (1.4, 1.0, 3.14))])
    sim = drive(raw, {"a": [[0.1, 0]], "b": [[-0.1, 0]]}, 10, avoidance=False)
    assert only(sim) == ("no-avoidance", ("no-avoidance",))


def test_two_agents_that_ignore_each_other_collide_noncooperatively() -> None:
    raw = scene([team("a", (0.6, 1.0, 0.0)), team("b", (1.4, 1.0, 3.14))])
    sim = drive(raw, {"a": [[0.1, 0]], "b": [[-0.1, 0]]}, 10, ignorers=("a", "b"))
    assert only(sim) == ("noncooperative", ("noncooperative",))
    assert sim.events[0].event.kind == "robot-robot"


def test_a_robot_pinned_at_a_corridor_end_by_an_obstacle_is_infeasible() -> None:
    # The obstacle fills the corridor's width and comes at constant speed, in range all along: the robot
    # saw it coming for longer than τ and cannot get by (LP2 infeasible), so the cause is the LP, not the
    # obstacle's manners.
    raw = scene([team("r", (0.2, 0.05, 0.0)), team("x", (0.2, 2.7, 0.0), model="obstacle", radius=0.19)],
                {"safety_margin": 0.02, "neighbor_dist": 3.0})
    raw["mission_space"]["polygon"] = [[0, 0], [0.4, 0], [0.4, 3.0], [0, 3.0]]
    sim = drive(raw, {"r": [[0, 0]], "x": [[0, -0.3]]}, 12, ignorers=("x",))
    cause, holds = only(sim)
    assert cause == "infeasible" and sim.events[0].event.kind == "robot-obstacle"
    assert "sensing" not in holds and "tracking" not in holds
    assert sim.events[0].evidence["lp3_ticks"][0] > 0  # the robot's, not the obstacle's (it does not react)


def test_noise_beyond_the_inflation_is_sensing() -> None:
    raw = scene([team("a", (0.6, 1.0, 0.0)), team("b", (1.0, 1.0, 3.14))],
                avoidance={"inflate_by_noise": False, "safety_margin": 0.001}, noise=0.05)
    sim = drive(raw, {"a": [[0.1, 0]], "b": [[0, 0]]}, 8, seed=0)
    cause, holds = only(sim)
    assert cause == "sensing"  # the estimates were off from the first tick; LP3 and the jerks followed
    assert max(sim.events[0].evidence["max_sensing_m"]) > 0.0


def test_a_robot_too_heavy_to_brake_hits_the_wall_for_tracking() -> None:
    raw = scene([team("a", (1.0, 1.0, 0.0))], walls=True)
    sim = Simulation(scenario_from_dict(raw), seed=0)
    heavier(sim, "a_0", 30.0)
    while sim.time < 15 and not sim.events:
        sim.step({"a": np.array([[0.13, 0.0]])})
    assert only(sim) == ("tracking", ("tracking",))
    assert sim.events[0].event.kind == "agent-wall"


def test_a_robot_moved_behind_the_stacks_back_is_unexplained() -> None:
    def teleport(sim: Simulation, record) -> None:  # after tick 10, b appears touching a
        if record.tick == 10:
            x, y = sim.world.positions()[0]
            sim.place_agent(1, x + 0.072, y, 0.0, 0.0, 0.0)

    raw = scene([team("a", (0.6, 1.0, 0.0)), team("b", (1.4, 1.0, 3.14))])
    sim = drive(raw, {"a": [[0, 0]], "b": [[0, 0]]}, 5, listener=teleport)
    assert only(sim) == ("unexplained", ())


def test_the_summary_counts_every_cause_and_keeps_the_invariant() -> None:
    raw = scene([team("a", (0.6, 1.0, 0.0)), team("b", (1.4, 1.0, 3.14)), team("c", (1.0, 0.4, 1.57))])
    sim = Simulation(scenario_from_dict(raw), seed=0, avoidance=False, duration=8.0)
    v = {"a": np.array([[0.1, 0.0]]), "b": np.array([[-0.1, 0.0]]), "c": np.array([[0.0, 0.1]])}
    while not sim.done:
        sim.step(v)
    col = sim.result().summary["collisions"]
    assert col["total"] >= 2
    assert list(col["by_cause"]) == list(CAUSES)
    assert col["total"] == len(col["events"]) == sum(col["by_kind"].values()) == sum(col["by_cause"].values())
    assert col["by_cause"]["no-avoidance"] == col["total"]
    assert all(e["cause"] == "no-avoidance" for e in col["events"])


def test_the_window_holds_one_time_horizon_and_forgets_older_ticks() -> None:
    n = 2
    diag = Diagnostics(n, window_ticks(0.2, 0.05), 0.05,
                       Allowances(tracking=np.full(n, 0.005), sensing=np.zeros(n), neighbor_dist=1.0))
    assert diag.ticks == 4
    zeros, reacts = np.zeros((n, 2)), np.ones(n, dtype=bool)
    diag.begin_tick(0.0, zeros, zeros, np.zeros(n), zeros, np.array([1, 0], dtype=np.int8), reacts)
    cooperates = np.ones((n, n), dtype=bool)
    pos = np.array([[0.0, 0.0], [0.07, 0.0]])
    assert diag.explain((0, 1), pos, zeros, cooperates).cause == "infeasible"
    for k in range(4):  # four clean ticks push the LP3 tick out of the window
        diag.begin_tick(0.05 * (k + 1), zeros, zeros, np.zeros(n), zeros, np.zeros(n, dtype=np.int8), reacts)
    assert diag.explain((0, 1), pos, zeros, cooperates).cause == "unexplained"


@pytest.mark.parametrize("kwargs,message", [
    ({"ticks": 0}, r"^ticks: expected an integer >= 1, got 0$"),
    ({"ctrl_dt": -1.0}, r"^ctrl_dt: expected a number > 0 s, got -1.0$"),
])
def test_bad_diagnostics_arguments_are_one_line_errors(kwargs, message) -> None:
    args = {"n": 2, "ticks": 3, "ctrl_dt": 0.05,
            "allowances": Allowances(tracking=np.zeros(2), sensing=np.zeros(2), neighbor_dist=1.0)}
    with pytest.raises(ValueError, match=message):
        Diagnostics(**{**args, **kwargs})


@pytest.mark.parametrize("key", ["share_evasion", "evasion_share", "yield_in_lp3"])
def test_the_removed_anti_squeeze_switches_are_unknown_keys(key: str) -> None:
    from covmj.scenario import ScenarioError

    raw = scene([team("a", (0.6, 1.0, 0.0))], avoidance={key: 1.0})
    with pytest.raises(ScenarioError, match=rf"^<scenario>: avoidance\.{key}: unknown key"):
        scenario_from_dict(raw)


def test_the_kernels_lp_outcome_matches_the_recorded_lp3_flags() -> None:
    from covmj.control import orca

    rng = np.random.default_rng(7)
    n = 40  # a crowded square: some agents need LP3, the border makes hard lines
    pos = rng.uniform(0.1, 1.9, (n, 2))
    vel = rng.uniform(-0.1, 0.1, (n, 2))
    pref = rng.uniform(-0.13, 0.13, (n, 2))
    p = orca.parameters(n, 0.06, 0.13, time_horizon=1.5, time_step=0.05, neighbor_dist=1.0, max_neighbors=10,
                        mission_space=[[0, 0], [2, 0], [2, 2], [0, 2]])
    v, outcome = orca.new_velocities_with_outcomes(p, pos, vel, pref)
    info = orca.new_velocities_with_info(p, pos, vel, pref)
    np.testing.assert_array_equal(v, orca.new_velocities(p, pos, vel, pref))
    np.testing.assert_array_equal(outcome > 0, info.used_lp3)
    assert 0 < np.count_nonzero(outcome) < n
    assert set(np.unique(outcome)) <= {orca.LP2_SOLVED, orca.LP3_RAN, orca.HARD_CONFLICT}
