"""A validated ``Scenario`` written back as a self-contained TOML scenario file (no cases, every key explicit).

The file holds every field of every table the scenario has (defaults included, ``None`` left out: TOML has no
null), so it loads into the same ``Scenario`` whatever defaults a later covmj has; ``scenario_text`` checks that
it does before anything is written.
"""

from __future__ import annotations

import dataclasses
import sys
from typing import Any

from covmj.scenario import Scenario, scenario_from_dict
from covmj.scenario.writing import toml_text

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10 only
    import tomli as tomllib

_TABLES = ("scenario", "physics", "mission_space", "sensing", "avoidance", "coverage")


def scenario_text(scenario: Scenario, *, name: str, seed: int, header: str = "") -> str:
    """The TOML text of ``scenario`` as one file named ``name`` whose default seed is ``seed``.

    Raises ``RuntimeError`` if the text would not load back into the same scenario (a bug, never bad input).
    """
    info = dataclasses.replace(scenario.scenario, name=name, seed=seed)
    tables: dict[str, Any] = {"scenario": _fields(info)}
    for key in _TABLES[1:]:
        tables[key] = _fields(getattr(scenario, key))
    for key, config in scenario.sections.items():
        tables[key] = _fields(config)
    tables["teams"] = [_fields(team) for team in scenario.teams]
    text = toml_text(tables, header)
    back = scenario_from_dict(tomllib.loads(text), where=name, path=scenario.path)
    expected = dataclasses.replace(scenario, scenario=info, cases=(), case=None)
    if back != expected:
        raise RuntimeError(f"{name}: the written scenario does not read back as the scenario it was made from")
    return text


def _fields(obj: Any) -> dict[str, Any]:
    return {f.name: getattr(obj, f.name) for f in dataclasses.fields(obj) if getattr(obj, f.name) is not None}
