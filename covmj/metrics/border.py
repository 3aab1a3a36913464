"""The mission-space border as a run keeps it: onsets of a centre leaving the space, the footprint's overhang.

Checked once per control period on the true positions at the period's end. Obstacles, which enter and
leave on purpose, and parked agents (pools waiting outside) are exempt. A violation is the onset of a
centre being outside (a centre that stays outside counts once); the excursion is how far the footprint
reaches beyond the farthest-crossed edge line (negative: how far inside the nearest edge it stays).
"""

from __future__ import annotations

import numpy as np

from covmj.geometry import ConvexPolygon

__all__ = ["BorderWatch"]


class BorderWatch:
    """Count border violations and the largest footprint excursion of a run (module docstring).

    Args:
        mission_space: the validated space; radii: (n,) footprint radii (m); exempt: (n,) bool, agents not
            held to the border (obstacles).
    """

    def __init__(self, mission_space: ConvexPolygon, radii: np.ndarray, exempt: np.ndarray) -> None:
        self.mission_space = mission_space
        self.radii = np.asarray(radii, dtype=float)
        self.exempt = np.asarray(exempt, dtype=bool)
        self.outside = np.zeros(len(self.radii), dtype=bool)
        self.violations = 0
        self.max_excursion = 0.0

    def update(self, positions: np.ndarray, parked: np.ndarray) -> None:
        """Take the positions (n, 2) at a control period's end and the parked mask (n,)."""
        held = ~parked & ~self.exempt
        if not held.any():
            return
        # Distance beyond the farthest-crossed edge line (negative: how far inside the nearest edge).
        outside_by = -self.mission_space.signed_distances(positions).min(axis=1)
        outside = (outside_by > 0) & held
        self.violations += int(np.count_nonzero(outside & ~self.outside))
        self.outside = outside
        excursion = outside_by + self.radii
        self.max_excursion = max(self.max_excursion, float(np.max(np.where(held, excursion, 0.0))))
