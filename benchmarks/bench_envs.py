"""The Perturbation envs: baselines' returns over seeds, and env steps per second, v0 beside v1 under both plants.

    python benchmarks/bench_envs.py [--seeds N] [--draws K] [--skip-baselines] [--skip-speed] [--skip-shares]
                                    [--update-docs]

Baselines, over seeds 0..N-1 (default arguments, 40 s episodes):

* ``covmj/Perturbation-v0``: the paper's cases (i)-(vi) replayed as fixed policies inside the env
  (``covmj.envs.baselines.PaperCase``) and a random policy: return, final H / lower bound, collisions.
* ``covmj/Perturbation-v1`` (MuJoCo and kinematic; kinematic with the policy acting for all 40 s; kinematic
  with ``objective="collision"``):
  doing nothing, random actions and the paper's cases (``reset(options={"case": c})``, no policy entries) from
  the seed's converged team: return, final H / bound, advantage over the twin, smallest clearance, runs with
  contact. Then the spread test of the issue: for each
  fixed policy, the standard deviation of its return across starts against the difference between the
  do-nothing and the random mean returns, for v0 and for v1.
* The start's share of that spread (v1, kinematic): random actions and the paper's obstacle processes
  (``PaperCase``, several draws of the entry places on each converged team), each episode's return split
  into the spread within a start (the draws) and between starts (one-way random-effects ANOVA).

Speed, in one run on one core: env steps per second (CPU seconds, ``time.process_time``, robust to a shared
machine, and wall seconds) of Perturbation-v0 (MuJoCo) and Perturbation-v1 under MuJoCo and the kinematic
plant, random actions, seeds whose converged start and twin are cached; and what a reset costs v1 on a new
seed (the deployment run and the twin) and on a cached one.

``--update-docs`` writes the tables into docs/envs.md between their ``<!-- bench_envs: NAME -->`` markers.
"""

from __future__ import annotations

import argparse
import os
import re
import statistics
import time
from pathlib import Path

import gymnasium
import numpy as np

import covmj  # noqa: F401  (registers the ids)
from covmj.envs.baselines import DoNothing, PaperCase, RandomPolicy, Squeeze, episode, paper_cases

DOC = Path(__file__).resolve().parents[1] / "docs" / "envs.md"


def _sd(x: list[float]) -> float:
    return statistics.stdev(x) if len(x) > 1 else 0.0


def baselines_v0(seeds: int) -> tuple[str, dict[str, list[float]]]:
    env = gymnasium.make("covmj/Perturbation-v0")
    lines = ["| policy  | return (mean ± sd) | final H / bound (mean ± sd) | collisions |",
             "|---------|--------------------|-----------------------------|------------|"]
    returns = {}
    policies = [(f"({c})", PaperCase(env, c)) for c in paper_cases()] + [("random", RandomPolicy(env)),
                                                                          ("nothing", DoNothing(env))]
    for label, policy in policies:
        rows = [episode(env, policy, seed) for seed in range(seeds)]
        ret, ratio = [r["return"] for r in rows], [r["final_ratio"] for r in rows]
        returns[label] = ret
        lines.append(f"| {label:<7} | {statistics.mean(ret):.3f} ± {_sd(ret):.3f} | {statistics.mean(ratio):.4f} ± "
                     f"{_sd(ratio):.4f} | {statistics.mean(r['collisions'] for r in rows):.1f} |")
        print(lines[-1], flush=True)
    env.close()
    return "\n".join(lines), returns


