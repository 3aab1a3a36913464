"""Task expansion: one task per (case, preset, avoidance, parameter values, seed).

A task is plain data (JSON-ready), so it travels to a process-pool worker or a Ray node unchanged;
every combination is validated by loading the scenario once here, before any run starts.
"""

from __future__ import annotations

import itertools
import re
import sys
from dataclasses import asdict, dataclass, field
from typing import Any, Sequence

from covmj.experiments import presets
from covmj.scenario import load_scenario, resolve_path

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10 only
    import tomli as tomllib


@dataclass(frozen=True)
class Task:
    """One run of a sweep: everything a worker needs, and the folder name it ends up in."""

    id: str
    scenario: str  # absolute path of the scenario file
    name: str  # the scenario's name (file stem)
    case: str | None
    preset: str
    avoidance: bool
    params: dict[str, Any]  # swept "section.key" -> value
    seed: int
    duration: float | None
    overrides: dict[str, Any] = field(default_factory=dict)  # preset, then params, as nested tables

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "Task":
        return cls(**d)


def parse_set(text: str) -> tuple[str, list[Any]]:
    """Parse ``section.key=v1,v2`` into the key and its values (TOML scalars; bare words are strings)."""
    key, sep, rhs = text.partition("=")
    key = key.strip()
    if not sep or not key or not rhs.strip() or not re.fullmatch(r"[A-Za-z_][\w-]*(\.[\w-]+)+", key):
        raise ValueError(f"--set: expected SECTION.KEY=V1[,V2...], got {text!r}")
    try:  # as one TOML array, so quoted strings and arrays may hold commas
        values = tomllib.loads(f"v = [{rhs}]")["v"]
    except tomllib.TOMLDecodeError:
        values = []
        for part in _split_values(rhs):
            try:
                values.append(tomllib.loads(f"v = {part.strip()}")["v"])
            except tomllib.TOMLDecodeError:
                values.append(part.strip())
    return key, values


def _split_values(rhs: str) -> list[str]:
    """``rhs`` split at the commas outside quotes and brackets (``"a,b",c`` -> ``"a,b"``, ``c``)."""
    parts, current, quote, depth = [], [], "", 0
    for ch in rhs:
        if quote:
            quote = "" if ch == quote else quote
        elif ch in "\"'":
            quote = ch
        elif ch in "[{":
            depth += 1
        elif ch in "]}":
            depth -= 1
        elif ch == "," and depth == 0:
            parts.append("".join(current))
            current = []
            continue
        current.append(ch)
    return parts + ["".join(current)]


def nested(key: str, value: Any) -> dict[str, Any]:
    """``"teams.robots.count", 3`` -> ``{"teams": {"robots": {"count": 3}}}``."""
    out: Any = value
    for part in reversed(key.split(".")):
        out = {part: out}
    return out


def merge(base: dict[str, Any], extra: dict[str, Any]) -> dict[str, Any]:
    """Deep-merge ``extra`` onto a copy of ``base`` (dicts only; other values replace)."""
    out = dict(base)
    for k, v in extra.items():
        out[k] = merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def expand(scenario: str, *, cases: Sequence[str | None] = (None,), preset_names: Sequence[str] = ("covmj",),
           avoidance: str = "on", sets: Sequence[str] = (), runs: int = 1, seed0: int = 0,
           duration: float | None = None) -> list[Task]:
    """Return every task of a sweep, each combination validated (a ``ScenarioError`` before any run)."""
    if runs < 1:
        raise ValueError(f"--runs: expected an integer >= 1, got {runs}")
    if duration is not None and not duration > 0:
        raise ValueError(f"--duration: expected a number > 0, got {duration:g}")
    modes = {"on": [True], "off": [False], "both": [True, False]}
    if avoidance not in modes:
        raise ValueError(f"--avoidance: expected on, off or both, got {avoidance!r}")
    path = resolve_path(scenario).resolve()
    base = load_scenario(path)
    if "all" in cases:
        cases = list(dict.fromkeys([c for c in cases if c != "all"] + list(base.cases))) or [None]
    swept = [parse_set(s) for s in sets]
    keys = [k for k, _ in swept]
    if len(set(keys)) != len(keys):
        raise ValueError(f"--set: a key is given twice ({', '.join(keys)})")
    tasks: list[Task] = []
    for case in cases:
        loaded = load_scenario(path, case=case)
        for preset in preset_names:
            preset_overrides = presets.for_scenario(preset, loaded)
            for values in itertools.product(*(v for _, v in swept)):
                params = dict(zip(keys, values))
                overrides = preset_overrides
                for k, v in params.items():
                    overrides = merge(overrides, nested(k, v))
                load_scenario(path, case=case, duration=duration, **overrides)  # fail here, not in a worker
                for on in modes[avoidance]:
                    for seed in range(seed0, seed0 + runs):
                        tasks.append(Task(id=task_id(base.name, case, preset, on, params, seed, duration),
                                          scenario=str(path), name=base.name, case=case, preset=preset,
                                          avoidance=on, params=params, seed=seed, duration=duration,
                                          overrides=overrides))
    return tasks


def task_id(name: str, case: str | None, preset: str, avoidance: bool, params: dict[str, Any], seed: int,
            duration: float | None) -> str:
    """Return a run's folder name: readable, unique within a sweep, stable across invocations."""
    parts = [name, case or "base", preset, "avoid" if avoidance else "noavoid"]
    parts += [f"{k}={_slug(v)}" for k, v in params.items()]
    if duration is not None:
        parts.append(f"d{duration:g}")
    parts.append(f"s{seed:04d}")
    return "_".join(re.sub(r"[^A-Za-z0-9.=+-]", "-", p) for p in parts)


def _slug(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return f"{value:g}"
    if isinstance(value, (list, tuple)):
        return "+".join(_slug(v) for v in value)
    return str(value)
