"""Videos of runs, always drawn from recorded data: the live listener and ``covmj render`` are one code path.

A video is a view of a run, not part of it. ``Video`` builds the run's world again from the scenario and
seed (same composition, same model), gives it its own ``MjData``, and for each frame sets every agent's
recorded pose (x, y, yaw) and calls ``mj_kinematics``; it never reads or writes the running simulation.
``VideoRecorder`` is a listener fed the tick records as a run makes them; ``render_run`` feeds the same
rows from ``run.npz`` + ``summary.json``. Both round the records as ``run.npz`` stores them, so their
frames are the same, and a run's results do not depend on whether it was filmed.

Overlays (``covmj.render.layers``, ``covmj.render.playback``) are switched by name: ``cells``,
``velocities``, ``trails``, ``states``, ``collisions``, ``caption``. What they show of each team comes from
its behaviour: its ``View`` (colours, legend, floor patches) and its drawings recorded with every tick
(``covmj.drawn``); nothing here names a behaviour or plans anything. A recorded run is checked before it
is drawn (``covmj.render.recorded``).

Rendering needs an OpenGL context: set ``MUJOCO_GL`` (``egl`` headless, ``osmesa`` software, ``glfw`` with
a display) before the first ``import mujoco`` of the process. covmj never sets it for you; left unset on a
machine without a display, frames are rendered through EGL (MuJoCo's own default, GLFW, needs a window); without
a working backend ``RenderError`` says so in one line.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from covmj.drawn import video_digest
from covmj.physics.world import World
from covmj.render.cast import Cast
from covmj.render.frames import FrameRenderer, RenderError
from covmj.render.options import CAMERAS, MAX_FPS, VideoOptions
from covmj.render.playback import Playback, Row, collision_of_event, collisions_of_summary, rows_of
from covmj.render.recorded import read_run
from covmj.render.writer import VideoWriter

__all__ = ["MAX_FPS", "CAMERAS", "RenderError", "VideoOptions", "Video", "VideoRecorder", "FrameRenderer",
           "open_run", "render_run", "render_world"]


def render_world(scenario: Any, seed: int) -> World:
    """The run's world again: the same scenario and seed compose the same model (starts do not matter)."""

    from covmj.assembly import start_configs

    ph = scenario.physics
    return World(scenario.mission_space.polygon, start_configs(scenario, np.random.default_rng(seed)),
                 sim_dt=ph.sim_dt, ctrl_dt=ph.ctrl_dt, walls=ph.walls)


class Video:
    """Rows in, frames out: one video of one run (see the module docstring).

    Args:
        scenario: the run's ``Scenario``; seed: its seed (the world is composed again from both).
        path: ``.mp4`` or ``.gif`` file to write (None: keep no file, only ``last_frame``).
        options: ``VideoOptions``.
        events: a live run's growing list of labelled collision events (``sim.events``), read with
            ``take_events``, never changed; a recorded run's come through ``playback.add_collisions``.
        duration: the run's simulated seconds, where known: a speed that would give it no frame is refused.

    Raises:
        ValueError: one line, for a speed the video cannot play (``VideoOptions.check``) or a ``path`` that
            is not a ``.mp4`` or ``.gif`` name, or exists and is not a regular file; before any work.
    """

    def __init__(self, scenario: Any, seed: int, path: str | Path | None, options: VideoOptions | None = None,
                 events: Sequence[Any] = (), duration: float | None = None) -> None:
        self.options = options if options is not None else VideoOptions()
        self.options.check(scenario.physics.ctrl_dt, duration)
        self.path = Path(path) if path is not None else None
        self._writer = VideoWriter(self.path, self.options.fps(scenario.physics.ctrl_dt)) \
            if self.path is not None else None
        world = render_world(scenario, seed)
        self.ctrl_dt = world.ctrl_dt
        self.every = self.options.every(self.ctrl_dt)
        self.fps = self.options.fps(self.ctrl_dt)
        self.cast = Cast(scenario, world.names, world.teams, world.categories, world.radii)
        self.renderer = FrameRenderer(world, self.cast, self.options)
        self.playback = Playback(self.cast, self.renderer.layer, self.options.overlays, self.ctrl_dt)
        self.frames = 0
        self.last_frame: np.ndarray | None = None
        self.names = list(world.names)
        self._events, self._seen = events, 0

    def take_events(self) -> None:
        """Hand the playback the live events that came since the last call."""
        new = self._events[self._seen:]
        if new:
            self._seen += len(new)
            self.playback.add_collisions(collision_of_event(e) for e in new)

    def add(self, row: Row) -> np.ndarray | None:
        """Take the next row; return the frame when this row is rendered (every ``every`` ticks)."""
        self.playback.update(row)
        if row.tick % self.every:
            return None
        frame = self.renderer.render(self.playback)
        if self._writer is not None:
            self._writer.append(frame)
        self.frames += 1
        self.last_frame = frame
        return frame

    def feed(self, row: Row) -> None:
        """Take the next row without rendering (stills: ``snapshot`` at the chosen rows)."""
        self.playback.update(row)

    def snapshot(self) -> np.ndarray:
        """The frame of the last row fed, not written to the video."""
        return self.renderer.render(self.playback)

    def close(self, keep: bool = True) -> None:
        """Finish the video file (``keep``: False drops it, leaving any older file at ``path`` as it was)."""
        if self._writer is not None:
            if keep:
                self._writer.close()
            else:
                self._writer.abort()
        self.renderer.close()


