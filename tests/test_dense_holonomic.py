"""Paper §3.3 tested where it says something: a dense holonomic team that ORCA holds off its centroids.

The bound is read on every run whether or not the team converged (a team held off its centroids never meets
the convergence test, so a check on converged runs only would hold by construction).
"""

from __future__ import annotations

import numpy as np
import pytest

import covmj
from covmj.control import coverage
from covmj.geometry import convex_polygon


@pytest.mark.parametrize("seed", [0, 1])
def test_orca_binds_at_steady_state_and_the_offsets_stay_within_the_section_3_3_bound(seed: int) -> None:
    scenario = covmj.load_scenario("dense_holonomic", duration=20.0)
    result = covmj.run(scenario, seed=seed)
    # ORCA's radius of a holonomic robot here: footprint + safety margin + noise amplitude (no ε)
    r = covmj.spec("epuck_holonomic").radius + scenario.avoidance.safety_margin + scenario.sensing.noise
    offset = result.summary["metrics"]["centroid_offset"]
    assert offset["converged"] is False  # held off: the 1 cm test is never met
    assert offset["bound_m"] == pytest.approx(r, abs=1e-6) == pytest.approx(0.052)  # (r'_i + r'_j) / 2
    # Steady state: every second of the last 10 s, on true positions, the largest offset is well above the
    # 1-2 mm the team keeps without avoidance and below the bound.
    free = covmj.run(scenario, seed=seed, avoidance=False).summary["metrics"]["centroid_offset"]
    assert free["converged"] is True and free["max_m"] < 0.003
    region = convex_polygon(scenario.region, "mission_space")
    t, poses = result.series["t"], result.series["poses"]
    for at in np.arange(10.0, 20.01, 1.0):
        k = int(np.searchsorted(t, at - 1e-9))
        state = coverage.coverage_state(poses[k, :, :2].astype(float), region)
        largest = float(np.linalg.norm(state.centroids - state.points, axis=1).max())
        assert 0.005 < largest <= offset["bound_m"], (at, largest)
    assert offset["within"] is True and 0.005 < offset["max_m"] <= offset["bound_m"]
