"""covmj's speed and scale in one table: ``python -m benchmarks`` (``--tiny`` for a smoke run).

What it measures, each as a ratio or a cost per n within this one run (the machine may be shared):

- **orca**: ``covmj.control.orca.solve`` against RVO2 (pyrvo ``do_step``), ms per step
  (``benchmarks/bench_orca.py``: RVO2's Circle at 250 agents, random crowds at 1000 and 5000);
- **coverage**: one coverage step (tessellation, moments, the control law) at n generators, ms;
- **loop**: the whole loop (``Simulation.step``: sensing, coverage, ORCA, tracking, physics, collision
  counting, recording) against bare ``mujoco.mj_step`` on the same compiled world, zero controls, ms per
  simulated second, on ``scenarios/large_coverage.toml`` scaled to n robots at the same area per robot;
- **build**: building that simulation (world composition and compile, tracker, counter), s;
- **plant**: on perturbation (vi), the time a control tick spends inside its plant (``Simulation.plant_time``:
  tracking, physics, contact or overlap scan) under MuJoCo and under the kinematic plant, runs interleaved,
  and the kinematic plant's share of the MuJoCo plant's (issue 21's bar: at most a tenth);
- **render**: video frames (``benchmarks/bench_render.py``, in a subprocess with ``MUJOCO_GL`` (default
  ``egl``)): ms per frame at 640×360 and 1280×720 without and with all overlays, on recorded runs of
  recharging and perturbation (vi); the note gives the overlays' cost as % of the plain frame;
- **memory**: resident memory of a fresh process after it built and stepped the 5000-agent case scaled
  to n agents, minus its memory after a 4-agent warm-up run (MB; the process peak is noted); each n in its
  own subprocess.

Each cost is the best of ``--repeats``; every series gets the fitted growth exponent b of cost ∝ n^b
(least squares on log cost over log n). The table is printed and written into docs/performance.md
between the markers ``<!-- benchmarks:begin -->`` and ``<!-- benchmarks:end -->`` (``--docs PATH``;
``--no-docs`` to leave it).
"""

from __future__ import annotations

import argparse
import copy
import json
import math
import os
import platform
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs" / "performance.md"
BEGIN, END = "<!-- benchmarks:begin -->", "<!-- benchmarks:end -->"
AREA_PER_ROBOT = 0.36  # m², the recharging scenario's density (4 robots in 1.2 x 1.2 m)

PARTS = ("orca", "coverage", "loop", "plant", "memory", "render")
FULL = {"orca": (250, 1000, 5000), "coverage": (12, 100, 1000, 5000), "loop": (12, 100, 1000),
        "memory": (100, 1000, 5000)}
TINY = {"orca": (20, 40), "coverage": (4, 12), "loop": (4, 9), "memory": (4, 9)}


@dataclass
class Series:
    """One cost measured at several n: rows of (n, cost, note)."""

    name: str
    unit: str
    rows: list[tuple[int, float, str]] = field(default_factory=list)

    def exponent(self) -> float:
        """Fitted b of cost ∝ n^b (nan with fewer than two sizes or a non-positive cost)."""
        pts = [(n, c) for n, c, _ in self.rows if c > 0]
        if len(pts) < 2:
            return math.nan
        x, y = np.log([p[0] for p in pts]), np.log([p[1] for p in pts])
        return float(np.polyfit(x, y, 1)[0])


def _best(fn, repeats: int) -> float:
    return min(fn() for _ in range(repeats))


