"""covmj.control.orca without RVO2: golden cases, extensions, kinematic crowds, the QP reference, bad input."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from shapely.geometry import Point, Polygon

from covmj import geometry
from covmj.control import orca
from covmj.control.orca.inputs import checked_state
from covmj.control.orca.reference import reference_lines

KW = dict(time_horizon=2.0, time_step=0.1, neighbor_dist=10.0, max_neighbors=10)


def _det(d, x):
    return d[..., 0] * x[..., 1] - d[..., 1] * x[..., 0]


# ------------------------------------------------------------------------------------ golden cases

GOLDEN = [  # from pyrvo (RVO2 2.0.3): r = 0.5 each, τ = 2, Δt = 0.1, vmax = 1, v_pref = v
    ("head-on", [[0, 0], [2, 0]], [[1, 0], [-1, 0]], (-0.8660254, 0.5), (0.75, -0.4330127),
     (0.75, -0.4330127)),
    ("overlap", [[0, 0], [0.8, 0]], [[0.2, 0], [0, 0]], (0, 1), (-0.9, 0), (-0.9, 0)),
    ("cutoff", [[0, 0], [4, 0]], [[0, 0], [-0.5, 0]], (0, 1), (0.5, 0), (0, 0)),
]


@pytest.mark.parametrize("name,pos,vel,d,p,v_new", GOLDEN, ids=[g[0] for g in GOLDEN])
def test_golden_cases(name, pos, vel, d, p, v_new):
    info = orca.solve_with_info(pos, vel, vel, 0.5, 1.0, **KW)
    points, dirs = info.agent_lines(0)
    assert points.shape == (1, 2)
    np.testing.assert_allclose(dirs[0], d, atol=1e-6)
    np.testing.assert_allclose(points[0], p, atol=1e-6)
    np.testing.assert_allclose(info.velocities[0], v_new, atol=1e-6)
    # The pure line function gives the same half-plane.
    q, e = orca.orca_line(np.subtract(pos[1], pos[0]), np.subtract(vel[0], vel[1]), vel[0], 1.0,
                          time_horizon=2.0, time_step=0.1)
    np.testing.assert_allclose(np.r_[q, e], np.r_[p, d], atol=1e-6)


def test_linear_programs_small_cases():
    # One line y >= 0.5 (point (0, 0.5), direction (1, 0)): optimum of v_opt = 0 is (0, 0.5).
    lines = [[0.0, 0.5, 1.0, 0.0]]
    fail, v = orca.linear_program2(lines, 1.0, [0.0, 0.0])
    assert fail == 1
    np.testing.assert_allclose(v, [0.0, 0.5])
    # Add y <= 0.2: infeasible at line 1; LP3 then minimises the larger violation -> y = 0.35.
    lines.append([0.0, 0.2, -1.0, 0.0])
    fail, v = orca.linear_program2(lines, 1.0, [0.0, 0.0])
    assert fail == 1
    v3 = orca.linear_program3(lines, 0, fail, 1.0, v)
    np.testing.assert_allclose(v3[1], 0.35, atol=1e-9)
    assert orca.linear_program1([[0.0, 2.0, 1.0, 0.0]], 0, 1.0, [0.0, 0.0]) is None


# -------------------------------------------------------------------------------------- degenerate


def test_degenerate_inputs():
    empty = orca.solve(np.zeros((0, 2)), np.zeros((0, 2)), np.zeros((0, 2)), [], [], **KW)
    assert empty.shape == (0, 2)
    one = orca.solve([[1.0, 2.0]], [[0.0, 0.0]], [[3.0, 4.0]], [0.3], [1.0], **KW)
    np.testing.assert_allclose(one, [[0.6, 0.8]])  # pref clipped to the speed disc
    # Coincident agents at rest: no NaN, pushed apart in opposite directions.
    info = orca.solve_with_info([[0.0, 0.0], [0.0, 0.0]], np.zeros((2, 2)), np.zeros((2, 2)), 0.5,
                                1.0, **KW)
    v = info.velocities
    assert np.all(np.isfinite(v))
    assert v[0] @ v[1] < 0 and np.linalg.norm(v[0] - v[1]) > 1.0
    # Zero speed and zero radius are valid.
    z = orca.solve([[0.0, 0.0], [1.0, 0.0]], np.zeros((2, 2)), [[1.0, 0.0], [-1.0, 0.0]], 0.0, 0.0,
                   **KW)
    np.testing.assert_array_equal(z, 0.0)


# ----------------------------------------------------------------------------- responsibility


def test_ignored_agent_takes_no_neighbour_slot():
    pos = [[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]]
    vel = [[0.5, 0.0], [0.0, 0.0], [0.0, 0.0]]
    alpha = np.full((3, 3), 0.5)
    alpha[0, 1] = 0.0
    info = orca.solve_with_info(pos, vel, vel, 0.2, 1.0, time_horizon=2.0, time_step=0.1,
                                neighbor_dist=5.0, max_neighbors=1, responsibility=alpha)
    assert list(info.neighbors[0, :info.num_neighbors[0]]) == [2]
    assert list(info.neighbors[1, :info.num_neighbors[1]]) == [0]
    # A scalar α scales the point's offset u from v_A.
    for a in (0.25, 1.0):
        inf_a = orca.solve_with_info(pos, vel, vel, 0.2, 1.0, time_horizon=2.0, time_step=0.1,
                                     neighbor_dist=5.0, max_neighbors=1, responsibility=a)
        q, d = orca.orca_line([1.0, 0.0], [0.5, 0.0], [0.5, 0.0], 0.4, time_horizon=2.0,
                              time_step=0.1, responsibility=a)
        np.testing.assert_allclose(inf_a.line_points[0, 0], q, atol=1e-12)
        u = (q - vel[0]) / a
        np.testing.assert_allclose(inf_a.line_points[0, 0], np.array(vel[0]) + a * u)
    none = orca.solve_with_info(pos, vel, vel, 0.2, 1.0, time_horizon=2.0, time_step=0.1,
                                neighbor_dist=5.0, max_neighbors=4, responsibility=0.0)
    assert np.all(none.num_neighbors == 0)


def test_full_responsibility_avoids_a_straight_driver():
    """α_ij = 1, α_ji = 0: j drives straight through, i alone clears it."""
    r = np.array([0.3, 0.3])
    pos = np.array([[-5.0, 0.05], [5.0, 0.0]])
    goals = np.array([[5.0, 0.05], [-5.0, 0.0]])
    alpha = np.array([[0.0, 1.0], [0.0, 0.0]])
    vel = np.zeros((2, 2))
    dt, min_gap = 0.1, np.inf
    for _ in range(200):
        d = goals - pos
        pref = d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1.0)
        vel = orca.solve(pos, vel, pref, r, [1.5, 1.0], time_horizon=3.0, time_step=dt,
                         neighbor_dist=8.0, max_neighbors=5, responsibility=alpha)
        np.testing.assert_allclose(vel[1], pref[1], atol=1e-12)  # j never deviates
        pos = pos + vel * dt
        min_gap = min(min_gap, np.linalg.norm(pos[0] - pos[1]) - 0.6)
    assert min_gap >= -1e-6
    assert np.linalg.norm(pos[0] - goals[0]) < 0.2  # and i still gets there


# ------------------------------------------------------------------------------ kinematic crowds


def _crowd(seed, n, half, r_lo=0.15, r_hi=0.3, inside=None):
    rng = np.random.default_rng(seed)
    r = rng.uniform(r_lo, r_hi, n)
    pos: list[np.ndarray] = []
    while len(pos) < n:
        p = rng.uniform(-half, half, 2)
        if inside is not None and not inside(p, r[len(pos)]):
            continue
        if all(np.linalg.norm(p - q) >= r[len(pos)] + r[k] + 0.05 for k, q in enumerate(pos)):
            pos.append(p)
    return rng, np.array(pos), r


def _pref(pos, goals, speed):
    d = goals - pos
    norm = np.linalg.norm(d, axis=1, keepdims=True)
    return np.where(norm > speed, d / np.maximum(norm, 1e-12) * speed, d)


def test_feasible_crowd_never_overlaps():
    """While every LP2 is feasible ORCA is collision-free: check it over 1000 steps."""
    rng, pos, r = _crowd(0, 25, 5.0)
    goals = -pos[rng.permutation(len(pos))]
    vel = np.zeros_like(pos)
    R = r[:, None] + r[None, :]
    iu = np.triu_indices(len(pos), 1)
    min_gap, lp3 = np.inf, 0
    for _ in range(1000):
        info = orca.solve_with_info(pos, vel, _pref(pos, goals, 0.3), r, 1.0, time_horizon=2.0,
                                    time_step=0.1, neighbor_dist=4.0, max_neighbors=15)
        vel = info.velocities
        lp3 += int(info.used_lp3.sum())
        pos = pos + vel * 0.1
        gap = np.linalg.norm(pos[:, None] - pos[None], axis=-1) - R
        min_gap = min(min_gap, gap[iu].min())
    assert lp3 == 0
    assert min_gap >= -1e-6
    assert np.mean(np.linalg.norm(pos - goals, axis=1) < 0.3) > 0.9


def test_dense_crowd_overlaps_only_after_a_violated_line():
    """Dense swap (α = 0.5): a pair that both kept their mutual half-planes never starts to overlap.

    In jams the half-planes conflict and LP3 lets some be violated, so RVO2 itself overlaps
    (by ~1-2 cm here, identically to RVO2: see test_orca_rvo2); every overlap onset must be traced
    to a violated line of the pair or a missing one.
    """
    rng, pos, r = _crowd(1, 60, 6.0)
    goals = -pos[rng.permutation(len(pos))]
    vel = np.zeros_like(pos)
    n = len(pos)
    R = r[:, None] + r[None, :]
    onsets = explained = 0
    gap = np.linalg.norm(pos[:, None] - pos[None], axis=-1) - R
    for _ in range(1000):
        info = orca.solve_with_info(pos, vel, _pref(pos, goals, 1.0), r, 1.0, time_horizon=2.0,
                                    time_step=0.1, neighbor_dist=3.0, max_neighbors=10)
        vel = info.velocities
        # keeps[i, j]: i has a line for j and its new velocity satisfies it.
        keeps = np.zeros((n, n), dtype=bool)
        for i in range(n):
            k = info.num_neighbors[i]
            j = info.neighbors[i, :k]
            h = info.num_hard_lines[i]
            p = info.line_points[i, h:h + k]
            d = info.line_directions[i, h:h + k]
            keeps[i, j] = _det(d, vel[i] - p) >= -1e-9
        pos = pos + vel * 0.1
        new_gap = np.linalg.norm(pos[:, None] - pos[None], axis=-1) - R
        start = (gap >= 0) & (new_gap < -1e-9)
        np.fill_diagonal(start, False)
        onsets += int(start.sum())
        explained += int((start & ~(keeps & keeps.T)).sum())
        gap = new_gap
    assert onsets > 0  # the scene is dense enough to jam
    assert explained == onsets


def test_agents_stay_inside_the_mission_space():
    hexagon = np.array([[np.cos(a), np.sin(a)] for a in np.linspace(0, 2 * np.pi, 7)[:-1]]) * 4.0
    poly = Polygon(hexagon[::-1])  # clockwise on purpose

    def inside(p, rad):
        return poly.buffer(-rad - 0.02).contains(Point(p))

    rng, pos, r = _crowd(2, 40, 3.5, inside=inside)
    goals = rng.uniform(-8, 8, (len(pos), 2))  # mostly outside: agents press on the border
    vel = np.zeros_like(pos)
    verts = np.asarray(poly.exterior.coords)[:-1][::-1]  # CCW
    a, b = verts, np.roll(verts, -1, axis=0)
    e = (b - a) / np.linalg.norm(b - a, axis=1, keepdims=True)
    worst = np.inf
    for step in range(400):
        if step % 100 == 0:
            goals = rng.uniform(-8, 8, (len(pos), 2))
        vel = orca.solve(pos, vel, _pref(pos, goals, 1.0), r, 1.0, time_horizon=2.0, time_step=0.1,
                         neighbor_dist=3.0, max_neighbors=10, mission_space=poly,
                         time_horizon_obst=1.0)
        pos = pos + vel * 0.1
        dist = e[None, :, 0] * (pos[:, None, 1] - a[None, :, 1]) - e[None, :, 1] * (
            pos[:, None, 0] - a[None, :, 0])
        worst = min(worst, float((dist - r[:, None]).min()))
    assert worst >= -1e-6
    assert worst < 0.05  # they really reached the border


def test_border_line_construction():
    square = [[0, 0], [4, 0], [4, 4], [0, 4]]
    info = orca.solve_with_info([[0.5, 2.0], [3.0, 3.95]], np.zeros((2, 2)), [[-1.0, 0], [0, 1.0]],
                                0.2, [1.0, 2.0], time_horizon=2.0, time_step=0.1, neighbor_dist=0.1,
                                max_neighbors=0, mission_space=square, time_horizon_obst=1.0)
    # Agent 0: left edge at distance 0.5 < τ_obst·vmax + r = 1.2; it may approach at (0.5-0.2)/1.
    assert info.num_hard_lines[0] == 1
    np.testing.assert_allclose(info.velocities[0], [-0.3, 0.0], atol=1e-12)
    # Agent 1: 0.05 from the top edge (< r): pushed back to r within one step; the right edge (1.0
    # away) is in range 2·1 + 0.2, the others are not.
    assert info.num_hard_lines[1] == 2
    np.testing.assert_allclose(info.velocities[1], [0.0, -(0.2 - 0.05) / 0.1], atol=1e-12)


# ------------------------------------------------------------------------- velocity constraints


def test_border_radii_set_the_distance_kept_from_the_border():
    # One agent driving into the left edge: it stops at its border radius, not at its agent radius.
    square = [[0, 0], [4, 0], [4, 4], [0, 4]]
    pos, vel = np.array([[1.0, 2.0]]), np.zeros((1, 2))
    for border_radius in (0.5, 0.2):
        p = pos.copy()
        v = vel.copy()
        for _ in range(200):
            v = orca.solve(p, v, [[-1.0, 0.0]], 0.5, 1.0, time_horizon=2.0, time_step=0.05, neighbor_dist=3.0,
                           max_neighbors=10, mission_space=square, time_horizon_obst=0.5,
                           border_radii=border_radius)
            p = p + v * 0.05
        assert p[0, 0] == pytest.approx(border_radius, abs=1e-3)
    # Default: the agent radius, as before.
    line_default = orca.solve_with_info(pos, vel, [[-1.0, 0]], 0.5, 1.0, time_horizon=2.0, time_step=0.1,
                                        neighbor_dist=3.0, max_neighbors=10, mission_space=square)
    line_same = orca.solve_with_info(pos, vel, [[-1.0, 0]], 0.5, 1.0, time_horizon=2.0, time_step=0.1,
                                     neighbor_dist=3.0, max_neighbors=10, mission_space=square, border_radii=0.5)
    np.testing.assert_array_equal(line_default.line_points, line_same.line_points)
    with pytest.raises(ValueError, match="border_radii"):
        orca.solve(pos, vel, [[-1.0, 0]], 0.5, 1.0, time_horizon=2.0, time_step=0.1, neighbor_dist=3.0,
                   max_neighbors=10, mission_space=square, border_radii=-0.1)


def _top_edge_squeeze(y0: float, y1: float) -> tuple[np.ndarray, np.ndarray, dict]:
    """Agent 0 (r = 0.5) stands at height y0 below the top edge of a 4 m square; agent 1 drives up into it from
    y1 at 1 m/s and ignores it (α_10 = 0, α_01 = 1). Returns positions, velocities, solve's keywords."""
    pos = np.array([[2.0, y0], [2.0, y1]])
    vel = np.array([[0.0, 0.0], [0.0, 1.0]])
    alpha = np.array([[0.0, 1.0], [0.0, 0.0]])
    kw = dict(time_horizon=2.0, time_step=0.1, neighbor_dist=3.0, max_neighbors=10,
              mission_space=[[0, 0], [4, 0], [4, 4], [0, 4]], time_horizon_obst=0.5, responsibility=alpha)
    return pos, vel, kw


