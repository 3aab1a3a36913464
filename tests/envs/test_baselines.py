"""The baseline policies reproduce the paper's perturbation cases inside Perturbation-v0."""

from __future__ import annotations

import numpy as np
import pytest

from covmj.envs.baselines import PaperCase, RandomPolicy, episode, paper_cases
from covmj.envs.perturbation import NOISE_RANGE, PerturbationEnv


def test_cases_come_from_the_scenario_file() -> None:
    cases = paper_cases()
    assert list(cases) == ["i", "ii", "iii", "iv", "v", "vi"]
    assert cases["ii"].noise == NOISE_RANGE[1] and cases["ii"].rate == 0
    assert cases["vi"].rate == 1.0 and cases["vi"].radius == pytest.approx(2 * cases["iii"].radius)


@pytest.mark.parametrize("case, entries, large", [("i", 0, False), ("iv", 4, False), ("v", 2, True)])
def test_a_case_policy_sends_the_case_obstacles(case: str, entries: int, large: bool) -> None:
    env = PerturbationEnv(episode_seconds=4.0)
    policy = PaperCase(env, case)
    obs, _ = env.reset(seed=0)
    policy.reset(0)
    entered = 0
    for _ in range(4):
        obs, _, _, _, info = env.step(policy(obs))
        entered += info["obstacle_entered"]
        assert not info["obstacle_rejected"]
    assert entered == entries
    rows = obs[env.task.layout.obstacles].reshape(-1, 4)
    assert np.all(rows[rows[:, 3] > 0, 2] == pytest.approx(1.0 if large else env.task.r_small / env.task.r_large))
    assert info["sensing_noise"] == pytest.approx(paper_cases()[case].noise)


def test_episode_runs_a_policy_to_truncation() -> None:
    env = PerturbationEnv(episode_seconds=2.0)
    out = episode(env, RandomPolicy(env, seed=1), seed=1)
    assert out["steps"] == 2 and np.isfinite(out["return"]) and out["final_ratio"] > 1.0
    with pytest.raises(ValueError, match="case: expected one of"):
        PaperCase(env, "vii")


def test_squeeze_sends_a_large_obstacle_under_the_robot_nearest_a_side_border() -> None:
    from covmj.envs.baselines import Squeeze
    from covmj.envs.perturbation_v1 import PerturbationV1Env

    env = PerturbationV1Env(physics="kinematic", episode_seconds=2.0)
    obs, _ = env.reset(seed=0)
    action = Squeeze(env)(obs)
    task = env.unwrapped.task
    robots = task.sim.positions()[task.robot_agents]
    target = robots[np.argmin(np.minimum(robots[:, 0], 2 - robots[:, 0]) + 0.5 * robots[:, 1])]
    assert action[0] > 0 and action[2] == 1.0
    x = task.entry_x(float(action[1]), task.r_large)
    assert x == pytest.approx(np.clip(target[0], task.entry_x(-1, task.r_large), task.entry_x(1, task.r_large)))


def test_lane_aims_beside_the_chosen_robot_and_waits_for_its_gate() -> None:
    from covmj.envs.baselines import Lane
    from covmj.envs.perturbation_v1 import PerturbationV1Env

    env = PerturbationV1Env(physics="kinematic", episode_seconds=2.0)
    obs, _ = env.reset(seed=0)
    task = env.unwrapped.task
    robots = task.sim.positions()[task.robot_agents]
    # lowest (y + 1) wins: the lowest robot; offset 0.5 large radii toward the centre; the smallest size
    action = Lane(env, (0.0, 1.0, 0.0, 0.5, -1.0, 1.0, 0.0))(obs)
    low = robots[np.argmin(robots[:, 1])]
    toward_centre = -np.sign(low[0] - 1.0)  # the square spans x in [0, 2]
    want = np.clip(low[0] + toward_centre * 0.5 * task.r_large, task.entry_x(-1, task.r_small),
                   task.entry_x(1, task.r_small))
    assert action[0] > 0 and action[2] == -1.0
    assert task.entry_x(float(action[1]), task.r_small) == pytest.approx(want, abs=1e-6)
    # the gate: enter + late * (1 - time left) must be positive; at the start, time left is 1
    assert Lane(env, (0, 1, 0, 0, 0, -0.5, 1.0))(obs)[0] < 0
    with pytest.raises(ValueError, match="Lane theta: expected 7 finite numbers"):
        Lane(env, (0.0, np.nan, 0, 0, 0, 0, 0))
