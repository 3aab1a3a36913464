"""The paper's figures from a sweep (matplotlib, PNG + SVG); each made only when the sweep has its data.

Cost curves show raw H as the paper plots it and H / bound beside it; envelopes are pointwise 95 %
t-intervals on the mean over seeds (``covmj.experiments.stats.envelope``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np
from matplotlib.figure import Figure

from covmj.experiments.runs import Group
from covmj.experiments.stats import envelope

_PAIRS = (("i", "ii"), ("iii", "iv"), ("v", "vi"))  # Fig. 5's panels: noise, small obstacles, large ones


def save(fig: Figure, out: Path, name: str) -> list[Path]:
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / f"{name}.png", out / f"{name}.svg"]
    for p in paths:
        fig.savefig(p, dpi=130, bbox_inches="tight")
    return paths


def _by_scenario(groups: Sequence[Group]) -> dict[str, list[Group]]:
    out: dict[str, list[Group]] = {}
    for g in groups:
        out.setdefault(g.setting["scenario"], []).append(g)
    return out


def _cost_panels(axes, groups: Sequence[Group], start_lines: bool = False) -> None:
    """Draw H (axes[0]) and H / bound (axes[1]) over time, one mean curve with its envelope per group."""
    for g in groups:
        for ax, ratio in zip(axes, (False, True)):
            t, ys = g.curves(ratio=ratio)
            mean, lo, hi = envelope(ys)
            line, = ax.plot(t, mean, lw=1.4, label=f"{g.label} (n={len(ys)})")
            if np.isfinite(lo).any():
                ax.fill_between(t, lo, hi, color=line.get_color(), alpha=0.2, lw=0)
            if start_lines:
                ax.axhline(mean[0], color=line.get_color(), ls="-.", lw=0.8)
    axes[0].set_ylabel("coverage cost H (m⁴)")
    axes[1].set_ylabel("H / lower bound (log)")
    axes[1].set_yscale("log")  # the deployment transient spans decades; the settled tail is what differs
    for ax in axes:
        ax.set_xlabel("time (s)")
        ax.grid(alpha=0.3)
    axes[1].legend(fontsize=7, loc="upper right")


def fig3e_collisions(groups: Sequence[Group], out: Path) -> list[Path]:
    """Fig. 3e: collisions per run for each setting (with vs without avoidance side by side)."""
    written = []
    for name, gs in _by_scenario(groups).items():
        fig = Figure(figsize=(max(4.0, 1.2 * len(gs) + 2), 3.6))
        ax = fig.subplots()
        for k, g in enumerate(gs):
            ys = g.values("collisions.total")
            xs = k + np.linspace(-0.15, 0.15, len(ys)) if len(ys) > 1 else [k] * len(ys)
            ax.bar(k, np.mean(ys) if ys else 0, color="0.85", width=0.6)
            ax.plot(xs, ys, "o", ms=4)
        ax.set_xticks(range(len(gs)), [g.label for g in gs], rotation=20, ha="right", fontsize=8)
        ax.set_ylabel("collisions per run")
        ax.set_title(f"{name}: collisions per run (bar: mean)")
        written += save(fig, out, f"fig3e_collisions_{name}")
    return written


def fig3f_cost(groups: Sequence[Group], out: Path) -> list[Path]:
    """Fig. 3f: coverage cost over time, mean with 95 % t-intervals, per setting of each scenario."""
    written = []
    for name, gs in _by_scenario(groups).items():
        fig = Figure(figsize=(11, 4))
        _cost_panels(fig.subplots(1, 2), gs)
        fig.suptitle(f"{name}: coverage cost over time (95 % t-intervals on the mean)")
        written += save(fig, out, f"fig3f_cost_{name}")
    return written


def fig5_perturbation(groups: Sequence[Group], out: Path) -> list[Path]:
    """Fig. 5: cost over time for perturbation cases, paired as the paper's panels, with the stop line."""
    written = []
    for name, gs in _by_scenario(groups).items():
        if not all(g.runs[0].scenario().obstacles is not None for g in gs):
            continue
        cases = list(dict.fromkeys(g.setting["case"] for g in gs))
        panels = [[c for c in pair if c in cases] for pair in _PAIRS]
        panels = [p for p in panels if p] + [[c] for c in cases if not any(c in pair for pair in _PAIRS)]
        fig = Figure(figsize=(11, 3.4 * len(panels)))
        axes = np.atleast_2d(fig.subplots(len(panels), 2, squeeze=False))
        for row, panel in zip(axes, panels):
            members = [g for g in gs if g.setting["case"] in panel]
            _cost_panels(row, members, start_lines=True)
            stop = members[0].runs[0].scenario().obstacles.stop_time
            for ax in row:
                ax.axvline(stop, color="k", ls="-.", lw=0.8)
        fig.suptitle(f"{name}: coverage cost per case (dash-dot: each curve's start; vertical: injection stops)")
        written += save(fig, out, f"fig5_cost_{name}")
    return written


