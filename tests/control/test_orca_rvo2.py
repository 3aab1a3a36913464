"""covmj.control.orca against RVO2 itself (pyrvo 0.4.3, test-only).

Inputs are rounded to float32 (RVO2's arithmetic); one step from a reset state compares neighbour
lists, lines and velocities; multi-step rollouts compare aggregates only.
"""

from __future__ import annotations

import numpy as np
import pytest

from covmj.control import orca

pyrvo = pytest.importorskip("pyrvo")


def f32(a):
    return np.asarray(a, dtype=np.float32).astype(float)


def rvo2_step(pos, vel, pref, r, vmax, tau, dt, nd, maxn):
    """One RVO2 ``doStep``; return neighbour lists, lines (k, 4) [px, py, dx, dy] and velocities."""
    sim = pyrvo.RVOSimulator(dt, nd, maxn, 2.0, 2.0, 0.5, 1.0)
    for i in range(len(pos)):
        sim.add_agent((pos[i, 0], pos[i, 1]), nd, maxn, float(tau[i]), float(tau[i]), float(r[i]),
                      float(vmax[i]), (vel[i, 0], vel[i, 1]))
        sim.set_agent_pref_velocity(i, (pref[i, 0], pref[i, 1]))
    sim.do_step()
    n = len(pos)
    nbrs = [[sim.get_agent_agent_neighbor(i, k) for k in range(sim.get_agent_num_agent_neighbors(i))]
            for i in range(n)]
    lines = []
    for i in range(n):
        rows = [sim.get_agent_orca_line(i, k) for k in range(sim.get_agent_num_orca_lines(i))]
        lines.append(np.array([[p[0], p[1], d[0], d[1]] for d, p in rows]).reshape(-1, 4))
    v = np.array([[sim.get_agent_velocity(i).x, sim.get_agent_velocity(i).y] for i in range(n)])
    return nbrs, lines, v


def penetration(lines, v):
    if len(lines) == 0:
        return 0.0
    return max(0.0, float(np.max(lines[:, 2] * (lines[:, 1] - v[1]) - lines[:, 3] * (lines[:, 0] - v[0]))))


def random_scene(rng):
    n = int(rng.integers(2, 25))
    half = rng.uniform(1.5, 6.0)
    vmax = f32(rng.uniform(0.8, 2.0, n))
    pref = f32(rng.uniform(-1, 1, (n, 2)) * vmax[:, None] * 0.7)
    return dict(pos=f32(rng.uniform(-half, half, (n, 2))), vel=f32(pref + rng.normal(0, 0.3, (n, 2))),
                pref=pref, r=f32(rng.uniform(0.2, 0.5, n)), vmax=vmax, tau=f32(rng.uniform(1, 5, n)),
                dt=0.1, nd=float(np.float32(rng.uniform(2, 6))), maxn=int(rng.integers(1, 12)))


def test_single_steps_match_rvo2():
    rng = np.random.default_rng(2024)
    d_lines = d_lp2 = d_pen = 0.0
    lp3_dv, n_agents = [], 0
    for _ in range(300):
        s = random_scene(rng)
        nbrs, lines, v = rvo2_step(s["pos"], s["vel"], s["pref"], s["r"], s["vmax"], s["tau"], s["dt"],
                                   s["nd"], s["maxn"])
        info = orca.solve_with_info(s["pos"], s["vel"], s["pref"], s["r"], s["vmax"],
                                    time_horizon=s["tau"], time_step=s["dt"],
                                    neighbor_dist=s["nd"], max_neighbors=s["maxn"])
        for i in range(len(s["pos"])):
            n_agents += 1
            assert list(info.neighbors[i, :info.num_neighbors[i]]) == nbrs[i]
            p, d = info.agent_lines(i)
            mine = np.hstack([p, d])
            assert mine.shape == lines[i].shape
            if len(mine):
                d_lines = max(d_lines, float(np.abs(mine - lines[i]).max()))
            dv = float(np.abs(info.velocities[i] - v[i]).max())
            if not info.used_lp3[i]:
                d_lp2 = max(d_lp2, dv)
                continue
            d_pen = max(d_pen, abs(penetration(lines[i], v[i]) - info.max_penetration[i]))
            lp3_dv.append(dv)
    lp3_dv = np.array(lp3_dv)
    print(f"agents {n_agents}, LP3 {len(lp3_dv)}: lines {d_lines:.1e}, LP2 v {d_lp2:.1e}, "
          f"LP3 penetration {d_pen:.1e}, LP3 v > 1e-4: {np.mean(lp3_dv > 1e-4):.4f}")
    assert d_lines <= 1e-5
    assert d_lp2 <= 1e-5
    assert len(lp3_dv) > 300  # the fallback really ran
    assert d_pen <= 1e-3
    # LP3 velocity outliers are float32 branch flips of RVO2's heuristic (a float32 transcription
    # of LP2/LP3 run on RVO2's lines moves toward RVO2's answer); they are ~1 % of LP3 agents.
    assert np.mean(lp3_dv <= 1e-4) >= 0.98
    assert np.sum(lp3_dv > 1e-4) / n_agents <= 0.01


