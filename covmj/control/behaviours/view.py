"""What a team looks like in a video, said by its behaviour: plain data the render stack draws.

Two parts. ``View`` is fixed for a run: made by the behaviour class from its scenario table
(``Behaviour.view(config, count)``): the colours of its states, its members' own colours, its legend
swatches, its floor patches. ``Behaviour.drawn()`` is what changes per tick, recorded with every tick
(``TickRecord.drawn``) under the names of ``DRAWN``. The render stack reads both and knows no behaviour.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping, Sequence

import numpy as np

RGB = tuple[int, int, int]

# The names a behaviour's ``drawn()`` may use (agent indices are global; float arrays in metres).
DRAWN: dict[str, str] = {
    "generators": "(g, m) int: the team's coverage generators now, each the mean position of m agents",
    "cells": "(k, v, 2) float: fixed cells (closed rings, NaN-padded), drawn instead of the generators' cells",
    "cell_agents": "(k,) int: the agent whose colour each cell (a generator's, or fixed) is drawn in (else grey)",
    "paths": "(k, l, 2) float: planned paths (NaN-padded), each ending in a ring at its goal",
    "path_agents": "(k,) int: the agent each planned path belongs to",
    "footprints": "(k,) int: agents whose footprint marks the floor for good from their last pose to this one",
}


@dataclass(frozen=True)
class Patch:
    """A convex polygon painted on the floor under the agents (the charging strip)."""

    vertices: tuple[tuple[float, float], ...]
    colour: RGB


@dataclass(frozen=True)
class View:
    """How a team's agents look.

    | field   | meaning                                                                                  |
    |---------|------------------------------------------------------------------------------------------|
    | colours | state label -> the colour of an agent in that state; other states show its own colour    |
    | faded   | state label -> (colour, w): its own colour moved a fraction w toward colour              |
    | members | each member's own colour; None: the renderer gives the team one by the agents' category  |
    | legend  | (label, colour) swatches; a None label is the team's name, a None colour the first       |
    |         | member's own colour                                                                      |
    | patches | floor patches (``Patch``), shown with the states                                        |
    """

    colours: Mapping[str, RGB] = field(default_factory=dict)
    faded: Mapping[str, tuple[RGB, float]] = field(default_factory=dict)
    members: tuple[RGB, ...] | None = None
    legend: tuple[tuple[str | None, RGB | None], ...] = ((None, None),)
    patches: tuple[Patch, ...] = ()


def padded(polylines: Sequence[np.ndarray]) -> np.ndarray:
    """Polylines (each (l, 2)) as one (k, max l, 2) float array, NaN after each one's end."""
    out = np.full((len(polylines), max((len(p) for p in polylines), default=0), 2), np.nan)
    for k, p in enumerate(polylines):
        out[k, :len(p)] = p
    return out
