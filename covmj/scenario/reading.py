"""Reading scenario files: TOML in, cases merged, tables built into the typed ``Scenario``.

A scenario file is data, never code. Every table maps onto one frozen dataclass (``schema``); an unknown
key or a wrong type is a ``ScenarioError`` (a ``ValueError``) whose one-line message names the file and
the key; the values are then checked by ``covmj.scenario.checks``. Named ``[cases.<name>]`` tables
override parts of the file: a case is deep-merged onto the base before validation, so a case is checked
exactly like the base file.
"""

from __future__ import annotations

import collections.abc
import copy
import dataclasses
import math
import os
import sys
import types
import typing
import warnings
from pathlib import Path
from typing import Any, Literal, Mapping, Union, get_args, get_origin

from covmj import checks
from covmj.paths import scenarios_dir
from covmj.scenario.checks import check_counts, check_scenario, naming
from covmj.scenario.schema import Scenario, ScenarioError, ScenarioInfo, Team, all_sections, behaviour_sections

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python 3.10 only
    import tomli as tomllib

MAX_FILE_BYTES = 1 << 20  # a scenario file is at most 1 MiB (the bundled ones are < 4 KiB)
MAX_NESTING = 32  # tables, arrays and dotted-key parts nested; tomllib recurses (a 200 KB a.a.a... key: ~24 GB)


def resolve_path(path: str | Path) -> Path:
    """Find a scenario by path, or by name among the bundled ones (``recharging`` -> recharging.toml)."""
    candidate = Path(path)
    if candidate.is_file():
        return candidate
    bundled = scenarios_dir() / candidate.name
    for option in (bundled, bundled.with_suffix(".toml")):
        if option.is_file():
            return option
    known = sorted(p.stem for p in scenarios_dir().glob("*.toml"))
    raise ScenarioError(f"{path}: no such scenario file (bundled scenarios: {', '.join(known)})")


def load_scenario(path: str | Path, case: str | None = None, **overrides: Any) -> Scenario:
    """Load and validate a scenario file.

    Args:
        path: a TOML file, or the name of a bundled scenario (``"recharging"``).
        case: the name of a ``[cases.<name>]`` table to merge onto the base.
        overrides: top-level tables (or ``duration`` / ``seed``) merged last, e.g.
            ``load_scenario("perturbation", case="ii", sensing={"noise": 0.02}, duration=10)``.
    """
    if not isinstance(path, (str, os.PathLike)):
        raise ScenarioError(f"scenario: expected a scenario file or the name of a bundled one, got "
                            f"{checks.describe(path)}")
    if case is not None and not isinstance(case, str):
        raise ScenarioError(f"case: expected the name of a case, got {checks.describe(case)}")
    file = resolve_path(path)
    where = file.name
    text = read_text(file, where)
    depth, line = nesting_depth(text)
    if depth > MAX_NESTING:  # checked before tomllib, whose recursion on deep input costs gigabytes
        raise ScenarioError(f"{where}: line {line}: nested {depth} deep (tables, arrays and dotted keys); "
                            f"expected at most {MAX_NESTING}")
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ScenarioError(f"{where}: not valid TOML: {err}") from None
    except RecursionError:
        raise ScenarioError(f"{where}: nested too deeply to read (expected at most {MAX_NESTING} levels)") from None
    return scenario_from_dict(raw, where=where, case=case, path=str(file), **overrides)


def read_text(file: Path, where: str) -> str:
    """The UTF-8 text of a scenario file, at most ``MAX_FILE_BYTES``; one-line errors naming ``where``."""
    try:
        with open(file, "rb") as f:
            data = f.read(MAX_FILE_BYTES + 1)  # never more, whatever the file claims to be
    except OSError as err:
        raise ScenarioError(f"{where}: cannot read the file: {err.strerror or err}") from None
    if len(data) > MAX_FILE_BYTES:
        raise ScenarioError(f"{where}: file too large (more than {MAX_FILE_BYTES} bytes = 1 MiB; "
                            "scenario files are a few KiB)")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as err:
        line = data[:err.start].count(b"\n") + 1
        raise ScenarioError(f"{where}: line {line}: not UTF-8 text (byte 0x{data[err.start]:02x} at offset "
                            f"{err.start}); scenario files are TOML, UTF-8 encoded") from None


def nesting_depth(text: str) -> tuple[int, int]:
    """Return how deep TOML ``text`` nests (brackets, braces and dotted-key parts) and the deepest line.

    A linear scan that skips strings and comments: cheap enough to run before parsing untrusted text.
    """
    levels: list[tuple[str, int]] = []  # open brackets, each with the depth inside it
    dots, in_key, line = 0, True, 1
    deepest, deepest_line = 0, 1
    i, n = 0, len(text)
    while i < n:
        c = text[i]
        base = levels[-1][1] if levels else 0
        if c in "\"'":
            i, line = _skip_string(text, i, line)
            continue
        if c == "#":
            while i < n and text[i] != "\n":
                i += 1
            continue
        if c == "\n":
            line += 1
            if not levels:
                dots, in_key = 0, True
        elif c == "." and in_key:
            dots += 1
        elif c == "=":
            in_key = False  # the key's dots stay: a table value nests below them
        elif c in "[{":
            levels.append((c, base + dots + 1))
            dots, in_key = 0, in_key if c == "[" else True  # a table header's brackets hold a key
        elif c in "]}" and levels:
            levels.pop()
            dots, in_key = 0, in_key if c == "]" else False
        elif c == "," and levels and levels[-1][0] == "{":
            dots, in_key = 0, True
        depth = (levels[-1][1] if levels else 0) + dots
        if depth > deepest:
            deepest, deepest_line = depth, line
        i += 1
    return deepest, deepest_line


