"""Per-tick cost of actuation: one ``Tracker.plan`` plus ``n_substeps`` ``Tracker.torques`` calls.

Run ``python benchmarks/bench_actuation.py`` from a checkout (``PYTHONPATH`` at it) to time that checkout's
code; run it again with ``PYTHONPATH`` at another checkout to compare (issue 8 measured the checks
removed from the per-tick and per-physics-step paths this way). Worlds: the bundled ``recharging`` scenario
and ``perturbation`` case (vi), built as ``covmj.sim.Simulation`` builds them and run 1 s so the state is
a real one. The physics is not stepped inside the timed loop: it times the control code alone.
Best of ``--repeats`` runs of ``--ticks`` ticks, CPU time of this process (the machine is shared).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import covmj
from covmj.sim import Simulation

CASES = (("recharging", None), ("perturbation", "vi"))


def per_tick_us(sim: Simulation, ticks: int, repeats: int) -> float:
    """Best CPU time (µs) of one plan + n_substeps torques, with this tick's safe velocities and poses."""
    tracker, world = sim.plant.tracker, sim.world
    v = np.array(sim.v_safe, dtype=float)
    poses = world.poses()
    best = np.inf
    for _ in range(repeats):
        t0 = time.process_time()
        for _ in range(ticks):
            tracker.plan(v, poses)
            for _ in range(world.n_substeps):
                tracker.torques()
        best = min(best, time.process_time() - t0)
    return 1e6 * best / ticks


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ticks", type=int, default=2000)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    print(f"covmj from {covmj.__file__}")
    print("| scenario | agents | substeps | plan + torques per tick (µs, CPU) |")
    print("|---|---:|---:|---:|")
    for name, case in CASES:
        scenario = covmj.load_scenario(name, case=case) if case else covmj.load_scenario(name)
        sim = Simulation(scenario, seed=0, duration=1.0)
        sim.run()
        us = per_tick_us(sim, args.ticks, args.repeats)
        print(f"| {name}{f' ({case})' if case else ''} | {sim.world.n} | {sim.world.n_substeps} | {us:.1f} |")


if __name__ == "__main__":
    main()
