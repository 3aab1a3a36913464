"""What the behaviours drew at each tick (``TickRecord.drawn``), kept in ``run.npz`` as flat plain arrays.

A tick's drawing is ``{team: {name: array}}`` (``Behaviour.drawn()``, names in
``covmj.control.behaviours.view.DRAWN``). Each (team, name) is one series k: ``drawn_team[k]`` and
``drawn_name[k]`` say whose and what; its values, each kept once in the order they first came, are
flattened into ``drawn_<k>_data`` with their shapes as the rows of ``drawn_<k>_shape``; ``drawn_<k>_tick``
(T,) gives each tick's value as an index into them (-1: not drawn at that tick). A value is kept again
only when it differs from the one before (paths change when replanned, fixed cells never), so the
arrays grow with the changes, not the ticks. Values are float64 or int64 (bools as int64), unrounded:
a live video and a re-render see the same numbers.

What does not change during a run comes from the scenario: each team's ``View`` (``team_views``), and
``video_digest``, recorded with the run, so that a re-render can tell a scenario edited since.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from typing import Any, Mapping

import numpy as np

from covmj.control.behaviours import REGISTRY
from covmj.control.behaviours.view import View

Drawn = Mapping[str, Mapping[str, np.ndarray]]  # team -> name -> array


def plain(value: Any, copy: bool = True) -> np.ndarray:
    """A drawn value as it is stored: a float64 or int64 array (a copy, unless ``copy`` is false and it is one)."""
    a = np.asarray(value)
    if a.dtype.kind == "f":
        return a.astype(np.float64, copy=copy)
    if a.dtype.kind in "iub":
        return a.astype(np.int64, copy=copy)
    raise ValueError(f"drawn: expected numbers, got an array of {a.dtype}")


def plain_tick(drawn: Drawn) -> dict[str, dict[str, np.ndarray]]:
    """A tick's drawing as it is read back: every value as ``plain`` makes it, teams that drew nothing left out."""
    return {team: {name: plain(v) for name, v in named.items()} for team, named in drawn.items() if named}


class _Series:
    def __init__(self, first: np.ndarray) -> None:
        self.dtype, self.ndim = first.dtype, first.ndim
        self.values: list[np.ndarray] = []
        self.at: list[int] = []  # per tick, an index into values (-1: not drawn)

    def add(self, tick: int, value: np.ndarray) -> None:
        if value.ndim != self.ndim:
            raise ValueError(f"drawn: expected {self.ndim} dimensions as before, got shape {value.shape}")
        value = value.astype(self.dtype, casting="same_kind", copy=False)
        last = self.values[-1] if self.values else None
        # Bit for bit (the NaN padding included): cheaper than comparing numbers and their NaNs.
        if last is None or last.shape != value.shape or last.tobytes() != value.tobytes():
            self.values.append(value.copy())  # kept: the behaviour may reuse its array
        self.at.extend([-1] * (tick - len(self.at)))
        self.at.append(len(self.values) - 1)


class DrawnLog:
    """Collect each tick's drawing (``add``); ``arrays()`` gives them as ``run.npz`` keeps them."""

    def __init__(self) -> None:
        self.ticks = 0
        self._series: dict[tuple[str, str], _Series] = {}

    def add(self, drawn: Drawn) -> None:
        for team, named in drawn.items():
            for name, value in named.items():
                value = plain(value, copy=False)
                series = self._series.get((team, name))
                if series is None:
                    series = self._series[(team, name)] = _Series(value)
                series.add(self.ticks, value)
        self.ticks += 1

    def arrays(self) -> dict[str, np.ndarray]:
        keys = list(self._series)
        out = {"drawn_team": np.asarray([t for t, _ in keys], dtype=str),
               "drawn_name": np.asarray([n for _, n in keys], dtype=str)}
        for k, series in enumerate(self._series.values()):
            out[f"drawn_{k}_data"] = np.concatenate([v.ravel() for v in series.values]).astype(series.dtype)
            out[f"drawn_{k}_shape"] = np.asarray([v.shape for v in series.values], dtype=np.int64).reshape(
                len(series.values), series.ndim)
            out[f"drawn_{k}_tick"] = np.asarray(series.at + [-1] * (self.ticks - len(series.at)), dtype=np.int64)
        return out


def read(series: Mapping[str, np.ndarray], ticks: int) -> list[dict[str, dict[str, np.ndarray]]]:
    """Each of ``ticks`` ticks' drawing from ``run.npz``'s arrays (values shared between ticks, read-only).

    Raises:
        ValueError: naming the array, where the arrays do not fit together.
    """
    team, name = (np.asarray(series[key]) for key in ("drawn_team", "drawn_name"))
    if team.ndim != 1 or team.shape != name.shape or team.dtype.kind != "U" or name.dtype.kind != "U":
        raise ValueError(f"drawn_team, drawn_name: expected two strings arrays of one length, got shapes "
                         f"{team.shape}, {name.shape}")
    out: list[dict[str, dict[str, np.ndarray]]] = [{} for _ in range(ticks)]
    for k, (who, what) in enumerate(zip(team.tolist(), name.tolist())):
        values = _values(series, k)
        at = np.asarray(series.get(f"drawn_{k}_tick", np.zeros(0)))
        if at.shape != (ticks,) or at.dtype.kind not in "iu" or (ticks and not -1 <= at.min() <= at.max() < len(values)):
            raise ValueError(f"drawn_{k}_tick: expected {ticks} indices in [-1, {len(values)}), got shape {at.shape}")
        for tick, v in enumerate(at.tolist()):
            if v >= 0:
                out[tick].setdefault(who, {})[what] = values[v]
    return out


def _values(series: Mapping[str, np.ndarray], k: int) -> list[np.ndarray]:
    data, shapes = (np.asarray(series.get(f"drawn_{k}_{part}", np.zeros(0))) for part in ("data", "shape"))
    if data.ndim != 1 or data.dtype.kind not in "fi" or shapes.ndim != 2 or shapes.dtype.kind not in "iu" or \
            (shapes < 0).any() or int(np.prod(shapes, axis=1).sum()) != len(data):
        raise ValueError(f"drawn_{k}_data, drawn_{k}_shape: expected values and shapes that fit, got shapes "
                         f"{data.shape}, {shapes.shape}")
    out, start = [], 0
    for shape in shapes.tolist():
        size = int(np.prod(shape))
        value = data[start:start + size].reshape(shape)
        value.flags.writeable = False
        out.append(value)
        start += size
    return out


def team_views(scenario: Any) -> list[View]:
    """Each team's ``View``, from its behaviour class in the registry and the scenario's table for it."""
    out = []
    for team in scenario.teams:
        cls = REGISTRY[team.behaviour]
        out.append(cls.view(getattr(scenario, cls.section) if cls.section is not None else None, team.count))
    return out


def video_digest(scenario: Any) -> str:
    """A digest of what a video takes from ``scenario``: its name and case (the caption), mission space, walls,
    control period, teams (name, model, count, behaviour, radius, fidelity) and their views."""
    teams = [[t.name, t.model, t.count, t.behaviour, t.radius, t.fidelity] for t in scenario.teams]
    views = [{k: sorted(v.items()) if isinstance(v, Mapping) else v for k, v in dataclasses.asdict(view).items()}
             for view in team_views(scenario)]
    what = [scenario.name, scenario.case, scenario.mission_space.polygon, scenario.physics.walls,
            scenario.physics.ctrl_dt, teams, views]
    return hashlib.sha256(json.dumps(what, default=list).encode()).hexdigest()