def _skip_string(text: str, i: int, line: int) -> tuple[int, int]:
    """Return the index just past the TOML string starting at ``text[i]`` (a quote), and the line there.

    Basic strings (``"``) take backslash escapes, literal ones (``'``) none; a multi-line string (three
    quotes) may end in up to five, the first one or two of them its content (TOML 1.0), so ``\"\"\"x\"\"\"\"``
    ends after the fourth quote. A one-line string stops at the end of its line (unterminated: tomllib refuses it).
    """
    c, n = text[i], len(text)
    triple = text.startswith(c * 3, i)
    quote = c * 3 if triple else c
    i += len(quote)
    while i < n:
        if c == '"' and text[i] == "\\":
            line += text[i + 1:i + 2] == "\n"  # a line-ending backslash
            i += 2
            continue
        if text.startswith(quote, i):
            i += len(quote)
            for _ in range(2 if triple else 0):  # up to two more quotes close it: they were content
                if i < n and text[i] == c:
                    i += 1
            return i, line
        if text[i] == "\n":
            if not triple:
                return i, line  # the newline is the caller's to count
            line += 1
        i += 1
    return i, line


def scenario_from_dict(raw: Mapping[str, Any], *, where: str = "<scenario>", case: str | None = None,
                       path: str = "", **overrides: Any) -> Scenario:
    """Validate a scenario given as nested dicts (what ``tomllib`` returns)."""
    for what, value in (("", raw), ("override", overrides)):  # before anything recurses into them
        depth = data_depth(value)
        if depth > MAX_NESTING:
            raise ScenarioError(f"{where}: {what + ': ' if what else ''}nested {depth} deep; expected at most "
                                f"{MAX_NESTING} levels of tables and arrays")
    data = copy.deepcopy(dict(raw))
    cases = data.pop("cases", {})
    if not isinstance(cases, dict):
        raise ScenarioError(f"{where}: cases: expected a table of named cases")
    with naming(where):
        for name in cases:  # a case's name names its output folder
            checks.plain_name(name, f"cases[{name!r}]")
    if case is not None:
        if case not in cases:
            raise ScenarioError(f"{where}: case {case!r} not found (cases: {', '.join(cases) or 'none'})")
        if not isinstance(cases[case], dict):
            raise ScenarioError(f"{where}: cases.{case}: expected a table")
        if "cases" in cases[case]:
            raise ScenarioError(f"{where}: cases.{case}.cases: cases cannot be nested")
        data = _deep_merge(data, cases[case], where, f"cases.{case}")
    for key in ("duration", "seed"):
        if key in overrides:
            value = overrides.pop(key)
            if value is not None:
                data.setdefault("scenario", {})[key] = value
    data = _deep_merge(data, overrides, where, "override")
    _upgrade(data, where)

    tables, own = all_sections(), behaviour_sections()  # own: the behaviour tables that are not Scenario fields
    allowed = set(tables) | {"teams"}
    for key in data:
        if key not in allowed:
            raise ScenarioError(f"{where}: {key}: unknown table (expected one of {', '.join(sorted(allowed))})")
    built: dict[str, Any] = {}
    sections: dict[str, Any] = {}
    for key, cls in tables.items():
        if key in data:
            (sections if key in own else built)[key] = _build(cls, data[key], where, key)
    if "mission_space" not in built:
        raise ScenarioError(f"{where}: mission_space: missing table (expected mission_space.polygon)")
    if "scenario" not in built:
        built["scenario"] = ScenarioInfo()
    teams_raw = data.get("teams")
    if not isinstance(teams_raw, list) or not teams_raw:
        raise ScenarioError(f"{where}: teams: expected at least one [[teams]] table")
    built["teams"] = tuple(_build(Team, t, where, f"teams[{k}]") for k, t in enumerate(teams_raw))
    check_counts(built["teams"], where)  # first: later checks and the world cost time per agent
    scenario = Scenario(**built, sections=sections, cases=tuple(cases), path=path, case=case)
    check_scenario(scenario, where)
    return scenario


def data_depth(value: Any) -> int:
    """How deep ``value`` nests dicts, lists and tuples (iteratively: no recursion on hostile input)."""
    deepest, todo = 0, [(value, 0)]
    while todo:
        node, depth = todo.pop()
        if isinstance(node, Mapping):
            children = node.values()
        elif isinstance(node, (list, tuple)):
            children = node
        else:
            continue
        deepest = max(deepest, depth + 1)
        if deepest > MAX_NESTING:
            return deepest
        todo.extend((child, depth + 1) for child in children)
    return deepest