def test_virtual_border_gives_way_to_a_non_cooperative_agent():
    # Agent 0 sits on the top edge (its footprint touches it).
    pos, vel, kw = _top_edge_squeeze(3.5, 2.85)
    hard = orca.solve_with_info(pos, vel, np.zeros((2, 2)), 0.5, 0.5, **kw)
    soft = orca.solve_with_info(pos, vel, np.zeros((2, 2)), 0.5, 0.5, border_hard=False, **kw)
    assert hard.used_lp3[0] and soft.used_lp3[0]
    # With a wall the agent must stay below the border line: n_in·v >= (r - dist)/τ_obst = 0.
    assert hard.velocities[0, 1] <= 1e-9
    # A virtual border lets it move up, out of the way: it penetrates the agent line less.
    assert soft.velocities[0, 1] > 0.0
    assert soft.max_penetration[0] < hard.max_penetration[0]
    with pytest.raises(ValueError, match="border_hard"):
        orca.solve(pos, vel, np.zeros((2, 2)), 0.5, 0.5, border_hard="yes", **kw)


def test_virtual_border_keeps_the_centre_inside():
    # Agent 0's centre is 0.1 m from the top edge (its footprint already overhangs by 0.4 m): the footprint's
    # line is softened, the centre's stays hard: n_in·v >= (0 - 0.1)/τ_obst, so v_y <= 0.2.
    pos, vel, kw = _top_edge_squeeze(3.9, 3.1)
    soft = orca.solve_with_info(pos, vel, np.zeros((2, 2)), 0.5, 0.5, border_hard=False, **kw)
    assert soft.used_lp3[0]
    assert (soft.num_hard_lines[0], soft.num_lines[0]) == (1, 3)  # centre line (hard), footprint line, agent line
    assert soft.velocities[0, 1] == pytest.approx(0.1 / 0.5, abs=1e-9)  # up to the centre's line, no further
    assert np.hypot(*soft.velocities[0]) == pytest.approx(0.5)  # and sideways at full speed, out of the way


