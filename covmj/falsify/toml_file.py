"""A validated ``Scenario`` written back as a self-contained TOML scenario file (no cases, every key explicit).

The file holds every field of every table the scenario has (defaults included, ``None`` left out: TOML has no
null), so it loads into the same ``Scenario`` whatever defaults a later covmj has; ``scenario_text`` checks that
it does before anything is written.
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
import sys
from typing import Any, Mapping

from covmj.scenario import Scenario, scenario_from_dict

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10 only
    import tomli as tomllib

_BARE = re.compile(r"[A-Za-z0-9_-]+")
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
    lines = [f"# {line}".rstrip() for line in header.splitlines()] + ([""] if header else [])
    for key, table in tables.items():
        lines += _table(key, table)
    for team in scenario.teams:
        lines += ["[[teams]]"] + [f"{_key(k)} = {_value(v)}" for k, v in _fields(team).items()] + [""]
    text = "\n".join(lines)
    back = scenario_from_dict(tomllib.loads(text), where=name, path=scenario.path)
    expected = dataclasses.replace(scenario, scenario=info, cases=(), case=None)
    if back != expected:
        raise RuntimeError(f"{name}: the written scenario does not read back as the scenario it was made from")
    return text


def _fields(obj: Any) -> dict[str, Any]:
    return {f.name: getattr(obj, f.name) for f in dataclasses.fields(obj) if getattr(obj, f.name) is not None}


def _table(name: str, table: Mapping[str, Any]) -> list[str]:
    """``[name]`` with its plain keys, then each table-valued key as ``[name.key]`` (TOML's order)."""
    lines = [f"[{name}]"]
    subtables = []
    for k, v in table.items():
        if isinstance(v, Mapping):
            subtables.append((f"{name}.{_key(k)}", v))
        else:
            lines.append(f"{_key(k)} = {_value(v)}")
    lines.append("")
    for sub, v in subtables:
        lines += _table(sub, v)
    return lines


def _key(key: str) -> str:
    return key if _BARE.fullmatch(key) else json.dumps(key)


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)  # the shortest text that reads back as this float
    if isinstance(v, str):
        return json.dumps(v)  # a TOML basic string (JSON's escapes are TOML's)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} into a scenario file")
