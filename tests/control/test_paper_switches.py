"""The scenario keys that let the paper's method run as the paper has it, each off by default:
obstacles after convergence (§4.4 as a phase-2 perturbation), no give-way while sweeping and eq. (2)
deployment of the sweeping pairs (§4.3)."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from shapely.geometry import Polygon

import covmj
from covmj.control import coverage
from covmj.control.behaviours import Coverage, PairSweepingBehaviour, PathFollower, Sweeping, Tick
from covmj.geometry import convex_polygon
from covmj.scenario import ScenarioError

SMALL = """
[scenario]
name = "small_perturbation"
duration = 16.0
[mission_space]
polygon = [[0.0, 0.0], [0.8, 0.0], [0.8, 0.8], [0.0, 0.8]]
[sensing]
noise = 0.005
[coverage]
converged_distance = 0.02
[[teams]]
name = "robots"
model = "epuck_holonomic"
count = 4
behaviour = "coverage"
start_region = [[0.05, 0.05], [0.35, 0.05], [0.35, 0.35], [0.05, 0.35]]
[[teams]]
name = "obstacles"
model = "obstacle"
count = 12
behaviour = "obstacles"
radius = 0.03
[obstacles]
rate = 1.0
speed = 0.12
start_time = 0.0
stop_time = 4.0
edge_margin = 0.05
after_convergence_of = "robots"
"""


def test_obstacles_after_convergence_start_when_the_team_converged_and_last_as_long(tmp_path: Path) -> None:
    path = tmp_path / "small.toml"
    path.write_text(SMALL)
    s = covmj.run(covmj.load_scenario(path), seed=0).summary
    converged = s["coverage_converged_at_s"]
    assert converged is not None and converged < 10.0
    m = s["metrics"]
    assert m["injection_started_at"] == converged
    assert m["obstacles_injected"] == 4  # 1 /s for stop_time - start_time = 4 s, counted from convergence
    # Every obstacle collision or none: the stream entered only in phase 2.
    assert all(e["phase"] == 2 for e in s["collisions"]["events"] if "obstacle" in e["kind"])
    before = covmj.run(covmj.load_scenario(path, obstacles={"after_convergence_of": ""}), seed=0).summary
    assert before["metrics"]["obstacles_injected"] == 4 and "injection_started_at" not in before["metrics"]
    with pytest.raises(ScenarioError, match=r"obstacles.after_convergence_of: expected the name of a coverage team"):
        covmj.load_scenario(path, obstacles={"after_convergence_of": "obstacles"})


def test_a_team_that_never_converges_sees_no_obstacle(tmp_path: Path) -> None:
    path = tmp_path / "small.toml"
    path.write_text(SMALL)
    s = covmj.run(covmj.load_scenario(path, duration=3.0), seed=0).summary
    assert s["coverage_converged_at_s"] is None
    assert s["metrics"]["obstacles_injected"] == 0 and s["metrics"]["injection_started_at"] is None


SQUARE = convex_polygon(Polygon([(0, 0), (1.2, 0), (1.2, 1.2), (0, 1.2)]), "mission_space")


def _pairs(**sweeping) -> PairSweepingBehaviour:
    return PairSweepingBehaviour("s", np.arange(4), np.full(4, 0.2), np.full(4, 0.064),
                                 Coverage(law=sweeping.pop("law", "centroid"), gain=sweeping.pop("gain", 1.0)),
                                 Sweeping(**sweeping))


def _tick(xy: np.ndarray) -> Tick:
    return Tick(t=0.0, dt=0.05, estimates=xy, poses=np.column_stack([xy, np.zeros(len(xy))]), region=SQUARE,
                rng=np.random.default_rng(0))


def test_give_way_off_leaves_everyone_cooperating() -> None:
    for give_way, expect in ((True, False), (False, True)):
        b = _pairs(give_way=give_way)
        b.followers = [PathFollower(np.array([[0.1, 0.1], [0.2, 0.1]]), 0.1, 0.03) for _ in range(4)]
        b.followers[0].index = len(b.followers[0].path)  # member 0 is done
        cooperates = np.ones((4, 4), dtype=bool)
        b.cooperation(cooperates, b.groups())
        assert cooperates[1, 0] == expect  # with give-way the others ignore the finished member


def test_deploy_by_law_is_the_coverage_law_toward_the_offset_centroid() -> None:
    xy = np.array([[0.1, 0.1], [0.3, 0.1], [0.1, 0.4], [0.3, 0.4]])
    straight = _pairs().preferred(_tick(xy))
    centroid_law = _pairs(deploy_by_law=True).preferred(_tick(xy))
    np.testing.assert_allclose(centroid_law, straight, rtol=1e-12, atol=1e-15)  # the same law, v = k (c - p)
    b = _pairs(deploy_by_law=True, law="gradient", gain=1.5)
    v = b.preferred(_tick(xy))
    state = coverage.coverage_state(xy.reshape(2, 2, 2).mean(axis=1), SQUARE)
    for m in range(4):
        j, k = divmod(m, 2)
        want = 2 * 1.5 * state.masses[j] * (state.centroids[j] + b.offsets[k] - xy[m])
        speed = np.linalg.norm(want)
        np.testing.assert_allclose(v[m], want * min(1.0, 0.2 / speed), rtol=1e-12)
