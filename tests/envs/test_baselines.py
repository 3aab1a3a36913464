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


def test_a_case_kept_up_longer_sends_its_obstacles_until_the_new_stop_time() -> None:
    from covmj.envs.perturbation_v1 import PerturbationV1Env

    env = PerturbationV1Env(physics="kinematic", episode_seconds=24.0, perturb_seconds=24.0)
    for stop_time, last in ((None, 19.0), (23.0, 22.0)):
        policy = PaperCase(env, "iv", stop_time=stop_time)
        obs, _ = env.reset(seed=0)
        policy.reset(0)
        times = []
        for _ in range(24):
            obs, _, _, _, info = env.step(policy(obs))
            if info["obstacle_entered"]:
                times.append(info["time"] - 1.0)  # entered at the step's start
        assert max(times) == pytest.approx(last) and len(times) >= 10
    for bad in (-1.0, "20", float("nan")):
        with pytest.raises(ValueError, match="stop_time: expected a number > 0"):
            PaperCase(env, "iv", stop_time=bad)


def test_hopper_maps_its_numbers_onto_their_ranges() -> None:
    from covmj.envs.baselines import Hopper
    from covmj.envs.perturbation_v1 import PerturbationV1Env

    env = PerturbationV1Env(physics="kinematic", episode_seconds=2.0)
    h = Hopper(env)
    assert (h.accept, h.settle, h.burst, h.rate, h.large, h.latest) == pytest.approx((1.075, 0.05, 16, 0.5, 0.5, 0.6))
    h = Hopper(env, (-3, 0, -10, 40, -40, 10))
    assert h.accept == pytest.approx(1.06) and h.burst == 1 and h.rate == 1.0 and h.large < 1e-12 and h.latest == 1.0
    with pytest.raises(ValueError, match="Hopper theta: expected 6 finite numbers"):
        Hopper(env, (0.0,) * 5)


EIGHT = np.log(0.5) / 0.6  # burst 16 e^(0.6 theta) = 8 steps


def test_hopper_shakes_a_settled_team_above_its_threshold_then_waits_for_it_to_settle() -> None:
    from covmj.envs.baselines import Hopper
    from covmj.envs.perturbation_v1 import PerturbationV1Env

    env = PerturbationV1Env(physics="kinematic", episode_seconds=14.0, perturb_seconds=14.0)
    obs, _ = env.reset(seed=0)
    ratio = float(obs[env.task.layout.ratio])
    assert 1.06 < ratio < 1.09  # a converged team: one of the resting costs
    assert Hopper(env, (3, 0, EIGHT, 40, 40, 0))(obs)[0] < 0  # accept 1.09: the team is low enough, nothing enters
    hopper = Hopper(env, (-3, 0, EIGHT, 40, 40, 0))  # accept 1.06: shake; 8 steps, a large obstacle every step
    hopper.reset(0)
    entered = []
    for _ in range(14):
        action = hopper(obs)
        obs, _, _, _, info = env.step(action)
        entered.append(bool(info["obstacle_entered"]))
        assert not info["obstacle_rejected"]
    assert entered == [True] * 8 + [False] * 6  # after the burst: obstacles still in the space, it waits
    assert hopper.shakes == 1 and not hopper.settled(obs)
    rows = obs[env.task.layout.obstacles].reshape(-1, 4)
    assert np.all(rows[rows[:, 3] > 0, 2] == 1.0)  # every one large


def test_hopper_enters_at_its_rate_and_size_mix() -> None:
    from covmj.envs.baselines import Hopper
    from covmj.envs.perturbation_v1 import PerturbationV1Env

    env = PerturbationV1Env(physics="kinematic", episode_seconds=2.0)
    obs, _ = env.reset(seed=0)
    hopper = Hopper(env, (-3, 0, 3, 0, 0, 0))  # a 97-step burst, an entry with chance 1/2, large with chance 1/2
    hopper.reset(3)
    actions = np.array([hopper(obs) for _ in range(97)])
    entries = actions[actions[:, 0] > 0]
    assert 30 < len(entries) < 67 and 0.3 < np.mean(entries[:, 2] > 0) < 0.7  # binomial, far inside 4 sd


def test_hopper_is_deterministic_in_its_seed() -> None:
    from covmj.envs.baselines import Hopper
    from covmj.envs.perturbation_v1 import PerturbationV1Env

    env = PerturbationV1Env(physics="kinematic", episode_seconds=6.0, perturb_seconds=6.0)
    runs = [episode(env, Hopper(env, (-3, 0, 0, 40, 0, 0)), seed=0, policy_seed=s) for s in (4, 4, 5)]
    assert runs[0] == runs[1]
    schedules = []
    for s in (4, 5):
        episode(env, Hopper(env, (-3, 0, 0, 40, 0, 0)), seed=0, policy_seed=s)
        schedules.append(env.task.table()["obstacles"]["schedule"])
    assert schedules[0] != schedules[1]  # another seed, other entry places
