"""Video rendering speed: frames per second with and without overlays, and what the overlays cost.

    MUJOCO_GL=egl python benchmarks/bench_render.py [--sizes 640x360 1280x720] [--repeats 3] [--tiny]

Each use case is recorded once (seed 0, ``covmj.sim.Simulation``) into a temporary folder, then rendered
from its ``run.npz`` by two ``Video``s in this one process, each with its own OpenGL context: one with no
overlays (``plain``), one with all of them (``overlays``). Frame by frame they alternate (which goes first
alternates too), so that a neighbour's load falls on both; every pass over the run is timed in wall time
(``time.perf_counter``) and in this process's CPU time (``time.process_time``, which counts llvmpipe's
render threads). The figures are medians over ``--repeats`` passes.

A frame's time is split into:

- **GL**: ``mjr_render`` + ``mjr_readPixels`` (llvmpipe rasterises the scene while the pixels are read);
  with overlays this includes the scene geoms they add (the charging strip, collision markers);
- **floor**, **arrows**, **caption**: the overlays drawn in Python (Pillow shapes into a palette layer,
  then numpy compositing into the frame);
- **other**: poses, ``mjv_updateScene``, state colours, marker geoms, the frame copy, and the playback's
  per-row bookkeeping (trails, swept paths, plans) of the rows between two frames.

The overlay cost is (overlays - plain) / plain frame time, in wall and CPU time; its split is "Python"
(everything but GL) and "GL" (the extra rasterisation). ``python -m benchmarks --only render`` runs this
in a subprocess and puts its rows into the suite's table.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

# (name, scenario, case, simulated seconds): recharging is the reference; perturbation (vi) draws
# the most (36 agents' arrows and trails, 12 cells, collision rings).
USE_CASES = (("recharging", "recharging", None, 20.0), ("perturbation vi", "perturbation", "vi", 10.0))
TINY_CASES = (("recharging", "recharging", None, 1.0),)
SIZES = ((640, 360), (1280, 720))
TINY_SIZES = ((192, 108),)
PHASES = ("gl", "floor", "arrows", "caption", "other")


def record(scenario: str, case: str | None, seconds: float, out: Path) -> Path:
    """Run ``scenario`` (seed 0) for ``seconds`` and write its run folder to ``out``."""
    from covmj.scenario import load_scenario
    from covmj.sim import Simulation

    Simulation(load_scenario(scenario, case=case), seed=0, duration=seconds).run().write(out)
    return out


class _Timer:
    """Wall and CPU seconds spent in the wrapped callables, by phase, for whichever video is being timed."""

    def __init__(self) -> None:
        self.wall: dict[str, float] = {}
        self.cpu: dict[str, float] = {}

    def reset(self) -> None:
        self.wall = dict.fromkeys(PHASES, 0.0)
        self.cpu = dict.fromkeys(PHASES, 0.0)

    def wrap(self, phase: str, fn):
        def timed(*args, **kwargs):
            w, c = time.perf_counter(), time.process_time()
            try:
                return fn(*args, **kwargs)
            finally:
                self.wall[phase] += time.perf_counter() - w
                self.cpu[phase] += time.process_time() - c
        return timed


def measure(run_dir: Path, width: int, height: int, repeats: int) -> dict:
    """Time plain and overlay frames of the run in ``run_dir`` at ``width`` x ``height``, interleaved.

    Returns per kind ("plain", "overlays") the medians over passes of: frames, wall and CPU seconds per
    frame, and per phase wall and CPU seconds per frame.
    """
    import mujoco

    from covmj.render import caption as captions

    timer = _Timer()
    timer.reset()
    # GL calls and the overlay drawing are timed by wrapping them where frames.py looks them up
    # (``mujoco``, ``covmj.render.caption``).
    saved = {name: getattr(mujoco, name) for name in ("mjr_render", "mjr_readPixels")}
    saved_caption = captions.draw_caption
    for name, fn in saved.items():
        setattr(mujoco, name, timer.wrap("gl", fn))
    captions.draw_caption = timer.wrap("caption", saved_caption)
    passes: dict[str, list[dict]] = {"plain": [], "overlays": []}
    try:
        for p in range(repeats + 1):  # pass 0 warms up (numba loads, caches fill) and is not counted
            videos, rows = _open(run_dir, width, height, timer)
            try:
                totals = _pass(videos, rows, timer)
            finally:
                for v in videos.values():
                    v.close()
            if p:
                for kind, t in totals.items():
                    passes[kind].append(t)
    finally:
        for name, fn in saved.items():
            setattr(mujoco, name, fn)
        captions.draw_caption = saved_caption
    out = {}
    for kind, ps in passes.items():
        n = ps[0]["frames"]
        out[kind] = {"frames": n,
                     **{key: statistics.median(p[key] for p in ps) / n for key in ps[0] if key != "frames"}}
    return out


def _open(run_dir: Path, width: int, height: int, timer: _Timer) -> tuple[dict, list]:
    """The plain and the overlay video of the run, their phases wrapped by ``timer``, and the rows."""
    from covmj.render import VideoOptions, open_run

    videos = {}
    for kind, overlays in (("plain", "none"), ("overlays", "all")):
        video, rows = open_run(run_dir, None, VideoOptions(width=width, height=height, speed=4.0,
                                                           overlays=overlays))
        r = video.renderer
        r._floor = timer.wrap("floor", r._floor)
        r._arrows = timer.wrap("arrows", r._arrows)
        videos[kind] = video
    return videos, rows


def _pass(videos: dict, rows: list, timer: _Timer) -> dict[str, dict]:
    """Feed every row to both videos, alternating which goes first; seconds spent, by phase."""
    totals = {k: {"frames": 0, "wall": 0.0, "cpu": 0.0, **{f"{ph}_{c}": 0.0 for ph in PHASES for c in ("wall", "cpu")}}
              for k in videos}
    warm: set[str] = set()
    for row in rows:
        for kind in (list(videos) if row.tick % 2 else list(videos)[::-1]):
            v, t = videos[kind], totals[kind]
            frame = row.tick % v.every == 0
            if frame and kind not in warm:  # a new GL context's first frame compiles and uploads: untimed
                warm.add(kind)
                v.playback.update(row)
                v.renderer.render(v.playback)
                continue
            timer.reset()
            w, c = time.perf_counter(), time.process_time()
            v.playback.update(row)
            if frame:
                v.renderer.render(v.playback)
            dw, dc = time.perf_counter() - w, time.process_time() - c
            t["frames"] += frame
            t["wall"] += dw
            t["cpu"] += dc
            for ph in PHASES:
                t[f"{ph}_wall"] += timer.wall[ph]
                t[f"{ph}_cpu"] += timer.cpu[ph]
            # "other": what no wrapped phase took (update, poses, updateScene, state colours, copies)
            t["other_wall"] += dw - sum(timer.wall.values())
            t["other_cpu"] += dc - sum(timer.cpu.values())
    return totals


def cost(m: dict) -> dict[str, float]:
    """The overlays' cost as % of the plain frame: total, Python and GL, in wall and CPU time."""
    p, o = m["plain"], m["overlays"]
    out = {}
    for clock in ("wall", "cpu"):
        extra_gl = o[f"gl_{clock}"] - p[f"gl_{clock}"]
        extra = o[clock] - p[clock]
        out[clock] = 100 * extra / p[clock]
        out[f"gl_{clock}"] = 100 * extra_gl / p[clock]
        out[f"python_{clock}"] = 100 * (extra - extra_gl) / p[clock]
    return out


