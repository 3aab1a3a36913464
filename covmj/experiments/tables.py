"""Markdown tables of a sweep, each statistic fitted to its data (``covmj.experiments.stats``).

| what                             | shown as                                                                  |
|----------------------------------|---------------------------------------------------------------------------|
| runs with contact                | k/n [95 % Clopper–Pearson interval]                                       |
| onsets, encounters, border onsets per run | mean [exact Poisson interval] (``P``), or negative binomial (``NB``) where overdispersed |
| figures (H / bound, clearance, times) | mean [95 % t-interval], cut to what the quantity can be (H / bound ≥ 1, distances ≥ 0, times within the run) |
| orderings (A lower than B)       | paired on shared seeds: mean difference [t-interval], Wilcoxon signed-rank p, d_z; Welch's otherwise |

A cell whose figure exists for fewer runs than the setting has (e.g. a convergence time, only for runs that
converged) says its own n. Every table reads runs.csv's columns by name (``archive.Group``).
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Sequence

from covmj.experiments import stats
from covmj.experiments.archive import Group

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10 only
    import tomli as tomllib

PAPER = Path(__file__).with_name("paper.toml")
INF = math.inf


@dataclass(frozen=True)
class Figure:
    """A column of runs.csv as a table shows it: heading, statistic, where its values live."""

    column: str  # a runs.csv column; a trailing "." averages the columns under the prefix
    heading: str
    kind: str = "mean"  # "mean" (t), "count" (Poisson / negative binomial), "time" (t, within the run)
    low: float = -INF
    high: float = INF
    scale: float = 1.0  # shown multiplied by this (e.g. 1000: m -> mm)


COLLISION_FIGURES = (
    Figure("collisions.total", "onsets per run", "count", 0.0),
    Figure("collision_encounters.2000ms", "encounters (2 s) per run", "count", 0.0),
    Figure("min_clearance_m", "smallest gap between bodies (mm; 0: touched)", "gap", 0.0, scale=1000.0),
    Figure("boundary_violations", "centre-outside onsets per run", "count", 0.0),
)
COVERAGE_FIGURES = (
    Figure("coverage_ratio_final", "final H / bound", low=1.0),
    Figure("coverage_curve.at.10s", "H / bound at 10 s", low=1.0),
    Figure("coverage_curve.mean_second_half", "mean H / bound, 2nd half", low=1.0),
    Figure("coverage_curve.area_s", "area under H / bound (s)", low=0.0),
    Figure("coverage_curve.settled_at_s", "within 1 % of the end from (s)", "time", 0.0),
    Figure("coverage_converged_at_s", "converged at (s)", "time", 0.0),
    Figure("metrics.recharges.", "recharges per robot", low=0.0),
    Figure("metrics.swept_fraction.", "swept fraction", low=0.0, high=1.0),
    Figure("metrics.settling.cost_ratio_at_stop", "H / bound when injection stops", low=1.0),
    Figure("metrics.centroid_offset.max_m", "max ‖c − p‖ at the end (mm)", low=0.0, scale=1000.0),
    Figure("metrics.centroid_offset.bound_m", "§3.3 bound (r′ᵢ + r′ⱼ)/2 (mm)", low=0.0, scale=1000.0),
)


def paper_data() -> dict[str, list[dict[str, Any]]]:
    """The paper's reported numbers and orderings (``paper.toml``)."""
    return tomllib.loads(PAPER.read_text())


