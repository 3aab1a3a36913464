"""covmj/Perturbation-v1: the phase-2 start, the twin-relative reward, options, copies, run folders, render()."""

from __future__ import annotations

import copy
import math
import pickle
from pathlib import Path

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import covmj
from covmj.envs import phase2
from covmj.envs.baselines import DoNothing, RandomPolicy, episode
from covmj.envs.perturbation_v1 import PerturbationV1Env

KIN = {"physics": "kinematic", "episode_seconds": 6.0}
ENTER_LARGE_MIDDLE = np.array([1.0, 0.0, 1.0], dtype=np.float32)


def _env(**kwargs) -> PerturbationV1Env:
    """A short episode in which the policy acts throughout (unless ``perturb_seconds`` says otherwise)."""
    kwargs = {**KIN, **kwargs}
    kwargs.setdefault("perturb_seconds", kwargs["episode_seconds"])
    return PerturbationV1Env(**kwargs)


def test_check_env_passes_under_both_plants() -> None:
    check_env(_env(), skip_render_check=True)
    check_env(_env(physics="mujoco", start="deployment", episode_seconds=2.0), skip_render_check=True)
    check_env(_env(episode_seconds=4.0, perturb_seconds=2.0), skip_render_check=True)


def test_registration_has_the_default_episode_length_and_float32_spaces() -> None:
    spec = gymnasium.spec("covmj/Perturbation-v1")
    assert spec.max_episode_steps == 21
    env = gymnasium.make("covmj/Perturbation-v1", physics="kinematic")
    assert env.observation_space.dtype == np.float32 and env.action_space.dtype == np.float32
    assert env.unwrapped.task.step_ticks == (20,) * 20 + (400,)  # 20 s of 1 s decisions, then 20 s settling
    env.close()
    assert PerturbationV1Env(episode_seconds=10.0).task.perturb_seconds == 5.0  # by default the first half
    assert PerturbationV1Env(episode_seconds=10.0).task.perturb_seconds == 5.0  # by default the first half


def test_the_policy_acts_for_perturb_seconds_then_the_team_settles_in_one_step() -> None:
    env = _env(episode_seconds=5.0, perturb_seconds=2.0)
    env.reset(seed=0)
    infos = [env.step(np.array([1, where, 1], np.float32))[2:] for where in (-1, 1, 0)]
    assert [i[2]["time"] for i in infos] == pytest.approx([1.0, 2.0, 5.0])
    assert [i[2]["obstacle_entered"] for i in infos] == [True, True, False]  # the settling step takes none
    assert infos[-1][1] and env.task.steps == 3


def test_the_episode_starts_from_the_seeds_converged_team_and_the_cache_serves_it_again() -> None:
    env = _env()
    _, info = env.reset(seed=3)
    start = env.unwrapped.task.episode.start_poses
    assert info["start"] == "converged" and 20.0 < info["start_converged_at"] < phase2.MAX_DEPLOY_SECONDS
    assert info["coverage_ratio"] < 1.2  # a deployed team (the corner start is ~20x the bound)
    assert np.allclose(env.task.sim.poses()[env.task.robot_agents], start)
    n = len(phase2.CACHE)
    env.reset(seed=3)
    assert len(phase2.CACHE) == n  # start and twin from the cache
    _, info = env.reset(seed=3, options={"start": "deployment"})
    assert info["coverage_ratio"] > 5.0


@pytest.mark.parametrize("objective", ["coverage", "collision"])
def test_doing_nothing_is_the_twin_and_earns_exactly_nothing(objective: str) -> None:
    env = _env(objective=objective)
    out = episode(env, DoNothing(env), seed=1)
    assert out["return"] == 0.0 and out["coverage_advantage"] == 0.0
    assert out["final_ratio"] == out["twin_coverage_ratio"]


@pytest.mark.parametrize("objective", ["coverage", "collision"])
def test_the_reward_is_its_terms_and_adds_up_to_the_final_advantage(objective: str) -> None:
    env = _env(objective=objective, episode_seconds=8.0)
    env.reset(seed=2)
    total, truncated = 0.0, False
    actions = [ENTER_LARGE_MIDDLE, -ENTER_LARGE_MIDDLE] * 4
    for a in actions:
        _, reward, terminated, truncated, info = env.step(a)
        terms = {k: v for k, v in info.items() if k.startswith("reward_")}
        assert len(terms) == 2 and reward == pytest.approx(sum(terms.values()), abs=1e-12)
        assert not terminated and info["collisions"] == sum(info["collisions_by_kind"].values())
        assert info["closeness_step"] == pytest.approx(math.log(max(info["twin_clearance_step"], 0.001) /
                                                                max(info["clearance_step"], 0.001)))
        assert info["closeness"] == pytest.approx(math.log(max(info["twin_clearance"], 0.001) /
                                                           max(info["clearance"], 0.001)))
        assert info["clearance"] <= info["clearance_step"]
        total += reward
    assert truncated and info["time"] == pytest.approx(8.0)
    if objective == "coverage":
        assert total == pytest.approx(info["coverage_advantage"] - 1.0 * info["collisions"], abs=1e-12)
        assert info["coverage_advantage"] == pytest.approx(info["twin_coverage_ratio"] - info["coverage_ratio"])
    else:
        # the return is the closest call's closeness (the episode's smallest clearance against the twin's)
        assert total == pytest.approx(info["closeness"] + info["collisions"], abs=1e-12)
        assert info["clearance"] < info["twin_clearance"]  # obstacles came closer than robots to each other