def test_prevalidated_polygons_give_the_same_result():
    rng = np.random.default_rng(5)
    pos = rng.uniform(-2, 2, (6, 2))
    vel = rng.uniform(-0.5, 0.5, (6, 2))
    pref = rng.uniform(-1, 1, (6, 2))
    body = np.array([[0.5, 0.0], [0.3, 0.2], [-0.5, 0.05], [-0.5, -0.05], [0.3, -0.2]])
    angles = rng.uniform(-np.pi, np.pi, 6)
    kw = dict(time_horizon=2.0, time_step=0.1, neighbor_dist=3.0, max_neighbors=10)
    plain = [body @ np.array([[np.cos(a), np.sin(a)], [-np.sin(a), np.cos(a)]]) for a in angles]
    checked = [orca.velocity_polygon(body).rotated(a) for a in angles]
    np.testing.assert_allclose(orca.solve(pos, vel, pref, 0.2, 1.0, velocity_constraints=checked, **kw),
                               orca.solve(pos, vel, pref, 0.2, 1.0, velocity_constraints=plain, **kw), atol=1e-12)
    with pytest.raises(ValueError, match="velocity_constraints\\[0\\]: expected a convex polygon"):
        orca.solve(pos, vel, pref, 0.2, 1.0, velocity_constraints=[[[0, 0], [1, 0], [0.2, 0.2], [0, 1]]] + [None] * 5,
                   **kw)


