"""A sweep folder read back: complete runs, grouped by setting (everything but the seed)."""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from covmj.experiments import store, table

DIMENSIONS = ("scenario", "case", "preset", "avoidance")


@dataclass
class Run:
    task: dict[str, Any]
    summary: dict[str, Any]
    folder: Path
    row: dict[str, Any]

    @cached_property
    def series(self) -> dict[str, np.ndarray]:
        """run.npz: ``t``, ``cost``, ``bound``, ``poses``, ``names``, ... (loaded on first use)."""
        with np.load(self.folder / "run.npz") as npz:
            return {k: npz[k] for k in npz.files}

    def scenario(self) -> Any:
        """The scenario this run ran (case, preset and swept values applied)."""
        from covmj import load_scenario

        t = self.task
        return load_scenario(t["scenario"], case=t["case"], duration=t["duration"], **t["overrides"])


@dataclass
class Group:
    """The runs of one setting: a scenario, case, preset, avoidance and swept values; seeds vary."""

    key: tuple
    setting: dict[str, Any]
    runs: list[Run] = field(default_factory=list)
    label: str = ""

    def values(self, column: str) -> list[float]:
        """The numeric values of a table column over the runs (a prefix ending in "." averages under it)."""
        out = []
        for run in self.runs:
            if column.endswith("."):
                xs = [v for k, v in run.row.items() if k.startswith(column) and _number(v)]
                if xs:
                    out.append(float(np.mean(xs)))
            elif _number(run.row.get(column)):
                out.append(float(run.row[column]))
        return out

    def curves(self, name: str = "cost", ratio: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """Time and the (runs x time) array of H (or H / bound), cut to the shortest run."""
        t = min((r.series["t"] for r in self.runs), key=len)
        ys = [r.series[name][: len(t)] / (r.series["bound"][: len(t)] if ratio else 1.0) for r in self.runs]
        return t, np.asarray(ys, dtype=float)


def _number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and np.isfinite(v)


def load(sweep: Path) -> tuple[list[Group], list[dict[str, Any]]]:
    """Return the groups of complete runs (in a stable order) and the others: failed, or stopped early
    (a summary whose status is not "ok", e.g. "diverged": its figures cover part of the run only)."""
    groups: dict[tuple, Group] = {}
    failed = []
    for rec in store.records(sweep):
        if "error" in rec:
            failed.append(rec)
            continue
        status = rec["summary"].get("status", "ok")
        if status != "ok":
            failed.append({**rec, "error": f"{status}: {rec['summary'].get('error', '')}".rstrip(": ")})
            continue
        task = rec["task"]
        setting = {"scenario": task["name"], "case": task["case"], "preset": task["preset"],
                   "avoidance": task["avoidance"], **task["params"]}
        key = tuple((k, repr(v)) for k, v in setting.items())
        groups.setdefault(key, Group(key, setting)).runs.append(
            Run(task, rec["summary"], rec["folder"], table.row(rec)))
    ordered = sorted(groups.values(), key=lambda g: (g.setting["scenario"], g.setting["case"] or "",
                                                     g.setting["preset"] != "paper", not g.setting["avoidance"],
                                                     g.key))
    _label(ordered)
    return ordered, failed


def _label(groups: Iterable[Group]) -> None:
    """Label each group by the dimensions that vary in the sweep (all of them when nothing varies)."""
    groups = list(groups)
    keys = list(dict.fromkeys(k for g in groups for k in g.setting))
    varying = [k for k in keys if len({repr(g.setting.get(k)) for g in groups}) > 1] or ["scenario"]
    for g in groups:
        parts = []
        for k in varying:
            v = g.setting.get(k)
            if k == "avoidance":
                parts.append("avoidance on" if v else "avoidance off")
            elif k == "case":
                parts.append(f"case {v}" if v else "base")
            elif k in DIMENSIONS:
                parts.append(str(v))
            else:
                parts.append(f"{k}={v}")
        g.label = ", ".join(parts)