def _deep_merge(base: dict, extra: Mapping[str, Any], where: str, label: str) -> dict:
    out = dict(base)
    for key, value in extra.items():
        if key == "teams" and isinstance(value, dict):
            # A case overrides teams by name: [cases.x.teams.<team name>] key = value.
            teams = [dict(t) for t in out.get("teams", [])]
            for team_name, team_changes in value.items():
                matches = [t for t in teams if t.get("name") == team_name]
                if not matches or not isinstance(team_changes, dict):
                    raise ScenarioError(f"{where}: {label}.teams.{team_name}: no team of that name to override")
                matches[0].update(team_changes)
            out["teams"] = teams
        elif isinstance(value, Mapping) and isinstance(out.get(key), dict):
            out[key] = _deep_merge(out[key], value, where, f"{label}.{key}")
        else:
            out[key] = copy.deepcopy(value)
    return out


def _upgrade(data: dict, where: str) -> None:
    """Read deprecated keys into their new names (with one warning line each)."""
    coverage = data.get("coverage")
    if isinstance(coverage, dict) and "mass_weighted" in coverage:
        value = coverage.pop("mass_weighted")
        warnings.warn(f"{where}: coverage.mass_weighted is deprecated: write coverage.law = \"gradient\" "
                      f"(was true) or \"centroid\" (was false)", FutureWarning, stacklevel=4)
        if not isinstance(value, bool):
            raise ScenarioError(f"{where}: coverage.mass_weighted: expected true or false, got {_describe(value)}")
        if "law" in coverage:
            raise ScenarioError(f"{where}: coverage.mass_weighted: give coverage.law alone (it replaces this key)")
        coverage["law"] = "gradient" if value else "centroid"


# Typed construction: keys and types
#
# Kept by hand rather than with pydantic 2: TOML gives arrays where the dataclasses hold tuples, which
# pydantic's strict mode rejects and its lax mode accepts together with "1" for 1.0 and 1 for true; and
# its errors (several lines, its own wording) would need rewriting into our one-line "FILE: KEY:
# expected ..." messages. The ~50 lines below do both directly.


def _build(cls: type, table: Any, where: str, key: str) -> Any:
    if not isinstance(table, dict):
        raise ScenarioError(f"{where}: {key}: expected a table, got {_describe(table)}")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    for name in table:
        if name not in fields:
            raise ScenarioError(
                f"{where}: {key}.{name}: unknown key (expected one of {', '.join(fields)})")
    values = {}
    for name, f in fields.items():
        if name in table:
            values[name] = _convert(table[name], hints[name], where, f"{key}.{name}")
        elif f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            raise ScenarioError(f"{where}: {key}.{name}: missing required key")
    return cls(**values)


def _convert(value: Any, hint: Any, where: str, key: str) -> Any:
    origin = get_origin(hint)
    if origin in (Union, types.UnionType):
        options = [a for a in get_args(hint) if a is not type(None)]
        return _convert(value, options[0], where, key)
    if hint is bool:
        if not isinstance(value, bool):
            raise ScenarioError(f"{where}: {key}: expected true or false, got {_describe(value)}")
        return value
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ScenarioError(f"{where}: {key}: expected an integer, got {_describe(value)}")
        return value
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise ScenarioError(f"{where}: {key}: expected a finite number, got {_describe(value)}")
        return float(value)
    if hint is str:
        if not isinstance(value, str):
            raise ScenarioError(f"{where}: {key}: expected a string, got {_describe(value)}")
        return value
    if origin is Literal:
        if value not in get_args(hint):
            raise ScenarioError(f"{where}: {key}: expected one of {', '.join(map(repr, get_args(hint)))}, "
                                f"got {_describe(value)}")
        return value
    if origin in (dict, collections.abc.Mapping):  # a table of named values (obstacles.schedule: team -> entries)
        if not isinstance(value, dict):
            raise ScenarioError(f"{where}: {key}: expected a table, got {_describe(value)}")
        return {name: _convert(v, get_args(hint)[1], where, f"{key}.{name}") for name, v in value.items()}
    if origin is tuple:
        args = get_args(hint)
        if not isinstance(value, list):
            raise ScenarioError(f"{where}: {key}: expected an array, got {_describe(value)}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_convert(v, args[0], where, f"{key}[{k}]") for k, v in enumerate(value))
        if len(value) != len(args):
            raise ScenarioError(f"{where}: {key}: expected {len(args)} numbers, got {len(value)}")
        return tuple(_convert(v, a, where, f"{key}[{k}]") for k, (v, a) in enumerate(zip(value, args)))
    raise TypeError(f"unsupported field type {hint!r}")  # a bug in this module, not in the file


def _describe(value: Any) -> str:
    if isinstance(value, dict):
        return "a table"
    if isinstance(value, list):
        return "an array"
    return repr(value)


def bundled_scenarios() -> list[Path]:
    """Return the bundled scenario files, sorted by name."""
    return sorted(scenarios_dir().glob("*.toml"))
