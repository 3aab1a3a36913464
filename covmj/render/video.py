"""Videos of runs, always drawn from recorded data: the live listener and ``covmj render`` are one code path.

A video is a view of a run, not part of it. ``Video`` builds the run's world again from the scenario and
seed (same composition, same model), gives it its own ``MjData``, and for each frame sets every agent's
recorded pose (x, y, yaw) and calls ``mj_kinematics``; it never reads or writes the running simulation.
``VideoRecorder`` is a listener fed the tick records as a run makes them; ``render_run`` feeds the same
rows from ``run.npz`` + ``summary.json``. Both round the records as ``run.npz`` stores them, so their
frames are the same, and a run's results do not depend on whether it was filmed.

Overlays (``covmj.render.layers``, ``covmj.render.playback``) are switched by name: ``cells``,
``velocities``, ``trails``, ``states``, ``collisions``, ``caption``.

Rendering needs an OpenGL context: set ``MUJOCO_GL`` (``egl`` headless, ``osmesa`` software, ``glfw`` with
a display) before the first ``import mujoco`` of the process. covmj never sets it for you; without a
working backend ``RenderError`` says so in one line.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from covmj.render.options import CAMERAS, MAX_FPS, VideoOptions
from covmj.render.frames import FrameRenderer, RenderError
from covmj.render.cast import Cast
from covmj.render.playback import Playback, Row, collision_of_event, collisions_of_summary, rows_of
from covmj.physics.placement import place_agents
from covmj.physics.world import World

__all__ = ["MAX_FPS", "CAMERAS", "RenderError", "VideoOptions", "Video", "VideoRecorder", "FrameRenderer",
           "open_run", "render_run", "render_world"]

def render_world(scenario: Any, seed: int) -> World:
    """The run's world again: the same scenario and seed compose the same model (starts do not matter)."""

    ph = scenario.physics
    return World(scenario.mission_space.polygon, place_agents(scenario, np.random.default_rng(seed)),
                 sim_dt=ph.sim_dt, ctrl_dt=ph.ctrl_dt, walls=ph.walls)


class _Writer:
    """Frames to ``.mp4`` (H.264, streamed) or ``.gif`` (kept until ``close``), written atomically: into
    a hidden partial file next to ``path``, renamed onto ``path`` by ``close`` (``abort`` deletes it),
    so an interrupted render never leaves a truncated video or half-replaces an older one."""

    def __init__(self, path: Path, fps: float) -> None:
        self.path, self.fps = path, fps
        self.gif = path.suffix.lower() == ".gif"
        if path.suffix.lower() not in (".mp4", ".gif"):
            raise ValueError(f"out: expected a .mp4 or .gif file, got {str(path)!r}")
        # The suffix stays last: imageio picks the format by it.
        self.partial = path.with_name(f".{path.stem}.partial{path.suffix}")
        self._frames: list[np.ndarray] = []
        self._mp4 = None

    def append(self, frame: np.ndarray) -> None:
        if self.gif:
            self._frames.append(frame)
            return
        if self._mp4 is None:
            import imageio.v2 as imageio

            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._mp4 = imageio.get_writer(self.partial, fps=self.fps, codec="libx264", quality=7,
                                           macro_block_size=2, ffmpeg_log_level="error")
        self._mp4.append_data(frame)

    def close(self) -> None:
        """Finish the file and move it onto ``path`` (nothing is written without frames)."""
        if self._mp4 is not None:
            self._mp4.close()
            self._mp4 = None
            self.partial.replace(self.path)
        if self.gif and self._frames:
            import imageio.v3 as iio

            self.path.parent.mkdir(parents=True, exist_ok=True)
            iio.imwrite(self.partial, np.stack(self._frames), duration=1000.0 / self.fps, loop=0)
            self._frames = []
            self.partial.replace(self.path)

    def abort(self) -> None:
        """Drop the partial file; ``path`` is left as it was."""
        if self._mp4 is not None:
            self._mp4.close()
            self._mp4 = None
        self._frames = []
        self.partial.unlink(missing_ok=True)


class Video:
    """Rows in, frames out: one video of one run (see the module docstring).

    Args:
        scenario: the run's ``Scenario``; seed: its seed (the world is composed again from both).
        path: ``.mp4`` or ``.gif`` file to write (None: keep no file, only ``last_frame``).
        options: ``VideoOptions``.
        events: a live run's growing list of labelled collision events (``sim.events``), read with
            ``take_events``, never changed; a recorded run's come through ``playback.add_collisions``.
    """

    def __init__(self, scenario: Any, seed: int, path: str | Path | None, options: VideoOptions | None = None,
                 events: Sequence[Any] = ()) -> None:
        self.options = options if options is not None else VideoOptions()
        world = render_world(scenario, seed)
        self.ctrl_dt = world.ctrl_dt
        self.every = self.options.every(self.ctrl_dt)
        self.fps = self.options.fps(self.ctrl_dt)
        self.cast = Cast(scenario, world.names, world.teams, world.categories, world.radii)
        self.renderer = FrameRenderer(world, self.cast, self.options)
        self.playback = Playback(self.cast, self.renderer.layer, self.options.overlays, self.ctrl_dt)
        self.path = Path(path) if path is not None else None
        self._writer = _Writer(self.path, self.fps) if self.path is not None else None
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
        ValueError: naming the file, when ``run_dir`` lacks what a video needs or its scenario no longer matches.
    """
    from covmj.scenario import load_scenario

    run_dir = Path(run_dir)
    npz, js = run_dir / "run.npz", run_dir / "summary.json"
    for f in (npz, js):
        if not f.is_file():
            raise ValueError(f"{f}: no such file (covmj render needs a folder written by covmj run)")
    with np.load(npz, allow_pickle=False) as z:
        series = {k: z[k] for k in z.files}
    summary = json.loads(js.read_text())
    missing = [k for k in ("t", "poses", "v_pref", "v_safe", "cost", "bound", "states", "names", "seed")
               if k not in series]
    if missing:
        raise ValueError(f"{npz}: lacks {', '.join(missing)} (written by an older covmj?)")
    path_in = str(series["scenario_path"]) if "scenario_path" in series else ""
    # The recorded path if it still exists, else the bundled scenario of that name.
    name = path_in if path_in and Path(path_in).is_file() else str(series.get("scenario", summary.get("scenario")))
    case = str(series["case"]) if "case" in series else summary.get("case")
    scenario = load_scenario(name, case=case or None)
    video = Video(scenario, int(series["seed"]), path, options)
    names = [str(s) for s in series["names"]]
    if names != video.names:
        video.close(keep=False)
        raise ValueError(f"{npz}: its agents differ from those of scenario {name!r} (was the file changed?)")
    video.playback.add_collisions(collisions_of_summary(summary, names))
    return video, list(rows_of(series))


def render_run(run_dir: str | Path, out: str | Path | None = None, options: VideoOptions | None = None) -> Path:
    """Render the recorded run in ``run_dir`` to ``out`` (``.mp4`` or ``.gif``; default ``run_dir/video.mp4``).

    The frames equal those ``covmj run --video`` drew live with the same options.
    """
    video, rows = open_run(run_dir, Path(out) if out is not None else Path(run_dir) / "video.mp4", options)
    try:
        for row in rows:
            video.add(row)
    except BaseException:  # an interrupt or a failure: no truncated video
        video.close(keep=False)
        raise
    video.close()
    assert video.path is not None
    return video.path
