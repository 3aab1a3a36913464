"""The compiled control period (covmj.physics.period) against the Python loop it replaces, bit for bit."""

from __future__ import annotations

import math

import numpy as np

import covmj
from covmj.physics import native as native_module
from covmj.physics import period
from covmj.physics.actuation import Tracker
from covmj.physics.collisions import MIN_ESTIMATE, CollisionCounter
from covmj.physics.world import AgentConfig, World
from covmj.sim import Simulation
from covmj.specs import SPECS

ARENA = [[-0.45, -0.45], [0.45, -0.45], [0.45, 0.45], [-0.45, 0.45]]


def _python_period(world, tracker, counter):
    return lambda: world.substeps(tracker.apply, counter.update)


def _events(counter):
    return [(e.t, e.agents, e.kind, e.depth, e.max_depth) for e in counter.events]


def _pair(agents, walls):
    """Two identical worlds with a tracker and a counter each: (world, tracker, counter, period) x (compiled, Python)."""
    out = []
    for make in (period.control_period, _python_period):
        w = World(ARENA, agents, walls=walls)
        tr, c = Tracker(w), CollisionCounter(w)
        out.append((w, tr, c, make(w, tr, c)))
    assert isinstance(out[0][3], period.CompiledPeriod)
    return out


def test_this_mujoco_and_numpy_validate_for_the_compiled_period():
    entry = native_module.native()
    assert entry is not None and entry.stride > 0 and entry.ncon < entry.time


def test_compiled_period_equals_the_python_loop_with_wheels_planar_bases_holonomic_agents_and_walls():
    # Wheeled and planar Kheperas, holonomic e-pucks and obstacles pushed into each other and the walls:
    # every kernel, agent and wall onsets, clearance exact after the first near contact.
    rng = np.random.default_rng(4)
    agents = ([AgentConfig("khepera3", x, -0.3, float(rng.uniform(-3, 3))) for x in (-0.3, 0.0, 0.3)]
              + [AgentConfig("khepera3", x, 0.0, float(rng.uniform(-3, 3)), fidelity="planar") for x in (-0.3, 0.3)]
              + [AgentConfig("epuck_holonomic", x, 0.3) for x in (-0.3, 0.0, 0.3)]
              + [AgentConfig("obstacle", 0.0, 0.05)])
    (wa, ta, ca, pa), (wb, tb, cb, pb) = _pair(agents, walls=True)
    for tick in range(120):
        if tick % 20 == 0:
            v = rng.uniform(-0.25, 0.25, (wa.n, 2))
        for w, tr, p in ((wa, ta, pa), (wb, tb, pb)):
            tr.plan(v, w.poses())
            p()
        np.testing.assert_array_equal(wa.data.qpos, wb.data.qpos)
        np.testing.assert_array_equal(wa.data.qvel, wb.data.qvel)
        np.testing.assert_array_equal(wa.data.ctrl, wb.data.ctrl)
    assert wa.time == wb.time
    assert ca.total >= 5 and any(e.agents[1] < 0 for e in ca.events)
    assert _events(ca) == _events(cb)
    assert ca.min_clearance == cb.min_clearance and ca.min_clearance_exact
    np.testing.assert_array_equal(ta.state.integral, tb.state.integral)


def test_clearance_bound_and_verlet_rebuilds_match_the_python_loop():
    # Two rows of obstacles pass each other beyond the margin: the bound comes from the Verlet list alone.
    xs = [-0.35, -0.1, 0.15]
    agents = [AgentConfig("obstacle", x, -0.06) for x in xs] + [AgentConfig("obstacle", -x, 0.07) for x in xs]
    (wa, ta, ca, pa), (wb, tb, cb, pb) = _pair(agents, walls=False)
    v = np.array([[0.4, 0.0]] * 3 + [[-0.4, 0.0]] * 3)
    for _ in range(40):
        for w, tr, p in ((wa, ta, pa), (wb, tb, pb)):
            tr.plan(v, w.poses())
            p()
    np.testing.assert_array_equal(wa.data.qpos, wb.data.qpos)
    assert ca.total == cb.total == 0 and not ca.min_clearance_exact
    assert ca.min_clearance == cb.min_clearance < 0.2
    assert ca.clock[MIN_ESTIMATE] == cb.clock[MIN_ESTIMATE] and len(ca.verlet.xy) == wa.n


