"""Perturbation-v0's action does what docs/envs.md says: entries, sizes, pool limit, noise, crossing."""

from __future__ import annotations

import numpy as np
import pytest

from covmj.envs.perturbation import NOISE_RANGE, PerturbationEnv

ENTER_SMALL_LEFT = np.array([1.0, -1.0, -1.0, -1.0], dtype=np.float32)


def _obstacles(env: PerturbationEnv, obs: np.ndarray) -> np.ndarray:
    return obs[env.task.layout.obstacles].reshape(-1, 4)


def test_an_obstacle_enters_where_and_as_large_as_asked_and_drives_up() -> None:
    env = PerturbationEnv(episode_seconds=4.0)
    obs, _ = env.reset(seed=0)
    assert _obstacles(env, obs)[:, 3].sum() == 0
    obs, _, _, _, info = env.step(np.array([1.0, 1.0, 1.0, -1.0], dtype=np.float32))  # right edge, large
    assert info["obstacle_entered"] and info["obstacles_active"] == 1
    (row,) = _obstacles(env, obs)[_obstacles(env, obs)[:, 3] > 0]
    assert row[2] == pytest.approx(1.0)  # the large radius
    assert row[0] > 0.8  # near the right end of the entry range
    y0 = row[1]
    obs, _, _, _, _ = env.step(np.array([-1.0, 0.0, 0.0, -1.0], dtype=np.float32))
    (row,) = _obstacles(env, obs)[_obstacles(env, obs)[:, 3] > 0]
    speed = env.task.speed / env.task.frame.half[1]  # normalised units per second
    assert row[1] - y0 == pytest.approx(speed * env.task.decision_period, rel=0.05)


def test_size_picks_the_closest_radius_level() -> None:
    env = PerturbationEnv(episode_seconds=4.0, size_levels=3)
    env.reset(seed=0)
    radii = env.task.radii
    assert radii[0] == pytest.approx(0.037) and radii[-1] == pytest.approx(0.074)
    for where, size, expected in ((-1.0, -1.0, radii[0]), (0.0, 0.1, radii[1]), (1.0, 0.9, radii[2])):
        obs, _, _, _, info = env.step(np.array([1.0, where, size, -1.0], dtype=np.float32))
        assert info["obstacle_entered"]
    active = _obstacles(env, obs)
    active = active[active[:, 3] > 0]
    assert sorted(active[:, 2] * env.task.r_large) == pytest.approx(sorted(radii))


def test_the_pool_is_the_limit_and_overlapping_entries_are_refused() -> None:
    env = PerturbationEnv(episode_seconds=4.0, size_levels=1, pool_size=2)
    env.reset(seed=0)
    _, _, _, _, a = env.step(ENTER_SMALL_LEFT)
    _, _, _, _, b = env.step(ENTER_SMALL_LEFT * np.array([1, -1, 1, 1], dtype=np.float32))  # right edge
    _, _, _, _, c = env.step(np.array([1.0, 0.0, 0.0, -1.0], dtype=np.float32))
    assert a["obstacle_entered"] and b["obstacle_entered"]
    assert c["obstacle_rejected"] and c["obstacles_active"] == 2
    env = PerturbationEnv(episode_seconds=4.0, decision_period=0.05)
    env.reset(seed=0)
    env.step(ENTER_SMALL_LEFT)
    _, _, _, _, again = env.step(ENTER_SMALL_LEFT)  # 6 mm later, same place: would overlap
    assert again["obstacle_rejected"] and again["obstacles_active"] == 1


def test_noise_action_sets_the_sensing_noise_and_is_fixed_without_control() -> None:
    env = PerturbationEnv(episode_seconds=2.0)
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([-1.0, 0.0, 0.0, 1.0], dtype=np.float32))
    assert info["sensing_noise"] == pytest.approx(NOISE_RANGE[1])
    assert env.task.sim.control.sensing.noise == pytest.approx(NOISE_RANGE[1])
    fixed = PerturbationEnv(episode_seconds=2.0, control_noise=False, sensing_noise=0.03)
    assert fixed.action_space.shape == (3,)
    fixed.reset(seed=0)
    _, _, _, _, info = fixed.step(np.array([-1.0, 0.0, 0.0], dtype=np.float32))
    assert info["sensing_noise"] == pytest.approx(0.03)


def test_differential_drive_robots_run() -> None:
    env = PerturbationEnv(episode_seconds=1.0, robots="epuck")
    obs, _ = env.reset(seed=0)
    assert set(env.task.sim.world.models[i] for i in env.task.robot_agents) == {"epuck"}
    obs, reward, _, truncated, _ = env.step(ENTER_SMALL_LEFT)
    assert truncated and np.isfinite(reward) and env.observation_space.contains(obs)


def test_a_crossed_obstacle_is_parked_again() -> None:
    env = PerturbationEnv(episode_seconds=22.0, size_levels=1, pool_size=1)
    env.reset(seed=0)
    env.step(ENTER_SMALL_LEFT)
    for _ in range(21):
        _, _, _, _, info = env.step(-ENTER_SMALL_LEFT)
    assert info["obstacles_active"] == 0
    assert not env.task.sim.in_game()[env.task.slot_agent].any()