def baselines_v1(seeds: int, physics: str, **kwargs) -> tuple[str, dict[str, list[float]]]:
    env = gymnasium.make("covmj/Perturbation-v1", physics=physics, **kwargs)
    lines = ["| policy  | return (mean ± sd) | final H / bound | advantage over twin | smallest clearance (m) | "
             "runs with contact |", "|---|---|---|---|---|---|"]
    returns = {}
    policies = [("nothing", DoNothing(env), None), ("random", RandomPolicy(env), None)]
    policies += [(f"({c})", DoNothing(env), {"case": c}) for c in paper_cases()] + [("squeeze", Squeeze(env), None)]
    for label, policy, options in policies:
        rows = [episode(env, policy, seed, options) for seed in range(seeds)]
        ret = [r["return"] for r in rows]
        returns[label] = ret
        ratio, clear = [r["final_ratio"] for r in rows], [r["clearance"] for r in rows]
        lines.append(f"| {label:<7} | {statistics.mean(ret):+.4f} ± {_sd(ret):.4f} | {statistics.mean(ratio):.4f} ± "
                     f"{_sd(ratio):.4f} | {statistics.mean(r['coverage_advantage'] for r in rows):+.4f} | "
                     f"{statistics.mean(clear):.4f} (min {min(clear):.4f}) | "
                     f"{sum(r['collisions'] > 0 for r in rows)}/{seeds} |")
        print(lines[-1], flush=True)
    env.close()
    return "\n".join(lines), returns


def spread(name: str, returns: dict[str, list[float]]) -> str:
    """The issue's test: sd of a fixed policy's return across starts against |mean(nothing) - mean(random)|."""
    gap = abs(statistics.mean(returns["nothing"]) - statistics.mean(returns["random"]))
    cells = ", ".join(f"{p} {_sd(r):.4f}" for p, r in returns.items())
    fixed = [p for p in returns if p != "random"]  # random's own draws add to its spread
    worst = max(fixed, key=lambda p: _sd(returns[p]))
    return (f"| {name} | {gap:.4f} | {cells} | {'yes' if _sd(returns[worst]) <= gap else 'no'} "
            f"(largest, {worst}: {_sd(returns[worst]):.4f}, {_sd(returns[worst]) / gap:.2g} × the gap) |")


def start_share(seeds: int, draws: int) -> str:
    """How much of a policy's return spread is the start: ``draws`` episodes per converged team (random: the action
    draws; a paper case: the entry places), seeds 0..``seeds``-1, kinematic, coverage objective. Within a start:
    the pooled sd over its draws; between starts: the random-effects sd of the start means, sqrt(max(0, var of
    the means - within variance / draws))."""
    env = gymnasium.make("covmj/Perturbation-v1", physics="kinematic")
    gap: float | None = None
    lines = ["| policy | sd of the return, all episodes | within a start (its draws) | between starts (the start's "
             "share) | the start's share within the gap |", "|---|---|---|---|---|"]
    policies = [("random", RandomPolicy(env))] + [(f"({c})", PaperCase(env, c)) for c in ("iii", "iv", "v", "vi")]
    nothing = [episode(env, DoNothing(env), seed)["return"] for seed in range(seeds)]
    for label, policy in policies:
        returns = np.array([[episode(env, policy, seed, policy_seed=1000 * k + seed)["return"] for k in range(draws)]
                            for seed in range(seeds)])
        if label == "random":
            gap = abs(float(np.mean(nothing)) - float(returns.mean()))
        within = float(np.sqrt(returns.var(axis=1, ddof=1).mean()))
        between = float(np.sqrt(max(0.0, returns.mean(axis=1).var(ddof=1) - within**2 / draws)))
        lines.append(f"| {label} | {returns.std(ddof=1):.4f} | {within:.4f} | {between:.4f} | "
                     f"{'yes' if between <= gap else 'no'} ({between / gap:.2g} × the gap {gap:.4f}) |")
        print(lines[-1], flush=True)
    env.close()
    return "\n".join(lines) + (f"\n\n(n = {seeds} starts (seeds 0–{seeds - 1}) × {draws} draws per policy; the gap: "
                               f"do-nothing's mean return against random's over all its episodes.)")


