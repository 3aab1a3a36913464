"""Videos of runs, drawn from recorded data: a live ``--video`` and ``covmj render`` are one code path.

``Video``, ``VideoRecorder``, ``open_run``, ``render_run``, ``render_world`` (``covmj.render.video``),
``RenderError`` (``frames``), ``VideoOptions``, ``MAX_FPS`` and ``CAMERAS`` (``options``) are importable
from here, each loaded on first use: the options and the pure parts import without MuJoCo. What a video
shows of each team comes from its behaviour (``covmj.control.behaviours.view``); nothing here names one.
Set ``MUJOCO_GL`` before rendering (unset without a display: EGL, ``frames._headless_default``).
"""

from __future__ import annotations

import importlib
from typing import Any

_WHERE = {"CAMERAS": "options", "MAX_FPS": "options", "VideoOptions": "options", "RenderError": "frames",
          "Video": "video", "VideoRecorder": "video", "open_run": "video", "render_run": "video",
          "render_world": "video"}
__all__ = sorted(_WHERE)


def __getattr__(name: str) -> Any:
    if name in _WHERE:
        return getattr(importlib.import_module(f"covmj.render.{_WHERE[name]}"), name)
    raise AttributeError(f"module 'covmj.render' has no attribute {name!r}")