def markdown_table(header: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    """Return a GitHub-flavoured Markdown table (a ``|`` inside a cell is escaped, so it cannot split one)."""
    def esc(c: Any) -> str:
        return str(c).replace("|", "\\|")
    lines = ["| " + " | ".join(esc(h) for h in header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(esc(c) for c in r) + " |" for r in rows]
    return "\n".join(lines) + "\n"


# ------------------------------------------------------------------------------------------------ cells
def duration_of(g: Group) -> float:
    """The runs' simulated time (s): the longest the setting's runs went."""
    return max((float(r.row.get("sim_time_s") or 0.0) for r in g.runs), default=INF) or INF


def interval(g: Group, f: Figure) -> stats.Interval:
    """The figure's statistic over the group's runs, cut to where its values live."""
    if f.kind == "count":
        return stats.count_interval(g.count(f.column)).clip(f.low, f.high)
    values = g.values(f.column)
    if f.kind == "gap":  # MuJoCo's clearance is negative while bodies penetrate: a gap of 0 (touched)
        values = [max(v, 0.0) for v in values]
    iv = stats.t_interval(values)
    if f.kind == "time":
        return iv.clip(f.low, duration_of(g))
    return iv.clip(f.low, f.high)


def scaled(iv: stats.Interval, k: float) -> stats.Interval:
    return stats.Interval(iv.mean * k, iv.low * k, iv.high * k, iv.n, iv.method)


def show(iv: stats.Interval, runs: int) -> str:
    """``mean [low, high]``, with the method's mark for counts and the cell's n where it is not the setting's."""
    text = iv.text()
    if iv.method == stats.NEG_BINOMIAL:
        text += " NB"
    if iv.n and iv.n != runs:
        text += f" (n={iv.n})"
    return text


def proportion(k: int, n: int) -> str:
    """``k/n [low, high %]`` with the Clopper–Pearson interval."""
    if n == 0:
        return "–"
    iv = stats.clopper_pearson(k, n)
    return f"{k}/{n} [{100 * iv.low:.0f}, {100 * iv.high:.0f} %]"


def contact_runs(g: Group) -> tuple[int, int]:
    counts = g.count("collisions.total")
    return sum(c > 0 for c in counts), len(counts)


def _figure_table(groups: Sequence[Group], figures: Sequence[Figure], lead: Callable[[Group], list] | None = None,
                  lead_headings: Sequence[str] = ()) -> str:
    cols = [f for f in figures if any(g.values(f.column) for g in groups)]
    rows = []
    for g in groups:
        cells = [show(scaled(interval(g, f), f.scale), len(g.runs)) if g.values(f.column) else "–" for f in cols]
        rows.append([g.label, len(g.runs), *(lead(g) if lead else []), *cells])
    return markdown_table(["setting", "runs", *lead_headings, *[f.heading for f in cols]], rows)


def collisions_per_setting(groups: Sequence[Group]) -> str:
    """Runs with contact (Clopper–Pearson), onsets, encounters and border onsets (exact Poisson or negative
    binomial), the smallest clearance (t, not below 0 where no run touched)."""
    return _figure_table(groups, COLLISION_FIGURES, lambda g: [proportion(*contact_runs(g))], ["runs with contact"])


def coverage_per_setting(groups: Sequence[Group]) -> str:
    """Coverage as end point and as curve, convergence, use-case figures: t-intervals within their domains."""
    def converged(g: Group) -> list[str]:
        k = len(g.values("coverage_converged_at_s"))
        return [f"{k}/{len(g.runs)}"]
    return _figure_table(groups, COVERAGE_FIGURES, converged, ["runs converged"])


def collisions_by(groups: Sequence[Group], field: str) -> str:
    """Onsets per run by ``field`` (``by_kind``, ``by_class`` or ``by_cause``): every column the table has."""
    prefix = f"collisions.{field}."
    kinds = sorted({k[len(prefix):] for g in groups for r in g.runs for k in r.row if k.startswith(prefix)})
    if not kinds:
        return ""
    rows = [[g.label, *[show(stats.count_interval(g.count(prefix + k)), len(g.runs)) for k in kinds]] for g in groups]
    return markdown_table(["setting", *kinds], rows)


def encounter_sensitivity(groups: Sequence[Group], window: float | None = None) -> str:
    """Onsets against encounters (one pair's onsets within a window merged) for 0.1, 0.5 and 2 s (and ``window``
    where the runs' events are at hand), totals over the setting's runs; only settings with a collision."""
    from covmj.metrics import encounters

    windows = list(encounters.WINDOWS)
    extra = window is not None and window not in windows
    rows = []
    for g in groups:
        total = sum(g.count("collisions.total"))
        if not total:
            continue
        cells = [f"{sum(g.count('collision_encounters.' + encounters.window_key(w))):g}" for w in windows]
        if extra:
            if all(r.summary is not None for r in g.runs):
                cells.append(str(sum(len(encounters.encounters(encounters.onsets_of(r.summary["collisions"]["events"]),
                                                               window)) for r in g.runs)))
            else:
                cells.append("– (no events: archived runs)")
        rows.append([g.label, len(g.runs), f"{total:g}", *cells])
    if not rows:
        return ""
    heads = [f"encounters, {w:g} s" for w in windows] + ([f"encounters, {window:g} s"] if extra else [])
    return markdown_table(["setting", "runs", "onsets", *heads], rows)


# ------------------------------------------------------------------------------------------------ comparisons
def comparison(a: Group, b: Group, column: str) -> stats.Comparison:
    """A against B on ``column``: paired on the seeds both have (same seed, same start), Welch's otherwise."""
    sa, sb = a.by_seed(column), b.by_seed(column)
    return stats.compare([v for _, v in sa], [v for _, v in sb], [s for s, _ in sa], [s for s, _ in sb])


def verdict(c: stats.Comparison, a: str, b: str, alpha: float = 0.05) -> str:
    """Which is lower, always with its p: "A lower (p = ...)" only where p < alpha."""
    if not math.isfinite(c.p):
        return "too few runs"
    if c.p < alpha:
        return f"{a if c.diff.mean < 0 else b} lower (p {stats.format_p(c.p)})"
    return f"no difference shown (p {stats.format_p(c.p)})"


def difference(iv: stats.Interval) -> str:
    """A signed difference and its interval, ``+0.0117 (-0.0030 to +0.0264)``: a difference may be negative,
    and it is written apart from the bracketed intervals of quantities, which may not."""
    if iv.n == 0:
        return "–"
    d = stats.decimals(iv.mean, iv.low, iv.high)
    if math.isnan(iv.low):
        return f"{iv.mean:+.{d}f}"
    return f"{iv.mean:+.{d}f} ({iv.low:+.{d}f} to {iv.high:+.{d}f})"


def comparison_cells(c: stats.Comparison) -> list[str]:
    pairs = f"{c.n} pairs" if c.paired else f"unpaired, {c.n} runs"
    return [pairs, difference(c.diff), stats.format_p(c.p), f"{c.effect:.2f}" if math.isfinite(c.effect) else "–"]


ORDERING_COLUMNS = (("coverage_ratio_final", "final H / bound"),
                    ("coverage_curve.mean_second_half", "mean H / bound, 2nd half"),
                    ("coverage_curve.at.10s", "H / bound at 10 s"))


def twins(groups: Sequence[Group], g: Group, **change: Any) -> Group | None:
    """The group whose setting is ``g``'s with ``change`` applied, if the sweep has it."""
    want = {**g.setting, **change}
    return next((h for h in groups if h.setting == want), None)


def orderings(groups: Sequence[Group]) -> str:
    """With vs without avoidance, and every case vs case (i): paired on shared seeds, each figure of the curve."""
    rows = []
    for g in groups:
        pairs = []
        if g.setting["avoidance"]:
            off = twins(groups, g, avoidance=False)
            if off is not None:
                pairs.append((off, g))
        if g.setting["case"] not in (None, "i"):
            base = twins(groups, g, case="i")
            if base is not None:
                pairs.append((g, base))
        for a, b in pairs:
            paper = next((f"{o['lower']} lower (§{o['section']})" for o in paper_data()["ordering"]
                          if o["scenario"] == g.setting["scenario"] and _lower_name(a, b) in o["lower"]), "–")
            for column, heading in ORDERING_COLUMNS:
                if not (a.values(column) and b.values(column)):
                    continue
                c = comparison(a, b, column)
                rows.append([a.label, b.label, heading, *comparison_cells(c), verdict(c, "A", "B"), paper])
    if not rows:
        return ""
    return markdown_table(["A", "B", "figure", "pairs", "A − B (95 % t)", "Wilcoxon p (Welch where unpaired)", "d_z",
                           "verdict", "paper"], rows)


def _lower_name(a: Group, b: Group) -> str:
    """How paper.toml names the setting expected lower: "avoidance off" or "case <c>"."""
    if a.setting["avoidance"] != b.setting["avoidance"]:
        return "avoidance off"
    return f"case {a.setting['case']}" if a.setting["case"] else "base"


# ------------------------------------------------------------------------------------------------ the paper's numbers
def columns_of(groups: Sequence[Group]) -> list[tuple[str, str]]:
    """The (preset, physics) pairs the sweep has, paper's method first, kinematic first."""
    pairs = dict.fromkeys((g.setting["preset"], g.setting["physics"]) for g in groups)
    return sorted(pairs, key=lambda p: (p[0] != "paper", p[1] != "kinematic", p))


def paper_beside_ours(groups: Sequence[Group]) -> str:
    """Each number the paper reports, beside ours for every (preset, physics) of the sweep; counts exact."""
    from covmj.experiments.labels import PHYSICS

    cols = columns_of(groups)
    rows = []
    for claim in paper_data()["value"]:
        match = [g for g in groups if g.setting["scenario"] == claim["scenario"] and not _swept(g)
                 and ("avoidance" not in claim or g.setting["avoidance"] == claim["avoidance"])]
        if not match:
            continue
        if any(g.setting.get("duration") is None for g in match):  # the file's duration where the sweep has it
            match = [g for g in match if g.setting.get("duration") is None]
        ours = []
        for preset, physics in cols:
            gs = [g for g in match if (g.setting["preset"], g.setting["physics"]) == (preset, physics)]
            if claim["metric"] == "collisions.total":
                xs = [x for g in gs for x in g.count(claim["metric"])]
                iv = stats.count_interval(xs)
            else:
                xs = [x for g in gs for x in g.values(claim["metric"])]
                iv = stats.t_interval(xs)
            mark = " NB" if iv.method == stats.NEG_BINOMIAL else ""
            ours.append(f"{iv.text()}{mark} (n={iv.n})" if iv.n else "–")
        setting = claim["scenario"] + ("" if "avoidance" not in claim else
                                       (", avoidance on" if claim["avoidance"] else ", avoidance off"))
        durations = sorted({g.setting["duration"] for g in match if g.setting.get("duration") is not None})
        if durations:
            setting += " (" + ", ".join(f"{d:g} s" for d in durations) + " runs)"
        rows.append([claim["section"], setting, f"`{claim['metric']}`",
                     f"{claim['value']:g}" + (f" (n={claim['runs']})" if "runs" in claim else ""), *ours])
    if not rows:
        return ""
    heads = [f"ours, {p} method, {PHYSICS.get(ph, ph)}" for p, ph in cols]
    return markdown_table(["§", "setting", "figure", "paper", *heads], rows)


def _swept(g: Group) -> bool:
    """True for a group with a swept key set (a variant, not the paper's setting)."""
    return any(v is not None for k, v in g.setting.items()
               if k not in ("scenario", "case", "preset", "avoidance", "physics", "duration"))


def deviations() -> str:
    """What stays covmj's under the paper preset, with the reason (``presets/paper.toml``'s [deviations])."""
    from covmj.experiments import presets

    rows = [[f"`{k}`", v] for k, v in presets.deviations("paper").items()]
    return markdown_table(["key", "why it stays covmj's"], rows) if rows else ""
