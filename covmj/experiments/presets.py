"""Presets: named sets of scenario overrides (TOML files in ``presets/``), combinable with any case.

A preset is data, never code: ``presets/<name>.toml`` holds top-level tables merged onto a scenario
like ``covmj.load_scenario(..., **overrides)``. The registry is the folder: a new preset is one file.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10 only
    import tomli as tomllib

_DIR = Path(__file__).with_name("presets")

# Sections a scenario may lack (``Scenario.<section> is None``); a preset's table for one is skipped,
# since merging it would create the section (e.g. a recharging table with no charging area).
_OPTIONAL = ("recharging", "sweeping", "crossing", "obstacles")
# A preset's documentation tables: read by the docs and the report, never merged onto a scenario.
_NOTES = ("deviations",)


def names() -> list[str]:
    """Return the bundled preset names, ``covmj`` first."""
    found = sorted(p.stem for p in _DIR.glob("*.toml"))
    return sorted(found, key=lambda n: n != "covmj")


def _read(name: str) -> dict[str, Any]:
    path = _DIR / f"{name}.toml"
    if not path.is_file():
        raise ValueError(f"--preset: unknown preset {name!r} (expected one of {', '.join(names())})")
    return tomllib.loads(path.read_text())


def load(name: str) -> dict[str, Any]:
    """Return the overrides of preset ``name`` (nested dicts)."""
    return {k: v for k, v in _read(name).items() if k not in _NOTES}


def deviations(name: str) -> dict[str, str]:
    """What stays covmj's under preset ``name``: scenario key -> the reason (its ``[deviations]`` table)."""
    return dict(_read(name).get("deviations", {}))


def for_scenario(name: str, scenario: Any) -> dict[str, Any]:
    """Return preset ``name``'s overrides restricted to the sections ``scenario`` has."""
    return {k: v for k, v in load(name).items() if not (k in _OPTIONAL and getattr(scenario, k, None) is None)}


PLANTS = ("mujoco", "kinematic")  # the physics a run may take (docs/reproduction.md: the paper's is kinematic)


def physics(plant: str) -> dict[str, Any]:
    """The overrides that run on ``plant``: none for MuJoCo (the default, so MuJoCo runs keep their sweep ids),
    ``physics.plant`` otherwise (a ``ScenarioError`` where the scenario format has no such plant yet)."""
    if plant not in PLANTS:
        raise ValueError(f"physics: expected one of {', '.join(PLANTS)}, got {plant!r}")
    return {} if plant == "mujoco" else {"physics": {"plant": plant}}


def plant_available(plant: str) -> bool:
    """True when scenarios load with ``plant`` (MuJoCo always; the kinematic plant once it has landed)."""
    from covmj.scenario import ScenarioError, load_scenario

    try:
        load_scenario("smoke_mixed", **physics(plant))
    except ScenarioError:
        return False
    return True
