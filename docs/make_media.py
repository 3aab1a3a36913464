"""Make the README's pictures: a short GIF of each use case and stills like the paper's Fig. 3a-d.

    MUJOCO_GL=egl python docs/make_media.py [--only NAME ...]

Each use case is run once (seed 0); the GIF and the stills are drawn from its tick records by the same
renderer as ``covmj run --video`` and ``covmj render``. Writes docs/media/<use case>.gif (at most 2 MB each)
and docs/media/recharging_t<seconds>.png.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import imageio.v3 as iio

from covmj.render.playback import Row
from covmj.render import Video, VideoOptions, VideoRecorder
from covmj.scenario import load_scenario
from covmj.sim import Simulation

HERE = Path(__file__).resolve().parent / "media"
GIF_LIMIT = 2_000_000  # bytes

# use case: (scenario, case, simulated seconds, playback speed-up, GIF width x height, still times in s)
USE_CASES = {
    "recharging": ("recharging", None, 120.0, 12.0, (384, 216), (1.0, 35.0, 60.0, 120.0)),
    "push_through": ("push_through", None, 60.0, 8.0, (384, 216), ()),
    "sweeping": ("sweeping", None, 150.0, 15.0, (384, 216), ()),
    "perturbation": ("perturbation", "iv", 40.0, 4.0, (384, 216), ()),
}


def make(name: str) -> list[Path]:
    scenario_name, case, duration, speed, (w, h), stills = USE_CASES[name]
    scenario = load_scenario(scenario_name, case=case)
    sim = Simulation(scenario, seed=0, duration=duration)
    gif = VideoRecorder(scenario, sim.seed, HERE / f"{name}.gif", VideoOptions(width=w, height=h, speed=speed),
                        events=sim.events)
    big = Video(scenario, sim.seed, None, VideoOptions(width=960, height=540), events=sim.events) if stills else None
    ticks = {int(round(t / sim.world.ctrl_dt)): t for t in stills}
    written: list[Path] = []

    def listen(record) -> None:
        gif(record)
        if big is not None:
            big.take_events()
            big.feed(Row.of(record))
            if record.tick in ticks:
                path = HERE / f"{name}_t{ticks[record.tick]:g}.png"
                iio.imwrite(path, big.snapshot())
                written.append(path)

    sim.listeners.append(listen)
    sim.run()
    gif.close()
    if big is not None:
        big.close()
    size = gif.path.stat().st_size
    if size > GIF_LIMIT:
        raise SystemExit(f"{gif.path}: {size} bytes, over the {GIF_LIMIT} limit (lower the size or the duration)")
    return [gif.path, *written]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", nargs="*", choices=sorted(USE_CASES), help="just these use cases")
    args = parser.parse_args()
    HERE.mkdir(parents=True, exist_ok=True)
    for name in args.only or USE_CASES:
        for path in make(name):
            print(f"wrote {path} ({path.stat().st_size // 1000} kB)")


if __name__ == "__main__":
    main()
