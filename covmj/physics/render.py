"""Videos of runs: a listener that renders a world's top-down camera into an MP4 after every tick record.

Rendering needs an OpenGL context: set ``MUJOCO_GL=egl`` (headless, GPU or Mesa on CPU) before the
first ``import mujoco`` of the process. covmj never sets it for you.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import mujoco

from covmj.physics.world import World


class VideoRecorder:
    """Render every ``every``-th control tick from camera ``camera`` and write an MP4 on ``close()``.

    | argument | unit | meaning                                                                    |
    |----------|------|----------------------------------------------------------------------------|
    | world    | -    | the world to render (``sim.world``)                                       |
    | path     | -    | output file (``.mp4``)                                                     |
    | width    | px   | frame width (at most the model's offscreen width, 1280)                    |
    | height   | px   | frame height (at most 720)                                                  |
    | every    | -    | render one frame per ``every`` control ticks                               |
    | fps      | 1/s  | playback rate; ``fps * every * ctrl_dt`` is the speed-up over real time      |
    """

    def __init__(self, world: World, path: str | Path, *, width: int = 640, height: int = 360, every: int = 2,
                 fps: int = 20, camera: str = "top") -> None:
        if every < 1:
            raise ValueError(f"every: expected an integer >= 1, got {every}")
        self.world = world
        self.path = Path(path)
        self.width, self.height, self.every, self.fps, self.camera = width, height, every, fps, camera
        self._renderer: mujoco.Renderer | None = None
        self._writer = None
        self.frames = 0

    def __call__(self, record: Any) -> None:
        """Render after the tick of ``record`` (a ``covmj.recorder.TickRecord``) when it is an ``every``-th one."""
        if (record.tick - 1) % self.every:
            return
        if self._renderer is None:
            import imageio.v2 as imageio

            self._renderer = mujoco.Renderer(self.world.model, self.height, self.width)
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._writer = imageio.get_writer(self.path, fps=self.fps, codec="libx264", quality=7,
                                              macro_block_size=8)
        # Positions only: mj_forward would also overwrite the solver warm start and change the run.
        mujoco.mj_kinematics(self.world.model, self.world.data)
        mujoco.mj_camlight(self.world.model, self.world.data)
        self._renderer.update_scene(self.world.data, camera=self.camera)
        self._writer.append_data(self._renderer.render())
        self.frames += 1

    def close(self) -> None:
        if self._writer is not None:
            self._writer.close()
            self._writer = None
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