def test_velocity_polygon_is_hard_even_when_infeasible():
    rng, pos, r = _crowd(3, 40, 3.0)
    n = len(pos)
    vel = np.zeros((n, 2))
    polys = []
    for i in range(n):
        h = rng.uniform(0, 2 * np.pi)
        c, s = np.cos(h), np.sin(h)
        local = np.array([[-0.05, -0.08], [0.6, -0.15], [0.7, 0.0], [0.6, 0.15], [-0.05, 0.08]])
        polys.append(None if i % 7 == 0 else local @ np.array([[c, s], [-s, c]]))
    lp3 = 0
    for _ in range(100):
        vel = rng.uniform(-1, 1, (n, 2))  # arbitrary current velocities make conflicting lines
        info = orca.solve_with_info(pos, vel, rng.uniform(-1, 1, (n, 2)), r, 1.0, time_horizon=2.0,
                                    time_step=0.1, neighbor_dist=3.0, max_neighbors=10,
                                    velocity_constraints=polys,
                                    mission_space=[[-3.5, -3.5], [3.5, -3.5], [3.5, 3.5], [-3.5, 3.5]])
        lp3 += int(info.used_lp3.sum())
        for i, poly in enumerate(polys):
            if poly is None:
                continue
            k = info.num_strict_lines[i]
            assert k == 5
            p, d = info.line_points[i, :k], info.line_directions[i, :k]
            assert np.all(_det(d, info.velocities[i] - p) >= -1e-9), i
        pos = pos + info.velocities * 0.1
    assert lp3 > 20  # infeasible cases really occurred


