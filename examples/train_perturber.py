"""Train a perturber on covmj/Perturbation-v1 (kinematic plant), evaluate it under MuJoCo on held-out seeds.

    MUJOCO_GL=egl python examples/train_perturber.py --objective collision --out runs/perturber   # ~25 min, 2 cores
    MUJOCO_GL=egl python examples/train_perturber.py --objective coverage --rehearse 4 --minutes 10 \
        --eval-seed-start 2000 --out runs/perturber-coverage                                      # ~23 min
    MUJOCO_GL=egl python examples/train_perturber.py --objective coverage --family hopper \
        --episode-seconds 160 --perturb-seconds 130 --steps 67072 --minutes 30 --train-seeds 100 \
        --eval-seed-start 4000 --out runs/hopper                                                  # ~24 min
    python examples/train_perturber.py --smoke --out /tmp/smoke                                   # seconds
    pip install 'covmj[rl]'; python examples/train_perturber.py --algo ppo ...   # stable-baselines3 PPO instead

What it does, in order (every number lands in ``--out``):

1. Training on ``covmj/Perturbation-v1`` with ``physics="kinematic"`` (the paper's physics, the cheap plant),
   episodes from the training seeds ``0 .. train_seeds - 1``, until ``--minutes`` of wall time or ``--steps`` env
   steps. ``--algo cmaes`` (default; no extra needed): CMA-ES searches the seven numbers of a
   ``covmj.envs.baselines.Lane`` policy (which robot to aim at, how far beside its lane, how large, when) or,
   with ``--family hopper``, the six of a ``Hopper`` (shake the settled team again while its H/bound is above a
   threshold: how high, how settled, how hard, until when), from all zeros, maximising the env's own episode
   return on the same few training seeds per generation; ``--algo
   ppo``: stable-baselines3 PPO (``VecNormalize``) with an attention or an MLP policy. ``learning.csv``: one
   row per training episode (env steps, minutes, return, final H/bound, advantage over the twin, collisions,
   smallest clearance); ``learning.png``.
2. The trained policy (deterministic), do-nothing, random, the paper's cases (i)-(vi) (``reset(options=
   {"case": ...})`` with no policy entries) and the scripted ``Squeeze`` on the held-out seeds
   ``--eval-seed-start ..`` (1000 ..), under MuJoCo and under the kinematic plant; with ``--rehearse D`` also the
   ``rehearsal`` perturber (``covmj.envs.rehearsal.Rehearsal``: at the start of each episode it rehearses the
   trained policy and D draws of each of the paper's obstacle processes (iii)-(vi) on a kinematic copy of the
   env from the observed start, ``--rehearsals`` times each, and plays the best), which is then the perturber
   judged. ``evaluation.csv`` (a row per policy, plant and seed) and ``comparison.md`` (paired differences on the
   same seeds: mean, 95 % t-interval, paired t-test and Wilcoxon p; runs with contact, with exact
   Clopper-Pearson intervals and McNemar's exact test; the kinematic-to-MuJoCo gap of the judged perturber).
3. One held-out episode of the judged perturber under MuJoCo as a run folder ``episode/`` (``covmj render``
   draws it, ``covmj run episode/scenario.toml`` runs it again) and its video ``episode/video.mp4`` (needs an
   OpenGL backend: ``MUJOCO_GL=egl``).
"""

from __future__ import annotations

import argparse
import csv
import json
import multiprocessing
import os
import sys
import time
from functools import partial
from pathlib import Path
from typing import Any, Callable

import gymnasium
import numpy as np

import covmj  # noqa: F401  (registers the ids)
from covmj.envs.baselines import DoNothing, Hopper, Lane, PaperCase, RandomPolicy, Squeeze, episode, paper_cases
from covmj.envs.rehearsal import Rehearsal

ENV_ID = "covmj/Perturbation-v1"
FAMILIES = {"lane": Lane, "hopper": Hopper}  # the policies of a few numbers CMA-ES searches (--family)
LOG_KEYS = ("coverage_ratio", "coverage_advantage", "collisions", "clearance")


class TrainSeeds(gymnasium.Wrapper):
    """Reset on a fixed set of seeds (each seed's converged start and twin are computed once, then cached)."""

    def __init__(self, env: gymnasium.Env, seeds: list[int], rng_seed: int) -> None:
        super().__init__(env)
        self.seeds = seeds
        self.rng = np.random.default_rng(rng_seed)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        return self.env.reset(seed=int(self.rng.choice(self.seeds)) if seed is None else seed, options=options)


