"""Videos of runs, drawn from recorded data: a live ``--video`` and ``covmj render`` are one code path.

``Video``, ``VideoRecorder``, ``open_run``, ``render_run`` (``covmj.render.video``), ``VideoOptions``,
``RenderError``, ``MAX_FPS`` and ``CAMERAS`` are importable from here; they load MuJoCo on first use, so
that ``covmj.render``'s pure parts import without it. Set ``MUJOCO_GL`` before rendering.
"""

from __future__ import annotations

from typing import Any

__all__ = ["CAMERAS", "MAX_FPS", "RenderError", "Video", "VideoOptions", "VideoRecorder", "open_run", "render_run",
           "render_world"]


def __getattr__(name: str) -> Any:
    if name in __all__:
        from covmj.render import video

        return getattr(video, name)
    raise AttributeError(f"module 'covmj.render' has no attribute {name!r}")