GOLDEN = [  # (A, B, v_A, v_B)
    ([0, 0], [2, 0], [1, 0], [-1, 0]),
    ([0, 0], [0.8, 0], [0.2, 0], [0, 0]),
    ([0, 0], [4, 0], [0, 0], [-0.5, 0]),
]


@pytest.mark.parametrize("a,b,va,vb", GOLDEN, ids=["head-on", "overlap", "cutoff"])
def test_golden_cases_live(a, b, va, vb):
    pos, vel = f32([a, b]), f32([va, vb])
    ones = np.ones(2)
    nbrs, lines, v = rvo2_step(pos, vel, vel, 0.5 * ones, ones, 2.0 * ones, 0.1, 10.0, 10)
    info = orca.solve_with_info(pos, vel, vel, 0.5, 1.0, time_horizon=2.0, time_step=0.1,
                                neighbor_dist=10.0, max_neighbors=10)
    for i in range(2):
        p, d = info.agent_lines(i)
        np.testing.assert_allclose(np.hstack([p, d]), lines[i], atol=1e-6)
    np.testing.assert_allclose(info.velocities, v, atol=1e-6)


def _circle(n, radius, jitter=0.0):
    ang = 2 * np.pi * np.arange(n) / n
    pos = radius * np.stack([np.cos(ang), np.sin(ang)], axis=1)
    # Jitter (the same for both) breaks the perfect symmetry that otherwise jams until float noise
    # happens to resolve it, differently in float32 and float64.
    pos = f32(pos + np.random.default_rng(0).normal(0.0, jitter, pos.shape))
    return pos, -pos


def _pref(pos, goals):
    d = goals - pos
    norm = np.linalg.norm(d, axis=1, keepdims=True)
    return np.where(norm > 1.0, d / np.maximum(norm, 1e-12), d)


def _run_circle(n, radius, max_steps, jitter=0.0):
    """RVO2's Circle example (defaults 15, 10, 10, 10, 1.5, 2.0; Δt 0.25) in RVO2 and in covmj.

    Returns the step at which each reached RVO2's goal test and each one's worst gap (m; < 0 is an
    overlap: the centre jams and LP3 lets agents overlap, in RVO2 as much as here).
    """
    pos0, goals = _circle(n, radius, jitter)
    sim = pyrvo.RVOSimulator(0.25, 15.0, 10, 10.0, 10.0, 1.5, 2.0)
    for p in pos0:
        sim.add_agent((p[0], p[1]), 15.0, 10, 10.0, 10.0, 1.5, 2.0, (0.0, 0.0))
    pos, vel = pos0.copy(), np.zeros_like(pos0)
    iu = np.triu_indices(n, 1)
    done = {"rvo2": None, "covmj": None}
    gaps = {"rvo2": np.inf, "covmj": np.inf}
    for step in range(1, max_steps + 1):
        p_r = np.array([[sim.get_agent_position(i).x, sim.get_agent_position(i).y] for i in range(n)])
        pref_r = _pref(p_r, goals)
        for i in range(n):
            sim.set_agent_pref_velocity(i, (pref_r[i, 0], pref_r[i, 1]))
        sim.do_step()
        vel = orca.solve(pos, vel, _pref(pos, goals), 1.5, 2.0, time_horizon=10.0, time_step=0.25,
                         neighbor_dist=15.0, max_neighbors=10, time_horizon_obst=10.0)
        pos = pos + vel * 0.25
        p_r = np.array([[sim.get_agent_position(i).x, sim.get_agent_position(i).y] for i in range(n)])
        for name, p in (("rvo2", p_r), ("covmj", pos)):
            gaps[name] = min(gaps[name], float(np.min(
                np.linalg.norm(p[:, None] - p[None], axis=-1)[iu])) - 3.0)
            # RVO2's reachedGoal: every agent within one radius of its goal.
            if done[name] is None and np.all(np.sum((p - goals) ** 2, axis=1) <= 1.5 ** 2):
                done[name] = step
        if all(done.values()):
            break
    return done, gaps