# ------------------------------------------------------------------------------ the "qp" solver


def test_qp_solver_agrees_when_feasible():
    rng = np.random.default_rng(7)
    compared = feasible = 0
    for scene in range(25):
        n = int(rng.integers(2, 12))
        pos = rng.uniform(-3, 3, (n, 2))
        vmax = rng.uniform(0.8, 2.0, n)
        pref = rng.uniform(-1, 1, (n, 2)) * vmax[:, None]
        vel = pref + rng.normal(0, 0.3, (n, 2))
        r = rng.uniform(0.1, 0.4, n)
        alpha = rng.choice([0.0, 0.5, 1.0, 0.3], (n, n)) if scene % 2 else None
        kw = dict(time_horizon=rng.uniform(1, 4, n), time_step=0.1, neighbor_dist=3.0,
                  max_neighbors=int(rng.integers(1, 8)), responsibility=alpha,
                  mission_space=[[-4, -4], [4, -4], [4, 4], [-4, 4]] if scene % 3 else None)
        info = orca.solve_with_info(pos, vel, pref, r, vmax, **kw)
        ref = orca.solve(pos, vel, pref, r, vmax, solver="qp", **kw)
        alpha = kw.pop("responsibility")
        params = orca.parameters(n, r, vmax, **kw)
        state = checked_state(params, pos, vel, pref, alpha)
        for i in range(n):
            lines, nbrs = reference_lines(i, params, state)
            np.testing.assert_array_equal(info.neighbors[i, :info.num_neighbors[i]], nbrs)
            p, d = info.agent_lines(i)
            np.testing.assert_allclose(np.hstack([p, d]), lines, atol=1e-9)
            if info.used_lp3[i]:
                continue
            feasible += 1
            if not np.all(np.isfinite(ref[i])):
                continue
            compared += 1
            v, q = info.velocities[i], ref[i]
            if np.linalg.norm(v) < vmax[i] * (1 - 1e-3):
                # Inside the disc the polygonal speed limit is inactive: same unique optimum.
                np.testing.assert_allclose(v, q, atol=1e-6)
            else:
                # On the speed circle the inscribed polygon shifts the optimum; ours is never worse.
                cost_v, cost_q = np.sum((v - pref[i]) ** 2), np.sum((q - pref[i]) ** 2)
                assert cost_v <= cost_q + 1e-7
                assert np.linalg.norm(v - q) < 1e-2
    assert compared >= 0.9 * feasible and compared > 100