def swept_fraction(groups: Sequence[Group], out: Path) -> list[Path]:
    """Sweeping: the fraction of the mission space each pattern set swept, per run."""
    return _per_run_metric(groups, out, "metrics.swept_fraction.", "swept fraction", "swept_fraction",
                           lambda g: g.values("metrics.swept_fraction."))


def crossing_times(groups: Sequence[Group], out: Path) -> list[Path]:
    """Push-through: how long each crossing robot took from the crossing's start to its goal."""
    def times(g: Group) -> list[float]:
        xs = []
        for run in g.runs:
            m = run.summary["metrics"]
            start = m.get("crossing_started_at") or 0.0
            xs += [t - start for t in m.get("reached_at") or [] if t is not None]
        return xs
    return _per_run_metric(groups, out, "metrics.reached_at.", "crossing time (s)", "crossing_times", times)


def _per_run_metric(groups: Sequence[Group], out: Path, column: str, ylabel: str, stem: str,
                    values: Callable[[Group], list[float]]) -> list[Path]:
    written = []
    for name, gs in _by_scenario(groups).items():
        data = [(g, values(g)) for g in gs if any(k.startswith(column) for r in g.runs for k in r.row)]
        if not any(ys for _, ys in data):
            continue  # e.g. a crossing that never reached its goal within the runs' duration
        gs = [g for g, _ in data]
        fig = Figure(figsize=(max(4.0, 1.2 * len(gs) + 2), 3.6))
        ax = fig.subplots()
        for k, (g, ys) in enumerate(data):
            ax.plot([k] * len(ys), ys, "o", ms=4, alpha=0.7)
            if ys:
                ax.plot([k - 0.25, k + 0.25], [np.mean(ys)] * 2, "k-", lw=1.5)
        ax.set_xticks(range(len(gs)), [g.label for g in gs], rotation=20, ha="right", fontsize=8)
        ax.set_ylabel(ylabel)
        ax.set_title(f"{name}: {ylabel} (line: mean)")
        written += save(fig, out, f"{stem}_{name}")
    return written


def trajectories(groups: Sequence[Group], out: Path) -> list[Path]:
    """Fig. 4-like: the paths of one run per scenario (lowest seed of its first setting), starts in red."""
    written = []
    for name, gs in _by_scenario(groups).items():
        run = min(gs[0].runs, key=lambda r: r.task["seed"])
        scenario = run.scenario()
        poses, names = run.series["poses"], [str(n) for n in run.series["names"]]
        fig = Figure(figsize=(5.5, 5.5 * _aspect(scenario)))
        ax = fig.subplots()
        poly = np.asarray(scenario.mission_space.polygon + scenario.mission_space.polygon[:1])
        ax.plot(poly[:, 0], poly[:, 1], "k-", lw=1)
        x0, y0, x1, y1 = scenario.region.bounds
        for i, agent in enumerate(names):
            xy = poses[:, i, :2].astype(float)
            inside = (xy[:, 0] >= x0 - 0.5) & (xy[:, 0] <= x1 + 0.5) & (xy[:, 1] >= y0 - 0.5) & (xy[:, 1] <= y1 + 0.5)
            if not inside.any():
                continue  # an obstacle never injected: parked far outside
            xy = np.where(inside[:, None], xy, np.nan)  # parked stretches break the line
            ax.plot(xy[:, 0], xy[:, 1], lw=0.8, alpha=0.8)
            first = xy[np.argmax(inside)]
            ax.plot(first[0], first[1], ".", color="red", ms=5)
        ax.set_aspect("equal")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_title(f"{name}: {gs[0].label}, seed {run.task['seed']}", fontsize=9)
        written += save(fig, out, f"trajectories_{name}")
    return written


def _aspect(scenario: Any) -> float:
    x0, y0, x1, y1 = scenario.region.bounds
    return min(2.0, max(0.5, (y1 - y0) / (x1 - x0))) if x1 > x0 else 1.0


ALL = (fig3e_collisions, fig3f_cost, fig5_perturbation, swept_fraction, crossing_times, trajectories)


def make_all(groups: Sequence[Group], out: Path) -> list[Path]:
    written: list[Path] = []
    for make in ALL:
        written += make(groups, out)
    return written