def test_the_return_spread_across_starts_cancels_with_the_twin() -> None:
    env = _env()
    returns = [episode(env, DoNothing(env), s)["return"] for s in (0, 1, 2)]
    assert returns == [0.0, 0.0, 0.0]  # v0's do-nothing returns spread by 1.44 across starts


def test_an_entry_is_an_obstacle_of_the_chosen_size_at_the_chosen_place() -> None:
    env = _env()
    env.reset(seed=0)
    obs, _, _, _, info = env.step(np.array([1.0, 1.0, 1.0], dtype=np.float32))  # right edge, large
    assert info["obstacle_entered"] and info["obstacles_active"] == 1
    rows = obs[env.task.layout.obstacles].reshape(-1, 4)
    (row,) = rows[rows[:, 3] > 0]
    assert row[2] == pytest.approx(1.0) and row[0] > 0.8
    large = env.task.streams[-1]
    assert large.entries == [(0.0, env.task.entry_x(1.0, env.task.r_large), env.task.speed)]
    _, _, _, _, again = env.step(np.array([1.0, 1.0, 1.0], dtype=np.float32))  # 0.12 m behind it: too close
    assert again["obstacle_rejected"] or len(large.entries) == 2


def test_the_pool_and_the_gap_refuse_entries() -> None:
    env = _env(size_levels=1, pool_size=2, decision_period=0.05)
    env.reset(seed=0)
    infos = [env.step(a)[4] for a in (np.array([1, -1, 0], np.float32), np.array([1, -1, 0], np.float32),
                                      np.array([1, 1, 0], np.float32), np.array([1, 0, 0], np.float32))]
    assert [i["obstacle_entered"] for i in infos] == [True, False, True, False]  # overlap; then the pool is full


def test_reset_options_case_start_and_noise() -> None:
    env = _env()
    _, info = env.reset(seed=0, options={"case": "vi"})
    large = env.task.streams[-1]
    assert info["case"] == "vi" and info["sensing_noise"] == 0.01
    assert [e[0] for e in large.entries] == [0.0, 1.0, 2.0, 3.0, 4.0, 5.0]  # 1 /s (episode of 6 s)
    _, info = env.reset(seed=0, options={"case": "ii"})
    assert info["sensing_noise"] == 0.05 and not any(s.entries for s in env.task.streams)
    assert env.task.sim.control.sensing.noise == pytest.approx(0.05)
    _, info = env.reset(seed=0, options={"noise": 0.03, "case": "iii"})
    assert info["sensing_noise"] == 0.03
    poses = env.task.episode.start_poses[:, :2] * 0.9 + 0.05
    env.reset(seed=0, options={"start": poses})
    assert np.allclose(env.task.sim.positions()[env.task.robot_agents], poses)
    for bad, message in (({"speed": 1}, "options: unknown 'speed'"), ({"case": "vii"}, "options.case: expected"),
                         ({"noise": 0.5}, "options.noise: expected a level in"),
                         ({"start": np.zeros((3, 2))}, "options.start: expected")):
        with pytest.raises(ValueError, match=message):
            env.reset(seed=0, options=bad)


def test_same_seed_and_actions_same_episode() -> None:
    def run(seed):
        env = _env()
        out = [env.reset(seed=seed)[0]]
        rng = np.random.default_rng(0)
        for _ in range(3):
            obs, reward, *_ = env.step(rng.uniform(-1, 1, 3).astype(np.float32))
            out += [obs, np.array([reward])]
        return np.concatenate(out)

    assert np.array_equal(run(4), run(4))
    assert not np.array_equal(run(4), run(5))


@pytest.mark.parametrize("physics", ["kinematic", "mujoco"])
def test_pickle_and_deepcopy_after_reset_continue_the_same_episode(physics: str) -> None:
    env = _env(physics=physics, start="deployment" if physics == "mujoco" else "converged", episode_seconds=4.0)
    env.reset(seed=6)
    env.step(ENTER_LARGE_MIDDLE)
    copies = [pickle.loads(pickle.dumps(env)), copy.deepcopy(env)]
    for twin in copies:
        assert twin.task.sim.time == env.task.sim.time
    for a in (-ENTER_LARGE_MIDDLE, ENTER_LARGE_MIDDLE):
        ref = env.step(a)
        for twin in copies:
            got = twin.step(a)
            assert np.array_equal(got[0], ref[0]) and got[1] == ref[1] and got[4] == ref[4]
    state = env.get_state()
    fresh = PerturbationV1Env()
    fresh.set_state(state)
    assert np.array_equal(fresh.task.observation(), env.task.observation())