# ------------------------------------------------------------------------- validation, properties


def _valid():
    return dict(positions=[[0.0, 0.0], [1.0, 0.0]], velocities=np.zeros((2, 2)),
                pref_velocities=[[1.0, 0.0], [-1.0, 0.0]], radii=[0.2, 0.2], max_speeds=[1.0, 1.0],
                time_horizon=2.0, time_step=0.1, neighbor_dist=3.0, max_neighbors=5)


BAD = [
    ("positions", np.zeros((2, 3))),
    ("positions", [[0.0, np.nan], [1.0, 0.0]]),
    ("velocities", np.zeros((3, 2))),
    ("pref_velocities", [[np.inf, 0.0], [0.0, 0.0]]),
    ("radii", [-0.1, 0.2]),
    ("radii", [0.1, 0.2, 0.3]),
    ("max_speeds", [-1.0, 1.0]),
    ("time_horizon", 0.0),
    ("time_step", -0.1),
    ("time_horizon_obst", -1.0),
    ("neighbor_dist", -1.0),
    ("max_neighbors", -1),
    ("max_neighbors", 2.5),
    ("responsibility", 1.5),
    ("responsibility", np.full((3, 3), 0.5)),
    ("responsibility", [[0.5, -0.1], [0.5, 0.5]]),
    ("mission_space", [[0, 0], [2, 0], [1, 0.2], [2, 2], [0, 2]]),
    ("mission_space", [[0, 0], [1, 1]]),
    ("velocity_constraints", [None]),
    ("velocity_constraints", [[[0.1, 0.1], [1, 0.1], [1, 1]], None]),
    ("solver", "simplex"),
    ("evasion_horizon", np.ones(3)),
]


