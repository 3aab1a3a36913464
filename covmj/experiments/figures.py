"""The paper's figures from a sweep (matplotlib, PNG + SVG); each made only when the sweep has its data.

Cost curves show raw H as the paper plots it, H / bound beside it (log; its envelope never below 1, the
hexagon bound) and the run's last quarter zoomed in (linear), where the settings differ; envelopes are
pointwise 95 % t-intervals on the mean over seeds (``covmj.metrics.curves.envelope``). Collision bars carry
their exact Poisson interval, and a setting without any collision still shows a bar (a mark at 0).
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np
from matplotlib.figure import Figure

from covmj.experiments import stats
from covmj.experiments.archive import Group
from covmj.metrics.curves import envelope

_PAIRS = (("i", "ii"), ("iii", "iv"), ("v", "vi"))  # Fig. 5's panels: noise, small obstacles, large ones


def save(fig: Figure, out: Path, name: str) -> list[Path]:
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / f"{name}.png", out / f"{name}.svg"]
    for p in paths:
        fig.savefig(p, dpi=130, bbox_inches="tight")
    return paths


_VARIANT_SKIP = ("scenario", "case", "preset", "avoidance", "physics")


def variant_of(g: Group) -> tuple:
    """What sets a group's runs apart besides case, method, avoidance and physics: duration and swept values."""
    return tuple((k, repr(v)) for k, v in g.setting.items() if k not in _VARIANT_SKIP and v is not None)


def _by_scenario(groups: Sequence[Group]) -> dict[str, list[Group]]:
    out: dict[str, list[Group]] = {}
    for g in groups:
        out.setdefault(g.setting["scenario"], []).append(g)
    return out


def figure_sets(groups: Sequence[Group]) -> list[tuple[str, str, list[Group]]]:
    """(stem, title, groups) per scenario and variant: a figure compares what its variant's groups vary in."""
    from covmj.experiments.labels import describe

    out = []
    for name, gs in _by_scenario(groups).items():
        by: dict[tuple, list[Group]] = {}
        for g in gs:
            by.setdefault(variant_of(g), []).append(g)
        for variant, members in sorted(by.items(), key=lambda kv: (len(kv[0]), kv[0])):
            words = describe(members[0].setting, [k for k, _ in variant]) if variant else ""
            slug = re.sub(r"[^A-Za-z0-9.]+", "-", words).strip("-") if len(by) > 1 else ""  # one variant: no suffix
            out.append((name + (f"_{slug}" if slug else ""), name + (f" ({words})" if words else ""), members))
    return out


def local_labels(groups: Sequence[Group]) -> dict[int, str]:
    """Each group's label within one figure: the dimensions that vary among the figure's groups."""
    from covmj.experiments.labels import describe

    keys = list(dict.fromkeys(k for g in groups for k in g.setting if k != "scenario"))
    varying = [k for k in keys if len({repr(g.setting.get(k)) for g in groups}) > 1]
    return {id(g): describe(g.setting, varying) or g.setting["scenario"] for g in groups}


POINTS = 600  # samples per drawn curve: a 210 s run has 4200 ticks, more than a figure shows


