"""Assertions on a run's collisions, for your own tests (``pytest`` or plain ``assert``).

``assert_collisions(result, total=0)`` passes when the run had no collision and otherwise fails with a
message that lists every offending event: time, agents, kind, cause and depth. ``kinds`` and ``causes``
bound the count of each named kind / cause (``{"robot-robot": 0}``) or, as a sequence, allow only
those (``causes=("infeasible",)``: any other cause fails). A ``covmj.Result``, its ``summary`` dict or a
``summary.json`` read back all work. The pytest plugin (``covmj.pytest_plugin``) adds the ``covmj_run``
fixture that runs and caches scenarios.
"""

from __future__ import annotations

from typing import Any, Iterable, Mapping

from covmj.control.causes import CAUSES
from covmj.contacts import KINDS

__all__ = ["assert_collisions", "collision_events", "format_event"]


def collision_events(result: Any) -> list[dict[str, Any]]:
    """The event dicts of a ``Result``, its ``summary`` or a ``summary.json`` dict."""
    summary = getattr(result, "summary", result)
    if not isinstance(summary, Mapping) or not isinstance(summary.get("collisions"), Mapping):
        raise ValueError(f"result: expected a covmj Result or its summary dict, got {type(result).__name__}")
    return list(summary["collisions"].get("events", []))


def format_event(event: Mapping[str, Any]) -> str:
    """One line: ``t = 20.296 s  robots_5 / robots_8  robot-robot  cause infeasible  depth 0.139 mm``."""
    a, b = event["agents"]
    return (f"t = {event['t']:.3f} s  {a} / {b}  {event['kind']}  cause {event.get('cause', '?')}  "
            f"depth {1000 * event['depth_m']:.3f} mm")


def _limits(name: str, value: Mapping[str, int] | Iterable[str] | None, known: tuple[str, ...]
            ) -> tuple[dict[str, int], set[str] | None]:
    """(upper bounds by name, allowed names or None) from a mapping or a sequence of names."""
    if value is None:
        return {}, None
    if isinstance(value, str):
        raise ValueError(f"{name}: expected a mapping of {name} to counts or a sequence of {name}, got {value!r}")
    if isinstance(value, Mapping):
        bounds, allowed = dict(value), None
    else:
        allowed = set(value)
        bounds = {}
    for k in list(bounds) + sorted(allowed or ()):
        if k not in known:
            raise ValueError(f"{name}: unknown {name[:-1]} {k!r} (expected one of {', '.join(known)})")
    for k, v in bounds.items():
        if isinstance(v, bool) or not isinstance(v, int) or v < 0:
            raise ValueError(f"{name}[{k!r}]: expected an integer >= 0, got {v!r}")
    return bounds, allowed


def assert_collisions(result: Any, total: int | None = 0, *, kinds: Mapping[str, int] | Iterable[str] | None = None,
                      causes: Mapping[str, int] | Iterable[str] | None = None) -> None:
    """Fail (``AssertionError``) unless the run's collisions are within the given bounds.

    Args:
        result: a ``covmj.Result``, its ``summary`` or a loaded ``summary.json``.
        total: the most collisions allowed (None: no bound on the total). Default 0.
        kinds: ``{kind: most allowed}`` or a sequence of the only kinds allowed (``covmj.physics.collisions.KINDS``).
        causes: ``{cause: most allowed}`` or a sequence of the only causes allowed (``covmj.control.causes.CAUSES``).

    The message names each broken bound and lists the offending events (all of them for ``total``).
    """
    if total is not None and (isinstance(total, bool) or not isinstance(total, int) or total < 0):
        raise ValueError(f"total: expected an integer >= 0 or None, got {total!r}")
    kind_bounds, kind_allowed = _limits("kinds", kinds, KINDS)
    cause_bounds, cause_allowed = _limits("causes", causes, CAUSES)
    events = collision_events(result)
    problems: list[tuple[str, list[Mapping[str, Any]]]] = []
    if total is not None and len(events) > total:
        problems.append((f"{len(events)} collisions, expected at most {total}", events))
    for field, bounds, allowed in (("kind", kind_bounds, kind_allowed), ("cause", cause_bounds, cause_allowed)):
        for name, most in bounds.items():
            hits = [e for e in events if e.get(field) == name]
            if len(hits) > most:
                problems.append((f"{len(hits)} collisions of {field} {name!r}, expected at most {most}", hits))
        if allowed is not None:
            hits = [e for e in events if e.get(field) not in allowed]
            if hits:
                problems.append((f"{len(hits)} collisions of a {field} other than {', '.join(sorted(allowed))}", hits))
    if not problems:
        return
    summary = getattr(result, "summary", result)
    run = f"{summary.get('scenario')}" + (f" case {summary['case']}" if summary.get("case") else "") + \
        f" seed {summary.get('seed')}"
    lines = [f"{run}:"]
    for headline, hits in problems:
        lines.append(f"  {headline}:")
        lines.extend(f"    {format_event(e)}" for e in hits)
    raise AssertionError("\n".join(lines))