def test_a_graze_shorter_than_one_control_period_is_counted_by_the_compiled_period():
    r = SPECS["obstacle"].radius
    agents = [AgentConfig("obstacle", 0.0, 0.0), AgentConfig("obstacle", -0.3, 2 * r - 0.0003)]
    (wa, ta, ca, pa), (wb, tb, cb, pb) = _pair(agents, walls=False)
    touching = []

    def watch():
        cb.update()
        if np.any(wb.data.contact.dist[:wb.data.ncon] <= 0.0):
            touching.append(round(wb.time / wb.sim_dt))

    pb = lambda: wb.substeps(tb.apply, watch)  # noqa: E731 - the Python loop, watching every step
    v = np.array([[0.0, 0.0], [0.3, 0.0]])
    for _ in range(round(2.5 / wa.ctrl_dt)):
        for w, tr, p in ((wa, ta, pa), (wb, tb, pb)):
            tr.plan(v, w.poses())
            p()
    assert 0 < len(touching) < wa.n_substeps and touching[-1] - touching[0] < wa.n_substeps
    assert ca.total == 1 and ca.events[0].agents == (0, 1)
    assert _events(ca) == _events(cb)
    np.testing.assert_array_equal(wa.data.qpos, wb.data.qpos)


def test_onsets_carry_the_world_at_their_step_on_both_paths():
    r = SPECS["obstacle"].radius
    agents = [AgentConfig("obstacle", 0.0, 0.0), AgentConfig("obstacle", -0.3, 2 * r - 0.001)]
    (wa, ta, ca, pa), (wb, tb, cb, pb) = _pair(agents, walls=False)
    v = np.array([[0.0, 0.0], [0.3, 0.0]])
    seen = {id(ca): [], id(cb): []}
    for _ in range(60):
        for w, tr, p, c in ((wa, ta, pa, ca), (wb, tb, pb, cb)):
            tr.plan(v, w.poses())
            p()
            seen[id(c)] += c.take_onsets()
    a, b = seen[id(ca)], seen[id(cb)]
    assert len(a) == len(b) == 1 and a[0].event.t == b[0].event.t
    np.testing.assert_array_equal(a[0].positions, b[0].positions)
    np.testing.assert_array_equal(a[0].velocities, b[0].velocities)
    # The state is the onset step's, not the period's end: the pair is still closing in there.
    assert 0 < a[0].event.t < wa.time
    gap = np.hypot(*(a[0].positions[1] - a[0].positions[0]))
    assert gap <= 2 * r + 1e-9 and a[0].velocities[1, 0] > 0.0


def test_a_run_with_collisions_is_the_same_on_both_paths(monkeypatch):
    # Perturbation (vi) without avoidance: obstacles run into robots; summary and series bit for bit.
    sc = covmj.load_scenario("perturbation", case="vi")
    results = []
    for compiled in (True, False):
        sim = Simulation(sc, seed=1, avoidance=False, duration=6.0)
        assert isinstance(sim.plant.period, period.CompiledPeriod)
        if not compiled:
            sim.plant.period = _python_period(sim.world, sim.plant.tracker, sim.plant.counter)
        results.append(sim.run())
    a, b = results
    for s in (a.summary, b.summary):
        s.pop("wall_time_s", None), s.pop("real_time_factor", None)
    assert a.summary["collisions"]["total"] > 0
    assert a.summary == b.summary
    for key in a.series:
        np.testing.assert_array_equal(a.series[key], b.series[key])


def test_without_validated_entry_points_the_python_loop_runs(monkeypatch):
    native_module.native.cache_clear()
    monkeypatch.setattr(native_module, "_validated", lambda: None)  # as when an entry point does not validate
    try:
        assert native_module.native() is None
        sc = covmj.load_scenario("perturbation", case="iii")
        sim = Simulation(sc, seed=0, duration=0.5)
        assert not isinstance(sim.plant.period, period.CompiledPeriod)
        fallback = sim.run()
    finally:
        monkeypatch.undo()
        native_module.native.cache_clear()
    compiled = Simulation(sc, seed=0, duration=0.5)
    assert isinstance(compiled.plant.period, period.CompiledPeriod)
    result = compiled.run()
    np.testing.assert_array_equal(fallback.series["poses"], result.series["poses"])


def test_the_environment_switch_forces_the_python_loop(monkeypatch):
    native_module.native.cache_clear()
    monkeypatch.setenv("COVMJ_PYTHON_PERIOD", "1")
    try:
        w = World(ARENA, [AgentConfig("obstacle", 0.0, 0.0)])
        p = period.control_period(w, Tracker(w), CollisionCounter(w))
        assert not isinstance(p, period.CompiledPeriod)
        p()
        assert math.isclose(w.time, w.ctrl_dt)
    finally:
        monkeypatch.undo()
        native_module.native.cache_clear()