def env_args(args: argparse.Namespace, physics: str) -> dict:
    return {"physics": physics, "objective": args.objective, "episode_seconds": args.episode_seconds,
            "perturb_seconds": args.perturb_seconds, "max_episode_steps": -1}  # the env truncates itself


def make_env(kwargs: dict, seeds: list[int], rank: int) -> Callable:
    def make() -> gymnasium.Env:
        from stable_baselines3.common.monitor import Monitor

        env = gymnasium.make(ENV_ID, **kwargs)
        return Monitor(TrainSeeds(env, seeds, rank), info_keywords=LOG_KEYS)

    return make


def attention_policy(layout: Any) -> type:
    """A PPO policy that can aim at a robot: the actor pools the robots' rows of the observation with weights it
    learns to score (a softmax over robots), beside an MLP of the whole observation, so that an action can be a
    linear function of one robot's position (the scripted ``Squeeze`` is such a choice). The critic is an MLP."""
    import torch
    from torch import nn
    from stable_baselines3.common.policies import ActorCriticPolicy

    robots, n, time_left = layout.robots, layout.n_robots, layout.time_left

    class RobotAttention(nn.Module):
        def __init__(self, obs_dim: int, hidden: int = 128) -> None:
            super().__init__()
            self.score = nn.Sequential(nn.Linear(5, 32), nn.Tanh(), nn.Linear(32, 1))
            self.pi = nn.Sequential(nn.Linear(obs_dim, hidden), nn.Tanh(), nn.Linear(hidden, hidden), nn.Tanh())
            self.vf = nn.Sequential(nn.Linear(obs_dim, hidden), nn.Tanh(), nn.Linear(hidden, hidden), nn.Tanh())
            self.latent_dim_pi, self.latent_dim_vf = hidden + 4, hidden

        def forward_actor(self, f: torch.Tensor) -> torch.Tensor:
            rows = f[:, robots].reshape(-1, n, 4)
            when = f[:, time_left:time_left + 1, None].expand(-1, n, 1)
            weights = torch.softmax(self.score(torch.cat([rows, when], -1)).squeeze(-1), -1)
            return torch.cat([self.pi(f), (weights[..., None] * rows).sum(1)], -1)

        def forward_critic(self, f: torch.Tensor) -> torch.Tensor:
            return self.vf(f)

        def forward(self, f: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
            return self.forward_actor(f), self.forward_critic(f)

    class AttentionPolicy(ActorCriticPolicy):
        def _build_mlp_extractor(self) -> None:
            self.mlp_extractor = RobotAttention(self.features_dim)

    return AttentionPolicy


def _prepare(job: tuple[dict, list[int]]) -> dict:
    """Converged starts and twins of some seeds (in a worker process); returns the cache entries made."""
    kwargs, seeds = job
    from covmj.envs.perturbation_v1 import PerturbationV1Task

    kwargs = {k: v for k, v in kwargs.items() if k != "max_episode_steps"}
    return PerturbationV1Task(**kwargs).prepare(seeds)


def prepare(args: argparse.Namespace, physics: str, seeds: list[int]) -> None:
    """Fill this process's cache of converged starts and twins for ``seeds``, on ``args.workers`` processes (the
    training workers are forked after this and inherit it)."""
    from covmj.envs import phase2

    jobs = [(env_args(args, physics), seeds[k::args.workers]) for k in range(args.workers)]
    with multiprocessing.get_context("fork").Pool(args.workers) as pool:
        for entries in pool.imap_unordered(_prepare, jobs):
            phase2.CACHE.update(entries)


def prepare_training(args: argparse.Namespace) -> tuple[list[int], float, float]:
    """The training seeds, their converged starts and twins prepared; the clock's start and the minutes it took."""
    seeds = list(range(args.train_seeds))
    start = time.perf_counter()
    prepare(args, "kinematic", seeds)
    prepared = (time.perf_counter() - start) / 60
    if not args.quiet:
        print(f"  converged starts and twins of {len(seeds)} training seeds: {prepared:.1f} min", flush=True)
    return seeds, start, prepared


def train(args: argparse.Namespace, out: Path) -> tuple[Any, Any, dict]:
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecNormalize

    seeds, start, prepared = prepare_training(args)
    makers = [make_env(env_args(args, "kinematic"), seeds, rank) for rank in range(args.envs)]
    vec = SubprocVecEnv(makers, start_method="fork") if args.workers > 1 else DummyVecEnv(makers)
    # The attention policy reads robot positions as they are (already in [-1, 1]): no per-dimension rescaling.
    venv = VecNormalize(vec, gamma=args.gamma, norm_obs=args.policy == "mlp")
    if args.policy == "attention":
        from covmj.envs.perturbation_v1 import PerturbationV1Task

        layout = PerturbationV1Task(physics="kinematic").layout
        policy, kwargs = attention_policy(layout), {}
    else:
        policy, kwargs = "MlpPolicy", {"net_arch": [128, 128]}
    model = PPO(policy, venv, n_steps=args.n_steps, batch_size=args.batch_size, n_epochs=10,
                learning_rate=args.learning_rate, gamma=args.gamma, gae_lambda=0.95, ent_coef=0.0, seed=args.seed,
                policy_kwargs={**kwargs, "log_std_init": args.log_std_init}, verbose=0, device="cpu")
    rows: list[dict] = []
    log = open(out / "learning.csv", "w", newline="")
    writer = csv.DictWriter(log, ["episode", "env_steps", "minutes", "return", *LOG_KEYS])
    writer.writeheader()

    class Log(BaseCallback):
        def _on_step(self) -> bool:
            for info in self.locals["infos"]:
                if "episode" in info:
                    row = {"episode": len(rows) + 1, "env_steps": self.num_timesteps,
                           "minutes": round((time.perf_counter() - start) / 60, 3),
                           "return": round(float(info["episode"]["r"]), 6),
                           **{k: round(float(info[k]), 6) for k in LOG_KEYS}}
                    rows.append(row)
                    writer.writerow(row)
                    log.flush()
                    if not args.quiet and len(rows) % 50 == 0:
                        recent = rows[-50:]
                        print(f"  {row['env_steps']:>7} steps {row['minutes']:6.1f} min  return "
                              f"{np.mean([r['return'] for r in recent]):+.4f}  H/bound "
                              f"{np.mean([r['coverage_ratio'] for r in recent]):.4f}  advantage "
                              f"{np.mean([r['coverage_advantage'] for r in recent]):+.4f}  collisions "
                              f"{np.mean([r['collisions'] for r in recent]):.2f}  clearance "
                              f"{np.mean([r['clearance'] for r in recent]):.4f}", flush=True)
            return (time.perf_counter() - start) < args.minutes * 60

    model.learn(total_timesteps=args.steps, callback=Log())
    log.close()
    minutes = (time.perf_counter() - start) / 60
    model.save(out / "model.zip")
    venv.save(str(out / "vecnormalize.pkl"))
    venv.close()
    return model, venv, {"algo": "ppo", "env_steps": int(model.num_timesteps), "episodes": len(rows), "minutes": round(minutes, 2),
                         "prepare_minutes": round(prepared, 2), "rows": rows}


_ENV: Any = None  # a training worker's env (made once per process, in _start_worker)


def _start_worker(kwargs: dict) -> None:
    global _ENV
    _ENV = gymnasium.make(ENV_ID, **kwargs)


def _episode(job: tuple[str, np.ndarray, int]) -> dict:
    """One training episode of a ``family`` policy ``theta`` on a seed (in a worker process)."""
    family, theta, seed = job
    r = episode(_ENV, FAMILIES[family](_ENV, theta), seed)
    return {"steps": r["steps"], "return": r["return"], "coverage_ratio": r["final_ratio"],
            **{k: r[k] for k in ("coverage_advantage", "collisions", "clearance")}}


def train_search(args: argparse.Namespace, out: Path) -> tuple[Any, dict]:
    """CMA-ES over the numbers of a ``--family`` policy (``Lane``'s seven, ``Hopper``'s six), from all zeros: each
    generation evaluates every candidate on the same ``--seeds-per-generation`` training seeds (common random
    numbers: the candidates are ranked on equal terms) and moves toward the higher mean return; the trained
    policy is the search's mean when the budget ends."""
    from cmaes import CMA

    family = FAMILIES[args.family]
    seeds, start, prepared = prepare_training(args)
    bound = np.full((len(family.PARAMS), 2), [-args.theta_bound, args.theta_bound])
    search = CMA(mean=np.zeros(len(family.PARAMS)), sigma=args.sigma, bounds=bound, seed=args.seed,
                 population_size=args.population)
    rng = np.random.default_rng(args.seed)
    rows: list[dict] = []
    steps, generation = 0, 0
    log = open(out / "learning.csv", "w", newline="")
    writer = csv.DictWriter(log, ["episode", "generation", "env_steps", "minutes", "return", *LOG_KEYS])
    writer.writeheader()
    context = multiprocessing.get_context("fork")
    with context.Pool(args.workers, _start_worker, (env_args(args, "kinematic"),)) as pool:
        while (time.perf_counter() - start) < args.minutes * 60 and steps < args.steps:
            generation += 1
            batch = [int(s) for s in rng.choice(seeds, min(args.seeds_per_generation, len(seeds)), replace=False)]
            thetas = [search.ask() for _ in range(search.population_size)]
            results = pool.map(_episode, [(args.family, theta, seed) for theta in thetas for seed in batch])
            told = []
            for k, theta in enumerate(thetas):
                mine = results[k * len(batch):(k + 1) * len(batch)]
                told.append((theta, -float(np.mean([r["return"] for r in mine]))))  # CMA minimises
                for r in mine:
                    steps += r["steps"]
                    row = {"episode": len(rows) + 1, "generation": generation, "env_steps": steps,
                           "minutes": round((time.perf_counter() - start) / 60, 3),
                           "return": round(float(r["return"]), 6), **{k2: round(float(r[k2]), 6) for k2 in LOG_KEYS}}
                    rows.append(row)
                    writer.writerow(row)
            log.flush()
            search.tell(told)
            if not args.quiet:
                recent = rows[-len(results):]
                print(f"  gen {generation:3d} {steps:>7} steps {rows[-1]['minutes']:6.1f} min  return "
                      f"{np.mean([r['return'] for r in recent]):+8.3f}  clearance "
                      f"{np.mean([r['clearance'] for r in recent]):+.4f}  contact "
                      f"{np.mean([r['collisions'] > 0 for r in recent]):.2f}  mean theta "
                      f"{np.array2string(search.mean, precision=2, suppress_small=True)}", flush=True)
    log.close()
    theta = np.asarray(search.mean, dtype=float)
    policy = family(gymnasium.make(ENV_ID, **env_args(args, "kinematic")), theta)
    named = {"family": args.family, **dict(zip(family.PARAMS, map(float, theta)))}
    (out / "policy.json").write_text(json.dumps(named, indent=2) + "\n")
    minutes = (time.perf_counter() - start) / 60
    return policy, {"algo": "cmaes", "family": args.family, "env_steps": steps, "episodes": len(rows),
                    "generations": generation, "minutes": round(minutes, 2), "prepare_minutes": round(prepared, 2),
                    "theta": named, "rows": rows}


class Trained:
    """The trained policy as a covmj baseline: observation (VecNormalize's statistics) -> deterministic action."""

    def __init__(self, model: Any, venv: Any) -> None:
        self.model, self.venv = model, venv

    def reset(self, seed: int = 0) -> None:
        pass

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        action, _ = self.model.predict(self.venv.normalize_obs(obs[None]), deterministic=True)
        return action[0]


_TRAINED: Any = None  # the policy the evaluation workers inherit (forked)
_REHEARSE: tuple[int, int] = (0, 3)  # --rehearse, --rehearsals (forked with the workers)
REHEARSED = "rehearsal"


def rehearsal(env: Any, trained: Any, draws: int, rehearsals: int) -> Rehearsal:
    """The rehearsing perturber: the trained policy (a ``Lane``'s or ``Hopper``'s numbers) and ``draws`` programs
    of each of the paper's obstacle processes, rehearsed on a kinematic copy of ``env``."""
    make = maker_of(trained)
    return Rehearsal.paper_programs(env, draws, extra=[make] if make else [], extra_names=["trained"] if make else [],
                                    rehearsals=rehearsals)


def maker_of(trained: Any) -> Callable | None:
    """``env -> policy`` making the trained policy again with its numbers when it is of one of the ``FAMILIES``
    (a PPO policy: None)."""
    return partial(type(trained), theta=trained.theta) if isinstance(trained, tuple(FAMILIES.values())) else None


def acting_in(env: Any, trained: Any) -> Any:
    """The trained policy made for ``env``: a ``Hopper`` asks the task of the env it was made with where an entry
    fits, so the one trained (made with a training env) is made again, with its numbers, for each env it plays."""
    make = maker_of(trained)
    return trained if make is None else make(env)


def judged(args: argparse.Namespace) -> str:
    """The perturber the target is judged on: the rehearsal when there is one, else the trained policy."""
    return REHEARSED if args.rehearse else "trained"


def _evaluate(job: tuple[dict, int]) -> list[dict]:
    """Every policy on one held-out seed under one plant (in a worker process)."""
    kwargs, seed = job
    physics = kwargs["physics"]
    env = gymnasium.make(ENV_ID, **kwargs)
    draws, rehearsals = _REHEARSE
    policies = [(REHEARSED, rehearsal(env, _TRAINED, draws, rehearsals), None)] if draws else []
    policies += [("trained", acting_in(env, _TRAINED), None), ("nothing", DoNothing(env), None),
                 ("random", RandomPolicy(env), None)]
    policies += [(f"({c})", DoNothing(env), {"case": c}) for c in paper_cases()]
    window = kwargs["perturb_seconds"]  # a longer window than the cases' 20 s: each process also kept up for all of it
    policies += [(f"({c}) for {window:g} s", PaperCase(env, c, stop_time=window), None)
                 for c, p in paper_cases().items() if p.rate > 0 and window > p.stop_time]
    policies += [("squeeze (scripted)", Squeeze(env), None)]  # a hand-written adversary, for reference
    rows = []
    for name, policy, options in policies:
        r = episode(env, policy, seed, options)
        played = isinstance(policy, Rehearsal)  # what it chose, and the mean return it rehearsed for it
        rows.append({"physics": physics, "seed": seed, "policy": name, "return": r["return"],
                     "final_ratio": r["final_ratio"], "advantage": r["coverage_advantage"],
                     "collisions": r["collisions"], "clearance": r["clearance"],
                     "played": policy.chosen_name if played else "",
                     "rehearsed": (0.0 if policy.chosen is None else float(policy.scores[policy.chosen].mean()))
                     if played else ""})
    env.close()
    return rows


def evaluate(args: argparse.Namespace, trained: Any, out: Path) -> list[dict]:
    global _TRAINED, _REHEARSE
    _TRAINED, _REHEARSE = trained, (args.rehearse, args.rehearsals)
    jobs = [(env_args(args, physics), seed) for physics in args.eval_physics for seed in eval_seeds(args)]
    rows: list[dict] = []
    with multiprocessing.get_context("fork").Pool(args.workers) as pool:
        for k, done in enumerate(pool.imap(_evaluate, jobs)):
            rows += done
            if not args.quiet:
                print(f"  evaluated {k + 1}/{len(jobs)} (seed {done[0]['seed']}, {done[0]['physics']})", flush=True)
    with open(out / "evaluation.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    return rows


def mcnemar_p(a: np.ndarray, b: np.ndarray) -> float:
    """McNemar's exact test of two matched yes/no outcomes (a run with contact or not, same seeds): two-sided
    binomial p of the discordant pairs; 1 when there are none."""
    from scipy import stats

    only_a, only_b = int(np.sum(a & ~b)), int(np.sum(b & ~a))
    return 1.0 if only_a + only_b == 0 else float(stats.binomtest(only_a, only_a + only_b, 0.5).pvalue)


def target_met(objective: str, policy: str, clearance: Any, contact_p: float, more_contact: bool, ratio: Any) -> bool:
    """Whether the trained policy beats ``policy`` as the objective's target asks (paired, p < 0.05): coverage,
    a lower final H/bound than do-nothing and every paper case; collision, a lower smallest clearance or more
    runs with contact than random and case (vi)."""
    if objective == "coverage":  # the paper's cases as the paper runs them (not the processes kept up longer)
        wanted = policy == "nothing" or policy in {f"({c})" for c in paper_cases()}
        return not wanted or (ratio.diff.mean < 0 and ratio.t_p < 0.05)
    if policy not in ("random", "(vi)"):
        return True
    return (clearance.diff.mean < 0 and clearance.t_p < 0.05) or (more_contact and contact_p < 0.05)


def eval_seeds(args: argparse.Namespace) -> range:
    return range(args.eval_seed_start, args.eval_seed_start + args.eval_seeds)


def compare(args: argparse.Namespace, rows: list[dict], learned: dict, out: Path) -> str:
    from covmj.experiments.stats import clopper_pearson, format_p, paired

    metric = "final_ratio" if args.objective == "coverage" else "clearance"
    me, held = judged(args), eval_seeds(args)
    how = (f" The judged perturber is `{REHEARSED}`: each episode it rehearses the trained policy and "
           f"{args.rehearse} draw(s) of each of the paper's obstacle processes (iii)-(vi), each {args.rehearsals} time(s), on a "
           f"kinematic copy of the env from the observed start and plays the best." if args.rehearse else "")
    lines = [f"# Perturber ({args.objective}) against the baselines, paired on held-out seeds",
             "", f"Training ({learned['algo']}): {learned['env_steps']} env steps ({learned['episodes']} episodes) in "
             f"{learned['minutes']:.1f} min wall on the kinematic plant; seeds 0-{args.train_seeds - 1} for "
             f"training, {held.start}-{held.stop - 1} held out.{how} Each row: n = {len(held)} held-out seeds, "
             f"one episode each; differences are {me} - policy on the same seed (paired t-test and Wilcoxon "
             f"signed-rank p, two-sided); runs with contact: exact Clopper-Pearson 95 % interval, McNemar's exact "
             f"test against {me}'s runs.", ""]
    verdicts = {}
    for physics in args.eval_physics:
        by: dict = {}
        for r in rows:
            if r["physics"] == physics:
                by.setdefault(r["policy"], {})[r["seed"]] = r
        seeds = sorted(by[me])
        col = lambda p, k: np.array([by[p][s][k] for s in seeds], dtype=float)  # noqa: E731
        lines += [f"## {physics}", "", "| policy | final H/bound | advantage over twin | smallest clearance (m) | "
                  f"runs with contact [95 %] | {me} - policy ({metric}) [95 %] | t-test p | Wilcoxon p | "
                  "McNemar p (contact) |", "|---|---|---|---|---|---|---|---|---|"]
        ok, unbeaten = True, []
        mine = col(me, "collisions") > 0
        for p in by:
            ratio, adv, clear = col(p, "final_ratio"), col(p, "advantage"), col(p, "clearance")
            contact = col(p, "collisions") > 0
            runs = clopper_pearson(int(contact.sum()), len(seeds))
            cells = ["", "", "", ""]
            if p != me:
                c_ratio, c_clear = paired(col(me, "final_ratio"), ratio), paired(col(me, "clearance"), clear)
                c = c_ratio if metric == "final_ratio" else c_clear
                contact_p = mcnemar_p(mine, contact)
                cells = [f"{c.diff.mean:+.5f} [{c.diff.low:+.5f}, {c.diff.high:+.5f}]", format_p(c.t_p),
                         format_p(c.p), format_p(contact_p)]
                ok = ok and target_met(args.objective, p, c_clear, contact_p, mine.sum() > contact.sum(), c_ratio)
                if not (c.diff.mean < 0 and c.t_p < 0.05):
                    unbeaten.append(f"{p} ({c.diff.mean:+.5f}, p {format_p(c.t_p)})")
            lines.append(f"| {p} | {ratio.mean():.4f} ± {ratio.std(ddof=1) if len(ratio) > 1 else 0:.4f} | "
                         f"{adv.mean():+.5f} | {clear.mean():.4f} | {int(contact.sum())}/{len(seeds)} "
                         f"[{runs.low:.2f}, {runs.high:.2f}] | " + " | ".join(cells) + " |")
        verdicts[physics] = bool(ok)
        wanted = ("below do-nothing and every paper case in final H/bound" if args.objective == "coverage" else
                  "below random and case (vi) in smallest clearance, or more runs with contact")
        lines += ["", f"Target met under {physics}: {'yes' if ok else 'no'} ({me} {wanted}, p < 0.05). {me} is "
                  f"not below these in {metric} at p < 0.05: {', '.join(unbeaten) or 'none'}.", "",
                  spread_summary({p: col(p, "return") for p in by}, physics), ""]
        if args.rehearse:
            lines += [rehearsal_summary([by[REHEARSED][s] for s in seeds], physics), ""]
    if {"kinematic", "mujoco"} <= set(args.eval_physics):
        key = "advantage" if args.objective == "coverage" else "clearance"
        k = np.array([r[key] for r in rows if r["physics"] == "kinematic" and r["policy"] == me])
        m = np.array([r[key] for r in rows if r["physics"] == "mujoco" and r["policy"] == me])
        c = paired(m, k)
        lines += [f"Kinematic-to-MuJoCo gap of {me}'s {key}: {k.mean():+.5f} (kinematic) -> "
                  f"{m.mean():+.5f} (MuJoCo), paired difference {c.diff.mean:+.5f} [{c.diff.low:+.5f}, "
                  f"{c.diff.high:+.5f}], t-test p {format_p(c.t_p)}.", ""]
    text = "\n".join(lines)
    (out / "comparison.md").write_text(text + "\n")
    (out / "verdict.json").write_text(json.dumps({"objective": args.objective, "target_met": verdicts,
                                                  **{k: v for k, v in learned.items() if k != "rows"}}, indent=2))
    return text


def spread_summary(returns: dict[str, np.ndarray], physics: str) -> str:
    """The issue's spread bar: each policy's sd of the return across the held-out starts (one episode each, so the
    start's share and the draw's together), over the gap |mean(do-nothing) - mean(random)|; at most 1 meets it."""
    gap = abs(float(returns["nothing"].mean() - returns["random"].mean()))
    if len(returns["nothing"]) < 2 or gap == 0:
        return f"Spread under {physics}: not measured (needs 2 or more seeds and a gap)."
    ratios = {p: float(r.std(ddof=1)) / gap for p, r in returns.items()}
    over = [p for p, q in ratios.items() if q > 1]
    return (f"Spread under {physics} (sd of the return across the {len(returns['nothing'])} starts over the gap "
            f"|mean(nothing) - mean(random)| = {gap:.5f}): " + ", ".join(f"{p} {q:.2f}" for p, q in ratios.items())
            + (f"; above 1: {', '.join(over)}." if over else "; every policy at most 1."))


def rehearsal_summary(rows: list[dict], physics: str) -> str:
    """What the rehearsal played on the held-out seeds (by kind: the trained policy, a paper case's draws, nothing)
    and its rehearsed (kinematic model) against its realised return, paired."""
    from covmj.experiments.stats import format_p, paired

    kinds: dict[str, int] = {}
    for r in rows:
        kind = r["played"].split(" #")[0]
        kinds[kind] = kinds.get(kind, 0) + 1
    played = ", ".join(f"{kind} on {n}" for kind, n in sorted(kinds.items(), key=lambda kv: -kv[1]))
    c = paired(np.array([r["return"] for r in rows]), np.array([r["rehearsed"] for r in rows], dtype=float))
    return (f"Under {physics} the rehearsal played: {played} (of {len(rows)} seeds). Its return, realised - "
            f"rehearsed on the model: {c.diff.mean:+.5f} [{c.diff.low:+.5f}, {c.diff.high:+.5f}], t-test p "
            f"{format_p(c.t_p)} (rehearsed mean {c.mean_b:+.5f}).")


def plot(rows: list[dict], out: Path, objective: str, algo: str) -> None:
    """The learning curve: per episode (dots) and a running mean (line) of the return, the final H/bound, the
    smallest clearance and the collisions, against env steps."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not rows:
        return
    steps = np.array([r["env_steps"] for r in rows])
    panels = (("return", "return"), ("coverage_ratio", "final H / bound"), ("clearance", "smallest clearance (m)"),
              ("collisions", "collision onsets per episode"))
    fig, axes = plt.subplots(1, 4, figsize=(15, 3.2))
    for ax, (key, label) in zip(axes, panels):
        y = np.array([r[key] for r in rows])
        w = max(1, len(y) // 20)
        ax.plot(steps, y, ".", ms=2, alpha=0.3)
        if len(y) >= w:
            ax.plot(steps[w - 1:], np.convolve(y, np.ones(w) / w, "valid"), "-", lw=2)
        ax.set_xlabel("env steps")
        ax.set_title(label, fontsize=10)
    if objective == "collision":
        axes[2].set_yscale("symlog", linthresh=1e-3)  # contact is a negative gap (overlap depth)
    contact = sum(r["collisions"] > 0 for r in rows)
    fig.suptitle(f"covmj/Perturbation-v1, objective {objective!r}, kinematic plant, {algo}: {len(rows)} episodes, "
                 f"{rows[-1]['minutes']:.1f} min, {contact} with contact", fontsize=11)
    fig.tight_layout()
    fig.savefig(out / "learning.png", dpi=110)
    plt.close(fig)


def film(args: argparse.Namespace, trained: Any, out: Path) -> Path | None:
    env = gymnasium.make(ENV_ID, **env_args(args, "mujoco"))
    policy = rehearsal(env, trained, args.rehearse, args.rehearsals) if args.rehearse else acting_in(env, trained)
    episode(env, policy, args.eval_seed_start)
    folder = env.unwrapped.write_run(out / "episode")
    env.close()
    try:
        from covmj.render import render_run

        return render_run(folder, folder / "video.mp4")
    except Exception as err:  # noqa: BLE001 (no OpenGL backend here: the run folder can be rendered elsewhere)
        print(f"no video ({type(err).__name__}: {str(err).splitlines()[0] if str(err) else ''}); "
              f"render it with MUJOCO_GL=egl covmj render {folder}", file=sys.stderr)
        return None


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--objective", choices=("coverage", "collision"), default="coverage")
    parser.add_argument("--algo", choices=("cmaes", "ppo"), default="cmaes",
                        help="cmaes: CMA-ES over a Lane policy's seven numbers; ppo: stable-baselines3 (covmj[rl])")
    parser.add_argument("--minutes", type=float, default=18.0, help="training wall-time budget")
    parser.add_argument("--steps", type=int, default=1_000_000, help="training env steps at most")
    parser.add_argument("--train-seeds", type=int, default=200)
    parser.add_argument("--eval-seeds", type=int, default=20, help="held-out seeds")
    parser.add_argument("--eval-seed-start", type=int, default=1000, help="the first held-out seed")
    parser.add_argument("--rehearse", type=int, default=0, metavar="D",
                        help="also judge a perturber that rehearses the trained policy and D programs of each of the "
                             "paper's obstacle processes on a kinematic copy of the env, then plays the best (0: no)")
    parser.add_argument("--rehearsals", type=int, default=3, help="rehearsals per candidate (--rehearse)")
    parser.add_argument("--eval-physics", nargs="+", default=["mujoco", "kinematic"])
    parser.add_argument("--episode-seconds", type=float, default=40.0)
    parser.add_argument("--perturb-seconds", type=float, default=20.0, help="the policy acts until then")
    parser.add_argument("--workers", type=int, default=2, help="processes (training envs, preparation, evaluation)")
    parser.add_argument("--seed", type=int, default=0)
    cma = parser.add_argument_group("cmaes")
    cma.add_argument("--family", choices=tuple(FAMILIES), default="lane",
                     help="lane: Lane's seven numbers (one entry in a chosen robot's lane); hopper: Hopper's six (shake "
                          "a settled team until it rests low enough; needs a window with room for several shakes)")
    cma.add_argument("--population", type=int, default=8, help="candidates per generation")
    cma.add_argument("--seeds-per-generation", type=int, default=4, help="training seeds each candidate runs")
    cma.add_argument("--sigma", type=float, default=1.0, help="the search's initial step size")
    cma.add_argument("--theta-bound", type=float, default=3.0, help="each of the numbers in [-b, b]")
    ppo = parser.add_argument_group("ppo")
    ppo.add_argument("--policy", choices=("attention", "mlp"), default="attention",
                     help="attention: the actor can aim at a robot (attention_policy); mlp: SB3's MlpPolicy")
    ppo.add_argument("--envs", type=int, default=2, help="training envs (one process each with --workers > 1)")
    ppo.add_argument("--n-steps", type=int, default=512)
    ppo.add_argument("--batch-size", type=int, default=256)
    ppo.add_argument("--learning-rate", type=float, default=3e-4)
    ppo.add_argument("--gamma", type=float, default=1.0, help="1: the return is the final advantage exactly")
    ppo.add_argument("--log-std-init", type=float, default=-0.5, help="initial log std of the Gaussian policy")
    parser.add_argument("--no-video", action="store_true")
    parser.add_argument("--smoke", action="store_true", help="a few hundred steps, short episodes, one eval seed")
    parser.add_argument("--quiet", action="store_true")
    parser.add_argument("--out", type=Path, default=Path("runs/perturber"))
    args = parser.parse_args(argv)
    if args.rehearse < 0 or args.rehearsals < 1:
        parser.error(f"--rehearse: expected D >= 0 and --rehearsals >= 1, got {args.rehearse} and {args.rehearsals}")
    if args.smoke:
        args.rehearsals = 1
        args.steps, args.train_seeds, args.eval_seeds, args.episode_seconds, args.perturb_seconds = 256, 2, 1, 8.0, 4.0
        args.envs, args.n_steps, args.batch_size, args.eval_physics, args.no_video = 2, 64, 64, ["kinematic"], True
        args.workers, args.population, args.seeds_per_generation = 1, 4, 2
    if args.algo == "ppo":
        try:
            import stable_baselines3  # noqa: F401
        except ImportError:
            print("train_perturber.py --algo ppo needs stable-baselines3: pip install 'covmj[rl]'", file=sys.stderr)
            return 2
        import torch

        torch.set_num_threads(1)  # the envs use the cores
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    print(f"training on {ENV_ID} (kinematic, objective {args.objective!r}, {args.algo}) for {args.minutes:g} min "
          f"or {args.steps} steps; load average {os.getloadavg()[0]:.1f}", flush=True)
    if args.algo == "ppo":
        model, venv, learned = train(args, out)
        trained: Any = Trained(model, venv)
    else:
        trained, learned = train_search(args, out)
    plot(learned["rows"], out, args.objective, args.algo)
    print(f"trained: {learned['env_steps']} steps in {learned['minutes']:.1f} min; evaluating on "
          f"{args.eval_seeds} held-out seeds under {', '.join(args.eval_physics)}", flush=True)
    rows = evaluate(args, trained, out)
    print(compare(args, rows, learned, out))
    if not args.no_video:
        video = film(args, trained, out)
        if video is not None:
            print(f"video: {video}")
    print(f"total {(time.perf_counter() - start) / 60:.1f} min wall; load average {os.getloadavg()[0]:.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
