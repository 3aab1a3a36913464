"""Real-time factor of covmj.physics.world + covmj.physics.collisions against a bare ``mj_step`` loop, same model, one run.

Run ``python benchmarks/bench_world.py`` (``--quick`` for shorter runs). Scenes: 12 and 100 Khepera III
on a square grid (0.3 m spacing) inside walls; each robot holds a random constant wheel-speed pair
(seeded, up to the wheel-speed limit, so robots circle, meet each other and the walls) through a
proportional wheel-speed loop saturated at the motor torque, recomputed every physics step.

* (a) bare: ``data.ctrl[:] = clip(K (ref - qvel[wheel_dofs]))``; ``mujoco.mj_step(model, data)``.
* (b) covmj: ``world.step(clip(K (ref - world.wheel_speeds())))``; ``counter.update()``.

Both start from the world's start state; RTF = simulated time / elapsed time, best of ``--repeats`` runs,
(a) and (b) interleaved. On a shared machine wall time depends on the neighbours' load, so the CPU time
of this process (``time.process_time``) is reported too; the ratio (b)/(a) is the figure to quote.
"""

from __future__ import annotations

import argparse
import time

import mujoco
import numpy as np

from covmj.physics.collisions import CollisionCounter
from covmj.specs import spec
from covmj.physics.world import AgentConfig, World

SPACING = 0.3  # m between grid neighbours


def grid_world(n: int, seed: int = 0) -> tuple[World, np.ndarray]:
    """n Khepera III on a grid in a walled square; return the world and (n, 2) wheel-speed references."""
    side = int(np.ceil(np.sqrt(n)))
    half = side * SPACING / 2
    xy = [(-half + SPACING * (0.5 + k % side), -half + SPACING * (0.5 + k // side)) for k in range(n)]
    rng = np.random.default_rng(seed)
    agents = [AgentConfig("khepera3", x, y, float(rng.uniform(-np.pi, np.pi))) for x, y in xy]
    world = World([[-half, -half], [half, -half], [half, half], [-half, half]], agents, walls=True)
    s = spec("khepera3")
    refs = rng.uniform(0.2, 1.0, size=(n, 2)) * s.max_wheel_speed
    return world, refs


def bare_rtf(world: World, refs: np.ndarray, steps: int) -> tuple[float, float]:
    m = world.model
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.key("start").id)
    s = spec("khepera3")
    gain, tmax = s.max_torque / (0.2 * s.max_wheel_speed), s.max_torque
    act, dofs = world.wheel_actuators.reshape(-1), world.wheel_dofs
    ctrl = np.zeros(m.nu)
    t0, c0 = time.perf_counter(), time.process_time()
    for _ in range(steps):
        ctrl[act] = np.clip(gain * (refs - d.qvel[dofs]), -tmax, tmax).reshape(-1)
        d.ctrl[:] = ctrl
        mujoco.mj_step(m, d)
    sim = steps * m.opt.timestep
    return sim / (time.perf_counter() - t0), sim / (time.process_time() - c0)


def covmj_rtf(world: World, refs: np.ndarray, steps: int) -> tuple[float, float, int]:
    world.reset()
    counter = CollisionCounter(world)
    s = spec("khepera3")
    gain, tmax = s.max_torque / (0.2 * s.max_wheel_speed), s.max_torque
    act = world.wheel_actuators.reshape(-1)
    ctrl = np.zeros(world.nu)
    t0, c0 = time.perf_counter(), time.process_time()
    for _ in range(steps):
        ctrl[act] = np.clip(gain * (refs - world.wheel_speeds()), -tmax, tmax).reshape(-1)
        world.step(ctrl)
        counter.update()
    sim = steps * world.sim_dt
    return sim / (time.perf_counter() - t0), sim / (time.process_time() - c0), counter.total


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="shorter runs")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    print(f"mujoco {mujoco.__version__}, sim_dt 0.002 s")
    print("| robots | sim time (s) | (a) bare RTF wall / CPU | (b) covmj RTF wall / CPU | (b)/(a) wall / CPU "
          "| collisions |")
    print("|---:|---:|---:|---:|---:|---:|")
    for n, seconds in ((12, 10.0), (100, 2.0)):
        seconds = seconds / 4 if args.quick else seconds
        world, refs = grid_world(n)
        steps = round(seconds / world.sim_dt)
        bare, ours = [], []
        for _ in range(args.repeats):
            bare.append(bare_rtf(world, refs, steps))
            ours.append(covmj_rtf(world, refs, steps))
        bw, bc = max(b[0] for b in bare), max(b[1] for b in bare)
        ow, oc = max(o[0] for o in ours), max(o[1] for o in ours)
        print(f"| {n} | {seconds:g} | {bw:.1f} / {bc:.1f} | {ow:.1f} / {oc:.1f} | {ow / bw:.2f} / {oc / bc:.2f} "
              f"| {ours[0][2]} |")

if __name__ == "__main__":
    main()
