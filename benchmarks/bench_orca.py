"""Time per ORCA step: covmj.control.orca.solve against RVO2 itself (pyrvo's ``do_step``), same inputs.

Run ``python benchmarks/bench_orca.py`` (``--quick`` for fewer steps). What each side includes:

* pyrvo ``do_step``: RVO2's kd-tree build, neighbour search, ORCA lines and LPs for every agent, and
  the position update (C++, float32). pyrvo 0.4.3's ``libRVO`` is built without OpenMP (it links no
  libgomp), so it runs on one thread.
* covmj ``new_velocities``: the per-tick path with ``orca.parameters`` built once before the loop (as
  pyrvo's ``setAgentDefaults``): kd-tree build, neighbour search, lines and LPs (numba, float64, one
  thread), plus the position update ``p += v dt`` in numpy, timed together. ``solve`` (the checked
  one-call form: validation and parameters every step) is timed too. Setting the preferred velocities
  (a Python loop for pyrvo, an array for covmj) is outside all timings.

Scenes: RVO2's Circle example (250 agents on a circle of radius 200 m, ``setAgentDefaults(15, 10,
10, 10, 1.5, 2.0)``, time step 0.25 s) and random crowds of 1000 and 5000 agents (same defaults,
agents on a jittered grid with 4 m spacing walking to the mirrored position).
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from covmj.control import orca

ND, MAXN, TAU, TAU_OBST, RADIUS, VMAX, DT = 15.0, 10, 10.0, 10.0, 1.5, 2.0, 0.25


def circle(n: int = 250) -> tuple[np.ndarray, np.ndarray]:
    """RVO2's Circle example: start positions and goals (antipodal)."""
    ang = 2 * np.pi * np.arange(n) / n
    pos = 200.0 * np.stack([np.cos(ang), np.sin(ang)], axis=1)
    return pos.astype(np.float32).astype(float), -pos.astype(np.float32).astype(float)


def crowd(n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """A random crowd: a jittered square grid (4 m spacing) walking to the point-mirrored spot."""
    rng = np.random.default_rng(seed)
    side = int(np.ceil(np.sqrt(n)))
    g = np.stack(np.meshgrid(np.arange(side), np.arange(side)), axis=-1).reshape(-1, 2)[:n]
    pos = 4.0 * (g - (side - 1) / 2.0) + rng.uniform(-0.4, 0.4, (n, 2))
    return pos.astype(np.float32).astype(float), -pos.astype(np.float32).astype(float)


def pref_velocities(pos: np.ndarray, goals: np.ndarray) -> np.ndarray:
    """RVO2 example rule: goal - position, normalised when longer than 1 (then times max speed 2)."""
    d = goals - pos
    norm = np.linalg.norm(d, axis=1, keepdims=True)
    return np.where(norm > 1.0, d / np.maximum(norm, 1e-12), d)


def bench_pyrvo(pos0, goals, steps: int) -> float:
    import pyrvo

    sim = pyrvo.RVOSimulator(DT, ND, MAXN, TAU, TAU_OBST, RADIUS, VMAX)
    for p in pos0:
        sim.add_agent((float(p[0]), float(p[1])), ND, MAXN, TAU, TAU_OBST, RADIUS, VMAX, (0.0, 0.0))
    n = len(pos0)
    total = 0.0
    for _ in range(steps):
        pos = np.array([[sim.get_agent_position(i).x, sim.get_agent_position(i).y] for i in range(n)])
        pref = pref_velocities(pos, goals)
        for i in range(n):
            sim.set_agent_pref_velocity(i, (float(pref[i, 0]), float(pref[i, 1])))
        t0 = time.perf_counter()
        sim.do_step()
        total += time.perf_counter() - t0
    return total / steps


KEYWORDS = dict(time_horizon=TAU, time_step=DT, neighbor_dist=ND, max_neighbors=MAXN, time_horizon_obst=TAU_OBST)


def bench_covmj(pos0, goals, steps: int, checked: bool = False) -> float:
    """Mean seconds per step of ``new_velocities`` (parameters built once), or of ``solve`` if ``checked``."""
    pos = pos0.copy()
    vel = np.zeros_like(pos)
    params = orca.parameters(len(pos), RADIUS, VMAX, **KEYWORDS)
    total = 0.0
    for _ in range(steps):
        pref = pref_velocities(pos, goals)
        t0 = time.perf_counter()
        if checked:
            vel = orca.solve(pos, vel, pref, RADIUS, VMAX, **KEYWORDS)
        else:
            vel = orca.new_velocities(params, pos, vel, pref)
        pos = pos + vel * DT
        total += time.perf_counter() - t0
    return total / steps


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer steps")
    args = ap.parse_args(argv)
    # Warm-up: numba compiles (or loads its cache) once, outside the timings.
    p, g = circle(20)
    bench_covmj(p, g, 2)
    bench_covmj(p, g, 2, checked=True)
    scenes = [("circle", 250, circle(250), 200), ("crowd", 1000, crowd(1000), 100),
              ("crowd", 5000, crowd(5000), 30)]
    print(f"{'scene':8s} {'n':>5s} {'steps':>5s} {'pyrvo ms':>9s} {'covmj ms':>9s} {'covmj/pyrvo':>11s} "
          f"{'solve ms':>9s} {'solve/pyrvo':>11s}")
    for name, n, (pos0, goals), steps in scenes:
        if args.quick:
            steps = max(5, steps // 10)
        t_rvo = bench_pyrvo(pos0, goals, steps)
        t_cov = bench_covmj(pos0, goals, steps)
        t_solve = bench_covmj(pos0, goals, steps, checked=True)
        print(f"{name:8s} {n:5d} {steps:5d} {1e3 * t_rvo:9.3f} {1e3 * t_cov:9.3f} {t_cov / t_rvo:11.2f} "
              f"{1e3 * t_solve:9.3f} {t_solve / t_rvo:11.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
