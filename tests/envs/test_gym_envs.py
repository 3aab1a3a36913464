"""Perturbation-v0 and Coverage-v0 against Gymnasium's checker, their contracts and their arguments."""

from __future__ import annotations

import math
import os
import pickle
import subprocess
import sys
from pathlib import Path

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import covmj  # noqa: F401  (registers the ids)

ROOT = Path(__file__).resolve().parents[2]
SHORT = {"covmj/Perturbation-v0": {"episode_seconds": 3.0}, "covmj/Coverage-v0": {"episode_seconds": 1.0},
         "covmj/Perturbation-v1": {"episode_seconds": 3.0, "perturb_seconds": 3.0, "physics": "kinematic"},
         "covmj/Coverage-v1": {"episode_seconds": 1.0}}


@pytest.mark.parametrize("env_id", sorted(SHORT))
def test_check_env_passes(env_id: str) -> None:
    env = gymnasium.make(env_id, **SHORT[env_id])
    check_env(env.unwrapped, skip_render_check=True)
    env.close()


@pytest.mark.parametrize("env_id", sorted(SHORT))
def test_reward_is_the_sum_of_its_terms_and_the_episode_truncates(env_id: str) -> None:
    env = gymnasium.make(env_id, **SHORT[env_id])
    env.reset(seed=3)
    env.action_space.seed(3)
    truncated, steps = False, 0
    while not truncated:
        _, reward, terminated, truncated, info = env.step(env.action_space.sample())
        terms = [v for k, v in info.items() if k.startswith("reward_")]
        assert len(terms) == 2
        assert reward == pytest.approx(sum(terms), abs=1e-12)
        assert terminated is False
        assert info["collisions"] == sum(info["collisions_by_kind"].values())
        steps += 1
    assert info["time"] == pytest.approx(SHORT[env_id]["episode_seconds"])
    assert steps == round(SHORT[env_id]["episode_seconds"] / env.unwrapped.task.decision_period)
    env.close()


def _trajectory(env, seed: int, steps: int) -> list:
    obs, info = env.reset(seed=seed)
    env.action_space.seed(seed)
    out = [obs, info]
    for _ in range(steps):
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        out += [obs, reward, terminated, truncated, info]
    return out


def _same(a, b) -> bool:
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    return np.array_equal(np.asarray(a), np.asarray(b))


@pytest.mark.parametrize("env_id", sorted(SHORT))
def test_same_seed_same_trajectory_and_another_seed_differs(env_id: str) -> None:
    env = gymnasium.make(env_id, **SHORT[env_id])
    first, again, other = (_trajectory(env, s, 2) for s in (5, 5, 6))
    assert _same(first, again)
    assert not _same(first, other)
    env.close()


def test_sync_and_async_vector_envs_match_single_envs_across_processes() -> None:
    kwargs = {"episode_seconds": 2.0}
    seeds = [1, 2]

    def make():
        return gymnasium.make("covmj/Perturbation-v0", **kwargs)

    actions = np.random.default_rng(0).uniform(-1, 1, size=(3, 2, 4)).astype(np.float32)
    results = []
    for vec_cls in (gymnasium.vector.SyncVectorEnv, gymnasium.vector.AsyncVectorEnv):
        venv = vec_cls([make] * 2)
        obs, _ = venv.reset(seed=seeds)
        rows = [obs]
        for a in actions[:2]:  # the second step truncates (2 s episodes)
            obs, reward, _, truncated, info = venv.step(a)
            rows += [obs, reward, truncated, info["coverage_ratio"], info["collisions"]]
        venv.close()
        results.append(rows)
    assert _same(results[0], results[1])
    single = make()
    for k, seed in enumerate(seeds):
        obs, _ = single.reset(seed=seed)
        assert np.array_equal(obs, results[1][0][k])
        for s, a in enumerate(actions[:2]):
            obs, reward, *_ = single.step(a[k])
            assert np.array_equal(obs, results[1][1 + 5 * s][k])
            assert reward == results[1][2 + 5 * s][k]
    single.close()


def test_registrations_carry_the_default_episode_length() -> None:
    for env_id, steps in {"covmj/Perturbation-v0": 40, "covmj/Perturbation-v1": 21, "covmj/Coverage-v0": 4200,
                          "covmj/Coverage-v1": 420}.items():
        assert gymnasium.spec(env_id).max_episode_steps == steps
        env = gymnasium.make(env_id, **({"physics": "kinematic"} if "Perturbation-v1" in env_id else {}))
        task = env.unwrapped.task
        own = task.steps if hasattr(task, "steps") else math.ceil(round(task.episode_seconds / task.decision_period, 9))
        assert own == steps
        env.close()