@pytest.mark.parametrize("arg,value", BAD, ids=[f"{a}-{k}" for k, (a, _) in enumerate(BAD)])
def test_invalid_input_names_the_argument(arg, value):
    kw = _valid()
    kw[arg] = value
    with pytest.raises(ValueError, match=arg):
        orca.solve(**kw)


def test_shapely_and_array_mission_space_agree():
    kw = _valid()
    sq = [[-2, -2], [2, -2], [2, 2], [-2, 2]]
    a = orca.solve(**kw, mission_space=sq)
    b = orca.solve(**kw, mission_space=Polygon(sq[::-1]))
    np.testing.assert_array_equal(a, b)




@settings(max_examples=40, deadline=None)
@given(n=st.integers(0, 8), seed=st.integers(0, 2**31 - 1), coincide=st.booleans(),
       alpha=st.sampled_from([None, 0.0, 0.5, 1.0, "matrix"]), border=st.booleans())
def test_property_valid_input_gives_finite_velocities(n, seed, coincide, alpha, border):
    rng = np.random.default_rng(seed)
    pos = np.round(rng.uniform(-2, 2, (n, 2)), 1)  # rounding creates ties and coincidences
    if coincide and n >= 2:
        pos[1] = pos[0]
    vel = np.round(rng.uniform(-1, 1, (n, 2)), 1)
    pref = rng.uniform(-2, 2, (n, 2))
    resp = rng.uniform(0, 1, (n, n)) if alpha == "matrix" else alpha
    vmax = rng.uniform(0, 2, n)
    out = orca.solve(pos, vel, pref, rng.uniform(0, 0.5, n), vmax, time_horizon=rng.uniform(0.1, 5),
                     time_step=0.1, neighbor_dist=rng.uniform(0, 4), max_neighbors=int(rng.integers(0, 6)),
                     responsibility=resp, mission_space=[[-3, -3], [3, -3], [3, 3], [-3, 3]] if border
                     else None)
    assert out.shape == (n, 2)
    assert np.all(np.isfinite(out))
    assert np.all(np.linalg.norm(out, axis=1) <= vmax + 1e-9)


@settings(max_examples=30, deadline=None)
@given(arg=st.sampled_from(["radii", "max_speeds", "time_horizon", "neighbor_dist"]),
       value=st.one_of(st.floats(max_value=-1e-3), st.just(float("nan"))))
def test_property_invalid_scalars_raise(arg, value):
    kw = _valid()
    kw[arg] = value
    with pytest.raises(ValueError, match=arg):
        orca.solve(**kw)


# ---------------------------------------------------------- parameters built once, state per tick

BODY = np.array([[0.5, 0.0], [0.3, 0.2], [-0.05, 0.05], [-0.05, -0.05], [0.3, -0.2]])
SQUARE4 = [[-4, -4], [4, -4], [4, 4], [-4, 4]]


def _turned(vertices, angle):
    c, s = np.cos(angle), np.sin(angle)
    return vertices @ np.array([[c, s], [-s, c]])


