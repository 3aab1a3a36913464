"""Who the agents of a video are and how they look: from the scenario, the rendering world and, for each
team, its behaviour's ``View`` (``covmj.drawn.team_views``): the render stack knows no behaviour."""

from __future__ import annotations

from collections import Counter
from typing import Any, Sequence

import numpy as np
from shapely.geometry import Polygon

from covmj.control.behaviours import REGISTRY
from covmj.control.behaviours.view import Patch, View
from covmj.drawn import team_views
from covmj.geometry import convex_polygon
from covmj.render.palette import CELL_EDGE, RGB, TEAM_COLOURS, V_PREF, V_SAFE, mix

_GREY: RGB = (128, 128, 128)


class Cast:
    """Who the agents are and how they look.

    Args:
        scenario: the run's ``Scenario``.
        names, teams, categories: per agent (a ``World``'s lists).
        radii: (n,) footprint radii (m).

    ``coverage_team`` is the first team whose behaviour covers (its cells are drawn), ``patches`` the floor
    patches of every team, ``base`` each agent's own colour.
    """

    def __init__(self, scenario: Any, names: Sequence[str], teams: Sequence[str], categories: Sequence[str],
                 radii: np.ndarray) -> None:
        self.scenario = scenario
        self.names, self.teams, self.categories = list(names), list(teams), list(categories)
        self.radii = np.asarray(radii, dtype=float)
        self.n = len(self.names)
        self.region = Polygon(scenario.mission_space.polygon)
        self.cells_region = convex_polygon(self.region, "mission_space")  # validated once, not per frame
        self.vertices = np.asarray(scenario.mission_space.polygon, dtype=float)
        lo, hi = self.vertices.min(axis=0), self.vertices.max(axis=0)
        self.diagonal = float(np.hypot(*(hi - lo)))
        self.team_agents: dict[str, np.ndarray] = {}
        self.views: dict[str, View] = {}
        start = 0
        for team, view in zip(scenario.teams, team_views(scenario)):
            self.team_agents[team.name] = np.arange(start, start + team.count)
            self.views[team.name] = view
            start += team.count
        self.coverage_team = next((t.name for t in scenario.teams if REGISTRY[t.behaviour].covers), None)
        self.patches: tuple[Patch, ...] = tuple(p for v in self.views.values() for p in v.patches)
        self._view_of = [self.views[team] for team in self.teams]
        self.base = self._base_colours()
        self._colours: dict[tuple[int, str], RGB] = {}

    def _base_colours(self) -> list[RGB]:
        out: list[RGB] = [_GREY] * self.n
        seen: Counter[str] = Counter()
        for name, agents in self.team_agents.items():
            category = self.categories[agents[0]] if len(agents) else "robot"
            palette = TEAM_COLOURS.get(category, TEAM_COLOURS["robot"])
            colour = palette[seen[category] % len(palette)]
            seen[category] += 1
            members = self.views[name].members
            for m, i in enumerate(agents):
                out[i] = members[m] if members is not None else colour
        return out

    def colour(self, i: int, state: str) -> RGB:
        """The colour agent ``i`` shows in ``state``: its view's colour of the state, else its own (or faded)."""
        key = (i, state)
        if key not in self._colours:
            view = self._view_of[i]
            faded = view.faded.get(state)
            own = mix(self.base[i], *faded) if faded is not None else self.base[i]
            self._colours[key] = view.colours.get(state, own)
        return self._colours[key]

    def legend(self, overlays: frozenset[str]) -> list[tuple[str, RGB]]:
        """Swatches for the caption's second line."""
        out: list[tuple[str, RGB]] = []
        if "states" in overlays:
            for name, agents in self.team_agents.items():
                first = self.base[agents[0]] if len(agents) else _GREY
                out += [(name if label is None else label, first if colour is None else colour)
                        for label, colour in self.views[name].legend]
        if "velocities" in overlays:
            out += [("v pref", V_PREF), ("v ORCA", V_SAFE)]
        if "cells" in overlays and self.coverage_team is not None:
            out += [("cells", CELL_EDGE)]
        return out