def test_v1_envs_have_float32_spaces_for_sb3() -> None:
    for env_id in ("covmj/Perturbation-v1", "covmj/Coverage-v1"):
        env = gymnasium.make(env_id, **SHORT[env_id])
        obs, _ = env.reset(seed=0)
        assert env.observation_space.dtype == env.action_space.dtype == obs.dtype == np.float32
        env.close()


@pytest.mark.parametrize("env_id", ["covmj/Perturbation-v0", "covmj/Coverage-v0", "covmj/Coverage-v1"])
def test_envs_pickle_after_reset_and_continue_alike(env_id: str) -> None:
    env = gymnasium.make(env_id, **SHORT[env_id]).unwrapped
    env.reset(seed=1)
    env.action_space.seed(1)
    actions = [env.action_space.sample() for _ in range(3)]
    env.step(actions[0])
    other = pickle.loads(pickle.dumps(env))
    for a in actions[1:]:
        assert _same(env.step(a), other.step(a))


BAD = [
    ("covmj/Perturbation-v0", {"decision_period": 0.07}, "decision_period: expected a whole number of control ticks"),
    ("covmj/Perturbation-v0", {"episode_seconds": -1.0}, "episode_seconds: expected a number > 0"),
    ("covmj/Perturbation-v0", {"robots": "khepera3"}, "robots: expected one of"),
    ("covmj/Perturbation-v0", {"sensing_noise": 0.2}, "sensing_noise: expected a level in"),
    ("covmj/Perturbation-v0", {"size_levels": 0}, "size_levels: expected an integer >= 1"),
    ("covmj/Perturbation-v0", {"render_mode": "depth_array"}, "render_mode: expected None or one of"),
    ("covmj/Coverage-v0", {"scenario": "no_such_scenario"}, "no such scenario file"),
    ("covmj/Coverage-v0", {"team": "nobody"}, "team: expected one of"),
    ("covmj/Coverage-v0", {"scenario": "perturbation", "team": "obstacles"}, "an obstacles team follows its own"),
    ("covmj/Coverage-v0", {"case": "zz"}, "case 'zz' not found"),
    ("covmj/Coverage-v0", {"decision_period": 0.01}, "decision_period: expected a whole number of control ticks"),
    ("covmj/Coverage-v0", {"episode_seconds": 0}, "episode_seconds: expected a number > 0"),
    ("covmj/Coverage-v0", {"overrides": {"sensing": {"noise": -1}}}, "sensing.noise: expected a number >= 0"),
]


@pytest.mark.filterwarnings("ignore:.*render_mode")
@pytest.mark.parametrize("env_id, kwargs, message", BAD, ids=[f"{e.split('/')[1]}-{next(iter(k))}" for e, k, _ in BAD])
def test_bad_arguments_are_one_line_value_errors_at_make(env_id: str, kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError) as err:
        gymnasium.make(env_id, **kwargs)
    assert message in str(err.value)
    assert "\n" not in str(err.value)


def test_import_covmj_registers_without_mujoco_and_make_finds_the_ids_by_module() -> None:
    code = ("import sys, gymnasium, covmj; assert 'mujoco' not in sys.modules, 'import covmj loaded mujoco'; "
            "assert {'covmj/Perturbation-v0', 'covmj/Perturbation-v1', 'covmj/Coverage-v0', 'covmj/Coverage-v1'} "
            "<= set(gymnasium.registry)")
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    subprocess.run([sys.executable, "-c", code], check=True, env=env)
    # Gymnasium 1.x loads no plugin entry points: "module:id" imports covmj, which registers.
    code = "import gymnasium; e = gymnasium.make('covmj:covmj/Coverage-v0', episode_seconds=0.1); e.reset(seed=0)"
    subprocess.run([sys.executable, "-c", code], check=True, env=env)


def test_rgb_array_frame_under_egl(run_under_egl) -> None:
    code = ("import gymnasium, covmj\n"
            "for env_id in ('covmj/Perturbation-v0', 'covmj/Coverage-v0'):\n"
            "    env = gymnasium.make(env_id, render_mode='rgb_array', width=320, height=180)\n"
            "    env.reset(seed=0)\n"
            "    frame = env.render()\n"
            "    assert frame.shape == (180, 320, 3) and frame.dtype.name == 'uint8', frame.shape\n"
            "    assert frame.std() > 0, 'a blank frame'\n"
            "    env.close()\n")
    run_under_egl(code)