@pytest.mark.parametrize("seed", range(12))
def test_per_tick_path_equals_the_public_solve(seed):
    """Parameters built once + validated polygons each tick give exactly what the checked call gives."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 30))
    r, vmax = rng.uniform(0.05, 0.3, n), rng.uniform(0.5, 1.5, n)
    kw = dict(time_horizon=rng.uniform(0.5, 3.0, n), time_step=0.05, neighbor_dist=2.5, max_neighbors=8,
              time_horizon_obst=1.0, mission_space=SQUARE4, border_radii=0.8 * r, border_hard=bool(seed % 2),
              evasion_horizon=6.0 if seed % 3 else None)
    params = orca.parameters(n, r, vmax, **kw)
    body = orca.velocity_polygon(BODY)
    pos = rng.uniform(-3.8, 3.8, (n, 2))
    vel = np.zeros((n, 2))
    for _ in range(20):  # a short rollout: the same parameters serve every tick
        pref = rng.uniform(-1, 1, (n, 2))
        alpha = rng.choice([0.0, 0.5, 1.0], (n, n))
        yaw = rng.uniform(-np.pi, np.pi, n)
        fast = orca.new_velocities(params, pos, vel, pref, alpha, [body.rotated(a) for a in yaw])
        checked = orca.solve(pos, vel, pref, r, vmax, responsibility=alpha,
                             velocity_constraints=[_turned(BODY, a) for a in yaw], **kw)
        np.testing.assert_array_equal(fast, checked)
        info = orca.new_velocities_with_info(params, pos, vel, pref, alpha, [body.rotated(a) for a in yaw])
        np.testing.assert_array_equal(info.velocities, fast)
        vel = fast
        pos = pos + vel * 0.05


BAD_PARAMETERS = [
    ("n", dict(n=-1)),
    ("n", dict(n=2.0)),
    ("radii", dict(radii=[0.1, 0.2])),  # n = 3
    ("max_speeds", dict(max_speeds=np.nan)),
    ("time_horizon", dict(time_horizon=[1.0, 0.0, 1.0])),
    ("time_step", dict(time_step=[0.1, 0.1])),
    ("time_horizon_obst", dict(time_horizon_obst=0.0)),
    ("neighbor_dist", dict(neighbor_dist=-2.0)),
    ("max_neighbors", dict(max_neighbors=[1, 2])),
    ("mission_space", dict(mission_space=[[0, 0], [1, 0], [2, 0]])),
    ("border_radii", dict(border_radii=[0.1, -0.1, 0.1])),
    ("border_hard", dict(border_hard=1)),
    ("evasion_horizon", dict(evasion_horizon=-3.0)),
    ("solver", dict(solver="osqp")),
    ("evasion_horizon", dict(solver="qp", evasion_horizon=5.0)),  # the QP is ORCA alone
]


@pytest.mark.parametrize("field,change", BAD_PARAMETERS, ids=[f"{f}-{k}" for k, (f, _) in enumerate(BAD_PARAMETERS)])
def test_parameters_refuse_bad_fields_with_one_line(field, change):
    args = dict(n=3, radii=0.2, max_speeds=1.0, time_horizon=2.0, time_step=0.1, neighbor_dist=3.0,
                max_neighbors=5)
    args.update(change)
    with pytest.raises(ValueError, match=f"^{field}: ") as err:
        orca.parameters(**args)
    assert "\n" not in str(err.value)


def test_parameters_are_frozen_and_replaced_revalidates():
    params = orca.parameters(2, 0.2, 1.0, time_horizon=2.0, time_step=0.1, neighbor_dist=3.0, max_neighbors=5)
    with pytest.raises(AttributeError):
        params.time_step = 0.2
    assert params.replaced(solver="qp").solver == "qp"
    assert params.replaced(solver="qp").time_step == 0.1
    with pytest.raises(ValueError, match="time_step"):
        params.replaced(time_step=0.0)
    with pytest.raises(TypeError, match="obstacles"):  # static obstacles are not implemented
        orca.solve(**_valid(), obstacles=[[[0, 0], [1, 0], [1, 1]]])


def test_qp_solver_is_selected_by_the_parameters():
    """One agent whose preferred velocity leaves the speed disc along an edge normal of the QP's
    inscribed 720-gon: RVO2's LP lands on the circle, the QP on the edge (inradius cos(π/720))."""
    lp = orca.parameters(1, 0.2, 1.0, time_horizon=2.0, time_step=0.1, neighbor_dist=3.0, max_neighbors=5)
    qp = lp.replaced(solver="qp")
    normal = np.array([np.cos(np.pi / 720), np.sin(np.pi / 720)])
    state = (np.zeros((1, 2)), np.zeros((1, 2)), 5.0 * normal[None])
    np.testing.assert_allclose(orca.new_velocities(lp, *state), normal[None], atol=1e-15)
    np.testing.assert_allclose(orca.new_velocities(qp, *state), np.cos(np.pi / 720) * normal[None], atol=1e-9)
    np.testing.assert_array_equal(orca.solve(*state, 0.2, 1.0, time_horizon=2.0, time_step=0.1, neighbor_dist=3.0,
                                             max_neighbors=5, solver="qp"), orca.new_velocities(qp, *state))
    with pytest.raises(ValueError, match="solver"):
        orca.new_velocities_with_info(qp, *state)
