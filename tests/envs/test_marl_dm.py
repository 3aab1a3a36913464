"""The PettingZoo parallel env and the dm_env envs against their ecosystems' own test suites."""

from __future__ import annotations

import unittest

import numpy as np
import pytest

pettingzoo = pytest.importorskip("pettingzoo")
from dm_env import StepType, test_utils  # noqa: E402
from pettingzoo.test import parallel_api_test  # noqa: E402

from covmj import envs  # noqa: E402
from covmj.envs import dm  # noqa: E402


def test_parallel_api_test_passes() -> None:
    parallel_api_test(envs.coverage_parallel_env(episode_seconds=0.5), num_cycles=20)


def test_parallel_env_state_is_the_whole_team_in_state_space_for_centralised_critics() -> None:
    par = envs.coverage_parallel_env(episode_seconds=0.5)
    obs, _ = par.reset(seed=0)
    state = par.state()
    assert state.dtype == np.float32 and par.state_space.contains(state)
    assert state.shape == (6 * len(par.possible_agents) + 1,)
    assert np.array_equal(state[:-1].reshape(-1, 6)[:, 4:], np.stack([obs[a][2:4] for a in par.possible_agents]))
    assert all(par.observation_space(a).dtype == np.float32 and obs[a].dtype == np.float32 for a in par.agents)
    assert par.metadata["render_fps"] == 20
    par.step({a: par.action_space(a).sample() for a in par.agents})
    assert par.state_space.contains(par.state())


def test_parallel_env_rewards_are_each_robots_terms_and_sum_to_the_team_reward() -> None:
    par = envs.coverage_parallel_env(episode_seconds=1.0, neighbours=2)
    obs, _ = par.reset(seed=4)
    assert set(obs) == set(par.possible_agents)
    assert all(par.observation_space(a).shape == (4 + 5 * 2,) for a in par.agents)
    rng = np.random.default_rng(0)
    task = par.task
    for _ in range(5):
        cost_before = task.state.cost
        actions = {a: rng.uniform(-1, 1, 2) for a in par.agents}
        obs, rewards, _, truncations, infos = par.step(actions)
        for a in rewards:
            assert rewards[a] == pytest.approx(infos[a]["reward_coverage"] + infos[a]["reward_collisions"])
        team = sum(infos[a]["reward_coverage"] for a in infos)
        assert team == pytest.approx((cost_before - task.state.cost) / task.bound, rel=1e-9, abs=1e-15)
        assert team != 0.0  # the robots moved and their cells' costs changed


def test_parallel_env_is_deterministic_for_a_seed() -> None:
    def run(seed):
        par = envs.coverage_parallel_env(episode_seconds=0.2)
        obs, _ = par.reset(seed=seed)
        out = [np.concatenate(list(obs.values()))]
        while par.agents:
            obs, rewards, *_ = par.step({a: np.full(2, 0.5) for a in par.agents})
            out += [np.concatenate(list(obs.values())), np.array(list(rewards.values()))]
        return np.concatenate(out)

    assert np.array_equal(run(1), run(1))
    assert not np.array_equal(run(1), run(2))


class PerturbationDmEnvTest(test_utils.EnvironmentTestMixin, unittest.TestCase):
    def make_object_under_test(self):
        return dm.load("perturbation", seed=0, episode_seconds=3.0)  # 20 test steps cross episode ends


class PerturbationV1DmEnvTest(test_utils.EnvironmentTestMixin, unittest.TestCase):
    def make_object_under_test(self):
        return dm.load("perturbation-v1", seed=0, physics="kinematic", episode_seconds=3.0, perturb_seconds=3.0)


class CoverageDmEnvTest(test_utils.EnvironmentTestMixin, unittest.TestCase):
    def make_object_under_test(self):
        return dm.load("coverage", seed=0, episode_seconds=0.25)


def test_dm_env_episode_ends_by_truncation_and_is_seeded() -> None:
    def run(seed):
        env = dm.load("perturbation", seed=seed, episode_seconds=2.0)
        steps = [env.reset()]
        while not steps[-1].last():
            steps.append(env.step(np.array([1.0, 0.0, 0.0, -1.0])))
        return steps

    a, b = run(7), run(7)
    assert [s.step_type for s in a] == [StepType.FIRST, StepType.MID, StepType.LAST]
    assert a[-1].discount == 1.0  # truncation, not termination
    for x, y in zip(a, b):
        assert x.reward == y.reward
        for k in x.observation:
            assert np.array_equal(x.observation[k], y.observation[k])


def test_dm_load_refuses_unknown_names() -> None:
    with pytest.raises(ValueError, match="name: expected one of"):
        dm.load("cartpole")