def run(cases, sizes, repeats: int) -> list[dict]:
    """Record each use case, time it at each size; one result dict per (use case, size)."""
    results = []
    with tempfile.TemporaryDirectory(prefix="covmj-bench-render-") as tmp:
        for name, scenario, case, seconds in cases:
            run_dir = record(scenario, case, seconds, Path(tmp) / scenario)
            for w, h in sizes:
                m = measure(run_dir, w, h, repeats)
                results.append({"use_case": name, "width": w, "height": h, "seconds": seconds, **m,
                                "cost": cost(m)})
    return results


def table(results: list[dict]) -> str:
    """The results as a markdown table (ms per frame, fps, overlay cost % of the plain frame)."""
    lines = ["| use case | size | plain ms wall / CPU | overlays ms wall / CPU | fps plain / overlays (wall) "
             "| overlay cost % wall / CPU | of which Python % wall / CPU | GL % wall / CPU "
             "| overlay ms wall: floor / arrows / caption / other |",
             "|---|---|---:|---:|---:|---:|---:|---:|---:|"]
    for r in results:
        p, o, c = r["plain"], r["overlays"], r["cost"]
        other = o["other_wall"] - p["other_wall"]
        lines.append(
            f"| {r['use_case']} | {r['width']}×{r['height']} | {1e3 * p['wall']:.1f} / {1e3 * p['cpu']:.1f} "
            f"| {1e3 * o['wall']:.1f} / {1e3 * o['cpu']:.1f} | {1 / p['wall']:.0f} / {1 / o['wall']:.0f} "
            f"| {c['wall']:.0f} / {c['cpu']:.0f} | {c['python_wall']:.0f} / {c['python_cpu']:.0f} "
            f"| {c['gl_wall']:.0f} / {c['gl_cpu']:.0f} "
            f"| {1e3 * o['floor_wall']:.2f} / {1e3 * o['arrows_wall']:.2f} / {1e3 * o['caption_wall']:.2f} "
            f"/ {1e3 * other:.2f} |")
    return "\n".join(lines)


def load() -> str:
    return " / ".join(f"{x:.1f}" for x in os.getloadavg())


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tiny", action="store_true", help="one short run at 192x108, one pass (the smoke test)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--sizes", nargs="*", help="WxH, default 640x360 1280x720")
    ap.add_argument("--json", action="store_true", help="print the results as JSON (for python -m benchmarks)")
    args = ap.parse_args(argv)
    if "MUJOCO_GL" not in os.environ:
        print("bench_render: set MUJOCO_GL (egl when headless) before running", file=sys.stderr)
        return 2
    sizes = [tuple(int(v) for v in s.lower().split("x")) for s in args.sizes] if args.sizes else \
        (TINY_SIZES if args.tiny else SIZES)
    cases = TINY_CASES if args.tiny else USE_CASES
    repeats = 1 if args.tiny else args.repeats
    before = load()
    results = run(cases, sizes, repeats)
    if args.json:
        print(json.dumps({"load": [before, load()], "repeats": repeats, "results": results}))
        return 0
    import mujoco

    print(f"MUJOCO_GL={os.environ['MUJOCO_GL']}, mujoco {mujoco.__version__}, {os.cpu_count()} cores; "
          f"median of {repeats} passes; load average (1/5/15 min) {before} before, {load()} after")
    print()
    print(table(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
