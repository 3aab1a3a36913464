"""The loop's cost on perturbation (vi): the whole ``covmj.run`` against bare ``mujoco.mj_step``, paired runs.

``python benchmarks/bench_loop.py [--repeats 10] [--seconds 10] [--physics mujoco]`` runs, ``--repeats`` times
and interleaved, (a) ``covmj.run`` of perturbation (vi), seed 3, for ``--seconds`` simulated seconds, and (b)
bare ``mujoco.mj_step`` for the same simulated time on the same world exported to MJCF (zero controls); it
prints each pair's ratio (a) / (b) and their median, and the time the run spent inside its plant (the
physics) per control tick. One warm-up run first, so compilation is not the loop's cost. The machine may be
shared: only ratios within one run mean something.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import mujoco

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import covmj  # noqa: E402
from covmj.sim import Simulation  # noqa: E402


def bare_seconds(model: mujoco.MjModel, seconds: float) -> float:
    data = mujoco.MjData(model)
    steps = int(round(seconds / model.opt.timestep))
    start = time.perf_counter()
    for _ in range(steps):
        mujoco.mj_step(model, data)
    return time.perf_counter() - start


def full_seconds(scenario, seconds: float, **kwargs) -> tuple[float, float, int]:
    """Wall time of a whole run, the time inside its plant and its ticks."""
    sim = Simulation(scenario, seed=3, duration=seconds, **kwargs)
    start = time.perf_counter()
    sim.run()
    wall = time.perf_counter() - start
    plant = getattr(sim, "plant_time", float("nan"))
    return wall, plant, sim.tick_count


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=10)
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--physics", default=None, help="plant: mujoco (default) or kinematic")
    args = ap.parse_args(argv)
    scenario = covmj.load_scenario("perturbation", case="vi")
    kwargs = {"physics": args.physics} if args.physics else {}
    xml = Simulation(scenario, seed=3, duration=1.0).world.to_xml()
    model = mujoco.MjModel.from_xml_string(xml)
    full_seconds(scenario, 1.0, **kwargs)  # warm-up: compilation
    ratios, plants = [], []
    for _ in range(args.repeats):
        bare = bare_seconds(model, args.seconds)
        full, plant, ticks = full_seconds(scenario, args.seconds, **kwargs)
        ratios.append(full / bare)
        plants.append(plant / ticks * 1e3)
        print(f"full {full:.3f} s  bare {bare:.3f} s  ratio {full / bare:.2f}  plant {plants[-1]:.3f} ms/tick", flush=True)
    print(f"median ratio {statistics.median(ratios):.2f} over {len(ratios)} pairs "
          f"(min {min(ratios):.2f}, max {max(ratios):.2f}); plant median {statistics.median(plants):.3f} ms/tick")
    return 0


if __name__ == "__main__":
    sys.exit(main())
