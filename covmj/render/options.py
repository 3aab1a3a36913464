"""How a video looks: its size, speed, camera and overlays, checked once where they come in."""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field
from typing import Iterable

import numpy as np

OVERLAYS: tuple[str, ...] = ("cells", "velocities", "trails", "states", "collisions", "caption")


def parse_overlays(text: str | Iterable[str] | None) -> frozenset[str]:
    """Return the set of overlays named by ``--overlays``: ``"all"`` (or None), ``"none"`` or a comma list.

    Raises:
        ValueError: naming ``overlays`` and the known names, for an unknown name.
    """
    if text is None:
        return frozenset(OVERLAYS)
    names = [n.strip() for n in (text.split(",") if isinstance(text, str) else text)]
    names = [n for n in names if n]
    if names in (["all"], []):
        return frozenset(OVERLAYS)
    if names == ["none"]:
        return frozenset()
    unknown = [n for n in names if n not in OVERLAYS]
    if unknown:
        raise ValueError(f"overlays: unknown {', '.join(map(repr, unknown))}; expected 'all', 'none' or a comma "
                         f"list of {', '.join(OVERLAYS)}")
    return frozenset(names)


MAX_FPS = 25.0  # frames per second at most: the frame interval is the fewest ticks that keep below it
MIN_FPS = 1.0  # frames per second at least: slower is a slide show (and the encoder rounds rates to 0.01)
CAMERAS = ("top", "perspective")


@dataclass(frozen=True)
class VideoOptions:
    """How a video looks.

    | option   | unit | meaning                                                                        |
    |----------|------|--------------------------------------------------------------------------------|
    | width    | px   | frame width (even, 16-4096)                                                    |
    | height   | px   | frame height (even, 16-4096)                                                   |
    | speed    | -    | playback speed-up over simulated time; frames come every ``every(ctrl_dt)``    |
    |          |      | ticks at ``fps(ctrl_dt)`` frames per second (``MIN_FPS`` to ``MAX_FPS``)       |
    | camera   | -    | ``top`` or ``perspective``                                                     |
    | overlays | -    | names from ``OVERLAYS`` (``parse_overlays``)                                   |
    """

    width: int = 640
    height: int = 360
    speed: float = 4.0
    camera: str = "top"
    overlays: frozenset[str] = field(default_factory=lambda: frozenset(OVERLAYS))

    def __post_init__(self) -> None:
        for name in ("width", "height"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or not 16 <= v <= 4096 or v % 2:
                raise ValueError(f"{name}: expected an even number of pixels in [16, 4096], got {v!r}")
        if isinstance(self.speed, bool) or not isinstance(self.speed, (int, float)) or not \
                (math.isfinite(self.speed) and self.speed > 0):
            raise ValueError(f"speed: expected a playback speed-up > 0, got {self.speed!r}")
        if self.camera not in CAMERAS:
            raise ValueError(f"camera: expected one of {', '.join(CAMERAS)}, got {self.camera!r}")
        object.__setattr__(self, "overlays", parse_overlays(self.overlays))

    def every(self, ctrl_dt: float) -> int:
        """Control ticks per frame: the fewest that keep the frame rate at or below ``MAX_FPS``."""
        ticks = self.speed / (ctrl_dt * MAX_FPS)
        return max(1, math.ceil(ticks - 1e-9)) if math.isfinite(ticks) else sys.maxsize

    def check(self, ctrl_dt: float, duration: float | None = None) -> None:
        """Raise a one-line ``ValueError`` naming ``speed`` unless a video of a run with control period ``ctrl_dt``
        (s) plays at ``MIN_FPS`` or more and, where the run's ``duration`` (s) is given, gets a frame."""
        if not self.fps(ctrl_dt) >= MIN_FPS:
            raise ValueError(f"speed: expected at least {MIN_FPS * ctrl_dt:g} with a control period of {ctrl_dt:g} s "
                             f"(a frame per second), got {self.speed:g}")
        if duration is not None and round(duration / ctrl_dt) < self.every(ctrl_dt):
            raise ValueError(f"speed: {self.speed:g} draws a frame every {self.every(ctrl_dt) * ctrl_dt:g} s of a "
                             f"{duration:g} s run; expected at most {duration * MAX_FPS:g}")

    def fps(self, ctrl_dt: float) -> float:
        """Frames per second of playback."""
        return self.speed / (self.every(ctrl_dt) * ctrl_dt)
