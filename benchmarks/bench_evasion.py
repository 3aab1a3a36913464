"""What the evasion planner costs: ORCA per control tick with and without it, on recorded inputs.

    python benchmarks/bench_evasion.py [--case vi] [--seed 0]

Runs the perturbation scenario once, records the state of every ORCA call, then times
``orca.new_velocities`` on all of them with the run's parameters (the scenario's evasion horizon) and
with the same parameters less the planner (``evasion_horizon=None``), interleaved, best of 3. Also reports how often the planner changed the
optimisation target, and the whole loop's time per tick for scale.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import covmj
from covmj.control import orca
from covmj import sim as sim_module


def record_calls(case: str, seed: int) -> tuple[list, float, int]:
    calls = []
    real = orca.new_velocities

    def recording(params, *state):
        calls.append((params, state))
        return real(params, *state)

    sim_module.orca.new_velocities = recording
    try:
        sim = sim_module.Simulation(covmj.load_scenario("perturbation", case=case), seed=seed)
        sim.run()
    finally:
        sim_module.orca.new_velocities = real
    return calls, sim.wall_time, sim.tick_count


def without_planner(calls: list) -> list:
    """The same calls with the run's parameters less the evasion planner (one parameters object)."""
    plain = {}
    return [(plain.setdefault(id(p), p.replaced(evasion_horizon=None)), state) for p, state in calls]


def time_calls(calls: list) -> float:
    started = time.perf_counter()
    for params, state in calls:
        orca.new_velocities(params, *state)
    return time.perf_counter() - started


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--case", default="vi")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    calls, loop_wall, ticks = record_calls(args.case, args.seed)
    variants = {True: calls, False: without_planner(calls)}
    for planner in (True, False):
        time_calls(variants[planner][:20])  # compile / warm up both paths
    best = {True: np.inf, False: np.inf}
    for _ in range(3):
        for planner in (True, False):
            best[planner] = min(best[planner], time_calls(variants[planner]))
    changed = sum(not np.array_equal(orca.new_velocities(p, *s), orca.new_velocities(q, *s))
                  for (p, s), (q, _) in zip(calls, variants[False]))
    n = len(calls)
    print(f"perturbation ({args.case}), seed {args.seed}: {n} ORCA calls")
    print(f"  ORCA alone      {1e3 * best[False] / n:.3f} ms per tick")
    print(f"  ORCA + planner  {1e3 * best[True] / n:.3f} ms per tick  (ratio {best[True] / best[False]:.2f})")
    print(f"  ticks where the planner changed a velocity: {changed} of {n}")
    print(f"  whole loop (physics, tracking, coverage, ...): {1e3 * loop_wall / ticks:.2f} ms per tick")


if __name__ == "__main__":
    main()
