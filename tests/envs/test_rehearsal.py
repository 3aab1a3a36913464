"""The rehearsing perturber: what it rehearses on the kinematic model is what it plays, and it plays the best."""

from __future__ import annotations

from functools import partial

import numpy as np
import pytest

from covmj.envs.baselines import DoNothing, PaperCase, episode, paper_cases
from covmj.envs.perturbation import PerturbationEnv
from covmj.envs.perturbation_v1 import PerturbationV1Env
from covmj.envs.rehearsal import Rehearsal


def _env(**kwargs) -> PerturbationV1Env:
    return PerturbationV1Env(physics="kinematic", episode_seconds=8.0, perturb_seconds=4.0, **kwargs)


def _entries(env: PerturbationV1Env) -> list[tuple]:
    return sorted(e for stream in env.task.streams for e in stream.entries)


@pytest.mark.parametrize("case, entries", [("iii", 10), ("iv", 20), ("vi", 20)])
def test_a_paper_case_policy_in_v1_sends_the_case_process(case: str, entries: int) -> None:
    env = PerturbationV1Env(physics="kinematic")
    policy = PaperCase(env, case)
    obs, _ = env.reset(seed=0)
    policy.reset(3)
    for _ in range(env.task.acting_steps):
        obs, _, _, _, info = env.step(policy(obs))
        assert not info["obstacle_rejected"]
    radius = paper_cases()[case].radius
    scheduled = [(t, x, r) for level, stream in enumerate(env.task.streams)
                 for t, x, _ in stream.entries for r in [env.task.radii[level]]]
    assert len(scheduled) == entries
    assert all(r == pytest.approx(radius) for _, _, r in scheduled)
    times = sorted(t for t, _, _ in scheduled)
    assert times == pytest.approx(np.arange(entries) / paper_cases()[case].rate)


def test_what_is_rehearsed_is_what_is_played() -> None:
    env = _env()
    policy = Rehearsal(env, [partial(PaperCase, case="iv")], rehearsals=1, margin=-1.0)  # commits whatever it scores
    out = episode(env, policy, seed=5)
    assert policy.chosen == 0 and policy.scores.shape == (1, 1)
    assert _entries(env.unwrapped) == _entries(policy.model) and len(_entries(env.unwrapped)) == 4
    assert np.isfinite(out["coverage_advantage"])


def test_it_plays_the_candidate_with_the_best_mean_rehearsed_return() -> None:
    env = _env()
    makers = [partial(PaperCase, case=c) for c in ("iii", "iv", "vi")]
    policy = Rehearsal(env, makers, rehearsals=2, margin=-1.0)
    episode(env, policy, seed=7)
    assert policy.scores.shape == (3, 2)
    assert policy.chosen == int(np.argmax(policy.scores.mean(axis=1)))
    # the model started where the episode's robots were (the observation's float32 positions)
    start = env.unwrapped.task.episode.start_poses
    assert np.allclose(policy.model.task.episode.start_poses[:, :2], start[:, :2], atol=1e-6)


def test_without_a_candidate_above_the_margin_it_does_nothing_and_earns_the_twin() -> None:
    env = _env()
    policy = Rehearsal(env, [partial(PaperCase, case="vi")], rehearsals=1, margin=1.0)
    out = episode(env, policy, seed=5)
    assert policy.chosen is None and out["coverage_advantage"] == 0.0 and _entries(env.unwrapped) == []
    assert policy.chosen_name == "nothing"
    again = episode(env, DoNothing(env), seed=5)
    assert again["final_ratio"] == out["final_ratio"]


def test_paper_programs_are_draws_of_the_obstacle_cases_after_the_extras() -> None:
    env = _env()
    policy = Rehearsal.paper_programs(env, draws=2, extra=[DoNothing], rehearsals=1)
    assert len(policy.candidates) == 1 + 2 * 4
    assert isinstance(policy.candidates[0], DoNothing)
    assert [p.case for p in policy.candidates[1:5]] == ["iii", "iv", "v", "vi"]
    assert policy.names[:3] == ["extra 0", "(iii) #1", "(iv) #2"] and policy.names[-1] == "(vi) #8"
    assert policy.chosen_name == ""


@pytest.mark.parametrize("kwargs, message", [
    ({"candidates": []}, "expected at least one policy"),
    ({"rehearsals": 0}, "rehearsals: expected an integer >= 1"),
    ({"margin": float("nan")}, "margin: expected a finite number"),
    ({"margin": "0.1"}, "margin: expected a number, got"),
    ({"names": ["a", "b"]}, "names: expected one per candidate"),
])
def test_bad_arguments_are_one_line_errors(kwargs: dict, message: str) -> None:
    args = {"candidates": [DoNothing], **kwargs}
    with pytest.raises(ValueError, match=message):
        Rehearsal(_env(), **args)
    with pytest.raises(ValueError, match="expected a covmj/Perturbation-v1 env"):
        Rehearsal(PerturbationEnv(episode_seconds=2.0), [DoNothing])
    with pytest.raises(ValueError, match="draws: expected an integer >= 1"):
        Rehearsal.paper_programs(_env(), draws=0)
