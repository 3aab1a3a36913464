"""The evasion planner against non-cooperative agents (covmj.control.orca.evasion, orca's evasion_horizon).

Contact times are checked against closed forms and against a dense time sampling of the same plan;
the planner's choices against situations whose answer is clear by geometry.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from covmj.control import orca
from covmj.control.orca import evasion as ev
from covmj.geometry import convex_polygon

SQUARE = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]])


def inset_lines(vertices: np.ndarray, margin: float) -> np.ndarray:
    lines = convex_polygon(vertices, "square").lines
    lines[:, 0] -= lines[:, 3] * margin
    lines[:, 1] += lines[:, 2] * margin
    return lines


def plan_contact_time(px, py, ux, uy, pos, vel, radii, n, inset, horizon):
    """The first contact (s, ``horizon`` if none sooner) with non-cooperative agents: the planner's score."""
    return min(ev.contact_time(px, py, ux, uy, pos, vel, radii, np.ones(n), n, inset, horizon, False), horizon)


def sampled_contact(p, u, others, vels, radii, inset, horizon, dt=1e-4):
    """The plan of ``contact_time``, stepped densely: first t with a centre distance below the radius."""
    t_stop = min(ev.time_to_border(p[0], p[1], u[0], u[1], inset), horizon)
    for t in np.arange(0.0, horizon, dt):
        me = p + u * min(t, t_stop)
        for o, v, r in zip(others, vels, radii):
            if np.linalg.norm(me - (o + v * t)) < r:
                return t
    return horizon


def test_first_contact_head_on_closed_form() -> None:
    # Gap 1 m closing at 0.5 m/s with combined radius 0.2: contact after (1 - 0.2) / 0.5 = 1.6 s.
    assert ev.first_contact(1.0, 0.0, -0.5, 0.0, 0.2, 10.0) == pytest.approx(1.6)
    assert ev.first_contact(1.0, 0.0, -0.5, 0.0, 0.2, 1.5) == math.inf  # later than the duration
    assert ev.first_contact(1.0, 0.0, 0.5, 0.0, 0.2, 10.0) == math.inf  # separating
    assert ev.first_contact(1.0, 0.3, -0.5, 0.0, 0.2, 10.0) == math.inf  # passes 0.3 m abeam
    assert ev.first_contact(0.1, 0.0, 0.0, 0.0, 0.2, 10.0) == 0.0  # already in contact


def test_time_to_border_of_the_inset_square() -> None:
    inset = inset_lines(SQUARE, 0.1)
    assert ev.time_to_border(1.0, 1.0, 0.0, 0.2, inset) == pytest.approx((1.9 - 1.0) / 0.2)
    assert ev.time_to_border(1.0, 1.0, -0.3, -0.4, inset) == pytest.approx(0.9 / 0.4)
    assert ev.time_to_border(1.0, 1.0, 0.0, 0.0, inset) == math.inf
    assert ev.time_to_border(1.0, 0.05, 0.0, -0.1, inset) == 0.0  # outside already, moving out
    assert ev.time_to_border(1.0, 1.0, 0.0, 1.0, np.zeros((0, 4))) == math.inf  # no border


@settings(max_examples=60, deadline=None)
@given(st.floats(0.3, 1.7), st.floats(0.3, 1.7), st.floats(-0.2, 0.2), st.floats(-0.2, 0.2),
       st.lists(st.tuples(st.floats(0.0, 2.0), st.floats(0.0, 2.0), st.floats(-0.2, 0.2), st.floats(-0.2, 0.2)),
                min_size=1, max_size=3))
def test_plan_contact_time_matches_dense_sampling(px, py, ux, uy, others) -> None:
    p = np.array([px, py])
    u = np.array([ux, uy])
    pos = np.array([[o[0], o[1]] for o in others])
    vel = np.array([[o[2], o[3]] for o in others])
    radii = np.full(len(others), 0.1)
    inset = inset_lines(SQUARE, 0.05)
    assume(np.all(np.linalg.norm(pos - p, axis=1) >= 0.1))  # contact at t = 0: the closed-form test
    got = plan_contact_time(px, py, ux, uy, pos, vel, radii, len(others), inset, 4.0)
    want = sampled_contact(p, u, pos, vel, radii, inset, 4.0)
    assert got == pytest.approx(want, abs=2e-3)


