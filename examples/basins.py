"""Why a converged team's perturbation is a basin hop: the coverage cost's local minima, and one program's spread.

    python examples/basins.py                 # ~2 min on one core
    python examples/basins.py --starts 300 --seeds 12 --draws 6

Two tables (the numbers docs/envs.md quotes under "The coverage objective"):

1. **The local minima** of H / bound for the robots of ``covmj/Perturbation-v1`` (12 in the 2 m square):
   Lloyd's algorithm (``covmj.control.coverage.lloyd_step``) run to rest from ``--starts`` uniform random
   starts; each distinct resting value (to 3 decimals) with the share of starts that end there. A converged team
   sits in one of these; doing nothing keeps it there.
2. **One program, several draws, the same team**: for each of ``--seeds`` seeds, the converged team (the env's
   start) perturbed by the paper's case (iv) process (small obstacles at 1 /s for 20 s) with ``--draws``
   different draws of the entry places, kinematic plant: the final H / bound of each, against the twin's.
"""

from __future__ import annotations

import argparse
import sys
import numpy as np

from covmj.control.coverage import coverage_state, lloyd_step, lower_bound
from covmj.envs.baselines import PaperCase, episode
from covmj.envs.perturbation_v1 import PerturbationV1Env


def minima(starts: int, seed: int, iterations: int = 500) -> dict[float, int]:
    """The resting H / bound of Lloyd's algorithm from ``starts`` random starts, counted by value (3 decimals)."""
    task = PerturbationV1Env(physics="kinematic").task
    minx, miny, maxx, maxy = task.region_bounds
    region = np.array([[minx, miny], [maxx, miny], [maxx, maxy], [minx, maxy]])  # the square mission space
    n = task.layout.n_robots
    bound = lower_bound(region, n)
    rng = np.random.default_rng(seed)
    found: dict[float, int] = {}
    for _ in range(starts):
        p = rng.uniform([minx, miny], [maxx, maxy], (n, 2))
        for _ in range(iterations):
            p = lloyd_step(p, region)
        value = float(round(coverage_state(p, region).cost / bound, 3))
        found[value] = found.get(value, 0) + 1
    return dict(sorted(found.items()))


def draws(seeds: int, n: int, case: str) -> list[tuple[int, float, list[float]]]:
    """Per seed: the twin's final H / bound and that of ``n`` draws of case ``case``'s process (kinematic)."""
    env = PerturbationV1Env(physics="kinematic")
    policy = PaperCase(env, case)
    out = []
    for seed in range(seeds):
        runs = [episode(env, policy, seed, policy_seed=k) for k in range(n)]  # draw k of the entry places
        out.append((seed, runs[0]["twin_coverage_ratio"], [r["final_ratio"] for r in runs]))
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--starts", type=int, default=300, help="random starts for Lloyd's algorithm")
    parser.add_argument("--seeds", type=int, default=12, help="converged teams (env seeds 0 ..)")
    parser.add_argument("--draws", type=int, default=6, help="draws of the program per team")
    parser.add_argument("--case", default="iv", help="the paper case whose obstacle process is drawn")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    if min(args.starts, args.seeds, args.draws) < 1:
        parser.error("--starts, --seeds and --draws: expected integers >= 1")
    found = minima(args.starts, args.seed)
    print(f"Local minima of H / bound, Lloyd from {args.starts} random starts (12 robots, 2 m square):\n")
    print("| H / bound at rest | share of starts |\n|---|---|")
    for value, count in found.items():
        print(f"| {value:.3f} | {count}/{args.starts} |")
    print(f"\nCase ({args.case})'s process drawn {args.draws} ways on each converged team (kinematic plant):\n")
    print("| seed | twin (nothing) | " + " | ".join(f"draw {k}" for k in range(args.draws)) + " |")
    print("|---|---|" + "---|" * args.draws)
    for seed, twin, finals in draws(args.seeds, args.draws, args.case):
        print(f"| {seed} | {twin:.4f} | " + " | ".join(f"{f:.4f}" for f in finals) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