def _thin(t: np.ndarray, ys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Every k-th sample (and the last), so that a curve has at most about ``POINTS`` (files stay small)."""
    step = max(1, int(np.ceil(len(t) / POINTS)))
    keep = np.unique(np.r_[np.arange(0, len(t), step), len(t) - 1]) if len(t) else np.zeros(0, dtype=int)
    return t[keep], ys[:, keep] if ys.ndim == 2 else ys


def _cost_panels(axes, groups: Sequence[Group], start_lines: bool = False,
                 labels: dict[int, str] | None = None) -> None:
    """Draw H (axes[0]), H / bound (axes[1], log) and the last quarter of H / bound (axes[2], linear) over time,
    one mean curve with its envelope per group."""
    labels = labels or local_labels(groups)
    end = 0.0
    for g in groups:
        color = None
        for ax, ratio in zip(axes[:2], (False, True)):
            t, ys = _thin(*g.curves(ratio=ratio))
            if not len(t):
                continue
            mean, lo, hi = envelope(ys, floor=1.0 if ratio else 0.0)
            line, = ax.plot(t, mean, lw=1.4, color=color, label=f"{labels[id(g)]} (n={len(ys)})")
            color = line.get_color()
            if np.isfinite(lo).any():
                ax.fill_between(t, lo, hi, color=color, alpha=0.2, lw=0)
            if start_lines:
                ax.axhline(mean[0], color=color, ls="-.", lw=0.8)
            if ratio and len(axes) > 2:
                tail = t >= 0.75 * t[-1]
                axes[2].plot(t[tail], mean[tail], lw=1.4, color=color)
                if np.isfinite(lo).any():
                    axes[2].fill_between(t[tail], lo[tail], hi[tail], color=color, alpha=0.2, lw=0)
                end = max(end, float(t[-1]))
    axes[0].set_ylabel("coverage cost H (m⁴)")
    axes[1].set_ylabel("H / lower bound (log)")
    axes[1].set_yscale("log")  # the deployment transient spans decades; the settled tail is what differs
    if len(axes) > 2:
        axes[2].set_ylabel("H / lower bound, last quarter of the run")
        axes[2].ticklabel_format(axis="y", useOffset=False)
    for ax in axes:
        ax.set_xlabel("time (s)")
        ax.grid(alpha=0.3)
    axes[1].legend(fontsize=7, loc="lower left")


def fig3e_collisions(groups: Sequence[Group], out: Path) -> list[Path]:
    """Fig. 3e: collisions per run for each setting (dots), the mean (bar) with its exact Poisson interval."""
    written = []
    for stem, title, gs in figure_sets(groups):
        names = local_labels(gs)
        fig = Figure(figsize=(max(4.0, 1.2 * len(gs) + 2), 3.6))
        ax = fig.subplots()
        top = max([max(g.count("collisions.total"), default=0) for g in gs] + [1.0])
        for k, g in enumerate(gs):
            ys = g.count("collisions.total")
            iv = stats.count_interval(ys)
            xs = k + np.linspace(-0.15, 0.15, len(ys)) if len(ys) > 1 else [k] * len(ys)
            mean = iv.mean if iv.n else 0.0
            ax.bar(k, mean, color="0.85", edgecolor="0.3", width=0.6)
            if mean == 0:  # a zero count is a visible bar: a mark at 0 and its label
                ax.plot([k - 0.3, k + 0.3], [0, 0], color="0.3", lw=3, solid_capstyle="butt")
                ax.text(k, 0.03 * top, "0", ha="center", va="bottom", fontsize=8)
            if iv.n and np.isfinite(iv.high):
                ax.errorbar(k, mean, yerr=[[mean - iv.low], [iv.high - mean]], color="k", capsize=3, lw=1)
            ax.plot(xs, ys, "o", ms=4)
        ax.set_xticks(range(len(gs)), [names[id(g)] for g in gs], rotation=20, ha="right", fontsize=8)
        means = [stats.count_interval(g.count("collisions.total")).mean for g in gs]
        ax.set_ylim(-0.02 * top, 1.25 * max([top, *[m for m in means if np.isfinite(m)]]))  # a wide NB whisker runs off
        ax.set_ylabel("collision onsets per run")
        ax.set_title(f"{title}: onsets per run (bar: mean, exact 95 % interval)", fontsize=9)
        written += save(fig, out, f"fig3e_collisions_{stem}")
    return written


def fig3e_over_time(groups: Sequence[Group], out: Path) -> list[Path]:
    """Fig. 3e over time: collision onsets so far, mean over seeds with its envelope (never below 0), per setting
    of each scenario that has a collision."""
    written = []
    for stem, title, gs in figure_sets(groups):
        names = local_labels(gs)
        if not any(sum(g.count("collisions.total")) for g in gs):
            continue
        fig = Figure(figsize=(7, 4))
        ax = fig.subplots()
        for g in gs:
            t, ys = _thin(*g.onsets())
            if not len(t):
                continue
            mean, lo, hi = envelope(ys, floor=0.0)
            line, = ax.plot(t, mean, lw=1.4, label=f"{names[id(g)]} (n={len(ys)})")
            if np.isfinite(lo).any():
                ax.fill_between(t, lo, hi, color=line.get_color(), alpha=0.2, lw=0)
        ax.set_xlabel("time (s)")
        ax.set_ylabel("collision onsets so far")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper left")
        ax.set_title(f"{title}: onsets over time (95 % t-envelope)", fontsize=9)
        written += save(fig, out, f"fig3e_onsets_over_time_{stem}")
    return written


def fig3f_cost(groups: Sequence[Group], out: Path) -> list[Path]:
    """Fig. 3f: coverage cost over time, mean with 95 % t-intervals, per setting of each scenario."""
    written = []
    for stem, title, gs in figure_sets(groups):
        fig = Figure(figsize=(15, 4))
        _cost_panels(fig.subplots(1, 3), gs)
        fig.suptitle(f"{title}: coverage cost over time (95 % t-intervals on the mean)")
        written += save(fig, out, f"fig3f_cost_{stem}")
    return written


def fig5_perturbation(groups: Sequence[Group], out: Path) -> list[Path]:
    """Fig. 5: cost over time for perturbation cases, paired as the paper's panels; the end of injection as a
    vertical line where the panel's cases inject (at a fixed time: not for injection after convergence)."""
    written = []
    for stem, title, gs in figure_sets(groups):
        scenarios = {id(g): g.runs[0].scenario() for g in gs}
        if not all(s.obstacles is not None for s in scenarios.values()):
            continue
        cases = list(dict.fromkeys(g.setting["case"] for g in gs))
        panels = [[c for c in pair if c in cases] for pair in _PAIRS]
        panels = [p for p in panels if p] + [[c] for c in cases if not any(c in pair for pair in _PAIRS)]
        fig = Figure(figsize=(15, 3.4 * len(panels)))
        axes = np.atleast_2d(fig.subplots(len(panels), 3, squeeze=False))
        for row, panel in zip(axes, panels):
            members = [g for g in gs if g.setting["case"] in panel]
            _cost_panels(row, members, start_lines=True)
            streams = [scenarios[id(g)].obstacles for g in members]
            end = max(float(r.row.get("sim_time_s") or 0.0) for g in members for r in g.runs)
            stops = {o.stop_time for o in streams if o.rate > 0 and not o.after_convergence_of and o.stop_time <= end}
            for stop in stops:
                for ax in row[:2]:
                    ax.axvline(stop, color="k", ls="-.", lw=0.8)
        fig.suptitle(f"{title}: coverage cost per case (dash-dot: each curve's start; vertical: injection stops)")
        written += save(fig, out, f"fig5_cost_{stem}")
    return written


def swept_fraction(groups: Sequence[Group], out: Path) -> list[Path]:
    """Sweeping: the fraction of the mission space each pattern set swept, per run."""
    return _per_run_metric(groups, out, "metrics.swept_fraction.", "swept fraction", "swept_fraction",
                           lambda g: g.values("metrics.swept_fraction."))


def crossing_times(groups: Sequence[Group], out: Path) -> list[Path]:
    """Push-through: how long each crossing robot took from the crossing's start to its goal."""
    def times(g: Group) -> list[float]:
        xs = []
        for run in g.runs:  # from the table's columns: metrics.reached_at.<k>, metrics.crossing_started_at
            start = run.row.get("metrics.crossing_started_at") or 0.0
            reached = [v for k, v in run.row.items() if k.startswith("metrics.reached_at.")]
            xs += [t - start for t in reached if isinstance(t, float) and math.isfinite(t)]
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
        names = local_labels(gs)
        ax.set_xticks(range(len(gs)), [names[id(g)] for g in gs], rotation=20, ha="right", fontsize=8)
        ax.set_ylabel(ylabel)
        ax.set_title(f"{name}: {ylabel} (line: mean)")
        written += save(fig, out, f"{stem}_{name}")
    return written


def trajectories(groups: Sequence[Group], out: Path) -> list[Path]:
    """Fig. 4-like: the paths of one run per scenario (lowest seed of its first setting), starts in red."""
    written = []
    for name, gs in _by_scenario(groups).items():
        run = min(gs[0].runs, key=lambda r: r.seed)
        if "poses" not in run.series:
            continue  # archived runs keep their curves, not their paths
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
        ax.set_title(f"{name}: {gs[0].label}, seed {run.seed}", fontsize=9)
        written += save(fig, out, f"trajectories_{name}")
    return written


def fig5_left(groups: Sequence[Group], out: Path) -> list[Path]:
    """Fig. 5's left panels, for the lowest seed of the paper's method (or the first) of each physics: the CVT
    of case (i) over the run's second half (how much noise moves it), case (vi)'s robots and obstacles, and
    (vi)'s final configuration with its cells. Sweep folders only (archived runs keep no paths)."""
    from shapely.geometry import Polygon

    from covmj.control import coverage
    from covmj.geometry import convex_polygon

    written = []
    base = [g for g in groups if g.setting["scenario"] == "perturbation" and not _variant(g)]
    for physics in dict.fromkeys(g.setting["physics"] for g in base):
        pick = {}
        for case in ("i", "vi"):
            found = sorted((g for g in base if g.setting["case"] == case and g.setting["physics"] == physics),
                           key=lambda g: (g.setting["preset"] != "paper", g.setting.get("duration") is not None))
            if found and "poses" in found[0].runs[0].series:
                pick[case] = found[0]
        if len(pick) < 2:
            continue
        fig = Figure(figsize=(15, 5))
        axes = fig.subplots(1, 3)
        scenario = pick["i"].runs[0].scenario()
        region = convex_polygon(Polygon(scenario.mission_space.polygon), "mission_space")
        poly = np.asarray(scenario.mission_space.polygon + scenario.mission_space.polygon[:1])

        def robots(run) -> np.ndarray:
            return np.flatnonzero(np.asarray(run.series["teams"]) == "robots")

        run_i = min(pick["i"].runs, key=lambda r: r.seed)
        t, poses = run_i.series["t"], run_i.series["poses"]
        for k in np.searchsorted(t, np.arange(t[-1] / 2, t[-1] + 1e-9, 1.0)):
            state = coverage.coverage_state(poses[min(k, len(t) - 1), robots(run_i), :2].astype(float), region)
            for cell in state.cells:
                xy = np.asarray(cell.exterior.coords)
                axes[0].plot(*xy.T, color="0.6", lw=0.5)
        axes[0].plot(*poses[-1, robots(run_i), :2].astype(float).T, "o", color="tab:green", ms=4)
        axes[0].set_title(f"(i): the CVT every second of the second half, seed {run_i.seed}", fontsize=9)
        run_vi = min(pick["vi"].runs, key=lambda r: r.seed)
        p6, teams = run_vi.series["poses"], np.asarray(run_vi.series["teams"])
        x0, y0, x1, y1 = scenario.region.bounds
        for i in range(p6.shape[1]):
            xy = p6[:, i, :2].astype(float)
            inside = (xy[:, 0] >= x0 - 0.3) & (xy[:, 0] <= x1 + 0.3) & (xy[:, 1] >= y0 - 0.3) & (xy[:, 1] <= y1 + 0.3)
            if inside.any():
                xy = np.where(inside[:, None], xy, np.nan)
                axes[1].plot(xy[:, 0], xy[:, 1], lw=0.7, color="tab:green" if teams[i] == "robots" else "tab:blue",
                             alpha=0.8)
        axes[1].set_title(f"(vi): robots (green) perturbed by obstacles (blue), seed {run_vi.seed}", fontsize=9)
        state = coverage.coverage_state(p6[-1, robots(run_vi), :2].astype(float), region)
        for cell in state.cells:
            xy = np.asarray(cell.exterior.coords)
            axes[2].plot(*xy.T, color="0.4", lw=0.8)
        axes[2].plot(*p6[-1, robots(run_vi), :2].astype(float).T, "o", color="tab:green", ms=4)
        axes[2].set_title(f"(vi): the final configuration, H / bound {run_vi.row.get('coverage_ratio_final', 0):.4f}",
                          fontsize=9)
        for ax in axes:
            ax.plot(poly[:, 0], poly[:, 1], "k-", lw=1)
            ax.set_aspect("equal")
            ax.set_xlim(x0 - 0.05, x1 + 0.05)
            ax.set_ylim(y0 - 0.05, y1 + 0.05)
        from covmj.experiments.labels import PHYSICS

        fig.suptitle(f"perturbation, {pick['i'].setting['preset']} method, {PHYSICS.get(physics, physics)}: "
                     "Fig. 5's left panels")
        written += save(fig, out, f"fig5_left_perturbation_{physics}")
    return written


def _variant(g: Group) -> bool:
    """True for a group with a swept key set (its duration may be its own)."""
    return any(v is not None for k, v in g.setting.items() if k not in ("scenario", "case", "preset", "avoidance",
                                                                         "physics", "duration"))


def _aspect(scenario: Any) -> float:
    x0, y0, x1, y1 = scenario.region.bounds
    return min(2.0, max(0.5, (y1 - y0) / (x1 - x0))) if x1 > x0 else 1.0


ALL = (fig3e_collisions, fig3e_over_time, fig3f_cost, fig5_perturbation, fig5_left, swept_fraction, crossing_times,
       trajectories)


def make_all(groups: Sequence[Group], out: Path) -> list[Path]:
    written: list[Path] = []
    for make in ALL:
        written += make(groups, out)
    return written