def _target(p, pref, vmax, others, vels, radii, horizon=12.0, margin=0.037, co=(), co_vels=(), co_radii=(),
            co_horizon=0.0):
    co_pos = np.asarray(co, float).reshape(-1, 2)
    return np.array(ev.evasion_target(p[0], p[1], pref[0], pref[1], vmax, np.asarray(others, float),
                                      np.asarray(vels, float), np.asarray(radii, float), len(others),
                                      inset_lines(SQUARE, margin), horizon, co_pos,
                                      np.asarray(co_vels, float).reshape(-1, 2), np.asarray(co_radii, float),
                                      np.full(len(co_pos), 0.5), len(co_pos), co_horizon))


def test_a_safe_preferred_velocity_is_kept() -> None:
    # The obstacle climbs 1 m to the side: nothing to evade.
    got = _target([0.5, 1.0], [0.05, -0.02], 0.13, [[1.5, 0.2]], [[0.0, 0.12]], [0.14])
    np.testing.assert_array_equal(got, [0.05, -0.02])


def test_a_robot_in_front_of_an_obstacle_leaves_its_strip_instead_of_running_ahead() -> None:
    # An obstacle climbs at 0.12 m/s straight at a robot 0.5 m above it that wants to stay put (robot top
    # speed 0.13 m/s). Running ahead ends at the top border: the planner must step sideways.
    got = _target([1.0, 1.0], [0.0, 0.0], 0.13, [[1.0, 0.5]], [[0.0, 0.12]], [0.14])
    assert abs(got[0]) > 0.0
    # ... and the plan it picked has no contact within the horizon.
    t = plan_contact_time(1.0, 1.0, got[0], got[1], np.array([[1.0, 0.5]]), np.array([[0.0, 0.12]]),
                          np.array([0.14]), 1, inset_lines(SQUARE, 0.037), 12.0)
    assert t == 12.0


def test_a_robot_in_a_corner_escapes_away_from_the_wall() -> None:
    # Top-left corner, obstacle coming up the left wall: the only way out is to the right.
    got = _target([0.06, 1.6], [0.0, 0.0], 0.13, [[0.15, 1.0]], [[0.0, 0.12]], [0.14])
    assert got[0] > 0.02
    t = plan_contact_time(0.06, 1.6, got[0], got[1], np.array([[0.15, 1.0]]), np.array([[0.0, 0.12]]),
                          np.array([0.14]), 1, inset_lines(SQUARE, 0.037), 12.0)
    assert t == 12.0
    # Staying put in the corner is hit once the obstacle gets there.
    stay = plan_contact_time(0.06, 1.6, 0.0, 0.0, np.array([[0.15, 1.0]]), np.array([[0.0, 0.12]]),
                             np.array([0.14]), 1, inset_lines(SQUARE, 0.037), 12.0)
    assert stay < 6.0


def test_orca_without_non_cooperative_neighbours_ignores_the_planner() -> None:
    rng = np.random.default_rng(3)
    pos = rng.uniform(0.2, 1.8, (12, 2))
    vel = rng.uniform(-0.1, 0.1, (12, 2))
    pref = rng.uniform(-0.13, 0.13, (12, 2))
    kw = dict(time_horizon=1.5, time_step=0.05, neighbor_dist=1.0, max_neighbors=10, mission_space=SQUARE,
              responsibility=np.full((12, 12), 0.5) - 0.5 * np.eye(12))
    base = orca.solve(pos, vel, pref, 0.05, 0.13, **kw)
    planned = orca.solve(pos, vel, pref, 0.05, 0.13, evasion_horizon=12.0, **kw)
    np.testing.assert_array_equal(base, planned)


def test_orca_with_evasion_steers_a_robot_out_of_an_obstacle_strip() -> None:
    # Robot 0 stands 0.4 m in front of obstacle 1, which ignores it (α_10 = 0) and climbs at 0.12 m/s.
    pos = np.array([[1.0, 1.5], [1.0, 1.1]])
    vel = np.array([[0.0, 0.0], [0.0, 0.12]])
    pref = np.zeros((2, 2))
    alpha = np.array([[0.0, 1.0], [0.0, 0.0]])
    kw = dict(time_horizon=1.5, time_step=0.05, neighbor_dist=1.0, max_neighbors=10, mission_space=SQUARE,
              responsibility=alpha)
    plain = orca.solve(pos, vel, pref, 0.052, 0.13, **kw)[0]
    evading = orca.solve(pos, vel, pref, 0.052, 0.13, evasion_horizon=12.0, **kw)[0]
    assert abs(plain[0]) < 1e-9  # ORCA alone: no sideways step (the contact is beyond τ)
    assert abs(evading[0]) > 0.03  # with the planner: sideways


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan")])
def test_evasion_horizon_must_be_positive(bad: float) -> None:
    with pytest.raises(ValueError, match="evasion_horizon"):
        orca.solve(np.zeros((1, 2)), np.zeros((1, 2)), np.zeros((1, 2)), 0.1, 0.1, time_horizon=1.0,
                   time_step=0.1, neighbor_dist=1.0, max_neighbors=1, evasion_horizon=bad)