# ---------------------------------------------------------------------------------------------- ORCA
def bench_orca(sizes, repeats: int, tiny: bool) -> tuple[Series, Series]:
    from benchmarks import bench_orca as bo

    ours, rvo = Series("orca: covmj solve", "ms/step"), Series("orca: RVO2 do_step", "ms/step")
    p, g = bo.circle(20)
    bo.bench_covmj(p, g, 2)  # numba compiles (or loads its cache) outside the timings
    for n in sizes:
        pos, goals = bo.circle(n) if n == 250 else bo.crowd(n)
        steps = 3 if tiny else max(10, 30000 // n)
        t_rvo = _best(lambda: bo.bench_pyrvo(pos, goals, steps), repeats)
        t_cov = _best(lambda: bo.bench_covmj(pos, goals, steps), repeats)
        scene = "circle" if n == 250 else "crowd"
        ours.rows.append((n, 1e3 * t_cov, f"{scene}, {t_cov / t_rvo:.2f}x RVO2"))
        rvo.rows.append((n, 1e3 * t_rvo, scene))
    return ours, rvo


# ---------------------------------------------------------------------------------------------- coverage
def bench_coverage(sizes, repeats: int) -> Series:
    from covmj.control import coverage
    from covmj.geometry import convex_polygon

    out = Series("coverage: one step", "ms")
    rng = np.random.default_rng(0)
    for n in sizes:
        side = math.sqrt(AREA_PER_ROBOT * n)
        region = convex_polygon([[0, 0], [side, 0], [side, side], [0, side]], "region")
        pts = rng.uniform(0.0, side, (n, 2))

        def one() -> float:
            t = time.perf_counter()
            st = coverage.coverage_state(pts, region)
            coverage.coverage_velocity(st.points, st.centroids, st.masses, 1.0, 0.3)
            return time.perf_counter() - t

        one()
        out.rows.append((n, 1e3 * _best(one, repeats), ""))
    return out


# ---------------------------------------------------------------------------------------------- loop
def scaled_scenario(n: int, *, case: str | None = None, duration: float = 1.0):
    """``large_coverage`` (or its ``case``) with n robots in a square at the same area per robot."""
    from covmj.scenario import resolve_path, scenario_from_dict

    side = round(math.sqrt(AREA_PER_ROBOT * n), 6)
    square = [[0.0, 0.0], [side, 0.0], [side, side], [0.0, side]]
    path = resolve_path("large_coverage")
    raw = tomllib.loads(path.read_text())
    cases = raw.setdefault("cases", {})
    bench = copy.deepcopy(cases.get(case, {})) if case else {}
    bench.setdefault("mission_space", {})["polygon"] = square
    team = bench.setdefault("teams", {}).setdefault("coverers", {})
    team.update(count=n, start_region=square)
    cases["_bench"] = bench  # one case: the named one with this size on top
    return scenario_from_dict(raw, where=path.name, case="_bench", path=str(path), duration=duration)


def bench_loop(sizes, repeats: int, seconds: float) -> tuple[Series, Series, Series]:
    import mujoco

    from covmj.sim import Simulation

    loop, bare, build = (Series("loop: whole loop", "ms per sim s"), Series("loop: bare mj_step", "ms per sim s"),
                         Series("build: Simulation(...)", "s"))
    warm = Simulation(scaled_scenario(4, duration=0.2), seed=0)
    warm.run()  # numba kernels compile (or load) outside the timings
    for n in sizes:
        scenario = scaled_scenario(n, duration=seconds)
        t_loop, t_build = math.inf, math.inf
        for _ in range(repeats):
            t = time.perf_counter()
            sim = Simulation(scenario, seed=0)
            t_build = min(t_build, time.perf_counter() - t)
            t = time.perf_counter()
            sim.run()
            t_loop = min(t_loop, time.perf_counter() - t)
        m = sim.world.model
        d = mujoco.MjData(m)
        steps = int(round(sim.time / m.opt.timestep))

        def bare_run() -> float:
            mujoco.mj_resetDataKeyframe(m, d, m.key("start").id)
            t = time.perf_counter()
            for _ in range(steps):
                mujoco.mj_step(m, d)
            return time.perf_counter() - t

        t_bare = _best(bare_run, repeats)
        per = 1e3 / sim.time
        loop.rows.append((n, t_loop * per, f"{t_loop / t_bare:.2f}x bare, {sim.time / t_loop:.2f}x real time"))
        bare.rows.append((n, t_bare * per, f"{sim.time / t_bare:.2f}x real time"))
        build.rows.append((n, t_build, ""))
    return loop, bare, build


# ---------------------------------------------------------------------------------------------- plant
def bench_plant(repeats: int, seconds: float) -> tuple[Series, Series]:
    """µs per control tick inside the plant on perturbation (vi), MuJoCo and kinematic, interleaved."""
    import covmj
    from covmj.sim import Simulation

    scenario = covmj.load_scenario("perturbation", case="vi")
    for physics in ("mujoco", "kinematic"):
        Simulation(scenario, seed=3, duration=0.5, physics=physics).run()  # compile outside the timings
    best = {"mujoco": math.inf, "kinematic": math.inf}
    tick = dict(best)
    n = 0
    for _ in range(repeats):
        for physics in best:
            sim = Simulation(scenario, seed=3, duration=seconds, physics=physics)
            sim.run()
            n = len(sim.plant.agents.names)
            best[physics] = min(best[physics], 1e6 * sim.plant_time / sim.tick_count)
            tick[physics] = min(tick[physics], 1e6 * sim.wall_time / sim.tick_count)
    share = best["kinematic"] / best["mujoco"]
    mj, kin = Series("plant: MuJoCo, per tick", "µs"), Series("plant: kinematic, per tick", "µs")
    mj.rows.append((n, best["mujoco"], f"perturbation (vi); whole tick {tick['mujoco']:.0f} µs"))
    kin.rows.append((n, best["kinematic"], f"{share:.3f} of the MuJoCo plant's (target <= 0.1); whole tick "
                                           f"{tick['kinematic']:.0f} µs"))
    return mj, kin


# ---------------------------------------------------------------------------------------------- memory
def _memory_child(n: int, case: str | None) -> None:
    """In a fresh process: build and step n agents; print JSON with the RSS after a warm-up and after the run.

    The warm-up (a 4-agent run of the same case) loads every compiled kernel first, so that numba's and
    LLVM's memory is in the baseline and what remains is the agents' (world, tick state, recording).
    """
    import resource

    from covmj.sim import Simulation

    def rss_mb() -> float:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20

    Simulation(scaled_scenario(4, case=case, duration=0.25), seed=0).run()
    before = rss_mb()
    sim = Simulation(scaled_scenario(n, case=case, duration=0.25), seed=0)
    sim.run()
    after = rss_mb()
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # kB on Linux
    print(json.dumps({"before_mb": before, "after_mb": after, "peak_mb": peak}))


def bench_memory(sizes, case: str | None) -> Series:
    out = Series(f"memory: {case or 'large_coverage'} RSS", "MB above warm-up")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
    for n in sizes:
        args = [sys.executable, "-m", "benchmarks", "--memory-child", str(n)] + (["--case", case] if case else [])
        p = subprocess.run(args, capture_output=True, text=True, env=env, cwd=ROOT)
        if p.returncode != 0:
            raise RuntimeError(f"memory child n={n} failed: {(p.stderr or p.stdout).strip()[-400:]}")
        r = json.loads(p.stdout.strip().splitlines()[-1])
        out.rows.append((n, r["after_mb"] - r["before_mb"], f"process peak {r['peak_mb']:.0f} MB"))
    return out


# ---------------------------------------------------------------------------------------------- render
def bench_render(repeats: int, tiny: bool) -> tuple[list[Series], list[str]]:
    """``bench_render.py`` in a fresh process (a process keeps the first OpenGL backend it loads); one
    plain and one overlay series per use case, n = pixels per frame, and the overlays' cost per use case
    in words. Nothing where no GL can start."""
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
    env.setdefault("MUJOCO_GL", "egl")
    args = [sys.executable, str(ROOT / "benchmarks" / "bench_render.py"), "--json", "--repeats", str(repeats)]
    p = subprocess.run(args + (["--tiny"] if tiny else []), capture_output=True, text=True, env=env, cwd=ROOT)
    if p.returncode != 0:
        print(f"render: skipped ({(p.stderr or p.stdout).strip().splitlines()[-1:] or ['?']})", file=sys.stderr)
        return [], []
    out: dict[str, Series] = {}
    costs: dict[str, list[str]] = {}
    found = json.loads(p.stdout.strip().splitlines()[-1])
    for r in found["results"]:
        size, px = f"{r['width']}x{r['height']}", r["width"] * r["height"]
        for kind in ("plain", "overlays"):
            m = r[kind]
            name = f"render: {kind}, {r['use_case']}"
            note = f"{size}, CPU {1e3 * m['cpu']:.1f} ms, {1 / m['wall']:.0f} fps"
            if kind == "overlays":
                c = r["cost"]
                note += (f"; +{c['wall']:.0f} % wall / +{c['cpu']:.0f} % CPU of plain "
                         f"(Python {c['python_wall']:.0f} %, GL {c['gl_wall']:.0f} %)")
            out.setdefault(name, Series(name, "ms per frame")).rows.append((px, 1e3 * m["wall"], note))
        costs.setdefault(r["use_case"], []).append(f"{size} +{r['cost']['wall']:.0f} % (CPU +{r['cost']['cpu']:.0f} %)")
    lines = [f"- video overlays, {uc}: {', '.join(c)} of the plain frame's time (target <= 20 %)"
             for uc, c in costs.items()]
    lines.append(f"- render: median of {found['repeats']} interleaved passes; load average (1/5/15 min) "
                 f"{found['load'][0]} before, {found['load'][1]} after")
    return list(out.values()), lines


# ---------------------------------------------------------------------------------------------- report
def table(series: list[Series]) -> str:
    lines = ["| cost | unit | n | value | note | growth exponent |", "|---|---|---:|---:|---|---:|"]
    for s in series:
        b = s.exponent()
        for k, (n, c, note) in enumerate(s.rows):
            exp = f"{b:.2f}" if k == 0 and math.isfinite(b) else ""
            lines.append(f"| {s.name if k == 0 else ''} | {s.unit if k == 0 else ''} | {n} | {c:.4g} | {note} | {exp} |")
    return "\n".join(lines)


def ratios(series: dict[str, Series]) -> list[str]:
    """The target ratios in words (issue 11): memory 1000 -> 5000 and the loop at its largest n."""
    out = []
    mem = {n: c for n, c, _ in series["memory"].rows} if "memory" in series else {}
    if 1000 in mem and 5000 in mem:
        out.append(f"- memory 1000 -> 5000 agents: {mem[5000] / mem[1000]:.2f}x (target <= 5.5x)")
    if "loop" in series and series["loop"].rows:
        n, c, note = series["loop"].rows[-1]
        out.append(f"- whole loop at {n} robots: {note}")
    return out


def write_docs(path: Path, text: str) -> None:
    doc = path.read_text() if path.exists() else "# Performance\n"
    block = f"{BEGIN}\n{text}\n{END}"
    if BEGIN in doc and END in doc:
        doc = doc[:doc.index(BEGIN)] + block + doc[doc.index(END) + len(END):]
    else:
        doc = doc.rstrip("\n") + "\n\n## The suite (`python -m benchmarks`)\n\n" + block + "\n"
    path.write_text(doc)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks", description=__doc__.splitlines()[0])
    ap.add_argument("--tiny", action="store_true", help="tiny sizes, one repeat (the smoke test)")
    ap.add_argument("--only", nargs="*", choices=PARTS, help="run only these")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--seconds", type=float, default=2.0, help="simulated seconds of each loop run")
    ap.add_argument("--docs", type=Path, default=DOCS, help="the file whose benchmark block is replaced")
    ap.add_argument("--no-docs", action="store_true")
    ap.add_argument("--memory-child", type=int, help=argparse.SUPPRESS)
    ap.add_argument("--case", default=None, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.memory_child is not None:
        _memory_child(args.memory_child, args.case)
        return 0
    sizes = TINY if args.tiny else FULL
    repeats = 1 if args.tiny else args.repeats
    seconds = 0.2 if args.tiny else args.seconds
    only = set(args.only or PARTS)
    found: dict[str, Series] = {}
    series: list[Series] = []
    if "orca" in only:
        ours, rvo = bench_orca(sizes["orca"], repeats, args.tiny)
        series += [ours, rvo]
    if "coverage" in only:
        series.append(bench_coverage(sizes["coverage"], repeats))
    if "loop" in only:
        loop, bare, build = bench_loop(sizes["loop"], repeats, seconds)
        series += [loop, bare, build]
        found["loop"] = loop
    if "plant" in only:
        series += list(bench_plant(repeats, 0.5 if args.tiny else 10.0))
    if "memory" in only:
        mem = bench_memory(sizes["memory"], "holonomic5000")
        series.append(mem)
        found["memory"] = mem
    render_lines: list[str] = []
    if "render" in only:
        render, render_lines = bench_render(repeats, args.tiny)
        series += render
    import mujoco

    head = (f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}, "
            f"mujoco {mujoco.__version__}; {time.strftime('%Y-%m-%d')}; loop: {seconds:g} s simulated, "
            f"sim_dt 2 ms; best of {repeats}")
    text = "\n".join([head, "", table(series), ""] + ratios(found) + render_lines)
    print(text)
    if not args.no_docs:
        write_docs(args.docs, text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