def test_circle_small():
    """50 agents on a 50 m circle: both arrive; arrival time and worst overlap are alike."""
    done, gaps = _run_circle(50, 50.0, 3000, jitter=0.05)
    assert done["rvo2"] is not None and done["covmj"] is not None
    # Rollouts diverge chaotically in the central jam (measured 998 vs 726 steps, and 906 vs 793
    # with another jitter), so the arrival times agree only roughly; without jitter, and for
    # sparser circles, both stay deadlocked in a symmetric ring.
    assert abs(done["covmj"] - done["rvo2"]) <= 0.4 * done["rvo2"]
    assert gaps["rvo2"] < 0  # RVO2 overlaps in its own example
    assert gaps["covmj"] >= gaps["rvo2"] - 0.05


@pytest.mark.slow
def test_circle_example_250():
    done, gaps = _run_circle(250, 200.0, 8000, jitter=0.05)
    assert done["rvo2"] is not None and done["covmj"] is not None
    assert abs(done["covmj"] - done["rvo2"]) <= 0.5 * done["rvo2"]
    assert gaps["covmj"] >= gaps["rvo2"] - 0.25  # measured -0.76 m vs RVO2 -0.64 m


def test_dense_rollout_min_separation_matches_rvo2():
    """A jammed 60-agent swap: RVO2 overlaps too; the worst overlap agrees (an aggregate)."""
    rng = np.random.default_rng(1)
    n, half = 60, 6.0
    r = f32(rng.uniform(0.15, 0.3, n))
    pts: list[np.ndarray] = []
    while len(pts) < n:
        p = rng.uniform(-half, half, 2)
        if all(np.linalg.norm(p - q) >= r[len(pts)] + r[k] + 0.05 for k, q in enumerate(pts)):
            pts.append(p)
    pos = f32(pts)
    goals = -pos[rng.permutation(n)]
    sim = pyrvo.RVOSimulator(0.1, 3.0, 10, 2.0, 2.0, 0.3, 1.0)
    for i in range(n):
        sim.add_agent((pos[i, 0], pos[i, 1]), 3.0, 10, 2.0, 2.0, float(r[i]), 1.0, (0.0, 0.0))
    vel = np.zeros_like(pos)
    R = r[:, None] + r[None, :]
    iu = np.triu_indices(n, 1)
    worst = {"rvo2": np.inf, "covmj": np.inf}
    for _ in range(400):
        p_r = np.array([[sim.get_agent_position(i).x, sim.get_agent_position(i).y] for i in range(n)])
        d = goals - p_r
        pref_r = d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1.0)
        for i in range(n):
            sim.set_agent_pref_velocity(i, (pref_r[i, 0], pref_r[i, 1]))
        sim.do_step()
        d = goals - pos
        vel = orca.solve(pos, vel, d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1.0), r,
                         1.0, time_horizon=2.0, time_step=0.1, neighbor_dist=3.0, max_neighbors=10)
        pos = pos + vel * 0.1
        p_r = np.array([[sim.get_agent_position(i).x, sim.get_agent_position(i).y] for i in range(n)])
        for name, p in (("rvo2", p_r), ("covmj", pos)):
            g = np.linalg.norm(p[:, None] - p[None], axis=-1) - R
            worst[name] = min(worst[name], float(g[iu].min()))
    assert worst["rvo2"] < 0  # RVO2 itself overlaps in this jam
    assert abs(worst["covmj"] - worst["rvo2"]) < 5e-3
