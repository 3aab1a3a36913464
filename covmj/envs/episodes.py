"""An env episode as a scenario file: composed from ``scenarios/perturbation.toml`` as data, written as TOML.

The Perturbation-v1 env builds every episode's ``Scenario`` from a plain table (what ``tomllib`` returns):
the bundled file without its cases, its obstacle team replaced by one pool per radius, the robots at explicit
start poses, the obstacles as an explicit ``obstacles.schedule``. ``write_run`` writes that table as
``scenario.toml`` into the episode's run folder (beside ``summary.json`` and ``run.npz``), so ``covmj render``
draws the episode and ``covmj run DIR/scenario.toml`` runs it again.
"""

from __future__ import annotations

import copy
import sys
import tempfile
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from covmj.scenario import Scenario, ScenarioError, resolve_path, scenario_from_dict
from covmj.scenario.writing import toml_text

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = ["bundled_table", "episode_table", "scenario_of", "write_run"]


def bundled_table(name: str = "perturbation") -> dict[str, Any]:
    """A bundled scenario file as a plain table, its ``[cases]`` left out."""
    raw = tomllib.loads(resolve_path(name).read_text(encoding="utf-8"))
    raw.pop("cases", None)
    return raw


def episode_table(base: Mapping[str, Any], *, name: str, seed: int, duration: float, noise: float, physics: str,
                  robots: str, robot_team: str, pools: Sequence[tuple[str, float, int]],
                  start_poses: np.ndarray | None, schedule: Mapping[str, Sequence[Sequence[float]]]) -> dict[str, Any]:
    """The table of one episode.

    Args:
        base: ``bundled_table()`` (the scenario the episode is made from, unchanged).
        physics: the plant (``physics.plant``): ``covmj run`` of the file runs the episode's.
        pools: (team name, radius m, count) of each obstacle pool, in radius order.
        start_poses: (R, 3) robot poses; None keeps the file's start region (the deployment start).
        schedule: team name -> entries (t s, x m, speed m/s) (``Obstacles.schedule``).
    """
    raw = copy.deepcopy(dict(base))
    raw["scenario"] = {**raw.get("scenario", {}), "name": name, "seed": int(seed), "duration": float(duration),
                       "description": f"{name} episode (seed {seed}): robots at their start, obstacles as scheduled"}
    raw["sensing"] = {**raw.get("sensing", {}), "noise": float(noise)}
    raw["physics"] = {**raw.get("physics", {}), "plant": physics}
    teams = raw["teams"]
    robot = dict(next(t for t in teams if t["name"] == robot_team))
    robot["model"] = robots
    if start_poses is not None:
        for key in ("start_region", "start_yaw"):
            robot.pop(key, None)
        robot["start_poses"] = [[float(v) for v in pose] for pose in np.asarray(start_poses, dtype=float)]
    template = next(t for t in teams if t.get("behaviour") == "obstacles")
    others = [dict(t) for t in teams if t["name"] != robot_team and t.get("behaviour") != "obstacles"]
    raw["teams"] = [robot, *others, *({**template, "name": team, "radius": float(r), "count": int(count)}
                                      for team, r, count in pools)]
    raw["obstacles"] = {**raw.get("obstacles", {}), "rate": 0.0,
                        "schedule": {team: [[float(v) for v in e] for e in schedule.get(team, ())]
                                     for team, _, _ in pools}}
    return raw


def scenario_of(table: Mapping[str, Any], where: str) -> Scenario:
    """The validated ``Scenario`` of a table (a one-line ``ValueError`` if it is not one)."""
    try:
        return scenario_from_dict(table, where=where)
    except ScenarioError as err:
        raise ValueError(str(err)) from None


def write_run(result: Any, table: Mapping[str, Any], out_dir: str | Path, header: str = "") -> Path:
    """Write ``result`` (a ``covmj.recorder.Result``) and its scenario ``table`` as the run folder ``out_dir``.

    The folder holds ``scenario.toml``, ``summary.json`` and ``run.npz``; ``run.npz`` names the scenario file,
    so ``covmj render out_dir`` draws the run and ``covmj run out_dir/scenario.toml`` runs it again.
    """
    out = Path(out_dir).resolve()
    text = toml_text(table, header)
    scenario_of(tomllib.loads(text), "scenario.toml")  # what is written reads back as a scenario
    result.series["scenario_path"] = np.asarray(str(out / "scenario.toml"))
    out.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=out.parent, prefix=f".{out.name}-scenario-") as tmp:
        path = Path(tmp) / "scenario.toml"
        path.write_text(text, encoding="utf-8")
        return result.write(out, extra={"scenario.toml": path})
