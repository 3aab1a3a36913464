"""Agents that stand still (and still avoid others: they cooperate)."""

from __future__ import annotations

import numpy as np

from covmj.control.behaviours.base import Behaviour, Tick


class IdleBehaviour(Behaviour):
    kind = "idle"
    state = "idle"

    def preferred(self, tick: Tick) -> np.ndarray:
        return np.zeros((len(self.agents), 2))
