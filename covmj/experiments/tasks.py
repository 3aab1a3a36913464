"""Task expansion: one task per (case, preset, avoidance, parameter values, seed).

A task is plain data (JSON-ready), so it travels to a process-pool worker or a Ray node unchanged;
every combination is validated by loading the scenario once here, before any run starts.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import re
import sys
from collections import Counter
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Sequence

from covmj import checks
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
    fingerprint: str = ""  # the scenario file's and the preset's content (``fingerprint``); "" in older folders

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


def parse_set(text: str) -> tuple[str, list[Any]]:
    """Parse ``section.key=v1,v2`` into the key and its values (TOML values; bare words are strings).

    Commas split values only outside quotes, brackets and braces, so ``"a,b",c`` is two strings and
    ``[1, 2]`` one array.
    """
    key, sep, rhs = text.partition("=")
    key = key.strip()
    if not sep or not key or not rhs.strip() or not re.fullmatch(r"[A-Za-z_][\w-]*(\.[\w-]+)+", key):
        raise ValueError(f"--set: expected SECTION.KEY=V1[,V2...], got {text!r}")
    return key, [_value(key, part.strip()) for part in _split(key, rhs)]


def _split(key: str, rhs: str) -> list[str]:
    """Split ``rhs`` at the commas outside TOML strings, arrays and inline tables."""
    parts, depth, quote, start, i = [], 0, "", 0, 0
    while i < len(rhs):
        c = rhs[i]
        if quote:
            if c == "\\" and quote == '"':  # a basic string's escape; literal strings have none
                i += 1
            elif c == quote:
                quote = ""
        elif c in "\"'":
            quote = c
        elif c in "[{":
            depth += 1
        elif c in "]}":
            depth -= 1
        elif c == "," and depth == 0:
            parts.append(rhs[start:i])
            start = i + 1
        i += 1
    parts.append(rhs[start:])
    if quote or depth:
        raise ValueError(f"--set {key}: unbalanced quotes or brackets in {rhs!r}")
    return parts


def _value(key: str, text: str) -> Any:
    """One value: TOML, or the text itself for a bare word (TOML dates and times are words here)."""
    if not text:
        raise ValueError(f"--set {key}: an empty value")
    if not text.isprintable():  # a newline would let one value hide further TOML keys
        raise ValueError(f"--set {key}: a value with control characters ({text!r})")
    try:
        value = tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError as err:
        if re.search(r"[\"'\[\]{}]", text):  # meant as TOML, not a bare word: say what is wrong
            raise ValueError(f"--set {key}: cannot read {text!r} ({err})") from None
        return text
    try:
        json.dumps(value, allow_nan=True)
    except TypeError:  # a TOML date or time
        return text
    return value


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


MAX_TASKS = 100_000  # one sweep's tasks (each is a dict in memory and a folder on disk)


def expand(scenario: str, *, cases: Sequence[str | None] = (None,), preset_names: Sequence[str] = ("covmj",),
           avoidance: str = "on", sets: Sequence[str] = (), runs: int = 1, seed0: int = 0,
           duration: float | None = None, physics: Sequence[str] = ()) -> list[Task]:
    """Return every task of a sweep, each combination validated (a ``ScenarioError`` before any run).

    ``physics`` (``--physics``) names plants to run each setting under: the swept key ``physics.plant``.
    """
    runs = checks.integer(runs, "--runs", low=1)
    seed0 = checks.seed(seed0, "--seed0")  # the seeds of every run are known now: checked before any task
    checks.require(seed0 + runs - 1 < checks.SEED_LIMIT, "--runs",
                   f"expected seeds below 2^63: --seed0 {seed0} + --runs {runs} goes past it")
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
    if physics:
        swept.append(("physics.plant", list(dict.fromkeys(physics))))
    keys = [k for k, _ in swept]
    if len(set(keys)) != len(keys):
        raise ValueError(f"--set: a key is given twice ({', '.join(keys)}; --physics sweeps physics.plant)")
    count = len(cases) * len(preset_names) * len(modes[avoidance]) * runs * math.prod(len(v) for _, v in swept)
    if count > MAX_TASKS:
        raise ValueError(f"--runs: this sweep has {count} runs; at most {MAX_TASKS} in one call")
    tasks: list[Task] = []
    for case in cases:
        loaded = load_scenario(path, case=case)
        for preset in preset_names:
            preset_overrides = presets.for_scenario(preset, loaded)
            stamp = fingerprint(path, preset)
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
                                          overrides=overrides, fingerprint=stamp))
    ids = Counter(t.id for t in tasks)
    if len(ids) != len(tasks):  # same setting twice (e.g. --case i --case i), or a hash collision
        twice = next(k for k, n in ids.items() if n > 1)
        raise ValueError(f"the sweep names one run twice ({twice}); is a case, preset or value repeated?")
    return tasks


def fingerprint(scenario: str | Path, preset: str) -> str:
    """Return a hash of what a task's result depends on besides its parameters: the scenario file's bytes
    and the preset's content (an edit of either between sweep calls must not mix two versions)."""
    h = hashlib.sha256()
    for part in (Path(scenario).read_bytes(), json.dumps(presets.load(preset), sort_keys=True).encode()):
        h.update(len(part).to_bytes(8, "little") + part)
    return h.hexdigest()[:16]


def setting_hash(name: str, case: str | None, preset: str, avoidance: bool, params: dict[str, Any],
                 duration: float | None) -> str:
    """Return 12 hex digits naming a setting exactly (every value as JSON: 0.01000001 and 0.01000002 differ)."""
    content = json.dumps([name, case, preset, avoidance, sorted(params.items()), duration], allow_nan=True)
    return hashlib.sha256(content.encode()).hexdigest()[:12]


_SLUG = 100  # characters of the readable part of an id at most (a folder name may have 255 bytes)


def task_id(name: str, case: str | None, preset: str, avoidance: bool, params: dict[str, Any], seed: int,
            duration: float | None) -> str:
    """Return a run's folder name: a readable slug, the setting's hash and the seed.

    Unique by construction (the hash covers every value exactly; the slug only reads well), stable
    across invocations and orders of ``--set``, and never a hidden name.
    """
    parts = [name, case or "base", preset, "avoid" if avoidance else "noavoid"]
    parts += [f"{k}={_slug(v)}" for k, v in sorted(params.items())]
    if duration is not None:
        parts.append(f"d{duration:g}")
    slug = "_".join(re.sub(r"[^A-Za-z0-9.=+-]", "-", p) for p in parts)
    slug = slug[:_SLUG].lstrip(".") or "run"
    return f"{slug}_{setting_hash(name, case, preset, avoidance, params, duration)}_s{seed:04d}"


def _slug(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        short = f"{value:g}"
        return short if float(short) == value or value != value else repr(value)  # 0.01000001 stays so
    if isinstance(value, (list, tuple)):
        return "+".join(_slug(v) for v in value)
    return str(value)
