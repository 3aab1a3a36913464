"""Labels a reader understands: a setting named by what varies, a case by what it is (noise, size, rate).

``label_groups`` names each group by the dimensions that vary across the groups (all of them when nothing
varies): ``(iv) noise 0.01 m, obstacles r 0.037 m at 1 /s, paper, kinematic``. A case is described from the
scenario file itself (its noise, its obstacles' radius and rate against the other cases of the file), a swept
key by what it means (``square 1.2 m``, ``obstacles 0.06 m/s``, ``injection after convergence``).
"""

from __future__ import annotations

from functools import lru_cache
from typing import Any, Iterable

ROMAN = ("i", "ii", "iii", "iv", "v", "vi", "vii", "viii", "ix", "x")
PHYSICS = {"mujoco": "MuJoCo", "kinematic": "kinematic"}


@lru_cache(maxsize=256)
def describe_case(scenario: str, case: str | None) -> str:
    """What a case of a bundled scenario is, from the file: its noise, obstacles (radius, rate) where they differ."""
    if case is None:
        return "base"
    from covmj.scenario import load_scenario

    name = f"({case})" if case in ROMAN else case
    try:
        base = load_scenario(scenario)
        cases = {c: load_scenario(scenario, case=c) for c in base.cases}
        s = cases[case]
    except (ValueError, KeyError):
        return name
    parts = []
    if len({c.sensing.noise for c in cases.values()}) > 1:
        parts.append(f"noise {s.sensing.noise:g} m")
    if s.obstacles is not None:
        radius = next((t.radius for t in s.teams if t.behaviour == "obstacles"), None)
        if s.obstacles.rate == 0:
            parts.append("no obstacles")
        else:
            parts.append(f"obstacles r {radius:g} m at {s.obstacles.rate:g} /s")
    return f"{name} " + ", ".join(parts) if parts else name


def describe_value(key: str, value: Any) -> str:
    """A swept key's value as words where covmj knows the key, ``key=value`` otherwise."""
    if key == "mission_space.polygon" and isinstance(value, str):
        from covmj.experiments.tasks import parse_set

        try:
            value = parse_set(f"{key}={value}")[1][0]
        except ValueError:
            pass
    if key == "mission_space.polygon" and isinstance(value, (list, tuple)) and len(value) == 4:
        xs, ys = sorted({float(p[0]) for p in value}), sorted({float(p[1]) for p in value})
        if len(xs) == len(ys) == 2 and abs((xs[1] - xs[0]) - (ys[1] - ys[0])) < 1e-9:
            return f"square {xs[1] - xs[0]:g} m"
    if key == "obstacles.after_convergence_of":
        return "injection after convergence" if value else "injection from 0 s"
    if key == "obstacles.speed":
        return f"obstacles {value:g} m/s" if isinstance(value, (int, float)) else f"obstacles {value} m/s"
    if key.startswith("teams.") and key.endswith(".max_speed"):
        return f"{key.split('.')[1]} {value:g} m/s" if isinstance(value, (int, float)) else f"{key}={value}"
    if key == "sensing.noise" and isinstance(value, (int, float)):
        return f"noise {value:g} m"
    return f"{key}={value:g}" if isinstance(value, float) else f"{key}={value}"


def describe(setting: dict[str, Any], keys: Iterable[str]) -> str:
    parts = []
    for k in keys:
        v = setting.get(k)
        if k == "scenario":
            parts.append(str(v))
        elif k == "case":
            parts.append(describe_case(setting["scenario"], v))
        elif k == "avoidance":
            parts.append("avoidance on" if v else "avoidance off")
        elif k == "physics":
            parts.append(PHYSICS.get(str(v), str(v)))
        elif k == "preset":
            parts.append(str(v))
        elif k == "duration":
            if isinstance(v, (int, float)):
                parts.append(f"{v:g} s")
        elif v is not None:  # a swept key the run did not set is as the file: nothing to say
            parts.append(describe_value(k, v))
    return ", ".join(parts)


def label_groups(groups: list) -> None:
    """Set each group's ``label``: its scenario (where the groups have several), then what varies among that
    scenario's groups (a dimension set for some and left as the file for others is named where it is set)."""
    scenarios = list(dict.fromkeys(g.setting["scenario"] for g in groups))
    for name in scenarios:
        members = [g for g in groups if g.setting["scenario"] == name]
        keys = list(dict.fromkeys(k for g in members for k in g.setting if k != "scenario"))
        varying = [k for k in keys if len({repr(g.setting.get(k)) for g in members}) > 1]
        lead = ["scenario"] if len(scenarios) > 1 or not varying else []
        for g in members:
            g.label = describe(g.setting, lead + varying) or name
