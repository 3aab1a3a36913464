"""A bare frame of a live world from its top camera (what the learning environments' ``render()`` returns)."""

from __future__ import annotations

import numpy as np

__all__ = ["TopCamera"]


class TopCamera:
    """Render the world's top-down camera ``top`` into an (height, width, 3) uint8 frame."""

    def __init__(self, width: int = 640, height: int = 360) -> None:
        self.width, self.height = width, height
        self._renderer = None

    def render(self, world) -> np.ndarray:
        import mujoco

        if self._renderer is None or self._renderer_model is not world.model:
            self.close()
            self._renderer = mujoco.Renderer(world.model, self.height, self.width)
            self._renderer_model = world.model
        # Positions only: mj_forward would also overwrite the solver warm start and change the run.
        mujoco.mj_kinematics(world.model, world.data)
        mujoco.mj_camlight(world.model, world.data)
        self._renderer.update_scene(world.data, camera="top")
        return self._renderer.render()

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