class VideoRecorder(Video):
    """A ``Simulation`` listener: render the run's tick records as they come (arguments as ``Video``)."""

    def __call__(self, record: Any) -> None:
        self.take_events()
        self.add(Row.of(record))


def open_run(run_dir: str | Path, path: str | Path | None, options: VideoOptions | None = None) -> tuple[Video, list[Row]]:
    """A ``Video`` of the recorded run in ``run_dir`` (``run.npz`` + ``summary.json``), its collisions given,
    and the rows to feed it.

    Raises:
        ValueError: one line naming the file, when ``run_dir`` lacks what a video needs, its two files are
            not of one run, or its scenario no longer draws as it did (``covmj.drawn.video_digest``).
    """
    run = read_run(run_dir)
    series = run.series
    if not run.ticks:
        raise ValueError(f"{run.npz}: holds no control ticks; there is nothing to draw")
    scenario, name = recorded_scenario(series)
    if str(series["video_digest"]) != video_digest(scenario):
        raise ValueError(f"{run.npz}: its scenario draws differently now ({scenario.path or name}: teams, mission "
                         "space or views changed since the run?)")
    video = Video(scenario, int(series["seed"]), path, options, duration=float(series["t"][-1]))
    names = [str(s) for s in series["names"]]
    if names != video.names:
        video.close(keep=False)
        raise ValueError(f"{run.npz}: its agents differ from those of scenario {name!r} (was the file changed?)")
    try:
        video.playback.add_collisions(collisions_of_summary(run.summary, names))
    except ValueError as err:
        video.close(keep=False)
        raise ValueError(f"{run.json}: {err}") from None
    return video, list(rows_of(series, run.drawn))


def recorded_scenario(series: Any) -> tuple[Any, str]:
    """The scenario a recorded run (its ``run.npz`` arrays) ran, as it ran (its plant), and where it was found:
    the recorded path if it still exists, else the bundled scenario of that name."""
    from covmj.scenario import load_scenario

    path_in = str(series["scenario_path"]) if "scenario_path" in series else ""
    name = path_in if path_in and Path(path_in).is_file() else str(series["scenario"])
    physics = str(series["physics"]) if "physics" in series else "mujoco"  # the plant that ran (the caption says)
    return load_scenario(name, case=str(series["case"]) or None, physics={"plant": physics}), name


def render_run(run_dir: str | Path, out: str | Path | None = None, options: VideoOptions | None = None, *,
               progress: bool = False) -> Path:
    """Render the recorded run in ``run_dir`` to ``out`` (``.mp4`` or ``.gif``; default ``run_dir/video.mp4``).

    The frames equal those ``covmj run --video`` drew live with the same options. ``progress``: a progress
    bar on stderr, when stderr is a terminal (no carriage-return lines in logs).
    """
    video, rows = open_run(run_dir, Path(out) if out is not None else Path(run_dir) / "video.mp4", options)
    bar = None
    try:
        if progress and sys.stderr.isatty():
            from tqdm import tqdm

            bar = tqdm(total=len(rows), unit="tick", desc=f"render {Path(run_dir).name}", leave=False)
        for row in rows:
            video.add(row)
            if bar is not None:
                bar.update(1)
        video.close()
    except BaseException:  # an interrupt or a failure: no truncated video
        video.close(keep=False)
        raise
    finally:
        if bar is not None:
            bar.close()
    assert video.path is not None
    return video.path