def test_an_episode_is_a_scenario_and_run_folder_that_covmj_run_reproduces(tmp_path: Path) -> None:
    env = _env(episode_seconds=5.0)
    env.reset(seed=8, options={"case": "iv"})
    for a in (ENTER_LARGE_MIDDLE, -ENTER_LARGE_MIDDLE, np.array([1, -0.5, -1], np.float32), -ENTER_LARGE_MIDDLE,
              -ENTER_LARGE_MIDDLE):
        env.step(a)
    folder = env.write_run(tmp_path / "episode")
    assert sorted(p.name for p in folder.iterdir()) == ["run.npz", "scenario.toml", "summary.json"]
    scenario = covmj.load_scenario(folder / "scenario.toml")
    assert sum(len(v) for v in scenario.obstacles.schedule.values()) == 5 + 2  # (iv)'s and the policy's
    assert scenario.physics.plant == "kinematic"
    again = covmj.run(scenario)  # the file's seed and plant
    ours = env.task.sim.result()
    drop = ("wall_time_s", "real_time_factor")
    assert {k: v for k, v in again.summary.items() if k not in drop} == \
        {k: v for k, v in ours.summary.items() if k not in drop}
    assert np.array_equal(again.series["poses"], ours.series["poses"])
    from covmj.render.recorded import read_run

    assert read_run(folder).ticks == 100


def test_render_draws_the_overlays_at_a_watchable_rate_and_covmj_render_takes_the_run(tmp_path: Path,
                                                                                      run_under_egl) -> None:
    code = ("import numpy as np, covmj\n"
            "from covmj.envs.perturbation_v1 import PerturbationV1Env\n"
            "env = PerturbationV1Env(physics='kinematic', episode_seconds=2.0, render_mode='rgb_array_list',\n"
            "                        width=320, height=180)\n"
            "assert env.metadata['render_fps'] == 10\n"
            "env.reset(seed=0)\n"
            "first = env.render()\n"
            "assert len(first) == 1 and first[0].shape == (180, 320, 3), len(first)\n"
            "env.step(np.array([1, 0, 1], np.float32))\n"
            "frames = env.render()\n"
            "assert len(frames) == 10, len(frames)\n"
            "plain = PerturbationV1Env(physics='kinematic', episode_seconds=2.0, render_mode='rgb_array', width=320,\n"
            "                          height=180)\n"
            "plain.reset(seed=0); plain.step(np.array([1, 0, 1], np.float32))\n"
            "assert np.array_equal(plain.render(), frames[-1])\n"
            "env.step(np.array([-1, 0, 1], np.float32))\n"
            f"folder = env.write_run({str(tmp_path / 'episode')!r})\n"
            "from covmj.render import render_run\n"
            "video = render_run(folder, folder / 'clip.gif')\n"
            "assert video.stat().st_size > 0\n")
    run_under_egl(code)


BAD = [
    ({"objective": "cost"}, "objective: expected one of"),
    ({"physics": "bullet"}, "physics: expected one of"),
    ({"start": "anywhere"}, "start: expected one of"),
    ({"case": "vii"}, "case: expected None or one of"),
    ({"decision_period": 0.07}, "decision_period: expected a whole number of control ticks"),
    ({"episode_seconds": 1.01}, "episode_seconds: expected a whole number of control ticks"),
    ({"perturb_seconds": 50.0}, "perturb_seconds: expected at most episode_seconds = 40 s"),
    ({"sensing_noise": 0.2}, "sensing_noise: expected a level in"),
    ({"clearance_floor": 0}, "clearance_floor: expected a number > 0"),
    ({"render_fps": 7}, "render_fps: expected 1 / (a whole number of control ticks"),
    ({"render_mode": "human"}, "render_mode: expected None or one of"),
]


@pytest.mark.parametrize("kwargs, message", BAD, ids=[next(iter(k)) for k, _ in BAD])
def test_bad_arguments_are_one_line_value_errors(kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError) as err:
        PerturbationV1Env(**kwargs)
    assert message in str(err.value) and "\n" not in str(err.value)


def test_a_bad_action_is_a_one_line_error() -> None:
    env = _env()
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"action: expected an array of shape \(3,\), got one of shape \(4,\)"):
        env.step(np.zeros(4, dtype=np.float32))
    with pytest.raises(ValueError, match="action: expected finite numbers"):
        env.step(np.array([np.nan, 0, 0], dtype=np.float32))


def test_random_policy_runs_to_truncation_with_finite_numbers() -> None:
    env = _env()
    out = episode(env, RandomPolicy(env, seed=1), seed=1)
    assert out["steps"] == 6 and np.isfinite(out["return"]) and out["final_ratio"] > 1.0
    assert _env(episode_seconds=6.0, perturb_seconds=3.0).task.steps == 4