def test_first_approach_counts_a_packed_neighbour_only_while_closing_in() -> None:
    # Already closer than the combined radius 0.2: blocked at once when driving into it, never when leaving.
    assert ev.first_approach(0.15, 0.0, -0.1, 0.0, 0.2, 5.0) == 0.0
    assert ev.first_approach(0.15, 0.0, 0.1, 0.0, 0.2, 5.0) == math.inf
    assert ev.first_approach(1.0, 0.0, -0.5, 0.0, 0.2, 10.0) == pytest.approx(1.6)  # else first_contact


def test_contact_time_halves_the_closing_with_a_reciprocating_neighbour() -> None:
    # A still neighbour 0.5 m ahead, combined radius 0.1, approached at 0.1 m/s: contact after 4 s if it
    # stood still; with α = 0.5 it gives way by half, so 8 s.
    t = ev.contact_time(1.0, 1.0, 0.1, 0.0, np.array([[1.5, 1.0]]), np.zeros((1, 2)), np.array([0.1]),
                        np.array([0.5]), 1, inset_lines(SQUARE, 0.037), 20.0, True)
    assert t == pytest.approx(8.0)
    assert ev.contact_time(1.0, 1.0, -0.1, 0.0, np.array([[1.5, 1.0]]), np.zeros((1, 2)), np.array([0.1]),
                           np.array([0.5]), 1, inset_lines(SQUARE, 0.037), 20.0, True) == math.inf


def test_cooperative_neighbours_steer_the_planner_to_a_free_way_out() -> None:
    # An obstacle climbs straight at a robot that wants to stay put; stepping out up-left or up-right are
    # both safe from it, and alone the planner picks the up-left one (the first of the nearest). A
    # cooperative neighbour stands just up-left: counting it, the planner steps out up-right instead.
    me, obstacle, neighbour = [1.0, 1.0], [[1.0, 0.5]], [[0.943, 1.139]]
    args = (me, [0.0, 0.0], 0.13, obstacle, [[0.0, 0.12]], [0.1])
    alone = _target(*args, margin=0.05)
    assert alone[0] < 0.0 < alone[1]
    counted = _target(*args, margin=0.05, co=neighbour, co_vels=[[0.0, 0.0]], co_radii=[0.1], co_horizon=4.0)
    assert counted[0] > 0.0 and counted[1] > 0.0
    # With co_horizon = 0 the neighbour does not count.
    np.testing.assert_array_equal(_target(*args, margin=0.05, co=neighbour, co_vels=[[0.0, 0.0]], co_radii=[0.1]),
                                  alone)


def test_orca_evasion_cooperative_keeps_an_evader_from_driving_into_its_neighbour() -> None:
    # The scene above through ORCA: robot 0, cooperative robot 1 up-left of it, obstacle 2 ignoring both.
    pos = np.array([[1.0, 1.0], [0.943, 1.139], [1.0, 0.5]])
    vel = np.array([[0.0, 0.0], [0.0, 0.0], [0.0, 0.12]])
    pref = np.zeros((3, 2))
    alpha = np.array([[0.0, 0.5, 1.0], [0.5, 0.0, 1.0], [0.0, 0.0, 0.0]])
    kw = dict(time_horizon=1.5, time_step=0.05, neighbor_dist=1.0, max_neighbors=10, mission_space=SQUARE,
              responsibility=alpha, evasion_horizon=12.0)
    alone = orca.solve(pos, vel, pref, 0.05, 0.13, **kw)
    counted = orca.solve(pos, vel, pref, 0.05, 0.13, evasion_cooperative=4.0, **kw)
    assert alone[0, 0] < 0.0  # toward robot 1 (ORCA slows it down)
    assert counted[0, 0] > 0.03  # away from it
    np.testing.assert_array_equal(counted[1:], alone[1:])  # robot 1's plan is safe: nothing to evade


@pytest.mark.parametrize("bad", [-1.0, float("nan")])
def test_evasion_cooperative_must_be_non_negative(bad: float) -> None:
    with pytest.raises(ValueError, match="evasion_cooperative"):
        orca.solve(np.zeros((1, 2)), np.zeros((1, 2)), np.zeros((1, 2)), 0.1, 0.1, time_horizon=1.0,
                   time_step=0.1, neighbor_dist=1.0, max_neighbors=1, evasion_horizon=2.0, evasion_cooperative=bad)