def speed(episodes: int = 3) -> str:
    lines = ["| env (plant) | env steps / CPU s | env steps / wall s | simulated s / CPU s | reset, new seed (CPU s) "
             "| reset, cached seed (CPU s) |", "|---|---|---|---|---|---|"]
    for env_id, physics in (("covmj/Perturbation-v0", None), ("covmj/Perturbation-v1", "mujoco"),
                            ("covmj/Perturbation-v1", "kinematic")):
        env = gymnasium.make(env_id, **({} if physics is None else {"physics": physics}))
        policy = RandomPolicy(env)
        cold = []
        for seed in range(100, 100 + episodes):  # a new seed: v1 runs the deployment and the twin
            start = time.process_time()
            env.reset(seed=seed)
            cold.append(time.process_time() - start)
        start = time.process_time()
        for seed in range(100, 100 + episodes):
            env.reset(seed=seed)
        warm = (time.process_time() - start) / episodes
        cpu = wall = simulated = 0.0
        steps = 0
        for seed in range(100, 100 + episodes):
            obs, _ = env.reset(seed=seed)
            policy.reset(seed)
            c, w = time.process_time(), time.perf_counter()
            truncated = False
            while not truncated:
                obs, _, _, truncated, info = env.step(policy(obs))
                steps += 1
            cpu += time.process_time() - c
            wall += time.perf_counter() - w
            simulated += info["time"]  # v1's last step is the whole settling (20 s), not one decision period
        label = f"{env_id.split('/')[1]} ({physics or 'mujoco'})"
        lines.append(f"| {label} | {steps / cpu:.1f} | {steps / wall:.1f} | {simulated / cpu:.1f} | "
                     f"{statistics.mean(cold):.2f} | {warm:.3f} |")
        print(lines[-1], flush=True)
        env.close()
    load = os.getloadavg()[0]
    return "\n".join(lines) + f"\n\n(Load average {load:.1f} on this 2-core machine during the run.)"


def update_docs(tables: dict[str, str]) -> None:
    text = DOC.read_text()
    for name, table in tables.items():
        pattern = re.compile(rf"(<!-- bench_envs: {name} -->\n).*?(\n<!-- /bench_envs: {name} -->)", re.S)
        if not pattern.search(text):
            raise SystemExit(f"{DOC}: no <!-- bench_envs: {name} --> markers")
        text = pattern.sub(lambda m: m.group(1) + table + m.group(2), text)
    DOC.write_text(text)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--skip-baselines", action="store_true")
    parser.add_argument("--skip-speed", action="store_true")
    parser.add_argument("--skip-shares", action="store_true", help="skip the start's share of the spread")
    parser.add_argument("--draws", type=int, default=6, help="draws per start for the start's share")
    parser.add_argument("--update-docs", action="store_true", help="write the tables into docs/envs.md")
    args = parser.parse_args()
    tables = {}
    if not args.skip_speed:
        tables["speed"] = speed()
    if not args.skip_baselines:
        tables["v0"], v0 = baselines_v0(args.seeds)
        tables["v1-mujoco"], v1m = baselines_v1(args.seeds, "mujoco")
        tables["v1-kinematic"], v1k = baselines_v1(args.seeds, "kinematic")
        # The policy acting for the whole 40 s (perturb_seconds=40), no settling step: what random costs then.
        tables["v1-throughout"], v1t = baselines_v1(args.seeds, "kinematic", perturb_seconds=40.0,
                                                    max_episode_steps=40)
        # The adversarial objective: the return is the closest call's log closeness against the twin.
        tables["v1-collision"], v1c = baselines_v1(args.seeds, "kinematic", objective="collision")
        tables["spread"] = "\n".join([
            "| env | \\|mean(nothing) − mean(random)\\| | sd of the return across starts, per policy | "
            "fixed policies within it |", "|---|---|---|---|",
            spread("v0 (MuJoCo)", v0), spread("v1 (MuJoCo)", v1m), spread("v1 (kinematic)", v1k),
            spread("v1 (kinematic, acting 40 s)", v1t), spread("v1 (kinematic), objective collision", v1c)])
        print(tables["spread"])
    if not args.skip_shares:
        tables["start-share"] = start_share(args.seeds, args.draws)
    if args.update_docs:
        update_docs(tables)


if __name__ == "__main__":
    main()
