"""The paper's four use cases, end to end on real physics: collisions, coverage, use-case metrics.

Each test runs a bundled scenario through ``covmj.run`` (MuJoCo contacts count the collisions) and
asserts on its summary. The default run uses one or two seeds per use case; ``-m slow`` adds more.
"""

from __future__ import annotations

from functools import lru_cache

import pytest

import covmj

FAST_SEEDS = (0, 1)
SLOW_SEEDS = (2, 3, 4)


@lru_cache(maxsize=None)
def summary(name: str, seed: int, case: str | None = None, avoidance: bool = True) -> dict:
    return covmj.run(covmj.load_scenario(name, case=case), seed=seed, avoidance=avoidance).summary


def assert_safe(s: dict) -> None:
    """No contact between agents; no centre outside the mission space, footprints at most grazing it."""
    events = s["collisions"]["events"]
    assert s["collisions"]["total"] == 0, events[:5]
    assert s["boundary_violations"] == 0
    scenario = covmj.load_scenario(s["scenario"], case=s["case"])
    if scenario.avoidance.soft_border:
        # A soft border may be overstepped by a squeezed robot (its centre stays inside, checked above).
        allowed = min(covmj.spec(t.model).radius for t in scenario.teams)
    else:
        # The footprint is kept inside on noisy estimates: allow the noise, the overhang a negative
        # border margin asks for, and 1 cm of tracking error.
        allowed = scenario.sensing.noise + max(0.0, -scenario.avoidance.border_margin) + 0.01
    assert s["max_border_excursion_m"] < allowed


def seeds(fast=FAST_SEEDS, slow=SLOW_SEEDS):
    return [*fast, *(pytest.param(k, marks=pytest.mark.slow) for k in slow)]


# ----------------------------------------------------------------------------------------- recharging
@pytest.mark.parametrize("seed", seeds())
def test_recharging_with_avoidance_is_collision_free_and_converges(seed: int) -> None:
    # Seeds 0-9 measured (bundled battery levels): no collision, no robot leaving the space, 2 recharges per
    # robot, final H / bound 1.039; the paper had 1 collision in 10 runs.
    s = summary("recharging", seed)
    assert_safe(s)
    recharges = s["metrics"]["recharges"]
    assert len(recharges) == 4 and min(recharges) >= 1, recharges  # every robot recharged
    assert sum(recharges) >= 6, recharges  # about twice each, as in the paper
    assert s["coverage_ratio_final"] < 1.3
    assert s["metrics"]["centroid_offset"]["within"]  # §3.3: off the centroids by at most (r'_i + r'_j)/2


@pytest.mark.parametrize("seed", seeds((0,), (1, 2)))
def test_recharging_without_avoidance_collides(seed: int) -> None:
    s = summary("recharging", seed, avoidance=False)
    assert s["avoidance"] is False
    col = s["collisions"]
    assert col["by_kind"].get("robot-robot", 0) > 0
    assert col["total"] == len(col["events"]) == sum(col["by_kind"].values()) == sum(col["by_class"].values())
    labels = {(e["relation"], e["cooperative"]) for e in s["collisions"]["events"]}
    assert labels <= {("intragroup", True), ("intergroup", False), ("intergroup", True)}


# ----------------------------------------------------------------------------------------- sweeping
@pytest.mark.parametrize("seed", seeds((0,), (1, 2)))
def test_sweeping_pairs_cover_the_space_twice_without_collisions(seed: int) -> None:
    s = summary("sweeping", seed)
    assert_safe(s)
    fractions = s["metrics"]["swept_fraction"]
    assert set(fractions) == {"spiral", "boustrophedon"}
    assert min(fractions.values()) >= 0.98, fractions


# ----------------------------------------------------------------------------------------- push-through
@pytest.mark.parametrize("seed", seeds((0,), (1, 2)))
def test_push_through_pioneers_reach_the_far_side(seed: int) -> None:
    s = summary("push_through", seed)
    assert_safe(s)
    assert s["metrics"]["reached_goal"] == [True, True]
    assert s["metrics"]["crossing_started_at"] is not None


# ----------------------------------------------------------------------------------------- perturbation
# Measured over seeds 0-19 for each of (iii)-(vi) (docs/reproduction.md): no collision, no robot leaving
# the space (again with the soft border: footprints overhang by 32 mm at most, centres stay inside).
# Before the evasion planner, 1-5 runs in 10 had a robot-obstacle graze (seed 2 of (vi) was one).
@pytest.mark.parametrize("case,seed", [("iii", 0), ("iv", 1), ("v", 2), ("vi", 0), ("vi", 2),
                                       *(pytest.param(c, k, marks=pytest.mark.slow)
                                         for c, k in [("iii", 5), ("iv", 5), ("v", 5), ("vi", 8), ("vi", 9)])])
def test_perturbation_obstacles_are_injected_avoided_and_the_team_settles(case: str, seed: int) -> None:
    s = summary("perturbation", seed, case)
    assert_safe(s)
    rate = covmj.load_scenario("perturbation", case=case).obstacles.rate
    assert s["metrics"]["obstacles_injected"] == int(round(20 * rate))
    settling = s["metrics"]["settling"]
    # The team settles after the injection stops: in the last 5 s it barely moves, and covers well.
    assert settling["mean_speed_last_5s"] < 0.1 * settling["mean_speed_at_stop"] + 0.01
    assert settling["cost_ratio_final"] < 1.3


def test_the_evasion_planner_and_the_soft_border_each_keep_robots_clear_of_obstacles() -> None:
    # Seed 2 of (vi) with ORCA alone and a hard border: a robot runs ahead of an obstacle into the top-left
    # corner and is grazed there (docs/reproduction.md). The evasion planner alone (hard border) and the soft
    # border alone (ORCA alone) each keep that run clean; so do both (the default).
    def vi(**avoidance: bool) -> dict:
        return covmj.run(covmj.load_scenario("perturbation", case="vi", avoidance=avoidance), seed=2).summary

    alone = vi(evade_noncooperative=False, soft_border=False)
    assert alone["collisions"]["by_kind"].get("robot-obstacle", 0) > 0, alone["collisions"]
    assert vi(soft_border=False)["collisions"]["total"] == 0
    assert vi(evade_noncooperative=False)["collisions"]["total"] == 0
    assert summary("perturbation", 2, "vi")["collisions"]["total"] == 0


@pytest.mark.parametrize("case", ["i", "ii"])
def test_perturbation_by_noise_alone(case: str) -> None:
    s = summary("perturbation", 0, case)
    assert_safe(s)
    assert s["metrics"]["obstacles_injected"] == 0
    assert s["coverage_ratio_final"] < 1.3
