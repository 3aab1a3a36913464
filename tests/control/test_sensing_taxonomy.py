"""Sensing noise (paper Assumption 3) and the taxonomy's responsibilities, checked against their definitions."""

from __future__ import annotations

import numpy as np
import pytest

import covmj
from covmj.control import sensing, taxonomy


def test_disc_noise_is_uniform_in_the_disc() -> None:
    rng = np.random.default_rng(0)
    offsets = sensing.disc_noise(rng, (200_000,), 0.05)
    r = np.hypot(offsets[:, 0], offsets[:, 1])
    assert r.max() <= 0.05
    # Uniform in area: P(r < a t) = t², so the mean radius is 2a/3 and the median a/√2.
    assert r.mean() == pytest.approx(2 * 0.05 / 3, rel=0.01)
    assert np.median(r) == pytest.approx(0.05 / np.sqrt(2), rel=0.01)
    assert np.abs(offsets.mean(axis=0)).max() < 5e-4  # no bias


def test_shared_and_per_observer_estimates() -> None:
    rng = np.random.default_rng(1)
    p = rng.uniform(0, 1, (5, 2))
    shared = sensing.observe(p, rng, 0.01)
    views = sensing.observe(p, rng, 0.01, shared=False)
    assert shared.shape == (5, 2) and views.shape == (5, 5, 2)
    assert np.all(np.linalg.norm(views - p[None], axis=2) <= 0.01)
    assert not np.allclose(views[0], views[1])  # observers disagree (paper footnote 2)
    np.testing.assert_array_equal(sensing.observe(p, rng, 0.0), p)
    with pytest.raises(ValueError, match="positions"):
        sensing.observe(np.zeros((3, 3)), rng, 0.01)
    with pytest.raises(ValueError, match="amplitude"):
        sensing.observe(p, rng, -0.1)


def test_responsibility_follows_assumption_4() -> None:
    # 0, 1 cooperate with each other; 2 is an obstacle (cooperates with nobody); 3 ignores 0 only.
    coop = np.ones((4, 4), dtype=bool)
    coop[2, :] = False
    coop[3, 0] = False
    alpha = taxonomy.responsibility(coop)
    assert alpha[0, 1] == alpha[1, 0] == 0.5  # reciprocal
    assert alpha[0, 2] == alpha[1, 2] == 1.0  # non-cooperative others are avoided fully
    assert alpha[2, 0] == 0.0  # the obstacle ignores everybody
    assert alpha[0, 3] == 1.0 and alpha[3, 0] == 0.0  # on-off member: it ignores 0, 0 takes it all
    assert np.all(np.diag(alpha) == 0.0)
    # Any pair where both take part shares the avoidance completely: α_ij + α_ji = 1.
    both = coop & coop.T
    assert np.allclose((alpha + alpha.T)[both & ~np.eye(4, dtype=bool)], 1.0)
    with pytest.raises(ValueError, match="cooperates"):
        taxonomy.responsibility(np.ones((2, 3), dtype=bool))


def test_events_are_labelled_by_group_cooperation_and_walls() -> None:
    from covmj.physics.collisions import WALL, CollisionEvent

    groups = ["team", "team", "team:away", "obstacles/0"]
    coop = np.ones((4, 4), dtype=bool)
    coop[2, :2] = False  # the away robot ignores the coverers
    coop[3, :] = False  # the obstacle ignores everybody

    def event(i, j):
        return CollisionEvent(t=1.0, agents=(i, j), names=("x", "y"), kind="robot-robot", depth=0.0, max_depth=0.0)

    labelled = [taxonomy.label(event(i, j), groups, coop, phase=2) for i, j in [(0, 1), (0, 2), (1, 3), (0, WALL)]]
    assert [(e.relation, e.cooperative) for e in labelled] == [
        ("intragroup", True), ("intergroup", False), ("intergroup", False), ("agent-wall", False)]
    assert {e.phase for e in labelled} == {2}
    assert labelled[1].as_dict()["relation"] == "intergroup"


def test_per_observer_estimates_run_and_differ_from_shared() -> None:
    scenario = covmj.load_scenario("perturbation", case="i")
    shared = covmj.run(scenario, seed=0, duration=3.0)
    own = covmj.run(scenario.replace(sensing=scenario.sensing.__class__(noise=0.01, shared_estimates=False)),
                    seed=0, duration=3.0)
    assert own.summary["collisions"]["total"] == 0
    assert not np.array_equal(shared.series["poses"], own.series["poses"])


def test_smoke_scenario_mixes_kinematics_and_counts_nothing() -> None:
    s = covmj.run(covmj.load_scenario("smoke_mixed"), seed=0).summary
    assert s["agents"] == 3 + 1 + 1 + 8
    assert s["metrics"]["obstacles_injected"] == 3
    assert s["collisions"]["total"] == 0, s["collisions"]["events"]
