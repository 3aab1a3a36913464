"""The tick's scalable pieces give what the (n, n) / per-robot versions they replace gave."""

from __future__ import annotations

import math

import numpy as np

import covmj
from covmj.control import orca, taxonomy
from covmj.placement import _Placed
from covmj.sim import Simulation


def test_all_s_ahv_polygons_turned_at_once_equal_each_one_turned_alone():
    sim = Simulation(covmj.load_scenario("sweeping"), seed=0, duration=0.1)
    n = sim.world.n
    yaw = np.random.default_rng(0).uniform(-4.0, 4.0, n)
    turned = sim.control.setup.rotated(yaw)
    assert sim.control.setup.body_polygons
    alone: list = [None] * n
    for i, body in sim.control.setup.body_polygons.items():
        alone[i] = body.rotated(float(yaw[i]))
        np.testing.assert_array_equal(turned.lines[turned.start[i]:turned.start[i + 1]], alone[i].lines)
    for i in set(range(n)) - set(sim.control.setup.body_polygons):
        assert turned.start[i] == turned.start[i + 1]  # holonomic agents: no velocity polygon
    # the kernel receives the same bits as from the polygons themselves
    p, zeros = sim.control.setup.parameters, np.zeros((n, 2))
    from_polygons = orca.pack_state(p, zeros, zeros, zeros, velocity_polygons=alone)
    stacked = orca.pack_state(p, zeros, zeros, zeros, velocity_polygons=turned)
    np.testing.assert_array_equal(stacked.vc_lines, from_polygons.vc_lines)
    np.testing.assert_array_equal(stacked.vc_start, from_polygons.vc_start)


def test_cooperation_blocks_give_the_matrix_and_alpha_of_the_dense_version():
    n = 7
    coop, dense = taxonomy.Cooperation(n), np.ones((n, n), dtype=bool)
    assert coop.uniform and taxonomy.responsibility(coop) == 0.5 and not coop.non_reactive().any()
    for key in [(np.array([5, 6]), slice(None)), (2, np.array([0, 1, 3])), np.ix_(np.array([0, 1]), np.array([4]))]:
        coop[key] = False  # the edits the behaviours make (obstacles, recharging, sweeping)
        dense[key] = False
    np.testing.assert_array_equal(coop.matrix(), dense)
    np.testing.assert_array_equal(taxonomy.responsibility(coop), taxonomy.responsibility(dense))
    np.testing.assert_array_equal(coop.non_reactive(), ~dense.any(axis=1))
    assert all(coop[i, j] == dense[i, j] for i in range(n) for j in range(n))


def test_start_placement_grid_answers_as_the_scan_over_all_discs():
    rng = np.random.default_rng(3)
    placed, discs = _Placed(), []
    for _ in range(300):
        x, y, r = rng.uniform(0, 6), rng.uniform(0, 6), rng.uniform(0.03, 0.3)
        scan = all(math.hypot(x - px, y - py) >= r + pr + 0.01 for px, py, pr in discs)
        assert placed.clear(x, y, r) == scan
        if scan:
            placed.append((x, y, r))
            discs.append((x, y, r))
    assert len(discs) > 50
