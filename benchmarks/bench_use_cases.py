"""Real-time factor of each use case through the whole loop, against bare mj_step on the same world.

    python benchmarks/bench_use_cases.py [--duration S]

For every bundled use case: RTF (simulated / wall time) of ``covmj.run`` (sensing, behaviours,
Voronoi, ORCA, tracking, physics, collision counting, recording), and of a bare loop of
``mujoco.mj_step`` with zero controls on the same compiled world, measured in the same run.
"""

from __future__ import annotations

import argparse
import time

import mujoco

import covmj
from covmj.sim import Simulation

CASES = [("recharging", None), ("push_through", None), ("sweeping", None), ("perturbation", "i"),
         ("perturbation", "vi")]


def bare_rtf(sim: Simulation, seconds: float) -> float:
    model, data = sim.world.model, sim.world.data
    steps = int(seconds / model.opt.timestep)
    start = time.perf_counter()
    for _ in range(steps):
        mujoco.mj_step(model, data)
    return steps * model.opt.timestep / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=None, help="simulated seconds (default: each file's)")
    args = parser.parse_args()
    print(f"{'use case':<22} {'agents':>6} {'sim s':>7} {'covmj RTF':>10} {'bare RTF':>9} {'ratio':>6}")
    for name, case in CASES:
        scenario = covmj.load_scenario(name, case=case)
        sim = Simulation(scenario, seed=0, duration=args.duration)
        start = time.perf_counter()
        sim.run()
        wall = time.perf_counter() - start
        rtf = sim.time / wall
        bare = bare_rtf(Simulation(scenario, seed=0), min(sim.time, 10.0))
        label = name + (f" ({case})" if case else "")
        print(f"{label:<22} {sim.world.n:>6} {sim.time:>7.1f} {rtf:>10.1f} {bare:>9.1f} {rtf / bare:>6.2f}")


if __name__ == "__main__":
    main()
