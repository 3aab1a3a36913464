"""Coverage-v0 drives the same Simulation as ``covmj run``: the team's own coverage law as the action
reproduces the run.

What the observation determines is the noise-free coverage law. With sensing noise the behaviour
works on estimates drawn from the simulation's generator *inside* the tick, after the observation was
made, so no policy can see them; a recharging robot's decision to leave depends on its battery, which
is not observed. So the test turns the noise off and stops before the first robot of the recharging
scenario leaves (its lowest battery reaches the critical level after ~30 s).

Equal up to rounding, not bit for bit: observation and action are normalised (positions to [-1, 1],
velocities to the top speed) and ``(x / s) * s`` is not always ``x`` in floating point (s = 0.6 m, a
top speed of 0.13 m/s), so the policy's velocity can differ from the behaviour's in the last bit; ORCA
and physics carry that on. Every count, event and label must match exactly, every real number to 1e-9.
"""

from __future__ import annotations

import numpy as np
import pytest

import covmj
from covmj.control import coverage
from covmj.envs.coverage import CoverageEnv


def coverage_law(env: CoverageEnv, obs: np.ndarray) -> np.ndarray:
    """The scenario's coverage law (eq. 2 or its mass-normalised form) computed from the observation."""
    task = env.task
    rows = obs[:-1].reshape(task.count, 6)
    positions = rows[:, :2] * task.frame.half + task.frame.centre
    state = coverage.coverage_state(positions, task.sim.mission_space)
    co = task.scenario.coverage
    v = coverage.coverage_velocity(state.points, state.centroids, state.masses, co.gain, task.speed,
                                   law=co.law)
    return v / task.speed[:, None]


def _without_wall_times(summary: dict) -> dict:
    return {k: v for k, v in summary.items() if k not in ("wall_time_s", "real_time_factor")}


def _assert_same(a, b, where: str = "summary") -> None:
    """Equal structure, strings, booleans and integers; real numbers to a relative 1e-9."""
    if isinstance(a, dict):
        assert a.keys() == b.keys(), where
        for k in a:
            _assert_same(a[k], b[k], f"{where}.{k}")
    elif isinstance(a, list):
        assert len(a) == len(b), where
        for k, (x, y) in enumerate(zip(a, b)):
            _assert_same(x, y, f"{where}[{k}]")
    elif isinstance(a, float) and not isinstance(b, bool):
        assert b == pytest.approx(a, rel=1e-9, abs=1e-12), where
    else:
        assert type(a) is type(b) and a == b, where


@pytest.mark.parametrize("scenario, case", [("recharging", None), ("perturbation", "i")])
def test_the_coverage_law_as_action_reproduces_covmj_run(scenario: str, case: str | None) -> None:
    # 2.5 s: the bundled recharging battery levels send the fourth robot away at about 3 s (see above).
    env = CoverageEnv(scenario=scenario, case=case, episode_seconds=2.5, overrides={"sensing": {"noise": 0.0}})
    obs, _ = env.reset(seed=0)
    truncated = False
    while not truncated:
        obs, _, _, truncated, _ = env.step(coverage_law(env, obs))
    mine = env.task.sim.result().summary
    theirs = covmj.run(env.task.scenario, seed=0, duration=2.5).summary
    _assert_same(_without_wall_times(mine), _without_wall_times(theirs))
    # Not trivially equal: the team moved and the coverage cost fell.
    series = env.task.sim.result().series
    assert series["cost"][-1] < 0.9 * series["cost"][0]


def test_a_different_action_changes_the_run() -> None:
    env = CoverageEnv(episode_seconds=1.0, overrides={"sensing": {"noise": 0.0}})
    env.reset(seed=0)
    for _ in range(20):
        env.step(np.zeros((env.task.count, 2)))
    still = env.task.sim.result().summary
    assert _without_wall_times(still) != _without_wall_times(covmj.run(env.task.scenario, seed=0, duration=1.0).summary)
    start = env.task.sim.result().series["poses"]
    assert np.abs(start[-1, :, :2] - start[0, :, :2]).max() < 5e-3  # zero preferred velocity: they stay


def test_actions_are_scaled_to_top_speed_and_norm_clipped() -> None:
    env = CoverageEnv(episode_seconds=1.0)
    env.reset(seed=0)
    v = env.task.velocities(np.ones((env.task.count, 2)))
    assert np.allclose(np.linalg.norm(v, axis=1), env.task.speed)
    half = env.task.velocities(np.full((env.task.count, 2), 0.5) / np.sqrt(2))
    assert np.allclose(np.linalg.norm(half, axis=1), 0.5 * env.task.speed)
