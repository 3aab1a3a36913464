"""Colours that mean something in a video, the same whatever is drawn.

Colours follow the paper's figures where it gives them (Fig. 3-5): blue preferred and red ORCA velocities,
grey Voronoi cells, blue humans and obstacles. What each behaviour's agents look like (state colours, legend,
floor patches) is the behaviour's own ``view`` (``covmj.control.behaviours``).
"""

from __future__ import annotations

import numpy as np

RGB = tuple[int, int, int]

CELL_EDGE: RGB = (64, 74, 92)
CENTROID: RGB = (25, 25, 25)
V_PREF: RGB = (30, 80, 235)
V_SAFE: RGB = (220, 25, 25)

# Team colours by the agents' category, in team order within a category.
TEAM_COLOURS: dict[str, tuple[RGB, ...]] = {
    "robot": ((45, 160, 75), (30, 150, 160), (150, 100, 50), (120, 120, 40)),
    "human": ((70, 120, 210), (110, 90, 200)),
    "obstacle": ((45, 95, 200), (90, 60, 160)),
}
COLLISION_COLOURS: dict[str, RGB] = {
    "robot-robot": (230, 20, 20),
    "robot-human": (220, 0, 200),
    "robot-obstacle": (255, 120, 0),
    "human-human": (130, 50, 220),
    "human-obstacle": (150, 90, 30),
    "obstacle-obstacle": (90, 90, 90),
    "agent-wall": (10, 10, 10),
}


def mix(colour: RGB, other: RGB, w: float) -> RGB:
    """``colour`` moved a fraction ``w`` toward ``other``."""
    return tuple(int(round(a + (b - a) * w)) for a, b in zip(colour, other))  # type: ignore[return-value]


def rgba(colour: RGB, alpha: float = 1.0) -> np.ndarray:
    """An 8-bit colour as MuJoCo's float32 rgba."""
    return np.array([*(c / 255.0 for c in colour), alpha], dtype=np.float32)

