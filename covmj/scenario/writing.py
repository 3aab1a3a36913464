"""TOML out: a scenario table (what ``tomllib`` reads, or a Scenario's fields) as the text of a scenario file.

One writer for every file covmj writes: an env episode's ``scenario.toml`` (``covmj.envs.episodes``) and the
self-contained files of ``covmj falsify`` (``covmj.falsify.toml_file``). It writes the few types a scenario
holds: booleans, integers, floats (exactly: ``repr``; nan and ±inf as TOML spells them), strings, arrays,
tables (``[a.b]``), arrays of tables (``[[teams]]``) and, inside arrays and table arrays, inline tables. The
callers read the text back (and check it) before they write it anywhere.
"""

from __future__ import annotations

import json
import math
import re
from typing import Any, Mapping

import numpy as np

_BARE = re.compile(r"[A-Za-z0-9_-]+")  # TOML's bare keys; anything else is quoted


def toml_text(table: Mapping[str, Any], header: str = "") -> str:
    """``table`` as TOML, ``header`` as comment lines above it: a table's plain keys, then its tables, then its
    arrays of tables (TOML's order)."""
    lines = [f"# {line}".rstrip() for line in header.splitlines()]
    _table(lines, (), table)
    return "\n".join(lines).lstrip("\n") + "\n"


def _table(lines: list[str], path: tuple[str, ...], table: Mapping[str, Any]) -> None:
    scalars = {k: v for k, v in table.items() if not _is_table(v) and not _is_table_array(v)}
    if path and (scalars or not any(_is_table(v) or _is_table_array(v) for v in table.values())):
        lines += ["", f"[{'.'.join(map(_key, path))}]"]
    lines += [f"{_key(k)} = {_value(v)}" for k, v in scalars.items()]
    for k, v in table.items():
        if _is_table(v):
            _table(lines, (*path, k), v)
    for k, v in table.items():
        if _is_table_array(v):
            for item in v:
                lines += ["", f"[[{'.'.join(map(_key, (*path, k)))}]]"]
                lines += [f"{_key(kk)} = {_value(vv)}" for kk, vv in item.items()]


def _is_table(v: Any) -> bool:
    return isinstance(v, Mapping)


def _is_table_array(v: Any) -> bool:
    return isinstance(v, list) and bool(v) and all(isinstance(x, Mapping) for x in v)


def _key(k: str) -> str:
    return k if _BARE.fullmatch(k) else json.dumps(k, ensure_ascii=False)


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        v = float(v)
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)  # the shortest text that reads back as this float
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)  # JSON's escapes are TOML's basic-string escapes
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, Mapping):
        return "{" + ", ".join(f"{_key(k)} = {_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(f"cannot write {type(v).__name__} into a scenario file")
