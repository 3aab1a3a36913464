"""Perturbation-v0: the baselines' returns over seeds, and the env's speed against the bare loop.

    python benchmarks/bench_envs.py [--seeds N] [--skip-baselines] [--skip-speed]

Baselines: for the paper's cases (i)-(vi) replayed as fixed policies inside the env
(``covmj.envs.baselines.PaperCase``) and a random policy, the mean (and standard deviation) of the
return, the final H / lower bound and the collisions over seeds 0..N-1 (40 s episodes).

Speed, all in this process on one core, in CPU seconds (``time.process_time``, robust to a shared
machine): a 40 s episode of the env under case (i) against a bare
``Simulation.run`` of the very scenario the env composes (same robots, same obstacle pool, no
obstacle entering: the same work, so the difference is the env's own cost), best of five,
interleaved; then env steps per second and simulated seconds per wall second of the env alone
(case (iii) and random actions) and, in wall seconds, in ``gymnasium.vector.AsyncVectorEnv`` with
2 workers.
"""

from __future__ import annotations

import argparse
import statistics
import time

import gymnasium

import covmj  # noqa: F401  (registers the ids)
from covmj.sim import Simulation
from covmj.envs.baselines import PaperCase, RandomPolicy, episode, paper_cases


def baselines(seeds: int) -> None:
    env = gymnasium.make("covmj/Perturbation-v0")
    print(f"{'policy':<8} {'return':>16} {'final H/bound':>16} {'collisions':>11} {'wall s/ep':>10}")
    policies = [(f"({c})", PaperCase(env, c)) for c in paper_cases()] + [("random", RandomPolicy(env))]
    for label, policy in policies:
        rows, start = [], time.perf_counter()
        for seed in range(seeds):
            rows.append(episode(env, policy, seed))
        wall = (time.perf_counter() - start) / seeds
        ret = [r["return"] for r in rows]
        ratio = [r["final_ratio"] for r in rows]
        col = [r["collisions"] for r in rows]
        sd = statistics.stdev if seeds > 1 else (lambda x: 0.0)
        print(f"{label:<8} {statistics.mean(ret):>9.4f} ± {sd(ret):.4f} {statistics.mean(ratio):>9.4f} ± "
              f"{sd(ratio):.4f} {statistics.mean(col):>11.2f} {wall:>10.2f}", flush=True)
    env.close()


def speed() -> None:
    env = gymnasium.make("covmj/Perturbation-v0")
    task = env.unwrapped.task
    policy = PaperCase(env, "i")
    bare, wrapped = [], []
    for rep in range(5):  # CPU time, best of five: the machine may be shared, and the loop is single-threaded
        start = time.process_time()
        Simulation(task.scenario, seed=rep, duration=task.episode_seconds).run()  # the loop alone, same scenario
        bare.append(time.process_time() - start)
        start = time.process_time()
        episode(env, policy, rep)
        wrapped.append(time.process_time() - start)
    b, w = min(bare), min(wrapped)
    print(f"40 s episode, case (i), CPU s: bare Simulation.run {b:.2f}, env (reset + 40 steps) {w:.2f}, "
          f"env overhead {100 * (w / b - 1):+.1f} %")
    for label, policy in (("case (iii)", PaperCase(env, "iii")), ("random", RandomPolicy(env))):
        start = time.process_time()
        out = episode(env, policy, 0)
        wall = time.process_time() - start
        print(f"env alone, {label}: {out['steps'] / wall:.1f} steps/s, {task.episode_seconds / wall:.1f} sim s / "
              f"CPU s ({wall:.2f} CPU s per 40 s episode)")
    env.close()
    venv = gymnasium.vector.AsyncVectorEnv([lambda: gymnasium.make("covmj/Perturbation-v0")] * 2)
    venv.reset(seed=[0, 1])
    venv.action_space.seed(0)
    start, steps = time.perf_counter(), 0
    for _ in range(40):
        venv.step(venv.action_space.sample())
        steps += 2
    wall = time.perf_counter() - start
    print(f"AsyncVectorEnv, 2 workers, random, wall: {steps / wall:.1f} env steps/s, "
          f"{steps * task.decision_period / wall:.1f} sim s / wall s")
    venv.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--skip-baselines", action="store_true")
    parser.add_argument("--skip-speed", action="store_true")
    args = parser.parse_args()
    if not args.skip_speed:
        speed()
    if not args.skip_baselines:
        baselines(args.seeds)


if __name__ == "__main__":
    main()
