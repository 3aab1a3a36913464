"""Train a perturber on covmj/Perturbation-v1 (kinematic plant), evaluate it under MuJoCo on held-out seeds.

    pip install 'covmj[rl]'          # stable-baselines3 (and torch; a CPU build is enough)
    MUJOCO_GL=egl python examples/train_perturber.py --out runs/perturber          # ~30 min on 2 cores
    python examples/train_perturber.py --smoke --out /tmp/smoke                     # a few hundred steps

What it does, in order (every number lands in ``--out``):

1. PPO (stable-baselines3, ``VecNormalize``) on ``covmj/Perturbation-v1`` with ``physics="kinematic"`` (the
   paper's physics, the cheap plant), episodes reset on the training seeds ``0 .. train_seeds - 1``, until
   ``--minutes`` of wall time or ``--steps`` env steps. ``learning.csv``: one row per episode (env steps,
   minutes, return, final H/bound, advantage over the twin, collisions, smallest clearance); ``learning.png``.
2. The trained policy (deterministic), do-nothing, random and the paper's cases (i)-(vi) (``reset(options=
   {"case": ...})`` with no policy entries) on the held-out seeds ``1000 ..``, under MuJoCo and under the
   kinematic plant: ``evaluation.csv`` (a row per policy, plant and seed) and ``comparison.md`` (paired
   differences on the same seeds: mean, 95 % t-interval, paired t-test and Wilcoxon p; the kinematic-to-MuJoCo
   gap of the trained policy).
3. One held-out episode of the trained policy under MuJoCo as a run folder ``episode/`` (``covmj render`` draws
   it, ``covmj run episode/scenario.toml`` runs it again) and its video ``episode/video.mp4`` (needs an OpenGL
   backend: ``MUJOCO_GL=egl``).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import multiprocessing
import os
import sys
import time
from pathlib import Path
from typing import Any, Callable

import gymnasium
import numpy as np

import covmj  # noqa: F401  (registers the ids)
from covmj.envs.baselines import DoNothing, RandomPolicy, Squeeze, episode, paper_cases

ENV_ID = "covmj/Perturbation-v1"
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


def train(args: argparse.Namespace, out: Path) -> tuple[Any, Any, dict]:
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecNormalize

    seeds = list(range(args.train_seeds))
    start = time.perf_counter()
    prepare(args, "kinematic", seeds)
    prepared = (time.perf_counter() - start) / 60
    if not args.quiet:
        print(f"  converged starts and twins of {len(seeds)} training seeds: {prepared:.1f} min", flush=True)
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
    return model, venv, {"env_steps": int(model.num_timesteps), "episodes": len(rows), "minutes": round(minutes, 2),
                         "prepare_minutes": round(prepared, 2), "rows": rows}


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


def _evaluate(job: tuple[dict, int]) -> list[dict]:
    """Every policy on one held-out seed under one plant (in a worker process)."""
    kwargs, seed = job
    physics = kwargs["physics"]
    env = gymnasium.make(ENV_ID, **kwargs)
    policies = [("trained", _TRAINED, None), ("nothing", DoNothing(env), None), ("random", RandomPolicy(env), None)]
    policies += [(f"({c})", DoNothing(env), {"case": c}) for c in paper_cases()]
    policies += [("squeeze (scripted)", Squeeze(env), None)]  # a hand-written adversary, for reference
    rows = []
    for name, policy, options in policies:
        r = episode(env, policy, seed, options)
        rows.append({"physics": physics, "seed": seed, "policy": name, "return": r["return"],
                     "final_ratio": r["final_ratio"], "advantage": r["coverage_advantage"],
                     "collisions": r["collisions"], "clearance": r["clearance"]})
    env.close()
    return rows


def evaluate(args: argparse.Namespace, trained: Trained, out: Path) -> list[dict]:
    global _TRAINED
    _TRAINED = trained
    jobs = [(env_args(args, physics), seed) for physics in args.eval_physics
            for seed in range(1000, 1000 + args.eval_seeds)]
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


def paired(a: np.ndarray, b: np.ndarray) -> dict:
    """Paired comparison of a - b over the same seeds: mean, 95 % t-interval, t-test and Wilcoxon p (two-sided)."""
    from scipy import stats

    d = np.asarray(a, dtype=float) - np.asarray(b, dtype=float)
    n = len(d)
    mean = float(d.mean())
    if n < 2 or np.all(d == 0):  # one seed tests nothing; identical runs differ by nothing
        p = math.nan if n < 2 else 1.0
        return {"n": n, "mean": mean, "low": mean, "high": mean, "t_p": p, "wilcoxon_p": p}
    se = float(d.std(ddof=1) / math.sqrt(n))
    half = float(stats.t.ppf(0.975, n - 1) * se)
    return {"n": n, "mean": mean, "low": mean - half, "high": mean + half,
            "t_p": float(stats.ttest_rel(a, b).pvalue), "wilcoxon_p": float(stats.wilcoxon(d).pvalue)}


def compare(args: argparse.Namespace, rows: list[dict], learned: dict, out: Path) -> str:
    metric = "final_ratio" if args.objective == "coverage" else "clearance"
    lines = [f"# Trained perturber ({args.objective}) against the baselines, paired on held-out seeds",
             "", f"Training: {learned['env_steps']} env steps ({learned['episodes']} episodes) in "
             f"{learned['minutes']:.1f} min wall on the kinematic plant; seeds {args.train_seeds} for training, "
             f"1000-{999 + args.eval_seeds} held out.", ""]
    verdicts = {}
    for physics in args.eval_physics:
        by = {}
        for r in rows:
            if r["physics"] == physics:
                by.setdefault(r["policy"], {})[r["seed"]] = r
        seeds = sorted(by["trained"])
        col = lambda p, k=metric: np.array([by[p][s][k] for s in seeds])  # noqa: E731
        lines += [f"## {physics}", "", f"| policy | final H/bound | advantage over twin | clearance (m) | runs with "
                  f"contact | trained - policy ({metric}) | 95 % interval | t-test p | Wilcoxon p |",
                  "|---|---|---|---|---|---|---|---|---|"]
        ok = True
        for p in by:
            ratio, adv, clear = col(p, "final_ratio"), col(p, "advantage"), col(p, "clearance")
            contact = int(np.sum(col(p, "collisions") > 0))
            cells = ["", "", "", ""]
            if p != "trained":
                c = paired(col("trained"), col(p))
                cells = [f"{c['mean']:+.5f}", f"[{c['low']:+.5f}, {c['high']:+.5f}]", f"{c['t_p']:.3g}",
                         f"{c['wilcoxon_p']:.3g}"]
                if p == "nothing" or p.startswith("(") and (args.objective == "coverage" or p == "(vi)") \
                        or p == "random" and args.objective == "collision":
                    ok = ok and c["mean"] < 0 and c["t_p"] < 0.05
            lines.append(f"| {p} | {ratio.mean():.4f} ± {ratio.std(ddof=1) if len(ratio) > 1 else 0:.4f} | "
                         f"{adv.mean():+.5f} | {clear.mean():.4f} | {contact}/{len(seeds)} | " + " | ".join(cells) + " |")
        verdicts[physics] = ok
        lines += ["", f"Target met under {physics}: {'yes' if ok else 'no'} (trained below "
                  f"{'do-nothing and every paper case' if args.objective == 'coverage' else 'random and case (vi)'}"
                  f" in {metric}, paired t-test p < 0.05).", ""]
    if {"kinematic", "mujoco"} <= set(args.eval_physics):
        k = np.array([r["advantage"] for r in rows if r["physics"] == "kinematic" and r["policy"] == "trained"])
        m = np.array([r["advantage"] for r in rows if r["physics"] == "mujoco" and r["policy"] == "trained"])
        c = paired(m, k)
        lines += [f"Kinematic-to-MuJoCo gap of the trained policy's advantage: {k.mean():+.5f} (kinematic) -> "
                  f"{m.mean():+.5f} (MuJoCo), paired difference {c['mean']:+.5f} [{c['low']:+.5f}, {c['high']:+.5f}], "
                  f"t-test p {c['t_p']:.3g}.", ""]
    text = "\n".join(lines)
    (out / "comparison.md").write_text(text + "\n")
    (out / "verdict.json").write_text(json.dumps({"objective": args.objective, "target_met": verdicts,
                                                  **{k: v for k, v in learned.items() if k != "rows"}}, indent=2))
    return text


def plot(rows: list[dict], out: Path, objective: str) -> None:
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
        axes[2].set_yscale("log")
    contact = sum(r["collisions"] > 0 for r in rows)
    fig.suptitle(f"covmj/Perturbation-v1, objective {objective!r}, kinematic plant, PPO: {len(rows)} episodes, "
                 f"{rows[-1]['minutes']:.1f} min, {contact} with contact", fontsize=11)
    fig.tight_layout()
    fig.savefig(out / "learning.png", dpi=110)
    plt.close(fig)


def film(args: argparse.Namespace, trained: Trained, out: Path) -> Path | None:
    env = gymnasium.make(ENV_ID, **env_args(args, "mujoco"))
    episode(env, trained, 1000)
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
    parser.add_argument("--policy", choices=("attention", "mlp"), default="attention",
                        help="attention: the actor can aim at a robot (attention_policy); mlp: SB3's MlpPolicy")
    parser.add_argument("--minutes", type=float, default=18.0, help="training wall-time budget")
    parser.add_argument("--steps", type=int, default=1_000_000, help="training env steps at most")
    parser.add_argument("--train-seeds", type=int, default=200)
    parser.add_argument("--eval-seeds", type=int, default=20)
    parser.add_argument("--eval-physics", nargs="+", default=["mujoco", "kinematic"])
    parser.add_argument("--episode-seconds", type=float, default=40.0)
    parser.add_argument("--perturb-seconds", type=float, default=20.0, help="the policy acts until then")
    parser.add_argument("--workers", type=int, default=2, help="processes (training envs, preparation, evaluation)")
    parser.add_argument("--envs", type=int, default=2, help="training envs (one process each with --workers > 1)")
    parser.add_argument("--n-steps", type=int, default=512)
    parser.add_argument("--batch-size", type=int, default=256)
    parser.add_argument("--learning-rate", type=float, default=3e-4)
    parser.add_argument("--gamma", type=float, default=1.0, help="1: the return is the final advantage exactly")
    parser.add_argument("--log-std-init", type=float, default=-0.5, help="initial log std of the Gaussian policy")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--no-video", action="store_true")
    parser.add_argument("--smoke", action="store_true", help="a few hundred steps, short episodes, one eval seed")
    parser.add_argument("--quiet", action="store_true")
    parser.add_argument("--out", type=Path, default=Path("runs/perturber"))
    args = parser.parse_args(argv)
    if args.smoke:
        args.steps, args.train_seeds, args.eval_seeds, args.episode_seconds, args.perturb_seconds = 256, 2, 1, 8.0, 4.0
        args.envs, args.n_steps, args.batch_size, args.eval_physics, args.no_video = 2, 64, 64, ["kinematic"], True
        args.workers = 1
    try:
        import stable_baselines3  # noqa: F401
    except ImportError:
        print("train_perturber.py needs stable-baselines3: pip install 'covmj[rl]'", file=sys.stderr)
        return 2
    import torch

    torch.set_num_threads(1)  # the envs use the cores
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    print(f"training on {ENV_ID} (kinematic, objective {args.objective!r}) for {args.minutes:g} min "
          f"or {args.steps} steps; load average {os.getloadavg()[0]:.1f}", flush=True)
    model, venv, learned = train(args, out)
    plot(learned["rows"], out, args.objective)
    trained = Trained(model, venv)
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
