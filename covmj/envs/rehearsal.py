"""A perturber that rehearses before it acts: model-predictive choice among whole perturbation programs.

From a converged team the paper's perturbations are basin hops: the team settles into another centroidal
Voronoi configuration, lower or higher than the one it left, and *which* one depends on the program's every
entry and on the team — case (iv)'s process drawn six ways on the same team (seed 1) ends anywhere from 1.064 to
1.081 H / bound (``examples/basins.py``, docs/envs.md). No feedback rule of the observation can see that far ahead; an experimenter
who can try a program on a model first can. ``Rehearsal`` does that, at an episode's first decision:

1. It reads the robots' positions (and the episode's noise) from the observation: nothing else, not the
   episode's seed, not its noise draws, not the plant.
2. It plays every candidate program ``rehearsals`` times on a copy of the env with the kinematic plant (the
   fast model), started from those positions, each rehearsal under its own seed (other noise draws), and scores
   a candidate by its mean return (the final advantage over the twin, for the coverage objective).
3. It commits to the best candidate for the whole episode — or to doing nothing, when no candidate's mean beats
   ``margin``.

A candidate is a maker of a policy: ``make(env)`` returns a policy with ``reset(seed)`` and ``__call__(obs)``
(``covmj.envs.baselines``: ``functools.partial(PaperCase, case="iv")``, ``functools.partial(Lane, theta=...)``),
made once for the model and once for the episode (a policy may read its env's task). ``Rehearsal.paper_programs``
gives the paper's own perturbation processes, cases (iii)-(vi), a few draws each. Candidate k is reset to seed
k before every rehearsal and before it is played, so what is rehearsed is what is played; a feedback candidate
sees the model's observations in rehearsal and the episode's when played.
Obstacles already in the episode at the start (a ``case`` reset option) are not in the model.
"""

from __future__ import annotations

from functools import partial
from typing import Any, Callable, Sequence

import numpy as np

from covmj import checks
from covmj.envs.baselines import DoNothing, PaperCase, episode, paper_cases
from covmj.envs.perturbation import NOISE_RANGE

PROGRAM_CASES = ("iii", "iv", "v", "vi")  # the paper's obstacle cases: (i) is doing nothing, (ii)'s noise is no action


class Rehearsal:
    """Rehearse every candidate on a kinematic copy of the env from the observed start, then play the best.

    | argument    | default | meaning                                                                        |
    |-------------|---------|--------------------------------------------------------------------------------|
    | env         |         | a ``covmj/Perturbation-v1`` env (its arguments make the model, physics kinematic) |
    | candidates  |         | policy makers ``make(env)``; candidate k's policy is reset to seed k           |
    | rehearsals  | 3       | episodes per candidate on the model, seeds 0 .. rehearsals - 1                  |
    | margin      | 0.0005  | commit only to a candidate whose mean rehearsed return exceeds it; else nothing |
    | names       | None    | a name per candidate (default "candidate k")                                   |

    After an episode's first call, ``scores`` holds each candidate's rehearsed returns (candidates x rehearsals),
    ``chosen`` the index played (None: nothing) and ``chosen_name`` its name. A deterministic function of the
    observations.
    """

    def __init__(self, env: Any, candidates: Sequence[Callable[[Any], Any]], rehearsals: int = 3,
                 margin: float = 0.0005, names: Sequence[str] | None = None) -> None:
        from covmj.envs.perturbation_v1 import PerturbationV1Env

        base = env.unwrapped
        if not isinstance(base, PerturbationV1Env):
            raise ValueError(f"Rehearsal: expected a covmj/Perturbation-v1 env, got {type(base).__name__}")
        if not candidates:
            raise ValueError("Rehearsal candidates: expected at least one policy")
        rehearsals = checks.integer(rehearsals, "Rehearsal rehearsals", low=1)
        names = [f"candidate {k}" for k in range(len(candidates))] if names is None else [str(n) for n in names]
        if len(names) != len(candidates):
            raise ValueError(f"Rehearsal names: expected one per candidate ({len(candidates)}), got {len(names)}")
        self.names = names
        self.task = base.task
        self.rehearsals, self.margin = rehearsals, checks.finite(margin, "Rehearsal margin")
        model_args = {**base.get_state()["init"], "physics": "kinematic", "render_mode": None}
        self.model = PerturbationV1Env(**model_args)
        self.candidates = [make(env) for make in candidates]  # played in the episode
        self.rehearsed = [make(self.model) for make in candidates]  # played on the model
        self.nothing = DoNothing(env)
        self.reset()

    @classmethod
    def paper_programs(cls, env: Any, draws: int = 4, extra: Sequence[Callable[[Any], Any]] = (),
                       extra_names: Sequence[str] | None = None, **kwargs: Any) -> "Rehearsal":
        """A rehearsal among the paper's obstacle processes, cases (iii)-(vi) (their rate, size, 0-20 s), ``draws``
        programs of each (entry x from the candidate's own generator; named "(iv) #k"), and the ``extra`` makers
        first (named ``extra_names``, default "extra k")."""
        draws = checks.integer(draws, "Rehearsal draws", low=1)
        cases = [c for c in PROGRAM_CASES if c in paper_cases()]
        order = [case for _ in range(int(draws)) for case in cases]
        names = [f"extra {k}" for k in range(len(extra))] if extra_names is None else list(extra_names)
        names += [f"({case}) #{len(extra) + j}" for j, case in enumerate(order)]  # candidate k plays draw seed k
        return cls(env, [*extra, *(partial(PaperCase, case=case) for case in order)], names=names, **kwargs)

    def reset(self, seed: int = 0) -> None:
        """A new episode: the next call rehearses again (``seed`` is not used: the model's seeds are its own)."""
        self.chosen: int | None = None
        self.scores: np.ndarray | None = None
        self._policy: Any = None

    @property
    def chosen_name(self) -> str:
        """The name of the candidate played, "nothing" when none was (or "" before the episode's first call)."""
        if self.scores is None:
            return ""
        return "nothing" if self.chosen is None else self.names[self.chosen]

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        if self._policy is None:
            self._policy = self._choose(obs)
        return self._policy(obs)

    def _choose(self, obs: np.ndarray) -> Any:
        t = self.task
        L = t.layout
        poses = np.asarray(obs[L.robots], dtype=float).reshape(-1, 4)[:, :2] * t.frame.half + t.frame.centre
        lo, hi = NOISE_RANGE
        noise = float(np.clip(lo + float(obs[L.noise]) * (hi - lo), lo, hi))
        options = {"start": poses, "noise": noise}
        self.scores = np.array([[self._rehearse(k, seed, options) for seed in range(self.rehearsals)]
                                for k in range(len(self.candidates))])
        mean = self.scores.mean(axis=1)
        best = int(np.argmax(mean))
        if mean[best] <= self.margin:
            return self.nothing
        self.chosen = best
        self.candidates[best].reset(best)
        return self.candidates[best]

    def _rehearse(self, k: int, seed: int, options: dict) -> float:
        """Candidate ``k``'s return on the model from ``options``' start, under the model's ``seed``."""
        return episode(self.model, self.rehearsed[k], seed, options, policy_seed=k)["return"]
